"""``quad synth-aw``: solve the LMI (28) for the running configuration and write a design."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from quad_control.aw.augmented import build_augmented
from quad_control.aw.design_io import AW_DIR, save_design
from quad_control.aw.linearize import linearize
from quad_control.aw.synthesis import PAPER_VERTICES, SynthesisError, synthesize
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import load_scenario
from quad_control.loop.variants import available_variants
from quad_sim.validation import InputError

NAMES = {(1.0, 1.0, 1.0, 0.0): "position", (0.0, 0.0, 1.0, 1.0): "yaw",
         (1.0, 1.0, 1.0, 1.0): "equal"}


def _weights(text: str) -> np.ndarray:
    try:
        w = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise InputError(f"--weights: {text!r}, expected four numbers w1,w2,w3,w4") from None
    if w.shape != (4,) or (w < 0).any() or not (w > 0).any():
        raise InputError(f"--weights: {text!r}, need four values >= 0, not all zero")
    return w


def _vertices(path: str | None):
    if path is None:
        return PAPER_VERTICES
    p = Path(path)
    if not p.is_file():
        raise InputError(f"--vertices: no such file {p}")
    data = yaml.safe_load(p.read_text())
    if isinstance(data, dict):
        data = data.get("vertices")
    v = np.atleast_2d(np.asarray(data, float))
    if v.ndim != 2 or v.shape[1] != 4 or not np.all(np.isfinite(v)):
        raise InputError(f"--vertices {p}: need a list of [x1 m, x2 m, x3 m, psi rad] rows")
    return v


def _solver_opts(solver: str) -> dict | None:
    """CVXOPT: stop at 60 iterations (its KKT system turns singular around 40, where the last
    iterate is checked); needs ``pip install cvxopt``."""
    if solver != "CVXOPT":
        return None
    try:
        import cvxopt  # noqa: F401  (an optional solver: import only to say it is missing)
    except ImportError:
        raise InputError("--solver CVXOPT needs cvxopt: pip install cvxopt") from None
    return {"max_iters": 60}


def run(args) -> int:
    w = _weights(args.weights)
    verts = _vertices(args.vertices)
    sc = load_scenario(args.scenario)
    if args.variant not in available_variants(sc):
        raise InputError(f"--variant: {args.variant!r} unknown, allowed: "
                         f"{available_variants(sc)}")
    cfg = build_config(sc, args.variant)
    model = linearize(cfg)
    print(f"[synth-aw] linearising {cfg.airframe.name} ({args.variant}: rate controller "
          f"{cfg.rate_type}, {model.n_r} states; mixer {cfg.mixer.effectiveness}, "
          f"{model.n_a} actuators) at ts = {cfg.cascade.ts * 1e3:g} ms", flush=True)
    aug = build_augmented(model, eps=args.eps)
    try:
        res = synthesize(aug, w, verts, structure=args.structure, form=args.form,
                         inject=args.inject, vertex_split=args.vertex_split,
                         solver=args.solver, solver_opts=_solver_opts(args.solver),
                         progress=lambda m: print(f"[synth-aw] {m}", flush=True))
    except SynthesisError as exc:
        print(f"[synth-aw] INFEASIBLE / FAILED, nothing written: {exc}", file=sys.stderr)
        return 2
    out = args.out or AW_DIR / f"{NAMES.get(tuple(w.tolist()), 'custom')}.yaml"
    save_design(out, res, cfg, extra={"eps": args.eps, "inject": args.inject,
                                      "vertex_split": args.vertex_split,
                                      "made_with": {"scenario": str(args.scenario),
                                                    "variant": args.variant}})
    print(f"[synth-aw] wrote {out} (gamma {res.gamma:.6g}, status {res.status}, solver time "
          f"{res.solve_time:.1f} s, LMI {res.check['lmi_size']} x {res.check['lmi_size']}, Q "
          f"blocks {res.check['blocks']}, LMI max eigenvalue {res.check['lmi_max_eig']:.3g})")
    return 0


def add_subcommands(subparsers) -> None:
    p = subparsers.add_parser("synth-aw", help="LMI anti-windup synthesis (paper 000 (28))")
    p.add_argument("--weights", default="1,1,1,0", help="diag(W): w1,w2,w3,w4 (x1,x2,x3,yaw)")
    p.add_argument("--vertices", default=None,
                   help="YAML list of [x1, x2, x3, psi_rad] steps (default: paper's eight)")
    p.add_argument("--out", default=None, help="output YAML (default config/aw/<name>.yaml)")
    p.add_argument("--scenario", default="config/experiments/paper000_step.yaml",
                   help="scenario whose configuration (airframe, params) is designed for")
    p.add_argument("--variant", default="baseline",
                   help="variant of that configuration (its rate controller, mixer; e.g. c_rp "
                        "for paper 001's robust rate controller); its own aw_design is ignored")
    p.add_argument("--structure", default="block",
                   help="diagonal blocks of Q: block (one per subsystem, default), full, or "
                        "e.g. altitude/x2_roll+x1_pitch/yaw (see synthesis.q_blocks)")
    p.add_argument("--eps", type=float, default=0.002, help="step-filter epsilon (21)")
    p.add_argument("--inject", default="pos,att",
                   help="which controller states receive v_x: 'pos,att' (paper, Fig. 1), 'pos' "
                        "(velocity PID only), 'att' (rate PID only) or 'none'")
    p.add_argument("--vertex-split", default="exact", choices=("exact", "equal"),
                   help="vertex condition with block-diagonal Q: exact (default) or a fixed "
                        "equal share per block (conservative)")
    p.add_argument("--solver", default="CLARABEL", choices=("CLARABEL", "CVXOPT"),
                   help="Clarabel (default) splits the LMI into cliques and is fast for blocks of "
                        "up to ~30 states; CVXOPT (pip install cvxopt) is the one that finishes "
                        "when the loop couples axes into a large block (the tiltquad)")
    p.add_argument("--form", default="delta", choices=("delta", "discrete"),
                   help="LMI (24) as printed ('discrete') or after the exact delta-operator "
                        "congruence ('delta', default; the printed form fails numerically)")
    p.set_defaults(func=run)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="quad")
    sub = ap.add_subparsers(dest="cmd", required=True)
    add_subcommands(sub)
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
