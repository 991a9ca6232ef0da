"""The one state-space type (quad_control.blocks.StateSpace, DiscreteStateSpace its discrete
case) and its conversions: construction, dicts, python-control, the robust.lti helpers (time
domains kept, mixed ones refused, the bilinear pair) and the identified model's realisations."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ssig

from quad_control.blocks import DiscreteStateSpace, StateSpace
from quad_control.ident import fit as fm
from quad_control.robust import lti
from quad_sim.validation import InputError

DT = 0.004


def _random(rng, n=3, m=2, p=2, dt=None) -> StateSpace:
    A = rng.standard_normal((n, n)) - 3 * np.eye(n)
    return StateSpace(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                      rng.standard_normal((p, m)), dt)


def test_construction_and_time_domain():
    c = StateSpace([[-1.0]], [[1.0]], [[2.0]], [[0.5]])
    assert c.dt is None and c.isctime() and not c.isdtime()
    assert (c.nstates, c.ninputs, c.noutputs) == (1, 1, 1)
    d = DiscreteStateSpace(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)), DT)
    assert isinstance(d, StateSpace) and d.isdtime() and d.dt == DT
    assert StateSpace(d.A, d.B, d.C, d.D, DT).dt == DT        # the general type holds both
    g = StateSpace(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((2, 0)), np.ones((2, 3)))
    assert (g.nstates, g.ninputs, g.noutputs) == (0, 3, 2)     # a static gain
    for bad_dt in (0.0, -1.0, float("inf"), True):
        with pytest.raises(InputError, match="dt"):
            StateSpace([[1.0]], [[1.0]], [[1.0]], [[0.0]], bad_dt)
    with pytest.raises(InputError, match=r"dt: None, allowed a finite sample time"):
        DiscreteStateSpace([[1.0]], [[1.0]], [[1.0]], [[0.0]], None)
    with pytest.raises(InputError, match="B: shape"):
        StateSpace(np.eye(2), np.zeros((3, 1)), np.zeros((1, 2)), np.zeros((1, 1)))
    with pytest.raises(InputError, match="finite"):
        StateSpace([[np.nan]], [[1.0]], [[1.0]], [[0.0]])


def test_dict_and_python_control_round_trips():
    rng = np.random.default_rng(0)
    for dt in (None, DT):
        s = _random(rng, dt=dt)
        back = StateSpace.from_dict(s.to_dict())
        assert back.dt == dt
        for k in "ABCD":
            assert np.array_equal(getattr(back, k), getattr(s, k))
        cs = s.to_control()
        assert cs.dt == (0 if dt is None else dt)              # python-control: 0 = continuous
        assert np.array_equal(cs.A, s.A) and np.array_equal(cs.D, s.D)
    d = DiscreteStateSpace.from_dict(_random(rng, dt=DT).to_dict())
    assert isinstance(d, DiscreteStateSpace)
    with pytest.raises(InputError, match=r"design x: dt"):
        DiscreteStateSpace.from_dict(_random(rng).to_dict(), source="design x")
    with pytest.raises(InputError, match=r"design y: missing key\(s\) \['dt'\]"):
        StateSpace.from_dict({"A": [], "B": [], "C": [], "D": [[1.0]]}, source="design y")


def test_lti_helpers_keep_the_time_domain():
    rng = np.random.default_rng(1)
    a, b = _random(rng, m=2, p=2), _random(rng, m=2, p=2)
    for f in (lti.series(a, b), lti.append(a, b), lti.neg(a), lti.transpose(a)):
        assert f.isctime()
    ad, bd = lti.c2d(a, DT), lti.c2d(b, DT)
    assert ad.dt == DT and lti.series(ad, bd).dt == DT and lti.append(ad, bd).dt == DT
    assert lti.minreal(ad).dt == DT and lti.balred(a, 2).isctime()
    with pytest.raises(ValueError, match="different time domains"):
        lti.series(ad, b)
    with pytest.raises(ValueError, match="different time domains"):
        lti.append(ad, lti.c2d(b, 2 * DT))
    with pytest.raises(ValueError, match="different time domains"):
        lti.feedback_A(ad, b)
    with pytest.raises(ValueError, match="already discrete"):
        lti.c2d(ad, DT)
    with pytest.raises(ValueError, match="already continuous"):
        lti.d2c(a)
    t = lti.transpose(a)
    assert np.array_equal(t.B, a.C.T) and np.array_equal(t.C, a.B.T)
    # ss: python-control's layout freedom (a static gain from empty lists, 1-D B and C)
    g = lti.ss([], [], [], np.eye(2), DT)
    assert g.nstates == 0 and g.dt == DT
    s1 = lti.ss([[-1.0]], [1.0, 2.0], [3.0, 4.0], np.zeros((2, 2)))
    assert s1.B.shape == (1, 2) and s1.C.shape == (2, 1)


def test_bilinear_pair_matches_scipy_and_inverts():
    rng = np.random.default_rng(2)
    c = _random(rng, n=4, m=2, p=3)
    d = lti.c2d(c, DT)
    ref = ssig.cont2discrete((c.A, c.B, c.C, c.D), DT, method="bilinear")
    for k, r in zip("ABCD", ref[:4], strict=True):
        assert np.allclose(getattr(d, k), r, rtol=1e-12, atol=1e-12)
    back = lti.d2c(d)
    for k in "ABCD":
        assert np.allclose(getattr(back, k), getattr(c, k), rtol=1e-9, atol=1e-9)


def test_identified_model_realisations_are_the_type():
    B = np.zeros((3, 3, 3))
    B[0] = np.diag([4.0, 3.0, 2.0])
    B[1] = 0.1 * np.eye(3)
    m = fm.RationalModel(np.array([0.02, 2.01]), B, 30.0, DT)
    c, d = m.continuous_ss(), m.state_space()
    assert c.isctime() and d.dt == DT and d.nstates == c.nstates == 6
    f = np.array([0.5, 2.0, 10.0])
    # the discrete realisation on the unit circle = the rational model in the Tustin variable
    assert np.max(np.abs(fm.ss_frf(d, f) - m.frf(f))) < 1e-9 * np.max(np.abs(m.frf(f)))
    assert np.max(np.abs(lti.frf(d, np.exp(2j * np.pi * f * DT)) - fm.ss_frf(d, f))) < 1e-10
    N, M = fm.ncf_right(d)
    assert N.dt == M.dt == DT and N.A is M.A and (N.noutputs, M.noutputs) == (3, 3)
    assert fm.RationalModel(m.a, m.B, m.w_s, None).state_space().isctime()
