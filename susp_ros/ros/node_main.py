"""The ``main()`` every node shares: init, spin, clean shutdown on SIGINT/SIGTERM, one-line errors."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from ..control.lqr import WeightError
from ..core.params import ConfigError


class RunFinished(Exception):
    """Raised inside a callback when a node has done its job (the plant at the end of a run)."""


def _terminate(signum, frame):  # SIGTERM: leave spin the same way as SIGINT does
    raise KeyboardInterrupt


def run_node(factory: Callable[[], object], args: list[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until done, interrupted or shut down.

    Exit status: 0 when finished or interrupted cleanly, 2 for a bad parameter
    (one line on stderr, naming the parameter), 1 for anything else.
    """
    rclpy.init(args=args if args is not None else sys.argv)
    signal.signal(signal.SIGTERM, _terminate)
    node = None
    status = 0
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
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
