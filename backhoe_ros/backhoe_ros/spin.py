"""
Starting and stopping a node of the suite.

Its ``main()`` (:func:`spin_node`), a safe :func:`shutdown`, the executor it spins in
(:func:`make_executor`), and the garbage collector frozen once it is built.
"""
from __future__ import annotations

import gc
import os
import signal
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
    processes more than the two cores) a relay under it can stall for most of a second
    and lose a third of its messages, where the SingleThreadedExecutor loses none.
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


def freeze_garbage_collector() -> None:
    """
    Move everything alive now (modules, geometry, messages) out of the collector's reach.

    Called once a node is built: a full collection over those objects is a stall of
    milliseconds at 1 kHz; after the freeze it costs microseconds.
    """
    gc.collect()
    gc.freeze()
