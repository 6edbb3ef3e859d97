"""``rspm export``: write a robot description as a model file, or check a file against one.

    rspm export --format sdf|mjcf|urdf [ROBOT.yaml] --out FILE [--overwrite] [--foot]
    rspm export --check FILE [ROBOT.yaml] [--foot]

ROBOT.yaml defaults to the paper's robot; ``--inertia-scale`` and ``--kinematic-scale``
export (or check) its ``perturbed`` model; ``--foot`` adds scenarios.md's foot as its own
body welded to the MP. ``--check`` exits with 1 and names the first mismatch when the file no
longer matches the description (e.g. after an edit by hand).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rspm_drake.model.ankle import AnkleParams
from rspm_drake.model.files.check import check_model_file, first_mismatch_message
from rspm_drake.model.files.export import FORMATS, export_model, model_format
from rspm_drake.model.params import PAPER_YAML, RobotParams, perturbed
from rspm_drake.model.tree import tree_description


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``rspm export``."""
    parser = argparse.ArgumentParser(
        prog="rspm export",
        description="Write the robot description as a model file (SDFormat for Drake, MJCF "
        "for MuJoCo, URDF of the open tree), or check a model file against the description.",
    )
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument("--format", choices=FORMATS, help="the model file format to write")
    action.add_argument("--check", metavar="FILE", help="check this model file instead")
    parser.add_argument(
        "robot", nargs="?", default=None, help="robot YAML file (default: the paper's robot)"
    )
    parser.add_argument("--out", metavar="FILE", help="the model file to write (with --format)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    parser.add_argument(
        "--foot",
        action="store_true",
        help="add scenarios.md's foot (1.05 kg box) as its own body welded to the MP",
    )
    parser.add_argument(
        "--inertia-scale",
        type=float,
        default=1.0,
        help="perturbed(): factor on every mass and inertia (Table IV upper bound: 1.3)",
    )
    parser.add_argument(
        "--kinematic-scale",
        type=float,
        default=1.0,
        help="perturbed(): factor on alpha1, alpha2, gamma, eta_2, eta_3 (upper bound: 1.15)",
    )
    return parser


def described_robot(args) -> tuple[RobotParams, object, str]:
    """(params, foot, source) of the parsed arguments: the description the file holds."""
    path = Path(args.robot) if args.robot is not None else PAPER_YAML
    params = RobotParams.from_yaml(path)
    source = str(path) if args.robot is not None else "the paper's robot (rspm_paper.yaml)"
    if (args.inertia_scale, args.kinematic_scale) != (1.0, 1.0):
        params = perturbed(params, args.inertia_scale, args.kinematic_scale)
        source += (
            f", perturbed(inertia_scale={args.inertia_scale:g}, "
            f"kinematic_scale={args.kinematic_scale:g})"
        )
    foot = None
    if args.foot:
        foot = AnkleParams().foot_payload
        source += ", with the foot of scenarios.md welded to the MP"
    return params, foot, source


def main(argv: list[str] | None = None) -> int:
    """Run ``rspm export``; 0 on success, 1 when ``--check`` finds a mismatch."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.format is not None and args.out is None:
        parser.error("--format needs --out FILE")
    if args.check is not None and args.out is not None:
        parser.error("--out is for --format; --check only reads FILE")
    params, foot, source = described_robot(args)
    if args.check is not None:
        mismatches = check_model_file(args.check, params, foot)
        if mismatches:
            print(first_mismatch_message(args.check, mismatches), file=sys.stderr)
            return 1
        note = ""
        if model_format(args.check) == "urdf":
            note = " (a URDF is the open tree: its loop closures are not checked)"
        print(f"{args.check} matches {source}{note}")
        return 0
    path = export_model(params, args.format, args.out, args.overwrite, foot, source)
    description = tree_description(params, foot)
    print(
        f"wrote {path}: {args.format}, {len(description.bodies)} bodies, "
        f"{len(description.joints)} joints, {len(description.motors)} motors, "
        f"{0 if args.format == 'urdf' else len(description.loop_closures)} loop closures"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
