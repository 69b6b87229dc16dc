"""Connected hydropneumatics: gas pressures, spring forces, damping coefficient.

Scalar kernels (compiled with numba) over a packed constant vector built by
:func:`pack_constants`, so the plant's hot loop makes no Python calls. Every
formula is docs/model.md section 2; the symbols are those of the model:

``s``  strut compression [m] (absolute: 0 at gas volume V0), ``sd`` its rate [m/s],
``A1`` bore area, ``A2`` annulus area [m^2], ``k`` damping coefficient [N s^2/m^2],
``A_z`` damping-orifice area, ``A_d`` check-valve area [m^2].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from susp_ros.model.layout import slots
from susp_ros.model.params import Params

#: The constants of the packed vector ``c``, in order: vehicle (half track, body mass, roll
#: inertia, wheel mass, tire stiffness, gravity); bore and annulus areas, gas (precharge pressure,
#: volume, polytropic exponent, 1.0 when connected); oil and valves (density, orifice and check-valve
#: discharge coefficients, check-valve area); pipes (the two runs' loss factors of k_pipe, constant
#: friction factor, 1.0 for the Reynolds model, viscosity, diameter, the bore and annulus velocity
#: ratios); strut (stroke limit, end-stop stiffness); the equilibrium compression (filled by the
#: plant), floor volume of the gas law, equilibrium wheel and body heights (the plant's); valve
#: time constant, 1.0 for a unilateral tire.
CONST_NAMES = (
    "a_half", "m_b", "j_roll", "m_w", "k_t", "g",
    "a1", "a2", "p0", "v0", "n_poly", "connected",
    "rho", "c_z", "c_d", "a_d",
    "pipe1", "pipe2", "lambda", "reynolds", "nu", "d_g", "c1", "c2",
    "stroke", "k_stop", "s_eq", "v_floor", "zw_eq", "zb_eq",
    "tau_valve", "tire_unilateral",
)
N_CONST = len(CONST_NAMES)
_C = slots(CONST_NAMES)
A_HALF, M_B, J_ROLL, M_W, K_T, G = _C["a_half"], _C["m_b"], _C["j_roll"], _C["m_w"], _C["k_t"], _C["g"]
A1, A2, P0, V0, N_POLY, CONNECTED = _C["a1"], _C["a2"], _C["p0"], _C["v0"], _C["n_poly"], _C["connected"]
RHO, C_Z, C_D, A_D = _C["rho"], _C["c_z"], _C["c_d"], _C["a_d"]
PIPE1, PIPE2, LAMBDA, REYNOLDS = _C["pipe1"], _C["pipe2"], _C["lambda"], _C["reynolds"]
NU, D_G, C1, C2 = _C["nu"], _C["d_g"], _C["c1"], _C["c2"]
STROKE, K_STOP, S_EQ, V_FLOOR = _C["stroke"], _C["k_stop"], _C["s_eq"], _C["v_floor"]
ZW_EQ, ZB_EQ, TAU_VALVE, TIRE_UNILATERAL = _C["zw_eq"], _C["zb_eq"], _C["tau_valve"], _C["tire_unilateral"]

# Below this fraction of V0 the gas law is continued linearly, so a road that
# would crush an accumulator meets a finite, steep spring (and the end stops)
# instead of a pole.
V_FLOOR_FRACTION = 0.01


def pack_constants(params: Params) -> np.ndarray:
    """Constant vector ``c`` for the kernels; equilibrium slots are filled by the plant."""
    v, st, gas, va = params.vehicle, params.strut, params.gas, params.valve
    c = np.zeros(N_CONST)
    c[A_HALF], c[M_B], c[J_ROLL], c[M_W] = v.half_track, v.body_mass, v.roll_inertia, v.wheel_mass
    c[K_T], c[G] = v.tire_stiffness, v.gravity
    c[A1], c[A2] = params.bore_area, params.annulus_area
    c[P0], c[V0], c[N_POLY] = gas.precharge_pressure, gas.gas_volume, gas.polytropic_exponent
    c[CONNECTED] = 1.0 if gas.topology == "connected" else 0.0
    c[RHO], c[C_Z], c[C_D], c[A_D] = va.oil_density, va.orifice_cd, va.check_valve_cd, va.check_valve_area
    c1 = st.bore**2 / va.pipe_diameter**2  # docs/model.md 2: velocity ratio bore -> pipe
    c2 = (st.bore**2 - st.rod**2) / va.pipe_diameter**2
    half_rho = 0.5 * va.oil_density
    # k_pipe = lambda * (PIPE1 + PIPE2) for a constant lambda (docs/model.md 2).
    c[PIPE1] = (va.pipe_length_1 / va.pipe_diameter) * half_rho * c1**2 * params.bore_area
    c[PIPE2] = (va.pipe_length_2 / va.pipe_diameter) * half_rho * c2**2 * params.annulus_area
    c[LAMBDA] = va.friction_factor
    c[REYNOLDS] = 1.0 if va.friction_model == "reynolds" else 0.0
    c[NU], c[D_G], c[C1], c[C2] = va.oil_viscosity, va.pipe_diameter, c1, c2
    c[STROKE], c[K_STOP] = st.stroke_limit, st.end_stop_stiffness
    c[V_FLOOR] = V_FLOOR_FRACTION * gas.gas_volume
    c[TAU_VALVE] = va.time_constant
    c[TIRE_UNILATERAL] = 1.0 if v.tire_contact == "unilateral" else 0.0
    return c


@njit(cache=True, error_model="numpy")
def gas_pressure(volume: float, c: np.ndarray) -> float:
    """Adiabatic gas pressure P0 (V0/V)^n [Pa], continued linearly below the floor volume."""
    vf = c[V_FLOOR]
    if volume >= vf:
        return c[P0] * (c[V0] / volume) ** c[N_POLY]
    pf = c[P0] * (c[V0] / vf) ** c[N_POLY]
    return pf + c[N_POLY] * pf / vf * (vf - volume)


@njit(cache=True, error_model="numpy")
def gas_volumes(s_l: float, s_r: float, c: np.ndarray) -> tuple:
    """Gas volumes (V_l, V_r) [m^3] for absolute compressions (docs/model.md 2).

    Connected: each accumulator takes the own bore and the other strut's annulus.
    Independent: each strut's annulus is joined to its own bore and accumulator.
    """
    if c[CONNECTED] > 0.5:
        return c[V0] - c[A1] * s_l + c[A2] * s_r, c[V0] - c[A1] * s_r + c[A2] * s_l
    return c[V0] - (c[A1] - c[A2]) * s_l, c[V0] - (c[A1] - c[A2]) * s_r


@njit(cache=True, error_model="numpy")
def spring_forces(s_l: float, s_r: float, c: np.ndarray) -> tuple:
    """Gas pressures and spring forces (P_l, P_r, Fs_l, Fs_r), forces upward on the body [Pa, N]."""
    vl, vr = gas_volumes(s_l, s_r, c)
    pl = gas_pressure(vl, c)
    pr = gas_pressure(vr, c)
    if c[CONNECTED] > 0.5:
        return pl, pr, pl * c[A1] - pr * c[A2], pr * c[A1] - pl * c[A2]
    return pl, pr, pl * (c[A1] - c[A2]), pr * (c[A1] - c[A2])


@njit(cache=True, error_model="numpy")
def end_stop_force(stroke: float, c: np.ndarray) -> float:
    """End-stop force [N] for a stroke measured from equilibrium (zero inside the limit)."""
    lim = c[STROKE]
    if stroke > lim:
        return c[K_STOP] * (stroke - lim)
    if stroke < -lim:
        return c[K_STOP] * (stroke + lim)
    return 0.0


@njit(cache=True, error_model="numpy")
def _friction_factor(velocity: float, c: np.ndarray) -> float:
    if c[REYNOLDS] < 0.5:
        return c[LAMBDA]
    re = max(abs(velocity) * c[D_G] / c[NU], 1e-12)
    if re < 2300.0:
        return 64.0 / re  # laminar
    return 0.3164 * re**-0.25  # Blasius, turbulent smooth pipe


@njit(cache=True, error_model="numpy")
def pipe_coefficient(sd: float, c: np.ndarray) -> float:
    """k_pipe [N s^2/m^2] of both pipe runs at strut rate ``sd`` (docs/model.md 2)."""
    if c[REYNOLDS] < 0.5:
        return c[LAMBDA] * (c[PIPE1] + c[PIPE2])
    return _friction_factor(c[C1] * sd, c) * c[PIPE1] + _friction_factor(c[C2] * sd, c) * c[PIPE2]


@njit(cache=True, error_model="numpy")
def orifice_coefficient(area: float, sd: float, c: np.ndarray) -> float:
    """The orifice's part of k(A_z, s_dot) [N s^2/m^2], the check valve open for s_dot > 0."""
    open_area = c[C_Z] * area + (c[C_D] * c[A_D] if sd > 0.0 else 0.0)
    return 0.5 * c[RHO] * c[A2] ** 3 / open_area**2


@njit(cache=True, error_model="numpy")
def damping_coefficient(area: float, sd: float, c: np.ndarray) -> float:
    """k(A_z, s_dot) [N s^2/m^2]: pipes plus orifice with the check valve open for s_dot > 0."""
    return pipe_coefficient(sd, c) + orifice_coefficient(area, sd, c)


@njit(cache=True, error_model="numpy")
def area_for_coefficient(k: float, sd: float, c: np.ndarray) -> float:
    """Inverse of :func:`damping_coefficient` in the area (docs/model.md 6), unclipped.

    Returns +inf when ``k`` is at or below the pipe contribution (no orifice is open enough).
    """
    excess = k - pipe_coefficient(sd, c)
    if excess <= 0.0:
        return math.inf
    check = c[C_D] * c[A_D] if sd > 0.0 else 0.0
    return (math.sqrt(0.5 * c[RHO] * c[A2] ** 3 / excess) - check) / c[C_Z]


@njit(cache=True, error_model="numpy")
def damping_force(area: float, sd: float, c: np.ndarray) -> float:
    """Fd = k(A_z, s_dot) s_dot |s_dot| [N], along the compression (dissipative)."""
    return damping_coefficient(area, sd, c) * sd * abs(sd)
