"""Ankle resistance torque (ART) with hysteresis, its linear predictive model, and the observer.

Section 7 of the paper and scenarios.md ("Ankle resistance torque"). Sagittal ankle angle
theta_a = phi in degrees, rate in deg/s. ``F`` is the moment (world frame, N·m) that the robot
must supply to move the ankle: the ankle's moment on the MP is -F, so the plant reads
H xddot + C xdot + G = tau - J_a^-T F (rspm-model.md §5).

Sign conventions of the compensation (the paper's are inconsistent, see ``ObserverState``):

- LPM, Eqs. (58)-(59): tau_rl = J_a^-T (F_rl, 0, 0) is added to the controller's torque.
- The observer of Eq. (60) estimates tau_e = tau_rl - tau_r (Section 7.1, Eq. (61)) as xi_e;
  the torque that cancels it is -xi_e, so the RLPM adds tau_rl - xi_e (Eq. (69) prints
  +xi_e, which is right only for tau_e defined as tau_r - tau_rl).

The arithmetic is compiled once in :mod:`rspm_drake.model.ankle_kernels`; the functions
here validate, pack and call it (layer 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from rspm_drake.errors import ParameterError, positive_number
from rspm_drake.model import ankle_kernels
from rspm_drake.model.params import box_inertia


@dataclass(frozen=True)
class AnkleParams:
    """The "actual" ankle of scenarios.md (defaults), in the units of its fields."""

    f0_nm: float = 1.8  # F0*: resistance at theta_a = 0, N·m
    k_dorsi_nm_per_deg: float = 0.04  # Kdf*: stiffness for theta_a >= 0
    k_plantar_nm_per_deg: float = 0.36  # Kpf*: stiffness for theta_a < 0
    damping_nms_per_deg: float = 0.005  # b
    hysteresis_nm: float = 0.6  # k_h
    yield_angle_deg: float = 4.0  # theta_y of the Bouc-Wen state
    bouc_wen_beta: float = 0.5  # beta in [0, 1]
    k_inversion_nm_per_deg: float = 0.08
    k_axial_nm_per_deg: float = 0.02
    damping_other_nms_per_deg: float = 0.005
    foot_mass_kg: float = 1.05
    foot_com_m: tuple[float, float, float] = (0.0, 0.05, -0.05)  # MP frame
    foot_size_m: tuple[float, float, float] = (0.25, 0.09, 0.07)

    def __post_init__(self):
        for name in (
            "k_dorsi_nm_per_deg",
            "k_plantar_nm_per_deg",
            "damping_nms_per_deg",
            "hysteresis_nm",
            "k_inversion_nm_per_deg",
            "k_axial_nm_per_deg",
            "damping_other_nms_per_deg",
        ):
            positive_number(name, getattr(self, name), allow_zero=True)
        positive_number("yield_angle_deg", self.yield_angle_deg)
        positive_number("foot_mass_kg", self.foot_mass_kg, allow_zero=True)
        if not np.isfinite(self.f0_nm):
            raise ParameterError(f"f0_nm = {self.f0_nm} is not finite")
        if not (np.isfinite(self.bouc_wen_beta) and 0.0 <= self.bouc_wen_beta <= 1.0):
            raise ParameterError(
                f"bouc_wen_beta = {self.bouc_wen_beta} is outside the valid range [0, 1]"
            )
        for size in self.foot_size_m:
            positive_number("foot_size_m", size)

    @cached_property
    def packed(self) -> np.ndarray:
        """The flat parameters of ``ankle_kernels`` (f0 .. damping_other)."""
        return np.array([
            self.f0_nm, self.k_dorsi_nm_per_deg, self.k_plantar_nm_per_deg,
            self.damping_nms_per_deg, self.hysteresis_nm, self.yield_angle_deg,
            self.bouc_wen_beta, self.k_inversion_nm_per_deg, self.k_axial_nm_per_deg,
            self.damping_other_nms_per_deg,
        ])  # fmt: skip

    @property
    def foot_payload(self):
        """(mass, com in the MP frame, inertia about the com) of the foot, for the plant."""
        mass = self.foot_mass_kg
        return mass, np.array(self.foot_com_m), box_inertia(mass, self.foot_size_m)


@dataclass(frozen=True)
class LinearPredictiveModel:
    """Eq. (58): F_rl = F0 + (Kdf theta_a if theta_a > 0 else Kpf theta_a), theta_a in deg."""

    f0_nm: float
    k_dorsi_nm_per_deg: float
    k_plantar_nm_per_deg: float

    def __post_init__(self):
        if not np.isfinite(self.f0_nm):
            raise ParameterError(f"LPM f0_nm = {self.f0_nm} is not finite")
        positive_number("LPM k_dorsi_nm_per_deg", self.k_dorsi_nm_per_deg, allow_zero=True)
        positive_number("LPM k_plantar_nm_per_deg", self.k_plantar_nm_per_deg, allow_zero=True)

    @cached_property
    def packed(self) -> np.ndarray:
        """(F0, Kdf, Kpf) for ``ankle_kernels``."""
        return np.array([self.f0_nm, self.k_dorsi_nm_per_deg, self.k_plantar_nm_per_deg])


# Table V: the four LPM cases (F0 N·m, Kdf, Kpf N·m/deg).
TABLE_V_CASES = {
    1: LinearPredictiveModel(1.8, 0.04, 0.36),
    2: LinearPredictiveModel(6.0, 0.04, 0.36),
    3: LinearPredictiveModel(-2.0, 0.04, 0.36),
    4: LinearPredictiveModel(-2.0, 0.1, 0.55),
}


def elastic_sagittal(theta_a_deg, f0: float, k_dorsi: float, k_plantar: float):
    """The piecewise-linear elastic part F0 + K theta_a (dorsi for theta_a >= 0).

    Parameters
    ----------
    theta_a_deg : float or array
        Sagittal ankle angle theta_a (= phi), deg.
    f0 : float
        F0, the value at theta_a = 0, N·m.
    k_dorsi, k_plantar : float
        The stiffness K for theta_a >= 0 (dorsiflexion) and theta_a < 0 (plantarflexion),
        N·m/deg.

    Returns
    -------
    float array
        N·m, of the shape of ``theta_a_deg``.
    """
    theta_a_deg = np.asarray(theta_a_deg, dtype=float)
    return f0 + np.where(theta_a_deg >= 0.0, k_dorsi, k_plantar) * theta_a_deg


def bouc_wen_rate(z: float, theta_a_dot_deg: float, ankle: AnkleParams) -> float:
    """zdot = (thetadot / theta_y) (1 - ``|z|`` (beta sgn(thetadot z) + 1 - beta)), 1/s.

    Parameters
    ----------
    z : float
        The Bouc-Wen hysteresis state (dimensionless).
    theta_a_dot_deg : float
        Sagittal ankle rate thetadot_a (= phidot), deg/s.
    ankle : AnkleParams
        Gives theta_y (``yield_angle_deg``) and beta (``bouc_wen_beta``).
    """
    return ankle_kernels.bouc_wen_rate(ankle.packed, float(z), float(theta_a_dot_deg))


def resistance_moment(x, xdot, z: float, ankle: AnkleParams) -> np.ndarray:
    """F (3,), world frame, N·m: the moment the robot must supply (scenarios.md).

    Sagittal: F0* + elastic + b thetadot_a + k_h z about the world x axis; inversion/eversion
    and axial: stiffness and damping about y and z.

    Parameters
    ----------
    x : (3,) array
        MP orientation (phi, theta, psi), rad; theta_a = phi.
    xdot : (3,) array
        Euler-angle rates, rad/s.
    z : float
        The Bouc-Wen hysteresis state (dimensionless).
    ankle : AnkleParams
    """
    out = np.empty(3)
    ankle_kernels.resistance_into(
        ankle.packed, np.asarray(x, dtype=float), np.asarray(xdot, dtype=float), float(z), out
    )
    return out


def lpm_moment(x, lpm: LinearPredictiveModel) -> np.ndarray:
    """(F_rl, 0, 0) of Eq. (59), N·m (at theta_a = 0 both branches give F0)."""
    out = np.empty(3)
    ankle_kernels.lpm_into(lpm.packed, np.asarray(x, dtype=float), out)
    return out


def lpm_torque(moment_map: np.ndarray, x, lpm: LinearPredictiveModel) -> np.ndarray:
    """tau_rl = J_a^-T (F_rl, 0, 0) (Eq. (59)), with the controller's J_a^-T.

    Parameters
    ----------
    moment_map : (3, 3) array
        The controller model's J_a^-T at ``x`` (``DynamicsTerms.moment_map``).
    x : (3,) array
        MP orientation (phi, theta, psi), rad; theta_a = phi.
    lpm : LinearPredictiveModel

    Returns
    -------
    (3,) array
        tau_rl, N·m, in actuator space.
    """
    return moment_map @ lpm_moment(x, lpm)


@dataclass
class ObserverState:
    """Discrete state of the observer of Eq. (60) at control period T.

    xi_e = K (H^ xdot - H^ xdot(0) - integral_0^t (tau - C^ xdot - G^ + dH^/dt xdot + xi_e) ds)
    with tau the torque applied besides the LPM term. Its rate is xi_e-dot = K (tau_e - xi_e)
    (Eq. (65)) for an exact model, i.e. a first-order estimate with time constant 1/K. The
    integral is a forward-Euler sum over control ticks.
    """

    integral: np.ndarray = field(default_factory=lambda: np.zeros(3))
    momentum0: np.ndarray | None = None
    xi: np.ndarray = field(default_factory=lambda: np.zeros(3))


def scalar_gain(gain) -> float:
    """K of an observer gain given as K or K I (the observer's gain is isotropic).

    Raises
    ------
    ParameterError
        A matrix that is not a multiple of the identity.
    """
    matrix = np.asarray(gain, dtype=float)
    if matrix.ndim == 0:
        return float(matrix)
    if matrix.shape != (3, 3) or not np.array_equal(matrix, matrix[0, 0] * np.eye(3)):
        raise ParameterError(f"observer gain = {matrix.tolist()}; expected K or K I")
    return float(matrix[0, 0])


def observer_update(
    state: ObserverState,
    gain: np.ndarray,
    period_s: float,
    terms,
    tau_applied: np.ndarray,
) -> ObserverState:
    """Advance the observer one control period and return the new state.

    ``terms`` is the controller model's ``DynamicsTerms`` at the measured (x, xdot);
    ``tau_applied`` the torque applied during the last period besides the LPM term.

    Parameters
    ----------
    state : ObserverState
        The state before the period; without ``momentum0`` (the first update) the current
        H xdot becomes it.
    gain : float or (3, 3) array
        The observer gain K, or K I (:func:`scalar_gain`), 1/s.
    period_s : float
        The control period T, s.
    terms : DynamicsTerms
        The controller model's terms at the measured (x, xdot).
    tau_applied : (3,) array
        N·m, in actuator space.

    Raises
    ------
    ParameterError
        A gain matrix that is not a multiple of the identity.
    """
    momentum0 = terms.H @ terms.xdot if state.momentum0 is None else state.momentum0
    xi, integral = ankle_kernels.observer_step(
        terms.H, terms.C, terms.G, terms.J_sigma, terms.J_sigma_dot, terms.xdot,
        np.asarray(tau_applied, dtype=float), scalar_gain(gain), period_s,
        np.asarray(state.xi, dtype=float), np.asarray(state.integral, dtype=float), momentum0,
    )  # fmt: skip
    return ObserverState(integral=integral, momentum0=momentum0, xi=xi)
