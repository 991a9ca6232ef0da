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
  change is logged and the old value kept, also when rclpy itself refuses it: read-only,
  outside the declared range, undeclared);
- checks each ``--params-file`` before rcl reads it (missing, binary, YAML syntax, a key given
  twice, a value outside ``ros__parameters``, a section named like a typo of the node's name):
  exit code 2 and one line naming the file, as for a command line, an rclpy parameter
  (``use_sim_time``) or an environment (``ROS_DOMAIN_ID``) that rcl / rclpy refuse;
- exits with code 0 and no traceback on SIGINT/SIGTERM;
- reports its state and per-topic publish counts on ``/quad/status``
  (:mod:`quad_control.nodes.status`): every publisher it creates counts its messages;
- takes each chain topic only from its one writer (:mod:`quad_control.nodes.writers`): every
  subscription of a topic the table names publishers for is guarded, the rest counted as
  ``foreign:<topic>``.
"""

from __future__ import annotations

import importlib
import math
import os
import signal
import sys
import time
from collections.abc import Callable

import rclpy
import yaml
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from quad_control import schema, topics
from quad_control.config import default_params
from quad_control.nodes import _startup_sigint, convert, inputs, timing, writers
from quad_control.nodes.executor import (
    LeanExecutor,
    StockExecutor,
    attribute_writers,
    take_with_writer,
)
from quad_control.nodes.sequence import SequenceCheck
from quad_control.nodes.status import STATUS_QOS, CountingPublisher, NodeStatus
from quad_control.nodes.throttle import LogThrottle, kind_of
from quad_control.topics import SETPOINT_POSE
from quad_control.yaml_load import load_yaml_file
from quad_sim.validation import InputError

#: Control path and truth: every message counts (lockstep pairs the n-th of each stream).
#: Transient-local so that nothing published before a subscriber matched is lost at start-up.
CONTROL_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Tick inputs in lockstep (the chain nodes' subscriptions): reliable, **keep-all**,
#: transient-local. Keep-all so that a node fed faster than it computes (a bag replayed at
#: full speed, a burst) never drops an unread message from its queue: the reliable protocol
#: holds the rest in the publisher's history until the reader has room.
TICK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Setpoint and disturbance schedules (/setpoint/pose, /sim/disturbance): the nodes'
#: subscriptions, and the profile to publish them with. Reliable and keep-all: a keep-last
#: reader overwrites what its callback has not taken yet, silently (a burst of 10 000 with
#: keep-last 1000: 1 562 arrived, no event); a keep-all reader never does, it holds back the
#: writer instead, so the only loss left is a keep-last *writer* overwriting samples not yet
#: acknowledged, which the reader sees as ``message_lost`` (counted and logged by
#: :func:`schedule_subscription`). Transient-local: late joiners get what was published
#: (Fast DDS keeps at most 5000 samples per writer by default, so its memory stays bounded).
SCHEDULE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_ALL, depth=1,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)


def schedule_subscription(node: QuadNode, msg_type, topic: str, callback: Callable):
    """Subscribe ``node`` to a schedule topic with :data:`SCHEDULE_QOS`, counting what arrives
    (``received:<topic>`` on /quad/status) and what the publisher's history overwrote before
    delivery (``lost:<topic>`` on /quad/status and an ERROR line with the number, at most one
    per second, the last one with the final total).

    Lost messages are counted from each writer's publication sequence numbers
    (:class:`~quad_control.nodes.sequence.SequenceCheck`, messages taken with their writer's
    GID): a number skipped is a message lost. The DDS ``message_lost`` event alone undercounts
    (under load most losses reach the reader as GAPs, which it does not count); the count is
    the larger of the two, so a middleware without sequence numbers still reports the event's."""
    from rclpy.event_handler import SubscriptionEventCallbacks

    counts = {"received": 0, "lost": 0, "event": 0, "logged_lost": 0, "logged_at": -math.inf}
    check = SequenceCheck()

    def log_lost() -> None:
        new = counts["lost"] - counts["logged_lost"]
        if new <= 0:
            return
        counts["logged_lost"], counts["logged_at"] = counts["lost"], time.monotonic()
        node.get_logger().error(
            f"{topic}: {new} messages lost before delivery ({counts['lost']} in all, "
            f"{counts['received']} received): the publisher's history overwrote them before "
            "this node acknowledged them; publish schedules reliable and keep-all (SCHEDULE_QOS)")

    def update_lost() -> None:
        lost = max(counts["event"], check.lost)
        if lost > counts["lost"]:
            counts["lost"] = lost
            if time.monotonic() - counts["logged_at"] >= 1.0:
                log_lost()  # else the timer logs the rest within a second

    def on_message(msg, info) -> None:
        counts["received"] += 1
        if isinstance(info, dict):
            check.add(info.get("publication_sequence_number"), info.get("publisher_gid"))
            update_lost()
        callback(msg)

    def on_lost(status) -> None:
        counts["event"] = int(status.total_count)
        update_lost()

    node.create_timer(1.0, log_lost)
    node.status.add_source(lambda: {f"received:{topic}": counts["received"],
                                    f"lost:{topic}": counts["lost"]})
    sub = node.create_subscription(msg_type, topic, on_message, SCHEDULE_QOS,
                                   event_callbacks=SubscriptionEventCallbacks(
                                       message_lost=on_lost))
    return attribute_writers(sub)


#: Tick inputs under ``sync: latest`` (the simulator in realtime mode): only the newest sample
#: matters, so a slow node reads it instead of working through a backlog in its DDS reader.
#: Best effort and volatile (compatible with the reliable, transient-local publishers, so a
#: recorder still gets every message).
LATEST_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, depth=1,
                        durability=DurabilityPolicy.VOLATILE)
#: What a :data:`LATEST_QOS` subscription of a chain topic really subscribes with: a reader's
#: keep-last depth is shared by every writer of the topic, so at depth 1 a foreign message
#: arriving after the writer's newest would overwrite it; the node takes everything queued
#: instead and keeps the writer's newest (:meth:`QuadNode.create_subscription`).
LATEST_GUARDED_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                                history=HistoryPolicy.KEEP_LAST, depth=1000,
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


def message_class(topic_name: str) -> type:
    """The message class of a topic of the table (:data:`quad_control.topics.TOPICS`:
    ``pkg/msg/Type`` -> ``pkg.msg.Type``)."""
    pkg, _, name = topics.topic(topic_name).type.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def qos_of(topic_name: str) -> QoSProfile:
    """The publisher QoS of a topic of the table (its QoS kind as a profile)."""
    kinds = {"control": CONTROL_QOS, "clock": CLOCK_QOS, "schedule": SCHEDULE_QOS,
             "status": STATUS_QOS}
    return kinds[topics.topic(topic_name).qos]


#: Wall time [s] between two log lines about one kind of refused message on one topic.
REFUSAL_LOG_PERIOD_S = 1.0
#: Characters of a log line or error message at most (a longer one is cut, saying so): a
#: refused 10 MB value must not become a 10 MB line.
MAX_LINE_CHARS = 2000


def short(text: object, limit: int = MAX_LINE_CHARS) -> str:
    """``str(text)`` cut to ``limit`` characters (saying how many were cut)."""
    s = str(text)
    if len(s) <= limit:
        return s
    return f"{s[:limit]}... [{len(s) - limit} more characters cut]"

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
    #: SIGINT also raises KeyboardInterrupt wherever the main thread is (Python's default, on
    #: top of rclpy shutting the context down). False (the recorder): :func:`run_node` makes
    #: the Python-level SIGINT handler a no-op, so SIGINT stops the node the way SIGTERM does
    #: (the executor raises ExternalShutdownException between two callbacks) and never
    #: interrupts a callback halfway (a message taken but not written, a half-written record).
    KEYBOARD_INTERRUPT = True

    def __init__(self) -> None:
        #: opt-in callback timing (QUAD_CALLBACK_TIMING=1), printed by destroy_node
        self._cb_timer = timing.CallbackTimer(self.NODE_NAME) if timing.enabled() else None
        super().__init__(self.NODE_NAME)
        self.status = NodeStatus(self)  # /quad/status: state and per-topic counts
        #: refused messages per topic (``refused:<topic>`` on /quad/status), see :meth:`refuse`
        self.refused: dict[str, int] = {}
        #: every line the node may repeat goes through it (:mod:`quad_control.nodes.throttle`)
        self.throttle = LogThrottle(REFUSAL_LOG_PERIOD_S)
        self.status.add_source(lambda: {f"refused:{t}": n for t, n in self.refused.items()})
        #: the writer check of the chain topics (foreign:<topic> on /quad/status)
        self.writers = writers.WriterGuard(self.graph_writers, self.get_logger().warning,
                                           node=self.NODE_NAME)
        self.status.add_source(self.writers.counts)
        self.status.add_source(self.writers.taken_from)
        self._writers_timer = None
        self.schema = schema.schema_of(self.NODE_NAME)
        # checked before declaring (raises InputError: main() reports and exits 2), so that a
        # bad value is refused with the schema's message, not rclpy's range exception
        self.params = self._start_params()
        for p in self.schema.params:  # at the checked (converted) values
            self.declare_parameter(p.name, self.params[p.name], descriptor(p),
                                   ignore_override=True)
        self.validate(self.params)  # raises InputError: main() reports and exits 2
        self.scheduling = self._apply_scheduling()
        self.add_pre_set_parameters_callback(self._pre_set)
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

    #: SCHED_FIFO priority that ``realtime_priority: -1`` means in realtime mode
    AUTO_FIFO_PRIORITY = 10

    def _apply_scheduling(self) -> str:
        """The ``realtime_priority`` hint (chain nodes): SCHED_FIFO at the given priority, or
        with -1 at :attr:`AUTO_FIFO_PRIORITY` in realtime mode only. Where the OS refuses (no
        CAP_SYS_NICE, no ``sched_setscheduler``) a warning says so and the node runs on the
        normal scheduler. Returns what was applied (``"fifo:<priority>"`` or ``"normal"``)."""
        prio = int(self.params.get("realtime_priority", 0))
        realtime = self.latest or self.params.get("mode") == "realtime"
        if prio < 0:
            prio = self.AUTO_FIFO_PRIORITY if realtime else 0
        if prio == 0:
            return "normal"
        try:
            # every thread of the process (the DDS receive and event threads exist already:
            # sched_setscheduler acts on one thread, and only later ones inherit it)
            try:
                tids = [int(t) for t in os.listdir("/proc/self/task")]
            except OSError:
                tids = [0]
            for tid in tids:
                try:
                    os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(prio))
                except ProcessLookupError:  # a thread that ended meanwhile
                    continue
        except (OSError, AttributeError) as exc:
            self.get_logger().warning(
                f"realtime_priority = {prio}: SCHED_FIFO refused by the OS ({exc}); running on "
                "the normal scheduler (grant CAP_SYS_NICE or set realtime_priority: 0)")
            return "normal"
        return f"fifo:{prio}"

    @property
    def latest(self) -> bool:
        """``sync: latest``: tick inputs are sampled and held, not paired in order."""
        return self.params.get("sync", "lockstep") == "latest"

    def tick_qos(self) -> QoSProfile:
        """QoS of the tick inputs: :data:`TICK_QOS` (lockstep) or :data:`LATEST_QOS`."""
        return LATEST_QOS if self.latest else TICK_QOS

    #: Wall time [s] between two looks at the graph of the guarded topics
    WRITERS_POLL_S = 0.25

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """rclpy's, and for a chain topic (:func:`~quad_control.nodes.writers.
        expected_writers`) the callback is called only for the topic's one writer (the
        messages are taken with their writer's GID). With :data:`LATEST_QOS` it subscribes
        with :data:`LATEST_GUARDED_QOS` and each callback gets the writer's newest message of
        all those queued when it runs (what depth 1 gives when there is one writer)."""
        if getattr(self, "_cb_timer", None) is not None:
            callback = self._cb_timer.wrap(topic, callback)
        guard = getattr(self, "writers", None)
        if guard is None or writers.expected_writers(topic) is None:
            return super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)
        made: list = []
        more = None
        if qos_profile == LATEST_QOS:  # newest only: take what is queued, keep the writer's
            qos_profile = LATEST_GUARDED_QOS

            def more():
                return take_with_writer(made[0])

        sub = super().create_subscription(msg_type, topic, guard.wrap(topic, callback, more),
                                          qos_profile, **kwargs)
        made.append(sub)
        if self._writers_timer is None:
            self._writers_timer = self.create_timer(self.WRITERS_POLL_S, guard.poll)
        return attribute_writers(sub)

    def graph_writers(self, topic: str) -> list[writers.Endpoint]:
        """The publishers of ``topic`` the graph shows (node, namespace, GID)."""
        return [writers.Endpoint(i.node_name, i.node_namespace, bytes(i.endpoint_gid))
                for i in self.get_publishers_info_by_topic(topic)]

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        """A :class:`~quad_control.nodes.status.CountingPublisher`, its count reported on
        ``/quad/status`` (rclpy's own publishers, created before ``self.status``, are not)."""
        status = getattr(self, "status", None)
        if status is None:
            return super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        kwargs.setdefault("publisher_class", CountingPublisher)
        return status.count(super().create_publisher(msg_type, topic, qos_profile, **kwargs))

    def publisher_for(self, topic_name: str):
        """A publisher of a topic of the table, with its message type and QoS from there."""
        return self.create_publisher(message_class(topic_name), topic_name, qos_of(topic_name))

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
    def _pre_set(self, changes) -> list:
        """rclpy refuses a read-only parameter, a value outside a declared range and an
        undeclared name before any on-set callback runs, and says so only to the caller: log
        those refusals here (this runs first), naming the parameter, the value and why. The
        list is returned as given (rclpy then refuses, or :meth:`_on_set` checks the rest)."""
        for p in changes:
            why = self._refused_by_rclpy(p)
            if why:
                self.error_throttled(f"param:{p.name}", f"refused parameter change {p.name} = "
                                     f"{_show(p.value)}: {why}; keeping the old value")
        return changes

    def _refused_by_rclpy(self, p) -> str:
        """Why rclpy's own checks will refuse ``p`` ('' if they will not)."""
        from rclpy.parameter import Parameter

        if not self.has_parameter(p.name):
            if p.name.startswith("qos_overrides."):
                return "QoS overrides are read-only (set at start-up only)"
            return "not a parameter of this node; " + schema.unknown_message(
                self.NODE_NAME, p.name, self.schema.names).split("; ", 1)[1]
        try:
            d = self.describe_parameter(p.name)
        except Exception:  # (not declared after all)
            return ""
        if d.read_only:
            return "read-only (fixed at start-up; restart the node with the new value)"
        if not d.dynamic_typing and p.type_ != Parameter.Type.NOT_SET and \
                p.type_.value != d.type:
            return f"wrong type {p.type_.name}, expected {Parameter.Type(d.type).name}"
        bounds = None
        if p.type_ == Parameter.Type.DOUBLE and d.floating_point_range:
            r = d.floating_point_range[0]
            bounds = (r.from_value, r.to_value)
        elif p.type_ == Parameter.Type.INTEGER and d.integer_range:
            r = d.integer_range[0]
            bounds = (r.from_value, r.to_value)
        if bounds is not None:
            lo, hi = min(bounds), max(bounds)
            v = p.value
            edge = math.isclose(v, lo, rel_tol=self.PARAM_REL_TOL) or \
                math.isclose(v, hi, rel_tol=self.PARAM_REL_TOL)
            if not edge and not lo < v < hi:
                text = (self.schema.param(p.name).range_text() if p.name in self.schema.names
                        else f"[{lo}, {hi}]")
                return f"{v} is outside the declared range {text}"
        return ""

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
            self.error_throttled("param:" + ",".join(p.name for p in changes),
                                 f"refused parameter change {names}: {exc}; keeping the old value")
            return SetParametersResult(successful=False, reason=short(exc))
        self.params = candidate
        self.apply(candidate, validated)
        self.log_throttled("info", "param changed", "parameters changed: " +
                           ", ".join(f"{p.name} = {_show(p.value)}" for p in changes))
        return SetParametersResult(successful=True)

    def refuse(self, topic: str, reason: object, consequence: str = "ignored") -> None:
        """A message on ``topic`` failed a check (``reason`` names the field and the bound):
        count it (``refused:<topic>`` on /quad/status) and log it at ERROR, at most once per
        :data:`REFUSAL_LOG_PERIOD_S` s of wall time per topic and kind of fault (the reason
        with its numbers masked), with the number of such refusals since the previous line.
        The caller has changed no state."""
        self.refused[topic] = self.refused.get(topic, 0) + 1
        quiet = self.throttle.admit(topic + kind_of(str(reason)))  # one line per kind of fault
        if quiet is None:
            return
        more = f" ({quiet} more like it since the last line)" if quiet else ""
        self.get_logger().error(f"{topic} refused: {short(reason)}; {consequence}{more} "
                                f"[{self.refused[topic]} refused on {topic} in all]")

    def checked(self, topic: str, check: Callable[[], object], gate=None,
                stamp: Callable[[object], float] = lambda s: s.stamp,
                consequence: str = "ignored"):
        """:func:`quad_control.nodes.inputs.take`: run ``check()`` (a
        :mod:`quad_control.nodes.inputs` check of one message, returning its sample), then the
        stream's :class:`~quad_control.nodes.inputs.StampGate` on ``stamp(sample)``; on
        :class:`InputError` :meth:`refuse` and return None (nothing changed), else return the
        sample (a re-synchronised stream is logged, throttled)."""
        try:
            sample = inputs.take(check, gate, stamp)
        except InputError as exc:
            self.refuse(topic, exc, consequence)
            return None
        if gate is not None and gate.resynced:
            self.warn_throttled("resync:" + gate.topic, gate.resynced)
        return sample

    def take_setpoint(self, schedule, msg) -> None:
        """A ``/setpoint/pose`` message into ``schedule`` (a
        :class:`~quad_control.loop.stages.SetpointSchedule`): world ENU, effective from its
        stamp. Refused (nothing changed, ERROR naming the field and the bound,
        ``refused:/setpoint/pose`` counted): frame_id not "world", a stamp with nanosec >= 1e9,
        and what the schedule refuses (non-finite, position beyond +-1000 m, quaternion norm
        not 1 +- 1e-3, stamp < 0). One that arrives after a newer one took effect: WARN,
        superseded."""
        t, p, q = convert.pose_parts(msg)
        try:
            inputs.check_schedule_header("setpoint", msg.header, "setpoints are world ENU poses")
            stored = schedule.add(t, p, q)
        except InputError as exc:
            self.refuse(SETPOINT_POSE, exc, "keeping the current setpoint")
            return
        if not stored:
            self.warn_throttled("/setpoint/pose superseded", (
                f"/setpoint/pose: setpoint stamped t={t:.3f} s arrived after a newer one took "
                f"effect (tick t={schedule.now:.3f} s): superseded, not flown"))
            return
        pos = [round(float(x), 3) for x in p]
        self.log_throttled("info", "setpoint", f"setpoint from t={t:.3f} s: position {pos} m")

    def log_throttled(self, level: str, key: str, text: str) -> None:
        """A line at ``level`` (``info``, ``warning``, ``error``) at most once per
        :data:`REFUSAL_LOG_PERIOD_S` s of wall time per ``key`` (with the number of repeats not
        logged in between); long values in ``text`` are cut (:func:`short`)."""
        quiet = self.throttle.admit(f"{level}:{key}")
        if quiet is None:
            return
        line = short(text) + (f" ({quiet} more since the last line)" if quiet else "")
        # one call site per severity: rclpy refuses a call site whose severity changes
        # ("Logger severity cannot be changed between calls")
        log = self.get_logger()
        if level == "error":
            log.error(line)
        elif level == "warning":
            log.warning(line)
        else:
            log.info(line)

    def warn_throttled(self, key: str, text: str) -> None:
        """:meth:`log_throttled` at WARN."""
        self.log_throttled("warning", key, text)

    def error_throttled(self, key: str, text: str) -> None:
        """:meth:`log_throttled` at ERROR."""
        self.log_throttled("error", key, text)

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
    rclpy's SingleThreadedExecutor (:class:`~quad_control.nodes.executor.StockExecutor`: to
    compare, or if a future rclpy breaks the fast path).
    Without ``kind``, ``QUAD_EXECUTOR`` in the environment chooses (default lean). Used by
    every node, the test harness and the bare ring."""
    kind = kind or os.environ.get(EXECUTOR_ENV, "lean")
    if kind == "stock":
        return StockExecutor(context=context)

    return LeanExecutor(context=context)


def _arguments_error(exc: Exception) -> str:
    """rcl's refusal of a ``--params-file`` / ``-p`` it cannot parse, without the C source
    locations, with a hint for the usual cause (a list mixing ints and floats)."""
    text = str(exc).removeprefix("failed to initialize rcl: ").split(", at /")[0]
    if "Sequence should be of same type" in text:
        text += ("; a list holds one type: write 1.0, not 1, in a list of floats "
                 "(e.g. kp_pos:=[0.9, 0.9, 1.0])")
    return text


def params_files(argv: list[str]) -> list[str]:
    """The ``--params-file`` paths of the ROS arguments in ``argv``."""
    out, ros = [], False
    for i, a in enumerate(argv):
        if a == "--ros-args":
            ros = True
        elif a == "--":
            ros = False
        elif ros and a == "--params-file" and i + 1 < len(argv):
            out.append(argv[i + 1])
    return out


def _sections(source: str, data: dict, path: tuple = ()) -> list[tuple[str, object]]:
    """``(node name pattern, ros__parameters)`` of every section of a ROS parameter file;
    InputError for a value outside any ``ros__parameters`` (a misspelt key)."""
    import difflib

    out = []
    for key, value in data.items():
        here = (*path, str(key))
        if key == "ros__parameters":
            out.append(("/".join(path), value))
        elif isinstance(value, dict):
            out += _sections(source, value, here)
        else:
            close = [k for k in here if difflib.get_close_matches(k, ["ros__parameters"],
                                                                  n=1, cutoff=0.7)]
            hint = (f"did you mean ros__parameters, not {close[0]!r}?" if close else
                    "expected <node name>: ros__parameters: {name: value}")
            raise InputError(f"{source}: {'.'.join(here)}: {value!r} is outside any "
                             f"'ros__parameters:' section; {hint}")
    return out


def check_params_file(node_name: str, path: str) -> None:
    """Refuse a node's ``--params-file`` before rcl reads it: missing, unreadable or binary,
    a YAML syntax error, a key given twice (rcl keeps the last silently), a value outside
    ``ros__parameters``, or a section name that is a typo of this node's name (rcl would
    silently apply nothing). Unknown names inside ``ros__parameters`` of the sections that
    apply (``/**``, ``<node_name>``, ``/<namespace>/<node_name>``) are refused by
    :meth:`QuadNode._start_params`."""
    import difflib


    source = f"params file {path}"
    data = load_yaml_file(path, "params file")
    if data is None:
        return
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a mapping of node names to "
                         "'ros__parameters:' at the top level")
    known = set(schema.SCHEMAS)
    for name, values in _sections(source, data):
        if values is not None and not isinstance(values, dict):
            raise InputError(f"{source}: {name}: ros__parameters must be a mapping "
                             "{name: value}")
        last = name.strip("/").split("/")[-1]
        if "*" in name or last == node_name or last in known:
            continue
        if difflib.get_close_matches(last, [node_name], n=1, cutoff=0.75):
            raise InputError(f"{source}: section {name!r} names no node (this file's "
                             f"parameters would apply to nothing); did you mean "
                             f"{node_name!r}? ('{node_name}:' or '/**:')")


def float_lists(node_name: str, argv: list[str]) -> list[str]:
    """``-p name:=[0.9, 0.9, 1]`` as users type it: rcl refuses a list that mixes ints and
    floats, so for a ``float_array`` parameter of the node's schema every entry is written as
    a float before rcl parses the command line. Anything else is left as it is."""
    try:
        sch = schema.schema_of(node_name)
    except (KeyError, InputError):
        return argv
    floats = {p.name for p in sch.params if p.type == "float_array"}
    out = list(argv)
    for i in range(len(out) - 1):
        if out[i] not in ("-p", "--param") or ":=" not in out[i + 1]:
            continue
        key, _, value = out[i + 1].partition(":=")
        if key not in floats or not value.strip().startswith("["):
            continue
        try:
            items = yaml.safe_load(value)
        except yaml.YAMLError:
            continue
        if isinstance(items, list) and items and all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in items):
            out[i + 1] = f"{key}:=[{', '.join(repr(float(x)) for x in items)}]"
    return out


#: SIGINTs seen by :func:`_no_keyboard_interrupt` (one before rclpy.init is acted on after it)
_SIGINTS: list[int] = []


def _no_keyboard_interrupt(signum, frame) -> None:
    """Python-level SIGINT handler of a node with ``KEYBOARD_INTERRUPT = False``: only note it;
    rclpy's own handler, which runs first, has shut the context down (see
    :attr:`QuadNode.KEYBOARD_INTERRUPT`)."""
    _SIGINTS.append(signum)


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Start, spin until SIGINT/SIGTERM, stop cleanly. Returns the exit code: 2, with one
    line naming the cause (cut to :data:`MAX_LINE_CHARS`) and no traceback, for a command
    line, params file, parameter value or environment the node refuses; 0 on SIGINT at any
    time, start-up included (no KeyboardInterrupt traceback)."""
    name = getattr(factory, "NODE_NAME", "node")
    try:
        _restore_sigint()
        return _run_node(factory, name, args)
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return 0


def _restore_sigint() -> None:
    """Python's own SIGINT handler again (KeyboardInterrupt), in place of the one
    :mod:`quad_control.nodes` installs for the imports of a node executable."""
    try:
        if signal.getsignal(signal.SIGINT) is _startup_sigint:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    except ValueError:  # not the main thread
        pass


def _error(name: str, text: object) -> None:
    print(f"[{name}] error: {short(text)}", file=sys.stderr, flush=True)


def _run_node(factory: Callable[[], Node], name: str, args: list[str] | None) -> int:
    try:
        for f in params_files(sys.argv[1:] if args is None else list(args)):
            check_params_file(name, f)
    except InputError as exc:
        _error(name, exc)
        return 2
    args = float_lists(name, sys.argv if args is None else list(args))
    if not getattr(factory, "KEYBOARD_INTERRUPT", True):
        # before rclpy.init: rclpy's SIGINT handler chains to the one installed here
        try:
            signal.signal(signal.SIGINT, _no_keyboard_interrupt)
        except ValueError:  # not the main thread: Python delivers no signal here anyway
            pass
    try:
        rclpy.init(args=args)
    except Exception as exc:  # rcl refuses the command line or the environment (no node yet)
        _error(name, _arguments_error(exc))
        return 2
    if _SIGINTS:  # a SIGINT before rclpy's handler was there: stop as it would have
        rclpy.try_shutdown()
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
        _error(name, exc)
        code = 2
    except rclpy.exceptions.ParameterException as exc:  # rclpy's own (use_sim_time, ...)
        _error(name, f"parameter refused by rclpy: {exc}")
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
