"""Road node: the road height under each tire for the scenario, driven by the plant's /clock.

The road goes out ahead of the plant's clock, several periods per message: on /clock t_k the node
makes sure every sample up to t_k + ``ahead_periods`` periods has been sent (how far ahead), sending
the next ``samples_per_message`` periods (or more) in messages of that many samples when it has not.
So the plant always has the end of the period it integrates next, a controller whose law reads the
road ahead has its horizon (``ahead_periods`` >= its ``road_ahead_periods``; ``python -m susp_ros.run``
and the launch file set it so), and the graph carries one road message per ``samples_per_message``
periods instead of one per period. The samples are the scenario's road wherever the clock is, past
the run's end too (as the offline engine reads it). A /clock that goes back (a restarted plant)
starts again from there. ``ahead_periods`` and ``samples_per_message`` may change at runtime (both are
in the node's report on /suspension/config, again after a change); the scenario and the model are
fixed while the node runs.
"""

from __future__ import annotations

import numpy as np

from susp_ros.model.road import road_on_grid
from susp_ros.model.rules import Rule
from susp_ros.model.scenarios import make_road, road_warnings
from susp_ros.ros.runtime import cdr
from susp_ros.ros.runtime.node import (
    CPU_AFFINITY,
    RUN_ID,
    ConfigReporter,
    ReadyGate,
    SuspNode,
    min_subscribers,
    startup_timeout,
    subscribers_missing,
)
from susp_ros.ros.runtime.node_main import run_node
from susp_ros.ros.runtime.parameters import NodeParam
from susp_ros.ros.runtime.plant_watch import PlantWatch
from susp_ros.ros.runtime.topics import publisher, subscription
from susp_ros.wire import topics as tp

NODE_PARAMS = (
    NodeParam("scenario", "same_time", "same_time | different_time | "
              "iso8608:<A-H>:<seed>[:identical|independent|<coherence>] | step:<h_m>[:left]"),
    min_subscribers(1, "subscriptions the road topic needs before samples are sent (the plant, + 1 with a "
                    "recorder, + 1 with a controller whose law reads the road ahead)"),
    NodeParam("ahead_periods", 1, "how far ahead: the periods of road sent ahead of each /clock t_k (all "
              "samples up to t_k + ahead_periods T). At least the controller's road_ahead_periods for a law that "
              "reads the road ahead; realtime: plus enough to cover the graph's latency. python -m susp_ros.run "
              "and the launch file set it", rule=Rule.integer(1, 10000), read_only=False),
    NodeParam("samples_per_message", 20, "road samples (periods) per message: one message per "
              "samples_per_message periods", rule=Rule.integer(1, 1000), read_only=False),
    startup_timeout("the plant and the road subscribers"),
    CPU_AFFINITY,
    RUN_ID,
)


#: The names the two parameters had before (refused with the new one: "lookahead" and "preview" said
#: neither which is how far ahead nor which is samples per message).
RENAMED = {"lookahead": "ahead_periods", "preview": "samples_per_message"}


class RoadNode(SuspNode):
    MODEL_GROUPS = ("vehicle", "strut", "road", "sim")  # all read-only
    NODE_PARAMS = NODE_PARAMS
    RENAMED_PARAMS = RENAMED

    def __init__(self) -> None:
        super().__init__("road")
        values = self.values
        self.scenario = values["scenario"]
        self.min_subscribers = values["min_subscribers"]
        self.ahead_periods, self.samples_per_message = values["ahead_periods"], values["samples_per_message"]
        self.road = make_road(self.params, self.scenario)  # the error names the scenario
        for warning in road_warnings(self.params, self.road):
            self.log_at_start(f"scenario {self.scenario}: {warning}", warning=True)
        self.sent = 0
        self.period_ns = int(round(1e9 / self.params.sim.control_rate))
        self.pub = publisher(self, tp.ROAD)
        self.config = ConfigReporter(self)
        self._report()
        gate = ReadyGate(self, self.graph_wait(self._graph_missing), self._answer)
        subscription(self, tp.CLOCK, lambda data: gate(cdr.read_clock(data)), latest=10, raw=True)
        self.horizon_ns: int | None = None  # the last stamp sent
        self.last_clock_ns = -1
        self.plant_watch = PlantWatch(self, tp.CLOCK.name, self._plant_gone)
        self.log_at_start(f"road {self.scenario} ready; waiting for the plant")

    def _plant_gone(self, gone_s: float) -> None:
        """The plant has left the graph (its run ended, or it died): no clock to follow any more."""
        sent = "nothing" if self.horizon_ns is None else f"up to t={self.horizon_ns / 1e9:.3f} s"
        self.get_logger().info(f"the plant has left the graph (no publisher of {tp.CLOCK.name} for {gone_s:.1f} s): "
                               f"road exiting (sent {sent})")
        self.finish()

    def summary(self) -> str:
        sent = "" if self.horizon_ns is None else f" up to t={self.horizon_ns / 1e9:.3f} s"
        return f"road {self.scenario}: sent {self.sent} road messages{sent}"

    def _report(self) -> None:
        self.config.report(
            {
                "scenario": self.scenario,
                "speed": f"{self.params.road.speed:g}",
                "bump_height": f"{self.params.road.bump_height:g}",
                "bump_length": f"{self.params.road.bump_length:g}",
                "ahead_periods": self.ahead_periods,
                "samples_per_message": self.samples_per_message,
            }
        )

    def apply_params(self, values: dict) -> None:
        if "ahead_periods" in values:
            self.ahead_periods = values["ahead_periods"]
        if "samples_per_message" in values:
            self.samples_per_message = values["samples_per_message"]
        if "ahead_periods" in values or "samples_per_message" in values:
            self._report()  # (a controller reading the road ahead checks its horizon against it)

    def _graph_missing(self) -> list[str]:
        missing = subscribers_missing(self.pub, self.min_subscribers, tp.ROAD.name)
        if self.count_publishers(tp.CLOCK.name) < 1:
            missing.append(f"a plant publishing {tp.CLOCK.name}")
        return missing

    def _send(self, first_ns: int, n: int) -> None:
        """One message: the samples of the n periods from ``first_ns`` on."""
        stamps = [first_ns + i * self.period_ns for i in range(n)]
        # t_k = k T as the offline engine's grid has it (np.arange(n) * T): stamp / 1e9 differs from it
        # in the last bit at some k, and so would the road height there
        times = np.arange(first_ns // self.period_ns, first_ns // self.period_ns + n) * self.params.control_period_s
        zl, zr = road_on_grid(self.road, times)
        dist = (self.params.road.speed * times).tolist()
        self.pub.publish(
            cdr.road(stamps, list(zip(zl.tolist(), zr.tolist(), strict=True)), dist, self.params.vehicle.half_track)
        )
        self.sent += 1

    def _answer(self, ns: int) -> None:
        if ns < self.last_clock_ns:  # the clock went back: a restarted plant wants its road again
            self.horizon_ns = None
        self.last_clock_ns = ns
        need = ns + self.ahead_periods * self.period_ns
        start = ns if self.horizon_ns is None else self.horizon_ns + self.period_ns
        if start > need:
            return
        per = self.samples_per_message
        end = max(need, start + (per - 1) * self.period_ns)
        while start <= end:
            n = min(per, (end - start) // self.period_ns + 1)
            self._send(start, n)
            start += n * self.period_ns
        self.horizon_ns = end


def main(args: list[str] | None = None) -> int:
    return run_node(RoadNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
