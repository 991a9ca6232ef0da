"""Paper 001 on its own vehicle: identification of the tiltquad's rate-loop plant under C_exp,
its model set ``config/rate/tiltquad_model.yaml`` (fingerprint refusals, the noise-inflated
bound), and the rclpy-free bags of :mod:`quad_control.ident.bagwrite`."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_control.cli import main
from quad_control.config import CONFIG_DIR
from quad_sim.validation import InputError

EXPERIMENT = CONFIG_DIR / "experiments" / "paper001_ident_tiltquad.yaml"
MODEL = CONFIG_DIR / "rate" / "tiltquad_model.yaml"
QUIET = {"imu.gyro_noise_std": 0.0, "imu.accel_noise_std": 0.0,
         "mocap.position_noise_std": 0.0, "mocap.attitude_noise_std": 0.0,
         "mocap.dropout_probability": 0.0}


def _short_experiment(tmp_path: Path, periods: int = 3) -> Path:
    """The shipped tiltquad experiment with noiseless sensors and ``periods`` per axis."""
    data = yaml.safe_load(EXPERIMENT.read_text())
    data["params"]["sensor_emulator"].update(QUIET)
    rc = data["params"]["rate_controller"]
    rc["excitation.periods_per_axis"] = periods
    rc["excitation.start_s"] = 0.5
    data["duration_s"] = 0.5 + 3 * 4.0 * periods + 0.25
    p = tmp_path / "experiment.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def test_tiltquad_identified_frf_matches_truth(tmp_path, capsys):
    """Noiseless sensors, 3 periods per axis (1 dropped, 2 averaged), in-process bag ->
    ``quad identify --experiment --truth tiltquad``: P_o within 15 % (sigma_max, relative) of
    the simulated small-signal plant (mixer inverse x paper001_29, 8 ms gyro delay, trimmed for
    the inexact decoupling) on every bin from 0.5 Hz to 16 Hz (the well-excited ones: at 0.25 Hz
    the loop rejects the excitation, at 20 Hz the structural mode sits), within 25 % at 0.25
    and 20 Hz; the roll and yaw diagonal within 8 %, pitch within 15 % there. Measured: 2-11 %
    (sigma_max), the same bias as with 30 noisy periods (README: a systematic difference
    between the closed-loop and the open-loop small-signal plant, largest in the yaw row and
    column and the pitch diagonal, not noise)."""
    from quad_control.bench.ident import make_bag
    from quad_control.ident.report import entry_error, load_npz

    exp = _short_experiment(tmp_path)
    make_bag(tmp_path / "bag", scenario=exp)
    out = tmp_path / "frf"
    assert main(["identify", str(tmp_path / "bag"), "--out", str(out), "--transient", "1",
                 "--experiment", str(exp), "--truth", "tiltquad"]) == 0
    assert "relative error" in capsys.readouterr().out
    d = load_npz(out / "frf.npz")
    f, err = d["freq_hz"], d["rel_error"]
    print("tiltquad FRF error per bin [%]", np.round(100 * err, 2))
    well = (f >= 0.5) & (f <= 16.0)
    diag = entry_error(d["P"], d["P_true"])
    print("diagonal error per bin [%]", np.round(100 * diag.T, 2))
    assert err[well].max() < 0.15
    assert err.max() < 0.25
    assert diag[well][:, [0, 2]].max() < 0.08        # roll and yaw
    assert diag[well][:, 1].max() < 0.15             # pitch (the slow large rotors)
    assert d["P_true"].shape == (13, 3, 3)
    # the truth is the tiltquad's, not a tumbling vehicle: diagonal dominant at 1 Hz
    k = int(np.argmin(np.abs(f - 1.0)))
    Pt = np.abs(d["P_true"][k])
    assert np.all(np.diag(Pt) > 3 * (Pt.sum(axis=1) - np.diag(Pt)))


def test_identify_refuses_truth_of_another_airframe(tmp_path, capsys):
    exp = _short_experiment(tmp_path)
    out = tmp_path / "frf"
    rc = main(["identify", str(tmp_path / "nope"), "--out", str(out), "--experiment", str(exp),
               "--truth", "x500"])
    assert rc == 2 and not out.exists()


def test_ident_bag_writer_has_no_rclpy_and_matches_pipeline_messages(tmp_path):
    """The bench's bags: rosbags CDR that rclpy reads back as exactly the pipeline's messages
    (quad_control.nodes.convert), and no rclpy import on that path."""
    from quad_control.bag import open_bag
    from quad_control.ident.bagwrite import IdentBagWriter

    gyro, accel = np.array([0.1, -0.2, 0.3]), np.array([0.01, 0.02, 9.81])
    rate, e = np.array([0.5, -0.25, 0.125]), np.array([0.05, 0.0, -0.03])
    wrench = np.array([0.0, 0.0, 26.5, 0.01, -0.02, 0.003])
    with IdentBagWriter(tmp_path / "bag") as w:
        w.tick(1.004, gyro, accel, 1.0, rate, e, 1.004, wrench)
    raw = {}
    with open_bag(tmp_path / "bag") as b:
        for m in b.messages():
            raw[m.topic] = m.raw
    assert set(raw) == {"/imu/data", "/control/rate_setpoint", "/ident/excitation",
                        "/control/wrench_demand"}
    ser = pytest.importorskip("rclpy.serialization")
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from sensor_msgs.msg import Imu

    from quad_control.loop.stages import CascadeCommand, ImuSample
    from quad_control.nodes import convert

    q = np.array([0.0, 0.0, 0.0, 1.0])
    # (rclpy leaves the CDR alignment padding uninitialised: compare the messages, not bytes)
    assert ser.deserialize_message(raw["/imu/data"], Imu) == convert.imu_msg(
        ImuSample(1.004, gyro, accel))
    assert ser.deserialize_message(raw["/control/rate_setpoint"], TwistStamped) == \
        convert.rate_msg(CascadeCommand(1.0, 0.0, rate, q))
    assert ser.deserialize_message(raw["/ident/excitation"], TwistStamped) == \
        convert.rate_msg(CascadeCommand(1.004, 0.0, e, q))
    assert ser.deserialize_message(raw["/control/wrench_demand"], WrenchStamped) == \
        convert.wrench_msg(1.004, wrench)
    code = ("import sys, numpy as np; import quad_control.bench.ident; "
            "from quad_control.ident.bagwrite import IdentBagWriter\n"
            f"with IdentBagWriter({str(tmp_path / 'bag2')!r}) as w:\n"
            "    w.tick(0.004, np.zeros(3), np.zeros(3), 0.0, np.zeros(3), np.zeros(3), 0.004, "
            "np.zeros(6))\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


# ----------------------------------------------------------------------------- model set
@pytest.fixture(scope="module")
def tiltquad_cexp():
    from quad_control.tools.identify import controller_params

    return controller_params(None, str(EXPERIMENT))


def test_tiltquad_model_loads_and_refuses_other_configurations(tiltquad_cexp):
    from quad_control.config import default_params
    from quad_control.ident.modelset import load_model_set

    d = load_model_set(MODEL, "tiltquad", tiltquad_cexp)
    assert d["airframe"] == "tiltquad" and d["dt_s"] == pytest.approx(0.004)
    assert d["model"]["A"].shape[0] == d["model"]["states"]
    assert d["validation"]["independent"] and len(d["validation"]["sets"]) >= 2
    assert max(d["factors"]["checks_max_abs"].values()) < 1e-8
    assert d["model"]["closed_loop_pole_radius"] < 1.0
    with pytest.raises(InputError,
                       match=r"made for another airframe; .*airframe: 'tiltquad' -> 'x500'"):
        load_model_set(MODEL, "x500", dict(tiltquad_cexp, airframe="x500"))
    with pytest.raises(InputError, match=r"controller C_exp.*controller\.pid\.k"):
        load_model_set(MODEL, "tiltquad", dict(default_params("rate_controller"),
                                               airframe="tiltquad"))
    with pytest.raises(InputError, match=r"sample time.*dt_s"):
        load_model_set(MODEL, "tiltquad", dict(tiltquad_cexp, rate_hz=500.0))


@pytest.mark.parametrize("name", ["tiltquad", "x500"])
def test_model_files_store_raw_and_inflated_gamma(name):
    """gamma~ + 3 sigma per bin and set, sigma from the validation FRF's covariance: the stored
    inflated values are that sum, never below the raw ones, and their max is gamma_3sigma."""
    from quad_control.ident.modelset import load_model_set

    d = load_model_set(CONFIG_DIR / "rate" / f"{name}_model.yaml")
    ni = d["noise_inflation"]
    assert ni["sigmas"] == 3.0
    per_set = []
    for s in d["validation"]["sets"]:
        g, sg = np.array(s["gamma_tilde"]), np.array(s["gamma_sigma"])
        assert np.all(sg > 0)
        assert np.allclose(s["gamma_tilde_3sigma"], g + 3.0 * sg, rtol=1e-12)
        assert s["gamma_3sigma"] == pytest.approx(max(s["gamma_tilde_3sigma"]), rel=1e-12)
        per_set.append(s["gamma_tilde_3sigma"])
    gi = np.max(per_set, axis=0)
    assert np.allclose(ni["gamma_tilde_3sigma"], gi, rtol=1e-12)
    assert np.all(gi >= np.array(d["gamma_tilde"]))
    assert ni["gamma_3sigma"] == pytest.approx(gi.max(), rel=1e-12)
    assert ni["gamma_3sigma"] >= d["gamma"]
    assert np.all(np.array(ni["W_gamma_3sigma"]["on_grid"]) >= gi * (1 - 1e-9))
