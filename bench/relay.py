#!/usr/bin/env python3
"""
The floor a node of ours is measured against.

A bare rclpy relay that takes a CylinderState and publishes a JointState with the same
stamp, computing nothing.
"""
from __future__ import annotations

import os
import sys

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from backhoe_interfaces.msg import CylinderState  # noqa: E402
from backhoe_ros.names import CYLINDER_STATE, JOINT_STATES  # noqa: E402
from backhoe_ros.spin import spin_node  # noqa: E402
from rclpy.event_handler import PublisherEventCallbacks  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402


class Relay(Node):
    def __init__(self, **kwargs):
        super().__init__('bare_relay', start_parameter_services=False, **kwargs)
        # Set up as cylinder_to_joint is (no parameter services, no publisher QoS-event
        # handlers; spin_node below), so that only the work differs.
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.pub = self.create_publisher(JointState, JOINT_STATES.root, 100,
                                         event_callbacks=quiet)
        self.create_subscription(CylinderState, CYLINDER_STATE.root, self.on_state, 100)

    def on_state(self, msg):
        out = JointState()
        out.header = msg.header
        self.pub.publish(out)


def main() -> int:
    return spin_node(Relay, 'bare_relay')  # as the nodes are run: their executor, their loop


if __name__ == '__main__':
    sys.exit(main())
