"""Analytic excursion models against values computed by hand."""
import math

import numpy as np
import pytest

from finger_sim.analysis.excursion import (
    an_chao, armstrong_chaffin, fischer, l1, l2, l3, moment_arm,
)


def test_l1():
    # R = 5 mm, theta = pi/2: 5 * 1.5707963267948966 = 7.853981633974483 mm
    assert l1(math.pi / 2, 5.0) == pytest.approx(7.853981633974483, rel=1e-14)
    np.testing.assert_allclose(l1(np.array([0.0, 1.0, 2.0]), 3.0), [0.0, 3.0, 6.0])


def test_l2():
    # R = 5, theta = pi/2: 2 * 5 * sin(pi/4) = 10 * 0.7071067811865476 = 7.071067811865476
    assert l2(math.pi / 2, 5.0) == pytest.approx(7.071067811865476, rel=1e-14)
    # R = 4, theta = pi/3: 2 * 4 * sin(pi/6) = 8 * 0.5 = 4
    assert l2(math.pi / 3, 4.0) == pytest.approx(4.0, rel=1e-14)


def test_l3():
    # theta = pi/2, d = 3, y = 2:
    #   theta d = 4.71238898038469; tan(pi/4) = 1 -> theta/tan = 1.5707963267948966
    #   2 - 1.5707963267948966 = 0.4292036732051034; * y = 0.8584073464102068
    #   total 5.570796326794897
    assert l3(math.pi / 2, 3.0, 2.0) == pytest.approx(5.570796326794897, rel=1e-13)
    # theta = pi/3, d = 0, y = 1: 2 - (pi/3)/tan(pi/6) = 2 - 1.0471975511965976 * sqrt(3)
    #   = 2 - 1.8137993642342178 = 0.1862006357657822
    assert l3(math.pi / 3, 0.0, 1.0) == pytest.approx(0.1862006357657822, rel=1e-12)


def test_l3_small_angle_limit():
    assert l3(0.0, 3.0, 2.0) == 0.0
    vals = l3(np.array([0.0, 1e-12, -1e-6]), 3.0, 2.0)
    assert np.all(np.isfinite(vals))
    # leading terms: theta d + y theta^2 / 6
    assert vals[1] == pytest.approx(3e-12, rel=1e-9)
    assert vals[2] == pytest.approx(-3e-6 + 2 * 1e-12 / 6, rel=1e-12)
    # series and closed form agree across the switch at |theta| = 1e-2
    a, b = l3(1e-2 - 1e-12, 0.0, 1.0), l3(1e-2 + 1e-12, 0.0, 1.0)
    assert a == pytest.approx(b, rel=1e-9)
    assert b == pytest.approx(1e-4 / 6 + 1e-8 / 360, rel=1e-9)


def test_an_chao():
    # point A fixed at the origin, point B moves along x from 10 to 12 mm (and off-axis)
    pa = np.zeros((3, 3))
    pb = np.array([[10.0, 0.0, 0.0], [11.0, 0.0, 0.0], [0.0, 12.0, 0.0]])
    np.testing.assert_allclose(an_chao(pa, pb), [0.0, 1.0, 2.0])
    np.testing.assert_allclose(an_chao(pa, pb, shortening=True), [0.0, -1.0, -2.0])
    # both points moving: 3-4-5 triangle, distance 5 -> 10
    pa = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    pb = pa + np.array([[3.0, 4.0, 0.0], [0.0, 6.0, 8.0]])
    np.testing.assert_allclose(an_chao(pa, pb), [0.0, 5.0])


def test_fischer():
    # R = 5, R' = 1, theta = 1: (5 + 1) * 1 = 6;  theta = 0.5: (5 + 0.5) * 0.5 = 2.75
    assert fischer(1.0, 5.0, 1.0) == pytest.approx(6.0)
    assert fischer(0.5, 5.0, 1.0) == pytest.approx(2.75)


def test_armstrong_chaffin_pip_fdp():
    # PIP (X1 = 1), FDP (X3 = 1), X4 = 15.8 mm, X5 = 100 deg:
    #   0.1034*100            = 10.34
    #   0.004211*15.8*100     =  6.65338
    #  -0.0162*100            = -1.62
    #  -0.03043*100           = -3.043
    #   0.03679*100           =  3.679
    #   sum                   = 16.00938 mm
    assert armstrong_chaffin(100.0, 15.8, "PIP", "FDP") == pytest.approx(16.00938, rel=1e-12)


def test_armstrong_chaffin_dip_and_fds():
    # DIP (X2 = 1), FDP, X4 = 11.3, X5 = 60:
    #   6.204 + 0.004211*11.3*60 (= 2.855058) - 0.972 - 0.06818*60 (= 4.0908) = 3.996258
    assert armstrong_chaffin(60.0, 11.3, "DIP") == pytest.approx(3.996258, rel=1e-12)
    # PIP, FDS (X3 = 0), X4 = 15.8, X5 = 100: 10.34 + 6.65338 - 3.043 = 13.95038
    assert armstrong_chaffin(100.0, 15.8, "pip", "FDS") == pytest.approx(13.95038, rel=1e-12)
    np.testing.assert_allclose(armstrong_chaffin(np.array([0.0, 50.0]), 15.8, "PIP"),
                               [0.0, 16.00938 / 2])
    with pytest.raises(ValueError):
        armstrong_chaffin(10.0, 15.8, "elbow")
    with pytest.raises(ValueError):
        armstrong_chaffin(10.0, 15.8, "PIP", tendon="EDC")


def test_moment_arm():
    theta = np.linspace(0.0, 1.5, 31)
    np.testing.assert_allclose(moment_arm(theta, l1(theta, 7.0)), 7.0, rtol=1e-12)
    # Fischer: d/dtheta (R + R' theta) theta = R + 2 R' theta, exact for 2nd-order differences
    th = np.sort(np.random.default_rng(0).uniform(0.0, 1.5, 40))
    np.testing.assert_allclose(moment_arm(th, fischer(th, 5.0, 1.2)), 5.0 + 2.4 * th, rtol=1e-9)
    # L2: R cos(theta/2)
    np.testing.assert_allclose(moment_arm(theta, l2(theta, 5.0)), 5.0 * np.cos(theta / 2),
                               atol=2e-3)
    with pytest.raises(ValueError):
        moment_arm([0.0, 0.0, 1.0], [0.0, 1.0, 2.0])
