"""``quad synth-rate``: paper 001's robust rate controller and Table 1
(:mod:`quad_control.robust`).

    quad synth-rate --airframe tiltquad|x500 --method loopshape|skewmu|best
                    [--model FILE] --out FILE.yaml [--order N] [--iterations N]
                    [--gamma-factor X]

    quad synth-rate --airframe A [--design FILE] --plot-gains FIG.png
    quad synth-rate [--design FILE] --loop SCENARIO [--plot-loop FIG.png]

The first form designs C_RP on the model set ``--model`` (default
``config/rate/<airframe>_model.yaml``, made by ``quad fit-model``; refused if it was made for
another airframe, C_exp or sample time): ``loopshape`` = Glover-McFarlane on the shaped plant,
``skewmu`` = D-K iteration on the robust-control-relevant set with the uncertainty fixed at the
identified gamma (progress per iteration on stderr), ``best`` = both, keeping the one with the
lower J_WC(P_dyn). On a model set fitted with ``quad fit-model --structure diagonal`` the design
follows its structure: the method runs per axis on the single-axis problems and the controller
is assembled block-diagonal by axis, with exact zeros between axes (states roll, pitch, yaw;
``structure: per-axis`` and ``axis_states`` in the file;
:func:`quad_control.robust.design.synthesize_per_axis`). The controller is reduced (balanced
truncation; ``--order`` fixes the shaped controller's states, per axis for a per-axis design,
0 = no reduction), discretised at the rate-loop sample time and
written as a ``statespace`` rate-controller design (``rate_controller`` node: ``type:
statespace``, ``statespace.design: FILE``) with its fingerprint (airframe, model file, dt) and
its Table 1 figures (Table 1 of the stored designs ``config/rate/<airframe>_robust.yaml``
beside the paper's figures: ``quad reproduce paper001 --only table1``). ``--plot-gains`` draws
paper 001's Fig. 13 (|C_ij| of C_exp and of the design ``--design``, default the stored one;
:func:`quad_control.robust.figures.plot_gains`). ``--loop SCENARIO`` prints, for the
scenario's airframe, attitude gains, gyro noise and gusts, what the true linearised attitude
loop predicts for C_exp and the design: the attitude-error std from the gust torque and from the
gyro noise per axis, where the gust error energy lies and the torque-to-attitude-error gains
(:func:`quad_control.robust.figures.shortfall`); ``--plot-loop`` draws those gains.

Refused (exit code 2, a message, nothing written): an unknown airframe, a missing or
mismatched model set, ``--out`` not ``.yaml``, ``--order`` outside 0..60, ``--iterations``
outside 1..10, ``--gamma-factor`` outside (1, 3], a design that does not stabilise the true
linearised loop.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from quad_sim.validation import InputError


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("synth-rate", help="robust rate controller (paper 001: Glover-McFarlane "
                                          "or skewed-mu D-K) and Table 1")
    p.add_argument("--airframe", default=None, help="tiltquad or x500")
    p.add_argument("--method", default="best", choices=("loopshape", "skewmu", "best"),
                   help="loopshape (Glover-McFarlane), skewmu (D-K on the model set) or best "
                        "(both, the lower J_WC kept; default)")
    p.add_argument("--model", default=None,
                   help="model set (default config/rate/<airframe>_model.yaml)")
    p.add_argument("--out", default=None, help="design file to write (.yaml)")
    p.add_argument("--order", type=int, default=None,
                   help="states of the shaped controller after reduction (default: automatic, "
                        "0 = no reduction)")
    p.add_argument("--iterations", type=int, default=3, help="D-K iterations (skewmu)")
    p.add_argument("--gamma-factor", type=float, default=1.1,
                   help="Glover-McFarlane central controller at this factor of gamma_opt")
    p.add_argument("--design", default=None,
                   help="with --plot-gains / --loop: the design file (default "
                        "config/rate/<airframe>_robust.yaml)")
    p.add_argument("--plot-gains", default=None, metavar="FIG",
                   help="draw paper 001's Fig. 13 (|C_ij| of C_exp and the design) to FIG "
                        "(.png, .pdf or .svg)")
    p.add_argument("--loop", default=None, metavar="SCENARIO",
                   help="print the attitude loop's predicted errors for this scenario's gusts "
                        "and gyro noise, C_exp vs the design")
    p.add_argument("--plot-loop", default=None, metavar="FIG",
                   help="with --loop: draw torque -> attitude error per axis to FIG")
    p.set_defaults(func=run)


def _err(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _fig_format(path: str, key: str) -> str:
    fmt = Path(path).suffix.lstrip(".")
    if fmt not in ("png", "pdf", "svg"):
        raise InputError(f"{key}: {path!r} must end in .png, .pdf or .svg")
    return fmt


def _check(args) -> None:
    if args.plot_loop and not args.loop:
        raise InputError("--plot-loop: needs --loop SCENARIO")
    if args.plot_gains or args.loop:
        for key, v in (("--plot-gains", args.plot_gains), ("--plot-loop", args.plot_loop)):
            if v:
                _fig_format(v, key)
        if args.plot_gains and args.airframe is None and not args.loop:
            raise InputError("--airframe: required with --plot-gains (tiltquad or x500)")
        return
    if args.airframe is None:
        raise InputError("--airframe: required (tiltquad or x500); Table 1 of the stored "
                         "designs: quad reproduce paper001 --only table1")
    if not args.out:
        raise InputError("--out: required (a .yaml design file, e.g. "
                         f"config/rate/{args.airframe}_robust.yaml)")
    if Path(args.out).suffix != ".yaml":
        raise InputError(f"--out: {args.out!r} must end in .yaml")
    if args.order is not None and not 0 <= args.order <= 60:
        raise InputError(f"--order: {args.order}, allowed 0..60")
    if not 1 <= args.iterations <= 10:
        raise InputError(f"--iterations: {args.iterations}, allowed 1..10")
    if not 1.0 < args.gamma_factor <= 3.0:
        raise InputError(f"--gamma-factor: {args.gamma_factor}, allowed (1, 3]")


def run_plots(args) -> int:
    """``--plot-gains`` and ``--loop`` (module docstring)."""
    import yaml

    from quad_control.robust import design as dsg  # (when the command runs: CLI start-up time)
    from quad_control.robust import figures  # (when the command runs: CLI start-up time)
    from quad_control.robust.problem import RATE_DIR, load_problem  # (CLI start-up time)

    airframe, raw, params = args.airframe, None, None
    if args.loop:
        from quad_control.loop.configuration import node_parameters  # (CLI start-up time)
        from quad_control.loop.scenario import load_scenario  # (CLI start-up time)

        sc = load_scenario(args.loop)
        if airframe is not None and airframe != sc.airframe:
            raise InputError(f"--loop: {args.loop} flies {sc.airframe!r}, not --airframe "
                             f"{airframe!r}")
        airframe = sc.airframe
        raw = yaml.safe_load(Path(args.loop).read_text()) or {}
        params = node_parameters(sc, sc.variants[0])
    prob = load_problem(airframe, args.model)
    path = Path(args.design) if args.design else RATE_DIR / f"{airframe}_robust.yaml"
    if not path.is_file():
        raise InputError(f"--design: no such design file {path}")
    C, _ = dsg.load(path, prob)
    if args.plot_gains:
        out = figures.plot_gains(prob, C, args.plot_gains, _fig_format(args.plot_gains,
                                                                       "--plot-gains"))
        print(f"wrote {out}")
    if args.loop:
        kp = params["cascade_controller"]["kp_att"]
        noise = float(params["sensor_emulator"]["imu.gyro_noise_std"])
        res = figures.shortfall(prob, C, kp, raw.get("gusts"), noise)
        print(f"{airframe}: {path.name} vs C_exp on the true linearised attitude loop "
              f"(kp_att {list(kp)}, gyro noise {noise} rad/s, gusts "
              f"{'of ' + args.loop if raw.get('gusts') else 'none'})")
        print(figures.shortfall_text(res))
        if args.plot_loop:
            out = figures.plot_loop(prob, res, args.plot_loop,
                                    _fig_format(args.plot_loop, "--plot-loop"))
            print(f"wrote {out}")
    return 0


def run(args) -> int:
    _check(args)
    if args.plot_gains or args.loop:
        return run_plots(args)
    from quad_control.robust import design as dsg  # (when the command runs: CLI start-up time)
    from quad_control.robust import table  # (when the command runs: CLI start-up time)
    from quad_control.robust.problem import load_problem  # (CLI start-up time)

    prob = load_problem(args.airframe, args.model)
    _err(f"{args.airframe}: model set {prob.model_path} (gamma {prob.gamma:.4f}), dt "
         f"{prob.dt} s, C_exp {prob.rate_params['type']}")
    methods = ("loopshape", "skewmu") if args.method == "best" else (args.method,)
    per_axis = prob.structure == "diagonal"
    if per_axis:
        _err("model set structure diagonal: designed per axis, assembled block-diagonal")
    synth = dsg.synthesize_per_axis if per_axis else dsg.synthesize
    results = []
    for m in methods:
        _err(f"[{m}]")
        t0 = time.perf_counter()
        syn = synth(prob, m, order=args.order, iterations=args.iterations,
                    gamma_factor=args.gamma_factor, log=_err)
        t_syn = time.perf_counter() - t0
        fig = dsg.evaluate(prob, syn.C)
        _err(f"[{m}] synthesis {t_syn:.1f} s: J(P^, C) {fig['J_model']:.4f}, J_WC(P_dyn) "
             f"{fig['J_WC_dyn']:.4f}, J_WC(P_sta) {fig['J_WC_sta']:.4f}, J(P_o, C) "
             f"{fig['J_true']:.4f}, {syn.order} states")
        results.append((syn, fig))
    ok = [r for r in results if r[1]["stable_true"] and r[1]["stable_model"]]
    if not ok:
        raise InputError("no design stabilises both the model and the true linearised loop; "
                         "nothing written")
    syn, fig = min(ok, key=lambda r: r[1]["J_WC_dyn"])
    if len(results) > 1:
        _err(f"kept {syn.method} (lower J_WC(P_dyn))")
    cexp = dsg.evaluate(prob, prob.C_exp)
    path = dsg.save(args.out, prob, syn, fig, cexp)
    rows = [{"airframe": args.airframe, "controller": "C_exp",
             "minimised": table.cexp_label(prob), **cexp},
            {"airframe": args.airframe, "controller": "C_RP",
             "minimised": syn.method + (" per axis" if per_axis else ""),
             "gamma_opt": syn.gamma_opt, **fig}]
    print(table.markdown(rows))
    for g in table.summary(rows):
        print(g)
    print(f"wrote {path} ({syn.method}, {syn.order} states, dt {prob.dt} s)")
    return 0
