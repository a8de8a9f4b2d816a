"""
A step of the intent across processes, through the link: whether the stylus settles.

The machine's side and the teleop as the demo starts them (ros2run.loop_nodes), through
backhoe_teleop link at a round trip; backhoe_teleop haptic_player plays a step of the
intent (``play:=step``) with a hand of each stiffness in turn, while this watches the
stylus' poses (timed by their stamps, the player's clock) and the force fed back.  What
test_closed_loop asserts and ``make stability`` tabulates; everything on loopback.
"""
from __future__ import annotations

import os
import subprocess
import threading
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from backhoe_interfaces.msg import CylinderState  # noqa: E402
from backhoe_ros.names import (CYLINDER_STATE, FORCE_FEEDBACK, HAPTIC_ENABLE,  # noqa: E402
                               HAPTIC_POSE)
from backhoe_teleop.metrics import step_figures  # noqa: E402
from geometry_msgs.msg import PoseStamped, WrenchStamped  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from ros2run import (loop_nodes, ros2_run, SENSOR_RATE, stop, STYLUS_RATE,  # noqa: E402
                     wait_for)
from std_msgs.msg import Bool  # noqa: E402


class StepWatcher(Node):
    """The stylus' poses (stamp s, x, y, z m) and the largest force fed back (N)."""

    def __init__(self, context):
        super().__init__('step_watcher', context=context)
        self.poses, self.force_max, self.readings = [], 0.0, 0

        def pose(m):
            p, s = m.pose.position, m.header.stamp
            self.poses.append((s.sec + 1e-9 * s.nanosec, p.x, p.y, p.z))

        def force(m):
            f = m.wrench.force
            self.force_max = max(self.force_max, float(np.linalg.norm((f.x, f.y, f.z))))

        def reading(_m):
            self.readings += 1

        self.create_subscription(PoseStamped, HAPTIC_POSE.root, pose, 1000)
        # The deadman too: haptic_player waits for its wait_for nodes on both.
        self.create_subscription(Bool, HAPTIC_ENABLE.root, lambda _m: None, 10)
        self.create_subscription(WrenchStamped, FORCE_FEEDBACK.root, force, 1000)
        self.create_subscription(CylinderState, CYLINDER_STATE.root, reading, 100)


def steps_across_processes(domain_id: int, round_trip: float, stiffnesses) -> list:
    """
    Return, per hand stiffness (N/m), the step's figures (metrics.step_figures).

    Each with 'stiffness', 'round_trip_s', 'force_max_n' and 'poses'.  The nodes are
    started once for all the hands; each hand is a haptic_player of its own, which the
    teleop anchors on afresh.  RuntimeError if the nodes do not come up or a player fails.
    """
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    executor = SingleThreadedExecutor(context=context)
    watcher = StepWatcher(context)
    executor.add_node(watcher)
    done = threading.Event()

    def spin():
        while not done.is_set():
            executor.spin_once(timeout_sec=0.01)

    spinner = threading.Thread(target=spin, daemon=True)
    quiet = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL}
    procs = loop_nodes(domain_id, SENSOR_RATE, 'position', round_trip, **quiet)
    spinner.start()
    results = []
    try:
        # A first start compiles the simulator's kernels: a generous limit.
        if not wait_for(lambda: watcher.readings > 20, 180, 0.01):
            raise RuntimeError("the machine's readings never reached the operator's side")
        for k in stiffnesses:
            watcher.poses, watcher.force_max = [], 0.0
            player = ros2_run('backhoe_teleop', 'haptic_player', '--ros-args',
                              '-p', f'rate:={STYLUS_RATE}', '-p', 'play:=step',
                              '-p', f'stiffness:={float(k)}', '-p', 'start_delay:=2.0',
                              '-p', 'linger:=0.5', '-p', f'wait_for:=teleop,{watcher.get_name()}',
                              domain_id=domain_id, **quiet)
            if player.wait(timeout=300):
                raise RuntimeError(f'haptic_player exited {player.returncode} (hand {k} N/m)')
            # The player plays once this node subscribes too, and holds its start pose 2 s
            # more.  The last poses may still be queued for this process: until none comes.
            seen = -1
            while seen != len(watcher.poses):
                seen = len(watcher.poses)
                time.sleep(0.5)
            p = np.array(watcher.poses)
            p = p[np.argsort(p[:, 0], kind='stable')]
            # The poses are in the driver's axes: a signed permutation of the device's,
            # which neither a distance nor a range per axis sees.
            f = step_figures(p[:, 0], p[:, 1:])
            if f['step_at_s'] - p[0, 0] < 1.0:  # the player holds its start 2 s first
                raise RuntimeError(f'hand {k} N/m: the stylus was heard only from '
                                   f"{f['step_at_s'] - p[0, 0]:.2f} s before its step")
            results.append({**f, 'stiffness': float(k), 'round_trip_s': round_trip,
                            'force_max_n': watcher.force_max, 'poses': len(p)})
    finally:
        for proc in procs.values():
            stop(proc)
        done.set()
        spinner.join(timeout=5)
        executor.shutdown()
        watcher.destroy_node()
        context.try_shutdown()
    return results
