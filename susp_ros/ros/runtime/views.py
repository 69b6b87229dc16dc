"""What the plant sends each period, as (topic, CDR bytes): the state group and the applied group.

Pure (no rclpy): the plant node publishes what these return, in this order. The state group
of t_k goes out first (joint_states leads it: the controller acts on it, so it works while the
rest goes out); the applied group of t_k follows once the command for t_k is applied.

Views at a telemetry rate (realtime): with ``every`` = n > 1, view number i (0..6: clock,
body odom, the two accumulator pressures, body accel, struts, applied orifice) goes out in the
periods k with k % n == i % n, so that a tick costs one extra publish instead of a burst of
seven every n-th; joint_states goes out every period, and the last row (k = n_steps) sends
everything.
"""

from __future__ import annotations

import numpy as np

from susp_ros.model import layout as L
from susp_ros.model.plant import static_forces, strut_forces
from susp_ros.ros.runtime import cdr
from susp_ros.wire import topics as tp
from susp_ros.wire.markers import VehicleFrame

Views = list[tuple[tp.Topic, bytes]]


class PlantViews:
    """The per-period messages of a plant with model constants ``c`` (``Plant.c``)."""

    def __init__(self, c: np.ndarray, period_ns: int, n_steps: int, half_track_m: float,
                 nominal_area_m2: float, every: int = 1) -> None:
        if every < 1:
            raise ValueError(f"every must be >= 1 (got {every})")
        self.c, self.period_ns, self.n_steps, self.every = c, period_ns, n_steps, every
        self.half_track_m, self.nominal_area_m2 = half_track_m, nominal_area_m2

    def due(self, k: int, view: int) -> bool:
        """Whether view number ``view`` (0..6) goes out in period k."""
        n = self.every
        return n == 1 or k == self.n_steps or k % n == view % n

    def state_group(self, k: int, x: np.ndarray) -> Views:
        """joint_states of x_k, then the due views of the state: /clock, body odom, pressures."""
        ns, c = k * self.period_ns, self.c
        fs_l, fs_r = static_forces(x, c)
        efforts = (-fs_l, -fs_r, fs_l + fs_r, self.half_track_m * (fs_l - fs_r))
        out = [(tp.JOINT_STATES, cdr.joint_states(ns, x, efforts))]
        if self.due(k, 0):
            out.append((tp.CLOCK, cdr.clock(ns)))
        if self.due(k, 1):
            out.append((tp.BODY_ODOM, cdr.odometry(ns, x)))
        left, right = self.due(k, 2), self.due(k, 3)
        if left or right:
            a = self.nominal_area_m2
            p_l, p_r = strut_forces(x, a, a, c)[:2]  # gas pressures depend on the state only
            if left:
                out.append((tp.ACCUMULATOR_LEFT, cdr.pressure(ns, p_l, "left")))
            if right:
                out.append((tp.ACCUMULATOR_RIGHT, cdr.pressure(ns, p_r, "right")))
        return out

    def applied_group(self, k: int, row: np.ndarray) -> Views:
        """The due views of period k's row (:mod:`susp_ros.model.layout`): body accel, struts, orifice."""
        ns, r = k * self.period_ns, row
        ds = (r[L.ROW_DS_L], r[L.ROW_DS_R])
        out = []
        if self.due(k, 4):
            out.append((tp.BODY_ACCEL, cdr.accel(ns, r[L.ROW_DDZ_B], r[L.ROW_DDTHETA])))
        if self.due(k, 5):
            out.append((tp.STRUTS, cdr.struts(ns, (r[L.ROW_S_L], r[L.ROW_S_R]), ds, (r[L.ROW_F_L], r[L.ROW_F_R]))))
        if self.due(k, 6):
            areas, u = (r[L.ROW_AREA_L], r[L.ROW_AREA_R]), (r[L.ROW_U1], r[L.ROW_U2])
            out.append((tp.ORIFICE_APPLIED, cdr.orifice(ns, areas, ds, u, fallback=r[L.ROW_FALLBACK] != 0.0)))
        return out


def row_frame(row: np.ndarray) -> VehicleFrame:
    """What the picture of ``/suspension/markers`` shows of a period's row: positions, road, areas."""
    x = row[L.ROW_STATE : L.ROW_STATE + L.N_STATE]
    return VehicleFrame(z_b=x[L.Z_B], theta=x[L.THETA], z_lw=x[L.Z_LW], z_rw=x[L.Z_RW], z_lr=row[L.ROW_Z_LR],
                        z_rr=row[L.ROW_Z_RR], area_l=row[L.ROW_AREA_L], area_r=row[L.ROW_AREA_R])
