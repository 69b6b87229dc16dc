"""The paper's controller: exact linearization (decoupling + inverter) with LQR.

Per control period (MODEL.md 4-6):

1. LQR on the linearized model: nu = -K x (nu1 = body heave acceleration, nu2 = roll acceleration).
2. Decoupling, per strut, as total force demands (A(x) is singular at s_dot = 0, never inverted):
   F_l* = (m_b (nu1 + g) + J nu2 / a) / 2,  F_r* = (m_b (nu1 + g) - J nu2 / a) / 2,
   Fd* = F* - Fs (spring and end-stop force, which the orifices cannot change).
3. Inverter: k* = Fd* / (s_dot |s_dot|), clipped to what the orifice range gives at s_dot,
   then the orifice area that produces it.
"""

from __future__ import annotations

import numpy as np

from ..core.params import Params
from ..core.plant import Plant, static_forces, strut_kinematics
from .base import Controller
from .lqr import lqr_gain


class FlLqrController(Controller):
    """Feedback linearization + LQR, commanding both orifice areas."""

    name = "fl_lqr"

    def __init__(self, params: Params, plant: Plant | None = None, gain: np.ndarray | None = None) -> None:
        super().__init__(params, plant)
        ctl = params.control
        self.gain = lqr_gain(params, ctl.q, ctl.r, ctl.epsilon) if gain is None else np.asarray(gain, float)
        v = params.vehicle
        self._mb, self._j, self._a, self._g = v.body_mass, v.roll_inertia, v.half_track, v.gravity

    def set_weights(self, q, r, epsilon: float | None = None) -> None:
        """Recompute the gain for new weights; on a WeightError the old gain stays."""
        eps = self.params.control.epsilon if epsilon is None else epsilon
        self.gain = lqr_gain(self.params, q, r, eps)

    def virtual_inputs(self, x: np.ndarray) -> np.ndarray:
        """nu = -K x: demanded (z_b'', theta'') [m/s^2, rad/s^2]."""
        return -self.gain @ x

    def force_demand(self, x: np.ndarray) -> tuple[float, float]:
        """Damping forces (Fd_l*, Fd_r*) [N] that make z_b'' = nu1 and theta'' = nu2 exactly."""
        nu1, nu2 = self.virtual_inputs(x)
        heave = self._mb * (nu1 + self._g)
        roll = self._j * nu2 / self._a
        fs_l, fs_r = static_forces(x, self.c)
        return 0.5 * (heave + roll) - fs_l, 0.5 * (heave - roll) - fs_r

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        fd_l, fd_r = self.force_demand(x)
        _, _, sd_l, sd_r = strut_kinematics(x, self.c)
        return self.area_for_force(fd_l, sd_l), self.area_for_force(fd_r, sd_r)
