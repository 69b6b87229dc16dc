"""Preview MPC: a short-horizon linear model-predictive law on the road ahead, one box QP per period.

Per control period k (docs/model.md, "Preview MPC"), with the measured state x_k and the road heights
under both tires at t_k, t_k + T, ..., t_k + N T (N = round(h / T), h = ``control.mpc_horizon``),
nothing beyond:

1. The prediction model (once, at construction): the plant linearized at equilibrium with the two
   damping forces as inputs (:func:`.baselines.physical_linear_model`: springs and connection
   linearized, the damper force the input) and the road heights entering through the linear tire
   force, sampled at T with the forces held over each period and the road at the mean of its two
   samples; augmented with the discrete ISO 2631-1 Wk filter (:func:`susp_ros.model.metrics.wk_filter`)
   driven by the heave acceleration, so the cost weights the metric itself.
2. The decisions: the force pair (Fd_l, Fd_r) held over each of ``control.mpc_blocks`` blocks of
   1, 1, 2, 4, ... periods (:func:`block_lengths`; the last block takes the rest of the N periods).
3. The cost over the N predicted periods, forces in units of the static tire load F0:

       sum_j  wk_j^2 + q_t ((k_t (z_lr - z_lw) / F0)^2 + (right)^2) + q_s ((e_l / s_max)^2 + (e_r / s_max)^2)
            + r ((Fd_l / F0)^2 + (Fd_r / F0)^2)

   (wk the Wk-weighted heave acceleration [m/s^2], e the strut compressions, s_max
   ``strut.stroke_limit``; q_t = ``control.mpc_q_tire``, q_s = ``control.mpc_q_travel``,
   r = ``control.mpc_force_weight``). No terminal cost: the horizon is the law's whole view.
4. The constraints: each block's force on each strut inside the interval its orifice can produce at
   the strut's rate (:func:`kernels.force_interval`): the measured rate for the first block, for the
   later ones the rate the model predicts at the block's middle under the previous period's solution,
   clipped to +-``control.mpc_rate_cap``. With the valve lead on, the areas are those the valve can
   reach by then: after j periods of the hardest or softest command a first-order valve at A_v is at
   A_v + (A_lim - A_v) (1 - e^j) (e = exp(-T / tau); j = 1 for the first block, the block's middle
   period for the others), so the interval is the forces of the areas between those two.
5. The QP (a strictly convex quadratic in the 2 x blocks forces over a box) is solved exactly by a
   primal active-set method (:func:`box_qp`), warm-started from the previous period's solution and
   active set. The first block's forces go through the per-strut inversion into the box of the
   orifice areas (:func:`kernels.areas_for_forces`: they are inside the box, nothing is clipped), then
   preview_hybrid's valve lead (``control.ph_valve_lead`` and ``valve.time_constant``).
6. The obstacle blend (``control.mpc_obstacle_law: bounded_hybrid``): preview_hybrid's obstacle
   indicator on the same road ahead and its blend sigma (``control.ph_obstacle_length``,
   ``ph_onset_height`` ... ``ph_release_time``; the indicator's lag clamped to this law's N). While
   sigma > 0 the first block's forces become (1 - sigma) F_plan + sigma F_bump, F_bump bounded_hybrid's
   demand through knee_hybrid's inverter (preview_hybrid's forces at sigma = 1): inside each strut's
   interval as both are. The plan is the law on rough roads (the study's class D roads stay below the
   onset); a bump, which the linear plan with its small tire and travel weights rides softly into the
   stops, gets the bump design. ``none``: the plan alone.
7. The law's memory, carried between commands: the Wk filter's state (stepped with the model's heave
   acceleration at the last state and the force the last command gave there), the last solution and
   active set, the law's model of the valve, and the blend with its hold.

Without a road ahead (none given, not N + 1 finite heights per tire) the road ahead is taken as zero,
the equilibrium: the no-preview form, the same law on a flat road, with no jump in its memory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal
from numba import njit

from susp_ros.control import kernels
from susp_ros.control import preview_hybrid as ph
from susp_ros.control.base import Command, Controller, road_window
from susp_ros.control.baselines import physical_linear_model
from susp_ros.model import hydraulics as hy
from susp_ros.model.layout import DTHETA, DZ_B, DZ_LW, DZ_RW, N_STATE, THETA, Z_B, Z_LW, Z_RW, slots
from susp_ros.model.metrics import wk_filter
from susp_ros.model.params import Params
from susp_ros.model.plant import Plant, strut_kinematics, u_pair

#: The predicted outputs of the cost, in order (each already scaled by the square root of its weight).
OUTPUT_NAMES = ("wk_acc", "tire_l", "tire_r", "travel_l", "travel_r")
#: The law's scalar memory; the Wk filter state, the last solution and its active set follow it.
MEMORY_NAMES = ("has_last", "valve_l", "valve_r", "fd_l", "fd_r")
_M = slots(MEMORY_NAMES)
HAS_LAST, VALVE_L, VALVE_R, FD_L, FD_R = (_M[n] for n in MEMORY_NAMES)
#: Search space of ``python -m susp_ros.tune --controller preview_mpc``: the cost's weights and the rate
#: cap (config key, low, high), linear; the horizon and the blocks are the design's size, not searched.
TUNING_SPACE: tuple[tuple[str, float, float], ...] = (
    ("control.mpc_q_tire", 0.0, 20.0),
    ("control.mpc_q_travel", 0.0, 200.0),
    ("control.mpc_force_weight", 1.0e-4, 0.05),
    ("control.mpc_rate_cap", 0.05, 1.0),
)
#: Bound states of :func:`box_qp`'s variables.
FREE, AT_LOW, AT_HIGH, FIXED = 0, 1, 2, 3


def block_lengths(n_periods: int, blocks: int) -> tuple[int, ...]:
    """The periods each decision block holds its forces: 1, 1, 2, 4, ... summing to ``n_periods``,
    at most ``blocks`` of them (fewer when the horizon is short); the last takes what is left."""
    out: list[int] = []
    total = 0
    size = 1
    while total < n_periods and len(out) < blocks:
        length = n_periods - total if len(out) == blocks - 1 else min(size, n_periods - total)
        out.append(length)
        total += length
        if len(out) >= 2:
            size *= 2
    return tuple(out)


def wk_state_space(period_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(Af, bf, cf, df) of the Wk filter's second-order sections in series at 1 / ``period_s``:
    w+ = Af w + bf a, y = cf w + df a (the same output as ``scipy.signal.sosfilt``)."""
    A = np.zeros((0, 0))
    B = np.zeros((0, 1))
    C = np.zeros((1, 0))
    D = np.ones((1, 1))
    for sec in wk_filter(1.0 / period_s):
        a, b, c, d = scipy.signal.tf2ss(sec[:3], sec[3:])
        n0, n1 = A.shape[0], a.shape[0]
        A2 = np.zeros((n0 + n1, n0 + n1))
        A2[:n0, :n0], A2[n0:, :n0], A2[n0:, n0:] = A, b @ C, a
        A, B, C, D = A2, np.vstack([B, b @ D]), np.hstack([d @ C, c]), d @ D
    return A, B[:, 0].copy(), C[0].copy(), float(D[0, 0])


@dataclass(frozen=True)
class MpcDesign:
    """The condensed problem of one preview MPC design (module docstring), forces in units of F0.

    Attributes
    ----------
    lengths : the periods of each block.
    hessian : (2 B, 2 B) H of the cost 0.5 U' H U + g' U (U the blocks' force pairs, left then right).
    grad_state, grad_road : g = grad_state z + grad_road w, z = (x, Wk filter state), w = the road
        ahead (z_lr at t_k .. t_k + N T, then z_rr).
    rate_state, rate_force, rate_road : the strut rates (left, right per block) at each block's
        middle period, = rate_state z + rate_force U + rate_road w.
    wk_a, wk_b, wk_c : the Wk filter's w+ = wk_a w + wk_b a; acc_state, acc_force: the heave
        acceleration a = acc_state x + acc_force Fd [m/s^2, Fd in N].
    force_scale : F0 [N], the static tire load.
    """

    lengths: tuple[int, ...]
    hessian: np.ndarray
    grad_state: np.ndarray
    grad_road: np.ndarray
    rate_state: np.ndarray
    rate_force: np.ndarray
    rate_road: np.ndarray
    wk_a: np.ndarray
    wk_b: np.ndarray
    acc_state: np.ndarray
    acc_force: np.ndarray
    force_scale: float

    @property
    def periods_ahead(self) -> int:
        """N: the road is used from t_k to t_k + N T."""
        return int(sum(self.lengths))


def sampled_model(params: Params, plant: Plant) -> dict[str, np.ndarray]:
    """The sampled prediction model: z+ = Az z + Bz Fd + Ez (w_j + w_j+1) / 2 with z = (x, Wk filter
    state), and the cost's outputs Y = Cy z + Dy Fd + Gy w_j (:data:`OUTPUT_NAMES`, unweighted:
    wk [m/s^2], tire force / F0, strut compression / s_max) and the strut rates S = Cs z."""
    T = params.control_period_s
    v = params.vehicle
    A, B = physical_linear_model(plant)
    E = np.zeros((N_STATE, 2))
    E[DZ_LW, 0] = E[DZ_RW, 1] = v.tire_stiffness / v.wheel_mass
    n = N_STATE
    big = np.zeros((n + 4, n + 4))
    big[:n, :n], big[:n, n:n + 2], big[:n, n + 2:] = A, B, E
    ex = scipy.linalg.expm(big * T)
    Af, bf, cf, df = wk_state_space(T)
    nf = Af.shape[0]
    nz = n + nf
    ca, da = A[DZ_B], B[DZ_B]
    Az = np.zeros((nz, nz))
    Az[:n, :n], Az[n:, :n], Az[n:, n:] = ex[:n, :n], np.outer(bf, ca), Af
    Bz = np.zeros((nz, 2))
    Bz[:n], Bz[n:] = ex[:n, n:n + 2], np.outer(bf, da)
    Ez = np.zeros((nz, 2))
    Ez[:n] = ex[:n, n + 2:]
    a = v.half_track
    f0, smax, kt = params.static_tire_load_n, params.strut.stroke_limit, v.tire_stiffness
    Cy, Dy, Gy = np.zeros((5, nz)), np.zeros((5, 2)), np.zeros((5, 2))
    Cy[0, :n], Cy[0, n:], Dy[0] = df * ca, cf, df * da
    Cy[1, Z_LW], Gy[1, 0] = -kt / f0, kt / f0
    Cy[2, Z_RW], Gy[2, 1] = -kt / f0, kt / f0
    Cy[3, [Z_LW, Z_B, THETA]] = 1.0 / smax, -1.0 / smax, -a / smax
    Cy[4, [Z_RW, Z_B, THETA]] = 1.0 / smax, -1.0 / smax, a / smax
    Cs = np.zeros((2, nz))
    Cs[0, [DZ_LW, DZ_B, DTHETA]] = 1.0, -1.0, -a
    Cs[1, [DZ_RW, DZ_B, DTHETA]] = 1.0, -1.0, a
    return {"Az": Az, "Bz": Bz, "Ez": Ez, "Cy": Cy, "Dy": Dy, "Gy": Gy, "Cs": Cs, "Af": Af, "bf": bf,
            "ca": ca, "da": da}


def _mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b without BLAS: the same round-off whatever the BLAS library's thread count (a Dask worker
    runs single-threaded BLAS, a command-line run does not), so a design is the same in every process."""
    return np.einsum("ij,jk->ik", a, b)


def prediction(sm: dict[str, np.ndarray], lengths: tuple[int, ...]) -> dict[str, np.ndarray]:
    """The condensed predictions over N = sum(lengths) periods, linear in (z, U, w) with U the block
    forces [N] (left, right per block) and w the road ahead (z_lr at t_k .. t_k + N T, then z_rr):
    Y (N x 5 rows, period by period) = Yz z + YU U + Yw w, and the strut rates S (N x 2) likewise."""
    Az, Bz, Ez, Cy, Dy, Gy, Cs = (sm[k] for k in ("Az", "Bz", "Ez", "Cy", "Dy", "Gy", "Cs"))
    nz = Az.shape[0]
    n_ahead = int(sum(lengths))
    block = np.repeat(np.arange(len(lengths)), lengths)
    nu, nw = 2 * len(lengths), 2 * (n_ahead + 1)
    # propagate the three input groups at once: z_j = Mz_j z0 + MU_j U + Mw_j w
    Mz, MU, Mw = np.eye(nz), np.zeros((nz, nu)), np.zeros((nz, nw))
    out = {k: [] for k in ("Yz", "YU", "Yw", "Sz", "SU", "Sw")}
    for j in range(n_ahead):
        Uj = np.zeros((2, nu))
        Uj[0, 2 * block[j]], Uj[1, 2 * block[j] + 1] = 1.0, 1.0
        Wj, Wj1 = np.zeros((2, nw)), np.zeros((2, nw))
        Wj[0, j], Wj[1, n_ahead + 1 + j] = 1.0, 1.0
        Wj1[0, j + 1], Wj1[1, n_ahead + 2 + j] = 1.0, 1.0
        out["Yz"].append(_mm(Cy, Mz))
        out["YU"].append(_mm(Cy, MU) + _mm(Dy, Uj))
        out["Yw"].append(_mm(Cy, Mw) + _mm(Gy, Wj))
        out["Sz"].append(_mm(Cs, Mz))
        out["SU"].append(_mm(Cs, MU))
        out["Sw"].append(_mm(Cs, Mw))
        Mz, MU, Mw = _mm(Az, Mz), _mm(Az, MU) + _mm(Bz, Uj), _mm(Az, Mw) + 0.5 * _mm(Ez, Wj + Wj1)
    return {k: np.vstack(v) for k, v in out.items()}


def design(params: Params, plant: Plant | None = None) -> MpcDesign:
    """The preview MPC design of ``params`` (``control.mpc_*``; module docstring)."""
    plant = plant or Plant(params)
    ctl = params.control
    T = params.control_period_s
    n_ahead = max(1, int(round(ctl.mpc_horizon / T)))
    lengths = block_lengths(n_ahead, int(ctl.mpc_blocks))
    sm = sampled_model(params, plant)
    pr = prediction(sm, lengths)
    f0 = params.static_tire_load_n
    weights = np.sqrt(np.array([1.0, ctl.mpc_q_tire, ctl.mpc_q_tire, ctl.mpc_q_travel, ctl.mpc_q_travel]))
    rows = np.tile(weights, n_ahead)[:, None]
    Yz, YU, Yw = rows * pr["Yz"], rows * pr["YU"] * f0, rows * pr["Yw"]  # U in units of F0
    reg = np.repeat(np.asarray(lengths, dtype=float), 2) * ctl.mpc_force_weight
    H = _mm(YU.T, YU) + np.diag(reg)
    mid = np.cumsum(lengths) - np.asarray(lengths) + np.asarray(lengths) // 2  # each block's middle period
    srows = np.concatenate([[2 * m, 2 * m + 1] for m in mid])
    return MpcDesign(
        lengths=lengths,
        hessian=np.ascontiguousarray(0.5 * (H + H.T)),
        grad_state=np.ascontiguousarray(_mm(YU.T, Yz)),
        grad_road=np.ascontiguousarray(_mm(YU.T, Yw)),
        rate_state=np.ascontiguousarray(pr["Sz"][srows]),
        rate_force=np.ascontiguousarray(pr["SU"][srows] * f0),
        rate_road=np.ascontiguousarray(pr["Sw"][srows]),
        wk_a=np.ascontiguousarray(sm["Af"]),
        wk_b=np.ascontiguousarray(sm["bf"]),
        acc_state=np.ascontiguousarray(sm["ca"]),
        acc_force=np.ascontiguousarray(sm["da"]),
        force_scale=float(f0),
    )


@njit(cache=True, error_model="numpy")
def _solve_free(H: np.ndarray, rhs: np.ndarray, free: np.ndarray, nf: int, L: np.ndarray, y: np.ndarray) -> bool:
    """y[:nf] = H[free, free]^-1 rhs[:nf] by Cholesky in the workspace L; False if not positive definite."""
    for i in range(nf):
        for j in range(i + 1):
            s = H[free[i], free[j]]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if s <= 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    for i in range(nf):  # forward: L t = rhs
        s = rhs[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(nf - 1, -1, -1):  # back: L' y = t
        s = y[i]
        for k in range(i + 1, nf):
            s -= L[k, i] * y[k]
        y[i] = s / L[i, i]
    return True


@njit(cache=True, error_model="numpy")
def box_qp(H: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray, state: np.ndarray,
           max_iter: int) -> int:
    """Minimise 0.5 x' H x + g' x over lo <= x <= hi (H positive definite) by a primal active-set
    method, in place: ``x`` the start and then the solution, ``state`` the bound of each variable
    (FREE, AT_LOW, AT_HIGH; FIXED where lo == hi) at the start and then at the solution. Returns
    the iterations taken, or -1 when ``max_iter`` ran out (``x`` is then feasible and no worse than
    the start) or H is not positive definite on a free set."""
    n = g.shape[0]
    free = np.empty(n, dtype=np.int64)
    rhs = np.empty(n)
    y = np.empty(n)
    L = np.empty((n, n))
    for i in range(n):
        if hi[i] <= lo[i]:
            state[i] = FIXED
            x[i] = lo[i]
        elif state[i] == AT_LOW:
            x[i] = lo[i]
        elif state[i] == AT_HIGH:
            x[i] = hi[i]
        else:
            state[i] = FREE
            x[i] = min(max(x[i], lo[i]), hi[i])
    scale = 0.0
    for i in range(n):
        scale = max(scale, abs(g[i]), H[i, i] * max(abs(lo[i]), abs(hi[i])))
    tol = 1e-12 * max(scale, 1e-300)
    for it in range(max_iter):
        nf = 0
        for i in range(n):
            if state[i] == FREE:
                free[nf] = i
                nf += 1
        for a in range(nf):  # rhs = -(g + H x over the bound variables) on the free ones
            i = free[a]
            s = -g[i]
            for j in range(n):
                if state[j] != FREE:
                    s -= H[i, j] * x[j]
            rhs[a] = s
        if nf > 0 and not _solve_free(H, rhs, free, nf, L, y):
            return -1
        step = 1.0
        block = -1
        side = FREE
        for a in range(nf):  # the longest step toward y that stays in the box
            i = free[a]
            d = y[a] - x[i]
            if d < 0.0 and y[a] < lo[i]:
                t = (lo[i] - x[i]) / d
                if t < step:
                    step, block, side = t, i, AT_LOW
            elif d > 0.0 and y[a] > hi[i]:
                t = (hi[i] - x[i]) / d
                if t < step:
                    step, block, side = t, i, AT_HIGH
        for a in range(nf):
            i = free[a]
            x[i] += step * (y[a] - x[i])
        if block >= 0:  # a bound met on the way: it joins the active set
            state[block] = side
            x[block] = lo[block] if side == AT_LOW else hi[block]
            continue
        worst = tol  # optimal on the free set: release the bound whose multiplier is most wrong
        leave = -1
        for i in range(n):
            if state[i] == AT_LOW or state[i] == AT_HIGH:
                grad = g[i]
                for j in range(n):
                    grad += H[i, j] * x[j]
                wrong = -grad if state[i] == AT_LOW else grad
                if wrong > worst:
                    worst, leave = wrong, i
        if leave < 0:
            return it + 1
        state[leave] = FREE
    return -1


@njit(cache=True, error_model="numpy")
def mpc_command(x: np.ndarray, zl: np.ndarray, zr: np.ndarray, c: np.ndarray, kp: np.ndarray, H: np.ndarray,
                gz: np.ndarray, gw: np.ndarray, sz: np.ndarray, su: np.ndarray, sw: np.ndarray, wk_a: np.ndarray,
                wk_b: np.ndarray, acc_x: np.ndarray, acc_f: np.ndarray, sched: np.ndarray,
                memory: np.ndarray, wk: np.ndarray, U: np.ndarray, state: np.ndarray, obstacle: np.ndarray,
                blend: np.ndarray, reach: np.ndarray) -> tuple:
    """(A_l, A_r, u1, u2, iterations, sigma) of preview_mpc at a finite state ``x`` with the road ahead
    (zl, zr) (empty arrays: none; the road is then zero): the Wk filter step, the box of each block,
    the QP, the obstacle blend, the first block's areas and the valve lead; the memory (``memory``, the
    Wk filter state ``wk``, the solution ``U`` and its ``state``, ``blend``: preview_hybrid's blend and
    hold) updated in place. ``sched`` = (F0, rate cap, valve decay per period, QP iteration limit,
    1 if the obstacle blend is on); ``obstacle``: preview_hybrid's schedule
    (:func:`.preview_hybrid.pack_schedule`, its lag this law's); ``reach``: per block the share
    1 - e^j of the way to either bound of the box the valve can go by the block (1: the whole box)."""
    f0, cap, decay, max_iter = sched[0], sched[1], sched[2], int(sched[3])
    nz_x = x.shape[0]
    nf = wk.shape[0]
    z = np.empty(nz_x + nf)
    z[:nz_x] = x
    if memory[HAS_LAST] > 0.0:  # the Wk filter's step over the last period, on the model's acceleration
        acc = acc_f[0] * memory[FD_L] + acc_f[1] * memory[FD_R]
        for j in range(nz_x):
            acc += acc_x[j] * memory[len(MEMORY_NAMES) + j]
        for i in range(nf):
            s = wk_b[i] * acc
            for j in range(nf):
                s += wk_a[i, j] * wk[j]
            z[nz_x + i] = s
        wk[:] = z[nz_x:]
    else:
        z[nz_x:] = wk
    nu = U.shape[0]
    n_road = zl.shape[0]
    g = np.empty(nu)
    rate = np.empty(nu)
    for i in range(nu):  # g = gz z + gw w, rate = sz z + su U + sw w (w = (zl, zr); none: zero)
        sg = 0.0
        sr = 0.0
        for j in range(nz_x + nf):
            sg += gz[i, j] * z[j]
            sr += sz[i, j] * z[j]
        for j in range(nu):
            sr += su[i, j] * U[j]
        for j in range(n_road):
            sg += gw[i, j] * zl[j] + gw[i, n_road + j] * zr[j]
            sr += sw[i, j] * zl[j] + sw[i, n_road + j] * zr[j]
        g[i] = sg
        rate[i] = sr
    _, _, sd_l, sd_r = strut_kinematics(x, c)
    lo = np.empty(nu)
    hi = np.empty(nu)
    for b in range(nu // 2):
        for side in range(2):
            if b == 0:
                sd = sd_l if side == 0 else sd_r
            else:
                sd = min(max(rate[2 * b + side], -cap), cap)
            f_lo, f_hi = kernels.force_interval(sd, c, kp)
            if reach[b] < 1.0 and abs(sd) >= kp[kernels.VELOCITY_THRESHOLD]:  # the areas the valve reaches
                av = memory[VALVE_L] if side == 0 else memory[VALVE_R]
                v = sd * abs(sd)
                f_1 = hy.damping_coefficient(av + (kp[kernels.AREA_MIN] - av) * reach[b], sd, c) * v
                f_2 = hy.damping_coefficient(av + (kp[kernels.AREA_MAX] - av) * reach[b], sd, c) * v
                f_lo, f_hi = max(f_lo, min(f_1, f_2)), min(f_hi, max(f_1, f_2))
                if f_lo > f_hi:  # (round-off at a valve on a bound)
                    f_lo = f_hi = 0.5 * (f_lo + f_hi)
            lo[2 * b + side] = f_lo / f0
            hi[2 * b + side] = f_hi / f0
    iterations = box_qp(H, g, lo, hi, U, state, max_iter)
    f_l, f_r = U[0] * f0, U[1] * f0
    sigma = 0.0
    if sched[4] > 0.0:
        indicator = math.nan
        if n_road > 0:
            indicator = ph.obstacle_indicator(zl, zr, int(obstacle[ph.LAG]))
        sigma = ph.blend_step(indicator, obstacle, blend)
    if sigma > 0.0:
        b_l, b_r = kernels.knee_hybrid_forces(x, c, kp, kernels.BH)
        b_l, b_r = kernels.inverter_forces(kernels.KIND_KNEE_HYBRID, x, b_l, b_r, c, kp)
        f_l = (1.0 - sigma) * f_l + sigma * b_l
        f_r = (1.0 - sigma) * f_r + sigma * b_r
    a_l, a_r = kernels.areas_for_forces(x, f_l, f_r, c, kp)
    # the valve lead (preview_hybrid's): the command that brings the valve to (a_l, a_r); the force of
    # this period is the one of the area the valve has at t_k (the law's area itself without a lag)
    applied_l, applied_r = (memory[VALVE_L], memory[VALVE_R]) if decay > 0.0 else (a_l, a_r)
    a_l, memory[VALVE_L] = kernels.valve_lead(a_l, memory[VALVE_L], decay, kp)
    a_r, memory[VALVE_R] = kernels.valve_lead(a_r, memory[VALVE_R], decay, kp)
    memory[FD_L] = hy.damping_force(applied_l, sd_l, c)
    memory[FD_R] = hy.damping_force(applied_r, sd_r, c)
    memory[len(MEMORY_NAMES):len(MEMORY_NAMES) + nz_x] = x
    memory[HAS_LAST] = 1.0
    u1, u2 = u_pair(x, a_l, a_r, c)
    return a_l, a_r, u1, u2, iterations, sigma


_NO_ROAD = np.zeros(0)


def valve_reach(lengths: tuple[int, ...], decay: float) -> np.ndarray:
    """Per block, 1 - e^j: how far toward either bound of the box a first-order valve of decay e per
    period gets in j periods (j = 1 for the first block, the block's middle period for the others);
    all 1 without the valve lead (e = 0: the whole box at once)."""
    n = np.asarray(lengths)
    j = np.maximum(np.cumsum(n) - n + n // 2, 1).astype(float)
    return np.ascontiguousarray(1.0 - decay**j)


def obstacle_schedule(params: Params, periods_ahead: int) -> np.ndarray:
    """preview_hybrid's schedule constants (:func:`.preview_hybrid.pack_schedule`) for this law: the
    indicator's lag m = round(d / (v T)) clamped to 1..N of this law's horizon."""
    out = ph.pack_schedule(params)
    out[ph.LAG] = float(ph.lag_periods(params, periods_ahead))
    return out


class PreviewMpcController(Controller):
    """Short-horizon linear MPC on the road ahead up to ``control.mpc_horizon``: a box QP on the
    damping forces per period (module docstring), then the per-strut inversion and the valve lead.

    :attr:`road_ahead_periods` (N) tells a closed loop how much road to hand to :meth:`command`: the
    heights under both tires at t_k, t_k + T, ..., t_k + N T. The law carries memory from one command
    to the next (the Wk filter's state, the last solution, the valve model), so one instance serves
    one run in order; :meth:`reset` starts another.
    """

    name = "preview_mpc"
    tuning_space = TUNING_SPACE
    carried = ("memory", "wk", "solution", "active", "blend")

    #: Active-set iterations allowed per period (each adds or frees one bound; 2 per variable is ample).
    MAX_ITER_PER_VARIABLE = 4

    def __init__(self, params: Params, plant: Plant | None = None) -> None:
        super().__init__(params, plant)
        self.horizon_s = float(params.control.mpc_horizon)
        self.design = design(params, self.plant)
        d = self.design
        tau = params.valve.time_constant
        lead = tau > 0.0 and params.control.ph_valve_lead == "first_order"
        n_u = 2 * len(d.lengths)
        self.schedule = np.array([d.force_scale, params.control.mpc_rate_cap,
                                  math.exp(-params.control_period_s / tau) if lead else 0.0,
                                  float(self.MAX_ITER_PER_VARIABLE * n_u),
                                  1.0 if params.control.mpc_obstacle_law == "bounded_hybrid" else 0.0])
        self.obstacle = obstacle_schedule(params, d.periods_ahead)
        self.reach = valve_reach(d.lengths, self.schedule[2])
        self.blend = np.zeros(2)  # preview_hybrid's (blend, hold periods left)
        self.memory = np.zeros(len(MEMORY_NAMES) + N_STATE)
        self.wk = np.zeros(d.wk_a.shape[0])
        self.solution = np.zeros(n_u)
        self.active = np.zeros(n_u, dtype=np.int64)
        self.unfinished = 0  # periods whose QP ran out of iterations (its feasible iterate was used)
        self.reset()

    @property
    def road_ahead_periods(self) -> int:
        """N: the command at t_k takes the road at t_k, ..., t_k + N T."""
        return self.design.periods_ahead

    @property
    def sigma(self) -> float:
        """The obstacle blend of the last command (0 before the first, and with the blend off)."""
        return float(self.blend[0])

    def reset(self) -> None:
        """Forget the memory: the next command starts a run (Wk filter at rest, no previous solution,
        the valve at nominal)."""
        self.memory[:] = 0.0
        self.memory[VALVE_L] = self.memory[VALVE_R] = self.area_nominal
        self.wk[:] = 0.0
        self.solution[:] = 0.0
        self.active[:] = FREE
        self.blend[:] = 0.0

    def command(self, x: np.ndarray, road_ahead: tuple[np.ndarray, np.ndarray] | None = None) -> Command:
        """Command for state ``x`` and the road ahead: ``road_ahead`` = (z_lr, z_rr) [m], each
        :attr:`road_ahead_periods` + 1 heights at t_k, ..., t_k + N T. Without it (or with a road that is
        not N + 1 finite heights per tire) the road ahead is zero (module docstring). A state that is not
        finite gets the passive command, as for every law: the Wk filter is not stepped on it, the model
        of the valve follows the nominal command."""
        x = np.asarray(x, dtype=float)
        if x.shape != (N_STATE,) or not np.all(np.isfinite(x)):
            self.nonfinite_states += 1
            e = self.schedule[2]
            for i in (VALVE_L, VALVE_R):
                self.memory[i] = self.area_nominal + (self.memory[i] - self.area_nominal) * e
            self.memory[HAS_LAST] = 0.0
            return self.passive_command()
        x = np.ascontiguousarray(x)
        road = road_window(road_ahead, self.road_ahead_periods, finite=True)
        zl, zr = (_NO_ROAD, _NO_ROAD) if road is None else road
        d = self.design
        a_l, a_r, u1, u2, iterations, _ = mpc_command(
            x, zl, zr, self.c, self.kp, d.hessian, d.grad_state, d.grad_road, d.rate_state,
            d.rate_force, d.rate_road, d.wk_a, d.wk_b, d.acc_state, d.acc_force, self.schedule, self.memory,
            self.wk, self.solution, self.active, self.obstacle, self.blend, self.reach)
        if iterations < 0:
            self.unfinished += 1
        return Command((a_l, a_r), (u1, u2))
