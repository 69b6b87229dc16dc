"""Equations of motion of the half vehicle and their fixed-step integration.

State (docs/model.md 1, paper eq. 11), in equilibrium coordinates, indexed by the names of
:mod:`.layout`::

    x = (z_lw, dz_lw, z_rw, dz_rw, z_b, dz_b, theta, dtheta)

The equations (docs/model.md 3) are written in absolute coordinates (tires unloaded
at z = 0, gas at V0 when s = 0); :class:`Plant` adds the equilibrium offsets
inside the kernels, and that is the only place where the two meet. Road
heights are always absolute.

Integration (docs/model.md 10): the commanded orifice areas are held over one control
period; the period is split into ``substeps`` classical RK4 steps with the road height
interpolated linearly between its samples at the start and end of the period. With a valve
time constant (``valve.time_constant`` > 0) the applied areas follow the held command with a
first-order lag, evaluated exactly at each RK4 stage time (:func:`rk4_into`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from susp_ros.model import hydraulics as hy
from susp_ros.model.hydraulics import (
    A_HALF,
    J_ROLL,
    K_STOP,
    K_T,
    M_B,
    M_W,
    N_POLY,
    P0,
    S_EQ,
    STROKE,
    TIRE_UNILATERAL,
    V0,
    ZB_EQ,
    ZW_EQ,
    G,
    damping_force,
    end_stop_force,
    spring_forces,
)
from susp_ros.model.layout import DTHETA, DZ_B, DZ_LW, DZ_RW, N_STATE, STATE_NAMES, THETA, Z_B, Z_LW, Z_RW
from susp_ros.model.params import ConfigError, Params


@njit(cache=True, error_model="numpy")
def strut_kinematics(x: np.ndarray, c: np.ndarray) -> tuple:
    """Strut compressions from equilibrium and their rates (e_l, e_r, sd_l, sd_r) [m, m/s]."""
    a = c[A_HALF]
    e_l = x[Z_LW] - x[Z_B] - a * x[THETA]
    e_r = x[Z_RW] - x[Z_B] + a * x[THETA]
    sd_l = x[DZ_LW] - x[DZ_B] - a * x[DTHETA]
    sd_r = x[DZ_RW] - x[DZ_B] + a * x[DTHETA]
    return e_l, e_r, sd_l, sd_r


@njit(cache=True, error_model="numpy")
def static_forces(x: np.ndarray, c: np.ndarray) -> tuple:
    """Spring forces including end stops (Fs_l, Fs_r) [N]: the part the orifices cannot change."""
    e_l, e_r, _, _ = strut_kinematics(x, c)
    _, _, fs_l, fs_r = spring_forces(e_l + c[S_EQ], e_r + c[S_EQ], c)
    return fs_l + end_stop_force(e_l, c), fs_r + end_stop_force(e_r, c)


@njit(cache=True, error_model="numpy")
def strut_forces(x: np.ndarray, area_l: float, area_r: float, c: np.ndarray) -> tuple:
    """(P_l, P_r, Fs_l, Fs_r, Fd_l, Fd_r): pressures [Pa]; spring (with end stop) and damping forces [N]."""
    e_l, e_r, sd_l, sd_r = strut_kinematics(x, c)
    p_l, p_r, fs_l, fs_r = spring_forces(e_l + c[S_EQ], e_r + c[S_EQ], c)
    fs_l += end_stop_force(e_l, c)
    fs_r += end_stop_force(e_r, c)
    return p_l, p_r, fs_l, fs_r, damping_force(area_l, sd_l, c), damping_force(area_r, sd_r, c)


@njit(cache=True, error_model="numpy")
def u_of(area: float, sd: float, c: np.ndarray) -> float:
    """The paper's u = k(A_z, s_dot) sign(s_dot) [N s^2/m^2]; 0 when s_dot = 0 (docs/model.md 6)."""
    if sd == 0.0:
        return 0.0
    k = hy.damping_coefficient(area, sd, c)
    return k if sd > 0.0 else -k


@njit(cache=True, error_model="numpy")
def u_pair(x: np.ndarray, area_l: float, area_r: float, c: np.ndarray) -> tuple:
    """(u1, u2) that the areas (A_l, A_r) amount to at state ``x`` (docs/model.md 6)."""
    _, _, sd_l, sd_r = strut_kinematics(x, c)
    return u_of(area_l, sd_l, c), u_of(area_r, sd_r, c)


@njit(cache=True, error_model="numpy")
def derivative_into(
    x: np.ndarray, area_l: float, area_r: float, z_lr: float, z_rr: float, c: np.ndarray, out: np.ndarray
) -> None:
    """dx/dt of docs/model.md 3 (corrected eq. 10) written into ``out``."""
    _, _, fs_l, fs_r, fd_l, fd_r = strut_forces(x, area_l, area_r, c)
    dynamics_into(x, fs_l + fd_l, fs_r + fd_r, z_lr, z_rr, c, out)


@njit(cache=True, error_model="numpy")
def dynamics_into(
    x: np.ndarray, f_l: float, f_r: float, z_lr: float, z_rr: float, c: np.ndarray, out: np.ndarray
) -> None:
    """dx/dt for given total strut forces (F_l, F_r) [N] on the body (docs/model.md 3); the tire
    force K_t (z_r - z_w) (absolute heights) is cut at 0 with ``vehicle.tire_contact: unilateral``."""
    m_w, g = c[M_W], c[G]
    zw = c[ZW_EQ]
    tire_l = c[K_T] * (z_lr - (x[Z_LW] + zw))
    tire_r = c[K_T] * (z_rr - (x[Z_RW] + zw))
    if c[TIRE_UNILATERAL] > 0.5:
        # (a comparison, not max(): a NaN stays NaN and the non-finite rule sees it)
        if tire_l < 0.0:
            tire_l = 0.0
        if tire_r < 0.0:
            tire_r = 0.0
    out[Z_LW] = x[DZ_LW]
    out[DZ_LW] = (tire_l - f_l) / m_w - g
    out[Z_RW] = x[DZ_RW]
    out[DZ_RW] = (tire_r - f_r) / m_w - g
    out[Z_B] = x[DZ_B]
    out[DZ_B] = (f_l + f_r) / c[M_B] - g
    out[THETA] = x[DTHETA]
    out[DTHETA] = c[A_HALF] * (f_l - f_r) / c[J_ROLL]


@njit(cache=True, error_model="numpy")
def lagged_area(command: float, start: float, decay: float) -> float:
    """The applied orifice area [m^2] of a first-order valve: ``command + (start - command) decay``,
    ``decay = exp(-t/tau)`` at the time t since the area was ``start`` (docs/model.md 10)."""
    return command + (start - command) * decay


@njit(cache=True, error_model="numpy")
def rk4_into(
    y: np.ndarray,
    area_l: float,
    area_r: float,
    start_l: float,
    start_r: float,
    tau: float,
    road0_l: float,
    road0_r: float,
    road1_l: float,
    road1_r: float,
    period: float,
    substeps: int,
    c: np.ndarray,
) -> None:
    """Advance the state in ``y[:N_STATE]`` over one control period, in place (docs/model.md 10).

    ``tau`` = 0: the commanded areas (``area_l``, ``area_r``) are held over the period and
    ``start_l``, ``start_r`` are not used. ``tau`` > 0 [s]: at each RK4 stage time t after t_k the
    areas are the first-order lag's exact value :func:`lagged_area` from the areas
    (``start_l``, ``start_r``) at t_k towards the command.
    """
    h = period / substeps
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    dl = road1_l - road0_l
    dr = road1_r - road0_r
    al0, ar0, alm, arm, al1, ar1 = area_l, area_r, area_l, area_r, area_l, area_r
    if tau > 0.0:
        al1, ar1 = start_l, start_r  # the areas at the first stage (t_k)
    for i in range(substeps):
        f0 = i / substeps
        fm = (i + 0.5) / substeps
        f1 = (i + 1.0) / substeps
        if tau > 0.0:
            al0, ar0 = al1, ar1
            decay = math.exp(-(fm * period) / tau)
            alm, arm = lagged_area(area_l, start_l, decay), lagged_area(area_r, start_r, decay)
            decay = math.exp(-(f1 * period) / tau)
            al1, ar1 = lagged_area(area_l, start_l, decay), lagged_area(area_r, start_r, decay)
        derivative_into(y, al0, ar0, road0_l + f0 * dl, road0_r + f0 * dr, c, k1)
        for j in range(N_STATE):
            tmp[j] = y[j] + 0.5 * h * k1[j]
        derivative_into(tmp, alm, arm, road0_l + fm * dl, road0_r + fm * dr, c, k2)
        for j in range(N_STATE):
            tmp[j] = y[j] + 0.5 * h * k2[j]
        derivative_into(tmp, alm, arm, road0_l + fm * dl, road0_r + fm * dr, c, k3)
        for j in range(N_STATE):
            tmp[j] = y[j] + h * k3[j]
        derivative_into(tmp, al1, ar1, road0_l + f1 * dl, road0_r + f1 * dr, c, k4)
        for j in range(N_STATE):
            y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit(cache=True, error_model="numpy")
def rk4_period(
    x: np.ndarray,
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
    """Advance ``x`` over one control period with held areas (an ideal valve); returns a new array."""
    y = x.copy()
    rk4_into(y, area_l, area_r, area_l, area_r, 0.0, road0_l, road0_r, road1_l, road1_r, period, substeps, c)
    return y


@dataclass(frozen=True)
class Equilibrium:
    """Static equilibrium in absolute coordinates (docs/model.md 3)."""

    wheel_z_m: float  # both wheels (tire deflected by the static load)
    body_z_m: float
    compression_m: float  # s at equilibrium (nonzero: P0 (A1 - A2) != m_b g / 2)
    pressure_pa: float


def static_equilibrium(params: Params) -> Equilibrium:
    """Exact static equilibrium on a flat road with zero velocities.

    Symmetry gives s_l = s_r = s, so both gas volumes are V0 - (A1 - A2) s in either
    topology and each strut carries m_b g / 2 with P (A1 - A2): closed form, no solver.
    """
    v = params.vehicle
    net_area = params.bore_area - params.annulus_area
    gas = params.gas
    try:
        p_eq = v.body_mass * v.gravity / (2.0 * net_area)
        vol_eq = gas.gas_volume * (gas.precharge_pressure / p_eq) ** (1.0 / gas.polytropic_exponent)
        s_eq = (gas.gas_volume - vol_eq) / net_area
        z_w = -(v.wheel_mass + 0.5 * v.body_mass) * v.gravity / v.tire_stiffness
    except (ZeroDivisionError, OverflowError):
        p_eq = s_eq = z_w = math.nan
    if not all(math.isfinite(x) for x in (p_eq, s_eq, z_w)):
        raise ConfigError(
            "vehicle, strut, gas: the parameters give no finite static equilibrium "
            "(values many orders of magnitude away from the shipped config?)"
        )
    return Equilibrium(wheel_z_m=z_w, body_z_m=z_w - s_eq, compression_m=s_eq, pressure_pa=p_eq)


class Plant:
    """The nonlinear half-vehicle model built from :class:`Params`.

    All public methods take and return equilibrium coordinates; road heights are absolute.
    """

    def __init__(self, params: Params) -> None:
        self.params = params
        self.eq = static_equilibrium(params)
        c = hy.pack_constants(params)
        c[S_EQ], c[ZW_EQ], c[ZB_EQ] = self.eq.compression_m, self.eq.wheel_z_m, self.eq.body_z_m
        self.c = c
        self.period_s = params.control_period_s
        self.substeps = params.sim.substeps

    @property
    def absolute_offset(self) -> np.ndarray:
        """Absolute state of the static equilibrium (add to equilibrium coordinates)."""
        e = self.eq
        offset = np.zeros(N_STATE)
        offset[Z_LW] = offset[Z_RW] = e.wheel_z_m
        offset[Z_B] = e.body_z_m
        return offset

    def initial_state(self, condition: str | None = None) -> np.ndarray:
        """``equilibrium`` (zeros) or ``unloaded_tires`` (everything at absolute zero, the paper's drop)."""
        condition = condition or self.params.sim.initial_condition
        if condition == "equilibrium":
            return np.zeros(N_STATE)
        if condition == "unloaded_tires":
            return -self.absolute_offset
        raise ValueError(f"initial_condition: must be equilibrium or unloaded_tires (got {condition!r})")

    def derivative(self, x: np.ndarray, areas_m2: tuple[float, float], road_m: tuple[float, float]) -> np.ndarray:
        """dx/dt at state ``x`` with orifice areas (A_l, A_r) and road heights (z_lr, z_rr)."""
        out = np.empty(N_STATE)
        derivative_into(np.asarray(x, float), areas_m2[0], areas_m2[1], road_m[0], road_m[1], self.c, out)
        return out

    def derivative_with_damping(
        self, x: np.ndarray, damping_n: tuple[float, float], road_m: tuple[float, float]
    ) -> np.ndarray:
        """dx/dt with the damping forces (Fd_l, Fd_r) [N] given directly: an ideal actuator."""
        x = np.asarray(x, float)
        fs_l, fs_r = static_forces(x, self.c)
        out = np.empty(N_STATE)
        dynamics_into(x, fs_l + damping_n[0], fs_r + damping_n[1], road_m[0], road_m[1], self.c, out)
        return out

    def step(
        self,
        x: np.ndarray,
        areas_m2: tuple[float, float],
        road_start_m: tuple[float, float],
        road_end_m: tuple[float, float],
    ) -> np.ndarray:
        """State one control period later, the areas held and the road interpolated linearly."""
        return rk4_period(
            np.asarray(x, float),
            float(areas_m2[0]),
            float(areas_m2[1]),
            float(road_start_m[0]),
            float(road_start_m[1]),
            float(road_end_m[0]),
            float(road_end_m[1]),
            self.period_s,
            self.substeps,
            self.c,
        )

    def energy(self, x: np.ndarray, road_m: tuple[float, float] = (0.0, 0.0)) -> float:
        """Total mechanical energy [J] relative to the equilibrium: kinetic + gas + tires + gravity.

        Gas energy of one accumulator: P V / (n - 1) (adiabatic internal energy); valid
        inside the stroke limits and above the gas floor volume.
        """
        v = self.params.vehicle
        c = self.c
        xa = np.asarray(x, float) + self.absolute_offset
        kinetic = 0.5 * v.wheel_mass * (xa[DZ_LW] ** 2 + xa[DZ_RW] ** 2)
        kinetic += 0.5 * v.body_mass * xa[DZ_B] ** 2 + 0.5 * v.roll_inertia * xa[DTHETA] ** 2
        e_l, e_r, _, _ = strut_kinematics(np.asarray(x, float), c)
        vol_l, vol_r = hy.gas_volumes(e_l + c[S_EQ], e_r + c[S_EQ], c)
        n = c[N_POLY]
        gas = sum(c[P0] * c[V0] ** n * vol ** (1.0 - n) / (n - 1.0) for vol in (vol_l, vol_r))
        # Each accumulator works on the bore of one strut and the annulus of the other;
        # the gas energy above already accounts for both (forces are -dE/ds).
        stops = sum(
            0.5 * c[K_STOP] * max(abs(e) - c[STROKE], 0.0) ** 2 for e in (e_l, e_r)
        )
        deflections = [road_m[0] - xa[Z_LW], road_m[1] - xa[Z_RW]]
        if v.tire_contact == "unilateral":
            deflections = [max(d, 0.0) for d in deflections]
        tires = 0.5 * v.tire_stiffness * sum(d**2 for d in deflections)
        gravity = v.gravity * (v.wheel_mass * (xa[Z_LW] + xa[Z_RW]) + v.body_mass * xa[Z_B])
        return kinetic + gas + stops + tires + gravity


def roll_stiffness(params: Params, angle_rad: float = 1e-4) -> float:
    """Static roll stiffness of the struts [N m/rad] by central difference of the roll moment.

    Wheels held at equilibrium, the body rolled by +-``angle_rad``: moment a (Fs_l - Fs_r).
    """
    plant = Plant(params)
    moments = []
    for sign in (1.0, -1.0):
        x = np.zeros(N_STATE)
        x[THETA] = sign * angle_rad
        fs_l, fs_r = static_forces(x, plant.c)
        moments.append(params.vehicle.half_track * (fs_l - fs_r))
    return -(moments[0] - moments[1]) / (2.0 * angle_rad)


__all__ = [
    "N_STATE",
    "STATE_NAMES",
    "Equilibrium",
    "Plant",
    "derivative_into",
    "dynamics_into",
    "lagged_area",
    "rk4_into",
    "rk4_period",
    "roll_stiffness",
    "static_equilibrium",
    "static_forces",
    "strut_forces",
    "strut_kinematics",
    "u_of",
    "u_pair",
]
