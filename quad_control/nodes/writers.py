"""One writer per chain topic: which publisher a node takes a topic's messages from (pure).

Each control-path topic of the table (:data:`quad_control.topics.TOPICS`, a topic with
``publishers``) has one expected writer: a publisher of a node the table names (or
``bag_player``, which replays a bag onto the topics). A node takes that topic's messages from
**one** such publisher, the first one it receives a message from, identified by its GID (the
16 bytes rmw gives with every message, :func:`quad_control.nodes.executor.take_with_writer`,
matched against the graph's endpoint information: node name, namespace, endpoint GID). Every
other publisher is *foreign*: its messages are refused before any check or tick (counted as
``foreign:<topic>`` on ``/quad/status``, logged at most once per second per foreign node,
naming it). Foreign are

- a publisher of a node the table does not name for the topic (a stray node, a test or
  debugging tool on the domain, a node publishing on the wrong topic);
- a second publisher of the expected node's name while the first is in the graph (a
  duplicated node: a second ``mixer`` started on the domain).

A writer the graph does not know yet (discovery lags behind data), or knows only without its
node's name, is *pending*: its messages are held in order (at most :data:`PENDING_MAX`) until
the graph names it (then they are delivered or refused) or for :data:`PENDING_S` s of wall
time (then they are refused as foreign). When the accepted writer has left the graph, the next
publisher of an expected name becomes the writer (a restarted node). Topics outside the table,
schedules (``/setpoint/pose``, ``/sim/disturbance``, ...) and ``/quad/status`` stay open to
any publisher. What this protects against and what not: README, Reliability (``docs/
reliability.md``, "One writer per chain topic").

:class:`WriterGuard` is the pure logic (the graph, the log and the clock are callables); the
nodes wire it in :class:`quad_control.nodes.common.QuadNode`.
"""

from __future__ import annotations

import inspect
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from quad_control import topics

#: Nodes accepted as the writer of any chain topic besides the table's publishers.
REPLAY_NODES = ("bag_player",)
#: The node name rmw reports for an endpoint whose node it does not know (yet).
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
#: Wall time [s] a pending writer gets for the graph to name it (discovery can take seconds on
#: a loaded machine).
PENDING_S = 5.0
#: Wall time [s] between two questions to the graph about writers it does not know yet (one
#: per message would cost a graph query each).
ASK_PERIOD_S = 0.05
#: Messages held per topic while their writer is pending (older ones are refused).
PENDING_MAX = 10_000
#: Wall time [s] between two log lines about one foreign writer of one topic.
LOG_PERIOD_S = 1.0
FOREIGN = "foreign:"
#: /quad/status key prefix of the writer a guarded topic is taken from
FROM = "from:"


def expected_writers(topic: str) -> tuple[str, ...] | None:
    """The node names that may write ``topic`` (the table's publishers and
    :data:`REPLAY_NODES`); None for a topic open to any publisher (outside the table, a
    schedule, the status topic)."""
    t = topics.BY_NAME.get(topic)
    if t is None or not t.publishers:
        return None
    return (*t.publishers, *REPLAY_NODES)


@dataclass(frozen=True)
class Endpoint:
    """One publisher of a topic as the graph shows it (``gid``: 16 bytes)."""

    node: str
    namespace: str
    gid: bytes

    @property
    def label(self) -> str:
        """``/namespace/node (gid 01.0f.78.fd...)``: how logs name a writer (``a node the
        graph does not name yet (gid ...)`` before discovery names it)."""
        if self.node == UNKNOWN_NODE:
            return f"a node the graph does not name yet (gid {gid_text(self.gid)})"
        ns = self.namespace.rstrip("/")
        return f"{ns}/{self.node} (gid {gid_text(self.gid)})"


def gid_text(gid: bytes) -> str:
    """A GID as dotted hex (``01.0f.78.fd.0c.2b.a8.6d.00.00.00.00.00.00.35.03``)."""
    return ".".join(f"{b:02x}" for b in gid)


@dataclass
class TopicWriters:
    """The writer state of one guarded topic."""

    topic: str
    expected: tuple[str, ...]
    writer: Endpoint | None = None
    foreign: int = 0
    #: foreign messages per writer label (since the node started)
    by_writer: dict[str, int] = field(default_factory=dict)
    #: (gid, message, info, arrival time) of pending writers, in arrival order
    pending: deque = field(default_factory=deque)
    #: the graph's publishers of the topic by GID, as last asked, and when
    known: dict = field(default_factory=dict)
    asked: float = -math.inf
    #: per foreign label: (last log time, refusals since then)
    logged: dict[str, tuple[float, int]] = field(default_factory=dict)


class WriterGuard:
    """The writer check of every guarded topic of one node.

    ``endpoints_of(topic)`` returns the graph's publishers of a topic (:class:`Endpoint`);
    ``log(text)`` writes one WARN line; ``clock()`` is wall time [s]. :meth:`wrap` returns
    the callback a subscription is created with; :meth:`poll` (a timer) delivers or refuses
    pending messages and says when a foreign publisher appears; :meth:`counts` are the
    ``foreign:<topic>`` values of ``/quad/status``.
    """

    def __init__(self, endpoints_of: Callable[[str], list[Endpoint]],
                 log: Callable[[str], None], clock: Callable[[], float] = time.monotonic,
                 node: str = "") -> None:
        self._endpoints_of = endpoints_of
        self._log = log
        self._clock = clock
        self.node = node
        self.topics: dict[str, TopicWriters] = {}
        self._deliver: dict[str, list[Callable]] = {}
        self._announced: set[tuple[str, bytes]] = set()
        #: messages taken without a writer GID (a node spun by rclpy's own executor)
        self.unattributed = 0
        #: newest-only subscriptions: writer's messages a newer one of it overtook
        self.overtaken = 0

    # ------------------------------------------------------------------ subscriptions
    def wrap(self, topic: str, callback: Callable,
             more: Callable[[], tuple | None] | None = None) -> Callable:
        """The callback to subscribe ``topic`` with: ``callback`` itself for an open topic,
        else ``(msg, info) -> None`` that calls ``callback`` (with or without the info, as its
        signature takes) only for the topic's writer. ``more``: newest only; ``more()``
        returns the next queued ``(msg, info)`` of the subscription (None: none left); each
        call takes them all and ``callback`` gets the writer's newest of them."""
        expected = expected_writers(topic)
        if expected is None:
            return callback
        state = self.topics.setdefault(topic, TopicWriters(topic, expected))
        with_info = _takes_info(callback)
        deliver = (callback if with_info else (lambda msg, info: callback(msg)))
        self._deliver.setdefault(topic, []).append(deliver)
        index = len(self._deliver[topic]) - 1

        def guarded(msg, info) -> None:
            self.admit(state, index, msg, info)

        def newest(msg, info) -> None:
            batch: list = []
            self._deliver[topic][index] = lambda m, i: batch.append((m, i))
            try:
                self.admit(state, index, msg, info)
                while (nxt := more()) is not None:
                    self.admit(state, index, *nxt)
            finally:
                self._deliver[topic][index] = deliver
            if batch:
                self.overtaken += len(batch) - 1
                deliver(*batch[-1])

        return guarded if more is None else newest

    def admit(self, state: TopicWriters, index: int, msg, info) -> None:
        """One message of ``state.topic`` for the ``index``-th subscription of the topic."""
        gid = info.get("publisher_gid") if isinstance(info, dict) else None
        deliver = self._deliver[state.topic][index]
        if gid is None:  # taken without attribution: nothing to check it against
            self.unattributed += 1
            deliver(msg, info)
            return
        if state.writer is not None and gid == state.writer.gid and not state.pending:
            deliver(msg, info)  # the fast path: the accepted writer
            return
        now = self._clock()
        if gid not in state.known and now - state.asked >= ASK_PERIOD_S:
            # a writer not seen yet: ask the graph (at most every ASK_PERIOD_S)
            state.known = {e.gid: e for e in self._endpoints_of(state.topic)}
            state.asked = now
        if not state.pending:
            verdict = self.classify(state, state.known, gid)
            if verdict == "accept":
                deliver(msg, info)
                return
            if verdict == "foreign":
                self._refuse(state, state.known.get(gid), gid)
                return
        state.pending.append((index, gid, msg, info, now))
        if len(state.pending) == 1 or gid in state.known:
            self._settle(state, state.known)
        elif len(state.pending) > PENDING_MAX:  # the oldest of a writer the graph never names
            _, old, _, _, _ = state.pending.popleft()
            self._refuse(state, None, old)

    def _settle(self, state: TopicWriters, by_gid: dict[bytes, Endpoint]) -> None:
        """Deliver or refuse pending messages in order, as far as the graph ``by_gid`` allows
        (a pending message holds back the later ones of its writer)."""
        now = self._clock()
        kept: deque = deque()
        waiting: set[bytes] = set()
        while state.pending:
            index, gid, msg, info, t = state.pending.popleft()
            verdict = self.classify(state, by_gid, gid)
            if verdict == "pending" and now - t > PENDING_S:
                verdict = "foreign"
            if verdict == "pending" or gid in waiting:
                waiting.add(gid)
                kept.append((index, gid, msg, info, t))
            elif verdict == "accept":
                self._deliver[state.topic][index](msg, info)
            else:
                self._refuse(state, by_gid.get(gid), gid)
        state.pending = kept

    def classify(self, state: TopicWriters, by_gid: dict[bytes, Endpoint], gid: bytes) -> str:
        """``accept``, ``foreign`` or ``pending`` for a message of writer ``gid``; pins the
        writer when it has none (or it left the graph)."""
        if state.writer is not None and gid == state.writer.gid:
            return "accept"
        e = by_gid.get(gid)
        if e is None or e.node == UNKNOWN_NODE:
            return "pending"
        if e.node not in state.expected:
            return "foreign"
        if state.writer is not None and state.writer.gid in by_gid:
            return "foreign"  # a second publisher of an expected name: a duplicated node
        if state.writer is not None:
            self._log(f"{state.topic}: the writer {state.writer.label} left the graph; "
                      f"taking {state.topic} from {e.label} now")
        state.writer = e
        return "accept"

    def why(self, state: TopicWriters, e: Endpoint | None) -> str:
        if e is None or e.node == UNKNOWN_NODE:
            return f"the graph did not name its node within {PENDING_S:g} s"
        if e.node not in state.expected:
            names = ", ".join(n for n in state.expected if n not in REPLAY_NODES)
            return f"not a publisher of {state.topic} in the topic table ({names})"
        return (f"a second {e.node}: {state.topic} is taken from "
                f"{state.writer.label if state.writer else 'its first writer'}")

    def _refuse(self, state: TopicWriters, e: Endpoint | None, gid: bytes) -> None:
        state.foreign += 1
        label = e.label if e is not None else f"an unknown writer (gid {gid_text(gid)})"
        state.by_writer[label] = state.by_writer.get(label, 0) + 1
        now = self._clock()
        last, quiet = state.logged.get(label, (-math.inf, 0))
        if now - last < LOG_PERIOD_S:
            state.logged[label] = (last, quiet + 1)
            return
        more = f" ({quiet} more since the last line)" if quiet else ""
        self._log(f"{state.topic}: refused a message from {label}: foreign writer, "
                  f"{self.why(state, e)}{more} [{state.foreign} foreign on {state.topic} "
                  "in all]")
        state.logged[label] = (now, 0)

    # ------------------------------------------------------------------ timer
    def poll(self) -> None:
        """Settle pending messages against the graph now, and log once per foreign publisher
        that appeared in the graph of a guarded topic (naming it and why)."""
        for topic, state in self.topics.items():
            endpoints = self._endpoints_of(topic)
            by_gid = state.known = {e.gid: e for e in endpoints}
            state.asked = self._clock()
            if state.pending:
                self._settle(state, by_gid)
            for e in endpoints:
                if (topic, e.gid) in self._announced or e.node == UNKNOWN_NODE:
                    continue
                if state.writer is not None and e.gid == state.writer.gid:
                    continue
                foreign = e.node not in state.expected or (
                    state.writer is not None and state.writer.gid in by_gid)
                if foreign:
                    self._announced.add((topic, e.gid))
                    self._log(f"{topic}: foreign publisher {e.label} in the graph: "
                              f"{self.why(state, e)}; its messages are refused")

    def counts(self) -> dict[str, int]:
        """``{"foreign:<topic>": n}`` of every guarded topic with a foreign message."""
        return {FOREIGN + t: s.foreign for t, s in self.topics.items() if s.foreign}

    def taken_from(self) -> dict[str, str]:
        """``{"from:<topic>": gid}`` of every guarded topic: the GID (:func:`gid_text`) of the
        writer its messages are taken from, '' before the first one (what ``/quad/status``
        reports; the bag player waits for it before it exits)."""
        return {FROM + t: gid_text(s.writer.gid) if s.writer is not None else ""
                for t, s in self.topics.items()}

    def writer_of(self, topic: str) -> Endpoint | None:
        s = self.topics.get(topic)
        return s.writer if s else None


def not_taken(subscribers: dict[str, set[str]], reports: dict[str, dict[str, str]],
              gids: dict[str, str]) -> list[str]:
    """The hand-over still missing: ``node (topic)`` for each package node subscribed to a
    played chain topic that does not report taking it from this player yet.

    ``subscribers``: published topic -> the package nodes subscribed to it (graph names);
    ``reports``: node -> its newest ``/quad/status`` values; ``gids``: published topic -> the
    player's writer GID (dotted hex). A node not heard from yet is missing; a node whose report
    has no ``from:<topic>`` does not guard the topic (the recorder) and is not waited for."""
    out = []
    for topic, nodes in sorted(subscribers.items()):
        for node in sorted(nodes):
            values = reports.get(node)
            if values is None or values.get(FROM + topic, gids[topic]) != gids[topic]:
                out.append(f"{node} ({topic})")
    return out


def _takes_info(callback: Callable) -> bool:
    """Whether a subscription callback takes ``(msg, info)`` (as rclpy decides it)."""
    try:
        inspect.signature(callback).bind(object(), object())
    except TypeError:
        return False
    return True
