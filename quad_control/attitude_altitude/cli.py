"""``quad paper003``: paper 003's experiments, Table 2, the Monte Carlo study and the TLC retune.

    quad paper003 experiment config/experiments/paper003_roll_step.yaml --out out/p003_roll
    quad paper003 table2 --out out/p003_table2          # the four steps, three controllers
    quad paper003 table2 --pipeline --out out/p003_t2   # the same through the ROS nodes, bags
    quad paper003 montecarlo --runs 100 --out out/p003_mc
    quad paper003 tlc-tune --airframe xpro               # Ku, Pu and TLC gains per axis

Every command runs in one process (the in-process loop of
:mod:`quad_control.loop.stages_attalt`; ``experiment`` and ``table2`` through the ROS nodes
with ``--pipeline``) and writes ``metrics.json`` and figures into ``--out``.
A bad file, name or number: exit code 2, a message naming the field and the bound, nothing
written.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

from quad_control.attitude_altitude.experiment import (
    AXIS_NAMES,
    PAPER_HOVER,
    PAPER_TABLE2,
    axis_signal,
    load_experiment,
    report,
    run_experiment,
    step_axes,
)
from quad_control.config import CONFIG_DIR
from quad_sim.validation import InputError

TABLE2_FILES = {"roll": "paper003_roll_step", "pitch": "paper003_pitch_step",
                "yaw": "paper003_yaw_step", "altitude": "paper003_altitude_step"}
LABELS = {"aibc": "AIBC", "aibc_fixed": "AIBC, no adaptation", "tlc_pid": "PID (Table 1)",
          "tlc_pid_retuned": "PID (TLC retune)", "integral_lqr": "integral LQR"}


def _out_dir(path: str) -> Path:
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"--out: {p} exists and is not a folder")
    return p


def fmt_time(v: float) -> str:
    """A settling time [s]: ``> T`` when not settled (non-finite), else two decimals."""
    return f"> {v}" if not math.isfinite(v) else f"{v:.2f}"


def plot_runs(runs: dict, axes: list[int], path: Path, title: str = "",
              only: dict[str, set[int]] | None = None) -> None:
    """Axes ``axes`` (0-2 roll / pitch / yaw [deg], 3 altitude [m]) of every run against time,
    the reference (of the first run drawn on that axis) dashed (paper 003 Figs. 5-11).
    ``only``: per run label the axes it is drawn on (default: all)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(len(axes), 1, figsize=(7, 2.6 * len(axes)), squeeze=False)
    for k, i in enumerate(axes):
        a = ax[k, 0]
        scale = 180 / math.pi if i < 3 else 1.0
        drawn = [(c, tr) for c, tr in runs.items() if only is None or i in only.get(c, ())]
        for c, tr in drawn:
            # (a label "aibc#2": the second bag folder named aibc, from another experiment)
            a.plot(tr.t, scale * axis_signal(tr, i), label=LABELS.get(c.split("#")[0], c),
                   lw=1.2)
        if drawn:
            tr = drawn[0][1]
            ref = tr.euler_ref[:, i] if i < 3 else tr.z_ref
            a.plot(tr.t, scale * ref, "k--", lw=0.8, label="reference")
            a.legend(fontsize=8)
        a.set_ylabel(f"{AXIS_NAMES[i]} [{'deg' if i < 3 else 'm'}]")
        a.grid(alpha=0.3)
    ax[-1, 0].set_xlabel("t [s]")
    if title:
        ax[0, 0].set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def figure(exp, runs: dict, path: Path) -> None:
    """The stepped axes (or roll / pitch / yaw in hover) of every controller of ``exp``."""
    axes = sorted({i for _, i, *_ in step_axes(exp)}) if exp.metrics == "step" else [0, 1, 2]
    plot_runs(runs, axes, path, f"{exp.name}: {exp.description}")


def _pipeline_runs(exp, out: Path) -> dict:
    """Every controller of ``exp`` through the four-node ROS graph, recorded to
    ``out/bags/<controller>``; the runs are read back from the bags."""
    from quad_control.attitude_altitude.experiment import trajectory_from_bag
    from quad_control.ros.pipeline import PipelineError
    from quad_control.ros.pipeline_attalt import run_attalt_pipeline

    runs = {}
    for c in exp.controllers:
        bag = out / "bags" / c
        if bag.exists():
            raise InputError(f"--out: {bag} exists; choose a new --out folder")
    for c in exp.controllers:
        bag = out / "bags" / c
        bag.parent.mkdir(parents=True, exist_ok=True)
        print(f"[quad paper003] {c}: ROS pipeline, recording {bag}", flush=True)
        try:
            # (the report reads the bag: nothing collected in this process)
            run_attalt_pipeline(exp, c, timeout_s=max(120.0, 20.0 * exp.duration), bag=bag,
                                log_dir=out / "logs" / c, collect=False)
        except PipelineError as exc:
            raise RunFailedError(f"{exp.name}, controller {c}: {exc}"
                            + (f"\nthe bag so far: {bag}" if bag.exists() else "")) from None
        runs[c] = trajectory_from_bag(bag, exp, c)
    return runs


class RunFailedError(RuntimeError):
    """A pipeline run failed (a node died, the chain stalled): exit code 1, not 2."""


def _run_failed(exc: RunFailedError) -> int:
    print(f"quad paper003: error: {exc}", file=sys.stderr)
    return 1


def cmd_experiment(args) -> int:
    exp = load_experiment(args.file)
    out = _out_dir(args.out)
    try:
        runs = _pipeline_runs(exp, out) if args.pipeline else run_experiment(exp)
    except RunFailedError as exc:
        return _run_failed(exc)
    res = report(exp, runs)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps({"experiment": exp.name, "results": res},
                                                 indent=2, default=float))
    figure(exp, runs, out / f"{exp.name}.{args.format}")
    print(f"{exp.name}: {exp.description}")
    for c, r in res.items():
        parts = []
        for name in AXIS_NAMES:
            if name in r and "settling_time_s" in r[name]:
                parts.append(f"{name} settling {fmt_time(r[name]['settling_time_s'])} s, "
                             f"overshoot {r[name]['overshoot_pct']:.1f} %")
            elif name in r:
                unit = "deg" if name != "altitude" else "m"
                meas = r[name].get("range_measured")
                parts.append(f"{name} +-{r[name]['range_true']:.2f} {unit}"
                             + (f" (measured +-{meas:.2f})" if meas is not None else ""))
        print(f"  {LABELS.get(c, c):22s} " + "; ".join(parts))
    if exp.metrics == "hover":
        print("  paper (roll/pitch): " + ", ".join(f"{LABELS[c]} +-{v} deg"
                                                  for c, v in PAPER_HOVER.items()))
    print(f"wrote {out / 'metrics.json'}")
    return 0


def table2(controllers=("aibc", "tlc_pid", "integral_lqr"),
           airframe: str | None = None, bags: Path | None = None) -> tuple[dict, dict]:
    """Settling time [s] per controller and axis from the four step experiments (on
    ``airframe`` and its gains file instead of the files' xpro), and the runs (for figures).
    ``bags``: fly them through the ROS nodes, recorded to ``bags/<axis>/bags/<controller>``,
    and read the runs back from the bags."""
    from dataclasses import replace

    table: dict = {c: {} for c in controllers}
    runs_by_axis = {}
    exps = {}
    for axis, name in TABLE2_FILES.items():
        exp = load_experiment(name)
        if airframe:
            exp = replace(exp, airframe=airframe, gains=airframe)
        exps[axis] = replace(exp, controllers=tuple(controllers))
        if bags is not None and (bags / axis / "bags").exists():
            raise InputError(f"--out: {bags / axis / 'bags'} exists; choose a new --out folder")
    for axis, exp in exps.items():
        runs = (run_experiment(exp) if bags is None
                else _pipeline_runs(exp, bags / axis))
        res = report(exp, runs)
        runs_by_axis[axis] = (exp, runs)
        for c in controllers:
            table[c][axis] = res[c][axis]["settling_time_s"]
    return table, runs_by_axis


def cmd_table2(args) -> int:
    out = _out_dir(args.out)
    ctrls = tuple(args.controller or ("aibc", "tlc_pid", "integral_lqr"))
    try:
        table, runs = table2(ctrls, args.airframe, out if args.pipeline else None)
    except RunFailedError as exc:
        return _run_failed(exc)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table2.json").write_text(json.dumps({"ours": table, "paper": PAPER_TABLE2},
                                                indent=2, default=float))
    for axis, (exp, r) in runs.items():
        figure(exp, r, out / f"step_{axis}.{args.format}")
    print(f"Table 2: 2 % settling time [s] on {args.airframe or 'xpro'}, ours (paper), "
          "roll / pitch / yaw / altitude")
    for c in ctrls:
        paper = PAPER_TABLE2.get(c.replace("_retuned", ""), (math.nan,) * 4)
        cells = [f"{fmt_time(table[c][a])} ({p})" for a, p in zip(TABLE2_FILES, paper, strict=True)]
        print(f"  {LABELS.get(c, c):18s} " + " | ".join(cells))
    print(f"wrote {out / 'table2.json'}")
    return 0


def cmd_montecarlo(args) -> int:
    from quad_control.attitude_altitude.montecarlo import CONTROLLERS, run_job, summarise
    from quad_control.tools.montecarlo import run_jobs

    if args.runs < 1 or args.runs > 10000:
        raise InputError(f"--runs: {args.runs}, allowed 1 .. 10000")
    out = _out_dir(args.out)
    done: dict[int, dict] = {}
    failed: list[dict] = []
    jobs = [(args.airframe, args.seed, i) for i in range(args.runs)]
    results = run_jobs(jobs, backend=args.backend, workers=args.jobs,
                       scheduler=args.scheduler, retries=args.retries, task=run_job)
    for k, r in enumerate(results, 1):
        if r.get("failed"):
            failed.append(r)
        else:
            done[r["index"]] = r
        if k % 10 == 0 or k == args.runs:
            print(f"  {k}/{args.runs} runs", flush=True)
    if not done:
        raise InputError(f"no run finished; failed: {[f['error'] for f in failed][:3]}")
    runs = [done[i] for i in sorted(done)]
    s = summarise(runs)
    out.mkdir(parents=True, exist_ok=True)
    (out / "montecarlo.json").write_text(json.dumps({"summary": s, "runs": runs,
                                                     "failed": failed}, indent=2,
                                                    default=float))
    print(f"Monte Carlo, {args.runs} runs on {args.airframe} (mass x U(0.75, 1.25), inertia x "
          "U(0.8, 1.2), constant torque): steady-state errors over t in [4, 5] s")
    print(f"  {'controller':22s} {'best alt':>8s} {'best att':>8s} {'alt med [m]':>11s} "
          f"{'alt p95':>8s} {'att med [deg]':>13s} {'att p95':>8s}")
    for c in CONTROLLERS:
        r = s[c]
        print(f"  {LABELS.get(c, c):22s} {100 * r['best_altitude_share']:7.0f}% "
              f"{100 * r['best_attitude_share']:7.0f}% {r['altitude_median_m']:11.4f} "
              f"{r['altitude_p95_m']:8.4f} {r['attitude_median_deg']:13.3f} "
              f"{r['attitude_p95_deg']:8.3f}")
    print(f"  IAE over [0, 5] s: {'controller':22s} {'best alt':>8s} {'best att':>8s} "
          f"{'alt med [m s]':>13s} {'att med [deg s]':>15s}")
    for c in CONTROLLERS:
        r = s[c]
        print(f"  {'':19s}{LABELS.get(c, c):22s} {100 * r['best_altitude_iae_share']:7.0f}% "
              f"{100 * r['best_attitude_iae_share']:7.0f}% {r['altitude_iae_median_m_s']:13.4f} "
              f"{r['attitude_iae_median_deg_s']:15.3f}")
    print(f"wrote {out / 'montecarlo.json'}")
    if failed:  # listed in montecarlo.json, never dropped
        print(f"{len(failed)} runs failed after {args.retries} retries: "
              f"{[f['index'] for f in failed]} ({failed[0]['error']})", file=sys.stderr)
        return 1
    return 0


def cmd_tlc(args) -> int:
    from quad_control.attitude_altitude.tlc_tune import AXES, print_table, retune

    axes = tuple(AXES.index(a) for a in args.axis) if args.axis else (0, 1, 2, 3)
    print_table(retune(args.airframe, axes))
    return 0


def _cmd_compare(args) -> int:
    from quad_control.attitude_altitude.compare import cmd_compare

    return cmd_compare(args)


def add_subcommands(sub) -> None:
    p = sub.add_parser("paper003", help="paper 003: attitude/altitude controllers (AIBC, PID, "
                       "integral LQR)", description=__doc__.split("\n")[0])
    s = p.add_subparsers(dest="paper003_command", required=True)
    e = s.add_parser("experiment", help="run one paper003_*.yaml experiment in process (or "
                     "through the ROS nodes with --pipeline); `quad experiment FILE` does the "
                     "same with --pipeline as its default")
    e.add_argument("file", help="experiment file (config/experiments/paper003_*.yaml; format "
                                "in config/README.md)")
    e.add_argument("--out", default="out/paper003",
                   help="output folder: metrics.json, the figure, bags/ (default out/paper003)")
    e.add_argument("--format", choices=("png", "pdf", "svg"), default="png",
                   help="figure format (default png)")
    e.add_argument("--pipeline", action="store_true",
                   help="fly it through the ROS nodes (lockstep), record bags in OUT/bags/, "
                        "report from the bags (else: in process, the same numbers)")
    e.set_defaults(func=cmd_experiment)
    t = s.add_parser("table2", help="Table 2: the four steps, settling times vs the paper")
    t.add_argument("--out", default="out/paper003_table2",
                   help="output folder: table2.json and one figure per step (default "
                        "out/paper003_table2)")
    t.add_argument("--controller", action="append", help="gains section (repeatable)")
    t.add_argument("--airframe", help="fly the steps on this airframe with its gains file "
                   "(config/attitude_altitude/<airframe>.yaml) instead of xpro")
    t.add_argument("--format", choices=("png", "pdf", "svg"), default="png",
                   help="figure format (default png)")
    t.add_argument("--pipeline", action="store_true",
                   help="fly the steps through the ROS nodes (lockstep), record bags in "
                        "OUT/<axis>/bags/<controller>/, report from the bags (`quad analyze "
                        "OUT/*/bags/*` gives the same table); else in process, the same numbers")
    t.set_defaults(func=cmd_table2)
    m = s.add_parser("montecarlo", help="perturbed mass / inertia / torque study")
    m.add_argument("--runs", type=int, default=100, help="perturbed plants (default 100)")
    m.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    m.add_argument("--airframe", default="xpro",
                   help="nominal airframe, with its gains file (default xpro)")
    m.add_argument("--out", default="out/paper003_mc",
                   help="output folder: montecarlo.json (default out/paper003_mc)")
    m.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: the number of CPUs)")
    m.add_argument("--backend", choices=("dask", "processes"), default="dask",
                   help="dask (LocalCluster or --scheduler) or processes (a local pool; "
                        "--jobs 1: in this process); the same runs either way (default dask)")
    m.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing dask scheduler, e.g. tcp://host:8786")
    m.add_argument("--retries", type=int, default=3,
                   help="times a failed run is flown again before it is listed as failed "
                        "(default 3)")
    m.set_defaults(func=cmd_montecarlo)
    c = s.add_parser("compare", help="every controller of the package on paper 000's step "
                     "(in process): cascade + rate PID / C_RP, position loop + AIBC / TLC PID "
                     "/ integral LQR")
    c.add_argument("--scenario", default=str(CONFIG_DIR / "experiments" / "paper000_step.yaml"),
                   help="position-setpoint scenario (default paper000_step.yaml, x500)")
    c.add_argument("--gains", default=None,
                   help="paper-003 gains file (default: the scenario airframe's)")
    c.add_argument("--out", default="out/paper003_compare",
                   help="output folder: compare.json and the figure (default "
                        "out/paper003_compare)")
    c.add_argument("--format", choices=("png", "pdf", "svg"), default="png",
                   help="figure format (default png)")
    c.set_defaults(func=_cmd_compare)
    u = s.add_parser("tlc-tune", help="ultimate gain / period by a gain sweep, TLC gains")
    u.add_argument("--airframe", default="xpro", help="airframe to tune for (default xpro)")
    u.add_argument("--axis", action="append", choices=AXIS_NAMES,
                   help="axis to tune (repeatable; default all four)")
    u.set_defaults(func=cmd_tlc)


__all__ = ["add_subcommands", "table2"]
