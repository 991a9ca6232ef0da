"""Ground, take-off and landing through the five-node pipeline (docs/ground.md): a flight from
rest on the ground to rest on the ground in lockstep equal to the in-process loop bit for bit
(x500 and tiltquad), and the failsafes that end on the ground: mo-cap lost -> descent ->
landed -> disarmed (lockstep), IMU lost and command lost -> motors off -> the fall reported
with its impact speed (realtime)."""

from __future__ import annotations

import re
import signal

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry

from quad_control.analysis.bag import load_topics
from quad_control.analysis.topics import rotor_efforts
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.configuration import node_parameters
from quad_control.loop.scenario import load_scenario, scenario_from_dict
from quad_control.nodes import CHAIN_NODES, convert
from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC, StatusBoard
from quad_control.ros import RosGraph
from quad_control.ros.pipeline import run_pipeline

pytestmark = pytest.mark.integration


def _bag_arrays(bag) -> tuple[np.ndarray, np.ndarray]:
    """True positions (/sim/odom) and rotor thrust commands of a run's bag, in stamp order."""
    topics, _, _ = load_topics(bag)
    odom = sorted(topics["/sim/odom"], key=lambda m: convert.seconds(m.header.stamp))
    motors = sorted(topics["/motors/command"], key=lambda m: convert.seconds(m.header.stamp))
    pos = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                    for m in odom])
    return pos, np.array([rotor_efforts(m) for m in motors])


@pytest.mark.parametrize("name, variant", [
    ("takeoff_hover_land", "baseline"), ("takeoff_hover_land_tiltquad", "baseline"),
    ("takeoff_hover_land", "integral_lqr")])
def test_lockstep_takeoff_hover_land_reproduces_inprocess(name, variant, tmp_path):
    """Rest to rest through the nodes (the cascade_rate stack on both vehicles, paper 003's
    integral LQR on the x500): every true position and every motor command equal the
    in-process loop's bit for bit; the controller reports landed and disarmed, the simulator
    the touchdown and its speed, the logs every stage change."""
    sc = load_scenario(name)
    run = run_pipeline(sc, variant, progress=False, bag=tmp_path / "bag")
    ref = run_inprocess(sc, variant)
    node = "cascade_controller" if variant == "baseline" else "attitude_altitude_controller"
    pos, motors = _bag_arrays(run.bag)
    np.testing.assert_array_equal(pos, ref.position)
    np.testing.assert_array_equal(motors, ref.thrust_cmd)
    cas = run.status[node].values
    assert (cas["land_detector"], cas["flight_phase"], cas["armed"]) == \
        ("landed", "disarmed", "false")
    sim = run.status["dynamics_sim"].values
    td = [e for e in ref.contact_events if e.kind == "touchdown"][-1]
    assert sim["contact"] == "touchdown" and float(sim["touchdown_speed_m_s"]) == td.speed
    assert sim["crash"] == ""
    log = run.node_logs[node]
    for text in ("armed -> true", "flight_phase -> takeoff", "land_detector -> ground_contact",
                 "land_detector -> maybe_landed", "land_detector -> landed",
                 "armed -> false"):
        assert text in log, (text, log[-3000:])
    assert "ground: touchdown at t =" in run.node_logs["dynamics_sim"]
    # quad analyze from the bag alone: the same touchdown, time to landed, no crash
    from quad_control.analysis.bag import analyse_bag
    from quad_control.analysis.run import inprocess_run, run_metrics

    gb = run_metrics(analyse_bag(run.bag, ref.thrust_max))["ground"]
    gi = run_metrics(inprocess_run(ref))["ground"]
    assert gb["touchdown_speed_m_s"] == gi["touchdown_speed_m_s"] and gb["crash"] is False
    assert gb["time_to_landed_s"] == pytest.approx(gi["time_to_landed_s"], abs=0.02)
    assert gb["final_stage"] == gi["final_stage"] == "landed/disarmed"


def _in_air(duration: float, **params) -> dict:
    return {"name": "ground_failsafe", "duration_s": duration, "airframe": "x500",
            "initial": {"position_m": [0.0, 0.0, 1.0]}, "ground": {"start": "air"},
            "setpoints": [{"t_s": 0.0, "position_m": [0.0, 0.0, 1.0]}], "params": params}


def test_lockstep_mocap_lost_descends_lands_and_disarms(tmp_path):
    """mo-cap lost from the start at 1 m: descent, touchdown, the detector's stages, landed,
    disarmed; through the nodes equal to the in-process loop bit for bit."""
    sc = scenario_from_dict(_in_air(6.0, sensor_emulator={"mocap.dropout_probability": 1.0}),
                            source="mocap_lost_ground")
    run = run_pipeline(sc, progress=False, bag=tmp_path / "bag")
    ref = run_inprocess(sc)
    pos, motors = _bag_arrays(run.bag)
    np.testing.assert_array_equal(pos, ref.position)
    np.testing.assert_array_equal(motors, ref.thrust_cmd)
    cas = run.status["cascade_controller"].values
    assert cas["failsafe"] == "mocap_lost"
    assert (cas["land_detector"], cas["armed"]) == ("landed", "false")
    log = run.node_logs["cascade_controller"]
    assert "/mocap/pose lost" in log and "land_detector -> landed" in log
    assert "armed -> false" in log and motors[-1].tolist() == [0.0] * 4
    assert run.status["dynamics_sim"].values["crash"] == ""


def _realtime(duration_s: float = 30.0) -> dict:
    d = _in_air(duration_s, dynamics_sim={"mode": "realtime", "real_time_factor": 0.5})
    return node_parameters(scenario_from_dict(d))


def _wait_status(sub, until, timeout: float = 60.0) -> StatusBoard:
    board = StatusBoard()
    seen = [0]

    def cond(msgs) -> bool:
        for m in msgs[seen[0]:]:
            board.add(m)
        seen[0] = len(msgs)
        return until(board)

    sub.wait_for(until=cond, timeout=timeout)
    return board


def _value(board: StatusBoard, node: str, key: str) -> str:
    r = board.latest.get(node)
    return r.values.get(key, "") if r is not None else ""


@pytest.mark.parametrize("kill, failsafe, node", [
    ("sensor_emulator", "imu_lost", "rate_controller"),
    ("mixer", "command_lost", "dynamics_sim")])
def test_realtime_motors_off_failsafe_fall_is_reported(kill, failsafe, node):
    """Realtime at 1 m: the IMU stream (or the command stream) stops; the rate controller (or
    the simulator) turns the motors off; the vehicle falls and the simulator reports the
    impact: a crash on /quad/status and in its log, naming the speed (about 4.4 m/s from
    1 m) and the bound."""
    params = _realtime()
    with RosGraph() as g:
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        procs = {n: g.start(n, params=params[n]) for n in CHAIN_NODES}
        odom = g.subscribe("/sim/odom", Odometry)
        odom.wait_for(100, timeout=60)  # flying
        procs[kill].stop(signal.SIGKILL)
        _wait_status(status, lambda b: _value(b, node, "failsafe") == failsafe)
        board = _wait_status(status, lambda b: _value(b, "dynamics_sim", "crash") != "")
        crash = _value(board, "dynamics_sim", "crash")
        m = re.search(r"speed ([0-9.]+) m/s down", crash)
        assert m and 3.0 < float(m.group(1)) < 5.0, crash
        assert "crash_speed_m_s = 2" in crash
        assert "ground: crash at t =" in procs["dynamics_sim"].log_text()
