"""Watch the ROS graph's node names (the observer of the node_startup section).

    python bench/observe.py LIFETIME_S   (in a ros_env environment; stdout: one event per line)

Prints ``ready <t>`` once its own node ``bench_observer`` is in the graph it sees, then
``up <name> <t>`` and ``down <name> <t>`` as node names appear and disappear, polling
``get_node_names()`` every 10 ms (the graph cache is filled by the rmw's discovery thread; no
spinning needed). ``t`` is ``time.monotonic()``, the host-wide steady clock the benchmark reads
too. Exits after LIFETIME_S, when stdin closes (the benchmark ended), or on SIGINT / SIGTERM.
"""

from __future__ import annotations

import signal
import sys
import threading
import time

import rclpy
from rclpy.signals import SignalHandlerOptions

NAME = "bench_observer"
POLL_S = 0.01


def main() -> int:
    lifetime = float(sys.argv[1])
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())

    def watch_stdin() -> None:
        sys.stdin.read()  # returns at EOF: the benchmark closed the pipe or died
        stop.set()

    threading.Thread(target=watch_stdin, daemon=True).start()
    deadline = time.monotonic() + lifetime
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(NAME)
    seen: set[str] = set()
    ready = False
    try:
        while not stop.is_set() and time.monotonic() < deadline:
            names = set(node.get_node_names())
            now = time.monotonic()
            if not ready and NAME in names:
                ready = True
                print(f"ready {now:.6f}", flush=True)
            for name in sorted(names - seen - {NAME}):
                print(f"up {name} {now:.6f}", flush=True)
            for name in sorted(seen - names):
                print(f"down {name} {now:.6f}", flush=True)
            seen = names - {NAME}
            time.sleep(POLL_S)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
