"""Robot and patient limits: typed, validated, from YAML (scenarios.md, "Limits, patients and
populations").

Anatomical directions on the MP's XYZ Euler angles x = (phi, theta, psi) (rspm-model.md §1):

    +phi   dorsiflexion     -phi   plantarflexion
    +theta inversion        -theta eversion
    +psi   adduction        -psi   abduction

A patient's range of motion (ROM) is given per direction in degrees, positive numbers; it maps
onto the box ``PatientProfile.rom_bounds_rad()`` of x.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import yaml

from rspm_drake.errors import ParameterError
from rspm_drake.schema import Checks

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


def _read_fields(cls, data, where: str) -> dict:
    """The dataclass fields of ``cls`` from a YAML mapping: unknown keys refused, numbers only
    (missing keys keep their documented defaults; ``__post_init__`` checks the ranges, inf
    and nan included)."""
    data = _check.section(cls, data, where)
    return {
        key: _check.number(value, f"{where}.{key}", finite=False) for key, value in data.items()
    }


def _load_mapping(path: str | os.PathLike, key: str) -> dict:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ParameterError(f"{path}: not valid YAML ({e})") from e
    if not isinstance(data, dict) or key not in data:
        raise ParameterError(f"{path}: expected a mapping with the key '{key}'")
    return data[key]


def _positive(where: str, value: float, unit: str) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(
            f"{where} = {value:g} {unit} is not valid; expected a finite value > 0"
        )


class _YamlSection:
    """Read from the mapping ``KEY`` of a YAML file, strictly (``_read_fields``)."""

    KEY: ClassVar[str] = ""

    @classmethod
    def from_dict(cls, data, where: str | None = None):
        return cls(**_read_fields(cls, data, where or cls.KEY))

    @classmethod
    def from_yaml(cls, path: str | os.PathLike):
        """The ``KEY:`` mapping of a YAML file."""
        return cls.from_dict(_load_mapping(path, cls.KEY), f"{path}: {cls.KEY}")


@dataclass(frozen=True)
class RobotLimits(_YamlSection):
    """The robot's actuator and workspace limits (defaults: scenarios.md)."""

    KEY: ClassVar[str] = "robot_limits"

    peak_torque_nm: float = 12.0  # per motor, N·m
    continuous_torque_nm: float = 5.0  # per motor, RMS over continuous_window_s, N·m
    continuous_window_s: float = 10.0  # window of the RMS torque, s
    torque_slew_nm_per_s: float = 1000.0  # |dtau/dt| per motor, N·m/s
    joint_speed_rad_s: float = 4.0  # actuated-joint speed, rad/s
    operating_box_deg: float = 30.0  # |phi|, |theta|, |psi| limit, degrees
    cond_limit: float = 20.0  # cond(J_sigma) limit (conditioning), dimensionless

    def __post_init__(self):
        units = {
            "peak_torque_nm": "N·m", "continuous_torque_nm": "N·m", "continuous_window_s": "s",
            "torque_slew_nm_per_s": "N·m/s", "joint_speed_rad_s": "rad/s",
            "operating_box_deg": "deg", "cond_limit": "",
        }  # fmt: skip
        for name, unit in units.items():
            _positive(f"robot limits: {name}", getattr(self, name), unit)
        if self.continuous_torque_nm > self.peak_torque_nm:
            raise ParameterError(
                f"robot limits: continuous_torque_nm = {self.continuous_torque_nm:g} N·m exceeds "
                f"peak_torque_nm = {self.peak_torque_nm:g} N·m; expected continuous <= peak"
            )
        if self.operating_box_deg >= 90.0:
            raise ParameterError(
                f"robot limits: operating_box_deg = {self.operating_box_deg:g}° is not valid; "
                "expected < 90° (the Euler angles' singularity)"
            )
        if self.cond_limit < 1.0:
            raise ParameterError(
                f"robot limits: cond_limit = {self.cond_limit:g} is not valid; expected >= 1"
            )


@dataclass(frozen=True)
class PatientProfile(_YamlSection):
    """A patient's limits (defaults: the impaired ankle of scenarios.md)."""

    KEY: ClassVar[str] = "patient"

    dorsiflexion_deg: float = 15.0  # ROM, +phi, degrees
    plantarflexion_deg: float = 25.0  # ROM, -phi, degrees
    inversion_deg: float = 20.0  # ROM, +theta, degrees
    eversion_deg: float = 10.0  # ROM, -theta, degrees
    adduction_deg: float = 15.0  # ROM, +psi, degrees
    abduction_deg: float = 15.0  # ROM, -psi, degrees
    protocol_margin_deg: float = 2.0  # protocols stay this far inside the ROM, degrees
    max_speed_deg_s: float = 40.0  # on every angle, deg/s
    interaction_torque_limit_nm: float = 6.0  # estimated resistance that stops the robot, N·m
    spasm_threshold_nm: float = 8.0  # resistance read as a spasm or pain, N·m

    def __post_init__(self):
        for name in DIRECTIONS:
            _positive(f"patient: {name}_deg", getattr(self, f"{name}_deg"), "deg")
        _positive("patient: max_speed_deg_s", self.max_speed_deg_s, "deg/s")
        _positive("patient: interaction_torque_limit_nm", self.interaction_torque_limit_nm, "N·m")
        _positive("patient: spasm_threshold_nm", self.spasm_threshold_nm, "N·m")
        if not (math.isfinite(self.protocol_margin_deg) and self.protocol_margin_deg >= 0.0):
            raise ParameterError(
                f"patient: protocol_margin_deg = {self.protocol_margin_deg:g}° is not valid; "
                "expected a finite value >= 0"
            )
        smallest = min(getattr(self, f"{name}_deg") for name in DIRECTIONS)
        if self.protocol_margin_deg >= smallest:
            raise ParameterError(
                f"patient: protocol_margin_deg = {self.protocol_margin_deg:g}° leaves no motion "
                f"in the smallest ROM ({smallest:g}°); expected a margin < {smallest:g}°"
            )
        if self.spasm_threshold_nm < self.interaction_torque_limit_nm:
            raise ParameterError(
                f"patient: spasm_threshold_nm = {self.spasm_threshold_nm:g} N·m is below "
                f"interaction_torque_limit_nm = {self.interaction_torque_limit_nm:g} N·m; "
                "expected spasm threshold >= interaction limit"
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
