"""
Bag benchmarks.

Writer throughput against rosbags' Writer, and the recorder node's losses at a high message
rate across processes.
"""
from __future__ import annotations

import itertools
import os
from pathlib import Path
import re
import shutil
import subprocess
import tempfile
import time

from backhoe_bag.msgtypes import typestore
from backhoe_bag.writer import BagWriter
from backhoe_interfaces.msg import CylinderState
from backhoe_ros.names import CYLINDER_STATE
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from ros2run import process_cpu_s, ros2_run, stop

_domain = itertools.count(170 + os.getpid() % 20)


def writer_throughput(n=100_000) -> dict:
    msg = CylinderState()
    msg.length = [0.7] * 5
    data = serialize_message(msg)
    tmp = Path(tempfile.mkdtemp())
    out = {}
    try:
        bag = BagWriter(tmp / 'ours')
        bag.add_topic(CYLINDER_STATE.root, 'backhoe_interfaces/msg/CylinderState', '')
        t0 = time.perf_counter()
        for k in range(n):
            bag.write(CYLINDER_STATE.root, data, 1_000_000_000 + k * 1000)
        bag.close()
        dt = time.perf_counter() - t0
        out['ours: BagWriter (flushed every 0.5 s) [msg/s]'] = n / dt
        out['ours: BagWriter [MB/s]'] = n * len(data) / dt / 1e6
        from rosbags.rosbag2 import StoragePlugin, Writer

        store = typestore()
        t0 = time.perf_counter()
        with Writer(tmp / 'rosbags', version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conn = w.add_connection(CYLINDER_STATE.root, 'backhoe_interfaces/msg/CylinderState',
                                    typestore=store)
            for k in range(n):
                w.write(conn, 1_000_000_000 + k * 1000, data)
        dt = time.perf_counter() - t0
        out['rosbags Writer (MCAP, v9) [msg/s]'] = n / dt
        out['rosbags Writer [MB/s]'] = n * len(data) / dt / 1e6
    finally:
        shutil.rmtree(tmp)
    return out


def recorder_losses(rate=2000.0, seconds=3.0) -> dict:
    """Run the record node in its own process, fed `rate` CylinderStates per second."""
    domain = next(_domain)
    tmp = Path(tempfile.mkdtemp())
    proc = ros2_run('backhoe_bag', 'record', '--ros-args', '-p', f"output:={tmp / 'b'}",
                    domain_id=domain, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node('bag_bench', context=ctx)
    pub = node.create_publisher(CylinderState, CYLINDER_STATE.root, 1000)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    sent = 0
    try:
        end = time.monotonic() + 20
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        time.sleep(0.3)
        msg = CylinderState()
        cpu0 = process_cpu_s(proc.pid)
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            due = start + sent / rate
            while time.perf_counter() < due:
                pass
            pub.publish(msg)
            sent += 1
        time.sleep(1.0)  # the last 10 ms takes, in the CPU figure too
        cpu = process_cpu_s(proc.pid) - cpu0
    finally:
        code = stop(proc)
        report = proc.stdout.read()
        node.destroy_node()
        ex.shutdown()
        ctx.try_shutdown()
        shutil.rmtree(tmp)
    m = re.search(r'/backhoe/cylinders/state\s+(\d+)\s+(\d+)', report)
    received, written = (int(m.group(1)), int(m.group(2))) if m else (0, 0)
    return {f'recorder at {rate:g} msg/s: sent': sent, 'received': received, 'written': written,
            'lost': sent - written, 'exit code': code,
            'CPU per message [us]': cpu / max(sent, 1) * 1e6}
