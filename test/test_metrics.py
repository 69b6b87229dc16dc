"""Metrics (docs/model.md section 9): RMS/peak, impact windows, ISO 2631-1 Wk, compute_metrics."""

import numpy as np
import pytest
from scipy import signal

from susp_ros.model.metrics import (
    SERIES_KEYS,
    compute_metrics,
    max_mean_of_impacts,
    peak,
    rms,
    wk_filter,
    wk_weighted_rms,
)

# ISO 2631-1:1997 Table 3, Wk weighting factors (x1000) at the nominal
# one-third-octave frequencies, 0.5 ... 80 Hz (the standard's band).
ISO2631_WK_TABLE = {
    0.5: 418, 0.63: 459, 0.8: 477, 1.0: 482, 1.25: 484, 1.6: 494, 2.0: 531,
    2.5: 631, 3.15: 804, 4.0: 967, 5.0: 1039, 6.3: 1054, 8.0: 1036, 10.0: 988,
    12.5: 902, 16.0: 768, 20.0: 636, 25.0: 513, 31.5: 405, 40.0: 314,
    50.0: 246, 63.0: 186, 80.0: 132,
}


def test_rms_of_sinusoid_is_amplitude_over_sqrt2():
    t = np.arange(0, 10.0, 1e-3)  # whole number of periods
    assert rms(3.0 * np.sin(2 * np.pi * 2.0 * t)) == pytest.approx(3.0 / np.sqrt(2), rel=1e-9)
    assert rms([2.0, -2.0]) == 2.0


def test_peak_is_max_abs():
    assert peak([1.0, -4.0, 3.0]) == 4.0


def test_rms_and_peak_reject_empty():
    with pytest.raises(ValueError, match="x"):
        rms([])
    with pytest.raises(ValueError, match="x"):
        peak(np.zeros((2, 2)))


def test_max_mean_of_impacts_hand_built():
    t = np.arange(0, 3.0, 0.1)
    x = np.zeros_like(t)
    x[3] = 0.2  # before the first impact: ignored
    x[7] = -1.0  # first window [0.5, 1.5)
    x[14] = 0.5  # still first window (t = 1.4)
    x[20] = 3.0  # second window [1.5, end)
    assert max_mean_of_impacts(t, x, [0.5, 1.5]) == pytest.approx((1.0 + 3.0) / 2)
    assert max_mean_of_impacts(t, x, [1.5, 0.5, 0.5]) == pytest.approx(2.0)  # sorted, de-duplicated
    assert max_mean_of_impacts(t, x, [0.5]) == pytest.approx(3.0)
    assert max_mean_of_impacts(t, x, []) == 3.0


def test_max_mean_of_impacts_errors():
    t = np.arange(0, 1.0, 0.1)
    with pytest.raises(ValueError, match="equal length"):
        max_mean_of_impacts(t, t[:-1], [0.5])
    # an impact after the end of a (shortened) run has no window and is dropped
    assert max_mean_of_impacts(t, t, [5.0]) == pytest.approx(0.9)
    assert max_mean_of_impacts(t, t, [0.25, 5.0]) == pytest.approx(0.9)
    with pytest.raises(ValueError, match="impact_starts_s"):  # a window with no sample inside the run
        max_mean_of_impacts(t, t, [0.51, 0.52])


def _weighting_by_sine(f_hz, fs_hz=1000.0):
    """RMS(out)/RMS(in) of a steady sinusoid through the discrete Wk filter."""
    settle_s = max(20.0, 10.0 / f_hz)  # the 0.4 Hz high-pass settles in a few seconds
    periods = max(10, int(np.ceil(5.0 * f_hz)))
    t = np.arange(0, settle_s + periods / f_hz, 1 / fs_hz)
    x = np.sin(2 * np.pi * f_hz * t)
    y = signal.sosfilt(wk_filter(fs_hz), x)
    n_tail = int(round(periods / f_hz * fs_hz))
    return rms(y[-n_tail:]) / rms(x[-n_tail:])


@pytest.mark.parametrize("f_hz, factor", sorted(ISO2631_WK_TABLE.items()))
def test_wk_matches_iso2631_table3(f_hz, factor):
    assert _weighting_by_sine(f_hz) == pytest.approx(factor / 1000, rel=0.02)


@pytest.mark.parametrize("f_hz", [1.0, 4.0, 8.0, 16.0, 63.0])
def test_wk_frequency_response_at_2khz(f_hz):
    _, h = signal.sosfreqz(wk_filter(2000.0), worN=[f_hz], fs=2000.0)
    assert abs(h[0]) == pytest.approx(ISO2631_WK_TABLE[f_hz] / 1000, rel=0.01)


def test_wk_weighted_rms_of_sinusoid():
    fs = 1000.0
    t = np.arange(0, 60.0, 1 / fs)
    acc = 2.0 * np.sin(2 * np.pi * 5.0 * t)
    # Whole-record RMS includes a short start transient: within 1 %.
    assert wk_weighted_rms(acc, fs) == pytest.approx(2.0 / np.sqrt(2) * 1.039, rel=0.01)


@pytest.mark.parametrize("fs_hz", [200.0, 250.0, 300.0])
def test_wk_weighted_rms_below_the_filter_rate(fs_hz):
    """Records at a control rate under 400 Hz: the same Wk RMS as a 1 kHz record of the same
    signal, to 1 % up to fs/20 and 3 % up to fs/10 (interpolated up to the filter's rate)."""
    for f_hz, rel in ((1.0, 0.01), (4.0, 0.01), (fs_hz / 20, 0.01), (fs_hz / 10, 0.03)):
        ref = wk_weighted_rms(np.sin(2 * np.pi * f_hz * np.arange(0, 30.0, 1e-3)), 1000.0)
        low = wk_weighted_rms(np.sin(2 * np.pi * f_hz * np.arange(0, 30.0, 1 / fs_hz)), fs_hz)
        assert low == pytest.approx(ref, rel=rel)
        assert ref == pytest.approx(_weighting_by_sine(f_hz) / np.sqrt(2), rel=0.02)  # the filter itself
    with pytest.raises(ValueError, match="fs_hz"):
        wk_weighted_rms(np.zeros(10), 150.0)


def test_wk_filter_rejects_low_rate():
    with pytest.raises(ValueError, match="fs_hz"):
        wk_filter(100.0)
    with pytest.raises(ValueError, match="fs_hz"):
        wk_weighted_rms(np.zeros(10), float("nan"))


# --- compute_metrics ---------------------------------------------------------

DT = 1e-3
KT = 200_000.0
STATIC = 3000.0
STROKE = 0.05


def _series(n=2000):
    t = np.arange(n) * DT
    s = {key: np.zeros(n) for key in SERIES_KEYS}
    s["t"] = t
    return s


def _metrics(series, starts=(0.5, 1.5)):
    return compute_metrics(
        series,
        dt_s=DT,
        impact_starts_s=starts,
        static_tire_load_n=STATIC,
        tire_stiffness_n_per_m=KT,
        stroke_limit_m=STROKE,
    )


def test_compute_metrics_hand_built():
    s = _series()
    t = s["t"]
    s["z_b"] = 0.01 * np.sin(2 * np.pi * 2.0 * t)  # whole periods in 2 s
    s["theta"][700] = 0.004  # first window [0.5, 1.5)
    s["theta"][1600] = -0.002  # second window
    s["s_l"] = np.full_like(t, 0.02)
    s["s_r"] = np.full_like(t, -0.01)
    s["z_lr"] = np.full_like(t, 0.003)  # left tire compressed 3 mm more: +600 N dynamic
    m = _metrics(s)
    assert m["body_displacement"]["rms"] == pytest.approx(0.01 / np.sqrt(2), rel=1e-9)
    assert m["body_displacement"]["max"] == pytest.approx(0.01, rel=1e-6)
    assert m["roll_angle"]["max"] == pytest.approx(0.004)
    assert m["roll_angle"]["max_mean_of_impacts"] == pytest.approx(0.003)
    assert m["suspension_deflection"]["rms"] == pytest.approx(0.005)
    assert m["peak_strut_travel_ratio"] == pytest.approx(0.02 / STROKE)
    assert m["dynamic_tire_load_rms_ratio"]["left"] == pytest.approx(600.0 / STATIC)
    assert m["dynamic_tire_load_rms_ratio"]["right"] == 0.0
    assert m["dynamic_tire_load_rms_ratio"]["max"] == pytest.approx(600.0 / STATIC)
    assert m["wheel_lift_off_count"] == 0
    assert m["min_tire_load_n"] == pytest.approx(STATIC)
    assert m["wk_rms_body_acceleration"] == 0.0
    for name in ("body_displacement", "body_acceleration", "roll_angle", "roll_acceleration", "suspension_deflection"):
        assert set(m[name]) == {"rms", "max", "max_mean_of_impacts"}


def test_wheel_lift_off_counts_separate_intervals():
    s = _series()
    lift = STATIC / KT  # wheel this far above the road: zero load
    s["z_lw"][100:110] = 2 * lift  # interval 1 (left)
    s["z_lw"][200:201] = 2 * lift  # interval 2 (left, one sample)
    s["z_lw"][300:310] = lift  # exactly zero load: not a lift-off
    s["z_rw"][1990:] = 1.5 * lift  # interval 3 (right), running to the end
    m = _metrics(s)
    assert m["wheel_lift_off_count"] == 3
    assert m["min_tire_load_n"] == pytest.approx(-STATIC)


def test_compute_metrics_missing_key_and_length_mismatch():
    s = _series()
    del s["ddtheta"]
    with pytest.raises(ValueError, match="ddtheta"):
        _metrics(s)
    s = _series()
    s["z_rr"] = s["z_rr"][:-1]
    with pytest.raises(ValueError, match="z_rr"):
        _metrics(s)
    with pytest.raises(ValueError, match="stroke_limit_m"):
        compute_metrics(
            _series(), dt_s=DT, impact_starts_s=(), static_tire_load_n=STATIC,
            tire_stiffness_n_per_m=KT, stroke_limit_m=0.0,
        )
    with pytest.raises(ValueError, match="dt_s"):
        compute_metrics(
            _series(), dt_s=2 * DT, impact_starts_s=(), static_tire_load_n=STATIC,
            tire_stiffness_n_per_m=KT, stroke_limit_m=STROKE,
        )
