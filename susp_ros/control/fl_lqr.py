"""The paper's controller: exact linearization (decoupling + inverter) with LQR.

Per control period (docs/model.md 4-6):

1. LQR on the linearized model: nu = -K x (nu1 = body heave acceleration, nu2 = roll acceleration).
2. Decoupling, per strut, as total force demands (A(x) is singular at s_dot = 0, never inverted):
   F_l* = (m_b (nu1 + g) + J nu2 / a) / 2,  F_r* = (m_b (nu1 + g) - J nu2 / a) / 2,
   Fd* = F* - Fs (spring and end-stop force, which the orifices cannot change).
3. Inverter. ``control.inverter: least_squares`` (default): from s_dot and [A_min, A_max]
   (check valve included), the interval of forces each damper can produce; the pair of forces
   in that box that misses the demanded body accelerations least (weighted least squares,
   ``control.heave_priority`` on heave, the rest on roll), then the areas that produce them.
   ``per_strut`` (the paper's): k* = Fd* / (s_dot |s_dot|) clipped per strut to what the orifice
   range gives at s_dot, which loses the decoupling whenever one strut saturates.

The numbers come from the compiled kernels of :mod:`.kernels`, shared with the
compiled closed loop.
"""

from __future__ import annotations

import numpy as np

from susp_ros.control import kernels
from susp_ros.control.base import Controller
from susp_ros.control.lqr import lqr_gain
from susp_ros.model.params import Params
from susp_ros.model.plant import Plant


class FlLqrController(Controller):
    """Feedback linearization + LQR, commanding both orifice areas."""

    name = "fl_lqr"
    _kernel_kind = kernels.KIND_FL_LQR

    def __init__(self, params: Params, plant: Plant | None = None, gain: np.ndarray | None = None) -> None:
        super().__init__(params, plant)
        ctl = params.control
        self.gain = lqr_gain(params, ctl.q, ctl.r, ctl.epsilon) if gain is None else np.asarray(gain, float)

    def set_weights(self, q, r, epsilon: float | None = None) -> None:
        """Recompute the gain for new weights; on a WeightError the old gain stays."""
        eps = self.params.control.epsilon if epsilon is None else epsilon
        self.gain = lqr_gain(self.params, q, r, eps)

    def virtual_inputs(self, x: np.ndarray) -> np.ndarray:
        """nu = -K x: demanded (z_b'', theta'') [m/s^2, rad/s^2]."""
        return np.array(kernels.state_feedback(np.asarray(x, dtype=float), self._gain_c()))

    def force_demand(self, x: np.ndarray) -> tuple[float, float]:
        """Damping forces (Fd_l*, Fd_r*) [N] that make z_b'' = nu1 and theta'' = nu2 exactly."""
        x = np.asarray(x, dtype=float)
        nu1, nu2 = self.virtual_inputs(x)
        return kernels.decoupling_demand(x, float(nu1), float(nu2), self.c)

    def feasible_forces(self, x: np.ndarray) -> tuple[float, float]:
        """The damping forces the inverter asks the orifices for (inside what they can produce
        with the least-squares inverter; the raw demand with the per-strut one)."""
        fd_l, fd_r = self.force_demand(x)
        return kernels.inverter_forces(self._kernel_kind, np.asarray(x, dtype=float), fd_l, fd_r, self.c, self.kp)

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        fd_l, fd_r = self.feasible_forces(x)
        return kernels.areas_for_forces(x, fd_l, fd_r, self.c, self.kp)

    def _gain_c(self) -> np.ndarray:
        # The kernels take a C-contiguous (2, 8) float64 array; set_weights and callers
        # may assign any array-like to ``gain``.
        g = self.gain
        if not (isinstance(g, np.ndarray) and g.dtype == np.float64 and g.flags.c_contiguous):
            g = np.ascontiguousarray(g, dtype=np.float64)
        return g
