"""The RSPM as a Drake MultibodyPlant spanning tree, and its natural orthogonal complement.

Seven bodies (rspm-model.md §3), seven revolute joints, as ``tree.py`` describes them:
base -> proximal_i about -u_i, proximal_i -> distal_i about w_i, distal_1 -> MP about v_1.
Every joint is zero at the home pose x = 0, so its angle is (Theta_i, beta_i, zeta_1) minus
the home value. The two missing joints (distal_2 -> MP, distal_3 -> MP) are closed by
constraints in ``prototype.py``.

Body frames coincide with the frames of rspm-model.md §3 at home and have their origin at
O, the centre of rotation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    RevoluteJoint,
    RigidBody,
    RotationalInertia,
    SpatialInertia,
)

from rspm_drake.model.kinematics import KinematicState
from rspm_drake.model.params import RobotParams
from rspm_drake.model.tree import JOINT_NAMES, WORLD, TreeDescription, tree_description

__all__ = [
    "JOINT_NAMES",
    "RspmTree",
    "TreeModel",
    "add_rspm_tree",
    "make_tree_model",
    "spatial_inertias",
]


@dataclass
class RspmTree:
    """Handles of the RSPM tree in a plant, and the home values of its joint angles."""

    params: RobotParams
    bodies: dict[str, RigidBody]
    joints: dict[str, RevoluteJoint]
    home_theta: np.ndarray
    home_beta: np.ndarray
    home_zeta: np.ndarray

    def joint_angles(self, state: KinematicState) -> dict[str, float]:
        """Joint angles (rad) of the tree at a kinematic state."""
        d_theta = _wrap(state.theta - self.home_theta)
        d_beta = _wrap(state.beta - self.home_beta)
        angles = {}
        for i in range(3):
            angles[f"actuated_{i + 1}"] = d_theta[i]
            angles[f"passive_{i + 1}"] = d_beta[i]
        angles["platform_1"] = _wrap(state.zeta[0] - self.home_zeta[0])
        return angles

    def joint_rows(self, state: KinematicState):
        """For each joint: (name, row of dq/dxdot, row of its rate, its rate at xdot)."""
        rows = []
        for i in range(3):
            rows.append((f"actuated_{i + 1}", state.J_sigma[i], state.J_sigma_dot[i]))
            rows.append((f"passive_{i + 1}", state.J_p[i], state.J_p_dot[i]))
        rows.append(("platform_1", state.J_zeta[0], state.J_zeta_dot[0]))
        return rows

    def positions(self, plant: MultibodyPlant, state: KinematicState) -> np.ndarray:
        q = np.zeros(plant.num_positions())
        for name, angle in self.joint_angles(state).items():
            q[self.joints[name].position_start()] = angle
        return q

    def velocity_map(self, plant: MultibodyPlant, state: KinematicState):
        """S = dq/dx (qdot = S xdot) in the plant's velocity order, and Sdot xdot."""
        s = np.zeros((plant.num_velocities(), 3))
        s_dot_xdot = np.zeros(plant.num_velocities())
        for name, row, row_dot in self.joint_rows(state):
            k = self.joints[name].velocity_start()
            s[k] = row
            s_dot_xdot[k] = row_dot @ state.xdot
        return s, s_dot_xdot


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def spatial_inertias(
    params: RobotParams, description: TreeDescription | None = None
) -> dict[str, SpatialInertia]:
    """Spatial inertia of each tree body about O, in its body frame (= the §3 frame at home).

    From ``description`` (default: ``tree_description(params)``); a foot is not a tree body.
    """
    description = tree_description(params) if description is None else description
    return {
        body.name: SpatialInertia.MakeFromCentralInertia(
            body.mass, body.com_B, RotationalInertia(*_inertia_args(body.inertia_B))
        )
        for body in description.bodies[: len(JOINT_NAMES)]
    }


def _inertia_args(inertia):
    return (
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    )


def add_rspm_tree(plant: MultibodyPlant, params: RobotParams, prefix: str = "") -> RspmTree:
    """Add the RSPM spanning tree (7 bodies, 7 revolute joints) to an unfinalized plant.

    Bodies, inertias and joint axes are those of ``tree_description(params)``.

    Parameters
    ----------
    plant : MultibodyPlant
        Not yet finalized.
    params : RobotParams
    prefix : str
        Put before the name of every body, joint and frame added (default none).

    Returns
    -------
    RspmTree
        The bodies and joints added, and the home values of the joint angles.
    """
    description = tree_description(params)
    home = description.home
    x_wb0 = {
        body.name: RigidTransform(RotationMatrix(body.R_WB), np.zeros(3))
        for body in description.bodies
    }
    bodies = {
        name: plant.AddRigidBody(prefix + name, inertia)
        for name, inertia in spatial_inertias(params, description).items()
    }

    home_frames = {}

    def frame_aligned_with_world_at_home(body_name: str):
        """A frame on the body that coincides with the world frame at home."""
        if body_name == WORLD:
            return plant.world_frame()
        if body_name not in home_frames:
            home_frames[body_name] = plant.AddFrame(
                FixedOffsetFrame(
                    f"{prefix}{body_name}_home",
                    bodies[body_name].body_frame(),
                    x_wb0[body_name].inverse(),
                )
            )
        return home_frames[body_name]

    joints = {}
    for name in JOINT_NAMES:
        joint = description.joint(name)
        joints[name] = plant.AddJoint(
            RevoluteJoint(
                prefix + name,
                frame_aligned_with_world_at_home(joint.parent),
                frame_aligned_with_world_at_home(joint.child),
                np.asarray(joint.axis_W, dtype=float),
                0.0,
            )
        )
    return RspmTree(params, bodies, joints, home.theta, home.beta, home.zeta)


@dataclass
class TreeModel:
    """A finalized continuous plant holding only the RSPM tree, with a context."""

    plant: MultibodyPlant
    tree: RspmTree
    context: object

    def set_state(self, state: KinematicState) -> np.ndarray:
        """Set q and v from a kinematic state; returns S (dq/dx)."""
        s, _ = self.tree.velocity_map(self.plant, state)
        self.plant.SetPositions(self.context, self.tree.positions(self.plant, state))
        self.plant.SetVelocities(self.context, s @ state.xdot)
        return s

    def projected_dynamics(self, state: KinematicState):
        """NOC projection of the tree: (S^T M S, S^T (M Sdot xdot + bias), -S^T tau_g)."""
        s, s_dot_xdot = self.tree.velocity_map(self.plant, state)
        self.plant.SetPositions(self.context, self.tree.positions(self.plant, state))
        self.plant.SetVelocities(self.context, s @ state.xdot)
        mass = self.plant.CalcMassMatrix(self.context)
        bias = self.plant.CalcBiasTerm(self.context)
        tau_g = self.plant.CalcGravityGeneralizedForces(self.context)
        return s.T @ mass @ s, s.T @ (mass @ s_dot_xdot + bias), -s.T @ tau_g


def make_tree_model(params: RobotParams) -> TreeModel:
    """The 7-body tree of ``params`` in a finalized continuous MultibodyPlant with gravity, and
    its context (the open-chain model behind the natural orthogonal complement)."""
    plant = MultibodyPlant(0.0)
    tree = add_rspm_tree(plant, params)
    plant.mutable_gravity_field().set_gravity_vector(np.asarray(params.gravity))
    plant.Finalize()
    return TreeModel(plant, tree, plant.CreateDefaultContext())
