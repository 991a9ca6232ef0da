"""The saturation-safe option of paper 003's controllers (``<controller>.anti_windup``, beyond
the paper): conditional integration on the mixer's q_X, AIBC's adaptation frozen; off by
default and then bit for bit the paper's law; the option through the node's parameters; and
paper 000's step on the x500, which AIBC loses without it and every controller flies with it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_control import schema
from quad_control.attitude_altitude import (
    AttAltEstimate,
    AttAltReference,
    controller_from_gains,
    load_gains,
    make_attitude_altitude_controller,
)
from quad_control.attitude_altitude.base import SATURATION_TOL, node_options, node_parameters
from quad_control.config import load_airframe
from quad_control.loop import node_rules
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.configuration import node_parameters as run_parameters
from quad_control.loop.scenario import load_scenario
from quad_control.tools.reproduce import _with_variants, compare_metrics, safe_variants
from quad_sim.validation import InputError

TS = 0.004
CONTROLLERS = ("aibc", "tlc_pid", "integral_lqr")


@pytest.fixture(scope="module")
def xpro():
    return load_airframe("xpro")


def _make(name: str, af, anti_windup: bool | None):
    g = dict(load_gains(af.name)[name])
    if anti_windup is not None:
        g["anti_windup"] = anti_windup
    return make_attitude_altitude_controller(name, g, TS, airframe=af)


def _step_inputs(af, n: int = 200, seed: int = 3):
    """A sequence of references, estimates and q_X (U order) that saturates every axis both
    ways: a deterministic stand-in for a flight."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        ref = AttAltReference(np.radians([10.0, -8.0, 20.0]) * math.cos(0.05 * k), 1.0)
        est = AttAltEstimate(rng.normal(0.0, 0.05, 3), rng.normal(0.0, 0.3, 3),
                             float(rng.normal(0.2, 0.1)), float(rng.normal(0.0, 0.2)))
        q = rng.normal(0.0, 1.0, 4) * (rng.random(4) < 0.5)
        out.append((ref, est, q))
    return out


def _fly(ctrl, inputs, feed: bool = True):
    us, states = [], []
    for ref, est, q in inputs:
        us.append(ctrl.update(ref, est, TS))
        states.append(ctrl.state)
        if feed:
            ctrl.saturation(q)
    return np.array(us), np.array(states)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_option_off_is_the_papers_law_bit_for_bit(name, xpro):
    """Off (the default, or false), q_X changes nothing: the same U and states, bit for bit,
    as a controller never told about saturation; on, but with nothing saturated (q_X = 0),
    also the same."""
    inputs = _step_inputs(xpro)
    ref_u, ref_x = _fly(_make(name, xpro, None), inputs, feed=False)
    for aw, feed in ((None, True), (False, True)):
        u, x = _fly(_make(name, xpro, aw), inputs, feed)
        assert np.array_equal(u, ref_u) and np.array_equal(x, ref_x), (aw, feed)
    quiet = [(r, e, np.zeros(4)) for r, e, _ in inputs]
    u, x = _fly(_make(name, xpro, True), quiet)
    assert np.array_equal(u, ref_u) and np.array_equal(x, ref_x)
    assert not _make(name, xpro, None).anti_windup


def _integrators(ctrl) -> np.ndarray:
    """The integrators (axes roll, pitch, yaw, altitude) the option holds: chi1 for AIBC."""
    return ctrl.state[:4]


@pytest.mark.parametrize("name", CONTROLLERS)
def test_integrator_does_not_grow_into_the_saturation(name, xpro):
    """A constant positive error on every axis (each integrator raises its U_i): an axis whose
    q_X says more was asked than delivered (q_i > 0) keeps its integrator; one saturated the
    other way (q_i < 0: the step moves U_i back towards what was delivered) and one not
    saturated (|q_i| below the tolerance) integrate as without the option."""
    ref = AttAltReference(np.radians([5.0, 5.0, 5.0]), 0.5)
    est = AttAltEstimate(np.zeros(3), np.zeros(3), 0.0, 0.0)
    on, off = _make(name, xpro, True), _make(name, xpro, False)
    q_u = np.array([3.0, 0.2, -0.2, 0.5 * SATURATION_TOL])  # U1 > 0, U2 > 0, U3 < 0, U4 ~ 0
    for _ in range(50):
        on.saturation(q_u)
        on.update(ref, est, TS)
        off.update(ref, est, TS)
    held, free = _integrators(on), _integrators(off)
    assert held[0] == 0.0 and held[3] == 0.0  # roll (U2) and altitude (U1): held
    assert held[1] == free[1] > 0.0 and held[2] == free[2] > 0.0  # pitch, yaw: integrate
    # the error reverses: the held integrators unwind at once
    back = AttAltReference(np.radians([-5.0, 5.0, 5.0]), -0.5)
    on.update(back, est, TS)
    assert _integrators(on)[0] < 0.0 and _integrators(on)[3] < 0.0


def test_aibc_adaptation_frozen_while_saturated(xpro):
    """AIBC: A^ = -gamma chi2 and m^ do not move while the axis is saturated in the
    direction their step would push U_i; they adapt again once q_X clears."""
    ref = AttAltReference(np.radians([5.0, 0.0, 0.0]), 0.5)
    est = AttAltEstimate(np.zeros(3), np.zeros(3), 0.0, 0.0)
    on, off = _make("aibc", xpro, True), _make("aibc", xpro, False)
    for _ in range(50):
        on.saturation(np.array([2.0, 0.1, 0.0, 0.0]))
        on.update(ref, est, TS)
        off.update(ref, est, TS)
    # (A^ < 0 raises U: U = I (... - A^))
    assert on.a_hat[0] == 0.0 and on.a_hat[3] == 0.0 and on.mass_estimate == xpro.mass
    assert off.a_hat[0] < 0.0 and off.a_hat[3] < 0.0 and off.mass_estimate > xpro.mass
    # the pitch axis (not saturated, zero error): as without the option
    assert on.a_hat[1] == off.a_hat[1]
    on.saturation(np.zeros(4))
    on.update(ref, est, TS)
    assert on.a_hat[0] < 0.0 and on.a_hat[3] < 0.0 and on.mass_estimate > xpro.mass
    on.reset()
    assert np.array_equal(on.excess, np.zeros(4)) and on.mass_estimate == xpro.mass


def test_the_option_is_a_node_parameter_not_a_gain(xpro):
    """``<controller>.anti_windup`` is a parameter of the attitude_altitude_controller (from
    each controller's table, off by default, in the generated config); a gains section that
    sets it is refused naming the node parameter; the node builds the controller with it."""
    names = {p.name for p in node_parameters()}
    assert {f"{c}.anti_windup" for c in CONTROLLERS} <= names
    s = schema.schema_of("attitude_altitude_controller")
    assert all(s.param(f"{c}.anti_windup").default is False for c in CONTROLLERS)
    assert "anti_windup: false" in schema.to_yaml("attitude_altitude_controller")
    with pytest.raises(InputError, match=r"aibc\.anti_windup: 1 is not a boolean"):
        schema.check("attitude_altitude_controller", {"aibc.anti_windup": 1})
    gains = load_gains("xpro")
    bad = {"aibc_fixed": {**gains["aibc_fixed"], "anti_windup": True}}
    with pytest.raises(InputError, match=r"aibc_fixed\.anti_windup: an option.*"
                                         r"attitude_altitude_controller\.aibc\.anti_windup"):
        controller_from_gains("aibc_fixed", xpro, TS, bad)
    # aibc.anti_windup reaches every gains section of AIBC, not the other controllers
    p = schema.check("attitude_altitude_controller", {"aibc.anti_windup": True})
    assert node_options("aibc_fixed", p) == {"anti_windup": True}
    assert node_options("tlc_pid", p) == {"anti_windup": False}
    for section, on in (("aibc", True), ("aibc_fixed", True), ("tlc_pid", False)):
        stage = node_rules.attitude_altitude_stage({**p, "controller": section})
        assert stage.controller.anti_windup is on and stage.needs_saturation is on, section


def test_stage_hands_q_x_over_in_u_order(xpro):
    """The stage gives the controller q_X[2:6] = (U1, U2, U3, U4) when its option is on and
    nothing otherwise; the controller keeps it in axis order (roll, pitch, yaw, altitude)."""
    p = schema.check("attitude_altitude_controller", {"airframe": "xpro", "controller": "aibc",
                                                      "aibc.anti_windup": True})
    stage = node_rules.attitude_altitude_stage(p)
    stage.on_saturation(np.array([9.0, 9.0, 1.0, 2.0, 3.0, 4.0]))
    assert stage.controller.excess.tolist() == [2.0, 3.0, 4.0, 1.0]
    off = node_rules.attitude_altitude_stage({**p, "aibc.anti_windup": False})
    off.on_saturation(np.array([9.0, 9.0, 1.0, 2.0, 3.0, 4.0]))
    assert not off.needs_saturation and off.controller.excess.tolist() == [0.0] * 4


def test_safe_variants_keep_the_vehicle_on_paper000s_step():
    """Paper 000's step on the x500 (8 s, the rotors saturate), the rows of ``quad reproduce
    paper003 --only compare_safe`` with PX4's mixer: AIBC is lost without the option, every
    controller keeps the vehicle with it (tilt under 30 deg, settled in x2, saturated less of
    the time); with the inverse mixer AIBC and the integral LQR keep it too. The shipped
    variants ``<controller>_safe`` turn the option on, ``<controller>`` not."""
    sc = load_scenario("paper000_step")
    rows = safe_variants()
    sc = _with_variants(sc, {v: d for v, d in rows.values() if d is not None})
    res = {}
    for label, (v, _) in rows.items():
        if "inverse" in label and "tlc_pid" in label:
            continue  # (the PID of Table 1 with plain clipping: docs/paper003.md)
        res[label], _ = compare_metrics(run_inprocess(sc, v), sc)
    assert res["position loop + aibc, PX4 mixer"]["lost"]
    for c in CONTROLLERS:
        without, with_ = (res[f"position loop + {c}, PX4 mixer"],
                          res[f"position loop + {c}, anti_windup, PX4 mixer"])
        assert not with_["lost"] and with_["max_tilt_deg"] < 30.0, c
        assert with_["x2"]["settling_time_s"] is not None and with_["x2"]["settling_time_s"] < 5.5
        assert 0.05 < with_["saturation_fraction"] < without["saturation_fraction"], c
    for c in ("aibc", "integral_lqr"):
        assert not res[f"position loop + {c}, anti_windup, inverse mixer"]["lost"], c
    params = run_parameters(sc, "aibc_safe")["attitude_altitude_controller"]
    assert params["controller"] == "aibc" and params["aibc.anti_windup"] is True
    assert run_parameters(sc, "aibc")["attitude_altitude_controller"]["aibc.anti_windup"] is False
