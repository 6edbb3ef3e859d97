"""Certified robustness of the tracking controllers under model mismatch (cvxpy + Clarabel).

The error dynamics (scenarios.md conventions, e = x_d - x). Every law of Table III has the
form tau = Ĥ a + Ĉ xdot + Ĝ with a = xddot_d + (law-specific feedback). With the plant
H xddot + C xdot + G = tau + d (rspm-model.md §5) and Δ = H⁻¹Ĥ (Eq. (35) of the plant and of
the controller's model, both at the measured x):

    xddot = Δ a + H⁻¹(Ĉ - C) xdot + H⁻¹(Ĝ - G) + H⁻¹ d
    ë     = -Δ (a - xddot_d) + Δ ν,
    ν     = Ĥ⁻¹ [H xddot_d + C xdot + G - d - (Ĥ xddot_d + Ĉ xdot + Ĝ)]

ν is the controller's feed-forward torque error mapped by Ĥ⁻¹ (the static error of a PD
loop is Kp⁻¹ ν). So each law gives an uncertain linear system in its error state with Δ in
the set {Δ(x) : x in the operating set, model in the uncertainty box}, driven by the
bounded input ν:

- CTC (a - xddot_d = Kd edot + Kp e), ξ = (e, edot): A = [[0, I], [-Δ Kp, -Δ Kd]],
  B = [0; Δ].
- SMC: the CTC form with Kp + γ K A_s and Kd + γ K for K = diag(k), k_i in [0, 1/phi_b]
  (the elementwise sat as a time-varying gain, exact; "smc_sector", valid everywhere), or
  k = 1/phi_b (the boundary layer's linear region, "smc_linear").
- PC, proof variant (delta_a = -h - etâ, etâdot = 2 Ga h), ξ = (e, edot, etâ):
  A = [[0, I, 0], [-Δ(Kp + PB), -Δ(Kd + P), Δ], [-2 Ga P B, -2 Ga P, 0]], B = [0; Δ; 0].
  The literal variant is nonlinear in (h, etâ) and has no such form.
- SMC + TDE: the delayed estimate's acceleration error ε_k = xddot_k - u_k obeys
  ε_k = (I - Δ) ε_{k-1} + (terms of order one period), a discrete-time system
  ("smc_tde": contraction of I - Δ).
- Sampled-data variants ("*_sampled"): the same laws evaluated every T = 1 ms with a
  zero-order hold (exact discretization of ë = -Δ a_k + Δ ν over a tick, Δ and ν held; PC's
  etâ updated by forward Euler as the digital law does).

The laws are those of ``rspm_drake.control.laws`` with the gains and periods of the shipped
scenario files (:func:`paper_controller`); the feedback matrices of the families are the
Jacobians of the laws' commanded accelerations (:func:`law_feedback`), the error-model runs
evaluate the laws themselves (:func:`simulate_error_model`), and the trajectories, the
disturbance and the noise come from the scenario files too.

Assumptions (stated in the report): Δ(x(t)) stays in the convex hull of the sampled set
(the samples cover the ±25° box and a tube around the desired trajectories); ν(t) is
bounded by its maximum over the trajectory tube (the error stays inside the tube, checked
against the resulting bound); the sampled-data model holds Δ and ν over a tick.

What is computed, each SDP re-verified in numpy (eigenvalues of every LMI at the solution,
over the *whole* sample set, not only the constraints handed to the solver):
(a) a common quadratic Lyapunov function over the set (feasp-style: minimise t with
    A_kᵀP + PA_k ⪯ tI, I ⪯ P ⪯ p_max I; certified iff t* < 0 and the re-check passes);
(b) the largest certified uncertainty radius r (the box scaled by r about the nominal model,
    r = 1 the paper's ±30 % / ±15 %), by bisection, and a destabilizing frozen perturbation
    found by search (upper bound); the margin ratio is r itself, like ``robstab``;
(c) an invariant-ellipsoid bound on ‖e‖ for ‖ν‖ <= ν̄ (S-procedure LMI, swept decay rate),
    compared with simulations of the same uncertain linear system.
"""

from __future__ import annotations

import functools
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import expm, matrix_balance, solve_continuous_lyapunov
from scipy.optimize import minimize_scalar
from scipy.signal import lfilter

from rspm_drake.analysis import lyapunov
from rspm_drake.control import laws as control_laws
from rspm_drake.control.laws import Desired
from rspm_drake.errors import ParameterError, WorkspaceError
from rspm_drake.model.dynamics import task_space_dynamics, task_space_dynamics_batch
from rspm_drake.model.params import RobotParams, perturbed
from rspm_drake.model.signals import DisturbanceProfile, UniformNoiseSequence, noise_amplitudes
from rspm_drake.model.trajectory import SmoothSinusoid
from rspm_drake.simulation.scenario import (
    Scenario,
    load_scenario,
    load_scenario_file,
    paper_scenario_path,
)

SOLVER = "CLARABEL"
# The paper's uncertainty box is read from these shipped files (Table IV's upper and lower rows).
BOX_SCENARIOS = ("upper_bound", "lower_bound")
FAMILIES = (
    "ctc",
    "smc_sector",
    "smc_linear",
    "smc_tde",
    "pc",
    "ctc_sampled",
    "smc_linear_sampled",
    "pc_sampled",
)
CONTINUOUS_FAMILIES = ("ctc", "smc_sector", "smc_linear", "pc")


# -- SDP bookkeeping -----------------------------------------------------------------------------
@dataclass(frozen=True)
class SdpRecord:
    """One SDP solve: what was solved, by whom, how it ended and whether it re-checked.

    ``recheck`` is the worst normalised eigenvalue of the LMIs at the returned point
    (λ_max(L) / max(‖L‖, 1) over every LMI of the full sample set; < 0 certifies);
    ``solve_time_s`` is the solver's own time, ``wall_time_s`` includes cvxpy's
    canonicalization.
    """

    name: str
    solver: str
    status: str
    solve_time_s: float
    wall_time_s: float
    objective: float
    recheck: float
    n_constraints: int


def solve_recorded(problem: cp.Problem, name: str, recheck: Callable[[], float]) -> SdpRecord:
    """Solve with Clarabel and record solver, status, times and the numpy re-check."""
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():  # "may be inaccurate" is kept in the status instead
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=SOLVER)
        status = str(problem.status)
    except cp.error.SolverError as e:  # a numerical failure is a result, not a crash
        status = f"solver_error: {e}"
    wall = time.perf_counter() - start
    stats = problem.solver_stats
    solve_time = float(stats.solve_time) if stats is not None and stats.solve_time else wall
    objective = problem.value if problem.value is not None else np.nan
    check = recheck() if status in ("optimal", "optimal_inaccurate") else np.inf
    return SdpRecord(
        name,
        SOLVER,
        status,
        solve_time,
        wall,
        float(objective),
        float(check),
        len(problem.constraints),
    )


def _normalised_max_eig(matrices: np.ndarray) -> np.ndarray:
    """λ_max(L_k) / max(‖L_k‖₂, 1) for a stack of symmetric matrices."""
    sym = 0.5 * (matrices + np.swapaxes(matrices, -1, -2))
    eig = np.linalg.eigvalsh(sym)
    scale = np.maximum(np.abs(eig).max(axis=-1), 1.0)
    return eig[..., -1] / scale


# -- controllers: rspm_drake.control.laws with the gains of the shipped scenarios ---------------
# The controllers the certificates are about: those of the Table IV baseline file (every
# shipped Table IV file lists the same Table III gains; the tests check it).
CONTROLLER_SCENARIO = "ideal"
# analysis family (without "_sampled") -> the controller, by its name in the scenario files
FAMILY_CONTROLLERS = {
    "ctc": "ctc",
    "smc_sector": "smc",
    "smc_linear": "smc",
    "smc_tde": "smc_tde",
    "pc": "pc",
}


@dataclass(frozen=True)
class ControllerSetup:
    """One controller of a scenario: its law, gains and control period.

    Attributes
    ----------
    name : the controller's name in the scenario file (e.g. "pc_literal").
    kind : its law, a key of ``control_laws.LAWS`` ("ctc", "smc", "smc_tde", "pc").
    gains : the law's gains dataclass (``CtcGains``, ``SmcGains``, ``SmcTdeGains``,
        ``PcGains``) as the scenario loader builds it.
    period_s : the digital controller's period T, s.
    """

    name: str
    kind: str
    gains: object
    period_s: float

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> ControllerSetup:
        config = scenario.controller
        return cls(config.name, config.kind, scenario.gains(), config.period_s)

    @property
    def variant(self) -> str:
        """The PC's delta_a variant ("proof" or "literal"); "" for the other laws."""
        return getattr(self.gains, "variant", "") if self.kind == "pc" else ""

    @property
    def law(self) -> control_laws.ControlLaw:
        return control_laws.get_law(self.kind)


@functools.lru_cache(maxsize=64)
def paper_scenario(file: str, controller: str | None = None) -> Scenario:
    """The run ``controller`` of the shipped scenario file ``file`` (e.g. "upper_bound");
    without ``controller`` the file's first run (for the fields every run shares)."""
    path = paper_scenario_path(file)
    if controller is None:
        return load_scenario_file(path)[0]
    return load_scenario(path, controller)


@functools.lru_cache(maxsize=1)
def paper_box() -> tuple[float, float]:
    """Half-widths of (inertia_scale, kinematic_scale) of the paper's uncertainty box, from
    the models of ``BOX_SCENARIOS`` (±30 %, ±15 %: 1.30 / 0.70 and 1.15 / 0.85).

    Raises
    ------
    ParameterError
        The two files do not describe a box centred on the nominal model.
    """
    upper, lower = (paper_scenario(file).model for file in BOX_SCENARIOS)
    half = (upper.inertia_scale - 1.0, upper.kinematic_scale - 1.0)
    other = (1.0 - lower.inertia_scale, 1.0 - lower.kinematic_scale)
    if not np.allclose(half, other, rtol=0.0, atol=1e-12) or min(half) <= 0.0:
        raise ParameterError(
            f"the models of {BOX_SCENARIOS} are not a box about the nominal model: "
            f"upper - 1 = {half}, 1 - lower = {other}; expected equal and > 0"
        )
    return float(half[0]), float(half[1])


def paper_controller(name: str, file: str = CONTROLLER_SCENARIO) -> ControllerSetup:
    """The controller ``name`` of the shipped scenario file ``file`` (Table III gains)."""
    return ControllerSetup.from_scenario(paper_scenario(file, name))


def family_controller(family: str) -> ControllerSetup:
    """The controller behind an analysis family name of ``FAMILIES``."""
    if family not in FAMILIES:
        raise ParameterError(f"family = {family!r} is not valid; expected one of {list(FAMILIES)}")
    return paper_controller(FAMILY_CONTROLLERS[family.removesuffix("_sampled")])


def commanded_acceleration(
    setup: ControllerSetup, x, xdot, desired: Desired, eta_hat=None
) -> np.ndarray:
    """The law's commanded task-space acceleration a at one measured state (rad/s²): every
    law of Table III is tau = Ĥ a + Ĉ xdot + Ĝ (Eq. (36); SMC + TDE adds its delayed
    estimate). Evaluated by ``control_laws``: ``ctc_acceleration`` (CTC),
    ``smc_acceleration`` (SMC, and the u of SMC + TDE), a_r of Eq. (37) (PC,
    :func:`rspm_drake.analysis.lyapunov.reference_acceleration`, with the estimate ``eta_hat``)."""
    if setup.kind == "ctc":
        return control_laws.ctc_acceleration(setup.gains, x, xdot, desired)
    if setup.kind in ("smc", "smc_tde"):
        return control_laws.smc_acceleration(setup.gains, x, xdot, desired)
    eta_hat = np.zeros(3) if eta_hat is None else eta_hat
    return lyapunov.reference_acceleration(setup.gains, x, xdot, desired, eta_hat)


def _at_error(setup: ControllerSetup, xi: np.ndarray) -> np.ndarray:
    """a - xddot_d at the error state ξ = (e, edot[, etâ]) about x_d = xdot_d = xddot_d = 0."""
    zero = np.zeros(3)
    eta_hat = xi[6:9] if xi.size > 6 else None
    return commanded_acceleration(setup, -xi[0:3], -xi[3:6], Desired(zero, zero, zero), eta_hat)


def law_feedback(setup: ControllerSetup) -> tuple[np.ndarray, np.ndarray | None]:
    """(K, R): the law's commanded acceleration a - xddot_d = K ξ near ξ = 0, and for the PC
    the adaptation rate etâdot = R ξ (Eq. (54)), ξ = (e, edot) or (e, edot, etâ) for the PC.

    The Jacobians of ``control_laws`` at zero error, by differences over a step small enough
    to stay inside SMC's boundary layer (the laws are linear there, so the differences are
    exact to round-off): CTC [Kp, Kd]; SMC [Kp + γA/phi_b, Kd + γ/phi_b]; PC (proof)
    [Kp + PB, Kd + P, -I] and R = -2 G_a P [B, I, 0]. Raises ParameterError for the
    literal PC (nonlinear in (h, etâ) at zero error) and for SMC + TDE (a delay law).
    """
    if setup.kind == "smc_tde":
        raise ParameterError("SMC + TDE is a delay law: no static feedback matrix")
    if setup.variant == "literal":
        raise ParameterError("the literal PC is not linear at zero error: no feedback matrix")
    n = 9 if setup.kind == "pc" else 6
    step = 1e-3 * getattr(setup.gains, "boundary_layer", 1.0)
    base = _at_error(setup, np.zeros(n))
    columns, rates = [], []
    for i in range(n):
        xi = np.zeros(n)
        xi[i] = step
        columns.append((_at_error(setup, xi) - base) / step)
        if setup.kind == "pc":
            zero = np.zeros(3)
            h = control_laws.backstepping_errors(
                setup.gains, -xi[0:3], -xi[3:6], Desired(zero, zero, zero)
            ).h
            rates.append(control_laws.pc_adaptation_rate(setup.gains, h) / step)
    rate = np.column_stack(rates) if rates else None
    return np.column_stack(columns), rate


# -- error dynamics ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ErrorFamily:
    """An uncertain linear error system: one (A_k, B_k) per mismatch sample.

    ``time`` is "continuous" (ξdot = A ξ + B ν) or "discrete" (ξ⁺ = A ξ + B ν);
    C (3, n) picks the position error e out of ξ; ``state_names`` label ξ.
    """

    name: str
    time: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    state_names: tuple[str, ...]


def _sector_feedbacks(setup: ControllerSetup) -> list[np.ndarray]:
    """SMC with its sat as the time-varying gain diag(k), k_i in [0, 1/phi_b] (exact):
    a - xddot_d = ([Kp, Kd] + γ diag(k) [A, I]) ξ at the 8 vertices of the k box. At
    k = 1/phi_b this is :func:`law_feedback` (the boundary layer's linear region)."""
    g = setup.gains
    top = 1.0 / g.boundary_layer
    pd = np.hstack([g.kp, g.kd])
    surface = np.hstack([g.surface, np.eye(3)])
    return [
        pd + g.switching @ np.diag(np.array([a, b, c]) * top) @ surface
        for a in (0, 1)
        for b in (0, 1)
        for c in (0, 1)
    ]


def error_family(
    family: str, delta: np.ndarray, setup: ControllerSetup | None = None
) -> ErrorFamily:
    """The error dynamics of ``family`` (one of ``FAMILIES``) over the mismatch samples.

    Parameters
    ----------
    family : analysis family; "*_sampled" gives the zero-order-hold discretization at the
        controller's period.
    delta : (K, 3, 3) samples of Δ = H⁻¹Ĥ.
    setup : the controller (law, gains, period); default: the shipped scenario's controller
        for ``family`` (:func:`family_controller`).
    """
    if family not in FAMILIES:
        raise ParameterError(f"family = {family!r} is not valid; expected one of {list(FAMILIES)}")
    setup = setup or family_controller(family)
    delta = np.asarray(delta, dtype=float).reshape(-1, 3, 3)
    n_samples = delta.shape[0]
    eye, zero = np.eye(3), np.zeros((3, 3))
    base = family.removesuffix("_sampled")
    if base == "smc_tde":
        a = np.broadcast_to(eye, delta.shape) - delta
        return ErrorFamily(
            family, "discrete", a, np.zeros((n_samples, 3, 3)), eye, ("eps_1", "eps_2", "eps_3")
        )
    if base == "smc_sector":
        feedbacks, adaptation = _sector_feedbacks(setup), None
    else:
        feedback, adaptation = law_feedback(setup)
        feedbacks = [feedback]
    n = 9 if base == "pc" else 6
    names = ("e_1", "e_2", "e_3", "edot_1", "edot_2", "edot_3")
    if base == "pc":
        names += ("etahat_1", "etahat_2", "etahat_3")
    # input map of the acceleration channel: ë = -Δ (K ξ) + Δ ν
    a_list, b_list = [], []
    for k in feedbacks:
        delta_k = -delta @ k  # (K, 3, n)
        if family.endswith("_sampled"):
            t = setup.period_s
            phi = np.eye(n)
            phi[0:3, 3:6] = t * eye
            gamma = np.zeros((n, 3))
            gamma[0:3], gamma[3:6] = 0.5 * t * t * eye, t * eye
            a = np.broadcast_to(phi, (n_samples, n, n)).copy()
            a += gamma[None] @ delta_k
            b = gamma[None] @ delta
            if adaptation is not None:  # etâ by forward Euler, as the digital law does
                a[:, 6:9, :] += t * adaptation
        else:
            a = np.zeros((n_samples, n, n))
            a[:, 0:3, 3:6] = eye
            a[:, 3:6, :] = delta_k
            b = np.zeros((n_samples, n, 3))
            b[:, 3:6, :] = delta
            if adaptation is not None:
                a[:, 6:9, :] = adaptation
        a_list.append(a)
        b_list.append(b)
    c = np.hstack([eye, zero] + ([zero] if base == "pc" else []))
    time_kind = "discrete" if family.endswith("_sampled") else "continuous"
    return ErrorFamily(family, time_kind, np.concatenate(a_list), np.concatenate(b_list), c, names)


def frozen_instability(family: ErrorFamily) -> np.ndarray:
    """Per sample: spectral abscissa (continuous) or spectral radius - 1 (discrete); >= 0 is
    a frozen (constant-Δ) instability."""
    eig = np.linalg.eigvals(family.A)
    if family.time == "continuous":
        return eig.real.max(axis=-1)
    return np.abs(eig).max(axis=-1) - 1.0


# -- mismatch samples ----------------------------------------------------------------------------
@dataclass(frozen=True)
class OperatingSet:
    """Where Δ and ν are sampled.

    X (N, 3): orientations (rad) for Δ: a seeded sample of the operating box plus points of
    the desired trajectories and of a tube around them. The tube (for ν): states along the
    desired trajectories, dense in time, each also perturbed inside the tube: X_tube,
    Xdot_tube, Xddot_tube (the desired acceleration), t_tube, and trajectory_tube (index
    into ``trajectory_names``, the labels of the trajectories).
    """

    X: np.ndarray
    X_tube: np.ndarray
    Xdot_tube: np.ndarray
    Xddot_tube: np.ndarray
    t_tube: np.ndarray
    trajectory_tube: np.ndarray
    tube_deg: float
    tube_rate_deg: float
    description: str
    trajectory_names: tuple = ()


# The desired trajectories of the analysis: those of these shipped scenario files (Table IV's
# plantar/dorsiflexion on phi, the inversion/eversion run on theta).
TRAJECTORY_SCENARIOS = ("ideal", "inversion_eversion")
DISTURBANCE_SCENARIO = "disturbance"  # the file whose joint-space disturbance ν includes


def trajectory_label(trajectory: SmoothSinusoid) -> str:
    """e.g. "phi 20°"."""
    axis = ("phi", "theta", "psi")[trajectory.axis]
    return f"{axis} {np.degrees(trajectory.amplitude):g}°"


def scenario_trajectories() -> list[SmoothSinusoid]:
    """The desired trajectories of ``TRAJECTORY_SCENARIOS``, from the shipped files."""
    return [paper_scenario(file).desired_trajectory() for file in TRAJECTORY_SCENARIOS]


def scenario_disturbance() -> DisturbanceProfile:
    """The joint-space disturbance of the shipped ``DISTURBANCE_SCENARIO`` file (N·m)."""
    config = paper_scenario(DISTURBANCE_SCENARIO).disturbance
    if not config.enabled:
        raise ParameterError(f"scenario {DISTURBANCE_SCENARIO!r} has no disturbance enabled")
    return config.build()


def sample_trajectories(trajectories, t) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """(label, x_d, xdot_d, xddot_d) at the times t, each (N, 3), for each trajectory."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    return [(trajectory_label(tr), *tr.evaluate(t)) for tr in trajectories]


def operating_set(
    n_box: int = 48,
    box_deg: float = 25.0,
    n_trajectory: int = 24,
    tube_deg: float = 3.0,
    tube_rate_deg: float = 30.0,
    n_tube: int = 2,
    tube_step_s: float = 5e-3,
    duration_s: float | None = None,
    seed: int = 0,
    trajectories=None,
) -> OperatingSet:
    """The seeded operating set of the analysis.

    Δ is sampled at ``n_box`` orientations uniform in the ±``box_deg`` box, plus
    ``n_trajectory`` points of each desired trajectory, each also perturbed ``n_tube``
    times inside the tube (±``tube_deg`` in x). ν is sampled along each trajectory every
    ``tube_step_s`` (dense enough for the 0.2 s disturbance pulses), on the trajectory and
    ``n_tube`` times perturbed in the tube (±``tube_deg``, ±``tube_rate_deg`` per second).
    The tube must contain the tracking error for ν's bound to hold (checked by the report).
    ``trajectories``: SmoothSinusoid objects (default :func:`scenario_trajectories`);
    ``duration_s`` default: the shipped scenarios' duration.
    """
    trajectories = scenario_trajectories() if trajectories is None else list(trajectories)
    if duration_s is None:
        duration_s = paper_scenario(CONTROLLER_SCENARIO).duration_s
    labels_text = " / ".join(trajectory_label(tr) for tr in trajectories)
    rng = np.random.default_rng(seed)
    box = np.radians(rng.uniform(-box_deg, box_deg, (n_box, 3)))
    coarse = np.linspace(0.0, duration_s, n_trajectory)
    x_delta = [box]
    for _, x, _, _ in sample_trajectories(trajectories, coarse):
        x_delta.append(x)
        for _ in range(n_tube):
            x_delta.append(x + np.radians(rng.uniform(-tube_deg, tube_deg, x.shape)))
    dense = np.arange(0.0, duration_s + 0.5 * tube_step_s, tube_step_s)
    xs, xds, xdds, ts, labels = [], [], [], [], []
    for index, (_, x, xd, xdd) in enumerate(sample_trajectories(trajectories, dense)):
        for copy in range(n_tube + 1):
            dx = 0.0 if copy == 0 else np.radians(rng.uniform(-tube_deg, tube_deg, x.shape))
            dxd = 0.0 if copy == 0 else np.radians(rng.uniform(-1, 1, x.shape) * tube_rate_deg)
            xs.append(x + dx), xds.append(xd + dxd), xdds.append(xdd), ts.append(dense)
            labels.append(np.full(dense.size, index))
    return OperatingSet(
        X=np.concatenate(x_delta),
        X_tube=np.concatenate(xs),
        Xdot_tube=np.concatenate(xds),
        Xddot_tube=np.concatenate(xdds),
        t_tube=np.concatenate(ts),
        trajectory_tube=np.concatenate(labels),
        tube_deg=tube_deg,
        tube_rate_deg=tube_rate_deg,
        trajectory_names=tuple(trajectory_label(tr) for tr in trajectories),
        description=(
            f"Δ at {n_box} seeded orientations in the ±{box_deg:g}° box and "
            f"{n_trajectory} points of each of the {labels_text} trajectories with "
            f"{n_tube} tube samples each (±{tube_deg:g}°); ν every {1e3 * tube_step_s:g} ms "
            f"along each trajectory, on it and at {n_tube} tube samples (±{tube_deg:g}°, "
            f"±{tube_rate_deg:g}°/s); seed {seed}"
        ),
    )


def _dynamics_rows(params: RobotParams, X, Xdot):
    """H, C, G at each row; rows the model cannot reach come back as NaN (mask False)."""
    try:
        h, c, g = task_space_dynamics_batch(params, X, Xdot)
        return h, c, g, np.ones(len(X), dtype=bool)
    except WorkspaceError:
        pass
    n = len(X)
    h, c, g = np.full((n, 3, 3), np.nan), np.full((n, 3, 3), np.nan), np.full((n, 3), np.nan)
    ok = np.zeros(n, dtype=bool)
    for i in range(n):
        try:
            h[i], c[i], g[i] = task_space_dynamics(params, X[i], Xdot[i])
            ok[i] = True
        except (WorkspaceError, ValueError):
            continue
    return h, c, g, ok


def uncertainty_points(radius: float, n_random: int = 4, seed: int = 0, box=None) -> np.ndarray:
    """(inertia_scale, kinematic_scale) samples of the box scaled by ``radius``: the 3 x 3 grid
    of {-1, 0, 1}² (vertices, edge midpoints, nominal) plus ``n_random`` seeded interior
    points."""
    grid = np.array([(a, b) for a in (-1.0, 0.0, 1.0) for b in (-1.0, 0.0, 1.0)])
    rng = np.random.default_rng(seed)
    sigma = np.vstack([grid, rng.uniform(-1.0, 1.0, (n_random, 2))])
    return 1.0 + radius * sigma * np.asarray(paper_box() if box is None else box)


@dataclass(frozen=True)
class MismatchSamples:
    """Δ = H⁻¹Ĥ samples with their origin: scales (K, 2) (inertia, kinematic), x (K, 3)."""

    delta: np.ndarray
    scales: np.ndarray
    x: np.ndarray
    n_unreachable: int


class MismatchModel:
    """The plant's H at the operating set, cached, and Δ = H⁻¹Ĥ for any controller model."""

    def __init__(self, params: RobotParams, ops: OperatingSet):
        self.params, self.ops = params, ops
        h, _, _, ok = _dynamics_rows(params, ops.X, np.zeros_like(ops.X))
        if not ok.all():
            raise WorkspaceError("the nominal plant cannot reach every operating-set orientation")
        self.h = h
        self._cache: dict[bytes, MismatchSamples] = {}
        self.h_tube, self.c_tube, self.g_tube, self.tube_ok = _dynamics_rows(
            params, ops.X_tube, ops.Xdot_tube
        )

    def delta(self, scales: np.ndarray) -> MismatchSamples:
        """Δ at every operating-set orientation for every (inertia, kinematic) scale pair
        (cached per scale set)."""
        scales = np.atleast_2d(np.asarray(scales, dtype=float))
        key = scales.tobytes()
        if key not in self._cache:
            self._cache[key] = self._delta(scales)
        return self._cache[key]

    def _delta(self, scales: np.ndarray) -> MismatchSamples:
        deltas, origin, xs, dropped = [], [], [], 0
        for inertia_scale, kinematic_scale in np.atleast_2d(scales):
            model = perturbed(self.params, inertia_scale, kinematic_scale)
            h_hat, _, _, ok = _dynamics_rows(model, self.ops.X, np.zeros_like(self.ops.X))
            dropped += int((~ok).sum())
            deltas.append(np.linalg.solve(self.h[ok], h_hat[ok]))
            origin.append(np.tile([inertia_scale, kinematic_scale], (ok.sum(), 1)))
            xs.append(self.ops.X[ok])
        return MismatchSamples(
            np.concatenate(deltas), np.concatenate(origin), np.concatenate(xs), dropped
        )

    def nu(self, scenario: Scenario, trajectory: int | None = None) -> np.ndarray:
        """ν (N, 3) at the tube states (of one trajectory if ``trajectory`` is given) for the
        controller model and the disturbance of ``scenario``:
        Ĥ⁻¹ [(H - Ĥ) xddot_d + (C - Ĉ) xdot + G - Ĝ - d]; rows the model cannot reach are
        left out."""
        ops = self.ops
        model = scenario.controller_model(self.params)
        h_hat, c_hat, g_hat, ok = _dynamics_rows(model, ops.X_tube, ops.Xdot_tube)
        torque = (
            np.einsum("nij,nj->ni", self.h_tube - h_hat, ops.Xddot_tube)
            + np.einsum("nij,nj->ni", self.c_tube - c_hat, ops.Xdot_tube)
            + self.g_tube
            - g_hat
        )
        if scenario.disturbance.enabled:
            torque = torque - scenario.disturbance.build().evaluate(ops.t_tube)
        ok &= self.tube_ok  # rows the plant itself cannot reach are left out too
        if trajectory is not None:
            ok &= ops.trajectory_tube == trajectory
        return np.linalg.solve(h_hat[ok], torque[ok][..., None])[..., 0]


# -- (a) common quadratic Lyapunov function ---------------------------------------------------
@dataclass(frozen=True)
class CqlfResult:
    """A common quadratic Lyapunov function over a family (or the failure to find one).

    certified : t* < 0 and every LMI of the *whole* family re-checked negative definite.
    t_opt : the feasp value (scaled problem; < 0 means strictly feasible).
    P : the certificate in the original coordinates (None if none).
    worst_recheck : max over the family of λ_max(AᵀP + PA) / ‖·‖ (or AᵀPA - P).
    records : the SDPs solved (cutting-plane rounds).
    n_matrices : size of the family; n_active : LMIs given to the solver.
    """

    certified: bool
    t_opt: float
    P: np.ndarray | None
    worst_recheck: float
    records: list
    n_matrices: int
    n_active: int


def _state_scaling(family: ErrorFamily) -> tuple[np.ndarray, float]:
    """Diagonal T (ξ = T ξ') and time scale c with A' = T⁻¹ A T / c of order one.

    Discrete families are balanced on A - I (their continuous-time rate) and not
    time-scaled (c = 1)."""
    mean = family.A.mean(axis=0)
    rate = mean - np.eye(mean.shape[0]) if family.time == "discrete" else mean
    _, scaling = matrix_balance(rate, permute=False, separate=True)
    t = np.asarray(scaling[0], dtype=float)
    if family.time == "discrete":
        return t, 1.0
    balanced = (1.0 / t)[:, None] * mean * t[None, :]  # T⁻¹ A T, T = diag(t)
    c = max(float(np.abs(np.linalg.eigvals(balanced)).max()), 1e-12)
    return t, c


def _lyapunov_lmis(family: ErrorFamily, a: np.ndarray, p) -> list:
    """AᵀP + PA (continuous) or AᵀPA - P (discrete), symmetric by construction."""
    out = []
    for a_k in a:
        m = a_k.T @ p @ a_k - p if family.time == "discrete" else a_k.T @ p + p @ a_k
        out.append(0.5 * (m + m.T))
    return out


def _lyapunov_values(family: ErrorFamily, a: np.ndarray, p: np.ndarray) -> np.ndarray:
    if family.time == "discrete":
        m = np.swapaxes(a, 1, 2) @ p @ a - p
    else:
        m = np.swapaxes(a, 1, 2) @ p + p @ a
    return _normalised_max_eig(m)


def _initial_active(values: np.ndarray, size: int, rng: np.random.Generator) -> np.ndarray:
    order = np.argsort(values)[::-1]
    worst = order[: size // 2]
    rest = np.setdiff1d(np.arange(values.size), worst)
    spread = rng.choice(rest, size=min(size - worst.size, rest.size), replace=False)
    return np.unique(np.concatenate([worst, spread]))


def common_lyapunov(
    family: ErrorFamily,
    p_max: float = 1e3,
    initial: int = 24,
    batch: int = 16,
    max_rounds: int = 12,
    seed: int = 0,
) -> CqlfResult:
    """(a) A common quadratic Lyapunov function for every (A_k) of ``family``.

    feasp-style: minimise t s.t. A'_kᵀP' + P'A'_k ⪯ tI (or A'ᵀP'A' - P' ⪯ tI),
    I ⪯ P' ⪯ p_max I, in balanced and time-scaled coordinates A' = T⁻¹AT/c. Cutting planes:
    solve on a subset, re-check every matrix in numpy, add the worst violators, repeat. A
    subset's t* >= 0 already proves the whole family has no such P (within p_max).
    """
    scale, c = _state_scaling(family)
    a_scaled = (1.0 / scale)[None, :, None] * family.A * scale[None, None, :] / c
    n = a_scaled.shape[-1]
    rng = np.random.default_rng(seed)
    start_values = frozen_instability(
        ErrorFamily(family.name, family.time, a_scaled, family.B, family.C, family.state_names)
    )
    active = _initial_active(start_values, min(initial, len(a_scaled)), rng)
    records: list[SdpRecord] = []
    p_var, t_var = cp.Variable((n, n), symmetric=True), cp.Variable()
    for round_index in range(max_rounds):
        lmis = _lyapunov_lmis(family, a_scaled[active], p_var)
        problem = cp.Problem(
            cp.Minimize(t_var),
            [m << t_var * np.eye(n) for m in lmis]
            + [p_var >> np.eye(n), p_var << p_max * np.eye(n)],
        )
        values = np.full(len(a_scaled), np.inf)

        def recheck(problem=problem):
            nonlocal values
            if p_var.value is None:
                return np.inf
            p_original = _unscale(p_var.value, scale)
            values = _lyapunov_values(family, family.A, p_original)
            return float(values.max())

        record = solve_recorded(
            problem, f"CQLF {family.name} round {round_index + 1} ({len(active)} LMIs)", recheck
        )
        records.append(record)
        t_opt = float(t_var.value) if t_var.value is not None else np.inf
        if record.status not in ("optimal", "optimal_inaccurate") or t_opt >= 0.0:
            return CqlfResult(
                False, t_opt, None, record.recheck, records, len(a_scaled), len(active)
            )
        violators = np.flatnonzero(values >= 0.0)
        if violators.size == 0:
            p_original = _unscale(p_var.value, scale)
            return CqlfResult(
                True, t_opt, p_original, record.recheck, records, len(a_scaled), len(active)
            )
        if np.isin(violators, active).all():  # the solver's answer fails its own re-check
            break
        worst = violators[np.argsort(values[violators])[::-1][:batch]]
        active = np.union1d(active, worst)
    return CqlfResult(False, t_opt, None, records[-1].recheck, records, len(a_scaled), len(active))


def _unscale(p_scaled: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """P = T⁻ᵀ P' T⁻¹ for ξ = T ξ', T = diag(scale)."""
    inv = 1.0 / scale
    p = inv[:, None] * p_scaled * inv[None, :]
    return 0.5 * (p + p.T)


# -- (b) certified radius and destabilizing perturbation ----------------------------------------
@dataclass(frozen=True)
class RadiusResult:
    """Largest certified radius (lower bound) and the smallest destabilizing one (upper bound).

    radius : the largest r at which a CQLF was certified (r = 1: the paper's box).
    failed_radius : the smallest r tried at which no CQLF was found (inf if none failed).
    steps : (r, certified, t_opt, n_matrices) per bisection step.
    records : every SDP solved.
    destabilizing : the frozen perturbation with an unstable error system found by search,
        as a dict (radius, inertia_scale, kinematic_scale, x, growth) or None.
    searched_to : the largest radius the search covered.
    """

    family: str
    radius: float
    failed_radius: float
    steps: list
    records: list
    destabilizing: dict | None
    searched_to: float

    @property
    def margin_ratio(self) -> float:
        return self.radius


def certified_radius(
    build: Callable[[float], ErrorFamily],
    r_max: float = 2.0,
    tolerance: float = 0.01,
    max_steps: int = 14,
    **cqlf_options,
) -> tuple[float, float, list, list]:
    """(b) Bisection on r for the largest r whose family ``build(r)`` has a certified CQLF.

    Returns (radius, failed_radius, steps, records); ``tolerance`` is relative to the radius.
    """
    steps, records = [], []

    def certified(r: float) -> bool:
        result = common_lyapunov(build(r), **cqlf_options)
        steps.append((r, result.certified, result.t_opt, result.n_matrices))
        records.extend(result.records)
        return result.certified

    if not certified(0.0):
        return 0.0, 0.0, steps, records
    if certified(r_max):
        return r_max, np.inf, steps, records
    low, high = 0.0, r_max
    for _ in range(max_steps):
        if high - low <= tolerance * max(low, 1e-3):
            break
        mid = 0.5 * (low + high)
        if certified(mid):
            low = mid
        else:
            high = mid
    return low, high, steps, records


def destabilizing_search(
    build_frozen: Callable[[float], tuple[ErrorFamily, MismatchSamples]],
    radii,
    refine_steps: int = 8,
) -> tuple[dict | None, float]:
    """(b) Upper bound: the smallest r in ``radii`` (increasing) at which some frozen sample of
    ``build_frozen(r)`` is unstable, refined by bisection. Returns (perturbation, searched_to)."""
    radii = list(radii)

    def worst(r: float):
        family, samples = build_frozen(r)
        if len(samples.delta) == 0:  # the model reaches none of the operating set here
            return -np.inf, None
        growth = frozen_instability(family)
        k = int(np.argmax(growth))
        index = k % len(samples.delta)  # the family stacks gain vertices over the samples
        return float(growth[k]), {
            "radius": r,
            "inertia_scale": float(samples.scales[index, 0]),
            "kinematic_scale": float(samples.scales[index, 1]),
            "x_deg": np.degrees(samples.x[index]).round(3).tolist(),
            "growth": float(growth[k]),
        }

    previous = 0.0
    for r in radii:
        growth, info = worst(r)
        if info is None:
            return None, previous
        if growth >= 0.0:
            low, high, found = previous, r, info
            for _ in range(refine_steps):
                mid = 0.5 * (low + high)
                g_mid, info_mid = worst(mid)
                if info_mid is not None and g_mid >= 0.0:
                    high, found = mid, info_mid
                else:
                    low = mid
            return found, r
        previous = r
    return None, radii[-1] if radii else 0.0


def perimeter_points(radius: float, n: int = 16, box=None) -> np.ndarray:
    """``n`` (inertia_scale, kinematic_scale) points on the boundary of the box scaled by
    ``radius`` (where a frozen destabilizing perturbation is looked for first)."""
    angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    square = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    square /= np.abs(square).max(axis=1, keepdims=True)
    return 1.0 + radius * square * np.asarray(paper_box() if box is None else box)


def robustness_margin(
    family_name: str,
    mismatch: MismatchModel,
    r_max: float = 2.0,
    tolerance: float = 0.01,
    search_radii=(0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0),
    n_random: int = 4,
    seed: int = 0,
    setup: ControllerSetup | None = None,
) -> RadiusResult:
    """(b) for one family: the certified radius by bisection (CQLF over the 3 x 3 grid plus
    ``n_random`` interior points of the box scaled by r, at every operating-set orientation)
    and the smallest frozen destabilizing radius on a search over the box perimeters."""

    def samples(r: float) -> MismatchSamples:
        scales = uncertainty_points(r, n_random, seed) if r > 0 else np.array([[1.0, 1.0]])
        return mismatch.delta(scales)

    def build(r: float) -> ErrorFamily:
        return error_family(family_name, samples(r).delta, setup)

    radius, failed, steps, records = certified_radius(build, r_max=r_max, tolerance=tolerance)

    def frozen(r: float):
        found = mismatch.delta(perimeter_points(r))
        return error_family(family_name, found.delta, setup), found

    destabilizing, searched = destabilizing_search(frozen, search_radii)
    return RadiusResult(family_name, radius, failed, steps, records, destabilizing, searched)


# -- (c) invariant ellipsoid --------------------------------------------------------------------
@dataclass(frozen=True)
class EllipsoidResult:
    """Invariant-ellipsoid bound on ‖e‖ = ‖C ξ‖ for ‖ν‖ <= nu_bar, ξ(0) inside.

    bound : min over the swept decay rates of nu_bar · sqrt(λ_max(C Y Cᵀ)) (rad).
    alpha : the decay rate of the best ellipsoid (1/s).
    Y : the ellipsoid {ξᵀY⁻¹ξ <= 1} (original coordinates, nu_bar included).
    sweep : (alpha, bound or inf, status) for every rate tried.
    records : every SDP; recheck : worst normalised LMI eigenvalue of the best solution.
    """

    bound: float
    alpha: float
    Y: np.ndarray | None
    nu_bar: float
    sweep: list
    records: list
    recheck: float

    def scaled(self, nu_bar: float) -> EllipsoidResult:
        """The same ellipsoid for the input bound ``nu_bar``: the LMI is homogeneous, so the
        bound scales linearly in ν̄ and Y quadratically (the re-check is unchanged)."""
        ratio = nu_bar / self.nu_bar if self.nu_bar > 0 else np.nan
        y = None if self.Y is None else self.Y * ratio**2
        sweep = [(a, b * ratio, status) for a, b, status in self.sweep]
        return EllipsoidResult(
            self.bound * ratio, self.alpha, y, nu_bar, sweep, self.records, self.recheck
        )

    def state_bound(self, rows) -> float:
        """max of ‖ξ_rows‖ over the ellipsoid (e.g. rows 3:6 for edot)."""
        if self.Y is None:
            return np.inf
        block = self.Y[rows, rows]
        return float(np.sqrt(max(np.linalg.eigvalsh(block).max(), 0.0)))


def _ellipsoid_lmi_values(a, b, y, alpha) -> np.ndarray:
    """λ_max/‖·‖ of [[AY + YAᵀ + αY, B], [Bᵀ, -α I]] for every k (ν̄ = 1)."""
    top = a @ y + y @ np.swapaxes(a, 1, 2) + alpha * y
    m = b.shape[-1]
    corner = np.broadcast_to(-alpha * np.eye(m), (len(a), m, m))
    full = np.concatenate(
        [np.concatenate([top, b], axis=2), np.concatenate([np.swapaxes(b, 1, 2), corner], axis=2)],
        axis=1,
    )
    return _normalised_max_eig(full)


def _ellipsoid_scaling(family: ErrorFamily) -> tuple[np.ndarray, float]:
    a0, b0 = family.A.mean(axis=0), family.B.mean(axis=0)
    try:
        y0 = solve_continuous_lyapunov(a0, -b0 @ b0.T)
        d = np.sqrt(np.abs(np.diag(y0)))
        if not np.all(np.isfinite(d)) or d.min() <= 0.0:
            raise ValueError
    except (ValueError, np.linalg.LinAlgError):
        d = np.ones(a0.shape[0])
    scaled = (1.0 / d)[:, None] * a0 * d[None, :]
    c = max(float(np.abs(np.linalg.eigvals(scaled)).max()), 1e-12)
    return d, c


def invariant_ellipsoid(
    family: ErrorFamily,
    nu_bar: float,
    n_grid: int = 6,
    refine_evaluations: int = 6,
    margin: float = 1e-7,
    initial: int = 16,
    batch: int = 12,
    max_rounds: int = 10,
    seed: int = 0,
) -> EllipsoidResult:
    """(c) The smallest invariant-ellipsoid bound on ‖e‖ over a sweep of decay rates α.

    For each α: minimise s s.t. [[A'_kY' + Y'A'_kᵀ + α'Y', B'_k], [B'_kᵀ, -α'I]] ⪯ -margin·I for
    all k and C'Y'C'ᵀ ⪯ sI (ν̄ = 1, the bound scales linearly in ν̄; balanced, time-scaled
    coordinates). V = ξᵀY⁻¹ξ then satisfies V̇ <= -α (V - ‖ν‖²/ν̄²), so {V <= 1} is invariant
    and attracting, and ‖e‖ <= ν̄ sqrt(s) for all t when ξ(0) = 0. α is swept on a log grid
    in (0, 2d), d the smallest decay rate of the frozen samples (A + α/2 I must be Hurwitz),
    then refined by a bounded scalar search on log α. α is a cvxpy Parameter (one
    canonicalization per active set); cutting planes as in :func:`common_lyapunov`, the
    active set kept across α. Each solution is re-checked on the whole family in the
    original coordinates; one that fails is not accepted.
    """
    if family.time != "continuous":
        raise ParameterError(f"family {family.name} is {family.time}; expected continuous")
    if not (np.isfinite(nu_bar) and nu_bar >= 0.0):
        raise ParameterError(f"nu_bar = {nu_bar}; expected a finite value >= 0")
    growth = frozen_instability(family)
    decay = -float(growth.max())
    if decay <= 0.0:
        return EllipsoidResult(np.inf, np.nan, None, nu_bar, [], [], np.inf)
    d, c = _ellipsoid_scaling(family)
    a_s = (1.0 / d)[None, :, None] * family.A * d[None, None, :] / c
    b_s = (1.0 / d)[None, :, None] * family.B / c
    c_s = family.C * d[None, :]
    n, m = a_s.shape[-1], b_s.shape[-1]
    rng = np.random.default_rng(seed)
    active = _initial_active(growth, min(initial, len(a_s)), rng)
    records, sweep, cache = [], [], {}
    built = {}

    def problem_for(active_key):
        if active_key not in built:
            alpha = cp.Parameter(nonneg=True)
            y, s = cp.Variable((n, n), symmetric=True), cp.Variable()
            lmis = []
            for k in active_key:
                top = a_s[k] @ y + y @ a_s[k].T + alpha * y
                block = cp.bmat([[0.5 * (top + top.T), b_s[k]], [b_s[k].T, -alpha * np.eye(m)]])
                lmis.append(block << -margin * np.eye(n + m))
            out = c_s @ y @ c_s.T
            problem = cp.Problem(
                cp.Minimize(s), [*lmis, 0.5 * (out + out.T) << s * np.eye(3), y >> 0]
            )
            built.clear()  # only the latest active set is reused
            built[active_key] = (problem, alpha, y, s)
        return built[active_key]

    def solve_at(alpha_value: float):
        nonlocal active
        if alpha_value in cache:
            return cache[alpha_value]
        result = (np.inf, None, np.inf)
        status = "not solved"
        for _ in range(max_rounds):
            problem, alpha, y, s = problem_for(tuple(active.tolist()))
            alpha.value = alpha_value / c
            values = np.full(len(a_s), np.inf)

            def recheck(y=y):
                nonlocal values
                if y.value is None:
                    return np.inf
                y_original = d[:, None] * y.value * d[None, :]
                values = _ellipsoid_lmi_values(family.A, family.B, y_original, alpha_value)
                return float(values.max())

            record = solve_recorded(
                problem,
                f"ellipsoid {family.name} α={alpha_value:.4g} ({len(active)} LMIs)",
                recheck,
            )
            records.append(record)
            status = record.status
            if record.status not in ("optimal", "optimal_inaccurate") or s.value is None:
                break
            violators = np.flatnonzero(values >= 0.0)
            if violators.size == 0:
                y_original = d[:, None] * y.value * d[None, :]
                out_original = family.C @ y_original @ family.C.T
                bound = float(np.sqrt(max(np.linalg.eigvalsh(out_original).max(), 0.0)))
                result = (bound, y_original, record.recheck)
                break
            if np.isin(violators, active).all():  # fails its own re-check: not accepted
                status = "rejected by re-check"
                break
            worst = violators[np.argsort(values[violators])[::-1][:batch]]
            active = np.union1d(active, worst)
        sweep.append((alpha_value, result[0] * nu_bar, status))
        cache[alpha_value] = result
        return result

    grid = np.geomspace(2e-3 * decay, 1.98 * decay, n_grid)
    bounds = np.array([solve_at(float(a))[0] for a in grid])
    best = int(np.argmin(bounds))
    if np.isfinite(bounds[best]) and refine_evaluations > 0:
        lo = np.log(grid[max(best - 1, 0)])
        hi = np.log(grid[min(best + 1, n_grid - 1)])
        minimize_scalar(
            lambda la: solve_at(float(np.exp(la)))[0],
            bounds=(lo, hi),
            method="bounded",
            options={"maxiter": refine_evaluations, "xatol": 1e-3},
        )
    best_alpha = min(cache, key=lambda a: cache[a][0])
    bound, y_best, recheck = cache[best_alpha]
    y_out = None if y_best is None else y_best * nu_bar**2
    return EllipsoidResult(
        bound * nu_bar, best_alpha, y_out, nu_bar, sorted(sweep), records, recheck
    )


# -- simulations of the uncertain linear error dynamics ------------------------------------------
def simulate_error_system(a_blocks, b_blocks, nu, dt: float, steps_per_block: int) -> np.ndarray:
    """ξ(t) of ξdot = A_j ξ + B_j ν from ξ(0) = 0, exact for piecewise-constant ν.

    ``a_blocks`` (J, n, n) and ``b_blocks`` (J, n, m) hold over ``steps_per_block`` steps of
    ``dt`` each; ``nu`` (J · steps_per_block, m) is held over each step. Returns ξ at the
    step ends, (J · steps_per_block + 1, n). Each block is stepped in the modal coordinates
    of its transition matrix Φ = e^{A dt} (one first-order recursion per mode, scipy's
    lfilter), or step by step when Φ is not safely diagonalizable.
    """
    a_blocks, b_blocks = np.asarray(a_blocks), np.asarray(b_blocks)
    n_blocks, n, _ = a_blocks.shape
    m = b_blocks.shape[-1]
    augmented = np.zeros((n_blocks, n + m, n + m))
    augmented[:, :n, :n], augmented[:, :n, n:] = a_blocks * dt, b_blocks * dt
    exp = expm(augmented)
    phi, gamma = exp[:, :n, :n], exp[:, :n, n:]
    nu = np.asarray(nu, dtype=float).reshape(n_blocks, steps_per_block, m)
    xi = np.zeros((n_blocks * steps_per_block + 1, n))
    state = np.zeros(n)
    for j in range(n_blocks):
        rows = slice(1 + j * steps_per_block, 1 + (j + 1) * steps_per_block)
        mu, vectors = np.linalg.eig(phi[j])
        if np.linalg.cond(vectors) < 1e8:
            q0 = np.linalg.solve(vectors, state.astype(complex))
            u = nu[j] @ np.linalg.solve(vectors, gamma[j].astype(complex)).T  # (steps, n)
            q = np.empty((steps_per_block, n), dtype=complex)
            for mode in range(n):
                q[:, mode] = lfilter([1.0], [1.0, -mu[mode]], u[:, mode], zi=[mu[mode] * q0[mode]])[
                    0
                ]
            block = np.real(q @ vectors.T)
        else:
            block = np.empty((steps_per_block, n))
            for k in range(steps_per_block):
                state = phi[j] @ state + gamma[j] @ nu[j, k]
                block[k] = state
        xi[rows] = block
        state = block[-1]
    return xi


def impulse_rows(a: np.ndarray, b: np.ndarray, row: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """g(τ) = row e^{Aτ} B at the times ``taus`` (N, m), by eigendecomposition (a loop of
    matrix powers when A is defective)."""
    eig, vectors = np.linalg.eig(a)
    if np.linalg.cond(vectors) < 1e8:
        left = row @ vectors  # (n,)
        right = np.linalg.solve(vectors, b)  # (n, m)
        modes = np.exp(np.outer(taus, eig))  # (N, n)
        return np.real((modes * left[None, :]) @ right)
    dt = taus[1] - taus[0] if len(taus) > 1 else 0.0
    phi = expm(a * dt)
    out, left = np.empty((len(taus), b.shape[1])), row @ expm(a * taus[0])
    for k in range(len(taus)):
        out[k] = left @ b
        left = left @ phi
    return out


def worst_case_input(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    nu_bar: float,
    horizon_s: float,
    dt: float,
    direction: np.ndarray,
) -> np.ndarray:
    """The input of norm ν̄ that maximises directionᵀ e(T) for the frozen LTI system (A, B),
    held over steps of ``dt``: ν(t) = ν̄ g(T - t)/‖g(T - t)‖, g(τ) = directionᵀ C e^{Aτ} B
    (the peak-to-peak worst case). (N, m), N = horizon/dt."""
    steps = round(horizon_s / dt)
    taus = (np.arange(steps)[::-1] + 0.5) * dt  # time to go at each step's midpoint
    g = impulse_rows(a, b, direction @ c, taus)
    norms = np.linalg.norm(g, axis=1, keepdims=True)
    return nu_bar * g / np.maximum(norms, 1e-300)


@dataclass(frozen=True)
class BoundComparison:
    """An ellipsoid bound against simulations of the same uncertain linear error system."""

    family: str
    scenario: str
    nu_bar: float
    ellipsoid: EllipsoidResult
    simulated: dict  # case name -> max ‖e‖ (rad)
    rate_bound: float  # the ellipsoid's bound on ‖edot‖ (rad/s)
    tube_consistent: bool  # the bounds on e and edot lie inside the tube ν̄ was taken over


def simulate_bound_cases(
    family: ErrorFamily,
    nu_bar: float,
    trajectory_blocks: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    dt: float = 1e-3,
    seed: int = 0,
) -> dict:
    """max_t ‖e(t)‖ of simulations with ‖ν‖ <= nu_bar (rad):

    - "along trajectory": Δ(t) and ν(t) along the desired trajectory (``trajectory_blocks`` =
      (A_blocks, B_blocks, nu) as built by the caller), if given;
    - "worst frozen": for five frozen samples (the two slowest decays, the three largest
      DC gains ‖C A⁻¹ B‖), the input that maximises each axis of e at the horizon (the LTI
      peak-to-peak worst case);
    - "switching": Δ switched at random among the samples every 50 ms, with ν the frozen
      worst-case input of the current sample.
    """
    rng = np.random.default_rng(seed)
    out = {}
    if trajectory_blocks is not None:
        a_blocks, b_blocks, nu = trajectory_blocks
        steps = len(nu) // len(a_blocks)
        xi = simulate_error_system(a_blocks, b_blocks, nu, dt, steps)
        out["along trajectory"] = float(np.linalg.norm(xi @ family.C.T, axis=1).max())
    growth = frozen_instability(family)
    dc_gain = np.linalg.norm(
        family.C[None] @ np.linalg.solve(family.A, family.B), axis=(1, 2), ord=2
    )
    candidates = np.unique(np.concatenate([np.argsort(growth)[-2:], np.argsort(dc_gain)[-3:]]))
    worst = 0.0
    for k in candidates:
        decay = max(-growth[k], 1e-3)
        horizon = min(8.0 / decay, 30.0)
        fine = min(dt, 0.1 / max(np.abs(np.linalg.eigvals(family.A[k])).max(), 1.0))
        fine = horizon / int(np.ceil(horizon / fine))
        for direction in np.eye(3):
            nu = worst_case_input(
                family.A[k], family.B[k], family.C, nu_bar, horizon, fine, direction
            )
            xi = simulate_error_system(family.A[k][None], family.B[k][None], nu, fine, len(nu))
            worst = max(worst, float(np.linalg.norm(xi @ family.C.T, axis=1).max()))
    out["worst frozen"] = worst
    k_slow = int(np.argmax(growth))
    decay = max(-growth[k_slow], 1e-3)
    horizon = min(8.0 / decay, 30.0)
    fine = min(dt, 0.1 / max(np.abs(np.linalg.eigvals(family.A)).max(), 1.0))
    # random switching, 50 ms dwell, worst input of the current sample for 50 ms
    dwell = 0.05
    n_blocks = int(np.ceil(min(horizon, 10.0) / dwell))
    picks = rng.integers(0, len(family.A), n_blocks)
    steps = max(round(dwell / fine), 1)
    nus = []
    for k in picks:
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        nus.append(
            worst_case_input(
                family.A[k], family.B[k], family.C, nu_bar, steps * fine, fine, direction
            )
        )
    xi = simulate_error_system(family.A[picks], family.B[picks], np.concatenate(nus), fine, steps)
    out["switching"] = float(np.linalg.norm(xi @ family.C.T, axis=1).max())
    return out


# -- inputs along a desired trajectory, and the digital error-model runs ------------------------
@dataclass(frozen=True)
class TrajectoryInputs:
    """Δ(t) and ν(t) along a scenario's desired trajectory for its controller model (at the
    control ticks t).

    scenario : the scenario's name; x_d, xdot_d, xddot_d : (N, 3) the desired state at the
    ticks; delta : (N, 3, 3) Δ = H⁻¹Ĥ at x_d; nu : (N, 3) ν at (x_d, xdot_d, xddot_d, d(t)).
    """

    scenario: str
    t: np.ndarray
    x_d: np.ndarray
    xdot_d: np.ndarray
    xddot_d: np.ndarray
    delta: np.ndarray
    nu: np.ndarray


def trajectory_inputs(
    scenario: Scenario, duration_s: float | None = None, params: RobotParams | None = None
) -> TrajectoryInputs:
    """Δ and ν at every control tick of ``scenario`` (its desired trajectory, its controller
    model, its joint disturbance if enabled, its control period) over ``duration_s``
    (default the scenario's), for the plant ``params`` (default the scenario's robot)."""
    params = scenario.robot() if params is None else params
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    period = scenario.controller.period_s
    t = np.arange(0.0, duration + 0.5 * period, period)
    x, xd, xdd = scenario.desired_trajectory().evaluate(t)
    h, c, g = task_space_dynamics_batch(params, x, xd)
    h_hat, c_hat, g_hat = task_space_dynamics_batch(scenario.controller_model(params), x, xd)
    torque = (
        np.einsum("nij,nj->ni", h - h_hat, xdd) + np.einsum("nij,nj->ni", c - c_hat, xd) + g - g_hat
    )
    if scenario.disturbance.enabled:
        torque = torque - scenario.disturbance.build().evaluate(t)
    nu = np.linalg.solve(h_hat, torque[..., None])[..., 0]
    return TrajectoryInputs(scenario.name, t, x, xd, xdd, np.linalg.solve(h, h_hat), nu)


def scenario_noise(scenario: Scenario) -> UniformNoiseSequence | None:
    """The scenario's measurement noise as the simulation draws it (``MeasurementNoise``:
    sample k on the tick at t_k; amplitudes by ``signals.noise_amplitudes``), or None."""
    percent = scenario.noise.percent_of_peak
    if percent <= 0.0:
        return None
    amplitude = noise_amplitudes(scenario.desired_trajectory(), percent)
    return UniformNoiseSequence(amplitude, scenario.seed)


def trajectory_blocks(family_name: str, inputs: TrajectoryInputs, block_steps: int = 10):
    """(A_blocks, B_blocks, nu) for :func:`simulate_error_system`: Δ held over blocks of
    ``block_steps`` ticks, ν per tick (continuous linear families only)."""
    n_blocks = (len(inputs.t) - 1) // block_steps
    family = error_family(family_name, inputs.delta[: n_blocks * block_steps : block_steps])
    return family.A, family.B, inputs.nu[: n_blocks * block_steps]


@dataclass(frozen=True)
class ErrorModelRun:
    """A digital (zero-order hold) run of one law on the error model.

    t (N+1,) s; e, edot (N+1, 3) the true errors; eta_hat (N+1, 3) the PC's estimate used at
    each tick (zeros for the other laws); eta (N+1, 3) the uncertainty of Eq. (38),
    eta = xddot - a_r, during the tick that starts at t (its last row repeats the previous
    one); measured (N+1, 6) the (x, xdot) the law saw (noise included).
    """

    controller: str
    kind: str
    variant: str
    t: np.ndarray
    e: np.ndarray
    edot: np.ndarray
    eta_hat: np.ndarray
    eta: np.ndarray
    measured: np.ndarray

    @property
    def max_error_deg(self) -> float:
        return float(np.degrees(np.linalg.norm(self.e, axis=1).max()))

    @property
    def mean_error_deg(self) -> float:
        return float(np.degrees(np.linalg.norm(self.e, axis=1).mean()))


def simulate_error_model(
    setup: ControllerSetup,
    inputs: TrajectoryInputs,
    noise: UniformNoiseSequence | None = None,
) -> ErrorModelRun:
    """Run a law of ``control_laws`` on the error model along a trajectory.

    Each tick k (period T of ``setup``): the law sees x = x_d - e, xdot = xdot_d - edot plus
    the noise sample k of ``noise`` (the sequence the simulation draws, so a run and its
    error model see the same noise) and commands a_k (:func:`commanded_acceleration`: the
    law's own acceleration; PC: etâ by forward Euler of ``pc_adaptation_rate`` as ``pc_law``
    does; SMC + TDE: a_k = u_k + a_{k-1} - xddot_{k-1}, xddot_{k-1} the backward difference of
    the measured rate, the law in acceleration form with Ĥ and Ĉ xdot + Ĝ held over a tick,
    a_0 = u_0 as the law's first tick). Over the tick ë = xddot_d - xddot is constant:
    xddot = xddot_d + Δ_k (a_k - xddot_d,k) - Δ_k ν_k, and e, edot are propagated exactly.
    This is the model the certificates are about, with the sat and the literal PC's s(h)
    kept nonlinear.
    """
    law, gains, period = setup.kind, setup.gains, setup.period_s
    n = len(inputs.t) - 1
    e, edot = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    eta_hat, eta = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    measured = np.full((n + 1, 6), np.nan)
    a_previous, xdot_measured_previous = None, None
    for k in range(n + 1):
        x_m, xdot_m = inputs.x_d[k] - e[k], inputs.xdot_d[k] - edot[k]
        if noise is not None:
            sample = noise.sample(k)
            x_m, xdot_m = x_m + sample[:3], xdot_m + sample[3:]
        measured[k, :3], measured[k, 3:] = x_m, xdot_m
        if k == n:
            break
        desired = Desired(inputs.x_d[k], inputs.xdot_d[k], inputs.xddot_d[k])
        a = commanded_acceleration(setup, x_m, xdot_m, desired, eta_hat[k])
        if law == "pc":
            h = control_laws.backstepping_errors(gains, x_m, xdot_m, desired).h
            eta_hat[k + 1] = eta_hat[k] + period * control_laws.pc_adaptation_rate(gains, h)
        if law == "smc_tde":
            if a_previous is not None:
                a = a + a_previous - (xdot_m - xdot_measured_previous) / period
            xdot_measured_previous = xdot_m
        delta, nu = inputs.delta[k], inputs.nu[k]
        xddot = inputs.xddot_d[k] + delta @ (a - inputs.xddot_d[k]) - delta @ nu
        eta[k] = xddot - a
        eddot = inputs.xddot_d[k] - xddot
        e[k + 1] = e[k] + period * edot[k] + 0.5 * period * period * eddot
        edot[k + 1] = edot[k] + period * eddot
        a_previous = a
        if not (np.all(np.isfinite(e[k + 1])) and np.abs(e[k + 1]).max() < 10.0):
            e[k + 2 :], edot[k + 2 :] = np.nan, np.nan
            break
    eta[n] = eta[n - 1]
    return ErrorModelRun(setup.name, law, setup.variant, inputs.t, e, edot, eta_hat, eta, measured)


# -- the error model against the full explicit model ---------------------------------------------
def explicit_model_run(scenario: Scenario, duration_s: float | None = None):
    """A run of ``scenario`` with the full explicit model as the plant:
    ``rspm_drake.simulation.run.simulate(scenario, duration_s=..., plant="explicit")`` (the
    digital controller of ``rspm_drake.systems.controllers``, its noise and disturbance).
    Returns the ``RunResult``."""
    from rspm_drake.simulation.run import simulate  # Drake diagrams: imported only when used

    return simulate(scenario, duration_s=duration_s, plant="explicit", progress=False)


@dataclass(frozen=True)
class EstimateLog:
    """The PC's estimate along a run: the etâ the law used at each tick, and how it was read.

    eta_hat : (N, 3) etâ used at tick k (rad/s²).
    lag : 0 if ``signals["internal_state"][k]`` is the etâ used at tick k, 1 if it is the
        one after tick k (the update's result); found by replaying the law's update.
    replay_difference : max ‖logged - replayed‖ / max(‖logged‖) at that lag (the replay
        uses the logged measured state; it differs from the controller's own sample by the
        1 us sampling lead).
    """

    eta_hat: np.ndarray
    lag: int
    replay_difference: float


def run_estimate(result) -> EstimateLog:
    """etâ of a PC ``RunResult`` (its logged ``internal_state``), aligned to the ticks by
    replaying etâ_{k+1} = etâ_k + T · ``pc_adaptation_rate(h_k)`` (``pc_law``'s update) on
    the logged measured state.

    Raises
    ------
    ParameterError
        The run is not a PC run or has no logged internal state.
    """
    scenario = result.scenario
    if scenario.controller.kind != "pc" or "internal_state" not in result.signals:
        raise ParameterError(f"run {scenario.run_name} is not a PC run with an internal state")
    gains, period = scenario.gains(), scenario.controller.period_s
    logged = np.asarray(result.signals["internal_state"], dtype=float)
    seen = result.signals.get("measured", np.hstack([result.x, result.xdot]))
    _, _, xddot_d = scenario.desired_trajectory().evaluate(result.t)
    replay = np.zeros((len(result.t) + 1, 3))
    replay[0] = control_laws.pc_initial_state()
    for k in range(len(result.t)):
        desired = Desired(result.x_d[k], result.xdot_d[k], xddot_d[k])
        h = control_laws.backstepping_errors(gains, seen[k, :3], seen[k, 3:], desired).h
        replay[k + 1] = replay[k] + period * control_laws.pc_adaptation_rate(gains, h)
    scale = max(float(np.linalg.norm(logged, axis=1).max()), 1e-300)
    differences = [
        float(np.linalg.norm(logged - replay[lag : lag + len(logged)], axis=1).max()) / scale
        for lag in (0, 1)
    ]
    lag = int(np.argmin(differences))
    used = logged if lag == 0 else np.vstack([replay[:1], logged[:-1]])
    return EstimateLog(used, lag, differences[lag])


@dataclass(frozen=True)
class ModelValidation:
    """The error model against a run of the full explicit model (same law, gains, model,
    trajectory, disturbance and noise sequence: one shipped scenario).

    full_stable / full_reason : the explicit run's verdict. *_deg : max ‖e‖ of each, the
    largest |‖e_full‖ - ‖e_model‖| and the largest ‖e_full - e_model‖, degrees, over the
    samples both have. PC only (else nan): eta_hat_peak, the largest ‖etâ‖ of the explicit
    run, and eta_hat_difference, the largest ‖etâ_full - etâ_model‖ (rad/s²); estimate, how
    the logged etâ was aligned (:func:`run_estimate`).
    """

    scenario: str
    controller: str
    scales: tuple
    noise: bool
    duration_s: float
    full_stable: bool
    full_reason: str
    full_max_deg: float
    error_model_max_deg: float
    max_difference_deg: float
    max_error_difference_deg: float
    eta_hat_peak: float = np.nan
    eta_hat_difference: float = np.nan
    estimate: EstimateLog | None = None


def validate_error_model(
    scenario: Scenario, duration_s: float | None = None, result=None
) -> ModelValidation:
    """The error model of ``scenario`` (Δ and ν evaluated at x_d) against its explicit-plant
    run (:func:`explicit_model_run`, or ``result`` if given) over ``duration_s``."""
    result = explicit_model_run(scenario, duration_s) if result is None else result
    duration = float(result.scenario.duration_s)
    setup = ControllerSetup.from_scenario(scenario)
    inputs = trajectory_inputs(scenario, duration)
    run = simulate_error_model(setup, inputs, scenario_noise(scenario))
    n = min(len(result.t), len(run.t))
    if not np.allclose(result.t[:n], run.t[:n], rtol=0.0, atol=1e-9):
        raise ParameterError("the explicit run and the error model are not on the same ticks")
    e_full = result.x_d[:n] - result.x[:n]
    e_model = run.e[:n]
    finite = np.all(np.isfinite(e_model), axis=1)
    full_norm, model_norm = np.linalg.norm(e_full, axis=1), np.linalg.norm(e_model, axis=1)
    eta_peak = eta_difference = np.nan
    estimate = None
    if scenario.controller.kind == "pc":
        estimate = run_estimate(result)
        eta_peak = float(np.linalg.norm(estimate.eta_hat[:n], axis=1).max())
        gap = estimate.eta_hat[:n][finite] - run.eta_hat[:n][finite]
        eta_difference = float(np.linalg.norm(gap, axis=1).max())
    return ModelValidation(
        scenario=scenario.name,
        controller=scenario.controller.name,
        scales=(scenario.model.inertia_scale, scenario.model.kinematic_scale),
        noise=scenario.noise.percent_of_peak > 0.0,
        duration_s=duration,
        full_stable=result.stable,
        full_reason=result.verdict.reason,
        full_max_deg=float(np.degrees(full_norm.max())),
        error_model_max_deg=float(np.degrees(np.nanmax(model_norm))),
        max_difference_deg=float(np.degrees(np.abs(full_norm - model_norm)[finite].max())),
        max_error_difference_deg=float(
            np.degrees(np.linalg.norm(e_full - e_model, axis=1)[finite].max())
        ),
        eta_hat_peak=eta_peak,
        eta_hat_difference=eta_difference,
        estimate=estimate,
    )
