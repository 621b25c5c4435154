"""The ``capsulekit`` command line: help, version, law listing."""

import subprocess
import sys

from typer.testing import CliRunner

import capsulekit as ck
from capsulekit.cli import app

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
