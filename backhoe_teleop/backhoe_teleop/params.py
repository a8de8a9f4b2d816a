"""
The teleop's parameters: read from a file, checked, and checked again on a change.

ROS-free.  The file's keys and units are in params/touch_jd47.yaml.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from backhoe_kinematics.grade import MAX_SLOPE
from backhoe_kinematics.parameters import ParameterError, ParameterReader, read_parameter_file
import numpy as np

from .levers import load_lever_pattern
from .mapping import AXES

# The stylus drives (Teleop.step); hybrid: position in the arm's plane, rate in swing.
STYLUS_MODES = ('position', 'rate', 'hybrid')
MODES = (*STYLUS_MODES, 'levers')  # levers: a gamepad drives (Teleop.step_levers)
RATE_SCALING = ('together', 'each')  # all cylinders' rates scaled as one, or each on its own


@dataclass(frozen=True)
class TeleopParams:
    """The teleop's parameters, SI units, as a parameter file gives them (touch_jd47.yaml)."""

    geometry: str
    workspace: np.ndarray  # m
    max_force: float  # N
    device_axes: np.ndarray  # (3, 3): rows, the device frame's x, y, z in the driver's axes
    centre: np.ndarray  # machine target at the device origin (swing, height, reach, phi)
    scale: np.ndarray  # machine units per device unit, same order
    mode: str  # position | rate | hybrid | levers
    rate_dead_band: float  # m (rate mode, and hybrid's swing)
    rate_gain: float  # (machine unit/s) per m (rate mode, and hybrid's swing)
    stroke_margin: np.ndarray  # m per cylinder
    speed_limit: np.ndarray  # m/s per cylinder
    acceleration_limit: np.ndarray  # m/s^2 per cylinder
    pump_flow: float  # m^3/s the machine's pump gives all cylinders together
    rate_scaling: str  # together | each
    leash: float  # m: the target's tip leads the measured tip by at most this
    leash_memory: float  # link round trips of the stylus' path the leashed target follows
    prediction_horizon: float  # s: a reading this old at most is predicted to now
    digging_scale: float  # N at the stylus per N at the tip, for small forces
    soil_dead_band: float  # N at the tip: less is not rendered (the statics' error in the air)
    full_scale: float  # N at the tip rendered as dig_max (the compressive map)
    dig_max: float  # N at the stylus for a soil force of full_scale
    observer_gain: float  # 1/s: the momentum observer's bandwidth (0: the statics alone)
    tracking_stiffness: float  # N/m at the stylus per m of tip lag, in device space
    max_passivity_damping: float  # N s/m: the passivity controller's largest damping
    wall_stiffness: float  # N/m
    wall_damping: float  # N s/m
    pose_timeout: float  # s
    state_timeout: float  # s: older, hold
    state_lost_timeout: float  # s: older, stop commanding until the deadman's next press
    max_pose_step: float  # m between two poses, more is a glitch: hold
    lever_pattern: str  # levers mode: iso | sae | a pattern file's path (levers.py)
    lever_rate: np.ndarray  # at full stick: swing rad/s, boom, stick, bucket m/s
    lever_dead_band: float  # share of a stick's travel about its centre that asks nothing
    lever_lead: float  # s: a function's target leads the machine by at most its full rate's
    joy_timeout: float  # s: an older Joy holds the machine
    grade_enabled: bool = False  # a design grade the tip's target never goes below
    grade_height: float = 0.0  # m: its height at the swing axis (base frame)
    grade_slope: float = 0.0  # rad: its rise along the reach


@dataclass(frozen=True)
class Key:
    """
    One key of the teleop file: the TeleopParams field it fills, how it is read, its rule.

    kind: 'text', 'flag', 'num', 'vec<n>' (n numbers), 'axes' (device.axes: x, y, z rows)
    or 'per_axis' (one number for each of AXES); sign: 'positive' or 'nonnegative'; span:
    (low, high) it must lie in, also the ROS parameter's range where it is one; choices:
    the texts it may be.  optional: the key's section may be absent (the field's default).
    """

    field: str
    key: str
    kind: str
    unit: str
    description: str
    sign: str = ''
    span: tuple | None = None
    choices: tuple | None = None
    optional: bool = False


P, N = 'positive', 'nonnegative'
KEYS = (
    Key('geometry', 'geometry', 'text', '', 'the machine the mapping is for'),
    Key('workspace', 'device.workspace', 'vec3', 'm', "the device's x, y, z extents", P),
    Key('max_force', 'device.max_force', 'num', 'N', "the device's peak force: every wrench "
        'is saturated to it', P),
    Key('device_axes', 'device.axes', 'axes', '', "the device frame in the driver's axes "
        '(each row one device axis; a rotation)'),
    Key('centre', 'mapping.centre', 'per_axis', 'rad, m, m, rad', 'the machine target at the '
        f'device origin, axes {list(AXES)}'),
    Key('scale', 'mapping.scale', 'per_axis', 'rad/m, m/m, m/m, rad/rad',
        f'machine units per device unit, axes {list(AXES)} (none 0)'),
    Key('mode', 'mapping.mode', 'text', '', 'the mapping mode', choices=MODES),
    Key('rate_dead_band', 'mapping.rate_dead_band', 'num', 'm', 'rate mode (and the hybrid '
        "mode's swing): the stylus' offset that asks nothing", N),
    Key('rate_gain', 'mapping.rate_gain', 'num', '(machine unit/s)/m', 'rate mode: the rate '
        'per m beyond the dead band', P),
    Key('stroke_margin', 'setpoints.stroke_margin', 'vec5', 'm', 'kept inside each stroke '
        'end', N),
    Key('speed_limit', 'setpoints.speed_limit', 'vec5', 'm/s', 'setpoint speed limit per '
        'cylinder', P),
    Key('acceleration_limit', 'setpoints.acceleration_limit', 'vec5', 'm/s^2',
        'setpoint acceleration limit per cylinder', P),
    Key('pump_flow', 'setpoints.pump_flow', 'num', 'm^3/s', "the pump's flow, shared by the "
        'cylinders', P),
    Key('rate_scaling', 'setpoints.rate_scaling', 'text', '', 'the rates scaled together, or '
        'each cylinder saturating on its own', choices=RATE_SCALING),
    Key('leash', 'setpoints.leash', 'num', 'm', "the target's tip leads the measured tip by "
        'at most this', P),
    Key('leash_memory', 'setpoints.leash_memory', 'num', '', 'the leashed target follows '
        "the stylus' path over this many of the link's round trips (twice the readings' "
        'lateness); 0: toward the stylus', N),
    Key('prediction_horizon', 'setpoints.prediction_horizon', 'num', 's', 'a reading this '
        'old at most is predicted to now', N),
    Key('digging_scale', 'force.digging_scale', 'num', 'N/N', 'force at the stylus per force '
        'at the bucket tip, for small forces', span=(0.0, 1.0)),
    Key('soil_dead_band', 'force.soil_dead_band', 'num', 'N', 'a soil force below this is '
        "not rendered (the statics' error in the air)", N),
    Key('full_scale', 'force.full_scale', 'num', 'N', 'the soil force rendered as dig_max', P),
    Key('dig_max', 'force.dig_max', 'num', 'N', 'the force at the stylus for full_scale', P),
    Key('observer_gain', 'force.observer_gain', 'num', '1/s', "the momentum observer's "
        'bandwidth (0: the statics alone)', N),
    Key('tracking_stiffness', 'force.tracking_stiffness', 'num', 'N/m', 'the pull toward '
        'the machine per m of its lag, device space', N),
    Key('max_passivity_damping', 'force.max_passivity_damping', 'num', 'N s/m',
        "the passivity controller's largest damping", N),
    Key('wall_stiffness', 'force.wall_stiffness', 'num', 'N/m', 'stiffness of the '
        'workspace walls at the stylus', span=(0.0, 5000.0)),
    Key('wall_damping', 'force.wall_damping', 'num', 'N s/m', 'damping of the workspace '
        'walls at the stylus', span=(0.0, 100.0)),
    Key('pose_timeout', 'safety.pose_timeout', 'num', 's', 'an older device pose holds the '
        'machine', P),
    Key('state_timeout', 'safety.state_timeout', 'num', 's', 'an older cylinder state holds '
        'the machine', P),
    Key('state_lost_timeout', 'safety.state_lost_timeout', 'num', 's', 'none for this long: '
        "no commands until the deadman's next press", P),
    Key('max_pose_step', 'safety.max_pose_step', 'num', 'm', 'a longer step between two '
        'poses is a glitch: hold', P),
    Key('lever_pattern', 'levers.pattern', 'text', '', "levers mode: the gamepad's pattern, "
        'iso, sae or a .yaml path'),
    Key('lever_rate', 'levers.rate', 'vec4', 'rad/s, m/s, m/s, m/s', 'at full stick: the '
        'swing, the boom, stick and bucket cylinders', P),
    Key('lever_dead_band', 'levers.dead_band', 'num', '', "the share of a stick's travel "
        'about its centre that asks nothing', N),
    Key('lever_lead', 'levers.lead', 'num', 's', "a function's target leads the machine by "
        'at most this of its full rate', P),
    Key('joy_timeout', 'levers.joy_timeout', 'num', 's', 'an older Joy holds the machine', P),
    Key('grade_enabled', 'grade.enabled', 'flag', '', 'hold the tip above the design grade '
        '(grade control)', optional=True),
    Key('grade_height', 'grade.height', 'num', 'm', "the design grade's height at the swing "
        'axis, base frame', span=(-5.0, 5.0), optional=True),
    Key('grade_slope', 'grade.slope', 'num', 'rad', "the design grade's rise along the reach",
        span=(-MAX_SLOPE, MAX_SLOPE), optional=True),
)
KEY = {k.field: k for k in KEYS}


def load_teleop_params(name_or_path: str | Path = 'touch_jd47') -> TeleopParams:
    """Read a teleop parameter file; ParameterError naming the file and key if bad."""
    r = read_parameter_file(name_or_path, 'backhoe_teleop')
    return teleop_params_from_reader(r)


def _read(r: ParameterReader, k: Key):
    """Return one key's value from a file's reader (its rule is check_teleop_params')."""
    if k.kind == 'text':
        return r.text(k.key, k.choices)
    if k.kind == 'flag':
        return r.flag(k.key)
    if k.kind == 'num':
        return r.num(k.key)
    if k.kind == 'axes':
        return np.array([r.vec(f'{k.key}.{a}', 3) for a in 'xyz'])
    if k.kind == 'per_axis':
        return np.array([r.num(f'{k.key}.{a}') for a in AXES])
    return r.vec(k.key, int(k.kind[3:]))


def teleop_params_from_reader(r: ParameterReader) -> TeleopParams:
    """Build and check TeleopParams from a parameter file's reader (every key of KEYS)."""
    p = TeleopParams(**{k.field: _read(r, k) for k in KEYS
                        if not (k.optional and k.key.split('.')[0] not in r.raw)})
    problem = check_teleop_params(p)
    if problem is not None:
        raise r.error(problem[0], problem[1])
    return p


def _key_problem(k: Key, value):
    """Return why a value breaks its key's rule (a file's, or a change while running), or None."""
    if k.choices is not None:
        return None if value in k.choices else f'{value!r} must be one of {list(k.choices)}'
    if k.kind in ('text', 'flag', 'axes'):
        return None
    v = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(v)):
        return f'{v.tolist()} must be finite'
    if k.sign == P and np.any(v <= 0.0):
        return f'{v.tolist()} must be > 0.0'
    if k.sign == N and np.any(v < 0.0):
        return f'{v.tolist()} must be >= 0.0'
    if k.span is not None and np.any((v < k.span[0]) | (v > k.span[1])):
        return f'{v.tolist()} must be within {k.span[0]:g} .. {k.span[1]:g}'
    return None


def check_teleop_params(p: TeleopParams):
    """
    Return (file key, reason) of the first thing wrong with p, or None.

    The rules a file and a change at run time both pass: each key's (KEYS: finite
    numbers, their signs and spans, the choices of a text), a rotation for the device's
    axes, no zero scale (the mapping is inverted), and those between keys.
    """
    for k in KEYS:
        problem = _key_problem(k, getattr(p, k.field))
        if problem is not None:
            return k.key, problem
    R = np.asarray(p.device_axes, dtype=float)
    if (R.shape != (3, 3) or not np.all(np.isfinite(R))
            or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0):
        return 'device.axes', f'{R.tolist()} must be a rotation (orthonormal, right-handed)'
    if np.any(p.scale == 0):
        return 'mapping.scale', f'{p.scale.tolist()} must be finite and non-zero'
    if not p.soil_dead_band < p.full_scale:
        return 'force.soil_dead_band', f'{p.soil_dead_band} must be below force.full_scale'
    if not p.lever_dead_band < 1.0:
        return 'levers.dead_band', f'{p.lever_dead_band} must be below 1 (the whole stick)'
    try:
        load_lever_pattern(p.lever_pattern)
    except ParameterError as exc:
        return 'levers.pattern', str(exc)
    if not p.dig_max <= p.max_force:
        return 'force.dig_max', f'{p.dig_max} must not exceed device.max_force ({p.max_force})'
    if not isinstance(p.grade_enabled, bool):
        return 'grade.enabled', f'{p.grade_enabled!r} must be true or false'
    if not p.state_lost_timeout > p.state_timeout:
        return 'safety.state_lost_timeout', (f'{p.state_lost_timeout} must exceed '
                                             f'safety.state_timeout ({p.state_timeout})')
    return None
