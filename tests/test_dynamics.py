"""Explicit dynamics: the identities of rspm-model.md §4, the literal Eq. (35), and Drake."""

import numpy as np
import pytest
from conftest import random_states
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from rspm_drake.errors import WorkspaceError
from rspm_drake.model import dynamics as dyn
from rspm_drake.model import kinematics as kin
from rspm_drake.model.multibody import make_tree_model

STEP = 1e-6


def task_mass(params, x):
    h, _, _ = dyn.task_space_dynamics(params, x, np.zeros(3))
    return kin.jacobian_sigma(params, x).T @ h


def test_reference_values_at_home(paper):
    h, c, g = dyn.task_space_dynamics(paper, np.zeros(3), np.zeros(3))
    assert_allclose(g, 0.626753, atol=1e-6)
    assert_allclose(h[0], [-0.008111, 0.037703, -0.027689], atol=1e-6)
    assert_allclose(c, 0.0, atol=1e-15)  # C is linear in xdot


def test_task_space_mass_matrix_is_symmetric_positive_definite(robot):
    xs, xds = random_states(10, 300, box_deg=30.0)
    h, _, _, js = dyn.task_space_dynamics_batch(robot, xs, xds, return_jacobian=True)
    mass = np.einsum("nji,njk->nik", js, h)
    assert_allclose(mass, mass.transpose(0, 2, 1), rtol=0, atol=1e-14)
    assert np.linalg.eigvalsh(mass).min() > 0.0
    # H itself lives in actuator space and is not symmetric.
    assert np.abs(h - h.transpose(0, 2, 1)).max() > 1e-3


def test_gravity_is_the_gradient_of_the_potential_energy(robot):
    for x, _ in zip(*random_states(11, 30), strict=True):
        _, _, g = dyn.task_space_dynamics(robot, x, np.zeros(3))
        gradient = [
            (dyn.potential_energy(robot, x + STEP * e) - dyn.potential_energy(robot, x - STEP * e))
            / (2 * STEP)
            for e in np.eye(3)
        ]
        assert_allclose(kin.jacobian_sigma(robot, x).T @ g, gradient, rtol=1e-7, atol=1e-9)


def test_coriolis_term_equals_the_lagrangian_one(robot):
    """J_sigma^T C xdot = Mdot xdot - 1/2 d/dx (xdot^T M xdot), M = J_sigma^T H."""
    for x, xdot in zip(*random_states(12, 30), strict=True):
        _, c, _ = dyn.task_space_dynamics(robot, x, xdot)
        m_dot = (task_mass(robot, x + STEP * xdot) - task_mass(robot, x - STEP * xdot)) / (2 * STEP)
        d_kinetic = [
            0.5
            * xdot
            @ (task_mass(robot, x + STEP * e) - task_mass(robot, x - STEP * e))
            @ xdot
            / (2 * STEP)
            for e in np.eye(3)
        ]
        lagrangian = m_dot @ xdot - np.array(d_kinetic)
        ours = kin.jacobian_sigma(robot, x).T @ c @ xdot
        assert_allclose(ours, lagrangian, rtol=1e-6, atol=1e-9)


def test_power_balance_along_a_forced_simulation(paper):
    """d(T + V)/dt = tau . Thetadot: energy gained equals the motors' work, to 1e-8."""

    def tau(t, x):  # gravity compensation plus sinusoids: the robot swings without falling
        gravity = dyn.task_space_dynamics(paper, x, np.zeros(3))[2]
        return gravity + 0.03 * np.sin(np.array([7.0, 9.0, 11.0]) * t)

    def rhs(t, s):
        x, xdot = s[:3], s[3:6]
        xddot = dyn.forward_dynamics(paper, x, xdot, tau(t, x))
        power = tau(t, x) @ kin.jacobian_sigma(paper, x) @ xdot
        return np.concatenate([xdot, xddot, [power]])

    s0 = np.zeros(7)
    sol = solve_ivp(rhs, (0.0, 1.0), s0, method="DOP853", rtol=1e-11, atol=1e-12)
    assert sol.success
    x1, xdot1, work = sol.y[:3, -1], sol.y[3:6, -1], sol.y[6, -1]
    assert np.abs(x1).max() > np.radians(2.0)  # the robot really moved
    energy = lambda x, xd: dyn.kinetic_energy(paper, x, xd) + dyn.potential_energy(paper, x)  # noqa: E731
    gained = energy(x1, xdot1) - energy(np.zeros(3), np.zeros(3))
    assert gained == pytest.approx(work, rel=1e-8, abs=1e-10)


def test_three_fold_symmetry_permutes_gravity(paper):
    rz = kin.rotation([0.0, 0.0, np.radians(120.0)])
    for x, _ in zip(*random_states(13, 20, box_deg=20.0), strict=True):
        x_rotated = kin.euler_from_rotation(rz @ kin.rotation(x) @ rz.T)
        _, _, g = dyn.task_space_dynamics(paper, x, np.zeros(3))
        _, _, g_rotated = dyn.task_space_dynamics(paper, x_rotated, np.zeros(3))
        assert_allclose(g_rotated, np.roll(g, -1), rtol=1e-12, atol=1e-14)


def test_fast_kernel_equals_the_literal_equation_35(robot):
    """H, C, G from the 42 x 3 J, block M and W and J^T AT = J_sigma^T, assembled in numpy."""
    for x, xdot in zip(*random_states(14, 10), strict=True):
        j, j_dot = dyn.twist_jacobian(robot, x, xdot)
        m, w = dyn.block_inertia(robot, x, xdot)
        js = kin.jacobian_sigma(robot, x)
        # ^A T: the moment -tau_i u_i on proximal i; J^T AT must equal J_sigma^T.
        at = np.zeros((42, 3))
        u = kin.actuated_axes(robot)
        for i in range(3):
            at[12 * i : 12 * i + 3, i] = -u[i]
        assert_allclose(j.T @ at, js.T, atol=1e-14)
        jt_at_inv = np.linalg.inv(j.T @ at)
        h, c, g = dyn.task_space_dynamics(robot, x, xdot)
        assert_allclose(h, jt_at_inv @ j.T @ m @ j, rtol=1e-12, atol=1e-15)
        assert_allclose(c, jt_at_inv @ (j.T @ w @ m @ j + j.T @ m @ j_dot), rtol=1e-12, atol=1e-15)
        assert_allclose(g, -jt_at_inv @ j.T @ dyn.gravity_wrench(robot), rtol=1e-12, atol=1e-15)


def test_twist_jacobian_rate_is_exact(robot):
    for x, xdot in zip(*random_states(15, 20), strict=True):
        _, j_dot = dyn.twist_jacobian(robot, x, xdot)
        numeric = (dyn.twist_jacobian(robot, x + STEP * xdot)[0]
                   - dyn.twist_jacobian(robot, x - STEP * xdot)[0]) / (2 * STEP)  # fmt: skip
        assert_allclose(j_dot, numeric, atol=2e-8)


def test_batch_equals_single(robot):
    xs, xds = random_states(16, 64)
    h, c, g = dyn.task_space_dynamics_batch(robot, xs, xds)
    for n in range(len(xs)):
        single = dyn.task_space_dynamics(robot, xs[n], xds[n])
        for batch, one in zip((h[n], c[n], g[n]), single, strict=True):
            assert_allclose(batch, one, rtol=0, atol=0)


def test_jacobian_batch_equals_the_dynamics_batch(robot):
    xs, xds = random_states(19, 64, box_deg=30.0)
    js_dynamics = dyn.task_space_dynamics_batch(robot, xs, xds, return_jacobian=True)[3]
    assert_allclose(dyn.jacobian_sigma_batch(robot, xs), js_dynamics, rtol=0, atol=1e-15)


def test_jacobian_batch_names_the_first_unreachable_row_and_limb(paper):
    xs, xds = random_states(19, 64, box_deg=30.0)
    far = xs.copy()
    far[5] = np.radians([-87.0, -60.3, 7.2])  # limbs 1 and 3 have no root
    far[9] = np.radians([45.0, 45.0, 45.0])
    with pytest.raises(WorkspaceError) as from_dynamics:
        dyn.task_space_dynamics_batch(paper, far, xds)
    with pytest.raises(WorkspaceError) as from_kinematics:
        dyn.jacobian_sigma_batch(paper, far)
    assert str(from_kinematics.value) == str(from_dynamics.value)
    assert str(from_kinematics.value).startswith("X[5]: ")
    assert "limb 1 " in str(from_kinematics.value)


def test_drake_tree_projected_by_the_natural_orthogonal_complement(robot):
    """S^T M S = J_s^T H, S^T (M Sdot xdot + bias) = J_s^T C xdot, -S^T tau_g = J_s^T G."""
    model = make_tree_model(robot)
    xs, xds = random_states(17, 200)
    h, c, g, js = dyn.task_space_dynamics_batch(robot, xs, xds, return_jacobian=True)
    for n in range(len(xs)):
        state = kin.kinematic_state(robot, xs[n], xds[n])
        m_tree, c_tree, g_tree = model.projected_dynamics(state)
        jt = js[n].T
        for tree, ours in ((m_tree, jt @ h[n]), (c_tree, jt @ c[n] @ xds[n]), (g_tree, jt @ g[n])):
            assert np.abs(tree - ours).max() <= 1e-8 * np.abs(tree).max()


def test_drake_tree_reproduces_the_platform_pose_and_closes_the_open_loops(paper):
    model = make_tree_model(paper)
    home_v = kin.kinematic_state(paper, np.zeros(3)).v
    home_rotations, _ = dyn.body_poses(paper, np.zeros(3))
    for x, xdot in zip(*random_states(18, 20), strict=True):
        state = kin.kinematic_state(paper, x, xdot)
        model.set_state(state)
        plant, ctx = model.plant, model.context
        x_mp = plant.EvalBodyPoseInWorld(ctx, model.tree.bodies["mp"])
        assert_allclose(x_mp.rotation().matrix(), state.Q, atol=1e-14)
        omega = plant.EvalBodySpatialVelocityInWorld(ctx, model.tree.bodies["mp"]).rotational()
        assert_allclose(omega, state.omega, atol=1e-14)
        for i in (1, 2):  # distal 2 and 3 carry v_i to where the MP has it: the loop is closed
            r_wd = plant.EvalBodyPoseInWorld(ctx, model.tree.bodies[f"distal_{i + 1}"]).rotation()
            v_in_distal = home_rotations[2 * i + 1].T @ home_v[i]
            assert_allclose(r_wd.matrix() @ v_in_distal, state.v[i], atol=1e-14)


def test_forward_dynamics_inverts_the_equation_of_motion(robot):
    rng = np.random.default_rng(19)
    for x, xdot in zip(*random_states(19, 20), strict=True):
        tau, d, m = rng.normal(size=(3, 3))
        xddot = dyn.forward_dynamics(robot, x, xdot, tau, joint_disturbance=d, platform_moment=m)
        h, c, g = dyn.task_space_dynamics(robot, x, xdot)
        j_a_inv_t = dyn.actuator_moment_map(robot, x)
        assert_allclose(h @ xddot + c @ xdot + g, tau + d + j_a_inv_t @ m, atol=1e-12)
        # The moment map preserves power: m . omega = (J_a^-T m) . Thetadot.
        state = kin.kinematic_state(robot, x, xdot)
        assert (j_a_inv_t @ m) @ state.theta_dot == pytest.approx(m @ state.omega, rel=1e-12)


def test_bad_states_raise_named_errors(paper):
    with pytest.raises(ValueError, match=r"xdot .* NaN"):
        dyn.task_space_dynamics(paper, np.zeros(3), [np.nan, 0.0, 0.0])
    with pytest.raises(WorkspaceError, match="limb 2"):
        dyn.task_space_dynamics(paper, np.radians([45.0, 45.0, 45.0]), np.zeros(3))
    xs = np.zeros((5, 3))
    xs[3] = np.radians([45.0, 45.0, 45.0])
    with pytest.raises(WorkspaceError, match=r"X\[3\]"):
        dyn.task_space_dynamics_batch(paper, xs, np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"X\[1\]"):
        dyn.task_space_dynamics_batch(paper, [[0, 0, 0], [0, np.nan, 0]], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="shape"):
        dyn.task_space_dynamics_batch(paper, np.zeros((4, 3)), np.zeros((3, 3)))


def test_dynamics_terms_rates_and_moment_map(robot):
    """H-dot against a central difference of H along xdot; J_a^-T from J_sigma and E."""
    for x, xdot in zip(*random_states(20, 20), strict=True):
        terms = dyn.dynamics_terms(robot, x, xdot)
        h_plus = dyn.task_space_dynamics(robot, x + STEP * xdot, xdot)[0]
        h_minus = dyn.task_space_dynamics(robot, x - STEP * xdot, xdot)[0]
        assert_allclose(terms.H_dot, (h_plus - h_minus) / (2 * STEP), atol=1e-9)
        js_plus = kin.jacobian_sigma(robot, x + STEP * xdot)
        js_minus = kin.jacobian_sigma(robot, x - STEP * xdot)
        assert_allclose(terms.J_sigma_dot, (js_plus - js_minus) / (2 * STEP), atol=2e-8)
        assert_allclose(terms.moment_map, dyn.actuator_moment_map(robot, x), atol=1e-12)
