"""The ``main()`` every node shares: init, spin, clean shutdown on SIGINT/SIGTERM, one-line errors."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ..control.lqr import WeightError
from ..core.params import ConfigError


class RunFinished(Exception):
    """Raised inside a callback when a node has done its job (the plant at the end of a run)."""


_STOP = threading.Event()


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM arrived: for a callback that loops for long (the player)."""
    return _STOP.is_set()


def _request_stop(signum, frame) -> None:
    # SIGINT/SIGTERM only set a flag: an exception raised from a signal handler can land inside
    # a C extension call (message deserialization) and come out as a different error.
    _STOP.set()


class ReadyGate:
    """Hold a node's inputs until its publisher has ``min_subscribers``, then pass them on in order.

    A reply sent before the plant (and the recorder) are matched would be lost; the gate keeps
    the inputs that arrive early instead.
    """

    def __init__(self, node, publisher, min_subscribers: int, handler: Callable[[object], None]) -> None:
        self.publisher = publisher
        self.min_subscribers = min_subscribers
        self.handler = handler
        self.pending: list = []
        self.ready = False
        self.timer = node.create_timer(0.01, self._check)

    def _check(self) -> None:
        if self.publisher.get_subscription_count() >= self.min_subscribers:
            self.ready = True
            self.timer.cancel()
            pending, self.pending = self.pending, []
            for item in pending:
                self.handler(item)

    def __call__(self, item) -> None:
        if self.ready:
            self.handler(item)
        else:
            self.pending.append(item)


def wait_acked(publishers, timeout_s: float) -> None:
    """Give reliable subscribers up to ``timeout_s`` per publisher to acknowledge what was sent
    (best effort: called while a node shuts down)."""
    from rclpy.duration import Duration

    for pub in publishers:
        try:
            pub.wait_for_all_acked(Duration(seconds=timeout_s))
        except Exception:  # noqa: BLE001 - best effort during shutdown
            pass


def drain(node, limit: int = 10000) -> int:
    """Take every message already waiting on the node's subscriptions and run its callback.

    rclpy's executor rebuilds its wait set for each callback it runs (hundreds of µs with a
    dozen subscriptions); at 1 kHz with ten topics that, not the work, is what limits a node.
    Taking the queued messages directly costs one take per message. Order across topics is
    that of the subscriptions, which no node here depends on (lock-step matches by stamp).
    """
    done = 0
    busy = True
    while busy and done < limit:
        busy = False
        for sub in list(node.subscriptions):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                continue
            busy = True
            done += 1
            sub.callback(taken[0])
    return done


def run_node(factory: Callable[[], object], args: list[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until done, interrupted or shut down.

    SIGINT and SIGTERM end the loop between callbacks; the messages already queued are still
    handed to the node, then ``node.close()`` runs (the recorder closes its bag there).
    Exit status: 0 when finished or interrupted cleanly, 2 for a bad parameter
    (one line on stderr, naming the parameter), 1 for anything else.
    """
    rclpy.init(args=args if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    node = None
    status = 0
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not _STOP.is_set():
            executor.spin_once(timeout_sec=0.1)
            drain(node)
        if _STOP.is_set():
            drain(node)  # keep what had already arrived (the recorder writes it to the bag)
    except RunFinished:
        status = 0
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except (ConfigError, WeightError, ValueError, FileExistsError, PermissionError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return status
