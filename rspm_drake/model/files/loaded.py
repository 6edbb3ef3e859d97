"""What a model file holds, as the tool that loads it sees it: Drake for SDFormat and URDF,
MuJoCo for MJCF.

Each loader returns a ``LoadedModel`` in the terms of ``tree.py`` (body frames, central
inertias in them, poses and joint axes in the world at home), so one comparison
(``check.py``) serves every format. The home pose is the tool's default configuration
(Drake's default context, MuJoCo's ``qpos0``): every joint angle zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import DiscreteContactApproximation, MultibodyPlant
from pydrake.multibody.tree import BodyIndex

from rspm_drake.errors import ModelFileError
from rspm_drake.model.files.sdf import sdf_ball_constraints
from rspm_drake.model.tree import WORLD, BodyDescription, JointDescription, LoopClosure

LOAD_TIME_STEP = 5e-4  # s; ball constraints need a discrete SAP plant (any step will do)


@dataclass(frozen=True, eq=False)
class LoadedModel:
    """The bodies, joints and loop closures a tool loaded from a model file.

    Attributes
    ----------
    format : str
        "sdf", "mjcf" or "urdf".
    bodies : dict of str to BodyDescription
        Every body but the world, by name.
    body_origins_W : dict of str to ndarray (3,)
        m, each body frame's origin in the world at home.
    joints : dict of str to JointDescription
        Every joint by name (``motor`` is the actuator's name, or None). A MuJoCo body
        without a joint appears as a "fixed" joint named ``<body>_weld``.
    joint_points_W : dict of str to ndarray (3,)
        m, a point on each revolute joint's axis in the world at home.
    loop_closures : tuple of LoopClosure, or None
        The ball (connect) constraints; None when the format has none (URDF).
    motor_joints : tuple of str
        The joint each actuator drives, in the order of the actuation input (or ``ctrl``).
    gravity : ndarray (3,) or None
        m/s², when the file sets it (MJCF).
    motor_errors : list of str
        Motors whose control is not a torque on their joint (MJCF gear, gain or bias).
    """

    format: str
    bodies: dict[str, BodyDescription]
    body_origins_W: dict[str, np.ndarray]
    joints: dict[str, JointDescription]
    joint_points_W: dict[str, np.ndarray]
    loop_closures: tuple[LoopClosure, ...] | None
    motor_joints: tuple[str, ...] = ()
    gravity: np.ndarray | None = None
    motor_errors: list[str] = field(default_factory=list)


def load_plant(path: str | Path) -> tuple[MultibodyPlant, object]:
    """A finalized discrete SAP plant holding the model file at ``path`` (SDFormat or URDF),
    and its default context.

    Raises
    ------
    ModelFileError
        Drake's parser rejects the file.
    """
    plant = MultibodyPlant(LOAD_TIME_STEP)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    try:
        Parser(plant).AddModels(str(path))
    except RuntimeError as e:
        raise ModelFileError(f"Drake's parser cannot load {path}: {e}") from e
    plant.Finalize()
    return plant, plant.CreateDefaultContext()


def drake_loaded_model(plant, context, format_name: str, loop_closures) -> LoadedModel:
    """A ``LoadedModel`` of a finalized plant at ``context`` (the home pose).

    Parameters
    ----------
    plant : MultibodyPlant
        Finalized, holding the model file's bodies and joints.
    context : Context
        The plant's context at home (its default context: every joint angle zero), where
        poses, joint axes and points are evaluated.
    format_name : str
        "sdf" or "urdf", recorded as ``LoadedModel.format``.
    loop_closures : tuple of LoopClosure, or None
        The file's ball constraints as read from its text; None for a format without any
        (URDF).
    """
    bodies, origins = {}, {}
    for index in range(1, plant.num_bodies()):  # index 0 is the world
        body = plant.get_body(BodyIndex(index))
        inertia_about_origin = body.default_spatial_inertia()
        com = inertia_about_origin.get_com()
        central = inertia_about_origin.Shift(com).CalcRotationalInertia().CopyToFullMatrix3()
        pose = plant.EvalBodyPoseInWorld(context, body)
        bodies[body.name()] = BodyDescription(
            body.name(), body.default_mass(), com, central, pose.rotation().matrix()
        )
        origins[body.name()] = pose.translation()
    motors = {}
    for index in plant.GetJointActuatorIndices():  # in the actuation input's order
        actuator = plant.get_joint_actuator(index)
        motors[actuator.joint().name()] = actuator.name()
    joints, points = {}, {}
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        kind = {"revolute": "revolute", "weld": "fixed"}.get(joint.type_name(), joint.type_name())
        axis_W = None
        if kind == "revolute":
            X_WF = joint.frame_on_parent().CalcPoseInWorld(context)
            axis_W = X_WF.rotation().matrix() @ joint.revolute_axis()
            points[joint.name()] = X_WF.translation()
        joints[joint.name()] = JointDescription(
            joint.name(),
            _body_name(joint.parent_body()),
            _body_name(joint.child_body()),
            kind,
            axis_W,
            motors.get(joint.name()),
        )
    return LoadedModel(format_name, bodies, origins, joints, points, loop_closures, tuple(motors))


def _body_name(body) -> str:
    return WORLD if body.index() == 0 else body.name()


def load_with_drake(path: str | Path, format_name: str) -> LoadedModel:
    """The SDFormat or URDF file at ``path`` as Drake loads it (module docstring).

    Raises
    ------
    ModelFileError
        Drake cannot parse it, or its ball constraints are malformed.
    """
    plant, context = load_plant(path)
    loops = None
    if format_name == "sdf":
        loops = tuple(sdf_ball_constraints(Path(path).read_text(), str(path)))
        if len(loops) != plant.num_constraints():
            raise ModelFileError(
                f"{path}: Drake made {plant.num_constraints()} constraints of the file but "
                f"{len(loops)} <drake:ball_constraint> elements were found in <model>"
            )
    return drake_loaded_model(plant, context, format_name, loops)


def load_with_mujoco(path: str | Path) -> LoadedModel:
    """The MJCF file at ``path`` as MuJoCo compiles it, at ``qpos0``.

    Raises
    ------
    ModelFileError
        The ``mujoco`` package is missing, or MuJoCo rejects the file.
    """
    try:
        import mujoco
    except ImportError as e:
        raise ModelFileError(
            f"reading {path} needs the mujoco package: pip install 'rspm-drake[mujoco]'"
        ) from e
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        raise ModelFileError(f"MuJoCo cannot load {path}: {e}") from e
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)

    def name(kind, index):
        return mujoco.mj_id2name(model, kind, index) or f"<unnamed {index}>"

    body_name = {0: WORLD} | {b: name(mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, model.nbody)}
    bodies, origins = {}, {}
    for b in range(1, model.nbody):
        R_BI = np.empty(9)  # principal axes I of the inertia, in the body frame
        mujoco.mju_quat2Mat(R_BI, model.body_iquat[b])
        R_BI = R_BI.reshape(3, 3)
        central = R_BI @ np.diag(model.body_inertia[b]) @ R_BI.T
        bodies[body_name[b]] = BodyDescription(
            body_name[b],
            float(model.body_mass[b]),
            model.body_ipos[b].copy(),
            central,
            data.xmat[b].reshape(3, 3).copy(),
        )
        origins[body_name[b]] = data.xpos[b].copy()
    motors, motor_errors = _mujoco_motors(mujoco, model, name)
    joints, points = {}, {}
    for j in range(model.njnt):
        child = int(model.jnt_bodyid[j])
        kind = "revolute" if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE else "other"
        joint_name = name(mujoco.mjtObj.mjOBJ_JOINT, j)
        joints[joint_name] = JointDescription(
            joint_name,
            body_name[int(model.body_parentid[child])],
            body_name[child],
            kind,
            data.xaxis[j].copy(),
            motors.get(j),
        )
        points[joint_name] = data.xanchor[j].copy()
    for b in range(1, model.nbody):
        if model.body_jntnum[b] == 0:
            joints[f"{body_name[b]}_weld"] = JointDescription(
                f"{body_name[b]}_weld",
                body_name[int(model.body_parentid[b])],
                body_name[b],
                "fixed",
                None,
            )
    loops = _mujoco_connects(mujoco, model, data, name, body_name)
    motor_joints = tuple(
        name(mujoco.mjtObj.mjOBJ_JOINT, int(model.actuator_trnid[a][0]))
        for a in range(model.nu)
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
    )
    return LoadedModel(
        "mjcf",
        bodies,
        origins,
        joints,
        points,
        loops,
        motor_joints,
        model.opt.gravity.copy(),
        motor_errors,
    )


def _mujoco_motors(mujoco, model, name):
    motors, errors = {}, []
    for a in range(model.nu):
        actuator = name(mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
            errors.append(f"actuator '{actuator}' does not drive a joint")
            continue
        gear, gain = model.actuator_gear[a][0], model.actuator_gainprm[a][0]
        plain = (
            model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
            and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
            and model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
        )
        if not (plain and gear == 1.0 and gain == 1.0) or model.actuator_ctrllimited[a]:
            errors.append(
                f"actuator '{actuator}' is not a plain motor (gear {gear:g}, gain {gain:g}, "
                f"control limited: {bool(model.actuator_ctrllimited[a])}); expected a "
                "<motor> of gear 1 without limits, whose control is the paper's tau"
            )
        motors[int(model.actuator_trnid[a][0])] = actuator
    return motors, errors


def _mujoco_connects(mujoco, model, data, name, body_name) -> tuple[LoopClosure, ...]:
    loops = []
    for e in range(model.neq):
        if model.eq_type[e] != mujoco.mjtEq.mjEQ_CONNECT:
            continue
        label = name(mujoco.mjtObj.mjOBJ_EQUALITY, e)
        if not model.eq_active0[e]:
            raise ModelFileError(f"the connect constraint '{label}' is inactive at start")
        a, b = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        p_AP, p_BQ = model.eq_data[e][0:3].copy(), model.eq_data[e][3:6].copy()
        if model.eq_objtype[e] == mujoco.mjtObj.mjOBJ_SITE:  # site semantics: site frames
            p_AP, p_BQ = model.site_pos[a].copy(), model.site_pos[b].copy()
            a, b = int(model.site_bodyid[a]), int(model.site_bodyid[b])
        p_W = data.xpos[a] + data.xmat[a].reshape(3, 3) @ p_AP
        loops.append(
            LoopClosure(label, body_name[a], body_name[b], p_AP, p_BQ, p_W, np.full(3, np.nan))
        )
    return tuple(loops)
