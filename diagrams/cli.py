"""The ``redres`` command line: ``redres --help`` lists the subcommands."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="redres",
        description=(
            "Reactive task-oriented redundancy resolution on Drake: a QP velocity "
            "controller that makes a redundant arm trace a curve on a plate while it "
            "keeps clear of singularities, keeps its tool in an orientation cone and "
            "shapes its posture for velocity transmission along the task."
        ),
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_subparsers(dest="command", metavar="COMMAND")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
