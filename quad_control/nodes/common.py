"""Shared node plumbing: start-up and shutdown, QoS, validated parameters.

Every node:

- declares the parameters of its schema (:mod:`quad_control.schema`) with a descriptor
  (description with unit and bounds, read-only, and for scalars a range), at the values of
  the shipped ``config/<node>.yaml`` (generated from the schema); a ``--params-file`` or
  ``-p`` overrides them as usual (an unknown name is refused with the close matches, an int
  where a float is expected is taken as the float);
- validates the whole set at start-up, first field by field against the schema
  (:func:`quad_control.schema.check`), then across fields with the node's ``validate`` and
  the core's validation (an invalid file stops the node with exit code 2 and a message naming
  the parameter, the value and the bound), and the same on every runtime change (a refused
  change is logged and the old value kept);
- exits with code 0 and no traceback on SIGINT/SIGTERM;
- reports its state and per-topic publish counts on ``/quad/status``
  (:mod:`quad_control.nodes.status`): every publisher it creates counts its messages.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from quad_control import schema
from quad_control.config import default_params
from quad_control.nodes import timing
from quad_control.nodes.executor import LeanExecutor
from quad_control.nodes.status import CountingPublisher, NodeStatus
from quad_sim.validation import InputError

#: Control path and truth: every message counts (lockstep pairs the n-th of each stream).
#: Transient-local so that nothing published before a subscriber matched is lost at start-up.
CONTROL_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Setpoint and disturbance schedules: late joiners get what was already published.
SCHEDULE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST, depth=1000,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Tick inputs under ``sync: latest`` (the simulator in realtime mode): only the newest sample
#: matters, so a slow node reads it instead of working through a backlog in its DDS reader.
#: Best effort and volatile (compatible with the reliable, transient-local publishers, so a
#: recorder still gets every message).
LATEST_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, depth=1,
                        durability=DurabilityPolicy.VOLATILE)
#: Values of the ``sync`` parameter of the chain nodes (see :mod:`quad_control.nodes.sync`).
SYNC_MODES = schema.SYNC_MODES
#: Environment variable that selects the nodes' executor (see :func:`make_executor`).
EXECUTOR_ENV = "QUAD_EXECUTOR"
#: /clock: reliable and volatile as rosgraph publishes it, but keep-last 1000 (not 10): a
#: reliable writer overwrites what a slow reader has not acknowledged yet once its history is
#: full, and the recorder must get every tick. A best-effort subscriber still matches.
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=1000)


#: int64 bounds of an :class:`IntegerRange` without a lower / upper bound
_INT64 = (-(2**63), 2**63 - 1)


def descriptor(p: schema.Param) -> ParameterDescriptor:
    """The ROS descriptor of a schema parameter: description with unit and bounds, read-only,
    and for a bounded float / int scalar a ``floating_point_range`` / ``integer_range``
    (an infinite side for a missing bound). Dynamic typing: an int typed for a float reaches
    :func:`quad_control.schema.check`, which takes it as the float."""
    d = ParameterDescriptor(description=p.summary(), read_only=p.read_only,
                            dynamic_typing=True)
    if p.bounded and p.type == "float":
        d.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if p.lo is None else float(p.lo),
            to_value=math.inf if p.hi is None else float(p.hi), step=0.0)]
    elif p.bounded and p.type == "int":
        d.integer_range = [IntegerRange(
            from_value=_INT64[0] if p.lo is None else int(p.lo),
            to_value=_INT64[1] if p.hi is None else int(p.hi), step=1)]
    return d


def _show(value) -> str:
    """A parameter value as the user wrote it (lists, not array('d', ...))."""
    if isinstance(value, str | bytes | bool | int | float) or value is None:
        return repr(value)
    try:
        return repr(list(value))
    except TypeError:
        return repr(value)


class QuadNode(Node):
    """Base class: the parameters of the node's schema (:data:`quad_control.schema.SCHEMAS`),
    checked field by field by :func:`quad_control.schema.check`, then by ``validate``.

    Subclasses set ``NODE_NAME`` (a schema's node name) and implement :meth:`validate` (the
    rules across fields on a checked dict; raise :class:`InputError`) and :meth:`apply` (take
    a validated set at run time).
    """

    NODE_NAME = "quad_node"

    def __init__(self) -> None:
        #: opt-in callback timing (QUAD_CALLBACK_TIMING=1), printed by destroy_node
        self._cb_timer = timing.CallbackTimer(self.NODE_NAME) if timing.enabled() else None
        super().__init__(self.NODE_NAME)
        self.status = NodeStatus(self)  # /quad/status: state and per-topic counts
        self.schema = schema.schema_of(self.NODE_NAME)
        # checked before declaring (raises InputError: main() reports and exits 2), so that a
        # bad value is refused with the schema's message, not rclpy's range exception
        self.params = self._start_params()
        for p in self.schema.params:  # at the checked (converted) values
            self.declare_parameter(p.name, self.params[p.name], descriptor(p),
                                   ignore_override=True)
        self.validate(self.params)  # raises InputError: main() reports and exits 2
        self.add_on_set_parameters_callback(self._on_set)

    def _start_params(self) -> dict:
        """The shipped ``config/<node>.yaml`` with this node's overrides (``--params-file``,
        ``-p``) on top, checked against the schema."""
        given = default_params(self.NODE_NAME)
        for name, p in getattr(self, "_parameter_overrides", {}).items():
            if self.has_parameter(name) or name.startswith("qos_overrides."):
                continue  # rclpy's own (use_sim_time, ...), declared by rclpy
            given[name] = p.value
        return schema.check(self.schema, given)

    @property
    def latest(self) -> bool:
        """``sync: latest``: tick inputs are sampled and held, not paired in order."""
        return self.params.get("sync", "lockstep") == "latest"

    def tick_qos(self) -> QoSProfile:
        """QoS of the tick inputs: :data:`CONTROL_QOS` (lockstep) or :data:`LATEST_QOS`."""
        return LATEST_QOS if self.latest else CONTROL_QOS

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        if getattr(self, "_cb_timer", None) is not None:
            callback = self._cb_timer.wrap(topic, callback)
        return super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        """A :class:`~quad_control.nodes.status.CountingPublisher`, its count reported on
        ``/quad/status`` (rclpy's own publishers, created before ``self.status``, are not)."""
        status = getattr(self, "status", None)
        if status is None:
            return super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        kwargs.setdefault("publisher_class", CountingPublisher)
        return status.count(super().create_publisher(msg_type, topic, qos_profile, **kwargs))

    def destroy_node(self) -> None:
        if getattr(self, "_cb_timer", None) is not None:
            print(self._cb_timer.line(), flush=True)
            self._cb_timer = None
        super().destroy_node()

    # -- to override
    def validate(self, params: dict) -> object:
        return params

    def apply(self, params: dict, validated: object) -> None:
        pass

    # --
    def _on_set(self, changes) -> SetParametersResult:
        changes = [p for p in changes if p.name in self.params]  # not rclpy's own
        if not changes:
            return SetParametersResult(successful=True)
        candidate = dict(self.params)
        for p in changes:
            candidate[p.name] = p.value
        try:
            candidate = schema.check(self.schema, candidate)
            validated = self.validate(candidate)
        except (InputError, KeyError, TypeError, ValueError) as exc:
            names = ", ".join(f"{p.name} = {_show(p.value)}" for p in changes)
            self.get_logger().error(f"refused parameter change {names}: {exc}; keeping the old "
                                    "value")
            return SetParametersResult(successful=False, reason=str(exc))
        self.params = candidate
        self.apply(candidate, validated)
        self.get_logger().info("parameters changed: " +
                               ", ".join(f"{p.name} = {_show(p.value)}" for p in changes))
        return SetParametersResult(successful=True)

    def waiting_log(self, what: Callable[[], list[str]], period: float = 2.0) -> None:
        """Every ``period`` s of wall time with no progress, say what the node waits for (log
        and ``waiting_for`` on ``/quad/status``; '' after a period with progress)."""
        self._progress = False

        def tick() -> None:
            missing = [] if self._progress else what()
            if missing:
                self.get_logger().info("waiting for " + ", ".join(missing))
            self.status.update(waiting_for=", ".join(missing))
            self._progress = False

        self.create_timer(period, tick)

    def progressed(self) -> None:
        self._progress = True

    def topic_state(self, topic: str, publisher: bool = True) -> str:
        n = self.count_publishers(topic) if publisher else self.count_subscribers(topic)
        role = "publisher" if publisher else "subscriber"
        return f"{topic} ({n} {role}{'s' if n != 1 else ''})"


def make_executor(context=None, kind: str | None = None):
    """``kind`` ``"lean"``: :class:`~quad_control.nodes.executor.LeanExecutor`; ``"stock"``:
    rclpy's SingleThreadedExecutor (to compare, or if a future rclpy breaks the fast path).
    Without ``kind``, ``QUAD_EXECUTOR`` in the environment chooses (default lean). Used by
    every node, the test harness and the bare ring."""
    kind = kind or os.environ.get(EXECUTOR_ENV, "lean")
    if kind == "stock":
        return SingleThreadedExecutor(context=context)

    return LeanExecutor(context=context)


def _arguments_error(exc: Exception) -> str:
    """rcl's refusal of a ``--params-file`` / ``-p`` it cannot parse, without the C source
    locations, with a hint for the usual cause (a list mixing ints and floats)."""
    text = str(exc).removeprefix("failed to initialize rcl: ").split(", at /")[0]
    if "Sequence should be of same type" in text:
        text += ("; a list holds one type: write 1.0, not 1, in a list of floats "
                 "(e.g. kp_pos:=[0.9, 0.9, 1.0])")
    return text


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Start, spin until SIGINT/SIGTERM, stop cleanly. Returns the exit code."""
    try:
        rclpy.init(args=args)
    except Exception as exc:  # rcl refuses the command line before any node exists
        if "Couldn't parse" not in str(exc):
            raise
        print(f"[{getattr(factory, 'NODE_NAME', 'node')}] error: {_arguments_error(exc)}",
              file=sys.stderr, flush=True)
        return 2
    node = None
    code = 0
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except InputError as exc:
        print(f"[{getattr(factory, 'NODE_NAME', 'node')}] error: {exc}", file=sys.stderr,
              flush=True)
        code = 2
    except Exception:
        # a callback that was running when SIGINT/SIGTERM shut the context down fails to
        # publish ("context is invalid"): that is the shutdown itself, not an error
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # shutting down anyway
                pass
        rclpy.try_shutdown()
    return code


def main_for(factory: Callable[[], Node]) -> Callable[[], None]:
    """A console-script entry point for a node class."""

    def main(args: list[str] | None = None) -> None:
        sys.exit(run_node(factory, args))

    return main
