"""Table IV of the reproduction (Section 8.2): the runs' records and the paper's claims checked.

:func:`table_records` turns the tracking runs into one :class:`TableIvRecord` each (the
rows of ``table_iv.csv``, with the paper's numbers beside them where Table IV has them);
:func:`claims` judges the paper's Table IV claims from those records and returns one
:class:`~rspm_drake.reports.findings.ClaimFinding` each; :func:`markdown_table` prints the
records. The discussion is in ``table_iv_discussion``, the figures in ``table_iv_figures``,
and ``rspm reproduce`` (``reproduction``) runs everything and writes the report.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from rspm_drake import tables
from rspm_drake.paper import (
    CONTROLLERS,
    IDEAL_SAME_LEVEL,
    NOISE_HARDLY_INCREASES_ERROR,
    PC_LOWEST_ERROR,
    REDUCTION_CLAIMS,
    TABLE_IV,
    TABLE_IV_ROWS,
    TDE_TORQUE_OSCILLATES_WITH_NOISE,
    ReductionClaim,
)
from rspm_drake.reports.findings import ClaimFinding, by_parts
from rspm_drake.reports.measures import TRANSIENT_S, max_error_after
from rspm_drake.tables import format_number, format_percent
from rspm_drake.verdicts import (
    CANNOT_BE_CHECKED,
    DOES_NOT_HOLD,
    HOLDS,
    HOLDS_BY_A_WIDER_MARGIN,
    HOLDS_IN_PART,
    HOLDS_QUALITATIVELY,
    NOT_RUN,
)

ROW_TITLES = {
    "ideal": "ideal conditions (baseline)",
    "upper_bound": "upper-bound uncertainty + noise",
    "lower_bound": "lower-bound uncertainty + noise",
    "disturbance": "external disturbance",
    "inversion_eversion": "inversion/eversion, upper bound + noise",
    "upper_bound_no_noise": "upper-bound uncertainty, no noise",
    "lower_bound_no_noise": "lower-bound uncertainty, no noise",
}
CONTROLLER_TITLES = {
    "ctc": "CTC",
    "smc": "SMC",
    "smc_tde": "SMC + TDE",
    "pc": "PC (proof δa)",
    "pc_literal": "PC (literal δa)",
    "smc_chattering": "SMC, φ_b = 0.05",
}
# The rows of the reproduction beyond Table IV's (companions of the discussion).
OTHER_ROWS = (
    "ideal",
    "inversion_eversion",
    "upper_bound_no_noise",
    "lower_bound_no_noise",
)

# How the claims are judged (a claimed reduction: by its own rule, ``ReductionClaim.holds``).
# The TDE torque is "very oscillatory" when its total variation exceeds the other laws' by
# this factor, and the noise's doing when it exceeds its own without noise by the next one.
TDE_OSCILLATORY_FACTOR = 5.0
TDE_NOISE_FACTOR = 2.0
# Noise "hardly increases" the max error while noisy / noise-free stays below this.
NOISE_ERROR_RATIO = 1.2
# Ideal conditions: every max error below this (degrees) is negligible against 20°.
NEGLIGIBLE_ERROR_DEG = 0.05


@dataclass(frozen=True)
class TableIvRecord:
    """One tracking run, as ``table_iv.csv`` lists it (one column per field, in order)."""

    scenario: str  # scenario name (the Table IV row)
    controller: str  # controller name
    stable: bool
    end_time_s: float  # when the run ended (its duration unless it diverged)
    max_error_deg: float  # max ‖x_d − x‖; NaN without metrics
    paper_max_error_deg: float | None  # Table IV's, where it has the run
    max_error_rel_diff: float | None  # (sim − paper) / paper
    mean_error_deg: float
    paper_mean_error_deg: float | None
    mean_error_rel_diff: float | None
    rms_error_deg: float
    time_of_max_error_s: float
    max_error_after_2s_deg: float  # max ‖x_d − x‖ after TRANSIENT_S
    peak_torque_nm: float  # max |tau_i| over motors and time
    torque_variation_nm_per_s: float  # total variation of tau per second, sum over motors
    wall_time_s: float  # simulation wall time (machine-dependent)
    plant: str  # plant kind
    reason: str = field(default="", metadata={"csv": False})  # the stability verdict's reason


def _relative(simulated: float, paper: float) -> float:
    return (simulated - paper) / paper


def table_record(result) -> TableIvRecord:
    """The record of one tracking run, with the paper's numbers where Table IV has them."""
    m = result.metrics
    nan = float("nan")
    paper = TABLE_IV.get((result.scenario.name, result.scenario.controller.name))
    return TableIvRecord(
        scenario=result.scenario.name,
        controller=result.scenario.controller.name,
        stable=result.stable,
        end_time_s=result.verdict.end_time_s,
        max_error_deg=m.max_error_deg if m else nan,
        paper_max_error_deg=paper[0] if paper else None,
        max_error_rel_diff=_relative(m.max_error_deg, paper[0]) if paper and m else None,
        mean_error_deg=m.mean_error_deg if m else nan,
        paper_mean_error_deg=paper[1] if paper else None,
        mean_error_rel_diff=_relative(m.mean_error_deg, paper[1]) if paper and m else None,
        rms_error_deg=m.rms_error_deg if m else nan,
        time_of_max_error_s=m.time_of_max_error_s if m else nan,
        max_error_after_2s_deg=max_error_after(result, TRANSIENT_S),
        peak_torque_nm=m.peak_torque_nm if m else nan,
        torque_variation_nm_per_s=m.torque_variation_nm_per_s if m else nan,
        wall_time_s=result.wall_time_s,
        plant=result.scenario.plant.kind,
        reason=result.verdict.reason,
    )


def table_records(results: Mapping) -> list[TableIvRecord]:
    """One record per run, Table IV's rows first, then the others; controllers in the
    order of ``CONTROLLER_TITLES``."""
    rows = [*TABLE_IV_ROWS, *OTHER_ROWS]
    controllers = list(CONTROLLER_TITLES)

    def order(key):
        row, name = key
        return (
            rows.index(row) if row in rows else len(rows),
            controllers.index(name) if name in controllers else 99,
        )

    return [table_record(results[key]) for key in sorted(results, key=order)]


def index_records(records: Sequence[TableIvRecord]) -> dict[tuple[str, str], TableIvRecord]:
    """The records keyed by (scenario name, controller name)."""
    return {(r.scenario, r.controller): r for r in records}


# -- the tables -----------------------------------------------------------------------------
def _stable_text(record: TableIvRecord) -> str:
    return "yes" if record.stable else f"**no** (t = {record.end_time_s:.2f} s)"


# The columns of the two tables: beside the paper's numbers, and with the error's details.
PAPER_HEADER = (
    "scenario",
    "controller",
    "max ‖e‖ ° (sim)",
    "max ‖e‖ ° (paper)",
    "diff",
    "mean ‖e‖ ° (sim)",
    "mean ‖e‖ ° (paper)",
    "diff",
    "peak τ N·m",
    "TV N·m/s",
    "stable",
)
DETAIL_HEADER = (
    "scenario",
    "controller",
    "max ‖e‖ °",
    "at t s",
    "max ‖e‖ ° after 2 s",
    "mean ‖e‖ °",
    "RMS ‖e‖ °",
    "peak τ N·m",
    "TV N·m/s",
    "stable",
)


def _paper_cells(r: TableIvRecord) -> list[str]:
    return [
        format_number(r.max_error_deg),
        format_number(r.paper_max_error_deg),
        format_percent(r.max_error_rel_diff),
        format_number(r.mean_error_deg),
        format_number(r.paper_mean_error_deg),
        format_percent(r.mean_error_rel_diff),
        format_number(r.peak_torque_nm, 2),
        format_number(r.torque_variation_nm_per_s, 1),
        _stable_text(r),
    ]


def _detail_cells(r: TableIvRecord) -> list[str]:
    return [
        format_number(r.max_error_deg, 4),
        format_number(r.time_of_max_error_s, 2),
        format_number(r.max_error_after_2s_deg, 4),
        format_number(r.mean_error_deg, 4),
        format_number(r.rms_error_deg, 4),
        format_number(r.peak_torque_nm, 2),
        format_number(r.torque_variation_nm_per_s, 1),
        _stable_text(r),
    ]


def markdown_table(records: Sequence[TableIvRecord], rows: Sequence[str], with_paper: bool) -> str:
    """The records of ``rows`` as a Markdown table: beside the paper's numbers
    (``with_paper``) or with the error's details (time of the max, RMS, max after 2 s).

    Parameters
    ----------
    records : sequence of TableIvRecord
        The runs, in the table's order.
    rows : sequence of str
        The scenario names (Table IV rows) whose records are kept.
    with_paper : bool
        The paper's numbers beside the run's; else the details.
    """
    cells = _paper_cells if with_paper else _detail_cells
    lines = [
        [
            ROW_TITLES.get(r.scenario, r.scenario),
            CONTROLLER_TITLES.get(r.controller, r.controller),
            *cells(r),
        ]
        for r in records
        if r.scenario in rows
    ]
    return tables.markdown_table(PAPER_HEADER if with_paper else DETAIL_HEADER, lines) + "\n"


# -- the claims -----------------------------------------------------------------------------
def _max_error(index: Mapping, row: str, name: str) -> float | None:
    """The max error (degrees) of the run (row, name); None if it was not run (or has no
    metrics)."""
    record = index.get((row, name))
    if record is None or not np.isfinite(record.max_error_deg):
        return None
    return record.max_error_deg


def _mean_error(index: Mapping, row: str, name: str) -> float | None:
    record = index.get((row, name))
    if record is None or not np.isfinite(record.mean_error_deg):
        return None
    return record.mean_error_deg


def reduction_verdict(measured: float, claim: ReductionClaim) -> tuple[str, str]:
    """(verdict, reason) on ``claim`` with the reduction ``measured``, by the claim's rule
    (``ReductionClaim.holds``); a reduction smaller than that, but a reduction, holds only
    qualitatively."""
    if claim.holds(measured):
        wider = claim.holds_by_a_wider_margin(measured)
        return (HOLDS_BY_A_WIDER_MARGIN if wider else HOLDS), ""
    if measured > 0:
        return HOLDS_QUALITATIVELY, "a smaller reduction"
    return DOES_NOT_HOLD, ""


def reduction_finding(index: Mapping, claim: ReductionClaim) -> ClaimFinding:
    """A claimed reduction of the max error norm, judged from the records.

    Parameters
    ----------
    index : Mapping
        Records keyed by (scenario name, controller name) (:func:`index_records`).
    claim : ReductionClaim
        The paper's claim (``rspm_drake.paper.REDUCTION_CLAIMS``).

    Returns
    -------
    ClaimFinding
        ``numbers["measured"]`` = 1 − max‖e‖(better) / max‖e‖(worse) when both runs are
        stable ("cannot be checked" otherwise, "not run" without them), beside the claimed
        fraction and the one Table IV's own numbers give (``"table_iv"``).
    """
    better, worse = index.get((claim.row, claim.better)), index.get((claim.row, claim.worse))
    table_value = 1 - TABLE_IV[(claim.row, claim.better)][0] / TABLE_IV[(claim.row, claim.worse)][0]
    a, b = _max_error(index, claim.row, claim.better), _max_error(index, claim.row, claim.worse)
    numbers = {"claimed": claim.fraction, "table_iv": table_value}
    reason = ""
    if better is None or worse is None:
        verdict, change = NOT_RUN, "not comparable"
    elif not (better.stable and worse.stable):
        verdict, reason, change = CANNOT_BE_CHECKED, "a run was unstable", "not comparable"
    else:
        measured = 1 - a / b
        verdict, reason = reduction_verdict(measured, claim)
        change = f"{100 * abs(measured):.1f} % {'less' if measured >= 0 else 'more'}"
        numbers |= {"measured": measured, "better_max_error_deg": a, "worse_max_error_deg": b}
    evidence = (
        f"{CONTROLLER_TITLES[claim.better]} {format_number(a)}° vs "
        f"{CONTROLLER_TITLES[claim.worse]} {format_number(b)}° max ‖e‖: {change} (claimed "
        f"{100 * claim.fraction:.1f} % less; the paper's Table IV gives {100 * table_value:.1f} %)"
    )
    return ClaimFinding(
        claim=claim.text,
        source=claim.source,
        verdict=verdict,
        evidence=evidence,
        numbers=numbers,
        reason=reason,
    )


def pc_lowest_finding(index: Mapping) -> ClaimFinding:
    """The PC has the lowest max and mean error in every Table IV row (bold in Table IV)."""
    lines, numbers, rows_complete, pc_lowest = [], {}, 0, 0
    for row in TABLE_IV_ROWS:
        names = [n for n in CONTROLLERS if (row, n) in TABLE_IV]
        maxima = {n: _max_error(index, row, n) for n in names}
        means = {n: _mean_error(index, row, n) for n in names}
        if any(v is None for v in maxima.values()):
            continue
        rows_complete += 1
        best_max, best_mean = min(maxima, key=maxima.get), min(means, key=means.get)
        pc_lowest += int(best_max == "pc" and best_mean == "pc")
        numbers |= {
            f"{row}.lowest_max_error_deg": maxima[best_max],
            f"{row}.pc_max_error_deg": maxima["pc"],
        }
        lines.append(
            f"{ROW_TITLES[row]}: lowest max {CONTROLLER_TITLES[best_max]} "
            f"({format_number(maxima[best_max])}°), lowest mean {CONTROLLER_TITLES[best_mean]} "
            f"({format_number(means[best_mean])}°)"
        )
    reason = ""
    if pc_lowest < rows_complete:
        verdict, reason = DOES_NOT_HOLD, "not in every row"
    elif rows_complete == 0:
        verdict = NOT_RUN
    elif rows_complete < len(TABLE_IV_ROWS):
        verdict, reason = CANNOT_BE_CHECKED, "a row was not run"
    else:
        verdict = HOLDS
    numbers |= {"rows_checked": rows_complete, "rows_where_pc_lowest": pc_lowest}
    claim = PC_LOWEST_ERROR
    return ClaimFinding(
        claim=claim.text,
        source=claim.source,
        verdict=verdict,
        evidence="; ".join(lines),
        numbers=numbers,
        reason=reason,
    )


def _tde_row_finding(index: Mapping, row: str) -> ClaimFinding | None:
    """The TDE torque claim in one uncertainty row; None if a run of it is missing."""
    claim = TDE_TORQUE_OSCILLATES_WITH_NOISE
    tde, quiet = index.get((row, "smc_tde")), index.get((f"{row}_no_noise", "smc_tde"))
    others = [index.get((row, n)) for n in ("ctc", "smc", "pc")]
    if tde is None or quiet is None or any(o is None for o in others):
        return None
    title = ROW_TITLES[row]
    unstable = [r for r in (tde, quiet, *others) if not r.stable]
    if unstable:
        reason = ", ".join(
            f"{r.scenario}/{r.controller} unstable (t = {r.end_time_s:.2f} s, {r.reason})"
            for r in unstable
        )
        return ClaimFinding(
            claim=claim.text,
            source=claim.source,
            verdict=CANNOT_BE_CHECKED,
            reason=reason,
            part=title,
        )
    tv, tv_quiet = tde.torque_variation_nm_per_s, quiet.torque_variation_nm_per_s
    tv_other = max(o.torque_variation_nm_per_s for o in others)
    oscillatory = tv > TDE_OSCILLATORY_FACTOR * tv_other
    from_noise = tv > TDE_NOISE_FACTOR * tv_quiet
    reason = ""
    if oscillatory and from_noise:
        verdict = HOLDS
    elif oscillatory:
        verdict = HOLDS_IN_PART
        reason = (
            f"the torque oscillates (×{tv / tv_other:.0f} the others' variation) but as much "
            "without noise: not the noise's doing"
        )
    elif from_noise:
        verdict = HOLDS_QUALITATIVELY
        reason = (
            f"noise raises the TDE torque variation ×{tv / tv_quiet:.1f} (to "
            f"×{tv / tv_other:.1f} the others'), a visible but small oscillation"
        )
    else:
        verdict = DOES_NOT_HOLD
    evidence = (
        f"TDE torque variation {tv:.1f} N·m/s (without noise {tv_quiet:.1f}) vs at most "
        f"{tv_other:.1f} for CTC/SMC/PC, peak {tde.peak_torque_nm:.2f} N·m"
    )
    numbers = {
        "tde_torque_variation_nm_per_s": tv,
        "tde_torque_variation_without_noise_nm_per_s": tv_quiet,
        "others_max_torque_variation_nm_per_s": tv_other,
    }
    return ClaimFinding(
        claim=claim.text,
        source=claim.source,
        verdict=verdict,
        evidence=evidence,
        numbers=numbers,
        reason=reason,
        part=title,
    )


def tde_noise_finding(index: Mapping) -> ClaimFinding:
    """With noise the SMC + TDE torque oscillates, because of the noise (Figs. 15-16),
    judged row by row (upper and lower bound)."""
    parts = [_tde_row_finding(index, row) for row in ("upper_bound", "lower_bound")]
    claim = TDE_TORQUE_OSCILLATES_WITH_NOISE
    return by_parts(claim.text, claim.source, [p for p in parts if p is not None])


def noise_finding(index: Mapping) -> ClaimFinding:
    """Noise hardly increases the max error: noisy / noise-free runs of the uncertainty rows."""
    ratios = {}
    for row in ("upper_bound", "lower_bound"):
        for name in CONTROLLERS:
            noisy, quiet = _max_error(index, row, name), _max_error(index, f"{row}_no_noise", name)
            if noisy is not None and quiet is not None:
                ratios[f"{row} {CONTROLLER_TITLES[name]}"] = noisy / quiet
    if not ratios:
        verdict, reason = NOT_RUN, ""
    elif all(ratio <= NOISE_ERROR_RATIO for ratio in ratios.values()):
        verdict, reason = HOLDS, ""
    else:
        verdict, reason = DOES_NOT_HOLD, "not for every controller"
    evidence = "max ‖e‖ with noise / without: " + ", ".join(
        f"{label} ×{ratio:.3f}" for label, ratio in ratios.items()
    )
    claim = NOISE_HARDLY_INCREASES_ERROR
    return ClaimFinding(
        claim=claim.text,
        source=claim.source,
        verdict=verdict,
        evidence=evidence,
        numbers=ratios,
        reason=reason,
    )


def ideal_finding(index: Mapping) -> ClaimFinding:
    """In ideal conditions every controller tracks at the same (negligible) level."""
    claim = IDEAL_SAME_LEVEL
    ideal = {n: _max_error(index, "ideal", n) for n in CONTROLLERS}
    if any(v is None for v in ideal.values()):
        return ClaimFinding(claim=claim.text, source=claim.source, verdict=NOT_RUN)
    worst = max(ideal.values())
    negligible = worst < NEGLIGIBLE_ERROR_DEG
    evidence = ", ".join(f"{CONTROLLER_TITLES[n]} {v:.4f}°" for n, v in ideal.items()) + (
        f" max ‖e‖ (spread ×{worst / min(ideal.values()):.1f}; the amplitude is 20°)"
    )
    verdict, reason = (HOLDS, "every error is negligible") if negligible else (DOES_NOT_HOLD, "")
    return ClaimFinding(
        claim=claim.text,
        source=claim.source,
        verdict=verdict,
        evidence=evidence,
        numbers=ideal,
        reason=reason,
    )


def claims(records: Sequence[TableIvRecord]) -> list[ClaimFinding]:
    """The paper's Table IV claims (``rspm_drake.paper``), each judged from the records.

    Parameters
    ----------
    records : Sequence[TableIvRecord]
        The tracking runs' records (:func:`table_records`); a claim whose runs are missing
        is "not run".

    Returns
    -------
    list[ClaimFinding]
        The reduction claims (in the order of ``REDUCTION_CLAIMS``), then the PC's lowest
        error, the TDE torque with noise (row by row), the noise and the ideal rows.
    """
    index = index_records(records)
    return [
        *(reduction_finding(index, claim) for claim in REDUCTION_CLAIMS),
        pc_lowest_finding(index),
        tde_noise_finding(index),
        noise_finding(index),
        ideal_finding(index),
    ]


def abstract_versus_table_note() -> str:
    """The abstract's reduction and the one Table IV's own numbers give disagree."""
    claim = REDUCTION_CLAIMS[0]
    better, worse = TABLE_IV[(claim.row, claim.better)][0], TABLE_IV[(claim.row, claim.worse)][0]
    return (
        f"Note: the {claim.source}'s {100 * claim.fraction:g} % and Table IV disagree with each "
        f"other: Table IV gives {100 * (1 - better / worse):.1f} % ({better:g}° vs {worse:g}°)."
    )
