"""preview_hybrid (susp_ros/control/preview_hybrid.py): the kernel against a plain-Python transcription,
its no-preview form, causality through the offline engine, the bump and road ends of the blend, the
valve lead against the plant's valve, its keys' rules and its per-command time."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from susp_ros.control import CONTROLLERS, OFFLINE_ONLY, ROS_CONTROLLERS, kernels, make_controller
from susp_ros.control.bounded_hybrid import BoundedHybridController
from susp_ros.control.knee_hybrid import KneeHybridController
from susp_ros.control.preview_hybrid import PreviewHybridController
from susp_ros.engine.fastloop import supports
from susp_ros.engine.simulate import simulate
from susp_ros.model.layout import ROW_AREA_L, ROW_AREA_R, ROW_CMD_AREA_L, ROW_CMD_AREA_R, ROW_COLUMNS, STATE_NAMES
from susp_ros.model.params import HYBRID_TERMS, ConfigError, load_params, with_overrides
from susp_ros.model.plant import Plant
from susp_ros.model.road import BumpRoad
from susp_ros.model.scenarios import make_road


@pytest.fixture(scope="module")
def params():
    return load_params()


def _states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = np.array([0.02, 0.3, 0.02, 0.3, 0.02, 0.3, 0.01, 0.1])
    return rng.normal(size=(n, scale.size)) * scale


def _road_design_as_knee(params):
    """params whose knee_hybrid keys hold preview_hybrid's road design (kh_<term> = phr_<term>)."""
    ctl = params.control
    return with_overrides(params, {f"control.kh_{t}": getattr(ctl, f"phr_{t}") for t in HYBRID_TERMS})


class _Transcription:
    """preview_hybrid written out in plain Python from docs/model.md ("Preview hybrid"), on the
    knee_hybrid and bounded_hybrid laws for the two designs' demands."""

    def __init__(self, params):
        ctl, self.T = params.control, params.control_period_s
        self.ctl = ctl
        self.n = int(round(ctl.ph_horizon / self.T))
        self.m = max(1, min(int(round(ctl.ph_obstacle_length / (params.road.speed * self.T))), self.n))
        self.hold_n = round(ctl.ph_hold_time / self.T)
        tau = params.valve.time_constant
        self.e = math.exp(-self.T / tau) if tau > 0 and ctl.ph_valve_lead == "first_order" else 0.0
        self.road_law = KneeHybridController(_road_design_as_knee(params))
        self.bump_law = BoundedHybridController(params)
        self.params = params
        self.sigma, self.hold, self.valve = 0.0, 0, [params.valve.nominal_orifice_area] * 2

    def command(self, x, zl, zr):
        ctl = self.ctl
        target = 0.0
        if zl is not None:
            ind = max(max(abs(z[j] - z[j - self.m]) for j in range(self.m, self.n + 1)) for z in (zl, zr))
            target = min(1.0, max(0.0, (ind - ctl.ph_onset_height) / (ctl.ph_full_height - ctl.ph_onset_height)))
        up = math.inf if ctl.ph_attack_time == 0 else self.T / ctl.ph_attack_time
        down = math.inf if ctl.ph_release_time == 0 else self.T / ctl.ph_release_time
        if target >= self.sigma:
            self.sigma, self.hold = min(target, self.sigma + up), self.hold_n
        elif self.hold > 0:
            self.hold -= 1
        else:
            self.sigma = max(target, self.sigma - down)
        rl, rr = self.road_law.desired_forces(x)
        bl, br = self.bump_law.desired_forces(x)
        s = self.sigma
        fl, fr = (1 - s) * rl + s * bl, (1 - s) * rr + s * br
        c, kp = self.road_law.c, self.road_law.kp
        fl, fr = kernels.inverter_forces(kernels.KIND_KNEE_HYBRID, x, fl, fr, c, kp)
        areas = list(kernels.areas_for_forces(x, fl, fr, c, kp))
        if self.e > 0:
            lo, hi = self.params.valve.orifice_area_min, self.params.valve.orifice_area_max
            for i in range(2):
                areas[i] = min(hi, max(lo, (areas[i] - self.e * self.valve[i]) / (1 - self.e)))
                self.valve[i] = areas[i] + (self.valve[i] - areas[i]) * self.e
        return tuple(areas), self.sigma


def _bumpy_roads(n: int, count: int, seed: int = 0):
    """Roads ahead of N + 1 samples: flat stretches, random small ones and 4 cm sine bumps coming in."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        kind = k % 3
        if kind == 0:
            zl = zr = np.zeros(n)
        elif kind == 1:
            zl, zr = rng.normal(0.0, 0.004, n), rng.normal(0.0, 0.004, n)
        else:
            j0 = rng.integers(0, n)
            xi = (np.arange(n) - j0) * 11.75e-3
            bump = np.where((xi >= 0) & (xi <= 0.4), 0.02 * (1 - np.cos(2 * np.pi * xi / 0.4)), 0.0)
            zl, zr = bump, bump * rng.uniform(0.0, 1.0)
        out.append((np.ascontiguousarray(zl), np.ascontiguousarray(zr)))
    return out


def test_listed_with_the_other_laws_and_run_by_the_ros_graph(params):
    assert CONTROLLERS["preview_hybrid"] is PreviewHybridController
    assert "preview_hybrid" in ROS_CONTROLLERS and "preview_hybrid" not in OFFLINE_ONLY
    law = make_controller("preview_hybrid", params)
    assert law.road_ahead_periods == round(params.control.ph_horizon / params.control_period_s) > 0


@pytest.mark.parametrize("tau", [0.0, 0.02])
def test_kernel_equals_a_plain_python_transcription(params, tau):
    """A sequence of commands on states and roads ahead (flat, rough, bumps coming in, none): the compiled
    law's areas and blend equal the transcription's, the blend sweeping its whole range."""
    p = with_overrides(params, {"valve.time_constant": tau, "control.ph_hold_time": 0.005,
                                "control.ph_release_time": 0.004, "control.ph_attack_time": 0.003,
                                "control.ph_onset_height": 0.02, "control.ph_full_height": 0.035})
    law, ref = PreviewHybridController(p), _Transcription(p)
    n = law.road_ahead_periods + 1
    roads = _bumpy_roads(n, 240)
    blends = []
    for k, (x, road) in enumerate(zip(_states(240), roads, strict=True)):
        given = None if k % 17 == 5 else road
        cmd = law.command(x, road_ahead=given)
        want, sigma = ref.command(x, *(given if given is not None else (None, None)))
        np.testing.assert_allclose(cmd.areas_m2, want, rtol=1e-12, atol=0)
        assert law.blend == pytest.approx(sigma, abs=1e-15)
        blends.append(sigma)
    assert min(blends) == 0.0 and max(blends) == 1.0 and any(0.0 < b < 1.0 for b in blends)


def test_no_preview_form(params):
    """No road, a zero road ahead, h = 0: the knee hybrid law on the road design (knee_hybrid with the
    phr_* values as its keys), command for command."""
    knee = KneeHybridController(_road_design_as_knee(params))
    law = PreviewHybridController(params)
    flat = (np.zeros(law.road_ahead_periods + 1), np.zeros(law.road_ahead_periods + 1))
    short = PreviewHybridController(with_overrides(params, {"control.ph_horizon": 0.0}))
    assert short.road_ahead_periods == 0
    for x in _states(60, seed=4):
        ref = knee.command(x)
        assert law.command(x, road_ahead=flat) == ref
        assert law.command(x) == ref
        assert short.command(x, road_ahead=(np.zeros(1), np.zeros(1))) == ref
    assert law.blend == 0.0


def _columns(result, *rows):
    return np.stack([result.columns[ROW_COLUMNS[r]] for r in rows], axis=1)


class _Recording(PreviewHybridController):
    def command(self, x, road_ahead=None):
        cmd = super().command(x, road_ahead=road_ahead)
        self.blends.append(self.blend)
        self.valves.append(self.memory[2:4].copy())
        return cmd


def _recording(params):
    law = _Recording(params)
    law.blends, law.valves = [], []
    return law


def test_causal_through_the_engine(params):
    """A bump placed at t* changes no command at t_k < t* - h (the engine hands the law the road up to
    t_k + h), and the law answers it before the tire meets it: the blend is 1 at t*."""
    plant = Plant(params)
    T = params.control_period_s
    flat = BumpRoad(0.04, 0.4, params.road.speed, 5.0, 5.0)  # the bump after the run
    bump = BumpRoad(0.04, 0.4, params.road.speed, 0.3, 0.3)
    a, b = _recording(params), _recording(params)
    ra = _columns(simulate(plant, a, flat, 0.5), ROW_CMD_AREA_L, ROW_CMD_AREA_R)
    rb = _columns(simulate(plant, b, bump, 0.5), ROW_CMD_AREA_L, ROW_CMD_AREA_R)
    k_road = next(k for k in range(500) if bump.heights(k * T)[0] != 0.0)
    k_first = k_road - a.road_ahead_periods
    assert k_first > 10
    np.testing.assert_array_equal(ra[:k_first], rb[:k_first])
    assert a.blends[:k_first] == b.blends[:k_first] and max(a.blends) == 0.0
    assert b.blends[k_road] == 1.0 and b.blends[k_first - 1] == 0.0


def test_held_blend_is_bounded_hybrid_on_the_bumps(params):
    """The paper's two bumps, the blend held to the end: the run is bounded_hybrid's (before the blend
    rises the vehicle rests at equilibrium, where both designs command the nominal area)."""
    p = with_overrides(params, {"control.ph_hold_time": 5.0})
    plant = Plant(p)
    for scenario in ("same_time", "different_time"):
        road = make_road(p, scenario)
        ours = simulate(plant, PreviewHybridController(p, plant), road, 2.5)
        ref = simulate(plant, BoundedHybridController(p, plant), road, 2.5)
        cols = [ROW_COLUMNS[r] for r in (ROW_AREA_L, ROW_AREA_R)] + list(STATE_NAMES)
        for col in cols:
            np.testing.assert_array_equal(ours.columns[col], ref.columns[col])


def test_blend_stays_off_on_a_class_d_road(params):
    """An ISO 8608 class D road at 25 m/s stays below the onset: the run is the road design's alone."""
    p = with_overrides(params, {"road.speed": 25.0, "vehicle.tire_contact": "unilateral"})
    plant = Plant(p)
    road = make_road(p, "iso8608:D:1")
    law = _recording(p)
    ours = simulate(plant, law, road, 4.0)
    ref = simulate(plant, KneeHybridController(_road_design_as_knee(p), plant), road, 4.0)
    assert max(law.blends) == 0.0
    np.testing.assert_array_equal(ours.columns["z_b"], ref.columns["z_b"])


def test_valve_lead_brings_the_plants_valve_to_the_laws_area(params):
    """With a 2 ms valve the law's model of the valve is the plant's applied area at the next row,
    and where the command is not clipped the applied area at t_k+1 is the area the law wanted at t_k
    (the knee law's areas at the recorded states, when the blend is 0)."""
    p = with_overrides(params, {"valve.time_constant": 0.002, "road.speed": 15.0})
    plant = Plant(p)
    law = _recording(p)
    result = simulate(plant, law, make_road(p, "iso8608:C:2"), 1.0)
    applied = _columns(result, ROW_AREA_L, ROW_AREA_R)
    cmd = _columns(result, ROW_CMD_AREA_L, ROW_CMD_AREA_R)
    np.testing.assert_allclose(np.array(law.valves[:-1]), applied[1:], rtol=1e-12)
    knee = KneeHybridController(_road_design_as_knee(p), plant)
    states = np.column_stack([result.columns[n] for n in STATE_NAMES])
    va = p.valve
    free = 0
    for k in range(len(states) - 1):
        inside = all(va.orifice_area_min < a < va.orifice_area_max for a in cmd[k])
        if inside and law.blends[k] == 0.0:
            np.testing.assert_allclose(applied[k + 1], knee.command(states[k]).areas_m2, rtol=1e-9)
            free += 1
    assert free > 50
    lagged = PreviewHybridController(with_overrides(p, {"control.ph_valve_lead": "none"}))
    x = states[200]
    assert lagged.command(x) == knee.command(x)


@pytest.mark.parametrize(("scenario", "tau"), [("different_time", 0.0), ("iso8608:C:3", 0.02)])
def test_compiled_loop_equals_the_python_loop(params, scenario, tau):
    """The engine runs preview_hybrid compiled (its road_ahead_kernel) with the Python loop's numbers:
    every column, and the law's memory at the end."""
    p = with_overrides(params, {"valve.time_constant": tau, "road.speed": 15.0, "control.ph_hold_time": 0.3})
    plant = Plant(p)
    road = make_road(p, scenario)
    fast, slow = PreviewHybridController(p, plant), PreviewHybridController(p, plant)
    assert supports(fast)
    a = simulate(plant, fast, road, 2.0, engine="compiled")
    b = simulate(plant, slow, road, 2.0, engine="python")
    for col in a.columns:
        np.testing.assert_array_equal(a.columns[col], b.columns[col])
    np.testing.assert_array_equal(fast.memory, slow.memory)
    assert not supports(_recording(p))  # a subclass with its own command runs in the Python loop


def test_reset_starts_a_run_again(params):
    p = with_overrides(params, {"valve.time_constant": 0.01})
    plant = Plant(p)
    road = make_road(p, "same_time")
    law = PreviewHybridController(p, plant)
    first = simulate(plant, law, road, 1.0).columns["z_b"]
    law.reset()
    np.testing.assert_array_equal(simulate(plant, law, road, 1.0).columns["z_b"], first)


def test_keys_rules(params):
    with pytest.raises(ConfigError, match="control.ph_full_height: must be greater than control.ph_onset_height"):
        with_overrides(params, {"control.ph_onset_height": 0.04, "control.ph_full_height": 0.03})
    with pytest.raises(ConfigError, match="control.ph_valve_lead"):
        with_overrides(params, {"control.ph_valve_lead": "second_order"})
    with pytest.raises(ConfigError, match="control.ph_horizon"):
        with_overrides(params, {"control.ph_horizon": 2.5})
    p = with_overrides(params, {"control.ph_horizon": 0.05, "control.ph_obstacle_length": 1.0})
    law = PreviewHybridController(p)
    assert law.road_ahead_periods == 50 and int(law.schedule[5]) == 50  # the lag is at most the horizon


def test_a_non_finite_state_gets_the_passive_command_and_keeps_the_blend(params):
    law = PreviewHybridController(params)
    n = law.road_ahead_periods + 1
    bump = (np.where(np.arange(n) > n // 2, 0.04, 0.0), np.zeros(n))  # a 4 cm step ahead
    law.command(np.zeros(8), road_ahead=bump)
    before = law.blend
    assert before > 0.0
    cmd = law.command(np.full(8, np.nan), road_ahead=bump)
    assert cmd.fallback and law.blend == before and law.nonfinite_states == 1


def test_command_time_against_knee_hybrid(params):
    """One command with the road ahead costs at most 6 times knee_hybrid's compiled command, measured
    interleaved (the floor: one call into the same kernel without the road)."""
    law, floor = PreviewHybridController(params), KneeHybridController(params)
    n = law.road_ahead_periods + 1
    road = (np.full(n, 0.01), np.linspace(0.0, 0.04, n))
    xs = _states(200, seed=3)

    def per_call(fn) -> float:
        t0 = time.perf_counter()
        for x in xs:
            fn(x)
        return (time.perf_counter() - t0) / len(xs)

    per_call(lambda x: law.command(x, road_ahead=road))
    per_call(floor.command)
    best_law, best_floor = np.inf, np.inf
    for _ in range(7):
        best_law = min(best_law, per_call(lambda x: law.command(x, road_ahead=road)))
        best_floor = min(best_floor, per_call(floor.command))
    assert best_law <= 6.0 * best_floor, (best_law, best_floor)
