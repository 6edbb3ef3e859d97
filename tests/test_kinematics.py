"""Kinematics: reference values, loop closure, Jacobians vs finite differences, FK round trip."""

import itertools

import numpy as np
import pytest
from conftest import random_states
from numpy.testing import assert_allclose

from rspm_drake.errors import ConvergenceError, SingularityError, WorkspaceError
from rspm_drake.model import kinematics as kin

STEP = 1e-6  # central differences: truncation ~1e-12, rounding ~1e-10


def central_difference(f, x, direction):
    return (f(x + STEP * direction) - f(x - STEP * direction)) / (2.0 * STEP)


def test_reference_values_at_home(paper):
    state = kin.kinematic_state(paper, np.zeros(3))
    assert_allclose(np.degrees(state.theta), 57.2026, atol=5e-5)
    assert_allclose(state.J_sigma[0], [-0.189099, 0.878976, -0.477568], atol=1e-6)


def test_axes_satisfy_the_link_arcs_and_the_working_mode(robot):
    for x, _ in zip(*random_states(1, 50), strict=True):
        state = kin.kinematic_state(robot, x)
        assert_allclose(np.einsum("ij,ij->i", state.w, state.u), np.cos(robot.alpha1), atol=1e-14)
        assert_allclose(np.einsum("ij,ij->i", state.w, state.v), np.cos(robot.alpha2), atol=1e-13)
        assert_allclose(state.w, kin.intermediate_axes(robot, state.theta), atol=1e-15)
        assert_allclose(state.v, kin.platform_axes(robot, x), atol=1e-15)
        working_mode = np.einsum("ij,ij->i", np.cross(state.w, state.u), state.v)
        assert np.all(working_mode > 0.0)


def test_velocity_of_each_limb_closes_on_the_platform(robot):
    """omega = -Thetadot_i u_i + betadot_i w_i + zetadot_i v_i for every limb (§2)."""
    for x, xdot in zip(*random_states(2, 30), strict=True):
        s = kin.kinematic_state(robot, x, xdot)
        for i in range(3):
            chain = -s.theta_dot[i] * s.u[i] + s.beta_dot[i] * s.w[i] + s.zeta_dot[i] * s.v[i]
            assert_allclose(chain, s.omega, atol=1e-13)
        assert_allclose(s.J_sigma, s.J_a @ s.E, atol=1e-14)
        assert_allclose(s.J_theta @ s.theta_dot, s.J_x @ s.omega, atol=1e-13)


def test_euler_rate_matrix_matches_the_rotation_derivative():
    for x, xdot in zip(*random_states(3, 20, box_deg=80.0), strict=True):
        q_dot = central_difference(kin.rotation, x, xdot)
        omega_hat = q_dot @ kin.rotation(x).T
        omega = np.array([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]])
        assert_allclose(kin.euler_rate_matrix(x) @ xdot, omega, atol=1e-9)
        assert_allclose(kin.euler_from_rotation(kin.rotation(x)), x, atol=1e-13)


@pytest.mark.parametrize(
    ("jacobian", "angles"),
    [("J_sigma", "theta"), ("J_p", "beta"), ("J_zeta", "zeta")],
)
def test_jacobians_match_finite_differences_of_the_inverse_kinematics(robot, jacobian, angles):
    for x, _ in zip(*random_states(4, 40), strict=True):
        analytic = getattr(kin.kinematic_state(robot, x), jacobian)
        numeric = np.column_stack(
            [
                central_difference(lambda y: getattr(kin.kinematic_state(robot, y), angles), x, e)
                for e in np.eye(3)
            ]
        )
        assert_allclose(analytic, numeric, atol=2e-8)


@pytest.mark.parametrize("jacobian", ["J_sigma", "J_p", "J_zeta", "E"])
def test_jacobian_rates_match_finite_differences_along_the_motion(robot, jacobian):
    for x, xdot in zip(*random_states(5, 30), strict=True):
        rate = "E_dot" if jacobian == "E" else jacobian + "_dot"
        analytic = getattr(kin.kinematic_state(robot, x, xdot), rate)
        numeric = central_difference(
            lambda y: getattr(kin.kinematic_state(robot, y), jacobian), x, xdot
        )
        assert_allclose(analytic, numeric, atol=2e-8)


def test_forward_kinematics_inverts_the_inverse_over_the_30_degree_cube(paper):
    grid = np.radians(np.linspace(-30.0, 30.0, 7))
    worst = 0.0
    for x in itertools.product(grid, grid, grid):
        x = np.array(x)
        theta = kin.inverse_kinematics(paper, x)
        x_back = kin.forward_kinematics(paper, theta)
        worst = max(worst, np.abs(x_back - x).max())
        assert_allclose(kin.inverse_kinematics(paper, x_back), theta, atol=1e-12)
    assert worst < 1e-10


def test_forward_kinematics_warm_start_tracks_a_moving_pose(paper):
    x_previous = np.zeros(3)
    for t in np.linspace(0.0, 2.0, 50):
        x = np.radians([20 * np.sin(2 * t), 10 * np.sin(3 * t), 5 * np.cos(t) - 5])
        x_previous = kin.forward_kinematics(paper, kin.inverse_kinematics(paper, x), x_previous)
        assert_allclose(x_previous, x, atol=1e-11)


def test_forward_kinematics_of_impossible_joint_angles_fails_clearly(paper):
    with pytest.raises(ConvergenceError, match="did not converge"):
        kin.forward_kinematics(paper, np.radians([-120.0, -120.0, -120.0]))
    with pytest.raises(ValueError, match="NaN"):
        kin.forward_kinematics(paper, [np.nan, 0.0, 0.0])


def test_three_fold_symmetry_permutes_the_actuated_angles(paper):
    robot = paper  # the perturbed models' eta breaks the symmetry by design
    rz = kin.rotation([0.0, 0.0, np.radians(120.0)])
    for x, _ in zip(*random_states(6, 20, box_deg=20.0), strict=True):
        x_rotated = kin.euler_from_rotation(rz @ kin.rotation(x) @ rz.T)
        theta = kin.inverse_kinematics(robot, x)
        assert_allclose(kin.inverse_kinematics(robot, x_rotated), np.roll(theta, -1), atol=1e-12)


def _boundary_pose(paper, direction):
    """Bisect along a ray from home to the first unreachable orientation (a serial singularity)."""
    inside, outside = 0.0, 1.0
    while not _unreachable(paper, outside * direction):
        outside *= 2.0
    for _ in range(60):
        middle = 0.5 * (inside + outside)
        inside, outside = (
            (inside, middle) if _unreachable(paper, middle * direction) else (middle, outside)
        )
    return inside * direction


def _unreachable(paper, x):
    try:
        kin.kinematic_state(paper, x, check=False)
    except WorkspaceError:
        return True
    return False


def test_unreachable_orientation_names_the_limb_and_the_pose(paper):
    with pytest.raises(WorkspaceError, match=r"\(45\.000°, 45\.000°, 45\.000°\).*limb 2"):
        kin.inverse_kinematics(paper, np.radians([45.0, 45.0, 45.0]))


def test_the_workspace_boundary_is_a_serial_singularity(paper):
    x = _boundary_pose(paper, np.radians([45.0, 45.0, 45.0]))
    measures = kin.singularity_measures(paper, x)
    assert measures["serial"] < kin.SERIAL_SINGULARITY_TOL
    with pytest.raises(SingularityError, match="serial singularity: limb 2"):
        kin.inverse_kinematics(paper, x)


def test_parallel_singularity_check_detects_a_rank_deficient_jx():
    j_x = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 1e-9]])
    with pytest.raises(SingularityError, match="parallel singularity"):
        kin.check_singularity(np.ones(3), j_x, np.zeros(3))


def test_non_finite_and_malformed_inputs_are_value_errors(paper):
    with pytest.raises(ValueError, match="NaN or inf"):
        kin.inverse_kinematics(paper, [0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="shape"):
        kin.inverse_kinematics(paper, [0.0, 0.0])


def test_operating_box_and_conditioning_are_checked_before_motion(paper):
    kin.check_operating_pose(paper, np.radians([30.0, -30.0, 30.0]))
    with pytest.raises(WorkspaceError, match="operating box: \\|theta\\|"):
        kin.check_operating_pose(paper, np.radians([0.0, 31.0, 0.0]))
    with pytest.raises(WorkspaceError, match="badly conditioned"):
        kin.check_operating_pose(paper, np.radians([35.0, 35.0, 35.0]), box_deg=40, cond_limit=8)


def test_workspace_map_agrees_with_pointwise_kinematics(paper):
    grid = [-40.0, 0.0, 40.0]
    wmap = kin.workspace_map(paper, grid, grid, [-40.0, 45.0])
    for i, j, k in itertools.product(range(3), range(3), range(2)):
        x = np.radians([grid[i], grid[j], [-40.0, 45.0][k]])
        if wmap.reachable[i, j, k]:
            expected = np.linalg.cond(kin.jacobian_sigma(paper, x))
            assert wmap.cond[i, j, k] == pytest.approx(expected, rel=1e-10)
        else:
            assert _unreachable(paper, x) or kin.singularity_measures(paper, x)["serial"] < 1e-3
    assert wmap.reachable[1, 1, 0] and not wmap.reachable.all()
