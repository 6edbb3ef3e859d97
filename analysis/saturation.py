"""Regions of attraction of the tracking error under motor-torque saturation (CTC and PC).

The loop. The controller's model is exact (Ĥ = H, Ĉ = C, Ĝ = G) and the patient's resistance
moment m on the MP is compensated in the feed-forward; the motors saturate at ±τ̄ (the
robot's peak torque). The command is τ_cmd = c + H K ξ with

    c = H xddot_d + C xdot + G - J_a⁻ᵀ m    (the torque of exact tracking at the measured state)

and K the law's feedback at zero error (a - xddot_d = K ξ, ``setups.law_feedback``; ξ =
(e, edot) for CTC, (e, edot, etâ) for the PC's proof variant, whose adaptation etâdot = R ξ
does not see the saturation). With τ = sat(τ_cmd) the plant H xddot + C xdot + G = τ +
J_a⁻ᵀ m gives

    ξdot = A ξ + B(x) ψ,   A = [[0, I, (0)], [-K], ([R])],   B(x) = [0; H(x)⁻¹; (0)],
    ψ = w - (sat(c + w) - c),   w = H(x) K ξ,

ψ the dead zone of the feedback torque about the offset c (e = x_d - x, so ë = -K ξ + H⁻¹ψ).

The generalized sector condition (Tarbouriech, Garcia, Gomes da Silva and Queinnec, *Stability
and Stabilization of Linear Systems with Saturating Actuators*, 2011, Lemma 1.6), with the
offset: if ``|c_i|`` <= c̄_i < τ̄, the dead zone of sat(c_i + ·) - c_i contains [-ū_i, ū_i],
ū_i = τ̄ - c̄_i, so for any Γ and every ξ with ``|(H K ξ - Γ ξ)_i|`` <= ū_i: ψ_i (ψ_i - (Γ ξ)_i)
<= 0. With W = P⁻¹, Y = Γ W and S = T⁻¹ diagonal positive, at every sampled state x:

    [[A W + W Aᵀ + 2 λ W, B S + Yᵀ], [S Bᵀ + Y, -2 S]] ⪯ 0        (V̇ <= -2λV in the set)
    [[W, W (H K)_iᵀ - Y_iᵀ], [(H K)_i W - Y_i, ū_i²]] ⪰ 0, i = 1..3   (E inside the set)

so E = {ξᵀ P ξ <= 1} is a region of attraction of ξ = 0 (V̇ < 0 in E\\{0}: the constraints hold
for every x the samples stand for, P is one matrix). The SDP maximises the ball of position
errors {‖e‖ <= β, edot = 0, etâ = 0} inside E, with E's extent in e_j held to the room left in
the operating box along the protocol (box - max ``|x_d,j|``, at most ``ERROR_ROOM_CAP_DEG``) and its
extent in edot to ``rate_margin_deg_s``, the states c̄, H and the samples were taken over.
The headroom c̄ is the largest ``|c_i|`` over a dense sample of that set:
``|H xddot_d + C xdot + G|`` plus the resistance at the patient's interaction-torque limit
(the supervisor stops the exercise above it) through the largest row norm of J_a⁻ᵀ, one
number r̄ for all motors.

Assumptions (stated in the report): the model is exact and the resistance compensated (with
model error the origin is no equilibrium: the mismatch torque is a persistent input, the
subject of the invariant ellipsoids of (c)); the LMIs hold at the sampled states (a seeded
sample of the set, re-checked in numpy on a fresh, denser sample; states that fail are added
and the SDP solved again); the continuous-time law stands for the 1 kHz digital one (the
simulations run the digital one).

Evidence: simulations of the toolkit's own closed loop on the batch engine (the explicit
plant, the law's compiled digital tick, which agree with the Drake diagram to 1e-3°; the
motors limited to τ̄ - r̄, which is the worst case of the resistance for the headroom)
started on E's boundary and just outside it; and the largest protocol speed whose certified
ball still contains every error the supervisor lets pass (its tracking limit), searched with
lighter sample sets (``SPEED_SEARCH_SAMPLES``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from rspm_drake.analysis import error_model, setups
from rspm_drake.analysis.families import (
    LINEAR,
    UnsupportedController,
    controller_families,
    paper_families,
)
from rspm_drake.analysis.sdp import SdpRecord, normalised_max_eig, solve_recorded
from rspm_drake.control.safety import MotionThresholds
from rspm_drake.errors import ParameterError
from rspm_drake.model import protocols
from rspm_drake.model.dynamics import actuator_moment_map, task_space_dynamics_batch
from rspm_drake.model.limits import (
    DEFAULT_PATIENT_FILE,
    ROBOT_LIMITS_FILE,
    PatientProfile,
    RobotLimits,
)
from rspm_drake.model.params import RobotParams
from rspm_drake.simulation.batch import simulate_batch
from rspm_drake.simulation.metrics import error_norm_deg
from rspm_drake.simulation.scenario import ProtocolConfig, Scenario
from rspm_drake.verdicts import NOT_PROVED, NOT_SUPPORTED_SIMULATION, PROVED_SAMPLED

__all__ = [
    "SATURATION_CONTROLLERS",
    "BoundaryRun",
    "Region",
    "SaturationConfig",
    "SaturationProblem",
    "SaturationResults",
    "SpeedSearch",
    "analyse_controller",
    "analyse_saturation",
    "boundary_starts",
    "dead_zone",
    "largest_speed",
    "region_of_attraction",
    "region_verdict",
    "run_from_boundary",
    "saturation_problem",
]

# the paper's controllers whose certificate valid everywhere is a linear one: a static linear
# feedback at zero error, which the sector condition below needs (CTC and the PC)
SATURATION_CONTROLLERS = tuple(
    f.controller for f in paper_families().values() if f.primary and f.structure == LINEAR
)
ERROR_ROOM_CAP_DEG = 10.0  # E's extent in each e_j at most this (the runs' divergence limit)
CONVERGED_DEG = 0.05  # a run converged: ‖e‖ below this at its end (and no failure)
SETTLE_S = 3.0  # the runs go on this long past the protocol's end, holding its last pose


@dataclass(frozen=True)
class SaturationConfig:
    """The saturation analysis: limits, protocol, sample sets, simulations (units in names).

    ``torque_limit_nm`` None: the robot's peak torque (``ROBOT_LIMITS_FILE``);
    ``resistance_nm`` None: the default patient's interaction-torque limit;
    ``speed_deg_s`` None: the protocol's default speed (3/4 of the patient's);
    ``required_error_deg`` None: the supervisor's tracking-error limit.
    """

    torque_limit_nm: float | None = None
    resistance_nm: float | None = None
    speed_deg_s: float | None = None
    directions: tuple = ("dorsiflexion", "plantarflexion")
    rate_margin_deg_s: float = 90.0  # E's extent in each edot_j, deg/s
    decay_rate: float = 0.02  # λ: V decreases at least at 2λ inside E, 1/s
    required_error_deg: float | None = None
    n_headroom: int = 20000  # states of the dense sample c̄ and r̄ are taken over
    n_lmi: int = 32  # states of the first SDP
    n_check: int = 2000  # fresh states of the numpy re-check
    max_rounds: int = 8  # SDP solves, adding the states that fail the re-check
    sim_torque_directions: int = 3  # starts where motor 1, 2, 3's feedback torque is largest
    sim_random_directions: int = 2  # seeded (e, edot) directions beside those
    sim_scales: tuple = (1.0, 1.1, 2.0)  # start at these multiples of the boundary
    speed_search: bool = True  # search the largest certified protocol speed
    speed_limit_deg_s: float = 1000.0  # the speed search stops here, deg/s
    speed_tolerance_deg_s: float = 10.0
    seed: int = 0

    def __post_init__(self):
        for name in ("rate_margin_deg_s", "decay_rate", "speed_limit_deg_s",
                     "speed_tolerance_deg_s"):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} = {value!r} is not valid; expected > 0")
        for name in ("n_headroom", "n_lmi", "n_check", "max_rounds"):
            if int(getattr(self, name)) < 1:
                raise ParameterError(f"{name} = {getattr(self, name)!r}; expected >= 1")
        if not self.sim_scales or min(self.sim_scales) < 1.0:
            raise ParameterError(
                f"sim_scales = {self.sim_scales!r}; expected multiples >= 1 of the boundary"
            )

    @classmethod
    def brief(cls) -> SaturationConfig:
        """The regions and the runs from the torque-worst boundary points and just outside
        them, without the speed search (``rspm verify --quick``)."""
        return cls(sim_random_directions=0, sim_scales=(1.0, 1.1), speed_search=False)

    @classmethod
    def quick(cls) -> SaturationConfig:
        """Small sample sets and few simulations (tests and ``rspm verify --smoke``)."""
        return cls(n_headroom=2000, n_lmi=8, n_check=100, sim_torque_directions=1,
                   sim_random_directions=0, sim_scales=(1.0,), speed_search=False)  # fmt: skip

    def robot_limits(self) -> RobotLimits:
        return RobotLimits.from_yaml(ROBOT_LIMITS_FILE)

    def patient(self) -> PatientProfile:
        return PatientProfile.from_yaml(DEFAULT_PATIENT_FILE)

    def torque_limit(self) -> float:
        """τ̄, N·m per motor."""
        if self.torque_limit_nm is None:
            return self.robot_limits().peak_torque_nm
        return float(self.torque_limit_nm)

    def resistance(self) -> float:
        """The resistance moment the headroom must leave room for, N·m."""
        if self.resistance_nm is None:
            return self.patient().interaction_torque_limit_nm
        return float(self.resistance_nm)

    def required_error(self) -> float:
        """The ball of position errors the certified region must contain, deg."""
        if self.required_error_deg is None:
            return MotionThresholds().tracking_error_deg
        return float(self.required_error_deg)

    def protocol(self, speed_deg_s: float | None = None) -> ProtocolConfig:
        """The ROM exercise (one repetition of ``directions``) at ``speed_deg_s``."""
        speed = self.speed_deg_s if speed_deg_s is None else speed_deg_s
        return ProtocolConfig(
            kind="rom_exercise", directions=tuple(self.directions), repetitions=1,
            speed_deg_s=speed,
        )  # fmt: skip

    def trajectory(self, speed_deg_s: float | None = None) -> protocols.SegmentedTrajectory:
        """The protocol's desired motion (at any speed: the patient's limit is not applied)."""
        speed = self.speed_deg_s if speed_deg_s is None else speed_deg_s
        return protocols.rom_exercise(self.patient(), tuple(self.directions), 1, speed_deg_s=speed)


# -- the problem: samples, headroom, the loop's matrices ------------------------------------------
@dataclass(frozen=True)
class SaturationProblem:
    """One controller's saturated loop over the sampled states of one protocol.

    ``A`` (n, n) the unsaturated error dynamics; ``K`` (3, n) the law's feedback;
    ``H`` (N, 3, 3) at the LMI's sample states, ``H_check`` at the re-check's, ``H_start``
    (3, 3) at the protocol's start;
    ``headroom`` ū (3,) N·m; ``feedforward`` max ``|H xddot_d + C xdot + G|`` (3,), ``resistance``
    r̄ N·m; ``error_room`` (3,) E's allowed extent in e, rad; ``rate_room`` in edot, rad/s;
    ``base`` the scenario run whose controller it is (its runs from the boundary start there).
    """

    controller: str
    speed_deg_s: float
    A: np.ndarray
    K: np.ndarray
    H: np.ndarray
    H_check: np.ndarray
    H_start: np.ndarray
    torque_limit_nm: float
    feedforward: np.ndarray
    resistance: float
    error_room: np.ndarray
    rate_room: float
    decay_rate: float
    base: Scenario

    @property
    def size(self) -> int:
        return self.A.shape[0]

    @property
    def headroom(self) -> np.ndarray:
        return self.torque_limit_nm - self.resistance - self.feedforward

    def input_map(self, h: np.ndarray) -> np.ndarray:
        """B(x) (N, n, 3) for the stack H (N, 3, 3)."""
        b = np.zeros((len(h), self.size, 3))
        b[:, 3:6, :] = np.linalg.inv(h)
        return b

    def feedback_torque(self, h: np.ndarray) -> np.ndarray:
        """H(x) K (N, 3, n): the feedback torque w = H K ξ."""
        return h @ self.K[None]

    def scale(self) -> np.ndarray:
        """Coordinates of the SDP: e in its room, edot in its room, etâ as is."""
        d = np.concatenate([self.error_room, np.full(3, self.rate_room)])
        return np.concatenate([d, np.ones(self.size - 6)]) if self.size > 6 else d


def _sample_states(trajectory, error_room, rate_room, n: int, rng) -> tuple:
    """(x, xdot, xddot_d) at n states: a random time of the protocol, x and xdot perturbed
    uniformly within the rooms (the first tenth unperturbed)."""
    t = rng.uniform(0.0, trajectory.duration_s, n)
    x, xdot, xddot = trajectory.evaluate(t)
    keep = max(n // 10, 1)
    x[keep:] += rng.uniform(-1.0, 1.0, (n - keep, 3)) * error_room
    xdot[keep:] += rng.uniform(-1.0, 1.0, (n - keep, 3)) * rate_room
    return x, xdot, xddot


def saturation_problem(
    controller: str | Scenario,
    params: RobotParams,
    config: SaturationConfig,
    speed_deg_s: float | None = None,
) -> SaturationProblem:
    """The saturated loop of ``controller`` on the protocol at ``speed_deg_s`` (default
    ``config``'s), with its headroom and samples: a paper controller by name ("ctc" or "pc",
    the shipped Table III gains), or the controller of any scenario run whose primary family
    is linear (a static linear feedback at zero error, which the sector condition needs).

    Parameters
    ----------
    controller : str or Scenario
        A name of ``SATURATION_CONTROLLERS`` or a scenario run.
    params : RobotParams
        The plant's robot (the controller's model is exact).
    config : SaturationConfig
        The limits, protocol, rooms, sample sizes and seed.
    speed_deg_s : float, optional
        The protocol's peak speed, deg/s.

    Raises
    ------
    ParameterError
        An unknown controller or one without a linear primary family (the message says
        why), or the protocol leaves no room in the operating box.
    """
    if isinstance(controller, str):
        if controller not in SATURATION_CONTROLLERS:
            raise ParameterError(
                f"controller = {controller!r} is not valid; expected one of "
                f"{list(SATURATION_CONTROLLERS)}"
            )
        base = setups.paper_scenario(setups.CONTROLLER_SCENARIO, controller)
    else:
        base = controller
    setup = setups.ControllerSetup.from_scenario(base)
    found = controller_families(setup)
    if isinstance(found, UnsupportedController) or found[0].structure != LINEAR:
        why = found.reason if isinstance(found, UnsupportedController) else found[0].title
        raise ParameterError(
            f"controller {setup.name!r}: the saturation analysis needs a static linear "
            f"feedback at zero error as its certificate valid everywhere; not supported: {why}"
        )
    feedback, _ = setups.law_feedback(setup)
    a = error_model.error_family(found[0], np.eye(3)[None]).A[0]  # the loop at Δ = I
    trajectory = config.trajectory(speed_deg_s)
    box = math.radians(config.robot_limits().operating_box_deg)
    peak = np.abs(trajectory.evaluate(np.linspace(0, trajectory.duration_s, 4001))[0]).max(0)
    error_room = np.minimum(box - peak, math.radians(ERROR_ROOM_CAP_DEG))
    if error_room.min() <= 0.0:
        raise ParameterError(
            f"the protocol reaches {np.degrees(peak).round(2).tolist()} deg: no room left in "
            f"the ±{config.robot_limits().operating_box_deg:g}° operating box"
        )
    rate_room = math.radians(config.rate_margin_deg_s)
    rng = np.random.default_rng(config.seed)
    x, xdot, xddot = _sample_states(trajectory, error_room, rate_room, config.n_headroom, rng)
    h, c, g = task_space_dynamics_batch(params, x, xdot)
    torque = np.einsum("nij,nj->ni", h, xddot) + np.einsum("nij,nj->ni", c, xdot) + g
    rows = min(config.n_headroom, 400)  # J_a⁻ᵀ varies slowly: a subset of the states
    moment_map = np.array([actuator_moment_map(params, xi) for xi in x[:rows]])
    resistance = config.resistance() * float(np.linalg.norm(moment_map, axis=2).max())
    h_lmi = task_space_dynamics_batch(params, *_sample_states(
        trajectory, error_room, rate_room, config.n_lmi, rng)[:2])[0]  # fmt: skip
    h_check = task_space_dynamics_batch(params, *_sample_states(
        trajectory, error_room, rate_room, config.n_check, rng)[:2])[0]  # fmt: skip
    start = trajectory.evaluate(np.zeros(1))
    h_start = task_space_dynamics_batch(params, start[0], start[1])[0][0]
    return SaturationProblem(
        setup.name, float(trajectory_speed(config, speed_deg_s)), a, feedback, h_lmi, h_check,
        h_start, config.torque_limit(), np.abs(torque).max(axis=0), resistance, error_room,
        rate_room, config.decay_rate, base,
    )  # fmt: skip


def trajectory_speed(config: SaturationConfig, speed_deg_s: float | None) -> float:
    """The protocol's peak speed, deg/s (the default: 3/4 of the patient's limit)."""
    speed = config.speed_deg_s if speed_deg_s is None else speed_deg_s
    return 0.75 * config.patient().max_speed_deg_s if speed is None else float(speed)


# -- the region: SDP and re-check -----------------------------------------------------------------
@dataclass(frozen=True)
class Region:
    """The certified region E = {ξᵀ P ξ <= 1} of one problem (None fields: none found).

    ``ball_deg`` β, the radius of the ball of position errors (edot = 0, etâ = 0) inside E;
    ``extent`` (n,) E's half-width along each coordinate of ξ (rad, rad/s, rad/s²);
    ``gamma`` Γ, ``sector`` T (3,); ``recheck`` the worst normalised LMI eigenvalue over the
    LMI's and the re-check's states (< 0: certified, <= 0 within round-off for the bounds);
    ``records`` every SDP.
    """

    problem: SaturationProblem
    P: np.ndarray | None
    gamma: np.ndarray | None
    sector: np.ndarray | None
    ball_deg: float
    recheck: float
    records: tuple[SdpRecord, ...]
    status: str

    @property
    def certified(self) -> bool:
        return self.P is not None and self.recheck < 0.0

    @property
    def extent(self) -> np.ndarray:
        if self.P is None:
            return np.full(self.problem.size, np.nan)
        return np.sqrt(np.diag(np.linalg.inv(self.P)))

    def value(self, xi: np.ndarray) -> np.ndarray:
        """V = ξᵀ P ξ for ξ (..., n)."""
        return np.einsum("...i,ij,...j->...", xi, self.P, xi)


def _scaled_lmis(problem: SaturationProblem, w, y, s, h) -> tuple[np.ndarray, list]:
    """The decrease LMIs (N, n+3, n+3) and for each motor the sector LMIs (N, n+1, n+1) at
    the states of the stack h, in the SDP's scaled coordinates ζ = D⁻¹ξ
    (``problem.scale()``; congruent to the original LMIs, so their signs are those of the
    original ones, and their entries are O(1)). ``w``, ``y`` are the scaled W and Y."""
    n, lam = problem.size, problem.decay_rate
    d = problem.scale()
    a_s = problem.A * d[None, :] / d[:, None]
    b_s = problem.input_map(h) / d[None, :, None]
    k_s = problem.feedback_torque(h) * d[None, None, :]
    top = a_s @ w + w @ a_s.T + 2.0 * lam * w
    corner = b_s * s[None, None, :] + y.T[None]
    decrease = np.zeros((len(h), n + 3, n + 3))
    decrease[:, :n, :n] = top
    decrease[:, :n, n:] = corner
    decrease[:, n:, :n] = np.swapaxes(corner, 1, 2)
    decrease[:, n:, n:] = -2.0 * np.diag(s)
    sectors = []
    for i in range(3):
        row = k_s[:, i, :] @ w - y[i][None]  # (N, n)
        sector = np.zeros((len(h), n + 1, n + 1))
        sector[:, :n, :n] = w
        sector[:, :n, n] = row
        sector[:, n, :n] = row
        sector[:, n, n] = problem.headroom[i] ** 2
        sectors.append(sector)
    return decrease, sectors


def lmi_values(problem: SaturationProblem, w, y, s, h) -> tuple[np.ndarray, np.ndarray]:
    """Per state of the stack h: the worst normalised eigenvalue of the decrease LMI and of
    the negated sector LMIs (each must be < 0; :func:`_scaled_lmis`).

    Parameters
    ----------
    problem : SaturationProblem
        The saturated loop.
    w : (n, n) array
        W = P⁻¹ in the SDP's scaled coordinates ζ = D⁻¹ξ (``problem.scale()``).
    y : (3, n) array
        Y = Γ W, scaled likewise.
    s : (3,) array
        The diagonal of S = T⁻¹.
    h : (N, 3, 3) array
        H at the states checked.

    Returns
    -------
    tuple of array
        The decrease LMIs' values (N,) and the worst of the three sector LMIs' (N,).
    """
    decrease, sectors = _scaled_lmis(problem, w, y, s, h)
    sector = np.max([normalised_max_eig(-m) for m in sectors], axis=0)
    return normalised_max_eig(decrease), sector


def _sector_shrink(problem: SaturationProblem, w, y, s, h) -> float:
    """The largest κ <= 1 such that (κW, κY) meets every sector LMI at the states h: the
    Schur complement ū_i² - κ r W⁻¹ rᵀ (r = (H K)_i W - Y_i) must stay >= 0; scaling S by κ
    as well leaves the decrease LMIs' signs unchanged (they scale by κ)."""
    _, sectors = _scaled_lmis(problem, w, y, s, h)
    n = problem.size
    w_inv = np.linalg.inv(w)
    kappa = 1.0
    for i, sector in enumerate(sectors):
        row = sector[:, :n, n]
        quadratic = np.einsum("ni,ij,nj->n", row, w_inv, row)
        kappa = min(kappa, float(problem.headroom[i] ** 2 / quadratic.max()))
    return kappa * (1.0 - 1e-6)


def _round(problem: SaturationProblem, h: np.ndarray, h_all: np.ndarray, margin: float):
    """One SDP over the states h (module docstring), then its re-check on h_all: the record
    and the solution (scaled W, Y, S shrunk onto the sector LMIs, the decrease LMIs' values
    at h_all), or None when the solver gave no point."""
    n, d = problem.size, problem.scale()
    a_s = problem.A * d[None, :] / d[:, None]
    w, y, s = cp.Variable((n, n), symmetric=True), cp.Variable((3, n)), cp.Variable(3)
    mu = cp.Variable()
    sector_matrix = cp.diag(s)
    b_s = problem.input_map(h) / d[None, :, None]
    k_s = problem.feedback_torque(h) * d[None, None, :]
    top = a_s @ w + w @ a_s.T + 2.0 * problem.decay_rate * w
    constraints = [s >= 1e-9, w >> 0]
    for j in range(len(h)):
        corner = b_s[j] @ sector_matrix + y.T
        decrease = cp.bmat([[top, corner], [corner.T, -2.0 * sector_matrix]])
        constraints.append(decrease << -margin * np.eye(n + 3))
        for i in range(3):
            row = k_s[j, i][None] @ w - y[i][None]
            ubar = np.array([[problem.headroom[i] ** 2]])
            constraints.append(cp.bmat([[w, row.T], [row, ubar]]) >> margin * np.eye(n + 1))
    pick = np.zeros((n, 3))
    pick[0:3] = np.diag(1.0 / d[:3])  # e = D_e ζ_e: the ball in scaled coordinates
    constraints.append(cp.bmat([[mu * np.eye(3), pick.T], [pick, w]]) >> 0)
    constraints += [w[j, j] <= 1.0 for j in range(6)]  # extents within the rooms
    solution = {}

    def recheck():
        if w.value is None:
            return np.inf
        kappa = _sector_shrink(problem, w.value, y.value, s.value, h_all)
        scaled = (kappa * w.value, kappa * y.value, kappa * s.value)
        decrease, sector = lmi_values(problem, *scaled, h_all)
        solution.update(w=scaled[0], y=scaled[1], s=scaled[2], decrease=decrease)
        return float(max(decrease.max(), sector.max()))

    record = solve_recorded(
        cp.Problem(cp.Minimize(mu), constraints),
        f"saturation {problem.controller} {problem.speed_deg_s:g} deg/s ({len(h)} states)",
        recheck,
    )
    return record, (solution or None)


def region_of_attraction(
    problem: SaturationProblem, max_rounds: int = 8, margin: float = 1e-5, batch: int = 16
) -> Region:
    """The largest certified ball of position errors for ``problem`` (module docstring).

    Solved in scaled coordinates (e and edot over their rooms) with Clarabel, every LMI
    strict by ``margin``, then re-checked in numpy on every state of the LMI's and the
    re-check's samples (:func:`lmi_values`). Where a decrease LMI fails, up to ``batch`` of
    the worst such states are added and the SDP solved again (at most ``max_rounds``
    times); where only sector LMIs fail, E is shrunk until they hold (:func:`_sector_shrink`)
    before the re-check. No headroom (ū_i <= 0: the feed-forward and the resistance alone
    reach the limit) is no region.

    Parameters
    ----------
    problem : SaturationProblem
        The saturated loop and its samples.
    max_rounds : int
        SDP solves at most.
    margin : float
        Every LMI strict by this (scaled coordinates).
    batch : int
        At most this many failing states (the worst) added per round.

    Returns
    -------
    Region
        Without P (ball 0) when none is certified; ``status`` says how the last solve ended.
    """
    if problem.headroom.min() <= 0.0:
        return Region(problem, None, None, None, 0.0, np.inf, (), "no headroom")
    d = problem.scale()
    h_all = np.concatenate([problem.H, problem.H_check])
    active = np.arange(len(problem.H))
    records, status = [], "not solved"
    for _ in range(max_rounds):
        record, solution = _round(problem, h_all[active], h_all, margin)
        records.append(record)
        status = record.status
        if status not in ("optimal", "optimal_inaccurate") or solution is None:
            break
        if record.recheck < 0.0:
            w_original = d[:, None] * solution["w"] * d[None, :]
            p = np.linalg.inv(w_original)
            p = 0.5 * (p + p.T)
            ball = float(np.degrees(1.0 / math.sqrt(np.linalg.eigvalsh(p[:3, :3]).max())))
            gamma = solution["y"] * d[None, :] @ p
            return Region(
                problem, p, gamma, 1.0 / solution["s"], ball, record.recheck, tuple(records),
                status,
            )  # fmt: skip
        failing = np.flatnonzero(solution["decrease"] >= 0.0)
        if failing.size == 0 or np.isin(failing, active).all():
            status = "rejected by re-check"
            break
        worst = failing[np.argsort(solution["decrease"][failing])[::-1][:batch]]
        active = np.union1d(active, worst)
    return Region(problem, None, None, None, 0.0, np.inf, tuple(records), status)


def dead_zone(command: np.ndarray, offset: np.ndarray, limit: float) -> np.ndarray:
    """ψ = w - (sat(c + w) - c) for the feedback torque w = ``command`` about ``offset`` c.

    Parameters
    ----------
    command : array
        w, N·m per motor.
    offset : array
        c, N·m (broadcast against ``command``).
    limit : float
        τ̄, N·m: sat clips to ±τ̄.
    """
    return command - (np.clip(offset + command, -limit, limit) - offset)


# -- simulations from the boundary ----------------------------------------------------------------
@dataclass(frozen=True)
class BoundaryRun:
    """One closed-loop run started at ``scale`` × E's boundary along ``direction``.

    ``start_deg`` ‖e(0)‖ (deg), ``start_rate_deg_s`` ‖edot(0)‖; ``final_error_deg`` ‖e‖ at
    the end; ``saturated_s`` how long a motor command exceeded the limit;
    ``peak_command_nm`` the largest ``|τ_cmd|``; ``failure`` why a run stopped early ("" none).
    """

    controller: str
    direction: str
    scale: float
    start_deg: float
    start_rate_deg_s: float
    final_error_deg: float
    saturated_s: float
    peak_command_nm: float
    failure: str

    @property
    def converged(self) -> bool:
        return not self.failure and self.final_error_deg <= CONVERGED_DEG


def boundary_starts(
    region: Region, torque_directions: int = 3, random_directions: int = 0, seed: int = 0
) -> list:
    """(label, ξ0 (6,)) on the boundary of E's slice etâ = 0: for the first
    ``torque_directions`` motors the (e, edot) whose feedback torque at the protocol's start
    is largest there (where saturation bites most), and ``random_directions`` seeded
    directions.

    Parameters
    ----------
    region : Region
        A region with its P (a certified one).
    torque_directions : int
        Motors whose largest feedback torque gives a start (at most 3).
    random_directions : int
        Seeded random directions, scaled by E's extents.
    seed : int
        Their seed.

    Returns
    -------
    list of tuple
        (label, ξ0) with ξ0 = (e, edot) (6,), rad and rad/s, on the slice's boundary
        (ξ0ᵀ P[:6, :6] ξ0 = 1).
    """
    p = region.P[:6, :6]  # the slice etâ = 0 of E
    w_slice = np.linalg.inv(p)
    starts = []
    k = region.problem.feedback_torque(region.problem.H_start[None])[0][:, :6]
    for i in range(min(torque_directions, 3)):
        direction = w_slice @ k[i]
        starts.append((f"max torque, motor {i + 1}", direction))
    rng = np.random.default_rng(seed)
    for index in range(random_directions):
        starts.append((f"random {index + 1}", rng.standard_normal(6) * region.extent[:6]))
    return [(label, z / math.sqrt(z @ p @ z)) for label, z in starts]


def boundary_scenario(problem: SaturationProblem, config: SaturationConfig) -> Scenario:
    """The closed loop of the runs: the problem's scenario run (the shipped Table IV baseline's
    for a paper controller) on the explicit plant, the protocol and ``SETTLE_S`` of its last
    pose, the motors limited to τ̄ - r̄, the divergence limit at the box."""
    base = problem.base
    protocol = config.protocol(problem.speed_deg_s)
    plant = dataclasses.replace(
        base.with_plant("explicit").plant,
        motor_torque_limit_nm=problem.torque_limit_nm - problem.resistance,
    )
    limits = dataclasses.replace(base.limits, max_error_deg=config.robot_limits().operating_box_deg)
    return base.replace(
        trajectory=None, protocol=protocol, plant=plant, limits=limits,
        duration_s=protocol.build().duration_s + SETTLE_S,
    )  # fmt: skip


def run_from_boundary(
    problem: SaturationProblem, config: SaturationConfig, label: str, start, scale: float
) -> BoundaryRun:
    """Run the closed loop from ``scale`` × the boundary point ``start`` (ξ0 (6,)).

    Parameters
    ----------
    problem : SaturationProblem
        The saturated loop (its scenario, speed, limit and resistance).
    config : SaturationConfig
        The protocol and the operating box of the run (:func:`boundary_scenario`).
    label : str
        The start's name, recorded as the run's ``direction``.
    start : (6,) array
        ξ0 = (e, edot) on E's boundary, rad and rad/s (:func:`boundary_starts`).
    scale : float
        The multiple of ``start`` the run begins at.

    Returns
    -------
    BoundaryRun
        A start the batch engine refuses (a ValueError, e.g. outside the workspace) is a
        failed run with the error's message.
    """
    scenario = boundary_scenario(problem, config)
    xi0 = scale * np.asarray(start, dtype=float)
    try:
        result = simulate_batch(scenario, initial_error=xi0)
    except ValueError as e:  # a start outside the workspace is a failed run, said so
        return BoundaryRun(
            problem.controller, label, scale, float(np.degrees(np.linalg.norm(xi0[:3]))),
            float(np.degrees(np.linalg.norm(xi0[3:]))), np.inf, 0.0, 0.0, str(e),
        )  # fmt: skip
    error = error_norm_deg(result.x, result.x_d)
    limit = scenario.plant.motor_torque_limit_nm
    period = scenario.controller.period_s
    failure = "" if result.stable else result.verdict.reason
    return BoundaryRun(
        problem.controller, label, scale, float(np.degrees(np.linalg.norm(xi0[:3]))),
        float(np.degrees(np.linalg.norm(xi0[3:]))), float(error[-1]),
        float(period * np.any(np.abs(result.tau) >= limit * (1.0 - 1e-9), axis=1).sum()),
        float(np.abs(result.tau).max()), failure,
    )  # fmt: skip


# -- the largest protocol speed -------------------------------------------------------------------
@dataclass(frozen=True)
class SpeedSearch:
    """The largest protocol speed whose certified ball contains the required one.

    ``tried`` (speed deg/s, ball deg or 0, min headroom N·m) for every speed solved;
    ``largest_deg_s`` the largest certified speed found (nan: not even the slowest), within
    ``tolerance_deg_s`` of the first that fails, or ``at_limit`` when none failed below the
    search's limit.
    """

    controller: str
    required_deg: float
    tried: tuple
    largest_deg_s: float
    tolerance_deg_s: float
    at_limit: bool


# the speed search's sample sets (states of the first SDP, fresh states of the re-check)
SPEED_SEARCH_SAMPLES = {"n_lmi": 16, "n_check": 500}


def largest_speed(
    controller: str | Scenario, params: RobotParams, config: SaturationConfig
) -> SpeedSearch:
    """Double the speed from the protocol's until the certified ball shrinks below the
    required error, then bisect (each speed certified with ``SPEED_SEARCH_SAMPLES``, at most
    ``config``'s); ``controller`` as :func:`saturation_problem` takes it.

    Parameters
    ----------
    controller : str or Scenario
        A name of ``SATURATION_CONTROLLERS`` or a scenario run.
    params : RobotParams
        The plant's robot.
    config : SaturationConfig
        The required error, the search's limit and tolerance, ``max_rounds``; its sample
        sizes capped by ``SPEED_SEARCH_SAMPLES``.
    """
    required = config.required_error()
    name = controller if isinstance(controller, str) else controller.controller.name
    config = dataclasses.replace(
        config, **{k: min(v, getattr(config, k)) for k, v in SPEED_SEARCH_SAMPLES.items()}
    )
    tried = []

    def certified(speed: float) -> bool:
        problem = saturation_problem(controller, params, config, speed)
        region = region_of_attraction(problem, config.max_rounds)
        tried.append((speed, region.ball_deg if region.certified else 0.0,
                      float(problem.headroom.min())))  # fmt: skip
        return region.certified and region.ball_deg >= required

    low = trajectory_speed(config, None)
    if not certified(low):
        return SpeedSearch(name, required, tuple(tried), math.nan,
                           config.speed_tolerance_deg_s, False)  # fmt: skip
    high = low
    while True:
        high = min(2.0 * high, config.speed_limit_deg_s)
        if not certified(high):
            break
        low = high
        if high >= config.speed_limit_deg_s:
            return SpeedSearch(name, required, tuple(sorted(tried)), low,
                               config.speed_tolerance_deg_s, True)  # fmt: skip
    while high - low > config.speed_tolerance_deg_s:
        middle = 0.5 * (low + high)
        if certified(middle):
            low = middle
        else:
            high = middle
    return SpeedSearch(name, required, tuple(sorted(tried)), low,
                       config.speed_tolerance_deg_s, False)  # fmt: skip


# -- the stage ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SaturationResults:
    """Per controller: the region at the protocol's speed, the runs from its boundary and the
    largest certified speed."""

    config: SaturationConfig
    regions: dict  # controller -> Region
    runs: dict  # controller -> list[BoundaryRun]
    speeds: dict  # controller -> SpeedSearch (empty without the speed search)


def analyse_saturation(
    params: RobotParams, config: SaturationConfig | None = None, progress=None
) -> SaturationResults:
    """The region of attraction of CTC and the PC under saturation, the runs from its boundary
    and the largest certified speed (module docstring); ``progress(message)`` if given.

    Parameters
    ----------
    params : RobotParams
        The plant's robot.
    config : SaturationConfig, optional
        Default ``SaturationConfig()``.
    progress : callable, optional
        Called with a message (str) before each stage.
    """
    config = config or SaturationConfig()
    regions, runs, speeds = {}, {}, {}
    for controller in SATURATION_CONTROLLERS:
        region, boundary, speed = analyse_controller(controller, params, config, progress)
        regions[controller], runs[controller] = region, boundary
        if speed is not None:
            speeds[controller] = speed
    return SaturationResults(config, regions, runs, speeds)


def analyse_controller(
    controller: str | Scenario, params: RobotParams, config: SaturationConfig, progress=None
) -> tuple[Region, list[BoundaryRun], SpeedSearch | None]:
    """One controller (as :func:`saturation_problem` takes it): its region at the protocol's
    speed, the runs from its boundary, and its largest certified speed (None without the
    speed search).

    Parameters
    ----------
    controller : str or Scenario
        A name of ``SATURATION_CONTROLLERS`` or a scenario run.
    params : RobotParams
        The plant's robot.
    config : SaturationConfig
        The analysis (the runs only for a certified region; the speed search if
        ``speed_search``).
    progress : callable, optional
        Called with a message (str) before each stage.
    """
    name = controller if isinstance(controller, str) else controller.controller.name
    if progress is not None:
        progress(f"verify: saturation region, {name}")
    problem = saturation_problem(controller, params, config)
    region = region_of_attraction(problem, config.max_rounds)
    runs = []
    if region.certified:
        for label, start in boundary_starts(
            region, config.sim_torque_directions, config.sim_random_directions, config.seed
        ):
            for scale in config.sim_scales:
                runs.append(run_from_boundary(problem, config, label, start, scale))
    speed = None
    if config.speed_search:
        if progress is not None:
            progress(f"verify: saturation, largest certified speed, {name}")
        speed = largest_speed(controller, params, config)
    return region, runs, speed


def region_verdict(region: Region, runs, config: SaturationConfig) -> str:
    """Proved on the sampled states when the region is certified (re-checked), holds the
    required ball and every run from its boundary (scale 1) converged; not supported by
    simulation when one of those runs did not (a contradiction of the certificate); not
    proved without such a region.

    Parameters
    ----------
    region : Region
        The region of one controller.
    runs : list of BoundaryRun
        The runs from its boundary; those at scale 1 count.
    config : SaturationConfig
        The required ball (``required_error()``, deg).

    Returns
    -------
    str
        ``PROVED_SAMPLED``, ``NOT_SUPPORTED_SIMULATION`` or ``NOT_PROVED`` of
        ``rspm_drake.verdicts``.
    """
    if not region.certified or region.ball_deg < config.required_error():
        return NOT_PROVED
    if any(not run.converged for run in runs if run.scale == 1.0):
        return NOT_SUPPORTED_SIMULATION
    return PROVED_SAMPLED
