"""Road node: the road height under each tire for the scenario, driven by the plant's /clock.

On /clock t_k it publishes the samples for t_k .. t_k+lookahead not sent yet, so the
plant always has the end of the period it integrates next (lookahead 1 in lock-step;
more in realtime, where the plant does not wait). ``lookahead`` may change at runtime;
the scenario and the model are fixed while the node runs.
"""

from __future__ import annotations

from rclpy.node import Node

from ..core.scenarios import make_road, road_warnings
from . import cdr
from . import convert as cv
from . import topics as tp
from .node_main import ConfigReporter, GraphWait, ReadyGate, run_node, subscribers_missing
from .parameters import NodeParam, declare_model_parameters, declare_node_parameters, install_validation

NODE_PARAMS = (
    NodeParam("scenario", "same_time", "same_time | different_time | "
              "iso8608:<A-H>:<seed>[:identical|independent|<coherence>] | step:<h_m>[:left]"),
    NodeParam("min_subscribers", 1, "subscriptions the road topic needs before samples are sent "
              "(the plant, + 1 with a recorder)", int_range=(0, 64)),
    NodeParam("lookahead", 1, "periods of road sent ahead of each /clock (realtime: enough to cover the "
              "graph's latency)", int_range=(1, 10000), read_only=False),
    NodeParam("startup_timeout", 60.0, "wall time [s] to wait for the plant and the road subscribers before "
              "giving up with an error; 0 = wait forever", float_range=(0.0, 86400.0)),
)  # fmt: skip


class RoadNode(Node):
    def __init__(self) -> None:
        super().__init__("road")
        self.params = declare_model_parameters(self)
        values = declare_node_parameters(self, NODE_PARAMS)
        self.scenario = values["scenario"]
        self.min_subscribers = values["min_subscribers"]
        self.lookahead = values["lookahead"]
        self.road = make_road(self.params, self.scenario)  # the error names the scenario
        for warning in road_warnings(self.params, self.road):
            self.get_logger().warning(f"scenario {self.scenario}: {warning}")
        install_validation(self, node_specs=NODE_PARAMS, on_node_change=self._apply)
        self.period_ns = int(round(1e9 / self.params.sim.control_rate))
        self.pub = tp.publisher(self, tp.ROAD)
        self.config = ConfigReporter(self)
        self.config.report(
            {
                "scenario": self.scenario,
                "speed": f"{self.params.road.speed:g}",
                "bump_height": f"{self.params.road.bump_height:g}",
                "bump_length": f"{self.params.road.bump_length:g}",
            }
        )
        gate = ReadyGate(self, GraphWait(self, self._graph_missing, values["startup_timeout"]), self._answer)
        tp.subscription(self, tp.CLOCK, lambda msg: gate(cv.stamp_ns(msg)), latest=10)
        self.sent: set[int] = set()
        self.get_logger().info(f"road {self.scenario} ready; waiting for the plant")

    def _apply(self, values: dict) -> None:
        if "lookahead" in values:
            self.lookahead = values["lookahead"]

    def _graph_missing(self) -> list[str]:
        missing = subscribers_missing(self.pub, self.min_subscribers, tp.ROAD.name)
        if self.count_publishers(tp.CLOCK.name) < 1:
            missing.append(f"a plant publishing {tp.CLOCK.name}")
        return missing

    def _send(self, ns: int) -> None:
        if ns in self.sent:
            return
        t = ns / 1e9
        zl, zr = self.road.heights(t)
        dist = self.params.road.speed * t
        self.pub.publish(cdr.road(ns, (float(zl), float(zr)), (dist, dist), self.params.vehicle.half_track))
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
