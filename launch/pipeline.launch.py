"""The quad_control graph of a controller stack, for a full ROS 2 Jazzy install (launch_ros).

    ros2 launch quad_control pipeline.launch.py                        # lockstep, cascade_rate
    ros2 launch quad_control pipeline.launch.py mode:=realtime         # paced by the wall clock
    ros2 launch quad_control pipeline.launch.py stack:=attitude_altitude   # paper 003's node
    ros2 launch quad_control pipeline.launch.py record:=true bag:=run1

The nodes are the graph of ``stack`` (:func:`quad_control.topics.graph_nodes`, the lists the
experiment runner and ``setup.py`` use): cascade_rate (mixer, rate_controller,
cascade_controller, sensor_emulator, dynamics_sim) or attitude_altitude (mixer,
attitude_altitude_controller, sensor_emulator, dynamics_sim). Every node gets ``--params-file
share/quad_control/config/<node>.yaml``; ``airframe:=`` (default x500) is set on every node
that has one, the simulator's ``start_graph`` is the stack. ``mode:=realtime`` sets ``mode:
realtime`` on dynamics_sim and ``sync: latest`` on the others, which also get
``use_sim_time`` (default true: the simulator serves /clock). ``record:=true`` first starts a
bag_recorder writing to ``bag`` ("" = a dated folder), which the simulator waits for.
:func:`node_specs` needs no launch installation.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory

from quad_control.topics import DEFAULT_STACK, STACK_NODES, graph_nodes

try:
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch_ros.actions import Node

    from launch import LaunchDescription
except ImportError:  # node_specs stays importable and testable without launch
    LaunchDescription = None

PACKAGE = "quad_control"
SIMULATOR = "dynamics_sim"
MODES = ("lockstep", "realtime")
#: the nodes with an ``airframe`` parameter
AIRFRAME_NODES = ("dynamics_sim", "mixer", "cascade_controller", "rate_controller",
                  "attitude_altitude_controller")
ARGS = {"mode": ("lockstep", "lockstep or realtime"),
        "stack": (DEFAULT_STACK, "controller stack: " + " or ".join(STACK_NODES)),
        "airframe": ("x500", "airframe of every node (config/airframes)"),
        "use_sim_time": ("true", "the nodes other than dynamics_sim run on /clock"),
        "record": ("false", "also start a bag_recorder"),
        "bag": ("", "bag folder to create with record:=true (empty: bag_<date-time>)")}


def node_specs(mode: str, share: str, *, stack: str = DEFAULT_STACK, airframe: str = "x500",
               use_sim_time: bool = True, record: bool = False,
               bag: str = "") -> list[tuple[str, list[str], dict]]:
    """(executable, params files, parameter overrides) of every node, in start order."""
    if mode not in MODES:
        raise ValueError(f"mode: {mode!r}, allowed: {', '.join(MODES)}")
    if stack not in STACK_NODES:
        raise ValueError(f"stack: {stack!r}, allowed: {', '.join(STACK_NODES)}")

    def files(name: str) -> list[str]:
        return [os.path.join(share, "config", f"{name}.yaml")]

    specs = [("bag_recorder", files("bag_recorder"), {"output": bag})] if record else []
    for name in graph_nodes(stack):
        if name == SIMULATOR:
            over = {"mode": mode, "extra_subscribers": 1 if record else 0,
                    "start_graph": stack}
        else:
            over = {"sync": "latest" if mode == "realtime" else "lockstep",
                    "use_sim_time": use_sim_time}
        if name in AIRFRAME_NODES:
            over["airframe"] = airframe
        specs.append((name, files(name), over))
    return specs


def _flag(name: str, text: str) -> bool:
    value = {"true": True, "1": True, "false": False, "0": False}.get(text.strip().lower())
    if value is None:
        raise ValueError(f"{name}: {text!r}, allowed: true, false")
    return value


def _nodes(context, *_args) -> list:
    cfg = context.launch_configurations
    specs = node_specs(cfg["mode"], get_package_share_directory(PACKAGE), stack=cfg["stack"],
                       airframe=cfg["airframe"],
                       use_sim_time=_flag("use_sim_time", cfg["use_sim_time"]),
                       record=_flag("record", cfg["record"]), bag=cfg["bag"])
    return [Node(package=PACKAGE, executable=exe, name=exe, output="screen",
                 parameters=[*params_files, over]) for exe, params_files, over in specs]


def generate_launch_description():
    if LaunchDescription is None:
        raise ImportError("pipeline.launch.py needs launch and launch_ros (a full ROS 2 install)")
    choices = {"mode": list(MODES), "stack": list(STACK_NODES)}
    args = [DeclareLaunchArgument(name, default_value=default, description=text,
                                  choices=choices.get(name))
            for name, (default, text) in ARGS.items()]
    return LaunchDescription([*args, OpaqueFunction(function=_nodes)])
