"""The pipeline's speed features, with real node processes: the fused setpoint on the critical
path (and the split pair it replaces, still bit for bit), the simulator's realtime-quality
report, the recorder's polled subscriptions (every message recorded)."""

from __future__ import annotations

import signal

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped

from quad_control.analysis.bag import load_topics
from quad_control.bag import open_bag
from quad_control.config import CONFIG_DIR
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.scenario import scenario_from_dict
from quad_control.nodes import convert
from quad_control.nodes.common import CONTROL_QOS
from quad_control.nodes.realtime import parse_line
from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC, StatusBoard
from quad_control.ros import RosGraph
from quad_control.ros.pipeline import BAG_TOPICS, check_counts, run_pipeline

pytestmark = pytest.mark.integration

STEP = yaml.safe_load((CONFIG_DIR / "experiments" / "paper000_step.yaml").read_text())


def short_step(duration: float) -> dict:
    """The paper-000 step scenario cut to ``duration`` s, the step at 0.5 s."""
    d = dict(STEP)
    d["duration_s"] = duration
    d["setpoints"] = [{"t_s": 0.0}, {"t_s": 0.5, "position_m": [0.0, 4.0, 2.0], "yaw_deg": 30.0}]
    return d


def _bag_counts(bag) -> dict[str, int]:
    with open_bag(bag) as b:
        return {t: i.count for t, i in b.topics.items()}


def _messages(bag, topic: str) -> list:
    with open_bag(bag) as b:
        return [b.deserialize(raw, typ) for _, typ, _, raw in b.messages(topic)]


def _by_stamp(msgs) -> list:
    return sorted(msgs, key=lambda m: convert.seconds(m.header.stamp))


@pytest.mark.parametrize("setpoint_input", ["fused", "split"])
def test_fused_and_split_setpoints_reproduce_the_inprocess_loop(tmp_path, setpoint_input):
    """The rate controller on /control/vehicle_rates_setpoint (default) or on the pair
    /control/thrust_setpoint + /control/rate_setpoint: both bit for bit equal to the
    in-process loop at the 500 / 250 Hz rates, the bag complete, and the fused message holding
    the pair's values (read in this process: the recorder does not record it)."""
    d = short_step(1.0)
    d["params"] = {"sensor_emulator": {"imu.rate_hz": 500.0},
                   "rate_controller": {"rate_hz": 500.0, "setpoint_input": setpoint_input}}
    sc = scenario_from_dict(d, source=f"short_step_{setpoint_input}")
    record = {convert.RATES_SETPOINT: ("geometry_msgs.msg", "TwistStamped")}
    run = run_pipeline(sc, progress=False, bag=tmp_path / "bag", record=record)
    ref = run_inprocess(sc)
    assert set(run.exit_codes.values()) == {0}, run.exit_codes
    counts = _bag_counts(run.bag)
    check_counts(counts, {t: run.published.get(t, 0) for t in BAG_TOPICS})  # nothing lost
    assert convert.RATES_SETPOINT not in counts
    topics, _, _ = load_topics(run.bag)
    motors = _by_stamp(topics["/motors/command"])
    assert len(motors) == len(ref.t) == round(sc.duration * 500) + 1
    np.testing.assert_array_equal(np.array([m.effort for m in motors]), ref.thrust_cmd)
    fused = _by_stamp(run.topics[convert.RATES_SETPOINT])
    thrust = _by_stamp(_messages(run.bag, "/control/thrust_setpoint"))
    rate = _by_stamp(_messages(run.bag, "/control/rate_setpoint"))
    assert len(fused) == len(thrust) == len(rate) == round(sc.duration * 250) + 1
    assert run.published[convert.RATES_SETPOINT] == len(fused)
    for f, t, r in zip(fused, thrust, rate, strict=True):
        st = convert.seconds(f.header.stamp)
        assert st == convert.seconds(t.header.stamp) == convert.seconds(r.header.stamp)
        assert f.twist.linear.z == t.wrench.force.z
        a, b = f.twist.angular, r.twist.angular
        assert (a.x, a.y, a.z) == (b.x, b.y, b.z)
    # lockstep: every tick fresh, the latency of each command reported (the report comes when
    # the duration is reached, before the command of the last sample)
    q = parse_line(run.node_logs["dynamics_sim"])
    assert q is not None and q["ticks"] == len(motors) - 1 == q["fresh"] == q["commands"]
    assert q["unmatched"] == 0 and 0 < q["latency_ms"]["median"] <= q["latency_ms"]["max"]
    assert float(run.status["dynamics_sim"].values["fresh_share"]) == 1.0


def test_polled_recorder_records_every_message_in_order(tmp_path):
    """take_period_s > 0: no executor wake-up per message, one take of everything queued per
    period; the bag still holds every message, in order (synchronised on the recorder's own
    ``recorded:`` count, then stopped)."""
    n = 400
    bag = tmp_path / "bag"
    with RosGraph(log_dir=tmp_path / "logs") as g:
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        rec = g.start("bag_recorder", params={"output": str(bag), "topics": ["/poll/pose"],
                                               "take_period_s": 0.05})
        pub = g.publisher("/poll/pose", PoseStamped, CONTROL_QOS)
        g.wait_for_subscriber("/poll/pose", timeout=60)
        for i in range(n):
            pub.publish(convert.pose_msg(0.001 * i, [float(i), 0.0, 0.0], [0, 0, 0, 1]))
        board = StatusBoard()
        seen = [0]

        def recorded_all(msgs) -> bool:
            for m in msgs[seen[0]:]:
                board.add(m)
            seen[0] = len(msgs)
            r = board.latest.get("bag_recorder")
            return r is not None and r.recorded.get("/poll/pose") == n

        status.wait_for(until=recorded_all, timeout=60)
        assert rec.stop(signal.SIGINT) == 0, rec.log_text()
    with open_bag(bag) as b:
        assert {t: i.count for t, i in b.topics.items()} == {"/poll/pose": n}
        xs = [b.deserialize(raw, typ).pose.position.x for _, typ, _, raw in b.messages()]
    assert xs == [float(i) for i in range(n)]


@pytest.mark.realtime
def test_realtime_quality_is_reported_and_stored(tmp_path):
    """Realtime at factor 1, 250 Hz: the simulator logs the share of fresh ticks and the
    sensor-to-actuator latency and reports them on /quad/status; with the chain on SCHED_FIFO
    (realtime_priority -1, where the OS allows it) >= 90 % of the ticks are fresh (measured
    99.6 % with p99 2.4-2.7 ms on the loaded 2-core machine; 20-40 % without the hint).
    Machine-dependent: marker ``realtime``."""
    d = short_step(3.0)
    d["params"] = {"dynamics_sim": {"mode": "realtime", "real_time_factor": 1.0}}
    sc = scenario_from_dict(d, source="rt_quality")
    run = run_pipeline(sc, progress=False, bag=tmp_path / "bag")
    assert set(run.exit_codes.values()) == {0}, run.exit_codes
    q = parse_line(run.node_logs["dynamics_sim"])
    assert q is not None and q["ticks"] >= 0.9 * sc.duration * 250
    assert q["fresh_share"] >= 0.9, q
    values = run.status["dynamics_sim"].values
    assert float(values["latency_p99_ms"]) == pytest.approx(q["latency_ms"]["p99"], abs=1e-3)
    check_counts(_bag_counts(run.bag), {t: run.published.get(t, 0) for t in BAG_TOPICS})
