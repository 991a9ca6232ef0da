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

Bags of either controller stack work, one by one or mixed: a bag of an attitude/altitude
controller (it holds ``/control/attitude_altitude_reference``, the reference the
``attitude_altitude_controller`` tracked, and no ``/control/attitude_setpoint``) gets paper
003's metrics under ``reference`` (per reference step found in the bag the 2 % settling time
and overshoot of the stepped axis, Table 2, or without a step the hover ranges max |error|
after ``--hover-from`` (default 1 s) and the error std per axis, Figs. 9-10), paper 003's table
(one row per bag folder name; the paper's figures in brackets for folders named after its
controllers) and ``attitude_altitude.png``. ``--airframe`` defaults to ``xpro`` for those bags
and ``x500`` for the others.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from quad_control.analysis.bag import analyse_bag
from quad_control.analysis.metrics import reference_steps
from quad_control.analysis.report import FORMATS, print_tables, write_bag_report
from quad_control.analysis.run import Run
from quad_control.bag import open_bag
from quad_control.config import load_airframe
from quad_control.loop.variants import VARIANTS
from quad_control.tools.reproduce import LABELS, PAPER003_HOVER, PAPER003_TABLE2
from quad_control.topics import ATTALT_REFERENCE, ATTITUDE_SETPOINT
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
                 labels: list[str] | None = None) -> list[Run]:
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


def _description(label: str) -> str:
    """A built-in variant's description for a bag named after it ('' for any other name)."""
    name = label.split("#")[0]
    return VARIANTS[name].description if name in VARIANTS else ""


def _is_attalt(path: str | Path) -> bool:
    """True for a bag of an attitude/altitude controller (see the module docstring)."""
    try:
        with open_bag(path) as bag:
            return (ATTALT_REFERENCE in bag.topics
                    and ATTITUDE_SETPOINT not in bag.topics)
    except Exception:  # unreadable: the analysis reports it, naming the bag
        return False


def run(args: argparse.Namespace) -> int:
    """``quad analyze``: 0 on success; InputError (exit 2 via ``quad``) on bad input."""
    if not math.isfinite(args.hover_from) or args.hover_from < 0:
        raise InputError(f"--hover-from: {args.hover_from}, allowed a time >= 0 s")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    paths = [Path(p) for p in args.bags]
    names = _labels(paths)
    airframes = {p: args.airframe or ("xpro" if _is_attalt(p) else "x500") for p in paths}
    runs = []
    for p, n in zip(paths, names, strict=True):
        runs += analyse_bags([p], load_airframe(airframes[p]).thrust_max, args.step_time, [n])
    for r in runs:
        tr = r.trajectory
        if tr.has_reference and not reference_steps(tr.t, tr.reference) \
                and tr.t[-1] < args.hover_from:
            raise InputError(f"bag {r.path}: no tick after --hover-from {args.hover_from} s "
                             f"(the run ends at {tr.t[-1]:.3f} s)")
        for w in r.warnings:
            print(f"[quad analyze] warning: {r.label}: {w}", file=sys.stderr)
    shown = sorted(set(airframes.values()))
    metrics = write_bag_report(out, runs, args.title,
                               {"airframe": shown[0] if len(shown) == 1 else shown},
                               fmt=getattr(args, "fmt", "png"),
                               airframe=shown[0] if len(shown) == 1 else None,
                               hover_from=args.hover_from,
                               descriptions={r.label: _description(r.label) for r in runs})
    print_tables(metrics, hover_from=args.hover_from, labels=LABELS,
                 paper={"table2": PAPER003_TABLE2, "hover": PAPER003_HOVER})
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
