"""Baseline semiactive controllers a user compares against.

Each turns a desired damping force per strut into an orifice area through the
same inverter and limits as the paper's controller (docs/model.md 6), so the
comparison is between control laws, not actuators.

Sign conventions: a positive damping force Fd pushes the body up and the wheel
down, s_dot > 0 is compression; the damper can only give Fd s_dot >= 0.

The force laws and the inverter are compiled kernels (:mod:`.kernels`), shared
with the compiled closed loop.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from susp_ros.control import kernels
from susp_ros.control.base import Controller
from susp_ros.control.lqr import WeightError, position_outputs
from susp_ros.model.layout import DTHETA, DZ_B, DZ_LW, DZ_RW, POSITION_RATES, Z_LW, Z_RW, slots
from susp_ros.model.params import Params
from susp_ros.model.plant import N_STATE, Plant, static_forces


class SkyhookController(Controller):
    """Continuous skyhook: Fd = -c_sky * (body velocity at the strut), clipped."""

    name = "skyhook"
    _kernel_kind = kernels.KIND_SKYHOOK

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        """Desired damping forces (Fd_l, Fd_r) [N]."""
        return kernels.skyhook_forces(np.asarray(x, dtype=float), self.c, self.kp)

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        fl, fr = self.desired_forces(x)
        return kernels.areas_for_forces(x, fl, fr, self.c, self.kp)


class GroundhookController(SkyhookController):
    """Groundhook: the wheel is damped to the ground, Fd = c_gnd * (wheel velocity), clipped."""

    name = "groundhook"
    _kernel_kind = kernels.KIND_GROUNDHOOK

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        """Desired damping forces (Fd_l, Fd_r) [N]."""
        return kernels.groundhook_forces(np.asarray(x, dtype=float), self.kp)


class HybridController(SkyhookController):
    """alpha * skyhook + (1 - alpha) * groundhook force, clipped."""

    name = "hybrid"
    _kernel_kind = kernels.KIND_HYBRID

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        """Desired damping forces (Fd_l, Fd_r) [N]."""
        return kernels.hybrid_forces(np.asarray(x, dtype=float), self.c, self.kp)


class MixedShAddController(Controller):
    """Mixed Sky-Hook and ADD (Savaresi and Spelta, 2007): a two-state damper per strut.

    With z', z'' the body velocity and acceleration at the strut's attachment point and
    z' - z_w' = -s_dot (s is compression, docs/model.md 1), the strut is hard (A_min) when

        (z''^2 - alpha^2 z'^2 <= 0 and z' (z' - z_w') > 0)  or  (z''^2 - alpha^2 z'^2 > 0 and z'' (z' - z_w') > 0)

    and soft (A_max) otherwise; alpha = ``control.shadd_alpha`` [rad/s]. The law is stateless:
    z'' is the plant's body acceleration at the current state with the passive damping
    (nominal areas), not the acceleration the previous command produced.
    """

    name = "shadd"
    _kernel_kind = kernels.KIND_SHADD

    def body_accelerations(self, x: np.ndarray) -> tuple[float, float]:
        """Body accelerations (left, right) [m/s^2] at the attachment points the law switches on."""
        return kernels.body_accelerations_passive(np.asarray(x, dtype=float), self.c, self.kp)

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        """The damping forces (Fd_l, Fd_r) [N] the law's areas give at ``x``."""
        return kernels.desired_forces(kernels.KIND_SHADD, np.asarray(x, dtype=float), self.c, self.kp,
                                      np.zeros((2, N_STATE)))

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        return kernels.shadd_areas(np.asarray(x, dtype=float), self.c, self.kp)


#: The inputs of :func:`physical_linear_model`: the damping forces, left and right [N].
FORCE_INPUTS = ("fd_l", "fd_r")
_F = slots(FORCE_INPUTS)


def physical_linear_model(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the plant linearized at equilibrium with the damping forces as inputs
    (states :data:`~susp_ros.model.layout.STATE_NAMES`, inputs :data:`FORCE_INPUTS`).

    Spring stiffness from a central difference of the spring forces (connection
    included); no damping in A: the damper force is the input (Fd_l, Fd_r).
    """
    p = plant.params.vehicle
    A = np.zeros((N_STATE, N_STATE))
    for pos, rate in POSITION_RATES:
        A[pos, rate] = 1.0
    h = 1e-6
    for j, _ in POSITION_RATES:  # position states only: spring forces depend on them
        xp = np.zeros(N_STATE)
        xm = np.zeros(N_STATE)
        xp[j], xm[j] = h, -h
        dfl = (static_forces(xp, plant.c)[0] - static_forces(xm, plant.c)[0]) / (2 * h)
        dfr = (static_forces(xp, plant.c)[1] - static_forces(xm, plant.c)[1]) / (2 * h)
        A[DZ_LW, j] += -dfl / p.wheel_mass
        A[DZ_RW, j] += -dfr / p.wheel_mass
        A[DZ_B, j] += (dfl + dfr) / p.body_mass
        A[DTHETA, j] += p.half_track * (dfl - dfr) / p.roll_inertia
    A[DZ_LW, Z_LW] -= p.tire_stiffness / p.wheel_mass
    A[DZ_RW, Z_RW] -= p.tire_stiffness / p.wheel_mass
    B = np.zeros((N_STATE, len(FORCE_INPUTS)))
    B[DZ_LW, _F["fd_l"]] = -1.0 / p.wheel_mass
    B[DZ_RW, _F["fd_r"]] = -1.0 / p.wheel_mass
    B[DZ_B, _F["fd_l"]] = B[DZ_B, _F["fd_r"]] = 1.0 / p.body_mass
    B[DTHETA, _F["fd_l"]], B[DTHETA, _F["fd_r"]] = p.half_track / p.roll_inertia, -p.half_track / p.roll_inertia
    return A, B


class ClippedLqrController(Controller):
    """LQR force law on the physically linearized plant, clipped to the damper's reach.

    Cost: the same five outputs as the paper's LQR (body heave, roll, mean deflection,
    wheel accelerations) plus body heave and roll accelerations, weighted by ``q``
    and ``r`` scaled to forces; solved with scipy's CARE.
    """

    name = "clipped_lqr"
    _kernel_kind = kernels.KIND_CLIPPED_LQR

    def __init__(self, params: Params, plant: Plant | None = None) -> None:
        super().__init__(params, plant)
        A, B = physical_linear_model(self.plant)
        v = params.vehicle
        # Outputs y = Cx + Du: z_b, theta, mean deflection (the paper's LQR's), then z_b'', theta''.
        C = np.vstack([position_outputs(), A[DZ_B], A[DTHETA]])
        D = np.vstack([np.zeros((3, len(FORCE_INPUTS))), B[DZ_B], B[DTHETA]])
        q = np.diag(params.control.q)
        # r weighs nu (accelerations) in the paper; here it weighs forces: scale by 1/m_b^2.
        r = np.diag(params.control.r) / v.body_mass**2
        Q = C.T @ q @ C + params.control.epsilon * np.eye(N_STATE)
        R = r + D.T @ q @ D
        N = C.T @ q @ D
        try:
            P = scipy.linalg.solve_continuous_are(A, B, 0.5 * (Q + Q.T), 0.5 * (R + R.T), s=N)
            gain = np.linalg.solve(0.5 * (R + R.T), B.T @ P + N.T)
        except (ValueError, np.linalg.LinAlgError) as exc:  # scipy's words for "no solution"
            raise WeightError(
                f"clipped_lqr: weights control.q={list(params.control.q)}, control.r={list(params.control.r)}: "
                f"Riccati equation not solvable for these parameters ({str(exc).splitlines()[0] or type(exc).__name__})"
            ) from None
        if not np.all(np.isfinite(gain)):
            raise WeightError("clipped_lqr: the Riccati gain is not finite for these parameters")
        self.gain = np.ascontiguousarray(gain)

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        """Desired damping forces (Fd_l, Fd_r) = -K x [N]."""
        return kernels.state_feedback(np.asarray(x, dtype=float), self.gain)

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        fl, fr = self.desired_forces(x)
        return kernels.areas_for_forces(x, fl, fr, self.c, self.kp)
