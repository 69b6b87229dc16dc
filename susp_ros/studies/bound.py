"""The limit of a semiactive suspension on one case: the best command sequence with the whole road known.

The problem (docs/studies.md, "The bound"): over the commanded orifice areas u_k (left, right;
one per control period, inside [A_min, A_max]) of a case, minimise the Wk-weighted RMS body
acceleration of :class:`~susp_ros.studies.bound_model.BoundModel` (the engine's plant in CasADi,
the Wk filter's states in the problem, so the cost is the metric) subject to the dynamic tire
load RMS of either tire and the peak strut travel no worse than given limits (passive's on the
same case, tightened by :data:`CONSTRAINT_MARGIN`). Direct multiple shooting, one shooting node
per control period (the model's period map, RK4 substeps and the valve lag inside), solved by
IPOPT (MUMPS), from the engine trajectory of a start law (its commanded areas and states). The
decision per strut and period is ``v = (A_min / A)^2`` in [(A_min / A_max)^2, 1]: the orifice's
part of the damping force is linear in it.

:class:`BoundProblem` builds the problem once for a case (the road enters as a parameter) and
solves it from any number of starts; what a sequence is worth is decided by replaying it through
the engine (:mod:`susp_ros.control.replay`), not by the optimiser's prediction.

A local optimiser: the result is the best sequence found, not a proof of optimality.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from susp_ros.control import CONTROLLERS
from susp_ros.control.replay import ReplayController
from susp_ros.engine.experiment import run
from susp_ros.engine.period import RunResult
from susp_ros.errors import UserError
from susp_ros.model.layout import N_STATE, STATE_NAMES
from susp_ros.model.params import Params
from susp_ros.studies.bound_model import OUTPUTS, BoundModel

__all__ = ["CONSTRAINT_MARGIN", "DEFAULT_STARTS", "BoundProblem", "BoundUnsolved", "CaseBound", "Limits",
           "JIT_CACHE_ENV", "SOLVED", "Solution", "carried_trajectory", "compiled_period", "ipopt_options",
           "jit_compiler", "law_table", "solve_case"]

#: The optimiser's constraints are the limits times (1 - this): the smoothing and the solver's
#: tolerance leave the replay a little off the prediction, and the replay must keep the limits.
CONSTRAINT_MARGIN = 2e-3

#: IPOPT's return statuses that count as solved
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

#: The laws whose runs start the optimiser by default; ``best`` is the shipped law other than passive
#: and skyhook with the least J among those that keep the constraints (the least J of all when none does).
DEFAULT_STARTS = ("passive", "skyhook", "best")


def ipopt_options(max_iter: int, tol: float = 1e-8, acceptable_tol: float = 1e-6) -> dict:
    """CasADi's nlpsol options of the bound's problems: IPOPT with MUMPS, tolerance ``tol``
    (``acceptable_tol`` accepted after 5 iterations), the adaptive barrier, no relaxation of the
    bounds, ``max_iter`` iterations; its print level from ``BOUND_IPOPT_PRINT`` (default 0, silent)."""
    import os

    return {
        "print_time": False,
        "ipopt.print_level": int(os.environ.get("BOUND_IPOPT_PRINT", "0")),
        "ipopt.sb": "yes",
        "ipopt.max_iter": int(max_iter),
        "ipopt.tol": float(tol),
        "ipopt.acceptable_tol": float(acceptable_tol),
        "ipopt.acceptable_iter": 5,
        "ipopt.linear_solver": "mumps",
        "ipopt.mu_strategy": "adaptive",
        "ipopt.bound_relax_factor": 0.0,
    }


class BoundUnsolved(UserError):
    """A case with no bound: IPOPT solved it from no start, or every solution broke the constraints
    when replayed (one line naming the case and the statuses); ``starts``: what each start gave."""

    def __init__(self, message: str, starts: list[dict] | None = None) -> None:
        super().__init__(message)
        self.starts = starts or []


@dataclass(frozen=True)
class Limits:
    """What the sequence must keep: max over both tires of the dynamic tire load RMS over the static
    load [-], and the peak strut travel over the stroke limit [-] (metrics of docs/model.md 9)."""

    tire_rms_ratio: float
    travel_ratio: float

    @classmethod
    def of(cls, metrics: dict) -> Limits:
        """The limits a run's metrics give (passive's: the bound's constraints)."""
        return cls(float(metrics["dynamic_tire_load_rms_ratio"]["max"]), float(metrics["peak_strut_travel_ratio"]))

    def kept_by(self, metrics: dict, rel: float = 1e-9) -> bool:
        """Whether a run's metrics keep these limits (within ``rel`` relative)."""
        other = Limits.of(metrics)
        return (other.tire_rms_ratio <= self.tire_rms_ratio * (1.0 + rel)
                and other.travel_ratio <= self.travel_ratio * (1.0 + rel))


@dataclass
class Solution:
    """One solve: the start it came from, IPOPT's status, the commanded areas ((n + 1, 2), m^2, in
    the box) and the optimiser's own prediction of the cost J [m/s^2] and of the constraints."""

    start: str
    status: str
    success: bool
    iterations: int
    wall_s: float
    areas: np.ndarray
    predicted_j: float
    predicted_limits: Limits


def carried_trajectory(model: BoundModel, result: RunResult) -> np.ndarray:
    """The model's carried state (:attr:`BoundModel.n_carried` x rows) along an engine run: its
    states, applied areas and the Wk filter's states driven by the row's body acceleration."""
    cols = result.columns
    n_rows = len(cols["t"])
    out = np.zeros((model.n_carried, n_rows))
    for j, name in enumerate(STATE_NAMES):
        out[j] = cols[name]
    if model.lag:
        out[N_STATE] = cols["area_l"]
        out[N_STATE + 1] = cols["area_r"]
    w = np.zeros(model.n_wk)
    acc = cols["ddz_b"]
    base = model.n_mech
    for k in range(n_rows):
        out[base:, k] = w
        y = acc[k]
        nxt = np.empty_like(w)
        for i, (b0, b1, b2, _, a1, a2) in enumerate(model.sos):
            o = b0 * y + w[2 * i]
            nxt[2 * i] = b1 * y - a1 * o + w[2 * i + 1]
            nxt[2 * i + 1] = b2 * y - a2 * o
            y = o
        w = nxt
    return out


class BoundProblem:
    """The bound's NLP for one case of ``n_periods`` control periods (module docstring).

    Parameters
    ----------
    model : the plant in CasADi.
    n_periods : control periods of the case (rows n_periods + 1).
    x0 : the initial state (equilibrium coordinates).
    limits : the constraints (:class:`Limits`, before :data:`CONSTRAINT_MARGIN`).
    scale_run : an engine run of the case (passive's): the scale of every variable and of the cost.
    max_iter : IPOPT's iteration limit per solve.
    jit : compile the period map and its derivatives to C (gcc, about 4x faster Hessians); False:
        CasADi's SX virtual machine.
    hold : periods each command is held (one decision per strut and block of ``hold`` rows from
        row 0); 1: a command per period.
    """

    def __init__(self, model: BoundModel, n_periods: int, x0: np.ndarray, limits: Limits, scale_run: RunResult,
                 max_iter: int = 200, jit: bool = True, hold: int = 1) -> None:
        if int(hold) < 1:
            raise ValueError(f"hold must be >= 1 (got {hold})")
        self.model = model
        self.n = n = int(n_periods)
        self.hold = hold = int(hold)
        #: the command's blocks: ``hold`` rows each from row 0 (the last one shorter when they do not divide n + 1)
        self.blocks = nb = -(-(n + 1) // hold)
        params = model.params
        va = params.valve
        self.a_min, self.a_max = va.orifice_area_min, va.orifice_area_max
        self.limits = limits
        nc = model.n_carried
        ref = carried_trajectory(model, scale_run)
        floors = np.array([1e-4, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3, 1e-5, 1e-4]
                          + ([va.nominal_orifice_area] * 2 if model.lag else []) + [1e-3] * model.n_wk)
        self.scale = np.maximum(np.max(np.abs(ref), axis=1), floors)
        self.j_ref = max(float(np.sqrt(np.mean(_wk(model, scale_run) ** 2))), 1e-6)
        xs = ca.MX.sym("xs", nc, n + 1)
        vb = ca.MX.sym("v", 2, nb)  # one decision per strut and block
        if hold == 1:
            v = vb
        else:  # each block's decision spread onto its rows
            rows_of = np.arange(n + 1)
            v = ca.mtimes(vb, ca.DM(ca.Sparsity.triplet(nb, n + 1, list(rows_of // hold), list(rows_of)), 1.0))
        road = ca.MX.sym("road", 2, n + 1)
        scale = ca.DM(self.scale)
        x = ca.repmat(scale, 1, n + 1) * xs
        self.q_min = (self.a_min / self.a_max) ** 2
        areas = self.a_min / ca.sqrt(v)  # v = (A_min / A)^2: the orifice's force is linear in it
        step = compiled_period(model.period_function(), jit).map(n, "serial")
        x_next, out = step(x[:, :n], areas[:, :n], road[:, :n], road[:, 1:])
        out = ca.horzcat(out, model.output_function()(x[:, n], areas[:, n], road[:, n]))
        defects = (x_next - x[:, 1:]) / ca.repmat(scale, 1, n)
        rows = n + 1
        iw, it_l, it_r, is_l, is_r = (OUTPUTS.index(k) for k in ("wk_acc", "tire_l", "tire_r", "s_l", "s_r"))
        static = params.static_tire_load_n
        tire_lim = limits.tire_rms_ratio * (1.0 - CONSTRAINT_MARGIN) * static
        travel_lim = limits.travel_ratio * (1.0 - CONSTRAINT_MARGIN) * params.strut.stroke_limit
        cost = ca.sumsqr(out[iw, :]) / rows / self.j_ref**2
        g_tire = ca.vertcat(ca.sumsqr(out[it_l, :]), ca.sumsqr(out[it_r, :])) / (rows * tire_lim**2)
        g_travel = ca.vertcat(ca.vec(out[is_l, :]), ca.vec(out[is_r, :])) / travel_lim
        g = ca.vertcat(ca.vec(defects), g_tire, g_travel)
        z = ca.vertcat(ca.vec(xs), ca.vec(vb))
        self._n_defects = nc * n
        self._lbg = np.concatenate([np.zeros(nc * n), [-np.inf, -np.inf], -np.ones(2 * rows)])
        self._ubg = np.concatenate([np.zeros(nc * n), [1.0, 1.0], np.ones(2 * rows)])
        lbx = np.full((nc, rows), -np.inf)
        ubx = np.full((nc, rows), np.inf)
        s0 = np.zeros(nc)
        s0[:N_STATE] = x0
        if model.lag:
            s0[N_STATE:N_STATE + 2] = va.nominal_orifice_area
        lbx[:, 0] = ubx[:, 0] = s0 / self.scale
        self._lbx = np.concatenate([lbx.ravel(order="F"), np.full(2 * nb, self.q_min)])
        self._ubx = np.concatenate([ubx.ravel(order="F"), np.ones(2 * nb)])
        self._nc = nc
        opts = dict(ipopt_options(max_iter), expand=not jit)
        self.solver = ca.nlpsol("bound", "ipopt", {"x": z, "p": ca.vec(road), "f": cost, "g": g}, opts)
        self._outputs = ca.Function("outputs", [z, ca.vec(road)], [out])

    def initial_guess(self, result: RunResult) -> np.ndarray:
        """The decision vector of an engine run of the case (its carried states and commanded areas;
        with ``hold`` > 1 each block's decision the mean of its rows')."""
        traj = carried_trajectory(self.model, result) / self.scale[:, None]
        cmd = np.vstack([result["cmd_area_l"], result["cmd_area_r"]])
        v = np.clip((self.a_min / cmd) ** 2, self.q_min, 1.0)
        if self.hold > 1:
            pad = np.full((2, self.blocks * self.hold - v.shape[1]), np.nan)
            v = np.nanmean(np.hstack([v, pad]).reshape(2, self.blocks, self.hold), axis=2)
        return np.concatenate([traj.ravel(order="F"), v.ravel(order="F")])

    def areas_of(self, z: np.ndarray) -> np.ndarray:
        """The commanded areas ((n + 1, 2) [m^2], clipped onto the box) of a decision vector."""
        v = np.asarray(z[self._nc * (self.n + 1):]).reshape((2, self.blocks), order="F")
        v = np.repeat(v, self.hold, axis=1)[:, :self.n + 1]
        v = np.clip(v, self.q_min, 1.0)
        return np.ascontiguousarray(np.clip(self.a_min / np.sqrt(v), self.a_min, self.a_max).T)

    def predict(self, z: np.ndarray, road: np.ndarray) -> tuple[float, Limits]:
        """The model's J [m/s^2] and limits along decision vector ``z`` (its own states)."""
        out = np.array(self._outputs(z, road.ravel(order="F")))
        static = self.model.params.static_tire_load_n
        rows = self.n + 1
        j = float(np.sqrt(np.sum(out[OUTPUTS.index("wk_acc")] ** 2) / rows))
        tire = max(float(np.sqrt(np.sum(out[OUTPUTS.index(k)] ** 2) / rows)) for k in ("tire_l", "tire_r")) / static
        travel = float(np.max(np.abs(out[[OUTPUTS.index("s_l"), OUTPUTS.index("s_r")]])))
        return j, Limits(tire, travel / self.model.params.strut.stroke_limit)

    def solve(self, start: str, guess: RunResult, road: np.ndarray) -> Solution:
        """Solve from the engine run ``guess``; ``road`` (2, n + 1) the absolute heights [m]."""
        z0 = self.initial_guess(guess)
        p = road.ravel(order="F")
        t0 = time.perf_counter()
        sol = self.solver(x0=z0, p=p, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        wall = time.perf_counter() - t0
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        z = np.array(sol["x"]).ravel()
        finite = bool(np.all(np.isfinite(z)))
        j, lim = self.predict(z, road) if finite else (float("nan"), Limits(float("nan"), float("nan")))
        return Solution(start=start, status=status, success=finite and status in SOLVED,
                        iterations=int(stats.get("iter_count", -1)), wall_s=wall,
                        areas=self.areas_of(z) if finite else np.empty((0, 2)), predicted_j=j, predicted_limits=lim)


#: The compiled period maps of this process by the digest of the period's expression graph: cases
#: whose model is the same (a study's cases differing only in road or speed) share one gcc compile.
_COMPILED: dict[str, ca.Function] = {}


#: The environment variable naming the folder of compiled objects :func:`compiled_period` reuses
#: across processes ("off": none); default ``$XDG_CACHE_HOME/susp_ros/casadi_jit`` (``~/.cache/...``).
JIT_CACHE_ENV = "SUSP_ROS_JIT_CACHE"

#: The compiler CasADi's shell compiler calls when the cache is on: gcc's arguments; an object file
#: (``-c SOURCE -o OBJECT``) is looked up by the SHA-256 of the source text, the other arguments and
#: ``gcc --version``, copied from the cache when there, else compiled and stored (written to a
#: temporary name, then renamed: a concurrent or interrupted compile never leaves half a file).
_CACHING_CC = """#!{python}
import hashlib, os, subprocess, sys
args = sys.argv[1:]
src = next((a for a in args if a.endswith(".c")), None)
out = args[args.index("-o") + 1] if "-o" in args[:-1] else None
if "-c" not in args or src is None or out is None:
    os.execvp("gcc", ["gcc", *args])
h = hashlib.sha256()
h.update(repr([a for a in args if a not in (src, out)]).encode())
h.update(subprocess.run(["gcc", "--version"], capture_output=True, check=True).stdout)
with open(src, "rb") as f:
    h.update(f.read())
obj = os.path.join(os.path.dirname(os.path.abspath(__file__)), "objects", h.hexdigest() + ".o")
if not os.path.exists(obj):
    done = subprocess.run(["gcc", *args])
    if done.returncode:
        sys.exit(done.returncode)
    os.makedirs(os.path.dirname(obj), exist_ok=True)
    tmp = f"{{obj}}.{{os.getpid()}}"
    with open(out, "rb") as f, open(tmp, "wb") as g:
        g.write(f.read())
    os.replace(tmp, obj)
    sys.exit(0)
with open(obj, "rb") as f, open(out, "wb") as g:
    g.write(f.read())
os.utime(obj)  # last used now: jit_compiler prunes what is not used for JIT_CACHE_DAYS
"""
#: Objects of the cache not used for this many days are removed (by :func:`jit_compiler`).
JIT_CACHE_DAYS = 30


def jit_compiler() -> str:
    """The compiler command of :func:`compiled_period`: ``gcc``, or with the cache on (the default,
    :data:`JIT_CACHE_ENV`) the caching wrapper :data:`_CACHING_CC` written into the cache folder; a
    cache folder that cannot be written means ``gcc`` (the same objects, compiled each time). The
    cache's objects not used for :data:`JIT_CACHE_DAYS` days are removed here."""
    import os
    import sys
    from pathlib import Path

    where = os.environ.get(JIT_CACHE_ENV)
    if where is not None and where.strip().lower() in ("", "off", "0", "no"):
        return "gcc"
    home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = Path(where) if where else home / "susp_ros" / "casadi_jit"
    script = folder / "cc"
    text = _CACHING_CC.format(python=sys.executable)
    try:
        if not script.is_file() or script.read_text() != text:
            folder.mkdir(parents=True, exist_ok=True)
            tmp = folder / f"cc.{os.getpid()}"
            tmp.write_text(text)
            tmp.chmod(0o755)
            os.replace(tmp, script)
        (folder / "objects").mkdir(exist_ok=True)
        if not os.access(folder / "objects", os.W_OK):
            return "gcc"
        import time

        old = time.time() - JIT_CACHE_DAYS * 86400.0
        for obj in (folder / "objects").glob("*.o"):
            if obj.stat().st_mtime < old:
                obj.unlink(missing_ok=True)
    except OSError:
        return "gcc"
    return str(script)


def compiled_period(period: ca.Function, jit: bool) -> ca.Function:
    """``period``, compiled to C with its first and second derivatives when ``jit`` (the sources and
    libraries in a temporary folder, removed with what is left in it when the process ends; each
    object file reused from the cache of :func:`jit_compiler` when the same source was compiled
    before, in any process); a period of the same expressions as one compiled before in this
    process is that one."""
    if not jit:
        return period
    import atexit
    import hashlib
    import shutil
    import tempfile

    key = hashlib.sha256(period.serialize().encode()).hexdigest()
    if key in _COMPILED:
        return _COMPILED[key]

    directory = tempfile.mkdtemp(prefix="susp_ros_bound_jit_")
    atexit.register(shutil.rmtree, directory, ignore_errors=True)  # with its files: CasADi removes none
    # (jit_cleanup off keeps the sources, the shell compiler's cleanup off its libraries: without it each
    # library's removal at interpreter exit, after this folder is gone, warns on stderr)
    jo = {"jit": True, "compiler": "shell", "jit_cleanup": False, "jit_temp_suffix": True,
          "jit_options": {"flags": ["-O1"], "verbose": False, "directory": directory + "/", "cleanup": False,
                          "compiler": jit_compiler(), "linker": "gcc"}}
    opts = dict(jo, der_options=dict(jo, der_options=jo))
    ins = [ca.SX.sym(period.name_in(i), period.sparsity_in(i)) for i in range(period.n_in())]
    _COMPILED[key] = ca.Function("period_c", ins, period(*ins), list(period.name_in()), list(period.name_out()), opts)
    return _COMPILED[key]


def _wk(model: BoundModel, result: RunResult) -> np.ndarray:
    """The Wk-weighted body acceleration along an engine run (the model's filter, from rest)."""
    from scipy import signal

    return signal.sosfilt(model.sos, result["ddz_b"])


def _j(metrics: dict) -> float:
    return float(metrics["wk_rms_body_acceleration"])


@dataclass
class CaseBound:
    """The bound of one case (:func:`solve_case`): the replayed run of the best sequence, its
    metrics and commanded areas ((n + 1, 2) [m^2]), the ``bound`` block of the metrics JSON
    (docs/bound.md) and one line per start."""

    result: RunResult
    metrics: dict
    areas: np.ndarray
    block: dict
    lines: list[str] = field(default_factory=list)


def law_table(law_metrics: Mapping[str, dict], j_passive: float, j_bound: float, limits: Limits) -> dict:
    """Per law (name -> its run's metrics on the case): J, whether it keeps ``limits``, the gap
    closure G = (J_passive - J) / (J_passive - J_bound) (None when the bound gains nothing), its
    tire load RMS and travel ratios: the ``laws`` block of the bound."""
    gap = j_passive - j_bound
    table = {}
    for name, m in law_metrics.items():
        lim = Limits.of(m)
        table[name] = {"j": _j(m), "keeps_constraints": limits.kept_by(m),
                       "gap_closure": (j_passive - _j(m)) / gap if gap > 0 else None,
                       "tire_rms_ratio": lim.tire_rms_ratio, "travel_ratio": lim.travel_ratio}
    return table


def solve_case(params: Params, scenario: str, duration_s: float | None = None,
               starts: Sequence[str] = DEFAULT_STARTS, max_iter: int = 1500,
               on_start: Callable[[str], None] | None = None,
               sequences: Mapping[str, np.ndarray] | None = None, hold: int = 1,
               refine: bool = False) -> CaseBound:
    """The bound of one case (``python -m susp_ros.bound``'s computation, docs/bound.md).

    Every law of :data:`~susp_ros.control.CONTROLLERS` runs on the case; the problem is solved from
    each of ``starts`` (law names or ``best``); each solution is replayed through the engine and the
    best replay that keeps passive's limits (a start law's own sequence is a candidate too) is the
    bound. ``hold`` > 1: the starts solve the problem with each command held over ``hold``
    periods; ``refine``: then the best of their replays that keeps the limits starts one more
    solve with a command per period (the refinement, listed last among the starts). ``sequences``: more
    starts, commanded-area sequences ((periods + 1) x 2, in the box; label -> areas, for example
    a receding horizon's, ``bound preview``'s), each replayed through the engine to start the
    optimiser from its run, and a candidate itself. ``on_start(line)`` after each start's solve
    and replay.

    Raises
    ------
    BoundUnsolved
        IPOPT solved from no start, or no replayed solution keeps the constraints.
    InputError, UserError
        What the model or the engine refuse (for example ``valve.friction_model: reynolds``).
    """
    model = BoundModel(params)  # refuses what it has no smooth model for
    laws = {name: run(params, scenario, name, duration_s=duration_s) for name in CONTROLLERS}
    passive_run, passive_metrics = laws["passive"]
    limits = Limits.of(passive_metrics)
    j_passive = _j(passive_metrics)
    keeps = {name: limits.kept_by(m) for name, (_, m) in laws.items()}
    chosen: list[str] = []
    for s in starts:
        if s == "best":
            pool = [n for n in CONTROLLERS if n not in ("passive", "skyhook")]
            kept = [n for n in pool if keeps[n]] or pool
            s = min(kept, key=lambda n: _j(laws[n][1]))
        if s not in chosen:
            chosen.append(s)
    n_periods = len(passive_run["t"]) - 1
    start_runs = dict(laws)  # each start's engine run: a law's, or a given sequence's replay
    for label, areas in (sequences or {}).items():
        name = f"sequence {label}"
        start_runs[name] = run(params, scenario, ReplayController(params, areas=np.asarray(areas, float)),
                               duration_s=duration_s)
        keeps[name] = limits.kept_by(start_runs[name][1])
        chosen.append(name)
    t0 = time.perf_counter()
    x0 = np.array([passive_run[k][0] for k in STATE_NAMES])
    problem = BoundProblem(model, n_periods, x0, limits, passive_run, max_iter=max_iter, hold=hold)
    build_s = time.perf_counter() - t0
    road = np.vstack([passive_run["z_lr"], passive_run["z_rr"]])
    tried: list[dict] = []
    lines: list[str] = []
    candidates = []  # (J replayed, label, run, metrics, areas, the start it came from)

    def attempt(problem: BoundProblem, name: str, guess: RunResult, refines: str | None = None) -> None:
        sol = problem.solve(name, guess, road)
        entry = {"start": name, "status": sol.status, "iterations": sol.iterations, "wall_s": sol.wall_s,
                 "hold_periods": problem.hold, **({} if refines is None else {"refines": refines}),
                 "predicted_j": sol.predicted_j if sol.success else None,
                 "last_iterate_j": sol.predicted_j if np.isfinite(sol.predicted_j) else None,
                 "last_iterate_limits": ({"tire_rms_ratio": sol.predicted_limits.tire_rms_ratio,
                                          "travel_ratio": sol.predicted_limits.travel_ratio}
                                         if np.isfinite(sol.predicted_j) else None)}
        if sol.areas.size:  # every start's last sequence is a sequence: its replay says what it is worth
            rep, rep_metrics = run(params, scenario, ReplayController(params, areas=sol.areas), duration_s=duration_s)
            entry["replayed_j"] = _j(rep_metrics)
            entry["keeps_constraints"] = limits.kept_by(rep_metrics)
            entry["prediction_error"] = sol.predicted_j - _j(rep_metrics) if sol.success else None
            if entry["keeps_constraints"]:
                label = f"optimised from {name}" if sol.success else f"last iterate from {name} ({sol.status})"
                candidates.append((_j(rep_metrics), label, rep, rep_metrics, sol.areas, name))
        tried.append(entry)
        replay = ""
        if "replayed_j" in entry:
            replay = (f", J predicted {sol.predicted_j:.6g}, replayed {entry['replayed_j']:.6g} m/s^2 "
                      f"(prediction - replay {entry['prediction_error']:+.3g})" if sol.success else
                      f", last iterate replayed: J {entry['replayed_j']:.6g} m/s^2")
            replay += "" if entry["keeps_constraints"] else ", breaks the constraints when replayed"
        lines.append(f"start {name}: {sol.status}, {sol.iterations} iterations, {sol.wall_s:.1f} s" + replay)
        if on_start is not None:
            on_start(lines[-1])

    for name in chosen:
        attempt(problem, name, start_runs[name][0])
    if refine and hold > 1 and candidates:  # the best held sequence, refined with a command per period
        _, _, best_run, _, _, best_start = min(candidates, key=lambda c: c[0])
        t0 = time.perf_counter()
        fine = BoundProblem(model, n_periods, x0, limits, passive_run, max_iter=max_iter)
        build_s += time.perf_counter() - t0
        attempt(fine, f"{best_start}, refined", best_run, refines=best_start)
    if not any(e["status"] in SOLVED for e in tried):
        statuses = ", ".join(f"{e['start']}: {e['status']}" for e in tried)
        raise BoundUnsolved(f"bound {scenario}: IPOPT found no solution from any start ({statuses})", tried)
    if not candidates:
        raise BoundUnsolved(f"bound {scenario}: no start's solution keeps the constraints when replayed "
                            "(tire load RMS and strut travel within passive's)", tried)
    for name in chosen:  # a start law's own sequence is a sequence too
        if keeps[name]:
            r, m = start_runs[name]
            candidates.append((_j(m), f"the start law {name} itself" if name in laws else f"the {name} itself", r, m,
                               np.column_stack([r["cmd_area_l"], r["cmd_area_r"]]), name))
    j_bound, label, result, metrics, areas, _ = min(candidates, key=lambda c: c[0])  # (first of a tie)
    table = law_table({name: m for name, (_, m) in laws.items()}, j_passive, j_bound, limits)
    replayed = [e["replayed_j"] for e in tried if e.get("replayed_j") is not None and "refines" not in e]
    block = {
        "j_passive": j_passive,
        "j_bound": j_bound,
        "source": label,
        "limits": {"tire_rms_ratio": limits.tire_rms_ratio, "travel_ratio": limits.travel_ratio},
        "starts": tried,
        "starts_spread_j": (max(replayed) - min(replayed)) if replayed else None,
        "laws": table,
        "problem_build_s": build_s,
        "periods": n_periods,
        "hold_periods": hold,  # the starts'; a refinement (its entry's "refines") has 1
        "note": "a local optimiser: the best sequence found, not a proof of optimality",
    }
    return CaseBound(result=result, metrics=metrics, areas=areas, block=block, lines=lines)
