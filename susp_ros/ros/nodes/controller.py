"""Controller node: state in (joint_states), orifice command out, stamped with the state's time.

``controller_type`` picks the law (one of :data:`susp_ros.control.ROS_CONTROLLERS`); it is fixed
while the node runs. Every other parameter the law uses can be changed at runtime with
``ros2 param set``: the weights and gains under ``control.*`` and the controller's model of
the vehicle (``vehicle.*``, ``strut.*``, ``gas.*``, ``valve.*``). The law is rebuilt from the
new values and used from the next state on; a change it cannot take (LQR weights without a
stabilizing gain, a value outside its range) is refused with the reason and the running law
is kept. ``sim.*`` is the plant's business: read-only here; ``road.*`` the controller does not
read, nor declare.

A law that reads the road ahead (``road_ahead_periods`` = N, e.g. ``preview_lqr``) gets it from
``/suspension/road`` as the offline engine gets it from the scenario: at t_k the heights under both
tires at t_k, ..., t_k + N T (:class:`~susp_ros.ros.runtime.road_ahead.RoadAhead`). The node waits
for the road's report of how far ahead it sends (``ahead_periods`` on /suspension/config) and
refuses to start, in one line, when that is less than N. Lock-step: it answers t_k once the road up
to t_k + N T has arrived (so the run equals the offline one; the road node sends the scenario's road
past the run's end too, as offline). Realtime: a state whose road ahead has not all arrived (a road
that stopped) is answered in the law's no-preview form (``road_ahead=None``), said once on
/diagnostics (WARN "road ahead lost"), and the preview is used again, said once (OK "road ahead
back"), from the first state whose road ahead is there. A runtime change that makes the law read
further ahead than the road sends is refused with the road's ``ahead_periods`` to raise first; a
road whose ``ahead_periods`` is lowered below N during a run is a lost road ahead (both modes).
"""

from __future__ import annotations

import numpy as np

from susp_ros.control import ROS_CONTROLLERS, make_controller, reads_road_ahead, road_ahead_periods
from susp_ros.control.lqr import lqr_gain
from susp_ros.errors import InputError, SuspRosError
from susp_ros.model.params import params_to_dict
from susp_ros.model.plant import strut_kinematics
from susp_ros.model.rules import Rule
from susp_ros.ros.runtime import cdr
from susp_ros.ros.runtime import convert as cv
from susp_ros.ros.runtime.node import (
    CPU_AFFINITY,
    RT_PRIORITY,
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
from susp_ros.ros.runtime.road_ahead import RoadAhead
from susp_ros.ros.runtime.topics import publisher, subscription
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import joint_state_to_state

NODE_PARAMS = (
    NodeParam("controller_type", "fl_lqr", "control law (one that reads the road ahead takes it from "
              "/suspension/road: the road's ahead_periods must be at least its road_ahead_periods)",
              rule=Rule.one_of(ROS_CONTROLLERS)),
    min_subscribers(1, "subscriptions the command topic needs before commands are sent (the plant, + 1 with "
                    "a recorder)"),
    startup_timeout("the plant and the command subscribers"),
    CPU_AFFINITY,
    RT_PRIORITY,
    RUN_ID,
)


class NewestStateGate(ReadyGate):
    """The controller's :class:`ReadyGate`: of the states that arrive before its graph is ready it
    keeps only the newest. A plant answers one state per period (lock-step waits for the newest,
    realtime applies the newest), so an older one is worthless; a controller restarted into a
    running graph would otherwise answer every state the plant sent while it started, a burst of
    stale commands the plant ignores, before the one it waits for."""

    def __call__(self, item) -> None:
        if self.ready:
            self.handler(item)
        else:
            self.pending[:] = [item]


class ControllerNode(SuspNode):
    MODEL_GROUPS = ("vehicle", "strut", "gas", "valve", "sim", "control")
    READ_ONLY_GROUPS = ("sim",)
    NODE_PARAMS = NODE_PARAMS

    def __init__(self) -> None:
        super().__init__("controller")
        values = self.values
        self.kind = values["controller_type"]
        self.min_subscribers = values["min_subscribers"]
        self.controller = make_controller(self.kind, self.params)
        self._next = None  # (model, law) of a change accepted, until it is set
        # the road ahead (a law that reads it): N, the road's reach, the samples, the state waiting for them
        self.reads_road = reads_road_ahead(self.controller)
        self.periods_ahead = road_ahead_periods(self.controller)
        self.period_ns = int(round(1e9 / self.params.sim.control_rate))
        self.road = RoadAhead(self.period_ns)
        self.road_sends: int | None = None  # the road's ahead_periods, from its report
        self.mode: str | None = None  # the plant's, from its report
        self.pending: tuple[int, np.ndarray] | None = None  # (stamp, state) waiting for its road ahead
        self.preview_seen = False  # a state has been answered with its road ahead
        self.road_lost = False  # answering in the no-preview form, said on /diagnostics
        self.no_preview_answers = 0  # states answered without their road ahead
        self.bad_road_messages = 0
        self._warm_up()
        self.pub = publisher(self, tp.ORIFICE_COMMAND)
        self.diag_pub = publisher(self, tp.DIAGNOSTICS)
        self.realtime = None  # what real-time practice it got, once it knows the plant's mode
        self.config = ConfigReporter(self, on_report=self._on_report)
        self._report()
        wait = self.graph_wait(self._graph_missing)
        if self.reads_road:  # (keep all: lock-step needs every sample, and the road is a message per 20 periods)
            subscription(self, tp.ROAD, self._on_road, raw=True)
        subscription(self, tp.JOINT_STATES, NewestStateGate(self, wait, self._answer), latest=10, raw=True)
        self.answered = 0
        self.bad_states = 0
        self.last_stamp_ns = 0
        self.plant_watch = PlantWatch(self, tp.JOINT_STATES.name, self._plant_gone)
        self.log_at_start(f"controller {self.kind} ready; waiting for the plant"
                          + (f" and the road ({self.periods_ahead} periods ahead)" if self.reads_road else ""))

    def _on_report(self, sender: str, values: dict[str, str]) -> None:
        """The plant's report says its mode: a realtime run gets the node's ``rt_priority``. The road's
        says how far ahead it sends (a law that reads the road ahead checks its horizon against it)."""
        if sender == "plant" and self.realtime is None and values.get("mode") in ("lockstep", "realtime"):
            self.mode = values["mode"]
            self.realtime = self.realtime_setup(realtime=values["mode"] == "realtime")
        if sender == "road" and self.reads_road and "ahead_periods" in values:
            try:
                self.road_sends = int(values["ahead_periods"])
            except ValueError:
                return
            self._check_road_reach()

    def _reach_text(self, n: int) -> str:
        return (f"{self.kind} reads the road {n} periods ({n * self.period_ns / 1e9:g} s) ahead; the road sends "
                f"{self.road_sends} periods ahead of /clock (its ahead_periods)")

    def _check_road_reach(self) -> None:
        """Before the first answer a road that sends less than the law reads ahead is refused (the
        node fails: one line, exit status 2); during a run it is a lost road ahead."""
        n = self.periods_ahead
        if self.road_sends is not None and self.road_sends < n and self.answered == 0 and self.pending is None:
            self.fail(InputError(f"controller: {self._reach_text(n)}: start the road with ahead_periods >= {n} "
                                 f"(realtime: {n} + the graph's latency; python -m susp_ros.run and the launch file "
                                 "set it)"))
            return
        self._answer_pending()

    def _plant_gone(self, gone_s: float) -> None:
        """The plant has left the graph (its run ended, or it died): nothing more to answer."""
        self.get_logger().info(f"the plant has left the graph (no publisher of {tp.JOINT_STATES.name} for "
                               f"{gone_s:.1f} s): controller exiting after {self.answered} commands")
        self.finish()

    def summary(self) -> str:
        bad = f", {self.bad_states} states ignored" if self.bad_states else ""
        road = f", {self.no_preview_answers} without the road ahead" if self.no_preview_answers else ""
        return f"controller {self.kind}: answered {self.answered} states{road}{bad}"

    def _warm_up(self) -> None:
        """Answer the initial state once before the run: the first call of a compiled law loads
        numba's cached machine code (about 0.1-0.3 s), which would delay the first command (with a
        road ahead of zeros too, for a law that reads it)."""
        x = self.controller.plant.initial_state()
        self.controller.command(x)
        if self.periods_ahead > 0:
            flat = np.zeros(self.periods_ahead + 1)
            self.controller.command(x, road_ahead=(flat, flat))
        strut_kinematics(x, self.controller.c)

    def _graph_missing(self) -> list[str]:
        missing = subscribers_missing(self.pub, self.min_subscribers, tp.ORIFICE_COMMAND.name)
        if self.count_publishers(tp.JOINT_STATES.name) < 1:
            missing.append(f"a plant publishing {tp.JOINT_STATES.name}")
        if self.reads_road:
            if self.mode is None:
                missing.append(f"the plant's report of its mode on {tp.CONFIG.name}")
            if self.road_sends is None:
                missing.append(f"a road's report of how far ahead it sends (ahead_periods on {tp.CONFIG.name})")
        return missing

    def _report(self) -> None:
        control = params_to_dict(self.params)["control"]
        road = {"road_ahead_periods": self.periods_ahead} if self.reads_road else {}
        self.config.report({"controller_type": self.kind, **road, **control})

    def check_model(self, new) -> str | None:
        """Build the law for the new values; refuse (keeping the running one) if it cannot be built,
        or if it would read further ahead than the road sends."""
        self._next = None
        try:
            old, now = self.params.control, new.control
            if (old.q, old.r, old.epsilon) != (now.q, now.r, now.epsilon):
                # the weights must be a valid LQR design whichever law runs (clipped_lqr and fl_lqr use them)
                lqr_gain(new, now.q, now.r, now.epsilon)
            law = make_controller(self.kind, new)
        except SuspRosError as exc:
            return str(exc)
        n = road_ahead_periods(law)
        if self.reads_road and self.road_sends is not None and n > self.road_sends:
            return f"{self._reach_text(n)}: raise the road's ahead_periods to {n} or more first"
        self._next = (new, law)
        return None

    def apply_model(self, new) -> None:
        """The law built for the accepted values, used from the next state on."""
        built, controller = self._next if self._next is not None else (None, None)
        self._next = None
        if built != new:  # (not the values checked: build it for these)
            controller = make_controller(self.kind, new)
        controller.carry_memory(self.controller)  # (a law with memory goes on from where it is)
        controller.nonfinite_states = self.controller.nonfinite_states
        self.controller = controller  # the next state gets the new law
        self.periods_ahead = road_ahead_periods(controller)
        self.params = new
        self.get_logger().info(f"{self.kind}: parameters changed; law rebuilt"
                               + (f" ({self.periods_ahead} periods of road ahead)" if self.reads_road else ""))
        self._report()
        self._answer_pending()  # (a shorter horizon may have its road already)

    # -- the road ahead ------------------------------------------------------------------------

    def _on_road(self, data: bytes) -> None:
        try:
            samples = cdr.read_road(data)
        except ValueError as exc:
            self.bad_road_messages += 1
            self.get_logger().warning(f"ignoring road message: {exc}", throttle_duration_sec=1.0)
            return
        self.road.add(samples)
        if self.pending is not None:
            self._answer_pending()

    def _waits_for_road(self) -> bool:
        """Whether a state whose road ahead has not all arrived waits for it: lock-step always (the
        road sends it on the plant's /clock), realtime only before the first (the plant offers x_0
        until it is answered); never when the road sends less than the law reads."""
        if self.road_sends is None or self.road_sends < self.periods_ahead:
            return False
        return self.mode != "realtime" or not self.preview_seen

    def _answer_pending(self) -> None:
        if self.pending is None:
            return
        ns, x = self.pending
        n = self.periods_ahead
        window = self.road.window(ns // self.period_ns, n) if n > 0 else None
        if window is None and n > 0 and self._waits_for_road():
            return
        self.pending = None
        self._command(ns, x, window)

    def _road_status(self, ns: int, level: int, message: str, extra: dict) -> None:
        self.diag_pub.publish(cv.diagnostic_msg(ns, "susp_ros: controller", level, message, {
            "t": f"{ns / 1e9:.3f}", "road_ahead_periods": self.periods_ahead, "road_sends": self.road_sends,
            "newest_road_t": f"{self.road.newest * self.period_ns / 1e9:.3f}" if self.road.newest >= 0 else "none",
            "no_preview_answers": self.no_preview_answers, **extra}))

    # -- the answer ----------------------------------------------------------------------------

    def _answer(self, data: bytes) -> None:
        try:
            msg = cdr.read_joint_state(data)  # (a raw subscription: a third of the cost of a message object)
            ns = msg.stamp_ns
            x = joint_state_to_state(msg)
        except ValueError as exc:
            self.bad_states += 1
            self.get_logger().warning(f"ignoring state: {exc}", throttle_duration_sec=1.0)
            return
        if not self.reads_road:
            self._command(ns, x)
            return
        k = ns // self.period_ns
        self.road.forget_before(k)
        self.pending = (ns, x)  # (a newer state replaces one still waiting: realtime answers the newest)
        self._answer_pending()

    def _command(self, ns: int, x: np.ndarray, road: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        controller = self.controller
        if self.reads_road and self.periods_ahead > 0:
            cmd = controller.command(x, road_ahead=road)  # None: the law's no-preview form
            if road is None:
                self.no_preview_answers += 1
                if not self.road_lost:
                    self.road_lost = True
                    short = self.road_sends is not None and self.road_sends < self.periods_ahead
                    self._road_status(ns, 1, "road ahead lost: no-preview form", {
                        "why": "the road sends less than the law reads ahead" if short else
                        "the road ahead of this state has not arrived"})
            else:
                self.preview_seen = True
                if self.road_lost:
                    self.road_lost = False
                    self._road_status(ns, 0, "road ahead back: preview form", {})
        else:
            cmd = controller.command(x)  # the period stepper's command half (susp_ros.engine.stepper)
        _, _, sd_l, sd_r = strut_kinematics(x, controller.c)
        self.pub.publish(cdr.orifice(ns, cmd.areas_m2, (sd_l, sd_r), cmd.u))
        self.answered += 1
        if cmd.fallback:
            self.diag_pub.publish(
                cv.diagnostic_msg(
                    ns,
                    "susp_ros: controller",
                    1,
                    "non-finite state: passive command sent",
                    {"nonfinite_states": controller.nonfinite_states, "t": f"{ns / 1e9:.3f}"},
                )
            )


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
