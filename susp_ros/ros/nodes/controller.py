"""Controller node: state in (joint_states), orifice command out, stamped with the state's time.

``controller_type`` picks the law (one of :data:`susp_ros.control.ROS_CONTROLLERS`); it is fixed
while the node runs. Every other parameter the law uses can be changed at runtime with
``ros2 param set``: the weights and gains under ``control.*`` and the controller's model of
the vehicle (``vehicle.*``, ``strut.*``, ``gas.*``, ``valve.*``). The law is rebuilt from the
new values and used from the next state on; a change it cannot take (LQR weights without a
stabilizing gain, a value outside its range) is refused with the reason and the running law
is kept. ``sim.*`` is the plant's business: read-only here; ``road.*`` the controller does not
read, nor declare.
"""

from __future__ import annotations

from susp_ros.control import ROS_CONTROLLERS, make_controller
from susp_ros.control.lqr import lqr_gain
from susp_ros.errors import SuspRosError
from susp_ros.model.params import params_to_dict
from susp_ros.model.plant import strut_kinematics
from susp_ros.model.rules import Rule
from susp_ros.ros.runtime import cdr
from susp_ros.ros.runtime import convert as cv
from susp_ros.ros.runtime.node import (
    CPU_AFFINITY,
    RT_PRIORITY,
    RUN_ID,
    ConfigReporter,
    ReadyGate,
    SuspNode,
    min_subscribers,
    startup_timeout,
    subscribers_missing,
)
from susp_ros.ros.runtime.node_main import run_node
from susp_ros.ros.runtime.parameters import NodeParam
from susp_ros.ros.runtime.plant_watch import PlantWatch
from susp_ros.ros.runtime.topics import publisher, subscription
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import joint_state_to_state

NODE_PARAMS = (
    NodeParam("controller_type", "fl_lqr", "control law (the laws that read the road ahead run offline only)",
              rule=Rule.one_of(ROS_CONTROLLERS)),
    min_subscribers(1, "subscriptions the command topic needs before commands are sent (the plant, + 1 with "
                    "a recorder)"),
    startup_timeout("the plant and the command subscribers"),
    CPU_AFFINITY,
    RT_PRIORITY,
    RUN_ID,
)


class NewestStateGate(ReadyGate):
    """The controller's :class:`ReadyGate`: of the states that arrive before its graph is ready it
    keeps only the newest. A plant answers one state per period (lock-step waits for the newest,
    realtime applies the newest), so an older one is worthless; a controller restarted into a
    running graph would otherwise answer every state the plant sent while it started, a burst of
    stale commands the plant ignores, before the one it waits for."""

    def __call__(self, item) -> None:
        if self.ready:
            self.handler(item)
        else:
            self.pending[:] = [item]


class ControllerNode(SuspNode):
    MODEL_GROUPS = ("vehicle", "strut", "gas", "valve", "sim", "control")
    READ_ONLY_GROUPS = ("sim",)
    NODE_PARAMS = NODE_PARAMS

    def __init__(self) -> None:
        super().__init__("controller")
        values = self.values
        self.kind = values["controller_type"]
        self.min_subscribers = values["min_subscribers"]
        self.controller = make_controller(self.kind, self.params)
        self._next = None  # (model, law) of a change accepted, until it is set
        self._warm_up()
        self.pub = publisher(self, tp.ORIFICE_COMMAND)
        self.diag_pub = publisher(self, tp.DIAGNOSTICS)
        self.realtime = None  # what real-time practice it got, once it knows the plant's mode
        self.config = ConfigReporter(self, on_report=self._on_report)
        self._report()
        wait = self.graph_wait(self._graph_missing)
        subscription(self, tp.JOINT_STATES, NewestStateGate(self, wait, self._answer), latest=10, raw=True)
        self.answered = 0
        self.bad_states = 0
        self.last_stamp_ns = 0
        self.plant_watch = PlantWatch(self, tp.JOINT_STATES.name, self._plant_gone)
        self.log_at_start(f"controller {self.kind} ready; waiting for the plant")

    def _on_report(self, sender: str, values: dict[str, str]) -> None:
        """The plant's report says its mode: a realtime run gets the node's ``rt_priority``."""
        if sender == "plant" and self.realtime is None and values.get("mode") in ("lockstep", "realtime"):
            self.realtime = self.realtime_setup(realtime=values["mode"] == "realtime")

    def _plant_gone(self, gone_s: float) -> None:
        """The plant has left the graph (its run ended, or it died): nothing more to answer."""
        self.get_logger().info(f"the plant has left the graph (no publisher of {tp.JOINT_STATES.name} for "
                               f"{gone_s:.1f} s): controller exiting after {self.answered} commands")
        self.finish()

    def summary(self) -> str:
        bad = f", {self.bad_states} states ignored" if self.bad_states else ""
        return f"controller {self.kind}: answered {self.answered} states{bad}"

    def _warm_up(self) -> None:
        """Answer the initial state once before the run: the first call of a compiled law loads
        numba's cached machine code (about 0.1-0.3 s), which would delay the first command."""
        x = self.controller.plant.initial_state()
        self.controller.command(x)
        strut_kinematics(x, self.controller.c)

    def _graph_missing(self) -> list[str]:
        missing = subscribers_missing(self.pub, self.min_subscribers, tp.ORIFICE_COMMAND.name)
        if self.count_publishers(tp.JOINT_STATES.name) < 1:
            missing.append(f"a plant publishing {tp.JOINT_STATES.name}")
        return missing

    def _report(self) -> None:
        control = params_to_dict(self.params)["control"]
        self.config.report({"controller_type": self.kind, **control})

    def check_model(self, new) -> str | None:
        """Build the law for the new values; refuse (keeping the running one) if it cannot be built."""
        self._next = None
        try:
            old, now = self.params.control, new.control
            if (old.q, old.r, old.epsilon) != (now.q, now.r, now.epsilon):
                # the weights must be a valid LQR design whichever law runs (clipped_lqr and fl_lqr use them)
                lqr_gain(new, now.q, now.r, now.epsilon)
            self._next = (new, make_controller(self.kind, new))
        except SuspRosError as exc:
            return str(exc)
        return None

    def apply_model(self, new) -> None:
        """The law built for the accepted values, used from the next state on."""
        built, controller = self._next if self._next is not None else (None, None)
        self._next = None
        if built != new:  # (not the values checked: build it for these)
            controller = make_controller(self.kind, new)
        controller.nonfinite_states = self.controller.nonfinite_states
        self.controller = controller  # the next state gets the new law
        self.params = new
        self.get_logger().info(f"{self.kind}: parameters changed; law rebuilt")
        self._report()

    def _answer(self, data: bytes) -> None:
        try:
            msg = cdr.read_joint_state(data)  # (a raw subscription: a third of the cost of a message object)
            ns = msg.stamp_ns
            x = joint_state_to_state(msg)
        except ValueError as exc:
            self.bad_states += 1
            self.get_logger().warning(f"ignoring state: {exc}", throttle_duration_sec=1.0)
            return
        controller = self.controller
        cmd = controller.command(x)  # the period stepper's command half (susp_ros.engine.stepper)
        _, _, sd_l, sd_r = strut_kinematics(x, controller.c)
        self.pub.publish(cdr.orifice(ns, cmd.areas_m2, (sd_l, sd_r), cmd.u))
        self.answered += 1
        if cmd.fallback:
            self.diag_pub.publish(
                cv.diagnostic_msg(
                    ns,
                    "susp_ros: controller",
                    1,
                    "non-finite state: passive command sent",
                    {"nonfinite_states": controller.nonfinite_states, "t": f"{ns / 1e9:.3f}"},
                )
            )


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
