"""
An operator's hand on a haptic stylus: what haptic_player moves when the loop is closed.

ROS-free.  The stylus is a point mass m (the device's apparent mass at the tip plus the
hand's) in the device frame (m), pushed by the device motor's force F_motor (the teleop's
wrench, saturated at the device's limit, received ``force_delay`` s late) and by the
hand, a spring-damper toward the operator's intended point x_i on the digging cycle:

    m dv/dt = F_motor + K (x_i - x) - B v,    dx/dt = v

integrated semi-implicitly (v first, then x) at the caller's step.  The intent advances
along the cycle at a rate that falls as the felt force rises (the operator slows down
against resistance): d(phase)/dt = 1 / (1 + |F_motor| / slow_force), phase in seconds
of the cycle's nominal time.  The stylus pitch follows the intent (a three-axis device
renders no torque).

In position mode the intent is :class:`PositionIntent`, the cycle's stylus poses (or
:class:`StepIntent`, a step, for stability tests).  In rate mode it is
:class:`RateIntent`: the operator holds the stylus off its rest point by what asks the
cycle's velocity plus a correction toward where the bucket should be.  In every stylus
mode the operator playing the cycle watches the bucket (:class:`BucketWatcher`) and
waits for one that falls behind (its ``pace``).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from pathlib import Path

from backhoe_kinematics.parameters import ParameterReader, read_parameter_file
import numpy as np

from .mapping import AXIS_SIGN, machine_to_device, pose_to_target, target_to_pose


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


@dataclass(frozen=True)
class OperatorParams:
    mass: float  # kg: device apparent mass at the tip plus the hand's
    stiffness: float  # N/m: the hand's grip toward its intended point
    stiffness_range: tuple  # (low, high) N/m measured in people, for stability tests
    damping: float  # N s/m
    force_delay: float  # s: teleop wrench -> device motor
    slow_force: float  # N felt at which the intent advances at half its nominal rate
    max_force: float  # N: the device's limit, every motor force is saturated to it
    rate_correction: float  # 1/s: in rate mode, the rate asked per unit of the bucket's lag
    wait_lag: float  # m: in rate mode, a bucket less behind does not slow the operator
    wait_scale: float  # m: past wait_lag, the lag at which the operator keeps half the pace


def load_operator_params(name_or_path: str | Path = 'operator_touch') -> OperatorParams:
    """Read an operator parameter file; ParameterError naming the file and key if bad."""
    return operator_params_from_reader(read_parameter_file(name_or_path, 'backhoe_teleop'))


def operator_params_from_reader(r: ParameterReader) -> OperatorParams:
    """Build and check OperatorParams from a parameter file's reader."""
    pos = {'positive': True}
    k_range = r.vec('hand.stiffness_range', 2, **pos)
    if not k_range[0] < k_range[1]:
        raise r.error('hand.stiffness_range', f'{k_range.tolist()} must be (low, high)')
    return OperatorParams(
        mass=r.num('device.mass', **pos) + r.num('hand.mass', nonnegative=True),
        stiffness=r.num('hand.stiffness', **pos),
        stiffness_range=(float(k_range[0]), float(k_range[1])),
        damping=r.num('hand.damping', nonnegative=True),
        force_delay=r.num('device.force_delay', nonnegative=True),
        slow_force=r.num('intent.slow_force', **pos),
        max_force=r.num('device.max_force', **pos),
        rate_correction=r.num('intent.rate_correction', nonnegative=True),
        wait_lag=r.num('intent.wait_lag', nonnegative=True),
        wait_scale=r.num('intent.wait_scale', positive=True),
    )


class Operator:
    """
    The hand and the stylus, stepped by the caller.

    ``intent(phase)`` gives the operator's intended (position (3,), pitch) at a phase of
    the cycle (s of its nominal time); the stylus starts at rest on intent(0).
    ``pace(phase)``, if given, is a further share (0..1] of the rate the intent advances
    at (what the operator sees: :meth:`RateIntent.pace`).
    """

    def __init__(self, params: OperatorParams, intent, duration: float, pace=None):
        self.p = params
        self.intent = intent
        self.pace = pace
        self.duration = duration
        self.phase = 0.0
        self.x = np.array(intent(0.0)[0], dtype=float)
        self.v = np.zeros(3)
        self.felt = np.zeros(3)  # the motor force acting now, N
        self._forces = deque()  # (time received, force) not yet acting

    def receive(self, t: float, force) -> None:
        """Take a wrench from the teleop at time t (s); it acts from t + force_delay."""
        f = np.asarray(force, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            return  # a broken message moves nothing; the last force keeps acting
        n = math.sqrt(float(f @ f))
        if n > self.p.max_force:  # the device's amplifiers saturate
            f = f * (self.p.max_force / n)
        self._forces.append((t, f))

    def step(self, t: float, dt: float, advance: bool = True) -> tuple:
        """
        Move the stylus by dt (s) at time t; return (position (3,), pitch) of the stylus.

        ``advance`` False keeps the intent where it is (waiting for the loop to close).
        """
        while self._forces and self._forces[0][0] + self.p.force_delay <= t:
            self.felt = self._forces.popleft()[1]
        if advance:
            rate = 1.0 / (1.0 + math.sqrt(float(self.felt @ self.felt)) / self.p.slow_force)
            if self.pace is not None:
                rate *= self.pace(self.phase)
            self.phase = min(self.phase + rate * dt, self.duration)
        x_i, pitch = self.intent(self.phase)
        p = self.p
        a = (self.felt + p.stiffness * (np.asarray(x_i) - self.x) - p.damping * self.v) / p.mass
        self.v = self.v + a * dt
        self.x = self.x + self.v * dt
        return self.x.copy(), float(pitch)

    @property
    def done(self) -> bool:
        return self.phase >= self.duration


class PositionIntent:
    """
    The operator's intended stylus point in position mode.

    The cycle's, in device space (cycle_in_device_space): (position (3,) m, pitch
    rad) at a phase (s), tabulated every STEP of the phase and interpolated linearly.
    The hand asks for it at 1 kHz, and numpy on one phase at a time costs twenty times
    the rest of the hand, enough to starve the player on a loaded 2-core machine; over
    1 ms of a minimum-jerk cycle the straight line is within a micrometre of the curve.
    """

    STEP = 1e-3  # s

    def __init__(self, teleop_params, cycle):
        n = max(2, math.ceil(cycle.duration / self.STEP) + 1)
        self.h, self.end, self.last = cycle.duration / (n - 1), cycle.duration, n - 2
        pos, pitch = cycle_in_device_space(teleop_params, cycle,
                                           np.linspace(0.0, cycle.duration, n))
        self.rows = np.column_stack([pos, pitch]).tolist()

    def __call__(self, phase: float) -> tuple:
        u = min(max(phase, 0.0), self.end) / self.h
        k = min(int(u), self.last)
        w = u - k
        x = [a + w * (b - a) for a, b in zip(self.rows[k], self.rows[k + 1])]
        return np.array(x[:3]), x[3]


class StepIntent:
    """
    A step of the operator's intended stylus point, for stability tests.

    The stylus held at the cycle's start (where the teleop anchors, as
    cycle_in_device_space), then from phase ``at`` (s) on, ``step`` (m, device axes)
    away from it; the intent is over at phase ``duration`` (s).  What the stylus does
    once settled is the loop's own motion: a hand holding still feels nothing else.
    """

    STEP = (0.0, 0.01, -0.005)  # m: 1 cm up, 5 mm out at the stylus

    def __init__(self, teleop_params, cycle, step=STEP, at: float = 0.5,
                 duration: float = 8.0):
        pos, pitch = cycle_in_device_space(teleop_params, cycle, 0.0)
        start = np.asarray(pos, dtype=float)
        self.before = (start, float(pitch))
        self.after = (start + np.asarray(step, dtype=float), float(pitch))
        self.at, self.duration = at, duration

    def __call__(self, phase: float) -> tuple:
        return self.after if phase > self.at else self.before


class BucketWatcher:
    """
    The operator's eyes on the bucket: what they see of it, and the pace they keep.

    An operator who steers by sight moves on at the cycle's pace while the bucket keeps
    up and waits for one that falls behind (:meth:`pace`), in every stylus mode: through
    a link's delay, the move-and-wait of operators who see their machine late.
    """

    def __init__(self, cycle, operator: OperatorParams):
        self.cycle = cycle
        self.wait = (operator.wait_lag, operator.wait_scale)
        self.seen = None  # the bucket, machine axes (swing, height, reach, phi)
        self.seen_tip = None  # its tip (3,) m
        self._at = (None, None)  # (phase, the cycle's (q, q_dot) there)

    def see(self, target) -> None:
        """Take what the operator sees of the bucket: (swing rad, height m, reach m, phi rad)."""
        t = np.asarray(target, dtype=float)
        if t.shape == (4,) and np.all(np.isfinite(t)):
            self.seen, self.seen_tip = t, target_to_pose(t)[0]

    def _cycle_at(self, phase: float) -> tuple:
        """
        Return the cycle's (q, q_dot) at phase (Trajectory.rzps), kept for the next call.

        The operator asks the pace at the phase it asked the intent at the step before:
        at 1 kHz, computing it twice cost a third of the operator's step.
        """
        if phase != self._at[0]:
            self._at = (phase, self.cycle.rzps(phase))
        return self._at[1]

    def pace(self, phase: float) -> float:
        """
        Return the share of the cycle's pace the operator keeps at phase (s).

        1 while the bucket seen is within wait_lag (m) of the cycle's point at phase,
        1 / (1 + (lag - wait_lag) / wait_scale) when it lags more: the operator moves on
        at the cycle's pace while the bucket keeps up, and waits for one held back (the
        soil, the pump shared out, a link's delay) instead of steering past it.
        """
        if self.seen is None:
            return 1.0
        lag = math.dist(self.seen_tip, self.cycle.tip(self._cycle_at(phase)[0]))
        lo, scale = self.wait
        return 1.0 / (1.0 + max(lag - lo, 0.0) / scale)


class RateIntent(BucketWatcher):
    """
    The operator's intended stylus point in rate mode, watching the bucket.

    The teleop (core, rate mode) moves its target at rate_gain per metre of the stylus'
    offset from its anchor beyond the dead band.  The operator asks the cycle's rate in
    the machine's axes plus rate_correction times the bucket's lag behind the cycle's
    point (what they see, :meth:`see`), and holds the stylus off its rest point (the
    cycle's start in device space, where the teleop anchors) by what asks that: the
    offset in device axes, pushed out past the dead band (ramped in over the first 2 mm
    of it, so that a rate near zero does not make the hand jump across the band).
    """

    RAMP = 0.002  # m

    def __init__(self, teleop_params, cycle, operator: OperatorParams):
        super().__init__(cycle, operator)
        self.p, self.k = teleop_params, operator.rate_correction
        self.sign = np.array(AXIS_SIGN)
        pos, pitch = cycle_in_device_space(teleop_params, cycle, 0.0)
        self.rest = (np.asarray(pos, dtype=float), float(pitch))

    def __call__(self, phase: float) -> tuple:
        (r, z, phi, sw), (rd, zd, phid, swd) = (np.asarray(v) for v in self._cycle_at(phase))
        rate = np.array([swd, zd, rd, phid])
        if self.seen is not None:
            rate = rate + self.k * (np.array([sw, z, r, phi]) - self.seen)
        off = self.sign * rate / self.p.rate_gain  # beyond the dead band, device axes
        n = math.sqrt(float(off[:3] @ off[:3]))
        band = self.p.rate_dead_band * min(n / self.RAMP, 1.0)
        pos = off[:3] * ((n + band) / n) if n > 0 else off[:3]
        return self.rest[0] + pos, self.rest[1] + float(off[3])


class HybridIntent(RateIntent):
    """
    The operator's intended stylus point in hybrid mode, watching the bucket.

    The arm's plane by position (:class:`PositionIntent`'s height, reach and pitch) and
    the swing by rate (:class:`RateIntent`'s, on the device's x alone): the stylus held
    off its rest point's x by what asks the cycle's swing rate plus a correction toward
    the swing it should be at, pushed out past the dead band.
    """

    def __init__(self, teleop_params, cycle, operator: OperatorParams):
        super().__init__(teleop_params, cycle, operator)
        self.position = PositionIntent(teleop_params, cycle)

    def __call__(self, phase: float) -> tuple:
        (_, _, _, sw), (_, _, _, swd) = self._cycle_at(phase)
        rate = float(swd)
        if self.seen is not None:
            rate += self.k * (float(sw) - self.seen[0])
        off = AXIS_SIGN[0] * rate / self.p.rate_gain  # beyond the dead band
        band = self.p.rate_dead_band * min(abs(off) / self.RAMP, 1.0)
        pos, pitch = self.position(phase)
        pos = pos.copy()
        pos[0] = self.rest[0][0] + off + math.copysign(band, off)
        return pos, pitch


def simulated_operator(params: OperatorParams, teleop_params, cycle, mode: str, intent=None,
                       duration: float | None = None) -> tuple:
    """
    Return (Operator, its BucketWatcher or None): the hand on the stylus in a stylus mode.

    Rate and hybrid mode: a RateIntent or HybridIntent of teleop_params (in that mode),
    which watches the bucket.  Position mode: intent played as it is (a StepIntent), or
    without one the cycle's stylus poses by an operator who watches the bucket.
    duration (s): the intent's, default the cycle's.
    """
    watching = None
    if mode != 'position':
        watching = intent = (RateIntent if mode == 'rate' else HybridIntent)(
            teleop_params, cycle, params)
    elif intent is None:
        intent, watching = PositionIntent(teleop_params, cycle), BucketWatcher(cycle, params)
    operator = Operator(params, intent, cycle.duration if duration is None else duration,
                        None if watching is None else watching.pace)
    return operator, watching
