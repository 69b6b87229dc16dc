"""The graph's topics: one table used by the nodes, the recorder, the bag report and the README.

Names, types, who publishes what and when, the joint names and frames the messages carry, and
the QoS facts the bag records. No rclpy and no message package: the table is read by
:mod:`susp_ros.bag` as well as by :mod:`susp_ros.ros`, whose ``topics`` module builds the rclpy
publishers and subscriptions from it.
"""

from __future__ import annotations

from dataclasses import dataclass

from susp_ros.wire import markers as mk

NS = "/suspension"
#: header.frame_id of an applied orifice message whose period ran on the plant's passive fallback.
FRAME_PASSIVE_FALLBACK = "passive_fallback"


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  # pkg/msg/Type
    publisher: str  # node
    fields: str  # meaning, units
    when: str  # when it is published
    latched: bool = False  # transient-local durability: a late subscriber gets the last sample


CLOCK = Topic(
    "/clock",
    "rosgraph_msgs/msg/Clock",
    "plant",
    "sim time t_k of the step [s, ns]",
    "every period, after joint_states (realtime: at the plant's telemetry_rate)",
)
JOINT_STATES = Topic(
    f"{NS}/joint_states",
    "sensor_msgs/msg/JointState",
    "plant",
    "name = [left_wheel, right_wheel, body_heave, body_roll]; position = z_lw, z_rw, z_b [m from equilibrium], "
    "theta [rad]; velocity = their rates [m/s, rad/s]: the state x_k the controller acts on; effort = spring "
    "and end-stop generalized forces -Fs_l, -Fs_r, Fs_l + Fs_r [N], a (Fs_l - Fs_r) [N m]",
    "every period, at t_k",
)
BODY_ODOM = Topic(
    f"{NS}/body/odom",
    "nav_msgs/msg/Odometry",
    "plant",
    "frame body_equilibrium -> body: pose.position.z = z_b [m], orientation = roll theta about x; "
    "twist.linear.z = dz_b [m/s], twist.angular.x = dtheta [rad/s]",
    "every period, at t_k (realtime: at the plant's telemetry_rate)",
)
ACCUMULATOR_LEFT = Topic(
    f"{NS}/accumulator/left",
    "sensor_msgs/msg/FluidPressure",
    "plant",
    "fluid_pressure = P_l [Pa]",
    "every period (realtime: at the plant's telemetry_rate)",
)
ACCUMULATOR_RIGHT = Topic(
    f"{NS}/accumulator/right",
    "sensor_msgs/msg/FluidPressure",
    "plant",
    "fluid_pressure = P_r [Pa]",
    "every period (realtime: at the plant's telemetry_rate)",
)
BODY_ACCEL = Topic(
    f"{NS}/body/accel",
    "geometry_msgs/msg/AccelStamped",
    "plant",
    "accel.linear.z = ddz_b [m/s^2], accel.angular.x = ddtheta [rad/s^2] at t_k under the applied areas",
    "every period, once the command for t_k is applied (realtime: at the plant's telemetry_rate)",
)
STRUTS = Topic(
    f"{NS}/struts",
    "sensor_msgs/msg/JointState",
    "plant",
    "name = [left_strut, right_strut]; position = compression s from equilibrium [m]; velocity = ds/dt [m/s]; "
    "effort = total strut force F (spring + end stop + damping, static load included) [N]",
    "every period, once the command for t_k is applied (realtime: at the plant's telemetry_rate)",
)
ORIFICE_APPLIED = Topic(
    f"{NS}/orifice/applied",
    "sensor_msgs/msg/JointState",
    "plant",
    "name = [left_orifice, right_orifice]; position = area held over [t_k, t_k+1) [m^2]; "
    "velocity = strut rate ds/dt at t_k [m/s]; effort = u = k sign(ds/dt) [N s^2/m^2]; "
    f"header.frame_id = {FRAME_PASSIVE_FALLBACK!r} when the plant applied its passive fallback (no valid "
    "command in time, or a step redone passive), '' otherwise",
    "every period, once the command for t_k is applied (realtime: at the plant's telemetry_rate)",
)
ORIFICE_COMMAND = Topic(
    f"{NS}/orifice/command",
    "sensor_msgs/msg/JointState",
    "controller",
    "as orifice/applied; header.stamp = stamp of the joint_states it answers",
    "once per joint_states message",
)
ROAD = Topic(
    f"{NS}/road",
    "nav_msgs/msg/Path",
    "road",
    "a preview of the road, frame road: poses = the tire contact points [left, right] for each of the next "
    "times t_k, t_k+1, ..., each PoseStamped stamped with its time: position.x = distance travelled [m], "
    "y = +-a [m], z = road height under the tire [m, absolute]; header.stamp = the first time",
    "on /clock: the samples up to t_k + ahead_periods periods not sent yet, samples_per_message of them per "
    "message (read by the plant, and by the controller when its law reads the road ahead)",
)
DIAGNOSTICS = Topic(
    "/diagnostics",
    "diagnostic_msgs/msg/DiagnosticArray",
    "plant, controller",
    "status of the plant (fallbacks, rejected commands, late commands, road hold, run complete) "
    "and of the controller (fallbacks, gain; a law that reads the road ahead: road ahead lost, road ahead back)",
    "1 Hz of sim time, on events and at the end of a run",
)

CONFIG = Topic(
    f"{NS}/config",
    "diagnostic_msgs/msg/DiagnosticArray",
    "plant, controller, road",
    "what each node runs, as it reports it: one status per node (name 'susp_ros: <node> configuration'), "
    "values = its node parameters and the model facts it uses (plant: mode, duration [s], steps, control_rate "
    "[Hz]; controller: controller_type, weights; road: scenario, speed [m/s]); the recorder writes the bag's "
    "custom_data from these",
    "latched (transient local, last one per node): at start and after every accepted parameter change",
    latched=True,
)

MARKERS = Topic(
    f"{NS}/markers",
    "visualization_msgs/msg/MarkerArray",
    "plant",
    f"the half-vehicle seen from behind, frame road (x along the road, y left, z up), ns {mk.NAMESPACE!r}: id "
    f"{mk.BODY} body (cube, pose.position.z = {mk.BODY_HEIGHT:g} m + z_b, orientation = roll theta about x), "
    f"{mk.LEFT_WHEEL} and {mk.RIGHT_WHEEL} the left and right wheels (cylinders at y = +-a, z = {mk.WHEEL_HEIGHT:g} m "
    f"+ z_w), {mk.LEFT_STRUT} and {mk.RIGHT_STRUT} the struts (line strips body -> wheel centre, red at A_min to "
    f"blue at A_max of the applied area), {mk.ROAD} the road under the tires (line strip at the road heights "
    "z_lr, z_rr); header.stamp = t_k (susp_ros/wire/markers.py)",
    "at the plant's display_rate of sim time (every period k with k % round(control_rate / display_rate) == 0; "
    "none when display_rate is 0)",
)

PLANT_TOPICS = (
    CLOCK,
    JOINT_STATES,
    BODY_ODOM,
    ACCUMULATOR_LEFT,
    ACCUMULATOR_RIGHT,
    BODY_ACCEL,
    STRUTS,
    ORIFICE_APPLIED,
    MARKERS,
)
ALL_TOPICS = (*PLANT_TOPICS, ORIFICE_COMMAND, ROAD, DIAGNOSTICS, CONFIG)
BY_NAME = {t.name: t for t in ALL_TOPICS}

JOINT_NAMES = ("left_wheel", "right_wheel", "body_heave", "body_roll")
STRUT_NAMES = ("left_strut", "right_strut")
ORIFICE_NAMES = ("left_orifice", "right_orifice")
FRAME_BODY = "body"
FRAME_EQUILIBRIUM = "body_equilibrium"
FRAME_ROAD = "road"


# QoS of every topic: reliable, volatile. Publishers keep the last DEPTH samples: a reader that
# stops acknowledging (a SIGKILLed controller, until its lease expires) can then never make a
# publish block or fail, and a live reader loses nothing unless it falls DEPTH samples behind
# (10 s at 1 kHz). The recorder's readers keep all; the nodes' inputs keep only the newest.
DEPTH = 10000


def durability_name(topic: Topic | str) -> str:
    """``transient_local`` or ``volatile``: for the bag's offered_qos_profiles."""
    t = BY_NAME.get(topic) if isinstance(topic, str) else topic
    return "transient_local" if t is not None and t.latched else "volatile"


def readme_table() -> str:
    """The topic table of the README (Markdown)."""
    rows = ["| topic | type | publisher | fields (SI units) | published |", "|---|---|---|---|---|"]
    rows += [f"| `{t.name}` | `{t.type}` | {t.publisher} | {t.fields} | {t.when} |" for t in ALL_TOPICS]
    rows.append("")
    rows.append(
        f"QoS: reliable, volatile; publishers keep the last {DEPTH} samples, the recorder keeps all, node inputs "
        f"keep the newest few; `{CONFIG.name}` is transient local (each node's last report). "
        "Stamps are sim time (t_k = k / control_rate)."
    )
    return "\n".join(rows)
