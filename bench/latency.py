"""
Latency at 1 kHz, for the bench.

cylinder_to_joint and its bare relay (CylinderState in -> JointState out), and the teleop
(pose in -> command out, pose in -> force out).
"""
from __future__ import annotations

import itertools
import os
from pathlib import Path
import subprocess
import sys
import time

from backhoe_interfaces.msg import CylinderState
import backhoe_kinematics as bk
from backhoe_ros.cdr import read_header_and_doubles
from backhoe_ros.endpoints import queued
from backhoe_ros.names import (CYLINDER_COMMAND, CYLINDER_STATE, FORCE_FEEDBACK, HAPTIC_ENABLE,
                               HAPTIC_POSE, JOINT_STATES)
from backhoe_ros.spin import freeze_garbage_collector, make_executor
import numpy as np
import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from ros2run import process_cpu_s, ros2_run, stop
from sensor_msgs.msg import JointState

HERE = Path(__file__).resolve().parent
_domain = itertools.count(150 + os.getpid() % 20)


class Recorder:
    """
    A raw subscription's callback.

    Records got[stamp] = arrival - stamp (ns) for its message and for every one queued
    behind it (endpoints.queued, as the nodes do), so that the harness's own backlog does
    not add to what it measures.  It takes bytes and reads only the header: building the
    Python message would cost its process about 0.05 ms a message, time the node under test
    then competes with.
    """

    def __init__(self, node, kind, topic: str, got: dict):
        self.got = got
        quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
        self.sub = node.create_subscription(kind, topic, self, 100, raw=True,
                                            event_callbacks=quiet)

    def __call__(self, raw: bytes) -> None:
        self.record(raw)
        for m in queued(self.sub, 1000):
            self.record(m)

    def record(self, raw: bytes) -> None:
        now = time.time_ns()
        sec, nanosec, _, _ = read_header_and_doubles(raw, 0)
        t = sec * 1_000_000_000 + nanosec
        self.got[t] = now - t


class Driver(Node):
    """
    Publishes cylinder states at `rate` Hz from a timer, stamped with the wall clock.

    Records when each JointState with that stamp comes back.
    """

    def __init__(self, context, rows, rate=1000.0):
        # The harness keeps its own footprint in the executor small: no parameter
        # services, no QoS-event handlers.
        super().__init__('bench_driver', context=context, start_parameter_services=False)
        self.rows = rows
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.pub = self.create_publisher(CylinderState, CYLINDER_STATE.root, 100,
                                         event_callbacks=quiet)
        self.back = {}
        Recorder(self, JointState, JOINT_STATES.root, self.back)
        self.sent = 0
        self.running = False
        self.create_timer(1.0 / rate, self.tick)

    def tick(self):
        if not self.running:
            return
        msg = CylinderState()
        msg.length = self.rows[self.sent % len(self.rows)]
        now = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        self.pub.publish(msg)
        self.sent += 1


def _session(make_driver, make_local, start_proc, connected, seconds: float, settle: float):
    """
    Run a driver node against the node under test for `seconds` once connected.

    The node runs in this process when make_local is given, else in the process
    start_proc(domain) starts.  Return the driver with what it recorded, and in `cpu_s`
    the CPU the node's process took over those seconds (NaN in one process).
    """
    domain = next(_domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    executor = make_executor(context=ctx)  # the nodes' own, for the one-process runs
    driver = make_driver(ctx)
    executor.add_node(driver)
    proc, local = None, None

    def spin_for(s):
        t_end = time.monotonic() + s
        while time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.01)

    try:
        if make_local is not None:
            local = make_local(ctx)
            executor.add_node(local)
        else:
            proc = start_proc(domain)
        freeze_garbage_collector()  # as spin_node does in the node's own process
        end = time.monotonic() + 20
        while not connected(driver):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > end:
                raise RuntimeError('the node under test never connected')
        spin_for(settle)  # let both directions finish matching (and inputs arrive)
        cpu0 = process_cpu_s(proc.pid) if proc is not None else float('nan')
        driver.running = True
        spin_for(seconds)
        driver.running = False
        driver.cpu_s = process_cpu_s(proc.pid) - cpu0 if proc is not None else float('nan')
        spin_for(1.0)  # drain
    finally:
        executor.shutdown()
        driver.destroy_node()
        if local is not None:
            local.destroy_node()
        ctx.try_shutdown()
        if proc is not None:
            stop(proc)
    return driver


def run_latency(what: str, where: str, seconds: float) -> dict:
    """cylinder_to_joint or its bare relay (CylinderState in -> JointState out)."""
    geom = bk.load_geometry('jd47')
    rows = [list(map(float, y))
            for y in bk.random_cylinder_lengths(geom, 1000, np.random.default_rng(0))]

    def make_local(ctx):
        if what == 'bare relay':
            from relay import Relay

            return Relay(context=ctx)
        from backhoe_kinematics.node import CylinderToJoint

        return CylinderToJoint(context=ctx)

    def start_proc(domain):
        if what == 'bare relay':
            env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                       ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
            return subprocess.Popen([sys.executable, str(HERE / 'relay.py')], env=env,
                                    start_new_session=True)
        return ros2_run('backhoe_kinematics', 'cylinder_to_joint', domain_id=domain)

    driver = _session(lambda ctx: Driver(ctx, rows),
                      make_local if where == 'one process' else None, start_proc,
                      lambda d: (d.pub.get_subscription_count()
                                 and d.count_publishers(JOINT_STATES.root)),
                      seconds, settle=0.5)
    lat = np.array(list(driver.back.values())) * 1e-6
    return {'p50_ms': float(np.percentile(lat, 50)), 'p99_ms': float(np.percentile(lat, 99)),
            'sent': driver.sent, 'lost': driver.sent - len(lat), 'rate_hz': driver.sent / seconds,
            'cpu_us_per_msg': driver.cpu_s / max(driver.sent, 1) * 1e6}


class PoseDriver(Node):
    """
    The stylus at `rate` Hz (poses stamped with the wall clock).

    The deadman held, and a still machine's cylinder state at 100 Hz; records when the
    command and the force answering each pose come back.
    """

    def __init__(self, context, geom, rate=1000.0):
        from backhoe_dynamics.params import load_dynamics_params
        from backhoe_interfaces.msg import CylinderCommand
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from std_msgs.msg import Bool

        super().__init__('pose_driver', context=context, start_parameter_services=False)
        self.PoseStamped, self.Bool = PoseStamped, Bool
        # As Driver: no QoS-event handlers (in one process they are in the node's wait set).
        quiet = PublisherEventCallbacks(use_default_callbacks=False)

        def pub(kind, topic, depth):
            return self.create_publisher(kind, topic, depth, event_callbacks=quiet)

        self.pub_pose = pub(PoseStamped, HAPTIC_POSE.root, 100)
        self.pub_enable = pub(Bool, HAPTIC_ENABLE.root, 10)
        self.pub_state = pub(CylinderState, CYLINDER_STATE.root, 10)
        self.state = CylinderState()
        rest = load_dynamics_params(geom.name).rest_pose
        self.state.length = bk.joints_to_cylinders(geom, rest).tolist()
        self.sent, self.stamps, self.cmd, self.force = 0, [], {}, {}
        Recorder(self, CylinderCommand, CYLINDER_COMMAND.root, self.cmd)
        Recorder(self, WrenchStamped, FORCE_FEEDBACK.root, self.force)
        self.running = False
        self.create_timer(1.0 / rate, self.tick)
        self.create_timer(0.01, self.tick_state)

    def tick_state(self):
        self.pub_state.publish(self.state)
        self.pub_enable.publish(self.Bool(data=True))

    def tick(self):
        if not self.running:
            return
        msg = self.PoseStamped()
        msg.header.frame_id = 'haptic_device'  # the teleop's device_frame
        msg.pose.orientation.w = 1.0
        msg.pose.position.x = 0.01 * np.sin(self.sent * 1e-3)  # a slow sway
        now = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        self.pub_pose.publish(msg)
        self.stamps.append(now)
        self.sent += 1


def run_teleop_latency(where: str, seconds: float) -> dict:
    """teleop: /haptic/pose in -> /backhoe/cylinders/command and /haptic/force_feedback out."""
    geom = bk.load_geometry('jd47')

    def make_local(ctx):
        from backhoe_teleop.node import TeleopNode

        return TeleopNode(context=ctx)

    driver = _session(lambda ctx: PoseDriver(ctx, geom),
                      make_local if where == 'one process' else None,
                      lambda domain: ros2_run('backhoe_teleop', 'teleop', domain_id=domain),
                      lambda d: (d.pub_pose.get_subscription_count()
                                 and d.count_publishers(CYLINDER_COMMAND.root)),
                      seconds, settle=1.0)  # cylinder states and the deadman reach it first
    out = {'sent': driver.sent, 'cpu_us_per_pose': driver.cpu_s / max(driver.sent, 1) * 1e6}
    for name, got in (('command', driver.cmd), ('force', driver.force)):
        lat = np.array([got[s] for s in driver.stamps if s in got]) * 1e-6  # answers to our poses
        out[f'{name} p50_ms'] = float(np.percentile(lat, 50))
        out[f'{name} p99_ms'] = float(np.percentile(lat, 99))
        out[f'{name} lost'] = driver.sent - len(lat)
    return out
