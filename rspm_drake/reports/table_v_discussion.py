"""What the Table V runs show, in words: the report's "Table V: what the reproduction shows".

Each point is one function of the runs indexed by (case, model, compensation, variant)
(``table_v.index_results``) and of their records (``table_v.index_records``) that returns
a paragraph, or "" when the runs it needs are missing; :func:`table_v_discussion` joins
them. The explanations come from the gains and the models
(``rspm_drake.analysis.predictions.pc_stiffness_margin``), never from the paper's numbers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from rspm_drake.analysis.predictions import pc_stiffness_margin
from rspm_drake.model.ankle import TABLE_V_CASES, AnkleParams
from rspm_drake.model.dynamics import dynamics_terms
from rspm_drake.model.signals import noise_amplitudes
from rspm_drake.reports.measures import TRANSIENT_S, rms
from rspm_drake.reports.table_v import (
    COMPENSATION_TITLES,
    COMPENSATIONS,
    MODEL_TITLES,
    MODELS,
    TableVRecord,
    describe,
    index_records,
    index_results,
)
from rspm_drake.tables import format_number

__all__ = [
    "control_effort_paragraph",
    "literal_variant_paragraph",
    "lpm_stability_paragraph",
    "observer_noise_text",
    "observer_paragraph",
    "peak_times_paragraph",
    "stiffness_mismatch",
    "table_v_discussion",
    "uncertain_versus_nominal_paragraph",
]


def stiffness_mismatch(case: int, ankle: AnkleParams | None = None) -> tuple[float, float]:
    """LPM minus actual stiffness (N·m/deg) on the dorsi and plantar branches of a case."""
    ankle = AnkleParams() if ankle is None else ankle
    lpm = TABLE_V_CASES[case]
    return (
        lpm.k_dorsi_nm_per_deg - ankle.k_dorsi_nm_per_deg,
        lpm.k_plantar_nm_per_deg - ankle.k_plantar_nm_per_deg,
    )


def observer_noise_text(result) -> str:
    """How much of the measurement noise reaches xi_e: K Ĥ times the xdot noise, at most."""
    scenario = result.scenario
    amplitude = noise_amplitudes(scenario.desired_trajectory(), scenario.noise.percent_of_peak)
    model = scenario.controller_model()
    h_norm = np.linalg.norm(dynamics_terms(model, np.zeros(3), np.zeros(3)).H, 2)
    through = scenario.ankle.observer_gain * h_norm * float(np.linalg.norm(amplitude[3:]))
    return (
        f"The noise on ẋ (amplitude {float(amplitude[3]):.2g} rad/s per component) enters ξ_e "
        f"directly through the K Ĥ ẋ term of Eq. (60), about {through:.1e} N·m, against an "
        f"RMS τ_e of {rms(result.signals['ankle_tau_e']):.2f} N·m (the integral term filters "
        "the rest)."
    )


def _run(table: Mapping, case: int, model: str, compensation: str):
    """The proof-variant run of (case, model, compensation); None if it was not run."""
    return table.get((case, model, compensation, "proof"))


def _record(records: Mapping, case: int, model: str, compensation: str) -> TableVRecord | None:
    """The proof-variant record of (case, model, compensation); the PC alone's for any case."""
    return records.get((case if compensation != "none" else "any", model, compensation, "proof"))


def _any_run(table: Mapping):
    """A proof-variant run (they share the ankle and the observer gain)."""
    return next((r for k, r in table.items() if k[3] == "proof"), None)


def _nominal_margin(table: Mapping) -> dict:
    """The PC's stiffness margin about phi with the nominal model (case 1's LPM run)."""
    return pc_stiffness_margin((_run(table, 1, "nominal", "lpm") or _any_run(table)).scenario)


# -- when the errors peak ---------------------------------------------------------------------
def _runs_by_peak_time(records: Sequence[TableVRecord]):
    """(lines per model and compensation, runs peaking in the transient, runs peaking later)."""
    lines, early, late = [], [], []
    for model in MODELS:
        for compensation in COMPENSATIONS:
            chosen = [
                r
                for r in records
                if (r.variant, r.model, r.compensation) == ("proof", model, compensation)
                and r.stable
            ]
            for r in chosen:
                (early if r.time_of_max_error_s < TRANSIENT_S else late).append(r)
            parts = [
                (f"case {r.case}: " if compensation != "none" else "")
                + f"t = {r.time_of_max_error_s:.2f} s"
                for r in chosen
            ]
            if parts:
                lines.append(
                    f"- {MODEL_TITLES[model]}, {COMPENSATION_TITLES[compensation]}: max at "
                    + ", ".join(parts)
                )
    return lines, early, late


def peak_times_paragraph(table: Mapping, records: Sequence[TableVRecord]) -> str:
    """When the max errors occur: most within the start transient."""
    lines, early, late = _runs_by_peak_time(records)

    def which(chosen):
        names = sorted(
            {
                f"{COMPENSATION_TITLES[r.compensation]} case {r.case}"
                if r.case != "any"
                else COMPENSATION_TITLES[r.compensation]
                for r in chosen
            }
        )
        return ", ".join(names) if names else "none"

    any_run = _any_run(table)
    return (
        "When the errors peak. Every run starts at rest at x = 0, where the ankle already "
        f"resists with F0* = {any_run.scenario.ankle.ankle_params().f0_nm:g} N·m: what the "
        "compensation gets wrong about F0 acts as a step at t = 0, which the PC's integral "
        "action (and the observer, within a few 1/K = "
        f"{1000 / any_run.scenario.ankle.observer_gain:.0f} ms) then absorbs. Max error within "
        f"the first {TRANSIENT_S:g} s (the start transient): {which(early)}; later (the "
        f"steady motion): {which(late)}. Hence the column 'max after {TRANSIENT_S:g} s':\n\n"
        + "\n".join(lines)
    )


# -- why the LPM alone cannot destabilize the PC ----------------------------------------------
def lpm_stability_paragraph(table: Mapping, records: Sequence[TableVRecord]) -> str:
    """The Routh bound on the stiffness an LPM may over-predict, against the four cases."""
    margin = _nominal_margin(table)
    mismatches = {case: stiffness_mismatch(case) for case in TABLE_V_CASES}
    mismatch = ", ".join(f"case {c}: {d:+.2f} / {p:+.2f}" for c, (d, p) in mismatches.items())
    worst = max(max(d, p) for d, p in mismatches.values())
    k_max = margin["k_max_nm_per_deg"]
    lpm_stable = [
        r.stable
        for case in (3, 4)
        for model in MODELS
        if (r := _run(table, case, model, "lpm")) is not None
    ]
    text = (
        "Why the LPM alone cannot destabilize the PC here. A wrong F0 (cases 2-4) is a "
        "constant moment: a bounded input, not a loss of stability; the PC's adaptive term "
        "etâ, which integrates 2 G_a h, makes the proof variant a PID on the error and "
        "removes the constant part. Only a wrong stiffness can destabilize the loop: an LPM "
        "that over-predicts the ankle's stiffness by k pushes phi further in proportion to "
        "phi. With the Table III gains the error polynomial about phi (at home, decoupled) is "
        f"M s³ + M̂ ({margin['a']:.0f} s² + ({margin['b']:.0f} − k/M̂) s + {margin['c']:.0f}), "
        f"M = {margin['m_plant']:.4f} kg·m² (plant with the foot), M̂ = "
        f"{margin['m_model']:.4f} kg·m² (the controller's nominal model); by Routh it is "
        f"stable while k < {k_max:.2f} N·m/deg. The LPM-minus-actual stiffness (dorsi / "
        f"plantar branch, N·m/deg) is {mismatch}: at most {worst:.2f} N·m/deg, "
        f"{100 * worst / k_max:.0f} % of that limit. "
    )
    if worst < k_max and lpm_stable and all(lpm_stable):
        text += (
            "So no Table V case can make the PC unstable, with or without the observer, and "
            "none does in the runs. The paper's instability of cases 3 and 4 without the "
            "observer is not reproduced with its own Table III gains and the PC as specified; "
            "the paper does not publish its actual ankle model or its Simscape set-up, so its "
            "loop may have differed (e.g. a stiffer actual ankle, another PC implementation, "
            "actuator saturation)."
        )
    elif lpm_stable and not all(lpm_stable):
        text += (
            "Yet some LPM-only runs of cases 3-4 are unstable here: the linear, decoupled "
            "estimate above does not capture what destabilizes them."
        )
    return text


def literal_variant_paragraph(table: Mapping, records: Sequence[TableVRecord]) -> str:
    """The literal PC (Eq. (53) as printed) against the ankle, nominal model."""
    literal = [r for r in records if (r.variant, r.model) == ("literal", "nominal")]
    if not literal:
        return ""
    parts = ", ".join(
        (f"case {r.case} " if r.case != "any" else "")
        + f"{COMPENSATION_TITLES[r.compensation]}: {describe(r)}"
        for r in literal
    )
    if all(not r.stable for r in literal):
        verdict = (
            "It diverges in every case, with the observer as without it, so it does not "
            "explain the paper's pattern (stable with the RLPM, unstable without) either."
        )
    else:
        verdict = "See the table of companion runs."
    return (
        "The literal PC variant (Eq. (53) as printed, δa = −h − etâ ⊙ s(h)) against the "
        f"ankle, nominal model: {parts}. " + verdict
    )


# -- the observer and the efforts -------------------------------------------------------------
def observer_paragraph(table: Mapping, records: Sequence[TableVRecord]) -> str:
    """What the observer's xi_e estimates: tau_e − d, the model's mismatch included."""
    index = index_records(records)
    lines = [
        f"- case {case}, {MODEL_TITLES[model]}: RMS ‖ξ_e − τ_e‖ = "
        f"{r.observer_rms_gap_to_tau_e_nm:.3f} N·m, RMS ‖ξ_e − (τ_e − d)‖ = "
        f"{r.observer_rms_gap_to_target_nm:.4f} N·m"
        for model in MODELS
        for case in TABLE_V_CASES
        if (r := _record(index, case, model, "rlpm")) is not None
    ]
    if not lines:
        return ""
    gain = _any_run(table).scenario.ankle.observer_gain
    return (
        "What the observer estimates. Eq. (60) with the controller's model Ĥ, Ĉ, Ĝ sees "
        "everything that model does not explain: τ_e = τ_rl − τ_r, and also d = "
        "(H ẍ + C ẋ + G)_plant − (Ĥ ẍ + Ĉ ẋ + Ĝ) — the foot's weight and inertia (the "
        "plant carries the foot, the model does not) and, in the uncertain rows, the "
        "perturbed model. Its estimate follows τ_e − d as a first-order filter with time "
        f"constant 1/K = {1000 / gain:.0f} ms (the tests bound the gap by max|d/dt (τ_e − "
        "d)| / K); the RLPM adds τ_rl − ξ_e, which cancels the ankle's resistance and the "
        "model's mismatch together; in case 1, where the LPM equals the actual elastic "
        "part, what is left for ξ_e is the foot's load, the hysteresis and the damping, "
        "which the LPM does not model. Measured after 10/K:\n\n"
        + "\n".join(lines)
        + "\n\nFigs. 21 and 23 (nominal model) and fig_observer_uncertain_noise.png plot "
        "τ_e, ξ_e and τ_e − d; the gap between ξ_e and τ_e is d, not an estimation error."
    )


def _effort_split(result) -> tuple[float, float] | None:
    """(max ‖tau_PC‖, max ‖compensation‖) after the transient, N·m; None if not logged."""
    if "controller_tau" not in result.signals:
        return None
    late = result.t >= TRANSIENT_S
    if not late.any():
        return None
    pc_share = np.linalg.norm(result.signals["controller_tau"], axis=1)[late]
    compensation_share = np.linalg.norm(result.signals["compensation_tau"], axis=1)[late]
    return float(pc_share.max()), float(compensation_share.max())


def control_effort_paragraph(table: Mapping, records: Sequence[TableVRecord]) -> str:
    """Who supplies the motor torque: the PC or the compensation, LPM against RLPM."""
    lines, rlpm_pc_share = [], []
    for case in TABLE_V_CASES:
        parts = []
        for compensation in ("lpm", "rlpm"):
            result = _run(table, case, "nominal", compensation)
            split = None if result is None else _effort_split(result)
            if split is None:
                continue
            if compensation == "rlpm":
                rlpm_pc_share.append(split[0])
            parts.append(
                f"{COMPENSATION_TITLES[compensation]}: peak motor torque "
                f"{result.metrics.peak_torque_nm:.2f} N·m; after {TRANSIENT_S:g} s max ‖τ_PC‖ "
                f"{split[0]:.2f}, max ‖compensation‖ {split[1]:.2f}"
            )
        if parts:
            lines.append(f"- case {case}: " + "; ".join(parts))
    if not lines:
        return ""
    text = (
        "Control efforts (Fig. 24, fig24b_effort_split.png; nominal model). The motor "
        "torque is what the motion and the ankle require, so it is nearly the same with "
        "either compensation; what differs is who supplies it. With the LPM alone a wrong "
        "LPM and the PC work against each other"
    )
    if rlpm_pc_share and max(rlpm_pc_share) < 1.2 * min(rlpm_pc_share):
        text += (
            "; with the RLPM the compensation converges to the torque the ankle and the "
            "foot need, whatever the case, and the PC's own torque is about the same in "
            "every case"
        )
    return text + ":\n\n" + "\n".join(lines)


def uncertain_versus_nominal_paragraph(table: Mapping, records: Sequence[TableVRecord]) -> str:
    """Max error with the upper-bound model and noise over the nominal model's, and why."""
    index, ratios = index_records(records), {}
    for case in TABLE_V_CASES:
        for compensation in COMPENSATIONS:
            if compensation == "none" and case > 1:
                continue  # one run for every case
            a = _record(index, case, "nominal", compensation)
            b = _record(index, case, "uncertain", compensation)
            if a is None or b is None or not (a.stable and b.stable):
                continue
            ratios.setdefault(compensation, []).append(b.max_error_deg / a.max_error_deg)
    if not ratios:
        return ""
    margin = _nominal_margin(table)
    upper = next((r for k, r in table.items() if k[1] == "uncertain" and k[3] == "proof"), None)
    mu = pc_stiffness_margin(upper.scenario)["m_model"] if upper is not None else float("nan")
    spans = "; ".join(
        f"{COMPENSATION_TITLES[c]} ×{min(v):.2f}" + (f" to ×{max(v):.2f}" if len(v) > 1 else "")
        for c, v in ratios.items()
    )
    noisy = _run(table, 1, "uncertain", "rlpm")
    noise_text = ""
    if noisy is not None and noisy.scenario.noise.percent_of_peak > 0:
        noise_text = " " + observer_noise_text(noisy)
    return (
        "Uncertain + noise vs nominal. Max error with the upper-bound model and noise over "
        f"the nominal one: {spans}. The plant carries the foot, which no model has; about "
        f"phi at home M = {margin['m_plant']:.4f} kg·m² (plant with foot), M̂ = "
        f"{margin['m_model']:.4f} (nominal model), {format_number(mu, 4)} (upper-bound "
        "model): the heavier model is the closer one here, and the PC's loop stiffness scales "
        "with M̂." + noise_text
    )


DISCUSSION_POINTS = (
    peak_times_paragraph,
    lpm_stability_paragraph,
    literal_variant_paragraph,
    observer_paragraph,
    control_effort_paragraph,
    uncertain_versus_nominal_paragraph,
)


def table_v_discussion(results: Mapping, records: Sequence[TableVRecord]) -> str:
    """Plain-words findings computed from the runs against the ankle and their records."""
    table = index_results(results)
    if _any_run(table) is None:
        return ""
    return "\n\n".join(p for point in DISCUSSION_POINTS if (p := point(table, records)))
