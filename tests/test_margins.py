"""Margins and linearizations: known SISO answers, decoupled MIMO, exact CTC cancellation,
agreement with the error-dynamics families and with the control laws of rspm_drake."""

import control
import numpy as np
import pytest

from analysis import margins, robustness
from analysis.lyapunov import BacksteppingGains
from rspm_drake import control_laws
from rspm_drake.errors import ParameterError
from rspm_drake.params import RobotParams, perturbed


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


def _trajectory_point(t: float):
    _, x, xd, xdd = robustness.paper_trajectories(np.array([t]))[0]
    return x[0], xd[0], xdd[0]


def test_ctc_with_the_exact_model_linearizes_to_the_pd_error_dynamics():
    params = RobotParams.paper()
    x, xd, xdd = _trajectory_point(3.0)
    lin = margins.linearize_loop("ctc", params, params, x, xd, xdd)
    # exact cancellation: ë = -Kp e - Kd ė, eigenvalues the roots of s² + 225 s + 225 (× 3)
    expected = np.sort(np.repeat(np.roots([1.0, 225.0, 225.0]).real, 3))
    np.testing.assert_allclose(np.sort(lin.eigenvalues.real), expected, rtol=1e-5)
    assert np.abs(lin.eigenvalues.imag).max() < 1e-5


@pytest.mark.parametrize("model_name", ["nominal", "upper"])
def test_pc_linearization_agrees_with_the_error_family(model_name):
    """The full linearization at a trajectory point against the Δ-form family of
    analysis.robustness at the same Δ: the same closed loop up to the terms Δ-form drops
    (gradients of Ĥ, Ĉ, Ĝ along the trajectory, small against the PD gains)."""
    params = RobotParams.paper()
    model = params if model_name == "nominal" else perturbed(params, 1.3, 1.15)
    x, xd, xdd = _trajectory_point(4.0)
    lin = margins.linearize_loop("pc", params, model, x, xd, xdd)
    from rspm_drake.dynamics import task_space_dynamics

    delta = np.linalg.solve(task_space_dynamics(params, x, xd)[0],
                            task_space_dynamics(model, x, xd)[0])  # fmt: skip
    family = robustness.error_family("pc", delta[None])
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
    lin = margins.linearize_loop("pc", params, params, x, xd, xdd, variant="literal")
    # s(h) = h/eps at h = 0 makes etâ's effect vanish: three zero eigenvalues (integrators)
    assert np.sum(np.abs(lin.eigenvalues) < 1e-6) == 3


def test_multiloop_disk_margin_says_why_when_slycot_is_missing():
    loop = _cubic_loop(2.0)
    value, note = margins.multiloop_disk_margin(loop)
    try:
        import slycot  # noqa: F401
    except ImportError:
        assert value is None and "slycot" in note
    else:
        assert value is not None and value > 0


def test_unknown_law_is_refused():
    params = RobotParams.paper()
    with pytest.raises(ParameterError, match="law"):
        margins.linearize_loop("smc_tde", params, params, np.zeros(3), np.zeros(3), np.zeros(3))


# -- the laws' equations against rspm_drake.control_laws ------------------------------------------


@pytest.mark.parametrize(
    "kind, variant", [("ctc", "proof"), ("smc", "proof"), ("pc", "proof"), ("pc", "literal")]
)
def test_reference_laws_agree_with_rspm_drake_control_laws(kind, variant):
    params = RobotParams.paper()
    model = perturbed(params, 1.3, 1.15)
    spec = robustness.paper_controller(kind)
    law = control_laws.get_law(kind)
    gains = law.gains_type(variant=variant) if kind == "pc" else law.gains_type()
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, x_d = np.radians(rng.uniform(-20, 20, (2, 3)))
        xdot, xdot_d, xddot_d = rng.uniform(-1, 1, (3, 3))
        eta_hat = rng.uniform(-2, 2, 3) if kind == "pc" else None
        state = eta_hat if kind == "pc" else law.initial_state()
        desired = control_laws.Desired(x_d, xdot_d, xddot_d)
        tau, _ = law(model, gains, x, xdot, desired, state, 1e-3)
        mine = margins.reference_torque(spec, model, x, xdot, x_d, xdot_d, xddot_d, eta_hat,
                                        variant)  # fmt: skip
        np.testing.assert_allclose(mine, tau, rtol=1e-11, atol=1e-11)


def test_backstepping_p_agrees_with_rspm_drake_control_laws():
    gains = BacksteppingGains()
    np.testing.assert_allclose(
        gains.P, control_laws.solve_backstepping_lyapunov(gains.backstepping, gains.upsilon),
        atol=1e-14,
    )  # fmt: skip
