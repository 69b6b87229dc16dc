"""The command interface shared by every controller, and the passive suspension.

A controller takes the measured state (equilibrium coordinates, docs/model.md 1) and
returns a :class:`Command`: the two orifice areas to hold for the next control
period, and the paper's ``u1/u2 = k sign(s_dot)`` that they amount to at that
state (docs/model.md 6). Controllers keep no clock; the caller passes the state.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from susp_ros.control import kernels
from susp_ros.model.layout import N_STATE
from susp_ros.model.params import Params
from susp_ros.model.plant import Plant, u_pair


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


@dataclass(frozen=True)
class ControllerKernel:
    """What the compiled closed loop needs to run a controller without Python calls.

    Attributes
    ----------
    kind : one of the ``kernels.KIND_*`` codes.
    kp : controller constant vector (:func:`kernels.pack_controller_constants`).
    gain : (2, 8) state-feedback gain, C-contiguous float64 (zeros when unused).
    """

    kind: int
    kp: np.ndarray
    gain: np.ndarray


# Methods whose numbers the kernels reproduce; a subclass overriding one of them
# has a control law the kernel does not know, and runs in the Python loop.
_KERNEL_METHODS = (
    "command",
    "_areas",
    "u_of",
    "clip_area",
    "area_for_force",
    "desired_forces",
    "force_demand",
    "feasible_forces",
    "virtual_inputs",
)


@functools.cache
def _kernel_kind(cls: type) -> int | None:
    """The kernel code of controller class ``cls``, or None: no kernel, or one of the
    :data:`_KERNEL_METHODS` overridden below the class that set ``_kernel_kind``."""
    owner = next((k for k in cls.__mro__ if "_kernel_kind" in k.__dict__), None)
    if owner is None or owner._kernel_kind is None:
        return None
    for method in _KERNEL_METHODS:
        if getattr(cls, method, None) is not getattr(owner, method, None):
            return None
    return owner._kernel_kind


def road_window(road_ahead: tuple | None, periods_ahead: int, *, finite: bool = False
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """The road ahead a law reads, as two C-contiguous float64 arrays of ``periods_ahead`` + 1 heights
    (left, right), or None: none given, none read (0 periods ahead), not of that shape, or
    (``finite``) a height that is not finite."""
    if road_ahead is None or periods_ahead == 0:
        return None
    n = periods_ahead + 1
    zl, zr = road_ahead
    if not (isinstance(zl, np.ndarray) and zl.dtype == np.float64 and zl.flags.c_contiguous):
        zl = np.ascontiguousarray(zl, dtype=np.float64)
    if not (isinstance(zr, np.ndarray) and zr.dtype == np.float64 and zr.flags.c_contiguous):
        zr = np.ascontiguousarray(zr, dtype=np.float64)
    if zl.shape != (n,) or zr.shape != (n,):
        return None
    if finite and not (np.all(np.isfinite(zl)) and np.all(np.isfinite(zr))):
        return None
    return zl, zr


class Controller:
    """Base class: limits, the passive command, the non-finite guard and its count.

    A subclass whose law has a compiled kernel sets ``_kernel_kind`` (a ``kernels.KIND_*``
    code); :meth:`command` then runs that kernel, and :attr:`kernel` lets
    :func:`susp_ros.engine.simulate.simulate` run the whole loop compiled. Any other
    subclass implements ``_areas`` (and may override ``u_of``).
    """

    name = "base"
    _kernel_kind: int | None = None
    #: The attributes (numpy arrays) that hold the law's memory from one command to the next; a law
    #: rebuilt for new parameter values takes them over from the running one (:meth:`carry_memory`).
    carried: tuple[str, ...] = ()

    def __init__(self, params: Params, plant: Plant | None = None) -> None:
        self.params = params
        self.plant = plant or Plant(params)
        self.c = self.plant.c
        va = params.valve
        self.area_min = va.orifice_area_min
        self.area_max = va.orifice_area_max
        self.area_nominal = va.nominal_orifice_area
        self.nonfinite_states = 0  # count of states with NaN/inf answered with the passive command
        self.kp = kernels.pack_controller_constants(params)

    def _kernel_gain(self) -> np.ndarray | None:
        """The (2, 8) C-contiguous float64 gain the kernel takes (zeros when the law has none);
        None when ``gain`` has another shape (the kernel cannot run it)."""
        gain = getattr(self, "gain", None)
        if gain is None:
            return np.zeros((2, N_STATE))
        if not (isinstance(gain, np.ndarray) and gain.dtype == np.float64 and gain.flags.c_contiguous):
            gain = np.ascontiguousarray(gain, dtype=np.float64)
        return gain if gain.shape == (2, N_STATE) else None

    @property
    def kernel(self) -> ControllerKernel | None:
        """Kernel description for the compiled loop, or None (no kernel, or a method overridden)."""
        kind = _kernel_kind(type(self))
        gain = None if kind is None else self._kernel_gain()
        return None if gain is None else ControllerKernel(kind, self.kp, gain)

    def passive_command(self) -> Command:
        """Both orifices at the nominal area, u = (0, 0), flagged as the fallback."""
        return Command((self.area_nominal, self.area_nominal), (0.0, 0.0), fallback=True)

    def command(self, x: np.ndarray) -> Command:
        """Command for state ``x``: the controller's law, by its compiled kernel when it has one.

        A state that is not :data:`N_STATE` finite numbers gets :meth:`passive_command` and is
        counted in ``nonfinite_states``: the one guard of every loop (:mod:`susp_ros.engine.stepper`).
        """
        x = np.asarray(x, dtype=float)
        if x.shape != (N_STATE,) or not np.all(np.isfinite(x)):
            self.nonfinite_states += 1
            return self.passive_command()
        kind = _kernel_kind(type(self))
        gain = None if kind is None else self._kernel_gain()
        if gain is not None:
            a_l, a_r, u1, u2 = kernels.command(kind, np.ascontiguousarray(x), self.c, self.kp, gain)
            return Command((a_l, a_r), (u1, u2))
        areas = self._areas(x)
        return Command(areas, self.u_of(x, areas))

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        raise NotImplementedError

    def carry_memory(self, running: Controller) -> None:
        """Take over the memory of ``running``, the same law built for other values, so that a runtime
        parameter change goes on from where the law is (its valve model, its filters) instead of
        starting a run: each of :attr:`carried` with the same shape in both is copied; one of another
        shape (a plan over another number of blocks) stays as built. Another law's memory is not taken.
        """
        if type(running) is not type(self):
            return
        for name in self.carried:
            mine, theirs = getattr(self, name), getattr(running, name)
            if mine.shape == theirs.shape:
                mine[...] = theirs

    def u_of(self, x: np.ndarray, areas: tuple[float, float]) -> tuple[float, float]:
        """u = k(A, s_dot) sign(s_dot) per strut (0 when s_dot = 0)."""
        return u_pair(np.asarray(x, dtype=float), float(areas[0]), float(areas[1]), self.c)

    def clip_area(self, area: float) -> float:
        """``area`` clipped to [A_min, A_max] [m^2]."""
        return kernels.clip_area(float(area), self.kp)

    def area_for_force(self, force_n: float, sd: float) -> float:
        """Orifice area whose damping force is closest to ``force_n`` at rate ``sd`` (docs/model.md 6).

        A non-dissipative demand (force opposite to s_dot) gets the softest setting; below the
        velocity threshold the nominal area (no division by ~0).
        """
        return kernels.area_for_force(float(force_n), float(sd), self.c, self.kp)


class PassiveController(Controller):
    """Both orifices fixed at the nominal area: the passive connected suspension."""

    name = "passive"
    _kernel_kind = kernels.KIND_PASSIVE

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        return self.area_nominal, self.area_nominal
