"""The RSPM's open spanning tree as URDF, for tools that cannot close kinematic loops.

URDF describes trees only, so this file is NOT the mechanism: limbs 2 and 3 are open at
their missing joint distal_i -> mp about v_i, and the file says so (and gives the two
ball-constraint points) in its header. Use the SDFormat or MJCF export to simulate the closed
chains. What the file holds:

- a ``world`` link (Drake's and most tools' name for the ground) and ``base``, a massless
  link welded to it that carries the ground's visuals;
- the seven links at their home poses, with ``<inertial>`` at the centre of mass, axes
  aligned with the link frame (rspm-model.md §3);
- continuous joints (no position limits) whose frames are the child link's frame at home,
  axes in that frame; the foot, when its own body, on a fixed joint;
- a ``SimpleTransmission`` per motor (reduction 1), from which Drake makes the actuators
  ``motor_i`` whose input is the paper's tau_i;
- visuals: URDF has no capsule, so each capsule is a cylinder with a sphere at each end.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from rspm_drake.model.files.xml_format import (
    header_lines,
    number,
    numbers,
    roll_pitch_yaw,
    wrapped,
    xml_text,
)
from rspm_drake.model.tree import WORLD, TreeDescription
from rspm_drake.model.visuals import VisualShape

ROBOT_NAME = "rspm"
BASE_LINK = "base"
BASE_WELD = "base_weld"


def urdf_text(description: TreeDescription, source: str = "a RobotParams") -> str:
    """The URDF text of ``description`` (module docstring); ``source`` names its origin."""
    root = ET.Element("robot", {"name": ROBOT_NAME})
    ET.SubElement(root, "link", {"name": WORLD})
    visuals_of = {}
    for shape in description.visuals:
        visuals_of.setdefault(shape.body, []).append(shape)
    base = ET.SubElement(root, "link", {"name": BASE_LINK})
    for shape in visuals_of.get(WORLD, []):
        _add_visuals(base, shape)
    _add_joint(root, BASE_WELD, "fixed", WORLD, BASE_LINK, np.eye(3))
    rotations = {WORLD: np.eye(3)}
    for body in description.bodies:
        rotations[body.name] = body.R_WB
        link = ET.SubElement(root, "link", {"name": body.name})
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", {"xyz": numbers(body.com_B), "rpy": "0 0 0"})
        ET.SubElement(inertial, "mass", {"value": number(body.mass)})
        ET.SubElement(
            inertial,
            "inertia",
            {name: number(body.inertia_B[i, j]) for name, (i, j) in _INERTIA_ENTRIES.items()},
        )
        for shape in visuals_of.get(body.name, []):
            _add_visuals(link, shape)
    for joint in description.joints:
        R_PC = rotations[joint.parent].T @ rotations[joint.child]
        kind = "continuous" if joint.kind == "revolute" else "fixed"
        element = _add_joint(root, joint.name, kind, joint.parent, joint.child, R_PC)
        if joint.kind == "revolute":
            axis_C = rotations[joint.child].T @ joint.axis_W
            ET.SubElement(element, "axis", {"xyz": numbers(axis_C)})
    for joint in description.motors:
        _add_transmission(root, joint.motor, joint.name)
    lines = header_lines(description, "URDF (the OPEN spanning tree)", source)
    lines += _open_tree_lines(description)
    return xml_text(root, lines)


_INERTIA_ENTRIES = {
    "ixx": (0, 0),
    "ixy": (0, 1),
    "ixz": (0, 2),
    "iyy": (1, 1),
    "iyz": (1, 2),
    "izz": (2, 2),
}


def _open_tree_lines(description: TreeDescription) -> list[str]:
    lines = wrapped(
        [
            "THIS FILE IS THE OPEN TREE, NOT THE MECHANISM: URDF cannot close kinematic loops, "
            "so the loop closures of limbs 2 and 3 are missing. To close them, constrain these "
            "points to coincide (a ball constraint each; in body frames, m):"
        ]
    )
    for loop in description.loop_closures:
        lines.append(
            f"  {loop.name}: {loop.body_a} ({numbers(loop.p_AP)}) with {loop.body_b} "
            f"({numbers(loop.p_BQ)})"
        )
    return lines + wrapped(
        [
            "The SDFormat and MJCF exports of the same description close them. URDF has no "
            "capsule: each capsule of the visuals is a cylinder with a sphere at each end."
        ]
    )


def _add_joint(root, name, kind, parent, child, R_PC) -> ET.Element:
    element = ET.SubElement(root, "joint", {"name": name, "type": kind})
    ET.SubElement(element, "parent", {"link": parent})
    ET.SubElement(element, "child", {"link": child})
    ET.SubElement(element, "origin", {"xyz": "0 0 0", "rpy": numbers(roll_pitch_yaw(R_PC))})
    return element


def _add_transmission(root, motor: str, joint: str) -> None:
    transmission = ET.SubElement(root, "transmission", {"name": f"{motor}_transmission"})
    ET.SubElement(transmission, "type").text = "transmission_interface/SimpleTransmission"
    joint_element = ET.SubElement(transmission, "joint", {"name": joint})
    interface = "hardware_interface/EffortJointInterface"
    ET.SubElement(joint_element, "hardwareInterface").text = interface
    actuator = ET.SubElement(transmission, "actuator", {"name": motor})
    ET.SubElement(actuator, "mechanicalReduction").text = "1"


def _add_visuals(link, shape: VisualShape) -> None:
    if shape.kind == "capsule":
        radius, length = shape.size
        _add_visual(link, shape.name, "cylinder", (radius, length), shape.R_BG, shape.p_BG, shape)
        for end, sign in (("end_a", -1.0), ("end_b", 1.0)):
            p_end = shape.p_BG + sign * 0.5 * length * shape.R_BG[:, 2]
            _add_visual(link, f"{shape.name}_{end}", "sphere", (radius,), np.eye(3), p_end, shape)
    else:
        _add_visual(link, shape.name, shape.kind, shape.size, shape.R_BG, shape.p_BG, shape)


def _add_visual(link, name, kind, size, R_BG, p_BG, shape: VisualShape) -> None:
    visual = ET.SubElement(link, "visual", {"name": name})
    ET.SubElement(visual, "origin", {"xyz": numbers(p_BG), "rpy": numbers(roll_pitch_yaw(R_BG))})
    geometry = ET.SubElement(visual, "geometry")
    if kind == "box":
        ET.SubElement(geometry, "box", {"size": numbers(size)})
    elif kind == "sphere":
        ET.SubElement(geometry, "sphere", {"radius": number(size[0])})
    else:
        ET.SubElement(geometry, "cylinder", {"radius": number(size[0]), "length": number(size[1])})
    material = ET.SubElement(visual, "material", {"name": f"{name}_color"})
    ET.SubElement(material, "color", {"rgba": numbers(shape.rgba)})
