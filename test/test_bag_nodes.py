"""bag_recorder and bag_player nodes: real processes on an isolated domain.

Recorder: counts and bit-identical raw CDR after SIGINT, sqlite3 and MCAP, SIGKILL recovery,
an independent reader (``mcap`` + ``mcap_ros2``) on a recorder-made bag. Player: the talker
fixtures (the zero-message trap), remapping, and a cascade_controller fed by the player
reproducing the recorded thrust setpoints bit for bit.
"""

from __future__ import annotations

import os
import signal
import time
from collections import Counter
from pathlib import Path

import pytest
from conftest import DURATION, lockstep_counts
from conftest import short_scenario as _short_scenario

from quad_control.bag import open_bag
from quad_control.nodes.bag_player import parse_remap
from quad_control.nodes.bag_recorder import cdr_stamp_ns, stamp_offset
from quad_control.nodes.sequence import SequenceCheck
from quad_sim.validation import InputError

FIXTURES = Path(os.environ.get("QUAD_FIXTURES", Path(__file__).resolve().parent / "fixtures"))
ROSBAG2 = FIXTURES / "rosbag2"
needs_fixtures = pytest.mark.skipif(not ROSBAG2.is_dir(),
                                    reason=f"rosbag2 fixtures not found at {ROSBAG2}")


# ---------------------------------------------------------------------------- pure helpers
def test_stamp_from_cdr_and_header_detection() -> None:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    String = ts.types["std_msgs/msg/String"]
    raw = ts.serialize_cdr(Header(stamp=Time(sec=3, nanosec=4000), frame_id="w"),
                           "std_msgs/msg/Header")
    assert cdr_stamp_ns(bytes(raw)) == 3_000_004_000
    assert stamp_offset("nav_msgs/msg/Odometry", ts.fielddefs)
    assert stamp_offset("rosgraph_msgs/msg/Clock", ts.fielddefs)
    assert not stamp_offset("std_msgs/msg/String", ts.fielddefs)
    assert not stamp_offset("rcl_interfaces/msg/Log", ts.fielddefs)
    assert cdr_stamp_ns(bytes(ts.serialize_cdr(String(data=""), "std_msgs/msg/String"))) is None


def test_sequence_check_counts_skipped_numbers() -> None:
    """Publication sequence numbers: a skipped number is a lost message; the first one's
    predecessors are missed (not told apart); numbers going back, none at all, or a second
    publisher end the check (rclpy gives no publisher id)."""
    c = SequenceCheck()
    assert [c.add(n) for n in (1, 2, 3, 5, 9, 10)] == [0, 0, 0, 1, 3, 0]
    assert (c.lost, c.missed_before_first, c.unchecked) == (4, 0, "")
    c = SequenceCheck()
    c.add(41)
    assert (c.lost, c.missed_before_first) == (0, 40)
    c.add(42)
    c.add(7)                              # a second writer, or the first one restarted
    assert "several publishers" in c.unchecked
    assert c.add(99) == 0 and c.lost == 0
    for missing in (None, 0, -1, True):   # rmw without sequence numbers
        c = SequenceCheck()
        c.add(missing)
        assert "no publication sequence numbers" in c.unchecked
    c = SequenceCheck()
    c.add(1)
    c.publishers(2)
    assert "2 publishers" in c.unchecked and c.add(5) == 0 and c.lost == 0
    c = SequenceCheck()
    c.publishers(2)                       # before any message, no GIDs: unchecked at once
    assert "2 publishers" in c.unchecked


def test_sequence_check_per_writer_gid() -> None:
    """With the writer's GID each writer's numbers are checked on their own: two writers
    interleaved are not 'numbers going back', and a skip of either one is counted."""
    c = SequenceCheck()
    a, b = b"A" * 16, b"B" * 16
    got = [c.add(n, w) for n, w in ((1, a), (1, b), (2, a), (4, b), (3, a), (5, b), (7, a))]
    assert got == [0, 0, 0, 2, 0, 0, 3]
    assert (c.lost, c.missed_before_first, c.unchecked) == (5, 0, "")
    c.add(9, b"C" * 16)                   # a third writer joining late
    assert c.missed_before_first == 8 and c.unchecked == ""
    c.add(3, b)                           # one writer's numbers going back ends the check
    assert "the same writer numbered back" in c.unchecked


def test_parse_remap() -> None:
    assert parse_remap(["/a:=/b", "/c:=/d/e"]) == {"/a": "/b", "/c": "/d/e"}
    for bad in ("/a", "a:=/b", "/a:=", "/a:=b"):
        with pytest.raises(InputError, match="remap"):
            parse_remap([bad])


# ---------------------------------------------------------------------------- recorder
def _pose(i: int):
    from geometry_msgs.msg import PoseStamped

    m = PoseStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = 10 + i // 4, (i % 4) * 250_000_000
    m.header.frame_id = "world"
    m.pose.position.x = float(i)
    return m


def _pad4(raw: bytes) -> bytes:
    """The payload as DDS delivers it: zero-padded to a multiple of 4 bytes."""
    return bytes(raw) + b"\0" * (-len(raw) % 4)


def _recorder_values(status, rec) -> dict[str, str]:
    """The newest /quad/status values of recorder process ``rec`` ({} before any)."""
    for m in reversed(status.messages):
        if m.name == "bag_recorder" and m.hardware_id == str(rec.popen.pid):
            return {kv.key: kv.value for kv in m.values}
    return {}


def _wait_recorded(status, recs, counts: dict[str, int], key: str | None = None,
                   timeout: float = 60.0) -> None:
    """Wait until every recorder process of ``recs`` reports ``recorded:<topic>`` of at least
    ``counts[topic]`` on /quad/status (and, with ``key``, its value ``key`` at least the sum)."""
    def done(_msgs) -> bool:
        for rec in recs:
            v = _recorder_values(status, rec)
            if any(int(v.get(f"recorded:{t}", 0)) < n for t, n in counts.items()):
                return False
            if key is not None and int(v.get(key, 0)) < sum(counts.values()):
                return False
        return True

    try:
        status.wait_for(until=done, timeout=timeout)
    except TimeoutError:
        raise AssertionError(f"recorders did not report {counts} ({key}): "
                             f"{[_recorder_values(status, r) for r in recs]}") from None


def _publish_known(g, recs, n_pose: int = 30, n_str: int = 7):
    """Publish PoseStamped on /rec/pose (transient local) and String on /rec/chat (best effort
    volatile) after /clock, to the recorder processes ``recs`` (each recording /clock too);
    returns the serialized bytes per topic and the /quad/status subscription, once every
    recorder reports them recorded.

    The messages go out pre-serialized (``publish(bytes)``): rclpy's own serializer leaves
    uninitialised padding bytes, so only raw publishing fixes every byte on the wire. DDS
    pads the payload with zeros to a multiple of 4 bytes (what a subscriber, hence the bag,
    receives): the returned bytes include that padding."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from quad_control.nodes.common import CLOCK_QOS, CONTROL_QOS
    from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC

    status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
    best = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    pubs = {"/rec/pose": g.publisher("/rec/pose", type(_pose(0)), CONTROL_QOS),
            "/rec/chat": g.publisher("/rec/chat", String, best),
            "/clock": g.publisher("/clock", Clock, CLOCK_QOS)}
    # a recorder subscribes once it has discovered the publisher; best effort has no repair,
    # so wait for the DDS match of every publisher (not only the graph's view)
    deadline = time.monotonic() + 30
    for topic, pub in pubs.items():
        while pub.get_subscription_count() < len(recs):
            assert time.monotonic() < deadline, f"{topic}: {len(recs)} recorders not matched"
            time.sleep(0.01)
    sent: dict[str, list[bytes]] = {"/rec/pose": [], "/rec/chat": []}
    c = Clock()
    c.clock.sec = 42
    pubs["/clock"].publish(c)
    _wait_recorded(status, recs, {"/clock": 1})  # the log time of what follows: 42 s
    for i in range(n_pose):
        raw = serialize_message(_pose(i))
        pubs["/rec/pose"].publish(raw)
        sent["/rec/pose"].append(_pad4(raw))
    for i in range(n_str):
        raw = serialize_message(String(data="x" * i))
        pubs["/rec/chat"].publish(raw)
        sent["/rec/chat"].append(_pad4(raw))
    _wait_recorded(status, recs, {"/clock": 1, "/rec/pose": n_pose, "/rec/chat": n_str})
    return sent, status


@pytest.mark.integration
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_recorder_sigint_counts_raw_qos(tmp_path: Path, storage: str) -> None:
    from quad_control.ros.graph import RosGraph

    bag = tmp_path / "rec"
    with RosGraph(log_dir=tmp_path / "logs") as g:
        rec = g.start("bag_recorder", params={
            "output": str(bag), "storage": storage,
            "topics": ["/rec/pose", "/rec/chat", "/clock"]})
        sent, _ = _publish_known(g, [rec])
        code = rec.stop(signal.SIGINT)
        log = rec.log_text()
    assert code == 0, log
    assert "closed, 38 messages" in log
    with open_bag(bag) as b:
        assert b.storage_id == storage and b.metadata_version == 9 and b.mode == "folder"
        assert {t: i.count for t, i in b.topics.items()} == {"/rec/pose": 30, "/rec/chat": 7,
                                                              "/clock": 1}
        got: dict[str, list[tuple[int, bytes]]] = {"/rec/pose": [], "/rec/chat": []}
        for topic, _t, ns, raw in b.messages():
            if topic != "/clock":
                got[topic].append((ns, bytes(raw)))
        # raw CDR exactly as published, in order
        assert [r for _, r in got["/rec/pose"]] == sent["/rec/pose"]
        assert [r for _, r in got["/rec/chat"]] == sent["/rec/chat"]
        # log time: header stamp for PoseStamped, the last /clock (42 s) for String
        assert [ns for ns, _ in got["/rec/pose"]] == [
            (10 + i // 4) * 10**9 + (i % 4) * 250_000_000 for i in range(30)]
        assert {ns for ns, _ in got["/rec/chat"]} == {42 * 10**9}
        qp = b.topics["/rec/pose"].offered_qos_profiles
        qc = b.topics["/rec/chat"].offered_qos_profiles
        assert len(qp) == len(qc) == 1
        assert qp[0].reliability.name == "RELIABLE"
        assert qp[0].durability.name == "TRANSIENT_LOCAL"
        assert qc[0].reliability.name == "BEST_EFFORT"
        assert qc[0].durability.name == "VOLATILE"


def _flood(g, topic: str, n: int, recorders: int = 1, before=None) -> list[bytes]:
    """Publish ``n`` pre-serialized PoseStamped on ``topic`` as fast as this process can, once
    ``recorders`` subscriptions have matched, and return only when every subscriber has
    acknowledged every message: they are all in the recorders' DDS readers then, taken or
    not. The writer keeps all ``n`` (reliable, transient local, keep-last ``n``), so it never
    overwrites one that was not acknowledged. ``before()``, if given, is called after the first
    message, before the others. Returns the bytes as a subscriber receives them.
    """
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = g.publisher(topic, type(_pose(0)), qos)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < recorders:  # the DDS matched count
        assert time.monotonic() < deadline, f"{topic}: no {recorders} matched subscription(s)"
        time.sleep(0.01)
    raws = [serialize_message(_pose(i)) for i in range(n)]
    pub.publish(raws[0])
    if before is not None:
        before()
    for raw in raws[1:]:
        pub.publish(raw)
    assert pub.wait_for_all_acked(Duration(seconds=120)), f"{topic}: not acknowledged"
    return [_pad4(r) for r in raws]


#: messages per flood: more than a recorder takes in the time the acknowledgements need, and
#: no more than its keep-last queue_depth (10 000) holds
FLOOD = 10_000


@pytest.mark.integration
@pytest.mark.parametrize("take_period_s", [0.0, 1.0], ids=["callback", "polled"])
def test_recorder_sigint_right_after_a_flood_records_every_message(
        tmp_path: Path, take_period_s: float) -> None:
    """A flood on a recorded topic, SIGINT as soon as the recorder's reader has acknowledged
    the last message (what the bag player waits for before it exits), three times: every
    message is in the bag, in order, whether the recorder had taken it yet or not. Before the
    fix a recorder with ``take_period_s: 0`` (the default) dropped what its subscription still
    held (the README's replay example: 18 137 of 28 015), and a SIGINT that came while a
    message was being written dropped it and left a bag that reads only up to that message
    (KeyboardInterrupt in the middle of an MCAP record). Polled every 1 s, the first take may
    come only after SIGINT, when the graph can no longer be asked for the offered QoS: it is
    stored all the same."""
    from quad_control.ros.graph import RosGraph

    with RosGraph(log_dir=tmp_path / "logs") as g:
        for k in range(3):
            bag, topic = tmp_path / f"rec{k}", f"/flood/r{k}"
            rec = g.start("bag_recorder", params={
                "output": str(bag), "topics": [topic], "take_period_s": take_period_s})
            sent = _flood(g, topic, FLOOD)
            code = rec.stop(signal.SIGINT, timeout=60)
            log = rec.log_text()
            assert code == 0, log
            assert f"closed, {FLOOD} messages" in log, (k, log[-2000:])
            assert "LOST" not in log and "error" not in log, log[-2000:]
            with open_bag(bag) as b:
                assert [bytes(r) for *_, r in b.messages()] == sent, k
                assert b.custom_data == {} and b.warnings == []
                (qos,) = b.topics[topic].offered_qos_profiles
                assert qos.durability.name == "TRANSIENT_LOCAL"


@pytest.mark.integration
def test_recorder_reports_what_its_full_queue_dropped(tmp_path: Path) -> None:
    """A queue too short for a flood (queue_depth 50, taken once a second): what the
    subscription's keep-last queue dropped is not silent. The first message is recorded before
    the flood (the recorder's ``recorded:`` count on /quad/status says so), so every message
    after it is either in the bag or counted lost (a skipped sequence number): together exactly
    the messages published. The close line, metadata.yaml's custom_data and the reader's
    warning give the same number, and the last message is always recorded."""
    import yaml
    from diagnostic_msgs.msg import DiagnosticStatus

    from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC, parse_status
    from quad_control.ros.graph import RosGraph

    n, topic, bag = 3000, "/flood/short", tmp_path / "short"
    with RosGraph(log_dir=tmp_path / "logs") as g:
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        rec = g.start("bag_recorder", params={
            "output": str(bag), "topics": [topic], "queue_depth": 50, "take_period_s": 1.0})

        def first_recorded(msgs: list) -> bool:
            return any(parse_status(m).recorded.get(topic, 0) >= 1 for m in msgs)

        sent = _flood(g, topic, n, before=lambda: status.wait_for(until=first_recorded,
                                                                   timeout=60))
        assert rec.stop(signal.SIGINT, timeout=60) == 0, rec.log_text()
        log = rec.log_text()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = meta["custom_data"] or {}
    lost = int(custom.get(f"lost:{topic}", 0))
    with open_bag(bag) as b:
        got = [bytes(r) for *_, r in b.messages()]
        warnings = b.warnings
    print(f"\n{n} published: {len(got)} recorded, {lost} reported lost")
    assert f"missed_before_first:{topic}" not in custom
    assert len(got) + lost == n, log
    assert got[0] == sent[0] and got[-1] == sent[-1]
    assert f"closed, {len(got)} messages" in log
    if lost:
        assert f"LOST {lost} messages before the bag ({topic}: {lost})" in log
        assert any(f"{topic}: {lost}" in w for w in warnings), warnings
    else:
        assert "LOST" not in log and not warnings


@pytest.mark.integration
def test_recorder_sigkill_recovery_and_independent_reader(tmp_path: Path) -> None:
    """SIGKILL: everything received before the last timer flush (flush_period_s = 0.2 s) is
    recovered from the footer-less MCAP; here all 30 + 7 messages and the /clock, killed once
    the recorder reports them flushed (``flushed`` on /quad/status). Then a cleanly closed
    recorder bag read by mcap + mcap_ros2."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from quad_control.ros.graph import RosGraph

    killed, clean = tmp_path / "killed", tmp_path / "clean"
    with RosGraph(log_dir=tmp_path / "logs") as g:
        rec_k = g.start("bag_recorder", params={"output": str(killed), "flush_period_s": 0.2,
                                                "topics": ["/rec/pose", "/rec/chat", "/clock"]})
        rec_c = g.start("bag_recorder", params={"output": str(clean), "topics": []})
        sent, status = _publish_known(g, [rec_k, rec_c])
        _wait_recorded(status, [rec_k], {"/clock": 1, "/rec/pose": 30, "/rec/chat": 7},
                       key="flushed")  # all 38 written before a timer flush
        assert rec_k.stop(signal.SIGKILL) == -signal.SIGKILL
        assert rec_c.stop(signal.SIGTERM) == 0, rec_c.log_text()
    assert not (killed / "metadata.yaml").exists()
    with open_bag(killed) as b:
        assert b.mode == "recovered"
        assert b.recovered_messages == 38
        got = Counter(t for t, *_ in b.messages())
        assert got == {"/rec/pose": 30, "/rec/chat": 7, "/clock": 1}
        raws = [bytes(r) for t, _, _, r in b.messages("/rec/pose")]
        assert raws == sent["/rec/pose"]
    # independent reader on the cleanly closed bag ("all topics" mode: /clock too)
    with open_bag(clean) as b:
        expected = {t: i.count for t, i in b.topics.items()}
    assert expected["/rec/pose"] == 30 and expected["/rec/chat"] == 7
    assert "/rosout" not in expected and "/parameter_events" not in expected
    counts: Counter[str] = Counter()
    (mcap_file,) = clean.glob("*.mcap")
    with mcap_file.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, _msg, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            assert "offered_qos_profiles" in channel.metadata
            if channel.topic == "/rec/pose":
                assert decoded.header.frame_id == "world"
    assert dict(counts) == expected


@pytest.mark.integration
def test_recorder_refuses_bad_parameters(tmp_path: Path) -> None:
    from quad_control.ros.graph import RosGraph

    (tmp_path / "exists").mkdir()
    with RosGraph(log_dir=tmp_path / "logs") as g:
        bad = [g.start("bag_recorder", params={"output": str(tmp_path / "a"),
                                               "storage": "rosbag"}),
               g.start("bag_recorder", params={"output": str(tmp_path / "exists")})]
        for p in bad:
            p.popen.wait(20)
        logs = [p.log_text() for p in bad]
        codes = [p.returncode for p in bad]
    assert codes == [2, 2], logs
    assert "storage" in logs[0] and "exists already" in logs[1]
    assert not (tmp_path / "a").exists()


# ---------------------------------------------------------------------------- player
@needs_fixtures
@pytest.mark.integration
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_player_talker_fixture_trap(tmp_path: Path, storage: str) -> None:
    """The talker bags: rosbags' folder reader yields 0 of their 20 messages; the player must
    still publish all 10 /topic strings, in order, remapped to /chatter."""
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    from quad_control.ros.graph import RosGraph

    with RosGraph(log_dir=tmp_path / "logs") as g:
        sub = g.subscribe("/chatter", String, QoSProfile(depth=100))  # reliable, volatile
        player = g.start("bag_player", params={
            "bag": str(ROSBAG2 / storage / "talker"), "topics": ["/topic"],
            "remap": ["/topic:=/chatter"], "as_fast_as_possible": True,
            "wait_for_subscribers": 1, "start_delay_s": 0.3})
        msgs = sub.wait_for(10, timeout=20)
        assert player.popen.wait(20) == 0, player.log_text()
    assert [m.data for m in msgs] == [f"Hello, world! {i}" for i in range(10)]


@needs_fixtures
@pytest.mark.integration
def test_player_refuses_unplayable_and_missing(tmp_path: Path) -> None:
    """cdr_test holds only test_msgs types (not installed): a clear refusal naming them;
    a missing bag and an unknown topic: refused with exit 2."""
    from quad_control.ros.graph import RosGraph

    with RosGraph(log_dir=tmp_path / "logs") as g:
        ps = [g.start("bag_player", params={"bag": str(ROSBAG2 / "mcap" / "cdr_test")}),
              g.start("bag_player", params={"bag": str(tmp_path / "nope")}),
              g.start("bag_player", params={"bag": str(ROSBAG2 / "sqlite3" / "talker"),
                                            "topics": ["/nothing"]})]
        for p in ps:
            p.popen.wait(20)
        logs = [p.log_text() for p in ps]
        codes = [p.returncode for p in ps]
    assert codes == [2, 2, 2], logs
    assert "test_msgs/msg/BasicTypes" in logs[0]
    assert "nope" in logs[1]
    assert "/nothing" in logs[2]



# ---------------------------------------------------------------------------- pipeline bags
# ``pipeline_bags`` (the same 1.5 s lockstep run recorded twice) lives in conftest.py.


def _contents(bag: Path) -> dict[str, list[tuple[int, str]]]:
    """Per topic: (log time [ns], repr of the deserialized message), in bag order."""
    out: dict[str, list[tuple[int, str]]] = {}
    with open_bag(bag) as b:
        for topic, msgtype, ns, raw in b.messages():
            out.setdefault(topic, []).append((ns, repr(b.deserialize(raw, msgtype))))
    return out


@pytest.mark.integration
def test_pipeline_bag_complete_and_deterministic(pipeline_bags: list[Path]) -> None:
    """Nothing lost at full rate (counts = the tick count), and two runs give the same
    messages with the same log times on every topic."""
    from quad_control.ros.pipeline import BAG_TOPICS, check_counts

    a, b = (_contents(p) for p in pipeline_bags)
    assert set(a) == set(BAG_TOPICS)
    check_counts({t: len(m) for t, m in a.items()}, lockstep_counts(DURATION))
    for topic in BAG_TOPICS:
        assert a[topic] == b[topic], topic
    with open_bag(pipeline_bags[0]) as bag:
        assert bag.metadata_version == 9 and bag.storage_id == "mcap"
        qos = bag.topics["/imu/data"].offered_qos_profiles[0]
        assert qos.durability.name == "TRANSIENT_LOCAL" and qos.reliability.name == "RELIABLE"
        clock = bag.topics["/clock"].offered_qos_profiles[0]
        assert clock.durability.name == "VOLATILE" and clock.reliability.name == "RELIABLE"


@pytest.mark.integration
def test_status_topic_counts_match_the_bag(pipeline_runs: list) -> None:
    """/quad/status at the end of a run: every publisher's per-topic count (what the runner
    compares with) equals the bag's count and the recorder's own, and the lockstep tick count;
    the simulator reports done with its simulated time and real-time factor."""
    from quad_control.nodes import CHAIN_NODES
    from quad_control.ros.pipeline import BAG_TOPICS

    for run in pipeline_runs:
        with open_bag(run.bag) as b:
            bag = {t: i.count for t, i in b.topics.items()}
        assert {t: run.published[t] for t in BAG_TOPICS} == bag
        assert {t: run.recorded[t] for t in BAG_TOPICS} == bag
        assert bag == lockstep_counts(DURATION)
        assert set(CHAIN_NODES) | {"bag_recorder"} <= set(run.status)
        sim = run.status["dynamics_sim"]
        assert sim.state == "done" and sim.sim_time_s == pytest.approx(DURATION, abs=1e-9)
        assert run.sim_time_s == pytest.approx(DURATION, abs=1e-9)
        assert run.real_time_factor is not None and run.real_time_factor > 0
        # each topic has exactly one publishing node, the one of the README's table
        owners = {t: [n for n, r in run.status.items() if t in r.published] for t in BAG_TOPICS}
        assert owners["/clock"] == ["dynamics_sim"] and owners["/imu/data"] == ["sensor_emulator"]
        assert owners["/motors/command"] == ["mixer"]
        assert all(len(o) == 1 for o in owners.values()), owners


@pytest.mark.integration
def test_player_feeds_cascade_same_outputs(pipeline_bags: list[Path], tmp_path: Path) -> None:
    """/imu/data + /mocap/pose of a recorded run replayed (as fast as possible) into a fresh
    cascade_controller with the same parameters: its /control/thrust_setpoint equals the
    recorded one message for message (stamps and values, bit for bit)."""
    from geometry_msgs.msg import WrenchStamped

    from quad_control.loop.configuration import node_parameters
    from quad_control.nodes.common import CONTROL_QOS
    from quad_control.ros.graph import RosGraph

    bag = pipeline_bags[0]
    with open_bag(bag) as b:
        recorded = [b.deserialize(r, t) for _, t, _, r in b.messages("/control/thrust_setpoint")]
    params = node_parameters(_short_scenario())["cascade_controller"]
    with RosGraph(log_dir=tmp_path / "logs") as g:
        sub = g.subscribe("/control/thrust_setpoint", WrenchStamped, CONTROL_QOS)
        casc = g.start("cascade_controller", params=params)
        g.wait_for_publisher("/control/thrust_setpoint", timeout=30)
        player = g.start("bag_player", params={
            "bag": str(bag), "topics": ["/imu/data", "/mocap/pose"],
            "as_fast_as_possible": True, "publish_clock": False,
            "wait_for_subscribers": 1, "start_delay_s": 0.3})
        got = sub.wait_for(len(recorded), timeout=60)
        assert player.popen.wait(30) == 0, player.log_text()
        assert casc.alive(), casc.log_text()
    assert len(got) == len(recorded) == round(DURATION * 250) + 1
    for m, r in zip(got, recorded, strict=True):
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (r.header.stamp.sec,
                                                                r.header.stamp.nanosec)
        assert m.wrench.force.z == r.wrench.force.z


@pytest.mark.integration
def test_node_death_names_node_and_bag_finalized(tmp_path: Path) -> None:
    """The cascade is killed mid-run: PipelineError names it and quotes its log; the recorder
    got SIGINT, so the bag so far is finalized (metadata.yaml, readable as a folder)."""
    import threading

    from quad_control.ros.pipeline import PipelineError, run_pipeline

    def kill_cascade_later(g) -> None:
        from rosgraph_msgs.msg import Clock

        from quad_control.nodes.common import CLOCK_QOS

        casc = next(p for p in g.processes if p.name == "cascade_controller")
        clock = g.subscribe("/clock", Clock, CLOCK_QOS)

        def kill() -> None:  # once the run has made progress (0.2 s simulated)
            try:
                clock.wait_for(50, timeout=60)
            finally:
                casc.popen.kill()

        threading.Thread(target=kill, daemon=True).start()

    bag = tmp_path / "bag"
    sc = _short_scenario()
    import dataclasses

    with pytest.raises(PipelineError, match="cascade_controller") as err:
        run_pipeline(dataclasses.replace(sc, duration=30.0), bag=bag, log_dir=tmp_path / "logs",
                     progress=False, extra_nodes=kill_cascade_later)
    assert "last lines" in str(err.value)
    assert (bag / "metadata.yaml").is_file()
    with open_bag(bag) as b:
        assert b.mode == "folder" and b.message_count > 0
