"""``bag`` sub-commands for the ``quad`` CLI: ``quad bag info BAG [--json]``.

The ``quad`` entry point calls :func:`add_subcommands` with its sub-parsers object; every
registered parser sets ``func`` (called with the parsed namespace, returns an exit code).
:func:`main` runs the ``bag`` commands on their own (tests, ``python -m``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from quad_sim.validation import InputError

from .info import bag_info, format_info


def _cmd_info(args: argparse.Namespace) -> int:
    """Print the summary of one bag; 0 on success, 2 on a refused/unreadable bag."""
    try:
        info = bag_info(args.bag, recover=not args.no_recover)
    except InputError as exc:
        print(f"quad bag info: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(format_info(info))
    return 0


def add_subcommands(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``bag`` (with ``bag info``) on an ``argparse`` sub-parsers object."""
    bag = subparsers.add_parser("bag", help="inspect rosbag2 bags",
                                description="Inspect rosbag2 bags (MCAP or sqlite3).")
    bag_sub = bag.add_subparsers(dest="bag_command", metavar="COMMAND")
    bag_sub.required = True
    info = bag_sub.add_parser(
        "info", help="topics, types, counts, duration, storage, metadata version",
        description="Summarize a rosbag2 bag folder or a .mcap/.db3 file.",
    )
    info.add_argument("bag", metavar="BAG", help="bag folder, metadata.yaml, .mcap or .db3")
    info.add_argument("--json", action="store_true", help="print JSON instead of text")
    info.add_argument("--no-recover", action="store_true",
                      help="refuse MCAP files without footer instead of recovering them")
    info.set_defaults(func=_cmd_info)
    return bag


def main(argv: Sequence[str] | None = None) -> int:
    """Standalone entry: ``main(['bag', 'info', BAG])`` (the leading ``bag`` is optional)."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    if args_in[:1] != ["bag"]:
        args_in.insert(0, "bag")
    parser = argparse.ArgumentParser(prog="quad")
    add_subcommands(parser.add_subparsers(dest="command", metavar="COMMAND"))
    args = parser.parse_args(args_in)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
