"""Classical margins of the linearized closed loops (python-control), continuous and sampled.

Each loop (controller + plant) is linearized around a point of the desired trajectory,
x = x_d(t), xdot = xdot_d(t), with the desired acceleration and the controller's internal
state (the PC's etâ, the TDE's history) frozen there (a frozen-time linearization of a
time-varying loop: valid when the trajectory varies slowly against the loop's dynamics,
which the report discusses):

- plant: xddot = f(x, xdot, tau) = H⁻¹(tau - C xdot - G) of the explicit model (nominal
  parameters), Jacobians by central differences, ∂f/∂tau = H⁻¹ exactly;
- controller: the digital law of ``rspm_drake.control.laws`` (the registry entry
  ``LAWS[kind]``: its tick and its internal-state layout, with the gains of the shipped
  scenario files) with the controller's (nominal or perturbed) model, its Jacobians by
  central differences of the tick itself: torque and next internal state with respect to
  the measured state and the internal state.

Two loops per point:

- **continuous**: the law as a continuous-time controller (the PC's forward-Euler update
  read as etâdot = (etâ_{k+1} - etâ_k)/T), the classical analysis of the paper's kind. It
  ignores the 1 kHz sampling: the zero-order hold alone delays the torque by about T/2,
  which costs ω_c T/2 of phase at the crossover ω_c (≈ 6° for CTC at 225 rad/s, ≈ 15°
  for SMC inside its boundary layer at ≈ 520 rad/s).
- **sampled** (exact): the plant discretized with its zero-order hold
  (``control.c2d(..., method="zoh")``, period T of the controller) and closed with the
  discrete law: x_k sampled at t_k and the torque applied on [t_k, t_k+1) (the digital
  controllers sample 1 us before each tick, so there is no further delay). SMC + TDE,
  a discrete-time delay law with no continuous counterpart, has only this loop.

Margins are taken at the actuator inputs (the loop broken at tau): L = -K P,
negative-feedback convention, in s (continuous) or z = e^{jωT} (sampled, ω up to the
Nyquist frequency π/T). Loop at a time: channel i open, the other two closed. Multiloop
(MIMO): the balanced disk margin of all three channels perturbed at once (python-control
``disk_margins``, skew 0, with slycot's μ upper bound AB13MD), on the same frequency grid as
the loop-at-a-time disk margins; without slycot it is reported as not computed and only the
loop-at-a-time (SISO) disk margins are given.

Disk margins (balanced, skew 0) follow the convention of python-control and of Seiler,
Packard and Gahinet, "An introduction to disk margins", IEEE Control Systems Magazine 2020:
each channel's gain may become f = (1 + δ/2)/(1 - δ/2) with ``|δ|`` < α, and
α = 1 / max_ω μ(S - I/2), S = (I + L)⁻¹ (S - I/2 = (S - T)/2). The multiloop α lets every
channel take such an f at once and independently: the structure is three complex scalars,
for which μ equals its D-scaled upper bound (at most three complex blocks), so the only
approximation is the grid (the minimum over it is an upper bound on the exact α). A disk
margin needs an asymptotically stable closed loop; python-control does not check it, so this
module does and reports none for a loop that is not.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq, minimize_scalar

from rspm_drake.analysis.setups import (
    CONTROLLER_SCENARIO,
    ControllerSetup,
    paper_controller,
    paper_scenarios,
)
from rspm_drake.control.laws import Desired
from rspm_drake.model.dynamics import forward_dynamics, task_space_dynamics
from rspm_drake.model.params import RobotParams

# The controllers of the margin study: those of the Table IV baseline file, by name.
MARGIN_CONTROLLERS = tuple(run.controller.name for run in paper_scenarios(CONTROLLER_SCENARIO))


# -- linearization --------------------------------------------------------------------------------
@dataclass(frozen=True)
class LinearizedLoop:
    """A closed loop linearized at one operating point, continuous and sampled.

    plant : (A_p, B_p) of (δx, δxdot) with input δtau (output: the full state), continuous.

    sampled_plant : (Φ, Γ) = its zero-order-hold discretization at ``period_s``.

    digital : (A_k, B_k, C_k, D_k) of the law itself: δc_{k+1} = A_k δc_k + B_k δy_k,
        δtau_k = C_k δc_k + D_k δy_k (c the law's internal state, y = (x, xdot) measured).

    controller : the continuous reading (A_c, B_c, C_c, D_c), δcdot = A_c δc + B_c δy,
        A_c = (A_k - I)/T, B_c = B_k/T; None for SMC + TDE (a delay law).

    A_cl, eigenvalues, loop : the continuous closed-loop matrix, its eigenvalues and
        L(s) = -K(s) P(s) at the actuator inputs (None without a continuous controller).

    A_cl_sampled, eigenvalues_sampled, loop_sampled : the same for the sampled loop
        (eigenvalues in z; L(z) with dt = T).
    """

    controller_name: str
    law: str
    variant: str
    model_name: str
    t: float
    x: np.ndarray
    period_s: float
    plant: tuple
    sampled_plant: tuple
    digital: tuple
    controller: tuple | None
    A_cl: np.ndarray | None
    eigenvalues: np.ndarray | None
    loop: control.StateSpace | None
    A_cl_sampled: np.ndarray
    eigenvalues_sampled: np.ndarray
    loop_sampled: control.StateSpace


def _central_jacobian(function, point: np.ndarray, step: float) -> np.ndarray:
    columns = []
    for i in range(point.size):
        dp = np.zeros_like(point)
        dp[i] = step
        columns.append((function(point + dp) - function(point - dp)) / (2.0 * step))
    return np.column_stack(columns) if columns else np.zeros((0, 0))


def sample_plant(a_p: np.ndarray, b_p: np.ndarray, period_s: float) -> tuple:
    """(Φ, Γ): the zero-order-hold discretization of x' = A_p x + B_p u at ``period_s``
    (``control.c2d(..., method="zoh")``).

    Parameters
    ----------
    a_p : (n, n) array
        A_p.
    b_p : (n, m) array
        B_p.
    period_s : float
        The hold's period T, s.

    Returns
    -------
    tuple of array
        (Φ, Γ), (n, n) and (n, m).
    """
    n = a_p.shape[0]
    sampled = control.c2d(control.ss(a_p, b_p, np.eye(n), 0.0), period_s, method="zoh")
    return np.asarray(sampled.A), np.asarray(sampled.B)


def actuator_loop(plant: tuple, controller: tuple, dt=None) -> control.StateSpace:
    """L = -K P broken at the plant input: states (plant, controller), input the plant's
    input u, output minus the controller's torque (D = 0: the plant is strictly proper).
    ``plant`` = (A, B) with the full state measured; ``controller`` = (A_c, B_c, C_c, D_c);
    ``dt`` None for continuous time, else the sampling period (then all matrices are the
    discrete ones).

    Parameters
    ----------
    plant : tuple of array
        (A, B) of the plant, its full state measured.
    controller : tuple of array
        (A_c, B_c, C_c, D_c) of the controller, its input the plant's state.
    dt : float, optional
        The sampling period, s; None for continuous time.
    """
    a_p, b_p = plant
    a_c, b_c, c_c, d_c = controller
    n_p, n_c, m = a_p.shape[0], a_c.shape[0], b_p.shape[1]
    a = np.block([[a_p, np.zeros((n_p, n_c))], [b_c, a_c]])
    b = np.vstack([b_p, np.zeros((n_c, m))])
    c = -np.hstack([d_c, c_c])
    if dt is None:
        return control.ss(a, b, c, np.zeros((m, m)))
    return control.ss(a, b, c, np.zeros((m, m)), dt)


def closed_loop_matrix(plant: tuple, controller: tuple) -> np.ndarray:
    """[[A_p + B_p D_c, B_p C_c], [B_c, A_c]] (continuous or discrete alike)."""
    a_p, b_p = plant
    a_c, b_c, c_c, d_c = controller
    return np.block([[a_p + b_p @ d_c, b_p @ c_c], [b_c, a_c]])


def _operating_state(setup: ControllerSetup, model, x0, v0, desired, eta_hat, period):
    """(internal state at the point, indices of it that are differentiated).

    An adapted law (the PC): its etâ, frozen at ``eta_hat``. A law with a delayed estimate
    (SMC + TDE): the state its own tick leaves at the previous sample on the desired
    trajectory through the point (x0 - T v0, v0 - T xddot_d); its "started" flag (a field
    of the law's layout) is held, not differentiated.
    """
    law = setup.law
    if law.adaptation is not None:
        state = np.asarray(eta_hat if eta_hat is not None else law.initial_state(), float)
        return state, np.arange(state.size)
    if law.delayed_acceleration is not None:
        x_prev, v_prev = x0 - period * v0, v0 - period * desired.xddot
        previous = Desired(desired.x - period * desired.xdot, v_prev, desired.xddot)
        _, state = law(model, setup.gains, x_prev, v_prev, previous, law.initial_state(), period)
        held = law.layout.indices("started")
        return np.asarray(state, float), np.setdiff1d(np.arange(len(state)), held)
    return np.zeros(0), np.arange(0)


def linearize_loop(
    setup: ControllerSetup,
    plant: RobotParams,
    model: RobotParams,
    x,
    xdot,
    xddot_d,
    eta_hat=None,
    model_name: str = "",
    t: float = np.nan,
    step: float = 1e-6,
) -> LinearizedLoop:
    """Linearize controller + plant at x = x_d, xdot = xdot_d (with xddot_d and the law's
    internal state frozen), continuous and sampled (see the module docstring).

    Parameters
    ----------
    setup : ControllerSetup
        The controller (law, gains, period) of the shipped scenarios.
    plant, model : RobotParams
        The plant's robot and the controller's model.
    x, xdot : (3,) array
        The point, x = x_d and xdot = xdot_d, rad and rad/s.
    xddot_d : (3,) array
        The desired acceleration there (frozen), rad/s².
    eta_hat : (3,) array, optional
        The PC's etâ at the point (default zero); used by an adapted law only.
    model_name : str
        The model's name, recorded in the result.
    t : float
        The point's time on the trajectory, s, recorded in the result.
    step : float
        The step of the central differences (in rad, rad/s and the internal state's units).
    """
    law, gains, period = setup.law, setup.gains, setup.period_s
    x0, v0 = np.asarray(x, float), np.asarray(xdot, float)
    desired = Desired(x0, v0, np.asarray(xddot_d, float))
    state0, active = _operating_state(setup, model, x0, v0, desired, eta_hat, period)
    tau0 = law(model, gains, x0, v0, desired, state0, period)[0]

    def plant_rhs(state):
        return forward_dynamics(plant, state[:3], state[3:], tau0)

    y0 = np.concatenate([x0, v0])
    a_p = np.block([[np.zeros((3, 3)), np.eye(3)], [_central_jacobian(plant_rhs, y0, step)]])
    b_p = np.vstack([np.zeros((3, 3)), np.linalg.inv(task_space_dynamics(plant, x0, v0)[0])])

    def law_at(y, c):
        full = state0.copy()
        full[active] = c
        tau, new = law(model, gains, y[:3], y[3:], desired, full, period)
        return np.concatenate([tau, np.asarray(new, float)[active]])

    c0 = state0[active]
    n_c = c0.size
    by_y = _central_jacobian(lambda y: law_at(y, c0), y0, step)
    by_c = _central_jacobian(lambda c: law_at(y0, c), c0, step) if n_c else np.zeros((3, 0))
    d_k, b_k = by_y[:3], by_y[3:]
    c_k, a_k = by_c[:3], by_c[3:].reshape(n_c, n_c)
    digital = (a_k, b_k, c_k, d_k)
    sampled_plant = sample_plant(a_p, b_p, period)
    a_cl_sampled = closed_loop_matrix(sampled_plant, digital)
    loop_sampled = actuator_loop(sampled_plant, digital, period)

    controller = a_cl = eigenvalues = loop = None
    if law.delayed_acceleration is None:  # a delay law has no continuous counterpart
        controller = ((a_k - np.eye(n_c)) / period, b_k / period, c_k, d_k)
        a_cl = closed_loop_matrix((a_p, b_p), controller)
        eigenvalues = np.linalg.eigvals(a_cl)
        loop = actuator_loop((a_p, b_p), controller)
    return LinearizedLoop(
        controller_name=setup.name,
        law=setup.kind,
        variant=setup.variant,
        model_name=model_name,
        t=float(t),
        x=x0,
        period_s=period,
        plant=(a_p, b_p),
        sampled_plant=sampled_plant,
        digital=digital,
        controller=controller,
        A_cl=a_cl,
        eigenvalues=eigenvalues,
        loop=loop,
        A_cl_sampled=a_cl_sampled,
        eigenvalues_sampled=np.linalg.eigvals(a_cl_sampled),
        loop_sampled=loop_sampled,
    )


# -- margins --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LoopMargins:
    """Margins of one SISO loop (channel ``channel`` open, the others closed).

    From python-control (``stability_margins``, all crossings): gain_margin (the one
    closest to 1 in log scale, python-control's choice) at phase_crossover (rad/s);
    gain_margin_low (the largest crossing gain below 1: the loop gain may drop by this
    factor; 0 if none, which happens when the open loop is stable) and gain_margin_high
    (the smallest above 1; inf if none); phase_margin (deg, the smallest in magnitude; inf
    if ``|L|`` never crosses 1) at gain_crossover (rad/s); stability_margin = min ``|1 + L|``.
    disk_margin, disk_gain_margin (dB, as python-control returns it), disk_phase_margin
    (deg): the balanced SISO disk margin (python-control ``disk_margins``). check_*: the
    same quantities from this module's own frequency sweep (:func:`frequency_margins`), an
    independent computation. For a sampled loop L is evaluated at z = e^{jωT}, ω <= π/T.
    """

    channel: int
    gain_margin: float
    gain_margin_low: float
    gain_margin_high: float
    phase_margin: float
    stability_margin: float
    phase_crossover: float
    gain_crossover: float
    disk_margin: float
    disk_gain_margin: float
    disk_phase_margin: float
    check_gain_margin_low: float
    check_gain_margin_high: float
    check_phase_margin: float
    check_gain_crossover: float


def _dt(system: control.StateSpace) -> float | None:
    """The sampling period of a discrete-time system, None for continuous time."""
    return None if system.isctime() else float(system.dt)


def _siso_loop(loop: control.StateSpace, channel: int) -> control.StateSpace:
    """Channel ``channel`` of L broken, the others closed (u_o = -y_o; L has D = 0)."""
    a, b, c = np.asarray(loop.A), np.asarray(loop.B), np.asarray(loop.C)
    others = [j for j in range(b.shape[1]) if j != channel]
    a_i = a - b[:, others] @ c[others, :]
    if _dt(loop) is None:
        return control.ss(a_i, b[:, [channel]], c[[channel], :], 0.0)
    return control.ss(a_i, b[:, [channel]], c[[channel], :], 0.0, loop.dt)


def _frequency_response(a, b, c, d, omega: np.ndarray, dt: float | None = None) -> np.ndarray:
    """C (λI - A)⁻¹ B + D at λ = jω (continuous) or λ = e^{jωT} (``dt`` = T) for each ω:
    (N, p, m), one batched solve."""
    omega = np.atleast_1d(omega)
    n = a.shape[0]
    point = 1j * omega if dt is None else np.exp(1j * omega * dt)
    pencil = point[:, None, None] * np.eye(n)[None] - a[None]
    rhs = np.broadcast_to(b.astype(complex), (omega.size, *b.shape))
    return c[None] @ np.linalg.solve(pencil, rhs) + d[None]


def default_frequencies(loop: control.StateSpace, n: int = 800) -> np.ndarray:
    """A log grid two decades either side of the open- and closed-loop pole magnitudes (for a
    sampled loop: of their continuous equivalents log(z)/T, capped below the Nyquist
    frequency π/T)."""
    a, b, c = np.asarray(loop.A), np.asarray(loop.B), np.asarray(loop.C)
    poles = np.concatenate([np.linalg.eigvals(a), np.linalg.eigvals(a - b @ c)])
    dt = _dt(loop)
    if dt is not None:
        poles = np.log(poles[np.abs(poles) > 1e-12].astype(complex)) / dt
    poles = np.abs(poles)
    poles = poles[poles > 1e-9]
    low = 1e-2 * (poles.min() if poles.size else 1.0)
    high = 1e2 * (poles.max() if poles.size else 1.0)
    if dt is not None:
        high = np.pi / dt * (1.0 - 1e-9)
        low = min(low, 1e-3 * high)
    return np.geomspace(low, high, n)


@dataclass(frozen=True)
class SweepMargins:
    """Margins of a SISO loop from a frequency sweep: every crossing found."""

    gain_margins: np.ndarray  # 1/|L| at each phase crossover (Im L = 0, Re L < 0), incl. ω = 0
    phase_crossovers: np.ndarray
    phase_margins: np.ndarray  # deg, at each gain crossover |L| = 1
    gain_crossovers: np.ndarray

    @property
    def gain_margin_low(self) -> float:
        below = self.gain_margins[self.gain_margins < 1.0]
        return float(below.max()) if below.size else 0.0

    @property
    def gain_margin_high(self) -> float:
        above = self.gain_margins[self.gain_margins > 1.0]
        return float(above.min()) if above.size else np.inf

    @property
    def phase_margin(self) -> float:
        if not self.phase_margins.size:
            return np.inf
        return float(self.phase_margins[np.argmin(np.abs(self.phase_margins))])

    @property
    def gain_crossover(self) -> float:
        """The gain crossover of :attr:`phase_margin` (nan if none)."""
        if not self.phase_margins.size:
            return np.nan
        return float(self.gain_crossovers[np.argmin(np.abs(self.phase_margins))])


def frequency_margins(siso: control.StateSpace, omega=None) -> SweepMargins:
    """Every gain and phase margin of a SISO loop from its frequency response: crossings on a
    log grid refined by Brent's method, plus the DC value when L(0) (L(z = 1)) is real and
    negative and, for a sampled loop, the Nyquist value L(z = -1) (always real). Independent
    of python-control's polynomial method."""
    a, b, c = (np.asarray(m) for m in (siso.A, siso.B, siso.C))
    d = np.asarray(siso.D)
    dt = _dt(siso)
    omega = default_frequencies(siso) if omega is None else np.asarray(omega)

    def response(w):
        return _frequency_response(a, b, c, d, np.atleast_1d(w), dt)[:, 0, 0]

    values = response(omega)
    log_mag = np.log(np.abs(values))
    imag = values.imag
    gms, wpcs, pms, wgcs = [], [], [], []
    ends = [(0.0, np.zeros_like(a) if dt is None else np.eye(a.shape[0]))]
    if dt is not None:
        ends.append((np.pi / dt, -np.eye(a.shape[0])))
    for w_end, point in ends:  # L at s = 0 (z = 1) and z = -1, where it is real
        shifted = point - a
        if np.linalg.matrix_rank(shifted) == a.shape[0]:
            value = complex((c @ np.linalg.solve(shifted, b) + d)[0, 0])
            if value.real < 0.0:
                gms.append(1.0 / abs(value))
                wpcs.append(w_end)
    for k in np.flatnonzero(np.sign(imag[:-1]) * np.sign(imag[1:]) < 0):
        w = brentq(lambda w: response(w)[0].imag, omega[k], omega[k + 1], xtol=1e-14)
        value = response(w)[0]
        if value.real < 0:
            gms.append(1.0 / abs(value))
            wpcs.append(w)
    for k in np.flatnonzero(np.sign(log_mag[:-1]) * np.sign(log_mag[1:]) < 0):
        w = brentq(lambda w: np.log(abs(response(w)[0])), omega[k], omega[k + 1], xtol=1e-14)
        pms.append(float(np.remainder(np.degrees(np.angle(response(w)[0])), 360.0) - 180.0))
        wgcs.append(w)
    return SweepMargins(np.array(gms), np.array(wpcs), np.array(pms), np.array(wgcs))


def _unit_circle_value(siso: control.StateSpace, z: float) -> complex | None:
    """L(z) of a sampled SISO loop at z = 1 (DC) or z = -1 (Nyquist), where it is real; None
    if z is a pole."""
    a, b, c, d = (np.asarray(m) for m in (siso.A, siso.B, siso.C, siso.D))
    shifted = z * np.eye(a.shape[0]) - a
    if np.linalg.matrix_rank(shifted) < a.shape[0]:
        return None
    return complex((c @ np.linalg.solve(shifted, b) + d)[0, 0])


def _python_control_margins(siso: control.StateSpace, omega: np.ndarray):
    """((gm, pm, sm, wpc, wgc), every crossing gain) from ``control.stability_margins``.

    Continuous loops: its default (polynomial) method. Sampled loops: its frequency-response
    method on an FRD of ``omega`` (the polynomial method in z is numerically unreliable here:
    the closed-loop poles cluster near z = 1, and for CTC it returned a 29° phase margin
    where the frequency response has 83°), with the points z = 1 and z = -1, where L is
    real and the FRD has no crossing to detect, added to the gains; sm = min ``|1 + L|`` on the
    grid (python-control's FRD value is not a distance to -1 here)."""
    dt = _dt(siso)
    with warnings.catch_warnings():  # python-control's NaN comparisons at ω = 0
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", UserWarning)
        system = siso if dt is None else control.frd(siso, omega)
        gm, pm, sm, wpc, wgc, _ = control.stability_margins(system)
        every = control.stability_margins(system, returnall=True)
    gains = np.asarray(every[0], dtype=float)
    if dt is None:
        return (gm, pm, sm, wpc, wgc), gains
    gains, crossings = list(gains), list(np.asarray(every[3], dtype=float))
    for z, w in ((1.0, 0.0), (-1.0, np.pi / dt)):
        value = _unit_circle_value(siso, z)
        if value is not None and value.real < 0.0:
            gains.append(1.0 / abs(value))
            crossings.append(w)
    if gains:
        k = int(np.argmin(np.abs(np.log(gains))))
        gm, wpc = gains[k], crossings[k]
    a, b, c, d = (np.asarray(m) for m in (siso.A, siso.B, siso.C, siso.D))
    grid = np.append(omega, np.pi / dt)
    sm = float(np.abs(1.0 + _frequency_response(a, b, c, d, grid, dt)[:, 0, 0]).min())
    return (gm, pm, sm, wpc, wgc), np.asarray(gains, dtype=float)


def loop_at_a_time(loop: control.StateSpace, omega=None) -> list[LoopMargins]:
    """Gain, phase, stability and disk margins of each actuator channel, the others closed
    (continuous or sampled loops alike)."""
    omega = default_frequencies(loop) if omega is None else omega
    out = []
    for channel in range(loop.ninputs):
        siso = _siso_loop(loop, channel)
        (gm, pm, sm, wpc, wgc), gains = _python_control_margins(siso, omega)
        below, above = gains[gains < 1.0], gains[gains > 1.0]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            dm, dgm, dpm = control.disk_margins(siso, omega)
        sweep = frequency_margins(siso, omega)
        out.append(
            LoopMargins(
                channel=channel,
                gain_margin=float(gm),
                gain_margin_low=float(below.max()) if below.size else 0.0,
                gain_margin_high=float(above.min()) if above.size else np.inf,
                phase_margin=float(pm),
                stability_margin=float(sm),
                phase_crossover=float(wpc),
                gain_crossover=float(wgc),
                disk_margin=float(dm),
                disk_gain_margin=float(dgm),
                disk_phase_margin=float(dpm),
                check_gain_margin_low=sweep.gain_margin_low,
                check_gain_margin_high=sweep.gain_margin_high,
                check_phase_margin=sweep.phase_margin,
                check_gain_crossover=sweep.gain_crossover,
            )
        )
    return out


def sensitivity_peak(loop: control.StateSpace, omega=None) -> tuple[float, float]:
    """(max_ω σ_max(S), the frequency), S = (I + L)⁻¹ at the actuator inputs (at jω or
    e^{jωT}): a grid search refined by a bounded scalar search around the best grid point."""
    omega = default_frequencies(loop) if omega is None else np.asarray(omega)
    a, b, c, d = (np.asarray(m) for m in (loop.A, loop.B, loop.C, loop.D))
    dt = _dt(loop)
    eye = np.eye(loop.noutputs)

    def peak(w):
        values = _frequency_response(a, b, c, d, np.atleast_1d(w), dt)
        return np.array(
            [np.linalg.svd(np.linalg.inv(eye + v), compute_uv=False)[0] for v in values]
        )

    values = peak(omega)
    k = int(np.argmax(values))
    lo, hi = np.log(omega[max(k - 1, 0)]), np.log(omega[min(k + 1, omega.size - 1)])
    best = minimize_scalar(lambda lw: -peak(np.exp(lw))[0], bounds=(lo, hi), method="bounded")
    if -best.fun > values[k]:
        return float(-best.fun), float(np.exp(best.x))
    return float(values[k]), float(omega[k])


# The note of a loop whose multiloop disk margin could not be computed for want of slycot.
SLYCOT_MISSING = (
    "multiloop disk margins not computed: slycot is not importable (pip install 'slycot>=0.7')"
)
MULTILOOP_METHOD = "python-control disk_margins (balanced, skew 0; slycot AB13MD μ upper bound)"
NOT_STABLE = "closed loop not asymptotically stable: no disk margin"


@dataclass(frozen=True)
class DiskMargin:
    """A balanced (skew 0) disk margin and the gain and phase margins it implies.

    disk_margin : α, the smallest over the frequency grid; every channel's gain may take any
        f = (1 + δ/2)/(1 - δ/2), ``|δ|`` < α, at once (multiloop) or alone (loop at a time).

    gain_margin_db : 20 log10((1 + α/2)/(1 - α/2)), the gain may grow or shrink by this
        factor (inf for α >= 2), as python-control returns it.

    phase_margin_deg : 2 atan(α/2), in degrees: the phase each channel may take.

    frequency : rad/s, the grid point where α is smallest.
    """

    disk_margin: float
    gain_margin_db: float
    phase_margin_deg: float
    frequency: float


def disk_implied_margins(alpha: float) -> tuple[float, float]:
    """(gain margin (dB), phase margin (deg)) of the balanced disk of size ``alpha``.

    Parameters
    ----------
    alpha : float
        The balanced (skew 0) disk margin α >= 0.

    Returns
    -------
    tuple of float
        20 log10((1 + α/2)/(1 - α/2)) (inf for α >= 2) and 2 atan(α/2) in degrees: where
        the disk of gains f crosses the real axis and the unit circle.
    """
    gain_db = np.inf if alpha >= 2.0 else 20.0 * np.log10((1 + alpha / 2) / (1 - alpha / 2))
    return float(gain_db), float(np.degrees(2.0 * np.arctan(alpha / 2.0)))


def slycot_importable() -> bool:
    """Whether slycot imports (python-control needs it for MIMO disk margins)."""
    try:
        import slycot  # noqa: F401
    except ImportError:
        return False
    return True


def closed_loop_stability(loop: control.StateSpace) -> float:
    """max Re λ (1/s) of the loop closed with u = -y, or for a sampled loop the continuous
    equivalent max log ``|z|`` / T (< 0: asymptotically stable)."""
    a, b, c, d = (np.asarray(m) for m in (loop.A, loop.B, loop.C, loop.D))
    closed = a - b @ np.linalg.solve(np.eye(d.shape[0]) + d, c)
    eigenvalues = np.linalg.eigvals(closed)
    dt = _dt(loop)
    if dt is None:
        return float(eigenvalues.real.max())
    radius = float(np.abs(eigenvalues).max())
    return float(np.log(radius) / dt) if radius > 0.0 else -np.inf


def multiloop_disk_margin(loop: control.StateSpace, omega=None) -> tuple[DiskMargin | None, str]:
    """The balanced multiloop (MIMO) disk margin of ``loop`` over the grid ``omega``.

    Parameters
    ----------
    loop : control.StateSpace
        A square loop L (negative feedback), continuous or sampled (then evaluated at
        z = e^{jωT}, ω <= π/T).
    omega : array_like, optional
        Frequencies, rad/s (default :func:`default_frequencies`).

    Returns
    -------
    tuple
        (:class:`DiskMargin`, the method) or (None, why not: ``SLYCOT_MISSING`` without
        slycot, ``NOT_STABLE`` when the closed loop is not asymptotically stable).
    """
    if not slycot_importable():
        return None, SLYCOT_MISSING
    if closed_loop_stability(loop) >= -1e-9:
        return None, NOT_STABLE
    omega = default_frequencies(loop) if omega is None else np.asarray(omega, dtype=float)
    with warnings.catch_warnings():  # python-control divides by zero at α = 2 (DGM = inf)
        warnings.simplefilter("ignore", RuntimeWarning)
        alpha, gain_db, phase_deg = control.disk_margins(loop, omega, skew=0.0, returnall=True)
    k = int(np.argmin(alpha))
    return (
        DiskMargin(float(alpha[k]), float(gain_db[k]), float(phase_deg[k]), float(omega[k])),
        MULTILOOP_METHOD,
    )


# -- a study over trajectory points and models ---------------------------------------------------
@dataclass(frozen=True)
class LoopSummary:
    """Margins of one loop (continuous or sampled) of a :class:`MarginRow`.

    stability : max Re λ (1/s) of the continuous loop, or the continuous equivalent
    max log ``|z|`` / T of the sampled loop (< 0: asymptotically stable); spectral_radius:
    max ``|z|`` (sampled only, nan otherwise).
    """

    kind: str  # "continuous" or "sampled"
    eigenvalues: np.ndarray
    stability: float
    spectral_radius: float
    loops: list
    sensitivity_peak: float
    sensitivity_frequency: float
    multiloop: DiskMargin | None  # None: not computed, for the reason in multiloop_note
    multiloop_note: str

    @property
    def stable(self) -> bool:
        return self.stability < -1e-9

    def min_disk_margin(self) -> float:
        """The smallest loop-at-a-time (SISO) balanced disk margin over the channels."""
        return min(x.disk_margin for x in self.loops)

    def min_phase_margin(self) -> float:
        return min(x.phase_margin for x in self.loops)

    def crossover_of_min_phase_margin(self) -> float:
        return min(self.loops, key=lambda x: x.phase_margin).gain_crossover


def summarize_loop(kind: str, loop: control.StateSpace, eigenvalues: np.ndarray) -> LoopSummary:
    """Eigenvalues, loop-at-a-time margins, sensitivity peak and multiloop disk margin of a
    loop (``kind`` "continuous" or "sampled"; the multiloop one on the same grid as the
    loop-at-a-time ones, and only for an asymptotically stable loop).

    Parameters
    ----------
    kind : str
        "sampled" (eigenvalues in z) or "continuous" (in s).
    loop : control.StateSpace
        L at the actuator inputs (``LinearizedLoop.loop`` or ``loop_sampled``).
    eigenvalues : array
        The closed loop's eigenvalues (``LinearizedLoop.eigenvalues`` or
        ``eigenvalues_sampled``).
    """
    if kind == "sampled":
        radius = float(np.abs(eigenvalues).max())
        stability = float(np.log(radius) / loop.dt)
    else:
        radius, stability = np.nan, float(eigenvalues.real.max())
    omega = default_frequencies(loop)
    peak, peak_w = sensitivity_peak(loop, omega)
    multiloop, note = multiloop_disk_margin(loop, omega)
    return LoopSummary(
        kind=kind,
        eigenvalues=eigenvalues,
        stability=stability,
        spectral_radius=radius,
        loops=loop_at_a_time(loop, omega),
        sensitivity_peak=peak,
        sensitivity_frequency=peak_w,
        multiloop=multiloop,
        multiloop_note=note,
    )


def box_corners(half_widths: tuple[float, float]) -> list[tuple[float, float]]:
    """(inertia_scale, kinematic_scale) = (1 ± a, 1 ± b) of the four corners of the box of
    half-widths ``half_widths`` = (a, b) about the nominal model (upper, mixed, mixed, lower).

    Parameters
    ----------
    half_widths : tuple of float
        (a, b), e.g. ``setups.paper_box()`` (0.3, 0.15).
    """
    a, b = half_widths
    return [(1.0 + a, 1.0 + b), (1.0 + a, 1.0 - b), (1.0 - a, 1.0 + b), (1.0 - a, 1.0 - b)]


@dataclass(frozen=True)
class MarginRow:
    """Margins of one linearized closed loop (one controller, model and trajectory point):
    ``continuous`` (None for SMC + TDE) and ``sampled``."""

    controller: str
    law: str
    variant: str
    model_name: str
    t: float
    x_deg: tuple
    continuous: LoopSummary | None
    sampled: LoopSummary


def margin_study(
    plant: RobotParams,
    models: dict,
    trajectory,
    times=(3.0, 4.0, 5.0),
    controllers=MARGIN_CONTROLLERS,
) -> list[MarginRow]:
    """Margins of every controller (ControllerSetups, or names in the shipped scenario files,
    :func:`paper_controller`) for every model in ``models`` (name -> RobotParams) at the
    points ``times`` (s) of the desired ``trajectory``. An adapted law's state is frozen at
    the value that cancels the model error there (``ControlLaw.equilibrium_state``; the PC:
    etâ = -ν, the equilibrium of the proof variant).

    Parameters
    ----------
    plant : RobotParams
        The plant's robot.
    models : dict
        Model name -> the controller's model (RobotParams).
    trajectory : SmoothSinusoid or another desired trajectory
        Read by its ``evaluate(t)``, e.g. ``error_model.scenario_trajectories()[0]``.
    times : tuple of float
        The points' times on it, s.
    controllers : tuple of ControllerSetup or str
        The controllers (default ``MARGIN_CONTROLLERS``).

    Returns
    -------
    list of MarginRow
        Per model, time and controller, in that nesting.
    """
    rows = []
    t = np.asarray(times, dtype=float)
    x_d, xdot_d, xddot_d = trajectory.evaluate(t)
    setups = [c if isinstance(c, ControllerSetup) else paper_controller(c) for c in controllers]
    h_plant_all = [task_space_dynamics(plant, x, v) for x, v in zip(x_d, xdot_d, strict=True)]
    for model_name, model in models.items():
        for k, time_s in enumerate(t):
            h, c, g = h_plant_all[k]
            h_hat, c_hat, g_hat = task_space_dynamics(model, x_d[k], xdot_d[k])
            torque = (h - h_hat) @ xddot_d[k] + (c - c_hat) @ xdot_d[k] + g - g_hat
            nu = np.linalg.solve(h_hat, torque)
            for setup in setups:
                lin = linearize_loop(
                    setup,
                    plant,
                    model,
                    x_d[k],
                    xdot_d[k],
                    xddot_d[k],
                    eta_hat=setup.law.equilibrium_state(setup.gains, nu),
                    model_name=model_name,
                    t=time_s,
                )
                continuous = None
                if lin.loop is not None:
                    continuous = summarize_loop("continuous", lin.loop, lin.eigenvalues)
                rows.append(
                    MarginRow(
                        controller=setup.name,
                        law=setup.kind,
                        variant=setup.variant,
                        model_name=model_name,
                        t=float(time_s),
                        x_deg=tuple(np.degrees(x_d[k]).round(3)),
                        continuous=continuous,
                        sampled=summarize_loop(
                            "sampled", lin.loop_sampled, lin.eigenvalues_sampled
                        ),
                    )
                )
    return rows
