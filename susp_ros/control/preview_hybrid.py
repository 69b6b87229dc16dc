"""Preview hybrid: the knee hybrid kernel scheduled by the road ahead, from a road design to the bump design.

Per control period k (docs/model.md, "Preview hybrid"), with the road heights z_lr, z_rr under both
tires at t_k, t_k + T, ..., t_k + N T (N = round(h / T), h = ``control.ph_horizon``), nothing beyond:

1. The obstacle indicator: the largest height change over the distance d (``control.ph_obstacle_length``)
   anywhere in that window, either tire::

       I_k = max over j = m..N, tire of |z(t_k + j T) - z(t_k + (j - m) T)|,   m = round(d / (v T)), 1 <= m <= N

   (v = ``road.speed``, the vehicle's own speed): a sine bump of height 4 cm and length 0.4 m gives
   4 cm over d = 0.2 m; an ISO 8608 road, whose height over a distance d changes with a standard
   deviation growing as sqrt(d), gives about 6 mm on class D at d = 0.2 m.
2. The blend sigma_k in [0, 1]: its target is ramp(I_k) = clip((I_k - I_on) / (I_full - I_on), 0, 1)
   (``control.ph_onset_height``, ``control.ph_full_height``). sigma rises toward a higher target by at
   most T / t_attack per period; once the target is below sigma it is held for t_hold, then falls
   toward the target by at most T / t_release per period (``control.ph_attack_time``,
   ``ph_hold_time``, ``ph_release_time``). The blend is the law's only memory: (sigma, hold periods
   left), carried from one command to the next (:meth:`PreviewHybridController.reset` starts a run).
3. The demand Fd* = (1 - sigma) F_road(x) + sigma F_bump(x): :func:`kernels.knee_hybrid_forces` on the
   law's own road design (``control.phr_*``, the terms of ``HYBRID_TERMS``, block :data:`kernels.PH`) and
   on bounded_hybrid's values (block :data:`kernels.BH`); then knee_hybrid's inverter
   (``control.inverter``) into the box of the orifice areas: the law's areas A*.
4. The valve lead (``control.ph_valve_lead: first_order`` and ``valve.time_constant`` tau > 0): the valve
   follows the command as A_k+1 = A_c + (A_k - A_c) e, e = exp(-T / tau) (docs/model.md 3), so the
   command that brings it to A* by the period's end is A_c = (A* - e A_k) / (1 - e), clipped to
   [A_min, A_max]. A_k is the law's own model of the valve, run on its own commands from the nominal
   area (where the plant's valve starts): a second part of the memory. With tau = 0 or ``none``,
   A_c = A*.

Without a road ahead (none given, not N + 1 finite heights per tire, or h = 0) the target is 0: the
blend runs out its hold and release and the law is its no-preview form, the knee hybrid law on the
road design (sigma = 0), with no jump in the command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from susp_ros.control import kernels
from susp_ros.control.base import Command, Controller, road_window
from susp_ros.model.layout import N_STATE, slots
from susp_ros.model.params import Params
from susp_ros.model.plant import Plant, u_pair

#: The schedule's constants (:func:`pack_schedule`), in this order.
SCHEDULE_NAMES = ("onset_m", "full_m", "attack_step", "hold_periods", "release_step", "lag_periods", "valve_decay")
_S = slots(SCHEDULE_NAMES)
ONSET, FULL, ATTACK_STEP, HOLD_PERIODS, RELEASE_STEP, LAG = (
    _S["onset_m"], _S["full_m"], _S["attack_step"], _S["hold_periods"], _S["release_step"], _S["lag_periods"]
)
VALVE_DECAY = _S["valve_decay"]
#: The law's memory, carried between commands: the blend, the hold periods left, and the areas the
#: law's model of the valve has at t_k.
MEMORY_NAMES = ("blend", "hold_left", "valve_l", "valve_r")
_M = slots(MEMORY_NAMES)
BLEND, HOLD_LEFT, VALVE_L, VALVE_R = _M["blend"], _M["hold_left"], _M["valve_l"], _M["valve_r"]

#: Search space of ``python -m susp_ros.tune --controller preview_hybrid``: the road design's terms, in
#: knee_hybrid's box (config key, low, high), linear. The schedule is not searched: on the design's
#: roads the blend stays 0 and on its bumps it is 1, so the robust objective does not see it.
TUNING_SPACE: tuple[tuple[str, float, float], ...] = (
    ("control.phr_passive_scale", 0.0, 8.0),
    ("control.phr_passive_knee", 0.0, 0.8),
    ("control.phr_relative_damping", -3.0e5, 2.0e5),
    ("control.phr_roll_relative_damping", -1.0e5, 3.0e5),
    ("control.phr_heave_skyhook", 0.0, 1.2e6),
    ("control.phr_roll_skyhook", 0.0, 4.0e5),
    ("control.phr_groundhook", 0.0, 3.0e5),
    ("control.phr_deflection_stiffness", 0.0, 5.0e6),
    ("control.phr_stroke_knee", 0.0, 0.06),
    ("control.phr_force_compression", 1.0e4, 1.5e5),
    ("control.phr_force_rebound", 1.0e4, 1.5e5),
    ("control.phr_mass_exponent", -2.0, 2.0),
)


def lag_periods(params: Params, n_ahead: int | None = None) -> int:
    """m: the periods the vehicle takes to cover ``control.ph_obstacle_length`` at ``road.speed``,
    at least 1 and at most the horizon's N (a shorter horizon sees a shorter distance): ``n_ahead``,
    or this law's N from ``control.ph_horizon``."""
    if n_ahead is None:
        n_ahead = int(round(params.control.ph_horizon / params.control_period_s))
    m = int(round(params.control.ph_obstacle_length / (params.road.speed * params.control_period_s)))
    return max(1, min(m, n_ahead))


def pack_schedule(params: Params) -> np.ndarray:
    """The schedule constants of :data:`SCHEDULE_NAMES`: thresholds [m], the blend's largest rise and
    fall per period (inf for a time of 0: at once), the hold [periods], the indicator's lag m, and the
    valve's decay per period e = exp(-T / tau) of the valve lead (0: no lead)."""
    ctl, T = params.control, params.control_period_s
    tau = params.valve.time_constant
    values = {
        "onset_m": ctl.ph_onset_height,
        "full_m": ctl.ph_full_height,
        "attack_step": math.inf if ctl.ph_attack_time == 0.0 else T / ctl.ph_attack_time,
        "hold_periods": float(round(ctl.ph_hold_time / T)),
        "release_step": math.inf if ctl.ph_release_time == 0.0 else T / ctl.ph_release_time,
        "lag_periods": float(lag_periods(params)),
        "valve_decay": math.exp(-T / tau) if tau > 0.0 and ctl.ph_valve_lead == "first_order" else 0.0,
    }
    return np.array([values[n] for n in SCHEDULE_NAMES], dtype=float)


@njit(cache=True, error_model="numpy")
def obstacle_indicator(zl: np.ndarray, zr: np.ndarray, lag: int) -> float:
    """I = max over j = lag..n-1 and both tires of |z[j] - z[j - lag]| [m]; NaN when any height is not
    finite (no usable road), 0 for a window shorter than the lag."""
    n = zl.shape[0]
    for j in range(n):
        if not (math.isfinite(zl[j]) and math.isfinite(zr[j])):
            return math.nan
    best = 0.0
    for j in range(lag, n):
        best = max(best, abs(zl[j] - zl[j - lag]), abs(zr[j] - zr[j - lag]))
    return best


@njit(cache=True, error_model="numpy")
def blend_step(indicator: float, sched: np.ndarray, memory: np.ndarray) -> float:
    """The blend of this period from the indicator (NaN: no road, target 0); updates ``memory``
    (blend, hold periods left) in place and returns the blend."""
    target = 0.0
    if math.isfinite(indicator):
        target = min(max((indicator - sched[ONSET]) / (sched[FULL] - sched[ONSET]), 0.0), 1.0)
    sigma = memory[BLEND]
    if target >= sigma:
        sigma = min(target, sigma + sched[ATTACK_STEP])
        memory[HOLD_LEFT] = sched[HOLD_PERIODS]
    elif memory[HOLD_LEFT] > 0.0:
        memory[HOLD_LEFT] -= 1.0
    else:
        sigma = max(target, sigma - sched[RELEASE_STEP])
    memory[BLEND] = sigma
    return sigma


@njit(cache=True, error_model="numpy")
def blended_forces(x: np.ndarray, sigma: float, c: np.ndarray, kp: np.ndarray) -> tuple:
    """(1 - sigma) F_road + sigma F_bump [N] per strut: the knee hybrid demand on the road design
    (block PH) and on bounded_hybrid's values (block BH); the road design alone at sigma = 0."""
    rl, rr = kernels.knee_hybrid_forces(x, c, kp, kernels.PH)
    if sigma == 0.0:
        return rl, rr
    bl, br = kernels.knee_hybrid_forces(x, c, kp, kernels.BH)
    return (1.0 - sigma) * rl + sigma * bl, (1.0 - sigma) * rr + sigma * br


@njit(cache=True, error_model="numpy")
def valve_lead(a_l: float, a_r: float, sched: np.ndarray, memory: np.ndarray, kp: np.ndarray) -> tuple:
    """The commands (A_c,l, A_c,r) [m^2] that bring the law's model of the valve from its areas at t_k
    (``memory``) to (a_l, a_r) by t_k+1, clipped to [A_min, A_max]; the model is stepped on them. With
    no lead (decay 0) the commands are (a_l, a_r) and the model follows them at once."""
    c_l, memory[VALVE_L] = kernels.valve_lead(a_l, memory[VALVE_L], sched[VALVE_DECAY], kp)
    c_r, memory[VALVE_R] = kernels.valve_lead(a_r, memory[VALVE_R], sched[VALVE_DECAY], kp)
    return c_l, c_r


@njit(cache=True, error_model="numpy")
def preview_hybrid_command(x: np.ndarray, c: np.ndarray, kp: np.ndarray, sched: np.ndarray, zl: np.ndarray,
                           zr: np.ndarray, memory: np.ndarray) -> tuple:
    """(A_l, A_r, u1, u2, sigma) at a finite state ``x`` with the road ahead (zl, zr) (empty arrays: no
    road): the indicator, the blend (``memory`` updated), the blended demand, knee_hybrid's inverter,
    the valve lead; u of the commanded areas."""
    indicator = math.nan
    if zl.shape[0] > 0:
        indicator = obstacle_indicator(zl, zr, int(sched[LAG]))
    sigma = blend_step(indicator, sched, memory)
    fd_l, fd_r = blended_forces(x, sigma, c, kp)
    fd_l, fd_r = kernels.inverter_forces(kernels.KIND_KNEE_HYBRID, x, fd_l, fd_r, c, kp)
    a_l, a_r = kernels.areas_for_forces(x, fd_l, fd_r, c, kp)
    a_l, a_r = valve_lead(a_l, a_r, sched, memory, kp)
    u1, u2 = u_pair(x, a_l, a_r, c)
    return a_l, a_r, u1, u2, sigma


_NO_ROAD = np.zeros(0)


@dataclass(frozen=True)
class RoadAheadKernel:
    """What the compiled closed loop needs to run preview_hybrid: the controller constants, the schedule
    and the law's memory (the same array the controller carries, updated in place)."""

    kp: np.ndarray
    schedule: np.ndarray
    memory: np.ndarray


class PreviewHybridController(Controller):
    """The knee hybrid law on a road design, blended toward bounded_hybrid when the road ahead shows an
    obstacle (module docstring); knee_hybrid's inverter.

    :attr:`road_ahead_periods` (N) tells a closed loop how much road to hand to :meth:`command`: the
    heights under both tires at t_k, t_k + T, ..., t_k + N T. The blend is carried from one command to
    the next, so one instance serves one run in order; :meth:`reset` starts another.
    """

    name = "preview_hybrid"
    carried = ("memory",)
    tuning_space = TUNING_SPACE

    def __init__(self, params: Params, plant: Plant | None = None) -> None:
        super().__init__(params, plant)
        self.horizon_s = float(params.control.ph_horizon)
        self._periods_ahead = int(round(self.horizon_s / params.control_period_s))
        self.schedule = pack_schedule(params)
        self.memory = np.zeros(len(MEMORY_NAMES))
        self.reset()

    @property
    def road_ahead_periods(self) -> int:
        """N: the command at t_k takes the road at t_k, ..., t_k + N T (0: no road)."""
        return self._periods_ahead

    @property
    def road_ahead_kernel(self) -> RoadAheadKernel | None:
        """The compiled loop's view of this law (:func:`susp_ros.engine.fastloop.run_periods_preview_hybrid`),
        or None when a subclass overrides :meth:`command` (its law then runs in the Python loop)."""
        if type(self).command is not PreviewHybridController.command:
            return None
        return RoadAheadKernel(self.kp, self.schedule, self.memory)

    def reset(self) -> None:
        """Forget the memory: the next command starts a run (blend 0, no hold, the valve at nominal)."""
        self.memory[:] = 0.0
        self.memory[VALVE_L] = self.memory[VALVE_R] = self.area_nominal

    @property
    def blend(self) -> float:
        """The blend of the last command (0 before the first)."""
        return float(self.memory[BLEND])

    def desired_forces(self, x: np.ndarray, blend: float = 0.0) -> tuple[float, float]:
        """Damping force demands (Fd_l*, Fd_r*) [N] before the inverter at blend ``blend`` (no memory)."""
        return blended_forces(np.ascontiguousarray(x, dtype=float), float(blend), self.c, self.kp)

    def command(self, x: np.ndarray, road_ahead: tuple[np.ndarray, np.ndarray] | None = None) -> Command:
        """Command for state ``x`` and the road ahead: ``road_ahead`` = (z_lr, z_rr) [m], each
        :attr:`road_ahead_periods` + 1 heights at t_k, ..., t_k + N T. Without it (or with a road that is
        not N + 1 finite heights per tire) the blend's target is 0 (module docstring). A state that is
        not finite gets the passive command, as for every law: the blend stays as it was, the model of
        the valve follows the nominal command."""
        x = np.asarray(x, dtype=float)
        if x.shape != (N_STATE,) or not np.all(np.isfinite(x)):
            self.nonfinite_states += 1
            e = self.schedule[VALVE_DECAY]  # the valve moves toward the nominal command
            for i in (VALVE_L, VALVE_R):
                self.memory[i] = self.area_nominal + (self.memory[i] - self.area_nominal) * e
            return self.passive_command()
        x = np.ascontiguousarray(x)
        road = road_window(road_ahead, self._periods_ahead)
        zl, zr = (_NO_ROAD, _NO_ROAD) if road is None else road
        a_l, a_r, u1, u2, _ = preview_hybrid_command(x, self.c, self.kp, self.schedule, zl, zr, self.memory)
        return Command((a_l, a_r), (u1, u2))
