"""The internal unit system of finger_sim, and every conversion from YAML units.

Internal units are the consistent engineering set **mm, N, s, tonne** (1 t = 1e3 kg):
    length mm, force N, time s, mass t, density t/mm^3, inertia t mm^2,
    torque N mm, stiffness N/mm, damping N s/mm, angle rad, energy N mm (= mJ).
It is consistent because 1 N = 1 t * 1 mm / s^2, so F = m a needs no factors.

YAML files use mm, N, s, g (mass), g/cm^3 (density) and degrees. Only this module
converts; everything downstream of the loader works in internal units.
"""
from __future__ import annotations

import math

# Conversion factors: multiply a YAML value by these to get the internal value.
GRAM = 1e-6            # g -> t
KILOGRAM = 1e-3        # kg -> t
G_PER_CM3 = 1e-9       # g/cm^3 -> t/mm^3
DEGREE = math.pi / 180.0
METRE = 1e3            # m -> mm
MM = 1.0
GRAVITY_MM_S2 = 9806.65  # standard gravity, mm/s^2

# Length units a mesh file may be written in.
LENGTH_UNITS = {"mm": 1.0, "m": METRE, "cm": 10.0, "um": 1e-3}


def mass_from_g(m_g: float) -> float:
    return m_g * GRAM


def mass_to_g(m_t: float) -> float:
    return m_t / GRAM


def density_from_g_cm3(rho: float) -> float:
    return rho * G_PER_CM3


def angle_from_deg(a: float) -> float:
    return a * DEGREE


def angle_to_deg(a: float) -> float:
    return a / DEGREE


def length_scale(unit: str) -> float:
    """Factor that turns a length in `unit` into mm."""
    try:
        return LENGTH_UNITS[unit]
    except KeyError:
        raise ValueError(f"unknown length unit {unit!r}; expected one of {sorted(LENGTH_UNITS)}")
