"""What ``rspm verify`` computes: its configuration, the results of each analysis stage, and
the scenarios, models and controllers the stages run.

The stages themselves run in :mod:`rspm_drake.analysis.verification`; the verdicts drawn from
these results are :mod:`rspm_drake.analysis.findings`; the words are
:mod:`rspm_drake.analysis.report`. Keys used throughout: a *scenario key* is the name of a
shipped Table IV scenario file ("upper_bound", "lower_bound", "disturbance" or "ideal"); a
run key is (scenario key, controller name, noisy).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from rspm_drake.analysis import continuum, lyapunov, margins, saturation, setups
from rspm_drake.analysis.families import paper_families
from rspm_drake.control.laws import PcGains
from rspm_drake.paper import TABLE_IV_ROWS
from rspm_drake.simulation.scenario import Scenario

# Every controller of the shipped Table IV files, by name (the PC twice: both delta_a).
RUN_CONTROLLERS = ("ctc", "smc", "smc_tde", "pc", "pc_literal")
PC_CONTROLLERS = ("pc", "pc_literal")


def scenario_run(key: str, controller: str, noisy: bool = True) -> Scenario:
    """The shipped scenario file ``key`` (e.g. "upper_bound") for ``controller``.

    Parameters
    ----------
    key : str
        Scenario key: the name of the shipped scenario file.
    controller : str
        The controller's name in the scenario file.
    noisy : bool
        False removes the scenario's measurement noise (to isolate the noise's effect).
    """
    run = setups.paper_scenario(key, controller)
    if not noisy:
        run = run.replace(noise=dataclasses.replace(run.noise, percent_of_peak=0.0))
    return run


def has_noise(key: str) -> bool:
    """Whether the shipped scenario ``key`` has measurement noise."""
    return scenario_run(key, "pc").noise.percent_of_peak > 0.0


def box_text(short: bool = False) -> str:
    """The paper's uncertainty box in words, from the scenario files (``setups.paper_box``).

    Parameters
    ----------
    short : bool
        "±30 % / ±15 %" instead of the two scale intervals.
    """
    inertia, kinematic = setups.paper_box()
    if short:
        return f"±{100 * inertia:g} % / ±{100 * kinematic:g} %"
    return (
        f"inertia × [{1 - inertia:.2f}, {1 + inertia:.2f}], "
        f"kinematics × [{1 - kinematic:.2f}, {1 + kinematic:.2f}]"
    )


DEFAULT_CONTINUUM = continuum.ContinuumConfig()
DEFAULT_SATURATION = saturation.SaturationConfig()


@dataclass(frozen=True)
class VerifyConfig:
    """What ``rspm verify`` runs (sizes of the sample sets, searches, sweeps and runs)."""

    seed: int = 0
    n_box: int = 48
    n_trajectory: int = 24
    n_tube: int = 2
    n_random: int = 4
    families: tuple = tuple(paper_families())
    radius_max: float = 2.0
    radius_tolerance: float = 0.01
    search_radii: tuple = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)
    # the continuous families but the delay estimate's
    ellipsoid_families: tuple = tuple(
        name for name, f in paper_families().items() if f.time == "continuous"
    )
    ellipsoid_grid: int = 6  # decay rates α on the log grid, then a bounded refinement
    ellipsoid_refine: int = 6
    bound_scenarios: tuple = TABLE_IV_ROWS
    margin_times: tuple = (3.0, 4.0, 5.0)
    # the controller models of the margin study, by the scenario file that describes each
    margin_models: tuple = ("ideal", "upper_bound", "lower_bound")
    margin_controllers: tuple = margins.MARGIN_CONTROLLERS
    # Margins also at the corners of the paper's box that no margin model sits at (the worst
    # corner of the multiloop margins is chosen among all four).
    margin_corners: bool = True
    corner_controllers: tuple | None = None  # the controllers analysed there (None: all)
    # error-model runs and the operating set's trajectories, s (None: the scenarios' duration)
    duration_s: float | None = None
    # Runs of the full explicit model (rspm_drake.simulation.run.simulate, plant="explicit"), s
    # (None: the scenarios' duration):
    explicit_duration_s: float | None = None
    validation_scenarios: tuple = TABLE_IV_ROWS  # every controller, as shipped
    # (scenario, noisy) pairs whose PC runs (both variants) get V_C along the real log
    vc_runs: tuple = (("upper_bound", True), ("upper_bound", False), ("ideal", False))
    # (d) certificates on the continuum (None: the sampled analyses only, ``--quick``)
    continuum: continuum.ContinuumConfig | None = DEFAULT_CONTINUUM
    # the region of attraction under torque saturation (None: not run)
    saturation: saturation.SaturationConfig | None = DEFAULT_SATURATION

    @classmethod
    def quick(cls) -> VerifyConfig:
        """A small configuration for tests (seconds, not minutes). It keeps the families of
        every robustness verdict (CTC, SMC, SMC + TDE, PC) so the tests can read them."""
        return cls(
            n_box=4,
            n_trajectory=4,
            n_tube=1,
            n_random=0,
            families=("ctc", "smc_sector", "smc_tde", "pc"),
            radius_tolerance=0.2,
            search_radii=(1.0, 2.0),
            ellipsoid_families=("ctc",),
            ellipsoid_grid=3,
            ellipsoid_refine=0,
            bound_scenarios=("upper_bound",),
            margin_times=(4.0,),
            margin_models=("upper_bound",),
            margin_controllers=("ctc", "pc", "smc_tde"),
            corner_controllers=("ctc",),
            duration_s=1.0,
            explicit_duration_s=0.2,
            validation_scenarios=("upper_bound",),
            vc_runs=(("upper_bound", True),),
            continuum=continuum.ContinuumConfig.smoke(),
            saturation=saturation.SaturationConfig.quick(),
        )


# -- the results of each stage -------------------------------------------------------------------
@dataclass(frozen=True)
class EquationResults:
    """Eq. (50) solved (corrected and as printed) and the quadratic forms of V̇_C (Eqs. (51)-
    (55)) for the PC's Table III gains."""

    pc_gains: PcGains
    lyapunov_solution: lyapunov.LyapunovSolution
    printed: lyapunov.PrintedEquationAnalysis
    true_form: lyapunov.QuadraticFormVerdict  # M of V̇_C = ζᵀMζ + Pi, proof variant
    printed_form: lyapunov.QuadraticFormVerdict  # Eq. (55) as printed
    cross_term_form: lyapunov.QuadraticFormVerdict  # -2 z̄ᵀP(Kd z2 + (Kp + B²) z1) alone
    decoupling_kp: float  # the Kp (times I) that cancels M's cross block
    decoupled_form: lyapunov.QuadraticFormVerdict  # M with that Kp


@dataclass(frozen=True)
class RobustnessResults:
    """(a) common quadratic Lyapunov functions at the paper's box, (b) certified radii."""

    operating_description: str  # the sample set of Δ and ν, in words
    cqlf: dict  # family -> cqlf.CqlfResult at r = 1
    radii: dict  # family -> cqlf.RadiusResult
    # family -> singularity measures of the destabilizing model and pose (None: no such pose)
    destabilizing_conditioning: dict


@dataclass(frozen=True)
class ErrorModelResults:
    """Runs of the digital laws on the error model along each scenario's trajectory."""

    inputs: dict  # scenario key -> error_simulation.TrajectoryInputs
    runs: dict  # run key -> error_simulation.ErrorModelRun
    decrease: dict  # run key (PC runs) -> lyapunov.DecreaseReport or None (too short)
    tde_radius_along: dict  # scenario key -> max over the trajectory of ρ(I - Δ(x_d(t)))


@dataclass(frozen=True)
class ExplicitResults:
    """Runs of the full explicit model: the error model's validation and V_C on real logs."""

    runs: dict  # run key -> RunResult
    estimates: dict  # run key (PC runs) -> model_validation.EstimateLog
    validations: list  # model_validation.ModelValidation, one per validated run
    decrease: dict  # run key (the ``vc_runs``) -> lyapunov.DecreaseReport or None


@dataclass(frozen=True)
class TubeFit:
    """The tube about the trajectory ν̄ was taken over, grown to contain the bound."""

    half_width_deg: float  # ± on x
    rate_half_width_deg: float  # ± on xdot, deg/s
    contains_bound: bool  # the ellipsoid's bounds on e and edot lie inside (a fixed point)
    in_sampled_box: bool  # x_d plus the bound stays in the box where Δ was sampled


@dataclass(frozen=True)
class BoundResults:
    """(c) invariant-ellipsoid bounds against simulations of the same uncertain system."""

    comparisons: dict  # (scenario key, family) -> error_simulation.BoundComparison
    nu_sensitivity: dict  # scenario key -> (max ‖ν‖ on the trajectory, in the initial tube)
    tubes: dict  # (scenario key, family) -> TubeFit


@dataclass(frozen=True)
class MarginResults:
    """Continuous and sampled margins of the linearized loops, loop at a time and multiloop."""

    rows: list  # margins.MarginRow per controller, margin model and time
    multiloop_note: str  # how the multiloop disk margins were computed, or why they were not
    corner_rows: list = dataclasses.field(default_factory=list)  # the same, extra box corners
    corners: tuple = ()  # model names (in rows or corner_rows) at the corners of the box


@dataclass(frozen=True)
class VerificationResults:
    """Everything the report shows (filled by ``verification.run_verification``)."""

    config: VerifyConfig
    equations: EquationResults
    robustness: RobustnessResults
    error_model: ErrorModelResults
    explicit: ExplicitResults
    bounds: BoundResults
    margins: MarginResults
    timings: dict  # stage -> wall time, s
    continuum: continuum.ContinuumResults | None = None  # (d); None without the covering
    saturation: saturation.SaturationResults | None = None  # None: not run

    def sdp_records(self) -> list[tuple[str, object]]:
        """(group, sdp.SdpRecord) for every SDP solved, in the order of the report."""
        records = []
        for result in self.robustness.cqlf.values():
            records += [("CQLF at r = 1", r) for r in result.records]
        for result in self.robustness.radii.values():
            records += [("radius bisection", r) for r in result.records]
        for comparison in self.bounds.comparisons.values():
            records += [("invariant ellipsoid", r) for r in comparison.ellipsoid.records]
        if self.equations.printed.sdp is not None:
            records.append(("printed Eq. (50)", self.equations.printed.sdp))
        if self.continuum is not None:
            records += [("covering (continuum)", r) for r in self.continuum.records()]
        if self.saturation is not None:
            for region in self.saturation.regions.values():
                records += [("saturation region", r) for r in region.records]
        return records
