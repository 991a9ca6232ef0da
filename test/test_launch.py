"""``launch/pipeline.launch.py`` (node list, parameters files, mode overrides) and the run-time
dependencies that ``package.xml`` declares.

The launch file is loaded from the checkout with importlib: its :func:`node_specs` needs no
``launch`` installation; :func:`generate_launch_description` is tested only where ``launch`` and
``launch_ros`` are installed (a full ROS 2 Jazzy install).
"""

from __future__ import annotations

import ast
import importlib.util
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from quad_control.nodes import CHAIN_NODES
from quad_control.topics import graph_nodes

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / "launch" / "pipeline.launch.py"
SIM = "dynamics_sim"
#: Third-party module imported at run time -> the name part of its rosdep key in package.xml
#: (``python3-NAME`` or ``python3-NAME-pip``).
MODULE_KEYS = {"numpy": "numpy", "scipy": "scipy", "yaml": "yaml", "matplotlib": "matplotlib",
               "cvxpy": "cvxpy", "clarabel": "clarabel", "control": "control",
               "slycot": "slycot", "rosbags": "rosbags", "mcap": "mcap",
               "mcap_ros2": "mcap-ros2-support", "dask": "dask", "distributed": "distributed"}
#: Imported somewhere, deliberately not declared.
NOT_DECLARED = {"cvxopt": "optional, only for the aw_structure_bench tool",
                "rotorpy": "optional, the reference of quad bench --inprocess",
                "ruamel": "ruamel.yaml comes with rosbags"}
OWN = {"quad_control", "quad_sim"}


@pytest.fixture(scope="module")
def launch_file():
    spec = importlib.util.spec_from_file_location("quad_control_pipeline_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _specs(launch_file, mode="lockstep", **kw) -> dict[str, tuple[list[str], dict]]:
    return {exe: (files, over) for exe, files, over in
            launch_file.node_specs(mode, str(ROOT), **kw)}


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_nodes_are_the_runners_chain_nodes(launch_file, mode):
    assert isinstance(CHAIN_NODES, tuple) and len(CHAIN_NODES) == 5
    specs = launch_file.node_specs(mode, str(ROOT))
    assert tuple(exe for exe, _, _ in specs) == CHAIN_NODES
    recorded = launch_file.node_specs(mode, str(ROOT), record=True)
    assert tuple(exe for exe, _, _ in recorded) == ("bag_recorder", *CHAIN_NODES)


def test_either_stacks_graph_from_the_same_node_lists(launch_file):
    """``stack:=attitude_altitude`` starts paper 003's graph (the runner's list), the simulator
    waits for that graph, and one airframe goes to every node that has one."""
    specs = launch_file.node_specs("lockstep", str(ROOT), stack="attitude_altitude",
                                   airframe="xpro")
    assert tuple(exe for exe, _, _ in specs) == graph_nodes("attitude_altitude")
    over = {exe: o for exe, _, o in specs}
    assert over[SIM]["start_graph"] == "attitude_altitude"
    assert {exe for exe, o in over.items() if o.get("airframe") == "xpro"} == {
        "dynamics_sim", "mixer", "attitude_altitude_controller"}
    with pytest.raises(ValueError, match="stack"):
        launch_file.node_specs("lockstep", str(ROOT), stack="pid")


@pytest.mark.parametrize("record", [False, True])
def test_every_node_gets_its_shipped_params_file(launch_file, record):
    for exe, (files, over) in _specs(launch_file, record=record).items():
        assert files == [str(ROOT / "config" / f"{exe}.yaml")]
        shipped = yaml.safe_load(Path(files[0]).read_text())
        assert list(shipped) == [exe]  # --params-file applies to the node named like it
        declared = set(shipped[exe]["ros__parameters"]) | {"use_sim_time"}
        assert set(over) <= declared, f"{exe}: unknown parameters {set(over) - declared}"


def test_realtime_sets_mode_and_latest_sync(launch_file):
    specs = _specs(launch_file, "realtime")
    assert specs[SIM][1]["mode"] == "realtime"
    assert "sync" not in specs[SIM][1] and "use_sim_time" not in specs[SIM][1]
    chain = [n for n in CHAIN_NODES if n != SIM]
    assert len(chain) == 4
    for name in chain:
        assert {k: v for k, v in specs[name][1].items() if k != "airframe"} == {
            "sync": "latest", "use_sim_time": True}


def test_lockstep_and_use_sim_time(launch_file):
    specs = _specs(launch_file, "lockstep", use_sim_time=False)
    assert specs[SIM][1] == {"mode": "lockstep", "extra_subscribers": 0,
                             "start_graph": "cascade_rate", "airframe": "x500"}
    for name in CHAIN_NODES:
        if name != SIM:
            assert {k: v for k, v in specs[name][1].items() if k != "airframe"} == {
                "sync": "lockstep", "use_sim_time": False}
    with pytest.raises(ValueError, match="mode"):
        launch_file.node_specs("fast", str(ROOT))


def test_record_adds_a_recorder_the_simulator_waits_for(launch_file):
    specs = _specs(launch_file, record=True, bag="/tmp/run1")
    assert specs["bag_recorder"][1] == {"output": "/tmp/run1"}
    assert specs[SIM][1]["extra_subscribers"] == 1


def test_generate_launch_description(launch_file, monkeypatch):
    # launch.actions, not launch: from the checkout, "launch" alone finds the launch/ folder
    pytest.importorskip("launch.actions")
    pytest.importorskip("launch_ros.actions")
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch_ros.actions import Node

    from launch import LaunchContext

    monkeypatch.setattr(launch_file, "get_package_share_directory", lambda _pkg: str(ROOT))
    description = launch_file.generate_launch_description()
    context = LaunchContext()
    for entity in description.entities:
        if isinstance(entity, DeclareLaunchArgument):
            entity.visit(context)  # sets the defaults
    assert {e.name for e in description.entities if isinstance(e, DeclareLaunchArgument)} == {
        "mode", "stack", "airframe", "use_sim_time", "record", "bag"}
    (nodes_fn,) = [e for e in description.entities if isinstance(e, OpaqueFunction)]
    nodes = nodes_fn.visit(context)
    assert len(nodes) == len(CHAIN_NODES) and all(isinstance(n, Node) for n in nodes)


def _depends(tag: str) -> set[str]:
    root = ET.parse(ROOT / "package.xml").getroot()
    return {e.text.strip() for e in root.iter(tag)}


def _declares(keys: set[str], name: str) -> bool:
    return f"python3-{name}" in keys or f"python3-{name}-pip" in keys


def test_package_xml_declares_the_third_party_modules():
    keys = _depends("exec_depend")
    missing = {m: k for m, k in MODULE_KEYS.items() if not _declares(keys, k)}
    assert not missing, f"package.xml lacks an exec_depend for {missing}"
    assert {"launch", "launch_ros", "ament_index_python"} <= keys
    assert _declares(_depends("test_depend"), "pytest")


def _imported_modules() -> set[str]:
    files = [*(ROOT / "quad_control").rglob("*.py"), *(ROOT / "quad_sim").rglob("*.py"),
             LAUNCH_FILE]
    found = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return found - set(sys.stdlib_module_names) - OWN


def test_every_imported_module_is_declared():
    """A module outside the table must be a ROS package declared under its own name."""
    keys = _depends("exec_depend")
    undeclared = sorted(m for m in _imported_modules() - set(NOT_DECLARED)
                        if not (_declares(keys, MODULE_KEYS[m]) if m in MODULE_KEYS
                                else m in keys))
    assert not undeclared, f"imported but not in package.xml: {undeclared}"
