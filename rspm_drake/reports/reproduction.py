"""Reproduce the paper's experiments (Section 8.2: Table IV, Figs. 11-17; Table V, Figs. 19-24).

``reproduce(out)`` runs every default run of the shipped paper scenarios, Table IV's and
Table V's (plus a few companion runs that the discussion needs: the uncertainty rows without
noise, SMC with a chattering boundary layer, SMC + TDE under the disturbance, the literal PC
against the ankle; ``runs``) in parallel processes, saves one run folder each under
``out/runs``, and writes the report into ``out``:

- ``table_iv.md`` / ``table_iv.csv``: Table IV with the paper's numbers side by side and the
  relative differences, and the other rows;
- ``table_v.md`` / ``table_v.csv``: Table V's runs, case by case;
- ``fig11_desired_trajectory.png`` ... ``fig17_disturbance.png``,
  ``fig19_ankle_resistance_loops.png`` ... ``fig24_control_efforts.png`` and a few more;
- ``report.md``: the tables, what the reproduction shows, each of the paper's claims
  checked against it, and why it differs;
- ``summary.json``: the records and the findings as data.

The data flow one way: runs → records (``table_iv``, ``table_v``) → findings (the claims
checked) → the report's sections, each rendered by a short function here. Nothing is tuned
toward the paper's numbers: the scenario files hold the values of scenarios.md, and the
discussion is computed from the runs.

``main(argv)`` is the command line, wired as ``rspm reproduce``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import multiprocessing
import os
import platform
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rspm_drake.analysis import verification
from rspm_drake.control.common import format_gain
from rspm_drake.control.laws import PcGains
from rspm_drake.errors import SimulationError
from rspm_drake.io import check_writable, write_text_atomic
from rspm_drake.paper import TABLE_IV_ROWS
from rspm_drake.reports.findings import ClaimFinding, claims_table, finding_as_dict
from rspm_drake.reports.formatting import write_records_csv
from rspm_drake.reports.runs import (
    DEFAULT_WORKERS,
    all_runs,
    check_run_folders,
    load_results,
    run_all,
)
from rspm_drake.reports.table_iv import (
    OTHER_ROWS,
    abstract_versus_table_note,
    claims,
    markdown_table,
    table_records,
)
from rspm_drake.reports.table_iv_discussion import discussion
from rspm_drake.reports.table_iv_figures import make_figures
from rspm_drake.reports.table_v import (
    MODELS,
    is_ankle_result,
    table_v_claims,
    table_v_markdown,
    table_v_records,
)
from rspm_drake.reports.table_v_discussion import table_v_discussion
from rspm_drake.reports.table_v_figures import make_table_v_figures
from rspm_drake.simulation.scenario import PLANT_KINDS, Scenario

__all__ = [
    "Section",
    "build_parser",
    "main",
    "reproduce",
    "run_verification_into",
    "table_iv_section",
    "table_v_section",
    "write_report",
]


@dataclass(frozen=True)
class Section:
    """One table's part of the report: its Markdown, and what was computed for it."""

    lines: tuple[str, ...]  # the section's Markdown, joined with newlines by the report
    figures: tuple[str, ...] = ()  # file names of its figures, in report order
    records: tuple = ()  # the records of its runs (``table_iv`` / ``table_v``)
    findings: tuple[ClaimFinding, ...] = ()  # the paper's claims, checked


EMPTY_SECTION = Section(())


# -- Table IV ---------------------------------------------------------------------------------
def _write_table_iv_files(records, out: Path) -> tuple[str, str]:
    """table_iv.csv and table_iv.md; returns (the paper's rows, every row) as Markdown."""
    write_records_csv(records, out / "table_iv.csv")
    table = markdown_table(records, TABLE_IV_ROWS, with_paper=True)
    others = markdown_table(records, (*OTHER_ROWS, *TABLE_IV_ROWS), with_paper=False)
    write_text_atomic(
        out / "table_iv.md",
        "# Table IV: reproduction vs paper\n\n" + table + "\n## All runs\n\n" + others,
    )
    return table, others


def table_iv_section(results: Mapping, out: Path) -> Section:
    """Table IV's files, figures, claims and discussion from the tracking runs."""
    records = table_records(results)
    table, others = _write_table_iv_files(records, out)
    figures = make_figures(results, out)
    findings = claims(records)
    lines = (
        "## Table IV, side by side (max and mean ‖e_x‖ in degrees; diff = (sim - paper) / paper)",
        "",
        table,
        "## The paper's claims, checked",
        "",
        claims_table(findings),
        abstract_versus_table_note(),
        "",
        "## What the reproduction shows",
        "",
        discussion(results),
        "",
        "## All runs",
        "",
        "Companion rows beyond the paper: the ideal baseline, the inversion/eversion motion "
        "(upper bound + noise), the uncertainty rows without noise, the literal PC variant, "
        "SMC with phi_b = 0.05 rad/s and SMC + TDE under the disturbance. TV = the torque's "
        "total variation per second, sum over motors.",
        "",
        others,
    )
    return Section(lines, tuple(figures), tuple(records), tuple(findings))


# -- Table V ----------------------------------------------------------------------------------
def _write_table_v_files(records, out: Path) -> tuple[str, str]:
    """table_v.csv and table_v.md; returns (the main table, the literal-PC companions' table
    or "") as Markdown."""
    write_records_csv(records, out / "table_v.csv")
    main_table = table_v_markdown(records, "proof")
    companion_models = sorted({r.model for r in records if r.variant != "proof"}, key=MODELS.index)
    companion_table = (
        table_v_markdown(records, "literal", companion_models) if companion_models else ""
    )
    companion_text = (
        "\n## Companion: the literal PC variant (nominal model)\n\n" + companion_table
        if companion_table
        else ""
    )
    write_text_atomic(
        out / "table_v.md",
        "# Table V: the PC against the ankle resistance (reproduction)\n\n"
        + main_table
        + companion_text,
    )
    return main_table, companion_table


def _table_v_setup(ankle_results: Mapping) -> str:
    """The set-up of the Table V runs: plant, foot, actual resistance, compensations."""
    plants = sorted({r.scenario.plant.kind for r in ankle_results.values()})
    durations = sorted({round(float(r.scenario.duration_s), 3) for r in ankle_results.values()})
    any_run = next(iter(ankle_results.values()))
    gain = any_run.scenario.ankle.observer_gain
    ankle = any_run.scenario.ankle.ankle_params()
    return (
        f"Plant: {', '.join(plants)}, with the foot on the MP ({ankle.foot_mass_kg:g} kg; the "
        f"controllers' model does not have it); {len(ankle_results)} runs of "
        f"{', '.join(f'{d:g}' for d in durations)} s; the PC (Table III gains; proof variant "
        "unless stated) on the plantar/dorsiflexion trajectory. The actual resistance (that "
        "of scenarios.md): F = F0* + K theta_a + b thetadot_a + k_h z with a Bouc-Wen state z "
        f"(F0* = {ankle.f0_nm:g} N·m, Kdf* = {ankle.k_dorsi_nm_per_deg:g}, Kpf* = "
        f"{ankle.k_plantar_nm_per_deg:g} N·m/deg, b = {ankle.damping_nms_per_deg:g} N·m·s/deg, "
        f"k_h = {ankle.hysteresis_nm:g} N·m, theta_y = {ankle.yield_angle_deg:g}°), plus "
        "stiffness and damping on the other axes; the ankle's moment on the MP is −F. "
        "Compensations: none, "
        "the LPM τ_rl = J_a⁻ᵀ (F_rl, 0, 0) (Eqs. (58)-(59)), and the RLPM τ_rl − ξ_e with the "
        f"observer of Eq. (60), K = {gain:g} I, run at the control period with the "
        "controller's model. Sign: the paper defines τ_e = τ_rl − τ_r, which ξ_e estimates; "
        "the torque that cancels it is −ξ_e, so the RLPM adds τ_rl − ξ_e (Eq. (69) prints "
        "+ξ_e, consistent only with τ_e = τ_r − τ_rl; see rspm_drake/model/ankle.py). "
        "'PC alone' uses no LPM, so its one run stands for every case. The uncertain rows use "
        "the Table IV upper-bound model (×1.30 inertia, ×1.15 geometry) for the PC, the LPM's "
        "J_a⁻ᵀ and the observer, and 0.01 % noise."
    )


def table_v_section(results: Mapping, out: Path) -> Section:
    """Table V's files, figures, claims and discussion; ``results`` may hold other runs:
    only those against the ankle are used (no section without them)."""
    ankle_results = {k: r for k, r in results.items() if is_ankle_result(r)}
    if not ankle_results:
        return EMPTY_SECTION
    records = table_v_records(ankle_results)
    main_table, companion_table = _write_table_v_files(records, out)
    figures = make_table_v_figures(ankle_results, out)
    findings = table_v_claims(records)
    lines = [
        "## Table V: passive exercise against the ankle resistance (Section 7, Figs. 19-24)",
        "",
        _table_v_setup(ankle_results),
        "",
        main_table,
        "## Table V: the paper's claims, checked",
        "",
        claims_table(findings),
        "## Table V: what the reproduction shows",
        "",
        table_v_discussion(ankle_results, records),
        "",
    ]
    if companion_table:
        lines += ["Companion runs, the literal PC variant:", "", companion_table]
    return Section(tuple(lines), tuple(figures), tuple(records), tuple(findings))


# -- the report -------------------------------------------------------------------------------
def _git_revision() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _verification_lines(out: Path) -> list[str]:
    """A link to the stability-verification report (``rspm verify``), next to this one."""
    lines = ["## Stability verification", ""]
    if (out / "verification" / "report.md").exists():
        lines.append(
            "The paper's stability claims (Eq. (50), the Lyapunov function of Eq. (51), the "
            "robustness to the uncertainty box, margins) are checked in "
            "[verification/report.md](verification/report.md)."
        )
    else:
        lines.append(
            "The paper's stability claims (Eq. (50), the Lyapunov function of Eq. (51), the "
            "robustness to the uncertainty box, margins) are checked by "
            f"`rspm verify --out {out / 'verification'}`, whose report this section links "
            "once it exists (rebuild with `rspm reproduce --out ... --report-only`)."
        )
    return [*lines, ""]


def _campaign_lines(out: Path) -> list[str]:
    """Links to the Monte Carlo campaigns run into ``out / "campaigns"`` (``rspm campaign
    NAME --out OUT/campaigns/NAME``), each with its report's summary line."""
    reports = sorted((out / "campaigns").glob("*/report.md"))
    lines = ["## Robustness at scale (Monte Carlo campaigns)", ""]
    if not reports:
        return [*lines, "No campaign has been run into this directory (`rspm campaign "
                f"table_iv_box --out {out / 'campaigns' / 'table_iv_box'}`, then `rspm "
                "reproduce --out ... --report-only` links it here).", ""]  # fmt: skip
    for report in reports:
        paragraphs = [p for p in report.read_text().split("\n\n") if p.strip()]
        summary = paragraphs[1].strip() if len(paragraphs) > 1 else ""
        name = report.parent.name
        lines.append(f"- [{name}](campaigns/{name}/report.md): {summary}")
    return [*lines, ""]


def _overview_lines(results: Mapping, tracking_runs: int, wall_time_s: float | None) -> list[str]:
    """The report's title, what was run (plant, durations, wall times) and the set-up."""
    plants = sorted({r.scenario.plant.kind for r in results.values()})
    durations = sorted({round(float(r.scenario.duration_s), 3) for r in results.values()})
    walls = [r.wall_time_s for r in results.values() if np.isfinite(r.wall_time_s)]
    pc = PcGains()  # the Table III gains
    return [
        "# Reproduction of the experiments of Section 8.2 (Tables IV and V, Figs. 11-24)",
        "",
        f"Plant: {', '.join(plants)}; runs of {', '.join(f'{d:g}' for d in durations)} s; "
        f"{len(results)} runs ({tracking_runs} tracking, {len(results) - tracking_runs} "
        "against the ankle); simulation wall time per run: median "
        f"{np.median(walls):.1f} s, max {np.max(walls):.1f} s"
        + (f"; whole reproduction {wall_time_s:.0f} s" if wall_time_s else "")
        + f". Code revision {_git_revision()}, Python {platform.python_version()}.",
        "",
        "Every value the paper leaves out (trajectory, boundary layer, B, Upsilon, eps, "
        "noise, disturbance, how the model is perturbed, the actual ankle) is fixed in "
        "`shared/design/scenarios.md` and held in `rspm_drake/scenarios/*.yaml`; nothing is "
        "tuned toward the paper's numbers. Controllers run at 1 kHz with a zero-order hold "
        "and see x and xdot (with noise where stated); their model is "
        "`perturbed(RobotParams.paper(), ...)`, the plant keeps the nominal robot. P of "
        "Eq. (50) is solved from the corrected equation (-B)ᵀP + P(-B) = -Υ (the printed "
        "form has no positive-definite solution): "
        f"P = {format_gain(pc.P)} for B = {format_gain(pc.backstepping)}, "
        f"Υ = {format_gain(pc.upsilon)}.",
        "",
    ]


def _figure_lines(figures: Sequence[str]) -> list[str]:
    return [
        "## Figures",
        "",
        *[f"- [{name}]({name})" for name in figures],
        "",
        "Figs. 11, 17(a) and 19 of the paper are not published numerically; the trajectory, "
        "the disturbance and the actual ankle here are those of scenarios.md. Run folders "
        "(scenario, metrics, logged t, x, x_d, tau and the other signals) are under `runs/`.",
        "",
    ]


def _summary(table_iv: Section, table_v: Section, wall_time_s: float | None) -> dict:
    """summary.json: the records and the findings as data, the figures, the wall time."""
    return {
        "records": [dataclasses.asdict(r) for r in table_iv.records],
        "claims": [finding_as_dict(f) for f in table_iv.findings],
        "table_v_records": [dataclasses.asdict(r) for r in table_v.records],
        "table_v_claims": [finding_as_dict(f) for f in table_v.findings],
        "figures": [*table_iv.figures, *table_v.figures],
        "wall_time_s": wall_time_s,
    }


def write_report(out: Path, results: Mapping, wall_time_s: float | None = None) -> Path:
    """Tables, figures, report.md and summary.json from the runs in ``results`` (Table IV
    and Table V).

    Parameters
    ----------
    out : Path
        The output folder (the report goes there, next to ``runs/``).
    results : mapping
        ``{(scenario name, controller name): RunResult}``
        (:func:`~rspm_drake.reports.runs.load_results`).
    wall_time_s : float, optional
        The whole job's wall time, s, for the overview; None keeps that of an earlier
        ``summary.json`` in ``out``.

    Returns
    -------
    Path
        The path of report.md.
    """
    out.mkdir(parents=True, exist_ok=True)
    if wall_time_s is None and (out / "summary.json").exists():  # a rebuilt report keeps it
        wall_time_s = json.loads((out / "summary.json").read_text()).get("wall_time_s")
    tracking = {k: r for k, r in results.items() if not is_ankle_result(r)}
    table_iv = table_iv_section(tracking, out) if tracking else EMPTY_SECTION
    table_v = table_v_section(results, out)
    lines = [
        *_overview_lines(results, len(tracking), wall_time_s),
        *table_iv.lines,
        *table_v.lines,
        *_verification_lines(out),
        *_campaign_lines(out),
        *_figure_lines([*table_iv.figures, *table_v.figures]),
    ]
    report = out / "report.md"
    write_text_atomic(report, "\n".join(lines))
    summary = _summary(table_iv, table_v, wall_time_s)
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2, default=float) + "\n")
    return report


def reproduce(
    out,
    *,
    workers: int = DEFAULT_WORKERS,
    duration_s: float | None = None,
    plant: str | None = None,
    overwrite: bool = False,
    progress: bool = True,
    runs: Sequence[Scenario] | None = None,
    niceness: int = 0,
) -> Path:
    """Run everything (or ``runs``) and write the report.

    Parameters
    ----------
    out : str or Path
        The output folder: the report, its tables and figures, and ``runs/``.
    workers : int
        Processes that simulate in parallel (1: in this process).
    duration_s, plant : optional
        Override every run's duration (s) and plant ("prototype", "explicit" or "mujoco").
    overwrite : bool
        Replace existing run folders instead of refusing.
    progress : bool
        Show a progress bar on stderr.
    runs : sequence of Scenario, optional
        The runs to make; by default :func:`~rspm_drake.reports.runs.all_runs`.
    niceness : int
        > 0: the simulating processes yield the cores to a job beside them
        (:func:`~rspm_drake.reports.runs.run_all`).

    Returns
    -------
    Path
        The path of report.md.

    Raises
    ------
    FileExistsError
        A run folder exists and ``overwrite`` is false.
    """
    out = Path(out)
    start = time.perf_counter()
    run_all(
        out,
        all_runs() if runs is None else runs,
        workers=workers,
        duration_s=duration_s,
        plant=plant,
        overwrite=overwrite,
        progress=progress,
        niceness=niceness,
    )
    results = load_results(out)
    return write_report(out, results, time.perf_counter() - start)


# -- the command line -------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The options of ``rspm reproduce``."""
    parser = argparse.ArgumentParser(
        prog="rspm reproduce",
        description="Run the paper's experiments and write the Table IV and Table V report.",
    )
    parser.add_argument("--out", required=True, help="output directory (report + runs/)")
    parser.add_argument(
        "--workers", type=int, default=DEFAULT_WORKERS, help="parallel processes (default 2)"
    )
    parser.add_argument(
        "--plant",
        choices=PLANT_KINDS,
        help="override the plant (mujoco needs pip install -e '.[mujoco]')",
    )
    parser.add_argument("--duration", type=float, metavar="S", help="override every duration_s")
    parser.add_argument("--overwrite", action="store_true", help="replace existing run folders")
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="do not simulate: rebuild the report from the run folders under --out",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--no-verify",
        action="store_true",
        help="skip the stability-verification report (rspm verify) into OUT/verification",
    )
    return parser


def run_verification_into(out: Path, overwrite: bool, quiet: bool) -> Path:
    """``rspm verify`` into ``out / "verification"``, which the report then links.

    Parameters
    ----------
    out : Path
        The reproduction's output folder.
    overwrite : bool
        Replace an existing ``verification`` folder instead of refusing.
    quiet : bool
        No progress messages on stderr.

    Returns
    -------
    Path
        The verification folder (restored from the result cache when the same code and
        configuration made it before) or its report.
    """
    target = out / "verification"
    check_writable(target, overwrite)  # before minutes of work
    return verification.cached_report(verification.VerifyConfig(), target, overwrite, quiet)[0]


# The runs' niceness while the verification runs beside them: the verification (its main
# process and its second-core worker) is the longer job, so the runs take what it leaves.
RUNS_NICENESS = 10


def _in_own_group(function, *args) -> None:
    """``function(*args)`` in a process group of its own (a background process's target), so
    that :func:`_stop` ends it with every process it started; SIGTERM ends it through its
    clean-up (a staging folder is removed)."""
    if hasattr(os, "setpgid"):  # a group, not a session: one scheduling group with the runs,
        os.setpgid(0, 0)  # so that their niceness counts against it (Linux autogroups)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    function(*args)


def _stop(process) -> None:
    """End a background process started on :func:`_in_own_group` and everything it started."""
    if process.is_alive():
        if hasattr(os, "killpg"):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGTERM)
        else:
            process.terminate()
    process.join()


@contextlib.contextmanager
def _terminate_as_exit(first=None):
    """SIGTERM stops the job as Ctrl-C does: ``first()`` (ending the verification beside the
    runs, so that the runs under way finish at full speed), then SystemExit (no new run
    starts, nothing is left half-written); the handler before is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(*_):
        if first is not None:
            first()
        sys.exit(143)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _report_from_args(args, out: Path) -> Path:
    """Rebuild the report from the run folders (``--report-only``), or run and write it:
    the verification in a process of its own from the start, the runs beside it."""
    if args.report_only:
        results = load_results(out)
        if not results:
            raise ValueError(f"no run folders under {out / 'runs'}")
        return write_report(out, results)
    start = time.perf_counter()
    check_run_folders(out, all_runs(), args.overwrite)  # both refusals before any work
    if args.no_verify:
        return _reproduce_from_args(args, out, niceness=0)
    check_writable(out / "verification", args.overwrite)
    context = multiprocessing.get_context("spawn")  # a fresh interpreter, as the runs'
    process = context.Process(
        target=_in_own_group,
        args=(run_verification_into, out, args.overwrite, args.no_progress),
        name="rspm-verify",
    )
    process.start()
    with _terminate_as_exit(first=lambda: _stop(process)):
        try:
            _reproduce_from_args(args, out, niceness=RUNS_NICENESS)
            process.join()
        finally:
            _stop(process)
    if process.exitcode != 0:
        raise SimulationError(
            f"the verification stopped with exit code {process.exitcode} (its error is above); "
            f"the runs and their report are in {out}"
        )
    return write_report(out, load_results(out), time.perf_counter() - start)  # with the link


def _reproduce_from_args(args, out: Path, niceness: int) -> Path:
    return reproduce(
        out,
        workers=args.workers,
        duration_s=args.duration,
        plant=args.plant,
        overwrite=args.overwrite,
        progress=not args.no_progress,
        niceness=niceness,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``rspm reproduce --out DIR``: 0 on success, 2 on bad input or existing runs, 1 when the
    verification failed."""
    args = build_parser().parse_args(argv)
    out = Path(args.out)
    try:
        if args.workers < 1:
            raise ValueError(f"--workers = {args.workers}; expected >= 1")
        with _terminate_as_exit():
            report = _report_from_args(args, out)
    except (ValueError, FileExistsError) as e:
        print(f"rspm reproduce: error: {e}", file=sys.stderr)
        return 2
    except SimulationError as e:
        print(f"rspm reproduce: error: {e}", file=sys.stderr)
        return 1
    for table in ("table_iv.md", "table_v.md"):
        if (out / table).exists():
            print((out / table).read_text())
    print(f"report: {report}")
    return 0
