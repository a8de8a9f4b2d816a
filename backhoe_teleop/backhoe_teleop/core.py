"""Haptic pose -> bucket target -> reverse kinematics -> cylinder setpoints, and the
force fed back.  ROS-free; the teleop node is a thin layer over :class:`Teleop`.

Machine target: (swing theta_1 rad, tip height z0 m, reach from the swing axis m,
bucket angle phi rad of eq. 16).  Device: the stylus position (m, the driver's frame:
x right, y up, z toward the operator) and its pitch (rad).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import backhoe_kinematics as bk
from backhoe_kinematics.geometry import GeometryError, read_parameter_file
from backhoe_kinematics.sensing import SensorError, arm_state, tip_velocity_and_force

AXES = ("swing", "height", "reach", "bucket_angle")


@dataclass(frozen=True)
class TeleopParams:
    geometry: str
    workspace: np.ndarray  # m
    max_force: float  # N
    centre: np.ndarray  # machine target at the device origin (swing, height, reach, phi)
    scale: np.ndarray  # machine units per device unit, same order
    mode: str  # position | rate
    rate_dead_band: float
    rate_gain: float
    stroke_margin: np.ndarray  # m per cylinder
    speed_limit: np.ndarray  # m/s per cylinder
    acceleration_limit: np.ndarray  # m/s^2 per cylinder
    digging_scale: float
    wall_stiffness: float
    wall_damping: float
    pose_timeout: float
    state_timeout: float


def load_teleop_params(name_or_path: str | Path = "touch_jd47") -> TeleopParams:
    path, raw = read_parameter_file(name_or_path, "backhoe_teleop", "teleop parameters")
    try:
        dev, m, sp, fo, sa = raw["device"], raw["mapping"], raw["setpoints"], raw["force"], raw["safety"]
        p = TeleopParams(
            geometry=str(raw["geometry"]),
            workspace=np.array(dev["workspace"], dtype=float),
            max_force=float(dev["max_force"]),
            centre=np.array([float(m["centre"][a]) for a in AXES]),
            scale=np.array([float(m["scale"][a]) for a in AXES]),
            mode=str(m["mode"]),
            rate_dead_band=float(m["rate_dead_band"]),
            rate_gain=float(m["rate_gain"]),
            stroke_margin=np.array(sp["stroke_margin"], dtype=float),
            speed_limit=np.array(sp["speed_limit"], dtype=float),
            acceleration_limit=np.array(sp["acceleration_limit"], dtype=float),
            digging_scale=float(fo["digging_scale"]),
            wall_stiffness=float(fo["wall_stiffness"]),
            wall_damping=float(fo["wall_damping"]),
            pose_timeout=float(sa["pose_timeout"]),
            state_timeout=float(sa["state_timeout"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise GeometryError(f"{path}: malformed teleop parameters: {type(exc).__name__}: {exc}") from exc
    numbers = np.concatenate([p.workspace, p.centre, p.scale, p.speed_limit, p.stroke_margin,
                              p.acceleration_limit,
                              [p.max_force, p.digging_scale, p.wall_stiffness,
                               p.wall_damping, p.pose_timeout, p.state_timeout]])
    if not np.all(np.isfinite(numbers)) or p.max_force <= 0 or np.any(p.speed_limit <= 0) \
            or p.speed_limit.shape != (5,) or p.stroke_margin.shape != (5,) \
            or p.acceleration_limit.shape != (5,) or np.any(p.acceleration_limit <= 0) \
            or np.any(p.stroke_margin < 0) or p.mode not in ("position", "rate"):
        raise GeometryError(f"{path}: teleop parameters out of range")
    return p


def device_to_machine(params: TeleopParams, pos, pitch) -> np.ndarray:
    """Device (x, y, z, pitch) -> machine axes (swing, height, reach, phi) displacement."""
    d = np.array([pos[0], pos[1], -pos[2], pitch], dtype=float)
    return params.scale * d


def machine_to_device(params: TeleopParams, delta) -> tuple:
    """Inverse of device_to_machine: (position (3,), pitch)."""
    d = np.asarray(delta, dtype=float) / params.scale
    return np.array([d[0], d[1], -d[2]]), float(d[3])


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
    """The controller between the stylus and the cylinders.

    Every call of :meth:`step` gives setpoints.  Holds (the setpoints are the measured
    lengths and the force is zero) when: no cylinder state yet or an old one, the
    estop, the deadman released, no device pose, an old pose, a NaN pose.  Leaving a
    hold re-anchors the mapping on the measured pose (a clutch: no jump), and the
    setpoints ramp from the measured lengths at the cylinders' speed limits.
    """

    def __init__(self, geom, params: TeleopParams):
        if params.geometry != geom.name:
            raise GeometryError(f"teleop parameters are for {params.geometry}, not {geom.name}")
        from backhoe_dynamics.model import BackhoeModel

        self.geom, self.p = geom, params
        self.model = BackhoeModel(geom)  # G(q) of eq. 111, to take the arm's own weight off
        c = geom.cylinders
        self.y_lo = c.min_length + params.stroke_margin
        self.y_hi = c.max_length - params.stroke_margin
        lo, hi = geom.joint_range
        self._joint_range = (lo.tolist(), hi.tolist())  # plain floats for the 1 kHz checks
        self._y_range = (self.y_lo.tolist(), self.y_hi.tolist())
        self._a_limit, self._v_limit = params.acceleration_limit.tolist(), params.speed_limit.tolist()
        self.anchor = None  # (device (4,), machine target (4,)) of the clutch
        self.last_y = None
        self.last_v = np.zeros(5)
        self.last_reachable = None
        self.last_t = None
        self.last_device = None
        self._measured = (None, None)  # (key, (arm state, digging force)) of the last reading

    # -- kinematics of targets ----------------------------------------------------
    def measured_target(self, theta) -> np.ndarray:
        p, phi = bk.forward_kinematics(self.geom, theta)
        return np.array([float(theta[0]), p[2], p[0] * math.cos(theta[0]) + p[1] * math.sin(theta[0]), phi])

    def setpoints_for(self, target):
        """Cylinder lengths for a target, or None if no pose inside the strokes (less
        the margin) reaches it."""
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
        """The wanted target, or the reachable one nearest to it on the way from the
        last reachable target (bisection), and its setpoints."""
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
        if state is None or state_time is None or t - state_time > p.state_timeout:
            return self._hold(None, "no cylinder state" if state is None else "cylinder state too old")
        y_meas = state[0]
        reason = None
        if estop:
            reason = "estop"
        elif not enable:
            reason = "deadman released"
        elif pose is None or pose_time is None:
            reason = "no device pose"
        elif t - pose_time > p.pose_timeout:
            reason = "device pose too old"
        elif not (all(map(math.isfinite, pose[0])) and math.isfinite(pose[1])):
            reason = "device pose is NaN"
        if reason is not None:
            return self._hold(y_meas, reason)
        try:
            st, F_dig = self.measured(np.asarray(y_meas, dtype=float), state[1], state_time)
        except SensorError as exc:
            return self._hold(y_meas, f"cylinder state unusable: {exc}")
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
        if p.mode == "position":  # device_to_machine of the stylus' offset from the anchor
            d = (device[0] - a_dev[0], device[1] - a_dev[1], a_dev[2] - device[2], device[3] - a_dev[3])
            wanted = a_machine + p.scale * np.array(d)
        else:  # rate: the offset from the anchor beyond the dead band sets the velocity
            off = np.array(device) - np.array(a_dev)
            mag = math.hypot(*off[:3])
            gain = max(mag - p.rate_dead_band, 0.0) / mag if mag > 0 else 0.0
            rate = p.rate_gain * device_to_machine(p, off[:3] * gain, off[3]) / p.scale
            wanted = self.last_reachable + rate * dt
        target, y_target = self.reachable(wanted)
        if y_target is None:  # not even the last reachable target is: hold where we are
            return self._hold(y_meas, "no reachable target")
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
        """(setpoints, their rates) on the way from the last setpoints to y_target in dt:
        limited to what the cylinders can do -- speed, acceleration, and a speed from
        which each can still stop before its margin (v^2 <= 2 a d), so that the rod is
        not driven into its end stop -- and never outside the strokes less the margin
        (a cylinder that starts in the margin is only let out of it)."""
        if dt <= 0:
            return self.last_y.copy(), np.zeros(5)
        y_out, v_out = [0.0] * 5, [0.0] * 5
        for i, (y0, v0, yt, a, vmax, lo, hi) in enumerate(zip(
                self.last_y.tolist(), self.last_v.tolist(), y_target.tolist(),
                self._a_limit, self._v_limit, *self._y_range)):
            v = _clip((yt - y0) / dt, -vmax, vmax)
            v = _clip(v, v0 - a * dt, v0 + a * dt)
            v = _clip(v, -math.sqrt(2.0 * a * max(y0 - lo, 0.0)), math.sqrt(2.0 * a * max(hi - y0, 0.0)))
            y = _clip(y0 + v * dt, min(lo, y0), max(hi, y0))
            y_out[i], v_out[i] = y, (y - y0) / dt
        return np.array(y_out), np.array(v_out)

    def measured(self, y, f, state_time):
        """(arm state, digging force on the stylus (3,), N, device axes) of a cylinder
        reading; computed once per reading (the device's poses come faster than the
        sensors' readings), raises SensorError for an unusable one."""
        key = (state_time, y.tobytes(), np.asarray(f, dtype=float).tobytes())
        if key != self._measured[0]:
            st = arm_state(self.geom, y, np.zeros(5), f, stroke_tolerance=0.002)
            # The soil's push on the bucket: the statics of the measured forces, less the
            # arm's own weight (G of eq. 111), so the operator feels the soil, not the steel.
            tau_load = st.tau - self.model.gravity(st.theta)
            _, F_tip = tip_velocity_and_force(self.geom, st.theta, np.zeros(4), tau_load)
            c1, s1 = math.cos(st.theta[0]), math.sin(st.theta[0])
            lateral = -s1 * F_tip[0] + c1 * F_tip[1]
            radial = c1 * F_tip[0] + s1 * F_tip[1]
            # It pushes back: minus the bucket's push, in device axes (x swing, y up, z toward).
            self._measured = (key, (st, -self.p.digging_scale * np.array([lateral, F_tip[2], -radial])))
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
