"""The teleop's two 1 kHz outputs, serialized by hand.

CylinderCommand and WrenchStamped are both a std_msgs/Header followed by float64s only
(5 + 5 lengths and velocities; force and torque).  rclpy publishes a Python message by
converting it to C and letting the middleware serialize that, about 0.035 ms a message
on the 2-core development VM; published as bytes, the message skips both steps.  This
writes the bytes: CDR as ROS 2 sends it -- a 4-byte encapsulation header (plain CDR,
little endian), then the fields, each aligned to its size counted from the end of that
header.  The tests check the bytes against rclpy's own deserializer.
"""
from __future__ import annotations

import struct

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE


class HeaderAndDoubles:
    """Serializer of a message whose fields are a Header then ``n`` float64s."""

    def __init__(self, n: int):
        self.n = n
        self._formats: dict[str, struct.Struct] = {}

    def _format(self, frame_id: str) -> struct.Struct:
        fmt = self._formats.get(frame_id)
        if fmt is None:
            if len(self._formats) >= 16:  # frame ids come from the input: keep a few
                self._formats.clear()
            name = frame_id.encode() + b"\x00"  # a CDR string: length with its NUL, bytes
            end = 12 + len(name)  # after sec, nanosec, the length and the string
            pad = -end % 8  # the float64s are 8-aligned
            fmt = self._formats[frame_id] = struct.Struct(f"<4siII{len(name)}s{pad}x{self.n}d")
        return fmt

    def __call__(self, sec: int, nanosec: int, frame_id: str, values) -> bytes:
        if len(values) != self.n:
            raise ValueError(f"expected {self.n} values, got {len(values)}")
        name = frame_id.encode() + b"\x00"
        return self._format(frame_id).pack(_ENCAPSULATION, sec, nanosec, len(name), name, *values)
