"""The PX4-style mixing (29) of the tiltquad (effectiveness ``paper001_29`` with the ``inverse``
method): structure, signs, saturation, and the methods that refuse it."""

import math

import numpy as np
import pytest

from quad_control.config import load_airframe
from quad_control.interfaces import Effectiveness, Mixer
from quad_control.mixer import MixerSpec, make_mixer
from quad_control.mixer.tiltquad import TU_NORMALISED
from quad_sim.validation import InputError

PAPER001 = MixerSpec("inverse", "paper001_29")


@pytest.fixture(scope="module")
def mixer():
    return make_mixer(PAPER001, load_airframe("tiltquad"))


@pytest.fixture(scope="module")
def m(mixer):
    """The effectiveness (29): T = ``allocation``, X_h = ``matrix``, J_h = ``full``."""
    return mixer.effectiveness


def test_structure_and_signs_of_29(mixer, m):
    assert isinstance(mixer, Mixer) and isinstance(m, Effectiveness)
    assert mixer.name == "inverse" and m.name == "paper001_29" and not m.linear
    np.testing.assert_array_equal(np.abs(TU_NORMALISED), [
        [1.2, 0, 0.3, 0], [0.8, 1, 0, 0], [1.2, 0, 0.3, 0], [0.8, 1, 0, 0],
        [0, 0, 0, 1], [0, 0, 0, 1]])
    T = m.allocation
    assert np.array_equal(T == 0.0, TU_NORMALISED == 0.0)
    assert np.array_equal(np.sign(T), np.sign(TU_NORMALISED))
    # roll: left rotor 2 up, right 4 down; pitch: front 1 down, back 3 up; yaw: alpha_2 back
    assert T[1, 1] > 0 > T[3, 1] and T[0, 2] < 0 < T[2, 2] and T[4, 3] < 0 < T[5, 3]
    # the wrench the nominal vehicle makes about hover: unit diagonal, small couplings only
    W = m.matrix @ T
    np.testing.assert_allclose(np.diag(W), 1.0, rtol=1e-12)
    off = W - np.diag(np.diag(W))
    assert np.abs(off).max() < 0.1
    assert abs(W[3, 1]) > 0.05 and abs(W[1, 3]) > 0.05  # roll <-> yaw through the drag


def test_hover_and_no_saturation(mixer, m):
    hover = np.array([0.0, 0.0, m.airframe.mass * m.airframe.gravity, 0.0, 0.0, 0.0])
    a = mixer.allocate(hover)
    np.testing.assert_array_equal(a.controls, m.u_hover)
    np.testing.assert_array_equal(a.q_x, 0.0)
    d = hover + np.array([0.0, 0.0, 1.0, 0.05, -0.08, 0.02])
    a = mixer.allocate(d, actuator_state=m.u_hover * 1.1)  # the actuator state is ignored
    np.testing.assert_array_equal(a.controls, m.u_hover + m.allocation @ (d[2:] - hover[2:]))
    np.testing.assert_array_equal(a.q_x[2:], 0.0)
    assert not a.any_saturated
    # f_x is not allocated: its excess is the demand (0) minus the push of the common tilt
    assert a.q_x[0] == pytest.approx(-m.full[0] @ (a.controls - m.u_hover), abs=1e-15)


def test_rotor_saturation_reports_the_clipped_wrench(mixer, m):
    hover = np.array([0.0, 0.0, m.airframe.mass * m.airframe.gravity, 0.0, 0.0, 0.0])
    d = hover + np.array([0.0, 0.0, 0.0, 3.0, 0.0, 0.0])  # roll: rotor 2 +7.5 N, rotor 4 -7.5 N
    a = mixer.allocate(d)
    assert a.controls[1] == m.upper[1] and a.controls[3] == 0.0
    assert a.saturated[1] and a.saturated[3] and not a.saturated[[0, 2, 4, 5]].any()
    u0 = m.u_hover + m.allocation @ (d[2:] - hover[2:])
    np.testing.assert_array_equal(a.unsaturated, u0)
    np.testing.assert_allclose(a.q_x[2:], m.matrix @ (u0 - a.controls), rtol=1e-15)
    # by hand: rotor 2 loses u0 - T_max, rotor 4 u0 - 0 of thrust
    e2, e4 = u0[1] - m.upper[1], u0[3]
    assert a.q_x[2] == pytest.approx(e2 + e4, rel=1e-12)
    assert a.q_x[3] == pytest.approx(0.2 * (e2 - e4), rel=1e-12)


def test_tilt_saturation(mixer, m):
    hover = np.array([0.0, 0.0, m.airframe.mass * m.airframe.gravity, 0.0, 0.0, 0.0])
    d = hover + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])  # yaw: 2 N m needs far more than 25 deg
    a = mixer.allocate(d)
    lim = math.radians(25.0)
    assert a.controls[4] == pytest.approx(-lim) and a.controls[5] == pytest.approx(lim)
    assert a.saturated[4] and a.saturated[5] and not a.saturated[:4].any()
    # yaw excess: 2 N m minus what +-25 deg of tilt gives (2 l_s T_s per rad, linear)
    ls, Ts = 0.20, m.u_hover[1]
    assert a.q_x[5] == pytest.approx(2.0 - 2 * ls * Ts * lim, rel=1e-12)
    assert 0 < a.q_x[5] < 2.0


def test_refuses_other_airframes():
    with pytest.raises(InputError, match=r"mixer\.effectiveness: paper001_29 needs 4 rotors"):
        make_mixer(PAPER001, load_airframe("x500"))


@pytest.mark.parametrize("method", ["thrust_raising", "sequential_desaturation"])
def test_desaturating_methods_refuse_the_table_naming_both(method):
    """(29) is a table about hover with tilt servos: the methods that need a linear
    effectiveness of fixed rotors refuse it at start-up, naming the method and the table."""
    with pytest.raises(InputError, match=rf"mixer\.method '{method}' cannot allocate with "
                                         r"mixer\.effectiveness 'paper001_29'"):
        make_mixer(MixerSpec(method, "paper001_29"), load_airframe("tiltquad"))
