"""Robot and patient limits: typed, validated, from YAML (scenarios.md, "Limits, patients and
populations").

Anatomical directions on the MP's XYZ Euler angles x = (phi, theta, psi) (rspm-model.md §1)::

    +phi   dorsiflexion     -phi   plantarflexion
    +theta inversion        -theta eversion
    +psi   adduction        -psi   abduction

A patient's range of motion (ROM) is given per direction in degrees, positive numbers; it maps
onto the box ``PatientProfile.rom_bounds_rad()`` of x.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import ClassVar

import numpy as np

from rspm_drake.errors import ParameterError
from rspm_drake.io import parse_yaml
from rspm_drake.model.kinematics import DEFAULT_BOX_DEG
from rspm_drake.schema import Checks, rule

LIMITS_DIR = Path(__file__).resolve().parent.parent / "limits"
ROBOT_LIMITS_FILE = LIMITS_DIR / "robot_limits.yaml"
DEFAULT_PATIENT_FILE = LIMITS_DIR / "patient_default.yaml"

# direction -> (axis of x, sign)
DIRECTIONS = {
    "dorsiflexion": (0, +1),
    "plantarflexion": (0, -1),
    "inversion": (1, +1),
    "eversion": (1, -1),
    "adduction": (2, +1),
    "abduction": (2, -1),
}
# "patient.yaml: patient.dorsiflexion_deg = 'fifteen' is not a number"
_check = Checks(ParameterError, separator=" = ")


def direction_of(axis: int, sign: float) -> str:
    """The anatomical name of moving x[axis] in the direction of ``sign``."""
    for name, (a, s) in DIRECTIONS.items():
        if a == axis and s == (1 if sign >= 0 else -1):
            return name
    raise ParameterError(f"axis = {axis!r} is not valid; expected 0, 1 or 2")


class _YamlSection:
    """Read from the mapping ``KEY`` of a YAML file, strictly: every field by its ``rule``
    (a number in its range), then the relations between fields (``_relations``); the same
    checks run on direct construction (``__post_init__``), named by ``LABEL``."""

    KEY: ClassVar[str] = ""
    LABEL: ClassVar[str] = ""  # names the object in messages when it is not from a file

    def __post_init__(self):
        _check.instance(self, f"{self.LABEL}: ")
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        self._relations(values, lambda name: f"{self.LABEL}: {name}")

    @classmethod
    def _relations(cls, values: Mapping[str, float], where: Callable[[str], str]) -> None:
        """Refuse values that contradict each other; ``where(name)`` is a field's path."""

    @classmethod
    def from_dict(cls, data, where: str | None = None):
        """The object of a YAML mapping (missing keys keep their documented defaults).

        Raises
        ------
        ParameterError
            An unknown key, a value that is not a number or is outside its range, or values
            that contradict each other, naming ``where`` and the field.
        """
        where = where or cls.KEY
        given = _check.fields(cls, data, where)
        values = {f.name: f.default for f in fields(cls)} | given
        cls._relations(values, lambda name: f"{where}.{name}")
        return cls(**given)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike):
        """The ``KEY:`` mapping of a YAML file, each refusal naming its line.

        Raises
        ------
        FileNotFoundError
            No file at ``path``.
        ParameterError
            Malformed YAML, no ``KEY`` mapping, or a value :meth:`from_dict` refuses.
        """
        path = Path(path)
        document = parse_yaml(path.read_text(), str(path), ParameterError)
        with document.located() as data:
            if not isinstance(data, dict) or cls.KEY not in data:
                raise ParameterError(f"{path}: expected a mapping with the key '{cls.KEY}'")
            return cls.from_dict(data[cls.KEY], f"{path}: {cls.KEY}")


@dataclass(frozen=True)
class RobotLimits(_YamlSection):
    """The robot's actuator and workspace limits (defaults: scenarios.md)."""

    KEY: ClassVar[str] = "robot_limits"
    LABEL: ClassVar[str] = "robot limits"

    peak_torque_nm: float = rule(12.0, unit="N·m", gt=0.0)  # per motor, N·m
    # per motor, RMS over continuous_window_s, N·m (<= peak_torque_nm)
    continuous_torque_nm: float = rule(5.0, unit="N·m", gt=0.0)
    continuous_window_s: float = rule(10.0, unit="s", gt=0.0)  # window of the RMS torque, s
    # |dtau/dt| per motor, N·m/s
    torque_slew_nm_per_s: float = rule(1000.0, unit="N·m/s", gt=0.0)
    joint_speed_rad_s: float = rule(4.0, unit="rad/s", gt=0.0)  # actuated-joint speed, rad/s
    # |phi|, |theta|, |psi| limit, degrees
    operating_box_deg: float = rule(
        DEFAULT_BOX_DEG, unit="°", gt=0.0, lt=90.0, reason="the Euler angles' singularity"
    )
    cond_limit: float = rule(20.0, ge=1.0)  # cond(J_sigma) limit (conditioning), dimensionless

    @classmethod
    def _relations(cls, values, where):
        continuous, peak = values["continuous_torque_nm"], values["peak_torque_nm"]
        if continuous > peak:
            _check.refuse(
                where("continuous_torque_nm"),
                continuous,
                f"exceeds peak_torque_nm = {peak:g} N·m; expected continuous <= peak",
                shown=f"{continuous:g} N·m",
            )


@dataclass(frozen=True)
class PatientProfile(_YamlSection):
    """A patient's limits (defaults: the impaired ankle of scenarios.md)."""

    KEY: ClassVar[str] = "patient"
    LABEL: ClassVar[str] = "patient"

    dorsiflexion_deg: float = rule(15.0, unit="°", gt=0.0)  # ROM, +phi, degrees
    plantarflexion_deg: float = rule(25.0, unit="°", gt=0.0)  # ROM, -phi, degrees
    inversion_deg: float = rule(20.0, unit="°", gt=0.0)  # ROM, +theta, degrees
    eversion_deg: float = rule(10.0, unit="°", gt=0.0)  # ROM, -theta, degrees
    adduction_deg: float = rule(15.0, unit="°", gt=0.0)  # ROM, +psi, degrees
    abduction_deg: float = rule(15.0, unit="°", gt=0.0)  # ROM, -psi, degrees
    # protocols stay this far inside the ROM, degrees (< the smallest ROM)
    protocol_margin_deg: float = rule(2.0, unit="°", ge=0.0)
    max_speed_deg_s: float = rule(40.0, unit="deg/s", gt=0.0)  # on every angle, deg/s
    # estimated resistance that stops the robot, N·m
    interaction_torque_limit_nm: float = rule(6.0, unit="N·m", gt=0.0)
    # resistance read as a spasm or pain, N·m (>= interaction_torque_limit_nm)
    spasm_threshold_nm: float = rule(8.0, unit="N·m", gt=0.0)

    @classmethod
    def _relations(cls, values, where):
        margin = values["protocol_margin_deg"]
        smallest = min(values[f"{name}_deg"] for name in DIRECTIONS)
        if margin >= smallest:
            _check.refuse(
                where("protocol_margin_deg"),
                margin,
                f"leaves no motion in the smallest ROM ({smallest:g}°); "
                f"expected a margin < {smallest:g}°",
                shown=f"{margin:g}°",
            )
        spasm, interaction = values["spasm_threshold_nm"], values["interaction_torque_limit_nm"]
        if spasm < interaction:
            _check.refuse(
                where("spasm_threshold_nm"),
                spasm,
                f"is below interaction_torque_limit_nm = {interaction:g} N·m; "
                "expected spasm threshold >= interaction limit",
                shown=f"{spasm:g} N·m",
            )

    def rom_deg(self, direction: str) -> float:
        """The ROM in one anatomical direction (degrees)."""
        if direction not in DIRECTIONS:
            raise ParameterError(
                f"direction = {direction!r} is not valid; expected one of {list(DIRECTIONS)}"
            )
        return float(getattr(self, f"{direction}_deg"))

    def rom_bounds_rad(self, margin_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of x (rad, (3,) each), ``margin_deg`` inside the ROM."""
        lower, upper = np.empty(3), np.empty(3)
        for name, (axis, sign) in DIRECTIONS.items():
            value = np.radians(self.rom_deg(name) - margin_deg)
            if sign > 0:
                upper[axis] = value
            else:
                lower[axis] = -value
        return lower, upper

    def check_against(self, robot: RobotLimits) -> None:
        """Refuse a ROM outside the robot's operating box (the robot cannot follow it)."""
        for name in DIRECTIONS:
            if self.rom_deg(name) > robot.operating_box_deg:
                raise ParameterError(
                    f"patient: {name}_deg = {self.rom_deg(name):g}° is outside the robot's "
                    f"operating box ±{robot.operating_box_deg:g}°; expected <= "
                    f"{robot.operating_box_deg:g}°"
                )
