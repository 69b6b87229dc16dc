"""The plant's supervisor: which command and road each period applies, and what went wrong.

Pure (no ROS, no clock of its own): the ROS plant node hands it every command and road
sample it receives, with the wall time where one matters, and asks it per period what to
apply. It decides

- **command validation** (docs/model.md 7 limits): non-finite areas, wrong length or names,
  stamped in the future or older than ``max_command_age`` are ignored; areas outside
  [A_min, A_max] are clamped; each kind is counted;
- **hold and fallback**: without a valid command for the period, the last one is held for
  ``command_timeout`` of sim time, then the nominal (passive) area is applied;
- **road validation**: a sample with a non-finite height, or one that differs from the last
  accepted height of its track by more than :data:`~susp_ros.model.road.MAX_OBSTACLE_HEIGHT_M`
  (a step the offline roads refuse: higher than a crane tire can climb), is ignored and
  counted; so is a road message that is not a preview of [left, right] pairs;
- **road hold**: without a road sample for the period's end, the last height is held;
- **lost sources**: in lock-step a source silent for ``wait_bound`` of wall time is declared
  lost (the plant then steps without it, fail-safe); in realtime the controller is lost once
  the passive fallback applies (no usable command for ``command_timeout``) and the road once
  its last height has been held for ``road_timeout`` of sim time. Either is one WARN event,
  and the source is taken back (one event) when it speaks again;
- **lift-off events**: a tire whose total load (static + K_t (z_r - z_w)) turns negative;
- **latency**: wall time from a state's publication to its command.

Time: ``k`` is the period index (t_k = k period), stamps are sim-time nanoseconds, and wall
times are seconds of a monotonic clock passed in by the caller. Every method returns the
:class:`Event` list the caller should log and report.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from susp_ros.model.road import MAX_OBSTACLE_HEIGHT_M

COUNT_KEYS = (
    "nan_commands",
    "clamped_commands",
    "bad_length_commands",
    "future_commands",
    "stale_commands",
    "late_commands",
    "fallback_periods",
    "road_held_periods",
    "bad_road_samples",
    "malformed_road_messages",
    "missed_ticks",
    "nonfinite_states",
    "wheel_lift_offs",
    "publish_failures",
)


@dataclass(frozen=True)
class Event:
    """Something to log and report: ``level`` 0 OK / 1 WARN (as DiagnosticStatus), a status
    ``message`` for /diagnostics and a longer ``log`` line."""

    level: int
    message: str
    log: str


@dataclass
class SupervisorLimits:
    """The rules, from the model and the plant node's parameters (SI units, sim time in s)."""

    period_ns: int
    n_steps: int
    area_min_m2: float
    area_max_m2: float
    area_nominal_m2: float
    static_tire_load_n: float
    tire_stiffness_n_per_m: float
    command_timeout_s: float = 0.02
    max_command_age_s: float = 0.005
    realtime: bool = False
    #: Realtime: sim time [s] the road's last height may be held before the road counts as lost
    #: (the graph sends the road 50 periods ahead in messages of 20: a live road is never this late).
    road_timeout_s: float = 0.05


@dataclass
class Supervisor:
    """Per-period decisions of the plant (see the module docstring)."""

    limits: SupervisorLimits
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNT_KEYS, 0))
    controller_lost: bool = False
    road_lost: bool = False

    def __post_init__(self) -> None:
        self.commands: dict[int, tuple[float, float]] = {}  # stamp -> validated areas
        self.road: dict[int, tuple[float, float]] = {}  # stamp -> heights
        self.last_areas: tuple[float, float] | None = None
        self.last_command_ns = 0
        self.last_road = (0.0, 0.0)
        self.last_accepted_road = (0.0, 0.0)  # road heights start at 0 (equilibrium on a flat road)
        self.seen_command = False
        self.seen_road = False
        self.airborne = (False, False)
        self.sent_at: dict[int, float] = {}
        self.latencies_s: list[float] = []
        self.waiting_since_s: float | None = None
        self.last_tick_s: float | None = None
        self.road_held_run = 0  # consecutive periods on a held road height

    # -- time ------------------------------------------------------------------------------

    def now_ns(self, k: int) -> int:
        return k * self.limits.period_ns

    def lost(self) -> bool:
        return self.controller_lost or self.road_lost

    # -- inputs ----------------------------------------------------------------------------

    def state_published(self, k: int, wall_s: float) -> None:
        """x_k went out at ``wall_s``: its command's latency is measured from here."""
        self.sent_at[self.now_ns(k)] = wall_s
        self.waiting_since_s = wall_s
        if len(self.sent_at) > 1000:  # unanswered states (controller lost) are forgotten
            for old in sorted(self.sent_at)[:500]:
                del self.sent_at[old]

    def offer_command(
        self, stamp_ns: int, areas: Sequence[float] | None, k: int, wall_s: float
    ) -> list[Event]:
        """A command answering the state stamped ``stamp_ns``; ``areas`` None when the message
        was malformed (wrong names or length)."""
        sent = self.sent_at.pop(stamp_ns, None)
        if sent is not None:
            self.latencies_s.append(wall_s - sent)
        if areas is None or len(areas) != 2:
            self.counts["bad_length_commands"] += 1
            return []
        if not all(math.isfinite(a) for a in areas):
            self.counts["nan_commands"] += 1
            return []
        now = self.now_ns(k)
        if stamp_ns > now:
            self.counts["future_commands"] += 1
            return []
        lim = self.limits
        if now - stamp_ns > lim.max_command_age_s * 1e9 + lim.period_ns:
            self.counts["stale_commands"] += 1
            if self.controller_lost and not lim.realtime:
                # It speaks again (a restart answering the states it heard while it started): wait
                # for it from the next step on, with the startup bound until it answers a current
                # state. (Realtime takes it back only with a command it can use: a stale one would
                # not end the fallback.)
                self.controller_lost = False
                self.seen_command = False
                return [Event(0, "controller is back", "controller is back")]
            return []
        clamped = (min(max(areas[0], lim.area_min_m2), lim.area_max_m2),
                   min(max(areas[1], lim.area_min_m2), lim.area_max_m2))
        if clamped != (areas[0], areas[1]):
            self.counts["clamped_commands"] += 1
        self.seen_command = True
        self.commands[stamp_ns] = clamped
        if self.controller_lost:
            self.controller_lost = False
            return [Event(0, "controller is back", "controller is back")]
        return []

    def offer_road(self, stamp_ns: int, heights: Sequence[float] | None) -> list[Event]:
        """A road sample for time ``stamp_ns``. Ignored and counted (``bad_road_samples``, an
        event the first time): ``None``, not two heights, a non-finite height, or a jump of more
        than ``MAX_OBSTACLE_HEIGHT_M`` from the last accepted sample of either track."""
        if heights is None or len(heights) != 2 or not all(math.isfinite(h) for h in heights):
            return self._bad_road(f"road sample at t={stamp_ns / 1e9:.3f} s is not two finite heights")
        z = (float(heights[0]), float(heights[1]))
        jump = max(abs(z[0] - self.last_accepted_road[0]), abs(z[1] - self.last_accepted_road[1]))
        if jump > MAX_OBSTACLE_HEIGHT_M:
            return self._bad_road(
                f"road sample at t={stamp_ns / 1e9:.3f} s ({z[0]:g}, {z[1]:g} m) jumps {jump:g} m from the last "
                f"accepted one (more than {MAX_OBSTACLE_HEIGHT_M:g} m)")
        self.last_accepted_road = z
        self.road[stamp_ns] = z
        self.seen_road = True
        if self.road_lost:
            self.road_lost = False
            return [Event(0, "road is back", "road is back")]
        return []

    def road_malformed(self, reason: str) -> list[Event]:
        """A road message that could not be read as a preview (counted; an event the first time)."""
        self.counts["malformed_road_messages"] += 1
        if self.counts["malformed_road_messages"] == 1:
            return [Event(1, "malformed road message ignored", f"road message ignored: {reason}")]
        return []

    def _bad_road(self, log: str) -> list[Event]:
        self.counts["bad_road_samples"] += 1
        if self.counts["bad_road_samples"] == 1:
            return [Event(1, "bad road sample ignored", f"{log}: ignored; the last road height is held")]
        return []

    # -- lock-step ---------------------------------------------------------------------------

    def inputs_ready(self, k: int) -> tuple[bool, bool]:
        """(command ready, road ready) for period k: the command stamped t_k, the road at t_k
        and (except for the last row) at t_k+1."""
        now = self.now_ns(k)
        road_ready = now in self.road and (k == self.limits.n_steps or now + self.limits.period_ns in self.road)
        return now in self.commands, road_ready

    def can_step(self, k: int) -> bool:
        """Lock-step: period k may run (its inputs are there, or their source is lost)."""
        cmd_ready, road_ready = self.inputs_ready(k)
        return (cmd_ready or self.controller_lost) and (road_ready or self.road_lost)

    def watchdog(self, k: int, wall_s: float, wait_bound_s: float, startup_bound_s: float) -> list[Event]:
        """Lock-step wait bound: a source silent for too long is declared lost (fail-safe).

        Until both sources have spoken once they may still be starting: ``startup_bound_s``.
        """
        if self.waiting_since_s is None or k > self.limits.n_steps:
            return []
        bound = wait_bound_s if (self.seen_command and self.seen_road) else startup_bound_s
        if wall_s - self.waiting_since_s < bound:
            return []
        now = self.now_ns(k)
        events = []
        if now not in self.commands and not self.controller_lost:
            self.controller_lost = True
            events.append(Event(1, "controller lost: fail-safe", (
                f"no orifice command for t={now / 1e9:.3f} s within {wait_bound_s} s: controller lost; holding the "
                f"last command for {self.limits.command_timeout_s * 1e3:g} ms, then passive")))
        if k < self.limits.n_steps and now + self.limits.period_ns not in self.road and not self.road_lost:
            self.road_lost = True
            events.append(Event(1, "road lost: holding the last road height",
                                "no road sample within the wait bound: road lost, holding the last height"))
        return events

    # -- realtime ----------------------------------------------------------------------------

    def tick(self, k: int, wall_s: float) -> None:
        """Realtime: the timer fired for period k at ``wall_s``; counts missed ticks and a late command."""
        period_s = self.limits.period_ns / 1e9
        if self.last_tick_s is not None and wall_s - self.last_tick_s > 1.5 * period_s:
            self.counts["missed_ticks"] += int((wall_s - self.last_tick_s) / period_s) - 1
        self.last_tick_s = wall_s
        if self.now_ns(k) not in self.commands:  # the answer to the state published one tick ago is missing
            self.counts["late_commands"] += 1

    def realtime_watch(self, k: int, source: str) -> list[Event]:
        """Realtime, after :meth:`command_for` (``source``) and :meth:`road_for` of period k: a
        source silent for longer than its bound is declared lost (one WARN event each time).

        The controller is lost when the period runs on the passive fallback (no usable command
        for ``command_timeout``), the road when its last height has been held for longer than
        ``road_timeout``. Each is taken back by :meth:`offer_command` / :meth:`offer_road`.
        """
        lim = self.limits
        events = []
        t = k * lim.period_ns / 1e9
        if source == "fallback" and not self.controller_lost:
            self.controller_lost = True
            events.append(Event(1, "controller lost: fail-safe", (
                f"no usable orifice command for t={t:.3f} s within command_timeout = {lim.command_timeout_s * 1e3:g} "
                "ms: controller lost; passive until it answers again")))
        if self.road_held_run * lim.period_ns > lim.road_timeout_s * 1e9 and not self.road_lost:
            self.road_lost = True
            events.append(Event(1, "road lost: holding the last road height", (
                f"no road sample for {self.road_held_run} periods up to t={t:.3f} s (more than road_timeout = "
                f"{lim.road_timeout_s * 1e3:g} ms): road lost, holding the last height")))
        return events

    # -- one period ----------------------------------------------------------------------------

    def command_for(self, k: int) -> tuple[tuple[float, float], str]:
        """The areas to hold over [t_k, t_k+1) and where they come from: ``command`` (the one
        stamped t_k, or in realtime the newest answering an earlier state), ``held`` (the last
        one, within ``command_timeout``) or ``fallback`` (nominal, passive)."""
        now = self.now_ns(k)
        areas = self.commands.pop(now, None)
        if areas is None and self.limits.realtime:
            older = [s for s in self.commands if s < now]
            if older:
                newest = max(older)
                areas = self.commands[newest]
                self.last_command_ns = newest
        elif areas is not None:
            self.last_command_ns = now
        for stamp in [s for s in self.commands if s <= now]:
            del self.commands[stamp]
        if areas is not None:
            self.last_areas = areas
            return areas, "command"
        if self.last_areas is not None and now - self.last_command_ns <= self.limits.command_timeout_s * 1e9:
            return self.last_areas, "held"
        self.counts["fallback_periods"] += 1
        nominal = self.limits.area_nominal_m2
        return (nominal, nominal), "fallback"

    def road_for(self, k: int) -> tuple[tuple[float, float], tuple[float, float]]:
        """Road heights at t_k and t_k+1 (the last ones held when a sample is missing)."""
        now = self.now_ns(k)
        start = self.road.pop(now, None)
        if start is None:
            start = self.last_road
        end = self.road.get(now + self.limits.period_ns)
        self.road_held_run = 0 if end is not None or k == self.limits.n_steps else self.road_held_run + 1
        if end is None:
            end = start
            if k < self.limits.n_steps:
                self.counts["road_held_periods"] += 1
        self.last_road = end
        for stamp in [s for s in self.road if s < now]:
            del self.road[stamp]
        return start, end

    def stepped(self, k: int, x_next: np.ndarray, road_next: tuple[float, float], finite: bool = True) -> list[Event]:
        """Period k is done (x_next = x_k+1 at the road ``road_next``): lift-off events.
        ``finite=False``: the step gave a non-finite state and was redone passive (counted)."""
        if not finite:
            self.counts["nonfinite_states"] += 1
        lim = self.limits
        off = tuple(lim.static_tire_load_n + lim.tire_stiffness_n_per_m * (road_next[i] - x_next[2 * i]) < 0.0
                    for i in (0, 1))
        events = []
        for i, side in enumerate(("left", "right")):
            if off[i] and not self.airborne[i]:
                self.counts["wheel_lift_offs"] += 1
                t = (k + 1) * lim.period_ns / 1e9  # the state just computed
                events.append(Event(1, f"{side} wheel lift-off", f"{side} wheel lifted off at t={t:.3f} s"))
        self.airborne = off
        return events

    # -- statistics ----------------------------------------------------------------------------

    def latency_stats_ms(self) -> dict[str, str]:
        """State -> command latency: median, p99, max [ms] and the sample count."""
        if not self.latencies_s:
            return {}
        lat = np.asarray(self.latencies_s) * 1e3
        return {
            "latency_p50_ms": f"{np.percentile(lat, 50):.4f}",
            "latency_p99_ms": f"{np.percentile(lat, 99):.4f}",
            "latency_max_ms": f"{lat.max():.4f}",
            "latency_samples": str(lat.size),
        }

    def in_time_fraction(self) -> float:
        """Realtime: the fraction of periods whose command arrived before their tick."""
        return 1.0 - self.counts["late_commands"] / (self.limits.n_steps + 1)
