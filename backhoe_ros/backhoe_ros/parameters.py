"""Parameters declared with their descriptors: description, unit, range."""
from __future__ import annotations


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
