"""Sensor models: exactness without noise, determinism, statistics, latency, dropout, bias."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_control.config import load_airframe
from quad_sim.dynamics import QuadrotorDynamics, State
from quad_sim.rotation import quat_conjugate, quat_from_euler, quat_log, quat_multiply
from quad_sim.sensors import (
    ImuModel,
    ImuParams,
    MocapModel,
    MocapParams,
    SensorSuite,
)
from quad_sim.validation import InputError

N_STATS = 20000


@pytest.fixture(scope="module")
def airframe():
    return load_airframe("x500")


def _tilting(dyn: QuadrotorDynamics, af) -> None:
    """Hover thrust plus a small roll/pitch torque oscillation (moves and tilts)."""
    tau = 0.02 * math.sin(2.0 * math.pi * dyn.time)
    dyn.set_motor_commands(af.hover_thrusts * 1.02
                           + af.effectiveness_inverse @ np.array([0.0, tau, 0.5 * tau, 0.0]))


def _state() -> State:
    return State(np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.1, -0.2]),
                 quat_from_euler(0.1, -0.2, 0.3), np.array([0.3, -0.1, 0.2]))


def test_zero_noise_equals_truth_bitwise(airframe):
    dyn = QuadrotorDynamics(airframe)
    suite = SensorSuite()
    n_imu = n_mocap = 0
    for _ in range(200):
        _tilting(dyn, airframe)
        dyn.step()
        out = suite.step(dyn.time, dyn)
        s = dyn.state
        for m in out.imu:
            n_imu += 1
            assert m.stamp == dyn.time and m.delivery_time == dyn.time
            assert m.angular_velocity.tobytes() == s.angular_velocity.tobytes()
            assert m.linear_acceleration.tobytes() == dyn.linear_acceleration_body().tobytes()
        for m in out.mocap:
            n_mocap += 1
            assert m.stamp == dyn.time
            assert m.position.tobytes() == s.position.tobytes()
            assert m.quaternion.tobytes() == s.quaternion.tobytes()
            assert m.velocity.tobytes() == s.velocity.tobytes()
    assert n_imu == 100 and n_mocap == 40  # 500 Hz and 200 Hz over 0.2 s


def _mocap_run(params: MocapParams, n: int = 200) -> list:
    m = MocapModel(params)
    st = _state()
    out = []
    for k in range(n):
        t = k * m.period
        r = m.sample(t, st)
        out.append(None if r is None else np.concatenate([r.position, r.quaternion, r.velocity]))
    return out


def _same(a: list, b: list) -> bool:
    return all((x is None and y is None) or (x is not None and y is not None
                                             and x.tobytes() == y.tobytes())
               for x, y in zip(a, b, strict=True))


def test_same_seed_same_sequence_different_seed_different():
    p = dict(position_noise_std=0.01, attitude_noise_std=0.01, velocity_noise_std=0.1,
             dropout_probability=0.2)
    a = _mocap_run(MocapParams(seed=7, **p))
    b = _mocap_run(MocapParams(seed=7, **p))
    c = _mocap_run(MocapParams(seed=8, **p))
    assert _same(a, b)
    assert not _same(a, c)
    # reset() restarts the stream
    m = MocapModel(MocapParams(seed=7, **p))
    first = [m.sample(0.005 * k, _state()) for k in range(5)]
    m.reset()
    again = [m.sample(0.005 * k, _state()) for k in range(5)]
    for x, y in zip(first, again, strict=True):
        assert (x is None) == (y is None)
        if x is not None:
            assert x.position.tobytes() == y.position.tobytes()


def test_imu_same_seed_same_sequence():
    p = dict(gyro_noise_std=0.01, accel_noise_std=0.1, gyro_bias_walk_std=0.001,
             accel_bias_walk_std=0.01)

    def run(seed):
        m = ImuModel(ImuParams(seed=seed, **p))
        return np.array([np.concatenate([r.angular_velocity, r.linear_acceleration])
                         for r in (m.sample(k * 0.002, np.zeros(3), np.array([0, 0, 9.81]))
                                   for k in range(100))])

    assert run(3).tobytes() == run(3).tobytes()
    assert run(3).tobytes() != run(4).tobytes()


def test_draw_order_independent_of_parameters():
    """The dropout pattern depends on the seed only, not on the noise settings."""
    a = _mocap_run(MocapParams(seed=5, dropout_probability=0.3))
    b = _mocap_run(MocapParams(seed=5, dropout_probability=0.3, position_noise_std=0.1,
                               attitude_noise_std=0.1))
    assert [x is None for x in a] == [x is None for x in b]


def test_mocap_noise_statistics():
    sp, sa, sv = 0.003, 0.01, 0.05
    m = MocapModel(MocapParams(position_noise_std=sp, attitude_noise_std=sa,
                               velocity_noise_std=sv, seed=11))
    st = _state()
    qc = quat_conjugate(st.quaternion)
    dp, da, dv = [], [], []
    for k in range(N_STATS):
        r = m.sample(k * m.period, st)
        dp.append(r.position - st.position)
        dv.append(r.velocity - st.velocity)
        da.append(quat_log(quat_multiply(qc, r.quaternion)))
        assert abs(np.linalg.norm(r.quaternion) - 1.0) < 1e-12 and r.quaternion[3] >= 0.0
    tol = 0.03  # relative; the sample std has a relative spread of 1/sqrt(2N) = 0.5 %
    for d, s in ((dp, sp), (da, sa), (dv, sv)):
        d = np.array(d)
        np.testing.assert_allclose(d.std(axis=0), s, rtol=tol)
        assert np.all(np.abs(d.mean(axis=0)) < 5 * s / math.sqrt(N_STATS))


def test_imu_noise_statistics_and_bias():
    sg, sf = 0.005, 0.05
    bg, ba = (0.01, -0.02, 0.03), (0.1, 0.0, -0.2)
    m = ImuModel(ImuParams(gyro_noise_std=sg, accel_noise_std=sf, gyro_bias=bg, accel_bias=ba,
                           seed=12))
    w = np.array([0.3, -0.1, 0.2])
    f = np.array([0.1, 0.2, 9.81])
    g, a = [], []
    for k in range(N_STATS):
        r = m.sample(k * m.period, w, f)
        g.append(r.angular_velocity - w)
        a.append(r.linear_acceleration - f)
    g, a = np.array(g), np.array(a)
    np.testing.assert_allclose(g.std(axis=0), sg, rtol=0.03)
    np.testing.assert_allclose(a.std(axis=0), sf, rtol=0.03)
    # the bias shows up in the mean (5 standard errors)
    np.testing.assert_allclose(g.mean(axis=0), bg, rtol=0, atol=5 * sg / math.sqrt(N_STATS))
    np.testing.assert_allclose(a.mean(axis=0), ba, rtol=0, atol=5 * sf / math.sqrt(N_STATS))


def test_imu_bias_random_walk_variance():
    """Over K samples of period T the bias variance grows as sigma_w^2 K T (many seeds)."""
    sw, K = 0.01, 100
    finals = []
    for seed in range(300):
        m = ImuModel(ImuParams(gyro_bias_walk_std=sw, seed=seed))
        for k in range(K):
            m.sample(k * m.period, np.zeros(3), np.zeros(3))
        finals.append(m.gyro_bias)
    var = np.array(finals).var(axis=0)
    np.testing.assert_allclose(var, sw ** 2 * K * 0.002, rtol=0.25)


def test_latency_delays_delivery_and_keeps_true_stamp(airframe):
    dyn = QuadrotorDynamics(airframe)
    suite = SensorSuite(MocapParams(latency=0.012), ImuParams(latency=0.004))
    truth: dict[int, State] = {}
    got_m, got_i = [], []
    for _ in range(300):
        _tilting(dyn, airframe)
        dyn.step()
        truth[dyn.steps] = dyn.state
        out = suite.step(dyn.time, dyn)
        got_m += [(dyn.steps, m) for m in out.mocap]
        got_i += [(dyn.steps, m) for m in out.imu]
    assert got_m and got_i
    for k, m in got_m:
        assert k - m.step == 12
        assert m.stamp == m.step * 1e-3 and m.delivery_time == k * 1e-3
        assert m.position.tobytes() == truth[m.step].position.tobytes()
        assert m.quaternion.tobytes() == truth[m.step].quaternion.tobytes()
    for k, m in got_i:
        assert k - m.step == 4
        assert m.angular_velocity.tobytes() == truth[m.step].angular_velocity.tobytes()
    # first delivery exactly latency after the first sample (t = 5 ms for mocap)
    assert got_m[0][0] == 5 + 12
    # samples at steps 5, 10, ..., 300; those after step 288 are still in flight
    assert suite.mocap.pending == 3


def test_deliver_is_fifo_and_respects_time():
    m = MocapModel(MocapParams(latency=0.02))
    st = _state()
    for k in range(5):
        m.sample(k * 0.005, st)
    assert m.deliver(0.019) == []
    out = m.deliver(0.0301)
    assert [x.seq for x in out] == [0, 1, 2]
    assert [x.seq for x in m.deliver(1.0)] == [3, 4]
    with pytest.raises(InputError, match="backwards"):
        m.sample(0.0, st)


def test_dropout_fraction():
    p = 0.3
    m = MocapModel(MocapParams(dropout_probability=p, seed=21))
    st = _state()
    dropped = sum(m.sample(k * m.period, st) is None for k in range(N_STATS))
    assert abs(dropped / N_STATS - p) < 5 * math.sqrt(p * (1 - p) / N_STATS)
    assert m.pending == N_STATS - dropped  # latency 0: all delivered on deliver()
    assert len(m.deliver(1e9)) == N_STATS - dropped


def test_zero_noise_defaults():
    assert MocapParams().position_noise_std == 0.0 and MocapParams().dropout_probability == 0.0
    assert ImuParams().gyro_noise_std == 0.0 and ImuParams().latency == 0.0
    assert MocapParams().seed != ImuParams().seed


@pytest.mark.parametrize(
    ("factory", "field"),
    [
        (lambda: MocapParams(position_noise_std=float("nan")), "mocap.position_noise_std"),
        (lambda: MocapParams(attitude_noise_std=-0.1), "mocap.attitude_noise_std"),
        (lambda: MocapParams(dropout_probability=1.5), "mocap.dropout_probability"),
        (lambda: MocapParams(latency=float("inf")), "mocap.latency"),
        (lambda: MocapParams(rate_hz=0.0), "mocap.rate_hz"),
        (lambda: MocapParams(seed=-1), "mocap.seed"),
        (lambda: MocapParams(seed=1.5), "mocap.seed"),
        (lambda: MocapModel(MocapParams(latency=0.0015)), "mocap.latency"),
        (lambda: MocapModel(MocapParams(rate_hz=300.0)), "mocap.rate_hz"),
        (lambda: MocapModel(MocapParams(rate_hz=2000.0)), "mocap.rate_hz"),
        (lambda: ImuParams(gyro_noise_std=float("inf")), "imu.gyro_noise_std"),
        (lambda: ImuParams(accel_noise_std=-1.0), "imu.accel_noise_std"),
        (lambda: ImuParams(gyro_bias=(0.0, float("nan"), 0.0)), "imu.gyro_bias[1]"),
        (lambda: ImuParams(accel_bias=(0.0, 0.0)), "imu.accel_bias"),
        (lambda: ImuParams(gyro_bias_walk_std=-1e-3), "imu.gyro_bias_walk_std"),
        (lambda: ImuModel(ImuParams(latency=0.0005)), "imu.latency"),
        (lambda: ImuModel(physics_dt=0.0), "imu.physics_dt"),
    ],
)
def test_bad_parameters_refused(factory, field):
    with pytest.raises(InputError) as exc:
        factory()
    assert field in str(exc.value)


@pytest.mark.parametrize("latency", [0.0, 0.003, 0.008, 0.013])
def test_sensor_stage_mocap_ahead_gives_every_tick_the_same_message(airframe, latency):
    """quad_control.loop.stages.SensorStage: with ``mocap_ahead`` (lockstep) the mo-cap
    message of a tick leaves as soon as the truth fixes it, up to the latency before the tick;
    the n-th message is still that of the n-th tick: equal to the latest sample delivered at
    that tick, the same as without ``mocap_ahead``, dropouts and held samples included."""
    from quad_control.loop.stages import SensorStage

    dt = 1e-3
    mocap = MocapParams(rate_hz=125.0, latency=latency, dropout_probability=0.3, seed=5)
    imu = ImuParams(rate_hz=250.0, seed=6)
    ahead, plain = SensorStage(mocap, imu, dt), SensorStage(mocap, imu, dt, mocap_ahead=False)
    suite = SensorSuite(mocap, imu, dt)
    dyn = QuadrotorDynamics(airframe, dt, _state())
    got_ahead, got_plain, direct = [], [], []
    first_time: dict[int, float] = {}
    latest = None
    for k in range(400):
        t = k * dt
        if k % 4 == 0:  # a truth sample (250 Hz) and a control tick
            for s in ahead.mocap_step(t, dyn.state):
                first_time[len(got_ahead)] = t
                got_ahead.append(s)
            got_plain += plain.mocap_step(t, dyn.state)
            if latest is None:
                latest = dyn.state.position.copy(), 0.0
            suite.sample(t, dyn.state, dyn.linear_acceleration_body())
            for m in suite.deliver(t).mocap:
                latest = m.position, m.stamp
            direct.append(latest)
        _tilting(dyn, airframe)
        dyn.step()
    n = len(got_plain)
    assert n == len(direct) == 100
    lead = round(latency / dt) // 4  # whole ticks the latency covers
    assert len(got_ahead) == n + lead
    for i in range(n):
        a, p = got_ahead[i], got_plain[i]
        assert a.stamp == p.stamp == pytest.approx(direct[i][1], abs=1e-12)
        np.testing.assert_array_equal(a.position, p.position)
        np.testing.assert_array_equal(a.position, direct[i][0])
        assert first_time[i] == pytest.approx(max(0.0, (4 * i - 4 * lead) * dt))
