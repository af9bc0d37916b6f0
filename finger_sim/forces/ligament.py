r"""Ligament material law: modified Decraemer fibre recruitment (MODEL.md section 3).

Governing equation
------------------
A ligament is a bundle of parallel fibres whose slack (rest) strains are normally
distributed; as the element lengthens, more fibres are recruited and the response
stiffens from a toe region into a linear one. With the linearity strain ``eps_star``
(eps*) and the normalised strain ``t = eps / eps*``::

    g(u)        = exp(-2 (2u - 1)^2)                      (fibre slack-strain density,
                                                           mean eps*/2, s.d. eps*/4)
    G(s)        = int_0^s g(u) du
                = (1/2) sqrt(pi/8) [erf(sqrt2 (2s - 1)) + erf(sqrt2)]
    Z           = G(inf) = (1/2) sqrt(pi/8) [1 + erf(sqrt2)]  = 0.61240...
    sigma_bar(t) = (1/Z) int_0^t G(s) ds                   (dimensionless stress)
    eps         = (l - l0) / l0
    F           = K eps* sigma_bar(eps/eps*) + c dl/dt     for eps > 0
    F           = 0                                         for eps <= 0 (slack)
    F          >= 0 always (a ligament never pushes; damping cannot make it compress)

``sigma_bar`` is evaluated exactly in closed form.  With a = sqrt2, w = a (2t - 1),
E = erf(a), c = (1/2) sqrt(pi/8), P(w) = w erf(w) + exp(-w^2)/sqrt(pi) (an
antiderivative of erf) and Q(w) = (w^2/2 + 1/4) erf(w) + w exp(-w^2)/(2 sqrt(pi))
(an antiderivative of P)::

    Z sigma_bar(t)          = c [ (P(w) - P(-a)) / (2a) + E t ]
    Z int_0^t sigma_bar     = c [ (Q(w) - Q(-a)) / (4a^2) - P(-a) t / (2a) + E t^2 / 2 ]

For small t (t < 0.05) the closed form loses relative accuracy to cancellation
(sigma_bar ~ e^-2 t^2 / (2Z)), so a Taylor series of g about u = 0 is integrated
term by term there instead (both agree to ~1e-12 relative at the switch).
Beyond t = 2 the law is linear: sigma_bar(t) = sigma_bar(2) + (t - 2) (slope 1; the
exact slope at t = 2 is 1 - 1.2e-9).  The tangent modulus reaches 97.67 % of E_inf
at t = 1 (slope G(1)/Z = 2 erf(sqrt2) / (1 + erf(sqrt2))).

Reference values (MODEL.md): sigma_bar(0.5) = 0.088245, sigma_bar(1) = 0.48836,
sigma_bar(2) = 1.486188.

Units
-----
Internal finger_sim units (finger_sim.units): length mm, force N, time s.
``k`` is K = E_inf * width * thickness in **N** (not N/mm: it multiplies a strain);
``eps_star`` is a fraction (the table's 36.0 % is 0.360); ``l0`` mm; ``damping``
N s/mm; ``length_rate`` mm/s.  Returned tension N, stiffness dF/dl N/mm, potential
energy N mm (= mJ).  The potential energy is the elastic part only::

    U(l) = l0 K eps*^2 int_0^t sigma_bar,     dU/dl = K eps* sigma_bar(t)   (t = eps/eps*)

Defaults
--------
``DEFAULT_DAMPING = 0.05`` N s/mm, added per element in parallel with the elastic law
while the element is taut, to damp the fast rattling of the free phalanges in
quasi-static runs.  Why that value, honestly:

* the damping force is 0.05 N per mm/s of lengthening rate: < 0.005 N below 0.1 mm/s,
  < 0.05 N below 1 mm/s, but 0.5 N at 10 mm/s, which is NOT negligible next to
  ligament tensions of a few N or the 0.1 N thresholds of some protocols.  It is
  small only for slow loading; the quasi-static check of PROTOCOLS.md (make the
  loading twice as slow, results must not change) is what shows that it is
  harmless in a given run, and ``damping=0`` removes it;
* its time constant on one PIP collateral segment in the linear region
  (K/l0 ~ 300 N / 15 mm = 20 N/mm) is c/k = 2.5 ms, short against loading ramps of
  seconds, and it is of the order of critical damping for a ~5 g phalanx on such a
  segment (2 sqrt(k m) = 2 sqrt(20 N/mm * 5e-6 t) = 0.02 N s/mm);
* it is a numerical-smoothness choice, not a measured tissue property.

Source
------
Decraemer W.F., Maes M.A., Vanhuyse V.J. (1980) An elastic stress-strain relation for
soft biological tissues based on a structural model. J. Biomech. 13:463-468, in the
modified, normalised form and with the mechanostat parameter estimation given in
finger_sim MODEL.md section 3 (from the reference ADAMS finger study).

All kernels are numba ``@njit(cache=True)`` scalar functions using the ``math``
module only (no allocation), callable from other kernels.  ``estimate_parameters``
is plain Python.
"""
from __future__ import annotations

import math

from numba import njit

__all__ = [
    "DEFAULT_DAMPING",
    "SIGMA_BAR_Z",
    "T_LINEAR",
    "recruitment_integral",
    "sigma_bar",
    "sigma_bar_slope",
    "sigma_bar_integral",
    "ligament_tension",
    "estimate_parameters",
]

DEFAULT_DAMPING = 0.05   # N s/mm, see module docstring

T_LINEAR = 2.0           # beyond t = 2 the law is continued with slope 1
_T_SERIES = 0.05         # below this t the Taylor series is used (cancellation)

_A = math.sqrt(2.0)
_E = math.erf(_A)
_C = 0.5 * math.sqrt(math.pi / 8.0)
_SQRTPI = math.sqrt(math.pi)
SIGMA_BAR_Z = _C * (1.0 + _E)          # Z = int_0^inf exp(-2 (2u-1)^2) du = 0.6124005...
_INV_Z = 1.0 / SIGMA_BAR_Z
_EM2 = math.exp(-2.0)                  # g(0)


def _p_py(w):
    """P(w) = w erf(w) + exp(-w^2)/sqrt(pi): antiderivative of erf."""
    return w * math.erf(w) + math.exp(-w * w) / _SQRTPI


def _q_py(w):
    """Q(w) = (w^2/2 + 1/4) erf(w) + w exp(-w^2) / (2 sqrt(pi)): antiderivative of P."""
    return (0.5 * w * w + 0.25) * math.erf(w) + w * math.exp(-w * w) / (2.0 * _SQRTPI)


_P0 = _p_py(-_A)
_Q0 = _q_py(-_A)

# sigma_bar(2) and int_0^2 sigma_bar from the closed form (plain Python, at import).
_W2 = _A * 3.0
_SB2 = _C * ((_p_py(_W2) - _P0) / (2.0 * _A) + _E * 2.0) * _INV_Z
_IB2 = _C * ((_q_py(_W2) - _Q0) / (4.0 * _A * _A) - _P0 * 2.0 / (2.0 * _A) + _E * 2.0) * _INV_Z

_p = njit(cache=True)(_p_py)
_q = njit(cache=True)(_q_py)


@njit(cache=True)
def _series(t, k):
    """e^-2 sum_n a_n t^(n+k) / ((n+1)...(n+k)), the k-fold integral from 0 of g.

    g(u) = e^-2 exp(8u - 8u^2) = e^-2 sum a_n u^n with a_0 = 1, a_1 = 8 and
    (n+1) a_(n+1) = 8 a_n - 16 a_(n-1)  (from g' = (8 - 16u) g).
    """
    a_prev = 0.0
    a = 1.0
    tp = t ** k          # t^(n+k)
    total = 0.0
    for n in range(60):
        den = 1.0
        for j in range(1, k + 1):
            den *= n + j
        term = a * tp / den
        total += term
        if n > 4 and abs(term) <= 1e-18 * abs(total):
            break
        a_next = (8.0 * a - 16.0 * a_prev) / (n + 1)
        a_prev = a
        a = a_next
        tp *= t
    return _EM2 * total


@njit(cache=True)
def recruitment_integral(s):
    """G(s) = int_0^s exp(-2 (2u - 1)^2) du (dimensionless; G(inf) = SIGMA_BAR_Z).

    G(s)/Z is the fraction of fibres recruited at normalised strain s.  0 for s <= 0.
    """
    if s <= 0.0:
        return 0.0
    if s < _T_SERIES:
        return _series(s, 1)
    return _C * (math.erf(_A * (2.0 * s - 1.0)) + _E)


@njit(cache=True)
def sigma_bar(t):
    """Dimensionless stress sigma_bar(t), t = eps/eps*: 0 for t <= 0, exact closed form
    for 0 < t <= 2, sigma_bar(2) + (t - 2) beyond."""
    if t <= 0.0:
        return 0.0
    if t < _T_SERIES:
        return _series(t, 2) * _INV_Z
    if t <= T_LINEAR:
        w = _A * (2.0 * t - 1.0)
        return _C * ((_p(w) - _P0) / (2.0 * _A) + _E * t) * _INV_Z
    return _SB2 + (t - T_LINEAR)


@njit(cache=True)
def sigma_bar_slope(t):
    """d sigma_bar / dt: 0 for t <= 0, G(t)/Z for 0 < t <= 2, 1 beyond."""
    if t <= 0.0:
        return 0.0
    if t <= T_LINEAR:
        return recruitment_integral(t) * _INV_Z
    return 1.0


@njit(cache=True)
def sigma_bar_integral(t):
    """int_0^t sigma_bar (dimensionless), closed form; 0 for t <= 0.

    Beyond t = 2: I(2) + sigma_bar(2) (t - 2) + (t - 2)^2 / 2, consistent with the
    slope-1 continuation of sigma_bar.
    """
    if t <= 0.0:
        return 0.0
    if t < _T_SERIES:
        return _series(t, 3) * _INV_Z
    if t <= T_LINEAR:
        w = _A * (2.0 * t - 1.0)
        return _C * ((_q(w) - _Q0) / (4.0 * _A * _A) - _P0 * t / (2.0 * _A)
                     + 0.5 * _E * t * t) * _INV_Z
    dt = t - T_LINEAR
    return _IB2 + _SB2 * dt + 0.5 * dt * dt


@njit(cache=True)
def ligament_tension(length, length_rate, l0, k, eps_star, damping):
    """Tension of one ligament element.

    Parameters (internal units): length l (mm), length_rate dl/dt (mm/s), rest length
    l0 (mm, > 0), k = K (N), eps_star (fraction, > 0), damping (N s/mm).

    Returns (tension N, d tension / d length N/mm, elastic potential energy N mm).
    Slack (l <= l0): exactly (0.0, 0.0, 0.0).  Taut: tension
    K eps* sigma_bar(eps/eps*) + damping * length_rate, clamped at 0 (then the
    stiffness is 0 too); stiffness K sigma_bar'(t) / l0 (the damping term does not
    depend on length); energy l0 K eps*^2 int_0^t sigma_bar (damping excluded).
    """
    eps = (length - l0) / l0
    if eps <= 0.0:
        return 0.0, 0.0, 0.0
    t = eps / eps_star
    tension = k * eps_star * sigma_bar(t) + damping * length_rate
    stiffness = k * sigma_bar_slope(t) / l0
    energy = l0 * k * eps_star * eps_star * sigma_bar_integral(t)
    if tension < 0.0:
        tension = 0.0
        stiffness = 0.0
    return tension, stiffness, energy


def estimate_parameters(l_rest, l_max):
    """(eps_star, l0) from the mechanostat assumption of MODEL.md section 3.

    The strain at the resting angle is eps*/4 and the largest strain over the range of
    motion is 5 eps*/4, hence::

        eps* = 4 (l_max - l_rest) / (5 l_rest - l_max),   l0 = 4 l_rest / (eps* + 4)

    l_rest, l_max in mm; eps_star returned as a fraction, l0 in mm.
    Raises ValueError unless 0 < l_rest < l_max < 5 l_rest.
    """
    l_rest = float(l_rest)
    l_max = float(l_max)
    if not (math.isfinite(l_rest) and math.isfinite(l_max)) or l_rest <= 0.0:
        raise ValueError(
            f"estimate_parameters: need finite lengths with l_rest > 0, got "
            f"l_rest={l_rest!r} mm, l_max={l_max!r} mm")
    if l_max <= l_rest:
        raise ValueError(
            f"estimate_parameters: l_max ({l_max:g} mm) must exceed l_rest ({l_rest:g} mm); "
            "the ligament does not lengthen beyond its resting length over the range of "
            "motion, so the mechanostat assumption (rest strain eps*/4, largest strain "
            "5 eps*/4) cannot be met")
    if 5.0 * l_rest <= l_max:
        raise ValueError(
            f"estimate_parameters: l_max ({l_max:g} mm) must be below 5 * l_rest "
            f"({5.0 * l_rest:g} mm); otherwise eps* = 4 (l_max - l_rest)/(5 l_rest - l_max) "
            "is infinite or negative")
    eps_star = 4.0 * (l_max - l_rest) / (5.0 * l_rest - l_max)
    l0 = 4.0 * l_rest / (eps_star + 4.0)
    return eps_star, l0
