"""The tracking error dynamics of each law under model mismatch, as uncertain linear systems.

The analyses built on them are certified with cvxpy + Clarabel (``cqlf``, ``ellipsoid``).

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
- Sampled-data variants (``*_sampled``): the same laws evaluated every T = 1 ms with a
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

from dataclasses import dataclass

import numpy as np

from rspm_drake.analysis.families import DELAY, SECTOR, Family, family_of
from rspm_drake.analysis.setups import (
    CONTROLLER_SCENARIO,
    ControllerSetup,
    law_feedback,
    paper_box,
    paper_scenario,
)
from rspm_drake.errors import ParameterError, WorkspaceError
from rspm_drake.model.dynamics import (
    inertia_mismatch,
    task_space_dynamics,
    task_space_dynamics_batch,
)
from rspm_drake.model.params import RobotParams
from rspm_drake.model.signals import DisturbanceProfile
from rspm_drake.model.trajectory import SmoothSinusoid
from rspm_drake.model.uncertainty import model_at, uniform_points
from rspm_drake.simulation.scenario import (
    Scenario,
)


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


def sector_feedbacks(setup: ControllerSetup) -> list[np.ndarray]:
    """The feedback at the vertices of the setup's sector nonlinearity (the law's
    ``sector_feedbacks``; SMC: its sat as the time-varying gain diag(k), k_i in [0, 1/phi_b],
    exact, whose vertex k = 1/phi_b is :func:`law_feedback`)."""
    return setup.law.sector_feedbacks(setup.gains)


def error_family(
    family: str | Family, delta: np.ndarray, setup: ControllerSetup | None = None
) -> ErrorFamily:
    """The error dynamics of ``family`` over the mismatch samples.

    Parameters
    ----------
    family : a family or its name (``families.family_of``); a sampled family gives the
        zero-order-hold discretization at the controller's period.
    delta : (K, 3, 3) samples of Δ = H⁻¹Ĥ.
    setup : the controller (law, gains, period) for a family given by name; default: the
        shipped scenario's controller of that family (``families.paper_families``).
    """
    found = family_of(family, setup)
    setup = found.setup
    delta = np.asarray(delta, dtype=float).reshape(-1, 3, 3)
    n_samples = delta.shape[0]
    eye, zero = np.eye(3), np.zeros((3, 3))
    if found.structure == DELAY:
        a = np.broadcast_to(eye, delta.shape) - delta
        return ErrorFamily(
            found.name, "discrete", a, np.zeros((n_samples, 3, 3)), eye,
            ("eps_1", "eps_2", "eps_3"),
        )  # fmt: skip
    if found.structure == SECTOR:
        feedbacks, adaptation = sector_feedbacks(setup), None
    else:
        feedback, adaptation = law_feedback(setup)
        feedbacks = [feedback]
    adapted = found.adapted_size
    n = 6 + adapted
    names = ("e_1", "e_2", "e_3", "edot_1", "edot_2", "edot_3")
    adapted_field = setup.law.adapted_field
    names += tuple(f"{adapted_field.replace('_', '')}_{i}" for i in range(1, adapted + 1))
    # input map of the acceleration channel: ë = -Δ (K ξ) + Δ ν
    a_list, b_list = [], []
    for k in feedbacks:
        delta_k = -delta @ k  # (K, 3, n)
        if found.sampled:
            t = setup.period_s
            phi = np.eye(n)
            phi[0:3, 3:6] = t * eye
            gamma = np.zeros((n, 3))
            gamma[0:3], gamma[3:6] = 0.5 * t * t * eye, t * eye
            a = np.broadcast_to(phi, (n_samples, n, n)).copy()
            a += gamma[None] @ delta_k
            b = gamma[None] @ delta
            if adaptation is not None:  # the adapted state by forward Euler, as the digital law
                a[:, 6:, :] += t * adaptation
        else:
            a = np.zeros((n_samples, n, n))
            a[:, 0:3, 3:6] = eye
            a[:, 3:6, :] = delta_k
            b = np.zeros((n_samples, n, 3))
            b[:, 3:6, :] = delta
            if adaptation is not None:
                a[:, 6:, :] = adaptation
        a_list.append(a)
        b_list.append(b)
    c = np.hstack([eye, zero, np.zeros((3, adapted))])
    return ErrorFamily(
        found.name, found.time, np.concatenate(a_list), np.concatenate(b_list), c, names
    )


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


def trajectory_label(trajectory) -> str:
    """e.g. "phi 20°" for a SmoothSinusoid; a protocol's trajectory by its kind."""
    if not isinstance(trajectory, SmoothSinusoid):
        return type(trajectory).__name__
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

    Parameters
    ----------
    n_box : int
        Seeded orientations uniform in the box, for Δ.
    box_deg : float
        The box's half-width on every angle, deg.
    n_trajectory : int
        Points of each trajectory for Δ, evenly spaced over [0, ``duration_s``].
    tube_deg : float
        The tube's half-width in x, deg.
    tube_rate_deg : float
        The tube's half-width in xdot, deg/s (for ν).
    n_tube : int
        Perturbed copies in the tube of each trajectory point (for Δ and for ν).
    tube_step_s : float
        The spacing of ν's samples along each trajectory, s.
    duration_s : float, optional
        The span of the trajectories sampled, s.
    seed : int
        Seed of the box sample and the tube perturbations.
    trajectories : sequence of SmoothSinusoid, optional
        The desired trajectories.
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


def dynamics_rows(params: RobotParams, X, Xdot):
    """H, C, G at each row; rows the model cannot reach come back as NaN (mask False).

    Parameters
    ----------
    params : RobotParams
        The plant's robot or a controller's model.
    X : (N, 3) array
        Orientations, rad.
    Xdot : (N, 3) array
        Rates, rad/s.

    Returns
    -------
    tuple
        H (N, 3, 3), C (N, 3, 3), G (N, 3) (Eq. (35)) and the mask (N,) of reached rows.
    """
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
    points.

    Parameters
    ----------
    radius : float
        r, the scale of the box about the nominal model (r = 1 the paper's box).
    n_random : int
        Seeded points uniform inside the scaled box.
    seed : int
        Their seed.
    box : tuple of float, optional
        The half-widths (inertia, kinematic) at r = 1 (default ``setups.paper_box()``).

    Returns
    -------
    (9 + n_random, 2) array
    """
    grid = np.array([(a, b) for a in (-1.0, 0.0, 1.0) for b in (-1.0, 0.0, 1.0)])
    rng = np.random.default_rng(seed)
    sigma = np.vstack([grid, rng.uniform(-1.0, 1.0, (n_random, 2))])
    return 1.0 + radius * sigma * np.asarray(paper_box() if box is None else box)


@dataclass(frozen=True)
class MismatchSamples:
    """Δ = H⁻¹Ĥ samples with their origin: scales (K, 2) (inertia, kinematic: the uniform
    slice) or (K, 11) (per parameter, ``MODEL_SCALES``) as asked for, x (K, 3)."""

    delta: np.ndarray
    scales: np.ndarray
    x: np.ndarray
    n_unreachable: int


class MismatchModel:
    """The plant's H at the operating set, cached, and Δ = H⁻¹Ĥ for any controller model."""

    def __init__(self, params: RobotParams, ops: OperatingSet):
        self.params, self.ops = params, ops
        h, _, _, ok = dynamics_rows(params, ops.X, np.zeros_like(ops.X))
        if not ok.all():
            raise WorkspaceError("the nominal plant cannot reach every operating-set orientation")
        self.h = h
        self._cache: dict[bytes, MismatchSamples] = {}
        self.h_tube, self.c_tube, self.g_tube, self.tube_ok = dynamics_rows(
            params, ops.X_tube, ops.Xdot_tube
        )

    def delta(self, scales: np.ndarray) -> MismatchSamples:
        """Δ at every operating-set orientation for every controller model of ``scales``:
        (inertia, kinematic) pairs of the uniform slice, or per-parameter points (multipliers
        of ``MODEL_SCALES``, ``model.uncertainty``) (cached per scale set)."""
        scales = np.atleast_2d(np.asarray(scales, dtype=float))
        key = scales.tobytes()
        if key not in self._cache:
            self._cache[key] = self._delta(scales)
        return self._cache[key]

    def _delta(self, scales: np.ndarray) -> MismatchSamples:
        deltas, origin, xs, dropped = [], [], [], 0
        scales = np.atleast_2d(scales)
        points = uniform_points(scales[:, 0], scales[:, 1]) if scales.shape[1] == 2 else scales
        for given, point in zip(scales, points, strict=True):
            model = model_at(self.params, point)
            h_hat, _, _, ok = dynamics_rows(model, self.ops.X, np.zeros_like(self.ops.X))
            dropped += int((~ok).sum())
            deltas.append(inertia_mismatch(self.h[ok], h_hat[ok]))
            origin.append(np.tile(given, (ok.sum(), 1)))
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
        h_hat, c_hat, g_hat, ok = dynamics_rows(model, ops.X_tube, ops.Xdot_tube)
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
