"""Curve fits used by the moment-arm and coordination protocols (P3, P4, P2 smoothing).

* ``polyfit_r2``: least-squares polynomial with its R^2 (P3: 1st-3rd order fits of
  excursion vs joint angle; P2: pose smoothing).
* ``instantaneous_slope``: derivative of a fitted polynomial (P3 moment arm, mm/rad
  when x is in rad).
* ``linear_slope_over``: straight-line fit restricted to lo <= x <= hi (P3 linear-fit
  moment arm over a user range; P4 linear-region slope).
* ``sigmoid_fit``: y = a + b / (1 + exp(-(x - c)/d)) (P4 S-curve of DIP vs PIP angle)
  with R^2, the fitted derivative and its peak.

R^2 = 1 - SS_res / SS_tot throughout.  Units are whatever the caller passes; every
function is unit-agnostic.  Pure numpy/scipy.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

# scipy.optimize is imported where a sigmoid is fitted: at module level it cost every
# command ~0.35 s of start-up (the CLI's parser imports this module through viz)

__all__ = [
    "PolyFit",
    "SigmoidFit",
    "r_squared",
    "polyfit_r2",
    "instantaneous_slope",
    "linear_slope_over",
    "sigmoid",
    "sigmoid_fit",
]


class PolyFit(NamedTuple):
    coefs: np.ndarray                       # highest power first (np.polyval order)
    r2: float
    predict: Callable[[np.ndarray], np.ndarray]


class SigmoidFit(NamedTuple):
    params: tuple                           # (a, b, c, d), d > 0
    r2: float
    derivative: Callable[[np.ndarray], np.ndarray]   # dy/dx of the fitted curve
    peak_slope: float                       # largest |dy/dx| of the fit over the data range (signed)
    x_peak: float                           # where it occurs (= c when c lies in the data range)


def _xy(x, y, name):
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"{name}: x and y must have the same length, got {x.size} and {y.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f"{name}: x and y must be finite (remove NaN/inf samples first)")
    return x, y


def r_squared(y, y_fit) -> float:
    """Coefficient of determination 1 - SS_res/SS_tot.

    For (numerically) constant y, SS_tot is 0 and R^2 is undefined: 1.0 is returned
    if the fit reproduces y to round-off, else 0.0.
    """
    y = np.asarray(y, dtype=float).ravel()
    y_fit = np.asarray(y_fit, dtype=float).ravel()
    ss_res = float(np.sum((y - y_fit) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    scale = float(np.sum(y * y)) + 1e-300
    if ss_tot <= 1e-26 * scale:
        return 1.0 if ss_res <= 1e-20 * scale + 1e-300 else 0.0
    return 1.0 - ss_res / ss_tot


def polyfit_r2(x, y, order: int) -> PolyFit:
    """Least-squares polynomial of degree ``order``: (coefs highest-first, R^2, predict)."""
    x, y = _xy(x, y, "polyfit_r2")
    order = int(order)
    if order < 0:
        raise ValueError(f"polyfit_r2: order must be >= 0, got {order}")
    if x.size <= order:
        raise ValueError(f"polyfit_r2: need more than {order} points for order {order}, got {x.size}")
    coefs = np.polyfit(x, y, order)

    def predict(xx, _c=coefs):
        return np.polyval(_c, np.asarray(xx, dtype=float))

    return PolyFit(coefs, r_squared(y, predict(x)), predict)


def instantaneous_slope(coefs, x):
    """dy/dx of the polynomial ``coefs`` (highest first) at x."""
    return np.polyval(np.polyder(np.asarray(coefs, dtype=float)), np.asarray(x, dtype=float))


def linear_slope_over(x, y, lo, hi):
    """Straight-line fit to the samples with lo <= x <= hi: (slope, intercept, R^2)."""
    x, y = _xy(x, y, "linear_slope_over")
    lo, hi = (float(lo), float(hi)) if lo <= hi else (float(hi), float(lo))
    sel = (x >= lo) & (x <= hi)
    if np.count_nonzero(sel) < 2 or np.ptp(x[sel]) == 0.0:
        raise ValueError(f"linear_slope_over: fewer than 2 distinct x in [{lo:g}, {hi:g}] "
                         f"(data range [{x.min():g}, {x.max():g}])")
    fit = polyfit_r2(x[sel], y[sel], 1)
    return float(fit.coefs[0]), float(fit.coefs[1]), fit.r2


def sigmoid(x, a, b, c, d):
    """y = a + b / (1 + exp(-(x - c)/d)) (overflow-safe)."""
    from scipy.special import expit
    return a + b * expit((np.asarray(x, dtype=float) - c) / d)


def _sigmoid_derivative(x, b, c, d):
    from scipy.special import expit
    s = expit((np.asarray(x, dtype=float) - c) / d)
    return b / d * s * (1.0 - s)


def sigmoid_fit(x, y, p0=None) -> SigmoidFit:
    """Fit y = a + b / (1 + exp(-(x - c)/d)) by scipy.optimize.curve_fit.

    Initial guesses, unless ``p0`` = (a, b, c, d) is given: a and a + b the low and
    high plateaus (b < 0 for a falling curve), c the x where y crosses the mid level,
    several widths d (2 % - 50 % of the x span) tried, the best least-squares fit kept.
    The result is normalised to d > 0.  The fitted slope dy/dx = b/d s (1 - s) with
    s = 1/(1 + exp(-(x - c)/d)) peaks at x = c with value b/(4d); ``x_peak`` and
    ``peak_slope`` are that peak when c lies within the data range, otherwise the data
    end nearest c and the slope there (``params`` always holds c itself).
    """
    x, y = _xy(x, y, "sigmoid_fit")
    if x.size < 5:
        raise ValueError(f"sigmoid_fit: need at least 5 points, got {x.size}")
    order = np.argsort(x)
    xs, ys = x[order], y[order]
    span = float(xs[-1] - xs[0])
    if span <= 0.0:
        raise ValueError("sigmoid_fit: x has no spread")

    if p0 is not None:
        starts = [tuple(float(v) for v in p0)]
    else:
        rising = np.polyfit(xs, ys, 1)[0] >= 0.0
        lo, hi = float(ys.min()), float(ys.max())
        a0, b0 = (lo, hi - lo) if rising else (hi, lo - hi)
        if b0 == 0.0:
            b0 = 1.0
        mid = a0 + 0.5 * b0
        above = (ys - mid) * np.sign(b0) >= 0.0
        k = int(np.argmax(above)) if above.any() else xs.size // 2
        if 0 < k < xs.size and ys[k] != ys[k - 1]:
            c0 = float(xs[k - 1] + (mid - ys[k - 1]) * (xs[k] - xs[k - 1]) / (ys[k] - ys[k - 1]))
        else:
            c0 = float(xs[k])
        starts = [(a0, b0, c0, f * span) for f in (0.02, 0.05, 0.1, 0.2, 0.5)]

    from scipy.optimize import curve_fit
    best = None
    for start in starts:
        try:
            popt, _ = curve_fit(sigmoid, xs, ys, p0=start, maxfev=20000)
        except (RuntimeError, ValueError, FloatingPointError):
            continue
        if not np.all(np.isfinite(popt)) or popt[3] == 0.0:
            continue
        sse = float(np.sum((ys - sigmoid(xs, *popt)) ** 2))
        if best is None or sse < best[0]:
            best = (sse, popt)
    if best is None:
        raise RuntimeError("sigmoid_fit: curve_fit did not converge from any initial guess")

    a, b, c, d = (float(v) for v in best[1])
    if d < 0.0:                       # a + b s(-z) = (a + b) - b s(z)
        a, b, d = a + b, -b, -d
    r2 = r_squared(ys, sigmoid(xs, a, b, c, d))

    def derivative(xx, _b=b, _c=c, _d=d):
        return _sigmoid_derivative(xx, _b, _c, _d)

    x_peak = min(max(c, float(xs[0])), float(xs[-1]))
    peak_slope = float(derivative(x_peak))
    return SigmoidFit((a, b, c, d), r2, derivative, peak_slope, x_peak)
