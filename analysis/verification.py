"""The stability-verification report: ``rspm verify --out DIR``.

Runs the analyses of :mod:`rspm_drake.analysis.lyapunov`, :mod:`~rspm_drake.analysis.cqlf`,
:mod:`~rspm_drake.analysis.ellipsoid`, :mod:`~rspm_drake.analysis.error_simulation`,
:mod:`~rspm_drake.analysis.model_validation` and :mod:`~rspm_drake.analysis.margins` on the
paper's robot and controllers and writes ``DIR/report.md``, its PNG figures,
``DIR/sdp_log.csv`` (every SDP: solver, status, solve time, re-check),
``DIR/covering_log.csv`` (every covering round: cells, proved, split, depth, time) and
``DIR/results.json``. The directory is written atomically (built next to DIR, then renamed
into place) and an existing non-empty DIR is never overwritten unless ``--overwrite`` is
given.

The data flows one way: :func:`run_verification` runs the stages below into
:class:`~rspm_drake.analysis.verification_results.VerificationResults`;
:mod:`~rspm_drake.analysis.findings` judges them; :mod:`~rspm_drake.analysis.report` and
:mod:`~rspm_drake.analysis.figures` render them; :func:`write_report` writes the files;
``main`` only parses arguments.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from rspm_drake import cache
from rspm_drake.analysis import (
    continuum,
    cqlf,
    ellipsoid,
    error_model,
    error_simulation,
    figures,
    lyapunov,
    margins,
    model_validation,
    report,
    saturation,
    scenario_verification,
    setups,
)
from rspm_drake.analysis.families import family_of
from rspm_drake.analysis.verification_results import (
    PC_CONTROLLERS,
    RUN_CONTROLLERS,
    BoundResults,
    EquationResults,
    ErrorModelResults,
    ExplicitResults,
    MarginResults,
    RobustnessResults,
    TubeFit,
    VerificationResults,
    VerifyConfig,
    has_noise,
    scenario_run,
)
from rspm_drake.io import check_writable, staged_directory
from rspm_drake.model.params import RobotParams, perturbed
from rspm_drake.paper import TABLE_IV_ROWS
from rspm_drake.simulation.scenario import paper_scenario_path

__all__ = [
    "VerificationResults",
    "VerifyConfig",
    "add_arguments",
    "main",
    "run_from_args",
    "run_verification",
    "write_report",
]

TUBE_LIMIT = (10.0, 300.0)  # the largest tube (deg, deg/s) ν̄ is taken over
SAMPLED_BOX_DEG = 25.0  # half-width of the orientation box Δ is sampled in (operating_set)


def _progress(message: str, quiet: bool) -> None:
    if not quiet:
        print(message, file=sys.stderr, flush=True)


def symmetric_part(matrix: np.ndarray) -> np.ndarray:
    """(M + Mᵀ) / 2."""
    return 0.5 * (matrix + matrix.T)


# -- Eq. (50) and the forms of V̇_C -------------------------------------------------------------
def analyse_equations() -> EquationResults:
    """Eq. (50) corrected and as printed, and the quadratic forms of Eqs. (51)-(55), for the
    PC's gains of the shipped scenarios."""
    gains = setups.paper_controller("pc").gains
    cross = lyapunov.printed_vdot_quadratic_form(gains)
    # -2 z̄ᵀP(Kd z2 + (Kp + B²) z1) alone: Eq. (55) without -2hᵀh - z̄ᵀΥz̄
    cross[3:, 3:] = -symmetric_part(2.0 * gains.P @ gains.kd)
    kp_star = lyapunov.decoupling_kp(gains)
    decoupled = dataclasses.replace(gains, kp=kp_star)
    return EquationResults(
        pc_gains=gains,
        lyapunov_solution=lyapunov.check_backstepping_lyapunov(gains.backstepping, gains.upsilon),
        printed=lyapunov.analyze_printed_equation(gains.backstepping, gains.upsilon),
        true_form=lyapunov.classify_quadratic_form(gains, lyapunov.vdot_quadratic_form(gains)),
        printed_form=lyapunov.classify_quadratic_form(
            gains, lyapunov.printed_vdot_quadratic_form(gains)
        ),
        cross_term_form=lyapunov.classify_quadratic_form(gains, cross),
        decoupling_kp=float(kp_star[0, 0]),
        decoupled_form=lyapunov.classify_quadratic_form(
            decoupled, lyapunov.vdot_quadratic_form(decoupled)
        ),
    )


# -- (a) CQLF at r = 1, (b) certified radius ------------------------------------------------------
def analyse_robustness(
    config: VerifyConfig,
    params: RobotParams,
    mismatch: error_model.MismatchModel,
    description: str,
    quiet: bool,
) -> RobustnessResults:
    """(a) a CQLF over the paper's box and (b) the certified radius of each family.

    Parameters
    ----------
    config : VerifyConfig
        ``families``, ``n_random``, ``seed`` and the radius search (``radius_max``,
        ``radius_tolerance``, ``search_radii``).
    params : RobotParams
        The plant's robot (the destabilizing models' conditioning is taken about it).
    mismatch : MismatchModel
        The plant's H at the operating set.
    description : str
        The operating set in words (``OperatingSet.description``), recorded.
    quiet : bool
        No progress messages on stderr.
    """
    box = mismatch.delta(error_model.uncertainty_points(1.0, config.n_random, config.seed))
    common, radii, conditioning = {}, {}, {}
    for family in config.families:
        _progress(f"verify: CQLF and radius, {family}", quiet)
        common[family] = cqlf.common_lyapunov(error_model.error_family(family, box.delta))
        radius = cqlf.robustness_margin(
            family,
            mismatch,
            r_max=config.radius_max,
            tolerance=config.radius_tolerance,
            search_radii=config.search_radii,
            n_random=config.n_random,
            seed=config.seed,
        )
        radii[family] = radius
        if radius.destabilizing is not None:
            conditioning[family] = cqlf.destabilizing_conditioning(params, radius)
    return RobustnessResults(description, common, radii, conditioning)


# -- the error model along the trajectories ------------------------------------------------------
def _decrease(run: error_simulation.ErrorModelRun, gains) -> lyapunov.DecreaseReport | None:
    """V_C along an error-model PC run, up to where it diverged (None: too short)."""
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


def run_error_model(duration_s: float, params: RobotParams) -> ErrorModelResults:
    """Every controller of every Table IV scenario on the error model (the upper-bound one
    also without its noise), and V_C along the PC runs."""
    inputs, runs, decrease = {}, {}, {}
    for key in TABLE_IV_ROWS:
        inputs[key] = error_simulation.trajectory_inputs(
            scenario_run(key, "pc"), duration_s, params
        )
        noise_cases = (
            (True, False) if key == "upper_bound" and has_noise(key) else (has_noise(key),)
        )
        for noisy in noise_cases:
            for name in RUN_CONTROLLERS:
                scenario = scenario_run(key, name, noisy)
                run = error_simulation.simulate_error_model(
                    setups.ControllerSetup.from_scenario(scenario),
                    inputs[key],
                    error_simulation.scenario_noise(scenario),
                )
                runs[(key, name, noisy)] = run
                if name in PC_CONTROLLERS:
                    decrease[(key, name, noisy)] = _decrease(run, scenario.gains())
    tde_radius_along = {}
    for key in setups.BOX_SCENARIOS:
        contraction = np.eye(3)[None] - inputs[key].delta
        tde_radius_along[key] = float(np.abs(np.linalg.eigvals(contraction)).max())
    return ErrorModelResults(inputs, runs, decrease, tde_radius_along)


# -- the full explicit model ----------------------------------------------------------------------
def _real_decrease(result, estimate) -> lyapunov.DecreaseReport | None:
    """V_C along a PC run of the full explicit model (the plant's state, the law's measured
    input and the etâ it used); None for a run shorter than 3 samples."""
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


def run_explicit_model(config: VerifyConfig, quiet: bool) -> ExplicitResults:
    """Runs of the full explicit model: every controller of the ``validation_scenarios`` (to
    validate the error model) and the PC runs of ``vc_runs`` (V_C on real logs)."""
    wanted = [(key, name, has_noise(key)) for key in config.validation_scenarios
              for name in RUN_CONTROLLERS]  # fmt: skip
    wanted += [(key, name, noisy) for key, noisy in config.vc_runs for name in PC_CONTROLLERS]
    runs, estimates = {}, {}
    for key, name, noisy in dict.fromkeys(wanted):
        _progress(f"verify: explicit-plant run {key}/{name}{'' if noisy else ' (no noise)'}", quiet)
        scenario = scenario_run(key, name, noisy)
        result = model_validation.explicit_model_run(scenario, config.explicit_duration_s)
        runs[(key, name, noisy)] = result
        if scenario.controller.kind == "pc":
            estimates[(key, name, noisy)] = model_validation.run_estimate(result)
    validations = [
        model_validation.validate_error_model(
            scenario_run(key, name), result=runs[(key, name, has_noise(key))]
        )
        for key in config.validation_scenarios
        for name in RUN_CONTROLLERS
    ]
    decrease = {
        (key, name, noisy): _real_decrease(runs[(key, name, noisy)], estimates[(key, name, noisy)])
        for key, noisy in config.vc_runs
        for name in PC_CONTROLLERS
    }
    return ExplicitResults(runs, estimates, validations, decrease)


# -- (c) invariant ellipsoids against simulation --------------------------------------------------
class TubeInputs:
    """max ‖ν‖ over tubes about the trajectory, one mismatch model per tube (cached)."""

    def __init__(self, config: VerifyConfig, params: RobotParams, duration_s: float):
        self.config, self.params, self.duration_s = config, params, duration_s
        self.models: dict = {}

    def nu_bar(self, tube: tuple[float, float], key: str) -> float:
        """max ‖ν‖ (rad/s²) of scenario ``key``'s PC run over the tube (±deg, ±deg/s)."""
        rounded = (round(tube[0], 6), round(tube[1], 6))
        if rounded not in self.models:
            tube_set = error_model.operating_set(
                n_box=1, n_trajectory=2, n_tube=max(self.config.n_tube, 1), tube_deg=tube[0],
                tube_rate_deg=tube[1], duration_s=self.duration_s, seed=self.config.seed,
            )  # fmt: skip
            self.models[rounded] = error_model.MismatchModel(self.params, tube_set)
        nu = self.models[rounded].nu(scenario_run(key, "pc"), trajectory=0)
        return float(np.linalg.norm(nu, axis=1).max())


def grow_tube(unit: ellipsoid.EllipsoidResult, tube: tuple, key: str, tubes: TubeInputs):
    """The tube must contain the error it bounds: grow it to the bounds (a fixed point, as
    the bound scales linearly in ν̄). It stops when the tube contains the bounds, or when it
    would pass ``TUBE_LIMIT`` (ν grows with the rate through C xdot: the fixed point need not
    exist). Returns (tube, ν̄ over it, whether it contains the bounds).

    Parameters
    ----------
    unit : EllipsoidResult
        The ellipsoid at ν̄ = 1 (its bounds on e and edot scale with ν̄).
    tube : tuple of float
        The first tube, (±deg, ±deg/s).
    key : str
        The scenario file (e.g. "upper_bound") whose PC run's ν is bounded.
    tubes : TubeInputs
        ν̄ over a tube.
    """
    nu_bar = tubes.nu_bar(tube, key)
    for _ in range(6):
        e_deg = float(np.degrees(unit.bound * nu_bar))
        v_deg = float(np.degrees(unit.state_bound(slice(3, 6)) * nu_bar))
        if e_deg <= tube[0] and v_deg <= tube[1]:
            return tube, nu_bar, True
        grown = (
            min(max(tube[0], 1.05 * e_deg), TUBE_LIMIT[0]),
            min(max(tube[1], 1.05 * v_deg), TUBE_LIMIT[1]),
        )
        if grown == tube:  # at the limit: the bound outgrows every allowed tube
            break
        tube, nu_bar = grown, tubes.nu_bar(grown, key)
    return tube, nu_bar, False


@dataclass(frozen=True)
class BoundContext:
    """What every bound of stage (c) shares."""

    config: VerifyConfig
    inputs: dict  # scenario key -> error_simulation.TrajectoryInputs
    tubes: TubeInputs
    initial_tube: tuple[float, float]  # the operating set's tube, (±deg, ±deg/s)
    peak_x_deg: float  # largest |x_d| of the trajectory, deg


def bound_of_family(
    family: str,
    key: str,
    samples: error_model.MismatchSamples,
    context: BoundContext,
) -> tuple[error_simulation.BoundComparison, TubeFit]:
    """(c) for one family in scenario ``key``'s model: the invariant ellipsoid for ‖ν‖ <= ν̄
    over the tube grown to contain it, and the simulations of the same uncertain system.

    Parameters
    ----------
    family : str
        The family's name.
    key : str
        The scenario file (a ``bound_scenarios`` entry) whose model and PC run are bounded.
    samples : MismatchSamples
        Δ at the operating set for that model.
    context : BoundContext
        The configuration, inputs along the trajectories, tubes and the first tube.
    """
    config = context.config
    errors = error_model.error_family(family, samples.delta)
    unit = ellipsoid.invariant_ellipsoid(
        errors,
        1.0,
        n_grid=config.ellipsoid_grid,
        refine_evaluations=config.ellipsoid_refine,
        seed=config.seed,
    )
    tube, nu_bar, consistent = grow_tube(unit, context.initial_tube, key, context.tubes)
    scaled = unit.scaled(nu_bar)
    blocks = None
    if family_of(family).along_trajectory:
        blocks = error_simulation.trajectory_blocks(family, context.inputs[key])
    simulated = error_simulation.simulate_bound_cases(errors, nu_bar, blocks, seed=config.seed)
    in_box = bool(context.peak_x_deg + np.degrees(scaled.bound) <= SAMPLED_BOX_DEG)
    comparison = error_simulation.BoundComparison(
        family, key, nu_bar, scaled, simulated,
        scaled.state_bound(slice(3, 6)), bool(consistent and in_box),
    )  # fmt: skip
    return comparison, TubeFit(tube[0], tube[1], consistent, in_box)


def analyse_bounds(
    config: VerifyConfig,
    ops: error_model.OperatingSet,
    mismatch: error_model.MismatchModel,
    inputs: dict,
    tubes: TubeInputs,
    quiet: bool,
) -> BoundResults:
    """(c) the invariant-ellipsoid bound of each family in each ``bound_scenarios`` model,
    against simulations of the same uncertain linear system.

    Parameters
    ----------
    config : VerifyConfig
        ``bound_scenarios``, ``ellipsoid_families``, the ellipsoid's sweep and the seed.
    ops : OperatingSet
        Its tube (``tube_deg``, ``tube_rate_deg``) is the first tube.
    mismatch : MismatchModel
        The plant's H at the operating set.
    inputs : dict
        Scenario key -> TrajectoryInputs (:func:`run_error_model`'s), "upper_bound"
        among them (its x_d's peak is checked against the sampled box).
    tubes : TubeInputs
        ν̄ over a tube.
    quiet : bool
        No progress messages on stderr.
    """
    initial_tube = (ops.tube_deg, ops.tube_rate_deg)
    peak_x_deg = float(np.degrees(np.abs(inputs["upper_bound"].x_d).max()))
    context = BoundContext(config, inputs, tubes, initial_tube, peak_x_deg)
    comparisons, nu_sensitivity, fits = {}, {}, {}
    for key in config.bound_scenarios:
        model = scenario_run(key, "pc").model
        nu_sensitivity[key] = (tubes.nu_bar((0.0, 0.0), key), tubes.nu_bar(initial_tube, key))
        samples = mismatch.delta(np.array([[model.inertia_scale, model.kinematic_scale]]))
        for family in config.ellipsoid_families:
            _progress(f"verify: ellipsoid bound, {key}, {family}", quiet)
            comparisons[(key, family)], fits[(key, family)] = bound_of_family(
                family, key, samples, context
            )
    return BoundResults(comparisons, nu_sensitivity, fits)


# -- margins --------------------------------------------------------------------------------------
def corner_name(scales: tuple[float, float]) -> str:
    """The report's name of the box corner (inertia_scale, kinematic_scale) = ``scales``."""
    return f"corner ({scales[0]:g}, {scales[1]:g})"


def analyse_margins(config: VerifyConfig, params: RobotParams, quiet: bool) -> MarginResults:
    """Continuous and sampled margins (loop at a time and multiloop) of each controller with
    each ``margin_models`` model and, with ``margin_corners``, at the corners of the paper's
    box that are not among those models (the ``corner_controllers`` there).

    Parameters
    ----------
    config : VerifyConfig
        ``margin_models``, ``margin_times``, ``margin_controllers``, ``margin_corners`` and
        ``corner_controllers``.
    params : RobotParams
        The plant's robot; the models are taken about it.
    quiet : bool
        No progress message on stderr.
    """
    _progress("verify: margins (continuous and sampled)", quiet)
    files = {name: setups.paper_scenario(name) for name in config.margin_models}
    models = {name: scenario.controller_model(params) for name, scenario in files.items()}
    scales = {
        name: (scenario.model.inertia_scale, scenario.model.kinematic_scale)
        for name, scenario in files.items()
    }
    corners, corner_models = [], {}
    for corner in margins.box_corners(setups.paper_box()) if config.margin_corners else []:
        name = next(
            (n for n, s in scales.items() if np.allclose(s, corner, rtol=0.0, atol=1e-12)), None
        )
        if name is None:
            name = corner_name(corner)
            corner_models[name] = perturbed(params, *corner)
        corners.append(name)

    def study(chosen: dict, controllers: tuple) -> list:
        return margins.margin_study(
            params,
            chosen,
            error_model.scenario_trajectories()[0],
            times=config.margin_times,
            controllers=controllers,
        )

    note = margins.MULTILOOP_METHOD if margins.slycot_importable() else margins.SLYCOT_MISSING
    corner_controllers = config.corner_controllers or config.margin_controllers
    return MarginResults(
        study(models, config.margin_controllers),
        note,
        study(corner_models, corner_controllers),
        tuple(corners),
    )


# -- all stages -----------------------------------------------------------------------------------
def run_verification(
    config: VerifyConfig | None = None, quiet: bool = False
) -> VerificationResults:
    """Run every analysis of the report on the paper's robot (nominal plant) and the
    controllers, trajectories, models, noise and disturbance of the shipped scenario files.

    BLAS runs single-threaded meanwhile: its threads only contend on these small matrices.

    Parameters
    ----------
    config : VerifyConfig, optional
        Sample sets, searches and runs (default: the full report's).
    quiet : bool
        No progress messages on stderr.
    """
    with threadpool_limits(limits=1):
        return _run_stages(config or VerifyConfig(), quiet)


# The second tube's families covered on the second core beside the sampled stages, the rest
# after them on this one: a split that balances the two processes (measured on a 2-core
# machine: the second core's coverings 462 s against 612 s on this one before the split).
SECOND_TUBE_ON_WORKER = ("smc_sector",)


def _run_stages(config: VerifyConfig, quiet: bool) -> VerificationResults:
    baseline = setups.paper_scenario(setups.CONTROLLER_SCENARIO)
    params = baseline.robot()
    duration = baseline.duration_s if config.duration_s is None else config.duration_s
    timings = {}

    def timed(label: str, stage, *args):
        start = time.perf_counter()
        result = stage(*args)
        timings[label] = time.perf_counter() - start
        return result

    equations = timed("Eq. (50) and V_C forms", analyse_equations)
    ops = error_model.operating_set(
        n_box=config.n_box,
        n_trajectory=config.n_trajectory,
        n_tube=config.n_tube,
        duration_s=duration,
        seed=config.seed,
    )
    with ProcessPoolExecutor(1, mp_context=_worker_context()) as pool:
        # (d)'s coverings need nothing of the sampled stages: on the second core meanwhile
        coverings = None
        if config.continuum is not None:
            # the first tube, the boxes, the radii there and a share of the second tube; the
            # rest of the second tube here after the sampled stages
            coverings = pool.submit(
                continuum.cover_regions_limited, params, ops.tube_deg, config.continuum, quiet,
                parts=({"tubes": (0,)}, {"tubes": (1,), "families": SECOND_TUBE_ON_WORKER,
                                         "boxes": False, "radii": False}),
            )  # fmt: skip
        mismatch = error_model.MismatchModel(params, ops)
        robustness = timed(
            "(a) CQLF at r = 1 and (b) radii",
            analyse_robustness, config, params, mismatch, ops.description, quiet,
        )  # fmt: skip
        model_runs = timed("error-model runs and V_C", run_error_model, duration, params)
        explicit = timed("explicit-plant runs: validation, V_C", run_explicit_model, config, quiet)
        tubes = TubeInputs(config, params, duration)
        bounds = timed(
            "(c) invariant ellipsoids and simulations",
            analyse_bounds, config, ops, mismatch, model_runs.inputs, tubes, quiet,
        )  # fmt: skip
        margin_results = timed("margins", analyse_margins, config, params, quiet)
        saturation_results = None
        if config.saturation is not None:
            saturation_results = timed(
                "saturation: regions, runs from the boundary, largest speed",
                saturation.analyse_saturation, params, config.saturation,
                None if quiet else functools.partial(_progress, quiet=False),
            )  # fmt: skip
        continuum_results = None
        if coverings is not None:
            start = time.perf_counter()
            here_families = tuple(
                f for f in config.continuum.tube_families if f not in SECOND_TUBE_ON_WORKER
            )
            here = continuum.cover_regions(
                params, ops.tube_deg, config.continuum, quiet, tubes=(1,), boxes=False,
                radii=False, families=here_families,
            )  # fmt: skip
            timings["(d) coverings of the second tube"] = time.perf_counter() - start
            start = time.perf_counter()
            checks = continuum.check_ellipsoids(
                params, ellipsoid_checks(bounds), config.continuum, quiet
            )
            timings["(d) ellipsoid re-checks on the continuum"] = time.perf_counter() - start
            start = time.perf_counter()
            worker = coverings.result()
            timings["(d) waiting for the second core"] = time.perf_counter() - start
            timings["(d) coverings on the second core (beside the stages above)"] = worker.time_s
            continuum_results = continuum.ContinuumResults(
                continuum.merged(worker, here), checks, continuum.METHOD
            )
    return VerificationResults(
        config,
        equations,
        robustness,
        model_runs,
        explicit,
        bounds,
        margin_results,
        timings,
        continuum=continuum_results,
        saturation=saturation_results,
    )


def _worker_context():
    """fork where the platform has it (no re-import of the caller's __main__, which a script
    without a main guard would re-run under spawn); spawn elsewhere."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def ellipsoid_checks(bounds: BoundResults) -> list[continuum.EllipsoidCheck]:
    """The sampled ellipsoids of (c) with their scenario's trajectory, tube and model."""
    checks = []
    for (key, family), comparison in bounds.comparisons.items():
        run = scenario_run(key, "pc")
        checks.append(
            continuum.EllipsoidCheck(
                key,
                family,
                error_model.trajectory_label(run.desired_trajectory()),
                bounds.tubes[(key, family)].half_width_deg,
                run.model.inertia_scale,
                run.model.kinematic_scale,
                comparison.ellipsoid,
            )
        )
    return checks


# -- files and command line -----------------------------------------------------------------------
def write_report(
    results: VerificationResults, out: str | os.PathLike, overwrite: bool = False
) -> Path:
    """Write report.md, sdp_log.csv, results.json and the figures into ``out`` atomically;
    refuse a non-empty ``out`` unless ``overwrite``.

    Parameters
    ----------
    results : VerificationResults
        What :func:`run_verification` returned.
    out : path
        The directory to write.
    overwrite : bool
        Replace a non-empty ``out``.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    FileExistsError
        ``out`` exists and is not an empty directory, and ``overwrite`` is False.
    """
    out = Path(out)
    with staged_directory(out, overwrite) as staging:
        (staging / "report.md").write_text(report.render_markdown(results))
        (staging / "sdp_log.csv").write_text(report.sdp_log_csv(results))
        (staging / "covering_log.csv").write_text(report.covering_log_csv(results))
        (staging / "results.json").write_text(report.results_json(results))
        figures.make_figures(results, staging)
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``rspm verify`` (for wiring into the ``rspm`` command line)."""
    parser.add_argument("--out", required=True, help="directory to write the report into")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    parser.add_argument(
        "--quick", action="store_true",
        help="the sampled analyses only: no covering of the continuum, no saturation speed "
        "search (<= 3 min)",
    )  # fmt: skip
    parser.add_argument(
        "--smoke", action="store_true", help="small sample sets and one covering (a smoke test)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of every sample set")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")
    mine = parser.add_argument_group(
        "your own controllers, robot and uncertainty (any of these: the sampled certificates "
        "of every controller of the scenario on the robot and the set, in place of the "
        "paper's report)"
    )
    mine.add_argument(
        "--scenario", metavar="SCENARIO.yaml",
        help="controllers (any registered law or plug-in) and trajectory; default: the "
        "shipped Table IV baseline (ideal)",
    )  # fmt: skip
    mine.add_argument("--robot", metavar="ROBOT.yaml", help="default: the scenario's robot")
    mine.add_argument(
        "--uncertainty", metavar="FILE.yaml",
        help="the uncertainty set; default: the Table IV box per parameter "
        "(rspm_drake/uncertainty/table_iv_box.yaml)",
    )  # fmt: skip


def run_from_args(args: argparse.Namespace) -> int:
    """Run ``rspm verify`` from parsed arguments (see :func:`add_arguments`)."""
    out = Path(args.out)
    check_writable(out, args.overwrite)  # fail before minutes of work, not after
    if any(getattr(args, name, None) for name in ("scenario", "robot", "uncertainty")):
        return _verify_scenario_from_args(args, out)
    config = VerifyConfig.quick() if args.smoke else VerifyConfig()
    if args.quick:
        config = dataclasses.replace(
            config, continuum=None, saturation=saturation.SaturationConfig.brief()
        )
    config = dataclasses.replace(config, seed=args.seed)
    start = time.perf_counter()
    path, reused = cached_report(config, out, args.overwrite, args.quiet)
    if not args.quiet:
        how = "reused from the result cache, " if reused else ""
        print(
            f"stability-verification report: {path / 'report.md'} "
            f"({how}{time.perf_counter() - start:.0f} s)"
        )
    return 0


def cached_report(config: VerifyConfig, out: Path, overwrite: bool, quiet: bool
                  ) -> tuple[Path, bool]:  # fmt: skip
    """The verification report of ``config`` into ``out``: restored whole from the result
    cache (:mod:`rspm_drake.cache`, keyed by this code and ``config``, so never trusted
    across a change of either) when it made this report before, else computed, written and
    stored.

    Parameters
    ----------
    config : VerifyConfig
        What runs (its repr is part of the key).
    out : Path
        The report folder.
    overwrite : bool
        Replace an existing ``out``.
    quiet : bool
        No progress messages on stderr.

    Returns
    -------
    tuple of (Path, bool)
        The report folder, and whether it was reused.
    """
    key = cache.entry_key("verify", repr(config))
    if cache.restore("verify", key, out):
        return out, True
    start = time.perf_counter()
    results = run_verification(config, quiet=quiet)
    results.timings["total"] = time.perf_counter() - start
    path = write_report(results, out, overwrite=overwrite)
    cache.store("verify", key, path)
    return path, False


def _verify_scenario_from_args(args: argparse.Namespace, out: Path) -> int:
    config = (
        scenario_verification.ScenarioVerifyConfig.quick()
        if args.smoke
        else scenario_verification.ScenarioVerifyConfig()
    )
    config = dataclasses.replace(config, seed=args.seed)
    scenario = args.scenario or paper_scenario_path(setups.CONTROLLER_SCENARIO)
    result = scenario_verification.verify_scenario(
        scenario, robot_file=args.robot, uncertainty_file=args.uncertainty, config=config,
        quiet=args.quiet,
    )  # fmt: skip
    path = scenario_verification.write_report(result, out, overwrite=args.overwrite)
    if not args.quiet:
        print(f"stability-verification report: {path / 'report.md'} ({result.time_s:.0f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``rspm verify --out DIR``: the verification report (0 on success, 2 on bad input)."""
    parser = argparse.ArgumentParser(prog="rspm verify", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run_from_args(args)
    except (ValueError, FileExistsError) as e:
        print(f"rspm verify: error: {e}", file=sys.stderr)
        return 2
