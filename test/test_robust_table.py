"""Paper 001, Table 1 on two grids (:mod:`quad_control.robust.table`): the band rows are the
figures stored with the designs, the rows on the paper's grid (34), and where the sup of
J(P^, C_exp) sits (``docs/paper001.md``): at an edge of the grid, by closed forms of
the PI and the weights, on both airframes."""

from __future__ import annotations

import numpy as np
import pytest

from quad_control.robust import criterion as cr
from quad_control.robust import design as dsg
from quad_control.robust import problem, table
from quad_sim.validation import InputError

#: the grid (34) as printed in the paper [Hz]
GRID_34 = [0.25, 0.5, 0.75, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 12.0, 16.0, 20.0]
GRID_KEYS = {"grid", "grid_range_hz", "grid_points"}
ON_GRID = ("J_model", "f_peak_hz", "J_WC_dyn", "J_WC_sta", "J_true")


@pytest.fixture(scope="module")
def rows():
    """{airframe: rows_for(airframe, grid="both")} (band rows, then the paper-grid rows)."""
    return {af: table.rows_for(af, grid="both") for af in table.AIRFRAMES}


def row(rows, af, ctrl, grid):
    (r,) = [r for r in rows[af] if r["controller"] == ctrl and r["grid"] == grid]
    return r


def test_paper_grid_is_34_and_the_model_sets_grid():
    f = table.paper_grid_hz()
    assert f.tolist() == GRID_34
    for af in table.AIRFRAMES:
        assert problem.load_problem(af).grid_hz.tolist() == GRID_34


@pytest.mark.parametrize("af", table.AIRFRAMES)
def test_band_rows_are_the_old_figures(rows, af):
    """The default rows: evaluate()'s dict bit for bit plus the three grid keys, equal to the
    Table 1 figures stored in the design file when it was made, and the published ones."""
    prob = problem.load_problem(af)
    C, data = dsg.load(table.design_path(af), prob)
    band = table.rows_for(af)
    assert [r["grid"] for r in rows[af]] == ["band", "band", "paper", "paper"]
    assert band == rows[af][:2]
    for r, K in zip(band, (prob.C_exp, C), strict=True):
        ev = dsg.evaluate(prob, K)
        assert set(r) - set(ev) - GRID_KEYS == ({"airframe", "controller", "minimised"}
                                                | ({"order", "design", "gamma_opt"}
                                                   if r["controller"] == "C_RP" else set()))
        for k, v in ev.items():
            assert r[k] == v, k                 # floats, lists of floats, the margins' dicts
        stored = data["table1"][r["controller"]]
        for k in (*ON_GRID, "J_model_full"):
            assert r[k] == pytest.approx(float(stored[k]), rel=1e-9), (r["controller"], k)
        assert r["grid_range_hz"] == [0.01, 20.0]
        assert r["grid_points"] == prob.band_grid().size == 336
    # the published table (README, tolerance: its 2 decimals)
    want = {"tiltquad": [(10.46, 10.48, 10.48, 10.46), (3.09, 3.09, 3.09, 3.09)],
            "x500": [(10.25, 10.41, 10.41, 10.25), (2.36, 2.41, 2.44, 2.37)]}[af]
    for r, w in zip(band, want, strict=True):
        got = (r["J_model"], r["J_WC_dyn"], r["J_WC_sta"], r["J_true"])
        assert got == pytest.approx(w, abs=0.005), (af, r["controller"])


def test_paper_grid_rows(rows):
    """J, J_WC on the grid (34) (tolerance 0.005 on J, 0.01 on J_WC), the arg-sups exactly
    (grid points), and the grid-independent figures taken from the band rows."""
    want = {("tiltquad", "C_exp"): (7.009, 0.25, 7.026, 7.029),
            ("tiltquad", "C_RP"): (3.063, 0.25, 3.069, 3.070),
            ("x500", "C_exp"): (5.292, 0.25, 5.453, 5.453),
            ("x500", "C_RP"): (2.364, 0.25, 2.409, 2.445)}
    for (af, ctrl), (j, fpk, jwd, jws) in want.items():
        p, b = row(rows, af, ctrl, "paper"), row(rows, af, ctrl, "band")
        assert p["J_model"] == pytest.approx(j, abs=0.005)
        assert p["f_peak_hz"] == fpk
        assert p["J_WC_dyn"] == pytest.approx(jwd, abs=0.01)
        assert p["J_WC_sta"] == pytest.approx(jws, abs=0.01)
        assert p["grid_range_hz"] == [0.25, 20.0] and p["grid_points"] == 13
        # the grid (34) lies within the band grid: no sup on it exceeds the band's
        for k in ("J_model", "J_WC_dyn", "J_WC_sta", "J_true"):
            assert p[k] <= b[k] * (1 + 1e-9), (af, ctrl, k)
        assert p["J_model"] <= p["J_WC_dyn"] <= p["J_WC_sta"] + 1e-9
        assert p["f_peak_WC_dyn_hz"] in GRID_34
        for k in ("crossovers_hz", "J_model_full", "stable_true", "order"):
            assert p.get(k) == b.get(k), k
    # paper: C_exp 18.87, C_RP 3.04; on (34) C_RP is within 1 % of it, C_exp far from it
    assert row(rows, "tiltquad", "C_RP", "paper")["J_model"] == pytest.approx(3.04, rel=0.01)
    assert row(rows, "tiltquad", "C_exp", "paper")["J_model"] < 18.87 / 2


def test_tiltquad_cexp_sup_is_the_pitch_pi_low_frequency_limit(rows):
    """Below crossover |P^| is large and J -> sqrt(1 + 1 / |Cs|^2), Cs = C / (W1 W2): with
    C = kp + ki / s and W1 = k (s + z1) / s, J -> sqrt(1 + (k z1 / ki)^2) as f -> 0. The band
    row's sup (0.01 Hz) is the pitch value, within 0.2 % of the limit and 0.05 % of the
    finite-frequency form; the local maximum near crossover is 4.6 at 2 Hz."""
    prob = problem.load_problem("tiltquad")
    k, z1 = prob.wts.k, prob.wts.z1
    kp = np.asarray(prob.rate_params["pid.kp"], float)
    ki = np.asarray(prob.rate_params["pid.ki"], float)
    limit = np.sqrt(1 + (k * z1 / ki) ** 2)
    b = row(rows, "tiltquad", "C_exp", "band")
    assert b["f_peak_hz"] == 0.01
    assert int(np.argmax(limit)) == 1 and limit[1] == pytest.approx(10.475, abs=0.001)
    assert b["J_model"] == pytest.approx(limit[1], rel=0.002) and b["J_model"] < limit[1]
    s = 2j * np.pi * 0.01
    at = np.sqrt(1 + np.abs(k * (s + z1)) ** 2 / np.abs(ki + kp * s) ** 2)
    assert b["J_model"] == pytest.approx(at[1], rel=5e-4)
    f = np.linspace(1.0, 3.0, 401)
    per = cr.criterion(prob, prob.P_hat, prob.C_exp, f)["per_bin"]
    assert float(per.max()) == pytest.approx(4.60, abs=0.01)
    assert f[np.argmax(per)] == pytest.approx(2.0, abs=0.05)
    # on (34) the sup is at its lowest line, 0.25 Hz, on the same low-frequency slope
    p = row(rows, "tiltquad", "C_exp", "paper")
    assert p["f_peak_hz"] == 0.25 and 4.60 < p["J_model"] < b["J_model"]


def test_x500_cexp_sup_is_the_yaw_pi_low_frequency_limit(rows):
    """With the yaw weight at f_bw = 1.4 Hz (W1's integrator gain k z1 = 1.03 against the yaw
    PI's ki = 0.1) the x500's sup of J(P^, C_exp) is, as on the tiltquad, a low-frequency edge
    value: sqrt(1 + (k z1 / ki)^2) = 10.36 as f -> 0, 10.25 at 0.01 Hz (the finite-frequency
    form within 0.2 %; the model set is diagonal, so the axes' J separate exactly). The
    high-frequency rise of the PID (no roll-off, against W2's) stays below it on the band: 3.25
    at 20 Hz, 4.07 at 25 Hz."""
    prob = problem.load_problem("x500")
    k, z1 = prob.wts.k, prob.wts.z1
    kp = np.asarray(prob.rate_params["pid.kp"], float)
    ki = np.asarray(prob.rate_params["pid.ki"], float)
    limit = np.sqrt(1 + (k * z1 / ki) ** 2)
    b = row(rows, "x500", "C_exp", "band")
    assert b["f_peak_hz"] == 0.01 and b["J_model"] == pytest.approx(10.25, abs=0.005)
    assert int(np.argmax(limit)) == 2 and limit[2] == pytest.approx(10.359, abs=0.001)
    assert b["J_model"] < limit[2]
    s = 2j * np.pi * 0.01
    at = np.sqrt(1 + np.abs(k * (s + z1)) ** 2 / np.abs(ki + kp * s) ** 2)
    assert b["J_model"] == pytest.approx(at[2], rel=2e-3)
    for fe, want in ((20.0, 3.25), (25.0, 4.07)):
        j = cr.criterion(prob, prob.P_hat, prob.C_exp, [fe])["J"]
        assert j == pytest.approx(want, abs=0.005)
    f = np.logspace(np.log10(5.0), np.log10(20.0), 100)
    per = cr.criterion(prob, prob.P_hat, prob.C_exp, f)["per_bin"]
    assert np.all(np.diff(per[f >= 6.0]) > 0)            # rising from 6 Hz to the edge
    # on (34) the sup is at its lowest line, 0.25 Hz, on the same low-frequency slope
    p = row(rows, "x500", "C_exp", "paper")
    assert p["f_peak_hz"] == 0.25 and p["J_model"] == pytest.approx(5.29, abs=0.005)


def test_markdown_and_summary_name_the_grid(rows):
    allr = [r for af in table.AIRFRAMES for r in rows[af]]
    text = table.markdown(allr)
    assert "| J(P^, C) | J at f [Hz] |" in text
    assert "| tiltquad | C_exp | none (PI) | 10.46 | 0.01 |" in text
    assert "| tiltquad | C_exp | none (PI) | 7.01 | 0.25 |" in text
    assert "| x500 | C_exp | none (PID) | 10.25 | 0.01 |" in text
    assert "| x500 | C_RP | skewmu per axis: J_WC | 2.36 | 0.25 |" in text
    assert text.count("| band 0.01-20 Hz |") == 4 and text.count("| paper (34) 0.25-20 Hz |") == 4
    assert "| paper (tiltquad) | C_RP | J_WC | 3.04 | - |" in text
    g = table.summary(allr)
    assert len(g) == 4 and g[0].startswith("tiltquad: J(C_RP) / J(C_exp) = 0.295")
    assert g[1].startswith("tiltquad [J, J_WC on the grid paper (34)]: J(C_RP) / J(C_exp) = 0.437")
    # rows without a grid key (as `quad synth-rate` builds them) are band rows
    bare = [{k: v for k, v in r.items() if k not in GRID_KEYS} for r in rows["x500"][:2]]
    assert "| band |" in table.markdown(bare, paper=False)
    assert table.summary(bare) == table.summary(rows["x500"][:2])


def test_unknown_grid_is_refused():
    with pytest.raises(InputError, match="grid: 'fine'"):
        table.rows_for("tiltquad", grid="fine")
