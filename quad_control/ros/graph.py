"""Start node processes on an isolated ROS domain and talk to them from this process (the
experiment runner and the topic-level tests both use :class:`RosGraph`).

Domain choice (:func:`claim_domain`): a ``ROS_DOMAIN_ID`` set in the environment is used as
is, for every graph of the process (so for a whole ``quad experiment`` run). Otherwise each
graph claims the first free id of :data:`DOMAIN_IDS` with an exclusive, non-blocking
``fcntl.flock`` on ``<tmp>/quad_control_domains_<uid>/<id>.lock``, held for the graph's life
(the kernel drops it when the process dies): two graphs on this machine, in one process or in
parallel runs, never share a domain. The node processes inherit the open lock file, so a node
that outlives its graph (its runner was killed) keeps the id claimed until it exits: a new
graph never joins a stray node of an old one.
"""

from __future__ import annotations

import fcntl
import os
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
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from quad_control.nodes import writers
from quad_control.nodes.common import CONTROL_QOS, make_executor
from quad_sim.validation import InputError

#: The ids a graph claims when ``ROS_DOMAIN_ID`` is not set (0, the ROS default, is left to
#: the user's own nodes; 101 is the highest id whose DDS ports fit below the Linux ephemeral
#: range).
DOMAIN_IDS = range(1, 101)
#: The highest ``ROS_DOMAIN_ID`` rcl accepts.
MAX_DOMAIN_ID = 232
#: Claims of :func:`free_domain_id`, held until this process exits.
_held: list[DomainClaim] = []
#: ROS_DOMAIN_ID values that open graphs with a claimed (not user-given) id wrote into
#: os.environ (not the user's setting), how many such graphs are open, and the value before
#: the first of them (put back when the last one closes)
_env_written: set[str] = set()
_env_graphs = 0
_env_base: str | None = None


def domain_lock_dir() -> Path:
    """The per-user folder of the domain lock files."""
    d = Path(tempfile.gettempdir()) / f"quad_control_domains_{os.getuid()}"
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    return d


class DomainClaim:
    """A ROS domain id and the lock that reserves it (:meth:`release` or process exit frees
    it). ``user_set``: the id came from ``ROS_DOMAIN_ID`` (or the caller), not the lock."""

    def __init__(self, domain_id: int, fh=None, user_set: bool = False) -> None:
        self.domain_id = domain_id
        self.user_set = user_set
        self._fh = fh

    def fileno(self) -> int | None:
        """The lock file's descriptor (None without a lock): node processes inherit it."""
        return self._fh.fileno() if self._fh is not None else None

    def release(self) -> None:
        """Close this process's lock file. The lock itself goes when no process holds the
        file any more (a node process that inherited it and still runs keeps the id claimed:
        no explicit unlock, which would free it for every holder)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _lock(domain_id: int, exclusive: bool):
    """The open lock file of ``domain_id`` locked (non-blocking), or None if it is taken."""
    fh = (domain_lock_dir() / f"{domain_id}.lock").open("a+")
    try:
        fcntl.flock(fh, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        return None
    if exclusive:  # who holds it, for a human looking at the folder
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
    return fh


def user_domain_id() -> int | None:
    """``ROS_DOMAIN_ID`` from the environment (None if unset, empty, or written there by a
    graph of this process); InputError if it is not an id in [0, 232]."""
    given = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not given or given in _env_written:
        return None
    try:
        d = int(given)
    except ValueError:
        d = -1
    if not 0 <= d <= MAX_DOMAIN_ID:
        raise InputError(f"ROS_DOMAIN_ID={given!r}: not a domain id (an integer in "
                         f"[0, {MAX_DOMAIN_ID}]); unset it to let quad_control pick a free one")
    return d


def claim_domain(domain_id: int | None = None) -> DomainClaim:
    """The domain of a new graph: ``domain_id`` if given, else ``ROS_DOMAIN_ID`` if set (both
    used as they are: a shared lock, when free, keeps the automatic choice of other graphs off
    it), else the first id of :data:`DOMAIN_IDS` (from a pid-dependent start, in order,
    wrapping) whose exclusive lock is free. RuntimeError if all 100 are taken."""
    given = domain_id if domain_id is not None else user_domain_id()
    if given is not None:
        fh = _lock(given, exclusive=False)
        if fh is None:
            sys.stderr.write(f"warning: ROS domain {given} (ROS_DOMAIN_ID) is also in use by "
                             "another quad_control graph on this machine\n")
        return DomainClaim(given, fh, user_set=True)
    ids = list(DOMAIN_IDS)
    start = os.getpid() % len(ids)
    for d in ids[start:] + ids[:start]:
        fh = _lock(d, exclusive=True)
        if fh is not None:
            return DomainClaim(d, fh)
    raise RuntimeError(f"no free ROS domain id in {ids[0]}-{ids[-1]} (locks in "
                       f"{domain_lock_dir()}); set ROS_DOMAIN_ID")


def free_domain_id() -> int:
    """A ROS domain id for this process: ``ROS_DOMAIN_ID`` if set, else one claimed by
    :func:`claim_domain` and held until the process exits (never one another graph holds)."""
    c = claim_domain()
    _held.append(c)
    return c.domain_id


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


def _default_stop_signals() -> None:
    """In the child before exec: SIGINT and SIGTERM unblocked and at their default action. A
    signal mask or an ignored disposition is inherited across exec (a test process whose
    thread blocked SIGINT gave nodes that never saw their SIGINT), and the nodes rely on it."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class NodeProcess:
    """One node process (``python -m quad_control.nodes.<name> --ros-args ...``)."""

    def __init__(self, name: str, args: list[str], env: dict, log_path: Path,
                 command: list[str] | None = None, pass_fds: tuple[int, ...] = ()) -> None:
        self.name = name
        self.log_path = log_path
        self._log = log_path.open("wb")
        cmd = command or [sys.executable, "-m", f"quad_control.nodes.{name}"]
        self.popen = subprocess.Popen([*cmd, "--ros-args", *args], env=env,
                                      stdout=self._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True,
                                      pass_fds=pass_fds, preexec_fn=_default_stop_signals)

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
        Default: ``ROS_DOMAIN_ID`` if it is set in the environment (every graph then uses it),
        else an id claimed for this graph's life by :func:`claim_domain` (a lock file per id:
        no other graph on this machine gets it while this one is open).
    log_dir : Path, optional
        Where node logs go (default: a temporary folder).
    wrap : callable, optional
        ``wrap(node_name)`` returns a command prefix for that node's process, for example
        ``["ip", "netns", "exec", "quad_b"]`` (default: none; see ``test/test_netns.py``).
    env_extra : dict, optional
        Added to every node's environment over :func:`ros_env` (for example
        ``{"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}``, which this process's rclpy context
        then uses too, like ``ROS_DOMAIN_ID``).
    """

    def __init__(self, domain_id: int | None = None, log_dir: Path | None = None, *,
                 wrap: Callable[[str], list[str]] | None = None,
                 env_extra: dict[str, str] | None = None) -> None:
        self._claim = claim_domain(domain_id)
        self.domain_id = self._claim.domain_id
        self._wrote_env = False
        self.env = ros_env(self.domain_id)
        self.env.update(env_extra or {})
        self.wrap = wrap
        self._tmp = tempfile.TemporaryDirectory(prefix="quad_graph_")
        self.log_dir = Path(log_dir) if log_dir else Path(self._tmp.name)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.processes: list[NodeProcess] = []
        self._node = None
        self._writer_nodes: dict = {}
        self._context = None
        self._executor = None
        self._thread = None
        self._stop_spin = threading.Event()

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
        # the spin thread ends first, so that no node is destroyed while it waits on it (seen
        # once beside two busy loops: "terminate called without an active exception", exit
        # -6, at the exit of a process whose graph had closed)
        self._stop_spin.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            self._thread = None
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=1.0)
        for n in self._writer_nodes.values():
            n.destroy_node()
        self._writer_nodes.clear()
        if self._node is not None:
            self._node.destroy_node()
        if self._context is not None:
            rclpy.try_shutdown(context=self._context)
        self._node = self._context = self._executor = None
        self._restore_env()
        self._claim.release()
        return codes

    def _restore_env(self) -> None:
        """When the last graph with a claimed id closes, put back the ROS_DOMAIN_ID that was
        in os.environ before the first one wrote its own."""
        global _env_graphs
        if not self._wrote_env:
            return
        self._wrote_env = False
        _env_graphs -= 1
        if _env_graphs == 0:
            if os.environ.get("ROS_DOMAIN_ID") in _env_written:
                if _env_base is None:
                    os.environ.pop("ROS_DOMAIN_ID", None)
                else:
                    os.environ["ROS_DOMAIN_ID"] = _env_base
            _env_written.clear()

    def _start_local(self) -> None:
        global _env_graphs, _env_base
        if not self._claim.user_set:  # os.environ gets an id that is not the user's
            if _env_graphs == 0:
                _env_base = os.environ.get("ROS_DOMAIN_ID")
            _env_graphs += 1
            _env_written.add(self.env["ROS_DOMAIN_ID"])
            self._wrote_env = True
        for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
            os.environ[k] = self.env[k]
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=self.domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self._node = rclpy.create_node(f"quad_test_{os.getpid()}", context=self._context)
        self._executor = make_executor(context=self._context)
        self._executor.add_node(self._node)
        self._stop_spin.clear()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while (not self._stop_spin.is_set() and self._context is not None
                   and self._context.ok()):
                self._executor.spin_once(timeout_sec=0.05)
        except Exception:  # the context went down under us: the graph is closing
            pass

    # ------------------------------------------------------------------ processes
    def start(self, name: str, params: dict | None = None, params_file: str | Path | None = None,
              extra_args: list[str] | None = None, command: list[str] | None = None,
              prefix: list[str] | None = None) -> NodeProcess:
        """Start node ``name`` (a node of :mod:`quad_control.nodes`, or any with ``command``);
        ``prefix``: a command prefix for this process alone (``["nice", "-n", "19"]``), after
        the graph's ``wrap``."""
        args: list[str] = []
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        if params:
            f = write_params_file(self.log_dir / f"{name}_{len(self.processes)}.yaml", name,
                                  params)
            args += ["--params-file", str(f)]
        args += extra_args or []
        before = [*(self.wrap(name) if self.wrap is not None else ()), *(prefix or ())]
        if before:
            command = [*before,
                       *(command or [sys.executable, "-m", f"quad_control.nodes.{name}"])]
        fd = self._claim.fileno()  # the domain stays claimed while the process lives
        p = NodeProcess(name, args, self.env, self.log_dir / f"{name}_{len(self.processes)}.log",
                        command, pass_fds=(fd,) if fd is not None else ())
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

    def deep_publisher(self, topic: str, msg_type, depth: int):
        """A foreign publisher (:meth:`publisher`) of ``topic`` that keeps ``depth`` messages
        for late subscribers (reliable, transient local): a burst published faster than DDS
        delivers it loses nothing."""
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, depth=depth,
                         history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        return self.publisher(topic, msg_type, qos, foreign=True)

    def publisher(self, topic: str, msg_type, qos=None, *, foreign: bool = False):
        """A publisher of ``topic`` in this process. On a chain topic it stands in for the
        topic's writer: it belongs to a node of this process named as the table's (first)
        publisher of the topic, so a node under test takes its messages
        (:mod:`quad_control.nodes.writers`; a node that already takes the topic from
        another writer refuses them as foreign). ``foreign``: on the test process's own
        node instead (a foreign writer of a chain topic)."""
        names = writers.expected_writers(topic)
        node = self._node if foreign or names is None else self._writer_node(names[0])
        return node.create_publisher(msg_type, topic, qos or CONTROL_QOS)

    def _writer_node(self, name: str):
        """The node of this process named ``name`` (created once; never spun: it only
        publishes)."""
        if name not in self._writer_nodes:
            self._writer_nodes[name] = rclpy.create_node(name, context=self._context)
        return self._writer_nodes[name]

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
