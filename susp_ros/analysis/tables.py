"""Comparison tables (the layout of the paper's Tables 2 and 3) and plots (Figures 5 and 6).

Input: for each (scenario, controller) the time series and the metrics of a run,
whether it came from the offline engine or from a bag. Output: ``report.md``,
``metrics.json`` and one PNG per scenario and controller in a folder.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from susp_ros.analysis.paper import (
    PAPER_DESCENT_M,
    PAPER_FIGURES,
    PAPER_INTERVALS,
    PAPER_METRICS,
    PAPER_REDUCTIONS,
    TABLE_METRICS,
    paper_change,
    paper_change_interval,
)
from susp_ros.files import write_atomic

METRIC_LABELS = {
    "body_displacement": ("Body displacement", "m", "z_b"),
    "body_acceleration": ("Body acceleration", "m/s²", "ddz_b"),
    "roll_angle": ("Roll angle", "rad", "theta"),
    "roll_acceleration": ("Roll angle acceleration", "rad/s²", "ddtheta"),
    "suspension_deflection": ("Suspension deflection", "m", None),
}
SCENARIO_TITLES = {
    "same_time": "Situation 1 (`same_time`, paper Table 2)",
    "different_time": "Situation 2 (`different_time`, paper Table 3)",
}
Runs = Mapping[tuple[str, str], tuple[Mapping[str, np.ndarray], Mapping]]


def table_max(metrics: Mapping, scenario: str, name: str) -> float:
    """The 'maximum' of the paper's tables: mean of the impacts' maxima in situation 2."""
    return metrics[name]["max_mean_of_impacts" if scenario == "different_time" else "max"]


def table_entries(scenario: str) -> list[tuple[str, str]]:
    """(metric, rms|max) of the paper's table for ``scenario``."""
    return [(name, kind) for name in TABLE_METRICS.get(scenario, ()) for kind in ("rms", "max")]


def entry_value(metrics: Mapping, scenario: str, name: str, kind: str) -> float | None:
    """A table entry of one run; None when its bag could not give it (the metric is unavailable)."""
    if metrics.get(name) is None:
        return None
    return metrics[name]["rms"] if kind == "rms" else table_max(metrics, scenario, name)


def relative_change(metrics: Mapping, passive: Mapping, scenario: str, name: str, kind: str) -> float | None:
    """Percent change of one table entry versus passive (negative = reduction); None when either
    entry is unavailable.

    A passive entry of exactly 0 (roll on a symmetric road) gives 0 % when the entry is 0 too,
    and +inf % otherwise (any amount is an unbounded increase over none).
    """
    base = entry_value(passive, scenario, name, kind)
    value = entry_value(metrics, scenario, name, kind)
    if base is None or value is None:
        return None
    if base == 0.0:
        return 0.0 if value == 0.0 else math.copysign(math.inf, value)
    return 100.0 * (value / base - 1.0)


def pattern_offset(change_pct: float, scenario: str, name: str, kind: str, *, printed: bool = True) -> float:
    """How far [percentage points] our change of one entry lies from the paper's: outside the
    interval of :func:`paper_change_interval` (0 inside) or, ``printed`` False, from the point value."""
    if not printed:
        return change_pct - paper_change(scenario, name, kind)
    lo, hi = paper_change_interval(scenario, name, kind)
    return change_pct - hi if change_pct > hi else change_pct - lo if change_pct < lo else 0.0


def interval_log_error(value: float, interval: tuple[float, float]) -> float:
    """ln of how far ``value`` lies outside ``interval`` = (lo, hi), both > 0: 0 inside,
    ln(value / hi) above it, ln(value / lo) (negative) below it; -inf for a value of 0 (a run too
    short to reach the motion the entry measures)."""
    lo, hi = interval
    if value <= 0.0 < lo:
        return -math.inf
    if value > hi:
        return math.log(value / hi)
    if value < lo:
        return math.log(value / lo)
    return 0.0


def passive_fit_error(value: float, scenario: str, name: str, kind: str) -> float:
    """ln(model / paper) of a passive entry, the paper's value being the interval its printed digits
    allow (0 inside it)."""
    return interval_log_error(value, PAPER_INTERVALS[scenario][name]["passive"][kind])


def target_verdicts(metrics: Mapping, passive: Mapping, scenario: str) -> list[dict]:
    """Per table entry: change vs passive, the required reduction and whether it is met.

    The target a semiactive law is held to: every entry reduced, and by at least the paper's
    reduction where the paper reported one.
    """
    out = []
    for name, kind in table_entries(scenario):
        change = relative_change(metrics, passive, scenario, name, kind)
        if change is None:  # an entry a bag could not give has no verdict
            continue
        required = PAPER_REDUCTIONS.get((scenario, name, kind), 0.0)
        met = change < -required if required == 0.0 else change <= -required
        out.append({"metric": name, "kind": kind, "change_pct": change, "required_pct": -required, "met": met})
    return out


def _fmt(value: float | None) -> str:
    return "unavailable" if value is None else f"{value:.4g}"


def _pct(value: float | None) -> str:
    return "unavailable" if value is None else f"{value:+.1f} %"


def _entry(metrics: Mapping, scenario: str, name: str, kind: str) -> float | None:
    """A table entry, None when the run's bag could not give it (its metric is unavailable)."""
    return entry_value(metrics, scenario, name, kind)


def column_time(cols: Mapping, name: str) -> np.ndarray:
    """The times of column ``name``: its own when it was recorded at another rate than ``t``
    (:class:`susp_ros.bag.series.Columns`), else ``t``."""
    time_of = getattr(cols, "time_of", None)
    return cols["t"] if time_of is None else time_of(name)


def scenario_table(scenario: str, runs: Runs, controllers: list[str]) -> list[str]:
    """The paper's table for ``scenario``; without a passive run, each controller's values alone."""
    base = runs.get((scenario, "passive"))
    passive = None if base is None else base[1]
    paper = PAPER_METRICS.get(scenario, {})
    head = ["Variable", "kind"] + (["passive"] if passive is not None else [])
    for c in controllers:
        if c != "passive":
            head += [c, "vs passive"] if passive is not None else [c]
    if paper:
        head += ["paper passive", "paper semiactive", "paper change"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    names = TABLE_METRICS.get(scenario) or tuple(METRIC_LABELS)
    for name in names:
        label, unit, _ = METRIC_LABELS[name]
        for kind in ("rms", "max"):
            row = [f"{label} ({unit})", "RMS" if kind == "rms" else "Maximum"]
            if passive is not None:
                row.append(_fmt(_entry(passive, scenario, name, kind)))
            for c in controllers:
                if c == "passive":
                    continue
                m = runs[(scenario, c)][1]
                row.append(_fmt(_entry(m, scenario, name, kind)))
                if passive is not None:
                    row.append(_pct(relative_change(m, passive, scenario, name, kind)))
            if paper:
                pp, ps = paper[name]["passive"][kind], paper[name]["semiactive"][kind]
                row += [_fmt(pp), _fmt(ps), _pct(paper_change(scenario, name, kind))]
            lines.append("| " + " | ".join(row) + " |")
    return lines


def extras_table(runs: Runs, scenarios: list[str], controllers: list[str]) -> list[str]:
    lines = [
        "| scenario | controller | Wk RMS body acc. (m/s²) | RMS dyn. tire load / static (max of L, R) "
        "| peak strut travel / stroke | wheel lift-offs | fallbacks |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in scenarios:
        for c in controllers:
            if (s, c) not in runs:
                continue
            cols, m = runs[(s, c)]
            fallbacks = int(np.sum(cols["fallback"])) if "fallback" in cols else 0
            if "fallback" in getattr(cols, "times", {}):  # sampled at the telemetry rate, not every period
                fallbacks = f"{fallbacks} of {len(cols['fallback'])} samples"
            lines.append(
                f"| {s} | {c} | {_fmt(m['wk_rms_body_acceleration'])} "
                f"| {_fmt(m['dynamic_tire_load_rms_ratio']['max'])} "
                f"| {_fmt(m['peak_strut_travel_ratio'])} | {m['wheel_lift_off_count']} | {fallbacks} |"
            )
    return lines


def verdict_lines(runs: Runs, scenarios: list[str], controller: str) -> tuple[list[str], bool]:
    lines = [
        f"| scenario | metric | kind | {controller} vs passive | required | met |",
        "|---|---|---|---|---|---|",
    ]
    all_met = True
    for s in scenarios:
        if (s, controller) not in runs or (s, "passive") not in runs or not table_entries(s):
            continue
        for v in target_verdicts(runs[(s, controller)][1], runs[(s, "passive")][1], s):
            all_met &= v["met"]
            req = "< 0 %" if v["required_pct"] == 0 else f"<= {v['required_pct']:+.1f} %"
            lines.append(
                f"| {s} | {v['metric']} | {v['kind']} | {_pct(v['change_pct'])} | {req} "
                f"| {'yes' if v['met'] else '**no**'} |"
            )
    return lines, all_met


def target_summary(runs: Runs, scenarios: list[str], controllers: list[str]) -> list[str]:
    """One line per controller: targets met out of all, and the worst entry's margin (no section
    without a passive run to measure them against)."""
    if not any((s, "passive") in runs and table_entries(s) for s in scenarios):
        return []
    lines = [
        "## Control targets, every controller",
        "",
        "Margin = change vs passive + required reduction, worst entry of both tables (< 0: every target met).",
        "",
        "| controller | targets met | worst entry | margin |",
        "|---|---|---|---|",
    ]
    for ctl in controllers:
        verdicts = [
            {"scenario": s, **v}
            for s in scenarios
            if (s, ctl) in runs and (s, "passive") in runs and table_entries(s)
            for v in target_verdicts(runs[(s, ctl)][1], runs[(s, "passive")][1], s)
        ]
        if not verdicts:
            continue
        worst = max(verdicts, key=lambda v: v["change_pct"] - v["required_pct"])
        margin = worst["change_pct"] - worst["required_pct"]
        met = sum(v["met"] for v in verdicts)
        lines.append(
            f"| {ctl} | {met}/{len(verdicts)} | {worst['scenario']} {worst['metric']} {worst['kind']} "
            f"| {_pct(margin)} |"
        )
    return lines + [""]


def paper_fidelity(runs: Runs, scenarios: list[str], controller: str) -> dict | None:
    """How close ``controller`` comes to the paper over its table entries. Each printed
    value stands for the interval its last digit allows (``paper.PAPER_INTERVALS``).

    passive: ``sum_ln2`` = sum over the entries of ln(model / paper)^2, 0 for an entry inside its
    interval, ``worst_pct`` the entry farthest from it [%], ``within_50`` how many lie within +-50 %
    of it. A semiactive law: ``pattern_error_pp`` = the RMS over the entries of how far our change
    vs passive lies from the changes the paper's digits allow, ``pattern_error_point_pp`` the same
    against the printed values taken as exact [percentage points]. None without table entries.
    """
    rows = []
    for s in scenarios:
        if s not in PAPER_METRICS or (s, controller) not in runs or (s, "passive") not in runs:
            continue
        m, base = runs[(s, controller)][1], runs[(s, "passive")][1]
        for name, kind in table_entries(s):
            if controller == "passive":
                value = entry_value(m, s, name, kind)
                if value is not None:
                    rows.append(passive_fit_error(value, s, name, kind))
            else:
                change = relative_change(m, base, s, name, kind)
                if change is None:
                    continue
                point = pattern_offset(change, s, name, kind, printed=False)
                rows.append((pattern_offset(change, s, name, kind), point))
    if not rows:
        return None
    if controller == "passive":
        pct = [100.0 * math.expm1(v) for v in rows]
        return {"entries": len(rows), "sum_ln2": sum(v * v for v in rows), "within_50": sum(abs(r) <= 50 for r in pct),
                "worst_pct": max(pct, key=abs)}
    return {"entries": len(rows), "pattern_error_pp": math.sqrt(sum(r * r for r, _ in rows) / len(rows)),
            "pattern_error_point_pp": math.sqrt(sum(p * p for _, p in rows) / len(rows))}


def fidelity_lines(runs: Runs, scenarios: list[str], controllers: list[str]) -> list[str]:
    """The section comparing the model and each law with the paper's tables."""
    base = paper_fidelity(runs, scenarios, "passive")
    if base is None:
        return []
    lines = [
        "## Fidelity to the paper",
        "",
        f"Passive model vs the paper's passive columns, {base['entries']} entries: sum of ln(model/paper)^2 = "
        f"{base['sum_ln2']:.3g}, {base['within_50']} within +-50 %, the farthest {_pct(base['worst_pct'])}; "
        "each printed value stands for the interval its last digit allows (`report/calibration.md` has each "
        "entry).",
        "",
        "Pattern error: the RMS over the entries of how far our change vs passive lies from the paper's change, in "
        "percentage points; first from the changes the printed digits allow (roll RMS, printed 0.001 for both, "
        "allows -67 % to +200 %), then from the printed values taken as exact. Saturated: the fraction of control "
        "periods in which the law's force demand lay outside what the dampers can produce at that strut rate (then "
        "the inverter can only come close).",
        "",
        "| controller | pattern error | pattern error, point values | saturated (situation 1 / 2) |",
        "|---|---|---|---|",
    ]
    for ctl in controllers:
        fid = paper_fidelity(runs, scenarios, ctl)
        if fid is None:
            continue
        sat = []
        for s in scenarios:
            value = runs[(s, ctl)][1].get("saturated_fraction") if (s, ctl) in runs else None
            sat.append("-" if value is None else f"{100.0 * value:.0f} %")
        lines.append(f"| {ctl} | {fid['pattern_error_pp']:.1f} pp | {fid['pattern_error_point_pp']:.1f} pp "
                     f"| {' / '.join(sat)} |")
    return lines + [""]


def _save_figure(fig, path: Path) -> None:
    """Lay out ``fig`` and write it to ``path`` whole (a temporary file renamed over it), then free it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(path)


def plot_scenario(scenario: str, runs: Runs, controller: str, path: Path) -> None:
    """Figure 5/6 style: the five signals vs time, passive against ``controller``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in METRIC_LABELS if scenario != "same_time" or n not in ("roll_angle", "roll_acceleration")]
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.0 * len(names)), sharex=True)
    styles = (("passive", dict(color="0.5", lw=1.0)), (controller, dict(color="C0", lw=1.0)))
    shown = [(ctl, style) for ctl, style in styles if (scenario, ctl) in runs]
    for ax, name in zip(axes, names, strict=True):
        label, unit, col = METRIC_LABELS[name]
        for ctl, style in shown:
            cols = runs[(scenario, ctl)][0]
            y = 0.5 * (cols["s_l"] + cols["s_r"]) if col is None else cols[col]
            ax.plot(column_time(cols, "s_l" if col is None else col), y, label=ctl, **style)
        ax.set_ylabel(f"{label}\n({unit})", fontsize=8)
        ax.grid(True, lw=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{scenario}: " + " vs ".join(ctl for ctl, _ in shown))
    axes[-1].set_xlabel("time (s)")
    _save_figure(fig, path)


def start_descent(columns: Mapping, first_bump_s: float) -> dict[str, float]:
    """How the body descends from an unloaded-tires start (z_b relative to the static equilibrium):
    ``settled_m`` from its start to the equilibrium, ``lowest_m`` from its start to its lowest point
    before ``first_bump_s``, and when that is [s]."""
    t, z = np.asarray(columns["t"]), np.asarray(columns["z_b"])
    before = t < first_bump_s
    i = int(np.argmin(np.where(before, z, np.inf)))
    return {"settled_m": float(z[0]), "lowest_m": float(z[0] - z[i]), "lowest_at_s": float(t[i])}


def plot_paper_figure(scenario: str, runs: Runs, controller: str, path: Path) -> None:
    """The paper's Figure 5 or 6 as we get it: its panels, passive against ``controller``, both from the
    paper's unloaded-tires start; the paper's passive and semiactive maxima (Tables 2 and 3, the mean of
    the impacts' in situation 2) as dashed lines either side of the equilibrium, and the start the
    text's 20 mm descent implies."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in METRIC_LABELS if n in PAPER_METRICS[scenario]]
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.0 * len(names)), sharex=True)
    colors = {"passive": "0.45", controller: "C0"}
    for letter, (ax, name) in zip("abcde", zip(axes, names, strict=True), strict=False):
        label, unit, col = METRIC_LABELS[name]
        for ctl in ("passive", controller):
            cols = runs[(scenario, ctl)][0]
            y = 0.5 * (np.asarray(cols["s_l"]) + np.asarray(cols["s_r"])) if col is None else cols[col]
            ax.plot(cols["t"], y, color=colors[ctl], lw=1.0, label=ctl)
        for column, color in (("passive", "0.45"), ("semiactive", "C0")):
            peak = PAPER_METRICS[scenario][name][column]["max"]
            for sign in (1.0, -1.0):
                ax.axhline(sign * peak, color=color, lw=0.7, ls="--",
                           label=f"paper's {column} max" if sign > 0 else None)
        if name == "body_displacement":
            ax.axhline(PAPER_DESCENT_M, color="C3", lw=0.7, ls=":", label="start, text's 20 mm descent")
        ax.set_ylabel(f"({letter}) {label}\n({unit})", fontsize=8)
        ax.grid(True, lw=0.3)
        ax.legend(loc="upper right", fontsize=6, ncol=2)
    axes[0].set_title(f"paper's {PAPER_FIGURES[scenario]} ({scenario}), unloaded-tires start: passive vs {controller}")
    axes[-1].set_xlabel("time (s)")
    _save_figure(fig, path)


def paper_figure_lines(drop_runs: Runs, out: Path, controller: str, first_bump_s: float) -> list[str]:
    """The report's section on the paper's Figures 5 and 6: the figures (written to ``out``) and the
    text's one number for their curves beside ours."""
    scenarios = [s for s in PAPER_FIGURES if (s, "passive") in drop_runs and (s, controller) in drop_runs]
    if not scenarios:
        return []
    lines = [
        "## The paper's Figures 5 and 6",
        "",
        "The paper's runs start with unloaded tires and let the body drop onto them; so do these (the tables above "
        "start at the static equilibrium, docs/model.md 3). The dashed lines are the paper's maxima from its tables "
        "(situation 2: the mean of the impacts' maxima), either side of the equilibrium; the dotted line is where "
        "a start that \"descends about 20 millimeters\" begins. That descent is the only number the text gives for "
        "the curves:",
        "",
        "| figure | controller | descent to equilibrium | lowest point before the bump | text |",
        "|---|---|---|---|---|",
    ]
    plots = []
    for s in scenarios:
        for ctl in ("passive", controller):
            d = start_descent(drop_runs[(s, ctl)][0], first_bump_s)
            lines.append(f"| {PAPER_FIGURES[s]} | {ctl} | {1e3 * d['settled_m']:.1f} mm | {1e3 * d['lowest_m']:.1f} mm "
                         f"at {d['lowest_at_s']:.2f} s | about {1e3 * PAPER_DESCENT_M:.0f} mm |")
        png = out / f"paper_{PAPER_FIGURES[s].lower().replace(' ', '')}_{controller}.png"
        plot_paper_figure(s, drop_runs, controller, png)
        plots.append(f"![the paper's {PAPER_FIGURES[s]}: passive vs {controller}]({png.name})")
    return lines + ["", *plots, ""]


def write_report(
    runs: Runs,
    out_dir: str | Path,
    *,
    title: str = "Passive vs semiactive comparison",
    source: str = "",
    notes: list[str] | None = None,
    drop_runs: Runs | None = None,
    first_bump_s: float = 0.5,
) -> Path:
    """Write ``report.md``, ``metrics.json`` and the plots; returns the Markdown path. ``drop_runs``:
    passive and fl_lqr from the paper's unloaded-tires start (first bump at ``first_bump_s``), for
    the section on its Figures 5 and 6."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenarios = list(dict.fromkeys(s for s, _ in runs))
    controllers = list(dict.fromkeys(c for _, c in runs))
    if "passive" in controllers:
        controllers.remove("passive")
    controllers = ["passive", *controllers]
    lines = [f"# {title}", ""]
    if source:
        lines += [source, ""]
    lines += notes or []
    for s in scenarios:
        lines += [f"## {SCENARIO_TITLES.get(s, s)}", ""]
        if s == "different_time":
            lines += ["Maxima are the mean of the two impacts' maxima, as in the paper's Table 3.", ""]
        lines += scenario_table(s, runs, [c for c in controllers if (s, c) in runs]) + [""]
    lines += ["## Beyond the paper's tables", ""] + extras_table(runs, scenarios, controllers) + [""]
    lines += fidelity_lines(runs, scenarios, controllers[1:])
    lines += target_summary(runs, scenarios, controllers[1:])
    for ctl in ("fl_lqr", "bounded_hybrid"):
        if ctl not in controllers:
            continue
        vlines, all_met = verdict_lines(runs, scenarios, ctl)
        if len(vlines) == 2:  # no scenario with both this controller and passive
            continue
        lines += [
            f"## Targets for `{ctl}`",
            "",
            "Every table entry reduced versus passive, and by at least the paper's reduction where it reported one.",
            f"Verdict: **{'all targets met' if all_met else 'not all targets met'}**.",
            "",
            *vlines,
            "",
        ]
    if drop_runs:
        lines += paper_figure_lines(drop_runs, out, "fl_lqr", first_bump_s)
    lines += ["## Plots", ""]
    for s in scenarios:
        for c in controllers[1:]:
            if (s, c) not in runs:
                continue
            png = out / f"{s}_{c}.png"
            plot_scenario(s, runs, c, png)
            lines.append(f"![{s}: {'passive vs ' if (s, 'passive') in runs else ''}{c}]({png.name})")
    lines.append("")
    doc = {f"{s}/{c}": m for (s, c), (_, m) in runs.items()}
    write_atomic(out / "metrics.json", json.dumps(doc, indent=2, default=float) + "\n")
    md = out / "report.md"
    write_atomic(md, "\n".join(lines))
    return md
