"""The batch engine (simulation/batch.py) against the diagram engine: the same runs (Table IV
rows, Table V cases with the ankle and its compensation), the same verdicts, max ‖e‖ within
1e-3 deg; its inputs are the diagram's own signals."""

import dataclasses

import numpy as np
import pytest

from rspm_drake.errors import ScenarioError
from rspm_drake.model.signals import UniformNoiseSequence
from rspm_drake.simulation.batch import INTEGRATORS, simulate_batch
from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path

AGREEMENT_DEG = 1e-3  # the engines' largest allowed difference in max ‖e‖


def _error_deg(result) -> np.ndarray:
    return np.degrees(np.linalg.norm(result.x_d - result.x, axis=1))


@pytest.mark.parametrize(
    ("file", "controller", "duration_s"),
    [
        ("upper_bound", "ctc", 2.0),
        ("upper_bound", "smc", 2.0),
        ("upper_bound", "smc_tde", 2.0),
        ("upper_bound", "pc", 2.0),
        ("upper_bound", "pc_literal", 1.0),  # diverges at 0.59 s
        ("disturbance", "pc", 3.5),  # through the first disturbance pulse at 3 s
        ("ankle_case1", "pc_none", 2.0),  # the ankle resisting, the foot on the MP
        ("ankle_case1", "pc_lpm", 2.0),
        ("ankle_case1", "pc_rlpm", 2.0),
        ("ankle_case3_uncertain", "pc_rlpm", 2.0),  # the observer with model error and noise
    ],
)
def test_batch_engine_agrees_with_the_diagram(file, controller, duration_s):
    scenario = load_scenario(paper_scenario_path(file), controller)
    diagram = simulate(scenario, duration_s=duration_s, plant="explicit", progress=False)
    batch = simulate_batch(scenario, duration_s=duration_s)
    assert batch.stable == diagram.stable
    assert batch.verdict.reason == diagram.verdict.reason
    np.testing.assert_allclose(batch.t, diagram.t, atol=1e-12)
    assert abs(_error_deg(batch).max() - _error_deg(diagram).max()) <= AGREEMENT_DEG
    np.testing.assert_allclose(batch.x, diagram.x, atol=np.radians(AGREEMENT_DEG))
    if diagram.stable:  # the metrics of scenarios.md, computed by the same function
        assert batch.metrics.max_error_deg == pytest.approx(
            diagram.metrics.max_error_deg, abs=AGREEMENT_DEG
        )


@pytest.mark.parametrize(("file", "controller"), [("upper_bound", "pc"), ("ideal", "ctc")])
def test_the_logged_signals_are_the_diagrams(file, controller):
    scenario = load_scenario(paper_scenario_path(file), controller)
    diagram = simulate(scenario, duration_s=1.0, plant="explicit", progress=False)
    batch = simulate_batch(scenario, duration_s=1.0)
    assert set(diagram.signals) <= set(batch.signals) == {"measured", "internal_state"}
    for name in diagram.signals:  # the diagram logs "measured" only with noise
        logged = np.asarray(diagram.signals[name])
        assert batch.signals[name].shape == logged.shape
        # the diagram samples 1 us earlier (SAMPLE_LEAD_S): x and etâ move that little
        np.testing.assert_allclose(
            batch.signals[name], logged, atol=1e-3 * max(1.0, np.abs(logged).max())
        )
    noise = batch.signals["measured"] - np.hstack([batch.x, batch.xdot])
    if scenario.noise.percent_of_peak == 0.0:
        assert np.abs(noise).max() == 0.0
    else:
        assert np.abs(noise).max() > 0.0


def test_more_substeps_change_the_run_by_less_than_the_agreement():
    scenario = load_scenario(paper_scenario_path("upper_bound"), "pc")
    coarse = simulate_batch(scenario, duration_s=2.0, substeps=1)
    fine = simulate_batch(scenario, duration_s=2.0, substeps=8)
    assert np.degrees(np.abs(coarse.x - fine.x).max()) < 1e-5


@pytest.mark.parametrize("name", sorted(INTEGRATORS))
def test_each_scheme_converges_at_its_order(name):
    # A 250 Hz controller (h = 4 ms) makes the error large against rounding; halving h
    # divides the global error by 2^order (the torque is held, so each step is smooth).
    scenario = load_scenario(paper_scenario_path("upper_bound"), "pc")
    scenario = scenario.replace(controller=dataclasses.replace(scenario.controller, period_s=4e-3))
    reference = simulate_batch(scenario, duration_s=2.0, substeps=32)
    errors = [
        np.abs(simulate_batch(scenario, duration_s=2.0, substeps=s, integrator=name).x
               - reference.x).max()
        for s in (1, 2)
    ]  # fmt: skip
    assert errors[0] / errors[1] == pytest.approx(2.0 ** INTEGRATORS[name].order, rel=0.2)
    assert INTEGRATORS[name].nodes[0] == 0.0 and sum(INTEGRATORS[name].b) == pytest.approx(1.0)


def test_noise_samples_are_the_sequence_of_single_samples():
    noise = UniformNoiseSequence(np.arange(1.0, 7.0), seed=3)
    block = noise.samples(5000)  # across a block boundary
    for k in (0, 1, 4095, 4096, 4999):
        np.testing.assert_array_equal(block[k], UniformNoiseSequence(noise.amplitude, 3).sample(k))


def test_what_the_batch_engine_cannot_run_is_named():
    from rspm_drake.simulation.scenario import SupervisorConfig

    scenario = load_scenario(paper_scenario_path("ideal"), "ctc")
    supervised = scenario.replace(supervisor=SupervisorConfig(enabled=True))
    with pytest.raises(ScenarioError, match=r"ideal/ctc.*the supervisor"):
        simulate_batch(supervised, duration_s=0.1)
    with pytest.raises(ScenarioError, match="substeps = 0"):
        simulate_batch(scenario, duration_s=0.1, substeps=0)
    with pytest.raises(ScenarioError, match=r"integrator = 'euler'.*'ralston2'"):
        simulate_batch(scenario, duration_s=0.1, integrator="euler")


def test_the_compiled_condition_number_is_numpys():
    from rspm_drake.simulation.batch import condition_number

    rng = np.random.default_rng(0)
    for _ in range(500):
        u, _, vt = np.linalg.svd(rng.standard_normal((3, 3)))
        singular = np.sort(rng.uniform(0.05, 1.0, 3))[::-1]  # cond up to 20 and beyond
        matrix = u @ np.diag(singular) @ vt
        assert condition_number(matrix) == pytest.approx(np.linalg.cond(matrix), rel=1e-9)
    assert condition_number(2.0 * np.eye(3)) == 1.0


def test_a_run_from_an_initial_error_is_the_diagrams():
    scenario = load_scenario(paper_scenario_path("ideal"), "ctc")
    limited = dataclasses.replace(scenario.plant, motor_torque_limit_nm=3.0)
    scenario = scenario.replace(plant=limited)
    error = np.radians([2.0, -1.0, 0.5, 40.0, 0.0, -20.0])  # saturates the motors at first
    batch = simulate_batch(scenario, duration_s=1.0, initial_error=error)
    diagram = simulate(scenario, duration_s=1.0, plant="explicit", initial_error=error,
                       progress=False)  # fmt: skip
    np.testing.assert_allclose(batch.x[0], diagram.x[0], atol=1e-15)
    assert np.abs(batch.tau).max() == pytest.approx(3.0)  # the limit was reached
    np.testing.assert_allclose(batch.x, diagram.x, atol=np.radians(AGREEMENT_DEG))
    with pytest.raises(ScenarioError, match="initial_error"):
        simulate_batch(scenario, duration_s=0.1, initial_error=[0.0] * 5)
