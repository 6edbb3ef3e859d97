"""``rspm faults --out DIR``: the fault-injection matrix (``rspm_drake.simulation.faults``) run
on the CPU's cores, written as a table (``faults.csv``), a report (``faults.md``: findings
first, then one row per run) and a figure of each fault's first run (``faults.png``).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rspm_drake.control import safety
from rspm_drake.errors import ScenarioError
from rspm_drake.io import check_writable, staged_directory, write_text_atomic
from rspm_drake.reports.formatting import pyplot, save_png, write_records_csv
from rspm_drake.simulation import faults as matrix_runs
from rspm_drake.tables import MISSING, format_number, markdown_table
from rspm_drake.verdicts import DOES_NOT_HOLD, HOLDS, HOLDS_IN_PART, Finding

QUICK_TIMES_S = (0.3,)
QUICK_AFTER_S = 0.6
# The columns of the report's table of runs.
RUNS_HEADER = (
    "fault",
    "model",
    "injected at (s)",
    "detected at (s)",
    "delay (ms)",
    "first cause",
    "reaction",
    "worst ROM excess (°)",
    "peak torque (N·m)",
    "time to rest (s)",
    "max ‖e‖ (°)",
    "max interaction (N·m)",
    "passed",
)


def _run(case):
    model, fault, after, controller = case
    return matrix_runs.run_fault(model, fault, after, controller=controller)


def run_matrix(
    cases, after_fault_s: float, jobs: int, progress: bool = True, controller: str = "pc_rlpm"
) -> list:
    """The outcome of every (model, fault) case with ``controller``, in order, on ``jobs``
    processes.

    Parameters
    ----------
    cases : sequence of (str, Fault or None)
        The runs (``simulation.faults.matrix``): a model (a name of ``MODELS`` or a scenario
        file) and the fault injected (None: a run without a fault).
    after_fault_s : float
        Simulated time past each fault's injection, s.
    jobs : int
        Processes (1: in this one).
    progress : bool
        Print a progress line on stderr.
    controller : str
        The controller of the scenario files run (default Table V case 1's PC + RLPM).

    Returns
    -------
    list of FaultOutcome
        In the order of ``cases``.
    """
    work = [(model, fault, after_fault_s, controller) for model, fault in cases]
    outcomes, start = [], time.perf_counter()
    if jobs <= 1:
        iterator = map(_run, work)
        pool = None
    else:
        pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork"))
        iterator = pool.map(_run, work)
    try:
        for k, outcome in enumerate(iterator, 1):
            outcomes.append(outcome)
            if progress:
                rate = k / (time.perf_counter() - start)
                print(
                    f"\r[{k}/{len(work)}] {outcome.model} {outcome.fault} "
                    f"{'passed' if outcome.passed else 'FAILED'} ({rate:.2f} runs/s)   ",
                    end="", file=sys.stderr, flush=True,
                )  # fmt: skip
    finally:
        if pool is not None:
            pool.shutdown()
        if progress:
            print(file=sys.stderr)
    return outcomes


def _passing(of_kind) -> str:
    """The verdict on "every run passes" over ``of_kind``."""
    passed = sum(o.passed for o in of_kind)
    if passed == len(of_kind):
        return HOLDS
    return HOLDS_IN_PART if passed else DOES_NOT_HOLD


def findings(outcomes) -> list[Finding]:
    """What the matrix shows (computed before any prose is written): whether every run
    passed, then per fault kind whether its runs passed, then each run that failed; the
    evidence of each is the report's sentence."""
    runs = [o for o in outcomes if o.fault != "none"]
    failed = [o for o in outcomes if not o.passed]
    found = [
        Finding(
            claim="every run of the matrix passes",
            verdict=_passing(outcomes),
            evidence=f"{len(outcomes) - len(failed)} of {len(outcomes)} runs passed "
            f"({len(runs)} with a fault, {len(outcomes) - len(runs)} without).",
        )
    ]
    for kind in dict.fromkeys(o.fault for o in runs):
        of_kind = [o for o in runs if o.fault == kind]
        delays = [o.detection_delay_ms for o in of_kind if math.isfinite(o.detection_delay_ms)]
        undetected = sum(not math.isfinite(o.detected_s) for o in of_kind)
        rests = [o.time_to_rest_s for o in of_kind if math.isfinite(o.time_to_rest_s)]
        text = (
            f"{kind}: {sum(o.passed for o in of_kind)}/{len(of_kind)} passed; detected in "
            f"{len(delays)} (delay {format_number(min(delays, default=math.nan), 0)}–"
            f"{format_number(max(delays, default=math.nan), 0)} ms, stated "
            f"{1e3 * matrix_runs.STATED_DETECTION_S[kind]:.0f} ms)"
        )
        if undetected:
            text += f", not detected in {undetected} (harmless there)"
        if rests:
            text += f"; at rest {format_number(max(rests), 3)} s after detection at most"
        text += f"; worst ROM excess {max(o.worst_rom_excess_deg for o in of_kind):+.2f}°"
        claim = (
            f"every {kind} run passes: detected within the stated "
            f"{1e3 * matrix_runs.STATED_DETECTION_S[kind]:.0f} ms or harmless, the limits kept"
        )
        found.append(Finding(claim=claim, verdict=_passing(of_kind), evidence=text + "."))
    found += [
        Finding(
            claim=f"the {o.fault} run of {o.model} at {o.injected_s:g} s passes",
            verdict=DOES_NOT_HOLD,
            evidence=f"FAILED: {o.model} {o.fault} at {o.injected_s:g} s: {o.why}.",
        )
        for o in failed
    ]
    return found


def _setup_text(outcomes) -> str:
    """What ran: the shipped Table V case 1 or the scenario files and controller given."""
    models = list(dict.fromkeys(o.model for o in outcomes))
    controllers = sorted({o.controller for o in outcomes})
    if set(models) <= set(matrix_runs.MODELS) and controllers == ["pc_rlpm"]:
        return (
            "Table V case 1 (PC + RLPM, the actual ankle resisting, the foot on the MP) on "
            f"the explicit plant, {matrix_runs.MODELS[0]} (the nominal model, no noise) and "
            f"{matrix_runs.MODELS[1]} (the upper-bound model, noise),"
        )
    return (
        f"The controller {', '.join(controllers)} of the scenario file(s) "
        f"{', '.join(f'`{m}`' for m in models)} (its robot, model, ankle and noise) on the "
        "explicit plant,"
    )


def report_text(outcomes, after_fault_s: float, wall_s: float) -> str:
    """The Markdown report.

    Parameters
    ----------
    outcomes : sequence of FaultOutcome
        The matrix's runs (:func:`run_matrix`).
    after_fault_s : float
        Simulated time past each fault, s (stated in the setup).
    wall_s : float
        Wall time of the matrix, s (stated in the setup).
    """
    rows = [
        [
            o.fault,
            o.model,
            format_number(o.injected_s, 2),
            format_number(o.detected_s, 3),
            format_number(o.detection_delay_ms, 0),
            o.first_cause or MISSING,
            o.reaction,
            f"{o.worst_rom_excess_deg:+.2f}",
            f"{o.peak_torque_nm:.2f}",
            format_number(o.time_to_rest_s, 3),
            f"{o.max_error_deg:.2f}",
            f"{o.max_interaction_nm:.2f}",
            "yes" if o.passed else "**no**: " + o.why,
        ]
        for o in outcomes
    ]
    stated = ", ".join(
        f"{kind} {1e3 * s:.0f} ms" for kind, s in matrix_runs.STATED_DETECTION_S.items()
    )
    reactions = "; ".join(f"{cause}: {reaction}" for cause, reaction in safety.REACTIONS.items())
    return "\n".join(
        [
            "# Fault-injection matrix",
            "",
            *[f"- {finding.evidence}" for finding in findings(outcomes)],
            "",
            "## Setup",
            "",
            _setup_text(outcomes),
            "on a ROM exercise of the default patient (dorsiflexion then plantarflexion to "
            "70 % of the ROM less the 2° margin); the supervisor, the protocol player, the "
            f"brakes and the fault injector in the loop; each run simulated {after_fault_s:g} s "
            f"past the fault (wall time of the matrix {wall_s:.0f} s).",
            "",
            f"Passing: detected within the stated time ({stated}; a spasm's from the moment "
            "the true interaction torque crosses the patient's limit), or not detected and "
            "harmless (tracking error within the supervisor's limit and the true interaction "
            "torque within the patient's); no torque command over the peak, none non-finite; "
            f"the ROM exceeded by at most {matrix_runs.ROM_TOLERANCE_DEG:g}°; after a stop or "
            "motors off, every |ẋ_i| below 2°/s within 0.5 s of the detection.",
            "",
            f"Reactions per cause: {reactions}.",
            "",
            "## Runs",
            "",
            markdown_table(RUNS_HEADER, rows),
            "",
            "![each fault's first run](faults.png)",
            "",
        ]
    )


def figure(outcomes, path: Path) -> str:
    """φ (true and desired) of each fault's first run, the injection and detection marked."""
    plt = pyplot()
    firsts = {}
    for o in outcomes:
        firsts.setdefault(o.fault, o)
    fig, axes = plt.subplots(len(firsts), 1, figsize=(8, 1.8 * len(firsts)), sharex=False)
    for ax, (kind, o) in zip(np.atleast_1d(axes), firsts.items(), strict=True):
        ax.plot(o.t, o.x_deg[:, 0], label="φ")
        ax.plot(o.t, o.x_desired_deg[:, 0], "--", label="φ_d")
        if math.isfinite(o.injected_s):
            ax.axvline(o.injected_s, color="k", lw=0.8, label="injected")
        if math.isfinite(o.detected_s):
            ax.axvline(o.detected_s, color="r", lw=0.8, label="detected")
        ax.set_title(f"{kind} ({o.model})", fontsize=9)
        ax.set_ylabel("deg")
        ax.legend(fontsize=7, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    return save_png(fig, path)


def write_matrix(out, outcomes, after_fault_s: float, wall_s: float, overwrite: bool) -> Path:
    """faults.csv, faults.md and faults.png into ``out``, staged and renamed at once.

    Parameters
    ----------
    out : str or Path
        The output directory (new or empty unless ``overwrite``).
    outcomes : sequence of FaultOutcome
        The matrix's runs (:func:`run_matrix`).
    after_fault_s, wall_s : float
        Simulated time past each fault and wall time of the matrix, s (:func:`report_text`).
    overwrite : bool
        Replace a non-empty ``out``.

    Returns
    -------
    Path
        ``out``.
    """
    with staged_directory(out, overwrite) as staging:
        write_records_csv(outcomes, staging / "faults.csv")
        figure(outcomes, staging / "faults.png")
        write_text_atomic(staging / "faults.md", report_text(outcomes, after_fault_s, wall_s))
    return Path(out)


def build_parser() -> argparse.ArgumentParser:
    """The options of ``rspm faults``."""
    parser = argparse.ArgumentParser(prog="rspm faults", description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    parser.add_argument(
        "--quick", action="store_true",
        help=f"each fault once at {QUICK_TIMES_S[0]} s on the first model "
        f"({matrix_runs.MODELS[0]} or the first --scenario), {QUICK_AFTER_S} s after it (the "
        "tests' version)",
    )  # fmt: skip
    parser.add_argument(
        "--scenario", action="append", metavar="FILE",
        help="a scenario file of your own in place of the shipped Table V case 1 files "
        "(repeatable; its ankle section gives the resistance)",
    )  # fmt: skip
    parser.add_argument(
        "--controller", default="pc_rlpm", metavar="NAME",
        help="the controller of the scenario files to run (default pc_rlpm)",
    )  # fmt: skip
    parser.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    parser.add_argument("--no-progress", action="store_true", help="no progress line")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the matrix and write it; exit status 1 if a run failed."""
    args = build_parser().parse_args(argv)
    if args.jobs < 1:
        raise SystemExit(f"--jobs = {args.jobs} is not valid; expected >= 1")
    models = tuple(args.scenario) if args.scenario else matrix_runs.MODELS
    for model in models:  # a bad file or controller named before anything runs
        try:
            matrix_runs.protocol_scenario(model, controller=args.controller)
        except (ValueError, ScenarioError) as e:
            raise SystemExit(f"rspm faults: {e}") from e
    if args.quick:
        cases = matrix_runs.matrix(QUICK_TIMES_S, models[:1])
        after = QUICK_AFTER_S
    else:
        cases, after = matrix_runs.matrix(models=models), matrix_runs.AFTER_FAULT_S
    check_writable(args.out, args.overwrite)  # before anything runs
    start = time.perf_counter()
    outcomes = run_matrix(
        cases, after, args.jobs, progress=not args.no_progress, controller=args.controller
    )
    wall = time.perf_counter() - start
    out = write_matrix(args.out, outcomes, after, wall, args.overwrite)
    for finding in findings(outcomes):
        print(finding.evidence)
    print(f"wrote {out / 'faults.md'} ({wall:.0f} s)")
    return 0 if all(o.passed for o in outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
