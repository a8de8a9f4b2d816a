"""``ros2 run backhoe_teleop haptic_player``: an operator stand-in for demos and tests.

Publishes /haptic/pose and /haptic/enable at ``rate`` (1 kHz) following the report's
desired digging trajectory (backhoe_kinematics.trajectory: reach out, plunge, drag,
curl, lift, swing, dump, swing back, return), converted to device space with the
inverse of the teleop mapping (centred on the cycle's start, where the machine rests).
It holds the start pose, deadman pressed, until the node ``wait_for`` (default teleop;
'' for nobody) subscribes both topics -- discovery can take seconds on a busy machine,
and a teleop that anchored mid-cycle would follow it offset -- then ``start_delay`` s
more, and plays.  After the cycle it keeps the last pose for ``linger`` s, releases the
deadman and, with ``loop`` false, stops publishing.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from std_msgs.msg import Bool

from backhoe_kinematics.rosutil import spin_node
from backhoe_kinematics.trajectory import digging_cycle

from .core import load_teleop_params, machine_to_device


def cycle_in_device_space(params, cycle, t):
    """Device positions (…, 3) and pitches (…) that make the teleop follow the cycle
    when it anchors on the cycle's first waypoint."""
    p, phi, _ = cycle.sample(t)
    swing = np.arctan2(p[..., 1], p[..., 0])
    reach = np.hypot(p[..., 0], p[..., 1])
    target = np.stack([swing, p[..., 2], reach, phi], axis=-1)
    p0, phi0, _ = cycle.sample(0.0)
    start = np.array([0.0, p0[2], math.hypot(p0[0], p0[1]), phi0])
    start_dev, start_pitch = machine_to_device(params, start - params.centre)
    dev = (target - start) / params.scale
    pos = np.stack([dev[..., 0], dev[..., 1], -dev[..., 2]], axis=-1) + start_dev
    return pos, dev[..., 3] + start_pitch


class HapticPlayer(Node):
    def __init__(self, **kwargs):
        super().__init__("haptic_player", **kwargs)
        self.declare_parameter("teleop", "touch_jd47")
        self.declare_parameter("rate", 1000.0)  # Hz
        self.declare_parameter("start_delay", 1.0)  # s of the start pose, enabled, before the cycle
        self.declare_parameter("linger", 1.0)  # s at the end pose before releasing the deadman
        self.declare_parameter("loop", False)
        self.declare_parameter("frame_id", "haptic_device")
        self.declare_parameter("wait_for", "teleop")  # node that must hear the stylus first
        self.declare_parameter("wait_timeout", 30.0)  # s; then it plays anyway, with a warning
        p = lambda n: self.get_parameter(n).value  # noqa: E731
        self.params = load_teleop_params(p("teleop"))
        self.cycle = digging_cycle()
        self.delay, self.linger, self.loop = float(p("start_delay")), float(p("linger")), bool(p("loop"))
        self.frame_id = p("frame_id")
        self.pub_pose = self.create_publisher(PoseStamped, "/haptic/pose", 10)
        self.pub_enable = self.create_publisher(Bool, "/haptic/enable", 10)
        self.wait_for, self.wait_until = str(p("wait_for")), time.monotonic() + float(p("wait_timeout"))
        self.listening = not self.wait_for
        self.next_check = 0.0
        self.t0 = time.monotonic()
        self.done = False
        self.create_timer(1.0 / float(p("rate")), self.tick)
        self.get_logger().info(f"playing the digging cycle ({self.cycle.duration:.1f} s)")
        pos, _ = cycle_in_device_space(self.params, self.cycle, np.linspace(0.0, self.cycle.duration, 1000))
        if np.any(np.abs(pos) > self.params.workspace / 2 + 1e-9):
            self.get_logger().warning("the cycle leaves the device's workspace with this mapping: "
                                      "a real stylus could not follow it")

    def heard(self) -> bool:
        """Whether the node wait_for subscribes both /haptic/pose and /haptic/enable."""
        return all(any(i.node_name == self.wait_for for i in self.get_subscriptions_info_by_topic(pub.topic_name))
                   for pub in (self.pub_pose, self.pub_enable))

    def tick(self) -> None:
        if self.done:
            return
        now = time.monotonic()
        if not self.listening and now >= self.next_check:  # a graph query, 10 times a second
            self.next_check = now + 0.1
            self.listening = self.heard()
            if not self.listening and now > self.wait_until:
                self.get_logger().warning(f"no {self.wait_for} subscribes the stylus: playing anyway")
                self.listening = True
            if self.listening:
                self.t0 = now  # start_delay counts from here
        if not self.listening:
            self.t0 = now  # hold the start pose
        t = now - self.t0 - self.delay
        total = self.cycle.duration + self.linger
        if t > total:
            if self.loop:
                self.t0 = time.monotonic() - self.delay
                t = 0.0
            else:
                self.pub_enable.publish(Bool(data=False))
                self.done = True
                self.get_logger().info("cycle done; deadman released")
                return
        pos, pitch = cycle_in_device_space(self.params, self.cycle, min(max(t, 0.0), self.cycle.duration))
        msg = PoseStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in pos)
        msg.pose.orientation.x = math.sin(float(pitch) / 2.0)  # rotation about device x
        msg.pose.orientation.w = math.cos(float(pitch) / 2.0)
        self.pub_enable.publish(Bool(data=True))
        self.pub_pose.publish(msg)


def main(args=None) -> int:
    return spin_node(HapticPlayer, "haptic_player", args, until=lambda node: node.done)


if __name__ == "__main__":
    sys.exit(main())
