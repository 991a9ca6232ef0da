"""Closed-loop FRF identification (paper 001 (30)-(32)): a known linear system with noise,
bags through ``quad identify`` (and the refusals), the simulated x500 against its linearised
plant, and (integration) the excitation through the ROS pipeline into a bag."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from quad_control.config import default_params
from quad_control.ident import frf
from quad_control.ident.multisine import Excitation
from quad_control.ident.truth import rate_controller_frf
from quad_control.rate import make_rate_controller
from quad_sim.validation import InputError

TS = 0.004
#: the known plant: x+ = a x + B u, y = x + noise (torque -> rate, one tick of delay)
A_POLE = 0.99
B_PLANT = 0.2 * np.array([[1.0, 0.1, 0.0], [0.05, 1.0, 0.1], [0.0, 0.2, 0.8]])


def true_P(freq_hz):
    z = np.exp(2j * np.pi * np.asarray(freq_hz) * TS)
    return np.array([B_PLANT / (zz - A_POLE) for zz in z])


def linear_run(order=(0, 1, 2), periods=12, noise=0.003, seed=0, start=0.2) -> frf.Signals:
    """The shipped rate PID around the known plant, excited at the rate reference."""
    p = default_params("rate_controller")
    pid = make_rate_controller("pid", {k[4:]: v for k, v in p.items() if k.startswith("pid.")},
                               TS)
    ex = Excitation(order, (0.5, 0.5, 0.3), periods, start)
    n = round(ex.end_s / TS) + 5
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(n) * TS, 9)
    y, u, r, e = (np.zeros((n, 3)) for _ in range(4))
    x = np.zeros(3)
    for k in range(n):
        y[k] = x + rng.normal(0.0, noise, 3)
        e[k] = ex.at(t[k])
        r[k] = e[k]
        u[k] = pid.update(r[k], y[k], TS)
        x = A_POLE * x + B_PLANT @ u[k] + rng.normal(0.0, 1e-4, 3)
    return frf.Signals(t, y, u, r, e, "linear")


def test_frf_of_known_linear_system_inside_covariance():
    exps = frf.experiments(linear_run(), 4.0, 2)
    assert [x.axes for x in exps] == [(0,), (1,), (2,)]
    assert all(x.w.shape == (10, 1000, 9) for x in exps)
    h = frf.excited_bins(exps)
    f = h / 4.0
    C_r, C_y = rate_controller_frf(default_params("rate_controller"), f)
    res = frf.estimate(exps, C_r, C_y)
    Pt = true_P(f)
    z = np.abs(res.P - Pt) / res.std_P
    assert np.mean(z < 3.0) >= 0.95, z           # error inside 3 sigma on most entries
    assert np.max(z) < 6.0
    # T(P_o, C_exp) = [P; I] (I + C_y P)^-1 [C_y, I] (paper (6) with the feedback path)
    for k in range(len(f)):
        S = np.linalg.inv(np.eye(3) + C_y[k] @ Pt[k])
        Tk = np.vstack([Pt[k], np.eye(3)]) @ S @ np.hstack([C_y[k], np.eye(3)])
        sd = frf.std_of(res.T_cov[k:k + 1], 6)[0]
        assert np.mean(np.abs(res.T[k] - Tk) <= 3 * sd + 1e-12) >= 0.9


# ----------------------------------------------------------------------------- bags
def write_bag(path: Path, sig: frf.Signals, omit: str = "") -> Path:
    from rclpy.serialization import serialize_message

    from quad_control.bag import BagWriter
    from quad_control.loop.stages import CascadeCommand, ImuSample
    from quad_control.nodes import convert

    topics = {"/ident/excitation": "geometry_msgs/msg/TwistStamped",
              "/imu/data": "sensor_msgs/msg/Imu",
              "/control/wrench_demand": "geometry_msgs/msg/WrenchStamped",
              "/control/rate_setpoint": "geometry_msgs/msg/TwistStamped"}
    q = np.array([0.0, 0.0, 0.0, 1.0])
    with BagWriter(path, storage="mcap") as bag:
        for name, kind in topics.items():
            if name != omit:
                bag.add_topic(name, kind, offered_qos="transient_local")
        for k, t in enumerate(sig.t):
            ns = round(t * 1e9)
            msgs = {"/imu/data": convert.imu_msg(ImuSample(t, sig.y[k], np.zeros(3))),
                    "/control/rate_setpoint": convert.rate_msg(
                        CascadeCommand(t, 0.0, sig.r[k] - sig.e[k], q)),
                    "/ident/excitation": convert.rate_msg(CascadeCommand(t, 0.0, sig.e[k], q)),
                    "/control/wrench_demand": convert.wrench_msg(
                        t, np.r_[0.0, 0.0, 19.62, sig.u[k]])}
            for name, m in msgs.items():
                if name != omit:
                    bag.write(name, ns, serialize_message(m))
    return path


@pytest.fixture(scope="module")
def linear_bag(tmp_path_factory) -> Path:
    return write_bag(tmp_path_factory.mktemp("ident") / "lin", linear_run(periods=5))


def quad(*argv) -> int:
    from quad_control.cli import main

    return main([str(a) for a in argv])


def test_identify_cli_on_bag(linear_bag, tmp_path):
    from quad_control.ident.bagdata import read_signals
    from quad_control.ident.report import load_npz

    sig = read_signals(linear_bag)
    ref = linear_run(periods=5)
    np.testing.assert_array_equal(sig.e, ref.e)
    np.testing.assert_array_equal(sig.y, ref.y)
    np.testing.assert_array_equal(sig.r, ref.r)
    out = tmp_path / "id"
    assert quad("identify", linear_bag, "--out", out) == 0
    d = load_npz(out / "frf.npz")
    assert d["format"] == "quad_control FRF v1" and d["P"].shape == (13, 3, 3)
    assert d["P_cov"].shape == (13, 9, 9) and d["T_cov"].shape == (13, 36, 36)
    assert list(d["axes"]) == ["roll", "pitch", "yaw"] and list(d["periods"]) == [3, 3, 3]
    err = np.abs(d["P"] - true_P(d["freq_hz"])) / np.abs(true_P(d["freq_hz"])).max(axis=(1, 2),
                                                                                    keepdims=True)
    assert err.max() < 0.1
    assert (out / "frf.png").stat().st_size > 10_000
    assert json.loads((out / "frf.json").read_text())["harmonics"][0] == 1


def _refused(capsys, out: Path, *argv) -> str:
    assert quad("identify", *argv, "--out", out) == 2
    assert not out.exists()                                     # nothing written
    return capsys.readouterr().err


def test_identify_refusals(linear_bag, tmp_path, capsys):
    out = tmp_path / "never"
    nox = write_bag(tmp_path / "nox", linear_run(periods=3), omit="/ident/excitation")
    assert "no messages on /ident/excitation" in _refused(capsys, out, nox)
    assert "not a whole number" in _refused(capsys, out, linear_bag, "--period", "4.001")
    assert "does not repeat" in _refused(capsys, out, linear_bag, "--period", "2")
    assert "at least 2 must remain" in _refused(capsys, out, linear_bag, "--transient", "4")
    same = write_bag(tmp_path / "same", linear_run(order=(0, 2, 0), periods=3))
    err = _refused(capsys, out, same, "--transient", "1")
    assert "R is singular at bin 1 (0.25 Hz)" in err
    one = write_bag(tmp_path / "one", linear_run(order=(1,), periods=3))
    assert "need at least 3" in _refused(capsys, out, one, "--transient", "1")
    assert str(tmp_path / "missing") in _refused(capsys, out, tmp_path / "missing")


def test_experiments_refuse_gaps():
    sig = linear_run(order=(0,), periods=3, noise=0.0)
    keep = np.ones(len(sig.t), bool)
    keep[600] = False
    gap = frf.Signals(*(a[keep] for a in (sig.t, sig.y, sig.u, sig.r, sig.e)), "gap")
    with pytest.raises(InputError, match="not evenly spaced"):
        frf.experiments(gap, 4.0, 1)


# ----------------------------------------------------------------------------- x500
def test_inprocess_x500_matches_linearised_plant():
    """Noiseless sensors, 3 periods per axis (1 dropped): the identified P_o of the simulated
    x500 within 8 % (sigma_max, relative) of the linearised plant (aw/linearize.py) on every
    bin of the grid, and within 8 % of the simulated small-signal plant from 0.5 Hz up."""
    from quad_control.ident.report import rel_error
    from quad_control.ident.truth import linear_model_frf, plant_frf
    from quad_control.loop.closed_loop import ClosedLoop
    from quad_control.loop.configuration import build_config
    from quad_control.loop.scenario import scenario_from_dict

    quiet = {"imu.gyro_noise_std": 0.0, "imu.accel_noise_std": 0.0,
             "mocap.position_noise_std": 0.0, "mocap.attitude_noise_std": 0.0,
             "mocap.dropout_probability": 0.0}
    params = {"sensor_emulator": quiet,
              "rate_controller": {"excitation.enabled": True, "excitation.periods_per_axis": 3,
                                  "excitation.start_s": 0.5}}
    sc = scenario_from_dict({"duration_s": 0.5 + 36.0, "setpoints": [{"t_s": 0.0}],
                             "params": params})
    cfg = build_config(sc, "baseline")
    tr = ClosedLoop(cfg).run(sc)  # the trajectory records the rate loop's inputs and outputs
    assert not tr.saturated.any()
    t, y, u, r, e = (tr.stamp, tr.imu_gyro, tr.demand[:, 1:4], tr.rate_sp + tr.excitation,
                     tr.excitation)
    exps = frf.experiments(frf.Signals(t, y, u, r, e, "x500"), 4.0, 1)
    h = frf.excited_bins(exps)
    f = h / 4.0
    res = frf.estimate(exps, *rate_controller_frf(cfg.node_params["rate_controller"], f))
    lin = rel_error(res.P, linear_model_frf(cfg, f))
    sim = rel_error(res.P, plant_frf("x500", h))
    print("error vs linearised", np.round(lin, 4), "vs simulated", np.round(sim, 4))
    assert lin.max() < 0.08
    assert sim[1:].max() < 0.08


# ----------------------------------------------------------------------------- pipeline
@pytest.mark.integration
def test_pipeline_excitation_reaches_rate_controller_and_bag(tmp_path):
    """2 periods on the roll axis through the five-node pipeline: /ident/excitation in the bag
    is the multisine at the IMU stamps, the bag gives quad identify's signals, and the torque
    demand equals the in-process loop's bit for bit."""
    from quad_control.ident.bagdata import read_signals
    from quad_control.loop.closed_loop import run_inprocess
    from quad_control.loop.scenario import scenario_from_dict
    from quad_control.ros.pipeline import run_pipeline

    params = {"rate_controller": {"excitation.enabled": True, "excitation.axis_order": ["roll"],
                                  "excitation.periods_per_axis": 2, "excitation.start_s": 0.5}}
    sc = scenario_from_dict({"name": "ident_short", "duration_s": 9.0,
                             "setpoints": [{"t_s": 0.0}], "params": params})
    bag = tmp_path / "bag"
    run_pipeline(sc, "baseline", bag=bag, progress=False, log_dir=tmp_path / "logs")
    sig = read_signals(bag)
    ex = Excitation((0,), (0.5, 0.5, 0.3), 2, 0.5)
    np.testing.assert_array_equal(sig.e, np.array([ex.at(t) for t in sig.t]))
    assert np.count_nonzero(sig.e[:, 0]) == 2000 and not sig.e[:, 1:].any()
    exps = frf.experiments(sig, 4.0, 0)
    assert len(exps) == 1 and exps[0].w.shape == (2, 1000, 9) and exps[0].axes == (0,)
    tr = run_inprocess(sc)
    k = np.searchsorted(np.round(tr.t, 9), np.round(sig.t, 9))
    np.testing.assert_array_equal(tr.demand[k, 1:4], sig.u)
    with pytest.raises(InputError, match="need at least 3"):
        frf.estimate(exps, np.zeros((13, 3, 3)), np.zeros((13, 3, 3)))
