"""A recorded run, from its bag alone: its label, its columns, its control period and its metrics.

:func:`read_run` reads what a bag holds (:class:`RecordedRun`); :func:`run_metrics_of` computes
its metrics with the model the runs used; :func:`bag_run` does both, in the form the report
takes. The control period is the rate the plant recorded (``control_rate`` of the label), not
the rate of a params file.

A lock-step bag holds every view in every period: its metrics are the offline engine's
(:func:`susp_ros.engine.experiment.run_metrics`). A realtime bag holds the state every period
and the other views at the plant's telemetry rate: each metric is computed from the topic that
holds its quantity, at the rate that topic was recorded at (:func:`metrics_at_their_rates`),
and a metric that needs a higher rate than the bag holds is unavailable (``None``, the reason
in ``metrics["unavailable"]``).

Every run's metrics carry what its bag holds: ``status`` (the label's: ``complete``,
``interrupted at t=...``, ``recovered, <n> chunks lost``) and ``coverage`` (:class:`Coverage`:
the sim time the state covers, the periods, the ranges it lacks up to the requested duration).
A bag that does not hold its whole run (reported with ``--allow-incomplete``) gives the metrics of
the periods it holds, and a metric that needs what is missing is unavailable: the mean of the
impacts' maxima when an impact's window is not held whole, the Wk-weighted RMS across a gap.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from susp_ros.bag.labels import COMPLETE, recorded_label, seconds_text
from susp_ros.bag.reader import Bag, BagError, read_bag
from susp_ros.bag.series import Columns, RecordedSeries, read_series
from susp_ros.engine.experiment import run_metrics
from susp_ros.engine.period import RunResult
from susp_ros.model.metrics import WK_MIN_FS_HZ, max_mean_of_impacts, peak, rms, wk_weighted_rms
from susp_ros.model.params import Params
from susp_ros.model.scenarios import make_road
from susp_ros.wire.conventions import FOREIGN_KEY


@dataclass(frozen=True)
class Coverage:
    """What a bag's state holds of its run: the sim time [s] of its first and last period, the
    periods, the duration asked (None when the label does not say it) and the sim-time ranges
    [s] (first and last missing period) it lacks, between its first and last stamp and after
    its last one up to the duration asked."""

    status: str
    first_s: float | None
    last_s: float | None
    periods: int
    requested_s: float | None
    missing_s: list[tuple[float, float]] = field(default_factory=list)

    @property
    def whole(self) -> bool:
        """Every period of the run asked for, from t = 0, and the status complete."""
        return self.status == COMPLETE and not self.missing_s and self.first_s == 0.0

    @property
    def gaps(self) -> list[tuple[float, float]]:
        """The missing ranges between the first and the last period held."""
        return [(a, b) for a, b in self.missing_s if self.last_s is not None and b < self.last_s]

    def holds(self, start_s: float, stop_s: float) -> bool:
        """Whether every period of [start_s, stop_s) is held."""
        if self.first_s is None or self.last_s is None or start_s < self.first_s - 1e-12:
            return False
        if stop_s > self.last_s + 1e-12 and (self.requested_s is None or self.last_s < self.requested_s - 1e-12):
            return False
        return not any(a < stop_s and b >= start_s for a, b in self.missing_s)

    def as_json(self) -> dict:
        return {"first_s": self.first_s, "last_s": self.last_s, "periods": self.periods,
                "requested_s": self.requested_s, "missing_s": [[a, b] for a, b in self.missing_s]}

    def describe(self) -> str:
        """``status complete: sim time 0-12 s (12001 periods) of the 12 s requested``, and what it lacks."""
        if self.first_s is None:
            return f"status {self.status}: no state recorded"
        text = (f"status {self.status}: sim time {self.first_s:g}-{self.last_s:g} s ({self.periods} periods)"
                + (f" of the {self.requested_s:g} s requested" if self.requested_s is not None else ""))
        if self.missing_s:
            text += "; missing " + ", ".join(f"{a:g}-{b:g} s" for a, b in self.missing_s)
        return text


def coverage_of(label: dict[str, str], stamps: list[int], period_ns: int) -> Coverage:
    """The :class:`Coverage` of a state with header stamps ``stamps`` [ns] at the control period
    ``period_ns``; ``label``: the bag's (its status, its ``duration_requested``). A label without
    a status (an older recorder, another tool) is ``complete`` when nothing is missing, else
    ``incomplete``, and so is a ``complete`` one whose state ends before the duration asked (a
    file cut after the recorder closed it)."""
    distinct = np.unique(np.asarray(stamps, dtype=np.int64))
    try:
        requested_s = float(label["duration_requested"])
        requested_ns = int(round(requested_s * 1e9 / period_ns)) * period_ns
        if not math.isfinite(requested_s) or requested_s <= 0:
            raise ValueError
    except (KeyError, ValueError):
        requested_s, requested_ns = None, None
    missing: list[tuple[float, float]] = []
    if distinct.size:
        if distinct[0] > 0:
            missing.append((0.0, (int(distinct[0]) - period_ns) / 1e9))
        steps = np.diff(distinct)
        for i in np.flatnonzero(steps > period_ns):
            missing.append(((int(distinct[i]) + period_ns) / 1e9, (int(distinct[i + 1]) - period_ns) / 1e9))
    cut = requested_ns is not None and (not distinct.size or int(distinct[-1]) < requested_ns)
    if cut and distinct.size:
        missing.append(((int(distinct[-1]) + period_ns) / 1e9, requested_ns / 1e9))
    status = label.get("status") or (COMPLETE if distinct.size and not missing else "incomplete")
    if status == COMPLETE and cut:  # the recorder finished the run, but the file no longer holds its end
        status = "incomplete"
    return Coverage(status=status, first_s=float(distinct[0]) / 1e9 if distinct.size else None,
                    last_s=float(distinct[-1]) / 1e9 if distinct.size else None, periods=int(distinct.size),
                    requested_s=requested_s, missing_s=missing)


@dataclass(frozen=True)
class RecordedRun:
    """What one bag holds, read back: where it is, its label (custom_data), the columns of its
    periods (:func:`susp_ros.bag.series.bag_columns`) and the control period it ran at [s]."""

    path: Path
    bag: Bag
    label: dict[str, str]
    columns: Columns
    period_s: float
    series: RecordedSeries | None = None
    coverage: Coverage | None = None

    @property
    def period_ns(self) -> int:
        """The control period [ns] as the plant steps it (t_k = k * period_ns)."""
        return int(round(self.period_s * 1e9))

    @property
    def at_their_rates(self) -> bool:
        """Whether the views were recorded at other rates than the state (a realtime bag)."""
        return bool(self.columns.times)

    @property
    def mode(self) -> str:
        return self.label.get("mode", "unknown mode")

    @property
    def scenario(self) -> str:
        return self.label["scenario"]

    @property
    def controller(self) -> str:
        return self.label["controller"]


def recorded_period_s(label: dict[str, str], where: str | os.PathLike[str]) -> float:
    """The control period [s] of a run labelled ``label``: 1 / its ``control_rate`` [Hz].

    Raises
    ------
    BagError
        The label names no control rate, or not a finite rate > 0 (one line naming ``where``).
    """
    text = label.get("control_rate")
    if text is None:
        raise BagError(f"{where}: the bag does not say its control rate (no control_rate in metadata.yaml "
                       "custom_data, no plant configuration recorded)")
    try:
        rate = float(text)
    except ValueError:
        rate = math.nan
    if not math.isfinite(rate) or rate <= 0.0:
        raise BagError(f"{where}: control_rate {text!r} in metadata.yaml custom_data is not a rate > 0 [Hz]")
    return 1.0 / rate


def read_run(bag_dir: str | os.PathLike[str]) -> RecordedRun:
    """The run a bag holds.

    Raises
    ------
    BagError
        The bag cannot be read, its label does not name scenario, controller and control rate,
        or it holds no complete period (one line naming the bag).
    """
    path = Path(bag_dir)
    bag = read_bag(path)
    label = recorded_label(bag)
    missing = [key for key in ("scenario", "controller") if key not in label]
    if missing:
        raise BagError(f"{path}: metadata.yaml custom_data does not name {' and '.join(missing)}")
    period_s = recorded_period_s(label, path)
    series = read_series(bag)
    columns = series.columns() if series.every_period() else series.columns_at_their_rates()
    coverage = coverage_of(label, series.state_stamps, int(round(period_s * 1e9)))
    if not coverage.whole and not columns.times:  # lock-step, cut or with gaps: the periods it holds whole
        keep = np.logical_and.reduce([np.isfinite(v) for v in columns.values()])
        if not np.all(keep):
            columns = Columns({name: v[keep] for name, v in columns.items()})
    return RecordedRun(path=path, bag=bag, label=label, columns=columns, period_s=period_s, series=series,
                       coverage=coverage)


def run_metrics_of(run: RecordedRun, params: Params) -> dict:
    """The metrics of a recorded run (:func:`susp_ros.engine.experiment.run_metrics`), at its
    recorded control period, with the model of ``params``, with the run's ``status`` and
    ``coverage``; a metric that needs what the bag lacks is unavailable (module docstring)."""
    road = make_road(params, run.scenario)
    impacts = tuple(road.impact_starts_s)
    coverage = run.coverage or coverage_of(run.label, run.series.state_stamps if run.series else [], run.period_ns)
    if run.at_their_rates or coverage.gaps:  # the engine's metrics need one period between all rows
        metrics = metrics_at_their_rates(run.columns, params, impacts)
    else:
        result = RunResult(
            columns=run.columns,
            scenario=run.scenario,
            controller=run.controller,
            period_s=run.period_s,
            impact_starts_s=impacts,
        )
        metrics = run_metrics(result, params)
    if not coverage.whole:
        _mark_missing(metrics, coverage, impacts)
    out = {**metrics, "status": coverage.status, "coverage": coverage.as_json()}
    foreign = run.label.get(FOREIGN_KEY)
    if foreign:  # publishers besides the run's controller: their commands were not applied (the bag says so)
        out[FOREIGN_KEY] = foreign.split(", ")
    return out


def _mark_missing(metrics: dict, coverage: Coverage, impacts: tuple[float, ...]) -> None:
    """Make unavailable (None, the reason in ``metrics["unavailable"]``) what needs periods the bag lacks."""
    unavailable = metrics.setdefault("unavailable", {})
    starts = sorted(set(impacts))
    end_s = coverage.requested_s if coverage.requested_s is not None else math.inf
    stops = [*starts[1:], end_s][: len(starts)]
    lacking = [i for i, (a, b) in enumerate(zip(starts, stops, strict=True)) if not coverage.holds(a, b)]
    if lacking:
        which = ", ".join(f"{i + 1} (from t={seconds_text(round(starts[i] * 1e9))} s)" for i in lacking)
        why = (f"the window of impact {which} of {len(starts)} is not recorded whole" if len(lacking) == 1 else
               f"the windows of impacts {which} of {len(starts)} are not recorded whole")
        for name, value in metrics.items():
            if isinstance(value, dict) and "max_mean_of_impacts" in value:
                value["max_mean_of_impacts"] = None
                unavailable[f"{name}.max_mean_of_impacts"] = why
    gaps = coverage.gaps
    if gaps and metrics.get("wk_rms_body_acceleration") is not None:
        metrics["wk_rms_body_acceleration"] = None
        unavailable["wk_rms_body_acceleration"] = (f"the Wk filter needs the acceleration without gaps; the bag lacks "
                                                   f"{gaps[0][0]:g}-{gaps[0][1]:g} s")


def bag_run(bag_dir: str | os.PathLike[str], params: Params) -> tuple[tuple[str, str], tuple[dict, dict]]:
    """((scenario, controller), (columns, metrics)) of one bag, the form :func:`susp_ros.analysis.tables.write_report`
    takes."""
    run = read_run(bag_dir)
    return (run.scenario, run.controller), (run.columns, run_metrics_of(run, params))


def _rate_hz(t: np.ndarray) -> float:
    """The rate [Hz] samples at times ``t`` [s] were recorded at: 1 / their median spacing."""
    return 1.0 / float(np.median(np.diff(t))) if t.size > 1 else math.nan


def metrics_at_their_rates(cols: Columns, params: Params, impact_starts_s: tuple[float, ...]) -> dict:
    """The metrics of :func:`susp_ros.model.metrics.compute_metrics`, each from the column that holds
    its quantity at the times that column was recorded at; ``rates_hz`` says which rate each used.

    The Wk-weighted RMS needs the body acceleration at >= ``WK_MIN_FS_HZ``: below, it is ``None``
    and ``unavailable`` says why. A column with no sample makes its metrics ``None`` too.
    """
    static_load, k_t = params.static_tire_load_n, params.vehicle.tire_stiffness
    signals = {
        "body_displacement": ("z_b",),
        "body_acceleration": ("ddz_b",),
        "roll_angle": ("theta",),
        "roll_acceleration": ("ddtheta",),
        "suspension_deflection": ("s_l", "s_r"),
    }
    out: dict = {"rates_hz": {}, "unavailable": {}}
    for name, columns in signals.items():
        t = cols.time_of(columns[0])
        x = np.mean([cols[c] for c in columns], axis=0)
        keep = np.isfinite(x)
        if not np.any(keep):
            out[name] = None
            out["unavailable"][name] = f"no {columns[0]} sample recorded"
            continue
        t, x = t[keep], x[keep]
        out[name] = {"rms": rms(x), "max": peak(x), "max_mean_of_impacts": max_mean_of_impacts(t, x, impact_starts_s)}
        out["rates_hz"][name] = _rate_hz(t)
    acc_t, acc = cols.time_of("ddz_b"), cols["ddz_b"]
    acc_hz = _rate_hz(acc_t)
    if math.isfinite(acc_hz) and acc_hz >= WK_MIN_FS_HZ * (1.0 - 1e-9):
        out["wk_rms_body_acceleration"] = wk_weighted_rms(acc, acc_hz)
        out["rates_hz"]["wk_rms_body_acceleration"] = acc_hz
    else:
        out["wk_rms_body_acceleration"] = None
        out["unavailable"]["wk_rms_body_acceleration"] = (
            f"body acceleration recorded at {acc_hz:.4g} Hz; the Wk filter needs >= {WK_MIN_FS_HZ:.4g} Hz")
    # the tires: wheel positions (the state) and road heights, both at every period
    dyn_l = k_t * (cols["z_lr"] - cols["z_lw"])
    dyn_r = k_t * (cols["z_rr"] - cols["z_rw"])
    ratio_l, ratio_r = rms(dyn_l) / static_load, rms(dyn_r) / static_load
    out["dynamic_tire_load_rms_ratio"] = {"left": ratio_l, "right": ratio_r, "max": max(ratio_l, ratio_r)}
    out["rates_hz"]["dynamic_tire_load_rms_ratio"] = _rate_hz(cols["t"])
    load_l, load_r = static_load + dyn_l, static_load + dyn_r
    out["wheel_lift_off_count"] = int(np.count_nonzero(np.diff(np.concatenate(([False], load_l < 0))) == 1)
                                      + np.count_nonzero(np.diff(np.concatenate(([False], load_r < 0))) == 1))
    out["min_tire_load_n"] = float(min(np.min(load_l), np.min(load_r)))
    struts = np.isfinite(cols["s_l"])
    out["peak_strut_travel_ratio"] = (max(peak(cols["s_l"][struts]), peak(cols["s_r"][struts]))
                                      / params.strut.stroke_limit) if np.any(struts) else None
    out["rates_hz"]["peak_strut_travel_ratio"] = _rate_hz(cols.time_of("s_l"))
    return out
