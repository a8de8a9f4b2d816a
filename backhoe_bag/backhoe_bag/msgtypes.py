"""Message types by name: their definitions, for the bag schemas."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=1)
def typestore():
    """
    Return rosbags' Jazzy type store plus every message of backhoe_interfaces.

    From the installed .msg files, so the schema is exactly what was built.
    """
    from ament_index_python.packages import get_package_share_directory
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores

    store = get_typestore(Stores.ROS2_JAZZY)
    share = Path(get_package_share_directory('backhoe_interfaces')) / 'msg'
    types = {}
    for msg in sorted(share.glob('*.msg')):
        types.update(get_types_from_msg(msg.read_text(), f'backhoe_interfaces/msg/{msg.stem}'))
    store.register(types)
    return store


def schema_for(msg_type: str) -> tuple:
    """Return (ros2msg text with dependencies, RIHS01 hash) of a type: 'std_msgs/msg/Bool'."""
    store = typestore()
    if msg_type not in store.fielddefs:
        raise KeyError(f'unknown message type {msg_type!r}')
    text, _ = store.generate_msgdef(msg_type, ros_version=2)
    return text, store.hash_rihs01(msg_type)
