"""What the compiled ticks of every law share (numba): their signatures, the decorators
that compile a law's tick and acceleration, and the arithmetic several laws use.

A law's compiled tick (``ControlLaw.kernel``) has the one signature :data:`TICK_SIGNATURE`:

    tick(p_model, g, x, xd, desired, state, period_s, tau_out, state_out) -> (status, limb)

``p_model`` the controller's model (``RobotParams.packed``, read-only), ``g`` the law's
packed gains (the flat vector of its gains layout, read-only), ``x``, ``xd`` the measured
orientation and rate (3), ``desired`` (x_d, xdot_d, xddot_d) (9), ``state`` the flat
internal state of the law's layout; it writes the torque into ``tau_out`` and the new
internal state into ``state_out`` and returns the model's (status, limb) at x
(``model.kernels.dynamics_into``; nothing written on a failure). Compiled with that exact
signature (:func:`law_tick_kernel`), the tick is a first-class function: the batch engine
calls whichever law it is handed through one compiled, cached loop.

A compiled acceleration (:func:`law_acceleration_kernel`) is
``(g, x, xd, desired, state, out) -> None``: the commanded acceleration of Eq. (36) (or an
adaptation rate) into ``out``.

Offsets into ``g`` and ``state`` come from the law's layouts (``StateLayout.slice``), never
written by hand: a law module reads them once into module constants, which numba compiles
in.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from rspm_drake.model import kernels as model_kernels

__all__ = [
    "ACCELERATION_SIGNATURE",
    "TICK_SIGNATURE",
    "TickFunction",
    "law_acceleration_kernel",
    "law_tick_kernel",
    "matrix_vector",
    "model_torque",
    "pd_acceleration",
]

_READ_ONLY = types.Array(types.float64, 1, "C", readonly=True)
_VECTOR = types.float64[::1]

TICK_SIGNATURE = types.UniTuple(types.int64, 2)(
    _READ_ONLY, _READ_ONLY, _VECTOR, _VECTOR, _VECTOR, _VECTOR, types.float64, _VECTOR, _VECTOR
)
ACCELERATION_SIGNATURE = types.void(_READ_ONLY, _VECTOR, _VECTOR, _VECTOR, _VECTOR, _VECTOR)
# The numba type of a compiled tick as an argument of another compiled function.
TickFunction = types.FunctionType(TICK_SIGNATURE)

_OPTIONS = {"cache": True, "error_model": "numpy", "nogil": True}
_jit = njit(**_OPTIONS)


def law_tick_kernel(function):
    """Compile ``function`` as a law's tick (:data:`TICK_SIGNATURE`, cached)."""
    return njit(TICK_SIGNATURE, **_OPTIONS)(function)


def law_acceleration_kernel(function):
    """Compile ``function`` as a law's acceleration or adaptation rate
    (:data:`ACCELERATION_SIGNATURE`, cached)."""
    return njit(ACCELERATION_SIGNATURE, **_OPTIONS)(function)


@_jit
def matrix_vector(g, offset, v, out):
    """out = M v for the row-major (3, 3) M at g[offset:offset + 9].

    Parameters
    ----------
    g : (n,) array
        A law's packed gains.
    offset : int
        Where M starts in ``g``.
    v : (3,) array
        The vector multiplied.
    out : (3,) array
        Written with M v.
    """
    for r in range(3):
        row = offset + 3 * r
        out[r] = g[row] * v[0] + g[row + 1] * v[1] + g[row + 2] * v[2]


@_jit
def pd_acceleration(g, kp_at, kd_at, x, xd, desired, out):
    """out = xddot_d + Kd edot + Kp e (e = x_d - x, edot = xdot_d - xdot), Kp and Kd the
    row-major matrices at g[kp_at:] and g[kd_at:].

    Parameters
    ----------
    g : (n,) array
        A law's packed gains.
    kp_at, kd_at : int
        Where Kp (1/s²) and Kd (1/s) start in ``g``.
    x, xd : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : (9,) array
        (x_d, xdot_d, xddot_d), rad, rad/s, rad/s².
    out : (3,) array
        Written with the commanded acceleration, rad/s².
    """
    e = np.empty(3)
    edot = np.empty(3)
    for k in range(3):
        e[k] = desired[k] - x[k]
        edot[k] = desired[3 + k] - xd[k]
    kp_e = np.empty(3)
    kd_edot = np.empty(3)
    matrix_vector(g, kp_at, e, kp_e)
    matrix_vector(g, kd_at, edot, kd_edot)
    for k in range(3):
        out[k] = desired[6 + k] + kd_edot[k] + kp_e[k]


@_jit
def model_torque(p_model, x, xd, a, tau_out):
    """tau = Ĥ a + Ĉ xdot + Ĝ (Eq. (36)) of the controller's model into ``tau_out``.
    Returns the model's (status, limb) at x; nothing written on a failure.

    Parameters
    ----------
    p_model : (n,) array
        The controller's model, ``RobotParams.packed``.
    x, xd : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    a : (3,) array
        Commanded task-space acceleration, rad/s².
    tau_out : (3,) array
        Written with the torques, N·m.
    """
    h = np.empty((3, 3))
    c = np.empty((3, 3))
    grav = np.empty(3)
    js = np.empty((3, 3))
    jsd = np.empty((3, 3))
    status, limb = model_kernels.dynamics_into(p_model, x, xd, h, c, grav, js, jsd)
    if status != model_kernels.OK:
        return status, limb
    for r in range(3):
        h_a = h[r, 0] * a[0] + h[r, 1] * a[1] + h[r, 2] * a[2]
        tau_out[r] = h_a + (c[r, 0] * xd[0] + c[r, 1] * xd[1] + c[r, 2] * xd[2] + grav[r])
    return model_kernels.OK, -1
