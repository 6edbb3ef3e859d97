"""Sliding-mode control (SMC, Table III): the CTC acceleration plus a boundary-layer
switching term, a = xddot_d + Kd edot + Kp e + gamma sat((A e + edot) / phi_b)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rspm_drake.control.common import (
    Desired,
    GainLike,
    compiled_acceleration,
    compiled_tick,
    gain_matrix,
)
from rspm_drake.control.feedback import LinearFeedback, feedback_by_differences
from rspm_drake.control.state import NoState, StateLayout
from rspm_drake.errors import positive_number

__all__ = [
    "SMC_STATE",
    "SmcGains",
    "outside_boundary_layer",
    "smc_acceleration",
    "smc_feedback",
    "smc_law",
]

SMC_STATE = StateLayout(NoState)  # stateless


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


def smc_acceleration(gains: SmcGains, x, xdot, desired: Desired, state=None) -> np.ndarray:
    """a = xddot_d + Kd edot + Kp e + gamma sat((A e + edot) / phi_b) (rad/s²).

    ``state`` is unused (SMC is stateless; SMC + TDE has a history, which its u ignores).
    """
    return compiled_acceleration("smc", gains, x, xdot, desired, None)


def smc_law(model, gains: SmcGains, x, xdot, desired: Desired, state, period_s):
    """Sliding-mode control: the CTC law with a boundary-layer switching term in the bracket.

    Stateless: ``state`` is empty and returned as is (the compiled tick,
    ``kernels.law_tick``).
    """
    return compiled_tick("smc", model, gains, x, xdot, desired, state, period_s)


def smc_feedback(gains: SmcGains) -> LinearFeedback:
    """K of :func:`smc_acceleration` at zero error, inside the boundary layer
    ([Kp + gamma A / phi_b, Kd + gamma / phi_b]): the differences step 1e-3 phi_b, where the
    sat is linear."""
    return feedback_by_differences(smc_acceleration, gains, step=1e-3 * gains.boundary_layer)


def outside_boundary_layer(gains: SmcGains) -> SmcGains:
    """The gains whose law has at zero error the linear feedback SMC has outside its
    boundary layer: there sat(sigma / phi_b) = ±1 is constant, so only Kp and Kd act
    (the same gains with gamma = 0)."""
    return dataclasses.replace(gains, switching=0.0)
