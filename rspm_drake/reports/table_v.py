"""Table V of the reproduce report: passive exercise against the ankle resistance (Section 7).

``rspm reproduce`` (``rspm_drake.reports.table_iv``) runs the Table V scenarios
(``rspm_drake/scenarios/ankle_*.yaml``) with the Table IV ones and calls
:func:`table_v_section`, which writes ``table_v.md`` / ``table_v.csv`` and the figures like
Figs. 19-24 and returns the report's Table V section:
the results table (max / mean ‖e_x‖, stable or when it diverged, for each case and
compensation, nominal and with the upper-bound model and noise), the paper's claims checked,
and what the runs show. Everything in it is computed from the runs; nothing is tuned.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from rspm_drake.analysis.predictions import pc_stiffness_margin
from rspm_drake.io import write_text_atomic
from rspm_drake.model.ankle import TABLE_V_CASES, AnkleParams, elastic_sagittal
from rspm_drake.reports.table_iv import (
    _fmt,
    _legend,
    _max_after,
    _norm_deg,
    _pyplot,
    _save,
    write_csv,
)
from rspm_drake.simulation.scenario import Scenario, load_scenario, paper_scenario_path

COMPENSATIONS = ("none", "lpm", "rlpm")
COMPENSATION_TITLES = {"none": "PC alone", "lpm": "PC + LPM", "rlpm": "PC + RLPM"}
COMPENSATION_COLORS = {"none": "0.55", "lpm": "tab:blue", "rlpm": "tab:red"}
MODELS = ("nominal", "uncertain")
# "nominal": the exact model (without the foot) and no noise; "uncertain": anything else (the
# shipped files: the Table IV upper-bound model and its noise).
MODEL_TITLES = {"nominal": "nominal model", "uncertain": "upper-bound model + noise"}
# The paper's bound on the RLPM's error in cases 3 and 4 (Fig. 22), degrees.
PAPER_RLPM_BOUND_DEG = 0.6
# The first seconds hold the start transient: the robot starts at rest at x = 0, where the
# ankle already resists with F0* = 1.8 N·m, so any F0 mismatch of the LPM acts as a step.
TRANSIENT_S = 2.0


# -- the runs ---------------------------------------------------------------------------------
def ankle_companion_runs() -> list[Scenario]:
    """The literal PC variant (Eq. (53) as printed) against the ankle, nominal model.

    Could the paper's instability of cases 3 and 4 without the observer come from that
    variant? These runs answer it (they are short when they diverge).
    """
    runs = []
    for case in TABLE_V_CASES:
        for compensation in ("lpm", "rlpm") if case > 1 else COMPENSATIONS:
            base = load_scenario(paper_scenario_path(f"ankle_case{case}"), f"pc_{compensation}")
            gains = {**base.controller.gains, "variant": "literal"}
            controller = dataclasses.replace(
                base.controller,
                name=f"pc_literal_{compensation}",
                gains=gains,
                run_by_default=True,
            )
            runs.append(base.replace(controller=controller))
    return runs


def is_ankle_result(result) -> bool:
    return result.scenario.ankle is not None


def _key(result) -> tuple[int, str, str, str] | None:
    """(case, model, compensation, variant) of a Table V run."""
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


def index_results(results) -> dict:
    """Table V runs keyed by (case, model, compensation, variant).

    The PC alone uses no LPM: its one run (case 1's file) stands for every case.
    """
    table = {}
    for result in results.values():
        key = _key(result)
        if key is not None:
            table[key] = result
    for (_, model, compensation, variant), result in list(table.items()):
        if compensation == "none":
            for other in TABLE_V_CASES:
                table.setdefault((other, model, "none", variant), result)
    return table


def _observer_gaps(result) -> tuple[float, float]:
    """RMS over joints and time (after 10/K) of xi_e - tau_e and xi_e - target, N·m."""
    s = result.signals
    keep = result.t >= 10.0 / result.scenario.ankle.observer_gain
    if "observer_xi" not in s or not keep.any():
        return float("nan"), float("nan")
    xi = s["observer_xi"][keep]

    def rms_gap(name):
        if name not in s:
            return float("nan")
        return float(np.sqrt(np.mean((xi - s[name][keep]) ** 2)))

    return rms_gap("ankle_tau_e"), rms_gap("observer_target")


# -- table ------------------------------------------------------------------------------------
def table_v_records(results) -> list[dict]:
    """One record per Table V run (and the literal companions), case by case."""
    records = []
    table = index_results(results)
    order = {c: i for i, c in enumerate(COMPENSATIONS)}
    for key in sorted(
        table,
        key=lambda k: (k[3] != "proof", MODELS.index(k[1]), k[0], order[k[2]]),
    ):
        case, model, compensation, variant = key
        result = table[key]
        if compensation == "none" and result.scenario.ankle.lpm_case != case:
            continue  # the shared PC-alone run is recorded once
        m = result.metrics
        lpm = TABLE_V_CASES[case]
        gap_tau_e, gap_target = _observer_gaps(result)
        records.append(
            {
                "case": case if compensation != "none" else "any",
                "lpm_f0_nm": lpm.f0_nm if compensation != "none" else None,
                "lpm_k_dorsi_nm_per_deg": lpm.k_dorsi_nm_per_deg
                if compensation != "none"
                else None,
                "lpm_k_plantar_nm_per_deg": (
                    lpm.k_plantar_nm_per_deg if compensation != "none" else None
                ),
                "model": model,
                "compensation": compensation,
                "variant": variant,
                "run": result.scenario.run_name,
                "stable": result.stable,
                "end_time_s": result.verdict.end_time_s,
                "reason": result.verdict.reason,
                "max_error_deg": m.max_error_deg if m else float("nan"),
                "mean_error_deg": m.mean_error_deg if m else float("nan"),
                "time_of_max_error_s": m.time_of_max_error_s if m else float("nan"),
                "max_error_after_2s_deg": _max_after(result, TRANSIENT_S),
                "peak_torque_nm": m.peak_torque_nm if m else float("nan"),
                "torque_variation_nm_per_s": m.torque_variation_nm_per_s if m else float("nan"),
                "observer_rms_gap_to_tau_e_nm": gap_tau_e,
                "observer_rms_gap_to_target_nm": gap_target,
                "wall_time_s": result.wall_time_s,
                "plant": result.scenario.plant.kind,
                "duration_s": result.scenario.duration_s,
            }
        )
    return records


def _stable_text(record) -> str:
    if record is None:
        return "not run"
    return "yes" if record["stable"] else f"**no** (t = {record['end_time_s']:.2f} s)"


def _case_label(case) -> str:
    if case == "any":
        return "any (no LPM used)"
    lpm = TABLE_V_CASES[case]
    return f"{case} ({lpm.f0_nm:g}, {lpm.k_dorsi_nm_per_deg:g}, {lpm.k_plantar_nm_per_deg:g})"


def table_v_markdown(records: list[dict], variant: str = "proof", models=MODELS) -> str:
    """Table V results: per case and compensation, nominal next to uncertain + noise."""
    by_key = {
        (r["case"], r["compensation"], r["model"]): r for r in records if r["variant"] == variant
    }
    header = (
        "| case (F0 N·m, Kdf, Kpf N·m/deg) | compensation | "
        + " | ".join(
            f"{MODEL_TITLES[m]}: max ‖e‖ ° | mean ‖e‖ ° | max after {TRANSIENT_S:g} s ° | stable"
            for m in models
        )
        + " |\n|---|---|"
        + "---|---|---|---|" * len(models)
        + "\n"
    )
    rows = []
    seen = []
    for r in records:
        if r["variant"] != variant:
            continue
        row_key = (r["case"], r["compensation"])
        if row_key in seen:
            continue
        seen.append(row_key)
        cells = []
        for model in models:
            rec = by_key.get((*row_key, model))
            if rec is None:
                cells.append("— | — | — | not run")
                continue
            cells.append(
                f"{_fmt(rec['max_error_deg'])} | {_fmt(rec['mean_error_deg'])} | "
                f"{_fmt(rec['max_error_after_2s_deg'])} | {_stable_text(rec)}"
            )
        rows.append(
            f"| {_case_label(r['case'])} | {COMPENSATION_TITLES[r['compensation']]} | "
            + " | ".join(cells)
            + " |"
        )
    return header + "\n".join(rows) + "\n"


# -- figures ----------------------------------------------------------------------------------
def _plot_error_norms(ax, table, case, model, title, variant="proof"):
    for compensation in COMPENSATIONS:
        result = table.get((case, model, compensation, variant))
        if result is None:
            continue
        label = COMPENSATION_TITLES[compensation]
        if not result.stable:
            label += f" (unstable at {result.verdict.end_time_s:.2f} s)"
        ax.plot(
            result.t,
            _norm_deg(result),
            color=COMPENSATION_COLORS[compensation],
            lw=0.9,
            label=label,
        )
    ax.set_title(title)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("‖e_x‖ (°)")
    ax.set_yscale("log")
    ax.set_ylim(bottom=1e-4)
    ax.axhline(
        PAPER_RLPM_BOUND_DEG,
        color="k",
        ls=":",
        lw=0.7,
        label=f"{PAPER_RLPM_BOUND_DEG}° (paper, RLPM)",
    )
    ax.grid(alpha=0.3)
    _legend(ax, fontsize=7)


def _plot_observer(axes, result, title):
    """tau_e (solid), xi_e (dashed) and the observer's target tau_e - d (dotted), per joint."""
    s = result.signals
    for i, ax in enumerate(axes):
        ax.plot(result.t, s["ankle_tau_e"][:, i], "k", lw=0.9, label="τ_e = τ_rl − τ_r")
        ax.plot(result.t, s["observer_xi"][:, i], "r--", lw=0.9, label="ξ_e (observer)")
        if "observer_target" in s:
            ax.plot(
                result.t,
                s["observer_target"][:, i],
                "b:",
                lw=0.9,
                label="τ_e − d (model mismatch incl. foot)",
            )
        ax.set_ylabel(f"joint {i + 1} (N·m)")
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")


def make_table_v_figures(results, out: Path) -> list[str]:
    plt = _pyplot()
    table = index_results(results)
    names = []

    # Fig. 19: the actual ART loop over the run against the four LPM lines.
    fig, ax = plt.subplots(figsize=(7.5, 5))
    loop = table.get((1, "nominal", "rlpm", "proof")) or next(
        (r for k, r in table.items() if k[3] == "proof"), None
    )
    theta = np.linspace(-22.0, 22.0, 441)
    for case, lpm in TABLE_V_CASES.items():
        ax.plot(
            theta,
            elastic_sagittal(theta, lpm.f0_nm, lpm.k_dorsi_nm_per_deg, lpm.k_plantar_nm_per_deg),
            lw=1.2,
            ls="--",
            label=f"LPM case {case}",
        )
    if loop is not None:
        ankle = loop.scenario.ankle.ankle_params()
        ax.plot(
            theta,
            elastic_sagittal(
                theta, ankle.f0_nm, ankle.k_dorsi_nm_per_deg, ankle.k_plantar_nm_per_deg
            ),
            "k:",
            lw=0.9,
            label="actual elastic part",
        )
        ax.plot(
            np.degrees(loop.x[:, 0]),
            loop.signals["ankle_resistance"][:, 0],
            "k",
            lw=1.0,
            label=f"actual F over the run ({loop.scenario.run_name})",
        )
    ax.set_xlabel("θ_a = φ (°)")
    ax.set_ylabel("F, sagittal (N·m)")
    ax.set_title("Actual ankle resistance (hysteresis) and the four LPMs (Fig. 19)")
    ax.grid(alpha=0.3)
    _legend(ax, fontsize=8)
    names.append(_save(fig, out / "fig19_ankle_resistance_loops.png"))

    # Figs. 20 and 22: error norms with and without the observer.
    for number, cases in ((20, (1, 2)), (22, (3, 4))):
        fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
        for row, model in enumerate(MODELS):
            for col, case in enumerate(cases):
                _plot_error_norms(
                    axes[row, col], table, case, model, f"case {case}, {MODEL_TITLES[model]}"
                )
        names.append(_save(fig, out / f"fig{number}_error_norms_cases_{cases[0]}_{cases[1]}.png"))

    def observer_figure(cases, model, title, name):
        fig, axes = plt.subplots(3, len(cases), figsize=(4.25 * len(cases) + 3.5, 8), sharex=True)
        for col, case in enumerate(cases):
            result = table.get((case, model, "rlpm", "proof"))
            if result is not None:
                _plot_observer(axes[:, col], result, f"case {case}, RLPM, {title}")
        _legend(axes[0, 0], fontsize=7)
        names.append(_save(fig, out / name))

    # Figs. 21 and 23: tau_e against the observer's estimate xi_e (nominal model); then the
    # same with the upper-bound model and noise (the paper's "despite ...").
    for number, cases in ((21, (1, 2)), (23, (3, 4))):
        name = f"fig{number}_observer_cases_{cases[0]}_{cases[1]}.png"
        observer_figure(cases, "nominal", "nominal model", name)
    observer_figure(
        tuple(TABLE_V_CASES), "uncertain", "upper bound + noise", "fig_observer_uncertain_noise.png"
    )

    # Fig. 24: control efforts (motor torques) in the four cases, LPM vs RLPM.
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for ax, case in zip(axes.ravel(), TABLE_V_CASES, strict=True):
        for compensation, style in (("lpm", "--"), ("rlpm", "-")):
            result = table.get((case, "nominal", compensation, "proof"))
            if result is None:
                continue
            for i in range(3):
                ax.plot(
                    result.t,
                    result.tau[:, i],
                    style,
                    color=f"C{i}",
                    lw=0.8,
                    label=f"τ{i + 1} {COMPENSATION_TITLES[compensation]}",
                )
        ax.set_title(f"case {case}: motor torques, nominal model (Fig. 24)")
        ax.set_ylabel("τ (N·m)")
        ax.grid(alpha=0.3)
        _legend(ax, fontsize=6, ncol=2)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    names.append(_save(fig, out / "fig24_control_efforts.png"))

    # Who supplies the effort: the PC's own torque and the compensation, LPM vs RLPM.
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.8), sharey=True)
    for ax, case in zip(axes, TABLE_V_CASES, strict=True):
        for compensation, style in (("lpm", "--"), ("rlpm", "-")):
            result = table.get((case, "nominal", compensation, "proof"))
            if result is None or "controller_tau" not in result.signals:
                continue
            title = COMPENSATION_TITLES[compensation]
            ax.plot(
                result.t,
                np.linalg.norm(result.signals["controller_tau"], axis=1),
                style,
                color="tab:purple",
                lw=0.9,
                label=f"‖τ_PC‖, {title}",
            )
            ax.plot(
                result.t,
                np.linalg.norm(result.signals["compensation_tau"], axis=1),
                style,
                color="tab:olive",
                lw=0.9,
                label=f"‖compensation‖, {title}",
            )
        ax.set_title(f"case {case}, nominal model")
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        _legend(ax, fontsize=6)
    axes[0].set_ylabel("N·m")
    names.append(_save(fig, out / "fig24b_effort_split.png"))
    return names


# -- what the gains predict -------------------------------------------------------------------


def stiffness_mismatch(case: int, ankle: AnkleParams | None = None) -> tuple[float, float]:
    """LPM minus actual stiffness (N·m/deg) on the dorsi and plantar branches of a case."""
    ankle = AnkleParams() if ankle is None else ankle
    lpm = TABLE_V_CASES[case]
    return (
        lpm.k_dorsi_nm_per_deg - ankle.k_dorsi_nm_per_deg,
        lpm.k_plantar_nm_per_deg - ankle.k_plantar_nm_per_deg,
    )


# -- claims and discussion --------------------------------------------------------------------
def _get(table, case, model, compensation, variant="proof"):
    return table.get((case, model, compensation, variant))


def _describe(result) -> str:
    if result is None:
        return "not run"
    if not result.stable:
        return f"unstable at t = {result.verdict.end_time_s:.2f} s"
    return (
        f"{result.metrics.max_error_deg:.3f}° max ({_max_after(result, TRANSIENT_S):.3f}° after "
        f"{TRANSIENT_S:g} s)"
    )


def table_v_claims(results) -> list[dict]:
    table = index_results(results)
    out = []

    def per_model(check) -> tuple[list[str], list[str]]:
        verdicts, evidence = [], []
        for model in MODELS:
            verdict, text = check(model)
            if verdict is None:
                continue
            verdicts.append(f"{MODEL_TITLES[model]}: {verdict}")
            evidence.append(f"{MODEL_TITLES[model]}: {text}")
        return verdicts, evidence

    # Case 1: both fine, not many differences.
    def case_1(model):
        lpm, rlpm = _get(table, 1, model, "lpm"), _get(table, 1, model, "rlpm")
        if lpm is None or rlpm is None:
            return None, ""
        if not (lpm.stable and rlpm.stable):
            return (
                "does not hold (a run is unstable)",
                f"LPM {_describe(lpm)}, RLPM {_describe(rlpm)}",
            )
        ratio = lpm.metrics.max_error_deg / rlpm.metrics.max_error_deg
        small = max(lpm.metrics.max_error_deg, rlpm.metrics.max_error_deg) < PAPER_RLPM_BOUND_DEG
        if small and ratio < 2.0:
            verdict = "holds"
        elif small:
            verdict = (
                f"holds in part: both stable and below {PAPER_RLPM_BOUND_DEG}°, but the RLPM's "
                f"max error is ×{ratio:.0f} smaller"
            )
        else:
            verdict = "holds only for stability: the LPM's error is not small"
        return verdict, f"LPM {_describe(lpm)}, RLPM {_describe(rlpm)}"

    verdicts, evidence = per_model(case_1)
    out.append(
        {
            "claim": "Case 1 (accurate LPM): the tracking error is negligible and LPM and RLPM "
            "differ little",
            "source": "Section 8.2, Fig. 20(a)",
            "verdict": "; ".join(verdicts) or "not run",
            "evidence": "; ".join(evidence),
        }
    )

    # Case 2: LPM stable with a visible error, RLPM much smaller.
    def case_2(model):
        lpm, rlpm = _get(table, 2, model, "lpm"), _get(table, 2, model, "rlpm")
        if lpm is None or rlpm is None:
            return None, ""
        text = f"LPM {_describe(lpm)}, RLPM {_describe(rlpm)}"
        if not lpm.stable:
            return "does not hold: the LPM alone is unstable", text
        if not rlpm.stable:
            return "does not hold: the RLPM is unstable", text
        ratio = lpm.metrics.max_error_deg / rlpm.metrics.max_error_deg
        ratio_late = _max_after(lpm, TRANSIENT_S) / _max_after(rlpm, TRANSIENT_S)
        text += f" (×{ratio:.1f} smaller with the RLPM; ×{ratio_late:.0f} after {TRANSIENT_S:g} s)"
        return ("holds" if ratio >= 2.0 else "does not hold (no large reduction)"), text

    verdicts, evidence = per_model(case_2)
    out.append(
        {
            "claim": "Case 2 (F0 = 6 N·m): the LPM keeps the loop stable with a visible error; "
            "the RLPM reduces it significantly",
            "source": "Section 8.2, Fig. 20(b)",
            "verdict": "; ".join(verdicts) or "not run",
            "evidence": "; ".join(evidence),
        }
    )

    # Cases 3 and 4: unstable without the observer.
    def cases_3_4_unstable(model):
        parts, unstable = [], []
        for case in (3, 4):
            lpm = _get(table, case, model, "lpm")
            if lpm is None:
                continue
            parts.append(f"case {case} LPM {_describe(lpm)}")
            unstable.append(not lpm.stable)
        if not unstable:
            return None, ""
        if all(unstable):
            return "holds", "; ".join(parts)
        if any(unstable):
            return "holds for one case only", "; ".join(parts)
        return "does not hold: the LPM alone is stable in both cases", "; ".join(parts)

    verdicts, evidence = per_model(cases_3_4_unstable)
    out.append(
        {
            "claim": "Cases 3 and 4: the robot becomes unstable without the observer",
            "source": "Section 8.2",
            "verdict": "; ".join(verdicts) or "not run",
            "evidence": "; ".join(evidence),
        }
    )

    # RLPM error below 0.6° (cases 3 and 4; checked in every case).
    def rlpm_bound(model):
        parts, ok, seen = [], True, False
        for case in TABLE_V_CASES:
            rlpm = _get(table, case, model, "rlpm")
            if rlpm is None:
                continue
            seen = True
            parts.append(f"case {case} {_describe(rlpm)}")
            ok &= rlpm.stable and rlpm.metrics.max_error_deg < PAPER_RLPM_BOUND_DEG
        if not seen:
            return None, ""
        return ("holds (every case)" if ok else "does not hold in every case"), "; ".join(parts)

    verdicts, evidence = per_model(rlpm_bound)
    out.append(
        {
            "claim": f"With the RLPM the tracking error stays below {PAPER_RLPM_BOUND_DEG}° "
            "(cases 3 and 4)",
            "source": "Section 8.2, Fig. 22",
            "verdict": "; ".join(verdicts) or "not run",
            "evidence": "; ".join(evidence),
        }
    )

    # The observer estimates the resistance despite noise and uncertainty. "Estimates" is
    # read as: the RMS gap after the transient is below a tenth of the RMS of what it tracks.
    parts, follows_target, follows_tau_e, seen = [], [], [], False
    for case in TABLE_V_CASES:
        result = _get(table, case, "uncertain", "rlpm")
        if result is None:
            continue
        seen = True
        gap_tau_e, gap_target = _observer_gaps(result)
        rms_tau_e = float(np.sqrt(np.mean(result.signals["ankle_tau_e"] ** 2)))
        parts.append(
            f"case {case}: RMS ‖ξ_e − τ_e‖ {gap_tau_e:.3f} N·m (RMS τ_e {rms_tau_e:.2f}), "
            f"RMS ‖ξ_e − (τ_e − d)‖ {gap_target:.4f} N·m"
        )
        follows_target.append(bool(gap_target < 0.1 * rms_tau_e))  # False for NaN
        follows_tau_e.append(bool(gap_tau_e < 0.1 * rms_tau_e))
    if not seen:
        verdict = "not run"
    elif all(follows_tau_e):
        verdict = "holds: ξ_e follows τ_e"
    elif all(follows_target):
        verdict = (
            "holds for what the observer can estimate: ξ_e follows τ_e − d (the resistance "
            "error plus the model's mismatch, foot included), not τ_e alone"
        )
    else:
        verdict = "does not hold in every case (or cannot be checked: no observer target logged)"
    out.append(
        {
            "claim": "Despite the measurement noise and the parametric uncertainties the observer "
            "estimates the torque needed against the resistance",
            "source": "Section 8.2, Figs. 21, 23",
            "verdict": verdict,
            "evidence": "; ".join(parts)
            + " (upper-bound model + noise; 'follows' = RMS gap below 10 % of RMS τ_e, after 10/K)",
        }
    )
    return out


def observer_noise_text(result) -> str:
    """How much of the measurement noise reaches xi_e: K Ĥ times the xdot noise, at most."""
    from rspm_drake.model.dynamics import dynamics_terms
    from rspm_drake.model.signals import noise_amplitudes

    scenario = result.scenario
    amplitude = noise_amplitudes(scenario.desired_trajectory(), scenario.noise.percent_of_peak)
    model = scenario.controller_model()
    h_norm = np.linalg.norm(dynamics_terms(model, np.zeros(3), np.zeros(3)).H, 2)
    through = scenario.ankle.observer_gain * h_norm * float(np.linalg.norm(amplitude[3:]))
    rms_tau_e = float(np.sqrt(np.mean(result.signals["ankle_tau_e"] ** 2)))
    return (
        f"The noise on ẋ (amplitude {float(amplitude[3]):.2g} rad/s per component) enters ξ_e "
        f"directly through the K Ĥ ẋ term of Eq. (60), about {through:.1e} N·m, against an "
        f"RMS τ_e of {rms_tau_e:.2f} N·m (the integral term filters the rest)."
    )


def table_v_discussion(results) -> str:
    table = index_results(results)
    paragraphs = []
    any_run = next((r for k, r in table.items() if k[3] == "proof"), None)
    if any_run is None:
        return ""

    # Where the max errors come from: the start transient.
    lines, early, late = [], [], []
    for model in MODELS:
        for compensation in COMPENSATIONS:
            parts = []
            for case in TABLE_V_CASES:
                result = _get(table, case, model, compensation)
                if result is None or not result.stable or (compensation == "none" and case > 1):
                    continue
                when = result.metrics.time_of_max_error_s
                (early if when < TRANSIENT_S else late).append(
                    (case, model, compensation)
                    if compensation != "none"
                    else ("any", model, "none")
                )
                parts.append(
                    (f"case {case}: " if compensation != "none" else "") + f"t = {when:.2f} s"
                )
            if parts:
                lines.append(
                    f"- {MODEL_TITLES[model]}, {COMPENSATION_TITLES[compensation]}: max at "
                    + ", ".join(parts)
                )

    def which(items):
        names = sorted(
            {
                f"{COMPENSATION_TITLES[c]} case {k}" if k != "any" else COMPENSATION_TITLES[c]
                for k, _, c in items
            }
        )
        return ", ".join(names) if names else "none"

    paragraphs.append(
        "When the errors peak. Every run starts at rest at x = 0, where the ankle already "
        f"resists with F0* = {any_run.scenario.ankle.ankle_params().f0_nm:g} N·m: what the "
        "compensation gets wrong about F0 acts as a step at t = 0, which the PC's integral "
        "action (and the observer, within a few 1/K = "
        f"{1000 / any_run.scenario.ankle.observer_gain:.0f} ms) then absorbs. Max error within "
        f"the first {TRANSIENT_S:g} s (the start transient): {which(early)}; later (the "
        f"steady motion): {which(late)}. Hence the column 'max after {TRANSIENT_S:g} s':\n\n"
        + "\n".join(lines)
    )

    # Why the LPM alone does not destabilize the PC here.
    nominal = _get(table, 1, "nominal", "lpm") or any_run
    margin = pc_stiffness_margin(nominal.scenario)
    mismatches = {case: stiffness_mismatch(case) for case in TABLE_V_CASES}
    mismatch = ", ".join(f"case {c}: {d:+.2f} / {p:+.2f}" for c, (d, p) in mismatches.items())
    worst = max(max(d, p) for d, p in mismatches.values())
    k_max = margin["k_max_nm_per_deg"]
    lpm_stable = [
        r.stable
        for case in (3, 4)
        for model in MODELS
        if (r := _get(table, case, model, "lpm")) is not None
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
    paragraphs.append(text)

    # The literal variant.
    literal = [
        (k, r)
        for k, r in table.items()
        if k[3] == "literal"
        and k[1] == "nominal"
        and (k[2] != "none" or r.scenario.ankle.lpm_case == k[0])
    ]
    if literal:
        parts = ", ".join(
            f"case {k[0]} {COMPENSATION_TITLES[k[2]]}: {_describe(r)}"
            for k, r in sorted(
                literal, key=lambda item: (item[0][0], COMPENSATIONS.index(item[0][2]))
            )
        )
        every_unstable = all(not r.stable for _, r in literal)
        paragraphs.append(
            "The literal PC variant (Eq. (53) as printed, δa = −h − etâ ⊙ s(h)) against the "
            f"ankle, nominal model: {parts}. "
            + (
                "It diverges in every case, with the observer as without it, so it does not "
                "explain the paper's pattern (stable with the RLPM, unstable without) either."
                if every_unstable
                else "See the table of companion runs."
            )
        )

    # The observer: what it estimates.
    lines = []
    for model in MODELS:
        for case in TABLE_V_CASES:
            result = _get(table, case, model, "rlpm")
            if result is None:
                continue
            gap_tau_e, gap_target = _observer_gaps(result)
            lines.append(
                f"- case {case}, {MODEL_TITLES[model]}: RMS ‖ξ_e − τ_e‖ = {gap_tau_e:.3f} N·m, "
                f"RMS ‖ξ_e − (τ_e − d)‖ = {gap_target:.4f} N·m"
            )
    if lines:
        gain = any_run.scenario.ankle.observer_gain
        paragraphs.append(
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

    # Control efforts.
    lines, rlpm_pc_share = [], []
    for case in TABLE_V_CASES:
        parts = []
        for compensation in ("lpm", "rlpm"):
            result = _get(table, case, "nominal", compensation)
            if result is None or "controller_tau" not in result.signals:
                continue
            late = result.t >= TRANSIENT_S
            pc_share = np.linalg.norm(result.signals["controller_tau"], axis=1)[late]
            compensation_share = np.linalg.norm(result.signals["compensation_tau"], axis=1)
            if not late.any():
                continue
            if compensation == "rlpm":
                rlpm_pc_share.append(pc_share.max())
            parts.append(
                f"{COMPENSATION_TITLES[compensation]}: peak motor torque "
                f"{result.metrics.peak_torque_nm:.2f} N·m; after {TRANSIENT_S:g} s max ‖τ_PC‖ "
                f"{pc_share.max():.2f}, max ‖compensation‖ {compensation_share[late].max():.2f}"
            )
        if parts:
            lines.append(f"- case {case}: " + "; ".join(parts))
    if lines:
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
        paragraphs.append(text + ":\n\n" + "\n".join(lines))

    # Uncertain + noise vs nominal.
    ratios = {}
    for case in TABLE_V_CASES:
        for compensation in COMPENSATIONS:
            a = _get(table, case, "nominal", compensation)
            b = _get(table, case, "uncertain", compensation)
            if a is None or b is None or not (a.stable and b.stable):
                continue
            if compensation == "none" and case > 1:
                continue  # one run for every case
            ratios.setdefault(compensation, []).append(
                b.metrics.max_error_deg / a.metrics.max_error_deg
            )
    if ratios:
        upper = next((r for k, r in table.items() if k[1] == "uncertain" and k[3] == "proof"), None)
        mu = pc_stiffness_margin(upper.scenario)["m_model"] if upper is not None else float("nan")
        spans = "; ".join(
            f"{COMPENSATION_TITLES[c]} ×{min(v):.2f}" + (f" to ×{max(v):.2f}" if len(v) > 1 else "")
            for c, v in ratios.items()
        )
        noise_text = ""
        noisy = _get(table, 1, "uncertain", "rlpm")
        if noisy is not None and noisy.scenario.noise.percent_of_peak > 0:
            noise_text = " " + observer_noise_text(noisy)
        paragraphs.append(
            "Uncertain + noise vs nominal. Max error with the upper-bound model and noise over "
            f"the nominal one: {spans}. The plant carries the foot, which no model has; about "
            f"phi at home M = {margin['m_plant']:.4f} kg·m² (plant with foot), M̂ = "
            f"{margin['m_model']:.4f} (nominal model), {mu:.4f} (upper-bound model): the "
            "heavier model is the closer one here, and the PC's loop stiffness scales with M̂."
            + noise_text
        )
    return "\n\n".join(paragraphs)


def table_v_section(results, out: Path) -> tuple[str, list[str], list[dict], list[dict]]:
    """Write table_v.md / table_v.csv and the figures; return (markdown, figures, records,
    claims). ``results`` may hold other runs: only the ankle ones are used."""
    ankle_results = {k: r for k, r in results.items() if is_ankle_result(r)}
    if not ankle_results:
        return "", [], [], []
    records = table_v_records(ankle_results)
    write_csv(records, out / "table_v.csv")
    main_table = table_v_markdown(records, "proof")
    companions = [r for r in records if r["variant"] != "proof"]
    companion_models = sorted({r["model"] for r in companions}, key=MODELS.index)
    companion_table = table_v_markdown(records, "literal", companion_models) if companions else ""
    write_text_atomic(
        out / "table_v.md",
        "# Table V: the PC against the ankle resistance (reproduction)\n\n"
        + main_table
        + (
            "\n## Companion: the literal PC variant (nominal model)\n\n" + companion_table
            if companion_table
            else ""
        ),
    )
    figures = make_table_v_figures(ankle_results, out)
    checked = table_v_claims(ankle_results)
    plants = sorted({r.scenario.plant.kind for r in ankle_results.values()})
    durations = sorted({round(float(r.scenario.duration_s), 3) for r in ankle_results.values()})
    any_run = next(iter(ankle_results.values()))
    gain = any_run.scenario.ankle.observer_gain
    ankle = any_run.scenario.ankle.ankle_params()
    claim_lines = "\n".join(
        f"| {c['claim']} | {c['source']} | **{c['verdict']}** | {c['evidence']} |" for c in checked
    )
    lines = [
        "## Table V: passive exercise against the ankle resistance (Section 7, Figs. 19-24)",
        "",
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
        "+ξ_e, consistent only with τ_e = τ_r − τ_rl; see rspm_drake/ankle.py). "
        "'PC alone' uses no LPM, so its one run stands for every case. The uncertain rows use "
        "the Table IV upper-bound model (×1.30 inertia, ×1.15 geometry) for the PC, the LPM's "
        "J_a⁻ᵀ and the observer, and 0.01 % noise.",
        "",
        main_table,
        "## Table V: the paper's claims, checked",
        "",
        "| claim | where | verdict | evidence (this reproduction) |",
        "|---|---|---|---|",
        claim_lines,
        "",
        "## Table V: what the reproduction shows",
        "",
        table_v_discussion(ankle_results),
        "",
    ]
    if companion_table:
        lines += [
            "Companion runs, the literal PC variant:",
            "",
            companion_table,
        ]
    return "\n".join(lines), figures, records, checked
