"""Start node processes on an isolated ROS domain and talk to them from this process (the
experiment runner and the topic-level tests both use :class:`RosGraph`)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
import yaml
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from quad_control.nodes.common import CONTROL_QOS, make_executor

_used_ids: set[int] = set()


def free_domain_id() -> int:
    """A ROS_DOMAIN_ID in [1, 100] not used before by this process (pid-seeded)."""
    rng = random.Random(os.getpid() * 7919 + time.time_ns())
    while True:
        d = rng.randint(1, 100)
        if d not in _used_ids:
            _used_ids.add(d)
            return d


def ros_env(domain_id: int) -> dict[str, str]:
    """Environment of an isolated, localhost-only graph."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    return env


def _nest(flat: dict) -> dict:
    out: dict = {}
    for k, v in flat.items():
        d = out
        parts = k.split(".")
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return out


def write_params_file(path: Path, node_name: str, params: dict) -> Path:
    """A ROS parameter file for one node from a flat {name: value} mapping."""
    path.write_text(yaml.safe_dump({node_name: {"ros__parameters": _nest(params)}}))
    return path


class NodeProcess:
    """One node process (``python -m quad_control.nodes.<name> --ros-args ...``)."""

    def __init__(self, name: str, args: list[str], env: dict, log_path: Path,
                 command: list[str] | None = None) -> None:
        self.name = name
        self.log_path = log_path
        self._log = log_path.open("wb")
        cmd = command or [sys.executable, "-m", f"quad_control.nodes.{name}"]
        self.popen = subprocess.Popen([*cmd, "--ros-args", *args], env=env,
                                      stdout=self._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True)

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``sig``; after ``timeout`` s send SIGKILL. Returns the exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        self._log.close()
        return self.popen.returncode

    def log_text(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def log_tail(self, n: int = 20) -> str:
        return "\n".join(self.log_text().splitlines()[-n:])


class Subscription:
    """Messages of one topic collected in the test process."""

    def __init__(self) -> None:
        self.messages: list = []
        self._cv = threading.Condition()

    def _on(self, msg) -> None:
        with self._cv:
            self.messages.append(msg)
            self._cv.notify_all()

    def wait_for(self, n: int = 1, timeout: float = 10.0,
                 until: Callable[[list], bool] | None = None) -> list:
        """Block until ``n`` messages (or ``until(messages)``) or raise TimeoutError."""
        deadline = time.monotonic() + timeout
        with self._cv:
            while not (until(self.messages) if until else len(self.messages) >= n):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"got {len(self.messages)} messages, wanted "
                                       f"{'condition' if until else n}")
                self._cv.wait(left)
            return list(self.messages)


class RosGraph:
    """An isolated ROS graph: node processes plus an rclpy node in this process.

    Parameters
    ----------
    domain_id : int, optional
        Default: :func:`free_domain_id`.
    log_dir : Path, optional
        Where node logs go (default: a temporary folder).
    """

    def __init__(self, domain_id: int | None = None, log_dir: Path | None = None) -> None:
        self.domain_id = domain_id if domain_id is not None else free_domain_id()
        self.env = ros_env(self.domain_id)
        self._tmp = tempfile.TemporaryDirectory(prefix="quad_graph_")
        self.log_dir = Path(log_dir) if log_dir else Path(self._tmp.name)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.processes: list[NodeProcess] = []
        self._node = None
        self._context = None
        self._executor = None
        self._thread = None

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> RosGraph:
        self._start_local()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            for p in self.processes:
                sys.stderr.write(f"\n--- last lines of {p.name} ---\n{p.log_tail(30)}\n")
        self.close()

    def close(self) -> dict[str, int]:
        """Stop every process (SIGINT, then SIGKILL) and the local node; return exit codes."""
        codes = {p.name: p.stop() for p in self.processes}
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=1.0)
        if self._node is not None:
            self._node.destroy_node()
        if self._context is not None:
            rclpy.try_shutdown(context=self._context)
        self._node = self._context = self._executor = None
        return codes

    def _start_local(self) -> None:
        for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
            os.environ[k] = self.env[k]
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=self.domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self._node = rclpy.create_node(f"quad_test_{os.getpid()}", context=self._context)
        self._executor = make_executor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self._context is not None and self._context.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except Exception:  # the context went down under us: the graph is closing
            pass

    # ------------------------------------------------------------------ processes
    def start(self, name: str, params: dict | None = None, params_file: str | Path | None = None,
              extra_args: list[str] | None = None, command: list[str] | None = None
              ) -> NodeProcess:
        """Start node ``name`` (a node of :mod:`quad_control.nodes`, or any with ``command``)."""
        args: list[str] = []
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        if params:
            f = write_params_file(self.log_dir / f"{name}_{len(self.processes)}.yaml", name,
                                  params)
            args += ["--params-file", str(f)]
        args += extra_args or []
        p = NodeProcess(name, args, self.env, self.log_dir / f"{name}_{len(self.processes)}.log",
                        command)
        self.processes.append(p)
        return p

    # ------------------------------------------------------------------ topics
    @property
    def node(self):
        """The rclpy node of the test process."""
        return self._node

    def subscribe(self, topic: str, msg_type, qos=None) -> Subscription:
        sub = Subscription()
        self._node.create_subscription(msg_type, topic, sub._on, qos or CONTROL_QOS)
        return sub

    def publisher(self, topic: str, msg_type, qos=None):
        return self._node.create_publisher(msg_type, topic, qos or CONTROL_QOS)

    def publish(self, topic: str, msg, qos=None) -> None:
        if not hasattr(self, "_pubs"):
            self._pubs = {}
        if topic not in self._pubs:
            self._pubs[topic] = self.publisher(topic, type(msg), qos)
        self._pubs[topic].publish(msg)

    def wait_for_subscriber(self, topic: str, n: int = 1, timeout: float = 15.0) -> None:
        self._wait(lambda: self._node.count_subscribers(topic) >= n, timeout,
                   f"{n} subscriber(s) on {topic}")

    def wait_for_publisher(self, topic: str, n: int = 1, timeout: float = 15.0) -> None:
        self._wait(lambda: self._node.count_publishers(topic) >= n, timeout,
                   f"{n} publisher(s) on {topic}")

    def _wait(self, cond: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            for p in self.processes:
                if not p.alive():
                    raise RuntimeError(f"node {p.name} exited with {p.returncode} while waiting "
                                       f"for {what}:\n{p.log_tail()}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out waiting for {what}")
            time.sleep(0.02)

    def set_parameters(self, node_name: str, values: dict, timeout: float = 10.0):
        """Set parameters of a running node through its parameter service; returns results."""
        cli = self._node.create_client(SetParameters, f"/{node_name}/set_parameters")
        if not cli.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"/{node_name}/set_parameters not available")
        req = SetParameters.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        fut = cli.call_async(req)
        deadline = time.monotonic() + timeout
        while not fut.done():
            if time.monotonic() > deadline:
                raise TimeoutError("set_parameters timed out")
            time.sleep(0.01)
        return fut.result().results
