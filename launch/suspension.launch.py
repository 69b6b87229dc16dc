"""Launch the susp_ros graph (recorder, road, controller, plant) with the package's parameters.

    ros2 launch susp_ros suspension.launch.py scenario:=different_time controller:=fl_lqr \
        mode:=lockstep duration:=5.0 bag:=bags/different_time_fl_lqr

The nodes and their parameters come from ``susp_ros.ros.spec.graph_spec``, the same function
``python -m susp_ros.run`` uses; every node has ``name=`` and ``namespace=`` so launch_ros
writes its parameters under ``/<name>``, which outranks the shared params file's ``/**``
section (without both, launch_ros writes them under ``/**`` too). ``bag:=none`` leaves the recorder out;
``controller:=external`` leaves the controller out (the user's node commands, docs/controller.md).
``composed:=true`` starts the same nodes in one process, the ``graph`` executable (one executor):
it gets no ``name=`` (that would rename every node of the process) and each node's parameters as
``-p node:name:=value`` ros arguments, which rcl gives to that node only.

Every argument is checked before any node starts: a name on the command line that is not one of
:data:`ARGUMENTS` (``controler:=passive``; :func:`susp_ros.ros.spec.check_launch_arguments` reads
``ros2 launch``'s own arguments, the context's ``argv``, when this is the file it was given), and the values
(:func:`susp_ros.ros.spec.check_request`: controller, scenario, mode, duration, cpus, bag target; the
params file as rcl will read it,
:func:`susp_ros.ros.runtime.parameters.check_params_files`): a bad one ends the launch with its one line and
exit status 1. A node that exits with an error, or is killed, while the run goes on ends the launch
the same way, naming the node (its own line is just above). Every node gets the run's id.
Export the loopback DDS profile first, under both names (the Fast DDS 2.14 of the Jazzy wheels reads
FASTRTPS_DEFAULT_PROFILES_FILE, newer ones FASTDDS_DEFAULT_PROFILES_FILE):
``export FASTRTPS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix susp_ros)/share/susp_ros/config/fastdds_loopback.xml``
and ``export FASTDDS_DEFAULT_PROFILES_FILE=$FASTRTPS_DEFAULT_PROFILES_FILE``; pick your own ROS_DOMAIN_ID.
``foxglove:=true`` (or a port) adds the Foxglove bridge node, ``ws://127.0.0.1:8765`` (docs/ros.md).
``ros2 launch susp_ros suspension.launch.py --show-args`` lists the arguments.
"""

import os
import sys
from functools import partial

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from susp_ros.control import ROS_CONTROLLERS
from susp_ros.ros.runtime.node_main import SHUTDOWN_ACK_WAIT_S
from susp_ros.ros.runtime.parameters import check_params_files
from susp_ros.ros.spec import (
    add_foxglove,
    check_launch_arguments,
    check_request,
    composed_flag,
    graph_processes,
    graph_spec,
)
from susp_ros.wire.conventions import NO_BAG, foxglove_port, new_run_id

ARGUMENTS = (
    ("scenario", "different_time", "road: same_time | different_time | iso8608:<A-H>:<seed>[:tracks] | step:<h_m>"),
    ("controller", "fl_lqr", f"control law: {' | '.join(ROS_CONTROLLERS)} | external (no controller node: your own "
     "node publishes /suspension/orifice/command, docs/controller.md)"),
    ("controller_node", "", "with controller:=external, the node whose commands the plant applies (e.g. "
     "/my_controller); empty: the first node to answer x_0 (docs/controller.md)"),
    ("mode", "lockstep", "lockstep (sim time, deterministic) | realtime (wall-clock timer at sim.control_rate)"),
    ("duration", "0.0", "run length [s] of sim time; 0 = road.duration of the params file"),
    ("bag", "bags/launch_run", f"bag directory the recorder creates (must not exist or be empty); {NO_BAG} = no "
     "recorder"),
    ("custom_data", "", "extra key=value;... pairs for the bag's metadata (what ran is always taken from the nodes)"),
    ("params_file", "", "model params file (default: the package's config/params.yaml)"),
    ("cpus", "auto", "auto: plant and controller on one CPU, recorder and road on another (machines with 2 or "
     "more); off: the OS places the nodes"),
    ("clock", "timer", "realtime: how the plant waits for its next period: timer (an executor timer, the plant's "
     "CPU kept awake) | spin (its process never sleeps, one CPU at 100 %)"),
    ("composed", "false", "true: the nodes in one process and one executor (the graph executable); false: one "
     "process each"),
    ("foxglove", "false", "true (port 8765) or a port: the Foxglove bridge node, a live view on ws://127.0.0.1:PORT "
     "(loopback only); false: none"),
)


class NodeFailed(Exception):
    """A node of the run exited with an error or was killed while the run went on."""


def _ended(name: str, event, context) -> None:
    """A node's process ended: an error (or a signal) while the run goes on ends the launch, non-zero."""
    if event.returncode != 0 and not context.is_shutdown:
        raise NodeFailed(f"node {name} exited with code {event.returncode}; the run is stopped")


def _command_line(context) -> list[str]:
    """``ros2 launch``'s ``name:=value`` arguments when this is the file it was given; none when another
    launch file includes this one (the command line is that file's; what it passes comes as values)."""
    here = os.path.basename(__file__)
    return list(context.argv) if any(os.path.basename(a) == here for a in sys.argv) else []


def _nodes(context, *args, **kwargs):
    # a name on the command line that no argument declares (launch would take it and ignore it)
    check_launch_arguments(_command_line(context), [name for name, _, _ in ARGUMENTS])
    value = {name: LaunchConfiguration(name, default=default).perform(context) for name, default, _ in ARGUMENTS}
    params_file = value["params_file"] or os.path.join(
        get_package_share_directory("susp_ros"), "config", "params.yaml"
    )
    # every argument, before any node starts (the exception is launch's one error line, exit status 1)
    params = check_params_files([params_file])
    bag = value["bag"] if value["bag"] in ("", NO_BAG) else os.path.abspath(value["bag"])
    duration, bag = check_request(params, value["scenario"], value["controller"], value["mode"], value["duration"],
                                  bag, cpus=value["cpus"], clock=value["clock"])
    composed = composed_flag(value["composed"])
    port = foxglove_port(value["foxglove"])
    specs = graph_spec(
        value["scenario"],
        value["controller"],
        value["mode"],
        duration,
        bag,
        custom_data=value["custom_data"],
        cpus=value["cpus"],
        run_id=new_run_id(),
        clock=value["clock"],
        controller_node=value["controller_node"],
        params=params,
    )
    actions = []
    nodes = {}
    if port is not None:  # its own process, not on the control path; it ends with the launch
        bridge = add_foxglove(specs, port)  # (every node waiting for subscribers counts it)
        actions.append(Node(package="susp_ros", executable=bridge.executable, name=bridge.name, namespace="",
                            parameters=[bridge.parameters], output="screen"))
    if composed:
        (process,) = graph_processes(specs, composed=True)
        node = Node(
            package="susp_ros",
            executable=process.name,
            # no name=: it would rename every node of the process; each node's parameters are its own
            # -p node:name:=value (rcl gives them to that node only), after the shared params file
            arguments=process.arguments(),
            ros_arguments=process.ros_arguments(),
            parameters=[params_file],
            output="screen",
            sigterm_timeout=str(SHUTDOWN_ACK_WAIT_S + 5.0),
        )
        actions.append(node)
        actions.append(RegisterEventHandler(OnProcessExit(target_action=node, on_exit=partial(_ended, process.name))))
        actions.append(RegisterEventHandler(OnProcessExit(target_action=node, on_exit=[EmitEvent(event=Shutdown())])))
        return actions
    for spec in specs:
        node = Node(
            package="susp_ros",
            executable=spec.executable,
            name=spec.name,
            namespace="",  # with name= and a namespace, launch_ros writes the dict under /<name>, not /**
            parameters=[params_file, spec.parameters],
            output="screen",
            # a node's shutdown waits up to SHUTDOWN_ACK_WAIT_S for its subscribers' acknowledgements (a
            # dead one never sends them): launch's SIGTERM comes after that, not after its default 5 s
            sigterm_timeout=str(SHUTDOWN_ACK_WAIT_S + 5.0),
        )
        nodes[spec.name] = node
        actions.append(node)
        actions.append(RegisterEventHandler(OnProcessExit(target_action=node, on_exit=partial(_ended, spec.name))))
    # The run ends when the recorder has closed the bag (or, without one, when the plant is done).
    last = nodes.get("recorder", nodes["plant"])
    actions.append(RegisterEventHandler(OnProcessExit(target_action=last, on_exit=[EmitEvent(event=Shutdown())])))
    return actions


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text) for name, default, text in ARGUMENTS]
        + [OpaqueFunction(function=_nodes)]
    )
