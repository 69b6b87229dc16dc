"""Names of the state's entries and of the columns of a run's row: the one index table.

Every kernel, loop, node and reader indexes the state and the row through these names.
They are module-level ints, so the compiled kernels take them as constants (numba freezes
a global's value when it compiles, at no cost per call); each one is derived from the
tuple of names by :func:`slots`, so a reordered tuple moves every index with it. The other
packed vectors (the plant's constants, :mod:`susp_ros.model.hydraulics`; the controller's,
:mod:`susp_ros.control.kernels`) derive theirs the same way.

State (docs/model.md 1, paper eq. 11), in equilibrium coordinates::

    x = (z_lw, dz_lw, z_rw, dz_rw, z_b, dz_b, theta, dtheta)

Row: one per control period t_k, written by :func:`susp_ros.engine.period.period_outputs`:
t, the state x_k, the accelerations and strut quantities under the areas held over
[t_k, t_k+1), the road at t_k, the command and the passive-fallback flag.
"""

from __future__ import annotations


def slots(names: tuple[str, ...]) -> dict[str, int]:
    """The index of each name of a packed vector, in the order of ``names``.

    Raises
    ------
    ValueError
        A name given twice (two quantities would share one slot).
    """
    index = {name: i for i, name in enumerate(names)}
    if len(index) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"packed vector names given twice: {', '.join(twice)}")
    return index


#: The state's entries, in order: wheel heights and rates (left, right), body heave and rate,
#: roll angle and rate [m, m/s, rad, rad/s].
STATE_NAMES = ("z_lw", "dz_lw", "z_rw", "dz_rw", "z_b", "dz_b", "theta", "dtheta")
N_STATE = len(STATE_NAMES)
#: State entry index by name.
STATE = slots(STATE_NAMES)
Z_LW = STATE["z_lw"]
DZ_LW = STATE["dz_lw"]
Z_RW = STATE["z_rw"]
DZ_RW = STATE["dz_rw"]
Z_B = STATE["z_b"]
DZ_B = STATE["dz_b"]
THETA = STATE["theta"]
DTHETA = STATE["dtheta"]
#: Each position entry of the state with its rate (d/dt of the first is the second).
POSITION_RATES = ((Z_LW, DZ_LW), (Z_RW, DZ_RW), (Z_B, DZ_B), (THETA, DTHETA))

#: One row of a run (units: s; the state's; m/s^2 and rad/s^2; compressions s from equilibrium
#: [m] and their rates [m/s]; absolute gas pressures [Pa]; total strut forces and their damping
#: parts [N]; road heights [m, absolute]; orifice areas [m^2]; u = k sign(ds/dt) [N s^2/m^2];
#: 1.0 when the period ran on the passive fallback, else 0.0; the orifice areas the controller
#: commanded for [t_k, t_k+1) [m^2], which the applied ``area_l``, ``area_r`` follow with the valve's lag).
ROW_COLUMNS = (
    "t",
    *STATE_NAMES,
    "ddz_b",
    "ddtheta",
    "ddz_lw",
    "ddz_rw",
    "s_l",
    "s_r",
    "ds_l",
    "ds_r",
    "p_l",
    "p_r",
    "f_l",
    "f_r",
    "fd_l",
    "fd_r",
    "z_lr",
    "z_rr",
    "area_l",
    "area_r",
    "u1",
    "u2",
    "fallback",
    "cmd_area_l",
    "cmd_area_r",
)
N_COLUMNS = len(ROW_COLUMNS)
#: Column index by name.
COLUMN = slots(ROW_COLUMNS)
ROW_T = COLUMN["t"]
#: State entry i is column ROW_STATE + i.
ROW_STATE = COLUMN[STATE_NAMES[0]]
ROW_DDZ_B = COLUMN["ddz_b"]
ROW_DDTHETA = COLUMN["ddtheta"]
ROW_DDZ_LW = COLUMN["ddz_lw"]
ROW_DDZ_RW = COLUMN["ddz_rw"]
ROW_S_L = COLUMN["s_l"]
ROW_S_R = COLUMN["s_r"]
ROW_DS_L = COLUMN["ds_l"]
ROW_DS_R = COLUMN["ds_r"]
ROW_P_L = COLUMN["p_l"]
ROW_P_R = COLUMN["p_r"]
ROW_F_L = COLUMN["f_l"]
ROW_F_R = COLUMN["f_r"]
ROW_FD_L = COLUMN["fd_l"]
ROW_FD_R = COLUMN["fd_r"]
ROW_Z_LR = COLUMN["z_lr"]
ROW_Z_RR = COLUMN["z_rr"]
ROW_AREA_L = COLUMN["area_l"]
ROW_AREA_R = COLUMN["area_r"]
ROW_U1 = COLUMN["u1"]
ROW_U2 = COLUMN["u2"]
ROW_FALLBACK = COLUMN["fallback"]
ROW_CMD_AREA_L = COLUMN["cmd_area_l"]
ROW_CMD_AREA_R = COLUMN["cmd_area_r"]

#: The CSV file's columns of ``python -m susp_ros.sim``, a subset of :data:`ROW_COLUMNS` in this
#: order (positions from equilibrium, road heights absolute, pressures absolute, strut forces total).
CSV_COLUMNS = (
    "t",
    *STATE_NAMES,
    "ddz_b",
    "ddtheta",
    "s_l",
    "s_r",
    "z_lr",
    "z_rr",
    "area_l",
    "area_r",
    "p_l",
    "p_r",
    "f_l",
    "f_r",
)

#: The commanded orifice areas [m^2], what the law asked of the valve (``area_l``, ``area_r`` are
#: the areas the valve has: they differ when it lags).
COMMAND_COLUMNS = ("cmd_area_l", "cmd_area_r")

#: The columns of ``sim --csv`` and of a bag's export (``python -m susp_ros.bags export``):
#: :data:`CSV_COLUMNS` with :data:`COMMAND_COLUMNS` after the applied areas.
SIM_CSV_COLUMNS = tuple(
    name for col in CSV_COLUMNS for name in ((col, *COMMAND_COLUMNS) if col == "area_r" else (col,))
)
