"""``quad montecarlo``: robustness of an AW variant against the baseline.

Each run draws a perturbed *plant* (mass +-15 %, each principal inertia +-20 %, each rotor's
T_max +-10 %, uniform) and a sensor-noise seed, and runs the scenario in process twice: with the
baseline and with the AW variant. Only the simulated vehicle is perturbed
(``LoopConfig.plant_airframe``): the controllers, the mixer and the AW design keep the nominal
airframe they were tuned and synthesised for, so the design's fingerprint check passes (a real
vehicle does not announce its true mass either). Output: the share of runs in which the AW
variant lowers the x1 peak, the distribution of the gain (baseline peak / AW peak), a JSON file
with every run and a histogram PNG.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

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


def histogram(runs: list[dict], base: str, aw: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pb = np.array([_peak(r[base]) for r in runs])
    pa = np.array([_peak(r[aw]) for r in runs])
    ok = np.isfinite(pa) & np.isfinite(pb)
    pb, pa = pb[ok], pa[ok]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].hist(np.log10(pb / np.maximum(pa, 1e-9)), bins=30, color="tab:green")
    ax[0].axvline(0.0, color="k", ls="--")
    ax[0].set_xlabel(f"log10 x1 peak gain = log10({base} / {aw})  (> 0: AW better)")
    ax[0].set_ylabel("runs")
    lo = max(min(pb.min(), pa.min()), 1e-3) if pb.size else 1e-3
    hi = max(pb.max(), pa.max(), lo * 10) if pb.size else 1.0
    bins = np.logspace(np.log10(lo) - 0.05, np.log10(hi) + 0.05, 30)
    ax[1].hist(pb, bins=bins, alpha=0.6, label=base, color="tab:red")
    ax[1].hist(pa, bins=bins, alpha=0.6, label=aw, color="tab:green")
    ax[1].set_xscale("log")
    ax[1].set_xlabel("x1 peak [m]")
    ax[1].legend()
    fig.suptitle(f"Monte Carlo, {len(runs)} perturbed plants ({len(runs) - int(ok.sum())} "
                 "with a diverged run left out)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args) -> int:
    if args.runs < 1:
        raise InputError(f"--runs: {args.runs}, need >= 1")
    for v in (args.baseline, args.variant):
        check_variant(v)
    jobs = [(args.scenario, (args.baseline, args.variant), i, args.seed, args.per_rotor)
            for i in range(args.runs)]
    t0 = time.perf_counter()
    runs: list[dict] = []
    if args.jobs > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(args.jobs) as pool:
            for r in pool.imap(one_run, jobs):
                runs.append(r)
                if len(runs) % 10 == 0:
                    print(f"[montecarlo] {len(runs)}/{args.runs} runs", flush=True)
    else:
        for j in jobs:
            runs.append(one_run(j))
            if len(runs) % 10 == 0:
                print(f"[montecarlo] {len(runs)}/{args.runs} runs", flush=True)
    summary = summarize(runs, args.baseline, args.variant)
    summary.update({"scenario": args.scenario, "seed": args.seed,
                    "wall_time_s": round(time.perf_counter() - t0, 1),
                    "perturbation": "mass +-15 %, inertia +-20 % (per axis), T_max +-10 % ("
                                    + ("per rotor" if args.per_rotor else "one factor") +
                                    "), uniform; plant only"})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "montecarlo.json").write_text(json.dumps({"summary": summary, "runs": runs},
                                                    indent=1))
    histogram(runs, args.baseline, args.variant, out / "montecarlo_x1_gain.png")
    g = summary["gain_baseline_over_aw"]
    print(f"[montecarlo] diverged runs: {summary['diverged']}")
    print(f"[montecarlo] {args.variant} lowers the x1 peak in "
          f"{100 * summary['share_aw_lower_x1_peak']:.1f} % of {len(runs)} runs; gain "
          f"{args.baseline}/{args.variant}: median {g['median']:.3f}, p5 {g['p5']:.3f}, "
          f"p95 {g['p95']:.3f}, min {g['min']:.3f}, max {g['max']:.3f}")
    print(f"[montecarlo] wrote {out / 'montecarlo.json'} and {out / 'montecarlo_x1_gain.png'}")
    return 0


def add_subcommands(sub) -> None:
    p = sub.add_parser("montecarlo", help="Monte Carlo robustness: baseline vs an AW variant")
    p.add_argument("--scenario", default=str(CONFIG_DIR / "experiments" / "paper000_step.yaml"))
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--baseline", default="baseline")
    p.add_argument("--variant", default="aw_position")
    p.add_argument("--seed", type=int, default=0, help="master seed of the perturbations")
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    p.add_argument("--per-rotor", action="store_true",
                   help="draw T_max per rotor (default: one factor for all four)")
    p.add_argument("--out", default="out/montecarlo")
    p.set_defaults(func=run)
