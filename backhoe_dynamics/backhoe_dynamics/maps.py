"""
The kinematic maps of the simulator's RK4 stages, compiled: lengths, arms, tip, J_v.

Each cylinder's length y and moment arm dy/dq depend on one joint only (eqs. 26-43 and
44-89: both swing cylinders on theta_1, the boom, stick and bucket cylinders on theta_2,
theta_3, theta_4; :data:`~backhoe_kinematics.linkage.CYLINDER_JOINT`).  So they are
tabulated once from the kinematics' own equations
(:func:`~backhoe_kinematics.linkage.pose_lengths_and_arms`) at ``TABLE_POINTS`` angles
over each joint's stroke range and ``MARGIN`` beyond it (the end stops), and read back
by cubic Hermite interpolation, whose value and slope at each angle tabulated are the
length and the arm there.  The arm returned is the interpolant's own slope, so the rates
y_dot = arm q_dot and the torques tau = arm^T f stay one map and create no energy.  Off
by less than 1e-12 m and 1e-11 m/rad anywhere (test_dynamics); beyond the table, linear.

The tip and its translational Jacobian are eqs. 13-14 multiplied out for Table 1 (the
planar chain :func:`~backhoe_kinematics.arm.tip_offsets`, compiled, swung by theta_1),
the same as :func:`~backhoe_kinematics.arm.forward_kinematics` and
:func:`~backhoe_kinematics.arm.jacobian`.
"""
from __future__ import annotations

import math

from backhoe_kinematics.arm import tip_offsets
from backhoe_kinematics.linkage import CYLINDER_JOINT, pose_lengths_and_arms
import numpy as np

from .compiled import njit, OPS

# Per joint: 0.55 mrad apart over a 3.3 rad range with its margins, where the
# interpolation's error (as the step cubed) meets the round-off of differences of
# lengths (as one over the step).
TABLE_POINTS = 6001
MARGIN = 0.05  # rad tabulated beyond each end of a joint's stroke range
# Entries of the maps' constants (map_constants): each cylinder's first tabulated angle
# and the angle between entries (rad), the DH link lengths a_1..a_4 and d_1 (m, Table 1).
M_START, M_STEP, M_A, M_D1, M_SIZE = 0, 5, 10, 14, 15

_tip_offsets = njit(tip_offsets)


def map_tables(geom, points: int = TABLE_POINTS) -> tuple:
    """
    Return (constants (M_SIZE,), table (5, points, 2)): y (m) and dy/dq (m/rad) per cylinder.

    Cylinder c's entry k is at the angle start_c + k step_c of its joint.
    """
    lo, hi = geom.joint_range
    theta = (lo - MARGIN) + np.linspace(0.0, 1.0, points)[:, None] * (hi - lo + 2.0 * MARGIN)
    y, arm = pose_lengths_and_arms(geom, theta)
    joint = list(CYLINDER_JOINT)
    c = np.zeros(M_SIZE)
    c[M_START:M_START + 5] = theta[0, joint]
    c[M_STEP:M_STEP + 5] = (theta[1] - theta[0])[joint]
    c[M_A:M_A + 4], c[M_D1] = geom.dh.a, geom.dh.d[0]
    table = np.stack([np.asarray(y).T, np.asarray(arm).T], axis=-1)
    if not np.all(np.isfinite(table)):
        raise ValueError(f'the linkage does not assemble within {MARGIN} rad of the strokes')
    return c, np.ascontiguousarray(table)


@njit(cache=True)
def lengths_and_arms(mc, table, q, y, arm):
    """Fill y (5, m) and the moment arms dy/dq (5, m/rad) at the pose q (4, rad)."""
    last = table.shape[1] - 1
    for c in range(5):
        step = mc[M_STEP + c]
        u = (q[CYLINDER_JOINT[c]] - mc[M_START + c]) / step
        k = min(max(int(math.floor(u)), 0), last - 1)
        t = u - k
        if t < 0.0 or t > 1.0:  # beyond the table: on from its end, linearly
            e = 0 if t < 0.0 else last
            arm[c] = table[c, e, 1]
            y[c] = table[c, e, 0] + arm[c] * (u - e) * step
            continue
        y0, m0 = table[c, k, 0], table[c, k, 1] * step
        y1, m1 = table[c, k + 1, 0], table[c, k + 1, 1] * step
        t2 = t * t
        t3 = t2 * t
        y[c] = ((2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + t) * m0
                + (3.0 * t2 - 2.0 * t3) * y1 + (t3 - t2) * m1)
        arm[c] = ((6.0 * t2 - 6.0 * t) * (y0 - y1) + (3.0 * t2 - 4.0 * t + 1.0) * m0
                  + (3.0 * t2 - 2.0 * t) * m1) / step


# Not cached: it calls tip_offsets of another module (numba's cache would not see it change).
@njit
def tip_and_jacobian(mc, q, tip, J):
    """Fill the tip (3, m, base frame) and its J_v (3, 4, m/rad) at the pose q (4, rad)."""
    r1, z1, r2, z2, r3, z3 = _tip_offsets(OPS, mc[M_A:M_A + 4], q[1], q[2], q[3])
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    r0 = mc[M_A] + r1
    tip[0], tip[1], tip[2] = r0 * c1, r0 * s1, mc[M_D1] + z1
    J[0, 0], J[1, 0], J[2, 0] = -r0 * s1, r0 * c1, 0.0
    J[0, 1], J[1, 1], J[2, 1] = -z1 * c1, -z1 * s1, r1
    J[0, 2], J[1, 2], J[2, 2] = -z2 * c1, -z2 * s1, r2
    J[0, 3], J[1, 3], J[2, 3] = -z3 * c1, -z3 * s1, r3
