"""The value of the road ahead: the bound's problem with only h seconds of road known at each step.

Receding horizon on the model of :mod:`susp_ros.studies.bound_model` (docs/bound.md, "The value of
the road ahead"). Every ``every`` control periods, at row k0, a window problem is solved: from the
engine's carried state at k0 (its states, the valve's applied areas with a lag, the Wk filter's
states, all from the engine's replay of the commands applied so far), over the road of rows k0 ...
k0 + N (N = round(h / T)) and, for :data:`TAIL_S` after it, the road held at its height at k0 + N
(what a controller with h of preview can assume of the rest), the commanded areas of those rows
that minimise the window's mean square Wk-weighted body acceleration. The first ``every`` of them
are applied; the rest start the next window. Rows past the case's end carry no weight.

The constraints of the whole-road bound are the whole run's (tire load RMS and peak strut travel
no worse than passive's). A window knows only its own rows, so it keeps them softly, each up to a
slack that the cost charges ``SLACK_WEIGHT`` per unit (an exact penalty: a hard window constraint
can be infeasible from the state the last window left, as a first version met):

- every row's strut travel within passive's peak;
- each tire's mean square dynamic load over the window within its share of what the run has left:
  the whole run may spend ``rows * limit^2`` (the sum of squares that passive's RMS allows), the
  rows before the window have spent theirs (the engine's replay of the applied commands, the
  metric's own tire load), and the rest is shared evenly among the rows still to come. The share
  uses no road beyond the window. It bounds the mean over all the window's rows, the tail's too:
  where the tail's held road carries little tire load, the known rows can spend more than their
  share (docs/bound.md, "Not done yet": on a rough road the replayed run still breaks the limit).

Whether the replayed whole run keeps passive's limits is reported, not assumed.

The result is the engine's replay of the applied sequence (:mod:`susp_ros.control.replay`), as for
the whole-road bound.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from susp_ros.control.replay import ReplayController
from susp_ros.engine.experiment import run
from susp_ros.model.metrics import dynamic_tire_loads
from susp_ros.model.params import Params
from susp_ros.studies.bound import CONSTRAINT_MARGIN, SOLVED, Limits, carried_trajectory, compiled_period, ipopt_options
from susp_ros.studies.bound_model import OUTPUTS, BoundModel

__all__ = ["FREE", "PRICE_AIM", "PRICE_GROWTH", "PRICE_GROW_MAX", "PRICE_START", "PRICE_TOLERANCE", "SLACK_WEIGHT",
           "TAIL_S", "HorizonResult", "WindowProblem", "priced_horizon", "receding_horizon", "run_tire_loads",
           "tire_share"]

#: The cost of one unit of a window's slack (the cost is about 1 at passive's mean square)
SLACK_WEIGHT = 100.0
#: A window's tire share that never binds (the priced form: the price keeps the tire load instead)
FREE = 1.0e6


class WindowProblem:
    """One window's NLP: ``n_w`` periods from a carried state given at solve time (module docstring).

    ``scale_run``: an engine run of the case (passive's) for the variables' scales and the cost's
    reference; ``limits``: passive's (before :data:`CONSTRAINT_MARGIN`).
    """

    def __init__(self, model: BoundModel, n_w: int, limits: Limits, scale_run, max_iter: int = 500) -> None:
        self.model = model
        self.n_w = n = int(n_w)
        params = model.params
        va = params.valve
        self.a_min, self.a_max = va.orifice_area_min, va.orifice_area_max
        nc = self.nc = model.n_carried
        ref = carried_trajectory(model, scale_run)
        floors = np.array([1e-4, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3, 1e-5, 1e-4]
                          + ([va.nominal_orifice_area] * 2 if model.lag else []) + [1e-3] * model.n_wk)
        self.scale = np.maximum(np.max(np.abs(ref), axis=1), floors)
        from scipy import signal

        self.j_ref = max(float(np.sqrt(np.mean(signal.sosfilt(model.sos, scale_run["ddz_b"]) ** 2))), 1e-6)
        self.q_min = (self.a_min / self.a_max) ** 2
        xs = ca.MX.sym("xs", nc, n + 1)
        v = ca.MX.sym("v", 2, n + 1)
        slack = ca.MX.sym("slack", 3)  # tire left, tire right, travel
        road = ca.MX.sym("road", 2, n + 1)
        mask = ca.MX.sym("mask", 1, n + 1)
        scale = ca.DM(self.scale)
        x = ca.repmat(scale, 1, n + 1) * xs
        areas = self.a_min / ca.sqrt(v)
        step = compiled_period(model.period_function(), True).map(n, "serial")
        x_next, out = step(x[:, :n], areas[:, :n], road[:, :n], road[:, 1:])
        out = ca.horzcat(out, model.output_function()(x[:, n], areas[:, n], road[:, n]))
        defects = (x_next - x[:, 1:]) / ca.repmat(scale, 1, n)
        iw, it_l, it_r, is_l, is_r = (OUTPUTS.index(k) for k in ("wk_acc", "tire_l", "tire_r", "s_l", "s_r"))
        static = params.static_tire_load_n
        tire_lim = limits.tire_rms_ratio * (1.0 - CONSTRAINT_MARGIN) * static
        travel_lim = limits.travel_ratio * (1.0 - CONSTRAINT_MARGIN) * params.strut.stroke_limit
        rows_in = ca.fmax(ca.sum2(mask), 1.0)
        self.tire_limit_n = tire_lim
        share = ca.MX.sym("share", 2)  # each tire's allowed window mean square over tire_lim^2
        price = ca.MX.sym("price")  # the cost of a tire's window mean square at the limit's level
        tire_ms = ca.vertcat(ca.sum2(mask * out[it_l, :] ** 2), ca.sum2(mask * out[it_r, :] ** 2)) / (
            rows_in * tire_lim**2)
        cost = (ca.sum2(mask * out[iw, :] ** 2) / rows_in / self.j_ref**2 + price * ca.sum1(tire_ms)
                + SLACK_WEIGHT * ca.sum1(slack))
        g_tire = tire_ms - slack[:2] - share
        travel = ca.vertcat(ca.vec(mask * out[is_l, :]), ca.vec(mask * out[is_r, :])) / travel_lim
        g = ca.vertcat(ca.vec(defects), g_tire, travel - slack[2], travel + slack[2])
        z = ca.vertcat(ca.vec(xs), ca.vec(v), slack)
        rows = n + 1
        self._lbg = np.concatenate([np.zeros(nc * n), [-np.inf, -np.inf], np.full(2 * rows, -np.inf),
                                    -np.ones(2 * rows)])
        self._ubg = np.concatenate([np.zeros(nc * n), [0.0, 0.0], np.ones(2 * rows), np.full(2 * rows, np.inf)])
        opts = ipopt_options(max_iter)
        p = ca.vertcat(ca.vec(road), ca.vec(mask), share, price)
        self.solver = ca.nlpsol("window", "ipopt", {"x": z, "p": p, "f": cost, "g": g}, opts)

    def solve(self, s0: np.ndarray, guess_states: np.ndarray, guess_areas: np.ndarray, road: np.ndarray,
              mask: np.ndarray, share: np.ndarray = (1.0, 1.0),
              price: float = 0.0) -> tuple[np.ndarray, str, int, np.ndarray]:
        """From carried state ``s0`` (nc), the guess (nc x rows states, rows x 2 areas), the window's
        road (2 x rows, absolute), row weights (rows), each tire's allowed mean square dynamic load
        over the window relative to the limit's (``share``, 2; see :func:`tire_share`; :data:`FREE`:
        none) and the price of that mean square in the cost (``price``, >= 0):
        (areas (rows x 2, in the box), IPOPT's status, iterations, slacks)."""
        nc, rows = self.nc, self.n_w + 1
        xs0 = (guess_states / self.scale[:, None]).ravel(order="F")
        v0 = np.clip((self.a_min / guess_areas.T) ** 2, self.q_min, 1.0).ravel(order="F")
        z0 = np.concatenate([xs0, v0, np.zeros(3)])
        lbx = np.full(nc * rows, -np.inf)
        ubx = np.full(nc * rows, np.inf)
        lbx[:nc] = ubx[:nc] = s0 / self.scale
        lbx = np.concatenate([lbx, np.full(2 * rows, self.q_min), np.zeros(3)])
        ubx = np.concatenate([ubx, np.ones(2 * rows), np.full(3, np.inf)])
        p = np.concatenate([road.ravel(order="F"), mask, np.asarray(share, float), [float(price)]])
        sol = self.solver(x0=z0, p=p, lbx=lbx, ubx=ubx, lbg=self._lbg, ubg=self._ubg)
        stats = self.solver.stats()
        z = np.array(sol["x"]).ravel()
        v = np.clip(z[nc * rows:nc * rows + 2 * rows].reshape((2, rows), order="F"), self.q_min, 1.0)
        areas = np.clip(self.a_min / np.sqrt(v), self.a_min, self.a_max).T
        return (np.ascontiguousarray(areas), str(stats.get("return_status", "unknown")),
                int(stats.get("iter_count", -1)), z[-3:])


@dataclass
class HorizonResult:
    """One horizon's receding-horizon run: the replayed run's metrics and J, the applied areas
    ((n + 1) x 2), per window its row, IPOPT's status, iterations, wall time and slacks, and
    passive's limits it was held to."""

    horizon_s: float
    every: int
    j: float
    metrics: dict
    areas: np.ndarray
    keeps_constraints: bool
    windows: list[dict]
    wall_s: float
    limits: Limits

    @property
    def windows_solved(self) -> int:
        """How many windows IPOPT solved (:data:`~susp_ros.studies.bound.SOLVED`)."""
        return sum(w["status"] in SOLVED for w in self.windows)


def run_tire_loads(params: Params, result) -> np.ndarray:
    """Each tire's dynamic load along an engine run (2 x rows) [N], as the metric counts it
    (:func:`susp_ros.model.metrics.dynamic_tire_loads`)."""
    return dynamic_tire_loads(np.vstack([result["z_lr"], result["z_rr"]]), np.vstack([result["z_lw"], result["z_rw"]]),
                              static_tire_load_n=params.static_tire_load_n,
                              tire_stiffness_n_per_m=params.vehicle.tire_stiffness,
                              tire_contact=params.vehicle.tire_contact)


def tire_share(spent: np.ndarray, rows_total: int, k0: int, limit_n: float) -> np.ndarray:
    """Each tire's allowed mean square dynamic load for a window from row ``k0``, over ``limit_n^2``:
    of the whole run's allowance (``rows_total * limit_n^2``) what the rows before ``k0`` have not
    spent (``spent``: their sum of squares per tire [N^2]), shared evenly among the ``rows_total -
    k0`` rows left. Below 0 when they have overspent (the window's slack then pays for it)."""
    left = rows_total - k0
    if left <= 0:
        return np.zeros(2)
    return (rows_total * limit_n**2 - np.asarray(spent, dtype=float)) / (left * limit_n**2)


#: The window's rows past the road it knows [s]: the road held at its last known height there, so
#: that a window does not end the motion it leaves to the next one at its own end (without them
#: the short horizons store the bump's energy in the struts and are worse than passive)
TAIL_S = 0.5


def receding_horizon(params: Params, scenario: str, duration_s: float | None, horizon_s: float, every: int,
                     max_iter: int = 500, tail_s: float = TAIL_S,
                     on_window: Callable[[dict], None] | None = None,
                     tire_price: float | None = None) -> HorizonResult:
    """The receding-horizon sequence with ``horizon_s`` of road known, re-solved every ``every``
    periods (module docstring); the first window starts from passive's commands.

    ``tire_price`` None: each window keeps its share of the run's tire load allowance
    (:func:`tire_share`). A number (>= 0): no share, the window's cost charges each tire's mean
    square dynamic load over the limit's at that price instead (the same price in every window: a
    constant of the sequence, using no road beyond the window; :func:`priced_horizon` finds it)."""
    t0 = time.perf_counter()
    model = BoundModel(params)
    passive_run, passive_metrics = run(params, scenario, "passive", duration_s=duration_s)
    limits = Limits.of(passive_metrics)
    rows = len(passive_run["t"])
    period = params.control_period_s
    n_h = max(1, int(round(horizon_s / period)))
    n_w = n_h + int(round(tail_s / period))
    problem = WindowProblem(model, n_w, limits, passive_run, max_iter=max_iter)
    road = np.vstack([passive_run["z_lr"], passive_run["z_rr"]])
    plan = np.column_stack([passive_run["cmd_area_l"], passive_run["cmd_area_r"]]).astype(float)
    windows: list[dict] = []
    for k0 in range(0, rows, int(every)):
        rep, _ = run(params, scenario, ReplayController(params, areas=plan), duration_s=duration_s)
        carried = carried_trajectory(model, rep)
        idx = np.minimum(np.arange(k0, k0 + n_w + 1), rows - 1)  # rows past the end: the last, weight 0
        mask = (np.arange(k0, k0 + n_w + 1) < rows).astype(float)
        known = road[:, np.minimum(np.arange(k0, k0 + n_w + 1), min(k0 + n_h, rows - 1))]  # held past k0 + N
        if tire_price is None:
            spent = np.sum(run_tire_loads(params, rep)[:, :k0] ** 2, axis=1)
            share = tire_share(spent, rows, k0, problem.tire_limit_n)
        else:
            share = np.full(2, FREE)
        tw = time.perf_counter()
        areas, status, iters, slack = problem.solve(carried[:, k0], carried[:, idx], plan[idx], known, mask, share,
                                                    price=0.0 if tire_price is None else tire_price)
        inside = idx[mask > 0]
        plan[inside] = areas[: len(inside)]  # the first `every` applied; the rest the next window's start
        entry = {"row": k0, "status": status, "iterations": iters, "wall_s": time.perf_counter() - tw,
                 "slack": [float(s) for s in slack],
                 "tire_share": None if tire_price is not None else [float(x) for x in share]}
        windows.append(entry)
        if on_window is not None:
            on_window(entry)
    rep, metrics = run(params, scenario, ReplayController(params, areas=plan), duration_s=duration_s)
    return HorizonResult(horizon_s=float(horizon_s), every=int(every), j=float(metrics["wk_rms_body_acceleration"]),
                         metrics=metrics, areas=plan, keeps_constraints=limits.kept_by(metrics), windows=windows,
                         wall_s=time.perf_counter() - t0, limits=limits)


#: :func:`priced_horizon`: the first price tried after 0, the factor by which it grows until a
#: replay keeps passive's limits, and at most how many times it grows
PRICE_START, PRICE_GROWTH, PRICE_GROW_MAX = 1.0, 4.0, 5
#: :func:`priced_horizon`'s aim: the replay's tire load RMS this far (relative) below passive's, and
#: done once a kept run is within PRICE_TOLERANCE of that aim
PRICE_AIM, PRICE_TOLERANCE = -0.002, 0.002


def priced_horizon(params: Params, scenario: str, duration_s: float | None, horizon_s: float, every: int,
                   max_iter: int = 500, tail_s: float = TAIL_S, steps: int = 3,
                   on_window: Callable[[dict], None] | None = None,
                   on_try: Callable[[dict], None] | None = None) -> tuple[HorizonResult, float, list[dict]]:
    """The priced receding horizon (:func:`receding_horizon` with ``tire_price``) at the price that
    keeps passive's limits on the whole replay, found on whole replays. Price 0 first; if its replay
    breaks the limits, :data:`PRICE_START`, grown by :data:`PRICE_GROWTH` until one keeps them (at
    most :data:`PRICE_GROW_MAX` times); then up to ``steps`` more prices between the last that broke
    them (lo) and the first that kept them (hi), each where the line through their tire load
    excesses (replay's RMS over passive's, minus 1) meets :data:`PRICE_AIM`, kept at least 2 %
    of the interval from either end (the tire load falls as the price rises, though not smoothly:
    each window is a local optimum, so the aim is only approached); it stops once
    a kept run's excess is within :data:`PRICE_TOLERANCE` of the aim. Returns the run of least J
    among those that keep the limits (when none did, the last tried, its ``keeps_constraints``
    False), its price, and every try in order: ``{"price", "j", "tire_rms_ratio", "travel_ratio",
    "tire_excess", "keeps_constraints", "windows_solved", "wall_s"}``."""
    tries: list[dict] = []
    best: list[tuple[HorizonResult, float]] = []
    last: list[tuple[HorizonResult, float]] = []

    def attempt(price: float) -> dict:
        res = receding_horizon(params, scenario, duration_s, horizon_s, every, max_iter=max_iter, tail_s=tail_s,
                               on_window=on_window, tire_price=price)
        lim = Limits.of(res.metrics)
        entry = {"price": float(price), "j": res.j, "tire_rms_ratio": lim.tire_rms_ratio,
                 "travel_ratio": lim.travel_ratio, "tire_excess": lim.tire_rms_ratio / res.limits.tire_rms_ratio - 1.0,
                 "keeps_constraints": bool(res.keeps_constraints),
                 "windows_solved": res.windows_solved, "wall_s": res.wall_s}
        tries.append(entry)
        if on_try is not None:
            on_try(entry)
        last[:] = [(res, float(price))]
        if res.keeps_constraints and (not best or res.j < best[0][0].j):
            best[:] = [(res, float(price))]
        return entry

    lo = attempt(0.0)
    if not lo["keeps_constraints"]:
        hi, price = None, PRICE_START
        for _ in range(PRICE_GROW_MAX + 1):
            entry = attempt(price)
            if entry["keeps_constraints"]:
                hi = entry
                break
            lo, price = entry, price * PRICE_GROWTH
        for _ in range(int(steps) if hi is not None else 0):
            if abs(hi["tire_excess"] - PRICE_AIM) <= PRICE_TOLERANCE:
                break
            a, b, ea, eb = lo["price"], hi["price"], lo["tire_excess"], hi["tire_excess"]
            mid = a + (b - a) * (ea - PRICE_AIM) / (ea - eb) if ea > eb else 0.5 * (a + b)
            mid = min(max(mid, a + 0.02 * (b - a)), b - 0.02 * (b - a))
            entry = attempt(mid)
            if entry["keeps_constraints"]:
                hi = entry
            else:
                lo = entry
    res, price = (best or last)[0]
    return res, price, tries
