"""The words of ``rspm verify``: report.md, sdp_log.csv and results.json from the results
(:mod:`~rspm_drake.analysis.verification_results`) and the findings
(:mod:`~rspm_drake.analysis.findings`).

Each section of the report is one short function returning its Markdown parts; nothing here
judges: verdicts and checks come from :func:`rspm_drake.analysis.findings.judge`.
"""

from __future__ import annotations

import csv
import functools
import io
import json

import numpy as np

from rspm_drake.analysis import continuum, error_simulation, margins, saturation, setups
from rspm_drake.analysis.families import family_title
from rspm_drake.analysis.findings import (
    OVERSTATEMENT,
    ContinuumFinding,
    CorrectedEquationFinding,
    DecreaseFinding,
    DiskMargins,
    DisturbanceBoundFinding,
    Findings,
    LiteralLawFinding,
    MultiloopFinding,
    PrintedEquationFinding,
    QuadraticFormFinding,
    ReductionFinding,
    RlpmFinding,
    RobustStabilityFinding,
    SaturationFinding,
    TdeFinding,
    judge,
    torque_steps,
)
from rspm_drake.analysis.verification_results import (
    VerificationResults,
    box_text,
    has_noise,
)
from rspm_drake.paper import TABLE_IV
from rspm_drake.tables import MISSING, format_degrees, format_significant, markdown_table
from rspm_drake.verdicts import NOT_PROVED, PROVED, REFUTED

INTRO = (
    "Paper: Ahmadi et al., Robotica 2024, Eqs. (36)-(56). Robot: the paper's (nominal plant); "
    "controllers: the laws of `rspm_drake.control.laws` with the Table III gains, periods, "
    "trajectories, model uncertainty, noise and disturbance of the shipped scenario files "
    "(`rspm_drake/scenarios/*.yaml`). Every SDP was solved with Clarabel (cvxpy) and "
    "accepted only after a numpy re-check of every LMI over the whole sample set "
    "(`sdp_log.csv`). Runs of the full explicit model use the batch engine "
    "(`rspm_drake.simulation.batch.simulate_batch`: the nonlinear explicit plant and the "
    "laws' compiled digital ticks, the Drake diagram's to 1e-4° on the paper's runs)."
)
MISPRINTS = [
    [
        "Eq. (50)",
        "Bᵀ P + P Bᵀ = -Υ with B positive definite (the text calls B Hurwitz)",
        "(-B)ᵀ P + P(-B) = -Υ: -B is Hurwitz, P = Υ/(2B) = I",
    ],
    [
        "Eq. (52), first line",
        "V̇_z1 = -z1ᵀ B z1",
        "z1ᵀ ż1 = -z1ᵀ B z1 + z1ᵀ z̄, since ż1 = z̄ - B z1 (Eq. (48))",
    ],
    [
        "Eq. (52), last line",
        "z̄ᵀ(BᵀP + PBᵀ) z̄ = -z̄ᵀ Υ z̄",
        "2 z̄ᵀ P B z̄ = +z̄ᵀ Υ z̄ with the corrected P (ż̄ contains +B z̄, Eq. (49))",
    ],
    [
        "Eqs. (53), (56)",
        "delta_a = -h - etâ ⊙ s(h)",
        "both: 'proof' (-h - etâ, for which the h-E terms cancel) and 'literal'",
    ],
    [
        "Eq. (55)",
        "quadratic part -2z̄ᵀP(Kd z2 + (Kp+B²)z1) - 2hᵀh - z̄ᵀΥz̄",
        "ζᵀMζ of `rspm_drake.analysis.lyapunov.vdot_quadratic_form`, derived from Eqs. (42)-(49)",
    ],
    [
        "after Eq. (55)",
        "-2z̄ᵀP(Kd z2 + (Kp+B²)z1) is negative definite",
        "it is indefinite (see the verdicts)",
    ],
    [
        "Eq. (39)",
        "eta treated as an external signal",
        "eta = (Δ - I)(a_r - xddot_d) - Δν depends on a_r, hence on etâ: the Δ-form error "
        "dynamics keep that loop",
    ],
]
EQ50_PROOF = (
    "Proof for any positive-definite B: a symmetric solution X also solves the transposed "
    "equation XB + BX = -Υ; adding the two, S X + X S = -Υ with S = (B + Bᵀ)/2 ≻ 0. In S's "
    "eigenbasis X̃_ij = -Ῡ_ij/(λ_i + λ_j): the Hadamard product of -Ῡ ≺ 0 and the Cauchy "
    "matrix [1/(λ_i + λ_j)] ≻ 0, so X ≺ 0 (Schur product theorem; the Lyapunov inertia "
    "theorem for the anti-Hurwitz S). No positive-definite solution exists."
)
VC_TEXT = (
    "Exactly, from Eqs. (42)-(49) with etâdot = 2 Ga h and delta_a = -h - etâ: "
    "V̇_C = ζᵀMζ + Pi, ζ = (z1, z̄), Pi = -Eᵀ Ga⁻¹ etȧ, with "
    "M = [[-B, ½I + NᵀP], [·, sym(2P(B - Kd)) - 2P²]], N = Kd B - Kp - B². "
    "The paper's claim V̇_C < 0 under Assumption 1 needs M ≺ 0."
)
VC_RUNS_TEXT = (
    "V_C along PC runs of the error model (the digital law, Δ(t) and ν(t) along the phi "
    "trajectory, the scenario's own noise sequence). V̇_C (central differences) is "
    "split into the quadratic term ζᵀMζ, the literal law's leftover, Pi and the residual "
    "(noise, the Euler adaptation update, finite differences); each interval where V_C "
    "increases is attributed to the term with the largest positive integral over it."
)
VC_REAL_TEXT = (
    "V_C along PC runs of the full explicit model (`lyapunov.decrease_along_run`): z1, z2 "
    "from the plant's state, a_r of Eq. (37) from the state the law measured (noise "
    "included) and the etâ it used (the logged internal state, aligned to the ticks by "
    "replaying the law's update: lag and replay difference shown), eta = xddot - a_r with "
    "xddot the forward difference of the plant's rate over each hold interval. 'no noise' "
    "is the same scenario with its noise removed, to separate the noise's share."
)
ROBUSTNESS_TEXT = (
    "Error dynamics (e = x_d - x, Δ = H⁻¹Ĥ, ν = Ĥ⁻¹[(H - Ĥ)xddot_d + (C - Ĉ)xdot + G - Ĝ - d]):"
    " ë = -Δ(a - xddot_d) + Δν for every law of the form tau = Ĥa + Ĉxdot + Ĝ; the feedback "
    "matrices are the Jacobians of the laws of `control_laws`. Assumptions: "
    "(i) Δ(x(t)) stays in the convex hull of the sampled set; (ii) ‖ν(t)‖ <= its maximum "
    "over the trajectory tube (the error stays in the tube); (iii) SMC's sat is the "
    "time-varying gain diag(k), k_i in [0, 1/phi_b] (exact) or its linear region; (iv) the "
    "TDE analysis is the classical acceleration-error recursion with Ĥ and the plant's "
    "C xdot + G held over one period; (v) the sampled-data families hold Δ and ν over a "
    "tick. Radius r scales the box about the nominal model (r = 1: {box}, the models of the "
    "upper- and lower-bound scenario files); the margin ratio is the certified r, as "
    "MATLAB's robstab reports it. The destabilizing search looks for a frozen (constant) Δ "
    "with an unstable error system on the perimeters of the scaled boxes, at every sampled "
    "pose; where it lands on a near-singular pose of the perturbed model (large "
    "cond(J_sigma)), the limit is the model description breaking down (Ĥ unbounded), not "
    "the law. Samples: "
)
BOUNDS_TEXT = (
    "Invariant ellipsoid {ξᵀY⁻¹ξ <= 1} for ‖ν‖ <= ν̄ (S-procedure, decay rate α swept): since "
    "ξ(0) = 0 lies inside, ‖e(t)‖ <= the bound for all t. Simulations of the same uncertain "
    "linear system: along the trajectory (Δ(t), ν(t) of the scenario), the frozen worst-case "
    "(peak-to-peak) input, and random switching of Δ with worst-case inputs. ν̄ is the "
    "maximum over a tube around the trajectory (in brackets: on the trajectory alone); the "
    "tube starts at ±3°, ±30°/s and is grown to the ellipsoid's own bounds on e and edot "
    "until it contains them (a fixed point: the bound scales linearly in ν̄), so assumption "
    "(ii) is met, up to ±10°, ±300°/s; 'not reached' marks a bound that outgrows its tube "
    "(ν grows with the rate through C xdot), which then holds only while the error stays in "
    "the tube shown. The last column checks that x_d plus the bound stays in the ±25° box "
    "where Δ was sampled (assumption (i))."
)
RUNS_TEXT = (
    "Runs of every controller of the shipped scenarios (as shipped: the upper and "
    "lower rows with their noise), max / mean ‖e‖ in degrees: the error model (1 kHz "
    "digital law, sat and s(h) nonlinear), the full explicit model, and the paper's "
    "Table IV (the prototype runs are those of `rspm reproduce`):"
)
VALIDATION_TEXT = (
    "The error model (Δ and ν evaluated on x_d, not on x) against runs of the full "
    "explicit model (`simulate_batch`: the same digital law, gains, "
    "controller model, trajectory, disturbance and noise sequence), over the samples "
    "both have; for the PC also the estimate etâ (rad/s², largest difference of the "
    "largest value):"
)
MARGINS_TEXT = (
    "Frozen-time linearization at points of the phi trajectory (x = x_d, xdot = xdot_d; the "
    "PC's etâ frozen at -ν, the value that cancels the model error there; the TDE's history "
    "at the previous sample of the trajectory); plant: the explicit model (nominal); "
    "controller: the law of `control_laws` with its model (nominal, upper or lower bound), "
    "differentiated as it runs. Two loops side by side: **continuous** (the law read as a "
    "continuous-time controller, the usual analysis; it ignores the sampling) and "
    "**sampled** (exact: the plant discretized with its zero-order hold at T = 1 ms, "
    '`control.c2d(..., method="zoh")`, closed with the discrete law: x(t_k) sampled, the '
    "torque held on [t_k, t_k+1); SMC + TDE exists only there). The hold costs about "
    "ω_c T/2 of phase at the crossover ω_c (table below). Loop at a time at the actuator "
    "inputs, L = -KP, in s or in z = e^{jωT} up to the Nyquist frequency π/T. The open-loop "
    "plant is unstable (gravity), so each loop has a *lower* gain margin (the loop gain may "
    "drop by that factor); the continuous upper one is infinite when the phase never crosses "
    "-180° again, the sampled one is finite (at the latest at π/T, where L is real). Minimum "
    "over the three channels. Sampled margins come from python-control's frequency-response "
    "(FRD) method on a dense grid plus the points z = ±1 (its polynomial method in z is "
    "numerically unreliable for these loops, whose poles cluster near z = 1); 'PM check' is "
    "this module's own Brent-refined sweep. Stability: max Re λ of the continuous loop, max "
    "|z| of the sampled one (< 1: stable). 'multiloop': the multiloop disk margin of the "
    "table after this one, at that point."
)
MULTILOOP_TEXT = (
    "Multiloop (MIMO) disk margins at the actuator inputs, beside the loop-at-a-time ones: "
    "the balanced (skew 0) disk margin α with all three channels perturbed at once and "
    "independently, each channel's gain becoming f = (1 + δ/2)/(1 - δ/2), abs(δ) < α "
    "(python-control `disk_margins`: α = 1/max_ω μ(S - I/2), S = (I + L)⁻¹, μ by slycot's "
    "AB13MD, its upper bound exact for three complex scalar blocks), on the same frequency "
    "grid as the loop-at-a-time disk margins, only for asymptotically stable loops. The disk "
    "implies a gain margin of ±20 log10((1 + α/2)/(1 - α/2)) dB and a phase margin of "
    "±2 atan(α/2) in every channel at once. Smallest over the margin points, with the nominal "
    "model and at the worst corner of the paper's box ({box}; corners named (inertia scale, "
    "kinematic scale), 'upper_bound' and 'lower_bound' those of the scenario files): the "
    "corner with the "
    "smallest {worst_by} disk margin, a corner where the loop is not asymptotically stable "
    "counting as 0. The loop-at-a-time margins overstate robustness where the multiloop α is "
    "more than {overstatement:g} % below their smallest (ratio in brackets)."
)
SDP_TEXT = (
    "Solver: Clarabel via cvxpy. Every solve with its status, solver and wall times and "
    "re-check is in `sdp_log.csv`; a solve whose re-check is >= 0 was not accepted (a "
    "failed bisection step, or a cutting-plane round that added constraints)."
)
RLPM_EVIDENCE = (
    "no certificate here: Eq. (68) bounds V̇_T only under τ̇_e ≈ 0 and an exact model, "
    "and the paper's Eq. (69) carries the wrong sign for its own τ_e = τ_rl - τ_r (the "
    "toolkit adds τ_rl - ξ_e). The evidence is the Table V runs of `rspm reproduce` "
    "(reproduction report, '../report.md' when written by it): the RLPM on the "
    "prototype with the hysteretic ankle, nominal and upper-bound model + noise; and "
    "tests/test_ankle.py, where ξ_e converges at the rate K predicts (Eq. (65))"
)
# The header of each table of the report.
FORM_HEADER = [
    "quadratic form",
    "eigenvalues (min, max)",
    "negative definite",
    "witness e, edot (rad, rad/s)",
]
DECREASE_HEADER = [
    "scenario",
    "controller",
    "noise",
    "max / mean ‖e‖ (°)",
    "time V_C increases",
    "where and why",
]
ESTIMATE_HEADER = ["scenario", "controller", "noise", "lag (ticks)", "replay difference"]
RADIUS_HEADER = [
    "family",
    "CQLF at r = 1",
    "certified radius (margin ratio)",
    "first failed r",
    "destabilizing frozen perturbation (upper bound)",
    "SDP time (s)",
]
BOUND_HEADER = [
    "scenario",
    "family",
    "ν̄ (rad/s²)",
    "tube",
    "bound ‖e‖ (°)",
    "bound ‖edot‖ (°/s)",
    "α (1/s)",
    "re-check",
    "simulated max ‖e‖ (°)",
    "bound >= simulation",
    "explicit-plant max ‖e‖ (°)",
    "x_d + bound in the ±25° box",
]
RUNS_HEADER = [
    "scenario",
    "controller",
    "error model",
    "explicit model",
    "largest torque step per tick (N·m)",
    "paper (Table IV)",
]
VALIDATION_HEADER = [
    "scenario",
    "controller",
    "model (inertia, kinematic scale)",
    "noise",
    "duration (s)",
    "explicit max ‖e‖ (°)",
    "error model max ‖e‖ (°)",
    "max abs(Δ‖e‖) (°)",
    "max ‖Δe‖ (°)",
    "etâ: max ‖Δetâ‖ of max ‖etâ‖",
]
PHASE_LOSS_HEADER = [
    "controller",
    "model",
    "PM continuous (°)",
    "PM sampled (°)",
    "loss (°)",
    "ω_c (rad/s)",
    "ω_c T/2 (°)",
]
MARGIN_HEADER = [
    "controller",
    "model",
    "t (s)",
    "continuous: max Re λ (1/s)",
    "PM (°) at ω_c (rad/s)",
    "GM low / high",
    "disk margin",
    "multiloop",
    "max σ(S)",
    "sampled: max abs z",
    "PM (°) at ω_c (rad/s)",
    "PM check (°)",
    "GM low / high",
    "disk margin",
    "multiloop",
    "max σ(S)",
]
MULTILOOP_HEADER = [
    "controller",
    "loop",
    "nominal: loop at a time",
    "nominal: multiloop α (disk GM, PM at ω)",
    "worst corner",
    "worst corner: loop at a time",
    "worst corner: multiloop α (disk GM, PM at ω)",
    "loop at a time overstates: nominal / worst corner",
]
SDP_HEADER = [
    "SDPs",
    "count",
    "solver time (s)",
    "wall time (s)",
    "passed the re-check",
    "worst passing re-check",
    "statuses",
]


# -- cells (numbers and tables: rspm_drake.tables, as every report prints them) ------------------
def _vector(v, digits: int = 4) -> str:
    return str(np.round(np.asarray(v, dtype=float), digits).tolist())


def _span(eigenvalues: np.ndarray) -> str:
    return f"[{eigenvalues.min():.1f}, {eigenvalues.max():.1f}]"


def _noise_label(noisy: bool) -> str:
    return "yes" if noisy else "no"


def run_cell(run: error_simulation.ErrorModelRun) -> str:
    """max / mean ‖e‖ (degrees) of an error-model run, or where it diverged."""
    if not np.all(np.isfinite(run.e)):
        bad = int(np.argmin(np.all(np.isfinite(run.e), axis=1)))
        return f"diverged at t = {run.t[max(bad - 1, 0)]:.3f} s"
    return f"{run.max_error_deg:.3f} / {run.mean_error_deg:.3f}"


def explicit_cell(result) -> str:
    """max / mean ‖e‖ (degrees) of an explicit-plant run, or where it stopped."""
    if result is None:
        return MISSING
    if not result.stable:
        return f"unstable: {result.verdict.reason}"
    m = result.metrics
    return f"{m.max_error_deg:.3f} / {m.mean_error_deg:.3f}"


# -- the verdicts' evidence, in words -------------------------------------------------------------
@functools.singledispatch
def evidence(finding) -> str:
    """The evidence of a finding of :class:`~rspm_drake.analysis.findings.Findings`, in
    words."""
    raise TypeError(f"no evidence text for {type(finding).__name__}")


@evidence.register
def _(finding: PrintedEquationFinding) -> str:
    return finding.argument


@evidence.register
def _(finding: CorrectedEquationFinding) -> str:
    solution = "P = Υ/(2B) = I" if finding.is_identity else f"P = {_vector(finding.P, 12)}"
    return (
        f"{solution}, eigenvalues {_vector(finding.eigenvalues, 12)}, residual "
        f"{finding.residual:.1e}"
    )


@evidence.register
def _(finding: QuadraticFormFinding) -> str:
    form = finding.form
    text = f"as a form in (z1, z̄) its eigenvalues span {_span(form.eigenvalues)}"
    if form.negative_definite:
        return text
    return (
        f"{text}; e.g. e = {_vector(form.witness_e)}, edot = {_vector(form.witness_edot)} "
        "makes it positive"
    )


@evidence.register
def _(finding: LiteralLawFinding) -> str:
    text = "the literal law leaves 2 Σ etâ_j h_j (1 - s_j(h)) in V̇_C, of either sign"
    if finding.error_model_run is not None:
        text += f"; with it the error model, upper-bound model: {run_cell(finding.error_model_run)}"
    if finding.error_model_decrease is not None:
        share = 100 * finding.error_model_decrease.fraction_increasing
        text += f" (V_C increases {share:.0f} % of the time before)"
    if finding.explicit_run is not None:
        text += f"; the full explicit model: {explicit_cell(finding.explicit_run)}"
    if finding.explicit_decrease is not None:
        text += f"; V_C along that real log: {finding.explicit_decrease.summary()}"
    return text


@evidence.register
def _(finding: DecreaseFinding) -> str:
    form = finding.form
    text = (
        "even with the proof variant V̇_C = ζᵀMζ, ζ = (z1, z̄), M's eigenvalues in "
        f"{_span(form.eigenvalues)}"
    )
    if not form.negative_definite:
        text += f"; V_C grows at e = {_vector(form.witness_e)}, edot = {_vector(form.witness_edot)}"
    text += (
        f". It would hold with Kp = Kd B - B² + ½P⁻¹ = {finding.decoupling_kp:.1f} I (M's "
        f"largest eigenvalue then {finding.decoupled_max_eigenvalue:.1f})"
    )
    if finding.explicit_decrease is not None:
        text += (
            ". On the explicit plant (upper-bound model, no noise): "
            f"{finding.explicit_decrease.summary()}"
        )
    return text


@evidence.register
def _(finding: RobustStabilityFinding) -> str:
    found = "certified" if finding.certified else "none found"
    return (
        f"common quadratic Lyapunov function over {finding.n_samples} samples at r = 1: "
        f"{found} (t* = {finding.t_opt:.3g}, re-check {finding.recheck:.2g}); certified "
        f"radius {finding.radius:.3f} (margin ratio {finding.margin_ratio:.2f})"
    )


@evidence.register
def _(finding: ContinuumFinding) -> str:
    c = finding.covering
    where = (
        f"{c.n_proved} cells proved, {c.n_open} open, {c.n_singular} with a possibly "
        f"unreachable or singular pose; refinement depth {c.max_depth}; largest enclosure "
        f"radius {format_significant(c.largest_radius)}; {100 * c.proved_volume:.1f} % of the "
        f"region × box proved; {c.time_s:.0f} s"
    )
    found = c.counterexample
    if found is not None:
        model = ", ".join(f"{label} = {value:.4f}" for label, value in found["model"].items())
        where += (
            f"; frozen counterexample at x = {found['x_deg']}°, {model} (growth "
            f"{found['growth']:.3g} 1/s)"
        )
    return f"covering: {where}. Sampled CQLF: {finding.sampled}"


@evidence.register
def _(finding: SaturationFinding) -> str:
    region = finding.region
    if not region.certified:
        headroom = _vector(region.problem.headroom, 3)
        return f"no certified region ({region.status}); headroom {headroom} N·m"
    converged = sum(run.converged for run in finding.boundary_runs)
    text = (
        f"certified ball of position errors {region.ball_deg:.2f}° (re-check "
        f"{region.recheck:.2g}); {converged}/{len(finding.boundary_runs)} closed-loop runs from "
        f"its boundary converged, {finding.outside_converged}/{len(finding.outside_runs)} from "
        "outside it"
    )
    if finding.contradictions:
        text += " — **contradiction: a run from inside the certified region did not converge**"
    speed = finding.speed
    if speed is not None and np.isfinite(speed.largest_deg_s):
        text += (
            f"; certified up to {speed.largest_deg_s:.0f} °/s (the patient's limit "
            f"{finding.patient_speed_deg_s:g} °/s)"
        )
    return text


@evidence.register
def _(finding: TdeFinding) -> str:
    text = (
        "the delay estimate's error recursion ε_k = (I - Δ) ε_(k-1) is certified to r = "
        f"{finding.radius:.3f}"
    )
    d = finding.destabilizing
    if d is not None:
        text += (
            f"; frozen spectral radius > 1 at r = {d['radius']:.3f} (inertia × "
            f"{d['inertia_scale']:.3f}, kinematics × {d['kinematic_scale']:.3f}, x = "
            f"{d['x_deg']}°)"
        )
    if finding.radius_along:
        shown = ", ".join(f"{k} {v:.3f}" for k, v in finding.radius_along.items())
        text += f"; max over the phi trajectory of ρ(I - Δ(x_d(t))): {shown}"
    if finding.sampled_radii:
        shown = ", ".join(f"{model} {rho:.4f}" for model, rho in finding.sampled_radii.items())
        text += (
            "; spectral radius of the sampled loop (the full law, 1 kHz zero-order hold), "
            f"largest over the margin points: {shown}"
        )
    if finding.explicit_run is not None:
        text += (
            f"; explicit-plant run, upper bound: {explicit_cell(finding.explicit_run)}°, "
            f"torque steps up to {finding.torque_step_nm:.1f} N·m per tick on "
            f"{100 * finding.torque_step_share:.0f} % of the ticks"
        )
    return text


@evidence.register
def _(finding: DisturbanceBoundFinding) -> str:
    text = (
        f"invariant ellipsoid: ‖e‖ <= {format_degrees(finding.bound)}° in the disturbance scenario "
        f"(ν̄ = {finding.nu_bar:.2f} rad/s²); the paper's argument is not a proof (Pi is never "
        "shown to be dominated)"
    )
    if finding.explicit_run is not None:
        text += (
            f"; the explicit-plant run (max / mean ‖e‖ °): {explicit_cell(finding.explicit_run)}"
        )
    return text


@evidence.register
def _(finding: ReductionFinding) -> str:
    better, worse = finding.source.better.upper(), finding.source.worse.upper()
    parts = []
    for label, comparison in (
        ("explicit-plant runs", finding.explicit),
        ("error model", finding.error_model),
    ):
        if comparison is not None:
            parts.append(
                f"{label}: {better} {comparison.better_deg:.3f}° vs {worse} "
                f"{comparison.worse_deg:.3f}° ({comparison.change_percent:+.1f} %)"
            )
    parts.append("the prototype runs of `rspm reproduce` are the test on the virtual robot")
    return "; ".join(parts)


@evidence.register
def _(finding: RlpmFinding) -> str:
    return RLPM_EVIDENCE


def verdict_rows(findings: Findings) -> list[tuple[str, str, str]]:
    """(claim, verdict, evidence) of every finding of the verdict table."""
    return [(f.claim, f.verdict, evidence(f)) for f in findings.verdicts]


# -- sections -------------------------------------------------------------------------------------
def verdict_section(findings: Findings) -> list[str]:
    """The verdict table and the misprints."""
    return [
        "\n## Verdicts\n",
        markdown_table(["claim of the paper", "verdict", "evidence"], verdict_rows(findings)),
        "\n## Misprints found, and what the toolkit uses instead\n",
        markdown_table(["where", "as printed", "used here"], MISPRINTS),
    ]


def equation_50_section(r: VerificationResults) -> list[str]:
    """Section 1: Eq. (50) corrected and as printed."""
    s = r.equations.lyapunov_solution
    return [
        "\n## 1. Eq. (50)\n",
        f"Corrected equation solved numerically (`control_laws.solve_backstepping_lyapunov`, "
        f"the solver behind `PcGains.P`): P = "
        f"{_vector(s.P, 12)}, eigenvalues {_vector(s.eigenvalues, 12)}, residual "
        f"max|(-B)ᵀP + P(-B) + Υ| = {s.residual:.2e} (relative {s.relative_residual:.1e}): "
        "P is symmetric positive definite.\n",
        f"Printed equation: {r.equations.printed.argument}.\n",
        EQ50_PROOF,
    ]


def _form_row(name: str, verdict, witness: bool) -> list:
    e = verdict.eigenvalues
    shown = f"{_vector(verdict.witness_e)}, {_vector(verdict.witness_edot)}" if witness else MISSING
    return [name, f"{e.min():.2f}, {e.max():.2f}", verdict.negative_definite, shown]


def _decrease_rows(reports: dict, runs: dict, cell) -> list:
    rows = []
    for (scenario, controller, noisy), rep in reports.items():
        share = MISSING if rep is None else f"{100 * rep.fraction_increasing:.1f} %"
        run = runs.get((scenario, controller, noisy))
        rows.append(
            [
                scenario,
                controller,
                _noise_label(noisy),
                cell(run),
                share,
                MISSING if rep is None else rep.summary(),
            ]
        )
    return rows


def _estimate_parts(r: VerificationResults) -> list[str]:
    rows = [
        [*key[:2], _noise_label(key[2]), estimate.lag, f"{estimate.replay_difference:.1e}"]
        for key, estimate in r.explicit.estimates.items()
        if key in r.explicit.decrease
    ]
    if not rows:
        return []
    return [
        "\nThe logged etâ of those runs against the law's update replayed on the "
        "logged measured state (relative difference):\n",
        markdown_table(ESTIMATE_HEADER, rows),
    ]


def vc_section(r: VerificationResults) -> list[str]:
    """Section 2: the quadratic forms of V̇_C and V_C along the PC runs."""
    q = r.equations
    forms = [
        _form_row("M (paper gains)", q.true_form, True),
        _form_row("Eq. (55) as printed", q.printed_form, True),
        _form_row("-2z̄ᵀP(Kd z2 + (Kp+B²)z1)", q.cross_term_form, False),
        _form_row(f"M with Kp = {q.decoupling_kp:.1f} I", q.decoupled_form, False),
    ]
    real = _decrease_rows(r.explicit.decrease, r.explicit.runs, explicit_cell)
    model = _decrease_rows(
        r.error_model.decrease, r.error_model.runs, lambda run: run_cell(run) if run else MISSING
    )
    return [
        "\n## 2. V_C of Eq. (51) and its derivative\n",
        VC_TEXT + "\n",
        markdown_table(FORM_HEADER, forms),
        "\n" + VC_REAL_TEXT + "\n",
        markdown_table(DECREASE_HEADER, real),
        *_estimate_parts(r),
        "\n" + VC_RUNS_TEXT + "\n",
        markdown_table(DECREASE_HEADER, model),
        "\n![V_C along the PC runs](fig_vc.png)\n",
    ]


def _radius_row(r: VerificationResults, family: str) -> list:
    radius, common = r.robustness.radii[family], r.robustness.cqlf[family]
    d = radius.destabilizing
    if d is None:
        destabilizing = f"none found up to r = {format_significant(radius.searched_to)}"
    else:
        destabilizing = (
            f"r = {d['radius']:.3f}: inertia × {d['inertia_scale']:.3f}, kinematics × "
            f"{d['kinematic_scale']:.3f}, x = {d['x_deg']}°, growth {d['growth']:.3g}"
        )
        conditioning = r.robustness.destabilizing_conditioning.get(family)
        if conditioning is not None:
            destabilizing += f" (the model's cond(J_sigma) there: {conditioning['cond']:.3g})"
    certificate = (
        f"{'yes' if common.certified else 'no'} (t* = {common.t_opt:.3g}, re-check "
        f"{common.worst_recheck:.2g}, {common.n_active}/{common.n_matrices} LMIs)"
    )
    solve_time = sum(x.solve_time_s for x in radius.records)
    return [
        family_title(family),
        certificate,
        f"{radius.radius:.3f}",
        format_significant(radius.failed_radius, 4),
        destabilizing,
        f"{solve_time:.2f}",
    ]


def robustness_section(r: VerificationResults) -> list[str]:
    """Section 3: CQLF at the paper's box and certified radii."""
    text = ROBUSTNESS_TEXT.format(box=box_text()) + r.robustness.operating_description + ".\n"
    return [
        "## 3. Certified robustness (cvxpy + Clarabel)\n",
        text,
        markdown_table(RADIUS_HEADER, [_radius_row(r, family) for family in r.robustness.radii]),
        "\n![certified radius vs the paper's box](fig_radius.png)\n",
    ]


CONTINUUM_TEXT = (
    "The certificates of sections 3 and 4 hold at the sampled Δ only. Here they are proved "
    "for every orientation of a region and every model of the box: the region × the "
    "kinematic scale is cut into cells, Δ/s_I is enclosed on each cell rigorously "
    "({method}; a proof, not a sample), the inertia scale enters exactly through its two "
    "end points (Ĥ is linear in it), and each LMI, affine in Δ, is proved on the whole "
    "enclosure by the S-procedure with one multiplier per entry (norm-bounded, entrywise "
    "uncertainty). One common P per family is found by an SDP over the cells (cutting "
    "planes), every cell is re-checked in numpy, and failing cells are split (branch and "
    "bound) until all are proved, a budget is hit, or a frozen counterexample is found. "
    "Cells whose enclosure cannot exclude an unreachable or singular pose are reported, "
    "never certified. Regions (the tube about each shipped trajectory is the one ν̄ "
    "assumes): {regions}. {cost}"
)
CELLS = "cells proved / open / pose not excluded"
CONTINUUM_HEADER = [
    "family",
    "region",
    "verdict",
    CELLS,
    "depth",
    "largest enclosure radius",
    "proved share",
    "time (s)",
    "sampled CQLF (section 3)",
]
CONTINUUM_RADIUS_HEADER = [
    "family", "box", "region", "box radius r", "verdict", CELLS, "time (s)",
]  # fmt: skip
CONTINUUM_ELLIPSOID_HEADER = ["scenario", "family", "tube", "verdict", CELLS, "depth", "time (s)"]


def _cells(result) -> str:
    return f"{result.n_proved} / {result.n_open} / {result.n_singular}"


def _covering_verdict(result) -> str:
    if result.proved:
        return PROVED
    if result.counterexample is not None:
        return f"{REFUTED} (frozen counterexample)"
    return f"{NOT_PROVED} (budget)"


def continuum_section(r: VerificationResults, findings: Findings) -> list[str]:
    """Section 3b: the certificates on the continuum (the covering)."""
    if r.continuum is None:
        return [
            "## 3b. Certificates on the continuum\n",
            "Not run (`rspm verify --quick`: the sampled analyses only).\n",
        ]
    c = r.continuum
    sampled_s = r.timings.get("(a) CQLF at r = 1 and (b) radii", np.nan)
    cost = (
        f"{c.lyapunov.n_enclosed} cells enclosed in {c.lyapunov.enclosure_s:.0f} s; the "
        f"coverings took {c.lyapunov.time_s:.0f} s on the second core (the sampled CQLFs "
        f"and radii {sampled_s:.0f} s); each round's cell counts and depth are in "
        "covering_log.csv, each SDP in sdp_log.csv."
    )
    rows = [
        [
            f.family,
            f.covering.region,
            f.verdict,
            _cells(f.covering),
            f.covering.max_depth,
            format_significant(f.covering.largest_radius),
            f"{100 * f.covering.proved_volume:.1f} %",
            f"{f.covering.time_s:.0f}",
            f.sampled,
        ]
        for f in findings.continuum
    ]
    parts = [
        "## 3b. Certificates on the continuum (sound covering)\n",
        CONTINUUM_TEXT.format(method=c.method, regions=", ".join(c.lyapunov.regions), cost=cost)
        + "\n",
        markdown_table(CONTINUUM_HEADER, rows),
    ]
    radius_rows = [
        [
            family,
            box,
            result.region,
            f"{result.radius:.3g}",
            _covering_verdict(result),
            _cells(result),
            f"{result.time_s:.0f}",
        ]
        for (box, family), results in c.lyapunov.radii.items()
        for result in results
    ]
    if radius_rows:
        summary = []
        for (box, family), results in c.lyapunov.radii.items():
            first = c.lyapunov.coverings.get((results[0].region, family))
            floor = 1.0 if box == continuum.UNIFORM_SLICE and first and first.proved else 0.0
            covered, refused = continuum.covered_radius(results, floor)
            sampled = r.robustness.radii.get(family) if box == continuum.UNIFORM_SLICE else None
            summary.append(
                f"{family} over {box}: covered certified radius >= {covered:.3g}"
                + (f" (r = {refused:.3g} not proved)" if refused is not None else "")
                + (f"; sampled certified radius {sampled.radius:.3f}" if sampled else "")
            )
        parts += [
            "\nThe covered certified radius: over the first tube, bisection on r from r = 1 "
            "for the uniform slice, and on log r in [0, 1] for the per-parameter box (every "
            "body's mass and inertia and every angle on its own: 8 inertia vertices, cells of 8 "
            "variables); the box scaled by r about the nominal model; a covering not proved "
            "within its budget is not a refutation. " + "; ".join(summary) + ".\n",
            markdown_table(CONTINUUM_RADIUS_HEADER, radius_rows),
        ]
    unresolved = [
        (region, result)
        for (region, _), result in c.lyapunov.coverings.items()
        if not result.proved and result.counterexample is None
    ]
    settings = r.config.continuum
    for region, result in unresolved:
        bounds = np.asarray(c.lyapunov.regions[region].bounds_deg)
        fine_cells = np.prod((bounds[:, 1] - bounds[:, 0]) / settings.tube_cell_deg) * (
            2 * setups.paper_box()[1] / settings.scale_slice
        )
        parts.append(
            f"\n{region}: not proved within its budget ({result.time_s:.0f} s): "
            f"{result.n_proved} cells proved, {result.n_open} open and {result.n_singular} "
            "whose bounds, at the depth reached, cannot yet exclude an unreachable or singular "
            "pose; no frozen counterexample at the points searched in the open cells. Cells "
            f"as fine as the tubes' ({settings.tube_cell_deg:g}° x {settings.scale_slice:g}) "
            f"would number about {fine_cells:.2g} there, beyond the 10-minute budget of this "
            "report on 2 cores.\n"
        )
    ellipsoid_rows = [
        [
            scenario,
            family,
            result.region,
            _covering_verdict(result),
            _cells(result),
            result.max_depth,
            f"{result.time_s:.0f}",
        ]
        for (scenario, family), result in c.ellipsoids.items()
    ]
    if ellipsoid_rows:
        parts += [
            "\nThe invariant ellipsoids of section 4 (their Y and α fixed) re-checked on every "
            "orientation of their tube at their scenario's model (the LMI's dependence on Δ; "
            "the input bound ν̄, which also depends on the C and G mismatch and the "
            "disturbance, is still its maximum over the sampled tube):\n",
            markdown_table(CONTINUUM_ELLIPSOID_HEADER, ellipsoid_rows),
        ]
    return parts


COVERING_LOG_COLUMNS = [
    "certificate",
    "region",
    "radius",
    "round",
    "cells",
    "proved",
    "failing",
    "singular",
    "depth",
    "elapsed_s",
]


def covering_log_csv(results: VerificationResults) -> str:
    """covering_log.csv: per covering and round the cells checked, proved, failing and
    singular, the refinement depth and the elapsed time."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(COVERING_LOG_COLUMNS)
    c = results.continuum
    if c is None:
        return buffer.getvalue()
    everything = [*c.lyapunov.coverings.values(), *c.ellipsoids.values()]
    everything += [x for results_ in c.lyapunov.radii.values() for x in results_]
    for result in everything:
        for row in result.log:
            writer.writerow(
                [result.name, result.region, result.radius]
                + [row[k] for k in COVERING_LOG_COLUMNS[3:]]
            )
    return buffer.getvalue()


def _continuum_json(results: VerificationResults) -> dict | None:
    c = results.continuum
    if c is None:
        return None

    def summary(result) -> dict:
        return {
            "region": result.region,
            "radius": result.radius,
            "proved": result.proved,
            "cells_proved": result.n_proved,
            "cells_open": result.n_open,
            "cells_singular": result.n_singular,
            "max_depth": result.max_depth,
            "largest_enclosure_radius": _number(result.largest_radius),
            "proved_share": result.proved_volume,
            "counterexample": result.counterexample,
            "time_s": result.time_s,
        }

    return {
        "method": c.method,
        "cells_enclosed": c.lyapunov.n_enclosed,
        "enclosure_s": c.lyapunov.enclosure_s,
        "lyapunov": [dict(family=f, **summary(x)) for (_, f), x in c.lyapunov.coverings.items()],
        "radii": {
            f"{family} over {box}": [summary(x) for x in xs]
            for (box, family), xs in c.lyapunov.radii.items()
        },
        "ellipsoids": [
            dict(scenario=s, family=f, **summary(x)) for (s, f), x in c.ellipsoids.items()
        ],
    }


SATURATION_TEXT = (
    "Beyond the paper: the motors saturate at the robot's peak torque τ̄ and the patient "
    "resists. With the exact model and the resistance compensated in the feed-forward, the "
    "command is τ_cmd = c + H K ξ (c the torque of exact tracking, K the law's feedback at "
    "zero error) and ξdot = A ξ + B(x) ψ with ψ the dead zone of the feedback torque about c. "
    "A generalized sector condition on ψ (Tarbouriech et al. 2011, Lemma 1.6, with the "
    "offset: the headroom ū_i = τ̄ - max|c_i|) gives LMIs in W = P⁻¹, Y = ΓW and a diagonal "
    "S at every sampled state; their solution makes E = {{ξᵀPξ <= 1}} a region of attraction "
    "(V decreases at least at 2λ = {rate:g}/s inside it). The SDP maximises the ball of "
    "position errors (edot = 0, etâ = 0) in E, with E inside the room the protocol leaves in "
    "the ±{box:g}° operating box (at most {cap:g}° per axis) and within ±{rate_room:g} °/s "
    "in edot, where the samples were taken. c is bounded over {n_headroom} states of that "
    "set, the resistance by the patient's interaction-torque limit (the supervisor stops "
    "above it) through the largest row norm of J_a⁻ᵀ. The LMIs were solved at {n_lmi} "
    "states and re-checked at {n_check} fresh ones (failing states added, the sector LMIs "
    "met by shrinking E). Assumed: the model exact, the resistance compensated (with model "
    "error the origin is no equilibrium: section 4's invariant ellipsoids bound that case), "
    "the sampled states standing for the set, the continuous law for the 1 kHz digital one. "
    "The runs are the toolkit's closed loop on the batch engine (explicit plant, the law's "
    "compiled digital tick, equal to the Drake diagram's to 1e-3°; the motors limited to "
    "τ̄ - r̄, the worst the resistance can leave), started at the boundary "
    "point and at multiples of it, followed by {settle:g} s at rest; converged: no failure "
    "and ‖e‖ <= {converged:g}° at the end."
)
SATURATION_HEADER = [
    "controller",
    "verdict",
    "τ̄ (N·m)",
    "r̄ (N·m)",
    "max abs(H xddot_d + C xdot + G) (N·m)",
    "headroom ū (N·m)",
    "ball β (°)",
    "extent e (°)",
    "extent edot (°/s)",
    "SDPs (states)",
    "re-check",
]
SPEED_HEADER = [
    "controller",
    "largest certified speed (°/s)",
    "patient's limit (°/s)",
    "speeds solved",
]
SATURATION_RUN_HEADER = [
    "controller",
    "start",
    "× boundary",
    "‖e(0)‖ (°)",
    "‖edot(0)‖ (°/s)",
    "saturated (ms)",
    "final ‖e‖ (°)",
    "converged",
]


def _saturation_row(finding: SaturationFinding) -> list:
    region, problem = finding.region, finding.region.problem
    records = region.records
    states = records[-1].name.rsplit("(", 1)[-1].rstrip(")") if records else MISSING
    extent = np.degrees(region.extent)
    return [
        finding.controller,
        finding.verdict,
        f"{problem.torque_limit_nm:g}",
        f"{problem.resistance:.2f}",
        _vector(problem.feedforward, 3),
        _vector(problem.headroom, 3),
        f"{region.ball_deg:.2f}" if region.certified else MISSING,
        _vector(extent[:3], 3),
        _vector(extent[3:6], 3),
        f"{len(records)} ({states})",
        f"{region.recheck:.2g}",
    ]


def _saturation_run_row(run) -> list:
    converged = "yes" if run.converged else f"**no** {run.failure}".strip()
    return [
        run.controller,
        run.direction,
        f"{run.scale:g}",
        f"{run.start_deg:.2f}",
        f"{run.start_rate_deg_s:.1f}",
        f"{1e3 * run.saturated_s:.0f}",
        f"{run.final_error_deg:.4f}",
        converged,
    ]


def _speed_parts(findings: Findings) -> list[str]:
    rows = []
    for f in findings.saturation:
        speed = f.speed
        if speed is None:
            continue
        tried = "; ".join(
            f"{v:g} °/s: β {ball:.2f}°, ū_min {head:.2f} N·m" for v, ball, head in speed.tried
        )
        largest = (
            "none"
            if not np.isfinite(speed.largest_deg_s)
            else (f"{speed.largest_deg_s:.0f}" + (" (search limit)" if speed.at_limit else ""))
        )
        rows.append([f.controller, largest, f"{f.patient_speed_deg_s:g}", tried])
    if not rows:
        return []
    required = findings.saturation[0].speed.required_deg if findings.saturation else np.nan
    return [
        f"\nThe largest protocol speed (the same ROM exercise, faster) whose certified ball "
        f"still holds {required:g}°, by doubling from the protocol's speed and bisecting to "
        f"{findings.saturation[0].speed.tolerance_deg_s:g} °/s: the feed-forward torque H "
        "xddot_d + C xdot grows with the speed and eats the headroom.\n",
        markdown_table(SPEED_HEADER, rows),
    ]


def saturation_section(r: VerificationResults, findings: Findings) -> list[str]:
    """Section 3c: the region of attraction under torque saturation."""
    if r.saturation is None:
        return ["## 3c. Region of attraction under torque saturation\n", "Not run.\n"]
    config = r.saturation.config
    text = SATURATION_TEXT.format(
        rate=2 * config.decay_rate,
        box=config.robot_limits().operating_box_deg,
        cap=saturation.ERROR_ROOM_CAP_DEG,
        rate_room=config.rate_margin_deg_s,
        n_headroom=config.n_headroom,
        n_lmi=config.n_lmi,
        n_check=config.n_check,
        settle=saturation.SETTLE_S,
        converged=saturation.CONVERGED_DEG,
    )
    runs = [
        _saturation_run_row(run)
        for f in findings.saturation
        for run in (*f.boundary_runs, *f.outside_runs)
    ]
    contradictions = [run for f in findings.saturation for run in f.contradictions]
    summary = (
        "Every run from the certified boundary converged. Runs from outside converging too "
        "show how conservative the region is (the sector condition is sufficient, not "
        "necessary)."
    )
    if contradictions:
        summary = "**Contradiction**: " + "; ".join(
            f"{run.controller} from {run.direction} did not converge ({run.failure or 'error'})"
            for run in contradictions
        )
    return [
        "## 3c. Region of attraction under torque saturation\n",
        text + "\n",
        markdown_table(SATURATION_HEADER, [_saturation_row(f) for f in findings.saturation]),
        "\n" + summary + "\n",
        markdown_table(SATURATION_RUN_HEADER, runs),
        *_speed_parts(findings),
    ]


def _saturation_run_json(run) -> dict:
    return {
        "start": run.direction,
        "scale": run.scale,
        "converged": run.converged,
        "final_error_deg": _number(run.final_error_deg),
    }


def _saturation_json(r: VerificationResults, findings: Findings) -> dict | None:
    if r.saturation is None:
        return None
    out = {}
    for f in findings.saturation:
        region = f.region
        out[f.controller] = {
            "verdict": f.verdict,
            "certified": region.certified,
            "ball_deg": _number(region.ball_deg),
            "extent": [_number(x) for x in region.extent],
            "headroom_nm": region.problem.headroom.tolist(),
            "recheck": _number(region.recheck),
            "runs": [_saturation_run_json(run) for run in (*f.boundary_runs, *f.outside_runs)],
            "largest_speed_deg_s": None if f.speed is None else _number(f.speed.largest_deg_s),
        }
    return out


def _bound_row(r: VerificationResults, findings: Findings, key: tuple) -> list:
    scenario, family = key
    comparison, tube = r.bounds.comparisons[key], r.bounds.tubes[key]
    check = findings.bound_checks[key]
    e = comparison.ellipsoid
    sims = ", ".join(
        f"{name} {format_degrees(value)}" for name, value in comparison.simulated.items()
    )
    on, _ = r.bounds.nu_sensitivity[scenario]
    tube_shown = f"±{tube.half_width_deg:.2g}°, ±{tube.rate_half_width_deg:.3g}°/s" + (
        "" if tube.contains_bound else " (not reached)"
    )
    if check.explicit_run is None:
        explicit = MISSING
    elif check.explicit_within is None:
        explicit = "unstable"
    else:
        explicit = f"{check.explicit_run.metrics.max_error_deg:.3f}" + (
            "" if check.explicit_within else " (**above**)"
        )
    return [
        scenario,
        family_title(family),
        f"{comparison.nu_bar:.2f} ({on:.2f})",
        tube_shown,
        format_degrees(e.bound),
        format_degrees(comparison.rate_bound),
        format_significant(e.alpha),
        f"{e.recheck:.1e}",
        sims,
        "yes" if check.covers_simulations else "**NO**",
        explicit,
        "yes" if tube.in_sampled_box else "no",
    ]


def bounds_section(r: VerificationResults, findings: Findings) -> list[str]:
    """Section 4, first part: the invariant-ellipsoid bounds against simulation."""
    return [
        "## 4. Ultimate error bound vs simulation\n",
        BOUNDS_TEXT + "\n",
        markdown_table(
            BOUND_HEADER, [_bound_row(r, findings, key) for key in r.bounds.comparisons]
        ),
    ]


def _paper_cell(scenario: str, controller: str) -> str:
    """Table IV's max / mean ‖e‖ for a controller of the report (— for the literal PC, which
    the paper does not run, and where the paper has no entry)."""
    kind = setups.paper_controller(controller).kind
    paper = TABLE_IV.get((scenario, kind))
    if paper is None or controller == "pc_literal":
        return MISSING
    return f"{paper[0]} / {paper[1]}"


def runs_section(r: VerificationResults) -> list[str]:
    """Section 4, second part: every controller on the error model, the explicit model and
    in the paper's Table IV."""
    rows = []
    for (scenario, name, noisy), run in r.error_model.runs.items():
        if noisy != has_noise(scenario):
            continue
        full = r.explicit.runs.get((scenario, name, noisy))
        step = MISSING if full is None else f"{torque_steps(full)[0]:.2f}"
        rows.append(
            [scenario, name, run_cell(run), explicit_cell(full), step, _paper_cell(scenario, name)]
        )
    return [
        "\n" + RUNS_TEXT + "\n",
        markdown_table(RUNS_HEADER, rows),
    ]


def _validation_row(v) -> list:
    eta = MISSING
    if v.estimate is not None:
        eta = (
            f"{v.eta_hat_difference:.3g} of {v.eta_hat_peak:.3g} (lag {v.estimate.lag}, "
            f"replay {v.estimate.replay_difference:.1e})"
        )
    full = f"{v.full_max_deg:.3f}" + ("" if v.full_stable else f" ({v.full_reason})")
    return [
        v.scenario,
        v.controller,
        str(v.scales),
        _noise_label(v.noise),
        f"{v.duration_s:g}",
        full,
        f"{v.error_model_max_deg:.3f}",
        f"{v.max_difference_deg:.4f}",
        f"{v.max_error_difference_deg:.4f}",
        eta,
    ]


def validation_section(r: VerificationResults) -> list[str]:
    """Section 4, last part: the error model against the full explicit model."""
    return [
        "\n" + VALIDATION_TEXT + "\n",
        markdown_table(VALIDATION_HEADER, [_validation_row(v) for v in r.explicit.validations]),
        "\n![bounds vs simulation](fig_bounds.png)\n\n![runs](fig_runs.png)\n",
    ]


def _loop_cells(summary: margins.LoopSummary | None, sampled: bool) -> list:
    """stability, PM at ω_c, [PM check], GM low / high, disk margin, multiloop disk margin,
    max σ(S) of one loop."""
    width = 7 if sampled else 6
    if summary is None:
        return [MISSING] * width
    stability = f"{summary.spectral_radius:.5f}" if sampled else f"{summary.stability:.4g}"
    if not summary.stable:  # not asymptotically stable: margins meaningless
        state = "unstable" if summary.stability > 1e-9 else "marginal"
        return [
            f"{stability} ({state})",
            *[MISSING] * (width - 2),
            f"{summary.sensitivity_peak:.3f}",
        ]
    loops = summary.loops
    worst = min(loops, key=lambda x: x.phase_margin)
    cells = [stability, f"{worst.phase_margin:.2f} at {worst.gain_crossover:.0f}"]
    if sampled:
        cells.append(f"{min(x.check_phase_margin for x in loops):.2f}")
    cells += [
        f"{format_significant(max(x.gain_margin_low for x in loops))} / "
        f"{format_significant(min(x.gain_margin_high for x in loops))}",
        format_significant(summary.min_disk_margin()),
        MISSING if summary.multiloop is None else format_significant(summary.multiloop.disk_margin),
        f"{summary.sensitivity_peak:.3f}",
    ]
    return cells


def _margin_row(row: margins.MarginRow) -> list:
    return [
        row.controller,
        row.model_name,
        f"{row.t:g}",
        *_loop_cells(row.continuous, sampled=False),
        *_loop_cells(row.sampled, sampled=True),
    ]


def _phase_loss_parts(findings: Findings) -> list[str]:
    if not findings.phase_losses:
        return []
    rows = [
        [
            loss.controller,
            loss.model,
            f"{loss.continuous_deg:.2f}",
            f"{loss.sampled_deg:.2f}",
            f"{loss.loss_deg:.2f}",
            f"{loss.crossover:.0f}",
            f"{loss.predicted_deg:.2f}",
        ]
        for loss in findings.phase_losses
    ]
    return [
        "Phase margin lost to the 1 kHz zero-order hold (smallest loop-at-a-time "
        "PM over the points):\n",
        markdown_table(PHASE_LOSS_HEADER, rows),
        "",
    ]


def _multiloop_cell(margin: DiskMargins | None) -> str:
    """α (disk GM, PM at ω, t) of the multiloop margin of ``margin``."""
    if margin is None:
        return MISSING
    if not margin.stable:
        return "not stable"
    x = margin.multiloop
    if x is None:
        return MISSING
    frequency = f"{x.frequency:.0f}" if x.frequency >= 10.0 else f"{x.frequency:.2g}"
    return (
        f"{x.disk_margin:.3g} (±{format_significant(x.gain_margin_db)} dB, "
        f"±{x.phase_margin_deg:.1f}° at {frequency} rad/s, t = {margin.t:g} s)"
    )


def _overstated_cell(margin: DiskMargins | None) -> str:
    if margin is None or margin.overstated is None:
        return MISSING
    ratio = margin.loop_at_a_time / margin.multiloop.disk_margin
    return f"{'yes' if margin.overstated else 'no'} (×{ratio:.3f})"


def _siso_cell(margin: DiskMargins | None) -> str:
    if margin is None:
        return MISSING
    return format_significant(margin.loop_at_a_time) if margin.stable else "not stable"


def multiloop_parts(found: MultiloopFinding) -> list[str]:
    """Section 5, multiloop part: the multiloop against the loop-at-a-time disk margins of
    every loop, nominal and at the worst corner of the box (``Findings.multiloop``)."""
    text = MULTILOOP_TEXT.format(
        box=box_text(), worst_by=found.worst_by, overstatement=100 * OVERSTATEMENT
    )
    if not found.computed:
        text += f" {found.note[0].upper()}{found.note[1:]}."
    rows = [
        [
            m.controller,
            m.loop,
            _siso_cell(m.nominal),
            _multiloop_cell(m.nominal),
            MISSING if m.worst_corner is None else m.worst_corner.model,
            _siso_cell(m.worst_corner),
            _multiloop_cell(m.worst_corner),
            f"{_overstated_cell(m.nominal)} / {_overstated_cell(m.worst_corner)}",
        ]
        for m in found.margins
    ]
    return [text + "\n", markdown_table(MULTILOOP_HEADER, rows), ""]


def margins_section(r: VerificationResults, findings: Findings) -> list[str]:
    """Section 5: continuous and sampled margins of the linearized loops, loop at a time and
    multiloop (the rows of the extra box corners last)."""
    rows = [_margin_row(row) for row in [*r.margins.rows, *r.margins.corner_rows]]
    return [
        "## 5. Margins of the linearized loops: continuous and sampled\n",
        MARGINS_TEXT + "\n",
        *_phase_loss_parts(findings),
        *multiloop_parts(findings.multiloop),
        markdown_table(MARGIN_HEADER, rows),
        "\n![closed-loop eigenvalues](fig_eigenvalues.png)\n",
    ]


def sdp_section(r: VerificationResults, findings: Findings) -> list[str]:
    """Section 6: the SDPs by kind and the time of each stage."""
    rows = [
        [
            g.name,
            g.count,
            f"{g.solve_time_s:.2f}",
            f"{g.wall_time_s:.2f}",
            g.passed,
            f"{g.worst_passing:.2e}",
            ", ".join(g.statuses),
        ]
        for g in findings.sdp_groups
    ]
    return [
        "## 6. SDP log and timing\n",
        markdown_table(SDP_HEADER, rows),
        "\n" + SDP_TEXT + "\n",
        markdown_table(["stage", "wall time (s)"], [[k, f"{v:.1f}"] for k, v in r.timings.items()]),
    ]


def render_markdown(results: VerificationResults) -> str:
    """The report text (Markdown).

    Parameters
    ----------
    results : VerificationResults
        What ``verification.run_verification`` returned.
    """
    findings = judge(results)
    parts = [
        "# Stability verification\n",
        INTRO,
        *verdict_section(findings),
        *equation_50_section(results),
        *vc_section(results),
        *robustness_section(results),
        *continuum_section(results, findings),
        *saturation_section(results, findings),
        *bounds_section(results, findings),
        *runs_section(results),
        *validation_section(results),
        *margins_section(results, findings),
        *sdp_section(results, findings),
    ]
    return "\n".join(parts) + "\n"


# -- sdp_log.csv and results.json -----------------------------------------------------------------
SDP_LOG_COLUMNS = [
    "group",
    "name",
    "solver",
    "status",
    "solve_time_s",
    "wall_time_s",
    "objective",
    "recheck",
    "n_constraints",
]


def sdp_log_csv(results: VerificationResults) -> str:
    """sdp_log.csv: one row per SDP solved (``SDP_LOG_COLUMNS``)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(SDP_LOG_COLUMNS)
    for group, rec in results.sdp_records():
        writer.writerow(
            [
                group,
                rec.name,
                rec.solver,
                rec.status,
                f"{rec.solve_time_s:.6f}",
                f"{rec.wall_time_s:.6f}",
                f"{rec.objective:.9g}",
                f"{rec.recheck:.6e}",
                rec.n_constraints,
            ]
        )
    return buffer.getvalue()


def _number(value):
    value = float(value)
    return value if np.isfinite(value) else str(value)


def _run_label(key: tuple) -> str:
    scenario, name, noisy = key
    return f"{scenario}/{name}/{'noise' if noisy else 'clean'}"


def _multiloop_json(summary: margins.LoopSummary | None):
    if summary is None or summary.multiloop is None:
        return None
    return _number(summary.multiloop.disk_margin)


def _margin_json(row: margins.MarginRow) -> dict:
    continuous = None if row.continuous is None else _number(row.continuous.min_phase_margin())
    return {
        "controller": row.controller,
        "model": row.model_name,
        "t_s": row.t,
        "continuous_phase_margin_deg": continuous,
        "sampled_phase_margin_deg": _number(row.sampled.min_phase_margin()),
        "sampled_spectral_radius": _number(row.sampled.spectral_radius),
        "continuous_multiloop_disk_margin": _multiloop_json(row.continuous),
        "sampled_multiloop_disk_margin": _multiloop_json(row.sampled),
    }


def _disk_margins_json(margin: DiskMargins | None) -> dict | None:
    if margin is None:
        return None
    multiloop = margin.multiloop
    return {
        "model": margin.model,
        "stable": margin.stable,
        "loop_at_a_time_disk_margin": _number(margin.loop_at_a_time),
        "multiloop_disk_margin": None if multiloop is None else _number(multiloop.disk_margin),
        "multiloop_gain_margin_db": None
        if multiloop is None
        else _number(multiloop.gain_margin_db),
        "multiloop_phase_margin_deg": None if multiloop is None else multiloop.phase_margin_deg,
        "loop_at_a_time_overstates": margin.overstated,
    }


def _multiloop_summary_json(findings: Findings) -> dict:
    found = findings.multiloop
    return {
        "computed": found.computed,
        "note": found.note,
        "worst_corner_by": found.worst_by,
        "loops": [
            {
                "controller": m.controller,
                "loop": m.loop,
                "nominal": _disk_margins_json(m.nominal),
                "worst_corner": _disk_margins_json(m.worst_corner),
            }
            for m in found.margins
        ],
    }


def _validation_json(v) -> dict:
    return {
        "scenario": v.scenario,
        "controller": v.controller,
        "explicit_max_deg": _number(v.full_max_deg),
        "error_model_max_deg": _number(v.error_model_max_deg),
        "max_error_difference_deg": _number(v.max_error_difference_deg),
        "eta_hat_difference": _number(v.eta_hat_difference),
        "eta_hat_peak": _number(v.eta_hat_peak),
    }


def results_json(results: VerificationResults) -> str:
    """results.json: the report's headline numbers and verdicts."""
    r = results
    findings = judge(r)
    comparisons = r.bounds.comparisons.items()
    data = {
        "P": r.equations.lyapunov_solution.P.tolist(),
        "lyapunov_residual": r.equations.lyapunov_solution.residual,
        "printed_equation_has_pd_solution": r.equations.printed.has_pd_solution,
        "vdot_form_eigenvalues": r.equations.true_form.eigenvalues.tolist(),
        "certified_radius": {f: _number(x.radius) for f, x in r.robustness.radii.items()},
        "cqlf_at_paper_box": {f: bool(c.certified) for f, c in r.robustness.cqlf.items()},
        "destabilizing": {f: x.destabilizing for f, x in r.robustness.radii.items()},
        "ellipsoid_bound_deg": {
            f"{s}/{f}": _number(np.degrees(b.ellipsoid.bound)) for (s, f), b in comparisons
        },
        "simulated_max_deg": {
            f"{s}/{f}": {k: _number(np.degrees(v)) for k, v in b.simulated.items()}
            for (s, f), b in comparisons
        },
        "error_model_runs": {_run_label(k): run_cell(x) for k, x in r.error_model.runs.items()},
        "explicit_model_runs": {
            _run_label(k): explicit_cell(x) for k, x in r.explicit.runs.items()
        },
        "error_model_validation": [_validation_json(v) for v in r.explicit.validations],
        "vc_increasing_share_real_runs": {
            _run_label(k): None if rep is None else _number(rep.fraction_increasing)
            for k, rep in r.explicit.decrease.items()
        },
        "margins": [_margin_json(row) for row in r.margins.rows],
        "corner_margins": [_margin_json(row) for row in r.margins.corner_rows],
        "multiloop_disk_margins": _multiloop_summary_json(findings),
        "verdicts": [
            {"claim": c, "verdict": v, "evidence": e} for c, v, e in verdict_rows(findings)
        ],
        "continuum": _continuum_json(r),
        "saturation": _saturation_json(r, findings),
        "timings_s": r.timings,
    }
    return json.dumps(data, indent=2)
