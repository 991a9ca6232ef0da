"""``quad analyze BAG [BAG ...] [--out DIR] [--airframe NAME] [--step-time S] [--format F]``.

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

(``--format pdf|svg`` for those suffixes) and prints the tables of
:func:`quad_control.analysis.report.print_tables` (per setpoint change found in the bag's
``/control/position_setpoint``: the stepped and the held axes). Every bag is read and
analysed before anything is written:
a missing path, an unreadable file, a bag without a needed topic (``/sim/odom``,
``/motors/command``, ``/control/attitude_setpoint``) or one whose every message on such a
topic is refused stops with exit code 2 and an error naming the bag, the topic and the
reason, and the output folder is left untouched.

A damaged or incomplete bag that still holds usable data gives a result (exit 0) that says
exactly what it is made of, on stderr and in ``metrics.json`` (per bag ``warnings``, the
printed lines, and ``recovery``): the MCAP chunks skipped for a failed CRC or broken framing
(with their file offsets), the messages recovered of those the file should hold and the ones
lost per topic, the messages refused per topic with the reason (``/motors/command: 3 messages
refused: effort has 3 entries, airframe has 4``, non-finite values, non-unit quaternions,
undecodable CDR), the gaps in the control ticks, and the missing optional topics. Without
``/control/position_setpoint`` the step metrics are omitted (``omitted_metrics``) instead of
being computed against a made-up setpoint.

Bags of paper 003's graph (they hold ``/control/attitude_altitude_reference``, the reference
the ``attitude_altitude_controller`` tracked, and no ``/control/attitude_setpoint``; recorded
by ``quad paper003 experiment --pipeline`` or ``ros2 bag record`` of ``/sim/odom``,
``/control/wrench_demand``, ``/motors/command`` and that topic) get paper 003's metrics: per
reference step found in the bag the 2 % settling time and overshoot of the stepped axis (Table
2), or without a step the hover ranges max |error| after ``--hover-from`` (default 1 s) and
the error std per axis (Figs. 9-10); ``metrics.json`` (``kind: paper003``), the table (per bag
folder name, one row per controller when the folders are named after them, the paper's
figures in brackets) and ``attitude_altitude.png``. ``--airframe`` defaults to ``xpro`` for
them. Paper-003 and cascade bags are not mixed in one call.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from quad_control.analysis.bag import BagRun, analyse_bag
from quad_control.analysis.report import FORMATS, print_tables, write_bag_report
from quad_control.attitude_altitude.cli import LABELS, fmt_time, plot_runs
from quad_control.attitude_altitude.experiment import (
    AXIS_NAMES,
    PAPER_HOVER,
    PAPER_TABLE2,
    bag_trajectory,
    reference_steps,
    run_metrics,
)
from quad_control.bag import open_bag
from quad_control.config import load_airframe
from quad_control.loop.stages_attalt import REFERENCE_TOPIC
from quad_sim.validation import InputError


def add_subcommands(sub: Any) -> argparse.ArgumentParser:
    """Register ``analyze`` on the ``quad`` sub-parsers object."""
    p = sub.add_parser("analyze", help="metrics.json, table and figures from bags",
                       description="Metrics (JSON and a table) and figures from rosbag2 bags.")
    p.add_argument("bags", nargs="+", metavar="BAG",
                   help="bag folder, metadata.yaml, .mcap or .db3 (several: overlaid)")
    p.add_argument("--out", default="out/analyze", metavar="DIR",
                   help="output folder (default out/analyze)")
    p.add_argument("--airframe", default=None,
                   help="airframe name or file for T_max (default x500; xpro for paper-003 "
                        "bags)")
    p.add_argument("--step-time", type=float, default=None,
                   help="time of the step [s] (default: first change of "
                        "/control/position_setpoint)")
    p.add_argument("--hover-from", type=float, default=1.0, metavar="S",
                   help="paper-003 bags without a reference step: hover ranges after S "
                        "seconds (default 1)")
    p.add_argument("--title", default="", help="figure title (default: none)")
    p.add_argument("--format", default="png", choices=FORMATS, dest="fmt",
                   help="file format of the figures (default png)")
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
    runs = []
    for p, n in zip(ps, names, strict=True):
        try:
            runs.append(analyse_bag(p, thrust_max, n, step_time))
        except InputError:
            raise
        except Exception as exc:  # last line of defence: name the bag, no traceback
            raise InputError(f"bag {p}: cannot be analysed ({type(exc).__name__}: {exc}); "
                             f"`quad bag info {p}` shows what the bag holds") from None
    return runs


def _is_attalt(path: str | Path) -> bool:
    """True for a bag of paper 003's graph (see the module docstring)."""
    try:
        with open_bag(path) as bag:
            return (REFERENCE_TOPIC in bag.topics
                    and "/control/attitude_setpoint" not in bag.topics)
    except Exception:  # unreadable: the cascade path reports it, naming the bag
        return False


def run_attalt(args: argparse.Namespace) -> int:
    """``quad analyze`` of paper-003 bags (see the module docstring)."""
    af = args.airframe or "xpro"
    load_airframe(af)
    if not math.isfinite(args.hover_from) or args.hover_from < 0:
        raise InputError(f"--hover-from: {args.hover_from}, allowed a time >= 0 s")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    paths = [Path(p) for p in args.bags]
    runs, res, stepped = {}, {}, {}
    for p, label in zip(paths, _labels(paths), strict=True):
        try:
            tr, warnings, counts = bag_trajectory(p, af, label)
        except InputError:
            raise
        except Exception as exc:  # last line of defence: name the bag, no traceback
            raise InputError(f"bag {p}: cannot be analysed ({type(exc).__name__}: {exc}); "
                             f"`quad bag info {p}` shows what the bag holds") from None
        steps = reference_steps(tr)
        kind = "step" if steps else "hover"
        m = run_metrics(tr, steps, kind, args.hover_from)
        if kind == "hover" and tr.t[-1] < args.hover_from:
            raise InputError(f"bag {p}: no reference step and no tick after --hover-from "
                             f"{args.hover_from} s (the run ends at {tr.t[-1]:.3f} s)")
        m.update(metrics=kind, control_ticks=int(tr.t.size), messages=counts,
                 warnings=warnings)
        runs[label], res[label], stepped[label] = tr, m, {s[1] for s in steps}
        for w in warnings:
            print(f"[quad analyze] warning: {label}: {w}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(
        {"kind": "paper003", "airframe": af, "bags": res,
         "paper_table2_s": PAPER_TABLE2, "paper_hover_range_deg": PAPER_HOVER},
        indent=2, default=float))
    axes = sorted(set().union(*stepped.values())) or [0, 1, 2]
    only = {c: (stepped[c] or {0, 1, 2}) for c in runs}
    fig = out / f"attitude_altitude.{getattr(args, 'fmt', 'png')}"
    plot_runs(runs, axes, fig, args.title, only)
    rows: dict[str, dict] = {}  # controller (bag folder name without #k) -> axis -> metrics
    for label, m in res.items():
        if m["metrics"] == "step":
            row = rows.setdefault(label.split("#")[0], {})
            for a in AXIS_NAMES:
                if a in m and a not in row:
                    row[a] = m[a]
    if rows:
        print(f"2 % settling time [s] of the reference steps in the bags, airframe {af}; "
              "(paper 003 Table 2); overshoot [%]")
        print(f"  {'bags':22s} " + " | ".join(f"{a:>18s}" for a in AXIS_NAMES))
        for c, row in rows.items():
            paper = PAPER_TABLE2.get(c)
            cells = []
            for k, a in enumerate(AXIS_NAMES):
                r = row.get(a)
                if r is None:
                    cells.append(f"{'-':>18s}")
                    continue
                cell = fmt_time(r["settling_time_s"]) + (f" ({paper[k]})" if paper else "")
                cells.append(f"{cell:>12s} {r['overshoot_pct']:4.0f}%")
            print(f"  {LABELS.get(c, c):22s} " + " | ".join(cells))
    hover = [lab for lab, m in res.items() if m["metrics"] == "hover"]
    if hover:
        print(f"hover: largest |error| after {args.hover_from} s, roll / pitch / yaw [deg], "
              "altitude [m] (paper 003 Section 5.2: roll/pitch range); error std")
        for lab in hover:
            m = res[lab]
            paper = PAPER_HOVER.get(lab.split("#")[0])
            rng = " / ".join(f"{m[a]['range_true']:.2f}" for a in AXIS_NAMES)
            std = " / ".join(f"{m[a]['std_true']:.3f}" for a in AXIS_NAMES)
            print(f"  {LABELS.get(lab.split('#')[0], lab):22s} +-{rng}"
                  + (f" (paper +-{paper} deg)" if paper is not None else "") + f"; std {std}")
    print(f"[quad analyze] report: {out / 'metrics.json'} and {fig.name}")
    return 0


def run(args: argparse.Namespace) -> int:
    """``quad analyze``: 0 on success; InputError (exit 2 via ``quad``) on bad input."""
    kinds = [_is_attalt(p) for p in args.bags]
    if any(kinds):
        if not all(kinds):
            a = [b for b, k in zip(args.bags, kinds, strict=True) if k]
            c = [b for b, k in zip(args.bags, kinds, strict=True) if not k]
            raise InputError(f"bags {', '.join(map(str, a))} are paper-003 runs "
                             f"(/control/attitude_altitude_reference), {', '.join(map(str, c))}"
                             " are not: analyse each kind in its own `quad analyze`")
        return run_attalt(args)
    args.airframe = args.airframe or "x500"
    airframe = load_airframe(args.airframe)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    try:
        runs = analyse_bags(args.bags, airframe.thrust_max, args.step_time)
    except InputError as exc:
        if "/control/attitude_setpoint missing" in str(exc) and "/control/wrench_demand" in str(
                exc):
            raise InputError(f"{exc} (a bag of paper 003's graph is analysed against "
                             "/control/attitude_altitude_reference instead)") from None
        raise
    for r in runs:
        for w in r.warnings:
            print(f"[quad analyze] warning: {r.label}: {w}", file=sys.stderr)
    metrics = write_bag_report(out, runs, args.title, {"airframe": args.airframe},
                               fmt=getattr(args, "fmt", "png"), airframe=airframe)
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
