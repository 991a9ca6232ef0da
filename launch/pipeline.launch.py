"""The five-node quad_control pipeline, for a full ROS 2 Jazzy install (launch, launch_ros).

    ros2 launch quad_control pipeline.launch.py                  # lockstep (deterministic)
    ros2 launch quad_control pipeline.launch.py mode:=realtime   # paced by the wall clock
    ros2 launch quad_control pipeline.launch.py record:=true bag:=run1

Every node gets ``--params-file share/quad_control/config/<node>.yaml``. ``mode:=realtime``
sets ``mode: realtime`` on dynamics_sim and ``sync: latest`` on the other four, which also get
``use_sim_time`` (default true: the simulator serves /clock). ``record:=true`` first starts a
bag_recorder writing to ``bag`` ("" = a dated folder), which the simulator waits for. The nodes
are ``quad_control.nodes.CHAIN_NODES`` (the experiment runner's); node_specs needs no launch.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory

from quad_control.nodes import CHAIN_NODES

try:
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch_ros.actions import Node

    from launch import LaunchDescription
except ImportError:  # node_specs stays importable and testable without launch
    LaunchDescription = None

PACKAGE = "quad_control"
SIMULATOR = "dynamics_sim"
MODES = ("lockstep", "realtime")
ARGS = {"mode": ("lockstep", "lockstep or realtime"),
        "use_sim_time": ("true", "the nodes other than dynamics_sim run on /clock"),
        "record": ("false", "also start a bag_recorder"),
        "bag": ("", "bag folder to create with record:=true (empty: bag_<date-time>)")}


def node_specs(mode: str, share: str, *, use_sim_time: bool = True, record: bool = False,
               bag: str = "") -> list[tuple[str, list[str], dict]]:
    """(executable, params files, parameter overrides) of every node, in start order."""
    if mode not in MODES:
        raise ValueError(f"mode: {mode!r}, allowed: {', '.join(MODES)}")
    def files(name: str) -> list[str]:
        return [os.path.join(share, "config", f"{name}.yaml")]
    specs = [("bag_recorder", files("bag_recorder"), {"output": bag})] if record else []
    for name in CHAIN_NODES:
        if name == SIMULATOR:
            over = {"mode": mode, "extra_subscribers": 1 if record else 0}
        else:
            over = {"sync": "latest" if mode == "realtime" else "lockstep",
                    "use_sim_time": use_sim_time}
        specs.append((name, files(name), over))
    return specs


def _flag(name: str, text: str) -> bool:
    value = {"true": True, "1": True, "false": False, "0": False}.get(text.strip().lower())
    if value is None:
        raise ValueError(f"{name}: {text!r}, allowed: true, false")
    return value


def _nodes(context, *_args) -> list:
    cfg = context.launch_configurations
    specs = node_specs(cfg["mode"], get_package_share_directory(PACKAGE),
                       use_sim_time=_flag("use_sim_time", cfg["use_sim_time"]),
                       record=_flag("record", cfg["record"]), bag=cfg["bag"])
    return [Node(package=PACKAGE, executable=exe, name=exe, output="screen",
                 parameters=[*params_files, over]) for exe, params_files, over in specs]


def generate_launch_description():
    if LaunchDescription is None:
        raise ImportError("pipeline.launch.py needs launch and launch_ros (a full ROS 2 install)")
    args = [DeclareLaunchArgument(name, default_value=default, description=text,
                                  choices=list(MODES) if name == "mode" else None)
            for name, (default, text) in ARGS.items()]
    return LaunchDescription([*args, OpaqueFunction(function=_nodes)])
