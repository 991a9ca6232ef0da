"""``quad identify BAG [BAG ...] --out DIR [--period S] [--transient N] [--grid HZ,...]
[--rate-params FILE] [--experiment FILE] [--truth AIRFRAME]``: closed-loop FRF of the
rate-loop plant P_o from bags alone (paper 001, Section 7.1, (30)-(32)).

Each bag needs ``/ident/excitation``, ``/imu/data``, ``/control/wrench_demand`` and
``/control/rate_setpoint`` (:mod:`quad_control.ident.bagdata`). Every maximal run of ticks
with the excitation on one set of axes is an experiment; together they must span the three
axes (``config/experiments/paper001_ident.yaml`` gives one per axis). Per experiment the first
``--transient`` periods are dropped, the rest averaged, and the noise covariance estimated per
bin; then T(P_o, C_exp) by (31) and P_o = T_11 T_21^-1 (:mod:`quad_control.ident.frf`).
C_exp is the rate controller of ``--rate-params`` (a ROS parameter file with a
``rate_controller`` section; default the shipped ``config/rate_controller.yaml``) on top of
the rate controller of ``--experiment`` (the scenario file of the run, e.g.
``config/experiments/paper001_ident_tiltquad.yaml``), which also gives the truth its mixer,
sensor (IMU latency) and physics rate.

Writes ``DIR/frf.npz`` (format in :mod:`quad_control.ident.report`), ``DIR/frf.json`` (grid,
per-bin relative error against the truth, options) and ``DIR/frf.png`` (3 x 3 Bode magnitude,
paper 001 Fig. 9). ``--truth AIRFRAME`` overlays the small-signal FRF of the simulated plant
of that airframe (:func:`quad_control.ident.truth.plant_frf`) and reports the error per bin.

Everything is read and computed before anything is written: a bag without a needed topic,
experiments whose periods do not fit (uneven ticks, a period that is not a whole number of
ticks, fewer than ``--transient`` + 2 whole periods, an excitation that does not repeat), fewer
than three experiments, or an excitation matrix that is singular at a bin: exit code 2, a
message naming the bag, experiment or bin, and ``DIR`` left as it was.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from quad_sim.validation import InputError


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("identify", help="closed-loop FRF of the rate-loop plant from bags "
                                        "(paper 001 (31))")
    p.add_argument("bags", nargs="+", help="bag folders or files")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--period", type=float, default=4.0, help="multisine period [s]")
    p.add_argument("--transient", type=int, default=2, help="periods dropped per experiment")
    p.add_argument("--grid", default=None,
                   help="comma-separated frequencies [Hz] (default: the lines of the excitation)")
    p.add_argument("--rate-params", default=None,
                   help="rate_controller parameter file of C_exp (default: the shipped one)")
    p.add_argument("--truth", default=None, metavar="AIRFRAME",
                   help="overlay the simulated plant of this airframe and report the error")
    p.add_argument("--experiment", default=None, metavar="FILE",
                   help="the experiment (scenario) file of the run: C_exp (its rate_controller "
                        "parameters), and the mixer, IMU latency and airframe of --truth")
    p.set_defaults(func=run)


def experiment_params(path: str) -> dict[str, dict]:
    """The flat parameters of every node for the baseline run of the experiment (scenario) file
    ``path`` (:func:`quad_control.loop.configuration.node_parameters`)."""
    from quad_control.loop.configuration import node_parameters  # (CLI start-up time)
    from quad_control.loop.scenario import load_scenario  # (CLI start-up time)

    if not Path(path).is_file():
        raise InputError(f"--experiment: {path}: no such file")
    return node_parameters(load_scenario(path), "baseline")


def controller_params(rate_params: str | None = None, experiment: str | None = None) -> dict:
    """C_exp's flat ``rate_controller`` parameters: the shipped ones, then the experiment's
    (``experiment``: a scenario file), then ``rate_params`` (a ROS parameter file)."""
    from quad_control.config import default_params, load_node_params  # (CLI start-up time)

    params = (experiment_params(experiment)["rate_controller"] if experiment
              else default_params("rate_controller"))
    if rate_params:
        params.update(load_node_params(rate_params, "rate_controller"))
    return params


def identify(bags: list[str], period_s: float = 4.0, n_transient: int = 2,
             grid_hz: list[float] | None = None, rate_params: str | None = None,
             truth: str | None = None, experiment: str | None = None) -> dict:
    """Everything ``quad identify`` computes, nothing written: ``result`` (FrfResult),
    ``P_true`` (or None), ``summary`` (the frf.json content), ``params`` (C_exp's).
    ``experiment``: the scenario file of the run (C_exp; the truth's mixer and sensor)."""
    from quad_control.ident import frf  # (when the command runs: CLI start-up time)
    from quad_control.ident.bagdata import read_signals  # (CLI start-up time)
    from quad_control.ident.report import entry_error, rel_error  # (CLI start-up time)
    from quad_control.ident.truth import plant_frf, rate_controller_frf  # (CLI start-up time)
    from quad_control.mixer import MixerSpec  # (when the command runs: CLI start-up time)

    if not (np.isfinite(period_s) and period_s > 0):
        raise InputError(f"--period: {period_s}, allowed > 0 s")
    if n_transient < 0:
        raise InputError(f"--transient: {n_transient}, allowed >= 0")
    t0 = time.perf_counter()
    exps = []
    for b in bags:
        exps += frf.experiments(read_signals(b), period_s, n_transient)
    t_read = time.perf_counter() - t0
    if grid_hz is None:
        h = frf.excited_bins(exps)
    else:
        h = np.array([round(f * period_s) for f in grid_hz], int)
        bad = [f for f, k in zip(grid_hz, h, strict=True) if abs(k - f * period_s) > 1e-6 or k < 1]
        if bad:
            raise InputError(f"--grid: {bad} Hz are not multiples of 1 / period = "
                             f"{1 / period_s:g} Hz")
    params = controller_params(rate_params, experiment)
    node = experiment_params(experiment) if experiment else None
    if truth and node and truth != str(node["mixer"]["airframe"]):
        raise InputError(f"--truth {truth}: the experiment {experiment} flies "
                         f"{node['mixer']['airframe']}")
    where = rate_params or experiment or "config/rate_controller.yaml"
    fs = exps[0].fs
    if abs(float(params["rate_hz"]) - fs) > 1e-6 * fs:
        raise InputError(f"the bags tick at {fs:g} Hz, the rate controller of "
                         f"{where} at rate_hz = "
                         f"{params['rate_hz']} Hz: pass the --rate-params of the run")
    C_r, C_y = rate_controller_frf(params, h / period_s)
    t1 = time.perf_counter()
    res = frf.estimate(exps, C_r, C_y, h, period_s)
    t_est = time.perf_counter() - t1
    P_true = None
    t_truth = 0.0
    if truth:
        t2 = time.perf_counter()
        P_true = plant_frf(truth, h, period_s, fs,
                           physics_rate_hz=float(node["dynamics_sim"]["physics_rate_hz"])
                           if node else 1000.0,
                           sensor=node["sensor_emulator"] if node else None,
                           mixer=MixerSpec.from_params(node["mixer"]) if node else MixerSpec())
        t_truth = time.perf_counter() - t2
    summary = {
        "format": "quad_control FRF v1", "bags": [str(b) for b in bags],
        "period_s": period_s, "transient_periods": n_transient, "fs_hz": fs,
        "freq_hz": res.freq_hz.tolist(), "harmonics": res.harmonics.tolist(),
        "experiments": [{"source": x.source, "axes": "+".join(frf.AXES[a] for a in x.axes),
                         "t0_s": x.t0, "periods_averaged": int(x.w.shape[0])} for x in exps],
        "experiment": experiment,
        "controller": {k: v for k, v in params.items() if k in ("type", "rate_hz")
                       or k.startswith(str(params["type"]) + ".")},
        "P_std_rel_diag": (np.einsum("kii->ki", res.std_P)
                           / np.abs(np.einsum("kii->ki", res.P))).tolist(),
        "timing_s": {"read": t_read, "estimate": t_est, "truth": t_truth},
    }
    if P_true is not None:
        summary["truth"] = {"airframe": truth, "method": "simulated plant, small signal "
                            "(quad_control.ident.truth.plant_frf)",
                            "mixer": (MixerSpec.from_params(node["mixer"]) if node
                                      else MixerSpec()).params(),
                            "rel_error": rel_error(res.P, P_true).tolist(),
                            "diag_rel_error": entry_error(res.P, P_true).tolist()}
    return {"result": res, "P_true": P_true, "summary": summary, "params": params}


def run(args: argparse.Namespace) -> int:
    from quad_control.ident.report import plot_frf, save_npz  # (CLI start-up time)

    grid = None
    if args.grid:
        try:
            grid = [float(x) for x in args.grid.split(",") if x.strip()]
        except ValueError:
            raise InputError(f"--grid: {args.grid!r} is not a comma-separated list of "
                             "frequencies [Hz]") from None
    out = identify(args.bags, args.period, args.transient, grid, args.rate_params, args.truth,
                   args.experiment)
    res, P_true, summary = out["result"], out["P_true"], out["summary"]
    d = Path(args.out)
    d.mkdir(parents=True, exist_ok=True)
    save_npz(d / "frf.npz", res, summary, P_true)
    (d / "frf.json").write_text(json.dumps(summary, indent=1) + "\n")
    plot_frf(d / "frf.png", res, P_true)
    print(f"[quad identify] {len(summary['experiments'])} experiments, "
          f"{len(res.freq_hz)} bins ({', '.join(f'{f:g}' for f in res.freq_hz)} Hz)")
    if P_true is not None:
        err = summary["truth"]["rel_error"]
        print("[quad identify] relative error sigma_max(P - P_true) / sigma_max(P_true) per bin:")
        for f, e in zip(res.freq_hz, err, strict=True):
            print(f"  {f:6.2f} Hz  {100 * e:6.2f} %")
    print(f"[quad identify] wrote {d / 'frf.npz'}, {d / 'frf.json'}, {d / 'frf.png'}")
    return 0
