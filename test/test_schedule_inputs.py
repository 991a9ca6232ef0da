"""Schedule inputs (/setpoint/pose, /sim/disturbance): refused messages (frame, non-finite,
implausible, stamp), a flood of 10 000 setpoints (none lost, or the loss counted and logged),
and pruning of past entries. Unit tests of the schedules, then node-level tests (one node alone
on an isolated domain, synchronised on /quad/status counts and log lines)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from quad_control.loop import stages
from quad_control.loop.stages import (
    ImuSample,
    MocapSample,
    SetpointSchedule,
    WrenchSchedule,
    canonical_time,
)
from quad_control.nodes import convert
from quad_control.nodes.common import SCHEDULE_QOS
from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC
from quad_sim.rotation import quat_from_yaw
from quad_sim.validation import InputError

Q0 = [0.0, 0.0, 0.0, 1.0]


# ----------------------------------------------------------------------------- unit: schedules
def _reference_at(entries: list[tuple[float, object]], t: float):
    """The schedule's rule without pruning: the last entry (in arrival order for equal stamps)
    with stamp <= t + 1e-12."""
    best = None
    for _, (stamp, e) in sorted(enumerate(entries), key=lambda ie: (ie[1][0], ie[0])):
        if stamp <= t + 1e-12:
            best = e
    return best


def test_setpoint_schedule_answers_as_before_and_prunes_the_past():
    """In-order stamps, queries in tick order: every answer equals the unpruned rule, and the
    schedule keeps only the entry in force plus those to come."""
    rng = np.random.default_rng(0)
    stamps = np.sort(rng.uniform(0.0, 10.0, 400))
    stamps[50] = stamps[49]  # an equal stamp: the later one wins
    s = SetpointSchedule()
    ref = []
    for i, t in enumerate(stamps):
        t = canonical_time(float(t))
        assert s.add(t, [float(i), 0.0, 0.0], Q0)
        ref.append((t, float(i)))
    for k in range(0, 2600):  # 250 Hz ticks over 10.4 s
        t = canonical_time(k * 0.004)
        got = s.at(t)
        want = _reference_at(ref, t)
        assert (got is None and want is None) or got[0][0] == want, (t, got, want)
        future = sum(1 for st, _ in ref if st > t + 1e-12)
        assert len(s.times) == future + (want is not None)
    assert len(s.times) == 1 and s.pruned == len(stamps) - 1
    assert s.at(20.0)[0][0] == 399.0


def test_schedule_late_arrival_rules():
    s = SetpointSchedule()
    s.add(0.0, [0.0, 0.0, 0.0], Q0)
    s.add(1.0, [1.0, 0.0, 0.0], Q0)
    assert s.at(2.0)[0][0] == 1.0 and s.times == [1.0]
    # stamped in the past but newer than the entry in force: takes effect at once
    assert s.add(1.5, [2.0, 0.0, 0.0], Q0)
    assert s.at(2.0)[0][0] == 2.0
    # older than the entry in force: superseded on arrival, not stored
    assert not s.add(1.2, [9.0, 0.0, 0.0], Q0)
    assert s.times == [1.5] and s.at(2.004)[0][0] == 2.0
    # same stamp as the entry in force: the one added last wins
    assert s.add(1.5, [3.0, 0.0, 0.0], Q0)
    assert s.at(2.008)[0][0] == 3.0
    # a future entry is kept until its time
    assert s.add(5.0, [4.0, 0.0, 0.0], Q0)
    assert s.at(4.0)[0][0] == 3.0 and s.at(5.0)[0][0] == 4.0 and s.times == [5.0]
    # a query older than the newest (not done by the loops): the oldest kept entry
    assert s.at(0.5)[0][0] == 4.0


def test_schedule_refusals_leave_it_unchanged():
    s = SetpointSchedule()
    s.add(0.0, [1.0, 2.0, 3.0], Q0)
    bad = [((0.1, [math.nan, 0, 0], Q0), "setpoint.position[0]: nan"),
           ((0.1, [0, 1e30, 0], Q0), "setpoint.position[1]: 1e+30 is outside the allowed range "
                                      "[-1000.0, 1000.0]"),
           ((0.1, [0, 0, 0], [0, 0, 0, 0.99]), "quaternion norm 0.99, allowed 1 +- 0.001"),
           ((0.1, [0, 0, 0], [0, 0, math.inf, 1]), "setpoint.orientation[2]: inf"),
           ((-5.0, [0, 0, 0], Q0), "setpoint.stamp: -5.0"),
           ((math.nan, [0, 0, 0], Q0), "setpoint.stamp: nan")]
    for args, text in bad:
        with pytest.raises(InputError) as err:
            s.add(*args)
        assert text in str(err.value), (text, str(err.value))
    assert s.times == [0.0] and s.at(1.0)[0].tolist() == [1.0, 2.0, 3.0]
    w = WrenchSchedule()
    for args, text in [((0.0, [1e30, 0, 0], [0, 0, 0]), "disturbance.force[0]: 1e+30"),
                       ((0.0, [0, 0, 0], [0, 0, 2e3]), "disturbance.torque[2]: 2000.0"),
                       ((0.0, [0, math.nan, 0], [0, 0, 0]), "disturbance.force[1]: nan"),
                       ((-1.0, [0, 0, 0], [0, 0, 0]), "disturbance.stamp: -1.0")]:
        with pytest.raises(InputError) as err:
            w.add(*args)
        assert text in str(err.value), (text, str(err.value))
    assert w.times == [] and w.at(1.0)[0].tolist() == [0.0, 0.0, 0.0]


def test_wrench_schedule_prunes_and_caps(monkeypatch):
    w = WrenchSchedule.from_flat([0.0, 1, 0, 0, 0, 0, 0, 1.0, 2, 0, 0, 0, 0, 0, 2.0, 0, 0, 0, 0,
                                  0, 0])
    assert w.at(1.5)[0].tolist() == [2.0, 0.0, 0.0] and w.times == [1.0, 2.0]
    assert w.at(2.0)[0].tolist() == [0.0, 0.0, 0.0] and w.times == [2.0] and w.pruned == 2
    monkeypatch.setattr(stages, "SCHEDULE_MAX_ENTRIES", 3)
    w.add(3.0, [0, 0, 0], [0, 0, 0])
    w.add(4.0, [0, 0, 0], [0, 0, 0])
    with pytest.raises(InputError, match=r"3 entries held .* at most 3"):
        w.add(5.0, [0, 0, 0], [0, 0, 0])
    w.at(4.0)  # the past goes: room again
    assert w.add(5.0, [0, 0, 0], [0, 0, 0])


def test_schedule_qos_is_reliable_keep_all_transient_local():
    assert SCHEDULE_QOS.history == HistoryPolicy.KEEP_ALL
    assert SCHEDULE_QOS.reliability == ReliabilityPolicy.RELIABLE
    assert SCHEDULE_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL


# ----------------------------------------------------------------------------- node level
def _value(status_msgs, node: str, key: str) -> int:
    """The newest value of ``key`` in ``node``'s /quad/status reports (0 before any)."""
    for m in reversed(status_msgs):
        if m.name == node:
            return int({kv.key: kv.value for kv in m.values}.get(key, 0))
    return 0


def _refuse(g, proc, status, node: str, topic: str, msg, needles: list[str]) -> None:
    """Publish ``msg`` until the node's log names every one of ``needles`` (the refusal log is
    throttled per topic: a repeat may only be counted); each round waits for the node's
    ``refused:<topic>`` count to grow (on /quad/status), no sleep."""
    key = f"refused:{topic}"
    deadline = time.monotonic() + 30.0
    while not all(s in proc.log_text() for s in needles):
        assert time.monotonic() < deadline, (needles, proc.log_tail(10))
        n0 = _value(status.messages, node, key)
        g.publish(topic, msg, SCHEDULE_QOS)
        status.wait_for(until=lambda ms, n0=n0: _value(ms, node, key) > n0, timeout=20)


def _setpoint(t_sec: int, position, quaternion=Q0, frame: str = "world", nanosec: int = 0):
    m = convert.pose_msg(0.0, position, quaternion, frame)
    m.header.stamp.sec, m.header.stamp.nanosec = t_sec, nanosec
    return m



@pytest.mark.integration
def test_cascade_refuses_bad_setpoints_and_keeps_the_current_one():
    from quad_control.ros import RosGraph

    with RosGraph() as g:
        proc = g.start("cascade_controller")
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        sp_out = g.subscribe("/control/position_setpoint", PoseStamped)
        g.wait_for_subscriber("/setpoint/pose")
        good = _setpoint(0, [1.0, 2.0, 3.0], quat_from_yaw(0.5))
        g.publish("/setpoint/pose", good, SCHEDULE_QOS)
        status.wait_for(until=lambda ms: _value(ms, "cascade_controller",
                                                 "received:/setpoint/pose") >= 1, timeout=20)
        topic = "/setpoint/pose"
        cases = [
            (_setpoint(0, [5.0, 5.0, 5.0], frame="base_link"),
             ["setpoint.header.frame_id: 'base_link', expected 'world'"]),
            (_setpoint(0, [5.0, 5.0, 5.0], frame=""),
             ["setpoint.header.frame_id: '', expected 'world'"]),
            (_setpoint(0, [math.nan, 5.0, 5.0]), ["setpoint.position[0]: nan is not finite"]),
            (_setpoint(0, [5.0, 1e30, 5.0]),
             ["setpoint.position[1]: 1e+30 is outside the allowed range [-1000.0, 1000.0]"]),
            (_setpoint(0, [5.0, 5.0, 5.0], [0.0, 0.0, 0.0, 0.9]),
             ["setpoint.orientation: quaternion norm 0.9, allowed 1 +- 0.001"]),
            (_setpoint(-5, [5.0, 5.0, 5.0]), ["setpoint.stamp: -5.0, allowed a finite time"]),
            (_setpoint(0, [5.0, 5.0, 5.0], nanosec=2_000_000_000),
             ["setpoint.header.stamp.nanosec: 2000000000, allowed < 1e9"]),
        ]
        for msg, needles in cases:
            _refuse(g, proc, status, "cascade_controller", topic, msg,
                    [f"{topic} refused: {needles[0]}", "keeping the current setpoint"])
        # one control tick (IMU + mo-cap at hover): the setpoint in force is the good one
        g.publish("/imu/data", convert.imu_msg(ImuSample(0.004, np.zeros(3),
                                                         np.array([0.0, 0.0, 9.81]))))
        g.publish("/mocap/pose", convert.mocap_msg(MocapSample(0.004, np.zeros(3),
                                                               np.array(Q0))))
        out = sp_out.wait_for(1, timeout=20)[0]
        p = out.pose.position
        assert [p.x, p.y, p.z] == [1.0, 2.0, 3.0]
        np.testing.assert_allclose(convert.pose_parts(out)[2], quat_from_yaw(0.5), atol=1e-12)
        log = proc.log_text()
        assert log.count("setpoint from t=") == 1, log  # only the good one was taken
        codes = g.close()
    assert codes == {"cascade_controller": 0}


@pytest.mark.integration
def test_attitude_altitude_position_loop_takes_setpoints_and_refuses_attitude():
    """``position_loop: true``: /setpoint/pose is checked as the cascade checks it, and
    /setpoint/attitude is refused naming the position loop; the tracked reference follows
    the setpoint (altitude reference = its z)."""
    from quad_control.ros import RosGraph
    from quad_control.topics import ATTALT_REFERENCE as REFERENCE_TOPIC

    node = "attitude_altitude_controller"
    with RosGraph() as g:
        proc = g.start(node, params={"position_loop": True, "airframe": "xpro"})
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        ref = g.subscribe(REFERENCE_TOPIC, PoseStamped)
        g.wait_for_subscriber("/setpoint/pose")
        g.publish("/setpoint/pose", _setpoint(0, [0.2, 0.1, 1.5]), SCHEDULE_QOS)
        status.wait_for(until=lambda ms: _value(ms, node, "received:/setpoint/pose") >= 1,
                        timeout=20)
        _refuse(g, proc, status, node, "/setpoint/pose",
                _setpoint(0, [5.0, 5.0, 5.0], frame="base_link"),
                ["/setpoint/pose refused: setpoint.header.frame_id: 'base_link', expected "
                 "'world'"])
        _refuse(g, proc, status, node, "/setpoint/attitude", _setpoint(0, [0.0, 0.0, 3.0]),
                ["/setpoint/attitude refused: position_loop is on"])
        g.publish("/imu/data", convert.imu_msg(ImuSample(0.004, np.zeros(3),
                                                         np.array([0.0, 0.0, 9.81]))))
        g.publish("/mocap/pose", convert.mocap_msg(MocapSample(0.004, np.array([0.0, 0.0, 1.0]),
                                                               np.array(Q0))))
        out = ref.wait_for(1, timeout=20)[0]
        assert out.pose.position.z == 1.5  # the good setpoint's z, not 5 or 3
        assert proc.log_text().count("setpoint from t=") == 1
        codes = g.close()
    assert codes == {node: 0}


@pytest.mark.integration
def test_attitude_altitude_position_loop_refuses_references_at_start(tmp_path):
    from quad_control.ros import RosGraph

    with RosGraph(log_dir=tmp_path) as g:
        p = g.start("attitude_altitude_controller",
                    params={"position_loop": True, "references": [0.0, 5.0, 0.0, 0.0, 1.0]})
        p.popen.wait(30)
        log = p.log_text()
    assert p.returncode == 2, log
    assert "references: not empty with position_loop on" in log and "Traceback" not in log


@pytest.mark.integration
def test_simulator_refuses_bad_disturbances():
    from quad_control.ros import RosGraph

    def wrench(sec: int, force, torque, frame: str = "world") -> WrenchStamped:
        m = convert.wrench_msg(0.0, np.array([*force, *torque], float))
        m.header.stamp.sec, m.header.frame_id = sec, frame
        return m

    with RosGraph() as g:
        proc = g.start("dynamics_sim")
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        g.wait_for_subscriber("/sim/disturbance")
        topic = "/sim/disturbance"
        cases = [
            (wrench(1, [1, 0, 0], [0, 0, 0], "base_link"),
             "disturbance.header.frame_id: 'base_link', expected 'world'"),
            (wrench(1, [1, 0, 0], [0, 0, 0], ""), "disturbance.header.frame_id: '', expected"),
            (wrench(1, [0, math.nan, 0], [0, 0, 0]), "disturbance.force[1]: nan is not finite"),
            (wrench(1, [1e30, 0, 0], [0, 0, 0]),
             "disturbance.force[0]: 1e+30 is outside the allowed range [-10000.0, 10000.0]"),
            (wrench(1, [0, 0, 0], [0, 0, 5e3]),
             "disturbance.torque[2]: 5000.0 is outside the allowed range [-1000.0, 1000.0]"),
            (wrench(-3, [1, 0, 0], [0, 0, 0]), "disturbance.stamp: -3.0"),
        ]
        for msg, needle in cases:
            _refuse(g, proc, status, "dynamics_sim", topic, msg,
                    [f"{topic} refused: {needle}", "keeping the current disturbance"])
        g.publish(topic, wrench(1, [2.0, 0.0, 0.0], [0.0, 0.0, 0.1]), SCHEDULE_QOS)
        status.wait_for(until=lambda ms: _value(ms, "dynamics_sim", f"received:{topic}")
                        >= _value(ms, "dynamics_sim", f"refused:{topic}") + 1, timeout=20)
        assert "disturbance from t=1.000 s: force [2.0, 0.0, 0.0] N" in proc.log_text()
        assert proc.log_text().count("disturbance from t=") == 1
        codes = g.close()
    assert codes == {"dynamics_sim": 0}


N_FLOOD = 10_000


def _flood(pub_qos) -> tuple[int, int, float, str]:
    """10 000 setpoints published as fast as rclpy goes to a cascade_controller alone; returns
    (received, lost, seconds to publish, log) once received + lost reaches 10 000 on the node's
    /quad/status."""
    from quad_control.ros import RosGraph

    with RosGraph() as g:
        proc = g.start("cascade_controller")
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        pub = g.publisher("/setpoint/pose", PoseStamped, pub_qos)
        g._wait(lambda: pub.get_subscription_count() >= 1, 20, "the cascade's subscription")
        msgs = [convert.pose_msg(1.0 + i * 1e-3, [0.0, 0.0, float(i % 5)], Q0)
                for i in range(N_FLOOD)]
        t0 = time.monotonic()
        for m in msgs:
            pub.publish(m)
        took = time.monotonic() - t0

        def total(ms) -> int:
            return (_value(ms, "cascade_controller", "received:/setpoint/pose")
                    + _value(ms, "cascade_controller", "lost:/setpoint/pose"))

        try:
            ms = status.wait_for(until=lambda ms: total(ms) >= N_FLOOD, timeout=120)
        except TimeoutError:
            ms = status.messages
            raise AssertionError(
                f"received {_value(ms, 'cascade_controller', 'received:/setpoint/pose')} + lost "
                f"{_value(ms, 'cascade_controller', 'lost:/setpoint/pose')} of {N_FLOOD} after "
                f"120 s (published in {took:.2f} s)") from None
        received = _value(ms, "cascade_controller", "received:/setpoint/pose")
        lost = _value(ms, "cascade_controller", "lost:/setpoint/pose")
        if lost:  # the ERROR line with the final total comes within a second
            deadline = time.monotonic() + 10
            while f"({lost} in all" not in proc.log_text() and time.monotonic() < deadline:
                status.wait_for(len(status.messages) + 1, timeout=5)
        log = proc.log_text()
        codes = g.close()
    assert codes == {"cascade_controller": 0}
    return received, lost, took, log


@pytest.mark.integration
def test_flood_of_10000_setpoints_arrives_whole_with_schedule_qos():
    """The publisher with SCHEDULE_QOS (reliable, keep-all): every setpoint reaches the
    cascade (before: 1 305-1 562 of 10 000, silently, with keep-last 1000)."""
    received, lost, took, log = _flood(SCHEDULE_QOS)
    assert (received, lost) == (N_FLOOD, 0), (received, lost, took)
    # taken, and logged throttled (one line per second, saying how many more)
    assert 1 <= log.count("setpoint from t=") < N_FLOOD / 10, log.count("setpoint from t=")
    assert "more since the last line" in log
    assert "lost before delivery" not in log


@pytest.mark.integration
def test_flood_from_a_keep_last_publisher_reports_what_was_lost():
    """A publisher whose own history is keep-last 1000 overwrites what the cascade has not
    acknowledged yet: the cascade still sees every one either delivered or counted as lost
    (message_lost), logs the number and reports it on /quad/status."""
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                     depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    received, lost, took, log = _flood(qos)
    assert received + lost == N_FLOOD, (received, lost, took)
    assert 1 <= log.count("setpoint from t=") < N_FLOOD / 10  # throttled
    if lost:  # measured: about 6 200 received, 3 800 lost
        assert "messages lost before delivery" in log and f"({lost} in all" in log, log[-2000:]
