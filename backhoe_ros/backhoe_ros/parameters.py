"""
Each node's schema: its parameters (one entry each), the topics it publishes and hears.

A node declares its ROS parameters from its :class:`NodeSchema`, with their descriptors
(description, unit, range, read only unless live); tools/reference.py writes the package
reference pages in docs/reference from the same schemas, and a test fails when they
differ.  ROS-free but for :func:`declare`, which imports
rcl_interfaces when called.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Param:
    """
    One parameter of a node.

    default: its value when none is given (None: the node computes it, from what
    ``default_from`` says); low and high: a number's range (both or neither); live: it
    may be changed while the node runs (else read only).
    """

    name: str
    default: object
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    live: bool = False
    default_from: str = ''


@dataclass(frozen=True)
class NodeSchema:
    """A node: its name, what ``ros2 run`` starts it with, its parameters and topics."""

    name: str
    run: str  # 'package executable'
    summary: str
    parameters: tuple = ()
    # backhoe_ros.names.Topic, relative to the node's namespace, or (Topic, 'when ...')
    # for one it has only when a parameter says so.
    publishes: tuple = ()
    subscribes: tuple = ()
    subscribes_also: str = ''  # what else it subscribes, in words: a recorder's topics

    def __getitem__(self, name: str) -> Param:
        """Return the parameter of that name; KeyError if the node has none."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(f'{self.name} has no parameter {name!r}')

    def declare(self, node, name: str, default=None):
        """Declare the parameter name on node (its default, or the one given); its value."""
        p = self[name]
        value = p.default if default is None else default
        if value is None:
            raise ValueError(f'{self.name}.{name}: its default is computed ({p.default_from})')
        return declare(node, p.name, value, p.description, p.unit, p.low, p.high,
                       read_only=not p.live)


def declare(node, name: str, default, description: str, unit: str = '', low=None, high=None,
            read_only: bool = False):
    """
    Declare a parameter with its descriptor and return its value.

    ``description`` and ``unit`` show in ``ros2 param describe``; ``low``/``high`` give
    a number its range (both or neither); ``read_only`` for what a change at run time
    cannot take back (a machine's geometry, the topics' depths).
    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    text = f'{description} [{unit}]' if unit else description
    desc = ParameterDescriptor(description=text, read_only=read_only)
    if low is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f'{name}: a range needs a numeric default')
        if isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                            to_value=float(high), step=0.0)]
    return node.declare_parameter(name, default, desc).value
