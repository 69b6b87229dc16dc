"""Force-bounded hybrid damping: the knee hybrid law (:mod:`.knee_hybrid`) with its knees off.

Both knees at 0 and mu = 1 (:data:`~susp_ros.model.params.KNEES_OFF`), so per strut, in the
notation of :mod:`.knee_hybrid`::

    F_lin = beta k(A_nominal, s_dot) s_dot |s_dot|      passive-like quadratic damping
          + c_rel s_dot + sigma c_rr s_dot_roll          linear relative damping, heave and roll modes
          - c_h z_b' - sigma c_r a theta'                skyhook, heave and roll separately
          + c_g v_w                                      groundhook
          + k_e e                                        deflection-dependent stiffening
    Fd*   = clip(dFs + F_lin, -F_reb, F_comp) - dFs     bound on the total dynamic strut force

then the same inverter (on the calibrated model, docs/calibration.md, the least-squares one is
what lets this law meet every target).

Why the bound: a bump impact is a short compression stroke in which the passive
orifice force is bell-shaped in time (it follows s_dot^2), so its peak sets the
peak body and roll accelerations while its area sets the stroke. Demanding a
hard orifice early in the stroke and then holding the strut's total force at
``F_comp`` makes the force profile flatter: the same impulse (hence no more
stroke) with a lower peak. The other terms set the ride between impacts.

The numbers come from the compiled kernel :func:`kernels.knee_hybrid_forces` on this law's block
of ``kp``, shared with the compiled closed loop. Parameters: ``control.bh_*`` in
``config/params.yaml`` (the terms of :data:`~susp_ros.model.params.HYBRID_TERMS` but the knees'),
set by ``python -m susp_ros.tune --controller bounded_hybrid``.
"""

from __future__ import annotations

from susp_ros.control import kernels
from susp_ros.control.knee_hybrid import KneeHybridController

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


class BoundedHybridController(KneeHybridController):
    """Tuned skyhook/groundhook/relative damping with deflection stiffening and a strut-force bound:
    :class:`KneeHybridController`'s kernel and inverter on this law's own values, knees off."""

    name = "bounded_hybrid"
    _kernel_kind = kernels.KIND_BOUNDED_HYBRID
    _law = kernels.BH
    tuning_space = TUNING_SPACE
