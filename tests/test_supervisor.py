"""The supervisor LeafSystem: its shaping and checks in a diagram, and in a closed loop with
the explicit plant and CTC."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from rspm_drake.control import safety
from rspm_drake.errors import ScenarioError
from rspm_drake.model.params import RobotParams
from rspm_drake.model.trajectory import SmoothSinusoid
from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import (
    SupervisorConfig,
    load_scenario,
    paper_scenario_path,
    scenarios_from_dict,
)
from rspm_drake.systems.controllers import DigitalController
from rspm_drake.systems.explicit_plant import ExplicitRspmPlant
from rspm_drake.systems.signals import DesiredTrajectorySource
from rspm_drake.systems.supervisor import Supervisor


class _Command(LeafSystem):
    """A torque command that turns NaN from ``nan_after_s`` on."""

    def __init__(self, value, nan_after_s=math.inf):
        super().__init__()
        self.value, self.nan_after_s = np.asarray(value, dtype=float), nan_after_s
        self.DeclareVectorOutputPort("tau", 3, self._calc)

    def _calc(self, context, output):
        nan = context.get_time() >= self.nan_after_s
        output.SetFromVector(np.full(3, np.nan) if nan else self.value)


def _run(command, measured_x, desired_speed, duration=0.1):
    builder = DiagramBuilder()
    supervisor = builder.AddSystem(Supervisor())
    source = builder.AddSystem(command)
    measured = builder.AddSystem(ConstantVectorSource(np.concatenate([measured_x, np.zeros(3)])))
    desired = builder.AddSystem(
        ConstantVectorSource(np.concatenate([np.zeros(3), [desired_speed, 0, 0], np.zeros(3)]))
    )
    builder.Connect(source.get_output_port(), supervisor.get_commanded_torque_input_port())
    builder.Connect(measured.get_output_port(), supervisor.get_measured_state_input_port())
    builder.Connect(desired.get_output_port(), supervisor.get_desired_input_port())
    torque = builder.AddSystem(VectorLogSink(3, publish_period=1e-3))
    motors = builder.AddSystem(VectorLogSink(1, publish_period=1e-3))
    builder.Connect(supervisor.get_torque_output_port(), torque.get_input_port())
    builder.Connect(supervisor.get_motors_on_output_port(), motors.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    torques = torque.FindLog(context).data().T
    on = motors.FindLog(context).data()[0]
    return supervisor, context, torques, on


def test_the_command_is_slew_limited_and_saturated_in_the_diagram():
    supervisor, context, torques, on = _run(_Command([20.0, -1.0, 0.0]), np.zeros(3), 0.0)
    assert np.isfinite(torques).all() and np.abs(torques).max() <= 12.0
    assert np.diff(torques[:, 0]).max() <= 1.0 + 1e-9  # 1000 N·m/s at 1 ms
    np.testing.assert_allclose(torques[-1], [12.0, -1.0, 0.0])
    causes = [e.cause for e in supervisor.events(context)]
    assert safety.SATURATED in causes and safety.SLEW_LIMITED in causes
    # applied 1, 2, ..., 11 N·m were slew limited; 12 is the peak itself
    assert supervisor.counts(context)[safety.SLEW_LIMITED] == 11
    assert on.min() == 1.0  # a hold reads the same x: not a stuck sensor


def test_a_non_finite_command_latches_the_motors_off():
    supervisor, context, torques, on = _run(
        _Command([2.0, 0.0, 0.0], nan_after_s=0.05), np.zeros(3), 0.0
    )
    assert np.isfinite(torques).all()
    events = supervisor.events(context)
    first = next(e for e in events if e.cause == safety.NON_FINITE_COMMAND)
    assert first.time_s == pytest.approx(0.05, abs=1.5e-3)
    after = np.arange(len(on)) * 1e-3 > 0.052
    assert (on[after] == 0).all() and (torques[after] == 0).all()
    assert supervisor.tripped(context) == safety.NON_FINITE_COMMAND


def test_a_stuck_sensor_while_the_mp_should_move_latches_the_motors_off():
    supervisor, context, _, on = _run(
        _Command([1.0, 0.0, 0.0]), np.array([0.1, 0.0, 0.0]), math.radians(10.0)
    )
    assert supervisor.tripped(context) == safety.SENSOR_STUCK
    stuck = next(e for e in supervisor.events(context) if e.cause == safety.SENSOR_STUCK)
    assert stuck.time_s == pytest.approx(0.05, abs=2e-3)
    assert on[-1] == 0.0


def test_in_a_closed_loop_the_supervisor_keeps_ctc_tracking_and_the_torque_in_its_limits():
    """Explicit plant + CTC following phi 20° at 0.5 Hz for 2 s, with and without the
    supervisor between them: the same tracking to 0.05°, the torque within ±12 N·m."""
    robot = RobotParams.paper()
    trajectory = SmoothSinusoid(0, math.radians(20.0), 0.5)

    def run(supervised: bool):
        builder = DiagramBuilder()
        plant = builder.AddSystem(ExplicitRspmPlant(robot))
        controller = builder.AddSystem(DigitalController("ctc", robot))
        source = builder.AddSystem(DesiredTrajectorySource(trajectory))
        builder.Connect(plant.get_state_output_port(), controller.get_state_input_port())
        builder.Connect(source.get_desired_output_port(), controller.get_desired_input_port())
        torque = controller.get_tau_output_port()
        supervisor = None
        if supervised:
            supervisor = builder.AddSystem(Supervisor())
            builder.Connect(torque, supervisor.get_commanded_torque_input_port())
            builder.Connect(
                plant.get_state_output_port(), supervisor.get_measured_state_input_port()
            )
            builder.Connect(source.get_desired_output_port(), supervisor.get_desired_input_port())
            torque = supervisor.get_torque_output_port()
        builder.Connect(torque, plant.get_tau_input_port())
        log = builder.AddSystem(VectorLogSink(6, publish_period=1e-3))
        torques = builder.AddSystem(VectorLogSink(3, publish_period=1e-3))
        builder.Connect(plant.get_state_output_port(), log.get_input_port())
        builder.Connect(torque, torques.get_input_port())
        diagram = builder.Build()
        simulator = Simulator(diagram)
        simulator.AdvanceTo(2.0)
        context = simulator.get_context()
        t = log.FindLog(context).sample_times()
        x = log.FindLog(context).data().T[:, :3]
        error = np.degrees(np.abs(trajectory.evaluate(t)[0] - x).max())
        return error, torques.FindLog(context).data(), supervisor, context

    plain_error, _, _, _ = run(False)
    error, torques, supervisor, context = run(True)
    assert error == pytest.approx(plain_error, abs=0.05)
    assert np.abs(torques).max() <= 12.0
    assert not supervisor.tripped(context)


def _supervised_scenario(tmp_path, peak_nm: float):
    limits = tmp_path / "limits.yaml"
    limits.write_text(f"robot_limits:\n  peak_torque_nm: {peak_nm}\n  continuous_torque_nm: 0.5\n")
    scenario = load_scenario(paper_scenario_path("ideal"), "ctc")
    return scenario.replace(supervisor=SupervisorConfig(enabled=True, limits_file=str(limits)))


def test_a_scenario_with_its_supervisor_enforces_the_peak_torque_of_its_limits_file(tmp_path):
    """The ideal CTC run (explicit plant, 1.5 s) with a 0.7 N·m peak (it commands up to about
    0.9 N·m): the commanded torque passes it, the applied torque never does, the motors stay
    on; the scenario's YAML keeps the section (round trip)."""
    scenario = _supervised_scenario(tmp_path, 0.7)
    result = simulate(scenario, duration_s=1.5, plant="explicit", progress=False)
    commanded = result.signals["commanded_tau"]
    assert np.abs(commanded).max() > 0.7
    assert np.abs(result.tau).max() <= 0.7 + 1e-12
    assert (result.signals["motors_on"] == 1.0).all()
    again = scenarios_from_dict(scenario.to_dict())[0]
    assert again.supervisor == scenario.supervisor


def test_a_bad_supervisor_section_is_refused():
    with pytest.raises(ScenarioError, match=r"enabled.*'yes' is not true or false"):
        SupervisorConfig.from_dict({"enabled": "yes"}, "supervisor")
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) \['peak'\]"):
        SupervisorConfig.from_dict({"peak": 3}, "supervisor")


def test_the_plant_motor_torque_limit_holds_without_a_supervisor():
    """plant.motor_torque_limit_nm clips what reaches the plant (the motors' own limit)."""
    scenario = load_scenario(paper_scenario_path("ideal"), "ctc")
    plant = dataclasses.replace(scenario.plant, kind="explicit", motor_torque_limit_nm=0.7)
    free = simulate(scenario.replace(plant=dataclasses.replace(plant, motor_torque_limit_nm=None)),
                    duration_s=1.0, progress=False)  # fmt: skip
    limited = simulate(scenario.replace(plant=plant), duration_s=1.0, progress=False)
    assert np.abs(free.tau).max() > 0.7
    assert np.abs(limited.tau).max() <= 0.7 + 1e-12
    again = scenarios_from_dict(scenario.replace(plant=plant).to_dict())[0]
    assert again.plant.motor_torque_limit_nm == 0.7
