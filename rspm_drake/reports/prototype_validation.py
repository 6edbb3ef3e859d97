"""``rspm validate-prototype``: the Drake virtual prototype and the MuJoCo plant against the
explicit model, as validation.md, its tables and its figure.

The data flows one way: :func:`rspm_drake.simulation.prototype_validation.run_validation`
runs the four checks (static, dynamic, MuJoCo, speed) into their numbers;
:func:`rspm_drake.reports.prototype_validation_findings.validation_findings` judges them
against the targets; here ``format_report`` renders the findings, one short function per
section, and ``make_figure`` the dynamic runs; ``validate`` runs everything and writes the
files; ``main`` parses the command line::

    rspm validate-prototype --out results/prototype [--overwrite] [--quick]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rspm_drake.io import check_writable, save_figure, staged_directory, write_text_atomic
from rspm_drake.model.params import RobotParams
from rspm_drake.reports.formatting import pyplot
from rspm_drake.reports.prototype_validation_findings import (
    TARGET_LOOP_ERROR_M,
    TARGET_ORIENTATION_DEG,
    TargetCheck,
    ValidationFindings,
    validation_findings,
)
from rspm_drake.simulation.prototype_validation import (
    EXCITATION_AMPLITUDES,
    EXCITATION_FREQUENCIES_HZ,
    EXPLICIT_ACCURACY,
    FOOT,
    SAMPLE_PERIOD_S,
    DynamicValidation,
    add_speed_arguments,
    orientation_difference,
    run_validation,
    speed_run_from_arguments,
)
from rspm_drake.tables import MISSING, markdown_table

__all__ = [
    "FOOT",  # the foot of the validation runs, read by the animations
    "OUTPUT_FILES",
    "build_parser",
    "format_report",
    "main",
    "make_figure",
    "rows_csv",
    "validate",
]

OUTPUT_FILES = ("validation.md", "convergence.csv", "static.csv", "validation.png")
# The columns of each table of the report.
STATIC_HEADER = (
    "robot",
    "poses",
    "box",
    "max rel. err. J_σᵀH",
    "J_σᵀC ẋ",
    "J_σᵀG",
    "target 1e-8",
)
CONVERGENCE_HEADER = (
    "time step (ms)",
    "max Δx (deg)",
    "order",
    "max loop error (µm)",
    "order",
    "max abs(E-E0-W) (mJ)",
    "max abs(W) (mJ)",
    "wall (s)",
    "steps/s",
)
MUJOCO_HEADER = (
    "integrator",
    "law",
    "time step (ms)",
    "max Δx (deg)",
    "order",
    "Δ prototype (deg)",
    "max loop gap (µm)",
    "order",
    "max abs(E-E0-W) (mJ)",
    "wall (s)",
    "steps/s",
)
SPEED_HEADER = (
    "allocator",
    "controller",
    "plant",
    "plant step (ms)",
    "repeats",
    "median wall (s)",
    "median CPU (s)",
    "real-time factor (wall)",
    "(CPU)",
    "target ≥ 4x",
    "plant alone (CPU µs/step)",
    "plant share of CPU",
    "max tracking error (deg)",
)


# -- report ----------------------------------------------------------------------------------------
def _verdict(check: TargetCheck) -> str:
    return "met" if check.met else "**missed**"


def format_report(findings: ValidationFindings) -> str:
    """validation.md: one section per check."""
    lines = ["# Virtual prototype vs explicit model", ""]
    lines += _static_section(findings)
    lines += _dynamic_section(findings)
    lines += _mujoco_section(findings)
    lines += _speed_section(findings)
    return "\n".join(lines)


def _static_section(findings: ValidationFindings) -> list[str]:
    rows = [
        [
            "with foot" if row["payload"] else "nominal",
            row["poses"],
            f"±{row['box_deg']:g}°",
            f"{row['mass_matrix']:.2e}",
            f"{row['coriolis']:.2e}",
            f"{row['gravity']:.2e}",
            _verdict(check),
        ]
        for row, check in zip(findings.static_rows, findings.static_checks, strict=True)
    ]
    return [
        "## 1. Static: NOC projection of the prototype's tree vs Eq. (35)",
        "",
        markdown_table(STATIC_HEADER, rows),
    ]


def _dynamic_section(findings: ValidationFindings) -> list[str]:
    ref = findings.dynamic.reference_row
    lines = [
        "",
        f"## 2. Dynamic: gravity compensation + sinusoids, {ref['duration_s']:g} s from rest "
        "at home",
        "",
        "Input law, applied by each plant to its own state: tau = G(x) + a (cos ωt - cos 2ωt), "
        f"a = {EXCITATION_AMPLITUDES.tolist()} N·m, f = {EXCITATION_FREQUENCIES_HZ.tolist()} "
        f"Hz. Explicit plant: RK5, accuracy {EXPLICIT_ACCURACY:g}, sampled every "
        f"{SAMPLE_PERIOD_S * 1e3:g} ms (peak |x| = "
        f"{ref['peak_orientation_deg']}°). Order = observed "
        "convergence order against the next coarser step.",
        "",
    ]
    rows = [_convergence_cells(row) for row in findings.dynamic.rows]
    rows.append(
        [
            "explicit (RK5)",
            *[MISSING] * 4,
            f"{ref['energy_residual_mJ']:.2e}",
            f"{ref['max_work_mJ']:.1f}",
            f"{ref['wall_s']:.2f}",
            MISSING,
        ]
    )
    lines.append(markdown_table(CONVERGENCE_HEADER, rows))
    lines += _half_step_paragraph(findings)
    lines += _foot_paragraph(findings.foot_row)
    lines += [
        "",
        "The prototype's energy residual is the numerical dissipation of SAP's implicit "
        "step and of its regularized (slightly compliant) constraints: it shrinks with the "
        "time step. The explicit plant conserves energy to the integrator's accuracy.",
    ]
    return lines


def _convergence_cells(row: dict) -> list[str]:
    return [
        f"{row['time_step_ms']:g}",
        f"{row['max_orientation_difference_deg']:.3e}",
        f"{row['order']:.2f}",
        f"{row['max_loop_error_um']:.3f}",
        f"{row['loop_error_order']:.2f}",
        f"{row['energy_residual_mJ']:.3f}",
        f"{row['max_work_mJ']:.1f}",
        f"{row['wall_s']:.2f}",
        f"{row['steps_per_s']:.0f}",
    ]


def _half_step_paragraph(findings: ValidationFindings) -> list[str]:
    if not findings.half_step_checks:
        return []
    orientation, loop_error = findings.half_step_checks
    return [
        "",
        f"At 0.5 ms: max Δx = {orientation.measured:.2e}° (target < "
        f"{orientation.target:g}°: {_verdict(orientation)}), "
        f"loop error {loop_error.measured:.2f} µm (target < "
        f"{loop_error.target:g} µm: {_verdict(loop_error)}).",
    ]


def _foot_paragraph(foot_row: dict | None) -> list[str]:
    if foot_row is None:
        return []
    return [
        "",
        "With the foot welded to the MP (scenarios.md; explicit model with the foot merged "
        f"into the MP), 0.5 ms: max Δx = {foot_row['max_orientation_difference_deg']:.2e}°, "
        f"loop error {foot_row['max_loop_error_um']:.2f} µm, energy residual "
        f"{foot_row['energy_residual_mJ']:.3f} mJ.",
    ]


def _mujoco_section(findings: ValidationFindings) -> list[str]:
    lines = ["", "## 3. MuJoCo: the same runs on the MJCF export", ""]
    mujoco = findings.mujoco
    if mujoco is None or not mujoco.rows:
        reason = "not run" if mujoco is None else f"skipped: {mujoco.skipped}"
        return [*lines, f"The MuJoCo plant was {reason}."]
    lines += [
        "The law of section 2 on `MujocoRspmPlant` (the MJCF of `rspm export --format mjcf`: "
        "the same tree, limbs 2 and 3 closed by `connect` equalities whose time constant is "
        "2 steps, the stiffest MuJoCo allows). Law `stage`: evaluated at every stage of "
        "MuJoCo's integrator (its control callback), the continuous law of the explicit "
        "reference; `held`: held over each step, as the plant does in a diagram and as the "
        "prototype does. Δx and the loop gap against the explicit run; Δ prototype against "
        "the prototype's run at the same step; orders against the next coarser step.",
        "",
        markdown_table(MUJOCO_HEADER, [_mujoco_cells(row) for row in mujoco.rows]),
    ]
    missed = findings.missed_mujoco_claims
    if findings.mujoco_checks:
        verdict = "all met" if not missed else f"**missed**: {'; '.join(missed)}"
        lines += [
            "",
            f"The prototype's targets at 0.5 ms (Δx < {TARGET_ORIENTATION_DEG:g}°, loop gap < "
            f"{TARGET_LOOP_ERROR_M * 1e6:g} µm) for each integrator and law: {verdict}.",
        ]
    lines += [
        "",
        "With the law at every stage, RK4 converges at second order, not fourth: the "
        "connect constraints are critically damped springs whose time constant is tied to "
        "the step, so the loop gap and the pose error they cause both scale with the step "
        "squared. implicitfast is first order, and evaluates the law once per step either "
        "way, so its two rows are the same run. A law held over each step lags the "
        "continuous one by half a step on average: RK4 integrates that held input exactly "
        "and shows the lag (first order), so its held rows are the farthest from the "
        "explicit run; the semi-implicit steps of implicitfast and of SAP, which move the "
        "pose with the new velocity, offset most of it, so they agree with each other far "
        "better than with the explicit run. In a closed loop the "
        "digital controller's torque is held by the controller itself, for every plant "
        "alike; only inputs computed from the plant's state without a controller (the "
        "ankle's resistance) are held by the plant.",
    ]
    return lines


def _mujoco_cells(row: dict) -> list[str]:
    return [
        row["integrator"],
        row["law"],
        f"{row['time_step_ms']:g}",
        f"{row['max_orientation_difference_deg']:.3e}",
        f"{row['order']:.2f}",
        f"{row['max_difference_to_prototype_deg']:.3e}",
        f"{row['max_loop_error_um']:.2e}",
        f"{row['loop_error_order']:.2f}",
        f"{row['energy_residual_mJ']:.2e}",
        f"{row['wall_s']:.2f}",
        f"{row['steps_per_s']:.0f}",
    ]


def _speed_section(findings: ValidationFindings) -> list[str]:
    rows = [
        [
            run["allocator"],
            run["controller"],
            run.get("plant", "prototype"),
            f"{run['time_step_ms']:g}",
            run["repeats"],
            f"{run['median_wall_s']:.2f}",
            f"{run['median_cpu_s']:.2f}",
            f"{run['realtime_factor']:.2f}x",
            f"{run['realtime_factor_cpu']:.2f}x",
            _verdict(check),
            f"{run['plant_alone_us_per_step']:.0f}",
            f"{run['plant_alone_share']:.0%}",
            f"{run['max_tracking_error_deg']:.3f}",
        ]
        for run, check in zip(findings.realtime, findings.realtime_checks, strict=True)
    ]
    lines = [
        "",
        "## 4. Speed: 12 s closed loop, 1 kHz Python controller in the loop",
        "",
        markdown_table(SPEED_HEADER, rows),
    ]
    lines += [
        "",
        "The closed loop tracks the plantar/dorsiflexion of scenarios.md with a 1 kHz Python "
        "controller: `ctc` = the project's `DigitalController('ctc')` (Table III gains) fed "
        "by the desired-trajectory source (two Python systems per tick); `pd_gravity` = a "
        "lean one-system PD + gravity law (`rspm_drake.systems.validation`). 'Plant alone' "
        "is the prototype stepped at a constant torque with no Python system re-evaluated "
        "per step: the cost of Drake's SAP solve with the two ball constraints (about 17 µs "
        "per step without constraints), a floor no controller code can lower; the rest is "
        "the Python controller, sensor and trajectory. For MuJoCo, 'plant alone' is "
        "`mj_step` plus the plant's own Python step (inputs, state copy, warnings), which a "
        "Drake LeafSystem pays at every step. SAP builds and frees its solver "
        "problem at every step, so the C allocator matters: `system` is glibc's malloc, "
        "`mimalloc` the allocator `rspm` runs on by default (`rspm_drake/allocator.py`, "
        "`RSPM_ALLOCATOR=system` to opt out); each row ran in a fresh process on the "
        "allocator named. The target is judged on wall time; the machine has 2 cores "
        "shared with other jobs, so the CPU-time factor "
        "is also given (what an unloaded core would reach).",
        "",
    ]
    return lines


def rows_csv(rows: Sequence[dict]) -> str:
    """CSV text of ``rows`` (dicts with the same keys): floats to 6 significant digits."""
    keys = list(rows[0])
    lines = [",".join(keys)]
    lines += [
        ",".join(f"{row[k]:.6g}" if isinstance(row[k], float) else str(row[k]) for k in keys)
        for row in rows
    ]
    return "\n".join(lines) + "\n"


def make_figure(dynamic: DynamicValidation):
    """validation.png: orientations, Δx, loop error and energy balance by time step."""
    fig, axes = pyplot().subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    _plot_orientations(axes[0, 0], dynamic)
    ref = dynamic.reference
    for run in dynamic.runs:
        label = f"{run.time_step * 1e3:g} ms"
        t, diff = orientation_difference(ref, run)
        axes[0, 1].semilogy(t[1:], np.degrees(diff[1:]), label=label)
        axes[1, 0].semilogy(run.t[1:], run.loop_error[1:] * 1e6, label=label)
        axes[1, 1].plot(run.t, run.energy_residual * 1e3, label=f"prototype {label}")
    axes[1, 1].plot(ref.t, ref.energy_residual * 1e3, "k", label="explicit (RK5)")
    axes[0, 1].axhline(TARGET_ORIENTATION_DEG, color="r", lw=0.8, ls=":")
    axes[0, 1].set(
        xlabel="t (s)", ylabel="max |Δx| (deg)", title="prototype - explicit, by time step"
    )
    axes[1, 0].axhline(TARGET_LOOP_ERROR_M * 1e6, color="r", lw=0.8, ls=":")
    axes[1, 0].set(xlabel="t (s)", ylabel="loop-closure error (µm)", title="ball-constraint gap")
    axes[1, 1].set(xlabel="t (s)", ylabel="E - E0 - W (mJ)", title="energy balance")
    for ax in axes.flat[1:]:
        ax.legend(fontsize=7)
    return fig


def _plot_orientations(ax, dynamic: DynamicValidation) -> None:
    """The explicit run's orientation and the prototype's at the step nearest 0.5 ms."""
    ref = dynamic.reference
    half = min(dynamic.runs, key=lambda r: abs(r.time_step - 5e-4))
    for j, name in enumerate(("phi", "theta", "psi")):
        (line,) = ax.plot(ref.t, np.degrees(ref.x[:, j]), label=f"{name} explicit")
        ax.plot(
            half.t,
            np.degrees(half.x[:, j]),
            "--",
            color=line.get_color(),
            label=f"{name} prototype {half.time_step * 1e3:g} ms",
        )
    ax.set(xlabel="t (s)", ylabel="orientation (deg)", title="MP orientation")
    ax.legend(fontsize=7)


# -- the whole validation --------------------------------------------------------------------------
def validate(
    out_dir, *, params: RobotParams | None = None, overwrite: bool = False, **options
) -> dict:
    """Run checks 1-4 and write validation.md, convergence.csv, static.csv, validation.png
    (and mujoco_convergence.csv when the MuJoCo check ran).

    Parameters
    ----------
    out_dir : path
        The folder to write; refused when it is not empty, unless ``overwrite`` (checked
        before the runs). It is written in a staging directory and renamed into place.
    params : RobotParams, optional
        The robot (default: the paper's).
    overwrite : bool
        Replace a non-empty ``out_dir``.
    **options
        Those of ``run_validation``: the time steps and duration of the dynamic runs, the
        poses of the static check, the MuJoCo integrators (the MuJoCo check is skipped,
        and the report says so, when the mujoco package is missing), and the speed runs:
        each plant of ``realtime_plants`` in this process, or with ``realtime_allocators``
        (e.g. ("system", "mimalloc")) once in a fresh process on each allocator, for the
        paper's robot.

    Returns
    -------
    dict
        The numbers (static, dynamic, foot, mujoco rows, why MuJoCo was skipped, the speed
        runs) and the report's text.
    """
    params = RobotParams.paper() if params is None else params
    check_writable(out_dir, overwrite)
    results = run_validation(params, **options)
    dynamic, mujoco = results.dynamic, results.mujoco
    findings = validation_findings(
        results.static_rows, dynamic, results.foot.rows[0], results.realtime, mujoco
    )
    report = format_report(findings)
    figure = make_figure(dynamic)
    with staged_directory(out_dir, overwrite) as stage:
        write_text_atomic(stage / "validation.md", report)
        write_text_atomic(stage / "convergence.csv", rows_csv(dynamic.rows))
        write_text_atomic(stage / "static.csv", rows_csv(results.static_rows))
        if mujoco.rows:
            write_text_atomic(stage / "mujoco_convergence.csv", rows_csv(mujoco.rows))
        save_figure(figure, stage / "validation.png", dpi=120)
    return {
        "static": results.static_rows,
        "dynamic": dynamic.rows,
        "foot": results.foot.rows,
        "mujoco": mujoco.rows,
        "mujoco_skipped": mujoco.skipped,
        "realtime": results.realtime,
        "report": report,
    }


def build_parser() -> argparse.ArgumentParser:
    """The options of ``rspm validate-prototype``."""
    parser = argparse.ArgumentParser(
        prog="validate_prototype",
        description="Validate the Drake virtual prototype against the explicit model.",
    )
    parser.add_argument("--out", help="output folder (must be new or empty)")
    parser.add_argument("--robot", default=None, help="robot YAML file (default: the paper's)")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="short version: 0.5 s, 3 time steps, 50 poses, one 2 s speed run (this process)",
    )
    speed = parser.add_argument_group("one speed run in this process, printed as JSON")
    speed.add_argument("--speed-only", action="store_true", help="only run (3) here")
    add_speed_arguments(speed)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``rspm validate-prototype``: 0 when written (or the speed run printed), 2 on bad input."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.out is None and not args.speed_only:
        parser.error("the following arguments are required: --out")
    params = RobotParams.paper() if args.robot is None else RobotParams.from_yaml(args.robot)
    if args.speed_only:
        print(json.dumps(speed_run_from_arguments(params, args)))
        return 0
    if args.quick:
        options = dict(
            time_steps=(1e-3, 5e-4, 2.5e-4),
            duration_s=0.5,
            static_count=50,
            realtime_duration_s=2.0,
            realtime_repeats=1,
            realtime_time_steps=(5e-4,),
        )
    elif args.robot is None:  # the speed rows' child processes run the paper's robot
        options = dict(realtime_allocators=("system", "mimalloc"))
    else:
        options = {}
    try:
        result = validate(args.out, params=params, overwrite=args.overwrite, **options)
    except (ValueError, FileExistsError) as e:
        print(f"validate_prototype: error: {e}", file=sys.stderr)
        return 2
    print(result["report"])
    if result["mujoco_skipped"]:
        print(f"validate_prototype: the MuJoCo check was skipped: {result['mujoco_skipped']}")
    written = [*OUTPUT_FILES, *(["mujoco_convergence.csv"] if result["mujoco"] else [])]
    print(f"wrote {', '.join(written)} to {Path(args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
