"""What the Table IV runs show, in words: the report's "What the reproduction shows".

Each point is one function of the runs (``{(scenario name, controller name): RunResult}``)
that returns a paragraph, or "" when the runs it needs are missing; :func:`discussion`
joins them. The explanations come from the gains and the models
(``rspm_drake.analysis.predictions``), never from the paper's numbers.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from rspm_drake.analysis.predictions import (
    error_dynamics_poles,
    model_mismatch,
    tde_spectral_radius,
)
from rspm_drake.paper import CONTROLLERS, TABLE_IV, TABLE_IV_ROWS
from rspm_drake.reports.measures import dominant_frequency, sampling_offset_ticks
from rspm_drake.reports.table_iv import CONTROLLER_TITLES, ROW_TITLES
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path
from rspm_drake.systems.controllers import SAMPLE_LEAD_S
from rspm_drake.tables import format_number

__all__ = [
    "USABLE_TORQUE_VARIATION",
    "chattering_paragraph",
    "discussion",
    "literal_threshold",
    "mismatch_paragraph",
    "pc_variants_paragraph",
    "predicted_poles_paragraph",
    "sampling_paragraph",
    "tde_paragraph",
    "winners_paragraph",
]

# A torque whose total variation exceeds this (N·m/s, summed over motors) is not one a motor
# could follow: the smooth controllers here stay below ~10 N·m/s.
USABLE_TORQUE_VARIATION = 100.0
# The rows the rankings go through, in the report's order.
RANKED_ROWS = ("ideal", *TABLE_IV_ROWS, "inversion_eversion")


def _max(results: Mapping, row: str, name: str) -> float | None:
    result = results.get((row, name))
    return None if result is None or result.metrics is None else result.metrics.max_error_deg


def _stable(results: Mapping, row: str, name: str) -> bool:
    result = results.get((row, name))
    return result is not None and result.stable


def _ranking(results: Mapping, row: str, names) -> list[tuple[str, float]]:
    """(controller, max error) of the stable runs among ``names``, lowest first."""
    values = [(n, _max(results, row, n)) for n in names if _stable(results, row, n)]
    return sorted((v for v in values if v[1] is not None), key=lambda v: v[1])


# -- who wins ---------------------------------------------------------------------------------
def _winner_line(results: Mapping, row: str) -> str:
    """The row's ranking by max error, against the paper's; "" when nothing in it is stable."""
    names = [n for n in CONTROLLERS if (row, n) in results]
    ranking = _ranking(results, row, names)
    if not ranking:
        return ""
    best, value = ranking[0]
    when = results[(row, best)].metrics.time_of_max_error_s
    text = (
        f"- **{ROW_TITLES[row]}**: lowest max ‖e‖ {CONTROLLER_TITLES[best]} ({value:.3g}° "
        f"at t = {when:.2f} s)"
    )
    if len(ranking) > 1:
        second, value2 = ranking[1]
        text += (
            f", {100 * (1 - value / value2):.0f} % below the next, "
            f"{CONTROLLER_TITLES[second]} ({value2:.3g}°)"
        )
    text += "; order " + " < ".join(CONTROLLER_TITLES[n] for n, _ in ranking)
    unstable = [n for n in names if not _stable(results, row, n)]
    if unstable:
        text += "; unstable: " + ", ".join(CONTROLLER_TITLES[n] for n in unstable)
    paper_rank = sorted(
        (n for n in names if (row, n) in TABLE_IV), key=lambda n: TABLE_IV[(row, n)]
    )
    if paper_rank:
        text += " (paper: " + " < ".join(CONTROLLER_TITLES[n] for n in paper_rank) + ")"
    return text + "."


def _usable_line(results: Mapping, row: str) -> str:
    """The row's ranking among the controllers whose torque a motor could follow."""
    names = [
        n
        for n in CONTROLLERS
        if _stable(results, row, n)
        and results[(row, n)].metrics.torque_variation_nm_per_s < USABLE_TORQUE_VARIATION
    ]
    ranking = _ranking(results, row, names)
    if not ranking:
        return ""
    run_in_row = {n for r, n in results if r == row}
    excluded = sorted((set(CONTROLLERS) - set(names)) & run_in_row)
    when = {n: results[(row, n)].metrics.time_of_max_error_s for n, _ in ranking}
    text = f"- {ROW_TITLES[row]}: " + " < ".join(
        f"{CONTROLLER_TITLES[n]} {v:.3g}° (t = {when[n]:.2f} s)" for n, v in ranking
    )
    if excluded:
        text += f"; set aside: {', '.join(CONTROLLER_TITLES[n] for n in excluded)}"
    return text


def winners_paragraph(results: Mapping) -> str:
    """Who has the lowest max error in each row, among all laws and among the usable ones."""
    lines = [line for row in RANKED_ROWS if (line := _winner_line(results, row))]
    usable = [line for row in RANKED_ROWS[1:] if (line := _usable_line(results, row))]
    return (
        "Who wins, by the max error norm:\n\n"
        + "\n".join(lines)
        + f"\n\nThe same among the controllers whose torque is usable (total variation below "
        f"{USABLE_TORQUE_VARIATION:g} N·m/s; the time is when the max error occurs):\n\n"
        + "\n".join(usable)
    )


# -- why the errors differ from the paper's ---------------------------------------------------
def mismatch_paragraph(results: Mapping) -> str:
    """How far the perturbed models are from the robot, and what that does to CTC."""
    lines = []
    for row in ("upper_bound", "lower_bound"):
        run = results.get((row, "ctc"))
        if run is None:
            continue
        mismatch = model_mismatch(run.scenario)
        lines.append(
            f"- {ROW_TITLES[row]}: the controllers' gravity term is off by up to "
            f"{mismatch.gravity_error_nm:.2f} N·m per motor at home (the true G is 0.63 N·m per "
            f"motor), and max |eig(H⁻¹Ĥ)| = {mismatch.max_eig_ratio:.2f} along the trajectory"
        )
    ctc_upper, paper_ctc = _max(results, "upper_bound", "ctc"), TABLE_IV[("upper_bound", "ctc")][0]
    if not lines or ctc_upper is None:
        return ""
    return (
        "Why the errors under uncertainty differ from Table IV. The uncertainty of "
        "scenarios.md scales eta_2 and eta_3 by 1.15 or 0.85 as well as alpha1, alpha2 "
        "and gamma: limb 3 is placed at 276° (or 204°) instead of 240° in the controllers' "
        "model, so the model is not just heavier or lighter but geometrically different "
        "and no longer 3-fold symmetric:\n\n"
        + "\n".join(lines)
        + f"\n\nWith CTC the error follows this mismatch almost unattenuated: CTC's max "
        f"error is {ctc_upper:.2f}° here against the paper's {paper_ctc}° "
        f"(×{ctc_upper / paper_ctc:.1f}). The paper does not say how its Simscape model "
        "was perturbed; a smaller effective mismatch there would explain its smaller "
        "errors for the model-based laws."
    )


def _rows_where_pc_is_beaten(results: Mapping) -> str:
    """ "row: who is below the PC's max error" for each Table IV row the PC does not win."""
    texts = []
    for row in TABLE_IV_ROWS:
        ranking = _ranking(results, row, CONTROLLERS)
        if not _stable(results, row, "pc") or ranking[0][0] == "pc":
            continue
        pc_max = _max(results, row, "pc")
        below = ", ".join(
            f"{CONTROLLER_TITLES[n]} {v:.3g}°" for n, v in ranking if v < (pc_max or np.inf)
        )
        texts.append(f"{ROW_TITLES[row]}: {below} below the PC's {pc_max:.3g}°")
    return "; ".join(texts)


def predicted_poles_paragraph(results: Mapping) -> str:
    """What the gains predict: the error dynamics' poles of CTC, SMC and the PC."""
    ideal_runs = {n: results.get(("ideal", n)) for n in ("ctc", "smc", "pc")}
    if not all(ideal_runs.values()):
        return ""
    poles = {n: error_dynamics_poles(r.scenario)["poles"] for n, r in ideal_runs.items()}

    def slowest(p):
        return float(np.min(np.abs(p.real)))

    smc_gains, ctc_gains = ideal_runs["smc"].scenario.gains(), ideal_runs["ctc"].scenario.gains()
    layer_gain = smc_gains.switching[0, 0] / smc_gains.boundary_layer
    smc_factor = (smc_gains.kp[0, 0] + layer_gain * smc_gains.surface[0, 0]) / ctc_gains.kp[0, 0]
    pc_poles = ", ".join(f"{p:.1f}" for p in np.sort_complex(poles["pc"]))
    pc_best = all(
        (ranking := _ranking(results, row, CONTROLLERS)) and ranking[0][0] == "pc"
        for row in TABLE_IV_ROWS
        if any((row, n) in results for n in CONTROLLERS)
    )
    if pc_best:
        verdict = (
            "Accordingly the PC has the lowest max error in every Table IV row here, as in the "
            "paper."
        )
    else:
        verdict = (
            "Even so, the PC does not have the lowest max error in every Table IV row here: "
            + _rows_where_pc_is_beaten(results)
            + "."
        )
    return (
        "What the gains predict. With Kp = Kd (Table III) the CTC error dynamics "
        f"s² + Kd s + Kp have a slow pole at {slowest(poles['ctc']):.3f} rad/s: a "
        "model-error acceleration eta at 0.25 Hz reaches e almost unattenuated "
        "(e ≈ eta / (Kp (1 + jω))). Inside its boundary layer SMC adds gamma/phi_b = "
        f"{layer_gain:.0f} to both gains (slow pole {slowest(poles['smc']):.3f} "
        f"rad/s), which divides that error by about {smc_factor:.1f} but keeps the same slow "
        "structure. The PC's δa = -h - etâ, with etâ integrating 2 G_a h, is a PID on the "
        f"error: poles {pc_poles} rad/s, and the integral action removes the slowly varying "
        "part of eta. " + verdict
    )


# -- SMC + TDE --------------------------------------------------------------------------------
def _tde_loop_line(run) -> str:
    """The TDE's sampled loop in one row: spectral radii inside and outside the layer."""
    mismatch = model_mismatch(run.scenario)
    inside = [tde_spectral_radius(lam, run.scenario) for lam in mismatch.tde_eigs]
    outside = [
        tde_spectral_radius(lam, run.scenario, outside_layer=True) for lam in mismatch.tde_eigs
    ]
    stability = "unstable" if max(inside) > 1.0 else "stable"
    return (
        f"- {ROW_TITLES[run.scenario.name]}: lam = "
        + ", ".join(f"{lam:.2f}" for lam in mismatch.tde_eigs)
        + "; inside the boundary layer (Kd + gamma/phi_b) "
        + ", ".join(f"{r:.4f}" for r in inside)
        + f" ({stability}); outside it (Kd alone) "
        + ", ".join(f"{r:.4f}" for r in outside)
        + f". Torque variation {run.metrics.torque_variation_nm_per_s:.1f} N·m/s.\n"
    )


def tde_paragraph(results: Mapping) -> str:
    """Why the SMC + TDE torque oscillates: the sampled loop, with and without noise."""
    tde = results.get(("upper_bound", "smc_tde"))
    quiet = results.get(("upper_bound_no_noise", "smc_tde"))
    pc = results.get(("upper_bound", "pc"))
    if tde is not None and not tde.stable:
        return (
            f"SMC + TDE under the upper bound is unstable here (t = {tde.verdict.end_time_s:.2f}"
            f" s, {tde.verdict.reason}); its errors and torques are not measurements."
        )
    if tde is None or pc is None:
        return ""
    text = (
        "SMC + TDE. Its tracking error under uncertainty is "
        f"{tde.metrics.max_error_deg:.3f}° max (upper bound), with a torque of peak "
        f"{tde.metrics.peak_torque_nm:.1f} N·m and total variation "
        f"{tde.metrics.torque_variation_nm_per_s:.0f} N·m/s (dominant frequency "
        f"{format_number(dominant_frequency(tde), 0)} Hz), against "
        f"{pc.metrics.peak_torque_nm:.2f} N·m and {pc.metrics.torque_variation_nm_per_s:.1f} "
        "N·m/s for the PC."
    )
    if quiet is not None:
        text += f" Without noise: {quiet.metrics.torque_variation_nm_per_s:.0f} N·m/s."
    text += (
        " The sampled loop explains it. The TDE's one-step map of the torque error is "
        "I - ĤH⁻¹; with the SMC feedback, the spectral radius of the 1 kHz loop for each "
        "eigenvalue lam of I - ĤH⁻¹ at home (scalar modal model, explicit plant, ZOH) is:\n\n"
    )
    for row in ("upper_bound", "lower_bound"):
        run = results.get((row, "smc_tde"))
        if run is not None:
            text += _tde_loop_line(run)
    return text + (
        "\nWhere the layer loop is unstable the torque grows until the switching term "
        "saturates, and stays in a bounded high-frequency oscillation "
        "(fig_torque_zoom_chattering_tde.png). The paper attributes the TDE's oscillatory "
        "torque to the noise; compare the with/without-noise numbers above."
    )


# -- the PC variants, SMC's boundary layer, sampling ------------------------------------------
def literal_threshold(results: Mapping) -> float:
    """-eps (Kp + P B) / (P B): below this etâ_j the literal PC's axis-j loop loses stiffness.

    From the gains of the literal PC run in ``results``, or of the shipped ideal scenario.
    """
    run = next((r for (_, n), r in results.items() if n == "pc_literal"), None)
    scenario = run.scenario if run else load_scenario(paper_scenario_path("ideal"), "pc_literal")
    g = scenario.gains()
    p, b, kp = g.P[0, 0], g.backstepping[0, 0], g.kp[0, 0]
    return -g.epsilon * (kp + p * b) / (p * b)


def _describe_pc_run(run) -> str:
    if run.stable:
        return f"{run.metrics.max_error_deg:.3g}°"
    return f"unstable at t = {run.verdict.end_time_s:.2f} s ({run.verdict.reason})"


def pc_variants_paragraph(results: Mapping) -> str:
    """The PC as the proof has it against Eq. (53) as printed, row by row."""
    lines, literal_unstable, proof_unstable = [], [], []
    for row in RANKED_ROWS:
        proof, literal = results.get((row, "pc")), results.get((row, "pc_literal"))
        if proof is None or literal is None:
            continue
        if not literal.stable:
            literal_unstable.append(ROW_TITLES[row])
        if not proof.stable:
            proof_unstable.append(ROW_TITLES[row])
        lines.append(
            f"- {ROW_TITLES[row]}: proof {_describe_pc_run(proof)}, "
            f"literal {_describe_pc_run(literal)}"
        )
    if not lines:
        return ""
    summary = (
        f"Here the literal variant is unstable in {len(literal_unstable)} of {len(lines)} rows"
        + (f" ({', '.join(literal_unstable)})" if literal_unstable else "")
        + f", the proof variant in {len(proof_unstable)}."
    )
    return (
        "The two PC variants (max ‖e‖). The literal Eq. (53) multiplies etâ by "
        "s(h) = h / max(‖h‖, eps) elementwise: near convergence s(h) → 0, so etâ "
        "compensates less and less while it keeps integrating 2 G_a h, and the cross term "
        "2 Σ etâ_j h_j (1 - s_j(h)) left in V̇_C has no sign; the proof's V̇_C bound does not "
        "apply to it. Worse, inside ‖h‖ <= eps the term is a feedback on each axis: with "
        "the exact model, ë_j = -Kd ė_j - Kp e_j - P (1 + etâ_j / eps)(ė_j + B e_j), whose "
        f"stiffness turns negative as soon as etâ_j < -eps (Kp + P B) / (P B) = "
        f"{literal_threshold(results):.3g} rad/s², and etâ_j integrates h_j, whose sign "
        "nothing controls. "
        + summary
        + "\n\n"
        + "\n".join(lines)
        + "\n\nfig_pc_variants.png shows the error norms and etâ of both."
    )


def chattering_paragraph(results: Mapping) -> str:
    """SMC's boundary layer: the chattering ratio at the shipped phi_b and at the narrower
    one of the chattering run (each read from its run's gains)."""
    smc, chat = results.get(("upper_bound", "smc")), results.get(("upper_bound", "smc_chattering"))
    if smc is None or chat is None:
        return ""
    max_eig_ratio = model_mismatch(smc.scenario).max_eig_ratio
    period = smc.scenario.controller.period_s
    gamma = smc.scenario.gains().switching[0, 0]
    phi_smc, phi_chat = smc.scenario.gains().boundary_layer, chat.scenario.gains().boundary_layer

    def ratio(phi):
        return gamma * period * max_eig_ratio / phi

    return (
        f"SMC's boundary layer (not in the paper). With phi_b = {phi_smc:g} rad/s the "
        "chattering ratio gamma T max|eig(H⁻¹Ĥ)| / phi_b is "
        f"{ratio(phi_smc):.2f} and the torque is smooth "
        f"({smc.metrics.torque_variation_nm_per_s:.1f} N·m/s); with "
        f"phi_b = {phi_chat:g} rad/s it is {ratio(phi_chat):.2f} and the "
        f"torque chatters ({chat.metrics.torque_variation_nm_per_s:.0f} N·m/s, peak "
        f"{chat.metrics.peak_torque_nm:.1f} N·m) for a max error of "
        f"{chat.metrics.max_error_deg:.3f}° instead of {smc.metrics.max_error_deg:.3f}°."
    )


def sampling_paragraph(results: Mapping) -> str:
    """Whether the controllers see the state of their tick (what the ideal-row residual is)."""
    tde_ideal = results.get(("ideal", "smc_tde"))
    fraction = None if tde_ideal is None else sampling_offset_ticks(tde_ideal)
    if fraction is None:
        return ""
    period = tde_ideal.scenario.controller.period_s
    peak_rate = tde_ideal.scenario.desired_trajectory().peak_norms()[1]
    lag_deg = np.degrees(peak_rate * abs(fraction) * period)
    worst = max((_max(results, "ideal", n) or 0.0) for n in CONTROLLERS)
    text = (
        f"Sampling ({tde_ideal.scenario.plant.kind} plant). The x the controllers "
        f"sample at tick t_k lies {fraction:+.3f} of a tick from the logged state "
        "x(t_k) (measured from the states SMC + TDE stores at its ticks; the ticks run "
        f"{1e6 * SAMPLE_LEAD_S:g} us before t_k, and x_d is sampled at the same instant)"
    )
    if abs(fraction) < 0.05:
        return text + (
            f": the controllers see the state of their tick, not a stale one (at the "
            f"trajectory's peak rate the offset is {lag_deg:.5f}°). The ideal-row errors "
            f"(at most {worst:.4f}°) are therefore not a sampling mismatch: what is left "
            "in ideal conditions is the zero-order hold of the torque over each period "
            "(first order in T: tests/test_scenarios.py) and each law's own transient."
        )
    return text + (
        f", a mismatch of up to {lag_deg:.4f}° at the trajectory's peak rate; the "
        f"ideal-row errors are at most {worst:.4f}°."
    )


DISCUSSION_POINTS = (
    winners_paragraph,
    mismatch_paragraph,
    predicted_poles_paragraph,
    tde_paragraph,
    pc_variants_paragraph,
    chattering_paragraph,
    sampling_paragraph,
)


def discussion(results: Mapping) -> str:
    """Plain-words findings computed from the tracking runs, one paragraph per point."""
    return "\n\n".join(p for point in DISCUSSION_POINTS if (p := point(results)))
