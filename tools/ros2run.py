"""
Start an executable the way `ros2 run PKG EXE` resolves it, and stop it cleanly.

There is no ros2cli on the PyPI machines; `ros2 run` only looks up <ament prefix of
PKG>/lib/PKG/EXE, which this does too, so what the tests, the demo and the benchmarks start
is exactly what `ros2 run` would start on the lab PC.  ``loop_nodes`` starts the machine's
side and the teleop the way the demo and the tests across processes do; ``wait_for``
polls a condition with a generous limit (the tests' too, through conftest);
``process_cpu_s`` reads the CPU a process has taken, ``processes_cpu_s`` that of each
of several (the demo's and the benchmarks');
``add_rate_arguments`` gives the demo and the soak the loop's rates.
"""
from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import time

# 200 Hz of sensor readings and a 250 Hz stylus (the real ones: 500 Hz and 1 kHz) so that
# five Python processes leave the 1 kHz physics its real time on two cores.
SENSOR_RATE, STYLUS_RATE = 200.0, 250.0


def add_rate_arguments(ap) -> None:
    """Give an argparse parser --stylus-rate and --sensor-rate (Hz), from env or the above."""
    ap.add_argument('--stylus-rate', type=float,
                    default=float(os.environ.get('STYLUS_RATE', STYLUS_RATE)),
                    help="haptic_player rate, Hz (env STYLUS_RATE; the device's is 1 kHz; "
                         f'{STYLUS_RATE:.0f} leaves a 2-core machine enough for the 1 kHz '
                         'physics)')
    ap.add_argument('--sensor-rate', type=float,
                    default=float(os.environ.get('SENSOR_RATE', SENSOR_RATE)),
                    help='dynamics_sim publish rate, Hz (env SENSOR_RATE; its default is 500)')


def wait_for(predicate, timeout=60.0, period=0.005):
    """
    Poll predicate until true or timeout; return its last value.

    The limit is generous: a true condition returns at once, and a busy machine may
    take many times longer than an idle one.
    """
    end = time.monotonic() + timeout
    while True:
        value = predicate()
        if value or time.monotonic() > end:
            return value
        time.sleep(period)


def executable(pkg: str, exe: str) -> Path:
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(pkg)) / 'lib' / pkg / exe


def ros2_run(pkg: str, exe: str, *args: str, domain_id: int | None = None,
             env_extra: dict | None = None, **popen) -> subprocess.Popen:
    """
    Popen of `ros2 run pkg exe args...`.

    On loopback only, in its own process group, with the environment's variables and
    env_extra's.
    """
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1',
               **(env_extra or {}))
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    path = executable(pkg, exe)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'ros2 run {pkg} {exe}: {path} is not an executable')
    return subprocess.Popen([str(path), *args], env=env, start_new_session=True, **popen)


def process_cpu_s(pid: int) -> float:
    """
    Return the CPU time (user + system, s) process pid has taken so far, from /proc.

    Also of one that has ended and is not yet reaped (Popen.poll, wait): its total.
    """
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def processes_cpu_s(procs: dict) -> dict:
    """Return :func:`process_cpu_s` of each of procs (name -> Popen); NaN for one reaped."""
    def one(proc):
        try:
            return process_cpu_s(proc.pid)
        except OSError:  # reaped: its /proc entry is gone
            return float('nan')
    return {name: one(proc) for name, proc in procs.items()}


def stop(proc: subprocess.Popen, grace: float = 5.0) -> int:
    """SIGINT, then SIGKILL after `grace` s (rclpy can ignore SIGTERM when stuck)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.wait()


def loop_nodes(domain_id: int, sensor_rate: float, mode: str = 'position', link: float = 0.0,
               **popen) -> dict:
    """
    Start dynamics_sim, cylinder_to_joint and teleop; name -> Popen.

    sensor_rate: the simulator's readings (Hz); mode: the teleop's.  With link (s of round
    trip) > 0 a fourth, backhoe_teleop link, between the machine's side (MACHINE_SIDE: the
    two topics that cross, as backhoe_teleop.link.one_way each way) and the operator's.
    The simulator's ground truth stays in the root, for the figures (nothing of the
    machine's would carry it).
    """
    from backhoe_ros.names import CYLINDER_COMMAND, CYLINDER_STATE, MACHINE_SIDE
    from backhoe_teleop.link import one_way

    crossing = [] if link <= 0 else [
        arg for t in (CYLINDER_STATE, CYLINDER_COMMAND)
        for arg in ('-r', f'{t.name}:={t.under(MACHINE_SIDE)}')]
    run = {'domain_id': domain_id, **popen}
    procs = {
        'dynamics_sim': ros2_run('backhoe_dynamics', 'dynamics_sim', '--ros-args', '-p',
                                 f'publish_rate:={sensor_rate}', *crossing, **run),
        'cylinder_to_joint': ros2_run('backhoe_kinematics', 'cylinder_to_joint', **run),
        'teleop': ros2_run('backhoe_teleop', 'teleop', '--ros-args', '-p', f'mode:={mode}',
                           **run),
    }
    if link > 0:
        way = one_way(link)
        settings = [arg for d in ('to_operator', 'to_machine')
                    for k in ('delay', 'jitter', 'loss')
                    for arg in ('-p', f'{d}.{k}:={getattr(way, k)}')]
        procs['link'] = ros2_run('backhoe_teleop', 'link', '--ros-args', '-p',
                                 f'machine_namespace:={MACHINE_SIDE}', *settings, **run)
    return procs
