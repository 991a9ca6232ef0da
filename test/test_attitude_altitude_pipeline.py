"""Paper 003's controllers through the ROS graph of their stack (dynamics_sim, sensor_emulator,
attitude_altitude_controller, mixer), run by the one runner of every stack, in lockstep: equal
to the in-process loop bit for bit, per controller; the bag gives the in-process report."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from quad_control.analysis.bag import analyse_bag
from quad_control.analysis.metrics import reference_metrics
from quad_control.cli import main
from quad_control.config import load_airframe
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.scenario import scenario_from_dict
from quad_control.nodes import convert
from quad_control.ros import RosGraph
from quad_control.ros.pipeline import PipelineError, bag_topics, graph_of, run_pipeline
from quad_control.topics import ATTALT_REFERENCE, graph_nodes

pytestmark = pytest.mark.integration


def _scenario(controller: str = "aibc"):
    return scenario_from_dict({
        "name": "p003_short", "duration_s": 0.6, "airframe": "xpro", "seed": 1,
        "initial": {"position_m": [0.0, 0.0, 1.0]},
        "references": [{"t_s": 0.0, "altitude_m": 1.0},
                       {"t_s": 0.1, "attitude_deg": [10, -5, 8], "altitude_m": 1.2}],
        "disturbances": [{"t_start_s": 0.3, "t_end_s": 0.5, "torque_nm": [0.05, 0, 0]}],
        "variants": [controller]}, "test")


def _back(bag, airframe: str = "xpro"):
    return analyse_bag(bag, load_airframe(airframe).thrust_max).trajectory


@pytest.mark.parametrize("controller", ["aibc", "tlc_pid", "integral_lqr"])
def test_lockstep_pipeline_reproduces_inprocess(controller, tmp_path):
    sc = _scenario(controller)
    tr = run_inprocess(sc, controller)
    run = run_pipeline(sc, controller, timeout_s=120.0, progress=False, bag=tmp_path / "bag")
    assert tuple(run.status) >= graph_nodes("attitude_altitude") or \
        set(graph_nodes("attitude_altitude")) <= set(run.status)
    back = _back(run.bag)
    np.testing.assert_array_equal(back.t, [round(t * 1e9) / 1e9 for t in tr.t])  # stamps
    assert np.array_equal(back.demand, tr.demand), np.max(np.abs(back.demand - tr.demand))
    assert np.array_equal(back.thrust_cmd, tr.thrust_cmd)
    assert np.array_equal(back.position, tr.position)
    assert np.abs(tr.demand[:, 1:]).max() > 0.01  # the step and the disturbance moved torques


def test_the_graph_and_its_bag_come_from_the_stack():
    from quad_control.loop.configuration import node_parameters

    params = node_parameters(_scenario(), "aibc")
    assert graph_of(params) == ("mixer", "attitude_altitude_controller", "sensor_emulator",
                                "dynamics_sim")
    assert set(params) == set(graph_of(params))
    topics = bag_topics(graph_of(params))
    assert ATTALT_REFERENCE in topics and "/control/attitude_setpoint" not in topics
    assert params["dynamics_sim"]["start_graph"] == "attitude_altitude"
    assert params["attitude_altitude_controller"]["references"][:5] == [0.0, 0.0, 0.0, 0.0,
                                                                        1.0]


def test_quad_experiment_of_a_paper003_file_through_ros_gives_the_inprocess_report(tmp_path):
    """`quad experiment FILE` (the pipeline, the default) and `quad analyze` of its bag give
    the in-process reference metrics (from the bag alone: the reference the node tracked is
    in it)."""
    sc = _scenario("integral_lqr")
    f = tmp_path / "p003.yaml"
    import yaml

    f.write_text(yaml.safe_dump({
        "name": "p003_short", "duration_s": 0.6, "airframe": "xpro", "seed": 1,
        "initial": {"position_m": [0.0, 0.0, 1.0]},
        "references": [{"t_s": 0.0, "altitude_m": 1.0},
                       {"t_s": 0.1, "attitude_deg": [10, -5, 8], "altitude_m": 1.2}],
        "disturbances": [{"t_start_s": 0.3, "t_end_s": 0.5, "torque_nm": [0.05, 0, 0]}],
        "variants": ["integral_lqr"]}))
    want = reference_metrics(run_inprocess(sc, "integral_lqr"))
    out = tmp_path / "out"
    assert main(["experiment", str(f), "--out", str(out)]) == 0
    got = json.loads((out / "metrics.json").read_text())["variants"]["integral_lqr"]
    assert got["messages"][ATTALT_REFERENCE] == 2  # the first tick's reference and the step
    bag = out / "bags" / "integral_lqr"
    assert main(["analyze", str(bag), "--out", str(tmp_path / "an")]) == 0
    an = json.loads((tmp_path / "an" / "metrics.json").read_text())["variants"]
    for m in (got["reference"], an["integral_lqr"]["reference"]):
        for axis in ("roll", "pitch", "yaw", "altitude"):
            assert m[axis]["settling_time_s"] == pytest.approx(
                want[axis]["settling_time_s"], abs=1e-9), axis
            assert m[axis]["overshoot_pct"] == pytest.approx(want[axis]["overshoot_pct"],
                                                             abs=1e-6), axis


def test_table2_through_the_pipeline_equals_the_inprocess_table(tmp_path):
    """``quad reproduce paper003 --only table2 --pipeline`` gives the in-process Table 2, and
    ``quad analyze`` of its bags the same settling times."""
    inproc, pipe = tmp_path / "ip", tmp_path / "t2"
    assert main(["reproduce", "paper003", "--only", "table2", "--out", str(inproc)]) == 0
    assert main(["reproduce", "paper003", "--only", "table2", "--pipeline",
                 "--out", str(pipe)]) == 0
    want = json.loads((inproc / "table2.json").read_text())["ours"]
    got = json.loads((pipe / "table2.json").read_text())["ours"]
    bags = sorted(pipe.glob("paper003_*/bags/aibc"))
    assert [b.parts[-3] for b in bags] == ["paper003_altitude_step", "paper003_pitch_step",
                                           "paper003_roll_step", "paper003_yaw_step"]
    assert main(["analyze", *map(str, bags), "--out", str(tmp_path / "an")]) == 0
    an = json.loads((tmp_path / "an" / "metrics.json").read_text())["variants"]
    for axis, label in (("altitude", "aibc"), ("pitch", "aibc#2"), ("roll", "aibc#3"),
                        ("yaw", "aibc#4")):
        for c in want:
            assert got[c][axis] == pytest.approx(want[c][axis], abs=1e-9), (c, axis)
        assert an[label]["reference"][axis]["settling_time_s"] == pytest.approx(
            want["aibc"][axis], abs=1e-9), axis


def test_a_missing_node_is_named_within_seconds():
    """Without the mixer the simulator never starts: the run stops after ``stall_s`` naming
    the topic nobody reads, not after the overall timeout."""
    import time

    t0 = time.monotonic()
    nodes = tuple(n for n in graph_nodes("attitude_altitude") if n != "mixer")
    with pytest.raises(PipelineError) as err:
        run_pipeline(_scenario(), "aibc", timeout_s=300.0, progress=False, nodes=nodes,
                     stall_s=5.0)
    msg = str(err.value)
    assert "/control/wrench_demand" in msg and "Traceback" not in msg
    assert time.monotonic() - t0 < 120.0  # the stall, long before the timeout


def test_position_loop_in_the_node_equals_the_inprocess_loop(tmp_path):
    """A position-setpoint scenario flown by a paper-003 variant: the node runs paper 000's
    position loop above the controller (``position_loop``, set by the stack), bit for bit as
    the in-process loop."""
    sc = scenario_from_dict({"name": "p003_position", "duration_s": 1.2, "setpoints": [
        {"t_s": 0.0}, {"t_s": 0.3, "position_m": [0.4, -0.3, 0.3], "yaw_deg": 10.0}],
        "params": {"mixer": {"method": "sequential_desaturation"}}})
    tr = run_inprocess(sc, "aibc")
    run = run_pipeline(sc, "aibc", timeout_s=120.0, progress=False, bag=tmp_path / "bag")
    back = _back(run.bag, "x500")
    assert back.demand.shape == tr.demand.shape
    assert np.array_equal(back.demand, tr.demand), np.max(np.abs(back.demand - tr.demand))
    assert np.array_equal(back.thrust_cmd, tr.thrust_cmd)
    assert tr.position[-1, 0] > 0.05 and tr.position[-1, 1] < -0.05  # it flies the setpoint


def _saturating_step(duration_s: float = 1.6):
    """Paper 000's step on the x500 cut short, PX4's mixer: the rotors saturate from 1 s on."""
    return scenario_from_dict({
        "name": "p003_safe", "duration_s": duration_s, "airframe": "x500", "setpoints": [
            {"t_s": 0.0}, {"t_s": 1.0, "position_m": [0.0, 4.0, 2.0], "yaw_deg": 30.0}],
        "params": {"mixer": {"method": "sequential_desaturation",
                             "sequential_desaturation.airmode": 0}}}, "test")


def test_safe_variant_through_the_pipeline_equals_the_inprocess_loop(tmp_path):
    """``aibc_safe`` (``aibc.anti_windup``: the node reads /mixer/saturation and, in lockstep,
    waits for each tick's q_X before the next): bit for bit the in-process loop on a
    saturating step; the option acted there (the run differs from ``aibc``'s)."""
    sc = _saturating_step()
    tr = run_inprocess(sc, "aibc_safe")
    assert tr.saturated[tr.t > 1.0].mean() > 0.5
    assert not np.array_equal(run_inprocess(sc, "aibc").demand, tr.demand)
    run = run_pipeline(sc, "aibc_safe", timeout_s=120.0, progress=False, bag=tmp_path / "bag")
    back = _back(run.bag, "x500")
    np.testing.assert_array_equal(back.t, [round(t * 1e9) / 1e9 for t in tr.t])
    assert np.array_equal(back.demand, tr.demand), np.max(np.abs(back.demand - tr.demand))
    assert np.array_equal(back.thrust_cmd, tr.thrust_cmd)
    assert np.array_equal(back.position, tr.position)


def test_q_x_is_read_only_with_the_option_and_checked():
    """Without ``anti_windup`` the node does not subscribe to /mixer/saturation (the paper's
    law, lockstep without the credit); with it, a q_X that is not finite, beyond the airframe's
    wrench bound or in another frame is refused, logged naming the field and the bound."""
    base = {"airframe": "x500", "controller": "aibc"}
    with RosGraph() as g:
        g.start("attitude_altitude_controller", params=base)
        g.wait_for_subscriber("/setpoint/attitude")  # (subscribed after the tick inputs)
        readers_off = g.node.count_subscribers("/mixer/saturation")
    with RosGraph() as g:
        on = g.start("attitude_altitude_controller",
                     params={**base, "aibc.anti_windup": True})
        g.wait_for_subscriber("/mixer/saturation")
        nan = convert.wrench_msg(0.0, [0.0, 0.0, float("nan"), 0.0, 0.0, 0.0])
        big = convert.wrench_msg(0.004, [0.0, 0.0, 0.0, 0.0, 0.0, 1e6])
        world = convert.wrench_msg(0.008, [0.0] * 6)
        world.header.frame_id = "world"
        for m in (nan, big, world):
            g.publish("/mixer/saturation", m)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and "frame_id" not in on.log_text():
            time.sleep(0.2)
        log = on.log_text()
    assert readers_off == 0
    assert "/mixer/saturation.wrench.force.z = nan: not finite" in log, log[-2000:]
    assert "/mixer/saturation.wrench.torque.z = 1e+06: outside" in log, log[-2000:]
    assert "/mixer/saturation.header.frame_id = 'world'" in log, log[-2000:]
