"""
``ros2 run backhoe_teleop teleop``: the operator's stylus drives the backhoe.

Subscribes haptic/pose (PoseStamped, m, in the frame ``device_frame``: a pose in another
is refused, the machine holds and /diagnostics names the frame), the deadman
(``deadman_topic``, default haptic/enable: a Bool, or with ``deadman_button`` >= 0 that
button of a sensor_msgs/Joy), backhoe/estop (Bool), backhoe/cylinders/state
(CylinderState).  A real device's driver plugs in by remapping (haptic/pose:=phantom/pose,
haptic/force_feedback:=...) and these two parameters; a driver whose axes are not the
Touch's, by a rotation in the teleop file (device.axes).  For every device pose
publishes backhoe/cylinders/command (CylinderCommand) and haptic/force_feedback
(WrenchStamped, the driver's frame and axes), and at most target_rate times a second (default
100 Hz, for plots) backhoe/teleop/target (BucketState: the target sent) and
backhoe/teleop/soil_force (WrenchStamped, as the force: its soil's part); a 100 Hz
timer keeps holding when the poses stop.  /diagnostics says why it holds.  All of the
control is :class:`backhoe_teleop.core.Teleop`.  The tunables (mode, scale,
digging_scale, wall_stiffness, wall_damping, speed_limit, and the design grade:
grade.enabled, grade.height, grade.slope) start from the parameter file and can be set
while it runs; a bad value is refused with its reason and changes nothing.  With a grade
on, backhoe/teleop/grade (visualization_msgs/Marker, latched) draws it for RViz.  The
1 kHz messages (the pose in, the command and the force out) are taken and sent as CDR
bytes (:mod:`backhoe_ros.cdr`), the rest as messages.

With ``mode:=levers`` a gamepad drives instead, the way the machine's valve levers do:
sensor_msgs/Joy on ``joy`` (as joy_node publishes it; remap it for another), one stick
axis a function, in the pattern ``lever_pattern`` (iso, sae or a file's path,
:mod:`backhoe_teleop.levers`).  The stylus' poses then drive nothing, the 100 Hz timer
steps the core, and the soil's force drives the pad's rumble (sensor_msgs/
JoyFeedbackArray on ``joy/set_feedback``, as joy_linux takes it) instead of a force.
``deadman_topic:=joy`` makes the deadman a button of the same Joy: ``deadman_button``,
or the pattern file's when that is -1.
"""
from __future__ import annotations

from dataclasses import replace
import math
import sys
import time

from backhoe_interfaces.msg import BucketState, CylinderCommand, CylinderState
import backhoe_kinematics as bk
from backhoe_kinematics.grade import DesignGrade
from backhoe_ros.cdr import HeaderAndDoubles, read_header_and_doubles
from backhoe_ros.diagnostics import diagnostic_array
from backhoe_ros.endpoints import queued, quiet_publisher
from backhoe_ros.names import (CYLINDER_COMMAND, CYLINDER_STATE, DIAGNOSTICS, ESTOP,
                               FORCE_FEEDBACK, GRADE, HAPTIC_ENABLE, HAPTIC_POSE, JOY,
                               JOY_FEEDBACK, STATUS_TELEOP, TELEOP_SOIL, TELEOP_TARGET)
from backhoe_ros.parameters import NodeSchema, Param
from backhoe_ros.spin import spin_node
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point, PoseStamped, WrenchStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import Joy, JoyFeedback, JoyFeedbackArray
from std_msgs.msg import Bool
from visualization_msgs.msg import Marker

from .core import Teleop
from .holds import reading_time
from .mapping import stylus_pitch, target_to_pose, to_device, to_driver
from .params import KEY, load_teleop_params

# The tunables: ROS parameter -> the TeleopParams field it sets.  Its description,
# unit, range and the rules a change must pass are the file key's (params.KEYS).
TUNABLES = {'mode': 'mode', 'scale': 'scale', 'digging_scale': 'digging_scale',
            'wall_stiffness': 'wall_stiffness', 'wall_damping': 'wall_damping',
            'speed_limit': 'speed_limit', 'lever_pattern': 'lever_pattern',
            'grade.enabled': 'grade_enabled', 'grade.height': 'grade_height',
            'grade.slope': 'grade_slope'}


def _tunable(name) -> Param:
    """Return the ROS parameter of a tunable, from its key in the teleop file."""
    k = KEY[TUNABLES[name]]
    text = k.description + ('' if k.choices is None else f', one of {list(k.choices)}')
    low, high = k.span or (None, None)
    return Param(name, None, text, k.unit, low, high, live=True,
                 default_from=f"the teleop file's `{k.key}`")


SCHEMA = NodeSchema(
    'teleop', 'backhoe_teleop teleop',
    "The haptic device's pose -> the reverse displacement analysis -> cylinder setpoints "
    "within the machine's limits, and the force back to the device: the soil's, the "
    "machine's lag, the walls and a design grade, under a passivity controller.  It holds "
    'the machine on every fault (the estop, the deadman, stale or bad input).',
    parameters=(
        Param('geometry', 'jd47', 'machine: a shipped geometry name or a .yaml path'),
        Param('teleop', 'touch_jd47', 'teleop parameter file: shipped name or .yaml path'),
        Param('target_rate', 100.0, 'rate of backhoe/teleop/target and soil_force (<= 0: '
              'every pose)', 'Hz', -1.0, 10000.0),
        *(_tunable(name) for name in TUNABLES),
        Param('device_frame', 'haptic_device', 'frame of the stylus poses; a pose in another '
              'is refused (the machine holds)'),
        Param('deadman_topic', HAPTIC_ENABLE.name, 'the deadman: a std_msgs/Bool, or a '
              f'sensor_msgs/Joy with deadman_button >= 0 or on {JOY.name}'),
        Param('deadman_button', -1, 'button of the Joy deadman (-1: the deadman is a Bool, on '
              f"{JOY.name} the lever pattern's button)", '', -1, 127),
    ),
    publishes=(CYLINDER_COMMAND, FORCE_FEEDBACK, TELEOP_TARGET, TELEOP_SOIL, GRADE, DIAGNOSTICS,
               (JOY_FEEDBACK, 'in levers mode: the rumble')),
    subscribes=(HAPTIC_POSE, (HAPTIC_ENABLE, 'the deadman, as deadman_topic says'), ESTOP,
                CYLINDER_STATE, (JOY, 'in levers mode, or as the deadman')))


GRADE_REACH = (0.8, 3.2)  # m from the swing axis: the band of the grade drawn (the arm's reach)
RUMBLE_PERIOD = 0.1  # s between two rumbles while driving the levers: a felt cue, not a force


class TeleopNode(Node):
    def __init__(self, **kwargs):
        # No QoS-event handlers on publishers or subscriptions: fewer entities in every
        # wait at 1 kHz.  (A pose stream with incompatible QoS still shows: the teleop
        # holds, "no device pose" on /diagnostics, and its publisher warns.)
        super().__init__('teleop', **kwargs)
        declare = SCHEMA.declare
        self.geom = bk.load_geometry(declare(self, 'geometry'))
        params = load_teleop_params(declare(self, 'teleop'))
        # The target and the soil force are for plots and figures: 100 Hz draws them, and
        # every publish costs the 1 kHz loop.  <= 0: with every pose.
        rate = declare(self, 'target_rate')
        values = {}
        for name, field in TUNABLES.items():
            default = getattr(params, field)
            default = default.tolist() if isinstance(default, np.ndarray) else default
            values[name] = declare(self, name, default)
        self.params = self.tuned(params, values)
        self.target_period = 1.0 / rate if rate > 0 else 0.0
        self.last_target_time = -math.inf
        self.core = Teleop(self.geom, self.params)
        self.axes = self.params.device_axes.tolist()  # the driver's axes -> the device frame
        self.add_on_set_parameters_callback(self.on_parameters)
        self.pose = self.pose_time = None
        self.enable = False
        self.estop = False
        self.state = self.state_time = None
        self.state_late = 0.0  # s: how late the last reading's stamp says it came
        self.device_frame = declare(self, 'device_frame')
        self.refused_frame = None  # the frame of the last pose, if it was refused
        self.deadman_topic = declare(self, 'deadman_topic')
        self.deadman_button = declare(self, 'deadman_button')
        self.sticks = self.sticks_time = None  # levers mode: the last Joy's axes, when
        self.last_rumble = -math.inf
        self.last_hold = 'starting'
        self.said_hold, self.said_time = 'starting', -math.inf  # on the console, when (s)
        # The passivity observer (J) and controller (N s/m), for /diagnostics: the last
        # value, the lowest and the most damping since the start.
        self.energy, self.energy_min, self.damping_max = 0.0, 0.0, 0.0
        self.pub_cmd = quiet_publisher(self, CylinderCommand, CYLINDER_COMMAND.name, 10)
        self.pub_force = quiet_publisher(self, WrenchStamped, FORCE_FEEDBACK.name, 10)
        self.pub_target = quiet_publisher(self, BucketState, TELEOP_TARGET.name, 10)
        self.pub_soil = quiet_publisher(self, WrenchStamped, TELEOP_SOIL.name, 10)
        self.pub_diag = quiet_publisher(self, DiagnosticArray, DIAGNOSTICS.name, 10)
        self.pub_grade = quiet_publisher(self, Marker, GRADE.name, QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))  # RViz sees it when it joins
        self.publish_grade()
        self._subscribe()
        # The two 1 kHz outputs go out as bytes; the 100 Hz target as a message.
        self._cmd_bytes, self._force_bytes = HeaderAndDoubles(10), HeaderAndDoubles(6)
        self._target = BucketState()
        self._target.header.frame_id = 'backhoe_base'
        self.create_timer(0.01, self.on_timer)
        self.create_timer(1.0, self.publish_diagnostics)
        self.get_logger().info(f'teleop of {self.geom.name} with {self.params.geometry} mapping, '
                               f'{self.params.mode} mode')

    def _subscribe(self) -> None:
        """Hear the stylus, the deadman, the estop, the machine, and the gamepad if it drives."""
        quiet = SubscriptionEventCallbacks(use_default_callbacks=False)

        def sub(kind, topic, cb, depth, raw=False):
            return self.create_subscription(kind, topic, cb, depth, event_callbacks=quiet,
                                            raw=raw)

        # 100 poses (0.1 s at 1 kHz) of queue: a moment's stall delays poses, loses none.
        self.sub_pose = sub(PoseStamped, HAPTIC_POSE.name, self.on_pose, 100, raw=True)
        self._sub = sub
        self._joys = {}  # topic -> its Joy subscription
        self.pub_rumble = None
        if self.deadman_button < 0 and self.deadman_topic != JOY.name:
            sub(Bool, self.deadman_topic, self.on_enable, 10)
        else:
            self.hear_joy(self.deadman_topic)
        if self.params.mode == 'levers':
            self.hear_joy(JOY.name)
        sub(Bool, ESTOP.name, self.on_estop, 10)
        sub(CylinderState, CYLINDER_STATE.name, self.on_state, 10)

    @staticmethod
    def tuned(params, values: dict):
        """
        Return params with the tunables' values; ValueError if an array has the wrong size.

        Shapes here; the rules on values are the core's (Teleop.set_params).
        """
        fields = {}
        for name, value in values.items():
            field = TUNABLES[name]
            old = getattr(params, field)
            if isinstance(old, np.ndarray):
                value = np.asarray(value, dtype=float)
                if value.shape != old.shape:
                    raise ValueError(f'{name}: expected {old.size} numbers, got {value.size}')
            fields[field] = value
        return replace(params, **fields)

    def on_parameters(self, changes) -> SetParametersResult:
        """Validate a change of the tunables and apply it whole, or refuse it whole."""
        values = {p.name: p.value for p in changes if p.name in TUNABLES}
        if not values:
            return SetParametersResult(successful=True)
        try:
            new = self.tuned(self.params, values)
            self.core.set_params(new)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.params = new
        if new.mode == 'levers':
            self.hear_joy(JOY.name)
        self.get_logger().info(f'parameters set: {values}')
        if any(name.startswith('grade.') for name in values):
            self.publish_grade()
        return SetParametersResult(successful=True)

    def publish_grade(self) -> None:
        """Draw the design grade (a band of its surface over the reach), or delete it."""
        m = Marker(ns='design_grade', id=0, type=Marker.TRIANGLE_LIST)
        m.header.frame_id = 'backhoe_base'
        m.header.stamp = self.get_clock().now().to_msg()
        p = self.params
        if not p.grade_enabled:
            m.action = Marker.DELETE
            self.pub_grade.publish(m)
            return
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 1.0
        m.color.r, m.color.g, m.color.b, m.color.a = 0.1, 0.8, 0.2, 0.5
        z = DesignGrade(p.grade_height, p.grade_slope).height_at(GRADE_REACH).tolist()
        swings = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 19)
        corners = [[Point(x=r * math.cos(a), y=r * math.sin(a), z=zr)
                    for r, zr in zip(GRADE_REACH, z)] for a in swings]
        for (a0, a1), (b0, b1) in zip(corners, corners[1:]):
            m.points += [a0, a1, b1, a0, b1, b0]
        self.pub_grade.publish(m)

    def on_enable(self, msg: Bool) -> None:
        was, self.enable = self.enable, bool(msg.data)
        if was and not self.enable:
            self.control()  # released: hold now, not at the next pose

    def hear_joy(self, topic: str) -> None:
        """Subscribe the Joys of a topic once (the levers and the deadman may share one)."""
        if topic in self._joys:
            return
        self._joys[topic] = self._sub(Joy, topic, lambda msg: self.on_joy(topic, msg), 10)
        if topic == JOY.name:
            self.pub_rumble = quiet_publisher(self, JoyFeedbackArray, JOY_FEEDBACK.name,
                                              10)

    def on_joy(self, topic: str, msg: Joy) -> None:
        """Take a Joy: the levers' axes (on JOY), the deadman (on deadman_topic)."""
        if topic == JOY.name:
            self.sticks, self.sticks_time = list(msg.axes), time.monotonic()
        if topic == self.deadman_topic:
            self.on_deadman_button(msg)

    def on_deadman_button(self, msg: Joy) -> None:
        """Take the deadman from a Joy button: 1 is pressed; a Joy without it releases."""
        b = self.deadman_button if self.deadman_button >= 0 else self.core.pattern.deadman_button
        if b >= len(msg.buttons):
            self.get_logger().error(f'deadman: the Joy has {len(msg.buttons)} buttons, no '
                                    f'button {b}: released', throttle_duration_sec=1.0)
        self.on_enable(Bool(data=b < len(msg.buttons) and msg.buttons[b] == 1))

    def on_estop(self, msg: Bool) -> None:
        self.estop = bool(msg.data)
        if self.estop:
            self.control()  # hold now, not at the next pose

    def on_state(self, msg: CylinderState) -> None:
        """Take a reading, and when it was taken (:func:`backhoe_teleop.holds.reading_time`)."""
        self.state = (np.array(msg.length), np.array(msg.force), np.array(msg.velocity))
        stamp = msg.header.stamp
        late = self.get_clock().now().nanoseconds * 1e-9 - (stamp.sec + stamp.nanosec * 1e-9)
        self.state_time = reading_time(time.monotonic(), late, self.params.prediction_horizon)
        self.state_late = max(late, 0.0)

    def on_pose(self, raw: bytes) -> None:
        """
        Answer this pose, then those queued behind it (endpoints.queued).

        A backlog after a stall drains at the cost of the answers alone, at most
        endpoints.DRAIN_MAX in all.  In levers mode poses drive nothing.
        """
        if self.params.mode == 'levers':
            return
        self.answer(raw)
        for m in queued(self.sub_pose):
            self.answer(m)

    def answer(self, raw: bytes) -> None:
        """One PoseStamped, as bytes: position (m) and orientation, then control."""
        try:
            sec, nanosec, frame, (px, py, pz, qx, qy, qz, qw) = read_header_and_doubles(raw, 7)
        except ValueError as exc:  # never die on a message: the pose goes stale and holds
            self.get_logger().error(f'unreadable /haptic/pose: {exc}', throttle_duration_sec=1.0)
            return
        if frame != self.device_frame:  # another driver's axes: never drive by them
            if self.refused_frame != frame:
                self.get_logger().error(f'refusing /haptic/pose in frame {frame!r}: the '
                                        f'device frame is {self.device_frame!r}')
            self.refused_frame = frame
            self.pose = None
        else:
            self.refused_frame = None
            self.pose = (to_device(self.axes, (px, py, pz)),
                         stylus_pitch(self.axes, (qx, qy, qz, qw)))
            self.pose_time = time.monotonic()
        self.control((sec, nanosec))

    def on_timer(self) -> None:
        now = time.monotonic()
        if (self.params.mode == 'levers' or self.pose_time is None
                or now - self.pose_time > self.params.pose_timeout):
            self.control()  # no fresh poses: keep holding (and ramping from the measured lengths)

    def control(self, stamp=None) -> None:
        """
        Run one step of the core and publish its outputs.

        They carry the stamp (sec, nanosec) of the pose they answer (now, when holding on
        the timer).
        """
        levers = self.params.mode == 'levers'
        try:
            if levers:
                out = self.core.step_levers(time.monotonic(), self.sticks, self.sticks_time,
                                            self.enable, self.estop, self.state, self.state_time,
                                            self.state_late)
            else:
                out = self.core.step(time.monotonic(), self.pose, self.pose_time, self.enable,
                                     self.estop, self.state, self.state_time, self.state_late)
        except Exception as exc:  # never die in the control loop; hold instead
            self.get_logger().error(f'teleop step failed: {exc}', throttle_duration_sec=1.0)
            self.core.anchor = None
            return
        self.energy = out.energy
        self.energy_min = min(self.energy_min, out.energy)
        self.damping_max = max(self.damping_max, out.damping)
        if stamp is None:
            stamp = self.get_clock().now().seconds_nanoseconds()
        sec, nanosec = stamp
        setpoints = None if out.length is None else out.length.tolist() + out.velocity.tolist()
        if setpoints is not None and all(map(math.isfinite, setpoints)):
            self.pub_cmd.publish(self._cmd_bytes(sec, nanosec, '', setpoints))
        now = time.monotonic()
        if levers:
            self.rumble(out, now)
        else:
            self.pub_force.publish(self._wrench_bytes(sec, nanosec, out.wrench))
        if out.target is not None and now - self.last_target_time >= self.target_period:
            self.last_target_time = now
            p, phi = target_to_pose(out.target)
            t = self._target
            t.header.stamp.sec, t.header.stamp.nanosec = sec, nanosec
            t.tip_position.x, t.tip_position.y, t.tip_position.z = p.tolist()
            t.bucket_angle = phi
            self.pub_target.publish(t)
            if out.soil is not None:
                self.pub_soil.publish(self._wrench_bytes(sec, nanosec, out.soil))
        hold = out.hold
        if self.refused_frame is not None and hold == 'no device pose':
            hold = f'device pose in frame {self.refused_frame!r}, not {self.device_frame!r}'
        if hold != self.last_hold:
            self.last_hold = hold
            self.publish_diagnostics()

    def _wrench_bytes(self, sec: int, nanosec: int, force) -> bytes:
        """Return a WrenchStamped's CDR: a force (3,) N of the device frame, driver's axes."""
        return self._force_bytes(sec, nanosec, self.device_frame,
                                 to_driver(self.axes, force.tolist()) + [0.0, 0.0, 0.0])

    def rumble(self, out, now: float) -> None:
        """
        Rumble the pad by the soil's force: its share of force.dig_max, 0 when holding.

        Both motors (joy_linux: rumble 0 and 1); at most every RUMBLE_PERIOD while driving.
        """
        if out.hold is None and now - self.last_rumble < RUMBLE_PERIOD:
            return
        if out.hold is not None and self.last_rumble == -math.inf:
            return  # nothing rumbled since the last hold: nothing to stop
        share = 0.0 if out.hold is not None or out.soil is None else min(
            math.hypot(*out.soil) / self.params.dig_max, 1.0)
        self.last_rumble = now if out.hold is None else -math.inf
        self.pub_rumble.publish(JoyFeedbackArray(array=[
            JoyFeedback(type=JoyFeedback.TYPE_RUMBLE, id=i, intensity=share) for i in (0, 1)]))

    def say_hold(self) -> None:
        """
        Say on the console what the teleop does, when that changed.

        'driving' at once (the machine moves by the stylus); a hold's reason at most once
        a second, so that reasons flapping at 1 kHz do not flood the console, and the
        latest reason is said by the next call (the 1 Hz diagnostics at the latest)
        instead of dropped: the console never shows a reason the teleop has left.
        """
        if self.last_hold == self.said_hold:
            return
        now = time.monotonic()
        if self.last_hold is None:
            self.get_logger().info('driving')
        elif now - self.said_time >= 1.0:
            self.get_logger().info(f'holding: {self.last_hold}')
            self.said_time = now
        else:
            return
        self.said_hold = self.last_hold

    def publish_diagnostics(self) -> None:
        self.say_hold()
        level = DiagnosticStatus.OK if self.last_hold is None else DiagnosticStatus.WARN
        self.pub_diag.publish(diagnostic_array(
            self.get_clock().now().to_msg(), level, STATUS_TELEOP,
            'driving' if self.last_hold is None else f'holding: {self.last_hold}',
            f'teleop/{self.geom.name}', {
                'enable': self.enable, 'estop': self.estop,
                'passivity_energy': f'{self.energy:.6f}',  # J, since the last anchor
                'passivity_energy_min': f'{self.energy_min:.6f}',  # J, since the start
                'passivity_damping_max': f'{self.damping_max:.3f}'}))  # N s/m


def main(args=None) -> int:
    return spin_node(TeleopNode, 'teleop', args)


if __name__ == '__main__':
    sys.exit(main())
