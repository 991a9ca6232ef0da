"""Mixers (a method applied to an effectiveness): the saturated inverse (paper 000 (16), (18))
and the thrust-raising desaturation; the registries, MixerSpec, and a plug-in registered here."""

import numpy as np
import pytest

# the node schemas first: they are built from the registries when first imported, so the
# plug-ins this module registers (with an option) stay out of config/mixer.yaml's schema
import quad_control.schema  # noqa: F401
from quad_control.interfaces import Allocation, Effectiveness, Mixer, wrench_from_yc
from quad_control.mixer import (
    EFFECTIVENESSES,
    METHODS,
    MixerSpec,
    make_mixer,
    register_effectiveness,
    register_method,
)
from quad_control.mixer.airframe import AirframeEffectiveness
from quad_control.mixer.base import check_demand
from quad_control.params import Param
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


# ----------------------------------------------------------------------------- plug-ins
# A plug-in is one file that registers a factory (here in the test): an effectiveness with its
# own option, and a method. Both fly through make_mixer with the shipped plug-ins.
@register_effectiveness("test_derated", params=(
    Param("fraction", "float", 0.8, "-", "usable fraction of each rotor's T_max", lo=0.0,
          hi=1.0, lo_open=True),), description="test_derated: the airframe's, rotors derated")
class DeratedEffectiveness(AirframeEffectiveness):
    """The airframe's own effectiveness with every rotor limited to ``fraction`` T_max."""

    name = "test_derated"

    def __init__(self, airframe, fraction: float = 0.8) -> None:
        super().__init__(airframe)
        n = airframe.n_rotors
        self.upper = self.upper.copy()
        self.upper[:n] = fraction * self.upper[:n]


@register_method("test_torque_scaling")
class TorqueScaling:
    """Keep the thrust, scale the torques down (in steps of 1 %) until the inverse fits."""

    name = "test_torque_scaling"

    def __init__(self, effectiveness: Effectiveness) -> None:
        self.effectiveness = effectiveness

    def allocate(self, demand, actuator_state=None) -> Allocation:
        d = check_demand(demand)
        eff = self.effectiveness
        u0 = eff.solve(d, None)
        base = eff.solve(np.r_[d[:3], 0.0, 0.0, 0.0], None)
        tau = u0 - base
        s = 1.0
        while s > 0.0 and np.any((base + s * tau < eff.lower) | (base + s * tau > eff.upper)):
            s = max(s - 0.01, 0.0)
        v = base + s * tau
        u = np.clip(v, eff.lower, eff.upper)
        limited = s < 1.0 or bool(np.any(u != v))
        q = eff.excess(d, u0, u, limited, None)
        return Allocation(controls=u, q_x=q, saturated=eff.flags(u), unsaturated=u0)


def test_a_registered_effectiveness_flies_with_the_shipped_methods(x500):
    tmax = x500.thrust_max[0]
    y = np.array([x500.mass * 9.81, 2.0, 0.0, 0.0])  # roll: one side above 0.8 T_max
    for method in ("inverse", "thrust_raising", "sequential_desaturation"):
        spec = MixerSpec(method, "test_derated", {"test_derated.fraction": 0.8})
        m = make_mixer(spec, x500)
        assert isinstance(m, Mixer) and m.effectiveness.name == "test_derated"
        a = m.allocate(wrench_from_yc(y))
        assert np.all(a.controls <= 0.8 * tmax + 1e-12) and a.any_saturated, method
        np.testing.assert_allclose(a.q_x[2:6], y - x500.effectiveness @ a.controls, atol=1e-9)
    free = make_mixer(MixerSpec("inverse"), x500).allocate(wrench_from_yc(y))
    assert not free.any_saturated and free.controls.max() > 0.8 * tmax  # the derating acts
    with pytest.raises(InputError, match=r"mixer.test_derated.fraction: 0(\.0)? is outside"):
        make_mixer(MixerSpec("inverse", "test_derated", {"test_derated.fraction": 0}), x500)


def test_a_registered_method_flies_with_both_effectivenesses(x500):
    from quad_control.config import load_airframe

    y = np.array([x500.mass * 9.81, 4.0, 0.0, 0.1])  # more roll than the rotors give
    a = make_mixer(MixerSpec("test_torque_scaling"), x500).allocate(wrench_from_yc(y))
    w = x500.effectiveness @ a.controls
    assert w[0] == pytest.approx(y[0], abs=1e-9) and 0 < w[1] < y[1]  # thrust kept, roll cut
    np.testing.assert_allclose(a.q_x[2:6], y - w, atol=1e-9)
    tq = load_airframe("tiltquad")
    m = make_mixer(MixerSpec("test_torque_scaling", "paper001_29"), tq)
    hover = np.array([0.0, 0.0, tq.mass * tq.gravity, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(m.allocate(hover).controls, tq.hover_controls)


def test_a_registered_plug_in_flies_in_the_closed_loop(x500):
    """Selected by node parameters, as a scenario or the mixer node does (its options at their
    defaults: the node's schema was built before this test registered them)."""
    from quad_control.loop.closed_loop import run_inprocess
    from quad_control.loop.scenario import scenario_from_dict

    sc = scenario_from_dict({"duration_s": 0.5, "setpoints": [
        {"t_s": 0.0}, {"t_s": 0.1, "position_m": [0.0, 4.0, 2.0]}]})
    tr = run_inprocess(sc, overrides={"mixer": {"method": "test_torque_scaling",
                                                "effectiveness": "test_derated"}})
    top = 0.8 * x500.thrust_max[0]
    assert np.isfinite(tr.position).all() and tr.thrust_cmd.max() == top  # derated, reached
    assert tr.saturated.any() and np.abs(tr.q_x).max() > 0.0
