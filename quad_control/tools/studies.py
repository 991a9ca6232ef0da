"""The Monte Carlo studies of ``quad montecarlo`` (:mod:`quad_control.tools.montecarlo` runs
them all the same way: tasks on dask.distributed or a local pool, retries, a run log with
``--resume``, ``--report``).

A study says what identifies it (:meth:`Study.settings`, the run log's header), what one run
is (:meth:`Study.run_one`: a pure function of the settings and the run's index, so any backend
and any worker count give the same numbers), how the runs are summarised and drawn. Every run
flies scenarios in process with the one loop of every experiment
(:func:`quad_control.loop.closed_loop.run_inprocess`), the simulated vehicle perturbed, the
controllers keeping the nominal airframe (a real vehicle does not announce its true mass):

- ``variants`` (the default): two variants of any scenario (setpoints or references, any
  stack: paper 000's AW against the baseline, AIBC against AIBC without adaptation, ...) on
  vehicles with mass +-15 %, each principal inertia +-20 %, T_max +-10 % (one factor, or one per
  rotor), with ``--rate-perturbations`` also paper 001's (gyro delay, structural-mode
  frequency, rotor time constants, as the ``rate`` study draws them; inertia once), each run
  with its own sensor-noise seed; the share of runs in which the variant
  lowers the comparison metric (``--metric``: by default the x1 peak for position setpoints,
  the settling time of the first stepped axis for references, the roll range in a hover) and
  the distribution of baseline / variant;
- ``rate``: a rate-controller design against C_exp (paper 001) on the hover and the torque-pulse
  tests, on vehicles with perturbed inertia, gyro delay, structural-mode frequency and rotor
  time constants; stability and the share of runs with a lower attitude-error std per axis;
- ``adaptation``: paper 003's controllers (AIBC with and without adaptation, TLC PID, integral
  LQR) on an altitude step with a constant torque, mass x U(0.75, 1.25), inertia x U(0.8, 1.2);
  the share of runs each has the smallest steady-state error and IAE.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
from pathlib import Path

import numpy as np

from quad_control.analysis import figures
from quad_control.analysis.figures import check_format, scenario_title
from quad_control.analysis.metrics import attitude_errors, attitude_metrics, trajectory_metrics
from quad_control.analysis.run import inprocess_run, run_metrics
from quad_control.config import CONFIG_DIR, default_params, load_airframe
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import load_scenario, scenario_from_dict
from quad_control.loop.variants import check_variant, variant_description
from quad_control.rate import make_rate_controller
from quad_sim.validation import InputError


def _sha(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _num(x) -> float | None:
    """JSON-safe number (None for inf / nan: a diverged run)."""
    x = float(x)
    return x if np.isfinite(x) else None


# ============================================================================ variants
#: the metrics of a position-setpoint run kept per variant
POSITION_METRICS = ("x1_peak_abs_m", "x2_overshoot_pct", "yaw_overshoot_pct",
                    "saturation_fraction")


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


def run_values(run) -> dict:
    """The flat metrics of one run the ``variants`` study keeps: the position metrics of
    :data:`POSITION_METRICS` (position setpoints), or per axis of the reference the settling
    time (None: not settled), overshoot, or the hover range and std (``<axis>_...``); and
    whether the run lost the vehicle (``max_tilt_deg``, ``lost``)."""
    m = run_metrics(run)
    tilt = {k: m[k] for k in ("max_tilt_deg", "lost")}
    if "reference" not in m:
        return {**{k: m[k] for k in POSITION_METRICS}, **tilt}
    out = {"saturation_fraction": m["saturation_fraction"], **tilt}
    for axis, r in m["reference"].items():
        if isinstance(r, dict):
            out.update({f"{axis}_{k}": v for k, v in r.items() if k != "step"})
    return out


def default_metric(scenario) -> str:
    """The comparison metric of a scenario: the x1 peak for position setpoints (paper 000's
    cross-axis motion), the settling time of the first stepped axis of a reference, or the
    roll range of a hover."""
    if scenario.command == "setpoints":
        return "x1_peak_abs_m"
    refs = scenario.references
    for a, b in itertools.pairwise(refs):
        for i, axis in enumerate(("roll", "pitch", "yaw")):
            if b.attitude_deg[i] != a.attitude_deg[i]:
                return f"{axis}_settling_time_s"
        if b.altitude != a.altitude:
            return "altitude_settling_time_s"
    return "roll_range_true"


class VariantsStudy:
    """Two variants of one scenario on perturbed vehicles (see the module docstring)."""

    name = "variants"

    def settings(self, args) -> dict:
        scenario = load_scenario(args.scenario)  # a bad file: InputError before any run
        for v in (args.baseline, args.variant):  # built in or defined by the scenario
            check_variant(v, scenario)
        metric = args.metric or default_metric(scenario)
        out = {"scenario": str(args.scenario), "scenario_sha256": _sha(args.scenario),
               "variants": [args.baseline, args.variant], "seed": int(args.seed),
               "per_rotor": bool(args.per_rotor), "metric": metric}
        if getattr(args, "rate_perturbations", False):  # (absent: the runs as before)
            out["rate_ranges"] = {**{k: float(getattr(args, k)) for k in DEFAULT_RANGES},
                                  "inertia": 0.0}
        return out

    def run_one(self, s: dict, index: int) -> dict:
        rng = np.random.default_rng([s["seed"], index])
        sc = load_scenario(s["scenario"])
        sc = dataclasses.replace(sc, seed=int(rng.integers(0, 2**31 - 1)))
        out: dict = {"index": index, "noise_seed": sc.seed}
        plant, over = None, None
        for v in s["variants"]:
            cfg = build_config(sc, v)
            if plant is None:
                plant, out["perturbation"] = perturbed_airframe(cfg.airframe, rng,
                                                                per_rotor=s["per_rotor"])
                if "rate_ranges" in s:  # paper 001's on top (inertia drawn once, above)
                    plant, draw = perturbed_plant(plant, rng, s["rate_ranges"])
                    out["perturbation"].update({k: x for k, x in draw.items()
                                                if k != "inertia_factor"})
                    over = {"sensor_emulator": {"imu.latency": round(
                        _latency(sc) * draw["gyro_delay_factor"], 3)}}
            try:
                out[v] = run_values(inprocess_run(run_inprocess(sc, v, over,
                                                                plant_airframe=plant)))
            except InputError as exc:  # a diverging run trips a range check (e.g. the mixer)
                out[v] = {"diverged": True, "error": str(exc)}
        return out

    def _values(self, runs: list[dict], v: str, metric: str) -> np.ndarray:
        def one(r: dict) -> float:
            if r.get("diverged"):
                return math.inf
            x = r.get(metric)
            if x is None and metric not in r:
                raise InputError(f"--metric: {metric!r} not among the run's metrics "
                                 f"{sorted(k for k in r if k != 'diverged')}")
            return math.inf if x is None else float(x)  # None: not settled
        return np.array([one(r[v]) for r in runs])

    def summarize(self, runs: list[dict], s: dict) -> dict:
        base, var = s["variants"]
        metric = s["metric"]
        pb = self._values(runs, base, metric)
        pa = self._values(runs, var, metric)
        ok = np.isfinite(pa) & np.isfinite(pb)
        gain = np.where(np.isfinite(pa), pb / np.maximum(pa, 1e-9), 0.0)  # diverged: gain 0
        q = np.percentile(gain, [5, 25, 50, 75, 95])
        return {
            "runs": len(runs),
            "metric": metric,
            "diverged": {base: int(np.sum([bool(r[base].get("diverged")) for r in runs])),
                         var: int(np.sum([bool(r[var].get("diverged")) for r in runs]))},
            # diverged (a range check stopped it) or tilted beyond 90 deg
            "lost": {v: int(np.sum([bool(r[v].get("diverged") or r[v].get("lost"))
                                    for r in runs])) for v in (base, var)},
            "share_variant_lower": float(np.mean(pa < pb)),
            "share_variant_not_higher": float(np.mean(pa <= pb)),
            "gain_baseline_over_variant": {
                "min": float(gain.min()), "p5": q[0], "p25": q[1], "median": q[2],
                "p75": q[3], "p95": q[4], "max": float(gain.max()), "mean": float(gain.mean()),
                "note": f"gain = baseline {metric} / variant {metric}; 0 when the variant's "
                        "run diverged (or did not settle)"},
            metric: {base: {"median": _num(np.median(pb)),
                            "max": _num(pb[ok].max()) if ok.any() else None},
                     var: {"median": _num(np.median(pa)),
                           "max": _num(pa[ok].max()) if ok.any() else None}},
            f"{metric}_percentiles_0_10_25_50_75_90_100": {
                base: [_num(x) for x in np.percentile(pb, [0, 10, 25, 50, 75, 90, 100])],
                var: [_num(x) for x in np.percentile(pa, [0, 10, 25, 50, 75, 90, 100])]},
            "perturbation": "mass +-15 %, inertia +-20 % (per axis), T_max +-10 % ("
                            + ("per rotor" if s["per_rotor"] else "one factor") + ")"
                            + ("" if "rate_ranges" not in s else
                               ", gyro delay +-{gyro_delay:.0%}, mode frequency "
                               "+-{mode_hz:.0%}, rotor lags +-{rotor_tau:.0%}".format(
                                   **s["rate_ranges"]))
                            + ", uniform; plant only",
        }

    def lines(self, summary: dict, s: dict) -> list[str]:
        base, var = s["variants"]
        g = summary["gain_baseline_over_variant"]
        return [f"diverged runs: {summary['diverged']}; lost (diverged or tilted beyond 90 deg): "
                f"{summary.get('lost')}",
                f"{var} lowers {summary['metric']} in "
                f"{100 * summary['share_variant_lower']:.1f} % of {summary['runs']} runs "
                f"(not higher in {100 * summary['share_variant_not_higher']:.1f} %); gain "
                f"{base}/{var}: median {g['median']:.3f}, p5 {g['p5']:.3f}, p95 {g['p95']:.3f}, "
                f"min {g['min']:.3f}, max {g['max']:.3f}"]

    def figure(self, runs: list[dict], s: dict, out: Path, fmt: str) -> Path:
        base, var = s["variants"]
        sc = load_scenario(s["scenario"])

        descs = [f"{v}: {d}" for v in (var, base) if (d := _description(v, sc))]
        name = f"montecarlo_{s['metric'].split('_')[0]}_gain.png"  # montecarlo_x1_gain
        return histogram(runs, base, var, out / name, metric=s["metric"],
                         title=f"Monte Carlo, {var} vs {base}: {scenario_title(sc)}",
                         subtitle="\n".join([*descs, "plant: mass +-15 %, inertia +-20 %, "
                                             "T_max +-10 %"]), fmt=fmt)


def _description(v: str, scenario) -> str:
    try:
        return variant_description(v, scenario)
    except InputError:
        return ""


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


def histogram(runs: list[dict], base: str, var: str, path: Path, *,
              metric: str = "x1_peak_abs_m", title: str = "", subtitle: str = "",
              fmt: str = "png") -> Path:
    """The ``variants`` study's figure: left, the gain (``base`` / ``var`` of ``metric``) per
    run; right, the metric of both variants; both on log axes with log-spaced bins, counts of
    runs on the y axes. Runs in which either variant diverged are left out (counted in the
    footnote). Writes ``<stem of path>.<fmt>`` (png, pdf or svg) and returns it."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    check_format(fmt)
    study = VariantsStudy()
    pb = study._values(runs, base, metric)
    pa = study._values(runs, var, metric)
    ok = np.isfinite(pa) & np.isfinite(pb)
    pb, pa = pb[ok], pa[ok]
    gain = pb / np.maximum(pa, 1e-9)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.4), layout="constrained")
    edges = _log_bins(gain)
    ax[0].hist(gain, bins=edges, color="tab:green", edgecolor="white", lw=0.5)
    ax[0].axvline(1.0, color="k", ls="--", lw=0.8, label="gain 1: equal")
    lo, hi = min(edges[0], 0.8), max(edges[-1], 1.25)  # gain 1 always in view
    ax[0].set_xscale("log")
    ax[0].set_xlim(lo, hi)
    _log_ticks(ax[0].xaxis, lo, hi)
    ax[0].set_xlabel(f"gain = {base} {metric} / {var} {metric}\n(log scale; > 1: {var} lower)")
    ax[0].legend(fontsize=8, frameon=False)
    edges = _log_bins(np.concatenate([pb, pa]))
    for x, name, color in ((pb, base, "tab:red"), (pa, var, "tab:green")):
        ax[1].hist(x, bins=edges, histtype="stepfilled", alpha=0.35, color=color)
        ax[1].hist(x, bins=edges, histtype="step", lw=1.4, color=color, label=name)
    ax[1].set_xscale("log")
    ax[1].set_xlim(edges[0], edges[-1])
    _log_ticks(ax[1].xaxis, edges[0], edges[-1])
    ax[1].set_xlabel(f"{metric}\n(log scale)")
    ax[1].legend(fontsize=8, frameon=False)
    for a in ax:
        a.set_ylabel("runs")
        a.yaxis.set_major_locator(MaxNLocator(integer=True))
        a.grid(alpha=0.3, which="major")
        if not ok.any():
            a.text(0.5, 0.5, "no run without a diverged variant", transform=a.transAxes,
                   ha="center", va="center")
    head = title or f"Monte Carlo: {var} vs {base}"
    fig.suptitle("\n".join(x for x in (head, subtitle) if x), fontsize=10)
    fig.supxlabel(f"{len(runs)} perturbed plants, {int(ok.sum())} shown; "
                  f"{len(runs) - int(ok.sum())} with a diverged run of either variant left out",
                  fontsize=8, x=0.02, ha="left")
    return figures._save(fig, path, fmt)


# ============================================================================ rate
RATE_TESTS = ("hover", "disturbance")
ATT_AXES = ("roll", "pitch", "yaw")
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


class RateStudy:
    """A rate-controller design against C_exp (see the module docstring)."""

    name = "rate"

    def settings(self, args) -> dict:
        if not 0.5 <= args.hover_s <= 3600:
            raise InputError(f"--hover-s {args.hover_s}: allowed [0.5, 3600] s")
        ranges = {k: float(getattr(args, k)) for k in DEFAULT_RANGES}
        for k, v in ranges.items():
            if not 0.0 <= v < 1.0:
                raise InputError(f"--{k.replace('_', '-')} {v}: allowed [0, 1)")
        if not args.design:
            raise InputError("--design: required with --study rate (a state-space rate "
                             "controller design, e.g. config/rate/tiltquad_robust.yaml)")
        paths = (args.hover, args.disturbance)
        for p in paths:
            load_scenario(p)  # refuse a bad scenario before any run starts
        design = Path(args.design)
        sc = load_scenario(paths[0])  # the design must load for the scenario's airframe
        cfg = build_config(sc, sc.variants[0], {"rate_controller": {
            "type": "statespace", "statespace.design": str(design)}})
        make_rate_controller(cfg.rate_type, cfg.rate_params, 1.0 / cfg.rate_hz,
                             airframe=cfg.airframe)
        return {"design": str(design), "design_sha256": _sha(design),
                "scenarios": list(paths), "ranges": ranges, "hover_s": args.hover_s,
                "seed": int(args.seed), "lost_deg": args.lost_deg}

    def run_one(self, s: dict, index: int) -> dict:
        """One perturbed plant, both tests, both controllers."""
        rng = np.random.default_rng([s["seed"], index])
        scen = {t: load_scenario(p) for t, p in zip(RATE_TESTS, s["scenarios"], strict=True)}
        scen["hover"] = dataclasses.replace(scen["hover"],
                                            duration=min(s["hover_s"], scen["hover"].duration))
        nominal = build_config(scen["hover"], scen["hover"].variants[0]).airframe
        plant, draw = perturbed_plant(nominal, rng, s["ranges"])
        out: dict = {"index": index, "draw": draw}
        for t, sc in scen.items():
            sc = dataclasses.replace(sc, seed=int(rng.integers(0, 2**31 - 1)))
            lat = round(_latency(sc) * draw["gyro_delay_factor"], 3)
            for name, over in (("c_exp", {}),
                               ("design", {"rate_controller": {
                                   "type": "statespace", "statespace.design": s["design"]}})):
                overrides = {**over, "sensor_emulator": {"imu.latency": lat}}
                try:
                    tr = run_inprocess(sc, sc.variants[0], overrides, plant)
                    _, att = attitude_errors(tr, tr.stamp)
                    m = attitude_metrics(att)
                    peak = float(np.degrees(np.max(np.abs(att)))) if att.size else 0.0
                    far = float(np.max(np.abs(tr.position - tr.position[0])))
                    res = {a: m[a]["std_deg"] for a in ATT_AXES}
                    res["peak_deg"] = peak
                    if peak > s["lost_deg"] or far > 10.0:
                        res["unstable"] = (f"attitude error {peak:.0f} deg"
                                           if peak > s["lost_deg"]
                                           else f"position {far:.1f} m from the start")
                except InputError as exc:
                    res = {"unstable": f"stopped: {exc}"}
                except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
                    # a diverging state can also end in an overflow or a NaN refused elsewhere
                    res = {"unstable": f"stopped: {type(exc).__name__}: {exc}"}
                out.setdefault(t, {})[name] = res
        return out

    def summarize(self, runs: list[dict], s: dict | None = None) -> dict:
        """Stability shares, per test and axis the share of runs where the design's std is
        lower, the share where it is lower on every axis of both tests, and the exceptions."""
        n = len(runs)
        unstable = {v: [r["index"] for r in runs
                        if any("unstable" in r[t][v] for t in RATE_TESTS)]
                    for v in ("c_exp", "design")}
        better: dict = {}
        ratios: dict = {}
        all_better = []
        for r in runs:
            ok = True
            for t in RATE_TESTS:
                c, d = r[t]["c_exp"], r[t]["design"]
                for a in ATT_AXES:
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
                       "why": [f"{t}.{a}: design {r[t]['design'].get(a, float('nan')):.3f} deg "
                               f"vs C_exp {r[t]['c_exp'].get(a, float('nan')):.3f} deg"
                               if "unstable" not in r[t]["design"] else
                               f"{t}: design unstable ({r[t]['design']['unstable']})"
                               for t in RATE_TESTS for a in ATT_AXES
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

    def lines(self, summary: dict, s: dict) -> list[str]:
        out = [f"stable: C_exp {summary['stable_share']['c_exp']:.0%}, design "
               f"{summary['stable_share']['design']:.0%}"]
        for k, v in summary["share_design_better"].items():
            r = summary["std_ratio_design_over_c_exp"].get(k, {})
            out.append(f"  {k:18s} design better in {v:6.1%} of runs; std ratio median "
                       f"{r.get('median', float('nan')):.3f}, p95 "
                       f"{r.get('p95', float('nan')):.3f}")
        out.append(f"design better on every axis of both tests: "
                   f"{summary['share_design_better_everywhere']:.0%}; not better: "
                   f"{[nb['index'] for nb in summary['not_better']]}")
        return out

    def figure(self, runs: list[dict], s: dict, out: Path, fmt: str) -> Path:
        """Box plots of std(design) / std(C_exp) per test and axis (below 1: the design is
        better), one point per run."""
        import matplotlib.pyplot as plt

        r_ = s["ranges"]
        title = (f"{Path(s['design']).name} vs C_exp, {len(runs)} perturbed plants (inertia "
                 f"+-{r_['inertia']:.0%}, gyro delay +-{r_['gyro_delay']:.0%}, mode "
                 f"+-{r_['mode_hz']:.0%}, rotor tau +-{r_['rotor_tau']:.0%})")
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True, layout="constrained")
        for ax, t in zip(axes, RATE_TESTS, strict=True):
            data = [[r[t]["design"][a] / max(r[t]["c_exp"][a], 1e-12) for r in runs
                     if "unstable" not in r[t]["design"] and "unstable" not in r[t]["c_exp"]]
                    for a in ATT_AXES]
            ax.boxplot(data, tick_labels=list(ATT_AXES))
            rng = np.random.default_rng(0)
            for i, d in enumerate(data):
                ax.plot(i + 1 + rng.uniform(-0.12, 0.12, len(d)), d, ".", ms=3, alpha=0.5)
            ax.axhline(1.0, color="k", lw=0.8)
            ax.set_title(f"{t} test ({len(data[0])} runs)")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("std(attitude error): design / C_exp")
        fig.suptitle(title, fontsize=9)
        return figures._save(fig, out / "montecarlo_rate.png", fmt)


# ============================================================================ adaptation
ADAPTATION_VARIANTS = ("aibc", "aibc_fixed", "tlc_pid", "integral_lqr")
ADAPTATION_DURATION_S = 5.0
ADAPTATION_WINDOW_S = 4.0


def draw_adaptation(seed: int, index: int) -> dict:
    """The perturbation of run ``index``: mass and inertia scales, torque [N m]."""
    rng = np.random.default_rng([seed, index])
    return {"mass_scale": float(rng.uniform(0.75, 1.25)),
            "inertia_scale": rng.uniform(0.8, 1.2, 3).tolist(),
            "torque_nm": [float(rng.uniform(-0.15, 0.15)), float(rng.uniform(-0.15, 0.15)),
                          float(rng.uniform(-0.05, 0.05))]}


def scaled_airframe(af, mass_scale: float, inertia_scale):
    """The true vehicle: scaled mass and principal inertias (rotors unchanged)."""
    j = af.inertia * np.asarray(inertia_scale, float)[:, None] ** 0.5 \
        * np.asarray(inertia_scale, float)[None, :] ** 0.5
    return dataclasses.replace(af, mass=af.mass * mass_scale, inertia=j)


class AdaptationStudy:
    """What paper 003's adaptation buys (see the module docstring): from hover at 1 m the
    altitude reference steps to 1.5 m at 0.5 s, attitude references stay 0, a constant body
    torque (roll and pitch U(-0.15, 0.15) N m, yaw U(-0.05, 0.05) N m) acts from t = 0.
    Steady-state errors are the mean absolute errors in [4, 5] s of the altitude [m] and of
    the attitude |e| = sqrt(e_phi^2 + e_theta^2 + e_psi^2) [deg] of the true vehicle, and the
    integrals of the same errors over the whole run (IAE [m s], [deg s])."""

    name = "adaptation"

    def settings(self, args) -> dict:
        load_airframe(args.airframe)
        return {"airframe": str(args.airframe), "seed": int(args.seed),
                "variants": list(ADAPTATION_VARIANTS)}

    def run_one(self, s: dict, index: int) -> dict:
        d = draw_adaptation(s["seed"], index)
        af = load_airframe(s["airframe"])
        plant = scaled_airframe(af, d["mass_scale"], d["inertia_scale"])
        sc = scenario_from_dict({
            "duration_s": ADAPTATION_DURATION_S, "airframe": s["airframe"], "sensors": "ideal",
            "initial": {"position_m": [0.0, 0.0, 1.0]},
            "references": [{"t_s": 0.0, "altitude_m": 1.0}, {"t_s": 0.5, "altitude_m": 1.5}],
            "disturbances": [{"t_start_s": 0.0, "t_end_s": ADAPTATION_DURATION_S + 1.0,
                              "torque_nm": d["torque_nm"]}],
            "variants": list(s["variants"])}, "montecarlo adaptation")
        out = {"index": index, **d}
        for c in s["variants"]:
            tr = run_inprocess(sc, c, plant_airframe=plant)
            z, z_ref = tr.position[:, 2], tr.reference[:, 3]
            e = tr.euler - tr.reference[:, :3]
            m = tr.t >= ADAPTATION_WINDOW_S
            ez = float(np.mean(np.abs(z[m] - z_ref[m])))
            ea = float(np.mean(np.linalg.norm(e[m], axis=1)))
            dt = float(tr.t[1] - tr.t[0])
            iz = float(np.sum(np.abs(z - z_ref)) * dt)
            ia = float(np.sum(np.linalg.norm(e, axis=1)) * dt)
            ok = bool(np.all(np.isfinite(z)) and abs(z[-1]) < 100)
            out[c] = {"altitude_m": ez if ok else math.inf,
                      "attitude_deg": math.degrees(ea) if ok else math.inf,
                      "altitude_iae_m_s": iz if ok else math.inf,
                      "attitude_iae_deg_s": math.degrees(ia) if ok else math.inf}
        return out

    def summarize(self, runs: list[dict], s: dict) -> dict:
        """Per controller: share of runs with the smallest altitude / attitude / both errors
        and IAEs, median and 95th percentile of each error."""
        ctrls = tuple(s["variants"])
        res: dict = {"runs": len(runs)}

        def best(r: dict, c: str, key: str) -> bool:
            return all(r[c][key] < r[o][key] for o in ctrls if o != c)

        for c in ctrls:
            za = np.array([r[c]["altitude_m"] for r in runs])
            aa = np.array([r[c]["attitude_deg"] for r in runs])
            best_z = [best(r, c, "altitude_m") for r in runs]
            best_a = [best(r, c, "attitude_deg") for r in runs]
            res[c] = {"best_altitude_share": float(np.mean(best_z)),
                      "best_attitude_share": float(np.mean(best_a)),
                      "best_both_share": float(np.mean(np.logical_and(best_z, best_a))),
                      "altitude_median_m": float(np.median(za)),
                      "altitude_p95_m": float(np.percentile(za, 95)),
                      "attitude_median_deg": float(np.median(aa)),
                      "attitude_p95_deg": float(np.percentile(aa, 95)),
                      "best_altitude_iae_share": float(np.mean([best(r, c, "altitude_iae_m_s")
                                                                for r in runs])),
                      "best_attitude_iae_share": float(np.mean([best(r, c, "attitude_iae_deg_s")
                                                                for r in runs])),
                      "altitude_iae_median_m_s": float(np.median([r[c]["altitude_iae_m_s"]
                                                                  for r in runs])),
                      "attitude_iae_median_deg_s": float(np.median([r[c]["attitude_iae_deg_s"]
                                                                    for r in runs]))}
        return res

    def lines(self, summary: dict, s: dict) -> list[str]:
        out = [f"{summary['runs']} runs on {s['airframe']} (mass x U(0.75, 1.25), inertia x "
               "U(0.8, 1.2), constant torque): steady-state errors over t in [4, 5] s",
               f"  {'controller':22s} {'best alt':>8s} {'best att':>8s} {'alt med [m]':>11s} "
               f"{'alt p95':>8s} {'att med [deg]':>13s} {'att p95':>8s} {'best alt IAE':>12s} "
               f"{'best att IAE':>12s}"]
        for c in s["variants"]:
            r = summary[c]
            out.append(f"  {c:22s} {100 * r['best_altitude_share']:7.0f}% "
                       f"{100 * r['best_attitude_share']:7.0f}% {r['altitude_median_m']:11.4f} "
                       f"{r['altitude_p95_m']:8.4f} {r['attitude_median_deg']:13.3f} "
                       f"{r['attitude_p95_deg']:8.3f} {100 * r['best_altitude_iae_share']:11.0f}%"
                       f" {100 * r['best_attitude_iae_share']:11.0f}%")
        return out

    def figure(self, runs: list[dict], s: dict, out: Path, fmt: str) -> Path:
        """Box plots of the steady-state altitude and attitude errors per controller."""
        import matplotlib.pyplot as plt

        ctrls = list(s["variants"])
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), layout="constrained")
        for ax, key, unit in zip(axes, ("altitude_m", "attitude_deg"), ("m", "deg"),
                                 strict=True):
            data = [[r[c][key] for r in runs if math.isfinite(r[c][key])] for c in ctrls]
            ax.boxplot(data, tick_labels=ctrls)
            ax.set_yscale("log")
            ax.set_ylabel(f"steady-state |error| [{unit}]")
            ax.grid(alpha=0.3)
            ax.tick_params(axis="x", labelsize=7)
        fig.suptitle(f"paper 003's controllers on {len(runs)} perturbed {s['airframe']}s",
                     fontsize=9)
        return figures._save(fig, out / "montecarlo_adaptation.png", fmt)


#: name -> study
STUDIES = {s.name: s for s in (VariantsStudy(), RateStudy(), AdaptationStudy())}
#: the default scenarios of the studies that take one
DEFAULT_SCENARIO = str(CONFIG_DIR / "experiments" / "paper000_step.yaml")

__all__ = ["DEFAULT_RANGES", "DEFAULT_SCENARIO", "STUDIES", "AdaptationStudy", "RateStudy",
           "VariantsStudy", "histogram", "perturbed_airframe", "perturbed_plant",
           "trajectory_metrics"]
