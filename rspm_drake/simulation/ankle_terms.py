"""The joint-space ankle terms of a run, rebuilt from its logs (Section 7.1).

The closed loop logs F (``ankle_resistance``), the compensation torque and xi_e; the terms
the reports compare (tau_r, tau_rl, tau_e and what the observer converges to) are functions
of those logs and of the logged state, computed here after the run instead of logged.
"""

from __future__ import annotations

import numpy as np

from rspm_drake.model.dynamics import jacobian_sigma_batch, task_space_dynamics_batch
from rspm_drake.model.params import RobotParams, with_payload
from rspm_drake.simulation.closed_loop import ClosedLoop, foot_payload


def moment_map_batch(robot: RobotParams, x) -> np.ndarray:
    """J_a^-T = J_sigma^-T E^T (N, 3, 3) at N orientations x (N, 3) (``actuator_moment_map``)."""
    phi, theta = x[:, 0], x[:, 1]
    e = np.zeros((x.shape[0], 3, 3))  # omega = E xdot, columns e_x, Rx e_y, Rx Ry e_z (Eq. (10))
    e[:, 0, 0] = 1.0
    e[:, 1, 1], e[:, 2, 1] = np.cos(phi), np.sin(phi)
    e[:, 0, 2] = np.sin(theta)
    e[:, 1, 2] = -np.sin(phi) * np.cos(theta)
    e[:, 2, 2] = np.cos(phi) * np.cos(theta)
    return np.linalg.solve(np.swapaxes(jacobian_sigma_batch(robot, x), 1, 2), np.swapaxes(e, 1, 2))


def ankle_signals(loop: ClosedLoop, t, x, xdot, data) -> dict:
    """Joint-space resistance terms rebuilt from the logs (each (N, 3), N·m).

    ``ankle_tau_r`` = J_a^-T F (the plant's J_a at the true x: what the ankle loads the motors
    with); with an LPM, ``lpm_tau`` = tau_rl = J_a^-T (F_rl, 0, 0) as the compensator applied
    it (the controller's model at the measured x; the compensation torque plus xi_e) and
    ``ankle_tau_e`` = tau_rl - tau_r (Section 7.1), and ``observer_target`` = tau_e - d, what
    the observer's xi_e converges to (``model_mismatch_torque``).

    Parameters
    ----------
    loop : ClosedLoop
        The scenario's loop (its ``robot`` and ``model``).
    t, x, xdot : arrays (N,), (N, 3), (N, 3)
        The run's samples (s, rad, rad/s).
    data : dict
        The run's other logs by name.
    """
    out = {}
    resistance = data.get("ankle_resistance")
    if resistance is None or x.shape[0] == 0:
        return out
    tau_r = moment_map_batch(loop.robot, x) @ resistance[:, :, None]
    out["ankle_tau_r"] = tau_r[:, :, 0]
    tau_r = out["ankle_tau_r"]
    compensation = data.get("compensation_tau")
    if compensation is not None:  # the compensator applied tau_rl - xi_e (xi_e = 0 for LPM)
        tau_rl = compensation + data.get("observer_xi", 0.0)
        out["lpm_tau"] = tau_rl
        out["ankle_tau_e"] = tau_rl - tau_r
        if x.shape[0] >= 3:
            out["observer_target"] = tau_rl - tau_r - model_mismatch_torque(loop, t, x, xdot)
    return out


def model_mismatch_torque(loop: ClosedLoop, t, x, xdot) -> np.ndarray:
    """d = (H xddot + C xdot + G)_plant - (H xddot + C xdot + G)_model along the run (N, 3).

    The plant is the explicit model of the nominal robot with the foot; xddot is the central
    difference of the logged xdot. The observer of Eq. (60), with the controller's model,
    sees tau_e - d: its xi_e converges to that, not to tau_e alone (unless the model is exact).

    Parameters
    ----------
    loop : ClosedLoop
        The run's loop: its scenario (the foot), the plant's robot and the controller's
        model are read.
    t : (N,) array
        The logged sample times, s.
    x, xdot : (N, 3) array
        The logged orientation (rad) and Euler-angle rates (rad/s).
    """
    payload = foot_payload(loop.scenario)
    plant_robot = loop.robot if payload is None else with_payload(loop.robot, *payload)
    xddot = np.gradient(xdot, t, axis=0)
    torques = []
    for params in (plant_robot, loop.model):
        h, c, g = task_space_dynamics_batch(params, x, xdot)
        torques.append(np.einsum("nij,nj->ni", h, xddot) + np.einsum("nij,nj->ni", c, xdot) + g)
    return torques[0] - torques[1]


__all__ = ["ankle_signals", "model_mismatch_torque", "moment_map_batch"]
