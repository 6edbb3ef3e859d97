"""The ``rspm`` command line."""

from __future__ import annotations

import argparse
import importlib
import sys

from rspm_drake import allocator


def _selfcheck(args) -> int:
    from rspm_drake.model.selfcheck import run_selfcheck

    return run_selfcheck(robot=args.robot)


# Subcommands whose options live in their scripts (``rspm NAME --help`` shows them).
SCRIPTS = {
    "run": (
        "rspm_drake.simulation.run",
        "run one scenario file: rspm run SCENARIO.yaml --out DIR",
    ),
    "reproduce": (
        "rspm_drake.reports.reproduction",
        "run every paper scenario and write the reproduction report: rspm reproduce --out DIR",
    ),
    "verify": (
        "rspm_drake.analysis.verification",
        "stability-verification report (Markdown + figures) into --out",
    ),
    "validate-prototype": (
        "rspm_drake.reports.prototype_validation",
        "validate the Drake prototype against the explicit model (table + figure)",
    ),
    "faults": (
        "rspm_drake.reports.faults",
        "fault-injection matrix of the safety layer (table, report, figure): rspm faults --out DIR",
    ),
    "campaign": (
        "rspm_drake.reports.campaign",
        "Monte Carlo campaign (batch or diagram engine, Dask) and its report: "
        "rspm campaign FILE --out DIR",
    ),
    "animate": ("rspm_drake.reports.animation", "Meshcat HTML animations of the Fig. 18 motions"),
    "workspace": ("rspm_drake.reports.workspace", "workspace map figure and table"),
    "export": (
        "rspm_drake.model.files.command",
        "write the robot as SDFormat, MJCF or URDF, or check a file against it: "
        "rspm export --format sdf ROBOT.yaml --out FILE",
    ),
}


# Every subcommand of rspm: the built-in self-check and the script subcommands.
COMMANDS = ("selfcheck", *SCRIPTS)


def build_parser() -> argparse.ArgumentParser:
    """The ``rspm`` argument parser (the script subcommands parse their own options)."""
    parser = argparse.ArgumentParser(
        prog="rspm",
        description="rspm-drake: model, simulate, control and verify the 3-RRR ankle RSPM.",
        epilog="RSPM_ALLOCATOR=mimalloc (default) or system: the C allocator the command runs "
        "on (mimalloc steps the Drake prototype ~25 % faster; rspm_drake/allocator.py).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    check = sub.add_parser(
        "selfcheck",
        help="check kinematics and dynamics against their identities and Drake; print a table",
    )
    check.add_argument("--robot", default=None, help="robot YAML file (default: the paper's)")
    check.set_defaults(func=_selfcheck)
    for name, (_, help_text) in SCRIPTS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    """The ``rspm`` command. Called without ``argv`` (as the installed command), it first
    moves the process onto the allocator ``RSPM_ALLOCATOR`` asks for (``allocator.py``)."""
    if argv is None:
        try:
            allocator.use_requested_allocator()
        except ValueError as e:
            print(f"rspm: error: {e}", file=sys.stderr)
            return 2
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in SCRIPTS:
        name = argv[0]

        def run():
            return importlib.import_module(SCRIPTS[name][0]).main(argv[1:])
    else:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not hasattr(args, "func"):
            parser.print_help()
            return 0
        name = args.command

        def run():
            return args.func(args)

    try:
        return int(run() or 0)
    except (ValueError, OSError) as e:
        print(f"rspm {name}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
