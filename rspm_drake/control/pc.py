"""The proposed controller (PC, self-tuning backstepping control), Eqs. (36)-(37), (42)-(54):

tau = Ĥ (xddot_d + Kd edot + Kp e + delta_a) + Ĉ xdot + Ĝ,

with delta_a from the backstepping variable h = Pᵀ z̄ and the adaptive estimate etâ, the
law's internal state, integrated by forward Euler of etâdot = 2 G_a h over one period.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from rspm_drake.control.common import (
    Desired,
    GainLike,
    compiled_acceleration,
    compiled_adaptation,
    compiled_tick,
    gain_matrix,
    tracking_errors,
)
from rspm_drake.control.feedback import LinearFeedback, feedback_by_differences
from rspm_drake.control.state import StateLayout, motor_field
from rspm_drake.errors import ParameterError, positive_number

__all__ = [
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
    "pc_feedback",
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


def pc_acceleration_and_rate(
    gains: PcGains, x, xdot, desired: Desired, state
) -> tuple[np.ndarray, np.ndarray]:
    """a_r of Eq. (37) and etâdot of Eq. (54) at one measured state: a_r = xddot_d
    + Kd edot + Kp e + delta_a, with the estimate etâ of ``state`` (:data:`PC_STATE`) and
    delta_a of ``gains.variant`` (:func:`pc_delta_a`); etâdot = 2 G_a h (rad/s², rad/s³)
    (compiled: ``kernels.law_acceleration`` and ``kernels.law_adaptation``)."""
    return (
        compiled_acceleration("pc", gains, x, xdot, desired, state),
        compiled_adaptation(gains, x, xdot, desired, state),
    )


def pc_acceleration(gains: PcGains, x, xdot, desired: Desired, state) -> np.ndarray:
    """a_r of Eq. (37), the PC's commanded acceleration (rad/s²)
    (:func:`pc_acceleration_and_rate`)."""
    return pc_acceleration_and_rate(gains, x, xdot, desired, state)[0]


def pc_adaptation(gains: PcGains, x, xdot, desired: Desired, state) -> np.ndarray:
    """etâdot = 2 G_a h at the measured state (Eq. (54), :func:`pc_acceleration_and_rate`);
    the rate does not depend on etâ."""
    return pc_acceleration_and_rate(gains, x, xdot, desired, state)[1]


def pc_law(model, gains: PcGains, x, xdot, desired: Desired, state, period_s):
    """The proposed controller (the module docstring): tau = Ĥ a_r + Ĉ xdot + Ĝ, and etâ
    (``state``) integrated by forward Euler over one period: etâ_{k+1} = etâ_k + T · 2 G_a h_k
    (the compiled tick, ``kernels.law_tick``)."""
    return compiled_tick("pc", model, gains, x, xdot, desired, state, period_s)


def pc_feedback(gains: PcGains) -> LinearFeedback:
    """K and R of :func:`pc_acceleration` and :func:`pc_adaptation` at zero error, ξ = (e,
    edot, etâ) (proof variant: linear everywhere; [Kp + PB, Kd + P, -I] and
    -2 G_a P [B, I, 0]).

    Raises
    ------
    ParameterError
        The literal variant: etâ ⊙ s(h) is not linear at zero error.
    """
    if gains.variant == "literal":
        raise ParameterError("the literal PC is not linear at zero error: no feedback matrix")
    return feedback_by_differences(
        pc_acceleration, gains, step=1e-3, adaptation=pc_adaptation, adapted_size=PC_STATE.size
    )
