"""Launch the susp_ros graph (plant, controller, road, recorder) with the package's parameters.

    ros2 launch susp_ros suspension.launch.py scenario:=different_time controller:=fl_lqr \
        bag:=bags/different_time_fl_lqr mode:=lockstep duration:=5.0

Same nodes and parameters as ``python -m susp_ros.run``. Export the loopback DDS profile
first (FASTDDS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix susp_ros)/share/susp_ros/config/
fastdds_loopback.xml) and pick your own ROS_DOMAIN_ID.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description():
    params = os.path.join(get_package_share_directory("susp_ros"), "config", "params.yaml")
    scenario = LaunchConfiguration("scenario")
    controller = LaunchConfiguration("controller")
    bag = LaunchConfiguration("bag")
    mode = LaunchConfiguration("mode")
    duration = LaunchConfiguration("duration")
    recorder = Node(
        package="susp_ros",
        executable="recorder",
        parameters=[{"bag": bag, "custom_data": ["scenario=", scenario, ";controller=", controller, ";mode=", mode]}],
        output="screen",
    )
    plant = Node(
        package="susp_ros",
        executable="plant",
        parameters=[params, {"mode": mode, "duration": duration, "min_subscribers": 1}],
        output="screen",
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument("scenario", default_value="different_time"),
            DeclareLaunchArgument("controller", default_value="fl_lqr"),
            DeclareLaunchArgument("bag", default_value="bags/launch_run"),
            DeclareLaunchArgument("mode", default_value="lockstep"),
            DeclareLaunchArgument("duration", default_value="5.0"),
            recorder,
            Node(
                package="susp_ros",
                executable="road",
                parameters=[params, {"scenario": scenario, "min_subscribers": 2}],
                output="screen",
            ),
            Node(
                package="susp_ros",
                executable="controller",
                parameters=[params, {"controller_type": controller, "min_subscribers": 2}],
                output="screen",
            ),
            plant,
            # The recorder closes the bag once the plant reports its run complete; then stop the rest.
            RegisterEventHandler(OnProcessExit(target_action=recorder, on_exit=[EmitEvent(event=Shutdown())])),
        ]
    )
