"""Preview LQR: the paper's exactly linearized design with the road ahead as a known disturbance.

Per control period k (docs/model.md, "Preview LQR"):

1. nu = -K_x x_k - sum_{j=0..N} (K_l,j z_lr(t_k + jT) + K_r,j z_rr(t_k + jT)): the measured state and
   the road heights under both tires from t_k to t_k + h (N = round(h / T) periods ahead, T the
   control period, h = ``control.preview_horizon``); no road past t_k + h enters the command.
2. The decoupling and the saturation-aware inverter of :mod:`.fl_lqr` (the kernels of
   :mod:`.kernels`, ``control.inverter``) into the box of the orifice areas.

The design (once, at construction): the linear model of :mod:`.lqr` with the road as an input
(the tire force K_t (z_r - z_w) on each wheel), sampled at T with the road held at the mean of its
two samples over each period (the plant interpolates it linearly in between), and the stage cost
T (Y' q Y + nu' r nu) with ``control.preview_q`` and ``control.preview_r`` (Y of :data:`.lqr.OUTPUT_NAMES`,
whose wheel accelerations include the road's tire force). The road buffer (w_k, ..., w_k+N),
w = (z_lr, z_rr), is shifted by one sample each period, the sample entering at the far end
unknown (zero). For that augmented system the Riccati solution's state block is the plant's own
DARE solution P (the buffer is exogenous and nilpotent), so K_x is the discrete LQR gain of the
plant alone, and the buffer block of the solution follows from P by a finite recursion of N + 1
steps: no DARE of the augmented size (which :func:`augmented_system` states, for a check against
``control.dlqr``). With h = 0 (or no road given) the law is nu = -K_x x, :mod:`.fl_lqr` with the
discrete gain: its no-preview form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numba import njit

from susp_ros.control import kernels
from susp_ros.control.base import Command, Controller, road_window
from susp_ros.control.lqr import _MIRROR_U, _MIRROR_X, OUTPUT_NAMES, WeightError, cost_matrices, linear_model
from susp_ros.model.layout import DZ_LW, DZ_RW, N_STATE
from susp_ros.model.params import Params
from susp_ros.model.plant import Plant, u_pair

#: The road inputs w of the design, in order: the road heights under the left and right tire [m].
ROAD_NAMES = ("z_lr", "z_rr")


@dataclass(frozen=True)
class PreviewDesign:
    """The gains of one preview LQR design.

    Attributes
    ----------
    gain : (2, 8) state gain K_x, C-contiguous.
    road_left, road_right : (2, N + 1) gains on the left / right road heights at t_k, ..., t_k + N T.
    period_s : the control period T [s] the design is sampled at.
    """

    gain: np.ndarray
    road_left: np.ndarray
    road_right: np.ndarray
    period_s: float

    @property
    def periods_ahead(self) -> int:
        """N: the road is used from t_k to t_k + N T."""
        return self.road_left.shape[1] - 1


def road_input(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(E, F): the road heights' entry into the linear model of :func:`.lqr.linear_model`,
    x' = A x + B nu + E w and Y = C x + D nu + F w, w = (z_lr, z_rr) (the linear tire force)."""
    v = params.vehicle
    kt_mw = v.tire_stiffness / v.wheel_mass
    E = np.zeros((N_STATE, len(ROAD_NAMES)))
    E[DZ_LW, 0] = E[DZ_RW, 1] = kt_mw
    F = np.zeros((len(OUTPUT_NAMES), len(ROAD_NAMES)))
    F[OUTPUT_NAMES.index("ddz_lw"), 0] = F[OUTPUT_NAMES.index("ddz_rw"), 1] = kt_mw
    return E, F


def sampled_model(params: Params, q, r, epsilon: float, period_s: float) -> dict[str, np.ndarray]:
    """The sampled design model: Phi, Gam (nu held over a period), Ew (road at the period's mean of
    its two samples: x+ = Phi x + Gam nu + Ew (w_k + w_k+1) / 2), and the stage cost
    T [x; w_k; nu]' [C F D]' q [C F D] [x; w_k; nu] + T eps |x|^2 + T nu' r nu, as Qx, Qxw, Qww,
    Nx (x-nu), Nw (w-nu), R."""
    A, B, Q, R, N = cost_matrices(params, q, r, epsilon)  # checks the weights
    _, _, C, D = linear_model(params)
    E, F = road_input(params)
    qm = np.diag(np.asarray(q, dtype=float))
    n, m, p = N_STATE, B.shape[1], E.shape[1]
    big = np.zeros((n + m + p, n + m + p))
    big[:n, :n], big[:n, n:n + m], big[:n, n + m:] = A, B, E
    ex = scipy.linalg.expm(big * period_s)
    T = period_s
    return {
        "Phi": ex[:n, :n], "Gam": ex[:n, n:n + m], "Ew": ex[:n, n + m:],
        "Qx": T * Q, "Qxw": T * (C.T @ qm @ F), "Qww": T * (F.T @ qm @ F),
        "Nx": T * N, "Nw": T * (F.T @ qm @ D), "R": T * R,
    }


def design(params: Params, q, r, epsilon: float, horizon_s: float, period_s: float) -> PreviewDesign:
    """The preview LQR gains (module docstring) for road ahead ``horizon_s`` [s] sampled at ``period_s``.

    Raises
    ------
    WeightError
        Weights rejected by :func:`.lqr.check_weights`, or no stabilizing discrete gain.
    """
    sm = sampled_model(params, q, r, epsilon, period_s)
    Phi, Gam, Ew, R = sm["Phi"], sm["Gam"], sm["Ew"], sm["R"]
    try:
        P = scipy.linalg.solve_discrete_are(Phi, Gam, sm["Qx"], R, s=sm["Nx"])
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise WeightError(f"weights q={list(q)}, r={list(r)}: discrete Riccati equation not solvable ({exc})") from None
    Rb = R + Gam.T @ P @ Gam
    Kx = np.linalg.solve(Rb, Gam.T @ P @ Phi + sm["Nx"].T)
    Acl = Phi - Gam @ Kx
    if not np.all(np.isfinite(Kx)) or np.max(np.abs(np.linalg.eigvals(Acl))) >= 1.0:
        raise WeightError(f"weights q={list(q)}, r={list(r)}: preview LQR gives no stabilizing gain")
    symmetric = float(q[3]) == float(q[4])  # equal wheel weights: a left-right symmetric design
    if symmetric:  # (see lqr._mirror_symmetric): remove the solver's round-off asymmetry
        Kx = 0.5 * (Kx + _MIRROR_U @ Kx @ _MIRROR_X)
        Acl = Phi - Gam @ Kx
    n_ahead = int(round(horizon_s / period_s))
    nb = n_ahead + 1
    p = Ew.shape[1]
    # Buffer blocks j = 0..N (w_k+j): G_j its entry into x+, M_j the constant part of P_xp's recursion
    # P_xp = M + Acl' P_xp S (S the shift), and the cross cost Nw of w_k with nu.
    G = np.zeros((nb, N_STATE, p))
    if n_ahead >= 1:
        G[0] = G[1] = 0.5 * Ew
    else:  # h = 0: no road in the law at all (its no-preview form)
        return PreviewDesign(np.ascontiguousarray(Kx), np.zeros((2, 1)), np.zeros((2, 1)), period_s)
    Kp = np.zeros((nb, Kx.shape[0], p))
    P_prev = None
    for j in range(nb):
        M = Acl.T @ P @ G[j]
        if j == 0:
            M = M + sm["Qxw"] - Kx.T @ sm["Nw"].T
        Pj = M if P_prev is None else M + Acl.T @ P_prev
        shifted = np.zeros((N_STATE, p)) if P_prev is None else P_prev
        rhs = Gam.T @ P @ G[j] + Gam.T @ shifted + (sm["Nw"].T if j == 0 else 0.0)
        Kp[j] = np.linalg.solve(Rb, rhs)
        P_prev = Pj
    left, right = Kp[:, :, 0], Kp[:, :, 1]
    if symmetric:  # the left road's gain is the right one's with nu2 reversed
        left = 0.5 * (left + right @ _MIRROR_U.T)
        right = left @ _MIRROR_U.T
    return PreviewDesign(np.ascontiguousarray(Kx), np.ascontiguousarray(left.T), np.ascontiguousarray(right.T),
                         period_s)


def augmented_system(params: Params, q, r, epsilon: float, horizon_s: float, period_s: float):
    """(A_a, B_a, Q_a, R, N_a) of the preview problem written out: state [x; w_k; ...; w_k+N]
    (w in :data:`ROAD_NAMES` order per sample), for ``control.dlqr(A_a, B_a, Q_a, R, N_a)``; its gain's
    columns are (K_x, K_w0, ..., K_wN) before :func:`design`'s mirror symmetrization."""
    sm = sampled_model(params, q, r, epsilon, period_s)
    n_ahead = int(round(horizon_s / period_s))
    p = sm["Ew"].shape[1]
    na = N_STATE + p * (n_ahead + 1)
    Aa = np.zeros((na, na))
    Aa[:N_STATE, :N_STATE] = sm["Phi"]
    Aa[:N_STATE, N_STATE:N_STATE + p] = 0.5 * sm["Ew"]
    Aa[:N_STATE, N_STATE + p:N_STATE + 2 * p] = 0.5 * sm["Ew"]
    for j in range(n_ahead):
        Aa[N_STATE + j * p:N_STATE + (j + 1) * p, N_STATE + (j + 1) * p:N_STATE + (j + 2) * p] = np.eye(p)
    Ba = np.zeros((na, sm["Gam"].shape[1]))
    Ba[:N_STATE] = sm["Gam"]
    Qa = np.zeros((na, na))
    Qa[:N_STATE, :N_STATE] = sm["Qx"]
    Qa[:N_STATE, N_STATE:N_STATE + p] = sm["Qxw"]
    Qa[N_STATE:N_STATE + p, :N_STATE] = sm["Qxw"].T
    Qa[N_STATE:N_STATE + p, N_STATE:N_STATE + p] = sm["Qww"]
    Na = np.zeros((na, Ba.shape[1]))
    Na[:N_STATE] = sm["Nx"]
    Na[N_STATE:N_STATE + p] = sm["Nw"]
    return Aa, Ba, Qa, sm["R"], Na


@njit(cache=True, error_model="numpy")
def preview_inputs(x: np.ndarray, gain: np.ndarray, road_left: np.ndarray, road_right: np.ndarray,
                   zl: np.ndarray, zr: np.ndarray) -> tuple:
    """nu = -K_x x - sum_j (K_l,j z_lr,j + K_r,j z_rr,j) [m/s^2, rad/s^2], and whether the road was used:
    a road ahead that is not finite throughout is not (the no-preview form, nu = -K_x x)."""
    nu1, nu2 = kernels.state_feedback(x, gain)
    n = zl.shape[0]
    for j in range(n):
        if not (math.isfinite(zl[j]) and math.isfinite(zr[j])):
            return nu1, nu2, False
    s0 = 0.0
    s1 = 0.0
    for j in range(n):
        s0 += road_left[0, j] * zl[j] + road_right[0, j] * zr[j]
        s1 += road_left[1, j] * zl[j] + road_right[1, j] * zr[j]
    return nu1 - s0, nu2 - s1, True


@njit(cache=True, error_model="numpy")
def preview_command(x: np.ndarray, c: np.ndarray, kp: np.ndarray, gain: np.ndarray, road_left: np.ndarray,
                    road_right: np.ndarray, zl: np.ndarray, zr: np.ndarray) -> tuple:
    """(A_l, A_r, u1, u2) of preview_lqr at a finite state ``x`` with the road ahead (zl, zr):
    :func:`preview_inputs`, then fl_lqr's decoupling and inverter (:mod:`.kernels`)."""
    nu1, nu2, _ = preview_inputs(x, gain, road_left, road_right, zl, zr)
    fd_l, fd_r = kernels.decoupling_demand(x, nu1, nu2, c)
    fd_l, fd_r = kernels.inverter_forces(kernels.KIND_FL_LQR, x, fd_l, fd_r, c, kp)
    a_l, a_r = kernels.areas_for_forces(x, fd_l, fd_r, c, kp)
    u1, u2 = u_pair(x, a_l, a_r, c)
    return a_l, a_r, u1, u2


class PreviewLqrController(Controller):
    """Preview LQR on the exactly linearized model: the measured state and the road ahead up to
    ``control.preview_horizon``, then :mod:`.fl_lqr`'s decoupling and inverter.

    :attr:`road_ahead_periods` (N) tells a closed loop how much road to hand to :meth:`command`:
    the heights under both tires at t_k, t_k + T, ..., t_k + N T.
    """

    name = "preview_lqr"

    def __init__(self, params: Params, plant: Plant | None = None, horizon_s: float | None = None) -> None:
        super().__init__(params, plant)
        ctl = params.control
        self.horizon_s = float(ctl.preview_horizon if horizon_s is None else horizon_s)
        self.design = design(params, ctl.preview_q, ctl.preview_r, ctl.epsilon, self.horizon_s,
                             params.control_period_s)
        # the no-preview form's gain, used by the kernels (``gain`` as fl_lqr's)
        self.gain = self.design.gain

    @property
    def road_ahead_periods(self) -> int:
        """N: the command at t_k takes the road at t_k, ..., t_k + N T (0: no road)."""
        return self.design.periods_ahead

    def virtual_inputs(self, x: np.ndarray, road_ahead=None) -> tuple[float, float]:
        """nu [m/s^2, rad/s^2] at state ``x`` with the road ahead (:meth:`command`); -K_x x without it."""
        x = np.ascontiguousarray(x, dtype=float)
        road = road_window(road_ahead, self.road_ahead_periods)
        if road is None:
            return kernels.state_feedback(x, self.gain)
        d = self.design
        nu1, nu2, _ = preview_inputs(x, self.gain, d.road_left, d.road_right, road[0], road[1])
        return nu1, nu2

    def command(self, x: np.ndarray, road_ahead: tuple[np.ndarray, np.ndarray] | None = None) -> Command:
        """Command for state ``x`` and the road ahead: ``road_ahead`` = (z_lr, z_rr) [m], each
        :attr:`road_ahead_periods` + 1 heights at t_k, ..., t_k + N T. Without it (or with a road that
        is not N + 1 finite heights per tire) the no-preview form, nu = -K_x x. A state that is not
        finite gets the passive command, as for every law."""
        x = np.asarray(x, dtype=float)
        if x.shape != (N_STATE,) or not np.all(np.isfinite(x)):
            self.nonfinite_states += 1
            return self.passive_command()
        x = np.ascontiguousarray(x)
        road = road_window(road_ahead, self.road_ahead_periods)
        if road is None:
            a_l, a_r, u1, u2 = kernels.command(kernels.KIND_FL_LQR, x, self.c, self.kp, self.gain)
        else:
            d = self.design
            a_l, a_r, u1, u2 = preview_command(x, self.c, self.kp, self.gain, d.road_left, d.road_right, *road)
        return Command((a_l, a_r), (u1, u2))
