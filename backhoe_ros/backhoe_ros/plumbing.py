"""
The ROS plumbing every node of the suite shares.

Starting and stopping (:func:`spin_node`, :func:`shutdown`), the executor
(:func:`make_executor`), answering a backlog in one wake-up (:func:`queued`) or taking
messages without one (:func:`polled`), diagnostics
(:func:`diagnostic_array`), parameters with descriptors (:func:`declare`), publishers
without QoS-event handlers (:func:`quiet_publisher`), and the CDR codec of the 1 kHz
messages (:class:`HeaderAndDoubles`, :func:`read_header_and_doubles`).
"""
from __future__ import annotations

import gc
import os
import signal
import struct
import sys
import time


# The environment variable that picks the executor (make_executor): 'single' or 'events'.
EXECUTOR_VARIABLE = 'BACKHOE_EXECUTOR'


def make_executor(context=None):
    """
    Return the executor a node of the suite spins in.

    rclpy's SingleThreadedExecutor, or with ``BACKHOE_EXECUTOR=events`` its
    EventsExecutor (rclpy.experimental; Jazzy's rclpy has it from 7.1.4), which hands
    each message to its callback from C++, without the wait over every entity of the
    node that the other makes per wake-up: about a third less CPU per message at 1 kHz
    (``make bench`` gives both).  Not the default: on an overloaded machine (two busy
    processes more than the two cores) a relay under it once stalled for most of a
    second and lost a third of its messages, where the SingleThreadedExecutor lost none.
    It takes every subscription's messages whatever its callback group (so a
    :func:`polled` subscription's callback must handle its message), runs no coroutine
    callbacks and passes timer callbacks no argument; the suite uses neither.  Its
    spin() runs no callback in rclpy 7.1.6: :func:`spin_node` calls spin_once in a loop,
    as SingleThreadedExecutor.spin does.
    """
    if executor_choice() == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


def executor_choice() -> str:
    """Return 'events' or 'single': the executor :func:`make_executor` builds here."""
    choice = os.environ.get(EXECUTOR_VARIABLE, 'single')
    if choice not in ('events', 'single'):
        raise ValueError(f"{EXECUTOR_VARIABLE}={choice!r}: 'events' or 'single'")
    if choice == 'events':
        try:
            from rclpy.experimental import EventsExecutor  # noqa: F401
        except ImportError:  # an rclpy before 7.1.4
            return 'single'
    return choice


def spin_node(factory, name: str, args=None, until=None) -> int:
    """
    Run a node as its ``main()``: init, build, spin, shut down cleanly.

    A bad parameter file or value (ValueError, ParameterError among them, or a
    parameter rclpy refuses) is a one-line message and exit status 2, not a traceback.
    Spins until SIGINT/SIGTERM, or until
    ``until(node)`` is true and then 0.2 s more for the last messages to go out.
    Returns the node's ``exit_code`` attribute if it has one, else 0.

    SIGINT and SIGTERM go to rclpy's handlers, which shut the context down and wake the
    executor, and then to one here that only notes them: Python's own would raise
    KeyboardInterrupt wherever the callback running then is (in a recorder's write it
    leaves half a record and a bag that cannot be read).  A second one interrupts at
    once.
    """
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    stop = []  # the signals so far

    def on_signal(*_):
        if stop:
            raise KeyboardInterrupt
        stop.append(True)

    for sig in (signal.SIGINT, signal.SIGTERM):  # before rclpy's, which call it after theirs
        signal.signal(sig, on_signal)
    rclpy.init(args=args)
    # Built before the node logs that it is up, so a Ctrl-C that follows cannot catch
    # the executor half-built (its __del__ then prints a traceback).
    executor = make_executor()
    node = None
    try:
        node = factory()
        executor.add_node(node)
        freeze_garbage_collector()
    except (Exception, KeyboardInterrupt) as exc:  # a bad parameter, or a signal
        bad = isinstance(exc, (ValueError, ParameterException)) and not stop
        if not (bad or stop):
            raise
        if bad:
            print(f'{name}: {exc}', file=sys.stderr)
        if node is not None:
            node.destroy_node()
        shutdown()
        return 2 if bad else 0
    try:
        # spin_once in a loop (see make_executor).
        while rclpy.ok() and not stop and not (until is not None and until(node)):
            executor.spin_once(timeout_sec=0.1)
        if until is not None and not stop:
            time.sleep(0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # a callback caught by the shutdown (SIGTERM) is no error
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        shutdown()
    return int(getattr(node, 'exit_code', 0))  # a node that gave up says so


def shutdown() -> None:
    """
    Shut the default context down unless it is already: ``rclpy.try_shutdown`` made safe.

    On SIGINT rclpy's signal handler shuts the contexts down from a thread of its own;
    it can do so between try_shutdown's check and its call, and rcl then refuses the
    second shutdown (RCLError) although the context is down as wanted.
    """
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    try:
        rclpy.try_shutdown()
    except _rclpy.RCLError:
        if rclpy.ok():
            raise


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
    meanwhile.  ``Subscription.handle.take_message`` is rclpy's own (Jazzy), not a
    public API: where it is missing this yields nothing, and the executor delivers the
    messages one per wake-up.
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


def freeze_garbage_collector() -> None:
    """
    Move everything alive now (modules, geometry, messages) out of the collector's reach.

    Called once a node is built: a full collection over those objects is a stall of
    milliseconds at 1 kHz; after the freeze it costs microseconds.
    """
    gc.collect()
    gc.freeze()


def diagnostic_array(stamp, level, name: str, message: str, hardware_id: str, values: dict):
    """Return a DiagnosticArray with one status."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    st = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = stamp
    arr.status = [st]
    return arr


def quiet_publisher(node, kind, topic: str, qos):
    """
    Create a publisher without QoS-event handlers; qos: a depth or a QoSProfile.

    Each handler is one more waitable in every wait of the executor at 1 kHz; the
    subscribers' side reports incompatible QoS anyway.
    """
    from rclpy.event_handler import PublisherEventCallbacks

    quiet = PublisherEventCallbacks(use_default_callbacks=False)
    return node.create_publisher(kind, topic, qos, event_callbacks=quiet)


def declare(node, name: str, default, description: str, unit: str = '', low=None, high=None,
            read_only: bool = False):
    """
    Declare a parameter with its descriptor and return its value.

    ``description`` and ``unit`` show in ``ros2 param describe``; ``low``/``high`` give
    a number its range (both or neither); ``read_only`` for what a change at run time
    cannot take back (a machine's geometry, the topics' depths).
    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    text = f'{description} [{unit}]' if unit else description
    desc = ParameterDescriptor(description=text, read_only=read_only)
    if low is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f'{name}: a range needs a numeric default')
        if isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                            to_value=float(high), step=0.0)]
    return node.declare_parameter(name, default, desc).value


# ---------------------------------------------------------------------------------------
# The 1 kHz messages as CDR bytes.
#
# PoseStamped (in), CylinderCommand and WrenchStamped (out) are all a std_msgs/Header
# followed by float64s only.  rclpy converts a Python message to C and has the
# middleware serialize that, and the same the other way in; as bytes, a message skips
# both.  This writes and reads the bytes: CDR as ROS 2 sends it -- a 4-byte
# encapsulation header (plain CDR; byte 1 is 1 for little endian, 0 for big), then the
# fields, each aligned to its size counted from the end of that header.  The tests check
# the bytes against rclpy's own serializer and deserializer.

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
