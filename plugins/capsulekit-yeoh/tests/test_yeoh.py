"""The example plugin is found through its entry point and behaves as its docstring says."""

import numpy as np
import pytest
from capsulekit_yeoh import Yeoh

import capsulekit as ck


def test_plugin_is_registered_through_the_entry_point():
    assert "yeoh" in ck.available_laws()
    law = ck.get_law("Yeoh", beta=0.25)
    assert isinstance(law, Yeoh) and law.hardening == 0.25


def test_zero_hardening_is_neo_hookean():
    l1, l2 = np.meshgrid(np.linspace(0.7, 2.0, 7), np.linspace(0.6, 1.8, 5))
    t_yeoh = ck.get_law("yeoh", hardening=0.0).tensions(l1, l2)
    t_nh = ck.get_law("nh").tensions(l1, l2)
    assert np.allclose(t_yeoh, t_nh, rtol=1e-13)


def test_hardening_stiffens_large_strain_only():
    nh, yeoh = ck.get_law("nh"), ck.get_law("yeoh", hardening=1.0)
    assert yeoh.area_modulus == pytest.approx(3.0, rel=1e-6)  # NH small-strain K_s
    assert yeoh.tensions(1.001, 1.0)[0] == pytest.approx(nh.tensions(1.001, 1.0)[0], rel=1e-4)
    assert yeoh.tensions(1.8, 1.0)[0] > 1.5 * nh.tensions(1.8, 1.0)[0]


def test_invalid_parameter_is_refused():
    with pytest.raises(ck.ParameterError, match="non-negative"):
        ck.get_law("yeoh", hardening=-1)


def test_the_inverse_runs_on_the_plugin_law_through_a_chart_of_its_own(tmp_path):
    """A registered plugin law is inverted like NH and SK once it has a chart (here a tiny tube chart,
    13 meridian nodes, 2 × 2 cases, about 5 s); without one the inverse names the command that builds it."""
    from capsulekit.charts import ChartSpec, build_chart, read_charts
    from capsulekit.inverse import MissingChartError, infer, read_measurements

    spec = ChartSpec(law="yeoh", law_parameters={"hardening": 0.5}, geometry="circular", nodes=13,
                     size_ratios=(0.8, 0.9), capillary_numbers=(0.04, 0.07))
    build_chart(spec, tmp_path / "yeoh.h5", workers=2)
    (chart,) = read_charts(tmp_path / "yeoh.h5")
    a, ca, ell = 0.86, 0.05, 30.0
    q = chart.query(a, ca)
    table = read_measurements({"capsule": ["y1"], "channel": ["circular"], "ell_um": [ell],
                               "L_um": [q["L"] * ell], "Lp_um": [q["Lp"] * ell], "a_app_um": [q["a_app"] * ell],
                               "vo_mm_s": [q["vo_over_V"] * 0.04 * ca * 1e3], "mu_Pa_s": [1.0]})
    result = infer(table, ["yeoh"], charts=[chart], methods=("likelihood",), resolution=False)
    (fit,) = result.fits
    assert fit.status == "fitted" and fit.chart == chart.key and "yeoh" in result.charts["yeoh (circular)"]
    assert fit.size_ratio == pytest.approx(a, abs=0.003) and fit.ca == pytest.approx(ca, rel=0.03)
    assert fit.Gs_N_m == pytest.approx(0.04, rel=0.03)
    with pytest.raises(MissingChartError, match="capsulekit chart build --law yeoh --geometry circular"):
        infer(table, ["yeoh"], charts=[], methods=("likelihood",))
