"""The QoS to take a topic with: what its publishers offer."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def offered_qos(profiles, depth: int) -> QoSProfile:
    """
    Return a QoS (keep last depth) that matches every publisher's of profiles.

    Reliable only when they all are (a reliable subscription hears no best-effort
    publisher: a sensor driver's SensorDataQoS), transient local only when they all are
    (the latched: a subscription that asks it hears no volatile publisher).
    """
    profiles = list(profiles)
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in profiles)
    latched = bool(profiles) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))
