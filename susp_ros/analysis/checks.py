"""What ``python -m susp_ros.report`` checks in a bag before it reports it.

A bag is reported only when it holds the whole run its label names:

- every topic holds as many messages as ``metadata.yaml`` counts (a ``.mcap`` cut short after its
  metadata was written holds fewer);
- the state (``/suspension/joint_states``) is continuous at the control period: one stamp per
  period, t_k = k * period from t = 0, no gap and no duplicate (a duplicate stamp is also what two
  plants recorded into one bag look like);
- its last stamp is the requested duration (``duration_requested``), and what the label says the
  bag holds (periods, first and last stamp, recorded_s) is what it holds;
- the label's ``status`` is ``complete`` (a label without one, from an older recorder or another
  tool, is judged by the checks above alone).

:func:`bag_problems` lists what fails, each as a short phrase; the command refuses the bag in one
line with them, or reports it with a warning when asked to (``--allow-incomplete``).
"""

from __future__ import annotations

import math

import numpy as np

from susp_ros.analysis.runs import RecordedRun
from susp_ros.bag.labels import COMPLETE, seconds_text
from susp_ros.wire import topics as tp

_SHOWN = 3  # topics or stamps named in one problem; the rest are counted


def _counts_problem(run: RecordedRun) -> str | None:
    listed, held = run.bag.counts, run.bag.file_counts()
    short = [(topic, held.get(topic, 0), n) for topic, n in listed.items() if held.get(topic, 0) != n]
    short += [(topic, n, 0) for topic, n in held.items() if topic not in listed and n]
    if not short:
        return None
    parts = ", ".join(f"{topic} {have} of {want}" for topic, have, want in short[:_SHOWN])
    more = f" and {len(short) - _SHOWN} more topics" if len(short) > _SHOWN else ""
    return (f"the .mcap holds {sum(held.values())} messages, metadata.yaml counts {sum(listed.values())} "
            f"({parts}{more})")


def _stamp_problems(run: RecordedRun) -> list[str]:
    stamps = np.array(run.series.state_stamps if run.series is not None else [], dtype=np.int64)
    if not stamps.size:
        return [f"no state recorded ({tp.JOINT_STATES.name})"]
    period = run.period_ns
    out = []
    distinct, seen = np.unique(stamps, return_counts=True)
    duplicates = int(np.sum(seen - 1))
    if duplicates:
        first = seconds_text(int(distinct[np.argmax(seen > 1)]))
        out.append(f"{duplicates} duplicate state stamps, the first at t={first} s (two plants recorded "
                   "into one bag?)")
    if distinct[0] != 0:
        out.append(f"the state starts at t={seconds_text(int(distinct[0]))} s, not at 0")
    off_grid = distinct % period != 0
    if np.any(off_grid):
        out.append(f"{int(np.sum(off_grid))} state stamps off the control period of {seconds_text(period)} s, "
                   f"the first at t={seconds_text(int(distinct[np.argmax(off_grid)]))} s")
    steps = np.diff(distinct)
    gaps = np.flatnonzero(steps > period)
    if gaps.size:
        missing = int(np.sum(steps[gaps] // period - 1))
        out.append(f"{missing} periods missing from the state in {gaps.size} gap{'s' if gaps.size > 1 else ''}, "
                   "the first after "
                   f"t={seconds_text(int(distinct[gaps[0]]))} s")
    return out


def _duration_problems(run: RecordedRun) -> list[str]:
    label = run.label
    stamps = run.series.state_stamps if run.series is not None else []
    if not stamps:
        return []
    first, last = min(stamps), max(stamps)
    out = []
    asked = label.get("duration_requested")
    try:
        asked_s = float(asked) if asked is not None else math.nan
    except ValueError:
        asked_s = math.nan
    if asked is None:
        out.append("the label does not say the requested duration (duration_requested)")
    elif not math.isfinite(asked_s) or asked_s <= 0:
        out.append(f"duration_requested {asked!r} in the label is not a duration > 0 [s]")
    else:
        want = int(round(asked_s * 1e9 / run.period_ns)) * run.period_ns
        if last != want:
            out.append(f"the state ends at t={seconds_text(last)} s of the {asked} s requested")
    said = {"periods": str(len(set(stamps))), "first_stamp": seconds_text(first), "last_stamp": seconds_text(last),
            "recorded_s": seconds_text(last - first)}
    for key, held in said.items():
        if key in label and label[key] != held:
            out.append(f"the label says {key}={label[key]}, the bag holds {held}")
    return out


def bag_problems(run: RecordedRun) -> list[str]:
    """Why ``run``'s bag does not hold the whole run its label names (empty: it does)."""
    out = []
    status = run.label.get("status")
    if status is not None and status != COMPLETE:
        out.append(f"status {status!r}, not {COMPLETE!r}")
    counts = _counts_problem(run)
    if counts:
        out.append(counts)
    return out + _stamp_problems(run) + _duration_problems(run)


def problem_line(run: RecordedRun, problems: list[str]) -> str:
    """The one line that names the bag and what is wrong with it."""
    return f"{run.path}: " + "; ".join(problems)
