"""Desired task-space trajectories of the tracking experiments (scenarios.md, Fig. 11).

The paper does not publish Fig. 11 numerically; scenarios.md fixes a smooth-started sinusoid
on one Euler angle,

    x_d,j(t) = A · s(t) · sin(2π f t),  the other two components zero,

where s is the quintic smooth-step from 0 to 1 over the first ``ramp_s`` seconds, so x_d,
xdot_d and xddot_d all start at zero (the robot starts at rest at home). x_d, xdot_d and
xddot_d are analytic. Numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

AXIS_NAMES = ("phi", "theta", "psi")


def smooth_step(t, duration: float):
    """Quintic smooth-step s(t) = 10 τ³ - 15 τ⁴ + 6 τ⁵, τ = clip(t / duration, 0, 1).

    s rises from 0 to 1 with zero first and second derivatives at both ends.

    Parameters
    ----------
    t : float or array
        Time, s.
    duration : float
        Rise time, s (> 0).

    Returns
    -------
    s, s_dot, s_ddot : float or array
        The step and its first two time derivatives (1, 1/s, 1/s²).
    """
    if not duration > 0.0:
        raise ValueError(f"smooth-step duration = {duration} s is not valid; expected > 0")
    t = np.asarray(t, dtype=float)
    tau = np.clip(t / duration, 0.0, 1.0)
    inside = (t > 0.0) & (t < duration)
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    s_dot = np.where(inside, 30.0 * tau**2 * (1.0 - tau) ** 2 / duration, 0.0)
    s_ddot = np.where(inside, 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / duration**2, 0.0)
    return s, s_dot, s_ddot


def axis_index(axis) -> int:
    """0, 1, 2 for ``axis`` given as 'phi' / 'theta' / 'psi' or as that index."""
    if isinstance(axis, str):
        if axis not in AXIS_NAMES:
            raise ValueError(f"axis = {axis!r} is not valid; expected one of {list(AXIS_NAMES)}")
        return AXIS_NAMES.index(axis)
    if axis in (0, 1, 2) and not isinstance(axis, bool):
        return int(axis)
    raise ValueError(f"axis = {axis!r} is not valid; expected one of {list(AXIS_NAMES)} or 0-2")


@dataclass(frozen=True)
class SmoothSinusoid:
    """x_d,axis(t) = amplitude · s(t) · sin(2π f t) on one Euler angle (scenarios.md).

    Attributes
    ----------
    axis : int
        0 = phi (plantar/dorsiflexion), 1 = theta (inversion/eversion), 2 = psi.
    amplitude : float
        A, rad.
    frequency_hz : float
        f, Hz (> 0).
    ramp_s : float
        Smooth-step rise time, s (> 0).
    """

    axis: int
    amplitude: float
    frequency_hz: float
    ramp_s: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "axis", axis_index(self.axis))
        if not np.isfinite(self.amplitude):
            raise ValueError(f"amplitude = {self.amplitude} rad is not finite")
        if not (np.isfinite(self.frequency_hz) and self.frequency_hz > 0.0):
            raise ValueError(f"frequency_hz = {self.frequency_hz} is not valid; expected > 0")
        if not (np.isfinite(self.ramp_s) and self.ramp_s > 0.0):
            raise ValueError(f"ramp_s = {self.ramp_s} s is not valid; expected > 0")

    def evaluate(self, t):
        """x_d, xdot_d, xddot_d at time(s) t.

        Returns arrays of shape (3,) for a scalar t, (N, 3) for an array of N times
        (rad, rad/s, rad/s²).
        """
        if np.ndim(t) == 0:
            out = self._evaluate_scalar(float(t))
            return out[0], out[1], out[2]
        t_array = np.asarray(t, dtype=float)
        s, s_dot, s_ddot = smooth_step(t_array, self.ramp_s)
        omega = 2.0 * np.pi * self.frequency_hz
        sin, cos = np.sin(omega * t_array), np.cos(omega * t_array)
        a = self.amplitude
        value = a * s * sin
        rate = a * (s_dot * sin + s * omega * cos)
        accel = a * (s_ddot * sin + 2.0 * s_dot * omega * cos - s * omega**2 * sin)
        out = np.zeros((3, *t_array.shape, 3))
        out[0, ..., self.axis] = value
        out[1, ..., self.axis] = rate
        out[2, ..., self.axis] = accel
        return out[0], out[1], out[2]

    def _evaluate_scalar(self, t: float) -> np.ndarray:
        # Rows x_d, xdot_d, xddot_d. The same formulas with math on floats: called once per
        # control tick, where numpy's per-call overhead on scalars would cost more than the
        # arithmetic.
        ramp = self.ramp_s
        tau = min(max(t / ramp, 0.0), 1.0)
        s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        if 0.0 < t < ramp:
            s_dot = 30.0 * tau**2 * (1.0 - tau) ** 2 / ramp
            s_ddot = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / ramp**2
        else:
            s_dot = s_ddot = 0.0
        omega = 2.0 * math.pi * self.frequency_hz
        sin, cos = math.sin(omega * t), math.cos(omega * t)
        a = self.amplitude
        out = np.zeros((3, 3))
        out[0, self.axis] = a * s * sin
        out[1, self.axis] = a * (s_dot * sin + s * omega * cos)
        out[2, self.axis] = a * (s_ddot * sin + 2.0 * s_dot * omega * cos - s * omega**2 * sin)
        return out

    def desired_vector(self, t: float) -> np.ndarray:
        """(x_d, xdot_d, xddot_d) stacked into one (9,) vector: the controllers' input."""
        return self._evaluate_scalar(float(t)).reshape(9)

    def peak_norms(
        self, duration_s: float | None = None, samples_per_s: int = 2000
    ) -> tuple[float, float]:
        """max_t ‖x_d‖ and max_t ‖xdot_d‖ over [0, duration_s] (dense sampling).

        By default over the ramp plus one period, which holds the global maxima (the motion
        is periodic after the ramp), so the result does not depend on how long a run is.
        These set the measurement-noise amplitude (scenarios.md).
        """
        if duration_s is None:
            duration_s = self.ramp_s + 1.0 / self.frequency_hz
        n = max(int(np.ceil(duration_s * samples_per_s)), 2) + 1
        x, xd, _ = self.evaluate(np.linspace(0.0, duration_s, n))
        return float(np.linalg.norm(x, axis=1).max()), float(np.linalg.norm(xd, axis=1).max())
