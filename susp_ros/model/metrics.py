"""Ride and handling metrics of a run (docs/model.md section 9).

Pure functions on arrays: RMS, peak, the paper's "mean of the impacts'
maxima", the ISO 2631-1 Wk frequency weighting, and ``compute_metrics``,
which turns a run's logged series into the numbers of the paper's Tables 2
and 3 plus the project's extras.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "SERIES_KEYS",
    "compute_metrics",
    "dynamic_tire_loads",
    "max_mean_of_impacts",
    "peak",
    "rms",
    "wk_filter",
    "wk_weighted_rms",
]

#: Arrays ``compute_metrics`` needs, one row per control period.
SERIES_KEYS = (
    "t",
    "z_lw",
    "z_rw",
    "z_b",
    "theta",
    "ddz_b",
    "ddtheta",
    "s_l",
    "s_r",
    "z_lr",
    "z_rr",
)

# ISO 2631-1:1997 Annex A (also ISO 8041 Table), weighting Wk: band limits
# f1, f2 (Q = 1/sqrt 2), a-v transition f3, f4, Q4, upward step f5, Q5,
# f6, Q6, gain K. Frequencies in Hz.
_WK_F1, _WK_F2 = 0.4, 100.0
_WK_F3, _WK_F4, _WK_Q4 = 12.5, 12.5, 0.63
_WK_F5, _WK_Q5, _WK_F6, _WK_Q6 = 2.37, 0.91, 3.35, 0.91
_WK_K = 1.0
#: Lowest sampling rate wk_filter accepts: keeps the 100 Hz band limit at
#: most a quarter of the sampling rate, where the bilinear map stays close.
WK_MIN_FS_HZ = 4.0 * _WK_F2
#: Lowest sampling rate wk_weighted_rms takes (interpolating up to WK_MIN_FS_HZ): the
#: lowest control rate of the model (params.SimParams.control_rate).
MIN_SIGNAL_FS_HZ = 200.0


def _as_1d(name: str, x: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def rms(x: ArrayLike) -> float:
    """Root mean square of a non-empty 1-D array.

    Parameters
    ----------
    x : array_like
        Samples (finite).

    Returns
    -------
    float
        ``sqrt(mean(x²))``, in the unit of ``x``.
    """
    arr = _as_1d("x", x)
    return float(np.sqrt(np.mean(arr * arr)))


def peak(x: ArrayLike) -> float:
    """Largest absolute value, ``max |x|``, of a non-empty 1-D array."""
    return float(np.max(np.abs(_as_1d("x", x))))


def max_mean_of_impacts(t: ArrayLike, x: ArrayLike, impact_starts_s: Sequence[float]) -> float:
    """Mean over impacts of the peak |x| in each impact's window (docs/model.md section 9).

    The window of an impact runs from its start time to the next impact's
    start (exclusive), the last one to the end of the run. This is the
    paper's "maximum" for the ``different_time`` situation.

    Parameters
    ----------
    t : array_like
        Sample times, s, increasing.
    x : array_like
        Samples, same length as ``t``.
    impact_starts_s : sequence of float
        Impact start times, s; sorted and de-duplicated here; starts after the
        last sample are dropped. None left gives the plain ``peak(x)``.

    Returns
    -------
    float
        Mean of the windows' peaks of |x|.

    Raises
    ------
    ValueError
        If lengths differ, ``t`` is not increasing, or a window holds no sample.
    """
    tt = _as_1d("t", t)
    xx = _as_1d("x", x)
    if tt.size != xx.size:
        raise ValueError(f"t and x must have equal length, got {tt.size} and {xx.size}")
    if tt.size > 1 and np.any(np.diff(tt) <= 0.0):
        raise ValueError("t must be strictly increasing")
    starts = np.unique(np.asarray(list(impact_starts_s), dtype=float))
    if not np.all(np.isfinite(starts)):
        raise ValueError("impact_starts_s must be finite")
    if tt.size:  # impacts after the end of a shortened run have no window
        starts = starts[starts <= tt[-1]]
    if starts.size == 0:
        return peak(xx)
    ends = np.append(starts[1:], np.inf)
    peaks = []
    for lo, hi in zip(starts, ends, strict=True):
        window = (tt >= lo) & (tt < hi)
        if not np.any(window):
            raise ValueError(f"impact_starts_s: no sample of t in the window starting at {lo} s")
        peaks.append(np.max(np.abs(xx[window])))
    return float(np.mean(peaks))


def _prewarp(f_hz: float, fs_hz: float) -> float:
    """Analog angular frequency that the bilinear map sends to ``f_hz``."""
    return 2.0 * fs_hz * math.tan(math.pi * f_hz / fs_hz)


def _wk_analog_sections(fs_hz: float) -> list[tuple[list[float], list[float]]]:
    """Wk as four analog biquads (b, a), s-polynomials highest power first.

    Each section's characteristic frequencies are prewarped for the bilinear map at ``fs_hz``.
    """

    def w(f: float) -> float:
        return _prewarp(f, fs_hz)

    w1, w2, w3, w4 = w(_WK_F1), w(_WK_F2), w(_WK_F3), w(_WK_F4)
    w5, w6 = w(_WK_F5), w(_WK_F6)
    q_band = 1.0 / math.sqrt(2.0)
    high_pass = ([1.0, 0.0, 0.0], [1.0, w1 / q_band, w1**2])
    low_pass = ([0.0, 0.0, w2**2], [1.0, w2 / q_band, w2**2])
    # (1 + s/w3) / (1 + s/(Q4 w4) + s²/w4²), scaled to a monic denominator.
    transition = ([0.0, w4**2 / w3, w4**2], [1.0, w4 / _WK_Q4, w4**2])
    # (s² + s w5/Q5 + w5²) / (s² + s w6/Q6 + w6²): the upward step, gain
    # (f5/f6)² ≈ 0.5 at low frequency rising to 1 above f6.
    upward_step = ([1.0, w5 / _WK_Q5, w5**2], [1.0, w6 / _WK_Q6, w6**2])
    return [high_pass, low_pass, transition, upward_step]


def wk_filter(fs_hz: float) -> NDArray[np.float64]:
    """Digital ISO 2631-1:1997 Wk frequency weighting, as second-order sections.

    The four analog sections of ISO 2631-1 Annex A (band-limiting high-pass
    f1 = 0.4 Hz and low-pass f2 = 100 Hz with Q = 1/√2; acceleration-velocity
    transition f3 = f4 = 12.5 Hz, Q4 = 0.63; upward step f5 = 2.37 Hz,
    Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91; gain K = 1) are each mapped with the
    bilinear transform, every characteristic frequency prewarped so the
    section's corners land where the standard puts them. At fs = 1000 Hz the
    magnitude stays within 0.7 % of the analog Wk from 0.1 to 63 Hz and
    1.5 % at 80 Hz (the standard's band ends at 80 Hz); at higher fs it is
    closer still.

    Parameters
    ----------
    fs_hz : float
        Sampling rate, Hz (≥ 400, so that the 100 Hz band limit is well
        below Nyquist).

    Returns
    -------
    ndarray, shape (4, 6)
        Second-order sections for ``scipy.signal.sosfilt``.

    References
    ----------
    ISO 2631-1:1997, Mechanical vibration and shock — Evaluation of human
    exposure to whole-body vibration — Part 1, Annex A and Table 3.
    """
    try:
        fs_hz = float(fs_hz)
    except (TypeError, ValueError):
        raise ValueError(f"fs_hz must be a real number, got {fs_hz!r}") from None
    if not math.isfinite(fs_hz) or fs_hz < WK_MIN_FS_HZ:
        raise ValueError(f"fs_hz must be >= {WK_MIN_FS_HZ:g} Hz, got {fs_hz!r}")
    from scipy import signal  # (imported here: about 0.9 s, which a refused command line need not pay)

    sections = []
    for b, a in _wk_analog_sections(fs_hz):
        bz, az = signal.bilinear(b, a, fs=fs_hz)
        bz = np.concatenate((np.zeros(3 - bz.size), bz))
        sections.append(np.concatenate((bz / az[0], az / az[0])))
    sos = np.array(sections)
    sos[0, :3] *= _WK_K
    return sos


def wk_weighted_rms(acc: ArrayLike, fs_hz: float) -> float:
    """Wk-weighted RMS of a vertical acceleration (ISO 2631-1 eq. 1 with Wk).

    The signal is filtered causally from rest (zero initial filter state:
    runs start at equilibrium, where the acceleration is 0), then the RMS
    is taken over the whole record.

    Parameters
    ----------
    acc : array_like
        Acceleration samples, m/s², uniformly sampled at ``fs_hz``.
    fs_hz : float
        Sampling rate, Hz: at least ``MIN_SIGNAL_FS_HZ``. Below ``WK_MIN_FS_HZ`` the record
        is first interpolated linearly onto the next integer multiple of ``fs_hz`` that
        ``wk_filter`` takes (measured against 1 kHz records of the same sines: within 1 % up to fs/20, 3 % up to
        fs/10; the held controller and the body's response put little above that).

    Returns
    -------
    float
        Weighted RMS acceleration a_w, m/s².
    """
    from scipy import signal

    arr = _as_1d("acc", acc)
    fs_hz = float(fs_hz)
    if math.isfinite(fs_hz) and MIN_SIGNAL_FS_HZ <= fs_hz < WK_MIN_FS_HZ and arr.size > 1:
        # Below the filter's own rate: interpolate linearly onto an integer multiple of fs that
        # it takes, and weight that (content above fs/2 is not in the record either way).
        m = math.ceil(WK_MIN_FS_HZ / fs_hz)
        fine = np.interp(np.arange((arr.size - 1) * m + 1) / m, np.arange(arr.size), arr)
        return rms(signal.sosfilt(wk_filter(fs_hz * m), fine))
    return rms(signal.sosfilt(wk_filter(fs_hz), arr))


def _lift_off_intervals(below: NDArray[np.bool_]) -> int:
    """Number of separate runs of True samples in ``below`` (a tire load < 0)."""
    return int(below[0]) + int(np.count_nonzero(below[1:] & ~below[:-1]))


def dynamic_tire_loads(
    z_road: ArrayLike,
    z_wheel: ArrayLike,
    *,
    static_tire_load_n: float,
    tire_stiffness_n_per_m: float,
    tire_contact: str = "linear",
) -> NDArray[np.float64]:
    """The dynamic tire load K_t·(z_r − z_w) [N], elementwise, as :func:`compute_metrics` counts it:
    with the ``unilateral`` tire no less than minus the static load (the tire does not pull).

    ``z_road`` and ``z_wheel`` are road and wheel heights [m] of equal shape (one tire, or both
    stacked). ValueError names the argument that breaks its rule.
    """
    if tire_contact not in ("linear", "unilateral"):
        raise ValueError(f"tire_contact must be linear or unilateral, got {tire_contact!r}")
    static_load = _positive("static_tire_load_n", static_tire_load_n)
    k_t = _positive("tire_stiffness_n_per_m", tire_stiffness_n_per_m)
    dyn = k_t * (np.asarray(z_road, dtype=float) - np.asarray(z_wheel, dtype=float))
    if tire_contact == "unilateral":
        dyn = np.maximum(dyn, -static_load)
    return dyn


def compute_metrics(
    series: Mapping[str, ArrayLike],
    *,
    dt_s: float,
    impact_starts_s: Sequence[float],
    static_tire_load_n: float,
    tire_stiffness_n_per_m: float,
    stroke_limit_m: float,
    tire_contact: str = "linear",
) -> dict[str, object]:
    """Metrics of one run (docs/model.md section 9).

    Parameters
    ----------
    series : mapping of str to array_like
        Equal-length 1-D arrays, one row per control period, keys
        ``SERIES_KEYS``: ``t`` (s, uniform step ``dt_s``), wheel positions
        ``z_lw, z_rw`` (m), body heave ``z_b`` (m) and roll ``theta`` (rad),
        all from static equilibrium; ``ddz_b`` (m/s²), ``ddtheta`` (rad/s²);
        strut compressions ``s_l, s_r`` (m, from equilibrium); road heights
        ``z_lr, z_rr`` (m, absolute, 0 = flat road).
    dt_s : float
        Control period, s (> 0); the Wk filter runs at 1/dt_s.
    impact_starts_s : sequence of float
        Impact start times, s (``road.impact_starts_s``); empty for random roads.
    static_tire_load_n : float
        Static load on one tire, N (> 0).
    tire_stiffness_n_per_m : float
        Tire stiffness K_t, N/m (> 0).
    stroke_limit_m : float
        Strut stroke limit from equilibrium, m (> 0).
    tire_contact : str
        ``linear`` (the tire also pulls) or ``unilateral`` (``vehicle.tire_contact``: the tire load
        is max(0, static + K_t·(z_r − z_w)), and the dynamic load is that minus the static load).

    Returns
    -------
    dict
        ``body_displacement`` (z_b), ``body_acceleration`` (ddz_b),
        ``roll_angle`` (theta), ``roll_acceleration`` (ddtheta),
        ``suspension_deflection`` (0.5·(s_l + s_r)): each
        ``{'rms', 'max', 'max_mean_of_impacts'}`` with ``max`` the peak |x|
        of the whole run. Extras: ``wk_rms_body_acceleration`` (m/s²);
        ``dynamic_tire_load_rms_ratio`` ``{'left', 'right', 'max'}``, RMS of
        K_t·(z_r − z_w) over the static tire load; ``peak_strut_travel_ratio``,
        max(|s_l|, |s_r|) over the stroke limit; ``wheel_lift_off_count``,
        separate intervals with total tire load (static + dynamic) < 0,
        summed over both tires; ``min_tire_load_n``, the least total tire
        load of either tire (with the linear tire negative when a wheel
        has left the road, with the unilateral tire >= 0). Unilateral only:
        ``lift_off_time_s`` ``{'left', 'right'}``, the time each wheel was
        off the road (samples with static + K_t·(z_r − z_w) < 0, times dt_s).

    Raises
    ------
    ValueError
        Naming the key of a missing series or one of unequal length, or the
        argument that breaks its rule.
    """
    arrays: dict[str, NDArray[np.float64]] = {}
    for key in SERIES_KEYS:
        if key not in series:
            raise ValueError(f"series is missing key {key!r}")
        arrays[key] = _as_1d(f"series[{key!r}]", series[key])
    n = arrays["t"].size
    for key in SERIES_KEYS:
        if arrays[key].size != n:
            raise ValueError(f"series[{key!r}] has length {arrays[key].size}, series['t'] has {n}")
    if tire_contact not in ("linear", "unilateral"):
        raise ValueError(f"tire_contact must be linear or unilateral, got {tire_contact!r}")
    dt_s = _positive("dt_s", dt_s)
    static_load = _positive("static_tire_load_n", static_tire_load_n)
    k_t = _positive("tire_stiffness_n_per_m", tire_stiffness_n_per_m)
    stroke = _positive("stroke_limit_m", stroke_limit_m)
    t = arrays["t"]
    if n > 1 and not np.allclose(np.diff(t), dt_s, rtol=1e-6, atol=1e-9 * dt_s):
        raise ValueError("series['t'] must be uniformly spaced by dt_s")

    signals = {
        "body_displacement": arrays["z_b"],
        "body_acceleration": arrays["ddz_b"],
        "roll_angle": arrays["theta"],
        "roll_acceleration": arrays["ddtheta"],
        "suspension_deflection": 0.5 * (arrays["s_l"] + arrays["s_r"]),
    }
    result: dict[str, object] = {
        name: {
            "rms": rms(x),
            "max": peak(x),
            "max_mean_of_impacts": max_mean_of_impacts(t, x, impact_starts_s),
        }
        for name, x in signals.items()
    }
    result["wk_rms_body_acceleration"] = wk_weighted_rms(arrays["ddz_b"], 1.0 / dt_s)

    # lift-off: the total load the linear tire would carry (in tension when < 0)
    off_l = static_load + k_t * (arrays["z_lr"] - arrays["z_lw"]) < 0.0
    off_r = static_load + k_t * (arrays["z_rr"] - arrays["z_rw"]) < 0.0
    tire = {"static_tire_load_n": static_load, "tire_stiffness_n_per_m": k_t, "tire_contact": tire_contact}
    dyn_l = dynamic_tire_loads(arrays["z_lr"], arrays["z_lw"], **tire)
    dyn_r = dynamic_tire_loads(arrays["z_rr"], arrays["z_rw"], **tire)
    ratio_l, ratio_r = rms(dyn_l) / static_load, rms(dyn_r) / static_load
    result["dynamic_tire_load_rms_ratio"] = {
        "left": ratio_l,
        "right": ratio_r,
        "max": max(ratio_l, ratio_r),
    }
    result["peak_strut_travel_ratio"] = max(peak(arrays["s_l"]), peak(arrays["s_r"])) / stroke
    load_l, load_r = static_load + dyn_l, static_load + dyn_r
    result["wheel_lift_off_count"] = _lift_off_intervals(off_l) + _lift_off_intervals(off_r)
    result["min_tire_load_n"] = float(min(load_l.min(), load_r.min()))
    if tire_contact == "unilateral":
        result["lift_off_time_s"] = {
            "left": float(np.count_nonzero(off_l) * dt_s),
            "right": float(np.count_nonzero(off_r) * dt_s),
        }
    return result


def _positive(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return value
