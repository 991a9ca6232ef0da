"""Mixers (a method applied to an effectiveness): the saturated inverse (paper 000 (16), (18))
and the thrust-raising desaturation; the registries and MixerSpec."""

import numpy as np
import pytest

from quad_control.interfaces import Mixer, wrench_from_yc
from quad_control.mixer import EFFECTIVENESSES, METHODS, MixerSpec, make_mixer
from quad_sim.validation import InputError

INVERSE, RAISING = MixerSpec("inverse"), MixerSpec("thrust_raising")


@pytest.mark.parametrize("name", [INVERSE, RAISING], ids=str)
def test_no_saturation_gives_exact_inverse_and_zero_excess(x500, name):
    mixer = make_mixer(name, x500)
    assert isinstance(mixer, Mixer)
    rng = np.random.default_rng(3)
    for _ in range(50):
        y = np.array([x500.mass * 9.81 + rng.uniform(-2, 2), *rng.uniform(-0.1, 0.1, 2),
                      rng.uniform(-0.02, 0.02)])
        a = mixer.allocate(wrench_from_yc(y))
        np.testing.assert_allclose(a.controls, np.linalg.solve(x500.effectiveness, y), atol=1e-12)
        assert np.all(a.q_x == 0.0)  # all six axes
        assert not a.any_saturated


def test_inverse_collective_overload_by_hand(x500):
    tmax = x500.thrust_max[0]
    a = make_mixer(INVERSE, x500).allocate(wrench_from_yc([4 * tmax + 4.0, 0, 0, 0]))
    np.testing.assert_allclose(a.controls, tmax)
    np.testing.assert_allclose(a.q_x[2:6], [4.0, 0, 0, 0], atol=1e-12)
    assert a.saturated.all()


def test_inverse_roll_overload_by_hand(x500):
    tmax = x500.thrust_max[0]
    c = 0.173948  # rotor y offset
    mg = x500.mass * 9.81
    y = np.array([mg, 4.0, 0.0, 0.0])  # needs +-5.75 N around 4.905 N
    a = make_mixer(INVERSE, x500).allocate(wrench_from_yc(y))
    np.testing.assert_allclose(a.controls, [tmax, tmax, 0.0, 0.0])
    expected_q = y - np.array([2 * tmax, 2 * c * tmax, 0.0, 0.0])
    np.testing.assert_allclose(a.q_x[2:6], expected_q, atol=1e-12)
    # q_X is (18) exactly
    X = x500.effectiveness
    np.testing.assert_allclose(a.q_x[2:6], y - X @ np.clip(np.linalg.solve(X, y), 0, tmax), atol=0)


def test_thrust_raising_sacrifices_yaw_first(x500):
    mg = x500.mass * 9.81
    y = np.array([mg, 0.3, 0.0, 0.5])  # yaw far beyond what is left
    a = make_mixer(RAISING, x500).allocate(wrench_from_yc(y))
    X = x500.effectiveness
    produced = X @ a.controls
    np.testing.assert_allclose(produced[:3], y[:3], atol=1e-9)  # thrust and roll kept
    assert 0 < produced[3] < y[3]  # yaw reduced
    np.testing.assert_allclose(a.q_x[2:6], [0, 0, 0, y[3] - produced[3]], atol=1e-9)
    assert np.all(a.controls >= 0) and np.all(a.controls <= x500.thrust_max)
    # the inverse instead loses roll and thrust too
    b = make_mixer(INVERSE, x500).allocate(wrench_from_yc(y))
    assert abs(b.q_x[3]) > 1e-3


def test_thrust_raising_keeps_roll_over_thrust(x500):
    tmax = x500.thrust_max[0]
    y = np.array([4 * tmax - 1.0, 1.0, 0.0, 0.0])
    a = make_mixer(RAISING, x500).allocate(wrench_from_yc(y))
    produced = x500.effectiveness @ a.controls
    assert produced[1] == pytest.approx(1.0, abs=1e-9)
    assert produced[0] < y[0]
    assert np.all(a.controls <= tmax + 1e-12)


def test_registries_and_bad_demand(x500):
    assert {"inverse", "thrust_raising", "sequential_desaturation"} <= set(METHODS.names())
    assert {"airframe", "paper001_29"} <= set(EFFECTIVENESSES.names())
    with pytest.raises(InputError, match=r"mixer.method: 'magic' unknown, allowed: \[.*'inverse'"):
        make_mixer(MixerSpec("magic"), x500)
    with pytest.raises(InputError, match=r"mixer.effectiveness: 'magic' unknown, allowed: "):
        make_mixer(MixerSpec("inverse", "magic"), x500)
    with pytest.raises(InputError, match=r"mixer.demand\[3\]"):
        make_mixer(INVERSE, x500).allocate(wrench_from_yc([1, float("nan"), 0, 0]))
    with pytest.raises(InputError, match="expected 6 entries"):
        make_mixer(INVERSE, x500).allocate([1.0, 0, 0, 0])


def test_inverse_mixer_on_tilt_servos_allocates_the_increment_about_the_actuator_state():
    """Tiltquad: allocating about the previous command converges to the controls whose true
    wrench is the demand, without the tick-to-tick alternation of solving J u = y (which
    counts the present tilt twice)."""
    from quad_control.config import load_airframe

    af = load_airframe("tiltquad")
    mixer = make_mixer(INVERSE, af)
    hover = af.hover_controls
    w_h = af.wrench(hover)
    demand = w_h.copy()
    demand[5] += 0.3  # a yaw torque: the small rotors tilt in opposite senses
    x = hover
    tilts = []
    for _ in range(6):
        x = mixer.allocate(demand, x).controls
        tilts.append(x[af.n_rotors:].copy())
    ax = af.controlled_axes
    np.testing.assert_allclose(af.wrench(x)[list(ax)], demand[list(ax)], atol=1e-6)
    signs = np.sign([t[0] for t in tilts])
    assert np.all(signs == signs[0]), tilts  # no alternation


# ----------------------------------------------------------------------------- MixerSpec
def test_spec_from_the_node_parameters_keeps_the_selected_plug_ins_options():
    from quad_control.config import default_params

    p = default_params("mixer")
    assert MixerSpec.from_params(p) == MixerSpec("inverse", "airframe")  # airmode left out
    p.update(method="sequential_desaturation", **{"sequential_desaturation.airmode": 2})
    spec = MixerSpec.from_params(p)
    assert spec == MixerSpec("sequential_desaturation",
                             options={"sequential_desaturation.airmode": 2})
    assert spec.params() == {"method": "sequential_desaturation", "effectiveness": "airframe",
                             "sequential_desaturation.airmode": 2}
    assert str(spec) == "sequential_desaturation (airmode 2) x airframe"
    assert hash(spec) == hash(MixerSpec.from_params(p))  # a cache key


def test_options_are_checked_against_the_plug_ins_tables(x500):
    with pytest.raises(InputError, match=r"mixer.sequential_desaturation.airmode: 5 is outside"):
        make_mixer(MixerSpec("sequential_desaturation",
                             options={"sequential_desaturation.airmode": 5}), x500)
    with pytest.raises(InputError, match=r"mixer.sequential_desaturation.airmode: not an option "
                                         r"of mixer.method 'inverse'"):
        make_mixer(MixerSpec("inverse", options={"sequential_desaturation.airmode": 1}), x500)
    with pytest.raises(InputError, match=r"mixer.inverse.gain: unknown parameter"):
        make_mixer(MixerSpec("inverse", options={"inverse.gain": 1}), x500)
