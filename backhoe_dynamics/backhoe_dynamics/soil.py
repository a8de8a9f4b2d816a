"""
The soil's push on the bucket tip.

Below the ground at depth d: a vertical penetration resistance k d (plus damping while
pushing in), and a cutting resistance against the horizontal motion that grows with depth
and with speed, c d (1 + |v_h| / v_ref), smoothed by tanh below speed_epsilon.
"""
from __future__ import annotations

import math

import numpy as np

from .hydraulics import njit

# Entries of the constants array (see soil_constants).
GROUND, K_SOIL, B_SOIL, C_CUT, V_REF, V_EPS = range(6)


def soil_constants(soil) -> np.ndarray:
    """Return the Soil parameters as the array :func:`soil_force_into` takes."""
    return np.array([soil.ground_height, soil.stiffness, soil.damping, soil.cutting_coefficient,
                     soil.cutting_speed_ref, soil.speed_epsilon], dtype=float)


@njit(cache=True)
def soil_force_into(c, tip, v, out):
    """
    Put the soil's force on the tip (N, base frame) into out (3,).

    For a tip at tip (m) moving at v (m/s); c from :func:`soil_constants`.  Returns
    whether it is in the soil.
    """
    out[0] = out[1] = out[2] = 0.0
    depth = c[GROUND] - tip[2]
    if depth <= 0.0:
        return False
    out[2] = c[K_SOIL] * depth + (c[B_SOIL] * -v[2] if v[2] < 0.0 else 0.0)
    speed = math.hypot(v[0], v[1])
    if speed > 0.0:
        mag = c[C_CUT] * depth * (1.0 + speed / c[V_REF]) * math.tanh(speed / c[V_EPS])
        out[0] = -mag * v[0] / speed
        out[1] = -mag * v[1] / speed
    return True


def soil_force(soil, tip, tip_velocity) -> np.ndarray:
    """Force of the soil on the bucket tip (N, base frame), for a Soil."""
    out = np.zeros(3)
    soil_force_into(soil_constants(soil), np.asarray(tip, dtype=float),
                    np.asarray(tip_velocity, dtype=float), out)
    return out
