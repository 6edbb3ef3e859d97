"""Simulations of the uncertain linear error dynamics: worst-case inputs, bound comparisons,
the inputs along a desired trajectory and the digital error-model runs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.signal import lfilter

from rspm_drake.analysis.ellipsoid import EllipsoidResult
from rspm_drake.analysis.error_model import ErrorFamily, error_family, frozen_instability
from rspm_drake.analysis.setups import ControllerSetup
from rspm_drake.control.laws import Desired
from rspm_drake.model.dynamics import task_space_dynamics_batch
from rspm_drake.model.params import RobotParams
from rspm_drake.model.signals import UniformNoiseSequence, noise_amplitudes
from rspm_drake.simulation.scenario import Scenario


# -- simulations of the uncertain linear error dynamics ------------------------------------------
def simulate_error_system(a_blocks, b_blocks, nu, dt: float, steps_per_block: int) -> np.ndarray:
    """ξ(t) of ξdot = A_j ξ + B_j ν from ξ(0) = 0, exact for piecewise-constant ν.

    ``a_blocks`` (J, n, n) and ``b_blocks`` (J, n, m) hold over ``steps_per_block`` steps of
    ``dt`` each; ``nu`` (J · steps_per_block, m) is held over each step. Returns ξ at the
    step ends, (J · steps_per_block + 1, n). Each block is stepped in the modal coordinates
    of its transition matrix Φ = e^{A dt} (one first-order recursion per mode, scipy's
    lfilter), or step by step when Φ is not safely diagonalizable.

    Parameters
    ----------
    a_blocks : (J, n, n) array
        A_j of each block.
    b_blocks : (J, n, m) array
        B_j of each block.
    nu : (J · steps_per_block, m) array
        The input at each step (rad/s² for the error families).
    dt : float
        The step, s.
    steps_per_block : int
        Steps each (A_j, B_j) holds over.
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
    matrix powers when A is defective).

    Parameters
    ----------
    a : (n, n) array
        A.
    b : (n, m) array
        B.
    row : (n,) array
        The output row, e.g. directionᵀ C.
    taus : (N,) array
        The times τ, s; evenly spaced when A is defective (the loop steps by their spacing).

    Returns
    -------
    (N, m) array
    """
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
    (the peak-to-peak worst case). (N, m), N = horizon/dt.

    Parameters
    ----------
    a : (n, n) array
        A of the frozen system.
    b : (n, m) array
        B of the frozen system.
    c : (3, n) array
        C, which picks e out of ξ.
    nu_bar : float
        ν̄, the input's norm, rad/s².
    horizon_s : float
        T, s.
    dt : float
        The hold step, s.
    direction : (3,) array
        The direction of e(T) maximised.
    """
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

    Parameters
    ----------
    family : ErrorFamily
        A continuous-time family over the mismatch samples.
    nu_bar : float
        ν̄, rad/s².
    trajectory_blocks : tuple of arrays, optional
        (A_blocks, B_blocks, nu) of :func:`trajectory_blocks`, stepped at ``dt``.
    dt : float
        The step of the run along the trajectory (its ticks), and the largest step of the
        others, s.
    seed : int
        Seed of the switching case's samples and directions.

    Returns
    -------
    dict
        Case name -> max ‖e‖ (rad).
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
    (default the scenario's), for the plant ``params`` (default the scenario's robot).

    Parameters
    ----------
    scenario : Scenario
        One controller's run of a scenario file.
    duration_s : float, optional
        The span of the ticks, s.
    params : RobotParams, optional
        The plant's robot; the controller model is the scenario's about it.
    """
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
    ``block_steps`` ticks, ν per tick (continuous linear families only).

    Parameters
    ----------
    family_name : str
        The family (``error_family``, the shipped scenario's controller).
    inputs : TrajectoryInputs
        Δ and ν at the ticks.
    block_steps : int
        Ticks each Δ (that of the block's first tick) is held over.

    Returns
    -------
    tuple
        A_blocks (J, n, n), B_blocks (J, n, 3) and nu (J · block_steps, 3), rad/s².
    """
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
    """Run a law of ``rspm_drake.control.laws`` on the error model along a trajectory.

    Each tick k (period T of ``setup``): the law sees x = x_d - e, xdot = xdot_d - edot plus
    the noise sample k of ``noise`` (the sequence the simulation draws, so a run and its
    error model see the same noise) and commands a_k, from the pieces of its registry entry
    (``setup.law``): its ``acceleration``; for an adapted law (the PC) etâ by forward Euler
    of its ``adaptation`` rate, as its tick does; for a law with a delayed estimate (SMC +
    TDE) its ``delayed_acceleration``, a_k = u_k + a_{k-1} - xddot_{k-1} with xddot_{k-1}
    the backward difference of the measured rate (the law in acceleration form, Ĥ and
    Ĉ xdot + Ĝ held over a tick), a_0 = u_0 as the law's first tick. Over the tick
    ë = xddot_d - xddot is constant: xddot = xddot_d + Δ_k (a_k - xddot_d,k) - Δ_k ν_k, and
    e, edot are propagated exactly. This is the model the certificates are about, with the
    sat and the literal PC's s(h) kept nonlinear.

    Parameters
    ----------
    setup : ControllerSetup
        The law, gains and period T.
    inputs : TrajectoryInputs
        The desired state, Δ_k and ν_k at the ticks (:func:`trajectory_inputs`).
    noise : UniformNoiseSequence, optional
        The measurement noise (:func:`scenario_noise`); None: none.

    Returns
    -------
    ErrorModelRun
        From e = 0, edot = 0; e and edot NaN after a divergence (a component of e of 10 rad
        or more, or not finite).
    """
    law, gains, period = setup.law, setup.gains, setup.period_s
    n = len(inputs.t) - 1
    e, edot = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    eta_hat, eta = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    measured = np.full((n + 1, 6), np.nan)
    no_state = np.zeros(0)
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
        state = eta_hat[k] if law.adaptation is not None else no_state
        a = law.acceleration(gains, x_m, xdot_m, desired, state)
        if law.adaptation is not None:
            eta_hat[k + 1] = eta_hat[k] + period * law.adaptation(
                gains, x_m, xdot_m, desired, state
            )
        if law.delayed_acceleration is not None:
            if a_previous is not None:
                a = law.delayed_acceleration(a, a_previous, xdot_m, xdot_measured_previous, period)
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
    return ErrorModelRun(
        setup.name, setup.kind, setup.variant, inputs.t, e, edot, eta_hat, eta, measured
    )
