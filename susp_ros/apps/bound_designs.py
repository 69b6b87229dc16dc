"""A tuned law's designs against the bound: ``python -m susp_ros.bound designs --tuning FILE --bound DIR --out DIR``.

The measured front of a law's designs on three figures: the worst bump margin over the valve time
constants of the robustness study (0, 10, 20 ms; the 16 targets of the paper's tables, < 0: all
met), the mean Wk RMS change against passive on the design subset's roads (the tune's figure) and
the worst gap closure G over the solved cases of a bound study folder (the bound study's figure).
The designs are those of the tuning JSON (``python -m susp_ros.tune --objective robust``): the
config's values, the points its seed and ``samples`` drew (the same coordinates the tune
evaluated; its Nelder-Mead steps are not evaluated again), its best point, and with each
``--variant KEY=VALUE`` the shipped and the best with that setting. Every run goes through the
sweep's map on a local Dask cluster (``--workers``, on 127.0.0.1) or ``--scheduler``.

Writes ``DIR/designs_<law>.json`` (per design its values, bump margins per valve, design-road
figures, per bound case J, G and whether it keeps passive's limits; the front), ``.md`` and
``.png`` (mean Wk against worst G, coloured by the worst bump margin, each design labelled with its
design road cases meeting all four road targets, both fronts marked).

Checked before the result is written: passive's run of every bound case gives the folder's stored
J_passive and limits, and the shipped design's J on every case the law the folder scored
(``bound.sh --rescore-laws``), both within 1e-9; otherwise one line and exit 2, nothing written.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from susp_ros.apps import tune
from susp_ros.apps.cli import user_errors
from susp_ros.engine.study import parse_sets
from susp_ros.errors import InputError, UserError
from susp_ros.files import check_output_dir, write_atomic
from susp_ros.model.params import load_params
from susp_ros.studies import designs as ds
from susp_ros.studies.bound_study import CaseStore


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m susp_ros.bound designs", description=__doc__.splitlines()[0])
    ap.add_argument("--tuning", required=True, help="a robust tuning JSON (report/tuning_<law>_robust.json)")
    ap.add_argument("--bound", default="report/bound", help="a bound study folder (default report/bound)")
    ap.add_argument("--out", required=True, help="folder for designs_<law>.json, .md, .png")
    ap.add_argument("--variant", action="append", default=[], metavar="KEY=VALUE",
                    help="also the shipped and the best design with this setting (repeatable)")
    ap.add_argument("--config", help="params file (default: config/params.yaml)")
    ap.add_argument("--design", help="the design subset (default: the tuning JSON's)")
    ap.add_argument("--samples", type=int, help="only the first N of the tuning's sampled points (default all)")
    ap.add_argument("--cases", type=int, help="only the first N solved bound cases (default all)")
    ap.add_argument("--workers", type=int, help="local Dask worker processes on 127.0.0.1 (default: the CPUs)")
    ap.add_argument("--scheduler", help="an existing Dask scheduler (tcp://HOST:PORT) instead of a local cluster")
    return ap


def _read_tuning(path: str) -> dict:
    try:
        doc = json.loads(Path(path).read_text())
    except OSError as exc:
        raise InputError(f"--tuning {path}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"--tuning {path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    need = ("controller", "search_space", "seed", "samples", "values", "design")
    missing = [k for k in need if not isinstance(doc, dict) or k not in doc]
    if missing:
        raise InputError(f"--tuning {path}: not a robust tuning JSON (no {', '.join(missing)}; "
                         "python -m susp_ros.tune --objective robust writes one)")
    if doc["controller"] not in tune.tunable_controllers():
        raise InputError(f"--tuning {path}: controller {doc['controller']!r} is not a tunable law")
    return doc


def check_args(args) -> tuple[dict, list[dict], list, Path]:
    """The tuning JSON, the variants, the solved bound records (in case order) and the output folder;
    every refusal one line (InputError/UserError) before any run."""
    doc = _read_tuning(args.tuning)
    params = load_params(args.config)
    variants = [{k: v[0] for k, v in parse_sets([item], params, single=True).items()} for item in args.variant]
    for name, value, low in (("--samples", args.samples, 0), ("--cases", args.cases, 1)):
        if value is not None and value < low:
            raise InputError(f"{name}: must be an integer >= {low} (got {value})")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise InputError(f"--workers: must be an integer in 1..256 (got {args.workers})")
    if args.scheduler is not None and not str(args.scheduler).startswith(("tcp://", "tls://")):
        raise InputError(f"--scheduler {args.scheduler!r}: must be an address such as tcp://127.0.0.1:8786")
    bound = Path(args.bound)
    if not (bound / "cases").is_dir():
        raise InputError(f"--bound {bound}: not a bound study folder (no cases/; bash scripts/bound.sh makes one)")
    records = ds.solved_records(CaseStore(bound).records())
    if not records:
        raise UserError(f"--bound {bound}: no solved case")
    if args.cases is not None:
        records = records[: args.cases]
    out = check_output_dir(args.out, "--out")
    return doc, variants, records, out


def _shipped_check(name: str, records: list, shipped: dict) -> None:
    """The shipped design's J on each case must be the J the folder stored for the law."""
    for rec, case in zip(records, shipped["bound"]["cases"], strict=True):
        stored = rec["bound"]["laws"].get(name)
        if stored is None:
            continue
        if case["j"] is None or abs(case["j"] - float(stored["j"])) > ds.STORED_REL * abs(float(stored["j"])):
            raise UserError(f"--bound: case {rec['case']}: {name} at the config's values gives J {case['j']} against "
                            f"the stored {float(stored['j']):.9g}: the folder's laws were scored under another "
                            "config (bash scripts/bound.sh --rescore-laws)")


def _markdown(doc: dict) -> str:
    def pct(v):
        return "-" if v is None else f"{v:+.1f} %"

    def g(v):
        return "-" if v is None else f"{v:+.3f}"

    taus = list(dict.fromkeys(t for d in doc["designs"] for t in d["bumps"]["per_tau"]))
    lines = [f"# `{doc['controller']}`: its designs against the bound", "",
             f"{len(doc['designs'])} designs of `{doc['tuning']}` (the config's values, the tune's "
             f"{doc['samples']} sampled points of seed {doc['seed']}, its best point"
             + (", and the variants" if doc["variants"] else "") + f"), scored on the paper's bumps at "
             f"{', '.join(taus)}, on the {doc['design_road_cases']} road cases of `{doc['design']}` and on the "
             f"{doc['bound_cases']} solved cases of `{doc['bound']}`; {doc['runs']} runs in {doc['wall_s']:.0f} s. "
             "Front: no other design is at least as good on the worst bump margin, the mean Wk change and the "
             "worst G and better on one; with roads: the design road cases meeting all four road targets as a "
             "fourth figure.", "",
             "| design | front | front with roads | bump margin " + " / ".join(taus) + " | worst | mean Wk change, "
             "design roads | design road cases meeting all four | G mean / worst | breaks passive's limits in |",
             "|---|---|---|---|---|---|---|---|---|"]
    on_front, on_front4 = set(doc["front"]), set(doc["front_with_roads"])
    for i, d in enumerate(doc["designs"]):
        b = d["bumps"]
        per = " / ".join(pct(b["per_tau"].get(t, {}).get("margin_pct")) for t in taus)
        lines.append(f"| {d['label']} | {'yes' if i in on_front else ''} | {'yes' if i in on_front4 else ''} | "
                     f"{per} | {pct(b['worst_margin_pct'])} | "
                     f"{pct(d['mean_wk_change_pct'])} | {d['road_cases_all_met']}/{doc['design_road_cases']} | "
                     f"{g(d['bound']['mean_g'])} / {g(d['bound']['worst_g'])} | "
                     f"{d['bound']['breaks_constraints']}/{doc['bound_cases']} |")
    return "\n".join(lines) + "\n"


def _plot(doc: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = [(i, d) for i, d in enumerate(doc["designs"]) if ds.objectives(d) is not None]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    if pts:
        xs = [d["worst_g"] for _, d in pts]
        ys = [d["mean_wk_change_pct"] for _, d in pts]
        cs = [d["bump_worst_margin_pct"] for _, d in pts]
        sc = ax.scatter(xs, ys, c=cs, cmap="viridis", s=18)
        fig.colorbar(sc, ax=ax, label="worst bump margin over the valves [%]")
        for key, size, colour, label in (("front_with_roads", 120, "tab:gray", "front with roads"),
                                         ("front", 70, "tab:orange", "front")):
            on = [d for i, d in pts if i in set(doc[key])]
            ax.scatter([d["worst_g"] for d in on], [d["mean_wk_change_pct"] for d in on], s=size,
                       facecolors="none", edgecolors=colour, label=label)
        for _, d in pts:
            ax.annotate(str(d["road_cases_all_met"]), (d["worst_g"], d["mean_wk_change_pct"]), fontsize=5,
                        xytext=(3, 2), textcoords="offset points")
        for marker, label in (("*", "shipped"), ("^", "tuned best")):
            hit = [d for _, d in pts if d["label"] == label]
            if hit:
                ax.scatter([hit[0]["worst_g"]], [hit[0]["mean_wk_change_pct"]], marker=marker, s=110, color="r",
                           label=label)
    ax.axvline(0.8, color="k", lw=0.6, ls="--", label="target worst G 0.8")
    ax.set_xlabel(f"worst gap closure G over {doc['bound_cases']} bound cases (higher is better)")
    ax.set_ylabel("mean Wk RMS change vs passive, design roads [%]")
    ax.set_title(f"{doc['controller']}: designs against the bound")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    started = time.monotonic()
    with user_errors():
        doc_in, variants, records, out = check_args(args)
        name = doc_in["controller"]
        params = load_params(args.config)
        designs = ds.designs_of({**doc_in, "samples": doc_in["samples"] if args.samples is None
                                 else min(args.samples, int(doc_in["samples"]))}, params, variants)
        design_file = args.design or doc_in["design"]
        with tune.dask_client(args) as client, tune.design_session(args.config, "robust", design_file, client):
            road = tune.evaluate_records(name, [{"values": d.values} for d in designs])
            runs = len(designs) * tune.design_runs()
            specs = ds.bound_specs(records, "passive", {}) + ds.bump_specs("passive", {})
            for d in designs:
                specs += ds.bound_specs(records, name, d.values) + ds.bump_specs(name, d.values)
            rows = tune.run_rows(specs)
        runs += len(specs)
        n_b, n_u = len(records), len(ds.bump_specs("passive", {}))
        ds.check_passive(records, rows[:n_b])
        passive_bumps = rows[n_b : n_b + n_u]
        scored = []
        for i, (d, rec) in enumerate(zip(designs, road, strict=True)):
            at = n_b + n_u + i * (n_b + n_u)
            bound = ds.bound_scores(records, rows[at : at + n_b])
            bumps = ds.bump_scores(rows[at + n_b : at + n_b + n_u], passive_bumps)
            finite = math.isfinite(rec["objective"])
            scored.append({
                "label": d.label, "values": d.values, "bumps": bumps,
                "bump_worst_margin_pct": bumps["worst_margin_pct"],
                "mean_wk_change_pct": rec["mean_wk_change_pct"] if finite else None,
                "road_shortfall": rec.get("road_shortfall") if finite else None,
                "road_cases_all_met": sum(max(r["margins"].values()) <= 0 for r in rec["roads"]),
                "worst_g": bound["worst_g"], "bound": bound,
            })
        _shipped_check(name, records, scored[0])
        doc = {"controller": name, "tuning": args.tuning, "seed": doc_in["seed"],
               "samples": len(designs) - 2 - 2 * len(variants), "variants": variants, "design": design_file,
               "design_road_cases": max(len(r["roads"]) for r in road), "bound": args.bound,
               "bound_cases": len(records), "runs": runs, "wall_s": time.monotonic() - started, "designs": scored,
               "front": ds.front(scored), "front_with_roads": ds.front(scored, roads=True)}
        out.mkdir(parents=True, exist_ok=True)
        stem = out / f"designs_{name}"
        write_atomic(stem.with_suffix(".json"), json.dumps(doc, indent=1) + "\n")
        write_atomic(stem.with_suffix(".md"), _markdown(doc))
        _plot(doc, stem.with_suffix(".png"))
        best = max((scored[i] for i in doc["front"]), key=lambda d: d["worst_g"], default=None)
        print(json.dumps({"controller": name, "designs": len(scored),
                          "front": [scored[i]["label"] for i in doc["front"]],
                          "best_worst_g": None if best is None else best["worst_g"],
                          "shipped": {k: scored[0][k] for k in ("bump_worst_margin_pct", "mean_wk_change_pct",
                                                                  "worst_g")},
                          "wall_s": round(doc["wall_s"], 1)}))
    return 0
