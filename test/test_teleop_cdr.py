"""The teleop's hand-written CDR: what it writes rclpy reads back, what rclpy writes it reads."""
from __future__ import annotations

from backhoe_interfaces.msg import CylinderCommand
from backhoe_ros.cdr import HeaderAndDoubles, read_header_and_doubles
from geometry_msgs.msg import WrenchStamped
import pytest
from rclpy.serialization import deserialize_message, serialize_message


@pytest.mark.parametrize('frame_id', ['', 'a', 'haptic', 'haptic_device', 'touch_7', 'ü-frame'])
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
    """
    Tell whether rclpy's bytes equal ours but for padding and a tail.

    The alignment padding rclpy leaves uninitialised, and what it may append after the
    message.
    """
    head = 16 + len(frame_id.encode()) + 1  # encapsulation, stamp, string length, string
    tail = len(ours) - 8 * n
    # The float64s 8-aligned, counted from the end of the encapsulation.
    assert 0 <= tail - head < 8 and (tail - 4) % 8 == 0
    assert theirs[:head] == ours[:head]
    assert theirs[tail:len(ours)] == ours[tail:]


def test_wrong_number_of_values_is_refused():
    with pytest.raises(ValueError, match='expected 6'):
        HeaderAndDoubles(6)(0, 0, '', [0.0] * 5)


@pytest.mark.parametrize('frame_id', ['', 'a', 'haptic_device', 'touch_7', 'ü-frame'])
def test_poses_read_from_rclpys_bytes(frame_id):
    from geometry_msgs.msg import PoseStamped

    m = PoseStamped()
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 12, 345, frame_id
    p, q = m.pose.position, m.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = 0.01, -0.02, 0.03, 0.1, 0.2, 0.3, 0.9
    sec, nanosec, frame, values = read_header_and_doubles(serialize_message(m), 7)
    assert (sec, nanosec, frame) == (12, 345, frame_id)
    assert values == (0.01, -0.02, 0.03, 0.1, 0.2, 0.3, 0.9)


def test_big_endian_and_malformed_bytes():
    import struct

    # Big endian: stamp 7 s 8 ns, frame "f", 2 bytes of padding, then the float64s.
    be = (b'\x00\x00\x00\x00' + struct.pack('>iII2s', 7, 8, 2, b'f\x00') + b'\x00' * 2
          + struct.pack('>2d', 1.5, -2.0))
    assert read_header_and_doubles(be, 2) == (7, 8, 'f', (1.5, -2.0))
    good = HeaderAndDoubles(7)(1, 2, 'dev', [0.0] * 7)
    for bad in (good[:-1], good[:10], b'', b'\x00\x07' + good[2:],
                good[:12] + b'\xff\xff\x00\x00' + good[16:]):
        with pytest.raises(ValueError):
            read_header_and_doubles(bad, 7)
