"""Illustration geometry of the RSPM as primitive shapes: the links, motors, base, MP, foot.

The shapes have no effect on the dynamics. They are described once, here, in each body's
frame (rspm-model.md §3), and drawn from this one list by the Drake prototype
(``systems/prototype.py``) and by the model files (``model/files``):

- each link is a chain of capsules along its great-circle arc (the proximal arc from u_i to
  w_i, then a pin along w_i down to the distal arc's radius; the distal arc from w_i to
  v_i), at the arc radius R of a thin link whose centre of mass lies at r_p or r_d;
- each motor is a cylinder along u_i outside the proximal arc, and capsules join the motors
  into the base triangle; a small sphere marks O;
- the MP is a disk through the ends r_d v_i0 of the distal arcs, with a sphere at its
  centre of mass; the foot, when present, is the solid box of its inertia.

Every shape with an axis (capsule, cylinder) has it along the shape frame's z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RotationMatrix

from rspm_drake.model.params import RobotParams

WORLD = "world"  # the body name of shapes fixed to the ground

# Primitive shapes and the meaning of ``VisualShape.size`` for each (m).
SHAPE_SIZES = {
    "capsule": ("radius", "length"),  # length of the straight part, without the end caps
    "cylinder": ("radius", "length"),
    "sphere": ("radius",),
    "box": ("x", "y", "z"),  # full edge lengths
}

LINK_RADIUS = 0.008  # m, capsule radius of the curved links
ARC_SEGMENTS = 10
MOTOR_RADIUS = 0.022  # m
BASE_BAR_RADIUS = 0.012  # m
CENTRE_RADIUS = 0.006  # m
PLATFORM_THICKNESS = 0.008  # m
PLATFORM_COM_RADIUS = 0.012  # m
LIMB_COLORS = (
    (0.85, 0.33, 0.10, 1.0),
    (0.13, 0.55, 0.13, 1.0),
    (0.12, 0.38, 0.80, 1.0),
)
DISTAL_SHADE = 0.7  # distal links: their limb's colour, darker
BASE_COLOR = (0.35, 0.35, 0.38, 1.0)
PLATFORM_COLOR = (0.80, 0.80, 0.82, 0.9)
FOOT_COLOR = (0.93, 0.76, 0.62, 0.9)


@dataclass(frozen=True, eq=False)
class VisualShape:
    """One primitive shape fixed to a body.

    Attributes
    ----------
    body : str
        The body it is fixed to (``WORLD`` for the ground).
    name : str
        Unique among the shapes.
    kind : str
        One of ``SHAPE_SIZES``: "capsule", "cylinder", "sphere", "box".
    size : tuple of float
        m, as ``SHAPE_SIZES[kind]`` names them.
    R_BG : ndarray (3, 3)
        Orientation of the shape frame G in the body frame B (the shape's axis is G's z).
    p_BG : ndarray (3,)
        m, origin of G (the shape's centre) in B.
    rgba : tuple of float
        Colour, each in [0, 1].
    """

    body: str
    name: str
    kind: str
    size: tuple[float, ...]
    R_BG: np.ndarray
    p_BG: np.ndarray
    rgba: tuple[float, float, float, float]


def link_arc_radius(com_radius: float, arc_angle: float) -> float:
    """Radius R of a thin circular link of angle alpha whose com lies at ``com_radius``.

    A thin arc has its centre of mass at k R from the centre, k = sin(alpha/2) / (alpha/2)
    (rspm-model.md §3: R = 0.287 m proximal, 0.210 m distal for the paper's robot).
    """
    k = math.sin(arc_angle / 2.0) / (arc_angle / 2.0)
    return com_radius / k


def great_circle_points(a, b, radius: float, count: int) -> np.ndarray:
    """``count`` points (count, 3) on the great-circle arc from unit(a) to unit(b), at radius.

    Parameters
    ----------
    a, b : (3,) array
        Directions of the arc's two ends (any length > 0; not opposite).
    radius : float
        The sphere's radius about O, m.
    count : int
        Number of points, both ends included, evenly spaced in angle.
    """
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    angle = math.acos(float(np.clip(a @ b, -1.0, 1.0)))
    s = np.linspace(0.0, 1.0, count)[:, None]
    if angle < 1e-9:
        return radius * np.repeat(a[None], count, axis=0)
    return radius * (np.sin((1 - s) * angle) * a + np.sin(s * angle) * b) / math.sin(angle)


def equivalent_box_size(mass: float, inertia) -> tuple[np.ndarray, np.ndarray]:
    """Edge lengths (3,) and axes (columns of a rotation) of the solid box of equal inertia."""
    moments, axes = np.linalg.eigh(np.asarray(inertia, dtype=float))
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    squares = 6.0 / mass * (moments.sum() - 2.0 * moments)  # a_k² = 6 (I_sum - 2 I_k) / m
    return np.sqrt(np.maximum(squares, 1e-8)), axes


def segment_shape(body, name, kind, radius, p0, p1, rgba) -> VisualShape:
    """A capsule or cylinder of ``radius`` from point p0 to p1 (both in the body frame).

    Parameters
    ----------
    body : str
        The body the shape is fixed to (``WORLD`` for the ground).
    name : str
        The shape's name, unique among the shapes.
    kind : str
        "capsule" or "cylinder".
    radius : float
        m.
    p0, p1 : (3,) array
        The ends of the shape's axis in the body frame, m (a capsule's caps go beyond them);
        distinct points.
    rgba : tuple of float
        Colour, each in [0, 1].

    Returns
    -------
    VisualShape
        Centred at the midpoint, its frame's z along p1 - p0, size (radius, ``|p1 - p0|``).
    """
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    direction = p1 - p0
    length = float(np.linalg.norm(direction))
    R_BG = RotationMatrix.MakeFromOneVector(direction, 2).matrix()
    return VisualShape(body, name, kind, (radius, length), R_BG, 0.5 * (p0 + p1), rgba)


def polyline_shapes(body, R_WB, points_W, radius, rgba, name) -> list[VisualShape]:
    """Capsules along a polyline given in world coordinates at home, in the body's frame.

    Parameters
    ----------
    body : str
        The body the capsules are fixed to.
    R_WB : (3, 3) array
        The body frame's orientation in the world at home (its origin is O).
    points_W : (K, 3) array
        The polyline's vertices in the world at home, m.
    radius : float
        The capsules' radius, m.
    rgba : tuple of float
        Colour, each in [0, 1].
    name : str
        The capsules are named ``<name>_0`` to ``<name>_<K-2>``.

    Returns
    -------
    list of VisualShape
        K - 1 capsules, one per segment.
    """
    points_B = np.asarray(points_W) @ R_WB  # rows: R_WB^T p
    return [
        segment_shape(body, f"{name}_{k}", "capsule", radius, points_B[k], points_B[k + 1], rgba)
        for k in range(len(points_B) - 1)
    ]


def visual_shapes(
    params: RobotParams, u, w, v, rotations: dict[str, np.ndarray], foot=None
) -> list[VisualShape]:
    """The RSPM's illustration shapes at home (see the module docstring).

    Parameters
    ----------
    params : RobotParams
    u, w, v : ndarray (3, 3)
        Rows u_i, w_i, v_i at home (rspm-model.md §2).
    rotations : dict of str to ndarray (3, 3)
        R_WB of each moving body at home.
    foot : (mass, com, inertia), optional
        The foot's mass (kg), centre of mass and central inertia in the MP frame; adds its box.
    """
    r_p = link_arc_radius(params.proximal_com_radius, params.alpha1)
    r_d = link_arc_radius(params.distal_com_radius, params.alpha2)
    n = ARC_SEGMENTS + 1
    shapes, motor_tops = [], []
    for i in range(3):
        color = LIMB_COLORS[i]
        shade = (*(DISTAL_SHADE * c for c in color[:3]), color[3])
        proximal, distal = f"proximal_{i + 1}", f"distal_{i + 1}"
        shapes += polyline_shapes(
            proximal,
            rotations[proximal],
            np.vstack([great_circle_points(u[i], w[i], r_p, n), [r_d * w[i]]]),
            LINK_RADIUS,
            color,
            f"{proximal}_arc",
        )
        shapes += polyline_shapes(
            distal,
            rotations[distal],
            great_circle_points(w[i], v[i], r_d, n),
            LINK_RADIUS,
            shade,
            f"{distal}_arc",
        )
        shapes.append(
            segment_shape(
                WORLD,
                f"motor_{i + 1}",
                "cylinder",
                MOTOR_RADIUS,
                1.02 * r_p * u[i],
                1.22 * r_p * u[i],
                BASE_COLOR,
            )
        )
        motor_tops.append(1.22 * r_p * u[i])
    for i in range(3):
        shapes.append(
            segment_shape(
                WORLD,
                f"base_{i + 1}",
                "capsule",
                BASE_BAR_RADIUS,
                motor_tops[i],
                motor_tops[(i + 1) % 3],
                BASE_COLOR,
            )
        )
    identity = np.eye(3)
    shapes.append(
        VisualShape(WORLD, "centre", "sphere", (CENTRE_RADIUS,), identity, np.zeros(3), BASE_COLOR)
    )
    # The MP frame is the world at home, so v_i0 = v_i there.
    centre = r_d * v.mean(axis=0)
    disk_radius = float(np.linalg.norm(r_d * v[0] - centre))
    shapes.append(
        VisualShape(
            "mp",
            "platform",
            "cylinder",
            (disk_radius, PLATFORM_THICKNESS),
            identity,
            centre,
            PLATFORM_COLOR,
        )
    )
    shapes.append(
        VisualShape(
            "mp",
            "platform_com",
            "sphere",
            (PLATFORM_COM_RADIUS,),
            identity,
            np.array(params.platform_com),
            PLATFORM_COLOR,
        )
    )
    if foot is not None:
        mass, com, inertia = foot
        size, axes = equivalent_box_size(mass, inertia)
        shapes.append(
            VisualShape("foot", "foot", "box", tuple(float(s) for s in size), axes, com, FOOT_COLOR)
        )
    return shapes
