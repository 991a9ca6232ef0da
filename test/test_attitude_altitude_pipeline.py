"""Paper 003's ROS graph (dynamics_sim, sensor_emulator, attitude_altitude_controller, mixer)
in lockstep equals the in-process loop bit for bit, per controller."""

from __future__ import annotations

import numpy as np
import pytest

from quad_control.attitude_altitude.experiment import experiment_from_dict, run_experiment

pytestmark = pytest.mark.integration


def _exp(controller: str):
    return experiment_from_dict({
        "name": "p003_short", "duration_s": 0.6, "airframe": "xpro", "seed": 1,
        "initial": {"altitude_m": 1.0}, "sensors": "shipped",
        "references": [{"t_s": 0.0, "altitude_m": 1.0},
                       {"t_s": 0.1, "attitude_deg": [10, -5, 8], "altitude_m": 1.2}],
        "disturbances": [{"t_start_s": 0.3, "t_end_s": 0.5, "torque_nm": [0.05, 0, 0]}],
        "controllers": [controller]}, "test")


@pytest.mark.parametrize("controller", ["aibc", "tlc_pid", "integral_lqr"])
def test_lockstep_pipeline_reproduces_inprocess(controller):
    from quad_control.nodes import convert
    from quad_control.ros.pipeline_attalt import run_attalt_pipeline

    exp = _exp(controller)
    tr = run_experiment(exp)[controller]
    got = run_attalt_pipeline(exp, controller, timeout_s=120.0)
    demand = got["/control/wrench_demand"]
    assert len(demand) == len(tr.t)
    stamps = np.array([convert.seconds(m.header.stamp) for m in demand])
    np.testing.assert_array_equal(stamps, [round(t * 1e9) / 1e9 for t in tr.t])
    u = np.array([convert.wrench_vector(m)[2:6] for m in demand])
    assert np.array_equal(u, tr.u), np.max(np.abs(u - tr.u))
    cmd = np.array([convert.motor_controls(m, 4) for m in got["/motors/command"]])
    assert np.array_equal(cmd, tr.thrust_cmd)
    assert np.abs(tr.u[:, 1:]).max() > 0.01  # the step and the disturbance moved the torques


def test_bag_of_the_pipeline_gives_the_inprocess_report(tmp_path):
    from quad_control.attitude_altitude.experiment import report, trajectory_from_bag
    from quad_control.ros.pipeline_attalt import run_attalt_pipeline

    exp = _exp("aibc")
    tr = run_experiment(exp)["aibc"]
    run_attalt_pipeline(exp, "aibc", timeout_s=120.0, bag=tmp_path / "bag")
    back = trajectory_from_bag(tmp_path / "bag", exp, "aibc")
    np.testing.assert_array_equal(back.t, [round(t * 1e9) / 1e9 for t in tr.t])  # stamps
    assert np.array_equal(back.u, tr.u)
    assert np.array_equal(back.z, tr.z)
    np.testing.assert_allclose(back.euler, tr.euler, rtol=0, atol=1e-15)
    a, b = report(exp, {"aibc": back}), report(exp, {"aibc": tr})
    # (the bag's times are the stamps: equal to the loop's up to the nanosecond rounding)
    assert a["aibc"]["roll"]["settling_time_s"] == pytest.approx(
        b["aibc"]["roll"]["settling_time_s"], abs=1e-9)
    assert a["aibc"]["roll"]["overshoot_pct"] == b["aibc"]["roll"]["overshoot_pct"]


def test_quad_analyze_of_the_pipeline_bag_gives_the_inprocess_report(tmp_path):
    """From the bag alone (the reference the node tracked is in it): the in-process report."""
    import json

    from quad_control.attitude_altitude.experiment import report
    from quad_control.loop.stages_attalt import REFERENCE_TOPIC
    from quad_control.ros.pipeline_attalt import run_attalt_pipeline
    from quad_control.tools import analyze

    exp = _exp("integral_lqr")
    want = report(exp, run_experiment(exp))["integral_lqr"]
    bag = tmp_path / "integral_lqr"
    run_attalt_pipeline(exp, "integral_lqr", timeout_s=120.0, bag=bag)
    assert analyze.main([str(bag), "--out", str(tmp_path / "out")]) == 0
    got = json.loads((tmp_path / "out" / "metrics.json").read_text())["bags"]["integral_lqr"]
    assert got["messages"][REFERENCE_TOPIC] == 2  # the first tick's reference and the step
    for axis in ("roll", "pitch", "yaw", "altitude"):
        assert got[axis]["settling_time_s"] == pytest.approx(want[axis]["settling_time_s"],
                                                             abs=1e-9), axis
        assert got[axis]["overshoot_pct"] == pytest.approx(want[axis]["overshoot_pct"],
                                                           abs=1e-6), axis


def test_table2_through_the_pipeline_equals_the_inprocess_table(tmp_path):
    """``quad paper003 table2 --pipeline`` (AIBC only: four bags) gives the in-process Table 2,
    and ``quad analyze`` of its bags the same settling times."""
    import json

    from quad_control.attitude_altitude.cli import table2
    from quad_control.cli import main

    want, _ = table2(("aibc",))
    out = tmp_path / "t2"
    assert main(["paper003", "table2", "--pipeline", "--controller", "aibc",
                 "--out", str(out)]) == 0
    got = json.loads((out / "table2.json").read_text())["ours"]["aibc"]
    bags = sorted(out.glob("*/bags/aibc"))
    assert [b.parts[-3] for b in bags] == ["altitude", "pitch", "roll", "yaw"]
    assert main(["analyze", *map(str, bags), "--out", str(tmp_path / "an")]) == 0
    an = json.loads((tmp_path / "an" / "metrics.json").read_text())["bags"]
    for axis, bag in zip(("altitude", "pitch", "roll", "yaw"), bags, strict=True):
        label = {"altitude": "aibc", "pitch": "aibc#2", "roll": "aibc#3", "yaw": "aibc#4"}[axis]
        assert got[axis] == pytest.approx(want["aibc"][axis], abs=1e-9), axis
        assert an[label][axis]["settling_time_s"] == pytest.approx(want["aibc"][axis],
                                                                   abs=1e-9), (axis, bag)


def test_a_missing_node_is_named_within_seconds():
    """Without the mixer the simulator never starts: the run stops after ``stall_s`` naming
    the topic nobody reads, not after the overall timeout."""
    import time

    from quad_control.ros.pipeline import PipelineError
    from quad_control.ros.pipeline_attalt import NODES, run_attalt_pipeline

    t0 = time.monotonic()
    with pytest.raises(PipelineError) as err:
        run_attalt_pipeline(_exp("aibc"), "aibc", timeout_s=300.0,
                            nodes=tuple(n for n in NODES if n != "mixer"), stall_s=5.0)
    msg = str(err.value)
    assert "/control/wrench_demand" in msg and "Traceback" not in msg
    assert time.monotonic() - t0 < 120.0  # the stall, long before the timeout


def test_position_loop_in_the_node_equals_the_inprocess_loop():
    """``position_loop: true``: the node flies position setpoints under paper 000's position
    loop, bit for bit as :func:`run_position_inprocess` (the paper-003 rows of
    ``quad paper003 compare``)."""
    from quad_control.attitude_altitude.compare import (
        position_node_parameters,
        run_position_inprocess,
    )
    from quad_control.loop.scenario import scenario_from_dict
    from quad_control.nodes import convert
    from quad_control.ros.pipeline_attalt import run_attalt_graph

    sc = scenario_from_dict({"name": "p003_position", "duration_s": 1.2, "setpoints": [
        {"t_s": 0.0}, {"t_s": 0.3, "position_m": [0.4, -0.3, 0.3], "yaw_deg": 10.0}]})
    tr = run_position_inprocess(sc, "aibc")
    got = run_attalt_graph(position_node_parameters(sc, "aibc"), timeout_s=120.0)
    u = np.array([convert.wrench_vector(m)[2:6] for m in got["/control/wrench_demand"]])
    assert u.shape == tr.u.shape and np.array_equal(u, tr.u), np.max(np.abs(u - tr.u))
    cmd = np.array([convert.motor_controls(m, 4) for m in got["/motors/command"]])
    assert np.array_equal(cmd, tr.thrust_cmd)
    assert tr.position[-1, 0] > 0.05 and tr.position[-1, 1] < -0.05  # it flies the setpoint
