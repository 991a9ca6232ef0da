"""PX4's sequential desaturation (quad_control/mixer/px4.py) against PX4's own test vectors, and
the edge cases every mixer must survive.

Ported test vectors (our own code; the cases and expected values are PX4's):

* PX4-Autopilot ``src/modules/control_allocator/ControlAllocation/
  ControlAllocationSequentialDesaturationTest.cpp`` (commit
  80240c10893f374b3a49331d03aeba334795674f, 2024), the seven airmode-disabled cases on PX4's
  quad-x test geometry; algorithm read at ``ControlAllocationSequentialDesaturation.cpp`` commit
  1bdcb161cead7bb7e48ba8f27aec3c7c674500b4.
* PX4-Autopilot ``src/lib/mixer/MultirotorMixer/mixer_multirotor.py`` (commit
  c307a046f9370f7a4016a6eeeaa5ef2a30549eae), the generator of the sequential-desaturation
  mixer tests (``test_mixer_multirotor``) for airmodes none / rp / rpy: its five normalised
  allocation matrices (quad_x, quad_wide, hex_x, hex_cox, octa_plus), its 13 roll/pitch/yaw
  inputs times 5 thrusts, and its expected outputs, which the script computes with its
  reference algorithm; :func:`_reference` below re-expresses that reference (thresholds 1e-6,
  yaw headroom +0.15, thrust "reduce only" by rejecting any increase), outputs clipped to
  [0, 1], compared with tolerance 1e-4 like the C++ test.
"""

from __future__ import annotations

import numpy as np
import pytest

from quad_control.interfaces import wrench_from_yc
from quad_control.mixer import MixerSpec, make_mixer
from quad_control.mixer.px4 import normalized_allocation, sequential_desaturation
from quad_control.nodes import convert, inputs
from quad_sim.airframe import Airframe
from quad_sim.validation import InputError

PX4_TOL = 1e-4  # EXPECT_NEAR_TOL of ControlAllocationSequentialDesaturationTest.cpp


def px4(airmode: int) -> MixerSpec:
    """PX4's sequential desaturation with MC_AIRMODE = airmode, on the airframe's effectiveness."""
    return MixerSpec("sequential_desaturation",
                     options={"sequential_desaturation.airmode": airmode})


AIRMODE0, AIRMODE1, AIRMODE2 = px4(0), px4(1), px4(2)
PX4_MIXERS = [AIRMODE0, AIRMODE1, AIRMODE2]
ALL_MIXERS = [MixerSpec("inverse"), MixerSpec("thrust_raising"), *PX4_MIXERS]


# --------------------------------------------------------------------------------------------
# ControlAllocationSequentialDesaturationTest.cpp
def _px4_quad_x_effectiveness() -> np.ndarray:
    """make_quad_x_effectiveness(): rotors at (1, 1), (-1, -1), (1, -1), (-1, 1) [FRD], axis
    (0, 0, -1), thrust coefficient 1, moment ratio +0.05, +0.05, -0.05, -0.05; PX4's
    ActuatorEffectivenessRotors: moment = ct p x a - ct km a, thrust = ct a."""
    pos = [(1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0)]
    km = [0.05, 0.05, -0.05, -0.05]
    axis = np.array([0.0, 0.0, -1.0])
    B = np.zeros((6, 4))
    for i, ((x, y), k) in enumerate(zip(pos, km, strict=True)):
        B[0:3, i] = np.cross([x, y, 0.0], axis) - k * axis
        B[3:6, i] = axis
    return B


# (test name, control setpoint (roll, pitch, yaw, thrust_x, thrust_y, thrust_z), expected)
_YAW_DIFF = 0.02 * 5.0  # YAW_CONTROL_SP * YAW_EFFECTIVENESS_FACTOR
_OVERAGE = 3.0 / 4 + 2.0 / 4 - 1  # ReducedThrustAndPitch
PX4_CASES = [
    ("AirmodeDisabledOnlyYaw", [0, 0, 1, 0, 0, 0], [0.0] * 4),
    ("AirmodeDisabledThrustZ", [0, 0, 0, 0, 0, -0.75], [0.1875] * 4),
    ("AirmodeDisabledThrustAndYaw", [0, 0, 0.02, 0, 0, -0.75],
     [0.1875 + _YAW_DIFF] * 2 + [0.1875 - _YAW_DIFF] * 2),
    ("AirmodeDisabledThrustAndSaturatedYaw", [0, 0, 0.25, 0, 0, -0.75], [0.375, 0.375, 0, 0]),
    ("AirmodeDisabledThrustAndPitch", [0, 0.1, 0, 0, 0, -0.75],
     [0.1875 + 0.025, 0.1875 - 0.025, 0.1875 + 0.025, 0.1875 - 0.025]),
    ("AirmodeDisabledReducedThrustAndYaw", [0, 0, 1, 0, 0, -3.2],
     [0.8 + (1.15 - 0.8) - 0.15] * 2 + [0.8 - (1.15 - 0.8) - 0.15] * 2),
    ("AirmodeDisabledReducedThrustAndPitch", [0, 2, 0, 0, 0, -3.0],
     [0.75 + 0.5 - _OVERAGE, 0.75 - 0.5 - _OVERAGE, 0.75 + 0.5 - _OVERAGE,
      0.75 - 0.5 - _OVERAGE]),
]


@pytest.mark.parametrize("name, control, expected", PX4_CASES, ids=[c[0] for c in PX4_CASES])
def test_px4_control_allocation_sequential_desaturation_cases(name, control, expected):
    mix, _ = normalized_allocation(_px4_quad_x_effectiveness(), normalize=False)
    u, _ = sequential_desaturation(mix, control, np.zeros(4), np.ones(4), airmode=0)
    np.testing.assert_allclose(u, expected, atol=PX4_TOL)


def _px4_test_airframe() -> Airframe:
    """PX4's test geometry as an airframe of this package (FLU: y and z flipped; PX4's moment
    ratio +0.05 about z down is spin +1, sigma 0.05 here), thrust_max 1 N per rotor."""
    rotors = []
    for (x, y), spin in zip([(1, 1), (-1, -1), (1, -1), (-1, 1)], [1, 1, -1, -1], strict=True):
        rotors.append({"position_m": [float(x), -float(y), 0.0], "axis": [0, 0, 1],
                       "spin": spin, "sigma_m": 0.05, "thrust_max_n": 1.0,
                       "tau_up_s": 0.01, "tau_down_s": 0.01})
    return Airframe.from_dict({"name": "px4_test_quad_x", "mass_kg": 0.2, "gravity_m_s2": 9.81,
                               "inertia_kg_m2": [0.01, 0.01, 0.02], "rotors": rotors})


@pytest.mark.parametrize("name, control, expected", PX4_CASES, ids=[c[0] for c in PX4_CASES])
def test_px4_cases_through_the_si_mixer(name, control, expected):
    """The same cases through the mixer node's path: SI wrench (FLU) in, newtons out; the
    normalisation of the allocation and the frame change must not change PX4's answer."""
    af = _px4_test_airframe()
    B = af.effectiveness_at()
    np.testing.assert_allclose(B[[3, 4, 5, 2]] * np.array([[1], [-1], [-1], [-1]]),
                               _px4_quad_x_effectiveness()[[0, 1, 2, 5]], atol=1e-12)
    roll, pitch, yaw, _, _, tz = control
    demand = np.array([0.0, 0.0, -tz, roll, -pitch, -yaw])
    a = make_mixer(AIRMODE0, af).allocate(demand)
    np.testing.assert_allclose(a.controls, expected, atol=PX4_TOL)
    np.testing.assert_allclose(a.q_x, demand - af.effectiveness_at() @ a.controls, atol=1e-12)


# --------------------------------------------------------------------------------------------
# mixer_multirotor.py (test_mixer_multirotor)
_P_TESTS = {  # normalised allocation P (columns roll, pitch, yaw, thrust), B_px of PX4
    "quad_x": [[-0.71, 0.71, 1., 1.], [0.71, -0.71, 1., 1.], [0.71, 0.71, -1., 1.],
               [-0.71, -0.71, -1., 1.]],
    "quad_wide": [[-0.5, 0.71, 0.77, 1.], [0.5, -0.71, 1., 1.], [0.5, 0.71, -0.77, 1.],
                  [-0.5, -0.71, -1., 1.]],
    "hex_x": [[-1., 0., -1., 1.], [1., -0., 1., 1.], [0.5, 0.87, -1., 1.],
              [-0.5, -0.87, 1., 1.], [-0.5, 0.87, 1., 1.], [0.5, -0.87, -1., 1.]],
    "hex_cox": [[-0.87, 0.5, -1., 1.], [-0.87, 0.5, 1., 1.], [0., -1., -1., 1.],
                [0., -1., 1., 1.], [0.87, 0.5, -1., 1.], [0.87, 0.5, 1., 1.]],
    "octa_plus": [[-0., 1., -1., 1.], [0., -1., -1., 1.], [-0.71, 0.71, 1., 1.],
                  [-0.71, -0.71, 1., 1.], [0.71, 0.71, 1., 1.], [0.71, -0.71, 1., 1.],
                  [1., 0., -1., 1.], [-1., -0., -1., 1.]],
}
_RPY_INPUTS = [  # roll, pitch, yaw (the thrust is set from _THRUSTS)
    [0.0, 0.0, 0.0], [-0.05, 0.0, 0.0], [0.05, -0.05, 0.0], [0.05, 0.05, -0.025],
    [0.0, 0.2, -0.025], [0.2, 0.05, 0.09], [-0.125, 0.02, 0.04],
    [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, -1.0], [-1.0, 0.9, -0.9],
    [-1.0, 0.9, 0.0]]
_THRUSTS = [0.0, 0.1, 0.45, 0.9, 1.0]


def _reference(m: np.ndarray, P: np.ndarray, mode: str) -> np.ndarray:
    """The reference algorithm of mixer_multirotor.py (normal_mode, airmode_rp, airmode_rpy),
    u_min = 0, u_max = 1, outputs clipped to [0, 1] as the script does."""

    def gain(u, lo, hi, v):
        ks = [0.0]
        for ui, vi in zip(u, v, strict=True):
            if abs(vi) < 1e-6:
                continue
            if lo - ui > 0.0:
                ks.append((lo - ui) / vi)
            if hi - ui < 0.0:
                ks.append((hi - ui) / vi)
        return min(ks) + max(ks)

    def minimize_sat(u, lo, hi, v):
        k1 = gain(u, lo, hi, v)
        k2 = gain(u + k1 * v, lo, hi, v)
        return u + (k1 + 0.5 * k2) * v

    def mix_yaw(u):
        u_pp = minimize_sat(u + P[:, 2] * m[2], 0.0, 1.15, P[:, 2])
        u_ppp = minimize_sat(u_pp, 0.0, 1.0, P[:, 3])
        return u_pp if np.any(u_ppp > u_pp) else u_ppp

    no_yaw = P[:, [0, 1, 3]] @ m[[0, 1, 3]]
    if mode == "rpy":
        u = minimize_sat(P @ m, 0.0, 1.0, P[:, 3])
        u = minimize_sat(u, 0.0, 1.0, P[:, 2])
    elif mode == "rp":
        u = mix_yaw(minimize_sat(no_yaw, 0.0, 1.0, P[:, 3]))
    else:
        u = minimize_sat(no_yaw, 0.0, 1.0, P[:, 3])
        if np.any(u > no_yaw):
            u = no_yaw
        u = minimize_sat(u, 0.0, 1.0, P[:, 0])
        u = mix_yaw(minimize_sat(u, 0.0, 1.0, P[:, 1]))
    return np.clip(u, 0.0, 1.0)


@pytest.mark.parametrize("airmode, mode", [(0, "none"), (1, "rp"), (2, "rpy")])
@pytest.mark.parametrize("geometry", sorted(_P_TESTS))
def test_px4_mixer_multirotor_vectors(airmode, mode, geometry):
    P = np.array(_P_TESTS[geometry])
    n = P.shape[0]
    mix = np.zeros((n, 6))  # PX4's axes; thrust_z points down (FRD): the thrust column negated
    mix[:, 0:3] = P[:, 0:3]
    mix[:, 5] = -P[:, 3]
    for rpy in _RPY_INPUTS:
        for thrust in _THRUSTS:
            m = np.array([*rpy, thrust])
            expected = _reference(m, P, mode)
            u, _ = sequential_desaturation(mix, [*rpy, 0.0, 0.0, -thrust], np.zeros(n),
                                           np.ones(n), airmode)
            np.testing.assert_allclose(np.clip(u, 0.0, 1.0), expected, atol=PX4_TOL,
                                       err_msg=f"{geometry} {mode} rpy={rpy} T={thrust}")


def test_unknown_airmode_is_refused():
    with pytest.raises(InputError, match="airmode"):
        sequential_desaturation(np.zeros((4, 6)), np.zeros(6), np.zeros(4), np.ones(4), 3)


# --------------------------------------------------------------------------------------------
# the SI mixers on x500
@pytest.mark.parametrize("name", PX4_MIXERS, ids=str)
def test_no_saturation_gives_exact_inverse_and_zero_excess(x500, name):
    mixer = make_mixer(name, x500)
    rng = np.random.default_rng(3)
    for _ in range(50):
        y = np.array([x500.mass * 9.81 + rng.uniform(-2, 2), *rng.uniform(-0.1, 0.1, 2),
                      rng.uniform(-0.02, 0.02)])
        a = mixer.allocate(wrench_from_yc(y))
        np.testing.assert_array_equal(a.controls, x500.effectiveness_inverse @ y)
        assert np.all(a.q_x == 0.0) and not a.any_saturated


def test_thrust_raising_is_roll_pitch_airmode_where_the_spread_fits(x500):
    """Without yaw, and while the roll/pitch spread fits in [0, T_max], thrust_raising and PX4's
    airmode 1 make the same smallest thrust shift (that is what "airmode-1-like" means)."""
    rng = np.random.default_rng(11)
    tr, p1 = make_mixer(MixerSpec("thrust_raising"), x500), make_mixer(AIRMODE1, x500)
    checked = 0
    for _ in range(300):
        y = np.array([rng.uniform(0, 34), *rng.uniform(-1.4, 1.4, 2), 0.0])
        u_rp = x500.effectiveness_inverse @ np.array([0.0, *y[1:3], 0.0])
        if np.ptp(u_rp) > x500.thrust_max[0]:
            continue
        checked += 1
        np.testing.assert_allclose(tr.allocate(wrench_from_yc(y)).controls,
                                   p1.allocate(wrench_from_yc(y)).controls, atol=1e-9)
    assert checked > 100


def test_lower_bound_airmode0_keeps_thrust_airmode1_keeps_roll(x500):
    y = np.array([2.0, 0.5, 0.0, 0.0])  # low thrust, roll beyond what 0.5 N per rotor allows
    a0 = make_mixer(AIRMODE0, x500).allocate(wrench_from_yc(y))
    a1 = make_mixer(AIRMODE1, x500).allocate(wrench_from_yc(y))
    X = x500.effectiveness
    w0, w1 = X @ a0.controls, X @ a1.controls
    assert w0[0] <= y[0] + 1e-9 and w0[1] < y[1] - 0.1  # thrust not raised, roll given up
    assert w1[0] > y[0] + 0.5 and w1[1] == pytest.approx(y[1], abs=1e-9)  # thrust raised
    for a in (a0, a1):
        np.testing.assert_allclose(a.q_x[2:6], y - X @ a.controls, atol=1e-12)


def test_yaw_at_full_thrust_lowers_the_thrust(x500):
    """PX4's 15 % yaw headroom: at full thrust, airmodes 0 and 1 lower the thrust to keep some
    yaw (ReducedThrustAndYaw on x500)."""
    tmax = x500.thrust_max[0]
    y = np.array([4 * tmax * 0.95, 0.0, 0.0, 0.3])
    for name in (AIRMODE0, AIRMODE1):
        a = make_mixer(name, x500).allocate(wrench_from_yc(y))
        w = x500.effectiveness @ a.controls
        assert w[0] < y[0] - 1e-3 and w[3] > 0.05, name
        assert np.all(a.controls <= tmax) and np.all(a.controls >= 0.0)


# --------------------------------------------------------------------------------------------
# edge cases (item 5)
@pytest.mark.parametrize("name", ALL_MIXERS, ids=str)
def test_every_rotor_saturated(x500, name):
    tmax = x500.thrust_max[0]
    for y in ([4 * tmax + 10.0, 2.0, -2.0, 1.0], [-5.0, 0.0, 0.0, 0.0],
              [4 * tmax + 10.0, 0.0, 0.0, 0.0]):
        y = np.array(y)
        a = make_mixer(name, x500).allocate(wrench_from_yc(y))
        assert np.all(np.isfinite(a.controls))
        assert np.all(a.controls >= 0.0) and np.all(a.controls <= tmax)
        np.testing.assert_allclose(a.q_x[2:6], y - x500.effectiveness @ a.controls, atol=1e-9)
        if y[0] > 4 * tmax and not np.any(y[1:]):
            assert np.all(a.controls == tmax) and a.saturated.all()
        if y[0] < 0:
            assert np.all(a.controls == 0.0) and a.saturated.all()


@pytest.mark.parametrize("name", ALL_MIXERS, ids=str)
def test_zero_thrust_with_a_torque_demand(x500, name):
    y = np.array([0.0, 0.3, -0.2, 0.05])
    a = make_mixer(name, x500).allocate(wrench_from_yc(y))
    assert np.all(np.isfinite(a.controls)) and np.all(a.controls >= 0.0)
    assert np.all(a.controls <= x500.thrust_max)
    w = x500.effectiveness @ a.controls
    np.testing.assert_allclose(a.q_x[2:6], y - w, atol=1e-12)
    if name == AIRMODE0:  # thrust is never raised: no torque can be made
        assert w[0] <= 1e-9 and np.all(a.controls == 0.0)
        np.testing.assert_allclose(a.q_x[2:6], y, atol=1e-12)
    elif name.method != "inverse":  # airmodes raise the thrust to keep roll and pitch
        assert w[0] > 0.1
        np.testing.assert_allclose(w[1:3], y[1:3], atol=1e-9)


@pytest.mark.parametrize("name", ALL_MIXERS, ids=str)
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_nan_or_inf_in_any_channel_is_refused_naming_it(x500, name, bad):
    mixer = make_mixer(name, x500)
    good = wrench_from_yc(np.array([19.62, 0.1, -0.1, 0.02]))
    before = mixer.allocate(good).controls
    for i, channel in enumerate(("f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z")):
        d = good.copy()
        d[i] = bad
        with pytest.raises(InputError, match=rf"mixer\.demand\[{i}\] \({channel}\)"):
            mixer.allocate(d)
    np.testing.assert_array_equal(mixer.allocate(good).controls, before)  # nothing changed


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_the_node_refuses_a_bad_demand_before_the_mixer(x500, bad):
    """The mixer node checks /control/wrench_demand first (quad_control/nodes/inputs.py): a
    refused message allocates nothing, so the motors keep the previous command."""
    fmax, tmax = inputs.wrench_bounds(x500)
    for i, field in enumerate(("force.x", "force.y", "force.z", "torque.x", "torque.y",
                               "torque.z")):
        w = np.array([0.0, 0.0, 19.62, 0.0, 0.0, 0.0])
        w[i] = bad
        msg = convert.wrench_msg(1.0, w)
        with pytest.raises(InputError, match=field.replace(".", r"\.")):
            inputs.check_wrench(msg, "/control/wrench_demand", fmax, tmax)


@pytest.mark.parametrize("name", PX4_MIXERS, ids=str)
def test_px4_mixer_refuses_tilt_servo_airframes(name):
    from test_interfaces import tilt_airframe

    with pytest.raises(InputError, match=r"mixer\.method 'sequential_desaturation' cannot "
                                         r"allocate with mixer\.effectiveness 'airframe'.*servos"):
        make_mixer(name, tilt_airframe())


def test_px4_mixer_refuses_the_fixed_table_of_paper001_naming_both():
    """PX4's desaturation inverts and normalises an effectiveness; (29) is an allocation table
    about hover (with tilt servos): refused at start-up, naming the method and the
    effectiveness."""
    from quad_control.config import load_airframe

    spec = MixerSpec("sequential_desaturation", "paper001_29")
    with pytest.raises(InputError, match=r"mixer\.method 'sequential_desaturation' cannot "
                                         r"allocate with mixer\.effectiveness 'paper001_29'"):
        make_mixer(spec, load_airframe("tiltquad"))


@pytest.mark.parametrize("airmode", [-1, 3, 1.5])
def test_an_airmode_outside_0_1_2_is_refused_at_start_up(x500, airmode):
    with pytest.raises(InputError, match=r"mixer.sequential_desaturation.airmode"):
        make_mixer(px4(airmode), x500)
