"""ament_python build of susp_ros: `colcon build` installs executables to lib/susp_ros."""

from glob import glob
from os.path import isfile

from setuptools import find_packages, setup

PACKAGE = "susp_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", [f for f in glob("config/*") if isfile(f)]),
        (f"share/{PACKAGE}/config/studies", glob("config/studies/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="susp_ros developers",
    maintainer_email="susp_ros@example.com",
    description="Connected hydropneumatic half-vehicle suspension: model, FL+LQR control, ROS 2 nodes",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            f"plant = {PACKAGE}.ros.nodes.plant:main",
            f"controller = {PACKAGE}.ros.nodes.controller:main",
            f"road = {PACKAGE}.ros.nodes.road:main",
            f"recorder = {PACKAGE}.ros.nodes.recorder:main",
            f"player = {PACKAGE}.ros.nodes.player:main",
            f"foxglove = {PACKAGE}.ros.nodes.foxglove:main",
            f"graph = {PACKAGE}.ros.nodes.composed:main",
        ],
    },
)
