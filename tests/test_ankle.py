"""Ankle resistance with hysteresis, the LPM, and the observer of Eq. (60)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder, ConstantVectorSource, VectorLogSink

from rspm_drake.errors import ParameterError
from rspm_drake.model import ankle as ank
from rspm_drake.model.dynamics import dynamics_terms
from rspm_drake.systems.ankle import AnkleResistance, ResistanceCompensator
from rspm_drake.systems.explicit_plant import ExplicitRspmPlant


def hysteresis_cycle(ankle, amplitude_deg=20.0, frequency_hz=0.25, cycles=3, steps=40_000):
    """theta_a(t) = A sin(2 pi f t); Bouc-Wen integrated by RK4; returns the last cycle."""
    t = np.linspace(0.0, cycles / frequency_hz, cycles * steps + 1)
    dt = t[1] - t[0]
    w = 2 * np.pi * frequency_hz
    theta = amplitude_deg * np.sin(w * t)
    theta_dot = amplitude_deg * w * np.cos(w * t)
    z = np.zeros_like(t)
    for k in range(len(t) - 1):
        rate = lambda zz, td: ank.bouc_wen_rate(zz, td, ankle)  # noqa: E731
        mid = 0.5 * (theta_dot[k] + theta_dot[k + 1])
        k1 = rate(z[k], theta_dot[k])
        k2 = rate(z[k] + 0.5 * dt * k1, mid)
        k3 = rate(z[k] + 0.5 * dt * k2, mid)
        k4 = rate(z[k] + dt * k3, theta_dot[k + 1])
        z[k + 1] = z[k] + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    force = np.array(
        [
            ank.resistance_moment(np.radians([th, 0, 0]), np.radians([td, 0, 0]), zz, ankle)[0]
            for th, td, zz in zip(theta, theta_dot, z, strict=True)
        ]
    )
    last = slice(-steps - 1, None)
    previous = slice(-2 * steps - 1, -steps)
    return theta[last], force[last], force[previous], z


def test_hysteresis_loop_closes_dissipates_and_z_stays_bounded():
    ankle = ank.AnkleParams()
    theta, force, force_previous, z = hysteresis_cycle(ankle)
    work = np.trapezoid(force, theta)  # robot's work over one cycle, N·m·deg
    assert work > 0.0  # the loop is run clockwise in (theta, F): the ankle dissipates
    assert np.abs(force - force_previous).max() < 1e-6  # a closed, periodic loop
    assert np.abs(z).max() <= 1.0 + 1e-9
    # Without damping the loop area is the hysteresis alone, 4 k_h (1 - O(theta_y / A)) per deg.
    undamped = ank.AnkleParams(damping_nms_per_deg=0.0)
    theta_u, force_u, _, _ = hysteresis_cycle(undamped)
    area = np.trapezoid(force_u, theta_u)
    assert 0.5 * (4 * 0.6 * 20) < area < 4 * 0.6 * 20


def test_elastic_part_equals_the_case_1_lpm():
    ankle = ank.AnkleParams(damping_nms_per_deg=0.0, hysteresis_nm=0.0)
    lpm = ank.TABLE_V_CASES[1]
    for theta_deg in np.linspace(-25.0, 25.0, 51):
        if theta_deg == 0.0:
            continue
        x = np.radians([theta_deg, 0.0, 0.0])
        actual = ank.resistance_moment(x, np.zeros(3), 0.0, ankle)[0]
        assert actual == pytest.approx(ank.lpm_moment(x, lpm)[0], rel=1e-12)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("k_dorsi_nm_per_deg", -0.1, "k_dorsi_nm_per_deg"),
        ("bouc_wen_beta", 1.5, r"bouc_wen_beta.*\[0, 1\]"),
        ("yield_angle_deg", 0.0, "yield_angle_deg"),
        ("hysteresis_nm", float("nan"), "hysteresis_nm"),
    ],
)
def test_bad_ankle_parameters_are_named(field, value, message):
    with pytest.raises(ParameterError, match=message):
        ank.AnkleParams(**{field: value})
    with pytest.raises(ParameterError, match="k_plantar"):
        ank.LinearPredictiveModel(1.0, 0.04, -0.3)


class _HoldHome(LeafSystem):
    """A plain PD + gravity controller for the tests (not one of the paper's)."""

    def __init__(self, params):
        super().__init__()
        self.params = params
        self.DeclareVectorInputPort("state", 6)
        self.DeclareVectorOutputPort("tau", 3, self._calc)

    def _calc(self, context, output):
        s = self.get_input_port(0).Eval(context)
        terms = dynamics_terms(self.params, s[:3], s[3:])
        output.SetFromVector(terms.G + terms.H @ (-100.0 * s[:3] - 20.0 * s[3:]))


def test_observer_converges_to_a_constant_torque_at_the_rate_k_predicts(paper):
    """xi_e-dot = K (tau_e - xi_e) (Eq. (65)): a first-order response with time constant 1/K."""
    gain = 50.0
    disturbance = np.array([0.3, -0.2, 0.1])
    builder = DiagramBuilder()
    plant = builder.AddSystem(ExplicitRspmPlant(paper))
    pd = builder.AddSystem(_HoldHome(paper))
    zero_lpm = ank.LinearPredictiveModel(0.0, 0.0, 0.0)
    observer = builder.AddSystem(ResistanceCompensator(paper, zero_lpm, "rlpm", gain, 1e-3))
    adder = builder.AddSystem(Adder(2, 3))
    d = builder.AddSystem(ConstantVectorSource(disturbance))
    builder.Connect(plant.get_state_output_port(), pd.get_input_port(0))
    builder.Connect(plant.get_state_output_port(), observer.get_state_input_port())
    builder.Connect(pd.get_output_port(0), observer.get_tau_controller_input_port())
    builder.Connect(pd.get_output_port(0), adder.get_input_port(0))
    builder.Connect(observer.get_tau_output_port(), adder.get_input_port(1))
    builder.Connect(adder.get_output_port(), plant.get_tau_input_port())
    builder.Connect(d.get_output_port(), plant.get_joint_disturbance_input_port())
    log = builder.AddSystem(VectorLogSink(3, publish_period=1e-3))
    builder.Connect(observer.get_xi_output_port(), log.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.5)
    data = log.FindLog(simulator.get_context())
    t, xi = data.sample_times(), data.data()
    expected = disturbance[:, None] * (1.0 - np.exp(-gain * t))
    assert np.abs(xi - expected).max() < 0.03 * np.abs(disturbance).max()
    assert_allclose(xi[:, np.searchsorted(t, 6.0 / gain)], disturbance, rtol=0.01)
    # ... and the compensation cancels it: the PD brings the robot back home.
    state = plant.get_state_output_port().Eval(plant.GetMyContextFromRoot(simulator.get_context()))
    assert np.abs(state[:3]).max() < np.radians(0.05)


def test_ankle_resistance_system_matches_the_numpy_model(paper):
    ankle = ank.AnkleParams()
    system = AnkleResistance(ankle)
    context = system.CreateDefaultContext()
    x, xdot = np.radians([12.0, -3.0, 5.0]), np.radians([30.0, 4.0, -2.0])
    system.get_state_input_port().FixValue(context, np.concatenate([x, xdot]))
    context.get_mutable_continuous_state_vector()[0] = 0.4
    expected = ank.resistance_moment(x, xdot, 0.4, ankle)
    assert_allclose(system.get_resistance_output_port().Eval(context), expected)
    assert_allclose(system.get_platform_moment_output_port().Eval(context), -expected)
    derivatives = system.AllocateTimeDerivatives()
    system.CalcTimeDerivatives(context, derivatives)
    assert derivatives.CopyToVector()[0] == pytest.approx(ank.bouc_wen_rate(0.4, 30.0, ankle))
