#!/usr/bin/env python3
"""
Estimate the John Deere 47's linkage and write params/jd47.yaml.

No pin coordinates of this machine are published.  This script fits the report's
dimensions (Table 1's a_i and the pins of Figs. 4-7, in the report's arrangement) so
that the cylinder strokes reproduce the published dealer figures:

* reach from the swing-pivot centre line at ground level: 114 in
* maximum digging depth: 91 in below ground, boom pivot 14 in above ground
* swing arc 180 deg (two swing cylinders) and bucket rotation 180 deg

with the strokes of the Georgia Tech simulator file (README "Sources"): stick
27.25-44.625 in, bucket 23.375-37.125 in, boom max 44.625 in.  The problem has more
unknowns than targets, so each dimension is pulled weakly toward a prior (a plausible
layout for a backhoe of this size) and every linkage is kept away from its dead
points (transmission angles of at least 15 deg).  It prints the residuals and writes
them into the parameter file.

Run:  python backhoe_kinematics/scripts/fit_jd47.py        (about 10-30 s)
The optimum depends on the SciPy and NumPy versions (a local optimiser on a fit with
more unknowns than targets): a rerun may move the estimate by tenths of an inch.
Replace the estimate with measured values as soon as somebody takes a tape measure
to the machine: edit the YAML, keep the comments honest.
"""
from __future__ import annotations

import math
from pathlib import Path
import sys

import numpy as np
from scipy.optimize import least_squares, minimize

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from backhoe_kinematics.arm import forward_kinematics  # noqa: E402, I100
from backhoe_kinematics.linkage import cylinders_to_joints, linkage_margins  # noqa: E402, I100
from backhoe_kinematics.loader import geometry_from_dict  # noqa: E402, I100
from backhoe_kinematics.parameters import ParameterError  # noqa: E402, I100
from paramfile import (DEG, IN, JD47_MASS_PROPERTIES, LB, LB_IN2,  # noqa: E402, I100
                       links_yaml, num, PSI, SENSOR_OVERRANGE_YAML, vec, write)

# Published (JD dealer specification, README "Sources"), inches and degrees.
REACH_AT_GROUND = 114.0
DEPTH = 91.0
PIVOT_HEIGHT = 14.0
SWING_ARC = 180.0
BUCKET_ROTATION = 180.0
STICK = (27.25, 44.625)
BUCKET = (23.375, 37.125)
BOOM_MAX = 44.625
# Dead length (closed length minus stroke) of the two known cylinders: 9.875 and 9.625 in.
DEAD_LENGTH = 0.5 * ((STICK[0] - (STICK[1] - STICK[0])) + (BUCKET[0] - (BUCKET[1] - BUCKET[0])))
BOOM_MIN = 0.5 * (BOOM_MAX + DEAD_LENGTH)  # a boom cylinder built like the other two

MIN_TRANSMISSION = 15.0 * DEG

# Unknowns (in, deg) with priors and prior scales.
NAMES = ['a1', 'a2', 'a3', 'a4', 'r_1A', 'theta_01A', 'r_1B', 'theta_B12', 'r_2C', 'theta_12C',
         'r_2D', 'theta_D23', 'r_3F', 'theta_23F', 'r_EF', 'theta_DFE', 'r_FH', 'r_GH',
         'r_3G', 'theta_G34']
PRIOR = np.array([12.0, 58.0, 40.0, 16.0, 12.0, 70.0, 36.0, 12.0, 36.0, 12.0,
                  11.0, 160.0, 8.0, 4.0, 30.0, 12.0, 9.0, 9.0, 6.0, 95.0])
SCALE = np.array([4.0, 15.0, 10.0, 5.0, 4.0, 30.0, 10.0, 15.0, 10.0, 15.0,
                  4.0, 20.0, 3.0, 10.0, 8.0, 20.0, 3.0, 3.0, 2.0, 30.0])
PRIOR_WEIGHT = 0.02


def swing_layout():
    """
    Lay out the swing triangle (Fig. 4) in closed form, inches and radians.

    Swing cylinders built like the others (dead length 9.75 in), 20 in from the swing
    pivot to the base pins J and 6 in to the swing-link pins K (estimates); the maximum
    length passes the dead point (J, O0, K in line) by 0.25 in so that a cylinder can
    carry the swing past 180 deg of theta_K0J while the other pushes.  Then the 180 deg
    arc fixes beta = theta_K0J at theta_1 = 0: each cylinder closed at one end of the arc.
    """
    r_0J, r_0K = 20.0, 6.0
    y_max = r_0J + r_0K + 0.25
    y_min = 0.5 * (y_max + DEAD_LENGTH)
    alpha_min = math.acos((r_0J**2 + r_0K**2 - y_min**2) / (2 * r_0J * r_0K))
    beta = alpha_min + 0.5 * SWING_ARC * DEG
    theta_10K = 10.0 * DEG  # K 10 deg off the arm's centre line (estimate)
    theta_MJ0 = beta - (math.pi / 2 - theta_10K)
    return {'r_0M': r_0J * math.sin(theta_MJ0), 'r_JM': r_0J * math.cos(theta_MJ0),
            'r_QK': r_0K * math.cos(theta_10K), 'p_1K_z': r_0K * math.sin(theta_10K),
            'y_min': y_min, 'y_max': y_max}


def geometry_dict(p, swing):
    """Build the parameter mapping (SI) for an unknown vector p (in, deg)."""
    v = dict(zip(NAMES, p))
    ang = {k: v[k] * DEG for k in NAMES if k.startswith('theta')}
    lin = {k: v[k] * IN for k in NAMES if not k.startswith('theta')}
    mins = [swing['y_min'], swing['y_min'], BOOM_MIN, STICK[0], BUCKET[0]]
    maxs = [swing['y_max'], swing['y_max'], BOOM_MAX, STICK[1], BUCKET[1]]
    eye = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]
    return {
        'name': 'jd47',
        'gravity': 9.80665,
        'dh': {'a': [lin['a1'], lin['a2'], lin['a3'], lin['a4']],
               'alpha': [math.pi / 2, 0.0, 0.0, 0.0], 'd': [0.0, 0.0, 0.0, 0.0]},
        'linkage': {
            'swing': {k: swing[k] * IN for k in ('r_0M', 'r_JM', 'r_QK', 'p_1K_z')},
            'boom': {'r_1A': lin['r_1A'], 'theta_01A': ang['theta_01A'], 'r_1B': lin['r_1B'],
                     'theta_B12': ang['theta_B12'], 'sense': 1},
            'stick': {'r_2C': lin['r_2C'], 'theta_12C': ang['theta_12C'], 'r_2D': lin['r_2D'],
                      'theta_D23': ang['theta_D23'], 'sense': 1},
            'bucket': {k: (lin[k] if k in lin else ang[k]) for k in
                       ('r_3F', 'theta_23F', 'r_EF', 'theta_DFE', 'r_FH', 'r_GH', 'r_3G',
                        'theta_G34')},
        },
        'cylinders': {'min_length': [m * IN for m in mins], 'max_length': [m * IN for m in maxs],
                      'bore': [0.05] * 5, 'rod': [0.025] * 5, 'relief_pressure': 1.7e7,
                      'sensor_overrange': 0.005},
        'links': [{'mass': 1.0, 'com': [0.0, 0.0, 0.0], 'inertia': eye} for _ in range(4)],
        'joint_limits': {'min': [-4.0] * 4, 'max': [10.0] * 4},
    }


def workspace(geom, n=31):
    """Tip positions over a grid of the boom, stick and bucket strokes (swing 0)."""
    c = geom.cylinders
    axes = [np.linspace(c.min_length[i], c.max_length[i], n) for i in (2, 3, 4)]
    g3, g4, g5 = np.meshgrid(*axes, indexing='ij')
    y = np.stack([np.full_like(g3, c.min_length[0] + 0.5 * (c.max_length[0] - c.min_length[0])),
                  np.full_like(g3, c.min_length[1] + 0.5 * (c.max_length[1] - c.min_length[1])),
                  g3, g4, g5], axis=-1)
    theta = cylinders_to_joints(geom, y, check=False)
    theta[..., 0] = 0.0
    p, _ = forward_kinematics(geom, theta)
    return p[..., 0], p[..., 2]  # horizontal distance from the swing axis, height


def _tip(geom, u):
    """Tip (horizontal distance, height) for normalised strokes u in [0, 1]^3, swing 0."""
    c = geom.cylinders
    u = np.concatenate([[0.5, 0.5], np.clip(u, 0, 1)])
    y = c.min_length + u * (c.max_length - c.min_length)
    theta = cylinders_to_joints(geom, y, check=False)
    theta[0] = 0.0
    p, _ = forward_kinematics(geom, theta)
    return p[0], p[2]


def reach_and_depth(geom):
    """
    Find the reach at ground and the depth below ground, inches.

    The best grid point, polished by a bounded local optimisation so that both are
    smooth functions of the dimensions.
    """
    x, z = workspace(geom)
    n = x.shape[0]
    ground = -PIVOT_HEIGHT * IN
    k = np.unravel_index(np.argmin(z), z.shape)
    sol = minimize(lambda u: _tip(geom, u)[1], np.array(k) / (n - 1), method='L-BFGS-B',
                   bounds=[(0, 1)] * 3, options={'eps': 1e-7})
    depth = ground - min(float(sol.fun), float(z[k]))
    near = np.where(np.abs(z - ground) < 0.03, x, -np.inf)
    k = np.unravel_index(np.argmax(near), near.shape)
    sol = minimize(lambda u: -_tip(geom, u)[0], np.array(k) / (n - 1), method='SLSQP',
                   bounds=[(0, 1)] * 3, options={'eps': 1e-7, 'ftol': 1e-12},
                   constraints=[{'type': 'eq', 'fun': lambda u: _tip(geom, u)[1] - ground}])
    reach = -float(sol.fun) if sol.success else float(near[k])
    return reach / IN, depth / IN


def transmission_excess(geom, n=31):
    """
    Measure how near the linkages come to their dead points.

    For the boom, stick and bucket linkages: how far each triangle's cosine goes past
    cos(MIN_TRANSMISSION) along the stroke (0 where the angle stays inside).  Unclipped,
    so that the fit is pushed back even from linkages that cannot close at all.
    """
    lk, c = geom.linkage, geom.cylinders
    limit = math.cos(MIN_TRANSMISSION)

    def excess(p, q, opposite):
        cos = (p * p + q * q - opposite * opposite) / (2.0 * p * q)
        return np.maximum(0.0, np.abs(cos) - limit)

    ys = [np.linspace(c.min_length[i], c.max_length[i], n) for i in (2, 3, 4)]
    boom = excess(lk.r_1A, lk.r_1B, ys[0])
    stick = excess(lk.r_2C, lk.r_2D, ys[1])
    # Bucket: E-F-H (eq. 7), then O3-H-G (eq. 11) and F-H-G (the four-bar's toggle).
    F, E = np.array(lk.pin_F), np.array(lk.pin_E)
    cos_EFH = (lk.r_EF**2 + lk.r_FH**2 - ys[2] ** 2) / (2 * lk.r_EF * lk.r_FH)
    th_EFH = np.arccos(np.clip(cos_EFH, -1, 1))
    ang = math.atan2(E[1] - F[1], E[0] - F[0]) - th_EFH
    H = F[:, None] + lk.r_FH * np.array([np.cos(ang), np.sin(ang)])
    r_3H = np.hypot(H[0], H[1])
    cos_H3G = (r_3H**2 + lk.r_3G**2 - lk.r_GH**2) / (2 * r_3H * lk.r_3G)
    th_H3G = np.arccos(np.clip(cos_H3G, -1, 1))
    phi_G = np.arctan2(H[1], H[0]) - th_H3G
    G = lk.r_3G * np.array([np.cos(phi_G), np.sin(phi_G)])
    r_FG = np.hypot(G[0] - F[0], G[1] - F[1])
    bucket = (excess(lk.r_EF, lk.r_FH, ys[2])
              + np.maximum(0.0, np.abs(cos_H3G) - limit)
              + excess(lk.r_FH, lk.r_GH, r_FG)
              + excess(lk.r_GH, lk.r_3G, r_3H))  # at G: O3-G-H in line is the bucket's dead point
    return boom, stick, bucket


def residuals(p, swing, report=False):
    try:
        geom = geometry_from_dict(geometry_dict(p, swing), source='fit', check_strokes=False)
    except ParameterError:
        return np.full(8 + len(NAMES), 50.0)
    reach, depth = reach_and_depth(geom)
    lo, hi = geom.joint_range
    rotation = math.degrees(hi[3] - lo[3])
    pen = [100.0 * float(np.sum(hinge)) for hinge in transmission_excess(geom)]
    # Stick may not fold into the boom: interior angle O1-O2-O3 (eq. 21) in [25, 165] deg.
    th321 = np.degrees(np.array([lo[2], hi[2]]) - math.pi)
    pen.append(max(0.0, 25.0 - th321.min()) + max(0.0, th321.max() - 165.0))
    # The boom lowers below horizontal and rises above it.
    pen.append(max(0.0, math.degrees(lo[1]) + 20.0) + max(0.0, 20.0 - math.degrees(hi[1])))
    res = np.concatenate([[reach - REACH_AT_GROUND, depth - DEPTH, rotation - BUCKET_ROTATION],
                          pen, PRIOR_WEIGHT * (p - PRIOR) / SCALE * 10.0])
    if report:
        return {'reach': reach, 'depth': depth, 'rotation': rotation, 'geom': geom}
    return res


def main():
    swing = swing_layout()
    p = PRIOR
    for step in (1e-3, 1e-5):  # coarse, then fine finite-difference steps
        sol = least_squares(residuals, p, args=(swing,), diff_step=step, x_scale=SCALE,
                            max_nfev=1500, ftol=1e-12, xtol=1e-12, gtol=1e-12)
        print(f'diff_step {step:g}: cost {sol.cost:.6g}, {sol.nfev} evaluations', flush=True)
        p = sol.x
    rep = residuals(p, swing, report=True)
    geom = rep['geom']
    lo, hi = geom.joint_range
    swing_arc = math.degrees(hi[0] - lo[0])
    res = {
        'reach at ground': (rep['reach'], REACH_AT_GROUND, 'in'),
        'digging depth': (rep['depth'], DEPTH, 'in'),
        'swing arc': (swing_arc, SWING_ARC, 'deg'),
        'bucket rotation': (rep['rotation'], BUCKET_ROTATION, 'deg'),
    }
    c = geom.cylinders
    for i, name in ((2, 'boom'), (3, 'stick'), (4, 'bucket')):
        m = linkage_margins(geom, i, np.linspace(c.min_length[i], c.max_length[i], 201))
        res[f'{name} smallest transmission angle'] = (math.degrees(math.asin(m.min())),
                                                      math.degrees(MIN_TRANSMISSION), 'deg')
    for k, (got, want, unit) in res.items():
        print(f'{k:16s} {got:10.4f} {unit}  target {want:8.3f}  residual {got - want:+.2e}')
    for n, v in zip(NAMES, p):
        print(f'  {n:10s} {v:10.4f}')
    print('joint range (deg):', np.round(np.degrees(lo), 2), np.round(np.degrees(hi), 2))
    path = write('jd47', render(p, swing, geom, res))
    print(f'wrote {path}')


def render(p, swing, geom, res) -> str:
    v = dict(zip(NAMES, p))
    lo, hi = geom.joint_range
    resid = '\n'.join(
        f"#   {k}: {got:.4f} {u} ({'published' if 'transmission' not in k else 'asked at least'} "
        f'{want:g} {u}, residual {got - want:+.2e} {u})' for k, (got, want, u) in res.items())

    def L(name):
        return f'{num(v[name] * IN)}  # {v[name]:.4f} in, fitted'

    def A(name):
        return f'{num(v[name] * DEG)}  # {v[name]:.4f} deg, fitted'

    a4 = v['a4']
    links = []
    frames = {'swing': 1, 'boom': 2, 'stick': 3, 'bucket': 4}
    for name, mp in JD47_MASS_PROPERTIES.items():
        com_in = np.array(mp['com'])
        note = (f"report appendix, {mp['cad']}: {mp['mass']:.4f} lb, COM "
                f'({com_in[0]:.4f}, {com_in[1]:.4f}, {com_in[2]:.4f}) in')
        if name == 'bucket':
            # CAD frame at the bucket pivot O3 (x toward the tip): move to frame 4 at O4.
            com_in = com_in - np.array([a4, 0.0, 0.0])
            note += f'; CAD origin at O3, so x - a4 ({a4:.4f} in) for frame 4 at the tip'
        links.append({'name': name, 'mass': mp['mass'] * LB, 'com': com_in * IN,
                      'inertia': np.array(mp['inertia']) * LB_IN2, 'note': note,
                      'frame': frames[name]})
    c = geom.cylinders
    mins_in = c.min_length / IN
    maxs_in = c.max_length / IN
    # The long comments of the file, built here to keep the template's lines short.
    swing_note = 'Fig. 4 (top view), eqs. 1-2, 26-31, 44-50. Closed-form layout, see'
    limits_deg = (f"min {', '.join(f'{x:.3f}' for x in np.degrees(lo))}; "
                  f"max {', '.join(f'{x:.3f}' for x in np.degrees(hi))}")
    weight_lb = sum(m['mass'] for m in JD47_MASS_PROPERTIES.values())
    tolerance = SENSOR_OVERRANGE_YAML
    p1k = f"{swing['p_1K_z']:.4f} in, estimate (theta_10K = 10 deg)"
    return f"""\
# John Deere Model 47 backhoe: the machine of Frankel's report.  SI units throughout;
# every number converted here, once, from the inch/pound source given beside it.
#
# WRITTEN BY backhoe_kinematics/scripts/fit_jd47.py -- the linkage is an ESTIMATE.
# No pin coordinates of this machine are published.  The dimensions marked 'fitted'
# were fitted so that the cylinder strokes reproduce the dealer specification (JD
# 46/47/48 backhoe sales data, operator's manual OMLVU13145); residuals of that fit:
{resid}
# Reach and depth trade against the boom's transmission limit: the weighted fit keeps
# both a fraction of an inch off rather than let the boom cylinder near its dead point.
# Replace them with measured values when somebody measures the machine.
name: jd47
gravity: 9.80665  # m/s^2, standard gravity; along -z0
dh:  # report Table 1: a(i), alpha(i), d(i); theta(i) are the joint variables
  a:
    - {L('a1')}
    - {L('a2')}
    - {L('a3')}
    - {L('a4')}
  alpha: {vec([math.pi / 2, 0, 0, 0])}  # Table 1: 90, 0, 0, 0 deg
  d: [0.0, 0.0, 0.0, 0.0]  # Table 1; the boom pivot is at the swing frame's height
linkage:
  swing:  # {swing_note} fit_jd47.swing_layout
    r_0M: {num(swing['r_0M'] * IN)}  # {swing['r_0M']:.4f} in, estimate (r_0J = 20 in)
    r_JM: {num(swing['r_JM'] * IN)}  # {swing['r_JM']:.4f} in, estimate, set by the 180 deg arc
    r_QK: {num(swing['r_QK'] * IN)}  # {swing['r_QK']:.4f} in, estimate (r_0K = 6 in)
    p_1K_z: {num(swing['p_1K_z'] * IN)}  # {p1k}
  boom:  # Fig. 5, eqs. 3-4, 32-33, 53-57
    r_1A: {L('r_1A')}
    theta_01A: {A('theta_01A')}
    r_1B: {L('r_1B')}
    theta_B12: {A('theta_B12')}
    sense: 1  # the report's arrangement: extending the boom cylinder lowers the boom (eq. 4)
  stick:  # Fig. 6, eqs. 5-6, 34-35, 58-63
    r_2C: {L('r_2C')}
    theta_12C: {A('theta_12C')}
    r_2D: {L('r_2D')}
    theta_D23: {A('theta_D23')}
    sense: 1  # the report's arrangement (eq. 6)
  bucket:  # Fig. 7, eqs. 7-12, 36-43, 64-89
    r_3F: {L('r_3F')}
    theta_23F: {A('theta_23F')}  # F on the line O3-D in the report: theta_23F = theta_23D
    r_EF: {L('r_EF')}
    theta_DFE: {A('theta_DFE')}
    r_FH: {L('r_FH')}
    r_GH: {L('r_GH')}
    r_3G: {L('r_3G')}
    theta_G34: {A('theta_G34')}
cylinders:  # order: swing 1 (y_c(1)), swing 2 (y_c(2)), boom, stick, bucket
  # Strokes: stick and bucket, and the boom maximum, from a Georgia Tech simulator file
  # derived from the JD backhoe code (README "Sources": likely, not certain): stick
  # 27.25-44.625 in, bucket 23.375-37.125 in, boom max 44.625 in.  Boom minimum and the
  # swing cylinders: estimates, built with the same dead length (closed length - stroke
  # = {DEAD_LENGTH:.4f} in) as the stick and bucket cylinders.
  min_length: {vec(c.min_length)}  # in: {', '.join(f'{x:.4f}' for x in mins_in)}
  max_length: {vec(c.max_length)}  # in: {', '.join(f'{x:.4f}' for x in maxs_in)}
  # Bore and rod: not published; estimates typical of compact tractor backhoes of this
  # size (swing 2.0/1.125 in, boom 2.75/1.5 in, stick and bucket 2.5/1.25 in).
  bore: {vec(np.array([2.0, 2.0, 2.75, 2.5, 2.5]) * IN)}
  rod: {vec(np.array([1.125, 1.125, 1.5, 1.25, 1.25]) * IN)}
  relief_pressure: {num(2500 * PSI)}  # Pa: 2500 psi relief valve setting, dealer spec
{tolerance}# Joint limits: what the strokes allow (computed from the fitted linkage), rad, in the
# report's convention (theta_3 in (pi, 2 pi), theta_4 in (pi, 3 pi)).
# deg: {limits_deg}
joint_limits:
  min: {vec(lo)}
  max: {vec(hi)}
# Mass properties: the report's appendix (Pro/ENGINEER), lb -> kg (x 0.45359237) and
# lb in^2 -> kg m^2 (x 2.9263965e-4), inch -> m.  Assumption about the CAD frame
# (ASM_DEF_CSYS), which the report does not describe: for the swing, boom and stick
# it is the DH frame of the link (origin at the link's distal joint O1, O2, O3; x along
# the link; z along the joint axis) -- their COMs then lie inside the links (negative
# x, between the joints).  For the bucket a COM at x = +7.79 in can only lie inside the
# bucket if the CAD origin is the bucket pivot O3 with x toward the tip, so the COM is
# moved by -a4 along x4 into DH frame 4 (origin at the tip).  Inertia axes are taken
# parallel to the DH axes.  These four parts weigh {weight_lb:.1f} lb of the published
# 1013 lb backhoe (the frame, stabilisers and seat are not in the model).
links:
{links_yaml(links)}"""


if __name__ == '__main__':
    main()
