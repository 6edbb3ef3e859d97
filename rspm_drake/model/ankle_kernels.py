"""The ankle compiled (numba): its resistance with hysteresis, the Bouc-Wen rate, and one tick
of the LPM / RLPM compensation with the observer of Eq. (60), on flat arrays.

The math of ``rspm_drake.model.ankle`` (whose functions call these kernels) written once, for
the ankle's LeafSystems and the batch engine alike; conventions are that module's.

Packed ankle (``AnkleParams.packed``): f0, Kdf, Kpf, b, k_h, theta_y, beta, K_inversion,
K_axial, b_other (the fields' units). Packed LPM (``LinearPredictiveModel.packed``): F0, Kdf,
Kpf. Compensator state (16): tau (3), xi (3), integral (3), momentum0 (3), started (1),
F (3). Modes: 0 none, 1 LPM, 2 RLPM (``MODES``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rspm_drake.model import kernels as model_kernels

__all__ = [
    "MODES",
    "bouc_wen_rate",
    "compensator_tick",
    "lpm_into",
    "observer_step",
    "resistance_into",
]

MODES = {"none": 0, "lpm": 1, "rlpm": 2}
DEG = 180.0 / math.pi

_jit = njit(cache=True, error_model="numpy", nogil=True)


@_jit
def bouc_wen_rate(a, z, theta_a_dot_deg):
    """zdot = (thetadot / theta_y) (1 - ``|z|`` (beta sgn(thetadot z) + 1 - beta)), 1/s.

    Parameters
    ----------
    a : (10,) array
        The packed ankle (module docstring): theta_y is ``a[5]``, deg, and beta ``a[6]``.
    z : float
        The Bouc-Wen hysteresis state (dimensionless).
    theta_a_dot_deg : float
        Sagittal ankle rate thetadot_a (= phidot), deg/s.
    """
    beta = a[6]
    product = theta_a_dot_deg * z
    sign = 0.0 if product == 0.0 else math.copysign(1.0, product)
    return (theta_a_dot_deg / a[5]) * (1.0 - abs(z) * (beta * sign + 1.0 - beta))


@_jit
def resistance_into(a, x, xd, z, out):
    """F (3,) into ``out``: F0* + elastic + b thetadot_a + k_h z about x (sagittal), and
    stiffness and damping about y and z (scenarios.md).

    Parameters
    ----------
    a : (10,) array
        The packed ankle (module docstring).
    x : (3,) array
        MP orientation (phi, theta, psi), rad; theta_a = phi.
    xd : (3,) array
        Euler-angle rates, rad/s.
    z : float
        The Bouc-Wen hysteresis state (dimensionless).
    out : (3,) array
        Receives F, world frame, N·m.
    """
    theta = x[0] * DEG
    stiffness = a[1] if theta >= 0.0 else a[2]
    out[0] = a[0] + stiffness * theta + a[3] * (xd[0] * DEG) + a[4] * z
    out[1] = a[7] * (x[1] * DEG) + a[9] * (xd[1] * DEG)
    out[2] = a[8] * (x[2] * DEG) + a[9] * (xd[2] * DEG)


@_jit
def lpm_into(lpm, x, out):
    """(F_rl, 0, 0) of Eqs. (58)-(59) into ``out`` (theta_a = 0 takes the plantar branch's
    F0, which is the same F0).

    Parameters
    ----------
    lpm : (3,) array
        The packed LPM (F0 N·m, Kdf and Kpf N·m/deg).
    x : (3,) array
        MP orientation (phi, theta, psi), rad; theta_a = phi.
    out : (3,) array
        Receives (F_rl, 0, 0), N·m.
    """
    theta = x[0] * DEG
    stiffness = lpm[1] if theta > 0.0 else lpm[2]
    out[0] = lpm[0] + stiffness * theta
    out[1] = 0.0
    out[2] = 0.0


@_jit
def observer_step(h, c, g, js, jsd, xd, applied, gain, period_s, xi, integral, momentum0):
    """One tick of the observer of Eq. (60): (xi, integral) after the period, from the
    controller model's H, C, G, J_sigma and its rate at the measured (x, xd) and the torque
    applied besides the LPM term.

    Parameters
    ----------
    h, c : (3, 3) arrays
        The model's H and C (Eq. (35)) at (x, xd).
    g : (3,) array
        The model's G, N·m.
    js, jsd : (3, 3) arrays
        J_sigma and its time derivative along ``xd`` (for dH/dt, ``kernels.inertia_rate``).
    xd : (3,) array
        The measured Euler-angle rates, rad/s.
    applied : (3,) array
        The torque applied during the period besides the LPM term, N·m.
    gain : float
        The observer gain K, 1/s.
    period_s : float
        The control period T, s (the forward-Euler step of the integral).
    xi : (3,) array
        The estimate xi_e before the tick, N·m.
    integral : (3,) array
        The integral of Eq. (60) before the tick, N·m·s.
    momentum0 : (3,) array
        H xdot at the observer's start, N·m·s.
    """
    momentum = h @ xd
    integrand = applied - c @ xd - g + model_kernels.inertia_rate(h, c, js, jsd) @ xd + xi
    integral = integral + period_s * integrand
    return gain * (momentum - momentum0 - integral), integral


@_jit
def _moment_map(x, js):
    """J_a^-T = J_sigma^-T E^T (3, 3)."""
    _, e_cols, _, _ = model_kernels.euler_terms(x, np.zeros(3))
    inverse = model_kernels.inverse_columns(js)  # row r of J_sigma^-T: column r of J_sigma^-1
    out = np.empty((3, 3))
    for r in range(3):
        for c in range(3):  # (E^T)[k, c] = e_cols[k][c]
            out[r, c] = (inverse[r][0] * e_cols[0][c] + inverse[r][1] * e_cols[1][c]
                         + inverse[r][2] * e_cols[2][c])  # fmt: skip
    return out


@_jit
def compensator_tick(p_model, mode, lpm, gain, period_s, x, xd, tau_controller, old, new):
    """One tick of the compensator (``systems.ankle.ResistanceCompensator``): ``new`` (16)
    from ``old`` at the measured (x, xd), with the controller's torque of the last period.
    Returns (status, limb) of the model at x; on a failure ``new`` is ``old``.

    Parameters
    ----------
    p_model : array
        The controller model's packed parameters (``RobotParams.packed``).
    mode : int
        0 none (``new`` all zero), 1 LPM, 2 RLPM (``MODES``).
    lpm : (3,) array
        The packed LPM.
    gain : float
        The observer gain K, 1/s (RLPM).
    period_s : float
        The control period T, s.
    x, xd : (3,) arrays
        The measured orientation, rad, and Euler-angle rates, rad/s.
    tau_controller : (3,) array
        The controller's torque during the last period, N·m (without the compensation).
    old, new : (16,) arrays
        The compensator state before and after the tick (layout: module docstring);
        ``new[0:3]`` is the compensation torque to add, ``new[13:16]`` the estimated F.
    """
    new[:] = old
    if mode == 0:
        new[:] = 0.0
        return model_kernels.OK, -1
    h, c, g = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    js, jsd = np.empty((3, 3)), np.empty((3, 3))
    status, limb = model_kernels.dynamics_into(p_model, x, xd, h, c, g, js, jsd)
    if status != model_kernels.OK:
        return status, limb
    moment_map = _moment_map(x, js)
    predicted = np.empty(3)
    lpm_into(lpm, x, predicted)
    tau = moment_map @ predicted
    estimate = predicted.copy()
    xi = old[3:6].copy()
    integral, momentum0 = old[6:9].copy(), old[9:12].copy()
    if mode == 2:
        if old[12] < 0.5:  # first tick: no torque history yet, only the initial momentum
            momentum0 = h @ xd
        else:  # applied: the controller's torque plus the observer's own -xi
            xi, integral = observer_step(
                h, c, g, js, jsd, xd, tau_controller - xi, gain, period_s, xi, integral,
                momentum0,
            )  # fmt: skip
        tau = tau - xi
        estimate = predicted - np.linalg.solve(moment_map, xi)
    new[0:3], new[3:6], new[6:9], new[9:12] = tau, xi, integral, momentum0
    new[12] = 1.0
    new[13:16] = estimate
    return model_kernels.OK, -1
