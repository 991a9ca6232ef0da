"""``quad fit-model FRF [FRF ...] --out FILE.yaml [--airframe NAME] [--rate-params FILE]
[--experiment FILE] [--order N] [--fbw HZ,HZ,HZ] [--structure full|diagonal]``: nominal model,
coprime factors and
model-set bound from ``quad identify`` outputs (paper 001, Sections 4.4-4.5, 7.1.2-7.2;
:mod:`quad_control.ident.fit`).

The first FRF (an ``frf.npz`` or the folder holding it) is fitted: P^ = B(w) / a(w) of degree
``--order`` in the Tustin variable, minimising max_k sigma_max(W (T_o - T(P^, C_exp)) V) with the
loop-shaping weights of Section 7.1.1 (SK iterations, then Lawson); ``--structure diagonal``
fixes the off-diagonal numerator terms at exact zeros (a vehicle whose cross-axis FRFs are noise)
and stores a realisation block-diagonal by axis (``structure: diagonal``, ``model.axis_states``;
``quad synth-rate`` then designs per axis). The others are independent
validation sets (same grid, same controller): gamma~(w_k) = sigma_max(Delta_u(w_k)) per set, the
bound gamma (38) = its max over bins and sets, and a dynamic overbound W_gamma (39)-(40). With
one FRF the bound is computed on the identification data (flagged ``independent: false``).
Noise inflation: gamma~ + 3 sigma per bin and set, sigma from the validation FRF's covariance
(:func:`quad_control.ident.fit.gamma_sigma_per_bin`), stored next to the raw values
(``noise_inflation``: ``gamma_3sigma``, ``W_gamma_3sigma``). With a ``--truth`` FRF the file
also holds gamma~ of the true plant (``fit_error.truth_gamma_tilde``, ``truth_in_model_set``).

Writes ``FILE`` (YAML: the model as discrete state space, weights, factors on the grid, the
bound, W_gamma, and the fingerprint of the airframe, C_exp and the sample time,
:mod:`quad_control.ident.modelset`). Everything is checked before anything is written: an FRF
that is missing or not ``quad_control FRF v1``, grids or controllers that differ between the
files, a controller that is not the one of ``--rate-params`` (C_y on the grid), an order
outside 1..8: exit code 2, a message, nothing written.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from quad_sim.validation import InputError

NOISE_SIGMAS = 3.0  #: gamma inflated by this many standard deviations of its noise


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit-model", help="control-relevant model, coprime factors and "
                                         "uncertainty bound from FRFs (paper 001 (17)-(20), (38))")
    p.add_argument("frfs", nargs="+", help="frf.npz files or folders: the first is fitted, the "
                                          "others validate")
    p.add_argument("--out", required=True, help="output YAML (e.g. config/rate/x500_model.yaml)")
    p.add_argument("--airframe", default=None,
                   help="airframe of the runs (default: the --truth airframe of the FRF, else "
                        "the rate controller's)")
    p.add_argument("--rate-params", default=None,
                   help="rate_controller parameter file of C_exp (default: the shipped one)")
    p.add_argument("--experiment", default=None, metavar="FILE",
                   help="the experiment (scenario) file of the runs: C_exp (its rate_controller "
                        "parameters, under --rate-params) and the airframe")
    p.add_argument("--order", type=int, default=4, help="degree of the common denominator")
    p.add_argument("--fbw", default=None, help="target crossovers roll,pitch,yaw [Hz] "
                                              "(default 3,3,0.5)")
    p.add_argument("--structure", default="full",
                   help="full: a 3 x 3 numerator (default); diagonal: the off-diagonal terms "
                        "exactly zero, a realisation block-diagonal by axis")
    p.set_defaults(func=run)


def _load(path: str) -> dict:
    from quad_control.ident.report import load_npz  # (when the command runs: CLI start-up time)

    p = Path(path)
    if p.is_dir():
        p = p / "frf.npz"
    if not p.is_file():
        raise InputError(f"{path}: no such FRF file (frf.npz of `quad identify`)")
    try:
        d = load_npz(p)
    except Exception as exc:  # any unreadable file is an input error
        raise InputError(f"{p}: not an frf.npz ({type(exc).__name__}: {exc})") from None
    if str(d.get("format")) != "quad_control FRF v1":
        raise InputError(f"{p}: format {d.get('format')!r}, need 'quad_control FRF v1'")
    missing = [k for k in ("freq_hz", "fs_hz", "P", "T", "T_cov", "C_r", "C_y") if k not in d]
    if missing:
        raise InputError(f"{p}: no {', '.join(missing)} (an frf.npz of `quad identify` has them)")
    d["path"] = str(p)
    return d


def fit_model(frfs: list[str], airframe: str | None = None, rate_params: str | None = None,
              order: int = 4, fbw=None, experiment: str | None = None,
              structure: str = "full", command: str | None = None) -> dict:
    """Everything ``quad fit-model`` computes, nothing written. ``experiment``: the scenario
    file of the runs (C_exp and the airframe, :func:`quad_control.tools.identify.
    controller_params`); ``structure``: "full" or "diagonal" (:func:`quad_control.ident.fit.
    fit`); ``command``: the command line, stored as ``made_by``."""
    from quad_control.ident import fit as fm  # (when the command runs: CLI start-up time)
    from quad_control.ident.modelset import cplx  # (when the command runs: CLI start-up time)
    from quad_control.ident.truth import rate_controller_frf  # (CLI start-up time)
    from quad_control.tools.identify import controller_params  # (CLI start-up time)

    if not 1 <= order <= 8:
        raise InputError(f"--order: {order}, allowed 1..8")
    if structure not in fm.STRUCTURES:
        raise InputError(f"--structure: {structure!r}, allowed {', '.join(fm.STRUCTURES)}")
    fb = fm.F_BW_HZ if fbw is None else tuple(float(x) for x in fbw)
    if len(fb) != 3 or not all(np.isfinite(x) and x > 0 for x in fb):
        raise InputError(f"--fbw: {fb}, need three frequencies > 0 Hz")
    data = [_load(x) for x in frfs]
    d0 = data[0]
    f = np.asarray(d0["freq_hz"], float)
    for d in data[1:]:
        if d["freq_hz"].shape != f.shape or np.any(np.abs(d["freq_hz"] - f) > 1e-9):
            raise InputError(f"{d['path']}: grid {d['freq_hz'].tolist()} Hz differs from "
                             f"{d0['path']} ({f.tolist()} Hz)")
        if abs(float(d["fs_hz"]) - float(d0["fs_hz"])) > 1e-9 or \
                np.max(np.abs(d["C_y"] - d0["C_y"])) > 1e-9 * np.max(np.abs(d0["C_y"])):
            raise InputError(f"{d['path']}: identified with another controller or tick rate "
                             f"than {d0['path']}")
    params = controller_params(rate_params, experiment)
    where = rate_params or experiment or "config/rate_controller.yaml"
    if airframe is None:
        airframe = d0["info"].get("truth", {}).get("airframe") or str(params["airframe"])
    params["airframe"] = airframe
    fs = float(d0["fs_hz"])
    if abs(float(params["rate_hz"]) - fs) > 1e-6 * fs:
        raise InputError(f"{d0['path']}: identified at {fs:g} Hz, the rate controller of "
                         f"{where} runs at "
                         f"{params['rate_hz']} Hz")
    C_r, C_y = rate_controller_frf(params, f)
    if np.max(np.abs(C_y - d0["C_y"])) > 1e-6 * np.max(np.abs(C_y)) or \
            np.max(np.abs(C_r - d0["C_r"])) > 1e-6 * np.max(np.abs(C_r)):
        raise InputError(f"{d0['path']}: the FRF was identified with another controller than "
                         f"the rate controller of {where} (C_exp differs on the grid): pass "
                         "the --rate-params or --experiment of the run")
    dt = 1.0 / fs
    C = d0["C_y"]
    w = fm.tustin_w(f, dt)
    wts = fm.loop_weights(f, d0["P"], dt, fb)
    t0 = time.perf_counter()
    r = fm.fit(f, d0["T"], C, wts, dt, order=order, structure=structure)
    t_fit = time.perf_counter() - t0
    P_hat = r.model.frf(f)
    P_ss = r.model.state_space()
    cl = closed_loop_poles(P_ss, params)
    if np.max(np.abs(cl)) >= 1.0:
        raise InputError(f"the fitted model of order {order} is not stabilised by C_exp (closed-"
                         f"loop pole radius {np.max(np.abs(cl)):.4f}): the dual-Youla set needs "
                         "it; try another --order")
    Ps, Cs = fm.shape(wts, w, P_hat, C)
    Nl, Dl, Nc, Dc = fm.controller_factors(Cs)
    ND = fm.model_factors(Ps, Nl, Dl)
    L = np.concatenate([Nl, Dl], axis=2)
    Rr = np.concatenate([Dc, -Nc], axis=1)
    I3 = np.eye(3)
    checks = {
        "co_inner_left": float(np.max(np.abs(L @ np.conj(np.transpose(L, (0, 2, 1))) - I3))),
        "inner_right": float(np.max(np.abs(np.conj(np.transpose(Rr, (0, 2, 1))) @ Rr - I3))),
        "bezout": float(np.max(np.abs(Dl @ ND[:, 3:] + Nl @ ND[:, :3] - I3))),
        "T_from_factors": float(np.max(np.abs(ND @ L - fm.shaped_T(wts, w, fm.T_of(P_hat, C))))),
    }
    vals = data[1:] or data[:1]
    sets = []
    for d in vals:
        g, direct, _ = fm.gamma_per_bin(wts, w, d["T"], P_hat, C)
        sg = fm.gamma_sigma_per_bin(wts, w, d["T"], d["T_cov"], P_hat, C)
        sets.append({"source": d["path"], "gamma_tilde": g.tolist(),
                     "gamma_direct": direct.tolist(), "gamma": float(g.max()),
                     "gamma_sigma": sg.tolist(),
                     "gamma_tilde_3sigma": (g + NOISE_SIGMAS * sg).tolist(),
                     "gamma_3sigma": float(np.max(g + NOISE_SIGMAS * sg))})
    gt = np.max([s["gamma_tilde"] for s in sets], axis=0)
    gamma = float(gt.max())
    gi = np.max([s["gamma_tilde_3sigma"] for s in sets], axis=0)
    ob = fm.overbound(f, gt)
    num, den = ob.tf()
    obi = fm.overbound(f, gi)
    num_i, den_i = obi.tf()
    P_true = d0.get("P_true")
    out = {}
    if command:
        out["made_by"] = command
    out.update({
        "source_frf": d0["path"],
        "validation_frfs": [d["path"] for d in data[1:]],
        "grid_hz": f.tolist(),
        "criterion": "max_k sigma_max(W (T_o - T(P^, C_exp)) V), W = diag(W2, W1^-1), "
                     "V = diag(W2^-1, W1) (paper (17), (19))",
        "weights": wts.as_dict(),
        "method": {"structure": "P^ = B(w/w_s) / a(w/w_s), a scalar monic, Tustin variable w"
                                + ("; B diagonal: every off-diagonal term an exact zero, the "
                                   "realisation block-diagonal by axis (roll, pitch, yaw states)"
                                   if structure == "diagonal" else ""),
                   "order": order, "w_s_rad_s": r.model.w_s,
                   "sk_iterations": r.sk_iterations, "lawson_iterations": r.lawson_iterations,
                   "fit_time_s": round(t_fit, 3)},
        "model": {"A": P_ss.A.tolist(), "B": P_ss.B.tolist(), "C": P_ss.C.tolist(),
                  "D": P_ss.D.tolist(), "dt_s": dt, "states": P_ss.nstates,
                  "inputs": "torque demand roll, pitch, yaw [N m]",
                  "outputs": "gyro roll, pitch, yaw [rad/s]",
                  "denominator_a": r.model.a.tolist(), "numerator_B": r.model.B.tolist(),
                  "closed_loop_pole_radius": float(np.max(np.abs(cl))),
                  **({"axis_states": [order] * 3} if structure == "diagonal" else {})},
        "fit_error": {"per_bin": r.error.tolist(), "max": float(r.error.max()),
                      "P_rel_error_to_frf": (fm.smax(P_hat - d0["P"]) / fm.smax(d0["P"])).tolist()},
        "factors": {"note": "shaped domain, per grid bin: [N~ D~] co-inner (left, of Cs), "
                            "[D_c; -N_c] inner (right, of Cs, (21)), [N^; D^] = [Ps; I](D~ + "
                            "N~ Ps)^-1 (18)",
                    "checks_max_abs": checks,
                    "N_tilde": cplx(Nl), "D_tilde": cplx(Dl), "N_c": cplx(Nc), "D_c": cplx(Dc),
                    "N_hat": cplx(ND[:, :3]), "D_hat": cplx(ND[:, 3:])},
        "validation": {"independent": len(data) > 1, "sets": sets},
        "gamma_tilde": gt.tolist(),
        "gamma": gamma,
        "W_gamma": {"form": "gain prod_i (s / z_i + 1) / (s / p_i + 1), continuous [rad/s]",
                    "gain": ob.gain, "zeros_rad_s": ob.zeros.tolist(),
                    "poles_rad_s": ob.poles.tolist(), "num": num, "den": den,
                    "on_grid": ob.mag(f).tolist(),
                    "max_ratio_to_gamma_tilde": float(np.max(ob.mag(f) / gt))},
        "noise_inflation": {
            "note": f"gamma~ + {NOISE_SIGMAS:g} sigma per bin and set, sigma the standard "
                    "deviation of gamma~ from the validation FRF's covariance T_cov (the "
                    "period-to-period variance of the DFTs, first-order propagation, "
                    "quad_control.ident.fit.gamma_sigma_per_bin); gamma_3sigma = its max over "
                    "bins and sets, W_gamma_3sigma its overbound (39)-(40)",
            "sigmas": NOISE_SIGMAS,
            "gamma_tilde_3sigma": gi.tolist(),
            "gamma_3sigma": float(gi.max()),
            "W_gamma_3sigma": {"gain": obi.gain, "zeros_rad_s": obi.zeros.tolist(),
                               "poles_rad_s": obi.poles.tolist(), "num": num_i, "den": den_i,
                               "on_grid": obi.mag(f).tolist(),
                               "max_ratio_to_gamma_tilde_3sigma": float(np.max(obi.mag(f) / gi))},
        },
    })
    if structure == "diagonal":
        out = {"structure": "diagonal", **out}
    if P_true is not None:
        out["fit_error"]["P_rel_error_to_truth"] = (fm.smax(P_hat - P_true)
                                                    / fm.smax(P_true)).tolist()
        # the check no flight can make: is the simulated plant in the model set? gamma~ of
        # T(P_true, C_exp) (the small-signal truth of the fitted FRF) against P^
        gt_true = fm.gamma_per_bin(wts, w, fm.T_of(P_true, C), P_hat, C)[0]
        out["fit_error"]["truth_gamma_tilde"] = gt_true.tolist()
        out["fit_error"]["truth_in_model_set"] = bool(gt_true.max() <= gamma)
    return {"data": out, "airframe": airframe, "params": params}


def closed_loop_poles(P, params) -> np.ndarray:
    """Poles of P^ (discrete :class:`~quad_control.blocks.StateSpace`) under the rate
    controller of ``params`` (u = C_r r - C_y y)."""
    from quad_control.config import load_airframe  # (when the command runs: CLI start-up time)
    from quad_control.rate import make_rate_controller  # (when the command runs: CLI start-up time)

    kind = str(params["type"])
    sub = {k[len(kind) + 1:]: v for k, v in params.items() if k.startswith(kind + ".")}
    ctrl = make_rate_controller(kind, sub, 1.0 / float(params["rate_hz"]),
                                airframe=load_airframe(params["airframe"]),
                                needs_linear_model=True)
    m = ctrl.linear_model()
    A, B, C, D = P.A, P.B, P.C, P.D
    Ak, Bk, Ck, Dk = m.A, m.B, m.C, m.D
    Bky, Dky = Bk[:, 3:], Dk[:, 3:]              # input omega (feedback path, u = ... + Dky y)
    nk = Ak.shape[0]
    # y = C x + D u, u = Ck xk + Dky y  ->  (I - D Dky) ... solve the algebraic loop
    Minv = np.linalg.inv(np.eye(3) - Dky @ D)
    # u = Minv (Ck xk + Dky C x)
    Ux = Minv @ Dky @ C
    Uk = Minv @ Ck
    Y_x = C + D @ Ux
    Y_k = D @ Uk
    Acl = np.block([[A + B @ Ux, B @ Uk], [Bky @ Y_x, Ak + Bky @ Y_k]]) if nk else A + B @ Ux
    return np.linalg.eigvals(Acl)


def command_line(args: argparse.Namespace) -> str:
    """The ``quad fit-model`` command that makes the same file (recorded as ``made_by``)."""
    parts = ["quad fit-model", *args.frfs, "--out", str(args.out)]
    for key in ("airframe", "rate_params", "experiment"):
        if getattr(args, key):
            parts += [f"--{key.replace('_', '-')}", str(getattr(args, key))]
    parts += ["--order", str(args.order)]
    if args.fbw:
        parts += ["--fbw", str(args.fbw)]
    if args.structure != "full":
        parts += ["--structure", args.structure]
    return " ".join(parts)


def run(args: argparse.Namespace) -> int:
    from quad_control.ident.modelset import save_model_set  # (CLI start-up time)

    fbw = None
    if args.fbw:
        try:
            fbw = [float(x) for x in args.fbw.split(",") if x.strip()]
        except ValueError:
            raise InputError(f"--fbw: {args.fbw!r} is not three comma-separated Hz") from None
    if not str(args.out).endswith((".yaml", ".yml")):
        raise InputError(f"--out: {args.out!r}, need a .yaml file")
    r = fit_model(args.frfs, args.airframe, args.rate_params, args.order, fbw, args.experiment,
                  args.structure, command=command_line(args))
    d = r["data"]
    path = save_model_set(args.out, d, r["airframe"], r["params"])
    print(f"[quad fit-model] {r['airframe']}: order {d['method']['order']} "
          f"({d['model']['states']} states), fit in {d['method']['fit_time_s']:.2f} s")
    print("[quad fit-model]   f [Hz]   fit sigma_max(W(T_o - T^)V)   gamma~ (max over sets)")
    for f, e, g in zip(d["grid_hz"], d["fit_error"]["per_bin"], d["gamma_tilde"], strict=True):
        print(f"  {f:8.2f}   {e:10.4f}   {g:10.4f}")
    print(f"[quad fit-model] gamma = {d['gamma']:.4f} ({len(d['validation']['sets'])} "
          f"{'independent ' if d['validation']['independent'] else ''}set(s)); W_gamma over "
          f"gamma~ at most x{d['W_gamma']['max_ratio_to_gamma_tilde']:.2f}")
    ni = d["noise_inflation"]
    print(f"[quad fit-model] gamma + {ni['sigmas']:g} sigma (noise-inflated) = "
          f"{ni['gamma_3sigma']:.4f}; per bin: "
          + ", ".join(f"{g:.3f}" for g in ni["gamma_tilde_3sigma"]))
    print(f"[quad fit-model] wrote {path}")
    return 0
