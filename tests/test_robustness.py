"""Certified robustness: known answers, infeasibility, re-checks, bound vs simulation."""

import dataclasses

import cvxpy as cp
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import minimize_scalar

from rspm_drake.analysis import (
    cqlf,
    ellipsoid,
    error_model,
    error_simulation,
    model_validation,
    sdp,
    setups,
)
from rspm_drake.control import laws as control_laws
from rspm_drake.errors import ParameterError
from rspm_drake.model.params import RobotParams
from rspm_drake.simulation.scenario import PAPER_SCENARIOS, load_scenario_file, paper_scenario_path

CTC = setups.paper_controller("ctc")  # the shipped CTC: Kp = Kd = K I (Table III)
K = float(CTC.gains.kp[0, 0])
assert np.array_equal(CTC.gains.kp, K * np.eye(3)) and np.array_equal(CTC.gains.kd, K * np.eye(3))
RADIUS_TOLERANCE = 1e-3  # bisection stops when failed - certified <= this x certified


def _double_integrators(r: float) -> error_model.ErrorFamily:
    """Decoupled double integrators under CTC with Δ = λ I, λ in [1 - r, 1 + r]."""
    lam = np.array([1.0 - r, 1.0 + r]) if r > 0 else np.array([1.0])
    return error_model.error_family("ctc", lam[:, None, None] * np.eye(3))


def _analytic_radius(k: float) -> float:
    """Largest r with a common quadratic Lyapunov function for A(1 - r), A(1 + r):
    Shorten-Narendra (a 2 x 2 pair has one iff A1 A2 has no negative real eigenvalue) gives
    k λ1 λ2 = (√λ1 - √λ2)², i.e. k q² + 2q - 2 = 0 with q = √(1 - r²)."""
    q = (-1.0 + np.sqrt(1.0 + 2.0 * k)) / k
    return float(np.sqrt(1.0 - q * q))


def _analytic_ellipsoid_bound(kp: float, kd: float, nu_bar: float) -> float:
    """min over α of ν̄ sqrt(1 / (2 α a0 a1)): the minimal invariant ellipsoid of
    ë + kd ė + kp e = ν, ‖ν‖ <= ν̄, is the Lyapunov solution of (A + α/2) Y + Y (A + α/2)ᵀ +
    (ν̄²/α) BBᵀ = 0, whose (1, 1) entry is the H2 norm² of 1/(s² + a1 s + a0) times ν̄²/α."""

    def bound(alpha):
        a1 = kd - alpha
        a0 = kp - alpha * kd / 2.0 + alpha**2 / 4.0
        return nu_bar * np.sqrt(1.0 / (2.0 * alpha * a0 * a1))

    slowest = -np.roots([1.0, kd, kp]).real.max()
    result = minimize_scalar(bound, bounds=(1e-9, 2 * slowest - 1e-9), method="bounded",
                             options={"xatol": 1e-12})  # fmt: skip
    return float(result.fun)


def test_double_integrator_radius_is_just_below_one_and_matches_the_analytic_value():
    radius, failed, steps, records = cqlf.certified_radius(
        _double_integrators, r_max=1.0, tolerance=RADIUS_TOLERANCE, max_steps=30
    )
    exact = _analytic_radius(K)
    assert 0.99 < exact < 1.0
    assert radius < 1.0  # at r = 1 the model has Δ = 0: a double integrator, no certificate
    # the bisection brackets the exact value and stops within its own tolerance
    assert radius <= exact <= failed
    assert failed - radius <= RADIUS_TOLERANCE * radius
    assert abs(radius - exact) <= RADIUS_TOLERANCE * radius
    assert all(r.solver == "CLARABEL" for r in records)
    certified_steps = [s for s in steps if s[1]]
    assert all(s[2] < 0 for s in certified_steps)


def test_double_integrator_ellipsoid_matches_the_analytic_bound():
    nu_bar = 2.5
    family = error_model.error_family("ctc", np.eye(3)[None])
    result = ellipsoid.invariant_ellipsoid(family, nu_bar)
    exact = _analytic_ellipsoid_bound(K, K, nu_bar)
    assert result.bound == pytest.approx(exact, rel=0.01)
    assert result.bound >= exact * (1 - 1e-6)  # no ellipsoid beats the Lyapunov solution
    assert result.recheck < 0.0
    # the L1 (peak-to-peak) norm of the overdamped loop is 1/kp: the true worst case
    assert result.bound >= nu_bar / K


def test_infeasible_lmi_is_reported_infeasible_not_optimal():
    unstable = np.array([[0.0, 1.0], [2.0, -1.0]])  # eigenvalues 1, -2
    p = cp.Variable((2, 2), symmetric=True)
    lmi = unstable.T @ p + p @ unstable
    problem = cp.Problem(cp.Minimize(0), [p >> np.eye(2), 0.5 * (lmi + lmi.T) << -np.eye(2)])
    record = sdp.solve_recorded(problem, "deliberately infeasible", lambda: -1.0)
    assert record.status == "infeasible"
    assert record.recheck == np.inf  # an infeasible answer is never re-checked into a pass
    # the same through the CQLF machinery: a family with one unstable member
    stable = np.array([[0.0, 1.0], [-2.0, -3.0]])
    family = error_model.ErrorFamily(
        "test", "continuous", np.stack([stable, unstable]), np.zeros((2, 2, 1)),
        np.eye(2)[:1], ("x1", "x2"),
    )  # fmt: skip
    result = cqlf.common_lyapunov(family)
    assert not result.certified and result.P is None and result.t_opt >= 0.0


def test_cqlf_certificate_rechecks_on_every_sample():
    params = RobotParams.paper()
    ops = error_model.operating_set(n_box=12, n_trajectory=6, n_tube=1, seed=3)
    mismatch = error_model.MismatchModel(params, ops)
    samples = mismatch.delta(error_model.uncertainty_points(1.0, n_random=2, seed=3))
    family = error_model.error_family("ctc", samples.delta)
    result = cqlf.common_lyapunov(family)
    assert result.certified
    p = result.P
    np.testing.assert_allclose(p, p.T, atol=0)
    assert np.linalg.eigvalsh(p).min() > 0.0
    lmis = np.swapaxes(family.A, 1, 2) @ p + p @ family.A
    assert np.linalg.eigvalsh(0.5 * (lmis + np.swapaxes(lmis, 1, 2))).max(axis=1).max() < 0.0
    assert result.n_active < result.n_matrices  # cutting planes: not every LMI was needed


def _bound_and_simulations(family, nu_bar, blocks=None):
    result = ellipsoid.invariant_ellipsoid(family, nu_bar)
    simulated = error_simulation.simulate_bound_cases(family, nu_bar, blocks, seed=1)
    return result.bound, simulated


@pytest.mark.parametrize("family_name", ["ctc", "smc_linear", "pc"])
def test_ellipsoid_bound_is_never_below_the_simulated_worst_error(family_name):
    params = RobotParams.paper()
    ops = error_model.operating_set(n_box=6, n_trajectory=6, n_tube=1, seed=2)
    mismatch = error_model.MismatchModel(params, ops)
    scenario = setups.paper_scenario("upper_bound")
    samples = mismatch.delta(
        np.array([[scenario.model.inertia_scale, scenario.model.kinematic_scale]])
    )
    family = error_model.error_family(family_name, samples.delta)
    inputs = error_simulation.trajectory_inputs(scenario, duration_s=3.0, params=params)
    nu_bar = float(np.linalg.norm(inputs.nu, axis=1).max())
    blocks = error_simulation.trajectory_blocks(family_name, inputs)
    # the trajectory's own Δ must be in the family for the comparison to be fair
    along = error_model.error_family(family_name, inputs.delta[::50])
    family = error_model.ErrorFamily(
        family.name, family.time, np.concatenate([family.A, along.A]),
        np.concatenate([family.B, along.B]), family.C, family.state_names,
    )  # fmt: skip
    bound, simulated = _bound_and_simulations(family, nu_bar, blocks)
    assert set(simulated) == {"along trajectory", "worst frozen", "switching"}
    for case, value in simulated.items():
        assert value <= bound, case
    assert simulated["worst frozen"] >= 0.3 * bound  # the worst case is not a trivial input


def test_double_integrator_worst_frozen_input_reaches_the_l1_norm():
    family = error_model.error_family("ctc", np.eye(3)[None])
    bound, simulated = _bound_and_simulations(family, 1.0)
    # for the overdamped loop the peak-to-peak gain is exactly 1/kp
    assert simulated["worst frozen"] == pytest.approx(1.0 / K, rel=2e-3)
    assert simulated["worst frozen"] <= bound


def test_sampled_family_is_the_exact_zero_order_hold_discretization():
    rng = np.random.default_rng(4)
    delta = np.eye(3) + 0.2 * rng.normal(size=(2, 3, 3))
    period = CTC.period_s
    sampled = error_model.error_family("ctc_sampled", delta)
    augmented = np.zeros((9, 9))
    augmented[0:3, 3:6] = np.eye(3)
    augmented[3:6, 6:9] = np.eye(3)
    exp = expm(augmented * period)
    phi, gamma = exp[:6, :6], exp[:6, 6:]  # double integrator with a held acceleration
    feedback = np.hstack([K * np.eye(3), K * np.eye(3)])
    for k in range(2):
        np.testing.assert_allclose(sampled.A[k], phi - gamma @ delta[k] @ feedback, atol=1e-13)
        np.testing.assert_allclose(sampled.B[k], gamma @ delta[k], atol=1e-15)


def test_mismatch_of_the_nominal_model_is_the_identity_and_inertia_scales_it():
    params = RobotParams.paper()
    ops = error_model.operating_set(n_box=5, n_trajectory=4, n_tube=1, seed=5)
    mismatch = error_model.MismatchModel(params, ops)
    nominal = mismatch.delta(np.array([[1.0, 1.0]]))
    np.testing.assert_allclose(nominal.delta, np.broadcast_to(np.eye(3), nominal.delta.shape),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(
        mismatch.nu(setups.paper_scenario("ideal")), 0.0, atol=1e-10
    )  # the ideal scenario's model is the plant's
    heavier = mismatch.delta(np.array([[1.3, 1.0]]))  # H is linear in masses and inertias
    np.testing.assert_allclose(heavier.delta, 1.3 * nominal.delta, rtol=1e-12, atol=1e-12)


def test_operating_set_is_reproducible_by_seed():
    a, b = error_model.operating_set(seed=11), error_model.operating_set(seed=11)
    c = error_model.operating_set(seed=12)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.X_tube, b.X_tube)
    assert not np.array_equal(a.X, c.X)


@pytest.mark.parametrize("controller", ["ctc", "smc", "pc", "pc_literal"])
def test_error_model_agrees_with_the_explicit_model(controller):
    """The Δ/ν error model against a run of the full explicit model (on the batch engine:
    the digital law, ZOH, the shipped scenario with its noise sequence).

    Not SMC + TDE: its acceleration-form error model holds Ĥ and Ĉ xdot + Ĝ over a tick and
    follows the law's period-2 torque oscillation under this model only roughly (the report
    shows that agreement, about 7 % of the peak error here)."""
    scenario = setups.paper_scenario("upper_bound", controller)
    assert scenario.noise.percent_of_peak > 0.0  # both see the same noise samples
    result = model_validation.explicit_model_run(scenario, duration_s=0.5)
    assert result.stable
    validation = model_validation.validate_error_model(scenario, result=result)
    peak = np.radians(validation.full_max_deg)
    assert peak > np.radians(0.02)  # a real test: the model error matters here
    # Δ and ν are evaluated at x_d instead of x: agreement to a few per cent of the peak
    assert np.radians(validation.max_error_difference_deg) <= 0.03 * peak
    assert validation.max_error_difference_deg > 0.0  # not the plant's own run
    if scenario.controller.kind == "pc":  # the estimate etâ agrees too
        assert validation.eta_hat_difference <= 0.03 * validation.eta_hat_peak


def test_logged_estimate_is_the_laws_update_replayed():
    scenario = setups.paper_scenario("upper_bound", "pc")
    result = model_validation.explicit_model_run(scenario, duration_s=0.3)
    estimate = model_validation.run_estimate(result)
    # the replay uses the logged measured state, the controller's own sample: exact
    assert estimate.lag == 1  # the state after each tick is logged, as the diagram logs it
    assert estimate.replay_difference < 1e-12
    assert estimate.eta_hat.shape == result.x.shape
    np.testing.assert_array_equal(estimate.eta_hat[0], control_laws.pc_initial_state())
    with pytest.raises(ParameterError, match="not a PC run"):
        model_validation.run_estimate(model_validation.explicit_model_run(
            setups.paper_scenario("upper_bound", "ctc"), duration_s=0.01))  # fmt: skip


# -- the analysis reads the laws and the scenario files ----------------------------------------
def test_feedback_matrices_are_the_jacobians_of_the_laws():
    smc = setups.paper_controller("smc").gains
    pc = setups.paper_controller("pc").gains
    k, rate = setups.law_feedback(CTC)
    np.testing.assert_allclose(k, np.hstack([CTC.gains.kp, CTC.gains.kd]), rtol=1e-9)
    assert rate is None
    k, _ = setups.law_feedback(setups.paper_controller("smc"))
    gain = smc.switching / smc.boundary_layer
    expected = np.hstack([smc.kp + gain @ smc.surface, smc.kd + gain])
    np.testing.assert_allclose(k, expected, rtol=1e-9)
    vertices = error_model.sector_feedbacks(setups.paper_controller("smc"))
    np.testing.assert_allclose(vertices[-1], expected, rtol=1e-12)  # k = 1/phi_b
    np.testing.assert_allclose(vertices[0], np.hstack([smc.kp, smc.kd]), rtol=1e-12)
    k, rate = setups.law_feedback(setups.paper_controller("pc"))
    b, p = pc.backstepping, pc.P
    np.testing.assert_allclose(k, np.hstack([pc.kp + p @ b, pc.kd + p, -np.eye(3)]), atol=1e-6)
    expected_rate = np.hstack(
        [-2 * pc.adaptation @ p @ b, -2 * pc.adaptation @ p, np.zeros((3, 3))]
    )
    np.testing.assert_allclose(rate, expected_rate, rtol=1e-9, atol=1e-9)
    for name in ("smc_tde", "pc_literal"):
        with pytest.raises(ParameterError):
            setups.law_feedback(setups.paper_controller(name))


def test_every_table_iv_file_lists_the_controllers_the_analysis_certifies():
    reference = {s.controller.name: s for s in load_scenario_file(paper_scenario_path("ideal"))}
    for file in PAPER_SCENARIOS:
        for run in load_scenario_file(paper_scenario_path(file)):
            if run.controller.name not in reference:
                continue
            base = reference[run.controller.name]
            assert run.controller.period_s == base.controller.period_s
            gains, expected = run.gains(), base.gains()
            for field in dataclasses.fields(gains):
                np.testing.assert_array_equal(getattr(gains, field.name),
                                              getattr(expected, field.name))  # fmt: skip


def test_trajectories_disturbance_and_noise_come_from_the_scenario_files():
    trajectories = error_model.scenario_trajectories()
    for trajectory, file in zip(trajectories, error_model.TRAJECTORY_SCENARIOS, strict=True):
        config = setups.paper_scenario(file).trajectory
        assert (
            error_model.trajectory_label(trajectory) == f"{config.axis} {config.amplitude_deg:g}°"
        )
        assert trajectory.frequency_hz == config.frequency_hz
    ops = error_model.operating_set(n_box=2, n_trajectory=3, n_tube=1, duration_s=1.0)
    assert ops.trajectory_names == tuple(error_model.trajectory_label(t) for t in trajectories)
    disturbed = setups.paper_scenario("disturbance")
    calm = disturbed.replace(disturbance=dataclasses.replace(disturbed.disturbance, enabled=False))
    with_d = error_simulation.trajectory_inputs(disturbed, duration_s=4.0)
    without = error_simulation.trajectory_inputs(calm, duration_s=4.0)
    profile = error_model.scenario_disturbance().evaluate(with_d.t)
    assert np.abs(profile).max() > 1.0  # the pulses are in
    # ν = Ĥ⁻¹(... - d): with the exact model Ĥ = H, so Δ = I and ν changes by -H⁻¹ d
    from rspm_drake.model.dynamics import task_space_dynamics_batch

    h = task_space_dynamics_batch(disturbed.robot(), with_d.x_d, with_d.xdot_d)[0]
    change = np.linalg.solve(h, -profile[..., None])[..., 0]
    np.testing.assert_allclose(with_d.nu - without.nu, change, rtol=1e-9, atol=1e-12)
    noise = error_simulation.scenario_noise(setups.paper_scenario("upper_bound", "pc"))
    peak_x, peak_xdot = trajectories[0].peak_norms()
    np.testing.assert_allclose(noise.amplitude, [1e-4 * peak_x] * 3 + [1e-4 * peak_xdot] * 3)
    assert error_simulation.scenario_noise(setups.paper_scenario("disturbance")) is None


def test_destabilizing_search_finds_the_double_integrator_limit():
    def frozen(r):
        lam = np.array([1.0 - r, 1.0 + r])
        samples = error_model.MismatchSamples(lam[:, None, None] * np.eye(3),
                                             np.ones((2, 2)), np.zeros((2, 3)), 0)  # fmt: skip
        return error_model.error_family("ctc", samples.delta), samples

    found, _ = cqlf.destabilizing_search(frozen, [0.5, 1.5], refine_steps=12)
    assert found is not None
    assert found["radius"] == pytest.approx(1.0, abs=1e-3)  # Δ = 0 at r = 1: marginal


def test_bad_inputs_are_named():
    with pytest.raises(ParameterError, match="family"):
        error_model.error_family("lqr", np.eye(3)[None])
    discrete = error_model.error_family("ctc_sampled", np.eye(3)[None])
    with pytest.raises(ParameterError, match="continuous"):
        ellipsoid.invariant_ellipsoid(discrete, 1.0)
    with pytest.raises(ParameterError, match="nu_bar"):
        ellipsoid.invariant_ellipsoid(error_model.error_family("ctc", np.eye(3)[None]), -1.0)
    with pytest.raises(ValueError, match="no controller named"):
        setups.paper_controller("mpc")


def test_the_uncertainty_box_is_that_of_the_upper_and_lower_bound_files():
    corners = error_model.uncertainty_points(1.0, n_random=0)
    for file in setups.BOX_SCENARIOS:
        model = setups.paper_scenario(file).model
        pair = np.array([model.inertia_scale, model.kinematic_scale])
        assert np.any(np.all(np.isclose(corners, pair, rtol=0.0, atol=1e-12), axis=1)), file
    assert np.all(np.abs(cqlf.perimeter_points(1.0) - 1.0) <= np.add(setups.paper_box(), 1e-12))
