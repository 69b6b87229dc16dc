"""Controller node: state in (joint_states), orifice command out, stamped with the state's time.

``controller_type`` picks the law (fl_lqr, passive, skyhook, groundhook, hybrid,
clipped_lqr). The LQR weights ``control.q`` / ``control.r`` / ``control.epsilon``
can be changed at runtime with ``ros2 param set``: the gain is recomputed, or the
change is refused with the reason (and the running gain kept).
"""

from __future__ import annotations

import time

from rclpy.node import Node

from ..control import CONTROLLERS, make_controller
from ..control.fl_lqr import FlLqrController
from ..control.lqr import WeightError, lqr_gain
from ..core.plant import strut_kinematics
from . import convert as cv
from . import topics as tp
from .node_main import ReadyGate, run_node
from .parameters import declare_model_parameters, declare_node_parameter, install_validation, model_params


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("controller")
        declare_model_parameters(self)
        self.kind = declare_node_parameter(self, "controller_type", "fl_lqr", "control law", choices=tuple(CONTROLLERS))
        self.min_subscribers = declare_node_parameter(
            self,
            "min_subscribers",
            1,
            "subscriptions the command topic needs before commands are sent (plant + recorders)",
            int_range=(0, 64),
        )
        self.params = model_params(self)
        self.controller = make_controller(self.kind, self.params)
        install_validation(
            self,
            on_model_change=self._on_model_change,
            node_checks={"controller_type": lambda v: "fixed at start; restart the node to change it"},
        )
        self.pub = tp.publisher(self, tp.ORIFICE_COMMAND)
        self.diag_pub = tp.publisher(self, tp.DIAGNOSTICS)
        tp.subscription(self, tp.JOINT_STATES, ReadyGate(self, self.pub, self.min_subscribers, self._answer), latest=10)
        self.answered = 0
        self.bad_states = 0
        self.get_logger().info(f"controller {self.kind} ready")

    def _on_model_change(self, new) -> str | None:
        """Recompute the gain for new weights; refuse (keeping the old one) if it cannot be solved."""
        if not isinstance(self.controller, FlLqrController):
            self.params = new
            return None
        try:
            gain = lqr_gain(new, new.control.q, new.control.r, new.control.epsilon)
        except WeightError as exc:
            return str(exc)
        self.controller.gain = gain
        self.controller.params = new
        self.params = new
        self.get_logger().info(f"LQR gain recomputed for q={list(new.control.q)}, r={list(new.control.r)}")
        return None

    def _answer(self, msg) -> None:
        ns = cv.stamp_ns(msg)
        try:
            x = cv.joint_state_to_state(msg)
        except ValueError as exc:
            self.bad_states += 1
            self.get_logger().warning(f"ignoring state: {exc}", throttle_duration_sec=1.0)
            return
        cmd = self.controller.command(x)
        _, _, sd_l, sd_r = strut_kinematics(x, self.controller.c)
        self.pub.publish(cv.orifice_msg(ns, cmd.areas_m2, (sd_l, sd_r), cmd.u))
        self.answered += 1
        if cmd.fallback:
            self.diag_pub.publish(
                cv.diagnostic_msg(
                    ns,
                    "susp_ros: controller",
                    1,
                    "non-finite state: passive command sent",
                    {"nonfinite_states": self.controller.nonfinite_states, "t": f"{time.time():.3f}"},
                )
            )


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
