"""Charts (capsulekit.charts): the interpolator, the HDF5 store, resumable sweeps on local processes and
on dask, and the CLI verbs. The sweeps are tiny tube charts on the axisymmetric solver (13 meridian
nodes, about 1 s a case)."""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import capsulekit as ck
from capsulekit.charts import (
    OBSERVABLES,
    CaseResult,
    Chart,
    ChartFileError,
    ChartSpec,
    OutsideChartError,
    build_chart,
    read_charts,
    run_case,
)
from capsulekit.charts.store import journal_folder
from capsulekit.charts.sweep import rescaled_start
from capsulekit.cli import app

TINY = {"law": "nh", "geometry": "circular", "nodes": 13, "size_ratios": (0.8, 0.9),
        "capillary_numbers": (0.03, 0.06, 0.09)}
TINY_ARGS = ["chart", "build", "--law", "nh", "--geometry", "circular", "--nodes", "13", "--size-ratios", "0.8,0.9",
             "--ca", "0.03:0.09:0.03", "--workers", "2"]
CONTINUATION_TOLERANCE = {"L": 2e-3, "vo_over_V": 1e-3}  # relative, the issue's; L_p absolute 0.003ℓ below


def synthetic_chart(f, size_ratios, capillary_numbers, steady=None) -> Chart:
    """A chart whose every observable is f(a, Ca) on the grid (steady where ``steady`` says)."""
    a, ca = np.meshgrid(size_ratios, capillary_numbers, indexing="ij")
    steady = np.ones(a.shape, bool) if steady is None else steady
    values = np.where(steady, f(a, ca), np.nan)
    data = {"attrs": {"law": "nh", "geometry": "square", "solver": "3d", "nodes": 642, "law_parameters": "{}"},
            "size_ratio": np.asarray(size_ratios, float), "capillary_number": np.asarray(capillary_numbers, float),
            "steady": steady.astype(np.int8), "outcome": np.where(steady, b"steady", b"no-steady-state"),
            **{f"observables/{k}": values for k in OBSERVABLES}}
    return Chart.from_group(data, "synthetic")


def test_the_interpolator_is_exact_on_nodes_and_on_cubics_inside_the_domain():
    def cubic(a, ca):
        return 1 + a**3 - 2 * a * ca + 5 * ca**3 - ca**2 * a

    chart = synthetic_chart(cubic, [0.8, 0.85, 0.9, 1.0, 1.1, 1.2], [0.01, 0.03, 0.05, 0.08, 0.1, 0.14])
    for a in chart.size_ratios:
        for ca in chart.capillary_numbers:
            assert chart.interpolate("L", a, ca) == pytest.approx(cubic(a, ca), rel=1e-12)
    rng = np.random.default_rng(1)
    for a, ca in zip(rng.uniform(0.8, 1.2, 50), rng.uniform(0.01, 0.14, 50), strict=True):
        assert chart.interpolate("L", a, ca) == pytest.approx(cubic(a, ca), rel=1e-10)  # cubic in each direction


def test_outside_the_steady_domain_the_chart_says_where_the_domain_ends():
    steady = np.ones((3, 5), bool)
    steady[2, 3:] = False  # a/ℓ 1.1: no steady state above Ca 0.06
    chart = synthetic_chart(lambda a, ca: a + ca, [0.9, 1.0, 1.1], [0.02, 0.04, 0.06, 0.08, 0.10], steady)
    with pytest.raises(OutsideChartError, match=r"Ca 0.09 is above this chart's Ca_max ≈ 0.06 at a/ℓ 1.1"):
        chart.interpolate("L", 1.1, 0.09)
    with pytest.raises(OutsideChartError, match=r"Ca 0.01 is below"):
        chart.interpolate("L", 1.0, 0.01)
    with pytest.raises(OutsideChartError, match=r"a/ℓ 1.3 is outside this chart's a/ℓ range \[0.9, 1.1\]"):
        chart.query(1.3, 0.05)
    assert chart.ca_bounds(1.05) == pytest.approx((0.02, 0.08))  # Ca_max interpolated between the rows
    assert chart.interpolate("L", 1.05, 0.07) == pytest.approx(1.12, rel=1e-9)  # linear data, exact


@pytest.fixture(scope="module")
def tiny_chart(tmp_path_factory) -> Path:
    """The tiny chart built without interruption on two local processes."""
    path = tmp_path_factory.mktemp("chart") / "tiny.h5"
    results = build_chart(ChartSpec(**TINY), path, workers=2)
    assert all(r.steady for r in results.values()) and len(results) == 6
    return path


def read_numbers(path: Path) -> dict[str, np.ndarray]:
    (chart,) = read_charts(path)
    return {**chart.observables, "profile": chart.data["profile"], "shape": chart.data["shape"],
            "steady": chart.steady, "start": chart.data["start"]}


def test_a_chart_file_holds_every_case_continued_along_its_rows_and_readable_with_h5py(tiny_chart):
    with h5py.File(tiny_chart) as f:
        (key,) = f["charts"]
        group = f["charts"][key]
        assert group.attrs["law"] == "nh" and group.attrs["nodes"] == 13 and group.attrs["capsulekit_version"]
        assert group["observables/L"].shape == (2, 3) and group["shape"].shape == (2, 3, 13, 2)
        assert group["profile"].shape == (2, 3, 256, 2)
        starts = group["start"][()]
    assert starts[:, 0].tolist() == [[-1, -1], [0, 0]]  # row 0 from rest, row 1 from row 0's first case
    assert starts[0, 1].tolist() == [0, 0] and starts[1, 2].tolist() == [1, 1]  # the others from their neighbour
    assert not journal_folder(tiny_chart, ChartSpec(**TINY)).exists()  # done: the journal is gone


def test_a_continued_case_lands_on_the_steady_state_of_a_run_from_rest():
    """At 13 meridian nodes with the charts' area tolerance (measured 2026-12-17: L 4e-5, v_o 3.8e-4,
    L_p 0.0002ℓ apart; with the paper's 5e-4 v_o differed by 0.14 %)."""
    spec = ChartSpec(**dict(TINY, size_ratios=(0.9,), capillary_numbers=(0.06, 0.09)))
    before = run_case(spec, (0, 0))
    continued, rest = run_case(spec, (0, 1), before.shape, (0, 0)), run_case(spec, (0, 1))
    assert continued.steady and rest.steady and continued.start == (0, 0) and rest.start is None
    for name, tol in CONTINUATION_TOLERANCE.items():
        assert continued.observables[name] == pytest.approx(rest.observables[name], rel=tol)
    assert abs(continued.observables["Lp"] - rest.observables["Lp"]) < 0.003
    assert continued.evaluations < rest.evaluations / 2  # measured: 233 against 737


def test_a_row_start_continued_from_the_row_below_lands_on_the_steady_state_of_a_run_from_rest():
    spec = ChartSpec(**dict(TINY, capillary_numbers=(0.03,)))
    below = run_case(spec, (0, 0))
    start = rescaled_start(below.shape, 0.8, 0.9)
    continued, rest = run_case(spec, (1, 0), start, (0, 0)), run_case(spec, (1, 0))
    assert continued.steady and rest.steady
    for name, tol in CONTINUATION_TOLERANCE.items():
        assert continued.observables[name] == pytest.approx(rest.observables[name], rel=tol)
    assert abs(continued.observables["Lp"] - rest.observables["Lp"]) < 0.003


def test_a_rescaled_start_has_the_new_volume_and_the_old_cross_section():
    sphere = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=0.8, capillary_number=0.05,
                           nodes=162).reference_mesh()
    stretched = rescaled_start(sphere.points, 0.8, 0.9)
    assert type(sphere)(stretched, sphere.triangles).volume == pytest.approx(sphere.volume * (0.9 / 0.8) ** 3,
                                                                                rel=1e-12)
    assert np.array_equal(stretched[:, :2], sphere.points[:, :2])
    meridian = np.column_stack([np.linspace(-1, 1, 5), np.linspace(0, 1, 5)])
    assert np.allclose(rescaled_start(meridian, 1.0, 2.0), np.column_stack([8 * meridian[:, 0], meridian[:, 1]]))


def test_a_set_stop_event_ends_a_sweep_like_an_interrupt_and_keeps_the_finished_cases(tmp_path):
    """The path a swallowed signal takes: the CLI's handler sets the event even when Python drops its
    KeyboardInterrupt (raised inside a weakref callback, "Exception ignored in ..."), and the sweep,
    polling the event while it waits, stops by itself."""
    import threading

    path, stop = tmp_path / "stopped.h5", threading.Event()
    spec = ChartSpec(**TINY)
    with ThreadPoolExecutor(1) as pool, pytest.raises(KeyboardInterrupt):
        build_chart(spec, path, executor=pool, progress=lambda p: stop.set(), stop=stop)
    finished = list(journal_folder(path, spec).glob("*.npz"))
    assert 1 <= len(finished) < 6


def test_sigterm_stops_a_sweep_at_once_with_its_workers_and_keeps_the_finished_cases(tmp_path):
    path = tmp_path / "terminated.h5"
    env = {**os.environ, "HOME": str(tmp_path / "home"), "COLUMNS": "200"}
    proc = subprocess.Popen([sys.executable, "-m", "capsulekit", *TINY_ARGS, "--out", str(path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True, text=True)
    journal = journal_folder(path, ChartSpec(**TINY))
    deadline = time.monotonic() + 120
    while not (journal.is_dir() and len(list(journal.glob("*.npz"))) >= 1):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)  # the parent only, as a batch system or `kill` does
    output, _ = proc.communicate(timeout=30)
    assert proc.returncode == 130, output
    assert "run the same command again to resume" in output
    deadline = time.monotonic() + 10  # no worker of the sweep's process group is left (the resource
    while time.monotonic() < deadline:  # tracker exits once the parent has gone: allow it a moment)
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("processes of the terminated sweep are still running")
    assert len(list(journal.glob("*.npz"))) >= 1


def test_a_sweep_killed_midway_resumes_to_the_same_chart(tiny_chart, tmp_path):
    path = tmp_path / "killed.h5"
    env = {**os.environ, "HOME": str(tmp_path / "home"), "COLUMNS": "200"}
    proc = subprocess.Popen([sys.executable, "-m", "capsulekit", *TINY_ARGS, "--out", str(path)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    journal = journal_folder(path, ChartSpec(**TINY))
    deadline = time.monotonic() + 120
    while not (journal.is_dir() and len(list(journal.glob("*.npz"))) >= 2):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole sweep, workers too, at an arbitrary moment
    proc.wait()
    assert len(list(journal.glob("*.npz"))) < 6  # killed midway
    result = CliRunner().invoke(app, [*TINY_ARGS, "--out", str(path)], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert "6 steady" in result.output
    resumed, whole = read_numbers(path), read_numbers(tiny_chart)
    for name, values in whole.items():
        np.testing.assert_array_equal(resumed[name], values, err_msg=name)


def test_a_sweep_extending_a_chart_runs_only_its_new_cases_and_keeps_the_measured_errors(tiny_chart, tmp_path):
    path = tmp_path / "extended.h5"
    path.write_bytes(tiny_chart.read_bytes())
    stored = {"L": 0.002, "area_tolerance": 3e-5}
    with h5py.File(path, "r+") as f:
        f["charts"][ChartSpec(**TINY).key].attrs["steady_error"] = json.dumps(stored)
    wider = ChartSpec(**{**TINY, "capillary_numbers": (0.03, 0.06, 0.09, 0.12)})
    results = build_chart(wider, path, workers=2)
    assert sum(r.evaluations > 0 for r in results.values()) == 8
    (chart,) = read_charts(path)
    assert json.loads(chart.attrs["steady_error"]) == stored  # a sweep's rewrite keeps what was measured
    before = read_numbers(tiny_chart)
    np.testing.assert_array_equal(chart.observables["L"][:, :3], before["L"])  # the finished cases, not rerun
    np.testing.assert_array_equal(chart.data["evaluations"][:, :3], read_charts(tiny_chart)[0].data["evaluations"])
    assert (np.asarray(chart.data["steady"])[:, 3] >= 0).all()  # the new column run (steady or not)


def test_the_same_sweep_on_a_dask_cluster_gives_the_same_numbers(tiny_chart, tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        build_chart(ChartSpec(**TINY), tmp_path / "dask.h5", executor=client.get_executor(pure=False))
    on_dask, local = read_numbers(tmp_path / "dask.h5"), read_numbers(tiny_chart)
    for name, values in local.items():
        np.testing.assert_array_equal(on_dask[name], values, err_msg=name)


def test_a_case_that_raises_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    run = ck.Simulation.run

    def broken_at_ca_006(self, *args, **kwargs):
        if self.capillary_number == 0.06:
            raise RuntimeError("a bug in the run")
        return run(self, *args, **kwargs)

    monkeypatch.setattr(ck.Simulation, "run", broken_at_ca_006)
    with ThreadPoolExecutor(2) as pool:
        results = build_chart(ChartSpec(**TINY), tmp_path / "c.h5", executor=pool)
    assert [results[0, j].outcome for j in range(3)] == ["steady", "error", "steady"]
    assert "a bug in the run" in results[0, 1].reason and results[0, 2].start is None  # from rest after it
    (chart,) = read_charts(tmp_path / "c.h5")
    assert chart.outcome[0, 1] == "error" and np.isnan(chart.observables["L"][0, 1])
    assert chart.row_ranges[0].tolist() == [0.03, 0.03] or np.isnan(chart.row_ranges[0, 0])  # no gap bridged


def test_a_truncated_or_corrupt_chart_file_gives_a_clear_error_never_numbers(tiny_chart, tmp_path):
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(tiny_chart.read_bytes()[: tiny_chart.stat().st_size // 2])
    with pytest.raises(ChartFileError, match="truncated or corrupt"):
        read_charts(truncated)
    corrupt = tmp_path / "corrupt.h5"
    corrupt.write_bytes(tiny_chart.read_bytes())
    with h5py.File(corrupt) as f:
        (key,) = f["charts"]
        info = f["charts"][key]["observables/L"].id.get_chunk_info(0)
    with open(corrupt, "r+b") as handle:  # flip bits inside the L values
        handle.seek(info.byte_offset + 3)
        byte = handle.read(1)
        handle.seek(info.byte_offset + 3)
        handle.write(bytes([byte[0] ^ 0xFF]))
    with pytest.raises(ChartFileError, match="damaged"):
        read_charts(corrupt)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    with pytest.raises(ChartFileError, match="not a capsulekit chart file"):
        read_charts(other)


def test_chart_cli_shows_queries_and_plots(tiny_chart, tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["chart", "show", str(tiny_chart)], env={"COLUMNS": "200"})
    assert result.exit_code == 0 and "6/6 steady" in result.output
    assert "own error: none stored: the inverse carries its interpolation error alone" in result.output
    shipped = " ".join(runner.invoke(app, ["chart", "show"], env={"COLUMNS": "200"}).output.split())
    assert ("own error: resolution L 0.013, L_p 0.044, a_app 0.0017, v_o/V 0.025 (against 4002 nodes and a 0.08ℓ "
            "wall, extrapolated); stop criterion L 0.00048") in shipped  # the square NH chart's, docs/charts.md
    assert "(borrowed from nh-square-3d-n2562-bf845d31)" in shipped
    result = runner.invoke(app, ["chart", "query", str(tiny_chart), "--law", "nh", "--geometry", "circular",
                                 "--size-ratio", "0.9", "--ca", "0.06"])
    assert result.exit_code == 0, result.output
    values = json.loads(result.output)
    assert set(values) >= {"L", "Lp", "La", "a_app", "perimeter", "Lambda", "vo_over_V", "delta_p"}
    (chart,) = read_charts(tiny_chart)
    assert values["L"] == chart.observables["L"][1, 1]  # on a node: the node's value
    result = runner.invoke(app, ["chart", "query", str(tiny_chart), "--law", "nh", "--geometry", "circular",
                                 "--size-ratio", "0.9", "--ca", "0.2"], env={"COLUMNS": "200"})
    assert result.exit_code == 2 and "above this chart's Ca_max ≈ 0.09 at a/ℓ 0.9" in " ".join(result.output.split())
    result = runner.invoke(app, ["chart", "query", str(tiny_chart), "--law", "sk", "--geometry", "circular",
                                 "--size-ratio", "0.9", "--ca", "0.05"], env={"COLUMNS": "200"})
    assert result.exit_code == 2 and "no sk chart" in result.output
    result = runner.invoke(app, ["chart", "plot", str(tiny_chart), "--out", str(tmp_path / "fig")])
    assert result.exit_code == 0 and next((tmp_path / "fig").glob("*.png")).stat().st_size > 20_000


def test_bad_chart_parameters_are_refused_before_any_run(tmp_path):
    for bad, message in ((dict(TINY, capillary_numbers=(0.06, 0.03)), "strictly increasing"),
                         (dict(TINY, law="mooney"), "unknown law"),
                         (dict(TINY, geometry="square", solver="axisymmetric"), "circular"),
                         (dict(TINY, size_ratios=(0.8, 1.7)), "lubrication film")):
        with pytest.raises(ck.ParameterError, match=message):
            ChartSpec(**bad)
    result = CliRunner().invoke(app, ["chart", "build", "--law", "nh", "--size-ratios", "0.9", "--ca", "a,b"])
    assert result.exit_code == 2 and "START:STOP:STEP" in result.output


def test_leave_one_out_errors_vanish_on_cubics_and_fall_at_the_cubic_rate():
    from capsulekit.charts.accuracy import error_table, leave_one_out

    cubic = synthetic_chart(lambda a, ca: 1 + a**3 + ca**3 - a * ca, [0.8, 0.9, 1.0, 1.1, 1.2], [0.02, 0.04, 0.06, 0.08, 0.1])
    assert error_table(cubic)["L"]["ca"]["max"] < 1e-12 and error_table(cubic)["L"]["a"]["max"] < 1e-12

    def smooth(a, ca):
        return np.exp(2 * a) * np.cos(8 * ca)

    worst = []
    for n in (9, 17):
        chart = synthetic_chart(smooth, np.linspace(0.8, 1.2, n), np.linspace(0.02, 0.2, n))
        errors = leave_one_out(chart, "L")
        worst.append([np.nanmax(np.abs(errors[d][2:-2, 2:-2])) for d in ("ca", "a")])
    rates = np.log2(np.asarray(worst[0]) / np.asarray(worst[1]))
    assert np.all(rates > 3.5), rates  # fourth order for cubic interpolation (rate 4)
    # a mask over Ca keeps those columns' cases only: the largest over the two halves is the whole's
    low = chart.capillary_numbers <= 0.1
    halves = [error_table(chart, ("L",), columns=m)["L"]["ca"] for m in (low, ~low)]
    whole = error_table(chart, ("L",))["L"]["ca"]
    assert max(h["max"] for h in halves) == whole["max"] and sum(h["count"] for h in halves) == whole["count"]
    assert halves[0]["count"] == np.isfinite(leave_one_out(chart, "L")["ca"][:, low]).sum()


def test_node_errors_take_the_larger_direction_and_fill_the_edges_from_the_nearest_interior_case():
    from capsulekit.charts.accuracy import node_errors

    nan = math.nan
    along_ca = np.array([[nan, nan, nan, nan], [nan, 0.1, -0.3, nan], [nan, nan, nan, nan]])[..., None]
    along_a = np.array([[nan, nan, nan, nan], [nan, -0.2, nan, nan], [nan, nan, nan, nan]])[..., None]
    nodes = node_errors({"ca": along_ca, "a": along_a})[..., 0]
    assert nodes[1] == pytest.approx([0.2, 0.2, 0.3, 0.3])  # the larger magnitude, then the row's nearest
    assert nodes[0] == pytest.approx(nodes[1]) and nodes[2] == pytest.approx(nodes[1])  # rows without: the nearest
    assert np.isnan(node_errors({"ca": np.full((2, 3, 1), nan), "a": np.full((2, 3, 1), nan)})).all()


def test_the_parachute_depth_is_interpolated_clipped_at_zero_and_so_never_further_from_the_truth():
    """The cubics ring below L_p = 0 next to the onset; the chart clips L_p there (it is a depth), and
    only L_p: every other observable keeps its interpolant."""
    a, ca = [0.8, 0.9, 1.0, 1.1, 1.2], [0.01, 0.02, 0.03, 0.05, 0.08, 0.1]

    def truth(a, ca):
        return np.maximum(0.0, ca - 0.03 * a)

    chart = synthetic_chart(truth, a, ca)  # every observable is the same ramp
    fine_a, fine_ca = np.linspace(0.8, 1.2, 41), np.linspace(0.01, 0.1, 91)
    depth, plain = chart.tabulate("Lp", fine_a, fine_ca), chart.tabulate("L", fine_a, fine_ca)
    assert plain.min() < -1e-4  # the ringing is there
    assert (depth == np.maximum(plain, 0.0)).all()
    both = chart.tabulate(("L", "Lp"), fine_a, fine_ca)
    assert np.allclose(both[..., 0], plain, rtol=0, atol=1e-14) and np.allclose(both[..., 1], depth, rtol=0, atol=1e-14)
    assert both[..., 1].min() >= 0.0
    exact = truth(*np.meshgrid(fine_a, fine_ca, indexing="ij"))
    assert (np.abs(depth - exact) <= np.abs(plain - exact)).all()
    assert chart.interpolate("Lp", 0.85, 0.02) >= 0.0
    from capsulekit.charts.accuracy import leave_one_out

    stored = chart.observables["Lp"]  # the leave-one-out predicts with the same clipped interpolant
    for direction, error in leave_one_out(chart, "Lp").items():
        unclipped = leave_one_out(chart, "L")[direction] + stored
        finite = np.isfinite(unclipped)
        assert (unclipped[finite] < 0).any() or direction == "a", direction
        assert np.allclose((error + stored)[finite], np.maximum(unclipped[finite], 0.0), rtol=0, atol=1e-15)
    from capsulekit.charts import shipped_charts

    for shipped in shipped_charts():
        if "Lp" in shipped.observables:
            values = shipped.tabulate("Lp", fine_a, np.geomspace(0.005, 0.15, 50))
            assert np.nanmin(values) >= 0.0, shipped.key


def test_onset_cells_are_those_with_a_convex_rear_and_a_parachute_among_their_four_nodes():
    from capsulekit.charts.accuracy import onset_cells

    steady = np.ones((3, 4), bool)
    steady[2, 3] = False  # no steady state: counts as neither (the chart holds NaN there)
    lp = np.array([[0.0, 0.05, 0.08, 0.1], [0.0, 0.0, 0.06, 0.09], [0.0, 0.0, 0.05, 0.0]])
    a, ca = [0.9, 1.0, 1.1], [0.01, 0.02, 0.03, 0.04]
    chart = synthetic_chart(lambda a, ca: lp, a, ca, steady)
    at_a, at_ca = [0.95, 1.05], [0.015, 0.025, 0.035]  # the six cells' centres
    expected = np.array([[True, True, False], [False, True, False]])  # cell (1, 2): its convex node unsteady
    assert (onset_cells(chart, at_a, at_ca) == expected).all()
    assert onset_cells(chart, [1.0], [0.02]).item()  # on a node: the cell above and right of it
    assert not onset_cells(synthetic_chart(lambda a, ca: 0.1 + 0 * a, a, ca), at_a, at_ca).any()


def test_off_grid_errors_are_the_interpolant_against_runs_and_fall_at_the_cubic_rate():
    from capsulekit.charts.accuracy import off_grid_errors

    def smooth(a, ca):
        return np.exp(2 * a) * np.cos(8 * ca)

    rng = np.random.default_rng(3)
    points = list(zip(rng.uniform(0.9, 1.1, 20), rng.uniform(0.06, 0.16, 20), strict=True))
    runs = [{"a": a, "ca": ca, "observables": dict.fromkeys(OBSERVABLES, float(smooth(a, ca)))} for a, ca in points]
    runs.append({"a": 1.5, "ca": 0.1, "observables": dict.fromkeys(OBSERVABLES, 1.0)})  # outside: counted, not used
    worst = []
    for n in (9, 17):
        chart = synthetic_chart(smooth, np.linspace(0.8, 1.2, n), np.linspace(0.02, 0.2, n))
        table = off_grid_errors(chart, runs)
        assert table["outside"]["count"] == 1 and table["L"]["count"] == 20
        a, ca = table["L"]["worst_at"]
        assert table["L"]["max"] == pytest.approx(abs(chart.interpolate("L", a, ca) / smooth(a, ca) - 1), rel=1e-12)
        assert table["Lp"]["max"] == pytest.approx(max(abs(chart.interpolate("Lp", a, ca) - smooth(a, ca))
                                                       for a, ca in points), rel=1e-12)  # absolute for L_p
        worst.append(table["L"]["max"])
    assert math.log2(worst[0] / worst[1]) > 3.5, worst  # the cubic interpolant's fourth order
    on_nodes = [{"a": a, "ca": ca, "observables": dict.fromkeys(OBSERVABLES, float(smooth(a, ca)))}
                for a in (0.9, 1.0) for ca in (0.0875, 0.1325)]
    assert off_grid_errors(chart, on_nodes)["L"]["max"] < 1e-12  # exact on the grid's nodes


def test_the_richardson_error_of_a_coarse_run_is_exact_on_a_power_law_and_needs_a_finer_run():
    from capsulekit.charts.accuracy import extrapolated_error

    exact, c = 2.5, 0.3
    for order, h, ratio in ((2.0, 0.1, 1.25), (3.0, 0.1, 0.1 / 0.08), (2.0, 1.0, 2.0)):
        coarse, fine = exact + c * h**order, exact + c * (h / ratio) ** order
        assert extrapolated_error(coarse, fine, ratio, order) == pytest.approx(coarse - exact, rel=1e-12)
    with pytest.raises(ValueError, match="ratio > 1"):
        extrapolated_error(1.0, 1.0, 0.8, 2.0)


def test_a_charts_steady_error_is_carried_always_and_its_resolution_error_when_asked():
    """The inverse's σ per observable: interpolation ⊕ steady (always) ⊕ resolution (unless the capsules
    share the chart's resolution); the perimeter borrows the length's."""
    from capsulekit.inverse.table import model_errors

    chart = synthetic_chart(lambda a, ca: 1 + a + ca, [0.8, 0.9, 1.0, 1.1], [0.02, 0.04, 0.06, 0.08])  # linear: no interpolation error
    bare = model_errors(chart, ("L", "perimeter", "vo_over_V"))
    assert max(bare.values()) < 1e-12
    chart.attrs["steady_error"] = json.dumps({"L": 0.003, "vo_over_V": 0.0004, "area_tolerance": 3e-5})
    chart.attrs["resolution_error"] = json.dumps({"L": 0.004, "vo_over_V": 0.006, "finer_nodes": 4002})
    full, twin = model_errors(chart, ("L", "perimeter", "vo_over_V")), model_errors(chart, ("L", "vo_over_V"), resolution=False)
    assert full["L"] == pytest.approx(0.005, rel=1e-9) and full["perimeter"] == pytest.approx(0.005, rel=1e-9)
    assert full["vo_over_V"] == pytest.approx(np.hypot(0.0004, 0.006), rel=1e-9)
    assert twin == pytest.approx({"L": 0.003, "vo_over_V": 0.0004}, rel=1e-9)


def test_a_chart_spec_can_run_on_a_finer_wall_without_changing_the_keys_of_default_charts():
    spec = ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,))
    finer = ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,), wall_element_size=0.08)
    assert "wall_element_size" not in spec.physics and finer.physics["wall_element_size"] == 0.08
    assert finer.key != spec.key and spec.simulation(0.9, 0.05).wall_element_size is None
    assert finer.simulation(0.9, 0.05).wall_element_size == 0.08
    for bad in ({"wall_element_size": 0.0}, {"wall_element_size": 0.08, "geometry": "circular"}):
        with pytest.raises(ck.ParameterError, match="wall_element_size"):
            ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,), **bad)


def test_a_strongly_stretched_tip_is_checked_one_resolution_finer(monkeypatch, tmp_path):
    """A steady state with tip stretch > 2 counts only if one resolution finer agrees within 10 %; an
    unresolved case ends its row (the larger Ca are skipped, not run)."""
    from capsulekit.charts import cases

    tips = {13: 3.0, 25: 3.1}

    def fake_run(spec, index, start_shape, start, threads):
        nan = np.full((cases.PROFILE_POINTS, 2), np.nan)
        return CaseResult(index, "steady", "steady", {**dict.fromkeys(OBSERVABLES, 1.0), "tip_stretch": tips[spec.nodes]},
                          nan, nan, np.zeros((spec.nodes, 2)), wall_time_s=1.0)

    monkeypatch.setattr(cases, "_run", fake_run)
    spec = ChartSpec(**TINY)
    resolved = cases.run_case(spec, (0, 0))
    assert resolved.steady and "3 at 13 nodes, 3.1 at 25" in resolved.reason and resolved.wall_time_s == 2.0
    tips[25] = 4.0
    held = cases.run_case(spec, (0, 0))
    assert held.outcome == "unresolved" and "held by the mesh" in held.reason
    tips[13] = 1.5  # below the threshold: no check
    assert cases.run_case(spec, (0, 0)).steady
    tips[13] = 3.0
    with ThreadPoolExecutor(1) as pool:
        results = build_chart(spec, tmp_path / "tips.h5", executor=pool)
    assert [results[0, j].outcome for j in range(3)] == ["unresolved", "skipped", "skipped"]
    assert "unresolved at Ca = 0.03" in results[0, 1].reason


def test_a_wall_contact_ends_a_row_after_a_steady_case_but_not_at_the_rows_first_cases(monkeypatch, tmp_path):
    """NH above Ca_max reaches the wall once its steady branch ends: the larger Ca are skipped. A capsule
    too large for the channel at the smallest Ca (ES at a large K_s/G_s) presses on the wall where a
    larger Ca stretches it away: the row goes on until LEADING_CONTACTS cases have crossed."""
    from capsulekit.charts import cases
    from capsulekit.charts.sweep import LEADING_CONTACTS

    outcomes = {0: ["wall-crossed", "steady", "wall-crossed", "steady", "steady"],  # ends at its second contact
                1: ["wall-crossed"] * 5}
    ran = []

    def fake_run(spec, index, start_shape, start, threads):
        ran.append(index)
        nan = np.full((cases.PROFILE_POINTS, 2), np.nan)
        return CaseResult(index, outcomes[index[0]][index[1]], "fake", {**dict.fromkeys(OBSERVABLES, 1.0), "tip_stretch": 1.0},
                          nan, nan, np.zeros((spec.nodes, 2)), wall_time_s=1.0)

    monkeypatch.setattr(cases, "_run", fake_run)
    spec = ChartSpec(**{**TINY, "capillary_numbers": (0.01, 0.02, 0.03, 0.04, 0.05)})
    with ThreadPoolExecutor(1) as pool:
        results = build_chart(spec, tmp_path / "walls.h5", executor=pool)
    assert [results[0, j].outcome for j in range(5)] == ["wall-crossed", "steady", "wall-crossed", "skipped", "skipped"]
    assert LEADING_CONTACTS == 3
    assert [results[1, j].outcome for j in range(5)] == ["wall-crossed"] * 3 + ["skipped"] * 2
    assert "wall-crossed at Ca = 0.03" in results[1, 3].reason
    assert sorted(ran) == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)]


def test_the_shipped_tube_charts_answer_queries_with_no_file_and_agree_with_the_physics():
    """NH and SK (C = 1) agree at small strain (the same small-deformation limit, physics.md §2); the
    NH domain ends below the tube's resolved Ca_max brackets (docs/validation.md: 0.9 [0.120, 0.1233],
    1.1 [0.0667, 0.0671], 1.2 [0.050, 0.0516]); v_o/V of the tube lies between the rigid sphere's and
    the Poiseuille maximum of 2."""
    from capsulekit.charts import find_chart, shipped_charts

    charts = shipped_charts()
    nh = find_chart(charts, law="nh", geometry="circular")
    sk = find_chart(charts, law="sk", geometry="circular")
    for a in (0.9, 1.0, 1.1):
        assert nh.interpolate("L", a, 0.01) == pytest.approx(sk.interpolate("L", a, 0.01), rel=0.01)
    for a, bracket_low in ((0.9, 0.120), (1.1, 0.0667), (1.2, 0.050)):
        assert nh.ca_bounds(a)[1] <= bracket_low
    assert all(1.0 < v < 2.0 for v in nh.observables["vo_over_V"][nh.steady])
    result = CliRunner().invoke(app, ["chart", "query", "--law", "sk", "--geometry", "circular", "--size-ratio",
                                      "1.03", "--ca", "0.061"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["L"] == pytest.approx(sk.interpolate("L", 1.03, 0.061))


def test_the_shipped_square_nh_prestress_family_shrinks_the_parachute_and_is_read_in_between():
    """The square NH family α = 0, 0.02, 0.05 (docs/physics-effects.md, "The shipped square prestress
    family"): every member on the α = 0 chart's grid and mesh, its steady domain inside that chart's (each
    case was seeded by the member below it), the parachute shallower at every α step (docs/physics-effects.md:
    the prestress tension resists the rear's inversion), v_o/V within 1 %; the chart at α = 0.03 lies
    between its neighbours, and ``chart query --prestress`` reads it."""
    from capsulekit.charts import find_chart, shipped_charts
    from capsulekit.charts.family import chart_at, family

    charts = shipped_charts()
    base = find_chart(charts, law="nh", geometry="square")
    members = family(charts, "prestress", base)
    assert [v for v, _ in members] == [0.0, 0.02, 0.05]
    for (_, lower), (_, upper) in itertools.pairwise(members):
        assert upper.attrs["nodes"] == 2562 and not np.any(upper.steady & ~lower.steady)
    for a, ca in ((0.9, 0.05), (1.0, 0.04), (1.0, 0.08)):
        depths = [c.interpolate("Lp", a, ca) for _, c in members]
        assert depths[0] > depths[1] > depths[2], (a, ca, depths)
        speeds = [c.interpolate("vo_over_V", a, ca) for _, c in members]
        assert max(speeds) / min(speeds) < 1.01
    between = chart_at(members, "prestress", 0.03)
    depth = between.interpolate("Lp", 1.0, 0.04)
    assert members[2][1].interpolate("Lp", 1.0, 0.04) < depth < members[1][1].interpolate("Lp", 1.0, 0.04)
    result = CliRunner().invoke(app, ["chart", "query", "--law", "nh", "--geometry", "square", "--size-ratio", "1.0",
                                      "--ca", "0.04", "--prestress", "0.03"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["Lp"] == pytest.approx(depth, rel=1e-9)


def test_the_shipped_57_5_by_52_chart_lands_on_the_runs_from_rest_and_spreads_the_capsule_across_the_width():
    """The paper's channel (docs/charts.md): its cases were seeded by the square chart's shapes stretched
    into the section; at the three points run from rest with the chart's criteria (docs/physics-effects.md,
    "The paper's channel") it agrees within the charts issue's continuation tolerances (L 2e-3 and v_o/V
    1e-3 relative, L_p 0.003ℓ; a_app 2e-3); and at every point steady in both, the capsule squeezed in
    depth spreads across the image (a_app larger), its parachute no deeper, its speed within 1 %."""
    from capsulekit.charts import find_chart, shipped_charts

    charts = shipped_charts()
    rect = find_chart(charts, law="nh", geometry="rectangular", width_over_depth=1.10577)
    square = find_chart(charts, law="nh", geometry="square")
    assert rect.attrs["width_over_depth"] == pytest.approx(57.5 / 52, rel=1e-5) and rect.attrs["nodes"] == 2562
    assert rect.attrs["seed"] == square.key
    from_rest = {(0.9, 0.05): (1.7392, 0.1683, 1.0537, 1.3123), (1.0, 0.03): (1.9967, 0.1162, 1.1361, 1.2275),
                 (1.1, 0.05): (2.5590, 0.2287, 1.2324, 1.2005)}  # L, L_p, a_app over ℓ, v_o/V
    for (a, ca), (length, depth, radius, speed) in from_rest.items():
        assert rect.interpolate("L", a, ca) == pytest.approx(length, rel=2e-3)
        assert rect.interpolate("Lp", a, ca) == pytest.approx(depth, abs=0.003)
        assert rect.interpolate("a_app", a, ca) == pytest.approx(radius, rel=2e-3)
        assert rect.interpolate("vo_over_V", a, ca) == pytest.approx(speed, rel=1e-3)
    both = rect.steady & square.steady
    assert both.sum() >= 70
    assert np.all(rect.observables["a_app"][both] > square.observables["a_app"][both])
    # no deeper within the charts' L_p tolerance 0.003ℓ: at the parachute's onset (1.0, 0.01) the stop
    # criterion sets L_p (docs/charts.md), there 0.002ℓ against the square's 0; elsewhere as deep (both convex)
    # or up to 0.040ℓ shallower
    assert np.all(rect.observables["Lp"][both] <= square.observables["Lp"][both] + 0.003)
    assert np.abs(rect.observables["vo_over_V"][both] / square.observables["vo_over_V"][both] - 1).max() < 0.01  # 0.52 %


def test_the_shipped_square_nh_chart_covers_the_paper_domain_inside_ca_max_and_agrees_with_r1():
    """The 2562-node square NH chart (docs/charts.md): its domain ends inside the square Ca_max brackets
    of docs/validation.md (≥ 0.13, 0.10, 0.07, 0.055 at a/ℓ 0.9, 1.0, 1.1, 1.2), v_o/V lies between the
    rigid-like small capsule and the duct's centreline maximum 2.096, and its (1.0, 0.05) node is the R1
    benchmark's steady state (docs/benchmarks.md, run from rest with the paper's looser criterion: L 2.126,
    L_p 0.219, v_o/V 1.245)."""
    from capsulekit.charts import find_chart, shipped_charts

    square = find_chart(shipped_charts(), law="nh", geometry="square")
    assert square.attrs["nodes"] == 2562 and int(square.steady.sum()) == 80
    for a, ca_max_low in ((0.9, 0.13), (1.0, 0.10), (1.1, 0.07), (1.2, 0.055)):
        assert square.ca_bounds(a)[1] <= ca_max_low
    assert all(1.0 < v < 2.096 for v in square.observables["vo_over_V"][square.steady])
    assert square.interpolate("L", 1.0, 0.05) == pytest.approx(2.126, rel=2e-3)
    assert square.interpolate("Lp", 1.0, 0.05) == pytest.approx(0.219, abs=3e-3)
    assert square.interpolate("vo_over_V", 1.0, 0.05) == pytest.approx(1.245, rel=1e-3)


def test_the_shipped_square_charts_carry_their_measured_error_and_the_inverse_holds_it():
    """docs/charts.md, "The square charts' error against the continuum": each stores its steady error and
    its resolution error (4002 nodes and a 0.08ℓ wall, extrapolated); the wall's is a slower capsule,
    at least 0.3 % of v_o/V at every sample, so the stored v_o/V error is above that; the inverse's σ
    per observable grows by it, and only the steady part stays for capsules at the chart's resolution."""
    from capsulekit.charts import find_chart, shipped_charts
    from capsulekit.charts.accuracy import stored_errors
    from capsulekit.inverse.table import model_errors

    for law in ("nh", "sk"):
        chart = find_chart(shipped_charts(), law=law, geometry="square")
        resolution, steady = stored_errors(chart, "resolution_error"), stored_errors(chart, "steady_error")
        assert resolution["finer_nodes"] == 4002 and resolution["finer_wall"] == 0.08 and steady["area_tolerance"] == 3e-5
        assert resolution["vo_over_V"] > 0.003 and all(resolution[n] > steady[n] > 0 for n in ("L", "a_app", "vo_over_V"))
        full, twin = model_errors(chart, ("L", "vo_over_V")), model_errors(chart, ("L", "vo_over_V"), resolution=False)
        assert full["vo_over_V"] >= resolution["vo_over_V"] and steady["vo_over_V"] <= twin["vo_over_V"] < full["vo_over_V"]


def test_the_shipped_square_sk_chart_lands_on_runs_from_rest_and_hardens_where_nh_softens():
    """The 2562-node square SK chart (docs/charts.md), seeded by the NH chart up to Ca 0.05 and continued
    along its rows beyond: at the three points run from rest with the chart's criteria
    (``benchmarks/chart_accuracy.py --no-finer``) it agrees within the continuation tolerances (L 2e-3 and
    v_o/V 1e-3 relative, L_p 0.003ℓ); at Ca 0.005 it is the NH chart within 1 % (the laws agree to first
    order in the strain; the largest capsules are strained by the walls even there); from Ca 0.04 on it
    is shorter than NH in every row (strain hardening); and above Ca 0.2 L and L_p grow almost linearly
    with Ca while v_o/V hardly moves (paper §III E)."""
    from capsulekit.charts import find_chart, shipped_charts

    charts = shipped_charts()
    sk, nh = find_chart(charts, law="sk", geometry="square"), find_chart(charts, law="nh", geometry="square")
    assert sk.attrs["nodes"] == 2562 and sk.steady.all() and sk.attrs["seed"] == nh.key
    assert sk.attrs["law_parameters"]["area_ratio"] == 1.0 and sk.capillary_numbers[-1] == 0.5
    from_rest = {(1.0, 0.03): (1.99190, 0.10217, 1.12084, 1.22315), (0.95, 0.15): (2.09367, 0.29176, 1.08939, 1.30293),
                 (1.05, 0.4): (2.82054, 0.63302, 1.18851, 1.26233)}  # L, L_p, a_app over ℓ, v_o/V (2026-12-22)
    for (a, ca), (length, depth, radius, speed) in from_rest.items():
        assert sk.interpolate("L", a, ca) == pytest.approx(length, rel=2e-3)
        assert sk.interpolate("Lp", a, ca) == pytest.approx(depth, abs=0.003)
        assert sk.interpolate("a_app", a, ca) == pytest.approx(radius, rel=2e-3)
        assert sk.interpolate("vo_over_V", a, ca) == pytest.approx(speed, rel=1e-3)
    first = sk.observables["L"][:, 0] / nh.observables["L"][:, 0] - 1
    assert np.abs(first).max() < 0.01 and np.abs(first[:5]).max() < 0.003  # measured 0.70 % at a/ℓ 1.2, ≤ 0.18 % to 1.05
    shared = [(j, int(np.flatnonzero(np.isclose(nh.capillary_numbers, ca))[0])) for j, ca in enumerate(sk.capillary_numbers)
              if ca >= 0.04 and np.isclose(nh.capillary_numbers, ca).any()]  # Ca 0.04, 0.05, 0.06, 0.08, 0.1, 0.12, 0.15
    pairs = [(sk.observables["L"][i, j], nh.observables["L"][i, k]) for j, k in shared for i in range(8) if nh.steady[i, k]]
    assert len(pairs) >= 30 and all(s_ < n_ for s_, n_ in pairs)
    high = [list(sk.capillary_numbers).index(c) for c in (0.2, 0.3, 0.4)]
    # Ca 0.3 off the chord from 0.2 to 0.4 by a small part of the rise (measured ≤ 10 % on L, ≤ 6 % on L_p):
    # no branch jump between neighbouring cases, as the 33-node SK tube chart has above Ca 0.22–0.34
    for name in ("L", "Lp"):
        values = sk.observables[name][:, high]
        bend = np.abs(values[:, 1] - 0.5 * (values[:, 0] + values[:, 2])) / (values[:, 2] - values[:, 0])
        assert bend.max() < 0.15, (name, bend)
    speed = sk.observables["vo_over_V"]
    late, early = np.abs(speed[:, -1] / speed[:, high[0]] - 1), np.abs(speed[:, high[0]] / speed[:, 0] - 1)
    assert late.max() < 0.02 and np.all(late < early)  # Ca 0.2 → 0.5: ≤ 1.6 %; 0.005 → 0.2: 2–13 %


def test_the_steady_method_is_provenance_not_physics():
    """``steady='newton'`` runs each 3D case with the Newton–Krylov solver and leaves the chart's key
    alone (both methods find the same steady states: docs/charts.md); it refuses the axisymmetric solver."""
    from capsulekit.newton import NewtonKrylov
    from capsulekit.rkc import RKC2

    spec = ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,))
    newton = ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,), steady="newton")
    assert newton.key == spec.key and "steady" not in newton.physics
    assert isinstance(newton.simulation(0.9, 0.05).solver, NewtonKrylov)
    assert isinstance(spec.simulation(0.9, 0.05).solver, RKC2)
    with pytest.raises(ck.ParameterError, match="Newton–Krylov steady solve is for the 3D solver"):
        ChartSpec(**dict(TINY, steady="newton"))
    with pytest.raises(ck.ParameterError, match="unknown steady method"):
        ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,), steady="implicit")
