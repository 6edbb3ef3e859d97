"""``rspm selfcheck``: the model's conventions, identities and Drake agreement in one table."""

from __future__ import annotations

import time

import numpy as np

from rspm_drake.model import dynamics, kinematics
from rspm_drake.model.multibody import make_tree_model
from rspm_drake.model.params import RobotParams


# rspm-model.md §4 reference values at x = 0.
def _home_dynamics(params):
    return dynamics.task_space_dynamics(params, np.zeros(3), np.zeros(3))


REFERENCE = {
    "Theta_i at home (deg)": (lambda p: np.degrees(kinematics.inverse_kinematics(p, np.zeros(3))),
                              np.full(3, 57.2026), 1e-4),
    "G at home (N·m)": (lambda p: _home_dynamics(p)[2],
                        np.full(3, 0.626753), 1e-6),
    "J_sigma row 1 at home": (lambda p: kinematics.jacobian_sigma(p, np.zeros(3))[0],
                              np.array([-0.189099, 0.878976, -0.477568]), 1e-6),
    "H row 1 at home (kg·m²)": (lambda p: _home_dynamics(p)[0][0],
                                np.array([-0.008111, 0.037703, -0.027689]), 1e-6),
}  # fmt: skip


def _random_states(rng, n, box_deg=25.0):
    return np.radians(rng.uniform(-box_deg, box_deg, (n, 3))), rng.uniform(-1.0, 1.0, (n, 3))


def run_selfcheck(robot: str | None = None, n_poses: int = 200, seed: int = 0) -> int:
    """``rspm selfcheck``: check the robot of ``robot`` (default: the paper's) against its
    reference values, its identities and Drake at ``n_poses`` seeded poses; print a table.

    Returns 0 when every check passes, 1 otherwise.

    Parameters
    ----------
    robot : str, optional
        Path of a robot description file (default: the paper's robot, which alone is also
        checked against the reference values of rspm-model.md §4).
    n_poses : int
        How many random states (x in the ±25° cube, xdot in [-1, 1] rad/s per angle) test
        the identities and Drake; FK and the Jacobian are tested on the first 50.
    seed : int
        Seed of the random states.
    """
    params = RobotParams.from_yaml(robot) if robot else RobotParams.paper()
    rng = np.random.default_rng(seed)
    rows = []  # (check, measured, limit, passed)

    if robot is None:
        for name, (compute, expected, tol) in REFERENCE.items():
            err = float(np.abs(compute(params) - expected).max())
            rows.append((name, err, tol, err <= tol))

    xs, xds = _random_states(rng, n_poses)
    fk_err = jac_err = 0.0
    for x in xs[:50]:
        theta = kinematics.inverse_kinematics(params, x)
        fk_err = max(fk_err, np.abs(kinematics.forward_kinematics(params, theta) - x).max())
        step = 1e-6
        fd = np.column_stack(
            [
                (kinematics.inverse_kinematics(params, x + step * e)
                 - kinematics.inverse_kinematics(params, x - step * e)) / (2 * step)
                for e in np.eye(3)
            ]
        )  # fmt: skip
        jac_err = max(jac_err, np.abs(fd - kinematics.jacobian_sigma(params, x)).max())
    rows.append(("FK(IK(x)) - x, ±25° cube (rad)", fk_err, 1e-10, fk_err <= 1e-10))
    rows.append(("J_sigma - central difference of IK", jac_err, 1e-7, jac_err <= 1e-7))

    h, c, g, js = dynamics.task_space_dynamics_batch(params, xs, xds, return_jacobian=True)
    mass = np.einsum("nji,njk->nik", js, h)
    asym = float(np.abs(mass - mass.transpose(0, 2, 1)).max() / np.abs(mass).max())
    min_eig = float(np.linalg.eigvalsh(0.5 * (mass + mass.transpose(0, 2, 1))).min())
    rows.append(("asymmetry of J_sigma^T H (relative)", asym, 1e-12, asym <= 1e-12))
    rows.append(("min eigenvalue of J_sigma^T H (kg·m², > 0)", min_eig, 0.0, min_eig > 0.0))

    model = make_tree_model(params)
    drake_err = 0.0
    for s in range(n_poses):
        state = kinematics.kinematic_state(params, xs[s], xds[s])
        m_tree, c_tree, g_tree = model.projected_dynamics(state)
        jt = js[s].T
        for tree, ours in ((m_tree, jt @ h[s]), (c_tree, jt @ c[s] @ xds[s]), (g_tree, jt @ g[s])):
            drake_err = max(drake_err, float(np.abs(tree - ours).max() / np.abs(tree).max()))
    rows.append((f"Drake tree NOC vs explicit ({n_poses} poses, rel.)", drake_err, 1e-8,
                 drake_err <= 1e-8))  # fmt: skip

    start = time.perf_counter()
    repeats = 2000
    for s in range(repeats):
        dynamics.task_space_dynamics(params, xs[s % n_poses], xds[s % n_poses])
    per_call_us = (time.perf_counter() - start) / repeats * 1e6

    print(f"rspm-drake self-check: {'paper robot' if robot is None else robot}")
    print(f"{'check':<52} {'measured':>12} {'limit':>10}  result")
    for name, measured, limit, passed in rows:
        print(f"{name:<52} {measured:>12.3e} {limit:>10.1e}  {'PASS' if passed else 'FAIL'}")
    print(f"task_space_dynamics: {per_call_us:.1f} us per call (see benchmarks/bench_dynamics.py)")
    failed = [r[0] for r in rows if not r[3]]
    print("all checks passed" if not failed else f"FAILED: {failed}")
    return 1 if failed else 0
