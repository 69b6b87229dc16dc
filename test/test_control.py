"""Controllers: exact linearization, inverter, semiactive limits, LQR against a direct CARE solution."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from susp_ros.control import CONTROLLERS, kernels, make_controller
from susp_ros.control.fl_lqr import FlLqrController
from susp_ros.control.lqr import (
    INPUT_NAMES,
    OUTPUT_NAMES,
    WeightError,
    cost_matrices,
    is_stabilizing,
    linear_model,
    lqr_gain,
)
from susp_ros.model import hydraulics as hy
from susp_ros.model.layout import slots
from susp_ros.model.params import HYBRID_LAWS, HYBRID_TERMS, KNEES_OFF, with_overrides
from susp_ros.model.plant import strut_kinematics


def _random_states(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = np.array([0.01, 0.3, 0.01, 0.3, 0.01, 0.2, 0.005, 0.1])
    return rng.normal(size=(n, 8)) * scale


def test_ideal_actuator_makes_outputs_follow_nu(params, plant):
    """With the orifice limits removed (the demanded damping force applied as is), the decoupling
    gives z_b'' = nu1 and theta'' = nu2 to round-off."""
    ctl = FlLqrController(params, plant)
    for x in _random_states(50):
        _, _, sd_l, sd_r = strut_kinematics(x, plant.c)
        assert abs(sd_l) > 1e-6 and abs(sd_r) > 1e-6
        nu = ctl.virtual_inputs(x)
        acc = plant.derivative_with_damping(x, ctl.force_demand(x), (0.0, 0.0))
        assert acc[5] == pytest.approx(nu[0], rel=1e-10, abs=1e-9)
        assert acc[7] == pytest.approx(nu[1], rel=1e-10, abs=1e-9)


def test_decoupling_matches_paper_matrix_form(params, plant):
    """Per-strut force demands equal u = A(x)^-1 (nu - b(x)) of docs/model.md 4 where A(x) is regular."""
    ctl = FlLqrController(params, plant)
    v = params.vehicle
    for x in _random_states(20, seed=2):
        e_l, e_r, sd_l, sd_r = strut_kinematics(x, plant.c)
        fs_l, fs_r = hy.spring_forces(e_l + plant.eq.compression_m, e_r + plant.eq.compression_m, plant.c)[2:]
        b = np.array([(fs_l + fs_r) / v.body_mass - v.gravity, v.half_track * (fs_l - fs_r) / v.roll_inertia])
        a_mat = np.array(
            [
                [sd_l**2 / v.body_mass, sd_r**2 / v.body_mass],
                [v.half_track * sd_l**2 / v.roll_inertia, -v.half_track * sd_r**2 / v.roll_inertia],
            ]
        )
        u = np.linalg.solve(a_mat, ctl.virtual_inputs(x) - b)
        fd = ctl.force_demand(x)
        assert fd[0] == pytest.approx(u[0] * sd_l**2, rel=1e-7)
        assert fd[1] == pytest.approx(u[1] * sd_r**2, rel=1e-7)


def test_inverter_round_trips_area_k_area(params, plant):
    ctl = FlLqrController(params, plant)
    for sd in (-0.3, -0.02, 0.01, 0.25):
        for area in np.geomspace(params.valve.orifice_area_min, params.valve.orifice_area_max, 9):
            force = hy.damping_force(area, sd, plant.c)
            assert ctl.area_for_force(force, sd) == pytest.approx(area, rel=1e-9)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_every_controller_is_dissipative_and_within_limits(params, plant, name):
    ctl = make_controller(name, params, plant)
    va = params.valve
    for x in _random_states(300, seed=3):
        cmd = ctl.command(x)
        _, _, sd_l, sd_r = strut_kinematics(x, plant.c)
        for area, sd, u in zip(cmd.areas_m2, (sd_l, sd_r), cmd.u, strict=True):
            assert va.orifice_area_min <= area <= va.orifice_area_max
            fd = hy.damping_force(area, sd, plant.c)
            assert fd * sd >= 0.0
            assert u * sd >= 0.0 and math.isfinite(u)
            k_lo = hy.damping_coefficient(va.orifice_area_max, sd, plant.c)
            k_hi = hy.damping_coefficient(va.orifice_area_min, sd, plant.c)
            assert k_lo * (1 - 1e-12) <= abs(u) <= k_hi * (1 + 1e-12)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_near_zero_strut_speed_no_nan_or_out_of_range(params, plant, name):
    ctl = make_controller(name, params, plant)
    va = params.valve
    for tiny in (0.0, 1e-15, -1e-12, 1e-9, 5e-5, -5e-5):
        x = np.array([0.001, tiny, -0.001, -tiny, 0.0005, 0.0, 0.0002, 0.0])
        cmd = ctl.command(x)
        for area, u in zip(cmd.areas_m2, cmd.u, strict=True):
            assert math.isfinite(area) and math.isfinite(u)
            assert va.orifice_area_min <= area <= va.orifice_area_max


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_nonfinite_state_gets_passive_command_and_is_counted(params, plant, name):
    ctl = make_controller(name, params, plant)
    for bad in (np.nan, np.inf, -np.inf):
        x = np.zeros(8)
        x[3] = bad
        cmd = ctl.command(x)
        assert cmd.fallback
        assert cmd.areas_m2 == (params.valve.nominal_orifice_area,) * 2
        assert all(math.isfinite(u) for u in cmd.u)
    assert ctl.command(np.zeros(7)).fallback
    assert ctl.nonfinite_states == 4


def test_lqr_gain_matches_direct_care(params):
    ctl = params.control
    K = lqr_gain(params, ctl.q, ctl.r, ctl.epsilon)
    A, B, Q, R, N = cost_matrices(params, ctl.q, ctl.r, ctl.epsilon)
    P = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    K_ref = np.linalg.solve(R, B.T @ P + N.T)
    np.testing.assert_allclose(K, K_ref, rtol=1e-6, atol=1e-9 * np.abs(K_ref).max())
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)


def test_linear_model_is_the_decoupled_plant(params, plant):
    """A x + B nu equals the nonlinear plant under the ideal decoupling, for small states."""
    A, B, C, D = linear_model(params)
    ctl = FlLqrController(params, plant)
    for x in _random_states(10, seed=5) * 1e-3:
        nu = ctl.virtual_inputs(x)
        nonlinear = plant.derivative_with_damping(x, ctl.force_demand(x), (0.0, 0.0))
        np.testing.assert_allclose(nonlinear, A @ x + B @ nu, rtol=1e-6, atol=1e-9)


def test_linear_model_outputs_are_the_named_quantities(params, plant):
    """C x + D nu is (z_b, theta, mean deflection, wheel accelerations) of OUTPUT_NAMES, the wheel
    accelerations those of the nonlinear plant under the decoupling, for small states."""
    A, B, C, D = linear_model(params)
    assert C.shape == (len(OUTPUT_NAMES), 8) and B.shape == (8, len(INPUT_NAMES)) and D.shape == (5, 2)
    ctl = FlLqrController(params, plant)
    for x in _random_states(10, seed=6) * 1e-3:
        nu = ctl.virtual_inputs(x)
        xdot = plant.derivative_with_damping(x, ctl.force_demand(x), (0.0, 0.0))
        z_lw, z_rw, z_b, theta = x[0], x[2], x[4], x[6]
        want = (z_b, theta, 0.5 * (z_lw + z_rw) - z_b, xdot[1], xdot[3])
        np.testing.assert_allclose(C @ x + D @ nu, want, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize(
    "q,r",
    [
        ([1.0, 1.0, 1.0, 1.0], [1.0, 1.0]),
        ([1.0, 1.0, 1.0, 1.0, 1.0], [1.0]),
        ([-1.0, 1.0, 1.0, 1.0, 1.0], [1.0, 1.0]),
        ([1.0, 1.0, 1.0, 1.0, 1.0], [0.0, 1.0]),
        ([1.0, 1.0, np.nan, 1.0, 1.0], [1.0, 1.0]),
    ],
)
def test_bad_weights_are_refused_naming_them(params, q, r):
    with pytest.raises(WeightError) as err:
        lqr_gain(params, q, r, 1e-3)
    assert "weights" in str(err.value) and "\n" not in str(err.value)


def test_unsolvable_riccati_is_refused(params):
    """epsilon = 0 with zero wheel weights leaves the wheel-hop mode undamped and unseen (docs/model.md 5)."""
    with pytest.raises(WeightError) as err:
        lqr_gain(params, [1.0, 1.0, 1.0, 0.0, 0.0], [1.0, 1.0], 0.0)
    assert "weights" in str(err.value)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_round_off_on_the_imaginary_axis_is_not_stable(sign):
    """An undamped mode whose real part is round-off (+-1e-16) is unstable whatever the sign."""
    wheel_hop = math.sqrt(3.0e6 / 500.0)
    eig = np.array([-3.0 + 4.0j, -3.0 - 4.0j, sign * 1e-16 + 1j * wheel_hop, sign * 1e-16 - 1j * wheel_hop])
    assert not is_stabilizing(eig)
    assert is_stabilizing(np.array([-3.0 + 4.0j, -3.0 - 4.0j, -0.5]))
    assert not is_stabilizing(np.array([-1.0, np.nan]))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_unsolvable_riccati_is_refused_whatever_the_round_off(params, monkeypatch, sign):
    """The solver's eigenvalues of the unseen wheel-hop mode, with either sign of round-off: refused."""
    import control

    real_lqr = control.lqr

    def lqr_with_round_off(*args):
        K, S, eig = real_lqr(*args)
        eig = np.asarray(eig, dtype=complex).copy()
        near_axis = np.abs(eig.real) < 1e-9 * np.max(np.abs(eig))
        assert np.any(near_axis), "the unseen mode should sit on the imaginary axis"
        eig[near_axis] = sign * 1e-16 + 1j * eig[near_axis].imag
        return K, S, eig

    monkeypatch.setattr(control, "lqr", lqr_with_round_off)
    with pytest.raises(WeightError, match="weights"):
        lqr_gain(params, [1.0, 1.0, 1.0, 0.0, 0.0], [1.0, 1.0], 0.0)


def test_unsolvable_clipped_lqr_riccati_is_refused(params):
    """A body millions of times lighter in roll with stiff weights: scipy's CARE fails; a WeightError
    (one line), not a ValueError."""
    from susp_ros.model.params import with_overrides

    stiff = {"vehicle.roll_inertia": 1e-3, "control.q": [5.67603e9, 2.42269e7, 6.61164e9, 4.13225, 4.13225],
             "control.r": [1.0, 63.0485]}
    with pytest.raises(WeightError, match="clipped_lqr: .*Riccati equation not solvable"):
        make_controller("clipped_lqr", with_overrides(params, stiff))


def test_unknown_controller_name_is_an_input_error(params):
    from susp_ros.errors import InputError

    for name in ("lqr", "", None, ["fl_lqr"]):
        with pytest.raises(InputError, match="must be one of"):
            make_controller(name, params)


def test_set_weights_keeps_old_gain_on_error(params, plant):
    ctl = FlLqrController(params, plant)
    before = ctl.gain.copy()
    with pytest.raises(WeightError):
        ctl.set_weights([-1, 1, 1, 1, 1], [1, 1])
    np.testing.assert_array_equal(ctl.gain, before)
    ctl.set_weights([2e6, 1e6, 1e5, 1.0, 1.0], [1.0, 1.0])
    assert not np.array_equal(ctl.gain, before)


def test_slots_number_a_names_tuple_and_refuse_a_name_given_twice():
    assert slots(("a", "b", "c")) == {"a": 0, "b": 1, "c": 2}
    with pytest.raises(ValueError, match="given twice: b"):
        slots(("a", "b", "c", "b"))


# a law that reads the road ahead (preview_lqr) runs in the Python loop: no compiled-loop kernel
@pytest.mark.parametrize("name", [n for n in CONTROLLERS if not hasattr(CONTROLLERS[n], "road_ahead_periods")])
def test_each_law_runs_the_kernel_kind_of_its_name(params, plant, name):
    kernel = make_controller(name, params, plant).kernel
    assert kernel is not None and kernels.KIND_NAMES[kernel.kind] == name


def test_controller_constants_hold_the_named_parameters(params):
    """Every slot of kp holds the value of its name; changing one hybrid law key moves its slot alone."""
    kp = kernels.pack_controller_constants(params)
    va, ctl = params.valve, params.control
    assert kp.shape == (len(kernels.KP_NAMES),)
    assert (kp[kernels.AREA_MIN], kp[kernels.AREA_MAX], kp[kernels.AREA_NOMINAL]) == (
        va.orifice_area_min, va.orifice_area_max, va.nominal_orifice_area)
    assert (kp[kernels.SKYHOOK_GAIN], kp[kernels.SHADD_ALPHA], kp[kernels.HEAVE_PRIORITY]) == (
        ctl.skyhook_gain, ctl.shadd_alpha, ctl.heave_priority)
    assert kp[kernels.K_HARD_OPEN] == pytest.approx(
        0.5 * va.oil_density * params.annulus_area**3
        / (va.orifice_cd * va.orifice_area_min + va.check_valve_cd * va.check_valve_area) ** 2, rel=1e-12)
    for law, prefix in HYBRID_LAWS.items():
        for term in HYBRID_TERMS:
            key = f"{prefix}_{term}"
            slot = kernels.KP[key]
            if hasattr(ctl, key):
                assert kp[slot] == getattr(ctl, key), key
                moved = kernels.pack_controller_constants(
                    with_overrides(params, {f"control.{key}": getattr(ctl, key) * 1.25 + 0.01}))
                assert np.flatnonzero(moved != kp).tolist() == [slot], key
            else:  # bounded_hybrid: the knee law with its knees off, mu = 1
                assert law == "bounded_hybrid" and kp[slot] == KNEES_OFF[term], key
