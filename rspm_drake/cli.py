"""The ``rspm`` command line."""

from __future__ import annotations

import argparse
import sys


def _selfcheck(args) -> int:
    from rspm_drake.selfcheck import run_selfcheck

    return run_selfcheck(robot=args.robot)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rspm",
        description="rspm-drake: model, simulate, control and verify the 3-RRR ankle RSPM.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    check = sub.add_parser(
        "selfcheck",
        help="check kinematics and dynamics against their identities and Drake; print a table",
    )
    check.add_argument("--robot", default=None, help="robot YAML file (default: the paper's)")
    check.set_defaults(func=_selfcheck)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileExistsError) as e:
        print(f"rspm {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
