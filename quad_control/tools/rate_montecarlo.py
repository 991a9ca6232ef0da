"""``quad montecarlo-rate``: robustness of a rate controller against C_exp on perturbed plants.

Paper 001 shows its robust rate controller C_RP on one vehicle; this asks what the model set's
robustness buys on vehicles that differ from the identified one. Each run draws a perturbed
*true* plant, uniform and independent (defaults from paper 001's sources of model error):

| quantity | default range | where |
| --- | --- | --- |
| principal inertia, each axis | +-20 % | ``Airframe.inertia`` |
| gyro delay | +-50 % | ``sensor_emulator imu.latency`` (rounded to the 1 ms physics step) |
| structural-mode frequency (one factor for every tilt servo) | +-20 % | ``TiltServo.mode_hz`` |
| rotor time constants, each rotor | +-30 % | ``Rotor.tau_up``, ``tau_down`` |

and flies, in process, the hover test (``config/experiments/paper001_hover.yaml``, first
``--hover-s`` seconds, gusts and sensor noise) and the disturbance test
(``paper001_disturbance.yaml``) with C_exp (the scenario's first variant) and with the
controller under test (``--design``: a state-space design file, ``type: statespace``). The
controllers, the mixer and the cascade keep the nominal airframe (a real vehicle does not
announce its true inertia). Metrics per run, test and axis: the standard deviation of the
attitude error [deg] (Tables 2-3). A run is *unstable* when it stops on a range check
(a diverging state), when an attitude error exceeds ``--lost-deg`` (90 deg) or the position
leaves a 10 m box; the design is *better* on a metric when its std is more than 1 % lower.
The runs fly as tasks like those of ``quad montecarlo`` (:func:`quad_control.tools.montecarlo.
run_jobs`: dask by default, ``--scheduler``, ``--retries``; the same runs with
``--backend processes``); a run that still fails is listed, never dropped.
Output: ``montecarlo_rate.json`` (every run, its draw, the summary, and
the runs where the design is not better, with their draws) and ``montecarlo_rate.png``.
Each run is also appended to ``runs.jsonl`` as soon as it ends (first line: the settings), so a
long study can be read while it runs (``--report``: the summary and the figure of the runs
done so far, nothing flown) and continued after a stop (``--resume``: flies only the run
indices missing from ``runs.jsonl``; refused if the settings differ). The gusts of the hover
test are the scenario's own (its ``gusts.seed``), the same in every run; the sensor noise seed
is drawn per run and test, the same for both controllers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from quad_control.analysis.bag import attitude_metrics
from quad_control.analysis.figures import FORMATS, check_format
from quad_control.config import CONFIG_DIR, default_params
from quad_control.loop.scenario import load_scenario
from quad_control.tools.montecarlo import BACKENDS, run_jobs
from quad_sim.validation import InputError

TESTS = ("hover", "disturbance")
AXES = ("roll", "pitch", "yaw")
#: the design counts as better on a metric when its std is lower by more than this share
#: (equal controllers differ in the last digits: that is not an improvement)
BETTER_MARGIN = 0.01
DEFAULT_RANGES = {"inertia": 0.20, "gyro_delay": 0.50, "mode_hz": 0.20, "rotor_tau": 0.30}


def perturbed_plant(af, rng: np.random.Generator, ranges: dict) -> tuple:
    """(airframe, draw): ``af`` with perturbed inertia, structural-mode frequency and rotor
    time constants; ``draw`` holds the factors (and ``gyro_delay_factor``, applied by the
    caller to the sensor emulator)."""
    fj = 1.0 + rng.uniform(-ranges["inertia"], ranges["inertia"], 3)
    fd = 1.0 + rng.uniform(-ranges["gyro_delay"], ranges["gyro_delay"])
    fm = 1.0 + rng.uniform(-ranges["mode_hz"], ranges["mode_hz"])
    ft = 1.0 + rng.uniform(-ranges["rotor_tau"], ranges["rotor_tau"], len(af.rotors))
    rotors = []
    for r, f in zip(af.rotors, ft, strict=True):
        tilt = r.tilt
        if tilt is not None and tilt.mode_hz is not None:
            tilt = dataclasses.replace(tilt, mode_hz=tilt.mode_hz * fm)
        rotors.append(dataclasses.replace(r, tau_up=r.tau_up * f, tau_down=r.tau_down * f,
                                          tilt=tilt))
    S = np.diag(np.sqrt(fj))
    new = dataclasses.replace(af, inertia=S @ af.inertia @ S, rotors=tuple(rotors))
    return new, {"inertia_factor": fj.tolist(), "gyro_delay_factor": float(fd),
                 "mode_hz_factor": float(fm), "rotor_tau_factor": ft.tolist()}


def _latency(scenario) -> float:
    """The scenario's gyro delay [s] (its sensor_emulator override, else the default)."""
    over = (scenario.params.get("sensor_emulator") or {}).get("imu.latency")
    return float(over if over is not None else default_params("sensor_emulator")["imu.latency"])


def one_run(job: tuple) -> dict:
    """One perturbed plant, both tests, both controllers (picklable for process pools)."""
    from quad_control.loop.configuration import build_config
    from quad_control.tools.experiment import run_inprocess_recorded

    paths, design, index, seed, hover_s, ranges, lost_deg = job
    rng = np.random.default_rng([seed, index])
    scen = {t: load_scenario(p) for t, p in zip(TESTS, paths, strict=True)}
    scen["hover"] = dataclasses.replace(scen["hover"], duration=min(hover_s,
                                                                    scen["hover"].duration))
    nominal = build_config(scen["hover"], scen["hover"].variants[0]).airframe
    plant, draw = perturbed_plant(nominal, rng, ranges)
    out: dict = {"index": index, "draw": draw}
    for t, sc in scen.items():
        sc = dataclasses.replace(sc, seed=int(rng.integers(0, 2**31 - 1)))
        lat = round(_latency(sc) * draw["gyro_delay_factor"], 3)
        for name, over in (("c_exp", {}),
                           ("design", {"rate_controller": {"type": "statespace",
                                                           "statespace.design": design}})):
            overrides = {**over, "sensor_emulator": {"imu.latency": lat}}
            try:
                tr, _, att = run_inprocess_recorded(sc, sc.variants[0], overrides, plant)
                m = attitude_metrics(att)
                peak = float(np.degrees(np.max(np.abs(att)))) if att.size else 0.0
                far = float(np.max(np.abs(tr.position - tr.position[0])))
                res = {a: m[a]["std_deg"] for a in AXES}
                res["peak_deg"] = peak
                if peak > lost_deg or far > 10.0:
                    res["unstable"] = (f"attitude error {peak:.0f} deg" if peak > lost_deg
                                       else f"position {far:.1f} m from the start")
            except InputError as exc:
                res = {"unstable": f"stopped: {exc}"}
            except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
                # a diverging state can also end in an overflow or a NaN refused elsewhere
                res = {"unstable": f"stopped: {type(exc).__name__}: {exc}"}
            out.setdefault(t, {})[name] = res
    return out


def summarize(runs: list[dict]) -> dict:
    """Stability shares, per test and axis the share of runs where the design's std is lower,
    the share where it is lower on every axis of both tests, and the exceptions."""
    n = len(runs)
    unstable = {v: [r["index"] for r in runs if any("unstable" in r[t][v] for t in TESTS)]
                for v in ("c_exp", "design")}
    better: dict = {}
    ratios: dict = {}
    all_better = []
    for r in runs:
        ok = True
        for t in TESTS:
            c, d = r[t]["c_exp"], r[t]["design"]
            for a in AXES:
                key = f"{t}.{a}"
                if "unstable" in d:
                    b = False
                elif "unstable" in c:
                    b = True
                else:
                    b = d[a] < (1.0 - BETTER_MARGIN) * c[a]
                    ratios.setdefault(key, []).append(d[a] / max(c[a], 1e-12))
                better.setdefault(key, []).append(b)
                ok = ok and b
        all_better.append(ok)
    not_better = [{"index": r["index"], "draw": r["draw"],
                   "why": [f"{t}.{a}: design {r[t]['design'].get(a, float('nan')):.3f} deg vs "
                           f"C_exp {r[t]['c_exp'].get(a, float('nan')):.3f} deg"
                           if "unstable" not in r[t]["design"] else
                           f"{t}: design unstable ({r[t]['design']['unstable']})"
                           for t in TESTS for a in AXES
                           if "unstable" in r[t]["design"]
                           or ("unstable" not in r[t]["c_exp"]
                               and r[t]["design"][a] >= (1.0 - BETTER_MARGIN)
                               * r[t]["c_exp"][a])]}
                  for r, ok in zip(runs, all_better, strict=True) if not ok]
    for nb in not_better:  # an unstable test is named once, not once per axis
        nb["why"] = list(dict.fromkeys(nb["why"]))
    return {
        "runs": n,
        "stable_share": {v: 1.0 - len(u) / n for v, u in unstable.items()},
        "unstable_runs": unstable,
        "share_design_better": {k: float(np.mean(v)) for k, v in better.items()},
        "share_design_better_everywhere": float(np.mean(all_better)),
        "std_ratio_design_over_c_exp": {
            k: {"median": float(np.median(v)), "p5": float(np.percentile(v, 5)),
                "p95": float(np.percentile(v, 95)), "max": float(np.max(v))}
            for k, v in ratios.items()},
        "not_better": not_better,
    }


def plot(runs: list[dict], path: Path, title: str, fmt: str = "png") -> Path:
    """Box plots of std(design) / std(C_exp) per test and axis (below 1: the design is
    better), one point per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True, layout="constrained")
    for ax, t in zip(axes, TESTS, strict=True):
        data = [[r[t]["design"][a] / max(r[t]["c_exp"][a], 1e-12) for r in runs
                 if "unstable" not in r[t]["design"] and "unstable" not in r[t]["c_exp"]]
                for a in AXES]
        ax.boxplot(data, tick_labels=list(AXES))
        rng = np.random.default_rng(0)
        for i, d in enumerate(data):
            ax.plot(i + 1 + rng.uniform(-0.12, 0.12, len(d)), d, ".", ms=3, alpha=0.5)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_title(f"{t} test ({len(data[0])} runs)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("std(attitude error): design / C_exp")
    fig.suptitle(title, fontsize=9)
    out = path.with_suffix("." + fmt)
    fig.savefig(out, format=fmt, dpi=130)
    plt.close(fig)
    return out


def read_log(path: Path, settings: dict) -> dict[int, dict]:
    """{index: run} of a ``runs.jsonl`` written with the same ``settings`` ({} when the file
    does not exist). A file of other settings is refused (:class:`InputError`); a last line
    cut by a stop is skipped."""
    if not path.is_file():
        return {}
    lines = path.read_text().splitlines()
    try:
        head = json.loads(lines[0])["settings"] if lines else None
    except (ValueError, KeyError, TypeError):
        head = None
    if head != json.loads(json.dumps(settings)):
        raise InputError(f"{path}: written with other settings ({head}); use another --out")
    runs: dict[int, dict] = {}
    for line in lines[1:]:
        try:
            r = json.loads(line)
        except ValueError:
            continue  # a line cut by a stop
        if isinstance(r, dict) and isinstance(r.get("index"), int) and all(t in r for t in TESTS):
            runs[r["index"]] = r
    return runs


def add_subcommands(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "montecarlo-rate", help="a rate-controller design vs C_exp on perturbed plants",
        description=__doc__.split("\n\n")[1] if __doc__ else None)
    p.add_argument("--design", required=True, metavar="FILE",
                   help="state-space rate controller design (e.g. config/rate/"
                        "tiltquad_robust.yaml)")
    p.add_argument("--hover", default=str(CONFIG_DIR / "experiments" / "paper001_hover.yaml"),
                   metavar="SCENARIO", help="hover test scenario (default paper001_hover.yaml)")
    p.add_argument("--disturbance", metavar="SCENARIO",
                   default=str(CONFIG_DIR / "experiments" / "paper001_disturbance.yaml"),
                   help="disturbance test scenario (default paper001_disturbance.yaml)")
    p.add_argument("--runs", type=int, default=100, help="perturbed plants (default 100)")
    p.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    p.add_argument("--hover-s", type=float, default=10.0,
                   help="seconds of the hover test flown per run (default 10)")
    p.add_argument("--lost-deg", type=float, default=90.0,
                   help="attitude error [deg] beyond which a run counts as unstable (90)")
    for k, v in DEFAULT_RANGES.items():
        p.add_argument(f"--{k.replace('_', '-')}", type=float, default=v, dest=k,
                       help=f"relative half-range of the {k.replace('_', ' ')} "
                            f"(default {v:g})")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: the number of CPUs)")
    p.add_argument("--backend", choices=BACKENDS, default="dask",
                   help="dask (a LocalCluster of --jobs workers, or --scheduler) or processes "
                        "(a local pool; --jobs 1: in this process); the same runs either way "
                        "(default dask)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing dask scheduler, e.g. tcp://host:8786 (its workers need "
                        "this package)")
    p.add_argument("--retries", type=int, default=3,
                   help="times a run that raises or whose worker dies is flown again; a run "
                        "that still fails is listed under `failed` (exit code 1) (default 3)")
    p.add_argument("--out", default="out/montecarlo_rate", metavar="DIR",
                   help="output folder (default out/montecarlo_rate)")
    p.add_argument("--format", default="png", choices=FORMATS, dest="fmt",
                   help="figure format (default png)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true",
                   help="keep the runs already in OUT/runs.jsonl (same settings) and fly only "
                        "the missing ones")
    g.add_argument("--report", action="store_true",
                   help="fly nothing: summary and figure of the runs in OUT/runs.jsonl so far")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    if args.runs < 1 or args.jobs < 1:
        raise InputError("--runs and --jobs must be >= 1")
    if not 0.5 <= args.hover_s <= 3600:
        raise InputError(f"--hover-s {args.hover_s}: allowed [0.5, 3600] s")
    ranges = {k: float(getattr(args, k)) for k in DEFAULT_RANGES}
    for k, v in ranges.items():
        if not 0.0 <= v < 1.0:
            raise InputError(f"--{k.replace('_', '-')} {v}: allowed [0, 1)")
    fmt = check_format(args.fmt)
    design = Path(args.design)
    paths = (args.hover, args.disturbance)
    for p in paths:
        load_scenario(p)  # refuse a bad scenario before any run starts
    # the design must load for the scenario's airframe and rate (refusals name the file)
    from quad_control.loop.configuration import build_config
    from quad_control.rate import make_rate_controller

    sc = load_scenario(paths[0])
    cfg = build_config(sc, sc.variants[0], {"rate_controller": {
        "type": "statespace", "statespace.design": str(design)}})
    make_rate_controller(cfg.rate_type, cfg.rate_params, 1.0 / cfg.rate_hz,
                         airframe=cfg.airframe)
    out = Path(args.out)
    import hashlib

    settings = {"design": str(design),
                "design_sha256": hashlib.sha256(design.read_bytes()).hexdigest(),
                "scenarios": list(paths), "ranges": ranges,
                "hover_s": args.hover_s, "seed": args.seed, "lost_deg": args.lost_deg}
    log = out / "runs.jsonl"
    done: dict[int, dict] = {}
    if args.resume or args.report:
        done = read_log(log, settings)
        if args.report and not done:
            raise InputError(f"--report: no finished run in {log}")
    todo = [] if args.report else [i for i in range(args.runs) if i not in done]
    out.mkdir(parents=True, exist_ok=True)
    if not args.report:
        with log.open("w" if not done else "a") as fh:
            if not done:
                fh.write(json.dumps({"settings": settings}) + "\n")
    jobs = [(paths, str(design), i, args.seed, args.hover_s, ranges, args.lost_deg)
            for i in todo]
    t0 = time.perf_counter()
    failed: list[dict] = []
    if todo:
        print(f"[quad montecarlo-rate] {len(todo)} runs to fly ({len(done)} kept), "
              f"{args.jobs} workers", file=sys.stderr, flush=True)
        results = run_jobs(jobs, backend=args.backend, workers=args.jobs,
                           scheduler=args.scheduler, retries=args.retries, task=one_run)
        for k, r in enumerate(results, 1):
            if r.get("failed"):
                failed.append(r)
            else:
                done[r["index"]] = r
                with log.open("a") as fh:
                    fh.write(json.dumps(r) + "\n")
            el = time.perf_counter() - t0
            print(f"[quad montecarlo-rate] run {r['index']} "
                  f"{'FAILED' if r.get('failed') else 'done'}: {k}/{len(todo)}, "
                  f"{el:.0f} s, about {el / k * (len(todo) - k):.0f} s left",
                  file=sys.stderr, flush=True)
    runs = [done[i] for i in sorted(done)]
    if not runs:
        raise InputError(f"no run finished; failed: {[f['error'] for f in failed][:3]}")
    if args.report:
        print(f"[quad montecarlo-rate] report of {len(runs)} finished runs", file=sys.stderr)
    summary = summarize(runs)
    fig = plot(runs, out / "montecarlo_rate", f"{design.name} vs C_exp, {len(runs)} perturbed "
               f"plants (inertia +-{ranges['inertia']:.0%}, gyro delay "
               f"+-{ranges['gyro_delay']:.0%}, mode +-{ranges['mode_hz']:.0%}, rotor tau "
               f"+-{ranges['rotor_tau']:.0%})", fmt)
    (out / "montecarlo_rate.json").write_text(json.dumps(
        {**settings, "summary": summary, "runs": runs, "failed": failed},
        indent=1))
    s = summary
    print(f"stable: C_exp {s['stable_share']['c_exp']:.0%}, design "
          f"{s['stable_share']['design']:.0%}")
    for k, v in s["share_design_better"].items():
        r = s["std_ratio_design_over_c_exp"].get(k, {})
        print(f"  {k:18s} design better in {v:6.1%} of runs; std ratio median "
              f"{r.get('median', float('nan')):.3f}, p95 {r.get('p95', float('nan')):.3f}")
    print(f"design better on every axis of both tests: {s['share_design_better_everywhere']:.0%}"
          f"; not better: {[nb['index'] for nb in s['not_better']]}")
    print(f"[quad montecarlo-rate] {out / 'montecarlo_rate.json'}, {fig}")
    if failed:  # listed, never dropped: fly them again with --resume
        print(f"[quad montecarlo-rate] {len(failed)} runs failed after {args.retries} retries: "
              f"{[f['index'] for f in failed]} ({failed[0]['error']}); --resume flies them "
              "again", file=sys.stderr)
        return 1
    return 0
