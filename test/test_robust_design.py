"""quad_control.robust on the shipped model sets and designs: the generalised plant of the D-K
step, the stored C_RP on the true linearised loop (stability, the margins it reports, Table 1
figures), fingerprint refusals, `quad synth-rate` end to end and its refusals, and a flight of
the in-process loop with the stored controller."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from quad_control.blocks import StateSpace
from quad_control.cli import main as quad
from quad_control.robust import criterion as cr
from quad_control.robust import design as dsg
from quad_control.robust import lti, problem, skewmu
from quad_sim.validation import InputError

ROOT = Path(__file__).resolve().parents[1]
RATE = ROOT / "config" / "rate"
AIRFRAMES = [a for a in ("x500", "tiltquad")
             if (RATE / f"{a}_model.yaml").is_file() and (RATE / f"{a}_robust.yaml").is_file()]


@pytest.fixture(scope="module")
def x500_problem():
    return problem.load_problem("x500")


def test_generalized_plant_closes_to_the_dual_youla_lft(x500_problem):
    """F_l(G, Cs) in w equals lft_blocks on the z grid (blocks independent of the factors'
    unitary freedom: M22 exactly, sigma(M11) and the skewed-mu bound)."""
    pb = x500_problem
    Ps = skewmu.shaped_plant_w(pb)
    from quad_control.robust import loopshape

    Cs, _, _ = loopshape.central(Ps)
    G = skewmu.generalized_plant(pb, Ps)
    f = np.array([0.1, 1.0, 3.0, 20.0])
    M1 = lti.frf(skewmu.lower_lft(G, Cs), pb.w_of(f))
    C = dsg.shaped_to_rate(pb, Cs)
    Pf, Cf, Ce = (cr.frf_z(s, f) for s in (pb.P_hat, C, pb.C_exp))
    Pss, Css = cr.shaped(pb, Pf, Cf, f)
    _, Cse = cr.shaped(pb, Pf, Ce, f)
    M2 = cr.lft_blocks(Pss, Css, Cse)
    for k in range(len(f)):
        assert np.max(np.abs(M1[k][3:, 3:] - M2[k][3:, 3:])) < 1e-8
        assert cr.smax(M1[k][:3, :3]) == pytest.approx(cr.smax(M2[k][:3, :3]), rel=1e-7)
        assert cr.skewed_mu(M1[k], pb.gamma)[0] == pytest.approx(
            cr.skewed_mu(M2[k], pb.gamma)[0], rel=1e-6)


def test_criterion_of_c_exp_equals_the_model_sets_fit(x500_problem):
    """J(P^, C_exp) on the identification grid from the state spaces = sup of the shaped
    T(P^, C_exp) computed from the model file's own frequency data path (fit.py)."""
    pb = x500_problem
    f = pb.grid_hz
    r = cr.criterion(pb, pb.P_hat, pb.C_exp, f)
    Pf, Cf = cr.frf_z(pb.P_hat, f), cr.frf_z(pb.C_exp, f)
    ref = cr.smax(fm_shaped_T(pb, f, Pf, Cf))
    assert np.max(np.abs(r["per_bin"] - ref)) < 1e-9 * ref.max()
    # J_WC of C_exp: the affine bound J + gamma holds on the grid
    w = cr.worst_case(pb, pb.C_exp, f, dynamic=False)
    assert np.all(w["per_bin"] <= r["per_bin"] + pb.gamma + 1e-9)
    assert np.all(w["per_bin"] >= r["per_bin"] - 1e-9)


def fm_shaped_T(pb, f, Pf, Cf):
    from quad_control.ident import fit as fm

    return fm.shaped_T(pb.wts, pb.w_of(f), fm.T_of(Pf, Cf))


@pytest.mark.parametrize("airframe", AIRFRAMES)
def test_stored_design_stabilises_the_true_loop_with_its_margins(airframe):
    pb = problem.load_problem(airframe)
    C, data = dsg.load(RATE / f"{airframe}_robust.yaml", pb)
    stored = data["table1"]["C_RP"]
    ok, _rad = cr.loop_stable(pb.P_true, C)
    assert ok and stored["stable_true"] is True
    assert cr.loop_stable(pb.P_hat, C)[0]
    margins = dsg.loop_margins(pb.P_true, C)
    for i, (m, s) in enumerate(zip(margins, stored["margins_true"], strict=True)):
        assert m["gain_margin"] == pytest.approx(s["gain_margin"], rel=1e-6)
        assert m["phase_margin_deg"] == pytest.approx(s["phase_margin_deg"], rel=1e-6)
        assert m["gain_margin"] > 1.5 and m["phase_margin_deg"] > 25.0
        # the gain margin is where the loop-at-a-time scaling of input i goes unstable
        gm = m["gain_margin"]
        for k, stable in ((0.97 * gm, True), (1.03 * gm, False)):
            P = pb.P_true
            sc = np.ones(3)
            sc[i] = k
            Pk = StateSpace(P.A, P.B * sc[None, :], P.C, P.D * sc[None, :], P.dt)
            assert cr.loop_stable(Pk, C)[0] is stable, (airframe, i, k)
    # the stored Table 1 figures are this controller's
    nom = cr.criterion(pb, pb.P_hat, C, pb.band_grid())
    tr = cr.criterion(pb, pb.P_true, C, pb.band_grid())
    assert nom["J"] == pytest.approx(stored["J_model"], rel=1e-9)
    assert tr["J"] == pytest.approx(stored["J_true"], rel=1e-9)
    ce = cr.criterion(pb, pb.P_hat, pb.C_exp, pb.band_grid())
    assert nom["J"] < ce["J"]
    if airframe == "x500":
        assert nom["J"] <= ce["J"] / 4.0                # the goal


def test_design_refused_for_another_airframe_or_sample_time(tmp_path):
    from quad_control.config import load_airframe
    from quad_control.fingerprint import sha256
    from quad_control.rate import make_rate_controller
    from quad_control.robust.design_io import check_design

    path = RATE / "x500_robust.yaml"
    ctrl = make_rate_controller("statespace", {"design": str(path)}, 0.004,
                                airframe=load_airframe("x500"))
    assert ctrl.system.ninputs == 6
    with pytest.raises(InputError, match=r"made for another airframe; .*airframe: 'x500' -> "
                                         r"'tiltquad'"):
        make_rate_controller("statespace", {"design": str(path)}, 0.004,
                             airframe=load_airframe("tiltquad"))
    with pytest.raises(InputError, match=r"made for another sample time; .*dt: 0\.004 -> 0\.002"):
        make_rate_controller("statespace", {"design": str(path)}, 0.002,
                             airframe=load_airframe("x500"))
    _, data = dsg.load(path)
    fp = dict(data["fingerprint"])
    fp["airframe_params"] = {**fp["airframe_params"], "airframe.mass_kg": 9.9}
    fp["airframe_sha256"] = sha256(fp["airframe_params"])     # made for a heavier x500
    with pytest.raises(InputError, match=r"made for another airframe; differing \(then -> now\): "
                                         r"airframe\.mass_kg: 9\.9 -> 2\.0\. Remake"):
        check_design(fp, "x500", 0.004, "design")
    fp["airframe_sha256"] = "0" * 64                          # edited after it was made
    with pytest.raises(InputError, match=r"no longer matches its stored SHA-256 000000000000"):
        check_design(fp, "x500", 0.004, "design")
    with pytest.raises(InputError, match=r"made for another sample time; .*dt_s: 0\.004 -> 0\.002"):
        check_design(data["fingerprint"], "x500", 0.002, "design")
    # another model set: the stored figures would not be this design's
    pb = problem.load_problem("x500")
    pb2 = dataclasses.replace(pb, model_file_sha256="f" * 64)
    with pytest.raises(InputError, match=r"made for another model set; .*model_file_sha256: "
                                         r"'a43634b8af6e\.\.\.' -> 'ffffffffffff\.\.\.'"):
        dsg.load(path, pb2)


def test_synth_rate_cli_end_to_end_and_refusals(tmp_path, capsys):
    out = tmp_path / "x500_ls.yaml"
    assert quad(["synth-rate", "--airframe", "x500", "--method", "loopshape", "--out",
                 str(out)]) == 0
    text = capsys.readouterr().out
    assert "| x500 | C_RP | loopshape per axis |" in text and out.is_file()
    _C, data = dsg.load(out, problem.load_problem("x500"))
    assert data["method"] == "loopshape" and data["fingerprint"]["dt_s"] == 0.004
    assert data["structure"] == "per-axis"          # the x500 model set is diagonal
    assert data["table1"]["C_RP"]["stable_true"] is True
    bad = [
        (["--airframe", "x500", "--out", str(tmp_path / "a.txt")], "must end in .yaml"),
        (["--airframe", "x500", "--out", str(tmp_path / "b.yaml"), "--order", "99"],
         "--order: 99"),
        (["--airframe", "x500", "--out", str(tmp_path / "c.yaml"), "--iterations", "0"],
         "--iterations"),
        (["--airframe", "x500", "--out", str(tmp_path / "d.yaml"), "--gamma-factor", "1.0"],
         "--gamma-factor"),
        (["--airframe", "nope", "--out", str(tmp_path / "e.yaml")], "--airframe: 'nope'"),
        (["--airframe", "x500", "--model", str(tmp_path / "none.yaml"), "--out",
          str(tmp_path / "f.yaml")], "no such model-set file"),
        (["--airframe", "tiltquad", "--model", str(RATE / "x500_model.yaml"), "--out",
          str(tmp_path / "g.yaml")], "made for another"),
        (["--out", str(tmp_path / "h.yaml")], "--airframe: required"),
    ]
    for args, msg in bad:
        assert quad(["synth-rate", *args]) == 2, args
        err = capsys.readouterr().err
        assert msg in err and "Traceback" not in err, (args, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x500_ls.yaml"]  # refusals: nothing
    # Table 1 of the stored designs, next to the paper's figures (quad reproduce paper001)
    out = tmp_path / "t1"
    assert quad(["reproduce", "paper001", "--only", "table1", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| x500 | C_RP |" in text and "| paper (tiltquad) | C_RP | J_WC | 3.04 |" in text
    assert "x500: J(C_RP) / J(C_exp) =" in text
    import json

    rows = [r for r in json.loads((out / "table1.json").read_text())["ours"]
            if r["airframe"] == "x500" and r["grid"] == "band"]
    assert [r["controller"] for r in rows] == ["C_exp", "C_RP"]
    assert rows[1]["J_model"] < rows[0]["J_model"] / 4


def test_x500_flies_the_stored_design_bumpless_from_hover():
    """In-process loop, hover then a small step, with the state-space rate controller: the
    first torque demands are zero (zero state at hover) and the vehicle follows."""
    from quad_control.loop.closed_loop import run_inprocess
    from quad_control.loop.scenario import scenario_from_dict

    sc = scenario_from_dict({"duration_s": 3.0, "airframe": "x500", "setpoints": [
        {"t_s": 0.0}, {"t_s": 1.0, "position_m": [0.3, -0.2, 0.2], "yaw_deg": 10.0}]})
    ov = {"rate_controller": {"type": "statespace",
                              "statespace.design": str(RATE / "x500_robust.yaml")}}
    tr = run_inprocess(sc, "baseline", overrides=ov)
    ref = run_inprocess(sc, "baseline")                      # the rate PID
    # demand = [thrust, tau (3)]: no bump at the start (the state starts at zero and hover
    # needs no torque; the PID's first demands answer the same gyro noise)
    first = np.abs(np.asarray(tr.demand)[:25, 1:4]).max()
    assert first <= np.abs(np.asarray(ref.demand)[:25, 1:4]).max()
    hov = tr.t < 1.0
    assert np.max(np.abs(tr.position[hov])) <= 1.5 * np.max(np.abs(ref.position[hov])) + 1e-4
    assert np.allclose(tr.position[-1], [0.3, -0.2, 0.2], atol=0.08)
    # yaw: the design's yaw crossover is 1.23 Hz (weights at f_bw = 1.4 Hz), the x500 PID's
    # 1 Hz: 2 s after the 10 deg step both are at 10.0 deg, both peaked at 11.1 deg
    assert 9.5 < np.degrees(tr.yaw[-1]) < 10.5
    assert np.degrees(tr.yaw).max() < np.degrees(ref.yaw).max() + 0.5


def test_one_dk_iteration_lowers_the_worst_case(x500_problem):
    """One D-K step from the loop-shaping controller: the skewed-mu bound (static gamma) falls,
    the controller stabilises the model and the true plant, and the w-domain bound of the
    iteration equals J_WC(P_sta) of the discretised controller on the same frequencies."""
    from quad_control.robust import loopshape

    pb = x500_problem
    Cs0, _, _ = loopshape.central(skewmu.shaped_plant_w(pb))
    lines = []
    r = skewmu.dk_iteration(pb, Cs0, iterations=1, n_freq=40, log=lines.append)
    assert len(r.history) == 2 and "D-K 1" in lines[-1]
    assert r.history[1]["bound"] < 0.95 * r.history[0]["bound"]
    C = dsg.shaped_to_rate(pb, r.Cs)
    assert cr.loop_stable(pb.P_hat, C)[0] and cr.loop_stable(pb.P_true, C)[0]
    f = np.logspace(np.log10(0.02), np.log10(0.45 / pb.dt), 40)
    w = cr.worst_case(pb, C, f, dynamic=False)
    assert w["J_WC"] == pytest.approx(r.bound, rel=1e-5)
