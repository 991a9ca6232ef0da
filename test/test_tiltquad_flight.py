"""Baseline flight of the tiltquad (paper 001): C_exp's margins on the true linearised loop,
the in-process step flight, and (integration) the pipeline equal to the in-process loop."""

import math
import warnings

import numpy as np
import pytest
import yaml

from quad_control.bench import tune_cexp
from quad_control.config import CONFIG_DIR
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.scenario import load_scenario, scenario_from_dict

SCENARIO = CONFIG_DIR / "experiments" / "tiltquad_step.yaml"
GAINS = yaml.safe_load((CONFIG_DIR / "rate" / "tiltquad_cexp.yaml").read_text())


@pytest.fixture(scope="module")
def tuned():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return tune_cexp.tune()


def test_shipped_gains_are_the_tuned_ones(tuned):
    rc = GAINS["rate_controller"]
    np.testing.assert_allclose(rc["pid.kp"], tuned["kp"], rtol=1e-4)
    np.testing.assert_allclose(rc["pid.ki"], tuned["ki"], rtol=1e-4)
    sc = yaml.safe_load(SCENARIO.read_text())["params"]
    assert sc["rate_controller"]["pid.kp"] == rc["pid.kp"]
    assert sc["rate_controller"]["pid.ki"] == rc["pid.ki"]
    assert sc["sensor_emulator"]["imu.latency"] == 0.008
    assert sc["mixer"] == {"method": "inverse", "effectiveness": "paper001_29"}


def test_margins_of_c_exp_against_the_paper(tuned):
    """Roll meets the paper's crossover and PM (to 1 %); pitch its PM (the crossover is lower:
    the large rotors' lag, 1.91 vs 2.65 Hz); yaw its crossover. The gain margins are larger than
    the paper's on every axis (this plant has less high-frequency lag than the real one)."""
    m = tuned["margins"]
    assert m["roll"]["fc_hz"] == pytest.approx(2.0, rel=0.01)
    assert m["roll"]["pm_deg"] == pytest.approx(37.0, rel=0.01)
    assert m["pitch"]["pm_deg"] == pytest.approx(34.0, rel=0.01)
    assert 1.5 < m["pitch"]["fc_hz"] < 2.65
    assert m["yaw"]["fc_hz"] == pytest.approx(0.28, rel=0.01)
    for ax in ("roll", "pitch", "yaw"):
        assert m[ax]["gm"] >= tune_cexp.PAPER[ax][2]
    assert m["roll"]["gm"] == pytest.approx(6.36, rel=0.02)
    assert m["pitch"]["gm"] == pytest.approx(5.60, rel=0.02)


def test_closed_rate_loop_is_stable(tuned):
    import control

    """No closed-loop pole outside the unit circle (the other axes' rate integrators stay at
    z = 1: uncontrollable from this axis's input)."""
    P = tuned["plant"]
    for i in range(3):
        Pii = tune_cexp._siso(P, i)
        C = tune_cexp.pi(tuned["kp"][i], tuned["ki"][i], P.dt)
        T = control.feedback(C * Pii, 1)
        assert np.abs(T.poles()).max() < 1.0 + 1e-9


def test_tiltquad_flies_the_step_in_process():
    sc = load_scenario(SCENARIO)
    tr = run_inprocess(sc)
    p = tr.position
    assert np.abs(p[tr.t < 1.0]).max() < 0.05        # hover (measured 0.034 m)
    assert p[:, 1].max() < 5.5 and p[:, 2].max() < 2.2  # overshoot (measured 5.28, 2.07)
    end = tr.t > sc.duration - 0.5
    assert np.abs(p[end] - [0.0, 4.0, 2.0]).max() < 0.35  # measured 0.21 (y, still settling)
    assert math.degrees(tr.yaw[-1]) == pytest.approx(30.0, abs=1.5)
    assert np.all(np.isfinite(p))


@pytest.mark.integration
def test_tiltquad_hovers_in_the_pipeline_as_in_process(tmp_path):
    """Lockstep pipeline, 1.5 s (hover, then the step starts at 1 s): bit for bit the
    in-process loop on every logged tick."""
    from quad_control.analysis.bag import load_topics
    from quad_control.analysis.topics import trajectory_from_topics
    from quad_control.config import load_airframe
    from quad_control.ros.pipeline import run_pipeline

    d = yaml.safe_load(SCENARIO.read_text())
    d["duration_s"] = 1.5
    # the lockstep pipeline stalls with imu.latency > 0 (the emulator re-sends the t = 0 sample,
    # the controllers refuse it as not newer): this test runs without the gyro delay
    d["params"]["sensor_emulator"] = {"imu.latency": 0.0}
    sc = scenario_from_dict(d, source="tiltquad_short")
    run = run_pipeline(sc, progress=False, bag=tmp_path / "bag")
    assert set(run.exit_codes.values()) == {0}, run.exit_codes
    ref = run_inprocess(sc)
    topics, _, _ = load_topics(run.bag)
    tr = trajectory_from_topics(topics, load_airframe("tiltquad").thrust_max)
    assert len(tr.t) == len(ref.t) == round(sc.duration * 250) + 1
    np.testing.assert_array_equal(tr.position, ref.position)
    np.testing.assert_array_equal(tr.thrust_cmd, ref.thrust_cmd)
    np.testing.assert_array_equal(tr.q_x, ref.q_x)
    assert np.abs(tr.position[tr.t < 1.0]).max() < 0.05
