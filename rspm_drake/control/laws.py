"""The four task-space tracking laws of the paper (Table III, Eqs. (36)-(56)), numpy only.

Conventions (scenarios.md): e = x_d - x, edot = xdot_d - xdot. Every law computes the
controller's model terms Ĥ(x), Ĉ(x, xdot) xdot and Ĝ(x) (Eq. (35) of a possibly perturbed
``RobotParams``) in one place, :func:`model_terms`, and the torque by Eq. (36):
tau = Ĥ a + Ĉ xdot + Ĝ with a law-specific commanded acceleration a.

| law | a (task space) |
|---|---|
| CTC | xddot_d + Kd edot + Kp e |
| SMC | the CTC a + gamma sat((A e + edot) / phi_b) |
| SMC + TDE | tau = Ĥ(x) u + [tau(t-L) - Ĥ(x(t-L)) xddot(t-L)], u = the SMC a |
| PC (STBC) | xddot_d + Kd edot + Kp e + delta_a (Eqs. (36)-(37), (53)-(54)) |

Every law has the same signature ``law(model, gains, x, xdot, desired, state, period_s)
-> (tau, new_state)``: a pure function of the controller's model, its gains, the measured
state, the desired state, its internal state (a flat array, empty for CTC and SMC) and the
control period. The digital controllers of ``controllers.py`` call these once per tick and
keep ``new_state`` as Drake discrete state; the analysis linearizes them directly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from rspm_drake.errors import ParameterError, positive_number
from rspm_drake.model.dynamics import task_space_dynamics
from rspm_drake.model.params import RobotParams

PC_VARIANTS = ("proof", "literal")
# A gain as given (scalar, diagonal (3,) or (3, 3)); stored as a read-only (3, 3) matrix.
GainLike = float | np.ndarray
CONTROLLER_KINDS = ("ctc", "smc", "smc_tde", "pc")


# -- shared pieces -------------------------------------------------------------------------
class Desired(NamedTuple):
    """Desired task-space state: x_d (rad), xdot_d (rad/s), xddot_d (rad/s²), each (3,)."""

    x: np.ndarray
    xdot: np.ndarray
    xddot: np.ndarray

    @classmethod
    def from_vector(cls, vector) -> Desired:
        """From the controllers' 9-vector input (x_d, xdot_d, xddot_d)."""
        v = np.asarray(vector, dtype=float)
        return cls(v[0:3], v[3:6], v[6:9])


class ModelTerms(NamedTuple):
    """The controller's model at the measured state (Eq. (35) with hatted parameters)."""

    H: np.ndarray  # Ĥ(x), (3, 3), actuator space
    C_xdot: np.ndarray  # Ĉ(x, xdot) xdot, (3,)
    G: np.ndarray  # Ĝ(x), (3,)


def model_terms(model: RobotParams, x, xdot) -> ModelTerms:
    """Ĥ, Ĉ xdot, Ĝ of the controller's model ``model`` at the measured (x, xdot).

    The one place where every law evaluates its model (Eq. (35)).

    Raises
    ------
    WorkspaceError, SingularityError
        The measured orientation is unreachable or singular for ``model``.
    """
    h, c, g = task_space_dynamics(model, x, xdot)
    return ModelTerms(h, c @ np.asarray(xdot, dtype=float), g)


def computed_torque(terms: ModelTerms, acceleration) -> np.ndarray:
    """tau = Ĥ a + Ĉ xdot + Ĝ (Eq. (36)), N·m."""
    return terms.H @ acceleration + terms.C_xdot + terms.G


def saturation(y) -> np.ndarray:
    """sat(y) = clip(y, -1, 1) elementwise (the boundary-layer switching function)."""
    return np.clip(y, -1.0, 1.0)


def tracking_errors(x, xdot, desired: Desired) -> tuple[np.ndarray, np.ndarray]:
    """e = x_d - x, edot = xdot_d - xdot."""
    return desired.x - x, desired.xdot - xdot


def gain_matrix(value, name: str, allow_zero: bool = False) -> np.ndarray:
    """A gain as a (3, 3) matrix: a scalar (times I), a diagonal (3,) or a full (3, 3).

    The matrix must be symmetric positive definite (semidefinite when ``allow_zero``).

    Raises
    ------
    ParameterError
        Wrong shape, non-finite, non-symmetric, or not (semi)definite; names ``name``.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        matrix = float(array) * np.eye(3)
    elif array.shape == (3,):
        matrix = np.diag(array)
    elif array.shape == (3, 3):
        matrix = array.copy()
    else:
        raise ParameterError(
            f"gain {name} has shape {array.shape}; expected a scalar, (3,) or (3, 3)"
        )
    if not np.all(np.isfinite(matrix)):
        raise ParameterError(f"gain {name} = {matrix.tolist()} is not finite")
    if np.abs(matrix - matrix.T).max() > 1e-12 * max(np.abs(matrix).max(), 1.0):
        raise ParameterError(f"gain {name} = {matrix.tolist()} is not symmetric")
    smallest = np.linalg.eigvalsh(matrix).min()
    if smallest < 0.0 or (smallest == 0.0 and not allow_zero):
        expected = ">= 0" if allow_zero else "> 0"
        raise ParameterError(
            f"gain {name} = {_format_gain(matrix)} is not valid: smallest eigenvalue "
            f"{smallest:g}; expected {expected}"
        )
    matrix.setflags(write=False)
    return matrix


def _format_gain(matrix: np.ndarray) -> str:
    if np.count_nonzero(matrix - np.diag(np.diag(matrix))) == 0:
        d = np.diag(matrix)
        return f"{d[0]:g} I" if np.all(d == d[0]) else f"diag({', '.join(f'{v:g}' for v in d)})"
    return str(matrix.tolist())


# -- CTC -----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class CtcGains:
    """Computed-torque gains (Table III: Kp = Kd = 225 I), 1/s² and 1/s."""

    kp: GainLike = 225.0
    kd: GainLike = 225.0

    def __post_init__(self):
        object.__setattr__(self, "kp", gain_matrix(self.kp, "kp"))
        object.__setattr__(self, "kd", gain_matrix(self.kd, "kd"))


def ctc_acceleration(gains, x, xdot, desired: Desired) -> np.ndarray:
    """a = xddot_d + Kd edot + Kp e (rad/s²)."""
    e, edot = tracking_errors(x, xdot, desired)
    return desired.xddot + gains.kd @ edot + gains.kp @ e


def ctc_law(model, gains: CtcGains, x, xdot, desired: Desired, state, period_s):
    """Computed-torque control: tau = Ĥ (xddot_d + Kd edot + Kp e) + Ĉ xdot + Ĝ.

    Stateless: ``state`` is empty and returned as is.
    """
    terms = model_terms(model, x, xdot)
    return computed_torque(terms, ctc_acceleration(gains, x, xdot, desired)), state


# -- SMC -----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SmcGains:
    """Sliding-mode gains (Table III, scenarios.md).

    Attributes
    ----------
    kp, kd : (3, 3)
        PD gains (220 I), 1/s², 1/s.
    surface : (3, 3)
        A of the sliding surface sigma = A e + edot (I), 1/s.
    switching : (3, 3)
        gamma, the switching gain (60 I), rad/s²; positive semidefinite.
    boundary_layer : float
        phi_b, the boundary-layer width on sigma (0.2 rad/s; not in the paper).
    """

    kp: GainLike = 220.0
    kd: GainLike = 220.0
    surface: GainLike = 1.0
    switching: GainLike = 60.0
    boundary_layer: float = 0.2

    def __post_init__(self):
        object.__setattr__(self, "kp", gain_matrix(self.kp, "kp"))
        object.__setattr__(self, "kd", gain_matrix(self.kd, "kd"))
        object.__setattr__(self, "surface", gain_matrix(self.surface, "surface"))
        object.__setattr__(
            self, "switching", gain_matrix(self.switching, "switching", allow_zero=True)
        )
        object.__setattr__(
            self, "boundary_layer", positive_number("boundary_layer", self.boundary_layer, "rad/s")
        )


def smc_acceleration(gains: SmcGains, x, xdot, desired: Desired) -> np.ndarray:
    """a = xddot_d + Kd edot + Kp e + gamma sat((A e + edot) / phi_b) (rad/s²)."""
    e, edot = tracking_errors(x, xdot, desired)
    sigma = gains.surface @ e + edot
    return (
        desired.xddot
        + gains.kd @ edot
        + gains.kp @ e
        + gains.switching @ saturation(sigma / gains.boundary_layer)
    )


def smc_law(model, gains: SmcGains, x, xdot, desired: Desired, state, period_s):
    """Sliding-mode control: the CTC law with a boundary-layer switching term in the bracket.

    Stateless: ``state`` is empty and returned as is.
    """
    terms = model_terms(model, x, xdot)
    return computed_torque(terms, smc_acceleration(gains, x, xdot, desired)), state


# -- SMC + TDE -----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SmcTdeGains(SmcGains):
    """SMC + TDE gains (Table III: Kp = Kd = 175 I, A = I; gamma = 60 I, phi_b = 0.2 rad/s)."""

    kp: GainLike = 175.0
    kd: GainLike = 175.0


# Layout of the TDE's internal state: tau(t-L), xdot(t-L), x(t-L), a flag set after the
# first tick (before it there is no history), and Ĥ(x(t-L)) by rows (kept so that each tick
# evaluates the model once).
TDE_STATE_SIZE = 19


def tde_initial_state() -> np.ndarray:
    return np.zeros(TDE_STATE_SIZE)


def smc_tde_law(model, gains: SmcTdeGains, x, xdot, desired: Desired, state, period_s):
    """SMC with time-delay estimation (scenarios.md):

    tau(t) = Ĥ(x) u + [tau(t-L) - Ĥ(x(t-L)) xddot(t-L)],  u = the SMC acceleration,

    with L = ``period_s``. The delayed term estimates everything but Ĥ xddot (Ĉ xdot + Ĝ and
    the model error) from the torque applied during the last period and the motion it
    caused: xddot(t-L) = (xdot(t) - xdot(t-L)) / L, the backward difference of the measured
    rate, which is exactly the mean acceleration over the hold interval in which tau(t-L)
    acted. On the first tick there is no history and the delayed term is the model's own
    Ĉ xdot + Ĝ.

    ``state`` = (tau(t-L), xdot(t-L), x(t-L), started, Ĥ(x(t-L)) by rows)
    (``TDE_STATE_SIZE``).
    """
    x = np.asarray(x, dtype=float)
    xdot = np.asarray(xdot, dtype=float)
    terms = model_terms(model, x, xdot)
    u = smc_acceleration(gains, x, xdot, desired)
    if state[9] > 0.5:
        tau_prev, xdot_prev = state[0:3], state[3:6]
        xddot_prev = (xdot - xdot_prev) / period_s
        h_prev = np.reshape(state[10:19], (3, 3))
        delayed = tau_prev - h_prev @ xddot_prev
    else:
        delayed = terms.C_xdot + terms.G
    tau = terms.H @ u + delayed
    return tau, np.concatenate([tau, xdot, x, [1.0], terms.H.ravel()])


# -- PC (self-tuning backstepping) -----------------------------------------------------------
def solve_backstepping_lyapunov(backstepping, upsilon) -> np.ndarray:
    """P of the corrected Eq. (50): (-B)^T P + P (-B) = -Upsilon (scenarios.md).

    As printed (B^T P + P B^T = -Upsilon with B positive definite) Eq. (50) has no positive
    definite solution; the design uses the Hurwitz matrix -B. Solved numerically; with
    B = 10 I and Upsilon = 20 I, P = Upsilon / (2 B) = I.

    Raises
    ------
    ParameterError
        -B is not Hurwitz, or the solution is not symmetric positive definite or does not
        satisfy the equation.
    """
    b = np.asarray(backstepping, dtype=float)
    upsilon = np.asarray(upsilon, dtype=float)
    eig_b = np.linalg.eigvals(b)
    if np.any(eig_b.real <= 0.0):
        raise ParameterError(
            f"backstepping gain B has eigenvalues {np.round(eig_b, 6).tolist()}; -B must be "
            "Hurwitz (every eigenvalue of B with real part > 0) for Eq. (50) to have a "
            "positive definite solution"
        )
    # scipy solves a X + X a^H = q; with a = (-B)^T, q = -Upsilon this is Eq. (50) corrected.
    p = solve_continuous_lyapunov((-b).T, -upsilon)
    residual = np.abs((-b).T @ p + p @ (-b) + upsilon).max()
    scale = max(np.abs(upsilon).max(), 1.0)
    if not np.all(np.isfinite(p)) or residual > 1e-9 * scale:
        raise ParameterError(
            f"Eq. (50) solve failed: residual {residual:.3g} of (-B)^T P + P(-B) + Upsilon"
        )
    p = 0.5 * (p + p.T)
    eig_p = np.linalg.eigvalsh(p)
    if eig_p.min() <= 0.0:
        raise ParameterError(
            f"P from Eq. (50) is not positive definite: eigenvalues {eig_p.tolist()}; "
            "expected all > 0 (is Upsilon positive definite?)"
        )
    p.setflags(write=False)
    return p


@dataclass(frozen=True, eq=False)
class PcGains:
    """Gains of the proposed controller (Table III, scenarios.md).

    Attributes
    ----------
    kp, kd : (3, 3)
        PD gains (220 I), 1/s², 1/s.
    adaptation : (3, 3)
        G_a, the adaptation gain (300 I).
    backstepping : (3, 3)
        B of Eq. (44) (10 I), 1/s.
    upsilon : (3, 3)
        Upsilon of Eq. (50) (20 I).
    epsilon : float
        eps, the threshold width on ‖h‖ in s(h) (Eq. (53), 0.005).
    variant : str
        "proof" (default): delta_a = -h - etâ, the law for which Eq. (55) follows;
        "literal": delta_a = -h - etâ ⊙ s(h), Eqs. (53) and (56) as printed.
    P : (3, 3)
        Derived: the solution of the corrected Eq. (50), computed at construction.
    """

    kp: GainLike = 220.0
    kd: GainLike = 220.0
    adaptation: GainLike = 300.0
    backstepping: GainLike = 10.0
    upsilon: GainLike = 20.0
    epsilon: float = 0.005
    variant: str = "proof"
    P: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        for name in ("kp", "kd", "adaptation", "backstepping", "upsilon"):
            object.__setattr__(self, name, gain_matrix(getattr(self, name), name))
        object.__setattr__(self, "epsilon", positive_number("epsilon", self.epsilon, ""))
        if self.variant not in PC_VARIANTS:
            raise ParameterError(
                f"PC variant = {self.variant!r} is not valid; expected one of {list(PC_VARIANTS)}"
            )
        object.__setattr__(self, "P", solve_backstepping_lyapunov(self.backstepping, self.upsilon))


class BacksteppingErrors(NamedTuple):
    """The backstepping variables of Eqs. (42)-(47) and h = P^T z̄ (Eq. (52))."""

    z1: np.ndarray  # x - x_d = -e
    z2: np.ndarray  # xdot - xdot_d = -edot
    z_bar: np.ndarray  # z2 + B z1 (Eq. (47) with phi(z1) = -B z1)
    h: np.ndarray  # P^T z̄


def backstepping_errors(gains: PcGains, x, xdot, desired: Desired) -> BacksteppingErrors:
    """z1, z2, z̄ and h at the measured state."""
    e, edot = tracking_errors(x, xdot, desired)
    z1, z2 = -e, -edot
    z_bar = z2 + gains.backstepping @ z1
    return BacksteppingErrors(z1, z2, z_bar, gains.P.T @ z_bar)


def unit_direction(h, epsilon: float) -> np.ndarray:
    """s(h) = h / ‖h‖ if ‖h‖ > eps, else h / eps (Eq. (53))."""
    norm = float(np.sqrt(h @ h))
    return h / norm if norm > epsilon else h / epsilon


def pc_delta_a(gains: PcGains, h, eta_hat) -> np.ndarray:
    """delta_a: -h - etâ ("proof") or -h - etâ ⊙ s(h) ("literal", Eq. (53))."""
    if gains.variant == "proof":
        return -h - eta_hat
    return -h - eta_hat * unit_direction(h, gains.epsilon)


def pc_adaptation_rate(gains: PcGains, h) -> np.ndarray:
    """etâdot = 2 G_a h (Eq. (54))."""
    return 2.0 * gains.adaptation @ h


PC_STATE_SIZE = 3  # etâ


def pc_initial_state() -> np.ndarray:
    return np.zeros(PC_STATE_SIZE)


def pc_law(model, gains: PcGains, x, xdot, desired: Desired, state, period_s):
    """The proposed controller (STBC), Eqs. (36)-(37), (53)-(54):

    tau = Ĥ (xddot_d + Kd edot + Kp e + delta_a) + Ĉ xdot + Ĝ,

    with delta_a from :func:`pc_delta_a` and the estimate etâ (``state``) integrated by
    forward Euler over one period: etâ_{k+1} = etâ_k + T · 2 G_a h_k.
    """
    terms = model_terms(model, x, xdot)
    errors = backstepping_errors(gains, x, xdot, desired)
    eta_hat = state
    acceleration = ctc_acceleration(gains, x, xdot, desired) + pc_delta_a(gains, errors.h, eta_hat)
    new_eta_hat = eta_hat + period_s * pc_adaptation_rate(gains, errors.h)
    return computed_torque(terms, acceleration), new_eta_hat


# -- registry ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControlLaw:
    """One law with its gains type and internal state layout."""

    kind: str
    title: str
    law: Callable[..., tuple[np.ndarray, np.ndarray]]
    gains_type: type
    state_size: int
    initial_state: Callable[[], np.ndarray]
    state_names: tuple[str, ...] = ()

    def __call__(self, model, gains, x, xdot, desired, state, period_s) -> Any:
        return self.law(model, gains, x, xdot, desired, state, period_s)


def _empty() -> np.ndarray:
    return np.zeros(0)


LAWS: dict[str, ControlLaw] = {
    "ctc": ControlLaw("ctc", "CTC", ctc_law, CtcGains, 0, _empty),
    "smc": ControlLaw("smc", "SMC", smc_law, SmcGains, 0, _empty),
    "smc_tde": ControlLaw(
        "smc_tde",
        "SMC + TDE",
        smc_tde_law,
        SmcTdeGains,
        TDE_STATE_SIZE,
        tde_initial_state,
        (
            *("tau_prev_1", "tau_prev_2", "tau_prev_3"),
            *("xdot_prev_phi", "xdot_prev_theta", "xdot_prev_psi"),
            *("x_prev_phi", "x_prev_theta", "x_prev_psi", "started"),
            *(f"H_prev_{r}{c}" for r in range(1, 4) for c in range(1, 4)),
        ),
    ),
    "pc": ControlLaw(
        "pc",
        "PC",
        pc_law,
        PcGains,
        PC_STATE_SIZE,
        pc_initial_state,
        ("eta_hat_1", "eta_hat_2", "eta_hat_3"),
    ),
}


def get_law(kind: str) -> ControlLaw:
    """The registered law ``kind`` (one of ``CONTROLLER_KINDS``)."""
    try:
        return LAWS[kind]
    except KeyError:
        raise ParameterError(
            f"controller kind = {kind!r} is not valid; expected one of {list(CONTROLLER_KINDS)}"
        ) from None
