"""Shipped AW designs (config/aw/*.yaml), checked a posteriori without solving,
the fingerprint refusal and the runtime filter (17)-(18)."""

import dataclasses
import functools

import numpy as np
import pytest

from quad_control.aw.augmented import build_augmented, simulate
from quad_control.aw.design_io import AW_DIR, check_match, filter_for_node, load_design
from quad_control.aw.filter import LmiAntiWindup
from quad_control.aw.linearize import linearize
from quad_control.aw.synthesis import PAPER_VERTICES, offdiag_ratio
from quad_control.config import CONFIG_DIR
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import load_scenario
from quad_sim.validation import InputError

#: shipped design -> (scenario, variant) it was made for: over the rate PID and over C_RP
SHIPPED = {"position": ("paper000_step", "baseline"), "yaw": ("paper000_step", "baseline"),
           "equal": ("paper000_step", "baseline"),
           "x500_c_rp_position": ("paper000_step", "c_rp"),
           "x500_c_rp_yaw": ("paper000_step", "c_rp")}
DESIGNS = tuple(SHIPPED)
N_SIM = 3000  # 12 s at t_s = 4 ms
#: decentralisation tolerance: the largest cross-subsystem gain over the own-channel gain
OFFDIAG_TOL = 1e-3


@pytest.fixture(scope="module")
def config():
    return build_config(load_scenario(CONFIG_DIR / "experiments" / "paper000_step.yaml"))


@functools.cache
def _made_for(name):
    """(configuration, linear model) of the scenario and variant a shipped design is for."""
    scenario, variant = SHIPPED[name]
    cfg = build_config(load_scenario(CONFIG_DIR / "experiments" / f"{scenario}.yaml"), variant)
    return cfg, linearize(cfg)


def _design(name, config=None):
    path = AW_DIR / f"{name}.yaml"
    if not path.is_file():
        pytest.fail(f"shipped design {path} missing: run `quad synth-aw` (see aw/README.md)")
    return load_design(path, _made_for(name)[0] if config is None else config)


def _certificate(name):
    """A shipped design, its augmented system, and its Q and state scale (xi = S xi~)."""
    d = _design(name)
    aug = build_augmented(_made_for(name)[1], eps=float(d.get("eps", 0.002)))
    return d, aug, np.asarray(d["Q_scaled"], float), np.asarray(d["state_scale"], float)


@pytest.mark.parametrize("name", DESIGNS)
def test_ellipsoid_contains_vertices(name):
    d, aug, Qs, S = _certificate(name)
    assert np.linalg.eigvalsh(0.5 * (Qs + Qs.T)).min() > 0
    verts = np.asarray(d["vertices"], float)
    if SHIPPED[name][0] == "paper000_step":
        assert len(verts) == len(PAPER_VERTICES) and np.allclose(verts, PAPER_VERTICES)
    for r in verts:
        xi = aug.vertex_state(r) / S
        assert xi @ np.linalg.solve(Qs, xi) <= 1.0 + 1e-6


@pytest.mark.parametrize("name", DESIGNS)
def test_saturated_linear_loop_converges_and_l2_bound(name):
    d, aug, Qs, S = _certificate(name)
    Pinv = np.linalg.inv(Qs)
    W = np.asarray(d["weights"], float)
    D_bar = d["D_aw"][:-4]
    for r in np.asarray(d["vertices"], float):
        xi, ze, q = simulate(aug, aug.vertex_state(r), N_SIM, d["B_aw"], D_bar)
        assert np.abs(q).max() > 0  # the vertex step does saturate
        xs = xi / S
        V = np.einsum("ki,ij,kj->k", xs, Pinv, xs)
        assert V[0] <= 1.0 + 1e-6
        assert np.all(np.diff(V) <= 1e-9 * V[0])  # V decreases along the saturated trajectory
        assert V[-1] < 1e-3 * V[0]
        J = float(np.sum((ze * W) ** 2))
        assert J <= float(d["gamma"])  # (27)


@pytest.mark.parametrize("name", DESIGNS)
def test_filter_is_decentralised(name):
    """Where the loop keeps the subsystems apart, so does the filter (the x500's C_RP is
    block-diagonal by axis); where it couples them (the tiltquad) the check is vacuous."""
    d = _design(name)
    aug = build_augmented(_made_for(name)[1])
    assert offdiag_ratio(d["B_aw"], d["D_aw"][:-4], aug) < OFFDIAG_TOL
    assert np.all(d["D_aw"][-4:] == 0)


def test_fingerprint_mismatch_is_refused(config):
    d = load_design("position")
    heavier = dataclasses.replace(config, airframe=dataclasses.replace(
        config.airframe, mass=config.airframe.mass * 1.1))
    with pytest.raises(InputError, match="mass_kg"):
        check_match(d, heavier, "position")
    params = dict(config.node_params["cascade_controller"])
    params["kp_pos"] = [2.0, 2.0, 2.0]
    with pytest.raises(InputError, match="kp_pos"):
        filter_for_node("position", "cascade_controller", params)
    rp = dict(config.node_params["rate_controller"])
    rp["pid.kp"] = [0.4, 0.4, 0.25]
    with pytest.raises(InputError, match="rate_pid"):
        filter_for_node("position", "rate_controller", rp)
    # the matching configuration is accepted by both nodes
    for node in ("cascade_controller", "rate_controller"):
        assert isinstance(filter_for_node("position", node, config.node_params[node]),
                          LmiAntiWindup)


def test_runtime_filter_semantics():
    rng = np.random.default_rng(3)
    B = rng.normal(size=(4, 4))
    D = rng.normal(size=(12, 4))
    f = LmiAntiWindup(B, D)
    assert np.all(f.output() == 0)  # x_aw(0) = 0
    q1, q2 = rng.normal(size=4), rng.normal(size=4)
    vpos, vatt = f.update(q1)  # v_x = D_bar q_X of the same sample (17)
    assert np.allclose(np.concatenate([vpos, vatt]), D @ q1)
    assert np.allclose(f.output(), B @ q1)  # v_y = x_aw, one sample late
    f.update(q2)
    assert np.allclose(f.output(), B @ q2)  # x_aw+ = B_aw q_X: no memory of q1
    f.reset()
    assert np.all(f.output() == 0)
    # no saturation (q_X = 0): the filter is silent
    f.update(np.zeros(4))
    assert np.all(f.output() == 0)


@pytest.fixture(scope="module")
def short_step():
    """A 3 s version of the paper-000 step (x2 = 4 m, x3 = 2 m, yaw 30 deg at t = 0.5 s)."""
    from quad_control.analysis.metrics import trajectory_metrics
    from quad_control.loop.closed_loop import run_inprocess
    from quad_control.loop.scenario import scenario_from_dict

    sc = scenario_from_dict({"duration_s": 3.0, "setpoints": [
        {"t_s": 0.0}, {"t_s": 0.5, "position_m": [0.0, 4.0, 2.0], "yaw_deg": 30.0}]})
    return {v: trajectory_metrics(run_inprocess(sc, v)) for v in ("baseline", "aw_position")}


def test_inprocess_aw_position_lowers_x1_peak(short_step):
    """Paper 000, Section 4: position priority cuts the x1 cross-axis peak (paper: >= 3x) and
    the x2 overshoot (paper: 11 % vs 19 %). Measured on this 3 s run (cascade gains of
    config/cascade_controller.yaml, kp_pos 1.1): x1 0.306 -> 0.059 m, x2 overshoot
    18.8 -> 12.7 %."""
    b, a = short_step["baseline"], short_step["aw_position"]
    assert b["saturation_fraction"] > 0.05  # the step saturates the rotors
    assert a["x1_peak_abs_m"] * 3.0 < b["x1_peak_abs_m"]
    assert a["x2_overshoot_pct"] < b["x2_overshoot_pct"] - 3.0
    assert a["saturation_fraction"] < b["saturation_fraction"]


def test_montecarlo_perturbs_the_plant_only(config):
    from quad_control.tools.studies import perturbed_airframe

    af = config.airframe
    plant, _ = perturbed_airframe(af, np.random.default_rng(1), per_rotor=True)
    assert 0.85 <= plant.mass / af.mass <= 1.15
    assert np.all(np.abs(np.diag(plant.inertia) / np.diag(af.inertia) - 1) <= 0.2 + 1e-12)
    assert np.all(np.abs(plant.thrust_max / af.thrust_max - 1) <= 0.1 + 1e-12)
    cfg = dataclasses.replace(config, plant_airframe=plant)
    check_match(load_design("position"), cfg)  # the controller side is nominal: accepted


def test_inprocess_aw_position_removes_lateral_motion_at_150deg_yaw():
    """Paper 000, Section 4 (Fig. 7): 150 deg yaw step at hover; position priority removes most
    of the lateral motion (paper: >= 3x). Measured on this 3.5 s run: x1 0.161 -> 0.002 m,
    x2 0.066 -> 0.002 m, x3 1.23 -> 0.008 m."""
    from quad_control.analysis.metrics import trajectory_metrics
    from quad_control.loop.closed_loop import run_inprocess
    from quad_control.loop.scenario import scenario_from_dict

    sc = scenario_from_dict({"duration_s": 3.5, "setpoints": [
        {"t_s": 0.0}, {"t_s": 0.5, "yaw_deg": 150.0}]})
    m = {v: trajectory_metrics(run_inprocess(sc, v)) for v in ("baseline", "aw_position")}
    lateral = {v: max(m[v]["x1_peak_abs_m"], m[v]["x2_peak_abs_m"]) for v in m}
    assert lateral["baseline"] > 0.1
    assert lateral["aw_position"] * 3.0 < lateral["baseline"]
    assert m["aw_position"]["axes"]["x3"]["peak_abs_error"] * 3.0 < \
        m["baseline"]["axes"]["x3"]["peak_abs_error"]
