"""Plant node: integrates the half-vehicle model and publishes its state and outputs.

Lock-step mode (default, sim time): for each period t_k the plant publishes /clock
and the state group (joint_states, body odom, accumulator pressures), waits for the
orifice command stamped t_k and the road sample for t_k+1, publishes the applied
group (body accel, struts, applied orifice) for t_k, steps, and repeats. The order
and the arithmetic are those of :func:`susp_ros.engine.simulate.simulate`, so a
lock-step run equals the offline one.

Realtime mode: a wall-clock timer at the control rate; each tick applies the newest
command (in time when it answers the previous state), never waits, and counts late
commands and missed ticks.

Fail-safe (both modes): bad commands (NaN, inf, out of range, wrong length, stamped
in the future or too old) are clamped or ignored and counted; without a valid command
for ``command_timeout`` of sim time the plant falls back to the nominal passive area;
without road samples it holds the last road height. All of it is reported on
/diagnostics.
"""

from __future__ import annotations

import math
import time

import numpy as np
from rclpy.node import Node

from ..control.base import Command, PassiveController
from ..core.plant import Plant, static_forces, strut_kinematics
from . import convert as cv
from . import topics as tp
from .node_main import ConfigReporter, GraphWait, RunFinished, run_node, subscribers_missing, wait_acked
from .parameters import NodeParam, declare_model_parameters, declare_node_parameters, install_validation

MODES = ("lockstep", "realtime")


NODE_PARAMS = (
    NodeParam("mode", "lockstep", "lockstep: sim time, each period waits for its command and road sample; "
              "realtime: a wall-clock timer at sim.control_rate that never waits", choices=MODES),
    NodeParam("duration", 0.0, "run length [s] of sim time; 0 = road.duration", float_range=(0.0, 1e7)),
    NodeParam("min_subscribers", 0, "subscriptions besides controller and road that every plant topic waits "
              "for before t_0 (1 with a recorder)", int_range=(0, 64)),
    NodeParam("startup_timeout", 60.0, "wall time [s] to wait for the graph (controller, road, subscribers) "
              "before giving up with an error; 0 = wait forever", float_range=(0.0, 86400.0)),
    NodeParam("lockstep_wait", 5.0, "lock-step: wall time [s] without a command or road sample before its "
              "source counts as lost (fail-safe)", float_range=(0.001, 3600.0), read_only=False),
    NodeParam("command_timeout", 0.02, "sim time [s] the last valid command is held before the passive "
              "fallback", float_range=(0.0, 10.0), read_only=False),
    NodeParam("max_command_age", 0.005, "a command answering a state older than this [s of sim time] is "
              "rejected as stale", float_range=(0.0, 10.0), read_only=False),
)  # fmt: skip


class PlantNode(Node):
    def __init__(self) -> None:
        super().__init__("plant")
        self.params = declare_model_parameters(self)  # all read-only: the plant is what it is
        values = declare_node_parameters(self, NODE_PARAMS)
        self.mode = values["mode"]
        self.duration_s = values["duration"]
        self.min_subscribers = values["min_subscribers"]
        self.startup_timeout_s = values["startup_timeout"]
        self._apply_node_params(values)
        install_validation(self, node_specs=NODE_PARAMS, on_node_change=self._apply_node_params)
        self.plant = Plant(self.params)
        self.passive = PassiveController(self.params, self.plant)
        self.period_ns = int(round(1e9 / self.params.sim.control_rate))
        duration = self.duration_s or self.params.road.duration
        self.n_steps = int(round(duration * 1e9 / self.period_ns))
        self.k = 0
        self.x = self.plant.initial_state()
        self.commands: dict[int, Command] = {}  # stamp -> validated command
        self.road: dict[int, tuple[float, float]] = {}  # stamp -> heights
        self.last_command: Command | None = None
        self.last_command_ns = 0
        self.last_road = (0.0, 0.0)
        self.counts = dict.fromkeys(
            (
                "nan_commands",
                "clamped_commands",
                "bad_length_commands",
                "future_commands",
                "stale_commands",
                "late_commands",
                "fallback_periods",
                "road_held_periods",
                "missed_ticks",
                "nonfinite_states",
                "wheel_lift_offs",
                "publish_failures",
            ),
            0,
        )
        self.published = dict.fromkeys((t.name for t in tp.PLANT_TOPICS), 0)
        self.received = dict.fromkeys((tp.ORIFICE_COMMAND.name, tp.ROAD.name), 0)
        self.controller_lost = False
        self.road_lost = False
        self.airborne = (False, False)
        self.seen_command = False
        self.seen_road = False
        self.lost_timer = None
        self.state_sent_at: dict[int, float] = {}
        self.latencies_s: list[float] = []
        self.run_started: float | None = None
        self.started = False
        self.waiting_since = time.monotonic()
        self._make_endpoints()
        self.graph_wait = GraphWait(self, self._graph_missing, self.startup_timeout_s)
        self.config = ConfigReporter(self)
        self.config.report(
            {
                "mode": self.mode,
                "duration": f"{duration:g}",
                "steps": self.n_steps,
                "control_rate": f"{self.params.sim.control_rate:g}",
                "substeps": self.params.sim.substeps,
                "topology": self.params.gas.topology,
                "initial_condition": self.params.sim.initial_condition,
            }
        )
        self.gate_timer = self.create_timer(0.01, self._gate)
        self.watch_timer = None
        self.tick_timer = None
        self.last_tick = None
        self.get_logger().info(
            f"plant ready: {self.mode}, {duration:g} s ({self.n_steps} steps of {self.period_ns / 1e6:g} ms); "
            "waiting for controller, road and subscribers"
        )

    def _apply_node_params(self, values: dict) -> None:
        """The parameters that may change while the plant runs; used from the next period on."""
        if "lockstep_wait" in values:
            self.wait_bound_s = values["lockstep_wait"]
        if "command_timeout" in values:
            self.command_timeout_s = values["command_timeout"]
        if "max_command_age" in values:
            self.max_command_age_s = values["max_command_age"]

    # -- graph ---------------------------------------------------------------------------------

    def _make_endpoints(self) -> None:
        self.pubs = {t.name: tp.publisher(self, t) for t in tp.PLANT_TOPICS}
        self.diag_pub = tp.publisher(self, tp.DIAGNOSTICS)
        tp.subscription(self, tp.ORIFICE_COMMAND, self._on_command, latest=100)
        tp.subscription(self, tp.ROAD, self._on_road, latest=200)

    def _graph_missing(self) -> list[str]:
        """What the plant still waits for before t_0 (empty: ready)."""
        extra = self.min_subscribers
        missing = []
        for topic in tp.PLANT_TOPICS:
            need = extra + (1 if topic in (tp.JOINT_STATES, tp.CLOCK) else 0)  # + the controller / the road
            missing += subscribers_missing(self.pubs[topic.name], need, topic.name)
        missing += subscribers_missing(self.diag_pub, extra, tp.DIAGNOSTICS.name)
        missing += subscribers_missing(self.config.pub, extra, tp.CONFIG.name)
        if self.count_publishers(tp.ORIFICE_COMMAND.name) < 1:
            missing.append(f"a controller publishing {tp.ORIFICE_COMMAND.name}")
        if self.count_publishers(tp.ROAD.name) < 1:
            missing.append(f"a road publishing {tp.ROAD.name}")
        return missing

    def _gate(self) -> None:
        if self.started:
            return
        if not self.graph_wait.check():  # logs what is missing; gives up after startup_timeout
            return
        self.started = True
        self.run_started = time.monotonic()
        self.gate_timer.cancel()
        self.get_logger().info(
            f"starting: {self.mode}, {self.n_steps} steps of {self.period_ns / 1e6:g} ms, {self.params.gas.topology}"
        )
        if self.mode == "lockstep":
            self.watch_timer = self.create_timer(0.005, self._watchdog)
            self._publish_state()
        else:
            self._publish_state()
            self.tick_timer = self.create_timer(self.period_ns / 1e9, self._tick)

    # -- inputs --------------------------------------------------------------------------------

    def _on_command(self, msg) -> None:
        self.received[tp.ORIFICE_COMMAND.name] += 1
        stamp = cv.stamp_ns(msg)
        sent = self.state_sent_at.pop(stamp, None)
        if sent is not None:  # state published -> its command back: the loop latency
            self.latencies_s.append(time.monotonic() - sent)
        now = self.k * self.period_ns
        try:
            areas, _ = cv.orifice_from_msg(msg)
        except ValueError:
            self.counts["bad_length_commands"] += 1
            return
        if not all(math.isfinite(a) for a in areas):
            self.counts["nan_commands"] += 1
            return
        if stamp > now:
            self.counts["future_commands"] += 1
            return
        if now - stamp > self.max_command_age_s * 1e9 + self.period_ns:
            self.counts["stale_commands"] += 1
            if self.controller_lost:
                # It speaks again (a restart answering old states): wait for it from the next step
                # on, with the startup bound until it answers a current state.
                self.controller_lost = False
                self.seen_command = False
                self.get_logger().info("controller is back")
                self._diagnose(0, "controller is back")
                self._set_lost_timer()
            return
        lo, hi = self.params.valve.orifice_area_min, self.params.valve.orifice_area_max
        clamped = tuple(min(max(a, lo), hi) for a in areas)
        if clamped != areas:
            self.counts["clamped_commands"] += 1
        self.seen_command = True
        if self.controller_lost:
            self.controller_lost = False
            self.get_logger().info("controller is back")
            self._diagnose(0, "controller is back")
            self._set_lost_timer()
        self.commands[stamp] = Command(clamped, (0.0, 0.0))  # u is computed when the areas are applied
        if self.mode == "lockstep":
            self._advance()

    def _on_road(self, msg) -> None:
        self.received[tp.ROAD.name] += 1
        try:
            heights = cv.road_from_msg(msg)
        except ValueError:
            return
        if all(math.isfinite(h) for h in heights):
            self.road[cv.stamp_ns(msg)] = heights
            self.seen_road = True
            if self.road_lost:
                self.road_lost = False
                self.get_logger().info("road is back")
                self._diagnose(0, "road is back")
                self._set_lost_timer()
            if self.mode == "lockstep":
                self._advance()

    # -- lock-step ---------------------------------------------------------------------------

    def _advance(self) -> None:
        """Step while the inputs of the current period are there (or their source is declared lost).

        A step taken for a lost source ends the loop, so that the executor keeps taking messages
        (a restarted controller, a late road sample); the lost-mode timer calls back at once.
        """
        while self.started and self.k <= self.n_steps:
            now = self.k * self.period_ns
            cmd_ready = now in self.commands
            road_ready = now in self.road and (self.k == self.n_steps or now + self.period_ns in self.road)
            if not ((cmd_ready or self.controller_lost) and (road_ready or self.road_lost)):
                return
            self._step(now)
            if not (cmd_ready and road_ready):
                return

    def _set_lost_timer(self) -> None:
        lost = self.controller_lost or self.road_lost
        if lost and self.lost_timer is None:
            self.lost_timer = self.create_timer(0.001, self._advance)  # about the graph's own rate
        elif not lost and self.lost_timer is not None:
            self.lost_timer.cancel()
            self.destroy_timer(self.lost_timer)
            self.lost_timer = None

    def _watchdog(self) -> None:
        """Lock-step wait bound: a source that stays silent is declared lost (fail-safe)."""
        if not self.started or self.k > self.n_steps:
            return
        # Until each source has spoken once it may still be starting: allow the startup bound.
        bound = self.wait_bound_s if (self.seen_command and self.seen_road) else self.startup_timeout_s
        if time.monotonic() - self.waiting_since < bound:
            return
        now = self.k * self.period_ns
        if now not in self.commands and not self.controller_lost:
            self.controller_lost = True
            self.get_logger().warning(
                f"no orifice command for t={now / 1e9:.3f} s within {self.wait_bound_s} s: controller lost; "
                f"holding the last command for {self.command_timeout_s * 1e3:g} ms, then passive"
            )
            self._diagnose(1, "controller lost: fail-safe")
        nxt = now + self.period_ns
        if self.k < self.n_steps and nxt not in self.road and not self.road_lost:
            self.road_lost = True
            self.get_logger().warning("no road sample within the wait bound: road lost, holding the last height")
            self._diagnose(1, "road lost: holding the last road height")
        self._set_lost_timer()
        self._advance()

    # -- realtime -------------------------------------------------------------------------------

    def _tick(self) -> None:
        t = time.monotonic()
        if self.last_tick is not None and t - self.last_tick > 1.5 * self.period_ns / 1e9:
            self.counts["missed_ticks"] += int((t - self.last_tick) * 1e9 / self.period_ns) - 1
        self.last_tick = t
        now = self.k * self.period_ns
        if now not in self.commands:  # the answer to the state published one tick ago is missing
            self.counts["late_commands"] += 1
        self._step(now)

    # -- one period ----------------------------------------------------------------------------

    def _select_command(self, now: int) -> Command:
        cmd = self.commands.pop(now, None)
        if cmd is None and self.mode == "realtime":  # newest command answering an earlier state
            older = [s for s in self.commands if s < now]
            if older:
                newest = max(older)
                cmd = self.commands[newest]
                self.last_command_ns = newest
        elif cmd is not None:
            self.last_command_ns = now
        for stamp in [s for s in self.commands if s <= now]:
            del self.commands[stamp]
        if cmd is not None:
            self.last_command = cmd
            return Command(cmd.areas_m2, self.passive.u_of(self.x, cmd.areas_m2))
        if self.last_command is not None and now - self.last_command_ns <= self.command_timeout_s * 1e9:
            return Command(self.last_command.areas_m2, self.passive.u_of(self.x, self.last_command.areas_m2))
        self.counts["fallback_periods"] += 1
        return self.passive.command(self.x)

    def _road_pair(self, now: int) -> tuple[tuple[float, float], tuple[float, float]]:
        start = self.road.pop(now, None)
        if start is None:
            start = self.last_road
        end = self.road.get(now + self.period_ns)
        if end is None:
            end = start
            if self.k < self.n_steps:
                self.counts["road_held_periods"] += 1
        self.last_road = end
        for stamp in [s for s in self.road if s < now]:
            del self.road[stamp]
        return start, end

    def _step(self, now: int) -> None:
        cmd = self._select_command(now)
        road0, road1 = self._road_pair(now)
        applied = self._applied_messages(now, cmd, road0)  # of x_k, sent once x_k+1 is out
        if self.k == self.n_steps:
            self._publish_all(applied)
            self._finish()
        x = self.plant.step(self.x, cmd.areas_m2, road0, road1)
        if not np.all(np.isfinite(x)):  # never integrate NaN: hold the state, go passive
            self.counts["nonfinite_states"] += 1
            x = self.plant.step(self.x, self.passive.command(self.x).areas_m2, road0, road0)
        self.x = x
        self._check_lift_off(road1)
        self.k += 1
        if self.k % int(round(1e9 / self.period_ns)) == 0:  # once per second of sim time
            self._diagnose(
                0 if not (self.controller_lost or self.road_lost) else 1,
                "running",
                {"published": sum(self.published.values())},
            )
            self.get_logger().info(f"progress t={self.k * self.period_ns / 1e9:.3f} s")
        self._publish_state()  # first, so that controller and road work while the rest goes out
        self._publish_all(applied)

    def _check_lift_off(self, road: tuple[float, float]) -> None:
        """A tire whose total load (static + K_t (z_r - z_w)) turns negative has left the road: an event."""
        static = self.params.static_tire_load_n
        kt = self.params.vehicle.tire_stiffness
        off = tuple(static + kt * (road[i] - self.x[2 * i]) < 0.0 for i in (0, 1))
        for i, side in enumerate(("left", "right")):
            if off[i] and not self.airborne[i]:
                self.counts["wheel_lift_offs"] += 1
                t = (self.k + 1) * self.period_ns / 1e9  # the state just computed
                self.get_logger().warning(f"{side} wheel lifted off at t={t:.3f} s")
                self._diagnose(1, f"{side} wheel lift-off")
        self.airborne = off

    # -- publishing -----------------------------------------------------------------------------

    def _publish(self, topic: tp.Topic, msg) -> None:
        try:
            self.pubs[topic.name].publish(msg)
        except Exception as exc:  # noqa: BLE001 - rclpy's RCLError: never let a send stop the plant
            self.counts["publish_failures"] += 1
            self.get_logger().error(f"publish on {topic.name} failed: {exc}", throttle_duration_sec=1.0)
            return
        self.published[topic.name] += 1

    def _publish_state(self) -> None:
        ns = self.k * self.period_ns
        x = self.x
        self.waiting_since = time.monotonic()
        self.state_sent_at[ns] = self.waiting_since
        if len(self.state_sent_at) > 1000:  # unanswered states (controller lost) are forgotten
            for old in sorted(self.state_sent_at)[:500]:
                del self.state_sent_at[old]
        fs_l, fs_r = static_forces(x, self.plant.c)
        a = self.params.vehicle.half_track
        self._publish(tp.JOINT_STATES, cv.state_to_joint_state(ns, x, (-fs_l, -fs_r, fs_l + fs_r, a * (fs_l - fs_r))))
        self._publish(tp.CLOCK, cv.clock_msg(ns))
        self._publish(tp.BODY_ODOM, cv.odometry_msg(ns, x))
        out = self.plant.outputs(x, (self.params.valve.nominal_orifice_area,) * 2, self.last_road)
        self._publish(tp.ACCUMULATOR_LEFT, cv.pressure_msg(ns, out["p_l"], "left_accumulator"))
        self._publish(tp.ACCUMULATOR_RIGHT, cv.pressure_msg(ns, out["p_r"], "right_accumulator"))

    def _applied_messages(self, ns: int, cmd: Command, road: tuple[float, float]) -> list:
        """The applied group of t_k: body accelerations, struts and orifice under ``cmd`` at x_k."""
        out = self.plant.outputs(self.x, cmd.areas_m2, road)
        _, _, sd_l, sd_r = strut_kinematics(self.x, self.plant.c)
        return [
            (tp.BODY_ACCEL, cv.accel_msg(ns, out["ddz_b"], out["ddtheta"])),
            (tp.STRUTS, cv.struts_msg(ns, (out["s_l"], out["s_r"]), (sd_l, sd_r), (out["f_l"], out["f_r"]))),
            (tp.ORIFICE_APPLIED, cv.orifice_msg(ns, cmd.areas_m2, (sd_l, sd_r), cmd.u)),
        ]

    def _publish_all(self, messages: list) -> None:
        for topic, msg in messages:
            self._publish(topic, msg)

    def _diagnose(self, level: int, message: str, extra: dict | None = None) -> None:
        values = {"t": f"{self.k * self.period_ns / 1e9:.3f}", "mode": self.mode, **self.counts}
        values.update(controller_lost=self.controller_lost, road_lost=self.road_lost)
        values.update(extra or {})
        self.diag_pub.publish(cv.diagnostic_msg(self.k * self.period_ns, "susp_ros: plant", level, message, values))

    def close(self) -> None:
        """Let reliable subscribers acknowledge what was published before the process exits."""
        wait_acked((*self.pubs.values(), self.diag_pub), 2.0)

    def _timing(self) -> dict[str, str]:
        """Wall time of the run and the state -> command latency (median, p99, max) [ms]."""
        wall = time.monotonic() - (self.run_started or time.monotonic())
        out = {"wall_s": f"{wall:.6f}", "steps": str(self.n_steps + 1)}
        if self.latencies_s:
            lat = np.asarray(self.latencies_s) * 1e3
            out.update(
                latency_p50_ms=f"{np.percentile(lat, 50):.4f}",
                latency_p99_ms=f"{np.percentile(lat, 99):.4f}",
                latency_max_ms=f"{lat.max():.4f}",
                latency_samples=str(lat.size),
            )
        if self.mode == "realtime":
            out["in_time_fraction"] = f"{1.0 - self.counts['late_commands'] / (self.n_steps + 1):.6f}"
        return out

    def _finish(self) -> None:
        # what a recorder must have before it closes the bag: everything the plant sent and took in
        counts = {f"published {name}": n for name, n in self.published.items()}
        counts.update({f"received {name}": n for name, n in self.received.items()})
        counts.update(self._timing())
        level = 1 if any(self.counts[k] for k in ("fallback_periods", "road_held_periods")) else 0
        self._diagnose(level, "run complete", counts)
        self.get_logger().info(f"run complete: {self.n_steps} steps; events {self.counts}")
        raise RunFinished


def main(args: list[str] | None = None) -> int:
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
