"""Tests of quad_control.bag: real rosbag2 fixtures, writer round trips, recovery, CLI."""

from __future__ import annotations

import json
import os
import shutil
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import pytest
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.typesys import Stores, get_typestore

from quad_control.bag import BagWriter, bag_info, open_bag, to_qos
from quad_control.bag.cli import main
from quad_control.bag.writer import DURATION_INFINITE
from quad_sim.validation import InputError

# Real bags written by ROS 2 itself (copied from the project's shared fixtures; see
# test/fixtures/README.md). QUAD_FIXTURES may point to another copy.
FIXTURES = Path(os.environ.get("QUAD_FIXTURES", Path(__file__).resolve().parent / "fixtures"))
ROSBAG2 = FIXTURES / "rosbag2"
needs_fixtures = pytest.mark.skipif(
    not ROSBAG2.is_dir(), reason=f"rosbag2 fixtures not found at {ROSBAG2} (set QUAD_FIXTURES)"
)

EXPECTED = {
    "cdr_test": {"/test_topic": ("test_msgs/msg/BasicTypes", 3),
                 "/array_topic": ("test_msgs/msg/Arrays", 4)},
    "talker": {"/topic": ("std_msgs/msg/String", 10), "/rosout": ("rcl_interfaces/msg/Log", 10)},
}
VERSION = {"cdr_test": 7, "talker": 4}
FIXTURE_IDS = [(s, n) for s in ("mcap", "sqlite3") for n in ("cdr_test", "talker")]

TS = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture
def fixture_bag(tmp_path: Path, request: pytest.FixtureRequest) -> Path:
    """A writable copy of one fixture bag folder."""
    storage, name = request.param
    dst = tmp_path / storage / name
    shutil.copytree(ROSBAG2 / storage / name, dst)
    for f in dst.rglob("*"):
        f.chmod(0o644)
    return dst


@needs_fixtures
@pytest.mark.parametrize("fixture_bag", FIXTURE_IDS, indirect=True, ids=lambda x: "/".join(x))
def test_fixture_info_counts_types_storage_version(fixture_bag: Path) -> None:
    storage, name = fixture_bag.parent.name, fixture_bag.name
    info = bag_info(fixture_bag)
    assert info["storage"] == storage
    assert info["metadata_version"] == VERSION[name]
    topics = {t["name"]: (t["type"], t["count"]) for t in info["topics"]}
    for topic, expected in EXPECTED[name].items():
        assert topics[topic] == expected
    total = sum(c for _, c in EXPECTED[name].values())
    assert info["message_count"] == total
    assert info["duration_ns"] == 4531096768 if name == "talker" else 151137181
    with open_bag(fixture_bag) as bag:
        msgs = list(bag.messages())
        assert len(msgs) == total
        assert Counter(m.topic for m in msgs) == {k: v[1] for k, v in EXPECTED[name].items()}
        assert all(isinstance(m.raw, bytes) and m.raw[:2] == b"\x00\x01" for m in msgs)
        assert [m.timestamp_ns for m in msgs] == sorted(m.timestamp_ns for m in msgs)
        assert msgs[0].timestamp_ns == bag.start_ns and msgs[-1].timestamp_ns == bag.end_ns


@needs_fixtures
@pytest.mark.parametrize("fixture_bag", [("mcap", "talker"), ("sqlite3", "talker")],
                         indirect=True, ids=lambda x: "/".join(x))
def test_talker_trap_falls_back_with_warning(fixture_bag: Path) -> None:
    from rosbags.rosbag2 import Reader

    with Reader(fixture_bag) as raw:  # the trap itself, as documented
        assert raw.message_count == 20
        assert sum(1 for _ in raw.messages()) == 0
    with open_bag(fixture_bag) as bag:
        assert bag.mode == "storage"
        assert bag.message_count == 20 and bag.metadata_message_count == 20
        assert bag.warning and "yields none" in bag.warning and "/topic" in bag.warning
        strings = [bag.deserialize(m.raw, m.msgtype).data for m in bag.messages("/topic")]
        assert len(strings) == 10
        # "Hello World: N"-like; the fixture holds "Hello, world! 0" .. "Hello, world! 9"
        assert strings == [f"Hello, world! {i}" for i in range(10)]
        logs = [bag.deserialize(m.raw, m.msgtype) for m in bag.messages(["/rosout"])]
        assert len(logs) == 10 and all(log.msg.startswith("Publishing") for log in logs)
    assert bag_info(fixture_bag)["warnings"]


@needs_fixtures
@pytest.mark.parametrize("fixture_bag", [("mcap", "cdr_test"), ("sqlite3", "cdr_test")],
                         indirect=True, ids=lambda x: "/".join(x))
def test_embedded_test_msgs_types_decode(fixture_bag: Path) -> None:
    with open_bag(fixture_bag) as bag:
        assert bag.mode == "folder" and not bag.warnings
        assert "test_msgs/msg/BasicTypes" not in get_typestore(Stores.ROS2_JAZZY).fielddefs
        assert bag.unknown_types() == {}
        basic = [bag.deserialize(m.raw, m.msgtype) for m in bag.messages("/test_topic")]
        arrays = [bag.deserialize(m.raw, m.msgtype) for m in bag.messages("/array_topic")]
    assert len(basic) == 3 and len(arrays) == 4
    assert isinstance(basic[0].bool_value, bool)
    assert len(arrays[0].basic_types_values) == 3
    assert list(arrays[0].string_values_default) == ["", "max value", "min value"]


@needs_fixtures
@pytest.mark.parametrize("fixture_bag", [("mcap", "talker")], indirect=True,
                         ids=lambda x: "/".join(x))
def test_storage_file_directly_and_unknown_type(fixture_bag: Path) -> None:
    with open_bag(fixture_bag / "talker.mcap") as bag:
        assert bag.message_count == 20 and not bag.warnings and bag.storage_id == "mcap"
        raw = next(iter(bag.messages("/topic"))).raw
        with pytest.raises(InputError, match="my_pkg/msg/Nope"):
            bag.deserialize(raw, "my_pkg/msg/Nope")
        with pytest.raises(InputError, match="unknown topic"):
            list(bag.messages("/nope"))


def _imu(i: int) -> bytes:
    Imu, Header, Time = (TS.types[t] for t in ("sensor_msgs/msg/Imu", "std_msgs/msg/Header",
                                                "builtin_interfaces/msg/Time"))
    Quat, Vec = TS.types["geometry_msgs/msg/Quaternion"], TS.types["geometry_msgs/msg/Vector3"]
    import numpy as np

    msg = Imu(header=Header(Time(i, 1000 * i), "imu_link"),
              orientation=Quat(0.0, 0.0, 0.0, 1.0), orientation_covariance=np.zeros(9),
              angular_velocity=Vec(0.0, 0.01 * i, 0.0),
              angular_velocity_covariance=np.eye(3).ravel(),
              linear_acceleration=Vec(0.1 * i, 0.0, 9.81),
              linear_acceleration_covariance=np.zeros(9))
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/Imu"))


def _pose(i: int) -> bytes:
    T = TS.types
    msg = T["geometry_msgs/msg/PoseStamped"](
        T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](i, 0), "map"),
        T["geometry_msgs/msg/Pose"](T["geometry_msgs/msg/Point"](i, 2.0 * i, -1.0),
                                    T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0)),
    )
    return bytes(TS.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))


def _write_sample(path: Path, storage: str = "mcap", n: int = 30, **kw: object) -> list:
    """Write n Imu + n//3 PoseStamped messages; return [(topic, ts, raw)] as written."""
    written = []
    with BagWriter(path, storage=storage, **kw) as bag:
        bag.add_topic("/imu", "sensor_msgs/msg/Imu", offered_qos="sensor_data")
        bag.add_topic("/pose", "geometry_msgs/msg/PoseStamped",
                      offered_qos={"reliability": "reliable", "durability": "transient_local",
                                   "depth": 1})
        for i in range(n):
            ts = 1_700_000_000_000_000_000 + i * 10_000_000
            written.append(("/imu", ts, _imu(i)))
            bag.write("/imu", ts, written[-1][2])
            if i % 3 == 0:
                written.append(("/pose", ts + 1, _pose(i)))
                bag.write("/pose", ts + 1, written[-1][2])
    return written


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip_bit_identical(tmp_path: Path, storage: str) -> None:
    path = tmp_path / "out"
    written = _write_sample(path, storage)
    assert (path / "metadata.yaml").is_file()
    with open_bag(path) as bag:
        assert bag.mode == "folder" and not bag.warnings
        assert bag.metadata_version == 9 and bag.storage_id == storage
        got = [(m.topic, m.timestamp_ns, m.raw) for m in bag.messages()]
        assert sorted(got) == sorted(written)
        assert bag.topics["/imu"].count == 30 and bag.topics["/pose"].count == 10
        qos = bag.topics["/pose"].offered_qos_profiles[0]
        assert qos.reliability == QosReliability.RELIABLE
        assert qos.durability == QosDurability.TRANSIENT_LOCAL and qos.depth == 1
        imu = bag.deserialize(got[0][2], "sensor_msgs/msg/Imu")
        assert imu.header.frame_id == "imu_link" and imu.linear_acceleration.z == 9.81
    meta = (path / "metadata.yaml").read_text()
    assert "version: 9" in meta and "best_effort" in meta and "transient_local" in meta


def test_written_mcap_independent_reader(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = tmp_path / "out"
    _write_sample(path, "mcap", n=12)
    info = bag_info(path)
    counts: Counter[str] = Counter()
    with (path / "out.mcap").open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, _msg, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            assert schema.name in {"sensor_msgs/msg/Imu", "geometry_msgs/msg/PoseStamped"}
            if channel.topic == "/pose":
                assert decoded.header.frame_id == "map"
            assert "offered_qos_profiles" in channel.metadata
    assert counts == {t["name"]: t["count"] for t in info["topics"]}
    assert sum(counts.values()) == info["message_count"] == 16


def test_truncated_mcap_is_recovered(tmp_path: Path) -> None:
    path = tmp_path / "out"
    written = _write_sample(path, "mcap", n=60, chunk_size=2048)
    data = (path / "out.mcap").read_bytes()
    killed = tmp_path / "killed"
    killed.mkdir()  # a killed writer leaves no metadata.yaml and no summary/footer
    (killed / "killed.mcap").write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(InputError, match="recover=True"):
        open_bag(killed / "killed.mcap", recover=False)
    with open_bag(killed) as bag:
        assert bag.mode == "recovered"
        n = bag.recovered_messages
        assert 0 < n < len(written) and bag.message_count == n
        assert f"recovered {n} complete messages" in bag.warning
        assert "no metadata.yaml" in bag.warning
        got = [(m.topic, m.timestamp_ns, m.raw) for m in bag.messages()]
    assert len(got) == n and got == written[:n]  # a prefix, bit-identical
    info = bag_info(killed / "killed.mcap")
    assert info["recovered_messages"] == n


def test_flush_makes_data_survive_without_close(tmp_path: Path) -> None:
    """Simulate SIGKILL: flush, then never close (copy the files as they are on disk)."""
    for storage, suffix in (("mcap", ".mcap"), ("sqlite3", ".db3")):
        path = tmp_path / storage
        bag = BagWriter(path, storage=storage, flush_interval=3600)
        bag.add_topic("/pose", "geometry_msgs/msg/PoseStamped", offered_qos="default")
        for i in range(5):
            bag.write("/pose", 1000 + i, _pose(i))
        bag.flush()
        bag.write("/pose", 2000, _pose(9))  # after the last flush: may be lost
        snap = tmp_path / f"snap_{storage}"
        snap.mkdir()
        shutil.copy(path / f"{storage}{suffix}", snap / f"snap{suffix}")
        with open_bag(snap) as got:
            assert got.message_count >= 5
        bag.close()


def test_full_chunk_reaches_the_file_without_flush_or_close(tmp_path: Path) -> None:
    """A chunk closed because it outgrew chunk_size is flushed to the OS at once: a killed
    writer loses at most the pending chunk (here 100 records of 46 bytes, 1 KiB chunks)."""
    raw = bytes.fromhex("000100000600000068656c6c6f0000")  # std_msgs/String 'hello'
    bag = BagWriter(tmp_path / "b", chunk_size=1024, flush_interval=3600)
    bag.add_topic("/s", "std_msgs/msg/String")
    for i in range(100):
        bag.write("/s", 1000 + i, raw)
    snap = tmp_path / "snap"
    snap.mkdir()
    shutil.copy(tmp_path / "b" / "b.mcap", snap / "snap.mcap")  # the file as it is on disk
    with open_bag(snap) as got:
        assert got.mode == "recovered"
        assert 100 - (1024 // (31 + len(raw)) + 1) <= got.message_count < 100
    bag.close()


def test_errors_nonexistent_corrupt_empty(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        open_bag(tmp_path / "missing")
    for suffix in (".mcap", ".db3"):
        bad = tmp_path / f"random{suffix}"
        bad.write_bytes(os.urandom(4096))
        with pytest.raises(InputError, match=str(bad)):
            open_bag(bad)
    empty = tmp_path / "empty"
    with BagWriter(empty) as bag:
        bag.add_topic("/imu", "sensor_msgs/msg/Imu")
    with pytest.raises(InputError, match="zero messages"):
        open_bag(empty)
    with pytest.raises(InputError, match="exists already"):
        BagWriter(empty)


def test_writer_refusals_and_qos(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "b") as bag:
        with pytest.raises(InputError, match="not in the ROS 2 Jazzy type store"):
            bag.add_topic("/x", "my_pkg/msg/Nope")
        with pytest.raises(InputError, match="not added"):
            bag.write("/x", 1, b"\x00\x01\x00\x00")
        with pytest.raises(InputError, match="reliability"):
            bag.add_topic("/y", "std_msgs/msg/String", offered_qos={"reliability": "sometimes"})
        bag.add_topic("/s", "std_msgs/msg/String")
        with pytest.raises(InputError, match="timestamp_ns"):
            bag.write("/s", -1, b"")
        bag.write("/s", 5, bytes(TS.serialize_cdr(TS.types["std_msgs/msg/String"]("hi"),
                                                  "std_msgs/msg/String")))
    with pytest.raises(InputError, match="storage"):
        BagWriter(tmp_path / "c", storage="rosbag1")
    # rclpy QoSProfile look-alike (enums with .value, durations with .nanoseconds)
    enum = SimpleNamespace
    profile = SimpleNamespace(history=enum(value=1), depth=7, reliability=enum(value=2),
                              durability=enum(value=2), deadline=SimpleNamespace(nanoseconds=0),
                              lifespan=SimpleNamespace(nanoseconds=2**63 - 1),
                              liveliness=enum(value=1),
                              liveliness_lease_duration=SimpleNamespace(nanoseconds=1_500_000_000),
                              avoid_ros_namespace_conventions=False)
    qos = to_qos(profile)
    assert qos.history == QosHistory.KEEP_LAST and qos.depth == 7
    assert qos.reliability == QosReliability.BEST_EFFORT
    assert qos.lifespan == DURATION_INFINITE and tuple(qos.liveliness_lease_duration) == (1, 5e8)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_custom_data_and_the_recorders_losses(tmp_path: Path, storage: str,
                                              capsys: pytest.CaptureFixture) -> None:
    """custom_data goes into metadata.yaml and comes back as ``bag.custom_data``; the
    ``lost:<topic>`` entries the recorder stores there give a warning (so `quad bag info`
    says so), the other entries none."""
    path = tmp_path / "lossy"
    raw = bytes(TS.serialize_cdr(TS.types["std_msgs/msg/String"]("hi"), "std_msgs/msg/String"))
    with BagWriter(path, storage=storage) as bag:
        bag.add_topic("/s", "std_msgs/msg/String")
        bag.write("/s", 5, raw)
        bag.set_custom_data("lost:/s", "3")
        bag.set_custom_data("missed_before_first:/s", "2")
        for key, value in (("lost:/s", 3), ("", "1"), (None, "1")):
            with pytest.raises(InputError, match="custom_data"):
                bag.set_custom_data(key, value)
    with open_bag(path) as b:
        assert b.custom_data == {"lost:/s": "3", "missed_before_first:/s": "2"}
        assert b.mode == "folder" and b.message_count == 1
        assert b.warnings == ["the recorder lost messages before they reached the bag "
                              "(metadata.yaml custom_data): /s: 3"]
    assert main(["bag", "info", str(path)]) == 0
    assert "/s: 3" in capsys.readouterr().out
    clean = tmp_path / "clean"
    with BagWriter(clean, storage=storage) as bag:
        bag.add_topic("/s", "std_msgs/msg/String")
        bag.write("/s", 5, raw)
        bag.set_custom_data("note", "anything")
    with open_bag(clean) as b:
        assert b.custom_data == {"note": "anything"} and b.warnings == []


def test_cli_info_text_json_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "out"
    _write_sample(path, "mcap", n=6)
    assert main(["bag", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "/imu" in out and "sensor_msgs/msg/Imu" in out and "Metadata version: 9" in out
    assert main(["info", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["message_count"] == 8 and data["storage"] == "mcap"
    assert main(["bag", "info", str(tmp_path / "nope")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_cli_subcommand_registration() -> None:
    import argparse

    from quad_control.bag.cli import add_subcommands

    parser = argparse.ArgumentParser(prog="quad")
    add_subcommands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["bag", "info", "x", "--json"])
    assert args.bag == "x" and args.json and callable(args.func)


def test_real_sigkill_mid_recording(tmp_path: Path) -> None:
    """A writer process killed with SIGKILL: every message up to the last flush is readable."""
    import signal
    import subprocess
    import sys

    script = (
        "import sys, time\n"
        "from quad_control.bag import BagWriter\n"
        "bag = BagWriter(sys.argv[1], flush_interval=0.0)\n"
        "bag.add_topic('/s', 'std_msgs/msg/String', offered_qos='default')\n"
        "raw = bytes.fromhex('000100000600000068656c6c6f0000')\n"  # std_msgs/String 'hello'
        "for i in range(40):\n"
        "    bag.write('/s', 1000 + i, raw)\n"
        "print('written', flush=True)\n"
        "time.sleep(60)\n"
    )
    path = tmp_path / "killed"
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.Popen([sys.executable, "-c", script, str(path)], stdout=subprocess.PIPE,
                            text=True, env=env)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "written"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert not (path / "metadata.yaml").exists()
    with open_bag(path) as bag:
        assert bag.mode == "recovered" and bag.recovered_messages == 40
        assert all(bag.deserialize(m.raw, m.msgtype).data == "hello" for m in bag.messages())


# A bag of the BagWriter that wrapped rosbags' MCAP writer (see test/fixtures/README.md).
ROSBAGS_WRITER_BAG = Path(__file__).resolve().parent / "fixtures" / "bagwriter_rosbags" / "sample"


def test_bag_of_the_rosbags_based_writer_still_reads(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    mcap = ROSBAGS_WRITER_BAG / "sample.mcap"
    with mcap.open("rb") as fh:
        assert make_reader(fh).get_header().library == "rosbags-0.11.9"
    written = _write_sample(tmp_path / "ref", "mcap", n=30, chunk_size=2048)  # the same content
    with open_bag(ROSBAGS_WRITER_BAG) as bag:
        assert bag.mode == "folder" and not bag.warnings and bag.metadata_version == 9
        assert bag.crc_coverage == (6, 6)
        assert [(m.topic, m.timestamp_ns, m.raw) for m in bag.messages()] == written
        assert bag.topics["/pose"].offered_qos_profiles[0].depth == 1
    data = mcap.read_bytes()
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "cut.mcap").write_bytes(data[: len(data) // 2])
    with open_bag(cut) as bag:
        n = bag.recovered_messages
        assert bag.mode == "recovered" and 0 < n < 40
        assert [(m.topic, m.timestamp_ns, m.raw) for m in bag.messages()] == written[:n]
    with mcap.open("rb") as fh:
        third = sorted(c.chunk_start_offset for c in make_reader(fh).get_summary().chunk_indexes)[2]
    flipped = tmp_path / "flipped"
    shutil.copytree(ROSBAGS_WRITER_BAG, flipped)
    damaged = bytearray(data)
    damaged[third + 200] ^= 0xFF
    (flipped / "sample.mcap").write_bytes(bytes(damaged))
    with open_bag(flipped) as bag:
        (rec,) = bag.recovery
        assert bag.mode == "recovered" and rec["damaged"][0].startswith(f"chunk at offset {third} ")
        assert rec["messages_expected"] == 40
        assert bag.message_count + sum(rec["not_recovered"].values()) == 40
        got = [(m.topic, m.timestamp_ns, m.raw) for m in bag.messages()]
    assert got and set(got) < set(written)


def test_written_mcap_records_are_what_rosbag2_jazzy_writes(tmp_path: Path) -> None:
    """mcap's Writer writes the file (profile, encodings, channel metadata, metadata record,
    statistics, CRCs); metadata.yaml stays what the rosbags-based writer wrote, byte for byte."""
    from mcap.reader import make_reader

    path = tmp_path / "sample"  # the fixture's name: its file is sample.mcap too
    written = _write_sample(path, "mcap", n=30, chunk_size=2048)
    meta = (path / "metadata.yaml").read_text()
    assert meta == (ROSBAGS_WRITER_BAG / "metadata.yaml").read_text()
    with (path / "sample.mcap").open("rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == "ros2" and header.library.startswith("mcap-python/")
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            "sensor_msgs/msg/Imu": "ros2msg", "geometry_msgs/msg/PoseStamped": "ros2msg"}
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert sorted(ch.metadata) == ["offered_qos_profiles", "topic_type_hash"]
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
            assert ch.metadata["topic_type_hash"] in meta
        assert summary.statistics.message_count == len(written) == 40
        assert len(summary.chunk_indexes) > 3
        assert all(c.compression == "" and c.message_index_length > 0
                   for c in summary.chunk_indexes)
        (record,) = list(reader.iter_metadata())
        assert record.name == "rosbag2" and "version: 9" in record.metadata["serialized_metadata"]
        got = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(
            log_time_order=False)]
    assert got == written


@needs_fixtures
@pytest.mark.parametrize("fixture_bag", [("mcap", "cdr_test")], indirect=True,
                         ids=lambda x: "/".join(x))
def test_chunk_without_crc_with_broken_records_is_named(fixture_bag: Path) -> None:
    """rosbag2 writes no chunk CRCs by default: a record length inside such a chunk that runs
    past the chunk is found on opening and the chunk named (rosbags would fail part-way)."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader

    f = fixture_bag / "cdr_test_0.mcap"
    with f.open("rb") as fh:
        (ci,) = make_reader(fh).get_summary().chunk_indexes
        fh.seek(min(ci.message_index_offsets.values()))
        index = next(StreamReader(fh, skip_magic=True).records)  # a message index record
    data = bytearray(f.read_bytes())
    records_start = ci.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + 8  # no compression name
    data[records_start + index.records[0][1] + 1 + 5] ^= 0x40  # a message's record length
    f.write_bytes(bytes(data))
    with pytest.raises(InputError, match=f"chunk at offset {ci.chunk_start_offset} .*do not fill"):
        open_bag(fixture_bag)


def test_damaged_first_chunk_keeps_the_topics_of_the_summary(tmp_path: Path) -> None:
    """The first chunk holds the schema and channel records. Damaged, the CRC-checked summary
    still names every topic: the other chunks' messages are all read, the loss is per topic."""
    from mcap.reader import make_reader

    path = tmp_path / "out"
    written = _write_sample(path, "mcap", n=60, chunk_size=2048)
    f = path / "out.mcap"
    with f.open("rb") as fh:
        first = min(c.chunk_start_offset for c in make_reader(fh).get_summary().chunk_indexes)
    data = bytearray(f.read_bytes())
    data[first + 100] ^= 0xFF  # inside the chunk's records (its header is 49 bytes)
    f.write_bytes(bytes(data))
    with open_bag(path) as bag:
        (rec,) = bag.recovery
        got = [(m.topic, m.timestamp_ns, m.raw) for m in bag.messages()]
        assert rec["damaged"][0].startswith(f"chunk at offset {first} ")
        assert len(got) == bag.message_count > 0 and set(got) < set(written)
        assert rec["not_recovered"] and set(rec["not_recovered"]) <= {"/imu", "/pose"}  # named
        assert sum(rec["not_recovered"].values()) == len(written) - len(got)
