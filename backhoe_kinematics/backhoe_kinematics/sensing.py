"""One cylinder-sensor reading -> everything known about the arm (the node's core).

Pure numpy: the ROS node, the tests and the bag tools all call :func:`arm_state`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arm import forward_kinematics, frames, jacobian
from .geometry import Geometry
from .linkage import (StrokeError, check_lengths, clamp_lengths, cylinder_moment_arms,
                      cylinders_to_joints, swing_disagreement)


class SensorError(ValueError):
    """A reading that cannot be turned into a pose.  ``reason`` is one of
    'not_finite', 'out_of_stroke', 'swing_disagree'."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class ArmState:
    """theta (4, rad), theta_dot (4, rad/s), tau (4, N m: joint torques from the rod
    forces, eqs. 44-89), tip (3, m, base frame), phi (rad, eq. 16), tip_velocity (3, m/s),
    tip_force (3, N: the force the cylinders' torques put on the tip, the arm's own
    weight included), R04 (3x3, bucket frame in the base frame)."""

    theta: np.ndarray
    theta_dot: np.ndarray
    tau: np.ndarray
    tip: np.ndarray
    phi: float
    tip_velocity: np.ndarray
    tip_force: np.ndarray
    R04: np.ndarray


def arm_state(geom: Geometry, length, velocity, force, stroke_tolerance: float = 0.0,
              swing_tolerance: float = math.inf) -> ArmState:
    """Joint state, tip pose, tip velocity and tip force from one CylinderState reading.

    Lengths within ``stroke_tolerance`` (m) beyond a stroke end are put on it; beyond
    that, or NaN anywhere, or swing cylinders whose theta_1 differ by more than
    ``swing_tolerance`` (rad), raise SensorError and nothing is computed.
    """
    y = np.asarray(length, dtype=float)
    yd = np.asarray(velocity, dtype=float)
    f = np.asarray(force, dtype=float)
    for name, arr in (("length", y), ("velocity", yd), ("force", f)):
        if arr.shape != (5,):
            raise SensorError("not_finite", f"cylinder {name}: expected 5 values, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise SensorError("not_finite", f"cylinder {name} is not finite: {arr.tolist()}")
    try:
        check_lengths(geom, y, tolerance=stroke_tolerance)
    except StrokeError as exc:
        raise SensorError("out_of_stroke", str(exc)) from None
    y = clamp_lengths(geom, y)
    gap = float(swing_disagreement(geom, y))
    if gap > swing_tolerance:
        raise SensorError(
            "swing_disagree",
            f"swing cylinders disagree on the swing angle by {math.degrees(gap):.2f} deg "
            f"(tolerance {math.degrees(swing_tolerance):.2f} deg): lengths {y[0]:.4f}, {y[1]:.4f} m")
    theta = cylinders_to_joints(geom, y, check=False)
    arm = np.asarray(cylinder_moment_arms(geom, y, check=False))
    # Velocity (virtual work: y_dot_i = arm_i theta_dot_j); swing: least squares of both.
    w1 = (arm[0] * yd[0] + arm[1] * yd[1]) / (arm[0] ** 2 + arm[1] ** 2)
    theta_dot = np.array([w1, yd[2] / arm[2], yd[3] / arm[3], yd[4] / arm[4]])
    t = arm * f
    tau = np.array([t[0] + t[1], t[2], t[3], t[4]])
    tip, phi = forward_kinematics(geom, theta)
    J = jacobian(geom, theta)
    Jv = J[:3]
    tip_velocity = Jv @ theta_dot
    # Statics tau = Jv^T F: the tip force that explains the joint torques best.
    tip_force = np.linalg.lstsq(Jv.T, tau, rcond=1e-9)[0]
    R04 = frames(geom, theta)[4, :3, :3]
    return ArmState(theta=theta, theta_dot=theta_dot, tau=tau, tip=np.asarray(tip), phi=float(phi),
                    tip_velocity=tip_velocity, tip_force=tip_force, R04=R04)


def rotation_to_quaternion(R: np.ndarray) -> tuple:
    """(x, y, z, w) of a rotation matrix (Shepperd's method, stable for every angle)."""
    m = np.asarray(R, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        return ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
    q = [0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (m[j, i] + m[i, j]) / s
    q[k] = (m[k, i] + m[i, k]) / s
    return (q[0], q[1], q[2], (m[k, j] - m[j, k]) / s)
