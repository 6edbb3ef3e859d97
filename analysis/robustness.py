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

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from scipy.linalg import expm, matrix_balance, solve_continuous_lyapunov
from scipy.optimize import minimize_scalar
from scipy.signal import lfilter

from analysis.lyapunov import BacksteppingGains
from rspm_drake.dynamics import forward_dynamics, task_space_dynamics, task_space_dynamics_batch
from rspm_drake.errors import ParameterError, WorkspaceError
from rspm_drake.params import RobotParams, perturbed
from rspm_drake.signals import DisturbanceProfile
from rspm_drake.trajectory import SmoothSinusoid

SOLVER = "CLARABEL"
PAPER_BOX = (0.30, 0.15)  # half-widths of inertia_scale and kinematic_scale (scenarios.md)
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


# -- controllers ---------------------------------------------------------------------------------
def _matrix(value) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    return float(value) * np.eye(3) if value.ndim == 0 else value


@dataclass(frozen=True, eq=False)
class ControllerSpec:
    """A task-space law of Table III by its equations (scenarios.md), for the analysis.

    Attributes
    ----------
    kind : "ctc", "smc", "smc_tde" or "pc".
    kp, kd : (3, 3) PD gains, 1/s², 1/s.
    surface : (3, 3) A of sigma = A e + edot (SMC), 1/s.
    switching : (3, 3) gamma (SMC), rad/s².
    boundary_layer : phi_b, rad/s (SMC).
    pc : the PC's gains (B, Υ, G_a, P, eps), for kind "pc".
    period_s : the digital controller's period T, s.
    """

    kind: str
    kp: np.ndarray
    kd: np.ndarray
    surface: np.ndarray = field(default_factory=lambda: np.eye(3))
    switching: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    boundary_layer: float = 0.2
    pc: BacksteppingGains | None = None
    period_s: float = 1e-3

    def __post_init__(self):
        if self.kind not in ("ctc", "smc", "smc_tde", "pc"):
            raise ParameterError(
                f"controller kind = {self.kind!r} is not valid; expected ctc, smc, smc_tde, pc"
            )
        for name in ("kp", "kd", "surface", "switching"):
            object.__setattr__(self, name, _matrix(getattr(self, name)))
        if self.kind == "pc" and self.pc is None:
            object.__setattr__(self, "pc", BacksteppingGains(kp=self.kp, kd=self.kd))
        if not self.boundary_layer > 0.0:
            raise ParameterError(f"boundary_layer = {self.boundary_layer} rad/s; expected > 0")
        if not self.period_s > 0.0:
            raise ParameterError(f"period_s = {self.period_s} s; expected > 0")


def paper_controller(kind: str) -> ControllerSpec:
    """The gains of Table III / scenarios.md for ``kind``."""
    if kind == "ctc":
        return ControllerSpec("ctc", kp=225.0, kd=225.0)
    if kind == "smc":
        return ControllerSpec("smc", kp=220.0, kd=220.0, switching=60.0, boundary_layer=0.2)
    if kind == "smc_tde":
        return ControllerSpec("smc_tde", kp=175.0, kd=175.0, switching=60.0, boundary_layer=0.2)
    if kind == "pc":
        return ControllerSpec("pc", kp=220.0, kd=220.0, pc=BacksteppingGains())
    raise ParameterError(f"controller kind = {kind!r} is not valid; expected ctc, smc, smc_tde, pc")


def family_controller(family: str) -> ControllerSpec:
    """The paper's controller behind an analysis family name of ``FAMILIES``."""
    base = family.removesuffix("_sampled")
    if base in ("smc_sector", "smc_linear"):
        return paper_controller("smc")
    return paper_controller(base)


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


def _pd_feedback(spec: ControllerSpec, gain_diag: np.ndarray | None) -> tuple:
    """(Kp_eff, Kd_eff) of the CTC-type bracket, with the SMC term as the gain diag(k)."""
    if gain_diag is None:
        return spec.kp, spec.kd
    k = spec.switching @ np.diag(gain_diag)
    return spec.kp + k @ spec.surface, spec.kd + k


def _sector_vertices(spec: ControllerSpec) -> list[np.ndarray]:
    top = 1.0 / spec.boundary_layer
    return [np.array([a, b, c]) * top for a in (0, 1) for b in (0, 1) for c in (0, 1)]


def _feedback_rows(family: str, spec: ControllerSpec) -> list[np.ndarray]:
    """The state feedback K with a - xddot_d = K ξ, one per gain vertex."""
    base = family.removesuffix("_sampled")
    if base == "pc":
        g = spec.pc
        return [np.hstack([spec.kp + g.P @ g.backstepping, spec.kd + g.P, -np.eye(3)])]
    if base == "smc_sector":
        return [np.hstack(_pd_feedback(spec, k)) for k in _sector_vertices(spec)]
    if base == "smc_linear":
        return [np.hstack(_pd_feedback(spec, np.full(3, 1.0 / spec.boundary_layer)))]
    return [np.hstack([spec.kp, spec.kd])]


def error_family(family: str, delta: np.ndarray, spec: ControllerSpec | None = None) -> ErrorFamily:
    """The error dynamics of ``family`` (one of ``FAMILIES``) over the mismatch samples.

    Parameters
    ----------
    family : analysis family; "*_sampled" gives the 1-kHz zero-order-hold discretization.
    delta : (K, 3, 3) samples of Δ = H⁻¹Ĥ.
    spec : the controller's gains (the paper's for ``family`` if None).
    """
    if family not in FAMILIES:
        raise ParameterError(f"family = {family!r} is not valid; expected one of {list(FAMILIES)}")
    spec = spec or family_controller(family)
    delta = np.asarray(delta, dtype=float).reshape(-1, 3, 3)
    n_samples = delta.shape[0]
    eye, zero = np.eye(3), np.zeros((3, 3))
    base = family.removesuffix("_sampled")
    if base == "smc_tde":
        a = np.broadcast_to(eye, delta.shape) - delta
        return ErrorFamily(
            family, "discrete", a, np.zeros((n_samples, 3, 3)), eye, ("eps_1", "eps_2", "eps_3")
        )
    feedbacks = _feedback_rows(family, spec)
    n = 9 if base == "pc" else 6
    names = ("e_1", "e_2", "e_3", "edot_1", "edot_2", "edot_3")
    if base == "pc":
        names += ("etahat_1", "etahat_2", "etahat_3")
    # input map of the acceleration channel: ë = -Δ (K ξ) + Δ ν
    a_list, b_list = [], []
    for k in feedbacks:
        delta_k = -delta @ k  # (K, 3, n)
        if family.endswith("_sampled"):
            t = spec.period_s
            phi = np.eye(n)
            phi[0:3, 3:6] = t * eye
            gamma = np.zeros((n, 3))
            gamma[0:3], gamma[3:6] = 0.5 * t * t * eye, t * eye
            a = np.broadcast_to(phi, (n_samples, n, n)).copy()
            a += gamma[None] @ delta_k
            b = gamma[None] @ delta
            if base == "pc":
                g = spec.pc
                a[:, 6:9, 0:3] += -2.0 * t * g.adaptation @ g.P @ g.backstepping
                a[:, 6:9, 3:6] += -2.0 * t * g.adaptation @ g.P
        else:
            a = np.zeros((n_samples, n, n))
            a[:, 0:3, 3:6] = eye
            a[:, 3:6, :] = delta_k
            b = np.zeros((n_samples, n, 3))
            b[:, 3:6, :] = delta
            if base == "pc":
                g = spec.pc
                a[:, 6:9, 0:3] = -2.0 * g.adaptation @ g.P @ g.backstepping
                a[:, 6:9, 3:6] = -2.0 * g.adaptation @ g.P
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
    into ``TRAJECTORY_NAMES``).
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


TRAJECTORY_NAMES = ("phi 20°", "theta 15°")


def paper_trajectories(t) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """The two desired trajectories of scenarios.md, (name, x_d, xdot_d, xddot_d) each (N, 3):
    phi 20° and theta 15°, 0.25 Hz, 1 s smooth start (``rspm_drake.trajectory``)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    return [
        ("phi 20°", *SmoothSinusoid(0, np.radians(20.0), 0.25, 1.0).evaluate(t)),
        ("theta 15°", *SmoothSinusoid(1, np.radians(15.0), 0.25, 1.0).evaluate(t)),
    ]


def joint_disturbance(t) -> np.ndarray:
    """d(t) (N, 3) of scenarios.md, N·m (``rspm_drake.signals.DisturbanceProfile``)."""
    return DisturbanceProfile().evaluate(np.atleast_1d(np.asarray(t, dtype=float)))


def operating_set(
    n_box: int = 48,
    box_deg: float = 25.0,
    n_trajectory: int = 24,
    tube_deg: float = 3.0,
    tube_rate_deg: float = 30.0,
    n_tube: int = 2,
    tube_step_s: float = 5e-3,
    duration_s: float = 12.0,
    seed: int = 0,
) -> OperatingSet:
    """The seeded operating set of the analysis.

    Δ is sampled at ``n_box`` orientations uniform in the ±``box_deg`` box, plus
    ``n_trajectory`` points of each desired trajectory, each also perturbed ``n_tube``
    times inside the tube (±``tube_deg`` in x). ν is sampled along each trajectory every
    ``tube_step_s`` (dense enough for the 0.2 s disturbance pulses), on the trajectory and
    ``n_tube`` times perturbed in the tube (±``tube_deg``, ±``tube_rate_deg`` per second).
    The tube must contain the tracking error for ν's bound to hold (checked by the report).
    """
    rng = np.random.default_rng(seed)
    box = np.radians(rng.uniform(-box_deg, box_deg, (n_box, 3)))
    coarse = np.linspace(0.0, duration_s, n_trajectory)
    x_delta = [box]
    for _, x, _, _ in paper_trajectories(coarse):
        x_delta.append(x)
        for _ in range(n_tube):
            x_delta.append(x + np.radians(rng.uniform(-tube_deg, tube_deg, x.shape)))
    dense = np.arange(0.0, duration_s + 0.5 * tube_step_s, tube_step_s)
    xs, xds, xdds, ts, labels = [], [], [], [], []
    for index, (_, x, xd, xdd) in enumerate(paper_trajectories(dense)):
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
        description=(
            f"Δ at {n_box} seeded orientations in the ±{box_deg:g}° box and "
            f"{n_trajectory} points of each of the phi 20° / theta 15° trajectories with "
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


def uncertainty_points(
    radius: float, n_random: int = 4, seed: int = 0, box=PAPER_BOX
) -> np.ndarray:
    """(inertia_scale, kinematic_scale) samples of the box scaled by ``radius``: the 3 x 3 grid
    of {-1, 0, 1}² (vertices, edge midpoints, nominal) plus ``n_random`` seeded interior
    points."""
    grid = np.array([(a, b) for a in (-1.0, 0.0, 1.0) for b in (-1.0, 0.0, 1.0)])
    rng = np.random.default_rng(seed)
    sigma = np.vstack([grid, rng.uniform(-1.0, 1.0, (n_random, 2))])
    return 1.0 + radius * sigma * np.asarray(box)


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

    def nu(
        self,
        inertia_scale: float,
        kinematic_scale: float,
        disturbance: bool = False,
        trajectory: int | None = None,
    ) -> np.ndarray:
        """ν (N, 3) at the tube states (of one trajectory if ``trajectory`` is given):
        Ĥ⁻¹ [(H - Ĥ) xddot_d + (C - Ĉ) xdot + G - Ĝ - d]; rows the model cannot reach are
        left out."""
        ops = self.ops
        model = perturbed(self.params, inertia_scale, kinematic_scale)
        h_hat, c_hat, g_hat, ok = _dynamics_rows(model, ops.X_tube, ops.Xdot_tube)
        torque = (
            np.einsum("nij,nj->ni", self.h_tube - h_hat, ops.Xddot_tube)
            + np.einsum("nij,nj->ni", self.c_tube - c_hat, ops.Xdot_tube)
            + self.g_tube
            - g_hat
        )
        if disturbance:
            torque = torque - joint_disturbance(ops.t_tube)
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


def perimeter_points(radius: float, n: int = 16, box=PAPER_BOX) -> np.ndarray:
    """``n`` (inertia_scale, kinematic_scale) points on the boundary of the box scaled by
    ``radius`` (where a frozen destabilizing perturbation is looked for first)."""
    angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    square = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    square /= np.abs(square).max(axis=1, keepdims=True)
    return 1.0 + radius * square * np.asarray(box)


def robustness_margin(
    family_name: str,
    mismatch: MismatchModel,
    r_max: float = 2.0,
    tolerance: float = 0.01,
    search_radii=(0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0),
    n_random: int = 4,
    seed: int = 0,
    spec: ControllerSpec | None = None,
) -> RadiusResult:
    """(b) for one family: the certified radius by bisection (CQLF over the 3 x 3 grid plus
    ``n_random`` interior points of the box scaled by r, at every operating-set orientation)
    and the smallest frozen destabilizing radius on a search over the box perimeters."""

    def samples(r: float) -> MismatchSamples:
        scales = uncertainty_points(r, n_random, seed) if r > 0 else np.array([[1.0, 1.0]])
        return mismatch.delta(scales)

    def build(r: float) -> ErrorFamily:
        return error_family(family_name, samples(r).delta, spec)

    radius, failed, steps, records = certified_radius(build, r_max=r_max, tolerance=tolerance)

    def frozen(r: float):
        found = mismatch.delta(perimeter_points(r))
        return error_family(family_name, found.delta, spec), found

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
    """Δ(t) and ν(t) along one desired trajectory for one controller model (tick times t).

    x_d, xdot_d, xddot_d : (N, 3) the desired state at the ticks.
    delta : (N, 3, 3) Δ = H⁻¹Ĥ at x_d; nu : (N, 3) ν at (x_d, xdot_d, xddot_d, d(t)).
    """

    t: np.ndarray
    x_d: np.ndarray
    xdot_d: np.ndarray
    xddot_d: np.ndarray
    delta: np.ndarray
    nu: np.ndarray


def trajectory_inputs(
    params: RobotParams,
    inertia_scale: float = 1.0,
    kinematic_scale: float = 1.0,
    disturbance: bool = False,
    trajectory: int = 0,
    duration_s: float = 12.0,
    period_s: float = 1e-3,
) -> TrajectoryInputs:
    """Δ and ν at every control tick along desired trajectory ``trajectory`` (0: phi 20°,
    1: theta 15°) for the controller model ``perturbed(params, inertia_scale,
    kinematic_scale)``, with the scenarios.md joint disturbance if ``disturbance``."""
    t = np.arange(0.0, duration_s + 0.5 * period_s, period_s)
    _, x, xd, xdd = paper_trajectories(t)[trajectory]
    h, c, g = task_space_dynamics_batch(params, x, xd)
    model = perturbed(params, inertia_scale, kinematic_scale)
    h_hat, c_hat, g_hat = task_space_dynamics_batch(model, x, xd)
    torque = (
        np.einsum("nij,nj->ni", h - h_hat, xdd) + np.einsum("nij,nj->ni", c - c_hat, xd) + g - g_hat
    )
    if disturbance:
        torque = torque - joint_disturbance(t)
    nu = np.linalg.solve(h_hat, torque[..., None])[..., 0]
    return TrajectoryInputs(t, x, xd, xdd, np.linalg.solve(h, h_hat), nu)


def trajectory_blocks(family_name: str, inputs: TrajectoryInputs, block_steps: int = 10):
    """(A_blocks, B_blocks, nu) for :func:`simulate_error_system`: Δ held over blocks of
    ``block_steps`` ticks, ν per tick (continuous linear families only)."""
    n_blocks = (len(inputs.t) - 1) // block_steps
    family = error_family(family_name, inputs.delta[: n_blocks * block_steps : block_steps])
    return family.A, family.B, inputs.nu[: n_blocks * block_steps]


@dataclass(frozen=True)
class ErrorModelRun:
    """A digital (1 kHz, zero-order hold) run of one law on the error model.

    t (N+1,) s; e, edot (N+1, 3) the true errors; eta_hat (N+1, 3) the PC's estimate (zeros
    for the other laws); eta (N+1, 3) the uncertainty of Eq. (38), eta = xddot - a_r, during
    the tick that starts at t (its last row repeats the previous one).
    """

    law: str
    variant: str
    t: np.ndarray
    e: np.ndarray
    edot: np.ndarray
    eta_hat: np.ndarray
    eta: np.ndarray

    @property
    def max_error_deg(self) -> float:
        return float(np.degrees(np.linalg.norm(self.e, axis=1).max()))

    @property
    def mean_error_deg(self) -> float:
        return float(np.degrees(np.linalg.norm(self.e, axis=1).mean()))


def simulate_error_model(
    law: str,
    inputs: TrajectoryInputs,
    spec: ControllerSpec | None = None,
    variant: str = "proof",
    noise: tuple[float, float] | None = None,
    seed: int = 0,
) -> ErrorModelRun:
    """Run a law of Table III, as its equations read, on the error model along a trajectory.

    Each tick k (period T): the controller sees e, edot (plus seeded uniform noise of
    amplitudes ``noise`` = (rad, rad/s) if given) and commands a_k = xddot_d,k + f_k with
    f_k its feedback (CTC: Kp e + Kd edot; SMC: + gamma sat((A e + edot)/phi_b); PC:
    + delta_a(h, etâ) of ``variant``, etâ by forward Euler of 2 Ga h; SMC + TDE:
    a_k = u_k + a_{k-1} - xddot_{k-1} with xddot_{k-1} the backward difference of the measured
    rate, the TDE law in acceleration form with Ĥ and Ĉ xdot + Ĝ held over a tick). Over the
    tick ë = xddot_d - xddot is constant: xddot = xddot_d + Δ_k (a_k - xddot_d,k) - Δ_k ν_k,
    and e, edot are propagated exactly. This is the model the certificates are about,
    with the sat and the literal PC's s(h) kept nonlinear.
    """
    spec = spec or paper_controller(law)
    if spec.kind != law:
        raise ParameterError(f"spec is for {spec.kind!r}; expected {law!r}")
    period = spec.period_s
    n = len(inputs.t) - 1
    rng = np.random.default_rng(seed)
    e, edot = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    eta_hat, eta = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    a_previous, edot_measured_previous = None, None
    pc = spec.pc
    for k in range(n):
        e_m, edot_m = e[k], edot[k]
        if noise is not None:
            e_m = e_m + rng.uniform(-noise[0], noise[0], 3)
            edot_m = edot_m + rng.uniform(-noise[1], noise[1], 3)
        feedback = spec.kp @ e_m + spec.kd @ edot_m
        if law in ("smc", "smc_tde"):
            sigma = spec.surface @ e_m + edot_m
            feedback = feedback + spec.switching @ np.clip(sigma / spec.boundary_layer, -1, 1)
        if law == "pc":
            h = pc.P @ (-edot_m - pc.backstepping @ e_m)
            if variant == "proof":
                feedback = feedback - h - eta_hat[k]
            else:
                norm = max(float(np.linalg.norm(h)), pc.epsilon)
                feedback = feedback - h - eta_hat[k] * h / norm
            eta_hat[k + 1] = eta_hat[k] + period * 2.0 * pc.adaptation @ h
        a = inputs.xddot_d[k] + feedback
        if law == "smc_tde":
            if a_previous is not None:
                rate_change = (inputs.xdot_d[k] - inputs.xdot_d[k - 1]) - (
                    edot_m - edot_measured_previous
                )
                a = a + a_previous - rate_change / period
            edot_measured_previous = edot_m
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
    if law != "pc":
        eta_hat[:] = 0.0
    return ErrorModelRun(law, variant if law == "pc" else "", inputs.t, e, edot, eta_hat, eta)


@dataclass(frozen=True)
class ModelValidation:
    """The error model against a run of the full explicit model (same law, same model)."""

    law: str
    scales: tuple
    duration_s: float
    full_max_deg: float
    error_model_max_deg: float
    max_difference_deg: float


def explicit_model_run(
    params: RobotParams,
    inertia_scale: float,
    kinematic_scale: float,
    law: str = "ctc",
    duration_s: float = 2.0,
    substeps: int = 2,
) -> tuple[np.ndarray, np.ndarray]:
    """(t, ‖e(t)‖) of a digital (1 kHz, zero-order hold) CTC or SMC run of the full explicit
    model (``forward_dynamics`` of the nominal plant, RK4 with ``substeps`` per tick), the
    controller using ``perturbed(params, inertia_scale, kinematic_scale)``: the reference the
    error model is checked against."""
    if law not in ("ctc", "smc"):
        raise ParameterError(f"law = {law!r}; expected ctc or smc")
    spec = paper_controller(law)
    model = perturbed(params, inertia_scale, kinematic_scale)
    period = spec.period_s
    t = np.arange(0.0, duration_s + 0.5 * period, period)
    _, x_d, xdot_d, xddot_d = paper_trajectories(t)[0]
    state = np.zeros(6)
    errors = np.zeros(len(t))
    dt = period / substeps

    def rhs(s, tau):
        return np.concatenate([s[3:], forward_dynamics(params, s[:3], s[3:], tau)])

    for k in range(len(t) - 1):
        x, v = state[:3], state[3:]
        e, edot = x_d[k] - x, xdot_d[k] - v
        a = xddot_d[k] + spec.kd @ edot + spec.kp @ e
        if law == "smc":
            sigma = spec.surface @ e + edot
            a = a + spec.switching @ np.clip(sigma / spec.boundary_layer, -1.0, 1.0)
        h, c, g = task_space_dynamics(model, x, v)
        tau = h @ a + c @ v + g
        for _ in range(substeps):
            k1 = rhs(state, tau)
            k2 = rhs(state + 0.5 * dt * k1, tau)
            k3 = rhs(state + 0.5 * dt * k2, tau)
            k4 = rhs(state + dt * k3, tau)
            state = state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        errors[k + 1] = np.linalg.norm(x_d[k + 1] - state[:3])
    return t, errors


def validate_error_model(
    params: RobotParams,
    inertia_scale: float,
    kinematic_scale: float,
    law: str = "ctc",
    duration_s: float = 2.0,
) -> ModelValidation:
    """Max ‖e‖ of the error model (Δ and ν evaluated at x_d) and of the full explicit model
    for the same digital law and model, and their largest difference (degrees)."""
    _, full = explicit_model_run(params, inertia_scale, kinematic_scale, law, duration_s)
    inputs = trajectory_inputs(params, inertia_scale, kinematic_scale, duration_s=duration_s)
    run = simulate_error_model(law, inputs)
    approx = np.linalg.norm(run.e, axis=1)
    return ModelValidation(
        law,
        (inertia_scale, kinematic_scale),
        duration_s,
        float(np.degrees(full.max())),
        float(np.degrees(approx.max())),
        float(np.degrees(np.abs(full - approx).max())),
    )
