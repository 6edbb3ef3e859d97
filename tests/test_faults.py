"""The safety layer's reactions: soft stops, motion and actuator checks, fault injection, and a
short version of every fault of the matrix (``rspm faults --quick``)."""

import csv
import math

import numpy as np
import pytest

from rspm_drake.control import safety
from rspm_drake.errors import ParameterError, ProtocolError, ScenarioError
from rspm_drake.model import faults
from rspm_drake.model.limits import PatientProfile, RobotLimits
from rspm_drake.model.protocols import SoftStop
from rspm_drake.reports import faults as fault_report
from rspm_drake.simulation import faults as matrix_runs
from rspm_drake.simulation.closed_loop import build_diagram
from rspm_drake.simulation.scenario import scenarios_from_dict


# -- the soft stop ----------------------------------------------------------------------------
@pytest.mark.parametrize("a0", [0.0, 2.0, -5.0])
def test_the_soft_stop_is_continuous_and_comes_to_rest(a0):
    desired = np.r_[0.1, -0.05, 0.02, 0.6, -0.3, 0.1, a0, 0.0, -a0]
    stop = SoftStop.from_desired(1.0, desired, np.radians(1000.0))
    np.testing.assert_allclose(stop.desired_vector(1.0), desired, atol=1e-12)  # continuous
    x, v, a = stop.evaluate(1.0 + stop.duration_s)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)
    np.testing.assert_allclose(x, stop.rest_pose, atol=1e-12)
    np.testing.assert_allclose(stop.evaluate(5.0)[0], stop.rest_pose, atol=1e-12)  # held
    t = np.linspace(1.0, 1.0 + stop.duration_s, 2001)
    samples = np.array([np.concatenate(stop.evaluate(ti)) for ti in t])
    h = t[1] - t[0]  # velocity and acceleration are the derivatives of what comes before
    np.testing.assert_allclose(np.gradient(samples[:, :3], h, axis=0)[1:-1], samples[1:-1, 3:6],
                               atol=1e-4)  # fmt: skip
    np.testing.assert_allclose(np.gradient(samples[:, 3:6], h, axis=0)[1:-1],
                               samples[1:-1, 6:9], atol=2e-2)  # fmt: skip
    if a0 == 0.0:  # the velocity term's deceleration stays within the limit
        assert np.abs(samples[:, 6:9]).max() <= np.radians(1000.0) * (1 + 1e-9)


# -- motion and actuator checks ---------------------------------------------------------------
def test_motion_checks_trip_at_their_thresholds():
    patient, limits = PatientProfile(), RobotLimits()
    monitor = safety.MotionMonitor(patient, limits)
    inside = np.radians([patient.dorsiflexion_deg - 1.01, 0.0, 0.0])
    outside = np.radians([patient.dorsiflexion_deg - 0.99, 0.0, 0.0])
    zero = np.zeros(3)
    assert monitor.inspect(inside, zero, inside, math.nan, 0.0) == []
    causes = [e.cause for e in monitor.inspect(outside, zero, outside, math.nan, 0.0)]
    assert causes == [safety.ROM_APPROACH]
    fast = np.radians([1.26 * patient.max_speed_deg_s, 0.0, 0.0])
    assert [e.cause for e in monitor.inspect(zero, fast, zero, math.nan, 0.0)] == [safety.OVERSPEED]
    off = np.radians([3.1, 0.0, 0.0])
    assert [e.cause for e in monitor.inspect(zero, zero, off, math.nan, 0.0)] == [
        safety.TRACKING_ERROR
    ]
    assert [e.cause for e in monitor.inspect(zero, zero, zero, -6.5, 0.0)] == [safety.INTERACTION]
    assert [e.cause for e in monitor.inspect(zero, zero, zero, 8.5, 0.0)] == [
        safety.INTERACTION, safety.SPASM,
    ]  # fmt: skip


def test_a_lost_motor_is_told_from_a_torque_spike():
    monitor = safety.ActuatorMonitor(1e-3)
    counters = (0,) * 6
    applied = (1.0, -0.5, 0.2)
    for k in range(monitor.mismatch_ticks):
        events, counters, _ = monitor.inspect(applied, (0.0, -0.5, 0.2), counters, True, 0, k)
    assert [e.cause for e in events] == [safety.MOTOR_LOST] and events[0].values[0] == 0.0
    counters = (0,) * 6
    for k in range(monitor.mismatch_ticks):  # a spike the controller fights: next to nothing
        gave = (1.0, 3.5, 0.2) if k < monitor.mismatch_ticks - 1 else (1.0, -0.01, 0.2)
        told = (1.0, -0.5, 0.2) if k < monitor.mismatch_ticks - 1 else (1.0, -4.0, 0.2)
        events, counters, _ = monitor.inspect(told, gave, counters, True, 0, k)
    assert [e.cause for e in events] == [safety.MOTOR_MISMATCH] and events[0].values[0] == 1.0
    events, _, overruns = monitor.inspect(applied, None, counters, False, 2, 0.0)
    assert overruns == 3 and [e.cause for e in events] == [
        safety.OVERRUN, safety.REPEATED_OVERRUN,
    ]  # fmt: skip


def test_faults_are_validated():
    with pytest.raises(ParameterError, match="fault kind 'melt'"):
        faults.Fault("melt", 1.0)
    with pytest.raises(ParameterError, match="sensor_stuck duration_s"):
        faults.Fault("sensor_stuck", 1.0, duration_s=0.01)
    with pytest.raises(ParameterError, match="motor"):
        faults.Fault("motor_loss", 1.0, motor=3)
    spasm = faults.Fault("spasm", 1.0)
    assert faults.added_moment(spasm, 0.9)[0] == 0.0
    assert faults.added_moment(spasm, 1.2)[0] == pytest.approx(-6.0)


# -- protocols in scenarios -------------------------------------------------------------------
def _protocol_run(**protocol):
    data = {
        "name": "p", "seed": 0, "duration_s": 1.0, "protocol": protocol,
        "supervisor": {"enabled": True}, "controllers": [{"name": "ctc", "kind": "ctc"}],
    }  # fmt: skip
    return scenarios_from_dict(data)[0]


def test_protocol_sections_are_strict():
    with pytest.raises(ScenarioError, match=r"protocol\.directions"):
        _protocol_run(kind="rom_exercise", directions=["sideways"])
    with pytest.raises(ScenarioError, match=r"protocol\.kind"):
        _protocol_run(kind="dance")
    with pytest.raises(ScenarioError, match="trajectory or a protocol, not both"):
        scenarios_from_dict({
            "name": "p", "seed": 0, "duration_s": 1.0,
            "trajectory": {"axis": "phi", "amplitude_deg": 5.0, "frequency_hz": 0.5},
            "protocol": {"kind": "rom_exercise"}, "controllers": [{"name": "c", "kind": "ctc"}],
        })  # fmt: skip
    run = _protocol_run(kind="stepwise_rom", repetitions=3)
    assert scenarios_from_dict(run.to_dict())[0] == run  # round trip


def test_a_protocol_faster_than_the_patient_is_refused_before_the_run():
    run = _protocol_run(kind="rom_exercise", speed_deg_s=60.0)  # the patient's limit: 40°/s
    with pytest.raises(ProtocolError, match="speed limit of 40°/s"):
        build_diagram(run)


# -- every fault, short ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def quick_matrix(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "matrix"
    status = fault_report.main(["--quick", "--out", str(out), "--no-progress"])
    with open(out / "faults.csv") as f:
        rows = list(csv.DictReader(f))
    return status, out, rows


def test_every_fault_is_detected_and_handled(quick_matrix):
    status, out, rows = quick_matrix
    kinds = [row["fault"] for row in rows]
    assert kinds == ["none", *faults.FAULT_KINDS]
    for row in rows:
        assert row["passed"] == "True", row
        assert float(row["peak_torque_nm"]) <= RobotLimits().peak_torque_nm
        assert float(row["worst_rom_excess_deg"]) <= matrix_runs.ROM_TOLERANCE_DEG
        if row["fault"] == "none":
            assert row["first_cause"] == ""
            continue
        expected, stated = matrix_runs.EXPECTED[row["fault"]]
        assert row["first_cause"] == expected
        assert 0.0 <= float(row["detection_delay_ms"]) <= 1e3 * stated + 1e-6
        if safety.REACTIONS[expected] != safety.LOGGED:
            assert float(row["time_to_rest_s"]) <= safety.MotionThresholds().time_to_rest_s
    assert status == 0
    assert (out / "faults.png").stat().st_size > 0
    assert "of 8 runs passed" in (out / "faults.md").read_text()


def test_the_fault_matrix_refuses_a_non_empty_out(quick_matrix):
    _, out, _ = quick_matrix
    with pytest.raises(FileExistsError, match="not empty"):
        fault_report.main(["--quick", "--out", str(out), "--no-progress"])


# -- the interaction estimate without the RLPM: the torque residual ---------------------------
def test_the_torque_residual_estimates_an_external_moment():
    """With the exact model and no ankle, the residual observer's estimate of a spasm-like
    moment (3 N·m about x, below the patient's limit) is the moment, after its 1/K lag."""
    from pydrake.systems.analysis import Simulator

    from rspm_drake.analysis import setups
    from rspm_drake.simulation.run import explicit_integrator
    from rspm_drake.simulation.scenario import ProtocolConfig, SupervisorConfig

    base = setups.paper_scenario("ideal", "pc").with_plant("explicit")
    protocol = ProtocolConfig(kind="rom_exercise", repetitions=1, start_fraction=0.7)
    scenario = base.replace(trajectory=None, protocol=protocol, duration_s=0.6,
                            supervisor=SupervisorConfig(enabled=True))  # fmt: skip
    fault = faults.Fault("spasm", 0.3, magnitude=3.0, rise_s=0.05)
    diagram, loop = build_diagram(scenario, fault=fault, logs=("state", "interaction_estimate"))
    simulator = Simulator(diagram)
    x0, xdot0, _ = scenario.desired_trajectory().evaluate(0.0)
    loop.set_initial_state(simulator.get_mutable_context(), x0, xdot0)
    explicit_integrator(simulator, scenario.plant.time_step_s, scenario.plant.integrator_accuracy)
    simulator.AdvanceTo(scenario.duration_s)
    log = loop.loggers["interaction_estimate"].FindLog(simulator.get_context())
    t, estimate = log.sample_times(), log.data().T
    truth = -np.array([faults.added_moment(fault, ti) for ti in t])  # F = -m
    before, settled = t < 0.3, t > 0.3 + 0.05 + 10 * 0.02  # ten time constants past the rise
    np.testing.assert_allclose(estimate[before], 0.0, atol=1e-3)
    np.testing.assert_allclose(estimate[settled], truth[settled], atol=2e-3)
    assert not loop.supervisor.events(simulator.get_context())  # below the limit: no stop


def test_a_spasm_is_detected_from_the_torque_residual_without_the_rlpm():
    spasm = faults.Fault("spasm", 0.3, magnitude=6.0, rise_s=0.05)
    outcome = matrix_runs.run_fault("ankle_case1", spasm, after_fault_s=0.3, controller="pc_none")
    assert outcome.first_cause == safety.INTERACTION
    assert outcome.detection_delay_ms <= 1e3 * matrix_runs.STATED_DETECTION_S["spasm"]
    assert outcome.peak_torque_nm <= 12.0 and outcome.finite
