"""The one use of rclpy's private API in the package, kept here so that an rclpy upgrade that
changes it breaks one function (and ``test/test_rclpy_private.py``), not the nodes.

rclpy (Jazzy) has no public call that takes one waiting message from a subscription: its
executors do it through the subscription's C handle (``Executor._take_subscription``). The
nodes' :meth:`~susp_ros.ros.runtime.node.SuspNode.drain` does the same to take every queued message
without rebuilding a wait set per message (see there why).

A subscription that no executor should run (the recorder's: it takes its messages in batches
from a timer) is taken off its node's list of subscriptions by :func:`unlisted`, which is what
every rclpy executor, the EventsExecutor included, builds its set of entities from.

The spin clock's executor (:class:`~susp_ros.ros.runtime.spin.SpinExecutor`) extends rclpy's
``EventsExecutor`` through its extension point, ``spin_once``; ``rclpy.experimental.events_executor
.EventsExecutor`` is a factory function, so the class it makes is :data:`EventsExecutorBase`, and
:func:`events_executor` makes one (or one of a subclass) as that factory does.

rclpy exports no public name for the error rcl raises when it refuses a command line (a params
file it cannot parse): :data:`RCLError` is the extension's class, which ``rclpy.init`` raises.
"""

from __future__ import annotations

from typing import Any

from rclpy._rclpy_pybind11 import RCLError
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

__all__ = ["EventsExecutorBase", "RCLError", "events_executor", "take", "unlisted"]

#: The class of rclpy's EventsExecutor (what ``rclpy.experimental.events_executor.EventsExecutor()`` returns).
EventsExecutorBase = _rclpy.EventsExecutor


def events_executor(cls: type = EventsExecutorBase, context: Any = None) -> Any:
    """An EventsExecutor of class ``cls`` (:data:`EventsExecutorBase` or a subclass) on ``context`` (the
    default one), set up as rclpy's factory sets one up: a Python traceback for a crash in its C++,
    woken when the context shuts down."""
    import faulthandler

    import rclpy

    context = context if context is not None else rclpy.get_default_context()
    faulthandler.enable()
    executor = cls(context)
    context.on_shutdown(executor.wake)
    return executor


def take(subscription: Any) -> Any | None:
    """The next message waiting on ``subscription`` (a ``rclpy.subscription.Subscription``), or None.

    What the rclpy executor does before it calls the subscription's callback: the handle's
    ``take_message(msg_type, raw)`` under the handle's lock; its result is ``(message, info)``.
    """
    with subscription.handle:
        taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
    return None if taken is None else taken[0]


def unlisted(node: Any, subscription: Any) -> Any:
    """``subscription``, just made by ``node``, taken off the node's list: no executor waits on it
    or calls its callback, :func:`take` reads its messages, and ``subscription.destroy()`` ends it
    (``node.destroy_node()`` no longer does). Returns it. Call it right after making it, before
    an executor next collects the node's entities (it does so between callbacks: made inside a
    callback, as the recorder's joint_states subscription is, is in time)."""
    node._subscriptions.remove(subscription)
    return subscription
