"""What the three model-file writers share: numbers as text, rotations, the header comment.

Numbers are written with Python's shortest round-trip representation (``repr``), so a file
read back gives the description's float64 values exactly; only the rotations pass through
roll-pitch-yaw angles or quaternions (about 1e-16).
"""

from __future__ import annotations

import math
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix

from rspm_drake.model.tree import BALL_CONSTRAINT_RADIUS, TreeDescription


def number(value) -> str:
    """``value`` as the shortest text that reads back as the same float64."""
    return repr(float(value))


def numbers(values) -> str:
    """Space-separated ``number`` of each value."""
    return " ".join(number(v) for v in np.ravel(values))


def roll_pitch_yaw(R) -> np.ndarray:
    """(roll, pitch, yaw) in rad of a rotation matrix, R = Rz(yaw) Ry(pitch) Rx(roll)
    (the convention of SDFormat and URDF poses)."""
    return RollPitchYaw(RotationMatrix(np.asarray(R, dtype=float))).vector()


def quaternion_wxyz(R) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of a rotation matrix (MJCF's order)."""
    q = RotationMatrix(np.asarray(R, dtype=float)).ToQuaternion()
    return np.array([q.w(), q.x(), q.y(), q.z()])


def is_identity(R) -> bool:
    """Whether a rotation matrix is exactly the identity (its pose needs no rotation)."""
    return bool(np.array_equal(np.asarray(R, dtype=float), np.eye(3)))


def header_lines(description: TreeDescription, format_name: str, source: str) -> list[str]:
    """The conventions every exported file states at its top (lines of at most 88 characters).

    Parameters
    ----------
    description : TreeDescription
        The exported tree: its gravity, home Theta and loop closures are stated.
    format_name : str
        How the header names the file's format, e.g. "SDFormat for Drake".
    source : str
        Where the description came from (e.g. a robot file's path).
    """
    theta_deg = ", ".join(f"{math.degrees(t):.6f}" for t in description.home.theta)
    paragraphs = [
        f"RSPM (3-RRR spherical parallel manipulator) as {format_name}, written by rspm-drake "
        f"from {source}. Conventions: shared/design/rspm-model.md.",
        "World frame: origin O at the centre of rotation (every joint axis passes through it), "
        f"z up, gravity ({numbers(description.gravity)}) m/s^2. Every body frame has its origin "
        "at O and the axes of rspm-model.md section 3 at home (x = 0); the MP frame is the "
        "world there. Inertias are about each body's centre of mass, in its body frame.",
        "Every joint angle is zero at home: actuated_i = Theta_i - Theta_i(home), with "
        f"Theta(home) = ({theta_deg}) deg; passive_i = beta_i - beta_i(home); platform_1 = "
        "zeta_1 - zeta_1(home). The actuated axes are -u_i, so the motor torque on actuated_i "
        "is the paper's tau_i (N m; the moment -tau_i u_i on proximal_i).",
    ]
    if description.loop_closures:
        paragraphs.append(
            "Limbs 2 and 3 miss their revolute joint distal_i -> mp about v_i; each is closed by "
            f"a ball constraint at the point {BALL_CONSTRAINT_RADIUS} m * v_i on that axis (as "
            "every body turns about O, it leaves distal_i and mp free to turn about v_i only)."
        )
    return wrapped(paragraphs)


def wrapped(paragraphs: list[str]) -> list[str]:
    """The paragraphs as lines of at most 88 characters."""
    return [line for paragraph in paragraphs for line in textwrap.wrap(paragraph, 88)]


def xml_text(root: ET.Element, comment_lines: list[str], declaration: bool = True) -> str:
    """``root`` as indented XML text, after an XML comment of ``comment_lines``.

    Parameters
    ----------
    root : Element
        The file's root element (indented in place, two spaces a level).
    comment_lines : list of str
        The comment's lines, each written indented by two spaces.
    declaration : bool
        Start with the XML declaration ``<?xml version="1.0"?>`` (the MJCF writer omits it).
    """
    ET.indent(root, space="  ")
    body = ET.tostring(root, encoding="unicode")
    comment = "<!--\n" + "\n".join(f"  {line}" for line in comment_lines) + "\n-->\n"
    head = '<?xml version="1.0"?>\n' if declaration else ""
    return head + comment + body + "\n"
