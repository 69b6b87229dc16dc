"""The command interface shared by every controller, and the passive suspension.

A controller takes the measured state (equilibrium coordinates, MODEL.md 1) and
returns a :class:`Command`: the two orifice areas to hold for the next control
period, and the paper's ``u1/u2 = k sign(s_dot)`` that they amount to at that
state (MODEL.md 6). Controllers keep no clock; the caller passes the state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import hydraulics as hy
from ..core.params import Params
from ..core.plant import Plant, strut_kinematics


@dataclass(frozen=True)
class Command:
    """Orifice command for one control period.

    Attributes
    ----------
    areas_m2 : (A_l, A_r) damping-orifice areas [m^2], within [A_min, A_max].
    u : (u1, u2) = k sign(s_dot) [N s^2/m^2], the paper's control variables.
    fallback : True when the controller returned the passive command (bad state).
    """

    areas_m2: tuple[float, float]
    u: tuple[float, float]
    fallback: bool = False


class Controller:
    """Base class: limits, the passive command, the NaN guard and the event count."""

    name = "base"

    def __init__(self, params: Params, plant: Plant | None = None) -> None:
        self.params = params
        self.plant = plant or Plant(params)
        self.c = self.plant.c
        va = params.valve
        self.area_min = va.orifice_area_min
        self.area_max = va.orifice_area_max
        self.area_nominal = va.nominal_orifice_area
        self.nonfinite_states = 0  # count of states with NaN/inf answered with the passive command

    def command(self, x: np.ndarray) -> Command:
        """Command for state ``x``; a non-finite state gets the passive command and is counted."""
        x = np.asarray(x, dtype=float)
        if x.shape != (8,) or not np.all(np.isfinite(x)):
            self.nonfinite_states += 1
            return Command((self.area_nominal, self.area_nominal), (0.0, 0.0), fallback=True)
        areas = self._areas(x)
        return Command(areas, self.u_of(x, areas))

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        raise NotImplementedError

    def u_of(self, x: np.ndarray, areas: tuple[float, float]) -> tuple[float, float]:
        """u = k(A, s_dot) sign(s_dot) per strut (0 when s_dot = 0)."""
        _, _, sd_l, sd_r = strut_kinematics(x, self.c)
        return tuple(
            hy.damping_coefficient(a, sd, self.c) * math.copysign(1.0, sd) if sd != 0.0 else 0.0
            for a, sd in ((areas[0], sd_l), (areas[1], sd_r))
        )

    def clip_area(self, area: float) -> float:
        return min(max(area, self.area_min), self.area_max)

    def area_for_force(self, force_n: float, sd: float) -> float:
        """Orifice area whose damping force is closest to ``force_n`` at rate ``sd`` (MODEL.md 6).

        A non-dissipative demand (force opposite to s_dot) gets the softest setting; below the
        velocity threshold the nominal area (no division by ~0).
        """
        if abs(sd) < self.params.control.velocity_threshold:
            return self.area_nominal
        k_star = force_n / (sd * abs(sd))
        k_soft = hy.damping_coefficient(self.area_max, sd, self.c)
        k_hard = hy.damping_coefficient(self.area_min, sd, self.c)
        k = min(max(k_star, k_soft), k_hard)
        return self.clip_area(hy.area_for_coefficient(k, sd, self.c))


class PassiveController(Controller):
    """Both orifices fixed at the nominal area: the passive connected suspension."""

    name = "passive"

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        return self.area_nominal, self.area_nominal
