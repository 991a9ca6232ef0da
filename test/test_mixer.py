"""Mixers: saturated inverse (paper 000 (16), (18)) and sequential desaturation."""

import numpy as np
import pytest

from quad_control.mixer import Mixer, available, make_mixer
from quad_sim.validation import InputError


@pytest.mark.parametrize("name", ["inverse", "sequential"])
def test_no_saturation_gives_exact_inverse_and_zero_excess(x500, name):
    mixer = make_mixer(name, x500)
    assert isinstance(mixer, Mixer)
    rng = np.random.default_rng(3)
    for _ in range(50):
        y = np.array([x500.mass * 9.81 + rng.uniform(-2, 2), *rng.uniform(-0.1, 0.1, 2),
                      rng.uniform(-0.02, 0.02)])
        a = mixer.allocate(y)
        np.testing.assert_allclose(a.thrusts, np.linalg.solve(x500.effectiveness, y), atol=1e-12)
        assert np.all(a.q_x == 0.0)
        assert not a.any_saturated


def test_inverse_collective_overload_by_hand(x500):
    tmax = x500.thrust_max[0]
    a = make_mixer("inverse", x500).allocate([4 * tmax + 4.0, 0, 0, 0])
    np.testing.assert_allclose(a.thrusts, tmax)
    np.testing.assert_allclose(a.q_x, [4.0, 0, 0, 0], atol=1e-12)
    assert a.saturated.all()


def test_inverse_roll_overload_by_hand(x500):
    tmax = x500.thrust_max[0]
    c = 0.173948  # rotor y offset
    mg = x500.mass * 9.81
    y = np.array([mg, 4.0, 0.0, 0.0])  # needs +-5.75 N around 4.905 N
    a = make_mixer("inverse", x500).allocate(y)
    np.testing.assert_allclose(a.thrusts, [tmax, tmax, 0.0, 0.0])
    expected_q = y - np.array([2 * tmax, 2 * c * tmax, 0.0, 0.0])
    np.testing.assert_allclose(a.q_x, expected_q, atol=1e-12)
    # q_X is (18) exactly
    X = x500.effectiveness
    np.testing.assert_allclose(a.q_x, y - X @ np.clip(np.linalg.solve(X, y), 0, tmax), atol=0)


def test_sequential_sacrifices_yaw_first(x500):
    mg = x500.mass * 9.81
    y = np.array([mg, 0.3, 0.0, 0.5])  # yaw far beyond what is left
    a = make_mixer("sequential", x500).allocate(y)
    X = x500.effectiveness
    produced = X @ a.thrusts
    np.testing.assert_allclose(produced[:3], y[:3], atol=1e-9)  # thrust and roll kept
    assert 0 < produced[3] < y[3]  # yaw reduced
    np.testing.assert_allclose(a.q_x, [0, 0, 0, y[3] - produced[3]], atol=1e-9)
    assert np.all(a.thrusts >= 0) and np.all(a.thrusts <= x500.thrust_max)
    # the inverse instead loses roll and thrust too
    b = make_mixer("inverse", x500).allocate(y)
    assert abs(b.q_x[1]) > 1e-3


def test_sequential_keeps_roll_over_thrust(x500):
    tmax = x500.thrust_max[0]
    y = np.array([4 * tmax - 1.0, 1.0, 0.0, 0.0])
    a = make_mixer("sequential", x500).allocate(y)
    produced = x500.effectiveness @ a.thrusts
    assert produced[1] == pytest.approx(1.0, abs=1e-9)
    assert produced[0] < y[0]
    assert np.all(a.thrusts <= tmax + 1e-12)


def test_registry_and_bad_demand(x500):
    assert {"inverse", "sequential"} <= set(available())
    with pytest.raises(InputError, match="unknown"):
        make_mixer("magic", x500)
    with pytest.raises(InputError, match=r"mixer.demand\[1\]"):
        make_mixer("inverse", x500).allocate([1, float("nan"), 0, 0])
