"""ament_python set-up for quad_control (colcon build / pip install -e .)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "quad_control"

# Every node is its own executable, installed in lib/quad_control so that
# `ros2 run quad_control <node>` finds it.  NODES is extended as nodes land.
NODES = {
    name: f"quad_control.nodes.{name}:main"
    for name in ("dynamics_sim", "sensor_emulator", "cascade_controller", "rate_controller",
                 "mixer", "bag_recorder", "bag_player")
}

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
