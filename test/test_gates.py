"""Gates that cannot be hijacked or wedged (docs/reliability.md, Messages): one stray message
cannot lock a stream out, a gate resynchronises after a gap with held samples, every producer
saturates its output to what its consumer accepts, one tolerance per quantity. Unit level: the
checks, gates and stages the nodes run, without processes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_control.config import default_params, load_airframe
from quad_control.estimation import Estimator, EstimatorParams
from quad_control.loop import node_rules
from quad_control.loop.stages import (
    CascadeCommand,
    ImuSample,
    MocapSample,
    TruthSample,
)
from quad_control.nodes import convert, inputs
from quad_control.topics import IMU_DATA, MOCAP_POSE
from quad_sim.dynamics import State
from quad_sim.validation import InputError

TS = 0.004  # the control tick [s]
Q1 = np.array([0.0, 0.0, 0.0, 1.0])


def _feed(gate: inputs.StampGate, stamps) -> list[bool]:
    """Each stamp through the gate as a node does (check, then accept): accepted or not."""
    out = []
    for t in stamps:
        try:
            gate.check(t)
        except InputError:
            out.append(False)
            continue
        gate.accept(t)
        out.append(True)
    return out


# ----------------------------------------------------------------------------- (a)
@pytest.mark.parametrize("ahead", [0.05, 0.3, 0.9])
def test_one_message_stamped_ahead_cannot_lock_out_the_real_stream(ahead):
    """A plausible message stamped less than 1 s ahead of an IMU stream at 250 Hz: the real
    stream goes on (at most RESYNC_SAMPLES - 1 of its samples refused, none beyond the lead),
    and a message further ahead than the lead is never accepted."""
    gate = inputs.StampGate(IMU_DATA)  # (the nodes' clock streams: the default lead)
    real = [k * TS for k in range(50)]
    assert all(_feed(gate, real[:25]))
    stray = real[24] + ahead
    took = _feed(gate, [stray])[0]
    assert not took or ahead <= 0.1  # (0.1 s: limits.LEAD_S, the lead of one message)
    after = _feed(gate, real[25:])
    assert after.count(False) <= inputs.RESYNC_SAMPLES - 1, after
    assert all(after[inputs.RESYNC_SAMPLES - 1:]) and gate.last == real[-1]


def test_repeated_stray_messages_do_not_hold_the_stream():
    """Five stray messages spread over a run (as the live probe sent them), each 0.5 s
    ahead: the real stream loses no sample."""
    gate = inputs.StampGate(IMU_DATA)
    ok = []
    for k in range(500):
        t = k * TS
        if k % 100 == 50:
            assert not _feed(gate, [t + 0.5])[0]
        ok += _feed(gate, [t])
    assert all(ok)


def test_mocap_ahead_of_the_nodes_clock_is_refused_beyond_the_lead():
    """The mo-cap is anchored to the node's clock (its newest IMU stamp): one pose stamped
    0.5 s ahead is refused, one within the lead is taken."""
    clock = 10.0
    with pytest.raises(InputError, match=r"ahead of the node's clock"):
        inputs.check_estimator_input("mocap", convert.pose_msg(clock + 0.5, [0, 0, 0], Q1),
                                     clock)
    s = inputs.check_estimator_input("mocap", convert.pose_msg(clock + 0.004, [0, 0, 0], Q1),
                                     clock)
    assert s.stamp == pytest.approx(clock + 0.004)


def test_rate_setpoint_ahead_of_the_imu_clock_is_refused():
    """The rate loop's setpoint stream is anchored to its IMU clock the same way."""
    lead = inputs.clock_lead(TS)  # what the rate controller passes
    inputs.check_near("/control/vehicle_rates_setpoint", 10.004, 10.0, lead)
    inputs.check_near("/control/vehicle_rates_setpoint", 9.5, 10.0, lead)  # behind: held
    with pytest.raises(InputError, match=r"ahead of the node's clock"):
        inputs.check_near("/control/vehicle_rates_setpoint", 10.5, 10.0, lead)


# ----------------------------------------------------------------------------- (b)
def test_mocap_gate_resynchronises_after_a_gap_with_held_samples():
    """A mo-cap stream (125 Hz, held at the 250 Hz tick: every stamp twice) that resumes
    1.5 s after its last accepted sample is followed after three distinct stamps; repeated
    copies of one stamp alone never move it."""
    gate = inputs.StampGate(MOCAP_POSE)
    assert all(_feed(gate, [0.0, 0.0, 0.008, 0.008]))
    for _ in range(10):  # one stamp, repeated: never followed
        assert not _feed(gate, [1.6])[0]
    held = [1.6 + 0.008 * (k // 2) for k in range(12)]
    got = _feed(gate, held)
    assert not all(got[:4]) and all(got[5:]), got
    assert gate.last == held[-1]


# ----------------------------------------------------------------------------- (c)
@pytest.fixture(scope="module")
def x500():
    return load_airframe("x500")


def _fall_imu(k: int) -> ImuSample:
    return ImuSample(k * TS, np.zeros(3), np.zeros(3))  # free fall: no specific force


def test_cascade_setpoint_stays_within_what_the_rate_loop_accepts(x500):
    """After a fall (mo-cap 500 m below the setpoint) the cascade's thrust demand would grow
    far past the rate loop's bound: its fused and split setpoints pass the rate loop's
    checks on every tick."""
    st = node_rules.cascade_stage(default_params("cascade_controller"))
    fmax, _ = inputs.wrench_bounds(x500)
    top = 0.0
    for k in range(100):
        cmd = st.on_tick(_fall_imu(k), MocapSample(k * TS, np.array([30.0, 0.0, -500.0]), Q1))
        _, thrust, _ = inputs.check_rates_setpoint(convert.rates_setpoint_msg(cmd), fmax)
        inputs.check_thrust_setpoint(convert.thrust_msg(cmd), fmax)
        inputs.check_rate_setpoint(convert.rate_msg(cmd))
        top = max(top, thrust)
    assert top == fmax  # saturated, not refused


def test_rate_demand_stays_within_what_the_mixer_accepts(x500):
    """A rate error held at the gyro's full scale winds the rate PID's integrators up: the
    wrench demand stays within the mixer's bounds."""
    st = node_rules.rate_stage(default_params("rate_controller"))
    fmax, tmax = inputs.wrench_bounds(x500)
    cmd = CascadeCommand(0.0, 19.6, np.full(3, 35.0), Q1)
    for k in range(1200):  # (4.8 s: the integrators pass the bound after about 4 s)
        d = st.on_tick(ImuSample(k * TS, np.full(3, -35.0), np.zeros(3)), cmd)
        inputs.check_wrench(convert.wrench_msg(d.stamp, d.wrench), "/control/wrench_demand",
                            fmax, tmax)
    assert np.abs(d.wrench[3:]).max() == tmax


@pytest.mark.parametrize("controller", ["aibc", "tlc_pid", "integral_lqr"])
def test_attitude_altitude_demand_stays_within_what_the_mixer_accepts(controller, x500):
    """Paper 003's controllers on the x500, 500 m below their altitude reference after a fall:
    U1 stays within the mixer's bound (it would reach thousands of newtons)."""
    p = default_params("attitude_altitude_controller")
    p.update(airframe="x500", controller=controller, references=[0.0, 0.0, 0.0, 0.0, 0.0])
    st = node_rules.attitude_altitude_stage(p)
    fmax, tmax = inputs.wrench_bounds(x500)
    top = 0.0
    for k in range(100):
        d = st.on_tick(_fall_imu(k), MocapSample(k * TS, np.array([0.0, 0.0, -500.0]), Q1))
        inputs.check_wrench(convert.wrench_msg(d.stamp, d.wrench), "/control/wrench_demand",
                            fmax, tmax)
        top = max(top, d.wrench[2])
    assert top == fmax


def test_mixer_outputs_stay_within_what_the_controllers_and_the_simulator_accept(x500):
    """Demands anywhere within the mixer's own bounds: q_X passes the controllers' check of
    /mixer/saturation and the command the simulator's check of /motors/command."""
    _, mixer = node_rules.mixer(default_params("mixer"))
    fmax, tmax = inputs.wrench_bounds(x500)
    rng = np.random.default_rng(1)
    scale = np.array([fmax, fmax, fmax, tmax, tmax, tmax])
    for _ in range(600):
        w = rng.choice([-1.0, 0.0, 1.0, rng.uniform(-1, 1)], 6) * scale
        a = mixer.allocate(w, x500.hover_controls)
        inputs.check_wrench(convert.wrench_msg(0.0, a.q_x), "/mixer/saturation", fmax, tmax)
        inputs.check_controls(convert.motor_msg(0.0, a.controls, x500.n_rotors), x500)


def test_sensor_samples_stay_within_what_the_controllers_accept():
    """A tumbling, falling vehicle beyond the sensors' ranges (50 rad/s, 20 g, 2 km below):
    the IMU saturates at its full scale and the mo-cap within the plausible volume, so the
    controllers take every sample."""
    st = node_rules.sensor_emulator(default_params("sensor_emulator"))
    w, f = np.array([50.0, -50.0, 0.0]), np.array([0.0, 0.0, 20 * 9.81])
    far = State(np.array([0.0, 0.0, -2000.0]), np.zeros(3), Q1, w)
    n = 0
    for k in range(20):
        t = k * TS
        s = st.imu_step(t, w, f)
        if s is not None:
            inputs.check_imu(convert.imu_msg(s))
            n += 1
        for m in st.mocap_step(t, far):
            inputs.check_mocap(convert.mocap_msg(m))
            n += 1
    assert n >= 20


def test_published_truth_stays_within_what_the_sensor_emulator_accepts():
    """The simulator's truth of a vehicle spinning at 2000 rad/s, 5e6 m away at 2e6 m/s with
    2e4 m/s^2 specific force: /sim/imu and /sim/odom pass the sensor emulator's checks."""
    s = State(np.array([5e6, 0.0, -5e6]), np.array([2e6, 2e6, 0.0]), Q1,
              np.array([2000.0, 0.0, -2000.0]))
    raw = TruthSample(1.0, s, True, True, np.array([0.0, 2e4, 0.0]))
    ts = getattr(raw, "bounded", lambda: raw)()  # what dynamics_sim publishes
    inputs.check_imu(convert.truth_imu(ts.t, ts.state, ts.specific_force), "/sim/imu",
                     truth=True)
    inputs.check_odometry(convert.odometry(ts.t, ts.state))
    inside = TruthSample(1.0, State.hover(np.zeros(3), 0.0), True, True, np.zeros(3))
    assert getattr(inside, "bounded", lambda: None)() is inside


# ----------------------------------------------------------------------------- (d)
def test_one_quaternion_tolerance_for_the_check_and_the_estimator():
    """A mo-cap quaternion passes the node's check exactly when the estimator takes it (a
    pose the check lets through can no longer make every tick refused while it is held)."""
    for n in np.linspace(0.985, 1.015, 61):
        q = np.array([0.0, 0.0, 0.0, n])
        try:
            inputs.check_mocap(convert.pose_msg(1.0, [0.0, 0.0, 0.0], q))
            checked = True
        except InputError:
            checked = False
        est = Estimator(EstimatorParams())
        try:
            est.correct_mocap(1.0, np.zeros(3), q)
            taken = True
        except InputError:
            taken = False
        assert checked == taken, n
    with pytest.raises(InputError, match=r"norm 1.005"):
        inputs.check_mocap(convert.pose_msg(1.0, [0, 0, 0], [0.0, 0.0, 0.0, 1.005]))


def test_the_same_tolerance_for_setpoints_and_odometry():
    """Setpoints and the simulator's odometry use the same unit-quaternion tolerance."""
    from quad_control.loop.stages import SetpointSchedule

    q = [0.0, 0.0, 0.0, 1.005]
    with pytest.raises(InputError):
        SetpointSchedule().add(0.0, [0, 0, 0], q)
    m = convert.odometry(0.0, State(np.zeros(3), np.zeros(3), np.array(q), np.zeros(3)))
    with pytest.raises(InputError, match=r"norm"):
        inputs.check_odometry(m)
    assert math.isclose(inputs.LIMITS.quat_norm_tol, 1e-3)


def test_repeated_log_lines_are_throttled_with_the_number_not_logged():
    """One line per kind per period of wall time; the next one says how many were not
    logged; another kind is logged at once."""
    from quad_control.nodes.throttle import LogThrottle

    now = [0.0]
    th = LogThrottle(1.0, clock=lambda: now[0])
    assert th.admit("tick refused") == 0
    assert all(th.admit("tick refused") is None for _ in range(500))
    assert th.admit("reset") == 0
    now[0] = 1.0
    assert th.admit("tick refused") == 500


@pytest.fixture()
def rclpy_ctx():
    import rclpy

    from quad_control.ros.graph import free_domain_id

    rclpy.init(domain_id=free_domain_id(),
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    yield
    rclpy.try_shutdown()


class _Log:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def __getattr__(self, level):
        return lambda text: self.lines.append((level, text))


@pytest.mark.parametrize("node", ["rate_controller", "cascade_controller"])
def test_tick_refused_is_logged_throttled(rclpy_ctx, node):
    """A stage that refuses every tick (a fault the checks did not catch): 200 ticks give
    one "tick refused" line, not 200, and nothing else changes."""
    import importlib

    mod = importlib.import_module(f"quad_control.nodes.{node}")
    cls = next(c for c in vars(mod).values()
               if isinstance(c, type) and getattr(c, "NODE_NAME", "") == node)
    n = cls()
    log = _Log()
    n.get_logger = lambda: log

    def refuse(*_a):
        raise InputError("estimator.mocap_quaternion: norm 1.005, allowed: 1 +- 0.001")

    n.stage.on_tick = refuse
    try:
        for k in range(200):
            t = k * TS
            n.push("imu", convert.imu_msg(ImuSample(t, np.zeros(3), np.array([0, 0, 9.81]))))
            if node == "cascade_controller":
                n.push("mocap", convert.pose_msg(t, [0.0, 0.0, 0.0], Q1))
            else:
                n.push("sp", convert.rates_setpoint_msg(CascadeCommand(t, 19.6, np.zeros(3),
                                                                       Q1)))
    finally:
        n.destroy_node()
    refused = [t for _, t in log.lines if "tick refused" in t]
    assert len(refused) == 1, log.lines[:5]
