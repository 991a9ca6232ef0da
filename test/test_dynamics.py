"""Rigid-body dynamics: hover, free fall, torque-free spin, thrust bounds, motor lag."""

import math

import numpy as np
import pytest

from quad_sim.dynamics import QuadrotorDynamics, State
from quad_sim.rotation import quat_to_rot
from quad_sim.validation import InputError


def test_hover_is_an_exact_equilibrium(x500):
    dyn = QuadrotorDynamics(x500, state=State.hover([1.0, -2.0, 3.0], yaw=0.0))
    dyn.set_motor_commands(x500.hover_thrusts)
    dyn.step(10_000)
    s = dyn.state
    np.testing.assert_array_equal(s.position, [1.0, -2.0, 3.0])
    np.testing.assert_array_equal(s.velocity, 0.0)
    np.testing.assert_array_equal(s.angular_velocity, 0.0)
    np.testing.assert_array_equal(s.quaternion, [0, 0, 0, 1])


def test_free_fall_is_exact(x500):
    dyn = QuadrotorDynamics(x500, motor_thrusts=np.zeros(4))
    dyn.set_motor_commands(np.zeros(4))
    dyn.step(2000)
    s = dyn.state
    assert s.velocity[2] == pytest.approx(-9.81 * 2.0, rel=1e-12)
    assert s.position[2] == pytest.approx(-0.5 * 9.81 * 4.0, rel=1e-12)
    np.testing.assert_allclose(s.position[:2], 0.0, atol=0)


def test_torque_free_spin_conserves_momentum_and_energy(x500):
    """Zero thrust, asymmetric spin for 10 s at 1 kHz: |L| and E drift < 1e-9 (relative)."""
    w0 = np.array([3.0, -1.0, 5.0])
    dyn = QuadrotorDynamics(x500, state=State(np.zeros(3), np.zeros(3),
                                              np.array([0, 0, 0, 1.0]), w0),
                            motor_thrusts=np.zeros(4))
    dyn.set_motor_commands(np.zeros(4))
    J = x500.inertia

    def invariants():
        s = dyn.state
        L = quat_to_rot(s.quaternion) @ (J @ s.angular_velocity)
        return L, 0.5 * s.angular_velocity @ J @ s.angular_velocity

    L0, E0 = invariants()
    dyn.step(10_000)
    L1, E1 = invariants()
    assert np.linalg.norm(L1 - L0) / np.linalg.norm(L0) < 1e-9
    assert abs(E1 - E0) / E0 < 1e-9
    assert abs(np.linalg.norm(dyn.state.quaternion) - 1.0) < 1e-15


def test_thrust_bounds_hold_for_any_command(x500):
    rng = np.random.default_rng(1)
    dyn = QuadrotorDynamics(x500)
    tmax = x500.thrust_max
    for _ in range(300):
        dyn.set_motor_commands(rng.uniform(-100, 100, 4))
        dyn.step(3)
        T = dyn.motor_thrusts
        assert np.all(T >= 0.0) and np.all(T <= tmax)
        assert np.all(dyn.motor_commands >= 0.0) and np.all(dyn.motor_commands <= tmax)


def test_motor_lag_time_constants(x500):
    dyn = QuadrotorDynamics(x500, motor_thrusts=np.zeros(4))
    dyn.set_motor_commands(np.full(4, 8.0))
    dyn.step(25)
    tau_up, tau_down = x500.rotors[0].tau_up, x500.rotors[0].tau_down
    np.testing.assert_allclose(dyn.motor_thrusts, 8.0 * (1 - math.exp(-0.025 / tau_up)),
                               rtol=1e-12)
    dyn2 = QuadrotorDynamics(x500, motor_thrusts=np.full(4, 8.0))
    dyn2.set_motor_commands(np.zeros(4))
    dyn2.step(25)
    np.testing.assert_allclose(dyn2.motor_thrusts, 8.0 * math.exp(-0.025 / tau_down), rtol=1e-12)


def test_disturbance_force_accelerates(x500):
    dyn = QuadrotorDynamics(x500)
    dyn.set_disturbance(force_world=[2.0, 0.0, 0.0])
    dyn.step(1000)
    assert dyn.state.velocity[0] == pytest.approx(2.0 / x500.mass * 1.0, rel=1e-9)


def test_nonfinite_commands_refused(x500):
    dyn = QuadrotorDynamics(x500)
    with pytest.raises(InputError, match=r"motor_commands\[2\]"):
        dyn.set_motor_commands([1, 1, float("nan"), 1])
    np.testing.assert_array_equal(dyn.motor_commands, x500.hover_thrusts)
