"""Reproduction of the reference paper's model results (Hu et al. 2013, Fig. 3, 4, 9 and §III E).

Each case is a generator of validation rows (``capsulekit validate NAME``, see
:mod:`capsulekit.verification`) built on steady runs of :class:`~capsulekit.simulation.Simulation`.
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

from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

from capsulekit.geometry.channel_mesh import MESH_DEFAULTS
from capsulekit.observables import (
    TIP_TOLERANCE,
    corner_filling,
    mid_plane_profile,
    profile_distance,
    widest_cross_section,
)
from capsulekit.verification.rows import Row, row
from capsulekit.verification.runs import Case, Outcome, RunStore, length_growth


def compare_profiles(name: str, first: Outcome, second: Outcome) -> Iterator[Row]:
    """Rows comparing two steady profiles: RMS normal distance, L and L_p differences (over ℓ)."""
    label = f"{first.case.law.upper()}({first.case.capillary_number:g}, {first.case.size_ratio:g}) vs " \
            f"{second.case.law.upper()}({second.case.capillary_number:g}, {second.case.size_ratio:g})"
    distance = profile_distance(mid_plane_profile(first.mesh), mid_plane_profile(second.mesh))
    yield row(name, f"RMS profile distance/ℓ, {label}", distance, None, f"{first.case.nodes} nodes")
    for key in ("L", "Lp"):
        yield row(name, f"{key} difference/ℓ, {label}", first.summary[key] - second.summary[key], None,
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
            yield row(name, f"parachute (1: L_p/ℓ > {PARACHUTE_DEPTH:g}), {tag}",
                       float(o.summary["Lp"] > PARACHUTE_DEPTH), FIG3_PARACHUTES[ca, o.case.law],
                       f"L_p/ℓ {o.summary['Lp']:.4f}")
            yield row(name, f"L_p/ℓ, {tag}", o.summary["Lp"], None, o.note)
            yield row(name, f"L/ℓ, {tag}", o.summary["L"], None, o.note)
            yield row(name, f"corner filling (diagonal/axial extent), {tag}",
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
        yield row("fig3-high-ca", f"{law.upper()} resolved steady state (1 = yes) at a/ℓ=1.1, Ca=0.1",
                   float(verdict(o) == "s"), 1.0 if law == "sk" else 0.0,
                   f"{o.note}, tip stretch {o.tip_stretch:.3g}{checked}; {o.summary['reason']}{growth}")


VERDICTS = {"s": "steady", "e": "continuous elongation", "g": "still growing at the time limit",
            "u": "still changing at the time limit, not growing", "f": "run failed (wall crossed, fold)",
            "r": "steady on its mesh, but not on the finer one or with another tip stretch (held by the mesh)"}
"""The letters :func:`verdict` gives a run, as the Ca_max rows list them."""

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
            yield row("ca-max", f"Ca_max {geometry} at a/ℓ={a}, bracket midpoint", 0.5 * (lo + hi), None,
                       f"[{lo:.4g}, {hi:.4g}] from runs {bracket_runs(outcomes)}, {resolution}"
                       f"{', tip stretch checked one resolution finer' if refine else ''}; {bracket_cost(outcomes)}")
        (slo, shi), (clo, chi) = brackets["square"], brackets["circular"]
        yield row("ca-max", f"square minus circular Ca_max at a/ℓ={a}", 0.5 * (slo + shi - clo - chi), None,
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
        yield row("apparent-radius", f"a_app/a − 1 at a/ℓ={a}, NH Ca={ca}", o.summary["a_app"] / a - 1.0, None,
                   f"paper: {paper}; {o.note}")
