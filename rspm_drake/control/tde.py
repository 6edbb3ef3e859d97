"""SMC with time-delay estimation (SMC + TDE, Table III, scenarios.md):

tau(t) = Ĥ(x) u + [tau(t-L) - Ĥ(x(t-L)) xddot(t-L)],  u = the SMC acceleration,

with L the control period. Its commanded acceleration (the "a" of Eq. (36)) is u; the
delayed term estimates everything but Ĥ xddot (Ĉ xdot + Ĝ and the model error) from the
torque applied during the last period and the motion it caused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rspm_drake.control.common import Desired, GainLike
from rspm_drake.control.kernels import law_tick_kernel
from rspm_drake.control.law import ControlLaw
from rspm_drake.control.smc import (
    SmcGains,
    pack_smc_gains,
    smc_acceleration,
    smc_acceleration_into,
)
from rspm_drake.control.state import (
    StateLayout,
    matrix_field,
    motor_field,
    scalar_field,
    task_field,
)
from rspm_drake.model import kernels as model_kernels

__all__ = [
    "SMC_TDE",
    "TDE_STATE",
    "TDE_STATE_SIZE",
    "SmcTdeGains",
    "TdeState",
    "backward_difference",
    "held_model_acceleration",
    "smc_tde_law",
    "tde_initial_state",
]


@dataclass(frozen=True, eq=False)
class SmcTdeGains(SmcGains):
    """SMC + TDE gains: those of :class:`SmcGains` with Table III's own Kp and Kd defaults
    (A, gamma and phi_b are SMC's)."""

    kp: GainLike = 175.0
    kd: GainLike = 175.0


class TdeState(NamedTuple):
    """The TDE's internal state: what it keeps of the previous tick, at t - L."""

    tau_prev: np.ndarray  # tau(t-L), the torque it applied, N·m (3,)
    xdot_prev: np.ndarray  # xdot(t-L), the measured rate, rad/s (3,)
    x_prev: np.ndarray  # x(t-L), the measured orientation, rad (3,)
    started: float  # 1 after the first tick; before it there is no history
    H_prev: np.ndarray  # Ĥ(x(t-L)) (3, 3), kept so that each tick evaluates the model once


TDE_STATE = StateLayout(
    TdeState,
    (
        motor_field("tau_prev"),
        task_field("xdot_prev"),
        task_field("x_prev"),
        scalar_field("started"),
        matrix_field("H_prev"),
    ),
)
TDE_STATE_SIZE = TDE_STATE.size


def tde_initial_state() -> np.ndarray:
    """The TDE's state before its first tick (no history: ``started`` = 0)."""
    return TDE_STATE.initial()


def backward_difference(xdot, xdot_prev, period_s: float) -> np.ndarray:
    """xddot(t-L) = (xdot(t) - xdot(t-L)) / L: the mean acceleration over the hold interval
    in which tau(t-L) acted (rad/s²).

    Parameters
    ----------
    xdot, xdot_prev : (3,) array
        The measured rates at t and t - L, rad/s.
    period_s : float
        L, the control period, s.
    """
    return (xdot - xdot_prev) / period_s


TAU_PREV, XDOT_PREV = TDE_STATE.slice("tau_prev").start, TDE_STATE.slice("xdot_prev").start
X_PREV, STARTED = TDE_STATE.slice("x_prev").start, TDE_STATE.slice("started").start
H_PREV = TDE_STATE.slice("H_prev").start


@law_tick_kernel
def _tick(p_model, g, x, xd, desired, state, period_s, tau_out, state_out):
    h = np.empty((3, 3))
    c = np.empty((3, 3))
    grav = np.empty(3)
    js = np.empty((3, 3))
    jsd = np.empty((3, 3))
    status, limb = model_kernels.dynamics_into(p_model, x, xd, h, c, grav, js, jsd)
    if status != model_kernels.OK:
        return status, limb
    a = np.empty(3)
    smc_acceleration_into(g, x, xd, desired, state, a)
    started = state[STARTED] > 0.5
    for r in range(3):
        h_a = h[r, 0] * a[0] + h[r, 1] * a[1] + h[r, 2] * a[2]
        if started:
            # tau(t-L) - Ĥ(x(t-L)) xddot(t-L), xddot(t-L) the backward difference of xdot
            delayed = state[TAU_PREV + r]
            for k in range(3):
                delayed -= state[H_PREV + 3 * r + k] * ((xd[k] - state[XDOT_PREV + k]) / period_s)
        else:
            delayed = c[r, 0] * xd[0] + c[r, 1] * xd[1] + c[r, 2] * xd[2] + grav[r]
        tau_out[r] = h_a + delayed
    for k in range(3):
        state_out[TAU_PREV + k] = tau_out[k]
        state_out[XDOT_PREV + k] = xd[k]
        state_out[X_PREV + k] = x[k]
    state_out[STARTED] = 1.0
    for k in range(9):
        state_out[H_PREV + k] = h[k // 3, k % 3]
    return model_kernels.OK, -1


def smc_tde_law(model, gains: SmcTdeGains, x, xdot, desired: Desired, state, period_s):
    """SMC with time-delay estimation (the module docstring), L = ``period_s``.

    xddot(t-L) is :func:`backward_difference` of the measured rate. On the first tick there
    is no history and the delayed term is the model's own Ĉ xdot + Ĝ. ``state`` is the flat
    vector of :data:`TDE_STATE` (:class:`TdeState`); the compiled tick keeps
    (tau, xdot, x, 1, Ĥ(x)) in it for the next.

    Parameters
    ----------
    model : RobotParams
        The controller's model (Ĥ, and Ĉ, Ĝ on the first tick).
    gains : SmcTdeGains
        The SMC gains of u.
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d, xdot_d, xddot_d.
    state : (n,) array
        The history at t - L (:data:`TDE_STATE`; :func:`tde_initial_state` before the
        first tick).
    period_s : float
        L, the control period, s.

    Returns
    -------
    tau : (3,) array
        Motor torques, N·m.
    new_state : (n,) array
        The history for the next tick.
    """
    return SMC_TDE.compiled_tick(model, gains, x, xdot, desired, state, period_s)


def held_model_acceleration(u, a_prev, xdot, xdot_prev, period_s: float) -> np.ndarray:
    """The TDE's commanded acceleration when Ĥ and Ĉ xdot + Ĝ are held over a tick (the
    error model's form of the law): a_k = u_k + a_{k-1} - xddot_{k-1}, the torque law divided
    through by Ĥ with tau(t-L) = Ĥ a_{k-1} + Ĉ xdot + Ĝ (rad/s²).

    Parameters
    ----------
    u : (3,) array
        The SMC acceleration u_k, rad/s².
    a_prev : (3,) array
        The previous tick's commanded acceleration a_{k-1}, rad/s².
    xdot, xdot_prev : (3,) array
        The measured rates at ticks k and k-1, rad/s (their backward difference is
        xddot_{k-1}).
    period_s : float
        L, the control period, s.
    """
    return u + a_prev - backward_difference(xdot, xdot_prev, period_s)


# its a is the SMC's u; the delayed estimate makes it a delay law
SMC_TDE = ControlLaw(
    kind="smc_tde",
    title="SMC + TDE",
    gains_type=SmcTdeGains,
    acceleration=smc_acceleration,
    layout=TDE_STATE,
    kernel=_tick,
    pack_gains=pack_smc_gains,
    delayed_acceleration=held_model_acceleration,
    feedback_step=lambda gains: 1e-3 * gains.boundary_layer,
)
