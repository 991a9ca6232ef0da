"""The plug-in interfaces of quad_control.interfaces, each exercised by a second implementation:
an airframe with tilt servos (state-dependent effectiveness, a 6-actuator control vector), a
state-space rate controller from a design file, another attitude law, and a thrust-and-torque
controller of the paper-003 kind."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from quad_control.blocks import DiscreteStateSpace, PIDBlock
from quad_control.cascade import Cascade, CascadeParams
from quad_control.cascade.attitude import make_attitude_controller, register
from quad_control.config import airframe_path, default_params
from quad_control.interfaces import (
    AttitudeAltitudeReference,
    AttitudeController,
    Linearizable,
    Mixer,
    RateController,
    SupportsInjection,
    ThrustTorqueController,
    wrench_from_yc,
)
from quad_control.mixer import MixerSpec, make_mixer
from quad_control.rate import make_rate_controller
from quad_control.rate.statespace import save_design
from quad_sim.airframe import Airframe
from quad_sim.dynamics import QuadrotorDynamics
from quad_sim.rotation import quat_from_euler
from quad_sim.validation import InputError

TS = 0.004


# ----------------------------------------------------------------------------- actuators
def tilt_airframe() -> Airframe:
    """The x500 with rotors 2 and 4 (back-left, front-right) on servos that tilt them about
    their arm: a yaw torque from tilting, and a control vector of 4 thrusts + 2 angles."""
    data = yaml.safe_load(airframe_path("x500").read_text())
    data = copy.deepcopy(data)
    data["name"] = "x500_tilt"
    for i in (1, 3):
        p = np.array(data["rotors"][i]["position_m"], float)
        arm = (p / np.linalg.norm(p)).tolist()
        data["rotors"][i]["tilt"] = {"axis": arm, "angle_min_deg": -30.0, "angle_max_deg": 30.0,
                                     "time_constant_s": 0.02, "rate_max_deg_s": 300.0}
    return Airframe.from_dict(data, "x500_tilt")


def test_tilt_airframe_effectiveness_is_the_jacobian_of_the_wrench():
    af = tilt_airframe()
    assert af.servos == (1, 3) and af.n_controls == 6
    x = np.array([4.0, 5.0, 4.5, 5.5, 0.2, -0.1])
    J = af.effectiveness_at(x)
    h = 1e-6
    fd = np.column_stack([(af.wrench(x + h * e) - af.wrench(x - h * e)) / (2 * h)
                          for e in np.eye(6)])
    np.testing.assert_allclose(J, fd, atol=1e-8)
    # at zero tilt the rotor columns are the fixed-rotor wrench matrix
    np.testing.assert_allclose(af.wrench_matrix_at([0.0, 0.0]), af.wrench_matrix, atol=0)


def test_tilt_servo_follows_its_command_with_the_rate_limit():
    af = tilt_airframe()
    dyn = QuadrotorDynamics(af, 1e-3)
    dyn.set_actuator_commands(np.concatenate([af.hover_thrusts, [0.6, -0.6]]))  # > 30 deg
    dyn.step(10)
    a = dyn.actuator_state[4:]
    np.testing.assert_allclose(a, [np.radians(3.0), -np.radians(3.0)], atol=1e-12)  # 300 deg/s
    dyn.step(990)
    np.testing.assert_allclose(dyn.actuator_state[4:], np.radians([30.0, -30.0]), atol=1e-6)
    # tilted thrust axes yaw the vehicle
    assert abs(dyn.state.angular_velocity[2]) > 1e-3


def test_inverse_mixer_allocates_six_controls_on_four_axes():
    af = tilt_airframe()
    mixer = make_mixer(MixerSpec(), af)
    assert isinstance(mixer, Mixer)
    y = np.array([af.mass * af.gravity, 0.05, -0.02, 0.03])
    a = mixer.allocate(wrench_from_yc(y), af.hover_controls)
    assert a.controls.shape == (6,)
    X = af.effectiveness_at(af.hover_controls)[list(af.controlled_axes)]
    np.testing.assert_allclose(X @ a.controls, y, atol=1e-12)
    assert not a.any_saturated
    assert np.all(a.q_x[2:] == 0.0)
    # q_X is demanded minus allocated on every axis, also the uncontrolled lateral force
    np.testing.assert_allclose(a.q_x[:2], -(af.effectiveness_at(af.hover_controls) @
                                            a.controls)[:2], atol=1e-12)
    with pytest.raises(InputError, match=r"mixer\.method 'thrust_raising' cannot allocate "
                                         r"with mixer\.effectiveness 'airframe'.*not linear"):
        make_mixer(MixerSpec("thrust_raising"), af)


# ----------------------------------------------------------------------------- rate loop
def _pid_params() -> dict:
    p = default_params("rate_controller")
    return {k.split(".", 1)[1]: v for k, v in p.items() if k.startswith("pid.")}


def test_pid_linear_model_is_exactly_its_update():
    pid = make_rate_controller("pid", _pid_params(), TS)
    assert isinstance(pid, RateController)
    assert isinstance(pid, SupportsInjection) and isinstance(pid, Linearizable)
    m = pid.linear_model()
    x = np.zeros(m.nstates)
    rng = np.random.default_rng(1)
    for _ in range(200):
        sp, w = rng.normal(size=3), rng.normal(size=3)
        u = np.concatenate([sp, w])
        np.testing.assert_allclose(pid.update(sp, w, TS), m.output(x, u), atol=1e-12)
        x = m.next_state(x, u)
        np.testing.assert_allclose(pid.state, x, atol=1e-12)


def test_state_space_rate_controller_from_a_design_file(tmp_path):
    pid = make_rate_controller("pid", _pid_params(), TS)
    design = save_design(tmp_path / "pid_as_ss.yaml", pid.linear_model(), airframe="x500")
    af = Airframe.from_dict(yaml.safe_load(airframe_path("x500").read_text()), "x500")
    ss = make_rate_controller("statespace", {"design": str(design)}, TS, airframe=af)
    # any linear rate controller takes the AW filter's injection (docs/aw_derivation.md, sec. 5)
    assert isinstance(ss, RateController) and isinstance(ss, SupportsInjection)
    ref = make_rate_controller("pid", _pid_params(), TS)
    rng = np.random.default_rng(2)
    for _ in range(100):
        sp, w = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(ss.update(sp, w, TS), ref.update(sp, w, TS), atol=1e-12)
    # a skipped tick: the state first advances on the previous (held) input
    sys_ = ss.linear_model()
    x, u_prev = ss.state, ss._u_prev
    sp, w = rng.normal(size=3), rng.normal(size=3)
    x = sys_.next_state(x, u_prev)
    u = np.concatenate([sp, w])
    np.testing.assert_allclose(ss.update(sp, w, 2 * TS), sys_.output(x, u), atol=1e-12)
    with pytest.raises(InputError, match=r"made for another sample time; .*dt: 0\.004 -> 0\.002"):
        make_rate_controller("statespace", {"design": str(design)}, 0.002)
    with pytest.raises(InputError,
                       match=r"made for another airframe; .*airframe: 'x500' -> 'x500_tilt'"):
        make_rate_controller("statespace", {"design": str(design)}, TS, airframe=tilt_airframe())
    make_rate_controller("statespace", {"design": str(design)}, TS, needs_injection=True)
    with pytest.raises(InputError, match="no such file"):
        make_rate_controller("statespace", {"design": str(tmp_path / "none.yaml")}, TS)


def test_an_aw_design_refuses_a_rate_controller_without_injection(monkeypatch):
    """A plug-in that satisfies RateController but has no ``inject`` is refused when the
    configuration has an AW design, naming the parameter and what is missing."""
    from quad_control.rate import base

    class NoInjection:
        name, ts, state = "plain", TS, np.zeros(0)

        def update(self, sp, w, dt):
            return np.zeros(3)

        def reset(self):
            pass

    monkeypatch.setattr(base.RATE_CONTROLLERS, "make", lambda name, **kw: NoInjection())
    assert make_rate_controller("plain", {}, TS).update(None, None, TS).shape == (3,)
    with pytest.raises(InputError, match=r"rate_controller\.type: 'plain' takes no anti-windup"):
        make_rate_controller("plain", {}, TS, needs_injection=True)


def test_missing_parameter_section_is_an_input_error():
    with pytest.raises(InputError, match=r"rate_controller\.pid\.kp: missing"):
        make_rate_controller("pid", {}, TS)
    with pytest.raises(InputError, match="unknown"):
        make_rate_controller("magic", {}, TS)


def test_pid_uses_the_elapsed_time():
    b = PIDBlock([1.0], [2.0], [0.0], [10.0], TS)
    b.update(np.array([1.0]), np.array([0.0]), 3 * TS)
    assert b.integ[0] == pytest.approx(2.0 * 3 * TS)
    c = PIDBlock([1.0], [2.0], [0.0], [10.0], TS)
    c.update(np.array([1.0]), np.array([0.0]))
    assert c.integ[0] == 2.0 * TS


def test_discrete_state_space_checks_shapes():
    with pytest.raises(InputError, match="B"):
        DiscreteStateSpace(np.eye(2), np.zeros((3, 1)), np.zeros((1, 2)), np.zeros((1, 1)), TS)
    with pytest.raises(InputError, match="dt"):
        DiscreteStateSpace(np.eye(1), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)), 0.0)
    s = DiscreteStateSpace(np.eye(1), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)), TS)
    assert (s.nstates, s.ninputs, s.noutputs, s.dt) == (1, 1, 1, TS)
    assert s.to_control().dt == TS


# ----------------------------------------------------------------------------- attitude
@register("test_reduced")
class ReducedAttitude:
    """A second law: body-rate setpoint from the tilt error only (no yaw), with a limit."""

    name = "test_reduced"

    def __init__(self, kp, rate_max: float = 1.0) -> None:
        self.kp = np.asarray(kp, float)
        self.rate_max = rate_max

    def update(self, attitude, attitude_sp, yaw_rate_ff: float = 0.0):
        from quad_sim.rotation import quat_to_rot

        z, zd = quat_to_rot(attitude)[:, 2], quat_to_rot(attitude_sp)[:, 2]
        e = quat_to_rot(attitude).T @ np.cross(z, zd)
        w = self.kp * e
        w[2] = yaw_rate_ff
        return np.clip(w, -self.rate_max, self.rate_max)


def test_second_attitude_law_plugs_into_the_cascade(x500):
    law = make_attitude_controller("test_reduced", [8.0, 8.0, 4.0], rate_max=0.5)
    assert isinstance(law, AttitudeController)
    q = quat_from_euler(0.3, 0.0, 0.0)
    w = law.update(q, np.array([0.0, 0.0, 0.0, 1.0]))
    assert w[0] == -0.5 and w[2] == 0.0
    params = CascadeParams.from_params(default_params("cascade_controller"))
    c = Cascade(params, x500, attitude_law="test_reduced")
    out = c.update(np.zeros(3), np.zeros(3), q, np.zeros(3), 0.0)
    assert abs(out.rate_sp[0]) <= 1.0
    with pytest.raises(InputError, match="unknown"):
        Cascade(params, x500, attitude_law="magic")
    # the cascade's yaw-rate feed-forward reaches a plugged-in law (keyword yaw_rate_ff) only
    # with cascade_controller.yaw_rate_ff
    ff = CascadeParams.from_params({**default_params("cascade_controller"), "yaw_rate_ff": True})
    for p, expected in ((params, 0.0), (ff, 0.3)):
        c = Cascade(p, x500, attitude_law="test_reduced")
        assert c.update(np.zeros(3), np.zeros(3), q, np.zeros(3), 0.0, 0.3).rate_sp[2] == expected


def test_runtime_gain_change_keeps_every_cascade_state(x500):
    p = default_params("cascade_controller")
    c = Cascade(CascadeParams.from_params(p), x500)
    c.update(np.zeros(3), np.zeros(3), np.array([0, 0, 0, 1.0]), np.array([1.0, 2, 3]), 0.5)
    state, b2 = c.state.copy(), c.position._b2_prev.copy()
    p["kp_vel"] = [5.0, 5.0, 9.0]
    c.set_gains(CascadeParams.from_params(p))
    np.testing.assert_array_equal(c.state, state)
    np.testing.assert_array_equal(c.position._b2_prev, b2)
    assert c.position.velocity_pid.kp[0] == 5.0


# ----------------------------------------------------------------------------- paper-003 kind
class AltitudeAttitudePD:
    """A minimal thrust-and-torque law: PD on altitude and on each Euler angle."""

    name = "test_pd"

    def __init__(self, mass: float, gravity: float, inertia: np.ndarray, ts: float) -> None:
        self.m, self.g, self.J, self.ts = mass, gravity, np.diag(inertia), ts

    def reset(self) -> None:
        pass

    def update(self, reference, position, velocity, attitude, rate, dt):
        from quad_sim.rotation import euler_from_quat

        e = reference.euler - np.array(euler_from_quat(attitude))
        tau = self.J * (36.0 * e + 12.0 * (reference.euler_rate - rate))
        ez = reference.altitude - position[2]
        T = self.m * (self.g + 4.0 * ez + 4.0 * (reference.climb_rate - velocity[2]))
        return np.array([T, *tau])


def test_thrust_torque_controller_interface(x500):
    ctrl = AltitudeAttitudePD(x500.mass, x500.gravity, x500.inertia, TS)
    assert isinstance(ctrl, ThrustTorqueController)
    ref = AttitudeAltitudeReference(euler=np.zeros(3), altitude=0.0)
    y = ctrl.update(ref, np.zeros(3), np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(3), TS)
    np.testing.assert_allclose(y, [x500.mass * x500.gravity, 0, 0, 0])
    a = make_mixer(MixerSpec(), x500).allocate(wrench_from_yc(y))
    np.testing.assert_allclose(a.controls, x500.hover_thrusts, atol=1e-12)
