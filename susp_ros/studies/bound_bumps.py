"""Can any command sequence meet the paper's 16 bump targets? The worst target margin, minimised.

The targets (:func:`susp_ros.analysis.tables.target_verdicts`): on the paper's two situations
(``same_time``: Table 2, 6 entries; ``different_time``: Table 3, 10 entries), every table entry
(RMS and maximum of body displacement, body acceleration, roll angle, roll acceleration and
suspension deflection) reduced against the passive run of the same case, by at least the
paper's reduction where its text gives one (:data:`susp_ros.analysis.paper.PAPER_REDUCTIONS`).
An entry's margin is its change plus its required reduction [%] (< 0: met), the case's margin
the worst entry's (the robustness study's bump margin).

The problem: over the commanded orifice areas of both situations, minimise ``s`` subject to every
entry's margin <= ``s`` (epigraph form; the maxima as one constraint per row, the
``different_time`` maxima — the mean of the two impacts' peaks — with one auxiliary peak per
impact window). Its model is the plant of :class:`~susp_ros.studies.bound_model.BoundModel`
(the smooth twins of the engine's kinks, the valve lag exact), on a coarser grid than the
engine's:

- the commands are held over ``hold`` control periods (one decision per strut and block, the
  ``v = (A_min / A)^2`` of :mod:`susp_ros.studies.bound`); the sequence the engine replays is
  the held one at the control rate, so the optimiser's space is exactly what is replayed;
- one shooting node per control period, ``rk4_per_period`` RK4 steps in it (the engine takes
  ``sim.substeps``), the table's outputs at every row, so the RMS and maxima are over the
  engine's own rows;
- the rows before ``lead_s`` ahead of the first impact are left out: the plant rests there
  (checked on the passive run), so no command changes them; their commands are passive's.

Every solution is replayed through the engine (:mod:`susp_ros.control.replay`): the replayed
margins are the result, the optimiser's prediction is reported beside them. A local optimiser:
the best worst margin found, not a proof that none better exists.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from susp_ros.analysis.paper import PAPER_REDUCTIONS, TABLE_METRICS
from susp_ros.analysis.tables import entry_value, target_verdicts
from susp_ros.engine.period import RunResult
from susp_ros.model import hydraulics as hy
from susp_ros.model.layout import DTHETA, DZ_B, N_STATE, STATE_NAMES, THETA, Z_B, Z_LW, Z_RW
from susp_ros.studies.bound import SOLVED, compiled_period, ipopt_options
from susp_ros.studies.bound_model import BoundModel

__all__ = ["SCENARIOS", "BumpCase", "BumpProblem", "BumpSolution", "margins_of", "worst_margin"]

#: The paper's two situations, in the order of its tables.
SCENARIOS = ("same_time", "different_time")
#: The table's signals, in the order of the model's row outputs.
SIGNALS = ("body_displacement", "body_acceleration", "roll_angle", "roll_acceleration", "suspension_deflection")


def margins_of(metrics: dict, passive: dict, scenario: str) -> list[dict]:
    """Per table entry of ``scenario``: metric, kind, change [%], required [%] and margin [%] (change
    plus the required reduction; < 0: met), as the robustness study's bump margin."""
    out = []
    for v in target_verdicts(metrics, passive, scenario):
        out.append({"scenario": scenario, "metric": v["metric"], "kind": v["kind"], "change_pct": v["change_pct"],
                    "required_pct": v["required_pct"], "margin_pct": v["change_pct"] - v["required_pct"],
                    "met": bool(v["met"])})
    return out


def worst_margin(entries: list[dict]) -> dict:
    """The entry with the largest margin (the case's margin)."""
    return max(entries, key=lambda e: e["margin_pct"])


@dataclass
class BumpCase:
    """One situation: its passive engine run (the reference of every target) and the rows the problem
    covers, ``k0`` .. n (n + 1 rows in the run, ``k0 + blocks * hold == n``)."""

    scenario: str
    passive: RunResult
    passive_metrics: dict
    k0: int
    blocks: int
    hold: int
    impact_starts_s: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.passive["t"]) - 1

    def impact_rows(self) -> list[np.ndarray]:
        """The rows (indices into the problem's rows k0..n) of each impact window, as
        :func:`susp_ros.model.metrics.max_mean_of_impacts` cuts them."""
        t = self.passive["t"][self.k0:]
        starts = sorted(set(s for s in self.impact_starts_s if s <= self.passive["t"][-1]))
        out = []
        for j, s in enumerate(starts):
            end = starts[j + 1] if j + 1 < len(starts) else np.inf
            out.append(np.nonzero((t >= s) & (t < end))[0])
        return out


def make_case(scenario: str, passive: RunResult, passive_metrics: dict, hold: int, lead_s: float) -> BumpCase:
    """The case of ``scenario``: the first row the problem carries is ``lead_s`` before the first
    impact (rounded down so whole blocks of ``hold`` periods reach the last row), or 0 when the
    passive run is not at rest before it."""
    n = len(passive["t"]) - 1
    period = float(passive["t"][1] - passive["t"][0])
    starts = tuple(float(s) for s in passive.impact_starts_s)
    first = min(starts) if starts else 0.0
    k_first = max(0, int(np.floor((first - lead_s) / period + 1e-9)))
    blocks = int(np.ceil((n - k_first) / hold))
    k0 = max(0, n - blocks * hold)
    if k0 > 0:
        states = np.vstack([passive[k] for k in STATE_NAMES])[:, :k0 + 1]
        road = np.vstack([passive["z_lr"], passive["z_rr"]])[:, :k0 + 1]
        if np.any(states != 0.0) or np.any(road != 0.0):
            k0 = 0
    blocks = (n - k0) // hold
    k0 = n - blocks * hold
    return BumpCase(scenario, passive, passive_metrics, k0, blocks, hold, starts)


def period_rows_function(model: BoundModel, rk4_per_period: int) -> ca.Function:
    """``P(s, u, r0, r1) -> (s_next, row)``: one control period from carried state ``s`` (x, then the
    applied areas with a lag) under the commanded areas ``u`` (2) [m^2], the road heights at its
    row and the next (2 each, absolute); ``row`` the table's signals (:data:`SIGNALS`) at the
    period's row, as the engine's row records them (from the areas the valve has there)."""
    s = ca.SX.sym("s", model.n_mech)
    u = ca.SX.sym("u", 2)
    r0 = ca.SX.sym("r0", 2)
    r1 = ca.SX.sym("r1", 2)
    x = s[:N_STATE]
    start = s[N_STATE:N_STATE + 2] if model.lag else u
    row = _row(x, model.derivative(x, start[0], start[1], r0[0], r0[1]), model.c[hy.A_HALF])
    parts = model.mech_step(x, u, start, r0, r1, rk4_per_period)
    return ca.Function("bump_period", [s, u, r0, r1], [ca.vertcat(*parts), row], ["s", "u", "r0", "r1"],
                       ["s_next", "row"])


def last_row_function(model: BoundModel) -> ca.Function:
    """``L(s, u, r) -> row``: the table's signals at the run's last row (no step; the engine repeats
    the last command there)."""
    s = ca.SX.sym("s", model.n_mech)
    u = ca.SX.sym("u", 2)
    r = ca.SX.sym("r", 2)
    x = s[:N_STATE]
    applied = s[N_STATE:N_STATE + 2] if model.lag else u
    dx = model.derivative(x, applied[0], applied[1], r[0], r[1])
    return ca.Function("bump_last", [s, u, r], [_row(x, dx, model.c[hy.A_HALF])])


def _row(x, dx, a_half):
    """The table's signals (:data:`SIGNALS`) of a row from its state and derivative."""
    e_l = x[Z_LW] - x[Z_B] - a_half * x[THETA]
    e_r = x[Z_RW] - x[Z_B] + a_half * x[THETA]
    return ca.vertcat(x[Z_B], dx[DZ_B], x[THETA], dx[DTHETA], 0.5 * (e_l + e_r))


@dataclass
class BumpSolution:
    """One solve: its start, IPOPT's status, the commanded areas per scenario ((n + 1, 2) [m^2], the
    engine's rows, held over blocks) and the optimiser's predicted entries (margins [%])."""

    start: str
    status: str
    success: bool
    iterations: int
    wall_s: float
    predicted_s_pct: float
    areas: dict[str, np.ndarray] = field(default_factory=dict)
    predicted: list[dict] = field(default_factory=list)


class BumpProblem:
    """The worst-margin NLP over both situations (module docstring).

    Parameters
    ----------
    model : the plant in CasADi (the case's params: valve lag, tire contact).
    cases : the two :class:`BumpCase` (same ``hold``).
    rk4_per_period : RK4 steps per control period in the optimiser's model.
    max_iter : IPOPT's iteration limit per solve.
    jit : compile the block map and its derivatives with gcc.
    """

    def __init__(self, model: BoundModel, cases: list[BumpCase], rk4_per_period: int = 1, max_iter: int = 300,
                 jit: bool = True) -> None:
        self.model = model
        self.cases = cases
        va = model.params.valve
        self.a_min, self.a_max = va.orifice_area_min, va.orifice_area_max
        self.q_min = (self.a_min / self.a_max) ** 2
        self.nominal = va.nominal_orifice_area
        hold = cases[0].hold
        assert all(c.hold == hold for c in cases)
        self.hold = hold
        ns = model.n_mech
        self.ns = ns
        self._period_num = period_rows_function(model, rk4_per_period)
        step = compiled_period(self._period_num, jit)
        last = last_row_function(model)
        s_var = ca.MX.sym("s_margin")  # the worst margin, a fraction (margin_pct / 100)
        parts_z = [s_var]
        self._lbz, self._ubz = [np.array([-0.5])], [np.array([10.0])]  # cap = 1 + s - R > 0
        g, lbg, ubg = [], [], []
        self._layout = []  # per case: offsets of its states, v and peaks in the decision vector, its scale
        self._rows_fn = []
        params = []
        offset = 1
        for case in cases:
            b = case.blocks
            pm = case.passive_metrics
            ref = np.vstack([case.passive[k] for k in STATE_NAMES])
            floors = np.array([1e-4, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3, 1e-5, 1e-4])
            scale = np.maximum(np.max(np.abs(ref), axis=1), floors)
            if model.lag:
                scale = np.concatenate([scale, [self.nominal] * 2])
            n_p = b * hold  # periods carried: one shooting node per period
            xs = ca.MX.sym(f"xs_{case.scenario}", ns, n_p + 1)
            v = ca.MX.sym(f"v_{case.scenario}", 2, b)
            road = ca.MX.sym(f"road_{case.scenario}", 2, n_p + 1)
            params.append(ca.vec(road))
            sc = ca.DM(scale)
            x = ca.repmat(sc, 1, n_p + 1) * xs
            spread = ca.DM(np.kron(np.eye(b), np.ones((1, hold))))  # block -> its periods
            areas = self.a_min / ca.sqrt(ca.mtimes(v, ca.sparsify(spread)))
            x_next, rows = step.map(n_p, "serial")(x[:, :n_p], areas, road[:, :n_p], road[:, 1:])
            rows = ca.horzcat(rows, last(x[:, n_p], areas[:, n_p - 1], road[:, n_p]))
            n_rows_all = case.n + 1  # the metric's rows: those before k0 are 0
            defects = (x_next - x[:, 1:]) / ca.repmat(sc, 1, n_p)
            g.append(ca.vec(defects))
            lbg.append(np.zeros(ns * n_p))
            ubg.append(np.zeros(ns * n_p))
            windows = case.impact_rows() if case.scenario == "different_time" else []
            peaks = ca.MX.sym(f"peaks_{case.scenario}", len(SIGNALS) * len(windows)) if windows else None
            z_parts = [ca.vec(xs), ca.vec(v)] + ([peaks] if windows else [])
            lbx = np.full((ns, n_p + 1), -np.inf)
            ubx = np.full((ns, n_p + 1), np.inf)
            s0 = np.zeros(ns)
            s0[:N_STATE] = [case.passive[k][case.k0] for k in STATE_NAMES]
            if model.lag:
                s0[N_STATE:] = [case.passive["area_l"][case.k0], case.passive["area_r"][case.k0]]
            lbx[:, 0] = ubx[:, 0] = s0 / scale
            self._lbz += [lbx.ravel(order="F"), np.full(2 * b, self.q_min)]
            self._ubz += [ubx.ravel(order="F"), np.ones(2 * b)]
            if windows:
                self._lbz.append(np.zeros(peaks.numel()))
                self._ubz.append(np.full(peaks.numel(), np.inf))
            layout = {"xs": offset, "v": offset + ns * (n_p + 1), "peaks": offset + ns * (n_p + 1) + 2 * b,
                      "n_peaks": 0 if not windows else peaks.numel(), "scale": scale, "s0": s0, "chains": []}
            offset = layout["peaks"] + layout["n_peaks"]
            self._layout.append(layout)
            parts_z.extend(z_parts)

            def running_max(y_rows, name: str, signal: int, cols: np.ndarray, p_val: float, layout=layout):
                """A running maximum r_k >= |y_k|, r_k >= r_k-1 along ``y_rows``: its last element is the
                maximum. Each constraint row holds one row's y and two of r, so no column of the constraint
                Jacobian is dense (an epigraph variable in every row would make one, and CasADi's coloring
                of the Jacobian then takes one reverse sweep per row)."""
                nonlocal offset
                r = ca.MX.sym(name, y_rows.numel())
                parts_z.append(r)
                self._lbz.append(np.zeros(r.numel()))
                self._ubz.append(np.full(r.numel(), np.inf))
                layout["chains"].append((offset, signal, cols, p_val))
                offset += r.numel()
                g.extend([y_rows - r, -y_rows - r, r[:-1] - r[1:]])
                lbg.append(np.full(3 * r.numel() - 1, -np.inf))
                ubg.append(np.zeros(3 * r.numel() - 1))
                return r[-1]

            for name in TABLE_METRICS[case.scenario]:
                i = SIGNALS.index(name)
                for kind in ("rms", "max"):
                    p_val = float(entry_value(pm, case.scenario, name, kind))
                    req = PAPER_REDUCTIONS.get((case.scenario, name, kind), 0.0) / 100.0
                    cap = 1.0 + s_var - req  # value / passive <= 1 + s - R
                    y = rows[i, :] / p_val
                    if kind == "rms":
                        g.append(ca.sumsqr(y) / n_rows_all - cap**2)  # squared: a Hessian by rows, not dense
                        lbg.append([-np.inf])
                        ubg.append([0.0])
                    elif not windows:
                        top = running_max(ca.vec(y), f"max_{case.scenario}_{name}", i, np.arange(y.numel()), p_val)
                        g.append(top - cap)
                        lbg.append([-np.inf])
                        ubg.append([0.0])
                    else:
                        pk = peaks[SIGNALS.index(name) * len(windows):(SIGNALS.index(name) + 1) * len(windows)]
                        for j, w in enumerate(windows):
                            yw = ca.vec(y[:, w.tolist()])
                            top = running_max(yw, f"max_{case.scenario}_{name}_{j}", i, np.asarray(w), p_val)
                            g.append(top - pk[j])
                            lbg.append([-np.inf])
                            ubg.append([0.0])
                        g.append(ca.sum1(pk) / len(windows) - cap)
                        lbg.append([-np.inf])
                        ubg.append([0.0])
            self._rows_fn.append((rows, case))
        z = ca.vertcat(*parts_z)
        p = ca.vertcat(*params)
        self._lbz = np.concatenate(self._lbz)
        self._ubz = np.concatenate(self._ubz)
        self._lbg = np.concatenate([np.atleast_1d(np.asarray(a, dtype=float)) for a in lbg])
        self._ubg = np.concatenate([np.atleast_1d(np.asarray(a, dtype=float)) for a in ubg])
        opts = {**ipopt_options(max_iter, tol=1e-7, acceptable_tol=1e-5), "expand": not jit}
        g_all = ca.vertcat(*g)
        self.solver = ca.nlpsol("bound_bumps", "ipopt", {"x": z, "p": p, "f": s_var, "g": g_all}, opts)
        self._rows = ca.Function("bump_rows", [z, p], [r for r, _ in self._rows_fn])
        self.n_z = z.numel()
        self.n_g = g_all.numel()

    def road_parameter(self) -> np.ndarray:
        """The road heights of both cases' rows k0..n, as the problem's parameter."""
        return np.concatenate([np.vstack([c.passive["z_lr"], c.passive["z_rr"]])[:, c.k0:].ravel(order="F")
                               for c in self.cases])

    def initial_guess(self, runs: dict[str, tuple[RunResult, dict]]) -> np.ndarray:
        """The decision vector of a law's engine runs of both cases: its commanded areas' v averaged
        over each block, the model's states under those held commands (from the case's first row),
        their peaks and worst margin."""
        z = [np.array([0.0])]
        for case, lay in zip(self.cases, self._layout, strict=True):
            r, _ = runs[case.scenario]
            n_p = case.blocks * case.hold
            cmd = np.vstack([r["cmd_area_l"], r["cmd_area_r"]])[:, case.k0:case.k0 + n_p]
            v = np.clip((self.a_min / cmd) ** 2, self.q_min, 1.0).reshape(2, case.blocks, case.hold).mean(axis=2)
            areas = np.repeat(self.a_min / np.sqrt(v), case.hold, axis=1)
            road = np.vstack([case.passive["z_lr"], case.passive["z_rr"]])[:, case.k0:]
            xs = np.empty((self.ns, n_p + 1))
            xs[:, 0] = lay["s0"]
            for k in range(n_p):
                nxt, _ = self._period_num(xs[:, k], areas[:, k], road[:, k], road[:, k + 1])
                xs[:, k + 1] = np.asarray(nxt).ravel()
            z.append((xs / lay["scale"][:, None]).ravel(order="F"))
            z.append(v.ravel(order="F"))
            z.append(np.zeros(lay["n_peaks"] + sum(len(cols) for _, _, cols, _ in lay["chains"])))
        z = np.concatenate(z)
        rows = self._rows(z, self.road_parameter())
        rows = [rows] if isinstance(rows, ca.DM) else rows
        for r, case, lay in zip(rows, self.cases, self._layout, strict=True):
            if lay["n_peaks"]:
                r = np.array(r)
                pk = []
                for name in SIGNALS:
                    p_val = float(entry_value(case.passive_metrics, case.scenario, name, "max"))
                    pk += [float(np.max(np.abs(r[SIGNALS.index(name)][w]))) / p_val for w in case.impact_rows()]
                z[lay["peaks"]:lay["peaks"] + lay["n_peaks"]] = pk
            r = np.array(r)
            for start, signal, cols, p_val in lay["chains"]:
                z[start:start + len(cols)] = np.maximum.accumulate(np.abs(r[signal][cols]) / p_val)
        z[0] = worst_margin(self.predicted_entries(z))["margin_pct"] / 100.0
        return z

    def areas_of(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """The commanded areas per scenario ((n + 1, 2) [m^2], the engine's rows) of a decision vector:
        passive's before k0, each block's held over its periods, the last block's at row n."""
        out = {}
        for case, lay in zip(self.cases, self._layout, strict=True):
            v = np.clip(np.asarray(z[lay["v"]:lay["v"] + 2 * case.blocks]).reshape((2, case.blocks), order="F"),
                        self.q_min, 1.0)
            held = np.clip(self.a_min / np.sqrt(v), self.a_min, self.a_max)
            areas = np.column_stack([case.passive["cmd_area_l"], case.passive["cmd_area_r"]]).copy()
            areas[case.k0:case.n] = np.repeat(held.T, case.hold, axis=0)
            areas[case.n] = held[:, -1]
            out[case.scenario] = np.ascontiguousarray(areas)
        return out

    def predicted_entries(self, z: np.ndarray) -> list[dict]:
        """The model's table entries along ``z`` (its own states), as margins against passive."""
        rows = self._rows(z, self.road_parameter())
        rows = [rows] if isinstance(rows, ca.DM) else rows
        out = []
        for r, case in zip(rows, self.cases, strict=True):
            r = np.array(r)
            n_all = case.n + 1
            windows = case.impact_rows()
            for name in TABLE_METRICS[case.scenario]:
                sig = r[SIGNALS.index(name)]
                for kind in ("rms", "max"):
                    p_val = float(entry_value(case.passive_metrics, case.scenario, name, kind))
                    if kind == "rms":
                        val = float(np.sqrt(np.sum(sig**2) / n_all))
                    elif case.scenario == "different_time":
                        val = float(np.mean([np.max(np.abs(sig[w])) for w in windows]))
                    else:
                        val = float(np.max(np.abs(sig)))
                    req = PAPER_REDUCTIONS.get((case.scenario, name, kind), 0.0)
                    change = 100.0 * (val / p_val - 1.0)
                    out.append({"scenario": case.scenario, "metric": name, "kind": kind, "change_pct": change,
                                "required_pct": -req, "margin_pct": change + req})
        return out

    def solve(self, start: str, runs: dict[str, tuple[RunResult, dict]]) -> BumpSolution:
        """Solve from a law's engine runs of both cases ({scenario: (run, metrics)})."""
        z0 = self.initial_guess(runs)
        t0 = time.perf_counter()
        sol = self.solver(x0=z0, p=self.road_parameter(), lbx=self._lbz, ubx=self._ubz, lbg=self._lbg,
                          ubg=self._ubg)
        wall = time.perf_counter() - t0
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        z = np.array(sol["x"]).ravel()
        finite = bool(np.all(np.isfinite(z)))
        out = BumpSolution(start=start, status=status, success=finite and status in SOLVED,
                           iterations=int(stats.get("iter_count", -1)), wall_s=wall,
                           predicted_s_pct=100.0 * float(z[0]) if finite else float("nan"))
        if finite:
            out.areas = self.areas_of(z)
            out.predicted = self.predicted_entries(z)
        return out


def _signal(run: RunResult, name: str) -> np.ndarray:
    if name == "suspension_deflection":
        return 0.5 * (run["s_l"] + run["s_r"])
    return run[{"body_displacement": "z_b", "body_acceleration": "ddz_b", "roll_angle": "theta",
                "roll_acceleration": "ddtheta"}[name]]
