"""The registry of the laws: each entry's acceleration, adaptation, linear feedback and
internal-state layout agree with the law's own tick, and what the analysis predicts from the
feedback agrees with the classical closed-loop polynomials."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from rspm_drake.analysis import predictions, setups
from rspm_drake.control.laws import (
    LAWS,
    PC_STATE,
    TDE_STATE,
    CtcGains,
    Desired,
    PcGains,
    SmcGains,
    SmcTdeGains,
    StateLayout,
    TdeState,
    model_terms,
    outside_boundary_layer,
)
from rspm_drake.control.state import motor_field
from rspm_drake.errors import ParameterError
from rspm_drake.model.params import RobotParams, perturbed
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path

MODEL = perturbed(RobotParams.paper(), 1.3, 1.15)
PERIOD = 1e-3
# symmetric, positive definite and not diagonal: the feedback must not assume decoupling
COUPLED = np.array([[3.0, 0.4, -0.2], [0.4, 2.0, 0.3], [-0.2, 0.3, 2.5]])

# (kind, gains) with a static linear feedback at zero error
LINEAR_CASES = [
    ("ctc", CtcGains()),
    ("ctc", CtcGains(kp=[100.0, 150.0, 200.0], kd=60.0 * COUPLED)),
    ("smc", SmcGains()),
    ("smc", SmcGains(surface=COUPLED, switching=[40.0, 60.0, 80.0], boundary_layer=0.05)),
    ("pc", PcGains()),
    ("pc", PcGains(kp=70.0 * COUPLED, backstepping=[8.0, 10.0, 12.0], adaptation=COUPLED)),
]


def random_point(seed: int, error_scale: float):
    """A measured state in the workspace and a desired state ``error_scale`` away from it."""
    rng = np.random.default_rng(seed)
    x = np.radians(rng.uniform(-10.0, 10.0, 3))
    xdot = rng.uniform(-0.5, 0.5, 3)
    e, edot = error_scale * rng.uniform(-1.0, 1.0, (2, 3))
    return x, xdot, Desired(x + e, xdot + edot, rng.uniform(-1.0, 1.0, 3))


def central_jacobian(function, point: np.ndarray, step: float) -> np.ndarray:
    columns = []
    for i in range(point.size):
        dp = np.zeros_like(point)
        dp[i] = step
        columns.append((function(point + dp) - function(point - dp)) / (2.0 * step))
    return np.column_stack(columns)


# -- acceleration and adaptation against the tick -------------------------------------------------
@pytest.mark.parametrize(
    ("kind", "gains"),
    [(kind, LAWS[kind].gains_type()) for kind in LAWS] + [("pc", PcGains(variant="literal"))],
)
def test_acceleration_through_eq_36_is_the_ticks_torque(kind, gains):
    """Ĥ a + Ĉ xdot + Ĝ with the registry's a is the tick's torque (SMC + TDE: its first
    tick, before the delayed estimate exists); the tick's new etâ is the Euler step of the
    registry's adaptation rate."""
    law = LAWS[kind]
    rng = np.random.default_rng(3)
    for seed in range(5):
        x, xdot, desired = random_point(seed, 0.05)
        state = rng.uniform(-1.0, 1.0, law.layout.size) if law.adaptation else law.initial_state()
        tau, new_state = law(MODEL, gains, x, xdot, desired, state, PERIOD)
        terms = model_terms(MODEL, x, xdot)
        a = law.acceleration(gains, x, xdot, desired, state)
        assert_allclose(terms.H @ a + terms.C_xdot + terms.G, tau, rtol=1e-12, atol=1e-12)
        if law.adaptation is not None:
            rate = law.adaptation(gains, x, xdot, desired, state)
            assert_array_equal(new_state, state + PERIOD * rate)


@pytest.mark.parametrize(("kind", "gains"), LINEAR_CASES)
def test_linear_feedback_is_the_jacobian_of_the_ticks_torque_divided_by_h_hat(kind, gains):
    """At a random state inside SMC's boundary layer: ∂tau/∂(x_d, xdot_d) = Ĥ [K_e, K_edot]
    (moving the desired state leaves Ĥ, Ĉ xdot, Ĝ alone), ∂tau/∂etâ = Ĥ K_etâ and
    ∂etâ_{k+1}/∂ξ = T R, by central differences of the tick itself."""
    law = LAWS[kind]
    feedback = law.linear_feedback(gains)
    x, xdot, desired = random_point(11, 1e-3)
    state = np.random.default_rng(12).uniform(-1.0, 1.0, law.layout.size)
    if isinstance(gains, SmcGains):  # inside the layer: every |sigma_i| < phi_b
        sigma = gains.surface @ (desired.x - x) + (desired.xdot - xdot)
        assert np.abs(sigma).max() < 0.5 * gains.boundary_layer
    h_hat = model_terms(MODEL, x, xdot).H

    def tick(xi):  # ξ = (e, edot, etâ) moved through the desired state and the estimate
        moved = Desired(desired.x + xi[0:3], desired.xdot + xi[3:6], desired.xddot)
        tau, new_state = law(MODEL, gains, x, xdot, moved, state + xi[6:], PERIOD)
        return np.concatenate([np.linalg.solve(h_hat, tau), new_state])

    jacobian = central_jacobian(tick, np.zeros(6 + law.layout.size), 1e-6)
    scale = np.abs(feedback.K).max()
    assert_allclose(jacobian[:3], feedback.K, rtol=0.0, atol=1e-7 * scale)
    if feedback.R is None:
        assert law.adaptation is None
    else:
        rate = (jacobian[3:] - np.hstack([np.zeros((3, 6)), np.eye(3)])) / PERIOD
        assert_allclose(rate, feedback.R, rtol=0.0, atol=1e-6 * np.abs(feedback.R).max())


def test_outside_the_boundary_layer_the_feedback_is_that_of_the_layer_free_gains():
    """Where every |sigma_i| > phi_b the sat is constant: the Jacobian of SMC's acceleration
    there is the zero-error feedback of ``outside_boundary_layer``, not the layer's."""
    gains = SmcGains(surface=[1.0, 2.0, 0.5], switching=[40.0, 60.0, 80.0])
    law = LAWS["smc"]
    x, xdot, _ = random_point(5, 0.0)
    desired = Desired(x, xdot + np.array([0.5, -0.6, 0.7]), np.zeros(3))  # sigma = ±0.5+

    def acceleration(xi):
        moved = Desired(desired.x + xi[0:3], desired.xdot + xi[3:6], desired.xddot)
        return law.acceleration(gains, x, xdot, moved, law.initial_state())

    jacobian = central_jacobian(acceleration, np.zeros(6), 1e-6)
    outside = law.acceleration_feedback(outside_boundary_layer(gains)).K
    assert_allclose(jacobian, outside, rtol=0.0, atol=1e-6)
    assert np.abs(law.linear_feedback(gains).K - outside).max() > 100.0  # the layer differs


def test_tde_u_has_the_smc_feedback_but_the_loop_has_no_static_feedback():
    gains = SmcTdeGains()
    assert_array_equal(
        LAWS["smc_tde"].acceleration_feedback(gains).K, LAWS["smc"].linear_feedback(gains).K
    )
    with pytest.raises(ParameterError, match="delay law"):
        LAWS["smc_tde"].linear_feedback(gains)
    with pytest.raises(ParameterError, match="literal PC"):
        LAWS["pc"].linear_feedback(PcGains(variant="literal"))


def test_setups_law_feedback_is_the_registry_entry():
    for name in ("ctc", "smc", "pc"):
        setup = setups.paper_controller(name)
        k, rate = setups.law_feedback(setup)
        expected = LAWS[setup.kind].linear_feedback(setup.gains)
        assert_array_equal(k, expected.K)
        assert (rate is None) == (expected.R is None)


def test_held_model_tde_acceleration_is_the_torque_law_divided_by_a_constant_h_hat():
    """With Ĥ constant and tau(t-L) = Ĥ a_{k-1} + Ĉ xdot + Ĝ, the tick's torque is
    Ĥ a_k + Ĉ xdot + Ĝ with a_k = the registry's delayed_acceleration."""
    law, gains = LAWS["smc_tde"], SmcTdeGains()
    x, xdot, desired = random_point(8, 0.02)
    terms = model_terms(MODEL, x, xdot)
    a_prev = np.array([0.4, -1.2, 0.8])
    xdot_prev = xdot - np.array([2e-4, 1e-4, -3e-4])
    tau_prev = terms.H @ a_prev + terms.C_xdot + terms.G
    state = TDE_STATE.pack(TdeState(tau_prev, xdot_prev, x, 1.0, terms.H))
    tau, _ = law(MODEL, gains, x, xdot, desired, state, PERIOD)
    u = law.acceleration(gains, x, xdot, desired, state)
    a = law.delayed_acceleration(u, a_prev, xdot, xdot_prev, PERIOD)
    assert_allclose(terms.H @ a + terms.C_xdot + terms.G, tau, rtol=1e-9, atol=1e-9)


# -- internal-state layouts -----------------------------------------------------------------------
def test_tde_layout_packs_and_unpacks_round_trip_in_the_documented_order():
    rng = np.random.default_rng(2)
    vector = rng.normal(size=TDE_STATE.size)
    record = TDE_STATE.unpack(vector)
    assert_array_equal(TDE_STATE.pack(record), vector)
    assert record.started == vector[9]
    assert_array_equal(record.H_prev, vector[10:19].reshape(3, 3))  # by rows
    assert TDE_STATE.slice("x_prev") == slice(6, 9)
    assert_array_equal(vector[TDE_STATE.slice("tau_prev")], record.tau_prev)
    assert_array_equal(TDE_STATE.indices("started"), [9])
    assert len(TDE_STATE.labels) == TDE_STATE.size == 19
    assert TDE_STATE.labels[6:10] == ("x_prev_phi", "x_prev_theta", "x_prev_psi", "started")
    again = TDE_STATE.unpack(TDE_STATE.pack(record))
    for name in TDE_STATE.names:
        assert_array_equal(getattr(again, name), getattr(record, name))


def test_tick_writes_each_named_field():
    law = LAWS["smc_tde"]
    x, xdot, desired = random_point(4, 0.02)
    tau, new_state = law(MODEL, law.gains_type(), x, xdot, desired, law.initial_state(), PERIOD)
    kept = law.layout.unpack(new_state)
    assert_array_equal(kept.tau_prev, tau)
    assert_array_equal(kept.xdot_prev, xdot)
    assert_array_equal(kept.x_prev, x)
    assert kept.started == 1.0
    assert_array_equal(kept.H_prev, model_terms(MODEL, x, xdot).H)
    assert PC_STATE.names == ("eta_hat",) and PC_STATE.size == 3
    assert LAWS["ctc"].layout.size == 0 and LAWS["ctc"].layout.pack(()).size == 0


def test_layout_rejects_wrong_sizes_and_unknown_fields():
    with pytest.raises(ParameterError, match="expected \\(19,\\)"):
        TDE_STATE.unpack(np.zeros(18))
    with pytest.raises(ParameterError, match="x_prev"):
        TDE_STATE.pack(TdeState(np.zeros(3), np.zeros(3), np.zeros(2), 1.0, np.eye(3)))
    with pytest.raises(ParameterError, match="not valid"):
        TDE_STATE.slice("x_previous")
    with pytest.raises(ParameterError, match="TdeState"):
        StateLayout(TdeState, (motor_field("tau_prev"),))


# -- what the analysis predicts from the feedback --------------------------------------------
def _axis_poles(gains, kind: str, axis: int) -> np.ndarray:
    feedback = LAWS[kind].acceleration_feedback(gains)
    matrix = predictions.exact_model_error_matrix(feedback)
    return np.sort_complex(np.linalg.eigvals(predictions.axis_block(matrix, axis)))


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_exact_model_poles_are_the_roots_of_the_classical_polynomials(axis):
    """Diagonal, axis-dependent gains: CTC s² + Kd s + Kp; SMC in its layer
    s² + (Kd + γ/φ) s + (Kp + γA/φ), outside it s² + Kd s + Kp; PC (proof)
    s³ + (Kd + P) s² + (Kp + P B + 2 G_a P) s + 2 G_a P B, P = Υ / (2B)."""
    kp, kd = np.array([90.0, 150.0, 225.0]), np.array([40.0, 60.0, 225.0])
    switching, surface, layer = np.array([30.0, 45.0, 60.0]), np.array([1.0, 2.0, 0.5]), 0.2
    b, ga, upsilon = np.array([6.0, 8.0, 10.0]), np.array([100.0, 200.0, 300.0]), 20.0
    p = upsilon / (2.0 * b)
    i = axis

    def roots(*coefficients):
        return np.sort_complex(np.roots(coefficients))

    cases = [
        ("ctc", CtcGains(kp=kp, kd=kd), roots(1.0, kd[i], kp[i])),
        (
            "smc",
            SmcGains(kp=kp, kd=kd, surface=surface, switching=switching, boundary_layer=layer),
            roots(1.0, kd[i] + switching[i] / layer, kp[i] + switching[i] * surface[i] / layer),
        ),
        (
            "smc",
            outside_boundary_layer(SmcGains(kp=kp, kd=kd, switching=switching)),
            roots(1.0, kd[i], kp[i]),
        ),
        (
            "pc",
            PcGains(kp=kp, kd=kd, backstepping=b, adaptation=ga, upsilon=upsilon),
            roots(
                1.0,
                kd[i] + p[i],
                kp[i] + p[i] * b[i] + 2 * ga[i] * p[i],
                2 * ga[i] * p[i] * b[i],
            ),
        ),
    ]
    for kind, gains, expected in cases:
        assert_allclose(_axis_poles(gains, kind, axis), expected, rtol=1e-9)


def test_error_dynamics_poles_of_the_shipped_scenarios():
    for name in ("ctc", "smc", "smc_tde", "pc"):
        scenario = setups.paper_scenario("ideal", name)
        poles = predictions.error_dynamics_poles(scenario)
        gains = scenario.gains()
        expected = _axis_poles(gains, LAWS[name].kind, 0)
        assert_allclose(np.sort_complex(poles["poles"]), expected, rtol=1e-12)
        assert np.all(poles["poles"].real < 0.0)
        assert ("poles_outside_layer" in poles) == isinstance(gains, SmcGains)
    with pytest.raises(ParameterError, match="literal"):
        predictions.error_dynamics_poles(setups.paper_scenario("ideal", "pc_literal"))


def test_axis_block_refuses_coupled_gains():
    feedback = LAWS["ctc"].linear_feedback(CtcGains(kd=60.0 * COUPLED))
    with pytest.raises(ParameterError, match="coupled"):
        predictions.axis_block(predictions.exact_model_error_matrix(feedback))


@pytest.mark.parametrize("lam", [0.0, 0.3, -0.28 + 0.57j, 0.9])
def test_sampled_tde_matrix_is_the_scalar_modal_model_for_isotropic_gains(lam):
    """K = [kp I, kd I], Λ = lam I: the 9-state map has the spectrum of the scalar model
    x+ = x + T v + T²/2 w, v+ = v + T w, w = lam w_prev + (1 - lam)(-kd v - kp x)."""
    kp, kd, period = 475.0, 475.0, 1e-3
    r = 1.0 - lam
    scalar = np.array([[1.0, period, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]], dtype=complex)
    scalar += np.outer([period**2 / 2, period, 1.0], [-r * kp, -r * kd, 1.0 - r])
    feedback = np.hstack([kp * np.eye(3), kd * np.eye(3)])
    matrix = predictions.sampled_tde_matrix(lam, feedback, period)
    one_axis = np.poly(scalar)  # the characteristic polynomials: three decoupled copies
    assert_allclose(np.poly(matrix), np.polymul(np.polymul(one_axis, one_axis), one_axis),
                    rtol=0.0, atol=1e-12)  # fmt: skip
    # a full mismatch matrix with these modes has the largest of their radii
    modes = np.array([lam, 0.1, -0.2])
    radius = max(
        np.abs(np.linalg.eigvals(predictions.sampled_tde_matrix(m, feedback, period))).max()
        for m in modes
    )
    full = predictions.sampled_tde_matrix(np.diag(modes), feedback, period)
    assert_allclose(np.abs(np.linalg.eigvals(full)).max(), radius, rtol=1e-9)


def test_tde_spectral_radius_grows_past_one_for_the_upper_bound_mismatch_in_the_layer():
    scenario = setups.paper_scenario("upper_bound", "smc_tde")
    modes = predictions.model_mismatch(scenario).tde_eigs
    inside = [predictions.tde_spectral_radius(lam, scenario) for lam in modes]
    outside = [predictions.tde_spectral_radius(lam, scenario, outside_layer=True) for lam in modes]
    assert max(inside) > 1.0 > max(outside)
    # exact inertia: the slow continuous pole p sampled, e^{pT}, up to the hold's O(T²) shift
    exact = predictions.tde_spectral_radius(0.0, scenario)
    poles = predictions.error_dynamics_poles(scenario)["poles"]
    assert_allclose(exact, np.exp(poles.real.max() * scenario.controller.period_s), rtol=1e-8)
    with pytest.raises(ParameterError, match="boundary layer"):
        predictions.scenario_feedback(setups.paper_scenario("ideal", "ctc"), outside_layer=True)


def test_pc_stiffness_margin_is_where_the_eigenvalues_cross_the_axis():
    """The per-axis loop M ë = -M̂ (K ξ) + k e (k the over-predicted stiffness) is Hurwitz
    just below k_max and not just above it: Routh against eigenvalues of the same matrix."""
    scenario = load_scenario(paper_scenario_path("ankle_case1"), "pc_lpm")
    margin = predictions.pc_stiffness_margin(scenario)
    block = predictions.axis_block(
        predictions.exact_model_error_matrix(predictions.scenario_feedback(scenario))
    )
    assert_allclose(np.poly(block)[1:], [margin["a"], margin["b"], margin["c"]], rtol=1e-12)
    k_max = np.degrees(margin["k_max_nm_per_deg"])  # N·m/rad
    assert k_max > 0.0

    def abscissa(k):
        loop = block.copy()
        loop[1] = margin["m_model"] / margin["m_plant"] * block[1]
        loop[1, 0] += k / margin["m_plant"]
        return np.linalg.eigvals(loop).real.max()

    assert abscissa(k_max * (1.0 - 1e-6)) < 0.0 < abscissa(k_max * (1.0 + 1e-6))


def test_gains_replaced_outside_the_layer_keep_the_law_type():
    gains = SmcTdeGains(boundary_layer=0.05)
    outside = outside_boundary_layer(gains)
    assert type(outside) is SmcTdeGains
    assert_array_equal(outside.switching, np.zeros((3, 3)))
    for name in ("kp", "kd", "surface", "boundary_layer"):
        assert_array_equal(getattr(outside, name), getattr(gains, name))
