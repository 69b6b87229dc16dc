"""Refresh the generated tables of README.md and docs/ from what the project measured.

    python scripts/update_readme.py [--report report] [--add-bench bench/results/latest.json]

Replaces the text between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``:

- ``results`` in README.md, from the reference ``report/metrics.json`` (the main job's offline comparison);
- ``robustness`` in README.md, from ``report/robustness/summary.json`` (``bash scripts/robustness.sh``);
- ``bound`` in README.md, from ``report/bound/summary.json`` (``bash scripts/bound.sh``);
- ``model_params`` in docs/model.md, from the model's parameter rules and the shipped values;
- ``topics``, ``params`` and ``model_groups`` in docs/ros.md, from the topic table, the nodes'
  parameter specs and the model groups each node declares;
- ``bench`` in docs/benchmarks.md, from the committed benchmark runs ``bench/results/<date>.json``:
  each headline figure from the newest run that holds it. ``--add-bench FILE`` first copies a run of
  ``bench/run.py`` (its ``bench/results/latest.json``, git-ignored) there as ``<date>.json``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import re
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # a repository tool: runs from a checkout without an install

from susp_ros.analysis.paper import PAPER_REDUCTIONS, paper_change  # noqa: E402
from susp_ros.analysis.tables import METRIC_LABELS, entry_value, table_entries, target_verdicts  # noqa: E402
from susp_ros.files import write_atomic  # noqa: E402
from susp_ros.model.params import markdown_table  # noqa: E402
from susp_ros.ros.runtime.parameters import model_groups_markdown_table, node_markdown_table  # noqa: E402
from susp_ros.wire.topics import readme_table  # noqa: E402

# The controllers of the results table, in this order; any other in metrics.json follows.
CONTROLLERS = ("fl_lqr", "skyhook", "hybrid", "clipped_lqr")
SCENARIOS = ("same_time", "different_time")


def results_table(metrics: dict) -> str:
    """README's results: passive value (with its unit) and every controller's change vs passive per
    table entry, the paper's change beside them; then each controller's targets met."""
    shown = [c for c in CONTROLLERS if f"same_time/{c}" in metrics]
    shown += sorted({k.split("/")[1] for k in metrics} - {"passive", *CONTROLLERS})
    head = "| situation | metric | unit | passive | " + " | ".join(f"`{c}`" for c in shown) + " | paper |"
    lines = [head, "|" + "---|" * (5 + len(shown))]
    for scenario in SCENARIOS:
        passive = metrics[f"{scenario}/passive"]
        for name, kind in table_entries(scenario):
            base = entry_value(passive, scenario, name, kind)
            cells = []
            for c in shown:
                v = entry_value(metrics[f"{scenario}/{c}"], scenario, name, kind)
                cells.append(f"{100 * (v / base - 1):+.1f} %")
            paper = paper_change(scenario, name, kind)
            mark = " (target)" if (scenario, name, kind) in PAPER_REDUCTIONS else ""
            label, unit, _ = METRIC_LABELS[name]
            lines.append(
                f"| {scenario} | {label} {'RMS' if kind == 'rms' else 'max'} | {unit} | {base:.4g} | "
                + " | ".join(cells) + f" | {paper:+.1f} %{mark} |"
            )
    lines += ["", "| controller | targets met | worst entry | its margin |", "|---|---|---|---|"]
    for c in shown:
        verdicts = [(s, v) for s in SCENARIOS for v in target_verdicts(metrics[f"{s}/{c}"], metrics[f"{s}/passive"], s)]
        met = sum(v["met"] for _, v in verdicts)
        scenario, worst = max(verdicts, key=lambda sv: sv[1]["change_pct"] - sv[1]["required_pct"])
        margin = worst["change_pct"] - worst["required_pct"]
        lines.append(
            f"| `{c}` | {met}/{len(verdicts)} | {scenario} {worst['metric']} {worst['kind']} | {margin:+.2f} % |"
        )
    return "\n".join(lines)


def _pct(value) -> str:
    """A percent change of summary.json ("-" for none; "inf" stays "+inf %")."""
    if value is None:
        return "-"
    return f"{float(value):+.1f} %"


def robustness_table(summary: dict) -> str:
    """README's robustness verdict: per controller of the robustness study, the mean / worst change
    vs passive of Wk RMS and dynamic tire load RMS over the road cases, the road cases meeting all
    four road targets, and the bump targets' worst margin (ideal valve, and any valve time constant)."""
    ctls = summary["controllers"]
    cases = {e["roads"]["cases"] for e in ctls.values()}
    taus = ", ".join(summary["valve_time_constants"])
    lead = (
        f"Robustness study `{summary['study']}` (`report/robustness/`, made by `bash scripts/robustness.sh`): "
        f"{'/'.join(str(c) for c in sorted(cases))} road cases per law (valve time constants {taus}), each "
        "against the passive run of the same case. Worst = the largest change. Road targets: Wk RMS <= 0.85 x "
        "passive, tire load RMS <= 0.95 x, peak strut travel and lift-offs <= passive's. Bump margin: the 16 "
        "targets of the table above (< 0: all met), with the ideal valve and the worst over the valve time "
        "constants."
    )
    lines = [
        *textwrap.wrap(lead, 96, break_on_hyphens=False),
        "",
        "| law | Wk RMS change, mean / worst | tire load RMS change, mean / worst | road cases meeting all road "
        "targets | bump margin, ideal valve / worst |",
        "|---|---|---|---|---|",
    ]
    for ctl, e in ctls.items():
        r = e["roads"]
        ideal = e["bumps_per_tau"].get("0 ms", {}).get("margin_pct")
        lines.append(
            f"| `{ctl}` | {_pct(r['wk']['mean'])} / {_pct(r['wk']['worst'])} "
            f"| {_pct(r['tire_load']['mean'])} / {_pct(r['tire_load']['worst'])} "
            f"| {r['meets']['all']}/{r['cases']} | {_pct(ideal)} / {_pct(e['bump_worst_margin_pct'])} |"
        )
    return "\n".join([*lines, "", *robustness_verdict(ctls)])


def _names(names: list[str]) -> str:
    return ", ".join(f"`{n}`" for n in names) if names else "no law"


def robustness_verdict(ctls: dict) -> list[str]:
    """The verdict lines under the robustness table, from the same figures."""
    laws = {c: e for c, e in ctls.items() if c != "passive"}
    every_road = [c for c, e in laws.items() if e["roads"]["meets"]["all"] == e["roads"]["cases"]]
    ideal = {c: e["bumps_per_tau"].get("0 ms", {}).get("margin_pct") for c, e in laws.items()}
    bumps = [c for c, m in ideal.items() if m is not None and m < 0]
    both = [c for c in every_road if c in bumps]
    most = max(laws, key=lambda c: laws[c]["roads"]["meets"]["all"])
    comfort = min(laws, key=lambda c: laws[c]["roads"]["wk"]["mean"])
    holding = min(laws, key=lambda c: laws[c]["roads"]["tire_load"]["mean"])
    return [
        f"- All four road targets in every road case: {_names(every_road)}. Most road cases meeting all "
        f"four: `{most}` ({laws[most]['roads']['meets']['all']}/{laws[most]['roads']['cases']}).",
        f"- Best mean comfort: `{comfort}` (Wk RMS {_pct(laws[comfort]['roads']['wk']['mean'])}); best mean road "
        f"holding: `{holding}` (tire load RMS {_pct(laws[holding]['roads']['tire_load']['mean'])}).",
        f"- All 16 bump targets with the ideal valve: {_names(bumps)}. Bump and road targets together: "
        f"{_names(both)}.",
    ]


def _g(value) -> str:
    return "-" if value is None else f"{float(value):+.2f}"


def bound_table(summary: dict) -> str:
    """README's bound table: per law of the bound study, the mean / worst gap closure G over the
    cases where G is defined, and in how many solved cases the law breaks the bound's constraints;
    above it, which cases the study holds (whole study file or not)."""
    whole = "the whole study file" if summary["whole_study"] else (
        f"not the whole study file: {summary['not_run']} of its {summary['cases_in_study']} cases not run")
    wall = sum(float(r.get("wall_s", 0.0)) for r in summary["runs"])
    workers = sorted({r.get("workers") for r in summary["runs"]} - {None})
    lead = (
        f"Bound study `{summary['study']}` (`report/bound/`, made by `bash scripts/bound.sh`): "
        f"{summary['cases_stored']} cases ({whole}), {summary['solved']} solved, {summary['unsolved']} unsolved, "
        f"{summary['errors']} failed; G defined on {summary['g_defined_cases']}; {wall / 60:.0f} min of wall time on "
        f"{'/'.join(str(w) for w in workers) or '?'} workers of a shared 2-core machine. "
        "G = (J_passive - J_law) / (J_passive - J_bound) on the Wk-weighted RMS body acceleration, the bound "
        "being the best command sequence a local optimiser found with the whole road known, under passive's tire "
        "load RMS and strut travel ([docs/bound.md](docs/bound.md)): 1 reaches the bound, 0 is passive. Worst = "
        "the least G. A law that breaks those constraints on a case still has its G counted in the first "
        "column; the last two say on how many cases it does, and its G over the cases where it keeps them."
    )
    lines = [
        *textwrap.wrap(lead, 96, break_on_hyphens=False),
        "",
        "| law | G mean / worst | cases | breaks the constraints in | G mean / worst where it keeps them |",
        "|---|---|---|---|---|",
    ]
    if not summary["g_defined_cases"]:
        lines[:0] = [*textwrap.wrap(
            f"**No G is defined yet**: of the {summary['cases_stored']} cases run, {summary['solved']} solved "
            f"with a bound gain of at least {100 * summary['gap_min_rel']:g} % over passive (each start's status "
            "per case in `report/bound/report.md`), so the table below is empty.", 96, break_on_hyphens=False), ""]
    for name, e in summary["laws"].items():
        if name == "passive":
            continue
        lines.append(f"| `{name}` | {_g(e['mean_g'])} / {_g(e['worst_g'])} | {e['cases']} "
                     f"| {e['breaks_constraints']}/{summary['solved']} "
                     f"| {_g(e['mean_g_keeping'])} / {_g(e['worst_g_keeping'])} ({e['cases_keeping']}) |")
    wk = summary.get("wk_target")
    if wk and wk["j_bound_ratio_max"] is not None:
        out = wk["out_of_reach"]
        where = (f"the bound misses it on {len(out)} of the {summary['solved']} solved cases ({', '.join(out)}): "
                 "there a law's Wk target is to come within 10 % of J_bound" if out else
                 f"the bound reaches it on every one of the {summary['solved']} solved cases, so no case's Wk "
                 "target becomes \"within 10 % of J_bound\"")
        lines += ["", *textwrap.wrap(
            f"Is the Wk road target (Wk RMS <= {wk['ratio']:g} x passive) within reach of the bound? J_bound / "
            f"J_passive is at most {wk['j_bound_ratio_max']:.3f}: {where}. The bound minimises Wk RMS under "
            "passive's tire load and travel; it says nothing of whether the tire load target (0.95 x) is within "
            "reach as well.", 96, break_on_hyphens=False)]
    return "\n".join(lines)


# Headline figures of bench/run.py: (target, test on the value); "" and None: reported, no target.
BENCH_TARGETS: dict[str, tuple[str, Callable[[float], bool] | None]] = {
    "engine_rtf": (">= 200x", lambda v: v >= 200),
    "engine_vs_best_scipy": (">= 5x", lambda v: v >= 5),
    "engine_vs_python_control": ("", None),
    "sweep_speedup_2_workers": (">= 1.8x", lambda v: v >= 1.8),
    "ros_lockstep_rtf": (">= 1.5x", lambda v: v >= 1.5),
    "realtime_in_time_fraction": (">= 0.995", lambda v: v >= 0.995),
    "realtime_latency_p99_ms": ("<= 1 ms", lambda v: v <= 1.0),
    "realtime_missed_steps": ("<= 100", lambda v: v <= 100),
    "recorder_drops_1khz": ("0", lambda v: v == 0),
    "recorder_max_msgs_per_s": ("", None),
    "realtime_max_rate_hz_998": ("", None),
    "composed_lockstep_rtf": (">= 4x", lambda v: v >= 4.0),
    "composed_lockstep_speedup": ("", None),
    "composed_rss_mb": ("<= 350 MB", lambda v: v <= 350.0),
    "separate_rss_mb": ("", None),
    "composed_realtime_in_time_fraction": (">= 0.995", lambda v: v >= 0.995),
    "composed_realtime_latency_p99_ms": ("<= 1 ms", lambda v: v <= 1.0),
    "composed_realtime_missed_steps": ("<= 100", lambda v: v <= 100),
    "composed_max_rate_hz_995": ("", None),
    "rclpy_floor_two_process_per_s": ("", None),
    "rclpy_floor_one_process_per_s": ("", None),
    "separate_lockstep_floor_fraction": (">= 0.5", lambda v: v >= 0.5),
    "composed_lockstep_floor_fraction": (">= 0.5", lambda v: v >= 0.5),
    "foxglove_without_in_time_fraction": ("", None),
    "foxglove_with_in_time_fraction": (">= 0.995", lambda v: v >= 0.995),
    "foxglove_without_latency_p99_ms": ("", None),
    "foxglove_with_latency_p99_ms": ("<= 1 ms", lambda v: v <= 1.0),
    "node_discovery_max_s": ("<= 2 s", lambda v: v <= 2.0),
    "node_rss_max_mb_road_recorder_player": ("< 100 MB", lambda v: v < 100.0),
}


BENCH_RESULTS = ROOT / "bench" / "results"
LATEST = "latest.json"  # what bench/run.py writes by default; git-ignored until added with --add-bench


def bench_runs(folder: Path = BENCH_RESULTS) -> list[tuple[str, dict]]:
    """The committed benchmark runs: (file name, JSON) of every ``*.json`` of ``folder`` but
    latest.json, newest first (by the run's ``date``)."""
    runs = [(p.name, json.loads(p.read_text())) for p in sorted(folder.glob("*.json")) if p.name != LATEST]
    return sorted(runs, key=lambda nd: dt.datetime.fromisoformat(nd[1]["date"]), reverse=True)


def _sections(doc: dict) -> list[str]:
    """The sections a run ran: its detail dicts (every JSON object but the machine and unmeasured)."""
    return [k for k, v in doc.items() if isinstance(v, dict) and k not in ("machine", "unmeasured")]


def bench_command(doc: dict) -> str:
    """The command that made a run: ``command`` when the JSON says it, else from its sections."""
    if "command" in doc:
        return doc["command"]
    quick = " --quick" if doc.get("quick") else ""
    only = "" if not any(k in BENCH_TARGETS for k in doc.get("skipped", [])) else f" --only {','.join(_sections(doc))}"
    return f"python bench/run.py{quick}{only}"


def _machine(m: dict) -> str:
    ram = f", {m['ram_gb']:.0f} GB" if m.get("ram_gb") else ""
    return f"{m.get('cpu_model', '?')}, {m.get('cores', '?')} cores{ram}, Python {m.get('python', '?')}, " \
        f"numba {m.get('numba', '?')}"


def _cpus(m: dict) -> str:
    pinned = m.get("graph_cpus")
    if pinned is None:
        return "?"
    return ("plant, controller: CPU {plant}; recorder, road: CPU {road}".format(**pinned) if pinned
            else "placed by the OS")


def _capacity(m: dict) -> str:
    if "cpu_capacity_at_start" in m and "cpu_capacity_at_end" in m:
        return f"{m['cpu_capacity_at_start']:.2f} / {m['cpu_capacity_at_end']:.2f}"
    return "?"


def bench_table(runs: list[tuple[str, dict]]) -> str:
    """docs/benchmarks.md's figures: every figure of BENCH_TARGETS from the newest committed run
    that measured it (or failed to: then "not measured"), its target, whether it is met and the
    run; above it, the runs the table draws on (date, command, machine, cpu_capacity, where the
    graph's nodes ran)."""
    if not runs:
        raise SystemExit(f"no benchmark JSON in {BENCH_RESULTS} (add one with --add-bench FILE)")
    rows, used = [], []
    for key, (target, ok) in BENCH_TARGETS.items():
        found = next(((name, doc) for name, doc in runs if key in doc or key in doc.get("unmeasured", {})), None)
        if found is None:
            continue
        name, doc = found
        if name not in used:
            used.append(name)
        run = f"[{used.index(name) + 1}]"
        v = doc.get(key)
        if v is None:
            rows.append(f"| `{key}` | not measured | {target} | {'' if ok is None else '**no**'} | {run} |")
            continue
        text = f"{v:.4g}" if isinstance(v, float) else str(v)
        rows.append(f"| `{key}` | {text} | {target} | {'' if ok is None else ('yes' if ok(v) else '**no**')} | {run} |")
    head = ["| run | date (UTC) | command | machine | `cpu_capacity` start / end | graph nodes |",
            "|---|---|---|---|---|---|"]
    transcribed: dict[str, list[str]] = {}  # note -> the runs it is about
    for i, name in enumerate(used, 1):
        doc = dict(runs)[name]
        m = doc.get("machine", {})
        head.append(f"| [{i}] `bench/results/{name}` | {doc['date']} | `{bench_command(doc)}` | {_machine(m)} "
                    f"| {_capacity(m)} | {_cpus(m)} |")
        if doc.get("transcribed_from"):
            transcribed.setdefault(doc["transcribed_from"], []).append(f"[{i}]")
    notes = [f"{', '.join(ids)}: {note}." for note, ids in transcribed.items()]
    table = ["| figure | value | target | met | run |", "|---|---|---|---|---|", *rows]
    return "\n".join([*head, "", *notes, *([""] if notes else []), *table])


def add_bench(src: Path, folder: Path = BENCH_RESULTS) -> Path:
    """Copy a benchmark JSON of ``bench/run.py`` into ``folder`` as ``<date>.json`` (a committed run);
    a ``--quick`` run, a file without ``date`` or one already there is refused (ValueError, one line)."""
    try:
        doc = json.loads(src.read_text())
        when = dt.datetime.fromisoformat(doc["date"]).astimezone(dt.UTC)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"--add-bench {src}: not a benchmark JSON with a date ({exc})") from None
    if doc.get("quick"):
        raise ValueError(f"--add-bench {src}: a --quick run (CI size) does not give the benchmark's figures")
    dest = folder / f"{when:%Y-%m-%dT%H%MZ}.json"
    if dest.exists():
        raise ValueError(f"--add-bench {src}: {dest} exists (a run of the same minute)")
    folder.mkdir(parents=True, exist_ok=True)
    write_atomic(dest, src.read_text())
    return dest


def replace_block(text: str, name: str, body: str, where: str) -> str:
    """``text`` with the lines between the ``name`` markers replaced by ``body``."""
    pattern = re.compile(rf"(<!-- {name}:begin -->\n)(?:.*?\n)?(<!-- {name}:end -->)", re.S)
    if not pattern.search(text):
        raise SystemExit(f"{where}: no <!-- {name}:begin --> ... <!-- {name}:end --> block")
    return pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--report", default=str(ROOT / "report"),
                    help="folder of metrics.json, robustness/summary.json and bound/summary.json (default: report)")
    ap.add_argument("--add-bench", type=Path, metavar="FILE",
                    help="first copy this benchmark JSON (bench/run.py's bench/results/latest.json) into "
                    "bench/results/ as <date>.json, to be committed")
    args = ap.parse_args()
    if args.add_bench is not None:
        try:
            print(f"added {add_bench(args.add_bench).relative_to(ROOT)}")
        except ValueError as exc:
            print(exc, file=sys.stderr)
            return 2
    blocks: dict[str, dict[str, Callable[[], str]]] = {
        "README.md": {
            "results": lambda: results_table(json.loads((Path(args.report) / "metrics.json").read_text())),
            "robustness": lambda: robustness_table(
                json.loads((Path(args.report) / "robustness" / "summary.json").read_text())
            ),
            "bound": lambda: bound_table(json.loads((Path(args.report) / "bound" / "summary.json").read_text())),
        },
        "docs/model.md": {"model_params": markdown_table},
        "docs/ros.md": {"topics": readme_table, "params": node_markdown_table,
                        "model_groups": model_groups_markdown_table},
        "docs/benchmarks.md": {"bench": lambda: bench_table(bench_runs())},
    }
    for rel, makers in blocks.items():
        path = ROOT / rel
        text = path.read_text(encoding="utf-8")
        for name, make in makers.items():
            text = replace_block(text, name, make(), rel)
        write_atomic(path, text)
        print(f"updated {rel}: {', '.join(makers)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
