"""The model and two control laws written again from docs/model.md, in plain Python floats.

Nothing here calls the package's kernels: only the parameter values come from ``Params``. The
loop tests run the engine's loops against :func:`closed_loop`, so that a wrong index, a
swapped sign or a loop that steps in the wrong order shows as a difference in the numbers
(the two implementations agree to round-off, about 1e-13 relative, on any CPU).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from susp_ros.model.params import Params


class IndependentModel:
    """docs/model.md 1-3 (state, connected hydropneumatics, equations of motion, static equilibrium),
    6 (skyhook demand, inverter) and 10 (RK4 with the areas held and the road linear per period)."""

    def __init__(self, params: Params) -> None:
        v, st, gas, va = params.vehicle, params.strut, params.gas, params.valve
        assert gas.topology == "connected" and va.friction_model == "constant"
        self.a, self.m_b, self.J, self.m_w, self.K_t, self.g = (
            v.half_track, v.body_mass, v.roll_inertia, v.wheel_mass, v.tire_stiffness, v.gravity)
        self.A1 = math.pi * st.bore**2 / 4.0
        self.A2 = math.pi * (st.bore**2 - st.rod**2) / 4.0
        self.P0, self.V0, self.n = gas.precharge_pressure, gas.gas_volume, gas.polytropic_exponent
        self.stroke, self.k_stop = st.stroke_limit, st.end_stop_stiffness
        self.rho, self.c_z, self.c_d, self.A_d = va.oil_density, va.orifice_cd, va.check_valve_cd, va.check_valve_area
        dg = va.pipe_diameter
        c1, c2 = st.bore**2 / dg**2, (st.bore**2 - st.rod**2) / dg**2
        lam, half_rho = va.friction_factor, 0.5 * va.oil_density
        self.k_pipe = lam * (va.pipe_length_1 / dg) * half_rho * c1**2 * self.A1 + lam * (
            va.pipe_length_2 / dg) * half_rho * c2**2 * self.A2
        self.a_min, self.a_max, self.a_nom = va.orifice_area_min, va.orifice_area_max, va.nominal_orifice_area
        self.threshold, self.c_sky = params.control.velocity_threshold, params.control.skyhook_gain
        self.period, self.substeps = 1.0 / params.sim.control_rate, params.sim.substeps
        # static equilibrium (docs/model.md 3): each strut carries m_b g / 2 with P (A1 - A2), V_l = V_r
        net = self.A1 - self.A2
        p_eq = self.m_b * self.g / (2.0 * net)
        self.s_eq = (self.V0 - self.V0 * (self.P0 / p_eq) ** (1.0 / self.n)) / net
        self.zw_eq = -(self.m_w + 0.5 * self.m_b) * self.g / self.K_t

    # -- docs/model.md 2 --------------------------------------------------------------------------

    def pressure(self, volume: float) -> float:
        return self.P0 * (self.V0 / volume) ** self.n

    def k(self, area: float, sd: float) -> float:
        """k(A_z, s_dot): pipes plus orifice, the check valve open for s_dot > 0."""
        open_area = self.c_z * area + (self.c_d * self.A_d if sd > 0.0 else 0.0)
        return self.k_pipe + 0.5 * self.rho * self.A2**3 / open_area**2

    def stop(self, e: float) -> float:
        return self.k_stop * (e - math.copysign(self.stroke, e)) if abs(e) > self.stroke else 0.0

    def struts(self, x: list[float], areas: tuple[float, float]) -> dict[str, float]:
        """Compressions from equilibrium and rates, pressures, total and damping forces."""
        z_lw, dz_lw, z_rw, dz_rw, z_b, dz_b, th, dth = x
        e_l, e_r = z_lw - (z_b + self.a * th), z_rw - (z_b - self.a * th)
        sd_l, sd_r = dz_lw - (dz_b + self.a * dth), dz_rw - (dz_b - self.a * dth)
        s_l, s_r = e_l + self.s_eq, e_r + self.s_eq
        p_l = self.pressure(self.V0 - self.A1 * s_l + self.A2 * s_r)
        p_r = self.pressure(self.V0 - self.A1 * s_r + self.A2 * s_l)
        fd_l = self.k(areas[0], sd_l) * sd_l * abs(sd_l)
        fd_r = self.k(areas[1], sd_r) * sd_r * abs(sd_r)
        f_l = p_l * self.A1 - p_r * self.A2 + self.stop(e_l) + fd_l
        f_r = p_r * self.A1 - p_l * self.A2 + self.stop(e_r) + fd_r
        return {"s_l": e_l, "s_r": e_r, "ds_l": sd_l, "ds_r": sd_r, "p_l": p_l, "p_r": p_r,
                "f_l": f_l, "f_r": f_r, "fd_l": fd_l, "fd_r": fd_r}

    # -- docs/model.md 3 --------------------------------------------------------------------------

    def derivative(self, x: list[float], areas: tuple[float, float], z_lr: float, z_rr: float) -> list[float]:
        st = self.struts(x, areas)
        f_l, f_r = st["f_l"], st["f_r"]
        zw = self.zw_eq
        return [
            x[1], (self.K_t * (z_lr - (x[0] + zw)) - f_l) / self.m_w - self.g,
            x[3], (self.K_t * (z_rr - (x[2] + zw)) - f_r) / self.m_w - self.g,
            x[5], (f_l + f_r) / self.m_b - self.g,
            x[7], self.a * (f_l - f_r) / self.J,
        ]

    def outputs(self, x: list[float], areas: tuple[float, float], z_lr: float, z_rr: float) -> dict[str, float]:
        """The row's quantities beyond the state, the command and the road (docs/model.md 1-3, 6)."""
        d = self.derivative(x, areas, z_lr, z_rr)
        out = self.struts(x, areas)
        out.update(ddz_lw=d[1], ddz_rw=d[3], ddz_b=d[5], ddtheta=d[7])
        out["u1"], out["u2"] = (self.u(areas[i], out[f"ds_{side}"]) for i, side in enumerate("lr"))
        return out

    # -- docs/model.md 10 ---------------------------------------------------------------------------

    def step(self, x: list[float], areas: tuple[float, float], road0: tuple, road1: tuple) -> list[float]:
        """One control period: ``substeps`` RK4 steps, areas held, road linear from road0 to road1."""
        h = self.period / self.substeps

        def road(f: float) -> tuple[float, float]:
            return road0[0] + f * (road1[0] - road0[0]), road0[1] + f * (road1[1] - road0[1])

        y = list(x)
        for i in range(self.substeps):
            f0, fm, f1 = i / self.substeps, (i + 0.5) / self.substeps, (i + 1.0) / self.substeps
            k1 = self.derivative(y, areas, *road(f0))
            k2 = self.derivative([a + 0.5 * h * b for a, b in zip(y, k1, strict=True)], areas, *road(fm))
            k3 = self.derivative([a + 0.5 * h * b for a, b in zip(y, k2, strict=True)], areas, *road(fm))
            k4 = self.derivative([a + h * b for a, b in zip(y, k3, strict=True)], areas, *road(f1))
            y = [a + h / 6.0 * (p + 2.0 * q + 2.0 * r + s) for a, p, q, r, s in zip(y, k1, k2, k3, k4, strict=True)]
        return y

    # -- docs/model.md 6: laws and inverter ---------------------------------------------------------

    def u(self, area: float, sd: float) -> float:
        """u = k sign(s_dot), 0 when s_dot = 0."""
        return 0.0 if sd == 0.0 else math.copysign(self.k(area, sd), sd)

    def area_for_force(self, force: float, sd: float) -> float:
        if abs(sd) < self.threshold:
            return self.a_nom
        k_star = force / (sd * abs(sd))
        k = min(max(k_star, self.k(self.a_max, sd)), self.k(self.a_min, sd))
        excess = k - self.k_pipe
        if excess <= 0.0:
            return self.a_max
        check = self.c_d * self.A_d if sd > 0.0 else 0.0
        area = (math.sqrt(0.5 * self.rho * self.A2**3 / excess) - check) / self.c_z
        return min(max(area, self.a_min), self.a_max)

    def passive(self, x: list[float]) -> tuple[float, float]:
        return self.a_nom, self.a_nom

    def skyhook(self, x: list[float]) -> tuple[float, float]:
        """Fd* = -c_sky (body velocity at the strut), through the inverter."""
        st = self.struts(x, (self.a_nom, self.a_nom))
        f_l = -self.c_sky * (x[5] + self.a * x[7])
        f_r = -self.c_sky * (x[5] - self.a * x[7])
        return self.area_for_force(f_l, st["ds_l"]), self.area_for_force(f_r, st["ds_r"])


STATE = ("z_lw", "dz_lw", "z_rw", "dz_rw", "z_b", "dz_b", "theta", "dtheta")


def closed_loop(model: IndependentModel, law: Callable, road, n_steps: int) -> dict[str, list[float]]:
    """Rows t_0 .. t_n of the closed loop: at t_k the law answers x_k, the row holds x_k and the
    outputs of those areas at t_k, then (but for the last row) one period takes x_k to x_k+1."""
    x = [0.0] * 8
    rows: dict[str, list[float]] = {}
    for k in range(n_steps + 1):
        t = k * model.period
        t1 = (k + 1) * model.period
        zl, zr = (float(v) for v in road.heights(t))
        areas = law(x)
        row = {"t": t, **dict(zip(STATE, x, strict=True)), "z_lr": zl, "z_rr": zr}
        row.update(area_l=areas[0], area_r=areas[1])
        row.update(model.outputs(x, areas, zl, zr))
        for key, value in row.items():
            rows.setdefault(key, []).append(value)
        if k < n_steps:
            x = model.step(x, areas, (zl, zr), tuple(float(v) for v in road.heights(t1)))
    return rows
