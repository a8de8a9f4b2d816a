"""
The arm as a stick figure in the base frame: joints and cylinder pins (m).

Used by the node's RViz/Foxglove markers and by the bag plots.
"""
from __future__ import annotations

import numpy as np

from .arm import frames
from .geometry import Geometry
from .linkage import bucket_H_from_theta4


def _in_frame(T: np.ndarray, x: float, y: float, z: float = 0.0) -> np.ndarray:
    return (T @ np.array([x, y, z, 1.0]))[:3]


def stick_figure(geom: Geometry, theta) -> dict:
    """
    Return the stick figure of one pose theta (4,).

    {'joints': (5, 3) O0..O4, 'cylinders': (5, 2, 3) base and rod-end pins,
    'bucket_links': (2, 2, 3) F-H and H-G}.
    """
    theta = np.asarray(theta, dtype=float)
    T = frames(geom, theta)
    lk, a = geom.linkage, geom.dh.a
    joints = T[:, :3, 3].copy()
    T0, T1, T2, T3, T4 = T
    J = np.array([-lk.r_0M, -lk.r_JM, 0.0])
    Jp = np.array([-lk.r_0M, lk.r_JM, 0.0])
    K = _in_frame(T1, lk.r_QK - a[0], 0.0, lk.p_1K_z)  # eq. 48: p_0K^1 = [r_QK, 0, p_1K(3)]
    Kp = _in_frame(T1, lk.r_QK - a[0], 0.0, -lk.p_1K_z)
    A = _in_frame(T1, *lk.pin_A)
    B = _in_frame(T2, lk.pin_B[0] - a[1], lk.pin_B[1])
    C = _in_frame(T2, *lk.pin_C)
    D = _in_frame(T3, lk.pin_D[0] - a[2], lk.pin_D[1])
    E = _in_frame(T3, *lk.pin_E)
    F = _in_frame(T3, *lk.pin_F)
    H = _in_frame(T3, *bucket_H_from_theta4(geom, float(theta[3])))
    G = _in_frame(T4, lk.pin_G[0] - a[3], lk.pin_G[1])
    cylinders = np.array([[J, K], [Jp, Kp], [A, B], [C, D], [E, H]])
    return {'joints': joints, 'cylinders': cylinders, 'bucket_links': np.array([[F, H], [H, G]])}
