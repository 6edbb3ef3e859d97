"""Margins and linearizations: known SISO answers (continuous and sampled), decoupled MIMO,
exact CTC cancellation, agreement with the error-dynamics families of
rspm_drake.analysis.robustness; multiloop disk margins against single loops, python-control's
documented coupled example and an independent μ, and without slycot."""

import sys

import control
import control.exception
import control.margins
import numpy as np
import pytest
from scipy.linalg import block_diag, expm
from scipy.optimize import brentq, minimize_scalar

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


# -- multiloop (MIMO) disk margins --------------------------------------------------------------
def _balanced_disk_margin(loop_values: np.ndarray) -> np.ndarray:
    """The SISO balanced disk margin at each frequency from L itself: 1/abs(S - 1/2) =
    2 abs(1 + L) / abs(1 - L) (S = 1/(1 + L)), independent of python-control."""
    return 2.0 * np.abs(1.0 + loop_values) / np.abs(1.0 - loop_values)


def _decoupled_cubic_loops(gains) -> control.StateSpace:
    """diag(k_i / (s + 1)³): three channels that do not see each other."""
    blocks = [control.ss(control.tf([k], [1.0, 3.0, 3.0, 1.0])) for k in gains]
    return control.ss(
        block_diag(*(np.asarray(x.A) for x in blocks)),
        block_diag(*(np.asarray(x.B) for x in blocks)),
        block_diag(*(np.asarray(x.C) for x in blocks)),
        np.zeros((len(gains), len(gains))),
    )


def test_multiloop_disk_margin_of_a_decoupled_loop_is_the_smallest_single_loop_one():
    """A diagonal L: μ over three complex scalars of a diagonal matrix is its largest entry,
    so frequency by frequency the multiloop α is the smallest single-loop α, and on the same
    grid their minima agree to rounding (1e-9 relative leaves AB13MD's iteration room; the
    grid's own error, up to ~1e-4 of α here, is the same for both and does not enter)."""
    pytest.importorskip("slycot")
    gains = (2.0, 6.0, 4.0)  # the middle channel has the smallest margin
    loop = _decoupled_cubic_loops(gains)
    omega = margins.default_frequencies(loop)
    multiloop, note = margins.multiloop_disk_margin(loop, omega)
    assert multiloop is not None, note
    single = margins.loop_at_a_time(loop, omega)
    reference = [_balanced_disk_margin(k / (1j * omega + 1.0) ** 3) for k in gains]
    for row, alpha in zip(single, reference, strict=True):
        assert row.disk_margin == pytest.approx(alpha.min(), rel=1e-9)
    assert multiloop.disk_margin == pytest.approx(min(x.disk_margin for x in single), rel=1e-9)
    assert multiloop.disk_margin == pytest.approx(reference[1].min(), rel=1e-9)
    assert multiloop.frequency == omega[np.argmin(reference[1])]
    # the gain and phase margins of the balanced disk: from α, and as python-control's SISO
    gain_db, phase_deg = margins.disk_implied_margins(multiloop.disk_margin)
    assert multiloop.gain_margin_db == pytest.approx(gain_db, rel=1e-9)
    assert multiloop.phase_margin_deg == pytest.approx(phase_deg, rel=1e-9)
    assert multiloop.gain_margin_db == pytest.approx(single[1].disk_gain_margin, rel=1e-9)
    assert multiloop.phase_margin_deg == pytest.approx(single[1].disk_phase_margin, rel=1e-9)


def _spinning_body_loop(controller: np.ndarray) -> control.StateSpace:
    """python-control's MIMO disk-margin example, broken at the plant input as this module
    breaks the robot's loops: P = ss([[0, 10], [-10, 0]], I, [[1, 10], [-10, 1]], 0), y = P u,
    tau = K y, L = -(-K C)(sI - A)⁻¹ B = K P (``actuator_loop`` with the full state measured
    and D_c = -K C)."""
    a, c = np.array([[0.0, 10.0], [-10.0, 0.0]]), np.array([[1.0, 10.0], [-10.0, 1.0]])
    static = (np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), -controller @ c)
    return margins.actuator_loop((a, np.eye(2)), static)


def _exact_two_block_mu(matrix: np.ndarray) -> float:
    """μ of a 2×2 matrix over two complex scalars: for at most three complex blocks μ equals
    its D-scaled upper bound inf_d σ̄(D M D⁻¹), D = diag(d, 1), convex in log d."""

    def scaled(log_d):
        d = np.diag([np.exp(log_d), 1.0])
        return np.linalg.svd(d @ matrix @ np.linalg.inv(d), compute_uv=False)[0]

    return float(minimize_scalar(scaled, bounds=(-20.0, 20.0), method="bounded").fun)


def test_multiloop_disk_margin_of_the_coupled_example_matches_python_controls_values():
    """Reference values: python-control's control/tests/margin_test.py, test_mimo_disk_margin
    (the system of its examples/disk_margins.py, the grid logspace(-1, 3, 1001)): at the plant
    input DM = 0.3754, disk-based GM 3.3 dB, PM 21.26°. python-control asserts them to
    atol 0.1; its own μ bound gives α = 0.3770 on that grid, which the exact two-block μ
    below confirms, so the documented 0.3754 is 0.4 % low and held here to 2e-3: tight
    enough to tell the balanced margin from the S-based one (skew 1: 0.370) or the loop
    with the controller transposed (unstable)."""
    pytest.importorskip("slycot")
    omega = np.logspace(-1, 3, 1001)
    loop = _spinning_body_loop(np.array([[1.0, -2.0], [0.0, 1.0]]))
    multiloop, note = margins.multiloop_disk_margin(loop, omega)
    assert multiloop is not None, note
    assert multiloop.disk_margin == pytest.approx(0.3754, abs=2e-3)
    assert multiloop.gain_margin_db == pytest.approx(3.3, abs=0.05)
    assert multiloop.phase_margin_deg == pytest.approx(21.26, abs=0.1)
    # independently: α = 1 / max_ω μ(S - I/2) with μ by its D-scaling, exact for two blocks;
    # S = (I + L)⁻¹ = I - C (jωI - (A - BC))⁻¹ B, regular on the axis (A - BC is stable, while
    # A has poles ±10j on the grid)
    a, b, c = (np.asarray(m) for m in (loop.A, loop.B, loop.C))
    closed = a - b @ c
    mu = [
        _exact_two_block_mu(
            0.5 * np.eye(2) - c @ np.linalg.solve(1j * w * np.eye(len(a)) - closed, b)
        )
        for w in omega
    ]
    assert multiloop.disk_margin == pytest.approx(1.0 / max(mu), rel=1e-6)
    # the example's point: each loop alone tolerates far more (α near 2) than both at once
    assert min(row.disk_margin for row in margins.loop_at_a_time(loop, omega)) > 4.0 * 0.3754
    # the controller transposed closes an unstable loop: no disk margin to give
    swapped, why = margins.multiloop_disk_margin(
        _spinning_body_loop(np.array([[1.0, 0.0], [-2.0, 1.0]])), omega
    )
    assert swapped is None and why == margins.NOT_STABLE


def test_sampled_multiloop_disk_margin_of_decoupled_loops_is_the_smallest_single_loop_one():
    """Three ZOH double integrators under sampled PD laws of different gains, one per
    channel; the reference is the closed form of each channel's L(z) (see
    ``_double_integrator_sweep``) on z = e^{jωT}, up to the Nyquist frequency."""
    pytest.importorskip("slycot")
    laws = ((225.0, 225.0), (2000.0, 100.0), (520.0, 520.0))
    a = block_diag(*[np.array([[0.0, 1.0], [0.0, 0.0]])] * 3)
    b = block_diag(*[np.array([[0.0], [1.0]])] * 3)
    gains = block_diag(*(np.array([[kp, kd]]) for kp, kd in laws))
    law = (np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((3, 0)), -gains)
    loop = margins.actuator_loop(margins.sample_plant(a, b, T), law, T)
    assert loop.dt == T
    omega = margins.default_frequencies(loop)
    multiloop, note = margins.multiloop_disk_margin(loop, omega)
    assert multiloop is not None, note
    z = np.exp(1j * omega * T)
    reference = [
        _balanced_disk_margin(kp * T * T * (z + 1.0) / (2.0 * (z - 1.0) ** 2) + kd * T / (z - 1.0))
        for kp, kd in laws
    ]
    single = margins.loop_at_a_time(loop, omega)
    for row, alpha in zip(single, reference, strict=True):
        assert row.disk_margin == pytest.approx(alpha.min(), rel=1e-9)
    worst = int(np.argmin([alpha.min() for alpha in reference]))
    assert worst != 0  # the test would not see a margin read from the first channel only
    assert multiloop.disk_margin == pytest.approx(reference[worst].min(), rel=1e-9)
    assert multiloop.frequency == omega[np.argmin(reference[worst])]


def _without_slycot(monkeypatch) -> None:
    """The process as it is where slycot is not installed: ``import slycot`` fails, and
    python-control has no AB13MD and knows slycot is missing (it caches that check)."""
    monkeypatch.setitem(sys.modules, "slycot", None)
    monkeypatch.setattr(control.margins, "ab13md", None)
    monkeypatch.setattr(control.exception, "slycot_installed", False)


def test_without_slycot_multiloop_margins_say_why_and_the_rest_runs(monkeypatch):
    params = RobotParams.paper()
    x, xd, xdd = _trajectory_point(4.0)
    lin = margins.linearize_loop(setups.paper_controller("ctc"), params, params, x, xd, xdd)
    loops = {
        "continuous": (lin.loop, lin.eigenvalues),
        "sampled": (lin.loop_sampled, lin.eigenvalues_sampled),
    }
    installed = {kind: margins.summarize_loop(kind, *loop) for kind, loop in loops.items()}
    _without_slycot(monkeypatch)
    assert not margins.slycot_importable()
    value, note = margins.multiloop_disk_margin(_decoupled_cubic_loops((2.0, 6.0, 4.0)))
    assert value is None and note == margins.SLYCOT_MISSING
    assert "slycot is not importable (pip install 'slycot>=0.7')" in note
    for kind, loop in loops.items():
        summary = margins.summarize_loop(kind, *loop)
        assert summary.multiloop is None and summary.multiloop_note == margins.SLYCOT_MISSING
        assert summary.stable and len(summary.loops) == 3
        # the loop-at-a-time margins do not need slycot: the same as with it, where it is
        for row, reference in zip(summary.loops, installed[kind].loops, strict=True):
            assert row.disk_margin == pytest.approx(reference.disk_margin, rel=1e-9)
            assert row.phase_margin == pytest.approx(reference.phase_margin, rel=1e-6)
            assert row.check_phase_margin == pytest.approx(reference.check_phase_margin, rel=1e-9)


def test_multiloop_disk_margin_is_none_for_a_loop_that_is_not_stable():
    pytest.importorskip("slycot")
    unstable = control.ss(control.tf([1.0], [1.0, -1.0]))  # 1/(s - 1): closed pole at 0
    value, note = margins.multiloop_disk_margin(unstable)
    assert value is None and note == margins.NOT_STABLE
    stable = control.ss(control.tf([4.0], [1.0, -1.0]))  # closed pole at -3
    value, _ = margins.multiloop_disk_margin(stable)
    assert value is not None and value.disk_margin > 0.0


def test_box_corners_are_the_four_scale_combinations():
    corners = margins.box_corners((0.3, 0.15))
    assert sorted(corners) == sorted([(1.3, 1.15), (1.3, 0.85), (0.7, 1.15), (0.7, 0.85)])
