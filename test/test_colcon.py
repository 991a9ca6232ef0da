"""ros2 run layout: ``colcon build`` of the package in a scratch workspace, then every node
executable of ``install/quad_control/lib/quad_control`` starts from the install (code and
configuration of the install, not of this checkout) and stops with exit code 0 on SIGINT.

``install/setup.sh`` (colcon's, no ROS installation needed) sets ``AMENT_PREFIX_PATH`` and
``PYTHONPATH``; the nodes are started as ``ros2 run quad_control <node>`` would start them:
``. install/setup.sh && install/quad_control/lib/quad_control/<node> --ros-args ...``, each on
its own isolated, localhost-only ROS domain.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_control.nodes import BAG_NODES
from quad_control.nodes import CHAIN_NODES as NODES
from quad_control.ros.graph import (
    NodeProcess,
    free_domain_id,
    ros_env,
    write_params_file,
)

ROOT = Path(__file__).resolve().parents[1]
#: What the package build needs (setup.py's packages and data_files).
PACKAGE_ENTRIES = ("package.xml", "setup.py", "setup.cfg", "resource", "quad_control",
                   "quad_sim", "config")
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", ".venv", "out", "build",
                                "install", "log", ".pytest_cache", ".ruff_cache")
COLCON = Path(sys.executable).parent / "colcon"
#: Log line that shows a node is up (waiting for its peers, recording, or ready to play).
UP = {name: "waiting for " for name in NODES}
UP.update({"bag_recorder": "recording ", "bag_player": "playing 1 messages"})

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(not COLCON.is_file(), reason=f"colcon not installed ({COLCON})"),
]


def _in_install(install: Path, cmd: list[str]) -> list[str]:
    """``cmd`` run after sourcing the workspace's ``install/setup.sh``."""
    return ["sh", "-c", '. "$1" || exit 97; shift; exec "$@"', "sh",
            str(install / "setup.sh"), *cmd]


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp("colcon_ws")
    src = ws / "src" / "quad_control"
    src.mkdir(parents=True)
    for entry in PACKAGE_ENTRIES:
        p = ROOT / entry
        if p.is_dir():
            shutil.copytree(p, src / entry, ignore=IGNORE)
        else:
            shutil.copy2(p, src / entry)
    env = dict(os.environ)
    for k in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH"):
        env.pop(k, None)
    r = subprocess.run([str(COLCON), "--log-base", str(ws / "log"), "build",
                        "--base-paths", str(ws / "src"), "--build-base", str(ws / "build"),
                        "--install-base", str(ws / "install"), "--event-handlers",
                        "console_direct-"], cwd=ws, env=env, capture_output=True, text=True,
                       timeout=180)
    assert r.returncode == 0, f"colcon build failed:\n{r.stdout}\n{r.stderr}"
    return ws / "install"


def test_layout(install: Path) -> None:
    prefix = install / "quad_control"
    for node in (*NODES, *BAG_NODES):
        exe = prefix / "lib" / "quad_control" / node
        assert exe.is_file(), f"missing executable {exe}"
        assert os.access(exe, os.X_OK), f"not executable: {exe}"
    share = prefix / "share" / "quad_control"
    assert (share / "package.xml").is_file()
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages"
            / "quad_control").is_file()
    shipped = sorted(p.relative_to(ROOT / "config") for p in (ROOT / "config").rglob("*.yaml"))
    installed = sorted(p.relative_to(share / "config") for p in (share / "config").rglob("*.yaml"))
    assert installed == shipped
    for f in ("mixer.yaml", "airframes/x500.yaml", "experiments/paper000_step.yaml",
              *(f"{n}.yaml" for n in (*NODES, *BAG_NODES))):
        assert (share / "config" / f).is_file(), f


def test_install_uses_its_own_code_and_config(install: Path) -> None:
    """From the install, quad_control is the installed copy and reads the installed share."""
    prog = ("import quad_control, quad_sim, quad_control.config as p; "
            "print(quad_control.__file__); print(quad_sim.__file__); print(p.CONFIG_DIR)")
    r = subprocess.run(_in_install(install, [sys.executable, "-c", prog]), capture_output=True,
                       text=True, timeout=60, cwd=install)
    assert r.returncode == 0, r.stderr
    pkg, sim, config = r.stdout.split()
    site = install / "quad_control" / "lib"
    assert Path(pkg).is_relative_to(site), pkg
    assert Path(sim).is_relative_to(site), sim
    assert Path(config) == install / "quad_control" / "share" / "quad_control" / "config"


def _player_bag(path: Path) -> Path:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from quad_control.bag.writer import BagWriter

    with BagWriter(path) as bag:
        bag.add_topic("/chatter", "std_msgs/msg/String")
        bag.write("/chatter", 1_000_000_000, serialize_message(String(data="hello")))
    return path


def test_every_node_starts_and_stops_cleanly(install: Path, tmp_path: Path) -> None:
    """Each executable alone on its own domain: says it is up (what it waits for), then
    SIGINT -> exit code 0, no traceback."""
    lib = install / "quad_control" / "lib" / "quad_control"
    params = {
        "bag_recorder": {"output": str(tmp_path / "rec_bag")},
        # one message; nobody subscribes, so it waits (wait_for_subscribers) until SIGINT
        "bag_player": {"bag": str(_player_bag(tmp_path / "play_bag")),
                       "wait_for_subscribers": 1},
    }
    procs: dict[str, NodeProcess] = {}
    try:
        for node in (*NODES, *BAG_NODES):
            args = []
            if node in params:
                f = write_params_file(tmp_path / f"{node}.yaml", node, params[node])
                args = ["--params-file", str(f)]
            procs[node] = NodeProcess(node, args, ros_env(free_domain_id()),
                                      tmp_path / f"{node}.log",
                                      command=_in_install(install, [str(lib / node)]))
        pending = dict(procs)
        deadline = time.monotonic() + 60.0
        while pending:
            for node, p in list(pending.items()):
                if UP[node] in p.log_text():
                    del pending[node]
                elif not p.alive():
                    pytest.fail(f"{node} exited with {p.returncode} before it was up:\n"
                                f"{p.log_tail(30)}")
            if time.monotonic() > deadline:
                pytest.fail("not up within 60 s: " + ", ".join(
                    f"{n}:\n{p.log_tail(10)}" for n, p in pending.items()))
            time.sleep(0.1)
        codes = {node: p.stop(signal.SIGINT, timeout=15.0) for node, p in procs.items()}
    finally:
        for p in procs.values():
            if p.alive():
                p.stop(signal.SIGKILL)
    logs = {node: p.log_text() for node, p in procs.items()}
    assert codes == dict.fromkeys(procs, 0), {n: logs[n][-2000:] for n, c in codes.items()
                                              if c != 0}
    for node, text in logs.items():
        assert "Traceback" not in text, f"{node}:\n{text}"


def test_installed_node_reads_the_installed_config(install: Path, tmp_path: Path) -> None:
    """A marked value in the install's share/quad_control/config/mixer.yaml reaches the
    installed mixer (refused with exit 2, naming it): the node reads the install's defaults,
    not this checkout's."""
    f = install / "quad_control" / "share" / "quad_control" / "config" / "mixer.yaml"
    original = f.read_text()
    assert "method: inverse" in original
    f.write_text(original.replace("method: inverse", "method: from_the_install_share"))
    try:
        exe = install / "quad_control" / "lib" / "quad_control" / "mixer"
        p = NodeProcess("mixer", [], ros_env(free_domain_id()), tmp_path / "mixer.log",
                        command=_in_install(install, [str(exe)]))
        try:
            code = p.popen.wait(60)
        finally:
            p.stop(signal.SIGKILL)
    finally:
        f.write_text(original)
    assert code == 2, p.log_text()
    assert "from_the_install_share" in p.log_text()
