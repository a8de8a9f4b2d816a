#!/usr/bin/env python3
"""
Write params/bobcat435.yaml from the Bobcat 435's public parameter file.

Source: the Georgia Tech excavator-simulator parameter file (README "Sources"), in
inches, with the same r_xy naming as the report.  Its
figures are drawn mirrored to the DH frames (x toward the previous joint), so its
angles turn into the report's as follows, checked by the joint limits it states:

* boom: its theta_2 = -pi + t01A + theta_A1B - tB12.  In the report's form
  theta_2 = pi - theta_01A - sense * theta_A1B - theta_B12 that is theta_01A = 2 pi - t01A,
  theta_B12 = tB12 and sense = -1: this boom cylinder lies below the boom and raises it.
* stick: the report's eq. 6 with theta_12C = t12C, theta_D23 = tD23.
* bucket: F at (r3I, rFI) from O3 in its mirrored stick frame, E at angle alfa from F;
  so r_3F = |(r3I, rFI)|, theta_23F = atan2(rFI, r3I), theta_DFE = alfa - theta_23F,
  theta_G34 = tG34.

The machine swings with a hydraulic motor: its swing entries borrow the JD 47's two
swing cylinders (layout, strokes, bores).  No mass properties are published: they are
the JD 47's, scaled per link by the ratio of link lengths s (mass s^3, COM s,
inertia s^5) -- ESTIMATES.  Run after fit_jd47.py.
"""
from __future__ import annotations

import math
from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from backhoe_kinematics.loader import geometry_from_dict, load_geometry  # noqa: E402, I100
from paramfile import (DEG, IN, links_yaml, num, SENSOR_OVERRANGE_YAML, vec,  # noqa: E402, I100
                       write)

# The Georgia Tech file, Bobcat 435 table (inches, degrees where stated).
a1, a2, a3, a4, d1 = 31.5423, 104.0, 54.0, 34.6133, -1.68
r1A, r1B, r1C, r2B, r2C, r2D = 14.8486, 54.4949, 69.6644, 54.4949, 53.1519, 14.8011
r3D, r3F, r3G, rEF, rFH, rGH, r4G = 66.3633, 7.7154, 8.65592, 40.8296, 10.9881, 12.3942, 35.9042
alfa = 16.6878 * DEG
ro1, roA, t01o = 6.76942, 15.6884, 0.57
rFI = 0.576462  # r3I = r3F
CYL = {'boom': (40.5807, 67.3780, 3.75, 2.0), 'stick': (39.8290, 65.8375, 3.25, 2.0),
       'bucket': (30.2084, 49.9174, 3.0, 1.75)}
LIMITS_DEG = {'theta_2': (-63.0, 66.0), 'theta_3': (-145.0, -22.0), 'theta_4': (-154.0, 33.0)}


def cos_law(p, q, opposite):
    """Angle between sides p and q opposite the side ``opposite``."""
    return math.acos((p * p + q * q - opposite * opposite) / (2 * p * q))


def main():
    jd = load_geometry('jd47')
    t01A = t01o + cos_law(ro1, r1A, roA)
    tB12 = cos_law(r1B, a2, r2B)
    t12C = cos_law(a2, r2C, r1C)
    tD23 = cos_law(r2D, a3, r3D)
    tG34 = cos_law(r3G, a4, r4G)
    th23F = math.atan2(rFI, r3F)
    # Joint limits: theta_3, theta_4 from the previous link's x axis in that file;
    # the report's convention adds 2 pi (theta_3 in (pi, 2 pi), theta_4 in (pi, 3 pi)).
    turn = [0.0, 0.0, 2 * math.pi, 2 * math.pi]
    jlo = [jd.joint_limits_min[0]] + [LIMITS_DEG[k][0] * DEG + turn[i]
                                      for i, k in enumerate(('theta_2', 'theta_3', 'theta_4'), 1)]
    jhi = [jd.joint_limits_max[0]] + [LIMITS_DEG[k][1] * DEG + turn[i]
                                      for i, k in enumerate(('theta_2', 'theta_3', 'theta_4'), 1)]
    scales = [a1 / (jd.dh.a[0] / IN), a2 / (jd.dh.a[1] / IN), a3 / (jd.dh.a[2] / IN),
              a4 / (jd.dh.a[3] / IN)]
    links = []
    for i, (lk, s) in enumerate(zip(jd.links, scales)):
        links.append({'name': lk.name, 'mass': lk.mass * s**3, 'com': lk.com * s,
                      'inertia': lk.inertia * s**5, 'frame': i + 1,
                      'note': f'ESTIMATE: JD 47 {lk.name} scaled by s = {s:.4f} (a_i ratio)'})
    c = jd.cylinders
    # The long comments of the file, built here to keep the template's lines short.
    note = {
        't01A': ('2 pi - t01A; t01A = t01o + acos((ro1^2 + r1A^2 - roA^2)/(2 ro1 r1A)) = '
                 f'{math.degrees(t01A):.4f} deg (t01o {t01o} rad, ro1 {ro1}, roA {roA} in)'),
        'tB12': f'tB12 = {math.degrees(tB12):.4f} deg by the cosine law (r1B, a2, r2B = {r2B} in)',
        't12C': f't12C = {math.degrees(t12C):.4f} deg by the cosine law (a2, r2C, r1C = {r1C} in)',
        'tD23': f'tD23 = {math.degrees(tD23):.4f} deg by the cosine law (r2D, a3, r3D = {r3D} in)',
        'tG34': f'tG34 = {math.degrees(tG34):.4f} deg by the cosine law (r3G, a4, r4G = {r4G} in)',
        'limits': (f"theta_2 {LIMITS_DEG['theta_2']}, theta_3 {LIMITS_DEG['theta_3']},"),
    }
    arm = ('boom', 'stick', 'bucket')
    cyl = {}
    for j, key in enumerate(('min_length', 'max_length', 'bore', 'rod')):
        values = [getattr(c, key)[0], getattr(c, key)[1]] + [CYL[k][j] * IN for k in arm]
        inches = ', '.join(str(CYL[k][j]) for k in arm)
        what = 'boom/stick/bucket in' if j == 0 else 'in'
        cyl[key] = f'{vec(values)}  # {what}: {inches}'
    text = f"""\
# Bobcat 435 compact excavator.  SI units; every number converted here, once, from
# the inch values of the Georgia Tech excavator-simulator parameter file (quoted in
# README "Sources"), given beside it.  Written by
# backhoe_kinematics/scripts/make_bobcat435.py, which explains the angle conversions.
# This machine swings with a hydraulic motor: the swing entries (linkage.swing and the
# first two cylinders) BORROW the JD 47's swing-cylinder layout so that the same code
# runs; they are not the Bobcat's.
name: bobcat435
gravity: 9.80665  # m/s^2, standard gravity; along -z0
dh:
  a: {vec(np.array([a1, a2, a3, a4]) * IN)}  # in: {a1}, {a2}, {a3}, {a4}
  alpha: {vec([math.pi / 2, 0, 0, 0])}
  d: {vec([d1 * IN, 0, 0, 0])}  # d1 = {d1} in (DH joint offset of that file)
linkage:
  swing:  # BORROWED from jd47.yaml (this machine has a swing motor)
    r_0M: {num(jd.linkage.r_0M)}
    r_JM: {num(jd.linkage.r_JM)}
    r_QK: {num(jd.linkage.r_QK)}
    p_1K_z: {num(jd.linkage.p_1K_z)}
  boom:
    r_1A: {num(r1A * IN)}  # r1A = {r1A} in
    theta_01A: {num(2 * math.pi - t01A)}  # {note['t01A']}
    r_1B: {num(r1B * IN)}  # r1B = {r1B} in
    theta_B12: {num(tB12)}  # {note['tB12']}
    sense: -1  # boom cylinder below the boom: extending it raises the boom
  stick:
    r_2C: {num(r2C * IN)}  # r2C = {r2C} in
    theta_12C: {num(t12C)}  # {note['t12C']}
    r_2D: {num(r2D * IN)}  # r2D = {r2D} in
    theta_D23: {num(tD23)}  # {note['tD23']}
    sense: 1
  bucket:
    r_3F: {num(math.hypot(r3F, rFI) * IN)}  # |(r3I, rFI)| = |({r3F}, {rFI})| in
    theta_23F: {num(th23F)}  # atan2(rFI, r3I) = {math.degrees(th23F):.4f} deg
    r_EF: {num(rEF * IN)}  # rEF = {rEF} in
    theta_DFE: {num(alfa - th23F)}  # alfa - theta_23F, alfa = {math.degrees(alfa):.4f} deg
    r_FH: {num(rFH * IN)}  # rFH = {rFH} in
    r_GH: {num(rGH * IN)}  # rGH = {rGH} in
    r_3G: {num(r3G * IN)}  # r3G = {r3G} in
    theta_G34: {num(tG34)}  # {note['tG34']}
cylinders:  # swing 1, swing 2 (BORROWED from jd47), boom, stick, bucket
  min_length: {cyl['min_length']}
  max_length: {cyl['max_length']}
  bore: {cyl['bore']}
  rod: {cyl['rod']}
  relief_pressure: {num(193e5)}  # Pa: 193 bar, that simulator's startup file
{SENSOR_OVERRANGE_YAML}# Joint limits of that file (deg): {note['limits']}
# theta_4 {LIMITS_DEG['theta_4']}, measured from the previous link's x axis; the report's
# convention adds 2 pi to theta_3 and theta_4.  Swing: the JD 47's arc (borrowed).
joint_limits:
  min: {vec(jlo)}
  max: {vec(jhi)}
links:
{links_yaml(links)}"""
    path = write('bobcat435', text)
    import yaml

    geom = geometry_from_dict(yaml.safe_load(path.read_text()), source=str(path))
    lo, hi = geom.joint_range
    print(f'wrote {path}')
    print('stroke joint range (deg):', np.round(np.degrees(lo), 3), np.round(np.degrees(hi), 3))
    print("file's joint limits (deg):", np.round(np.degrees(jlo), 3), np.round(np.degrees(jhi), 3))


if __name__ == '__main__':
    main()
