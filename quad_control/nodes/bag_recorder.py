"""``bag_recorder`` node: record topics to a rosbag2 bag (like ``ros2 bag record``).

Every message is stored as the serialized CDR it arrived in (``raw=True`` subscriptions, no
deserialize/serialize round trip) through :class:`quad_control.bag.BagWriter`: MCAP (default)
or sqlite3, metadata version 9, ROS 2 Jazzy type store.

- **Topics**: ``topics`` lists them (``[]`` = every topic discovered, minus ``exclude_topics``).
  The graph is polled every ``discovery_period_s`` s; a topic is subscribed once a publisher of
  it exists (its type comes from the graph).
- **QoS**: the subscription matches the publishers: reliable if every publisher is reliable
  (else best effort), transient local if every publisher is transient local (else volatile,
  so that the publishers' history is fetched at a late start), keep-last ``queue_depth``. The
  bag stores the publishers' *offered* profiles as the graph reports them when the topic's
  first message arrives. ``/clock`` is subscribed at start-up (reliable, volatile, as
  rosgraph publishes it), so that a simulator started after the recorder loses no tick of it.
- **Log time** (the bag timestamp) of a message, in this order: the header stamp (simulated
  time of the sample) when the type begins with ``std_msgs/Header``, the clock value for
  ``rosgraph_msgs/Clock``; else the ``/clock`` value last received; before any ``/clock``
  message, the wall clock. A stamped message never gets wall time, so a lockstep run records
  the same messages with the same timestamps on every run.
- **Polling** (``take_period_s`` > 0; default 0): the subscriptions wake no executor per
  message (:class:`quad_control.nodes.executor.PolledGroup`); a wall-clock timer takes every
  queued message every ``take_period_s`` s (each subscription's keep-last ``queue_depth``
  must hold what arrives in one period). A recorder beside a 500 Hz chain then costs one
  wake-up per period instead of one per message (about 7 000 a second). 0 (the default): a
  callback per message as it arrives.
- **Shutdown** (SIGINT, SIGTERM, or the node destroyed): the recorder takes every message
  already delivered to its subscriptions, in both modes above (what the DDS readers hold:
  each subscription is emptied, at most ``queue_depth`` messages each, /clock first), writes
  it, then finalizes the bag (MCAP summary/footer, ``metadata.yaml``) in
  :meth:`BagRecorderNode.destroy_node` and exits 0. SIGINT does not raise KeyboardInterrupt
  in this node (:attr:`~quad_control.nodes.common.QuadNode.KEYBOARD_INTERRUPT`): it stops the
  node between two callbacks, as SIGTERM does, so no message is taken and then dropped and no
  record is half written; a second SIGINT/SIGTERM during the final take changes nothing.
  It prints ``bag <path> closed, N messages (<topic>: n, ...)`` (the counts in
  ``metadata.yaml``), then the losses, if any (below).
  What a publisher had not yet delivered when the stop came (in flight, not acknowledged) is
  not waited for: stop the recorder after the publishers' acknowledgement (the bag player's
  exit) or once ``recorded:<topic>`` on ``/quad/status`` equals the publishers' counts.
- **Losses are counted, never silent**: rmw numbers each publisher's messages (the
  publication sequence number of every taken message; Fast DDS counts 1, 2, ... per writer).
  A number skipped between two messages of a topic is a message that reached the graph but not
  the bag (the subscription's keep-last ``queue_depth`` overflowed, a publisher's history
  overwrote it, best effort dropped it): counted as ``lost:<topic>`` on ``/quad/status``,
  logged at ERROR (within a second, with the total), summed up at close
  (``error: LOST N messages before the bag (<topic>: n, ...)``) and stored in
  ``metadata.yaml``'s ``custom_data`` (``lost:<topic>``; :func:`quad_control.bag.open_bag`
  warns about them). Before the first message of a publisher nothing can be told apart
  (published before the recorder subscribed, or dropped): its number minus one is printed at
  close and stored as ``missed_before_first:<topic>``. rclpy gives no
  publisher id, so a topic with more than one publisher (seen in the graph, or numbers going
  back) is not checked: a WARNING and ``unchecked:<topic>`` say so.
- **SIGKILL**: a wall-clock timer flushes every ``flush_period_s`` s (BagWriter.flush: the
  pending MCAP chunk is closed and written to the OS, sqlite3 commits). After a SIGKILL every
  message received up to the last flush is readable with :func:`quad_control.bag.open_bag`
  (it streams an MCAP file without footer); at most ``flush_period_s`` s of messages are lost.
  ``flushed`` on ``/quad/status``: the messages written before the last timer flush.

The recorder publishes nothing but its log, parameter events and ``/quad/status``
(:mod:`quad_control.nodes.status`), which carries ``recorded:<topic>``: the messages written
per subscribed topic so far (what the experiment runner compares with the publishers' counts
before it stops the recorder), and ``lost:<topic>`` (above).
"""

from __future__ import annotations

import importlib
import math
import struct
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from quad_control.bag import BagWriter
from quad_control.nodes.common import CLOCK_QOS, QuadNode, main_for
from quad_control.nodes.executor import PolledGroup, drain
from quad_control.nodes.sequence import SequenceCheck
from quad_control.nodes.status import RECORDED
from quad_control.topics import CLOCK
from quad_sim.validation import InputError

STORAGES = ("mcap", "sqlite3")
#: Header-less types whose first field is the stamp (simulated time).
_STAMP_FIRST = {"rosgraph_msgs/msg/Clock"}


def stamp_offset(msgtype: str, fielddefs: dict) -> bool:
    """True when a CDR message of ``msgtype`` starts with a stamp (sec, nanosec).

    That is the case when the first field is a ``std_msgs/msg/Header`` or the type is
    ``rosgraph_msgs/msg/Clock``. ``fielddefs`` is a rosbags type store's ``fielddefs``.
    """
    if msgtype in _STAMP_FIRST:
        return True
    fields = fielddefs.get(msgtype)
    if not fields or not fields[1]:
        return False
    _, (_, first_type) = fields[1][0]
    return first_type == "std_msgs/msg/Header"


def cdr_stamp_ns(raw: bytes) -> int | None:
    """The leading ``builtin_interfaces/Time`` of a CDR message as ns (None if too short).

    The 4-byte encapsulation header says the byte order (``raw[1]`` 1 = little endian); the
    stamp is ``int32 sec, uint32 nanosec`` at offset 4.
    """
    if len(raw) < 12:
        return None
    order = "<" if raw[1] & 1 else ">"
    sec, nsec = struct.unpack_from(order + "iI", raw, 4)
    ns = sec * 1_000_000_000 + nsec
    return ns if ns >= 0 else None


def str_list(value: Any) -> list[str]:
    """A string-list parameter: ``None`` and ``[]`` (an empty YAML list reaches rclpy as an
    unset or byte-array parameter) are the empty list."""
    if value is None or isinstance(value, str | bytes):
        return [] if not value else [str(value)]
    return [str(v) for v in value]


def import_msg_type(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type`` (InputError if it is not installed)."""
    try:
        pkg, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise InputError(f"message type {msgtype!r} is not installed (no Python module "
                         f"{msgtype.rsplit('/', 1)[0].replace('/', '.')})") from None


def matching_qos(profiles: list[Any], depth: int) -> QoSProfile:
    """Subscription QoS compatible with every offered profile (see the module docstring)."""
    reliable = bool(profiles) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    transient = bool(profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


class BagRecorderNode(QuadNode):
    """Record topics to a bag; see the module docstring."""

    NODE_NAME = "bag_recorder"  # parameters: quad_control.schema.BAG_RECORDER
    #: SIGINT stops the node between two callbacks (as SIGTERM does), never inside a write
    KEYBOARD_INTERRUPT = False

    def __init__(self) -> None:
        super().__init__()
        p = self.params
        self.validate(p)
        out = str(p["output"]) or datetime.now(UTC).strftime("bag_%Y_%m_%d-%H_%M_%S")
        self.wanted = str_list(p["topics"])
        self.exclude = set(str_list(p["exclude_topics"]))
        self.depth = int(p["queue_depth"])
        self.writer: BagWriter | None = BagWriter(Path(out), storage=str(p["storage"]),
                                                  flush_interval=float(p["flush_period_s"]))
        self.path = self.writer.path
        self.clock_ns: int | None = None
        self.subscribed: dict[str, str] = {}   # topic -> type
        self.added: set[str] = set()
        self.counts: dict[str, int] = {}
        #: messages written before the last timer flush (readable after a SIGKILL)
        self.flushed = 0
        #: per recorded topic: messages lost before the bag (see SequenceCheck)
        self.checks: dict[str, SequenceCheck] = {}
        #: per subscribed topic: the offered QoS profiles last seen in the graph (stored with
        #: the topic if its first message comes when the graph can no longer be asked)
        self._offered: dict[str, list[Any]] = {}
        self._lost_logged = 0
        self._lost_logged_at = -math.inf
        self._warned_unchecked: set[str] = set()
        self._closing = False  # the final take: close() prints what the log would say
        self._stamped: dict[str, bool] = {}
        self._warned: set[str] = set()
        self._subs: list[Any] = []
        self._take_period = float(p["take_period_s"])
        #: polled subscriptions (take_period_s > 0): taken by _drain, not per message
        self._group = PolledGroup() if self._take_period > 0 else None
        # /clock is subscribed from the start (not on discovery): its value is the log time of
        # header-less messages, and a volatile /clock publisher has no history to fetch later.
        self._record_clock = CLOCK in self.wanted or (not self.wanted
                                                          and CLOCK not in self.exclude)
        if self._record_clock:
            self.subscribed[CLOCK] = "rosgraph_msgs/msg/Clock"
            self._stamped[CLOCK] = True
            self.checks[CLOCK] = SequenceCheck()
        clock_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                               reliability=CLOCK_QOS.reliability,
                               durability=CLOCK_QOS.durability)
        self._clock_sub = self.create_subscription(Clock, CLOCK, self._on_clock, clock_qos,
                                                   raw=True, callback_group=self._group)
        if self._group is not None:
            self.create_timer(self._take_period, self._drain)
        self.create_timer(float(p["discovery_period_s"]), self._discover)
        self.create_timer(float(p["flush_period_s"]), self._flush)
        self.create_timer(1.0, self._log_lost)
        self.get_logger().info(
            f"recording {'all topics' if not self.wanted else ', '.join(self.wanted)} to "
            f"{self.path} ({p['storage']})")
        self._discover()
        # /quad/status: recorded:<topic> = messages written per subscribed topic
        # and lost:<topic> = messages lost before the bag (SequenceCheck)
        # and flushed = messages written before the last timer flush (what SIGKILL keeps)
        self.status.add_source(lambda: {
            "flushed": self.flushed,
            **{f"{RECORDED}{t}": self.counts.get(t, 0) for t in self.subscribed},
            **{f"lost:{t}": c.lost for t, c in self.checks.items()}})
        self.status.update(state="running")

    # ------------------------------------------------------------------ parameters
    def validate(self, params: dict) -> dict:
        """Topic names are absolute (storage, periods and depth: the schema's checks)."""
        for key in ("topics", "exclude_topics"):
            for t in str_list(params[key]):
                if not t.startswith("/") or t == "/":
                    raise InputError(f"{key}: {t!r} is not an absolute topic name like '/imu'")
        return params

    # ------------------------------------------------------------------ discovery
    def _discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher now."""
        if self.writer is None:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed:
                self._watch(topic)
                continue
            if self.wanted and topic not in self.wanted:
                continue
            if not self.wanted and topic in self.exclude:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: the type of the data is not known yet
            msgtype = infos[0].topic_type if infos else types[0]
            try:
                cls = import_msg_type(msgtype)
            except InputError as exc:
                if topic not in self._warned:
                    self._warned.add(topic)
                    self.get_logger().warning(f"not recording {topic}: {exc}")
                continue
            if msgtype not in self.writer.typestore.fielddefs:
                if topic not in self._warned:
                    self._warned.add(topic)
                    self.get_logger().warning(f"not recording {topic}: {msgtype} is not in the "
                                              "ROS 2 Jazzy type store")
                continue
            qos = matching_qos([i.qos_profile for i in infos], self.depth)
            self._offered[topic] = [i.qos_profile for i in infos]
            self.subscribed[topic] = msgtype
            self.checks[topic] = SequenceCheck()
            self._stamped[topic] = stamp_offset(msgtype, self.writer.typestore.fielddefs)
            self._subs.append(self.create_subscription(cls, topic, self._callback(topic), qos,
                                                       raw=True, callback_group=self._group))
            self.get_logger().info(f"subscribed {topic} ({msgtype}, "
                                   f"{qos.reliability.name.lower()}, "
                                   f"{qos.durability.name.lower()})")

    def _watch(self, topic: str) -> None:
        """Discovery of a subscribed topic: its publisher count (more than one ends its
        SequenceCheck) and, until its first message, the offered QoS to store with it."""
        check = self.checks.get(topic)
        if check is not None and not check.unchecked:
            check.publishers(self.count_publishers(topic))
            self._warn_unchecked(topic)
        if topic not in self.added:
            infos = self.get_publishers_info_by_topic(topic)
            if infos:
                self._offered[topic] = [i.qos_profile for i in infos]

    def _callback(self, topic: str) -> Callable[[bytes, dict], None]:
        def cb(raw: bytes, info: dict) -> None:
            self._record(topic, raw, info)

        return cb

    # ------------------------------------------------------------------ recording
    def _on_clock(self, raw: bytes, info: dict) -> None:
        ns = cdr_stamp_ns(raw)
        if ns is not None:
            self.clock_ns = ns
        if self._record_clock:
            self._record(CLOCK, raw, info)

    def _log_time(self, topic: str, raw: bytes) -> int:
        """Bag timestamp [ns]: header stamp, else last /clock, else wall clock."""
        if self._stamped[topic]:
            ns = cdr_stamp_ns(raw)
            if ns is not None:
                return ns
        if self.clock_ns is not None:
            return self.clock_ns
        return time.time_ns()

    def _record(self, topic: str, raw: bytes, info: dict | None = None) -> None:
        if self.writer is None:
            return
        if topic not in self.added:
            self.writer.add_topic(topic, self.subscribed[topic], self._offered_qos(topic))
            self.added.add(topic)
            self.counts[topic] = 0
        self.writer.write(topic, self._log_time(topic, raw), raw)
        self.counts[topic] += 1
        check = self.checks[topic]
        info = info or {}
        if check.add(info.get("publication_sequence_number"), info.get("publisher_gid")):
            if not self._closing and time.monotonic() - self._lost_logged_at >= 1.0:
                self._log_lost()  # else the 1 s timer logs the rest, or close() all of it
        elif check.unchecked and not self._closing:
            self._warn_unchecked(topic)

    def _offered_qos(self, topic: str) -> list[Any] | None:
        """The publishers' offered profiles now, else (the context is shut down: the final
        take) the ones last seen by discovery."""
        try:
            infos = self.get_publishers_info_by_topic(topic)
        except Exception:  # the graph cannot be asked any more
            infos = []
        profiles = [i.qos_profile for i in infos] or self._offered.get(topic, [])
        return profiles or None

    def lost(self) -> dict[str, int]:
        """Messages lost before the bag, per topic with a loss."""
        return {t: c.lost for t, c in sorted(self.checks.items()) if c.lost}

    def _log_lost(self) -> None:
        """An ERROR line with the losses since the last one (at most one a second)."""
        total = sum(self.lost().values())
        if total <= self._lost_logged:
            return
        new, self._lost_logged = total - self._lost_logged, total
        self._lost_logged_at = time.monotonic()
        per = ", ".join(f"{t}: {n}" for t, n in self.lost().items())
        self.get_logger().error(
            f"{new} messages lost before the bag ({total} in all: {per}): publication "
            "sequence numbers skipped; a full subscription queue (queue_depth "
            f"{self.depth}), a publisher's history overwriting them, or best effort")

    def _warn_unchecked(self, topic: str) -> None:
        check = self.checks[topic]
        if check.unchecked and topic not in self._warned_unchecked:
            self._warned_unchecked.add(topic)
            self.get_logger().warning(f"{topic}: losses no longer counted: {check.unchecked}")

    def _drain(self) -> None:
        """Polling: every message queued since the last call (/clock first: its value is the
        log time of header-less messages)."""
        if self.writer is not None and self._group is not None:
            drain([self._clock_sub, *self._subs])

    def _take_remaining(self) -> list[str]:
        """Shutdown, both modes: take what every subscription holds (/clock first), at most
        ``queue_depth`` each: a keep-last queue holds no more at the stop, so that bound takes
        all of it and ends even while publishers go on. Returns what went wrong (one line per
        subscription; the queue the cause names was not emptied)."""
        errors = []
        for s in [self._clock_sub, *self._subs]:
            try:
                drain([s], limit=self.depth)
            except Exception as exc:
                errors.append(f"{s.topic_name}: the messages still queued at shutdown were not "
                              f"all recorded: {type(exc).__name__}: {exc}")
        return errors

    def _flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()
            self.flushed = sum(self.counts.values())

    def close(self) -> None:
        """Take what the subscriptions still hold, finalize the bag (idempotent), print the
        per-topic counts and every loss (see the module docstring, Shutdown). Printed, not
        logged: after SIGINT/SIGTERM the context, hence the ROS logger, may be down."""
        if self.writer is None:
            return
        self._closing = True
        errors = self._take_remaining()
        writer, self.writer = self.writer, None
        lost = self.lost()
        missed = {t: c.missed_before_first for t, c in sorted(self.checks.items())
                  if c.missed_before_first and t in self.added}
        unchecked = {t: c.unchecked for t, c in sorted(self.checks.items()) if c.unchecked}
        for prefix, values in (("lost:", lost), ("missed_before_first:", missed),
                               ("unchecked:", unchecked)):
            for t, v in values.items():
                writer.set_custom_data(prefix + t, str(v))
        try:
            writer.close()
        except Exception as exc:
            errors.append(f"{type(exc).__name__}: {exc}")
        counts = ", ".join(f"{t}: {n}" for t, n in sorted(self.counts.items())) or "none"
        print(f"[bag_recorder] bag {self.path} closed, {sum(self.counts.values())} messages "
              f"({counts})", flush=True)
        if missed:
            print("[bag_recorder] published before the first message recorded (before the "
                  "subscription, or dropped): "
                  + ", ".join(f"{t}: {n}" for t, n in missed.items()), flush=True)
        if lost:
            print(f"[bag_recorder] error: LOST {sum(lost.values())} messages before the bag ("
                  + ", ".join(f"{t}: {n}" for t, n in lost.items())
                  + f"): publication sequence numbers skipped; raise queue_depth ({self.depth})"
                  " or make the publishers keep what is not acknowledged", flush=True)
        for t, why in unchecked.items():
            print(f"[bag_recorder] {t}: losses not counted: {why}", flush=True)
        for e in errors:
            print(f"[bag_recorder] error: bag {self.path}: {e}", flush=True)

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node (run_node calls this on SIGINT/SIGTERM)."""
        try:
            self.close()
        finally:
            super().destroy_node()


main = main_for(BagRecorderNode)

if __name__ == "__main__":
    main()
