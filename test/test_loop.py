"""In-process closed loop on the paper-000 step, scenarios and the experiment CLI."""

import json

import numpy as np
import pytest

from quad_control.analysis.metrics import step_metrics, trajectory_metrics
from quad_control.config import CONFIG_DIR
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.scenario import load_scenario, scenario_from_dict
from quad_sim.validation import InputError

STEP = CONFIG_DIR / "experiments" / "paper000_step.yaml"


@pytest.fixture(scope="module")
def baseline():
    return run_inprocess(load_scenario(STEP), "baseline")


def test_baseline_shows_the_papers_directionality_problem(baseline):
    m = trajectory_metrics(baseline)
    assert m["saturation_fraction"] > 0.05  # rotors hit their bounds
    assert m["x1_peak_abs_m"] >= 0.10  # paper: above 20 cm
    assert m["x2_overshoot_pct"] > 10.0  # paper: 19 %
    # and it still converges
    np.testing.assert_allclose(baseline.position[-1], [0, 4, 2], atol=0.05)
    assert abs(baseline.yaw[-1] - np.radians(30)) < np.radians(1)


IDEAL_SENSORS = {"sensor_emulator": {
    "mocap.position_noise_std": 0.0, "mocap.attitude_noise_std": 0.0,
    "mocap.dropout_probability": 0.0, "mocap.latency": 0.0,
    "imu.gyro_noise_std": 0.0, "imu.accel_noise_std": 0.0}}


@pytest.mark.parametrize("yaw_deg, sensors, x1_bound", [
    (0.0, IDEAL_SENSORS, 1e-12), (2.0, IDEAL_SENSORS, 5e-3), (2.0, None, 5e-3)])
def test_small_step_does_not_saturate(yaw_deg, sensors, x1_bound):
    """Unsaturated: no cross coupling without yaw (ideal sensors); with a yaw step only the
    small kinematic coupling of a rotating tilted body remains, and sensor noise adds < 1 mm."""
    sc = scenario_from_dict({"duration_s": 6.0, "setpoints": [
        {"t_s": 0.0}, {"t_s": 1.0, "position_m": [0.0, 0.1, 0.05], "yaw_deg": yaw_deg}]})
    m = trajectory_metrics(run_inprocess(sc, overrides=sensors))
    assert m["saturation_fraction"] == 0.0
    assert m["x1_peak_abs_m"] < x1_bound
    assert m["x2_overshoot_pct"] < 15.0


def test_deterministic(baseline):
    again = run_inprocess(load_scenario(STEP), "baseline")
    np.testing.assert_array_equal(again.position, baseline.position)
    np.testing.assert_array_equal(again.thrust_cmd, baseline.thrust_cmd)


def test_thrust_commands_stay_in_bounds(baseline):
    assert np.all(baseline.thrust_cmd >= 0) and np.all(baseline.thrust_cmd <= baseline.thrust_max)


def test_step_metrics_closed_form():
    t = np.linspace(0, 10, 1001)
    y = np.where(t < 1, 0.0, 1 - np.exp(-(t - 1)))
    sp = np.where(t < 1, 0.0, 1.0)
    m = step_metrics(t, y, sp, 1.0)
    assert m["overshoot_pct"] == 0.0
    assert m["settling_time_s"] == pytest.approx(-np.log(0.02), abs=0.011)
    assert m["rise_time_s"] == pytest.approx(np.log(0.9 / 0.1), abs=0.011)


@pytest.mark.parametrize("data, words", [
    ({"duration_s": 5, "setpoints": [{"t_s": 0}], "colour": 1}, ["unknown key", "colour"]),
    ({"duration_s": float("nan"), "setpoints": [{"t_s": 0}]}, ["duration_s", "nan"]),
    ({"duration_s": 5, "setpoints": [{"t_s": 0, "position_m": [0, 1e9, 0]}]},
     ["setpoints[0].position_m[1]", "1000000000.0", "[-1000.0, 1000.0]"]),
    ({"duration_s": 5, "setpoints": [{"t_s": 1}]}, ["t_s is 1.0, must be 0"]),
    ({"duration_s": 5}, ["give either 'setpoints'", "or 'references'", "not neither"]),
    ({"duration_s": 5, "setpoints": [{"t_s": 0}], "seed": True}, ["seed True"]),
])
def test_bad_scenarios_refused(data, words):
    with pytest.raises(InputError) as err:
        scenario_from_dict(data, source="s.yaml")
    for w in words:
        assert w in str(err.value)


def test_unknown_variant_and_override_refused():
    sc = load_scenario(STEP)
    with pytest.raises(InputError, match="variant"):
        run_inprocess(sc, "no_such_variant")
    with pytest.raises(InputError, match="unknown parameter"):
        run_inprocess(sc, overrides={"rate_controller": {"pid.kq": [1, 1, 1]}})


@pytest.mark.parametrize("node, key, field", [
    ("dynamics_sim", "duration_s", "duration_s"),
    ("sensor_emulator", "imu.seed", "seed"),
    ("cascade_controller", "setpoints", "setpoints"),
    ("mixer", "sync", "dynamics_sim.mode"),
])
def test_scenario_params_that_the_scenario_sets_are_refused(node, key, field):
    """They would be silently overwritten: the error names the scenario field to use."""
    import dataclasses

    from quad_control.loop.configuration import node_parameters

    sc = dataclasses.replace(load_scenario(STEP), params={node: {key: 1.0}})
    with pytest.raises(InputError, match=rf"params\.{node}\.{key}: set by the scenario "
                                         rf"\({field}\)"):
        node_parameters(sc)


def test_realtime_scenario_switches_every_chain_node_to_latest():
    from quad_control.loop.configuration import SYNC_NODES, node_parameters

    rt_sc = load_scenario(CONFIG_DIR / "experiments" / "realtime_step.yaml")
    for variant in ("baseline", "aibc"):  # the nodes of either stack's graph
        rt = node_parameters(rt_sc, variant)
        assert rt["dynamics_sim"]["mode"] == "realtime"
        assert {rt[n]["sync"] for n in SYNC_NODES if n in rt} == {"latest"}
        lock = node_parameters(load_scenario(STEP), variant)
        assert {lock[n]["sync"] for n in SYNC_NODES if n in lock} == {"lockstep"}


def test_experiment_cli_writes_report(tmp_path):
    from quad_control.cli import main

    out = tmp_path / "rep"
    assert main(["experiment", str(STEP), "--inprocess", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    b = m["variants"]["baseline"]
    for key in ("x1_peak_abs_m", "x2_overshoot_pct", "x3_overshoot_pct", "yaw_overshoot_pct",
                "settling_time_s", "saturation_fraction"):
        assert key in b
    assert set(b["settling_time_s"]) == {"x1", "x2", "x3", "yaw"}
    assert (out / "position_yaw.png").stat().st_size > 10_000
    assert (out / "thrusts_baseline.png").stat().st_size > 10_000


def test_experiment_cli_bad_scenario_exits_nonzero(tmp_path, capsys):
    from quad_control.cli import main

    assert main(["experiment", str(tmp_path / "missing.yaml"), "--inprocess"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_scenario_params_may_not_contradict_the_variant():
    import dataclasses

    from quad_control.loop.configuration import node_parameters

    sc = dataclasses.replace(load_scenario(STEP), params={"mixer": {"method": "inverse"}})
    with pytest.raises(InputError, match=r"params.mixer.method: 'inverse' contradicts variant "
                                         r"'sequential_mixer'"):
        node_parameters(sc, "sequential_mixer")
    assert node_parameters(sc, "baseline")["mixer"]["method"] == "inverse"
