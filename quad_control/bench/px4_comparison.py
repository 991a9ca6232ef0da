"""PX4 fidelity comparison: every mixer with every attitude law, through the
five-node ROS pipeline, on the paper-000 step and the 150 deg yaw step; analysed from the bags.

    .venv/bin/python -m quad_control.bench.px4_comparison --out out/px4_comparison

For each scenario (``config/experiments/paper000_step.yaml``, ``paper000_yaw150.yaml``), each
mixer (:data:`MIXERS`) and each attitude law (:data:`LAWS`) it runs the ``baseline`` variant
with the mixer of :data:`MIXERS` (node parameters ``mixer.method`` and its options) and
``cascade_controller.attitude_law`` overridden
(lockstep, so every run is reproducible), records a bag (MCAP) to ``<out>/bags/<scenario>/
<mixer>__<law>/``, and reads the bag back (:func:`quad_control.analysis.bag.analyse_bag`). It
writes ``<out>/px4_comparison.md`` (one table per scenario), ``<out>/px4_comparison.json`` (the
same numbers) and one figure, ``<out>/px4_comparison.png`` (x2 of the step and the yaw of the
150 deg step, every combination). About 20 s of wall time per run (20 runs).

Columns: overshoot [%] and 2 % settling time [s] of the stepped axis (x2 for the step, yaw for
the yaw step; "-" when it never settles), peak tilt [deg] (angle of the body z axis from
vertical), peak cross-axis excursion [m] (x1 and x3 for the step; the horizontal drift from the
hover point for the yaw step), the fraction of control ticks with a rotor at a bound [%], and the
peak |body-rate setpoint| [deg/s] (from ``/control/rate_setpoint`` when recorded).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from quad_control.analysis.bag import analyse_bag
from quad_control.config import load_airframe
from quad_control.loop.scenario import load_scenario
from quad_control.ros.pipeline import run_pipeline
from quad_control.topics import RATE_SETPOINT
from quad_sim.rotation import quat_to_rot

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = {
    "paper000_step": ROOT / "config/experiments/paper000_step.yaml",
    "paper000_yaw150": ROOT / "config/experiments/paper000_yaw150.yaml",
}
#: label -> (the mixer's node parameters, what it is); every one on the airframe's effectiveness
MIXERS = {
    "inverse": ({"method": "inverse"}, "saturated inverse, paper 000 (16) (baseline)"),
    "thrust_raising": ({"method": "thrust_raising"},
                       "thrust-raising desaturation (the paper-000 sequential_mixer variant)"),
    **{f"desat_airmode{k}": ({"method": "sequential_desaturation",
                              "sequential_desaturation.airmode": k},
                             f"PX4 sequential desaturation, MC_AIRMODE {k}") for k in (0, 1, 2)},
}
LAWS = {
    "paper000": "paper 000 (7)",
    "px4": "PX4 AttitudeControl (yaw weight 0.4, 220/220/200 deg/s)",
}


def _settling(t, err, band, t0) -> float | None:
    after = t >= t0
    out = np.abs(err) > band
    idx = np.nonzero(after & out)[0]
    if idx.size == 0:
        return 0.0
    if idx[-1] == t.size - 1:
        return None  # still outside at the end
    return float(t[idx[-1] + 1] - t0)


def _overshoot(y, y0, y1) -> float:
    amp = y1 - y0
    if amp == 0:
        return 0.0
    return max(0.0, float(np.max((y - y1) * np.sign(amp))) / abs(amp) * 100.0)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def run_metrics(run, scenario_name: str, rate_peak: float | None) -> dict:
    tr = run.trajectory
    t, t0 = tr.t, tr.step_time
    tilt = np.degrees([math.acos(max(-1.0, min(1.0, quat_to_rot(q)[2, 2])))
                       for q in tr.quaternion])
    m = {"peak_tilt_deg": float(np.max(tilt)),
         "saturated_pct": float(np.mean(tr.saturated) * 100.0),
         "peak_rate_sp_deg_s": rate_peak}
    if scenario_name == "paper000_yaw150":
        yaw = np.degrees(np.unwrap(tr.yaw))
        ysp = np.degrees(np.unwrap(tr.yaw_sp))
        y0, y1 = float(ysp[0]), float(ysp[-1])
        m["axis"] = "yaw"
        m["overshoot_pct"] = _overshoot(yaw[t >= t0], y0, y1)
        m["settling_s"] = _settling(t, yaw - ysp, 0.02 * abs(y1 - y0), t0)
        m["cross_peak_m"] = float(np.max(np.linalg.norm(tr.position[:, :2]
                                                         - tr.position_sp[:, :2], axis=1)))
    else:
        y, ysp = tr.position[:, 1], tr.position_sp[:, 1]
        y0, y1 = float(ysp[0]), float(ysp[-1])
        m["axis"] = "x2"
        m["overshoot_pct"] = _overshoot(y[t >= t0], y0, y1)
        m["settling_s"] = _settling(t, y - ysp, 0.02 * abs(y1 - y0), t0)
        m["cross_peak_m"] = float(np.max(np.abs(tr.position[:, [0, 2]]
                                                - tr.position_sp[:, [0, 2]])[t >= t0, 0]))
        m["x3_overshoot_pct"] = _overshoot(tr.position[t >= t0, 2], float(tr.position_sp[0, 2]),
                                           float(tr.position_sp[-1, 2]))
    return m


def _rate_peak(bag: Path) -> float | None:
    """Peak |omega^d| over the three axes [deg/s] from ``/control/rate_setpoint``."""
    from quad_control.analysis.bag import load_bag  # (when the command runs: CLI start-up time)

    b = load_bag(bag, optional=(RATE_SETPOINT,))
    msgs = b.topics.get(RATE_SETPOINT) or []
    if not msgs:
        return None
    peak = max(max(abs(m.twist.angular.x), abs(m.twist.angular.y), abs(m.twist.angular.z))
               for m in msgs)
    return float(np.degrees(peak))


def _fmt(v, nd=2) -> str:
    if v is None:
        return "-"
    return f"{v:.{nd}f}"


def markdown(results: dict) -> str:
    lines = ["# PX4 fidelity comparison: mixers x attitude laws (ROS pipeline, from bags)", "",
             "Generated by `python -m quad_control.bench.px4_comparison`; lockstep, x500, "
             "the `baseline` variant with the mixer (`mixer.method`, "
             "`sequential_desaturation.airmode`) and `cascade_controller.attitude_law` "
             "overridden.", ""]
    for scen, rows in results.items():
        axis = next(iter(rows.values()))["axis"]
        cross = "x1 peak [m]" if axis == "x2" else "xy drift [m]"
        lines += [f"## {scen}", "",
                  f"| mixer | attitude law | {axis} overshoot [%] | {axis} settling [s] | "
                  f"peak tilt [deg] | {cross} | saturated [%] | peak rate sp [deg/s] |",
                  "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for key, m in rows.items():
            mixer, law = key.split("__")
            lines.append(f"| {mixer} | {law} | {_fmt(m['overshoot_pct'], 1)} | "
                         f"{_fmt(m['settling_s'])} | {_fmt(m['peak_tilt_deg'], 1)} | "
                         f"{_fmt(m['cross_peak_m'], 3)} | {_fmt(m['saturated_pct'], 1)} | "
                         f"{_fmt(m['peak_rate_sp_deg_s'], 0)} |")
        lines.append("")
    return "\n".join(lines)


def figure(runs: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 8), sharex=True)
    colors = dict(zip(MIXERS, ("k", "tab:blue", "tab:orange", "tab:green", "tab:red"),
                      strict=True))
    styles = {"paper000": "-", "px4": "--"}
    for ax, (scen, ylabel) in zip(axes, (("paper000_step", "x2 [m]"),
                                         ("paper000_yaw150", "yaw [deg]")), strict=True):
        for key, tr in runs.get(scen, {}).items():
            mixer, law = key.split("__")
            y = tr.position[:, 1] if scen == "paper000_step" else np.degrees(np.unwrap(tr.yaw))
            ax.plot(tr.t, y, color=colors[mixer], ls=styles[law], lw=1.2,
                    label=f"{mixer}, {law}")
        if runs.get(scen):
            tr = next(iter(runs[scen].values()))
            sp = (tr.position_sp[:, 1] if scen == "paper000_step"
                  else np.degrees(np.unwrap(tr.yaw_sp)))
            ax.plot(tr.t, sp, color="0.6", lw=0.8, ls=":", label="setpoint")
        ax.set_ylabel(ylabel)
        ax.set_title(scen)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    for ax in axes:  # one legend, on the first panel that has lines
        if ax.get_legend_handles_labels()[0]:
            ax.legend(ncol=2, fontsize=7, loc="lower right")
            break
    fig.suptitle("Mixers (colour) x attitude laws (solid: paper000, dashed: px4), "
                 "ROS pipeline, from bags")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out/px4_comparison"))
    ap.add_argument("--mixer", action="append", choices=sorted(MIXERS),
                    help="only these mixers (repeatable; default all)")
    ap.add_argument("--law", action="append", choices=sorted(LAWS),
                    help="only these attitude laws (repeatable; default both)")
    ap.add_argument("--scenario", action="append", choices=sorted(SCENARIOS))
    a = ap.parse_args(argv)
    out: Path = a.out
    if (out / "bags").exists():
        shutil.rmtree(out / "bags")
    out.mkdir(parents=True, exist_ok=True)
    results: dict = {}
    trajectories: dict = {}
    for scen in a.scenario or list(SCENARIOS):
        sc = load_scenario(SCENARIOS[scen])
        tmax = load_airframe(sc.airframe).thrust_max
        results[scen], trajectories[scen] = {}, {}
        for mixer in a.mixer or list(MIXERS):
            for law in a.law or list(LAWS):
                key = f"{mixer}__{law}"
                bag = out / "bags" / scen / key
                bag.parent.mkdir(parents=True, exist_ok=True)
                t0 = time.monotonic()
                run_pipeline(sc, "baseline",
                             overrides={"mixer": dict(MIXERS[mixer][0]),
                                        "cascade_controller": {"attitude_law": law}},
                             bag=bag, progress=False, log_dir=out / "logs" / scen / key)
                r = analyse_bag(bag, tmax, label=key)
                results[scen][key] = run_metrics(r, scen, _rate_peak(bag))
                trajectories[scen][key] = r.trajectory
                print(f"{scen} {key}: {time.monotonic() - t0:.1f} s", file=sys.stderr)
    (out / "px4_comparison.json").write_text(json.dumps(results, indent=2))
    md = markdown(results)
    (out / "px4_comparison.md").write_text(md + "\n")
    fig = figure(trajectories, out / "px4_comparison.png")
    print(md)
    print(f"figure: {fig}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
