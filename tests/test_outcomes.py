"""Every run ends cleanly (capsulekit.outcomes): each outcome forced on a coarse case, through the CLI in a
subprocess (exit code, one-line message, summary.json, outputs read back by pyvista and rerun), and the
library's rule (Simulation.run returns the outcome, or raises RunInterrupted carrying it)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
from rerun.chunk import RrdReader

import capsulekit as ck
from capsulekit.axisym import AxisymmetricSolver
from capsulekit.dynamics import AdaptiveRK23, StopCriteria
from capsulekit.errors import OutputFolderError, RunInterrupted
from capsulekit.outcomes import OUTCOMES, USAGE_EXIT_CODE
from capsulekit.output.folder import prepare_run_folder
from capsulekit.rkc import RKC2

AXISYMMETRIC = ["--geometry", "circular", "--solver", "axisymmetric"]
COARSE_SQUARE = ["--geometry", "square", "--nodes", "162", "--wall-element-size", "0.5"]
CASES = {  # outcome: arguments forcing it (each a few seconds)
    "steady": [*AXISYMMETRIC, "--nodes", "17", "--size-ratio", "0.9", "--ca", "0.05"],
    "no-steady-state": [*AXISYMMETRIC, "--nodes", "17", "--size-ratio", "0.9", "--ca", "0.2", "--max-length", "2.5"],
    "max-time": [*AXISYMMETRIC, "--nodes", "17", "--max-time", "0.1"],
    "wall-crossed": [*COARSE_SQUARE, "--size-ratio", "1.4", "--ca", "0.1"],  # crosses at t = 2.0
    "diverged": [*AXISYMMETRIC, "--nodes", "9", "--size-ratio", "0.9", "--ca", "2"],  # the meridian folds
}
SLOW_SQUARE = [*COARSE_SQUARE, "--size-ratio", "0.6", "--ca", "0.005", "--save-interval", "0.02"]


@pytest.fixture
def env(tmp_path: Path) -> dict[str, str]:
    """The subprocess environment: rerun and the wall cache kept in the test's folder."""
    return {**os.environ, "HOME": str(tmp_path / "home"), "CAPSULEKIT_CACHE": str(tmp_path.parent / "wall-cache"),
            "MESA_SHADER_CACHE_DIR": str(tmp_path / "mesa"), "COLUMNS": "200"}


def simulate(args: list[str], out: Path, env: dict[str, str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "capsulekit", "simulate", *args, "--out", str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def check_ended_cleanly(out: Path, stdout: str, outcome: str) -> dict:
    """summary.json, the one-line message and readable outputs for a run that ended with ``outcome``."""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == outcome and summary["steady"] == (outcome == "steady")
    assert summary["state"] == ("steady state" if outcome == "steady" else
                                f"last accepted state (t = {summary['time']:.4g})")
    assert {"L", "Lp", "vo_over_V", "reason"} <= set(summary)  # the observables of that state
    lines = [line for line in stdout.splitlines() if line.startswith(f"{outcome} at t = ")]
    assert len(lines) == 1 and OUTCOMES[outcome].advice in lines[0], stdout[-3000:]
    series = pv.get_reader(str(out / "vtk" / "capsule.pvd"))
    vtp = sorted((out / "vtk").glob("capsule_*.vtp"))
    assert len(series.time_values) == len(vtp) >= 2  # the index lists every step file written
    assert series.time_values[-1] == pytest.approx(summary["time"])  # the last accepted state is the last step
    series.set_active_time_value(series.time_values[-1])
    assert series.read()[0].n_points > 0
    entities = {chunk.entity_path.lstrip("/") for chunk in RrdReader(out / "capsule.rrd").stream()}
    assert {"outcome", "capsule/tension", "description"} <= entities
    assert (out / "figures" / "profile.png").stat().st_size > 10_000
    return summary


@pytest.mark.parametrize("outcome", sorted(CASES))
def test_each_outcome_ends_with_its_exit_code_message_summary_and_readable_outputs(outcome, tmp_path, env):
    interval = "0.05" if outcome == "max-time" else "0.5"  # a few snapshots each: the outputs, not their count
    proc = simulate([*CASES[outcome], "--save-interval", interval], tmp_path / "run", env)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == OUTCOMES[outcome].exit_code, stdout[-3000:] + stderr[-3000:]
    assert "Traceback" not in stdout + stderr
    check_ended_cleanly(tmp_path / "run", stdout, outcome)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_ends_the_run_cleanly(sig, tmp_path, env):
    out = tmp_path / "run"
    proc = simulate(SLOW_SQUARE, out, env)
    deadline = time.monotonic() + 240
    while not (out / "vtk" / "capsule_00002.vtp").exists():  # a few steps in
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == OUTCOMES["interrupted"].exit_code == 130, stdout[-3000:] + stderr[-3000:]
    assert "Traceback" not in stdout + stderr
    summary = check_ended_cleanly(out, stdout, "interrupted")
    assert 0 < summary["time"] < 40 and summary["steps"] >= 2


def test_an_interrupt_raises_only_until_the_run_polls_for_it():
    """Why the run above ends cleanly every time: a KeyboardInterrupt raised by the handler at an
    arbitrary bytecode can be turned into another error by library code (numpy reports one raised inside
    a structured-array comparison as a TypeError: a traceback, CI run of stop 28), so once the run polls
    the request at each accepted step the handler only sets it."""
    from capsulekit.cli import _interrupts_end_the_run_cleanly

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with _interrupts_end_the_run_cleanly() as request, pytest.raises(KeyboardInterrupt):
        signal.raise_signal(signal.SIGINT)  # not polled yet (the wall being factored): raised at once
    assert request.is_set()
    with _interrupts_end_the_run_cleanly() as request:
        request.polled = True  # what the run's progress callback does at its first accepted step
        signal.raise_signal(signal.SIGTERM)
        assert request.is_set()  # set, nothing raised: the run stops at the end of its step
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before  # restored


def test_a_second_interrupt_exits_at_once(tmp_path, env):
    out = tmp_path / "run"
    proc = simulate(SLOW_SQUARE, out, env)
    deadline = time.monotonic() + 240
    while not (out / "vtk" / "capsule_00002.vtp").exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.3)  # the first one is being handled: the outputs are being closed (figures take seconds)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted again: exiting now" in stderr, stdout[-2000:] + stderr[-2000:]
    assert "Traceback" not in stderr


def test_an_unusable_output_folder_fails_before_any_computation(tmp_path, env):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    proc = simulate(CASES["steady"], blocker / "run", env)
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == USAGE_EXIT_CODE and "cannot create the output folder" in " ".join(stdout.split())
    assert "t = " not in stdout  # no run started


def test_a_folder_holding_a_run_is_refused_or_replaced_completely_with_overwrite(tmp_path, env):
    out = tmp_path / "run"
    (out / "vtk").mkdir(parents=True)
    stale = out / "vtk" / "capsule_00099.vtp"
    stale.write_text("an older run's step")
    (out / "notes.txt").write_text("the user's")
    proc = simulate(CASES["max-time"], out, env)
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == USAGE_EXIT_CODE and "already holds a run (vtk)" in " ".join(stdout.split())
    assert stale.exists() and not (out / "summary.json").exists()  # refused: nothing touched
    proc = simulate([*CASES["max-time"], "--overwrite"], out, env)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == OUTCOMES["max-time"].exit_code, stdout[-2000:] + stderr[-2000:]
    assert not stale.exists() and (out / "notes.txt").read_text() == "the user's"  # only the run was replaced
    check_ended_cleanly(out, stdout, "max-time")


def test_a_full_disk_is_refused_before_the_run_and_loses_nothing(tmp_path, monkeypatch):
    out = tmp_path / "run"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "profile.png").write_bytes(b"png")
    monkeypatch.setattr("shutil.disk_usage", lambda path: type("Usage", (), {"free": 10_000_000})())
    with pytest.raises(OutputFolderError, match="10 MB free, and this run may write 30 MB"):
        prepare_run_folder(out, overwrite=True, expected_bytes=30_000_000)
    assert (out / "figures" / "profile.png").read_bytes() == b"png"  # the checks come before any deletion
    assert prepare_run_folder(out, overwrite=True, expected_bytes=1_000_000) == out
    assert not (out / "figures").exists()


def test_simulation_run_returns_each_ending_and_raises_run_interrupted_with_the_last_state():
    """The library's one rule: a run returns its outcome with its last accepted state; an interrupt
    ends the same way and raises RunInterrupted carrying that result, with the outputs closed."""

    class Sink:
        def start(self, description, boundary):
            self.times = []

        def write(self, snapshot):
            self.times.append(snapshot.time)

        def close(self, outcome=None):
            self.outcome = outcome

    seen = []

    def interrupt_after_some_steps(t, meridian):
        seen.append((t, meridian.nodes.copy()))
        if len(seen) == 5:
            raise KeyboardInterrupt

    sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.CircularChannel(), size_ratio=0.9, capillary_number=0.05,
                        nodes=17, solver=AxisymmetricSolver())
    sink = Sink()
    with pytest.raises(RunInterrupted) as stop:
        sim.run(interrupt_after_some_steps, outputs=[sink], save_interval=0.01)
    result = stop.value.result
    assert result.run.outcome == "interrupted" and not result.run.steady and result.run.steps == 5
    assert result.run.time == seen[-1][0] and np.array_equal(result.run.points, seen[-1][1])
    assert sink.outcome == "interrupted" and sink.times[-1] == result.run.time
    assert result.summary()["state"] == f"last accepted state (t = {result.run.time:.4g})"
    diverged = ck.Simulation(law=ck.get_law("nh"), flow=ck.CircularChannel(), size_ratio=0.9, capillary_number=2.0,
                             nodes=9, solver=AxisymmetricSolver()).run(outputs=[sink])
    assert diverged.run.outcome == "diverged" and sink.outcome == "diverged"


@pytest.mark.parametrize("solver", [AdaptiveRK23(), RKC2()])
def test_the_solvers_turn_an_interrupt_into_the_last_accepted_state(solver):
    """A KeyboardInterrupt inside a velocity evaluation: the run returns the last accepted step."""
    sphere = ck.icosphere(1)
    calls, accepted = [0], []

    def shrink(x):
        calls[0] += 1
        if calls[0] == 40:
            raise KeyboardInterrupt
        return -0.1 * x

    result = solver.run(shrink, sphere, StopCriteria(max_time=100.0), progress=lambda t, m: accepted.append(m.points))
    assert result.outcome == "interrupted" and result.steps == len(accepted) > 0
    assert np.array_equal(result.points, accepted[-1]) and result.reason.startswith("interrupted")
