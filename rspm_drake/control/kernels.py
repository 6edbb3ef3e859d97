"""The tracking laws compiled (numba): one tick of CTC, SMC, SMC + TDE or the PC on flat
arrays, allocation-free, for the digital controllers' LeafSystems and the batch engine alike.

Each law's arithmetic lives here once; the law modules (``ctc``, ``smc``, ``tde``, ``pc``)
keep its gains, its named state and its Python entry points, which pack the gains once
(:func:`pack_gains`) and call these kernels.

Packed gains (``pack_gains``), a float64 vector whose layout depends on the law:

    CTC:       kp (9), kd (9)
    SMC, TDE:  kp (9), kd (9), surface A (9), switching gamma (9), 1 / phi_b
    PC:        kp (9), kd (9), adaptation G_a (9), backstepping B (9), P (9), epsilon,
               variant (0 proof, 1 literal)

(3, 3) matrices row-major. Law kinds are the ints of ``KINDS``. The desired state is the
controllers' 9-vector (x_d, xdot_d, xddot_d); the internal state the flat vector of the
law's layout (CTC, SMC: empty; TDE: tau_prev, xdot_prev, x_prev, started, H_prev (9); PC:
etâ).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rspm_drake.model import kernels as model_kernels

__all__ = [
    "CTC",
    "KINDS",
    "PC",
    "SMC",
    "SMC_TDE",
    "law_acceleration",
    "law_adaptation",
    "law_tick",
    "pack_gains",
]

CTC, SMC, SMC_TDE, PC = 0, 1, 2, 3
KINDS = {"ctc": CTC, "smc": SMC, "smc_tde": SMC_TDE, "pc": PC}

_jit = njit(cache=True, error_model="numpy", nogil=True)


def _flat(matrix) -> np.ndarray:
    return np.ascontiguousarray(matrix, dtype=float).reshape(9)


def pack_gains(kind: str, gains) -> np.ndarray:
    """The packed gains (module docstring) of ``gains``, a law's gains dataclass."""
    parts = [_flat(gains.kp), _flat(gains.kd)]
    if kind in ("smc", "smc_tde"):
        parts += [_flat(gains.surface), _flat(gains.switching),
                  np.array([1.0 / gains.boundary_layer])]  # fmt: skip
    elif kind == "pc":
        parts += [_flat(gains.adaptation), _flat(gains.backstepping), _flat(gains.P),
                  np.array([gains.epsilon, 0.0 if gains.variant == "proof" else 1.0])]  # fmt: skip
    packed = np.concatenate(parts)
    packed.setflags(write=False)
    return packed


@_jit
def _mv(g, offset, v, out):
    """out = M v for the row-major (3, 3) M at g[offset:offset + 9]."""
    for r in range(3):
        row = offset + 3 * r
        out[r] = g[row] * v[0] + g[row + 1] * v[1] + g[row + 2] * v[2]


@_jit
def _pd_acceleration(g, x, xd, desired, out):
    """out = xddot_d + Kd edot + Kp e; returns nothing (e = x_d - x, edot = xdot_d - xdot)."""
    e = np.empty(3)
    edot = np.empty(3)
    for k in range(3):
        e[k] = desired[k] - x[k]
        edot[k] = desired[3 + k] - xd[k]
    kp_e = np.empty(3)
    kd_edot = np.empty(3)
    _mv(g, 0, e, kp_e)
    _mv(g, 9, edot, kd_edot)
    for k in range(3):
        out[k] = desired[6 + k] + kd_edot[k] + kp_e[k]


@_jit
def _smc_acceleration(g, x, xd, desired, out):
    """The SMC's a: the PD acceleration + gamma sat((A e + edot) / phi_b)."""
    _pd_acceleration(g, x, xd, desired, out)
    e = np.empty(3)
    for k in range(3):
        e[k] = desired[k] - x[k]
    a_e = np.empty(3)
    _mv(g, 18, e, a_e)
    switch = np.empty(3)
    inverse_width = g[36]
    for k in range(3):
        s = (a_e[k] + desired[3 + k] - xd[k]) * inverse_width
        switch[k] = min(max(s, -1.0), 1.0)
    term = np.empty(3)
    _mv(g, 27, switch, term)
    for k in range(3):
        out[k] += term[k]


@_jit
def _pc_terms(g, x, xd, desired, state, acceleration_out, rate_out):
    """The PC's a_r (Eq. (37)) and etâdot = 2 G_a h (Eq. (54)), h = Pᵀ z̄, z̄ = z2 + B z1."""
    _pd_acceleration(g, x, xd, desired, acceleration_out)
    z1 = np.empty(3)
    for k in range(3):
        z1[k] = x[k] - desired[k]
    b_z1 = np.empty(3)
    _mv(g, 27, z1, b_z1)
    z_bar = np.empty(3)
    for k in range(3):
        z_bar[k] = xd[k] - desired[3 + k] + b_z1[k]
    h = np.empty(3)
    for r in range(3):  # Pᵀ z̄: column r of P
        h[r] = g[36 + r] * z_bar[0] + g[39 + r] * z_bar[1] + g[42 + r] * z_bar[2]
    literal = g[46] > 0.5
    if literal:
        norm = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
        divisor = norm if norm > g[45] else g[45]
        for k in range(3):
            acceleration_out[k] += -h[k] - state[k] * (h[k] / divisor)
    else:
        for k in range(3):
            acceleration_out[k] += -h[k] - state[k]
    rate = np.empty(3)
    _mv(g, 18, h, rate)
    for k in range(3):
        rate_out[k] = 2.0 * rate[k]


@_jit
def law_acceleration(kind, g, x, xd, desired, state, out):
    """The law's commanded acceleration a (Eq. (36); SMC + TDE: its u) into ``out``."""
    if kind == CTC:
        _pd_acceleration(g, x, xd, desired, out)
    elif kind == SMC or kind == SMC_TDE:
        _smc_acceleration(g, x, xd, desired, out)
    else:
        rate = np.empty(3)
        _pc_terms(g, x, xd, desired, state, out, rate)


@_jit
def law_adaptation(g, x, xd, desired, state, out):
    """The PC's etâdot = 2 G_a h (Eq. (54)) into ``out``."""
    acceleration = np.empty(3)
    _pc_terms(g, x, xd, desired, state, acceleration, out)


@_jit
def law_tick(kind, p_model, g, x, xd, desired, state, period_s, tau_out, state_out):
    """One tick of the law: tau = Ĥ a + Ĉ xdot + Ĝ (Eq. (36); TDE: its delayed form) into
    ``tau_out`` and the new internal state into ``state_out``, with the controller's model
    ``p_model`` (``RobotParams.packed``). Returns (status, limb) of the model at x (see
    ``model.kernels.dynamics_into``); on a failure nothing is written."""
    h = np.empty((3, 3))
    c = np.empty((3, 3))
    grav = np.empty(3)
    js = np.empty((3, 3))
    jsd = np.empty((3, 3))
    status, limb = model_kernels.dynamics_into(p_model, x, xd, h, c, grav, js, jsd)
    if status != model_kernels.OK:
        return status, limb
    a = np.empty(3)
    if kind == PC:
        rate = np.empty(3)
        _pc_terms(g, x, xd, desired, state, a, rate)
        for k in range(3):
            state_out[k] = state[k] + period_s * rate[k]
    elif kind == CTC:
        _pd_acceleration(g, x, xd, desired, a)
    else:
        _smc_acceleration(g, x, xd, desired, a)
    for r in range(3):
        h_a = h[r, 0] * a[0] + h[r, 1] * a[1] + h[r, 2] * a[2]
        if kind == SMC_TDE and state[9] > 0.5:
            # tau(t-L) - Ĥ(x(t-L)) xddot(t-L), xddot(t-L) the backward difference of xdot
            delayed = state[r]
            for k in range(3):
                delayed -= state[10 + 3 * r + k] * ((xd[k] - state[3 + k]) / period_s)
        else:
            delayed = c[r, 0] * xd[0] + c[r, 1] * xd[1] + c[r, 2] * xd[2] + grav[r]
        tau_out[r] = h_a + delayed
    if kind == SMC_TDE:
        for k in range(3):
            state_out[k] = tau_out[k]
            state_out[3 + k] = xd[k]
            state_out[6 + k] = x[k]
        state_out[9] = 1.0
        for k in range(9):
            state_out[10 + k] = h[k // 3, k % 3]
    return model_kernels.OK, -1
