"""
The hold rules: when the machine holds, and what a reading's age is.

ROS-free; :class:`backhoe_teleop.core.Teleop` holds on each (the setpoints the measured
lengths, no force).  Times in s, on the teleop's clock.
"""
from __future__ import annotations

import math

from .params import STYLUS_MODES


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


def machine_problem(params, t: float, state, state_time):
    """
    Return (the reading's age at t, s; why the machine's state holds, or None; lost).

    Lost (older than state_lost_timeout, or none ever): no setpoints at all, and the
    loop resumes only on the deadman's next press.  Too old (state_timeout): the last
    setpoints.
    """
    age = math.inf if state is None or state_time is None else t - state_time
    if age > params.state_lost_timeout:
        return age, 'no cylinder state' if state is None else 'cylinder state lost', True
    if age > params.state_timeout:
        return age, 'cylinder state too old', False
    return age, None, False


def operator_problem(state_lost: bool, enable: bool, estop: bool):
    """
    Return (why the operator's side holds, or None; state_lost as it is now).

    The estop; after a lost machine, until the deadman is released and pressed again;
    the deadman released.
    """
    if state_lost and not enable:
        state_lost = False  # released: the next press drives again
    if estop:
        return 'estop', state_lost
    if state_lost:
        return 'cylinder state was lost: press the deadman again', state_lost
    if not enable:
        return 'deadman released', state_lost
    return None, state_lost


def pose_problem(params, t: float, pose, pose_time, last_device):
    """
    Return why a device pose cannot drive, or None.

    Not a stylus mode; none; older than pose_timeout; NaN; more than max_pose_step from
    the last pose that drove (last_device, (3,) m, or None).
    """
    if params.mode not in STYLUS_MODES:
        return f'{params.mode} mode: the stylus drives nothing'
    if pose is None or pose_time is None:
        return 'no device pose'
    if t - pose_time > params.pose_timeout:
        return 'device pose too old'
    if not (all(map(math.isfinite, pose[0])) and math.isfinite(pose[1])):
        return 'device pose is NaN'
    if last_device is not None and math.dist(last_device, pose[0]) > params.max_pose_step:
        return 'device pose jumped'
    return None
