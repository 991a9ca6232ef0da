"""Ground contact of the plant (quad_sim/ground.py): rest, lift-off, touchdown, crash, energy."""

from __future__ import annotations

import numpy as np
import pytest

from quad_control.config import load_airframe
from quad_sim.airframe import Airframe
from quad_sim.dynamics import QuadrotorDynamics, State
from quad_sim.ground import CRASH, LIFTOFF, TOUCHDOWN, GroundParams
from quad_sim.validation import InputError


def _on_ground(name: str, height: float = 0.0, drop: float = 0.0, **kw) -> QuadrotorDynamics:
    af = load_airframe(name)
    z = height - float(af.feet[:, 2].min()) + drop
    dyn = QuadrotorDynamics(af, 1e-3, State.hover((0.0, 0.0, z)),
                            motor_thrusts=np.zeros(af.n_rotors),
                            ground=GroundParams(height_m=height, **kw))
    u = np.zeros(af.n_controls)
    dyn.set_actuator_commands(u)
    return dyn


def _energy(dyn: QuadrotorDynamics) -> float:
    af = dyn.airframe
    s = dyn.state
    kin = 0.5 * af.mass * float(s.velocity @ s.velocity)
    rot = 0.5 * float(s.angular_velocity @ af.inertia @ s.angular_velocity)
    return kin + rot + af.mass * af.gravity * float(s.position[2]) + dyn.ground.energy(dyn._s)


@pytest.mark.parametrize("name", ["x500", "tiltquad"])
def test_rests_still(name):
    """Motors off on the ground: after settling no drift and no jitter above 1 mm (here far
    below), the specific force is +g up, the static deflection is the chosen one."""
    dyn = _on_ground(name, height=0.5)
    dyn.step(1000)
    p0 = dyn.state.position
    track = []
    for _ in range(2000):
        dyn.step()
        track.append(dyn.state.position)
    track = np.array(track)
    assert np.ptp(track, axis=0).max() < 1e-6
    assert np.abs(track[-1] - p0).max() < 1e-6
    af = dyn.airframe
    foot_z = track[-1][2] + af.feet[:, 2].min()
    assert 0.5 - foot_z == pytest.approx(0.002, rel=0.05)  # static_deflection_m
    assert dyn.linear_acceleration_body() == pytest.approx([0, 0, af.gravity], abs=0.02)
    assert [e.kind for e in dyn.ground.events] == [TOUCHDOWN]
    assert not dyn.ground.crashed


def test_lifts_off_and_touches_down():
    """Thrust above the weight lifts off (a liftoff event); thrust off again: it falls back,
    touches down below the crash speed and comes to rest."""
    dyn = _on_ground("x500")
    dyn.step(500)
    af = dyn.airframe
    dyn.set_motor_commands(af.hover_thrusts * 1.3)
    dyn.step(400)
    kinds = [e.kind for e in dyn.ground.events]
    assert kinds == [TOUCHDOWN, LIFTOFF]
    assert dyn.state.position[2] > 0.2
    dyn.set_motor_commands(af.hover_thrusts * 0.9)
    dyn.step(5000)
    ev = dyn.ground.events
    assert [e.kind for e in ev[:3]] == [TOUCHDOWN, LIFTOFF, TOUCHDOWN]
    assert 0.0 < ev[2].speed < 2.0
    assert not dyn.ground.crashed
    assert abs(dyn.state.velocity).max() < 1e-3


def test_crash_on_fast_touchdown():
    """A free fall from 0.5 m touches down at ~3.1 m/s > crash_speed_m_s: a crash event that
    names the speed and the bound; from 0.1 m (1.4 m/s) none."""
    dyn = _on_ground("x500", drop=0.5)
    dyn.step(600)
    crash = [e for e in dyn.ground.events if e.kind == CRASH]
    assert len(crash) == 1 and dyn.ground.crashed
    assert crash[0].speed == pytest.approx(np.sqrt(2 * 9.81 * 0.5), rel=0.02)
    assert "crash_speed_m_s = 2" in crash[0].reason
    soft = _on_ground("x500", drop=0.1)
    soft.step(600)
    assert not soft.ground.crashed
    assert soft.ground.events[0].speed == pytest.approx(np.sqrt(2 * 9.81 * 0.1), rel=0.02)


def test_crash_on_tilt():
    """Touching with a tilt beyond crash_tilt_deg is a crash."""
    af = load_airframe("x500")
    q = np.array([np.sin(np.radians(35)), 0.0, 0.0, np.cos(np.radians(35))])  # 70 deg roll
    dyn = QuadrotorDynamics(af, 1e-3, State(np.array([0.0, 0.0, 0.2]), np.zeros(3), q,
                                            np.zeros(3)),
                            motor_thrusts=np.zeros(4), ground=GroundParams())
    dyn.set_motor_commands(np.zeros(4))
    dyn.step(500)
    crash = [e for e in dyn.ground.events if e.kind == CRASH]
    assert crash and "tilt" in crash[0].reason and crash[0].tilt_deg > 60


def test_energy_does_not_grow():
    """A drop with bounces and a tilted landing: the mechanical energy (kinetic, potential,
    springs) never grows (the contact only dissipates)."""
    af = load_airframe("x500")
    q = np.array([np.sin(np.radians(5)), 0.0, 0.0, np.cos(np.radians(5))])
    dyn = QuadrotorDynamics(af, 1e-3, State(np.array([0.0, 0.0, 0.4]), np.array([0.3, 0, 0]),
                                            q, np.array([0.0, 0.5, 0.0])),
                            motor_thrusts=np.zeros(4),
                            ground=GroundParams(damping_ratio=0.2))
    dyn.set_motor_commands(np.zeros(4))
    e = [_energy(dyn)]
    for _ in range(2000):
        dyn.step()
        e.append(_energy(dyn))
    e = np.array(e)
    assert np.diff(e).max() < 1e-6 * abs(e).max()
    assert e[-1] < e[0] - 1.0  # the impact dissipated energy


def test_friction_holds_and_slides():
    """A horizontal force below mu m g holds the vehicle (no creep), above it it slides."""
    dyn = _on_ground("x500")
    dyn.step(500)
    af = dyn.airframe
    x0 = dyn.state.position[0]
    dyn.set_disturbance(force_world=(0.5 * 0.8 * af.mass * af.gravity, 0, 0))
    dyn.step(1000)
    x1 = dyn.state.position[0]
    dyn.step(2000)
    assert abs(x1 - x0) < 5e-3  # the feet's tangential springs
    assert abs(dyn.state.position[0] - x1) < 1e-6  # and no creep
    dyn.set_disturbance(force_world=(1.2 * 0.8 * af.mass * af.gravity, 0, 0))
    dyn.step(1000)
    assert dyn.state.position[0] - x0 > 0.5


def test_refusals_and_defaults():
    """No ground: nothing changes (the plant without ground is the same object path); a
    contact too stiff for the step is refused naming the bound; landing_gear_m is read."""
    af = load_airframe("x500")
    a = QuadrotorDynamics(af, 1e-3)
    b = QuadrotorDynamics(af, 1e-3, ground=GroundParams(height_m=-100.0))
    a.step(200)
    b.step(200)
    assert a.state.as_vector().tolist() == b.state.as_vector().tolist()
    with pytest.raises(InputError, match="static_deflection_m"):
        QuadrotorDynamics(af, 1e-2, ground=GroundParams(static_deflection_m=1e-4))
    with pytest.raises(InputError, match=r"ground\.friction"):
        GroundParams(friction=-1)
    import yaml

    from quad_control.config import airframe_path
    data = yaml.safe_load(airframe_path("x500").read_text())
    data["landing_gear_m"] = [[0.1, 0.1, -0.2], [-0.1, 0.1, -0.2], [0.0, -0.1, -0.2]]
    assert Airframe.from_dict(data).feet.shape == (3, 3)
    data["landing_gear_m"] = [[0.1, 0.1, 0.2]] * 3
    with pytest.raises(InputError, match="landing_gear_m"):
        Airframe.from_dict(data)
