"""Paper 000's AW over any linear rate controller: the state-space controller's correction and
design lookup, the linearisation with C_RP and the tiltquad's mixer table, the structure of
the LMI's Q found from the loop's couplings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_control.aw.augmented import build_augmented, components
from quad_control.aw.linearize import linearize, simulate_linear
from quad_control.aw.synthesis import q_blocks
from quad_control.blocks import DiscreteStateSpace
from quad_control.config import CONFIG_DIR, load_airframe
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import load_scenario, scenario_from_dict
from quad_control.rate import make_rate_controller
from quad_control.rate.statespace import (
    RATE_DIR,
    design_fingerprint,
    load_design,
    resolve_design,
    save_design,
)
from quad_sim.validation import InputError

STEP = [0.05, 0.05, 0.05, 2.0]  # m, m, m, deg: small enough that nothing saturates
TILTQUAD = {"mixer": {"method": "inverse", "effectiveness": "paper001_29"},
            "rate_controller": {"pid.kp": [0.40662, 0.93448, 0.10499],
                                "pid.ki": [1.7671, 1.1238, 0.093528],
                                "pid.kd": [0.0, 0.0, 0.0]},
            "cascade_controller": {"kp_att": [3.0, 3.0, 0.4]},
            "sensor_emulator": {"imu.latency": 0.008}}


def _step(airframe: str, stepped: bool = True):
    sp = [{"t_s": 0.0}] + ([{"t_s": 0.5, "position_m": STEP[:3], "yaw_deg": STEP[3]}]
                           if stepped else [])
    d = {"duration_s": 4.0, "airframe": airframe, "setpoints": sp}
    if airframe == "tiltquad":
        d["params"] = TILTQUAD
    return scenario_from_dict(d)


def test_design_names_resolve_per_airframe(tmp_path, monkeypatch):
    assert resolve_design("robust", "x500") == RATE_DIR / "x500_robust.yaml"
    assert resolve_design("tiltquad_robust") == RATE_DIR / "tiltquad_robust.yaml"
    monkeypatch.chdir(tmp_path)  # a path relative to the package root works from anywhere
    assert resolve_design("config/rate/x500_robust.yaml").resolve() == \
        (RATE_DIR / "x500_robust.yaml").resolve()
    with pytest.raises(InputError, match=r"no such file 'nothing'.*tried"):
        resolve_design("nothing", "x500")


def test_statespace_controller_takes_the_aw_correction():
    ctrl = make_rate_controller("statespace", {"design": "robust"}, 0.004,
                                airframe=load_airframe("x500"), needs_injection=True,
                                needs_linear_model=True)
    ctrl.update(np.array([0.2, -0.1, 0.05]), np.zeros(3), 0.004)
    before = ctrl.state
    v = np.linspace(-1e-3, 1e-3, before.size)
    ctrl.inject(v)
    assert np.array_equal(ctrl.state, before + v)
    with pytest.raises(InputError, match="AW correction of 3 states"):
        ctrl.inject(np.zeros(3))


def test_design_fingerprint_tells_systems_apart():
    a, _ = load_design("robust", "x500")
    b, _ = load_design("robust", "tiltquad")
    assert design_fingerprint(a) == design_fingerprint(load_design(
        CONFIG_DIR / "rate" / "x500_robust.yaml")[0])
    assert design_fingerprint(a) != design_fingerprint(b)


@pytest.mark.parametrize("airframe, variant, tol", [
    # measured (max error over the run / step): x500 C_RP 1.6, 1.5, 9.9, 1.4 %;
    # tiltquad C_exp 2.4, 4.3, 0.2, 1.5 %; tiltquad C_RP 1.4, 2.9, 0.3, 1.2 %
    ("x500", "c_rp", [0.03, 0.03, 0.12, 0.03]),
    ("tiltquad", "baseline", [0.04, 0.06, 0.01, 0.03]),
    ("tiltquad", "c_rp", [0.03, 0.05, 0.01, 0.03]),
])
def test_linear_model_matches_the_nonlinear_loop(airframe, variant, tol):
    """The linear model (rate controller's own model composed, the mixer's allocation about
    hover) against the nonlinear in-process loop for a small step. The tiltquad's simulated
    vehicle differs from its nominal airframe (crooked rotors, CG offset) and drifts from the
    start, so its response is taken as the stepped run minus the unstepped one."""
    sc = _step(airframe)
    tr = run_inprocess(sc, variant)
    assert not tr.saturated.any()
    nl = np.column_stack([tr.position, tr.yaw])
    if airframe == "tiltquad":
        tr0 = run_inprocess(_step(airframe, stepped=False), variant)
        nl = nl - np.column_stack([tr0.position, tr0.yaw])
    model = linearize(build_config(sc, variant))
    w = np.array([*STEP[:3], math.radians(STEP[3])])
    lin = simulate_linear(model, lambda k: w if tr.t[k] >= 0.5 - 1e-9 else np.zeros(4),
                          len(tr.t), saturate=False)
    err = np.abs(lin["z"] - nl).max(axis=0) / np.abs(w)
    assert np.all(err < tol), err


def test_the_tiltquads_mixer_table_is_the_saturation_model():
    m = linearize(build_config(_step("tiltquad"), "c_rp"))
    assert m.X.shape == (4, 6) and m.T.shape == (6, 4) and m.n_r == 21
    # (29) is normalised so that the diagonal of X T is one; its couplings stay
    assert np.allclose(np.diag(m.M), 1.0) and np.abs(m.M - np.eye(4)).max() > 0.05
    y = np.array([40.0, 0.0, 0.0, 0.0])  # a thrust demand beyond what the large rotors have left
    phi, q = m.saturate(y)
    assert np.all(m.lower <= m.T @ y - phi + 1e-12) and np.all(m.T @ y - phi <= m.upper + 1e-12)
    assert np.allclose(q, m.X @ phi) and abs(q[0]) > 0


@pytest.mark.parametrize("airframe, variant, parts", [
    ("x500", "baseline", [("altitude", 12), ("x2_roll", 20), ("x1_pitch", 20), ("yaw", 12)]),
    ("x500", "c_rp", [("altitude", 12), ("x2_roll", 28), ("x1_pitch", 28), ("yaw", 20)]),
    ("tiltquad", "c_rp", [("altitude", 12), ("x2_roll+x1_pitch+yaw", 82)]),
])
def test_q_blocks_follow_the_loops_couplings(airframe, variant, parts):
    """The x500's per-axis C_RP keeps the four subsystems apart (exact zeros between axes);
    the tiltquad's C_RP and mixer table couple roll, pitch and yaw."""
    aug = build_augmented(linearize(build_config(_step(airframe), variant)))
    found = [(name, len(idx)) for name, idx in components(aug)]
    assert found == parts
    assert sorted(i for b in q_blocks("block", aug) for i in b) == list(range(aug.n))
    if len(parts) < 4:
        with pytest.raises(ValueError, match=r"x2_roll and x1_pitch and yaw.*one block"):
            q_blocks("altitude/x2_roll/x1_pitch/yaw", aug)


def test_the_paper001_scenarios_fly_the_built_in_c_rp():
    for name in ("paper001_hover", "paper001_hover_x500"):
        sc = load_scenario(name)
        cfg = build_config(sc, "c_rp")
        assert cfg.rate_type == "statespace"
        assert resolve_design(cfg.rate_params["design"], cfg.airframe.name) == \
            RATE_DIR / f"{cfg.airframe.name}_robust.yaml"


# ----------------------------------------------------------------------------- topic level
def _saturating_step(airframe: str, variant_params: dict, duration: float = 2.0):
    """Paper 000's step (twice it on the tiltquad) cut short: it saturates from t = 0.5 s."""
    big = 2.0 if airframe == "tiltquad" else 1.0
    d = {"name": f"{airframe}_short_step", "duration_s": duration, "airframe": airframe,
         "setpoints": [{"t_s": 0.0}, {"t_s": 0.5, "position_m": [0.0, 4.0 * big, 2.0 * big],
                                      "yaw_deg": 30.0}],
         "params": {**(TILTQUAD if airframe == "tiltquad" else {})}}
    for node, p in variant_params.items():
        d["params"][node] = {**d["params"].get(node, {}), **p}
    return scenario_from_dict(d, source=d["name"])


C_RP_AW = {"rate_controller": {"type": "statespace", "statespace.design": "robust",
                               "aw_design": "c_rp_position"},
           "cascade_controller": {"aw_design": "c_rp_position"}}


@pytest.mark.integration
@pytest.mark.parametrize("airframe", ["x500"])
def test_c_rp_with_aw_in_lockstep_pipeline_equals_inprocess(tmp_path, airframe):
    """The whole chain (cascade + AW filter over C_RP + mixer) through the five nodes in
    lockstep: every rotor command and torque demand equal to the in-process loop's, bit for
    bit, while the rotors saturate and the filter acts."""
    from quad_control.analysis.bag import load_topics
    from quad_control.nodes import convert
    from quad_control.ros.pipeline import run_pipeline

    sc = _saturating_step(airframe, C_RP_AW)
    run = run_pipeline(sc, progress=False, bag=tmp_path / "bag")
    ref = run_inprocess(sc)
    assert ref.saturated.any()
    topics, _, _ = load_topics(run.bag)
    motors = sorted(topics["/motors/command"], key=lambda m: convert.seconds(m.header.stamp))
    assert len(motors) == len(ref.t) == round(sc.duration * 250) + 1
    np.testing.assert_array_equal(np.array([m.effort for m in motors]), ref.thrust_cmd)
    wr = sorted(topics["/control/wrench_demand"], key=lambda m: convert.seconds(m.header.stamp))
    tau = np.array([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for m in wr])
    np.testing.assert_array_equal(tau, np.asarray(ref.demand)[:, 1:4])
    # the filter acted: the same step without it demands other torques
    plain = run_inprocess(_saturating_step(airframe, {"rate_controller": {
        "type": "statespace", "statespace.design": "robust"}}))
    assert np.abs(np.asarray(plain.demand)[:, 1:4] - tau).max() > 1e-3


@pytest.mark.integration
def test_nodes_refuse_an_aw_design_made_for_another_controller_airframe_or_rate(tmp_path):
    """The rate node checks an AW design against its own controller (the state-space design's
    system, the PID's gains), airframe and sample time at start-up (exit code 2, the field
    named) and at a runtime parameter change (refused, the design stays)."""
    from quad_control.ros import RosGraph

    c_rp = {"type": "statespace", "statespace.design": "robust"}
    cases = [  # (node, its parameters, what the refusal names)
        ("rate_controller", {"aw_design": "c_rp_position"}, "rate_type"),     # the PID
        ("rate_controller", {**c_rp, "aw_design": "position"}, "rate_type"),  # a PID's design
        ("rate_controller", {"type": "statespace", "statespace.design": "tiltquad_robust",
                             "aw_design": str(CONFIG_DIR / "aw" / "x500_c_rp_position.yaml"),
                             "airframe": "tiltquad"}, "airframe"),
        ("cascade_controller", {"aw_design": "c_rp_position", "rate_hz": 125.0},
         "sample time"),
    ]
    with RosGraph() as g:
        for node, params, named in cases:
            p = g.start(node, params=params)
            p.popen.wait(60)
            log = p.log_text()
            assert p.returncode == 2, (params, log[-800:])
            assert named in log and "aw design" in log, log[-800:]
        # a runtime change to another system is refused; the one made for it is kept
        other = tmp_path / "x500_other.yaml"
        sys_, _ = load_design("robust", "x500")
        save_design(other, DiscreteStateSpace(sys_.A, sys_.B, sys_.C, 1.01 * sys_.D, sys_.dt),
                    "x500")
        g.start("rate_controller", params={**c_rp, "aw_design": "c_rp_position"})
        res = g.set_parameters("rate_controller", {"statespace.design": str(other)})
        assert not res[0].successful and "rate_design" in res[0].reason, res[0].reason
        res = g.set_parameters("rate_controller", {"statespace.design": "x500_robust"})
        assert res[0].successful, res[0].reason


def test_the_chain_reproduction_names_a_design_that_is_not_shipped():
    """`quad reproduce chain` flies what it can and names the AW design a variant lacks."""
    from quad_control.tools.reproduce import missing_aw_designs

    sc = load_scenario(CONFIG_DIR / "experiments" / "paper000_step.yaml")
    assert missing_aw_designs(sc, ("baseline", "c_rp", "c_rp_aw_position", "aw_yaw")) == {}
    sc = scenario_from_dict({"duration_s": 1.0, "airframe": "x500", "setpoints": [{"t_s": 0.0}],
                             "variants": {
        "aw_missing": {"params": {"cascade_controller": {"aw_design": "no_such_design"},
                                  "rate_controller": {"aw_design": "no_such_design"}}}}})
    assert missing_aw_designs(sc, ("baseline", "aw_missing")) == {"aw_missing": "no_such_design"}
