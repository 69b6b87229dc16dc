"""The row of a control period, compiled, and the result of a run.

:func:`period_outputs` writes the row of t_k (:data:`ROW_COLUMNS`, indices of
:mod:`susp_ros.model.layout`): x_k, the accelerations and strut quantities the areas held over
[t_k, t_k+1) produce at t_k, the road at t_k, the command and the fallback flag. When each
row is written and what comes next is the period stepper's business
(:mod:`susp_ros.engine.stepper`). :data:`CSV_COLUMNS` is the subset (and order) of the CSV
file of ``python -m susp_ros.sim``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from susp_ros.model import layout as L
from susp_ros.model.layout import COLUMN, CSV_COLUMNS, N_COLUMNS, N_STATE, ROW_COLUMNS
from susp_ros.model.plant import dynamics_into, strut_forces, strut_kinematics
from susp_ros.model.rules import check_duration as check_duration_s

__all__ = [
    "COLUMN",
    "CSV_COLUMNS",
    "N_COLUMNS",
    "ROW_COLUMNS",
    "RunResult",
    "check_duration_s",
    "period_outputs",
]


@njit(cache=True, error_model="numpy")
def period_outputs(
    x: np.ndarray,
    area_l: float,
    area_r: float,
    u1: float,
    u2: float,
    fallback: bool,
    road_l: float,
    road_r: float,
    t: float,
    c: np.ndarray,
    row: np.ndarray,
) -> None:
    """Fill ``row`` (:data:`ROW_COLUMNS`) for state ``x`` at time ``t`` [s] under the given command."""
    out = np.empty(N_STATE)
    e_l, e_r, sd_l, sd_r = strut_kinematics(x, c)
    p_l, p_r, fs_l, fs_r, fd_l, fd_r = strut_forces(x, area_l, area_r, c)
    dynamics_into(x, fs_l + fd_l, fs_r + fd_r, road_l, road_r, c, out)
    row[L.ROW_T] = t
    for j in range(N_STATE):
        row[L.ROW_STATE + j] = x[j]
    row[L.ROW_DDZ_B] = out[L.DZ_B]
    row[L.ROW_DDTHETA] = out[L.DTHETA]
    row[L.ROW_DDZ_LW] = out[L.DZ_LW]
    row[L.ROW_DDZ_RW] = out[L.DZ_RW]
    row[L.ROW_S_L] = e_l
    row[L.ROW_S_R] = e_r
    row[L.ROW_DS_L] = sd_l
    row[L.ROW_DS_R] = sd_r
    row[L.ROW_P_L] = p_l
    row[L.ROW_P_R] = p_r
    row[L.ROW_F_L] = fs_l + fd_l
    row[L.ROW_F_R] = fs_r + fd_r
    row[L.ROW_FD_L] = fd_l
    row[L.ROW_FD_R] = fd_r
    row[L.ROW_Z_LR] = road_l
    row[L.ROW_Z_RR] = road_r
    row[L.ROW_AREA_L] = area_l
    row[L.ROW_AREA_R] = area_r
    row[L.ROW_U1] = u1
    row[L.ROW_U2] = u2
    row[L.ROW_FALLBACK] = 1.0 if fallback else 0.0


@dataclass
class RunResult:
    """Time series of one run, one row per control period, plus run facts."""

    columns: dict[str, np.ndarray]
    scenario: str
    controller: str
    period_s: float
    impact_starts_s: tuple[float, ...]
    #: Periods whose step gave a state that was not finite (redone passive or held).
    nonfinite_states: int = 0
    #: Periods whose passive redo was not finite either: the state was held there.
    held_periods: int = 0
    #: None, or one line saying where the state had to be held: the run is not the model's then.
    error: str | None = None

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]


