"""Launch the susp_ros graph (recorder, road, controller, plant) with the package's parameters.

    ros2 launch susp_ros suspension.launch.py scenario:=different_time controller:=fl_lqr \
        mode:=lockstep duration:=5.0 bag:=bags/different_time_fl_lqr

The nodes and their parameters come from ``susp_ros.graph.graph_spec``, the same function
``python -m susp_ros.run`` uses; every node has ``name=`` and ``namespace=`` so launch_ros
writes its parameters under ``/<name>``, which outranks the shared params file's ``/**``
section (without both, launch_ros writes them under ``/**`` too). ``bag:=''`` leaves the recorder out.
Export the loopback DDS profile first (FASTDDS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix
susp_ros)/share/susp_ros/config/fastdds_loopback.xml) and pick your own ROS_DOMAIN_ID.
``ros2 launch susp_ros suspension.launch.py --show-args`` lists the arguments.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from susp_ros.graph import graph_spec

ARGUMENTS = (
    ("scenario", "different_time", "road: same_time | different_time | iso8608:<A-H>:<seed>[:tracks] | step:<h_m>"),
    ("controller", "fl_lqr", "control law: passive | fl_lqr | skyhook | groundhook | hybrid | clipped_lqr | "
     "bounded_hybrid"),
    ("mode", "lockstep", "lockstep (sim time, deterministic) | realtime (wall-clock timer at sim.control_rate)"),
    ("duration", "0.0", "run length [s] of sim time; 0 = road.duration of the params file"),
    ("bag", "bags/launch_run", "bag directory the recorder creates (must not exist or be empty); '' = no recorder"),
    ("custom_data", "", "extra key=value;... pairs for the bag's metadata (what ran is always taken from the nodes)"),
    ("params_file", "", "model params file (default: the package's config/params.yaml)"),
    ("cpus", "auto", "auto: plant and controller on one CPU, recorder and road on another (machines with 2 or "
     "more); off: the OS places the nodes"),
)


def _nodes(context, *args, **kwargs):
    value = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    params_file = value["params_file"] or os.path.join(
        get_package_share_directory("susp_ros"), "config", "params.yaml"
    )
    specs = graph_spec(
        value["scenario"],
        value["controller"],
        value["mode"],
        value["duration"],
        os.path.abspath(value["bag"]) if value["bag"] else None,
        custom_data=value["custom_data"],
        cpus=value["cpus"],
    )
    actions = []
    nodes = {}
    for spec in specs:
        node = Node(
            package="susp_ros",
            executable=spec.executable,
            name=spec.name,
            namespace="",  # with name= and a namespace, launch_ros writes the dict under /<name>, not /**
            parameters=[params_file, spec.parameters],
            output="screen",
        )
        nodes[spec.name] = node
        actions.append(node)
    # The run ends when the recorder has closed the bag (or, without one, when the plant is done).
    last = nodes.get("recorder", nodes["plant"])
    actions.append(RegisterEventHandler(OnProcessExit(target_action=last, on_exit=[EmitEvent(event=Shutdown())])))
    return actions


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text) for name, default, text in ARGUMENTS]
        + [OpaqueFunction(function=_nodes)]
    )
