"""Topic-level tests of the nodes' input checks and failsafes: bad messages sent to real node
processes on live topics (README, Reliability)."""

from __future__ import annotations

import math
import re
import signal

import numpy as np
import pytest
import yaml
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from quad_control.analysis.bag import load_topics
from quad_control.config import CONFIG_DIR
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.configuration import node_parameters
from quad_control.loop.scenario import scenario_from_dict
from quad_control.loop.stages import ImuSample
from quad_control.nodes import CHAIN_NODES, convert
from quad_control.nodes.common import CONTROL_QOS
from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC, StatusBoard
from quad_control.ros import RosGraph
from quad_control.ros.pipeline import run_pipeline

pytestmark = pytest.mark.integration

STEP = yaml.safe_load((CONFIG_DIR / "experiments" / "paper000_step.yaml").read_text())
COPIES = 5  # each bad message is sent this many times


def _step(duration: float) -> dict:
    d = dict(STEP)
    d["duration_s"] = duration
    d["setpoints"] = [{"t_s": 0.0}, {"t_s": 0.3, "position_m": [0.0, 4.0, 2.0], "yaw_deg": 30.0}]
    return d


def _imu(t, gyro=(0.0, 0.0, 0.0), frame="base_link"):
    m = convert.imu_msg(ImuSample(t, np.array(gyro, float), np.array([0.0, 0.0, 9.81])))
    m.header.frame_id = frame
    return m


def _bad_messages(t: float) -> dict[str, list]:
    """Every kind of bad input of the control path, stamped around the simulated time t."""
    nan, inf = math.nan, math.inf
    pose = convert.pose_msg
    q1 = [0.0, 0.0, 0.0, 1.0]
    return {
        "/imu/data": [_imu(t, (nan, 0, 0)), _imu(t, (1e30, 0, 0)), _imu(t + 1000.0),
                      _imu(t, frame="world")],
        "/mocap/pose": [pose(t + 1000.0, [0, 0, 0], q1), pose(max(t - 5.0, 0.0), [0, 0, 0], q1),
                        pose(t, [1e30, 0, 0], q1), pose(t, [0, 0, 0], q1, "base_link"),
                        pose(t, [0, 0, 0], q1, "")],
        convert.RATES_SETPOINT: [convert.rates_setpoint_msg(_cmd(t, rate=(nan, 0, 0))),
                                 convert.rates_setpoint_msg(_cmd(t, thrust=1e30))],
        "/mixer/saturation": [convert.wrench_msg(t, [0, 0, v, 0, 0, 0]) for v in (nan, inf, 1e30)],
        "/control/wrench_demand": [convert.wrench_msg(t, [0, 0, nan, 0, 0, 0]),
                                   _frame(convert.wrench_msg(t, [0, 0, 19.6, 0, 0, 0]), "world")],
        "/motors/command": [convert.motor_msg(t, [1e30, 5.0, 5.0, 5.0]),
                            convert.motor_msg(t, [nan, 5.0, 5.0, 5.0]),
                            convert.motor_msg(t, [5.0, 5.0, 5.0]),
                            convert.motor_msg(max(t - 5.0, 0.0), [5.0] * 4)],
    }


def _frame(m, frame: str):
    m.header.frame_id = frame
    return m


def _cmd(t, thrust=19.62, rate=(0.0, 0.0, 0.0)):
    from quad_control.loop.stages import CascadeCommand

    return CascadeCommand(t, thrust, np.array(rate, float), np.array([0.0, 0.0, 0.0, 1.0]))


#: (node, topic) -> bad messages of that topic the node must refuse (sent by this process, a
#: second writer of each topic: refused as foreign before any check)
EXPECTED = {
    ("rate_controller", "/imu/data"): 4, ("cascade_controller", "/imu/data"): 4,
    ("cascade_controller", "/mocap/pose"): 5,
    ("rate_controller", convert.RATES_SETPOINT): 2,
    ("rate_controller", "/mixer/saturation"): 3, ("cascade_controller", "/mixer/saturation"): 3,
    ("mixer", "/control/wrench_demand"): 2, ("dynamics_sim", "/motors/command"): 4,
}


def _positions(bag) -> np.ndarray:
    """The true positions of a run's bag (recorded by the runner's bag_recorder, a process of
    its own: no test reads a whole run through an in-process reader, which can fall behind
    the publisher on a loaded machine)."""
    topics, _, _ = load_topics(bag)
    odom = sorted(topics["/sim/odom"], key=lambda m: convert.seconds(m.header.stamp))
    return np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                     for m in odom])


@pytest.fixture(scope="module")
def poisoned_run(tmp_path_factory):
    """A lockstep step with the AW filter (every input topic has a consumer), every bad
    message of :func:`_bad_messages` sent 5 times at t = 0.5 s, and the in-process loop."""
    from diagnostic_msgs.msg import DiagnosticStatus

    sc = scenario_from_dict(_step(8.0), source="poisoned")  # room for the reports to come
    sent = []

    def inject(g: RosGraph, board: StatusBoard) -> None:
        t = board.latest["dynamics_sim"].sim_time_s or 0.0
        if sent or t < 0.5:
            return
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        for topic, msgs in _bad_messages(t).items():
            for _ in range(COPIES):
                for m in msgs:
                    g.publish(topic, m, CONTROL_QOS)
        # until every node reports every refusal (the chain runs on meanwhile); the simulated
        # time then: the refusals happened while the chain ran
        seen = _wait_status(g, status, lambda b: all(
            b.latest.get(n) is not None and b.latest[n].foreign.get(tp) == k * COPIES
            for (n, tp), k in EXPECTED.items()), timeout=120)
        sent.append((t, seen.latest["dynamics_sim"].sim_time_s))

    run = run_pipeline(sc, "aw_position", progress=False, during=inject,
                       bag=tmp_path_factory.mktemp("poisoned") / "bag")
    return sc, run, run_inprocess(sc, "aw_position"), sent


def test_bad_inputs_are_refused_and_do_not_advance_the_lockstep_chain(poisoned_run):
    """Findings 1-4, 6, 16: NaN / 1e30 / future / past / wrong-frame inputs on every control
    topic change nothing: the lockstep run equals the in-process loop bit for bit."""
    sc, run, ref, sent = poisoned_run
    assert sent, "the run ended before the injection"
    assert sent[0][1] < sc.duration, sent  # all refused before the end of the run
    assert set(run.exit_codes.values()) == {0}, run.exit_codes
    pos = _positions(run.bag)
    assert len(pos) == len(ref.t) == round(sc.duration * 250) + 1
    np.testing.assert_array_equal(pos, ref.position)


def test_each_refusal_is_counted_and_logged_naming_the_writer(poisoned_run):
    """The bad messages come from a second writer of each topic (this process, standing in
    for the table's publisher): each node refuses them as foreign before any check, counts
    them (foreign:<topic>) and logs once per second per foreign writer, naming it. (The
    checks that name the field and the bound, on messages from a topic's one writer:
    test_inputs.py and the single-node tests of test_nodes.py.)"""
    from quad_control.nodes.writers import expected_writers

    _, run, _, _ = poisoned_run
    for (node, topic), n in EXPECTED.items():
        assert run.status[node].foreign.get(topic) == n * COPIES, (node, topic,
                                                                   run.status[node].foreign)
        assert not run.status[node].refused.get(topic), run.status[node].refused
    logs = run.node_logs
    for (node, topic), _n in EXPECTED.items():
        writer = expected_writers(topic)[0]
        lines = [ln for ln in logs[node].splitlines()
                 if f"{topic}: refused a message from /{writer} (gid" in ln]
        assert lines and f"a second {writer}" in lines[0], (node, topic)
        assert len(lines) <= 3, lines  # throttled: once per second per writer
    assert set(run.foreign_writers) >= {t for _, t in EXPECTED}, run.foreign_writers
    assert "Traceback" not in "".join(logs.values())


def _realtime_params(duration: float = 0.0) -> dict:
    d = _step(30.0)
    d["setpoints"] = [{"t_s": 0.0}]
    d["params"] = {"dynamics_sim": {"mode": "realtime", "real_time_factor": 0.5}}
    params = node_parameters(scenario_from_dict(d))
    params["dynamics_sim"]["duration_s"] = duration
    return params


def _wait_status(g: RosGraph, board_sub, until, timeout: float = 30.0) -> StatusBoard:
    board = StatusBoard()
    seen = [0]

    def cond(msgs) -> bool:
        for m in msgs[seen[0]:]:
            board.add(m)
        seen[0] = len(msgs)
        return until(board)

    board_sub.wait_for(until=cond, timeout=timeout)
    return board


def test_realtime_failsafes_when_the_imu_and_then_the_commands_stop():
    """Finding 5. Realtime (real-time factor 0.5): the vehicle hovers; the sensor emulator is
    killed: the rate controller reports imu_lost (log names /imu/data and the age) and commands
    zero thrust, so the vehicle does not fly away; the mixer is killed: the simulator reports
    command_lost and its rotors go to 0."""
    params = _realtime_params()
    with RosGraph() as g:
        status = g.subscribe(STATUS_TOPIC, __import__("diagnostic_msgs.msg").msg.DiagnosticStatus,
                             STATUS_QOS)
        procs = {n: g.start(n, params=params[n]) for n in CHAIN_NODES}
        odom = g.subscribe("/sim/odom", Odometry)
        motors = g.subscribe("/motors/command", JointState)
        odom.wait_for(100, timeout=60)  # flying
        procs["sensor_emulator"].stop(signal.SIGKILL)
        _wait_status(g, status, lambda b: b.latest.get("rate_controller") is not None
                     and b.latest["rate_controller"].values.get("failsafe") == "imu_lost")
        log = procs["rate_controller"].log_text()
        m = re.search(r"/imu/data lost: newest valid sample ([0-9.]+) s old", log)
        # simulated time; the upper bound is loose: /clock reaches the node late under load
        assert m and 0.2 <= float(m.group(1)) < 2.0, log[-2000:]
        # the failsafe demands, through the mixer: the commands become zero and stay zero
        motors.wait_for(until=lambda ms: len(ms) >= 20 and all(
            e == 0.0 for msg in ms[-20:] for e in msg.effort), timeout=30)
        p = odom.messages[-1].pose.pose.position
        assert math.hypot(p.x, p.y) < 0.5  # fell, did not fly away
        procs["mixer"].stop(signal.SIGKILL)
        _wait_status(g, status, lambda b: b.latest.get("dynamics_sim") is not None
                     and b.latest["dynamics_sim"].values.get("failsafe") == "command_lost")
        assert "/motors/command lost" in procs["dynamics_sim"].log_text()


@pytest.mark.realtime
def test_realtime_mocap_lost_failsafe_descends_and_says_so():
    """Finding 5, mo-cap: realtime, the mo-cap dropout probability set to 1 at run time: the
    cascade reports mocap_lost with the age and the vehicle descends slowly, level.

    Marked ``realtime``: the descent is flown on the IMU-propagated estimate of the IMU samples
    the cascade gets in time, so its speed depends on the machine's (in a fresh-clone suite with
    two busy loops beside it the vehicle once climbed at 0.20 m/s instead). The failsafe's logic
    is checked on simulated time by test_lockstep_mocap_loss_reproduces_inprocess_failsafe."""
    params = _realtime_params()
    with RosGraph() as g:
        status = g.subscribe(STATUS_TOPIC, __import__("diagnostic_msgs.msg").msg.DiagnosticStatus,
                             STATUS_QOS)
        procs = {n: g.start(n, params=params[n]) for n in CHAIN_NODES}
        odom = g.subscribe("/sim/odom", Odometry)
        odom.wait_for(100, timeout=60)
        res = g.set_parameters("sensor_emulator", {"mocap.dropout_probability": 1.0})
        assert res[0].successful, res[0].reason
        _wait_status(g, status, lambda b: b.latest.get("cascade_controller") is not None
                     and b.latest["cascade_controller"].values.get("failsafe") == "mocap_lost")
        n0 = len(odom.messages)
        odom.wait_for(n0 + 500, timeout=60)  # 2 s simulated
        z = np.array([m.pose.pose.position.z for m in odom.messages[-250:]])
        t = np.array([convert.seconds(m.header.stamp) for m in odom.messages[-250:]])
        vz = np.polyfit(t, z, 1)[0]
        assert -0.8 < vz < -0.2, vz
        p = odom.messages[-1].pose.pose.position
        assert math.hypot(p.x, p.y) < 0.3
        log = procs["cascade_controller"].log_text()
        assert re.search(r"/mocap/pose lost: newest sample 0\.[0-9]+ s old", log), log[-2000:]


def test_lockstep_mocap_loss_reproduces_inprocess_failsafe(tmp_path):
    """The mo-cap failsafe runs on simulated time in the core: a lockstep run with the mo-cap
    lost from the start equals the in-process loop bit for bit."""
    d = _step(1.0)
    d["setpoints"] = [{"t_s": 0.0}]
    d["params"] = {"sensor_emulator": {"mocap.dropout_probability": 1.0}}
    sc = scenario_from_dict(d, source="mocap_lost")
    run = run_pipeline(sc, progress=False, bag=tmp_path / "bag")
    ref = run_inprocess(sc)
    np.testing.assert_array_equal(_positions(run.bag), ref.position)
    assert run.status["cascade_controller"].values.get("failsafe") == "mocap_lost"
    assert "/mocap/pose lost" in run.node_logs["cascade_controller"]


def test_clipped_motor_commands_are_logged(tmp_path):
    """Finding 17: a command outside [0, T_max] is clipped and the clipping logged."""
    params = _realtime_params()
    with RosGraph() as g:
        p = {**params["dynamics_sim"], "wait_for_graph": False}
        sim = g.start("dynamics_sim", params=p)
        g.wait_for_subscriber("/motors/command")
        odom = g.subscribe("/sim/odom", Odometry)
        odom.wait_for(5, timeout=30)
        # the simulator reads /motors/command best effort (realtime): a message sent before
        # it matched this new publisher is dropped, so send again until the log line comes
        pub = g.publisher("/motors/command", JointState)
        for _ in range(40):
            t = convert.seconds(odom.messages[-1].header.stamp)
            pub.publish(convert.motor_msg(t, [-3.0, 5.0, 5.0, 50.0]))
            try:
                g._wait(lambda: "clipped" in sim.log_text(), 0.5, "the clipping log line")
                break
            except TimeoutError:
                continue
        g._wait(lambda: "clipped" in sim.log_text(), 1.0, "the clipping log line")
        log = sim.log_text()
        assert "entry 0 = -3 clipped to [0, 8.55]" in log and "entry 3 = 50 clipped" in log


def test_stall_names_the_node_and_topic_where_the_chain_stopped():
    """Finding 7: the runner follows what each node waits for, from the simulator to the node
    whose input nobody publishes, and names that node and topic."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    from quad_control.ros.pipeline import RunWatch

    def report(name, waiting, published):
        vals = [KeyValue(key="waiting_for", value=waiting)]
        vals += [KeyValue(key=f"published:{t}", value="7") for t in published]
        return DiagnosticStatus(name=name, message="running", values=vals)

    w = RunWatch(None, {}, CHAIN_NODES, 0.0, 1.0, 1.0)
    for msg in (report("dynamics_sim", "/motors/command for t = 0.500 s", ["/sim/odom"]),
                report("mixer", "/control/wrench_demand (1 publisher)", ["/motors/command"]),
                report("rate_controller", "/imu/data (0 publishers)",
                       ["/control/wrench_demand"])):
        w.board.add(msg)
    assert w.culprit() == ("rate_controller", "rate_controller waits for /imu/data, which no "
                           "running node publishes")
    w.board.add(report("rate_controller", "", ["/control/wrench_demand"]))
    node, why = w.culprit()
    assert node == "rate_controller" and "waits for nothing but publishes nothing" in why


def test_stalled_lockstep_run_names_the_stopped_node_within_seconds():
    """Finding 7 end to end: the rate controller is frozen (SIGSTOP) mid-run: the runner names
    it ``stall_s`` (4 s) after its last status, not at the overall timeout."""
    import os
    import time

    from quad_control.ros.pipeline import PipelineError

    sc = scenario_from_dict(_step(60.0), source="frozen")  # (it never gets that far)
    frozen = []

    def freeze(g: RosGraph, board: StatusBoard) -> None:
        # once the runner has the node's reports (and the chain runs)
        if not frozen and board.n.get("rate_controller", 0) >= 1 and (
                board.latest["dynamics_sim"].sim_time_s or 0.0) > 0.3:
            p = next(p for p in g.processes if p.name == "rate_controller")
            os.kill(p.popen.pid, signal.SIGSTOP)
            frozen.append(time.monotonic())

    with pytest.raises(PipelineError) as err:
        run_pipeline(sc, progress=False, stall_s=4.0, during=freeze)
    took = time.monotonic() - frozen[0]  # stall_s, then 10 s to stop the frozen process
    msg = str(err.value)
    assert msg.startswith("node rate_controller sent no status on /quad/status for"), msg
    assert took < 30.0, took


def test_lockstep_with_imu_latency_reproduces_inprocess_loop(tmp_path):
    """An IMU latency holds the pre-roll sample over the first ticks (its stamp repeats, and
    with it the stamps of the messages computed from it): the stamp checks accept an equal
    stamp, so the lockstep chain runs and equals the in-process loop bit for bit."""
    d = _step(0.6)
    d["params"] = {"sensor_emulator": {"imu.latency": 0.008}}
    sc = scenario_from_dict(d, source="imu_latency")
    run = run_pipeline(sc, progress=False, bag=tmp_path / "bag")
    ref = run_inprocess(sc)
    np.testing.assert_array_equal(_positions(run.bag), ref.position)
    assert not any(run.status[n].refused for n in CHAIN_NODES), {
        n: run.status[n].refused for n in CHAIN_NODES}
