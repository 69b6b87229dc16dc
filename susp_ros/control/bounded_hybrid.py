"""Force-bounded hybrid damping: a tuned sky/groundhook force law with a bound on the strut force.

Per strut i (sigma = +1 left, -1 right), from the measured state only (no road, no clock):

    e, s_dot       strut compression from equilibrium and its rate
    v_b            z_b' + sigma a theta', body velocity at the strut
    v_w            wheel velocity
    s_dot_roll     (s_dot_l - s_dot_r) / 2, the anti-symmetric strut rate
    dFs            Fs - m_b g / 2, spring (and end-stop) force change from equilibrium

    F_lin = beta k(A_nominal, s_dot) s_dot |s_dot|      passive-like quadratic damping
          + c_rel s_dot + sigma c_rr s_dot_roll          linear relative damping, heave and roll modes
          - c_h z_b' - sigma c_r a theta'                skyhook, heave and roll separately
          + c_g v_w                                      groundhook
          + k_e e                                        deflection-dependent stiffening
    Fd*   = clip(dFs + F_lin, -F_reb, F_comp) - dFs     bound on the total dynamic strut force

The demand ``Fd*`` goes through the inverter. ``control.inverter: least_squares``
(default): the pair of forces both orifices can produce at their strut rates that misses
the demand's heave force and roll moment least (weighted by ``control.heave_priority``,
:func:`kernels.feasible_forces`; on the calibrated model (docs/calibration.md) this is what lets
the law meet every target), then the areas. ``per_strut``: each demand clipped on its own
(docs/model.md 6, :func:`kernels.area_for_force`). Either way dissipative by construction.

Why the bound: a bump impact is a short compression stroke in which the passive
orifice force is bell-shaped in time (it follows s_dot^2), so its peak sets the
peak body and roll accelerations while its area sets the stroke. Demanding a
hard orifice early in the stroke and then holding the strut's total force at
``F_comp`` makes the force profile flatter: the same impulse (hence no more
stroke) with a lower peak. The other terms set the ride between impacts.

The numbers come from the compiled kernel :func:`kernels.bounded_hybrid_forces`,
shared with the compiled closed loop. Parameters: ``control.bh_*`` in
``config/params.yaml``, set by ``python -m susp_ros.tune --controller bounded_hybrid``.
"""

from __future__ import annotations

import numpy as np

from susp_ros.control import kernels
from susp_ros.control.base import Controller

#: Search space of ``python -m susp_ros.tune --controller bounded_hybrid``: (config key, low, high), linear.
TUNING_SPACE: tuple[tuple[str, float, float], ...] = (
    ("control.bh_passive_scale", 0.0, 8.0),
    ("control.bh_relative_damping", -6.0e5, 5.0e5),
    ("control.bh_roll_relative_damping", -3.0e5, 3.0e5),
    ("control.bh_heave_skyhook", 0.0, 1.0e6),
    ("control.bh_roll_skyhook", 0.0, 4.0e5),
    ("control.bh_groundhook", 0.0, 3.0e5),
    ("control.bh_deflection_stiffness", -3.0e6, 5.0e6),
    ("control.bh_force_compression", 1.0e4, 1.5e5),
    ("control.bh_force_rebound", 1.0e4, 1.5e5),
)


class BoundedHybridController(Controller):
    """Tuned skyhook/groundhook/relative damping with deflection stiffening and a strut-force bound."""

    name = "bounded_hybrid"
    _kernel_kind = kernels.KIND_BOUNDED_HYBRID
    tuning_space = TUNING_SPACE

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        """Damping force demands (Fd_l*, Fd_r*) [N] before the inverter's limits."""
        return kernels.bounded_hybrid_forces(np.asarray(x, dtype=float), self.c, self.kp)

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        fl, fr = self.desired_forces(x)
        fl, fr = kernels.inverter_forces(self._kernel_kind, np.asarray(x, dtype=float), fl, fr, self.c, self.kp)
        return kernels.areas_for_forces(x, fl, fr, self.c, self.kp)
