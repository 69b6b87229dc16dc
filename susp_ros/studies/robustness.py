"""The robustness report of a study: every controller against passive, road case by road case.

Written by ``python -m susp_ros.sweep report`` beside ``sweep.md`` when the sweep is a study
(``--study``) with road cases (``iso8608:...`` scenarios) and a ``passive`` controller:
``robustness.md``, ``summary.json`` (what the README's robustness table is made of) and one
PNG per controller.

Pairing: a controller's row is compared with the passive row of the same case, that is every
input of the sweep but the controller (scenario, hence road class and seed, speed, body mass,
valve time constant, ...). Changes, per road case:

- Wk-weighted RMS body acceleration, dynamic tire load RMS (worse side) and peak strut travel:
  percent change ``100 (controller / passive - 1)``; a passive value of 0 gives 0 % when the
  controller's is 0 too and +inf otherwise (:func:`susp_ros.analysis.tables.relative_change`'s rule);
- wheel lift-offs: the difference of the counts, controller - passive (well defined when
  passive has none), and the difference of the time off the road (both wheels, unilateral
  tire only).

The road targets of a case (:data:`ROAD_TARGETS`): controller <= factor x passive on the raw
values. A case whose controller or passive run failed meets none. The bump grid (the paper's
scenarios) gives the 16 targets of :func:`susp_ros.analysis.tables.target_verdicts` per valve time
constant, and their margin: the worst entry's change plus its required reduction (< 0: all met).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from susp_ros.analysis.paper import TABLE_METRICS
from susp_ros.analysis.tables import target_verdicts
from susp_ros.engine.study import unflatten
from susp_ros.errors import UserError
from susp_ros.files import json_safe, write_atomic

ROAD_PREFIX = "iso8608:"
SPEED = "road.speed"
TAU = "valve.time_constant"
#: The road metrics: key -> (row column, label, kind); kind "pct" (percent change) or "count" (difference).
ROAD_METRICS: dict[str, tuple[str, str, str]] = {
    "wk": ("wk_rms_body_acceleration", "Wk-weighted RMS body acceleration", "pct"),
    "tire_load": ("dynamic_tire_load_rms_ratio.max", "dynamic tire load RMS", "pct"),
    "travel": ("peak_strut_travel_ratio", "peak strut travel", "pct"),
    "lift_offs": ("wheel_lift_off_count", "wheel lift-offs", "count"),
}
#: A road case meets target ``key`` when controller <= factor x passive (raw values).
ROAD_TARGETS: dict[str, float] = {"wk": 0.85, "tire_load": 0.95, "travel": 1.0, "lift_offs": 1.0}
LIFT_OFF_TIME = ("lift_off_time_s.left", "lift_off_time_s.right")
REQUIRED_COLUMNS = ("scenario", "controller", SPEED, *(c for c, _, _ in ROAD_METRICS.values()))
PAIRING_RULE = (
    "each controller's run against the passive run of the same case (every input but the controller: "
    "scenario = road class and seed, speed, body mass, valve time constant); Wk RMS, tire load RMS and "
    "peak travel: percent change 100 (controller / passive - 1), passive 0 gives 0 % if the controller "
    "is 0 too and +inf otherwise; lift-offs: difference of the counts, controller - passive"
)


def applies(rows: Sequence[Mapping], meta: Mapping) -> bool:
    """Whether a sweep gets the robustness report: a study with road cases and a passive run."""
    return (
        meta.get("study") is not None
        and any(str(r.get("scenario", "")).startswith(ROAD_PREFIX) for r in rows)
        and any(r.get("controller") == "passive" for r in rows)
    )


def check_columns(rows: Sequence[Mapping], where: str) -> None:
    """UserError naming the columns the robustness report needs and the sweep lacks."""
    have: set[str] = set()
    for r in rows:
        have.update(r)
    missing = [c for c in REQUIRED_COLUMNS if c not in have]
    if missing:
        raise UserError(f"{where}: the robustness report needs the columns {', '.join(missing)} (missing)")


def pct_change(value: float, base: float) -> float:
    """``100 (value / base - 1)``; base 0: 0 when value is 0 too, +inf otherwise."""
    if base == 0.0:
        return 0.0 if value == 0.0 else math.inf
    return 100.0 * (value / base - 1.0)


def _case_key(row: Mapping, inputs: Sequence[str]) -> tuple:
    return tuple((k, row.get(k)) for k in inputs if k != "controller")


def _ok(row: Mapping | None, columns: Sequence[str]) -> bool:
    return row is not None and row.get("error") is None and all(row.get(c) is not None for c in columns)


def tau_label(tau) -> str:
    """A valve time constant [s] as the report shows it (``config`` when the sweep did not set it)."""
    return "config" if tau is None else f"{1000.0 * float(tau):g} ms"


def road_pairs(rows: Sequence[Mapping], inputs: Sequence[str]) -> list[dict]:
    """One record per (controller other than passive, road case): the case, the changes vs passive
    and the targets met (see the module's docstring for the rule)."""
    passive = {_case_key(r, inputs): r for r in rows if r["controller"] == "passive"}
    columns = [c for c, _, _ in ROAD_METRICS.values()]
    out = []
    for r in rows:
        scenario = str(r["scenario"])
        if r["controller"] == "passive" or not scenario.startswith(ROAD_PREFIX):
            continue
        parts = scenario.split(":")
        p = passive.get(_case_key(r, inputs))
        rec = {"controller": r["controller"], "scenario": scenario, "road_class": parts[1],
               "seed": parts[2] if len(parts) > 2 else "", "speed": r.get(SPEED), "mass": r.get("vehicle.body_mass"),
               "tau": r.get(TAU), "paired": _ok(r, columns) and _ok(p, columns)}
        met = {}
        for key, (col, _, kind) in ROAD_METRICS.items():
            if not rec["paired"]:
                rec[key], met[key] = None, False
                continue
            value, base = float(r[col]), float(p[col])
            rec[key] = value - base if kind == "count" else pct_change(value, base)
            met[key] = value <= ROAD_TARGETS[key] * base
        if rec["paired"] and all(r.get(c) is not None and p.get(c) is not None for c in LIFT_OFF_TIME):
            rec["lift_off_time_s"] = sum(float(r[c]) - float(p[c]) for c in LIFT_OFF_TIME)
        else:
            rec["lift_off_time_s"] = None
        rec["met"], rec["all_met"] = met, all(met.values())
        out.append(rec)
    return out


def _stats(records: Sequence[Mapping]) -> dict:
    """Mean and worst (largest) change of each metric over the paired records, and the targets met."""
    out: dict = {"cases": len(records), "unpaired": sum(not r["paired"] for r in records)}
    for key in (*ROAD_METRICS, "lift_off_time_s"):
        values = [r[key] for r in records if r["paired"] and r[key] is not None]
        finite = [v for v in values if math.isfinite(v)]
        out[key] = {
            "mean": (sum(finite) / len(finite) if len(finite) == len(values) else math.inf) if values else None,
            "worst": max(values) if values else None,
        }
    out["meets"] = {key: sum(r["met"][key] for r in records) for key in ROAD_METRICS}
    out["meets"]["all"] = sum(r["all_met"] for r in records)
    return out


def bump_margins(rows: Sequence[Mapping], inputs: Sequence[str]) -> dict[str, dict[str, dict]]:
    """{controller: {tau label: {margin_pct, met, entries, worst_entry, failed}}} over the paper's
    bump scenarios, each run against the passive run of the same case."""
    passive = {_case_key(r, inputs): r for r in rows if r["controller"] == "passive"}
    verdicts: dict[str, dict[str, list]] = {}
    failed: dict[str, dict[str, int]] = {}
    for r in rows:
        scenario = str(r["scenario"])
        if r["controller"] == "passive" or scenario not in TABLE_METRICS:
            continue
        label = tau_label(r.get(TAU))
        got = verdicts.setdefault(r["controller"], {}).setdefault(label, [])
        fails = failed.setdefault(r["controller"], {})
        fails.setdefault(label, 0)
        p = passive.get(_case_key(r, inputs))
        if r.get("error") is not None or p is None or p.get("error") is not None:
            fails[label] += 1
            continue
        got += [{"scenario": scenario, **v} for v in target_verdicts(unflatten(r), unflatten(p), scenario)]
    out: dict[str, dict[str, dict]] = {}
    for ctl, per_tau in verdicts.items():
        for label, vs in per_tau.items():
            entry = {"entries": len(vs), "met": sum(v["met"] for v in vs), "failed": failed[ctl][label],
                     "margin_pct": None, "worst_entry": None}
            if vs and not failed[ctl][label]:
                worst = max(vs, key=lambda v: v["change_pct"] - v["required_pct"])
                entry["margin_pct"] = worst["change_pct"] - worst["required_pct"]
                entry["worst_entry"] = f"{worst['scenario']} {worst['metric']} {worst['kind']}"
            out.setdefault(ctl, {})[label] = entry
    return out


def summarize(rows: Sequence[Mapping], meta: Mapping) -> dict:
    """The content of ``summary.json``: per controller (study order, passive left out) the road
    statistics over all road cases and per valve time constant, and the bump margins."""
    inputs = list(meta["inputs"])
    pairs = road_pairs(rows, inputs)
    bumps = bump_margins(rows, inputs)
    controllers = [c for c in dict.fromkeys(r["controller"] for r in rows) if c != "passive"]
    taus = list(dict.fromkeys(tau_label(p["tau"]) for p in pairs))
    contact = sorted({str(r.get("vehicle.tire_contact") or "config") for r in rows
                      if str(r["scenario"]).startswith(ROAD_PREFIX)})
    summary: dict = {
        "study": meta.get("study"),
        "rows": len(rows),
        "road_tire_contact": contact,
        "pairing": PAIRING_RULE,
        "road_targets": {k: f"<= {f:g} x passive" for k, f in ROAD_TARGETS.items()},
        "valve_time_constants": taus,
        "controllers": {},
    }
    for ctl in controllers:
        mine = [p for p in pairs if p["controller"] == ctl]
        entry = {"roads": _stats(mine), "roads_per_tau": {t: _stats([p for p in mine if tau_label(p["tau"]) == t])
                                                          for t in taus}}
        per_tau = bumps.get(ctl, {})
        margins = [b["margin_pct"] for b in per_tau.values()]
        entry["bumps_per_tau"] = per_tau
        entry["bump_worst_margin_pct"] = None if not margins or any(m is None for m in margins) else max(margins)
        summary["controllers"][ctl] = entry
    return summary



def fmt_pct(value) -> str:
    """A percent change as the tables show it ("-" for none, "+inf %")."""
    if value is None:
        return "-"
    value = float(value)
    return f"{value:+.1f} %" if math.isfinite(value) else f"{value:+} %"


def fmt_count(value) -> str:
    return "-" if value is None else f"{float(value):+.2f}"


def _road_row(label: str, s: Mapping) -> str:
    n = s["cases"]
    cells = [label, str(n)]
    for key in ("wk", "tire_load", "travel"):
        cells.append(f"{fmt_pct(s[key]['mean'])} / {fmt_pct(s[key]['worst'])}")
    cells.append(f"{fmt_count(s['lift_offs']['mean'])} / {fmt_count(s['lift_offs']['worst'])}")
    t = s["lift_off_time_s"]
    cells.append("- / -" if t["mean"] is None else f"{t['mean']:+.3f} / {t['worst']:+.3f}")
    cells += [f"{s['meets'][k]}/{n}" for k in (*ROAD_METRICS, "all")]
    return "| " + " | ".join(cells) + " |"


ROAD_HEAD = (
    "| {what} | road cases | Wk RMS mean / worst | tire load RMS mean / worst | peak travel mean / worst "
    "| lift-offs mean / worst [count] | time off the road mean / worst [s] | Wk <= 0.85 x | tire <= 0.95 x "
    "| travel <= 1 x | lift-offs <= | all four |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def markdown(summary: Mapping, pngs: Mapping[str, str]) -> str:
    """``robustness.md`` from :func:`summarize`'s content and the controllers' plot files."""
    ctls = summary["controllers"]
    lines = [
        "# Robustness report",
        "",
        f"Study `{summary['study']}`, {summary['rows']} runs; "
        f"tire on the roads: {', '.join(summary['road_tire_contact'])}.",
        "",
        f"Paired change against passive: {summary['pairing']}. Worst = the largest change (the worst for the ride). "
        "A road case meets the targets when, against its passive run, Wk RMS <= 0.85 x, dynamic tire load RMS "
        "<= 0.95 x, peak strut travel <= 1 x and lift-offs <= passive's; a case with a failed run meets none. "
        "Time off the road: both wheels, controller - passive (unilateral tire only).",
        "",
        "## Summary, every road case",
        "",
        ROAD_HEAD.format(what="controller") + "",
    ]
    for ctl, e in ctls.items():
        lines.append(_road_row(f"`{ctl}`", e["roads"]))
    lines += ["", "Bumps (the paper's 16 targets): margin = worst entry's change + its required reduction "
              "(< 0: all 16 met), per valve time constant.", ""]
    taus = list(dict.fromkeys(t for e in ctls.values() for t in e["bumps_per_tau"]))
    if taus:
        lines += ["| controller | " + " | ".join(f"margin, tau {t}" for t in taus) + " | worst |",
                  "|---|" + "---|" * (len(taus) + 1)]
        for ctl, e in ctls.items():
            cells = []
            for t in taus:
                b = e["bumps_per_tau"].get(t)
                cells.append("-" if b is None or b["margin_pct"] is None else
                             f"{fmt_pct(b['margin_pct'])} ({b['met']}/{b['entries']})")
            lines.append(f"| `{ctl}` | " + " | ".join(cells) + f" | {fmt_pct(e['bump_worst_margin_pct'])} |")
    else:
        lines.append("The study has no bump grid.")
    lines += ["", "## Per valve time constant", "", ROAD_HEAD.format(what="controller, tau")]
    for ctl, e in ctls.items():
        for t, s in e["roads_per_tau"].items():
            lines.append(_road_row(f"`{ctl}`, {t}", s))
    if taus:
        lines += ["", "Worst bump entry per valve time constant:", "",
                  "| controller | tau | margin | targets met | worst entry |", "|---|---|---|---|---|"]
        for ctl, e in ctls.items():
            for t, b in e["bumps_per_tau"].items():
                met = f"{b['met']}/{b['entries']}" + (f", {b['failed']} runs failed" if b["failed"] else "")
                lines.append(f"| `{ctl}` | {t} | {fmt_pct(b['margin_pct'])} | {met} | {b['worst_entry'] or '-'} |")
    lines += ["", "## Against speed", "",
              "Per controller: the paired change against passive per road class (columns) and metric (rows), "
              "one line per valve time constant: the mean over seeds and body masses, the band their min and "
              "max.", ""]
    for ctl, png in pngs.items():
        lines += [f"### `{ctl}`", "", f"![{ctl}: changes against passive vs speed]({png})", ""]
    return "\n".join(lines) + "\n"


def plot_controller(pairs: Sequence[Mapping], ctl: str, path: Path) -> None:
    """The paired changes of one controller against speed: a column per road class, a row per
    metric, a line per valve time constant (mean over seeds and masses, min/max band)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mine = [p for p in pairs if p["controller"] == ctl and p["paired"]]
    classes = sorted({p["road_class"] for p in mine}) or ["-"]
    taus = list(dict.fromkeys(p["tau"] for p in mine))
    fig, axes = plt.subplots(len(ROAD_METRICS), len(classes), figsize=(3.6 * len(classes) + 1, 9), squeeze=False,
                             sharex=True)
    for j, cls in enumerate(classes):
        for i, (key, (_, label, kind)) in enumerate(ROAD_METRICS.items()):
            ax = axes[i][j]
            for tau in taus:
                sel = [p for p in mine if p["road_class"] == cls and p["tau"] == tau and math.isfinite(p[key])]
                speeds = sorted({p["speed"] for p in sel})
                if not speeds:
                    continue
                vals = [[p[key] for p in sel if p["speed"] == v] for v in speeds]
                mean = [sum(v) / len(v) for v in vals]
                line = ax.plot(speeds, mean, marker="o", ms=3, label=f"tau {tau_label(tau)}")[0]
                ax.fill_between(speeds, [min(v) for v in vals], [max(v) for v in vals], color=line.get_color(),
                                alpha=0.15, lw=0)
            target = {"wk": -15.0, "tire_load": -5.0}.get(key, 0.0)
            ax.axhline(target, color="k", lw=0.6, ls="--")
            ax.axhline(0.0, color="k", lw=0.4)
            ax.grid(True, lw=0.3)
            if i == 0:
                ax.set_title(f"ISO 8608 class {cls}", fontsize=9)
            if j == 0:
                ax.set_ylabel(f"{label}\n{'change [%]' if kind == 'pct' else 'difference [count]'}", fontsize=8)
            if i == len(ROAD_METRICS) - 1:
                ax.set_xlabel("speed [m/s]", fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{ctl} against passive, paired by case (dashed: the road target)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write_robustness(rows: Sequence[Mapping], meta: Mapping, out_dir: Path) -> Path:
    """``robustness.md``, ``summary.json`` and ``robustness_<controller>.png`` in ``out_dir``;
    returns the Markdown path. The caller checks the columns first (:func:`check_columns`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(rows, meta)
    pairs = road_pairs(rows, list(meta["inputs"]))
    pngs = {}
    for ctl in summary["controllers"]:
        png = f"robustness_{ctl}.png"
        plot_controller(pairs, ctl, out_dir / png)
        pngs[ctl] = png
    write_atomic(out_dir / "summary.json", json.dumps(json_safe(summary), indent=1, allow_nan=False) + "\n")
    md = out_dir / "robustness.md"
    write_atomic(md, markdown(summary, pngs))
    return md
