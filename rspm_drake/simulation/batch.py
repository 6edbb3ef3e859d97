"""The batch engine: a scenario's closed loop compiled (numba), many samples in one process.

The explicit plant H xddot + C xdot + G = tau + d (Eq. (35), rspm-model.md §5) integrated by
an explicit Runge-Kutta scheme (:data:`INTEGRATORS`; classical RK4 unless told) with
``substeps`` fixed steps per control period, the digital
controller ticking every period with a zero-order hold (the law's compiled tick,
``ControlLaw.kernel``, the same kernel the Drake LeafSystem runs, handed to the one compiled
loop as a first-class function), the
measured state with the scenario's seeded noise (``UniformNoiseSequence``, sample k at tick
k, as ``MeasurementNoise``), the joint-space disturbance (``DisturbanceProfile.evaluate`` at
the Runge-Kutta stage times) and the motors' torque limit. Nothing is re-implemented: the
signals are evaluated by their own numpy code into arrays before the compiled loop runs. With
an ankle section: the foot on the MP, the ankle's resistance with its Bouc-Wen state
integrated with the plant (``ankle_kernels``), and the LPM / RLPM compensator ticking with
the law on the controller's torque of the last period (``ankle_kernels.compensator_tick``,
the ResistanceCompensator's kernel).

The run stops like a diagram run (``simulation.run``): at the first sample outside the
operating box, past the error limit, non-finite, unreachable for the plant or the
controller's model, or with cond(J_sigma) above the limit; the stopping sample is kept and the
verdict says why, in the same words.

Differences from the diagram engine, by design: the ticks are at t_k = k T (the diagram's
run 1 us before, ``controllers.SAMPLE_LEAD_S``), and the integrator is fixed-step (the
diagram's is error-controlled); ``benchmarks/bench_batch.py`` measures both differences, for
each scheme. RK4 stays the default: the third-order scheme (a stage fewer) meets 1e-4 deg of
the diagram on every law but SMC + TDE, whose acceleration estimate amplifies any difference
above it.
Not supported yet: the supervisor and faults (and the prototype plant, which is the diagram
engine's), and laws without a compiled tick (a law written in plain numpy runs on the diagram
engines): :func:`check_batchable` names what a scenario needs.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit, types

from rspm_drake.control.kernels import TickFunction
from rspm_drake.control.laws import get_law
from rspm_drake.errors import ScenarioError
from rspm_drake.model import ankle_kernels
from rspm_drake.model import kernels as model_kernels
from rspm_drake.model.params import with_payload
from rspm_drake.model.signals import UniformNoiseSequence, noise_amplitudes
from rspm_drake.simulation.closed_loop import foot_payload
from rspm_drake.simulation.metrics import StabilityVerdict, first_violation, tracking_metrics
from rspm_drake.simulation.result import RunResult
from rspm_drake.simulation.scenario import Scenario

__all__ = [
    "DEFAULT_INTEGRATOR",
    "DEFAULT_SUBSTEPS",
    "INTEGRATORS",
    "RungeKutta",
    "check_batchable",
    "simulate_batch",
]

DEFAULT_SUBSTEPS = 1  # integration steps per control period


@dataclass(frozen=True)
class RungeKutta:
    """An explicit Runge-Kutta scheme by its Butcher tableau: stage i evaluates the plant at
    t + c_i h and (x, xdot) + h Σ_j a_ij k_j (j < i, c_i = Σ_j a_ij); the step adds
    h Σ_i b_i k_i. ``order``: its order of accuracy on smooth right-hand sides (the
    control torque is held within a period, so each step's right-hand side is smooth)."""

    order: int
    a: tuple[tuple[float, ...], ...]  # (stages, stages), zero on and above the diagonal
    b: tuple[float, ...]  # (stages,) weights

    @property
    def nodes(self) -> np.ndarray:
        """c (stages,): the stages' times in the step, as fractions of h."""
        return np.asarray(self.a, dtype=float).sum(axis=1)


INTEGRATORS = {
    "rk4": RungeKutta(4, ((0, 0, 0, 0), (0.5, 0, 0, 0), (0, 0.5, 0, 0), (0, 0, 1, 0)),
                      (1 / 6, 1 / 3, 1 / 3, 1 / 6)),  # classical
    "ralston3": RungeKutta(3, ((0, 0, 0), (0.5, 0, 0), (0, 0.75, 0)), (2 / 9, 1 / 3, 4 / 9)),
    "ralston2": RungeKutta(2, ((0, 0), (2 / 3, 0)), (0.25, 0.75)),
}  # fmt: skip
# The scheme of every batch run unless told: the cheapest whose runs stay within 1e-4 deg of
# the diagram's (error-controlled) integration; ``benchmarks/bench_batch.py`` measures it.
DEFAULT_INTEGRATOR = "rk4"

# why the compiled loop stopped
RAN_TO_END, OUT_OF_LIMITS, PLANT_UNREACHABLE, MODEL_UNREACHABLE, BAD_CONDITIONING = range(5)

_OPTIONS = {"cache": True, "error_model": "numpy", "nogil": True}  # every kernel of the engine
_jit = njit(**_OPTIONS)

_READ_ONLY = types.Array(types.float64, 1, "C", readonly=True)
_VECTOR, _MATRIX = types.float64[::1], types.float64[:, ::1]
# The resistance compensator's tick (``ankle_kernels.compensator_tick``) as an argument of
# function type: only a run with a compensator compiles it (its observer is most of the
# loop's compile time).
_COMPENSATOR_SIGNATURE = types.UniTuple(types.int64, 2)(
    _READ_ONLY, types.int64, _VECTOR, types.float64, types.float64, _VECTOR, _VECTOR, _VECTOR,
    _VECTOR, _VECTOR,
)  # fmt: skip
# The loop's exact signature: the law's tick is an argument of function type, so the loop is
# compiled (and cached) once for every law.
_RUN_SIGNATURE = types.UniTuple(types.int64, 2)(
    TickFunction, _READ_ONLY, _READ_ONLY, _READ_ONLY, _MATRIX, _MATRIX, _MATRIX, types.float64,
    types.int64, _MATRIX, _VECTOR, types.float64, types.float64, types.float64, types.float64,
    _VECTOR, _VECTOR,
    _VECTOR, _VECTOR, types.int64, types.FunctionType(_COMPENSATOR_SIGNATURE), _VECTOR,
    types.float64, _MATRIX, _MATRIX, _MATRIX, _MATRIX, _MATRIX,
)  # fmt: skip


@njit(_COMPENSATOR_SIGNATURE, **_OPTIONS)
def _no_compensator(p_model, mode, lpm, gain, period_s, x, xd, tau_controller, old, new):
    """The compensator of a run without one (never called: the loop checks the mode)."""
    new[:] = 0.0
    return model_kernels.OK, -1


@functools.cache
def _compensator():
    """``ankle_kernels.compensator_tick`` compiled as a first-class function (once, cached)."""
    return njit(_COMPENSATOR_SIGNATURE, **_OPTIONS)(ankle_kernels.compensator_tick.py_func)


@_jit
def _stage(p, ankle, x, v, z, tau, disturbance, acceleration, jacobian, total, moment):
    """xddot into ``acceleration`` (J_sigma into ``jacobian``) and zdot of the Bouc-Wen state;
    the ankle's moment on the MP is -F(x, xdot, z) (no ankle: ``ankle`` is empty).
    ``total`` and ``moment`` (3) are scratch."""
    for k in range(3):
        total[k] = tau[k] + disturbance[k]
    moment[:] = 0.0
    z_rate = 0.0
    if ankle.size:
        ankle_kernels.resistance_into(ankle, x, v, z, moment)
        for k in range(3):
            moment[k] = -moment[k]
        z_rate = ankle_kernels.bouc_wen_rate(ankle, z, v[0] * ankle_kernels.DEG)
    status, _ = model_kernels.accelerations_jacobian(p, x, v, total, moment, acceleration, jacobian)
    return status, z_rate


@_jit
def _condition(jacobian) -> float:
    """cond_2(J) = sqrt(λ_max / λ_min) of A = JᵀJ (what ``np.linalg.cond`` gives), the
    eigenvalues of the symmetric 3 x 3 A in closed form (the trigonometric solution of its
    characteristic cubic)."""
    a = jacobian.T @ jacobian
    off = a[0, 1] ** 2 + a[0, 2] ** 2 + a[1, 2] ** 2
    q = (a[0, 0] + a[1, 1] + a[2, 2]) / 3.0
    spread = (a[0, 0] - q) ** 2 + (a[1, 1] - q) ** 2 + (a[2, 2] - q) ** 2 + 2.0 * off
    if spread <= 1e-30 * q * q:  # a multiple of the identity
        return 1.0
    p = math.sqrt(spread / 6.0)
    b00, b11, b22 = (a[0, 0] - q) / p, (a[1, 1] - q) / p, (a[2, 2] - q) / p
    b01, b02, b12 = a[0, 1] / p, a[0, 2] / p, a[1, 2] / p
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
               + b02 * (b01 * b12 - b11 * b02))  # fmt: skip
    phi = math.acos(min(max(r, -1.0), 1.0)) / 3.0
    largest = q + 2.0 * p * math.cos(phi)
    smallest = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return math.sqrt(largest / smallest) if smallest > 0.0 else np.inf


@njit(_RUN_SIGNATURE, **_OPTIONS)
def _run(tick, p_plant, p_model, gains, desired, noise, disturbance, period_s, substeps, a, b,
         torque_limit, box_rad, max_error_rad, cond_limit, x0, xdot0, state0, ankle,
         compensation, compensator_tick, lpm, observer_gain, x_out, xdot_out,
         tau_out, measured_out, state_out):  # fmt: skip
    """The compiled loop (module docstring). Returns (samples written, why it stopped)."""
    n = desired.shape[0]  # samples at t_k = k T, k = 0 .. n - 1
    h = period_s / substeps
    x, v, z = x0.copy(), xdot0.copy(), 0.0
    state, new_state = state0.copy(), state0.copy()
    compensator, new_compensator = np.zeros(16), np.zeros(16)
    tau, tau_law, tau_law_held = np.zeros(3), np.zeros(3), np.zeros(3)
    measured_x, measured_v = np.empty(3), np.empty(3)
    stages = b.size
    kx, kv, kz = np.empty((stages, 3)), np.empty((stages, 3)), np.empty(stages)
    xs, vs, forcing, moment = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    jacobian, scratch = np.empty((3, 3)), np.empty((3, 3))
    for k in range(n):
        x_out[k], xdot_out[k] = x, v
        for i in range(3):
            measured_x[i] = x[i] + noise[k, i]
            measured_v[i] = v[i] + noise[k, 3 + i]
            measured_out[k, i], measured_out[k, 3 + i] = measured_x[i], measured_v[i]
        state_out[k] = state  # replaced by the state after the tick, if it ticks
        error = 0.0
        for i in range(3):
            if not (math.isfinite(x[i]) and math.isfinite(v[i])) or abs(x[i]) > box_rad:
                tau_out[k] = tau
                return k + 1, OUT_OF_LIMITS
            error += (desired[k, i] - x[i]) ** 2
        if math.sqrt(error) > max_error_rad:
            tau_out[k] = tau
            return k + 1, OUT_OF_LIMITS
        status, _ = tick(
            p_model,
            gains,
            measured_x,
            measured_v,
            desired[k],
            state,
            period_s,
            tau_law,
            new_state,
        )
        if status != model_kernels.OK:
            tau_out[k] = tau
            return k + 1, MODEL_UNREACHABLE
        if compensation > 0:  # ticks with the law, reading its torque of the last period
            status, _ = compensator_tick(
                p_model,
                compensation,
                lpm,
                observer_gain,
                period_s,
                measured_x,
                measured_v,
                tau_law_held,
                compensator,
                new_compensator,
            )
            if status != model_kernels.OK:
                tau_out[k] = tau
                return k + 1, MODEL_UNREACHABLE
            compensator[:] = new_compensator
        for i in range(3):
            total = tau_law[i] + compensator[i]
            tau[i] = min(max(total, -torque_limit), torque_limit)
        tau_law_held[:] = tau_law
        state[:] = new_state
        state_out[k] = state
        tau_out[k] = tau
        if k == n - 1:
            break
        for step in range(substeps):
            first = (k * substeps + step) * stages  # the disturbance at t + c_i h
            for i in range(stages):
                xs[:] = x
                vs[:] = v
                zs = z
                for j in range(i):
                    if a[i, j] != 0.0:
                        for m in range(3):
                            xs[m] += h * a[i, j] * kx[j, m]
                            vs[m] += h * a[i, j] * kv[j, m]
                        zs += h * a[i, j] * kz[j]
                kx[i] = vs
                status, kz[i] = _stage(
                    p_plant, ankle, xs, vs, zs, tau, disturbance[first + i], kv[i],
                    jacobian if i == 0 else scratch, forcing, moment,
                )  # fmt: skip
                if status != model_kernels.OK:
                    return k + 1, PLANT_UNREACHABLE
                if i == 0 and step == 0 and _condition(jacobian) > cond_limit:
                    return k + 1, BAD_CONDITIONING
            for i in range(stages):
                for m in range(3):
                    x[m] += h * b[i] * kx[i, m]
                    v[m] += h * b[i] * kv[i, m]
                z += h * b[i] * kz[i]
    return n, RAN_TO_END


def check_batchable(scenario: Scenario) -> None:
    """Raise ScenarioError naming what of ``scenario`` the batch engine does not run."""
    unsupported = []
    if scenario.supervisor.enabled:
        unsupported.append("the supervisor")
    law = get_law(scenario.controller.kind)
    if not law.compiled:
        unsupported.append(f"{law.title}, a law without a compiled tick (ControlLaw.kernel)")
    if unsupported:
        raise ScenarioError(
            f"scenario {scenario.run_name}: the batch engine does not run "
            f"{' or '.join(unsupported)} yet; use the diagram engine"
        )


def simulate_batch(
    scenario: Scenario,
    *,
    duration_s: float | None = None,
    substeps: int = DEFAULT_SUBSTEPS,
    initial_error=None,
    integrator: str = DEFAULT_INTEGRATOR,
) -> RunResult:
    """Run ``scenario`` (explicit plant; see the module docstring) on the batch engine.

    Parameters
    ----------
    scenario : Scenario
        One controller's run; its plant section's kind is ignored (the explicit plant).
    duration_s : float, optional
        Override the scenario's duration.
    substeps : int
        Integration steps per control period (>= 1).
    initial_error : (6,) array, optional
        Start off the desired trajectory by (e, edot) (rad, rad/s), as
        ``simulation.run.simulate``'s.
    integrator : str
        The Runge-Kutta scheme, a key of :data:`INTEGRATORS`.

    Returns
    -------
    RunResult
        Like ``simulation.run.simulate``'s, ``verdict.stable`` False with the reason when the
        run stopped early; ``signals`` holds "measured" (N, 6: x and xdot as the law saw
        them, noise included) and "internal_state" (N, the law's state layout: its state after
        the tick at t_k), as the diagram engine logs them.

    Raises
    ------
    ScenarioError
        What the batch engine does not run (:func:`check_batchable`), a bad ``substeps`` or
        an unknown ``integrator``.
    """
    check_batchable(scenario)
    start_error = np.zeros(6) if initial_error is None else np.asarray(initial_error, float)
    if start_error.shape != (6,) or not np.all(np.isfinite(start_error)):
        raise ScenarioError(
            f"initial_error = {np.asarray(initial_error).tolist()}; expected 6 finite values "
            "(e, edot) in rad and rad/s"
        )
    if int(substeps) != substeps or substeps < 1:
        raise ScenarioError(f"substeps = {substeps!r} is not valid; expected an integer >= 1")
    if integrator not in INTEGRATORS:
        raise ScenarioError(
            f"integrator = {integrator!r} is not known; expected one of {sorted(INTEGRATORS)}"
        )
    scheme = INTEGRATORS[integrator]
    if duration_s is not None:
        scenario = scenario.replace(duration_s=float(duration_s))
    start = time.perf_counter()
    robot = scenario.robot()
    model = scenario.controller_model(robot)
    payload = foot_payload(scenario)
    plant = robot if payload is None else with_payload(robot, *payload)
    ankle, compensation, lpm, gain = np.zeros(0), 0, np.zeros(3), 0.0
    if scenario.ankle is not None:
        ankle = scenario.ankle.ankle_params().packed
        compensation = ankle_kernels.MODES[scenario.controller.compensation]
        lpm = scenario.ankle.linear_predictive_model().packed
        gain = float(scenario.ankle.observer_gain)
    period = scenario.controller.period_s
    n = round(scenario.duration_s / period) + 1
    t = period * np.arange(n)
    trajectory = scenario.desired_trajectory()
    x_d, xdot_d, xddot_d = trajectory.evaluate(t)
    desired = np.ascontiguousarray(np.hstack([x_d, xdot_d, xddot_d]))
    noise = np.zeros((n, 6))
    if scenario.noise.percent_of_peak > 0.0:
        amplitude = noise_amplitudes(trajectory, scenario.noise.percent_of_peak)
        noise = np.ascontiguousarray(UniformNoiseSequence(amplitude, scenario.seed).samples(n))
    h = period / substeps
    step_times = h * np.arange(substeps * (n - 1))
    stage_times = (step_times[:, None] + h * scheme.nodes[None, :]).ravel()
    disturbance = np.zeros((stage_times.size, 3))
    if scenario.disturbance.enabled:
        disturbance = np.ascontiguousarray(scenario.disturbance.build().evaluate(stage_times))
    limit = scenario.plant.motor_torque_limit_nm
    limits = scenario.limits
    law = get_law(scenario.controller.kind)
    x_out, xdot_out, tau_out = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    initial_state = law.initial_state()
    measured_out, state_out = np.empty((n, 6)), np.empty((n, initial_state.size))
    written, why = _run(
        law.kernel, plant.packed, model.packed,
        law.packed_gains(scenario.gains()), desired, noise, disturbance, period,
        int(substeps), np.array(scheme.a, dtype=float), np.array(scheme.b, dtype=float),
        math.inf if limit is None else float(limit),
        math.radians(limits.operating_box_deg), math.radians(limits.max_error_deg),
        float(limits.cond_limit), x_d[0] - start_error[:3], xdot_d[0] - start_error[3:],
        initial_state, _vector(ankle), int(compensation),
        _compensator() if compensation > 0 else _no_compensator, _vector(lpm), gain,
        x_out, xdot_out, tau_out, measured_out, state_out,
    )  # fmt: skip
    t, x, xdot, tau = t[:written], x_out[:written], xdot_out[:written], tau_out[:written]
    x_d, xdot_d = x_d[:written], xdot_d[:written]
    reason = _reason(why, t, x, x_d, limits)
    stable = why == RAN_TO_END
    metrics = tracking_metrics(t, x, x_d, tau) if t.size >= 2 else None
    verdict = StabilityVerdict(stable, float(t[-1]) if t.size else 0.0, reason)
    wall = time.perf_counter() - start
    signals = {"measured": measured_out[:written], "internal_state": state_out[:written]}
    return RunResult(scenario, t, x, xdot, x_d, xdot_d, tau, verdict, metrics, signals, wall)


def _vector(values) -> np.ndarray:
    """A writable contiguous float copy (the loop's signature types writability)."""
    return np.array(values, dtype=float, order="C")


def _reason(why: int, t, x, x_d, limits) -> str:
    """The diagram engine's words for why a run stopped ("" when it ran to its end)."""
    if why == RAN_TO_END:
        return ""
    time_s = float(t[-1])
    if why == OUT_OF_LIMITS:
        found = first_violation(t, x, x_d, limits.operating_box_deg, limits.max_error_deg)
        return found[1] if found is not None else f"stopped at t = {time_s:.3f} s"
    if why == BAD_CONDITIONING:
        return f"near a singularity at t = {time_s:.3f} s: cond(J_sigma) > {limits.cond_limit:g}"
    which = "the plant" if why == PLANT_UNREACHABLE else "the controller's model"
    return f"stopped at t = {time_s:.3f} s: the orientation is unreachable for {which}"


def condition_number(jacobian: np.ndarray) -> float:
    """cond_2 of a 3 x 3 matrix as the compiled loop computes it (for tests)."""
    return float(_condition(np.ascontiguousarray(jacobian, dtype=float)))
