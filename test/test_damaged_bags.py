"""Damaged and incomplete bags: ``quad analyze`` and ``quad bag``
never print a traceback; they exit 2 naming the bag, topic or offset, or give a result whose
report and ``metrics.json`` say exactly what was recovered, refused or omitted.
``quad bag diff`` proves that two lockstep runs record identical message streams.

The bags are the shared lockstep pipeline run of ``conftest.pipeline_bags`` (MCAP written by
``bag_recorder``, chunk CRCs stored by ``BagWriter``), damaged on copies.
"""

from __future__ import annotations

import json
import math
import random
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_typestore

from quad_control.bag import BagWriter, open_bag
from quad_control.cli import main

pytestmark = pytest.mark.integration
STORE = get_typestore(Stores.ROS2_JAZZY)


def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _analyze(bag: Path, out: Path, capsys: pytest.CaptureFixture) -> tuple[int, str, str]:
    rc = main(["analyze", str(bag), "--out", str(out)])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return rc, cap.out, cap.err


def _variant(out: Path) -> dict:
    m = json.loads((out / "metrics.json").read_text())
    (v,) = m["variants"].values()
    return v


def _rewrite(src: Path, dst: Path, topic: str, change: Callable[[int, object], object | None],
             ) -> None:
    """A copy of ``src`` (raw CDR) with the messages of ``topic`` passed through ``change``
    (index, message) -> new message (or ``None``: unchanged)."""
    with open_bag(src) as b, BagWriter(dst) as w:
        for name, info in b.topics.items():
            w.add_topic(name, info.msgtype, info.offered_qos_profiles or None)
        i = 0
        for t, ty, ns, raw in b.messages():
            if t == topic:
                new = change(i, STORE.deserialize_cdr(raw, ty))
                i += 1
                if new is not None:
                    raw = bytes(STORE.serialize_cdr(new, ty))
            w.write(t, ns, raw)


def _effort(msg, effort: list[float]):
    import numpy as np

    msg.effort = np.array(effort, dtype=np.float64)
    msg.name = [f"rotor_{k}" for k in range(len(effort))]
    msg.position = np.zeros(0)
    msg.velocity = np.zeros(0)
    return msg


def _inside_a_chunk(f: Path, rng: random.Random) -> int:
    """A seeded byte position inside the records of a chunk of the middle 80 % of the file,
    neither the first nor the last chunk (chunk data is what the CRCs protect; the
    message-index records between chunks, whose position in the file depends on how the
    topics interleaved, are not)."""
    from mcap.reader import make_reader

    with f.open("rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    size = f.stat().st_size
    # never the first or the last chunk: a damaged last chunk only shortens the run (no tick
    # gap to report), and that chunk may start within the middle 80 % of a file of few chunks
    inner = sorted(chunks, key=lambda c: c.chunk_start_offset)[1:-1] or list(chunks)
    mid = [c for c in inner if size // 10 <= c.chunk_start_offset <= size * 8 // 10]
    c = rng.choice(mid or inner)
    return c.chunk_start_offset + 64 + rng.randrange(max(1, c.chunk_length - 128))


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_flipped_bytes_mid_mcap(pipeline_bags, tmp_path, capsys, seed):
    """Four flipped bytes at a seeded position in the middle of the MCAP: the damaged chunk is
    named with its offset (CRC), the rest recovered, and the report says what is missing."""
    bag = _copy(pipeline_bags[0], tmp_path / "flipped")
    f = _mcap(bag)
    data = bytearray(f.read_bytes())
    pos = _inside_a_chunk(f, random.Random(seed))
    for k in range(4):
        data[pos + k] ^= 0xFF
    f.write_bytes(bytes(data))
    out = tmp_path / "report"
    rc, _, err = _analyze(bag, out, capsys)
    assert rc in (0, 2), err
    assert main(["bag", "info", str(bag)]) == 0
    info = capsys.readouterr().out
    assert "damaged" in info and "offset" in info
    if rc == 2:  # nothing usable left on a needed topic: named, nothing written
        assert str(bag) in err and ("offset" in err or "/" in err)
        assert not out.exists()
        return
    v = _variant(out)
    rec = v["recovery"]
    assert rec["mode"] == "recovered" and rec["complete"] is False
    (fr,) = rec["files"]
    assert fr["damaged"] and fr["messages_expected"] == sum(v["messages"].values()) + sum(
        fr["not_recovered"].values())
    start = int(fr["damaged"][0].split("offset ")[1].split()[0])
    assert start <= pos  # the damaged record begins at or before the flipped bytes
    text = " | ".join(v["warnings"])
    assert f"recovered {fr['messages_recovered']} of {fr['messages_expected']} messages" in text
    assert f"offset {start}" in text and "not recovered: /" in text
    assert "gap" in text and rec["tick_gaps_s"]
    assert "[quad analyze] warning" in err and f"offset {start}" in err
    assert math.isfinite(v["x2_overshoot_pct"])


def test_flipped_bytes_in_summary_still_reads_every_message(pipeline_bags, tmp_path, capsys):
    bag = _copy(pipeline_bags[0], tmp_path / "summary")
    f = _mcap(bag)
    data = bytearray(f.read_bytes())
    data[len(data) - 300] ^= 0x01  # in the summary (chunk indexes / statistics)
    f.write_bytes(bytes(data))
    rc, _, _err = _analyze(bag, tmp_path / "r", capsys)
    assert rc == 0
    v = _variant(tmp_path / "r")
    assert any("summary section" in w and "CRC" in w for w in v["warnings"])
    with open_bag(pipeline_bags[0]) as ref:
        assert v["recovery"]["recovered_messages"] == ref.message_count
    assert v["recovery"]["tick_gaps_s"] == []


def test_flipped_bytes_via_the_real_cli_no_traceback(pipeline_bags, tmp_path):
    bag = _copy(pipeline_bags[0], tmp_path / "flipped")
    f = _mcap(bag)
    data = bytearray(f.read_bytes())
    # inside a chunk (CRC-protected): the file's middle byte may fall on a message-index
    # record between chunks, whose place depends on how the topics of the run interleaved
    data[_inside_a_chunk(f, random.Random(0))] ^= 0x5A
    f.write_bytes(bytes(data))
    quad = Path(sys.executable).with_name("quad")
    r = subprocess.run([str(quad), "analyze", str(bag), "--out", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "Traceback" not in r.stderr
    assert "is damaged" in r.stderr and "recovered" in r.stderr


def test_truncated_bag_recovery_is_in_metrics_json(pipeline_bags, tmp_path, capsys):
    """A recorder killed mid-run: no metadata.yaml, MCAP cut short."""
    bag = tmp_path / "killed"
    bag.mkdir()
    data = _mcap(pipeline_bags[0]).read_bytes()
    (bag / "killed.mcap").write_bytes(data[: len(data) * 6 // 10])
    out = tmp_path / "r"
    rc, _, err = _analyze(bag, out, capsys)
    assert rc == 0, err
    v = _variant(out)
    (fr,) = v["recovery"]["files"]
    n, off = fr["messages_recovered"], fr["stop_offset"]
    assert 0 < n < 5265 and 0 < off <= len(data) * 6 // 10
    text = " | ".join(v["warnings"])
    assert f"recovered {n} complete messages before offset {off}" in text
    assert "no metadata.yaml" in text
    assert f"recovered {n} complete messages before offset {off}" in err
    # what the figures and metrics cover is the recovered prefix
    assert v["recovery"]["control_ticks"] < 376


def test_cut_inside_the_first_chunk_exits_2_naming_the_offset(pipeline_bags, tmp_path, capsys):
    bag = tmp_path / "cut"
    bag.mkdir()
    (bag / "cut.mcap").write_bytes(_mcap(pipeline_bags[0]).read_bytes()[:2000])
    rc, _, err = _analyze(bag, tmp_path / "r", capsys)
    assert rc == 2 and "offset" in err and "cut.mcap" in err
    assert not (tmp_path / "r").exists()


def test_jointstate_wrong_length_refused_and_counted(pipeline_bags, tmp_path, capsys):
    bag = tmp_path / "short_effort"
    _rewrite(pipeline_bags[0], bag, "/motors/command",
             lambda i, m: _effort(m, [1.0, 1.0, 1.0]) if i in (10, 11, 12) else None)
    out = tmp_path / "r"
    rc, _, err = _analyze(bag, out, capsys)
    assert rc == 0, err
    line = "/motors/command: 3 messages refused: effort has 3 entries, airframe has 4"
    assert line in err
    v = _variant(out)
    assert line in v["warnings"]
    assert v["recovery"]["refused"]["/motors/command"]["count"] == 3
    assert v["recovery"]["control_ticks"] == 373
    # every command of the wrong length: nothing usable, exit 2 with the reason
    bad = tmp_path / "all_short"
    _rewrite(pipeline_bags[0], bad, "/motors/command", lambda i, m: _effort(m, [1.0] * 3))
    rc, _, err = _analyze(bad, tmp_path / "r2", capsys)
    assert rc == 2 and "/motors/command" in err and "effort has 3 entries, airframe has 4" in err
    assert not (tmp_path / "r2").exists()


def test_jointstate_nan_refused_and_counted(pipeline_bags, tmp_path, capsys):
    bag = tmp_path / "nan_effort"
    _rewrite(pipeline_bags[0], bag, "/motors/command",
             lambda i, m: _effort(m, [math.nan, 1.0, 1.0, 1.0]) if i % 50 == 7 else None)
    out = tmp_path / "r"
    rc, _, err = _analyze(bag, out, capsys)
    assert rc == 0, err
    line = "/motors/command: 8 messages refused: effort has non-finite entries"
    assert line in err and line in _variant(out)["warnings"]
    v = _variant(out)
    assert all(math.isfinite(v[k]) for k in ("x1_peak_abs_m", "x2_overshoot_pct",
                                              "saturation_fraction"))


def test_missing_position_setpoint_omits_step_metrics(pipeline_bags, tmp_path, capsys):
    bag = tmp_path / "no_sp"
    with open_bag(pipeline_bags[0]) as b, BagWriter(bag) as w:
        keep = [t for t in b.topics if t != "/control/position_setpoint"]
        for t in keep:
            w.add_topic(t, b.topics[t].msgtype, b.topics[t].offered_qos_profiles or None)
        for t, _ty, ns, raw in b.messages(keep):
            w.write(t, ns, raw)
    out = tmp_path / "r"
    rc, table, err = _analyze(bag, out, capsys)
    assert rc == 0
    assert "/control/position_setpoint" in err and "step metrics omitted" in err
    v = _variant(out)
    for k in ("axes", "x1_peak_abs_m", "x2_overshoot_pct", "x3_overshoot_pct",
              "yaw_overshoot_pct", "settling_time_s", "cross_axis_peak_m"):
        assert k not in v, k
    assert v["omitted_metrics"]["reason"] == "no usable /control/position_setpoint in the bag"
    assert v["recovery"]["missing_topics"] == ["/control/position_setpoint"]
    assert 0.0 <= v["saturation_fraction"] <= 1.0 and v["attitude_error"]["roll"]["rms_deg"] >= 0
    assert json.loads((out / "metrics.json").read_text())["step_time_s"] is None
    assert "nan" not in table.lower()


def test_intact_bag_reports_complete(pipeline_bags, tmp_path, capsys):
    rc, _, err = _analyze(pipeline_bags[0], tmp_path / "r", capsys)
    assert rc == 0 and "warning" not in err
    v = _variant(tmp_path / "r")
    assert v["warnings"] == [] and v["recovery"]["complete"] is True
    assert v["recovery"]["mode"] == "folder"


def test_written_mcap_carries_crcs(pipeline_bags):
    """BagWriter stores chunk and summary CRCs; the mcap package validates them."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader

    f = _mcap(pipeline_bags[0])
    with f.open("rb") as fh:
        chunks = [r for r in StreamReader(fh, emit_chunks=True, validate_crcs=True).records
                  if type(r).__name__ in ("Chunk", "Footer")]
    assert all(c.uncompressed_crc != 0 for c in chunks[:-1])
    assert chunks[-1].summary_crc != 0
    with f.open("rb") as fh:
        assert sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages()) == 5265


# -- item 15: what two lockstep runs reproduce --------------------------------------------


def test_two_lockstep_runs_have_identical_message_streams(pipeline_bags, tmp_path, capsys):
    a, b = pipeline_bags
    assert main(["bag", "diff", str(a), str(b)]) == 0
    assert "identical message streams" in capsys.readouterr().out
    assert main(["bag", "digest", str(a), "--json"]) == 0
    da = json.loads(capsys.readouterr().out)
    assert main(["bag", "digest", str(b), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == da and len(da) == 14
    # one changed message: exit 1, the topic, the index and the byte named
    changed = tmp_path / "changed"

    def bump(i, m):
        if i != 100:
            return None
        m.wrench.force.z += 1e-9
        return m

    _rewrite(a, changed, "/control/wrench_demand", bump)
    assert main(["bag", "diff", str(a), str(changed)]) == 1
    out = capsys.readouterr().out
    assert "topic /control/wrench_demand: message #100" in out and "serialized bytes" in out
    assert out.count("topic ") == 1
    # a missing topic and a bag that cannot be read
    assert main(["bag", "diff", str(a), str(tmp_path / "nope")]) == 2
    assert "nope" in capsys.readouterr().err
