"""Every example runs at coarse resolution and gives its key number, so none can rot."""

import importlib.util
from pathlib import Path

import meshio
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_membrane_inflation(tmp_path):
    results = load("membrane_inflation").run(tmp_path, level=2)
    for name, r in results.items():
        # uniform inflation is exact on an inscribed mesh; the area-weighted Laplace load too
        assert r["tension_inflated"] == pytest.approx(r["tension_closed_form"], rel=1e-10)
        assert r["laplace_load"] == pytest.approx(r["laplace_closed_form"], rel=1e-2)
        cells = meshio.read(tmp_path / f"capsule_{name}.vtu").cell_data
        assert {"tau1", "tau2", "lambda1", "lambda2", "buckling", "tension_isotropic"} <= set(cells)
