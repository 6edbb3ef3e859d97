"""Margins and linearizations: known SISO answers (continuous and sampled), decoupled MIMO,
exact CTC cancellation, agreement with the error-dynamics families of
rspm_drake.analysis.robustness."""

import control
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from rspm_drake.analysis import error_model, margins, setups
from rspm_drake.model.dynamics import task_space_dynamics
from rspm_drake.model.params import RobotParams, perturbed

T = setups.paper_controller("ctc").period_s  # the controllers' period (1 ms)


def _cubic_loop(k: float) -> control.StateSpace:
    return control.ss(control.tf([k], [1.0, 3.0, 3.0, 1.0]))  # k / (s + 1)³


def _cubic_analytic(k: float) -> tuple[float, float, float]:
    """k/(s+1)³: phase -180° at ω = √3 where |L| = k/8, so GM = 8/k; |L| = 1 at
    ω_c = sqrt(k^(2/3) - 1), PM = 180° - 3 atan(ω_c)."""
    w_c = np.sqrt(k ** (2.0 / 3.0) - 1.0)
    return 8.0 / k, 180.0 - 3.0 * np.degrees(np.arctan(w_c)), w_c


@pytest.mark.parametrize("k", [2.0, 4.0, 6.0])
def test_siso_margins_match_python_control_and_the_analytic_answer(k):
    loop = _cubic_loop(k)
    gm, pm, w_c = _cubic_analytic(k)
    (row,) = margins.loop_at_a_time(loop)
    reference_gm, reference_pm, _, _, reference_wc, _ = control.stability_margins(loop)
    assert row.gain_margin == pytest.approx(reference_gm, rel=1e-9)
    assert row.phase_margin == pytest.approx(reference_pm, rel=1e-9)
    assert row.gain_margin_high == pytest.approx(gm, rel=1e-9)
    assert row.gain_margin_low == 0.0  # stable open loop: any gain reduction is fine
    assert row.phase_margin == pytest.approx(pm, rel=1e-9)
    assert row.gain_crossover == pytest.approx(w_c, rel=1e-9)
    assert reference_wc == pytest.approx(w_c, rel=1e-9)
    # this module's own sweep, independent of python-control
    assert row.check_gain_margin_high == pytest.approx(gm, rel=1e-9)
    assert row.check_phase_margin == pytest.approx(pm, rel=1e-9)
    # the sensitivity peak is 1 / min |1 + L|
    peak, _ = margins.sensitivity_peak(loop)
    assert peak == pytest.approx(1.0 / row.stability_margin, rel=1e-6)


def test_loop_at_a_time_on_a_decoupled_plant_gives_each_channel_its_own_margins():
    gains = (2.0, 4.0, 6.0)
    blocks = [_cubic_loop(k) for k in gains]
    a = np.zeros((9, 9))
    b, c = np.zeros((9, 3)), np.zeros((3, 9))
    for i, block in enumerate(blocks):
        s = slice(3 * i, 3 * i + 3)
        a[s, s], b[s, i], c[i, s] = block.A, np.asarray(block.B)[:, 0], np.asarray(block.C)[0]
    rows = margins.loop_at_a_time(control.ss(a, b, c, np.zeros((3, 3))))
    for row, k in zip(rows, gains, strict=True):
        gm, pm, _ = _cubic_analytic(k)
        assert row.gain_margin_high == pytest.approx(gm, rel=1e-8)
        assert row.phase_margin == pytest.approx(pm, rel=1e-8)


def test_open_loop_unstable_siso_loop_has_a_lower_gain_margin():
    # L = k (s + 1) / (s (s - 1)) closes stably for k > 1; the lower gain margin is 1/k
    k = 4.0
    loop = control.ss(control.tf([k, k], [1.0, -1.0, 0.0]))
    (row,) = margins.loop_at_a_time(loop)
    assert row.gain_margin_low == pytest.approx(1.0 / k, rel=1e-8)
    assert row.check_gain_margin_low == pytest.approx(1.0 / k, rel=1e-8)
    assert row.gain_margin_high == np.inf


# -- sampled loops ---------------------------------------------------------------------------------
def _double_integrator_pd(kp: float, kd: float) -> control.StateSpace:
    """The sampled loop of the module: x'' = u under u_k = -(kp x_k + kd v_k), ZOH at T."""
    a, b = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    law = (np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), -np.array([[kp, kd]]))
    return margins.actuator_loop(margins.sample_plant(a, b, T), law, T)


def _double_integrator_sweep(kp: float, kd: float):
    """Independent answer: the closed form of the ZOH double integrator, x(z)/u(z) =
    T²(z + 1) / (2 (z - 1)²) and v(z)/u(z) = T / (z - 1), so L(z) = kp T²(z + 1)/(2(z - 1)²)
    + kd T/(z - 1) on z = e^{jωT}; the crossover |L| = 1 found by a sweep and Brent's
    method. Returns (phase margin (deg), crossover (rad/s), upper gain margin 1/|L(-1)|)."""

    def loop(w):
        z = np.exp(1j * w * T)
        return kp * T * T * (z + 1.0) / (2.0 * (z - 1.0) ** 2) + kd * T / (z - 1.0)

    omega = np.geomspace(1e-2, np.pi / T * (1 - 1e-9), 20000)
    log_mag = np.log(np.abs(loop(omega)))
    k = int(np.flatnonzero(np.diff(np.sign(log_mag)))[0])
    w_c = brentq(lambda w: np.log(abs(loop(w))), omega[k], omega[k + 1], xtol=1e-13)
    phase_margin = 180.0 + np.degrees(np.angle(loop(w_c)))
    return phase_margin, w_c, 1.0 / abs(loop(np.pi / T).real)


@pytest.mark.parametrize("kp, kd", [(225.0, 225.0), (520.0, 520.0), (2000.0, 100.0)])
def test_sampled_double_integrator_pd_margins_match_a_direct_sweep(kp, kd):
    loop = _double_integrator_pd(kp, kd)
    assert loop.dt == T
    (row,) = margins.loop_at_a_time(loop)
    phase_margin, w_c, gain_margin = _double_integrator_sweep(kp, kd)
    assert row.phase_margin == pytest.approx(phase_margin, abs=1e-6)
    assert row.check_phase_margin == pytest.approx(phase_margin, abs=1e-6)
    assert row.gain_crossover == pytest.approx(w_c, rel=1e-6)
    # L(-1) = -kd T / 2: the loop gain may grow by 2 / (kd T) before the Nyquist point is hit
    assert gain_margin == pytest.approx(2.0 / (kd * T), rel=1e-9)
    assert row.gain_margin_high == pytest.approx(gain_margin, rel=1e-9)
    assert row.check_gain_margin_high == pytest.approx(gain_margin, rel=1e-9)
    # the continuous loop (kp + kd s)/s² has PM = atan(kd ω_c / kp) at ω_c⁴ = kp² + kd² ω_c²;
    # the zero-order hold costs about ω_c T / 2 of it
    w_cont = np.sqrt(0.5 * (kd**2 + np.sqrt(kd**4 + 4.0 * kp**2)))
    continuous = np.degrees(np.arctan2(kd * w_cont, kp))
    loss = continuous - row.phase_margin
    assert loss == pytest.approx(np.degrees(w_cont * T / 2.0), rel=0.1)


def test_sample_plant_is_the_exact_zero_order_hold():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    phi, gamma = margins.sample_plant(a, b, T)
    augmented = np.zeros((6, 6))
    augmented[:4, :4], augmented[:4, 4:] = a, b
    exp = expm(augmented * T)
    np.testing.assert_allclose(phi, exp[:4, :4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(gamma, exp[:4, 4:], rtol=1e-10, atol=1e-16)


def _trajectory_point(t: float):
    x, xd, xdd = error_model.scenario_trajectories()[0].evaluate(t)
    return x, xd, xdd


def _delta(params, model, x, xd):
    return np.linalg.solve(
        task_space_dynamics(params, x, xd)[0], task_space_dynamics(model, x, xd)[0]
    )


@pytest.mark.parametrize("name, family", [("ctc", "ctc_sampled"), ("pc", "pc_sampled")])
@pytest.mark.parametrize("model_name", ["nominal", "upper"])
def test_sampled_linearization_agrees_with_the_sampled_error_family(name, family, model_name):
    """c2d of the linearized plant closed with the law's own Jacobians against the Δ-form
    sampled family of rspm_drake.analysis.robustness (a hand-written ZOH of the error
    dynamics): the same
    modes up to the terms the Δ form drops (gradients of the model along the trajectory)."""
    params = RobotParams.paper()
    model = params if model_name == "nominal" else perturbed(params, 1.3, 1.15)
    x, xd, xdd = _trajectory_point(4.0)
    lin = margins.linearize_loop(setups.paper_controller(name), params, model, x, xd, xdd)
    assert lin.loop_sampled.dt == T
    family = error_model.error_family(family, _delta(params, model, x, xd)[None])
    ours = np.sort(np.log(np.abs(lin.eigenvalues_sampled)))
    theirs = np.sort(np.log(np.abs(np.linalg.eigvals(family.A[0]))))
    fast = slice(0, 3)
    np.testing.assert_allclose(
        ours[fast], theirs[fast], rtol=1e-3 if model_name == "nominal" else 1e-2
    )
    if model_name == "nominal":
        np.testing.assert_allclose(ours, theirs, rtol=1e-3)


def test_sampled_margins_are_smaller_than_the_continuous_ones():
    params = RobotParams.paper()
    x, xd, xdd = _trajectory_point(4.0)
    for name in ("ctc", "smc", "pc"):
        lin = margins.linearize_loop(setups.paper_controller(name), params, params, x, xd, xdd)
        cont = margins.summarize_loop("continuous", lin.loop, lin.eigenvalues)
        sampled = margins.summarize_loop("sampled", lin.loop_sampled, lin.eigenvalues_sampled)
        assert cont.stable and sampled.stable and sampled.spectral_radius < 1.0
        w_c = cont.crossover_of_min_phase_margin()
        loss = cont.min_phase_margin() - sampled.min_phase_margin()
        assert loss == pytest.approx(np.degrees(w_c * T / 2.0), rel=0.1)
        assert np.isfinite(min(x.gain_margin_high for x in sampled.loops))


def test_tde_has_only_a_sampled_loop_and_it_is_stable_with_the_exact_model():
    params = RobotParams.paper()
    x, xd, xdd = _trajectory_point(4.0)
    lin = margins.linearize_loop(setups.paper_controller("smc_tde"), params, params, x, xd, xdd)
    assert lin.loop is None and lin.controller is None
    assert np.abs(lin.eigenvalues_sampled).max() < 1.0
    # its internal state minus the "started" flag is differentiated: 18 controller states
    assert lin.digital[0].shape == (18, 18)


def test_ctc_with_the_exact_model_linearizes_to_the_pd_error_dynamics():
    params = RobotParams.paper()
    x, xd, xdd = _trajectory_point(3.0)
    lin = margins.linearize_loop(setups.paper_controller("ctc"), params, params, x, xd, xdd)
    gains = setups.paper_controller("ctc").gains
    kp, kd = gains.kp[0, 0], gains.kd[0, 0]
    # exact cancellation: ë = -Kp e - Kd ė, eigenvalues the roots of s² + kd s + kp (× 3)
    expected = np.sort(np.repeat(np.roots([1.0, kd, kp]).real, 3))
    np.testing.assert_allclose(np.sort(lin.eigenvalues.real), expected, rtol=1e-5)
    assert np.abs(lin.eigenvalues.imag).max() < 1e-5


@pytest.mark.parametrize("model_name", ["nominal", "upper"])
def test_pc_linearization_agrees_with_the_error_family(model_name):
    """The full linearization at a trajectory point against the Δ-form family of
    rspm_drake.analysis.robustness at the same Δ: the same closed loop up to the terms Δ-form drops
    (gradients of Ĥ, Ĉ, Ĝ along the trajectory, small against the PD gains)."""
    params = RobotParams.paper()
    model = params if model_name == "nominal" else perturbed(params, 1.3, 1.15)
    x, xd, xdd = _trajectory_point(4.0)
    lin = margins.linearize_loop(setups.paper_controller("pc"), params, model, x, xd, xdd)
    family = error_model.error_family("pc", _delta(params, model, x, xd)[None])
    fast = np.sort(np.abs(lin.eigenvalues))[-3:]
    np.testing.assert_allclose(fast, np.sort(np.abs(np.linalg.eigvals(family.A[0])))[-3:],
                               rtol=0.02)  # fmt: skip
    slow_lin = np.sort(lin.eigenvalues.real)[::-1][:3]
    slow_family = np.sort(np.linalg.eigvals(family.A[0]).real)[::-1][:3]
    tolerance = 1e-6 if model_name == "nominal" else 0.1
    np.testing.assert_allclose(slow_lin, slow_family, rtol=tolerance)


def test_literal_pc_linearization_is_marginal_at_zero_estimate():
    params = RobotParams.paper()
    x, xd, xdd = _trajectory_point(4.0)
    setup = setups.paper_controller("pc_literal")
    lin = margins.linearize_loop(setup, params, params, x, xd, xdd)
    # s(h) = h/eps at h = 0 makes etâ's effect vanish: three zero eigenvalues (integrators)
    assert np.sum(np.abs(lin.eigenvalues) < 1e-6) == 3
    assert np.sum(np.abs(np.abs(lin.eigenvalues_sampled) - 1.0) < 1e-9) == 3  # z = 1


def test_multiloop_disk_margin_says_why_when_slycot_is_missing():
    loop = _cubic_loop(2.0)
    value, note = margins.multiloop_disk_margin(loop)
    try:
        import slycot  # noqa: F401
    except ImportError:
        assert value is None and "slycot" in note
    else:
        assert value is not None and value > 0
