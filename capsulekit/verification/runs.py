"""Stored steady runs of the verification cases: a :class:`Case` is one run, a :class:`RunStore` keeps
its :class:`Outcome` in a folder (``--store DIR``) so that an interrupted sweep resumes.
"""

from __future__ import annotations

import json
import logging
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
from capsulekit.geometry.shapes import sphere_of_nodes
from capsulekit.laws.registry import get_law
from capsulekit.observables import (
    tip_stretch,
)
from capsulekit.output._atomic import atomic_write
from capsulekit.simulation import Simulation

log = logging.getLogger(__name__)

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
        return sphere_of_nodes(self.nodes).with_points(points)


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
    def note(self) -> str:
        """The run in a few words, for a validation row's note: nodes, steady, time, seconds."""
        s = self.summary
        return f"{self.case.nodes} nodes, steady={s['steady']} at t={s['time']:.1f}, {s['wall_time_s']:.0f} s"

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
        return tip_stretch(self.mesh, sphere_of_nodes(self.case.nodes, a))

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
