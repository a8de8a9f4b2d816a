"""dynamics_sim and cylinder_to_joint together: real rclpy, in this process, no launch."""
from __future__ import annotations

import time

from backhoe_dynamics.node import DynamicsSim
from backhoe_interfaces.msg import CylinderCommand, CylinderState
from backhoe_kinematics.node import CylinderToJoint
from backhoe_ros.names import (BUCKET_LOAD, CYLINDER_COMMAND, CYLINDER_STATE, DIAGNOSTICS,
                               in_namespace, JOINT_STATES, RESET_TERRAIN, SIM_JOINT_STATES,
                               TERRAIN)
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState


class Operator(Node):
    def __init__(self, context):
        super().__init__('operator', context=context)
        self.pub = self.create_publisher(CylinderCommand, CYLINDER_COMMAND.root, 10)
        self.states, self.truth, self.measured, self.diags = [], {}, {}, []
        self.create_subscription(CylinderState, CYLINDER_STATE.root, self.states.append, 100)
        key = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)  # noqa: E731
        self.create_subscription(JointState, SIM_JOINT_STATES.root,
                                 lambda m: self.truth.__setitem__(key(m), m), 100)
        self.create_subscription(JointState, JOINT_STATES.root,
                                 lambda m: self.measured.__setitem__(key(m), m), 100)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS.name,
                                 lambda m: self.diags.extend(m.status), 100)

    def command(self, length, velocity=(0.0,) * 5):
        msg = CylinderCommand()
        msg.length = [float(v) for v in length]
        msg.velocity = [float(v) for v in velocity]
        self.pub.publish(msg)

    def hold_for(self, seconds, length, rate=50.0, until=None):
        """Command `length` at `rate` for `seconds`, or until `until()` is true."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.command(length)
            time.sleep(1.0 / rate)
            if until is not None and until():
                return True
        return until is None


@pytest.fixture
def rig(ros):
    # 100 Hz of sensor readings (not the default 500) so that three nodes and the test in
    # one Python process leave the 1 kHz physics its real time on two cores.
    sim = ros.add(DynamicsSim(context=ros.context, parameter_overrides=[
        Parameter('geometry', value='jd47'), Parameter('publish_rate', value=100.0)]))
    kin = ros.add(CylinderToJoint(context=ros.context))
    op = ros.add(Operator(ros.context))
    ros.start()
    assert wait_for(lambda: len(op.states) > 10 and len(op.measured) > 10, timeout=60)
    return sim, kin, op


def test_kinematics_node_reproduces_the_sim_ground_truth(rig):
    sim, kin, op = rig
    geom = sim.geom
    y0 = np.array(op.states[-1].length)
    target = y0.copy()
    target[3] += 0.08  # move the stick, so that the comparison is not of a still arm

    def enough():  # readings of both, some of them while the stick moves
        common = set(op.truth) & set(op.measured)
        return len(common) > 60 and any(abs(op.truth[k].velocity[2]) > 0.05 for k in common)
    assert op.hold_for(120.0, target, until=enough)
    common = sorted(set(op.truth) & set(op.measured))
    err = max(np.max(np.abs(np.array(op.truth[k].position) - np.array(op.measured[k].position)))
              for k in common)
    assert err < 1e-6
    moving = [k for k in common if abs(op.truth[k].velocity[2]) > 0.05]
    assert moving, 'the stick never moved'
    verr = max(np.max(np.abs(np.array(op.truth[k].velocity) - np.array(op.measured[k].velocity)))
               for k in moving)
    assert verr < 1e-6
    assert geom.name == 'jd47'


def test_step_command_is_followed_and_a_bad_one_refused(rig):
    sim, kin, op = rig
    c = sim.geom.cylinders
    y0 = np.array(op.states[-1].length)
    target = y0.copy()
    target[4] = y0[4] - 0.1  # bucket
    t0 = sim.sim.t
    assert op.hold_for(120.0, target,
                       until=lambda: abs(op.states[-1].length[4] - target[4]) < 1e-3)
    # 0.1 m at the pump-limited 0.21 m/s, then the servo law's approach: about 2 s of the
    # simulator's time (its own clock: a loaded machine slows the wall's, not this).
    assert sim.sim.t - t0 < 5.0
    op.hold_for(0.3, target)
    lengths = np.array([s.length for s in op.states])
    assert np.all(lengths >= c.min_length - 1e-12) and np.all(lengths <= c.max_length + 1e-12)
    # Past the stroke: refused with a diagnostic, the machine keeps the last good command.
    bad = target.copy()
    bad[2] = c.max_length[2] + 0.05
    n = len(op.diags)
    boom_before = op.states[-1].length[2]
    op.hold_for(0.3, bad)
    assert wait_for(lambda: any('refused' in d.message for d in op.diags[n:]), timeout=60)
    assert sim.refused > 0
    np.testing.assert_allclose(sim.sim.command.length, target)
    # The boom did not go for it (it may settle by a millimetre or two when its valve
    # closes on the command timeout: the oil compresses under the held load).
    assert abs(op.states[-1].length[2] - boom_before) < 3e-3


def test_without_commands_the_valves_close_and_the_arm_holds(rig):
    sim, kin, op = rig
    y0 = np.array(op.states[-1].length)
    target = y0.copy()
    target[3] -= 0.1
    op.hold_for(0.3, target)  # stop while the stick is on its way
    assert sim.sim.command.active

    def held():
        """(before, after) over 50 readings with the valves shut; None if a command came."""
        taken = sim.commands
        assert wait_for(lambda: not sim.sim.command.active, timeout=60)
        # The valves close (spool lag, oil compressing): the arm comes to rest, then stays.
        assert wait_for(lambda: np.max(np.abs(op.states[-1].velocity)) < 2e-3, timeout=60)
        n = len(op.states)
        before = np.array(op.states[-1].length)
        assert wait_for(lambda: len(op.states) > n + 50, timeout=60)  # 50 readings later
        # A starved executor may take a queued command after the timeout closed the
        # valves: it opens them again, and that window says nothing of the hold.
        return (before, np.array(op.states[-1].length)) if sim.commands == taken else None
    # The queue holds 10 commands: after as many spoiled windows, none is left.
    window = next((w for w in (held() for _ in range(11)) if w is not None), None)
    assert window is not None, 'commands still coming after 11 windows'
    before, after = window
    assert np.max(np.abs(after - before)) < 1e-3  # holds (leakage sag only)
    assert wait_for(lambda: any('timed out' in d.message for d in op.diags), timeout=60)


def test_sensor_noise_and_quantisation(ros):
    """Noise off: the readings are the truth; noise on: spread as asked; quantised: on the grid."""
    sim = ros.add(DynamicsSim(context=ros.context, parameter_overrides=[
        Parameter('publish_rate', value=100.0), Parameter('noise_length', value=0.001),
        Parameter('noise_force', value=50.0), Parameter('quantisation_length', value=0.0005)]))
    op = ros.add(Operator(ros.context))
    ros.start()
    assert wait_for(lambda: len(op.states) > 150, timeout=60)
    L = np.array([s.length for s in op.states[20:]])
    F = np.array([s.force for s in op.states[20:]])
    # The arm holds still (valves closed): what varies is the sensors' noise.
    assert 0.0006 < np.std(L[:, 3]) < 0.0015
    assert 20.0 < np.std(F[:, 3]) < 80.0
    np.testing.assert_allclose(L / 0.0005, np.round(L / 0.0005), atol=1e-6)
    assert sim.noise == (0.001, 0.0, 50.0)


def test_the_terrain_and_the_load_are_published_and_a_reset_starts_over(rig):
    """
    Push the bucket into the ground with the boom.

    The published load fills and the terrain cloud shows the cut; backhoe/sim/reset_terrain
    (a real service call) flattens it and empties the bucket.
    """
    from backhoe_interfaces.msg import BucketLoad
    from sensor_msgs.msg import PointCloud2
    from std_srvs.srv import Trigger

    sim, _, op = rig
    loads, clouds = [], []
    op.create_subscription(BucketLoad, BUCKET_LOAD.root, loads.append, 10)
    op.create_subscription(PointCloud2, TERRAIN.root, clouds.append, 2)
    ground = sim.params.soil.ground_height

    def heights(cloud):
        return np.frombuffer(bytes(cloud.data), dtype='<f4').reshape(-1, 3)[:, 2]

    assert wait_for(lambda: clouds and loads, timeout=60)
    n_cells = int(sim.sim.terrain.grid[3] * sim.sim.terrain.grid[4])
    assert clouds[-1].width == n_cells and clouds[-1].header.frame_id == 'backhoe_base'
    assert np.allclose(heights(clouds[-1]), ground, atol=1e-6)
    y = np.array(op.states[-1].length)
    y[2] = sim.geom.cylinders.max_length[2] - 0.01  # extending the boom lowers the bucket
    assert op.hold_for(60.0, y, until=lambda: loads[-1].volume > 0.005)
    load = loads[-1]
    assert load.mass == pytest.approx(load.volume * sim.params.soil.material.density, abs=5.0)
    n = len(clouds)
    assert wait_for(lambda: len(clouds) > n, timeout=60)
    assert heights(clouds[-1]).min() < ground - 0.01  # the cut shows
    client = op.create_client(Trigger, in_namespace('', RESET_TERRAIN))
    assert client.wait_for_service(timeout_sec=60)
    op.command(op.states[-1].length)  # hold where it is
    future = client.call_async(Trigger.Request())
    assert wait_for(future.done, timeout=60) and future.result().success
    k = len(loads)
    assert wait_for(lambda: len(loads) > k, timeout=60)
    # Flat and empty (the bucket, still below the ground, starts a new cut at once).
    assert loads[-1].dumped == 0 and loads[-1].dumps == 0
    assert wait_for(lambda: np.all(heights(clouds[-1]) >= ground - 0.05), timeout=60)
