"""Replaying a whole pipeline bag with ``bag_player`` at full speed.

Into a ``bag_recorder``: every message arrives, in order per topic, and the new bag holds
the same message streams as the original (serialized bytes per topic, in order; the log
times too, since every pipeline message is stamped). Into a ``mixer`` under test: exactly
one ``/motors/command`` per replayed ``/control/wrench_demand``, in order, equal to the
recorded ones. Synchronised on ``/quad/status`` counts, never on sleeps. And the player's
QoS and its refusal when no subscriber comes.
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import pytest
from conftest import short_scenario

from quad_control.bag import open_bag


# ---------------------------------------------------------------------------- helpers
class _Board:
    """The ``/quad/status`` reports of a graph, with a wait on a condition over them."""

    def __init__(self, g) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus

        from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC, StatusBoard

        self.board = StatusBoard()
        self._cv = threading.Condition()
        g.node.create_subscription(DiagnosticStatus, STATUS_TOPIC, self._on, STATUS_QOS)

    def _on(self, msg) -> None:
        with self._cv:
            self.board.add(msg)
            self._cv.notify_all()

    def wait(self, cond, timeout: float, what: str, procs=()) -> None:
        deadline = time.monotonic() + timeout
        with self._cv:
            while not cond(self.board):
                dead = [p for p in procs if not p.alive() and p.returncode != 0]
                if dead:
                    raise RuntimeError(f"{dead[0].name} exited {dead[0].returncode} while "
                                       f"waiting for {what}:\n{dead[0].log_tail()}")
                left = deadline - time.monotonic()
                if left <= 0:
                    seen = {n: r.recorded or r.published for n, r in self.board.latest.items()}
                    raise TimeoutError(f"timed out waiting for {what}; reports: {seen}")
                self._cv.wait(min(left, 0.5))


def _streams(bag: Path) -> dict[str, list[bytes]]:
    """Per topic: the serialized bytes of every message, in bag order."""
    out: dict[str, list[bytes]] = {}
    with open_bag(bag) as b:
        for topic, _t, _ns, raw in b.messages():
            out.setdefault(topic, []).append(bytes(raw))
    return out


def _played_line(log: str) -> str:
    lines = [ln for ln in log.splitlines() if "]: played " in ln]
    assert lines, log
    return lines[-1]


# ---------------------------------------------------------------------------- pure
def test_player_qos_holds_the_whole_topic() -> None:
    """Reliable / transient local if any stored profile is; depth >= the topic's count."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    from quad_control.bag.writer import to_qos
    from quad_control.nodes.bag_player import qos_from_bag

    tl, best = to_qos("transient_local"), to_qos("sensor_data")
    q = qos_from_bag([tl], 28015)
    assert q.history == HistoryPolicy.KEEP_LAST and q.depth == 28015
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL
    q = qos_from_bag([best], 3)
    assert q.reliability == ReliabilityPolicy.BEST_EFFORT
    assert q.durability == DurabilityPolicy.VOLATILE and q.depth >= 3
    q = qos_from_bag([best, tl], 10)
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL
    q = qos_from_bag([], 0)
    assert q.reliability == ReliabilityPolicy.RELIABLE and q.depth == 1


# ---------------------------------------------------------------------------- processes
@pytest.mark.integration
def test_replay_pipeline_bag_into_recorder(pipeline_bags: list[Path], tmp_path: Path) -> None:
    """The whole bag, as fast as possible, into a recorder of all topics: the recorder reports
    (``recorded:<topic>``) every message, and the new bag has the same streams as the
    original, message for message per topic."""
    from quad_control.bag.diff import diff_bags
    from quad_control.ros.graph import RosGraph

    src, out = pipeline_bags[0], tmp_path / "replayed"
    with open_bag(src) as b:
        counts = {t: i.count for t, i in b.topics.items()}
    with RosGraph(log_dir=tmp_path / "logs") as g:
        board = _Board(g)
        rec = g.start("bag_recorder", params={"output": str(out)})
        t0 = time.monotonic()
        player = g.start("bag_player", params={
            "bag": str(src), "as_fast_as_possible": True, "wait_for_subscribers": 1,
            "match_timeout_s": 60.0})
        board.wait(lambda b: all(b.recorded(t) == n for t, n in counts.items()), 120,
                   f"the recorder to report {sum(counts.values())} messages", (player, rec))
        wall = time.monotonic() - t0
        assert player.popen.wait(60) == 0, player.log_text()
        played = _played_line(player.log_text())
        assert rec.stop(signal.SIGINT) == 0, rec.log_text()
        rec_log = rec.log_text()
    print(f"\nreplayed {sum(counts.values())} messages: {played.split(']: ')[-1]} "
          f"(player start to last recorded: {wall:.2f} s)")
    assert f"closed, {sum(counts.values())} messages" in rec_log
    a, b = _streams(src), _streams(out)
    assert {t: len(m) for t, m in b.items()} == counts
    for topic, msgs in a.items():
        assert b[topic] == msgs, topic      # serialized bytes, in order, per topic
    # log times as well: every pipeline message carries its simulated-time stamp
    assert diff_bags(src, out)[0] == []


@pytest.mark.integration
def test_replay_wrench_demand_into_mixer(pipeline_bags: list[Path], tmp_path: Path) -> None:
    """/control/wrench_demand replayed at full speed into a fresh mixer with the run's
    parameters: exactly one /motors/command per demand, in order (the demand's stamp),
    equal to the recorded commands."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from quad_control.loop.configuration import node_parameters
    from quad_control.ros.graph import RosGraph

    bag = pipeline_bags[0]
    with open_bag(bag) as b:
        demands = [b.deserialize(r, t) for _, t, _, r in b.messages("/control/wrench_demand")]
        recorded = [b.deserialize(r, t) for _, t, _, r in b.messages("/motors/command")]
    n = len(demands)
    deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100_000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with RosGraph(log_dir=tmp_path / "logs") as g:
        board = _Board(g)
        sub = g.subscribe("/motors/command", JointState, deep)
        mixer = g.start("mixer", params=node_parameters(short_scenario())["mixer"])
        g.wait_for_publisher("/motors/command", timeout=30)   # our subscription sees it live
        player = g.start("bag_player", params={
            "bag": str(bag), "topics": ["/control/wrench_demand"],
            "as_fast_as_possible": True, "publish_clock": False, "wait_for_subscribers": 1})
        board.wait(lambda b: b.published("/motors/command") >= n, 60,
                   f"the mixer to report {n} /motors/command", (player, mixer))
        assert player.popen.wait(60) == 0, player.log_text()
        # it left the graph only once the mixer reported taking the topic from it
        assert "taken from this player by: mixer (/control/wrench_demand)" in player.log_text()
        got = sub.wait_for(n, timeout=30)
        assert mixer.alive(), mixer.log_text()
        assert board.board.published("/motors/command") == n
    print(f"\n{_played_line(player.log_text()).split(']: ')[-1]}")
    assert len(got) == n == len(recorded)
    stamps = [(d.header.stamp.sec, d.header.stamp.nanosec) for d in demands]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in got] == stamps
    assert [list(m.effort) for m in got] == [list(r.effort) for r in recorded]


@pytest.mark.integration
def test_player_without_subscribers_names_the_topics(pipeline_bags: list[Path],
                                                     tmp_path: Path) -> None:
    """wait_for_subscribers with nobody there: exit 2 after match_timeout_s, naming every
    topic short of subscribers; nothing published."""
    from quad_control.ros.graph import RosGraph

    with RosGraph(log_dir=tmp_path / "logs") as g:
        player = g.start("bag_player", params={
            "bag": str(pipeline_bags[0]), "topics": ["/imu/data", "/mocap/pose"],
            "remap": ["/imu/data:=/nobody/imu"], "as_fast_as_possible": True,
            "wait_for_subscribers": 1, "match_timeout_s": 1.0})
        assert player.popen.wait(30) == 2
        log = player.log_text()
    assert "still waiting for subscribers on 2 topic(s)" in log, log
    assert "/nobody/imu (0 of 1 subscribers matched)" in log
    assert "/mocap/pose (0 of 1 subscribers matched)" in log
    assert "]: played " not in log


@pytest.mark.integration
def test_node_fed_faster_than_it_computes_loses_nothing(tmp_path: Path) -> None:
    """5000 demands published at once (more than the 1000 a keep-last queue held): the mixer's
    keep-all tick subscription (TICK_QOS) lets the reliable protocol hold the rest until it
    has room, so every demand gives one command, in order."""
    import numpy as np
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from quad_control.interfaces import wrench_from_yc
    from quad_control.nodes import convert
    from quad_control.ros.graph import RosGraph

    n = 5000
    deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with RosGraph(log_dir=tmp_path / "logs") as g:
        board = _Board(g)
        sub = g.subscribe("/motors/command", JointState, deep)
        mixer = g.start("mixer")
        g.wait_for_subscriber("/control/wrench_demand", timeout=30)
        g.wait_for_publisher("/motors/command", timeout=30)
        pub = g.publisher("/control/wrench_demand", type(convert.wrench_msg(0.0, np.zeros(6))),
                          deep)
        for k in range(n):
            pub.publish(convert.wrench_msg(0.004 * (k + 1),
                                           wrench_from_yc(np.array([19.62, 0.0, 0.0, 0.0]))))
        board.wait(lambda b: b.published("/motors/command") >= n, 120,
                   f"the mixer to report {n} /motors/command", (mixer,))
        got = sub.wait_for(n, timeout=60)
    stamps = [convert.seconds(m.header.stamp) for m in got]
    assert len(got) == n and stamps == sorted(stamps)
