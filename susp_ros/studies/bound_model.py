"""The plant as the engine integrates it, in CasADi: the model of the optimal command sequence.

Everything :mod:`susp_ros.model.plant` and :mod:`susp_ros.engine.stepper` do in one control
period, as symbolic expressions (docs/model.md 2, 3, 10): the connected (or independent) gas
springs with their linear continuation below the floor volume, the end stops, the orifice and
check-valve flow with the pipes (constant friction factor), the tire (linear, or unilateral), the
valve's first-order lag evaluated exactly at each RK4 stage time, and ``sim.substeps`` classical
RK4 steps per period with the road interpolated linearly, plus the row's outputs at t_k and the
ISO 2631-1 Wk filter of :func:`susp_ros.model.metrics.wk_filter` (the same second-order sections
in scipy's direct form II transposed, from rest), so a sequence's cost is the metric itself.

Where the engine's functions have a kink, the model has a smooth twin (:class:`Smoothing`), so an
optimiser's derivatives exist: ``|s_dot|`` in the orifice law ``k s_dot |s_dot|`` is
``sqrt(s_dot^2 + eps_v^2)``; the check valve's switch ``H(s_dot)`` is a logistic of width
``eps_v``; the unilateral tire's ``max(0, load)`` is ``(z + sqrt(z^2 + eps^2)) / 2``. The end stops
keep their kink by default (a 5e7 N/m stop turns any smoothing width into a large force error;
the bound's travel constraint keeps the struts off them): ``Smoothing.stroke_m`` > 0 smooths them
the same way. With every width 0 the expressions are the engine's own (tested at random
states); the defaults move a damping force by less than 0.5 N and a unilateral tire's force by
less than 5 N (within 10 N of lift-off).

``valve.friction_model: reynolds`` (a friction factor with a jump at Re = 2300) has no smooth twin
here: :class:`BoundModel` refuses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from susp_ros.errors import InputError
from susp_ros.model import hydraulics as hy
from susp_ros.model.layout import DTHETA, DZ_B, DZ_LW, DZ_RW, N_STATE, THETA, Z_B, Z_LW, Z_RW
from susp_ros.model.metrics import wk_filter
from susp_ros.model.params import Params
from susp_ros.model.plant import Plant

__all__ = ["OUTPUTS", "BoundModel", "Smoothing"]

#: The outputs of one period at t_k (:meth:`BoundModel.period_function`), in this order: the
#: Wk-weighted body acceleration [m/s^2], the body acceleration [m/s^2], the dynamic tire loads
#: K_t (z_r - z_w) (left, right; cut at minus the static load with the unilateral tire) [N], the
#: strut compressions from equilibrium (left, right) [m].
OUTPUTS = ("wk_acc", "ddz_b", "tire_l", "tire_r", "s_l", "s_r")
N_OUT = len(OUTPUTS)


@dataclass(frozen=True)
class Smoothing:
    """Widths of the smooth twins of the engine's kinks (module docstring); 0 = the engine's own."""

    #: strut rate [m/s] of ``|s_dot|`` and of the check valve's switch
    rate_m_s: float = 3e-4
    #: stroke [m] of the end stops' onset (0: the engine's kink)
    stroke_m: float = 0.0
    #: tire load [N] of the unilateral tire's lift-off
    tire_n: float = 10.0


def _pos(z, eps: float):
    """max(0, z), smooth of width ``eps`` (exact at eps = 0)."""
    if eps == 0.0:
        return ca.fmax(z, 0.0)
    return 0.5 * (z + ca.sqrt(z * z + eps * eps))


def _abs(z, eps: float):
    if eps == 0.0:
        return ca.fabs(z)
    return ca.sqrt(z * z + eps * eps)


class BoundModel:
    """The plant of ``params`` as CasADi expressions (equilibrium coordinates, road heights absolute).

    Raises
    ------
    InputError
        ``valve.friction_model: reynolds`` (no smooth twin, module docstring).
    """

    def __init__(self, params: Params, smoothing: Smoothing | None = None) -> None:
        if params.valve.friction_model != "constant":
            raise InputError(
                f"valve.friction_model: {params.valve.friction_model!r} has no smooth model for the optimiser "
                "(bound takes the constant friction factor)"
            )
        self.params = params
        self.smoothing = smoothing or Smoothing()
        plant = Plant(params)
        self.plant = plant
        self.c = plant.c
        self.period_s = plant.period_s
        self.substeps = plant.substeps
        self.tau_s = float(params.valve.time_constant)
        self.lag = self.tau_s > 0.0
        #: carried state: x, then (with a valve lag) the applied areas, then the Wk filter's states
        self.n_wk = 8
        self.n_mech = N_STATE + (2 if self.lag else 0)
        self.n_carried = self.n_mech + self.n_wk
        self.sos = wk_filter(1.0 / self.period_s)

    # -- forces and the right-hand side -------------------------------------------------------

    def strut_forces(self, x, area_l, area_r):
        """(P_l, P_r, Fs_l, Fs_r, Fd_l, Fd_r) as :func:`susp_ros.model.plant.strut_forces` [Pa, N]."""
        c, sm = self.c, self.smoothing
        a = c[hy.A_HALF]
        e_l = x[Z_LW] - x[Z_B] - a * x[THETA]
        e_r = x[Z_RW] - x[Z_B] + a * x[THETA]
        sd_l = x[DZ_LW] - x[DZ_B] - a * x[DTHETA]
        sd_r = x[DZ_RW] - x[DZ_B] + a * x[DTHETA]
        s_l, s_r = e_l + c[hy.S_EQ], e_r + c[hy.S_EQ]
        a1, a2 = c[hy.A1], c[hy.A2]
        if c[hy.CONNECTED] > 0.5:
            v_l, v_r = c[hy.V0] - a1 * s_l + a2 * s_r, c[hy.V0] - a1 * s_r + a2 * s_l
        else:
            v_l, v_r = c[hy.V0] - (a1 - a2) * s_l, c[hy.V0] - (a1 - a2) * s_r
        p_l, p_r = self._gas_pressure(v_l), self._gas_pressure(v_r)
        if c[hy.CONNECTED] > 0.5:
            fs_l, fs_r = p_l * a1 - p_r * a2, p_r * a1 - p_l * a2
        else:
            fs_l, fs_r = p_l * (a1 - a2), p_r * (a1 - a2)
        fs_l = fs_l + self._end_stop(e_l)
        fs_r = fs_r + self._end_stop(e_r)
        fd_l = self._damping(area_l, sd_l, sm.rate_m_s)
        fd_r = self._damping(area_r, sd_r, sm.rate_m_s)
        return p_l, p_r, fs_l, fs_r, fd_l, fd_r

    def _gas_pressure(self, volume):
        c = self.c
        vf, n = c[hy.V_FLOOR], c[hy.N_POLY]
        pf = c[hy.P0] * (c[hy.V0] / vf) ** n
        above = c[hy.P0] * (c[hy.V0] / ca.fmax(volume, vf)) ** n
        return ca.if_else(volume >= vf, above, pf + n * pf / vf * (vf - volume))

    def _end_stop(self, e):
        c, eps = self.c, self.smoothing.stroke_m
        return c[hy.K_STOP] * (_pos(e - c[hy.STROKE], eps) - _pos(-e - c[hy.STROKE], eps))

    def _damping(self, area, sd, eps: float):
        c = self.c
        k_pipe = c[hy.LAMBDA] * (c[hy.PIPE1] + c[hy.PIPE2])
        if eps == 0.0:
            check = ca.if_else(sd > 0.0, 1.0, 0.0)
        else:
            check = 0.5 * (1.0 + ca.tanh(sd / eps))
        open_area = c[hy.C_Z] * area + c[hy.C_D] * c[hy.A_D] * check
        k = k_pipe + 0.5 * c[hy.RHO] * c[hy.A2] ** 3 / open_area**2
        return k * sd * _abs(sd, eps)

    def tire_forces(self, x, z_lr, z_rr):
        """Total tire loads, static included, K_t (z_r - z_w) in absolute heights [N] (left, right), and
        the forces the tires push with (with the unilateral tire cut, smoothly, where the load would pull)."""
        c = self.c
        zw = c[hy.ZW_EQ]
        tire_l = c[hy.K_T] * (z_lr - (x[Z_LW] + zw))
        tire_r = c[hy.K_T] * (z_rr - (x[Z_RW] + zw))
        if c[hy.TIRE_UNILATERAL] > 0.5:
            eps = self.smoothing.tire_n
            return tire_l, tire_r, _pos(tire_l, eps), _pos(tire_r, eps)
        return tire_l, tire_r, tire_l, tire_r

    def derivative(self, x, area_l, area_r, z_lr, z_rr):
        """dx/dt (an 8-vector) as :func:`susp_ros.model.plant.derivative_into`."""
        c = self.c
        _, _, fs_l, fs_r, fd_l, fd_r = self.strut_forces(x, area_l, area_r)
        f_l, f_r = fs_l + fd_l, fs_r + fd_r
        _, _, push_l, push_r = self.tire_forces(x, z_lr, z_rr)
        m_w, g = c[hy.M_W], c[hy.G]
        return ca.vertcat(
            x[DZ_LW], (push_l - f_l) / m_w - g,
            x[DZ_RW], (push_r - f_r) / m_w - g,
            x[DZ_B], (f_l + f_r) / c[hy.M_B] - g,
            x[DTHETA], c[hy.A_HALF] * (f_l - f_r) / c[hy.J_ROLL],
        )

    # -- one control period -------------------------------------------------------------------

    def _wk_step(self, w, acc):
        """(w_next, y): the cascade of :attr:`sos` in direct form II transposed, one sample."""
        nxt = []
        y = acc
        for i, (b0, b1, b2, _, a1, a2) in enumerate(self.sos):
            z1, z2 = w[2 * i], w[2 * i + 1]
            out = b0 * y + z1
            nxt += [b1 * y - a1 * out + z2, b2 * y - a2 * out]
            y = out
        return ca.vertcat(*nxt), y

    def _outputs(self, s, have_l, have_r, r0):
        x = s[:N_STATE]
        dx = self.derivative(x, have_l, have_r, r0[0], r0[1])
        acc = dx[DZ_B]
        w_next, y = self._wk_step(s[self.n_mech:], acc)
        load_l, load_r, push_l, push_r = self.tire_forces(x, r0[0], r0[1])  # total loads
        static = self.params.static_tire_load_n
        # the dynamic loads; with the unilateral tire the metric's cut at minus the static load
        tire_l, tire_r = (push_l - static, push_r - static) if self.c[hy.TIRE_UNILATERAL] > 0.5 else (
            load_l - static, load_r - static)
        a = self.c[hy.A_HALF]
        e_l = x[Z_LW] - x[Z_B] - a * x[THETA]
        e_r = x[Z_RW] - x[Z_B] + a * x[THETA]
        return ca.vertcat(y, acc, tire_l, tire_r, e_l, e_r), w_next

    def mech_step(self, x, u, start, r0, r1, substeps: int) -> list:
        """One control period of the mechanics and the valve, as the engine's stepper takes it:
        ``substeps`` RK4 steps from ``x`` under the commanded areas ``u`` (2) [m^2], the areas at
        each stage the valve lag's exact value from ``start`` (the areas at t_k; ``u`` without a
        lag), the road linear from ``r0`` to ``r1``. Returns ``[x_next]``, with the areas at t_k+1
        appended when the valve lags."""
        period, m = self.period_s, int(substeps)
        h = period / m
        dr = r1 - r0

        def areas_at(frac):
            if not self.lag:
                return u[0], u[1]
            decay = float(np.exp(-(frac * period) / self.tau_s))
            return u[0] + (start[0] - u[0]) * decay, u[1] + (start[1] - u[1]) * decay

        y = x
        for i in range(m):
            f0, fm, f1 = i / m, (i + 0.5) / m, (i + 1.0) / m
            a0, am, a1 = areas_at(f0), areas_at(fm), areas_at(f1)
            k1 = self.derivative(y, a0[0], a0[1], r0[0] + f0 * dr[0], r0[1] + f0 * dr[1])
            k2 = self.derivative(y + 0.5 * h * k1, am[0], am[1], r0[0] + fm * dr[0], r0[1] + fm * dr[1])
            k3 = self.derivative(y + 0.5 * h * k2, am[0], am[1], r0[0] + fm * dr[0], r0[1] + fm * dr[1])
            k4 = self.derivative(y + h * k3, a1[0], a1[1], r0[0] + f1 * dr[0], r0[1] + f1 * dr[1])
            y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        parts = [y]
        if self.lag:
            decay = float(np.exp(-period / self.tau_s))
            parts.append(u + (start - u) * decay)
        return parts

    def period_function(self) -> ca.Function:
        """``F(s_k, u_k, r_k, r_k+1) -> (s_k+1, out_k)``: one period from carried state ``s_k``
        (:attr:`n_carried`: x, the applied areas with a lag, the Wk states) under the commanded areas
        ``u_k`` (2) [m^2], the road heights (2 each, absolute) at t_k and t_k+1; ``out_k`` the row's
        :data:`OUTPUTS` at t_k (from the areas the valve has at t_k)."""
        s = ca.SX.sym("s", self.n_carried)
        u = ca.SX.sym("u", 2)
        r0 = ca.SX.sym("r0", 2)
        r1 = ca.SX.sym("r1", 2)
        x = s[:N_STATE]
        start = s[N_STATE:N_STATE + 2] if self.lag else u  # the areas the valve has at t_k
        out, w_next = self._outputs(s, start[0], start[1], r0)
        parts = self.mech_step(x, u, start, r0, r1, self.substeps)
        parts.append(w_next)
        return ca.Function("period", [s, u, r0, r1], [ca.vertcat(*parts), out], ["s", "u", "r0", "r1"],
                           ["s_next", "out"])

    def output_function(self) -> ca.Function:
        """``O(s_k, u_k, r_k) -> out_k``: the last row's outputs (no step)."""
        s = ca.SX.sym("s", self.n_carried)
        u = ca.SX.sym("u", 2)
        r0 = ca.SX.sym("r0", 2)
        have = s[N_STATE:N_STATE + 2] if self.lag else u
        out, _ = self._outputs(s, have[0], have[1], r0)
        return ca.Function("outputs", [s, u, r0], [out])

    def derivative_function(self) -> ca.Function:
        """``f(x, area_l, area_r, z_lr, z_rr) -> dx/dt``, numeric (for tests and checks)."""
        x = ca.SX.sym("x", N_STATE)
        al, ar, zl, zr = (ca.SX.sym(n) for n in ("al", "ar", "zl", "zr"))
        return ca.Function("f", [x, al, ar, zl, zr], [self.derivative(x, al, ar, zl, zr)])
