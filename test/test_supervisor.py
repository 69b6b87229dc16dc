"""The plant's supervisor without ROS: validation, hold, fallback, lost sources, lift-off, timing.

Each case is what the fault tests check end to end on the graph, here in milliseconds with
explicit (sim and wall) time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from susp_ros.model.supervisor import Supervisor, SupervisorLimits

MS = 1_000_000  # ns
A_MIN, A_MAX, A_NOM = 2.0e-6, 4.0e-5, 1.4e-5


def make(realtime: bool = False, n_steps: int = 1000) -> Supervisor:
    return Supervisor(SupervisorLimits(
        period_ns=MS, n_steps=n_steps, area_min_m2=A_MIN, area_max_m2=A_MAX, area_nominal_m2=A_NOM,
        static_tire_load_n=60000.0, tire_stiffness_n_per_m=3.0e6, command_timeout_s=0.02,
        max_command_age_s=0.005, realtime=realtime))


def feed_road(sup: Supervisor, k0: int, k1: int) -> None:
    for k in range(k0, k1 + 1):
        sup.offer_road(k * MS, (0.001 * k, -0.001 * k))


def test_valid_command_is_applied_and_out_of_range_areas_clamped():
    sup = make()
    sup.offer_command(0, (1e-5, 2e-5), 0, 0.0)
    assert sup.command_for(0) == ((1e-5, 2e-5), "command")
    sup.offer_command(MS, (-1.0, 1.0), 1, 0.0)
    assert sup.command_for(1) == ((A_MIN, A_MAX), "command")
    assert sup.counts["clamped_commands"] == 1


@pytest.mark.parametrize(
    ("stamp", "areas", "kind"),
    [
        (5 * MS, (math.nan, A_NOM), "nan_commands"),
        (5 * MS, (A_NOM, math.inf), "nan_commands"),
        (6 * MS, (A_NOM, A_NOM), "future_commands"),
        (5 * MS - 7 * MS, (A_NOM, A_NOM), "stale_commands"),  # older than max age + one period
        (5 * MS, None, "bad_length_commands"),
        (5 * MS, (A_NOM,), "bad_length_commands"),
    ],
)
def test_bad_commands_are_ignored_and_counted(stamp, areas, kind):
    sup = make()
    sup.offer_command(stamp, areas, 5, 0.0)
    assert sup.counts[kind] == 1
    assert not sup.inputs_ready(5)[0]  # nothing usable arrived for t_5
    assert sum(sup.counts.values()) == 1


def test_last_command_held_for_command_timeout_then_passive():
    sup = make()
    sup.offer_command(0, (3e-5, 3e-5), 0, 0.0)
    assert sup.command_for(0)[1] == "command"
    held = [sup.command_for(k) for k in range(1, 21)]  # 20 ms of sim time: command_timeout
    assert all(h == ((3e-5, 3e-5), "held") for h in held)
    assert sup.command_for(21) == ((A_NOM, A_NOM), "fallback")
    assert sup.counts["fallback_periods"] == 1


def test_lockstep_waits_for_command_and_both_road_samples():
    sup = make()
    assert not sup.can_step(0)
    sup.offer_command(0, (A_NOM, A_NOM), 0, 0.0)
    sup.offer_road(0, (0.0, 0.0))
    assert not sup.can_step(0)  # the road at the period's end is missing
    sup.offer_road(MS, (0.01, 0.0))
    assert sup.can_step(0) and sup.inputs_ready(0) == (True, True)
    assert sup.road_for(0) == ((0.0, 0.0), (0.01, 0.0))


def test_silent_controller_is_declared_lost_once_then_taken_back():
    sup = make()
    feed_road(sup, 0, 50)
    sup.offer_command(0, (A_NOM, A_NOM), 0, 0.0)
    sup.state_published(1, wall_s=10.0)
    sup.command_for(0)
    # both sources spoke: the wait bound applies (not the startup one)
    assert sup.watchdog(1, 10.0 + 1.9, wait_bound_s=2.0, startup_bound_s=60.0) == []
    events = sup.watchdog(1, 10.0 + 2.1, wait_bound_s=2.0, startup_bound_s=60.0)
    assert [e.message for e in events] == ["controller lost: fail-safe"] and sup.controller_lost
    assert sup.watchdog(1, 20.0, 2.0, 60.0) == []  # reported once, not once per check
    assert sup.can_step(1)  # fail-safe: the plant steps without it
    assert sup.command_for(1) == ((A_NOM, A_NOM), "held")  # within command_timeout of the last one
    back = sup.offer_command(5 * MS, (3e-5, 3e-5), 5, 21.0)
    assert [e.message for e in back] == ["controller is back"] and not sup.controller_lost


def test_restarted_controller_answering_old_states_is_taken_back_without_using_them():
    sup = make()
    sup.controller_lost = True
    back = sup.offer_command(0, (3e-5, 3e-5), 100, 1.0)  # answers t_0 at t_100: stale
    assert [e.message for e in back] == ["controller is back"]
    assert sup.counts["stale_commands"] == 1 and not sup.inputs_ready(100)[0]


def test_silent_road_is_lost_and_its_last_height_held():
    sup = make()
    sup.offer_command(0, (A_NOM, A_NOM), 0, 0.0)
    feed_road(sup, 0, 1)
    sup.state_published(0, 0.0)
    assert sup.command_for(0)[1] == "command" and sup.road_for(0) == ((0.0, 0.0), (0.001, -0.001))
    sup.offer_command(MS, (A_NOM, A_NOM), 1, 0.0)
    events = sup.watchdog(1, 5.0, wait_bound_s=2.0, startup_bound_s=60.0)
    assert [e.message for e in events] == ["road lost: holding the last road height"]
    assert sup.can_step(1)
    assert sup.road_for(1) == ((0.001, -0.001), (0.001, -0.001))  # held
    assert sup.counts["road_held_periods"] == 1
    assert [e.message for e in sup.offer_road(2 * MS, (0.0, 0.0))] == ["road is back"]


def test_startup_bound_applies_until_both_sources_spoke():
    sup = make()
    sup.state_published(0, 0.0)
    assert sup.watchdog(0, 30.0, wait_bound_s=2.0, startup_bound_s=60.0) == []
    assert len(sup.watchdog(0, 61.0, wait_bound_s=2.0, startup_bound_s=60.0)) == 2  # both lost


def test_lift_off_is_one_event_per_lift():
    sup = make()
    x = np.zeros(8)
    lifted = x.copy()
    lifted[0] = 0.03  # the wheel 3 cm above a flat road: K_t * 0.03 = 90 kN > 60 kN static load
    assert sup.stepped(0, x, (0.0, 0.0)) == []
    events = sup.stepped(1, lifted, (0.0, 0.0))
    assert [e.message for e in events] == ["left wheel lift-off"] and "t=0.002" in events[0].log
    assert sup.stepped(2, lifted, (0.0, 0.0)) == []  # still airborne: no new event
    sup.stepped(3, x, (0.0, 0.0))
    assert len(sup.stepped(4, lifted, (0.0, 0.0))) == 1
    assert sup.counts["wheel_lift_offs"] == 2
    sup.stepped(5, x, (0.0, 0.0), finite=False)
    assert sup.counts["nonfinite_states"] == 1


def test_realtime_uses_newest_earlier_answer_and_counts_late_commands_and_missed_ticks():
    sup = make(realtime=True)
    sup.offer_command(3 * MS, (1e-5, 1e-5), 5, 0.0)
    sup.offer_command(4 * MS, (2e-5, 2e-5), 5, 0.0)
    sup.tick(5, 0.005)
    assert sup.counts["late_commands"] == 1  # nothing answers t_5 itself
    assert sup.command_for(5) == ((2e-5, 2e-5), "command")  # the newest earlier answer
    sup.tick(6, 0.0060)
    sup.tick(7, 0.0095)  # 3.5 periods after the last tick: 2 ticks missed
    assert sup.counts["missed_ticks"] == 2
    assert sup.in_time_fraction() == pytest.approx(1.0 - 3 / 1001)


def test_latency_is_from_state_to_its_command():
    sup = make()
    for k in range(100):
        sup.state_published(k, wall_s=k * 0.001)
        sup.offer_command(k * MS, (A_NOM, A_NOM), k, k * 0.001 + (0.0005 if k < 99 else 0.004))
        sup.command_for(k)
    stats = sup.latency_stats_ms()
    assert stats["latency_samples"] == "100"
    assert float(stats["latency_p50_ms"]) == pytest.approx(0.5)
    assert float(stats["latency_max_ms"]) == pytest.approx(4.0)


def test_road_samples_out_of_bounds_are_ignored_counted_and_reported_once():
    """A 1000 m sample (a jump no offline road allows) and NaN heights never reach the period."""
    sup = make()
    feed_road(sup, 0, 2)
    events = sup.offer_road(3 * MS, (1000.0, 0.0))
    assert [e.message for e in events] == ["bad road sample ignored"] and "1000" in events[0].log
    assert sup.offer_road(4 * MS, (math.nan, 0.0)) == []  # counted, reported only once
    assert sup.offer_road(5 * MS, (0.0, -0.6)) == []  # 0.6 m below the last accepted right height
    assert sup.counts["bad_road_samples"] == 3
    assert not sup.inputs_ready(3)[1] and 3 * MS not in sup.road
    # a plausible sample right after is taken: the bound is against the last accepted height
    assert sup.offer_road(6 * MS, (0.004, -0.004)) == [] and 6 * MS in sup.road
    # a bump of 0.45 m is within what a road may do in one sample
    assert sup.offer_road(7 * MS, (0.45, -0.004)) == [] and sup.counts["bad_road_samples"] == 3


def test_malformed_road_messages_are_counted():
    sup = make()
    assert [e.message for e in sup.road_malformed("odd poses")] == ["malformed road message ignored"]
    assert sup.road_malformed("odd poses") == []
    assert sup.counts["malformed_road_messages"] == 2


def _realtime_period(sup: Supervisor, k: int) -> tuple[str, list[str]]:
    """One realtime tick as the plant node runs it: command, road, then the lost-source watch."""
    sup.tick(k, k * 0.001)
    _, source = sup.command_for(k)
    sup.road_for(k)
    return source, [e.message for e in sup.realtime_watch(k, source)]


def test_realtime_silent_controller_is_lost_once_when_the_fallback_starts_and_back_with_a_usable_command():
    """Realtime: no usable command for command_timeout (20 periods of 1 ms) is the passive
    fallback, and the controller is lost from that period on: one WARN event, not one per
    period. A stale answer (older than max_command_age) does not take it back; a current one does."""
    sup = make(realtime=True)
    feed_road(sup, 0, 200)
    events = []
    for k in range(10):  # answers in time: the newest earlier one applies
        sup.offer_command(k * MS, (3e-5, 3e-5), k, k * 0.001)
        events += _realtime_period(sup, k)[1]
    assert events == []
    sources = {}
    for k in range(10, 60):  # silent from here on: the command of t_9 is held up to t_29
        sources[k], new = _realtime_period(sup, k)
        events += [(k, m) for m in new]
    assert sources[29] == "held" and sources[30] == "fallback"
    assert events == [(30, "controller lost: fail-safe")] and sup.controller_lost
    assert sup.counts["fallback_periods"] == 30
    # a stale answer (t_40 at t_60: older than 5 ms + a period): not used, not back
    assert sup.offer_command(40 * MS, (3e-5, 3e-5), 60, 0.06) == [] and sup.controller_lost
    assert _realtime_period(sup, 60) == ("fallback", [])
    back = sup.offer_command(60 * MS, (2e-5, 2e-5), 61, 0.061)
    assert [e.message for e in back] == ["controller is back"] and not sup.controller_lost
    assert _realtime_period(sup, 61) == ("command", [])


def test_realtime_silent_road_is_lost_after_road_timeout_and_back_with_a_sample():
    """Realtime: the road is lost once its last height has been held for more than road_timeout
    (50 periods of 1 ms); one event, and "road is back" with its next sample."""
    sup = make(realtime=True)
    feed_road(sup, 0, 10)  # the last sample is t_10: from period 10 on its end is held
    events = []
    for k in range(100):
        sup.offer_command(k * MS, (A_NOM, A_NOM), k + 1, k * 0.001)
        events += [(k, m) for m in _realtime_period(sup, k)[1]]
    assert sup.counts["road_held_periods"] == 90
    assert events == [(60, "road lost: holding the last road height")] and sup.road_lost  # 51 held periods
    assert [e.message for e in sup.offer_road(101 * MS, (0.0, 0.0))] == ["road is back"] and not sup.road_lost


def test_lockstep_lost_controller_restarted_while_the_plant_runs_ahead_is_taken_back():
    """A controller restarted while the plant steps on without it (lock-step, lost): it answers
    the states it heard while starting, each some periods older than the plant's period by the
    time the answer arrives (stale). The first answer takes it back; the plant then waits for the
    answer to its current state, which the controller gives next, and steps on it."""
    sup = make(n_steps=5000)
    feed_road(sup, 0, 3001)
    sup.controller_lost = True
    k = 1000
    for _ in range(50):  # lost: the plant steps on its own
        assert sup.can_step(k)
        sup.command_for(k)
        sup.road_for(k)
        sup.state_published(k + 1, 1.0)
        k += 1
    # the restarted controller answers the last states it heard, 10 periods behind the plant
    back = sup.offer_command((k - 10) * MS, (3e-5, 3e-5), k, 2.0)
    assert [e.message for e in back] == ["controller is back"] and not sup.controller_lost
    assert sup.counts["stale_commands"] == 1
    assert not sup.can_step(k)  # the plant waits for the answer to x_k
    for old in range(k - 9, k - 6):  # the rest of its backlog older than 5 ms + a period: stale, no event
        assert sup.offer_command(old * MS, (3e-5, 3e-5), k, 2.0) == []
    assert sup.counts["stale_commands"] == 4 and not sup.controller_lost and not sup.can_step(k)
    # while it has answered no state within max_command_age it has the startup bound, not the wait bound
    assert sup.watchdog(k, 1.0 + 30.0, wait_bound_s=2.0, startup_bound_s=60.0) == []
    # answers within max_command_age of x_k are taken (not for x_k: the plant still waits)
    for recent in range(k - 6, k):
        assert sup.offer_command(recent * MS, (3e-5, 3e-5), k, 31.0) == []
    assert not sup.can_step(k) and sup.counts["stale_commands"] == 4
    assert sup.offer_command(k * MS, (3e-5, 3e-5), k, 31.1) == []
    assert sup.can_step(k) and sup.command_for(k) == ((3e-5, 3e-5), "command")
