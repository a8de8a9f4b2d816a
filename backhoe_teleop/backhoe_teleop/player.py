"""
``ros2 run backhoe_teleop haptic_player``: an operator stand-in for demos and tests.

Publishes haptic/pose at ``rate`` (1 kHz) and haptic/enable, the deadman's state, at 100 Hz
and at once when it changes (as a driver's button events: not a second message with each
pose, which would double the teleop's callbacks at the device's rate) for the report's
desired digging trajectory (backhoe_kinematics.trajectory: reach out, plunge, drag, curl, lift,
swing, dump, swing back, return), converted to device space with the inverse of the
teleop mapping (centred on the cycle's start, where the machine rests).  With an
``operator`` file (default ``operator_touch``) the loop is closed: the cycle is the
operator's intent, and the pose published is that of a stylus moved by the hand and by
the teleop's force (haptic/force_feedback), as backhoe_teleop.hand models them; the
operator slows down against the force felt, and watches the bucket
(backhoe/bucket/state, the kinematics node's) and waits for one that falls behind
(BucketWatcher).  ``operator`` '' plays the cycle's poses as they are (open loop).
``mode`` rate (the teleop in rate mode too): the operator holds the stylus off its rest
point by the rate the cycle asks plus a correction toward it
(backhoe_teleop.hand.RateIntent); ``mode`` hybrid the same for the swing alone, the
arm's plane by position (HybridIntent).  Both need the operator.  ``force_delay`` (s,
>= 0) replaces the operator file's delay from the teleop's force to the device's motor
(the DDS hop comes on top).
It holds the start pose, deadman pressed, until the loop is closed: the nodes
``wait_for`` (default teleop; comma-separated; '' for nobody) subscribe both topics and
the teleop sends targets (backhoe/teleop/target: it has the machine's state and has anchored on
this pose).  Discovery can take seconds on a busy machine and the simulator longer on a
first start; a teleop that anchored mid-cycle would follow it offset.  Then it waits
``start_delay`` s more and plays.  Not closed within ``wait_timeout`` s: it gives up,
exit 1.  After the cycle it keeps the last pose for ``linger`` s, releases the deadman
and, with ``loop`` false, stops publishing.  While playing it publishes, at 100 Hz, the
operator's intent: the cycle's tip at the phase they are at (backhoe/operator/intent,
BucketState), so that ``metrics`` can put the tip against it.  ``play`` step: the
operator's intent is a step instead (backhoe_teleop.hand.StepIntent) and no intent is
published; ``stiffness`` sets the hand's grip: a stability test across processes.
"""
from __future__ import annotations

from dataclasses import replace
import math
import sys
import time

from backhoe_interfaces.msg import BucketState
from backhoe_kinematics.trajectory import digging_cycle
from backhoe_ros.endpoints import polled, queued
from backhoe_ros.names import (BUCKET_STATE, FORCE_FEEDBACK, HAPTIC_ENABLE, HAPTIC_POSE,
                               OPERATOR_INTENT, TELEOP_TARGET)
from backhoe_ros.parameters import NodeSchema, Param
from backhoe_ros.spin import spin_node
from geometry_msgs.msg import PoseStamped, WrenchStamped
import numpy as np
from rclpy.node import Node
from std_msgs.msg import Bool

from .hand import (cycle_in_device_space, load_operator_params, PositionIntent,
                   simulated_operator, StepIntent)
from .mapping import pose_to_target, stylus_orientation, to_device, to_driver
from .params import load_teleop_params, STYLUS_MODES

SUBSTEP = 1e-3  # s: the hand and stylus are integrated at 1 kHz whatever the timer does
DEPTH = 100  # messages of a topic taken between two ticks at most: 0.1 s of forces at 1 kHz
SCHEMA = NodeSchema(
    'haptic_player', 'backhoe_teleop haptic_player',
    "A stand-in for the stylus and the hand on it: plays the report's digging cycle as "
    'stylus poses with the deadman pressed, feeling the force fed back through a simulated '
    "hand (operator:='' plays it open loop); in rate or hybrid mode it watches the bucket.",
    parameters=(
        Param('teleop', 'touch_jd47', 'teleop parameter file the mapping is taken from'),
        Param('rate', 1000.0, 'rate of the stylus poses', 'Hz', 1.0, 10000.0),
        Param('start_delay', 1.0, 'start pose, enabled, before the cycle', 's', 0.0, 60.0),
        Param('linger', 1.0, 'end pose before the deadman is released', 's', 0.0, 60.0),
        Param('loop', False, 'play the cycle again and again'),
        Param('frame_id', 'haptic_device', 'frame of the stylus poses'),
        Param('wait_for', 'teleop', 'node that must subscribe the stylus first, or several, '
              "comma-separated ('' for nobody)"),
        Param('wait_timeout', 300.0, 'longest wait for the teleop to engage, then exit 1', 's',
              0.0, 3600.0),
        Param('operator', 'operator_touch', 'operator parameter file: the loop is closed '
              "through a simulated hand ('' plays the cycle open loop)"),
        Param('mode', '', "the teleop's mapping mode the operator plays in, "
              f"{', '.join(STYLUS_MODES)} ('' for the teleop file's)"),
        Param('force_delay', -1.0, "the teleop's force to the device's motor (< 0: the "
              "operator file's device.force_delay)", 's', -1.0, 1.0),
        Param('play', 'cycle', "the operator's intent: cycle (the report's digging cycle) or "
              'step (the start pose, then 1 cm up and 5 mm out from 0.5 s on, held to 8 s: '
              'for stability tests; position mode, with an operator)'),
        Param('stiffness', 0.0, "the hand's grip (0: the operator file's hand.stiffness)",
              'N/m', 0.0, 100000.0),
    ),
    publishes=(HAPTIC_POSE, HAPTIC_ENABLE, OPERATOR_INTENT),
    subscribes=(TELEOP_TARGET, (FORCE_FEEDBACK, 'with an operator'),
                (BUCKET_STATE, 'with an operator playing the cycle')))


class HapticPlayer(Node):
    def __init__(self, **kwargs):
        super().__init__('haptic_player', **kwargs)

        def fixed(name):
            return SCHEMA.declare(self, name)

        self.params = load_teleop_params(fixed('teleop'))
        rate = fixed('rate')
        self.delay = fixed('start_delay')
        self.linger = fixed('linger')
        self.loop = fixed('loop')
        self.frame_id = fixed('frame_id')
        self.wait_for = [n.strip() for n in fixed('wait_for').split(',') if n.strip()]
        self.wait_timeout = fixed('wait_timeout')
        self.axes = self.params.device_axes.tolist()  # published in the driver's axes
        self.cycle = digging_cycle()
        operator = fixed('operator')
        mode = fixed('mode') or self.params.mode
        if mode not in STYLUS_MODES:
            raise ValueError(f'mode {mode!r}: one of {list(STYLUS_MODES)} (a hand on a stylus)')
        if mode != 'position' and not operator:
            raise ValueError(f'mode {mode} needs an operator: open loop plays positions')
        self.operator = self.watching = None
        # With the SingleThreadedExecutor every subscription is taken at the tick
        # (endpoints.polled): each message would wake it, hundreds of times a second, for
        # microseconds of work.  The EventsExecutor hands each to its callback at once.
        self.polled = polled()
        self.sub_bucket = self.sub_force = None
        self.play = fixed('play')
        if self.play not in ('cycle', 'step'):
            raise ValueError(f'play {self.play!r}: cycle or step')
        if self.play == 'step':
            if mode != 'position' or not operator:
                raise ValueError('play step is a hand holding still in position mode: it '
                                 'needs an operator and mode position')
            self.intent = StepIntent(self.params, self.cycle)
        else:
            self.intent = PositionIntent(self.params, self.cycle)  # the cycle's stylus poses
        delay, stiffness = fixed('force_delay'), fixed('stiffness')
        if operator:
            self._close_the_loop(operator, mode, delay, stiffness)
        self.last_tick = None
        self.finished_at = None  # when the cycle's end was reached (closed loop)
        self.pub_pose = self.create_publisher(PoseStamped, HAPTIC_POSE.name, 10)
        self.pub_enable = self.create_publisher(Bool, HAPTIC_ENABLE.name, 10)
        # What the operator means the bucket to do, at 100 Hz, for metrics' tip vs intent.
        self.pub_intent = self.create_publisher(BucketState, OPERATOR_INTENT.name, 10)
        self._intent = BucketState()
        self._intent.header.frame_id = 'backhoe_base'
        self.next_intent = self.next_enable = 0.0
        self.engaged = False  # a target from the teleop heard: it has anchored
        self.sub_target = self.create_subscription(
            BucketState, TELEOP_TARGET.name, self._on_target, 10, callback_group=self.polled)
        self.wait_until = time.monotonic() + self.wait_timeout
        self.exit_code = 0
        self.listening = not self.wait_for
        self.next_check = 0.0
        self.t0 = time.monotonic()
        self.done = False
        self.create_timer(1.0 / rate, self.tick)
        self.get_logger().info(f'playing the digging cycle ({self.cycle.duration:.1f} s)'
                               if self.play == 'cycle' else 'playing a step of the intent')
        every = np.linspace(0.0, self.cycle.duration, 1000)
        pos, _ = cycle_in_device_space(self.params, self.cycle, every)
        if np.any(np.abs(pos) > self.params.workspace / 2 + 1e-9):
            self.get_logger().warning("the cycle leaves the device's workspace with this mapping: "
                                      'a real stylus could not follow it')

    def _close_the_loop(self, operator: str, mode: str, delay: float, stiffness: float) -> None:
        """
        Put a simulated hand on the stylus (operator: its file), feeling the force fed back.

        An operator playing the cycle also watches the bucket; delay (s, >= 0) replaces
        the operator file's force delay, stiffness (N/m, > 0) its hand's.
        """
        op = load_operator_params(operator)
        if delay >= 0:
            op = replace(op, force_delay=delay)
        if stiffness > 0:
            op = replace(op, stiffness=stiffness)
        if mode != 'position':
            self.params = replace(self.params, mode=mode)
        step = self.play == 'step'
        self.operator, self.watching = simulated_operator(
            op, self.params, self.cycle, mode, self.intent if step else None,
            self.intent.duration if step else None)
        if self.watching is not None:
            self.sub_bucket = self.create_subscription(
                BucketState, BUCKET_STATE.name, self._on_bucket, DEPTH,
                callback_group=self.polled)
        self.sub_force = self.create_subscription(
            WrenchStamped, FORCE_FEEDBACK.name, self._on_force, DEPTH,
            callback_group=self.polled)

    def _on_bucket(self, msg: BucketState) -> None:
        """Let the operator see the bucket, in the machine's axes (swing, height, reach, phi)."""
        p = msg.tip_position
        self.watching.see(pose_to_target((p.x, p.y, p.z), msg.bucket_angle))

    def _on_target(self, _msg: BucketState) -> None:
        self.engaged = True  # the teleop has anchored

    def _on_force(self, msg: WrenchStamped, received: int = 0) -> None:
        """
        Hand the teleop's force to the operator, dated when it was received.

        received: ns of the system clock rmw received it at (0: now, as it arrives); the
        device's delay counts from there.
        """
        now = time.monotonic()
        if received:
            now -= max(time.time_ns() - received, 0) * 1e-9
        f = msg.wrench.force
        self.operator.receive(now, to_device(self.axes, (f.x, f.y, f.z)))

    def take(self) -> None:
        """Take what came since the last tick (polled)."""
        for msg in queued(self.sub_target, 10):
            self._on_target(msg)
        if self.sub_bucket is not None:
            for msg in queued(self.sub_bucket, DEPTH):
                self._on_bucket(msg)
        if self.sub_force is not None:
            for msg, info in queued(self.sub_force, DEPTH, info=True):
                self._on_force(msg, info.get('received_timestamp') or 0)

    def publish_intent(self, stamp, phase: float) -> None:
        """Publish the operator's intended bucket tip: the cycle's at their phase."""
        tip, phi, _ = self.cycle.sample(phase)
        m = self._intent
        m.header.stamp = stamp
        m.tip_position.x, m.tip_position.y, m.tip_position.z = (float(v) for v in tip)
        m.bucket_angle = float(phi)
        self.pub_intent.publish(m)

    def heard(self) -> bool:
        """Whether the nodes wait_for subscribe both haptic/pose and haptic/enable."""
        return all(any(i.node_name == name
                       for i in self.get_subscriptions_info_by_topic(pub.topic_name))
                   for pub in (self.pub_pose, self.pub_enable) for name in self.wait_for)

    def move_stylus(self, now: float, advance: bool) -> tuple:
        """Integrate the hand and stylus up to now, in steps of at most SUBSTEP."""
        dt = 0.0 if self.last_tick is None else min(now - self.last_tick, 0.05)
        self.last_tick = now
        n = max(1, math.ceil(dt / SUBSTEP - 1e-9))
        for k in range(n):
            pos, pitch = self.operator.step(now - (n - 1 - k) * dt / n, dt / n, advance)
        return pos, pitch

    def end_of_cycle(self, now: float) -> bool:
        """After the cycle and the linger: again (loop), or release the deadman and stop."""
        if self.loop:
            self.t0 = now - self.delay
            self.finished_at = None
            if self.operator is not None:
                self.operator.phase = 0.0
            return False
        self.pub_enable.publish(Bool(data=False))
        self.done = True
        self.get_logger().info('cycle done; deadman released')
        return True

    def tick(self) -> None:
        if self.done:
            return
        now = time.monotonic()
        self.take()
        if not self.listening and now >= self.next_check:  # a graph query, 10 times a second
            self.next_check = now + 0.1
            self.listening = self.engaged and self.heard()
            if not self.listening and now > self.wait_until:
                self.get_logger().error(
                    f'{", ".join(self.wait_for)} did not engage within {self.wait_timeout:g} s '
                    f'(subscribed: {self.heard()}, targets heard: {self.engaged}): giving up')
                self.exit_code, self.done = 1, True
                return
            if self.listening:
                self.get_logger().info(f'{", ".join(self.wait_for)} engaged: playing')
                self.t0 = now  # start_delay counts from here
        if not self.listening:
            self.t0 = now  # hold the start pose
        if self.operator is None:
            t = now - self.t0 - self.delay
            if t > self.cycle.duration + self.linger:
                if self.end_of_cycle(now):
                    return
                t = 0.0  # on repeat: the cycle's start again, at once
            phase = min(max(t, 0.0), self.cycle.duration)
            pos, pitch = self.intent(phase)
        else:
            pos, pitch = self.move_stylus(now, now - self.t0 >= self.delay)
            phase = self.operator.phase
            if self.operator.done:
                self.finished_at = self.finished_at or now
                if now - self.finished_at > self.linger and self.end_of_cycle(now):
                    return
        stamp = self.get_clock().now().to_msg()
        if self.listening and now >= self.next_intent and self.play == 'cycle':
            self.next_intent = now + 0.01
            self.publish_intent(stamp, phase)
        msg = PoseStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = self.frame_id
        p, q = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = to_driver(self.axes, [float(v) for v in pos])
        q.x, q.y, q.z, q.w = stylus_orientation(self.axes, float(pitch))
        if now >= self.next_enable:
            self.next_enable = now + 0.01
            self.pub_enable.publish(Bool(data=True))
        self.pub_pose.publish(msg)


def main(args=None) -> int:
    return spin_node(HapticPlayer, 'haptic_player', args, until=lambda node: node.done)


if __name__ == '__main__':
    sys.exit(main())
