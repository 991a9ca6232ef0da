"""``bag_player`` node: replay a rosbag2 bag onto its topics (like ``ros2 bag play``).

Reads any bag :func:`quad_control.bag.open_bag` reads (MCAP or sqlite3, metadata versions
4-9, the zero-message trap of ``ros2 bag record`` bags handled by the reader) and publishes
the stored serialized CDR unchanged, message by message in bag-time order (so the order within
each topic is the recorded order).

- **Timing**: ``rate`` times the original speed (message ``i`` is published at wall time
  ``start + (t_i - t_0) / rate``), or, with ``as_fast_as_possible``, back to back; in that mode
  the player waits, every 100 messages, until the reliable subscribers have acknowledged what
  was sent (``wait_for_all_acked``), so fast replay into a reliable reader loses nothing.
- **/clock**: with ``publish_clock`` the player publishes ``rosgraph_msgs/Clock`` = the bag
  time [ns] of each message before it (when the time advanced), unless the bag's own ``/clock``
  topic is played.
- **Selection and remapping**: ``topics`` ([] = all), ``remap`` = ``["from:=to", ...]``.
- **QoS**: each publisher offers the first profile the bag stores for the topic (so
  transient-local topics stay transient local), keep-last with depth >= 1000; a topic without
  stored QoS is published reliable, volatile.
- Types whose Python package is not installed cannot be published: such topics are skipped
  with a warning naming the type, and a bag with nothing playable is refused (exit 2).
- ``exit_when_done``: when the bag is played out (and acknowledged), the node stops with
  exit code 0. SIGINT/SIGTERM stop it at any time with exit code 0.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from quad_control.bag import open_bag
from quad_control.bag.reader import BagReader
from quad_control.nodes.bag_recorder import import_msg_type, str_list
from quad_control.nodes.common import CLOCK_QOS, QuadNode, main_for
from quad_sim.validation import InputError

#: Messages between two acknowledgement waits in as-fast-as-possible mode.
ACK_EVERY = 100
#: Longest wait [s] for acknowledgements before going on.
ACK_TIMEOUT_S = 10.0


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


def qos_from_bag(profiles: list[Any]) -> QoSProfile:
    """rclpy QoS offered on playback from the rosbags profiles stored for a topic."""
    if not profiles:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    p = profiles[0]
    rel = ReliabilityPolicy.BEST_EFFORT if _value(p.reliability) == 2 else \
        ReliabilityPolicy.RELIABLE
    dur = DurabilityPolicy.TRANSIENT_LOCAL if _value(p.durability) == 1 else \
        DurabilityPolicy.VOLATILE
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(int(p.depth), 1000),
                      reliability=rel, durability=dur)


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
        skipped: list[str] = []
        for topic in selected:
            info = self.bag.topics[topic]
            try:
                cls = import_msg_type(info.msgtype)
            except InputError as exc:
                skipped.append(f"{topic} ({exc})")
                continue
            self.pubs[topic] = self.create_publisher(
                cls, self.remap.get(topic, topic), qos_from_bag(info.offered_qos_profiles))
        if skipped:
            self.get_logger().warning("not playing " + "; ".join(skipped))
        if not self.pubs:
            raise InputError(f"bag {self.bag.path}: no topic can be played: "
                             + "; ".join(skipped))
        for w in self.bag.warnings:
            self.get_logger().warning(w)
        self.clock_pub = None
        if p["publish_clock"] and "/clock" not in self.pubs:
            self.clock_pub = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self.published = 0
        self.done = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._ready_since: float | None = None
        self._start_timer = self.create_timer(0.05, self._try_start)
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

    # ------------------------------------------------------------------ playback
    def _try_start(self) -> None:
        if self._thread is not None:
            return
        need = int(self.params["wait_for_subscribers"])
        if need and any(p.get_subscription_count() < need for p in self.pubs.values()):
            self._ready_since = None
            return
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < float(self.params["start_delay_s"]):
            return
        self._start_timer.cancel()
        self._thread = threading.Thread(target=self._play, name="bag_player", daemon=True)
        self._thread.start()

    def _wait_acked(self) -> None:
        for pub in self.pubs.values():
            if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                pub.wait_for_all_acked(_duration(ACK_TIMEOUT_S))

    def _play(self) -> None:
        fast = bool(self.params["as_fast_as_possible"])
        wall0 = time.monotonic()
        t0: int | None = None
        last_clock: int | None = None
        try:
            for topic, _msgtype, t_ns, raw in self.bag.messages(list(self.pubs)):
                if self._stop.is_set() or not self.context.ok():
                    return
                if t0 is None:
                    t0 = t_ns
                if not fast:
                    due = wall0 + (t_ns - t0) / 1e9 / float(self.params["rate"])
                    while (left := due - time.monotonic()) > 0:
                        if self._stop.wait(min(left, 0.1)):
                            return
                if self.clock_pub is not None and t_ns != last_clock:
                    self.clock_pub.publish(Clock(clock=_time(t_ns)))
                    last_clock = t_ns
                self.pubs[topic].publish(bytes(raw))
                self.published += 1
                if fast and self.published % ACK_EVERY == 0:
                    self._wait_acked()
            self._wait_acked()
        except Exception as exc:  # a failing bag read must not hang the node
            if self.context.ok():
                self.get_logger().error(f"playback stopped: {exc}")
        finally:
            self.done = True
        self.get_logger().info(f"played {self.published} messages in "
                               f"{time.monotonic() - wall0:.2f} s")
        if self.params["exit_when_done"] and not self._stop.is_set():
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


def _duration(seconds: float) -> Any:
    from rclpy.duration import Duration

    return Duration(nanoseconds=int(seconds * 1e9))


main = main_for(BagPlayerNode)

if __name__ == "__main__":
    main()
