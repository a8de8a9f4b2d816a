"""
The teleop's parameters: read from a file, checked, and checked again on a change.

ROS-free.  The file's keys and units are in params/touch_jd47.yaml.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from backhoe_kinematics.grade import DesignGrade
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


def load_teleop_params(name_or_path: str | Path = 'touch_jd47') -> TeleopParams:
    """Read a teleop parameter file; ParameterError naming the file and key if bad."""
    r = read_parameter_file(name_or_path, 'backhoe_teleop')
    return teleop_params_from_reader(r)


def teleop_params_from_reader(r: ParameterReader) -> TeleopParams:
    """Build and check TeleopParams from a parameter file's reader."""
    pos = {'positive': True}
    p = TeleopParams(
        geometry=r.text('geometry'),
        workspace=r.vec('device.workspace', 3, **pos),
        max_force=r.num('device.max_force', **pos),
        device_axes=np.array([r.vec(f'device.axes.{a}', 3) for a in 'xyz']),
        centre=np.array([r.num(f'mapping.centre.{a}') for a in AXES]),
        scale=np.array([r.num(f'mapping.scale.{a}') for a in AXES]),
        mode=r.text('mapping.mode', MODES),
        rate_dead_band=r.num('mapping.rate_dead_band', nonnegative=True),
        rate_gain=r.num('mapping.rate_gain', **pos),
        stroke_margin=r.vec('setpoints.stroke_margin', 5, nonnegative=True),
        speed_limit=r.vec('setpoints.speed_limit', 5, **pos),
        acceleration_limit=r.vec('setpoints.acceleration_limit', 5, **pos),
        pump_flow=r.num('setpoints.pump_flow', **pos),
        rate_scaling=r.text('setpoints.rate_scaling', RATE_SCALING),
        leash=r.num('setpoints.leash', **pos),
        prediction_horizon=r.num('setpoints.prediction_horizon', nonnegative=True),
        digging_scale=r.num('force.digging_scale', nonnegative=True),
        soil_dead_band=r.num('force.soil_dead_band', nonnegative=True),
        full_scale=r.num('force.full_scale', **pos),
        dig_max=r.num('force.dig_max', **pos),
        observer_gain=r.num('force.observer_gain', nonnegative=True),
        tracking_stiffness=r.num('force.tracking_stiffness', nonnegative=True),
        max_passivity_damping=r.num('force.max_passivity_damping', nonnegative=True),
        wall_stiffness=r.num('force.wall_stiffness', nonnegative=True),
        wall_damping=r.num('force.wall_damping', nonnegative=True),
        pose_timeout=r.num('safety.pose_timeout', **pos),
        state_timeout=r.num('safety.state_timeout', **pos),
        state_lost_timeout=r.num('safety.state_lost_timeout', **pos),
        max_pose_step=r.num('safety.max_pose_step', **pos),
        lever_pattern=r.text('levers.pattern'),
        lever_rate=r.vec('levers.rate', 4, **pos),
        lever_dead_band=r.num('levers.dead_band', nonnegative=True),
        lever_lead=r.num('levers.lead', **pos),
        joy_timeout=r.num('levers.joy_timeout', **pos),
        **({'grade_enabled': r.flag('grade.enabled'), 'grade_height': r.num('grade.height'),
            'grade_slope': r.num('grade.slope')} if 'grade' in r.raw else {}),
    )
    problem = check_teleop_params(p)
    if problem is not None:
        raise r.error(problem[0], problem[1])
    return p


def check_teleop_params(p: TeleopParams):
    """
    Return (file key, reason) of the first thing wrong with p, or None.

    The rules a file and a change at run time both pass: finite numbers, the signs the
    loader asks for, a known mode, no zero scale (the mapping is inverted).
    """
    if p.mode not in MODES:
        return 'mapping.mode', f'{p.mode!r} must be one of {list(MODES)}'
    if p.rate_scaling not in RATE_SCALING:
        return 'setpoints.rate_scaling', f'{p.rate_scaling!r} must be one of {list(RATE_SCALING)}'
    R = np.asarray(p.device_axes, dtype=float)
    if (R.shape != (3, 3) or not np.all(np.isfinite(R))
            or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0):
        return 'device.axes', f'{R.tolist()} must be a rotation (orthonormal, right-handed)'
    if not np.all(np.isfinite(p.scale)) or np.any(p.scale == 0):
        return 'mapping.scale', f'{p.scale.tolist()} must be finite and non-zero'
    checks = (('device.max_force', [p.max_force], 0.0, False),
              ('setpoints.speed_limit', p.speed_limit, 0.0, False),
              ('setpoints.acceleration_limit', p.acceleration_limit, 0.0, False),
              ('setpoints.pump_flow', [p.pump_flow], 0.0, False),
              ('setpoints.leash', [p.leash], 0.0, False),
              ('setpoints.stroke_margin', p.stroke_margin, 0.0, True),
              ('setpoints.prediction_horizon', [p.prediction_horizon], 0.0, True),
              ('mapping.rate_dead_band', [p.rate_dead_band], 0.0, True),
              ('mapping.rate_gain', [p.rate_gain], 0.0, False),
              ('force.digging_scale', [p.digging_scale], 0.0, True),
              ('force.soil_dead_band', [p.soil_dead_band], 0.0, True),
              ('force.full_scale', [p.full_scale], 0.0, False),
              ('force.dig_max', [p.dig_max], 0.0, False),
              ('force.observer_gain', [p.observer_gain], 0.0, True),
              ('force.tracking_stiffness', [p.tracking_stiffness], 0.0, True),
              ('force.max_passivity_damping', [p.max_passivity_damping], 0.0, True),
              ('force.wall_stiffness', [p.wall_stiffness], 0.0, True),
              ('force.wall_damping', [p.wall_damping], 0.0, True),
              ('safety.max_pose_step', [p.max_pose_step], 0.0, False),
              ('levers.rate', p.lever_rate, 0.0, False),
              ('levers.dead_band', [p.lever_dead_band], 0.0, True),
              ('levers.lead', [p.lever_lead], 0.0, False),
              ('levers.joy_timeout', [p.joy_timeout], 0.0, False))
    for key, values, bound, inclusive in checks:
        v = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(v)) or np.any(v < bound if inclusive else v <= bound):
            return key, f'{v.tolist()} must be {">=" if inclusive else ">"} {bound}'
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
    try:
        DesignGrade.checked(p.grade_height, p.grade_slope)
    except (TypeError, ValueError) as exc:
        return 'grade', str(exc)
    if not p.state_lost_timeout > p.state_timeout:
        return 'safety.state_lost_timeout', (f'{p.state_lost_timeout} must exceed '
                                             f'safety.state_timeout ({p.state_timeout})')
    return None
