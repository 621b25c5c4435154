"""The ``capsulekit`` command line: help, version, law listing."""

import json
import subprocess
import sys

from typer.testing import CliRunner

import capsulekit as ck
from capsulekit.cli import app
from capsulekit.outcomes import OUTCOMES

runner = CliRunner()


def test_version_and_help():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and ck.__version__ in result.output
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0 and "laws" in result.output


def test_laws_lists_every_registered_law():
    result = runner.invoke(app, ["laws"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    for name in ck.available_laws():
        assert name in result.output


def test_module_entry_point_runs():
    out = subprocess.run([sys.executable, "-m", "capsulekit", "--version"], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == f"capsulekit {ck.__version__}"


def test_simulate_writes_a_summary_and_every_output(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))  # rerun writes analytics under $HOME
    monkeypatch.setenv("MESA_SHADER_CACHE_DIR", str(tmp_path / "mesa"))
    out = tmp_path / "run"
    result = runner.invoke(app, ["simulate", "--geometry", "shear", "--law", "sk", "--law-param", "C=2",
                                 "--ca", "0.05", "--nodes", "162", "--max-time", "0.05",
                                 "--save-interval", "0.02", "--out", str(out)], env={"COLUMNS": "200"})
    assert result.exit_code == OUTCOMES["max-time"].exit_code, result.output  # not settled by --max-time
    summary = json.loads((out / "summary.json").read_text())
    assert summary["law_parameters"] == {"shear_modulus": 1.0, "area_ratio": 2.0}
    assert summary["size_ratio"] == 1.0  # the shear default
    assert {"steady", "reason", "D12", "angle_deg", "volume_drift", "steps"} <= set(summary)
    for path in ("vtk/capsule.pvd", "vtk/capsule_00000.vtp", "capsule.rrd", "figures/profile.png",
                 "figures/history.png", "figures/tension_3d.png", "figures/profile.gif"):
        assert (out / path).exists(), path
        assert str(out / path.split("/")[0]) in result.output.replace("\n", "")  # told where to look
    bare = tmp_path / "bare"
    result = runner.invoke(app, ["simulate", "--geometry", "shear", "--nodes", "162", "--max-time", "0.02",
                                 "--no-vtk", "--no-rerun", "--no-figures", "--out", str(bare)])
    assert result.exit_code == OUTCOMES["max-time"].exit_code, result.output
    assert sorted(p.name for p in bare.iterdir()) == ["summary.json"]


def test_simulate_rejects_bad_input_clearly(tmp_path):
    result = runner.invoke(app, ["simulate", "--geometry", "hexagonal", "--out", str(tmp_path)])
    assert result.exit_code != 0 and "unknown geometry" in result.output
    result = runner.invoke(app, ["simulate", "--law", "mooney", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "available" in result.output
    result = runner.invoke(app, ["simulate", "--law-param", "C", "--out", str(tmp_path)])
    assert result.exit_code != 0 and "NAME=VALUE" in result.output
    result = runner.invoke(app, ["simulate", "--ca", "-1", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "capillary number must be positive" in result.output
    result = runner.invoke(app, ["simulate", "--save-interval", "0", "--out", str(tmp_path)])
    assert result.exit_code != 0 and "must be positive" in result.output


def test_simulate_with_the_axisymmetric_solver(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("MESA_SHADER_CACHE_DIR", str(tmp_path / "mesa"))
    out = tmp_path / "axi"
    result = runner.invoke(app, ["simulate", "--geometry", "circular", "--solver", "axisymmetric", "--nodes", "17",
                                 "--size-ratio", "0.7", "--ca", "0.1", "--max-time", "0.5", "--out", str(out)],
                           env={"COLUMNS": "200"})
    assert result.exit_code == OUTCOMES["max-time"].exit_code, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "axisymmetric" and summary["nodes"] == 17 and 1.0 < summary["vo_over_V"] < 2.0
    for path in ("vtk/capsule.pvd", "vtk/channel.vtp", "capsule.rrd", "figures/profile.png", "figures/profile.gif"):
        assert (out / path).exists(), path
    result = runner.invoke(app, ["simulate", "--geometry", "square", "--solver", "axisymmetric", "--out", str(out)])
    assert result.exit_code != 0 and "circular" in result.output


def test_make_demo_runs_from_a_clean_copy_of_the_repository(tmp_path):
    """`make demo` on the tracked files only, with this test run's environment as the venv and a
    coarse case (DEMO_ARGS) so that it takes seconds; the default case is the same command."""
    import os
    import shutil
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    files = subprocess.run(["git", "-C", str(root), "ls-files"], capture_output=True, text=True, check=True)
    clone = tmp_path / "clone"
    for name in files.stdout.splitlines():
        if (root / name).is_file():
            (clone / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(root / name, clone / name)
    venv = Path(sys.prefix)
    assert (venv / "bin" / "capsulekit").exists()
    stamp = tmp_path / "installed"  # newer than the copied pyproject files: make installs nothing
    stamp.touch()
    env = {**os.environ, "HOME": str(tmp_path / "home"), "CAPSULEKIT_CACHE": str(tmp_path / "cache"),
           "MESA_SHADER_CACHE_DIR": str(tmp_path / "mesa")}
    args = "--nodes 162 --size-ratio 0.6 --save-interval 0.5 --wall-element-size 0.5"  # steady at t = 3.3, seconds
    inverse = "DEMO_INVERSE_ARGS=--method paper --no-overlays"  # the scalar paper fit: seconds (contours: tests/test_inverse.py)
    run = subprocess.run(["make", "demo", f"VENV={venv}", f"STAMP={stamp}", f"DEMO_ARGS={args}", inverse], cwd=clone, env=env,
                         check=False,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    out = clone / "demo-output"
    for path in ("summary.json", "vtk/capsule.pvd", "vtk/channel.vtp", "capsule.rrd", "figures/profile.png"):
        assert (out / path).exists(), path
    summary = json.loads((out / "summary.json").read_text())
    assert summary["geometry"] == "SquareChannel" and summary["size_ratio"] == 0.6 and summary["law"] == "NeoHookean"
    assert summary["outcome"] == "steady"
    again = subprocess.run(["make", "demo", f"VENV={venv}", f"STAMP={stamp}", f"DEMO_ARGS={args}", inverse], cwd=clone,
                           env=env, check=False, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout[-2000:]  # a second demo replaces the first (--overwrite)
    assert "where to look" in run.stdout
    assert (out / "inverse" / "capsules.csv").exists() and "Verdict" in run.stdout and "nh (paper)" in run.stdout
    assert "factoring the wall matrix" in " ".join(run.stdout.split())  # a fresh cache: the pause is explained


def test_a_steady_state_with_a_stretched_tip_asks_for_a_finer_check():
    from capsulekit import cli

    base = {"steady": True, "reason": "steady", "L": 3.5}
    for tip, asked in ((1.3, False), (6.33, True)):
        with cli.console.capture() as captured:
            cli._print_summary({**base, "tip_stretch": tip})
        text = captured.get()
        assert "tip_stretch" in text and ("rerun one resolution finer" in text) == asked
    with cli.console.capture() as captured:
        cli._print_summary({**base, "steady": False, "tip_stretch": 6.33})  # not steady: nothing to check
    assert "rerun one resolution finer" not in captured.get()


def test_validate_shows_each_run_as_it_starts_and_a_reference_only_where_there_is_one(monkeypatch):
    from capsulekit import verification
    from capsulekit.verification import runs

    def case():
        runs.log.info("running %s", "square-nh-fake")
        yield {"case": "fake", "quantity": "q", "measured": 1.5, "reference": None, "rel_error": None, "note": ""}
        yield {"case": "fake", "quantity": "p", "measured": 0.0, "reference": 1.0, "rel_error": 1.0, "note": ""}

    monkeypatch.setitem(verification.CASES, "fake", case)
    result = runner.invoke(app, ["validate", "fake"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert "running square-nh-fake" in result.output
    assert "fake: q = 1.5\n" in result.output and "fake: p = 0 (reference 1)" in result.output


def test_validate_lists_every_case_with_its_whole_first_sentence_in_plain_text():
    from capsulekit.verification import CASES

    result = runner.invoke(app, ["validate"], env={"COLUMNS": "400"})
    assert result.exit_code == 0
    lines = {line.split(":")[0]: line for line in result.output.splitlines() if line}
    assert set(lines) == set(CASES)
    assert lines["fig3-profiles"].endswith("against the paper's (FIG3_PARACHUTES).")  # whole, the role gone
    assert not any(":data:" in line or "``" in line for line in lines.values())
