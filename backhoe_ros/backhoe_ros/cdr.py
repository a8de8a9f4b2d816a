"""
The 1 kHz messages as CDR bytes.

PoseStamped (in), CylinderCommand and WrenchStamped (out) are all a std_msgs/Header
followed by float64s only.  rclpy converts a Python message to C and has the
middleware serialize that, and the same the other way in; as bytes, a message skips
both.  This writes and reads the bytes: CDR as ROS 2 sends it -- a 4-byte
encapsulation header (plain CDR; byte 1 is 1 for little endian, 0 for big), then the
fields, each aligned to its size counted from the end of that header.  The tests check
the bytes against rclpy's own serializer and deserializer.
"""
from __future__ import annotations

import struct

_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR_LE


class HeaderAndDoubles:
    """Serializer of a message whose fields are a Header then ``n`` float64s."""

    def __init__(self, n: int):
        self.n = n
        self._frames: dict[str, tuple] = {}  # frame_id -> (its Struct, its CDR string)

    def _frame(self, frame_id: str) -> tuple:
        got = self._frames.get(frame_id)
        if got is None:
            if len(self._frames) >= 16:  # frame ids come from the input: keep a few
                self._frames.clear()
            name = frame_id.encode() + b'\x00'  # a CDR string: length with its NUL, bytes
            end = 12 + len(name)  # after sec, nanosec, the length and the string
            pad = -end % 8  # the float64s are 8-aligned
            fmt = struct.Struct(f'<4siII{len(name)}s{pad}x{self.n}d')
            got = self._frames[frame_id] = (fmt, name)
        return got

    def __call__(self, sec: int, nanosec: int, frame_id: str, values) -> bytes:
        if len(values) != self.n:
            raise ValueError(f'expected {self.n} values, got {len(values)}')
        fmt, name = self._frame(frame_id)
        return fmt.pack(_ENCAPSULATION, sec, nanosec, len(name), name, *values)


def read_header_and_doubles(raw: bytes, n: int) -> tuple:
    """
    Read (sec, nanosec, frame_id, n float64s) of a serialized Header-then-float64s message.

    ValueError if raw is not one.  With n = 0: the header of any message that starts
    with one.
    """
    if len(raw) < 16 or raw[0] != 0 or raw[1] not in (0, 1):
        raise ValueError('not a plain CDR message')
    order = '<' if raw[1] == 1 else '>'
    try:
        sec, nanosec, size = struct.unpack_from(order + 'iII', raw, 4)
        end = 16 + size
        if size == 0 or raw[end - 1] != 0:
            raise ValueError('frame_id is not a CDR string')
        frame_id = raw[16:end - 1].decode()
        values = struct.unpack_from(f'{order}{n}d', raw, end + (-(end - 4) % 8))
    except (struct.error, IndexError, UnicodeDecodeError) as exc:
        raise ValueError(f'malformed message: {exc}') from exc
    return sec, nanosec, frame_id, values
