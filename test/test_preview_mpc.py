"""preview_mpc (susp_ros/control/preview_mpc.py): the QP solver against scipy's bounded least squares,
the Wk filter's state space against sosfilt, the kernel against a plain-Python transcription (its own
discretization, prediction by simulation, sosfilt's filter state, scipy's solver), its no-preview
form, causality through the offline engine, its keys' rules and its per-command time."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import scipy.signal
from scipy.optimize import lsq_linear

from susp_ros.control import CONTROLLERS, ROS_CONTROLLERS, kernels, make_controller
from susp_ros.control.baselines import physical_linear_model
from susp_ros.control.knee_hybrid import KneeHybridController
from susp_ros.control.preview_mpc import (
    AT_HIGH,
    AT_LOW,
    FIXED,
    FREE,
    TUNING_SPACE,
    PreviewMpcController,
    block_lengths,
    box_qp,
    wk_state_space,
)
from susp_ros.engine.simulate import simulate
from susp_ros.model.hydraulics import damping_force
from susp_ros.model.layout import DTHETA, DZ_B, DZ_LW, DZ_RW, THETA, Z_B, Z_LW, Z_RW
from susp_ros.model.metrics import wk_filter
from susp_ros.model.params import ConfigError, load_params, with_overrides
from susp_ros.model.plant import Plant, strut_kinematics
from susp_ros.model.road import BumpRoad
from susp_ros.model.scenarios import make_road


@pytest.fixture(scope="module")
def params():
    return load_params()


def test_listed_with_the_other_laws_and_run_by_the_ros_graph(params):
    assert "preview_mpc" in CONTROLLERS and "preview_mpc" in ROS_CONTROLLERS
    law = make_controller("preview_mpc", params)
    assert law.road_ahead_periods == round(params.control.mpc_horizon / params.control_period_s) > 0


def test_block_lengths():
    assert block_lengths(100, 8) == (1, 1, 2, 4, 8, 16, 32, 36)
    assert block_lengths(100, 3) == (1, 1, 98)
    assert block_lengths(5, 8) == (1, 1, 2, 1)
    assert block_lengths(1, 8) == (1,)
    assert block_lengths(40, 1) == (40,)
    for n in range(1, 60):
        for b in range(1, 10):
            assert sum(block_lengths(n, b)) == n and len(block_lengths(n, b)) <= b


def test_wk_state_space_is_the_sosfilt_filter(params):
    A, b, c, d = wk_state_space(params.control_period_s)
    a = np.random.default_rng(1).normal(size=600)
    w = np.zeros(A.shape[0])
    ours = np.empty_like(a)
    for k, ak in enumerate(a):
        ours[k] = c @ w + d * ak
        w = A @ w + b * ak
    ref = scipy.signal.sosfilt(wk_filter(1.0 / params.control_period_s), a)
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("seed", range(12))
def test_box_qp_is_the_bounded_least_squares_optimum(seed):
    """0.5 x'Hx + g'x over a box, H = M'M: the minimiser of |M x + M H^-1 g|^2 (scipy's bvls), from a
    random start and a random (often wrong) active set, with some variables fixed (lo == hi)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 20))
    M = rng.normal(size=(n + 5, n)) * rng.uniform(0.1, 10.0, size=n)
    H = M.T @ M
    g = rng.normal(size=n) * 20.0
    lo = rng.uniform(-2.0, 0.0, size=n)
    hi = lo + rng.uniform(0.0, 3.0, size=n)
    fixed = rng.random(n) < 0.15
    hi[fixed] = lo[fixed]
    target = -M @ np.linalg.solve(H, g)  # M'(M x - target) = H x + g
    free = ~fixed
    ref = lo.copy()  # bvls on the variables that are not fixed
    rhs = target - M[:, fixed] @ lo[fixed]
    ref[free] = lsq_linear(M[:, free], rhs, bounds=(lo[free], hi[free]), method="bvls", tol=1e-15).x
    x = rng.uniform(-3.0, 3.0, size=n)
    state = rng.choice([FREE, AT_LOW, AT_HIGH], size=n).astype(np.int64)
    iters = box_qp(H, g, lo, hi, x, state, 10 * n)
    assert iters > 0
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * (1.0 + np.max(np.abs(ref))))
    assert np.all(x >= lo) and np.all(x <= hi)
    assert np.all(state[fixed] == FIXED)
    grad = H @ x + g  # KKT: the multipliers of the bounds have the right sign
    tol = 1e-9 * (np.max(np.abs(g)) + np.max(np.abs(H @ x)))
    assert np.all(np.abs(grad[state == FREE]) <= tol)
    assert np.all(grad[state == AT_LOW] >= -tol) and np.all(grad[state == AT_HIGH] <= tol)


class _Transcription:
    """preview_mpc written out in plain Python from docs/model.md ("Preview MPC"): its own
    discretization (scipy's cont2discrete), the predictions by simulating the sampled model (Wk filter
    by sosfilt with its own state), the QP as bounded least squares (scipy's bvls)."""

    def __init__(self, params):
        self.params, ctl = params, params.control
        plant = Plant(params)
        self.c, self.kp = plant.c, kernels.pack_controller_constants(params)
        T = self.T = params.control_period_s
        v = params.vehicle
        A, B = physical_linear_model(plant)
        E = np.zeros((8, 2))
        E[DZ_LW, 0] = E[DZ_RW, 1] = v.tire_stiffness / v.wheel_mass
        Phi, BE, *_ = scipy.signal.cont2discrete((A, np.hstack([B, E]), np.eye(8), np.zeros((8, 4))), T, "zoh")
        self.Phi, self.Gam, self.Ew = Phi, BE[:, :2], BE[:, 2:]
        self.ca, self.da = A[DZ_B], B[DZ_B]
        self.sos = wk_filter(1.0 / T)
        self.zi0 = np.zeros((self.sos.shape[0], 2))
        self.n = int(round(ctl.mpc_horizon / T))
        self.lengths = block_lengths(self.n, ctl.mpc_blocks)
        self.block = np.repeat(np.arange(len(self.lengths)), self.lengths)
        self.f0 = params.static_tire_load_n
        self.wts = np.sqrt([1.0, ctl.mpc_q_tire, ctl.mpc_q_tire, ctl.mpc_q_travel, ctl.mpc_q_travel])
        self.r = ctl.mpc_force_weight
        tau = params.valve.time_constant
        self.e = math.exp(-T / tau) if tau > 0 and ctl.ph_valve_lead == "first_order" else 0.0
        # the linear maps of the outputs and the rates in (x, filter state, U, w), by unit responses
        nu, nw = 2 * len(self.lengths), 2 * (self.n + 1)
        n_zi = self.zi0.size
        cols = []
        for i in range(8 + n_zi + nu + nw):
            e = np.zeros(8 + n_zi + nu + nw)
            e[i] = 1.0
            cols.append(self._simulate(e[:8], e[8:8 + n_zi].reshape(self.zi0.shape), e[8 + n_zi:8 + n_zi + nu],
                                       e[8 + n_zi + nu:]))
        self.Y = np.column_stack([c[0] for c in cols])
        self.S = np.column_stack([c[1] for c in cols])
        self.split = (8, 8 + n_zi, 8 + n_zi + nu)
        self.zi, self.U, self.last = self.zi0.copy(), np.zeros(nu), None
        self.valve = [params.valve.nominal_orifice_area] * 2
        # the obstacle blend, as docs/model.md's "Preview hybrid" states it
        self.blend_on = ctl.mpc_obstacle_law == "bounded_hybrid"
        self.m = min(max(round(ctl.ph_obstacle_length / (params.road.speed * T)), 1), self.n)
        self.attack = math.inf if ctl.ph_attack_time == 0 else T / ctl.ph_attack_time
        self.release = math.inf if ctl.ph_release_time == 0 else T / ctl.ph_release_time
        self.hold_periods = round(ctl.ph_hold_time / T)
        self.sigma, self.hold = 0.0, 0

    def _simulate(self, x, zi, U, w):
        """Outputs (weighted, period by period) and strut rates over the horizon; U in N."""
        p, a, n = self.params, self.params.vehicle.half_track, self.n
        kt, smax = p.vehicle.tire_stiffness, p.strut.stroke_limit
        zl, zr = w[:n + 1], w[n + 1:]
        x, zi = x.copy(), zi.copy()
        Y, S = [], []
        for j in range(n):
            u = U[2 * self.block[j]:2 * self.block[j] + 2]
            acc = self.ca @ x + self.da @ u
            wk, zi = scipy.signal.sosfilt(self.sos, [acc], zi=zi)
            e_l, e_r = x[Z_LW] - x[Z_B] - a * x[THETA], x[Z_RW] - x[Z_B] + a * x[THETA]
            y = [wk[0], kt * (zl[j] - x[Z_LW]) / self.f0, kt * (zr[j] - x[Z_RW]) / self.f0, e_l / smax, e_r / smax]
            Y.extend(self.wts * np.array(y))
            S.extend([x[DZ_LW] - x[DZ_B] - a * x[DTHETA], x[DZ_RW] - x[DZ_B] + a * x[DTHETA]])
            road = np.array([zl[j] + zl[j + 1], zr[j] + zr[j + 1]]) / 2
            x = self.Phi @ x + self.Gam @ u + self.Ew @ road
        return np.array(Y), np.array(S)

    def command(self, x, zl, zr):
        p, c, kp = self.params, self.c, self.kp
        if self.last is not None:
            acc = self.ca @ self.last[0] + self.da @ self.last[1]
            _, self.zi = scipy.signal.sosfilt(self.sos, [acc], zi=self.zi)
        w = np.concatenate([zl, zr])
        a, b, d = self.split
        base_y = self.Y[:, :a] @ x + self.Y[:, a:b] @ self.zi.ravel() + self.Y[:, d:] @ w
        base_s = self.S[:, :a] @ x + self.S[:, a:b] @ self.zi.ravel() + self.S[:, d:] @ w
        rates = (base_s + self.S[:, b:d] @ (self.U * self.f0)).reshape(-1, 2)
        _, _, sd_l, sd_r = strut_kinematics(x, c)
        lo, hi = [], []
        start = 0
        for k, length in enumerate(self.lengths):
            sds = (sd_l, sd_r) if k == 0 else np.clip(rates[start + length // 2], -p.control.mpc_rate_cap,
                                                      p.control.mpc_rate_cap)
            for side, sd in enumerate(sds):
                f_lo, f_hi = kernels.force_interval(float(sd), c, kp)
                if self.e > 0 and abs(sd) >= kp[kernels.VELOCITY_THRESHOLD]:
                    # the areas a first-order valve reaches from its area now in j periods, j the block's
                    # middle (1 for the first): each bound's force at the strut's rate
                    share = 1 - self.e ** max(start + length // 2, 1)
                    v = self.valve[side]
                    ends = [damping_force(v + (bound - v) * share, float(sd), c)
                            for bound in (p.valve.orifice_area_min, p.valve.orifice_area_max)]
                    f_lo, f_hi = max(f_lo, min(ends)), min(f_hi, max(ends))
                lo.append(f_lo / self.f0)
                hi.append(f_hi / self.f0)
            start += length
        lo, hi = np.array(lo), np.array(hi)
        M = np.vstack([self.Y[:, b:d] * self.f0, np.diag(np.sqrt(self.r * np.repeat(self.lengths, 2)))])
        rhs = -np.concatenate([base_y, np.zeros(len(lo))])
        free = hi > lo
        U = lo.copy()
        U[free] = lsq_linear(M[:, free], rhs - M[:, ~free] @ lo[~free], bounds=(lo[free], hi[free]),
                             method="bvls", tol=1e-15).x
        self.U = U
        forces = U[:2] * self.f0
        if self.blend_on:
            ctl = p.control
            indicator = max(abs(z[j] - z[j - self.m]) for z in (zl, zr) for j in range(self.m, len(zl)))
            target = min(max((indicator - ctl.ph_onset_height) / (ctl.ph_full_height - ctl.ph_onset_height), 0), 1)
            if target >= self.sigma:
                self.sigma, self.hold = min(target, self.sigma + self.attack), self.hold_periods
            elif self.hold > 0:
                self.hold -= 1
            else:
                self.sigma = max(target, self.sigma - self.release)
            if self.sigma > 0:
                bump = kernels.knee_hybrid_forces(x, c, kp, kernels.BH)
                bump = np.array(kernels.inverter_forces(kernels.KIND_KNEE_HYBRID, x, *bump, c, kp))
                forces = (1 - self.sigma) * forces + self.sigma * bump
        areas = list(kernels.areas_for_forces(x, forces[0], forces[1], c, kp))
        applied = list(areas)
        if self.e > 0:
            for i in range(2):
                applied[i] = self.valve[i]
                areas[i] = kernels.clip_area((areas[i] - self.e * self.valve[i]) / (1 - self.e), kp)
                self.valve[i] = areas[i] + (self.valve[i] - areas[i]) * self.e
        self.last = (x.copy(), np.array([damping_force(applied[0], sd_l, c), damping_force(applied[1], sd_r, c)]))
        return tuple(areas)


def _recorded(params, scenario: str, n: int):
    """States and the road ahead of ``n`` periods of a passive run (the road past the run held)."""
    res = simulate(Plant(params), make_controller("passive", params), make_road(params, scenario), n * 1e-3)
    cols = res.columns
    X = np.column_stack([cols[k] for k in ("z_lw", "dz_lw", "z_rw", "dz_rw", "z_b", "dz_b", "theta", "dtheta")])
    ahead = int(round(params.control.mpc_horizon / params.control_period_s)) + 1
    zl = np.concatenate([cols["z_lr"], np.full(ahead, cols["z_lr"][-1])])
    zr = np.concatenate([cols["z_rr"], np.full(ahead, cols["z_rr"][-1])])
    return X, zl, zr, ahead


@pytest.mark.parametrize("tau", [0.0, 0.02])
def test_kernel_equals_a_plain_python_transcription(params, tau):
    """The commands of a sequence of states (a class D road, passive's states) with their road ahead,
    memory carried: the law's areas equal the transcription's."""
    p = with_overrides(params, {"valve.time_constant": tau, "control.mpc_horizon": 0.04, "control.mpc_blocks": 5,
                                "vehicle.body_mass": 9000.0, "road.speed": 20.0})
    X, zl, zr, ahead = _recorded(p, "iso8608:D:1", 300)
    law, ref = PreviewMpcController(p), _Transcription(p)
    assert law.road_ahead_periods + 1 == ahead and ref.lengths == law.design.lengths
    box = (p.valve.orifice_area_min, p.valve.orifice_area_max)
    hard = 0
    for k in range(len(X)):
        ours = law.command(X[k], road_ahead=(zl[k:k + ahead], zr[k:k + ahead])).areas_m2
        theirs = ref.command(X[k], zl[k:k + ahead], zr[k:k + ahead])
        np.testing.assert_allclose(ours, theirs, rtol=1e-7, atol=0)
        hard += sum(a in box for a in ours)
    assert law.unfinished == 0
    assert 0 < hard < 2 * len(X)  # the box bites on some periods, not on all: the test sees both


def test_kernel_equals_the_transcription_through_the_bump_with_its_blend(params):
    """Through the paper's same_time bump (passive's states, 20 ms valve) the obstacle blend rises to 1
    and falls again: the law's areas equal the transcription's, its blend the transcription's."""
    p = with_overrides(params, {"valve.time_constant": 0.02, "control.mpc_horizon": 0.04, "control.mpc_blocks": 5,
                                "control.ph_hold_time": 0.05, "control.ph_release_time": 0.05})
    X, zl, zr, ahead = _recorded(p, "same_time", int(round((p.road.first_bump_time + 0.3) * 1000)))
    law, ref = PreviewMpcController(p), _Transcription(p)
    sigmas = []
    for k in range(int(round((p.road.first_bump_time - 0.1) * 1000)), len(X)):
        ours = law.command(X[k], road_ahead=(zl[k:k + ahead], zr[k:k + ahead])).areas_m2
        theirs = ref.command(X[k], zl[k:k + ahead], zr[k:k + ahead])
        np.testing.assert_allclose(ours, theirs, rtol=1e-7, atol=0)
        assert law.sigma == pytest.approx(ref.sigma, abs=1e-12)
        sigmas.append(law.sigma)
    assert max(sigmas) == 1.0 and 0.0 < min(s for s in sigmas if s > 0) < 1.0 and sigmas[-1] < 1.0


def test_without_the_obstacle_law_the_plan_alone_rides_the_bump(params):
    """``control.mpc_obstacle_law: none``: no blend through the bump, the transcription's plan alone,
    other commands than with the blend."""
    p = with_overrides(params, {"control.mpc_horizon": 0.04, "control.mpc_blocks": 5})
    X, zl, zr, ahead = _recorded(p, "same_time", int(round((p.road.first_bump_time + 0.1) * 1000)))
    plain = with_overrides(p, {"control.mpc_obstacle_law": "none"})
    law, ref, blended = PreviewMpcController(plain), _Transcription(plain), PreviewMpcController(p)
    differ = 0
    for k in range(int(round((p.road.first_bump_time - 0.1) * 1000)), len(X)):
        road = (zl[k:k + ahead], zr[k:k + ahead])
        ours = law.command(X[k], road_ahead=road).areas_m2
        np.testing.assert_allclose(ours, ref.command(X[k], *road), rtol=1e-7, atol=0)
        assert law.sigma == 0.0
        differ += blended.command(X[k], road_ahead=road).areas_m2 != ours
    assert differ > 50


def test_no_preview_form_is_the_law_on_a_zero_road(params):
    """Without a road ahead (none, or one that is not N + 1 finite heights per tire) the law is itself on
    a zero road: the same commands, memory carried over a sequence of states."""
    X, *_ = _recorded(params, "same_time", 200)
    X = X + np.random.default_rng(4).normal(size=X.shape) * 1e-3
    n = PreviewMpcController(params).road_ahead_periods + 1
    zero = (np.zeros(n), np.zeros(n))
    for missing in (None, (np.full(n, np.nan), np.zeros(n)), (np.zeros(n - 1), np.zeros(n - 1))):
        a, b = PreviewMpcController(params), PreviewMpcController(params)
        for x in X:
            assert a.command(x, road_ahead=missing).areas_m2 == b.command(x, road_ahead=zero).areas_m2


def test_causal_through_the_engine(params):
    """A bump placed at t* changes no command at t_k < t* - h (the engine hands the law the road up to
    t_k + h). (At rest every strut rate is below the velocity threshold, where the orifice's one force
    is the nominal area's, so the commands change only once the bump moves the struts.)"""
    plant = Plant(params)
    T = params.control_period_s
    flat = BumpRoad(0.04, 0.4, params.road.speed, 5.0, 5.0)  # the bump after the run
    bump = BumpRoad(0.04, 0.4, params.road.speed, 0.3, 0.3)
    ra = simulate(plant, PreviewMpcController(params, plant), flat, 0.5).columns
    rb = simulate(plant, PreviewMpcController(params, plant), bump, 0.5).columns
    n = PreviewMpcController(params).road_ahead_periods
    k_road = next(k for k in range(500) if bump.heights(k * T)[0] != 0.0)
    k_first = k_road - n
    assert k_first > 10
    for col in ("cmd_area_l", "cmd_area_r"):
        np.testing.assert_array_equal(ra[col][:k_first], rb[col][:k_first])
        assert not np.array_equal(ra[col], rb[col])


def test_closed_loop_is_finite_inside_the_box_and_every_qp_finishes(params):
    p = with_overrides(params, {"valve.time_constant": 0.02})
    law = PreviewMpcController(p)
    res = simulate(Plant(p), law, make_road(p, "iso8608:D:1"), 0.6)
    for col in ("cmd_area_l", "cmd_area_r", "area_l", "area_r"):
        v = res.columns[col]
        assert np.all(np.isfinite(v))
        assert np.all(v >= p.valve.orifice_area_min) and np.all(v <= p.valve.orifice_area_max)
    assert res.error is None and law.unfinished == 0 and law.nonfinite_states == 0


def test_reset_starts_a_run_again(params):
    law = PreviewMpcController(params)
    n = law.road_ahead_periods + 1
    road = (np.linspace(0.0, 0.02, n), np.zeros(n))
    xs = np.random.default_rng(2).normal(size=(20, 8)) * 1e-3
    first = [law.command(x, road_ahead=road).areas_m2 for x in xs]
    law.reset()
    assert [law.command(x, road_ahead=road).areas_m2 for x in xs] == first


@pytest.mark.parametrize("name", ["preview_mpc", "preview_hybrid"])
def test_a_law_rebuilt_for_new_values_goes_on_from_the_running_ones_memory(params, name):
    """The controller node rebuilds a law for a runtime parameter change and hands it the running law's
    memory (``carry_memory``): rebuilt for the same values it answers exactly as the running law would
    have, where a law built afresh does not (the valve model and the filters would start again); for
    other values (a longer horizon) it goes on from that memory, not from a restart."""
    p = with_overrides(params, {"valve.time_constant": 0.02})
    X, zl, zr, _ = _recorded(p, "iso8608:D:1", 160)
    running, twin = make_controller(name, p), make_controller(name, p)

    def ahead(law, k):
        n = getattr(law, "road_ahead_periods", 0) + 1
        return zl[k:k + n], zr[k:k + n]

    for k in range(100):
        running.command(X[k], road_ahead=ahead(running, k))
        twin.command(X[k], road_ahead=ahead(twin, k))
    rebuilt, fresh = make_controller(name, p), make_controller(name, p)
    rebuilt.carry_memory(running)
    same = differ = 0
    for k in range(100, 160):
        a = twin.command(X[k], road_ahead=ahead(twin, k)).areas_m2
        assert rebuilt.command(X[k], road_ahead=ahead(rebuilt, k)).areas_m2 == a
        same += fresh.command(X[k], road_ahead=ahead(fresh, k)).areas_m2 == a
        differ += 1
    assert same < differ  # a fresh law answers otherwise: the memory matters on this run
    longer = with_overrides(p, {"control.mpc_horizon": 0.12, "control.ph_horizon": 0.12})
    carried, restarted = make_controller(name, longer), make_controller(name, longer)
    carried.carry_memory(running)
    assert [carried.command(X[k], road_ahead=ahead(carried, k)).areas_m2 for k in range(100, 160)] != \
        [restarted.command(X[k], road_ahead=ahead(restarted, k)).areas_m2 for k in range(100, 160)]
    other = make_controller("knee_hybrid", p)
    other.carry_memory(running)  # another law's memory is not taken (and nothing fails)


def test_keys_rules(params):
    for key, bad in (("control.mpc_horizon", 0.0), ("control.mpc_horizon", 1.5), ("control.mpc_blocks", 0),
                     ("control.mpc_blocks", 2.5), ("control.mpc_q_tire", -1.0), ("control.mpc_q_travel", -1.0),
                     ("control.mpc_force_weight", 0.0), ("control.mpc_rate_cap", 0.0)):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            with_overrides(params, {key: bad})
    law = PreviewMpcController(with_overrides(params, {"control.mpc_horizon": 0.05, "control.mpc_blocks": 3}))
    assert law.road_ahead_periods == 50 and law.design.lengths == (1, 1, 48)
    for key, lo, hi in TUNING_SPACE:  # tune's search box lies inside the config rules, the shipped value in it
        with_overrides(params, {key: lo})
        with_overrides(params, {key: hi})
        group, name = key.split(".")
        assert lo <= getattr(getattr(params, group), name) <= hi, key


def test_a_non_finite_state_gets_the_passive_command(params):
    law = PreviewMpcController(params)
    cmd = law.command(np.full(8, np.nan))
    assert cmd.fallback and law.nonfinite_states == 1
    assert law.command(np.zeros(8)).areas_m2[0] > 0.0


def test_command_time_against_knee_hybrid(params):
    """One command with the road ahead costs at most 40 times knee_hybrid's compiled command (the floor:
    one call into a kernel), measured interleaved."""
    law, floor = PreviewMpcController(params), KneeHybridController(params)
    n = law.road_ahead_periods + 1
    X, zl, zr, ahead = _recorded(params, "iso8608:C:1", 300)

    def per_call(fn) -> float:
        t0 = time.perf_counter()
        for k, x in enumerate(X):
            fn(k, x)
        return (time.perf_counter() - t0) / len(X)

    def ours(k, x):
        law.command(x, road_ahead=(zl[k:k + n], zr[k:k + n]))

    def knee(k, x):
        floor.command(x)

    per_call(ours)
    per_call(knee)
    best_law, best_floor = np.inf, np.inf
    for _ in range(5):
        law.reset()
        best_law = min(best_law, per_call(ours))
        best_floor = min(best_floor, per_call(knee))
    assert best_law <= 40.0 * best_floor, (best_law, best_floor)
