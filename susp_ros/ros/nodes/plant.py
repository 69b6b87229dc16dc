"""Plant node: integrates the half-vehicle model and publishes its state and outputs.

Lock-step mode (default, sim time): for each period t_k the plant publishes /clock
and the state group (joint_states, body odom, accumulator pressures), waits for the
orifice command stamped t_k and the road sample for t_k+1, publishes the applied
group (body accel, struts, applied orifice) for t_k, steps, and repeats. Each period
follows the period stepper's rules (:mod:`susp_ros.engine.stepper`) like the offline
engine, so a lock-step run equals the offline one.

Realtime mode: a tick on the wall clock at the control rate (``clock``: an executor timer, or
:class:`~susp_ros.ros.runtime.spin.SpinClock`, a process loop that never sleeps), started once the controller has
answered x_0 and the road has sent the first period's samples; each tick applies the newest
command (in time when it answers the previous state), never waits, and counts late
commands and missed ticks. A controller without a usable command for ``command_timeout``
and a road held for the supervisor's ``road_timeout`` are reported lost (WARN) until they
speak again.

Fail-safe (both modes): bad commands (NaN, inf, out of range, wrong length, stamped
in the future or too old) are clamped or ignored and counted; without a valid command
for ``command_timeout`` of sim time the plant falls back to the nominal passive area;
without road samples it holds the last road height. All of it is reported on
/diagnostics, and ``/orifice/applied`` marks the periods run on the passive fallback.
Commands are applied only from the run's own controller (``controller_node``; "" = the node that
first answers x_0): the plant reads the command topic with each message's publisher gid and
checks it against the graph (:mod:`susp_ros.ros.runtime.command_source`); any other publisher's
commands are not applied, counted, and the publisher is named on /diagnostics (WARN, "foreign
publisher ... on /suspension/orifice/command") and in "run complete" (``foreign_publishers``).
A step that is not finite is redone passive; if the redo is not finite either, the state
is held at its last finite value, the plant reports an ERROR on /diagnostics (at once and
in "run complete") and exits with status 2 at the end of the run.
"""

from __future__ import annotations

import time

import numpy as np

from susp_ros.engine.stepper import HELD, STEPPED, DivergedError, PeriodStepper, measured, warm_up
from susp_ros.errors import InputError
from susp_ros.model.layout import N_COLUMNS
from susp_ros.model.plant import Plant
from susp_ros.model.rules import Rule
from susp_ros.model.supervisor import Event, Supervisor, SupervisorLimits
from susp_ros.ros.runtime import cdr
from susp_ros.ros.runtime import convert as cv
from susp_ros.ros.runtime.command_source import (
    ACCEPTED,
    FOREIGN,
    UNKNOWN,
    CommandSource,
    check_node_name,
    header_stamp_ns,
    node_fqn,
    state_subscribers_missing,
)
from susp_ros.ros.runtime.gid_take import GidReader
from susp_ros.ros.runtime.node import (
    CPU_AFFINITY,
    RT_PRIORITY,
    RUN_ID,
    SHUTDOWN_ACK_WAIT_S,
    ConfigReporter,
    SuspNode,
    min_subscribers,
    startup_timeout,
    subscribers_missing,
    wait_acked,
)
from susp_ros.ros.runtime.node_main import run_node
from susp_ros.ros.runtime.parameters import NodeParam
from susp_ros.ros.runtime.spin import SpinClock
from susp_ros.ros.runtime.topics import publisher, subscription
from susp_ros.ros.runtime.views import PlantViews, row_frame
from susp_ros.wire import topics as tp
from susp_ros.wire.conventions import CLOCKS, FOREIGN_KEY, FOREIGN_PUBLISHER, MODES
from susp_ros.wire.decode import orifice_from_msg
from susp_ros.wire.markers import MAX_MOTION_SCALE, display_every, vehicle_shapes

ERROR = 2  # DiagnosticStatus.ERROR
#: Wall time [s] between two offers of x_0 (joint_states and /clock of t=0) until the controller has
#: answered it and the road has sent period 0's samples. A subscriber that matched the plant's
#: publisher a moment before x_0 went out can still miss it (a volatile reader drops what was sent
#: before it had matched the writer on its side); the re-offer makes any start order work.
REOFFER_S = 0.5


NODE_PARAMS = (
    NodeParam("mode", "lockstep", "lockstep: sim time, each period waits for its command and road sample; "
              "realtime: a wall-clock timer at sim.control_rate that never waits", rule=Rule.one_of(MODES)),
    NodeParam("clock", "timer", "realtime: how the plant waits for its next period. timer: an executor timer "
              "(it sleeps; with keep_awake its CPU does not, so it wakes on time); spin: the process's loop never "
              "sleeps and fires the period on time (one CPU at 100 % while the run lasts)", rule=Rule.one_of(CLOCKS)),
    NodeParam("duration", 0.0, "run length [s] of sim time; 0 = road.duration", rule=Rule.between(0.0, 1e7)),
    min_subscribers(0, "subscriptions besides controller and road that every plant topic waits for before t_0 "
                    "(1 with a recorder)"),
    startup_timeout("the graph (controller, road, subscribers)"),
    NodeParam("telemetry_rate", 0.0, "realtime: rate [Hz] of /clock and the per-quantity views (body odom, "
              "accumulator pressures, body accel, struts, applied orifice); joint_states goes out every period. "
              "0 = every period. Lock-step always sends everything every period (its bag equals the offline run)",
              rule=Rule.between(0.0, 1e6)),
    NodeParam("lockstep_wait", 5.0, "lock-step: wall time [s] without a command or road sample before its "
              "source counts as lost (fail-safe)", rule=Rule.between(0.001, 3600.0), read_only=False),
    NodeParam("command_timeout", 0.02, "sim time [s] the last valid command is held before the passive "
              "fallback", rule=Rule.between(0.0, 10.0), read_only=False),
    NodeParam("max_command_age", 0.005, "a command answering a state older than this [s of sim time] is "
              "rejected as stale", rule=Rule.between(0.0, 10.0), read_only=False),
    NodeParam("display_rate", 50.0, f"rate [Hz] of sim time of the picture of the vehicle on {tp.MARKERS.name} "
              "(RViz, Foxglove); 0 = no picture", rule=Rule.between(0.0, 1e4)),
    NodeParam("marker_motion_scale", 1.0, f"factor N every displacement (heave, roll, wheels, road) is drawn at on "
              f"{tp.MARKERS.name}, so that millimetres show; 1 = true scale (the state itself stays unscaled)",
              rule=Rule.between(1.0, MAX_MOTION_SCALE), read_only=False),
    NodeParam("keep_awake", True, "realtime on the timer clock: keep the plant's CPU (its cpu parameter) from "
              "sleeping while the run lasts, with a process at the lowest priority (SCHED_IDLE) that runs only when "
              "nothing else wants the CPU: the wake-ups of the plant and of a controller on the same CPU are then "
              "not delayed by a CPU coming back from sleep. That CPU shows 100 % busy; nothing loses time to it"),
    NodeParam("controller_node", "", "the node whose orifice commands the plant applies, by its fully qualified "
              "name (/controller: the package's; python -m susp_ros.run sets it, --controller-node for an external "
              "one); '' = the first node to answer x_0. Any other publisher of the command topic is foreign: its "
              "commands are not applied, it is counted and named on /diagnostics"),
    CPU_AFFINITY,
    RT_PRIORITY,
    RUN_ID,
)
#: Wall time [s] between two looks at the graph's publishers of the command topic while a command
#: waits for its publisher to be listed, and between two looks for foreign publishers anyway.
GRAPH_LOOK_S = 0.005
GRAPH_EVERY_S = 0.5
MAX_HELD = 100  # commands held for their publisher to be listed (the newest; as the subscription's depth)
#: Wall time [s] a controller restarted into the graph (a publisher of the run's controller that was
#: not there when the plant lost it) may stay unheard before the plant says so.
UNHEARD_AFTER_S = 5.0


def _untaken(_data) -> None:
    """The command subscription's callback: never called (:class:`~susp_ros.ros.runtime.gid_take.GidReader`
    takes its messages)."""


class PlantNode(SuspNode):
    """Adapter: messages in -> :class:`~susp_ros.model.supervisor.Supervisor` -> period step -> messages out."""

    MODEL_GROUPS = ("vehicle", "strut", "gas", "valve", "road", "sim")  # all read-only: the plant is what it is
    NODE_PARAMS = NODE_PARAMS

    def __init__(self) -> None:
        super().__init__("plant")
        p, values = self.params, self.values
        self.mode, self.min_subscribers = values["mode"], values["min_subscribers"]
        self.spins = self.mode == "realtime" and values["clock"] == "spin"  # (its process's loop spins then)
        self.keep_awake = values["keep_awake"] and not self.spins  # (a spinning loop keeps its CPU awake itself)
        self.realtime = None  # what real-time practice it got (a realtime run, once its clock starts)
        self.startup_timeout_s = values["startup_timeout"]
        try:
            self.source = CommandSource(check_node_name(values["controller_node"], "controller_node"))
        except ValueError as exc:
            raise InputError(str(exc)) from None
        self.held: list[tuple[bytes, bytes]] = []  # commands whose publisher the graph does not list yet
        self.named = 0  # foreign publishers named so far
        rate = values["telemetry_rate"] if self.mode == "realtime" else 0.0
        self.plant = Plant(p)
        self.period_ns = int(round(1e9 / p.sim.control_rate))
        duration = values["duration"] or p.road.duration
        self.n_steps = int(round(duration * 1e9 / self.period_ns))
        self.sup = Supervisor(SupervisorLimits(
            period_ns=self.period_ns, n_steps=self.n_steps, area_min_m2=p.valve.orifice_area_min,
            area_max_m2=p.valve.orifice_area_max, area_nominal_m2=p.valve.nominal_orifice_area,
            static_tire_load_n=p.static_tire_load_n, tire_stiffness_n_per_m=p.vehicle.tire_stiffness,
            realtime=self.mode == "realtime"))
        self.apply_params(values)
        self.views = PlantViews(self.plant.c, self.period_ns, self.n_steps, p.vehicle.half_track,
                                p.valve.nominal_orifice_area,
                                max(1, int(round(p.sim.control_rate / rate))) if rate > 0 else 1)
        self.display_every = display_every(p.sim.control_rate, values["display_rate"])  # 0: no picture
        self.k = 0
        self.stepper = PeriodStepper(self.plant)
        self.s = self.stepper.initial(self.plant.initial_state())  # the plant state carried from period to period
        self.row = np.zeros(N_COLUMNS)
        warm_up(self.plant, measured(self.s))
        self.published = dict.fromkeys((t.name for t in tp.PLANT_TOPICS), 0)
        self.received = dict.fromkeys((tp.ORIFICE_COMMAND.name, tp.ROAD.name), 0)
        self.started = self.done = False
        self.run_started: float | None = None
        self.lost_timer = self.tick_timer = None
        self.pubs = {t.name: publisher(self, t) for t in tp.PLANT_TOPICS}
        self.diag_pub = publisher(self, tp.DIAGNOSTICS)
        self.commands = GidReader(self, subscription(self, tp.ORIFICE_COMMAND, _untaken, latest=100, raw=True),
                                  self._on_command_from)
        self.graph_at = 0.0
        self.lost_gids: set[bytes] | None = None  # the controller's publishers when it was lost
        self.unheard_since: float | None = None  # when a new one was first listed, while still lost
        self.unheard_said = False
        self.create_timer(GRAPH_LOOK_S, self._look_at_graph)
        subscription(self, tp.ROAD, self._on_road, latest=200, raw=True)
        self.config = ConfigReporter(self, makes_run_id=True)  # the run id, when none was given
        self.config.report({
            "mode": self.mode, "duration": f"{duration:g}", "steps": self.n_steps,
            "control_rate": f"{p.sim.control_rate:g}", "substeps": p.sim.substeps, "topology": p.gas.topology,
            "initial_condition": p.sim.initial_condition,
            **({"clock": values["clock"]} if self.mode == "realtime" else {})})
        self.wait = self.graph_wait(self._graph_missing)
        self.gate_timer = self.create_timer(0.01, self._gate)
        self.log_at_start(
            f"plant ready: {self.mode}, {duration:g} s ({self.n_steps} steps of {self.period_ns / 1e6:g} ms); "
            "waiting for controller, road and subscribers"
        )

    def apply_params(self, values: dict) -> None:
        """The parameters that may change while the plant runs; used from the next period on."""
        if "lockstep_wait" in values:
            self.wait_bound_s = values["lockstep_wait"]
        if "command_timeout" in values:
            self.sup.limits.command_timeout_s = values["command_timeout"]
        if "max_command_age" in values:
            self.sup.limits.max_command_age_s = values["max_command_age"]
        if "marker_motion_scale" in values:
            self.marker_motion_scale = values["marker_motion_scale"]

    # -- graph ---------------------------------------------------------------------------------

    def _graph_missing(self) -> list[str]:
        """What the plant still waits for before t_0 (empty: ready)."""
        extra = self.min_subscribers
        missing = []
        self._update_source()
        for topic in tp.PLANT_TOPICS:
            if topic is tp.JOINT_STATES and self.source.controller:  # by node: a stray subscriber counts for none
                missing += self._state_subscribers_missing(extra)
                continue
            need = extra + (1 if topic in (tp.JOINT_STATES, tp.CLOCK) else 0)  # + the controller / the road
            missing += subscribers_missing(self.pubs[topic.name], need, topic.name)
        missing += subscribers_missing(self.diag_pub, extra, tp.DIAGNOSTICS.name)
        missing += subscribers_missing(self.config.pub, extra, tp.CONFIG.name)
        if not self.source.controller_present():  # (a foreign publisher is no controller: never waited for)
            who = self.source.controller or "a controller"
            missing.append(f"{who} publishing {tp.ORIFICE_COMMAND.name}")
        if self.count_publishers(tp.ROAD.name) < 1:
            missing.append(f"a road publishing {tp.ROAD.name}")
        return missing

    def _state_subscribers_missing(self, extra: int) -> list[str]:
        def nodes(topic: tp.Topic) -> list[str]:
            return [node_fqn(i.node_namespace, i.node_name) for i in self.get_subscriptions_info_by_topic(topic.name)]

        return state_subscribers_missing(tp.JOINT_STATES.name, nodes(tp.JOINT_STATES), set(nodes(tp.DIAGNOSTICS)),
                                         self.pubs[tp.JOINT_STATES.name].get_subscription_count(),
                                         self.source.controller, extra)

    def _gate(self) -> None:
        if self.started or not self.wait.check():  # logs what is missing; gives up after startup_timeout
            return
        self.started = True
        self.gate_timer.cancel()
        self._publish_state()
        self.offers = 1
        self.reoffer_timer = self.create_timer(REOFFER_S, self._reoffer)
        if self.mode == "lockstep":
            self.realtime_setup(realtime=False)
            self.get_logger().info("waiting for the controller's answer to t=0 and the road's first samples")
            self._start_run()
            self.create_timer(0.005, self._watchdog)
        else:
            # The clock starts once the controller has answered x_0 and the road has sent t_0 and
            # t_1 (the inputs of lock-step's first period): a controller still starting up (its
            # publisher matched, its law not yet answering) would otherwise cost the run's first
            # periods on the passive fallback.
            self.get_logger().info("waiting for the controller's answer to t=0 and the road's first samples")
            self.first_wait = self.graph_wait(self._first_inputs_missing)
            self.first_timer = self.create_timer(0.001, self._start_clock)

    def _reoffer(self) -> None:
        """Send x_0 again (joint_states and /clock of t=0, not counted: the recorder keeps one) until
        period 0's inputs are there; says so in a log line at the first re-offer and every 2 s."""
        missing = self._first_inputs_missing()
        if self.k > 0 or self.tick_timer is not None or not missing or self.done:
            self.reoffer_timer.cancel()
            return
        for topic, data in self.views.state_group(0, measured(self.s)):
            if topic in (tp.JOINT_STATES, tp.CLOCK):
                try:
                    self.pubs[topic.name].publish(data)
                except Exception:  # noqa: BLE001 - rclpy's RCLError: the next offer tries again
                    self.sup.counts["publish_failures"] += 1
        self.offers += 1
        if self.offers % 4 == 2:
            self.get_logger().info(f"re-offering x_0 (t=0, offer {self.offers}): still waiting for "
                                   + "; ".join(missing))

    def _first_inputs_missing(self) -> list[str]:
        """Realtime, before the clock starts: what of period 0's inputs has not arrived."""
        command, road = self.sup.inputs_ready(0)
        return ([] if command else ["the controller's command for t=0"]) + ([] if road else [
            "the road's samples for t=0 and the first period"])

    def _start_clock(self) -> None:
        if self.tick_timer is not None or not self.first_wait.check():
            return
        self.first_timer.cancel()
        # the graph is matched: its DDS threads exist
        self.realtime = self.realtime_setup(realtime=True, spinning=self.spins, keep_awake=self.keep_awake)
        self.sup.latencies_s.clear()  # the answer to x_0 came while the controller started: not a run latency
        self._start_run()
        period_s = self.period_ns / 1e9
        self.tick_timer = SpinClock(period_s, self._tick) if self.spins else self.create_timer(period_s, self._tick)

    def _start_run(self) -> None:
        self.run_started = time.monotonic()
        self.get_logger().info(f"starting: {self.mode}, {self.n_steps} steps of {self.period_ns / 1e6:g} ms")

    # -- inputs --------------------------------------------------------------------------------

    def _update_source(self) -> None:
        self.graph_at = time.monotonic()
        self.source.update((node_fqn(i.node_namespace, i.node_name), bytes(i.endpoint_gid))
                           for i in self.get_publishers_info_by_topic(tp.ORIFICE_COMMAND.name))

    def _on_command_from(self, data: bytes, gid: bytes) -> None:
        """A command and its publisher's gid: applied if it is the run's controller's (only those are
        counted as received: what the recorder must have of the run)."""
        verdict = self.source.verdict(gid, header_stamp_ns(data) if not self.source.controller else -1)
        if verdict == UNKNOWN:  # a publisher the graph does not list yet: look again, then decide
            self._update_source()
            verdict = self.source.verdict(gid, header_stamp_ns(data) if not self.source.controller else -1)
            if verdict == UNKNOWN:
                self.held.append((data, gid))
                del self.held[:-MAX_HELD]
                return
        if verdict == ACCEPTED:
            self._on_command(data)
        elif verdict == FOREIGN and len(self.source.announced) > self.named:
            self._name_foreign()

    def _look_at_graph(self) -> None:
        """The held commands once the graph lists their publishers; the graph's publishers of the
        command topic looked at about every GRAPH_EVERY_S (a foreign one is named before it speaks)."""
        now = time.monotonic()
        if not self.held and now - self.graph_at < GRAPH_EVERY_S:
            return
        self._update_source()
        self._look_for_unheard(now)
        self.source.announce_listed()  # (before the held commands: one of them may end the run, and
        if len(self.source.announced) > self.named:  # nothing is said after "run complete")
            self._name_foreign()
        held, self.held = self.held, []
        for data, gid in held:
            verdict = self.source.verdict(gid, header_stamp_ns(data) if not self.source.controller else -1)
            if verdict == UNKNOWN:
                self.held.append((data, gid))
            elif verdict == ACCEPTED:
                self._on_command(data)

    def _look_for_unheard(self, now: float) -> None:
        """Said once per loss: the run's controller is back on the graph (a publisher of it that was
        not listed when it was lost) and for UNHEARD_AFTER_S none of its commands has arrived. The
        plant stays on its passive fallback; over Fast DDS shared memory a process started into a graph
        where a node was SIGKILLed can stay unheard (docs/ros.md, "What happens when...")."""
        if not self.sup.controller_lost or self.done:
            self.lost_gids = self.unheard_since = None
            self.unheard_said = False
            return
        gids = {gid for gid, node in self.source.graph.items() if node == self.source.controller}
        if self.lost_gids is None:
            self.lost_gids = gids
        if not gids - self.lost_gids or self.unheard_said:
            return
        if self.unheard_since is None:
            self.unheard_since = now
        elif now - self.unheard_since >= UNHEARD_AFTER_S:
            self.unheard_said = True
            message = "controller restarted but not heard"
            self.get_logger().warning(
                f"plant: {self.source.controller} is on the graph again, but none of its commands has arrived in "
                f"{UNHEARD_AFTER_S:g} s: still on the passive fallback. After a node was killed, Fast DDS shared "
                "memory can leave a restarted one unheard: restart the graph, or the node on UDP only (docs/ros.md)")
            self._diagnose(1, message, {"controller": self.source.controller})

    def _name_foreign(self) -> None:
        if self.done:  # the run's last diagnostic is its "run complete" (which names them all)
            return
        for node in self.source.new_foreign(self.named):
            message = f"foreign publisher {node} on {tp.ORIFICE_COMMAND.name}: its commands are not applied"
            self.get_logger().warning(f"plant: {message}")
            self._diagnose(1, message, {FOREIGN_PUBLISHER: node})
        self.named = len(self.source.announced)

    def _on_command(self, data: bytes) -> None:
        self.received[tp.ORIFICE_COMMAND.name] += 1
        try:
            msg = cdr.read_joint_state(data)  # (raw: a third of the cost of a message object)
            stamp, areas = msg.stamp_ns, orifice_from_msg(msg)[0]
        except ValueError:  # not a JointState, or not an orifice command: counted as malformed
            stamp, areas = -1, None
        self._report(self.sup.offer_command(stamp, areas, self.k, time.monotonic()))
        if self.mode == "lockstep":
            self._advance()

    def _on_road(self, data: bytes) -> None:
        self.received[tp.ROAD.name] += 1
        events = []
        try:
            samples = cdr.read_road(data)
        except ValueError as exc:  # not a preview of [left, right] pairs: counted
            samples = []
            events += self.sup.road_malformed(str(exc))
        for ns, heights in samples:
            events += self.sup.offer_road(ns, heights)
        self._report(events)
        if self.mode == "lockstep":
            self._advance()

    def _report(self, events: list[Event]) -> None:
        for e in events:
            if e.level:  # (rclpy refuses one call site logging at two severities)
                self.get_logger().warning(e.log)
            else:
                self.get_logger().info(e.log)
            self._diagnose(e.level, e.message)
        if events:
            self._set_lost_timer()

    # -- lock-step: step while the period's inputs are there (or their source is lost) --------

    def _advance(self) -> None:
        """A step taken for a lost source ends the loop, so that the executor keeps taking messages
        (a restarted controller, a late road sample); the lost-mode timer calls back at once."""
        while self.started and not self.done and self.k <= self.n_steps and self.sup.can_step(self.k):
            complete = all(self.sup.inputs_ready(self.k))
            self._step()
            if not complete:
                return

    def _set_lost_timer(self) -> None:
        if self.mode != "lockstep":  # realtime steps on its clock, lost source or not
            return
        if self.sup.lost() and self.lost_timer is None:
            self.lost_timer = self.create_timer(0.001, self._advance)  # about the graph's own rate
        elif not self.sup.lost() and self.lost_timer is not None:
            self.destroy_timer(self.lost_timer)
            self.lost_timer = None

    def _watchdog(self) -> None:
        if self.started:
            self._report(self.sup.watchdog(self.k, time.monotonic(), self.wait_bound_s, self.startup_timeout_s or 3600))
            self._advance()

    # -- realtime: a wall-clock timer, never waits ----------------------------------------------

    def _tick(self) -> None:
        if self.done:
            return
        self.sup.tick(self.k, time.monotonic())
        self._step()

    # -- one period ----------------------------------------------------------------------------

    def _step(self) -> None:
        """Period k by the period stepper's rules (:mod:`susp_ros.engine.stepper`), on the command
        and road the supervisor decides for it."""
        k = self.k
        areas, source = self.sup.command_for(k)
        road_start, road_end = self.sup.road_for(k)
        if self.mode == "realtime":
            self._report(self.sup.realtime_watch(k, source))
        last = k == self.n_steps
        s_next, outcome = self.stepper.advance(
            k, k * self.period_ns / 1e9, self.s, areas, source == "fallback", road_start, road_end, last, self.row
        )
        if last:  # the last row: outputs, no step
            self._publish_applied(k)
            self._finish()
            return
        self._report(self.sup.stepped(k, measured(s_next), road_end, outcome == STEPPED))
        if outcome == HELD and self.stepper.held_periods == 1:
            message = f"plant: {self.stepper.error()}; the run will end in an error"
            self.get_logger().error(message)
            self._diagnose(ERROR, "non-finite state: held at the last finite state", {"error": message})
        self.s = s_next
        self.k += 1
        if self.k % int(round(1e9 / self.period_ns)) == 0:  # once per second of sim time
            level = ERROR if self.stepper.held_periods else int(self.sup.lost())
            self._diagnose(level, "running", {"published": sum(self.published.values())})
            self.get_logger().info(f"progress t={self.k * self.period_ns / 1e9:.3f} s")
        self._publish_state()  # first, so that controller and road work while the rest goes out
        self._publish_applied(k)

    # -- publishing -----------------------------------------------------------------------------

    def _publish(self, topic: tp.Topic, msg) -> None:
        try:
            self.pubs[topic.name].publish(msg)
        except Exception as exc:  # noqa: BLE001 - rclpy's RCLError: never let a send stop the plant
            self.sup.counts["publish_failures"] += 1
            self.get_logger().error(f"publish on {topic.name} failed: {exc}", throttle_duration_sec=1.0)
            return
        self.published[topic.name] += 1

    def _publish_state(self) -> None:
        """The state group of t_k: what the controller acts on, and its views (pre-serialized)."""
        self.sup.state_published(self.k, time.monotonic())
        for topic, data in self.views.state_group(self.k, measured(self.s)):
            self._publish(topic, data)

    def _publish_applied(self, k: int) -> None:
        """The applied group of t_k from the period row: accelerations, struts, orifice."""
        for topic, data in self.views.applied_group(k, self.row):
            self._publish(topic, data)
        if self.display_every and k % self.display_every == 0:
            v = self.params.valve
            shapes = vehicle_shapes(row_frame(self.row), self.params.vehicle.half_track, v.orifice_area_min,
                                    v.orifice_area_max, self.marker_motion_scale)
            self._publish(tp.MARKERS, cdr.markers(k * self.period_ns, shapes))

    def _diagnose(self, level: int, message: str, extra: dict | None = None) -> None:
        values = {"t": f"{self.k * self.period_ns / 1e9:.3f}", "mode": self.mode, **self.sup.counts}
        values.update(controller_lost=self.sup.controller_lost, road_lost=self.sup.road_lost,
                      held_periods=self.stepper.held_periods, foreign_commands=self.source.foreign_count(),
                      **(extra or {}))
        self.diag_pub.publish(cv.diagnostic_msg(self.k * self.period_ns, "susp_ros: plant", level, message, values))

    def _stop_keeper(self) -> None:
        keeper = getattr(self.realtime, "keeper", None)
        if keeper is not None:
            keeper.stop()

    def close(self) -> None:
        """Let reliable subscribers acknowledge what was published before the process exits."""
        self._stop_keeper()
        if not wait_acked((*self.pubs.values(), self.diag_pub, self.config.pub), SHUTDOWN_ACK_WAIT_S):
            self.get_logger().warning(f"some subscribers did not acknowledge every message within "
                                      f"{SHUTDOWN_ACK_WAIT_S:g} s")

    def _finish(self) -> None:
        # what a recorder must have before it closes the bag: everything the plant sent and took in
        counts = {f"published {name}": n for name, n in self.published.items()}
        counts.update({f"received {name}": n for name, n in self.received.items()})
        counts.update(wall_s=f"{time.monotonic() - (self.run_started or time.monotonic()):.6f}",
                      steps=str(self.n_steps + 1), **self.sup.latency_stats_ms())
        if self.mode == "realtime":
            counts["in_time_fraction"] = f"{self.sup.in_time_fraction():.6f}"
        level = 1 if self.sup.counts["fallback_periods"] or self.sup.counts["road_held_periods"] else 0
        if self.source.announced:  # (the recorder names them in the bag's label)
            counts[FOREIGN_KEY] = self.source.foreign_text()
            level = max(level, 1)
        if self.source.controller:
            counts["controller_node"] = self.source.controller
        error = self.stepper.error()
        if error is not None:
            counts["error"] = f"plant: {error}"
            level = ERROR
        self._diagnose(level, "run complete", counts)
        self.get_logger().info(f"run complete: {self.n_steps + 1} periods; {self._events()}")
        self.done = True
        if self.spins and self.tick_timer is not None:
            self.tick_timer.cancel()
        self._stop_keeper()
        if error is None:
            self.finish()
        else:  # one line on stderr and exit status 2 (node_main.run_nodes)
            self.fail(DivergedError(f"plant: {error}; the run's data from there on is not the model's"))

    def _events(self) -> str:
        """The supervisor's counts that are not 0, as words: ``events: 3 late commands`` (or none)."""
        counts = [f"{n} {name.replace('_', ' ')}" for name, n in self.sup.counts.items() if n]
        return "events: " + (", ".join(counts) if counts else "none")

    def summary(self) -> str:
        ran = "no period run" if self.run_started is None else (
            f"{self.k + (1 if self.done else 0)} of {self.n_steps + 1} periods "
            f"({self.k * self.period_ns / 1e9:.3f} s of sim time, {self.mode})")
        held = f", {self.stepper.held_periods} periods held (not finite)" if self.stepper.held_periods else ""
        return f"plant: {ran}{held}; {self._events()}"


def main(args: list[str] | None = None) -> int:
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
