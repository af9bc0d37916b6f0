"""Tests of the Decraemer fibre-recruitment ligament law and the linear spring.

Expected values come from MODEL.md section 3 (reference table values) or from an
independent method (scipy quadrature of the defining double integral, finite
differences), never from the code under test.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import integrate

from finger_sim.forces.ligament import (
    DEFAULT_DAMPING,
    SIGMA_BAR_Z,
    estimate_parameters,
    ligament_tension,
    recruitment_integral,
    sigma_bar,
    sigma_bar_integral,
    sigma_bar_slope,
)
from finger_sim.forces.spring import spring_tension


def g(u):
    return math.exp(-2.0 * (2.0 * u - 1.0) ** 2)


Z_QUAD = integrate.quad(g, 0.0, np.inf, epsabs=1e-14, epsrel=1e-13)[0]


def sigma_bar_dblquad(t):
    """MODEL.md definition: (1/Z) int_0^t int_0^s g(u) du ds, by scipy.dblquad."""
    val = integrate.dblquad(lambda u, s: g(u), 0.0, t, 0.0, lambda s: s,
                            epsabs=1e-14, epsrel=1e-12)[0]
    return val / Z_QUAD


# Ligament parameters used below: PIP PCL central (ulnar), K = 300 N, eps* = 4.84 %.
K = 300.0
EPS = 0.0484
L0 = 15.0


# ----------------------------------------------------------------- dimensionless law
def test_reference_values():
    assert sigma_bar(0.5) == pytest.approx(0.088245, rel=1e-4)
    assert sigma_bar(1.0) == pytest.approx(0.48836, rel=1e-4)
    assert sigma_bar(2.0) == pytest.approx(1.486188, rel=1e-4)


def test_normalisation_constant():
    assert SIGMA_BAR_Z == pytest.approx(0.6124, abs=5e-5)
    assert SIGMA_BAR_Z == pytest.approx(Z_QUAD, rel=1e-12)
    assert recruitment_integral(50.0) == pytest.approx(Z_QUAD, rel=1e-12)


@pytest.mark.parametrize("t", [1e-3, 0.01, 0.049, 0.05, 0.051, 0.2, 0.5, 0.8, 1.0, 1.3, 1.7, 2.0])
def test_sigma_bar_against_double_integral(t):
    assert sigma_bar(t) == pytest.approx(sigma_bar_dblquad(t), rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("s", [1e-4, 0.02, 0.05, 0.3, 1.0, 1.9])
def test_inner_integral_against_quad(s):
    ref = integrate.quad(g, 0.0, s, epsabs=1e-15, epsrel=1e-13)[0]
    assert recruitment_integral(s) == pytest.approx(ref, rel=1e-10)
    assert sigma_bar_slope(s) == pytest.approx(ref / Z_QUAD, rel=1e-10)


def test_tangent_modulus_at_t1():
    # G(1)/Z = 2 erf(sqrt2) / (1 + erf(sqrt2)) = 0.97672: 97.6 % of E_inf at t = 1.
    assert sigma_bar_slope(1.0) == pytest.approx(0.976, abs=1e-3)
    assert sigma_bar_slope(1.0) == pytest.approx(2 * math.erf(math.sqrt(2)) / (1 + math.erf(math.sqrt(2))),
                                                 rel=1e-12)


def test_regions_and_continuation():
    assert sigma_bar(0.0) == 0.0 and sigma_bar(-1.0) == 0.0
    assert sigma_bar_slope(0.0) == 0.0 and sigma_bar_slope(-0.5) == 0.0
    assert sigma_bar_integral(0.0) == 0.0 and sigma_bar_integral(-3.0) == 0.0
    # slope-1 continuation beyond t = 2
    s2 = sigma_bar(2.0)
    for t in (2.0 + 1e-12, 2.5, 3.0, 10.0):
        assert sigma_bar(t) == pytest.approx(s2 + (t - 2.0), rel=1e-14)
        assert sigma_bar_slope(t) == 1.0
    # continuity of value and slope at t = 2 (exact slope there is 1 - 1.2e-9)
    assert abs(sigma_bar(2.0 - 1e-9) - (s2 - 1e-9)) < 1e-14
    assert sigma_bar_slope(2.0) == pytest.approx(1.0, abs=2e-9)


@pytest.mark.parametrize("t", [0.01, 0.049, 0.05, 0.3, 1.0, 1.99, 2.0, 2.01, 3.5])
def test_slope_and_integral_by_finite_difference(t):
    h = 1e-6
    fd = (sigma_bar(t + h) - sigma_bar(t - h)) / (2 * h)
    assert sigma_bar_slope(t) == pytest.approx(fd, rel=1e-6, abs=1e-10)
    fd_i = (sigma_bar_integral(t + h) - sigma_bar_integral(t - h)) / (2 * h)
    assert sigma_bar(t) == pytest.approx(fd_i, rel=1e-6, abs=1e-10)


@pytest.mark.parametrize("t", [0.03, 0.2, 1.0, 2.0, 3.0])
def test_integral_against_quad(t):
    ref = integrate.quad(sigma_bar_dblquad_fast, 0.0, t, epsabs=1e-14, epsrel=1e-11)[0]
    assert sigma_bar_integral(t) == pytest.approx(ref, rel=1e-8)


def sigma_bar_dblquad_fast(t):
    # sigma_bar from a single quad of G (G itself by quad) for the outer integration
    if t <= 2.0:
        return integrate.quad(lambda s: integrate.quad(g, 0.0, s, epsabs=1e-15)[0], 0.0, t,
                              epsabs=1e-15, epsrel=1e-12)[0] / Z_QUAD
    return sigma_bar_dblquad_fast(2.0) + (t - 2.0)


def test_small_t_smooth_and_positive():
    # toe region starts quadratically: sigma_bar ~ g(0) t^2 / (2 Z)
    for t in (1e-12, 1e-8, 1e-5):
        assert sigma_bar(t) == pytest.approx(math.exp(-2) * t * t / (2 * Z_QUAD), rel=1e-4)
        assert sigma_bar(t) > 0.0
    # series / closed-form switch at t = 0.05 is seamless
    # (the value rises by slope * 1e-13 = 1.26e-15 across the step; mismatch < 3e-16)
    a, b = sigma_bar(0.05 - 1e-13), sigma_bar(0.05)
    assert b > a
    assert abs((b - a) - sigma_bar_slope(0.05) * 1e-13) < 3e-16


# ----------------------------------------------------------------- ligament element
def test_slack_is_exactly_zero():
    for length in (L0, L0 - 1e-12, L0 - 2.0, 0.5 * L0):
        for rate in (0.0, 5.0, -5.0):
            out = ligament_tension(length, rate, L0, K, EPS, DEFAULT_DAMPING)
            assert out == (0.0, 0.0, 0.0)


def test_tension_formula_and_damping():
    length = L0 * (1 + EPS)              # t = 1
    f, df, e = ligament_tension(length, 0.0, L0, K, EPS, DEFAULT_DAMPING)
    assert f == pytest.approx(K * EPS * 0.48836, rel=1e-4)
    assert df == pytest.approx(K * sigma_bar_slope(1.0) / L0, rel=1e-12)
    f2, df2, e2 = ligament_tension(length, 2.0, L0, K, EPS, DEFAULT_DAMPING)
    assert f2 == pytest.approx(f + DEFAULT_DAMPING * 2.0, rel=1e-14)
    assert df2 == df and e2 == e
    # fast shortening cannot make it push: clamped at zero, stiffness 0, energy kept
    f3, df3, e3 = ligament_tension(length, -1e4, L0, K, EPS, DEFAULT_DAMPING)
    assert f3 == 0.0 and df3 == 0.0 and e3 == e > 0.0


def _t_to_length(t, l0=L0, eps=EPS):
    return l0 * (1.0 + t * eps)


@pytest.mark.parametrize("t", [0.02, 0.3, 0.7, 1.0, 1.5, 1.999, 2.0, 2.001, 2.5, 4.0])
def test_stiffness_by_central_difference(t):
    length = _t_to_length(t)
    h = 1e-6
    fp = ligament_tension(length + h, 0.0, L0, K, EPS, 0.0)[0]
    fm = ligament_tension(length - h, 0.0, L0, K, EPS, 0.0)[0]
    df = ligament_tension(length, 0.0, L0, K, EPS, 0.0)[1]
    assert df == pytest.approx((fp - fm) / (2 * h), rel=1e-6)


@pytest.mark.parametrize("t", [0.02, 0.4, 1.0, 1.999, 2.0, 2.3, 5.0])
def test_energy_derivative_is_tension(t):
    length = _t_to_length(t)
    h = 1e-5
    ep = ligament_tension(length + h, 0.0, L0, K, EPS, DEFAULT_DAMPING)[2]
    em = ligament_tension(length - h, 0.0, L0, K, EPS, DEFAULT_DAMPING)[2]
    f = ligament_tension(length, 0.0, L0, K, EPS, DEFAULT_DAMPING)[0]
    assert f == pytest.approx((ep - em) / (2 * h), rel=1e-6)


@pytest.mark.parametrize("t", [0.5, 1.0, 2.0, 3.0])
def test_energy_equals_work_of_tension(t):
    length = _t_to_length(t)
    work = integrate.quad(lambda x: ligament_tension(x, 0.0, L0, K, EPS, 0.0)[0],
                          L0, length, epsabs=1e-12, epsrel=1e-11, points=[_t_to_length(2.0)]
                          if t > 2 else None)[0]
    # starting below l0 adds nothing: slack contributes no work
    work_from_slack = integrate.quad(lambda x: ligament_tension(x, 0.0, L0, K, EPS, 0.0)[0],
                                     L0 - 1.0, L0)[0]
    assert work_from_slack == 0.0
    assert ligament_tension(length, 0.0, L0, K, EPS, 0.0)[2] == pytest.approx(work, rel=1e-9)


def test_mechanostat_round_trip():
    l_rest, l_max = 15.8, 17.1
    eps_star, l0 = estimate_parameters(l_rest, l_max)
    assert (l_rest - l0) / l0 == pytest.approx(eps_star / 4, rel=1e-12)
    assert (l_max - l0) / l0 == pytest.approx(5 * eps_star / 4, rel=1e-12)
    # hand computation: eps* = 4*1.3/(79 - 17.1) = 5.2/61.9 = 0.0840064620...
    assert eps_star == pytest.approx(5.2 / 61.9, rel=1e-12)
    assert l0 == pytest.approx(4 * 15.8 / (5.2 / 61.9 + 4), rel=1e-12)


@pytest.mark.parametrize("l_rest,l_max", [(10.0, 10.0), (10.0, 9.0), (10.0, 50.0), (10.0, 60.0),
                                          (0.0, 1.0), (-1.0, 2.0)])
def test_mechanostat_invalid(l_rest, l_max):
    with pytest.raises(ValueError, match="estimate_parameters"):
        estimate_parameters(l_rest, l_max)


@settings(max_examples=200, deadline=None)
@given(
    l0=st.floats(1.0, 40.0),
    k=st.floats(1.0, 5000.0),
    eps_star=st.floats(0.005, 0.5),
    strains=st.lists(st.floats(-0.3, 1.5), min_size=2, max_size=30),
)
def test_tension_monotone_in_length(l0, k, eps_star, strains):
    lengths = sorted(l0 * (1.0 + s) for s in strains)
    out = [ligament_tension(x, 0.0, l0, k, eps_star, DEFAULT_DAMPING) for x in lengths]
    tensions = [o[0] for o in out]
    for a, b in zip(tensions, tensions[1:]):
        assert b >= a
    for o in out:
        assert o[0] >= 0.0 and o[1] >= 0.0 and o[2] >= 0.0


# ----------------------------------------------------------------- linear spring
def test_spring_two_sided():
    f, df, e = spring_tension(12.0, 0.0, 10.0, 3.0, 0.1)
    assert (f, df, e) == (6.0, 3.0, 6.0)
    f, df, e = spring_tension(9.0, 2.0, 10.0, 3.0, 0.1)
    assert f == pytest.approx(-3.0 + 0.2) and df == 3.0 and e == pytest.approx(1.5)


def test_spring_tension_only():
    assert spring_tension(9.0, 5.0, 10.0, 3.0, 0.1, True) == (0.0, 0.0, 0.0)
    assert spring_tension(10.0, 5.0, 10.0, 3.0, 0.1, True) == (0.0, 0.0, 0.0)
    f, df, e = spring_tension(11.0, 1.0, 10.0, 3.0, 0.1, True)
    assert f == pytest.approx(3.1) and df == 3.0 and e == pytest.approx(1.5)
    f, df, e = spring_tension(11.0, -100.0, 10.0, 3.0, 0.1, True)
    assert f == 0.0 and df == 0.0 and e == pytest.approx(1.5)


def test_spring_energy_and_derivative():
    h = 1e-6
    for length in (8.0, 10.5, 13.0):
        ep = spring_tension(length + h, 0.0, 10.0, 3.0, 0.0)[2]
        em = spring_tension(length - h, 0.0, 10.0, 3.0, 0.0)[2]
        f = spring_tension(length, 0.0, 10.0, 3.0, 0.0)[0]
        assert f == pytest.approx((ep - em) / (2 * h), rel=1e-6)
