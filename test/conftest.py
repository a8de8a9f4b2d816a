"""
Shared fixtures.

Machines, sample sets over the stroke box, and a real rclpy context on a domain of its own
for each test (no DDS traffic leaves loopback); wait_for is tools/ros2run's.
"""
from __future__ import annotations

import contextlib
import fcntl
import itertools
import os
import re
import threading
import zlib

import backhoe_kinematics as bk
import numpy as np
import pytest
from ros2run import wait_for  # noqa: F401  (the tests take it from here)

# Before anything starts rclpy: discovery stays on this machine.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

MACHINES = ('jd47', 'bobcat435')


def _loadgroup_splits_groups() -> bool:
    """
    Tell whether pytest-xdist's ``--dist loadgroup`` would spread an xdist_group over workers.

    pytest 9.2 drops the group a worker writes into each test's id, and pytest-xdist up to
    3.8.0 has nothing else (pytest-xdist issue 1386): the groups are split without a word.
    """
    from importlib.metadata import version

    def release(name):
        return tuple(int(p) for p in re.findall(r'\d+', version(name))[:3])
    return release('pytest') >= (9, 2) and release('pytest-xdist') <= (3, 8, 0)


def pytest_configure(config):
    # A group's tests may read what an earlier one wrote (test_workspace's README lines).
    if config.getoption('dist', 'no') == 'loadgroup' and _loadgroup_splits_groups():
        raise pytest.UsageError(
            f'pytest {pytest.__version__} and this pytest-xdist do not keep an xdist_group '
            'on one worker: install the versions of tools/constraints.txt (make setup)')
    config.addinivalue_line(
        'markers', 'realtime: the five-process closed loop, which needs the simulator in '
        "real time beside four other processes (numba; .ci/run's job without it leaves these out)")


def _domains():
    """
    Yield the ROS_DOMAIN_IDs of this process' tests, 1-200, a new one each time.

    Runs started side by side start apart (by their pid, or pytest-xdist's run id), and
    the workers of one run (``make test`` runs two) take turns, so none shares a domain.
    """
    worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:])
    workers = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
    run = os.environ.get('PYTEST_XDIST_TESTRUNUID') or str(os.getpid())
    start = zlib.crc32(run.encode()) % 40 * 5
    for k in itertools.count():
        yield 1 + (start + worker + workers * k) % 200


_domain = _domains()


def fresh_domain() -> int:
    """Return a ROS_DOMAIN_ID no other test of the run is on (for a test without ros)."""
    return next(_domain)


_locks = []  # the folder of the run's locks, shared by its pytest-xdist workers


@pytest.fixture(scope='session', autouse=True)
def _run_locks(tmp_path_factory):
    if 'PYTEST_XDIST_WORKER' in os.environ:  # the workers' basetemps share this parent
        _locks.append(tmp_path_factory.getbasetemp().parent)


@contextlib.contextmanager
def machine_share(alone: bool = False):
    """
    Hold the machine, alone or shared with the run's other tests (pytest-xdist workers).

    A realtime test (the five-process loop, which needs the simulator in real time) holds
    it alone: the other worker finishes its test first and starts its next one after.
    A gate taken before either lock lets a waiting realtime test in before the other
    worker's next test.  Module fixtures that run long hold it shared too.
    """
    if not _locks:  # one process: every test is alone
        yield
        return
    with open(_locks[0] / 'machine.gate', 'a') as gate, \
            open(_locks[0] / 'machine.lock', 'a') as lock:
        fcntl.flock(gate, fcntl.LOCK_EX)
        fcntl.flock(lock, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        fcntl.flock(gate, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


@pytest.fixture(autouse=True)
def _machine(request):
    with machine_share(alone=request.node.get_closest_marker('realtime') is not None):
        yield


@pytest.fixture(scope='session', params=MACHINES)
def geom(request):
    return bk.load_geometry(request.param)


def stroke_samples(geom, n_grid=7, n_swing=13, n_random=20000, seed=0):
    """
    Cylinder lengths over the whole stroke box.

    A grid of the boom, stick and bucket strokes (ends included) at swing angles across the
    arc, plus uniform random samples.  The swing cylinders are one degree of freedom: their
    lengths come from theta_1.
    """
    lo, hi = geom.joint_range
    c = geom.cylinders
    rng = np.random.default_rng(seed)
    axes = [np.linspace(c.min_length[i], c.max_length[i], n_grid) for i in (2, 3, 4)]
    swing = np.linspace(lo[0], hi[0], n_swing)
    grid = np.array(np.meshgrid(swing, *axes, indexing='ij')).reshape(4, -1).T
    theta = np.zeros((len(grid), 4)) + 0.5 * (lo + hi)
    theta[:, 0] = grid[:, 0]
    y_swing = bk.joints_to_cylinders(geom, theta)[:, :2]
    return np.vstack([np.column_stack([y_swing, grid[:, 1:]]),
                      bk.random_cylinder_lengths(geom, n_random, rng)])


@pytest.fixture(scope='session')
def samples(geom):
    return stroke_samples(geom)


class RosEnv:
    """A context on its own ROS_DOMAIN_ID with an executor spinning in a thread."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.domain_id = fresh_domain()
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self.nodes = []

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.01)

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def start(self):
        self._thread.start()

    def stop(self):
        """Stop and join the executor: no callback of the nodes runs after this."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)

    def close(self):
        # Stop and join the executor before shutting rclpy down (README, "ROS 2 from PyPI").
        self.stop()
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()


@pytest.fixture
def ros():
    env = RosEnv()
    yield env
    env.close()


# replay's wait for its subscribers (it stops waiting once every topic has one): its
# default 2 s is shorter than discovery can take on a busy machine.
REPLAY_WAIT = ('--wait', '20')


def run_tool(ros, pkg, exe, *args, timeout=30):
    """
    Run a command-line tool (`ros2 run pkg exe args`) on the test's domain to its end.

    (exit status, everything it printed).
    """
    from pathlib import Path
    import subprocess
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tools'))
    from ros2run import ros2_run, stop

    proc = ros2_run(pkg, exe, *args, domain_id=ros.domain_id, stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    finally:
        stop(proc)
    return proc.returncode, out
