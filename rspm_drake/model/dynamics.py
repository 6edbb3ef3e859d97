"""Explicit task-space dynamics of the RSPM (Eqs. (29)-(35), rspm-model.md §4-5).

tau = H(x) xddot + C(x, xdot) xdot + G(x)                                   # Eq. (34)
H = (J^T AT)^-1 J^T M J, C = (J^T AT)^-1 (J^T W M J + J^T M Jdot), G = -(J^T AT)^-1 J^T w_G
with J the 42 x 3 twist Jacobian of the seven bodies, M and W block diagonal, and
J^T AT = J_sigma^T (the motor torque acts on proximal i as the moment -tau_i u_i).

``task_space_dynamics`` and ``task_space_dynamics_batch`` evaluate these blockwise in a
compiled kernel (one pass over the bodies, exact J-dot); ``twist_jacobian`` and
``block_inertia`` expose the literal 42 x 3 / 42 x 42 objects of the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rspm_drake.errors import SingularityError, WorkspaceError
from rspm_drake.model import kernels as kern
from rspm_drake.model.kinematics import (
    as_states,
    as_vector3,
    check_singularity,
    euler_rate_matrix,
    format_pose,
    kinematic_state,
    raise_for_status,
)
from rspm_drake.model.params import RobotParams

BODY_NAMES = ("proximal_1", "distal_1", "proximal_2", "distal_2", "proximal_3", "distal_3", "mp")


def task_space_dynamics(params: RobotParams, x, xdot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """H (3, 3), C (3, 3), G (3,) of Eq. (35) at (x, xdot).

    H lives in actuator space and is not symmetric; J_sigma^T H is the symmetric positive
    definite task-space mass matrix.

    Parameters
    ----------
    params : RobotParams
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xdot : (3,) array
        Euler-angle rates, rad/s.

    Returns
    -------
    H : (3, 3) array
        kg·m² (N·m per rad/s² of xddot).
    C : (3, 3) array
        N·m·s (N·m per rad/s of xdot).
    G : (3,) array
        N·m, the motor torques that hold the pose against gravity.

    Raises
    ------
    ValueError
        NaN/inf or wrong shape. WorkspaceError for an unreachable orientation.

    Examples
    --------
    H itself is not symmetric, but J_sigma^T H is symmetric positive definite:

    >>> import numpy as np
    >>> from rspm_drake.model.params import RobotParams
    >>> from rspm_drake.model.dynamics import task_space_dynamics
    >>> from rspm_drake.model.kinematics import jacobian_sigma
    >>> robot = RobotParams.paper()
    >>> x = np.radians([10.0, -5.0, 20.0])
    >>> H, C, G = task_space_dynamics(robot, x, np.zeros(3))
    >>> M = jacobian_sigma(robot, x).T @ H
    >>> bool(np.allclose(H, H.T)), bool(np.allclose(M, M.T))
    (False, True)
    >>> bool(np.all(np.linalg.eigvalsh(M) > 0.0))
    True

    At home, the reference values of rspm-model.md §4:

    >>> H, C, G = task_space_dynamics(robot, np.zeros(3), np.zeros(3))
    >>> G.round(6).tolist()
    [0.626753, 0.626753, 0.626753]
    """
    terms = dynamics_terms(params, x, xdot)
    return terms.H, terms.C, terms.G


@dataclass(frozen=True)
class DynamicsTerms:
    """Everything a model-based controller needs at one state (x, xdot), from one kernel call."""

    x: np.ndarray
    xdot: np.ndarray
    H: np.ndarray  # Eq. (35a)
    C: np.ndarray  # Eq. (35b)
    G: np.ndarray  # Eq. (35c)
    J_sigma: np.ndarray  # Thetadot = J_sigma xdot (Eq. (12a))
    J_sigma_dot: np.ndarray  # its time derivative along xdot

    @property
    def moment_map(self) -> np.ndarray:
        """J_a^-T = J_sigma^-T E^T: a world moment m on the MP enters as J_a^-T m (§5)."""
        return np.linalg.solve(self.J_sigma.T, euler_rate_matrix(self.x).T)

    @property
    def H_dot(self) -> np.ndarray:
        """dH/dt along xdot (needed by the observer of Eq. (60)).

        With M_x = J_sigma^T H = J^T M J, dM_x/dt = C_x + C_x^T for the C_x = J_sigma^T C of
        Eq. (35b) (the angular blocks of dM/dt are Omega I - I Omega), hence
        dH/dt = J_sigma^-T (C_x + C_x^T - J_sigma_dot^T H).
        """
        return kern.inertia_rate(self.H, self.C, self.J_sigma, self.J_sigma_dot)


def dynamics_terms(params: RobotParams, x, xdot) -> DynamicsTerms:
    """H, C, G, J_sigma and J_sigma-dot at (x, xdot) (one compiled-kernel call).

    Parameters
    ----------
    params : RobotParams
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xdot : (3,) array
        Euler-angle rates, rad/s (J_sigma-dot and C are along it).

    Returns
    -------
    DynamicsTerms

    Raises
    ------
    ValueError
        NaN/inf or wrong shape.
    WorkspaceError
        A limb has no real inverse-kinematic solution at ``x``.
    """
    x = as_vector3(x, "x")
    xdot = as_vector3(xdot, "xdot")
    h, c, g = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    js, jsd = np.empty((3, 3)), np.empty((3, 3))
    status, limb = kern.dynamics_into(params.packed, x, xdot, h, c, g, js, jsd)
    if status != kern.OK:
        raise_for_status(status, limb, x)
    return DynamicsTerms(x, xdot, h, c, g, js, jsd)


def task_space_dynamics_batch(params: RobotParams, X, Xdot, return_jacobian: bool = False):
    """H (N, 3, 3), C (N, 3, 3), G (N, 3) at N states (X, Xdot each (N, 3)).

    With ``return_jacobian`` also J_sigma (N, 3, 3). Raises WorkspaceError naming the first
    unreachable row.

    Parameters
    ----------
    params : RobotParams
    X : (N, 3) array
        MP orientations (phi, theta, psi), rad, one a row.
    Xdot : (N, 3) array
        Euler-angle rates, rad/s, row by row with ``X``.
    return_jacobian : bool
        Also return J_sigma (N, 3, 3).

    Returns
    -------
    tuple of arrays
        (H, C, G), or (H, C, G, J_sigma) with ``return_jacobian``; units as
        :func:`task_space_dynamics`.

    Raises
    ------
    ValueError
        NaN/inf, a shape other than (N, 3), or ``X`` and ``Xdot`` of different shapes.
    WorkspaceError
        The first unreachable row, as "X[k]: ...".
    """
    xs = as_states(X, "X")
    xds = as_states(Xdot, "Xdot")
    if xs.shape != xds.shape:
        raise ValueError(f"X has shape {xs.shape} but Xdot has shape {xds.shape}; expected equal")
    n = xs.shape[0]
    h, c, g = np.empty((n, 3, 3)), np.empty((n, 3, 3)), np.empty((n, 3))
    js, jsd = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    status, limb = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    first_bad = kern.dynamics_batch(params.packed, xs, xds, h, c, g, js, jsd, status, limb)
    if first_bad >= 0:
        try:
            raise_for_status(status[first_bad], limb[first_bad], xs[first_bad])
        except WorkspaceError as e:
            raise WorkspaceError(f"X[{first_bad}]: {e}") from None
    return (h, c, g, js) if return_jacobian else (h, c, g)


def jacobian_sigma_batch(params: RobotParams, X) -> np.ndarray:
    """J_sigma (N, 3, 3) at N orientations, from the kinematics alone (``kernels.theta_batch``).

    Raises WorkspaceError naming the first unreachable row and its first limb without a root,
    as :func:`task_space_dynamics_batch` does.
    """
    xs = as_states(X, "X")
    n = xs.shape[0]
    theta, jtheta, js = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
    status, limb = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    kern.theta_batch(params.packed, xs, theta, jtheta, js, status, limb)
    bad = np.flatnonzero(status != kern.OK)
    if bad.size:
        k = int(bad[0])
        first_limb = int(np.argmax(np.isnan(jtheta[k])))
        try:
            raise_for_status(status[k], first_limb, xs[k])
        except WorkspaceError as e:
            raise WorkspaceError(f"X[{k}]: {e}") from None
    return js


def twist_jacobian(params: RobotParams, x, xdot=None) -> tuple[np.ndarray, np.ndarray]:
    """The 42 x 3 twist Jacobian J of Eq. (29) and its time derivative along xdot.

    Rows per body (order of ``BODY_NAMES``): [omega; v_com], world frame.

    Parameters
    ----------
    params : RobotParams
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xdot : (3,) array, optional
        Euler-angle rates, rad/s, along which J-dot is taken (default zero: J-dot = 0).

    Returns
    -------
    J, J_dot : (42, 3) arrays
        Six rows per body (angular, rad/s, then linear of the centre of mass, m/s, per unit
        xdot), and their time derivative.

    Raises
    ------
    ValueError, WorkspaceError, SingularityError
        As :func:`rspm_drake.model.kinematics.kinematic_state`.
    """
    state = kinematic_state(params, x, xdot)
    j = np.concatenate(
        [np.vstack([state.twist_angular[b], state.twist_linear[b]]) for b in range(7)]
    )
    j_dot = np.concatenate(
        [np.vstack([state.twist_angular_dot[b], state.twist_linear_dot[b]]) for b in range(7)]
    )
    return j, j_dot


def body_poses(params: RobotParams, x) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """World rotation (columns = body axes of rspm-model.md §3) and com of each body."""
    state = kinematic_state(params, x)
    c2 = np.cos(params.alpha2)
    rotations, coms = [], []
    for i in range(3):
        u, w, v = state.u[i], state.w[i], state.v[i]
        x_p = w - np.cos(params.alpha1) * u
        x_p /= np.linalg.norm(x_p)
        rotations.append(np.column_stack([x_p, np.cross(u, x_p), u]))
        coms.append(params.proximal_com_radius * (u + w) / np.linalg.norm(u + w))
        x_d = v - c2 * w
        x_d /= np.linalg.norm(x_d)
        rotations.append(np.column_stack([x_d, np.cross(w, x_d), w]))
        coms.append(params.distal_com_radius * (w + v) / np.linalg.norm(w + v))
    rotations.append(state.Q)
    coms.append(state.Q @ params.platform_com)
    return rotations, coms


def block_inertia(params: RobotParams, x, xdot=None) -> tuple[np.ndarray, np.ndarray]:
    """Block-diagonal M (42 x 42) and W (42 x 42) of Eqs. (18)-(19), world frame.

    Parameters
    ----------
    params : RobotParams
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xdot : (3,) array, optional
        Euler-angle rates, rad/s, that give each body's angular velocity in W (default zero:
        W = 0).

    Returns
    -------
    M, W : (42, 42) arrays
        Per body (order of ``BODY_NAMES``) a 6 x 6 block: in M the body's inertia about its
        centre of mass in the world frame (kg·m²), then its mass times the 3 x 3 identity
        (kg); in W the cross-product matrix of its angular velocity (rad/s), then zeros.

    Raises
    ------
    ValueError, WorkspaceError, SingularityError
        As :func:`rspm_drake.model.kinematics.kinematic_state`.
    """
    xdot = np.zeros(3) if xdot is None else xdot
    state = kinematic_state(params, x, xdot)
    rotations, _ = body_poses(params, x)
    bodies = [params.proximal, params.distal] * 3 + [params.platform]
    m = np.zeros((42, 42))
    w = np.zeros((42, 42))
    for b, (rot, body) in enumerate(zip(rotations, bodies, strict=True)):
        s = slice(6 * b, 6 * b + 6)
        m[s, s] = np.block(
            [
                [rot @ body.inertia @ rot.T, np.zeros((3, 3))],
                [np.zeros((3, 3)), body.mass * np.eye(3)],
            ]
        )
        omega_b = state.twist_angular[b] @ state.xdot
        w[6 * b : 6 * b + 3, 6 * b : 6 * b + 3] = skew(omega_b)
    return m, w


def gravity_wrench(params: RobotParams) -> np.ndarray:
    """^G w (42,): [0; m_j g] for each body (applied at the centre of mass)."""
    masses = [params.proximal.mass, params.distal.mass] * 3 + [params.platform.mass]
    return np.concatenate([np.concatenate([np.zeros(3), m * params.gravity]) for m in masses])


def skew(a) -> np.ndarray:
    """CPM(a): skew(a) @ b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def potential_energy(params: RobotParams, x) -> float:
    """V(x) = -sum_j m_j g . c_j (J)."""
    _, coms = body_poses(params, x)
    masses = [params.proximal.mass, params.distal.mass] * 3 + [params.platform.mass]
    return float(-sum(m * params.gravity @ c for m, c in zip(masses, coms, strict=True)))


def kinetic_energy(params: RobotParams, x, xdot) -> float:
    """T = 1/2 xdot^T (J^T M J) xdot (J).

    Parameters
    ----------
    params : RobotParams
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xdot : (3,) array
        Euler-angle rates, rad/s.
    """
    j, _ = twist_jacobian(params, x, xdot)
    m, _ = block_inertia(params, x)
    t = j @ as_vector3(xdot, "xdot")
    return float(0.5 * t @ m @ t)


def inertia_mismatch(H_plant, H_model) -> np.ndarray:
    """Δ = H⁻¹ Ĥ: how a controller's model of the inertia (Ĥ, Eq. (35) of the model's
    parameters) differs from the plant's (H) at the same orientations.

    Every law of the paper commands tau = Ĥ a + Ĉ xdot + Ĝ, so the plant's acceleration is
    Δ a + (terms independent of a): Δ = I for an exact model, and its spread over the
    operating set and the uncertainty box is what the robustness analyses bound.

    Parameters
    ----------
    H_plant, H_model : (3, 3) or (N, 3, 3)
        The plant's and the model's H at the same orientations.

    Returns
    -------
    (3, 3) or (N, 3, 3)
    """
    return np.linalg.solve(H_plant, H_model)


def actuator_moment_map(params: RobotParams, x) -> np.ndarray:
    """J_a^-T: a world-frame moment m on the MP enters actuator space as J_a^-T m (§5)."""
    return dynamics_terms(params, x, np.zeros(3)).moment_map


def forward_dynamics(
    params: RobotParams,
    x,
    xdot,
    tau,
    joint_disturbance=None,
    platform_moment=None,
) -> np.ndarray:
    """xddot from H xddot + C xdot + G = tau + d + J_a^-T m (rspm-model.md §5).

    Parameters
    ----------
    params : RobotParams
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xdot : (3,) array
        Euler-angle rates, rad/s.
    tau : (3,) array
        Motor torques, N·m.
    joint_disturbance : (3,) array, optional
        Joint-space disturbance d added to tau, N·m.
    platform_moment : (3,) array, optional
        External moment m on the MP about O, world frame, N·m.

    Returns
    -------
    (3,) array
        xddot, rad/s².

    Raises
    ------
    ValueError
        NaN/inf or wrong shape. WorkspaceError / SingularityError where the pose is
        unreachable or H is singular.

    Examples
    --------
    At rest, the gravity torque G holds the pose: no acceleration.

    >>> import numpy as np
    >>> from rspm_drake.model.params import RobotParams
    >>> from rspm_drake.model.dynamics import forward_dynamics, task_space_dynamics
    >>> robot = RobotParams.paper()
    >>> x, xdot = np.radians([10.0, -5.0, 20.0]), np.zeros(3)
    >>> H, C, G = task_space_dynamics(robot, x, xdot)
    >>> bool(np.allclose(forward_dynamics(robot, x, xdot, G), 0.0, atol=1e-9))
    True
    """
    x = as_vector3(x, "x")
    total = as_vector3(tau, "tau")
    if joint_disturbance is not None:
        total = total + as_vector3(joint_disturbance, "joint_disturbance")
    moment = (
        np.zeros(3) if platform_moment is None else as_vector3(platform_moment, "platform_moment")
    )
    xddot = accelerations_unchecked(params, x, as_vector3(xdot, "xdot"), total, moment)
    if not np.all(np.isfinite(xddot)):
        state = kinematic_state(params, x, check=False)
        check_singularity(state.J_theta_diag, state.J_x, x)
        raise SingularityError(f"H is singular at {format_pose(x)}")
    return xddot


def accelerations_unchecked(params: RobotParams, x, xdot, tau, moment) -> np.ndarray:
    """``forward_dynamics`` without input validation, for integrators' inner loops.

    ``x``, ``xdot``, ``tau`` (total joint torque) and ``moment`` must be writable float arrays
    of shape (3,). Raises WorkspaceError for an unreachable pose; returns NaN where H is
    singular.

    Parameters
    ----------
    params : RobotParams
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xdot : (3,) array
        Euler-angle rates, rad/s.
    tau : (3,) array
        Total joint torque (motor torques plus any joint-space disturbance), N·m.
    moment : (3,) array
        External moment on the MP about O, world frame, N·m (enters as J_a^-T moment).

    Returns
    -------
    (3,) array
        xddot, rad/s² (NaN where H is singular).
    """
    xddot = np.empty(3)
    status, limb = kern.accelerations(params.packed, x, xdot, tau, moment, xddot)
    if status != kern.OK:
        raise_for_status(status, limb, x)
    return xddot
