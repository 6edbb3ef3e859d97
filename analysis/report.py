"""The stability-verification report: ``rspm verify --out DIR``.

Runs the analyses of :mod:`analysis.lyapunov`, :mod:`analysis.robustness` and
:mod:`analysis.margins` on the paper's robot and controllers and writes ``DIR/report.md``,
its PNG figures, ``DIR/sdp_log.csv`` (every SDP: solver, status, solve time, re-check) and
``DIR/results.json``. The directory is written atomically (built next to DIR, then renamed
into place) and an existing non-empty DIR is never overwritten unless ``--overwrite`` is
given.

Layer 3: ``run_verification`` returns the results, ``write_report`` writes them, ``main``
only parses arguments.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analysis import lyapunov, margins, robustness
from rspm_drake.io import check_writable, staged_directory
from rspm_drake.kinematics import singularity_measures
from rspm_drake.params import RobotParams, perturbed
from rspm_drake.scenario import load_scenario_file, paper_scenario_path

# Table IV of the paper (max / mean ‖e‖, degrees), scenarios.md.
PAPER_TABLE_IV = {
    "upper": {
        "ctc": (0.845, 0.324),
        "smc": (0.736, 0.304),
        "smc_tde": (0.863, 0.406),
        "pc": (0.558, 0.209),
    },
    "lower": {
        "ctc": (0.445, 0.273),
        "smc": (0.3942, 0.228),
        "smc_tde": (0.446, 0.293),
        "pc": (0.371, 0.271),
    },
    "disturbance": {"ctc": (2.166, 0.963), "smc": (1.92, 0.862), "pc": (1.261, 0.605)},
}


def _paper_scenarios() -> dict:
    """name -> (inertia_scale, kinematic_scale, disturbance enabled) of the shipped Table IV
    scenario files (upper_bound, lower_bound, disturbance)."""
    out = {}
    for name, file in (("upper", "upper_bound"), ("lower", "lower_bound"),
                       ("disturbance", "disturbance")):  # fmt: skip
        run = load_scenario_file(paper_scenario_path(file))[0]
        out[name] = (run.model.inertia_scale, run.model.kinematic_scale, run.disturbance.enabled)
    return out


SCENARIOS = _paper_scenarios()
FAMILY_TITLES = {
    "ctc": "CTC",
    "smc_sector": "SMC (sat as sector [0, 1/phi_b])",
    "smc_linear": "SMC (boundary-layer linear region)",
    "smc_tde": "SMC + TDE (delay-estimate contraction, I - Δ)",
    "pc": "PC, proof variant",
    "ctc_sampled": "CTC, 1 kHz sampled-data",
    "smc_linear_sampled": "SMC linear region, 1 kHz sampled-data",
    "pc_sampled": "PC proof variant, 1 kHz sampled-data",
}
TUBE_LIMIT = (10.0, 300.0)  # the largest tube (deg, deg/s) ν̄ is taken over
RUN_LAWS = (
    ("ctc", "proof"),
    ("smc", "proof"),
    ("smc_tde", "proof"),
    ("pc", "proof"),
    ("pc", "literal"),
)


@dataclass(frozen=True)
class VerifyConfig:
    """What ``rspm verify`` runs (sizes of the sample sets, searches and sweeps)."""

    seed: int = 0
    n_box: int = 48
    n_trajectory: int = 24
    n_tube: int = 2
    n_random: int = 4
    families: tuple = robustness.FAMILIES
    radius_max: float = 2.0
    radius_tolerance: float = 0.01
    search_radii: tuple = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)
    ellipsoid_families: tuple = robustness.CONTINUOUS_FAMILIES
    margin_times: tuple = (3.0, 4.0, 5.0)
    duration_s: float = 12.0

    @classmethod
    def quick(cls) -> VerifyConfig:
        """A small configuration for tests (seconds, not minutes)."""
        return cls(
            n_box=8,
            n_trajectory=6,
            n_tube=1,
            n_random=0,
            families=("ctc", "smc_tde"),
            radius_tolerance=0.1,
            search_radii=(1.0, 2.0),
            ellipsoid_families=("ctc",),
            margin_times=(4.0,),
            duration_s=3.0,
        )


@dataclass
class VerificationResults:
    """Everything the report shows (filled by :func:`run_verification`)."""

    config: VerifyConfig
    lyapunov_solution: lyapunov.LyapunovSolution
    printed: lyapunov.PrintedEquationAnalysis
    true_form: lyapunov.QuadraticFormVerdict
    printed_form: lyapunov.QuadraticFormVerdict
    cross_term_form: lyapunov.QuadraticFormVerdict
    decoupling_kp: float
    decoupled_form: lyapunov.QuadraticFormVerdict
    operating_description: str
    cqlf: dict = field(default_factory=dict)  # family -> CqlfResult at r = 1
    radii: dict = field(default_factory=dict)  # family -> RadiusResult
    destabilizing_conditioning: dict = field(default_factory=dict)
    bounds: dict = field(default_factory=dict)  # (scenario, family) -> BoundComparison
    nu_sensitivity: dict = field(default_factory=dict)  # scenario -> (nu on traj, nu in tube)
    runs: dict = field(default_factory=dict)  # (scenario, law, variant, noise) -> ErrorModelRun
    decrease: dict = field(default_factory=dict)  # (scenario, variant, noise) -> DecreaseReport
    tubes: dict = field(default_factory=dict)  # (scenario, family) -> (tube, fixed, in box)
    validations: list = field(default_factory=list)  # robustness.ModelValidation
    tde_radius_along: dict = field(default_factory=dict)  # scenario -> max ρ(I - Δ(x_d(t)))
    margin_rows: list = field(default_factory=list)
    multiloop_note: str = ""
    timings: dict = field(default_factory=dict)

    def sdp_records(self) -> list:
        records = []
        for result in self.cqlf.values():
            records += [("CQLF at r = 1", r) for r in result.records]
        for result in self.radii.values():
            records += [("radius bisection", r) for r in result.records]
        for comparison in self.bounds.values():
            records += [("invariant ellipsoid", r) for r in comparison.ellipsoid.records]
        if self.printed.sdp is not None:
            records.append(("printed Eq. (50)", self.printed.sdp))
        return records


def _progress(message: str, quiet: bool) -> None:
    if not quiet:
        print(message, file=sys.stderr, flush=True)


def run_verification(
    config: VerifyConfig | None = None, quiet: bool = False
) -> VerificationResults:
    """Run every analysis of the report on the paper's robot (nominal plant) and controllers."""
    config = config or VerifyConfig()
    params = RobotParams.paper()
    timings = {}

    # -- Eq. (50), Eqs. (51)-(55) ------------------------------------------------------------
    start = time.perf_counter()
    gains = lyapunov.BacksteppingGains()
    solution = lyapunov.solve_backstepping_lyapunov(gains.backstepping, gains.upsilon)
    printed = lyapunov.analyze_printed_equation(gains.backstepping, gains.upsilon)
    true_form = lyapunov.classify_quadratic_form(gains, lyapunov.vdot_quadratic_form(gains))
    printed_form = lyapunov.classify_quadratic_form(
        gains, lyapunov.printed_vdot_quadratic_form(gains)
    )
    cross = lyapunov.printed_vdot_quadratic_form(gains)
    cross[3:, 3:] = -lyapunov._sym(2.0 * gains.P @ gains.kd)  # -2 z̄ᵀP(Kd z2 + (Kp+B²) z1)
    cross_term = lyapunov.classify_quadratic_form(gains, cross)
    kp_star = lyapunov.decoupling_kp(gains)
    decoupled = lyapunov.BacksteppingGains(kp=kp_star)
    decoupled_form = lyapunov.classify_quadratic_form(
        decoupled, lyapunov.vdot_quadratic_form(decoupled)
    )
    timings["Eq. (50) and V_C forms"] = time.perf_counter() - start

    ops = robustness.operating_set(
        n_box=config.n_box,
        n_trajectory=config.n_trajectory,
        n_tube=config.n_tube,
        duration_s=config.duration_s,
        seed=config.seed,
    )
    results = VerificationResults(
        config=config,
        lyapunov_solution=solution,
        printed=printed,
        true_form=true_form,
        printed_form=printed_form,
        cross_term_form=cross_term,
        decoupling_kp=float(kp_star[0, 0]),
        decoupled_form=decoupled_form,
        operating_description=ops.description,
        timings=timings,
    )
    mismatch = robustness.MismatchModel(params, ops)

    # -- (a), (b) ----------------------------------------------------------------------------
    start = time.perf_counter()
    box = mismatch.delta(robustness.uncertainty_points(1.0, config.n_random, config.seed))
    for family in config.families:
        _progress(f"verify: CQLF and radius, {family}", quiet)
        results.cqlf[family] = robustness.common_lyapunov(
            robustness.error_family(family, box.delta)
        )
        radius = robustness.robustness_margin(
            family,
            mismatch,
            r_max=config.radius_max,
            tolerance=config.radius_tolerance,
            search_radii=config.search_radii,
            n_random=config.n_random,
            seed=config.seed,
        )
        results.radii[family] = radius
        if radius.destabilizing is not None:
            d = radius.destabilizing
            model = perturbed(params, d["inertia_scale"], d["kinematic_scale"])
            try:
                results.destabilizing_conditioning[family] = singularity_measures(
                    model, np.radians(d["x_deg"])
                )
            except ValueError:
                results.destabilizing_conditioning[family] = None
    timings["(a) CQLF at r = 1 and (b) radii"] = time.perf_counter() - start

    # -- error-model runs, V_C along the PC runs -----------------------------------------------
    start = time.perf_counter()
    _, x_d, xdot_d, _ = robustness.paper_trajectories(np.linspace(0.0, 12.0, 24001))[0]
    noise = (
        1e-4 * float(np.linalg.norm(x_d, axis=1).max()),
        1e-4 * float(np.linalg.norm(xdot_d, axis=1).max()),
    )
    inputs = {}
    for scenario, (inertia, kinematic, disturbance) in SCENARIOS.items():
        inputs[scenario] = robustness.trajectory_inputs(
            params, inertia, kinematic, disturbance, duration_s=config.duration_s
        )
        for law, variant in RUN_LAWS:
            for with_noise in (False, True) if scenario == "upper" else (False,):
                run = robustness.simulate_error_model(
                    law,
                    inputs[scenario],
                    variant=variant,
                    noise=noise if with_noise else None,
                    seed=config.seed,
                )
                results.runs[(scenario, law, variant, with_noise)] = run
                if law == "pc":
                    results.decrease[(scenario, variant, with_noise)] = _decrease(run, gains)
    for scenario in ("upper", "lower"):
        delta = inputs[scenario].delta
        rho = np.abs(np.linalg.eigvals(np.eye(3)[None] - delta)).max()
        results.tde_radius_along[scenario] = float(rho)
        inertia, kinematic, _ = SCENARIOS[scenario]
        for law in ("ctc", "smc"):
            results.validations.append(robustness.validate_error_model(
                params, inertia, kinematic, law, duration_s=min(config.duration_s, 3.0)
            ))  # fmt: skip
    timings["error-model runs, V_C, validation"] = time.perf_counter() - start

    # -- (c) ---------------------------------------------------------------------------------
    start = time.perf_counter()
    tubes: dict = {}

    def nu_over_tube(tube, scenario):
        inertia, kinematic, disturbance = SCENARIOS[scenario]
        key = (round(tube[0], 6), round(tube[1], 6))
        if key not in tubes:
            tube_set = robustness.operating_set(
                n_box=1, n_trajectory=2, n_tube=max(config.n_tube, 1), tube_deg=tube[0],
                tube_rate_deg=tube[1], duration_s=config.duration_s, seed=config.seed,
            )  # fmt: skip
            tubes[key] = robustness.MismatchModel(params, tube_set)
        nu = tubes[key].nu(inertia, kinematic, disturbance, trajectory=0)
        return float(np.linalg.norm(nu, axis=1).max())

    box_deg = 25.0
    peak_x_deg = float(np.degrees(np.abs(x_d).max()))
    for scenario, (inertia, kinematic, _) in SCENARIOS.items():
        nu_on = nu_over_tube((0.0, 0.0), scenario)
        results.nu_sensitivity[scenario] = (
            nu_on,
            nu_over_tube((ops.tube_deg, ops.tube_rate_deg), scenario),
        )
        samples = mismatch.delta(np.array([[inertia, kinematic]]))
        for family in config.ellipsoid_families:
            _progress(f"verify: ellipsoid bound, {scenario}, {family}", quiet)
            fam = robustness.error_family(family, samples.delta)
            unit = robustness.invariant_ellipsoid(fam, 1.0, seed=config.seed)
            # the tube must contain the error it bounds: grow it to the bounds (fixed point)
            # it stops when the tube contains the bounds, or when it would pass TUBE_LIMIT
            # (ν grows with the rate through C xdot: the fixed point need not exist)
            tube = (ops.tube_deg, ops.tube_rate_deg)
            nu_bar = nu_over_tube(tube, scenario)
            consistent = False
            for _ in range(6):
                e_deg = float(np.degrees(unit.bound * nu_bar))
                v_deg = float(np.degrees(unit.state_bound(slice(3, 6)) * nu_bar))
                if e_deg <= tube[0] and v_deg <= tube[1]:
                    consistent = True
                    break
                grown = (
                    min(max(tube[0], 1.05 * e_deg), TUBE_LIMIT[0]),
                    min(max(tube[1], 1.05 * v_deg), TUBE_LIMIT[1]),
                )
                if grown == tube:  # at the limit: the bound outgrows every allowed tube
                    break
                tube, nu_bar = grown, nu_over_tube(grown, scenario)
            ellipsoid = unit.scaled(nu_bar)
            blocks = None
            if family in ("ctc", "smc_linear", "pc"):
                blocks = robustness.trajectory_blocks(family, inputs[scenario])
            simulated = robustness.simulate_bound_cases(fam, nu_bar, blocks, seed=config.seed)
            in_box = peak_x_deg + np.degrees(ellipsoid.bound) <= box_deg
            results.bounds[(scenario, family)] = robustness.BoundComparison(
                family, scenario, nu_bar, ellipsoid, simulated,
                ellipsoid.state_bound(slice(3, 6)), bool(consistent and in_box),
            )  # fmt: skip
            results.tubes[(scenario, family)] = (tube, consistent, bool(in_box))
    timings["(c) invariant ellipsoids and simulations"] = time.perf_counter() - start

    # -- margins -------------------------------------------------------------------------------
    start = time.perf_counter()
    _progress("verify: margins", quiet)
    models = {
        "nominal": params,
        "upper": perturbed(params, 1.3, 1.15),
        "lower": perturbed(params, 0.7, 0.85),
    }
    results.margin_rows = margins.margin_study(params, models, times=config.margin_times)
    results.multiloop_note = results.margin_rows[0].multiloop_note if results.margin_rows else ""
    timings["margins"] = time.perf_counter() - start
    return results


def _decrease(run: robustness.ErrorModelRun, gains) -> lyapunov.DecreaseReport | None:
    finite = np.all(np.isfinite(run.e), axis=1)
    stop = int(np.argmin(finite)) if not finite.all() else len(run.t)
    if stop < 3:
        return None
    return lyapunov.lyapunov_decrease(
        run.t[:stop],
        -run.e[:stop],
        -run.edot[:stop],
        run.eta_hat[:stop],
        run.eta[:stop],
        gains,
        variant=run.variant,
    )


# -- writing -------------------------------------------------------------------------------------
def _deg(value: float) -> str:
    return "∞" if not np.isfinite(value) else f"{np.degrees(value):.3f}"


def _num(value, digits: int = 3) -> str:
    if value is None:
        return "—"
    if isinstance(value, float) and not np.isfinite(value):
        return "∞" if value > 0 else ("-∞" if value < 0 else "nan")
    return f"{value:.{digits}g}"


def _table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _run_cell(run: robustness.ErrorModelRun) -> str:
    if not np.all(np.isfinite(run.e)):
        bad = int(np.argmin(np.all(np.isfinite(run.e), axis=1)))
        return f"diverged at t = {run.t[max(bad - 1, 0)]:.3f} s"
    return f"{run.max_error_deg:.3f} / {run.mean_error_deg:.3f}"


def _vector(v, digits: int = 4) -> str:
    return str(np.round(np.asarray(v, dtype=float), digits).tolist())


def _span(eigenvalues: np.ndarray) -> str:
    return f"[{eigenvalues.min():.1f}, {eigenvalues.max():.1f}]"


def verdicts(results: VerificationResults) -> list[tuple[str, str, str]]:
    """(claim, verdict, evidence) for each claim of the paper the analysis can speak to.

    Verdicts: "proved" (a certificate, re-checked), "proved (sampled set)" (over the sampled
    models and poses, under the stated assumptions), "supported by simulation only",
    "not supported (simulation)", "refuted" (a counterexample), "not verified here"."""
    r = results
    out = []
    out.append(
        (
            "Eq. (50) as printed (Bᵀ P + P Bᵀ = -Υ, B positive definite) has a symmetric "
            "positive-definite solution P",
            "refuted",
            r.printed.argument,
        )
    )
    s = r.lyapunov_solution
    out.append(
        (
            "the backstepping Lyapunov equation gives P ≻ 0 (corrected: (-B)ᵀP + P(-B) = -Υ)",
            "proved",
            f"P = Υ/(2B) = I, eigenvalues {_vector(s.eigenvalues, 12)}, residual {s.residual:.1e}",
        )
    )
    c = r.cross_term_form
    out.append(
        (
            "-2 z̄ᵀP (Kd z2 + (Kp + B²) z1) is negative definite for positive-definite Kp, Kd "
            "(text after Eq. (55))",
            "refuted",
            f"as a form in (z1, z̄) its eigenvalues span {_span(c.eigenvalues)}; e.g. e = "
            f"{_vector(c.witness_e)}, edot = {_vector(c.witness_edot)} makes it positive",
        )
    )
    lit = r.decrease.get(("upper", "literal", False))
    literal_run = r.runs.get(("upper", "pc", "literal", False))
    evidence = "the literal law leaves 2 Σ etâ_j h_j (1 - s_j(h)) in V̇_C, of either sign"
    if literal_run is not None:
        evidence += f"; with it the error model, upper-bound model: {_run_cell(literal_run)}"
    if lit is not None:
        evidence += f"; V_C increases {100 * lit.fraction_increasing:.0f} % of the time before"
    out.append(
        (
            "Eq. (55) follows from Eqs. (52)-(54) with the law as printed, "
            "delta_a = -h - etâ ⊙ s(h)",
            "refuted",
            evidence,
        )
    )
    t = r.true_form
    out.append(
        (
            "Assumption 1 (etȧ = 0): V̇_C < 0 with the paper's gains (Kp = Kd = 220 I, B = 10 I, "
            "Υ = 20 I)",
            "refuted",
            f"even with the proof variant V̇_C = ζᵀMζ, ζ = (z1, z̄), M's eigenvalues in "
            f"{_span(t.eigenvalues)}; V_C grows at e = {_vector(t.witness_e)}, edot = "
            f"{_vector(t.witness_edot)}. It would hold with Kp = Kd B - B² + ½P⁻¹ = "
            f"{r.decoupling_kp:.1f} I (M's largest eigenvalue then "
            f"{r.decoupled_form.eigenvalues.max():.1f})",
        )
    )
    for family, title in (("pc", "PC (proof variant)"), ("ctc", "CTC"), ("smc_sector", "SMC")):
        if family not in r.radii:
            continue
        radius, cq = r.radii[family], r.cqlf[family]
        proved = cq.certified and radius.radius >= 1.0
        out.append(
            (
                f"{title}: the closed loop is stable for every model in the paper's ±30 % / ±15 % "
                "box (the mismatch a time-varying Δ(x))",
                "proved (sampled set)" if proved else "not proved",
                f"common quadratic Lyapunov function over {cq.n_matrices} samples at r = 1: "
                f"{'certified' if cq.certified else 'none found'} (t* = {cq.t_opt:.3g}, re-check "
                f"{cq.worst_recheck:.2g}); certified radius {radius.radius:.3f} (margin ratio "
                f"{radius.margin_ratio:.2f})",
            )
        )
    if "smc_tde" in r.radii:
        radius = r.radii["smc_tde"]
        d = radius.destabilizing
        evidence = (
            "the delay estimate's error recursion ε_k = (I - Δ) ε_(k-1) is certified to r = "
            f"{radius.radius:.3f}"
        )
        if d is not None:
            evidence += (
                f"; frozen spectral radius > 1 at r = {d['radius']:.3f} (inertia × "
                f"{d['inertia_scale']:.3f}, kinematics × {d['kinematic_scale']:.3f}, x = "
                f"{d['x_deg']}°)"
            )
        run = r.runs.get(("upper", "smc_tde", "proof", False))
        if run is not None:
            evidence += f"; error model along the trajectory, upper bound: {_run_cell(run)}°"
        if r.tde_radius_along:
            shown = ", ".join(f"{k} {v:.3f}" for k, v in r.tde_radius_along.items())
            contracts = max(r.tde_radius_along.values()) < 1.0
            evidence += f"; max over the phi trajectory of ρ(I - Δ(x_d(t))): {shown}" + (
                " (< 1: the frozen recursion contracts along the trajectory itself; the "
                "instability is at poses of the box away from it)"
                if contracts
                else " (>= 1 on the trajectory itself)"
            )
        out.append(
            (
                "SMC + TDE is robust to the model uncertainty of the box",
                "supported by simulation only" if radius.radius < 1.0 else "proved (sampled set)",
                evidence,
            )
        )
    pc_bound = r.bounds.get(("disturbance", "pc"))
    if pc_bound is not None:
        verdict = (
            "proved (stated assumptions)"
            if pc_bound.tube_consistent
            else ("proved only if the error stays in the tube")
        )
        out.append(
            (
                "PC: bounded tracking error under bounded disturbance and fast-varying "
                "uncertainty (Assumption 2, 'gains large enough')",
                verdict,
                f"invariant ellipsoid: ‖e‖ <= {_deg(pc_bound.ellipsoid.bound)}° in the disturbance "
                f"scenario (ν̄ = {pc_bound.nu_bar:.2f} rad/s²); the paper's argument is not a proof "
                "(Pi is never shown to be dominated)",
            )
        )
    dist = [r.runs.get(("disturbance", law, "proof", False)) for law in ("smc", "pc")]
    if all(run is not None for run in dist):
        smc_max, pc_max = dist[0].max_error_deg, dist[1].max_error_deg
        change = 100.0 * (1.0 - pc_max / smc_max)
        out.append(
            (
                "under disturbance the PC's max error is 37.5 % below the SMC's",
                "supported by simulation only" if change >= 30.0 else "not supported (simulation)",
                f"error model: PC {pc_max:.3f}° vs SMC {smc_max:.3f}° ({change:+.1f} %); the "
                "full-robot runs of `rspm reproduce` are the test of this claim",
            )
        )
    out.append(
        (
            "observer + controller stability, Eqs. (66)-(68) (RLPM)",
            "not verified here",
            "needs the ankle model and observer (issue 5)",
        )
    )
    return out


MISPRINTS = [
    ["Eq. (50)", "Bᵀ P + P Bᵀ = -Υ with B positive definite (the text calls B Hurwitz)",
     "(-B)ᵀ P + P(-B) = -Υ: -B is Hurwitz, P = Υ/(2B) = I"],
    ["Eq. (52), first line", "V̇_z1 = -z1ᵀ B z1",
     "z1ᵀ ż1 = -z1ᵀ B z1 + z1ᵀ z̄, since ż1 = z̄ - B z1 (Eq. (48))"],
    ["Eq. (52), last line", "z̄ᵀ(BᵀP + PBᵀ) z̄ = -z̄ᵀ Υ z̄",
     "2 z̄ᵀ P B z̄ = +z̄ᵀ Υ z̄ with the corrected P (ż̄ contains +B z̄, Eq. (49))"],
    ["Eqs. (53), (56)", "delta_a = -h - etâ ⊙ s(h)",
     "both: 'proof' (-h - etâ, for which the h-E terms cancel) and 'literal'"],
    ["Eq. (55)", "quadratic part -2z̄ᵀP(Kd z2 + (Kp+B²)z1) - 2hᵀh - z̄ᵀΥz̄",
     "ζᵀMζ of `analysis.lyapunov.vdot_quadratic_form`, derived from Eqs. (42)-(49)"],
    ["after Eq. (55)", "-2z̄ᵀP(Kd z2 + (Kp+B²)z1) is negative definite",
     "it is indefinite (see the verdicts)"],
    ["Eq. (39)", "eta treated as an external signal",
     "eta = (Δ - I)(a_r - xddot_d) - Δν depends on a_r, hence on etâ: the Δ-form error "
     "dynamics keep that loop"],
]  # fmt: skip


def _form_row(name: str, verdict: lyapunov.QuadraticFormVerdict, witness: bool) -> list:
    e = verdict.eigenvalues
    shown = f"{_vector(verdict.witness_e)}, {_vector(verdict.witness_edot)}" if witness else "—"
    return [name, f"{e.min():.2f}, {e.max():.2f}", verdict.negative_definite, shown]


def _radius_row(r: VerificationResults, family: str, radius: robustness.RadiusResult) -> list:
    cq = r.cqlf[family]
    d = radius.destabilizing
    cond = r.destabilizing_conditioning.get(family)
    if d is None:
        destabilizing = f"none found up to r = {_num(radius.searched_to)}"
    else:
        destabilizing = (
            f"r = {d['radius']:.3f}: inertia × {d['inertia_scale']:.3f}, kinematics × "
            f"{d['kinematic_scale']:.3f}, x = {d['x_deg']}°, growth {d['growth']:.3g}"
        )
        if cond is not None:
            destabilizing += f" (the model's cond(J_sigma) there: {cond['cond']:.3g})"
    certificate = (
        f"{'yes' if cq.certified else 'no'} (t* = {cq.t_opt:.3g}, re-check "
        f"{cq.worst_recheck:.2g}, {cq.n_active}/{cq.n_matrices} LMIs)"
    )
    solve_time = sum(x.solve_time_s for x in radius.records)
    return [
        FAMILY_TITLES.get(family, family), certificate, f"{radius.radius:.3f}",
        _num(radius.failed_radius, 4), destabilizing, f"{solve_time:.2f}",
    ]  # fmt: skip


def _bound_row(r: VerificationResults, scenario: str, family: str, comparison) -> list:
    e = comparison.ellipsoid
    sims = ", ".join(f"{name} {_deg(value)}" for name, value in comparison.simulated.items())
    below = all(value <= e.bound * (1 + 1e-9) for value in comparison.simulated.values())
    on, _ = r.nu_sensitivity[scenario]
    (tube_x, tube_v), fixed, in_box = r.tubes[(scenario, family)]
    tube = f"±{tube_x:.2g}°, ±{tube_v:.3g}°/s" + ("" if fixed else " (not reached)")
    return [
        scenario, FAMILY_TITLES.get(family, family), f"{comparison.nu_bar:.2f} ({on:.2f})",
        tube, _deg(e.bound), _deg(comparison.rate_bound), _num(e.alpha), f"{e.recheck:.1e}",
        sims, "yes" if below else "**NO**", "yes" if in_box else "no",
    ]  # fmt: skip


def _margin_row(row: margins.MarginRow) -> list:
    loops = row.loops
    law = row.law + (f" ({row.variant})" if row.variant else "")
    head = [law, row.model_name, f"{row.t:g}", f"{row.spectral_abscissa:.4g}"]
    if row.spectral_abscissa > -1e-9:  # not asymptotically stable: margins meaningless
        state = "unstable" if row.spectral_abscissa > 1e-9 else "marginal"
        return [*head, state, "—", "—", "—", "—", f"{row.sensitivity_peak:.3f}"]
    return [
        *head,
        _num(max(x.gain_margin_low for x in loops)),
        _num(min(x.gain_margin_high for x in loops)),
        f"{min(x.phase_margin for x in loops):.2f}",
        f"{min(x.check_phase_margin for x in loops):.2f}",
        _num(min(x.disk_margin for x in loops)),
        f"{row.sensitivity_peak:.3f}",
    ]


INTRO = (
    "Paper: Ahmadi et al., Robotica 2024, Eqs. (36)-(56). Robot: the paper's (nominal plant); "
    "controllers: Table III with the values of scenarios.md. Every SDP was solved with "
    "Clarabel (cvxpy) and accepted only after a numpy re-check of every LMI over the whole "
    "sample set (`sdp_log.csv`)."
)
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
    "V_C along PC runs of the error model (1 kHz digital law, Δ(t) and ν(t) along the phi "
    "trajectory; noise: uniform, 0.01 % of the signal peaks). V̇_C (central differences) is "
    "split into the quadratic term ζᵀMζ, the literal law's leftover, Pi and the residual "
    "(noise, the Euler adaptation update, finite differences); each interval where V_C "
    "increases is attributed to the term with the largest positive integral over it."
)
ROBUSTNESS_TEXT = (
    "Error dynamics (e = x_d - x, Δ = H⁻¹Ĥ, ν = Ĥ⁻¹[(H - Ĥ)xddot_d + (C - Ĉ)xdot + G - Ĝ - d]):"
    " ë = -Δ(a - xddot_d) + Δν for every law of the form tau = Ĥa + Ĉxdot + Ĝ. Assumptions: "
    "(i) Δ(x(t)) stays in the convex hull of the sampled set; (ii) ‖ν(t)‖ <= its maximum "
    "over the trajectory tube (the error stays in the tube); (iii) SMC's sat is the "
    "time-varying gain diag(k), k_i in [0, 1/phi_b] (exact) or its linear region; (iv) the "
    "TDE analysis is the classical acceleration-error recursion with Ĥ and the plant's "
    "C xdot + G held over one period; (v) the sampled-data families hold Δ and ν over a "
    "tick. Radius r scales the box about the nominal model (r = 1: inertia × [0.70, 1.30], "
    "kinematics × [0.85, 1.15]); the margin ratio is the certified r, as MATLAB's robstab "
    "reports it. The destabilizing search looks for a frozen (constant) Δ with an unstable "
    "error system on the perimeters of the scaled boxes, at every sampled pose; where it "
    "lands on a near-singular pose of the perturbed model (large cond(J_sigma)), the limit "
    "is the model description breaking down (Ĥ unbounded), not the law. Samples: "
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
MARGINS_TEXT = (
    "Frozen-time linearization at points of the phi trajectory (x = x_d, xdot = xdot_d; the "
    "PC's etâ frozen at -ν, the value that cancels the model error there); plant: the "
    "explicit model (nominal); controller: its model (nominal, upper or lower bound). Loop at "
    "a time at the actuator inputs, L = -KP. The open-loop plant is unstable (gravity), so "
    "each loop has a *lower* gain margin (the loop gain may drop by that factor); the upper "
    "one is infinite when the phase never crosses -180° again. Minimum over the three "
    "channels; 'PM check' is this module's own frequency sweep. "
)


def render_markdown(results: VerificationResults) -> str:
    """The report text (Markdown)."""
    r = results
    parts = ["# Stability verification\n", INTRO, "\n## Verdicts\n"]
    parts.append(_table(["claim of the paper", "verdict", "evidence"], verdicts(r)))
    parts += ["\n## Misprints found, and what the toolkit uses instead\n"]
    parts.append(_table(["where", "as printed", "used here"], MISPRINTS))

    s = r.lyapunov_solution
    parts += [
        "\n## 1. Eq. (50)\n",
        f"Corrected equation solved numerically (scipy, one refinement step): P = "
        f"{_vector(s.P, 12)}, eigenvalues {_vector(s.eigenvalues, 12)}, residual "
        f"max|(-B)ᵀP + P(-B) + Υ| = {s.residual:.2e} (relative {s.relative_residual:.1e}): "
        "P is symmetric positive definite.\n",
        f"Printed equation: {r.printed.argument}.\n",
        EQ50_PROOF,
        "\n## 2. V_C of Eq. (51) and its derivative\n",
        VC_TEXT + "\n",
    ]
    parts.append(_table(
        ["quadratic form", "eigenvalues (min, max)", "negative definite",
         "witness e, edot (rad, rad/s)"],
        [_form_row("M (paper gains)", r.true_form, True),
         _form_row("Eq. (55) as printed", r.printed_form, True),
         _form_row("-2z̄ᵀP(Kd z2 + (Kp+B²)z1)", r.cross_term_form, False),
         _form_row(f"M with Kp = {r.decoupling_kp:.1f} I", r.decoupled_form, False)],
    ))  # fmt: skip
    parts.append("\n" + VC_RUNS_TEXT + "\n")
    rows = []
    for (scenario, variant, noisy), rep in r.decrease.items():
        run = r.runs[(scenario, "pc", variant, noisy)]
        share = "—" if rep is None else f"{100 * rep.fraction_increasing:.1f} %"
        rows.append([scenario, variant, noisy, _run_cell(run), share,
                     "—" if rep is None else rep.summary()])  # fmt: skip
    parts.append(_table(["scenario", "variant", "noise", "max / mean ‖e‖ (°)",
                         "time V_C increases", "where and why"], rows))  # fmt: skip
    parts.append("\n![V_C along the PC runs](fig_vc.png)\n")

    parts += ["## 3. Certified robustness (cvxpy + Clarabel)\n",
              ROBUSTNESS_TEXT + r.operating_description + ".\n"]  # fmt: skip
    parts.append(_table(
        ["family", "CQLF at r = 1", "certified radius (margin ratio)", "first failed r",
         "destabilizing frozen perturbation (upper bound)", "SDP time (s)"],
        [_radius_row(r, family, radius) for family, radius in r.radii.items()],
    ))  # fmt: skip
    parts.append("\n![certified radius vs the paper's box](fig_radius.png)\n")

    parts += ["## 4. Ultimate error bound vs simulation\n", BOUNDS_TEXT + "\n"]
    parts.append(_table(
        ["scenario", "family", "ν̄ (rad/s²)", "tube", "bound ‖e‖ (°)", "bound ‖edot‖ (°/s)",
         "α (1/s)", "re-check", "simulated max ‖e‖ (°)", "bound >= simulation",
         "x_d + bound in the ±25° box"],
        [_bound_row(r, s_, f, c) for (s_, f), c in r.bounds.items()],
    ))  # fmt: skip
    parts.append(
        "\nError-model runs of every law (1 kHz digital, sat and s(h) nonlinear), max / mean "
        "‖e‖ in degrees, next to the paper's Table IV (the full-robot runs are those of "
        "`rspm reproduce`):\n"
    )
    rows = []
    for scenario in SCENARIOS:
        for law, variant in RUN_LAWS:
            run = r.runs.get((scenario, law, variant, False))
            if run is None:
                continue
            paper = PAPER_TABLE_IV.get(scenario, {}).get(law)
            shown = "—" if paper is None or variant == "literal" else f"{paper[0]} / {paper[1]}"
            label = law + (f" ({variant})" if law == "pc" else "")
            rows.append([scenario, label, _run_cell(run), shown])
    parts.append(_table(["scenario", "law", "error model", "paper (Table IV)"], rows))
    parts.append(
        "\nThe error model (Δ and ν evaluated on x_d, not on x) against runs of the full "
        "explicit model (the same 1 kHz law and controller model, RK4):\n"
    )
    parts.append(_table(
        ["law", "model (inertia, kinematic scale)", "duration (s)", "full model max ‖e‖ (°)",
         "error model max ‖e‖ (°)", "max abs difference (°)"],
        [[v.law, str(v.scales), f"{v.duration_s:g}", f"{v.full_max_deg:.3f}",
          f"{v.error_model_max_deg:.3f}", f"{v.max_difference_deg:.3f}"]
         for v in r.validations],
    ))  # fmt: skip
    parts.append("\n![bounds vs simulation](fig_bounds.png)\n\n![error-model runs](fig_runs.png)\n")

    parts += ["## 5. Margins of the linearized loops\n",
              MARGINS_TEXT + f"Multiloop disk margins: {r.multiloop_note}.\n"]  # fmt: skip
    parts.append(_table(
        ["law", "model", "t (s)", "max Re λ (1/s)", "lower GM", "upper GM", "PM (°)",
         "PM check (°)", "disk margin", "max σ(S)"],
        [_margin_row(row) for row in r.margin_rows],
    ))  # fmt: skip
    parts.append("\n![closed-loop eigenvalues](fig_eigenvalues.png)\n")

    parts.append("## 6. SDP log and timing\n")
    groups: dict = {}
    for group, record in r.sdp_records():
        g = groups.setdefault(group, {"n": 0, "solve": 0.0, "wall": 0.0, "pass": 0,
                                      "worst": -np.inf, "status": set()})  # fmt: skip
        g["n"] += 1
        g["solve"] += record.solve_time_s
        g["wall"] += record.wall_time_s
        g["status"].add(record.status)
        if record.recheck < 0.0:
            g["pass"] += 1
            g["worst"] = max(g["worst"], record.recheck)
    parts.append(_table(
        ["SDPs", "count", "solver time (s)", "wall time (s)", "passed the re-check",
         "worst passing re-check", "statuses"],
        [[k, g["n"], f"{g['solve']:.2f}", f"{g['wall']:.2f}", g["pass"], f"{g['worst']:.2e}",
          ", ".join(sorted(g["status"]))] for k, g in groups.items()],
    ))  # fmt: skip
    parts.append(
        "\nSolver: Clarabel via cvxpy. Every solve with its status, solver and wall times and "
        "re-check is in `sdp_log.csv`; a solve whose re-check is >= 0 was not accepted (a "
        "failed bisection step, or a cutting-plane round that added constraints).\n"
    )
    parts.append(
        _table(["stage", "wall time (s)"], [[k, f"{v:.1f}"] for k, v in r.timings.items()])
    )
    return "\n".join(parts) + "\n"


def write_sdp_log(results: VerificationResults) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(
        [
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
    )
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


def results_json(results: VerificationResults) -> str:
    def number(value):
        value = float(value)
        return value if np.isfinite(value) else str(value)

    data = {
        "P": results.lyapunov_solution.P.tolist(),
        "lyapunov_residual": results.lyapunov_solution.residual,
        "printed_equation_has_pd_solution": results.printed.has_pd_solution,
        "vdot_form_eigenvalues": results.true_form.eigenvalues.tolist(),
        "certified_radius": {f: number(r.radius) for f, r in results.radii.items()},
        "cqlf_at_paper_box": {f: bool(c.certified) for f, c in results.cqlf.items()},
        "destabilizing": {f: r.destabilizing for f, r in results.radii.items()},
        "ellipsoid_bound_deg": {
            f"{s}/{f}": number(np.degrees(b.ellipsoid.bound))
            for (s, f), b in results.bounds.items()
        },
        "simulated_max_deg": {
            f"{s}/{f}": {k: number(np.degrees(v)) for k, v in b.simulated.items()}
            for (s, f), b in results.bounds.items()
        },
        "error_model_runs": {
            f"{s}/{law}/{v}/{'noise' if n else 'clean'}": _run_cell(run)
            for (s, law, v, n), run in results.runs.items()
        },
        "verdicts": [{"claim": c, "verdict": v, "evidence": e} for c, v, e in verdicts(results)],
        "timings_s": results.timings,
    }
    return json.dumps(data, indent=2)


def make_figures(results: VerificationResults, directory: Path) -> None:
    """fig_vc.png, fig_radius.png, fig_bounds.png, fig_runs.png, fig_eigenvalues.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # V_C along the PC runs
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for (scenario, variant, noisy), rep in results.decrease.items():
        if rep is None or scenario != "upper" or noisy:
            continue
        axes[0].semilogy(rep.t, np.maximum(rep.V, 1e-16), label=f"V_C, {variant}")
        if variant == "proof":
            for name in lyapunov.VDOT_TERMS:
                if np.any(rep.terms[name]):
                    axes[1].plot(rep.t, rep.terms[name], label=name, lw=0.8)
            for t0, t1, _ in rep.intervals:
                axes[0].axvspan(t0, t1, color="tab:red", alpha=0.15, lw=0)
    axes[0].set_ylabel("V_C")
    axes[0].legend()
    axes[0].set_title("PC on the error model, upper-bound model (red: V_C increasing, proof)")
    axes[1].set_ylabel("terms of V̇_C (proof)")
    axes[1].set_xlabel("t (s)")
    axes[1].set_yscale("symlog", linthresh=1e-3)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(directory / "fig_vc.png", dpi=110)
    plt.close(fig)

    # radii
    fig, ax = plt.subplots(figsize=(9, 0.5 + 0.5 * max(len(results.radii), 1)))
    names = list(results.radii)
    y = np.arange(len(names))
    ax.barh(y, [results.radii[n].radius for n in names], color="tab:green", label="certified")
    upper = [
        results.radii[n].destabilizing["radius"] if results.radii[n].destabilizing else np.nan
        for n in names
    ]
    ax.plot(upper, y, "kx", ms=9, label="destabilizing (frozen)")
    ax.axvline(1.0, color="tab:red", ls="--", label="paper's box")
    ax.set_yticks(y, [FAMILY_TITLES.get(n, n) for n in names], fontsize=8)
    ax.set_xlabel("uncertainty radius r (1 = ±30 % inertia, ±15 % kinematics)")
    ax.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3)
    fig.tight_layout()
    fig.savefig(directory / "fig_radius.png", dpi=110)
    plt.close(fig)

    # bounds
    fig, ax = plt.subplots(figsize=(10, 4))
    keys = list(results.bounds)
    x = np.arange(len(keys))
    ax.bar(
        x,
        [np.degrees(results.bounds[k].ellipsoid.bound) for k in keys],
        color="lightgray",
        label="ellipsoid bound",
    )
    markers = {"along trajectory": "o", "worst frozen": "v", "switching": "s"}
    for case, marker in markers.items():
        values = [np.degrees(results.bounds[k].simulated.get(case, np.nan)) for k in keys]
        ax.plot(x, values, marker, ls="", label=f"simulated: {case}")
    ax.set_xticks(x, [f"{s}\n{f}" for s, f in keys], fontsize=7)
    ax.set_ylabel("max ‖e‖ (deg)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(directory / "fig_bounds.png", dpi=110)
    plt.close(fig)

    # runs
    fig, axes = plt.subplots(len(SCENARIOS), 1, figsize=(9, 7), sharex=True)
    for ax, scenario in zip(np.atleast_1d(axes), SCENARIOS, strict=True):
        for law, variant in RUN_LAWS:
            run = results.runs.get((scenario, law, variant, False))
            if run is None:
                continue
            label = law + (f" ({variant})" if law == "pc" else "")
            ax.semilogy(
                run.t, np.degrees(np.linalg.norm(run.e, axis=1)) + 1e-9, lw=0.8, label=label
            )
        ax.set_ylabel(f"{scenario}\n‖e‖ (deg)")
        ax.set_ylim(1e-4, 1e2)
    np.atleast_1d(axes)[0].legend(fontsize=7, ncol=3)
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(directory / "fig_runs.png", dpi=110)
    plt.close(fig)

    # eigenvalues
    fig, ax = plt.subplots(figsize=(8, 5))
    styles = {("ctc", ""): "o", ("smc", ""): "s", ("pc", "proof"): "^", ("pc", "literal"): "x"}
    for (law, variant), marker in styles.items():
        eigs = np.concatenate(
            [
                row.eigenvalues
                for row in results.margin_rows
                if row.law == law and row.variant == variant
            ]
            or [np.zeros(0)]
        )
        ax.plot(eigs.real, eigs.imag, marker, ms=4, ls="", label=f"{law} {variant}".strip())
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel("Re λ (1/s)")
    ax.set_ylabel("Im λ (1/s)")
    ax.set_title("closed-loop eigenvalues, all trajectory points and models")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(directory / "fig_eigenvalues.png", dpi=110)
    plt.close(fig)


def write_report(
    results: VerificationResults, out: str | os.PathLike, overwrite: bool = False
) -> Path:
    """Write the report into ``out`` atomically; refuse a non-empty ``out`` unless
    ``overwrite``.

    Raises
    ------
    FileExistsError
        ``out`` exists and is not an empty directory, and ``overwrite`` is False.
    """
    out = Path(out)
    with staged_directory(out, overwrite) as staging:
        (staging / "report.md").write_text(render_markdown(results))
        (staging / "sdp_log.csv").write_text(write_sdp_log(results))
        (staging / "results.json").write_text(results_json(results))
        make_figures(results, staging)
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``rspm verify`` (for wiring into the ``rspm`` command line)."""
    parser.add_argument("--out", required=True, help="directory to write the report into")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    parser.add_argument("--quick", action="store_true", help="small sample sets (a smoke test)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every sample set")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")


def run_from_args(args: argparse.Namespace) -> int:
    """Run ``rspm verify`` from parsed arguments (see :func:`add_arguments`)."""
    out = Path(args.out)
    check_writable(out, args.overwrite)  # fail before minutes of work, not after
    config = VerifyConfig.quick() if args.quick else VerifyConfig()
    config = VerifyConfig(**{**config.__dict__, "seed": args.seed})
    start = time.perf_counter()
    results = run_verification(config, quiet=args.quiet)
    results.timings["total"] = time.perf_counter() - start
    path = write_report(results, out, overwrite=args.overwrite)
    if not args.quiet:
        print(
            f"stability-verification report: {path / 'report.md'} "
            f"({results.timings['total']:.0f} s)"
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m analysis.report --out DIR`` (the same as ``rspm verify --out DIR``)."""
    parser = argparse.ArgumentParser(prog="rspm verify", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run_from_args(args)
    except (ValueError, FileExistsError) as e:
        print(f"rspm verify: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
