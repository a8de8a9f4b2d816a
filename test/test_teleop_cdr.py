"""The teleop's hand-written CDR equals what rclpy reads back."""
from __future__ import annotations

import pytest
from backhoe_interfaces.msg import CylinderCommand
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message

from backhoe_teleop.cdr import HeaderAndDoubles


@pytest.mark.parametrize("frame_id", ["", "a", "haptic", "haptic_device", "touch_7", "ü-frame"])
def test_bytes_read_back_as_the_messages(frame_id):
    values = [0.1 * k - 0.37 for k in range(10)]
    raw = HeaderAndDoubles(10)(1_797_000_123, 999_999_999, frame_id, values)
    cmd = deserialize_message(raw, CylinderCommand)
    assert (cmd.header.stamp.sec, cmd.header.stamp.nanosec) == (1_797_000_123, 999_999_999)
    assert cmd.header.frame_id == frame_id
    assert list(cmd.length) == values[:5] and list(cmd.velocity) == values[5:]
    _same_bytes_but_padding(serialize_message(cmd), raw, frame_id, 10)

    raw = HeaderAndDoubles(6)(-5, 7, frame_id, [1.5, -2.25, 3.0, 0.0, 0.0, 4.5])
    w = deserialize_message(raw, WrenchStamped)
    assert (w.header.stamp.sec, w.header.stamp.nanosec, w.header.frame_id) == (-5, 7, frame_id)
    f, t = w.wrench.force, w.wrench.torque
    assert (f.x, f.y, f.z, t.x, t.y, t.z) == (1.5, -2.25, 3.0, 0.0, 0.0, 4.5)
    _same_bytes_but_padding(serialize_message(w), raw, frame_id, 6)


def _same_bytes_but_padding(theirs: bytes, ours: bytes, frame_id: str, n: int) -> None:
    """rclpy's bytes equal ours but for the alignment padding (which it leaves
    uninitialised) and what it may append after the message."""
    head = 16 + len(frame_id.encode()) + 1  # encapsulation, stamp, string length, string
    tail = len(ours) - 8 * n
    assert 0 <= tail - head < 8 and (tail - 4) % 8 == 0  # the float64s 8-aligned after the encapsulation
    assert theirs[:head] == ours[:head]
    assert theirs[tail:len(ours)] == ours[tail:]


def test_wrong_number_of_values_is_refused():
    with pytest.raises(ValueError, match="expected 6"):
        HeaderAndDoubles(6)(0, 0, "", [0.0] * 5)
