"""Shared node plumbing: start-up and shutdown, QoS, validated parameters.

Every node:

- declares its parameters from the shipped ``config/<node>.yaml`` (the defaults), with a
  description and, for scalars, a range; a ``--params-file`` overrides them as usual;
- validates the whole set at start-up with the core's validation (an invalid file stops the
  node with exit code 2 and a message naming the parameter, the value and the bound) and on
  every runtime change (a refused change is logged and the old value kept);
- exits with code 0 and no traceback on SIGINT/SIGTERM.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from quad_control.config import default_params
from quad_control.nodes import timing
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
SYNC_MODES = ("lockstep", "latest")
SYNC_DESCRIPTION = ("lockstep (pair tick inputs in order) or latest (newest sample, others "
                    "held; for dynamics_sim realtime); read-only")
#: Environment variable that selects the nodes' executor (see :func:`make_executor`).
EXECUTOR_ENV = "QUAD_EXECUTOR"
#: /clock, as rosgraph expects it.
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=10)


def _show(value) -> str:
    """A parameter value as the user wrote it (lists, not array('d', ...))."""
    if isinstance(value, str | bytes | bool | int | float) or value is None:
        return repr(value)
    try:
        return repr(list(value))
    except TypeError:
        return repr(value)


class QuadNode(Node):
    """Base class: parameters from ``config/<node_name>.yaml`` validated by ``validate``.

    Subclasses set ``NODE_NAME``, ``DESCRIPTIONS`` (name -> text), ``RANGES`` (name -> (lo, hi)),
    ``READ_ONLY`` (names fixed after start), and implement :meth:`validate` (raise
    :class:`InputError`) and :meth:`apply` (take a validated set at run time).
    """

    NODE_NAME = "quad_node"
    DESCRIPTIONS: dict[str, str] = {}
    RANGES: dict[str, tuple[float, float]] = {}
    READ_ONLY: frozenset[str] = frozenset()

    def __init__(self) -> None:
        #: opt-in callback timing (QUAD_CALLBACK_TIMING=1), printed by destroy_node
        self._cb_timer = timing.CallbackTimer(self.NODE_NAME) if timing.enabled() else None
        super().__init__(self.NODE_NAME)
        defaults = default_params(self.NODE_NAME)
        for name, value in defaults.items():
            desc = ParameterDescriptor(
                description=self.DESCRIPTIONS.get(name, f"see config/{self.NODE_NAME}.yaml"),
                read_only=name in self.READ_ONLY,
                dynamic_typing=True,
            )
            if name in self.RANGES and isinstance(value, float):
                lo, hi = self.RANGES[name]
                desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi)]
            self.declare_parameter(name, value, desc)
        self.params = {n: self.get_parameter(n).value for n in defaults}
        self.check_sync(self.params)  # read-only, so checked once here for every chain node
        self.validate(self.params)  # raises InputError: main() reports and exits 2
        self.add_on_set_parameters_callback(self._on_set)

    @property
    def latest(self) -> bool:
        """``sync: latest``: tick inputs are sampled and held, not paired in order."""
        return self.params.get("sync", "lockstep") == "latest"

    def tick_qos(self) -> QoSProfile:
        """QoS of the tick inputs: :data:`CONTROL_QOS` (lockstep) or :data:`LATEST_QOS`."""
        return LATEST_QOS if self.latest else CONTROL_QOS

    @staticmethod
    def check_sync(params: dict) -> None:
        """``sync`` (chain nodes only) must be one of :data:`SYNC_MODES`."""
        if params.get("sync", "lockstep") not in SYNC_MODES:
            raise InputError(f"sync: {params['sync']!r}, allowed: {', '.join(SYNC_MODES)}")

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        if getattr(self, "_cb_timer", None) is not None:
            callback = self._cb_timer.wrap(topic, callback)
        return super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)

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
        candidate = dict(self.params)
        for p in changes:
            candidate[p.name] = p.value
        try:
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
        """Every ``period`` s of wall time with no progress, say what the node waits for."""
        self._progress = False

        def tick() -> None:
            if not self._progress:
                missing = what()
                if missing:
                    self.get_logger().info("waiting for " + ", ".join(missing))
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
    from quad_control.nodes.executor import LeanExecutor

    return LeanExecutor(context=context)


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Start, spin until SIGINT/SIGTERM, stop cleanly. Returns the exit code."""
    rclpy.init(args=args)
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
