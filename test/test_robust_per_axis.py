"""The per-axis robust rate design of a model set decoupled by axis (``quad fit-model
--structure diagonal``, ``quad_control.robust.design.synthesize_per_axis``): the shipped x500
model set and C_RP are block-diagonal by axis with exact zeros (roll states, then pitch, then
yaw; B's [omega^d, omega] columns and C's tau rows touching only their own axis), the
single-axis problems agree with the 3-axis one, and files that claim the structure without
having it are refused."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_control.blocks import StateSpace
from quad_control.robust import criterion as cr
from quad_control.robust import design as dsg
from quad_control.robust import lti, problem
from quad_sim.validation import InputError

ROOT = Path(__file__).resolve().parents[1]
RATE = ROOT / "config" / "rate"


def block_diagonal_by_axis(path: Path) -> tuple[bool, str]:
    """(ok, why not) for a design file as written: ``axis_states`` (n_roll, n_pitch, n_yaw),
    and every entry of A, B, C, D outside the axis blocks exactly 0.0 (not -0.0, not 1e-17).
    Inputs [omega^d roll, pitch, yaw, omega roll, pitch, yaw], outputs tau roll, pitch, yaw."""
    data = yaml.safe_load(path.read_text())
    ns = data.get("axis_states")
    if not ns:
        return False, "no axis_states"
    A, B, C, D = (np.asarray(data[k], float) for k in "ABCD")
    if sum(ns) != A.shape[0]:
        return False, f"axis_states {ns} for {A.shape[0]} states"
    state_axis = np.repeat(np.arange(3), ns)
    in_axis, out_axis = np.array([0, 1, 2, 0, 1, 2]), np.arange(3)
    for name, M, rows, cols in (("A", A, state_axis, state_axis), ("B", B, state_axis, in_axis),
                                ("C", C, out_axis, state_axis), ("D", D, out_axis, in_axis)):
        cross = rows[:, None] != cols[None, :]
        bad = cross & ((M != 0.0) | np.signbit(M))
        if bad.any():
            i, j = np.argwhere(bad)[0]
            return False, f"{name}[{i}, {j}] = {M[i, j]!r} between axes {rows[i]} and {cols[j]}"
    return True, ""


@pytest.fixture(scope="module")
def x500():
    return problem.load_problem("x500")


def test_shipped_x500_model_set_is_diagonal_exactly(x500):
    data = yaml.safe_load((RATE / "x500_model.yaml").read_text())
    assert data["structure"] == "diagonal" and data["model"]["axis_states"] == [4, 4, 4]
    assert x500.structure == "diagonal"
    assert lti.axis_blocks(x500.P_hat, [0, 1, 2], [0, 1, 2]) == [
        list(range(0, 4)), list(range(4, 8)), list(range(8, 12))]
    B = np.asarray(data["model"]["numerator_B"])
    assert np.all(B[:, ~np.eye(3, dtype=bool)] == 0.0)
    # the yaw bandwidth is not below the rate PID's yaw crossover (about 1 Hz)
    assert data["weights"]["f_bw_hz"] == [3.0, 3.0, 1.4]
    assert "--structure diagonal" in data["made_by"] and "--fbw 3,3,1.4" in data["made_by"]


def test_shipped_x500_design_is_block_diagonal_by_axis_exactly(x500):
    ok, why = block_diagonal_by_axis(RATE / "x500_robust.yaml")
    assert ok, why
    C, data = dsg.load(RATE / "x500_robust.yaml", x500)
    assert data["structure"] == "per-axis" and sum(data["axis_states"]) == C.nstates
    assert dsg.axis_states(dsg.two_dof(C)) == data["axis_states"]


def test_the_check_fails_on_coupled_designs(tmp_path):
    """The old x500 C_RP (a 3-axis synthesis on the dense model set) had entries of 1e-17
    between axes; a coupled design or one stray entry fails the check."""
    ok, why = block_diagonal_by_axis(RATE / "tiltquad_robust.yaml")     # dense: no structure
    assert not ok and why == "no axis_states"
    data = yaml.safe_load((RATE / "x500_robust.yaml").read_text())
    for key, i, j, v in (("A", 0, 17, 1e-17), ("B", 6, 0, -1e-300), ("C", 2, 0, 1e-12),
                         ("D", 0, 4, 3e-9), ("A", 0, 6, -0.0)):
        bad = {**data, key: [list(r) for r in data[key]]}
        bad[key][i][j] = v
        p = tmp_path / f"{key}{i}_{j}.yaml"
        p.write_text(yaml.safe_dump(bad, sort_keys=False))
        ok, why = block_diagonal_by_axis(p)
        assert not ok and why.startswith(f"{key}[{i}, {j}]"), (key, why)
        if v != 0.0:            # the loader refuses it too (-0.0 is the same number)
            with pytest.raises(InputError, match="not block-diagonal by axis"):
                dsg.load(p)


def test_axis_problems_agree_with_the_3_axis_problem(x500):
    """J of a block-diagonal loop is the max of the per-axis J (W T V permutes to
    blockdiag), the crossovers are the per-axis ones, and axis i of C_exp is C_exp_ii."""
    C, _ = dsg.load(RATE / "x500_robust.yaml", x500)
    ns = np.cumsum([0, *yaml.safe_load((RATE / "x500_robust.yaml").read_text())["axis_states"]])
    f = x500.band_grid(120)
    full = cr.criterion(x500, x500.P_hat, C, f)
    per = []
    for i in range(3):
        pa = problem.axis_problem(x500, i)
        assert pa.n_axes == 1 and pa.P_hat.nstates == 4 and pa.C_exp.D.shape == (1, 1)
        s = slice(ns[i], ns[i + 1])
        Ci = StateSpace(C.A[s, s], C.B[s, i:i + 1], C.C[i:i + 1, s], C.D[i:i + 1, i:i + 1], C.dt)
        r = cr.criterion(pa, pa.P_hat, Ci, f)
        per.append(r["per_bin"])
        assert r["crossovers_hz"][0] == pytest.approx(full["crossovers_hz"][i], rel=1e-9)
        ce = cr.frf_z(pa.C_exp, f)[:, 0, 0]
        assert np.allclose(ce, cr.frf_z(x500.C_exp, f)[:, i, i], rtol=1e-10, atol=0)
        with pytest.raises(ValueError, match="no true plant"):
            _ = pa.P_true
    assert np.allclose(np.max(per, axis=0), full["per_bin"], rtol=1e-9, atol=0)


def test_synthesize_per_axis_loopshape_is_block_diagonal(x500, tmp_path):
    """A small per-axis synthesis (loop shaping, fixed order 3 per axis): the assembled
    controller is block-diagonal by axis as built and as written, stabilises the true plant, and
    its J is the max over the axes' own Glover-McFarlane designs."""
    syn = dsg.synthesize_per_axis(x500, "loopshape", order=3)
    assert syn.structure == "per-axis" and [e["shaped_controller_order"] for e in syn.axes] == \
        [3, 3, 3]
    assert lti.is_block_diagonal_by_axis(dsg.two_dof(syn.C), dsg.DESIGN_INPUT_AXES,
                                         dsg.DESIGN_OUTPUT_AXES)
    assert cr.loop_stable(x500.P_true, syn.C)[0]
    assert syn.gamma_opt == max(e["gamma_opt_loopshape"] for e in syn.axes)
    fig = {"J_model": 1.0}
    out = dsg.save(tmp_path / "ls.yaml", x500, syn, fig, fig)
    ok, why = block_diagonal_by_axis(out)
    assert ok, why
    C, data = dsg.load(out, x500)
    assert data["axis_states"] == [e["rate_controller_order"] for e in syn.axes]
    assert np.array_equal(C.A, syn.C.A)


def test_per_axis_needs_a_diagonal_model_set(tmp_path):
    tq = problem.load_problem("tiltquad")
    assert tq.structure == "full"
    with pytest.raises(InputError, match="needs `quad fit-model --structure diagonal`"):
        problem.axis_problem(tq, 0)
    # a model file that says diagonal but is not, exactly
    data = yaml.safe_load((RATE / "x500_model.yaml").read_text())
    data["model"]["A"][0][11] = 1e-18
    p = tmp_path / "x500_model.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(InputError, match="not block-diagonal by axis with exact zeros"):
        problem.load_problem("x500", p)


def test_axis_blocks_names_the_coupling():
    A = np.diag([0.5, 0.6, 0.7])
    sys_ = StateSpace(A, np.eye(3), np.eye(3), np.zeros((3, 3)), 0.004)
    assert lti.axis_blocks(sys_, [0, 1, 2], [0, 1, 2]) == [[0], [1], [2]]
    A2 = A.copy()
    A2[0, 2] = 1e-300
    with pytest.raises(ValueError, match="state 0 couples axes 0 and 2"):
        lti.axis_blocks(StateSpace(A2, np.eye(3), np.eye(3), np.zeros((3, 3)), 0.004),
                        [0, 1, 2], [0, 1, 2])
    perm = StateSpace(A, np.eye(3)[:, [1, 0, 2]], np.eye(3)[[1, 0, 2]], np.zeros((3, 3)), 0.004)
    assert lti.axis_blocks(perm, [0, 1, 2], [0, 1, 2]) == [[1], [0], [2]]
    assert not lti.is_block_diagonal_by_axis(perm, [0, 1, 2], [0, 1, 2])  # permuted: not laid out
    assert math.isfinite(lti.spectral_abscissa(A, 0.004))
