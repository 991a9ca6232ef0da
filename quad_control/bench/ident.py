"""``python -m quad_control.bench.ident`` (also ``quad bench --ident``): the time of
``quad identify`` on three 120 s experiments (one bag: the roll, pitch and yaw windows of
``config/experiments/paper001_ident.yaml``, 30 periods each, at 250 Hz; ``--experiment``
``config/experiments/paper001_ident_tiltquad.yaml`` for the tiltquad), of the FRF estimation
alone, and of ``quad fit-model`` on the FRF it wrote. The bag is made from the in-process loop
by default (its rate-stage signals written as the pipeline's topics with rosbags' CDR
serialisation, :mod:`quad_control.ident.bagwrite`, no rclpy; ``--pipeline``: the ROS pipeline,
about as long as the experiment). ``--seed N --keep DIR`` keeps the bag of another noise seed
(the validation sets of ``config/rate/*_model.yaml``). Prints figures; not a timed test."""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from quad_control.config import CONFIG_DIR
from quad_sim.validation import InputError

SCENARIO = CONFIG_DIR / "experiments" / "paper001_ident.yaml"
TILTQUAD = CONFIG_DIR / "experiments" / "paper001_ident_tiltquad.yaml"


def make_bag(path: Path, pipeline: bool = False, seed: int | None = None,
             scenario: str | Path = SCENARIO, thrust_scale: float = 1.0,
             periods: int | None = None) -> float:
    """Record the identification experiment ``scenario`` to ``path`` and return the wall time
    [s]. ``seed``: the scenario's sensor-noise seed (independent validation data);
    ``thrust_scale``: every rotor's thrust limit scaled in the *plant* only (a weaker battery:
    the controllers and the mixer keep the nominal airframe, ``LoopConfig.plant_airframe``;
    in-process only);
    ``periods``: excitation periods per axis (default the scenario's; fewer for short runs)."""
    import dataclasses

    from quad_control.loop.scenario import load_scenario  # (CLI start-up time)

    sc = load_scenario(scenario)
    if seed is not None:
        sc = dataclasses.replace(sc, seed=int(seed))
    if not (np.isfinite(thrust_scale) and 0.5 <= thrust_scale <= 1.5):
        raise InputError(f"thrust_scale: {thrust_scale}, allowed 0.5 .. 1.5")
    if pipeline and thrust_scale != 1.0:
        raise InputError("thrust_scale: the pipeline runs the nominal plant; use the in-process "
                         "loop")
    if periods is not None:
        rp = dict(sc.params.get("rate_controller") or {})
        rp["excitation.periods_per_axis"] = int(periods)
        start = float(rp.get("excitation.start_s", 2.0))
        n_axes = len(rp.get("excitation.axis_order", ["roll", "pitch", "yaw"]))
        period = float(rp.get("excitation.period_s", 4.0))
        sc = dataclasses.replace(sc, params={**sc.params, "rate_controller": rp},
                                 duration=start + n_axes * periods * period + 0.5)
    t0 = time.perf_counter()
    if pipeline:
        from quad_control.ros.pipeline import run_pipeline  # (CLI start-up time)

        run_pipeline(sc, "baseline", bag=path, progress=True)
        return time.perf_counter() - t0
    inprocess_bag(sc, path, thrust_scale)
    return time.perf_counter() - t0


def inprocess_bag(sc, path: Path, thrust_scale: float = 1.0) -> int:
    """Run the in-process loop of scenario ``sc`` (baseline) and write its rate-stage inputs and
    outputs as the pipeline's topics (:mod:`quad_control.ident.bagwrite`, rosbags CDR, no
    rclpy); returns the number of ticks written. ``thrust_scale``: the plant's rotor thrust
    limits scaled (the controllers and the mixer keep the nominal airframe)."""
    import dataclasses

    from quad_control.ident.bagwrite import IdentBagWriter  # (CLI start-up time)
    from quad_control.loop.closed_loop import run_inprocess  # (CLI start-up time)
    from quad_control.loop.configuration import build_config  # (CLI start-up time)

    plant = None
    if thrust_scale != 1.0:
        af = build_config(sc, "baseline").airframe
        plant = dataclasses.replace(af, rotors=tuple(
            dataclasses.replace(r, thrust_max=r.thrust_max * thrust_scale) for r in af.rotors))
    tr = run_inprocess(sc, "baseline", plant_airframe=plant)
    with IdentBagWriter(path) as bag:
        for k in range(tr.t.size):
            bag.tick(tr.stamp[k], tr.imu_gyro[k], tr.imu_accel[k], tr.rate_sp_stamp[k],
                     tr.rate_sp[k], tr.excitation[k], tr.stamp[k],
                     np.array([0.0, 0.0, *tr.demand[k]]))
    return int(tr.t.size)


def bench(bag: Path, out: Path, repeat: int = 3, truth: str | None = "x500",
          experiment: str | Path = SCENARIO) -> dict:
    """Best-of-``repeat`` wall times [s] of ``quad identify BAG --out OUT --experiment FILE
    [--truth AIRFRAME]`` (``identify_s``) and of the FRF estimation alone (``estimate_s``)."""
    from quad_control.cli import main  # (when the command runs: CLI start-up time)
    from quad_control.ident import frf  # (when the command runs: CLI start-up time)
    from quad_control.ident.bagdata import read_signals  # (CLI start-up time)
    from quad_control.ident.truth import rate_controller_frf  # (CLI start-up time)
    from quad_control.tools.identify import controller_params  # (CLI start-up time)

    cli, cpu, est = [], [], []
    for _ in range(repeat):
        shutil.rmtree(out, ignore_errors=True)
        t0, c0 = time.perf_counter(), time.process_time()
        argv = ["identify", str(bag), "--out", str(out), "--experiment", str(experiment)]
        assert main(argv + (["--truth", truth] if truth else [])) == 0
        cli.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    exps = frf.experiments(read_signals(bag), 4.0, 2)
    h = frf.excited_bins(exps)
    C = rate_controller_frf(controller_params(None, str(experiment)), h / 4.0)
    for _ in range(repeat):
        t0 = time.perf_counter()
        frf.estimate(exps, *C)
        est.append(time.perf_counter() - t0)
    return {"identify_s": min(cli), "identify_cpu_s": min(cpu), "estimate_s": min(est),
            "experiments": len(exps)}


def bench_fit(frf_dir: Path, repeat: int = 1, experiment: str | Path = SCENARIO,
              order: int = 4) -> dict:
    """Best-of-``repeat`` wall times [s] of ``quad fit-model`` on one FRF (fit, factors, bound
    and overbound: :func:`quad_control.tools.fit_model.fit_model`, nothing written;
    ``fit_model_s``) and of the SK + Lawson fit alone (``fit_s``, as the command reports it)."""
    from quad_control.tools.fit_model import fit_model  # (when the command runs: CLI start-up time)

    total, cpu, fit = [], [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        r = fit_model([str(frf_dir)], experiment=str(experiment), order=order)
        total.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        fit.append(r["data"]["method"]["fit_time_s"])
    return {"fit_model_s": min(total), "fit_model_cpu_s": min(cpu), "fit_s": min(fit),
            "states": r["data"]["model"]["states"], "gamma": r["data"]["gamma"]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m quad_control.bench.ident", description=__doc__)
    p.add_argument("--bag", default=None, help="an identification bag (default: make one)")
    p.add_argument("--experiment", default=str(SCENARIO), metavar="FILE",
                   help="the identification experiment (default paper001_ident.yaml, the x500; "
                        "config/experiments/paper001_ident_tiltquad.yaml for the tiltquad)")
    p.add_argument("--pipeline", action="store_true", help="record the bag with the pipeline")
    p.add_argument("--repeat", type=int, default=3,
                   help="runs per measurement; the fastest is reported (default 3)")
    p.add_argument("--seed", type=int, default=None,
                   help="the scenario's noise seed (independent validation data sets)")
    p.add_argument("--thrust-scale", type=float, default=1.0,
                   help="the plant's rotor thrust limits times this (a weaker battery; "
                        "in-process only; default 1)")
    p.add_argument("--keep", default=None, metavar="DIR",
                   help="write the bag to DIR/bag and keep it (then quad identify DIR/bag)")
    p.add_argument("--no-fit", action="store_true", help="skip the timing of quad fit-model")
    p.add_argument("--order", type=int, default=None,
                   help="--order of the timed fit (default: 5 for the tiltquad, as its shipped "
                        "model, else 4)")
    args = p.parse_args(argv)
    try:
        run(args)
    except InputError as exc:
        print(f"[bench ident] error: {exc}")
        return 2
    return 0


def run(args) -> None:
    """The benchmark of ``args`` (``bag``, ``experiment``, ``pipeline``, ``repeat``, ``seed``,
    ``thrust_scale``, ``keep``, ``no_fit``, ``order``; missing ones take the defaults of
    :func:`main`)."""
    from quad_control.loop.scenario import load_scenario  # (CLI start-up time)

    experiment = Path(getattr(args, "experiment", None) or SCENARIO)
    if args.repeat < 1:
        raise InputError(f"--repeat: {args.repeat}, allowed >= 1")
    airframe = load_scenario(experiment).airframe
    tmp = Path(tempfile.mkdtemp(prefix="bench_ident_"))
    try:
        keep = getattr(args, "keep", None)
        bag = Path(args.bag) if args.bag else (Path(keep) / "bag" if keep else tmp / "bag")
        if not args.bag:
            if bag.exists():
                raise InputError(f"{bag} exists: remove it or choose another --keep")
            bag.parent.mkdir(parents=True, exist_ok=True)
            wall = make_bag(bag, getattr(args, "pipeline", False), getattr(args, "seed", None),
                            experiment, getattr(args, "thrust_scale", 1.0))
            print(f"[bench ident] recorded {experiment.name} in {wall:.1f} s -> {bag}")
        for truth in (None, airframe):
            r = bench(bag, tmp / "out", args.repeat, truth, experiment)
            what = f"with --truth {truth}" if truth else "without truth"
            print(f"[bench ident] quad identify, {r['experiments']} experiments of 120 s "
                  f"({what}): {r['identify_s']:.2f} s, CPU {r['identify_cpu_s']:.2f} s "
                  f"(best of {args.repeat})")
        print(f"[bench ident] FRF estimation (frf.estimate, 13 bins): "
              f"{1e3 * r['estimate_s']:.1f} ms")
        if not getattr(args, "no_fit", False):
            n = 1 if args.repeat < 3 else 2
            order = getattr(args, "order", None) or (5 if airframe == "tiltquad" else 4)
            f = bench_fit(tmp / "out", n, experiment, order)
            print(f"[bench ident] quad fit-model on one FRF (order {order}, {f['states']} "
                  f"states, gamma {f['gamma']:.3f} on the fit data): {f['fit_model_s']:.2f} s, "
                  f"CPU {f['fit_model_cpu_s']:.2f} s, of which the SK + Lawson fit "
                  f"{f['fit_s']:.2f} s (best of {n})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
