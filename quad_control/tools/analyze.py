"""``quad analyze BAG [BAG ...] [--out DIR] [--airframe NAME] [--step-time S]``: reports from bags.

From bags alone (recorded by ``quad experiment``, the ``bag_recorder`` node or
``ros2 bag record`` of the pipeline topics) it writes to ``DIR`` (default ``out/analyze``):

- ``metrics.json``: per bag (key = label = the bag folder name) the keys of
  :func:`quad_control.analysis.metrics.experiment_metrics` (per axis x1, x2, x3, yaw: rise
  time, 2 % settling time, overshoot, peak error, steady-state error; cross-axis peak,
  saturation fraction) plus ``attitude_error`` (RMS, std, peak per roll/pitch/yaw [deg]) and
  ``messages`` (count per topic);
- ``position_yaw.png`` (bags overlaid with a legend, setpoint dotted; paper 000 Figs. 3-5, 7),
  ``thrusts_<label>.png`` (rotor commands / T_max of ``--airframe``; Fig. 6),
  ``attitude_error.png`` (roll/pitch/yaw error vs. ``/control/attitude_setpoint``; paper 001
  Figs. 14-15);

and prints the metrics table. Every bag is read and analysed before anything is written:
a missing path, a corrupt file or a bag without a needed topic stops with exit code 2 and an
error naming it, and the output folder is left untouched.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from quad_control.analysis.bag import BagRun, analyse_bag, bag_metrics, plot_attitude_errors
from quad_control.analysis.figures import plot_runs
from quad_control.validation import InputError


def add_subcommands(sub: Any) -> argparse.ArgumentParser:
    """Register ``analyze`` on the ``quad`` sub-parsers object."""
    p = sub.add_parser("analyze", help="metrics.json, table and figures from bags",
                       description="Metrics (JSON and a table) and figures from rosbag2 bags.")
    p.add_argument("bags", nargs="+", metavar="BAG",
                   help="bag folder, metadata.yaml, .mcap or .db3 (several: overlaid)")
    p.add_argument("--out", default="out/analyze", help="output folder (default out/analyze)")
    p.add_argument("--airframe", default="x500",
                   help="airframe name or file for T_max (default x500)")
    p.add_argument("--step-time", type=float, default=None,
                   help="time of the step [s] (default: first change of "
                        "/control/position_setpoint)")
    p.add_argument("--title", default="", help="figure title")
    p.set_defaults(func=run)
    return p


def _labels(paths: list[Path]) -> list[str]:
    """Bag folder names, made unique with ``#2``, ``#3`` ... suffixes."""
    out: list[str] = []
    for p in paths:
        base = p.parent.name if p.is_file() else p.name
        label, k = base, 2
        while label in out:
            label, k = f"{base}#{k}", k + 1
        out.append(label)
    return out


def analyse_bags(paths: list[str | Path], thrust_max: Any, step_time: float | None = None,
                 labels: list[str] | None = None) -> list[BagRun]:
    """Analyse every bag (all inputs validated before any output is written)."""
    ps = [Path(p) for p in paths]
    names = labels or _labels(ps)
    return [analyse_bag(p, thrust_max, n, step_time) for p, n in zip(ps, names, strict=True)]


def write_bag_report(out: Path, runs: list[BagRun], title: str = "",
                     extra: dict | None = None) -> dict:
    """``metrics.json`` and the figures of :mod:`quad_control.tools.analyze` for ``runs``."""
    out.mkdir(parents=True, exist_ok=True)
    metrics: dict[str, Any] = {
        "bags": {r.label: str(r.path) for r in runs},
        "step_time_s": runs[0].trajectory.step_time,
        "variants": {r.label: bag_metrics(r) for r in runs},
    }
    if extra:
        metrics.update(extra)
    figs = plot_runs(out, [(r.label, r.trajectory) for r in runs], title)
    figs.append(plot_attitude_errors(runs, out / "attitude_error.png", title=title))
    metrics["figures"] = [f.name for f in figs]
    with (out / "metrics.json").open("w") as fh:
        json.dump(metrics, fh, indent=2)
    return metrics


def _fmt(v: Any, width: int) -> str:
    if isinstance(v, float):
        return f"{v:>{width}.3f}"
    return f"{'-' if v is None else v!s:>{width}}"


def print_axis_table(metrics: dict, file: Any = None) -> None:
    """Per-axis rise/settling/overshoot/steady-state and attitude-error RMS/std per bag."""
    file = file or sys.stdout
    print(f"{'run':<14}{'axis':>6}{'rise [s]':>11}{'settle [s]':>12}{'overshoot %':>13}"
          f"{'ss error':>11}{'peak err':>11}", file=file)
    for name, m in metrics["variants"].items():
        for a, ax in m["axes"].items():
            print(f"{name:<14}{a:>6}" + _fmt(ax["rise_time_s"], 11)
                  + _fmt(ax["settling_time_s"], 12) + _fmt(ax["overshoot_pct"], 13)
                  + _fmt(ax["steady_state_error"], 11) + _fmt(ax["peak_abs_error"], 11),
                  file=file)
    print(f"{'run':<14}{'att. error':>12}{'rms [deg]':>11}{'std [deg]':>11}{'peak [deg]':>12}"
          f"{'cross-axis [m]':>16}{'saturated':>11}", file=file)
    for name, m in metrics["variants"].items():
        for a, e in m["attitude_error"].items():
            print(f"{name:<14}{a:>12}" + _fmt(e["rms_deg"], 11) + _fmt(e["std_deg"], 11)
                  + _fmt(e["peak_abs_deg"], 12) + _fmt(m["cross_axis_peak_m"], 16)
                  + _fmt(m["saturation_fraction"], 11), file=file)


def print_tables(metrics: dict, file: Any = None) -> None:
    """The headline table of ``quad experiment`` and the per-axis table."""
    file = file or sys.stdout
    from quad_control.tools.experiment import print_table

    print_table(metrics, file=file)
    print(file=file)
    print_axis_table(metrics, file=file)


def run(args: argparse.Namespace) -> int:
    """``quad analyze``: 0 on success; InputError (exit 2 via ``quad``) on bad input."""
    from quad_sim.airframe import load_airframe

    airframe = load_airframe(args.airframe)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    runs = analyse_bags(args.bags, airframe.thrust_max, args.step_time)
    for r in runs:
        for w in r.warnings:
            print(f"[quad analyze] warning: {r.label}: {w}", file=sys.stderr)
    metrics = write_bag_report(out, runs, args.title, {"airframe": args.airframe})
    print_tables(metrics)
    print(f"[quad analyze] report: {out / 'metrics.json'} and {', '.join(metrics['figures'])}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Standalone entry (``python -m quad_control.tools.analyze BAG ...``)."""
    parser = argparse.ArgumentParser(prog="quad")
    add_subcommands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["analyze", *(sys.argv[1:] if argv is None else argv)])
    try:
        return run(args)
    except InputError as exc:
        print(f"quad analyze: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
