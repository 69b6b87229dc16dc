"""knee_hybrid controller: the law against an independent NumPy transcription, its knees, the
semiactive limits, and the ROS controller applying or refusing a change of its gains.

The closed-loop claims (the 16 bump targets, the road targets over the robustness study) are
checked in test_knee_hybrid_claims.py.
"""

from __future__ import annotations

import json
import math
import signal

import numpy as np
import pytest
from helpers import Graph, next_domain

from susp_ros.bag.reader import read_bag
from susp_ros.control import CONTROLLERS, make_controller
from susp_ros.control.bounded_hybrid import BoundedHybridController
from susp_ros.control.knee_hybrid import TUNING_SPACE, KneeHybridController
from susp_ros.model import hydraulics as hy
from susp_ros.model.params import HYBRID_TERMS, ConfigError, hybrid_law_terms, load_params, with_overrides
from susp_ros.model.plant import Plant, static_forces, strut_kinematics
from susp_ros.ros.spec import graph_spec
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import joint_state_to_state, orifice_from_msg, stamp_ns

KH_KEYS = (
    "passive_scale",
    "passive_knee",
    "relative_damping",
    "roll_relative_damping",
    "heave_skyhook",
    "roll_skyhook",
    "groundhook",
    "deflection_stiffness",
    "stroke_knee",
    "force_compression",
    "force_rebound",
    "mass_exponent",
)
# (kh_reference_mass is not searched: the gains are stated for the nominal 12 t body, the power p is)


def _random_states(n: int, seed: int, scale_factor: float = 1.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = np.array([0.01, 0.3, 0.01, 0.3, 0.01, 0.2, 0.005, 0.1]) * scale_factor
    return rng.normal(size=(n, 8)) * scale


def _knee(v: float, k: float) -> float:
    return math.copysign(max(0.0, abs(v) - k), v)


def _reference_demand(params, plant, x):
    """The law of knee_hybrid's module docstring written out again in plain Python (not the kernel)."""
    ctl, va, v = params.control, params.valve, params.vehicle
    a = v.half_track
    e_l, e_r, sd_l, sd_r = strut_kinematics(x, plant.c)
    fs = static_forces(x, plant.c)
    sd_roll = 0.5 * (sd_l - sd_r)
    mu = (v.body_mass / ctl.kh_reference_mass) ** ctl.kh_mass_exponent
    out = []
    for sigma, e, sd, vw, f_s in ((1.0, e_l, sd_l, x[1], fs[0]), (-1.0, e_r, sd_r, x[3], fs[1])):
        w = _knee(sd, ctl.kh_passive_knee)
        f_lin = mu * (
            ctl.kh_relative_damping * sd
            + sigma * ctl.kh_roll_relative_damping * sd_roll
            - ctl.kh_heave_skyhook * x[5]
            - sigma * ctl.kh_roll_skyhook * a * x[7]
            + ctl.kh_groundhook * vw
            + ctl.kh_deflection_stiffness * _knee(e, ctl.kh_stroke_knee)
        ) + ctl.kh_passive_scale * hy.damping_coefficient(va.nominal_orifice_area, sd, plant.c) * w * abs(w)
        dfs = f_s - 0.5 * v.body_mass * v.gravity
        out.append(float(np.clip(dfs + f_lin, -mu * ctl.kh_force_rebound, mu * ctl.kh_force_compression) - dfs))
    return tuple(out)


def _with_knees(params, passive_knee: float, stroke_knee: float):
    return with_overrides(params, {"control.kh_passive_knee": passive_knee, "control.kh_stroke_knee": stroke_knee})


def test_registered_compiled_and_tunable(params, plant):
    assert CONTROLLERS["knee_hybrid"] is KneeHybridController
    assert make_controller("knee_hybrid", params, plant).kernel is not None
    assert [k for k, _, _ in TUNING_SPACE] == [f"control.kh_{k}" for k in KH_KEYS]


@pytest.mark.parametrize(("knees", "m_ref", "power"), [((0.0, 0.0), None, None), ((0.05, 0.005), 9000.0, 1.0),
                                                       ((0.05, 0.005), 9000.0, -1.5), (None, None, None)])
def test_kernel_matches_the_documented_law(params, knees, m_ref, power):
    p = params if knees is None else _with_knees(params, *knees)
    if m_ref is not None:  # the body at 15 t, the gains for 9 t: mu = (5/3)^p
        p = with_overrides(p, {"control.kh_reference_mass": m_ref, "vehicle.body_mass": 15000.0,
                               "control.kh_mass_exponent": power})
    plant = Plant(p)
    ctl = KneeHybridController(p, plant)
    for scale in (0.3, 1.0, 3.0):
        for x in _random_states(150, seed=21, scale_factor=scale):
            np.testing.assert_allclose(ctl.desired_forces(x), _reference_demand(p, plant, x), rtol=1e-9, atol=1e-6)


def test_with_both_knees_at_zero_it_is_bounded_hybrid(params, plant):
    """The same gains in both laws' keys and no knees: the same demand and the same command (the one
    kernel on bounded_hybrid's block of kp, whose knees pack_controller_constants fills as off)."""
    shared = [k for k in KH_KEYS if "knee" not in k and "mass" not in k]
    assert hybrid_law_terms("bounded_hybrid") == tuple(k for k in HYBRID_TERMS if k in shared)
    values = {f"control.bh_{k}": getattr(params.control, f"kh_{k}") for k in shared}
    p = with_overrides(_with_knees(params, 0.0, 0.0), {**values, "control.kh_reference_mass": params.vehicle.body_mass})
    kh, bh = KneeHybridController(p, plant), BoundedHybridController(p, plant)
    for x in _random_states(200, seed=22, scale_factor=2.0):
        np.testing.assert_allclose(kh.desired_forces(x), bh.desired_forces(x), rtol=1e-12, atol=1e-6)
        np.testing.assert_allclose(kh.command(x).areas_m2, bh.command(x).areas_m2, rtol=1e-9)


def test_inside_both_knees_only_the_linear_terms_act(params, plant):
    """A hand-worked state: a pure heave with strut rates and compressions inside the knees. The
    passive-like and stiffening terms are silent, so each strut's demand is the linear terms'
    c_rel s_dot - c_h z_b' + c_g v_w (no roll: s_dot_roll = theta' = 0), bounded."""
    p = with_overrides(_with_knees(params, 0.5, 0.05), {"control.kh_passive_scale": 7.0,
                                                        "control.kh_deflection_stiffness": 4.0e6})
    ctl = KneeHybridController(p, plant)
    # body up 4 mm at 0.2 m/s, both wheels still: compression -4 mm and rate -0.2 m/s per strut
    x = np.array([0.0, 0.0, 0.0, 0.0, 0.004, 0.2, 0.0, 0.0])
    e_l, e_r, sd_l, sd_r = strut_kinematics(x, plant.c)
    assert sd_l == pytest.approx(sd_r) and abs(sd_l) < 0.5 and abs(e_l) < 0.05
    c = p.control
    assert p.vehicle.body_mass == c.kh_reference_mass  # mu = 1 in the shipped config
    linear = c.kh_relative_damping * sd_l - c.kh_heave_skyhook * 0.2
    fs = static_forces(x, plant.c)
    dfs = fs[0] - 0.5 * p.vehicle.body_mass * p.vehicle.gravity
    expect = min(max(dfs + linear, -c.kh_force_rebound), c.kh_force_compression) - dfs
    assert ctl.desired_forces(x) == pytest.approx((expect, expect), rel=1e-12, abs=1e-9)
    # the same state beyond the rate knee: the passive-like term adds beta k(A_nom) w |w|, w = s_dot + 0.5
    p2 = with_overrides(p, {"control.kh_passive_knee": 0.05})
    w = sd_l + 0.05
    extra = 7.0 * hy.damping_coefficient(p.valve.nominal_orifice_area, sd_l, plant.c) * w * abs(w)
    expect2 = min(max(dfs + linear + extra, -c.kh_force_rebound), c.kh_force_compression) - dfs
    assert KneeHybridController(p2, plant).desired_forces(x)[0] == pytest.approx(expect2, rel=1e-12, abs=1e-9)
    assert extra < -1.0  # rebound: the term pulls the strut back (it did something)


@pytest.mark.parametrize("scale_factor", [0.1, 1.0, 5.0])
def test_dissipative_and_within_limits(params, plant, scale_factor):
    ctl = KneeHybridController(params, plant)
    va = params.valve
    for x in _random_states(300, seed=23, scale_factor=scale_factor):
        cmd = ctl.command(x)
        assert not cmd.fallback
        _, _, sd_l, sd_r = strut_kinematics(x, plant.c)
        for area, sd, u in zip(cmd.areas_m2, (sd_l, sd_r), cmd.u, strict=True):
            assert va.orifice_area_min <= area <= va.orifice_area_max
            fd = hy.damping_force(area, sd, plant.c)
            assert fd * sd >= 0.0 and u * sd >= 0.0 and math.isfinite(u)


BAD_VALUES = [("control.kh_passive_knee", -0.1), ("control.kh_stroke_knee", 2.0), ("control.kh_heave_skyhook", -1.0),
              ("control.kh_force_rebound", 0.0), ("control.kh_reference_mass", 0.0),
              ("control.kh_mass_exponent", 4.0)]


@pytest.mark.parametrize(("key", "value"), BAD_VALUES)
def test_bad_values_are_refused_naming_the_key(params, key, value):
    with pytest.raises(ConfigError, match=key.split(".")[1]):
        with_overrides(params, {key: value})


@pytest.mark.ros
def test_ros_param_set_of_a_gain_is_applied_from_the_next_state_and_a_bad_one_refused(tmp_path):
    """`ros2 param set /controller control.kh_heave_skyhook 200000.0` mid-run: every command after it
    is the law with the new gain, every one before it the old one (recomputed offline from the
    recorded states); a knee out of its range is refused and changes nothing."""
    bag = tmp_path / "kh_gain_change"
    nodes = {s.name: s.parameters for s in graph_spec("iso8608:C:1", "knee_hybrid", "lockstep", 600.0, bag)}
    new_gain = 2.0e5
    assert load_params().control.kh_heave_skyhook != new_gain
    with Graph(nodes, next_domain()) as g:
        g.wait_sim_time(0.5)
        bad = g.probe("set-param", "/controller", "control.kh_passive_knee", json.dumps(-0.5))
        assert not bad["successful"] and "kh_passive_knee" in bad["reason"]
        ok = g.probe("set-param", "/controller", "control.kh_heave_skyhook", json.dumps(new_gain))
        assert ok["successful"], ok
        g.wait_event(lambda e: e["name"] == "susp_ros: controller configuration" and "kh_heave_skyhook" in e
                     and float(e["kh_heave_skyhook"]) == new_gain)
        g.wait_sim_time(g.sim_time() + 0.5)
        g.procs["plant"].send_signal(signal.SIGINT)
        assert g.procs["plant"].wait(timeout=20) == 0
        g.procs["recorder"].send_signal(signal.SIGINT)
        assert g.procs["recorder"].wait(timeout=20) == 0
    recorded = read_bag(bag)
    states = {stamp_ns(m.msg): joint_state_to_state(m.msg) for m in recorded[tp.JOINT_STATES.name]}
    commands = [(stamp_ns(m.msg), orifice_from_msg(m.msg)[0]) for m in recorded[tp.ORIFICE_COMMAND.name]]
    old = make_controller("knee_hybrid", load_params())
    new = make_controller("knee_hybrid", with_overrides(load_params(), {"control.kh_heave_skyhook": new_gain}))
    kinds = []
    for ns, areas in commands:
        x = states[ns]
        a_old, a_new = old.command(x).areas_m2, new.command(x).areas_m2
        if a_old == a_new:
            continue  # both laws agree here (e.g. both at a limit): says nothing
        assert areas in (a_old, a_new), ns
        kinds.append(areas == a_new)
    switch = kinds.index(True)
    assert switch > 100 and all(kinds[switch:]) and not any(kinds[:switch]), "commands mix old and new gain"
    assert len(kinds) - switch > 100
