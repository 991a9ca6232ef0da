"""``quad montecarlo``: every Monte Carlo study of the package on one runner.

``--study`` chooses what is flown (:mod:`quad_control.tools.studies`): ``variants`` (the
default: two variants of any scenario on perturbed vehicles, e.g. paper 000's AW against the
baseline, or AIBC against AIBC without adaptation on a paper-003 file), ``rate`` (a rate
design against C_exp, paper 001) and ``adaptation`` (paper 003's controllers on perturbed
vehicles with a torque disturbance). Only the simulated vehicle is perturbed
(``LoopConfig.plant_airframe``): the controllers, the mixer and an AW design keep the nominal
airframe they were tuned and synthesised for, so the design's fingerprint check passes.
Output: ``montecarlo.json`` (the settings, the summary, every run, the failed ones), a figure
(png, pdf or svg: ``--format``) and the study's summary on the terminal.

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

Every run is a pure function of the study's settings and its index: both backends and any
worker count give the same numbers for the same seed. A run that still fails after its
retries is never dropped silently: it is listed under ``failed`` in ``montecarlo.json`` and on
the terminal, and the command exits with code 1 (the summary covers the runs that finished).

Results are written as they arrive, one JSON line per run, to ``<out>/runs.jsonl`` (first line:
the study's header: its name and settings). ``--resume`` continues a study from that file: runs
already there are not flown again (failed ones are), so a long study (``--runs 1000``) can be
stopped and started again, or extended with a larger ``--runs``; the header must match
(scenario file content, variants, seed, ...), else the command refuses with exit code 2.
``--report`` flies nothing: the summary and the figure of the runs in the file so far.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import uuid
from collections.abc import Callable, Iterable
from pathlib import Path

from quad_control.analysis.figures import FORMATS, check_format
from quad_control.tools.studies import DEFAULT_RANGES, DEFAULT_SCENARIO, STUDIES
from quad_sim.validation import InputError


def one_run(job: tuple) -> dict:
    """The task of every run: ``(study name, settings, index)`` -> the run's record (a
    module-level function, so that the workers can import it)."""
    name, settings, index = job
    return STUDIES[name].run_one(settings, index)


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


def study_header(study: str, settings: dict) -> dict:
    """What identifies a study (the first line of ``runs.jsonl``): a run's numbers depend on
    these and on its index only (JSON-normalised, so that a header read back compares
    equal)."""
    return json.loads(json.dumps({"study": study, **settings}))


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


def run(args) -> int:
    if args.runs < 1:
        raise InputError(f"--runs: {args.runs}, need >= 1")
    fmt = check_format(getattr(args, "format", "png"))
    backend = args.backend
    if args.scheduler is not None and backend != "dask":
        raise InputError("--scheduler: only with --backend dask")
    if args.retries < 0:
        raise InputError(f"--retries: {args.retries}, need >= 0")
    workers = args.jobs if args.jobs is not None else (
        (os.cpu_count() or 1) if backend == "dask" else 1)
    if workers < 1:
        raise InputError(f"--jobs: {workers}, need >= 1")
    study = STUDIES[args.study]
    settings = study.settings(args)  # refusals before any run or output
    header = study_header(study.name, settings)
    out = Path(args.out)
    results = out / RUNS_FILE
    done = load_runs(results, header) if (args.resume or args.report) and results.exists() \
        else {}
    if args.report and not done:
        raise InputError(f"--report: no finished run in {results}")
    done = {i: r for i, r in done.items() if i < args.runs or args.report}
    jobs = [] if args.report else [(study.name, header_settings(header), i)
                                   for i in range(args.runs) if i not in done]
    stream = run_jobs(jobs, backend=backend, workers=workers, scheduler=args.scheduler,
                      retries=args.retries, task=one_run)  # connects: refusals before output
    out.mkdir(parents=True, exist_ok=True)
    if not done and not args.report:  # a new study (or nothing to keep): start the file afresh
        results.write_text(json.dumps({"header": header}) + "\n")
    if jobs:
        where = (f"dask scheduler {args.scheduler}" if args.scheduler else
                 f"dask LocalCluster, {workers} workers" if backend == "dask" else
                 f"{workers} local processes" if workers > 1 else "this process")
        print(f"[montecarlo] {study.name}: {len(jobs)} runs to fly on {where}"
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
        print(f"[montecarlo] {len(failed)} runs failed after {args.retries} retries: indices "
              f"{sorted(failed)}; `--resume` flies them again", flush=True)
    if not runs:
        print("[montecarlo] no run finished: nothing to summarise", flush=True)
        return 1
    ordered = [runs[i] for i in sorted(runs)]  # index order, whatever the completion order
    s = header_settings(header)
    summary = study.summarize(ordered, s)
    summary.update({"study": study.name, "backend": backend, "failed": sorted(failed),
                    "wall_time_s": round(time.perf_counter() - t0, 1)})
    (out / "montecarlo.json").write_text(json.dumps(
        {"settings": header, "summary": summary, "runs": ordered,
         "failed": [failed[i] for i in sorted(failed)]}, indent=1, default=str))
    fig = study.figure(ordered, s, out, fmt)
    for line in study.lines(summary, s):
        print(f"[montecarlo] {line}")
    print(f"[montecarlo] wrote {out / 'montecarlo.json'} and {fig}")
    return 1 if failed else 0


def header_settings(header: dict) -> dict:
    """The study's settings of a header (without its name)."""
    return {k: v for k, v in header.items() if k != "study"}


def add_subcommands(sub) -> argparse.ArgumentParser:
    """Register ``montecarlo`` on the ``quad`` sub-parsers object (every option has a help
    text; defaults are shown by the formatter)."""
    p = sub.add_parser("montecarlo", help="Monte Carlo studies on perturbed vehicles (variants, "
                       "rate designs, paper 003's adaptation)",
                       description="Fly a study's runs in process on --runs perturbed plants "
                       "(plant only: the controllers keep the nominal airframe); writes "
                       "montecarlo.json, runs.jsonl and a figure to --out.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--study", choices=tuple(STUDIES), default="variants",
                   help="variants: two variants of --scenario; rate: --design against C_exp "
                        "(paper 001); adaptation: paper 003's controllers")
    p.add_argument("--runs", type=int, default=100, help="number of perturbed plants")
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
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true",
                   help="continue the study in --out/runs.jsonl: fly only the runs not there")
    g.add_argument("--report", action="store_true",
                   help="fly nothing: summary and figure of the runs in --out/runs.jsonl")
    p.add_argument("--out", default="out/montecarlo",
                   help="output folder for montecarlo.json, runs.jsonl and the figure")
    p.add_argument("--format", choices=FORMATS, default="png",
                   help="file format of the figure")
    v = p.add_argument_group("--study variants")
    v.add_argument("--scenario", default=DEFAULT_SCENARIO,
                   help="scenario file flown in every run (setpoints or references, any stack)")
    v.add_argument("--baseline", default="baseline",
                   help="reference variant, the numerator of the gain")
    v.add_argument("--variant", default="aw_position",
                   help="variant compared with the baseline (the gain's denominator)")
    v.add_argument("--metric", default=None,
                   help="the comparison metric (default: x1_peak_abs_m for position "
                        "setpoints, <axis>_settling_time_s of the first stepped axis for "
                        "references, roll_range_true in a hover)")
    v.add_argument("--per-rotor", action="store_true",
                   help="draw T_max per rotor instead of one factor for all rotors")
    v.add_argument("--rate-perturbations", action="store_true",
                   help="also paper 001's perturbations (gyro delay, structural-mode "
                        "frequency, rotor lags; ranges of --study rate's options)")
    r = p.add_argument_group("--study rate")
    r.add_argument("--design", default=None, metavar="FILE",
                   help="state-space rate controller design (e.g. config/rate/"
                        "tiltquad_robust.yaml)")
    r.add_argument("--hover", default=str(Path(DEFAULT_SCENARIO).with_name(
        "paper001_hover.yaml")), metavar="SCENARIO", help="hover test scenario")
    r.add_argument("--disturbance", default=str(Path(DEFAULT_SCENARIO).with_name(
        "paper001_disturbance.yaml")), metavar="SCENARIO", help="disturbance test scenario")
    r.add_argument("--hover-s", type=float, default=10.0,
                   help="seconds of the hover test flown per run")
    r.add_argument("--lost-deg", type=float, default=90.0,
                   help="attitude error [deg] beyond which a run counts as unstable")
    for k, val in DEFAULT_RANGES.items():
        r.add_argument(f"--{k.replace('_', '-')}", type=float, default=val, dest=k,
                       help=f"relative half-range of the {k.replace('_', ' ')}")
    a = p.add_argument_group("--study adaptation")
    a.add_argument("--airframe", default="xpro",
                   help="nominal airframe, with its gains file config/attitude_altitude/")
    p.set_defaults(func=run)
    return p
