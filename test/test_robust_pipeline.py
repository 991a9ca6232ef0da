"""The stored robust rate controller (quad synth-rate) in the five-node ROS pipeline: lockstep
run = in-process loop bit for bit (integration)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "config" / "rate" / "x500_robust.yaml"


@pytest.mark.integration
def test_robust_rate_controller_in_lockstep_pipeline_equals_inprocess(tmp_path):
    from quad_control.analysis.bag import load_topics
    from quad_control.loop.closed_loop import run_inprocess
    from quad_control.loop.scenario import scenario_from_dict
    from quad_control.nodes import convert
    from quad_control.ros.pipeline import run_pipeline

    sc = scenario_from_dict({
        "name": "robust_short_step", "duration_s": 1.2, "airframe": "x500",
        "setpoints": [{"t_s": 0.0}, {"t_s": 0.4, "position_m": [0.0, 1.0, 0.5],
                                     "yaw_deg": 10.0}],
        "params": {"rate_controller": {"type": "statespace",
                                       "statespace.design": str(DESIGN)}}},
        source="robust_short_step")
    run = run_pipeline(sc, progress=False, bag=tmp_path / "bag")
    ref = run_inprocess(sc)
    topics, _, _ = load_topics(run.bag)
    motors = sorted(topics["/motors/command"], key=lambda m: convert.seconds(m.header.stamp))
    assert len(motors) == len(ref.t) == round(sc.duration * 250) + 1
    np.testing.assert_array_equal(np.array([m.effort for m in motors]), ref.thrust_cmd)
    wr = sorted(topics["/control/wrench_demand"], key=lambda m: convert.seconds(m.header.stamp))
    tau = np.array([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for m in wr])
    np.testing.assert_array_equal(tau, np.asarray(ref.demand)[:, 1:4])
    assert np.abs(tau).max() > 1e-3                     # the controller did act
