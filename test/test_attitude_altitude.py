"""Paper 003's attitude/altitude controllers: closed forms on the Euler design model, the
integral LQR against python-control, adaptive estimates, refusals, in-process steps through the
one loop of every controller stack (the ``attitude_altitude`` stack, variants aibc, ...)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from quad_control.analysis.metrics import hover_range, reference_metrics, settling_time
from quad_control.attitude_altitude import (
    AttAltEstimate,
    AttAltReference,
    AttitudeAltitudeController,
    available,
    load_gains,
    make_attitude_altitude_controller,
)
from quad_control.attitude_altitude.aibc import (
    characteristic_polynomial,
    error_matrix,
    lyapunov,
    triple_pole_gains,
)
from quad_control.attitude_altitude.base import euler_rates
from quad_control.attitude_altitude.integral_lqr import axis_model, bryson
from quad_control.attitude_altitude.tlc_pid import tlc_gains
from quad_control.config import load_airframe
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.scenario import load_scenario, scenario_from_dict
from quad_sim.validation import InputError

TS = 0.004


@pytest.fixture(scope="module")
def xpro():
    return load_airframe("xpro")


def _gains(name: str) -> dict:
    return {k: (list(v) if isinstance(v, list) else v) for k, v in load_gains("xpro")[name].items()}


def test_registry_and_interface(xpro):
    assert {"aibc", "tlc_pid", "integral_lqr"} <= set(available())
    for name in ("aibc", "aibc_fixed", "tlc_pid", "integral_lqr"):
        c = make_attitude_altitude_controller(name, _gains(name), TS, airframe=xpro)
        assert isinstance(c, AttitudeAltitudeController)
        u = c.update(AttAltReference(np.zeros(3), 0.0),
                     AttAltEstimate(np.zeros(3), np.zeros(3), 0.0, 0.0), TS)
        # hover at the reference: U1 = m g, no torque
        assert u[0] == pytest.approx(xpro.mass * xpro.gravity, rel=1e-12)
        np.testing.assert_allclose(u[1:], 0.0, atol=1e-12)
    with pytest.raises(InputError, match="unknown, allowed"):
        make_attitude_altitude_controller("nope", {}, TS, airframe=xpro)


def test_triple_pole_gains_give_the_stated_polynomial():
    assert triple_pole_gains(6.0) == pytest.approx((10.0, 8.0, 27.0), abs=1e-9)
    # the notes round these (p = 10: lambda 81.24)
    assert triple_pole_gains(8.0) == pytest.approx((13.8, 10.2, 50.4), rel=5e-3)
    assert triple_pole_gains(10.0) == pytest.approx((17.7, 12.3, 81.0), rel=5e-3)
    for p in (1.0, 3.0, 6.0, 10.0, 25.0):
        c1, c2, lam = triple_pole_gains(p)
        np.testing.assert_allclose(characteristic_polynomial(c1, c2, lam),
                                   [1.0, 3 * p, 3 * p * p, p ** 3], rtol=1e-10)
        # the matrix of the error dynamics has that characteristic polynomial
        np.testing.assert_allclose(np.poly(error_matrix(c1, c2, lam)),
                                   [1.0, 3 * p, 3 * p * p, p ** 3], rtol=1e-6)
    with pytest.raises(InputError, match="triple_pole"):
        triple_pole_gains(0.5)


def _roll_model(ctrl, ixx: float, phi0: float, disturbance: float, t_end: float,
                h: float = 1e-4, every: int = 1):
    """The roll axis of the design model (10): phi_ddot = U2 / Ixx + A, the controller sampled
    every ``every`` integration steps (zero-order hold), Euler-rate = p at zero pitch."""
    phi, dphi = phi0, 0.0
    out = []
    u = np.zeros(4)
    n = round(t_end / h)
    for k in range(n):
        if k % every == 0:
            est = AttAltEstimate(np.array([phi, 0.0, 0.0]), np.array([dphi, 0.0, 0.0]), 0.0, 0.0)
            u = ctrl.update(AttAltReference(np.zeros(3), 0.0), est, h * every)
            out.append((k * h, phi, dphi, ctrl.state.copy(), ctrl.e1[0], ctrl.e2[0]))
        dphi += h * (u[1] / ixx + disturbance)
        phi += h * dphi
    return out


def _aibc(xpro, roll_gains, *, adaptation=True, gamma=0.0):
    g = _gains("aibc")
    c1, c2, lam = roll_gains
    g["c1"][0], g["c2"][0], g["lambda"][0], g["triple_pole"][0] = c1, c2, lam, 0.0
    g["gamma"][0] = gamma
    g["adaptation"] = adaptation
    return make_attitude_altitude_controller("aibc", g, 1e-4, airframe=xpro)


def test_aibc_follows_its_closed_form_error_dynamics(xpro):
    """Without disturbance and adaptation, e = [chi1, e1, e2] obeys x_dot = M x exactly
    (up to the integration step): compare with expm(M t) x0."""
    c1, c2, lam = triple_pole_gains(6.0)
    ctrl = _aibc(xpro, (c1, c2, lam), adaptation=False)
    phi0 = 0.2
    rows = _roll_model(ctrl, float(xpro.inertia[0, 0]), phi0, 0.0, 1.5)
    m = error_matrix(c1, c2, lam)
    x0 = np.array([0.0, -phi0, -c1 * phi0])  # e1 = -phi0, e2 = c1 e1 - phi_dot
    for t, phi, _dphi, _st, e1, _e2 in rows[::500]:
        expected = expm(m * t) @ x0
        assert e1 == pytest.approx(expected[1], abs=2e-3 * phi0)
        assert -phi == pytest.approx(expected[1], abs=2e-3 * phi0)


def test_aibc_lyapunov_decreases_and_the_disturbance_estimate_converges(xpro):
    """With a constant unknown angular acceleration A, V of (37) (with A~ = A^ - A) does not
    increase along the trajectory and A^ -> A (lambda = 0 makes A^ the only integral)."""
    c1, c2, gamma, dist = 8.0, 6.0, 40.0, 3.0  # A [rad/s^2]
    ctrl = _aibc(xpro, (c1, c2, 0.0), adaptation=True, gamma=gamma)
    rows = _roll_model(ctrl, float(xpro.inertia[0, 0]), 0.1, dist, 6.0)
    v = []
    for _t, _phi, _dphi, st, e1, e2 in rows:
        a_hat = -gamma * st[4]  # chi2 of roll
        v.append(lyapunov(st[0], e1, e2, 0.0, a_hat - dist, gamma))
    v = np.array(v)
    assert v[0] > 10 * v[-1]
    assert np.all(np.diff(v) <= 1e-6 * v[0])  # non-increasing up to the integration error
    assert -gamma * rows[-1][3][4] == pytest.approx(dist, rel=0.01)
    # with lambda > 0 the theorem holds too: V_dot = -c1 e1^2 - c2 e2^2
    c1, c2, lam = triple_pole_gains(6.0)
    ctrl = _aibc(xpro, (c1, c2, lam), adaptation=True, gamma=gamma)
    rows = _roll_model(ctrl, float(xpro.inertia[0, 0]), 0.1, dist, 3.0)
    v = np.array([lyapunov(st[0], e1, e2, lam, -gamma * st[4] - dist, gamma)
                  for _t, _p, _d, st, e1, e2 in rows])
    assert np.all(np.diff(v) <= 1e-6 * v[0]) and v[-1] < 0.05 * v[0]


def test_aibc_mass_estimate_converges(xpro):
    """Altitude of the design model with a true mass 30 % above nominal: m^ -> m (lambda_z =
    gamma_z = 0, so the mass estimate is the only integral action on the altitude)."""
    g = _gains("aibc")
    g["c1"][3], g["c2"][3], g["lambda"][3], g["triple_pole"][3], g["gamma"][3] = 3, 3, 0, 0, 0
    g["eta_m"] = 0.2
    ctrl = make_attitude_altitude_controller("aibc", g, 1e-3, airframe=xpro)
    m_true = 1.3 * xpro.mass
    z, dz = 0.0, 0.0
    for _ in range(20000):
        u = ctrl.update(AttAltReference(np.zeros(3), 0.5),
                        AttAltEstimate(np.zeros(3), np.zeros(3), z, dz), 1e-3)
        dz += 1e-3 * (u[0] / m_true - xpro.gravity)
        z += 1e-3 * dz
    assert ctrl.mass_estimate == pytest.approx(m_true, rel=1e-3)
    assert z == pytest.approx(0.5, abs=1e-3)
    # without adaptation the estimate stays nominal
    g["adaptation"] = False
    fixed = make_attitude_altitude_controller("aibc", g, 1e-3, airframe=xpro)
    fixed.update(AttAltReference(np.zeros(3), 0.5),
                 AttAltEstimate(np.zeros(3), np.zeros(3), 0.0, 0.0), 1e-3)
    assert fixed.mass_estimate == xpro.mass and np.all(fixed.a_hat == 0)


def test_integral_lqr_gains_match_python_control(xpro):
    control = pytest.importorskip("control")
    g = _gains("integral_lqr")
    ctrl = make_attitude_altitude_controller("integral_lqr", g, TS, airframe=xpro)
    bs = [1 / xpro.inertia[0, 0], 1 / xpro.inertia[1, 1], 1 / xpro.inertia[2, 2], 1 / xpro.mass]
    for i, b in enumerate(bs):
        a, bb = axis_model(b)
        q, r = bryson(g["chi_max"][i], g["e_max"][i], g["edot_max"][i], g["u_max"][i])
        k, _s, _e = control.lqr(a, bb, q, r)
        np.testing.assert_allclose(ctrl.gains[i], np.asarray(k)[0], rtol=1e-8)
    # the law: u = -K x with x = [chi, e, -y_dot]; one sample from rest with a roll error
    ctrl.reset()
    u = ctrl.update(AttAltReference(np.array([0.1, 0, 0]), 0.0),
                    AttAltEstimate(np.zeros(3), np.array([0.5, 0, 0]), 0.0, 0.0), TS)
    k = ctrl.gains[0]
    assert u[1] == pytest.approx(-(k[0] * 0.1 * TS + k[1] * 0.1 + k[2] * -0.5), rel=1e-12)
    # the discrete (DARE) variant approaches the CARE gains as ts -> 0
    g["discrete"] = True
    d = make_attitude_altitude_controller("integral_lqr", g, 1e-4, airframe=xpro)
    np.testing.assert_allclose(d.gains, ctrl.gains, rtol=2e-2)


def test_tlc_pid_closed_form_and_table1(xpro):
    g = _gains("tlc_pid")
    ctrl = make_attitude_altitude_controller("tlc_pid", g, TS, airframe=xpro)
    euler = np.array([0.05, -0.02, 0.3])
    rates = np.array([0.2, 0.1, -0.1])
    est = AttAltEstimate(euler, rates, 0.9, 0.3)
    ref = AttAltReference(np.array([0.1, 0.0, 0.2]), 1.0)
    u = ctrl.update(ref, est, TS)
    e = np.array([0.05, 0.02, -0.1, 0.1])
    r = np.append(euler_rates(euler, rates), 0.3)
    kp, ki, kd = (np.array(g[k]) for k in ("kp", "ki", "kd"))
    v = kp * e + ki * e * TS - kd * r
    tilt = math.cos(0.05) * math.cos(-0.02)
    np.testing.assert_allclose(u, [(xpro.mass * xpro.gravity + v[3]) / tilt, *v[:3]],
                               rtol=1e-12)
    # Table 1 is TLC of Ku = 22 / 12 / 20, Pu = 0.792 / 0.712 / 1.996 s (Kd within 4 %)
    for (ku, pu), col in zip(((22.0, 0.792), (12.0, 0.712), (20.0, 1.996)), (0, 2, 3),
                             strict=True):
        kp_, ki_, kd_ = tlc_gains(ku, pu)
        assert kp_ == pytest.approx(g["kp"][col], rel=2e-3)
        assert ki_ == pytest.approx(g["ki"][col], rel=2e-3)
        assert kd_ == pytest.approx(g["kd"][col], rel=0.04)


@pytest.mark.parametrize("name,key,value,match", [
    ("tlc_pid", "kp", [-1.0, 1.0, 1.0, 1.0], r"attitude_altitude\.tlc_pid\.kp"),
    ("tlc_pid", "kd", [1.0, 1.0, 1.0], r"attitude_altitude\.tlc_pid\.kd"),
    ("tlc_pid", "gravity_feedforward", 1, r"gravity_feedforward: 1 is not a boolean"),
    ("integral_lqr", "u_max", [0.0, 1.0, 1.0, 1.0], r"integral_lqr\.u_max.*\(0, "),
    ("integral_lqr", "e_max", [math.nan, 1.0, 1.0, 1.0], r"integral_lqr\.e_max"),
    ("aibc", "c1", [0.0, 1.0, 1.0, 1.0], r"aibc\.c1"),
    ("aibc", "gamma", [1.0, 1.0, 1.0, 1e9], r"aibc\.gamma.*1e\+06|aibc\.gamma"),
    ("aibc", "mass_bounds", [1.2, 2.0], r"aibc\.mass_bounds"),
    ("aibc", "bogus", 1.0, r"aibc\.bogus: unknown parameter"),
])
def test_bad_gains_are_refused(xpro, name, key, value, match):
    g = _gains(name)
    g[key] = value
    with pytest.raises(InputError, match=match):
        make_attitude_altitude_controller(name, g, TS, airframe=xpro)


def test_missing_gain_is_named(xpro):
    g = _gains("aibc")
    del g["eta_m"]
    with pytest.raises(InputError, match=r"attitude_altitude\.aibc\.eta_m: missing"):
        make_attitude_altitude_controller("aibc", g, TS, airframe=xpro)


def test_settling_time_closed_form():
    t = np.linspace(0.0, 10.0, 100001)
    tau = 0.5
    y = np.where(t < 1.0, 0.0, 1.0 - np.exp(-(t - 1.0) / tau))
    assert settling_time(t, y, 1.0, 0.0, 1.0) == pytest.approx(tau * math.log(50), abs=2e-4)
    assert settling_time(t, 2 * y, 1.0, 0.0, 2.0) == pytest.approx(tau * math.log(50), abs=2e-4)
    assert settling_time(t[:20000], y[:20000], 1.0, 0.0, 1.0) is None  # not settled
    assert hover_range(t, np.sin(t), 0.0) == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(InputError, match="step size"):
        settling_time(t, y, 1.0, 1.0, 1.0)


REFS = [{"t_s": 0.0}]


def test_reference_scenario_refusals():
    base = {"duration_s": 2.0, "airframe": "xpro", "references": REFS, "variants": ["aibc"]}
    scenario_from_dict(base)
    for bad, match in (({"bogus": 1}, "bogus"), ({"variants": ["nope"]}, "nope"),
                       ({"references": [{"t_s": 0.5}]}, "first reference"),
                       ({"duration_s": -1}, "duration_s"), ({"sensors": "noisy"}, "sensors"),
                       ({"references": [{"t_s": 0.0, "attitude_deg": [90, 0, 0]}]},
                        "attitude_deg"),
                       ({"setpoints": [{"t_s": 0.0}]}, "either 'setpoints'")):
        with pytest.raises(InputError, match=match):
            scenario_from_dict({**base, **bad})
    # a stack that takes no references is refused for such a scenario, naming both
    sc = scenario_from_dict({**base, "variants": ["baseline"]})
    with pytest.raises(InputError, match="cascade_rate stack, which takes setpoints"):
        run_inprocess(sc, "baseline")
    # a gains section the airframe's file lacks
    sc = scenario_from_dict({**base, "airframe": "x500", "variants": ["tlc_pid_retuned"]})
    with pytest.raises(InputError, match="no section"):
        run_inprocess(sc, "tlc_pid_retuned")


def _settling(sc, variants) -> tuple[dict, dict]:
    runs = {v: run_inprocess(sc, v) for v in variants}
    return runs, {v: reference_metrics(tr, sc.hover_from) for v, tr in runs.items()}


def test_inprocess_roll_step_every_controller_settles_and_aibc_is_fastest():
    sc = load_scenario("paper003_roll_step")
    runs, res = _settling(sc, ("aibc", "tlc_pid", "integral_lqr"))
    ts = {c: r["roll"]["settling_time_s"] for c, r in res.items()}
    assert all(v is not None and v < 3.0 for v in ts.values()), ts
    assert ts["aibc"] < ts["integral_lqr"] and ts["aibc"] < ts["tlc_pid"], ts
    assert ts["aibc"] < 0.61 * 1.3  # the paper's 0.61 s, within 30 %
    for tr in runs.values():  # pitch and yaw held, altitude held
        assert np.max(np.abs(tr.euler[:, 1:])) < math.radians(1.0)
        assert np.max(np.abs(tr.position[:, 2] - 1.0)) < 0.05
        assert tr.stack == "attitude_altitude" and tr.has_reference
        assert not tr.has_position_setpoint
    # determinism: the same run twice gives the same numbers
    again = run_inprocess(sc, "aibc")
    assert np.array_equal(again.euler, runs["aibc"].euler)


def test_inprocess_altitude_step():
    sc = scenario_from_dict({"duration_s": 6.0, "airframe": "xpro", "sensors": "ideal",
                             "initial": {"position_m": [0.0, 0.0, 1.0]}, "references": [
                                 {"t_s": 0.0, "altitude_m": 1.0},
                                 {"t_s": 0.5, "altitude_m": 2.0}],
                             "variants": ["aibc", "integral_lqr"]})
    runs, res = _settling(sc, sc.variants)
    assert res["aibc"]["altitude"]["settling_time_s"] < 3.5
    assert abs(runs["integral_lqr"].position[-1, 2] - 2.0) < 0.1


def test_quad_experiment_flies_a_paper003_file(tmp_path):
    """`quad experiment FILE` flies a paper-003 file (references, not setpoints) like any
    other: its variants are the controllers; a variant of a stack that takes no references is
    refused with exit code 2, naming the stack."""
    import json

    from quad_control.cli import main
    from quad_control.config import CONFIG_DIR

    f = CONFIG_DIR / "experiments" / "paper003_roll_step.yaml"
    assert main(["experiment", str(f), "--inprocess", "--out", str(tmp_path / "o")]) == 0
    res = json.loads((tmp_path / "o" / "metrics.json").read_text())["variants"]
    assert res["aibc"]["reference"]["roll"]["settling_time_s"] < \
        res["tlc_pid"]["reference"]["roll"]["settling_time_s"]
    assert "attitude_altitude.png" in json.loads(
        (tmp_path / "o" / "metrics.json").read_text())["figures"]
    assert main(["experiment", str(f), "--inprocess", "--variant", "baseline",
                 "--out", str(tmp_path / "p")]) == 2
    assert not (tmp_path / "p").exists()


def test_position_loop_above_paper003_controllers():
    """The position loop above a paper-003 controller (a setpoint scenario flown by the
    attitude_altitude stack): tilt references limited to 45 deg; a 0.5 m lateral step is
    tracked (within 5 %, no saturation) by each controller on the x500 with PX4's mixer."""
    from quad_control.attitude_altitude.position_outer import PositionOuterLoop
    from quad_control.loop.configuration import build_config
    from quad_control.loop.stages import SetpointSchedule

    sc = scenario_from_dict({"duration_s": 5.0, "airframe": "x500", "setpoints": [
        {"t_s": 0.0, "position_m": [0, 0, 0]}, {"t_s": 0.5, "position_m": [0, 0.5, 0]}],
        "params": {"mixer": {"method": "sequential_desaturation"}}})
    base = build_config(sc, "baseline")
    af, ts = base.airframe, 1.0 / base.imu.rate_hz
    far = PositionOuterLoop(base.cascade.gains, af.mass, af.gravity, ts,
                            SetpointSchedule.from_scenario(scenario_from_dict(
                                {"duration_s": 1.0, "setpoints": [
                                    {"t_s": 0.0, "position_m": [0, 500, 0]}]})))
    ref = far.reference(0.0, np.zeros(3), np.zeros(3))
    assert abs(ref.euler[0]) == pytest.approx(math.radians(45.0))  # clipped, not refused
    with pytest.raises(InputError, match="tilt_max"):
        PositionOuterLoop(base.cascade.gains, af.mass, af.gravity, ts,
                          SetpointSchedule.from_scenario(sc), tilt_max=2.0)
    for c in ("aibc", "tlc_pid", "integral_lqr"):
        cfg = build_config(sc, c)
        assert cfg.node_params["attitude_altitude_controller"]["position_loop"] is True
        tr = run_inprocess(sc, c)
        assert abs(tr.position[-1, 1] - 0.5) < 0.025, (c, tr.position[-1])
        assert not tr.saturated.any(), c
        assert tr.has_position_setpoint and tr.has_reference


def test_adaptation_montecarlo_on_dask_and_processes_alike(tmp_path):
    """`quad montecarlo --study adaptation` (paper 003's study) flies on the one runner: the
    dask backend (one worker) and the in-process one give the same runs and summary."""
    import json

    from quad_control.cli import main

    res = {}
    for backend in ("processes", "dask"):
        out = tmp_path / backend
        assert main(["montecarlo", "--study", "adaptation", "--runs", "2", "--jobs", "1",
                     "--backend", backend, "--out", str(out)]) == 0
        res[backend] = json.loads((out / "montecarlo.json").read_text())
    assert [r["index"] for r in res["dask"]["runs"]] == [0, 1]
    assert res["dask"]["runs"] == res["processes"]["runs"]
    for k in ("backend", "wall_time_s"):
        res["dask"]["summary"].pop(k), res["processes"]["summary"].pop(k)
    assert res["dask"]["summary"] == res["processes"]["summary"] and not res["dask"]["failed"]
