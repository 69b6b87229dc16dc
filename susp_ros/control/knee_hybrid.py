"""Knee hybrid damping: a tuned sky/groundhook force law with knees and a bound on the strut force.

Per strut i (sigma = +1 left, -1 right), from the measured state only (no road, no clock)::

    e, s_dot       strut compression from equilibrium and its rate
    v_b            z_b' + sigma a theta', body velocity at the strut
    v_w            wheel velocity
    s_dot_roll     (s_dot_l - s_dot_r) / 2, the anti-symmetric strut rate
    dFs            Fs - m_b g / 2, spring (and end-stop) force change from equilibrium

    w     = sign(s_dot) max(0, |s_dot| - v_k)               strut rate beyond the rate knee
    mu    = (m_b / m_ref)^p                                  the load: gains hold for m_ref
    F_lin = beta k(A_nominal, s_dot) w |w|                   passive-like damping of fast strokes
          + mu (c_rel s_dot + sigma c_rr s_dot_roll          linear relative damping, heave and roll modes
                - c_h z_b' - sigma c_r a theta'              skyhook, heave and roll separately
                + c_g v_w                                    groundhook
                + k_e sign(e) max(0, |e| - e_k))             stiffening of deep strokes
    Fd*   = clip(dFs + F_lin, -mu F_reb, mu F_comp) - dFs    bound on the total dynamic strut force

The demand ``Fd*`` goes through the inverter. ``control.inverter: least_squares``
(default): the pair of forces both orifices can produce at their strut rates that misses
the demand's heave force and roll moment least (weighted by ``control.heave_priority``,
:func:`kernels.feasible_forces`), then the areas. ``per_strut``: each demand clipped on its own
(docs/model.md 6, :func:`kernels.area_for_force`). Either way dissipative by construction.

Why the knees: on a random road the strut rates and strokes of the ride are small and many, and
any hard setting they trigger shows up in the ISO 2631 weighted acceleration; a bump or a
pothole is a single large and fast stroke. Below the knees the law is a skyhook with a little
relative and ground damping (soft, comfortable); beyond them the passive-like and stiffening
terms come in and limit the stroke, and the force bound flattens the impact (:mod:`.bounded_hybrid`
says why). Why mu: a crane runs empty or loaded (9 to 15 t here); scaling the gains with the
body mass (``vehicle.body_mass``, which the controller reads like the rest of the model) to a
designed power p lets the law follow what the load does to the passive suspension it has to
beat (a heavier body sits on stiffer gas springs behind the same orifice). With both knees at 0
and mu = 1 the law is bounded_hybrid (:class:`~.bounded_hybrid.BoundedHybridController`: the same
kernel with its own values).

The numbers come from the compiled kernel :func:`kernels.knee_hybrid_forces`, shared with the
compiled closed loop. Parameters: ``control.kh_*`` in ``config/params.yaml``
(:data:`~susp_ros.model.params.HYBRID_TERMS`), designed by
``python -m susp_ros.tune --controller knee_hybrid --objective robust`` (docs/studies.md).
"""

from __future__ import annotations

import numpy as np

from susp_ros.control import kernels
from susp_ros.control.base import Controller

#: Search space of ``python -m susp_ros.tune --controller knee_hybrid``: (config key, low, high), linear.
TUNING_SPACE: tuple[tuple[str, float, float], ...] = (
    ("control.kh_passive_scale", 0.0, 8.0),
    ("control.kh_passive_knee", 0.0, 0.8),
    ("control.kh_relative_damping", -3.0e5, 2.0e5),
    ("control.kh_roll_relative_damping", -1.0e5, 3.0e5),
    ("control.kh_heave_skyhook", 0.0, 1.2e6),
    ("control.kh_roll_skyhook", 0.0, 4.0e5),
    ("control.kh_groundhook", 0.0, 3.0e5),
    ("control.kh_deflection_stiffness", 0.0, 5.0e6),
    ("control.kh_stroke_knee", 0.0, 0.06),
    ("control.kh_force_compression", 1.0e4, 1.5e5),
    ("control.kh_force_rebound", 1.0e4, 1.5e5),
    ("control.kh_mass_exponent", -2.0, 2.0),
)


class KneeHybridController(Controller):
    """Tuned skyhook/groundhook/relative damping with a rate knee on the passive-like term, a stroke
    knee on the stiffening, load-scaled gains and a strut-force bound; then the inverter."""

    name = "knee_hybrid"
    _kernel_kind = kernels.KIND_KNEE_HYBRID
    #: First slot of this law's block of ``kp`` (:func:`kernels.knee_hybrid_forces`).
    _law = kernels.KH
    tuning_space = TUNING_SPACE

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        """Damping force demands (Fd_l*, Fd_r*) [N] before the inverter's limits."""
        return kernels.knee_hybrid_forces(np.asarray(x, dtype=float), self.c, self.kp, self._law)

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        fl, fr = self.desired_forces(x)
        fl, fr = kernels.inverter_forces(self._kernel_kind, np.asarray(x, dtype=float), fl, fr, self.c, self.kp)
        return kernels.areas_for_forces(x, fl, fr, self.c, self.kp)
