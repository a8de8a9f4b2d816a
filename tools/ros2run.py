"""
Start an executable the way `ros2 run PKG EXE` resolves it, and stop it cleanly.

There is no ros2cli on the PyPI machines; `ros2 run` only looks up <ament prefix of
PKG>/lib/PKG/EXE, which this does too, so what the tests, the demo and the benchmarks start
is exactly what `ros2 run` would start on the lab PC.
"""
from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess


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


def stop(proc: subprocess.Popen, grace: float = 5.0) -> int:
    """SIGINT, then SIGKILL after `grace` s (rclpy can ignore SIGTERM when stuck)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.wait()
