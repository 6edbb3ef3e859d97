"""Classical margins of the linearized closed loops (python-control).

Each loop (controller + plant) is linearized around a point of the desired trajectory,
x = x_d(t), xdot = xdot_d(t), with the desired acceleration and (for the PC) the estimate
etâ frozen there (a frozen-time linearization of a time-varying loop: valid when the
trajectory varies slowly against the loop's dynamics, which the report discusses):

- plant: xddot = f(x, xdot, tau) = H⁻¹(tau - C xdot - G) of the explicit model (nominal
  parameters), Jacobians by central differences, ∂f/∂tau = H⁻¹ exactly;
- controller: tau = k(x, xdot, etâ) of the law's equations (scenarios.md) with the
  controller's (nominal or perturbed) model, Jacobians by central differences; the PC adds
  etâdot = 2 Ga P (z2 + B z1).

Margins are taken at the actuator inputs (the loop broken at tau): L(s) = -K(s) P(s),
negative-feedback convention. Loop at a time: channel i open, the other two closed.
Multiloop (MIMO) disk margins need slycot; without it they are reported as unavailable and
only the loop-at-a-time (SISO) disk margins are given.
"""

from __future__ import annotations

import importlib.util
import warnings
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq, minimize_scalar

from analysis.lyapunov import delta_a
from analysis.robustness import ControllerSpec, paper_controller
from rspm_drake.dynamics import forward_dynamics, task_space_dynamics
from rspm_drake.errors import ParameterError
from rspm_drake.params import RobotParams

LAWS = ("ctc", "smc", "smc_tde", "pc")


# -- the laws' equations -------------------------------------------------------------------------
def reference_acceleration(
    spec: ControllerSpec, x, xdot, x_d, xdot_d, xddot_d, eta_hat=None, variant: str = "proof"
) -> np.ndarray:
    """The commanded task-space acceleration a of each law of Table III (scenarios.md).

    CTC: xddot_d + Kd edot + Kp e; SMC (and the u of SMC + TDE): + gamma sat((A e + edot) /
    phi_b); PC: + delta_a with h = P z̄, z̄ = z2 + B z1, z1 = -e, z2 = -edot (Eqs. (37),
    (53)).
    """
    e, edot = np.asarray(x_d) - x, np.asarray(xdot_d) - xdot
    a = np.asarray(xddot_d) + spec.kd @ edot + spec.kp @ e
    if spec.kind in ("smc", "smc_tde"):
        sigma = spec.surface @ e + edot
        a = a + spec.switching @ np.clip(sigma / spec.boundary_layer, -1.0, 1.0)
    if spec.kind == "pc":
        g = spec.pc
        h = g.P @ (-edot - g.backstepping @ e)
        a = a + delta_a(g, h, np.zeros(3) if eta_hat is None else eta_hat, variant)
    return a


def reference_torque(
    spec: ControllerSpec,
    model: RobotParams,
    x,
    xdot,
    x_d,
    xdot_d,
    xddot_d,
    eta_hat=None,
    variant: str = "proof",
) -> np.ndarray:
    """tau = Ĥ a + Ĉ xdot + Ĝ (Eq. (36)) with the controller's model ``model`` (N·m).

    For SMC + TDE this is the torque without the delayed estimate (its first tick)."""
    x, xdot = np.asarray(x, float), np.asarray(xdot, float)
    h, c, g = task_space_dynamics(model, x, xdot)
    a = reference_acceleration(spec, x, xdot, x_d, xdot_d, xddot_d, eta_hat, variant)
    return h @ a + c @ xdot + g


# -- linearization --------------------------------------------------------------------------------
@dataclass(frozen=True)
class LinearizedLoop:
    """A closed loop linearized at one operating point.

    plant : (A_p, B_p) of (δx, δxdot) with input δtau (output: the full state).
    controller : (A_c, B_c, C_c, D_c): δetâdot = A_c δetâ + B_c y, δtau = C_c δetâ + D_c y.
    A_cl : the closed-loop matrix; eigenvalues : its eigenvalues.
    loop : L(s) = -K(s) P(s) at the actuator inputs (control.StateSpace, 3 x 3).
    """

    law: str
    variant: str
    model_name: str
    t: float
    x: np.ndarray
    plant: tuple
    controller: tuple
    A_cl: np.ndarray
    eigenvalues: np.ndarray
    loop: control.StateSpace


def _central_jacobian(function, point: np.ndarray, step: float) -> np.ndarray:
    columns = []
    for i in range(point.size):
        dp = np.zeros_like(point)
        dp[i] = step
        columns.append((function(point + dp) - function(point - dp)) / (2.0 * step))
    return np.column_stack(columns)


def linearize_loop(
    law: str,
    plant: RobotParams,
    model: RobotParams,
    x,
    xdot,
    xddot_d,
    eta_hat=None,
    variant: str = "proof",
    spec: ControllerSpec | None = None,
    model_name: str = "",
    t: float = np.nan,
    step: float = 1e-6,
) -> LinearizedLoop:
    """Linearize controller + plant at x = x_d, xdot = xdot_d (with xddot_d, etâ frozen).

    Raises
    ------
    ParameterError
        Unknown law (SMC + TDE is a discrete-time delay law: analysed by its contraction in
        :mod:`analysis.robustness`, not here).
    """
    if law not in ("ctc", "smc", "pc"):
        raise ParameterError(f"law = {law!r} is not valid here; expected ctc, smc or pc")
    spec = spec or paper_controller(law)
    x0, v0 = np.asarray(x, float), np.asarray(xdot, float)
    eta0 = np.zeros(3) if eta_hat is None else np.asarray(eta_hat, float)
    tau0 = reference_torque(spec, model, x0, v0, x0, v0, xddot_d, eta0, variant)

    def plant_rhs(state):
        return forward_dynamics(plant, state[:3], state[3:], tau0)

    state0 = np.concatenate([x0, v0])
    a21_a22 = _central_jacobian(plant_rhs, state0, step)
    h_plant = task_space_dynamics(plant, x0, v0)[0]
    a_p = np.block([[np.zeros((3, 3)), np.eye(3)], [a21_a22]])
    b_p = np.vstack([np.zeros((3, 3)), np.linalg.inv(h_plant)])

    def torque_of_state(state):
        return reference_torque(spec, model, state[:3], state[3:], x0, v0, xddot_d, eta0, variant)

    d_c = _central_jacobian(torque_of_state, state0, step)
    if law == "pc":
        g = spec.pc

        def torque_of_eta(eta):
            return reference_torque(spec, model, x0, v0, x0, v0, xddot_d, eta, variant)

        c_c = _central_jacobian(torque_of_eta, eta0, step)
        a_c = np.zeros((3, 3))
        # etâdot = 2 Ga h, h = P (z2 + B z1) = P (δxdot + B δx) at x = x_d
        b_c = 2.0 * g.adaptation @ g.P @ np.hstack([g.backstepping, np.eye(3)])
    else:
        a_c, b_c, c_c = np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((3, 0))
    n_c = a_c.shape[0]
    a_cl = np.block([[a_p + b_p @ d_c, b_p @ c_c], [b_c, a_c]])
    a_loop = np.block([[a_p, np.zeros((6, n_c))], [b_c, a_c]])
    b_loop = np.vstack([b_p, np.zeros((n_c, 3))])
    c_loop = -np.hstack([d_c, c_c])
    loop = control.ss(a_loop, b_loop, c_loop, np.zeros((3, 3)))
    return LinearizedLoop(
        law=law,
        variant=variant if law == "pc" else "",
        model_name=model_name,
        t=float(t),
        x=x0,
        plant=(a_p, b_p),
        controller=(a_c, b_c, c_c, d_c),
        A_cl=a_cl,
        eigenvalues=np.linalg.eigvals(a_cl),
        loop=loop,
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
    if |L| never crosses 1) at gain_crossover (rad/s); stability_margin = min |1 + L(jω)|.
    disk_margin, disk_gain_margin (ratio), disk_phase_margin (deg): the balanced SISO
    disk margin (python-control ``disk_margins``). check_*: the same quantities from this
    module's own frequency sweep (:func:`frequency_margins`), an independent computation.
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


def _siso_loop(loop: control.StateSpace, channel: int) -> control.StateSpace:
    """Channel ``channel`` of L broken, the others closed (u_o = -y_o; L has D = 0)."""
    a, b, c = np.asarray(loop.A), np.asarray(loop.B), np.asarray(loop.C)
    others = [j for j in range(b.shape[1]) if j != channel]
    a_i = a - b[:, others] @ c[others, :]
    return control.ss(a_i, b[:, [channel]], c[[channel], :], 0.0)


def _frequency_response(a, b, c, d, omega: np.ndarray) -> np.ndarray:
    """C (jωI - A)⁻¹ B + D for each ω: (N, p, m), one batched solve."""
    omega = np.atleast_1d(omega)
    n = a.shape[0]
    pencil = 1j * omega[:, None, None] * np.eye(n)[None] - a[None]
    rhs = np.broadcast_to(b.astype(complex), (omega.size, *b.shape))
    return c[None] @ np.linalg.solve(pencil, rhs) + d[None]


def default_frequencies(loop: control.StateSpace, n: int = 800) -> np.ndarray:
    """A log grid two decades either side of the open- and closed-loop pole magnitudes."""
    a, b, c = np.asarray(loop.A), np.asarray(loop.B), np.asarray(loop.C)
    poles = np.abs(np.concatenate([np.linalg.eigvals(a), np.linalg.eigvals(a - b @ c)]))
    poles = poles[poles > 1e-9]
    low = 1e-2 * (poles.min() if poles.size else 1.0)
    high = 1e2 * (poles.max() if poles.size else 1.0)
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


def frequency_margins(siso: control.StateSpace, omega=None) -> SweepMargins:
    """Every gain and phase margin of a SISO loop from its frequency response: crossings on a
    log grid refined by Brent's method, plus the DC value when L(0) is real and negative.
    Independent of python-control's polynomial method."""
    a, b, c = (np.asarray(m) for m in (siso.A, siso.B, siso.C))
    d = np.asarray(siso.D)
    omega = default_frequencies(siso) if omega is None else np.asarray(omega)

    def response(w):
        return _frequency_response(a, b, c, d, np.atleast_1d(w))[:, 0, 0]

    values = response(omega)
    log_mag = np.log(np.abs(values))
    imag = values.imag
    gms, wpcs, pms, wgcs = [], [], [], []
    if np.linalg.matrix_rank(a) == a.shape[0]:
        dc = complex((-c @ np.linalg.solve(a, b) + d)[0, 0])
        if dc.real < 0.0:
            gms.append(1.0 / abs(dc))
            wpcs.append(0.0)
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


def _python_control_margins(siso: control.StateSpace):
    with warnings.catch_warnings():  # python-control's NaN comparisons at ω = 0
        warnings.simplefilter("ignore", RuntimeWarning)
        best = control.stability_margins(siso)
        every = control.stability_margins(siso, returnall=True)
    return best, every


def loop_at_a_time(loop: control.StateSpace, omega=None) -> list[LoopMargins]:
    """Gain, phase, stability and disk margins of each actuator channel, the others closed."""
    omega = default_frequencies(loop) if omega is None else omega
    out = []
    for channel in range(loop.ninputs):
        siso = _siso_loop(loop, channel)
        (gm, pm, sm, wpc, wgc, _), every = _python_control_margins(siso)
        gains = np.asarray(every[0], dtype=float)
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
            )
        )
    return out


def sensitivity_peak(loop: control.StateSpace, omega=None) -> tuple[float, float]:
    """(max_ω σ_max(S(jω)), the frequency), S = (I + L)⁻¹ at the actuator inputs: a grid
    search refined by a bounded scalar search around the best grid point."""
    omega = default_frequencies(loop) if omega is None else np.asarray(omega)
    a, b, c, d = (np.asarray(m) for m in (loop.A, loop.B, loop.C, loop.D))
    eye = np.eye(loop.noutputs)

    def peak(w):
        values = _frequency_response(a, b, c, d, np.atleast_1d(w))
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


def multiloop_disk_margin(loop: control.StateSpace, omega=None) -> tuple[float | None, str]:
    """Balanced MIMO disk margin (python-control, needs slycot) or (None, the reason)."""
    if importlib.util.find_spec("slycot") is None:
        return None, "slycot is not importable: multiloop disk margins not computed"
    omega = default_frequencies(loop) if omega is None else omega
    dm, _, _ = control.disk_margins(loop, omega)
    return float(dm), "python-control disk_margins (mu upper bound, slycot)"


# -- a study over trajectory points and models ---------------------------------------------------
@dataclass(frozen=True)
class MarginRow:
    """Margins of one linearized loop (one law, model and trajectory point)."""

    law: str
    variant: str
    model_name: str
    t: float
    x_deg: tuple
    spectral_abscissa: float
    slowest_decay: float
    eigenvalues: np.ndarray
    loops: list
    sensitivity_peak: float
    sensitivity_frequency: float
    multiloop_disk_margin: float | None
    multiloop_note: str


def margin_study(
    plant: RobotParams,
    models: dict,
    times=(3.0, 4.0, 5.0),
    laws=(("ctc", "proof"), ("smc", "proof"), ("pc", "proof"), ("pc", "literal")),
    trajectory: int = 0,
) -> list[MarginRow]:
    """Margins of every law in ``laws`` for every model in ``models`` (name -> RobotParams)
    at the desired trajectory's points ``times`` (s). For the PC, etâ is frozen at -ν, the
    estimate that cancels the model error there (the equilibrium of the proof variant)."""
    from analysis.robustness import paper_trajectories

    rows = []
    t = np.asarray(times, dtype=float)
    _, x_d, xdot_d, xddot_d = paper_trajectories(t)[trajectory]
    h_plant_all = [task_space_dynamics(plant, x, v) for x, v in zip(x_d, xdot_d, strict=True)]
    for model_name, model in models.items():
        for k, time_s in enumerate(t):
            h, c, g = h_plant_all[k]
            h_hat, c_hat, g_hat = task_space_dynamics(model, x_d[k], xdot_d[k])
            torque = (h - h_hat) @ xddot_d[k] + (c - c_hat) @ xdot_d[k] + g - g_hat
            nu = np.linalg.solve(h_hat, torque)
            for law, variant in laws:
                lin = linearize_loop(
                    law,
                    plant,
                    model,
                    x_d[k],
                    xdot_d[k],
                    xddot_d[k],
                    eta_hat=-nu,
                    variant=variant,
                    model_name=model_name,
                    t=time_s,
                )
                omega = default_frequencies(lin.loop)
                peak, peak_w = sensitivity_peak(lin.loop, omega)
                dm, note = multiloop_disk_margin(lin.loop, omega)
                real = lin.eigenvalues.real
                rows.append(
                    MarginRow(
                        law=law,
                        variant=lin.variant,
                        model_name=model_name,
                        t=float(time_s),
                        x_deg=tuple(np.degrees(x_d[k]).round(3)),
                        spectral_abscissa=float(real.max()),
                        slowest_decay=float(-real.max()),
                        eigenvalues=lin.eigenvalues,
                        loops=loop_at_a_time(lin.loop, omega),
                        sensitivity_peak=peak,
                        sensitivity_frequency=peak_w,
                        multiloop_disk_margin=dm,
                        multiloop_note=note,
                    )
                )
    return rows
