"""Control-relevant model fit, coprime factors, validation bound and model-set files (paper 001,
Sections 4-6, 7.2; quad_control.ident.fit / modelset, ``quad fit-model``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quad_control.cli import main
from quad_control.config import default_params
from quad_control.ident import fit as fm
from quad_control.ident.modelset import load_model_set, save_model_set
from quad_control.ident.truth import rate_controller_frf
from quad_sim.validation import InputError

GRID = np.array([0.25, 0.5, 0.75, 1, 2, 3, 4, 5, 6, 8, 12, 16, 20], float)
DT = 1.0 / 250.0


def _true_model() -> fm.RationalModel:
    """A known order-2 3 x 3 plant (integrator-like pole, a lag, small couplings)."""
    w_s = 30.0
    # a(x) = (x + 0.01)(x + 2.0) in x = w / w_s
    a = np.array([0.02, 2.01])
    gains = np.array([60.0, 45.0, 25.0])
    B = np.zeros((3, 3, 3))
    B[0] = np.diag(gains) * 2.0 / w_s + 0.05 * np.array([[0, 1, 0.5], [0.3, 0, 1], [1, 0.2, 0]])
    B[1] = 0.02 * np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    return fm.RationalModel(a, B, w_s, DT)


@pytest.fixture(scope="module")
def exact():
    params = default_params("rate_controller")
    C_r, C_y = rate_controller_frf(params, GRID)
    m = _true_model()
    P = m.frf(GRID)
    T = fm.T_of(P, C_y)
    wts = fm.loop_weights(GRID, P, DT)
    return {"params": params, "C_r": C_r, "C_y": C_y, "P": P, "T": T, "wts": wts, "model": m}


def test_fit_recovers_known_system(exact):
    r = fm.fit(GRID, exact["T"], exact["C_y"], exact["wts"], DT, order=2)
    assert r.error.max() < 1e-6
    f_off = np.array([0.33, 1.7, 7.1, 14.0, 30.0])     # off the grid: the system, not the data
    P_hat, P_true = r.model.frf(f_off), exact["model"].frf(f_off)
    assert np.all(fm.smax(P_hat - P_true) / fm.smax(P_true) < 1e-5)
    P_ss = r.model.state_space()
    assert P_ss.dt == DT and P_ss.nstates == 6
    assert np.abs(fm.ss_frf(P_ss, GRID) - exact["P"]).max() < 1e-8 * np.abs(
        exact["P"]).max()


def test_fit_on_noisy_data_is_control_relevant(exact):
    rng = np.random.default_rng(3)
    P = exact["P"] * (1 + 0.02 * (rng.standard_normal((13, 3, 3))
                                  + 1j * rng.standard_normal((13, 3, 3))))
    T = fm.T_of(P, exact["C_y"])
    r = fm.fit(GRID, T, exact["C_y"], exact["wts"], DT, order=2)
    # Lawson: the minimax levels the weighted error over the bins
    assert r.error.max() < 1.6 * np.median(r.error)
    assert r.error.max() <= min(r.history) + 1e-12


def test_coprime_factors_normalised_on_grid(exact):
    w = fm.tustin_w(GRID, DT)
    Ps, Cs = fm.shape(exact["wts"], w, exact["P"], exact["C_y"])
    Nl, Dl, Nc, Dc = fm.controller_factors(Cs)
    I3 = np.eye(3)
    L = np.concatenate([Nl, Dl], axis=2)
    R = np.concatenate([Dc, -Nc], axis=1)
    H = np.conj(np.transpose(L, (0, 2, 1)))
    assert np.abs(L @ H - I3).max() < 1e-12                        # [N~ D~] co-inner
    assert np.abs(np.conj(np.transpose(R, (0, 2, 1))) @ R - I3).max() < 1e-12   # (21)
    assert np.abs(np.linalg.solve(Dl, Nl) - Cs).max() < 1e-9 * np.abs(Cs).max()
    assert np.abs(Nc @ np.linalg.inv(Dc) - Cs).max() < 1e-9 * np.abs(Cs).max()
    ND = fm.model_factors(Ps, Nl, Dl)                                # (18)
    assert np.abs(Dl @ ND[:, 3:] + Nl @ ND[:, :3] - I3).max() < 1e-10
    WTV = fm.shaped_T(exact["wts"], w, exact["T"])
    assert np.abs(ND @ L - WTV).max() < 1e-9 * np.abs(WTV).max()
    assert np.abs(fm.data_factors(WTV, Nl, Dl) - ND).max() < 1e-9    # (20) on exact data


@pytest.mark.parametrize("discrete", [False, True])
def test_state_space_ncf_normalised(exact, discrete):
    m = exact["model"]
    sys_ = m.state_space() if discrete else m.continuous_ss()
    dt = sys_.dt
    assert (dt == DT) if discrete else dt is None
    Nss, Mss = fm.ncf_right(sys_)
    assert Nss.dt == Mss.dt == dt and Nss.A is Mss.A
    f = np.r_[GRID, 60.0]
    N = fm.ss_frf(Nss, f)
    M = fm.ss_frf(Mss, f)
    s = np.conj(np.transpose(N, (0, 2, 1))) @ N + np.conj(np.transpose(M, (0, 2, 1))) @ M
    assert np.abs(s - np.eye(3)).max() < 1e-8
    P = fm.ss_frf(sys_, f)
    assert np.abs(N @ np.linalg.inv(M) - P).max() < 1e-7 * np.abs(P).max()
    Af = Nss.A
    assert np.max(np.linalg.eigvals(Af).real if not dt else np.abs(np.linalg.eigvals(Af))) < (
        0.0 if not dt else 1.0)


def test_gamma_hand_value(exact):
    """Validation sets built as T^ + W^-1 [D_c; -N_c] Delta [N~ D~] V^-1 with known Delta."""
    w = fm.tustin_w(GRID, DT)
    wts, C = exact["wts"], exact["C_y"]
    P_hat = exact["P"]
    _, Cs = fm.shape(wts, w, P_hat, C)
    Nl, Dl, Nc, Dc = fm.controller_factors(Cs)
    W1, W2 = wts.w1(w), wts.w2(w)
    wl = np.concatenate([W2, 1 / W1], axis=1)
    vr = np.concatenate([1 / W2, W1], axis=1)
    rng = np.random.default_rng(0)
    levels = [np.full(13, 0.1), np.full(13, 0.05)]
    levels[0][5] = 0.3          # set 1 peaks at 3 Hz
    levels[1][12] = 0.45        # set 2 peaks at 20 Hz: gamma = 0.45
    T_hat = fm.T_of(P_hat, C)
    gts = []
    for lev in levels:
        Tv = np.empty_like(T_hat)
        for k in range(13):
            X = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
            Dk = lev[k] * X / np.linalg.norm(X, 2)
            dWTV = np.vstack([Dc[k], -Nc[k]]) @ Dk @ np.hstack([Nl[k], Dl[k]])
            Tv[k] = T_hat[k] + dWTV / wl[k][:, None] / vr[k][None, :]
        g, direct, _ = fm.gamma_per_bin(wts, w, Tv, P_hat, C)
        assert np.allclose(g, lev, rtol=1e-9)
        assert np.allclose(direct, lev, rtol=1e-9)
        gts.append(g)
    gt = np.max(gts, axis=0)
    assert gt.max() == pytest.approx(0.45, rel=1e-9)
    ob = fm.overbound(GRID, gt)
    mag = ob.mag(GRID)
    assert np.all(mag >= gt * (1 - 1e-9))
    assert np.all(ob.zeros > 0) and np.all(ob.poles > 0)             # stable, minimum phase


def test_gamma_sigma_from_covariance(exact):
    """The noise of gamma~ (gamma_sigma_per_bin, first order) against Monte Carlo: validation
    sets T^ + W^-1 [D_c; -N_c] Delta [N~ D~] V^-1 (Delta with singular values 0.2, 0.06, 0.02)
    plus circular complex noise of a known covariance T_cov per bin; the standard deviation of
    gamma~ over 600 draws within 12 % of the formula on every bin, and gamma~ + 3 sigma above
    the noise-free gamma~ in >= 99 % of the draws."""
    w = fm.tustin_w(GRID, DT)
    wts, C = exact["wts"], exact["C_y"]
    P_hat = exact["P"]
    _, Cs = fm.shape(wts, w, P_hat, C)
    Nl, Dl, Nc, Dc = fm.controller_factors(Cs)
    W1, W2 = wts.w1(w), wts.w2(w)
    wl = np.concatenate([W2, 1 / W1], axis=1)
    vr = np.concatenate([1 / W2, W1], axis=1)
    rng = np.random.default_rng(3)
    T_hat = fm.T_of(P_hat, C)
    Tv = np.empty_like(T_hat)
    Lc = np.empty((13, 36, 36), complex)
    for k in range(13):
        U, _ = np.linalg.qr(rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3)))
        V, _ = np.linalg.qr(rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3)))
        Dk = U @ np.diag([0.2, 0.06, 0.02]) @ V.conj().T
        dWTV = np.vstack([Dc[k], -Nc[k]]) @ Dk @ np.hstack([Nl[k], Dl[k]])
        Tv[k] = T_hat[k] + dWTV / wl[k][:, None] / vr[k][None, :]
        # noise in the shaped domain of about 0.004 per entry, mapped back (vec column-major)
        A = (rng.standard_normal((36, 36)) + 1j * rng.standard_normal((36, 36))) * 0.004 / 6
        scale = 1.0 / np.kron(vr[k], wl[k])                      # vec(W^-1 X V^-1)
        Lc[k] = scale[:, None] * A
    T_cov = Lc @ np.conj(np.transpose(Lc, (0, 2, 1)))
    g0, _, _ = fm.gamma_per_bin(wts, w, Tv, P_hat, C)
    sig = fm.gamma_sigma_per_bin(wts, w, Tv, T_cov, P_hat, C)
    assert np.all(sig > 0)
    draws = []
    for _ in range(600):
        z = (rng.standard_normal((13, 36)) + 1j * rng.standard_normal((13, 36))) / np.sqrt(2)
        dT = np.einsum("kij,kj->ki", Lc, z).reshape(13, 6, 6, order="F")
        draws.append(fm.gamma_per_bin(wts, w, Tv + dT, P_hat, C)[0])
    draws = np.array(draws)
    emp = draws.std(axis=0)
    print("sigma formula", np.round(sig, 5), "Monte Carlo", np.round(emp, 5))
    assert np.all(np.abs(emp / sig - 1) < 0.12)
    assert np.mean(draws + 3 * sig[None, :] >= g0[None, :]) >= 0.99


def _write_frf(path, exact, P=None, **over):
    P = exact["P"] if P is None else P
    arrays = {"format": np.array("quad_control FRF v1"), "freq_hz": GRID,
              "fs_hz": np.array(250.0), "period_s": np.array(4.0), "P": P,
              "T": fm.T_of(P, exact["C_y"]), "T_cov": np.tile(1e-8 * np.eye(36), (13, 1, 1)),
              "C_r": exact["C_r"], "C_y": exact["C_y"],
              "info": np.array(json.dumps({"truth": {"airframe": "x500"}}))}
    arrays.update(over)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def test_cli_fit_model_and_fingerprint(tmp_path, exact, capsys):
    a = _write_frf(tmp_path / "a" / "frf.npz", exact)
    rng = np.random.default_rng(1)
    Pv = exact["P"] * (1 + 0.01 * rng.standard_normal((13, 3, 3)))
    b = _write_frf(tmp_path / "b" / "frf.npz", exact, P=Pv)
    out = tmp_path / "rate" / "x500_model.yaml"
    assert main(["fit-model", str(a.parent), str(b), "--out", str(out), "--order", "2"]) == 0
    assert "gamma =" in capsys.readouterr().out
    params = default_params("rate_controller")
    d = load_model_set(out, "x500", params)
    assert d["model"]["A"].shape == (6, 6)
    assert d["fit_error"]["max"] < 1e-6
    assert 0 < d["gamma"] < 0.2
    assert d["validation"]["independent"]
    assert max(d["factors"]["checks_max_abs"].values()) < 1e-8
    # refusals, naming what differs
    p2 = dict(params, **{"pid.kp": [0.31, 0.3, 0.25]})
    with pytest.raises(InputError, match=r"controller C_exp.*controller\.pid\.kp"):
        load_model_set(out, "x500", p2)
    with pytest.raises(InputError, match=r"sample time.*dt_s"):
        load_model_set(out, "x500", dict(params, rate_hz=500.0))
    with pytest.raises(InputError,
                       match=r"made for another airframe; .*airframe: 'x500' -> 'tiltquad'"):
        load_model_set(out, "tiltquad", params)
    save_model_set(tmp_path / "m.yaml", {"model": {"A": [[0.0]], "B": [[0.0]], "C": [[0.0]],
                                                   "D": [[0.0]]}, "grid_hz": [1.0],
                                         "gamma": 0.1}, "x500", params)
    assert load_model_set(tmp_path / "m.yaml", "x500", params)["gamma"] == 0.1


@pytest.mark.parametrize("case", ["missing", "format", "order", "grid", "controller", "out",
                                  "rate_hz", "fbw"])
def test_cli_bad_inputs_exit_2_nothing_written(tmp_path, exact, capsys, case):
    a = _write_frf(tmp_path / "a" / "frf.npz", exact)
    args = [str(a)]
    out = tmp_path / "o" / "m.yaml"
    extra = ["--order", "2"]
    if case == "missing":
        args.append(str(tmp_path / "nope"))
    elif case == "format":
        args.append(str(_write_frf(tmp_path / "b" / "frf.npz", exact,
                                   format=np.array("something else"))))
    elif case == "order":
        extra = ["--order", "0"]
    elif case == "grid":
        args.append(str(_write_frf(tmp_path / "b" / "frf.npz", exact, freq_hz=GRID * 1.01)))
    elif case == "controller":
        args = [str(_write_frf(tmp_path / "b" / "frf.npz", exact, C_y=exact["C_y"] * 1.1))]
    elif case == "out":
        out = tmp_path / "o" / "m.txt"
    elif case == "rate_hz":
        args = [str(_write_frf(tmp_path / "b" / "frf.npz", exact, fs_hz=np.array(500.0)))]
    elif case == "fbw":
        extra += ["--fbw", "3,3"]
    assert main(["fit-model", *args, "--out", str(out), *extra]) == 2
    assert "error:" in capsys.readouterr().err
    assert not out.exists() and not out.parent.exists()


def test_diagonal_fit_has_exact_zero_cross_terms(exact):
    """structure="diagonal": the off-diagonal numerator terms are no parameters but exact
    zeros, the realisation is block-diagonal by axis (roll states, then pitch, then yaw) with
    exact zeros, and it is the model's frequency response; on a decoupled plant the fit is
    exact."""
    from quad_control.robust import lti

    r = fm.fit(GRID, exact["T"], exact["C_y"], exact["wts"], DT, order=2, structure="diagonal")
    off = ~np.eye(3, dtype=bool)
    assert np.all(r.model.B[:, off] == 0.0) and r.model.diagonal
    assert np.all(r.model.B[:, ~off] != 0.0)
    for sys_ in (r.model.state_space(), r.model.continuous_ss()):
        assert sys_.nstates == 6
        assert lti.is_block_diagonal_by_axis(sys_, [0, 1, 2], [0, 1, 2])
        assert lti.axis_blocks(sys_, [0, 1, 2], [0, 1, 2]) == [[0, 1], [2, 3], [4, 5]]
        for M in (sys_.A, sys_.B, sys_.C, sys_.D):      # every cross entry exactly 0.0
            blk = np.kron(np.eye(3), np.ones((M.shape[0] // 3, M.shape[1] // 3)))
            assert np.all(M[blk == 0] == 0.0)
    assert np.abs(fm.ss_frf(r.model.state_space(), GRID) - r.model.frf(GRID)).max() < \
        1e-9 * np.abs(r.model.frf(GRID)).max()
    # the full fit of the same data uses the couplings (the diagonal one cannot)
    full = fm.fit(GRID, exact["T"], exact["C_y"], exact["wts"], DT, order=2)
    assert full.error.max() < 1e-6 < r.error.max()
    assert not full.model.diagonal
    # a decoupled plant: recovered exactly
    m = _true_model()
    Bd = m.B * np.eye(3)[None]
    dec = fm.RationalModel(m.a, Bd, m.w_s, DT)
    T = fm.T_of(dec.frf(GRID), exact["C_y"])
    r2 = fm.fit(GRID, T, exact["C_y"], exact["wts"], DT, order=2, structure="diagonal")
    assert r2.error.max() < 1e-6
    with pytest.raises(ValueError, match="structure"):
        fm.fit(GRID, T, exact["C_y"], exact["wts"], DT, order=2, structure="sparse")


def test_cli_fit_model_diagonal_structure(tmp_path, exact):
    """`quad fit-model --structure diagonal`: the file says so, holds the states per axis and
    the command that made it, and its A, B, C, D are block-diagonal by axis, exactly."""
    from quad_control.robust import lti

    m = _true_model()
    P = fm.RationalModel(m.a, m.B * np.eye(3)[None], m.w_s, DT).frf(GRID)
    a = _write_frf(tmp_path / "a" / "frf.npz", exact, P=P)
    b = _write_frf(tmp_path / "b" / "frf.npz", exact, P=P * 1.01)
    out = tmp_path / "m.yaml"
    assert main(["fit-model", str(a.parent), str(b), "--out", str(out), "--order", "2",
                 "--structure", "diagonal", "--fbw", "3,3,1.4"]) == 0
    d = load_model_set(out, "x500", default_params("rate_controller"))
    assert d["structure"] == "diagonal" and d["model"]["axis_states"] == [2, 2, 2]
    assert d["made_by"] == (f"quad fit-model {a.parent} {b} --out {out} --order 2 --fbw 3,3,1.4 "
                            "--structure diagonal")
    assert d["validation_frfs"] == [str(b)]
    sys_ = lti.ss(*(d["model"][k] for k in "ABCD"), DT)
    assert lti.is_block_diagonal_by_axis(sys_, [0, 1, 2], [0, 1, 2])
    assert main(["fit-model", str(a), "--out", str(tmp_path / "x.yaml"), "--structure",
                 "banded"]) == 2
