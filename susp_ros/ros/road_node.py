"""Road node: the road height under each tire for the scenario, driven by the plant's /clock.

On /clock t_k it publishes the samples for t_k .. t_k+lookahead not sent yet, so the
plant always has the end of the period it integrates next (lookahead 1 in lock-step;
more in realtime, where the plant does not wait).
"""

from __future__ import annotations

from rclpy.node import Node

from ..core.experiment import make_road
from . import convert as cv
from . import topics as tp
from .node_main import ReadyGate, run_node
from .parameters import declare_model_parameters, declare_node_parameter, install_validation, model_params


class RoadNode(Node):
    def __init__(self) -> None:
        super().__init__("road")
        declare_model_parameters(self)
        self.scenario = declare_node_parameter(
            self,
            "scenario",
            "same_time",
            "same_time | different_time | iso8608:<A-H>:<seed>[:identical|independent|<coherence>] | step:<h_m>",
        )
        self.min_subscribers = declare_node_parameter(
            self, "min_subscribers", 1, "subscriptions the road topic needs before samples are sent",
            int_range=(0, 64),
        )  # fmt: skip
        self.lookahead = declare_node_parameter(
            self, "lookahead", 1, "periods of road ahead of each /clock sent (realtime: enough to cover the "
            "graph's latency)", int_range=(1, 10000),
        )  # fmt: skip
        self.params = model_params(self)
        self.road = make_road(self.params, self.scenario)  # ValueError names the scenario
        install_validation(self, on_model_change=lambda p: "road parameters are fixed while the node runs")
        self.period_ns = int(round(1e9 / self.params.sim.control_rate))
        self.pub = tp.publisher(self, tp.ROAD)
        gate = ReadyGate(self, self.pub, self.min_subscribers, self._answer)
        tp.subscription(self, tp.CLOCK, lambda msg: gate(cv.stamp_ns(msg)), latest=10)
        self.sent: set[int] = set()
        self.get_logger().info(f"road {self.scenario} ready")

    def _send(self, ns: int) -> None:
        if ns in self.sent:
            return
        t = ns / 1e9
        zl, zr = self.road.heights(t)
        dist = self.params.road.speed * t
        self.pub.publish(cv.road_msg(ns, (float(zl), float(zr)), (dist, dist), self.params.vehicle.half_track))
        self.sent.add(ns)
        if len(self.sent) > 4096:  # only the last few stamps can be asked for again
            self.sent = {s for s in self.sent if s >= ns - 100 * self.period_ns}

    def _answer(self, ns: int) -> None:
        for i in range(self.lookahead + 1):
            self._send(ns + i * self.period_ns)


def main(args: list[str] | None = None) -> int:
    return run_node(RoadNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
