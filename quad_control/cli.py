"""``quad``: the project's command line. Each tool module registers its own sub-commands."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from quad_sim.validation import InputError

# Modules that provide add_subcommands(subparsers); a missing optional one is skipped.
_TOOLS = (
    "quad_control.tools.experiment",
    "quad_control.bench.cli",
    "quad_control.bench.probe",
    "quad_control.tools.analyze",
    "quad_control.bag.cli",
    "quad_control.aw.cli",
    "quad_control.tools.montecarlo",
    "quad_control.tools.identify",
    "quad_control.tools.fit_model",
    "quad_control.tools.synth_rate",
    "quad_control.tools.synth_pid",
    "quad_control.tools.reproduce",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quad", description="quad_control tools")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in _TOOLS:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        mod.add_subcommands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()
        return code
    except InputError as exc:
        print(f"quad {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (`quad bag info --json | head`): no traceback; the rest of
        # the output goes nowhere (Python's documented idiom, exit code 1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
