"""Can the bound's sequences be distilled into a causal law? A probe on the stored bound study.

    python scripts/bound_distill.py [--tau 0.0] [--neighbours 15] [--sample 8000]

For each case of report/bound/cases with a stored sequence and valve time constant ``--tau``, the
sequence is replayed through the engine; at every period and strut the bound's command is read as
stiff (area below the geometric middle of [A_min, A_max]) or soft. The features are what a causal
law with 80 ms of road ahead knows: the 8 states, the strut's rate, and the road heights under
both tires at t_k + 0, 5, 10, 20, 40 and 80 ms relative to their wheels, each also times the sign
of the strut's rate. Leaving one case out at a time, a nearest-neighbour vote (``--neighbours``,
over ``--sample`` periods of the other cases) predicts that case's stiff/soft decisions (printed:
the share it gets right, and the share of the more frequent decision), and the same vote, as a
law (A_min when stiff, else A_max, per strut), drives the engine on that case: its G against the
bound and whether it keeps passive's tire load RMS and peak travel (docs/bound.md, "Can the
bound's sequences be distilled into a law?").
"""

from __future__ import annotations

import os
import sys
from argparse import ArgumentParser
from pathlib import Path

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from susp_ros.control.base import Command, Controller  # noqa: E402
from susp_ros.control.replay import ReplayController  # noqa: E402
from susp_ros.engine.experiment import run  # noqa: E402
from susp_ros.model.layout import N_STATE, STATE_NAMES, Z_LW, Z_RW  # noqa: E402
from susp_ros.model.params import load_params, with_overrides  # noqa: E402
from susp_ros.model.plant import strut_kinematics, u_pair  # noqa: E402
from susp_ros.studies.bound import Limits  # noqa: E402
from susp_ros.studies.bound_study import CaseStore, gap_closure  # noqa: E402

#: periods ahead of t_k whose road heights the features hold
OFFSETS = (0, 5, 10, 20, 40, 80)


def features(states: np.ndarray, rates: np.ndarray, road_l: np.ndarray, road_r: np.ndarray, side: int) -> np.ndarray:
    """(n, 2 m) features of one strut (side 0 left, 1 right): states (n, 8), strut rates (n, 2), the road
    heights ahead relative to the wheels (n, len(OFFSETS)) per tire; each also times sign(rate)."""
    base = np.column_stack([states, road_l, road_r, rates[:, side]])
    return np.column_stack([base, base * np.sign(rates[:, side])[:, None]])


def case_data(store: CaseStore, rec: dict) -> dict | None:
    """The replayed bound of one stored case: its params, scenario, features and decisions (None: no sequence)."""
    areas = store.sequence(load_params(), rec["inputs"], rec)
    if areas is None:
        return None
    inputs = dict(rec["inputs"])
    scenario = inputs.pop("scenario")
    params = with_overrides(load_params(), inputs)
    result, _ = run(params, scenario, ReplayController(params, areas=areas))
    c = result.columns
    n = len(c["t"]) - 1
    states = np.column_stack([c[name][:n] for name in STATE_NAMES])
    rates = np.column_stack([c["ds_l"][:n], c["ds_r"][:n]])
    ahead = {s: np.concatenate([c[f"z_{s}r"], np.full(max(OFFSETS), c[f"z_{s}r"][-1])]) for s in "lr"}
    rows = np.arange(n)
    road_l = np.column_stack([ahead["l"][rows + o] - c["z_lw"][:n] for o in OFFSETS])
    road_r = np.column_stack([ahead["r"][rows + o] - c["z_rw"][:n] for o in OFFSETS])
    va = params.valve
    middle = np.sqrt(va.orifice_area_min * va.orifice_area_max)
    feats = np.vstack([features(states, rates, road_l, road_r, side) for side in (0, 1)])
    stiff = np.concatenate([c["area_l"][:n] < middle, c["area_r"][:n] < middle])
    return {"name": rec["case"], "params": params, "scenario": scenario,
            "inputs": inputs, "j_bound": float(rec["bound"]["j_bound"]), "x": feats, "stiff": stiff}


class NeighbourLaw(Controller):
    """A nearest-neighbour vote on the bound's decisions as a law: A_min when stiff, else A_max."""

    name = "distilled"
    road_ahead_periods = max(OFFSETS)

    def __init__(self, params, train: np.ndarray, stiff: np.ndarray, mean: np.ndarray, scale: np.ndarray,
                 neighbours: int) -> None:
        super().__init__(params)
        self.train, self.stiff, self.mean, self.scale, self.neighbours = train, stiff, mean, scale, neighbours

    def command(self, x: np.ndarray, road_ahead=None) -> Command:
        zl, zr = road_ahead
        _, _, sd_l, sd_r = strut_kinematics(x, self.c)
        road_l = np.array([[zl[o] - x[Z_LW] for o in OFFSETS]])
        road_r = np.array([[zr[o] - x[Z_RW] for o in OFFSETS]])
        areas = []
        for side in (0, 1):
            f = (features(x[None, :N_STATE], np.array([[sd_l, sd_r]]), road_l, road_r, side) - self.mean) / self.scale
            stiff = vote(self.train, self.stiff, f, self.neighbours)[0]
            areas.append(self.area_min if stiff else self.area_max)
        return Command((areas[0], areas[1]), u_pair(x, areas[0], areas[1], self.c))


def vote(train: np.ndarray, stiff: np.ndarray, query: np.ndarray, neighbours: int) -> np.ndarray:
    """The nearest-neighbour vote for every row of ``query``."""
    out = []
    for chunk in np.array_split(query, max(1, len(query) // 100)):
        d2 = ((chunk[:, None, :] - train[None, :, :]) ** 2).sum(-1)
        out.append(stiff[np.argpartition(d2, neighbours, axis=1)[:, :neighbours]].mean(1) > 0.5)
    return np.concatenate(out)


def main() -> int:
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tau", type=float, default=0.0, help="the cases' valve.time_constant [s] (default 0)")
    ap.add_argument("--neighbours", type=int, default=15, help="neighbours per vote (default 15)")
    ap.add_argument("--sample", type=int, default=8000, help="training periods drawn from the other cases")
    args = ap.parse_args()
    store = CaseStore(Path(ROOT) / "report" / "bound")
    cases = [d for d in (case_data(store, rec) for rec in store.records().values())
             if d is not None and d["inputs"]["valve.time_constant"] == args.tau]
    if len(cases) < 2:
        sys.exit(f"error: report/bound/cases: {len(cases)} stored sequence(s) with valve.time_constant {args.tau:g}, "
                 "need 2 or more")
    rng = np.random.default_rng(0)
    print("| case | decisions right (vote) | the more frequent decision | G of the vote as a law | keeps passive's "
          "limits |\n|---|---|---|---|---|")
    gs = []
    for i, case in enumerate(cases):
        others = [d for j, d in enumerate(cases) if j != i]
        x, stiff = np.vstack([d["x"] for d in others]), np.concatenate([d["stiff"] for d in others])
        mean, scale = x.mean(0), x.std(0) + 1e-12
        pick = rng.choice(len(x), min(args.sample, len(x)), replace=False)
        train, labels = (x[pick] - mean) / scale, stiff[pick]
        right = float(np.mean(vote(train, labels, (case["x"] - mean) / scale, args.neighbours) == case["stiff"]))
        frequent = float(max(case["stiff"].mean(), 1.0 - case["stiff"].mean()))
        params, scenario = case["params"], case["scenario"]
        _, passive = run(params, scenario, "passive")
        _, law = run(params, scenario, NeighbourLaw(params, train, labels, mean, scale, args.neighbours))
        g = gap_closure(passive["wk_rms_body_acceleration"], case["j_bound"], law["wk_rms_body_acceleration"])
        if g is not None:
            gs.append(g)
        keeps = "yes" if Limits.of(passive).kept_by(law) else "no"
        print(f"| {case['name']} | {right:.3f} | {frequent:.3f} | {'-' if g is None else f'{g:+.2f}'} | {keeps} |",
              flush=True)
    print(f"\nG of the vote as a law: mean {np.mean(gs):+.2f}, worst {np.min(gs):+.2f} over {len(gs)} cases "
          f"where G is defined")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
