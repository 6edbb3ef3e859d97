"""Certified robustness: known answers, infeasibility, re-checks, bound vs simulation."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import minimize_scalar

from analysis import robustness
from rspm_drake.errors import ParameterError
from rspm_drake.params import RobotParams

K = 225.0  # CTC gains of Table III, Kp = Kd = K I


def _double_integrators(r: float) -> robustness.ErrorFamily:
    """Decoupled double integrators under CTC with Δ = λ I, λ in [1 - r, 1 + r]."""
    lam = np.array([1.0 - r, 1.0 + r]) if r > 0 else np.array([1.0])
    return robustness.error_family("ctc", lam[:, None, None] * np.eye(3))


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


RADIUS_TOLERANCE = 1e-3  # bisection stops when failed - certified <= this x certified


def test_double_integrator_radius_is_just_below_one_and_matches_the_analytic_value():
    radius, failed, steps, records = robustness.certified_radius(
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
    family = robustness.error_family("ctc", np.eye(3)[None])
    result = robustness.invariant_ellipsoid(family, nu_bar)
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
    record = robustness.solve_recorded(problem, "deliberately infeasible", lambda: -1.0)
    assert record.status == "infeasible"
    assert record.recheck == np.inf  # an infeasible answer is never re-checked into a pass
    # the same through the CQLF machinery: a family with one unstable member
    stable = np.array([[0.0, 1.0], [-2.0, -3.0]])
    family = robustness.ErrorFamily(
        "test", "continuous", np.stack([stable, unstable]), np.zeros((2, 2, 1)),
        np.eye(2)[:1], ("x1", "x2"),
    )  # fmt: skip
    result = robustness.common_lyapunov(family)
    assert not result.certified and result.P is None and result.t_opt >= 0.0


def test_cqlf_certificate_rechecks_on_every_sample():
    params = RobotParams.paper()
    ops = robustness.operating_set(n_box=12, n_trajectory=6, n_tube=1, seed=3)
    mismatch = robustness.MismatchModel(params, ops)
    samples = mismatch.delta(robustness.uncertainty_points(1.0, n_random=2, seed=3))
    family = robustness.error_family("ctc", samples.delta)
    result = robustness.common_lyapunov(family)
    assert result.certified
    p = result.P
    np.testing.assert_allclose(p, p.T, atol=0)
    assert np.linalg.eigvalsh(p).min() > 0.0
    lmis = np.swapaxes(family.A, 1, 2) @ p + p @ family.A
    assert np.linalg.eigvalsh(0.5 * (lmis + np.swapaxes(lmis, 1, 2))).max(axis=1).max() < 0.0
    assert result.n_active < result.n_matrices  # cutting planes: not every LMI was needed


def _bound_and_simulations(family, nu_bar, blocks=None):
    result = robustness.invariant_ellipsoid(family, nu_bar)
    simulated = robustness.simulate_bound_cases(family, nu_bar, blocks, seed=1)
    return result.bound, simulated


@pytest.mark.parametrize("family_name", ["ctc", "smc_linear", "pc"])
def test_ellipsoid_bound_is_never_below_the_simulated_worst_error(family_name):
    params = RobotParams.paper()
    ops = robustness.operating_set(n_box=6, n_trajectory=6, n_tube=1, seed=2)
    mismatch = robustness.MismatchModel(params, ops)
    samples = mismatch.delta(np.array([[1.3, 1.15]]))
    family = robustness.error_family(family_name, samples.delta)
    inputs = robustness.trajectory_inputs(params, 1.3, 1.15, duration_s=3.0)
    nu_bar = float(np.linalg.norm(inputs.nu, axis=1).max())
    blocks = robustness.trajectory_blocks(family_name, inputs)
    # the trajectory's own Δ must be in the family for the comparison to be fair
    along = robustness.error_family(family_name, inputs.delta[::50])
    family = robustness.ErrorFamily(
        family.name, family.time, np.concatenate([family.A, along.A]),
        np.concatenate([family.B, along.B]), family.C, family.state_names,
    )  # fmt: skip
    bound, simulated = _bound_and_simulations(family, nu_bar, blocks)
    assert set(simulated) == {"along trajectory", "worst frozen", "switching"}
    for case, value in simulated.items():
        assert value <= bound, case
    assert simulated["worst frozen"] >= 0.3 * bound  # the worst case is not a trivial input


def test_double_integrator_worst_frozen_input_reaches_the_l1_norm():
    family = robustness.error_family("ctc", np.eye(3)[None])
    bound, simulated = _bound_and_simulations(family, 1.0)
    # for the overdamped loop the peak-to-peak gain is exactly 1/kp
    assert simulated["worst frozen"] == pytest.approx(1.0 / K, rel=2e-3)
    assert simulated["worst frozen"] <= bound


def test_sampled_family_is_the_exact_zero_order_hold_discretization():
    rng = np.random.default_rng(4)
    delta = np.eye(3) + 0.2 * rng.normal(size=(2, 3, 3))
    period = robustness.paper_controller("ctc").period_s
    sampled = robustness.error_family("ctc_sampled", delta)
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
    ops = robustness.operating_set(n_box=5, n_trajectory=4, n_tube=1, seed=5)
    mismatch = robustness.MismatchModel(params, ops)
    nominal = mismatch.delta(np.array([[1.0, 1.0]]))
    np.testing.assert_allclose(nominal.delta, np.broadcast_to(np.eye(3), nominal.delta.shape),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(mismatch.nu(1.0, 1.0), 0.0, atol=1e-10)
    heavier = mismatch.delta(np.array([[1.3, 1.0]]))  # H is linear in masses and inertias
    np.testing.assert_allclose(heavier.delta, 1.3 * nominal.delta, rtol=1e-12, atol=1e-12)


def test_operating_set_is_reproducible_by_seed():
    a, b = robustness.operating_set(seed=11), robustness.operating_set(seed=11)
    c = robustness.operating_set(seed=12)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.X_tube, b.X_tube)
    assert not np.array_equal(a.X, c.X)


@pytest.mark.parametrize("law", ["ctc", "smc"])
def test_error_model_agrees_with_the_explicit_model(law):
    """The Δ/ν error model against a run of the full explicit model (1 kHz law, ZOH, RK4)."""
    params = RobotParams.paper()
    t, full = robustness.explicit_model_run(params, 1.3, 1.15, law, duration_s=1.5)
    inputs = robustness.trajectory_inputs(params, 1.3, 1.15, duration_s=1.5)
    np.testing.assert_array_equal(t, inputs.t)
    approx = np.linalg.norm(robustness.simulate_error_model(law, inputs).e, axis=1)
    peak = full.max()
    assert peak > np.radians(0.5)  # a real test: the model error matters here
    # Δ and ν are evaluated at x_d instead of x: agreement to a few per cent of the peak
    assert np.abs(full - approx).max() <= 0.06 * peak
    # and the error model is not trivially equal to the plant's own tracking of x_d
    assert np.abs(full - approx).max() > 0.0


def test_destabilizing_search_finds_the_double_integrator_limit():
    def frozen(r):
        lam = np.array([1.0 - r, 1.0 + r])
        samples = robustness.MismatchSamples(lam[:, None, None] * np.eye(3),
                                             np.ones((2, 2)), np.zeros((2, 3)), 0)  # fmt: skip
        return robustness.error_family("ctc", samples.delta), samples

    found, _ = robustness.destabilizing_search(frozen, [0.5, 1.5], refine_steps=12)
    assert found is not None
    assert found["radius"] == pytest.approx(1.0, abs=1e-3)  # Δ = 0 at r = 1: marginal


def test_bad_inputs_are_named():
    with pytest.raises(ParameterError, match="family"):
        robustness.error_family("lqr", np.eye(3)[None])
    discrete = robustness.error_family("ctc_sampled", np.eye(3)[None])
    with pytest.raises(ParameterError, match="continuous"):
        robustness.invariant_ellipsoid(discrete, 1.0)
    with pytest.raises(ParameterError, match="nu_bar"):
        robustness.invariant_ellipsoid(robustness.error_family("ctc", np.eye(3)[None]), -1.0)
    with pytest.raises(ParameterError, match="controller kind"):
        robustness.paper_controller("mpc")
