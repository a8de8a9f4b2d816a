"""
``ros2 run backhoe_teleop link``: a network link between the machine's side and the operator's.

The machine's topics (``to_operator.topics``, default backhoe/cylinders/state) go from
the machine's namespace (``machine_namespace``, default /machine) to the operator's
(``operator_namespace``, default the root), and the commands (``to_machine.topics``,
default backhoe/cylinders/command) the other way.  Each direction is a
:class:`backhoe_teleop.link.DelayLine`: a one-way delay, a jitter (its distribution is
in that module) and a loss share, and ``connected`` to take it down, all
``<direction>.<setting>`` parameters that can be set while it runs.  Messages go
through as the bytes received, stamps unchanged, in their order; each direction's own
thread sends each at its time.  A topic's type is taken from its publisher, once one
appears.  The link's counts and delays are on /diagnostics once a second.
"""
from __future__ import annotations

from dataclasses import replace
import threading
import time

from backhoe_ros.diagnostics import diagnostic_array
from backhoe_ros.endpoints import quiet_publisher
from backhoe_ros.messages import message_class
from backhoe_ros.names import (CYLINDER_COMMAND, CYLINDER_STATE, DIAGNOSTICS, in_namespace,
                               MACHINE_SIDE, STATUS_LINK)
from backhoe_ros.parameters import NodeSchema, Param
from backhoe_ros.qos import offered_qos
from backhoe_ros.spin import spin_node
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from .link import DelayLine, LinkError, LinkSettings, RANGES

DIRECTIONS = {  # name: (the topics it carries by default, from, to)
    'to_operator': ([CYLINDER_STATE.name], 'machine', 'operator'),
    'to_machine': ([CYLINDER_COMMAND.name], 'operator', 'machine'),
}
SETTINGS = {  # LinkSettings field: (description, unit); the ranges are link.RANGES
    'delay': ('the one-way delay, its mean', 's'),
    'jitter': ('the delay wanders within delay +- jitter (at most the delay)', 's'),
    'loss': ('the share of messages lost, each independently', ''),
    'connected': ('false: the link is down, everything is lost', ''),
}
DEPTH = 100  # messages each topic keeps on either side of the link
SCHEMA = NodeSchema(
    'backhoe_link', 'backhoe_teleop link',
    "A network link between the machine's side and the operator's on one computer: it "
    "carries each direction's topics from one namespace to the other with a one-way "
    'delay, a jitter and a loss, never reordering and never changing a stamp.',
    parameters=(
        Param('machine_namespace', MACHINE_SIDE, "the machine side's namespace"),
        Param('operator_namespace', '', "the operator side's namespace (empty: the root)"),
        Param('seed', -1, 'the random draws of loss and jitter; -1: new each run', '',
              -1, 2**31 - 1),
        *(p for name, (topics, _, _) in DIRECTIONS.items() for p in (
            Param(f'{name}.topics', topics, f'the topics carried {name}'),
            *(Param(f'{name}.{k}', getattr(LinkSettings(), k), f'{name}: {desc}', unit,
                    *RANGES.get(k, ()), live=True)
              for k, (desc, unit) in SETTINGS.items())))),
    publishes=(DIAGNOSTICS, (CYLINDER_STATE, 'in operator_namespace, from the machine'),
               (CYLINDER_COMMAND, 'in machine_namespace, from the operator')),
    subscribes=((CYLINDER_STATE, 'in machine_namespace'),
                (CYLINDER_COMMAND, 'in operator_namespace')))


class Direction:
    """One way across the link: its subscriptions, its delay line, its sending thread."""

    def __init__(self, node: Node, name: str, topics, source: str, sink: str,
                 settings: LinkSettings, seed):
        self.node, self.name = node, name
        self.routes = {in_namespace(source, t): in_namespace(sink, t) for t in topics}
        self.subs, self.pubs = {}, {}
        self.line = DelayLine(settings, seed)
        self.delays = []  # s: the delays since the last report
        self._wake = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._send, name=f'link {name}', daemon=True)
        self._thread.start()

    def connect(self, graph: dict) -> None:
        """Subscribe each topic whose type the graph now gives; publish it on the far side."""
        for src, dst in self.routes.items():
            if src in self.subs or src not in graph:
                continue
            cls = message_class(graph[src][0])
            if cls is None:
                self.node.get_logger().warning(f'{src}: type {graph[src][0]} not known here')
                self.subs[src] = None
                continue
            # As its publishers offer it, on both sides: a sensor driver's best effort
            # too, which a reliable subscription would never hear.
            qos = offered_qos([i.qos_profile for i in
                               self.node.get_publishers_info_by_topic(src)], DEPTH)
            self.pubs[src] = quiet_publisher(self.node, cls, dst, qos)
            self.subs[src] = self.node.create_subscription(
                cls, src, lambda data, src=src: self.put(src, data), qos, raw=True)
            self.node.get_logger().info(f'{self.name}: {src} -> {dst} ({graph[src][0]})')

    def put(self, topic: str, data: bytes) -> None:
        now = time.monotonic()
        with self._wake:
            if self.line.put(now, (now, topic, data)):
                self._wake.notify()

    def _send(self) -> None:
        while True:
            with self._wake:
                while not self._stop:
                    next_time = self.line.next_time()
                    wait = None if next_time is None else next_time - time.monotonic()
                    if wait is not None and wait <= 0.0:
                        break
                    self._wake.wait(wait)
                if self._stop:
                    return
                out = self.line.due(time.monotonic())
            for sent, topic, data in out:
                self.pubs[topic].publish(data)
                self.delays.append(time.monotonic() - sent)

    def retune(self, settings: LinkSettings) -> None:
        """Take new settings (checked); what is in flight keeps its time."""
        with self._wake:
            self.line.settings = settings

    def report(self) -> dict:
        """Return this direction's figures for /diagnostics, and start the next period."""
        delays, self.delays = self.delays, []
        s = self.line.settings
        return {f'{self.name}.{k}': v for k, v in (
            ('connected', s.connected), ('delay set (s)', s.delay), ('jitter set (s)', s.jitter),
            ('loss set', s.loss), ('sent', self.line.sent), ('lost', self.line.lost),
            ('in flight', len(self.line)),
            ('delay mean (s)', sum(delays) / len(delays) if delays else 'none'),
            ('delay max (s)', max(delays) if delays else 'none'))}

    def stop(self) -> None:
        with self._wake:
            self._stop = True
            self._wake.notify()
        self._thread.join(timeout=1.0)


class Link(Node):
    def __init__(self, **kwargs):
        super().__init__('backhoe_link', **kwargs)
        declare = SCHEMA.declare
        spaces = {'machine': declare(self, 'machine_namespace'),
                  'operator': declare(self, 'operator_namespace')}
        seed = declare(self, 'seed')
        self.directions = {}
        for name, (_, source, sink) in DIRECTIONS.items():
            topics = declare(self, f'{name}.topics')
            values = {k: declare(self, f'{name}.{k}') for k in SETTINGS}
            try:  # the delay line checks the settings; the error names the direction
                self.directions[name] = Direction(
                    self, name, [t for t in topics if t], spaces[source], spaces[sink],
                    LinkSettings(**values), None if seed < 0 else seed + len(self.directions))
            except LinkError as exc:
                raise ValueError(f'{name}.{exc}') from exc
        self.add_on_set_parameters_callback(self.on_set)
        self.pub_diag = quiet_publisher(self, DiagnosticArray, DIAGNOSTICS.name, 10)
        self.discover()
        self.create_timer(0.5, self.discover)
        self.create_timer(1.0, self.report)
        for d in self.directions.values():
            s = d.line.settings
            self.get_logger().info(
                f'{d.name}: {", ".join(d.routes)} -> {", ".join(d.routes.values())}, delay '
                f'{s.delay} s, jitter {s.jitter} s, loss {s.loss}'
                + ('' if s.connected else ', down'))

    def discover(self) -> None:
        if all(src in d.subs for d in self.directions.values() for src in d.routes):
            return  # every topic carried: nothing left to look for
        graph = dict(self.get_topic_names_and_types())
        for d in self.directions.values():
            d.connect(graph)

    def on_set(self, params) -> SetParametersResult:
        """Take a direction's new settings whole, or refuse them with the reason."""
        new = {name: d.line.settings for name, d in self.directions.items()}
        for prm in params:
            name, _, field = prm.name.partition('.')
            if name in new and field in SETTINGS:
                new[name] = replace(new[name], **{field: prm.value})
        for name, s in new.items():  # all checked before any is taken: both or neither
            try:
                s.checked()
            except LinkError as exc:
                return SetParametersResult(successful=False, reason=f'{name}.{exc}')
        for name, s in new.items():
            self.directions[name].retune(s)
        return SetParametersResult(successful=True)

    def report(self) -> None:
        values = {}
        for d in self.directions.values():
            values.update(d.report())
        down = [n for n, d in self.directions.items() if not d.line.settings.connected]
        level = DiagnosticStatus.WARN if down else DiagnosticStatus.OK
        self.pub_diag.publish(diagnostic_array(
            self.get_clock().now().to_msg(), level, STATUS_LINK,
            f'down: {", ".join(down)}' if down else 'up', 'link', values))

    def destroy_node(self) -> None:
        for d in self.directions.values():
            d.stop()
        super().destroy_node()


def main(args=None) -> int:
    return spin_node(Link, 'link', args)


if __name__ == '__main__':
    raise SystemExit(main())
