"""Table V of the reproduction (Section 7): the PC against the ankle resistance.

:func:`table_v_records` turns the runs against the ankle (``rspm_drake/scenarios/ankle_*.yaml``
and the literal-PC companions) into one :class:`TableVRecord` each, case by case (the rows
of ``table_v.csv``); :func:`table_v_claims` judges the paper's Table V claims from those
records and returns one :class:`~rspm_drake.reports.findings.ClaimFinding` each;
:func:`table_v_markdown` prints the records, nominal model next to the uncertain one. The
discussion is in ``table_v_discussion``, the figures in ``table_v_figures``. Everything is
computed from the runs; nothing is tuned.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from rspm_drake.model.ankle import TABLE_V_CASES
from rspm_drake.paper import (
    CASE_1_LPM_AND_RLPM_ALIKE,
    CASE_2_RLPM_REDUCES_ERROR,
    CASES_3_4_UNSTABLE_WITHOUT_OBSERVER,
    OBSERVER_ESTIMATES_RESISTANCE,
    RLPM_ERROR_BELOW_BOUND,
    RLPM_ERROR_BOUND_DEG,
    Claim,
)
from rspm_drake.reports.findings import ClaimFinding, by_parts
from rspm_drake.reports.measures import TRANSIENT_S, max_error_after, observer_gaps, rms
from rspm_drake.tables import MISSING, format_number, markdown_table
from rspm_drake.verdicts import DOES_NOT_HOLD, HOLDS, HOLDS_IN_PART, NOT_RUN

COMPENSATIONS = ("none", "lpm", "rlpm")
COMPENSATION_TITLES = {"none": "PC alone", "lpm": "PC + LPM", "rlpm": "PC + RLPM"}
MODELS = ("nominal", "uncertain")
# "nominal": the exact model (without the foot) and no noise; "uncertain": anything else (the
# shipped files: the Table IV upper-bound model and its noise).
MODEL_TITLES = {"nominal": "nominal model", "uncertain": "upper-bound model + noise"}

# How the claims are judged. LPM and RLPM "differ little" while their max errors are within
# this factor; the RLPM reduces the error "significantly" by at least the same factor.
SIMILAR_ERROR_FACTOR = 2.0
# The observer "estimates" a torque when the RMS gap to it (after 10/K) is below this
# fraction of the RMS of tau_e.
OBSERVER_GAP_FRACTION = 0.1


def is_ankle_result(result) -> bool:
    """Whether the run is one against the ankle (a Table V run)."""
    return result.scenario.ankle is not None


def run_key(result) -> tuple[int, str, str, str] | None:
    """(case, model, compensation, variant) of a Table V run; None for any other run."""
    scenario = result.scenario
    if scenario.ankle is None or scenario.ankle.lpm_case is None:
        return None
    exact = (scenario.model.inertia_scale, scenario.model.kinematic_scale) == (1.0, 1.0)
    model = "nominal" if exact and scenario.noise.percent_of_peak == 0.0 else "uncertain"
    return (
        scenario.ankle.lpm_case,
        model,
        scenario.controller.compensation,
        scenario.gains().variant,
    )


def index_results(results: Mapping) -> dict:
    """Table V runs keyed by (case, model, compensation, variant).

    The PC alone uses no LPM: its one run (case 1's file) stands for every case.
    """
    table = {}
    for result in results.values():
        key = run_key(result)
        if key is not None:
            table[key] = result
    for (_, model, compensation, variant), result in list(table.items()):
        if compensation == "none":
            for other in TABLE_V_CASES:
                table.setdefault((other, model, "none", variant), result)
    return table


# -- the records ------------------------------------------------------------------------------
@dataclass(frozen=True)
class TableVRecord:
    """One run against the ankle, as ``table_v.csv`` lists it (one column per field)."""

    case: int | str  # Table V case, or "any" for the PC alone (no LPM)
    lpm_f0_nm: float | None  # the case's LPM (None without one)
    lpm_k_dorsi_nm_per_deg: float | None
    lpm_k_plantar_nm_per_deg: float | None
    model: str  # one of MODELS
    compensation: str  # one of COMPENSATIONS
    variant: str  # the PC's variant: "proof" or "literal"
    run: str  # run name (scenario/controller)
    stable: bool
    end_time_s: float  # when the run ended (its duration unless it diverged)
    reason: str  # the stability verdict's reason
    max_error_deg: float  # max ‖x_d − x‖; NaN without metrics
    mean_error_deg: float
    time_of_max_error_s: float
    max_error_after_2s_deg: float  # max ‖x_d − x‖ after TRANSIENT_S
    peak_torque_nm: float
    torque_variation_nm_per_s: float
    observer_rms_gap_to_tau_e_nm: float  # RMS ‖xi_e − tau_e‖ after 10/K (NaN: no observer)
    observer_rms_gap_to_target_nm: float  # RMS ‖xi_e − (tau_e − d)‖ after 10/K
    wall_time_s: float  # simulation wall time (machine-dependent)
    plant: str
    duration_s: float
    rms_ankle_tau_e_nm: float = field(default=float("nan"), metadata={"csv": False})


def table_v_record(result, case: int, compensation: str, model: str, variant: str):
    """The record of one Table V run (``case`` is that of its key).

    Parameters
    ----------
    result : RunResult
        The run against the ankle.
    case : int
        Its Table V case (its LPM); recorded as "any" for the PC alone.
    compensation : str
        One of ``COMPENSATIONS``.
    model : str
        One of ``MODELS``.
    variant : str
        The PC's variant, "proof" or "literal".

    Returns
    -------
    TableVRecord
    """
    m = result.metrics
    nan = float("nan")
    lpm = TABLE_V_CASES[case] if compensation != "none" else None
    gap_tau_e, gap_target = observer_gaps(result)
    tau_e = result.signals.get("ankle_tau_e")
    return TableVRecord(
        case=case if lpm is not None else "any",
        lpm_f0_nm=lpm.f0_nm if lpm is not None else None,
        lpm_k_dorsi_nm_per_deg=lpm.k_dorsi_nm_per_deg if lpm is not None else None,
        lpm_k_plantar_nm_per_deg=lpm.k_plantar_nm_per_deg if lpm is not None else None,
        model=model,
        compensation=compensation,
        variant=variant,
        run=result.scenario.run_name,
        stable=result.stable,
        end_time_s=result.verdict.end_time_s,
        reason=result.verdict.reason,
        max_error_deg=m.max_error_deg if m else nan,
        mean_error_deg=m.mean_error_deg if m else nan,
        time_of_max_error_s=m.time_of_max_error_s if m else nan,
        max_error_after_2s_deg=max_error_after(result, TRANSIENT_S),
        peak_torque_nm=m.peak_torque_nm if m else nan,
        torque_variation_nm_per_s=m.torque_variation_nm_per_s if m else nan,
        observer_rms_gap_to_tau_e_nm=gap_tau_e,
        observer_rms_gap_to_target_nm=gap_target,
        wall_time_s=result.wall_time_s,
        plant=result.scenario.plant.kind,
        duration_s=result.scenario.duration_s,
        rms_ankle_tau_e_nm=rms(tau_e) if tau_e is not None else nan,
    )


def table_v_records(results: Mapping) -> list[TableVRecord]:
    """One record per Table V run (and the literal companions): the proof variant first,
    then nominal before uncertain, case by case, compensations in order."""
    table = index_results(results)
    order = {c: i for i, c in enumerate(COMPENSATIONS)}
    records = []
    for key in sorted(
        table,
        key=lambda k: (k[3] != "proof", MODELS.index(k[1]), k[0], order[k[2]]),
    ):
        case, model, compensation, variant = key
        result = table[key]
        if compensation == "none" and result.scenario.ankle.lpm_case != case:
            continue  # the shared PC-alone run is recorded once
        records.append(table_v_record(result, case, compensation, model, variant))
    return records


def index_records(records: Sequence[TableVRecord]) -> dict[tuple, TableVRecord]:
    """The records keyed by (case, model, compensation, variant); case "any" for none."""
    return {(r.case, r.model, r.compensation, r.variant): r for r in records}


def describe(record: TableVRecord | None) -> str:
    """A run in words: "not run", "unstable at t = ..." or its max error (and after 2 s)."""
    if record is None:
        return "not run"
    if not record.stable:
        return f"unstable at t = {record.end_time_s:.2f} s"
    return (
        f"{record.max_error_deg:.3f}° max ({record.max_error_after_2s_deg:.3f}° after "
        f"{TRANSIENT_S:g} s)"
    )


# -- the table --------------------------------------------------------------------------------
def _stable_text(record: TableVRecord | None) -> str:
    if record is None:
        return "not run"
    return "yes" if record.stable else f"**no** (t = {record.end_time_s:.2f} s)"


def case_label(case) -> str:
    """The case column: the case number and its LPM (F0, Kdf, Kpf)."""
    if case == "any":
        return "any (no LPM used)"
    lpm = TABLE_V_CASES[case]
    return f"{case} ({lpm.f0_nm:g}, {lpm.k_dorsi_nm_per_deg:g}, {lpm.k_plantar_nm_per_deg:g})"


def _model_cells(record: TableVRecord | None) -> list[str]:
    if record is None:
        return [MISSING, MISSING, MISSING, "not run"]
    return [
        format_number(record.max_error_deg),
        format_number(record.mean_error_deg),
        format_number(record.max_error_after_2s_deg),
        _stable_text(record),
    ]


def table_v_markdown(records: Sequence[TableVRecord], variant: str = "proof", models=MODELS) -> str:
    """Table V results of ``variant``: per case and compensation, one group of columns per
    model (nominal next to uncertain + noise).

    Parameters
    ----------
    records : sequence of TableVRecord
        The runs (:func:`table_v_records`); the rows follow their order.
    variant : str
        The PC's variant whose records are shown, "proof" or "literal".
    models : sequence of str
        Names of ``MODELS``, one group of columns each ("not run" cells where a model has no
        record).
    """
    by_key = {(r.case, r.compensation, r.model): r for r in records if r.variant == variant}
    header = ["case (F0 N·m, Kdf, Kpf N·m/deg)", "compensation"]
    for m in models:
        header += [
            f"{MODEL_TITLES[m]}: max ‖e‖ °",
            "mean ‖e‖ °",
            f"max after {TRANSIENT_S:g} s °",
            "stable",
        ]
    rows = []
    seen = []
    for r in records:
        row_key = (r.case, r.compensation)
        if r.variant != variant or row_key in seen:
            continue
        seen.append(row_key)
        cells = [c for model in models for c in _model_cells(by_key.get((*row_key, model)))]
        rows.append([case_label(r.case), COMPENSATION_TITLES[r.compensation], *cells])
    return markdown_table(header, rows) + "\n"


# -- the claims -------------------------------------------------------------------------------
def _per_model(claim: Claim, index: Mapping, check: Callable) -> ClaimFinding:
    """A claim judged model by model: ``check(index, model)`` gives each model's verdict,
    reason, evidence and numbers, or None when its runs are missing."""
    parts = []
    for model in MODELS:
        judged = check(index, model)
        if judged is not None:
            verdict, reason, evidence, numbers = judged
            parts.append(
                ClaimFinding(
                    claim=claim.text,
                    source=claim.source,
                    verdict=verdict,
                    evidence=evidence,
                    numbers=numbers,
                    reason=reason,
                    part=MODEL_TITLES[model],
                )
            )
    return by_parts(claim.text, claim.source, parts)


def _proof(index: Mapping, case: int, model: str, compensation: str) -> TableVRecord | None:
    return index.get((case, model, compensation, "proof"))


def _case_1(index: Mapping, model: str):
    lpm, rlpm = _proof(index, 1, model, "lpm"), _proof(index, 1, model, "rlpm")
    if lpm is None or rlpm is None:
        return None
    evidence = f"LPM {describe(lpm)}, RLPM {describe(rlpm)}"
    if not (lpm.stable and rlpm.stable):
        return DOES_NOT_HOLD, "a run is unstable", evidence, {}
    ratio = lpm.max_error_deg / rlpm.max_error_deg
    numbers = {"lpm_max_error_deg": lpm.max_error_deg, "rlpm_max_error_deg": rlpm.max_error_deg}
    small = max(lpm.max_error_deg, rlpm.max_error_deg) < RLPM_ERROR_BOUND_DEG
    if small and ratio < SIMILAR_ERROR_FACTOR:
        return HOLDS, "", evidence, numbers
    if small:
        reason = (
            f"both stable and below {RLPM_ERROR_BOUND_DEG}°, but the RLPM's max error is "
            f"×{ratio:.0f} smaller"
        )
        return HOLDS_IN_PART, reason, evidence, numbers
    return HOLDS_IN_PART, "both stable, but the LPM's error is not small", evidence, numbers


def _case_2(index: Mapping, model: str):
    lpm, rlpm = _proof(index, 2, model, "lpm"), _proof(index, 2, model, "rlpm")
    if lpm is None or rlpm is None:
        return None
    evidence = f"LPM {describe(lpm)}, RLPM {describe(rlpm)}"
    if not lpm.stable:
        return DOES_NOT_HOLD, "the LPM alone is unstable", evidence, {}
    if not rlpm.stable:
        return DOES_NOT_HOLD, "the RLPM is unstable", evidence, {}
    ratio = lpm.max_error_deg / rlpm.max_error_deg
    ratio_late = lpm.max_error_after_2s_deg / rlpm.max_error_after_2s_deg
    evidence += f" (×{ratio:.1f} smaller with the RLPM; ×{ratio_late:.0f} after {TRANSIENT_S:g} s)"
    numbers = {"reduction_factor": ratio, "reduction_factor_after_transient": ratio_late}
    if ratio >= SIMILAR_ERROR_FACTOR:
        return HOLDS, "", evidence, numbers
    return DOES_NOT_HOLD, "no large reduction", evidence, numbers


def _cases_3_4_unstable(index: Mapping, model: str):
    lpm_runs = {case: _proof(index, case, model, "lpm") for case in (3, 4)}
    lpm_runs = {case: r for case, r in lpm_runs.items() if r is not None}
    if not lpm_runs:
        return None
    evidence = "; ".join(f"case {case} LPM {describe(r)}" for case, r in lpm_runs.items())
    unstable = [not r.stable for r in lpm_runs.values()]
    numbers = {f"case_{case}.stable": float(r.stable) for case, r in lpm_runs.items()}
    if all(unstable):
        return HOLDS, "", evidence, numbers
    if any(unstable):
        return HOLDS_IN_PART, "for one case only", evidence, numbers
    return DOES_NOT_HOLD, "the LPM alone is stable in both cases", evidence, numbers


def _rlpm_bound(index: Mapping, model: str):
    rlpm_runs = {case: _proof(index, case, model, "rlpm") for case in TABLE_V_CASES}
    rlpm_runs = {case: r for case, r in rlpm_runs.items() if r is not None}
    if not rlpm_runs:
        return None
    evidence = "; ".join(f"case {case} {describe(r)}" for case, r in rlpm_runs.items())
    below = all(r.stable and r.max_error_deg < RLPM_ERROR_BOUND_DEG for r in rlpm_runs.values())
    numbers = {f"case_{case}.max_error_deg": r.max_error_deg for case, r in rlpm_runs.items()}
    if below:
        return HOLDS, "in every case", evidence, numbers
    return DOES_NOT_HOLD, "not in every case", evidence, numbers


def observer_finding(index: Mapping) -> ClaimFinding:
    """The observer estimates the torque against the resistance despite noise and the
    uncertain model. "Estimates" is read as: the RMS gap after the transient is below a
    tenth of the RMS of what it tracks."""
    parts, numbers, follows_target, follows_tau_e = [], {}, [], []
    for case in TABLE_V_CASES:
        record = _proof(index, case, "uncertain", "rlpm")
        if record is None:
            continue
        gap_tau_e, gap_target = (
            record.observer_rms_gap_to_tau_e_nm,
            record.observer_rms_gap_to_target_nm,
        )
        rms_tau_e = record.rms_ankle_tau_e_nm
        parts.append(
            f"case {case}: RMS ‖ξ_e − τ_e‖ {gap_tau_e:.3f} N·m (RMS τ_e {rms_tau_e:.2f}), "
            f"RMS ‖ξ_e − (τ_e − d)‖ {gap_target:.4f} N·m"
        )
        numbers |= {
            f"case_{case}.gap_to_target_nm": gap_target,
            f"case_{case}.rms_tau_e_nm": rms_tau_e,
        }
        follows_target.append(bool(gap_target < OBSERVER_GAP_FRACTION * rms_tau_e))  # False: NaN
        follows_tau_e.append(bool(gap_tau_e < OBSERVER_GAP_FRACTION * rms_tau_e))
    reason = ""
    if not parts:
        verdict = NOT_RUN
    elif all(follows_tau_e):
        verdict, reason = HOLDS, "ξ_e follows τ_e"
    elif all(follows_target):
        verdict, reason = (
            HOLDS_IN_PART,
            (
                "for what the observer can estimate, ξ_e follows τ_e − d (the resistance error "
                "plus the model's mismatch, foot included), not τ_e alone"
            ),
        )
    else:
        verdict, reason = (
            DOES_NOT_HOLD,
            ("not in every case (or cannot be checked: no observer target logged)"),
        )
    evidence = "; ".join(parts) + (
        f" (upper-bound model + noise; 'follows' = RMS gap below "
        f"{100 * OBSERVER_GAP_FRACTION:g} % of RMS τ_e, after 10/K)"
    )
    claim = OBSERVER_ESTIMATES_RESISTANCE
    return ClaimFinding(
        claim=claim.text,
        source=claim.source,
        verdict=verdict,
        evidence=evidence,
        numbers=numbers,
        reason=reason,
    )


def table_v_claims(records: Sequence[TableVRecord]) -> list[ClaimFinding]:
    """The paper's Table V claims (``rspm_drake.paper``), each judged from the records.

    Parameters
    ----------
    records : Sequence[TableVRecord]
        The Table V runs' records (:func:`table_v_records`); a claim whose runs are missing
        is "not run".

    Returns
    -------
    list[ClaimFinding]
        Cases 1 and 2, cases 3-4 without the observer and the RLPM bound, each judged model
        by model (its ``parts``), then the observer's estimate (upper-bound model + noise).
    """
    index = index_records(records)
    return [
        _per_model(CASE_1_LPM_AND_RLPM_ALIKE, index, _case_1),
        _per_model(CASE_2_RLPM_REDUCES_ERROR, index, _case_2),
        _per_model(CASES_3_4_UNSTABLE_WITHOUT_OBSERVER, index, _cases_3_4_unstable),
        _per_model(RLPM_ERROR_BELOW_BOUND, index, _rlpm_bound),
        observer_finding(index),
    ]
