"""Airframe from geometry: X of paper 000 (3) and refusals at load."""

import copy
import math

import numpy as np
import pytest
import yaml

from quad_control.config import airframe_path
from quad_sim.airframe import Airframe, x_quad_rotor_positions
from quad_sim.validation import InputError


def _x500_dict():
    with airframe_path("x500").open() as fh:
        return yaml.safe_load(fh)


def test_effectiveness_matches_closed_form_of_paper_000(x500):
    ell = float(np.linalg.norm(x500.rotors[0].position[:2]))
    sigma = x500.rotors[0].sigma
    beta = [math.pi / 4 + i * math.pi / 2 for i in range(4)]
    X = np.array([
        [1, 1, 1, 1],
        [ell * math.sin(b) for b in beta],
        [-ell * math.cos(b) for b in beta],
        [sigma, -sigma, sigma, -sigma],
    ])
    np.testing.assert_allclose(x500.effectiveness, X, atol=1e-12)
    assert ell == pytest.approx(0.246, abs=1e-5)


def test_geometry_helper_gives_paper_angles():
    pos = np.array(x_quad_rotor_positions(1.0))
    ang = np.degrees(np.arctan2(pos[:, 1], pos[:, 0])) % 360
    np.testing.assert_allclose(ang, [45, 135, 225, 315])


def test_hover_near_half_thrust(x500):
    u = x500.hover_thrusts
    np.testing.assert_array_equal(u, np.full(4, x500.mass * x500.gravity / 4))
    assert 0.45 <= u[0] / x500.rotors[0].thrust_max <= 0.6


def test_tilted_rotor_axis_enters_force_and_torque():
    d = _x500_dict()
    a = np.array([0.0, math.sin(0.2), math.cos(0.2)])
    d["rotors"][0]["axis"] = a.tolist()
    af = Airframe.from_dict(d)
    np.testing.assert_allclose(af.wrench_matrix[0:3, 0], a)
    p = np.array(d["rotors"][0]["position_m"])
    np.testing.assert_allclose(af.wrench_matrix[3:6, 0], np.cross(p, a) + 0.016 * a)


@pytest.mark.parametrize(
    "mutate, words",
    [
        (lambda d: d.__setitem__("mass_kg", float("nan")), ["mass_kg", "nan"]),
        (lambda d: d.__setitem__("mass_kg", -1.0), ["mass_kg", "-1.0", "(0.0"]),
        (lambda d: d["rotors"][1].__setitem__("thrust_max_n", float("inf")), ["thrust_max_n"]),
        (lambda d: d["rotors"][2].__setitem__("spin", 0), ["spin", "-1 or +1"]),
        (lambda d: d["rotors"][0].__setitem__("axis", [0, 0.5, 0.5]), ["axis", "norm"]),
        (lambda d: d.__setitem__("colour", "red"), ["unknown key", "colour"]),
        (lambda d: d.__setitem__("inertia_kg_m2", [0.02, -0.02, 0.04]), ["inertia_kg_m2"]),
        (lambda d: [r.__setitem__("thrust_max_n", 4.0) for r in d["rotors"]],
         ["needs 4.905 N to hover", "thrust_max_n=4.0"]),
        (lambda d: [r.__setitem__("position_m", [0.17, 0.17, 0.0]) for r in d["rotors"]],
         ["singular"]),
    ],
)
def test_bad_airframes_are_refused_with_field_and_bound(mutate, words):
    d = copy.deepcopy(_x500_dict())
    mutate(d)
    with pytest.raises(InputError) as err:
        Airframe.from_dict(d, source="x500.yaml")
    for w in words:
        assert w in str(err.value)
