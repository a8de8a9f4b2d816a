"""
Cylinder space <-> joint space and the actuator statics (report eqs. 1-12, 26-89).

Every function takes the :class:`~backhoe_kinematics.geometry.Geometry` and arrays whose
last axis is the cylinder index (5, the message order) or the joint index (4); leading
axes are batch axes.  A single sample (shape ``(5,)`` or ``(4,)``) runs on ``math``
scalars instead of numpy, the same code with another backend, because numpy's per-call
overhead dominates one sample.  Lengths m, angles rad, forces N, torques N m.
"""
from __future__ import annotations

import math

import numpy as np

from .backend import cosine_angle, cross, MATH, rot, side, split
from .geometry import CYLINDER_NAMES, Geometry

TWO_PI = 2.0 * math.pi
# The joint each cylinder drives, in CylinderState order: both swing cylinders turn
# joint 1 (eq. 50), each other cylinder its own joint (eqs. 57, 63, 89).
CYLINDER_JOINT = (0, 0, 1, 2, 3)


class StrokeError(ValueError):
    """Cylinder lengths that are not finite or lie outside the strokes."""


def check_lengths(geom: Geometry, y, tolerance: float = 0.0) -> np.ndarray:
    """
    Return y as an array, or raise StrokeError naming the first bad cylinder.

    ``tolerance`` (m) accepts readings that far beyond a stroke end (sensor noise at
    the end stops); callers that accept them should clamp with :func:`clamp_lengths`.
    """
    cyl = geom.cylinders
    if isinstance(y, (list, tuple, np.ndarray)) and np.ndim(y) == 1 and len(y) == 5:
        # One reading: plain floats are several times faster than numpy here.
        ok = all(lo - tolerance <= float(v) <= hi + tolerance
                 for v, lo, hi in zip(y, cyl.min_lengths, cyl.max_lengths))
        if ok:
            return np.asarray(y, dtype=float)
    arr = np.asarray(y, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != 5:
        raise StrokeError(f'cylinder lengths: expected last axis 5, got shape {arr.shape}')
    lo = geom.cylinders.min_length - tolerance
    hi = geom.cylinders.max_length + tolerance
    bad = ~np.isfinite(arr) | (arr < lo) | (arr > hi)
    if bad.any():
        idx = np.argwhere(bad)[0]
        i = int(idx[-1])
        val = arr[tuple(idx)]
        where = ('' if arr.ndim == 1 else
                 f' (sample {tuple(int(k) for k in idx[:-1])}, {int(bad.any(-1).sum())} bad)')
        if not math.isfinite(val):
            raise StrokeError(f'cylinder {CYLINDER_NAMES[i]}: length is {val}{where}')
        raise StrokeError(
            f'cylinder {CYLINDER_NAMES[i]}: length {val:.6f} m outside its stroke '
            f'[{geom.cylinders.min_length[i]:.6f}, {geom.cylinders.max_length[i]:.6f}] m{where}'
        )
    return arr


def clamp_lengths(geom: Geometry, y) -> np.ndarray:
    """Clip lengths onto the strokes (after :func:`check_lengths` with a tolerance)."""
    c = geom.cylinders
    return np.clip(np.asarray(y, dtype=float), c.min_length, c.max_length)


# ---------------------------------------------------------------------------------------
# Cylinders -> joints (eqs. 1-12)


def _swing_candidates(lk, ops, y1, y2):
    """
    Both swing cylinders' estimates of theta_1 and their weights (eqs. 1-2).

    theta_K0J comes from eq. 1 as arccos, which folds angles above 180 deg; so does
    theta_J'0K' for cylinder 2.  theta_K0J + theta_J'0K' = 2 beta (eqs. 27, 30), so at
    most one of them is past 180 deg: of the three readings (both unfolded, cylinder 1
    folded, cylinder 2 folded) the one on which the two cylinders agree is taken.
    Returns (estimate from cyl 1, estimate from cyl 2, weight 1, weight 2, disagreement).
    """
    beta = lk.beta_swing
    a1 = cosine_angle(ops, lk.r_0K, lk.r_0J, y1)  # theta_K0J (eq. 1), folded
    a2 = cosine_angle(ops, lk.r_0K, lk.r_0J, y2)  # theta_J'0K', folded
    t1, t1f = a1 - beta, TWO_PI - a1 - beta  # eq. 2: theta_1 = theta_K0J - theta_K0Q - theta_MJ0
    t2, t2f = beta - a2, beta - TWO_PI + a2  # mirror of eq. 2 for cylinder 2
    e0, e1, e2 = ops.abs(t1 - t2), ops.abs(t1f - t2), ops.abs(t1 - t2f)
    c1 = ops.where(e1 < ops.minimum(e0, e2), t1f, t1)
    c2 = ops.where(e2 < ops.minimum(e0, e1), t2f, t2)
    # Weight each by its sensitivity (dy/dtheta ~ sin), so a cylinder near its dead
    # point (J, O0, K in line) does not spoil the estimate.
    w1, w2 = ops.sin(a1) ** 2, ops.sin(a2) ** 2
    return c1, c2, w1, w2, ops.minimum(ops.minimum(e0, e1), e2)


def cylinders_to_joints(geom: Geometry, y, check: bool = True):
    """
    Joint angles theta (..., 4) from cylinder lengths y (..., 5) by eqs. 1-12.

    Raises StrokeError for a NaN or a length outside its stroke (``check=False`` skips
    that for callers that already checked).
    """
    if check:
        check_lengths(geom, y)
    cols, ops, pack = split(y, 5, 'cylinder lengths')
    th1, th2, th3, th4, _, _ = _joint_angles(geom.linkage, ops, cols)
    return pack([th1, th2, th3, th4])


def _joint_angles(lk, ops, cols):
    """
    Return theta_1..4, pin H (frame 3) and the swing cylinders' disagreement (rad).

    From the five lengths (eqs. 1-12).
    """
    y1, y2, y3, y4, y5 = cols
    c1, c2, w1, w2, gap = _swing_candidates(lk, ops, y1, y2)
    th1 = (w1 * c1 + w2 * c2) / (w1 + w2)
    # Boom, eqs. 3-4.
    th_A1B = cosine_angle(ops, lk.r_1A, lk.r_1B, y3)
    th2 = math.pi - lk.theta_01A - lk.sense_boom * th_A1B - lk.theta_B12
    # Stick, eqs. 5-6.
    th_C2D = cosine_angle(ops, lk.r_2C, lk.r_2D, y4)
    th3 = 3.0 * math.pi - lk.theta_12C - lk.sense_stick * th_C2D - lk.theta_D23
    # Bucket, eqs. 7-12.
    H = _bucket_H(lk, ops, y5)
    th4 = _bucket_theta4(lk, ops, H)
    return th1, th2, th3, th4, H, gap


def _bucket_H(lk, ops, y5):
    """
    Pin H in frame 3 from the bucket cylinder length (eqs. 7-9).

    theta_EFH from eq. 7; eq. 8 turns the ray F->E by -theta_EFH onto F->H; H is then
    placed with coordinates instead of eqs. 9-10's second cosine law, which loses the
    sign of theta_F3H when H crosses the line O3-F.
    """
    F, E = lk.pin_F, lk.pin_E
    th_EFH = cosine_angle(ops, lk.r_EF, lk.r_FH, y5)
    eps = math.atan2(E[1] - F[1], E[0] - F[0])
    ang = eps - th_EFH
    return (F[0] + lk.r_FH * ops.cos(ang), F[1] + lk.r_FH * ops.sin(ang))


def _bucket_theta4(lk, ops, H):
    """theta_4 from H (eqs. 9-12)."""
    F = lk.pin_F
    th_F3H = ops.arctan2(cross(H, F), H[0] * F[0] + H[1] * F[1])  # signed, eq. 10
    r_3H = ops.sqrt(H[0] * H[0] + H[1] * H[1])  # eq. 9
    th_H3G = cosine_angle(ops, r_3H, lk.r_3G, lk.r_GH)  # eq. 11
    return 3.0 * math.pi - th_F3H - th_H3G - lk.theta_G34 - lk.theta_23F  # eq. 12


def bucket_points(geom: Geometry, y5):
    """Pins H and G and theta_4 in frame 3 for a bucket cylinder length (scalar)."""
    lk = geom.linkage
    H = _bucket_H(lk, MATH, float(y5))
    th4 = _bucket_theta4(lk, MATH, H)
    G = rot(MATH, th4, lk.pin_G)
    return np.array(H), np.array(G), th4


def swing_disagreement(geom: Geometry, y) -> np.ndarray:
    """How far apart the two swing cylinders put theta_1, rad (…)."""
    (y1, y2, *_), ops, _ = split(y, 5, 'cylinder lengths')
    return np.asarray(_swing_candidates(geom.linkage, ops, y1, y2)[4])


# ---------------------------------------------------------------------------------------
# Joints -> cylinders (eqs. 26-43)


def joints_to_cylinders(geom: Geometry, theta, check: bool = True):
    """
    Cylinder lengths y (..., 5) for joint angles theta (..., 4), eqs. 26-43.

    With ``check`` (default) a pose the strokes cannot reach raises StrokeError; lengths
    within 1e-9 m of a stroke end are put on it (round-off of a round trip).
    """
    (t1, t2, t3, t4), ops, pack = split(theta, 4, 'joint angles')
    cols, _, h2 = _lengths(geom, ops, t1, t2, t3, t4)
    y = pack(cols)
    if check:
        if np.any(np.asarray(h2) < 0.0):
            raise StrokeError('bucket angle outside what the bucket linkage can assemble')
        if not np.all(np.isfinite(theta)):
            raise StrokeError('joint angles are not finite')
        tol = 1e-9
        check_lengths(geom, y, tolerance=tol)
        y = clamp_lengths(geom, y)
    return y


def pose_lengths(geom: Geometry, theta) -> list:
    """
    Return the five cylinder lengths (m), plain floats, of one pose theta (4,), unchecked.

    :func:`joints_to_cylinders` (eqs. 26-43) without its checks or arrays: the teleop's
    setpoints, once a pose (1 kHz) and more on a reachable set's boundary.
    """
    t1, t2, t3, t4 = (float(v) for v in theta)
    return _lengths(geom, MATH, t1, t2, t3, t4)[0]


def _lengths(geom, ops, t1, t2, t3, t4):
    """([y1..y5], pin H (frame 3), h2 of :func:`_bucket_H_inverse`) for one pose, eqs. 26-43."""
    lk = geom.linkage
    # Swing, eqs. 26-31.
    th_K0J = lk.theta_MJ0 + t1 + math.pi / 2.0 - lk.theta_10K  # eqs. 26-27
    th_J0K = lk.theta_MJ0 - t1 + math.pi / 2.0 - lk.theta_10K  # eqs. 29-30
    y1 = side(ops, lk.r_0J, lk.r_0K, th_K0J)  # eq. 28
    y2 = side(ops, lk.r_0J, lk.r_0K, th_J0K)  # eq. 31
    # Boom, eqs. 32-33 (cos is even: the sense of theta_A1B does not matter here).
    y3 = side(ops, lk.r_1A, lk.r_1B, math.pi - lk.theta_01A - t2 - lk.theta_B12)
    # Stick, eqs. 34-35.
    y4 = side(ops, lk.r_2C, lk.r_2D, math.pi - lk.theta_D23 - lk.theta_12C - t3)
    # Bucket, eqs. 36-43, then y5 = |EH| (eq. 43).
    H, h2 = _bucket_H_inverse(geom, ops, t4)
    E = lk.pin_E
    y5 = ops.sqrt((H[0] - E[0]) ** 2 + (H[1] - E[1]) ** 2)
    return [y1, y2, y3, y4, y5], H, h2


def _bucket_H_inverse(geom, ops, t4):
    """
    Return pin H in frame 3 for a bucket angle (eqs. 36-42), and h2.

    G from theta_4, H where the circles about F (r_FH) and G (r_GH) meet, on the side of
    FG fixed by the four-bar's assembly mode.  This replaces the report's branch on
    theta_4 + theta_G34 > 2 pi.  h2 < 0 means the four-bar cannot close at that angle.
    """
    lk = geom.linkage
    G = rot(ops, t4, lk.pin_G)
    F = lk.pin_F
    dx, dy = G[0] - F[0], G[1] - F[1]
    dist = ops.sqrt(dx * dx + dy * dy)
    along = (lk.r_FH**2 - lk.r_GH**2 + dist * dist) / (2.0 * dist)
    h2 = lk.r_FH**2 - along * along
    h = geom.bucket_mode * ops.sqrt(ops.where(h2 > 0.0, h2, 0.0))
    return (F[0] + (along * dx - h * dy) / dist, F[1] + (along * dy + h * dx) / dist), h2


def bucket_H_from_theta4(geom: Geometry, theta4: float) -> tuple:
    """Pin H (frame 3, m) for one bucket angle theta_4."""
    return _bucket_H_inverse(geom, MATH, float(theta4))[0]


# ---------------------------------------------------------------------------------------
# Statics (eqs. 44-89)


def cylinder_moment_arms(geom: Geometry, y, check: bool = True):
    """
    Torque per unit rod force, (..., 5): d y_i / d theta_j of the joint cylinder i drives.

    Entries: swing cylinders 1 and 2 about z0 (eqs. 44-50), boom about z1 (53-57), stick
    about z2 (58-63), bucket about z3 through the four-bar (64-89).  By virtual work this
    is also the cylinder Jacobian: y_dot_i = arm_i * theta_dot_j.
    """
    if check:
        check_lengths(geom, y)
    cols, ops, pack = split(y, 5, 'cylinder lengths')
    return pack(_statics(geom.linkage, ops, cols)[1])


def solve_reading(geom: Geometry, y) -> tuple:
    """
    Solve one reading (5,) in one pass: (theta (4,), moment arms (5,), disagreement rad).

    Plain floats, no stroke check.  The per-message core of the sensor node.
    """
    cols = [float(v) for v in y]
    theta, arm, gap = _statics(geom.linkage, MATH, cols)
    return theta, arm, gap


def pose_lengths_and_arms(geom: Geometry, theta) -> tuple:
    """
    Return (y (..., 5), moment arms (..., 5)) of poses theta (..., 4), unchecked.

    joints_to_cylinders and cylinder_moment_arms at once, the arms from the pose's own
    angles rather than solved again from y (so also beyond the strokes, where the
    simulator's end stops are).  What the simulator tabulates.
    """
    (t1, t2, t3, t4), ops, pack = split(theta, 4, 'joint angles')
    y, H, _ = _lengths(geom, ops, t1, t2, t3, t4)
    return pack(y), pack(_moment_arms(geom.linkage, ops, y, t1, t2, t3, t4, H))


def _statics(lk, ops, cols):
    """(theta_1..4, the five moment arms, swing disagreement)."""
    th1, th2, th3, th4, H, gap = _joint_angles(lk, ops, cols)
    return (th1, th2, th3, th4), _moment_arms(lk, ops, cols, th1, th2, th3, th4, H), gap


def _moment_arms(lk, ops, cols, th1, th2, th3, th4, H):
    """Return the five moment arms at lengths cols, pose th1..4 and bucket pin H (frame 3)."""
    y1, y2, y3, y4, y5 = cols
    # Swing (eqs. 44-50), in the base frame seen from above: K = r_QK x1 + p_1K_z z1.
    s1, co1 = ops.sin(th1), ops.cos(th1)
    Kx, Ky = lk.r_QK * co1 + lk.p_1K_z * s1, lk.r_QK * s1 - lk.p_1K_z * co1
    Kpx, Kpy = lk.r_QK * co1 - lk.p_1K_z * s1, lk.r_QK * s1 + lk.p_1K_z * co1
    arm1 = cross((Kx, Ky), (Kx + lk.r_0M, Ky + lk.r_JM)) / y1  # p_0K x f_r1 . z0, eq. 50
    arm2 = cross((Kpx, Kpy), (Kpx + lk.r_0M, Kpy - lk.r_JM)) / y2
    # Boom (eqs. 53-57): the rod pushes B away from A; moment about O1.
    A = lk.pin_A
    B = rot(ops, th2, lk.pin_B)
    arm3 = cross(B, (B[0] - A[0], B[1] - A[1])) / y3
    # Stick (eqs. 58-63): the rod pushes D away from C; moment about O2.
    C = lk.pin_C
    D = rot(ops, th3, lk.pin_D)
    arm4 = cross(D, (D[0] - C[0], D[1] - C[1])) / y4
    # Bucket (eqs. 64-89): balance pin H between the rod (E->H), link FH and link GH
    # (eqs. 84-85), then the moment of link GH's force on the bucket at G about O3.
    G = rot(ops, th4, lk.pin_G)
    F, E = lk.pin_F, lk.pin_E
    u_rod = ((H[0] - E[0]) / y5, (H[1] - E[1]) / y5)
    u_HF = ((F[0] - H[0]) / lk.r_FH, (F[1] - H[1]) / lk.r_FH)
    u_HG = ((G[0] - H[0]) / lk.r_GH, (G[1] - H[1]) / lk.r_GH)
    det = cross(u_HF, u_HG)
    tension_GH = -cross(u_HF, u_rod) / det  # per unit rod force, eq. 85
    arm5 = cross(G, (-tension_GH * u_HG[0], -tension_GH * u_HG[1]))  # eqs. 86-89
    return [arm1, arm2, arm3, arm4, arm5]


def cylinder_forces_to_joint_torques(geom: Geometry, y, f, check: bool = True):
    """
    Joint torques tau (..., 4) from rod forces f (..., 5; + pushing the rod out), eqs. 44-89.

    The report's eq. 49 uses |f_r|; here the sign is kept, so a pulling cylinder gives
    the opposite torque.  Internal forces through the joint axes do no work and are
    left out, as in the report.
    """
    return joint_torques(cylinder_moment_arms(geom, y, check), f)


def torque_sum(arm, f):
    """
    Joint torques (4-tuple) from the five moment arms and rod forces, indexable by cylinder.

    The one rule of which cylinder turns which joint (:data:`CYLINDER_JOINT`): both swing
    cylinders turn joint 1 (eq. 50), each other cylinder its own (eqs. 57, 63, 89).
    Plain arithmetic, so it runs on floats, on arrays of samples, and compiled by numba.
    """
    return (arm[0] * f[0] + arm[1] * f[1], arm[2] * f[2], arm[3] * f[3], arm[4] * f[4])


def rate_solve(arm, yd):
    """
    Joint rates (4-tuple, rad/s) from the five moment arms and cylinder rates (m/s).

    By virtual work y_dot_i = arm_i theta_dot_j; theta_dot_1 is the least-squares fit of
    both swing cylinders' rates.  Plain arithmetic, as :func:`torque_sum`.
    """
    w1 = (arm[0] * yd[0] + arm[1] * yd[1]) / (arm[0] * arm[0] + arm[1] * arm[1])
    return (w1, yd[2] / arm[2], yd[3] / arm[3], yd[4] / arm[4])


def _columns(x, what):
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (5,):
        raise ValueError(f'{what}: last axis must have length 5, got shape {x.shape}')
    return np.moveaxis(x, -1, 0)


def joint_torques(arm, f) -> np.ndarray:
    """Return tau (..., 4) from moment arms and rod forces (..., 5) by :func:`torque_sum`."""
    return np.stack(torque_sum(_columns(arm, 'moment arms'), _columns(f, 'rod forces')), axis=-1)


def cylinder_rates_to_joint_rates(geom: Geometry, y, ydot, check: bool = True):
    """Return joint rates theta_dot (..., 4, rad/s) from cylinder rates (..., 5) by rate_solve."""
    arm = cylinder_moment_arms(geom, y, check)
    return np.stack(rate_solve(_columns(arm, 'moment arms'), _columns(ydot, 'cylinder rates')),
                    axis=-1)


# ---------------------------------------------------------------------------------------
# What the strokes allow


def random_cylinder_lengths(geom: Geometry, n: int, rng) -> np.ndarray:
    """
    Return n readings uniform over the stroke box, (n, 5).

    Boom, stick and bucket lengths uniform in their strokes, the two swing cylinders
    from a swing angle uniform in the arc (they are one degree of freedom).
    """
    lo, hi = geom.joint_range
    c = geom.cylinders
    theta = np.zeros((n, 4)) + 0.5 * (lo + hi)
    theta[:, 0] = rng.uniform(lo[0], hi[0], n)
    y = np.asarray(joints_to_cylinders(geom, theta))
    for i in (2, 3, 4):
        y[:, i] = rng.uniform(c.min_length[i], c.max_length[i], n)
    return y


def linkage_margins(geom: Geometry, i: int, ys) -> np.ndarray:
    """
    Smallest transmission sine along cylinder i's lengths ys (i = 2, 3, 4).

    0 at a dead point, where the cylinder (boom, stick, bucket) can no longer turn its
    joint.
    """
    lk = geom.linkage
    ys = np.asarray(ys, dtype=float)
    cos_arg = {
        2: (lk.r_1A, lk.r_1B),
        3: (lk.r_2C, lk.r_2D),
        4: (lk.r_EF, lk.r_FH),
    }[i]
    raw = (cos_arg[0] ** 2 + cos_arg[1] ** 2 - ys**2) / (2 * cos_arg[0] * cos_arg[1])
    margin = np.sqrt(np.clip(1.0 - raw**2, 0.0, None))
    margin = np.where(np.abs(raw) > 1.0, -1.0, margin)
    if i != 4:
        return margin
    out = np.empty_like(ys)
    F = np.array(lk.pin_F)
    for k, y5 in enumerate(ys):
        H, G, _ = bucket_points(geom, y5)
        hf, hg, g3 = F - H, G - H, -G
        s_toggle = abs(cross(hf, hg)) / (np.linalg.norm(hf) * np.linalg.norm(hg))
        s_dead = abs(cross(-hg, g3)) / (np.linalg.norm(hg) * np.linalg.norm(g3))
        out[k] = min(margin[k], s_toggle, s_dead)
    return out


def stroke_joint_range(geom: Geometry) -> tuple:
    """(min, max) arrays of joint angles reachable within the strokes, rad."""
    lk, cyl = geom.linkage, geom.cylinders
    beta = lk.beta_swing

    def fold(y):
        return cosine_angle(MATH, lk.r_0K, lk.r_0J, float(y))

    # Each swing cylinder's closed length ends the arc on its side; its maximum ends it
    # on the other side only if the cylinder cannot reach the dead point J-O0-K.
    dead = lk.r_0J + lk.r_0K
    lo1, hi1 = fold(cyl.min_length[0]) - beta, beta - fold(cyl.min_length[1])
    if cyl.max_length[1] < dead:
        lo1 = max(lo1, beta - fold(cyl.max_length[1]))
    if cyl.max_length[0] < dead:
        hi1 = min(hi1, fold(cyl.max_length[0]) - beta)
    ends = cylinders_to_joints(
        geom, np.array([[cyl.max_length[0], cyl.max_length[1], *cyl.min_length[2:]],
                        [cyl.max_length[0], cyl.max_length[1], *cyl.max_length[2:]]]),
        check=False)
    lo = np.minimum(ends[0], ends[1])
    hi = np.maximum(ends[0], ends[1])
    lo[0], hi[0] = lo1, hi1
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi
