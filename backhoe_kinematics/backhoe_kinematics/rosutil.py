"""What every node of the suite does the same way: start and stop, and diagnostics."""
from __future__ import annotations

import gc
import sys
import time

from .geometry import GeometryError


def spin_node(factory, name: str, args=None, until=None) -> int:
    """``main()`` of a node: init, build it (a bad parameter file is a clear message and
    exit status 2, not a traceback), spin until SIGINT/SIGTERM -- or until ``until(node)``
    is true, then 0.2 s more for the last messages to go out -- and shut down cleanly."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    try:
        node = factory()
    except (GeometryError, ValueError) as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    freeze_garbage_collector()
    try:
        if until is None:
            rclpy.spin(node)
        else:
            while rclpy.ok() and not until(node):
                rclpy.spin_once(node, timeout_sec=0.1)
            time.sleep(0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # a callback caught by the shutdown (SIGTERM) is no error
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# Messages a 1 kHz callback answers in one wake-up at most, its own and those queued
# behind it (see queued): 20 ms of poses or readings, about 3 ms of work, so a backlog
# drains fast while the other callbacks (a deadman, an estop) get their turn within ms.
DRAIN_MAX = 20


def queued(sub, most: int = DRAIN_MAX - 1):
    """The messages waiting on subscription sub, at most ``most``, taken in order.

    For a 1 kHz callback to answer the messages queued behind its own.  The executor
    takes one message per wake-up, and a wake-up with its callback's dispatch costs
    about 0.1 ms of CPU on the 2-core development VM: after a stall of the machine a
    queue drains slowly, and every message in it waits.  Taken here (the call the
    executor itself makes), each costs only its answer; across processes this took the
    teleop's p99 at 1 kHz from 3-50 ms to 2.5-3.5 ms.  ``most`` bounds the time the other
    callbacks (a deadman, an estop) wait meanwhile.  ``Subscription.handle.take_message``
    is rclpy's own (Jazzy), not a public API: where it is missing this yields nothing,
    and the executor delivers the messages one per wake-up as before.
    """
    from rclpy.exceptions import InvalidHandle

    try:
        with sub.handle:
            for _ in range(most):
                got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    return
                yield got[0]
    except (InvalidHandle, AttributeError):  # destroyed at shutdown; another rclpy
        return


def freeze_garbage_collector() -> None:
    """Move everything alive now (modules, geometry, messages) out of the collector's
    reach.  Called once a node is built: a full collection over those objects took 12 ms
    here, a stall every few seconds at 1 kHz; after the freeze it takes 6 us."""
    gc.collect()
    gc.freeze()


def diagnostic_array(stamp, level, name: str, message: str, hardware_id: str, values: dict):
    """A DiagnosticArray with one status."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    st = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = stamp
    arr.status = [st]
    return arr
