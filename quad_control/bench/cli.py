"""``quad bench``: benchmarks that print figures (never timed tests).

``--inprocess`` (default): the in-process closed loop against the physics alone and, when it
is installed, RotorPy (:mod:`quad_control.bench.inprocess`); ``--pipeline``: the five node
processes against the bare ring, at two rate cases (:mod:`quad_control.bench.pipeline`);
``--soak [--minutes N]``: a long realtime flight, figures per window
(:mod:`quad_control.bench.soak`). The AW
structure comparison is ``python -m quad_control.bench.aw_structure`` (needs cvxopt).
"""

from __future__ import annotations

import argparse

from quad_control.bench import pipeline, soak
from quad_control.bench.inprocess import bench_inprocess, print_inprocess
from quad_control.config import CONFIG_DIR


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks that print figures (not timed tests)")
    p.add_argument("--inprocess", action="store_true", help="in-process closed loop")
    p.add_argument("--pipeline", action="store_true", help="ROS pipeline (five node processes)")
    p.add_argument("--ident", action="store_true",
                   help="quad identify on three 120 s experiments and quad fit-model on the FRF "
                        "(quad_control.bench.ident)")
    p.add_argument("--ident-experiment", default=None, metavar="FILE",
                   help="--ident: the identification experiment (default "
                        "config/experiments/paper001_ident.yaml, the x500)")
    p.add_argument("--robust", action="store_true",
                   help="robust rate synthesis times and tick cost (quad_control.bench.robust)")
    p.add_argument("--scenario", default=str(CONFIG_DIR / "experiments" / "paper000_step.yaml"),
                   help="scenario file to run (default: the paper-000 step)")
    p.add_argument("--repeat", type=int, default=3,
                   help="runs per measurement; the fastest is reported (default 3)")
    p.add_argument("--ring-cycles", type=int, default=3000,
                   help="--pipeline: timed cycles of the bare ring (after 500 warm-up ones)")
    soak.add_arguments(p)  # --soak [--minutes N] [--soak-keep DIR]
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if getattr(args, "soak", False):
        return soak.run(args)
    if not (args.inprocess or args.pipeline or args.ident or getattr(args, "robust", False)):
        args.inprocess = True
    if args.inprocess:
        print_inprocess(bench_inprocess(args.scenario, args.repeat, rotorpy=True), args.repeat)
    if args.pipeline:
        pipeline.run(args)
    if args.ident:
        from quad_control.bench import ident  # (when the command runs: CLI start-up time)

        ident.run(argparse.Namespace(bag=None, pipeline=False, repeat=args.repeat,
                                     experiment=getattr(args, "ident_experiment", None)))
    if getattr(args, "robust", False):
        from quad_control.bench import robust  # (when the command runs: CLI start-up time)

        robust.run(argparse.Namespace(airframes="x500,tiltquad", no_dk=False, ticks=20000))
    return 0
