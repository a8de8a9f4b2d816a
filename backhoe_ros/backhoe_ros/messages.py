"""Message types by name, as the ROS graph and bags give them."""
from __future__ import annotations

import importlib


def message_class(type_name: str):
    """'sensor_msgs/msg/JointState' -> the generated Python class, or None."""
    try:
        pkg, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        return None
