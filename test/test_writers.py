"""One writer per chain topic (:mod:`quad_control.nodes.writers`): the pure guard, the GID a
message is taken with, and real node processes with a foreign or a duplicated publisher."""

from __future__ import annotations

import pytest

from quad_control.nodes.writers import (
    PENDING_S,
    UNKNOWN_NODE,
    Endpoint,
    WriterGuard,
    expected_writers,
    gid_text,
    not_taken,
)

IMU = "/imu/data"
SENSOR = Endpoint("sensor_emulator", "/", bytes([1] * 15 + [3]))
STRAY = Endpoint("quad_test_1", "/", bytes([2] * 15 + [3]))
TWIN = Endpoint("sensor_emulator", "/", bytes([3] * 15 + [3]))


class _Graph:
    """A fake graph, log and clock for the guard."""

    def __init__(self, *endpoints: Endpoint) -> None:
        self.endpoints = list(endpoints)
        self.lines: list[str] = []
        self.t = 0.0
        self.asked = 0

    def of(self, topic: str) -> list[Endpoint]:
        self.asked += 1
        return list(self.endpoints)

    def guard(self) -> WriterGuard:
        return WriterGuard(self.of, self.lines.append, clock=lambda: self.t)


def _info(e: Endpoint, seq: int = 1) -> dict:
    return {"publication_sequence_number": seq, "publisher_gid": e.gid}


def test_expected_writers_come_from_the_table_and_schedules_stay_open():
    assert expected_writers(IMU) == ("sensor_emulator", "bag_player")
    assert expected_writers("/motors/command") == ("mixer", "bag_player")
    assert "rate_controller" in expected_writers("/control/wrench_demand")
    for open_topic in ("/setpoint/pose", "/sim/disturbance", "/quad/status", "/not/in/table"):
        assert expected_writers(open_topic) is None


def test_open_topic_callback_is_not_wrapped():
    g = _Graph()
    guard = g.guard()

    def cb(msg):
        return None

    assert guard.wrap("/setpoint/pose", cb) is cb
    assert guard.topics == {}


def test_only_the_first_expected_writer_is_taken_and_the_rest_counted():
    g = _Graph(SENSOR, STRAY)
    guard = g.guard()
    got = []
    cb = guard.wrap(IMU, got.append)  # a message-only callback
    cb("a1", _info(SENSOR, 1))
    cb("s1", _info(STRAY, 1))
    cb("a2", _info(SENSOR, 2))
    for k in range(5):
        cb(f"s{k + 2}", _info(STRAY, k + 2))
    assert got == ["a1", "a2"]
    assert guard.counts() == {"foreign:/imu/data": 6}
    assert guard.topics[IMU].by_writer == {STRAY.label: 6}
    # one log line (per second per foreign writer), naming it and why
    assert len(g.lines) == 1, g.lines
    assert "quad_test_1" in g.lines[0] and "not a publisher of /imu/data" in g.lines[0]
    g.t += 1.5
    cb("s9", _info(STRAY, 9))
    assert len(g.lines) == 2 and "(5 more since the last line)" in g.lines[1]


def test_the_writer_taken_from_is_reported_per_topic():
    """``from:<topic>`` on /quad/status: '' until the first accepted message, then its
    writer's GID, not a foreign one's (what the bag player waits for before it exits)."""
    g = _Graph(SENSOR, STRAY)
    guard = g.guard()
    cb = guard.wrap(IMU, lambda msg: None)
    assert guard.taken_from() == {"from:/imu/data": ""}
    cb("s1", _info(STRAY, 1))
    assert guard.taken_from() == {"from:/imu/data": ""}
    cb("a1", _info(SENSOR, 1))
    assert guard.taken_from() == {"from:/imu/data": gid_text(SENSOR.gid)}


def test_player_hand_over_waits_for_each_guarding_subscriber():
    """The bag player's hand-over (:func:`not_taken`): a package node subscribed to a played
    chain topic is waited for until its report names the player's writer; a report without
    ``from:<topic>`` (the recorder) is not waited for."""
    me, other = gid_text(SENSOR.gid), gid_text(TWIN.gid)
    subs = {IMU: {"cascade_controller", "rate_controller", "bag_recorder"}}
    gids = {IMU: me}
    reports = {"bag_recorder": {"recorded:/imu/data": "3"}}
    assert not_taken(subs, reports, gids) == ["cascade_controller (/imu/data)",
                                              "rate_controller (/imu/data)"]
    reports["cascade_controller"] = {"from:/imu/data": ""}          # not taken yet
    reports["rate_controller"] = {"from:/imu/data": other}          # taken from another one
    assert not_taken(subs, reports, gids) == ["cascade_controller (/imu/data)",
                                              "rate_controller (/imu/data)"]
    reports["cascade_controller"] = {"from:/imu/data": me}
    reports["rate_controller"] = {"from:/imu/data": me}
    assert not_taken(subs, reports, gids) == []


def test_a_callback_with_message_info_gets_it():
    g = _Graph(SENSOR)
    got = []
    cb = g.guard().wrap(IMU, lambda m, i: got.append((m, i["publication_sequence_number"])))
    cb("a1", _info(SENSOR, 1))
    assert got == [("a1", 1)]


def test_a_duplicated_node_is_foreign_while_the_first_is_in_the_graph():
    g = _Graph(SENSOR, TWIN)
    guard = g.guard()
    got = []
    cb = guard.wrap(IMU, got.append)
    cb("a1", _info(SENSOR))
    cb("t1", _info(TWIN))
    assert got == ["a1"] and guard.counts() == {"foreign:/imu/data": 1}
    assert "a second sensor_emulator" in g.lines[0]
    # the writer leaves the graph (a restarted node): the twin takes over
    g.endpoints = [TWIN]
    guard.poll()
    cb("t2", _info(TWIN, 2))
    assert got == ["a1", "t2"] and guard.writer_of(IMU) == TWIN
    assert "left the graph" in g.lines[-1]


def test_an_unnamed_writer_is_held_until_the_graph_names_it():
    g = _Graph(Endpoint(UNKNOWN_NODE, "/", SENSOR.gid))
    guard = g.guard()
    got = []
    cb = guard.wrap(IMU, got.append)
    cb("a1", _info(SENSOR, 1))
    cb("a2", _info(SENSOR, 2))
    assert got == [] and guard.counts() == {}
    g.endpoints = [SENSOR]  # discovery caught up
    guard.poll()
    assert got == ["a1", "a2"]
    cb("a3", _info(SENSOR, 3))
    assert got == ["a1", "a2", "a3"]


def test_a_writer_the_graph_never_names_is_refused_after_the_pending_time():
    g = _Graph()
    guard = g.guard()
    got = []
    cb = guard.wrap(IMU, got.append)
    cb("x1", _info(STRAY))
    guard.poll()
    assert got == [] and not guard.counts()
    g.t += PENDING_S / 2
    guard.poll()
    assert not guard.counts()
    g.t += PENDING_S / 2 + 0.1
    guard.poll()
    assert got == [] and guard.counts() == {"foreign:/imu/data": 1}
    assert "did not name its node" in g.lines[-1]


def test_a_pending_writer_does_not_hold_back_the_accepted_one():
    g = _Graph(SENSOR)
    guard = g.guard()
    got = []
    cb = guard.wrap(IMU, got.append)
    cb("a1", _info(SENSOR, 1))
    cb("x1", _info(STRAY, 1))  # not in the graph yet: pending
    cb("a2", _info(SENSOR, 2))
    assert got == ["a1", "a2"]
    g.endpoints.append(STRAY)
    guard.poll()
    assert got == ["a1", "a2"] and guard.counts() == {"foreign:/imu/data": 1}


def test_the_graph_is_asked_only_for_writers_not_seen_yet():
    g = _Graph(SENSOR, STRAY)
    cb = g.guard().wrap(IMU, lambda m: None)
    for k in range(100):
        cb("a", _info(SENSOR, k + 1))
        cb("s", _info(STRAY, k + 1))
    assert g.asked == 1


def test_a_writer_the_graph_does_not_know_costs_no_graph_query_per_message():
    from quad_control.nodes.writers import ASK_PERIOD_S, PENDING_MAX

    g = _Graph(SENSOR)
    guard = g.guard()
    got = []
    cb = guard.wrap(IMU, got.append)
    for k in range(PENDING_MAX + 5):  # a burst from a writer absent from the graph
        cb("x", _info(STRAY, k + 1))
        if k == 3:
            cb("a1", _info(SENSOR, 1))  # the writer still gets through
    assert g.asked == 1
    assert got == ["a1"]
    assert guard.counts() == {"foreign:/imu/data": 5}  # the oldest beyond PENDING_MAX
    g.t += ASK_PERIOD_S
    cb("a2", _info(SENSOR, 2))
    assert got == ["a1", "a2"] and g.asked == 1  # a known writer: no question


def test_poll_announces_a_foreign_publisher_once():
    g = _Graph(SENSOR)
    guard = g.guard()
    guard.wrap(IMU, lambda m: None)("a1", _info(SENSOR))
    guard.poll()
    assert g.lines == []
    g.endpoints += [STRAY, TWIN]
    guard.poll()
    guard.poll()
    assert len(g.lines) == 2, g.lines
    assert any("quad_test_1" in x for x in g.lines)
    assert any("a second sensor_emulator" in x for x in g.lines)


def test_a_message_without_a_gid_is_delivered_and_counted_unattributed():
    g = _Graph(SENSOR)
    guard = g.guard()
    got = []
    cb = guard.wrap(IMU, got.append)
    cb("a1", {"publication_sequence_number": 1})
    assert got == ["a1"] and guard.unattributed == 1


def test_newest_only_keeps_the_writers_newest_of_what_is_queued():
    """Realtime reads take everything queued: a foreign message after the writer's newest
    does not replace it (as it would in a shared depth-1 reader)."""
    g = _Graph(SENSOR, STRAY)
    guard = g.guard()
    got = []
    queued = [("s1", _info(STRAY, 1)), ("a2", _info(SENSOR, 2)), ("s2", _info(STRAY, 2))]
    cb = guard.wrap(IMU, got.append, more=lambda: queued.pop(0) if queued else None)
    cb("a1", _info(SENSOR, 1))
    assert got == ["a2"] and guard.overtaken == 1
    assert guard.counts() == {"foreign:/imu/data": 2}
    cb("s3", _info(STRAY, 3))  # only foreign ones queued: nothing delivered
    assert got == ["a2"]
    cb("a3", _info(SENSOR, 3))
    assert got == ["a2", "a3"]


# ------------------------------------------------------------------ the GID of a taken message
@pytest.mark.integration
def test_messages_are_taken_with_the_gid_the_graph_shows():
    """Two publishers on one topic: every message carries its writer's GID, equal to the
    graph's endpoint GID and to the publisher's own; sequence numbers count 1, 2, ... per
    writer (the measurement behind docs/reliability.md)."""
    import rclpy
    from std_msgs.msg import Int32

    from quad_control.nodes.common import CONTROL_QOS, TICK_QOS, make_executor
    from quad_control.nodes.executor import attribute_writers, publisher_gid
    from quad_control.ros.graph import claim_domain

    claim = claim_domain()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=claim.domain_id,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        a, b, r = (rclpy.create_node(n, context=ctx) for n in ("writer_a", "writer_b", "reader"))
        got = []
        sub = r.create_subscription(Int32, "/w/t", lambda m, i: got.append((m.data, i)),
                                    TICK_QOS)
        attribute_writers(sub)
        pa = a.create_publisher(Int32, "/w/t", CONTROL_QOS)
        pb = b.create_publisher(Int32, "/w/t", CONTROL_QOS)
        ex = make_executor(context=ctx, kind="lean")
        ex.add_node(r)
        while r.count_publishers("/w/t") < 2:
            ex.spin_once(0.05)
        for k in range(3):
            pa.publish(Int32(data=100 + k))
        for k in range(2):
            pb.publish(Int32(data=200 + k))
        while len(got) < 5:
            ex.spin_once(0.5)
        graph = {i.node_name: bytes(i.endpoint_gid) for i in r.get_publishers_info_by_topic(
            "/w/t")}
        assert graph == {"writer_a": publisher_gid(pa), "writer_b": publisher_gid(pb)}
        by_writer = {}
        for data, info in got:
            by_writer.setdefault(info["publisher_gid"], []).append(
                (data, info["publication_sequence_number"]))
        assert by_writer == {graph["writer_a"]: [(100, 1), (101, 2), (102, 3)],
                             graph["writer_b"]: [(200, 1), (201, 2)]}
    finally:
        rclpy.try_shutdown(context=ctx)
        claim.release()


# ------------------------------------------------------------------ the runner's view
class _Proc:
    def __init__(self, pid: int) -> None:
        self.popen = type("P", (), {"pid": pid})()
        self.returncode = None

    def alive(self) -> bool:
        return True

    def log_tail(self, n: int = 20) -> str:
        return "(log)"


def _report(name: str, pid: int, **values):
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    return DiagnosticStatus(name=name, message="running", hardware_id=str(pid), values=[
        KeyValue(key=k, value=str(v)) for k, v in values.items()])


def _watch(endpoints: dict[str, list[Endpoint]]):
    from quad_control.ros.pipeline import RunWatch

    w = RunWatch(None, {"mixer": _Proc(10), "dynamics_sim": _Proc(11)},
                 chain=("mixer", "dynamics_sim"), deadline=0.0, stall_s=1.0, startup_s=1.0)
    w.endpoints_of = lambda topic: endpoints.get(topic, [])
    return w


def test_runner_counts_only_its_own_processes_reports():
    w = _watch({})
    assert w.own("mixer", "10") and not w.own("mixer", "99")
    assert not w.own("bag_player", "12")  # a node the run did not start
    assert w.own("mixer", "")  # no pid sent: taken as it is
    w.exact_pids = False  # a wrapper process between: the first pid per name
    assert w.own("mixer", "77") and not w.own("mixer", "78")


def test_runner_reports_a_second_mixer_and_a_stray_publisher_once(capsys):
    from quad_control.nodes.writers import gid_text

    mixer = Endpoint("mixer", "/", bytes([1] * 16))
    twin = Endpoint("mixer", "/", bytes([2] * 16))
    stray = Endpoint("quad_test_5", "/", bytes([3] * 16))
    graph = {"/motors/command": [mixer]}
    w = _watch(graph)
    w.board.add(_report("mixer", 10, **{"writer:/motors/command": gid_text(mixer.gid)}))
    assert w.check_writers() == []
    graph["/motors/command"] = [mixer, twin, stray]
    found = w.check_writers()
    assert [(t, e.node) for t, e in found] == [("/motors/command", "mixer"),
                                               ("/motors/command", "quad_test_5")]
    err = capsys.readouterr().err
    assert "foreign publisher on /motors/command: /mixer (gid 02.02" in err
    assert "a second mixer" in err and "/quad_test_5 (gid 03.03" in err
    assert w.check_writers() == []  # once
    assert w.foreign_writers == {"/motors/command": [twin.label, stray.label]}


def test_runner_reports_an_unnamed_writer_by_gid_then_names_it(capsys):
    """Discovery can name an endpoint's node a second or more after the endpoint appears:
    once the run's mixer has reported its GID, any other writer of its topic is foreign at
    the runner's first look, and a second line names it when the graph does."""
    from quad_control.nodes.writers import gid_text

    mixer = Endpoint("mixer", "/", bytes([1] * 16))
    unnamed = Endpoint(UNKNOWN_NODE, "_NODE_NAMESPACE_UNKNOWN_", bytes([4] * 16))
    graph = {"/motors/command": [mixer, unnamed]}
    w = _watch(graph)
    assert w.check_writers() == []  # the mixer has not reported yet: nothing is known
    w.board.add(_report("mixer", 10, **{"writer:/motors/command": gid_text(mixer.gid)}))
    assert [e.gid for _, e in w.check_writers()] == [unnamed.gid]
    err = capsys.readouterr().err
    assert "a node the graph does not name yet (gid 04.04" in err
    assert "its GID is not the one mixer reports" in err
    first = w.foreign_writers_at[unnamed.label]
    twin = Endpoint("mixer", "/", unnamed.gid)
    graph["/motors/command"] = [mixer, twin]
    assert w.check_writers() == []  # reported once, now named
    assert "gid 04.04.04.04.04.04.04.04.04.04.04.04.04.04.04.04 is /mixer (gid 04.04" in \
        capsys.readouterr().err
    assert w.foreign_writers == {"/motors/command": [twin.label]}
    assert w.foreign_writers_at == {twin.label: first}


def test_runner_does_not_take_its_own_node_for_foreign_before_its_first_report():
    w = _watch({"/motors/command": [Endpoint("mixer", "/", bytes([1] * 16))]})
    assert w.check_writers() == []


def test_stall_report_names_the_node_that_refused_the_input_it_waits_for():
    w = _watch({})
    w.board.add(_report("dynamics_sim", 11, waiting_for="/motors/command for t = 0.5 s",
                        **{"published:/sim/odom": 7}))
    w.board.add(_report("mixer", 10, waiting_for="/control/wrench_demand (1 publisher)",
                        **{"published:/motors/command": 7, "refused:/control/wrench_demand": 1}))
    w.board.add(_report("rate_controller", 12, **{"published:/control/wrench_demand": 8}))
    node, why = w.culprit()
    assert node == "mixer", why
    assert why.startswith("mixer waits for /control/wrench_demand and refused 1 message(s) "
                          "of it from rate_controller"), why


def test_stall_report_follows_the_blocked_one_of_several_inputs():
    """The rate controller waits for both its inputs: the chain is followed to the cascade,
    which waits for the mo-cap it refused, not to the sensor emulator, which got its truth."""
    w = _watch({})
    w.board.add(_report("dynamics_sim", 11, waiting_for="/motors/command for t = 0.5 s"))
    w.board.add(_report("mixer", 10, waiting_for="/control/wrench_demand (1 publisher)",
                        **{"published:/motors/command": 7}))
    w.board.add(_report("rate_controller", 12, **{
        "waiting_for": "/imu/data (1 publisher), /control/vehicle_rates_setpoint (1 publisher)",
        "published:/control/wrench_demand": 7}))
    w.board.add(_report("sensor_emulator", 13, **{"published:/imu/data": 8,
                                                  "published:/mocap/pose": 8}))
    w.board.add(_report("cascade_controller", 14, **{
        "waiting_for": "/mocap/pose (1 publisher)", "refused:/mocap/pose": 1,
        "published:/control/vehicle_rates_setpoint": 7}))
    node, why = w.culprit()
    assert node == "cascade_controller", why
    assert "waits for /mocap/pose and refused 1 message(s) of it from sensor_emulator" in why


# ------------------------------------------------------------------ live: the probes, short
PROBE_S = 2.0
PROBE_N = 2000


@pytest.fixture(scope="module")
def lockstep_reference(tmp_path_factory):
    from quad_control.bench.probe import reference

    return reference("lockstep", PROBE_S, tmp_path_factory.mktemp("ref"))


@pytest.mark.integration
@pytest.mark.parametrize("topic, consumers", [
    ("/imu/data", ("rate_controller", "cascade_controller", "bag_recorder")),
    ("/motors/command", ("dynamics_sim", "bag_recorder"))])
def test_lockstep_burst_of_a_second_publisher_is_refused_and_changes_nothing(
        tmp_path, lockstep_reference, topic, consumers):
    """2000 random but plausible messages from a second publisher on a chain topic while the
    lockstep graph flies: every consumer refuses all of them as foreign, the run equals the
    in-process loop bit for bit, the bag holds exactly what the chain published, and the
    runner names the foreign publisher."""
    from quad_control.bench.probe import run_probe

    r = run_probe(f"burst:{topic}", "lockstep", tmp_path, lockstep_reference, n=PROBE_N,
                  duration=PROBE_S, at=0.3)
    assert not r.error, r.error
    assert r.equal, r.line()
    assert r.counts_ok
    assert {n: r.refused.get(n) for n in consumers} == dict.fromkeys(consumers, PROBE_N), r
    assert list(r.reported) == [topic], r.reported
    assert r.reported[topic][0].startswith("/quad_test_"), r.reported


@pytest.mark.integration
def test_a_duplicated_mixer_is_reported_by_name_within_a_second_and_changes_nothing(
        tmp_path, lockstep_reference):
    """A second mixer process started mid-run (same name and parameters; it replays the
    wrench demands' history into old commands): the simulator refuses its commands as
    foreign, the runner reports it on both its topics at its next look at the graph (every
    0.25 s; by GID if discovery has not named it yet, then by name) and does not count its
    status reports, and the run equals the in-process loop."""
    from quad_control.bench.probe import run_probe

    r = run_probe("duplicate:mixer", "lockstep", tmp_path, lockstep_reference,
                  duration=PROBE_S, at=0.3)
    assert not r.error, r.error
    assert r.equal and r.counts_ok, r.line()
    assert set(r.reported) == {"/motors/command", "/mixer/saturation"}, r.reported
    assert all(x.startswith("/mixer (gid") for v in r.reported.values() for x in v)
    assert r.refused.get("dynamics_sim", 0) > 0, r.refused
    assert any(x.startswith("mixer (pid") for x in r.foreign_nodes), r.foreign_nodes
    assert r.report_delay_s is not None and r.report_delay_s < 1.0, r.report_delay_s


@pytest.fixture(scope="module")
def realtime_reference(tmp_path_factory):
    from quad_control.bench.probe import REALTIME_DUPLICATE_S, reference

    # the longest of the runs below; a shorter run is compared over its own stamps
    return reference("realtime", REALTIME_DUPLICATE_S, tmp_path_factory.mktemp("ref_rt"))


@pytest.mark.integration
@pytest.mark.realtime
@pytest.mark.parametrize("probe", ["burst:/control/vehicle_rates_setpoint", "burst:/imu/data",
                                   "duplicate:mixer"])
def test_realtime_probe_keeps_the_vehicle_near_the_undisturbed_run(tmp_path, realtime_reference,
                                                                  probe):
    """Realtime at RTF 1: a 10 000-message foreign burst (or a second mixer, flown with the
    chain for at least MIN_OVERLAP_S) is refused, named by the runner, and the vehicle stays
    within GOAL_M of an undisturbed realtime run."""
    from quad_control.bench.probe import GOAL_M, MIN_OVERLAP_S, default_duration, run_probe

    r = run_probe(probe, "realtime", tmp_path, realtime_reference,
                  duration=default_duration(probe, "realtime"))
    assert not r.error and r.counts_ok, r.line()
    assert r.reported and sum(r.refused.values()) > 0, r.line()
    assert r.max_dev_m <= GOAL_M, r.line()
    if probe.startswith("duplicate:"):
        assert r.overlap_s >= MIN_OVERLAP_S, r.line()
    assert r.ok, r.line()
