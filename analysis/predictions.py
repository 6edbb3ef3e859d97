"""What the gains and the model mismatch predict, checked against the runs by the reports:
the error-dynamics poles of each law with an exact model, the SMC + TDE's sampled spectral
radius per mismatch mode, the mismatch along a scenario's trajectory, and the PC's stiffness
margin against an over-predicting ankle model (Routh).

Every prediction starts from the law's linear feedback at zero error, which the control
layer derives from the law's own commanded acceleration (``LAWS[kind].acceleration_feedback``:
a - xddot_d = K ξ and the adapted state's rate R ξ, ξ = (e, edot[, etâ])); nothing here
writes a law's gains into a polynomial by hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rspm_drake.control.laws import LinearFeedback, SmcGains, get_law, outside_boundary_layer
from rspm_drake.errors import ParameterError
from rspm_drake.model.dynamics import dynamics_terms, inertia_mismatch, task_space_dynamics_batch
from rspm_drake.model.params import RobotParams, with_payload
from rspm_drake.simulation.scenario import Scenario


@dataclass(frozen=True)
class ModelMismatch:
    """How a scenario's controller model differs from its robot (:func:`model_mismatch`)."""

    gravity_error_nm: float  # max_i |Ĝ_i - G_i| at home, N·m
    max_eig_ratio: float  # max |eig(H^-1 Ĥ)| along the desired trajectory
    tde_eigs: np.ndarray  # eigenvalues of I - Ĥ H^-1 at home (the TDE's one-step map)


def model_mismatch(scenario: Scenario) -> ModelMismatch:
    """How the scenario's controller model differs from its robot: the gravity error at
    home, the largest ``|eig(H⁻¹Ĥ)|`` along the first 5 s of the desired trajectory and the
    eigenvalues of I - ĤH⁻¹ at home."""
    robot = scenario.robot()
    model = scenario.controller_model(robot)
    t = np.linspace(0.0, 5.0, 201)
    x, xdot, _ = scenario.desired_trajectory().evaluate(t)
    h, _, g = task_space_dynamics_batch(robot, x, xdot)
    h_hat, _, g_hat = task_space_dynamics_batch(model, x, xdot)
    max_eig = float(np.abs(np.linalg.eigvals(inertia_mismatch(h, h_hat))).max())
    tde = np.linalg.eigvals(np.eye(3) - h_hat[0] @ np.linalg.inv(h[0]))
    return ModelMismatch(float(np.abs(g_hat[0] - g[0]).max()), max_eig, tde)


# -- the linear feedback of a scenario's law ------------------------------------------------------
def scenario_feedback(scenario: Scenario, outside_layer: bool = False) -> LinearFeedback:
    """The linear feedback at zero error of the scenario's law and gains (the registry's
    ``acceleration_feedback``; for SMC + TDE that of its u).

    Parameters
    ----------
    outside_layer : bool
        For the sliding-mode laws, the feedback outside the boundary layer, where the
        switching term is constant (``outside_boundary_layer``).

    Raises
    ------
    ParameterError
        ``outside_layer`` for a law without a boundary layer; the literal PC (nonlinear at
        zero error).
    """
    gains = scenario.gains()
    if outside_layer:
        if not isinstance(gains, SmcGains):
            raise ParameterError(
                f"controller {scenario.controller.name!r} has no boundary layer; expected an "
                "SMC or SMC + TDE controller"
            )
        gains = outside_boundary_layer(gains)
    return get_law(scenario.controller.kind).acceleration_feedback(gains)


def exact_model_error_matrix(feedback: LinearFeedback) -> np.ndarray:
    """A of ξdot = A ξ with an exact model (xddot = a, so ë = -(a - xddot_d) = -K ξ):
    [[0, I, 0], [-K], [R]] (the last block row only for an adapted law)."""
    n = feedback.K.shape[1]
    matrix = np.zeros((n, n))
    matrix[0:3, 3:6] = np.eye(3)
    matrix[3:6] = -feedback.K
    if feedback.R is not None:
        matrix[6:] = feedback.R
    return matrix


def axis_block(matrix: np.ndarray, axis: int = 0) -> np.ndarray:
    """The error dynamics of one axis: the rows and columns (e_i, edot_i[, etâ_i]) of an
    error matrix ordered (e, edot[, etâ]), each block of 3.

    Raises
    ------
    ParameterError
        The axis is coupled to the others (non-diagonal gains): it has no dynamics of its own.
    """
    picked = np.arange(axis, matrix.shape[0], 3)
    others = np.setdiff1d(np.arange(matrix.shape[0]), picked)
    coupling = max(
        np.abs(matrix[np.ix_(picked, others)]).max(), np.abs(matrix[np.ix_(others, picked)]).max()
    )
    if coupling > 0.0:
        raise ParameterError(
            f"axis {axis} of the error dynamics is coupled to the others (largest coupling "
            f"{coupling:.3g}); expected decoupled (diagonal) gains"
        )
    return matrix[np.ix_(picked, picked)]


def error_dynamics_poles(scenario: Scenario) -> dict[str, np.ndarray]:
    """Continuous error-dynamics poles of the first axis with the exact model.

    The eigenvalues of :func:`exact_model_error_matrix` of the law's feedback. CTC:
    s² + Kd s + Kp; SMC (and the u of SMC + TDE, whose delayed estimate is exact with an
    exact model) inside its boundary layer, "poles", and outside it, "poles_outside_layer";
    PC (proof variant): δa = -h - etâ with etâ integrating 2 G_a h makes it a PID on e.

    Raises
    ------
    ParameterError
        The literal PC (nonlinear at zero error) or coupled gains.
    """
    poles = {"poles": _axis_poles(scenario_feedback(scenario))}
    if isinstance(scenario.gains(), SmcGains):
        poles["poles_outside_layer"] = _axis_poles(scenario_feedback(scenario, outside_layer=True))
    return poles


def _axis_poles(feedback: LinearFeedback) -> np.ndarray:
    return np.linalg.eigvals(axis_block(exact_model_error_matrix(feedback)))


# -- the sampled SMC + TDE ------------------------------------------------------------------------
def sampled_tde_matrix(mismatch, feedback: np.ndarray, period: float) -> np.ndarray:
    """The one-tick map of the sampled SMC + TDE loop on the explicit plant with a
    zero-order hold, state (e_k, edot_k, ë_{k-1}).

    With Λ = I - H⁻¹Ĥ the TDE's one-step map of the acceleration error, the applied
    acceleration obeys ë_k = Λ ë_{k-1} - (I - Λ) K ξ_k (K the feedback of the law's u,
    u - xddot_d = K ξ), held over the tick: e_{k+1} = e_k + T edot_k + T²/2 ë_k,
    edot_{k+1} = edot_k + T ë_k.

    Parameters
    ----------
    mismatch : complex or (3, 3)
        Λ, or one of its eigenvalues lam (a mode: Λ = lam I).
    feedback : (3, 6)
        K of the TDE's u at zero error.
    period : float
        T, s.
    """
    eye, zero = np.eye(3), np.zeros((3, 3))
    lam = np.asarray(mismatch)
    lam = lam * eye if lam.ndim == 0 else lam
    hold = np.block([[eye, period * eye, zero], [zero, eye, zero], [zero, zero, zero]]).astype(
        complex
    )
    effect = np.vstack([0.5 * period**2 * eye, period * eye, eye])
    acceleration_row = np.hstack([-(eye - lam) @ np.asarray(feedback), lam])
    return hold + effect @ acceleration_row


def tde_spectral_radius(lam: complex, scenario: Scenario, outside_layer: bool = False) -> float:
    """Spectral radius of the sampled SMC + TDE loop of ``scenario`` for one mode ``lam``
    (an eigenvalue of I - ĤH⁻¹; 0 for an exact inertia) of the model mismatch.

    :func:`sampled_tde_matrix` with the feedback of the law's u inside its boundary layer
    (or outside it, ``outside_layer``) and the scenario's control period.

    Parameters
    ----------
    lam : complex
        The mode λ (Λ = λ I in :func:`sampled_tde_matrix`).
    scenario : Scenario
        A run of an SMC + TDE controller: its gains and control period.
    outside_layer : bool
        The feedback outside the boundary layer (:func:`scenario_feedback`).

    Returns
    -------
    float
        max ``|z|`` of the one-tick map (< 1: the sampled loop is stable in that mode).
    """
    feedback = scenario_feedback(scenario, outside_layer).K
    matrix = sampled_tde_matrix(lam, feedback, scenario.controller.period_s)
    return float(np.abs(np.linalg.eigvals(matrix)).max())


# -- the PC against an over-predicting stiffness --------------------------------------------------
def pc_stiffness_margin(scenario: Scenario) -> dict:
    """The largest destabilizing stiffness about phi the PC tolerates, N·m/deg (at home).

    The PC's proof law is a PID on the error (:func:`error_dynamics_poles`): per axis the
    characteristic polynomial of the axis block of :func:`exact_model_error_matrix`,
    s³ + a s² + b s + c. An LPM that over-predicts the ankle's stiffness by k (N·m/rad) adds
    a moment k phi that pushes phi further; with M and M̂ the plant's and model's task-space
    inertia about phi, M s³ + M̂ a s² + (M̂ b - k) s + M̂ c is Hurwitz (Routh) while
    k < M̂ b - M c / a.

    Raises
    ------
    ParameterError
        The scenario's law is not an adapted law with a PID-like cubic per axis (not the
        proof PC).
    """
    block = axis_block(exact_model_error_matrix(scenario_feedback(scenario)))
    if block.shape != (3, 3):
        raise ParameterError(
            f"controller {scenario.controller.name!r} has {block.shape[0]} error states per "
            "axis; expected 3 (e, edot, etâ) of the PC"
        )
    _, a, b, c = np.real(np.poly(block))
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
        "a": float(a),
        "b": float(b),
        "c": float(c),
    }
