"""The stability-verification report: ``rspm verify --out DIR``.

Runs the analyses of :mod:`rspm_drake.analysis.lyapunov`,
:mod:`rspm_drake.analysis.robustness` and :mod:`rspm_drake.analysis.margins` on the paper's
robot and controllers and writes ``DIR/report.md``, its PNG figures, ``DIR/sdp_log.csv``
(every SDP: solver, status, solve time, re-check) and
``DIR/results.json``. The directory is written atomically (built next to DIR, then renamed
into place) and an existing non-empty DIR is never overwritten unless ``--overwrite`` is
given.

Layer 3: ``run_verification`` returns the results, ``write_report`` writes them, ``main``
only parses arguments.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from rspm_drake.analysis import (
    cqlf,
    ellipsoid,
    error_model,
    error_simulation,
    lyapunov,
    margins,
    model_validation,
    setups,
)
from rspm_drake.io import check_writable, staged_directory
from rspm_drake.model.kinematics import singularity_measures
from rspm_drake.model.params import perturbed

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
# The report's scenarios -> the shipped Table IV scenario files they are read from.
SCENARIO_FILES = {"upper": "upper_bound", "lower": "lower_bound", "disturbance": "disturbance"}
MODEL_FILES = {"nominal": "ideal", "upper": "upper_bound", "lower": "lower_bound"}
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
# The controller (name in the scenario files) whose explicit-plant run each family bounds.
FAMILY_RUNS = {"ctc": "ctc", "smc_sector": "smc", "smc_linear": "smc", "pc": "pc"}
TUBE_LIMIT = (10.0, 300.0)  # the largest tube (deg, deg/s) ν̄ is taken over
# Every controller of the shipped Table IV files, by name (the PC twice: both delta_a).
RUN_CONTROLLERS = ("ctc", "smc", "smc_tde", "pc", "pc_literal")
PC_CONTROLLERS = ("pc", "pc_literal")


def scenario_run(key: str, controller: str, noisy: bool = True):
    """The shipped scenario ``key`` (of ``SCENARIO_FILES``, or "ideal") for ``controller``;
    with ``noisy=False`` its measurement noise is removed (to isolate the noise's effect)."""
    run = setups.paper_scenario(SCENARIO_FILES.get(key, key), controller)
    if not noisy:
        run = run.replace(noise=dataclasses.replace(run.noise, percent_of_peak=0.0))
    return run


def has_noise(key: str) -> bool:
    return scenario_run(key, "pc").noise.percent_of_peak > 0.0


@dataclass(frozen=True)
class VerifyConfig:
    """What ``rspm verify`` runs (sizes of the sample sets, searches, sweeps and runs)."""

    seed: int = 0
    n_box: int = 48
    n_trajectory: int = 24
    n_tube: int = 2
    n_random: int = 4
    families: tuple = setups.FAMILIES
    radius_max: float = 2.0
    radius_tolerance: float = 0.01
    search_radii: tuple = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)
    ellipsoid_families: tuple = setups.CONTINUOUS_FAMILIES
    ellipsoid_grid: int = 6  # decay rates α on the log grid, then a bounded refinement
    ellipsoid_refine: int = 6
    bound_scenarios: tuple = tuple(SCENARIO_FILES)
    margin_times: tuple = (3.0, 4.0, 5.0)
    margin_models: tuple = tuple(MODEL_FILES)
    margin_controllers: tuple = margins.MARGIN_CONTROLLERS
    # error-model runs and the operating set's trajectories, s (None: the scenarios' duration)
    duration_s: float | None = None
    # Runs of the full explicit model (rspm_drake.simulation.run.simulate, plant="explicit"), s
    # (None: the scenarios' duration):
    explicit_duration_s: float | None = None
    validation_scenarios: tuple = tuple(SCENARIO_FILES)  # every controller, as shipped
    # (scenario, noisy) pairs whose PC runs (both variants) get V_C along the real log
    vc_runs: tuple = (("upper", True), ("upper", False), ("ideal", False))

    @classmethod
    def quick(cls) -> VerifyConfig:
        """A small configuration for tests (seconds, not minutes)."""
        return cls(
            n_box=4,
            n_trajectory=4,
            n_tube=1,
            n_random=0,
            families=("ctc", "smc_tde"),
            radius_tolerance=0.2,
            search_radii=(1.0, 2.0),
            ellipsoid_families=("ctc",),
            ellipsoid_grid=3,
            ellipsoid_refine=0,
            bound_scenarios=("upper",),
            margin_times=(4.0,),
            margin_models=("upper",),
            margin_controllers=("ctc", "pc", "smc_tde"),
            duration_s=1.0,
            explicit_duration_s=0.2,
            validation_scenarios=("upper",),
            vc_runs=(("upper", True),),
        )


@dataclass
class VerificationResults:
    """Everything the report shows (filled by :func:`run_verification`)."""

    config: VerifyConfig
    pc_gains: lyapunov.PcGains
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
    runs: dict = field(default_factory=dict)  # (scenario, controller, noisy) -> ErrorModelRun
    decrease: dict = field(default_factory=dict)  # (scenario, controller, noisy) -> report
    tubes: dict = field(default_factory=dict)  # (scenario, family) -> (tube, fixed, in box)
    # explicit-plant runs: (scenario, controller, noisy) -> RunResult
    explicit_runs: dict = field(default_factory=dict)
    validations: list = field(default_factory=list)  # model_validation.ModelValidation
    real_decrease: dict = field(default_factory=dict)  # (scenario, controller, noisy) -> report
    estimates: dict = field(default_factory=dict)  # (scenario, controller, noisy) -> EstimateLog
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


def _real_decrease(result, estimate) -> lyapunov.DecreaseReport | None:
    """V_C along a PC run of the full explicit model (the plant's state, the law's measured
    input and the etâ it used)."""
    if len(result.t) < 3:
        return None
    scenario = result.scenario
    _, _, xddot_d = scenario.desired_trajectory().evaluate(result.t)
    return lyapunov.decrease_along_run(
        result.t,
        result.x,
        result.xdot,
        result.x_d,
        result.xdot_d,
        xddot_d,
        estimate.eta_hat,
        scenario.gains(),
        measured=result.signals.get("measured"),
    )


def run_verification(
    config: VerifyConfig | None = None, quiet: bool = False
) -> VerificationResults:
    """Run every analysis of the report on the paper's robot (nominal plant) and the
    controllers, trajectories, models, noise and disturbance of the shipped scenario files.

    BLAS runs single-threaded meanwhile: its threads only contend on these small matrices.
    """
    with threadpool_limits(limits=1):
        return _run_verification(config, quiet)


def _run_verification(config: VerifyConfig | None, quiet: bool) -> VerificationResults:
    config = config or VerifyConfig()
    baseline = setups.paper_scenario(setups.CONTROLLER_SCENARIO)
    params = baseline.robot()
    duration = baseline.duration_s if config.duration_s is None else config.duration_s
    timings = {}

    # -- Eq. (50), Eqs. (51)-(55) ------------------------------------------------------------
    start = time.perf_counter()
    gains = setups.paper_controller("pc").gains
    solution = lyapunov.check_backstepping_lyapunov(gains.backstepping, gains.upsilon)
    printed = lyapunov.analyze_printed_equation(gains.backstepping, gains.upsilon)
    true_form = lyapunov.classify_quadratic_form(gains, lyapunov.vdot_quadratic_form(gains))
    printed_form = lyapunov.classify_quadratic_form(
        gains, lyapunov.printed_vdot_quadratic_form(gains)
    )
    cross = lyapunov.printed_vdot_quadratic_form(gains)
    cross[3:, 3:] = -lyapunov._sym(2.0 * gains.P @ gains.kd)  # -2 z̄ᵀP(Kd z2 + (Kp+B²) z1)
    cross_term = lyapunov.classify_quadratic_form(gains, cross)
    kp_star = lyapunov.decoupling_kp(gains)
    decoupled = dataclasses.replace(gains, kp=kp_star)
    decoupled_form = lyapunov.classify_quadratic_form(
        decoupled, lyapunov.vdot_quadratic_form(decoupled)
    )
    timings["Eq. (50) and V_C forms"] = time.perf_counter() - start

    ops = error_model.operating_set(
        n_box=config.n_box,
        n_trajectory=config.n_trajectory,
        n_tube=config.n_tube,
        duration_s=duration,
        seed=config.seed,
    )
    results = VerificationResults(
        config=config,
        pc_gains=gains,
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
    mismatch = error_model.MismatchModel(params, ops)

    # -- (a), (b) ----------------------------------------------------------------------------
    start = time.perf_counter()
    box = mismatch.delta(error_model.uncertainty_points(1.0, config.n_random, config.seed))
    for family in config.families:
        _progress(f"verify: CQLF and radius, {family}", quiet)
        results.cqlf[family] = cqlf.common_lyapunov(error_model.error_family(family, box.delta))
        radius = cqlf.robustness_margin(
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
    inputs = {}
    for key in SCENARIO_FILES:
        pc_run = scenario_run(key, "pc")
        inputs[key] = error_simulation.trajectory_inputs(pc_run, duration, params)
        noise_cases = (True, False) if key == "upper" and has_noise(key) else (has_noise(key),)
        for noisy in noise_cases:
            for name in RUN_CONTROLLERS:
                scenario = scenario_run(key, name, noisy)
                run = error_simulation.simulate_error_model(
                    setups.ControllerSetup.from_scenario(scenario),
                    inputs[key],
                    error_simulation.scenario_noise(scenario),
                )
                results.runs[(key, name, noisy)] = run
                if name in PC_CONTROLLERS:
                    results.decrease[(key, name, noisy)] = _decrease(run, scenario.gains())
    for key in ("upper", "lower"):
        rho = np.abs(np.linalg.eigvals(np.eye(3)[None] - inputs[key].delta)).max()
        results.tde_radius_along[key] = float(rho)
    timings["error-model runs and V_C"] = time.perf_counter() - start

    # -- the full explicit model: validation of the error model, V_C on real logs --------------
    start = time.perf_counter()
    wanted = [(key, name, has_noise(key)) for key in config.validation_scenarios
              for name in RUN_CONTROLLERS]  # fmt: skip
    wanted += [(key, name, noisy) for key, noisy in config.vc_runs for name in PC_CONTROLLERS]
    for key, name, noisy in dict.fromkeys(wanted):
        _progress(f"verify: explicit-plant run {key}/{name}{'' if noisy else ' (no noise)'}", quiet)
        scenario = scenario_run(key, name, noisy)
        result = model_validation.explicit_model_run(scenario, config.explicit_duration_s)
        results.explicit_runs[(key, name, noisy)] = result
        if scenario.controller.kind == "pc":
            results.estimates[(key, name, noisy)] = model_validation.run_estimate(result)
    for key in config.validation_scenarios:
        for name in RUN_CONTROLLERS:
            scenario = scenario_run(key, name)
            result = results.explicit_runs[(key, name, has_noise(key))]
            results.validations.append(
                model_validation.validate_error_model(scenario, result=result)
            )
    for key, noisy in config.vc_runs:
        for name in PC_CONTROLLERS:
            result = results.explicit_runs[(key, name, noisy)]
            estimate = results.estimates[(key, name, noisy)]
            results.real_decrease[(key, name, noisy)] = _real_decrease(result, estimate)
    timings["explicit-plant runs: validation, V_C"] = time.perf_counter() - start

    # -- (c) ---------------------------------------------------------------------------------
    start = time.perf_counter()
    tubes: dict = {}

    def nu_over_tube(tube, key):
        rounded = (round(tube[0], 6), round(tube[1], 6))
        if rounded not in tubes:
            tube_set = error_model.operating_set(
                n_box=1, n_trajectory=2, n_tube=max(config.n_tube, 1), tube_deg=tube[0],
                tube_rate_deg=tube[1], duration_s=duration, seed=config.seed,
            )  # fmt: skip
            tubes[rounded] = error_model.MismatchModel(params, tube_set)
        nu = tubes[rounded].nu(scenario_run(key, "pc"), trajectory=0)
        return float(np.linalg.norm(nu, axis=1).max())

    box_deg = 25.0
    peak_x_deg = float(np.degrees(np.abs(inputs["upper"].x_d).max()))
    for key in config.bound_scenarios:
        pc_run = scenario_run(key, "pc")
        nu_on = nu_over_tube((0.0, 0.0), key)
        results.nu_sensitivity[key] = (nu_on, nu_over_tube((ops.tube_deg, ops.tube_rate_deg), key))
        samples = mismatch.delta(
            np.array([[pc_run.model.inertia_scale, pc_run.model.kinematic_scale]])
        )
        for family in config.ellipsoid_families:
            _progress(f"verify: ellipsoid bound, {key}, {family}", quiet)
            fam = error_model.error_family(family, samples.delta)
            unit = ellipsoid.invariant_ellipsoid(
                fam,
                1.0,
                n_grid=config.ellipsoid_grid,
                refine_evaluations=config.ellipsoid_refine,
                seed=config.seed,
            )
            # the tube must contain the error it bounds: grow it to the bounds (fixed point)
            # it stops when the tube contains the bounds, or when it would pass TUBE_LIMIT
            # (ν grows with the rate through C xdot: the fixed point need not exist)
            tube = (ops.tube_deg, ops.tube_rate_deg)
            nu_bar = nu_over_tube(tube, key)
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
                tube, nu_bar = grown, nu_over_tube(grown, key)
            scaled = unit.scaled(nu_bar)
            blocks = None
            if family in ("ctc", "smc_linear", "pc"):
                blocks = error_simulation.trajectory_blocks(family, inputs[key])
            simulated = error_simulation.simulate_bound_cases(fam, nu_bar, blocks, seed=config.seed)
            in_box = peak_x_deg + np.degrees(scaled.bound) <= box_deg
            results.bounds[(key, family)] = error_simulation.BoundComparison(
                family, key, nu_bar, scaled, simulated,
                scaled.state_bound(slice(3, 6)), bool(consistent and in_box),
            )  # fmt: skip
            results.tubes[(key, family)] = (tube, consistent, bool(in_box))
    timings["(c) invariant ellipsoids and simulations"] = time.perf_counter() - start

    # -- margins -------------------------------------------------------------------------------
    start = time.perf_counter()
    _progress("verify: margins (continuous and sampled)", quiet)
    models = {
        name: setups.paper_scenario(MODEL_FILES[name]).controller_model(params)
        for name in config.margin_models
    }
    results.margin_rows = margins.margin_study(
        params,
        models,
        error_model.scenario_trajectories()[0],
        times=config.margin_times,
        controllers=config.margin_controllers,
    )
    if results.margin_rows:
        results.multiloop_note = results.margin_rows[0].sampled.multiloop_note
    timings["margins"] = time.perf_counter() - start
    return results


def _decrease(run: error_simulation.ErrorModelRun, gains) -> lyapunov.DecreaseReport | None:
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


def _run_cell(run: error_simulation.ErrorModelRun) -> str:
    if not np.all(np.isfinite(run.e)):
        bad = int(np.argmin(np.all(np.isfinite(run.e), axis=1)))
        return f"diverged at t = {run.t[max(bad - 1, 0)]:.3f} s"
    return f"{run.max_error_deg:.3f} / {run.mean_error_deg:.3f}"


def _explicit_cell(result) -> str:
    """max / mean ‖e‖ (degrees) of an explicit-plant run, or where it stopped."""
    if result is None:
        return "—"
    if not result.stable:
        return f"unstable: {result.verdict.reason}"
    m = result.metrics
    return f"{m.max_error_deg:.3f} / {m.mean_error_deg:.3f}"


def torque_steps(result) -> tuple[float, float]:
    """(largest |tau_i(k+1) - tau_i(k)| (N·m), share of ticks with a step above 1 N·m) of a
    run: a torque that alternates from tick to tick is a sampled-data limit cycle."""
    if result is None or len(result.tau) < 2:
        return np.nan, np.nan
    steps = np.abs(np.diff(result.tau, axis=0)).max(axis=1)
    return float(steps.max()), float(np.mean(steps > 1.0))


def box_text(short: bool = False) -> str:
    """The paper's uncertainty box in words, from the scenario files (``paper_box``)."""
    inertia, kinematic = setups.paper_box()
    if short:
        return f"±{100 * inertia:g} % / ±{100 * kinematic:g} %"
    return (
        f"inertia × [{1 - inertia:.2f}, {1 + inertia:.2f}], "
        f"kinematics × [{1 - kinematic:.2f}, {1 + kinematic:.2f}]"
    )


def _vector(v, digits: int = 4) -> str:
    return str(np.round(np.asarray(v, dtype=float), digits).tolist())


def _span(eigenvalues: np.ndarray) -> str:
    return f"[{eigenvalues.min():.1f}, {eigenvalues.max():.1f}]"


def _sampled_radius(r: VerificationResults, controller: str, model: str) -> float:
    """max |z| of the sampled loops of ``controller`` with ``model`` over the margin points."""
    values = [
        row.sampled.spectral_radius
        for row in r.margin_rows
        if row.controller == controller and row.model_name == model
    ]
    return max(values) if values else np.nan


def verdicts(results: VerificationResults) -> list[tuple[str, str, str]]:
    """(claim, verdict, evidence) for each claim of the paper the analysis can speak to.

    Verdicts: "proved" (a certificate, re-checked), "proved (sampled set)" (over the sampled
    models and poses, under the stated assumptions), "supported by simulation only",
    "not supported (...)" (the evidence named goes against it), "refuted" (a
    counterexample), "not verified here"."""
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
    noisy_upper = has_noise("upper")
    lit = r.decrease.get(("upper", "pc_literal", noisy_upper))
    literal_run = r.runs.get(("upper", "pc_literal", noisy_upper))
    evidence = "the literal law leaves 2 Σ etâ_j h_j (1 - s_j(h)) in V̇_C, of either sign"
    if literal_run is not None:
        evidence += f"; with it the error model, upper-bound model: {_run_cell(literal_run)}"
    if lit is not None:
        evidence += f" (V_C increases {100 * lit.fraction_increasing:.0f} % of the time before)"
    full = r.explicit_runs.get(("upper", "pc_literal", noisy_upper))
    if full is not None:
        evidence += f"; the full explicit model: {_explicit_cell(full)}"
    real = r.real_decrease.get(("upper", "pc_literal", noisy_upper))
    if real is not None:
        evidence += f"; V_C along that real log: {real.summary()}"
    out.append(
        (
            "Eq. (55) follows from Eqs. (52)-(54) with the law as printed, "
            "delta_a = -h - etâ ⊙ s(h)",
            "refuted",
            evidence,
        )
    )
    t = r.true_form
    evidence = (
        f"even with the proof variant V̇_C = ζᵀMζ, ζ = (z1, z̄), M's eigenvalues in "
        f"{_span(t.eigenvalues)}; V_C grows at e = {_vector(t.witness_e)}, edot = "
        f"{_vector(t.witness_edot)}. It would hold with Kp = Kd B - B² + ½P⁻¹ = "
        f"{r.decoupling_kp:.1f} I (M's largest eigenvalue then "
        f"{r.decoupled_form.eigenvalues.max():.1f})"
    )
    real = r.real_decrease.get(("upper", "pc", False))
    if real is not None:
        evidence += f". On the explicit plant (upper-bound model, no noise): {real.summary()}"
    out.append(
        (
            "Assumption 1 (etȧ = 0): V̇_C < 0 with the paper's gains (Kp = Kd = 220 I, B = 10 I, "
            "Υ = 20 I)",
            "refuted",
            evidence,
        )
    )
    for family, title in (("pc", "PC (proof variant)"), ("ctc", "CTC"), ("smc_sector", "SMC")):
        if family not in r.radii:
            continue
        radius, cq = r.radii[family], r.cqlf[family]
        proved = cq.certified and radius.radius >= 1.0
        out.append(
            (
                f"{title}: the closed loop is stable for every model in the paper's "
                f"{box_text(short=True)} box (the mismatch a time-varying Δ(x))",
                "proved (sampled set)" if proved else "not proved",
                f"common quadratic Lyapunov function over {cq.n_matrices} samples at r = 1: "
                f"{'certified' if cq.certified else 'none found'} (t* = {cq.t_opt:.3g}, re-check "
                f"{cq.worst_recheck:.2g}); certified radius {radius.radius:.3f} (margin ratio "
                f"{radius.margin_ratio:.2f})",
            )
        )
    if "smc_tde" in r.radii:
        out.append(_tde_verdict(r))
    pc_bound = r.bounds.get(("disturbance", "pc"))
    if pc_bound is not None:
        verdict = (
            "proved (stated assumptions)"
            if pc_bound.tube_consistent
            else ("proved only if the error stays in the tube")
        )
        evidence = (
            f"invariant ellipsoid: ‖e‖ <= {_deg(pc_bound.ellipsoid.bound)}° in the disturbance "
            f"scenario (ν̄ = {pc_bound.nu_bar:.2f} rad/s²); the paper's argument is not a proof "
            "(Pi is never shown to be dominated)"
        )
        full = r.explicit_runs.get(("disturbance", "pc", has_noise("disturbance")))
        if full is not None:
            evidence += f"; the explicit-plant run (max / mean ‖e‖ °): {_explicit_cell(full)}"
        out.append(
            (
                "PC: bounded tracking error under bounded disturbance and fast-varying "
                "uncertainty (Assumption 2, 'gains large enough')",
                verdict,
                evidence,
            )
        )
    out.append(_disturbance_verdict(r))
    out.append(
        (
            "observer + controller stability, Eqs. (66)-(68) (RLPM)",
            "supported by simulation only",
            "no certificate here: Eq. (68) bounds V̇_T only under τ̇_e ≈ 0 and an exact model, "
            "and the paper's Eq. (69) carries the wrong sign for its own τ_e = τ_rl - τ_r (the "
            "toolkit adds τ_rl - ξ_e). The evidence is the Table V runs of `rspm reproduce` "
            "(reproduction report, '../report.md' when written by it): the RLPM on the "
            "prototype with the hysteretic ankle, nominal and upper-bound model + noise; and "
            "tests/test_ankle.py, where ξ_e converges at the rate K predicts (Eq. (65))",
        )
    )
    return [row for row in out if row is not None]


def _tde_verdict(r: VerificationResults) -> tuple[str, str, str]:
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
    if r.tde_radius_along:
        shown = ", ".join(f"{k} {v:.3f}" for k, v in r.tde_radius_along.items())
        evidence += f"; max over the phi trajectory of ρ(I - Δ(x_d(t))): {shown}"
    radii = {model: _sampled_radius(r, "smc_tde", model) for model in r.config.margin_models}
    radii = {model: rho for model, rho in radii.items() if np.isfinite(rho)}
    unstable_models = [model for model, rho in radii.items() if rho >= 1.0]
    if radii:
        shown = ", ".join(f"{model} {rho:.4f}" for model, rho in radii.items())
        evidence += (
            "; spectral radius of the sampled loop (the full law, 1 kHz zero-order hold), "
            f"largest over the margin points: {shown}"
        )
    noisy = has_noise("upper")
    full = r.explicit_runs.get(("upper", "smc_tde", noisy))
    chatter = False
    if full is not None:
        step, share = torque_steps(full)
        chatter = share > 0.1
        evidence += (
            f"; explicit-plant run, upper bound: {_explicit_cell(full)}°, torque steps up to "
            f"{step:.1f} N·m per tick on {100 * share:.0f} % of the ticks"
        )
    if unstable_models:
        verdict = "not supported (sampled-data analysis" + (" and simulation)" if chatter else ")")
    elif radius.radius < 1.0:
        verdict = "supported by simulation only"
    else:
        verdict = "proved (sampled set)"
    return ("SMC + TDE is robust to the model uncertainty of the box", verdict, evidence)


def _disturbance_verdict(r: VerificationResults) -> tuple[str, str, str] | None:
    claim = "under disturbance the PC's max error is 37.5 % below the SMC's"
    noisy = has_noise("disturbance")
    full = [r.explicit_runs.get(("disturbance", name, noisy)) for name in ("smc", "pc")]
    model = [r.runs.get(("disturbance", name, noisy)) for name in ("smc", "pc")]
    parts, change = [], None
    if all(run is not None for run in model):
        smc_max, pc_max = model[0].max_error_deg, model[1].max_error_deg
        model_change = 100.0 * (1.0 - pc_max / smc_max)
        parts.append(f"error model: PC {pc_max:.3f}° vs SMC {smc_max:.3f}° ({model_change:+.1f} %)")
        change = model_change
    if all(run is not None and run.stable for run in full):
        smc_max, pc_max = (run.metrics.max_error_deg for run in full)
        change = 100.0 * (1.0 - pc_max / smc_max)
        parts.insert(
            0, f"explicit-plant runs: PC {pc_max:.3f}° vs SMC {smc_max:.3f}° ({change:+.1f} %)"
        )
    if change is None:
        return None
    parts.append("the prototype runs of `rspm reproduce` are the test on the virtual robot")
    verdict = "supported by simulation only" if change >= 30.0 else "not supported (simulation)"
    return (claim, verdict, "; ".join(parts))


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
     "ζᵀMζ of `rspm_drake.analysis.lyapunov.vdot_quadratic_form`, derived from Eqs. (42)-(49)"],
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


def _radius_row(r: VerificationResults, family: str, radius: cqlf.RadiusResult) -> list:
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
    full = r.explicit_runs.get((scenario, FAMILY_RUNS.get(family, ""), has_noise(scenario)))
    if full is None:
        explicit = "—"
    elif not full.stable:
        explicit = "unstable"
    else:
        explicit = f"{full.metrics.max_error_deg:.3f}" + (
            "" if np.radians(full.metrics.max_error_deg) <= e.bound else " (**above**)"
        )
    return [
        scenario, FAMILY_TITLES.get(family, family), f"{comparison.nu_bar:.2f} ({on:.2f})",
        tube, _deg(e.bound), _deg(comparison.rate_bound), _num(e.alpha), f"{e.recheck:.1e}",
        sims, "yes" if below else "**NO**", explicit, "yes" if in_box else "no",
    ]  # fmt: skip


def _loop_cells(summary: margins.LoopSummary | None, sampled: bool) -> list:
    """stability, PM at ω_c, [PM check], GM low / high, disk margin, max σ(S) of one loop."""
    width = 6 if sampled else 5
    if summary is None:
        return ["—"] * width
    stability = f"{summary.spectral_radius:.5f}" if sampled else f"{summary.stability:.4g}"
    if not summary.stable:  # not asymptotically stable: margins meaningless
        state = "unstable" if summary.stability > 1e-9 else "marginal"
        return [f"{stability} ({state})", *["—"] * (width - 2), f"{summary.sensitivity_peak:.3f}"]
    loops = summary.loops
    worst = min(loops, key=lambda x: x.phase_margin)
    cells = [stability, f"{worst.phase_margin:.2f} at {worst.gain_crossover:.0f}"]
    if sampled:
        cells.append(f"{min(x.check_phase_margin for x in loops):.2f}")
    cells += [
        f"{_num(max(x.gain_margin_low for x in loops))} / "
        f"{_num(min(x.gain_margin_high for x in loops))}",
        _num(min(x.disk_margin for x in loops)),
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


def sampling_phase_loss(r: VerificationResults) -> list[list]:
    """Per controller and model: the smallest loop-at-a-time phase margin over the margin
    points, continuous and sampled, the loss, and the zero-order hold's ω_c T / 2 at the
    continuous crossover (the first-order prediction of that loss)."""
    rows = []
    keys = dict.fromkeys((row.controller, row.model_name) for row in r.margin_rows)
    for controller, model in keys:
        group = [
            row for row in r.margin_rows if (row.controller, row.model_name) == (controller, model)
        ]
        cont = [row.continuous for row in group if row.continuous is not None]
        if (
            not cont
            or not all(s.stable for s in cont)
            or not all(row.sampled.stable for row in group)
        ):
            continue
        pm_c = min(s.min_phase_margin() for s in cont)
        pm_s = min(row.sampled.min_phase_margin() for row in group)
        crossover = min(cont, key=lambda s: s.min_phase_margin()).crossover_of_min_phase_margin()
        period = setups.paper_controller(controller).period_s
        rows.append([
            controller, model, f"{pm_c:.2f}", f"{pm_s:.2f}", f"{pm_c - pm_s:.2f}",
            f"{crossover:.0f}", f"{np.degrees(crossover * period / 2.0):.2f}",
        ])  # fmt: skip
    return rows


INTRO = (
    "Paper: Ahmadi et al., Robotica 2024, Eqs. (36)-(56). Robot: the paper's (nominal plant); "
    "controllers: the laws of `rspm_drake.control.laws` with the Table III gains, periods, "
    "trajectories, model uncertainty, noise and disturbance of the shipped scenario files "
    "(`rspm_drake/scenarios/*.yaml`). Every SDP was solved with Clarabel (cvxpy) and "
    "accepted only after a numpy re-check of every LMI over the whole sample set "
    "(`sdp_log.csv`). Runs of the full explicit model use "
    '`rspm_drake.simulation.run.simulate(..., plant="explicit")`, the digital controllers of '
    "the toolkit."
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
    "|z| of the sampled one (< 1: stable). "
)


def _noise_label(noisy: bool) -> str:
    return "yes" if noisy else "no"


def _decrease_rows(reports: dict, runs: dict, cell) -> list:
    rows = []
    for (scenario, controller, noisy), rep in reports.items():
        share = "—" if rep is None else f"{100 * rep.fraction_increasing:.1f} %"
        run = runs.get((scenario, controller, noisy))
        rows.append([scenario, controller, _noise_label(noisy), cell(run), share,
                     "—" if rep is None else rep.summary()])  # fmt: skip
    return rows


def _validation_rows(r: VerificationResults) -> list:
    rows = []
    for v in r.validations:
        eta = "—"
        if v.estimate is not None:
            eta = (
                f"{v.eta_hat_difference:.3g} of {v.eta_hat_peak:.3g} (lag {v.estimate.lag}, "
                f"replay {v.estimate.replay_difference:.1e})"
            )
        full = f"{v.full_max_deg:.3f}" + ("" if v.full_stable else f" ({v.full_reason})")
        rows.append([
            v.scenario, v.controller, str(v.scales), _noise_label(v.noise), f"{v.duration_s:g}",
            full, f"{v.error_model_max_deg:.3f}", f"{v.max_difference_deg:.4f}",
            f"{v.max_error_difference_deg:.4f}", eta,
        ])  # fmt: skip
    return rows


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
        f"Corrected equation solved numerically (`control_laws.solve_backstepping_lyapunov`, "
        f"the solver behind `PcGains.P`): P = "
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
    header = ["scenario", "controller", "noise", "max / mean ‖e‖ (°)", "time V_C increases",
              "where and why"]  # fmt: skip
    parts.append("\n" + VC_REAL_TEXT + "\n")
    parts.append(_table(header, _decrease_rows(r.real_decrease, r.explicit_runs, _explicit_cell)))
    rows = []
    for key, estimate in r.estimates.items():
        if key in r.real_decrease:
            rows.append([*key[:2], _noise_label(key[2]), estimate.lag,
                         f"{estimate.replay_difference:.1e}"])  # fmt: skip
    if rows:
        parts.append("\nThe logged etâ of those runs against the law's update replayed on the "
                     "logged measured state (relative difference):\n")  # fmt: skip
        parts.append(_table(["scenario", "controller", "noise", "lag (ticks)",
                             "replay difference"], rows))  # fmt: skip
    parts.append("\n" + VC_RUNS_TEXT + "\n")
    model_rows = _decrease_rows(r.decrease, r.runs, lambda run: _run_cell(run) if run else "—")
    parts.append(_table(header, model_rows))
    parts.append("\n![V_C along the PC runs](fig_vc.png)\n")

    parts += ["## 3. Certified robustness (cvxpy + Clarabel)\n",
              ROBUSTNESS_TEXT.format(box=box_text()) + r.operating_description + ".\n"]  # fmt: skip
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
         "explicit-plant max ‖e‖ (°)", "x_d + bound in the ±25° box"],
        [_bound_row(r, s_, f, c) for (s_, f), c in r.bounds.items()],
    ))  # fmt: skip
    parts.append(
        "\nRuns of every controller of the shipped scenarios (as shipped: the upper and "
        "lower rows with their noise), max / mean ‖e‖ in degrees: the error model (1 kHz "
        "digital law, sat and s(h) nonlinear), the full explicit model, and the paper's "
        "Table IV (the prototype runs are those of `rspm reproduce`):\n"
    )
    rows = []
    for (scenario, name, noisy), run in r.runs.items():
        if noisy != has_noise(scenario):
            continue
        kind = setups.paper_controller(name).kind
        paper = PAPER_TABLE_IV.get(scenario, {}).get(kind)
        shown = "—" if paper is None or name == "pc_literal" else f"{paper[0]} / {paper[1]}"
        full = r.explicit_runs.get((scenario, name, noisy))
        step = "—" if full is None else f"{torque_steps(full)[0]:.2f}"
        rows.append([scenario, name, _run_cell(run), _explicit_cell(full), step, shown])
    parts.append(_table(["scenario", "controller", "error model", "explicit model",
                         "largest torque step per tick (N·m)", "paper (Table IV)"],
                        rows))  # fmt: skip
    parts.append(
        "\nThe error model (Δ and ν evaluated on x_d, not on x) against runs of the full "
        'explicit model (`simulate(..., plant="explicit")`: the same digital law, gains, '
        "controller model, trajectory, disturbance and noise sequence), over the samples "
        "both have; for the PC also the estimate etâ (rad/s², largest difference of the "
        "largest value):\n"
    )
    parts.append(_table(
        ["scenario", "controller", "model (inertia, kinematic scale)", "noise", "duration (s)",
         "explicit max ‖e‖ (°)", "error model max ‖e‖ (°)", "max abs(Δ‖e‖) (°)", "max ‖Δe‖ (°)",
         "etâ: max ‖Δetâ‖ of max ‖etâ‖"],
        _validation_rows(r),
    ))  # fmt: skip
    parts.append("\n![bounds vs simulation](fig_bounds.png)\n\n![runs](fig_runs.png)\n")

    parts += ["## 5. Margins of the linearized loops: continuous and sampled\n",
              MARGINS_TEXT + f"Multiloop disk margins: {r.multiloop_note}.\n"]  # fmt: skip
    loss = sampling_phase_loss(r)
    if loss:
        parts.append("Phase margin lost to the 1 kHz zero-order hold (smallest loop-at-a-time "
                     "PM over the points):\n")  # fmt: skip
        parts.append(_table(["controller", "model", "PM continuous (°)", "PM sampled (°)",
                             "loss (°)", "ω_c (rad/s)", "ω_c T/2 (°)"], loss))  # fmt: skip
        parts.append("")
    parts.append(_table(
        ["controller", "model", "t (s)", "continuous: max Re λ (1/s)", "PM (°) at ω_c (rad/s)",
         "GM low / high", "disk margin", "max σ(S)", "sampled: max abs z",
         "PM (°) at ω_c (rad/s)", "PM check (°)", "GM low / high", "disk margin", "max σ(S)"],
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
            f"{s}/{name}/{'noise' if n else 'clean'}": _run_cell(run)
            for (s, name, n), run in results.runs.items()
        },
        "explicit_model_runs": {
            f"{s}/{name}/{'noise' if n else 'clean'}": _explicit_cell(run)
            for (s, name, n), run in results.explicit_runs.items()
        },
        "error_model_validation": [
            {
                "scenario": v.scenario,
                "controller": v.controller,
                "explicit_max_deg": number(v.full_max_deg),
                "error_model_max_deg": number(v.error_model_max_deg),
                "max_error_difference_deg": number(v.max_error_difference_deg),
                "eta_hat_difference": number(v.eta_hat_difference),
                "eta_hat_peak": number(v.eta_hat_peak),
            }
            for v in results.validations
        ],
        "vc_increasing_share_real_runs": {
            f"{s}/{name}/{'noise' if n else 'clean'}": (
                None if rep is None else number(rep.fraction_increasing)
            )
            for (s, name, n), rep in results.real_decrease.items()
        },
        "margins": [
            {
                "controller": row.controller,
                "model": row.model_name,
                "t_s": row.t,
                "continuous_phase_margin_deg": (
                    None if row.continuous is None else number(row.continuous.min_phase_margin())
                ),
                "sampled_phase_margin_deg": number(row.sampled.min_phase_margin()),
                "sampled_spectral_radius": number(row.sampled.spectral_radius),
            }
            for row in results.margin_rows
        ],
        "verdicts": [{"claim": c, "verdict": v, "evidence": e} for c, v, e in verdicts(results)],
        "timings_s": results.timings,
    }
    return json.dumps(data, indent=2)


def make_figures(results: VerificationResults, directory: Path) -> None:
    """fig_vc.png, fig_radius.png, fig_bounds.png, fig_runs.png, fig_eigenvalues.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # V_C along the PC runs of the explicit model (and of the error model)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    # the upper-bound runs without noise if there, else the first real runs logged
    logged = [key for key, rep in results.real_decrease.items() if rep is not None]
    case = ("upper", False) if ("upper", "pc", False) in logged else (logged or [("", "")])[0]
    case = (case[0], case[-1])
    for key, rep in results.real_decrease.items():
        if rep is None or (key[0], key[2]) != case:
            continue
        axes[0].semilogy(rep.t, np.maximum(rep.V, 1e-16), label=f"V_C, {key[1]}")
        if key[1] == "pc":
            for name in lyapunov.VDOT_TERMS:
                if np.any(rep.terms[name]):
                    axes[1].plot(rep.t, rep.terms[name], label=name, lw=0.8)
            for t0, t1, _ in rep.intervals:
                axes[0].axvspan(t0, t1, color="tab:red", alpha=0.15, lw=0)
    axes[0].set_ylabel("V_C")
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend()
    noise = "noise" if case[1] else "no noise"
    axes[0].set_title(f"PC on the explicit model, {case[0]}, {noise} (red: V_C increasing, proof)")
    axes[1].set_ylabel("terms of V̇_C (proof)")
    axes[1].set_xlabel("t (s)")
    axes[1].set_yscale("symlog", linthresh=1e-3)
    if axes[1].get_legend_handles_labels()[0]:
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
    ax.set_xlabel(f"uncertainty radius r (1 = the paper's box: {box_text()})")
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

    # runs: error model (solid) and explicit model (dotted)
    keys = list(dict.fromkeys(key[0] for key in results.runs))
    fig, axes = plt.subplots(max(len(keys), 1), 1, figsize=(9, 7), sharex=True, squeeze=False)
    for ax, scenario in zip(axes[:, 0], keys, strict=False):
        noisy = has_noise(scenario)
        for index, name in enumerate(RUN_CONTROLLERS):
            color = f"C{index}"
            run = results.runs.get((scenario, name, noisy))
            if run is not None:
                error = np.degrees(np.linalg.norm(run.e, axis=1)) + 1e-9
                ax.semilogy(run.t, error, lw=0.8, color=color, label=name)
            full = results.explicit_runs.get((scenario, name, noisy))
            if full is not None and len(full.t):
                error = np.degrees(np.linalg.norm(full.x_d - full.x, axis=1)) + 1e-9
                ax.semilogy(full.t, error, lw=0.8, ls=":", color=color)
        ax.set_ylabel(f"{scenario}\n‖e‖ (deg)")
        ax.set_ylim(1e-4, 1e2)
    axes[0, 0].legend(
        fontsize=7, ncol=3, loc="lower right", title="solid: error model, dotted: explicit model"
    )
    axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(directory / "fig_runs.png", dpi=110)
    plt.close(fig)

    # eigenvalues: continuous (s) and sampled (z), all points and models
    fig, (ax_s, ax_z) = plt.subplots(1, 2, figsize=(12, 5))
    names = list(dict.fromkeys(row.controller for row in results.margin_rows))
    for index, name in enumerate(names):
        rows = [row for row in results.margin_rows if row.controller == name]
        cont = [row.continuous.eigenvalues for row in rows if row.continuous is not None]
        if cont:
            eigs = np.concatenate(cont)
            ax_s.plot(eigs.real, eigs.imag, "o", ms=3, ls="", color=f"C{index}", label=name)
        eigs = np.concatenate([row.sampled.eigenvalues for row in rows])
        ax_z.plot(eigs.real, eigs.imag, "o", ms=3, ls="", color=f"C{index}", label=name)
    ax_s.axvline(0.0, color="k", lw=0.8)
    ax_s.set_xscale("symlog", linthresh=1.0)
    ax_s.set_yscale("symlog", linthresh=1.0)
    ax_s.set_xlabel("Re λ (1/s)")
    ax_s.set_ylabel("Im λ (1/s)")
    ax_s.set_title("continuous loops")
    circle = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 361))
    ax_z.plot(circle.real, circle.imag, "k", lw=0.8)
    ax_z.set_aspect("equal")
    ax_z.set_xlim(-1.3, 1.3)
    ax_z.set_ylim(-1.3, 1.3)
    ax_z.set_xlabel("Re z")
    ax_z.set_ylabel("Im z")
    ax_z.set_title("sampled loops (1 kHz ZOH)")
    ax_z.legend(fontsize=8)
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
    """``rspm verify --out DIR``: the verification report."""
    parser = argparse.ArgumentParser(prog="rspm verify", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run_from_args(args)
    except (ValueError, FileExistsError) as e:
        print(f"rspm verify: error: {e}", file=sys.stderr)
        return 2
