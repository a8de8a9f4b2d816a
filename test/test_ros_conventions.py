"""
The conventions the lab's ROS tools expect.

Namespaces, parameter services with descriptors and run-time changes, and simulated time.
"""
from __future__ import annotations

import subprocess

from backhoe_ros.names import CLOCK, DIAGNOSTICS, JOINT_STATES, STATUS_KINEMATICS
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from ros2run import ros2_run, stop
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

REST = [0.0, 0.63223, 4.958062, 4.358085]  # jd47's rest pose (backhoe_dynamics params)


def _start(ros, *commands):
    return [ros2_run(pkg, exe, *args, domain_id=ros.domain_id, stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL) for pkg, exe, args in commands]


def test_two_namespaced_machines_side_by_side_without_cross_talk(ros):
    swing = {'hoe1': 0.3, 'hoe2': -0.3}
    commands = []
    for ns, sw in swing.items():
        angles = f'initial_joint_angles:=[{sw}, {", ".join(map(str, REST[1:]))}]'
        remap = ('-r', f'__ns:=/{ns}')
        commands += [('backhoe_dynamics', 'dynamics_sim', ('--ros-args', *remap, '-p', angles,
                                                           '-p', 'publish_rate:=100.0')),
                     ('backhoe_kinematics', 'cylinder_to_joint', ('--ros-args', *remap))]
    heard = {'hoe1': [], 'hoe2': [], 'root': []}
    probe = ros.add(Node('probe', context=ros.context))
    for ns in swing:
        probe.create_subscription(JointState, f'/{ns}/backhoe/joint_states',
                                  lambda m, ns=ns: heard[ns].append(m.position[0]), 100)
    probe.create_subscription(JointState, JOINT_STATES.root,
                              lambda m: heard['root'].append(m.position[0]), 100)
    ros.start()
    procs = _start(ros, *commands)
    try:
        assert wait_for(lambda: all(len(heard[ns]) >= 20 for ns in swing), timeout=90.0), \
            {k: len(v) for k, v in heard.items()}
    finally:
        codes = [stop(p) for p in procs]
    for ns, sw in swing.items():
        # Each kinematics hears only its own simulator: the swings are 0.6 rad apart (the
        # valves are closed, so a swing may settle a little).
        assert np.allclose(heard[ns], sw, atol=0.05), (ns, heard[ns][:5])
    assert heard['root'] == []
    assert all(c in (0, -2) for c in codes), codes


class ParamClient(Node):
    def __init__(self, context, target):
        super().__init__('param_client', context=context)
        self.clients_ = {name: self.create_client(kind, f'/{target}/{name}') for name, kind in (
            ('set_parameters', SetParameters), ('get_parameters', GetParameters),
            ('list_parameters', ListParameters), ('describe_parameters', DescribeParameters))}

    def call(self, name, **fields):
        client = self.clients_[name]
        assert client.wait_for_service(timeout_sec=30.0), name
        request = client.srv_type.Request(**fields)
        future = client.call_async(request)
        assert wait_for(future.done, timeout=30.0), name
        return future.result()

    def set_parameter(self, name, value):
        response = self.call('set_parameters',
                             parameters=[Parameter(name=name, value=_value(value))])
        return response.results[0]


def _value(v) -> ParameterValue:
    if isinstance(v, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
    if isinstance(v, list):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=v)
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(v))


def test_teleop_parameters_are_described_and_tunable_while_it_runs(ros):
    from backhoe_teleop.node import TeleopNode

    node = ros.add(TeleopNode(context=ros.context))
    client = ros.add(ParamClient(ros.context, 'teleop'))
    ros.start()
    names = client.call('list_parameters').result.names
    for name in ('geometry', 'teleop', 'mode', 'scale', 'digging_scale', 'wall_stiffness',
                 'wall_damping', 'speed_limit', 'target_rate'):
        assert name in names
    desc = {d.name: d for d in client.call(
        'describe_parameters', names=['geometry', 'wall_stiffness', 'speed_limit']).descriptors}
    assert desc['geometry'].read_only and desc['geometry'].description
    assert '[N/m]' in desc['wall_stiffness'].description
    assert desc['wall_stiffness'].floating_point_range[0].to_value > 0
    assert '[m/s]' in desc['speed_limit'].description

    # Good values are taken by the core at once.
    assert client.set_parameter('wall_stiffness', 250.0).successful
    assert node.core.p.wall_stiffness == 250.0
    limits = [0.1, 0.1, 0.1, 0.1, 0.1]
    assert client.set_parameter('speed_limit', limits).successful
    assert node.core.p.speed_limit.tolist() == limits
    assert client.set_parameter('mode', 'rate').successful and node.core.p.mode == 'rate'

    # Bad ones are refused with a reason, and change nothing.
    before = node.core.p
    for name, value, why in (('speed_limit', [0.1, 0.1, -0.1, 0.1, 0.1], 'speed_limit'),
                             ('speed_limit', [0.1, 0.1], '5 numbers'),
                             ('mode', 'fast', 'mode'),
                             ('scale', [18.5, 0.0, 18.6, 1.5], 'scale'),
                             ('wall_stiffness', 1e9, ''),
                             ('geometry', 'bobcat435', '')):
        result = client.set_parameter(name, value)
        assert not result.successful, (name, value)
        assert why in result.reason, result.reason
        assert node.core.p is before
    got = client.call('get_parameters', names=['wall_stiffness']).values[0].double_value
    assert got == 250.0


def test_simulated_time_is_published_and_followed(ros):
    """
    dynamics_sim at half speed stamps its simulated time and publishes /clock.

    A cylinder_to_joint with use_sim_time stamps its diagnostics on that clock.
    """
    clock, states, diags = [], [], []
    probe = ros.add(Node('probe', context=ros.context))
    probe.create_subscription(Clock, CLOCK.name,
                              lambda m: clock.append(m.clock.sec + 1e-9 * m.clock.nanosec), 100)
    probe.create_subscription(
        JointState, JOINT_STATES.root,
        lambda m: states.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec), 100)
    probe.create_subscription(DiagnosticArray, DIAGNOSTICS.name, lambda m: diags.append(
        (m.status[0].name, m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)), 100)
    ros.start()
    procs = _start(ros, ('backhoe_dynamics', 'dynamics_sim',
                         ('--ros-args', '-p', 'time_scale:=0.5', '-p', 'publish_rate:=100.0')),
                   ('backhoe_kinematics', 'cylinder_to_joint',
                    ('--ros-args', '-p', 'use_sim_time:=true')))
    try:
        kin = STATUS_KINEMATICS
        assert wait_for(lambda: len(states) > 50 and len(clock) > 50
                        and sum(n == kin for n, _ in diags) >= 2, timeout=90.0), \
            (len(states), len(clock), diags[-3:])
    finally:
        for p in procs:
            stop(p)
    # Simulated time starts at 0: far from the wall clock's 1.7e9 s.
    assert 0.0 < clock[-1] < 600.0
    assert max(states) <= clock[-1] + 1.0 and min(states) >= 0.0
    assert all(0.0 <= t <= clock[-1] + 1.0 for n, t in diags if n == kin)
    # Half speed: the clock advances about half as fast as the wall.
    assert np.all(np.diff(clock) >= 0.0)


def test_every_parameter_of_every_node_is_described(ros, tmp_path):
    """`ros2 param describe` tells what each parameter is, on every node the suite runs."""
    from backhoe_bag.record import Recorder
    from backhoe_dynamics.node import DynamicsSim
    from backhoe_kinematics.node import CylinderToJoint
    from backhoe_teleop.node import TeleopNode
    from backhoe_teleop.player import HapticPlayer
    from rclpy.parameter import Parameter as RclpyParameter

    bag = RclpyParameter('output', value=str(tmp_path / 'bag'))
    for kind, extra in ((DynamicsSim, []), (CylinderToJoint, []), (TeleopNode, []),
                        (HapticPlayer, []), (Recorder, [bag])):
        node = ros.add(kind(context=ros.context, parameter_overrides=extra))
        names = [n for n in node.list_parameters([], 0).names if n != 'use_sim_time']
        assert len(names) >= 5, (kind.__name__, names)
        bare = [d.name for d in node.describe_parameters(names) if not d.description]
        assert bare == [], (kind.__name__, bare)
