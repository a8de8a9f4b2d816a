"""
``ros2 run backhoe_kinematics cylinder_to_joint``: cylinder sensors -> joint states.

Subscribes backhoe/cylinders/state (backhoe_interfaces/CylinderState) and publishes
backhoe/joint_states (sensor_msgs/JointState, the URDF's joint names),
backhoe/bucket/state (BucketState), backhoe/bucket/pose (PoseStamped),
backhoe/markers (MarkerArray) and /diagnostics.  Topic names are relative, so
``--ros-args -r __ns:=/hoe2`` moves the node to another machine's.  All the arithmetic
is :func:`backhoe_kinematics.sensing.arm_state`; this file only does ROS.  A bad reading
is dropped, counted and reported; nothing NaN is ever published.
"""
from __future__ import annotations

import math
import sys
import time

from backhoe_interfaces.msg import BucketState, CylinderState
from backhoe_ros.diagnostics import diagnostic_array
from backhoe_ros.endpoints import queued, quiet_publisher
from backhoe_ros.names import (BUCKET_POSE, BUCKET_STATE, CYLINDER_STATE, DIAGNOSTICS,
                               JOINT_STATES, MARKERS, STATUS_KINEMATICS)
from backhoe_ros.parameters import NodeSchema, Param
from backhoe_ros.spin import spin_node
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point, PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from .figure import stick_figure
from .geometry import JOINT_NAMES
from .loader import load_geometry
from .sensing import arm_state, rotation_to_quaternion, SensorError

REASONS = ('not_finite', 'out_of_stroke', 'swing_disagree', 'internal')
SCHEMA = NodeSchema(
    'cylinder_to_joint', 'backhoe_kinematics cylinder_to_joint',
    'Cylinder sensors -> joint states, the bucket tip and its pose, and the stick figure '
    "(the report's eqs. 1-16); a bad reading is dropped, counted and reported.",
    parameters=(
        Param('geometry', 'jd47', 'machine: a shipped geometry name or a .yaml path'),
        Param('frame_id', 'backhoe_base', 'frame of the tip pose'),
        Param('sensor_overrange', None, 'the sensors read this far past a stroke end', 'm',
              0.0, 0.05, live=True, default_from="the geometry file's"),
        Param('swing_tolerance', math.radians(2.0),
              'largest disagreement of the two swing cylinders on theta_1', 'rad', 0.0, 0.5,
              live=True),
        Param('stale_timeout', 0.1, 'no reading for this long: STALE on /diagnostics', 's',
              0.001, 10.0),
        Param('marker_rate', 10.0, 'rate of the stick-figure markers', 'Hz', 0.0, 100.0),
        Param('diagnostic_period', 1.0, 'time between periodic diagnostics', 's', 0.01, 60.0),
        Param('queue_depth', 100, 'readings buffered if the node falls behind', '', 1, 10000),
    ),
    publishes=(JOINT_STATES, BUCKET_STATE, BUCKET_POSE, MARKERS, DIAGNOSTICS),
    subscribes=(CYLINDER_STATE,))
RECENT_DROP_S = 1.0  # a drop keeps the status at ERROR this long


class CylinderToJoint(Node):
    def __init__(self, **kwargs):
        super().__init__('cylinder_to_joint', **kwargs)
        declare = SCHEMA.declare
        self.geom = load_geometry(declare(self, 'geometry'))
        self.frame_id = declare(self, 'frame_id')
        self.sensor_overrange = declare(self, 'sensor_overrange',
                                        float(self.geom.cylinders.sensor_overrange))
        self.swing_tolerance = declare(self, 'swing_tolerance')
        self.stale_timeout = declare(self, 'stale_timeout')
        marker_rate = declare(self, 'marker_rate')
        diag_period = declare(self, 'diagnostic_period')
        depth = declare(self, 'queue_depth')
        self.add_post_set_parameters_callback(self.on_parameters)

        self.pub_joints = quiet_publisher(self, JointState, JOINT_STATES.name, depth)
        self.pub_bucket = quiet_publisher(self, BucketState, BUCKET_STATE.name, depth)
        self.pub_pose = quiet_publisher(self, PoseStamped, BUCKET_POSE.name, depth)
        self.pub_markers = quiet_publisher(self, MarkerArray, MARKERS.name, 10)
        self.pub_diag = quiet_publisher(self, DiagnosticArray, DIAGNOSTICS.name, 10)
        self.sub_state = self.create_subscription(CylinderState, CYLINDER_STATE.name,
                                                  self.on_state, depth)

        js, bs, ps = JointState(), BucketState(), PoseStamped()
        js.name = list(JOINT_NAMES)
        js.header.frame_id = bs.header.frame_id = ps.header.frame_id = self.frame_id
        self._out = (js, bs, ps)
        self._markers = None
        self.received = 0
        self.published = 0
        self.dropped = dict.fromkeys(REASONS, 0)
        self.last_input_ns = None
        self.last_drop = None  # (ns, reason, message)
        self.last_status = None
        self.last_diag_ns = 0
        self.diag_period_ns = int(diag_period * 1e9)
        self.create_timer(min(0.05, self.stale_timeout / 2), self.check_status)
        # The markers cost several times a reading's work: they go out from their own
        # timer at most marker_rate times a second, not from the reading's callback.
        self.last_pose = None  # (stamp, theta) of the latest good reading
        if marker_rate > 0:
            self.create_timer(1.0 / marker_rate, self.publish_markers)
        self.get_logger().info(
            f'geometry {self.geom.name} ({self.geom.source}), frame {self.frame_id}')

    def on_parameters(self, params) -> None:
        """Take the tolerances set at run time (their ranges were checked by rclpy)."""
        for p in params:
            if p.name in ('sensor_overrange', 'swing_tolerance'):
                setattr(self, p.name, float(p.value))

    # -- input ---------------------------------------------------------------------
    def on_state(self, msg: CylinderState) -> None:
        """
        Handle this reading, then those queued behind it (endpoints.queued).

        At most endpoints.DRAIN_MAX in all.
        """
        self.handle_reading(msg)
        for m in queued(self.sub_state):
            self.handle_reading(m)

    def handle_reading(self, msg: CylinderState) -> None:
        now = time.monotonic_ns()
        self.received += 1
        self.last_input_ns = now
        try:
            st = arm_state(self.geom, msg.length, msg.velocity, msg.force,
                           self.sensor_overrange, self.swing_tolerance)
            if not all(map(math.isfinite, (*st.theta, *st.theta_dot, *st.tau, *st.tip,
                                           st.phi, *st.tip_velocity, *st.tip_force))):
                raise SensorError('internal', 'computed a non-finite state')
        except SensorError as exc:
            self.drop(now, exc.reason, str(exc))
            return
        except Exception as exc:  # never die on a message; report it instead
            self.drop(now, 'internal', f'{type(exc).__name__}: {exc}')
            return
        self.publish(msg.header.stamp, st)
        self.last_pose = (msg.header.stamp, st.theta)

    def drop(self, now_ns: int, reason: str, message: str) -> None:
        self.dropped[reason] += 1
        self.last_drop = (now_ns, reason, message)
        self.get_logger().warning(f'dropped a cylinder state ({reason}): {message}',
                                  throttle_duration_sec=1.0)
        self.check_status()

    # -- output --------------------------------------------------------------------
    def publish(self, stamp, st) -> None:
        # The three messages are made once and refilled: publish() copies them out.
        js, bs, ps = self._out
        js.header.stamp = bs.header.stamp = ps.header.stamp = stamp
        js.position = st.theta.tolist()
        js.velocity = st.theta_dot.tolist()
        js.effort = st.tau.tolist()
        self.pub_joints.publish(js)
        bs.tip_position.x, bs.tip_position.y, bs.tip_position.z = st.tip.tolist()
        bs.bucket_angle = st.phi
        bs.tip_velocity.x, bs.tip_velocity.y, bs.tip_velocity.z = st.tip_velocity.tolist()
        bs.tip_force.x, bs.tip_force.y, bs.tip_force.z = st.tip_force.tolist()
        self.pub_bucket.publish(bs)
        ps.pose.position = bs.tip_position
        o = ps.pose.orientation
        o.x, o.y, o.z, o.w = rotation_to_quaternion(st.R04)
        self.pub_pose.publish(ps)
        self.published += 1

    def publish_markers(self) -> None:
        """Publish the stick figure of the latest good reading; nothing new, nothing sent."""
        if self.last_pose is not None:
            self.pub_markers.publish(self.markers(*self.last_pose))
            self.last_pose = None

    def markers(self, stamp, theta) -> MarkerArray:
        """Return the arm as lines; the MarkerArray is built once and its points refilled."""
        fig = stick_figure(self.geom, theta)
        if self._markers is None:
            self._markers = MarkerArray()
            for ns, kind, scale, rgba, n in (
                    ('arm', Marker.LINE_STRIP, 0.04, (1.0, 0.8, 0.0, 1.0), 5),
                    ('joints', Marker.SPHERE_LIST, 0.06, (0.2, 0.2, 0.2, 1.0), 5),
                    ('cylinders', Marker.LINE_LIST, 0.025, (0.1, 0.4, 0.9, 1.0), 10),
                    ('bucket_links', Marker.LINE_LIST, 0.02, (0.5, 0.5, 0.5, 1.0), 4)):
                m = Marker()
                m.header.frame_id = self.frame_id
                m.ns, m.id, m.type, m.action = ns, 0, kind, Marker.ADD
                m.pose.orientation.w = 1.0
                m.scale.x = m.scale.y = m.scale.z = scale
                m.color.r, m.color.g, m.color.b, m.color.a = rgba
                m.points = [Point() for _ in range(n)]
                self._markers.markers.append(m)
        arm, joints, cylinders, links = self._markers.markers
        for m, pts in ((arm, fig['joints']), (joints, fig['joints']),
                       (cylinders, fig['cylinders'].reshape(-1, 3)),
                       (links, fig['bucket_links'].reshape(-1, 3))):
            m.header.stamp = stamp
            for p, xyz in zip(m.points, pts.tolist()):
                p.x, p.y, p.z = xyz
        return self._markers

    # -- diagnostics ---------------------------------------------------------------
    def status(self, now_ns: int) -> tuple:
        if self.last_input_ns is None:
            return DiagnosticStatus.STALE, 'no cylinder state received yet'
        age = (now_ns - self.last_input_ns) * 1e-9
        if age > self.stale_timeout:
            return DiagnosticStatus.STALE, f'cylinder state stale: last {age:.3f} s ago'
        if self.last_drop is not None and (now_ns - self.last_drop[0]) * 1e-9 < RECENT_DROP_S:
            return DiagnosticStatus.ERROR, f'dropped ({self.last_drop[1]}): {self.last_drop[2]}'
        return DiagnosticStatus.OK, 'ok'

    def check_status(self) -> None:
        now = time.monotonic_ns()
        level, message = self.status(now)
        # Compare without the numbers after the colon, so a growing age is no change.
        key = (level, message.split(':')[0])
        changed = key != self.last_status
        if changed and level == DiagnosticStatus.STALE:
            self.get_logger().warning(message, throttle_duration_sec=1.0)
        if changed or now - self.last_diag_ns >= self.diag_period_ns:
            self.last_status = key
            self.last_diag_ns = now
            values = {'received': self.received, 'published': self.published,
                      **{f'dropped_{k}': v for k, v in self.dropped.items()}}
            if self.last_drop is not None:
                values['last_drop_reason'] = self.last_drop[1]
            self.pub_diag.publish(diagnostic_array(
                self.get_clock().now().to_msg(), level, STATUS_KINEMATICS,
                message, f'backhoe/{self.geom.name}', values))


def main(args=None) -> int:
    return spin_node(CylinderToJoint, 'cylinder_to_joint', args)


if __name__ == '__main__':
    sys.exit(main())
