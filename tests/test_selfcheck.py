"""``rspm selfcheck`` passes on the paper's robot and fails on a broken model.

A self-check that cannot fail proves nothing: here the explicit dynamics and the Jacobian are
broken on purpose (a 1 % gravity error, a transposed J_sigma) and the check must name the
failing row and return non-zero.
"""

from __future__ import annotations

import numpy as np
import pytest

from rspm_drake.cli import main
from rspm_drake.model import selfcheck


def test_selfcheck_passes_on_the_paper_robot(capsys):
    assert main(["selfcheck"]) == 0
    assert "all checks passed" in capsys.readouterr().out


def test_selfcheck_fails_when_the_explicit_dynamics_disagree_with_drake(monkeypatch, capsys):
    exact = selfcheck.dynamics.task_space_dynamics_batch

    def gravity_one_percent_off(params, X, Xdot, return_jacobian=False):
        h, c, g, js = exact(params, X, Xdot, return_jacobian=True)
        return (h, c, 1.01 * g, js) if return_jacobian else (h, c, 1.01 * g)

    monkeypatch.setattr(selfcheck.dynamics, "task_space_dynamics_batch", gravity_one_percent_off)
    assert selfcheck.run_selfcheck(n_poses=20) == 1
    failed = capsys.readouterr().out.splitlines()[-1]
    assert failed.startswith("FAILED") and "Drake tree NOC vs explicit" in failed


@pytest.mark.parametrize("robot", [None, "paper file"])
def test_selfcheck_fails_when_the_jacobian_is_wrong(robot, monkeypatch, capsys, tmp_path):
    exact = selfcheck.kinematics.jacobian_sigma
    monkeypatch.setattr(
        selfcheck.kinematics, "jacobian_sigma", lambda params, x: np.transpose(exact(params, x))
    )
    path = None
    if robot is not None:
        path = tmp_path / "robot.yaml"
        selfcheck.RobotParams.paper().to_yaml(path)
    assert selfcheck.run_selfcheck(robot=None if path is None else str(path), n_poses=20) == 1
    assert "J_sigma - central difference of IK" in capsys.readouterr().out.splitlines()[-1]
