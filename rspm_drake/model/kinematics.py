"""Kinematics of the 3-RRR RSPM: inverse, passive joints, Jacobians, forward, workspace.

Conventions of rspm-model.md §1-2: x = (phi, theta, psi) XYZ Euler angles (rad) of the MP,
omega = E(x) xdot, the working mode (w_i x u_i) . v_i > 0, Thetadot = J_a omega with
J_a = +J_theta^-1 J_x (Eq. (9) with the sign fixed), J_sigma = J_a E (Eq. (12a)).

The math lives in the compiled kernels of ``_kernels.py``; this module validates inputs,
raises the toolkit's errors and returns plain numpy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rspm_drake.errors import ConvergenceError, SingularityError, WorkspaceError
from rspm_drake.model import kernels as kern
from rspm_drake.model.params import RobotParams

# Below these the pose is treated as singular (rspm-model.md §2). J_theta,ii is at most
# sin(alpha1) sin(alpha2) ~ 0.98; det J_x is ~0.5 at home.
SERIAL_SINGULARITY_TOL = 1e-3
PARALLEL_SINGULARITY_TOL = 1e-4
# The operating box and conditioning limit checked before motion (rspm-model.md §2).
DEFAULT_BOX_DEG = 30.0
DEFAULT_COND_LIMIT = 20.0


def format_pose(x) -> str:
    """An orientation x (rad) as "(phi, theta, psi) = (…°, …°, …°)" for error messages."""
    d = np.degrees(np.asarray(x, dtype=float))
    return f"(phi, theta, psi) = ({d[0]:.3f}°, {d[1]:.3f}°, {d[2]:.3f}°)"


def as_vector3(value, name: str = "x") -> np.ndarray:
    """``value`` as a finite float array of shape (3,), else ValueError naming ``name``.

    Always a fresh writable copy: the compiled kernels are typed on writability, and a
    read-only view (e.g. of Drake state) would make numba compile a second version. Called
    on every controller tick, hence the plain-float finiteness test (~1 us).
    """
    array = np.array(value, dtype=float)
    if array.shape != (3,):
        raise ValueError(f"{name} has shape {array.shape}; expected (3,)")
    a0, a1, a2 = array.tolist()
    if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)):
        raise ValueError(f"{name} = {array.tolist()} contains NaN or inf; expected finite values")
    return array


def as_states(value, name: str = "X") -> np.ndarray:
    """``value`` as a C-contiguous, writable, finite float array of shape (N, 3)."""
    array = np.ascontiguousarray(value, dtype=float)
    if not array.flags.writeable:
        array = array.copy()
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} has shape {array.shape}; expected (N, 3)")
    bad = ~np.all(np.isfinite(array), axis=1)
    if bad.any():
        row = int(np.argmax(bad))
        raise ValueError(f"{name}[{row}] = {array[row].tolist()} contains NaN or inf")
    return array


def raise_for_status(status: int, limb: int, x, ratio: float | None = None) -> None:
    """Raise the error for a kernel ``Status`` other than OK (``limb`` 0-based).

    Parameters
    ----------
    status : int
        A ``kernels.Status`` value as a kernel returned it; OK returns without raising.
    limb : int
        The failing limb, 0-based (the message names limb ``limb + 1``).
    x : (3,) array
        The orientation (phi, theta, psi) that failed, rad, for the message.
    ratio : float, optional
        The failing limb's -D_i / R_i of the loop-closure solve (``kernels.solve_theta``;
        ``|ratio|`` > 1: no real root), shown in the message when given.

    Raises
    ------
    WorkspaceError
        ``status`` is UNREACHABLE: the limb has no real solution of Eq. (4).
    """
    if kern.Status(status) == kern.Status.UNREACHABLE:
        detail = f" (|cos| = {abs(ratio):.4f} > 1)" if ratio is not None else ""
        raise WorkspaceError(
            f"orientation {format_pose(x)} is outside the workspace: "
            f"limb {limb + 1} has no real solution{detail}"
        )


@dataclass(frozen=True)
class KinematicState:
    """All kinematic quantities of the RSPM at one state (x, xdot). Arrays, SI units.

    Rows are limbs i = 1, 2, 3 (index 0, 1, 2). Body order of ``twist_*``: proximal 1,
    distal 1, proximal 2, distal 2, proximal 3, distal 3, MP.
    """

    x: np.ndarray
    xdot: np.ndarray
    theta: np.ndarray  # actuated angles Theta_i (rad)
    beta: np.ndarray  # passive angles beta_i (Eq. (7), signed about w_i)
    zeta: np.ndarray  # MP-distal joint angles about v_i (signed)
    u: np.ndarray  # (3, 3) rows u_i (Eq. (1))
    w: np.ndarray  # (3, 3) rows w_i (Eq. (2))
    v: np.ndarray  # (3, 3) rows v_i (Eq. (3))
    Q: np.ndarray  # rotation of the MP, Rx Ry Rz
    E: np.ndarray  # omega = E xdot (Eq. (10))
    E_dot: np.ndarray
    omega: np.ndarray
    J_theta_diag: np.ndarray  # (w_i x u_i) . v_i
    J_x: np.ndarray  # rows (w_i x v_i)^T
    J_sigma: np.ndarray  # Thetadot = J_sigma xdot (Eq. (11))
    J_p: np.ndarray  # betadot = J_p xdot (Eq. (14))
    J_zeta: np.ndarray  # zetadot = J_zeta xdot
    J_sigma_dot: np.ndarray
    J_p_dot: np.ndarray
    J_zeta_dot: np.ndarray
    theta_dot: np.ndarray
    beta_dot: np.ndarray
    zeta_dot: np.ndarray
    twist_angular: np.ndarray  # (7, 3, 3): d omega_body / d xdot
    twist_linear: np.ndarray  # (7, 3, 3): d v_com / d xdot
    twist_angular_dot: np.ndarray
    twist_linear_dot: np.ndarray

    @property
    def J_theta(self) -> np.ndarray:
        return np.diag(self.J_theta_diag)

    @property
    def J_a(self) -> np.ndarray:
        """Thetadot = J_a omega, J_a = J_theta^-1 J_x (Eq. (9), sign per rspm-model.md)."""
        return self.J_x / self.J_theta_diag[:, None]


def kinematic_state(params: RobotParams, x, xdot=None, check: bool = True) -> KinematicState:
    """Compute every kinematic quantity at (x, xdot).

    Parameters
    ----------
    params : RobotParams
    x : array (3,)
        MP orientation (phi, theta, psi), rad.
    xdot : array (3,), optional
        Euler-angle rates, rad/s (default zero).
    check : bool
        Raise SingularityError at serial or parallel singularities.

    Raises
    ------
    ValueError
        NaN/inf or wrong shape.
    WorkspaceError
        A limb has no real inverse-kinematic solution.
    SingularityError
        ``|J_theta,ii|`` or ``|det J_x|`` below the tolerances of this module.
    """
    x = as_vector3(x, "x")
    xdot = np.zeros(3) if xdot is None else as_vector3(xdot, "xdot")
    ints = np.zeros(2, dtype=np.int64)
    vecs = np.zeros((12, 3))
    mats = np.zeros((13, 3, 3))
    bodies = np.zeros((7, 4, 3, 3))
    kern.kinematics_into(params.packed, x, xdot, ints, vecs, mats, bodies)
    if ints[0] != kern.OK:
        raise_for_status(int(ints[0]), int(ints[1]), x, vecs[1, ints[1]])
    if check:
        check_singularity(vecs[2], mats[3], x)
    # Stored by columns: [body, kind, column, component] -> matrices (component, column).
    cols = np.transpose(bodies, (0, 1, 3, 2))
    return KinematicState(
        x=x,
        xdot=xdot,
        theta=vecs[0].copy(),
        beta=vecs[3].copy(),
        zeta=vecs[4].copy(),
        u=mats[0].copy(),
        w=mats[1].copy(),
        v=mats[2].copy(),
        Q=mats[11].copy(),
        E=mats[4].copy(),
        E_dot=mats[12].copy(),
        omega=vecs[11].copy(),
        J_theta_diag=vecs[2].copy(),
        J_x=mats[3].copy(),
        J_sigma=mats[5].copy(),
        J_p=mats[6].copy(),
        J_zeta=mats[7].copy(),
        J_sigma_dot=mats[8].copy(),
        J_p_dot=mats[9].copy(),
        J_zeta_dot=mats[10].copy(),
        theta_dot=vecs[5].copy(),
        beta_dot=vecs[6].copy(),
        zeta_dot=vecs[7].copy(),
        twist_angular=cols[:, 0].copy(),
        twist_linear=cols[:, 1].copy(),
        twist_angular_dot=cols[:, 2].copy(),
        twist_linear_dot=cols[:, 3].copy(),
    )


def check_singularity(j_theta_diag, j_x, x) -> None:
    """Raise SingularityError at a serial (J_theta) or parallel (J_x) singularity.

    Parameters
    ----------
    j_theta_diag : (3,) array
        The diagonal of J_theta, (w_i x u_i) . v_i per limb; a value <= ``SERIAL_SINGULARITY_TOL``
        (or negative: out of the working mode) is a serial singularity.
    j_x : (3, 3) array
        J_x, rows (w_i x v_i)^T; ``|det J_x|`` <= ``PARALLEL_SINGULARITY_TOL`` is a parallel
        singularity.
    x : (3,) array
        The orientation (phi, theta, psi), rad, for the message.

    Raises
    ------
    SingularityError
        Naming the limb (serial) or ``|det J_x|`` (parallel).
    """
    limb = int(np.argmin(j_theta_diag))
    if j_theta_diag[limb] <= SERIAL_SINGULARITY_TOL:
        raise SingularityError(
            f"orientation {format_pose(x)} is at a serial singularity: limb {limb + 1} has "
            f"(w x u) . v = {j_theta_diag[limb]:.3g}; the working mode needs > "
            f"{SERIAL_SINGULARITY_TOL:g}"
        )
    det = abs(np.linalg.det(j_x))
    if det <= PARALLEL_SINGULARITY_TOL:
        raise SingularityError(
            f"orientation {format_pose(x)} is at a parallel singularity: |det J_x| = {det:.3g}"
            f" <= {PARALLEL_SINGULARITY_TOL:g}"
        )


# -- the named API of rspm-model.md ---------------------------------------------------------
def actuated_axes(params: RobotParams) -> np.ndarray:
    """Rows u_i of Eq. (1), shape (3, 3)."""
    return np.array([kern.actuated_axis(params.packed, i)[0] for i in range(3)])


def intermediate_axes(params: RobotParams, theta) -> np.ndarray:
    """Rows w_i(Theta_i) of Eq. (2), shape (3, 3)."""
    theta = as_vector3(theta, "theta")
    c1, s1 = np.cos(params.alpha1), np.sin(params.alpha1)
    rows = []
    for i in range(3):
        u, a, b = (np.array(vec) for vec in kern.actuated_axis(params.packed, i))
        rows.append(c1 * u + s1 * (np.cos(theta[i]) * a + np.sin(theta[i]) * b))
    return np.array(rows)


def platform_axes(params: RobotParams, x) -> np.ndarray:
    """Rows v_i = Q v_i0 of Eq. (3), shape (3, 3)."""
    x = as_vector3(x, "x")
    q_cols = kern.euler_terms(x, np.zeros(3))[0]
    return np.array([kern.platform_axis(params.packed, i, q_cols)[0] for i in range(3)])


def rotation(x) -> np.ndarray:
    """Q(x) = Rx(phi) Ry(theta) Rz(psi)."""
    x = as_vector3(x, "x")
    return np.array(kern.euler_terms(x, np.zeros(3))[0]).T


def euler_from_rotation(rotation_matrix) -> np.ndarray:
    """XYZ Euler angles x with Q(x) = ``rotation_matrix`` (theta in (-90°, 90°)).

    The formula is the compiled one the prototype's sensor uses (``kernels.euler_from_columns``).

    Raises
    ------
    ValueError
        Not a finite 3x3 array.
    SingularityError
        theta = ±90°, where E(x) is singular.
    """
    r = np.asarray(rotation_matrix, dtype=float)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise ValueError(f"rotation_matrix must be a finite 3x3 array, got shape {r.shape}")
    if np.hypot(r[1, 2], r[2, 2]) < 1e-9:
        raise SingularityError("rotation has theta = ±90°: XYZ Euler angles are singular there")
    columns = tuple(tuple(float(v) for v in r[:, k]) for k in range(3))
    return np.array(kern.euler_from_columns(columns))


def euler_rates(x, omega) -> np.ndarray:
    """xdot = E(x)^-1 omega (Eq. (10)), omega the MP's angular velocity in the world frame,
    rad/s (the compiled closed form of ``kernels.euler_rates``)."""
    x = as_vector3(x, "x")
    omega = tuple(float(w) for w in as_vector3(omega, "omega"))
    return np.array(kern.euler_rates(float(x[0]), float(x[1]), omega))


def euler_rate_matrix(x) -> np.ndarray:
    """E(x) of Eq. (10): omega = E xdot."""
    x = as_vector3(x, "x")
    return np.array(kern.euler_terms(x, np.zeros(3))[1]).T


def inverse_kinematics(params: RobotParams, x) -> np.ndarray:
    """Actuated angles Theta (rad, shape (3,)) of orientation x in the working mode.

    Examples
    --------
    At the home pose every limb has Theta_i = 57.2026° (rspm-model.md §4):

    >>> import numpy as np
    >>> from rspm_drake.model.params import RobotParams
    >>> from rspm_drake.model.kinematics import inverse_kinematics
    >>> robot = RobotParams.paper()
    >>> np.degrees(inverse_kinematics(robot, np.zeros(3))).round(4).tolist()
    [57.2026, 57.2026, 57.2026]
    >>> x = np.radians([10.0, -5.0, 20.0])  # (phi, theta, psi)
    >>> np.degrees(inverse_kinematics(robot, x)).round(3).tolist()
    [39.522, 55.366, 45.348]
    """
    return kinematic_state(params, x).theta


def passive_angles(params: RobotParams, x) -> np.ndarray:
    """Passive angles beta_i (Eq. (7)), signed about w_i, rad."""
    return kinematic_state(params, x).beta


def passive_rates(params: RobotParams, x, xdot) -> np.ndarray:
    """betadot_i = J_p xdot (Eq. (14)).

    Parameters
    ----------
    params : RobotParams
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xdot : (3,) array
        Euler-angle rates, rad/s.

    Returns
    -------
    (3,) array
        The passive joints' rates betadot_i, rad/s, signed about w_i.

    Raises
    ------
    ValueError, WorkspaceError, SingularityError
        As :func:`kinematic_state`.
    """
    return kinematic_state(params, x, xdot).beta_dot


def jacobian_theta(params: RobotParams, x) -> np.ndarray:
    """J_theta = diag((w_i × u_i) · v_i) at orientation x: J_theta Thetadot = J_x omega."""
    return kinematic_state(params, x).J_theta


def jacobian_x(params: RobotParams, x) -> np.ndarray:
    """J_x at orientation x, rows (w_i × v_i)ᵀ: J_theta Thetadot = J_x omega."""
    return kinematic_state(params, x).J_x


def jacobian_a(params: RobotParams, x) -> np.ndarray:
    """J_a = +J_theta⁻¹ J_x at orientation x: Thetadot = J_a omega (Eq. (9), sign per
    rspm-model.md)."""
    return kinematic_state(params, x).J_a


def jacobian_sigma(params: RobotParams, x) -> np.ndarray:
    """J_sigma = J_a E (Eq. (12a)): theta_dot = J_sigma @ x_dot."""
    return kinematic_state(params, x).J_sigma


def jacobian_passive(params: RobotParams, x) -> np.ndarray:
    """J_p (Eq. (14)): beta_dot = J_p @ x_dot."""
    return kinematic_state(params, x).J_p


def singularity_measures(params: RobotParams, x) -> dict[str, float]:
    """Serial and parallel singularity measures at x (rspm-model.md §2).

    Returns ``serial`` = min_i (w_i x u_i) . v_i (> 0 in the working mode), ``parallel`` =
    ``|det J_x|`` and ``cond`` = cond(J_sigma).
    """
    state = kinematic_state(params, x, check=False)
    return {
        "serial": float(state.J_theta_diag.min()),
        "parallel": float(abs(np.linalg.det(state.J_x))),
        "cond": float(np.linalg.cond(state.J_sigma)),
    }


def check_operating_pose(
    params: RobotParams,
    x,
    box_deg: float = DEFAULT_BOX_DEG,
    cond_limit: float = DEFAULT_COND_LIMIT,
) -> None:
    """Raise WorkspaceError unless x is in the operating box and well conditioned.

    The IK alone does not bound the workspace (rspm-model.md §2): motion is limited to
    ``|phi|``, ``|theta|``, ``|psi|`` <= ``box_deg`` and cond(J_sigma) <= ``cond_limit``.

    Parameters
    ----------
    params : RobotParams
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    box_deg : float
        Half-width of the operating box on each angle, deg (default ``DEFAULT_BOX_DEG``).
    cond_limit : float
        The largest cond(J_sigma) allowed (default ``DEFAULT_COND_LIMIT``).

    Raises
    ------
    ValueError
        NaN/inf or wrong shape.
    WorkspaceError
        Outside the box (checked first), unreachable, or cond(J_sigma) > ``cond_limit``.
    SingularityError
        At a serial or parallel singularity (:func:`kinematic_state`).
    """
    x = as_vector3(x, "x")
    worst = int(np.argmax(np.abs(x)))
    if np.degrees(abs(x[worst])) > box_deg:
        name = ("phi", "theta", "psi")[worst]
        raise WorkspaceError(
            f"orientation {format_pose(x)} leaves the operating box: |{name}| = "
            f"{np.degrees(abs(x[worst])):.3f}° > {box_deg:g}°"
        )
    cond = np.linalg.cond(kinematic_state(params, x).J_sigma)  # raises at singularities
    if cond > cond_limit:
        raise WorkspaceError(
            f"orientation {format_pose(x)} is too badly conditioned: cond(J_sigma) = "
            f"{cond:.3g} > {cond_limit:g}"
        )


def forward_kinematics(
    params: RobotParams,
    theta,
    x_guess=None,
    tol: float = 1e-12,
    max_iterations: int = 50,
) -> np.ndarray:
    """Orientation x whose working-mode IK is ``theta`` (Newton on IK(x) = theta).

    Warm-start with ``x_guess`` (e.g. the previous sample) for real-time use; the default
    guess is the home pose. Converges quadratically; typically 3-5 iterations.

    Parameters
    ----------
    params : RobotParams
    theta : (3,) array
        Actuated angles Theta_i, rad (compared modulo 2 pi).
    x_guess : (3,) array, optional
        Where Newton starts, rad (default: the home pose x = 0); it must be reachable.
    tol : float
        Convergence tolerance on the norm of the angle-wrapped residual IK(x) - theta, rad.
    max_iterations : int
        Newton steps at most (each halved up to 30 times to keep the residual decreasing).

    Returns
    -------
    (3,) array
        The orientation (phi, theta, psi), rad, each angle wrapped to [-pi, pi).

    Raises
    ------
    ValueError
        NaN/inf or wrong shape.
    ConvergenceError
        No x within ``tol`` rad of satisfying IK(x) = theta (the joint angles admit no
        assembly in the working mode, or the guess is too far off).

    Examples
    --------
    The round trip of one orientation through the inverse kinematics:

    >>> import numpy as np
    >>> from rspm_drake.model.params import RobotParams
    >>> from rspm_drake.model.kinematics import forward_kinematics, inverse_kinematics
    >>> robot = RobotParams.paper()
    >>> x = np.radians([10.0, -5.0, 20.0])
    >>> theta = inverse_kinematics(robot, x)
    >>> bool(np.allclose(forward_kinematics(robot, theta), x, rtol=0.0, atol=1e-10))
    True
    """
    theta = as_vector3(theta, "theta")
    x = np.zeros(3) if x_guess is None else as_vector3(x_guess, "x_guess").copy()
    packed = params.packed
    ints = np.zeros(2, dtype=np.int64)
    vecs = np.zeros((12, 3))
    mats = np.zeros((13, 3, 3))
    bodies = np.zeros((7, 4, 3, 3))
    zero = np.zeros(3)

    def residual(x_try):
        kern.kinematics_into(packed, x_try, zero, ints, vecs, mats, bodies)
        if ints[0] != kern.OK:
            return None
        return np.angle(np.exp(1j * (vecs[0] - theta))), mats[5].copy()

    evaluated = residual(x)
    if evaluated is None:
        raise ConvergenceError(
            f"forward kinematics of Theta = {np.degrees(theta).round(4).tolist()}°: the guess "
            f"{format_pose(x)} is outside the workspace"
        )
    error, jac = evaluated
    for _ in range(max_iterations):
        norm = np.linalg.norm(error)
        if norm <= tol:
            return (x + np.pi) % (2.0 * np.pi) - np.pi
        step = np.linalg.solve(jac, error)
        # Backtracking keeps the iterate inside the workspace and the residual decreasing.
        for _ in range(30):
            trial = residual(x - step)
            if trial is not None and np.linalg.norm(trial[0]) < norm:
                x = x - step
                error, jac = trial
                break
            step = 0.5 * step
        else:
            break
    raise ConvergenceError(
        f"forward kinematics of Theta = {np.degrees(theta).round(4).tolist()}° did not converge "
        f"(residual {np.linalg.norm(error):.3g} rad after {max_iterations} iterations from "
        f"{'the home pose' if x_guess is None else 'the given guess'}); the joint angles may "
        "admit no assembly in the working mode"
    )


@dataclass(frozen=True)
class WorkspaceMap:
    """Grid over (phi, theta, psi) in degrees: reachability and conditioning."""

    phi_deg: np.ndarray
    theta_deg: np.ndarray
    psi_deg: np.ndarray
    reachable: np.ndarray  # bool, shape (len(phi), len(theta), len(psi))
    serial: np.ndarray  # min_i J_theta,ii (nan where unreachable)
    cond: np.ndarray  # cond(J_sigma) (inf where unreachable or singular)


def workspace_map(params: RobotParams, phi_deg, theta_deg, psi_deg) -> WorkspaceMap:
    """Reachability (working mode) and cond(J_sigma) on a grid of orientations.

    Parameters
    ----------
    params : RobotParams
    phi_deg, theta_deg, psi_deg : float or 1-D array
        The grid's values of each Euler angle, deg (a scalar is a grid of one value).

    Returns
    -------
    WorkspaceMap
        Arrays of shape (len(phi_deg), len(theta_deg), len(psi_deg)), indexed (phi, theta,
        psi); reachable means a real root in every limb with min J_theta,ii above
        ``SERIAL_SINGULARITY_TOL`` (parallel singularities are not tested).

    Raises
    ------
    ValueError
        A grid value is NaN or inf.
    """
    phi_deg, theta_deg, psi_deg = (
        np.atleast_1d(np.asarray(a, float)) for a in (phi_deg, theta_deg, psi_deg)
    )
    grid = np.stack(np.meshgrid(phi_deg, theta_deg, psi_deg, indexing="ij"), axis=-1)
    xs = as_states(np.radians(grid.reshape(-1, 3)), "grid")
    n = xs.shape[0]
    jtheta, theta, js = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
    status, limb = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    kern.theta_batch(params.packed, xs, theta, jtheta, js, status, limb)
    solved = status == kern.Status.OK
    serial = np.where(solved, jtheta.min(axis=1), np.nan)
    reachable = solved & (serial > SERIAL_SINGULARITY_TOL)
    cond = np.full(n, np.inf)
    if reachable.any():
        cond[reachable] = np.linalg.cond(js[reachable])
    shape = grid.shape[:3]
    return WorkspaceMap(
        phi_deg, theta_deg, psi_deg, reachable.reshape(shape), serial.reshape(shape),
        cond.reshape(shape),
    )  # fmt: skip
