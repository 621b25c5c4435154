"""One grid point of a chart: its run, and what the chart keeps of it.

:func:`run_case` is the unit of work a sweep sends to a worker process (local or dask): a pure function
of its arguments (the spec, the grid point, the shape to start from) returning a :class:`CaseResult`
that holds only arrays and plain values, so that it pickles and is stored as it is. A physical failure
(no steady state, a crossed wall) is a result with its outcome; an exception inside the run is a result
with ``outcome = "error"`` and the error's text, so that a sweep records it and goes on.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, replace
from typing import cast

import numpy as np

from capsulekit._typing import Array
from capsulekit.axisym.observables import profile as meridian_profile
from capsulekit.axisym.solver import AxisymmetricResult
from capsulekit.charts.spec import ChartSpec
from capsulekit.errors import CapsulekitError, ParameterError, RunInterrupted
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.observables import TIP_CHECK_STRETCH, TIP_TOLERANCE, mid_plane_profile, widest_cross_section
from capsulekit.simulation import SimulationResult

OBSERVABLES = ("L", "Lp", "La", "a_app", "perimeter", "Lambda", "vo_over_V", "delta_p", "tip_stretch",
               "area", "volume_drift")
"""The summary keys a chart stores for every case (``summary.json``'s names, lengths over ℓ)."""

PROFILE_POINTS = 256
"""Points of the stored mid-plane profile and cross-section, equally spaced in arc length."""


@dataclass(frozen=True, eq=False)
class CaseResult:
    """What a chart keeps of one grid point.

    Attributes
    ----------
    index
        (i, j): position in the grid (a/ℓ index, Ca index).
    outcome, reason
        How the run ended (:mod:`capsulekit.outcomes`), or ``error`` with the exception's text.
    observables
        :data:`OBSERVABLES` of the final (steady, or last accepted) state; NaN where unavailable.
    profile, section
        Mid-plane (z, y) profile and widest (x, y) cross-section, ``(PROFILE_POINTS, 2)`` each, over ℓ,
        the profile starting at its front tip, counter-clockwise; NaN for an error.
    shape
        Final node positions (``(n, 3)``; ``(n, 2)`` meridian (z, r) for the axisymmetric solver), the
        start of a continued case.
    time, evaluations, wall_time_s
        Run time [ℓ/V], velocity evaluations and seconds of the run.
    start
        Grid index the run started from (continuation), or None from rest; in a seeded sweep the
        case's own index (the seed chart's shape there: the chart's provenance names the seed).
    """

    index: tuple[int, int]
    outcome: str
    reason: str
    observables: dict[str, float]
    profile: Array
    section: Array
    shape: Array | None
    time: float = math.nan
    evaluations: int = 0
    wall_time_s: float = 0.0
    start: tuple[int, int] | None = None

    @property
    def steady(self) -> bool:
        return self.outcome == "steady"


def resample_closed(polygon: Array, count: int = PROFILE_POINTS) -> Array:
    """A closed polygon ``(k, 2)`` resampled at ``count`` points equally spaced in arc length, starting
    at its point of largest first coordinate (the front tip of a (z, y) profile), counter-clockwise."""
    p = np.asarray(polygon, dtype=float)
    if np.array_equal(p[0], p[-1]):
        p = p[:-1]
    area2 = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    if area2 < 0:
        p = p[::-1]
    p = np.roll(p, -int(np.argmax(p[:, 0])), axis=0)
    loop = np.vstack([p, p[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(loop, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], count, endpoint=False)
    return np.column_stack([np.interp(t, s, loop[:, 0]), np.interp(t, s, loop[:, 1])])


def _curves(result: SimulationResult | AxisymmetricResult) -> tuple[Array, Array]:
    if isinstance(result, AxisymmetricResult):
        profile = meridian_profile(result.meridian)
        radius = float(result.meridian.sample(8)[:, 1].max())
        angle = np.linspace(0.0, 2 * np.pi, PROFILE_POINTS, endpoint=False)
        return resample_closed(profile), radius * np.column_stack([np.cos(angle), np.sin(angle)])
    return resample_closed(mid_plane_profile(result.mesh)), resample_closed(widest_cross_section(result.mesh))


def _blank(index: tuple[int, int], outcome: str, reason: str, start, wall_time_s: float) -> CaseResult:
    nan = np.full((PROFILE_POINTS, 2), np.nan)
    return CaseResult(index, outcome, reason, dict.fromkeys(OBSERVABLES, math.nan), nan, nan.copy(), None,
                      wall_time_s=wall_time_s, start=start)


TIP_CHECKS = ("auto", "rerun", "flag", "off")
"""How a chart treats a steady state whose front tip is stretched more than
:data:`~capsulekit.observables.TIP_CHECK_STRETCH` (:func:`run_case`)."""


def tip_check_mode(spec: ChartSpec, mode: str | bool) -> str:
    """The tip check ``mode`` resolved for ``spec``: ``auto`` is ``rerun`` for the axisymmetric solver
    and ``flag`` for the 3D one, whose next resolution (10242 nodes) costs about 20 times a case;
    True and False (the former flag) mean ``auto`` and ``off``."""
    mode = {True: "auto", False: "off"}.get(mode, mode) if isinstance(mode, bool) else mode
    if mode not in TIP_CHECKS:
        raise ParameterError(f"unknown tip check {mode!r}; choose from {list(TIP_CHECKS)}")
    if mode == "auto":
        return "rerun" if spec.solver == "axisymmetric" else "flag"
    return mode


def run_case(spec: ChartSpec, index: tuple[int, int], start_shape: Array | None = None,
             start: tuple[int, int] | None = None, threads: int = 1, check_tip: str | bool = "auto") -> CaseResult:
    """Run grid point ``index`` of ``spec`` (from ``start_shape``, the final shape of grid point
    ``start``, or from rest) with ``threads`` BLAS and numba threads; never raises but for an interrupt.

    A steady state whose front tip is stretched more than
    :data:`~capsulekit.observables.TIP_CHECK_STRETCH` may be a strain-softening tip the mesh holds up
    (docs/validation.md, "The front-tip stretch"). ``check_tip`` (:func:`tip_check_mode`) says what
    is done with it: ``rerun`` runs it again one resolution finer, continued from it, and unless that
    run is steady with a tip stretch within :data:`~capsulekit.observables.TIP_TOLERANCE` the case is
    ``unresolved`` (no steady state this chart can claim); ``flag`` calls it ``unresolved`` without the
    finer run (the chart claims only tips its resolution resolves); ``off`` keeps it steady.
    """
    mode = tip_check_mode(spec, check_tip)
    result = _run(spec, index, start_shape, start, threads)
    tip = result.observables["tip_stretch"]
    if not (mode != "off" and result.steady and tip > TIP_CHECK_STRETCH):
        return result
    if mode == "flag":
        return replace(result, outcome="unresolved",
                       reason=(f"{result.reason}; tip stretch {tip:.3g} > {TIP_CHECK_STRETCH:g} at {spec.nodes} "
                               f"nodes, not checked one resolution finer ('flag' tip check): unresolved"))
    finer = spec.refined()
    check = _run(finer, index, spec.refined_shape(cast(Array, result.shape)), index, threads)
    finer_tip = check.observables["tip_stretch"]
    resolved = check.steady and abs(finer_tip / tip - 1.0) <= TIP_TOLERANCE
    words = (f"tip stretch {tip:.3g} at {spec.nodes} nodes, {finer_tip:.3g} at {finer.nodes} "
             f"({check.outcome}, {check.wall_time_s:.0f} s)")
    return replace(result, outcome="steady" if resolved else "unresolved",
                   reason=(f"{result.reason}; {words}: resolved" if resolved else
                           f"steady on its mesh only: {words}, not within {TIP_TOLERANCE:.0%} (a tip held by the mesh)"),
                   wall_time_s=result.wall_time_s + check.wall_time_s)


def _run(spec: ChartSpec, index: tuple[int, int], start_shape: Array | None, start: tuple[int, int] | None,
         threads: int) -> CaseResult:
    from threadpoolctl import threadpool_limits

    t0 = time.perf_counter()
    i, j = index
    sim = spec.simulation(spec.size_ratios[i], spec.capillary_numbers[j])
    try:
        with threadpool_limits(limits=threads):
            _numba_threads(threads)
            first = None
            if start_shape is not None:
                first = (start_shape if sim.axisymmetric
                         else SurfaceMesh(np.asarray(start_shape), sim.reference_mesh().triangles))
            try:
                result = sim.run(start=first)
            except RunInterrupted:
                raise KeyboardInterrupt from None
            summary = result.summary()
            profile, section = _curves(result)
    except CapsulekitError as err:  # e.g. a start shape that crosses the wall, observables of a broken shape
        return _blank(index, "error", f"{type(err).__name__}: {err}", start, time.perf_counter() - t0)
    except Exception:  # noqa: BLE001 -- a bug: recorded with its traceback, the sweep goes on
        return _blank(index, "error", traceback.format_exc(limit=8), start, time.perf_counter() - t0)
    return CaseResult(index=index, outcome=summary["outcome"], reason=summary["reason"],
                      observables={k: float(summary.get(k, math.nan)) for k in OBSERVABLES},
                      profile=profile, section=section, shape=np.asarray(result.run.points, dtype=float),
                      time=float(result.run.time), evaluations=int(result.run.velocity_evaluations),
                      wall_time_s=time.perf_counter() - t0, start=start)


def _numba_threads(threads: int) -> None:
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
