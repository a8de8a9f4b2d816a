"""
A gamepad's sticks as the machine's valve levers (the teleop's ``levers`` mode).

ROS-free.  Each stick axis drives one function at a rate, as the machine's valve levers
do, with no coordinated motion: the swing (its two cylinders as one joint, rad/s), the
boom, the stick and the bucket (each its cylinder, m/s).  A pattern file says which Joy
axis drives which function, and which way; ISO 10968 and SAE J1177 are shipped
(``levers_iso.yaml``, ``levers_sae.yaml``).  The teleop core
(:meth:`backhoe_teleop.core.Teleop.step_levers`) turns the rates into setpoints through
the limits of every mode.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import backhoe_kinematics as bk
from backhoe_kinematics.parameters import ParameterError, read_parameter_file
import numpy as np

FUNCTIONS = ('swing', 'boom', 'stick', 'bucket')
PATTERNS = ('iso', 'sae')  # shipped as levers_<name>.yaml
CYLINDER = (2, 3, 4)  # the boom's, the stick's and the bucket's index in the five lengths


@dataclass(frozen=True)
class LeverPattern:
    """Which Joy axis drives each function (FUNCTIONS' order), and which way."""

    name: str
    axis: tuple  # Joy axis index per function
    sense: tuple  # +1: the axis' +1 moves the function its positive way, -1: the other
    deadman_button: int  # the pad's deadman button in the same layout
    source: str


def load_lever_pattern(name_or_path: str | Path) -> LeverPattern:
    """
    Read a lever pattern: ``iso``, ``sae`` or a ``.yaml`` path.

    ParameterError naming the file and key when it is unknown or bad, or when two
    functions share an axis.
    """
    name = str(name_or_path)
    if name in PATTERNS:
        name = f'levers_{name}'
    elif Path(name).suffix not in ('.yaml', '.yml'):
        raise ParameterError(name, f'unknown lever pattern: not one of {list(PATTERNS)} and '
                             'not a .yaml path')
    r = read_parameter_file(name, 'backhoe_teleop')
    axis = tuple(r.index(f'levers.{f}.axis') for f in FUNCTIONS)
    if len(set(axis)) < len(axis):
        raise r.error('levers', f'two functions on one axis: {dict(zip(FUNCTIONS, axis))}')
    sense = tuple(r.sense(f'levers.{f}.sense') for f in FUNCTIONS)
    return LeverPattern(r.text('name'), axis, sense, r.index('deadman_button'), r.source)


def cylinder_senses(geom) -> tuple:
    """
    Return +1 or -1 per cylinder function (boom, stick, bucket): its cylinder's way.

    The way the cylinder runs to move its function the positive way (boom up: the tip
    rises; stick out: the reach grows; bucket curl: phi of eq. 16 falls), at the middle
    of the joint ranges.  From the linkage (eqs. 1-16), so a machine whose cylinders
    are mounted the other way round needs no other pattern file.
    """
    lo, hi = geom.joint_range
    theta = 0.5 * (np.asarray(lo) + np.asarray(hi))
    theta[0] = 0.0
    y = bk.joints_to_cylinders(geom, theta)
    tip, phi = bk.forward_kinematics(geom, theta)
    senses = []
    for i, measure in zip(CYLINDER, (lambda p, a: p[2], lambda p, a: math.hypot(p[0], p[1]),
                                     lambda p, a: -a)):
        y1 = y.copy()
        y1[i] += 1e-3
        p1, phi1 = bk.forward_kinematics(geom, bk.cylinders_to_joints(geom, y1))
        senses.append(1 if measure(p1, phi1) > measure(tip, phi) else -1)
    return tuple(senses)


def lever_rates(pattern: LeverPattern, full, dead_band: float, axes):
    """
    Return the functions' rates from a Joy's axes, or why they cannot be read (str).

    full: each function's rate at full stick (swing rad/s, the others m/s); the rate is
    signed its positive way (FUNCTIONS, :func:`cylinder_senses`).  Within dead_band of
    the centre a stick asks nothing; past it the rate grows linearly to full at the
    stick's end (|axis| 1; more is taken as 1).
    """
    rates = []
    for a, sense, rate in zip(pattern.axis, pattern.sense, full):
        if a >= len(axes):
            return f'the Joy has {len(axes)} axes, no axis {a}'
        x = float(axes[a])
        if not math.isfinite(x):
            return f'Joy axis {a} is {x}'
        m = min(abs(x), 1.0)
        share = 0.0 if m <= dead_band else (m - dead_band) / (1.0 - dead_band)
        rates.append(math.copysign(share, x) * sense * rate)
    return rates
