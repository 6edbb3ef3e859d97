"""Computed-torque control (CTC, Table III): a = xddot_d + Kd edot + Kp e in Eq. (36)."""

from __future__ import annotations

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

__all__ = ["CTC_STATE", "CtcGains", "ctc_acceleration", "ctc_feedback", "ctc_law"]

CTC_STATE = StateLayout(NoState)  # stateless


@dataclass(frozen=True, eq=False)
class CtcGains:
    """Computed-torque gains (Table III: Kp = Kd = 225 I), 1/s² and 1/s."""

    kp: GainLike = 225.0
    kd: GainLike = 225.0

    def __post_init__(self):
        object.__setattr__(self, "kp", gain_matrix(self.kp, "kp"))
        object.__setattr__(self, "kd", gain_matrix(self.kd, "kd"))


def ctc_acceleration(gains, x, xdot, desired: Desired, state=None) -> np.ndarray:
    """a = xddot_d + Kd edot + Kp e (rad/s²).

    ``state`` is unused (CTC is stateless); every law's acceleration takes it, so that the
    registry can call them alike.
    """
    return compiled_acceleration("ctc", gains, x, xdot, desired, state)


def ctc_law(model, gains: CtcGains, x, xdot, desired: Desired, state, period_s):
    """Computed-torque control: tau = Ĥ (xddot_d + Kd edot + Kp e) + Ĉ xdot + Ĝ.

    Stateless: ``state`` is empty and returned as is (the compiled tick,
    ``kernels.law_tick``).
    """
    return compiled_tick("ctc", model, gains, x, xdot, desired, state, period_s)


def ctc_feedback(gains: CtcGains) -> LinearFeedback:
    """K = [Kp, Kd] of :func:`ctc_acceleration` at zero error (linear everywhere)."""
    return feedback_by_differences(ctc_acceleration, gains, step=1e-3)
