r"""Linear spring-damper element (start of the ligament parameter estimation).

Governing equation
------------------
::

    T = k (l - l0) + c dl/dt                 (tension positive, may be compressive)
    dT/dl = k
    U = k (l - l0)^2 / 2                     (elastic potential energy; damping excluded)

With ``tension_only=True`` the element behaves like a cable: T = dT/dl = U = 0 exactly
for l <= l0, the damping term is applied only while taut, and the tension is clamped
at >= 0 (then dT/dl = 0 too).

Role
----
MODEL.md section 3 estimates each ligament's (eps*, l0) iteratively: the first motion
through the range of motion is run with every ligament replaced by this linear spring
(same rest length guess, stiffness e.g. K/l0), l_rest and l_max are measured, and
``finger_sim.forces.ligament.estimate_parameters`` turns them into (eps*, l0) for the
nonlinear fibre-recruitment law used in the following iterations.  A true (two-sided)
spring keeps a slack element's geometry well defined during that first run; the
tension-only variant is the cable-like alternative.

Units
-----
length, l0 mm; length_rate mm/s; k N/mm; damping N s/mm.  Returns tension N,
dT/dl N/mm, energy N mm.  No default damping here: pass
``finger_sim.forces.ligament.DEFAULT_DAMPING`` for the same smoothing as the ligaments.

Source: standard linear spring-damper (Kelvin-Voigt element); MODEL.md section 3.
"""
from __future__ import annotations

from numba import njit

__all__ = ["spring_tension"]


@njit(cache=True)
def spring_tension(length, length_rate, l0, k, damping, tension_only=False):
    """Linear spring-damper: returns (tension N, dT/dl N/mm, potential energy N mm).

    tension = k (length - l0) + damping * length_rate; compressive values allowed
    unless ``tension_only`` is true, in which case a slack element (length <= l0)
    returns exactly (0.0, 0.0, 0.0) and a taut one is clamped at tension >= 0.
    """
    stretch = length - l0
    if tension_only and stretch <= 0.0:
        return 0.0, 0.0, 0.0
    tension = k * stretch + damping * length_rate
    stiffness = k
    energy = 0.5 * k * stretch * stretch
    if tension_only and tension < 0.0:
        tension = 0.0
        stiffness = 0.0
    return tension, stiffness, energy
