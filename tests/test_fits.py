"""Fits recover known polynomial / line / sigmoid parameters from synthetic data."""
import numpy as np
import pytest

from finger_sim.analysis.fits import (
    instantaneous_slope, linear_slope_over, polyfit_r2, r_squared, sigmoid, sigmoid_fit,
)

TRUE = np.array([2.0e-4, -1.5e-2, 0.8, 3.0])     # y = 2e-4 x^3 - 0.015 x^2 + 0.8 x + 3


def test_polyfit_exact():
    x = np.linspace(0.0, 90.0, 50)
    y = np.polyval(TRUE, x)
    fit = polyfit_r2(x, y, 3)
    np.testing.assert_allclose(fit.coefs, TRUE, rtol=1e-8)
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(fit.predict(x), y, rtol=1e-10, atol=1e-10)
    coefs, r2, predict = fit                      # unpacks as a 3-tuple
    assert np.array_equal(coefs, fit.coefs) and r2 == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(predict(x), y, rtol=1e-10, atol=1e-10)


def test_polyfit_noisy_and_r2():
    rng = np.random.default_rng(1)
    x = np.linspace(0.0, 90.0, 200)
    y = np.polyval(TRUE, x) + rng.normal(0.0, 0.05, x.size)
    fit = polyfit_r2(x, y, 3)
    np.testing.assert_allclose(fit.coefs, TRUE, rtol=0.05)
    assert 0.999 < fit.r2 < 1.0
    # R^2 by its definition
    ss_res = np.sum((y - fit.predict(x)) ** 2)
    ss_tot = np.sum((y - y.mean()) ** 2)
    assert fit.r2 == pytest.approx(1 - ss_res / ss_tot, rel=1e-12)
    # a lower order fits worse
    assert polyfit_r2(x, y, 1).r2 < fit.r2
    with pytest.raises(ValueError):
        polyfit_r2(x[:3], y[:3], 3)


def test_r_squared_constant_data():
    assert r_squared([0.3, 0.3, 0.3], [0.3, 0.3, 0.3]) == 1.0
    assert r_squared([0.3, 0.3, 0.3], [0.2, 0.3, 0.3]) == 0.0


def test_instantaneous_slope():
    x = np.array([0.0, 10.0, 45.0])
    # d/dx: 6e-4 x^2 - 0.03 x + 0.8 -> 0.8, 0.56, 0.8 + 1.215 - 1.35 = 0.665
    np.testing.assert_allclose(instantaneous_slope(TRUE, x), [0.8, 0.56, 0.665], rtol=1e-12)


def test_linear_slope_over():
    x = np.linspace(0.0, 100.0, 101)
    y = np.where(x < 30, 0.2 * x, 6.0 + 1.3 * (x - 30))   # linear 1.3 beyond 30
    slope, intercept, r2 = linear_slope_over(x, y, 40.0, 80.0)
    assert slope == pytest.approx(1.3, rel=1e-12)
    assert intercept == pytest.approx(6.0 - 39.0, rel=1e-10)
    assert r2 == pytest.approx(1.0, abs=1e-12)
    slope2, _, _ = linear_slope_over(x, y, 80.0, 40.0)        # swapped range accepted
    assert slope2 == pytest.approx(1.3)
    with pytest.raises(ValueError):
        linear_slope_over(x, y, 40.2, 40.8)


@pytest.mark.parametrize("a,b,c,d", [(5.0, 60.0, 45.0, 8.0), (70.0, -50.0, 30.0, 12.0)])
def test_sigmoid_fit_recovers_parameters(a, b, c, d):
    rng = np.random.default_rng(2)
    x = np.linspace(0.0, 100.0, 150)
    y = sigmoid(x, a, b, c, d) + rng.normal(0.0, 0.2, x.size)
    fit = sigmoid_fit(x, y)
    pa, pb, pc, pd = fit.params
    assert pa == pytest.approx(a, abs=0.3)
    assert pb == pytest.approx(b, abs=0.5)
    assert pc == pytest.approx(c, abs=0.3)
    assert pd == pytest.approx(d, rel=0.03)
    assert fit.r2 > 0.999
    # peak slope b/(4d) at x = c
    assert fit.x_peak == pytest.approx(c, abs=0.3)
    assert fit.peak_slope == pytest.approx(b / (4 * d), rel=0.03)
    # derivative against a finite difference of the fitted curve
    xx = np.array([10.0, 40.0, 70.0])
    h = 1e-5
    fd = (sigmoid(xx + h, *fit.params) - sigmoid(xx - h, *fit.params)) / (2 * h)
    np.testing.assert_allclose(fit.derivative(xx), fd, rtol=1e-6)


def test_sigmoid_peak_outside_range_is_clamped():
    x = np.linspace(0.0, 60.0, 80)
    y = sigmoid(x, 0.0, 40.0, 75.0, 10.0)          # centre beyond the data
    fit = sigmoid_fit(x, y)
    assert fit.params[2] == pytest.approx(75.0, rel=1e-4)
    assert fit.x_peak == 60.0
    assert fit.peak_slope == pytest.approx(float(fit.derivative(60.0)))
