"""
Faults survived, with real processes.

The teleop killed, or stopped and restarted, the simulator stopped and restarted, a stylus
stream that stops, sends NaN or jumps, malformed parameter files.  (The recorder killed with
SIGKILL is test_bag's.) Every wait is on a condition.
"""
from __future__ import annotations

from contextlib import contextmanager
import os
from pathlib import Path
import signal
import subprocess
import threading
import time

from backhoe_dynamics.params import load_dynamics_params
from backhoe_interfaces.msg import CylinderCommand, CylinderState
import backhoe_kinematics as bk
from backhoe_kinematics.parameters import params_path
from backhoe_ros.names import (CYLINDER_COMMAND, CYLINDER_STATE, DIAGNOSTICS, FORCE_FEEDBACK,
                               HAPTIC_ENABLE, HAPTIC_POSE, MACHINE_SIDE)
from backhoe_teleop import load_teleop_params
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
import numpy as np
import pytest
from rclpy.node import Node
from ros2run import ros2_run, stop
from std_msgs.msg import Bool
import yaml

GEOM = bk.load_geometry('jd47')
TELEOP = load_teleop_params('touch_jd47')
# The fastest a cylinder with closed valves can sag (m/s): the leakage across its piston
# at the relief pressure, made up by the smaller (rod-side) area.  With the load held,
# the chambers' flows balance at |y_dot| = q (A_h / V_h + A_r / V_r) / (A_h^2 / V_h +
# A_r^2 / V_r), which is below q / A_r.  A valve left open moves it at decimetres per second.
_HYD = load_dynamics_params('jd47').hydraulics
SAG_LIMIT = _HYD.leakage * GEOM.cylinders.relief_pressure / GEOM.cylinders.area_rod


def _stamp(m) -> float:
    """Return a message's header stamp (s)."""
    return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec


class Bench(Node):
    """The test's eyes, and its hand on the stylus when no player runs."""

    def __init__(self, context):
        super().__init__('fault_bench', context=context)
        self.lock = threading.Lock()
        self.cmd, self.state, self.force, self.diag = [], [], [], []
        self.cmd_stamp = []  # each command's stamp: the stylus pose's it answers (s)
        self.create_subscription(CylinderCommand, CYLINDER_COMMAND.root, self.on_cmd, 100)
        self.state_stamp = []  # each reading's stamp (s)
        self.create_subscription(CylinderState, CYLINDER_STATE.root, self.on_state, 100)
        self.force_stamp = []  # each force's stamp: the stylus pose's it answers (s)
        self.create_subscription(WrenchStamped, FORCE_FEEDBACK.root, self.on_force, 100)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS.name, lambda m: self.diag.extend(
            (s.name, s.level, s.message) for s in m.status), 100)
        self.pub_pose = self.create_publisher(PoseStamped, HAPTIC_POSE.root, 10)
        self.pub_enable = self.create_publisher(Bool, HAPTIC_ENABLE.root, 10)
        self.hand = None  # (x, y, z) of the stylus, None: no poses
        self.pressed = False
        self.create_timer(0.005, self.tick)  # a 200 Hz stylus

    def on_cmd(self, m):
        self.cmd_stamp.append(_stamp(m))
        self.cmd.append(np.array(m.length))

    def on_force(self, m):
        self.force_stamp.append(_stamp(m))
        self.force.append(np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]))

    def on_state(self, m):
        self.state.append(np.array(m.length))
        self.state_stamp.append(_stamp(m))

    def tick(self):
        if self.hand is None:
            return
        m = PoseStamped()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = 'haptic_device'
        m.pose.position.x, m.pose.position.y, m.pose.position.z = self.hand
        m.pose.orientation.w = 1.0
        self.pub_enable.publish(Bool(data=self.pressed))
        self.pub_pose.publish(m)

    def said(self, who, text, since=0):
        return self.said_at(who, text, since) is not None

    def said_at(self, who, text, since=0):
        """Return the index after the first status of who saying text, from since on; or None."""
        said = self.first_said(who, (text,), since)
        return None if said is None else said[1]

    def first_said(self, who, texts, since=0):
        """Return (the text, the index after it) of who's first status saying one of texts."""
        for i, (n, _, msg) in enumerate(self.diag[since:], start=since):
            for text in texts:
                if who in n and text in msg:
                    return text, i + 1
        return None


def _start(ros, *names, logs: Path | None = None, **extra):
    """Start the named nodes; with logs, each one's stderr to logs/<name>.log."""
    args = {'dynamics_sim': ('backhoe_dynamics', ['-p', 'publish_rate:=200.0']),
            'cylinder_to_joint': ('backhoe_kinematics', []),
            'teleop': ('backhoe_teleop', []),
            'haptic_player': ('backhoe_teleop', ['-p', 'rate:=250.0'])}
    out = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL} | extra
    procs = {}
    for n in names:
        if logs is not None:
            out['stderr'] = open(logs / f'{n}.log', 'w')
        procs[n] = ros2_run(args[n][0], n, '--ros-args', *args[n][1],
                            domain_id=ros.domain_id, **out)
    return procs


@contextmanager
def _loop(ros, *names, logs: Path | None = None):
    """Yield the bench and the named processes, all stopped at the end: (bench, processes)."""
    b = ros.add(Bench(ros.context))
    ros.start()
    procs = _start(ros, *names, logs=logs)
    try:
        yield b, procs
    finally:
        for p in procs.values():
            stop(p)


def _kill(proc):
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def _driving_since(log: Path):
    """Return the time (s) at which a teleop's console said "driving", None before."""
    for line in log.read_text().splitlines():
        time_, _, message = line.partition(' ')
        if message == 'driving':
            return float(time_)
    return None


def _inside_the_strokes(cmds):
    c = GEOM.cylinders
    L = np.array(cmds)
    return bool(np.all(L >= c.min_length) and np.all(L <= c.max_length))


def _mid_dig(b):
    """Wait until the commands have moved a cylinder by 5 cm: mid-cycle."""
    assert wait_for(lambda: len(b.cmd) > 10, timeout=180)
    y0 = b.cmd[0]
    assert wait_for(lambda: np.max(np.abs(b.cmd[-1] - y0)) > 0.05, timeout=120), (
        np.abs(b.cmd[-1] - y0), len(b.cmd), [(n, m) for n, _, m in b.diag[-8:]])


def test_teleop_killed_mid_dig_the_arm_holds(ros):
    with _loop(ros, 'dynamics_sim', 'cylinder_to_joint', 'teleop', 'haptic_player') as (b, procs):
        _mid_dig(b)
        t_kill = time.time()
        _kill(procs['teleop'])
        d = len(b.diag)
        # The simulator's command timeout closes the valves: the arm comes to rest...
        # (said since the kill: a loaded machine may have timed out mid-dig before)
        assert wait_for(lambda: b.said('dynamics_sim', 'timed out', d), timeout=60)
        k1 = len(b.state)
        assert wait_for(lambda: len(b.state) > k1 + 100, timeout=60)  # 0.5 s of readings
        y_rest, t_rest = b.state[-1], b.state_stamp[-1]
        assert wait_for(lambda: b.state_stamp[-1] >= t_rest + 1.0, timeout=60)
        held, t_held = b.state[-1], b.state_stamp[-1]
        # ...going on to the setpoints it lagged when the teleop last commanded (mid-dig,
        # centimetres), and past them or where it was then by no more than the speed limits
        # allow for the timeout and the valves' closing: both by the stamps, which a
        # starved machine delivers here late.  It stays there: it sags only as fast as the
        # pistons' leakage lets it (a slow simulator's readings span more than their rate).
        last = int(np.argmax(b.cmd_stamp))
        y_last = b.state[min(np.searchsorted(b.state_stamp, b.cmd_stamp[last]), len(b.state) - 1)]
        lo, hi = np.minimum(y_last, b.cmd[last]), np.maximum(y_last, b.cmd[last])
        beyond = np.maximum(lo - y_rest, y_rest - hi)
        assert np.all(beyond <= TELEOP.speed_limit * 0.3), (beyond, y_rest - y_last)
        sag = np.abs(held - y_rest) / (t_held - t_rest)
        assert np.all(sag <= SAG_LIMIT), (sag, SAG_LIMIT)
        # Nobody commanded since; the readings went on (waited for above, not before the
        # simulator said it timed out: loaded, it may have timed out before the kill).
        assert max(b.cmd_stamp) < t_kill + 0.05
        print(f'after the kill: {np.round((y_rest - y_last) * 1e3, 1)} mm from the lengths at '
              f'the last command, {np.round(np.maximum(beyond, 0) * 1e3, 1)} mm beyond them '
              f'and its setpoints, then sagged at {np.round(sag * 1e3, 2)} mm/s over '
              f'{t_held - t_rest:.2f} s')


def test_teleop_stopped_mid_dig_a_new_teleop_ramps_from_the_held_arm(ros, tmp_path):
    # Stopped as an operator stops it (Ctrl-C), not killed: a participant killed with
    # SIGKILL can leave Fast DDS's shared-memory ports so that a process started after it
    # never hears one of the others (eProsima/Fast-DDS#5469; docs/teleoperation.md, "After
    # a crash").
    with _loop(ros, 'dynamics_sim', 'cylinder_to_joint', 'teleop', 'haptic_player') as (b, procs):
        _mid_dig(b)
        d = len(b.diag)
        assert stop(procs['teleop']) == 0
        assert wait_for(lambda: b.said('dynamics_sim', 'timed out', d), timeout=60)
        # A new teleop, the player still playing: it anchors where the arm is and ramps.
        t_restart = time.time()
        log = open(tmp_path / 'teleop.log', 'w')
        procs.update(_start(ros, 'teleop', stdout=log, stderr=subprocess.STDOUT,
                            env_extra={'RCUTILS_CONSOLE_OUTPUT_FORMAT': '{time} {message}'}))

        def new_commands():  # (stamp, command) of the new teleop
            return [(s, c) for c, s in zip(list(b.cmd), list(b.cmd_stamp)) if s >= t_restart]
        assert wait_for(lambda: len(new_commands()) > 50, timeout=180), (
            f'{len(new_commands())} commands from the new teleop; it said:\n'
            f"{(tmp_path / 'teleop.log').read_text()}\ndiagnostics since: {b.diag[d:][-5:]}")
        assert wait_for(lambda: _driving_since(tmp_path / 'teleop.log') is not None, timeout=60)
        t_drive = _driving_since(tmp_path / 'teleop.log')
        assert wait_for(lambda: b.state_stamp[-1] >= t_drive, timeout=60)
        pairs = new_commands()
        s0, new = pairs[0][0], np.array([c for _, c in pairs])
        # Its first command is the lengths the arm has then (held, sagging only with the
        # pistons' leakage while no teleop ran), to the few readings the teleop may be
        # behind the simulator; a jump to the player's mid-cycle target is decimetres.
        # This process may hear the new publisher late (discovery on a busy machine):
        # the commands it missed may have ramped by the speed limits since "driving".
        ramped = TELEOP.speed_limit * max(0.0, s0 - t_drive)
        then = b.state[np.searchsorted(b.state_stamp, t_drive)]  # the arm when it drove
        assert np.all(np.abs(new[0] - then) < 0.02 + ramped), (new[0] - then, s0 - t_drive)
        # No jump, a ramp: a step between two commands is at most what the speed limits
        # give over the time between the teleop's two steps, which a busy machine may
        # stretch (a stall of the teleop or the player; its answers to a backlog of
        # poses stamped 4 ms apart): 0.15 s of it allowed, 18-30 mm, and a jump to the
        # player's target is decimetres.
        steps = np.abs(np.diff(new, axis=0))
        share = steps / (TELEOP.speed_limit * 0.15)
        worst = np.unravel_index(np.argmax(share), share.shape)
        stamps = np.array([s for s, _ in pairs])
        assert share.max() < 1.0, (
            f'step {steps[worst] * 1e3:.1f} mm of cylinder {worst[1]} at command {worst[0]} '
            f'of {len(new)}, {stamps[worst[0] + 1] - stamps[worst[0]]:.3f} s after the one before')
        print(f"new teleop's first command heard {s0 - t_drive:.3f} s after it drove, "
              f'{np.max(np.abs(new[0] - then)) * 1e3:.1f} mm from the lengths then, '
              f'largest step {np.max(np.abs(np.diff(new, axis=0))) * 1e3:.2f} mm')
        assert _inside_the_strokes(b.cmd)


def test_simulator_gone_the_teleop_stops_and_drives_again_on_the_next_press(ros, tmp_path):
    with _loop(ros, 'dynamics_sim', 'cylinder_to_joint', 'teleop', logs=tmp_path) as (b, procs):
        b.hand, b.pressed = (0.0, 0.0, 0.0), True
        assert wait_for(lambda: len(b.cmd) > 50 and len(b.state) > 50, timeout=180)
        d = len(b.diag)
        # Stopped, not killed: to the teleop a crash is the same silence, and a simulator
        # started after a SIGKILL may never be heard (see the teleop's restart above).
        rc = stop(procs['dynamics_sim'])
        assert rc == 0, (f'dynamics_sim exited {rc} on Ctrl-C; its stderr ends: '
                         + (tmp_path / 'dynamics_sim.log').read_text()[-3000:])
        # The kinematics node reports stale input; the teleop stops commanding.
        assert wait_for(lambda: b.said('cylinder_to_joint', 'stale', d), timeout=60)
        assert wait_for(lambda: b.said('teleop', 'cylinder state lost', d), timeout=60)
        # What answers a pose sent after this was heard (by the stamps: a starved machine
        # may deliver here, after the diagnostics, what the teleop sent before).
        t_lost, f = time.time(), len(b.force)
        assert wait_for(lambda: len(b.force) > f + 200, timeout=60)  # 1 s of poses
        assert max(b.cmd_stamp) < t_lost, 'the teleop kept commanding a machine it cannot see'
        after = [x for x, s in zip(list(b.force), list(b.force_stamp)) if s >= t_lost]
        assert after and all(np.all(x == 0) for x in after)
        # The simulator back, the deadman still pressed: held, no command yet.
        d = len(b.diag)
        procs.update(_start(ros, 'dynamics_sim'))
        k = len(b.state)
        assert wait_for(lambda: len(b.state) > k + 100, timeout=180)
        assert wait_for(lambda: b.said('teleop', 'press the deadman again', d), timeout=60)
        n = len(b.cmd)
        # Released, pressed: the loop resumes.
        b.pressed = False
        assert wait_for(lambda: b.said('teleop', 'deadman released', d), timeout=60)
        b.pressed = True
        assert wait_for(lambda: len(b.cmd) > n + 50 and b.said('teleop', 'driving', d), timeout=60)
        assert np.max(np.abs(b.cmd[-1] - b.state[-1])) < 5e-3  # from where the machine is
        assert _inside_the_strokes(b.cmd)


def test_a_link_that_drops_holds_the_machine_and_the_loop_resumes_on_the_next_press(ros):
    """
    The machine's side (MACHINE_SIDE) through the link node at 200 ms round trip.

    With jitter and loss: no hold while it is up; down both ways past
    state_lost_timeout, the teleop stops commanding and the machine's own watchdog
    closes its valves; up again, the teleop holds the machine where it is until the
    deadman's next press, and then drives.
    """
    from backhoe_teleop.link import one_way
    from backhoe_teleop.link_node import Link
    from rclpy.parameter import Parameter

    way = one_way(0.2)
    b = ros.add(Bench(ros.context))
    link = ros.add(Link(context=ros.context, parameter_overrides=[
        Parameter(f'{d}.{k}', value=getattr(way, k)) for d in ('to_operator', 'to_machine')
        for k in ('delay', 'jitter', 'loss')]))
    ros.start()
    crossing = [f'{t.name}:={t.under(MACHINE_SIDE)}' for t in (CYLINDER_STATE, CYLINDER_COMMAND)]
    procs = {'dynamics_sim': ros2_run(
        'backhoe_dynamics', 'dynamics_sim', '--ros-args', '-p', 'publish_rate:=200.0',
        *(a for r in crossing for a in ('-r', r)), domain_id=ros.domain_id,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)}
    procs.update(_start(ros, 'teleop'))
    try:
        b.hand, b.pressed = (0.0, 0.0, 0.0), True
        assert wait_for(lambda: len(b.cmd) > 50 and b.said('teleop', 'driving'), timeout=180)
        d, k = len(b.diag), len(b.state)
        assert wait_for(lambda: len(b.state) > k + 400, timeout=120)  # 2 s through it
        # No hold but the bench's own stylus' (its timer in this process, which a busy
        # machine can stall past pose_timeout): the link's delay is no fault.
        held = [m for n, _, m in b.diag[d:] if 'teleop' in n and 'holding' in m
                and 'device pose' not in m]
        assert not held, held

        def connected(up):
            return all(r.successful for r in link.set_parameters([
                Parameter(f'{way}.connected', value=up) for way in ('to_operator', 'to_machine')]))

        assert connected(False)
        assert wait_for(lambda: b.said('teleop', 'cylinder state lost', d), timeout=60)
        assert wait_for(lambda: b.said('dynamics_sim', 'command timed out: valves closed', d),
                        timeout=60)
        assert connected(True)
        d, k = len(b.diag), len(b.state)
        assert wait_for(lambda: len(b.state) > k + 100, timeout=60)
        assert wait_for(lambda: b.said('teleop', 'press the deadman again', d), timeout=60)
        # Held where the machine is until then: what it sends is what the sensors read.
        assert wait_for(lambda: len(b.state) > k + 200, timeout=60)
        assert np.max(np.abs(b.cmd[-1] - b.state[-1])) < 5e-3
        n = len(b.cmd)
        b.pressed = False
        assert wait_for(lambda: b.said('teleop', 'deadman released', d), timeout=60)
        b.pressed = True
        assert wait_for(lambda: len(b.cmd) > n + 50 and b.said('teleop', 'driving', d),
                        timeout=60)
        assert _inside_the_strokes(b.cmd)
    finally:
        for p in procs.values():
            stop(p)


def test_a_stylus_that_stops_sends_nan_or_jumps_holds_the_machine(ros):
    with _loop(ros, 'dynamics_sim', 'cylinder_to_joint', 'teleop') as (b, procs):
        b.hand, b.pressed = (0.0, 0.0, 0.0), True
        assert wait_for(lambda: b.said('teleop', 'driving'), timeout=180)
        for fault, reason in [((float('nan'), 0.0, 0.0), 'NaN'),
                              ((0.0, 1.0, 0.0), 'jumped'),  # a metre in one sample
                              (None, 'too old')]:  # the stream stops
            # The bench's stylus (its timer in this process) can stall on a busy machine:
            # a hold for that before the fault's clears the last pose, and the clutch
            # then takes the fault's first pose.  Such a trial is tried again once driving.
            for _ in range(5):
                d = len(b.diag)
                b.hand = fault
                said = wait_for(lambda r=reason: b.first_said('teleop', (r, 'too old'), d),
                                timeout=60)
                if said is None or said[0] == reason:
                    break
                b.hand = (0.0, 0.0, 0.0)
                assert wait_for(lambda: b.said('teleop', 'driving', said[1]), timeout=60)
            assert said is not None and said[0] == reason, (reason, said)
            d = said[1]
            n = len(b.force)
            if fault is not None:
                assert wait_for(lambda: len(b.force) > n + 20, timeout=60)
            b.hand = (0.0, 0.0, 0.0)  # back to normal: driving again
            # Said after the hold was (a "driving" said before it, on a busy machine,
            # would start the next fault in this hold, whose clutch takes any jump).
            assert wait_for(lambda: b.said('teleop', 'driving', d), timeout=60), (
                reason, [m for n, _, m in b.diag[d:] if 'teleop' in n][-5:])
        assert _inside_the_strokes(b.cmd)
        assert max(np.linalg.norm(x) for x in b.force) <= TELEOP.max_force + 1e-9


def _bad_file(tmp_path, package, shipped, edit):
    raw = yaml.safe_load(params_path(shipped, package).read_text())
    edit(raw)
    path = tmp_path / f'bad_{shipped}.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


GEOMETRY_FAULTS = {  # name: (edit of jd47.yaml, the key the message must name)
    'missing_key': (lambda r: r['linkage']['boom'].pop('r_1A'), 'linkage.boom.r_1A'),
    'wrong_type': (lambda r: r['cylinders'].__setitem__('relief_pressure', 'high'),
                   'cylinders.relief_pressure'),
    'inches': (lambda r: r['dh'].__setitem__('a', [9.91, 55.31, 38.89, 15.69]), 'dh.a'),
    'cannot_close': (lambda r: r['cylinders']['max_length'].__setitem__(4, 1.2),
                     'cylinders.max_length[4]'),
}
CASES = [  # (package, executable, parameter, file's package, shipped file, edit, key)
    *[('backhoe_kinematics', 'cylinder_to_joint', 'geometry', 'backhoe_kinematics', 'jd47', *f)
      for f in GEOMETRY_FAULTS.values()],
    ('backhoe_teleop', 'teleop', 'geometry', 'backhoe_kinematics', 'jd47',
     *GEOMETRY_FAULTS['inches']),
    ('backhoe_dynamics', 'dynamics_sim', 'geometry', 'backhoe_kinematics', 'jd47',
     *GEOMETRY_FAULTS['cannot_close']),
    ('backhoe_teleop', 'teleop', 'teleop', 'backhoe_teleop', 'touch_jd47',
     lambda r: r['safety'].pop('state_lost_timeout'), 'safety.state_lost_timeout'),
    ('backhoe_dynamics', 'dynamics_sim', 'dynamics', 'backhoe_dynamics', 'jd47',
     lambda r: r['hydraulics'].__setitem__('pump_flow', [1.0]), 'hydraulics.pump_flow'),
]


@pytest.mark.parametrize('pkg, exe, param, file_pkg, shipped, edit, key', CASES,
                         ids=[f'{c[1]}-{c[2]}-{c[6]}' for c in CASES])
def test_a_malformed_parameter_file_stops_a_node_with_exit_2_naming_file_and_key(
        tmp_path, ros, pkg, exe, param, file_pkg, shipped, edit, key):
    path = _bad_file(tmp_path, file_pkg, shipped, edit)
    proc = ros2_run(pkg, exe, '--ros-args', '-p', f'{param}:={path}', domain_id=ros.domain_id,
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 2, (out, err)
    assert str(path) in err and key in err, err
    assert 'Traceback' not in err + out
