"""The digital controller systems and the signal systems (controllers.py, signals.py)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from rspm_drake.control.laws import LAWS, Desired, PcGains, TdeState
from rspm_drake.errors import ParameterError
from rspm_drake.model.dynamics import task_space_dynamics
from rspm_drake.model.params import RobotParams, perturbed
from rspm_drake.model.signals import DisturbanceProfile, UniformNoiseSequence
from rspm_drake.model.trajectory import SmoothSinusoid
from rspm_drake.systems.controllers import SAMPLE_LEAD_S, DigitalController
from rspm_drake.systems.explicit_plant import ExplicitRspmPlant
from rspm_drake.systems.signals import DesiredTrajectorySource, JointDisturbance, MeasurementNoise

ROBOT = RobotParams.paper()
MODEL = perturbed(ROBOT, 1.3, 1.15)
TRAJECTORY = SmoothSinusoid("phi", np.radians(20.0), 0.25, ramp_s=1.0)
MEASURED = np.concatenate([np.radians([2.0, -1.0, 0.5]), [0.1, 0.05, -0.02]])


def open_loop_diagram(kind, period_s=1e-3):
    """Controller fed by a constant measured state and the moving desired trajectory."""
    builder = DiagramBuilder()
    controller = builder.AddSystem(DigitalController(kind, MODEL, period_s=period_s))
    state = builder.AddSystem(ConstantVectorSource(MEASURED))
    desired = builder.AddSystem(DesiredTrajectorySource(TRAJECTORY))
    builder.Connect(state.get_output_port(), controller.get_state_input_port())
    builder.Connect(desired.get_desired_output_port(), controller.get_desired_input_port())
    return builder.Build(), controller


@pytest.mark.parametrize("kind", ["ctc", "smc", "smc_tde", "pc"])
def test_digital_controller_holds_its_output_between_ticks(kind):
    period = 2e-3
    diagram, controller = open_loop_diagram(kind, period)
    simulator = Simulator(diagram)
    simulator.Initialize()
    context = simulator.get_context()
    sub = controller.GetMyContextFromRoot(context)
    law = LAWS[kind]
    internal = law.initial_state()
    for tick in range(4):
        # Ticks at 0 and k T - SAMPLE_LEAD_S; the value held until the next tick is the law
        # at the tick's inputs.
        t_tick = tick * period
        t_sample = max(0.0, t_tick - SAMPLE_LEAD_S)
        expected, internal = law(
            MODEL,
            controller.gains,
            MEASURED[:3],
            MEASURED[3:],
            Desired.from_vector(TRAJECTORY.desired_vector(t_sample)),
            internal,
            period,
        )
        held = []
        for fraction in (0.01, 0.4, 0.93):
            simulator.AdvanceTo(t_tick + fraction * period)
            held.append(controller.get_tau_output_port().Eval(sub).copy())
        for value in held:
            assert_array_equal(value, held[0])
        assert_allclose(held[0], expected, rtol=1e-12, atol=1e-14)
    # The desired input moved during the hold: the held torque did not follow it.
    desired_now = controller.get_desired_input_port().Eval(sub)
    assert not np.allclose(desired_now, TRAJECTORY.desired_vector(3 * period))


def closed_loop(kind, model=MODEL):
    builder = DiagramBuilder()
    plant = builder.AddSystem(ExplicitRspmPlant(ROBOT))
    controller = builder.AddSystem(DigitalController(kind, model))
    desired = builder.AddSystem(DesiredTrajectorySource(TRAJECTORY))
    builder.Connect(plant.get_state_output_port(), controller.get_state_input_port())
    builder.Connect(desired.get_desired_output_port(), controller.get_desired_input_port())
    builder.Connect(controller.get_tau_output_port(), plant.get_tau_input_port())
    return builder.Build(), plant, controller


@pytest.mark.parametrize("kind", ["smc_tde", "pc"])
def test_internal_state_is_discrete_state_so_a_reset_reruns_identically(kind):
    diagram, plant, controller = closed_loop(kind)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    runs = []
    for _ in range(2):
        context.SetTimeStateAndParametersFrom(diagram.CreateDefaultContext())
        simulator.get_mutable_integrator().Reset()  # forget its step-size history too
        simulator.Initialize()
        simulator.AdvanceTo(0.3)
        sub = controller.GetMyContextFromRoot(context)
        internal = controller.get_internal_state_output_port().Eval(sub).copy()
        state = plant.get_state_output_port().Eval(plant.GetMyContextFromRoot(context)).copy()
        runs.append((internal, state))
    assert np.any(runs[0][0] != 0.0)  # the internal state did evolve
    assert_array_equal(runs[0][0], runs[1][0])
    assert_array_equal(runs[0][1], runs[1][1])


def test_tde_internal_state_keeps_the_last_torque_rate_and_orientation():
    diagram, plant, controller = closed_loop("smc_tde")
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.0505)  # between the ticks at 50 ms and 51 ms
    context = simulator.get_context()
    sub = controller.GetMyContextFromRoot(context)
    layout = controller.internal_state_layout()
    internal = layout.unpack(controller.get_internal_state_output_port().Eval(sub))
    tau = controller.get_tau_output_port().Eval(sub)
    assert_array_equal(internal.tau_prev, tau)
    assert internal.started == 1.0
    # x, xdot recorded at the tick: the plant has moved on since, by about 0.5 ms of motion.
    state = plant.get_state_output_port().Eval(plant.GetMyContextFromRoot(context))
    assert np.all(np.abs(internal.x_prev - state[:3]) < 1e-3 * (np.abs(state[3:]) + 1e-3))
    assert np.all(np.abs(internal.xdot_prev - state[3:]) < 0.1)
    # Ĥ of the tick's x, kept for the next tick
    h_hat = task_space_dynamics(MODEL, internal.x_prev, internal.xdot_prev)[0]
    assert_allclose(internal.H_prev, h_hat, rtol=1e-12)
    assert len(controller.internal_state_names()) == layout.size


def test_pc_etahat_integrates_the_adaptation_law_once_per_tick():
    # Constant inputs make h constant: after N ticks etâ = N T 2 G_a h exactly (Eq. (54),
    # forward Euler), whatever the number of plant steps in between.
    desired_vector = np.concatenate([MEASURED[:3] + 0.01, MEASURED[3:] - 0.02, np.zeros(3)])
    builder = DiagramBuilder()
    controller = builder.AddSystem(DigitalController("pc", MODEL, period_s=1e-3))
    state = builder.AddSystem(ConstantVectorSource(MEASURED))
    desired = builder.AddSystem(ConstantVectorSource(desired_vector))
    builder.Connect(state.get_output_port(), controller.get_state_input_port())
    builder.Connect(desired.get_output_port(), controller.get_desired_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(24.5e-3)  # ticks at 0, 1, ..., 24 ms
    sub = controller.GetMyContextFromRoot(simulator.get_context())
    z_bar = (MEASURED[3:] - desired_vector[3:6]) + 10.0 * (MEASURED[:3] - desired_vector[:3])
    h = z_bar  # P = I
    assert_allclose(
        controller.get_internal_state_output_port().Eval(sub),
        25 * 1e-3 * 2.0 * 300.0 * h,
        rtol=1e-12,
    )


def test_set_internal_state_takes_the_laws_record_or_its_flat_vector():
    controller = DigitalController("smc_tde", MODEL)
    context = controller.CreateDefaultContext()
    slots = np.arange(19.0)
    record = TdeState(slots[0:3], slots[3:6], slots[6:9], 1.0, slots[10:19].reshape(3, 3))
    controller.set_internal_state(context, record)
    expected = slots.copy()
    expected[9] = 1.0  # the documented order: tau, xdot, x, started, Ĥ by rows
    assert_array_equal(controller.get_internal_state_output_port().Eval(context), expected)
    controller.set_internal_state(context, 2.0 * expected)
    assert_array_equal(controller.get_internal_state_output_port().Eval(context), 2.0 * expected)
    with pytest.raises(ParameterError, match="expected \\(19,\\)"):
        controller.set_internal_state(context, np.zeros(18))
    stateless = DigitalController("ctc", MODEL)
    with pytest.raises(ParameterError, match="no internal state"):
        stateless.set_internal_state(stateless.CreateDefaultContext(), np.zeros(0))


def test_controller_rejects_wrong_gains_type_and_period():
    with pytest.raises(ParameterError, match="expected CtcGains"):
        DigitalController("ctc", MODEL, gains=PcGains())
    with pytest.raises(ParameterError, match="period"):
        DigitalController("pc", MODEL, period_s=0.0)
    with pytest.raises(ParameterError, match="controller kind"):
        DigitalController("pid", MODEL)


# -- signals -----------------------------------------------------------------------------
def test_noise_is_reproducible_by_seed_bounded_and_uniform():
    amplitude = np.array([1e-4, 2e-4, 3e-4, 1e-3, 2e-3, 3e-3])
    a = UniformNoiseSequence(amplitude, seed=7)
    b = UniformNoiseSequence(amplitude, seed=7)
    c = UniformNoiseSequence(amplitude, seed=8)
    indices = [0, 1, 4095, 4096, 10_000, 3]
    samples_a = np.array([a.sample(k) for k in indices])
    samples_b = np.array([b.sample(k) for k in reversed(indices)])[::-1]
    assert_array_equal(samples_a, samples_b)  # order of evaluation does not matter
    assert not np.allclose(samples_a, np.array([c.sample(k) for k in indices]))
    many = np.array([a.sample(k) for k in range(20_000)]) / amplitude
    assert np.all(np.abs(many) <= 1.0)
    # Uniform on [-1, 1]: mean 0 (std 1/sqrt(3 n)), variance 1/3, extremes near +-1.
    assert_allclose(many.mean(axis=0), 0.0, atol=5 / np.sqrt(3 * 20_000))
    assert_allclose(many.var(axis=0), 1 / 3, rtol=0.03)
    assert np.all(many.max(axis=0) > 0.999) and np.all(many.min(axis=0) < -0.999)


def test_measurement_noise_system_holds_each_sample_for_one_period():
    amplitude = np.full(6, 1e-3)
    noise = MeasurementNoise(amplitude, seed=3, period_s=1e-3)
    context = noise.CreateDefaultContext()
    noise.get_state_input_port().FixValue(context, MEASURED)
    values = {}
    for t in (0.0, 0.0004, 0.00099, 0.001, 0.0015, 0.002):
        context.SetTime(t)
        values[t] = noise.get_measured_state_output_port().Eval(context) - MEASURED
    assert_array_equal(values[0.0], values[0.0004])
    assert_array_equal(values[0.0], values[0.00099])
    assert_array_equal(values[0.001], values[0.0015])
    assert not np.allclose(values[0.001], values[0.0])
    assert not np.allclose(values[0.002], values[0.001])
    assert_allclose(values[0.001], UniformNoiseSequence(amplitude, 3).sample(1), rtol=1e-9)


def test_disturbance_profile_peaks_at_its_pulse_times():
    profile = DisturbanceProfile()
    for joint, times in enumerate(profile.pulse_times_s):
        for t_pulse in times:
            d = profile.evaluate(t_pulse)
            sine = 0.6 * np.sin(2 * np.pi * 0.5 * t_pulse + 2 * np.pi * joint / 3)
            assert_allclose(d[joint], sine + 2.0, rtol=1e-12)
            # Width 0.2 s: no pulse 0.1 s + 1 ms away.
            outside = profile.evaluate(t_pulse + 0.101)[joint]
            sine_out = 0.6 * np.sin(2 * np.pi * 0.5 * (t_pulse + 0.101) + 2 * np.pi * joint / 3)
            assert_allclose(outside, sine_out, rtol=1e-12)
    t = np.linspace(0, 12, 1201)
    assert_allclose(profile.evaluate(t)[5], profile.evaluate(t[5]), rtol=1e-14)
    with pytest.raises(ParameterError, match="pulse_times_s"):
        DisturbanceProfile(pulse_times_s=((1.0,), (2.0,)))


def test_joint_disturbance_system_outputs_the_profile():
    profile = DisturbanceProfile()
    system = JointDisturbance(profile)
    context = system.CreateDefaultContext()
    context.SetTime(4.55)
    assert_allclose(
        system.get_joint_disturbance_output_port().Eval(context), profile.evaluate(4.55)
    )
