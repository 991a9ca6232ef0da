"""``bag_player`` node: replay a rosbag2 bag onto its topics (like ``ros2 bag play``).

Reads any bag :func:`quad_control.bag.open_bag` reads (MCAP or sqlite3, metadata versions
4-9, the zero-message trap of ``ros2 bag record`` bags handled by the reader) and publishes
the stored serialized CDR unchanged, message by message in bag-time order, one publisher per
topic (so the order within each topic is the recorded order).

- **Start**: with ``wait_for_subscribers`` = n > 0 the player waits until n subscriptions have
  *matched* (the DDS ``matched`` event of each publisher) on every played topic and the graph
  names the node of n of them (the node names come on ROS's discovery topic, beside the match
  and sometimes after it; a chain node takes a chain topic only from a writer its graph names,
  and the exchange of names is mutual), then ``start_delay_s``; after ``match_timeout_s``
  without that it stops with exit code 2 and an error naming each topic short of subscribers
  (and any incompatible QoS requested).
- **Timing**: ``rate`` times the original speed (message ``i`` is published at wall time
  ``start + (t_i - t_0) / rate``), or, with ``as_fast_as_possible``, back to back with no wait
  at all between messages.
- **History**: each publisher keeps the whole topic (keep-last with depth = the topic's message
  count in the bag, at least the stored depth), so a reliable writer never overwrites a
  message a subscriber has not acknowledged, however fast it publishes, and a late
  transient-local subscriber still gets every message. A subscriber still has to keep up with
  the replay or have a queue (keep-last depth) that holds the burst: a reader's own keep-last
  queue drops its oldest unread messages when full.
- **End**: when every message is published the player waits up to ``ack_timeout_s`` until
  every reliable subscriber has acknowledged everything (``Publisher.wait_for_all_acked``),
  then logs ``played N messages of T topic(s) in S s (R msg/s)`` and the subscribers per
  topic, reports ``state: done`` on ``/quad/status`` (``published:<topic>`` counts the
  messages, under the remapped names) and, with ``exit_when_done``, exits 0. Unacknowledged
  topics are named in an error and the exit code is 2. (Fast DDS acknowledges on its
  heartbeat period, 3 s, so this final wait takes up to about 3 s; the old per-100-message
  wait cost those 3 s every 100 messages.) Then, for at most ``handover_timeout_s``, it
  stays in the graph until every package node subscribed to a played chain topic reports
  ``from:<topic>`` = this player's writer on ``/quad/status`` (such a node takes the topic
  only from a writer its graph names, and the names can come seconds after the data on a
  loaded machine); a node that does not is named in a warning.
- **/clock**: with ``publish_clock`` the player publishes ``rosgraph_msgs/Clock`` = the bag
  time [ns] of each message before it (when the time advanced), unless the bag's own ``/clock``
  topic is played.
- **Selection and remapping**: ``topics`` ([] = all), ``remap`` = ``["from:=to", ...]``.
- **QoS**: reliable if any profile stored for the topic is reliable, transient local if any is
  transient local (an offer every subscriber of the recorded topic accepts); deadline,
  lifespan and liveliness are not offered again. A topic without stored QoS is published
  reliable, volatile.
- Types whose Python package is not installed cannot be published: such topics are skipped
  with a warning naming the type, and a bag with nothing playable is refused (exit 2).
- SIGINT/SIGTERM stop the player at any time with exit code 0.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from quad_control import schema
from quad_control.bag import open_bag
from quad_control.bag.reader import BagReader
from quad_control.nodes.bag_recorder import import_msg_type, str_list
from quad_control.nodes.common import CLOCK_QOS, QuadNode, main_for
from quad_control.nodes.executor import publisher_gid
from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC
from quad_control.nodes.writers import UNKNOWN_NODE, expected_writers, gid_text, not_taken
from quad_control.topics import CLOCK
from quad_sim.validation import InputError


def parse_remap(entries: list[str]) -> dict[str, str]:
    """``["from:=to", ...]`` -> ``{from: to}`` (InputError names a malformed entry)."""
    out: dict[str, str] = {}
    for e in entries:
        src, sep, dst = str(e).partition(":=")
        if not sep or not src.startswith("/") or not dst.startswith("/") or dst == "/":
            raise InputError(f"remap: {e!r} is not 'from:=to' with absolute topic names")
        out[src] = dst
    return out


def _value(policy: Any) -> int:
    """The rmw number of a policy (rosbags enums are not ints; the numbering is rmw's)."""
    return int(getattr(policy, "value", policy))


def qos_from_bag(profiles: list[Any], count: int = 0) -> QoSProfile:
    """rclpy QoS offered on playback of a topic of ``count`` messages from the rosbags
    profiles stored for it: reliable if any stored profile is reliable, transient local if any
    is transient local, keep-last with a depth that holds the whole topic (>= ``count``, >=
    the stored depth, >= 1)."""
    depth = max(int(count), 1, *(int(getattr(p, "depth", 0) or 0) for p in profiles))
    if not profiles:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    reliable = any(_value(p.reliability) == 1 for p in profiles)
    transient = any(_value(p.durability) == 1 for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


def _time(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class BagPlayerNode(QuadNode):
    """Replay a bag; see the module docstring."""

    NODE_NAME = "bag_player"  # parameters: quad_control.schema.BAG_PLAYER

    def __init__(self) -> None:
        super().__init__()
        p = self.params
        self.validate(p)
        self.bag: BagReader = open_bag(str(p["bag"]))
        self.remap = parse_remap(str_list(p["remap"]))
        selected = str_list(p["topics"]) or list(self.bag.topics)
        unknown = sorted((set(selected) | set(self.remap)) - set(self.bag.topics))
        if unknown:
            raise InputError(f"bag {self.bag.path}: topic(s) {unknown} not in the bag; "
                             f"available: {sorted(self.bag.topics)}")
        self.pubs: dict[str, Any] = {}
        #: played topic -> subscriptions matched now (the DDS matched event)
        self.matched: dict[str, int] = {}
        #: played topic -> QoS policies subscribers asked for and the player does not offer
        self.incompatible: dict[str, set[str]] = {}
        skipped: list[str] = []
        for topic in selected:
            info = self.bag.topics[topic]
            try:
                cls = import_msg_type(info.msgtype)
            except InputError as exc:
                skipped.append(f"{topic} ({exc})")
                continue
            self.matched[topic] = 0
            events = PublisherEventCallbacks(
                matched=self._on_matched(topic),
                incompatible_qos=self._on_incompatible(topic), use_default_callbacks=False)
            self.pubs[topic] = self.create_publisher(
                cls, self.remap.get(topic, topic),
                qos_from_bag(info.offered_qos_profiles, info.count), event_callbacks=events)
        if skipped:
            self.get_logger().warning("not playing " + "; ".join(skipped))
        if not self.pubs:
            raise InputError(f"bag {self.bag.path}: no topic can be played: "
                             + "; ".join(skipped))
        for w in self.bag.warnings:
            self.get_logger().warning(w)
        self.clock_pub = None
        if p["publish_clock"] and CLOCK not in self.pubs:
            self.clock_pub = self.create_publisher(Clock, CLOCK, CLOCK_QOS)
        self.published = 0
        self.done = False
        #: why the playback failed (unacknowledged topics, a read error); None: it did not
        self.failure: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t_created = time.monotonic()
        self._ready_since: float | None = None
        #: node -> its newest /quad/status values (the hand-over at the end, :func:`not_taken`)
        self._reports: dict[str, dict[str, str]] = {}
        self._reports_cv = threading.Condition()
        self.create_subscription(DiagnosticStatus, STATUS_TOPIC, self._on_status, STATUS_QOS)
        self._start_timer = self.create_timer(0.05, self._try_start)
        self._end_timer = self.create_timer(0.05, self._check_done)
        self.waiting_log(self._short_of_subscribers)
        total = sum(self.bag.topics[t].count for t in self.pubs)
        speed = "as fast as possible" if p["as_fast_as_possible"] else f"rate {p['rate']}"
        self.get_logger().info(f"playing {total} messages of {len(self.pubs)} topic(s) from "
                               f"{self.bag.path} ({speed})")

    # ------------------------------------------------------------------ parameters
    def validate(self, params: dict) -> dict:
        """A bag is given, topic names are absolute, remaps parse (numbers: the schema's)."""
        if not str(params["bag"]):
            raise InputError("bag: no bag given (parameter bag:=PATH)")
        for t in str_list(params["topics"]):
            if not t.startswith("/"):
                raise InputError(f"topics: {t!r} is not an absolute topic name like '/imu'")
        parse_remap(str_list(params["remap"]))
        return params

    # ------------------------------------------------------------------ matching
    def _on_matched(self, topic: str):
        def cb(status) -> None:
            self.matched[topic] = int(status.current_count)
            self._try_start()

        return cb

    def _on_incompatible(self, topic: str):
        def cb(status) -> None:
            kind = getattr(status.last_policy_kind, "name", str(status.last_policy_kind))
            self.incompatible.setdefault(topic, set()).add(kind)
            self.get_logger().error(
                f"a subscriber of {self.remap.get(topic, topic)} asks for a QoS the player "
                f"does not offer ({kind}; offered: the QoS stored in the bag); it gets nothing")

        return cb

    def _short_of_subscribers(self) -> list[str]:
        """``topic (m of n matched)`` for each played topic with fewer than the wanted."""
        if self._thread is not None:
            return []
        need = int(self.params["wait_for_subscribers"])
        out = []
        for t, m in self.matched.items():
            name = self.remap.get(t, t)
            if m < need:
                bad = self.incompatible.get(t)
                why = f"; incompatible QoS requested: {', '.join(sorted(bad))}" if bad else ""
                out.append(f"{name} ({m} of {need} subscribers matched{why})")
            elif need and (named := self._named_subscribers(name)) < need:
                out.append(f"{name} ({m} of {need} subscribers matched, {named} named by the "
                           "graph)")
        return out

    def _named_subscribers(self, topic: str) -> int:
        """Subscriptions of ``topic`` whose node the graph names. A chain node takes a topic
        from a writer its graph has named (``quad_control.nodes.writers``); the node names
        travel on ROS's discovery topic, beside the DDS match and sometimes after it. Waiting
        until this side of the exchange has the subscribers' names keeps a fresh node from
        seeing the whole replay (it can take a few ms) from a writer it cannot name yet."""
        return sum(1 for i in self.get_subscriptions_info_by_topic(topic)
                   if i.node_name != UNKNOWN_NODE)

    # ------------------------------------------------------------------ playback
    def _try_start(self) -> None:
        if self._thread is not None:
            return
        now = time.monotonic()
        short = self._short_of_subscribers()
        if short:
            self._ready_since = None
            timeout = float(self.params["match_timeout_s"])
            if timeout > 0 and now - self._t_created > timeout:
                raise InputError(f"no playback: after {timeout:g} s still waiting for "
                                 f"subscribers on {len(short)} topic(s): " + ", ".join(short))
            return
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < float(self.params["start_delay_s"]):
            return
        self._start_timer.cancel()
        self.status.update(state="running", waiting_for="")
        self._thread = threading.Thread(target=self._play, name="bag_player", daemon=True)
        self._thread.start()

    def _on_status(self, msg: DiagnosticStatus) -> None:
        with self._reports_cv:
            self._reports[msg.name] = {kv.key: kv.value for kv in msg.values}
            self._reports_cv.notify_all()

    def _hand_over(self, timeout_s: float) -> None:
        """After the acknowledgements: wait (at most ``timeout_s``) until every package node
        subscribed to a played chain topic reports on ``/quad/status`` that it takes the topic
        from this player (``from:<topic>``). A chain node takes a chain topic only from a
        writer its graph names (``quad_control.nodes.writers``); a player that leaves the graph
        at once, before that node's graph has named it (seen on a loaded machine: discovery
        seconds behind the data), would leave its whole replay refused as foreign."""
        subscribers: dict[str, set[str]] = {}
        gids: dict[str, str] = {}
        for pub in self.pubs.values():
            name = pub.topic_name
            if expected_writers(name) is None:
                continue
            nodes = {i.node_name for i in self.get_subscriptions_info_by_topic(name)
                     if i.node_name in schema.SCHEMAS and i.node_name != self.NODE_NAME}
            if nodes:
                subscribers[name], gids[name] = nodes, gid_text(publisher_gid(pub))
        if not subscribers:
            return
        deadline = time.monotonic() + timeout_s
        with self._reports_cv:
            while missing := not_taken(subscribers, self._reports, gids):
                left = deadline - time.monotonic()
                if left <= 0 or self._stop.is_set():
                    self.get_logger().warning(
                        f"after {timeout_s:g} s not taken from this player by: "
                        f"{', '.join(missing)} (its /quad/status from:<topic> names another "
                        "writer or none; its log names the refused messages)")
                    return
                self._reports_cv.wait(min(left, 0.1))
        self.get_logger().info("taken from this player by: " + ", ".join(
            f"{', '.join(sorted(n))} ({t})" for t, n in sorted(subscribers.items())))

    def _wait_acked(self, timeout_s: float) -> list[str]:
        """Wait (at most ``timeout_s`` in all) until every reliable publisher's subscribers
        acknowledged everything; the topics that did not, with their subscriber counts."""
        deadline = time.monotonic() + timeout_s
        late = []
        for topic, pub in self.pubs.items():
            if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
                continue
            left = max(deadline - time.monotonic(), 0.0)
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                late.append(f"{pub.topic_name} ({self.matched.get(topic, 0)} subscribers)")
        return late

    def _play(self) -> None:
        fast = bool(self.params["as_fast_as_possible"])
        rate = float(self.params["rate"])
        pubs, clock_pub, stop = self.pubs, self.clock_pub, self._stop
        wall0 = time.monotonic()
        t0: int | None = None
        last_clock: int | None = None
        played = 0
        try:
            for topic, _msgtype, t_ns, raw in self.bag.messages(list(pubs)):
                if stop.is_set():
                    return
                if t0 is None:
                    t0 = t_ns
                if not fast:
                    due = wall0 + (t_ns - t0) / 1e9 / rate
                    while (left := due - time.monotonic()) > 0:
                        if stop.wait(min(left, 0.1)):
                            return
                if clock_pub is not None and t_ns != last_clock:
                    clock_pub.publish(Clock(clock=_time(t_ns)))
                    last_clock = t_ns
                pubs[topic].publish(bytes(raw))
                played += 1
                self.published = played
            wall_pub = time.monotonic() - wall0
            late = self._wait_acked(float(self.params["ack_timeout_s"]))
            wall = time.monotonic() - wall0
            subs = ", ".join(f"{self.remap.get(t, t)}: {n}" for t, n in self.matched.items())
            self.get_logger().info(
                f"played {played} messages of {len(pubs)} topic(s) in {wall:.2f} s "
                f"({played / max(wall, 1e-9):.0f} msg/s; published in {wall_pub:.2f} s, "
                f"acknowledged {wall - wall_pub:.2f} s later); subscribers: {subs}")
            if late:
                self.failure = (f"not acknowledged within {self.params['ack_timeout_s']} s "
                                f"after the last message on: {', '.join(late)}")
            else:
                self._hand_over(float(self.params["handover_timeout_s"]))
        except Exception as exc:  # a failing bag read must not hang the node
            if not stop.is_set() and self.context.ok():
                self.failure = f"playback stopped after {played} messages: {exc}"
        finally:
            self.done = True

    def _check_done(self) -> None:
        """On the executor: report the end, stop the node (exit_when_done; exit 2 after a
        failure)."""
        if not self.done:
            return
        self._end_timer.cancel()
        if self.failure:
            self.status.update(state="failed")
            if self.params["exit_when_done"]:
                raise InputError(self.failure)
            self.get_logger().error(self.failure)
            return
        self.status.update(state="done")
        if self.params["exit_when_done"]:
            self.context.try_shutdown()

    def destroy_node(self) -> None:
        """Stop the playback thread and close the bag."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        try:
            self.bag.close()
        finally:
            super().destroy_node()


main = main_for(BagPlayerNode)

if __name__ == "__main__":
    main()
