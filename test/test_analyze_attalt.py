"""``quad analyze`` on bags of an attitude/altitude controller (paper 003's controllers): the
settling times and hover ranges from the bag alone (its reference topic) equal the in-process
report; bad bags are refused naming the topic, nothing written.

The bags here are written from an in-process run with the messages the nodes publish
(:mod:`quad_control.nodes.convert`, serialised by rclpy, no node running); the topic-level
test of the real graph is in ``test_attitude_altitude_pipeline.py``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore

from quad_control.analysis.metrics import reference_metrics, reference_steps
from quad_control.bag import BagWriter
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.scenario import scenario_from_dict
from quad_control.loop.stages import reference_pose, to_ns
from quad_control.nodes import convert
from quad_control.tools import analyze
from quad_control.topics import ATTALT_REFERENCE as REFERENCE_TOPIC
from quad_sim.rotation import quat_from_euler

TYPES = {"/sim/odom": "nav_msgs/msg/Odometry",
         "/control/wrench_demand": "geometry_msgs/msg/WrenchStamped",
         "/motors/command": "sensor_msgs/msg/JointState",
         REFERENCE_TOPIC: "geometry_msgs/msg/PoseStamped"}


def _exp(refs, duration=0.8):
    return scenario_from_dict({
        "name": "p003_bag", "duration_s": duration, "airframe": "xpro", "sensors": "ideal",
        "initial": {"position_m": [0.0, 0.0, 1.0]}, "references": refs, "variants": ["aibc"]},
        "test")


STEP = _exp([{"t_s": 0.0, "altitude_m": 1.0},
             {"t_s": 0.1, "attitude_deg": [10, 0, -6], "altitude_m": 1.3}])
HOVER = _exp([{"t_s": 0.0, "attitude_deg": [0, 0, 0], "altitude_m": 1.0}], duration=1.5)


@pytest.fixture(scope="module")
def step_run():
    return run_inprocess(STEP, "aibc")


STORE = get_typestore(Stores.ROS2_JAZZY)


def _motors(t: float, thrust) -> bytes:
    """/motors/command as the mixer publishes it (rotor joints, efforts [N]); serialised by
    rosbags (rclpy's ``serialize_message`` pads the empty float64 sequences of a JointState
    differently from what DDS delivers and the bag reader expects)."""
    ty = STORE.types
    ns = to_ns(t)
    m = ty["sensor_msgs/msg/JointState"](
        header=ty["std_msgs/msg/Header"](stamp=ty["builtin_interfaces/msg/Time"](
            sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="base_link"),
        name=[f"rotor_{i}" for i in range(len(thrust))], position=np.zeros(0),
        velocity=np.zeros(0), effort=np.asarray(thrust, float))
    return bytes(STORE.serialize_cdr(m, "sensor_msgs/msg/JointState"))


def write_bag(path, tr, topics=tuple(TYPES), bad_reference=False):
    """The bag the paper-003 graph records for trajectory ``tr`` (references on change)."""
    w = BagWriter(path, storage="mcap")
    for t in topics:
        w.add_topic(t, TYPES[t])
    sent = None
    for k, t in enumerate(tr.t):
        ns = to_ns(float(t))
        o = Odometry()
        o.header.stamp = convert.stamp(float(t))
        o.header.frame_id = convert.WORLD
        q = quat_from_euler(*(float(a) for a in tr.euler[k]))
        o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = (
            float(x) for x in tr.position[k])
        (o.pose.pose.orientation.x, o.pose.pose.orientation.y, o.pose.pose.orientation.z,
         o.pose.pose.orientation.w) = (float(x) for x in q)
        msgs = {"/sim/odom": o,
                "/control/wrench_demand": convert.wrench_msg(
                    float(t), np.array([0.0, 0.0, *tr.demand[k]]))}
        ref = (tuple(tr.reference[k, :3]), float(tr.reference[k, 3]))
        if ref != sent:
            sent = ref
            m = convert.pose_msg(float(t), *reference_pose(np.array(ref[0]), ref[1]))
            if bad_reference and k > 0:
                m.pose.orientation.w = 2.0
            msgs[REFERENCE_TOPIC] = m
        for topic, m in msgs.items():
            if topic in topics:
                w.write(topic, ns, serialize_message(m))
        if "/motors/command" in topics:
            w.write("/motors/command", ns, _motors(float(t), tr.thrust_cmd[k]))
    w.close()
    return path


def test_reference_steps_find_the_scenarios_steps(step_run):
    steps = reference_steps(step_run.t, step_run.reference)
    assert [(s[0], s[2]) for s in steps] == [("roll", 0.1), ("yaw", 0.1), ("altitude", 0.1)]
    assert steps[0][3:5] == (0.0, pytest.approx(math.radians(10)))
    assert steps[2][3:] == (1.0, 1.3, math.inf)
    m = reference_metrics(step_run)
    assert m["metrics"] == "step" and set(m) >= {"roll", "yaw", "altitude"}
    assert "pitch" not in m


def test_quad_analyze_of_a_paper003_bag_gives_the_inprocess_report(tmp_path, step_run, capsys):
    bag = write_bag(tmp_path / "aibc", step_run)
    out = tmp_path / "out"
    assert analyze.main([str(bag), "--out", str(out)]) == 0
    got = json.loads((out / "metrics.json").read_text())
    assert got["airframe"] == "xpro"
    v = got["variants"]["aibc"]
    m = v["reference"]
    want = reference_metrics(step_run)
    assert m["metrics"] == "step" and v["recovery"]["control_ticks"] == step_run.t.size
    for axis in ("roll", "yaw", "altitude"):
        # the bag carries the attitude as a quaternion: equal up to its rounding
        assert m[axis]["settling_time_s"] == pytest.approx(want[axis]["settling_time_s"],
                                                           abs=1e-9)
        assert m[axis]["overshoot_pct"] == pytest.approx(want[axis]["overshoot_pct"], abs=1e-6)
    assert "pitch" not in m
    assert v["messages"][REFERENCE_TOPIC] == 2  # the first tick and the step
    assert "omitted_metrics" in v  # no position setpoint: no position-step metrics
    assert (out / "attitude_altitude.png").stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "(0.61)" in text and "(2.07)" in text  # the paper's AIBC figures beside ours


def test_hover_bag_gives_ranges_without_a_made_up_estimate(tmp_path):
    tr = run_inprocess(HOVER, "aibc")
    bag = write_bag(tmp_path / "aibc", tr)
    out = tmp_path / "out"
    assert analyze.main([str(bag), "--out", str(out), "--hover-from", "0.5"]) == 0
    m = json.loads((out / "metrics.json").read_text())["variants"]["aibc"]["reference"]
    want = reference_metrics(tr, 0.5)
    assert m["metrics"] == "hover"
    for a in ("roll", "pitch", "yaw", "altitude"):
        assert m[a]["range_true"] == pytest.approx(want[a]["range_true"], abs=1e-9)
        assert "range_measured" not in m[a]  # the bag holds no estimate


def test_refused_reference_messages_are_counted_not_used(tmp_path, step_run):
    bag = write_bag(tmp_path / "aibc", step_run, bad_reference=True)
    out = tmp_path / "out"
    assert analyze.main([str(bag), "--out", str(out), "--hover-from", "0.5"]) == 0
    v = json.loads((out / "metrics.json").read_text())["variants"]["aibc"]
    assert any(REFERENCE_TOPIC in w and "not a finite unit quaternion" in w
               for w in v["warnings"])
    m = v["reference"]
    assert m["metrics"] == "hover" and "settling_time_s" not in m["roll"]  # step refused


def test_bag_without_the_reference_is_refused_naming_it(tmp_path, step_run, capsys):
    bag = write_bag(tmp_path / "aibc", step_run,
                    topics=("/sim/odom", "/control/wrench_demand", "/motors/command"))
    out = tmp_path / "out"
    assert analyze.main([str(bag), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "/control/attitude_altitude_reference" in err and "Traceback" not in err
    assert not out.exists()


def test_a_bag_of_each_stack_in_one_call(tmp_path, step_run, pipeline_bags):
    """A cascade bag (of the five-node pipeline) and a paper-003 bag are analysed together
    (one loader for both), each with the airframe of its kind and its own metrics; a bag
    holding neither the attitude setpoint nor a reference is refused naming both topics,
    nothing written."""
    a = write_bag(tmp_path / "aibc", step_run)
    out = tmp_path / "out"
    assert analyze.main([str(a), str(pipeline_bags[0]), "--out", str(out)]) == 0
    got = json.loads((out / "metrics.json").read_text())
    assert sorted(got["airframe"]) == ["x500", "xpro"]
    v = got["variants"]
    label = pipeline_bags[0].name
    assert "reference" in v["aibc"] and "reference" not in v[label]
    assert "x1_peak_abs_m" in v[label] and "x1_peak_abs_m" not in v["aibc"]
    c = write_bag(tmp_path / "other", step_run, topics=("/sim/odom", "/motors/command"))
    assert analyze.main([str(c), "--out", str(tmp_path / "none")]) == 2
    assert not (tmp_path / "none").exists()
