"""The package's road node, with a switch: SIGUSR1 stops it sending (it goes on hearing /clock),
SIGUSR2 makes it send again (from where the clock is then, the samples it left out first).

    python test/pausable_road_node.py --ros-args --params-file config/params.yaml -p ...

A road ahead that stops arriving and comes back, driven by the test (test_preview_graph.py), with
everything else of the road node as it is: its parameters, its report on /suspension/config.
"""

import signal
import sys

from susp_ros.ros.nodes.road import RoadNode
from susp_ros.ros.runtime.node_main import run_node


class PausableRoadNode(RoadNode):
    paused = False

    def _answer(self, ns: int) -> None:
        if not PausableRoadNode.paused:
            super()._answer(ns)


def _switch(paused: bool):
    def handler(signum, frame) -> None:
        PausableRoadNode.paused = paused

    return handler


if __name__ == "__main__":
    signal.signal(signal.SIGUSR1, _switch(True))
    signal.signal(signal.SIGUSR2, _switch(False))
    raise SystemExit(run_node(PausableRoadNode, sys.argv))
