"""The proposed controller (PC, self-tuning backstepping control), Eqs. (36)-(37), (42)-(54):

tau = Ĥ (xddot_d + Kd edot + Kp e + delta_a) + Ĉ xdot + Ĝ,

with delta_a from the backstepping variable h = Pᵀ z̄ and the adaptive estimate etâ, the
law's internal state, integrated by forward Euler of etâdot = 2 G_a h over one period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.linalg import solve_continuous_lyapunov

from rspm_drake.control.common import Desired, GainLike, gain_matrix, tracking_errors
from rspm_drake.control.kernels import (
    law_acceleration_kernel,
    law_tick_kernel,
    matrix_vector,
    model_torque,
    pd_acceleration,
)
from rspm_drake.control.law import ControlLaw, call_compiled
from rspm_drake.control.state import StateLayout, matrix_field, motor_field, scalar_field
from rspm_drake.errors import ParameterError, positive_number
from rspm_drake.model import kernels as model_kernels

__all__ = [
    "PC",
    "PC_GAINS",
    "PC_STATE",
    "PC_STATE_SIZE",
    "PC_VARIANTS",
    "BacksteppingErrors",
    "PcGains",
    "PcState",
    "backstepping_errors",
    "pc_acceleration",
    "pc_adaptation",
    "pc_adaptation_rate",
    "pc_delta_a",
    "pc_initial_state",
    "pc_law",
    "solve_backstepping_lyapunov",
    "unit_direction",
]

PC_VARIANTS = ("proof", "literal")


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
    """Gains of the proposed controller; the defaults are Table III's (eps, B and Upsilon:
    scenarios.md), the one place they are written (the shipped scenario files and the reports
    read them from here).

    Attributes
    ----------
    kp, kd : (3, 3)
        PD gains, 1/s², 1/s.
    adaptation : (3, 3)
        G_a, the adaptation gain.
    backstepping : (3, 3)
        B of Eq. (44), 1/s.
    upsilon : (3, 3)
        Upsilon of Eq. (50).
    epsilon : float
        eps, the threshold width on ‖h‖ in s(h) (Eq. (53)).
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


class PcState(NamedTuple):
    """The PC's internal state."""

    eta_hat: np.ndarray  # etâ, the adaptive estimate of eta (Eq. (38)), rad/s² (3,)


PC_STATE = StateLayout(PcState, (motor_field("eta_hat"),))
PC_STATE_SIZE = PC_STATE.size


def pc_initial_state() -> np.ndarray:
    """etâ before the first tick: zero."""
    return PC_STATE.initial()


class BacksteppingErrors(NamedTuple):
    """The backstepping variables of Eqs. (42)-(47) and h = P^T z̄ (Eq. (52))."""

    z1: np.ndarray  # x - x_d = -e
    z2: np.ndarray  # xdot - xdot_d = -edot
    z_bar: np.ndarray  # z2 + B z1 (Eq. (47) with phi(z1) = -B z1)
    h: np.ndarray  # P^T z̄


def backstepping_errors(gains: PcGains, x, xdot, desired: Desired) -> BacksteppingErrors:
    """z1, z2, z̄ and h at the measured state.

    Parameters
    ----------
    gains : PcGains
        B (Eq. (44)) and P (the corrected Eq. (50)) are used.
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d and xdot_d are used.
    """
    e, edot = tracking_errors(x, xdot, desired)
    z1, z2 = -e, -edot
    z_bar = z2 + gains.backstepping @ z1
    return BacksteppingErrors(z1, z2, z_bar, gains.P.T @ z_bar)


def unit_direction(h, epsilon: float) -> np.ndarray:
    """s(h) = h / ‖h‖ if ‖h‖ > eps, else h / eps (Eq. (53))."""
    norm = float(np.sqrt(h @ h))
    return h / norm if norm > epsilon else h / epsilon


def pc_delta_a(gains: PcGains, h, eta_hat) -> np.ndarray:
    """delta_a: -h - etâ ("proof") or -h - etâ ⊙ s(h) ("literal", Eq. (53)).

    Parameters
    ----------
    gains : PcGains
        Its ``variant`` chooses the law; ``epsilon`` is s(h)'s threshold.
    h : (3,) array
        The backstepping variable P^T z̄ (Eq. (52)).
    eta_hat : (3,) array
        The adaptive estimate etâ, rad/s².
    """
    if gains.variant == "proof":
        return -h - eta_hat
    return -h - eta_hat * unit_direction(h, gains.epsilon)


def pc_adaptation_rate(gains: PcGains, h) -> np.ndarray:
    """etâdot = 2 G_a h (Eq. (54))."""
    return 2.0 * gains.adaptation @ h


class PcPacked(NamedTuple):
    """The compiled tick's gains (row-major matrices; the variant 0 proof, 1 literal)."""

    kp: np.ndarray
    kd: np.ndarray
    adaptation: np.ndarray
    backstepping: np.ndarray
    P: np.ndarray
    epsilon: float
    literal: float


PC_GAINS = StateLayout(
    PcPacked,
    (matrix_field("kp"), matrix_field("kd"), matrix_field("adaptation"),
     matrix_field("backstepping"), matrix_field("P"), scalar_field("epsilon"),
     scalar_field("literal")),
)  # fmt: skip
KP, KD = PC_GAINS.slice("kp").start, PC_GAINS.slice("kd").start
ADAPTATION, BACKSTEPPING = PC_GAINS.slice("adaptation").start, PC_GAINS.slice("backstepping").start
P_AT, EPSILON, LITERAL = (PC_GAINS.slice(n).start for n in ("P", "epsilon", "literal"))
ETA_HAT = PC_STATE.slice("eta_hat").start


def _pack(gains: PcGains) -> np.ndarray:
    literal = 0.0 if gains.variant == "proof" else 1.0
    return PC_GAINS.pack(
        PcPacked(gains.kp, gains.kd, gains.adaptation, gains.backstepping, gains.P,
                 gains.epsilon, literal)
    )  # fmt: skip


@njit(cache=True, error_model="numpy", nogil=True)
def _terms(g, x, xd, desired, state, acceleration_out, rate_out):
    """The PC's a_r (Eq. (37)) and etâdot = 2 G_a h (Eq. (54)), h = Pᵀ z̄, z̄ = z2 + B z1."""
    pd_acceleration(g, KP, KD, x, xd, desired, acceleration_out)
    z1 = np.empty(3)
    for k in range(3):
        z1[k] = x[k] - desired[k]
    b_z1 = np.empty(3)
    matrix_vector(g, BACKSTEPPING, z1, b_z1)
    z_bar = np.empty(3)
    for k in range(3):
        z_bar[k] = xd[k] - desired[3 + k] + b_z1[k]
    h = np.empty(3)
    for r in range(3):  # Pᵀ z̄: column r of P
        h[r] = g[P_AT + r] * z_bar[0] + g[P_AT + 3 + r] * z_bar[1] + g[P_AT + 6 + r] * z_bar[2]
    if g[LITERAL] > 0.5:
        norm = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
        divisor = norm if norm > g[EPSILON] else g[EPSILON]
        for k in range(3):
            acceleration_out[k] += -h[k] - state[ETA_HAT + k] * (h[k] / divisor)
    else:
        for k in range(3):
            acceleration_out[k] += -h[k] - state[ETA_HAT + k]
    rate = np.empty(3)
    matrix_vector(g, ADAPTATION, h, rate)
    for k in range(3):
        rate_out[k] = 2.0 * rate[k]


@law_acceleration_kernel
def _acceleration(g, x, xd, desired, state, out):
    _terms(g, x, xd, desired, state, out, np.empty(3))


@law_acceleration_kernel
def _adaptation(g, x, xd, desired, state, out):
    _terms(g, x, xd, desired, state, np.empty(3), out)


@law_tick_kernel
def _tick(p_model, g, x, xd, desired, state, period_s, tau_out, state_out):
    a = np.empty(3)
    rate = np.empty(3)
    _terms(g, x, xd, desired, state, a, rate)
    status, limb = model_torque(p_model, x, xd, a, tau_out)
    if status == model_kernels.OK:
        for k in range(3):
            state_out[ETA_HAT + k] = state[ETA_HAT + k] + period_s * rate[k]
    return status, limb


def pc_acceleration_and_rate(
    gains: PcGains, x, xdot, desired: Desired, state
) -> tuple[np.ndarray, np.ndarray]:
    """a_r of Eq. (37) and etâdot of Eq. (54) at one measured state: a_r = xddot_d
    + Kd edot + Kp e + delta_a, with the estimate etâ of ``state`` (:data:`PC_STATE`) and
    delta_a of ``gains.variant`` (:func:`pc_delta_a`); etâdot = 2 G_a h (rad/s², rad/s³)
    (compiled).

    Parameters
    ----------
    gains : PcGains
        The PC's gains.
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d, xdot_d, xddot_d.
    state : (3,) array
        The internal state (:data:`PC_STATE`): etâ, rad/s².

    Returns
    -------
    a_r, eta_hat_rate : (3,) array
        rad/s² and rad/s³.
    """
    packed = PC.packed_gains(gains)
    return (
        call_compiled(_acceleration, packed, x, xdot, desired, state),
        call_compiled(_adaptation, packed, x, xdot, desired, state),
    )


def pc_acceleration(gains: PcGains, x, xdot, desired: Desired, state) -> np.ndarray:
    """a_r of Eq. (37), the PC's commanded acceleration (rad/s²)
    (:func:`pc_acceleration_and_rate`).

    Parameters
    ----------
    gains : PcGains
        The PC's gains.
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d, xdot_d, xddot_d.
    state : (3,) array
        The internal state (:data:`PC_STATE`): etâ, rad/s².
    """
    return pc_acceleration_and_rate(gains, x, xdot, desired, state)[0]


def pc_adaptation(gains: PcGains, x, xdot, desired: Desired, state) -> np.ndarray:
    """etâdot = 2 G_a h at the measured state (Eq. (54), :func:`pc_acceleration_and_rate`);
    the rate does not depend on etâ.

    Parameters
    ----------
    gains : PcGains
        The PC's gains (G_a, B and P are used).
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d and xdot_d are used.
    state : (3,) array
        The internal state (:data:`PC_STATE`); not used by the rate.
    """
    return pc_acceleration_and_rate(gains, x, xdot, desired, state)[1]


def pc_law(model, gains: PcGains, x, xdot, desired: Desired, state, period_s):
    """The proposed controller (the module docstring): tau = Ĥ a_r + Ĉ xdot + Ĝ, and etâ
    (``state``) integrated by forward Euler over one period: etâ_{k+1} = etâ_k + T · 2 G_a h_k
    (the compiled tick).

    Parameters
    ----------
    model : RobotParams
        The controller's model (Ĥ, Ĉ, Ĝ of Eq. (36)).
    gains : PcGains
        The PC's gains.
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d, xdot_d, xddot_d.
    state : (3,) array
        etâ before the tick (:data:`PC_STATE`), rad/s².
    period_s : float
        Control period T, s (the Euler step of etâ).

    Returns
    -------
    tau : (3,) array
        Motor torques, N·m.
    new_state : (3,) array
        etâ after the tick.
    """
    return PC.compiled_tick(model, gains, x, xdot, desired, state, period_s)


def _nonlinear_at_zero(gains: PcGains) -> str:
    if gains.variant == "literal":
        return "the literal PC is not linear at zero error: no feedback matrix"
    return ""


# K and R at zero error, ξ = (e, edot, etâ) (proof variant: linear everywhere;
# [Kp + PB, Kd + P, -I] and -2 G_a P [B, I, 0])
PC = ControlLaw(
    kind="pc",
    title="PC",
    gains_type=PcGains,
    acceleration=pc_acceleration,
    layout=PC_STATE,
    kernel=_tick,
    pack_gains=_pack,
    adaptation=pc_adaptation,
    adapted_field="eta_hat",
    nonlinear_at_zero=_nonlinear_at_zero,
    # etâ = -ν: the proof variant's equilibrium (delta_a = -etâ cancels ν); the literal
    # variant is linearized at the same estimate
    cancelling_state=lambda gains, nu: -np.asarray(nu, dtype=float),
)
