"""Reproduction of the reference paper's model results (Hu et al. 2013, Fig. 3, 4, 9 and §III E).

Each case is a generator of validation rows (``capsulekit validate NAME``, see
:mod:`capsulekit.validation`) built on steady runs of :class:`~capsulekit.simulation.Simulation`.
The runs are memoised in a :class:`RunStore` folder when one is given (``--store DIR``): a sweep
interrupted half-way resumes from the runs it finished, and the NH/SK overlay figures of
``docs/validation.md`` are drawn from the stored shapes (:func:`overlay_figure`).

What the paper says and what is measured:

- ``fig3-profiles``: a/ℓ = 1.1; at Ca = 0.01 the NH and SK profiles almost superimpose, at
  Ca = 0.05 NH has a parachute (L_p/ℓ > 0.05) while SK is still a slug, and the xy section fills
  the corners (:func:`~capsulekit.observables.corner_filling` > 1); ``fig3-bending``: the same with
  a bending stiffness (the paper's model has none);
- ``fig3-high-ca``: a/ℓ = 1.1, Ca = 0.1: SK reaches a steady state, NH elongates continuously;
- ``ca-max``: the largest Ca with an NH steady state (paper Fig. 4's caption: "for which a steady
  profile is obtained"), bracketed by bisection for a/ℓ = 0.9–1.2 in the square channel (3D) and in a
  tube of radius ℓ (axisymmetric solver); paper: the square's is the larger. Each run's verdict letter
  (:data:`VERDICTS`) says why a run above Ca_max is not steady: elongation, time limit, or failure;
- ``fig9-pairs``: NH (0.08, 0.90) ≈ SK (0.17, 0.90) and NH (0.03, 1.10) ≈ SK (0.05, 1.09);
- ``apparent-radius``: a_app/a − 1 ≈ 17 % for small capsules, < 10 % for the largest.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import cast

import numpy as np

from capsulekit.axisym.membrane import stretches
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.axisym.solver import AxisymmetricSolver
from capsulekit.axisym.surface import revolve
from capsulekit.dynamics import StopCriteria
from capsulekit.errors import ParameterError
from capsulekit.geometry.channel_mesh import MESH_DEFAULTS
from capsulekit.geometry.channels import CircularChannel, SquareChannel
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.geometry.shapes import icosphere, icosphere_level
from capsulekit.laws.registry import get_law
from capsulekit.observables import (
    corner_filling,
    mid_plane_profile,
    profile_distance,
    tip_stretch,
    widest_cross_section,
)
from capsulekit.output._atomic import atomic_write
from capsulekit.simulation import Simulation

log = logging.getLogger(__name__)

Row = dict[str, object]

_DEFAULT_SPEED_TOLERANCE = cast(float, StopCriteria().speed_tolerance)

_CHANNELS: dict[str, type[SquareChannel | CircularChannel]] = {"square": SquareChannel,
                                                                  "circular": CircularChannel}


@dataclass(frozen=True)
class Case:
    """One steady run: law ("nh" or "sk", SK with C = 1), channel ("square", "circular"), a/ℓ, Ca,
    capsule nodes, wall element size and half-length over ℓ, and the solver ("3d", or "axisymmetric"
    in the tube, where ``nodes`` are meridian nodes and the wall is the tube's own generating line;
    ``relaxed``: its tension-field membrane, or False to carry the compression), and the largest node
    speed [V] of a steady state (:class:`~capsulekit.dynamics.StopCriteria`; keys carry ``-v`` when it
    is not the default 0.02), and the Helfrich bending modulus k_b/(G_s ℓ²) (keys carry ``-kb`` when it
    is not 0). Runs stored before the uniform default wall (keys without ``-L``) had the
    graded wall of L_t = 6ℓ."""

    law: str
    size_ratio: float
    capillary_number: float
    geometry: str = "square"
    nodes: int = 2562
    wall_element_size: float = MESH_DEFAULTS["element_size"]
    solver: str = "3d"
    wall_half_length: float = MESH_DEFAULTS["half_length"]
    relaxed: bool = True
    speed_tolerance: float = _DEFAULT_SPEED_TOLERANCE
    bending_modulus: float = 0.0

    def __post_init__(self) -> None:
        if self.solver not in ("3d", "axisymmetric"):
            raise ParameterError(f"unknown solver {self.solver!r}; choose 3d or axisymmetric")

    @property
    def key(self) -> str:
        case = f"{self.geometry}-{self.law}-a{self.size_ratio:.4f}-ca{self.capillary_number:.5f}-n{self.nodes}"
        suffix = "" if self.speed_tolerance == _DEFAULT_SPEED_TOLERANCE else f"-v{self.speed_tolerance:g}"
        suffix += f"-kb{self.bending_modulus:g}" if self.bending_modulus else ""
        if self.solver == "axisymmetric":
            return f"{case}-axi-{'tf' if self.relaxed else 'carried'}{suffix}"
        return f"{case}-h{self.wall_element_size:.3f}-L{self.wall_half_length:g}{suffix}"

    def refined(self) -> Case:
        """The same case one resolution finer: 2n − 1 meridian nodes (every interval halved) or the
        next icosphere level (4n − 6 nodes); :meth:`RunStore.get` continues it from this case's run."""
        return replace(self, nodes=2 * self.nodes - 1 if self.solver == "axisymmetric" else 4 * self.nodes - 6)

    def simulation(self) -> Simulation:
        axisymmetric = self.solver == "axisymmetric"
        return Simulation(law=get_law(self.law), flow=_CHANNELS[self.geometry](), size_ratio=self.size_ratio,
                          capillary_number=self.capillary_number, nodes=self.nodes,
                          wall_element_size=None if axisymmetric else self.wall_element_size,
                          wall_half_length=None if axisymmetric else self.wall_half_length,
                          solver=AxisymmetricSolver(wrinkling=self.relaxed) if axisymmetric else None,
                          criteria=StopCriteria(speed_tolerance=self.speed_tolerance),
                          bending_modulus=self.bending_modulus)

    def shape(self, points: np.ndarray) -> SurfaceMesh:
        """The capsule surface from stored node positions (a meridian's are revolved)."""
        if self.solver == "axisymmetric":
            return revolve(Meridian(MeridianBasis(uniform_theta(self.nodes)), points))
        return icosphere(icosphere_level(self.nodes)).with_points(points)


@dataclass(frozen=True)
class Outcome:
    """A finished case: its summary (physics.md §5 observables) and final shape (``points``: the
    solver's nodes, a surface's ``(n, 3)`` or a meridian's ``(n, 2)``)."""

    case: Case
    summary: dict
    mesh: SurfaceMesh
    points: np.ndarray | None = None
    refined: Outcome | None = None
    """The same case run again one resolution finer (``case.refined()``), when a bracket checked it."""

    def __post_init__(self) -> None:
        if self.points is None:
            object.__setattr__(self, "points", self.mesh.points)

    @property
    def steady(self) -> bool:
        return bool(self.summary["steady"])

    @property
    def tip_stretch(self) -> float:
        """The membrane's stretch at the front tip (summary ``tip_stretch``; computed from the stored
        shape for runs stored before the summary had it)."""
        if "tip_stretch" in self.summary:
            return float(self.summary["tip_stretch"])
        a = self.case.size_ratio
        if self.case.solver == "axisymmetric":
            current = self.meridian
            front = 0 if current.nodes[0, 0] > current.nodes[-1, 0] else -1
            reference = Meridian(current.basis, sphere_nodes(current.basis.theta, a))
            return float(stretches(reference, current)[0][front])
        return tip_stretch(self.mesh, icosphere(icosphere_level(self.case.nodes), a))

    @property
    def meridian(self) -> Meridian:
        """The final meridian of an axisymmetric run."""
        return Meridian(MeridianBasis(uniform_theta(self.case.nodes)), np.asarray(self.points))


FAILED_OUTCOMES = ("wall-crossed", "diverged")
"""Run outcomes (:mod:`capsulekit.outcomes`) stored as failed runs (verdict "f")."""


class LengthTrace:
    """Progress callback keeping a run's axial extent against time (every ``interval`` [ℓ/V]): what
    a failed run leaves for its diagnosis (is it elongating?)."""

    def __init__(self, interval: float = 1.0):
        self.interval = interval
        self.history: list[tuple[float, float]] = []

    def __call__(self, t: float, shape: SurfaceMesh | Meridian) -> None:
        z = shape.nodes[:, 0] if isinstance(shape, Meridian) else shape.points[:, 2]
        if not self.history or t >= self.history[-1][0] + self.interval:
            self.history.append((float(t), float(z.max() - z.min())))



def length_growth(history: list) -> str:
    """A :class:`LengthTrace` history in words: "nodal z extent 2.910ℓ at t=0.0 → 3.420ℓ at t=19.0"."""
    if not history:
        return "no step accepted"
    (t0, l0), (t1, l1) = history[0], history[-1]
    return f"nodal z extent {l0:.3f}ℓ at t={t0:.1f} → {l1:.3f}ℓ at t={t1:.1f}"


class RunStore:
    """Finished cases in a folder, one ``KEY.json`` (summary) and ``KEY.npy`` (node positions) each,
    written atomically; None as folder keeps nothing (every case is run)."""

    def __init__(self, folder: Path | str | None = None):
        self.folder = None if folder is None else Path(folder)

    def get(self, case: Case, start: Outcome | None = None) -> Outcome:
        """The stored outcome of ``case``, running it (and storing it) if absent; a run starts from
        the final shape of ``start`` (a steady state of the same capsule at another Ca: continuation;
        or, in 3D, the state of the same case one icosphere level coarser, subdivided by
        :meth:`~capsulekit.geometry.mesh.SurfaceMesh.refined`: mesh continuation), which the summary
        records as ``start``."""
        stored = self.load(case)
        if stored is not None:
            return stored
        log.info("running %s%s", case.key, "" if start is None else f" from {start.case.key}")
        first = None if start is None else _start_shape(case, start)
        sim, trace = case.simulation(), LengthTrace()
        result = sim.run(trace, start=first)
        summary, points = result.summary(), result.run.points
        if result.run.outcome in FAILED_OUTCOMES:  # no steady state this resolution can carry: say so, keep going
            log.warning("%s failed: %s", case.key, result.run.reason)
            summary = {**summary, "failed": True, "reason": f"run failed: {result.run.reason}",
                       "length_history": trace.history}
        summary = {**summary, "case": asdict(case), "start": None if start is None else start.case.key}
        outcome = Outcome(case, summary, case.shape(points), points)
        if self.folder is not None:
            atomic_write(self.folder / f"{case.key}.npy", lambda tmp: np.save(tmp, points))
            atomic_write(self.folder / f"{case.key}.json", _json_writer(summary))
        return outcome

    def load(self, case: Case) -> Outcome | None:
        """The stored outcome of ``case``, or None (nothing stored, or a stored run of another case
        under its key, which is logged)."""
        if self.folder is None:
            return None
        summary_path, points_path = self.folder / f"{case.key}.json", self.folder / f"{case.key}.npy"
        if not (summary_path.exists() and points_path.exists()):
            return None
        summary = json.loads(summary_path.read_text())
        stored = asdict(Case(**{"solver": "3d", "relaxed": True, **summary["case"]})) if "case" in summary else None
        if stored != asdict(case):
            log.warning("stored run %s does not match its case; running it again", summary_path)
            return None
        points = np.load(points_path)
        return Outcome(case, summary, case.shape(points), points)


def _start_shape(case: Case, start: Outcome) -> SurfaceMesh | np.ndarray:
    """What a run of ``case`` continuing from ``start`` starts from: a meridian's nodes or the surface
    (same solver and nodes), or, when ``case`` is ``start.case.refined()``, the shape carried to the
    finer mesh: the meridian spline evaluated at the new material parameters (exact), the surface
    subdivided (:meth:`~capsulekit.geometry.mesh.SurfaceMesh.refined`). Anything else is a
    :class:`ParameterError`."""
    if start.case.solver == case.solver and start.case.nodes == case.nodes:
        return np.asarray(start.points) if case.solver == "axisymmetric" else start.mesh
    if start.case.refined() != case:
        raise ParameterError("a continuation starts from a run of the same solver and nodes, or from the "
                             f"same case one level coarser; got {start.case.key} for {case.key}")
    if case.solver == "axisymmetric":
        return start.meridian.evaluate(uniform_theta(case.nodes))
    return start.mesh.refined()


def _json_writer(data: dict):
    def write(tmp: Path) -> None:
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True))

    return write


def _row(case: str, quantity: str, measured: float, reference: float | None = None, note: str = "") -> Row:
    rel = None if reference in (None, 0) else abs(measured - reference) / abs(reference)
    return {"case": case, "quantity": quantity, "measured": measured, "reference": reference,
            "rel_error": rel, "note": note}


def _note(o: Outcome) -> str:
    s = o.summary
    return f"{o.case.nodes} nodes, steady={s['steady']} at t={s['time']:.1f}, {s['wall_time_s']:.0f} s"


def compare_profiles(name: str, first: Outcome, second: Outcome) -> Iterator[Row]:
    """Rows comparing two steady profiles: RMS normal distance, L and L_p differences (over ℓ)."""
    label = f"{first.case.law.upper()}({first.case.capillary_number:g}, {first.case.size_ratio:g}) vs " \
            f"{second.case.law.upper()}({second.case.capillary_number:g}, {second.case.size_ratio:g})"
    distance = profile_distance(mid_plane_profile(first.mesh), mid_plane_profile(second.mesh))
    yield _row(name, f"RMS profile distance/ℓ, {label}", distance, None, f"{first.case.nodes} nodes")
    for key in ("L", "Lp"):
        yield _row(name, f"{key} difference/ℓ, {label}", first.summary[key] - second.summary[key], None,
                   f"{first.summary[key]:.4f} vs {second.summary[key]:.4f}")


PARACHUTE_DEPTH = 0.05
"""L_p/ℓ below which a rear counts as a slug, not a parachute (paper §III F: "for L_p/ℓ < 0.05 we
consider that there is no parachute")."""

FIG3_PARACHUTES = {(0.01, "nh"): 0.0, (0.01, "sk"): 0.0, (0.05, "nh"): 1.0, (0.05, "sk"): 0.0}
"""Paper Fig. 3(a) at a/ℓ = 1.1, as 1 (parachute) or 0 (slug) per (Ca, law)."""

FIG3_BENDING_MODULUS = 0.01
"""k_b/(G_s ℓ²) of ``fig3-bending``: the smallest of the cross-checked values at which the 3D membrane
stays free of folds (docs/validation.md, "Bending stiffness in the 3D solver")."""

BENDING_SPEED_TOLERANCE = 2e-3
"""Largest node speed [V] of a steady state with bending: the default 0.02 V stops a bending run
early (NH a/ℓ 1.1, Ca 0.05, k_b 0.01: L_p 0.127 at 0.02 V, 0.118 at 2e-3 V; docs/validation.md)."""


def with_bending(case: Case, bending_modulus: float = FIG3_BENDING_MODULUS) -> Case:
    """``case`` with a Helfrich membrane of k_b/(G_s ℓ²) = ``bending_modulus``, settled to
    :data:`BENDING_SPEED_TOLERANCE`."""
    return replace(case, bending_modulus=bending_modulus, speed_tolerance=BENDING_SPEED_TOLERANCE)


def fig3_profiles(nodes: int = 2562, store: Path | str | None = None, bending_modulus: float = 0.0) -> Iterator[Row]:
    """Paper Fig. 3(a): NH and SK at a/ℓ = 1.1, Ca = 0.01 and 0.05; each capsule's parachute (L_p/ℓ >
    :data:`PARACHUTE_DEPTH`) against the paper's (:data:`FIG3_PARACHUTES`).

    With ``bending_modulus`` k_b/(G_s ℓ²) > 0 (case ``fig3-bending``) every run continues the
    bending-free steady state of the same capsule (the paper's model) with a Helfrich membrane, settled
    to :data:`BENDING_SPEED_TOLERANCE`.
    """
    runs = RunStore(store)
    name = "fig3-bending" if bending_modulus else "fig3-profiles"
    with_kb = f", k_b={bending_modulus:g}" if bending_modulus else ""
    for ca in (0.01, 0.05):
        plain = [runs.get(Case(law, 1.1, ca, nodes=nodes)) for law in ("nh", "sk")]
        nh, sk = (runs.get(with_bending(o.case, bending_modulus), start=o) if bending_modulus else o for o in plain)
        for o in (nh, sk):
            tag = f"{o.case.law.upper()} at Ca={ca}{with_kb}"
            yield _row(name, f"parachute (1: L_p/ℓ > {PARACHUTE_DEPTH:g}), {tag}",
                       float(o.summary["Lp"] > PARACHUTE_DEPTH), FIG3_PARACHUTES[ca, o.case.law],
                       f"L_p/ℓ {o.summary['Lp']:.4f}")
            yield _row(name, f"L_p/ℓ, {tag}", o.summary["Lp"], None, _note(o))
            yield _row(name, f"L/ℓ, {tag}", o.summary["L"], None, _note(o))
            yield _row(name, f"corner filling (diagonal/axial extent), {tag}",
                       corner_filling(widest_cross_section(o.mesh)), None, "1: circle, 1.414: fills the square")
        yield from compare_profiles(name, nh, sk)


def fig3_bending(nodes: int = 2562, store: Path | str | None = None) -> Iterator[Row]:
    """Paper Fig. 3(a) with a bending stiffness k_b = 0.01 G_s ℓ² (the paper's model has none).

    ``fig3-profiles`` with k_b = :data:`FIG3_BENDING_MODULUS`, every run continued from the
    bending-free state: what bending does to the parachutes of Fig. 3(a)."""
    return fig3_profiles(nodes, store, FIG3_BENDING_MODULUS)


def fig3_high_ca(nodes: int = 2562, refine: bool = False, store: Path | str | None = None) -> Iterator[Row]:
    """Paper Fig. 3(b), §III D: at a/ℓ = 1.1, Ca = 0.1 only SK has a steady state.

    A steady state counts if it is resolved (:func:`verdict`): with ``refine`` each steady run is
    continued on the next icosphere level (4× the nodes; the NH one takes hours here) and its
    front-tip stretch compared; a finer run already in the store is used either way.
    """
    runs = RunStore(store)
    for law in ("sk", "nh"):
        o = runs.get(Case(law, 1.1, 0.1, nodes=nodes))
        finer = runs.get(o.case.refined(), start=o) if refine and o.steady else runs.load(o.case.refined())
        o = replace(o, refined=finer if o.steady else None)
        history = o.summary.get("length_history")
        growth = f"; {length_growth(history)}" if history else ""
        checked = f"; not checked on {o.case.refined().nodes} nodes (refine=True)" if finer is None else \
            f"; {finer.case.nodes} nodes: steady={finer.steady}, tip stretch {finer.tip_stretch:.3g}"
        yield _row("fig3-high-ca", f"{law.upper()} resolved steady state (1 = yes) at a/ℓ=1.1, Ca=0.1",
                   float(verdict(o) == "s"), 1.0 if law == "sk" else 0.0,
                   f"{_note(o)}, tip stretch {o.tip_stretch:.3g}{checked}; {o.summary['reason']}{growth}")


VERDICTS = {"s": "steady", "e": "continuous elongation", "g": "still growing at the time limit",
            "u": "still changing at the time limit, not growing", "f": "run failed (wall crossed, fold)",
            "r": "steady on its mesh, but not on the finer one or with another tip stretch (held by the mesh)"}
"""The letters :func:`verdict` gives a run, as the Ca_max rows list them."""

TIP_TOLERANCE = 0.1
"""Largest relative change of the front-tip stretch under one refinement for a steady NH state to
count as resolved. Below Ca_max the tip stretch converges (tube, a/ℓ 1.1, Ca 0.0642: 2.819 → 2.807
from 65 to 129 meridian nodes); near and above it the mesh sets it (Ca 0.0671: 5.71 → 3.69; square,
Ca 0.1: 4.0 → 6.3 → 12.1 from 642 to 10242 nodes), because the NH isotropic tension cannot exceed
G_s (:func:`~capsulekit.observables.tip_stretch`)."""


def tip_converged(o: Outcome, finer: Outcome) -> bool:
    """Whether the steady ``o`` is resolved: ``finer`` (the case one resolution finer) is steady too,
    with a front-tip stretch within :data:`TIP_TOLERANCE` of ``o``'s."""
    return o.steady and finer.steady and abs(finer.tip_stretch / o.tip_stretch - 1.0) <= TIP_TOLERANCE


def verdict(o: Outcome) -> str:
    """One letter of :data:`VERDICTS` for a run, from its steady flag, its stop reason and, where it
    was checked (:attr:`Outcome.refined`), its refinement."""
    if o.steady:
        return "r" if o.refined is not None and not tip_converged(o, o.refined) else "s"
    reason = o.summary.get("reason", "")
    if reason.startswith("run failed"):
        return "f"
    if "continuous elongation" in reason:
        return "e"
    return "g" if "still growing" in reason else "u"


def bracket_runs(outcomes: list[Outcome]) -> str:
    """The runs of a bracket as "0.07s, 0.105f, ..." (:data:`VERDICTS`), with the front-tip stretch
    of each steady one, and its refinement's where checked: "0.0642s(λ 2.82/2.81)"."""
    def tip(o: Outcome) -> str:
        if not o.steady:
            return ""
        finer = f"/{o.refined.tip_stretch:.3g}" if o.refined is not None and o.refined.steady else ""
        return f"(λ {o.tip_stretch:.3g}{finer})"

    return ", ".join(f"{o.case.capillary_number:g}{verdict(o)}{tip(o)}" for o in outcomes)


def bracket_cost(outcomes: list[Outcome]) -> str:
    """The wall time of a bracket's runs and their refinements, "123 s of runs"."""
    runs = outcomes + [o.refined for o in outcomes if o.refined is not None]
    return f"{sum(o.summary['wall_time_s'] for o in runs):.0f} s of runs"


def bracket_ca_max(size_ratio: float, geometry: str, *, nodes: int = 642, guess: float = 0.1,
                   precision: float = 0.1, wall_element_size: float = MESH_DEFAULTS["element_size"],
                   solver: str = "3d", refine: bool = False,
                   store: Path | str | None = None) -> tuple[float, float, list[Outcome]]:
    """Bracket Ca_max, the largest Ca with an NH steady state, between a steady Ca and a larger one
    without steady state, to a relative width ``precision``.

    From ``guess``, Ca is multiplied (steady) or divided (not) by 1.5 until both kinds are found,
    then the bracket is bisected; every run starts from rest, as the paper's. ``solver``
    "axisymmetric" (circular tube only) brackets with the meridian solver (``nodes`` meridian nodes).
    ``refine``: a steady run counts only if it is resolved (:func:`tip_converged`: the case one
    resolution finer, continued from it, keeps its front-tip stretch), else its verdict is "r".
    Returns (lower, upper, the runs made, each with its ``refined`` run where checked).
    """
    runs, outcomes = RunStore(store), []

    def steady(ca: float) -> bool:
        o = runs.get(Case("nh", size_ratio, round(ca, 5), geometry, nodes, wall_element_size, solver))
        if refine and o.steady:
            o = replace(o, refined=runs.get(o.case.refined(), start=o))
        outcomes.append(o)
        return verdict(o) == "s"

    lower = upper = None
    ca = guess
    while lower is None or upper is None:
        if steady(ca):
            lower, ca = ca, ca * 1.5
        else:
            upper, ca = ca, ca / 1.5
        if lower is not None and upper is not None and lower > upper:  # not monotone: report as is
            break
    assert lower is not None and upper is not None
    while (upper - lower) / lower > precision:
        mid = 0.5 * (lower + upper)
        lower, upper = (mid, upper) if steady(mid) else (lower, mid)
    return lower, upper, outcomes


CA_MAX_GUESS = {0.9: 0.24, 1.0: 0.15, 1.1: 0.07, 1.2: 0.05}
"""First Ca of each bracket, near the expected Ca_max so that a bracket takes few runs (any guess
gives a valid bracket). The tube's and the square's brackets start from the same guess."""

SQUARE_CA_MAX_NODES = {0.9: 2562, 1.0: 2562, 1.1: 2562, 1.2: 2562}
"""Capsule nodes of the square-channel brackets, checked on 10242 (``refine``): a 642-node tip moves
by 8–35 % under refinement already at λ_tip ≈ 2–2.4, a resolved 2562-node one by 1–2 % (a/ℓ 1.1,
Ca 0.07; 1.0, 0.1); 642 nodes do not carry the films at a/ℓ 1.2 either."""

TUBE_CA_MAX_NODES = 65
"""Meridian nodes of the tube brackets (axisymmetric solver; 0.13 % on L at a/ℓ = 1.1 against 129)."""


def ca_max_case(size_ratio: float, geometry: str) -> Case:
    """The NH case, at Ca = 0, that the Fig. 4 brackets of one size and channel vary in Ca: the square
    by the 3D solver (:data:`SQUARE_CA_MAX_NODES`), the tube by the axisymmetric one."""
    if geometry == "circular":
        return Case("nh", size_ratio, 0.0, "circular", TUBE_CA_MAX_NODES, solver="axisymmetric")
    return Case("nh", size_ratio, 0.0, "square", SQUARE_CA_MAX_NODES.get(size_ratio, 2562))


def ca_max(size_ratios: tuple[float, ...] = (0.9, 1.0, 1.1, 1.2), precision: float = 0.05,
           refine: bool = True, store: Path | str | None = None) -> Iterator[Row]:
    """Paper Fig. 4: Ca_max(a/ℓ) of NH capsules, square channel (3D solver) against a tube of radius ℓ
    (axisymmetric solver), each bracketed to a relative width ``precision`` (:func:`bracket_ca_max`),
    every steady run checked one resolution finer with ``refine`` (in 3D 4× the nodes, continued
    from the steady state: 5–30 min a run at 2562 nodes here, hours at 10242)."""
    for a in size_ratios:
        brackets = {}
        for geometry in ("square", "circular"):
            template = ca_max_case(a, geometry)
            lo, hi, outcomes = bracket_ca_max(a, geometry, nodes=template.nodes, guess=CA_MAX_GUESS.get(a, 0.1),
                                              precision=precision, solver=template.solver, refine=refine,
                                              store=store)
            brackets[geometry] = (lo, hi)
            resolution = f"{template.nodes} meridian nodes (axisymmetric)" if template.solver == "axisymmetric" \
                else f"{template.nodes} nodes, wall {template.wall_element_size:g}ℓ over L_t = {template.wall_half_length:g}ℓ"
            yield _row("ca-max", f"Ca_max {geometry} at a/ℓ={a}, bracket midpoint", 0.5 * (lo + hi), None,
                       f"[{lo:.4g}, {hi:.4g}] from runs {bracket_runs(outcomes)}, {resolution}"
                       f"{', tip stretch checked one resolution finer' if refine else ''}; {bracket_cost(outcomes)}")
        (slo, shi), (clo, chi) = brackets["square"], brackets["circular"]
        yield _row("ca-max", f"square minus circular Ca_max at a/ℓ={a}", 0.5 * (slo + shi - clo - chi), None,
                   "paper: > 0 (corners)" + ("; brackets overlap" if slo < chi and clo < shi else ""))


def fig9_pairs(nodes: int = 2562, store: Path | str | None = None) -> Iterator[Row]:
    """Paper Fig. 9: NH and SK cases fitted to the same recorded profiles give nearly the same profile."""
    runs = RunStore(store)
    for nh_case, sk_case in ((Case("nh", 0.90, 0.08, nodes=nodes), Case("sk", 0.90, 0.17, nodes=nodes)),
                             (Case("nh", 1.10, 0.03, nodes=nodes), Case("sk", 1.09, 0.05, nodes=nodes))):
        yield from compare_profiles("fig9-pairs", runs.get(nh_case), runs.get(sk_case))


def apparent_radius(nodes: int = 2562, store: Path | str | None = None) -> Iterator[Row]:
    """§III E: a_app = (3ℓS/2π)^(1/3) against a, for a small (0.9) and the largest (1.2) capsule."""
    runs = RunStore(store)
    for a, ca, paper in ((0.9, 0.08, "≈ 17 % (small capsules)"), (1.2, 0.03, "< 10 % (largest)")):
        o = runs.get(Case("nh", a, ca, nodes=nodes))
        yield _row("apparent-radius", f"a_app/a − 1 at a/ℓ={a}, NH Ca={ca}", o.summary["a_app"] / a - 1.0, None,
                   f"paper: {paper}; {_note(o)}")


def overlay_figure(first: Outcome, second: Outcome, path: Path | str) -> Path:
    """The paper-style overlay of two stored runs (profile and xy section, walls drawn) as a PNG;
    both must be in the same channel with the same wall mesh."""
    from capsulekit.output.figures import profile_figure, save_figure
    from capsulekit.output.snapshot import take_snapshot

    wall = first.case.simulation().capsule_flow().wall  # both runs share the channel and its mesh

    def snapshot(o: Outcome):
        sim = o.case.simulation()
        return take_snapshot(sim.capsule_flow(wall), o.summary["time"], o.mesh, size_ratio=o.case.size_ratio,
                             initial_volume=sim.initial_mesh().volume)

    def label(o: Outcome) -> str:
        state = "" if o.steady else f", no steady state (last shape, tV/ℓ={o.summary['time']:.1f})"
        bending = f" k_b={o.case.bending_modulus:g}" if o.case.bending_modulus else ""
        return f"{o.case.law.upper()} Ca={o.case.capillary_number:g} a/ℓ={o.case.size_ratio:g}{bending}{state}"

    fig = profile_figure(snapshot(first), first.case.simulation().description(), label=label(first),
                         compare=[(label(second), snapshot(second))])
    return save_figure(fig, path)


def paper_figures(store: Path | str, folder: Path | str, *, nodes: int = 2562,
                  ca_max_sizes: tuple[float, ...] = (0.9, 1.0, 1.1, 1.2)) -> list[Path]:
    """Overlay PNGs of the stored Fig. 3 (and ``fig3-bending``) and Fig. 9 runs (only those already in
    ``store``), and the Ca_max chart of the stored brackets (:func:`ca_max_case`), into ``folder``;
    returns the files written."""
    from capsulekit.output.figures import save_figure

    runs, folder = RunStore(store), Path(folder)
    folder.mkdir(parents=True, exist_ok=True)

    def stored(case: Case) -> bool:
        return (Path(store) / f"{case.key}.json").exists()

    pairs = {f"fig3_ca{ca:g}": (Case("nh", 1.1, ca, nodes=nodes), Case("sk", 1.1, ca, nodes=nodes))
             for ca in (0.01, 0.05)}
    pairs.update({f"{name}_kb{FIG3_BENDING_MODULUS:g}": (with_bending(a), with_bending(b))
                  for name, (a, b) in list(pairs.items())})
    pairs["fig3b_ca0.1"] = (Case("sk", 1.1, 0.1, nodes=nodes), Case("nh", 1.1, 0.1, nodes=nodes))
    pairs["fig9a"] = (Case("nh", 0.90, 0.08, nodes=nodes), Case("sk", 0.90, 0.17, nodes=nodes))
    pairs["fig9b"] = (Case("nh", 1.10, 0.03, nodes=nodes), Case("sk", 1.09, 0.05, nodes=nodes))
    written = [overlay_figure(runs.get(a), runs.get(b), folder / f"{name}.png")
               for name, (a, b) in pairs.items() if stored(a) and stored(b)]
    brackets = {geometry: {a: stored_ca_max_runs(store, ca_max_case(a, geometry)) for a in ca_max_sizes}
                for geometry in ("square", "circular")}
    if any(runs for by_size in brackets.values() for runs in by_size.values()):
        written.append(save_figure(ca_max_chart(brackets), folder / "fig4_ca_max.png"))
        written.append(save_figure(tip_stretch_chart(tip_series(store, ca_max_sizes)), folder / "fig4_tip_stretch.png"))
    return written


def tip_series(store: Path | str, sizes: tuple[float, ...]) -> dict[float, dict[str, list[tuple[float, float, bool]]]]:
    """The stored front-tip stretches of the Fig. 4 brackets and of their cases one resolution finer,
    per a/ℓ and "channel, resolution" (:func:`tip_stretch_chart`)."""
    out: dict[float, dict[str, list[tuple[float, float, bool]]]] = {}
    for a in sizes:
        out[a] = {}
        for geometry, name in (("square", "square"), ("circular", "tube")):
            coarse = ca_max_case(a, geometry)
            unit = " meridian nodes" if coarse.solver == "axisymmetric" else " nodes"
            for case in (coarse, coarse.refined()):
                out[a][f"{name}, {case.nodes}{unit}"] = stored_tip_stretches(store, case)
    return out


def stored_ca_max_runs(store: Path | str, template: Case) -> list[tuple[float, bool | None]]:
    """(Ca, steady) of every stored run that differs from ``template`` only in Ca, sorted by Ca.
    steady is True for a steady run whose case one resolution finer is stored and keeps its tip
    stretch (:func:`tip_converged`), None for a steady run not so checked, False otherwise (no
    steady state, or one held by the mesh)."""
    runs, found = RunStore(store), []
    pattern = template.key.replace(f"-ca{template.capillary_number:.5f}-", "-ca*-")
    for path in Path(store).glob(f"{pattern}.json"):
        summary = json.loads(path.read_text())
        ca, state = summary["case"]["capillary_number"], None if summary["steady"] else False
        case = replace(template, capillary_number=ca)
        finer = runs.load(case.refined()) if summary["steady"] else None
        coarse = runs.load(case) if finer is not None else None
        if coarse is not None and finer is not None:
            state = tip_converged(coarse, finer)
        found.append((ca, state))
    return sorted(found)


def stored_tip_stretches(store: Path | str, template: Case) -> list[tuple[float, float, bool]]:
    """(Ca, front-tip stretch, steady) of every stored run that differs from ``template`` only in Ca
    (:attr:`Outcome.tip_stretch`), sorted by Ca; runs that failed before a step are left out."""
    runs, found = RunStore(store), []
    for ca, _ in stored_ca_max_runs(store, replace(template, nodes=template.nodes)):
        o = runs.load(replace(template, capillary_number=ca))
        if o is not None and not (o.summary.get("failed") and not o.summary.get("length_history")):
            found.append((ca, o.tip_stretch, o.steady))
    return found


def tip_stretch_chart(series: dict[float, dict[str, list[tuple[float, float, bool]]]]):
    """The NH front-tip stretch against Ca, one panel per a/ℓ, one line per channel and resolution
    (``series[a]["channel, resolution"]`` from :func:`stored_tip_stretches`, per channel the coarse
    resolution first: solid, the finer dashed; filled: steady). Below Ca_max the lines
    of one channel agree; where the tip is held by the mesh they part (Fig. 3b, Fig. 4)."""
    from matplotlib.figure import Figure

    sizes = sorted(series)
    fig = Figure(figsize=(3.2 * len(sizes), 3.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(sizes), sharey=True))
    for ax, a in zip(axes, sizes):
        seen: set[str] = set()
        for label, points in series[a].items():  # "channel, resolution": per channel the coarse one first
            channel = label.split(",")[0]
            marker, line = ("s", "--") if channel in seen else ("o", "-")
            seen.add(channel)
            if not points:
                continue
            colour = "C1" if channel == "tube" else "C0"
            ca, tip, _ = zip(*points)
            ax.plot(ca, tip, line, color=colour, alpha=0.6, label=label)
            for c, t, ok in points:
                ax.plot(c, t, marker, color=colour, markersize=4, markerfacecolor=colour if ok else "none")
        ax.set(xlabel=r"$Ca$", title=rf"$a/\ell = {a:g}$", yscale="log")
        ax.grid(True, which="both", alpha=0.3)
        if any(series[a].values()):
            ax.legend(fontsize="xx-small", loc="upper left")
    axes[0].set_ylabel(r"front-tip stretch $\lambda$ (filled: steady)")
    return fig


def ca_max_bracket(runs: list[tuple[float, bool | None]]) -> tuple[float, float] | None:
    """(largest steady Ca, smallest unsteady Ca above it) of (Ca, steady) runs (:func:`stored_ca_max_runs`);
    None without both. The lower end is the largest resolved steady run; without one, the largest
    unchecked steady run (None) below the smallest unsteady one: an unchecked run above a run held
    by the mesh or without steady state says nothing."""
    resolved = [ca for ca, ok in runs if ok is True]
    unsteady = [ca for ca, ok in runs if ok is False]
    if not resolved:
        resolved = [ca for ca, ok in runs if ok is None and (not unsteady or ca < min(unsteady))]
    above = [ca for ca in unsteady if resolved and ca > max(resolved)]
    return (max(resolved), min(above)) if above else None


def ca_max_chart(brackets: dict[str, dict[float, list[tuple[float, bool | None]]]]):
    """Paper Fig. 4: per channel and a/ℓ, the (Ca, steady) runs of :func:`stored_ca_max_runs` (filled:
    steady and resolved, half-filled: steady, not checked under refinement, open: no steady state or
    held by the mesh) and the Ca_max bracket they give (bar, hatched where its lower end is
    unchecked; midpoints joined across a/ℓ)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.subplots()
    names = {"square": "square (3D)", "circular": "tube of radius ℓ (axisymmetric)"}
    for i, (geometry, by_size) in enumerate(brackets.items()):
        colour, shift = f"C{i}", 0.006 * (2 * i - 1)  # side by side at each a/ℓ
        sizes, mids = [], []
        for a, runs in sorted(by_size.items()):
            for ca, ok in runs:
                ax.plot(a + shift, ca, "o", color=colour, markersize=3.5, markerfacecolor="none" if ok is False
                        else colour, fillstyle="left" if ok is None else "full")
            bracket = ca_max_bracket(runs)
            if bracket is not None:
                checked = dict(runs)[bracket[0]] is True
                ax.plot([a + shift] * 2, bracket, color=colour, linewidth=4, alpha=0.5 if checked else 0.25,
                        linestyle="-" if checked else (0, (1, 1)))
                sizes.append(a + shift)
                mids.append(0.5 * sum(bracket))
        ax.plot(sizes, mids, "-", color=colour, label=f"{names.get(geometry, geometry)}: Ca_max bracket")
    ax.set(xlabel=r"$a/\ell$", ylabel=r"$Ca$", title="NH: largest Ca with a steady state (paper Fig. 4)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", title="filled: steady, resolved; half: steady, unchecked; open: not",
              title_fontsize="x-small")
    return fig
