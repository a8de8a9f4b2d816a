"""
The serial arm: forward and reverse displacement analysis and the Jacobian (eqs. 13-25).

Positions m in the base frame (frame 0: swing pivot, z0 up), angles rad, last axis 4
for joint angles; leading axes are batch axes.  The bucket angle phi is eq. 16's: the
angle of x4 below the horizontal measured from the -x1 side, in [-pi/2, 3 pi/2); the
report's second atan2 branch (bucket curled up tight against the stick, x1.x4 < 0 and
y1.x4 > 0) gives phi in [-pi/2, 0).
"""
from __future__ import annotations

import math

import numpy as np

from .backend import MATH, split
from .geometry import Geometry, LINK_NAMES
from .linkage import TWO_PI

HALF_PI = 0.5 * math.pi


class UnreachableError(ValueError):
    """A bucket target no pose inside the strokes reaches."""


def bucket_angle(ops, psi):
    """
    Return phi of eq. 16 from psi = theta_2 + theta_3 + theta_4.

    psi is the direction of x4 in the x1-y1 plane: phi = atan2(y1.x4, x1.x4) + pi, or
    - pi on the curled branch.
    """
    phi = ops.arctan2(ops.sin(psi), ops.cos(psi)) + math.pi
    return ops.where(phi >= 1.5 * math.pi, phi - TWO_PI, phi)


def tip_offsets(ops, a, t2, t3, t4) -> tuple:
    """
    Return the planar chain of eqs. 13-14 for Table 1: (r1, z1, r2, z2, r3, z3).

    The bucket tip out (r_k) and up (z_k) from joint k = O1, O2, O3 in the arm's
    vertical plane, for link lengths a (4,) and joint angles theta_2..4 (rad).  The
    forward kinematics, the Jacobian and the tip statics are all read off these.
    """
    t23 = t2 + t3
    t234 = t23 + t4
    r3, z3 = a[3] * ops.cos(t234), a[3] * ops.sin(t234)
    r2, z2 = r3 + a[2] * ops.cos(t23), z3 + a[2] * ops.sin(t23)
    r1, z1 = r2 + a[1] * ops.cos(t2), z2 + a[1] * ops.sin(t2)
    return r1, z1, r2, z2, r3, z3


def forward_kinematics(geom: Geometry, theta):
    """
    Bucket tip position p_04^0 (..., 3) and bucket angle phi (...) from theta (..., 4).

    Eqs. 13-14 multiplied out for Table 1 (alpha = 90, 0, 0, 0 deg; d2 = d3 = d4 = 0):
    the planar chain (:func:`tip_offsets`) in the x1-y1 plane, swung about z0 by
    theta_1; phi by eq. 16.
    """
    (t1, t2, t3, t4), ops, pack = split(theta, 4, 'joint angles')
    r, z, phi = _plane_tip(ops, geom, t2, t3, t4)
    p = pack([r * ops.cos(t1), r * ops.sin(t1), z])
    return p, (phi if ops is MATH else np.asarray(phi))


def arm_plane(geom: Geometry, theta) -> tuple:
    """
    Return (reach, height, phi) of one sample of joint angles theta (4,), plain floats.

    The tip's distance out from the swing axis and its height in the base frame (m), and
    the bucket angle (rad): :func:`forward_kinematics` before the swing of theta_1 (eqs.
    13-16), for the teleop's machine targets at 1 kHz.
    """
    _, t2, t3, t4 = (float(v) for v in theta)
    return _plane_tip(MATH, geom, t2, t3, t4)


def _plane_tip(ops, geom, t2, t3, t4):
    """Eqs. 13-16 before the swing: the tip's reach and height (m) and phi, in the arm's plane."""
    a, d0 = geom.dh.a, geom.dh.d[0]
    if ops is MATH:  # numpy's scalars take three times a float's arithmetic
        a, d0 = a.tolist(), float(d0)
    r1, z1, *_ = tip_offsets(ops, a, t2, t3, t4)
    return a[0] + r1, d0 + z1, bucket_angle(ops, t2 + t3 + t4)


def dh_transform(theta, a, alpha, d):
    """A_i^{i-1} of eq. 13, (…, 4, 4)."""
    theta = np.asarray(theta, dtype=float)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


def frames(geom: Geometry, theta) -> np.ndarray:
    """Return the frames 0..4 in the base frame, (…, 5, 4, 4): A_1^0 A_2^1 … (eq. 14)."""
    theta = np.asarray(theta, dtype=float)
    out = np.empty(theta.shape[:-1] + (5, 4, 4))
    out[..., 0, :, :] = np.eye(4)
    for i in range(4):
        A = dh_transform(theta[..., i], geom.dh.a[i], geom.dh.alpha[i], geom.dh.d[i])
        out[..., i + 1, :, :] = out[..., i, :, :] @ A
    return out


def jacobian(geom: Geometry, theta) -> np.ndarray:
    """
    Geometric Jacobian of the bucket tip, (…, 6, 4), base frame.

    Rows v (m/s), omega (rad/s); column j = [z_{j-1} x (p_4 - p_{j-1}); z_{j-1}]
    (revolute, eqs. 95-96).  Multiplied out for Table 1: z0 is up, z1 = z2 = z3 =
    (s1, -c1, 0), and z1 x (dr x1 + dz z0) = dr z0 - dz x1 for a point dr out and dz up
    from the joint.
    """
    (t1, t2, t3, t4), ops, pack = split(theta, 4, 'joint angles')
    a = geom.dh.a
    c1, s1 = ops.cos(t1), ops.sin(t1)
    r1, z1, r2, z2, r3, z3 = tip_offsets(ops, a, t2, t3, t4)
    r0 = r1 + a[0]
    zero, one = 0.0 * t1, 0.0 * t1 + 1.0
    rows = [
        [-r0 * s1, -z1 * c1, -z2 * c1, -z3 * c1],
        [r0 * c1, -z1 * s1, -z2 * s1, -z3 * s1],
        [zero, r1, r2, r3],
        [zero, s1, s1, s1],
        [zero, -c1, -c1, -c1],
        [one, zero, zero, zero],
    ]
    if ops is MATH:
        return np.array(rows)
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def bucket_rotation(geom: Geometry, theta) -> np.ndarray:
    """
    Return R_4^0 of eq. 15, (…, 3, 3), multiplied out for Table 1.

    x4 and y4 turn by psi = theta_2 + theta_3 + theta_4 in the x1-y1 plane, z4 = z1.
    """
    (t1, t2, t3, t4), ops, _ = split(theta, 4, 'joint angles')
    c1, s1 = ops.cos(t1), ops.sin(t1)
    psi = t2 + t3 + t4
    cp, sp = ops.cos(psi), ops.sin(psi)
    zero = 0.0 * t1
    rows = [[cp * c1, -sp * c1, s1], [cp * s1, -sp * s1, -c1], [sp, cp, zero]]
    if ops is MATH:
        return np.array(rows)
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def _wrap_near(ops, angle, centre):
    """Return angle + 2 pi k closest to centre."""
    return centre + ops.arctan2(ops.sin(angle - centre), ops.cos(angle - centre))


def reverse_kinematics(geom: Geometry, p, phi, check: bool = True):
    """
    Joint angles (…, 4) for a bucket tip position p (…, 3) and bucket angle phi (…).

    Eqs. 17-25.  The swing of eq. 17 is taken inside the swing arc (a tip behind the
    swing axis gives theta_1 + pi by atan2 and a negative horizontal distance); theta_2
    and theta_4 are put in the branch of the joint range.  With ``check`` (default) a
    target outside the arm's reach, or one that needs a joint outside the range its
    cylinder strokes allow, raises UnreachableError.
    """
    (px, py, pz), ops, pack = split(p, 3, 'tip position')
    phi_arr = np.asarray(phi, dtype=float)
    if ops is MATH:
        if phi_arr.ndim != 0:
            raise ValueError(
                f'bucket angle: expected a scalar for one target, got {phi_arr.shape}')
        phi = float(phi_arr)
        finite = all(math.isfinite(v) for v in (px, py, pz, phi))
    else:
        phi = phi_arr
        finite = bool(np.all(np.isfinite(np.asarray(p))) and np.all(np.isfinite(phi)))
    if not finite:
        raise ValueError('reverse kinematics: target is not finite')
    t1 = ops.arctan2(py, px)  # eq. 17
    t1 = ops.where(t1 > HALF_PI, t1 - math.pi, ops.where(t1 <= -HALF_PI, t1 + math.pi, t1))
    r = px * ops.cos(t1) + py * ops.sin(t1)
    theta = pack([t1, *_plane_joints(ops, geom, r, pz, phi, check)])
    if check:
        check_joint_range(geom, theta)
    return theta


def plane_to_joints(geom: Geometry, reach: float, height: float, phi: float) -> tuple:
    """
    Return (theta_2, theta_3, theta_4) rad, plain floats, for a tip in the arm's plane.

    reach (m) out from the swing axis, height (m) in the base frame, bucket angle phi:
    eqs. 18-25 of :func:`reverse_kinematics`, unchecked (a target out of reach gives the
    arm stretched or folded toward it; the joint range is not checked).  The teleop's
    setpoints, once a pose (1 kHz) and more on a reachable set's boundary.
    """
    return _plane_joints(MATH, geom, float(reach), float(height), float(phi), False)


def _plane_joints(ops, geom, r, pz, phi, check):
    """Eqs. 18-25: theta_2..4 for the tip at (r, pz) in the arm's plane (m) and phi."""
    a = geom.dh.a.tolist() if ops is MATH else geom.dh.a
    d0 = float(geom.dh.d[0])
    lo, hi = geom.joint_range
    mid2, mid4 = 0.5 * float(lo[1] + hi[1]), 0.5 * float(lo[3] + hi[3])
    # Eq. 18: wrist O3 in frame 1 (x4 points at phi + pi in the x1-y1 plane).
    wx = r - a[0] + a[3] * ops.cos(phi)
    wy = pz - d0 + a[3] * ops.sin(phi)
    r13 = ops.sqrt(wx * wx + wy * wy)  # eq. 19
    th_31x1 = ops.arctan2(wy, wx)  # eq. 20
    c321 = (a[1] ** 2 + a[2] ** 2 - r13 * r13) / (2.0 * a[1] * a[2])
    c213 = (a[1] ** 2 + r13 * r13 - a[2] ** 2) / (2.0 * a[1] * ops.where(r13 > 0, r13, 1.0))
    if check:
        bad = np.abs(np.asarray(c321)) > 1.0
        if np.any(bad):
            reach = float(np.max(np.asarray(r13)[...] if ops is not MATH else r13))
            raise UnreachableError(
                f'target out of reach: wrist O3 {reach:.4f} m from the boom pivot, the '
                f'boom and stick span [{abs(a[1] - a[2]):.4f}, {a[1] + a[2]:.4f}] m')
    th_321 = ops.arccos(ops.clip(c321, -1.0, 1.0))  # eq. 21
    th_213 = ops.arccos(ops.clip(c213, -1.0, 1.0))  # eq. 22
    t2 = _wrap_near(ops, th_31x1 + th_213, mid2)  # eq. 23
    t3 = math.pi + th_321  # eq. 24
    t4 = _wrap_near(ops, phi - t2 - t3 + 3.0 * math.pi, mid4)  # eq. 25
    return t2, t3, t4


def check_joint_range(geom: Geometry, theta, tol: float = 1e-9) -> None:
    """Raise UnreachableError if a joint angle is outside what the strokes allow."""
    lo, hi = geom.joint_range
    th = np.asarray(theta)
    bad = (th < lo - tol) | (th > hi + tol)
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        j = int(idx[-1])
        raise UnreachableError(
            f'target needs {LINK_NAMES[j]} angle {math.degrees(th[tuple(idx)]):.3f} deg, outside '
            f'[{math.degrees(lo[j]):.3f}, {math.degrees(hi[j]):.3f}] deg that its '
            f'cylinder strokes allow')
