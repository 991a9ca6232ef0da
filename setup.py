"""ament_python set-up for quad_control (colcon build / pip install -e .)."""

import importlib.util
import sys
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

package_name = "quad_control"

# Every node is its own executable, installed in lib/quad_control so that
# `ros2 run quad_control <node>` finds it. The node names are ALL_NODES of quad_control/topics.py
# (the one table of topics and graphs, pure data); setup.py loads that one file on its own, so
# that it needs no import of the package.
_spec = importlib.util.spec_from_file_location("_quad_control_topics",
                                               Path(__file__).parent / "quad_control/topics.py")
_topics = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = _topics  # (dataclasses look their module up while it executes)
_spec.loader.exec_module(_topics)
NODES = {name: f"quad_control.nodes.{name}:main" for name in _topics.ALL_NODES}

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["quad_control", "quad_control.*", "quad_sim", "quad_sim.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/airframes", glob("config/airframes/*.yaml")),
        ("share/" + package_name + "/config/experiments", glob("config/experiments/*.yaml")),
        ("share/" + package_name + "/config/aw", glob("config/aw/*.yaml")),
        ("share/" + package_name + "/config/rate", glob("config/rate/*.yaml")),
        ("share/" + package_name + "/config/attitude_altitude",
         glob("config/attitude_altitude/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="quad_control developers",
    maintainer_email="quad_control@example.org",
    description="Quadrotor control research package (ROS 2 Jazzy, Python).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in NODES.items()]
        + ["quad = quad_control.cli:main"],
    },
)
