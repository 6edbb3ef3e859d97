"""Computed-torque control (CTC, Table III): a = xddot_d + Kd edot + Kp e in Eq. (36)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rspm_drake.control.common import Desired, GainLike, gain_matrix
from rspm_drake.control.kernels import (
    law_acceleration_kernel,
    law_tick_kernel,
    model_torque,
    pd_acceleration,
)
from rspm_drake.control.law import STATELESS, ControlLaw, call_compiled
from rspm_drake.control.state import StateLayout, matrix_field

__all__ = ["CTC", "CTC_GAINS", "CTC_STATE", "CtcGains", "ctc_acceleration", "ctc_law"]

CTC_STATE = STATELESS


@dataclass(frozen=True, eq=False)
class CtcGains:
    """Computed-torque gains Kp, Kd (1/s², 1/s); the defaults are Table III's, the one place
    they are written (the shipped scenario files and the reports read them from here)."""

    kp: GainLike = 225.0
    kd: GainLike = 225.0

    def __post_init__(self):
        object.__setattr__(self, "kp", gain_matrix(self.kp, "kp"))
        object.__setattr__(self, "kd", gain_matrix(self.kd, "kd"))


class CtcPacked(NamedTuple):
    """The compiled tick's gains (row-major matrices)."""

    kp: np.ndarray
    kd: np.ndarray


CTC_GAINS = StateLayout(CtcPacked, (matrix_field("kp"), matrix_field("kd")))
KP, KD = CTC_GAINS.slice("kp").start, CTC_GAINS.slice("kd").start


@law_acceleration_kernel
def _acceleration(g, x, xd, desired, state, out):
    pd_acceleration(g, KP, KD, x, xd, desired, out)


@law_tick_kernel
def _tick(p_model, g, x, xd, desired, state, period_s, tau_out, state_out):
    a = np.empty(3)
    pd_acceleration(g, KP, KD, x, xd, desired, a)
    return model_torque(p_model, x, xd, a, tau_out)


def ctc_acceleration(gains, x, xdot, desired: Desired, state=None) -> np.ndarray:
    """a = xddot_d + Kd edot + Kp e (rad/s²).

    ``state`` is unused (CTC is stateless); every law's acceleration takes it, so that the
    registry can call them alike.

    Parameters
    ----------
    gains : CtcGains
        Kp (1/s²) and Kd (1/s).
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d, xdot_d, xddot_d.
    state : (0,) array or None
        Unused.
    """
    return call_compiled(_acceleration, CTC.packed_gains(gains), x, xdot, desired, state)


def ctc_law(model, gains: CtcGains, x, xdot, desired: Desired, state, period_s):
    """Computed-torque control: tau = Ĥ (xddot_d + Kd edot + Kp e) + Ĉ xdot + Ĝ.

    Stateless: ``state`` is empty and returned as is (the compiled tick).

    Parameters
    ----------
    model : RobotParams
        The controller's model (Ĥ, Ĉ, Ĝ of Eq. (36)).
    gains : CtcGains
        Kp (1/s²) and Kd (1/s).
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d, xdot_d, xddot_d.
    state : (0,) array
        The (empty) internal state.
    period_s : float
        Control period, s (unused by CTC).

    Returns
    -------
    tau : (3,) array
        Motor torques, N·m.
    new_state : (0,) array
        The internal state after the tick (empty).
    """
    return CTC.compiled_tick(model, gains, x, xdot, desired, state, period_s)


CTC = ControlLaw(
    kind="ctc",
    title="CTC",
    gains_type=CtcGains,
    acceleration=ctc_acceleration,
    kernel=_tick,
    pack_gains=lambda gains: CTC_GAINS.pack(CtcPacked(gains.kp, gains.kd)),
)
