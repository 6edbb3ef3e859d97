"""Does a model file still match its robot description? (A file edited by hand may not.)

The file is loaded by its own tool (``loaded.py``) and compared with
``tree_description(params, foot)``, in this order: bodies (presence, mass, centre of mass,
central inertia, orientation and origin at home), joints (presence, kind, parent, child,
axis in the world at home and through O, actuated or not), loop closures (bodies and points;
not for URDF, the open tree), the motors' input order, gravity (MJCF only). Values agree
when they differ by at most ``TOLERANCE`` relative to their scale: the files hold the
description's float64 numbers, and only rotations pass through angles or quaternions.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser

from rspm_drake.errors import ModelFileError
from rspm_drake.model.files.export import model_format
from rspm_drake.model.files.loaded import (
    LoadedModel,
    drake_loaded_model,
    load_with_drake,
    load_with_mujoco,
)
from rspm_drake.model.files.sdf import sdf_ball_constraints
from rspm_drake.model.params import RobotParams
from rspm_drake.model.tree import WORLD, LoopClosure, TreeDescription, tree_description

TOLERANCE = 1e-9  # relative to each quantity's scale (mass, 1 m, largest inertia entry, 1)
IGNORED_BASE = "base"  # the massless link of the ground's visuals (SDFormat, URDF)


@dataclass(frozen=True)
class Mismatch:
    """One way a model file differs from its description.

    Attributes
    ----------
    item : str
        What differs, e.g. "body 'distal_2'" or "joint 'actuated_1'".
    quantity : str
        Which property, with its unit, e.g. "mass (kg)".
    in_file, in_description : str
        The two values as text.
    """

    item: str
    quantity: str
    in_file: str
    in_description: str

    def __str__(self) -> str:
        if self.quantity == "presence" and self.in_file == "present":
            return f"{self.item} is in the file but not in the description"
        if self.quantity == "presence":
            return f"{self.item} of the description is missing from the file"
        return (
            f"{self.item}: {self.quantity} is {self.in_file} in the file, "
            f"{self.in_description} in the description"
        )


def check_model_file(path: str | os.PathLike, params: RobotParams, foot=None) -> list[Mismatch]:
    """Every mismatch between the model file at ``path`` and ``params`` (empty: it matches).

    Parameters
    ----------
    path : path
        An SDFormat, MJCF or URDF file (recognised by its root element).
    params : RobotParams
        The description the file should hold.
    foot : (mass, com, inertia), optional
        The foot the file should hold as its own body (``tree.tree_description``).

    Raises
    ------
    ModelFileError
        The file is no model file, its tool cannot load it, or (MJCF) mujoco is missing.
    WorkspaceError
        ``params`` cannot be assembled at home.
    """
    format_name = model_format(path)
    if format_name == "mjcf":
        loaded = load_with_mujoco(path)
    else:
        loaded = load_with_drake(path, format_name)
    return compare_with_description(loaded, tree_description(params, foot))


def add_checked_sdf(plant, path: str | os.PathLike, description: TreeDescription):
    """Parse the SDFormat file at ``path`` into an unfinalized discrete SAP ``plant``, finalize
    the plant and check the file against ``description``.

    Parameters
    ----------
    plant : MultibodyPlant
        Discrete, with the SAP contact approximation (ball constraints need it), not yet
        finalized; the file's model is added to it, then it is finalized.
    path : path
        The SDFormat file (recognised by its root element).
    description : TreeDescription
        What the file must hold (``tree.tree_description`` of the robot, with the foot if
        any).

    Returns
    -------
    model_instance : ModelInstanceIndex
    loop_closures : list of LoopClosure
        The file's ball constraints, in the order of ``description.loop_closures``.

    Raises
    ------
    ModelFileError
        Not an SDFormat file, Drake's parser rejects it, or it does not match (the message
        names the first mismatch).
    """
    format_name = model_format(path)
    if format_name != "sdf":
        raise ModelFileError(
            f"{path} is {format_name.upper()}; the prototype loads SDFormat files (the 'sdf' "
            "export, whose ball constraints close the loops)"
        )
    try:
        (instance,) = Parser(plant).AddModels(str(path))
    except (RuntimeError, ValueError) as e:
        raise ModelFileError(f"Drake's parser cannot load {path}: {e}") from e
    plant.Finalize()
    loops = sdf_ball_constraints(Path(path).read_text(), str(path))
    loaded = drake_loaded_model(plant, plant.CreateDefaultContext(), "sdf", tuple(loops))
    mismatches = compare_with_description(loaded, description)
    if mismatches:
        raise ModelFileError(first_mismatch_message(path, mismatches))
    return instance, [_loop_like(loops, loop) for loop in description.loop_closures]


def _loop_like(loops: list[LoopClosure], wanted: LoopClosure) -> LoopClosure:
    """The loaded loop between the bodies of ``wanted``, oriented as it is."""
    for loop in loops:
        if (loop.body_a, loop.body_b) == (wanted.body_a, wanted.body_b):
            return loop
        if (loop.body_b, loop.body_a) == (wanted.body_a, wanted.body_b):
            return LoopClosure(
                loop.name, loop.body_b, loop.body_a, loop.p_BQ, loop.p_AP, loop.point_W, loop.axis_W
            )
    raise KeyError(wanted.name)  # compare_with_description has found it


def first_mismatch_message(path, mismatches: list[Mismatch]) -> str:
    """One line naming the first mismatch of ``path`` and how many there are."""
    more = f" ({len(mismatches)} mismatches in all)" if len(mismatches) > 1 else ""
    return f"{path} does not match the robot description: {mismatches[0]}{more}"


def compare_with_description(loaded: LoadedModel, description: TreeDescription) -> list[Mismatch]:
    """Every mismatch between a loaded model file and a description (order: module docstring)."""
    return [
        *_body_mismatches(loaded, description),
        *_joint_mismatches(loaded, description),
        *_loop_mismatches(loaded, description),
        *_motor_mismatches(loaded, description),
        *_gravity_mismatches(loaded, description),
    ]


def _text(value) -> str:
    if isinstance(value, str):
        return value
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return f"{float(array):.10g}"
    if array.ndim == 1:
        return "(" + ", ".join(f"{v:.10g}" for v in array) + ")"
    return "[" + "; ".join(_text(row) for row in array) + "]"


def _differs(file_value, description_value, scale: float) -> bool:
    difference = np.asarray(file_value, dtype=float) - np.asarray(description_value, dtype=float)
    return not np.all(np.abs(difference) <= TOLERANCE * scale)


def _compare(item, quantity, file_value, description_value, scale) -> list[Mismatch]:
    if _differs(file_value, description_value, scale):
        return [Mismatch(item, quantity, _text(file_value), _text(description_value))]
    return []


def _presence(item: str, in_file: bool) -> Mismatch:
    return Mismatch(
        item,
        "presence",
        "present" if in_file else "absent",
        "absent" if in_file else "present",
    )


def _body_mismatches(loaded: LoadedModel, description: TreeDescription) -> list[Mismatch]:
    out = []
    for body in description.bodies:
        item = f"body '{body.name}'"
        found = loaded.bodies.get(body.name)
        if found is None:
            out.append(_presence(item, in_file=False))
            continue
        inertia_scale = float(np.abs(body.inertia_B).max())
        out += _compare(item, "mass (kg)", found.mass, body.mass, body.mass)
        out += _compare(item, "centre of mass in its frame (m)", found.com_B, body.com_B, 1.0)
        out += _compare(
            item,
            "central inertia in its frame (kg m^2)",
            found.inertia_B,
            body.inertia_B,
            inertia_scale,
        )
        out += _compare(item, "orientation at home (R_WB)", found.R_WB, body.R_WB, 1.0)
        out += _compare(
            item, "frame origin at home (m)", loaded.body_origins_W[body.name], np.zeros(3), 1.0
        )
    known = {body.name for body in description.bodies}
    for name, body in loaded.bodies.items():
        if name in known or (name == IGNORED_BASE and _massless_on_ground(loaded, body)):
            continue
        out.append(_presence(f"body '{name}'", in_file=True))
    return out


def _massless_on_ground(loaded: LoadedModel, body) -> bool:
    welds = [
        joint
        for joint in loaded.joints.values()
        if joint.child == body.name and joint.kind == "fixed" and joint.parent == WORLD
    ]
    return body.mass == 0.0 and bool(welds)


def _joint_mismatches(loaded: LoadedModel, description: TreeDescription) -> list[Mismatch]:
    out = []
    into = {joint.child: joint for joint in loaded.joints.values()}
    for joint in description.joints:
        found = loaded.joints.get(joint.name) if joint.kind == "revolute" else into.get(joint.child)
        item = f"joint '{joint.name}'"
        if found is None:
            out.append(_presence(item, in_file=False))
            continue
        structure = [
            Mismatch(item, quantity, getattr(found, quantity), getattr(joint, quantity))
            for quantity in ("kind", "parent", "child")
            if getattr(found, quantity) != getattr(joint, quantity)
        ]
        out += structure
        if structure or joint.kind != "revolute":
            continue
        out += _compare(item, "axis in the world at home", found.axis_W, joint.axis_W, 1.0)
        point = loaded.joint_points_W[joint.name]
        off_axis = point - (point @ joint.axis_W) * joint.axis_W
        out += _compare(item, "distance of its axis from O (m)", np.linalg.norm(off_axis), 0.0, 1.0)
        if (found.motor is None) != (joint.motor is None):
            out.append(
                Mismatch(
                    item,
                    "actuation",
                    "passive" if found.motor is None else f"actuated by '{found.motor}'",
                    "passive" if joint.motor is None else f"actuated by '{joint.motor}'",
                )
            )
    expected = {joint.name for joint in description.joints if joint.kind == "revolute"}
    children = {joint.child for joint in description.joints} | {IGNORED_BASE}
    for name, joint in loaded.joints.items():
        if name not in expected and (joint.kind != "fixed" or joint.child not in children):
            out.append(_presence(f"joint '{name}' ({joint.kind})", in_file=True))
    return out


def _loop_mismatches(loaded: LoadedModel, description: TreeDescription) -> list[Mismatch]:
    if loaded.loop_closures is None:  # URDF: the open tree
        return []
    out = []
    remaining = list(loaded.loop_closures)
    for loop in description.loop_closures:
        item = f"loop closure '{loop.name}' ({loop.body_a} - {loop.body_b})"
        match = next(
            (c for c in remaining if {c.body_a, c.body_b} == {loop.body_a, loop.body_b}), None
        )
        if match is None:
            out.append(_presence(item, in_file=False))
            continue
        remaining.remove(match)
        p_AP, p_BQ = match.p_AP, match.p_BQ
        if match.body_a != loop.body_a:
            p_AP, p_BQ = p_BQ, p_AP
        out += _compare(item, f"point in {loop.body_a}'s frame (m)", p_AP, loop.p_AP, 1.0)
        out += _compare(item, f"point in {loop.body_b}'s frame (m)", p_BQ, loop.p_BQ, 1.0)
    for extra in remaining:
        out.append(_presence(f"constraint '{extra.name}' ({extra.body_a} - {extra.body_b})", True))
    return out


def _motor_mismatches(loaded: LoadedModel, description: TreeDescription) -> list[Mismatch]:
    out = [Mismatch("motor", "kind", error, "a torque motor") for error in loaded.motor_errors]
    expected = tuple(joint.name for joint in description.motors)
    if loaded.motor_joints != expected:
        out.append(
            Mismatch(
                "motors",
                "joints driven, in input order",
                _text(", ".join(loaded.motor_joints) or "none"),
                ", ".join(expected),
            )
        )
    return out


def _gravity_mismatches(loaded: LoadedModel, description: TreeDescription) -> list[Mismatch]:
    if loaded.gravity is None:
        return []
    scale = max(float(np.linalg.norm(description.gravity)), 1.0)
    return _compare("gravity", "vector (m/s^2)", loaded.gravity, description.gravity, scale)
