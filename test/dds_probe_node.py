"""Test helper process: one rclpy node that reports the node names it sees, as JSON lines.

Usage: python test/dds_probe_node.py NODE_NAME MAX_LIFETIME_S
Run it with ``susp_ros.ros.runtime.env.ros_env(domain)`` as its environment, on a domain the caller
holds a ``susp_ros.testing.domains.DomainLease`` on: it refuses (exit status 2, one line on stderr,
before loading rclpy) a ROS_DOMAIN_ID that is missing or not leased.  It prints
``{"ready": name, "pid": ..., "domain": ...}`` once, then ``{"names": [...]}`` about every
0.1 s, and exits when stdin is closed or MAX_LIFETIME_S has passed.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from test/

from susp_ros.testing.domains import domain_is_leased  # noqa: E402


def main() -> int:
    name, lifetime = sys.argv[1], float(sys.argv[2])
    domain = os.environ.get('ROS_DOMAIN_ID', '')
    if not domain.isdigit() or not domain_is_leased(int(domain)):
        print(f'dds_probe_node: ROS_DOMAIN_ID={domain!r} is not leased by anyone '
              f'(claim it with susp_ros.testing.domains.DomainLease first)', file=sys.stderr)
        return 2
    import rclpy

    rclpy.init()
    node = rclpy.create_node(name)
    stop = threading.Event()

    def watch_stdin() -> None:
        sys.stdin.read()
        stop.set()

    threading.Thread(target=watch_stdin, daemon=True).start()
    deadline = time.monotonic() + lifetime
    print(json.dumps({'ready': name, 'pid': os.getpid(),
                      'domain': os.environ.get('ROS_DOMAIN_ID')}), flush=True)
    try:
        while not stop.is_set() and time.monotonic() < deadline:
            print(json.dumps({'names': sorted(node.get_node_names())}), flush=True)
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
