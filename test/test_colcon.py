"""A ROS user's build: colcon (colcon-common-extensions from PyPI) installs the executables and the index."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import ROOT, next_domain

from susp_ros.ros.runtime.env import ros_env

pytestmark = pytest.mark.slow

EXECUTABLES = ("plant", "controller", "road", "recorder", "player", "foxglove", "graph")
SKIP = shutil.ignore_patterns(".venv", ".git", "bags", "report", "build", "install", "log", "__pycache__", "*.egg-info")


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp("ws")
    shutil.copytree(ROOT, ws / "src" / "susp_ros", ignore=SKIP)
    colcon = Path(sys.executable).with_name("colcon")
    proc = subprocess.run([str(colcon), "build"], cwd=ws, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return ws / "install" / "susp_ros"


def test_colcon_installs_executables_index_and_share(install):
    for name in EXECUTABLES:
        exe = install / "lib" / "susp_ros" / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / "susp_ros").is_file()
    for rel in (
        "package.xml",
        "config/params.yaml",
        "config/fastdds_loopback.xml",
        "config/foxglove_layout.json",
        "config/studies/robustness.yaml",
        "launch/suspension.launch.py",
    ):
        assert (install / "share" / "susp_ros" / rel).is_file(), rel


@pytest.mark.ros
def test_installed_package_is_found_and_its_executable_runs(install):
    env = ros_env(next_domain())
    env["AMENT_PREFIX_PATH"] = f"{install}{os.pathsep}{env['AMENT_PREFIX_PATH']}"
    env.pop("PYTHONPATH", None)
    site = next((install / "lib").glob("python3*/site-packages"))
    env["PYTHONPATH"] = str(site)
    lookup = subprocess.run(
        [sys.executable, "-c", "from ament_index_python.packages import get_package_share_directory as g;"
         "print(g('susp_ros'))"],
        env=env, capture_output=True, text=True, timeout=60, cwd=install,
    )
    assert lookup.returncode == 0 and lookup.stdout.strip() == str(install / "share" / "susp_ros"), lookup.stderr
    # `ros2 run susp_ros road` with a bad scenario: the installed executable starts rclpy and refuses it
    exe = install / "lib" / "susp_ros" / "road"
    proc = subprocess.run(
        [str(exe), "--ros-args", "-p", "scenario:=nowhere"], env=env, capture_output=True, text=True,
        timeout=60, cwd=install,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "nowhere" in proc.stderr


@pytest.mark.skipif(
    importlib.util.find_spec("launch_ros") is None,
    reason="launch_ros is not importable (ROS 2 launch is not on PyPI; with a system ROS 2 or a source "
    "install of launch/launch_ros this test runs the installed launch file)",
)
def test_installed_launch_file_runs_what_its_arguments_say(install, tmp_path):
    """`ros2 launch susp_ros suspension.launch.py scenario:=different_time controller:=passive ...`:
    the bag holds that run and says so."""
    import numpy as np

    from susp_ros.bag.reader import read_bag
    from susp_ros.bag.series import bag_columns
    from susp_ros.model.params import load_params

    env = ros_env(next_domain())
    env["AMENT_PREFIX_PATH"] = f"{install}{os.pathsep}{env['AMENT_PREFIX_PATH']}"
    site = next((install / "lib").glob("python3*/site-packages"))
    env["PYTHONPATH"] = os.pathsep.join([str(site), *[p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                                                       if p and Path(p).resolve() != ROOT]])
    bag = tmp_path / "launched"
    script = (
        "import sys\n"
        "from launch import LaunchDescription, LaunchService\n"
        "from launch.actions import IncludeLaunchDescription\n"
        "from launch.launch_description_sources import PythonLaunchDescriptionSource\n"
        f"src = PythonLaunchDescriptionSource({str(install / 'share/susp_ros/launch/suspension.launch.py')!r})\n"
        "args = {'scenario': 'different_time', 'controller': 'passive', 'mode': 'lockstep', 'duration': '1.7',\n"
        f"        'bag': {str(bag)!r}}}\n"
        "ls = LaunchService()\n"
        "include = IncludeLaunchDescription(src, launch_arguments=args.items())\n"
        "ls.include_launch_description(LaunchDescription([include]))\n"
        "sys.exit(ls.run())\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], env=env, cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    info = read_bag(bag).metadata["custom_data"]
    assert (info["scenario"], info["controller"], info["mode"], info["duration_requested"]) == (
        "different_time", "passive", "lockstep", "1.7")
    cols = bag_columns(bag)
    p = load_params()
    assert len(cols["t"]) == 1701
    assert np.all(cols["area_l"] == p.valve.nominal_orifice_area)
    assert np.all(cols["z_rr"][cols["t"] < p.road.second_bump_time] == 0.0) and np.max(cols["z_rr"]) > 0.02
