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
