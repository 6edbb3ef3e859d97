"""The robot description: geometry, masses and inertias of the 3-RRR RSPM.

Conventions are those of ``shared/design/rspm-model.md`` (sections 2 and 3). SI units inside;
degrees and g·mm² only in YAML files, in fields whose names say so.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from rspm_drake.errors import ParameterError
from rspm_drake.io import parse_yaml, write_text_atomic
from rspm_drake.schema import Checks

G_MM2_TO_KG_M2 = 1e-9
PAPER_YAML = Path(__file__).parents[1] / "robots" / "rspm_paper.yaml"


def _read_only(array) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


def _check_finite(name: str, value) -> None:
    if not np.all(np.isfinite(np.asarray(value, dtype=float))):
        raise ParameterError(f"{name} = {value!r} is not finite; expected a real number")


def check_inertia(name: str, inertia: np.ndarray) -> None:
    """Raise ParameterError unless ``inertia`` is a physical central rotational inertia.

    Physical means symmetric, positive definite, and principal moments obeying the triangle
    inequality (I1 + I2 >= I3 for every ordering).
    """
    inertia = np.asarray(inertia, dtype=float)
    if inertia.shape != (3, 3):
        raise ParameterError(f"{name} has shape {inertia.shape}; expected (3, 3)")
    _check_finite(name, inertia)
    scale = max(np.abs(inertia).max(), 1e-300)
    if np.abs(inertia - inertia.T).max() > 1e-12 * scale:
        raise ParameterError(f"{name} is not symmetric: {inertia.tolist()}")
    moments = np.linalg.eigvalsh(inertia)
    if moments[0] <= 0.0:
        raise ParameterError(
            f"{name} is not positive definite: principal moments {moments.tolist()} kg·m²; "
            "expected all > 0"
        )
    if moments[0] + moments[1] < moments[2] * (1.0 - 1e-9):
        raise ParameterError(
            f"{name} violates the triangle inequality: principal moments {moments.tolist()} "
            f"kg·m² have I1 + I2 = {moments[0] + moments[1]:.6g} < I3 = {moments[2]:.6g}"
        )


@dataclass(frozen=True, eq=False)
class BodyParams:
    """Mass and rotational inertia of one rigid body.

    Attributes
    ----------
    mass : float
        kg, > 0.
    inertia : ndarray (3, 3)
        kg·m², about the centre of mass, expressed in the body frame of rspm-model.md §3.
    """

    mass: float
    inertia: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "inertia", _read_only(self.inertia))

    def validate(self, name: str) -> None:
        _check_finite(f"{name}.mass", self.mass)
        if not self.mass > 0.0:
            raise ParameterError(f"{name}.mass = {self.mass} kg is not physical; expected > 0")
        check_inertia(f"{name}.inertia", self.inertia)

    def scaled(self, factor: float) -> BodyParams:
        return BodyParams(mass=self.mass * factor, inertia=self.inertia * factor)


@dataclass(frozen=True, eq=False)
class RobotParams:
    """The RSPM robot description (rspm-model.md §2-3). All angles in rad, lengths in m.

    Attributes
    ----------
    alpha1, alpha2 : float
        Arc angles of the proximal and distal links (Table II), in (0, pi).
    gamma : float
        Angle between the base normal and each actuated axis u_i (Table II), in (0, pi).
    eta : ndarray (3,)
        Limb placement angles eta_i (Eq. (1)).
    proximal, distal, platform : BodyParams
        Table I masses and inertias (every limb shares the link values).
    proximal_com_radius, distal_com_radius : float
        Distance r_p, r_d from O to the link's centre of mass along unit(u_i + w_i) and
        unit(w_i + v_i).
    platform_com : ndarray (3,)
        Centre of mass of the MP in the MP frame (default (0, 0, -h), h = 0.10 m).
    gravity : ndarray (3,)
        m/s², world frame.
    """

    alpha1: float
    alpha2: float
    gamma: float
    eta: np.ndarray
    proximal: BodyParams
    distal: BodyParams
    platform: BodyParams
    proximal_com_radius: float = 0.263
    distal_com_radius: float = 0.192
    platform_com: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -0.10]))
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))

    def __post_init__(self):
        for name in ("eta", "platform_com", "gravity"):
            object.__setattr__(self, name, _read_only(getattr(self, name)))
        self.validate()

    # -- construction -------------------------------------------------------------------
    @classmethod
    def paper(cls) -> RobotParams:
        """The paper's robot (Tables I and II, rspm-model.md §3); read once (the description
        is immutable), so a campaign's thousands of runs do not parse the file each.

        Examples
        --------
        >>> import numpy as np
        >>> from rspm_drake.model.params import RobotParams
        >>> robot = RobotParams.paper()
        >>> np.degrees([robot.alpha1, robot.alpha2, robot.gamma]).round(2).tolist()
        [82.92, 82.92, 60.0]
        >>> robot.proximal.mass, robot.distal.mass, robot.platform.mass  # kg, Table I
        (0.51131, 0.37098, 0.52241)
        >>> RobotParams.paper() is robot  # read once
        True
        """
        return _paper_robot() if cls is RobotParams else cls.from_yaml(PAPER_YAML)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> RobotParams:
        """Load a robot description file (see ``rspm_drake/robots/rspm_paper.yaml``).

        Raises
        ------
        FileNotFoundError
            No file at ``path``.
        ParameterError
            Malformed YAML, a missing or unknown key, or a value outside its valid range,
            naming the field and its line.
        """
        path = Path(path)
        document = parse_yaml(path.read_text(), str(path), ParameterError)
        with document.located() as data:
            return cls.from_dict(data, source=document.source)

    @classmethod
    def from_dict(cls, data, source: str = "robot description") -> RobotParams:
        """The robot of a description mapping (the keys of ``rspm_paper.yaml``).

        Raises
        ------
        ParameterError
            Naming ``source`` and the field.
        """
        reader = _Reader(data, source)
        geometry = reader.section("geometry", ("alpha1_deg", "alpha2_deg", "gamma_deg", "eta_deg"))
        bodies = reader.section("bodies", ("proximal", "distal", "platform"))
        reader.finish(("geometry", "bodies", "gravity_m_s2"))

        def body(name: str, position_key: str):
            where = f"{source}: bodies.{name}"
            sub = _Reader(bodies[name], where)
            sub.finish(("mass_kg", position_key, "inertia_g_mm2"))
            inertia = _inertia_from_table(sub.require("inertia_g_mm2"), where)
            mass = _check.number(sub.require("mass_kg"), f"{where}.mass_kg")
            return BodyParams(mass, inertia), sub.require(position_key)

        def number(value, key: str) -> float:
            return _check.number(value, f"{source}: {key}")

        def vector(value, key: str) -> np.ndarray:
            return _vector(value, 3, f"{source}: {key}")

        proximal, r_p = body("proximal", "com_radius_m")
        distal, r_d = body("distal", "com_radius_m")
        platform, com = body("platform", "com_m")
        values = {
            "alpha1": math.radians(number(geometry["alpha1_deg"], "geometry.alpha1_deg")),
            "alpha2": math.radians(number(geometry["alpha2_deg"], "geometry.alpha2_deg")),
            "gamma": math.radians(number(geometry["gamma_deg"], "geometry.gamma_deg")),
            "eta": np.radians(vector(geometry["eta_deg"], "geometry.eta_deg")),
            "proximal": proximal,
            "distal": distal,
            "platform": platform,
            "proximal_com_radius": number(r_p, "bodies.proximal.com_radius_m"),
            "distal_com_radius": number(r_d, "bodies.distal.com_radius_m"),
            "platform_com": vector(com, "bodies.platform.com_m"),
            "gravity": vector(data.get("gravity_m_s2", [0.0, 0.0, -9.81]), "gravity_m_s2"),
        }
        try:
            return cls(**values)
        except ParameterError as e:  # validate() names the quantity first: "alpha1 = ..."
            quantity = re.match(r"[\w.]*", str(e)).group()
            at = f"{source}: {_YAML_KEYS[quantity]}" if quantity in _YAML_KEYS else None
            _check.fail(source, str(e), at=at, cause=e)
        except (TypeError, ValueError) as e:
            raise ParameterError(f"{source}: {e}") from e

    def to_dict(self) -> dict:
        def table(inertia):
            i = np.asarray(inertia) / G_MM2_TO_KG_M2
            return {
                "Ix": float(i[0, 0]),
                "Iy": float(i[1, 1]),
                "Iz": float(i[2, 2]),
                "Ixy": float(i[0, 1]),
                "Ixz": float(i[0, 2]),
                "Iyz": float(i[1, 2]),
            }

        return {
            "geometry": {
                "alpha1_deg": math.degrees(self.alpha1),
                "alpha2_deg": math.degrees(self.alpha2),
                "gamma_deg": math.degrees(self.gamma),
                "eta_deg": [float(e) for e in np.degrees(self.eta)],
            },
            "bodies": {
                "proximal": {
                    "mass_kg": self.proximal.mass,
                    "com_radius_m": self.proximal_com_radius,
                    "inertia_g_mm2": table(self.proximal.inertia),
                },
                "distal": {
                    "mass_kg": self.distal.mass,
                    "com_radius_m": self.distal_com_radius,
                    "inertia_g_mm2": table(self.distal.inertia),
                },
                "platform": {
                    "mass_kg": self.platform.mass,
                    "com_m": [float(c) for c in self.platform_com],
                    "inertia_g_mm2": table(self.platform.inertia),
                },
            },
            "gravity_m_s2": [float(g) for g in self.gravity],
        }

    def to_yaml(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write this description as YAML, atomically; refuses to overwrite unless asked."""
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
        text = (
            "# RSPM robot description (rspm-drake). Angles in degrees, masses in kg,\n"
            "# lengths in m, inertias in g·mm² about each body's centre of mass in its body frame\n"
            "# (rspm-model.md section 3).\n" + yaml.safe_dump(self.to_dict(), sort_keys=False)
        )
        write_text_atomic(path, text)
        return path

    # -- validation -----------------------------------------------------------------------
    def validate(self) -> None:
        for name in ("alpha1", "alpha2", "gamma"):
            value = getattr(self, name)
            _check_finite(name, value)
            if not 0.0 < value < math.pi:
                raise ParameterError(
                    f"{name} = {math.degrees(value):.4g}° is outside the valid range (0°, 180°)"
                )
        if self.eta.shape != (3,):
            raise ParameterError(f"eta has shape {self.eta.shape}; expected (3,)")
        _check_finite("eta", self.eta)
        for name in ("proximal", "distal", "platform"):
            getattr(self, name).validate(name)
        for name in ("proximal_com_radius", "distal_com_radius"):
            value = getattr(self, name)
            _check_finite(name, value)
            if not 0.0 < value < 10.0:
                raise ParameterError(f"{name} = {value} m is outside the valid range (0, 10) m")
        for name in ("platform_com", "gravity"):
            vector = getattr(self, name)
            if vector.shape != (3,):
                raise ParameterError(f"{name} has shape {vector.shape}; expected (3,)")
            _check_finite(name, vector)

    # -- derived data -----------------------------------------------------------------------
    @cached_property
    def packed(self) -> np.ndarray:
        """Flat float64 array read by the compiled kernels (layout in ``_kernels.py``)."""
        from rspm_drake.model.kernels import geometry_block

        base = np.concatenate(
            [
                [self.alpha1, self.alpha2, self.gamma],
                self.eta,
                [self.proximal.mass, self.proximal_com_radius],
                self.proximal.inertia.ravel(),
                [self.distal.mass, self.distal_com_radius],
                self.distal.inertia.ravel(),
                [self.platform.mass],
                self.platform_com,
                self.platform.inertia.ravel(),
                self.gravity,
            ]
        )
        return _read_only(np.concatenate([base, geometry_block(base)]))

    def replace(self, **changes) -> RobotParams:
        return dataclasses.replace(self, **changes)


# The controller-model parameters that vary on their own (scenarios.md, per-parameter
# uncertainty): each body's mass and inertia together, each kinematic angle but eta_1 (the
# limb placement reference, 0 by definition), and each body's centre-of-mass distance from O.
MODEL_SCALES = (
    "proximal_inertia",
    "distal_inertia",
    "platform_inertia",
    "alpha1",
    "alpha2",
    "gamma",
    "eta_2",
    "eta_3",
    "proximal_com",
    "distal_com",
    "platform_com",
)
INERTIA_SCALES = MODEL_SCALES[:3]  # scaled together by perturbed's inertia_scale
KINEMATIC_SCALES = MODEL_SCALES[3:8]  # scaled together by perturbed's kinematic_scale
COM_SCALES = MODEL_SCALES[8:]  # kept by perturbed (the paper's uncertainty leaves them)


def uniform_scale(name: str, inertia_scale: float, kinematic_scale: float) -> float:
    """The factor ``perturbed(params, inertia_scale, kinematic_scale)`` gives the parameter
    ``name`` of ``MODEL_SCALES`` (1 for a centre-of-mass distance).

    Parameters
    ----------
    name : str
        A factor of ``MODEL_SCALES`` (a name outside it also gets 1).
    inertia_scale : float
        The factor of the names of ``INERTIA_SCALES`` (every body's mass and inertia).
    kinematic_scale : float
        The factor of the names of ``KINEMATIC_SCALES`` (alpha1, alpha2, gamma, eta_2, eta_3).
    """
    if name in INERTIA_SCALES:
        return inertia_scale
    return kinematic_scale if name in KINEMATIC_SCALES else 1.0


def com_distance(params: RobotParams, name: str) -> float:
    """The centre-of-mass distance from O, m, of the factor ``name`` of ``COM_SCALES``."""
    if name == "platform_com":
        return float(np.linalg.norm(params.platform_com))
    return float(getattr(params, f"{name}_radius"))


def scaled_parameters(params: RobotParams, **scales: float) -> RobotParams:
    """``params`` with each body's inertia and each kinematic angle scaled on its own.

    The per-parameter generalisation of :func:`perturbed`: ``perturbed(params, i, k)`` is
    ``scaled_parameters(params, proximal_inertia=i, distal_inertia=i, platform_inertia=i,
    alpha1=k, alpha2=k, gamma=k, eta_2=k, eta_3=k)``, to the last bit. eta_1 and gravity
    are kept.

    Parameters
    ----------
    params : RobotParams
        The description to scale (usually the nominal robot).
    **scales : float
        Factors by name, each finite and > 0; absent names keep their value (factor 1).
        ``proximal_inertia``, ``distal_inertia``, ``platform_inertia``: that body's mass and
        rotational inertia together. ``alpha1``, ``alpha2``, ``gamma`` (Table II) and
        ``eta_2``, ``eta_3`` (Eq. (1)): that angle. ``proximal_com``, ``distal_com``: the
        links' centre-of-mass distance r_p, r_d from O; ``platform_com``: the MP's centre
        of mass, along its own direction from O.

    Returns
    -------
    RobotParams
        The scaled description (validated).

    Raises
    ------
    ParameterError
        An unknown name, a factor that is not finite and > 0, or a scaled description that
        is not physical (e.g. an angle at or beyond 180°).
    """
    unknown = sorted(set(scales) - set(MODEL_SCALES))
    if unknown:
        raise ParameterError(f"unknown scale(s) {unknown}; expected some of {list(MODEL_SCALES)}")
    for name, value in scales.items():
        if not (np.isfinite(value) and value > 0.0):
            raise ParameterError(f"{name} = {value} is not valid; expected a finite value > 0")
    factor = {name: scales.get(name, 1.0) for name in MODEL_SCALES}
    eta = np.array(params.eta, dtype=float)
    eta[1] *= factor["eta_2"]
    eta[2] *= factor["eta_3"]
    return params.replace(
        alpha1=params.alpha1 * factor["alpha1"],
        alpha2=params.alpha2 * factor["alpha2"],
        gamma=params.gamma * factor["gamma"],
        eta=eta,
        proximal=params.proximal.scaled(factor["proximal_inertia"]),
        distal=params.distal.scaled(factor["distal_inertia"]),
        platform=params.platform.scaled(factor["platform_inertia"]),
        proximal_com_radius=params.proximal_com_radius * factor["proximal_com"],
        distal_com_radius=params.distal_com_radius * factor["distal_com"],
        platform_com=params.platform_com * factor["platform_com"],
    )


@functools.lru_cache(maxsize=1)
def _paper_robot() -> RobotParams:
    return RobotParams.from_yaml(PAPER_YAML)


def perturbed(
    params: RobotParams, inertia_scale: float = 1.0, kinematic_scale: float = 1.0
) -> RobotParams:
    """The controller's uncertain model of ``params`` (scenarios.md, Table IV bounds).

    Every mass and inertia is multiplied by ``inertia_scale``; alpha1, alpha2, gamma, eta_2 and
    eta_3 by ``kinematic_scale`` (eta_1 = 0 stays 0). Centre-of-mass distances are kept.
    Upper bound: (1.30, 1.15); lower bound: (0.70, 0.85). :func:`scaled_parameters` scales
    each of them on its own.

    Parameters
    ----------
    params : RobotParams
        The description to perturb (usually the nominal robot).
    inertia_scale : float
        Factor of every body's mass and rotational inertia, finite and > 0.
    kinematic_scale : float
        Factor of the angles alpha1, alpha2, gamma, eta_2 and eta_3, finite and > 0.

    Returns
    -------
    RobotParams
        The perturbed description (validated).

    Raises
    ------
    ParameterError
        A factor that is not finite and > 0, or a perturbed description that is not
        physical (e.g. an angle at or beyond 180°).

    Examples
    --------
    The upper bound of Table IV's uncertainty:

    >>> from rspm_drake.model.params import RobotParams, perturbed
    >>> robot = RobotParams.paper()
    >>> upper = perturbed(robot, inertia_scale=1.30, kinematic_scale=1.15)
    >>> round(upper.platform.mass / robot.platform.mass, 9)
    1.3
    >>> round(upper.alpha1 / robot.alpha1, 9), float(upper.eta[0])
    (1.15, 0.0)
    >>> upper.proximal_com_radius == robot.proximal_com_radius
    True
    """
    for name, value in (("inertia_scale", inertia_scale), ("kinematic_scale", kinematic_scale)):
        if not (np.isfinite(value) and value > 0.0):
            raise ParameterError(f"{name} = {value} is not valid; expected a finite value > 0")
    return scaled_parameters(
        params, **{n: uniform_scale(n, inertia_scale, kinematic_scale) for n in MODEL_SCALES}
    )


def with_payload(
    params: RobotParams, mass: float, com: np.ndarray, inertia: np.ndarray
) -> RobotParams:
    """``params`` with a rigid payload (e.g. the foot) fixed to the MP, merged into the MP body.

    ``com`` is the payload's centre of mass in the MP frame (m), ``inertia`` its rotational
    inertia about that point in the MP frame (kg·m²).

    Parameters
    ----------
    params : RobotParams
    mass : float
        The payload's mass, kg, > 0.
    com : (3,) array
        Its centre of mass in the MP frame, m.
    inertia : (3, 3) array
        Its rotational inertia about ``com``, MP frame, kg·m² (physical: symmetric, positive
        definite, triangle inequality).

    Returns
    -------
    RobotParams
        ``params`` whose MP is the merged body: the total mass, the combined centre of mass
        and the inertia about it (parallel-axis theorem).

    Raises
    ------
    ParameterError
        A payload mass or inertia that is not physical, or a ``com`` that is not 3 finite
        numbers.
    """
    payload = BodyParams(mass, inertia)
    payload.validate("payload")
    com = _vector(com, 3, "payload com")
    m_total = params.platform.mass + mass
    com_total = (params.platform.mass * params.platform_com + mass * com) / m_total

    def shifted(inertia_c, m, c):  # parallel-axis theorem, from the body's com to com_total
        d = c - com_total
        return inertia_c + m * (d @ d * np.eye(3) - np.outer(d, d))

    inertia_total = shifted(params.platform.inertia, params.platform.mass, params.platform_com)
    inertia_total = inertia_total + shifted(payload.inertia, mass, com)
    return params.replace(platform=BodyParams(m_total, inertia_total), platform_com=com_total)


def box_inertia(mass: float, size: tuple[float, float, float]) -> np.ndarray:
    """Rotational inertia (kg·m²) of a solid box of ``size`` (m) about its centre."""
    a, b, c = size
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


# -- YAML helpers --------------------------------------------------------------------------
# "robot.yaml: bodies.proximal.mass_kg = 'abc' is not a number"
_check = Checks(ParameterError, separator=" = ")
# The description file's key of each quantity RobotParams.validate names, for the line.
_YAML_KEYS = {
    "alpha1": "geometry.alpha1_deg",
    "alpha2": "geometry.alpha2_deg",
    "gamma": "geometry.gamma_deg",
    "eta": "geometry.eta_deg",
    **{f"{b}.mass": f"bodies.{b}.mass_kg" for b in ("proximal", "distal", "platform")},
    **{f"{b}.inertia": f"bodies.{b}.inertia_g_mm2" for b in ("proximal", "distal", "platform")},
    "proximal_com_radius": "bodies.proximal.com_radius_m",
    "distal_com_radius": "bodies.distal.com_radius_m",
    "platform_com": "bodies.platform.com_m",
    "gravity": "gravity_m_s2",
}


class _Reader:
    """Strict reader of one YAML mapping: names missing and unknown keys."""

    def __init__(self, data, where: str):
        self.data, self.where = _check.mapping(data, where), where

    def require(self, key: str):
        if key not in self.data:
            _check.fail(self.where, f"missing key '{key}'")
        return self.data[key]

    def section(self, key: str, keys: tuple[str, ...]) -> dict:
        sub = _Reader(self.require(key), f"{self.where}: {key}")
        sub.finish(keys)
        for k in keys:
            sub.require(k)
        return sub.data

    def finish(self, allowed: tuple[str, ...]) -> None:
        _check.keys(self.data, allowed, self.where)


def _vector(value, n: int, where: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None  # refused below, outside the handler: the message says it all
    if array is None:
        _check.refuse(where, value, f"is not a list of {n} numbers")
    if array.shape != (n,):
        _check.refuse(where, value, f"has {array.size} entries; expected {n}")
    if not np.all(np.isfinite(array)):
        _check.refuse(where, value, "is not finite; expected a real number")
    return array


def _inertia_from_table(table, where: str) -> np.ndarray:
    reader = _Reader(table, f"{where}.inertia_g_mm2")
    keys = ("Ix", "Iy", "Iz", "Ixy", "Ixz", "Iyz")
    reader.finish(keys)
    ix, iy, iz, ixy, ixz, iyz = (
        _check.number(reader.require(k), f"{where}.inertia_g_mm2.{k}") for k in keys
    )
    return G_MM2_TO_KG_M2 * np.array([[ix, ixy, ixz], [ixy, iy, iyz], [ixz, iyz, iz]])
