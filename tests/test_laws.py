"""Contract tests run over every registered membrane law (built-ins and plugins), plus the closed
forms of the NH and SK laws (paper eqs. 11 and 12)."""

import warnings
from importlib.metadata import EntryPoint

import numpy as np
import pytest
from scipy.optimize import brentq

import capsulekit as ck
from capsulekit import plugins

FD_STEP = 1e-6
FD_TOL = 1e-7  # central differences: O(h²) truncation plus round-off ε/h ≈ 1e-10 on O(1) values
MODULUS_TOL = 1e-6
CLOSED_FORM_TOL = 1e-12

LAWS = ck.available_laws()
STRETCHES = np.meshgrid(np.linspace(0.6, 2.2, 9), np.linspace(0.5, 1.9, 8))


@pytest.fixture(params=LAWS)
def law(request):
    return ck.get_law(request.param)


def invariants(l1, l2):
    return l1**2 + l2**2 - 2, (l1 * l2) ** 2 - 1


def test_builtins_and_the_example_plugin_are_registered():
    assert {"nh", "sk", "es", "mr", "yeoh"} <= set(LAWS)


def test_denergy_matches_finite_differences_of_energy(law):
    I1, I2 = invariants(*STRETCHES)
    w1, w2 = law.denergy(I1, I2)
    fd1 = (law.energy(I1 + FD_STEP, I2) - law.energy(I1 - FD_STEP, I2)) / (2 * FD_STEP)
    fd2 = (law.energy(I1, I2 + FD_STEP) - law.energy(I1, I2 - FD_STEP)) / (2 * FD_STEP)
    assert np.allclose(w1, fd1, rtol=FD_TOL, atol=FD_TOL)
    assert np.allclose(w2, fd2, rtol=FD_TOL, atol=FD_TOL)


def test_d2energy_matches_finite_differences_of_denergy(law):
    I1, I2 = invariants(*STRETCHES)
    w11, w12, w22 = law.d2energy(I1, I2)
    a1, a2 = law.denergy(I1 + FD_STEP, I2)
    b1, b2 = law.denergy(I1 - FD_STEP, I2)
    c1, c2 = law.denergy(I1, I2 + FD_STEP)
    d1, d2 = law.denergy(I1, I2 - FD_STEP)
    tol = 1e-6  # the default d2energy is itself a finite difference
    assert np.allclose(w11, (a1 - b1) / (2 * FD_STEP), rtol=tol, atol=tol)
    assert np.allclose(w12, (a2 - b2) / (2 * FD_STEP), rtol=tol, atol=tol)
    assert np.allclose(w12, (c1 - d1) / (2 * FD_STEP), rtol=tol, atol=tol)
    assert np.allclose(w22, (c2 - d2) / (2 * FD_STEP), rtol=tol, atol=tol)


def test_tensions_are_the_stretch_derivatives_of_the_energy(law):
    """τ1 = (1/λ2) ∂w/∂λ1: the shared tension formula against finite differences in λ."""
    l1, l2 = STRETCHES
    t1, t2 = law.tensions(l1, l2)
    w = lambda a, b: law.energy(*invariants(a, b))
    dw1 = (w(l1 + FD_STEP, l2) - w(l1 - FD_STEP, l2)) / (2 * FD_STEP)
    dw2 = (w(l1, l2 + FD_STEP) - w(l1, l2 - FD_STEP)) / (2 * FD_STEP)
    assert np.allclose(t1, dw1 / l2, rtol=FD_TOL, atol=FD_TOL)
    assert np.allclose(t2, dw2 / l1, rtol=FD_TOL, atol=FD_TOL)


def test_a_non_positive_shear_modulus_is_refused(law):
    with pytest.raises(ValueError, match="shear_modulus"):
        type(law)(shear_modulus=0.0)


def test_zero_tension_and_energy_at_rest(law):
    assert np.allclose(law.tensions(1.0, 1.0), 0.0, atol=1e-15)
    assert law.energy(0.0, 0.0) == pytest.approx(law.energy(0.0, 0.0))  # finite
    assert np.all(law.energy(*invariants(*STRETCHES)) >= law.energy(0.0, 0.0) - 1e-14)


def test_tensions_are_symmetric(law):
    l1, l2 = STRETCHES
    t1, t2 = law.tensions(l1, l2)
    s1, s2 = law.tensions(l2, l1)
    assert np.allclose(t1, s2, rtol=1e-14) and np.allclose(t2, s1, rtol=1e-14)
    iso1, iso2 = law.tensions(l1, l1)
    assert np.allclose(iso1, iso2, rtol=1e-14)


def test_small_strain_shear_modulus_is_shear_modulus(law):
    """Pure shear λ1 = 1 + ε, λ2 = 1/(1 + ε): τ1 − τ2 ≈ 2 G_s (ε1 − ε2) with ε = ln λ."""
    eps = 1e-5
    t1, t2 = law.tensions(1 + eps, 1 / (1 + eps))
    assert (t1 - t2) / (4 * np.log1p(eps)) == pytest.approx(law.shear_modulus, rel=MODULUS_TOL)


@pytest.mark.parametrize("name, params, expected", [
    ("nh", {}, 3.0), ("sk", {"C": 1.0}, 3.0), ("sk", {"C": 0.5}, 2.0), ("sk", {"C": 10.0}, 21.0),
    ("es", {}, 3.0), ("es", {"K": 1.0}, 1.0), ("es", {"K": 10.0}, 10.0),
    ("mr", {"psi": 0.0}, 3.0), ("mr", {"psi": 0.5}, 3.0), ("mr", {"psi": 1.0}, 3.0)])
def test_small_strain_area_modulus(name, params, expected):
    # NH: K_s = 3 G_s; SK: K_s = G_s (1 + 2C) (paper §III B)
    assert ck.get_law(name, **params).area_modulus == pytest.approx(expected, rel=MODULUS_TOL)


def test_neo_hookean_uniaxial_tension_closed_form():
    """τ2 = 0 gives λ2 = λ1^(−1/2) and τ1/G_s = λ1^(3/2) − λ1^(−3/2) (paper eq. 11)."""
    law = ck.get_law("nh", shear_modulus=2.0)
    for l1 in [0.7, 1.0, 1.3, 2.0, 3.5]:
        l2 = brentq(lambda s, l1=l1: law.tensions(l1, s)[1], 0.2, 3.0, xtol=1e-15)
        assert l2 == pytest.approx(l1**-0.5, rel=1e-12)
        assert law.tensions(l1, l2)[0] / 2.0 == pytest.approx(l1**1.5 - l1**-1.5, rel=1e-10, abs=1e-14)


@pytest.mark.parametrize("C", [0.5, 1.0, 5.0])
def test_skalak_tensions_closed_form(C):
    """τ1 = G_s/(λ1λ2)[λ1²(λ1² − 1) + C J²(J² − 1)] (paper eq. 12)."""
    law = ck.get_law("sk", shear_modulus=0.7, C=C)
    l1, l2 = STRETCHES
    J2 = (l1 * l2) ** 2
    expected = 0.7 / (l1 * l2) * (l1**2 * (l1**2 - 1) + C * J2 * (J2 - 1))
    assert np.allclose(law.tensions(l1, l2)[0], expected, rtol=CLOSED_FORM_TOL)


def test_neo_hookean_tensions_closed_form():
    law = ck.get_law("nh")
    l1, l2 = STRETCHES
    expected = 1 / (l1 * l2) * (l1**2 - 1 / (l1 * l2) ** 2)
    assert np.allclose(law.tensions(l1, l2)[0], expected, rtol=CLOSED_FORM_TOL)


def test_nh_softens_and_sk_hardens_under_isotropic_tension():
    """Isotropic stretch λ: the NH tension saturates at G_s (τ = G_s(1 − λ⁻⁶), strain-softening),
    the SK secant modulus τ/(λ − 1) grows (strain-hardening) (paper §III B, Barthès-Biesel 2002)."""
    lam = np.array([1.2, 1.5, 2.0, 3.0])
    nh = ck.get_law("nh").tensions(lam, lam)[0]
    sk = ck.get_law("sk").tensions(lam, lam)[0]
    assert np.allclose(nh, 1 - lam**-6.0, rtol=CLOSED_FORM_TOL)
    assert np.all(np.diff(nh / (lam - 1)) < 0) and np.all(np.diff(sk / (lam - 1)) > 0)


@pytest.mark.parametrize("K", [1.0, 3.0, 10.0])
def test_evans_skalak_isotropic_and_constant_area_closed_forms(K):
    """Isotropic λ: τ = K_s (λ² − 1). At constant area (λ2 = 1/λ1) only the shear term acts:
    τ1 = (1/λ2) ∂w/∂λ1 = (G_s/2)(1/λ2² − 1/λ1²) = (G_s/2)(λ1² − λ1⁻²) = −τ2, whatever K_s."""
    law = ck.get_law("es", shear_modulus=0.7, K=K)
    lam = np.linspace(0.7, 2.0, 9)
    assert np.allclose(law.tensions(lam, lam)[0], 0.7 * K * (lam**2 - 1), rtol=CLOSED_FORM_TOL, atol=1e-15)
    t1, t2 = law.tensions(lam, 1 / lam)
    assert np.allclose(t1, 0.35 * (lam**2 - lam**-2), rtol=1e-12, atol=1e-14)
    assert np.allclose(t2, -t1, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("psi", [0.0, 0.3, 1.0])
def test_mooney_rivlin_isotropic_tension_closed_form(psi):
    """τ = G_s [ψ (1 − λ⁻⁶) + (1 − ψ)(λ² − λ⁻⁴)]; ψ = 1 is NH everywhere."""
    law = ck.get_law("mr", shear_modulus=1.3, psi=psi)
    lam = np.linspace(0.7, 2.5, 10)
    expected = 1.3 * (psi * (1 - lam**-6) + (1 - psi) * (lam**2 - lam**-4))
    assert np.allclose(law.tensions(lam, lam)[0], expected, rtol=CLOSED_FORM_TOL, atol=1e-15)
    if psi == 1.0:
        l1, l2 = STRETCHES
        assert np.allclose(law.tensions(l1, l2), ck.get_law("nh", shear_modulus=1.3).tensions(l1, l2), rtol=1e-12)


def test_the_mooney_rivlin_family_goes_from_softening_to_hardening():
    lam = np.array([1.2, 1.5, 2.0, 3.0])
    secant = {psi: ck.get_law("mr", psi=psi).tensions(lam, lam)[0] / (lam - 1) for psi in (0.0, 0.5, 1.0)}
    assert np.all(np.diff(secant[1.0]) < 0)  # NH: softening at every stretch
    assert secant[0.0][-1] > secant[0.0][-2] and secant[0.5][-1] > secant[0.5][-2]  # ψ < 1: hardening at large λ
    assert np.all(secant[0.0] > secant[0.5]) and np.all(secant[0.5] > secant[1.0])  # stiffer as ψ falls


def test_unknown_law_lists_the_available_ones():
    with pytest.raises(ValueError, match=r"unknown law 'mooney'; available: \['es', 'mr', 'nh', 'sk'"):
        ck.get_law("mooney")


def test_unknown_parameter_lists_the_accepted_ones():
    with pytest.raises(ck.ParameterError, match=r"has no parameter 'D'.*'C'.*'area_ratio'"):
        ck.get_law("sk", D=1.0)
    with pytest.raises(ck.ParameterError, match="exceed -1/2"):
        ck.get_law("sk", C=-1.0)
    with pytest.raises(ck.ParameterError, match="positive"):
        ck.get_law("nh", shear_modulus=0.0)


def test_law_instances_pass_through_get_law():
    law = ck.Skalak(area_ratio=2.0)
    assert ck.get_law(law) is law
    assert law.parameters() == {"shear_modulus": 1.0, "area_ratio": 2.0}


def test_broken_or_shadowing_plugins_warn_and_do_not_break_the_registry(monkeypatch):
    fake = [EntryPoint("nh", "capsulekit_yeoh:Yeoh", "capsulekit.laws"),
            EntryPoint("broken", "no_such_module:Law", "capsulekit.laws")]
    monkeypatch.setattr(plugins, "entry_points", lambda group: fake)
    plugins.available.cache_clear()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            parts = plugins.available("laws")
        messages = " ".join(str(w.message) for w in caught)
        assert "shadows a built-in" in messages and "failed to load" in messages
        assert parts["nh"] is ck.NeoHookean and "broken" not in parts
    finally:
        plugins.available.cache_clear()
