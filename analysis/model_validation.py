"""The error model against the full explicit model: the same scenario run on the batch engine
(the explicit plant and the law's compiled digital tick, within 1e-4 deg of the Drake diagram
on the paper's runs: ``benchmarks/bench_batch.py``), and the estimates compared."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rspm_drake.analysis.error_simulation import (
    scenario_noise,
    simulate_error_model,
    trajectory_inputs,
)
from rspm_drake.analysis.setups import ControllerSetup
from rspm_drake.control import laws as control_laws
from rspm_drake.control.laws import Desired
from rspm_drake.errors import ParameterError
from rspm_drake.simulation.batch import simulate_batch
from rspm_drake.simulation.scenario import (
    Scenario,
)


# -- the error model against the full explicit model ---------------------------------------------
def explicit_model_run(scenario: Scenario, duration_s: float | None = None):
    """A run of ``scenario`` with the full explicit model as the plant, on the batch engine
    (``rspm_drake.simulation.batch.simulate_batch``: the nonlinear explicit plant, the law's
    compiled tick at 1 kHz with its noise and disturbance, the signals logged as the Drake
    diagram logs them; ``tests/test_batch.py`` holds it to the diagram). Returns the
    ``RunResult``."""
    return simulate_batch(scenario, duration_s=duration_s)


@dataclass(frozen=True)
class EstimateLog:
    """The PC's estimate along a run: the etâ the law used at each tick, and how it was read.

    eta_hat : (N, 3) etâ used at tick k (rad/s²).

    lag : 0 if ``signals["internal_state"][k]`` is the etâ used at tick k, 1 if it is the
        one after tick k (the update's result); found by replaying the law's update.

    replay_difference : max ‖logged - replayed‖ / max(‖logged‖) at that lag (the replay
        uses the logged measured state; it differs from the controller's own sample by the
        1 us sampling lead).
    """

    eta_hat: np.ndarray
    lag: int
    replay_difference: float


def run_estimate(result) -> EstimateLog:
    """etâ of a PC ``RunResult`` (its logged ``internal_state``), aligned to the ticks by
    replaying etâ_{k+1} = etâ_k + T · etâdot_k (the update of the PC's tick, with the
    registry's ``LAWS["pc"].adaptation``) on the logged measured state.

    Raises
    ------
    ParameterError
        The run is not a PC run or has no logged internal state.
    """
    scenario = result.scenario
    if scenario.controller.kind != "pc" or "internal_state" not in result.signals:
        raise ParameterError(f"run {scenario.run_name} is not a PC run with an internal state")
    gains, period = scenario.gains(), scenario.controller.period_s
    law = control_laws.get_law("pc")
    logged = np.asarray(result.signals["internal_state"], dtype=float)
    logged = logged[:, law.layout.slice("eta_hat")]
    seen = result.signals.get("measured", np.hstack([result.x, result.xdot]))
    _, _, xddot_d = scenario.desired_trajectory().evaluate(result.t)
    replay = np.zeros((len(result.t) + 1, 3))
    replay[0] = law.initial_state()
    for k in range(len(result.t)):
        desired = Desired(result.x_d[k], result.xdot_d[k], xddot_d[k])
        rate = law.adaptation(gains, seen[k, :3], seen[k, 3:], desired, replay[k])
        replay[k + 1] = replay[k] + period * rate
    scale = max(float(np.linalg.norm(logged, axis=1).max()), 1e-300)
    differences = [
        float(np.linalg.norm(logged - replay[lag : lag + len(logged)], axis=1).max()) / scale
        for lag in (0, 1)
    ]
    lag = int(np.argmin(differences))
    used = logged if lag == 0 else np.vstack([replay[:1], logged[:-1]])
    return EstimateLog(used, lag, differences[lag])


@dataclass(frozen=True)
class ModelValidation:
    """The error model against a run of the full explicit model (same law, gains, model,
    trajectory, disturbance and noise sequence: one shipped scenario).

    full_stable / full_reason : the explicit run's verdict. ``*_deg`` : max ‖e‖ of each, the
    largest ``|‖e_full‖ - ‖e_model‖|`` and the largest ‖e_full - e_model‖, degrees, over the
    samples both have. PC only (else nan): eta_hat_peak, the largest ‖etâ‖ of the explicit
    run, and eta_hat_difference, the largest ‖etâ_full - etâ_model‖ (rad/s²); estimate, how
    the logged etâ was aligned (:func:`run_estimate`).
    """

    scenario: str
    controller: str
    scales: tuple
    noise: bool
    duration_s: float
    full_stable: bool
    full_reason: str
    full_max_deg: float
    error_model_max_deg: float
    max_difference_deg: float
    max_error_difference_deg: float
    eta_hat_peak: float = np.nan
    eta_hat_difference: float = np.nan
    estimate: EstimateLog | None = None


def validate_error_model(
    scenario: Scenario, duration_s: float | None = None, result=None
) -> ModelValidation:
    """The error model of ``scenario`` (Δ and ν evaluated at x_d) against its explicit-plant
    run (:func:`explicit_model_run`, or ``result`` if given) over ``duration_s``.

    Parameters
    ----------
    scenario : Scenario
        One controller's run of a shipped scenario file.
    duration_s : float, optional
        The explicit run's duration, s (default the scenario's); unused with ``result``.
    result : RunResult, optional
        The explicit-plant run of ``scenario``, already made; the error model runs over its
        duration.

    Raises
    ------
    ParameterError
        The explicit run and the error model are not on the same ticks.
    """
    result = explicit_model_run(scenario, duration_s) if result is None else result
    duration = float(result.scenario.duration_s)
    setup = ControllerSetup.from_scenario(scenario)
    inputs = trajectory_inputs(scenario, duration)
    run = simulate_error_model(setup, inputs, scenario_noise(scenario))
    n = min(len(result.t), len(run.t))
    if not np.allclose(result.t[:n], run.t[:n], rtol=0.0, atol=1e-9):
        raise ParameterError("the explicit run and the error model are not on the same ticks")
    e_full = result.x_d[:n] - result.x[:n]
    e_model = run.e[:n]
    finite = np.all(np.isfinite(e_model), axis=1)
    full_norm, model_norm = np.linalg.norm(e_full, axis=1), np.linalg.norm(e_model, axis=1)
    eta_peak = eta_difference = np.nan
    estimate = None
    if scenario.controller.kind == "pc":
        estimate = run_estimate(result)
        eta_peak = float(np.linalg.norm(estimate.eta_hat[:n], axis=1).max())
        gap = estimate.eta_hat[:n][finite] - run.eta_hat[:n][finite]
        eta_difference = float(np.linalg.norm(gap, axis=1).max())
    return ModelValidation(
        scenario=scenario.name,
        controller=scenario.controller.name,
        scales=(scenario.model.inertia_scale, scenario.model.kinematic_scale),
        noise=scenario.noise.percent_of_peak > 0.0,
        duration_s=duration,
        full_stable=result.stable,
        full_reason=result.verdict.reason,
        full_max_deg=float(np.degrees(full_norm.max())),
        error_model_max_deg=float(np.degrees(np.nanmax(model_norm))),
        max_difference_deg=float(np.degrees(np.abs(full_norm - model_norm)[finite].max())),
        max_error_difference_deg=float(
            np.degrees(np.linalg.norm(e_full - e_model, axis=1)[finite].max())
        ),
        eta_hat_peak=eta_peak,
        eta_hat_difference=eta_difference,
        estimate=estimate,
    )
