"""Computed-torque control with integral action (PID-CTC), a law the paper does not have:

    tau = Ĥ (xddot_d + Kd edot + Kp e + Ki c) + Ĉ xdot + Ĝ,   cdot = e,

e = x_d - x, edot = xdot_d - xdot; c, the integral of e, is the law's internal state,
integrated by forward Euler over each period. Per axis the nominal loop is
s³ + kd s² + kp s + ki, Hurwitz when kd kp > ki.

Declared once with ``rspm_drake.control.law.ControlLaw``: the compiled tick (which both the
Drake LeafSystem and the batch engine run), the acceleration and the integral's rate (from
which the analyses derive the linear feedback K, R at zero error and the error families).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rspm_drake.control.common import Desired, GainLike, gain_matrix
from rspm_drake.control.kernels import (
    law_acceleration_kernel,
    law_tick_kernel,
    matrix_vector,
    model_torque,
    pd_acceleration,
)
from rspm_drake.control.law import ControlLaw, call_compiled
from rspm_drake.control.state import StateLayout, matrix_field, task_field
from rspm_drake.model import kernels as model_kernels

__all__ = ["PID_CTC", "PidCtcGains", "PidCtcState"]


@dataclass(frozen=True, eq=False)
class PidCtcGains:
    """PID-CTC gains: Kp (1/s²), Kd (1/s), Ki (1/s³); scalars, diagonals or (3, 3)."""

    kp: GainLike = 225.0
    kd: GainLike = 30.0
    ki: GainLike = 500.0

    def __post_init__(self):
        for name in ("kp", "kd", "ki"):
            object.__setattr__(self, name, gain_matrix(getattr(self, name), name))


class PidCtcState(NamedTuple):
    """The law's internal state."""

    integral: np.ndarray  # c, the integral of e, rad·s (3,)


class _Packed(NamedTuple):
    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray


STATE = StateLayout(PidCtcState, (task_field("integral"),))
GAINS = StateLayout(_Packed, (matrix_field("kp"), matrix_field("kd"), matrix_field("ki")))
KP, KD, KI = (GAINS.slice(name).start for name in ("kp", "kd", "ki"))
INTEGRAL = STATE.slice("integral").start


@law_acceleration_kernel
def _acceleration(g, x, xd, desired, state, out):
    pd_acceleration(g, KP, KD, x, xd, desired, out)
    integral_term = np.empty(3)
    matrix_vector(g, KI, state[INTEGRAL : INTEGRAL + 3], integral_term)
    for k in range(3):
        out[k] += integral_term[k]


@law_acceleration_kernel
def _integral_rate(g, x, xd, desired, state, out):
    for k in range(3):
        out[k] = desired[k] - x[k]


@law_tick_kernel
def _tick(p_model, g, x, xd, desired, state, period_s, tau_out, state_out):
    a = np.empty(3)
    _acceleration(g, x, xd, desired, state, a)
    status, limb = model_torque(p_model, x, xd, a, tau_out)
    if status == model_kernels.OK:  # on a failure nothing is written
        for k in range(3):
            state_out[INTEGRAL + k] = state[INTEGRAL + k] + period_s * (desired[k] - x[k])
    return status, limb


def acceleration(gains: PidCtcGains, x, xdot, desired: Desired, state) -> np.ndarray:
    """a = xddot_d + Kd edot + Kp e + Ki c (rad/s²)."""
    return call_compiled(_acceleration, PID_CTC.packed_gains(gains), x, xdot, desired, state)


def integral_rate(gains: PidCtcGains, x, xdot, desired: Desired, state) -> np.ndarray:
    """cdot = e (rad)."""
    return call_compiled(_integral_rate, PID_CTC.packed_gains(gains), x, xdot, desired, state)


PID_CTC = ControlLaw(
    kind="pid_ctc",
    title="PID-CTC",
    gains_type=PidCtcGains,
    acceleration=acceleration,
    layout=STATE,
    kernel=_tick,
    pack_gains=lambda gains: GAINS.pack(_Packed(gains.kp, gains.kd, gains.ki)),
    adaptation=integral_rate,
    adapted_field="integral",
)
