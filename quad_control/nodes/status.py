"""``/quad/status``: what every node reports about itself (state and message counts).

Every :class:`~quad_control.nodes.common.QuadNode` publishes a ``diagnostic_msgs/msg/
DiagnosticStatus`` on :data:`STATUS_TOPIC` every :data:`STATUS_PERIOD_S` s of wall time and at
once when its ``state``, ``waiting_for`` or ``failsafe`` changes. ``name`` is the node name,
``hardware_id`` its process id, ``message`` its state, ``level`` OK; ``values`` (KeyValue, all
strings) hold:

==========================  ===================================================================
key                         value
==========================  ===================================================================
``state``                   ``starting`` (constructed, not spinning yet), ``waiting`` (spinning,
                            nothing published yet), ``running``, ``done`` (``dynamics_sim``:
                            the duration is reached)
``published:<topic>``       messages the node has published on ``<topic>`` (every publisher the
                            node created, from its creation on; ``/quad/status`` not counted)
``waiting_for``             what the node waits for ('' when it progressed in the last period;
                            the text of its ``waiting for ...`` log line)
``sim_time_s``              ``dynamics_sim``: simulated time [s] (``repr`` of the float)
``real_time_factor``        ``dynamics_sim``, with ``done``: simulated time over the wall time
                            from the first truth to the last tick
``recorded:<topic>``        ``bag_recorder``: messages written to the bag on ``<topic>``
``refused:<topic>``         messages on ``<topic>`` the node refused (a field failed its check:
                            :mod:`quad_control.nodes.inputs`); absent while none was
``foreign:<topic>``         messages on ``<topic>`` refused because another publisher than the
                            topic's one writer sent them (:mod:`quad_control.nodes.writers`);
                            absent while none was
``writer:<topic>``          the GID of the node's publisher of ``<topic>`` (dotted hex, as the
                            graph's ``endpoint_gid``): what the runner tells its nodes'
                            publishers from foreign ones by
``from:<topic>``            each chain topic the node subscribes to: the GID of the writer it
                            takes ``<topic>`` from ('' before the first message): what the bag
                            player waits for before it exits
``failsafe``                the active failsafe ('' in normal operation; README, Reliability)
``land_detector``           ``cascade_controller`` with a ground: ``flying``, ``ground_contact``,
                            ``maybe_landed``, ``landed`` (:mod:`quad_control.land`)
``flight_phase``, ``armed`` ``cascade_controller`` with a ground: ``disarmed``, ``idle``,
                            ``takeoff``, ``flying``, ``landing``; ``true`` / ``false``
``contact``                 ``dynamics_sim`` with a ground: the last contact event
                            (``touchdown``, ``liftoff``, ``crash``), with
                            ``touchdown_speed_m_s`` and ``touchdown_t_s`` of the last touchdown
``crash``                   ``dynamics_sim``: the crash (time, speed, tilt, which bound), or ''
                            (:mod:`quad_sim.ground`)
``received:<topic>``        schedule topics (``/setpoint/pose``, ``/sim/disturbance``): messages
                            received
``flushed``                 ``bag_recorder``: messages written before its last timer flush
                            (what a SIGKILL leaves readable)
``lost:<topic>``            schedule topics: messages the publisher's history overwrote before
                            delivery (each writer's publication sequence numbers skipped, at
                            least the ``message_lost`` event's count); ``bag_recorder``:
                            messages of ``<topic>`` that reached the graph but not the bag
                            (publication sequence numbers skipped)
==========================  ===================================================================

QoS (:data:`STATUS_QOS`): reliable, transient local, keep-last 10 (a late subscriber still gets
the last reports). The counts cost one Python call per publish (:class:`CountingPublisher`);
the report itself is built only on the timer.

:func:`parse_status` turns a message into a :class:`NodeReport`; :class:`StatusBoard` keeps the
latest reports of every node (what the experiment runner waits on).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from quad_control.nodes.executor import publisher_gid
from quad_control.nodes.writers import gid_text
from quad_control.topics import STATUS

STATUS_TOPIC = STATUS
#: Low rate: reliable and transient local, so the runner gets the last reports whenever it joins.
STATUS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                        depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Wall time [s] between two periodic reports.
STATUS_PERIOD_S = 0.5
STATES = ("starting", "waiting", "running", "done")
PUBLISHED = "published:"
RECORDED = "recorded:"
REFUSED = "refused:"
FOREIGN = "foreign:"
WRITER = "writer:"
#: Keys whose change is reported at once (not only on the timer).
_IMMEDIATE = ("state", "waiting_for", "failsafe", "land_detector", "flight_phase", "armed",
              "contact", "crash")


class CountingPublisher(Publisher):
    """An rclpy publisher that counts what it publishes (``count``); what
    :meth:`QuadNode.create_publisher <quad_control.nodes.common.QuadNode.create_publisher>`
    returns. One extra Python call per publish (measured well under 1 us)."""

    count = 0

    def publish(self, msg) -> None:
        Publisher.publish(self, msg)
        self.count += 1


def _text(value) -> str:
    if isinstance(value, float):
        return repr(value)  # round-trips exactly
    return str(value)


class NodeStatus:
    """The ``/quad/status`` reporter of one node (``node.status``).

    ``update(**values)`` sets values (``state``, ``waiting_for``, ``sim_time_s``, ...; a change
    of ``state`` or ``waiting_for`` publishes at once); ``add_source(fn)`` adds a callable
    returning more ``{key: value}`` read at each report (no per-message cost);
    :meth:`count` registers a :class:`CountingPublisher`. The first timer tick moves
    ``starting`` to ``waiting`` (the node spins); a report with any published message moves
    ``starting``/``waiting`` to ``running``.
    """

    def __init__(self, node: Node, period: float = STATUS_PERIOD_S) -> None:
        self._node = node
        self._name = node.get_name()
        # Node.create_publisher: not counted; no QoS event handler (one less entity per wait)
        self._pub = Node.create_publisher(
            node, DiagnosticStatus, STATUS_TOPIC, STATUS_QOS,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        self.values: dict[str, object] = {"state": "starting"}
        self.publishers: list[CountingPublisher] = []
        self._sources: list[Callable[[], dict]] = []
        self._sent: tuple = ()
        node.create_timer(period, self._tick)
        self.publish()

    @property
    def state(self) -> str:
        return str(self.values["state"])

    def count(self, pub: CountingPublisher) -> CountingPublisher:
        self.publishers.append(pub)
        self.values[WRITER + pub.topic] = gid_text(publisher_gid(pub))
        return pub

    def add_source(self, fn: Callable[[], dict]) -> None:
        self._sources.append(fn)

    def update(self, **values) -> None:
        self.values.update(values)
        if any(k in values for k in _IMMEDIATE):
            if tuple(str(self.values.get(k, "")) for k in _IMMEDIATE) != self._sent:
                self.publish()

    def published(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for p in self.publishers:
            out[p.topic] = out.get(p.topic, 0) + p.count
        return out

    def _tick(self) -> None:
        if self.values["state"] in ("starting", "waiting"):
            busy = any(p.count for p in self.publishers)
            self.values["state"] = "running" if busy else "waiting"
        self.publish()

    def publish(self) -> None:
        vals = dict(self.values)
        for topic, n in self.published().items():
            vals[PUBLISHED + topic] = n
        for fn in self._sources:
            vals.update(fn())
        self._sent = tuple(str(self.values.get(k, "")) for k in _IMMEDIATE)
        msg = DiagnosticStatus(level=DiagnosticStatus.OK, name=self._name,
                               message=str(vals["state"]), hardware_id=str(os.getpid()),
                               values=[KeyValue(key=k, value=_text(v)) for k, v in vals.items()])
        self._pub.publish(msg)


# ---------------------------------------------------------------------- reading the reports
@dataclass
class NodeReport:
    """One ``/quad/status`` message, parsed."""

    name: str
    state: str
    published: dict[str, int] = field(default_factory=dict)
    recorded: dict[str, int] = field(default_factory=dict)
    refused: dict[str, int] = field(default_factory=dict)
    foreign: dict[str, int] = field(default_factory=dict)
    #: the GIDs of the node's publishers per topic (dotted hex)
    writers: dict[str, str] = field(default_factory=dict)
    values: dict[str, str] = field(default_factory=dict)  # every other key, as sent
    #: the process id (``hardware_id``; '' if not sent)
    pid: str = ""

    @property
    def sim_time_s(self) -> float | None:
        v = self.values.get("sim_time_s")
        return float(v) if v not in (None, "") else None

    @property
    def real_time_factor(self) -> float | None:
        v = self.values.get("real_time_factor")
        return float(v) if v not in (None, "") else None

    @property
    def waiting_for(self) -> str:
        return self.values.get("waiting_for", "")


def parse_status(msg) -> NodeReport:
    """A :class:`NodeReport` from a ``DiagnosticStatus`` (unknown keys kept in ``values``;
    a count that is not an integer raises ValueError)."""
    r = NodeReport(name=msg.name, state=msg.message, pid=msg.hardware_id)
    for kv in msg.values:
        if kv.key.startswith(PUBLISHED):
            r.published[kv.key[len(PUBLISHED):]] = int(kv.value)
        elif kv.key.startswith(RECORDED):
            r.recorded[kv.key[len(RECORDED):]] = int(kv.value)
        elif kv.key.startswith(REFUSED):
            r.refused[kv.key[len(REFUSED):]] = int(kv.value)
        elif kv.key.startswith(FOREIGN):
            r.foreign[kv.key[len(FOREIGN):]] = int(kv.value)
        elif kv.key.startswith(WRITER):
            r.writers[kv.key[len(WRITER):]] = kv.value
        elif kv.key == "state":
            r.state = kv.value
        else:
            r.values[kv.key] = kv.value
    return r


class StatusBoard:
    """The reports of every node as they arrive (:meth:`add`): per node the latest, the one
    before, how many and when (``time.monotonic()``) the latest came."""

    def __init__(self) -> None:
        self.latest: dict[str, NodeReport] = {}
        self.previous: dict[str, NodeReport] = {}
        self.n: dict[str, int] = {}
        self.arrived: dict[str, float] = {}

    def add(self, msg, now: float | None = None) -> NodeReport:
        r = parse_status(msg)
        if r.name in self.latest:
            self.previous[r.name] = self.latest[r.name]
        self.latest[r.name] = r
        self.n[r.name] = self.n.get(r.name, 0) + 1
        self.arrived[r.name] = time.monotonic() if now is None else now
        return r

    def published(self, topic: str) -> int:
        """Messages published on ``topic``, summed over the nodes that report it."""
        return sum(r.published.get(topic, 0) for r in self.latest.values())

    def foreign(self) -> dict[str, int]:
        """Foreign messages refused per topic, summed over the nodes (``foreign:<topic>``)."""
        out: dict[str, int] = {}
        for r in self.latest.values():
            for t, n in r.foreign.items():
                out[t] = out.get(t, 0) + n
        return out

    def topics(self) -> list[str]:
        """Every topic some node reports a publish count of, sorted."""
        return sorted({t for r in self.latest.values() for t in r.published})

    def publishers_of(self, topic: str) -> list[str]:
        return [n for n, r in self.latest.items() if topic in r.published]

    def recorded(self, topic: str, recorder: str = "bag_recorder") -> int:
        r = self.latest.get(recorder)
        return r.recorded.get(topic, 0) if r else 0

    def settled(self, name: str) -> bool:
        """The node's last two reports have the same published counts."""
        a, b = self.previous.get(name), self.latest.get(name)
        return a is not None and b is not None and a.published == b.published

    def unrecorded(self, topics, recorder: str = "bag_recorder") -> dict[str, tuple[int, int]]:
        """``{topic: (published, recorded)}`` for the topics the recorder holds fewer messages of
        than the graph's nodes published (more: it also recorded another publisher's)."""
        out = {}
        for t in topics:
            pub, rec = self.published(t), self.recorded(t, recorder)
            if rec < pub:
                out[t] = (pub, rec)
        return out
