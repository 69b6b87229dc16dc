"""A tuned law's designs against the bound: worst bump margin, mean road Wk change, worst gap closure G.

The tune (``python -m susp_ros.tune --objective robust``) scores each design of a law on the design
subset's roads and the ideal-valve bumps; the bound study (:mod:`susp_ros.studies.bound_study`)
scores each shipped law, at its shipped values, against the best command sequence of each case.
Here each design is scored on both: its bump margin with every valve time constant of the
robustness study, and its J, G and whether it keeps passive's limits on every solved case of a
bound study folder. The designs are the points the tune sampled (its seed and count: the same
coordinates, :func:`sampled_designs`), its best point, and variants of either with extra settings.
The measured front is the designs no other design beats on all three of the worst bump margin
(lower is better), the mean Wk change on the design roads (lower) and the worst G (higher); the
front with roads adds the design road cases meeting all four road targets (higher) as a fourth.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from susp_ros.engine.study import unflatten
from susp_ros.errors import UserError
from susp_ros.model.params import Params
from susp_ros.model.scenarios import PAPER_SCENARIOS
from susp_ros.studies.bound import Limits
from susp_ros.studies.bound_study import gap_closure
from susp_ros.studies.robustness import TAU, bump_margins, tau_label

#: The valve time constants [s] of the robustness study's bump grid.
BUMP_TAUS = (0.0, 0.01, 0.02)
#: Relative agreement required between a run here and the value stored in the bound folder.
STORED_REL = 1e-9


def values_of(space: Sequence[tuple[str, float, float]], u: np.ndarray) -> dict[str, float]:
    """Config values for normalized coordinates ``u`` (clipped to [0, 1])."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    return {key: float(lo + (hi - lo) * ui) for (key, lo, hi), ui in zip(space, u, strict=True)}


def coords_of(space: Sequence[tuple[str, float, float]], params: Params) -> np.ndarray:
    """Normalized coordinates of the values in ``params`` (clipped to the box)."""
    out = []
    for key, lo, hi in space:
        group, _, name = key.partition(".")
        out.append((float(getattr(getattr(params, group), name)) - lo) / (hi - lo))
    return np.clip(np.array(out), 0.0, 1.0)


def sampled_designs(space: Sequence[tuple[str, float, float]], params: Params, seed: int,
                    samples: int) -> list[np.ndarray]:
    """The tune's sampled design: the config's values, then ``samples`` seeded uniform points in [0, 1]^d."""
    rng = np.random.default_rng(seed)
    return [coords_of(space, params)] + [rng.random(len(space)) for _ in range(samples)]


@dataclass
class Design:
    """One design: a label and the config values it sets (over the config's)."""

    label: str
    values: dict[str, Any] = field(default_factory=dict)


def designs_of(tuning: Mapping[str, Any], params: Params, variants: Sequence[Mapping[str, Any]] = ()) -> list[Design]:
    """The designs of a tuning JSON: the shipped values (the config's, as they are), the tune's sampled
    points (not the first, the config's values in the box's coordinates), its best point; then for each
    of ``variants`` (extra settings) the shipped and the best with them."""
    space = [(e["key"], float(e["low"]), float(e["high"])) for e in tuning["search_space"]]
    us = sampled_designs(space, params, int(tuning["seed"]), int(tuning["samples"]))
    shipped = {key: float(getattr(getattr(params, group), field_name))
               for key, _, _ in space for group, _, field_name in [key.partition(".")]}
    out = [Design("shipped", shipped)]
    out += [Design(f"sample {i}", values_of(space, u)) for i, u in enumerate(us[1:], start=1)]
    best = {k: float(v) for k, v in tuning["values"].items()}
    out.append(Design("tuned best", best))
    for extra in variants:
        tag = ", ".join(f"{k}={v}" for k, v in extra.items())
        out += [Design(f"shipped, {tag}", {**out[0].values, **extra}), Design(f"tuned best, {tag}", {**best, **extra})]
    return out


def solved_records(records: Mapping[str, Mapping]) -> list[Mapping]:
    """The solved records of a bound folder, in case-id order."""
    return [records[k] for k in sorted(records) if records[k].get("status") == "solved" and records[k].get("bound")]


def bound_specs(records: Sequence[Mapping], controller: str, values: Mapping[str, Any]) -> list[dict]:
    """One run spec per solved bound case: the case's inputs, ``controller`` and ``values``."""
    return [{**rec["inputs"], "controller": controller, **values} for rec in records]


def bump_specs(controller: str, values: Mapping[str, Any], taus: Sequence[float] = BUMP_TAUS) -> list[dict]:
    """The paper's two bumps at each valve time constant, with ``controller`` and ``values``."""
    return [{"scenario": s, "controller": controller, **values, TAU: float(t)} for t in taus for s in PAPER_SCENARIOS]


def check_passive(records: Sequence[Mapping], rows: Sequence[Mapping]) -> None:
    """Passive's runs here must give each case's stored J_passive and limits (within 1e-9).

    Raises
    ------
    UserError
        A case where they do not: the model or the case changed since the folder was solved.
    """
    for rec, row in zip(records, rows, strict=True):
        b = rec["bound"]
        if row.get("error") is not None:
            raise UserError(f"bound folder: case {rec['case']}: passive fails here: {row['error']}")
        got, want = Limits.of(unflatten(row)), Limits(**b["limits"])
        pairs = ((float(row["wk_rms_body_acceleration"]), float(b["j_passive"])),
                 (got.tire_rms_ratio, want.tire_rms_ratio), (got.travel_ratio, want.travel_ratio))
        if not all(abs(a - w) <= STORED_REL * abs(w) for a, w in pairs):
            raise UserError(f"bound folder: case {rec['case']}: passive gives J {pairs[0][0]:.9g} against the stored "
                            f"{pairs[0][1]:.9g} (or other limits): the model or the case changed since the bound was "
                            "solved (run the bound study again)")


def bound_scores(records: Sequence[Mapping], rows: Sequence[Mapping]) -> dict:
    """A design's runs on the solved bound cases (``rows``, in the order of ``records``): per case J, G
    and whether it keeps passive's limits; the mean and worst (least) G over the cases where G is
    defined, and over those where it keeps the limits. A failed run leaves the design without a G."""
    cases, gs, kept = [], [], []
    failed = 0
    for rec, row in zip(records, rows, strict=True):
        b = rec["bound"]
        if row.get("error") is not None or not math.isfinite(float(row.get("wk_rms_body_acceleration") or math.nan)):
            failed += 1
            cases.append({"case": rec["case"], "j": None, "g": None, "keeps_constraints": None})
            continue
        j = float(row["wk_rms_body_acceleration"])
        keeps = Limits(**b["limits"]).kept_by(unflatten(row))
        g = gap_closure(float(b["j_passive"]), float(b["j_bound"]), j)
        cases.append({"case": rec["case"], "j": j, "g": g, "keeps_constraints": keeps})
        if g is not None:
            gs.append(g)
            if keeps:
                kept.append(g)
    ok = failed == 0 and bool(gs)
    return {"cases": cases, "failed": failed, "g_cases": len(gs),
            "mean_g": sum(gs) / len(gs) if ok else None, "worst_g": min(gs) if ok else None,
            "breaks_constraints": sum(c["keeps_constraints"] is False for c in cases),
            "cases_keeping": len(kept), "mean_g_keeping": sum(kept) / len(kept) if ok and kept else None,
            "worst_g_keeping": min(kept) if ok and kept else None}


def bump_scores(rows: Sequence[Mapping], passive_rows: Sequence[Mapping]) -> dict:
    """A design's bump runs (:func:`bump_specs`) against passive's at the same valve: the margin of the
    16 targets per valve time constant (< 0: all met) and the worst of them (None if any failed)."""
    per_tau = bump_margins([*passive_rows, *rows], ["scenario", TAU]).get(rows[0]["controller"], {}) if rows else {}
    margins = {label: e["margin_pct"] for label, e in per_tau.items()}
    worst = None if not margins or any(m is None for m in margins.values()) else max(margins.values())
    return {"per_tau": {label: {"margin_pct": e["margin_pct"], "met": e["met"], "entries": e["entries"],
                                "worst_entry": e["worst_entry"]} for label, e in per_tau.items()},
            "ideal_margin_pct": margins.get(tau_label(0.0)), "worst_margin_pct": worst}


def objectives(point: Mapping, roads: bool = False) -> tuple[float, ...] | None:
    """(worst bump margin, mean Wk change, -worst G) of a scored design, all lower-is-better, and with
    ``roads`` -(design road cases meeting all four road targets) too; None when one of them is
    missing (a failed run)."""
    keys = ("bump_worst_margin_pct", "mean_wk_change_pct", "worst_g") + (("road_cases_all_met",) if roads else ())
    vals = [point.get(k) for k in keys]
    if any(v is None or not math.isfinite(float(v)) for v in vals):
        return None
    return (float(vals[0]), float(vals[1])) + tuple(-float(v) for v in vals[2:])


def front(points: Sequence[Mapping], roads: bool = False) -> list[int]:
    """Indices of the points no other point beats: at least as good on all the objectives and
    better on one (:func:`objectives`, with ``roads`` the fourth), in the order of ``points``."""
    objs = [objectives(p, roads) for p in points]

    def beaten(i: int) -> bool:
        a = objs[i]
        return any(b is not None and all(x <= y for x, y in zip(b, a, strict=True)) and b != a for b in objs)

    return [i for i, o in enumerate(objs) if o is not None and not beaten(i)]
