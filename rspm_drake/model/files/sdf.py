"""The RSPM as SDFormat for Drake: the spanning tree, and ``<drake:ball_constraint>`` elements
closing limbs 2 and 3.

``pydrake.multibody.parsing.Parser`` loads the file into a discrete MultibodyPlant with the
SAP solver (ball constraints need it). What the file holds:

- one ``<model name="rspm">``; every ``<link>`` at the home pose in the model (= world)
  frame, with its ``<inertial>`` (centre of mass and central inertia in the link frame);
- ``base``: a massless link welded to the world that carries the ground's visuals (a
  model's visuals must belong to a link); it has no effect on the dynamics;
- revolute joints with their axes ``expressed_in="__model__"`` (the world at home) and their
  frames at the child link's origin, O; the passive joints have ``<effort>0</effort>`` so
  that Drake gives them no actuator, and each actuated joint gets one (named after the
  joint, input tau_i);
- ``foot_weld``: a fixed joint, when the foot is its own body.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from rspm_drake.errors import ModelFileError
from rspm_drake.model.files.xml_format import (
    header_lines,
    is_identity,
    number,
    numbers,
    roll_pitch_yaw,
    wrapped,
    xml_text,
)
from rspm_drake.model.tree import WORLD, LoopClosure, TreeDescription

DRAKE_NAMESPACE = "http://drake.mit.edu"
SDF_VERSION = "1.9"
MODEL_NAME = "rspm"
BASE_LINK = "base"  # carries the ground's visuals; welded to the world, massless
BASE_WELD = "base_weld"


def sdf_text(description: TreeDescription, source: str = "a RobotParams") -> str:
    """The SDFormat text of ``description`` (module docstring); ``source`` names its origin."""
    ET.register_namespace("drake", DRAKE_NAMESPACE)
    root = ET.Element("sdf", {"version": SDF_VERSION})
    model = ET.SubElement(root, "model", {"name": MODEL_NAME})
    visuals_of = {}
    for shape in description.visuals:
        visuals_of.setdefault(shape.body, []).append(shape)
    base = ET.SubElement(model, "link", {"name": BASE_LINK})
    _add_inertial(base, 0.0, np.zeros(3), np.zeros((3, 3)))
    for shape in visuals_of.get(WORLD, []):
        _add_visual(base, shape)
    _add_joint_element(model, BASE_WELD, "fixed", WORLD, BASE_LINK)
    for body in description.bodies:
        link = ET.SubElement(model, "link", {"name": body.name})
        ET.SubElement(link, "pose").text = _pose(np.zeros(3), body.R_WB)
        _add_inertial(link, body.mass, body.com_B, body.inertia_B)
        for shape in visuals_of.get(body.name, []):
            _add_visual(link, shape)
    for joint in description.joints:
        element = _add_joint_element(model, joint.name, joint.kind, joint.parent, joint.child)
        if joint.kind == "revolute":
            axis = ET.SubElement(element, "axis")
            ET.SubElement(axis, "xyz", {"expressed_in": "__model__"}).text = numbers(joint.axis_W)
            if joint.motor is None:
                ET.SubElement(ET.SubElement(axis, "limit"), "effort").text = "0"
    for loop in description.loop_closures:
        _add_ball_constraint(model, loop)
    lines = header_lines(description, "SDFormat for Drake", source) + wrapped(
        [
            "Load: pydrake.multibody.parsing.Parser(plant).AddModels(path) into a discrete "
            "plant with the SAP solver (ball constraints need it). The passive joints have a "
            "zero effort limit, so that Drake gives them no actuator; 'base' is a massless link "
            "welded to the world that carries the ground's visuals."
        ]
    )
    return xml_text(root, lines)


def _pose(p, R) -> str:
    return numbers(np.concatenate([p, np.zeros(3) if is_identity(R) else roll_pitch_yaw(R)]))


def _add_joint_element(model, name, kind, parent, child) -> ET.Element:
    element = ET.SubElement(model, "joint", {"name": name, "type": kind})
    ET.SubElement(element, "parent").text = parent
    ET.SubElement(element, "child").text = child
    return element


def _add_inertial(link, mass, com, inertia) -> None:
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "pose").text = _pose(com, np.eye(3))
    ET.SubElement(inertial, "mass").text = number(mass)
    tensor = ET.SubElement(inertial, "inertia")
    for name, (i, j) in _INERTIA_ENTRIES.items():
        ET.SubElement(tensor, name).text = number(inertia[i, j])


_INERTIA_ENTRIES = {
    "ixx": (0, 0),
    "iyy": (1, 1),
    "izz": (2, 2),
    "ixy": (0, 1),
    "ixz": (0, 2),
    "iyz": (1, 2),
}


def _add_visual(link, shape) -> None:
    visual = ET.SubElement(link, "visual", {"name": shape.name})
    ET.SubElement(visual, "pose").text = _pose(shape.p_BG, shape.R_BG)
    geometry = ET.SubElement(ET.SubElement(visual, "geometry"), shape.kind)
    if shape.kind == "box":
        ET.SubElement(geometry, "size").text = numbers(shape.size)
    else:
        ET.SubElement(geometry, "radius").text = number(shape.size[0])
        if shape.kind in ("capsule", "cylinder"):
            ET.SubElement(geometry, "length").text = number(shape.size[1])
    ET.SubElement(ET.SubElement(visual, "material"), "diffuse").text = numbers(shape.rgba)


def _drake(tag: str) -> str:
    return f"{{{DRAKE_NAMESPACE}}}{tag}"


def _add_ball_constraint(model, loop: LoopClosure) -> None:
    element = ET.SubElement(model, _drake("ball_constraint"))
    ET.SubElement(element, _drake("ball_constraint_body_A")).text = loop.body_a
    ET.SubElement(element, _drake("ball_constraint_body_B")).text = loop.body_b
    ET.SubElement(element, _drake("ball_constraint_p_AP")).text = numbers(loop.p_AP)
    ET.SubElement(element, _drake("ball_constraint_p_BQ")).text = numbers(loop.p_BQ)


def sdf_ball_constraints(text: str, where: str = "the SDFormat file") -> list[LoopClosure]:
    """The ``<drake:ball_constraint>`` elements of an SDFormat text, as loop closures.

    Drake's Python bindings do not return a plant's ball constraints, so they are read from
    the text Drake parsed (``//model/drake:ball_constraint``). ``point_W`` and ``axis_W`` are
    not in the file and are left NaN; a scoped body name (``rspm::mp``) keeps its last part.

    Raises
    ------
    ModelFileError
        Malformed XML, or a constraint with a missing or non-numeric element.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise ModelFileError(f"{where} is not well-formed XML: {e}") from e
    loops = []
    for k, element in enumerate(root.iter(_drake("ball_constraint"))):

        def read(tag, element=element, k=k):
            child = element.find(_drake(tag))
            if child is None or not (child.text or "").strip():
                raise ModelFileError(f"{where}: ball constraint {k + 1} has no <drake:{tag}>")
            return child.text.strip()

        def vector(tag, read=read, k=k):
            try:
                values = np.array([float(v) for v in read(tag).split()])
            except ValueError as e:
                raise ModelFileError(f"{where}: ball constraint {k + 1}: <drake:{tag}>: {e}") from e
            if values.shape != (3,):
                raise ModelFileError(
                    f"{where}: ball constraint {k + 1}: <drake:{tag}> has {values.size} "
                    "numbers; expected 3"
                )
            return values

        loops.append(
            LoopClosure(
                f"ball constraint {k + 1}",
                read("ball_constraint_body_A").split("::")[-1],
                read("ball_constraint_body_B").split("::")[-1],
                vector("ball_constraint_p_AP"),
                vector("ball_constraint_p_BQ"),
                np.full(3, np.nan),
                np.full(3, np.nan),
            )
        )
    return loops
