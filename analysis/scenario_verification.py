"""A lab's own controllers, robot and uncertainty, certified: ``rspm verify --scenario FILE
[--robot ROBOT.yaml] [--uncertainty FILE.yaml] --out DIR``.

Every controller of the scenario file (a registered law or a plug-in, with the file's gains
and period) gets the families its law's structure gives (:mod:`.families`); each family gets

- (a) a common quadratic Lyapunov function at the uncertainty set itself (r = 1), and
- (b) the largest radius r whose scaled set is certified, with the smallest frozen
  destabilizing radius found over the scaled set's vertices (``cqlf.robustness_margin``),
- (b') for a continuous-time family, the invariant-ellipsoid bound on ‖e‖ per unit bound ν̄
  of the mismatch input (``ellipsoid.invariant_ellipsoid``: ‖e(t)‖ <= G ν̄ from ξ(0) = 0)
  over the same samples of the set scaled to min(1, certified r),

and, on the continuum, (d) a common quadratic Lyapunov function of each controller's primary
family over every orientation of a tube about the scenario's trajectory and every model of
the set's uniform slice (one inertia and one kinematic factor), or of the set itself where
it has no uniform slice (every angle a cell coordinate, every body's inertia at its
vertices): the covering of ``continuum.cover_tube``, branch and bound on rigorous enclosures
of Δ (a set with a uniform slice is itself sampled only, above), and every controller (any
law with a tick, whatever its structure) gets (c) the stability
and the disk margins of its sampled-data loop linearized at points of the scenario's
trajectory (``margins.margin_study``), with the nominal controller model and the set's two
extreme vertices (every factor at its high, every factor at its low end), and every
controller whose primary family is linear gets (e) its region of attraction under the motors'
torque limit with the patient resisting, checked by closed-loop runs from its boundary
(:mod:`.saturation`, sampled states: the sector LMIs need a static linear feedback),

on the robot of ``--robot`` (default: the scenario's own robot) and the set of
``--uncertainty`` (default: the Table IV box per parameter, ``model.uncertainty``), and on
the set's uniform slice for comparison with the paper's certificates where the set has one.
A controller whose structure no family covers gets a "not supported" row with the reason.

Which set a verdict covers, exactly: Δ = H⁻¹Ĥ at the seeded orientations of the ±25° box
that the robot reaches (the unreachable ones are named and left out: no certificate is about
them) and along a tube about the scenario's trajectory, for the controller models at the
set's certificate points: exact in the inertia factors (their box's vertices: Δ is affine in
them), sampled in the kinematic angles and the orientation. So "proved (sampled set)" is
proved for those samples, not on the continuum. Every SDP is re-checked in numpy over its
whole sample set.

The data flows one way: :func:`verify_scenario` computes a :class:`ScenarioVerification`,
:func:`findings` judges it, :func:`render_markdown` writes it, :func:`write_report` stores
``report.md`` and ``results.json`` atomically.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from rspm_drake.analysis import continuum, cqlf, ellipsoid, error_model, margins, saturation
from rspm_drake.analysis.covering import CoveringResult
from rspm_drake.analysis.enclosure import MismatchBox
from rspm_drake.analysis.families import (
    DELAY,
    LINEAR,
    Family,
    UnsupportedController,
    families_of,
)
from rspm_drake.analysis.setups import ControllerSetup
from rspm_drake.errors import ParameterError
from rspm_drake.io import staged_directory
from rspm_drake.model.params import RobotParams
from rspm_drake.model.trajectory import SmoothSinusoid
from rspm_drake.model.uncertainty import (
    TABLE_IV_BOX,
    UncertaintySet,
    load_uncertainty,
    model_at,
)
from rspm_drake.simulation.scenario import Scenario, load_scenario_file
from rspm_drake.tables import MISSING, format_number, markdown_table
from rspm_drake.verdicts import (
    NOT_PROVED,
    NOT_SUPPORTED,
    PROVED_CONTINUUM,
    PROVED_SAMPLED,
    REFUTED,
    Finding,
)

__all__ = [
    "ContinuumFinding",
    "EllipsoidFinding",
    "FamilyCertificate",
    "MarginFinding",
    "SaturationFinding",
    "ScenarioFinding",
    "ScenarioVerification",
    "ScenarioVerifyConfig",
    "continuum_findings",
    "ellipsoid_findings",
    "findings",
    "margin_findings",
    "render_markdown",
    "saturation_findings",
    "verify_scenario",
    "write_report",
]


DEFAULT_CONTINUUM = continuum.ContinuumConfig()
DEFAULT_SATURATION = saturation.SaturationConfig.brief()


@dataclass(frozen=True)
class ScenarioVerifyConfig:
    """The sample sets and searches of the verification of a scenario's controllers."""

    n_box: int = 48  # orientations drawn in the box
    box_deg: float = 25.0  # half-width of that box, deg
    n_trajectory: int = 24  # points of the trajectory, each with n_tube tube samples
    n_tube: int = 2
    tube_deg: float = 3.0
    n_random: int = 4  # random kinematic samples of the set (beside its vertices, nominal)
    seed: int = 0
    radius_max: float = 2.0
    radius_tolerance: float = 0.01
    search_radii: tuple = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
    ellipsoid_grid: int = 4  # (b'): decay rates on the log grid, then a bounded refinement
    ellipsoid_refine: int = 3
    margin_times: tuple = (3.0, 4.0, 5.0)  # s on the trajectory (those within its duration)
    # (d): the covering's time budget per family, s (0: no covering), and its settings
    continuum_budget_s: float = 60.0
    continuum: continuum.ContinuumConfig = DEFAULT_CONTINUUM
    # (e): the saturation analysis (None: not run)
    saturation: saturation.SaturationConfig | None = DEFAULT_SATURATION

    @classmethod
    def quick(cls) -> ScenarioVerifyConfig:
        """Small sample sets and coarse searches (a smoke test)."""
        return cls(n_box=8, n_trajectory=4, n_tube=1, n_random=1, radius_tolerance=0.05,
                   search_radii=(0.5, 1.0, 2.0), margin_times=(3.0,), ellipsoid_grid=3,
                   ellipsoid_refine=0,
                   continuum_budget_s=5.0, continuum=continuum.ContinuumConfig(max_depth=1),
                   saturation=saturation.SaturationConfig.quick())  # fmt: skip


@dataclass(frozen=True)
class FamilyCertificate:
    """The certificates of one family on the set and on its uniform slice.

    ``common``: (a) at r = 1 on the set; ``radius``: (b) on the set; ``uniform_common``,
    ``uniform_radius``: the same on the uniform slice (None when the set has none);
    ``ellipsoid``: (b') over the set scaled to ``ellipsoid_radius`` for ν̄ = 1 rad/s² (None
    for a discrete-time family or a certified radius of 0).
    """

    family: Family
    common: cqlf.CqlfResult
    radius: cqlf.RadiusResult
    uniform_common: cqlf.CqlfResult | None
    uniform_radius: cqlf.RadiusResult | None
    conditioning: dict | None  # singularity measures of the counterexample's model at its pose
    ellipsoid: ellipsoid.EllipsoidResult | None = None
    ellipsoid_radius: float = 0.0


@dataclass(frozen=True)
class ScenarioVerification:
    """What the verification of a scenario's controllers computed.

    Attributes
    ----------
    scenario_file, robot_file : str
        The inputs ("" for the paper's robot).
    uncertainty : UncertaintySet
    operating : str
        The orientation samples in words.
    unreachable_deg : (U, 3) array
        Sampled orientations the robot does not reach (left out of every certificate), deg.
    orientations_deg : (N, 3) array
        The orientations Δ is sampled at (the reachable ones), deg.
    n_models : int
        Controller models of the set a certificate at r = 1 is checked at.
    certificates : tuple of FamilyCertificate
    unsupported : tuple of UnsupportedController
    margins : tuple of margins.MarginRow
        (c): every controller × model × trajectory point.
    coverings : dict
        (d): family name -> CoveringResult of its tube × the set's uniform slice (or the
        set itself where it has none; the result's ``uncertainty`` says which).
    continuum_note : str
        Why (d) did not run, if it did not.
    saturation : dict
        (e): controller name -> (Region, boundary runs) for the controllers it covers.
    config : ScenarioVerifyConfig
    time_s : float
    """

    scenario_file: str
    robot_file: str
    uncertainty: UncertaintySet
    operating: str
    unreachable_deg: np.ndarray
    orientations_deg: np.ndarray
    n_models: int
    certificates: tuple[FamilyCertificate, ...]
    unsupported: tuple[UnsupportedController, ...]
    margins: tuple[margins.MarginRow, ...]
    coverings: dict[str, CoveringResult]
    continuum_note: str
    saturation: dict
    config: ScenarioVerifyConfig
    time_s: float


def _progress(message: str, quiet: bool) -> None:
    if not quiet:
        print(message, file=sys.stderr, flush=True)


def _progress_on(message: str) -> None:
    _progress(message, False)


def _reachable(params: RobotParams, ops: error_model.OperatingSet):
    """The operating set without the orientations ``params`` does not reach, and those."""
    _, _, _, ok = error_model.dynamics_rows(params, ops.X, np.zeros_like(ops.X))
    kept = error_model.OperatingSet(**{**ops.__dict__, "X": ops.X[ok]})
    return kept, np.degrees(ops.X[~ok])


def verify_scenario(
    scenario_file,
    *,
    robot_file=None,
    uncertainty_file=None,
    config: ScenarioVerifyConfig | None = None,
    quiet: bool = False,
) -> ScenarioVerification:
    """Certify every controller of ``scenario_file`` (module docstring).

    Parameters
    ----------
    scenario_file : path
        A scenario file; its controllers (laws, gains, periods) and trajectory are used.
    robot_file : path, optional
        The robot (plant) description; default: the scenario's robot.
    uncertainty_file : path, optional
        The uncertainty set (``model.uncertainty``); default: the Table IV box per parameter.
    config : ScenarioVerifyConfig, optional
    quiet : bool
        No progress messages on stderr.

    Raises
    ------
    ScenarioError, ParameterError
        A bad file (the message names it), or a robot that reaches none of the orientations.
    """
    config = config or ScenarioVerifyConfig()
    start = time.perf_counter()
    runs: list[Scenario] = load_scenario_file(scenario_file)
    if robot_file is not None:
        runs = [run.replace(robot_file=str(robot_file)) for run in runs]
    params = runs[0].robot()
    uncertainty = load_uncertainty(
        TABLE_IV_BOX if uncertainty_file is None else uncertainty_file, robot=params
    )
    controllers = [ControllerSetup.from_scenario(run) for run in runs]
    registry, unsupported = families_of(controllers)
    ops = error_model.operating_set(
        n_box=config.n_box, box_deg=config.box_deg, n_trajectory=config.n_trajectory,
        tube_deg=config.tube_deg, n_tube=config.n_tube, duration_s=runs[0].duration_s,
        seed=config.seed, trajectories=[runs[0].desired_trajectory()],
    )  # fmt: skip
    ops, unreachable = _reachable(params, ops)
    if len(ops.X) == 0:
        raise ValueError(f"the robot reaches none of the {len(unreachable)} sampled orientations")
    with threadpool_limits(limits=1):
        mismatch = error_model.MismatchModel(params, ops)
        try:
            uniform = uncertainty.uniform_slice()
        except ValueError:
            uniform = None
        certificates = []
        for name, family in registry.items():
            _progress(f"verify: {name}: CQLF and radius on {uncertainty.name}", quiet)
            points = uncertainty.certificate_points(config.n_random, config.seed)
            common = cqlf.common_lyapunov(
                error_model.error_family(family, mismatch.delta(points).delta)
            )
            options = {
                "r_max": config.radius_max, "tolerance": config.radius_tolerance,
                "search_radii": config.search_radii, "n_random": config.n_random,
                "seed": config.seed,
            }  # fmt: skip
            radius = cqlf.robustness_margin(family, mismatch, uncertainty=uncertainty, **options)
            uniform_common = uniform_radius = None
            if uniform is not None:
                slice_points = error_model.uncertainty_points(
                    1.0, config.n_random, config.seed, box=uniform
                )
                uniform_common = cqlf.common_lyapunov(
                    error_model.error_family(family, mismatch.delta(slice_points).delta)
                )
                uniform_radius = cqlf.robustness_margin(family, mismatch, box=uniform, **options)
            conditioning = cqlf.destabilizing_conditioning(params, radius)
            bound, bound_radius = _ellipsoid(family, mismatch, uncertainty, radius, config)
            certificates.append(
                FamilyCertificate(
                    family, common, radius, uniform_common, uniform_radius, conditioning,
                    bound, bound_radius,
                )
            )  # fmt: skip
        coverings, note = _coverings(
            params, runs[0].desired_trajectory(), registry, uncertainty, uniform, config, quiet
        )
        regions = {}
        if config.saturation is not None:
            for run in runs:
                found = registry.get(run.controller.name)
                if found is not None and found.structure == LINEAR:
                    region, boundary, _ = saturation.analyse_controller(
                        run, params, config.saturation, None if quiet else _progress_on
                    )
                    regions[run.controller.name] = (region, tuple(boundary))
        _progress("verify: margins of every controller", quiet)
        models = {
            "nominal": params,
            "every factor high": model_at(params, uncertainty.highs),
            "every factor low": model_at(params, uncertainty.lows),
        }
        times = tuple(t for t in config.margin_times if t <= runs[0].duration_s)
        margin_rows = margins.margin_study(
            params, models, runs[0].desired_trajectory(), times, controllers
        )
    return ScenarioVerification(
        scenario_file=str(scenario_file),
        robot_file="" if runs[0].robot_file is None else str(runs[0].robot_file),
        uncertainty=uncertainty,
        operating=ops.description,
        unreachable_deg=unreachable,
        orientations_deg=np.degrees(ops.X),
        n_models=len(uncertainty.certificate_points(config.n_random, config.seed)),
        certificates=tuple(certificates),
        unsupported=unsupported,
        margins=tuple(margin_rows),
        coverings=coverings,
        continuum_note=note,
        saturation=regions,
        config=config,
        time_s=time.perf_counter() - start,
    )


def _ellipsoid(family, mismatch, uncertainty, radius, config):
    """(b') the unit-ν̄ invariant ellipsoid over the set scaled to min(1, certified r), and
    that r; (None, 0) for a discrete-time family or nothing certified."""
    scale = min(1.0, float(radius.radius))
    if family.time != "continuous" or not scale > 0.0:
        return None, 0.0
    points = uncertainty.scaled(scale).certificate_points(config.n_random, config.seed)
    errors = error_model.error_family(family, mismatch.delta(points).delta)
    found = ellipsoid.invariant_ellipsoid(
        errors, 1.0, n_grid=config.ellipsoid_grid, refine_evaluations=config.ellipsoid_refine,
        seed=config.seed,
    )  # fmt: skip
    return found, scale


def _coverings(params, trajectory, registry, uncertainty, uniform, config, quiet):
    """(d) for each primary family but a delay estimate's, or why it does not run: over the
    set's uniform slice where it has one, else over the set itself, every factor on its own
    (``MismatchBox.per_parameter``)."""
    if config.continuum_budget_s <= 0.0:
        return {}, "not run (no time budget)"
    if uniform is not None:
        box = continuum.uniform_slice(uniform)
    else:
        try:
            box = MismatchBox.per_parameter(uncertainty)
        except ParameterError as e:
            return {}, f"not run: {e}"
    if not isinstance(trajectory, SmoothSinusoid):
        kind = type(trajectory).__name__
        return {}, f"not run: the covering's tube needs a sinusoidal trajectory, not a {kind}"
    settings = dataclasses.replace(config.continuum, tube_budget_s=config.continuum_budget_s)
    found = {}
    for name, family in registry.items():
        if family.primary and family.structure != DELAY:
            _progress(f"verify: {name}: covering of the tube on the continuum", quiet)
            found[name] = continuum.cover_tube(params, trajectory, family, box, settings,
                                               config.tube_deg, quiet=True)  # fmt: skip
    return found, ""


# -- findings ----------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class ScenarioFinding(Finding):
    """The verdict on one family (or on a controller no family covers: "not supported",
    the reason its evidence) and the set it covers."""

    controller: str
    family: str
    title: str
    covers: str
    radius: float | None
    destabilizing_radius: float | None
    uniform_radius: float | None


def _certified(common: cqlf.CqlfResult) -> bool:
    return bool(common.certified and common.worst_recheck < 0.0)


def _covers(v: ScenarioVerification) -> str:
    unreachable = len(v.unreachable_deg)
    left_out = f", {unreachable} unreachable ones left out" if unreachable else ""
    return (
        f"the set {v.uncertainty.name} ({v.uncertainty.describe()}) at {v.n_models} controller "
        f"models (exact in the inertia factors: their vertices; sampled in the angles) × "
        f"{len(v.orientations_deg)} orientations ({v.operating}{left_out}): sampled, not the "
        "continuum"
    )


def findings(v: ScenarioVerification) -> list[ScenarioFinding]:
    """Per family: proved (sampled set) when the CQLF at r = 1 re-checks and the certified
    radius is >= 1; refuted when a frozen model of the set (r <= 1) is unstable; else not
    proved. Per unsupported controller: not supported, with the reason."""
    covers = _covers(v)
    found = []
    for c in v.certificates:
        destabilizing = c.radius.destabilizing
        worst = None if destabilizing is None else float(destabilizing["radius"])
        if _certified(c.common) and c.radius.radius >= 1.0:
            verdict = PROVED_SAMPLED
        elif worst is not None and worst <= 1.0:
            verdict = REFUTED
        else:
            verdict = NOT_PROVED
        evidence = (
            f"CQLF at r = 1: {'certified' if c.common.certified else 'none found'} over "
            f"{c.common.n_matrices} matrices (t* = {c.common.t_opt:.3g}, re-check "
            f"{c.common.worst_recheck:.2g})"
        )
        if destabilizing is not None:
            evidence += f"; frozen counterexample at r = {worst:.3f}, x = {destabilizing['x_deg']}°"
            if c.conditioning is not None:
                evidence += f" (that model's cond(J_sigma) there: {c.conditioning['cond']:.3g})"
        found.append(
            ScenarioFinding(
                claim=f"{c.family.title}: stable for every model of the set {v.uncertainty.name}",
                verdict=verdict,
                evidence=evidence,
                controller=c.family.controller,
                family=c.family.name,
                title=c.family.title,
                covers=covers,
                radius=c.radius.radius,
                destabilizing_radius=worst,
                uniform_radius=None if c.uniform_radius is None else c.uniform_radius.radius,
            )
        )
    for u in v.unsupported:
        found.append(
            ScenarioFinding(
                claim=f"{u.setup.title}: stable for every model of the set {v.uncertainty.name}",
                verdict=NOT_SUPPORTED,
                evidence=f"no error family: {u.reason}",
                controller=u.setup.name,
                family="",
                title=u.setup.title,
                covers="nothing",
                radius=None,
                destabilizing_radius=None,
                uniform_radius=None,
            )
        )
    return found


@dataclass(frozen=True, kw_only=True)
class EllipsoidFinding(Finding):
    """(b') one family's invariant-ellipsoid bound per unit ν̄ and the set it covers."""

    family: str
    set_radius: float
    gain_deg: float  # ‖e‖ bound in degrees for ν̄ = 1 rad/s²
    rate_gain_deg: float  # the same for ‖ė‖, deg/s
    alpha: float
    covers: str


def ellipsoid_findings(v: ScenarioVerification) -> list[EllipsoidFinding]:
    """Proved (sampled set) when an ellipsoid was found and re-checks on every sample."""
    found = []
    for c in v.certificates:
        result = c.ellipsoid
        if result is None:
            continue
        ok = bool(np.isfinite(result.bound) and result.recheck < 0.0)
        name = v.uncertainty.name if c.ellipsoid_radius == 1.0 else (
            f"{v.uncertainty.name} × {c.ellipsoid_radius:.3g}"
        )  # fmt: skip
        found.append(
            EllipsoidFinding(
                claim=(
                    f"{c.family.title}: ‖e(t)‖ <= G ν̄ from e = ė = 0 for every input "
                    f"‖ν‖ <= ν̄ and every model of the set {name}"
                ),
                verdict=PROVED_SAMPLED if ok else NOT_PROVED,
                evidence=(
                    f"decay α = {result.alpha:.3g} 1/s, re-check {result.recheck:.2g}"
                    if ok
                    else "no invariant ellipsoid found on the decay-rate sweep"
                ),
                family=c.family.name,
                set_radius=c.ellipsoid_radius,
                gain_deg=float(np.degrees(result.bound)) if ok else float("inf"),
                rate_gain_deg=(
                    float(np.degrees(result.state_bound(slice(3, 6)))) if ok else float("inf")
                ),
                alpha=result.alpha,
                covers=(
                    f"the set {name} at the certificate's samples (models × orientations, "
                    "as above): sampled, not the continuum"
                ),
            )
        )
    return found


@dataclass(frozen=True, kw_only=True)
class ContinuumFinding(Finding):
    """(d) one family's covering of the tube × the set's uniform slice, or the set itself
    where it has no uniform slice."""

    family: str
    covering: CoveringResult
    covers: str


def continuum_findings(v: ScenarioVerification) -> list[ContinuumFinding]:
    """Proved on the continuum when every cell is proved; refuted with a frozen
    counterexample; else not proved (the budget was hit)."""
    found = []
    for name, result in v.coverings.items():
        if result.proved:
            verdict = PROVED_CONTINUUM
        elif result.counterexample is not None:
            verdict = REFUTED
        else:
            verdict = NOT_PROVED
        cells = (
            f"{result.n_proved} cells proved, {result.n_open} open, {result.n_singular} "
            f"singular, depth {result.max_depth}, {result.time_s:.0f} s"
        )
        found.append(
            ContinuumFinding(
                claim=f"{name}: a common quadratic Lyapunov function on the {result.region}",
                verdict=verdict,
                evidence=cells,
                family=name,
                covering=result,
                covers=(
                    f"every orientation of the {result.region} × every controller model of "
                    f"{result.uncertainty} (of the set {v.uncertainty.name})"
                ),
            )
        )
    return found


@dataclass(frozen=True, kw_only=True)
class SaturationFinding(Finding):
    """(e) one controller under the torque limit: its certified ball of position errors, its
    headroom and the runs from its region's boundary."""

    controller: str
    ball_deg: float
    headroom_nm: tuple
    converged: int
    runs: int


def saturation_findings(v: ScenarioVerification) -> list[SaturationFinding]:
    """The verdict of ``saturation.region_verdict`` per controller (sampled states)."""
    config = v.config.saturation
    found = []
    for controller, (region, runs) in v.saturation.items():
        problem = region.problem
        boundary = [run for run in runs if run.scale == 1.0]
        found.append(
            SaturationFinding(
                claim=(
                    f"{controller} with the motors saturating at {problem.torque_limit_nm:g} "
                    f"N·m and the patient resisting up to {config.resistance():g} N·m: the "
                    "error converges from every start in the certified region, which holds "
                    f"every position error up to {config.required_error():g}°"
                ),
                verdict=saturation.region_verdict(region, runs, config),
                evidence=f"re-check {region.recheck:.2g} ({region.status})",
                controller=controller,
                ball_deg=region.ball_deg if region.certified else float("nan"),
                headroom_nm=tuple(np.round(problem.headroom, 3)),
                converged=sum(run.converged for run in boundary),
                runs=len(boundary),
            )
        )
    return found


@dataclass(frozen=True)
class MarginFinding:
    """(c) one controller with one controller model, over the trajectory points: whether its
    sampled-data loop is stable at every point, its smallest multiloop disk margin α (and the
    gain and phase margins it implies) and its smallest loop-at-a-time disk margin."""

    controller: str
    model: str
    points: int
    stable: bool
    multiloop: margins.DiskMargin | None
    loop_at_a_time: float


def margin_findings(v: ScenarioVerification) -> list[MarginFinding]:
    """Per controller and model, the worst of its trajectory points (sampled-data loops)."""
    groups: dict = {}
    for row in v.margins:
        groups.setdefault((row.controller, row.model_name), []).append(row.sampled)
    found = []
    for (controller, model), loops in groups.items():
        stable = all(loop.stable for loop in loops)
        disks = [loop.multiloop for loop in loops if loop.multiloop is not None]
        worst = min(disks, key=lambda d: d.disk_margin) if stable and disks else None
        found.append(MarginFinding(
            controller=controller, model=model, points=len(loops), stable=stable,
            multiloop=worst,
            loop_at_a_time=min(loop.min_disk_margin() for loop in loops) if stable else np.nan,
        ))  # fmt: skip
    return found


# -- rendering ---------------------------------------------------------------------------------
def _unreachable_text(v: ScenarioVerification) -> str:
    if len(v.unreachable_deg) == 0:
        return "Every sampled orientation is reachable by the robot."
    shown = "; ".join(f"({', '.join(f'{a:.1f}' for a in x)})°" for x in v.unreachable_deg[:5])
    return (
        f"{len(v.unreachable_deg)} sampled orientations are unreachable for the robot (left "
        f"out: no certificate is about them), e.g. {shown}."
    )


RESULT_COLUMNS = ("controller", "family", "verdict", "certified radius r",
                  "frozen destabilizing r", "uniform-slice radius", "evidence")  # fmt: skip


def _result_row(f: ScenarioFinding) -> tuple:
    return (
        f.controller, f.title, f.verdict, format_number(f.radius),
        format_number(f.destabilizing_radius), format_number(f.uniform_radius), f.evidence,
    )  # fmt: skip


def render_markdown(v: ScenarioVerification) -> str:
    """The report: the inputs, what the sets are, one row per family and per unsupported
    controller."""
    rows = findings(v)
    lines = [
        "# Stability verification of a scenario's controllers",
        "",
        f"- Scenario: `{v.scenario_file}`",
        f"- Robot: `{v.robot_file or 'the paper robot (Tables I, II)'}`",
        f"- Uncertainty set: {v.uncertainty.name}: {v.uncertainty.describe()}",
        f"- Orientations: {v.operating}. {_unreachable_text(v)}",
        f"- Time: {v.time_s:.1f} s",
        "",
        "Every verdict covers: " + (rows[0].covers if rows else "nothing") + ".",
        "Radius r: the set scaled by r about the nominal model (r = 1: the set itself); "
        "the uniform-slice radius is the paper's kind of certificate (one inertia and one "
        "kinematic factor), for comparison.",
        "",
        markdown_table(RESULT_COLUMNS, [_result_row(f) for f in rows]),
    ]
    sections = [*lines, "", *_ellipsoid_lines(v), "", *_continuum_lines(v), "",
                *_saturation_lines(v), "", *_margin_lines(v)]  # fmt: skip
    return "\n".join(sections) + "\n"


def _saturation_lines(v: ScenarioVerification) -> list[str]:
    lines = ["## Under the motors' torque limit", ""]
    if v.config.saturation is None:
        return [*lines, "Not run."]
    rows = [
        (f.controller, f.verdict, format_number(f.ball_deg, 2),
         ", ".join(f"{h:.2f}" for h in f.headroom_nm), f"{f.converged}/{f.runs}", f.evidence)
        for f in saturation_findings(v)
    ]  # fmt: skip
    if not rows:
        return [*lines, "No controller of the scenario has a linear primary family (the "
                "sector condition needs a static linear feedback at zero error)."]  # fmt: skip
    return [
        *lines,
        "The region of attraction of the generalized sector condition (`saturation`), its "
        "LMIs at sampled states of the ROM exercise re-checked at fresh ones; closed-loop runs "
        "of the batch engine from its boundary (sampled states: not the continuum).",
        "",
        markdown_table(("controller", "verdict", "certified ball of ‖e‖ (°)",
                        "headroom ū (N·m)", "boundary runs converged", "evidence"), rows),
    ]  # fmt: skip


def _ellipsoid_lines(v: ScenarioVerification) -> list[str]:
    lines = ["## Invariant-ellipsoid bound on the error", ""]
    rows = [
        (f.family, f.verdict, format_number(f.set_radius), format_number(f.gain_deg),
         format_number(f.rate_gain_deg), f.evidence)
        for f in ellipsoid_findings(v)
    ]  # fmt: skip
    if not rows:
        return [*lines, "No continuous-time family with a certified radius above 0."]
    return [
        *lines,
        "For each continuous-time family, the S-procedure ellipsoid {ξᵀY⁻¹ξ <= 1} invariant "
        "for every mismatch input ‖ν(t)‖ <= ν̄ (`ellipsoid.invariant_ellipsoid`), common to "
        "the set scaled to r = min(1, the certified radius): from e = ė = 0, ‖e(t)‖ <= G ν̄ "
        "and ‖ė(t)‖ <= G_rate ν̄ for all t. G is given per unit ν̄ (ν̄ = 1 rad/s²): ν̄ itself "
        "depends on the trajectory's tube and the model, which this report does not bound. "
        "Near the edge of the certified set the common decay rate tends to 0 and G grows "
        "without bound: the per-parameter set's G is far above a single model's.",
        "",
        markdown_table(("family", "verdict", "set radius r", "G (° per rad/s²)",
                        "G_rate (°/s per rad/s²)", "evidence"), rows),
    ]  # fmt: skip


def _continuum_lines(v: ScenarioVerification) -> list[str]:
    lines = ["## On the continuum: the trajectory's tube × the set's uniform slice (or the "
             "set, where it has none)", ""]  # fmt: skip
    if v.continuum_note:
        return [*lines, f"The covering did {v.continuum_note}."]
    rows = [(f.family, f.verdict, f.covers, f.evidence) for f in continuum_findings(v)]
    return [
        *lines,
        "Branch and bound on rigorous enclosures of Δ (`continuum.cover_tube`), each "
        "family's primary certificate, over the set's uniform slice where it has one (the "
        "per-parameter set itself is then sampled only, above), else over the set itself: "
        "every angle a cell coordinate, every body's inertia exact at its vertices.",
        "",
        markdown_table(("family", "verdict", "covers", "cells"), rows),
    ]


def _margin_lines(v: ScenarioVerification) -> list[str]:
    rows = margin_findings(v)
    if not rows:
        return []
    times = sorted({row.t for row in v.margins})
    lines = [
        "## Margins of the sampled-data loops",
        "",
        f"Each controller's digital loop linearized on the trajectory at t = "
        f"{', '.join(f'{t:g}' for t in times)} s (`margins.margin_study`), with the nominal "
        "controller model and the set's two extreme vertices; the worst point. α: the "
        "balanced multiloop disk margin (every channel's gain and phase perturbed at once).",
        "",
    ]
    table = []
    for m in rows:
        disk = m.multiloop
        cells = (MISSING,) * 3 if disk is None else (
            format_number(disk.disk_margin), format_number(disk.gain_margin_db, 2),
            format_number(disk.phase_margin_deg, 1),
        )  # fmt: skip
        table.append((m.controller, m.model, "yes" if m.stable else "**no**", *cells,
                      format_number(m.loop_at_a_time)))  # fmt: skip
    header = ("controller", "model", "stable at every point", "multiloop α", "±gain (dB)",
              "±phase (°)", "loop-at-a-time α")  # fmt: skip
    return [*lines, markdown_table(header, table)]


def to_json(v: ScenarioVerification) -> dict:
    """``results.json``: every verdict with the set it covers and its numbers."""
    return {
        "scenario_file": v.scenario_file,
        "robot_file": v.robot_file,
        "uncertainty": {
            "name": v.uncertainty.name,
            "factors": {f.name: [f.low, f.high] for f in v.uncertainty.factors},
        },
        "orientations": len(v.orientations_deg),
        "unreachable_deg": np.round(v.unreachable_deg, 6).tolist(),
        "models": v.n_models,
        "findings": [
            {
                "controller": f.controller, "family": f.family, "verdict": f.verdict,
                "covers": f.covers, "evidence": f.evidence, "certified_radius": f.radius,
                "destabilizing_radius": f.destabilizing_radius,
                "uniform_slice_radius": f.uniform_radius,
            }
            for f in findings(v)
        ],
        "ellipsoid": [
            {"family": f.family, "verdict": f.verdict, "covers": f.covers,
             "set_radius": f.set_radius, "gain_deg_per_rad_s2": f.gain_deg,
             "rate_gain_deg_s_per_rad_s2": f.rate_gain_deg, "alpha": f.alpha}
            for f in ellipsoid_findings(v)
        ],
        "continuum": [
            {"family": f.family, "verdict": f.verdict, "covers": f.covers,
             "cells_proved": f.covering.n_proved, "cells_open": f.covering.n_open,
             "cells_singular": f.covering.n_singular, "time_s": f.covering.time_s}
            for f in continuum_findings(v)
        ],
        "continuum_note": v.continuum_note,
        "saturation": [
            {"controller": f.controller, "verdict": f.verdict, "ball_deg": f.ball_deg,
             "headroom_nm": list(f.headroom_nm), "converged": f.converged, "runs": f.runs}
            for f in saturation_findings(v)
        ],
        "margins": [
            {
                "controller": m.controller, "model": m.model, "points": m.points,
                "stable": m.stable,
                "multiloop_disk_margin": None if m.multiloop is None else m.multiloop.disk_margin,
                "loop_at_a_time_disk_margin": m.loop_at_a_time,
            }
            for m in margin_findings(v)
        ],
        "time_s": v.time_s,
    }  # fmt: skip


def write_report(v: ScenarioVerification, out, overwrite: bool = False) -> Path:
    """``report.md`` and ``results.json`` into ``out``, atomically (staged, then renamed).

    Parameters
    ----------
    v : ScenarioVerification
        What the verification computed.
    out : str or os.PathLike
        The output directory.
    overwrite : bool
        Replace an existing non-empty ``out``.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    FileExistsError
        ``out`` is a file, or a non-empty directory without ``overwrite``.
    """
    with staged_directory(out, overwrite) as staging:
        (staging / "report.md").write_text(render_markdown(v))
        (staging / "results.json").write_text(json.dumps(to_json(v), indent=1, allow_nan=True))
    return Path(out)
