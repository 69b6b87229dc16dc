"""Road inputs (docs/model.md section 8): bump shape and timing, ISO 8608 spectrum, parsing."""

import math

import numpy as np
import pytest
from scipy import signal

from susp_ros.errors import InputError
from susp_ros.model.road import (
    MAX_OBSTACLE_HEIGHT_M,
    MAX_SEED,
    MAX_SPEED_MPS,
    BumpRoad,
    Iso8608Road,
    Road,
    StepRoad,
    parse_scenario,
    sine_bump,
)

H, L, V = 0.04, 0.4, 10.0
BUMP = {"speed_mps": V, "bump_height_m": H, "bump_length_m": L}


# --- sine bump ---------------------------------------------------------------


def test_sine_bump_peak_is_height_at_half_length():
    assert sine_bump(L / 2, H, L) == pytest.approx(H, abs=1e-15)
    assert sine_bump(L / 4, H, L) == pytest.approx(H / 2, abs=1e-15)


def test_sine_bump_zero_at_and_outside_ends_and_vectorized():
    xi = np.array([-1.0, -1e-9, 0.0, L, L + 1e-9, 3.0])
    z = sine_bump(xi, H, L)
    assert isinstance(z, np.ndarray) and z.shape == xi.shape
    np.testing.assert_allclose(z, 0.0, atol=1e-18)
    assert isinstance(sine_bump(0.1, H, L), float)


def test_sine_bump_rejects_bad_length():
    with pytest.raises(ValueError, match="length_m"):
        sine_bump(0.1, H, 0.0)


def test_bump_timing_per_wheel_different_time():
    road = parse_scenario("different_time", **BUMP)
    t_half = L / (2 * V)  # time from bump start to crest
    z_l, z_r = road.heights(0.5 + t_half)
    assert z_l == pytest.approx(H) and z_r == 0.0
    z_l, z_r = road.heights(1.5 + t_half)
    assert z_l == 0.0 and z_r == pytest.approx(H)
    # Before either bump and after both: flat.
    z_l, z_r = road.heights(np.array([0.0, 0.49, 1.0, 1.6]))
    np.testing.assert_allclose(z_l, 0.0, atol=1e-18)
    np.testing.assert_allclose(z_r, [0.0, 0.0, 0.0, 0.0], atol=1e-18)
    assert road.impact_starts_s == (0.5, 1.5)


def test_bump_same_time_both_wheels_together():
    road = parse_scenario("same_time", **BUMP)
    t = np.linspace(0, 2, 2001)
    z_l, z_r = road.heights(t)
    np.testing.assert_array_equal(z_l, z_r)
    assert t[np.argmax(z_l)] == pytest.approx(0.5 + L / (2 * V), abs=1e-3)
    assert road.impact_starts_s == (0.5,)
    assert isinstance(road, Road)


def test_bump_road_validates():
    with pytest.raises(ValueError, match="speed_mps"):
        BumpRoad(H, L, 0.0, 0.5, 0.5)
    with pytest.raises(ValueError, match="left_start_s"):
        BumpRoad(H, L, V, -1.0, 0.5)


# --- step --------------------------------------------------------------------


def test_step_ideal_and_ramp_and_left_only():
    step = parse_scenario("step:0.05", **BUMP)
    assert isinstance(step, StepRoad)
    assert step.heights(0.4999) == (0.0, 0.0)
    assert step.heights(0.5) == (0.05, 0.05)
    assert step.impact_starts_s == (0.5,)
    ramp = StepRoad(0.05, 0.5, V, ramp_m=0.1)
    assert ramp.heights(0.5 + 0.005)[0] == pytest.approx(0.025)  # half the ramp (0.05 m at 10 m/s)
    assert ramp.heights(0.6)[0] == pytest.approx(0.05)
    left = parse_scenario("step:-0.03:left", **BUMP)
    assert left.heights(1.0) == (-0.03, 0.0)


# --- ISO 8608 ----------------------------------------------------------------


def gd_iso(class_index: int, n):
    """ISO 8608 class centre PSD, written out from the standard: Gd(n0)·(n/n0)^-2."""
    return 16e-6 * 4.0**class_index * (np.asarray(n) / 0.1) ** -2


def test_iso8608_psd_matches_gd_in_octave_bands():
    road = Iso8608Road("C", seed=11, speed_mps=1.0)
    dx = 0.05
    x = 10.0 + np.arange(0, 3000.0, dx)  # past the fade-in
    z_l, z_r = road.profile(x)
    for z in (z_l, z_r):
        n, pxx = signal.welch(z, fs=1 / dx, nperseg=2**14, detrend=False)
        for lo in (0.025, 0.05, 0.1, 0.2, 0.4, 0.8):
            band = (n >= lo) & (n < 2 * lo)
            estimated = np.sum(pxx[band]) * (n[1] - n[0])
            expected = 16e-6 * 4**2 * 0.1**2 * (1 / lo - 1 / (2 * lo))  # integral of Gd over [lo, 2lo]
            assert estimated == pytest.approx(expected, rel=0.1), lo
    # And pointwise on a smoothed spectrum at a few frequencies (lines spread by the window).
    n, pxx = signal.welch(z_l, fs=1 / dx, nperseg=2**13, detrend=False)
    for n_check in (0.1, 0.3, 1.0):
        sel = (n > n_check / 1.3) & (n < n_check * 1.3)
        ratio = np.mean(pxx[sel] / gd_iso(2, n[sel]))
        assert ratio == pytest.approx(1.0, rel=0.3), n_check


def test_iso8608_total_variance_is_integral_of_gd():
    road = Iso8608Road("A", seed=1, speed_mps=1.0)
    x = 10.0 + np.arange(0, 3000.0, 0.15)
    z_l, _ = road.profile(x)
    expected = 16e-6 * 0.1**2 * (1 / 0.011 - 1 / 2.83)
    assert np.var(z_l) == pytest.approx(expected, rel=0.15)


def test_iso8608_class_scaling_four_per_class():
    x = np.linspace(6.0, 500.0, 5000)
    base, _ = Iso8608Road("A", 5, 1.0).profile(x)
    for k, cls in enumerate("ABCDEFGH"):
        z, _ = Iso8608Road(cls.lower(), 5, 1.0).profile(x)
        np.testing.assert_allclose(z, base * 2.0**k, rtol=1e-12, atol=1e-15)  # PSD x4 -> amplitude x2
        assert Iso8608Road(cls, 5, 1.0).gd_n0_m3 == pytest.approx(16e-6 * 4**k)


def test_iso8608_seed_determinism():
    t = np.linspace(0, 5, 501)
    a = Iso8608Road("D", 3, 15.0).heights(t)
    b = Iso8608Road("D", 3, 15.0).heights(t)
    c = Iso8608Road("D", 4, 15.0).heights(t)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0])


def test_iso8608_fade_in_starts_flat():
    road = Iso8608Road("E", 2, 10.0)  # fade over 5 m = 0.5 s
    assert road.heights(0.0) == (0.0, 0.0)
    z_l, _ = road.heights(np.array([1e-4, 2e-4]))
    assert np.all(np.abs(z_l) < 1e-6)  # raised cosine: value and slope 0 at the start
    z_l_full, _ = Iso8608Road("E", 2, 10.0, fade_in_m=0.0).heights(np.array([0.7, 2.0]))
    np.testing.assert_allclose(road.heights(np.array([0.7, 2.0]))[0], z_l_full)


def _corr(a, b):
    return float(np.corrcoef(a, b)[0, 1])


def test_iso8608_coherence_extremes():
    x = 10.0 + np.arange(0, 1000.0, 0.15)
    ident = Iso8608Road("C", 9, 1.0, tracks="identical").profile(x)
    np.testing.assert_array_equal(ident[0], ident[1])
    c1 = Iso8608Road("C", 9, 1.0, tracks=1.0).profile(x)
    np.testing.assert_array_equal(c1[1], ident[1])
    indep = Iso8608Road("C", 9, 1.0, tracks="independent").profile(x)
    c0 = Iso8608Road("C", 9, 1.0, tracks=0.0).profile(x)
    np.testing.assert_array_equal(c0[1], indep[1])
    np.testing.assert_array_equal(indep[0], ident[0])  # left track does not depend on tracks
    # Independent tracks: correlation near 0, averaged over seeds; c = 0.6: near 0.6.
    seeds = range(8)
    r0 = np.mean([_corr(*Iso8608Road("C", s, 1.0).profile(x)) for s in seeds])
    r6 = np.mean([_corr(*Iso8608Road("C", s, 1.0, tracks=0.6).profile(x)) for s in seeds])
    assert abs(r0) < 0.12
    assert r6 == pytest.approx(0.6, abs=0.12)


def test_iso8608_linear_spacing_variance():
    road = Iso8608Road("B", 1, 1.0, spacing="linear", n_components=1000)
    x = 10.0 + np.arange(0, 3000.0, 0.15)
    expected = 64e-6 * 0.1**2 * (1 / 0.011 - 1 / 2.83)
    assert np.var(road.profile(x)[0]) == pytest.approx(expected, rel=0.2)


def test_iso8608_scalar_matches_grid():
    """One time after the other, as the road node asks (its cost per call: bench engine.road_scalar_us)."""
    road = Iso8608Road("C", 7, 20.0)
    t = np.arange(0.0, 10.0, 1e-3)
    z_l, z_r = road.heights_on_grid(t)
    scalar = [road.heights(float(ti)) for ti in t]
    np.testing.assert_allclose(np.array(scalar), np.column_stack((z_l, z_r)), rtol=1e-9, atol=1e-15)
    assert isinstance(scalar[0][0], float)
    assert road.impact_starts_s == ()


def test_iso8608_validates():
    with pytest.raises(ValueError, match="road_class"):
        Iso8608Road("Z", 1, 10.0)
    with pytest.raises(ValueError, match="seed"):
        Iso8608Road("A", -1, 10.0)
    with pytest.raises(ValueError, match="tracks"):
        Iso8608Road("A", 1, 10.0, tracks=1.5)
    with pytest.raises(ValueError, match="tracks"):
        Iso8608Road("A", 1, 10.0, tracks="same")
    with pytest.raises(ValueError, match="n_max_cycles_per_m"):
        Iso8608Road("A", 1, 10.0, n_min_cycles_per_m=3.0)
    with pytest.raises(ValueError, match="spacing"):
        Iso8608Road("A", 1, 10.0, spacing="cubic")


# --- parse_scenario ----------------------------------------------------------


def test_parse_iso8608_forms():
    road = parse_scenario("iso8608:c:42", **BUMP)
    assert isinstance(road, Iso8608Road)
    assert (road.road_class, road.seed, road.tracks, road.speed_mps) == ("C", 42, "independent", V)
    assert parse_scenario("iso8608:H:0:identical", **BUMP).coherence == 1.0
    assert parse_scenario("iso8608:B:3:0.25", **BUMP).coherence == 0.25


def test_parse_custom_start_times():
    road = parse_scenario("different_time", left_start_s=0.2, right_start_s_different=0.9, **BUMP)
    assert road.impact_starts_s == (0.2, 0.9)
    assert parse_scenario("same_time", same_start_s=1.0, **BUMP).impact_starts_s == (1.0,)


@pytest.mark.parametrize(
    "spec",
    [
        "",
        "sametime",
        "same_time:1",
        "iso8608",
        "iso8608:C",
        "iso8608:I:1",
        "iso8608:CC:1",
        "iso8608:C:-1",
        "iso8608:C:1.5",
        "iso8608:C:1:2.0",
        "iso8608:C:1:maybe",
        "step",
        "step:high",
        "step:nan",
        "step:0.1:right",
        "step:5",  # higher than a crane tire's radius (MAX_OBSTACLE_HEIGHT_M)
        "step:-0.51:left",
        "step:1e400",
        "iso8608:C:²",  # a Unicode digit is not a seed
        "iso8608:C:9223372036854775808",  # 2^63: more than a ROS integer parameter holds
        "iso8608:C:1:nan",
        "iso8608:C:1:-0.1",
    ],
)
def test_parse_rejects_bad_specs_in_one_line(spec):
    with pytest.raises(InputError) as err:  # an InputError is a ValueError
        parse_scenario(spec, **BUMP)
    message = str(err.value)
    assert "\n" not in message
    assert repr(spec) in message
    for form in ("same_time", "different_time", "iso8608:", "step:"):
        assert form in message


def test_heights_of_array_time_have_the_time_shape():
    for road in (parse_scenario(s, **BUMP) for s in ("same_time", "step:0.1", "iso8608:A:1")):
        z_l, z_r = road.heights(np.zeros((3, 4)) + 1.0)
        assert np.shape(z_l) == (3, 4) and np.shape(z_r) == (3, 4)
        assert not math.isnan(float(np.sum(z_l)))


def test_iso8608_fast_uniform_grid_equals_direct_sum():
    """The evenly spaced fast path (block recurrence) agrees with the direct sum per sample."""
    road = Iso8608Road("D", 11, 12.0, tracks=0.5)
    t = np.arange(30001) * 1e-3  # 30 s at 1 kHz: evenly spaced, takes the fast path
    zl, zr = road.heights_on_grid(t)
    pick = np.r_[0:150, 12345:12400, 29900:30001]
    direct = np.array([road.heights(float(x)) for x in t[pick]])
    np.testing.assert_allclose(zl[pick], direct[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(zr[pick], direct[:, 1], rtol=0, atol=1e-12)
    uneven = np.sort(np.random.default_rng(0).uniform(0, 30, 500))  # the general path
    ul, ur = road.heights_on_grid(uneven)
    direct = np.array([road.heights(float(x)) for x in uneven])
    np.testing.assert_allclose(ul, direct[:, 0], rtol=0, atol=1e-12)
    assert np.std(zl) > 1e-3


def test_limits_of_user_input():
    # the limits themselves are accepted
    assert parse_scenario(f"step:{MAX_OBSTACLE_HEIGHT_M}", **BUMP).height_m == MAX_OBSTACLE_HEIGHT_M
    assert parse_scenario(f"step:-{MAX_OBSTACLE_HEIGHT_M}:left", **BUMP).left_only
    assert parse_scenario(f"iso8608:A:{MAX_SEED}", **BUMP).seed == MAX_SEED
    assert parse_scenario("iso8608:A:" + "0" * 5000 + "7", **BUMP).seed == 7  # leading zeros: no int() limit
    long_spec = "step:" + "x" * 1000
    with pytest.raises(InputError) as err:
        parse_scenario(long_spec, **BUMP)
    assert len(str(err.value)) < 400  # a long spec is shown cut short
    # the road classes check them too, for callers that build roads directly
    for build, match in (
        (lambda: StepRoad(0.6, 0.5, V), "height_m"),
        (lambda: BumpRoad(-0.6, L, V, 0.5, 0.5), "height_m"),
        (lambda: BumpRoad(H, L, MAX_SPEED_MPS * 1.01, 0.5, 0.5), "speed_mps"),
        (lambda: Iso8608Road("C", MAX_SEED + 1, V), "seed"),
        (lambda: Iso8608Road("C", 1, 0.0), "speed_mps"),
        (lambda: StepRoad(0.1, 0.5, V, ramp_m=-1.0), "ramp_m"),
        (lambda: BumpRoad(H, L, V, 0.5, float("nan")), "right_start_s"),
        (lambda: BumpRoad(H, 10**400, V, 0.5, 0.5), "length_m"),
    ):
        with pytest.raises(InputError, match=match):
            build()
