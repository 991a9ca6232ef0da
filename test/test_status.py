"""``/quad/status`` (quad_control/nodes/status.py): parsing, the board the runner waits on, the
counting publishers of QuadNode (in one process), and the runner's progress lines."""

from __future__ import annotations

import io
import time
import timeit

import pytest
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from quad_control.nodes.status import (
    STATUS_QOS,
    STATUS_TOPIC,
    CountingPublisher,
    StatusBoard,
    parse_status,
)


def _msg(name: str, **values) -> DiagnosticStatus:
    return DiagnosticStatus(name=name, message=str(values.get("state", "")),
                            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


def _counts(name: str, state: str = "running", **counts) -> DiagnosticStatus:
    """counts: published__clock=3 -> published:/clock; recorded__imu=2 -> recorded:/imu."""
    vals = {"state": state}
    for k, v in counts.items():
        kind, topic = k.split("__", 1)
        vals[f"{kind}:/{topic.replace('__', '/')}"] = v
    return _msg(name, **vals)


def test_parse_status_splits_counts_and_values() -> None:
    r = parse_status(_msg("dynamics_sim", state="done", **{
        "published:/clock": 376, "published:/sim/odom": "376", "sim_time_s": repr(1.5),
        "real_time_factor": "0.94", "waiting_for": "/motors/command for t = 0.004 s"}))
    assert r.name == "dynamics_sim" and r.state == "done"
    assert r.published == {"/clock": 376, "/sim/odom": 376}
    assert r.recorded == {}
    assert r.sim_time_s == 1.5 and r.real_time_factor == pytest.approx(0.94)
    assert r.waiting_for == "/motors/command for t = 0.004 s"
    rec = parse_status(_msg("bag_recorder", state="running", **{"recorded:/imu/data": 7}))
    assert rec.recorded == {"/imu/data": 7} and rec.published == {}
    assert rec.sim_time_s is None and rec.real_time_factor is None and rec.waiting_for == ""
    with pytest.raises(ValueError):
        parse_status(_msg("x", **{"published:/a": "many"}))


def test_board_sums_publishers_compares_recorder_and_sees_settled_nodes() -> None:
    b = StatusBoard()
    b.add(_counts("mixer", published__motors__command=10), now=1.0)
    assert not b.settled("mixer")  # one report only
    b.add(_counts("mixer", published__motors__command=12), now=1.5)
    assert not b.settled("mixer")
    b.add(_counts("mixer", published__motors__command=12), now=2.0)
    assert b.settled("mixer") and b.n["mixer"] == 3 and b.arrived["mixer"] == 2.0
    b.add(_counts("player", published__motors__command=3))  # a second publisher of the topic
    assert b.published("/motors/command") == 15
    assert b.publishers_of("/motors/command") == ["mixer", "player"]
    assert b.topics() == ["/motors/command"]
    assert b.recorded("/motors/command") == 0  # no recorder report yet
    assert b.unrecorded(["/motors/command"]) == {"/motors/command": (15, 0)}
    b.add(_counts("bag_recorder", recorded__motors__command=15))
    assert b.unrecorded(["/motors/command"]) == {}
    assert b.unrecorded(["/clock"]) == {}  # published by nobody, recorded 0: nothing missing


class _FakeSub:
    """A RosGraph subscription whose messages are given (wait_for as Subscription's)."""

    def __init__(self, messages: list) -> None:
        self.messages = messages

    def wait_for(self, n: int = 1, timeout: float = 10.0, until=None) -> list:
        if not until(self.messages):
            time.sleep(min(timeout, 0.01))
            raise TimeoutError
        return self.messages


class _FakeProc:
    returncode = None

    def alive(self) -> bool:
        return True

    def log_tail(self, n: int = 20) -> str:
        return "(log)"


def _watch(messages: list, chain=("cascade_controller",)):
    from quad_control.ros.pipeline import RunWatch

    procs = {n: _FakeProc() for n in (*chain, "bag_recorder")}
    return RunWatch(_FakeSub(messages), procs, chain=chain, deadline=time.monotonic() + 60,
                  stall_s=20.0, startup_s=60.0)


def test_drain_waits_for_recorder_and_names_the_topic_that_stopped() -> None:
    from quad_control.ros.pipeline import PipelineError

    casc = _counts("cascade_controller", published__control__rate_setpoint=301)
    msgs = [casc, _counts("bag_recorder", recorded__control__rate_setpoint=173)]
    w = _watch(msgs)
    w.poll()
    msgs += [casc, casc]  # two more reports after done, unchanged: the cascade is settled
    t0 = time.monotonic()
    with pytest.raises(PipelineError) as err:
        w.wait_drained(["/control/rate_setpoint"], {}, timeout_s=0.3)
    assert time.monotonic() - t0 < 5.0
    msg = str(err.value)
    assert msg.startswith("node bag_recorder did not record every published message")
    assert "/control/rate_setpoint: published 301, recorded 173 after 0.3 s" in msg
    assert "cascade_controller" in msg and "last lines of its log" in msg
    # the recorder catches up (and the cascade reports twice more): the drain returns
    msgs += [_counts("bag_recorder", recorded__control__rate_setpoint=301), casc, casc]
    w.wait_drained(["/control/rate_setpoint"], {}, timeout_s=5.0)


def test_drain_waits_for_two_equal_reports_after_done() -> None:
    from quad_control.ros.pipeline import PipelineError

    msgs = [_counts("cascade_controller", published__estimate__odom=5)]
    w = _watch(msgs)
    w.poll()
    msgs.append(_counts("cascade_controller", published__estimate__odom=6))  # still publishing
    with pytest.raises(PipelineError, match="cascade_controller did not finish publishing"):
        w.wait_drained([], {}, timeout_s=0.2)
    msgs += [_counts("cascade_controller", published__estimate__odom=6)] * 2
    w.wait_drained([], {}, timeout_s=5.0)


def test_qos_of_status_and_clock() -> None:
    """/quad/status: reliable, transient local, keep-last 10. /clock: reliable, volatile,
    keep-last 1000 (a slow recorder loses nothing; a best-effort subscriber still matches)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    from quad_control.nodes.common import CLOCK_QOS

    assert STATUS_QOS.reliability == ReliabilityPolicy.RELIABLE
    assert STATUS_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert STATUS_QOS.history == HistoryPolicy.KEEP_LAST and STATUS_QOS.depth == 10
    assert CLOCK_QOS.reliability == ReliabilityPolicy.RELIABLE
    assert CLOCK_QOS.durability == DurabilityPolicy.VOLATILE
    assert CLOCK_QOS.history == HistoryPolicy.KEEP_LAST and CLOCK_QOS.depth == 1000


def test_progress_lines_without_a_terminal(monkeypatch) -> None:
    from quad_control.ros import pipeline

    err = io.StringIO()  # not a TTY
    monkeypatch.setattr(pipeline.sys, "stderr", err)
    p = pipeline.Progress(2.0, enabled=True)
    assert not p.tty
    for t in (0.0, 0.1, 0.25, 0.41, 0.45, 1.0, 1.99, 2.0):
        p.show(t)
    lines = err.getvalue()
    assert "\r" not in lines
    assert lines.splitlines() == [f"[quad experiment]   t = {t:6.2f} / 2.00 s"
                                  for t in (0.25, 0.41, 1.0, 1.99)]  # one per tenth reached
    assert pipeline.Progress.cr() == ""


@pytest.fixture()
def ros():
    import rclpy

    from quad_control.ros.graph import free_domain_id

    rclpy.init(domain_id=free_domain_id(),
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    yield rclpy
    rclpy.try_shutdown()


def test_quadnode_publishers_count_and_status_reports_them(ros) -> None:
    from std_msgs.msg import Int32

    from quad_control.nodes.common import CONTROL_QOS, QuadNode
    from quad_control.nodes.executor import LeanExecutor

    class Probe(QuadNode):
        NODE_NAME = "mixer"  # its config/mixer.yaml gives the parameters

    node = Probe()
    pub = node.create_publisher(Int32, "/probe", CONTROL_QOS)
    assert isinstance(pub, CountingPublisher) and pub.count == 0
    peer = ros.create_node("status_peer")
    got: list = []
    peer.create_subscription(DiagnosticStatus, STATUS_TOPIC, got.append, STATUS_QOS)
    ex = LeanExecutor()
    ex.add_node(node)
    ex.add_node(peer)
    for i in range(5):
        pub.publish(Int32(data=i))
    assert pub.count == 5
    deadline = time.monotonic() + 10.0
    while not any(parse_status(m).published.get("/probe") == 5 for m in got):
        assert time.monotonic() < deadline, [parse_status(m) for m in got]
        ex.spin_once(timeout_sec=0.05)
    reports = [parse_status(m) for m in got]
    assert reports[0].state == "starting"  # sent from the constructor (transient local)
    assert reports[-1].state == "running" and reports[-1].name == "mixer"
    assert STATUS_TOPIC not in reports[-1].published  # the status publisher is not counted
    node.status.update(state="done")  # a state change is sent at once
    n = len(got)
    deadline = time.monotonic() + 5.0
    while len(got) == n:
        assert time.monotonic() < deadline
        ex.spin_once(timeout_sec=0.05)
    assert parse_status(got[-1]).state == "done"
    ex.shutdown()
    node.destroy_node()
    peer.destroy_node()


def test_counting_publisher_costs_well_under_a_microsecond(ros, monkeypatch) -> None:
    """The count alone (the rmw publish replaced by a no-op): measured about 20-60 ns."""
    from rclpy.publisher import Publisher
    from std_msgs.msg import Int32

    node = ros.create_node("cost_probe")
    plain = node.create_publisher(Int32, "/plain", 10)
    counted = node.create_publisher(Int32, "/counted", 10, publisher_class=CountingPublisher)
    monkeypatch.setattr(Publisher, "publish", lambda self, msg: None)
    m = Int32()
    n = 100_000
    t_plain = min(timeit.repeat(lambda: plain.publish(m), number=n, repeat=5)) / n
    t_count = min(timeit.repeat(lambda: counted.publish(m), number=n, repeat=5)) / n
    assert counted.count == 5 * n
    assert t_count - t_plain < 1e-6, (t_plain, t_count)
    node.destroy_node()
