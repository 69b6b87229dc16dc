"""Reproducible search of the LQR weights q (5) and r (2) of the fl_lqr controller.

The paper chose q and r "by trial and error". This program states an objective
and searches it:

    objective(q, r) = max over the 16 entries of the paper's Tables 2 and 3
                      of (change vs passive [%] + required reduction [%])

where the required reduction is the paper's reported one (8.3, 11.5, 7.7; 6.7,
9.1, 15.6, 26.3 %) for those 7 entries and 0 for the other 9. An objective
below 0 means every target of the control issue is met; the value is the
margin of the worst entry.

Search: ``--samples`` points of a seeded log-uniform random design over
(q1, q2, q3, q4 = q5, r2) with r1 = 1 (the gain is invariant to a common scale), evaluated
through the sweep's map (:func:`susp_ros.studies.cluster.map_runs`) on a local Dask cluster
(``--workers``) or an existing one (``--scheduler``), then ``--refine`` Nelder-Mead evaluations
from the best point, in this process. The same seed and counts give the same weights;
``--budget-s`` only stops early (and says so; the sampled design always completes). Writes the
weights and the objective to the params file and ``report/tuning.json``, plus the trade-off data (body
acceleration RMS vs maximum suspension deflection over all evaluated weights)
as ``report/tradeoff.png``.

    python -m susp_ros.tune [--seed 0] [--samples 160] [--refine 120] [--budget-s 900]

``--objective pattern`` searches the weights that reproduce the paper's pattern of changes
instead: the RMS over the 16 entries of (our change vs passive - the paper's change), in
percentage points. Either way tuning.json holds both figures of the best weights.

Other controllers (``--controller NAME``, any controller class with a
``tuning_space`` of (config key, low, high) entries, e.g. ``bounded_hybrid``):
the same objective over those parameters, searched in coordinates normalized to
[0, 1] per key: the current config values plus ``--samples`` seeded uniform
points, evaluated on the Dask cluster, then ``--refine`` Nelder-Mead evaluations from
each of the ``--starts`` best points. Writes ``report/tuning_<name>.json`` and
``report/tradeoff_<name>.png``; the chosen values go into the params file only
with ``--write``.

    python -m susp_ros.tune --controller bounded_hybrid [--seed 0] [--samples 1000] [--refine 400] [--write]
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from susp_ros.analysis import road_targets
from susp_ros.analysis.tables import pattern_offset, target_verdicts
from susp_ros.apps.cli import ArgumentParser, check_run_size, user_errors
from susp_ros.apps.config_edit import update_params_file
from susp_ros.engine import study
from susp_ros.errors import InputError
from susp_ros.files import check_output_dir, check_writable, write_atomic
from susp_ros.model.params import default_config_path, load_params
from susp_ros.model.scenarios import PAPER_SCENARIOS
from susp_ros.studies.cluster import local_cluster, map_runs
from susp_ros.studies.designs import sampled_designs, values_of

# log10 bounds of (q1 z_b, q2 theta, q3 mean deflection, q4 = q5 wheel accelerations, r2 roll input).
# One weight for both wheels: the vehicle is symmetric, and unequal wheel weights make the
# gain asymmetric, so that a symmetric road (same_time) would roll the body.
LOWER = np.array([0.0, 0.0, 0.0, -4.0, -2.0])
UPPER = np.array([10.0, 10.0, 10.0, 4.0, 2.0])
DIM = LOWER.size
OBJECTIVES = {
    "targets": "max over Table 2/3 entries of (change vs passive % + required reduction %)",
    "pattern": "RMS over Table 2/3 entries of (change vs passive % - the paper's change %), percentage points",
    "robust": "mean over the design's road cases of the case's road-target shortfall max(0, worst margin) [%] "
    "(susp_ros.analysis.road_targets), plus 0.25 x the bump targets' shortfall max(0, margin) [%], plus 0.1 x the "
    "mean change of the Wk RMS vs passive over the design's road cases [%]",
    "no_worse": "as robust, with the road limits at 1 x passive (no worse than passive on any design road case) and "
    "the bump targets reported but not scored",
}
ROBUST_OBJECTIVES = ("robust", "no_worse")
#: The design subset of ``--objective robust`` (a study file; its controller is replaced by the candidate).
DEFAULT_DESIGN = Path(__file__).resolve().parents[2] / "config" / "studies" / "design.yaml"
# Weights of the robust objective: roads first (the mean shortfall over the road cases), the bump
# targets' shortfall at a quarter of that, and 10 % of mean comfort worth 1 point of shortfall.
BUMP_WEIGHT, COMFORT_WEIGHT = 0.25, 0.1

_STATE: dict = {}


def _init(config: str, objective: str = "targets", design: str | Path | None = None) -> None:
    _STATE["objective"] = objective
    params = load_params(config)
    passive = {s: _metrics(study.run_one(params, {"scenario": s, "controller": "passive"})) for s in PAPER_SCENARIOS}
    _STATE.update(params=params, passive=passive)
    if objective in ROBUST_OBJECTIVES:
        specs, inputs = study.load_study(design or DEFAULT_DESIGN, params)
        specs = [{**spec, "controller": "passive"} for spec in specs]
        rows = [study.run_one(params, spec) for spec in specs]
        bad = next((r for r in rows if r.get("error") is not None), None)
        if bad is not None:
            raise InputError(f"--design {design or DEFAULT_DESIGN}: passive fails on {bad['scenario']}: {bad['error']}")
        _STATE.update(design=specs, design_inputs=inputs, design_passive=rows)


@contextlib.contextmanager
def design_session(config: str | None, objective: str, design: str | Path | None, client=None):
    """For the body of the ``with``: the config, its passive runs (and those of the design subset
    for a robust ``objective``) ready, and ``client`` (a Dask client, or None: this process) running
    the candidates' rows of :func:`evaluate_controllers` and :func:`run_rows`."""
    _init(config, objective, design)
    _STATE["client"] = client
    try:
        yield
    finally:
        _STATE.pop("client", None)


def _design_name(design: str | None) -> str:
    """The design file as given, or the default's path in the repository."""
    return str(design) if design else str(DEFAULT_DESIGN.relative_to(DEFAULT_DESIGN.parents[2]))


def _is_bump(spec: dict) -> bool:
    return spec["scenario"] in PAPER_SCENARIOS


def robust_record(base: dict, rows: list[dict]) -> dict:
    """``base`` with the robust objective of one candidate's rows (one per design spec, in order)."""
    record = {**base, "objective": math.inf, "margin": math.inf, "road_worst": math.inf,
              "mean_wk_change_pct": math.inf, "pattern_error_pp": math.inf, "entries": [], "roads": []}
    entries, extra, roads = [], {}, []
    for spec, row, passive in zip(_STATE["design"], rows, _STATE["design_passive"], strict=True):
        if row.get("error") is not None:
            return record
        if _is_bump(spec):
            m, p = _metrics(row), _metrics(passive)
            if m is None:
                return record
            s = spec["scenario"]
            entries += [{"scenario": s, **v} for v in target_verdicts(m, p, s)]
            extra[s] = {"acc_rms": m["body_acceleration"]["rms"], "defl_max": m["suspension_deflection"]["max"]}
            continue
        if not all(math.isfinite(float(row[c])) for c in road_targets.TARGET_COLUMNS):
            return record
        limits = road_targets.NO_WORSE if _STATE["objective"] == "no_worse" else road_targets.RATIO_TARGETS
        margins = road_targets.road_margins(row, passive, limits)
        roads.append({"case": dict(road_targets.case_key(spec, _STATE["design_inputs"])), "margins": margins,
                      "wk_change_pct": road_targets.change_pct(row["wk_rms_body_acceleration"],
                                                               passive["wk_rms_body_acceleration"])})
    margin = max(e["change_pct"] - e["required_pct"] for e in entries) if entries else -math.inf
    road_worst = max((max(r["margins"].values()) for r in roads), default=-math.inf)
    mean_wk = sum(r["wk_change_pct"] for r in roads) / len(roads) if roads else 0.0
    shortfall = sum(max(0.0, max(r["margins"].values())) for r in roads) / len(roads) if roads else 0.0
    bump_weight = 0.0 if _STATE["objective"] == "no_worse" else BUMP_WEIGHT
    objective = shortfall + bump_weight * max(0.0, margin) + COMFORT_WEIGHT * mean_wk
    record.update(objective=float(objective), margin=float(margin), road_worst=float(road_worst),
                  road_shortfall=float(shortfall),
                  mean_wk_change_pct=float(mean_wk), pattern_error_pp=pattern_error(entries) if entries else math.inf,
                  entries=entries, extra=extra, roads=roads)
    return record


def _metrics(row: dict) -> dict | None:
    """The nested metrics of a sweep row (None for a failed run or a non-finite one)."""
    if row.get("error") is not None:
        return None
    nested = study.unflatten(row)
    if not all(math.isfinite(nested[k]["rms"]) for k in ("body_acceleration", "suspension_deflection")):
        return None
    return nested


def run_rows(specs: list[dict]) -> list[dict]:
    """Rows of ``specs`` through the sweep's map (:func:`susp_ros.studies.cluster.map_runs`) when a Dask
    client is up (the design phase), else in this process (the same :func:`study.run_one`)."""
    client = _STATE.get("client")
    if client is None:
        return [study.run_one(_STATE["params"], spec) for spec in specs]
    batch = study.default_batch_size(len(specs), max(1, len(client.scheduler_info()["workers"])))
    return map_runs(client, _STATE["params"], specs, None, batch)


def _record(base: dict, rows: list[dict]) -> dict:
    """``base`` with the objective and per-entry details of one candidate's rows (one per paper scenario)."""
    record = {**base, "objective": math.inf, "margin": math.inf, "pattern_error_pp": math.inf, "entries": []}
    entries, extra = [], {}
    for s, row in zip(PAPER_SCENARIOS, rows, strict=True):
        m = _metrics(row)
        if m is None:
            return record
        for v in target_verdicts(m, _STATE["passive"][s], s):
            entries.append({"scenario": s, **v})
        extra[s] = {"acc_rms": m["body_acceleration"]["rms"], "defl_max": m["suspension_deflection"]["max"]}
    margin = max(e["change_pct"] - e["required_pct"] for e in entries)
    pattern = pattern_error(entries)
    objective = pattern if _STATE.get("objective") == "pattern" else margin
    record.update(objective=float(objective), margin=float(margin), pattern_error_pp=pattern, entries=entries,
                  extra=extra)
    return record


def weights_of(z: np.ndarray) -> tuple[list[float], list[float]]:
    w = 10.0 ** np.clip(z, LOWER, UPPER)
    return [float(w[0]), float(w[1]), float(w[2]), float(w[3]), float(w[3])], [1.0, float(w[4])]


def _fl_specs(z) -> tuple[dict, list[dict]]:
    q, r = weights_of(np.asarray(z, float))
    base = {"z": list(map(float, z)), "q": q, "r": r}
    return base, [{"scenario": s, "controller": "fl_lqr", "control.q": q, "control.r": r} for s in PAPER_SCENARIOS]


def evaluate_many(zs: list) -> list[dict]:
    """Records of fl_lqr weight vectors ``zs`` (log10 coordinates), their runs mapped together."""
    pairs = [_fl_specs(z) for z in zs]
    if _STATE.get("objective") in ROBUST_OBJECTIVES:
        pairs = [(base, _robust_specs("fl_lqr", {"control.q": base["q"], "control.r": base["r"]})) for base, _ in pairs]
        rows = run_rows([spec for _, specs in pairs for spec in specs])
        n = len(_STATE["design"])
        return [robust_record(base, rows[i * n : (i + 1) * n]) for i, (base, _) in enumerate(pairs)]
    rows = run_rows([spec for _, specs in pairs for spec in specs])
    n = len(PAPER_SCENARIOS)
    return [_record(base, rows[i * n : (i + 1) * n]) for i, (base, _) in enumerate(pairs)]


def evaluate(z: np.ndarray) -> dict:
    """Objective and per-entry details of one weight vector (log10 coordinates)."""
    return evaluate_many([z])[0]


def pattern_error(entries: list[dict]) -> float:
    """RMS over the table entries of how far our change vs passive lies from the changes the paper's
    printed digits allow (reporting.pattern_offset) [percentage points]."""
    offs = [pattern_offset(e["change_pct"], e["scenario"], e["metric"], e["kind"]) for e in entries]
    return float(math.sqrt(sum(o * o for o in offs) / len(offs)))


def tunable_controllers() -> dict[str, tuple]:
    """Controllers other than fl_lqr that declare a ``tuning_space``: name -> space."""
    from susp_ros.control import CONTROLLERS

    return {n: tuple(c.tuning_space) for n, c in CONTROLLERS.items() if getattr(c, "tuning_space", None)}


def _ctl_specs(name: str, space: tuple, u) -> tuple[dict, list[dict]]:
    values = values_of(space, u)
    base = {"u": list(map(float, np.clip(u, 0.0, 1.0))), "values": values}
    return base, [{"scenario": s, "controller": name, **values} for s in PAPER_SCENARIOS]


def _robust_specs(name: str, values: dict) -> list[dict]:
    """The design specs with controller ``name`` and the candidate's ``values`` (which win over the spec's)."""
    return [{**spec, "controller": name, **values} for spec in _STATE["design"]]


def evaluate_controllers(name: str, space: tuple, us: list) -> list[dict]:
    """Records of controller ``name`` at normalized coordinates ``us``, their runs mapped together."""
    pairs = [_ctl_specs(name, space, u) for u in us]
    if _STATE.get("objective") in ROBUST_OBJECTIVES:
        return evaluate_records(name, [base for base, _ in pairs])
    rows = run_rows([spec for _, specs in pairs for spec in specs])
    n = len(PAPER_SCENARIOS)
    return [_record(base, rows[i * n : (i + 1) * n]) for i, (base, _) in enumerate(pairs)]


def evaluate_records(name: str, bases: list[dict]) -> list[dict]:
    """Robust records (:func:`robust_record`) of controller ``name`` on the design subset, one per
    ``bases`` entry (a dict whose ``values`` are the config values of the candidate), their runs
    mapped together."""
    pairs = [(base, _robust_specs(name, base["values"])) for base in bases]
    rows = run_rows([spec for _, specs in pairs for spec in specs])
    n = len(_STATE["design"])
    return [robust_record(base, rows[i * n : (i + 1) * n]) for i, (base, _) in enumerate(pairs)]


def design_runs() -> int:
    """Runs of one candidate on the design subset (after :func:`design_session`)."""
    return len(_STATE["design"])


def evaluate_controller(name: str, space: tuple, u: np.ndarray) -> dict:
    """Objective and per-entry details of controller ``name`` at normalized coordinates ``u``."""
    return evaluate_controllers(name, space, [u])[0]


@contextlib.contextmanager
def dask_client(args):
    """The Dask client of the design phase: ``--scheduler`` or a local cluster of ``--workers``."""
    from distributed import Client

    if args.scheduler:
        with Client(args.scheduler, timeout="20s") as client:
            yield client
        return
    with local_cluster(args.workers or os.cpu_count() or 1) as cluster, Client(cluster) as client:
        yield client


def tune_controller(args, name: str, space: tuple, started: float) -> int:
    """Search of ``space`` for controller ``name`` (see the module docstring)."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    robust = args.objective in ROBUST_OBJECTIVES
    _init(args.config, args.objective if robust else "targets", args.design)
    dim = len(space)
    design = sampled_designs(space, _STATE["params"], args.seed, args.samples)
    with dask_client(args) as client:  # the design through the sweep's map; the refinement in this process
        _STATE["client"] = client
        try:
            evals = evaluate_controllers(name, space, design)
        finally:
            _STATE.pop("client", None)
    best = min(evals, key=lambda d: d["objective"])
    print(f"[tune] {name} {len(design)} samples, best objective {best['objective']:+.2f} %", file=sys.stderr)
    stopped_early = time.monotonic() - started > args.budget_s
    order = sorted(range(len(evals)), key=lambda i: evals[i]["objective"])
    if not stopped_early and args.refine > 0:
        for rank, i in enumerate(order[: args.starts]):
            start = np.asarray(evals[i]["u"])
            if not math.isfinite(evals[i]["objective"]):
                continue

            def f(u):
                if time.monotonic() - started > args.budget_s:
                    return math.inf
                e = evaluate_controller(name, space, u)
                evals.append(e)
                return e["objective"]

            minimize(f, start, method="Nelder-Mead",
                     options={"maxfev": args.refine, "initial_simplex": start + np.vstack(
                         [np.zeros(dim), 0.1 * np.eye(dim)])})
            best = min(evals, key=lambda d: d["objective"])
            print(f"[tune] {name} refine {rank + 1}/{args.starts} best objective {best['objective']:+.2f} %",
                  file=sys.stderr)
        stopped_early = time.monotonic() - started > args.budget_s
    best = min(evals, key=lambda d: d["objective"])
    elapsed = time.monotonic() - started
    doc = {
        "controller": name,
        "objective_definition": OBJECTIVES[args.objective if robust else "targets"],
        "objective": best["objective"],
        "all_targets_met": best["margin"] < 0 and all(e["met"] for e in best["entries"]),
        "values": best["values"],
        "entries": best["entries"],
        "search_space": [{"key": k, "low": lo, "high": hi} for k, lo, hi in space],
        "seed": args.seed,
        "samples": args.samples,
        "refine": args.refine,
        "starts": args.starts,
        "evaluations": len(evals),
        "elapsed_s": elapsed,
        "stopped_by_budget": stopped_early,
    }
    if robust:
        doc.update(robust_summary(args, best, evals))
    suffix = f"_{args.objective}" if robust else ""
    write_atomic(out / f"tuning_{name}{suffix}.json", json.dumps(doc, indent=2) + "\n")
    plot_tradeoff(evals, _STATE["passive"], best, out / f"tradeoff_{name}{suffix}.png", label=name)
    if robust:
        plot_front(evals, best, out / f"front_{name}.png", label=name)
    if args.write and math.isfinite(best["objective"]):
        update_params_file(args.config, best["values"], {})
    keys = ("controller", "objective", "all_targets_met", "values", "evaluations", "elapsed_s")
    if robust:
        keys += ("bump_margin", "road_worst_margin", "mean_wk_change_pct")
    print(json.dumps({k: doc[k] for k in keys}))
    print_entries(best)
    return 0


def robust_summary(args, best: dict, evals: list[dict]) -> dict:
    """The fields a robust design adds to its tuning JSON: the design, the best point's bump margin,
    its roads' worst margin, shortfall and mean Wk change, its road cases and the Pareto front."""
    return {
        "design": _design_name(args.design),
        "bump_margin": best["margin"],
        "road_worst_margin": best["road_worst"],
        "road_shortfall": best["road_shortfall"],
        "mean_wk_change_pct": best["mean_wk_change_pct"],
        "road_cases": best["roads"],
        "front": pareto_front(evals),
    }


def print_entries(best: dict) -> None:
    """One line per target entry of the best point: change, requirement, verdict."""
    for e in best["entries"]:
        print(f"  {e['scenario']:14s} {e['metric']:22s} {e['kind']}  {e['change_pct']:+7.1f} %  "
              f"(required {e['required_pct']:+.1f} %) {'ok' if e['met'] else 'NOT MET'}")


def plot_tradeoff(evals: list[dict], passive: dict, best: dict, path: Path, label: str = "fl_lqr") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, s in zip(axes, PAPER_SCENARIOS, strict=True):
        pts = [(e["extra"][s]["defl_max"], e["extra"][s]["acc_rms"]) for e in evals if s in e.get("extra", {})]
        if pts:
            d, a = np.array(pts).T
            what = "weights" if label == "fl_lqr" else "parameters"
            ax.scatter(1e3 * d, a, s=6, alpha=0.5, label=f"{label}, evaluated {what}")
        ax.scatter(
            [1e3 * passive[s]["suspension_deflection"]["max"]], [passive[s]["body_acceleration"]["rms"]],
            color="k", marker="s", label="passive",
        )
        if s in best.get("extra", {}):
            ax.scatter([1e3 * best["extra"][s]["defl_max"]], [best["extra"][s]["acc_rms"]], color="r", marker="*",
                       s=80, label="chosen")
        ax.set_xlabel("max suspension deflection (mm)")
        ax.set_ylabel("RMS body acceleration (m/s²)")
        ax.set_title(s)
        ax.grid(True, lw=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def pareto_front(evals: list[dict]) -> list[dict]:
    """The designs no other evaluated design beats on both the worst bump margin and the mean road Wk
    change (both lower is better), sorted by the bump margin."""
    pts = [e for e in evals if math.isfinite(e["objective"])]

    def key(e: dict) -> tuple[float, float]:
        return e["margin"], e["mean_wk_change_pct"]

    def beaten(e: dict) -> bool:
        return any(key(o) != key(e) and key(o)[0] <= key(e)[0] and key(o)[1] <= key(e)[1] for o in pts)

    front = [e for e in pts if not beaten(e)]
    front.sort(key=lambda e: e["margin"])
    def values(e: dict) -> dict:
        return e["values"] if "values" in e else {"control.q": e["q"], "control.r": e["r"]}

    return [{"bump_margin": e["margin"], "mean_wk_change_pct": e["mean_wk_change_pct"],
             "road_worst_margin": e["road_worst"], "values": values(e)} for e in front]


def plot_front(evals: list[dict], best: dict, path: Path, label: str) -> None:
    """Worst bump margin against the mean road Wk change of every design evaluated, the front marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = np.array([(e["margin"], e["mean_wk_change_pct"], e["road_worst"]) for e in evals
                    if math.isfinite(e["objective"])])
    front = np.array([(f["bump_margin"], f["mean_wk_change_pct"]) for f in pareto_front(evals)])
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    if pts.size:
        ok = pts[:, 2] <= 0
        ax.scatter(pts[~ok, 0], pts[~ok, 1], s=6, alpha=0.4, color="0.6", label="a road target missed")
        ax.scatter(pts[ok, 0], pts[ok, 1], s=8, alpha=0.7, color="tab:blue", label="every design road target met")
    if front.size:
        ax.plot(front[:, 0], front[:, 1], color="tab:orange", lw=1, marker=".", label="front (both lower is better)")
    ax.scatter([best["margin"]], [best["mean_wk_change_pct"]], color="r", marker="*", s=90, label="chosen")
    ax.axvline(0.0, color="k", lw=0.6, ls="--")
    ax.set_xlabel("worst bump margin [%] (< 0: all 16 targets met)")
    ax.set_ylabel("mean Wk RMS change vs passive, design roads [%]")
    ax.set_title(f"{label}: designs evaluated")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_pattern(evals: list[dict], best: dict, path: Path) -> None:
    """The measured trade-off of fl_lqr's tuning: pattern error vs the targets' margin of every weight vector
    evaluated, with the law that changes nothing (pattern error = RMS of the paper's own changes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = np.array([(e["margin"], e["pattern_error_pp"]) for e in evals if math.isfinite(e["objective"])])
    none = pattern_error([{**e, "change_pct": 0.0} for e in best["entries"]])
    fig, ax = plt.subplots(figsize=(6, 4))
    if pts.size:
        ax.scatter(pts[:, 0], pts[:, 1], s=6, alpha=0.5, label="fl_lqr, evaluated weights")
    ax.axhline(none, color="k", lw=0.8, ls="--", label=f"no change at all ({none:.1f} pp)")
    ax.scatter([best["margin"]], [best["pattern_error_pp"]], color="r", marker="*", s=80, label="chosen")
    ax.set_xlabel("targets margin: worst entry of (change + required reduction) [%]")
    ax.set_ylabel("pattern error vs the paper [pp]")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


#: Upper bounds of the search counts: a bigger design would not fit in memory or in a day.
MAX_SAMPLES = 100_000
MAX_REFINE = 100_000


def check_args(args, spaces: dict[str, tuple]) -> None:
    """Refuse impossible arguments before any work (InputError/UserError naming the option and the rule)."""
    if args.controller != "fl_lqr" and args.controller not in spaces:
        raise InputError(f"--controller {args.controller!r}: must be fl_lqr or one of {', '.join(spaces) or '(none)'}")
    if args.seed < 0:
        raise InputError(f"--seed: must be an integer >= 0 (got {args.seed})")
    for option, value, hi in (("--samples", args.samples, MAX_SAMPLES), ("--refine", args.refine, MAX_REFINE)):
        if not 0 <= value <= hi:
            raise InputError(f"{option}: must be an integer in 0..{hi} (got {value})")
    if not args.starts >= 1:
        raise InputError(f"--starts: must be an integer >= 1 (got {args.starts})")
    if not (math.isfinite(args.budget_s) and args.budget_s > 0):
        raise InputError(f"--budget-s: must be a finite number of seconds > 0 (got {args.budget_s})")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise InputError(f"--workers: must be an integer in 1..256 (got {args.workers})")
    if args.scheduler is not None and not str(args.scheduler).startswith(("tcp://", "tls://")):
        raise InputError(f"--scheduler {args.scheduler!r}: must be an address such as tcp://127.0.0.1:8786")
    params = load_params(args.config)
    check_output_dir(args.out, "--out")
    fl_writes = not args.no_write and args.objective not in ROBUST_OBJECTIVES  # fl_lqr keeps its weights unless told
    writes_config = (fl_writes or args.write) if args.controller == "fl_lqr" else args.write
    if writes_config:  # the chosen values are written back into the params file
        check_writable(args.config, "--config")
    check_run_size(params.road.duration, params.sim.control_rate, f"road.duration of {args.config}")


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m susp_ros.tune", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(default_config_path()))
    ap.add_argument("--out", default="report")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--samples", type=int, default=160)
    ap.add_argument("--refine", type=int, default=120)
    ap.add_argument("--budget-s", type=float, default=900.0)
    ap.add_argument("--no-write", action="store_true", help="leave the params file alone (fl_lqr)")
    ap.add_argument(
        "--controller",
        default="fl_lqr",
        help="fl_lqr (default: LQR weights) or a controller with a tuning_space, e.g. bounded_hybrid",
    )
    ap.add_argument("--starts", type=int, default=2, help="Nelder-Mead starts from the best samples (not fl_lqr)")
    ap.add_argument("--write", action="store_true", help="write the chosen values to the params file (not fl_lqr)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="the design phase on this Dask scheduler (default: a local cluster)")
    where.add_argument("--workers", type=int, help="local Dask workers of the design phase (default: the cores)")
    ap.add_argument("--design", help="study file of --objective robust's design cases (default: "
                    "config/studies/design.yaml)")
    ap.add_argument("--objective", choices=OBJECTIVES, default="targets",
                    help="targets = the worst entry's margin to the paper's reductions; pattern (fl_lqr) = "
                         "RMS of (our change - the paper's change) over the entries: reproduce the paper; robust = "
                         "the bump targets and the road targets of the --design cases together")
    args = ap.parse_args(argv)
    with user_errors():
        spaces = tunable_controllers()
        check_args(args, spaces)
        if args.controller != "fl_lqr":
            return tune_controller(args, args.controller, spaces[args.controller], time.monotonic())
    with user_errors():
        started = time.monotonic()
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        _init(args.config, args.objective, args.design)
        robust = args.objective in ROBUST_OBJECTIVES
        rng = np.random.default_rng(args.seed)
        current = load_params(args.config).control
        q = np.maximum(current.q, 1e-4)
        z0 = np.log10(np.r_[q[:3], np.sqrt(q[3] * q[4]), current.r[1] / current.r[0]])
        design = [np.clip(z0, LOWER, UPPER)] + [LOWER + (UPPER - LOWER) * rng.random(DIM) for _ in range(args.samples)]
        with dask_client(args) as client:  # the design through the sweep's map; the refinement here
            _STATE["client"] = client
            try:
                evals = evaluate_many(design)
            finally:
                _STATE.pop("client", None)
        best = min(evals, key=lambda d: d["objective"])
        stopped_early = time.monotonic() - started > args.budget_s
        if not stopped_early and args.refine > 0:

            def f(z):
                if time.monotonic() - started > args.budget_s:
                    return best["objective"]
                e = evaluate(z)
                evals.append(e)
                return e["objective"]

            minimize(f, np.asarray(best["z"]), method="Nelder-Mead",
                     options={"maxfev": args.refine, "initial_simplex": np.asarray(best["z"]) + np.vstack(
                         [np.zeros(DIM), 0.5 * np.eye(DIM)])})
            best = min(evals, key=lambda d: d["objective"])
            stopped_early = time.monotonic() - started > args.budget_s
        elapsed = time.monotonic() - started
        doc = {
            "objective_definition": OBJECTIVES[args.objective],
            "objective": best["objective"],
            "margin": best["margin"],
            "pattern_error_pp": best["pattern_error_pp"],
            "all_targets_met": best["margin"] < 0 and all(e["met"] for e in best["entries"]),
            "q": best["q"],
            "r": best["r"],
            "entries": best["entries"],
            "seed": args.seed,
            "samples": args.samples,
            "refine": args.refine,
            "evaluations": len(evals),
            "elapsed_s": elapsed,
            "stopped_by_budget": stopped_early,
        }
        if robust:
            doc.update(robust_summary(args, best, evals))
            write_atomic(out / f"tuning_fl_lqr_{args.objective}.json", json.dumps(doc, indent=2) + "\n")
            plot_front(evals, best, out / "front_fl_lqr.png", label="fl_lqr")
        else:
            write_atomic(out / "tuning.json", json.dumps(doc, indent=2) + "\n")
            plot_tradeoff(evals, _STATE["passive"], best, out / "tradeoff.png")
            plot_pattern(evals, best, out / "pattern_tradeoff.png")
        if ((not args.no_write and not robust) or args.write) and math.isfinite(best["objective"]):
            update_params_file(
                args.config,
                {"control.q": best["q"], "control.r": best["r"]},
                {"control.r": f"python -m susp_ros.tune --seed {args.seed} --objective {args.objective}: pattern error "
                 f"{best['pattern_error_pp']:.1f} pp, margin {best['margin']:+.2f} % (< 0 = all targets met)"},
            )
        print(json.dumps({k: doc[k] for k in ("objective", "margin", "pattern_error_pp", "all_targets_met", "q", "r",
                                              "evaluations", "elapsed_s")}))
        print_entries(best)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
