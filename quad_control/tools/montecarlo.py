"""``quad montecarlo``: robustness of an AW variant against the baseline.

Each run draws a perturbed *plant* (mass +-15 %, each principal inertia +-20 %, each rotor's
T_max +-10 %, uniform) and a sensor-noise seed, and runs the scenario in process twice: with the
baseline and with the AW variant. Only the simulated vehicle is perturbed
(``LoopConfig.plant_airframe``): the controllers, the mixer and the AW design keep the nominal
airframe they were tuned and synthesised for, so the design's fingerprint check passes (a real
vehicle does not announce its true mass either). Output: the share of runs in which the AW
variant lowers the x1 peak, the distribution of the gain (baseline peak / AW peak), a JSON file
with every run and a histogram figure (png, pdf or svg: ``--format``).

Execution (``--backend``):

* ``dask`` (the default): the runs are tasks of a dask.distributed cluster, a ``LocalCluster``
  of ``--jobs`` worker processes (one thread each) on this machine, or the existing cluster
  whose scheduler is ``--scheduler ADDRESS`` (its workers need this package installed). A run
  that raises is retried up to ``--retries`` times (dask's ``retries=``); a run whose worker
  dies or is lost is rescheduled on another worker, up to ``--retries`` times as well (the
  scheduler's ``distributed.scheduler.allowed-failures``; set it in that scheduler's dask
  configuration for an external cluster);
* ``processes``: a local ``multiprocessing`` pool of ``--jobs`` processes (``--jobs 1``: in
  this process, one run after the other); a run that raises is retried ``--retries`` times in
  its process (a killed pool process is not recovered: use dask for that).

Every run is a pure function of (scenario, variants, seed, index, per_rotor): both backends and
any worker count give the same numbers for the same seed. A run that still fails after its
retries is never dropped silently: it is listed under ``failed`` in ``montecarlo.json`` and on
the terminal, and the command exits with code 1 (the summary covers the runs that finished).

Results are written as they arrive, one JSON line per run, to ``<out>/runs.jsonl`` (first line:
the study's header). ``--resume`` continues a study from that file: runs already there are not
flown again (failed ones are), so a long study (``--runs 1000``) can be stopped and started
again, or extended with a larger ``--runs``; the header must match (scenario file content,
variants, seed, ``--per-rotor``), else the command refuses with exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import time
import uuid
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from quad_control.analysis.figures import FORMATS, check_format, scenario_title
from quad_control.analysis.metrics import trajectory_metrics
from quad_control.config import CONFIG_DIR
from quad_control.loop.closed_loop import ClosedLoop
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import load_scenario
from quad_control.loop.variants import check_variant
from quad_sim.validation import InputError

METRICS = ("x1_peak_abs_m", "x2_overshoot_pct", "yaw_overshoot_pct", "saturation_fraction")


def perturbed_airframe(af, rng: np.random.Generator, mass=0.15, inertia=0.20, thrust=0.10,
                       per_rotor: bool = False):
    """A copy of ``af`` with uniformly perturbed mass, inertia (each principal axis) and T_max
    (one factor for all rotors, or one per rotor with ``per_rotor``)."""
    fm = 1.0 + rng.uniform(-mass, mass)
    fj = 1.0 + rng.uniform(-inertia, inertia, 3)
    ft = 1.0 + rng.uniform(-thrust, thrust, len(af.rotors) if per_rotor else 1)
    ft = np.broadcast_to(ft, (len(af.rotors),)).copy()
    S = np.diag(np.sqrt(fj))
    rotors = tuple(dataclasses.replace(r, thrust_max=r.thrust_max * f)
                   for r, f in zip(af.rotors, ft, strict=True))
    new = dataclasses.replace(af, mass=af.mass * fm, inertia=S @ af.inertia @ S, rotors=rotors)
    return new, {"mass_factor": float(fm), "inertia_factor": fj.tolist(),
                 "thrust_max_factor": ft.tolist()}


def one_run(job: tuple) -> dict:
    scenario_path, variants, index, seed, per_rotor = job

    rng = np.random.default_rng([seed, index])
    sc = load_scenario(scenario_path)
    sc = dataclasses.replace(sc, seed=int(rng.integers(0, 2**31 - 1)))
    out: dict = {"index": index, "noise_seed": sc.seed}
    plant = None
    for v in variants:
        cfg = build_config(sc, v)
        if plant is None:
            plant, out["perturbation"] = perturbed_airframe(cfg.airframe, rng,
                                                            per_rotor=per_rotor)
        cfg.plant_airframe = plant
        try:
            m = trajectory_metrics(ClosedLoop(cfg).run(sc))
            out[v] = {k: m[k] for k in METRICS}
        except InputError as exc:  # a diverging run trips a range check (e.g. mixer demand)
            out[v] = {"diverged": True, "error": str(exc)}
    return out


BACKENDS = ("dask", "processes")
#: the results file of a study, one JSON line per run after the header line
RUNS_FILE = "runs.jsonl"


def _retrying(task: Callable[[tuple], dict], job: tuple, retries: int) -> dict:
    """``task(job)``, called again (up to ``retries`` times) when it raises; after the last
    attempt a failure record ``{"index", "failed": True, "error", "attempts"}``."""
    for _ in range(retries + 1):
        try:
            return task(job)
        except Exception as exc:  # recorded, never dropped
            err = f"{type(exc).__name__}: {exc}"
    return {"index": job[2], "failed": True, "error": err, "attempts": retries + 1}


def _processes(jobs: list[tuple], workers: int, retries: int,
               task: Callable[[tuple], dict]) -> Iterable[dict]:
    """Results of the local backend, in completion order."""
    if workers <= 1:
        for j in jobs:
            yield _retrying(task, j, retries)
        return
    import functools
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(workers) as pool:
        yield from pool.imap_unordered(functools.partial(_retrying, task, retries=retries), jobs)


def _dask_client(workers: int, scheduler: str | None, retries: int):
    """(client, cluster or None): a ``LocalCluster`` of ``workers`` processes (one thread
    each) whose scheduler allows ``retries`` worker deaths per task, or a client of the
    cluster at ``scheduler``. InputError when it cannot connect (nothing has been written)."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    cluster = None
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
            if scheduler is None:
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR)
                return Client(cluster), cluster
            return Client(scheduler, timeout="10s"), None
    except (OSError, TimeoutError, ValueError) as exc:
        if cluster is not None:
            cluster.close()
        where = f"the scheduler at {scheduler!r}" if scheduler else "a LocalCluster"
        raise InputError(f"--scheduler: cannot connect to {where}: {exc}") from None


def _dask(jobs: list[tuple], client, cluster, retries: int,
          task: Callable[[tuple], dict]) -> Iterable[dict]:
    """Results of the dask backend, in completion order. ``retries``: dask's task retries
    (the task raised); worker deaths are counted by the scheduler (its allowed failures)."""
    from distributed import as_completed

    try:
        token = uuid.uuid4().hex[:8]  # unique keys on a shared cluster
        futures = client.map(task, jobs, retries=retries, pure=False,
                             key=[f"montecarlo-{token}-{j[2]}" for j in jobs])
        index = {f.key: j[2] for f, j in zip(futures, jobs, strict=True)}
        for fut in as_completed(futures):
            if fut.status == "finished":
                yield fut.result()
            else:  # raised retries + 1 times, or its workers died more than allowed
                exc = fut.exception()
                yield {"index": index[fut.key], "failed": True,
                       "error": f"{type(exc).__name__}: {exc}", "attempts": retries + 1}
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_jobs(jobs: list[tuple], *, backend: str = "dask", workers: int = 1,
             scheduler: str | None = None, retries: int = 3,
             task: Callable[[tuple], dict] = one_run) -> Iterable[dict]:
    """Every job's result (``task(job)``, default :func:`one_run`), in completion order; a job
    that fails after its retries gives a record with ``"failed": True`` (never dropped).
    ``task`` must be importable by the workers (a module-level function)."""
    if backend not in BACKENDS:
        raise InputError(f"--backend: {backend!r}, allowed: {list(BACKENDS)}")
    if retries < 0:
        raise InputError(f"--retries: {retries}, need >= 0")
    if workers < 1:
        raise InputError(f"--jobs: {workers}, need >= 1")
    if not jobs:
        return iter(())
    if backend == "processes":
        if scheduler is not None:
            raise InputError("--scheduler: only with --backend dask")
        return _processes(jobs, workers, retries, task)
    client, cluster = _dask_client(workers, scheduler, retries)  # connect before any output
    return _dask(jobs, client, cluster, retries, task)


def study_header(scenario_path: str, variants: tuple[str, str], seed: int,
                 per_rotor: bool) -> dict:
    """What identifies a study (the first line of ``runs.jsonl``): a run's numbers depend on
    these and on its index only."""
    text = Path(scenario_path).read_bytes()
    return {"scenario": str(scenario_path), "scenario_sha256": hashlib.sha256(text).hexdigest(),
            "variants": list(variants), "seed": int(seed), "per_rotor": bool(per_rotor)}


def load_runs(path: Path, header: dict) -> dict[int, dict]:
    """The finished runs of a results file (index -> run; failed ones left out, so that they
    are flown again); InputError when its header is not ``header``. A torn last line (the
    process was killed while writing) is ignored."""
    lines = path.read_text().splitlines()
    try:
        head = json.loads(lines[0])["header"] if lines else None
    except (ValueError, KeyError, TypeError):
        head = None
    if head != header:
        raise InputError(f"--resume: {path} belongs to another study (header {head}), this one "
                         f"is {header}; use another --out or drop --resume")
    done: dict[int, dict] = {}
    for line in lines[1:]:
        try:
            r = json.loads(line)
        except ValueError:
            continue
        if isinstance(r, dict) and isinstance(r.get("index"), int) and not r.get("failed"):
            done[r["index"]] = r
    return done


def _peak(r: dict) -> float:
    """x1 peak of one variant's run; +inf for a diverged run."""
    return float("inf") if r.get("diverged") else float(r["x1_peak_abs_m"])


def _num(x) -> float | None:
    """JSON-safe number (None for inf / nan: a diverged run)."""
    x = float(x)
    return x if np.isfinite(x) else None


def summarize(runs: list[dict], base: str, aw: str) -> dict:
    pb = np.array([_peak(r[base]) for r in runs])
    pa = np.array([_peak(r[aw]) for r in runs])
    ok = np.isfinite(pa) & np.isfinite(pb)
    gain = np.where(np.isfinite(pa), pb / np.maximum(pa, 1e-9), 0.0)  # diverged AW: gain 0
    q = np.percentile(gain, [5, 25, 50, 75, 95])
    return {
        "runs": len(runs),
        "diverged": {base: int(np.sum(~np.isfinite(pb))), aw: int(np.sum(~np.isfinite(pa)))},
        "share_aw_lower_x1_peak": float(np.mean(pa < pb)),
        "gain_baseline_over_aw": {"min": float(gain.min()), "p5": q[0], "p25": q[1],
                                  "median": q[2], "p75": q[3], "p95": q[4],
                                  "max": float(gain.max()), "mean": float(gain.mean()),
                                  "note": "gain = baseline x1 peak / AW x1 peak; 0 when the "
                                          "AW run diverged"},
        "x1_peak_m": {base: {"median": _num(np.median(pb)), "max": _num(pb[ok].max())},
                      aw: {"median": _num(np.median(pa)), "max": _num(pa[ok].max())}},
        "x1_peak_percentiles_0_10_25_50_75_90_100": {
            base: [_num(x) for x in np.percentile(pb, [0, 10, 25, 50, 75, 90, 100])],
            aw: [_num(x) for x in np.percentile(pa, [0, 10, 25, 50, 75, 90, 100])]},
        "share_x1_peak_above_2m": {base: float(np.mean(pb > 2.0)), aw: float(np.mean(pa > 2.0))},
    }


def _log_bins(x: np.ndarray) -> np.ndarray:
    """Bin edges evenly spaced in log10 over the positive values of ``x``: the number of bins
    of numpy's ``auto`` rule, kept within 5-30; at least 0.1 decade wide."""
    x = x[np.isfinite(x) & (x > 0)]
    if x.size == 0:
        return np.logspace(-1.0, 0.0, 6)
    lx = np.log10(x)
    lo, hi = float(lx.min()), float(lx.max())
    n = int(np.clip(len(np.histogram_bin_edges(lx, bins="auto")) - 1, 5, 30))
    pad = max(0.1 - (hi - lo), 0.0) / 2 + 0.01 * max(hi - lo, 0.1)  # the extremes inside
    lo, hi = lo - pad, hi + pad
    return np.logspace(lo, hi, n + 1)


def _log_ticks(axis, lo: float, hi: float) -> None:
    """Three to seven major ticks at m x 10^k, the coarsest set of mantissas m that gives at
    least three (1; 1-3; 1-2-5; 1-2-3-5; 1-1.5-2-3-4-5-6-8), every other decade if even
    decades alone are too many; labelled as plain numbers, minor ticks unlabelled (no
    overlapping labels)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, NullFormatter

    ks = range(int(np.floor(np.log10(lo))), int(np.ceil(np.log10(hi))) + 1)
    sets = [[m * 10.0 ** k for k in ks for m in subs if lo <= m * 10.0 ** k <= hi]
            for subs in ((1,), (1, 3), (1, 2, 5), (1, 2, 3, 5), (1, 1.5, 2, 3, 4, 5, 6, 8))]
    fits = [t for t in sets if len(t) <= 7]
    ticks = next((t for t in fits if len(t) >= 3), fits[-1] if fits else sets[0])
    while len(ticks) > 7:
        ticks = ticks[::2]
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    axis.set_minor_locator(LogLocator(subs="auto"))
    axis.set_minor_formatter(NullFormatter())


def histogram(runs: list[dict], base: str, aw: str, path: Path, *, title: str = "",
              subtitle: str = "", fmt: str = "png") -> Path:
    """The Monte Carlo figure: left, the x1 peak gain (``base`` peak / ``aw`` peak) per run;
    right, the x1 peaks of both variants; both on log axes with log-spaced bins, counts of
    runs on the y axes. Runs in which either variant diverged are left out (counted in the
    footnote). Writes ``<stem of path>.<fmt>`` (png, pdf or svg) and returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    from quad_control.analysis.figures import _save, check_format

    check_format(fmt)
    pb = np.array([_peak(r[base]) for r in runs])
    pa = np.array([_peak(r[aw]) for r in runs])
    ok = np.isfinite(pa) & np.isfinite(pb)
    pb, pa = pb[ok], pa[ok]
    gain = pb / np.maximum(pa, 1e-9)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.4), layout="constrained")
    edges = _log_bins(gain)
    ax[0].hist(gain, bins=edges, color="tab:green", edgecolor="white", lw=0.5)
    ax[0].axvline(1.0, color="k", ls="--", lw=0.8, label="gain 1: equal peaks")
    lo, hi = min(edges[0], 0.8), max(edges[-1], 1.25)  # gain 1 always in view
    ax[0].set_xscale("log")
    ax[0].set_xlim(lo, hi)
    _log_ticks(ax[0].xaxis, lo, hi)
    ax[0].set_xlabel(f"x1 peak gain = {base} x1 peak / {aw} x1 peak\n(log scale; > 1: {aw} "
                     "lower)")
    ax[0].legend(fontsize=8, frameon=False)
    edges = _log_bins(np.concatenate([pb, pa]))
    for x, name, color in ((pb, base, "tab:red"), (pa, aw, "tab:green")):
        ax[1].hist(x, bins=edges, histtype="stepfilled", alpha=0.35, color=color)
        ax[1].hist(x, bins=edges, histtype="step", lw=1.4, color=color, label=name)
    ax[1].set_xscale("log")
    ax[1].set_xlim(edges[0], edges[-1])
    _log_ticks(ax[1].xaxis, edges[0], edges[-1])
    ax[1].set_xlabel("x1 peak |x1 - x1 setpoint| after the step (x1_peak_abs_m) [m]\n"
                     "(log scale)")
    ax[1].legend(fontsize=8, frameon=False)
    for a in ax:
        a.set_ylabel("runs")
        a.yaxis.set_major_locator(MaxNLocator(integer=True))
        a.grid(alpha=0.3, which="major")
        if not ok.any():
            a.text(0.5, 0.5, "no run without a diverged variant", transform=a.transAxes,
                   ha="center", va="center")
    head = title or f"Monte Carlo: {aw} vs {base}"
    fig.suptitle("\n".join(x for x in (head, subtitle) if x), fontsize=10)
    fig.supxlabel(f"{len(runs)} perturbed plants, {int(ok.sum())} shown; "
                  f"{len(runs) - int(ok.sum())} with a diverged run of either variant left out",
                  fontsize=8, x=0.02, ha="left")
    return _save(fig, path, fmt)


def _variant_description(name: str) -> str:
    """The variant's description from :mod:`quad_control.loop.variants` ('' if none)."""
    from quad_control.loop import variants

    fn = getattr(variants, "variant_description", None)
    if callable(fn):
        try:
            return str(fn(name))
        except InputError:
            return ""
    entry = getattr(variants, "VARIANTS", {}).get(name)
    return str(entry[0]) if entry else ""


def run(args) -> int:
    if args.runs < 1:
        raise InputError(f"--runs: {args.runs}, need >= 1")
    fmt = check_format(getattr(args, "format", "png"))
    backend = getattr(args, "backend", "processes")
    scheduler = getattr(args, "scheduler", None)
    retries = getattr(args, "retries", 3)
    if backend not in BACKENDS:
        raise InputError(f"--backend: {backend!r}, allowed: {list(BACKENDS)}")
    if scheduler is not None and backend != "dask":
        raise InputError("--scheduler: only with --backend dask")
    if retries < 0:
        raise InputError(f"--retries: {retries}, need >= 0")
    workers = args.jobs if args.jobs is not None else (
        (os.cpu_count() or 1) if backend == "dask" else 1)
    if workers < 1:
        raise InputError(f"--jobs: {workers}, need >= 1")
    scenario = load_scenario(args.scenario)  # a bad file: InputError before any run
    for v in (args.baseline, args.variant):  # built in or defined by the scenario
        check_variant(v, scenario)
    out = Path(args.out)
    header = study_header(args.scenario, (args.baseline, args.variant), args.seed,
                          args.per_rotor)
    results = out / RUNS_FILE
    done = load_runs(results, header) if getattr(args, "resume", False) and results.exists() \
        else {}
    done = {i: r for i, r in done.items() if i < args.runs}
    jobs = [(args.scenario, (args.baseline, args.variant), i, args.seed, args.per_rotor)
            for i in range(args.runs) if i not in done]
    stream = run_jobs(jobs, backend=backend, workers=workers, scheduler=scheduler,
                      retries=retries)  # connects to the cluster: refusals come before output
    out.mkdir(parents=True, exist_ok=True)
    if not done:  # a new study (or nothing to keep): start the file afresh
        results.write_text(json.dumps({"header": header}) + "\n")
    where = (f"dask scheduler {scheduler}" if scheduler else
             f"dask LocalCluster, {workers} workers" if backend == "dask" else
             f"{workers} local processes" if workers > 1 else "this process")
    print(f"[montecarlo] {len(jobs)} runs to fly on {where}"
          + (f" ({len(done)} already in {results})" if done else ""), flush=True)
    t0 = time.perf_counter()
    runs: dict[int, dict] = dict(done)
    failed: dict[int, dict] = {}
    with results.open("a") as f:
        for k, r in enumerate(stream, 1):
            f.write(json.dumps(r) + "\n")
            f.flush()
            (failed if r.get("failed") else runs)[r["index"]] = r
            if r.get("failed"):
                print(f"[montecarlo] run {r['index']} failed after {r['attempts']} attempts: "
                      f"{r['error']}", flush=True)
            if k % 10 == 0 or k == len(jobs):
                el = time.perf_counter() - t0
                print(f"[montecarlo] {k}/{len(jobs)} runs ({len(failed)} failed), {el:.0f} s, "
                      f"about {el / k * (len(jobs) - k):.0f} s left", flush=True)
    if failed:
        print(f"[montecarlo] {len(failed)} runs failed after {retries} retries: indices "
              f"{sorted(failed)}; `--resume` flies them again", flush=True)
    if not runs:
        print("[montecarlo] no run finished: nothing to summarise", flush=True)
        return 1
    runs = [runs[i] for i in sorted(runs)]  # index order, whatever the completion order
    summary = summarize(runs, args.baseline, args.variant)
    summary.update({"scenario": args.scenario, "seed": args.seed, "backend": backend,
                    "failed": sorted(failed),
                    "wall_time_s": round(time.perf_counter() - t0, 1),
                    "perturbation": "mass +-15 %, inertia +-20 % (per axis), T_max +-10 % ("
                                    + ("per rotor" if args.per_rotor else "one factor") +
                                    "), uniform; plant only"})
    (out / "montecarlo.json").write_text(json.dumps(
        {"summary": summary, "runs": runs, "failed": [failed[i] for i in sorted(failed)]},
        indent=1))
    descs = [f"{v}: {d}" for v in (args.variant, args.baseline)
             if (d := _variant_description(v))]
    fig = histogram(runs, args.baseline, args.variant, out / "montecarlo_x1_gain.png",
                    title=f"Monte Carlo, {args.variant} vs {args.baseline}: "
                          f"{scenario_title(scenario)}",
                    subtitle="\n".join([*descs, f"plant: {summary['perturbation']}"]), fmt=fmt)
    g = summary["gain_baseline_over_aw"]
    print(f"[montecarlo] diverged runs: {summary['diverged']}")
    print(f"[montecarlo] {args.variant} lowers the x1 peak in "
          f"{100 * summary['share_aw_lower_x1_peak']:.1f} % of {len(runs)} runs; gain "
          f"{args.baseline}/{args.variant}: median {g['median']:.3f}, p5 {g['p5']:.3f}, "
          f"p95 {g['p95']:.3f}, min {g['min']:.3f}, max {g['max']:.3f}")
    print(f"[montecarlo] wrote {out / 'montecarlo.json'} and {fig}")
    return 1 if failed else 0


def add_subcommands(sub) -> argparse.ArgumentParser:
    """Register ``montecarlo`` on the ``quad`` sub-parsers object (every option has a help
    text; defaults are shown by the formatter)."""
    p = sub.add_parser("montecarlo", help="Monte Carlo robustness: baseline vs an AW variant",
                       description="Fly a scenario in process on --runs perturbed plants (mass "
                       "+-15 %, inertia +-20 % per axis, T_max +-10 %, uniform; plant only), "
                       "each with the baseline and the AW variant; writes montecarlo.json and "
                       "the figure montecarlo_x1_gain.<format> to --out.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--scenario", default=str(CONFIG_DIR / "experiments" / "paper000_step.yaml"),
                   help="scenario file (config/experiments/*.yaml) flown in every run")
    p.add_argument("--runs", type=int, default=100,
                   help="number of perturbed plants; each is flown with both variants")
    p.add_argument("--baseline", default="baseline",
                   help="reference variant, the numerator of the x1 peak gain")
    p.add_argument("--variant", default="aw_position",
                   help="variant compared with the baseline (the gain's denominator)")
    p.add_argument("--seed", type=int, default=0, help="master seed of the perturbations")
    p.add_argument("--jobs", type=int, default=None,
                   help="worker processes (default: the CPU count with dask, 1 with "
                        "processes; ignored with --scheduler)")
    p.add_argument("--backend", choices=BACKENDS, default="dask",
                   help="dask: dask.distributed (a LocalCluster, or --scheduler); processes: a "
                        "local multiprocessing pool (--jobs 1: this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of an existing dask scheduler (tcp://host:8786) instead of a "
                        "LocalCluster")
    p.add_argument("--retries", type=int, default=3,
                   help="attempts again for a run that raised or whose worker was lost")
    p.add_argument("--resume", action="store_true",
                   help="continue the study in --out/runs.jsonl: fly only the runs not there")
    p.add_argument("--per-rotor", action="store_true",
                   help="draw T_max per rotor instead of one factor for all rotors")
    p.add_argument("--out", default="out/montecarlo",
                   help="output folder for montecarlo.json and the figure")
    p.add_argument("--format", choices=FORMATS, default="png",
                   help="file format of the figure montecarlo_x1_gain.<format>")
    p.set_defaults(func=run)
    return p
