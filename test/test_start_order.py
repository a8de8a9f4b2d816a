"""
The closed loop started in the worst order: the player first and the simulator last.

Each process waits on the others by itself (the player until the teleop engages, the
teleop until it has a state); the test only waits for each to show up in the graph before
starting the next.  The simulator starts as after install, its numba cache empty.  All
four at once is test_closed_loop's cycle in position mode.
"""
from __future__ import annotations

from pathlib import Path
import subprocess

from backhoe_teleop import load_teleop_params
from conftest import wait_for
import numpy as np
import pytest
from ros2run import ros2_run, stop
from test_closed_loop import Watcher

NODES = {  # executable: (package, node name, arguments)
    'haptic_player': ('backhoe_teleop', 'haptic_player', ['-p', 'rate:=250.0']),
    'teleop': ('backhoe_teleop', 'teleop', []),
    'cylinder_to_joint': ('backhoe_kinematics', 'cylinder_to_joint', []),
    'dynamics_sim': ('backhoe_dynamics', 'dynamics_sim', ['-p', 'publish_rate:=200.0']),
}


ORDER = ['haptic_player', 'teleop', 'cylinder_to_joint', 'dynamics_sim']


@pytest.mark.realtime
def test_the_cycle_reaches_the_machine_in_the_worst_start_order(ros):
    import backhoe_dynamics  # its first start after install: numba compiles it all

    cache = Path(backhoe_dynamics.__file__).parent / '__pycache__'
    for f in [*cache.glob('*.nbi'), *cache.glob('*.nbc')]:
        f.unlink()
    w = ros.add(Watcher(ros.context))
    ros.start()
    procs = {}
    try:
        for exe in ORDER:
            pkg, name, args = NODES[exe]
            procs[exe] = ros2_run(pkg, exe, '--ros-args', *args, domain_id=ros.domain_id,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            # up before the next one starts
            assert wait_for(lambda n=name: n in w.get_node_names(), timeout=120), name
        player = procs['haptic_player']
        player.wait(timeout=600)
        assert player.returncode == 0
    finally:
        for p in procs.values():
            stop(p)
    G = np.array(w.target)
    T = np.array(w.truth)
    assert len(G) > 500 and len(T) > 500
    # The whole cycle reached the machine: the target went out, down and back (the
    # report's cycle spans metres in reach and height), and the bucket followed it.
    assert np.ptp(G[:, 1]) > 1.0 and np.ptp(G[:, 3]) > 0.5, (np.ptp(G[:, 1:], axis=0))
    idx = np.clip(np.searchsorted(T[:, 0], G[:, 0]), 0, len(T) - 1)
    for k in (1, 3):
        assert np.corrcoef(T[idx, k], G[:, k])[0, 1] > 0.8
    F = np.linalg.norm(np.array(w.force)[:, 1:4], axis=1)
    limit = load_teleop_params('touch_jd47').max_force
    print(f'target spans {np.round(np.ptp(G[:, 1:], axis=0), 2)} m, '
          f'{np.mean(F > 0.99 * limit):.0%} of forces at the limit')
    assert F.max() <= limit + 1e-9
    # Never pinned at the device's limit, as a teleop anchored mid-cycle was.
    assert np.mean(F > 0.99 * limit) < 0.5
