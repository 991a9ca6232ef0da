"""Linear model (8)-(15) vs the nonlinear in-process loop for small steps (no saturation)."""

import math

import numpy as np

from quad_control.aw.linearize import linearize, simulate_linear
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import scenario_from_dict

STEP = [0.05, 0.05, 0.05, 2.0]  # m, m, m, deg
TOL = np.array([0.03, 0.03, 0.10, 0.03])  # fraction of each step (measured 1.3, 2.0, 7.4, 1.3 %)


def test_linear_matches_nonlinear_small_step():
    sc = scenario_from_dict({"duration_s": 4.0, "setpoints": [
        {"t_s": 0.0}, {"t_s": 0.5, "position_m": STEP[:3], "yaw_deg": STEP[3]}]})
    tr = run_inprocess(sc)
    assert not tr.saturated.any()
    model = linearize(build_config(sc))
    w = np.array([*STEP[:3], math.radians(STEP[3])])
    lin = simulate_linear(model, lambda k: w if tr.t[k] >= 0.5 - 1e-9 else np.zeros(4),
                          len(tr.t), saturate=False)
    nl = np.column_stack([tr.position, tr.yaw])
    err = np.abs(lin["z"] - nl).max(axis=0) / np.abs(w)
    assert np.all(err < TOL), err


def test_structure_and_signs():
    sc = scenario_from_dict({"duration_s": 1.0, "setpoints": [{"t_s": 0.0}]})
    m = linearize(build_config(sc))
    # positive roll accelerates towards -y, positive pitch towards +x (ENU/FLU)
    assert m.Ap[7, 3] < 0 and m.Ap[6, 4] > 0
    # controller: a +y error (x2^d > 0) asks for negative roll, +x error for positive pitch
    assert m.Dcw[1, 1] < 0 and m.Dcw[2, 0] > 0
    hover = m.T @ np.zeros(4) + build_config(sc).airframe.hover_thrusts
    tmax = build_config(sc).airframe.thrust_max
    assert np.allclose(m.bounds, np.minimum(hover, tmax - hover))
    assert np.allclose(m.X @ m.T, np.eye(4)) and np.array_equal(m.M, np.eye(4))
    A, _, _, _ = m.closed_loop()
    assert np.abs(np.linalg.eigvals(A)).max() < 1.0
