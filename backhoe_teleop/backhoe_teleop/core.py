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
from backhoe_kinematics.parameters import ParameterError, ParameterReader, read_parameter_file
from backhoe_kinematics.rigid_body import BackhoeModel
from backhoe_kinematics.sensing import arm_state, SensorError, tip_velocity_and_force
import numpy as np

AXES = ('swing', 'height', 'reach', 'bucket_angle')
# Device axes (x right, y up, z toward the operator, pitch) -> machine axes (swing,
# height, reach, bucket angle): reach grows as the stylus is pushed away, -z.  The one
# place the device's z is flipped; forces come back through the same signs.
AXIS_SIGN = (1.0, 1.0, -1.0, 1.0)
MODES = ('position', 'rate')


@dataclass(frozen=True)
class TeleopParams:
    geometry: str
    workspace: np.ndarray  # m
    max_force: float  # N
    centre: np.ndarray  # machine target at the device origin (swing, height, reach, phi)
    scale: np.ndarray  # machine units per device unit, same order
    mode: str  # position | rate
    rate_dead_band: float  # m
    rate_gain: float  # (machine unit/s) per m
    stroke_margin: np.ndarray  # m per cylinder
    speed_limit: np.ndarray  # m/s per cylinder
    acceleration_limit: np.ndarray  # m/s^2 per cylinder
    digging_scale: float  # N at the stylus per N at the tip
    wall_stiffness: float  # N/m
    wall_damping: float  # N s/m
    pose_timeout: float  # s
    state_timeout: float  # s: older, hold
    state_lost_timeout: float  # s: older, stop commanding until the deadman's next press
    max_pose_step: float  # m between two poses, more is a glitch: hold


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
        centre=np.array([r.num(f'mapping.centre.{a}') for a in AXES]),
        scale=np.array([r.num(f'mapping.scale.{a}') for a in AXES]),
        mode=r.text('mapping.mode', MODES),
        rate_dead_band=r.num('mapping.rate_dead_band', nonnegative=True),
        rate_gain=r.num('mapping.rate_gain', **pos),
        stroke_margin=r.vec('setpoints.stroke_margin', 5, nonnegative=True),
        speed_limit=r.vec('setpoints.speed_limit', 5, **pos),
        acceleration_limit=r.vec('setpoints.acceleration_limit', 5, **pos),
        digging_scale=r.num('force.digging_scale', nonnegative=True),
        wall_stiffness=r.num('force.wall_stiffness', nonnegative=True),
        wall_damping=r.num('force.wall_damping', nonnegative=True),
        pose_timeout=r.num('safety.pose_timeout', **pos),
        state_timeout=r.num('safety.state_timeout', **pos),
        state_lost_timeout=r.num('safety.state_lost_timeout', **pos),
        max_pose_step=r.num('safety.max_pose_step', **pos),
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
    if not np.all(np.isfinite(p.scale)) or np.any(p.scale == 0):
        return 'mapping.scale', f'{p.scale.tolist()} must be finite and non-zero'
    checks = (('device.max_force', [p.max_force], 0.0, False),
              ('setpoints.speed_limit', p.speed_limit, 0.0, False),
              ('setpoints.acceleration_limit', p.acceleration_limit, 0.0, False),
              ('setpoints.stroke_margin', p.stroke_margin, 0.0, True),
              ('mapping.rate_dead_band', [p.rate_dead_band], 0.0, True),
              ('mapping.rate_gain', [p.rate_gain], 0.0, False),
              ('force.digging_scale', [p.digging_scale], 0.0, True),
              ('force.wall_stiffness', [p.wall_stiffness], 0.0, True),
              ('force.wall_damping', [p.wall_damping], 0.0, True),
              ('safety.max_pose_step', [p.max_pose_step], 0.0, False))
    for key, values, bound, inclusive in checks:
        v = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(v)) or np.any(v < bound if inclusive else v <= bound):
            return key, f'{v.tolist()} must be {">=" if inclusive else ">"} {bound}'
    if not p.state_lost_timeout > p.state_timeout:
        return 'safety.state_lost_timeout', (f'{p.state_lost_timeout} must exceed '
                                             f'safety.state_timeout ({p.state_timeout})')
    return None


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
    p, phi, _ = cycle.sample(t)
    swing = np.arctan2(p[..., 1], p[..., 0])
    reach = np.hypot(p[..., 0], p[..., 1])
    target = np.stack([swing, p[..., 2], reach, phi], axis=-1)
    p0, phi0, _ = cycle.sample(0.0)
    start = np.array([0.0, p0[2], math.hypot(p0[0], p0[1]), phi0])
    start_dev, start_pitch = machine_to_device(params, start - params.centre)
    pos, pitch = machine_to_device(params, target - start)
    return pos + start_dev, pitch + start_pitch


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def target_to_pose(target) -> tuple:
    """(tip position (3,) m, phi) of a machine target."""
    sw, h, r, phi = target
    return np.array([r * math.cos(sw), r * math.sin(sw), h]), float(phi)


@dataclass
class Output:
    length: np.ndarray | None  # setpoints, m; None: nothing to send (no cylinder state ever)
    velocity: np.ndarray  # feed-forward, m/s
    wrench: np.ndarray  # force on the stylus, N, device frame
    target: np.ndarray | None  # the reachable machine target sent (None when holding)
    hold: str | None  # why the machine holds, or None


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
    cylinders' speed limits.
    """

    def __init__(self, geom, params: TeleopParams):
        if params.geometry != geom.name:
            raise ParameterError(geom.source, f'the teleop parameters are for {params.geometry}, '
                                 f'not {geom.name}', 'name')
        self.geom = geom
        self.model = BackhoeModel(geom)  # G(q) of eq. 111, to take the arm's own weight off
        lo, hi = geom.joint_range
        self._joint_range = (lo.tolist(), hi.tolist())  # plain floats for the 1 kHz checks
        self.set_params(params)
        self.anchor = None  # (device (4,), machine target (4,)) of the clutch
        self.last_y = None
        self.state_lost = False  # until the deadman's next press, after losing the state
        self.last_v = np.zeros(5)
        self.last_reachable = None
        self.last_t = None
        self.last_device = None
        self._measured = (None, None)  # (key, (arm state, digging force)) of the last reading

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
        self._v_limit = params.speed_limit.tolist()
        if old is not None and (old.mode != params.mode or np.any(old.scale != params.scale)
                                or np.any(old.centre != params.centre)
                                or np.any(old.stroke_margin != params.stroke_margin)):
            self.anchor = None

    # -- kinematics of targets ----------------------------------------------------
    def measured_target(self, theta) -> np.ndarray:
        p, phi = bk.forward_kinematics(self.geom, theta)
        reach = p[0] * math.cos(theta[0]) + p[1] * math.sin(theta[0])
        return np.array([float(theta[0]), p[2], reach, phi])

    def setpoints_for(self, target):
        """
        Return cylinder lengths for a target.

        None if no pose inside the strokes (less the margin) reaches it.
        """
        # The planar arm in the swing-0 plane, then the target's swing: the reverse
        # displacement analysis (eqs. 17-25) without eq. 17's folding of theta_1.  Plain
        # floats and no exceptions: this runs once a pose (1 kHz), more on the boundary.
        sw, h, r, phi = (float(v) for v in target)
        if not all(map(math.isfinite, (sw, h, r, phi))):
            return None
        theta = bk.reverse_kinematics(self.geom, (r, 0.0, h), phi, check=False)
        theta[0] = sw
        # Inside the joint range the strokes allow (where the bucket's four-bar closes),
        # then inside the strokes less the margin; NaN fails both comparisons.
        if not all(lo <= t <= hi for t, lo, hi in zip(theta.tolist(), *self._joint_range)):
            return None
        y = bk.joints_to_cylinders(self.geom, theta, check=False)
        if not all(lo <= v <= hi for v, lo, hi in zip(y.tolist(), *self._y_range)):
            return None
        return y

    def reachable(self, wanted):
        """
        Return the wanted target, or the reachable one nearest to it, and its setpoints.

        The nearest on the way from the last reachable target (bisection).
        """
        y = self.setpoints_for(wanted)
        if y is not None or self.last_reachable is None:
            return wanted, y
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
        """pose: (position (3,), pitch) or None; state: (lengths (5,), forces (5,)) or None."""
        p = self.p
        age = math.inf if state is None or state_time is None else t - state_time
        if age > p.state_lost_timeout:  # the machine is gone: command nothing
            self.state_lost = self.state_lost or self.last_y is not None
            self.last_y = None
            why = 'no cylinder state' if state is None else 'cylinder state lost'
            return self._hold(None, why)
        if age > p.state_timeout:
            return self._hold(None, 'cylinder state too old')
        y_meas = state[0]
        if self.state_lost and not enable:
            self.state_lost = False  # released: the next press drives again
        reason = None
        if estop:
            reason = 'estop'
        elif self.state_lost:
            reason = 'cylinder state was lost: press the deadman again'
        elif not enable:
            reason = 'deadman released'
        elif pose is None or pose_time is None:
            reason = 'no device pose'
        elif t - pose_time > p.pose_timeout:
            reason = 'device pose too old'
        elif not (all(map(math.isfinite, pose[0])) and math.isfinite(pose[1])):
            reason = 'device pose is NaN'
        elif (self.last_device is not None
              and math.dist(self.last_device, pose[0]) > p.max_pose_step):
            reason = 'device pose jumped'
        if reason is not None:
            return self._hold(y_meas, reason)
        try:
            st, F_dig = self.measured(np.asarray(y_meas, dtype=float), state[1], state_time)
        except SensorError as exc:
            return self._hold(y_meas, f'cylinder state unusable: {exc}')
        # Plain floats from here to the limiter: this runs once a pose (1 kHz).
        device = (*map(float, pose[0]), float(pose[1]))
        dt = 0.0 if self.last_t is None else max(t - self.last_t, 0.0)
        if self.anchor is None:  # leaving a hold: clutch on the measured pose
            self.anchor = (device, self.measured_target(st.theta))
            self.last_reachable = self.anchor[1]
            self.last_y = self._on_stroke(y_meas)
            self.last_v = np.zeros(5)
            dt = 0.0
        a_dev, a_machine = self.anchor
        if p.mode == 'position':  # device_to_machine of the stylus' offset from the anchor
            d = [s * (x - x0) for s, x, x0 in zip(AXIS_SIGN, device, a_dev)]
            wanted = a_machine + p.scale * np.array(d)
        else:  # rate: the offset from the anchor beyond the dead band sets the velocity
            off = np.array(device) - np.array(a_dev)
            mag = math.hypot(*off[:3])
            gain = max(mag - p.rate_dead_band, 0.0) / mag if mag > 0 else 0.0
            rate = p.rate_gain * device_to_machine(p, off[:3] * gain, off[3]) / p.scale
            wanted = self.last_reachable + rate * dt
        target, y_target = self.reachable(wanted)
        if y_target is None:  # not even the last reachable target is: hold where we are
            return self._hold(y_meas, 'no reachable target')
        self.last_reachable = target
        y_cmd, v_cmd = self._limit(y_target, dt)
        self.last_y, self.last_v, self.last_t = y_cmd, v_cmd, t
        # Force: the digging force of the reading, plus walls where the target left the
        # reachable set.
        F_dev = F_dig
        if target is not wanted:
            wall_dev, _ = machine_to_device(p, target - wanted)
            if math.hypot(*wall_dev) > 1e-9:
                v_dev = (np.zeros(3) if self.last_device is None or dt == 0
                         else (np.array(device[:3]) - np.array(self.last_device)) / dt)
                F_dev = F_dev + p.wall_stiffness * wall_dev - p.wall_damping * v_dev
        self.last_device = device[:3]
        n = math.hypot(*F_dev)
        if n > p.max_force:
            F_dev = F_dev * (p.max_force / n)
        return Output(y_cmd, v_cmd, F_dev.copy(), target, None)

    def _limit(self, y_target, dt):
        """
        Return (setpoints, their rates) on the way from the last setpoints to y_target in dt.

        Limited to what the cylinders can do -- speed, acceleration, and a speed from
        which each can still stop before its margin (v^2 <= 2 a d), so that the rod is
        not driven into its end stop -- and never outside the strokes less the margin
        (a cylinder that starts in the margin is only let out of it).
        """
        if dt <= 0:
            return self.last_y.copy(), np.zeros(5)
        y_out, v_out = [0.0] * 5, [0.0] * 5
        for i, (y0, v0, yt, a, vmax, lo, hi) in enumerate(zip(
                self.last_y.tolist(), self.last_v.tolist(), y_target.tolist(),
                self._a_limit, self._v_limit, *self._y_range)):
            v = _clip((yt - y0) / dt, -vmax, vmax)
            v = _clip(v, v0 - a * dt, v0 + a * dt)
            v = _clip(v, -math.sqrt(2.0 * a * max(y0 - lo, 0.0)),
                      math.sqrt(2.0 * a * max(hi - y0, 0.0)))
            y = _clip(y0 + v * dt, min(lo, y0), max(hi, y0))
            y_out[i], v_out[i] = y, (y - y0) / dt
        return np.array(y_out), np.array(v_out)

    def measured(self, y, f, state_time):
        """
        Return (arm state, digging force on the stylus (3,), N, device axes) of a reading.

        Computed once per reading (the device's poses come faster than the sensors'
        readings); raises SensorError for an unusable one.
        """
        key = (state_time, y.tobytes(), np.asarray(f, dtype=float).tobytes())
        if key != self._measured[0]:
            st = arm_state(self.geom, y, np.zeros(5), f,
                           sensor_overrange=self.geom.cylinders.sensor_overrange)
            # The soil's push on the bucket: the statics of the measured forces, less the
            # arm's own weight (G of eq. 111), so the operator feels the soil, not the steel.
            tau_load = st.tau - self.model.gravity(st.theta)
            _, F_tip = tip_velocity_and_force(self.geom, st.theta, np.zeros(4), tau_load)
            c1, s1 = math.cos(st.theta[0]), math.sin(st.theta[0])
            lateral = -s1 * F_tip[0] + c1 * F_tip[1]
            radial = c1 * F_tip[0] + s1 * F_tip[1]
            # It pushes back: minus the bucket's push, in device axes (AXIS_SIGN).
            F_machine = np.array([lateral, F_tip[2], radial]) * np.array(AXIS_SIGN[:3])
            self._measured = (key, (st, -self.p.digging_scale * F_machine))
        return self._measured[1]

    def _hold(self, y_meas, reason) -> Output:
        self.anchor = None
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
