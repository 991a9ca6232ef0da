"""Estimator: passthrough exactness, convergence with noise-free sensors, latency, dropouts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_control.config import load_airframe
from quad_control.estimation import Estimator, EstimatorParams
from quad_sim.dynamics import QuadrotorDynamics, State
from quad_sim.rotation import quat_conjugate, quat_log, quat_multiply
from quad_sim.sensors import ImuParams, MocapParams, SensorSuite
from quad_sim.validation import InputError


@pytest.fixture(scope="module")
def airframe():
    return load_airframe("x500")


def _tilting(dyn: QuadrotorDynamics, af) -> None:
    """2 % above hover plus a 1 Hz roll/pitch torque oscillation: tilts, climbs and moves
    several metres sideways in 2 s."""
    tau = 0.02 * math.sin(2.0 * math.pi * dyn.time)
    dyn.set_motor_commands(af.hover_thrusts * 1.02
                           + af.effectiveness_inverse @ np.array([0.0, tau, 0.5 * tau, 0.0]))


def _hover(dyn: QuadrotorDynamics, af) -> None:
    dyn.set_motor_commands(af.hover_thrusts)


def _run(af, est: Estimator, suite: SensorSuite, *, duration: float = 2.0, settle: float = 1.0,
         command=_tilting, state: State | None = None, use_velocity: bool = False,
         jitter: bool = False):
    """Closed sensor -> estimator chain on the dynamics; returns the max errors after ``settle``
    (position [m], velocity [m/s], attitude [rad], rate [rad/s]) and the estimate history."""
    dyn = QuadrotorDynamics(af, state=state)
    errs = np.zeros(4)
    hist = []
    for _ in range(round(duration / dyn.dt)):
        command(dyn, af)
        dyn.step()
        out = suite.step(dyn.time, dyn)
        for m in out.imu:
            t = m.stamp * (1.0 + 2e-16) if jitter else m.stamp  # an ulp off, as from int ns
            est.predict_imu(t, m.angular_velocity, m.linear_acceleration)
        for m in out.mocap:
            t = m.stamp * (1.0 + 2e-16) if jitter else m.stamp
            est.correct_mocap(t, m.position, m.quaternion, m.velocity if use_velocity else None)
        e = est.estimate_at(dyn.time)
        hist.append(np.concatenate([e.position, e.velocity, e.quaternion, e.angular_velocity]))
        if dyn.time >= settle:
            s = dyn.state
            dq = quat_multiply(quat_conjugate(e.quaternion), s.quaternion)
            errs = np.maximum(errs, [np.linalg.norm(e.position - s.position),
                                     np.linalg.norm(e.velocity - s.velocity),
                                     np.linalg.norm(quat_log(dq)),
                                     np.linalg.norm(e.angular_velocity - s.angular_velocity)])
    return errs, np.array(hist)


# Tolerances with noise-free sensors: position [m], velocity [m/s], attitude [rad], rate [rad/s].
# The errors come from holding each 500 Hz IMU sample against the 1 kHz RK4 truth; measured
# position/velocity/attitude errors are 10-20x below these; the rate error (~1e-3 rad/s) is the
# gyro held over the physics step between two IMU samples (it is exact at IMU instants).
TOL = np.array([1e-4, 2e-3, 1e-3, 3e-3])


def test_passthrough_equals_truth_exactly(airframe):
    dyn = QuadrotorDynamics(airframe)
    suite = SensorSuite()
    est = Estimator(EstimatorParams(mode="passthrough"))
    checked = 0
    for _ in range(300):
        _tilting(dyn, airframe)
        dyn.step()
        out = suite.step(dyn.time, dyn)
        for m in out.imu:
            est.predict_imu(m.stamp, m.angular_velocity, m.linear_acceleration)
        for m in out.mocap:
            est.correct_mocap(m.stamp, m.position, m.quaternion, m.velocity)
        if out.imu and out.mocap:  # both sensors sampled this step (every 10 ms)
            checked += 1
            e, s = est.estimate, dyn.state
            assert e.stamp == dyn.time and e.initialized
            for a, b in ((e.position, s.position), (e.velocity, s.velocity),
                         (e.quaternion, s.quaternion), (e.angular_velocity, s.angular_velocity)):
                assert a.tobytes() == b.tobytes()
    assert checked == 30


def test_converges_on_hover(airframe):
    start = State.hover(position=(1.0, 2.0, 3.0), yaw=0.5)
    errs, _ = _run(airframe, Estimator(), SensorSuite(), command=_hover, state=start,
                   duration=1.0, settle=0.2)
    assert np.all(errs < TOL), errs


def test_converges_on_moving_trajectory_from_wrong_velocity(airframe):
    """Starts moving at 1.2 m/s while the estimator assumes rest; converges within 1 s."""
    start = State(np.zeros(3), np.array([1.0, -0.5, 0.2]), np.array([0.0, 0.0, 0.0, 1.0]),
                  np.array([0.1, -0.1, 0.05]))
    errs, _ = _run(airframe, Estimator(), SensorSuite(), state=start)
    assert np.all(errs < TOL), errs


def test_latency_is_repropagated(airframe):
    """12 ms mo-cap latency: re-propagation keeps the noise-free accuracy; treating the delayed
    sample as current (history_length=0) is much worse."""
    suite = lambda: SensorSuite(MocapParams(latency=0.012))  # noqa: E731
    est = Estimator()
    errs, _ = _run(airframe, est, suite())
    assert np.all(errs < TOL), errs
    assert est.replay_count > 0 and est.stale_count == 0
    naive = Estimator(EstimatorParams(history_length=0.0))
    errs_naive, _ = _run(airframe, naive, suite())
    assert naive.stale_count > 0
    assert errs_naive[0] > 100 * errs[0]


def test_imu_later_than_mocap(airframe):
    """IMU delayed more than the mo-cap: the IMU samples are inserted back in the history."""
    est = Estimator()
    errs, _ = _run(airframe, est, SensorSuite(MocapParams(latency=0.002),
                                              ImuParams(latency=0.006)))
    assert np.all(errs[:3] < TOL[:3]), errs
    assert est.replay_count > 0 and est.stale_count == 0


def test_survives_30_percent_dropouts(airframe):
    errs, _ = _run(airframe, Estimator(), SensorSuite(MocapParams(dropout_probability=0.3)))
    assert np.all(errs < TOL), errs


def test_noisy_sensors_bounded_error(airframe):
    """Realistic noise, 10 ms latency, 10 % dropouts: errors stay small (max over 1 s)."""
    suite = SensorSuite(
        MocapParams(position_noise_std=1e-3, attitude_noise_std=2e-3, latency=0.01,
                    dropout_probability=0.1, seed=3),
        ImuParams(gyro_noise_std=0.01, accel_noise_std=0.1, seed=4))
    errs, _ = _run(airframe, Estimator(EstimatorParams(mocap_position_std=1e-3)), suite)
    assert np.all(errs < [3e-3, 0.1, 1e-2, 0.05]), errs


def test_gyro_bias_is_estimated(airframe):
    bias = np.array([0.02, -0.01, 0.015])
    est = Estimator(EstimatorParams(gyro_bias_gain=0.5))
    errs, _ = _run(airframe, est, SensorSuite(imu=ImuParams(gyro_bias=tuple(bias))),
                   duration=3.0, settle=2.5)
    np.testing.assert_allclose(est.gyro_bias, bias, atol=1e-3)
    assert errs[3] < 1e-3, errs


def test_mocap_velocity_fusion(airframe):
    est = Estimator(EstimatorParams(mocap_velocity_std=1e-3))
    errs, _ = _run(airframe, est, SensorSuite(), use_velocity=True)
    assert np.all(errs < TOL), errs


def test_deterministic_and_robust_to_stamp_ulps(airframe):
    def go(jitter: bool):
        suite = SensorSuite(MocapParams(position_noise_std=1e-3, attitude_noise_std=1e-3,
                                        latency=0.01, dropout_probability=0.2, seed=9),
                            ImuParams(gyro_noise_std=0.01, accel_noise_std=0.1, seed=10))
        return _run(airframe, Estimator(), suite, duration=0.5, settle=0.0, jitter=jitter)[1]

    a = go(False)
    assert a.tobytes() == go(False).tobytes()
    assert a.tobytes() == go(True).tobytes()


def test_prediction_before_initialisation_and_estimate_at():
    est = Estimator()
    assert not est.initialized
    est.predict_imu(0.0, [0.1, 0.0, 0.0], [0.0, 0.0, 9.81])
    np.testing.assert_array_equal(est.estimate.angular_velocity, [0.1, 0.0, 0.0])
    est.correct_mocap(0.0, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])
    assert est.initialized
    e = est.estimate_at(0.1)  # rolling at 0.1 rad/s, hovering
    assert e.stamp == pytest.approx(0.1)
    assert e.quaternion[0] == pytest.approx(math.sin(0.005), rel=1e-9)
    assert est.estimate.stamp == 0.0  # estimate_at does not change the filter


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mode": "ekf"}, "estimator.mode"),
        ({"mocap_position_std": 0.0}, "estimator.mocap_position_std"),
        ({"accel_noise_std": float("nan")}, "estimator.accel_noise_std"),
        ({"attitude_gain": 1.5}, "estimator.attitude_gain"),
        ({"gyro_bias_gain": -1.0}, "estimator.gyro_bias_gain"),
        ({"gyro_bias": (0.0, float("inf"), 0.0)}, "estimator.gyro_bias[1]"),
        ({"history_length": -0.1}, "estimator.history_length"),
        ({"time_step": float("inf")}, "estimator.time_step"),
    ],
)
def test_bad_parameters_refused(kwargs, field):
    with pytest.raises(InputError) as exc:
        EstimatorParams(**kwargs)
    assert field in str(exc.value)


def test_bad_inputs_refused():
    est = Estimator()
    with pytest.raises(InputError, match=r"estimator\.gyro"):
        est.predict_imu(0.0, [float("nan"), 0.0, 0.0], [0.0, 0.0, 9.81])
    with pytest.raises(InputError, match=r"estimator\.mocap_quaternion"):
        est.correct_mocap(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 2.0])
    with pytest.raises(InputError, match=r"estimator\.stamp"):
        est.correct_mocap(float("inf"), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])


def _measurements(af, duration: float = 0.5):
    dyn = QuadrotorDynamics(af)
    suite = SensorSuite(MocapParams(position_noise_std=1e-3, attitude_noise_std=1e-3, seed=5),
                        ImuParams(gyro_noise_std=0.01, accel_noise_std=0.1, seed=6))
    imu, mocap = [], []
    for _ in range(round(duration / dyn.dt)):
        _tilting(dyn, af)
        dyn.step()
        out = suite.step(dyn.time, dyn)
        imu += out.imu
        mocap += out.mocap
    return imu, mocap


def _feed(est: Estimator, events) -> None:
    for _, kind, m in events:
        if kind == 0:
            est.predict_imu(m.stamp, m.angular_velocity, m.linear_acceleration)
        else:
            est.correct_mocap(m.stamp, m.position, m.quaternion)


def test_repropagation_equals_in_order_processing_bitwise(airframe):
    """Mo-cap delivered 12 ms late gives, once everything is in, the very same estimate as
    processing every measurement in stamp order."""
    imu, mocap = _measurements(airframe)
    in_order = sorted([(m.stamp, 0, m) for m in imu] + [(m.stamp, 1, m) for m in mocap],
                      key=lambda e: (e[0], e[1]))
    late = sorted([(m.stamp, 0, m) for m in imu] + [(m.stamp + 0.012, 1, m) for m in mocap],
                  key=lambda e: (e[0], e[1]))
    a, b = Estimator(), Estimator()
    _feed(a, in_order)
    _feed(b, late)
    assert b.replay_count > 0 and a.replay_count == 0
    ea, eb = a.estimate, b.estimate
    for x, y in ((ea.position, eb.position), (ea.velocity, eb.velocity),
                 (ea.quaternion, eb.quaternion), (ea.angular_velocity, eb.angular_velocity)):
        assert x.tobytes() == y.tobytes()


def test_older_than_history_is_applied_as_current(airframe):
    est = Estimator(EstimatorParams(history_length=0.005))
    imu, mocap = _measurements(airframe, duration=0.3)
    late = sorted([(m.stamp, 0, m) for m in imu] + [(m.stamp + 0.012, 1, m) for m in mocap],
                  key=lambda e: (e[0], e[1]))
    _feed(est, late)
    assert est.stale_count > 0
    assert est._keys == sorted(est._keys)
    assert est.initialized and np.all(np.isfinite(est.estimate.position))
