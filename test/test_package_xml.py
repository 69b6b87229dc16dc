"""package.xml names what the package imports at run time, and requirements.txt pins the Python side.

Every ``import`` of ``susp_ros/`` and ``launch/`` (module level or inside a function: both run when a
user runs the package) is read with ``ast``; each top-level module outside the standard library and
the package itself must have its ``exec_depend`` in package.xml (ROS packages by name, Python
packages by their rosdep key, ``-pip`` for those taken from PyPI), and each Python one its pin in
requirements.txt (launch and launch_ros are not on PyPI: a system ROS brings them). No
``exec_depend`` names a module nothing imports.
"""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET

from helpers import ROOT

# module imported -> (package.xml exec_depend, its PyPI distribution in requirements.txt or None)
ROS = ("rclpy", "builtin_interfaces", "std_msgs", "sensor_msgs", "geometry_msgs", "nav_msgs", "rosgraph_msgs",
       "diagnostic_msgs", "visualization_msgs", "std_srvs", "rcl_interfaces", "ament_index_python", "launch",
       "launch_ros")
PYTHON = {
    "numpy": ("python3-numpy", "numpy"),
    "scipy": ("python3-scipy", "scipy"),
    "yaml": ("python3-yaml", "PyYAML"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    "PIL": ("python3-pil", "pillow"),
    "numba": ("python3-numba", "numba"),
    "control": ("python3-control-pip", "control"),
    "mcap": ("python3-mcap-pip", "mcap"),
    "mcap_ros2": ("python3-mcap-ros2-support-pip", "mcap-ros2-support"),
    "zstandard": ("python3-zstandard-pip", "zstandard"),
    "lz4": ("python3-lz4-pip", "lz4"),
    "pandas": ("python3-pandas-pip", "pandas"),
    "pyarrow": ("python3-pyarrow-pip", "pyarrow"),
    "distributed": ("python3-distributed-pip", "distributed"),
    "casadi": ("python3-casadi-pip", "casadi"),
    "foxglove": ("python3-foxglove-sdk-pip", "foxglove-sdk"),
}
# rclpy and the message packages come from PyPI wheels here (requirements.txt), a system ROS elsewhere
ROS_WHEELS = {"rclpy": "ros-jazzy-rclpy", "diagnostic_msgs": "ros-jazzy-diagnostic-msgs",
              "rosgraph_msgs": "ros-jazzy-rosgraph-msgs"}


def imported_modules() -> dict[str, set[str]]:
    """Top-level module -> the files that import it (outside the standard library and susp_ros)."""
    found: dict[str, set[str]] = {}
    files = [*sorted((ROOT / "susp_ros").rglob("*.py")), *sorted((ROOT / "launch").glob("*.py"))]
    assert len(files) > 50
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top != "susp_ros":
                    found.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return found


def exec_depends() -> list[str]:
    return [e.text.strip() for e in ET.parse(ROOT / "package.xml").getroot().iter("exec_depend")]


def pinned() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.txt").read_text().splitlines():
        m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==(\S+)", line.strip())
        if m:
            pins[m.group(1).lower()] = m.group(2)
    return pins


def test_every_run_time_import_has_its_exec_depend_and_its_pin():
    imports, depends, pins = imported_modules(), exec_depends(), pinned()
    assert len(depends) == len(set(depends)), depends  # each once
    unknown = sorted(set(imports) - set(ROS) - set(PYTHON))
    assert not unknown, {m: sorted(imports[m]) for m in unknown}  # a new dependency: name it here and there
    for module, files in imports.items():
        key = module if module in ROS else PYTHON[module][0]
        assert key in depends, f"package.xml lacks <exec_depend>{key}</exec_depend> ({module}: {sorted(files)})"
        dist = PYTHON[module][1] if module in PYTHON else ROS_WHEELS.get(module)
        if dist is not None:
            assert dist.lower() in pins, f"requirements.txt does not pin {dist} ({module}: {sorted(files)})"
    assert "visualization_msgs" in imports and "visualization_msgs" in depends  # the markers


def test_no_exec_depend_names_what_nothing_imports():
    imports = imported_modules()
    used = {m if m in ROS else PYTHON[m][0] for m in imports if m in ROS or m in PYTHON}
    assert sorted(set(exec_depends()) - used) == []
