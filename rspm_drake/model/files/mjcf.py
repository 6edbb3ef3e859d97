"""The RSPM as MJCF for MuJoCo: the same 7-body tree, ``connect`` equalities closing limbs 2
and 3, and motors whose control is the paper's tau.

What the file holds (its API; a MuJoCo plant relies on these names and meanings):

- bodies ``proximal_i``, ``distal_i`` (i = 1, 2, 3), ``mp`` (a child of ``distal_1``) and,
  when the foot is its own body, ``foot`` (a child of ``mp`` without a joint: welded). Each
  body frame has its origin at O and the axes of rspm-model.md §3 at home; ``<inertial>``
  gives the centre of mass and the full central inertia in that frame;
- hinge joints ``actuated_i`` (world -> proximal_i, axis -u_i), ``passive_i``
  (proximal_i -> distal_i, axis w_i), ``platform_1`` (distal_1 -> mp, axis v_1), all through
  O, each zero at home (``qpos0`` is the assembled home pose); the joint angles are
  (Theta_i, beta_i, zeta_1) minus their home values;
- ``<equality>``: ``loop_2`` and ``loop_3`` connect ``distal_i`` and ``mp`` at the point
  0.2 m · v_i (``anchor`` in distal_i's frame), with ``LOOP_SOLREF`` and ``LOOP_SOLIMP``:
  MuJoCo's default softness leaves a ~160 um loop gap at a 0.5 ms step; the stiffest
  reference MuJoCo allows at that step closes it to ~0.03 um (implicitfast) and ~0.0004 um
  (RK4), measured from home;
- ``<actuator>``: ``motor_i`` on ``actuated_i``, gear 1, no control limit: its control is
  the paper's tau_i (N·m);
- ``<option>``: timestep ``MJCF_TIME_STEP`` (the prototype's 0.5 ms), integrator
  ``MJCF_INTEGRATOR``, gravity of the description, contacts disabled (every geom is a
  visual: ``contype = conaffinity = 0``). A plant may change ``model.opt`` after loading;
  ``LOOP_SOLREF``'s time constant must stay >= 2 timesteps.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from rspm_drake.model.files.xml_format import (
    header_lines,
    is_identity,
    number,
    numbers,
    quaternion_wxyz,
    wrapped,
    xml_text,
)
from rspm_drake.model.tree import WORLD, TreeDescription

MODEL_NAME = "rspm"
MJCF_TIME_STEP = 5e-4  # s
MJCF_INTEGRATOR = "RK4"  # matched the explicit model to ~1e-7 deg over 2 s from home
LOOP_SOLREF = (0.001, 1.0)  # (time constant s, damping ratio): the stiffest at 0.5 ms
LOOP_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)  # impedance near 1 at every gap


def mjcf_text(description: TreeDescription, source: str = "a RobotParams") -> str:
    """The MJCF text of ``description`` (module docstring); ``source`` names its origin."""
    root = ET.Element("mujoco", {"model": MODEL_NAME})
    ET.SubElement(root, "compiler", {"angle": "radian", "autolimits": "true"})
    option = ET.SubElement(
        root,
        "option",
        {
            "timestep": number(MJCF_TIME_STEP),
            "integrator": MJCF_INTEGRATOR,
            "gravity": numbers(description.gravity),
        },
    )
    ET.SubElement(option, "flag", {"contact": "disable"})
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", {"contype": "0", "conaffinity": "0"})
    _add_bodies(ET.SubElement(root, "worldbody"), description)
    equality = ET.SubElement(root, "equality")
    for loop in description.loop_closures:
        ET.SubElement(
            equality,
            "connect",
            {
                "name": loop.name,
                "body1": loop.body_a,
                "body2": loop.body_b,
                "anchor": numbers(loop.p_AP),
                "solref": numbers(LOOP_SOLREF),
                "solimp": numbers(LOOP_SOLIMP),
            },
        )
    actuator = ET.SubElement(root, "actuator")
    for joint in description.motors:
        ET.SubElement(actuator, "motor", {"name": joint.motor, "joint": joint.name, "gear": "1"})
    lines = header_lines(description, "MJCF for MuJoCo", source) + wrapped(
        [
            "Load: mujoco.MjModel.from_xml_path(path); qpos0 is the assembled home pose. The "
            "connect constraints use the stiffest reference MuJoCo allows at a 0.5 ms step "
            "(solref time constant = 2 timesteps); a larger timestep needs a larger one."
        ]
    )
    return xml_text(root, lines, declaration=False)


def _add_bodies(world: ET.Element, description: TreeDescription) -> None:
    """The ground's geoms, then each body nested in its parent, with inertial, joint, geoms."""
    visuals_of = {}
    for shape in description.visuals:
        visuals_of.setdefault(shape.body, []).append(shape)
    for shape in visuals_of.get(WORLD, []):
        _add_geom(world, shape)
    elements = {WORLD: world}
    rotations = {WORLD: np.eye(3)}
    joint_into = {joint.child: joint for joint in description.joints}
    for body in description.bodies:  # parents come before their children
        joint = joint_into[body.name]
        R_PB = rotations[joint.parent].T @ body.R_WB
        attributes = {"name": body.name}
        if not is_identity(R_PB):
            attributes["quat"] = numbers(quaternion_wxyz(R_PB))
        element = ET.SubElement(elements[joint.parent], "body", attributes)
        elements[body.name], rotations[body.name] = element, body.R_WB
        inertia = [body.inertia_B[i, j] for i, j in _INERTIA_ORDER]
        ET.SubElement(
            element,
            "inertial",
            {
                "pos": numbers(body.com_B),
                "mass": number(body.mass),
                "fullinertia": numbers(inertia),
            },
        )
        if joint.kind == "revolute":  # a body without a joint is welded to its parent
            axis_B = body.R_WB.T @ joint.axis_W
            ET.SubElement(
                element,
                "joint",
                {"name": joint.name, "type": "hinge", "pos": "0 0 0", "axis": numbers(axis_B)},
            )
        for shape in visuals_of.get(body.name, []):
            _add_geom(element, shape)


_INERTIA_ORDER = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # MJCF's fullinertia

# MJCF sizes: capsule and cylinder (radius, half-length), sphere (radius), box half-edges.
_HALF = {"capsule": (1.0, 0.5), "cylinder": (1.0, 0.5), "sphere": (1.0,), "box": (0.5,) * 3}


def _add_geom(parent, shape) -> None:
    attributes = {
        "name": shape.name,
        "type": shape.kind,
        "size": numbers(np.multiply(shape.size, _HALF[shape.kind])),
        "pos": numbers(shape.p_BG),
        "rgba": numbers(shape.rgba),
    }
    if not is_identity(shape.R_BG):
        attributes["quat"] = numbers(quaternion_wxyz(shape.R_BG))
    ET.SubElement(parent, "geom", attributes)
