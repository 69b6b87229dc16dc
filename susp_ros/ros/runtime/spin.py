"""The spin clock: a periodic callback the process's loop fires on time without ever sleeping,
and :class:`SpinExecutor`, the EventsExecutor that runs it (extended at rclpy's extension point,
``spin_once``; the class comes from :mod:`susp_ros.ros.runtime.rclpy_private`)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from susp_ros.ros.runtime.rclpy_private import EventsExecutorBase, take

#: The executor's wait when every subscription is the loop's and no clock runs yet (before the
#: realtime plant's first tick): what arrives waits at most this long.
IDLE_POLLED_S = 0.002
#: While a :class:`SpinClock` runs, how often the loop lets the executor run one of its events
#: (timers, services); each such call may sleep, so not more often (docs/benchmarks.md).
EXECUTOR_EVERY_S = 0.005
#: Messages a loop turn takes from one node's polled subscriptions before the executor's turn.
TURN_LIMIT = 32


class SpinClock:
    """A periodic callback that the process's :class:`SpinExecutor` fires on time without ever
    sleeping: the realtime plant's ``clock:=spin``. A timer that sleeps in the executor is woken by
    the OS, and on a virtual machine a sleeping CPU can take milliseconds to come back
    (docs/benchmarks.md); the price of never sleeping is one CPU at 100 % while the clock runs.
    Like an rcl timer it skips the periods it missed (the plant counts them)."""

    def __init__(self, period_s: float, callback: Callable[[], None]) -> None:
        self.period_s = float(period_s)
        self.callback = callback
        self.due = time.monotonic() + self.period_s
        _CLOCKS.append(self)

    def fire_if_due(self, now: float) -> None:
        if now < self.due:
            return
        self.due += self.period_s
        if self.due <= now:  # periods missed: the next one still ahead
            self.due = now + self.period_s - (now - self.due) % self.period_s
        self.callback()

    def cancel(self) -> None:
        if self in _CLOCKS:
            _CLOCKS.remove(self)


#: The clocks of this process that run (the one process-wide list :class:`SpinExecutor` fires).
_CLOCKS: list[SpinClock] = []


def take_waiting(subscriptions: list, limit: int = 10000) -> int:
    """Take what is waiting on ``subscriptions``, one message of each in turn, and run each
    subscription's callback on it, until none is left or ``limit`` were taken; how many."""
    done = 0
    busy = True
    while busy and done < limit:
        busy = False
        for sub in subscriptions:
            msg = take(sub)
            if msg is None:
                continue
            busy = True
            done += 1
            sub.callback(msg)
    return done


class SpinExecutor(EventsExecutorBase):
    """The EventsExecutor of a process whose loop spins (a node whose ``spins`` is set: the realtime
    plant on its spin clock), extended at rclpy's extension point, ``spin_once``.

    Its subscriptions are the ones the nodes took off the executor
    (:meth:`~susp_ros.ros.runtime.node.SuspNode.unlist_subscriptions`; ``polled``: one list per
    node still spinning). While a :class:`SpinClock` runs, ``spin_once`` never waits: it fires the
    clock when due, takes what waits on ``polled``, and lets the EventsExecutor run one event (a
    timer, a service) once every :data:`EXECUTOR_EVERY_S`; in the other turns it gives the CPU to
    any other thread ready on it (``sched_yield``: a controller pinned beside the plant). Before a
    clock runs (the realtime plant's start) it takes what waits and lets the EventsExecutor wait
    up to :data:`IDLE_POLLED_S` for an event."""

    def __init__(self, context) -> None:
        super().__init__(context)
        self.polled: list[list] = []
        self.executor_at = 0.0

    def spin_once(self, timeout_sec: float | None = None) -> None:
        if not _CLOCKS:
            for subs in self.polled:
                take_waiting(subs, TURN_LIMIT)
            super().spin_once(timeout_sec=IDLE_POLLED_S)
            return
        now = time.monotonic()
        for clock in list(_CLOCKS):
            clock.fire_if_due(now)
        for subs in self.polled:
            take_waiting(subs, TURN_LIMIT)
        if now >= self.executor_at:
            self.executor_at = now + EXECUTOR_EVERY_S
            super().spin_once(timeout_sec=0)
        else:
            os.sched_yield()
