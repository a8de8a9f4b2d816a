"""
Haptic pose -> bucket target -> reverse kinematics -> cylinder setpoints, and force.

ROS-free; the teleop node is a thin layer over :class:`Teleop`.  Machine target: (swing
theta_1 rad, tip height z0 m, reach from the swing axis m, bucket angle phi rad of eq.
16).  Device: the stylus position (m, the driver's frame: x right, y up, z toward the
operator) and its pitch (rad).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import backhoe_kinematics as bk
from backhoe_kinematics.grade import DesignGrade
from backhoe_kinematics.parameters import ParameterError, ParameterReader, read_parameter_file
from backhoe_kinematics.rigid_body import BackhoeModel
from backhoe_kinematics.sensing import arm_state, SensorError, tip_velocity_and_force
import numpy as np

from .levers import CYLINDER, cylinder_senses, lever_rates, load_lever_pattern

AXES = ('swing', 'height', 'reach', 'bucket_angle')
# Device axes (x right, y up, z toward the operator, pitch) -> machine axes (swing,
# height, reach, bucket angle): reach grows as the stylus is pushed away, -z.  The one
# place the device's z is flipped; forces come back through the same signs.
AXIS_SIGN = (1.0, 1.0, -1.0, 1.0)
# The stylus drives (Teleop.step); hybrid: position in the arm's plane, rate in swing.
STYLUS_MODES = ('position', 'rate', 'hybrid')
MODES = (*STYLUS_MODES, 'levers')  # levers: a gamepad drives (Teleop.step_levers)
RATE_SCALING = ('together', 'each')  # all cylinders' rates scaled as one, or each on its own
# Levers mode: a lever that lowers the tip onto a grade stops its target as if the
# setpoints braked at this share of their acceleration limits, so that they slow down
# over the last centimetres: an arm running down lags its setpoints, and runs on past
# setpoints that stop at the full limits by more than the centimetre of over-dig allowed
# (estimate, from full stick of boom down in lockstep: test_teleop_levers).
GRADE_BRAKE = 0.25
# 1/s: the integral part of the grade's lift (Teleop._grade_lift): a machine held below a
# target on the grade (a bucket curling in the soil ahead of the boom) has its target
# raised by this much per second per metre it is below (estimate: in lockstep over the
# report's cycle with a grade in the drag, more made the over-dig worse, not better).
GRADE_GAIN = 10.0


@dataclass(frozen=True)
class TeleopParams:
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


def to_device(R, v) -> list:
    """
    Return a vector (3,) of the driver's axes in the device frame: R v.

    R: TeleopParams.device_axes as nested lists (its rows, the device's axes in the
    driver's).  Plain floats: this runs once a pose (1 kHz).
    """
    return [row[0] * v[0] + row[1] * v[1] + row[2] * v[2] for row in R]


def to_driver(R, v) -> list:
    """Return a vector (3,) of the device frame in the driver's axes: R^T v."""
    return [R[0][j] * v[0] + R[1][j] * v[1] + R[2][j] * v[2] for j in range(3)]


def stylus_pitch(R, quaternion) -> float:
    """
    Return the stylus' rotation about the device x axis (rad).

    From its orientation (quaternion x, y, z, w) in the driver's axes: the roll of
    R R_q R^T, the orientation in the device frame.
    """
    x, y, z, w = quaternion
    Rq = ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
          (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
          (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))
    r2 = to_driver(Rq, R[2])  # row 2 of R R_q
    return math.atan2(sum(a * b for a, b in zip(r2, R[1])), sum(a * b for a, b in zip(r2, R[2])))


def stylus_orientation(R, pitch: float) -> tuple:
    """Return the quaternion (x, y, z, w), driver's axes, of a stylus pitched about device x."""
    s = math.sin(pitch / 2.0)
    return R[0][0] * s, R[0][1] * s, R[0][2] * s, math.cos(pitch / 2.0)


def device_to_machine(params: TeleopParams, pos, pitch) -> np.ndarray:
    """Device (x, y, z, pitch) -> machine axes (swing, height, reach, phi) displacement."""
    device = np.array([pos[0], pos[1], pos[2], pitch], dtype=float)
    return params.scale * np.array(AXIS_SIGN) * device


def machine_to_device(params: TeleopParams, delta) -> tuple:
    """Inverse of device_to_machine: (position (3,), pitch)."""
    d = np.asarray(delta, dtype=float) / params.scale * np.array(AXIS_SIGN)
    return d[..., :3], d[..., 3] if d.ndim > 1 else float(d[3])


def cycle_in_device_space(params, cycle, t):
    """
    Return device positions (…, 3) and pitches (…) that make the teleop follow the cycle.

    When it anchors on the cycle's first waypoint.
    """
    target = pose_to_target(*cycle.sample(t)[:2])
    start = pose_to_target(*cycle.sample(0.0)[:2])
    start_dev, start_pitch = machine_to_device(params, start - params.centre)
    pos, pitch = machine_to_device(params, target - start)
    return pos + start_dev, pitch + start_pitch


def compression_force(params: TeleopParams) -> float:
    """
    F_c (N) of the compressive map, or inf when the linear map already fits.

    The map f(F) = digging_scale F_c ln(1 + F / F_c) (F past the dead band) has slope
    digging_scale at small forces and reaches dig_max at full_scale; F_c solves f = dig_max
    (bisection on ln F_c: f grows with F_c toward the linear digging_scale F).
    """
    s, F, f = params.digging_scale, params.full_scale - params.soil_dead_band, params.dig_max
    if s * F <= f:
        return math.inf
    lo, hi = math.log(F) - 30.0, math.log(F) + 30.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        Fc = math.exp(mid)
        if s * Fc * math.log1p(F / Fc) < f:
            lo = mid
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))


def rendered_magnitude(params: TeleopParams, F: float, Fc: float) -> float:
    """
    Return |force at the stylus| (N) for a soil force of magnitude F (N): the map.

    Nothing below soil_dead_band (what the statics of the measured forces make of the
    arm's own inertia and friction in the air); past it the compressive map.
    """
    F = max(F - params.soil_dead_band, 0.0)
    if math.isinf(Fc):
        return params.digging_scale * F
    return params.digging_scale * Fc * math.log1p(F / Fc)


def reading_time(received: float, late: float, horizon: float) -> float:
    """
    Return when a reading of the machine was taken (s, in the receiver's clock).

    received: when it came; late: how late its stamp says it is (the receiver's clock
    less the stamp, s), which counts only up to horizon (prediction_horizon, over which
    the machine's pose is predicted) and never below 0.  A link's steady delay, or a
    sender whose clock is off, shifts a reading's age by at most that: what holds the
    machine is a gap in the readings (state_timeout), not their delay.
    """
    return received - min(max(late, 0.0), horizon)


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def target_to_pose(target) -> tuple:
    """(tip position (3,) m, phi) of a machine target."""
    sw, h, r, phi = target
    return np.array([r * math.cos(sw), r * math.sin(sw), h]), float(phi)


def pose_to_target(tip, phi) -> np.ndarray:
    """Return the machine targets (…, 4) of tips (…, 3) m and phis: target_to_pose's inverse."""
    p = np.asarray(tip, dtype=float)
    return np.stack([np.arctan2(p[..., 1], p[..., 0]), p[..., 2],
                     np.hypot(p[..., 0], p[..., 1]), np.asarray(phi, dtype=float)], axis=-1)


def _tip_gap(a, b) -> float:
    """Distance (m) between the tips of two machine targets."""
    return math.dist(target_to_pose(a)[0], target_to_pose(b)[0])


@dataclass
class Output:
    length: np.ndarray | None  # setpoints, m; None: nothing to send (no cylinder state ever)
    velocity: np.ndarray  # feed-forward, m/s
    wrench: np.ndarray  # force on the stylus, N, device frame
    target: np.ndarray | None  # the reachable machine target sent (None when holding)
    hold: str | None  # why the machine holds, or None
    energy: float = 0.0  # J: the passivity observer, since the last anchor
    damping: float = 0.0  # N s/m: the passivity controller's damping of this step
    soil: np.ndarray | None = None  # N at the stylus: the soil's part of the wrench, mapped


class Teleop:
    """
    The controller between the stylus and the cylinders.

    Every call of :meth:`step` gives setpoints.  Holds (the setpoints are the measured
    lengths and the force is zero) when: the estop, the deadman released, no device
    pose, an old pose, a NaN pose, a pose that jumped (more than max_pose_step), and
    after the machine's state was lost until the deadman is pressed again.  An old
    cylinder state keeps the last setpoints; none for state_lost_timeout (or none ever)
    sends none at all.  Leaving a hold re-anchors the mapping on the measured pose (a
    clutch: no jump), and the setpoints ramp from the measured lengths at the
    cylinders' speed limits.  Only a stall (an old pose, or an old cylinder state) that
    resumes with the stylus within max_pose_step of where it stopped keeps the mapping it
    had: a loaded machine's short stalls do not each shift it by the machine's lag at
    that moment, nor in rate mode the stylus' rest point by its offset.
    """

    def __init__(self, geom, params: TeleopParams):
        if params.geometry != geom.name:
            raise ParameterError(geom.source, f'the teleop parameters are for {params.geometry}, '
                                 f'not {geom.name}', 'name')
        self.geom = geom
        self.model = BackhoeModel(geom)  # G(q) of eq. 111, to take the arm's own weight off
        lo, hi = geom.joint_range
        self._joint_range = (lo.tolist(), hi.tolist())  # plain floats for the 1 kHz checks
        self._senses = cylinder_senses(geom)  # levers: the way each cylinder runs
        self._levers = None  # levers mode: the functions' targets, lengths (5,) m
        self._lift = 0.0  # m: the grade's integral lift (_grade_lift)
        self.set_params(params)
        self.anchor = None  # (device (4,), machine target (4,)) of the clutch
        self.last_y = None
        self.last_y_target = None  # the limiter's last target, for the target's rate
        self.state_lost = False  # until the deadman's next press, after losing the state
        self.last_v = np.zeros(5)
        self.last_reachable = None
        self.rate_target = None  # rate mode: the target the stylus' rate integrates
        self._stalled = None  # (anchor, last stylus position) when the pose stream stalled
        self.last_t = None
        self.last_device = None
        self._measured = (None, None)  # (key, measured()'s answer) of the last reading
        self._observer = None  # (reading time, momentum estimate p_hat, its rate) or None
        self.energy = 0.0  # J: the passivity observer (Hannaford & Ryu 2002)

    def set_params(self, params: TeleopParams) -> None:
        """
        Take new parameters, at start or while running; ValueError if they are bad.

        A new mapping, mode or margin re-anchors at the next pose (a clutch), so a
        change while driving moves nothing by itself.
        """
        problem = check_teleop_params(params)
        if problem is not None:
            raise ValueError(f'{problem[0]}: {problem[1]}')
        if params.geometry != self.geom.name:
            raise ValueError(f'geometry: {params.geometry!r} is not {self.geom.name!r}')
        old, self.p = getattr(self, 'p', None), params
        c = self.geom.cylinders
        self.y_lo = c.min_length + params.stroke_margin
        self.y_hi = c.max_length - params.stroke_margin
        self._y_range = (self.y_lo.tolist(), self.y_hi.tolist())
        self._a_limit = params.acceleration_limit.tolist()
        self._areas = (c.area_head.tolist(), c.area_rod.tolist())
        self._v_limit = params.speed_limit.tolist()
        self._Fc = compression_force(params)
        self.pattern = load_lever_pattern(params.lever_pattern)
        # The grade as plain floats for the 1 kHz path: (height m, rise per m of reach).
        self._grade = ((params.grade_height, math.tan(params.grade_slope))
                       if params.grade_enabled else None)
        self._measured = (None, None)  # the rendered force depends on the map
        self._lift = 0.0  # a new grade starts with no integral lift
        self._observer = None
        if old is not None and (old.mode != params.mode or np.any(old.scale != params.scale)
                                or np.any(old.centre != params.centre)
                                or np.any(old.stroke_margin != params.stroke_margin)
                                or old.lever_pattern != params.lever_pattern):
            self.anchor = self._stalled = None

    # -- kinematics of targets ----------------------------------------------------
    def measured_target(self, theta) -> np.ndarray:
        p, phi = bk.forward_kinematics(self.geom, theta)
        reach = p[0] * math.cos(theta[0]) + p[1] * math.sin(theta[0])
        return np.array([float(theta[0]), p[2], reach, phi])

    def setpoints_for(self, target, bucket_to_its_stop=False):
        """
        Return cylinder lengths for a target.

        None if no pose inside the strokes (less the margin) reaches it.
        bucket_to_its_stop: the bucket's angle may be past its cylinder's stroke, the
        length returned then that stroke's end (less the margin).
        """
        # The planar arm in the swing-0 plane, then the target's swing: the reverse
        # displacement analysis (eqs. 17-25) without eq. 17's folding of theta_1.  Plain
        # floats and no exceptions: this runs once a pose (1 kHz), more on the boundary.
        sw, h, r, phi = (float(v) for v in target)
        if not all(map(math.isfinite, (sw, h, r, phi))):
            return None
        theta = bk.reverse_kinematics(self.geom, (r, 0.0, h), phi, check=False)
        theta[0] = sw
        free = 1 if bucket_to_its_stop else 0  # the bucket's joint and cylinder unchecked
        # Inside the joint range the strokes allow (where the bucket's four-bar closes),
        # then inside the strokes less the margin; NaN fails both comparisons.
        joints = theta.tolist()[:4 - free]
        if not all(lo <= t <= hi for t, lo, hi in zip(joints, *self._joint_range)):
            return None
        y = bk.joints_to_cylinders(self.geom, theta, check=False)
        if not all(lo <= v <= hi for v, lo, hi in zip(y.tolist()[:5 - free], *self._y_range)):
            return None
        if free:
            if not math.isfinite(y[4]):  # the four-bar does not close
                return None
            y[4] = _clip(float(y[4]), self._y_range[0][4], self._y_range[1][4])
        return y

    def reachable(self, wanted):
        """
        Return the wanted target, or the reachable one nearest to it, and its setpoints.

        When only the bucket's angle is past its cylinder's stroke, the target with the
        bucket at that stroke's end (eqs. 7-12 from that length): a bucket curled to its
        stop carries its load through the swing, and every target on the way from the
        last reachable one asks the same curl, so a bisection toward them would hold the
        swing too.  Else the nearest on the way from the last reachable target
        (bisection).
        """
        y = self.setpoints_for(wanted)
        if y is not None or self.last_reachable is None:
            return wanted, y
        y = self.setpoints_for(wanted, bucket_to_its_stop=True)
        if y is not None:
            return self.measured_target(bk.cylinders_to_joints(self.geom, y, check=False)), y
        lo, hi = 0.0, 1.0
        base = self.last_reachable
        best = (base, self.setpoints_for(base))
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            cand = base + mid * (wanted - base)
            yc = self.setpoints_for(cand)
            if yc is None:
                hi = mid
            else:
                lo, best = mid, (cand, yc)
        return best

    # -- the loop -------------------------------------------------------------------
    def step(self, t, pose=None, pose_time=None, enable=False, estop=False,
             state=None, state_time=None) -> Output:
        """
        Return the Output of one step at t (s).

        pose: (position (3,), pitch) or None; state: (lengths (5,) m, forces (5,) N[,
        velocities (5,) m/s]) or None, a reading without velocities taken as still;
        state_time: when the reading was taken, in t's clock.  The leash, the clutch and
        the force of the machine's lag start from the machine's pose predicted from the
        reading to t (its joint velocities times its age, at most prediction_horizon, the
        pose taken on the chord to the horizon's): a reading tens of milliseconds old on a
        loaded machine would otherwise leash the target to where the machine was, and a
        swing running past its target would be caught late.
        """
        p = self.p
        age, held = self._machine_hold(t, state, state_time)
        if held is not None:
            return held
        y_meas = state[0]
        reason = self._operator_hold(enable, estop) or self._pose_problem(t, pose, pose_time)
        if reason is not None:
            if reason != 'device pose too old':
                self._stalled = None
            elif self.anchor is not None:  # the stream stalled while driving
                self._stalled = (self.anchor, self.last_device)
            return self._hold(y_meas, reason)
        try:
            st, F_dig, measured_target, target_ahead, v_tip = self._now(state, state_time, age)
        except SensorError as exc:
            return self._hold(y_meas, f'cylinder state unusable: {exc}')
        # Plain floats from here to the limiter: this runs once a pose (1 kHz).
        device = (*map(float, pose[0]), float(pose[1]))
        dt = 0.0 if self.last_t is None else max(t - self.last_t, 0.0)
        if self.anchor is None:  # leaving a hold: clutch on the measured pose
            self.anchor = (device, measured_target)
            stalled, self._stalled = self._stalled, None
            if (stalled is not None and stalled[1] is not None
                    and math.dist(stalled[1], device[:3]) <= p.max_pose_step):
                # A stalled stream resumed where it stopped: the mapping it had, and in
                # rate mode the target it had (the anchor's would pull the machine back
                # toward where the stylus was first pressed).
                self.anchor = stalled[0]
            else:
                self.last_reachable = self.rate_target = measured_target
            self.energy = 0.0
            self.last_y = self._on_stroke(y_meas)
            self.last_v = np.zeros(5)
            self._lift = 0.0
            dt = 0.0
        a_dev, a_machine = self.anchor
        below = 0.0  # m the stylus asks below the grade (machine units)
        if p.mode in ('position', 'hybrid'):  # the stylus' offset from the anchor, mapped
            d = [s * (x - x0) for s, x, x0 in zip(AXIS_SIGN, device, a_dev)]
            wanted = a_machine + p.scale * np.array(d)
            if p.mode == 'hybrid':
                wanted[0] = self._swing_at_rate(device[0] - a_dev[0], dt, measured_target)
            wanted, below = self._on_grade(wanted)
        else:  # rate: the offset from the anchor beyond the dead band sets the velocity
            off = np.array(device) - np.array(a_dev)
            mag = math.hypot(*off[:3])
            gain = max(mag - p.rate_dead_band, 0.0) / mag if mag > 0 else 0.0
            rate = p.rate_gain * device_to_machine(p, off[:3] * gain, off[3]) / p.scale
            wanted = self._integrate(rate * dt, measured_target)
            if self._grade is not None:
                wanted = self._on_grade(wanted)[0]
                self.rate_target, floored = self._on_grade(self.rate_target)
                if floored > 0.0:  # held on the grade: the floor pushes back the stylus'
                    below = max(-off[1] * gain * p.scale[1], 0.0)  # push into it
        leashed, feed_forward = self._leash(wanted, measured_target, v_tip)
        # The target above the grade by as far as the machine's pose in prediction_horizon
        # is below it, and by that gap's integral: a machine running into the grade is
        # stopped short by its lag, one held below it is brought up.
        leashed = self._on_grade(leashed, self._grade_lift(target_ahead, dt))[0]
        target, y_target = self.reachable(leashed)
        if y_target is None:  # not even the last reachable target is: hold where we are
            return self._hold(y_meas, 'no reachable target')
        self.last_reachable = target
        y_cmd, v_cmd = self._limit(y_target, dt)
        self.last_y, self.last_v, self.last_t = y_cmd, v_cmd, t
        # Force: the soil's, rendered (the compressive map); the gap between what the
        # stylus asks and what the machine does (its lag behind the target and the leash),
        # pulling the stylus toward the machine; walls where the target left the
        # reachable set; then the passivity controller and the device's limit.
        v_dev = (np.zeros(3) if self.last_device is None or dt == 0
                 else (np.array(device[:3]) - np.array(self.last_device)) / dt)
        F_dev = F_dig
        if p.tracking_stiffness > 0:  # within what the soil's share leaves of the device's
            lag_dev, _ = machine_to_device(p, (measured_target - target) + (leashed - wanted))
            F_lag = p.tracking_stiffness * lag_dev
            n, room = math.hypot(*F_lag), p.max_force - p.dig_max
            F_dev = F_dev + (F_lag if n <= room else F_lag * (room / n))
        if target is not leashed or below > 0.0:  # walls, the floor of a grade
            wall = target - leashed
            wall[1] += below
            wall_dev, _ = machine_to_device(p, wall)
            if math.hypot(*wall_dev) > 1e-9:
                F_dev = F_dev + p.wall_stiffness * wall_dev - p.wall_damping * v_dev
        F_dev, alpha = self._passive(F_dev, v_dev, dt)
        self.last_device = device[:3]
        n = math.hypot(*F_dev)
        if n > p.max_force:
            F_dev = F_dev * (p.max_force / n)
        return Output(y_cmd, v_cmd * feed_forward, F_dev.copy(), target, None, self.energy,
                      alpha, F_dig)

    def step_levers(self, t, axes=None, axes_time=None, enable=False, estop=False,
                    state=None, state_time=None) -> Output:
        """
        Return the Output of one step at t (s) in levers mode: a gamepad's sticks as levers.

        axes: a Joy's axes, or None; axes_time: when they came, in t's clock.  Holds as
        :meth:`step` for the machine's state, the estop and the deadman, and for no Joy,
        one older than joy_timeout, one without an axis of the pattern, a NaN axis.  Each
        function's target runs at its lever's rate (:func:`backhoe_teleop.levers.
        lever_rates`), the swing's as a joint: no coordinated motion.  It leads the
        machine by at most lever_lead of its full rate, so a function that cannot follow
        (the bucket stalled in the soil) does not wind up, and a released lever stops the
        machine near where it is.  The setpoints follow the targets through the limits
        of every mode (:meth:`_limit`: acceleration, the strokes less the margins, the
        pump's flow shared).  With a grade, a lever that would take the tip below it
        stops at it (:meth:`_stop_at_grade`).  No force on a stylus: Output.soil is the
        soil's force mapped as for one, for a pad's rumble.
        """
        p = self.p
        age, held = self._machine_hold(t, state, state_time)
        if held is not None:
            return held
        y_meas = state[0]
        reason = self._operator_hold(enable, estop)
        rates = None
        if reason is None:
            if axes is None or axes_time is None:
                reason = 'no Joy'
            elif t - axes_time > p.joy_timeout:
                reason = 'Joy too old'
            else:
                rates = lever_rates(self.pattern, p.lever_rate, p.lever_dead_band, axes)
                reason = rates if isinstance(rates, str) else None
        if reason is not None:
            return self._hold(y_meas, reason)
        try:
            st, F_dig, measured_target, target_ahead, _ = self._now(state, state_time, age)
        except SensorError as exc:
            return self._hold(y_meas, f'cylinder state unusable: {exc}')
        dt = 0.0 if self.last_t is None else max(t - self.last_t, 0.0)
        if self.anchor is None:  # leaving a hold: the targets where the machine is
            self.anchor = ((), measured_target)
            self.last_y = self._levers = self._on_stroke(y_meas)
            self.last_v = np.zeros(5)
            dt = 0.0
        # The machine now (its lengths predicted over the reading's age), and how far
        # each function's target may lead it.
        k = min(max(age, 0.0), p.prediction_horizon)
        y_now = np.asarray(y_meas, dtype=float)
        if len(state) > 2:
            y_now = y_now + k * np.asarray(state[2], dtype=float)
        theta_now = st.theta + k * st.theta_dot
        lead = p.lever_lead * p.lever_rate
        swing = self._swing_of(self._levers) + rates[0] * dt
        lo, hi = self._joint_range[0][0], self._joint_range[1][0]
        swing = _clip(_clip(swing, theta_now[0] - lead[0], theta_now[0] + lead[0]), lo, hi)
        y = self._levers.copy()
        y[:2] = bk.joints_to_cylinders(self.geom, [swing, *theta_now[1:]], check=False)[:2]
        for i, rate, sense, ahead in zip(CYLINDER, rates[1:], self._senses, lead[1:]):
            y[i] = _clip(y[i] + sense * rate * dt, y_now[i] - ahead, y_now[i] + ahead)
        y = np.clip(y, self.y_lo, self.y_hi)
        if self._grade is not None:  # where the setpoints stop, braking gently
            v = self.last_v
            brake = v * np.abs(v) / (2.0 * GRADE_BRAKE * np.asarray(self._a_limit))
            y = self._stop_at_grade(self._levers, y, self._on_grade(target_ahead)[1], brake)
        self._levers = y
        y_cmd, v_cmd = self._limit(y, dt)
        self.last_y, self.last_v, self.last_t = y_cmd, v_cmd, t
        target = self.measured_target(bk.cylinders_to_joints(self.geom, y_cmd, check=False))
        return Output(y_cmd, v_cmd, np.zeros(3), target, None, soil=F_dig)

    def _swing_of(self, y):
        """Return the swing angle theta_1 (rad) of cylinder lengths (eqs. 1-6)."""
        return float(bk.cylinders_to_joints(self.geom, y, check=False)[0])

    def _below_grade(self, y, lift):
        """Return how far (m) the tip of cylinder lengths y is below the grade + lift."""
        theta = bk.cylinders_to_joints(self.geom, y, check=False)
        tip, _ = bk.forward_kinematics(self.geom, theta)
        return self._grade_gap(math.hypot(tip[0], tip[1]), float(tip[2]), lift)

    def _grade_gap(self, reach, height, lift=0.0):
        """
        Return how far (m) a tip at reach and height (m) is below the grade + lift (< 0: above).

        The grade is a plane over the reach (:class:`backhoe_kinematics.grade.DesignGrade`):
        height + reach tan(slope), here in plain floats (the 1 kHz path).
        """
        floor, rise = self._grade
        return floor + lift + reach * rise - height

    def _stop_at_grade(self, y0, y1, lift, brake):
        """
        Return the lever targets y1, or the step from y0 cut short at the grade.

        The cylinders whose part of the step lowers the tip stop together where it would
        pass below the grade (lift m above it, as in the other modes) once the setpoints
        have braked (brake: m each runs on past its target at its acceleration limit);
        the others go on, so a boom raised while the stick runs in still rises.
        Bisection, on the tip's height from the forward kinematics (eqs. 1-16).
        """
        if self._below_grade(y1 + brake, lift) <= 0.0:
            return y1
        step, lower = y1 - y0, np.zeros(5)
        start = self._below_grade(y0, lift)
        for i in CYLINDER:
            one = y0.copy()
            one[i] += step[i]
            if self._below_grade(one, lift) > start:
                lower[i] = step[i]
        rest = y1 - lower
        if self._below_grade(rest + brake, lift) > 0.0:
            return rest
        lo, hi = 0.0, 1.0
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            if self._below_grade(rest + mid * lower + brake, lift) > 0.0:
                hi = mid
            else:
                lo = mid
        return rest + lo * lower

    def _machine_hold(self, t, state, state_time):
        """
        Return (the reading's age at t, s; the hold of a machine lost or too old, or None).

        Lost (older than state_lost_timeout, or none ever): no setpoints at all, and the
        loop resumes only on the deadman's next press.  Too old: the last setpoints.
        """
        age = math.inf if state is None or state_time is None else t - state_time
        if age > self.p.state_lost_timeout:  # the machine is gone: command nothing
            self.state_lost = self.state_lost or self.last_y is not None
            self.last_y = None
            self._stalled = None
            return age, self._hold(None, 'no cylinder state' if state is None
                                   else 'cylinder state lost')
        if age > self.p.state_timeout:
            if self.anchor is not None:  # the machine's readings stalled while driving
                self._stalled = (self.anchor, self.last_device)
            return age, self._hold(None, 'cylinder state too old')
        return age, None

    def _operator_hold(self, enable, estop):
        """Return why the operator's side holds (estop, deadman), or None."""
        if self.state_lost and not enable:
            self.state_lost = False  # released: the next press drives again
        if estop:
            return 'estop'
        if self.state_lost:
            return 'cylinder state was lost: press the deadman again'
        if not enable:
            return 'deadman released'
        return None

    def _pose_problem(self, t, pose, pose_time):
        """Return why a device pose cannot drive (none, old, NaN, a jump), or None."""
        if self.p.mode not in STYLUS_MODES:
            return f'{self.p.mode} mode: the stylus drives nothing'
        if pose is None or pose_time is None:
            return 'no device pose'
        if t - pose_time > self.p.pose_timeout:
            return 'device pose too old'
        if not (all(map(math.isfinite, pose[0])) and math.isfinite(pose[1])):
            return 'device pose is NaN'
        if (self.last_device is not None
                and math.dist(self.last_device, pose[0]) > self.p.max_pose_step):
            return 'device pose jumped'
        return None

    def _now(self, state, state_time, age):
        """
        Return :meth:`measured` of a reading, its measured target predicted to now.

        Where the machine is now, not where the reading saw it (age s ago): along the
        chord to the pose at the prediction horizon, computed once per reading (poses
        come at 1 kHz).  SensorError for an unusable reading.
        """
        st, F_dig, measured_target, target_ahead, v_tip = self.measured(
            np.asarray(state[0], dtype=float), state[1], state_time,
            state[2] if len(state) > 2 else None)
        if age > 0.0 and self.p.prediction_horizon > 0.0:
            k = min(age / self.p.prediction_horizon, 1.0)
            measured_target = measured_target + k * (target_ahead - measured_target)
        return st, F_dig, measured_target, target_ahead, v_tip

    def _grade_lift(self, ahead, dt):
        """
        Return how far (m) to hold the target above the grade: the machine's lag into it.

        As far as the machine's pose in prediction_horizon (ahead) is below the grade,
        plus the integral of that (GRADE_GAIN per s), which grows while the machine
        keeps below a target on the grade (a bucket curling in the soil ahead of the
        boom) and runs down as the machine rises above it; never below zero.
        """
        if self._grade is None:
            return 0.0
        gap = self._grade_gap(float(ahead[2]), float(ahead[1]))
        self._lift = max(self._lift + GRADE_GAIN * gap * dt, 0.0)
        return max(gap, 0.0) + self._lift

    def _on_grade(self, target, lift=0.0):
        """
        Return (target, m it was below the grade): raised onto the design grade if below.

        The tip's height may not be below the grade (+ lift, m; :meth:`_grade_gap`); the
        target is raised onto it, its swing, reach and bucket angle as they were.  No
        grade: as is.
        """
        if self._grade is None:
            return target, 0.0
        gap = self._grade_gap(float(target[2]), float(target[1]), lift)
        if not gap > 0.0:
            return target, 0.0
        target = target.copy()
        target[1] += gap
        return target, gap

    def _swing_at_rate(self, offset, dt, measured):
        """
        Return hybrid mode's swing target (rad), moved at the stylus' rate, and keep it.

        offset: the stylus' x from its anchor (m); beyond rate_dead_band it asks rate_gain
        rad/s per m, as in rate mode (rate control did best for the swing and position
        control in the arm's plane: Robotics 13(11) 163, 2024).  It stays within the
        leash of the machine's swing (an angle of leash m at the tip's reach), or comes
        nearer to it, and inside the swing's joint range: no windup.
        """
        p = self.p
        beyond = math.copysign(max(abs(offset) - p.rate_dead_band, 0.0), offset)
        swing = self.rate_target[0] + AXIS_SIGN[0] * p.rate_gain * beyond * dt
        sw = float(measured[0])
        near = max(p.leash / max(float(measured[2]), p.leash), abs(self.rate_target[0] - sw))
        swing = _clip(swing, sw - near, sw + near)
        swing = _clip(swing, self._joint_range[0][0], self._joint_range[1][0])
        self.rate_target = self.rate_target.copy()
        self.rate_target[0] = swing
        return swing

    def _integrate(self, step, measured):
        """
        Return the rate mode's target moved by step, and keep it.

        It moves as far as it stays within the leash of the machine (or comes nearer to
        it: no windup while the machine cannot follow) and inside the reachable set, axis
        by axis where the whole step does not, so that one axis held (the bucket
        stalled in the soil, curled to its end) does not hold the others.  A step out of
        the reachable set is returned (the wall pushes back).  It is never dragged along
        by the machine, so a machine that runs past it (the swing's inertia) is brought
        back.
        """
        base = self.rate_target
        near = max(self.p.leash, _tip_gap(base, measured))
        cand = base + step
        if _tip_gap(cand, measured) <= near and self.setpoints_for(cand) is not None:
            self.rate_target = cand
            return cand
        wall = False
        for i in range(4):
            trial = self.rate_target.copy()
            trial[i] = cand[i]
            if _tip_gap(trial, measured) > near:
                continue
            if self.setpoints_for(trial) is None:
                wall = True
            else:
                self.rate_target = trial
        return cand if wall else self.rate_target

    def _leash(self, wanted, measured, v_tip):
        """
        Return (target, share of the setpoints' rate to send as feed-forward).

        wanted, measured: machine targets; v_tip: the measured tip's velocity (3,) m/s.
        The target is the wanted one, or the one toward it with its tip at the leash:
        the machine is asked at most the leash ahead of where it is, so a machine that
        cannot follow (a stalled bucket, the pump shared out) is not left behind by its
        target, and the operator feels the gap instead (the tracking force).  A leashed
        target moves with the machine, so the feed-forward feeds the machine's own motion
        back to it.  Away from the wanted target (a swing run past it) that is a relay,
        a sustained swing about a still stylus, so the share falls as the machine falls
        behind, sqrt(leash / gap) (from the closed loop in lockstep, test_haptic_loop).
        Toward it, the share rises to 1 with the cosine between the tip's velocity and
        the way to the wanted tip: with less, a machine left far behind (after a stall)
        would crawl after it, its lead only the leash (a swing whose readings come tens of
        milliseconds late, lockstep.DEMO).
        """
        gap = _tip_gap(wanted, measured)
        if gap <= self.p.leash:
            return wanted, 1.0
        share = math.sqrt(self.p.leash / gap)
        speed = math.hypot(*v_tip)
        if speed > 0.0:
            way = target_to_pose(wanted)[0] - target_to_pose(measured)[0]
            share += (1.0 - share) * max(float(np.dot(v_tip, way)) / (gap * speed), 0.0)
        return measured + (self.p.leash / gap) * (wanted - measured), share

    def _passive(self, F, v, dt):
        """
        Return (force, damping): F with the passivity controller's damping if needed.

        The observer is the energy that has flowed from the hand into the teleoperator
        through the stylus, E = -sum F . v dt (F the force on the hand, v the stylus
        velocity): a passive teleoperator never gives back more than it took, E >= 0.
        Where a step would make it negative, a damping alpha = -E / (|v|^2 dt) opposing
        the stylus' motion dissipates the excess in the same step (Hannaford & Ryu 2002,
        "Time-domain passivity control of haptic interfaces", IEEE T-RA 18(1)), at most
        max_passivity_damping.
        """
        if dt <= 0:
            return F, 0.0
        vv = float(v @ v)
        E = self.energy - float(F @ v) * dt
        alpha = 0.0
        if E < 0 and vv > 1e-12:
            alpha = min(-E / (vv * dt), self.p.max_passivity_damping)
            F = F - alpha * v
            E += alpha * vv * dt
        self.energy = E
        return F, alpha

    def _limit(self, y_target, dt):
        """
        Return (setpoints, their rates) on the way from the last setpoints to y_target in dt.

        Each setpoint closes on its target no faster than lets it stop there at its
        acceleration limit, relative to the target's own rate since the last step
        (v_rel^2 <= 2 a d, d the way left; near the target only, so the rates' direction
        below is kept on the way): a setpoint that only rose at that limit would
        run past the target and back, and the machine, fed the setpoints' rates, would
        swing about a target the leash holds near it (the swing of a loaded machine in
        rate mode with the readings tens of milliseconds late, in lockstep.DEMO).  The
        rates the step asks are then scaled all together, so that no cylinder passes its
        speed limit and the cylinders' flows together (extending: head area,
        retracting: annulus) do not pass the pump's: the tip keeps its direction
        instead of each cylinder saturating on its own (rate_scaling 'each', kept to
        compare: each at its speed limit, the pump unheeded, no closing rule).  Then
        each is limited to what its cylinder can do -- acceleration, and a speed from
        which it can still stop before its margin (v^2 <= 2 a d), so that the rod is not
        driven into its end stop -- and never outside the strokes less the margin (a
        cylinder that starts in the margin is only let out of it).
        """
        y0s, yts = self.last_y.tolist(), y_target.tolist()
        last, self.last_y_target = self.last_y_target, yts
        if dt <= 0:
            return self.last_y.copy(), np.zeros(5)
        want = [(yt - y0) / dt for yt, y0 in zip(yts, y0s)]
        if last is not None and self.p.rate_scaling == 'together':
            for i, (yt, y0, a) in enumerate(zip(yts, y0s, self._a_limit)):
                v_t = (yt - last[i]) / dt  # the target's own rate
                rel, cap = want[i] - v_t, math.sqrt(2.0 * a * abs(yt - y0))
                if rel * (yt - y0) > 0 and abs(rel) > cap:
                    want[i] = v_t + math.copysign(cap, rel)
        if self.p.rate_scaling == 'each':
            want = [_clip(v, -vmax, vmax) for v, vmax in zip(want, self._v_limit)]
            k = 1.0
        else:
            k, flow = 1.0, 0.0
            for v, vmax, a_head, a_rod in zip(want, self._v_limit, *self._areas):
                if abs(v) > vmax:
                    k = min(k, vmax / abs(v))
                flow += (a_head if v > 0 else a_rod) * abs(v)
            if flow * k > self.p.pump_flow:
                k = self.p.pump_flow / flow
        bounds = [(max(v0 - a * dt, -math.sqrt(2.0 * a * max(y0 - lo, 0.0))),
                   min(v0 + a * dt, math.sqrt(2.0 * a * max(hi - y0, 0.0))))
                  for y0, v0, a, lo, hi in zip(y0s, self.last_v.tolist(), self._a_limit,
                                               *self._y_range)]
        v = [_clip(k * vw, *b) for vw, b in zip(want, bounds)]
        if self.p.rate_scaling == 'together':
            # The two swing cylinders move one joint: the one held back holds the other
            # back as much, or they push against each other through the swing.
            f = min((v[i] / (k * want[i]) for i in (0, 1) if abs(k * want[i]) > 1e-9),
                    default=1.0)
            if f < 1.0:
                for i in (0, 1):
                    v[i] = _clip(max(f, 0.0) * k * want[i], *bounds[i])
        y_out, v_out = [0.0] * 5, [0.0] * 5
        for i, (y0, vi, lo, hi) in enumerate(zip(y0s, v, *self._y_range)):
            y = _clip(y0 + vi * dt, min(lo, y0), max(hi, y0))
            y_out[i], v_out[i] = y, (y - y0) / dt
        return np.array(y_out), np.array(v_out)

    def measured(self, y, f, state_time, yd=None):
        """
        Return (arm state, soil force (3,) N, measured target, it ahead, tip velocity).

        y lengths (m), f forces (N), yd velocities (m/s, None: still).  The soil force in
        device axes after the compressive map; the measured target in machine axes
        (swing, height, reach, phi), and ahead the pose the joints' velocities reach in
        prediction_horizon; the tip's velocity (3,) m/s in the base frame.

        Computed once per reading (the device's poses come faster than the sensors'
        readings); raises SensorError for an unusable one.
        """
        yd = np.zeros(5) if yd is None else np.asarray(yd, dtype=float)
        key = (state_time, y.tobytes(), np.asarray(f, dtype=float).tobytes(), yd.tobytes())
        if key != self._measured[0]:
            st = arm_state(self.geom, y, yd, f,
                           sensor_overrange=self.geom.cylinders.sensor_overrange)
            # The soil's push on the bucket, so the operator feels the soil, not the steel.
            # The bucket's load is not taken off (the teleop does not know it): a full
            # bucket is felt.
            tau_load = self._external_torque(st, state_time)
            v_tip, F_tip = tip_velocity_and_force(self.geom, st.theta, st.theta_dot, tau_load)
            c1, s1 = math.cos(st.theta[0]), math.sin(st.theta[0])
            lateral = -s1 * F_tip[0] + c1 * F_tip[1]
            radial = c1 * F_tip[0] + s1 * F_tip[1]
            # It pushes back: minus the bucket's push, in device axes (AXIS_SIGN).
            F_machine = np.array([lateral, F_tip[2], radial]) * np.array(AXIS_SIGN[:3])
            n = math.hypot(*F_machine)
            scale = rendered_magnitude(self.p, n, self._Fc) / n if n > 0 else 0.0
            ahead = self.measured_target(st.theta + st.theta_dot * self.p.prediction_horizon)
            self._measured = (key, (st, -scale * F_machine, self.measured_target(st.theta),
                                    ahead, v_tip))
        return self._measured[1]

    def _external_torque(self, st, t):
        """
        Return the joint torques (4, N m) the arm puts on its surroundings at a reading.

        The statics of the measured forces less the arm's own weight, tau - G (eq. 111),
        would also read the arm's own inertia as soil: a loaded bucket curling at a few
        hertz puts kilonewtons at the tip.  So the generalised-momentum observer (De Luca
        & Mattone 2005, "Sensorless robot collision detection and hybrid force/motion
        control", ICRA; De Luca et al. 2006, IROS) takes it off: with p = M q_dot
        (eq. 100), M_dot = C + C^T and tau_ext the surroundings' torques on the arm,

            r = K (p - p_hat),    dp_hat/dt = tau + C^T q_dot - G + r,

        so that dr/dt = K (tau_ext - r): tau_ext low-passed at K (1/s), with no
        acceleration taken; the arm pushes back with -r.  It starts (and after a gap in
        the readings longer than 1 / K, past which its Euler step would not be stable)
        at the statics' estimate; gain 0 keeps the statics alone.  The rigid body's M,
        C and G carry no payload.
        """
        G = self.model.gravity(st.theta)
        static = st.tau - G
        K = self.p.observer_gain
        if K <= 0:
            return static
        q, qd = st.theta, st.theta_dot
        p = self.model.mass_matrix(q) @ qd
        drive = st.tau + self.model.coriolis_matrix(q, qd).T @ qd - G
        last = self._observer
        dt = math.inf if last is None else t - last[0]
        if dt == 0.0:  # the same reading's time again: the same estimate
            return -K * (p - last[1])
        if dt <= 1.0 / K:
            p_hat = last[1] + dt * last[2]
            r = K * (p - p_hat)
        else:
            r = -static
            p_hat = p - r / K
        self._observer = (t, p_hat, drive + r)
        return -r

    def _hold(self, y_meas, reason) -> Output:
        self.anchor = None
        self.energy = 0.0
        self.last_v = np.zeros(5)
        self.last_t = None
        self.last_device = None
        if y_meas is None:
            y = self.last_y  # no (fresh) measurement: keep the last setpoint, or send none
        else:
            y = self.last_y = self._on_stroke(y_meas)  # hold exactly where the machine is
        return Output(y, np.zeros(5), np.zeros(3), None, reason)

    def _on_stroke(self, y):
        c = self.geom.cylinders
        return np.clip(np.asarray(y, dtype=float), c.min_length, c.max_length)
