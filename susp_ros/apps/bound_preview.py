"""The value of the road ahead: ``python -m susp_ros.bound preview --scenario S [--horizons H ...] --out DIR``.

For each preview horizon h (``--horizons``, default 0.1 0.25 0.5 1 s) the receding-horizon
sequence of :mod:`susp_ros.studies.bound_preview`: re-solved every ``--every`` control periods
(default 50) from the engine's state, with h of road known and the road held at its last known
height for ``--tail`` seconds after it (default 0.5), the first ``--every`` commands applied.
Each sequence is replayed through the engine; its J (Wk-weighted RMS body acceleration) is
compared with passive's and with the whole-road bound: the gap closure (J_passive - J_h) /
(J_passive - J_bound) is the share of what full road knowledge buys that h buys.

How each window keeps passive's tire load RMS (``--tire-price``): ``share`` (the default), its
share of the run's allowance as a soft constraint; a number, no constraint but that price on each
tire's window mean square dynamic load (over the limit's) in every window's cost; ``search``, the
price found on whole replays (:func:`~susp_ros.studies.bound_preview.priced_horizon`: 0, then 1
grown by 4 until a replay keeps passive's limits, then up to ``--price-steps`` prices aimed at
passive's tire load between the last two; the run of
least J that keeps them is the horizon's, every try is listed).

The whole-road bound is ``python -m susp_ros.bound``'s (:func:`susp_ros.studies.bound.solve_case`,
from its default starts), or read from ``--bound-from FILE`` (a metrics JSON of ``bound`` or a
case record of the bound study: its ``bound`` block; refused when that block's J_passive is not
this case's). Written: ``DIR/preview.json`` (per horizon: J, gap closure, tire load and travel
ratios, whether the replay keeps passive's limits, per window IPOPT's status, iterations, wall
time, slacks and each tire's share of the run's tire load allowance, the tire price and, with
``search``, every price tried with its J, ratios and verdict; ``complete`` once every
horizon asked is done: both files are written after each horizon), ``DIR/preview.md`` (the
table), ``DIR/preview.png`` (G against h, hollow where the replay breaks passive's limits) and
``DIR/commands_h<h>.csv`` (each sequence: ``t, area_l, area_r``, for ``sim
--commands``). One line per window on stderr.

Resumable: a horizon that ``DIR/preview.json`` already holds from a run of the same settings
(:data:`RESUME_KEYS`: case, every, tail, tire price, iteration limit, price steps, J_passive
and J_bound; not the path the bound was read from) is not computed again, once its stored
sequence replays through the engine to its J (the horizons stored and not asked stay in the
files, the table in order of h); a ``preview.json`` of other settings is refused.

Bad options, a bad ``--set``, an ``--out`` that is not a writable folder, a ``--bound-from`` of
another case: one ``error:`` line and exit 2.
"""

from __future__ import annotations

import json
import os
import sys
import textwrap
from argparse import ArgumentParser

import numpy as np

from susp_ros.apps.cli import UserError, user_errors
from susp_ros.control.replay import ReplayController, check_commands, commands_csv, read_commands
from susp_ros.engine.experiment import run
from susp_ros.engine.study import parse_sets
from susp_ros.errors import InputError
from susp_ros.files import write_atomic
from susp_ros.model.params import load_params, with_overrides
from susp_ros.model.rules import check_duration
from susp_ros.studies.bound import Limits, solve_case
from susp_ros.studies.bound_preview import TAIL_S, priced_horizon, receding_horizon

#: What --tire-price's words mean in preview.md
_KEPT_BY = {"share": "each window's share of the run's allowance",
            "search": "a price in every window's cost, searched on whole replays"}
#: J_passive of --bound-from must be this case's within this (relative); and a stored horizon's J its replay's
SAME_CASE_REL = 1e-9
#: What must be equal for a horizon stored in --out to be reused (preview.json's head); the bound is known by
#: its J, not by the path it was read from (a checkout elsewhere resumes the same folder)
RESUME_KEYS = ("scenario", "sets", "duration_s", "every", "tail_s", "tire_price", "max_iter", "price_steps",
               "j_passive", "j_bound")


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog="python -m susp_ros.bound preview", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True,
                    help="same_time | different_time | iso8608:<A-H>:<seed>[:tracks] | step:<h>")
    ap.add_argument("--config", help="params file (default: config/params.yaml)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a params value (repeatable), e.g. road.speed=15")
    ap.add_argument("--duration", type=float, help="run length [s] (default: road.duration)")
    ap.add_argument("--horizons", nargs="+", type=float, default=[0.1, 0.25, 0.5, 1.0],
                    help="preview horizons h [s] (default 0.1 0.25 0.5 1)")
    ap.add_argument("--every", type=int, default=50, help="control periods between re-solves (default 50)")
    ap.add_argument("--tail", type=float, default=TAIL_S,
                    help=f"[s] each window's rows past its known road, the road held there (default {TAIL_S:g})")
    ap.add_argument("--tire-price", default="share", metavar="share|search|PRICE",
                    help="how each window keeps passive's tire load: share (its share of the run's allowance; "
                         "the default), search (a price on tire load in every window's cost, searched "
                         "on whole replays), or a fixed price >= 0")
    ap.add_argument("--price-steps", type=int, default=3,
                    help="with --tire-price search: at most this many prices after the first that keeps the limits "
                         "(default 3)")
    ap.add_argument("--max-iter", type=int, default=500, help="IPOPT's iteration limit per window (default 500)")
    ap.add_argument("--bound-from", help="the whole-road bound's metrics JSON or study case record (default: solve it)")
    ap.add_argument("--out", required=True, help="folder for preview.json, preview.md and the sequences")
    return ap


def _write(out: str, head: dict, rows: list[dict], limits: Limits) -> None:
    """preview.json and preview.md of the horizons done so far (``complete`` once all asked are)."""
    doc = dict(head, horizons=rows, complete=len(rows) == len(head["horizons_asked"]))
    write_atomic(os.path.join(out, "preview.json"), json.dumps(doc, indent=1) + "\n")
    sets = head["sets"]
    lines = [f"# The value of the road ahead: {head['scenario']}"
             + (" (" + ", ".join(f"{k}={v}" for k, v in sets.items()) + ")" if sets else ""), "",
             f"Receding horizon re-solved every {head['every']} periods, road held for {head['tail_s']:g} s past "
             f"what each window knows, tire load kept by {_KEPT_BY.get(head['tire_price'], 'a fixed price')} "
             f"(`python -m susp_ros.bound preview`, docs/bound.md). J_passive "
             f"{head['j_passive']:.5g}, J_bound (whole road) {head['j_bound']:.5g} m/s^2 ({head['bound_source']}).",
             "",
             "| h [s] | J [m/s^2] | G | tire load RMS / passive's | travel / passive's | tire price | windows solved "
             "| wall [s] |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        g_text = "-" if r["gap_closure"] is None else f"{r['gap_closure']:.3f}"
        lines.append(f"| {r['horizon_s']:g} | {r['j']:.5g} | {g_text}{'' if r['keeps_constraints'] else ' *'} | "
                     f"{r['tire_rms_ratio'] / limits.tire_rms_ratio:.4f} | "
                     f"{r['travel_ratio'] / limits.travel_ratio:.4f} | "
                     f"{'-' if r['tire_price'] is None else format(r['tire_price'], '.4g')} | "
                     f"{r['windows_solved']} of {len(r['windows'])} | {r['wall_s']:.0f} |")
    missing = [h for h in head["horizons_asked"] if h not in [r["horizon_s"] for r in rows]]
    lines += ["", "G = (J_passive - J_h) / (J_passive - J_bound); `*`: the replayed run breaks passive's tire "
              "load RMS or peak travel."]
    if missing:
        lines += ["", "**Not complete**: horizons " + ", ".join(f"{h:g}" for h in missing) + " s not computed."]
    write_atomic(os.path.join(out, "preview.md"), "\n".join(lines) + "\n")


def _plot(out: str, head: dict, rows: list[dict]) -> None:
    """preview.png: G against the horizon h (a filled marker where the replay keeps passive's limits,
    hollow where it breaks them), the whole-road bound at 1 and passive at 0. Nothing without a G."""
    pts = [(r["horizon_s"], r["gap_closure"], r["keeps_constraints"]) for r in rows if r["gap_closure"] is not None]
    if not pts:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts.sort()
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.plot([p[0] for p in pts], [p[1] for p in pts], color="C0", lw=1)
    ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=30, edgecolors="C0",
               facecolors=["C0" if p[2] else "none" for p in pts], zorder=3)
    ax.axhline(1.0, color="k", lw=0.6, ls="--", label="whole-road bound")
    ax.axhline(0.0, color="k", lw=0.4, label="passive")
    ax.set_xlabel("road known ahead h [s]")
    ax.set_ylabel("gap closure G")
    sets = ", ".join(f"{k}={v}" for k, v in head["sets"].items())
    ax.set_title("\n".join(textwrap.wrap(head["scenario"] + (f": {sets}" if sets else ""), 90)), fontsize=7)
    ax.set_xlim(0.0, 1.1 * max(p[0] for p in pts))
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.text(0.01, 0.01, "hollow: the replay breaks passive's tire load RMS or travel", fontsize=6)
    fig.tight_layout()
    tmp = os.path.join(out, f"preview.png.tmp{os.getpid()}")
    fig.savefig(tmp, dpi=110, format="png", metadata={"Software": None})
    plt.close(fig)
    os.replace(tmp, os.path.join(out, "preview.png"))


def _stored_rows(out: str, head: dict, params, scenario: str, duration: float, n_periods: int) -> dict[float, dict]:
    """The horizons a previous run of the same settings stored in ``out`` (``preview.json``), by h,
    each kept only if its ``commands_h<h>.csv`` replays through the engine to its J (within
    :data:`SAME_CASE_REL`); the others are computed again. UserError for a ``preview.json`` of
    other settings (naming the first that differs): nothing is overwritten."""
    path = os.path.join(out, "preview.json")
    if not os.path.exists(path):
        return {}
    try:
        old = json.loads(open(path).read())
        old_rows = list(old["horizons"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"--out {out}: preview.json unreadable ({type(exc).__name__}: {exc}); a new --out, "
                        "or remove it") from None
    for key in RESUME_KEYS:
        if old.get(key) != head[key]:
            raise UserError(f"--out {out}: preview.json is of another run ({key}: {old.get(key)!r} there, "
                            f"{head[key]!r} here); a new --out, or remove it")
    kept: dict[float, dict] = {}
    for row in old_rows:
        h = float(row["horizon_s"])
        name = os.path.join(out, f"commands_h{h:g}.csv")
        try:
            areas = check_commands(read_commands(name, "--out"), params, n_periods, f"--out {name}")
        except InputError as exc:
            print(f"h {h:g} s: stored, but {exc}: computed again", file=sys.stderr, flush=True)
            continue
        _, m = run(params, scenario, ReplayController(params, areas=areas), duration_s=duration)
        j = float(m["wk_rms_body_acceleration"])
        if abs(j - float(row["j"])) > SAME_CASE_REL * abs(float(row["j"])):
            print(f"h {h:g} s: stored J {row['j']:.9g}, its sequence replays to {j:.9g}: computed again",
                  file=sys.stderr, flush=True)
            continue
        kept[h] = row
    return kept


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with user_errors():
        params = load_params(args.config)
        sets = parse_sets(args.set, params, single=True)
        if sets:
            params = with_overrides(params, {k: v[0] for k, v in sets.items()})
        duration = check_duration(args.duration if args.duration is not None else params.road.duration,
                                  "--duration" if args.duration is not None else "road.duration")
        period = params.control_period_s
        for h in args.horizons:
            if not (np.isfinite(h) and h >= period):
                raise UserError(f"--horizons {h:g}: must be finite and at least one control period ({period:g} s)")
        for opt, value in (("--every", args.every), ("--max-iter", args.max_iter)):
            if value < 1:
                raise UserError(f"{opt} {value}: must be >= 1")
        if args.price_steps < 0:
            raise UserError(f"--price-steps {args.price_steps}: must be >= 0")
        fixed_price = None
        if args.tire_price not in ("share", "search"):
            try:
                fixed_price = float(args.tire_price)
            except ValueError:
                fixed_price = float("nan")
            if not (np.isfinite(fixed_price) and fixed_price >= 0.0):
                raise UserError(f"--tire-price {args.tire_price}: must be share, search or a finite number >= 0")
        if not (np.isfinite(args.tail) and args.tail >= 0.0):
            raise UserError(f"--tail {args.tail:g}: must be finite and >= 0")
        if not os.path.isdir(args.out) or not os.access(args.out, os.W_OK):
            raise UserError(f"--out {args.out}: not a writable folder")
        passive_run, passive_metrics = run(params, args.scenario, "passive", duration_s=duration)
        j_passive = float(passive_metrics["wk_rms_body_acceleration"])
        if args.bound_from is not None:
            try:
                block = json.loads(open(args.bound_from).read())["bound"]
                j_bound, jp_file = float(block["j_bound"]), float(block["j_passive"])
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise UserError(f"--bound-from {args.bound_from}: no bound block with j_bound and j_passive "
                                f"({type(exc).__name__}: {exc})") from None
            if abs(jp_file - j_passive) > SAME_CASE_REL * j_passive:
                raise UserError(f"--bound-from {args.bound_from}: J_passive {jp_file:.6g} is not this case's "
                                f"{j_passive:.6g} (another case)")
            source = args.bound_from
        else:
            case = solve_case(params, args.scenario, duration)
            j_bound, source = float(case.block["j_bound"]), "solved here (" + case.block["source"] + ")"
        gap = j_passive - j_bound
        limits = Limits.of(passive_metrics)
        head = {"scenario": args.scenario, "sets": {k: v[0] for k, v in sets.items()}, "duration_s": duration,
                "every": args.every, "tail_s": args.tail, "tire_price": args.tire_price,
                "j_passive": j_passive, "j_bound": j_bound,
                "bound_source": source, "limits": {"tire_rms_ratio": limits.tire_rms_ratio,
                                                   "travel_ratio": limits.travel_ratio},
                "horizons_asked": list(args.horizons)}
        head["max_iter"], head["price_steps"] = args.max_iter, args.price_steps
        done = _stored_rows(args.out, head, params, args.scenario, duration, n_periods=len(passive_run["t"]) - 1)
        horizons = sorted(set(args.horizons) | set(done))  # a stored horizon not asked stays in the folder's files
        head["horizons_asked"] = horizons
        rows: list[dict] = []
        for h in horizons:
            if h in done:
                rows.append(done[h])
                print(f"h {h:g} s: stored in {args.out} (its sequence replays to its J), not computed again",
                      file=sys.stderr, flush=True)
                continue

            def progress(entry: dict, h: float = h) -> None:
                print(f"h {h:g} s: window at row {entry['row']}: {entry['status']}, {entry['iterations']} "
                      f"iterations, {entry['wall_s']:.1f} s", file=sys.stderr, flush=True)

            def tried(entry: dict, h: float = h) -> None:
                print(f"h {h:g} s: tire price {entry['price']:.4g}: J {entry['j']:.6g}, tire load RMS "
                      f"{entry['tire_rms_ratio'] / limits.tire_rms_ratio:.4f} x passive's, travel "
                      f"{entry['travel_ratio'] / limits.travel_ratio:.4f} x, "
                      + ("keeps" if entry["keeps_constraints"] else "breaks") + " passive's limits",
                      file=sys.stderr, flush=True)

            tries, price = None, fixed_price
            if args.tire_price == "search":
                res, price, tries = priced_horizon(params, args.scenario, duration, h, args.every,
                                                   max_iter=args.max_iter, tail_s=args.tail, steps=args.price_steps,
                                                   on_window=progress, on_try=tried)
            else:
                res = receding_horizon(params, args.scenario, duration, h, args.every, max_iter=args.max_iter,
                                       tail_s=args.tail, on_window=progress, tire_price=fixed_price)
            lim = Limits.of(res.metrics)
            g = (j_passive - res.j) / gap if gap > 0 else None
            ok = res.windows_solved
            rows.append({"horizon_s": h, "j": res.j, "gap_closure": g, "keeps_constraints": res.keeps_constraints,
                         "tire_rms_ratio": lim.tire_rms_ratio, "travel_ratio": lim.travel_ratio,
                         "windows": res.windows, "windows_solved": ok,
                         "wall_s": sum(t["wall_s"] for t in tries) if tries else res.wall_s,
                         "tire_price": price, "price_tries": tries})
            name = f"commands_h{h:g}.csv"
            write_atomic(os.path.join(args.out, name), commands_csv(passive_run["t"], res.areas))
            _write(args.out, head, rows, limits)  # after each horizon: a run stopped later keeps what it did
            _plot(args.out, head, rows)
            print(f"h {h:g} s: J {res.j:.6g} m/s^2, G {'-' if g is None else f'{g:.3f}'}"
                  + ("" if res.keeps_constraints else " (breaks passive's limits)")
                  + f", {ok} of {len(res.windows)} windows solved, {rows[-1]['wall_s']:.0f} s",
                  file=sys.stderr, flush=True)
        if rows and all(h in done for h in horizons):  # nothing computed: the files of what is stored
            _write(args.out, head, rows, limits)
            _plot(args.out, head, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
