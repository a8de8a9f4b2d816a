"""
The ends of the suite's 1 kHz topics, at the least CPU a message.

Publishers without QoS-event handlers (:func:`quiet_publisher`), a callback that
answers the backlog behind its message in one wake-up (:func:`queued`), and
subscriptions the executor never wakes for (:func:`polled`).
"""
from __future__ import annotations


def quiet_publisher(node, kind, topic: str, qos):
    """
    Create a publisher without QoS-event handlers; qos: a depth or a QoSProfile.

    Each handler is one more waitable in every wait of the executor at 1 kHz; the
    subscribers' side reports incompatible QoS anyway.
    """
    from rclpy.event_handler import PublisherEventCallbacks

    quiet = PublisherEventCallbacks(use_default_callbacks=False)
    return node.create_publisher(kind, topic, qos, event_callbacks=quiet)


# Messages a 1 kHz callback answers in one wake-up at most, its own and those queued
# behind it (see queued): 20 ms of poses or readings, a few ms of work, so a backlog
# drains fast while the other callbacks (a deadman, an estop) get their turn within ms.
DRAIN_MAX = 20


def queued(sub, most: int = DRAIN_MAX - 1, info: bool = False):
    """
    Yield the messages waiting on subscription sub, at most ``most``, in order.

    info: yield (message, info) pairs, info rmw's dict of the message (its
    'received_timestamp', ns of the system clock, among them).

    For a 1 kHz callback to answer the messages queued behind its own.  The executor
    takes one message per wake-up, and a wake-up costs more CPU than the answer to a
    message: after a stall of the machine a queue would drain slowly, and every message
    in it would wait.  Taken here (the call the executor itself makes), each costs only
    its answer.  ``most`` bounds the time the other callbacks (a deadman, an estop) wait
    meanwhile.

    Not public API: rclpy (Jazzy's 7.1) has no take on a Subscription, where rclcpp has
    ``Subscription::take``; its executor takes through ``Subscription.handle.take_message``
    (the pybind11 take of ros2/rclpy#721), and so does this.  Where an rclpy lacks it this
    yields nothing, and the executor delivers the messages one per wake-up.
    """
    from rclpy.exceptions import InvalidHandle

    try:
        with sub.handle:
            for _ in range(most):
                got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    return
                yield got if info else got[0]
    except (InvalidHandle, AttributeError):  # destroyed at shutdown; another rclpy
        return


def polled():
    """
    Return a callback group the SingleThreadedExecutor never waits on nor runs.

    For a node that takes a subscription's messages in a callback of its own (a timer's,
    with :func:`queued`) instead of being woken for each: a wake-up of that executor (a
    wait over every subscription, timer and parameter service of the node) costs several
    times the handling of one message, and on a 2-core machine running the suite's five
    processes those wake-ups took a large share of the CPU.  The EventsExecutor
    (:func:`make_executor`) has no such wake-up and ignores the group: it runs the
    subscription's callback for each message, and the timer's :func:`queued` finds none.
    So a polled subscription's callback is its handler, the same the timer calls.
    """
    from rclpy.callback_groups import CallbackGroup

    class Polled(CallbackGroup):
        def can_execute(self, entity) -> bool:
            return False

        def beginning_execution(self, entity) -> bool:
            return False

        def ending_execution(self, entity) -> None:
            pass

    return Polled()
