"""
make demo: the suite end to end.

Five processes, each started as `ros2 run` starts it: backhoe_dynamics dynamics_sim (the
simulated machine), backhoe_kinematics cylinder_to_joint, backhoe_teleop teleop, backhoe_bag
record, and backhoe_teleop haptic_player, the operator stand-in that digs the report's cycle
through a simulated hand on the stylus (the loop closed: it feels the force fed back).  At
the end it stops them cleanly, prints the session's figures from the bag (``backhoe_bag
metrics``: tracking, cycle time, force, passivity, the loop's topics' rates and gaps), how
the kinematics node agreed with the simulator's ground truth and the CPU each process
took over the cycle (from /proc), and writes the plots next to the bag.  With ``LINK=s``
(``--link``) a sixth, backhoe_teleop link, puts a network of that round trip between the
machine's side and the operator's.  Everything goes under demo_output/ (the bag in
demo_output/bag/, the plots beside it), replacing the last run's.  Ctrl-C at any moment
stops every process cleanly; the bag it leaves reads.  Everything on loopback
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
ROOT = Path(__file__).resolve().parents[1]

from backhoe_bag.errors import BagError  # noqa: E402
from backhoe_bag.reader import topic_messages, typed_reader  # noqa: E402
from backhoe_interfaces.msg import BucketState  # noqa: E402
from backhoe_ros.names import (CYLINDER_STATE, JOINT_STATES, SIM_BUCKET_STATE,  # noqa: E402
                               SIM_JOINT_STATES)
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from ros2run import (add_rate_arguments, loop_nodes, processes_cpu_s, ros2_run,  # noqa: E402
                     stop)
from sensor_msgs.msg import JointState  # noqa: E402

TRUTH, MEASURED, BUCKET = SIM_JOINT_STATES.root, JOINT_STATES.root, SIM_BUCKET_STATE.root


class Observer(Node):
    """
    The demo's eyes: counts the messages heard on the topics it listens to.

    It listens only while the nodes come up and after the cycle, and is spun only by
    _wait: through the cycle the demo takes no CPU from the five processes, which on a
    2-core machine have none to spare.  What it checks of the run it reads from the bag.
    """

    def __init__(self):
        super().__init__('demo_observer')
        self.heard, self.subs = {}, []

    def listen(self, topics: dict) -> None:
        """Count, from now, the messages on topics (name -> type); raw, so none is decoded."""
        self.heard = dict.fromkeys(topics, 0)
        self.subs = [self.create_subscription(cls, t, lambda _m, t=t: self.count(t), 100, raw=True)
                     for t, cls in topics.items()]

    def count(self, topic: str) -> None:
        self.heard[topic] += 1

    def deafen(self) -> None:
        for sub in self.subs:
            self.destroy_subscription(sub)
        self.subs = []


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', type=Path, default=ROOT / 'demo_output',
                    help='output directory, replaced (default demo_output/)')
    ap.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', '77')))
    add_rate_arguments(ap)
    ap.add_argument('--force-delay', type=float,
                    default=float(os.environ.get('DELAY', '-1')),
                    help="s from the teleop's force to the simulated device's motor, added "
                         "to DDS's (env DELAY; default the operator file's)")
    ap.add_argument('--link', type=float, default=float(os.environ.get('LINK', '0')),
                    help='s of round trip through backhoe_teleop link (each way as '
                         'backhoe_teleop.link.one_way; env LINK; 0: no link node)')
    ap.add_argument('--mode', choices=('position', 'rate', 'hybrid'),
                    default=os.environ.get('MODE', 'position'),
                    help="the teleop's mapping mode, and the operator's (env MODE)")
    args = ap.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    args.out.mkdir(parents=True)
    out = args.out / 'bag'
    print(f'demo: one digging cycle on the simulated JD 47 through the haptic teleop '
          f'({args.mode} mode), bag {out}, ROS_DOMAIN_ID {args.domain}'
          + (f', through a link of {args.link * 1e3:.0f} ms round trip' if args.link > 0 else ''))
    quiet = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL}
    procs = loop_nodes(args.domain, args.sensor_rate, args.mode, args.link, **quiet)
    procs['record'] = ros2_run('backhoe_bag', 'record', '--ros-args', '-p', f'output:={out}',
                               '-p', 'compression:=zstd', domain_id=args.domain,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    rclpy.init(domain_id=args.domain)
    obs = Observer()
    executor = SingleThreadedExecutor()
    executor.add_node(obs)
    spin = lambda: executor.spin_once(timeout_sec=0.05)  # noqa: E731
    codes, interrupted, cycle_cpu = {}, False, None
    try:
        # Up when the machine's state and joints flow and the recorder subscribes them
        # (it looks for topics twice a second); generous limits, for a first start that
        # compiles the simulator's kernels on a busy machine.
        obs.listen({TRUTH: JointState, MEASURED: JointState})
        recorded = (CYLINDER_STATE.root, MEASURED)
        if not _wait(lambda: all(obs.heard.values()) and all(
                any(i.node_name == 'backhoe_record'
                    for i in obs.get_subscriptions_info_by_topic(t))
                for t in recorded), procs, 120, spin):
            print('demo: the nodes did not come up', file=sys.stderr)
            return 1
        obs.deafen()
        procs['haptic_player'] = ros2_run('backhoe_teleop', 'haptic_player', '--ros-args', '-p',
                                          f'rate:={args.stylus_rate}', '-p',
                                          f'mode:={args.mode}', '-p',
                                          f'force_delay:={args.force_delay}',
                                          domain_id=args.domain, **quiet)
        cycle_cpu = _cpu_while(procs, 'haptic_player', 300)
        codes['haptic_player'] = procs['haptic_player'].returncode
        obs.listen({BUCKET: BucketState})  # the machine's last moves, then stop
        nodes = {k: v for k, v in procs.items() if k != 'haptic_player'}
        _wait(lambda: obs.heard[BUCKET] > 50, nodes, 30, spin)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for name in ('haptic_player', 'record', 'teleop', 'cylinder_to_joint', 'link',
                     'dynamics_sim'):
            if name in procs:
                codes[name] = stop(procs[name])
        executor.shutdown()
        obs.destroy_node()
        rclpy.try_shutdown()

    rec_out = procs['record'].stdout.read() if procs['record'].stdout else ''
    if cycle_cpu is not None:
        _print_cpu(*cycle_cpu)
    agree, common = _agreement(out)
    print(f'demo: cylinder_to_joint vs simulator ground truth: max |dtheta| {agree:.2e} rad '
          f'over {common} readings')
    print('demo: ' + rec_out.strip().replace('\n', '\ndemo: '))
    print(f'demo: exit codes {codes}')
    r = subprocess.run([sys.executable, '-m', 'backhoe_bag.plot', str(out),
                        '--out', str(args.out)], capture_output=True, text=True)
    print('demo: plots:', ' '.join(Path(x).name for x in r.stdout.split()) or r.stderr.strip())
    m = subprocess.run([sys.executable, '-m', 'backhoe_bag.metrics', str(out), '--json',
                        str(args.out / 'metrics.json')], capture_output=True, text=True)
    print('demo: ' + (m.stdout.strip() or m.stderr.strip()).replace('\n', '\ndemo: '))
    if interrupted:
        print('demo: interrupted; every process stopped, the bag is closed')
        return 130
    ok = all(c == 0
             for c in codes.values()) and agree < 1e-6 and r.returncode == 0 and m.returncode == 0
    return 0 if ok else 1


def _agreement(bag: Path) -> tuple:
    """
    Return (max |theta - truth| rad, readings compared) from the bag.

    The kinematics node's joints against the simulator's at the same stamps; NaN when
    none match.
    """
    joints = {TRUTH: {}, MEASURED: {}}
    try:
        with typed_reader(bag) as reader:
            for conn, _, raw in topic_messages(reader, tuple(joints)):
                m = reader.deserialize(raw, conn.msgtype)
                joints[conn.topic][(m.header.stamp.sec, m.header.stamp.nanosec)] = m.position
    except BagError as exc:
        print(f'demo: {exc}', file=sys.stderr)
    common = set(joints[TRUTH]) & set(joints[MEASURED])
    if not common:
        return float('nan'), 0
    return max(float(np.max(np.abs(np.subtract(joints[TRUTH][k], joints[MEASURED][k]))))
               for k in common), len(common)


def _cpu_while(procs: dict, name: str, timeout: float) -> tuple:
    """
    Wait for procs[name] to end; return (s it ran, CPU s each process took meanwhile).

    From /proc twice a second, the last reading of the one that ends taken as it ended
    (before Popen.poll reaps it).  subprocess.TimeoutExpired after timeout s.
    """
    start, first = time.monotonic(), processes_cpu_s(procs)
    while True:
        now, last = time.monotonic(), processes_cpu_s(procs)
        if procs[name].poll() is not None:
            return now - start, {n: last[n] - first[n] for n in procs}
        if now - start > timeout:
            raise subprocess.TimeoutExpired(name, timeout)
        time.sleep(0.5)


def _print_cpu(seconds: float, used: dict) -> None:
    """Print each process' share of a core over the cycle, and all of them of the machine's."""
    cores = len(os.sched_getaffinity(0))
    print(f"demo: CPU over the cycle's {seconds:.1f} s, share of a core: "
          + ', '.join(f'{n} {c / seconds:.0%}' for n, c in used.items())
          + f'; together {sum(used.values()) / seconds / cores:.0%} of the {cores} cores '
          '(goal <= 60 %)')


def _wait(condition, procs, timeout: float, spin) -> bool:
    """Spin until condition() holds (True), a process ends or timeout s pass (False)."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end or any(p.poll() is not None for p in procs.values()):
            return False
        spin()
    return True


if __name__ == '__main__':
    sys.exit(main())
