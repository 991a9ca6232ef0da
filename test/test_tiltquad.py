"""The tiltquad of "Robust attitude control of an uncommon quadrotor": geometry, the numbers
derived from its mass breakdown, the linearisation against a finite difference of the nonlinear
wrench, the sign structure of the paper's (3), hover, and a provisional closed-loop hover."""

import dataclasses
import math

import numpy as np
import pytest

from quad_control.config import load_airframe
from quad_sim.airframe import Airframe, PlantErrors
from quad_sim.dynamics import QuadrotorDynamics, State
from quad_sim.tiltquad_design import derived

FZ, TX, TY, TZ = 2, 3, 4, 5


@pytest.fixture(scope="module")
def tq() -> Airframe:
    return load_airframe("tiltquad")


@pytest.fixture(scope="module")
def nominal(tq) -> Airframe:
    return dataclasses.replace(tq, plant_errors=None)


def test_file_holds_the_derived_numbers(tq):
    d = derived()
    assert d["mass"] == pytest.approx(2.7, abs=1e-12) and tq.mass == 2.7
    np.testing.assert_allclose(np.diag(tq.inertia), np.diag(d["inertia"]), rtol=5e-4)
    np.testing.assert_allclose(d["inertia"] - np.diag(np.diag(d["inertia"])), 0.0, atol=1e-12)
    for r, p in zip(tq.rotors, d["positions"], strict=True):
        np.testing.assert_allclose(r.position, p, atol=1e-5)
    for i, tag in ((0, "b"), (1, "s"), (2, "b"), (3, "s")):
        r = tq.rotors[i]
        assert r.sigma == pytest.approx(d[f"sigma_{tag}"], rel=5e-4)
        assert r.thrust_max == pytest.approx(d[f"T_max_{tag}"], rel=5e-4)
        assert r.thrust_factor == pytest.approx(d[f"k_f{tag}"], rel=1e-3)
        assert r.tau_up == r.tau_down == pytest.approx(d[f"tau_{tag}"], rel=1e-3)
        assert r.motor_lag == "speed"
    for i in (1, 3):
        assert tq.rotors[i].tilt.mode_hz == pytest.approx(d["mode_hz"], rel=1e-3)
        assert tq.rotors[i].tilt.mode_damping == d["mode_damping"]


def test_geometry(tq):
    r = tq.rotors
    assert [x.spin for x in r] == [-1, -1, 1, 1]  # 1, 2 clockwise; 3, 4 counter-clockwise
    assert tq.servos == (1, 3) and tq.n_controls == 6
    assert r[0].position[0] > 0 and r[2].position[0] < 0  # large rotors front / back
    assert r[1].position[1] > 0 and r[3].position[1] < 0  # small rotors left / right
    assert r[0].thrust_max > 2 * r[1].thrust_max
    for i in (1, 3):
        np.testing.assert_array_equal(r[i].tilt.axis, [0.0, 1.0, 0.0])  # the rotor's own y
        a = r[i].axis_at(math.radians(10.0))
        np.testing.assert_allclose(a, [math.sin(math.radians(10)), 0, math.cos(math.radians(10))],
                                   atol=1e-15)
    # the large rotors are slower than the small ones
    assert r[0].tau_up > 1.5 * r[1].tau_up


def _numeric_jacobian(af, x, h=1e-6):
    J = np.zeros((6, af.n_controls))
    for k in range(af.n_controls):
        e = np.zeros(af.n_controls)
        e[k] = h
        J[:, k] = (af.wrench(x + e) - af.wrench(x - e)) / (2 * h)
    return J


@pytest.mark.parametrize("tilts_deg", [(0.0, 0.0), (12.0, -7.0), (-20.0, 18.0)])
def test_effectiveness_is_the_jacobian_of_the_wrench(tq, nominal, tilts_deg):
    for af in (nominal, tq.plant_model()):
        x = np.r_[af.hover_thrusts * np.array([1.1, 0.9, 1.05, 0.95]), np.radians(tilts_deg)]
        np.testing.assert_allclose(af.effectiveness_at(x), _numeric_jacobian(af, x),
                                   rtol=1e-7, atol=1e-8)


def test_linearisation_has_the_structure_of_paper_eq_3(nominal):
    """B-bar of (3) in the paper's inputs (w_i^2, alpha_2, alpha_4): the thrust columns of the
    Jacobian times k_f; the signs are the ones derived for this geometry (docs/tiltquad.md)."""
    af = nominal
    r = af.rotors
    kfb, kfs = r[0].thrust_factor, r[1].thrust_factor
    kdb, kds = kfb * r[0].sigma, kfs * r[1].sigma
    lb, ls, lsh = r[0].position[0], r[1].position[1], r[1].position[2]
    u = af.hover_controls
    w2, w4 = u[1] / kfs, u[3] / kfs  # squared hover speeds of the small rotors
    J = af.effectiveness_at(u)
    Bbar = J[[FZ, TX, TY, TZ]] @ np.diag([kfb, kfs, kfb, kfs, 1.0, 1.0])
    expected = np.array([
        [kfb, kfs, kfb, kfs, 0.0, 0.0],
        [0.0, kfs * ls, 0.0, -kfs * ls, kds * w2, -kds * w4],
        [-kfb * lb, 0.0, kfb * lb, 0.0, kfs * lsh * w2, kfs * lsh * w4],
        [kdb, kds, -kdb, -kds, -kfs * ls * w2, kfs * ls * w4],
    ])
    np.testing.assert_allclose(Bbar, expected, rtol=1e-12, atol=1e-15)
    # the zero pattern of (3) exactly
    assert np.array_equal(Bbar == 0.0, expected == 0.0)
    # beyond (3): common tilt pushes forward (f_x); nothing acts on f_y
    np.testing.assert_allclose(J[0], [0, 0, 0, 0, u[1], u[3]], atol=1e-15)
    np.testing.assert_array_equal(J[1], 0.0)


def test_hover_is_an_equilibrium(nominal):
    af = nominal
    u = af.hover_controls
    T = u[:4]
    r = af.rotors
    # equal fraction of T_max; servos level
    np.testing.assert_allclose(T / af.thrust_max, T[0] / af.thrust_max[0], rtol=1e-15)
    np.testing.assert_array_equal(u[4:], 0.0)
    # the drag torques: the opposite spins of the pairs cancel them exactly
    drag = [-x.spin * x.sigma * t for x, t in zip(r, T, strict=True)]
    assert drag[0] + drag[2] == 0.0 and drag[1] + drag[3] == 0.0
    w = af.wrench(u)
    assert w[FZ] == pytest.approx(af.mass * af.gravity, rel=1e-15)
    np.testing.assert_allclose(w[[0, 1, TX, TY, TZ]], 0.0, atol=1e-15)
    dyn = QuadrotorDynamics(af, state=State.hover([0.0, 0.0, 1.0]))
    dyn.set_actuator_commands(u)
    dyn.step(3000)
    s = dyn.state
    np.testing.assert_allclose(s.position, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(s.angular_velocity, 0.0, atol=1e-13)


def test_tilting_cancels_unbalanced_drag(nominal):
    """A vehicle whose large rotors' drag does not cancel (rotor 1 with 20 % more sigma):
    the hover trim tilts the small rotors differentially, and their yaw torque cancels it."""
    rotors = list(nominal.rotors)
    rotors[0] = dataclasses.replace(rotors[0], sigma=rotors[0].sigma * 1.2)
    af = dataclasses.replace(nominal, rotors=tuple(rotors))
    u = af.hover_controls
    assert abs(u[4]) > 1e-3 and abs(u[5]) > 1e-3
    T = u[:4]
    drag_z = sum(-x.spin * x.sigma * t * x.axis_at(a)[2] for x, t, a in
                 zip(af.rotors, T, [0.0, u[4], 0.0, u[5]], strict=True))
    tilt_z = sum(np.cross(x.position, t * x.axis_at(a))[2] for x, t, a in
                 zip(af.rotors, T, [0.0, u[4], 0.0, u[5]], strict=True))
    assert drag_z > 1e-3  # the large rotors' net drag torque
    assert tilt_z == pytest.approx(-drag_z, rel=1e-9)
    w = af.wrench(u)
    np.testing.assert_allclose(w[[TX, TY, TZ]], 0.0, atol=1e-12)
    assert w[FZ] == pytest.approx(af.mass * af.gravity, rel=1e-12)


def test_plant_trim_balances_the_controlled_axes(tq):
    pl = tq.plant_model()
    u = pl.hover_controls
    w = pl.wrench(u)
    assert w[FZ] == pytest.approx(tq.mass * tq.gravity, rel=1e-12)
    np.testing.assert_allclose(w[[TX, TY, TZ]], 0.0, atol=1e-10)
    assert np.all(np.abs(u[4:]) < math.radians(5.0))  # a small trim
    assert np.all((u[:4] > 0) & (u[:4] < tq.thrust_max))


def test_plant_errors_are_seeded(tq):
    a, b = tq.plant_model(), tq.plant_model()
    for ra, rb in zip(a.rotors, b.rotors, strict=True):
        np.testing.assert_array_equal(ra.axis, rb.axis)
        np.testing.assert_array_equal(ra.position, rb.position)
    other = dataclasses.replace(tq, plant_errors=dataclasses.replace(tq.plant_errors, seed=16))
    assert not np.array_equal(other.plant_model().wrench_matrix, a.wrench_matrix)
    zero = dataclasses.replace(tq, plant_errors=PlantErrors(seed=3))
    np.testing.assert_array_equal(zero.plant_model().wrench_matrix, tq.wrench_matrix)


class _AtHover:
    """The inverse mixer, linearised about hover (actuator_state=None) instead of the previous
    command: see docs/tiltquad.md (the previous-command linearisation counts the tilt twice)."""

    def __init__(self, mixer):
        self.m, self.name = mixer, mixer.name

    def allocate(self, demand, actuator_state=None):
        return self.m.allocate(demand, None)


def test_tiltquad_hovers_in_the_cascade_with_a_provisional_pi():
    """The x500 cascade with a crude, provisional PI rate tuning (the paper's C_exp is another
    item): hover with the realistic plant (speed lag, modes, plant errors, sensor noise) and a
    10 deg yaw step at t = 3 s."""
    from quad_control.loop.closed_loop import ClosedLoop
    from quad_control.loop.configuration import build_config
    from quad_control.loop.scenario import scenario_from_dict

    sc = scenario_from_dict({"duration_s": 6.0, "airframe": "tiltquad", "setpoints": [
        {"t_s": 0.0, "position_m": [0, 0, 0], "yaw_deg": 0.0},
        {"t_s": 3.0, "position_m": [0, 0, 0], "yaw_deg": 10.0}]})
    ov = {"rate_controller": {"pid.kp": [0.38, 0.53, 0.21], "pid.ki": [1.0, 1.0, 0.13],
                              "pid.kd": [0.0, 0.0, 0.0]},
          "cascade_controller": {"kp_att": [4.0, 4.0, 2.0]}}

    class Loop(ClosedLoop):  # (sensors, control, mixer, disturbances): the mixer at hover
        def build_stages(self):
            s = list(super().build_stages())
            s[2] = _AtHover(s[2])
            return tuple(s)

    tr = Loop(build_config(sc, "baseline", ov)).run(sc)
    assert np.abs(tr.position).max() < 0.15
    assert not tr.saturated.any()
    assert math.degrees(tr.yaw[-1]) == pytest.approx(10.0, abs=0.5)
    assert np.abs(tr.angular_velocity[-250:]).max() < 0.1
