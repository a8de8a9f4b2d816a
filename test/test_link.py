"""
The link between the machine's side and the operator's.

Its delay line (ROS-free), and the link node, real rclpy over Fast DDS in this process
(conftest.RosEnv).
"""
from __future__ import annotations

import math
import time

from backhoe_interfaces.msg import CylinderCommand, CylinderState
from backhoe_ros.names import CYLINDER_COMMAND, CYLINDER_STATE, DIAGNOSTICS, MACHINE_SIDE
from backhoe_teleop.link import DelayLine, JITTER_PERIOD, LinkError, LinkSettings
from backhoe_teleop.link_node import Link
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter


def _through(line, times):
    """Put an item at each time and take each out at its time: (index, delay) in order."""
    out = []

    def take(until):
        while len(line) and line.next_time() <= until:
            t = line.next_time()
            out.extend((i, t - t0) for i, t0 in line.due(t))

    for k, t in enumerate(times):
        take(t)
        line.put(t, (k, t))
    take(math.inf)
    return out


def test_the_delay_wanders_within_its_jitter_with_the_stated_spread():
    line = DelayLine(LinkSettings(delay=0.2, jitter=0.02), seed=3)
    out = _through(line, np.arange(0.0, 300.0, 0.002))
    d = np.array([delay for _, delay in out])
    print(f'delay mean {d.mean() * 1e3:.2f} ms, std {d.std() * 1e3:.2f} ms, '
          f'range {d.min() * 1e3:.2f}..{d.max() * 1e3:.2f} ms')
    assert len(out) == len(d) == 150000  # nothing lost
    assert d.min() >= 0.18 - 1e-9 and d.max() <= 0.22 + 1e-9
    assert abs(d.mean() - 0.2) < 0.001
    assert abs(d.std() - 0.02 * math.sqrt(2) / 3) < 0.1 * 0.02 * math.sqrt(2) / 3


def test_nothing_is_reordered_even_when_the_delay_falls_faster_than_time():
    # jitter > JITTER_PERIOD / 2: the wandering delay can fall faster than time runs.
    line = DelayLine(LinkSettings(delay=0.2, jitter=0.2), seed=1)
    assert 0.2 > JITTER_PERIOD / 2
    out = _through(line, np.arange(0.0, 20.0, 0.001))
    order = [i for i, _ in out]
    assert order == sorted(order) and len(order) == 20000
    assert min(d for _, d in out) >= -1e-12


def test_each_message_is_lost_with_the_loss_share_and_all_while_down():
    line = DelayLine(LinkSettings(delay=0.01, loss=0.1), seed=7)
    out = _through(line, np.arange(0.0, 10.0, 0.001))
    assert line.sent + line.lost == 10000 and line.sent == len(out)
    assert 0.085 < line.lost / 10000 < 0.115  # binomial, 5 sigma
    line.settings = LinkSettings(delay=0.01, connected=False)
    assert not any(line.put(10.0 + k * 1e-3, k) for k in range(100))
    assert line.next_time() is None


def test_what_is_in_flight_keeps_its_time_when_the_settings_change():
    line = DelayLine(LinkSettings(delay=0.5))
    line.put(0.0, 'a')
    line.settings = LinkSettings(delay=0.0)
    line.put(0.1, 'b')  # it may not pass 'a'
    assert line.due(0.4) == [] and line.due(0.5) == ['a', 'b']


@pytest.mark.parametrize('settings, name', [
    (LinkSettings(delay=-0.1), 'delay'), (LinkSettings(delay=float('nan')), 'delay'),
    (LinkSettings(delay=0.1, jitter=0.2), 'jitter'), (LinkSettings(loss=1.5), 'loss'),
    (LinkSettings(delay='1'), 'delay'), (LinkSettings(connected=1), 'connected'),
])
def test_settings_out_of_range_are_refused_by_name(settings, name):
    with pytest.raises(LinkError, match=f'^{name}'):
        DelayLine(settings)


class Ends(Node):
    """Both sides of the link: the machine's readings sent, the commands heard, and back."""

    def __init__(self, context):
        super().__init__('ends', context=context)
        self.pub_state = self.create_publisher(CylinderState, CYLINDER_STATE.under(MACHINE_SIDE),
                                               1000)
        self.pub_cmd = self.create_publisher(CylinderCommand, CYLINDER_COMMAND.root, 10)
        self.sent, self.states, self.commands, self.diags = {}, [], [], []
        self.sub_state = self.create_subscription(
            CylinderState, CYLINDER_STATE.root,
            lambda m: self.states.append((m.header.stamp.sec, time.monotonic())), 1000)
        self.sub_cmd = self.create_subscription(
            CylinderCommand, CYLINDER_COMMAND.under(MACHINE_SIDE),
            lambda m: self.commands.append((m.header.stamp.sec, time.monotonic())), 10)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS.name,
                                 lambda m: self.diags.append(m.status[0]), 10)

    def send_state(self, k):
        msg = CylinderState()
        msg.header.stamp.sec = k
        msg.length = [0.5] * 5
        self.sent[k] = time.monotonic()
        self.pub_state.publish(msg)

    def send_command(self, k):
        msg = CylinderCommand()
        msg.header.stamp.sec = k
        msg.length = [0.5] * 5
        self.sent[-k] = time.monotonic()
        self.pub_cmd.publish(msg)


def _linked(ros, **params):
    link = ros.add(Link(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()]))
    ends = ros.add(Ends(ros.context))
    ros.start()
    for matched in (lambda: ends.sub_state.get_publisher_count() > 0,
                    lambda: ends.sub_cmd.get_publisher_count() > 0,
                    lambda: ends.pub_state.get_subscription_count() > 0,
                    lambda: ends.pub_cmd.get_subscription_count() > 0):
        assert wait_for(matched), 'the link never carried both topics'
    return link, ends


def test_the_link_delays_the_machines_readings_as_set_and_keeps_their_order(ros):
    link, ends = _linked(ros, **{'to_operator.delay': 0.05, 'to_operator.jitter': 0.01,
                                 'to_operator.loss': 0.1, 'seed': 5})
    line = link.directions['to_operator'].line
    n = 1000
    for k in range(1, n + 1):  # 200 a second, about 10 in flight
        ends.send_state(k)
        time.sleep(0.005)
    assert wait_for(lambda: len(ends.states) + line.lost == n), (len(ends.states), line.lost)
    keys = [k for k, _ in ends.states]
    d = np.array([t - ends.sent[k] for k, t in ends.states])
    p = np.percentile(d, [0, 5, 50, 95, 100]) * 1e3
    print(f'{len(d)} of {n} through, {line.lost} lost; delay min / p5 / median / p95 / max '
          + ' / '.join(f'{v:.1f}' for v in p) + ' ms')
    assert keys == sorted(keys)  # never reordered
    assert 0.05 < line.lost / n < 0.15  # binomial, 4 sigma; DDS lost nothing
    assert d.min() >= 0.04  # never earlier than the delay less the jitter
    # The middle of the distribution where it was set; the tail may wait for the machine.
    assert 0.04 <= np.median(d) <= 0.06 + 0.05
    assert np.mean(d <= 0.06 + 0.05) > 0.9


def test_the_link_carries_the_commands_back_and_takes_new_settings_live(ros):
    link, ends = _linked(ros, **{'to_machine.delay': 0.2})
    ends.send_command(1)
    assert wait_for(lambda: ends.commands)
    assert ends.commands[0][1] - ends.sent[-1] >= 0.2
    # Refused with the reason, nothing changed: a jitter larger than the delay.
    bad = link.set_parameters([Parameter('to_machine.jitter', value=0.5)])[0]
    assert not bad.successful and 'jitter' in bad.reason
    assert link.directions['to_machine'].line.settings.jitter == 0.0
    # Taken down: nothing passes, everything is counted lost, and /diagnostics says so.
    assert link.set_parameters([Parameter('to_machine.connected', value=False)])[0].successful
    for k in range(2, 12):
        ends.send_command(k)
    line = link.directions['to_machine'].line
    assert wait_for(lambda: line.lost == 10)
    assert wait_for(lambda: any(s.message == 'down: to_machine' for s in ends.diags))
    # Back up with no delay: the next command passes at once.
    assert link.set_parameters([Parameter('to_machine.connected', value=True),
                                Parameter('to_machine.delay', value=0.0)])[0].successful
    ends.send_command(12)
    assert wait_for(lambda: ends.commands[-1][0] == 12)
    assert [k for k, _ in ends.commands] == [1, 12]


def test_the_link_carries_a_best_effort_sensor_topic_as_it_is_offered(ros):
    from rclpy.qos import qos_profile_sensor_data, ReliabilityPolicy

    link = ros.add(Link(context=ros.context))
    node = ros.add(Node('sensor', context=ros.context))
    pub = node.create_publisher(CylinderState, CYLINDER_STATE.under(MACHINE_SIDE),
                                qos_profile_sensor_data)
    heard = []
    sub = node.create_subscription(CylinderState, CYLINDER_STATE.root,
                                   lambda m: heard.append(m.header.stamp.sec),
                                   qos_profile_sensor_data)
    ros.start()
    assert wait_for(lambda: sub.get_publisher_count() > 0 and pub.get_subscription_count() > 0)
    offered = node.get_publishers_info_by_topic(CYLINDER_STATE.root)[0].qos_profile
    assert offered.reliability == ReliabilityPolicy.BEST_EFFORT
    k = 0

    def sent_and_heard():
        nonlocal k
        k += 1
        msg = CylinderState()
        msg.header.stamp.sec = k
        pub.publish(msg)
        return len(heard) >= 20

    assert wait_for(sent_and_heard)
    assert heard == sorted(heard) and link.directions['to_operator'].line.sent >= 20
