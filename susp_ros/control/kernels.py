"""Compiled controller math: the one implementation behind every controller class.

The Python classes (:mod:`.base`, :mod:`.fl_lqr`, :mod:`.baselines`, :mod:`.knee_hybrid`) call these
kernels for their numbers (``Controller.command`` of a built-in law is :func:`command`), and
the compiled closed loop (:mod:`susp_ros.engine.fastloop`) calls them per control period,
so every path gives the same numbers by construction.

Arguments shared by the kernels:

``x``     state in equilibrium coordinates (docs/model.md 1), shape (8,).
``c``     plant constant vector (:func:`susp_ros.model.hydraulics.pack_constants`).
``kp``    controller constant vector, slots named by :data:`KP_NAMES`,
          built by :func:`pack_controller_constants`.
``gain``  state-feedback gain, shape (2, 8), C-contiguous (zeros when unused).
``kind``  which control law, one of the ``KIND_*`` codes (its index in :data:`KIND_NAMES`).
``law``   first slot of a hybrid law's block of ``kp`` (:data:`BH`, :data:`KH`, :data:`PH`).

Every slot of a packed vector is derived from its tuple of names
(:func:`susp_ros.model.layout.slots`), never numbered by hand.

Compiled with ``error_model="numpy"``: no divisor here can be zero (the inverter
divides by s_dot |s_dot| only above the velocity threshold), and numba's default
Python error model puts a zero check and an exception path on every division.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from susp_ros.model import hydraulics as hy
from susp_ros.model.hydraulics import A_HALF, J_ROLL, M_B, G
from susp_ros.model.layout import DTHETA, DZ_B, DZ_LW, DZ_RW, N_STATE, slots
from susp_ros.model.params import HYBRID_LAWS, HYBRID_TERMS, Params, hybrid_law_values
from susp_ros.model.plant import static_forces, strut_forces, strut_kinematics, u_pair

#: The controller constants of ``kp`` ahead of the hybrid laws' blocks: orifice limits, the
#: inverter's velocity threshold, the baselines' gains; the inverter of fl_lqr, bounded_hybrid and
#: knee_hybrid (1.0 = least squares over the feasible forces, 0.0 = per strut, the paper's) and the
#: weight of the heave error in its fit (1 - it: the roll error's); the orifice's part of k at A_max
#: (soft) and A_min (hard), check valve open (s_dot > 0) or shut (the bounds of what a damper can
#: produce, without a division per period); Mixed SH-ADD's switching frequency alpha [rad/s].
BASE_NAMES = (
    "area_min", "area_max", "area_nominal", "velocity_threshold",
    "skyhook_gain", "groundhook_gain", "hybrid_alpha",
    "ls_inverter", "heave_priority",
    "k_soft_open", "k_soft_shut", "k_hard_open", "k_hard_shut",
    "shadd_alpha",
)
#: Every slot of ``kp``: :data:`BASE_NAMES`, then one block per law of :func:`knee_hybrid_forces`
#: (:data:`~susp_ros.model.params.HYBRID_LAWS`), the terms of
#: :data:`~susp_ros.model.params.HYBRID_TERMS` in order, named ``<prefix>_<term>`` like the law's keys.
KP_NAMES = (*BASE_NAMES, *(f"{prefix}_{term}" for prefix in HYBRID_LAWS.values() for term in HYBRID_TERMS))
N_KP = len(KP_NAMES)
KP = slots(KP_NAMES)
AREA_MIN, AREA_MAX, AREA_NOMINAL, VELOCITY_THRESHOLD = (
    KP["area_min"], KP["area_max"], KP["area_nominal"], KP["velocity_threshold"]
)
SKYHOOK_GAIN, GROUNDHOOK_GAIN, HYBRID_ALPHA = KP["skyhook_gain"], KP["groundhook_gain"], KP["hybrid_alpha"]
LS_INVERTER, HEAVE_PRIORITY = KP["ls_inverter"], KP["heave_priority"]
K_SOFT_OPEN, K_SOFT_SHUT = KP["k_soft_open"], KP["k_soft_shut"]
K_HARD_OPEN, K_HARD_SHUT = KP["k_hard_open"], KP["k_hard_shut"]
SHADD_ALPHA = KP["shadd_alpha"]
#: First slot of each hybrid law's block (the ``law`` argument of :func:`knee_hybrid_forces`).
BH = KP[f"{HYBRID_LAWS['bounded_hybrid']}_{next(iter(HYBRID_TERMS))}"]
KH = KP[f"{HYBRID_LAWS['knee_hybrid']}_{next(iter(HYBRID_TERMS))}"]
PH = KP[f"{HYBRID_LAWS['preview_hybrid']}_{next(iter(HYBRID_TERMS))}"]
# A term's offset in a block.
_TERM = slots(tuple(HYBRID_TERMS))
PASSIVE_SCALE, PASSIVE_KNEE = _TERM["passive_scale"], _TERM["passive_knee"]
REL_DAMPING, ROLL_REL = _TERM["relative_damping"], _TERM["roll_relative_damping"]
HEAVE_SKY, ROLL_SKY, GROUND = _TERM["heave_skyhook"], _TERM["roll_skyhook"], _TERM["groundhook"]
STIFFNESS, STROKE_KNEE = _TERM["deflection_stiffness"], _TERM["stroke_knee"]
FORCE_COMP, FORCE_REB = _TERM["force_compression"], _TERM["force_rebound"]
REFERENCE_MASS, MASS_EXPONENT = _TERM["reference_mass"], _TERM["mass_exponent"]

#: The control laws with a kernel; a law's ``KIND_*`` code is its index here.
KIND_NAMES = (
    "passive",
    "fl_lqr",
    "skyhook",
    "groundhook",
    "hybrid",
    "clipped_lqr",
    "bounded_hybrid",
    "shadd",
    "knee_hybrid",
)
KIND = slots(KIND_NAMES)
KIND_PASSIVE, KIND_FL_LQR, KIND_SKYHOOK = KIND["passive"], KIND["fl_lqr"], KIND["skyhook"]
KIND_GROUNDHOOK, KIND_HYBRID, KIND_CLIPPED_LQR = KIND["groundhook"], KIND["hybrid"], KIND["clipped_lqr"]
KIND_BOUNDED_HYBRID, KIND_SHADD, KIND_KNEE_HYBRID = KIND["bounded_hybrid"], KIND["shadd"], KIND["knee_hybrid"]


def pack_controller_constants(params: Params) -> np.ndarray:
    """Controller constant vector ``kp`` for the kernels (orifice limits, thresholds, gains), by slot name."""
    va, ctl = params.valve, params.control
    c = hy.pack_constants(params)  # (the same compiled arithmetic as damping_coefficient's)
    values = {
        "area_min": va.orifice_area_min,
        "area_max": va.orifice_area_max,
        "area_nominal": va.nominal_orifice_area,
        "velocity_threshold": ctl.velocity_threshold,
        "skyhook_gain": ctl.skyhook_gain,
        "groundhook_gain": ctl.groundhook_gain,
        "hybrid_alpha": ctl.hybrid_alpha,
        "ls_inverter": 1.0 if ctl.inverter == "least_squares" else 0.0,
        "heave_priority": ctl.heave_priority,
        "k_soft_open": hy.orifice_coefficient(va.orifice_area_max, 1.0, c),
        "k_soft_shut": hy.orifice_coefficient(va.orifice_area_max, -1.0, c),
        "k_hard_open": hy.orifice_coefficient(va.orifice_area_min, 1.0, c),
        "k_hard_shut": hy.orifice_coefficient(va.orifice_area_min, -1.0, c),
        "shadd_alpha": ctl.shadd_alpha,
    }
    for law, prefix in HYBRID_LAWS.items():
        values.update({f"{prefix}_{term}": v for term, v in hybrid_law_values(ctl, law).items()})
    return np.array([values[name] for name in KP_NAMES], dtype=float)


@njit(cache=True, error_model="numpy")
def clip_area(area: float, kp: np.ndarray) -> float:
    """``area`` clipped to [A_min, A_max] [m^2]."""
    return min(max(area, kp[AREA_MIN]), kp[AREA_MAX])


@njit(cache=True, error_model="numpy")
def valve_lead(area: float, valve: float, decay: float, kp: np.ndarray) -> tuple:
    """(A_c, the valve's area at t_k+1): the command that brings a first-order valve at ``valve`` [m^2]
    to ``area`` by the period's end, A_c = (area - e valve) / (1 - e) clipped to [A_min, A_max]
    (e = ``decay`` = exp(-T / tau), docs/model.md 3), and where the valve then is. With e = 0 (no lag,
    or no lead) the command is ``area`` and the valve is there."""
    if decay == 0.0:
        return area, area
    cmd = clip_area((area - decay * valve) / (1.0 - decay), kp)
    return cmd, cmd + (valve - cmd) * decay


@njit(cache=True, error_model="numpy")
def area_for_force(force_n: float, sd: float, c: np.ndarray, kp: np.ndarray) -> float:
    """Orifice area [m^2] whose damping force is closest to ``force_n`` [N] at rate ``sd`` [m/s] (docs/model.md 6).

    k* = Fd* / (s_dot |s_dot|) clipped to [k(A_max), k(A_min)] at this rate (a
    non-dissipative demand, k* < 0, gets the softest setting), then inverted to an
    area. Below the velocity threshold: the nominal area (no division by ~0).
    """
    if abs(sd) < kp[VELOCITY_THRESHOLD]:
        return kp[AREA_NOMINAL]
    # k decreases with the area, so clipping the area is clipping k to [k(A_max), k(A_min)]; a k*
    # at or below the pipes' (no orifice open enough, or k* < 0) inverts to +inf: A_max
    return clip_area(hy.area_for_coefficient(force_n / (sd * abs(sd)), sd, c), kp)


@njit(cache=True, error_model="numpy")
def state_feedback(x: np.ndarray, gain: np.ndarray) -> tuple:
    """-gain @ x for a (2, 8) gain, summed left to right."""
    s0 = 0.0
    s1 = 0.0
    for j in range(N_STATE):
        s0 += gain[0, j] * x[j]
        s1 += gain[1, j] * x[j]
    return -s0, -s1


@njit(cache=True, error_model="numpy")
def decoupling_demand(x: np.ndarray, nu1: float, nu2: float, c: np.ndarray) -> tuple:
    """Damping forces (Fd_l*, Fd_r*) [N] that make z_b'' = nu1, theta'' = nu2 exactly (docs/model.md 4).

    F_l* = (m_b (nu1 + g) + J nu2 / a) / 2,  F_r* = (m_b (nu1 + g) - J nu2 / a) / 2,  Fd* = F* - Fs.
    """
    heave = c[M_B] * (nu1 + c[G])
    roll = c[J_ROLL] * nu2 / c[A_HALF]
    fs_l, fs_r = static_forces(x, c)
    return 0.5 * (heave + roll) - fs_l, 0.5 * (heave - roll) - fs_r


@njit(cache=True, error_model="numpy")
def fl_lqr_force_demand(x: np.ndarray, gain: np.ndarray, c: np.ndarray) -> tuple:
    """The paper's law: nu = -K x, then :func:`decoupling_demand`."""
    nu1, nu2 = state_feedback(x, gain)
    return decoupling_demand(x, nu1, nu2, c)


@njit(cache=True, error_model="numpy")
def force_interval(sd: float, c: np.ndarray, kp: np.ndarray) -> tuple:
    """[lo, hi] of the damping forces [N] one strut's orifice can produce at rate ``sd`` [m/s]:
    k(A, s_dot) s_dot |s_dot| for A in [A_min, A_max] (the check valve open for s_dot > 0);
    the nominal area's force alone below the velocity threshold (what :func:`area_for_force` sets)."""
    v = sd * abs(sd)
    if abs(sd) < kp[VELOCITY_THRESHOLD]:
        f = hy.damping_coefficient(kp[AREA_NOMINAL], sd, c) * v
        return f, f
    pipe = hy.pipe_coefficient(sd, c)
    if sd > 0.0:  # compression: the hard setting pushes back the most
        return (pipe + kp[K_SOFT_OPEN]) * v, (pipe + kp[K_HARD_OPEN]) * v
    return (pipe + kp[K_HARD_SHUT]) * v, (pipe + kp[K_SOFT_SHUT]) * v  # rebound: v < 0


@njit(cache=True, error_model="numpy")
def force_box(x: np.ndarray, c: np.ndarray, kp: np.ndarray) -> tuple:
    """(lo_l, hi_l, lo_r, hi_r): :func:`force_interval` of both struts at state ``x``."""
    _, _, sd_l, sd_r = strut_kinematics(x, c)
    lo_l, hi_l = force_interval(sd_l, c, kp)
    lo_r, hi_r = force_interval(sd_r, c, kp)
    return lo_l, hi_l, lo_r, hi_r


@njit(cache=True, error_model="numpy")
def _in_box(t_l: float, t_r: float, lo_l: float, hi_l: float, lo_r: float, hi_r: float) -> bool:
    return lo_l <= t_l <= hi_l and lo_r <= t_r <= hi_r


@njit(cache=True, error_model="numpy")
def _ls_cost(f_l: float, f_r: float, t_l: float, t_r: float, w_h: float, w_r: float) -> float:
    e_h = (f_l + f_r) - (t_l + t_r)
    e_r = (f_l - f_r) - (t_l - t_r)
    return w_h * e_h * e_h + w_r * e_r * e_r


@njit(cache=True, error_model="numpy")
def _clip(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


@njit(cache=True, error_model="numpy")
def least_squares_forces(t_l: float, t_r: float, lo_l: float, hi_l: float, lo_r: float, hi_r: float,
                         c: np.ndarray, heave_priority: float) -> tuple:
    """The feasible damping forces (F_l, F_r) in [lo_l, hi_l] x [lo_r, hi_r] that best realize the
    demand (t_l, t_r): least squares of the body accelerations they miss by,
    p (e_heave / m_b)^2 + (1 - p) (a e_roll / J)^2, with e_heave = (F_l + F_r) - (t_l + t_r) [N] and
    e_roll = (F_l - F_r) - (t_l - t_r) [N] (a times it is the roll moment missed), p = heave_priority.

    Exact: a demand inside the box is returned as it is; otherwise the minimum of this convex
    quadratic lies on an edge of the box, and each edge is a 1-D quadratic minimized in closed form.
    """
    if _in_box(t_l, t_r, lo_l, hi_l, lo_r, hi_r):
        return t_l, t_r
    w_h = heave_priority / (c[M_B] * c[M_B])
    q = c[A_HALF] / c[J_ROLL]
    w_r = (1.0 - heave_priority) * q * q
    # On an edge with one force fixed at f, the other's optimum is t_other + (w_h - w_r)/(w_h + w_r) (t_this - f)
    rho = (w_h - w_r) / (w_h + w_r)
    best_l, best_r, best = 0.0, 0.0, math.inf
    for f_l in (lo_l, hi_l):
        f_r = _clip(t_r + rho * (t_l - f_l), lo_r, hi_r)
        cost = _ls_cost(f_l, f_r, t_l, t_r, w_h, w_r)
        if cost < best:
            best_l, best_r, best = f_l, f_r, cost
    for f_r in (lo_r, hi_r):
        f_l = _clip(t_l + rho * (t_r - f_r), lo_l, hi_l)
        cost = _ls_cost(f_l, f_r, t_l, t_r, w_h, w_r)
        if cost < best:
            best_l, best_r, best = f_l, f_r, cost
    return best_l, best_r


@njit(cache=True, error_model="numpy")
def feasible_forces(x: np.ndarray, t_l: float, t_r: float, c: np.ndarray, kp: np.ndarray) -> tuple:
    """The demand (t_l, t_r) [N] realized by least squares over what both dampers can produce at
    ``x`` (:func:`least_squares_forces` with the box of :func:`force_box`)."""
    lo_l, hi_l, lo_r, hi_r = force_box(x, c, kp)
    return least_squares_forces(t_l, t_r, lo_l, hi_l, lo_r, hi_r, c, kp[HEAVE_PRIORITY])


@njit(cache=True, error_model="numpy")
def inverter_forces(kind: int, x: np.ndarray, fd_l: float, fd_r: float, c: np.ndarray, kp: np.ndarray) -> tuple:
    """The forces the inverter asks the orifices for, from law ``kind``'s demand (fd_l, fd_r):
    for fl_lqr, bounded_hybrid and knee_hybrid with ``kp[LS_INVERTER]`` = 1, the feasible pair of
    :func:`feasible_forces`; otherwise the demand, left for the per-strut clip of
    :func:`area_for_force` (the paper's inverter, and the baselines')."""
    if kp[LS_INVERTER] != 0.0 and (kind == KIND_FL_LQR or kind == KIND_BOUNDED_HYBRID or kind == KIND_KNEE_HYBRID):
        return feasible_forces(x, fd_l, fd_r, c, kp)
    return fd_l, fd_r


@njit(cache=True, error_model="numpy")
def demand_saturated(kind: int, x: np.ndarray, c: np.ndarray, kp: np.ndarray, gain: np.ndarray) -> bool:
    """Whether law ``kind``'s raw force demand at ``x`` lies outside what the dampers can produce
    (either strut; the demand before any inverter). False for passive."""
    if kind == KIND_PASSIVE or kind == KIND_SHADD:  # a two-state law asks only for what it can get
        return False
    t_l, t_r = desired_forces(kind, x, c, kp, gain)
    lo_l, hi_l, lo_r, hi_r = force_box(x, c, kp)
    return not _in_box(t_l, t_r, lo_l, hi_l, lo_r, hi_r)


@njit(cache=True, error_model="numpy")
def saturated_fraction(kind: int, states: np.ndarray, c: np.ndarray, kp: np.ndarray, gain: np.ndarray) -> float:
    """Fraction of the rows of ``states`` (n, 8) at which :func:`demand_saturated` holds."""
    n = states.shape[0]
    if n == 0:
        return 0.0
    count = 0
    for i in range(n):
        if demand_saturated(kind, states[i], c, kp, gain):
            count += 1
    return count / n


@njit(cache=True, error_model="numpy")
def skyhook_forces(x: np.ndarray, c: np.ndarray, kp: np.ndarray) -> tuple:
    """Skyhook Fd = -c_sky (body velocity at the strut) [N], left and right."""
    a = c[A_HALF]
    c_sky = kp[SKYHOOK_GAIN]
    return -c_sky * (x[DZ_B] + a * x[DTHETA]), -c_sky * (x[DZ_B] - a * x[DTHETA])


@njit(cache=True, error_model="numpy")
def groundhook_forces(x: np.ndarray, kp: np.ndarray) -> tuple:
    """Groundhook Fd = c_gnd (wheel velocity) [N], left and right."""
    c_gnd = kp[GROUNDHOOK_GAIN]
    return c_gnd * x[DZ_LW], c_gnd * x[DZ_RW]


@njit(cache=True, error_model="numpy")
def hybrid_forces(x: np.ndarray, c: np.ndarray, kp: np.ndarray) -> tuple:
    """alpha * skyhook + (1 - alpha) * groundhook force [N], left and right."""
    alpha = kp[HYBRID_ALPHA]
    sl, sr = skyhook_forces(x, c, kp)
    gl, gr = groundhook_forces(x, kp)
    return alpha * sl + (1 - alpha) * gl, alpha * sr + (1 - alpha) * gr


@njit(cache=True, error_model="numpy")
def _above_knee(value: float, knee: float) -> float:
    """sign(value) max(0, |value| - knee): zero inside the knee, linear beyond it."""
    excess = abs(value) - knee
    if excess <= 0.0:
        return 0.0
    return excess if value > 0.0 else -excess


@njit(cache=True, error_model="numpy")
def knee_hybrid_forces(x: np.ndarray, c: np.ndarray, kp: np.ndarray, law: int) -> tuple:
    """Knee hybrid demand (Fd_l*, Fd_r*) [N] of the law whose block of ``kp`` starts at ``law``
    (:data:`KH`: knee_hybrid, :mod:`.knee_hybrid`; :data:`BH`: bounded_hybrid, :mod:`.bounded_hybrid`).

    Per strut (sigma = +1 left, -1 right; e, s_dot its compression from equilibrium and rate;
    v_b = z_b' + sigma a theta' the body velocity and v_w the wheel velocity at the strut;
    s_dot_roll = (s_dot_l - s_dot_r) / 2 the anti-symmetric strut rate; v_k the passive knee, e_k the
    stroke knee; mu = (m_b / m_ref)^p the load scale of the gains: body mass over their reference
    mass, to the power p)::

        F_lin = beta k(A_nominal, s_dot) w |w|,  w = sign(s_dot) max(0, |s_dot| - v_k)
                + mu (c_rel s_dot + sigma c_rr s_dot_roll - c_h z_b' - sigma c_r a theta' + c_g v_w
                      + k_e sign(e) max(0, |e| - e_k))
        Fd*   = clip(dFs + F_lin, -mu F_reb, mu F_comp) - dFs

    with dFs = Fs - m_b g / 2 the change of the strut's spring (and end-stop) force from
    equilibrium: the bound holds the strut's total dynamic force, which is what accelerates the
    body, within [-mu F_reb, mu F_comp]. bounded_hybrid is this law with both knees at 0 and
    mu = 1 (:data:`~susp_ros.model.params.KNEES_OFF`). The knees keep the passive-like and the
    stiffening terms silent at the small strut rates and strokes of a road's ride and let them act
    on the large ones of an impact or a deep pothole.
    """
    a = c[A_HALF]
    e_l, e_r, sd_l, sd_r = strut_kinematics(x, c)
    fs_l, fs_r = static_forces(x, c)
    f0 = 0.5 * c[M_B] * c[G]
    beta = kp[law + PASSIVE_SCALE]
    v_k = kp[law + PASSIVE_KNEE]
    c_rel = kp[law + REL_DAMPING]
    c_rr = kp[law + ROLL_REL]
    sd_roll = 0.5 * (sd_l - sd_r)
    heave = -kp[law + HEAVE_SKY] * x[DZ_B]
    roll = -kp[law + ROLL_SKY] * a * x[DTHETA]
    k_e = kp[law + STIFFNESS]
    e_k = kp[law + STROKE_KNEE]
    c_g = kp[law + GROUND]
    nominal = kp[AREA_NOMINAL]
    mu = (c[M_B] / kp[law + REFERENCE_MASS]) ** kp[law + MASS_EXPONENT]
    w_l = _above_knee(sd_l, v_k)
    w_r = _above_knee(sd_r, v_k)
    # k(A_nominal, s_dot) w |w|: the passive coefficient at the strut's own rate (check valve state)
    lin_l = c_rel * sd_l + c_rr * sd_roll + heave + roll + c_g * x[DZ_LW] + k_e * _above_knee(e_l, e_k)
    lin_l = beta * hy.damping_coefficient(nominal, sd_l, c) * w_l * abs(w_l) + mu * lin_l
    lin_r = c_rel * sd_r - c_rr * sd_roll + heave - roll + c_g * x[DZ_RW] + k_e * _above_knee(e_r, e_k)
    lin_r = beta * hy.damping_coefficient(nominal, sd_r, c) * w_r * abs(w_r) + mu * lin_r
    dfs_l = fs_l - f0
    dfs_r = fs_r - f0
    f_lo = -mu * kp[law + FORCE_REB]
    f_hi = mu * kp[law + FORCE_COMP]
    fd_l = min(max(dfs_l + lin_l, f_lo), f_hi) - dfs_l
    fd_r = min(max(dfs_r + lin_r, f_lo), f_hi) - dfs_r
    return fd_l, fd_r


@njit(cache=True, error_model="numpy")
def body_accelerations_passive(x: np.ndarray, c: np.ndarray, kp: np.ndarray) -> tuple:
    """Body accelerations at the two strut attachment points (left, right) [m/s^2] at state ``x``
    with both orifices at the nominal area: z_b'' + sigma a theta'' of docs/model.md 3 (sigma = +1
    left, -1 right), from the spring, end-stop and passive damping forces."""
    _, _, fs_l, fs_r, fd_l, fd_r = strut_forces(x, kp[AREA_NOMINAL], kp[AREA_NOMINAL], c)
    return _body_accelerations(fs_l + fd_l, fs_r + fd_r, c)


@njit(cache=True, error_model="numpy")
def _body_accelerations(f_l: float, f_r: float, c: np.ndarray) -> tuple:
    a = c[A_HALF]
    zdd = (f_l + f_r) / c[M_B] - c[G]
    thdd = a * (f_l - f_r) / c[J_ROLL]
    return zdd + a * thdd, zdd - a * thdd


@njit(cache=True, error_model="numpy")
def shadd_hard(v_body: float, acc_body: float, sd: float, alpha: float) -> bool:
    """Whether Mixed SH-ADD (Savaresi and Spelta, 2007) sets one strut hard (A_min).

    With z' = ``v_body``, z'' = ``acc_body`` the body velocity and acceleration at the strut and
    z' - z_w' = -``sd`` (s is compression): hard when
    z''^2 - alpha^2 z'^2 <= 0 and z' (z' - z_w') > 0 (skyhook), or
    z''^2 - alpha^2 z'^2 > 0 and z'' (z' - z_w') > 0 (acceleration-driven damping); soft otherwise.
    """
    rel = -sd
    if acc_body * acc_body - alpha * alpha * v_body * v_body <= 0.0:
        return v_body * rel > 0.0
    return acc_body * rel > 0.0


@njit(cache=True, error_model="numpy")
def shadd_areas(x: np.ndarray, c: np.ndarray, kp: np.ndarray) -> tuple:
    """Orifice areas (A_l, A_r) [m^2] of Mixed SH-ADD: per strut A_min when :func:`shadd_hard`,
    A_max otherwise; the body acceleration from :func:`body_accelerations_passive` (stateless)."""
    a = c[A_HALF]
    _, _, sd_l, sd_r = strut_kinematics(x, c)
    acc_l, acc_r = body_accelerations_passive(x, c, kp)
    alpha = kp[SHADD_ALPHA]
    hard_l = shadd_hard(x[DZ_B] + a * x[DTHETA], acc_l, sd_l, alpha)
    hard_r = shadd_hard(x[DZ_B] - a * x[DTHETA], acc_r, sd_r, alpha)
    return (kp[AREA_MIN] if hard_l else kp[AREA_MAX]), (kp[AREA_MIN] if hard_r else kp[AREA_MAX])


@njit(cache=True, error_model="numpy")
def desired_forces(kind: int, x: np.ndarray, c: np.ndarray, kp: np.ndarray, gain: np.ndarray) -> tuple:
    """Desired damping forces (Fd_l, Fd_r) [N] of control law ``kind``; (0, 0) for KIND_PASSIVE.

    No ``raise`` for an unknown kind (callers check it): a raising branch keeps numba from
    inlining this dispatch, which the closed loop pays on every call.
    """
    fd_l = 0.0
    fd_r = 0.0
    if kind == KIND_FL_LQR:
        fd_l, fd_r = fl_lqr_force_demand(x, gain, c)
    elif kind == KIND_SKYHOOK:
        fd_l, fd_r = skyhook_forces(x, c, kp)
    elif kind == KIND_GROUNDHOOK:
        fd_l, fd_r = groundhook_forces(x, kp)
    elif kind == KIND_HYBRID:
        fd_l, fd_r = hybrid_forces(x, c, kp)
    elif kind == KIND_CLIPPED_LQR:
        fd_l, fd_r = state_feedback(x, gain)
    elif kind == KIND_BOUNDED_HYBRID:
        fd_l, fd_r = knee_hybrid_forces(x, c, kp, BH)
    elif kind == KIND_KNEE_HYBRID:
        fd_l, fd_r = knee_hybrid_forces(x, c, kp, KH)
    elif kind == KIND_SHADD:  # the damping forces its two-state areas give
        area_l, area_r = shadd_areas(x, c, kp)
        _, _, _, _, fd_l, fd_r = strut_forces(x, area_l, area_r, c)
    return fd_l, fd_r


@njit(cache=True, error_model="numpy")
def areas_for_forces(x: np.ndarray, fd_l: float, fd_r: float, c: np.ndarray, kp: np.ndarray) -> tuple:
    """Orifice areas (A_l, A_r) [m^2] for desired damping forces at state ``x``."""
    _, _, sd_l, sd_r = strut_kinematics(x, c)
    return area_for_force(fd_l, sd_l, c, kp), area_for_force(fd_r, sd_r, c, kp)


@njit(cache=True, error_model="numpy")
def command_areas(kind: int, x: np.ndarray, c: np.ndarray, kp: np.ndarray, gain: np.ndarray) -> tuple:
    """Orifice areas (A_l, A_r) [m^2] of control law ``kind`` at a finite state ``x``."""
    if kind == KIND_PASSIVE:
        return kp[AREA_NOMINAL], kp[AREA_NOMINAL]
    if kind == KIND_SHADD:  # a two-state law: areas, no force demand to invert
        return shadd_areas(x, c, kp)
    fd_l, fd_r = desired_forces(kind, x, c, kp, gain)
    fd_l, fd_r = inverter_forces(kind, x, fd_l, fd_r, c, kp)
    return areas_for_forces(x, fd_l, fd_r, c, kp)


@njit(cache=True, error_model="numpy")
def command(kind: int, x: np.ndarray, c: np.ndarray, kp: np.ndarray, gain: np.ndarray) -> tuple:
    """Full command (A_l, A_r, u1, u2) of control law ``kind`` at a finite state ``x``.

    No guard here: :meth:`.base.Controller.command` answers a state that is not finite with the
    passive command before it calls this, and the period stepper never hands the compiled loop
    such a state (:mod:`susp_ros.engine.stepper`).
    """
    area_l, area_r = command_areas(kind, x, c, kp, gain)
    u1, u2 = u_pair(x, area_l, area_r, c)
    return area_l, area_r, u1, u2
