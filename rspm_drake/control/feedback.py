"""A law's linear feedback at zero error, derived from its own commanded acceleration.

About the desired trajectory (x_d = xdot_d = xddot_d = 0, no loss of generality for the
feedback part: every law's a - xddot_d depends on the errors only) with the error state
ξ = (e, edot) or, for a law with an adapted internal state c (the PC's etâ), ξ = (e, edot, c):

    a - xddot_d = K ξ,    cdot = R ξ.

K and R are the Jacobians of the law's acceleration and adaptation rate at ξ = 0, by
one-sided differences over a step inside the region where the law is linear (SMC: its
boundary layer), so that the differences are exact to round-off. Nothing here knows a
particular law: each law module hands in its acceleration, its adaptation rate and its step.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from rspm_drake.control.common import Desired

__all__ = ["LinearFeedback", "feedback_by_differences"]

# (gains, x, xdot, desired, state) -> a (rad/s²), or the adapted state's rate
AccelerationFunction = Callable[..., np.ndarray]


class LinearFeedback(NamedTuple):
    """a - xddot_d = K ξ and (adapted laws) cdot = R ξ near ξ = 0.

    Attributes
    ----------
    K : (3, n)
        Columns by ξ = (e, edot[, c]): 1/s² for e, 1/s for edot, 1 for c.
    R : (m, n) or None
        The adapted internal state's rate (the PC's etâdot of Eq. (54)); None for laws
        without adaptation.
    """

    K: np.ndarray
    R: np.ndarray | None


def _at_error(function: AccelerationFunction, gains, xi: np.ndarray) -> np.ndarray:
    """``function`` at the error state ξ about x_d = xdot_d = xddot_d = 0 (x = -e)."""
    zero = np.zeros(3)
    return function(gains, -xi[0:3], -xi[3:6], Desired(zero, zero, zero), xi[6:])


def feedback_by_differences(
    acceleration: AccelerationFunction,
    gains,
    step: float,
    adaptation: AccelerationFunction | None = None,
    adapted_size: int = 0,
) -> LinearFeedback:
    """K (and R) of a law at zero error, by one-sided differences of its own functions.

    Parameters
    ----------
    acceleration : callable
        The law's commanded acceleration ``(gains, x, xdot, desired, state) -> a``.
    gains : the law's gains dataclass.
    step : float
        The difference step in each component of ξ; small enough to stay where the law is
        linear (then the differences are exact to round-off).
    adaptation : callable, optional
        The rate of the adapted internal state, same signature; None for laws without one.
    adapted_size : int
        Size of the adapted state c appended to ξ (0 without adaptation).

    Returns
    -------
    LinearFeedback
    """
    n = 6 + adapted_size
    base = _at_error(acceleration, gains, np.zeros(n))
    base_rate = None if adaptation is None else _at_error(adaptation, gains, np.zeros(n))
    columns, rates = [], []
    for i in range(n):
        xi = np.zeros(n)
        xi[i] = step
        columns.append((_at_error(acceleration, gains, xi) - base) / step)
        if adaptation is not None:
            rates.append((_at_error(adaptation, gains, xi) - base_rate) / step)
    rate = np.column_stack(rates) if rates else None
    return LinearFeedback(np.column_stack(columns), rate)
