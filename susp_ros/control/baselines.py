"""Baseline semiactive controllers a user compares against.

Each turns a desired damping force per strut into an orifice area through the
same inverter and limits as the paper's controller (MODEL.md 6), so the
comparison is between control laws, not actuators.

Sign conventions: a positive damping force Fd pushes the body up and the wheel
down, s_dot > 0 is compression; the damper can only give Fd s_dot >= 0.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..core.params import Params
from ..core.plant import N_STATE, Plant, static_forces, strut_kinematics
from .base import Controller


def _body_point_velocities(x: np.ndarray, a: float) -> tuple[float, float]:
    """Absolute vertical velocities of the body at the left and right strut [m/s]."""
    return x[5] + a * x[7], x[5] - a * x[7]


class SkyhookController(Controller):
    """Continuous skyhook: Fd = -c_sky * (body velocity at the strut), clipped."""

    name = "skyhook"

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        c_sky = self.params.control.skyhook_gain
        vl, vr = _body_point_velocities(x, self.params.vehicle.half_track)
        return -c_sky * vl, -c_sky * vr

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        fl, fr = self.desired_forces(x)
        _, _, sd_l, sd_r = strut_kinematics(x, self.c)
        return self.area_for_force(fl, sd_l), self.area_for_force(fr, sd_r)


class GroundhookController(SkyhookController):
    """Groundhook: the wheel is damped to the ground, Fd = c_gnd * (wheel velocity), clipped."""

    name = "groundhook"

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        c_gnd = self.params.control.groundhook_gain
        return c_gnd * x[1], c_gnd * x[3]


class HybridController(SkyhookController):
    """alpha * skyhook + (1 - alpha) * groundhook force, clipped."""

    name = "hybrid"

    def desired_forces(self, x: np.ndarray) -> tuple[float, float]:
        alpha = self.params.control.hybrid_alpha
        sl, sr = SkyhookController.desired_forces(self, x)
        gl, gr = GroundhookController.desired_forces(self, x)
        return alpha * sl + (1 - alpha) * gl, alpha * sr + (1 - alpha) * gr


def physical_linear_model(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the plant linearized at equilibrium with the damping forces as inputs.

    Spring stiffness from a central difference of the spring forces (connection
    included); no damping in A: the damper force is the input (Fd_l, Fd_r).
    """
    p = plant.params.vehicle
    A = np.zeros((N_STATE, N_STATE))
    for i in (0, 2, 4, 6):
        A[i, i + 1] = 1.0
    h = 1e-6
    for j in (0, 2, 4, 6):  # position states only: spring forces depend on them
        xp = np.zeros(N_STATE)
        xm = np.zeros(N_STATE)
        xp[j], xm[j] = h, -h
        dfl = (static_forces(xp, plant.c)[0] - static_forces(xm, plant.c)[0]) / (2 * h)
        dfr = (static_forces(xp, plant.c)[1] - static_forces(xm, plant.c)[1]) / (2 * h)
        A[1, j] += -dfl / p.wheel_mass
        A[3, j] += -dfr / p.wheel_mass
        A[5, j] += (dfl + dfr) / p.body_mass
        A[7, j] += p.half_track * (dfl - dfr) / p.roll_inertia
    A[1, 0] -= p.tire_stiffness / p.wheel_mass
    A[3, 2] -= p.tire_stiffness / p.wheel_mass
    B = np.zeros((N_STATE, 2))
    B[1, 0] = -1.0 / p.wheel_mass
    B[3, 1] = -1.0 / p.wheel_mass
    B[5] = [1.0 / p.body_mass, 1.0 / p.body_mass]
    B[7] = [p.half_track / p.roll_inertia, -p.half_track / p.roll_inertia]
    return A, B


class ClippedLqrController(Controller):
    """LQR force law on the physically linearized plant, clipped to the damper's reach.

    Cost: the same five outputs as the paper's LQR (body heave, roll, mean deflection,
    wheel accelerations) plus body heave and roll accelerations, weighted by ``q``
    and ``r`` scaled to forces; solved with scipy's CARE.
    """

    name = "clipped_lqr"

    def __init__(self, params: Params, plant: Plant | None = None) -> None:
        super().__init__(params, plant)
        A, B = physical_linear_model(self.plant)
        v = params.vehicle
        # Outputs y = Cx + Du: z_b, theta, mean deflection, z_b'', theta''.
        C = np.zeros((5, N_STATE))
        C[0, 4] = 1.0
        C[1, 6] = 1.0
        C[2, [0, 2, 4]] = [0.5, 0.5, -1.0]
        C[3] = A[5]
        C[4] = A[7]
        D = np.zeros((5, 2))
        D[3] = B[5]
        D[4] = B[7]
        q = np.diag(params.control.q)
        # r weighs nu (accelerations) in the paper; here it weighs forces: scale by 1/m_b^2.
        r = np.diag(params.control.r) / v.body_mass**2
        Q = C.T @ q @ C + params.control.epsilon * np.eye(N_STATE)
        R = r + D.T @ q @ D
        N = C.T @ q @ D
        P = scipy.linalg.solve_continuous_are(A, B, 0.5 * (Q + Q.T), 0.5 * (R + R.T), s=N)
        self.gain = np.linalg.solve(0.5 * (R + R.T), B.T @ P + N.T)

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        fl, fr = -self.gain @ x
        _, _, sd_l, sd_r = strut_kinematics(x, self.c)
        return self.area_for_force(fl, sd_l), self.area_for_force(fr, sd_r)
