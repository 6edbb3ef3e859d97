"""Sliding-mode control (SMC, Table III): the CTC acceleration plus a boundary-layer
switching term, a = xddot_d + Kd edot + Kp e + gamma sat((A e + edot) / phi_b)."""

from __future__ import annotations

import dataclasses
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
from rspm_drake.control.law import STATELESS, ControlLaw, call_compiled
from rspm_drake.control.state import StateLayout, matrix_field, scalar_field
from rspm_drake.errors import positive_number

__all__ = [
    "SMC",
    "SMC_GAINS",
    "SMC_STATE",
    "SmcGains",
    "outside_boundary_layer",
    "pack_smc_gains",
    "smc_acceleration",
    "smc_acceleration_into",
    "smc_law",
    "smc_sector_feedbacks",
]

SMC_STATE = STATELESS  # stateless


@dataclass(frozen=True, eq=False)
class SmcGains:
    """Sliding-mode gains; the defaults are Table III's (phi_b: scenarios.md), the one place
    they are written (the shipped scenario files and the reports read them from here).

    Attributes
    ----------
    kp, kd : (3, 3)
        PD gains, 1/s², 1/s.
    surface : (3, 3)
        A of the sliding surface sigma = A e + edot, 1/s.
    switching : (3, 3)
        gamma, the switching gain, rad/s²; positive semidefinite.
    boundary_layer : float
        phi_b, the boundary-layer width on sigma, rad/s (not in the paper).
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


class SmcPacked(NamedTuple):
    """The compiled tick's gains (row-major matrices; 1 / phi_b)."""

    kp: np.ndarray
    kd: np.ndarray
    surface: np.ndarray
    switching: np.ndarray
    inverse_width: float


SMC_GAINS = StateLayout(
    SmcPacked,
    (matrix_field("kp"), matrix_field("kd"), matrix_field("surface"),
     matrix_field("switching"), scalar_field("inverse_width")),
)  # fmt: skip
KP, KD = SMC_GAINS.slice("kp").start, SMC_GAINS.slice("kd").start
SURFACE, SWITCHING = SMC_GAINS.slice("surface").start, SMC_GAINS.slice("switching").start
INVERSE_WIDTH = SMC_GAINS.slice("inverse_width").start


def pack_smc_gains(gains: SmcGains) -> np.ndarray:
    """The compiled tick's gains (:data:`SMC_GAINS`); also the TDE's."""
    return SMC_GAINS.pack(
        SmcPacked(gains.kp, gains.kd, gains.surface, gains.switching, 1.0 / gains.boundary_layer)
    )


@law_acceleration_kernel
def smc_acceleration_into(g, x, xd, desired, state, out):
    """The SMC's a: the PD acceleration + gamma sat((A e + edot) / phi_b), into ``out``.

    Parameters
    ----------
    g : (n,) array
        The packed gains (:data:`SMC_GAINS`, :func:`pack_smc_gains`).
    x, xd : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : (9,) array
        (x_d, xdot_d, xddot_d), rad, rad/s, rad/s².
    state : (n,) array
        The law's internal state; unused.
    out : (3,) array
        Written with a, rad/s².
    """
    pd_acceleration(g, KP, KD, x, xd, desired, out)
    e = np.empty(3)
    for k in range(3):
        e[k] = desired[k] - x[k]
    a_e = np.empty(3)
    matrix_vector(g, SURFACE, e, a_e)
    switch = np.empty(3)
    inverse_width = g[INVERSE_WIDTH]
    for k in range(3):
        s = (a_e[k] + desired[3 + k] - xd[k]) * inverse_width
        switch[k] = min(max(s, -1.0), 1.0)
    term = np.empty(3)
    matrix_vector(g, SWITCHING, switch, term)
    for k in range(3):
        out[k] += term[k]


@law_tick_kernel
def _tick(p_model, g, x, xd, desired, state, period_s, tau_out, state_out):
    a = np.empty(3)
    smc_acceleration_into(g, x, xd, desired, state, a)
    return model_torque(p_model, x, xd, a, tau_out)


def smc_acceleration(gains: SmcGains, x, xdot, desired: Desired, state=None) -> np.ndarray:
    """a = xddot_d + Kd edot + Kp e + gamma sat((A e + edot) / phi_b) (rad/s²).

    ``state`` is unused (SMC is stateless; SMC + TDE has a history, which its u ignores).

    Parameters
    ----------
    gains : SmcGains
        Kp, Kd, A, gamma and phi_b.
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d, xdot_d, xddot_d.
    state : array or None
        Unused.
    """
    return call_compiled(smc_acceleration_into, SMC.packed_gains(gains), x, xdot, desired, None)


def smc_law(model, gains: SmcGains, x, xdot, desired: Desired, state, period_s):
    """Sliding-mode control: the CTC law with a boundary-layer switching term in the bracket.

    Stateless: ``state`` is empty and returned as is (the compiled tick).

    Parameters
    ----------
    model : RobotParams
        The controller's model (Ĥ, Ĉ, Ĝ of Eq. (36)).
    gains : SmcGains
        Kp, Kd, A, gamma and phi_b.
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d, xdot_d, xddot_d.
    state : (0,) array
        The (empty) internal state.
    period_s : float
        Control period, s (unused by SMC).

    Returns
    -------
    tau : (3,) array
        Motor torques, N·m.
    new_state : (0,) array
        The internal state after the tick (empty).
    """
    return SMC.compiled_tick(model, gains, x, xdot, desired, state, period_s)


def smc_sector_feedbacks(gains: SmcGains) -> list[np.ndarray]:
    """The sat as the time-varying gain diag(k), k_i in [0, 1/phi_b] (exact):
    a - xddot_d = ([Kp, Kd] + γ diag(k) [A, I]) ξ at the 8 vertices of the k box. At
    k = 1/phi_b this is the linear feedback (the boundary layer's linear region)."""
    top = 1.0 / gains.boundary_layer
    pd = np.hstack([gains.kp, gains.kd])
    surface = np.hstack([gains.surface, np.eye(3)])
    return [
        pd + gains.switching @ np.diag(np.array([a, b, c]) * top) @ surface
        for a in (0, 1)
        for b in (0, 1)
        for c in (0, 1)
    ]


def outside_boundary_layer(gains: SmcGains) -> SmcGains:
    """The gains whose law has at zero error the linear feedback SMC has outside its
    boundary layer: there sat(sigma / phi_b) = ±1 is constant, so only Kp and Kd act
    (the same gains with gamma = 0)."""
    return dataclasses.replace(gains, switching=0.0)


# the differences step 1e-3 phi_b, inside the boundary layer where the sat is linear
SMC = ControlLaw(
    kind="smc",
    title="SMC",
    gains_type=SmcGains,
    acceleration=smc_acceleration,
    kernel=_tick,
    pack_gains=pack_smc_gains,
    sector_feedbacks=smc_sector_feedbacks,
    feedback_step=lambda gains: 1e-3 * gains.boundary_layer,
)
