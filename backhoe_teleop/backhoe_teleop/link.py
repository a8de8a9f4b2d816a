"""
A delay line: one direction of the network link between the operator and the machine.

ROS-free; ``ros2 run backhoe_teleop link`` (:mod:`backhoe_teleop.link_node`) runs one
each way.

What goes in comes out later, in the order it went in, or not at all:

- delay, s: the one-way delay's mean.
- jitter, s: the delay wanders within delay +- jitter.  It is delay + jitter x(t), with
  x piecewise linear in time between values drawn uniformly from [-1, 1] every
  JITTER_PERIOD: a network queue's delay drifts, it does not jump from one message to
  the next.  Over time x has mean 0 and standard deviation sqrt(2)/3 (0.47).  While the
  delay falls faster than time runs (jitter > JITTER_PERIOD / 2) a message would pass the
  one ahead of it; it waits for it instead: never reordered.
- loss, 0..1: each message is lost with this probability, independently.
- connected: false drops everything (a link that is down).

Times are any one monotonic clock, in s.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import random

JITTER_PERIOD = 0.1  # s: how often the wandering delay draws its next value
# The link the suite's figures are taken through (one_way): a jitter of this share of
# the one-way delay and this share lost, each way.  Chosen test conditions, not
# measurements of a network.
JITTER_SHARE, LOSS = 0.1, 0.01
# Each setting's range; the jitter's is also at most the delay (LinkSettings.checked).
RANGES = {'delay': (0.0, 60.0), 'jitter': (0.0, 60.0), 'loss': (0.0, 1.0)}


class LinkError(ValueError):
    """Settings a link cannot take; the message names the setting."""


@dataclass(frozen=True)
class LinkSettings:
    """One direction's delay, jitter (s), loss share (0..1) and whether it is up."""

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    connected: bool = True

    def checked(self) -> 'LinkSettings':
        """Return self, or LinkError naming the first setting out of its range."""
        for name, (low, high) in RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise LinkError(f'{name}: {value!r} is not a number')
            if name == 'jitter':
                high = min(high, self.delay)
            if not low <= value <= high:  # NaN fails too
                raise LinkError(f'{name}: {value!r} must be in [{low}, {high}]' + (
                    ", the delay's (a delay never below zero)" if name == 'jitter' else ''))
        if not isinstance(self.connected, bool):
            raise LinkError(f'connected: {self.connected!r} must be true or false')
        return self


def one_way(round_trip: float) -> LinkSettings:
    """Return one direction of a link of round_trip s: half of it, JITTER_SHARE, LOSS."""
    way = round_trip / 2.0
    return LinkSettings(way, JITTER_SHARE * way, LOSS if round_trip > 0 else 0.0).checked()


class DelayLine:
    """
    Carry items with a delay, a jitter and a loss (:class:`LinkSettings`), in order.

    put(t, item) at the time it arrives; due(t) returns what has come out by t, in order;
    next_time() says when the next one will.  seed: the random draws' (loss, jitter),
    for a run that repeats.
    """

    def __init__(self, settings: LinkSettings = LinkSettings(), seed=None):
        self._rng = random.Random(seed)
        self._queue = deque()  # (release time, item), release times non-decreasing
        self._x = None  # the jitter's knots: (t0, x0, x1), x0 at t0, x1 at t0 + period
        self.settings = settings
        self.sent = self.lost = 0

    @property
    def settings(self) -> LinkSettings:
        return self._settings

    @settings.setter
    def settings(self, settings: LinkSettings) -> None:
        """Take new settings; what is in flight keeps the time it had (it has left)."""
        self._settings = settings.checked()

    def delay_at(self, t: float) -> float:
        """Return the one-way delay (s) of an item that arrives at t (t non-decreasing)."""
        s = self._settings
        if s.jitter == 0.0:
            return s.delay
        u = self._rng.uniform
        if self._x is None or t >= self._x[0] + 2.0 * JITTER_PERIOD:  # first, or idle
            self._x = (t, u(-1.0, 1.0), u(-1.0, 1.0))
        elif t >= self._x[0] + JITTER_PERIOD:
            self._x = (self._x[0] + JITTER_PERIOD, self._x[2], u(-1.0, 1.0))
        t0, x0, x1 = self._x
        k = max(t - t0, 0.0) / JITTER_PERIOD
        return s.delay + s.jitter * (x0 + k * (x1 - x0))

    def put(self, t: float, item) -> bool:
        """Send item at t; return False if it is lost (it never comes out)."""
        s = self._settings
        if not s.connected or (s.loss > 0.0 and self._rng.random() < s.loss):
            self.lost += 1
            return False
        release = t + self.delay_at(t)
        if self._queue and release < self._queue[-1][0]:
            release = self._queue[-1][0]  # never before the one ahead of it
        self._queue.append((release, item))
        self.sent += 1
        return True

    def due(self, t: float) -> list:
        """Return, in order, the items whose time has come by t (and forget them)."""
        out = []
        while self._queue and self._queue[0][0] <= t:
            out.append(self._queue.popleft()[1])
        return out

    def next_time(self):
        """Return when the next item comes out (s), or None when none is in flight."""
        return self._queue[0][0] if self._queue else None

    def __len__(self) -> int:
        return len(self._queue)
