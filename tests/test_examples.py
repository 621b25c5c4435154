"""Every example runs at coarse resolution and gives its key number, so none can rot."""

import importlib.util
import math
import sys
from pathlib import Path

import meshio
import numpy as np
import pytest
from PIL import Image

import capsulekit as ck

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses resolve string annotations through the module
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


# The channel runs below use 162 nodes, a coarse short wall and a few tenths of ℓ/V: they check that
# each example runs end to end and gives plausible numbers, not the physics (docs/validation.md does).
COARSE = {"nodes": 162, "wall_element_size": 0.4, "wall_half_length": 3.0}
FD_CONTRACT_TOL = 1e-6


@pytest.fixture(scope="module")
def wall_cache(tmp_path_factory):
    """One wall-factorisation cache for these tests (the coarse wall is factored once), not ~/.cache."""
    return tmp_path_factory.mktemp("wall-cache")


@pytest.fixture
def coarse(wall_cache, tmp_path_factory, monkeypatch):
    """The coarse-run options, with pyvista's (Mesa's) and rerun's per-user files kept out of the
    real home."""
    monkeypatch.setenv("MESA_SHADER_CACHE_DIR", str(tmp_path_factory.mktemp("mesa")))
    monkeypatch.setenv("HOME", str(tmp_path_factory.mktemp("home")))
    monkeypatch.delenv("RERUN", raising=False)
    return {**COARSE, "cache_dir": wall_cache}


def assert_plausible_channel_summary(summary):
    assert math.isfinite(summary["L"]) and summary["L"] > 0
    assert math.isfinite(summary["Lp"]) and summary["Lp"] >= 0
    assert 1.0 < summary["vo_over_V"] < 2.0  # faster than the mean flow, slower than the centreline
    assert math.isfinite(summary["delta_p"]) and summary["delta_p"] > 0
    assert abs(summary["volume_drift"]) < 1e-3


def test_run_one_capsule(tmp_path, coarse):
    summary = load("run_one_capsule").run(tmp_path, max_time=0.2, save_interval=0.1, **coarse)
    assert_plausible_channel_summary(summary)
    assert not summary["steady"] and summary["nodes"] == 162
    assert (tmp_path / "vtk" / "capsule.pvd").is_file() and (tmp_path / "vtk" / "channel.vtp").is_file()
    assert len(list((tmp_path / "vtk").glob("capsule_*.vtp"))) >= 3  # t = 0, about 0.1, the final state
    assert (tmp_path / "capsule.rrd").stat().st_size > 0
    for name in ("profile.png", "history.png", "tension_3d.png", "profile.gif"):
        assert (tmp_path / "figures" / name).stat().st_size > 0


def test_compare_nh_sk(tmp_path, coarse):
    results = load("compare_nh_sk").run(tmp_path, max_time=0.1, **coarse)
    assert set(results) == {"nh", "sk"}
    assert results["nh"]["law"] == "NeoHookean" and results["sk"]["law"] == "Skalak"
    for summary in results.values():
        assert_plausible_channel_summary(summary)
    assert (tmp_path / "profiles_nh_sk.png").stat().st_size > 0


def test_make_movie(tmp_path, coarse):
    movie = load("make_movie").run(tmp_path, max_time=0.2, save_interval=0.1, **coarse)
    assert movie["frames"] >= 3  # t = 0, about 0.1, the final state
    assert movie["rrd"].stat().st_size > 0
    with Image.open(movie["gif"]) as gif:
        assert gif.n_frames == movie["frames"]


def test_write_a_law_plugin(tmp_path, coarse):
    example = load("write_a_law_plugin")
    result = example.run(tmp_path, max_time=0.1, **coarse)
    errors = result["errors"]
    for key in ("denergy_I1", "denergy_I2", "tension1", "tension2", "symmetry"):
        assert errors[key] < FD_CONTRACT_TOL, key
    assert errors["rest_tension"] < 1e-14
    assert errors["shear_modulus"] < 1e-6 and errors["area_modulus"] < 1e-6
    assert result["summary"]["law"] == "MooneyRivlin"
    assert_plausible_channel_summary(result["summary"])
    assert (tmp_path / "profile.png").stat().st_size > 0 and (tmp_path / "summary.json").is_file()
    # ψ = 0 is the neo-Hookean law
    l1, l2 = example.STRETCHES
    assert np.allclose(example.MooneyRivlin(second_invariant_weight=0.0).tensions(l1, l2),
                       ck.NeoHookean().tensions(l1, l2), rtol=1e-13)


def test_run_inverse_recovers_the_example_populations_shear_modulus(tmp_path):
    """The inverse example on its committed measurements (no contours: seconds): the shared G_s under
    the true law holds the truth, 0.036 N/m, within its interval widened to 3 %, and the verdict
    prefers the true law."""
    spec = importlib.util.spec_from_file_location("run_inverse", EXAMPLES / "inverse" / "run_inverse.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    outcome = module.run("nh", tmp_path, contours=False)
    shared = outcome["shared"]
    assert shared.Gs_low_N_m * 0.97 <= 0.036 <= shared.Gs_high_N_m * 1.03
    assert "prefers nh over sk" in outcome["verdict"] and (tmp_path / "fig10.png").exists()
    assert len(outcome["rows"]) == 36  # 18 capsules × 2 methods under the true law
