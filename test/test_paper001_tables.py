"""Paper 001, Tables 2-3 and Fig. 13: the loop analysis of :mod:`quad_control.robust.figures`,
``quad synth-rate --plot-gains / --loop``, and a shortened disturbance test in process
(C_RP lowers the pitch attitude-error std). The full tables are the experiments'
(``config/experiments/paper001_*.yaml``, README's paper-001 section)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quad_control.analysis.metrics import attitude_errors, attitude_metrics
from quad_control.cli import main
from quad_control.config import CONFIG_DIR
from quad_control.loop.gusts import gust_samples
from quad_control.loop.scenario import load_scenario, scenario_from_dict
from quad_control.robust import design, figures, problem

DESIGN = CONFIG_DIR / "rate" / "tiltquad_robust.yaml"


@pytest.fixture(scope="module")
def tq():
    prob = problem.load_problem("tiltquad")
    C, _ = design.load(DESIGN, prob)
    return prob, C


def test_gust_torque_psd_integrates_to_the_variance_and_matches_samples():
    std, corr, hold = np.array([0.036, 0.032, 0.005]), 0.5, 0.02
    f = np.logspace(-4, 4, 40000)
    psd = figures.gust_torque_psd(f, std, corr, hold)
    var = np.sum(0.5 * (psd[1:] + psd[:-1]) * np.diff(f)[:, None], axis=0)
    assert var == pytest.approx(std**2, rel=0.02)
    # the held sequence's low-frequency level: the PSD at DC against the sample spectrum
    x = gust_samples(2**16, hold, corr, std[:1], seed=3)[:, 0]
    seg = x.reshape(64, -1)
    spec = np.mean(np.abs(np.fft.rfft(seg - seg.mean(1, keepdims=True), axis=1))**2, axis=0)
    spec *= 2 * hold / seg.shape[1]                        # one-sided [(N m)^2/Hz]
    fk = np.fft.rfftfreq(seg.shape[1], hold)
    band = (fk > 0.05) & (fk < 0.2)
    model = figures.gust_torque_psd(fk[band], std[:1], corr, hold)[:, 0]
    assert np.mean(spec[band]) == pytest.approx(np.mean(model), rel=0.15)


def test_attitude_loop_low_frequency_closed_form(tq):
    """At low frequency the PI rate loop inside the P attitude loop gives
    |e / d| -> 2 pi f / (ki kp_att) per axis (the plant drops out): checks the loop algebra
    and the rigid-body disturbance path against the true linearised plant."""
    prob, C = tq
    ki = np.asarray(prob.rate_params["pid.ki"], float)
    kp_att = np.array([3.0, 3.0, 0.4])
    f = np.array([1e-3, 2e-3])
    lp = figures.attitude_loop(prob, prob.C_exp, kp_att, f)
    assert lp["stable"]
    for i in range(3):
        want = 2 * np.pi * f / (ki[i] * kp_att[i])
        assert np.abs(lp["torque"][:, i, i]) == pytest.approx(want, rel=0.03)
        # the setpoint passes at DC only through the loop's lag: e / r -> 0
        assert abs(lp["setpoint"][0, i, i]) < 0.05
    # C_RP's loop is stable too, and the rate response to a torque vanishes at DC
    lr = figures.attitude_loop(prob, C, kp_att, f)
    assert lr["stable"] and np.all(np.abs(lr["rate"][0]) < 1e-2)


def test_shortfall_figures_and_gain_plot(tq, tmp_path):
    prob, C = tq
    sc = {"torque_std_nm": [0.036, 0.032, 0.005], "correlation_s": 0.5, "hold_s": 0.02}
    res = figures.shortfall(prob, C, [3.0, 3.0, 0.4], sc, 0.003, n=800)
    for a in figures.AXES:
        for k in ("C_exp", "C_rp"):
            r = res[k][a]
            assert 0 < r["gust_std_deg"] < 20 and 0 < r["noise_std_deg"] < 1
            assert 0 < r["f50_hz"] < r["f90_hz"] < 0.5 / prob.dt
    # pitch: C_RP's larger low-frequency gain (Fig. 13) lowers the gust error
    assert res["ratio"]["pitch"]["gust"] < 0.8
    assert "pitch" in figures.shortfall_text(res)
    out = figures.plot_gains(prob, C, tmp_path / "g.png")
    assert out.stat().st_size > 10_000
    g = figures.controller_gains(prob, C, [0.01, 1.0])
    assert np.all(np.abs(g["C_exp"][:, 0, 1]) == 0)        # C_exp is diagonal, C_RP is not
    assert np.all(np.abs(g["C_rp"][:, 0, 1]) > 0)


def test_synth_rate_plot_and_loop_cli(tmp_path, capsys):
    fig = tmp_path / "gains.svg"
    assert main(["synth-rate", "--airframe", "tiltquad", "--plot-gains", str(fig)]) == 0
    assert fig.read_text().lstrip().startswith("<?xml")
    capsys.readouterr()
    # refusals: exit 2, a message, nothing written
    bad = tmp_path / "x.txt"
    assert main(["synth-rate", "--airframe", "tiltquad", "--plot-gains", str(bad)]) == 2
    assert "--plot-gains" in capsys.readouterr().err and not bad.exists()
    assert main(["synth-rate", "--plot-loop", str(tmp_path / "l.png")]) == 2
    assert "--loop" in capsys.readouterr().err
    assert main(["synth-rate", "--airframe", "x500", "--loop",
                 str(CONFIG_DIR / "experiments" / "paper001_hover.yaml")]) == 2
    assert "tiltquad" in capsys.readouterr().err
    assert main(["synth-rate", "--airframe", "tiltquad", "--design",
                 str(tmp_path / "none.yaml"), "--plot-gains", str(tmp_path / "n.png")]) == 2
    assert "none.yaml" in capsys.readouterr().err and not (tmp_path / "n.png").exists()


def test_c_rp_lowers_the_pitch_error_of_the_disturbance_test():
    """Table 3, pitch, in process: a shortened copy of paper001_disturbance.yaml (the pitch
    pulse of tau_max / 3 only, 2.5 s). The full test gives -43 %; the paper -56 %."""
    from quad_control.loop.closed_loop import run_inprocess

    full = load_scenario(CONFIG_DIR / "experiments" / "paper001_disturbance.yaml")
    pitch = [d for d in full.disturbances if abs(d.torque[1]) > 0]
    assert len(pitch) == 1 and pitch[0].torque[1] == pytest.approx(6.891 / 3, rel=1e-3)
    sc = scenario_from_dict({
        "name": "paper001_disturbance_pitch", "duration_s": 2.5, "physics_rate_hz": 1000.0,
        "airframe": "tiltquad", "seed": 0,
        "initial": {"position_m": [0.0, 0.0, 0.0], "yaw_deg": 0.0},
        "setpoints": [{"t_s": 0.0, "position_m": [0.0, 0.0, 0.0], "yaw_deg": 0.0}],
        "disturbances": [{"t_start_s": 0.5, "t_end_s": 1.0,
                          "torque_nm": [0.0, float(pitch[0].torque[1]), 0.0]}],
        "variants": {"c_exp": {"params": {}},
                     "c_rp_file": {"params": {"rate_controller": {
                         "type": "statespace", "statespace.design": str(DESIGN)}}}},
        "params": full.params})
    std = {}
    for v in ("c_exp", "c_rp_file"):
        tr = run_inprocess(sc, v)
        _, att = attitude_errors(tr, tr.stamp)
        std[v] = attitude_metrics(att)["pitch"]["std_deg"]
    assert math.isfinite(std["c_exp"]) and std["c_exp"] > 1.0
    assert std["c_rp_file"] < 0.8 * std["c_exp"], std
    assert dataclasses.is_dataclass(sc)
