"""PX4-like cascade (5)-(7): closed-form checks."""

import math

import numpy as np
import pytest
from scipy import signal

from quad_control.blocks import PIDBlock
from quad_control.cascade import AttitudeControl, Cascade, CascadeParams
from quad_control.config import default_params
from quad_control.rate import make_rate_controller
from quad_sim.rotation import quat_from_euler, quat_from_yaw, quat_to_rot
from quad_sim.validation import InputError


@pytest.fixture()
def cascade(x500):
    return Cascade(CascadeParams.from_params(default_params("cascade_controller")), x500)


def test_hover_gives_weight_and_zero_rates(cascade, x500):
    yaw = 0.7
    out = cascade.update([1, 2, 3], [0, 0, 0], quat_from_yaw(yaw), [1, 2, 3], yaw)
    assert out.thrust == pytest.approx(x500.mass * x500.gravity, rel=1e-15)
    np.testing.assert_allclose(out.rate_sp, 0.0, atol=1e-15)
    np.testing.assert_allclose(quat_to_rot(out.attitude_sp), quat_to_rot(quat_from_yaw(yaw)),
                               atol=1e-15)


def test_pure_yaw_error_gives_yaw_rate_2k_sin_half():
    kp = np.array([8.0, 8.0, 4.0])
    att = AttitudeControl(kp)
    for err in (0.1, 1.0, 2.5):
        w = att.update(quat_from_yaw(0.3), quat_from_yaw(0.3 + err))
        np.testing.assert_allclose(w, [0, 0, 2 * kp[2] * math.sin(err / 2)], atol=1e-14)


def test_error_beyond_180_deg_turns_the_short_way():
    att = AttitudeControl([8.0, 8.0, 4.0])
    w_179 = att.update(quat_from_yaw(0.0), quat_from_yaw(math.radians(179)))
    w_181 = att.update(quat_from_yaw(0.0), quat_from_yaw(math.radians(181)))
    assert w_179[2] > 0 and w_181[2] < 0
    assert w_181[2] == pytest.approx(-w_179[2], rel=1e-12)
    assert abs(w_181[2]) == pytest.approx(2 * 4.0 * math.sin(math.radians(179) / 2), rel=1e-12)


def test_small_roll_error_is_proportional():
    att = AttitudeControl([8.0, 6.0, 4.0])
    w = att.update(quat_from_euler(0.0, 0.0, 0.0), quat_from_euler(0.01, 0.0, 0.0))
    np.testing.assert_allclose(w, [8.0 * 0.01, 0, 0], rtol=1e-4, atol=1e-12)


def test_attitude_reference_construction(cascade):
    f = np.array([3.0, -2.0, 19.0])
    R = cascade.position.attitude_reference(f, 0.4)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], f / np.linalg.norm(f), atol=1e-15)
    b1d = np.array([math.cos(0.4), math.sin(0.4), 0])
    assert abs(R[:, 1] @ b1d) < 1e-14  # b_p2 is orthogonal to the desired heading
    assert R[:, 0] @ b1d > 0  # b_p1 points along the heading


def test_position_error_sign_drives_towards_setpoint(cascade):
    out = cascade.update([0, 0, 0], [0, 0, 0], quat_from_yaw(0), [0, 1, 1], 0.0)
    assert out.force[1] > 0 and out.force[2] > 2.0 * 9.81
    # a +y force needs a negative roll (b3 tilted towards +y): omega_x < 0
    assert out.rate_sp[0] < 0


def test_pid_block_matches_printed_transfer_functions():
    ts, kp, ki, kd, N = 0.004, 2.0, 3.0, 0.5, 60.0
    blk = PIDBlock([kp], [ki], [kd], [N], ts)
    rng = np.random.default_rng(0)
    e = rng.normal(size=200)
    y = rng.normal(size=200)
    u = np.array([blk.update(e[k:k + 1], y[k:k + 1])[0] for k in range(200)])
    # PI(z) = kp + ki ts / (z - 1);  D(z) = kd N (z - 1) / (z - 1 + N ts)
    pi = signal.dlti([kp, ki * ts - kp], [1, -1], dt=ts)
    d = signal.dlti([kd * N, -kd * N], [1, -1 + N * ts], dt=ts)
    _, u_pi = signal.dlsim(pi, e)
    _, u_d = signal.dlsim(d, y)
    np.testing.assert_allclose(u, u_pi[:, 0] - u_d[:, 0], atol=1e-10)


def test_pid_filter_bound_refused():
    with pytest.raises(InputError, match=r"n_filter\[0\].*N\*ts"):
        PIDBlock([1.0], [0.0], [0.1], [500.0], 0.004)


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_nonfinite_setpoints_refused(cascade, bad):
    with pytest.raises(InputError, match="setpoint"):
        cascade.update([0, 0, 0], [0, 0, 0], quat_from_yaw(0), [0, bad, 0], 0.0)
    with pytest.raises(InputError, match="setpoint"):
        cascade.update([0, 0, 0], [0, 0, 0], quat_from_yaw(0), [0, 0, 0], bad)


def test_nonfinite_attitude_refused():
    with pytest.raises(InputError, match="finite"):
        AttitudeControl([1, 1, 1]).update([0, 0, float("nan"), 1], [0, 0, 0, 1])


@pytest.mark.parametrize("key, value, words", [
    ("kp_pos", [1.0, float("nan"), 1.0], ["kp_pos[1]", "nan"]),
    ("kp_vel", [1.0, 1.0, -2.0], ["kp_vel[2]", "-2.0", "[0.0"]),
    ("rate_hz", 0.0, ["rate_hz", "0.0", "[1.0, 10000.0]"]),
])
def test_bad_gains_refused(key, value, words):
    p = default_params("cascade_controller")
    p[key] = value
    with pytest.raises(InputError) as err:
        CascadeParams.from_params(p)
    for w in words:
        assert w in str(err.value)


def test_rate_pid_hover_and_injection(x500):
    p = default_params("rate_controller")
    params = {k.split(".", 1)[1]: v for k, v in p.items() if k.startswith("pid.")}
    rc = make_rate_controller("pid", params, 0.004)
    np.testing.assert_array_equal(rc.update(np.zeros(3), np.zeros(3), 0.004), 0.0)
    rc.inject(np.array([1.0, 0, 0, 0, 0, 0]))
    np.testing.assert_allclose(rc.update(np.zeros(3), np.zeros(3), 0.004), [1.0, 0, 0])
    with pytest.raises(InputError, match="unknown"):
        make_rate_controller("nope", {}, 0.004)
