"""What ``rspm verify`` concludes, as data: each claim of the paper the analyses speak to,
with the numbers its verdict is computed from and the results it rests on.

Every finding of the verdict table is a :class:`rspm_drake.verdicts.Finding` (``claim``,
``verdict``), built by keyword, with the numbers and the evidence objects in fields of its
own, computed from :class:`~rspm_drake.analysis.verification_results.VerificationResults`
by :func:`judge`; :mod:`rspm_drake.analysis.report` puts them into words. The verdicts are
those of :mod:`rspm_drake.verdicts`, from "proved on the continuum" to "not verified here";
a claimed reduction of the error is judged by its own rule (``paper.ReductionClaim.holds``),
the one ``rspm reproduce`` judges it by.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rspm_drake.analysis import lyapunov, margins, setups
from rspm_drake.analysis.covering import CoveringResult
from rspm_drake.analysis.families import DELAY, bounded_run, family_title, paper_families
from rspm_drake.analysis.saturation import BoundaryRun, Region, SpeedSearch
from rspm_drake.analysis.verification_results import (
    MarginResults,
    VerificationResults,
    box_text,
    has_noise,
)
from rspm_drake.control.common import format_gain
from rspm_drake.paper import REDUCTION_CLAIMS, ReductionClaim
from rspm_drake.verdicts import (
    NOT_PROVED,
    NOT_SUPPORTED_SAMPLED,
    NOT_SUPPORTED_SAMPLED_AND_SIMULATION,
    NOT_SUPPORTED_SIMULATION,
    NOT_VERIFIED,
    PROVED,
    PROVED_ASSUMPTIONS,
    PROVED_CONTINUUM,
    PROVED_IN_TUBE,
    PROVED_SAMPLED,
    REFUTED,
    SIMULATION_ONLY,
    Finding,
)

# A torque that steps by more than this from one tick to the next is alternating, N·m ...
TORQUE_STEP_NM = 1.0
# ... and a run with such steps on more than this share of its ticks is a sampled-data limit
# cycle (chatter), not a transient.
CHATTER_SHARE = 0.1
# The loop-at-a-time disk margins overstate robustness when the multiloop one is more than
# this share below their smallest: far above the numerical error of the comparison (both on
# the same frequency grid; on decoupled loops they agree to 1e-9).
OVERSTATEMENT = 0.01
# The margin model the multiloop margins are "nominal" with (the scenario file of the exact
# controller model).
NOMINAL_MODEL = "ideal"


# -- the verdict table ----------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class PrintedEquationFinding(Finding):
    """Eq. (50) as printed, BᵀP + PBᵀ = -Υ, has a positive-definite solution."""

    has_pd_solution: bool
    eigenvalues: np.ndarray  # of the (unique) solution's symmetric part
    argument: str  # the proof lyapunov.analyze_printed_equation used


@dataclass(frozen=True, kw_only=True)
class CorrectedEquationFinding(Finding):
    """The corrected Eq. (50), (-B)ᵀP + P(-B) = -Υ, gives P ≻ 0."""

    P: np.ndarray
    eigenvalues: np.ndarray
    residual: float  # max |(-B)ᵀP + P(-B) + Υ|

    @property
    def is_identity(self) -> bool:
        """P = Υ/(2B) = I, as for Table III's B and Υ (Υ = 2B)."""
        return bool(np.allclose(self.P, np.eye(len(self.P)), rtol=0.0, atol=1e-12))


@dataclass(frozen=True, kw_only=True)
class QuadraticFormFinding(Finding):
    """A quadratic form of V̇_C is negative definite (the text after Eq. (55))."""

    form: lyapunov.QuadraticFormVerdict


@dataclass(frozen=True, kw_only=True)
class LiteralLawFinding(Finding):
    """Eq. (55) follows from Eqs. (52)-(54) with the law as printed."""

    # largest value of the literal law's leftover 2 Σ etâ_j h_j (1 - s_j(h)) in V̇_C along the
    # error-model run (> 0: V̇_C exceeds Eq. (55)'s form; nan: no run to read it from)
    leftover_peak: float
    error_model_run: object | None  # error_simulation.ErrorModelRun, upper-bound model
    error_model_decrease: lyapunov.DecreaseReport | None
    explicit_run: object | None  # RunResult of the full explicit model
    explicit_decrease: lyapunov.DecreaseReport | None


@dataclass(frozen=True, kw_only=True)
class DecreaseFinding(Finding):
    """Assumption 1: V̇_C < 0 with the paper's gains."""

    form: lyapunov.QuadraticFormVerdict  # M of V̇_C = ζᵀMζ + Pi, proof variant
    decoupling_kp: float  # the Kp (times I) for which M ≺ 0
    decoupled_max_eigenvalue: float  # M's largest eigenvalue with that Kp
    explicit_decrease: lyapunov.DecreaseReport | None  # upper-bound model, no noise


@dataclass(frozen=True, kw_only=True)
class RobustStabilityFinding(Finding):
    """A law's closed loop is stable for every model of the paper's box."""

    family: str
    certified: bool  # a CQLF was found at r = 1 and passed its numpy re-check
    n_samples: int  # error-system matrices the CQLF covers
    t_opt: float  # the SDP's optimal t (< 0: strict decrease)
    recheck: float  # worst normalised LMI eigenvalue over every sample (< 0 certifies)
    radius: float  # the certified radius (1 = the paper's box)
    margin_ratio: float


@dataclass(frozen=True, kw_only=True)
class TdeFinding(Finding):
    """SMC + TDE is robust to the model uncertainty of the box."""

    certified_at_box: bool  # the delay-estimate recursion has a CQLF at r = 1
    radius: float  # certified radius of that recursion
    destabilizing: dict | None  # the frozen perturbation with spectral radius > 1
    radius_along: dict  # scenario key -> max over the trajectory of ρ(I - Δ(x_d(t)))
    sampled_radii: dict  # margin model -> largest |z| of the sampled loop over the points
    explicit_run: object | None  # RunResult, upper-bound scenario
    torque_step_nm: float  # largest per-tick torque step of that run
    torque_step_share: float  # share of its ticks with a step above TORQUE_STEP_NM

    @property
    def unstable_models(self) -> list[str]:
        """Margin models whose sampled loop has a pole on or outside the unit circle."""
        return [model for model, rho in self.sampled_radii.items() if rho >= 1.0]


@dataclass(frozen=True, kw_only=True)
class DisturbanceBoundFinding(Finding):
    """The PC's tracking error stays bounded under the disturbance."""

    bound: float  # invariant-ellipsoid bound on ‖e‖, rad
    nu_bar: float  # the input bound it holds for, rad/s²
    tube_consistent: bool  # the bound lies in the tube ν̄ was taken over, and in the box
    explicit_run: object | None  # RunResult of the disturbance scenario


@dataclass(frozen=True)
class ErrorComparison:
    """Max ‖e‖ of two controllers in one scenario and the relative reduction."""

    better_deg: float
    worse_deg: float

    @property
    def reduction(self) -> float:
        """1 - better / worse: how much lower ``better``'s max error is, as a fraction (the
        measure of ``paper.ReductionClaim.holds``)."""
        return 1.0 - self.better_deg / self.worse_deg

    @property
    def change_percent(self) -> float:
        """The reduction in percent, 100 (1 - better / worse)."""
        return 100.0 * self.reduction


@dataclass(frozen=True, kw_only=True)
class ReductionFinding(Finding):
    """A reduction of the max error norm claimed by the paper (``paper.REDUCTION_CLAIMS``)."""

    source: ReductionClaim
    threshold_percent: float  # the smallest simulated reduction that supports the claim
    explicit: ErrorComparison | None  # runs of the full explicit model (judged first)
    error_model: ErrorComparison | None

    @property
    def change_percent(self) -> float:
        """The reduction the verdict is judged on: the explicit runs', else the error
        model's."""
        return (self.explicit or self.error_model).change_percent


@dataclass(frozen=True, kw_only=True)
class RlpmFinding(Finding):
    """Observer + controller stability of the RLPM: no certificate here."""


def _pd_gains_text(kp: np.ndarray, kd: np.ndarray) -> str:
    """The PD gains as "Kp = Kd = c I" when they are equal (as in Table III), else each."""
    if np.array_equal(kp, kd):
        return f"Kp = Kd = {format_gain(kp)}"
    return f"Kp = {format_gain(kp)}, Kd = {format_gain(kd)}"


def printed_equation(r: VerificationResults) -> PrintedEquationFinding:
    """Eq. (50) as printed: refuted when no positive-definite solution exists."""
    printed = r.equations.printed
    return PrintedEquationFinding(
        claim="Eq. (50) as printed (Bᵀ P + P Bᵀ = -Υ, B positive definite) has a symmetric "
        "positive-definite solution P",
        verdict=PROVED if printed.has_pd_solution else REFUTED,
        has_pd_solution=printed.has_pd_solution,
        eigenvalues=printed.eigenvalues,
        argument=printed.argument,
    )


def corrected_equation(r: VerificationResults) -> CorrectedEquationFinding:
    """The corrected Eq. (50): proved when its solution P is positive definite."""
    solution = r.equations.lyapunov_solution
    return CorrectedEquationFinding(
        claim="the backstepping Lyapunov equation gives P ≻ 0 (corrected: (-B)ᵀP + P(-B) = -Υ)",
        verdict=PROVED if solution.positive_definite else REFUTED,
        P=solution.P,
        eigenvalues=solution.eigenvalues,
        residual=solution.residual,
    )


def cross_term(r: VerificationResults) -> QuadraticFormFinding:
    """-2 z̄ᵀP(Kd z2 + (Kp + B²) z1) negative definite: refuted by a positive eigenvalue."""
    form = r.equations.cross_term_form
    return QuadraticFormFinding(
        claim="-2 z̄ᵀP (Kd z2 + (Kp + B²) z1) is negative definite for positive-definite Kp, Kd "
        "(text after Eq. (55))",
        verdict=PROVED if form.negative_definite else REFUTED,
        form=form,
    )


def literal_law(r: VerificationResults) -> LiteralLawFinding:
    """Eq. (55) with the literal law: refuted where its leftover term in V̇_C is positive."""
    key = ("upper_bound", "pc_literal", has_noise("upper_bound"))
    decrease = r.error_model.decrease.get(key)
    explicit_decrease = r.explicit.decrease.get(key)
    logged = decrease if decrease is not None else explicit_decrease
    peak = np.nan if logged is None else float(logged.terms["literal_leftover"].max())
    return LiteralLawFinding(
        claim="Eq. (55) follows from Eqs. (52)-(54) with the law as printed, "
        "delta_a = -h - etâ ⊙ s(h)",
        verdict=REFUTED if peak > 0.0 else NOT_VERIFIED,
        leftover_peak=peak,
        error_model_run=r.error_model.runs.get(key),
        error_model_decrease=decrease,
        explicit_run=r.explicit.runs.get(key),
        explicit_decrease=explicit_decrease,
    )


def assumption_1(r: VerificationResults) -> DecreaseFinding:
    """Assumption 1's V̇_C < 0: refuted by a positive eigenvalue of M."""
    form, gains = r.equations.true_form, r.equations.pc_gains
    return DecreaseFinding(
        claim="Assumption 1 (etȧ = 0): V̇_C < 0 with the paper's gains "
        f"({_pd_gains_text(gains.kp, gains.kd)}, B = {format_gain(gains.backstepping)}, "
        f"Υ = {format_gain(gains.upsilon)})",
        verdict=PROVED if form.negative_definite else REFUTED,
        form=form,
        decoupling_kp=r.equations.decoupling_kp,
        decoupled_max_eigenvalue=float(r.equations.decoupled_form.eigenvalues.max()),
        explicit_decrease=r.explicit.decrease.get(("upper_bound", "pc", False)),
    )


def robust_stability(r: VerificationResults) -> list[RobustStabilityFinding]:
    """Each law's stability over the box: proved (sampled set) with a re-checked CQLF at
    r = 1 and a certified radius >= 1."""
    found = []
    for family, registered in paper_families().items():
        if not registered.primary or registered.structure == DELAY:
            continue
        if family not in r.robustness.radii:
            continue
        title = registered.setup.title
        radius, common = r.robustness.radii[family], r.robustness.cqlf[family]
        certified = bool(common.certified and common.worst_recheck < 0.0)
        found.append(
            RobustStabilityFinding(
                claim=f"{title}: the closed loop is stable for every model in the paper's "
                f"{box_text(short=True)} box (the mismatch a time-varying Δ(x))",
                verdict=PROVED_SAMPLED if certified and radius.radius >= 1.0 else NOT_PROVED,
                family=family,
                certified=certified,
                n_samples=common.n_matrices,
                t_opt=common.t_opt,
                recheck=common.worst_recheck,
                radius=radius.radius,
                margin_ratio=radius.margin_ratio,
            )
        )
    return found


@dataclass(frozen=True, kw_only=True)
class ContinuumFinding(Finding):
    """A certificate on the continuum of a region × the box, beside the sampled one of the
    same family."""

    family: str
    covering: CoveringResult  # cells proved, open, singular, depth, radius, time, ...
    sampled: str  # the sampled certificate of the same family, in words


def continuum(r: VerificationResults) -> list[ContinuumFinding]:
    """Per family and region at r = 1: proved on the continuum when every cell is proved (no
    cell left open or singular, no counterexample); refuted when a frozen counterexample was
    found; otherwise not proved (the budget was hit)."""
    if r.continuum is None:
        return []
    found = []
    for (region, family), result in r.continuum.lyapunov.coverings.items():
        if result.proved:
            verdict = PROVED_CONTINUUM
        elif result.counterexample is not None:
            verdict = REFUTED
        else:
            verdict = NOT_PROVED
        common = r.robustness.cqlf.get(family)
        sampled = "not run"
        if common is not None:
            sampled = (
                f"{'certified' if common.certified else 'none found'} over {common.n_matrices} "
                f"samples (t* = {common.t_opt:.3g})"
            )
        title = family_title(family)
        found.append(
            ContinuumFinding(
                claim=f"{title}: a common quadratic Lyapunov function for every orientation of "
                f"the {region} and every model of the {box_text(short=True)} box",
                verdict=verdict,
                family=family,
                covering=result,
                sampled=sampled,
            )
        )
    return found


@dataclass(frozen=True, kw_only=True)
class SaturationFinding(Finding):
    """One controller under the robot's torque limit: its certified region of attraction, the
    closed-loop runs from the region's boundary and just outside, and the largest protocol
    speed whose certified region still holds the supervisor's tracking limit.

    ``contradictions``: runs started on the boundary (inside the certificate) that did not
    converge; ``speed`` None without the speed search.
    """

    controller: str
    region: Region
    boundary_runs: tuple[BoundaryRun, ...]
    outside_runs: tuple[BoundaryRun, ...]
    contradictions: tuple[BoundaryRun, ...]
    speed: SpeedSearch | None
    patient_speed_deg_s: float

    @property
    def outside_converged(self) -> int:
        return sum(run.converged for run in self.outside_runs)


def saturation(r: VerificationResults) -> list[SaturationFinding]:
    """Per controller: proved on the sampled states when the region is certified (re-checked),
    holds the required ball and every run from its boundary converged; not supported by
    simulation when one of those runs did not (a contradiction of the certificate); not
    proved without such a region."""
    if r.saturation is None:
        return []
    config = r.saturation.config
    found = []
    for controller, region in r.saturation.regions.items():
        runs = r.saturation.runs.get(controller, [])
        boundary = tuple(run for run in runs if run.scale == 1.0)
        outside = tuple(run for run in runs if run.scale > 1.0)
        contradictions = tuple(run for run in boundary if not run.converged)
        if not region.certified or region.ball_deg < config.required_error():
            verdict = NOT_PROVED
        elif contradictions:
            verdict = NOT_SUPPORTED_SIMULATION
        else:
            verdict = PROVED_SAMPLED
        problem = region.problem
        title = setups.paper_controller(controller).title
        found.append(
            SaturationFinding(
                claim=f"{title} with the motors saturating at {problem.torque_limit_nm:g} N·m "
                f"and the patient resisting up to {config.resistance():g} N·m (beyond the "
                "paper): the tracking error converges from every start in the certified "
                f"region, which holds every position error up to {config.required_error():g}° "
                f"(the supervisor's tracking limit) on the {problem.speed_deg_s:g} °/s ROM "
                "exercise",
                verdict=verdict,
                controller=controller,
                region=region,
                boundary_runs=boundary,
                outside_runs=outside,
                contradictions=contradictions,
                speed=r.saturation.speeds.get(controller),
                patient_speed_deg_s=config.patient().max_speed_deg_s,
            )
        )
    return found


def sampled_radius(r: VerificationResults, controller: str, model: str) -> float:
    """max ``|z|`` of the sampled loops of ``controller`` with ``model`` over the margin points
    (nan if none was linearized).

    Parameters
    ----------
    r : VerificationResults
        The results judged.
    controller : str
        The controller's name in the scenario files (e.g. "smc_tde").
    model : str
        The margin model: a scenario file of ``config.margin_models`` (e.g. "upper_bound");
        the rows of the extra box corners are not searched.
    """
    values = [
        row.sampled.spectral_radius
        for row in r.margins.rows
        if row.controller == controller and row.model_name == model
    ]
    return max(values) if values else np.nan


def torque_steps(result) -> tuple[float, float]:
    """(largest ``|tau_i(k+1) - tau_i(k)|`` (N·m), share of ticks with a step above
    ``TORQUE_STEP_NM``) of a run: a torque that alternates from tick to tick is a
    sampled-data limit cycle. (nan, nan) for a missing or one-sample run."""
    if result is None or len(result.tau) < 2:
        return np.nan, np.nan
    steps = np.abs(np.diff(result.tau, axis=0)).max(axis=1)
    return float(steps.max()), float(np.mean(steps > TORQUE_STEP_NM))


def smc_tde(r: VerificationResults) -> TdeFinding | None:
    """SMC + TDE over the box: not supported once a sampled loop is unstable (and the
    explicit run chatters), else proved with a certified radius >= 1."""
    if "smc_tde" not in r.robustness.radii:
        return None
    radius = r.robustness.radii["smc_tde"]
    sampled = {model: sampled_radius(r, "smc_tde", model) for model in r.config.margin_models}
    sampled = {model: rho for model, rho in sampled.items() if np.isfinite(rho)}
    explicit = r.explicit.runs.get(("upper_bound", "smc_tde", has_noise("upper_bound")))
    step, share = torque_steps(explicit)
    chatter = explicit is not None and share > CHATTER_SHARE
    unstable = any(rho >= 1.0 for rho in sampled.values())
    if unstable:
        verdict = NOT_SUPPORTED_SAMPLED_AND_SIMULATION if chatter else NOT_SUPPORTED_SAMPLED
    elif radius.radius < 1.0:
        verdict = SIMULATION_ONLY
    else:
        verdict = PROVED_SAMPLED
    return TdeFinding(
        claim="SMC + TDE is robust to the model uncertainty of the box",
        verdict=verdict,
        certified_at_box=bool(r.robustness.cqlf["smc_tde"].certified),
        radius=radius.radius,
        destabilizing=radius.destabilizing,
        radius_along=dict(r.error_model.tde_radius_along),
        sampled_radii=sampled,
        explicit_run=explicit,
        torque_step_nm=step,
        torque_step_share=share,
    )


def disturbance_bound(r: VerificationResults) -> DisturbanceBoundFinding | None:
    """The PC's bounded error under disturbance: proved under the stated assumptions when
    the bound lies inside its own tube and the sampled box."""
    comparison = r.bounds.comparisons.get(("disturbance", "pc"))
    if comparison is None:
        return None
    return DisturbanceBoundFinding(
        claim="PC: bounded tracking error under bounded disturbance and fast-varying "
        "uncertainty (Assumption 2, 'gains large enough')",
        verdict=PROVED_ASSUMPTIONS if comparison.tube_consistent else PROVED_IN_TUBE,
        bound=comparison.ellipsoid.bound,
        nu_bar=comparison.nu_bar,
        tube_consistent=comparison.tube_consistent,
        explicit_run=r.explicit.runs.get(("disturbance", "pc", has_noise("disturbance"))),
    )


def reduction(r: VerificationResults, claim: ReductionClaim) -> ReductionFinding | None:
    """A claimed reduction of the max error: supported by simulation when the runs' reduction
    meets the claim's rule (``paper.ReductionClaim.holds``, the rule of every report)."""
    key = claim.row
    noisy = has_noise(key)
    model = [r.error_model.runs.get((key, name, noisy)) for name in (claim.better, claim.worse)]
    full = [r.explicit.runs.get((key, name, noisy)) for name in (claim.better, claim.worse)]
    error_model = None
    if all(run is not None for run in model):
        error_model = ErrorComparison(model[0].max_error_deg, model[1].max_error_deg)
    explicit = None
    if all(run is not None and run.stable for run in full):
        explicit = ErrorComparison(*(run.metrics.max_error_deg for run in full))
    if explicit is None and error_model is None:
        return None
    judged = explicit or error_model
    verdict = SIMULATION_ONLY if claim.holds(judged.reduction) else NOT_SUPPORTED_SIMULATION
    return ReductionFinding(
        claim=claim.text,
        verdict=verdict,
        source=claim,
        threshold_percent=100.0 * claim.threshold,
        explicit=explicit,
        error_model=error_model,
    )


def rlpm() -> RlpmFinding:
    """The RLPM's observer + controller stability: shown by simulation only (the Table V
    runs of ``rspm reproduce`` and the ankle tests), no certificate."""
    return RlpmFinding(
        claim="observer + controller stability, Eqs. (66)-(68) (RLPM)", verdict=SIMULATION_ONLY
    )


# -- section checks -------------------------------------------------------------------------------
@dataclass(frozen=True)
class BoundCheck:
    """An invariant-ellipsoid bound against the simulations and the explicit-plant run."""

    covers_simulations: bool  # bound >= every simulated max ‖e‖ (to 1e-9 relative)
    explicit_run: object | None  # RunResult of the controller the family stands for
    explicit_within: bool | None  # its max ‖e‖ <= the bound (None: no stable run)


@dataclass(frozen=True)
class PhaseLoss:
    """Phase margin lost to the zero-order hold, one controller with one model."""

    controller: str
    model: str
    continuous_deg: float  # smallest loop-at-a-time PM over the margin points
    sampled_deg: float
    crossover: float  # rad/s, of the continuous loop with the smallest PM
    predicted_deg: float  # ω_c T / 2: the hold's first-order phase loss at that crossover

    @property
    def loss_deg(self) -> float:
        return self.continuous_deg - self.sampled_deg


@dataclass(frozen=True)
class DiskMargins:
    """Balanced disk margins of one controller's loop with one model, over the margin points
    (the smallest of each)."""

    model: str
    stable: bool  # asymptotically stable at every margin point
    loop_at_a_time: float  # smallest SISO disk margin over channels and points (nan: unstable)
    multiloop: margins.DiskMargin | None  # None: not computed, or the loop is not stable
    t: float  # s, the margin point of ``multiloop`` (nan without it)

    @property
    def severity(self) -> float:
        """What ranks the corners (smallest: worst): 0 for a loop that is not stable, else
        the multiloop α, or the loop-at-a-time one where no multiloop one was computed."""
        if not self.stable:
            return 0.0
        return self.loop_at_a_time if self.multiloop is None else self.multiloop.disk_margin

    @property
    def overstated(self) -> bool | None:
        """The smallest loop-at-a-time margin exceeds the multiloop one by more than
        ``OVERSTATEMENT`` (None: no multiloop margin)."""
        if self.multiloop is None:
            return None
        return bool(self.multiloop.disk_margin < (1.0 - OVERSTATEMENT) * self.loop_at_a_time)


@dataclass(frozen=True)
class MultiloopMargins:
    """Multiloop against loop-at-a-time disk margins of one controller's continuous or
    sampled loop: nominal and at the worst corner of the paper's box."""

    controller: str
    loop: str  # "continuous" or "sampled"
    nominal: DiskMargins | None  # None: the nominal model was not among the margin models
    worst_corner: DiskMargins | None  # the corner of smallest severity (None: no corner run)
    corners: tuple[DiskMargins, ...]  # every corner analysed, in the order of the box


@dataclass(frozen=True)
class MultiloopFinding:
    """The multiloop (MIMO) disk margins at the actuator inputs of every analysed loop."""

    computed: bool  # slycot was importable: multiloop margins exist for the stable loops
    note: str  # how they were computed, or why they were not
    worst_by: str  # what ranks the corners: "multiloop" or "loop-at-a-time" disk margin
    margins: tuple[MultiloopMargins, ...]

    def overstated(self) -> list[MultiloopMargins]:
        """The loops whose loop-at-a-time margins overstate robustness, nominal or at the
        worst corner."""
        return [
            m
            for m in self.margins
            if any(x is not None and x.overstated for x in (m.nominal, m.worst_corner))
        ]


@dataclass(frozen=True)
class SdpGroup:
    """The SDPs of one kind: how many, how long, how many passed the re-check."""

    name: str
    count: int
    solve_time_s: float
    wall_time_s: float
    passed: int  # re-check < 0 (accepted)
    worst_passing: float  # largest passing re-check (-inf if none passed)
    statuses: tuple[str, ...]


@dataclass(frozen=True)
class Certificate:
    """A certificate the report claims, with the numpy re-check of its SDP solution."""

    what: str
    recheck: float  # worst normalised LMI eigenvalue over the whole sample set (< 0: holds)


def bound_check(r: VerificationResults, key: tuple) -> BoundCheck:
    """The bound of (scenario key, family) ``key`` against its simulations and run."""
    scenario, family = key
    comparison = r.bounds.comparisons[key]
    bound = comparison.ellipsoid.bound
    covers = all(value <= bound * (1 + 1e-9) for value in comparison.simulated.values())
    full = r.explicit.runs.get((scenario, bounded_run(family), has_noise(scenario)))
    within = None
    if full is not None and full.stable:
        within = bool(np.radians(full.metrics.max_error_deg) <= bound)
    return BoundCheck(covers, full, within)


def phase_losses(r: VerificationResults) -> list[PhaseLoss]:
    """Per controller and model with every loop stable: the smallest loop-at-a-time phase
    margin over the margin points, continuous and sampled, and the hold's ω_c T / 2."""
    groups: dict = {}
    for row in r.margins.rows:
        groups.setdefault((row.controller, row.model_name), []).append(row)
    found = []
    for (controller, model), group in groups.items():
        continuous = [row.continuous for row in group if row.continuous is not None]
        if not continuous or not all(s.stable for s in continuous):
            continue
        if not all(row.sampled.stable for row in group):
            continue
        worst = min(continuous, key=lambda s: s.min_phase_margin())
        crossover = worst.crossover_of_min_phase_margin()
        period = setups.paper_controller(controller).period_s
        found.append(
            PhaseLoss(
                controller,
                model,
                min(s.min_phase_margin() for s in continuous),
                min(row.sampled.min_phase_margin() for row in group),
                crossover,
                float(np.degrees(crossover * period / 2.0)),
            )
        )
    return found


def disk_margins(model: str, points: list) -> DiskMargins:
    """The smallest disk margins of one loop with ``model`` over ``points``, a list of
    (t, margins.LoopSummary)."""
    if not all(summary.stable for _, summary in points):
        return DiskMargins(model, False, np.nan, None, np.nan)
    computed = [(summary.multiloop, t) for t, summary in points if summary.multiloop is not None]
    multiloop, t = min(computed, key=lambda x: x[0].disk_margin, default=(None, np.nan))
    siso = min(summary.min_disk_margin() for _, summary in points)
    return DiskMargins(model, True, float(siso), multiloop, float(t))


def multiloop_margins(m: MarginResults) -> MultiloopFinding:
    """Per controller and loop (continuous, sampled): the smallest multiloop and
    loop-at-a-time disk margins over the margin points, with the nominal model and at the
    worst corner of the box (the corner with the smallest multiloop margin, a loop that is
    not stable counting as 0; without slycot the smallest loop-at-a-time margin)."""
    groups: dict = {}
    for row in [*m.rows, *m.corner_rows]:
        for kind, summary in (("continuous", row.continuous), ("sampled", row.sampled)):
            if summary is not None:
                models = groups.setdefault((row.controller, kind), {})
                models.setdefault(row.model_name, []).append((row.t, summary))
    found = []
    for (controller, kind), models in groups.items():
        nominal = models.get(NOMINAL_MODEL)
        corners = tuple(disk_margins(name, models[name]) for name in m.corners if name in models)
        found.append(
            MultiloopMargins(
                controller,
                kind,
                None if nominal is None else disk_margins(NOMINAL_MODEL, nominal),
                min(corners, key=lambda x: x.severity, default=None),
                corners,
            )
        )
    computed = m.multiloop_note == margins.MULTILOOP_METHOD
    worst_by = "multiloop" if computed else "loop-at-a-time"
    return MultiloopFinding(computed, m.multiloop_note, worst_by, tuple(found))


def sdp_groups(r: VerificationResults) -> list[SdpGroup]:
    """Every SDP solved, grouped as
    :meth:`~rspm_drake.analysis.verification_results.VerificationResults.sdp_records` names
    them."""
    grouped: dict = {}
    for group, record in r.sdp_records():
        grouped.setdefault(group, []).append(record)
    found = []
    for name, records in grouped.items():
        passing = [record.recheck for record in records if record.recheck < 0.0]
        found.append(
            SdpGroup(
                name,
                len(records),
                sum(record.solve_time_s for record in records),
                sum(record.wall_time_s for record in records),
                len(passing),
                max(passing, default=-np.inf),
                tuple(sorted({record.status for record in records})),
            )
        )
    return found


def certificates(r: VerificationResults) -> list[Certificate]:
    """Every certificate the report claims from an SDP: each CQLF found at r = 1 and each
    finite invariant-ellipsoid bound, with the re-check of the solution it rests on."""
    found = [
        Certificate(f"CQLF at r = 1, {family}", result.worst_recheck)
        for family, result in r.robustness.cqlf.items()
        if result.certified
    ]
    found += [
        Certificate(f"invariant ellipsoid, {scenario}/{family}", c.ellipsoid.recheck)
        for (scenario, family), c in r.bounds.comparisons.items()
        if np.isfinite(c.ellipsoid.bound)
    ]
    if r.saturation is not None:
        found += [
            Certificate(f"saturation region of attraction, {controller}", region.recheck)
            for controller, region in r.saturation.regions.items()
            if region.certified
        ]
    return found


# -- everything -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Findings:
    """Every finding of the report (a claim the run could not speak to is None)."""

    printed_equation: PrintedEquationFinding
    corrected_equation: CorrectedEquationFinding
    cross_term: QuadraticFormFinding
    literal_law: LiteralLawFinding
    assumption_1: DecreaseFinding
    robust_stability: tuple[RobustStabilityFinding, ...]
    continuum: tuple[ContinuumFinding, ...]
    saturation: tuple[SaturationFinding, ...]
    smc_tde: TdeFinding | None
    disturbance_bound: DisturbanceBoundFinding | None
    reduction: ReductionFinding | None
    rlpm: RlpmFinding
    bound_checks: dict  # (scenario key, family) -> BoundCheck
    phase_losses: tuple[PhaseLoss, ...]
    multiloop: MultiloopFinding
    sdp_groups: tuple[SdpGroup, ...]
    certificates: tuple[Certificate, ...]

    @property
    def verdicts(self) -> list:
        """The verdict table's findings, in the report's order."""
        rows = [
            self.printed_equation,
            self.corrected_equation,
            self.cross_term,
            self.literal_law,
            self.assumption_1,
            *self.robust_stability,
            *self.continuum,
            *self.saturation,
            self.smc_tde,
            self.disturbance_bound,
            self.reduction,
            self.rlpm,
        ]
        return [row for row in rows if row is not None]

    def robust_stability_of(self, family: str) -> RobustStabilityFinding | None:
        """The robust-stability finding of ``family`` (None if it was not analysed)."""
        return next((f for f in self.robust_stability if f.family == family), None)


def judge(results: VerificationResults) -> Findings:
    """Every finding of ``results``.

    Parameters
    ----------
    results : VerificationResults
        What ``verification.run_verification`` returned.
    """
    return Findings(
        printed_equation=printed_equation(results),
        corrected_equation=corrected_equation(results),
        cross_term=cross_term(results),
        literal_law=literal_law(results),
        assumption_1=assumption_1(results),
        robust_stability=tuple(robust_stability(results)),
        continuum=tuple(continuum(results)),
        saturation=tuple(saturation(results)),
        smc_tde=smc_tde(results),
        disturbance_bound=disturbance_bound(results),
        reduction=reduction(results, REDUCTION_CLAIMS[0]),
        rlpm=rlpm(),
        bound_checks={key: bound_check(results, key) for key in results.bounds.comparisons},
        phase_losses=tuple(phase_losses(results)),
        multiloop=multiloop_margins(results.margins),
        sdp_groups=tuple(sdp_groups(results)),
        certificates=tuple(certificates(results)),
    )
