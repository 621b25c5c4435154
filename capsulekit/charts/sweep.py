"""Sweeps: every grid point of a chart run on an executor, continued along its row, resumable.

The grid is run row by row (one a/ℓ per row): a row is a chain in increasing Ca, each case started
from the steady shape of the one before it (continuation: a steady neighbour is much closer to the
new steady state than the sphere is), the first from the first case of the row below with its volume
rescaled (:func:`rescaled_start`), or from rest every :data:`ROW_CHAIN` rows. Rows then run side by
side, as many at once as the executor has workers. The driver submits the next case of a chain when its predecessor
ends, so any ``concurrent.futures`` executor works: local processes by default
(:class:`~concurrent.futures.ProcessPoolExecutor`, spawned), or a dask.distributed cluster's
(``Client(address).get_executor()``), which then schedules the chains' cases on its workers.

A sweep may instead be **seeded** by another chart on the same mesh (:func:`seed_shapes`): every grid
point where the seed has a steady state starts from the seed's shape there — the way to build the
members of a family (a prestress α, a K_s/G_s) from the paper's chart, each case a small step in the
extra parameter — and all of them run side by side; the points where the seed has none are recorded
as ``skipped``, so a seeded chart covers its seed's steady domain (a family's interpolation needs
every member steady at a point anyway, :mod:`capsulekit.charts.family`) — unless the seed is used
only up to a Ca (``seed_up_to``): then each row goes on beyond it as a chain from its last seeded
case, the way to start a chart of another law from one whose small-Ca shapes are alike (the
Skalak chart from the neo-Hookean one: the two laws agree to first order in the strain, and NH has
no steady state above its Ca_max). A square chart seeds a
rectangular one of the same ℓ (and back, or another W/h): its shapes are stretched across the section
into the other channel (:func:`stretched_to_section`).

Each finished case is written to the journal at once (atomically), and the chart file is rewritten
(atomically) after it: a sweep killed at any moment and run again recomputes nothing finished. A
case with no steady state is stored with its outcome and last shape; the larger Ca of its row are
then recorded as ``skipped`` (:data:`STOPS_A_ROW`: NH above Ca_max) rather than run for minutes
each — unless the row has had no steady case yet and only a few wall contacts
(:data:`LEADING_CONTACTS`); a case that raises is stored as ``error`` with its text and its row goes
on from rest.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import cast

import numpy as np

from capsulekit._typing import Array
from capsulekit.charts.cases import OBSERVABLES, PROFILE_POINTS, CaseResult, run_case, tip_check_mode
from capsulekit.charts.chart import Chart, read_charts
from capsulekit.charts.family import SECTION_PARAMETER, SECTIONS, chart_parameter
from capsulekit.charts.spec import ChartSpec
from capsulekit.charts.store import (
    ChartFileError,
    journal_folder,
    read_group,
    read_journal,
    results_from_group,
    write_chart,
    write_journal_entry,
)
from capsulekit.dynamics import StopCriteria
from capsulekit.errors import ParameterError

log = logging.getLogger(__name__)

STOPS_A_ROW = ("no-steady-state", "wall-crossed", "unresolved")
"""Outcomes after which the larger Ca of the same row are not run (recorded as ``skipped``): no steady
state, a capsule that reached the wall (the film closes: in the tube, how NH fails above Ca_max), or a
steady state held by the mesh (:func:`~capsulekit.charts.cases.run_case`) — but see
:data:`LEADING_CONTACTS`."""

LEADING_CONTACTS = 3
"""A row whose first cases reach the wall before any is steady goes on to larger Ca until this many have:
a capsule too large for the channel at the smallest Ca (one that cannot add area, e.g. Evans–Skalak at
K_s/G_s 20, a/ℓ 1.1, Ca 0.005) presses on the wall where a larger Ca would stretch it away from it."""


ROW_CHAIN = 4
"""Rows per chain of row starts: the first case of a row is continued from the first case of the row
below (:func:`rescaled_start`) except in every ``ROW_CHAIN``-th row, which starts from rest, so that
that many rows can begin at once on a sweep's workers. Fixed, not taken from the executor, so that a
chart does not depend on where it was built."""

STOP_POLL_S = 0.5
"""How often a waiting sweep looks at its stop event, s."""


def rescaled_start(shape: Array, size_ratio: float, new_size_ratio: float) -> Array:
    """A steady shape of a capsule of ``size_ratio`` made a start for one of ``new_size_ratio``: stretched
    along the channel axis z about its mean z by (a′/a)³, which gives it the new capsule's volume and
    keeps its cross-section (so it fits the channel as the old one did); a 3D surface ``(n, 3)`` or an
    axisymmetric meridian ``(n, 2)`` (z, r)."""
    points = np.array(shape, dtype=float)
    axis = 2 if points.shape[1] == 3 else 0
    z = points[:, axis]
    points[:, axis] = z.mean() + (new_size_ratio / size_ratio) ** 3 * (z - z.mean())
    return points


@dataclass(frozen=True)
class SweepProgress:
    """What a sweep reports after each case: counts, the running cost and the case that ended."""

    done: int
    failed: int
    remaining: int
    seconds_per_case: float
    last: CaseResult | None


@contextmanager
def executor_for(workers: int = 2, scheduler: str | None = None) -> Iterator[Executor]:
    """Local worker processes (spawned, ``workers`` of them), or the executor of the dask.distributed
    cluster at ``scheduler`` (``tcp://HOST:PORT``), closed on exit. Left by an exception (an interrupt,
    SIGTERM turned into one by the CLI), the local workers are terminated at once rather than waited
    for: their cases are lost, the journal keeps every finished one, and no orphan keeps computing."""
    if scheduler is None:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
        try:
            yield pool
        except BaseException:
            processes = list((getattr(pool, "_processes", None) or {}).values())  # no public handle before 3.14
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()
            for process in processes:
                process.join(timeout=10)
            raise
        pool.shutdown(wait=True)
        return
    from distributed import Client

    with Client(scheduler) as client:
        yield client.get_executor(pure=False)


def _not_run(index: tuple[int, int], reason: str) -> CaseResult:
    nan = np.full((PROFILE_POINTS, 2), np.nan)
    return CaseResult(index, "skipped", f"not run: {reason}", dict.fromkeys(OBSERVABLES, np.nan), nan, nan.copy(), None)


def _skipped(index: tuple[int, int], blocker: CaseResult, spec: ChartSpec) -> CaseResult:
    ca = spec.capillary_numbers[blocker.index[1]]
    return _not_run(index, f"{blocker.outcome} at Ca = {ca:g} in this row ({blocker.reason})")


def seed_shapes(spec: ChartSpec, seed: Chart) -> dict[tuple[int, int], Array]:
    """The steady shapes of chart ``seed`` at the grid points of ``spec``, by index of ``spec``'s grid.

    Grid points are matched by value (to 1e-9), so the seed's grid may be larger. The seed must be a
    chart of the same channel, solver and resolution (the shapes are node arrays of the same mesh);
    its law and physics may differ — that is the point of it. A seed's shapes are carried into
    ``spec``'s section (:func:`stretched_to_section`) and moved to its depth offset.

    Raises
    ------
    ParameterError
        A seed on another mesh or channel, or one with no steady state on this grid.
    """
    if not _on_mesh_of(seed, spec, across_sections=True):
        theirs = {k: seed.attrs.get(k) for k in _mesh(spec)}
        raise ParameterError(f"the seed chart {seed.key} is on another mesh or channel ({theirs}) than "
                             f"{spec.key} ({_mesh(spec)})")
    if "shape" not in seed.data:
        raise ParameterError(f"the seed chart {seed.key} stores no steady shapes")
    shapes = {}
    for i, a in enumerate(spec.size_ratios):
        ii = np.flatnonzero(np.abs(seed.size_ratios - a) < 1e-9)
        for j, ca in enumerate(spec.capillary_numbers):
            jj = np.flatnonzero(np.abs(seed.capillary_numbers - ca) < 1e-9)
            if ii.size and jj.size and seed.steady[ii[0], jj[0]]:
                shape = np.array(seed.data["shape"][ii[0], jj[0]], dtype=float)
                shape = stretched_to_section(shape, chart_parameter(seed, SECTION_PARAMETER), spec.width_over_depth) \
                    if spec.geometry in SECTIONS else shape
                if spec.depth_offset or chart_parameter(seed, "depth_offset"):
                    shape[:, 0] += spec.depth_offset - chart_parameter(seed, "depth_offset")
                shapes[i, j] = shape
    if not shapes:
        raise ParameterError(f"the seed chart {seed.key} has no steady state on this chart's grid")
    return shapes


def find_seed(path: str | Path, spec: ChartSpec, key: str | None = None) -> Chart:
    """The chart of file ``path`` to seed ``spec``'s sweep with, checked (:func:`seed_shapes`): the one
    named ``key``, or else the only chart there on ``spec``'s mesh and channel (same geometry, solver,
    resolution and W/h) or, when there is none, the only one on its mesh in another square or
    rectangular section (:data:`SECTIONS`).

    Raises
    ------
    ChartFileError
        No such chart, or several without a ``key`` to choose (naming them).
    ParameterError
        The chart named cannot seed this one (another mesh, no steady state on this grid).
    """
    charts = read_charts(path)
    if key is not None:
        named = [c for c in charts if c.key == key]
        if not named:
            raise ChartFileError(f"no chart {key!r} in {path}; there is: {', '.join(c.key for c in charts) or 'none'}")
        seed_shapes(spec, named[0])
        return named[0]
    found = [c for c in charts if _on_mesh_of(c, spec)] or [c for c in charts if _on_mesh_of(c, spec, True)]
    if not found:
        raise ChartFileError(f"no chart in {path} is on the mesh of {spec.key} ({_mesh(spec)}); there is: "
                             f"{', '.join(c.key for c in charts) or 'none'}")
    if len(found) > 1:
        raise ChartFileError(f"{len(found)} charts in {path} could seed {spec.key} "
                             f"({', '.join(c.key for c in found)}): name one with --seed-key")
    seed_shapes(spec, found[0])
    return found[0]


def stretched_to_section(shape: Array, from_ratio: float, to_ratio: float) -> Array:
    """A capsule's nodes ``(n, 3)`` in a rectangular channel of W/h ``from_ratio`` (1: square) carried into
    one of W/h ``to_ratio`` with the same ℓ = √(Wh)/2: depth x and width y scaled by the ratio of the
    channels' half-depths √(from/to) and half-widths √(to/from), which keeps the volume and maps the one
    section onto the other (a start for a seeded sweep, not a steady state)."""
    scale = math.sqrt(to_ratio / from_ratio)
    out = np.array(shape, dtype=float)
    out[:, 0] /= scale
    out[:, 1] *= scale
    return out


def _mesh(spec: ChartSpec) -> dict:
    """What makes two charts' shapes node arrays of the same mesh in the same channel."""
    return {"geometry": spec.geometry, "solver": spec.solver, "nodes": spec.nodes,
            "width_over_depth": spec.width_over_depth}


def _on_mesh_of(chart: Chart, spec: ChartSpec, across_sections: bool = False) -> bool:
    """Whether ``chart``'s shapes are on ``spec``'s mesh in its channel (``across_sections``: or in a
    square or rectangular channel of another W/h when ``spec``'s is one, :data:`SECTIONS`)."""
    def same(a, b) -> bool:
        if isinstance(a, (int, float)) and isinstance(b, (int, float, np.number)):
            return abs(float(a) - float(b)) < 1e-9
        return a == b

    skip = ("geometry", "width_over_depth") if across_sections and spec.geometry in SECTIONS \
        and chart.attrs.get("geometry") in SECTIONS else ()
    return all(same(v, chart.attrs.get(k)) for k, v in _mesh(spec).items() if k not in skip)


def build_chart(spec: ChartSpec, path: str | Path, *, executor: Executor | None = None, workers: int = 2,
                threads: int = 1, continuation: bool = True, check_tips: str | bool = "auto",
                progress: Callable[[SweepProgress], None] | None = None,
                stop: threading.Event | None = None, seed: Chart | None = None,
                seed_up_to: float | None = None) -> dict[tuple[int, int], CaseResult]:
    """Run every grid point of ``spec`` not yet finished and store the chart in the HDF5 file ``path``.

    Parameters
    ----------
    spec
        The chart.
    path
        The chart file (created; its other charts are kept). Finished cases found in it or in its
        journal (``<path>.parts/``) are not run again.
    executor
        Where the cases run (any ``concurrent.futures.Executor``); None: ``workers`` local processes.
    threads
        BLAS and numba threads per case.
    continuation
        Start each case from its row's previous steady shape (False: every case from rest).
    check_tips
        What is done with strongly stretched steady tips: ``auto``, ``rerun``, ``flag`` or ``off``
        (:func:`~capsulekit.charts.cases.tip_check_mode`, :func:`~capsulekit.charts.cases.run_case`).
    progress
        Called after each case with a :class:`SweepProgress`.
    stop
        Once set, the sweep ends within half a second as if interrupted (:class:`KeyboardInterrupt`;
        the running cases are cancelled, the finished ones kept).
    seed
        Start every case from this chart's steady shape at the same grid point (:func:`seed_shapes`;
        the module docstring), instead of the row's chain; resuming needs the same seed.
    seed_up_to
        Seed only the cases of Ca ≤ this, and run each row's larger Ca (and any point the seed has no
        steady state at) as a chain from its previous case (None: seed every point the seed covers and
        skip the others).

    Returns
    -------
    Every case of the grid by index, ``skipped`` ones included.
    """
    path = Path(path)
    check_tips = tip_check_mode(spec, check_tips)
    journal = journal_folder(path, spec)
    results: dict[tuple[int, int], CaseResult] = {}
    if path.exists():
        try:
            results.update(results_from_group(read_group(path, spec.key), spec))
        except Exception as err:  # noqa: BLE001 -- a missing chart or another file: its cases run
            log.info("no finished cases of %s in %s (%s)", spec.key, path, err)
    if seed_up_to is not None and (seed is None or not seed_up_to > 0):
        raise ParameterError(f"seed_up_to needs a seed chart and a positive Ca (got {seed_up_to}"
                             f"{'' if seed is not None else ' and no seed'})")
    seeds = None if seed is None else seed_shapes(spec, seed)
    if seeds is not None and seed_up_to is not None:
        seeds = {ij: s for ij, s in seeds.items() if spec.capillary_numbers[ij[1]] <= seed_up_to * (1 + 1e-9)}
    results.update(read_journal(journal, spec))
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    provenance = {"criteria": asdict(cast(StopCriteria, spec.simulation(spec.size_ratios[0], spec.capillary_numbers[0]).criteria)),
                  "continuation": continuation, "check_tips": check_tips, "sweep_started": started,
                  "steady": spec.steady}
    if seed is not None:
        provenance["seed"] = seed.key
        if seed_up_to is not None:
            provenance["seed_up_to"] = seed_up_to
    if executor is None:
        with executor_for(workers) as pool:
            return _drive(spec, path, journal, results, pool, (threads, check_tips),
                          (continuation, seeds, seed_up_to is not None), provenance, progress, stop)
    return _drive(spec, path, journal, results, executor, (threads, check_tips),
                  (continuation, seeds, seed_up_to is not None), provenance, progress, stop)


def _drive(spec, path, journal, results, executor, options, starts, provenance, progress, stop):
    continuation, seeds, chains_beyond_seeds = starts
    n_a, n_ca = spec.shape
    cursor = [0] * n_a  # next Ca index of each row
    running: dict[Future, tuple[int, int]] = {}
    costs = [r.wall_time_s for r in results.values() if r.outcome not in ("skipped",)]
    total = n_a * n_ca

    def advance(i: int) -> None:
        """Submit row i's next unfinished case (recording skipped ones), if any."""
        while cursor[i] < n_ca:
            j = cursor[i]
            cursor[i] += 1
            previous = results.get((i, j - 1)) if j > 0 else None
            if (i, j) in results:
                continue
            if seeds is not None and (i, j) in seeds:  # every seeded case of the row at once
                future = executor.submit(run_case, spec, (i, j), seeds[i, j], (i, j), *options)
                running[future] = (i, j)
                continue
            if seeds is not None and not chains_beyond_seeds:  # the others not run
                results[i, j] = _not_run((i, j), f"the seed chart {provenance['seed']} has no steady state here")
                write_journal_entry(journal, spec, results[i, j])
                continue
            if seeds is not None and j > 0 and previous is None:  # beyond the seeded cases: wait for the chain
                cursor[i] = j
                return
            if previous is not None and _ends_row(results, i, j):
                blocker = previous if previous.outcome != "skipped" else _blocker(results, i, j)
                results[i, j] = _skipped((i, j), blocker, spec)
                write_journal_entry(journal, spec, results[i, j])
                continue
            start, shape = (previous, previous.shape) if continuation and previous is not None and previous.steady \
                else (None, None)
            if continuation and j == 0 and i % ROW_CHAIN != 0:
                below = results.get((i - 1, 0))
                if below is None:  # wait for the row below: advance(i) is called again when it ends
                    cursor[i] = 0
                    return
                if below.steady:
                    start, shape = below, rescaled_start(below.shape, spec.size_ratios[i - 1], spec.size_ratios[i])
            future = executor.submit(run_case, spec, (i, j), shape, None if start is None else start.index, *options)
            running[future] = (i, j)
            return

    try:
        for i in range(n_a):
            advance(i)
        if len(results) > 0 and not running:
            write_chart(path, spec, results, provenance=provenance)
        while running:
            finished, _ = wait(list(running), timeout=STOP_POLL_S, return_when=FIRST_COMPLETED)
            if stop is not None and stop.is_set():
                raise KeyboardInterrupt
            if not finished:
                continue
            for future in finished:
                i, j = running.pop(future)
                result = future.result()
                results[i, j] = result
                write_journal_entry(journal, spec, result)
                costs.append(result.wall_time_s)
                log.info("%s a/ℓ %g Ca %g: %s in %.1f s", spec.key, spec.size_ratios[i], spec.capillary_numbers[j],
                         result.outcome, result.wall_time_s)
                advance(i)
                if j == 0 and i + 1 < n_a and cursor[i + 1] == 0:
                    advance(i + 1)
            write_chart(path, spec, results, provenance=provenance)
            if progress is not None:
                failed = sum(r.outcome in ("error", "diverged") for r in results.values())
                progress(SweepProgress(done=len(results), failed=failed, remaining=total - len(results),
                                       seconds_per_case=float(np.mean(costs)) if costs else float("nan"),
                                       last=results[i, j]))
    except BaseException:
        for future in running:
            future.cancel()
        raise
    write_chart(path, spec, results, provenance=provenance)
    shutil.rmtree(journal, ignore_errors=True)  # everything is in the file now
    if journal.parent.is_dir() and not any(journal.parent.iterdir()):
        journal.parent.rmdir()
    return results


def _ends_row(results: dict[tuple[int, int], CaseResult], i: int, j: int) -> bool:
    """Whether case (i, j − 1), finished, keeps row i's larger Ca from running (:data:`STOPS_A_ROW`,
    :data:`LEADING_CONTACTS`)."""
    previous = results[i, j - 1]
    if previous.outcome == "skipped":
        return True
    if previous.outcome not in STOPS_A_ROW:
        return False
    if previous.outcome != "wall-crossed":
        return True
    before = [results[i, k] for k in range(j)]
    return any(r.steady for r in before) or sum(r.outcome == "wall-crossed" for r in before) >= LEADING_CONTACTS


def _blocker(results: dict[tuple[int, int], CaseResult], i: int, j: int) -> CaseResult:
    """The case whose missing steady state skipped (i, j): the last run case before it in its row."""
    for k in range(j - 1, -1, -1):
        if results[i, k].outcome != "skipped":
            return results[i, k]
    raise KeyError((i, j))
