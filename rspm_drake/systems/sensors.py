"""What the controllers see of the virtual prototype, and the loop-closure watchdog.

``loop_closure_error`` (numpy) measures how far a closed chain has come apart.
``PlatformChain`` gives the MP's pose and angular velocity from the joints of one chain.
Layer 2: ``RspmSensor`` turns the MultibodyPlant's state and body poses into (x, xdot),
(Theta, Thetadot) and the loop-closure error; ``LoopClosureMonitor`` stops a
simulation whose closed chains come apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from rspm_drake.errors import SimulationError
from rspm_drake.model import kernels as kern
from rspm_drake.model.kinematics import format_pose


def loop_closure_error(points_a_W, points_b_W) -> float:
    """Largest distance (m) between paired points that a closed loop keeps coincident."""
    gaps = np.asarray(points_a_W, dtype=float) - np.asarray(points_b_W, dtype=float)
    return float(np.sqrt(np.max(np.sum(np.atleast_2d(gaps) ** 2, axis=1))))


class PlatformChain:
    """The MP's orientation and angular velocity from the joints of one serial chain to it.

    Every joint of the RSPM tree turns about an axis through O fixed in its parent, and every
    joint frame is aligned with the world at home (``multibody.py``), so along the chain
    base -> proximal_1 -> distal_1 -> MP, with a_k the joint axes in the world at home
    (-u_1, w_1, v_1):

        R_WM = Rot(a_1, q_1) Rot(a_2, q_2) Rot(a_3, q_3),
        omega = a_1 qdot_1 + R_1 a_2 qdot_2 + R_1 R_2 a_3 qdot_3.

    One compiled kernel (``kernels.chain_state_into``): a controller reads this at every
    tick.
    """

    def __init__(self, axes_W):
        axes = np.asarray(axes_W, dtype=float)
        if axes.shape != (3, 3):
            raise ValueError(f"axes_W has shape {axes.shape}; expected (3, 3) (one row a joint)")
        self._axes = np.ascontiguousarray(axes / np.linalg.norm(axes, axis=1, keepdims=True))
        self._index = np.arange(3)

    def rotation_and_rate(self, q, qdot) -> tuple[np.ndarray, np.ndarray]:
        """R_WM (3, 3) and omega = w_WM_W (3,) at joint angles q and rates qdot (rad, rad/s)."""
        columns, omega = kern.chain_pose(self._axes, _floats3(q), _floats3(qdot))
        return np.array(columns).T, np.array(omega)

    def platform_state(self, q, qdot) -> np.ndarray:
        """(x, xdot) of the MP (6,): XYZ Euler angles and their rates.

        The same as ``kinematics.euler_from_rotation`` and ``kinematics.euler_rates`` on
        ``rotation_and_rate``.
        """
        out = np.empty(6)
        state = np.concatenate([np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)])
        kern.chain_state_into(self._axes, state, self._index, self._index + 3, out)
        return out

    def platform_state_into(self, state, q_index, v_index, out) -> None:
        """``platform_state`` of the joints at ``q_index``/``v_index`` of ``state``, into out.

        Parameters
        ----------
        state : (n,) float array
            A plant's state vector (q, v).
        q_index, v_index : (3,) int64 array
            Where the chain's three joint angles (rad) and rates (rad/s) are in ``state``, in
            the order of the chain's axes.
        out : (6,) float array
            Written with (x, xdot), rad and rad/s.
        """
        kern.chain_state_into(self._axes, state, q_index, v_index, out)


def _floats3(v) -> tuple[float, float, float]:
    a, b, c = (float(e) for e in v)
    return a, b, c


# -- layer 2 ------------------------------------------------------------------------------
@dataclass(frozen=True)
class LoopPoint:
    """A ball constraint of the prototype: point P on body A meets point Q on body B."""

    body_a_index: int
    p_AP: np.ndarray  # m, in body A's frame
    body_b_index: int
    p_BQ: np.ndarray  # m, in body B's frame


class RspmSensor(LeafSystem):
    """The prototype's sensor block: MP orientation and rates, actuated joints, loop error.

    .. pydrake_system::

        name: RspmSensor
        input_ports:
        - plant_state
        - body_poses
        output_ports:
        - state
        - actuated_state
        - loop_error

    ``plant_state`` is the MultibodyPlant's (q, v), ``body_poses`` its port of that name.
    ``state`` = (x, xdot) of the MP (XYZ Euler angles and rates, rad and rad/s) from its pose
    and angular velocity, evaluated along limb 1's joints by ``PlatformChain``;
    ``actuated_state`` = (Theta, Thetadot), Theta = actuated joint angle + home Theta (the
    paper's convention, the joint axis being -u_i); ``loop_error`` = the largest gap of the
    ball-constraint point pairs (m), from the plant's body poses.

    Parameters
    ----------
    plant : MultibodyPlant
        The finalized plant whose ports feed this system.
    chain : PlatformChain
        The chain base -> MP whose joints are at ``chain_positions`` / ``chain_velocities``.
    chain_positions, chain_velocities : sequence of 3 int
        Indices of the chain's joint angles and rates in q and v.
    actuated_positions, actuated_velocities : sequence of int
        Indices of the actuated joints' angle and rate in q and v.
    home_theta : array (3,)
        Theta at the home pose (rad).
    loop_points : sequence of LoopPoint
    """

    def __init__(
        self,
        plant,
        chain: PlatformChain,
        chain_positions,
        chain_velocities,
        actuated_positions,
        actuated_velocities,
        home_theta,
        loop_points,
    ):
        super().__init__()
        num_q = plant.num_positions()
        self._chain = chain
        self._chain_q = np.asarray(chain_positions, dtype=np.int64)
        self._chain_v = num_q + np.asarray(chain_velocities, dtype=np.int64)
        self._q_index = np.asarray(actuated_positions, dtype=int)
        self._v_index = num_q + np.asarray(actuated_velocities, dtype=int)
        self._home_theta = np.asarray(home_theta, dtype=float).copy()
        self._loop_points = tuple(loop_points)
        self._scratch = np.empty(6)
        self._plant_state = self.DeclareVectorInputPort(
            "plant_state", plant.num_positions() + plant.num_velocities()
        )
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        # Recompute only when the plant's state changes, not at every time advance.
        state_ticket = {self.input_port_ticket(self._plant_state.get_index())}
        self._state = self.DeclareVectorOutputPort(
            "state", 6, self._calc_state, prerequisites_of_calc=state_ticket
        )
        self._actuated = self.DeclareVectorOutputPort(
            "actuated_state", 6, self._calc_actuated, prerequisites_of_calc=state_ticket
        )
        self._loop_error = self.DeclareVectorOutputPort(
            "loop_error",
            1,
            self._calc_loop_error,
            prerequisites_of_calc={self.input_port_ticket(self._poses.get_index())},
        )

    def get_plant_state_input_port(self):
        return self._plant_state

    def get_body_poses_input_port(self):
        return self._poses

    def get_state_output_port(self):
        return self._state

    def get_actuated_state_output_port(self):
        return self._actuated

    def get_loop_error_output_port(self):
        return self._loop_error

    def _calc_state(self, context, output):
        self._chain.platform_state_into(
            self._plant_state.Eval(context), self._chain_q, self._chain_v, self._scratch
        )
        output.SetFromVector(self._scratch)

    def _calc_actuated(self, context, output):
        s = self._plant_state.Eval(context)
        output.SetFromVector(
            np.concatenate([s[self._q_index] + self._home_theta, s[self._v_index]])
        )

    def _calc_loop_error(self, context, output):
        poses = self._poses.Eval(context)
        worst = 0.0
        for point in self._loop_points:
            X_WA = poses[point.body_a_index].GetAsMatrix34()
            X_WB = poses[point.body_b_index].GetAsMatrix34()
            gap = X_WA[:, :3] @ point.p_AP + X_WA[:, 3] - X_WB[:, :3] @ point.p_BQ - X_WB[:, 3]
            squared = float(gap @ gap)
            if not squared <= worst:  # also propagates NaN, which max() would drop
                worst = squared
        output.SetAtIndex(0, math.sqrt(worst))


class LoopClosureMonitor(LeafSystem):
    """Stops a run whose loop-closure error exceeds a limit or whose state is not finite.

    .. pydrake_system::

        name: LoopClosureMonitor
        input_ports:
        - loop_error
        - state

    Checks every ``period`` seconds (a periodic publish event) and raises SimulationError
    naming the time, the error and the MP orientation.
    """

    def __init__(self, limit: float, period: float):
        super().__init__()
        self.limit = float(limit)
        self._loop_error = self.DeclareVectorInputPort("loop_error", 1)
        self._state = self.DeclareVectorInputPort("state", 6)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._check)

    def get_loop_error_input_port(self):
        return self._loop_error

    def get_state_input_port(self):
        return self._state

    def _check(self, context):
        error = float(self._loop_error.Eval(context)[0])
        t = context.get_time()
        if not math.isfinite(error):
            raise SimulationError(f"the prototype's state is not finite at t = {t:.4f} s")
        if error > self.limit:
            x = self._state.Eval(context)[:3]
            raise SimulationError(
                f"loop closure lost at t = {t:.4f} s: the ball-constraint points are "
                f"{error * 1e3:.4g} mm apart (limit {self.limit * 1e3:.4g} mm) at "
                f"{format_pose(x)}"
            )
        return EventStatus.Succeeded()
