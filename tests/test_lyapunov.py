"""Eq. (50) corrected and as printed, and the composite Lyapunov function of Eq. (51)."""

import numpy as np
import pytest

from rspm_drake.analysis import lyapunov
from rspm_drake.control import laws as control_laws
from rspm_drake.control.laws import PcGains
from rspm_drake.errors import ParameterError


def _random_case(seed: int, n: int = 3, symmetric_b: bool = False):
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(n, n))
    b = m @ m.T + 0.5 * np.eye(n) if symmetric_b else m + (np.abs(m).sum() + 1.0) * np.eye(n)
    u = rng.normal(size=(n, n))
    return b, u @ u.T + 0.1 * np.eye(n)


def _kronecker_solve(a, q):
    """X with aᵀX + X a = q by the Kronecker form (column-major vec), independent of scipy's
    Bartels-Stewart."""
    n = a.shape[0]
    operator = np.kron(np.eye(n), a.T) + np.kron(a.T, np.eye(n))
    return np.linalg.solve(operator, q.reshape(-1, order="F")).reshape((n, n), order="F")


@pytest.mark.parametrize("seed", [None, 0, 1, 2, 3])
def test_corrected_eq50_solves_to_1e12_and_is_positive_definite(seed):
    if seed is None:
        b, upsilon = 10.0 * np.eye(3), 20.0 * np.eye(3)
    else:
        b, upsilon = _random_case(seed, n=3 + seed % 2)
    solution = lyapunov.check_backstepping_lyapunov(b, upsilon)
    p = solution.P
    residual = np.abs((-b).T @ p + p @ (-b) + upsilon).max()
    assert residual <= 1e-12 * np.abs(upsilon).max()
    assert solution.residual == pytest.approx(residual, abs=1e-15)
    np.testing.assert_array_equal(p, p.T)
    assert np.linalg.eigvalsh(p).min() > 0.0 and solution.positive_definite
    np.testing.assert_allclose(p, _kronecker_solve(-b, -upsilon), rtol=1e-9, atol=1e-12)
    if seed is None:
        np.testing.assert_allclose(p, np.eye(3), atol=1e-15)  # P = Υ / (2B)


@pytest.mark.parametrize("seed", [None, 0, 1, 2])
@pytest.mark.parametrize("symmetric_b", [True, False])
def test_printed_eq50_is_detected_unsolvable_in_pd_matrices(seed, symmetric_b):
    if seed is None:
        b, upsilon = 10.0 * np.eye(3), 20.0 * np.eye(3)
    else:
        b, upsilon = _random_case(seed, symmetric_b=symmetric_b)
    assert np.linalg.eigvalsh(0.5 * (b + b.T)).min() > 0.0  # B positive definite
    analysis = lyapunov.analyze_printed_equation(b, upsilon)
    assert analysis.unique and not analysis.has_pd_solution
    x = analysis.solution
    np.testing.assert_allclose(b.T @ x + x @ b.T, -upsilon, atol=1e-10 * np.abs(upsilon).max())
    if symmetric_b:  # the unique solution is symmetric and negative definite
        assert analysis.symmetric_error < 1e-9
        assert analysis.eigenvalues.max() < 0.0


def test_printed_form_is_not_refused_blindly():
    """For a Hurwitz B the printed form is an ordinary Lyapunov equation and has P > 0."""
    analysis = lyapunov.analyze_printed_equation(-10.0 * np.eye(3), 20.0 * np.eye(3))
    assert analysis.has_pd_solution
    np.testing.assert_allclose(analysis.solution, np.eye(3), atol=1e-12)


def test_singular_printed_map_goes_to_an_sdp_that_says_infeasible():
    # eigenvalues 1 and -1: λ_1 + λ_2 = 0, the map is singular; X_11 = -1/2 forbids X > 0
    analysis = lyapunov.analyze_printed_equation(np.diag([1.0, -1.0]), np.eye(2))
    assert not analysis.unique and not analysis.has_pd_solution
    assert analysis.sdp is not None and analysis.sdp.solver == "CLARABEL"
    assert analysis.sdp.objective < 0.0  # max t with X ⪰ tI is negative


@pytest.mark.parametrize(
    "b, upsilon",
    [
        (np.ones((3, 2)), np.eye(3)),  # not square
        (10.0 * np.eye(3), -np.eye(3)),  # Υ not positive definite
        (np.diag([1.0, -2.0, 3.0]), np.eye(3)),  # -B not Hurwitz
        (np.full((3, 3), np.nan), np.eye(3)),
    ],
)
def test_bad_eq50_inputs_raise_parameter_error(b, upsilon):
    with pytest.raises(ParameterError):
        lyapunov.check_backstepping_lyapunov(b, upsilon)


# -- V_C ---------------------------------------------------------------------------------------
def _vdot_by_chain_rule(gains, z1, z2, eta_hat, eta):
    """V̇_C from ∂V/∂state · statedot with the dynamics of Eqs. (42)-(43), (54), etȧ = 0."""
    b, p, ga_inv = gains.backstepping, gains.P, np.linalg.inv(gains.adaptation)
    z_bar = z2 + b @ z1
    h = p @ z_bar
    d = control_laws.pc_delta_a(gains, h, eta_hat)
    z1_dot = z2
    z2_dot = -gains.kd @ z2 - gains.kp @ z1 + d + eta
    z_bar_dot = z2_dot + b @ z1_dot
    eta_hat_dot = 2.0 * gains.adaptation @ h
    return z1 @ z1_dot + 2.0 * z_bar @ p @ z_bar_dot + (eta_hat - eta) @ ga_inv @ eta_hat_dot


@pytest.mark.parametrize("seed", range(5))
def test_quadratic_form_equals_vdot_from_the_dynamics(seed):
    rng = np.random.default_rng(seed)
    gains = PcGains()
    m = lyapunov.vdot_quadratic_form(gains)
    z1, z2, eta_hat, eta = rng.normal(size=(4, 3))
    direct = _vdot_by_chain_rule(gains, z1, z2, eta_hat, eta)
    zeta = np.concatenate([z1, z2 + gains.backstepping @ z1])
    np.testing.assert_allclose(zeta @ m @ zeta, direct, rtol=1e-12, atol=1e-9)


def _simulate_pc_error(gains, z0, eta, duration=0.5, dt=2e-5):
    """RK4 of the PC error dynamics (Eqs. (42)-(43), (54)) with a constant eta, delta_a of
    ``control_laws`` for ``gains.variant``."""

    def rhs(state):
        z1, z2, eta_hat = state[:3], state[3:6], state[6:]
        h = gains.P @ (z2 + gains.backstepping @ z1)
        d = control_laws.pc_delta_a(gains, h, eta_hat)
        return np.concatenate(
            [z2, -gains.kd @ z2 - gains.kp @ z1 + d + eta, 2.0 * gains.adaptation @ h]
        )

    steps = round(duration / dt)
    states = np.empty((steps + 1, 9))
    states[0] = z0
    for k in range(steps):
        s = states[k]
        k1 = rhs(s)
        k2 = rhs(s + 0.5 * dt * k1)
        k3 = rhs(s + 0.5 * dt * k2)
        k4 = rhs(s + dt * k3)
        states[k + 1] = s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.arange(steps + 1) * dt, states


@pytest.mark.parametrize("variant", ["proof", "literal"])
def test_vdot_terms_add_up_along_a_run(variant):
    gains = PcGains(variant=variant)
    rng = np.random.default_rng(7)
    z0 = np.concatenate([rng.normal(scale=0.01, size=6), np.zeros(3)])
    eta = np.array([0.3, -0.2, 0.1])
    t, s = _simulate_pc_error(gains, z0, eta, duration=0.2)
    report = lyapunov.lyapunov_decrease(
        t, s[:, :3], s[:, 3:6], s[:, 6:], np.tile(eta, (t.size, 1)), gains
    )
    v_dot_scale = np.abs(report.V_dot).max()
    # pi = 0 for a constant eta (up to round-off of np.gradient on a non-uniform grid); the
    # residual is only the finite-difference error of V_dot
    assert np.abs(report.terms["pi"]).max() <= 1e-12 * v_dot_scale
    interior = slice(2, -2)
    assert np.abs(report.terms["residual"][interior]).max() <= 1e-4 * v_dot_scale
    if variant == "proof":
        assert np.abs(report.terms["literal_leftover"]).max() == 0.0


def test_vc_increases_from_the_witness_state_with_the_paper_gains():
    gains = PcGains()
    verdict = lyapunov.classify_quadratic_form(gains, lyapunov.vdot_quadratic_form(gains))
    assert not verdict.negative_definite and verdict.witness_value > 0.0
    z1, z2 = -verdict.witness_e, -verdict.witness_edot
    z0 = np.concatenate([0.01 * z1, 0.01 * z2, np.zeros(3)])
    t, s = _simulate_pc_error(gains, z0, np.zeros(3), duration=0.02)
    report = lyapunov.lyapunov_decrease(t, s[:, :3], s[:, 3:6], s[:, 6:], np.zeros_like(s[:, :3]))
    assert report.V[5] > report.V[0]  # V_C grows although eta is constant (Assumption 1)
    assert report.intervals and report.intervals[0][0] == 0.0
    assert report.intervals[0][2] == "quadratic"


@pytest.mark.parametrize("seed", range(3))
def test_vc_never_increases_with_the_decoupling_gain(seed):
    base = PcGains()
    gains = PcGains(kp=lyapunov.decoupling_kp(base))  # the other gains as Table III
    assert lyapunov.classify_quadratic_form(
        gains, lyapunov.vdot_quadratic_form(gains)
    ).negative_definite
    rng = np.random.default_rng(seed)
    z0 = np.concatenate([rng.normal(scale=0.01, size=6), rng.normal(scale=0.1, size=3)])
    eta = rng.normal(scale=0.5, size=3)
    t, s = _simulate_pc_error(gains, z0, eta, duration=0.3)
    report = lyapunov.lyapunov_decrease(
        t, s[:, :3], s[:, 3:6], s[:, 6:], np.tile(eta, (t.size, 1)), gains
    )
    assert report.fraction_increasing == 0.0 and not report.intervals
    assert report.V[-1] < report.V[0]


def test_printed_eq55_form_differs_from_the_true_form():
    gains = PcGains()
    true = lyapunov.vdot_quadratic_form(gains)
    printed = lyapunov.printed_vdot_quadratic_form(gains)
    # the difference is -z1ᵀBz1 + z1ᵀz̄ + 2 z̄ᵀΥz̄ (with 2 sym(PB) = Υ): never zero
    difference = true - printed
    np.testing.assert_allclose(difference[:3, :3], -gains.backstepping)
    np.testing.assert_allclose(difference[:3, 3:], 0.5 * np.eye(3))
    np.testing.assert_allclose(difference[3:, 3:], 2.0 * gains.upsilon)


def test_decrease_report_rejects_bad_logs():
    t = np.linspace(0.0, 1.0, 10)
    z = np.zeros((10, 3))
    with pytest.raises(ValueError, match="z1 has shape"):
        lyapunov.lyapunov_decrease(t, z[:5], z, z, z)
    with pytest.raises(ValueError, match="strictly increasing"):
        lyapunov.lyapunov_decrease(t[::-1], z, z, z, z)
    with pytest.raises(ValueError, match="non-finite"):
        bad = z.copy()
        bad[3, 1] = np.nan
        lyapunov.lyapunov_decrease(t, z, bad, z, z)
    with pytest.raises(ValueError, match="measured has shape"):
        lyapunov.decrease_along_run(t, z, z, z, z, z, z, measured=np.zeros((10, 3)))
    with pytest.raises(ParameterError, match="difference"):
        lyapunov.decrease_along_run(t, z, z, z, z, z, z, difference="backward")


def test_decrease_along_run_rebuilds_eta_from_a_task_space_log():
    from rspm_drake.analysis import error_simulation, setups

    scenario = setups.paper_scenario("upper_bound", "pc")
    setup = setups.ControllerSetup.from_scenario(scenario)
    inputs = error_simulation.trajectory_inputs(scenario, duration_s=2.0)
    run = error_simulation.simulate_error_model(setup, inputs)
    x, xdot = inputs.x_d - run.e, inputs.xdot_d - run.edot
    args = (run.t, x, xdot, inputs.x_d, inputs.xdot_d, inputs.xddot_d, run.eta_hat, setup.gains)
    from_log = lyapunov.decrease_along_run(*args)
    exact = lyapunov.lyapunov_decrease(run.t, -run.e, -run.edot, run.eta_hat, run.eta, setup.gains)
    np.testing.assert_allclose(from_log.terms["quadratic"], exact.terms["quadratic"], rtol=1e-12)
    # forward differences of xdot recover the held acceleration of each tick, up to the
    # O(T) difference between xddot_d(t_k) and the mean of xddot_d over the tick
    np.testing.assert_allclose(from_log.V, exact.V, rtol=0, atol=1e-4 * exact.V.max())
    central = lyapunov.decrease_along_run(*args, difference="central")
    assert np.abs(central.V - exact.V).max() > 1e3 * np.abs(from_log.V - exact.V).max()


def test_decrease_along_run_uses_the_measured_state_for_the_law():
    """With noise, a_r is what the law computed from the measured state: eta = xddot - a_r is
    the error model's own eta (which uses the same noise sequence), not the noise-free one."""
    from rspm_drake.analysis import error_simulation, setups

    scenario = setups.paper_scenario("upper_bound", "pc")
    assert scenario.noise.percent_of_peak > 0.0
    setup = setups.ControllerSetup.from_scenario(scenario)
    inputs = error_simulation.trajectory_inputs(scenario, duration_s=1.0)
    run = error_simulation.simulate_error_model(
        setup, inputs, error_simulation.scenario_noise(scenario)
    )
    x, xdot = inputs.x_d - run.e, inputs.xdot_d - run.edot
    args = (run.t, x, xdot, inputs.x_d, inputs.xdot_d, inputs.xddot_d, run.eta_hat, setup.gains)
    with_measured = lyapunov.decrease_along_run(*args, measured=run.measured)
    exact = lyapunov.lyapunov_decrease(run.t, -run.e, -run.edot, run.eta_hat, run.eta, setup.gains)
    without = lyapunov.decrease_along_run(*args)
    scale = np.abs(exact.V_dot).max()
    error_with = np.abs(with_measured.V_dot - exact.V_dot).max()
    assert error_with <= 1e-2 * scale  # forward-difference error only
    assert np.abs(without.V_dot - exact.V_dot).max() > 3.0 * error_with
