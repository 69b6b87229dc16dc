"""Noticing that the plant has left the graph: road, controller and recorder outlive it otherwise.

A node watches the publishers of one plant topic (the road /clock, the controller and the
recorder /suspension/joint_states). Once a plant has published and then none is left for
``bound_s`` of wall time, the node is told once. A plant that ends its run leaves at once; a
killed one leaves when DDS counts it gone (the participant's lease: 10 s in the loopback
profile, config/fastdds_loopback.xml). A plant that comes back within the bound (one
restarted at once) is kept.
"""

from __future__ import annotations

import time
from collections.abc import Callable

#: Wall time [s] without any plant publisher before the plant counts as gone.
GONE_AFTER_S = 2.0


class PlantWatch:
    """Call ``on_gone(gone_s)`` once when the plant has been gone for ``bound_s`` [s].

    ``gone_s`` is how long no publisher of ``topic`` has been seen (at least ``bound_s``).
    """

    def __init__(self, node, topic: str, on_gone: Callable[[float], None], bound_s: float = GONE_AFTER_S,
                 check_every_s: float = 0.25) -> None:
        self.node, self.topic, self.on_gone, self.bound_s = node, topic, on_gone, bound_s
        self.seen = False
        self.gone_since: float | None = None
        self.reported = False
        self.timer = node.create_timer(check_every_s, self.check)

    def check(self) -> None:
        """Look at the graph once (from the node's timer)."""
        if self.reported:
            return
        if self.node.count_publishers(self.topic) > 0:
            self.seen, self.gone_since = True, None
            return
        if not self.seen:  # not there yet: the node's own startup wait says so
            return
        now = time.monotonic()
        self.gone_since = self.gone_since or now
        if now - self.gone_since >= self.bound_s:
            self.reported = True
            self.timer.cancel()
            self.on_gone(now - self.gone_since)
