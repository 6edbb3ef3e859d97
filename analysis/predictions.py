"""What the gains and the model mismatch predict, checked against the runs by the reports:
the error-dynamics poles of each law with an exact model, the SMC + TDE's sampled spectral
radius per mismatch mode, the mismatch along a scenario's trajectory, and the PC's stiffness
margin against an over-predicting ankle model (Routh).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rspm_drake.model.params import RobotParams, with_payload
from rspm_drake.simulation.scenario import Scenario


@dataclass(frozen=True)
class ModelMismatch:
    gravity_error_nm: float  # max_i |Ĝ_i - G_i| at home, N·m
    max_eig_ratio: float  # max |eig(H^-1 Ĥ)| along the desired trajectory
    tde_eigs: np.ndarray  # eigenvalues of I - Ĥ H^-1 at home (the TDE's one-step map)


def model_mismatch(scenario: Scenario) -> ModelMismatch:
    from rspm_drake.model.dynamics import task_space_dynamics_batch

    robot = scenario.robot()
    model = scenario.controller_model(robot)
    t = np.linspace(0.0, 5.0, 201)
    x, xdot, _ = scenario.desired_trajectory().evaluate(t)
    h, _, g = task_space_dynamics_batch(robot, x, xdot)
    h_hat, _, g_hat = task_space_dynamics_batch(model, x, xdot)
    ratio = np.linalg.solve(h, h_hat)
    max_eig = float(np.abs(np.linalg.eigvals(ratio)).max())
    tde = np.linalg.eigvals(np.eye(3) - h_hat[0] @ np.linalg.inv(h[0]))
    return ModelMismatch(float(np.abs(g_hat[0] - g[0]).max()), max_eig, tde)


def error_dynamics_poles(scenario: Scenario) -> dict[str, np.ndarray]:
    """Continuous error-dynamics poles with the exact model (first diagonal gain entries).

    CTC: s² + Kd s + Kp; SMC inside its boundary layer: s² + (Kd + γ/φ) s + (Kp + γA/φ);
    PC ("proof"): s³ + (Kd + P) s² + (Kp + P B + 2 G_a P) s + 2 G_a P B (δa = -h - etâ with
    etâ integrating 2 G_a h makes the PC a PID on e).
    """
    g = scenario.gains()
    kind = scenario.controller.kind
    if kind == "ctc":
        return {"poles": np.roots([1.0, g.kd[0, 0], g.kp[0, 0]])}
    if kind in ("smc", "smc_tde"):
        k = g.switching[0, 0] / g.boundary_layer
        return {
            "poles": np.roots([1.0, g.kd[0, 0] + k, g.kp[0, 0] + k * g.surface[0, 0]]),
            "poles_outside_layer": np.roots([1.0, g.kd[0, 0], g.kp[0, 0]]),
        }
    p, b, ga = g.P[0, 0], g.backstepping[0, 0], g.adaptation[0, 0]
    return {
        "poles": np.roots([1.0, g.kd[0, 0] + p, g.kp[0, 0] + p * b + 2 * ga * p, 2 * ga * p * b])
    }


def tde_spectral_radius(lam: complex, kd: float, kp: float, period: float) -> float:
    """Spectral radius of the sampled SMC + TDE loop for one mode of the model mismatch.

    Scalar modal model on the explicit plant with a zero-order hold: per tick
    x+ = x + T v + T²/2 w, v+ = v + T w, and the TDE makes the commanded-minus-load
    acceleration w_k = lam w_{k-1} + (1 - lam)(-kd v_k - kp x_k), with lam an eigenvalue of
    I - Ĥ H^-1 (lam = 0 for an exact inertia).
    """
    r = 1.0 - lam
    a = np.array([[1.0, period, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]], dtype=complex)
    b = np.array([period**2 / 2, period, 1.0], dtype=complex)
    a += np.outer(b, np.array([-r * kp, -r * kd, 1.0 - r]))
    return float(np.abs(np.linalg.eigvals(a)).max())


def pc_stiffness_margin(scenario: Scenario) -> dict:
    """The largest destabilizing stiffness about phi the PC tolerates, N·m/deg (at home).

    The PC's "proof" law is a PID on the error (``reproduce.error_dynamics_poles``): per axis
    Ĥ-scaled s³ + a s² + b s + c with a = Kd + P, b = Kp + P B + 2 G_a P, c = 2 G_a P B. An
    LPM that over-predicts the ankle's stiffness by k (N·m/rad) adds a moment k phi that
    pushes phi further; with M and M̂ the plant's and model's task-space inertia about phi,
    M s³ + M̂ a s² + (M̂ b - k) s + M̂ c is Hurwitz (Routh) while k < M̂ b - M c / a.
    """
    from rspm_drake.model.dynamics import dynamics_terms

    gains = scenario.gains()
    p, b_gain = gains.P[0, 0], gains.backstepping[0, 0]
    kp, kd, ga = gains.kp[0, 0], gains.kd[0, 0], gains.adaptation[0, 0]
    a, b, c = kd + p, kp + p * b_gain + 2 * ga * p, 2 * ga * p * b_gain
    robot = scenario.robot()
    plant_robot = with_payload(robot, *scenario.ankle.ankle_params().foot_payload)
    model = scenario.controller_model(robot)

    def inertia(params: RobotParams) -> float:
        terms = dynamics_terms(params, np.zeros(3), np.zeros(3))
        return float((terms.J_sigma.T @ terms.H)[0, 0])

    m_plant, m_model = inertia(plant_robot), inertia(model)
    k_max = m_model * b - m_plant * c / a
    return {
        "k_max_nm_per_deg": float(np.radians(k_max)),
        "m_plant": m_plant,
        "m_model": m_model,
        "a": a,
        "b": b,
        "c": c,
    }
