"""Tables and plots from recorded bags: ``python -m susp_ros.report BAG... [--out DIR]``.

Each bag's metadata.yaml names its scenario, controller and control rate (custom_data, written by
``python -m susp_ros.run`` from what the nodes reported they ran); the metrics are computed from
the recorded time series at the recorded rate, exactly as the offline engine computes them from
its own. ``--config`` gives the model the runs used (tire stiffness, static load, stroke limit,
the road's impacts).

Every bag is verified as it is read (the CRCs of its chunks, data section and summary): a
damaged one is refused in one line naming the file, the chunk and its time range. The metrics
of each run carry its status and coverage (:mod:`susp_ros.analysis.runs`). A bag whose label names
foreign publishers (nodes besides the run's controller that published orifice commands; the plant
did not apply them, docs/controller.md) is refused in one line unless ``--allow-foreign`` is given;
then its metrics carry ``foreign_publishers`` and the report says so.

``python -m susp_ros.report --recover BAG`` repairs a bag whose recorder was killed
(SIGKILL), or whose chunks fail their CRCs: each truncated or damaged MCAP file is rewritten
from its chunks whose CRCs hold into a complete file (summary, footer) that rosbags, mcap's
SeekingReader and ``ros2 bag`` open, the damaged original is kept beside it as
``<file>.orig``, and metadata.yaml is written for the repaired files, labelled ``recovered``
with the chunks lost. One line per bag tells the messages recovered, the chunks dropped and the
bytes dropped from the tail; an intact bag is left alone (see :mod:`susp_ros.bag.recover`).

``python -m susp_ros.report --animate BAG [--out FILE.gif] [--fps N]`` draws the half-vehicle over
the run of one bag, from the bag alone (:mod:`~susp_ros.analysis.animate`).

The modules: this one (the command line), :mod:`~susp_ros.analysis.runs`
(a bag -> its label, columns, control period and metrics), :mod:`~susp_ros.apps.report_recovery`
(the ``--recover`` mode) and :mod:`~susp_ros.analysis.animate` (the ``--animate`` mode).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from susp_ros.analysis.animate import (
    DEFAULT_FPS,
    check_animation_options,
    parse_motion_scale,
    write_animation,
    write_frame,
)
from susp_ros.analysis.checks import bag_problems, problem_line
from susp_ros.analysis.runs import RecordedRun, read_run, run_metrics_of
from susp_ros.analysis.tables import write_report
from susp_ros.apps.cli import ArgumentParser, user_errors, warn
from susp_ros.apps.report_recovery import recover_bags
from susp_ros.bag.reader import BagError
from susp_ros.errors import UserError
from susp_ros.files import check_output_dir, write_atomic
from susp_ros.model.params import load_params
from susp_ros.model.rules import check_duration
from susp_ros.wire.conventions import FOREIGN_KEY

DESCRIPTION = "Tables and plots from recorded bags: ``python -m susp_ros.report BAG... [--out DIR]``."
TITLE = "Passive vs semiactive: recorded ROS 2 runs"
DEFAULT_OUT = "out/report"
DEFAULT_ANIMATION = "out/animation.gif"


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog="python -m susp_ros.report", description=DESCRIPTION)
    ap.add_argument("bags", nargs="+", type=Path)
    ap.add_argument("--out", help="output folder (default: out/report, untracked); with --animate the .gif or .mp4 "
                    f"file (default: {DEFAULT_ANIMATION})")
    ap.add_argument("--animate", action="store_true", help="write an animated picture of the half-vehicle over the "
                    "run of one bag (body, wheels, struts coloured by orifice opening, road; time and the metrics so "
                    "far on each frame) instead of the report")
    ap.add_argument("--at", type=float, help="with --animate and a .png --out: the time [s] of the one frame written "
                    "(default 0)")
    ap.add_argument("--fps", type=int, help=f"with --animate: frames per second of sim time "
                    f"(default {DEFAULT_FPS}); a run of T s gives floor(T * fps) + 1 frames")
    ap.add_argument("--motion-scale", help="with --animate: the factor every position drawn is multiplied by "
                    "(heave, roll, wheels, road; the strip below shows true values): a number in [1, 10000] or 'auto' "
                    "(default: the smallest of 1, 2, 5, 10, ... that draws the run's largest excursion >= 0.15 m)")
    ap.add_argument("--config", help="params file of the model the runs used (default: config/params.yaml); "
                    "the control rate is the one each bag recorded")
    ap.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="report a bag that does not hold the whole run its label names (cut short, interrupted, recovered, "
        "a gap or a duplicate in its states) instead of refusing it; the report and stderr say what is wrong",
    )
    ap.add_argument(
        "--allow-foreign",
        action="store_true",
        help="report a bag whose label names foreign publishers (nodes besides the run's controller that "
        "published orifice commands; the plant did not apply them) instead of refusing it; its metrics are marked",
    )
    ap.add_argument(
        "--recover",
        action="store_true",
        help="repair bags whose recorder was killed: rewrite each truncated .mcap from its complete chunks "
        "into a complete file, keep the original as <file>.orig, write metadata.yaml; intact bags are left alone",
    )
    ap.add_argument(
        "--force", action="store_true", help="with --recover: also rebuild a valid metadata.yaml of an intact bag"
    )
    return ap


def group_of(run: RecordedRun) -> tuple[str, str, str]:
    """What runs must share to be compared: (mode, requested duration [s], control rate [Hz])."""
    label = run.label
    return (run.mode, label.get("duration_requested", "unknown"), label.get("control_rate", "unknown"))


def group_title(group: tuple[str, str, str]) -> str:
    mode, duration, rate = group
    return f"{mode}, {duration} s at {rate} Hz"


def group_slug(group: tuple[str, str, str]) -> str:
    mode, duration, rate = group
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{mode}_{duration}s_{rate}hz")


def _rate_note(run: RecordedRun, metrics: dict) -> str:
    rates = metrics.get("rates_hz", {})

    def hz(name: str) -> str:
        return f"{rates[name]:.4g} Hz" if name in rates else "no sample"

    text = (f"- `{run.path}` ({run.mode}): the state and the road at {hz('body_displacement')}, the body "
            f"acceleration at {hz('body_acceleration')}, the struts at {hz('suspension_deflection')}; each metric "
            "is computed from the topic that holds its quantity, at the rate it holds it")
    for name, why in metrics.get("unavailable", {}).items():
        text += f"; {name} unavailable ({why})"
    return text + "."


def _foreign_line(run: RecordedRun) -> str:
    """The one line that names a bag and the foreign publishers its label names."""
    return (f"{run.path}: foreign publisher(s) {run.label[FOREIGN_KEY]} on /suspension/orifice/command during the "
            "run, besides its controller (the plant did not apply their commands)")


def _holds_note(run: RecordedRun, metrics: dict) -> str:
    """One line: the bag, its status, the sim time it covers, what it lacks and the metrics that needs."""
    text = f"- `{run.path}` ({run.scenario}/{run.controller}): "
    text += run.coverage.describe() if run.coverage is not None else f"status {metrics.get('status', 'unknown')}"
    if run.label.get(FOREIGN_KEY):
        text += f"; foreign publishers (commands not applied): {run.label[FOREIGN_KEY]}"
    lost = run.label.get("lost_chunks")
    if lost:
        text += f"; chunks dropped by --recover: {lost}"
    marked: dict[str, list[str]] = {}  # reason -> the metrics it makes unavailable
    for name, why in metrics.get("unavailable", {}).items():
        if "." in name or name == "wk_rms_body_acceleration" and not run.at_their_rates:
            marked.setdefault(why, []).append(name)
    if marked:
        text += "; unavailable: " + "; ".join(f"{', '.join(names)} ({why})" for why, names in marked.items())
    return text + "."


def report_bags(bags: list[Path], out: str | Path, config: str | None = None, *,
                allow_incomplete: bool = False, allow_foreign: bool = False) -> Path:
    """Write the report of ``bags`` to ``out``; returns the path of its ``report.md``.

    Every bag is read and checked (:func:`susp_ros.analysis.checks.bag_problems`) before any
    metric is computed. Runs of one mode, requested duration and control rate are compared with
    each other (a passive run among them gives the change columns); runs of several such groups
    get one report each, in a folder per group, and a ``report.md`` that names them.

    Raises
    ------
    BagError
        A bag cannot be read or labelled, or (without ``allow_incomplete``) does not hold the
        whole run its label names, or (without ``allow_foreign``) its label names foreign publishers,
        or two bags of a group hold the same scenario and controller (one line naming the bag).
    """
    params = load_params(config)
    recorded = [read_run(b) for b in bags]  # every bag read (and refused) before any metric
    warnings = []
    for run in recorded:
        problems = bag_problems(run)
        if problems and not allow_incomplete:
            raise BagError(problem_line(run, problems) + " (--allow-incomplete reports it anyway)")
        if problems:
            warnings.append(problem_line(run, problems))
    foreign = [_foreign_line(run) for run in recorded if run.label.get(FOREIGN_KEY)]
    if foreign and not allow_foreign:
        raise BagError(foreign[0] + " (--allow-foreign reports it anyway)")
    groups: dict[tuple[str, str, str], dict[tuple[str, str], RecordedRun]] = {}
    for run in recorded:
        group = groups.setdefault(group_of(run), {})
        key = (run.scenario, run.controller)
        if key in group:
            raise BagError(f"{run.path}: holds {run.scenario}/{run.controller} of {group_title(group_of(run))} "
                           f"as {group[key].path} does: give one of them")
        group[key] = run
    for line in warnings:
        warn(f"reporting an incomplete bag: {line}")
    for line in foreign:
        warn(f"reporting a bag with foreign publishers: {line}")
    source = ("Generated by `python -m susp_ros.report` from the bags " + ", ".join(f"`{b}`" for b in bags)
              + " (metrics computed from the recorded topics).")
    notes = [
        text
        for line in warnings
        for text in (f"> **Warning: incomplete bag**, reported because `--allow-incomplete` was given: {line}", "")
    ] + [
        text
        for line in foreign
        for text in (f"> **Warning: foreign publishers**, reported because `--allow-foreign` was given: {line}", "")
    ]
    out = Path(out)
    if len(groups) == 1:
        ((group, runs),) = groups.items()
        return _write_group(runs, out, params, source, notes, group)
    lines = [f"# {TITLE}", "", source, "",
             f"These bags hold runs of {len(groups)} kinds (mode, requested duration, control rate); runs of "
             "different kinds are not compared with each other: one report per kind.", ""]
    lines += notes
    everything = {}
    for group, runs in groups.items():
        md = _write_group(runs, out / group_slug(group), params, source, notes, group)
        everything[group_slug(group)] = json.loads((md.parent / "metrics.json").read_text())
        names = ", ".join(f"{s}/{c}" for s, c in runs)
        lines.append(f"- [{group_title(group)}]({md.relative_to(out)}): {names}")
    lines.append("")
    write_atomic(out / "metrics.json", json.dumps(everything, indent=2) + "\n")
    md = out / "report.md"
    write_atomic(md, "\n".join(lines))
    return md


def _write_group(runs: dict[tuple[str, str], RecordedRun], out: Path, params, source: str, notes: list[str],
                 group: tuple[str, str, str]) -> Path:
    metrics = {key: run_metrics_of(run, params) for key, run in runs.items()}
    group_notes = [f"Runs: {group_title(group)}.", "", "What the bags hold:", ""]
    group_notes += [_holds_note(run, metrics[key]) for key, run in runs.items()] + [""]
    rated = [_rate_note(run, metrics[key]) for key, run in runs.items() if run.at_their_rates]
    if rated:
        group_notes += ["Recorded at their rates:", "", *rated, ""]
    if not any(c == "passive" for _, c in runs):
        group_notes += ["No passive run among these bags: the values are absolute, without change columns.", ""]
    return write_report({key: (run.columns, metrics[key]) for key, run in runs.items()}, out, title=TITLE,
                        source=source, notes=[*notes, *group_notes])


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with user_errors():
        if args.recover:
            for line in recover_bags(args.bags, force=args.force):
                print(f"[report] {line}", file=sys.stderr)
            return 0
        if args.animate:
            if len(args.bags) != 1:
                raise UserError(f"--animate: one bag (got {len(args.bags)})")
            fps = DEFAULT_FPS if args.fps is None else args.fps
            out = check_animation_options(args.out or DEFAULT_ANIMATION, fps)  # before any work
            scale = parse_motion_scale("auto" if args.motion_scale is None else args.motion_scale)
            if out.suffix.lower() == ".png":
                t_s = check_duration(0.0 if args.at is None else args.at, "--at", zero_means="the run's start")
                write_frame(args.bags[0], out, load_params(args.config), t_s, fps=fps, motion_scale=scale)
                print(f"[report] wrote {out} (the frame at t = {t_s:g} s)", file=sys.stderr)
                return 0
            if args.at is not None:
                raise UserError("--at: only with a .png --out (one frame)")
            out, frames, drawn = write_animation(args.bags[0], out, load_params(args.config), fps=fps,
                                                 allow_incomplete=args.allow_incomplete, motion_scale=scale)
            print(f"[report] wrote {out} ({frames} frames at {fps} fps, motion x {drawn:g})", file=sys.stderr)
            return 0
        for option, value in (("--fps", args.fps), ("--at", args.at), ("--motion-scale", args.motion_scale)):
            if value is not None:
                raise UserError(f"{option}: only with --animate")
        out = args.out or DEFAULT_OUT
        check_output_dir(out, "--out")  # before any work
        md = report_bags(args.bags, out, args.config, allow_incomplete=args.allow_incomplete,
                         allow_foreign=args.allow_foreign)
        print(f"[report] wrote {md}", file=sys.stderr)
    return 0
