"""The RSPM's spanning tree as data: bodies, joints, loop closures and visual shapes.

One neutral description, derived once from a ``RobotParams`` (nominal, perturbed or with a
payload merged into the MP) and optionally a foot welded to the MP as its own body. The
Drake tree (``multibody.add_rspm_tree``), the prototype (``systems/prototype.py``) and the
model files (``model/files``: SDFormat, MJCF, URDF) are all built from it, so the
conventions below are written once:

- Bodies (rspm-model.md §3): proximal_i, distal_i (i = 1, 2, 3) and mp, each with its body
  frame's origin at O and its axes those of §3 at home (the MP frame is the world there).
  Mass, centre of mass and rotational inertia about the centre of mass are expressed in
  the body frame. The optional ``foot`` has the MP frame as its body frame.
- Joints: base -> proximal_i about -u_i (actuated by motor_i, whose input is the paper's
  tau_i: the moment -tau_i u_i on the proximal link, rspm-model.md §2), proximal_i ->
  distal_i about w_i, distal_1 -> mp about v_1; the foot is welded to the MP. Every axis
  passes through O and is given in the world at home, where every joint angle is zero.
- Loop closures: limbs 2 and 3 miss their revolute joint distal_i -> mp about v_i. Each is
  closed by a ball constraint at the point ``BALL_CONSTRAINT_RADIUS`` · v_i (home, world):
  as every body also turns about O, a coincident point on v_i leaves distal_i and the MP
  free to turn about v_i only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rspm_drake.errors import ParameterError, SingularityError, WorkspaceError
from rspm_drake.model.dynamics import BODY_NAMES, body_poses
from rspm_drake.model.kinematics import KinematicState, kinematic_state
from rspm_drake.model.params import BodyParams, RobotParams
from rspm_drake.model.visuals import WORLD, VisualShape, visual_shapes

BALL_CONSTRAINT_RADIUS = 0.2  # m, distance from O of the ball-constraint point on v_i
FOOT = "foot"
JOINT_NAMES = (
    "actuated_1",
    "passive_1",
    "actuated_2",
    "passive_2",
    "actuated_3",
    "passive_3",
    "platform_1",
)
JOINT_KINDS = ("revolute", "fixed")

__all__ = [
    "BALL_CONSTRAINT_RADIUS",
    "FOOT",
    "JOINT_NAMES",
    "WORLD",
    "BodyDescription",
    "JointDescription",
    "LoopClosure",
    "TreeDescription",
    "assemble_home",
    "check_foot",
    "tree_description",
]


@dataclass(frozen=True, eq=False)
class BodyDescription:
    """One rigid body of the tree.

    Attributes
    ----------
    name : str
    mass : float
        kg.
    com_B : ndarray (3,)
        m, centre of mass in the body frame B (p_BoBcm_B).
    inertia_B : ndarray (3, 3)
        kg·m², rotational inertia about the centre of mass, expressed in B.
    R_WB : ndarray (3, 3)
        Orientation of B in the world at home (columns: B's axes). B's origin is O.
    """

    name: str
    mass: float
    com_B: np.ndarray
    inertia_B: np.ndarray
    R_WB: np.ndarray


@dataclass(frozen=True, eq=False)
class JointDescription:
    """One joint of the tree.

    Attributes
    ----------
    name : str
    parent, child : str
        Body names (``WORLD`` for the ground).
    kind : str
        "revolute" or "fixed".
    axis_W : ndarray (3,) or None
        Unit axis of a revolute joint in the world at home; the axis passes through O and
        the joint angle is zero at home (right-handed about this axis).
    motor : str or None
        Name of the motor driving the joint (its input is the torque about ``axis_W``).
    """

    name: str
    parent: str
    child: str
    kind: str
    axis_W: np.ndarray | None
    motor: str | None = None


@dataclass(frozen=True, eq=False)
class LoopClosure:
    """A ball constraint: point P fixed in body A meets point Q fixed in body B.

    Attributes
    ----------
    name : str
    body_a, body_b : str
        distal_i and mp.
    p_AP : ndarray (3,)
        m, P in A's frame.
    p_BQ : ndarray (3,)
        m, Q in B's frame (P and Q coincide at home).
    point_W : ndarray (3,)
        m, the common point in the world at home.
    axis_W : ndarray (3,)
        The missing revolute axis v_i in the world at home, through O and the point.
    """

    name: str
    body_a: str
    body_b: str
    p_AP: np.ndarray
    p_BQ: np.ndarray
    point_W: np.ndarray
    axis_W: np.ndarray


@dataclass(frozen=True, eq=False)
class TreeDescription:
    """The RSPM's spanning tree, loop closures and visual shapes (module docstring).

    Attributes
    ----------
    bodies : tuple of BodyDescription
        The seven bodies in ``BODY_NAMES`` order, then the foot if there is one.
    joints : tuple of JointDescription
        The seven revolute joints in ``JOINT_NAMES`` order, then the foot's weld.
    loop_closures : tuple of LoopClosure
        Limbs 2 and 3.
    visuals : tuple of VisualShape
    gravity : ndarray (3,)
        m/s², world frame.
    home : KinematicState
        The assembled home pose x = 0 the description was derived at.
    """

    bodies: tuple[BodyDescription, ...]
    joints: tuple[JointDescription, ...]
    loop_closures: tuple[LoopClosure, ...]
    visuals: tuple[VisualShape, ...]
    gravity: np.ndarray
    home: KinematicState

    def body(self, name: str) -> BodyDescription:
        """The body called ``name``; KeyError if there is none."""
        for body in self.bodies:
            if body.name == name:
                return body
        raise KeyError(f"no body {name!r}; the bodies are {[b.name for b in self.bodies]}")

    def joint(self, name: str) -> JointDescription:
        """The joint called ``name``; KeyError if there is none."""
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(f"no joint {name!r}; the joints are {[j.name for j in self.joints]}")

    @property
    def motors(self) -> tuple[JointDescription, ...]:
        """The actuated joints, in motor order (motor_1, motor_2, motor_3)."""
        return tuple(joint for joint in self.joints if joint.motor is not None)


def assemble_home(params: RobotParams) -> KinematicState:
    """The kinematic state at home (x = 0), or WorkspaceError if it cannot be assembled."""
    try:
        return kinematic_state(params, np.zeros(3), np.zeros(3))
    except (WorkspaceError, SingularityError) as e:
        raise WorkspaceError(
            "the robot description cannot be assembled at the home pose x = 0 "
            f"(alpha1 = {math.degrees(params.alpha1):.3f}°, alpha2 = "
            f"{math.degrees(params.alpha2):.3f}°, gamma = {math.degrees(params.gamma):.3f}°, "
            f"eta = {np.degrees(params.eta).round(3).tolist()}°): {e}"
        ) from e


def check_foot(foot, name: str = "foot"):
    """``foot`` as a checked (mass, com, inertia) triple, or None for no foot (or mass 0).

    ``name`` is what the error messages call it (the prototype's "payload").

    Raises
    ------
    ParameterError
        Not a triple, a com that is not a finite 3-vector, or an unphysical mass or inertia.
    """
    if foot is None:
        return None
    try:
        mass, com, inertia = foot
    except (TypeError, ValueError) as e:
        raise ParameterError(
            f"{name} = {foot!r} is not a (mass, com_in_MP_frame, inertia) triple"
        ) from e
    com = np.asarray(com, dtype=float)
    inertia = np.asarray(inertia, dtype=float)
    if com.shape != (3,) or not np.all(np.isfinite(com)):
        raise ParameterError(f"{name} com = {com.tolist()} is not a finite 3-vector (m)")
    if mass == 0.0:  # a massless foot (e.g. an ankle model without one) is no foot
        return None
    BodyParams(float(mass), inertia).validate(name)
    return float(mass), com, inertia


def tree_description(params: RobotParams, foot=None) -> TreeDescription:
    """The spanning tree of ``params`` (module docstring), with the foot if given.

    Parameters
    ----------
    params : RobotParams
        Nominal, perturbed, or with a payload merged into the MP (``with_payload``).
    foot : (mass, com, inertia), optional
        A rigid foot welded to the MP as its own body: mass (kg), centre of mass and
        rotational inertia about it in the MP frame (m, kg·m²), e.g.
        ``AnkleParams().foot_payload``. Mass 0 means no foot.

    Raises
    ------
    WorkspaceError
        The description cannot be assembled at the home pose.
    ParameterError
        Bad foot data.
    """
    home = assemble_home(params)
    foot = check_foot(foot)
    rotations, coms = body_poses(params, np.zeros(3))
    inertial = [params.proximal, params.distal] * 3 + [params.platform]
    bodies = [
        BodyDescription(name, body.mass, rot.T @ com, body.inertia, rot)
        for name, rot, com, body in zip(BODY_NAMES, rotations, coms, inertial, strict=True)
    ]
    joints = []
    for i in range(3):
        joints.append(
            JointDescription(
                f"actuated_{i + 1}",
                WORLD,
                f"proximal_{i + 1}",
                "revolute",
                -home.u[i],
                motor=f"motor_{i + 1}",
            )
        )
        joints.append(
            JointDescription(
                f"passive_{i + 1}", f"proximal_{i + 1}", f"distal_{i + 1}", "revolute", home.w[i]
            )
        )
    joints.append(JointDescription("platform_1", "distal_1", "mp", "revolute", home.v[0]))
    if foot is not None:
        mass, com, inertia = foot
        bodies.append(BodyDescription(FOOT, mass, com, inertia, rotations[-1]))
        joints.append(JointDescription("foot_weld", "mp", FOOT, "fixed", None))
    rotation_of = dict(zip(BODY_NAMES, rotations, strict=True))
    loops = []
    for i in (1, 2):
        p_W = BALL_CONSTRAINT_RADIUS * home.v[i]
        loops.append(
            LoopClosure(
                f"loop_{i + 1}",
                f"distal_{i + 1}",
                "mp",
                rotation_of[f"distal_{i + 1}"].T @ p_W,
                rotation_of["mp"].T @ p_W,
                p_W,
                home.v[i],
            )
        )
    visuals = visual_shapes(params, home.u, home.w, home.v, rotation_of, foot)
    return TreeDescription(
        tuple(bodies), tuple(joints), tuple(loops), tuple(visuals), params.gravity, home
    )
