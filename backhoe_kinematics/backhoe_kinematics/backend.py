"""
The two backends the kinematics run on, and the triangle rules they share.

A batch of samples (arrays whose last axis is the cylinder or joint index) runs on
:data:`NP`; a single sample on :data:`MATH`, the same operations on Python floats,
because numpy's per-call overhead dominates one sample.  Every kinematic function is
written once, against an ``ops`` argument that is one of the two.
"""
from __future__ import annotations

import math

import numpy as np


class _Numpy:
    """Array backend."""

    # The names of numpy's functions, which both backends offer.
    cos, sin, sqrt, arccos, arctan2 = np.cos, np.sin, np.sqrt, np.arccos, np.arctan2
    abs = np.abs  # noqa: A003
    where, clip, minimum = staticmethod(np.where), staticmethod(np.clip), staticmethod(np.minimum)


class _Scalar:
    """Scalar backend: the same operations on Python floats."""

    cos, sin, sqrt, arccos, arctan2 = math.cos, math.sin, math.sqrt, math.acos, math.atan2
    abs = abs  # noqa: A003

    @staticmethod
    def where(cond, a, b):
        return a if cond else b

    @staticmethod
    def clip(x, lo, hi):
        return lo if x < lo else hi if x > hi else x

    minimum = staticmethod(min)


NP = _Numpy
MATH = _Scalar


def split(x, n: int, what: str):
    """
    Columns of x (last axis n), the backend for them and the packer of results.

    One sample (shape ``(n,)``) gives floats and :data:`MATH`; a batch gives arrays
    and :data:`NP`.  ValueError if the last axis is not n.
    """
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise ValueError(f'{what}: last axis must have length {n}, got shape {arr.shape}')
    if arr.ndim == 1:
        return [float(v) for v in arr], MATH, np.array
    return [arr[..., i] for i in range(n)], NP, lambda cols: np.stack(cols, axis=-1)


def cosine_angle(ops, p, q, opposite):
    """Return the angle between sides p and q of a triangle whose third side is opposite."""
    return ops.arccos(ops.clip((p * p + q * q - opposite * opposite) / (2.0 * p * q), -1.0, 1.0))


def side(ops, p, q, angle):
    """Return the third side of a triangle with sides p, q enclosing angle (cosine law)."""
    return ops.sqrt(p * p + q * q - 2.0 * p * q * ops.cos(angle))


def rot(ops, angle, v):
    """Return the 2-D vector v turned by angle."""
    c, s = ops.cos(angle), ops.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def cross(u, v):
    """Return the z component of the cross product of 2-D vectors u and v."""
    return u[0] * v[1] - u[1] * v[0]
