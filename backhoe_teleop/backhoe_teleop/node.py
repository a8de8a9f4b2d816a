"""``ros2 run backhoe_teleop teleop``: the operator's stylus drives the backhoe.

Subscribes /haptic/pose (PoseStamped, m), /haptic/enable (Bool, the deadman),
/backhoe/estop (Bool), /backhoe/cylinders/state (CylinderState).  For every device pose
publishes /backhoe/cylinders/command (CylinderCommand) and /haptic/force_feedback
(WrenchStamped, the device's frame), and at most target_rate times a second (default
100 Hz, for plots) /backhoe/teleop/target (BucketState: the target sent); a 100 Hz
timer keeps holding when the poses stop.  /diagnostics says why it holds.  All of the
control is :class:`backhoe_teleop.core.Teleop`.  Parameters are read at start (no
parameter services).  The 1 kHz messages (the pose in, the command and the force out)
are taken and sent as CDR bytes (:mod:`backhoe_teleop.cdr`), the rest as messages.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from backhoe_interfaces.msg import BucketState, CylinderCommand, CylinderState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from std_msgs.msg import Bool

import backhoe_kinematics as bk
from backhoe_kinematics.rosutil import diagnostic_array, queued, spin_node

from .cdr import HeaderAndDoubles, read_header_and_doubles
from .core import Teleop, load_teleop_params, target_to_pose


def stylus_pitch(x: float, y: float, z: float, w: float) -> float:
    """Rotation of the stylus about the device x axis (rad), from its quaternion."""
    return math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


class TeleopNode(Node):
    def __init__(self, **kwargs):
        # As cylinder_to_joint: parameters are read at start, so no parameter services,
        # and no QoS-event handlers on publishers or subscriptions: fewer entities in
        # every wait at 1 kHz.  (A pose stream with incompatible QoS still shows: the
        # teleop holds, "no device pose" on /diagnostics, and its publisher warns.)
        kwargs.setdefault("start_parameter_services", False)
        super().__init__("teleop", **kwargs)
        self.declare_parameter("geometry", "jd47")
        self.declare_parameter("teleop", "touch_jd47")  # parameter file name or path
        # The target is for plots: 100 Hz draws it, and every publish costs the 1 kHz loop
        # (about 0.1 ms of CPU here, most of it in DDS).  <= 0: with every pose.
        self.declare_parameter("target_rate", 100.0)
        p = lambda n: self.get_parameter(n).value  # noqa: E731
        self.geom = bk.load_geometry(p("geometry"))
        self.params = load_teleop_params(p("teleop"))
        rate = float(p("target_rate"))
        self.target_period = 1.0 / rate if rate > 0 else 0.0
        self.last_target_time = -math.inf
        self.core = Teleop(self.geom, self.params)
        self.pose = self.pose_time = None
        self.enable = False
        self.estop = False
        self.state = self.state_time = None
        self.device_frame = "haptic_device"
        self.last_hold = "starting"
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        pub = lambda kind, topic: self.create_publisher(kind, topic, 10, event_callbacks=quiet)  # noqa: E731
        self.pub_cmd = pub(CylinderCommand, "/backhoe/cylinders/command")
        self.pub_force = pub(WrenchStamped, "/haptic/force_feedback")
        self.pub_target = pub(BucketState, "/backhoe/teleop/target")
        self.pub_diag = pub(DiagnosticArray, "/diagnostics")
        # 100 poses (0.1 s at 1 kHz) of queue: a moment's stall delays poses, loses none.
        sub_quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
        sub = lambda kind, topic, cb, depth, raw=False: self.create_subscription(  # noqa: E731
            kind, topic, cb, depth, event_callbacks=sub_quiet, raw=raw)
        self.sub_pose = sub(PoseStamped, "/haptic/pose", self.on_pose, 100, raw=True)
        sub(Bool, "/haptic/enable", self.on_enable, 10)
        sub(Bool, "/backhoe/estop", self.on_estop, 10)
        sub(CylinderState, "/backhoe/cylinders/state", self.on_state, 10)
        # The two 1 kHz outputs go out as bytes; the 100 Hz target as a message.
        self._cmd_bytes, self._force_bytes = HeaderAndDoubles(10), HeaderAndDoubles(6)
        self._target = BucketState()
        self._target.header.frame_id = "backhoe_base"
        self.create_timer(0.01, self.on_timer)
        self.create_timer(1.0, self.publish_diagnostics)
        self.get_logger().info(f"teleop of {self.geom.name} with {self.params.geometry} mapping, "
                               f"{self.params.mode} mode")

    def on_enable(self, msg: Bool) -> None:
        was, self.enable = self.enable, bool(msg.data)
        if was and not self.enable:
            self.control()  # released: hold now, not at the next pose

    def on_estop(self, msg: Bool) -> None:
        self.estop = bool(msg.data)
        if self.estop:
            self.control()  # hold now, not at the next pose

    def on_state(self, msg: CylinderState) -> None:
        self.state = (np.array(msg.length), np.array(msg.force))
        self.state_time = time.monotonic()

    def on_pose(self, raw: bytes) -> None:
        """Answer this pose, then those queued behind it (rosutil.queued: a backlog after
        a stall drains at the cost of the answers alone), at most rosutil.DRAIN_MAX in all."""
        self.answer(raw)
        for m in queued(self.sub_pose):
            self.answer(m)

    def answer(self, raw: bytes) -> None:
        """One PoseStamped, as bytes: position (m) and orientation, then control."""
        try:
            sec, nanosec, frame, (px, py, pz, qx, qy, qz, qw) = read_header_and_doubles(raw, 7)
        except ValueError as exc:  # never die on a message: the pose goes stale and holds
            self.get_logger().error(f"unreadable /haptic/pose: {exc}", throttle_duration_sec=1.0)
            return
        self.pose = ((px, py, pz), stylus_pitch(qx, qy, qz, qw))
        self.pose_time = time.monotonic()
        self.device_frame = frame or self.device_frame
        self.control((sec, nanosec))

    def on_timer(self) -> None:
        now = time.monotonic()
        if self.pose_time is None or now - self.pose_time > self.params.pose_timeout:
            self.control()  # no fresh poses: keep holding (and ramping from the measured lengths)

    def control(self, stamp=None) -> None:
        """One step of the core; outputs carry the stamp (sec, nanosec) of the pose they
        answer (now, when holding on the timer)."""
        try:
            out = self.core.step(time.monotonic(), self.pose, self.pose_time, self.enable, self.estop,
                                 self.state, self.state_time)
        except Exception as exc:  # never die in the control loop; hold instead
            self.get_logger().error(f"teleop step failed: {exc}", throttle_duration_sec=1.0)
            self.core.anchor = None
            return
        if stamp is None:
            stamp = self.get_clock().now().seconds_nanoseconds()
        sec, nanosec = stamp
        setpoints = None if out.length is None else out.length.tolist() + out.velocity.tolist()
        if setpoints is not None and all(map(math.isfinite, setpoints)):
            self.pub_cmd.publish(self._cmd_bytes(sec, nanosec, "", setpoints))
        self.pub_force.publish(self._force_bytes(sec, nanosec, self.device_frame,
                                                 out.wrench.tolist() + [0.0, 0.0, 0.0]))
        now = time.monotonic()
        if out.target is not None and now - self.last_target_time >= self.target_period:
            self.last_target_time = now
            p, phi = target_to_pose(out.target)
            t = self._target
            t.header.stamp.sec, t.header.stamp.nanosec = sec, nanosec
            t.tip_position.x, t.tip_position.y, t.tip_position.z = p.tolist()
            t.bucket_angle = phi
            self.pub_target.publish(t)
        if out.hold != self.last_hold:
            self.last_hold = out.hold
            if out.hold:
                self.get_logger().info(f"holding: {out.hold}", throttle_duration_sec=1.0)
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        level = DiagnosticStatus.OK if self.last_hold is None else DiagnosticStatus.WARN
        self.pub_diag.publish(diagnostic_array(
            self.get_clock().now().to_msg(), level, "backhoe_teleop: teleop",
            "driving" if self.last_hold is None else f"holding: {self.last_hold}",
            f"teleop/{self.geom.name}", {"enable": self.enable, "estop": self.estop}))


def main(args=None) -> int:
    return spin_node(TeleopNode, "teleop", args)


if __name__ == "__main__":
    sys.exit(main())
