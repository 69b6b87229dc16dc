"""The period stepper: the rules of one control period, written once for every closed loop.

Every closed loop — the offline Python loop (:mod:`.simulate`), the compiled loop
(:mod:`.fastloop`), the ROS plant node and the ROS controller node — runs period k so:

1. **Command** (the controller's half). ``controller.command(x_k)``
   (:meth:`susp_ros.control.base.Controller.command`) answers the measured state: a state that
   is not 8 finite numbers gets the passive command (``fallback``) and is counted by the
   controller; otherwise the controller runs its own compiled kernel when it has one, its
   Python law when not. The compiled loop calls that same kernel
   (:func:`susp_ros.control.kernels.command_areas`) directly: rule 3 never lets it see a
   state that is not finite.
2. **Period** (the plant's half, :func:`plant_period`). The row of t_k
   (:mod:`susp_ros.model.layout`): x_k, what the areas the plant has at t_k produce there, the
   road at t_k, u = what those areas amount to (docs/model.md 6), the fallback flag and the
   commanded areas. On the last row that is all; otherwise RK4 (docs/model.md 10) takes x_k to x_k+1 with the road
   interpolated linearly from t_k to t_k+1. The valve: with ``valve.time_constant`` tau = 0
   (ideal) the plant has the commanded areas over [t_k, t_k+1); with tau > 0 its areas
   follow the command from the areas it had at t_k, ``A(t) = A_cmd + (A(t_k) - A_cmd)
   exp(-(t - t_k)/tau)``, exactly at every RK4 stage time, and the areas at t_k+1 are carried
   to the next period.
3. **Non-finite rule** (in :func:`plant_period`). A step whose result is not finite is redone
   with the passive command (nominal areas) on the road held at its t_k height, and the row
   is rewritten to say what was applied (fallback 1; the nominal areas, or with tau > 0 the
   areas at t_k, from which the valve follows the nominal command; the nominal command); the period is counted
   (:data:`REDONE`). If the redo is not finite either, the state is not taken: x_k is held
   (the next period starts from it again), the period is counted (:data:`HELD`) and the run
   ends in an error: :attr:`PeriodStepper.error` and :class:`DivergedError` offline, an
   ERROR diagnostic and a non-zero exit status in the plant node. No loop integrates NaN,
   so a lock-step bag equals the offline run whatever the inputs.

What the plant carries from one period to the next is ``s`` (:data:`N_CARRIED` floats): the
mechanical state x (``s[:N_STATE]``) and the orifice areas the plant has (``s[APPLIED_L]``,
``s[APPLIED_R]``; the nominal area at the start, :meth:`PeriodStepper.initial`). The loops only
pass ``s`` on and hand the controller :func:`measured` (s), the state x.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from susp_ros.engine.period import RunResult, period_outputs
from susp_ros.errors import InputError, SuspRosError
from susp_ros.model.hydraulics import TAU_VALVE
from susp_ros.model.layout import N_COLUMNS, N_STATE, ROW_CMD_AREA_L, ROW_CMD_AREA_R, ROW_COLUMNS, STATE_NAMES
from susp_ros.model.plant import Plant, lagged_area, rk4_into, static_forces, strut_forces, u_pair
from susp_ros.model.road import road_on_grid

__all__ = [
    "APPLIED_L",
    "APPLIED_R",
    "HELD",
    "N_CARRIED",
    "NO_STEP",
    "REDONE",
    "STEPPED",
    "DivergedError",
    "PeriodStepper",
    "measured",
    "plant_period",
    "run_result",
    "start_run",
    "warm_up",
]

#: Floats the plant carries from period to period (see the module docstring): x, then the areas.
N_CARRIED = N_STATE + 2
#: Index in ``s`` of the left and right orifice area the plant has [m^2].
APPLIED_L, APPLIED_R = N_STATE, N_STATE + 1

# What plant_period did with the period (its second return value).
#: The step was taken.
STEPPED = 0
#: The step was not finite; the passive redo was taken.
REDONE = 1
#: The passive redo was not finite either: the state was held (an error).
HELD = 2
#: The last row: outputs only, no step.
NO_STEP = 3

# Slots of the counts vector that plant_period updates (:meth:`PeriodStepper.new_counts`).
_REDONE_PERIODS, _HELD_PERIODS, _FIRST_HELD_PERIOD, _FIRST_HELD_ENTRY = 0, 1, 2, 3
_N_COUNTS = 4


class DivergedError(SuspRosError):
    """A run whose state left the finite numbers, even with the passive command: parameters or
    inputs that give no stable model. The message says where it began."""


@njit(cache=True, error_model="numpy")
def measured(s: np.ndarray) -> np.ndarray:
    """The state x (:data:`N_STATE` entries, docs/model.md 1) in the carried plant state ``s``: what the
    controller measures and the row records."""
    return s[:N_STATE]


@njit(cache=True, error_model="numpy")
def _first_nonfinite(y: np.ndarray) -> int:
    """The first entry of the state x in ``y`` that is not finite, or -1. (A command that is not
    finite makes x not finite whatever tau, so the carried areas need no check of their own.)"""
    for j in range(N_STATE):
        if not math.isfinite(y[j]):
            return j
    return -1


@njit(cache=True, error_model="numpy")
def _step(
    s: np.ndarray,
    area_l: float,
    area_r: float,
    road0_l: float,
    road0_r: float,
    road1_l: float,
    road1_r: float,
    period: float,
    substeps: int,
    c: np.ndarray,
) -> np.ndarray:
    """The carried state one period after ``s`` under the command (``area_l``, ``area_r``): a new array."""
    tau = c[TAU_VALVE]
    y = s.copy()
    rk4_into(y, area_l, area_r, s[APPLIED_L], s[APPLIED_R], tau, road0_l, road0_r, road1_l, road1_r, period,
             substeps, c)
    if tau > 0.0:
        decay = math.exp(-period / tau)
        y[APPLIED_L] = lagged_area(area_l, s[APPLIED_L], decay)
        y[APPLIED_R] = lagged_area(area_r, s[APPLIED_R], decay)
    else:
        y[APPLIED_L] = area_l
        y[APPLIED_R] = area_r
    return y


@njit(cache=True, error_model="numpy")
def plant_period(
    s: np.ndarray,
    area_l: float,
    area_r: float,
    fallback: bool,
    road0_l: float,
    road0_r: float,
    road1_l: float,
    road1_r: float,
    k: int,
    t: float,
    last: bool,
    period: float,
    substeps: int,
    c: np.ndarray,
    area_nominal: float,
    row: np.ndarray,
    counts: np.ndarray,
) -> tuple:
    """The plant's half of period k (rules 2 and 3 of the module docstring): (s_k+1, outcome).

    Parameters
    ----------
    s : carried plant state at t_k (:data:`N_CARRIED` floats, contiguous float64).
    area_l, area_r : commanded orifice areas [m^2] for [t_k, t_k+1) (held; the valve follows them).
    fallback : the command is the passive fallback (recorded in the row).
    road0_l, road0_r, road1_l, road1_r : road heights [m, absolute] at t_k and t_k+1.
    k, t : the period's index and its time t_k [s]; last : the last row (no step).
    period : the control period [s]; substeps : RK4 steps per period.
    c : the plant's packed constants (:attr:`susp_ros.model.plant.Plant.c`), the valve's tau among them.
    area_nominal : the passive (nominal) orifice area [m^2] of the redo.
    row : :data:`susp_ros.model.layout.N_COLUMNS` floats, written.
    counts : the counts vector of a :class:`PeriodStepper`, updated.

    Returns
    -------
    s_next : the carried state at t_k+1 (``s`` itself when held or on the last row).
    outcome : :data:`STEPPED`, :data:`REDONE`, :data:`HELD` or :data:`NO_STEP`.
    """
    x = measured(s)
    lag = c[TAU_VALVE] > 0.0
    # the areas the plant has at t_k: the carried ones behind a lag, else the command's
    have_l, have_r = area_l, area_r
    if lag:
        have_l, have_r = s[APPLIED_L], s[APPLIED_R]
    u1, u2 = u_pair(x, have_l, have_r, c)
    period_outputs(x, have_l, have_r, u1, u2, fallback, road0_l, road0_r, t, c, row)
    row[ROW_CMD_AREA_L], row[ROW_CMD_AREA_R] = area_l, area_r
    if last:
        return s, NO_STEP
    y = _step(s, area_l, area_r, road0_l, road0_r, road1_l, road1_r, period, substeps, c)
    if _first_nonfinite(y) < 0:
        return y, STEPPED
    if not lag:
        have_l, have_r = area_nominal, area_nominal
    u1, u2 = u_pair(x, have_l, have_r, c)
    period_outputs(x, have_l, have_r, u1, u2, True, road0_l, road0_r, t, c, row)
    row[ROW_CMD_AREA_L], row[ROW_CMD_AREA_R] = area_nominal, area_nominal  # the redo's command
    y = _step(s, area_nominal, area_nominal, road0_l, road0_r, road0_l, road0_r, period, substeps, c)
    bad = _first_nonfinite(y)
    if bad < 0:
        counts[_REDONE_PERIODS] += 1
        return y, REDONE
    counts[_HELD_PERIODS] += 1
    if counts[_FIRST_HELD_PERIOD] < 0:
        counts[_FIRST_HELD_PERIOD] = k
        counts[_FIRST_HELD_ENTRY] = bad
    return s, HELD


class PeriodStepper:
    """:func:`plant_period` for one plant, with the counts of one run.

    Parameters
    ----------
    plant : the model (its constants, control period, substeps and nominal orifice area).
    """

    def __init__(self, plant: Plant) -> None:
        self.c = plant.c
        self.period_s = plant.period_s
        self.substeps = plant.substeps
        self.area_nominal_m2 = plant.params.valve.nominal_orifice_area
        self.counts = self.new_counts()

    @staticmethod
    def new_counts() -> np.ndarray:
        """A counts vector with nothing counted."""
        counts = np.zeros(_N_COUNTS, dtype=np.int64)
        counts[_FIRST_HELD_PERIOD] = counts[_FIRST_HELD_ENTRY] = -1
        return counts

    def initial(self, x0: np.ndarray) -> np.ndarray:
        """The carried plant state that starts from state ``x0`` with the nominal orifice areas: a
        fresh contiguous float64 array of :data:`N_CARRIED` floats.

        Raises
        ------
        InputError
            ``x0`` is not :data:`N_STATE` finite numbers (a ``ValueError``).
        """
        x = np.array(x0, dtype=np.float64)
        if x.shape != (N_STATE,):
            raise InputError(f"x0 must have {N_STATE} entries (got shape {x.shape})")
        if not np.all(np.isfinite(x)):
            raise InputError(f"x0 must be finite (got {x.tolist()})")
        s = np.empty(N_CARRIED)
        s[:N_STATE] = x
        s[APPLIED_L] = s[APPLIED_R] = self.area_nominal_m2
        return s

    def advance(
        self,
        k: int,
        t: float,
        s: np.ndarray,
        areas_m2: tuple[float, float],
        fallback: bool,
        road_start_m: tuple[float, float],
        road_end_m: tuple[float, float],
        last: bool,
        row: np.ndarray,
    ) -> tuple[np.ndarray, int]:
        """Period k at t_k = ``t`` [s] from carried state ``s``: :func:`plant_period` with this
        plant's constants and counts; returns (s_k+1, outcome) and writes ``row``."""
        return plant_period(
            s, float(areas_m2[0]), float(areas_m2[1]), bool(fallback), float(road_start_m[0]),
            float(road_start_m[1]), float(road_end_m[0]), float(road_end_m[1]), k, t, last, self.period_s,
            self.substeps, self.c, self.area_nominal_m2, row, self.counts,
        )

    @property
    def redone_periods(self) -> int:
        """Periods whose step was not finite and whose passive redo was taken."""
        return int(self.counts[_REDONE_PERIODS])

    @property
    def held_periods(self) -> int:
        """Periods whose passive redo was not finite either: the state was held (an error)."""
        return int(self.counts[_HELD_PERIODS])

    @property
    def nonfinite_states(self) -> int:
        """Periods whose step gave a state that was not finite (redone or held)."""
        return self.redone_periods + self.held_periods

    def error(self) -> str | None:
        """None, or one line saying where the state first had to be held."""
        k = int(self.counts[_FIRST_HELD_PERIOD])
        if k < 0:
            return None
        name = STATE_NAMES[int(self.counts[_FIRST_HELD_ENTRY])]
        return (
            f"state {name} is not finite from t = {k * self.period_s:.6g} s, even with the passive command: "
            f"{self.held_periods} period(s) held at the last finite state"
        )


def start_run(plant: Plant, road, duration_s: float, x0: np.ndarray | None) -> tuple:
    """What every offline loop starts from: (stepper, times [s], z_lr, z_rr [m] on that grid, s_0, rows).

    ``rows`` is an empty (n_steps + 1) x :data:`N_COLUMNS` array for the loop to fill; ``s_0``
    starts from ``x0`` (InputError unless :data:`N_STATE` finite numbers) or the plant's initial
    condition (:meth:`PeriodStepper.initial`). ``duration_s`` is checked by the caller
    (:func:`susp_ros.engine.period.check_duration_s`).
    """
    n_steps = int(round(duration_s / plant.period_s))
    times = np.arange(n_steps + 1) * plant.period_s
    zl, zr = road_on_grid(road, times)
    stepper = PeriodStepper(plant)
    s = stepper.initial(plant.initial_state() if x0 is None else x0)
    return stepper, times, zl, zr, s, np.empty((n_steps + 1, N_COLUMNS))


def run_result(data: np.ndarray, stepper: PeriodStepper, plant: Plant, controller, road, scenario: str) -> RunResult:
    """The :class:`~susp_ros.engine.period.RunResult` of a finished loop; its columns are views
    of ``data`` (rows x :data:`~susp_ros.model.layout.ROW_COLUMNS`), its counts the stepper's."""
    return RunResult(
        columns={name: data[:, i] for i, name in enumerate(ROW_COLUMNS)},
        scenario=scenario,
        controller=getattr(controller, "name", type(controller).__name__),
        period_s=plant.period_s,
        impact_starts_s=tuple(getattr(road, "impact_starts_s", ())),
        nonfinite_states=stepper.nonfinite_states,
        held_periods=stepper.held_periods,
        error=stepper.error(),
    )


def warm_up(plant: Plant, x: np.ndarray) -> None:
    """Call every compiled function of a plant's period once: the first call loads numba's cached
    machine code (0.1-0.3 s), which would otherwise stall the first periods of a graph run."""
    area = plant.params.valve.nominal_orifice_area
    stepper = PeriodStepper(plant)
    s = stepper.initial(x)
    row = np.zeros(N_COLUMNS)
    static_forces(measured(s), plant.c)
    strut_forces(measured(s), area, area, plant.c)
    stepper.advance(0, 0.0, s, (area, area), False, (0.0, 0.0), (0.0, 0.0), False, row)
    stepper.advance(0, 0.0, s, (area, area), False, (0.0, 0.0), (0.0, 0.0), True, row)
