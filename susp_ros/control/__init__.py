"""Controllers: one command interface (state in, orifice areas and u1/u2 out)."""

from __future__ import annotations

from susp_ros.control.base import Command, Controller, PassiveController
from susp_ros.control.baselines import (
    ClippedLqrController,
    GroundhookController,
    HybridController,
    MixedShAddController,
    SkyhookController,
)
from susp_ros.control.bounded_hybrid import BoundedHybridController
from susp_ros.control.fl_lqr import FlLqrController
from susp_ros.control.knee_hybrid import KneeHybridController
from susp_ros.control.preview import PreviewLqrController
from susp_ros.control.preview_hybrid import PreviewHybridController
from susp_ros.control.preview_mpc import PreviewMpcController
from susp_ros.errors import InputError
from susp_ros.model.params import Params
from susp_ros.model.plant import Plant

CONTROLLERS: dict[str, type[Controller]] = {
    "passive": PassiveController,
    "fl_lqr": FlLqrController,
    "skyhook": SkyhookController,
    "groundhook": GroundhookController,
    "hybrid": HybridController,
    "clipped_lqr": ClippedLqrController,
    "bounded_hybrid": BoundedHybridController,
    "shadd": MixedShAddController,
    "knee_hybrid": KneeHybridController,
    "preview_lqr": PreviewLqrController,
    "preview_hybrid": PreviewHybridController,
    "preview_mpc": PreviewMpcController,
}


#: The laws the ROS graph cannot run as themselves, refused by it in one line (:func:`check_ros_controller`)
#: rather than run in another form under their name. None today: the controller node hands a law that
#: reads the road ahead (``road_ahead_periods`` > 0) the road from ``/suspension/road`` as the offline
#: engine does from the scenario (docs/ros.md, "The road ahead").
OFFLINE_ONLY: tuple[str, ...] = ()

#: The laws the ROS controller node runs.
ROS_CONTROLLERS: tuple[str, ...] = tuple(name for name in CONTROLLERS if name not in OFFLINE_ONLY)


def check_ros_controller(name: object, key: str = "controller_type") -> None:
    """Refuse a law the ROS graph cannot run as itself (one line naming ``key``): one of
    :data:`OFFLINE_ONLY`."""
    if isinstance(name, str) and name in OFFLINE_ONLY:
        raise InputError(f"{key}: {name!r} cannot run on the ROS graph as itself; run it offline "
                         f"(python -m susp_ros.sim --controller {name})")


def reads_road_ahead(law: type[Controller] | Controller) -> bool:
    """Whether a law (its class or an instance) reads the road ahead: it says how far with
    ``road_ahead_periods`` (which may be 0 for a design with no horizon)."""
    return hasattr(law if isinstance(law, type) else type(law), "road_ahead_periods")


def road_ahead_periods(controller: Controller) -> int:
    """N: the periods of road ahead of t_k that ``controller`` reads (0: none)."""
    return int(getattr(controller, "road_ahead_periods", 0) or 0)


def make_controller(name: str, params: Params, plant: Plant | None = None) -> Controller:
    """Controller ``name`` (one of :data:`CONTROLLERS`) for ``params``; InputError for another name."""
    try:
        cls = CONTROLLERS[name]
    except (KeyError, TypeError):  # TypeError: an unhashable "name"
        raise InputError(f"controller {name!r}: must be one of {', '.join(CONTROLLERS)}") from None
    return cls(params, plant)


__all__ = ["CONTROLLERS", "OFFLINE_ONLY", "ROS_CONTROLLERS", "Command", "Controller", "check_ros_controller",
           "make_controller", "reads_road_ahead", "road_ahead_periods"]
