"""Tracking scenarios (Table IV and beyond): typed dataclasses and a strict YAML loader.

A scenario file (``rspm_drake/scenarios/*.yaml``) describes one experiment row: the plant,
the controller's model, the desired trajectory, noise, disturbance, stop limits, optionally
the patient's ``ankle`` (Section 7: the actual resistance, the foot, the LPM and the observer
gain), and a list of ``controllers`` (each with its ``compensation`` of the ankle: none, LPM
or RLPM). Loading it gives one :class:`Scenario` per controller, each a complete
description of one run. A run folder holds its :class:`Scenario` written back as a
one-controller file, which loads again to the same run.

Every key is checked: unknown keys, missing required keys, values outside their range, an
unknown controller kind or a negative gain raise :class:`~rspm_drake.errors.ScenarioError`
naming the file and the field (e.g. ``controllers[2] (smc).gains.kp``). Fields with a
default may be left out; the defaults are the values of scenarios.md.

Shipped files: the Table IV rows (``PAPER_SCENARIOS``: ideal, upper_bound, lower_bound,
disturbance, inversion_eversion; one file per row, every controller in it) and Table V
(``TABLE_V_SCENARIOS``: ``ankle_case{1..4}`` with the nominal model and no noise, and
``ankle_case{1..4}_uncertain`` with the upper-bound model and noise; one file per case and
model, holding the PC three times: ``pc_none``, ``pc_lpm``, ``pc_rlpm``). ``pc_none`` uses no
LPM, so it is the same run in every case: only case 1 runs it by default.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import yaml

from rspm_drake.control.laws import get_law
from rspm_drake.errors import ParameterError, ScenarioError
from rspm_drake.io import read_yaml_document, write_text_atomic
from rspm_drake.model import protocols
from rspm_drake.model.ankle import TABLE_V_CASES, AnkleParams, LinearPredictiveModel
from rspm_drake.model.dynamics import jacobian_sigma_batch
from rspm_drake.model.kinematics import DEFAULT_BOX_DEG
from rspm_drake.model.limits import DIRECTIONS, ROBOT_LIMITS_FILE, PatientProfile, RobotLimits
from rspm_drake.model.params import (
    MODEL_SCALES,
    RobotParams,
    perturbed,
    scaled_parameters,
    uniform_scale,
)
from rspm_drake.model.signals import DisturbanceProfile
from rspm_drake.model.trajectory import AXIS_NAMES, SmoothSinusoid
from rspm_drake.schema import Checks, rule

SCENARIO_DIR = Path(__file__).parents[1] / "scenarios"
# The paper's experiments, in report order (Table IV rows, then the inversion/eversion run).
PAPER_SCENARIOS = ("ideal", "upper_bound", "lower_bound", "disturbance", "inversion_eversion")
# Table V (Section 8.2, second half): each LPM case with the nominal model and no noise, then
# with the Table IV upper-bound model uncertainty and measurement noise.
TABLE_V_SCENARIOS = tuple(f"ankle_case{case}" for case in TABLE_V_CASES) + tuple(
    f"ankle_case{case}_uncertain" for case in TABLE_V_CASES
)
PLANT_KINDS = ("prototype", "explicit", "mujoco")
# MuJoCo's integrators (mjINT_*, in lower case) a scenario may ask for; the mujoco extra.
MUJOCO_INTEGRATORS = ("rk4", "implicitfast", "implicit", "euler")
# What is added to the controller's torque against the ankle resistance (Section 7): nothing,
# the LPM of Eq. (59), or the RLPM of Eqs. (60), (69) (LPM + observer).
COMPENSATION_MODES = ("none", "lpm", "rlpm")

_check = Checks(ScenarioError)


@dataclass(frozen=True)
class _Section:
    """A scenario section: dataclass fields are the YAML keys (one comment each, with unit),
    each checked by its ``rule`` (unit, range, choices: ``rspm_drake.schema``) or, for the
    few that need more, by the section's ``_parse``."""

    KEY: ClassVar[str] = ""

    @classmethod
    def from_dict(cls, data, where: str):
        return cls(**_check.fields(cls, data, where, cls._parse))

    @classmethod
    def _parse(cls, key: str, value, where: str):
        """The checked value of a field without a rule."""
        raise TypeError(f"{cls.__name__}.{key} has neither a rule nor a custom check")

    def to_dict(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, tuple):
                value = [list(v) if isinstance(v, tuple) else v for v in value]
            out[f.name] = value
        return out


@dataclass(frozen=True)
class PlantConfig(_Section):
    """The ``plant`` section: which plant the closed loop runs on, and its step."""

    # "prototype" (Drake closed-chain MultibodyPlant), "explicit" (Eq. (35)) or "mujoco"
    # (the MJCF export on MuJoCo: pip install -e '.[mujoco]')
    kind: str = rule("prototype", choices=PLANT_KINDS, what="a plant")
    # Prototype and MuJoCo: the plant's step (s). Explicit: the integrator's maximum step (s).
    time_step_s: float = rule(5e-4, unit="s", gt=0.0)
    # Explicit plant only: the error-controlled integrator's target accuracy.
    integrator_accuracy: float = rule(1e-6, gt=0.0)
    # MuJoCo plant only: its integrator, one of MUJOCO_INTEGRATORS.
    mujoco_integrator: str = rule("rk4", choices=MUJOCO_INTEGRATORS, what="a MuJoCo integrator")
    # Every plant: the motors' torque limit, N·m per motor (null: unlimited, as the paper)
    motor_torque_limit_nm: float | None = rule(None, unit="N·m", gt=0.0)


@dataclass(frozen=True)
class ModelConfig(_Section):
    """The controller's model: ``perturbed(robot, inertia_scale, kinematic_scale)``, each
    body's inertia, each kinematic angle and each centre-of-mass distance then scaled on its
    own by its ``*_scale`` field (``scaled_parameters``; Monte Carlo campaigns vary them one
    by one)."""

    # Every scale is a multiplier (no unit), > 0.
    inertia_scale: float = rule(1.0, gt=0.0)  # every mass and inertia x this (1.30 / 0.70)
    kinematic_scale: float = rule(1.0, gt=0.0)  # alpha1, alpha2, gamma, eta_2, eta_3 x this
    # Per parameter, on top of the two above (1: as they say): a body's mass and inertia x
    # <body>_inertia_scale, an angle x <angle>_scale.
    proximal_inertia_scale: float = rule(1.0, gt=0.0)
    distal_inertia_scale: float = rule(1.0, gt=0.0)
    platform_inertia_scale: float = rule(1.0, gt=0.0)
    alpha1_scale: float = rule(1.0, gt=0.0)
    alpha2_scale: float = rule(1.0, gt=0.0)
    gamma_scale: float = rule(1.0, gt=0.0)
    eta_2_scale: float = rule(1.0, gt=0.0)
    eta_3_scale: float = rule(1.0, gt=0.0)
    # A body's centre-of-mass distance from O x <body>_com_scale (the common scales keep it).
    proximal_com_scale: float = rule(1.0, gt=0.0)
    distal_com_scale: float = rule(1.0, gt=0.0)
    platform_com_scale: float = rule(1.0, gt=0.0)

    def scales(self) -> dict[str, float]:
        """The factor of each parameter of ``MODEL_SCALES`` on the plant's robot.

        Returns
        -------
        dict
            ``scaled_parameters`` keyword -> factor: the common scale times the parameter's.
        """
        return {
            name: uniform_scale(name, self.inertia_scale, self.kinematic_scale)
            * getattr(self, f"{name}_scale")
            for name in MODEL_SCALES
        }

    def is_uniform(self) -> bool:
        """True when every per-parameter scale is 1 (the model is ``perturbed``'s)."""
        return all(getattr(self, f"{name}_scale") == 1.0 for name in MODEL_SCALES)

    def to_dict(self) -> dict:
        """The section as a mapping; per-parameter scales of 1 are left out."""
        out = super().to_dict()
        for name in MODEL_SCALES:
            if out[f"{name}_scale"] == 1.0:
                del out[f"{name}_scale"]
        return out


@dataclass(frozen=True)
class TrajectoryConfig(_Section):
    """x_d,axis = amplitude · s(t) · sin(2π f t), s the quintic smooth-step over ramp_s."""

    # "phi" (plantar/dorsiflexion), "theta" (inversion/eversion) or "psi"
    axis: str = rule(choices=AXIS_NAMES, what="an axis")
    amplitude_deg: float  # A, degrees, 0 < |A| <= the operating box (either sign: _parse)
    frequency_hz: float = rule(unit="Hz", gt=0.0)  # f, Hz
    ramp_s: float = rule(1.0, unit="s", gt=0.0)  # smooth-step rise time, s

    @classmethod
    def _parse(cls, key, value, where):
        value = _check.number(value, where)  # amplitude_deg
        if not 0.0 < abs(value) <= DEFAULT_BOX_DEG:
            _check.fail(
                where, f"{value!r}° is out of range; expected 0 < |A| <= {DEFAULT_BOX_DEG:g}°"
            )
        return value

    def build(self) -> SmoothSinusoid:
        return SmoothSinusoid(
            self.axis, math.radians(self.amplitude_deg), self.frequency_hz, self.ramp_s
        )


@dataclass(frozen=True)
class NoiseConfig(_Section):
    """Uniform noise on every component of x and xdot (scenarios.md)."""

    # Amplitude in % of max ‖x_d‖ (for x) and of max ‖xdot_d‖ (for xdot) along the desired
    # trajectory; 0 = no noise. The paper's value: 0.01 %.
    percent_of_peak: float = rule(0.0, unit="%", ge=0.0)


@dataclass(frozen=True)
class DisturbanceConfig(_Section):
    """Joint-space disturbance d_i(t) added to tau (scenarios.md, Fig. 17(a) stand-in)."""

    enabled: bool = rule(False)
    sine_amplitude_nm: float = rule(0.6, unit="N·m", ge=0.0)  # N·m
    sine_frequency_hz: float = rule(0.5, unit="Hz", ge=0.0)  # Hz; joint i has phase 2π(i-1)/3
    pulse_amplitude_nm: float = rule(2.0, unit="N·m", ge=0.0)  # N·m, raised-cosine pulse peak
    pulse_width_s: float = rule(0.2, unit="s", gt=0.0)  # s
    # per joint, s, each >= 0 (a list of 3 lists: _parse)
    pulse_times_s: tuple = ((3.0, 7.5), (4.5, 9.0), (6.0, 10.5))

    @classmethod
    def _parse(cls, key, value, where):
        what = "a list of 3 lists of times (one per joint)"  # pulse_times_s
        rows = []
        for i, row in enumerate(_check.sequence(value, where, what, length=3)):
            if not isinstance(row, list):
                _check.fail(f"{where}[{i}]", f"{row!r} is not a list of times")
            rows.append(
                tuple(
                    _check.number(t, f"{where}[{i}][{k}]", minimum=0.0, exclusive=False)
                    for k, t in enumerate(row)
                )
            )
        return tuple(rows)

    def build(self) -> DisturbanceProfile:
        return DisturbanceProfile(
            sine_amplitude_nm=self.sine_amplitude_nm,
            sine_frequency_hz=self.sine_frequency_hz,
            pulse_amplitude_nm=self.pulse_amplitude_nm,
            pulse_width_s=self.pulse_width_s,
            pulse_times_s=self.pulse_times_s,
        )


@dataclass(frozen=True)
class LimitsConfig(_Section):
    """When a run stops and is reported unstable (checked on the plant's true state)."""

    # |phi|, |theta|, |psi| must stay within this, degrees
    operating_box_deg: float = rule(DEFAULT_BOX_DEG, unit="°", gt=0.0)
    max_error_deg: float = rule(10.0, unit="°", gt=0.0)  # ‖e_x‖ above this: diverged, degrees
    cond_limit: float = rule(20.0, gt=0.0)  # cond(J_sigma) above this counts as (near) singular


@dataclass(frozen=True)
class SupervisorConfig(_Section):
    """The ``supervisor`` section: the safety supervisor between controller and plant
    (``rspm_drake.systems.supervisor``): torque shaping and sensor checks every tick."""

    enabled: bool = rule(False)  # put the supervisor between the controller and the plant
    # the robot limits it enforces (a YAML file with a robot_limits mapping); None: the
    # shipped rspm_drake/limits/robot_limits.yaml
    limits_file: str | None = rule(None, text="path")
    # the patient whose ROM, speed and interaction limits it enforces (a YAML file with a
    # patient mapping); None: the protocol's patient, else the default patient
    patient_file: str | None = rule(None, text="path")

    def robot_limits(self) -> RobotLimits:
        """The limits of ``limits_file`` (the shipped defaults without one)."""
        return RobotLimits.from_yaml(self.limits_file or ROBOT_LIMITS_FILE)


PROTOCOL_KINDS = ("rom_exercise", "continuous_passive_motion", "stepwise_rom")


@dataclass(frozen=True)
class ProtocolConfig(_Section):
    """The ``protocol`` section: an exercise protocol as the desired trajectory, in place of
    the ``trajectory`` section's sinusoid (``rspm_drake.model.protocols``). Checked against
    the patient's ROM and speed and the robot's limits before the run starts."""

    # rom_exercise | continuous_passive_motion | stepwise_rom
    kind: str = rule(choices=PROTOCOL_KINDS, what="a protocol")
    # anatomical directions, in order (rom_exercise, stepwise_rom): dorsiflexion,
    # plantarflexion, inversion, eversion, adduction, abduction (a non-empty list: _parse)
    directions: tuple = ("dorsiflexion", "plantarflexion")
    # continuous_passive_motion: its axis (phi, theta or psi)
    axis: str = rule("phi", choices=AXIS_NAMES, what="an axis")
    repetitions: int = rule(2, ge=1)  # repetitions (cycles of continuous passive motion)
    # peak speed, deg/s; None: 3/4 of the patient's limit
    speed_deg_s: float | None = rule(None, unit="deg/s", gt=0.0)
    hold_s: float = rule(0.5, unit="s", ge=0.0)  # hold at each end, s
    # of the range at the first repetition; None: 1 (stepwise_rom: 0.4)
    start_fraction: float | None = rule(None, gt=0.0, le=1.0)
    # YAML with a patient mapping; None: the default patient
    patient_file: str | None = rule(None, text="path")

    @classmethod
    def _parse(cls, key, value, where):
        _check.sequence(value, where, "a non-empty list of directions")  # directions
        for i, item in enumerate(value):
            _check.choice(item, DIRECTIONS, "a direction", f"{where}[{i}]")
        return tuple(value)

    def patient(self) -> PatientProfile:
        """The patient of ``patient_file`` (the default patient without one)."""
        return (
            PatientProfile()
            if self.patient_file is None
            else PatientProfile.from_yaml(self.patient_file)
        )

    def build(self) -> protocols.SegmentedTrajectory:
        patient = self.patient()
        options = {"speed_deg_s": self.speed_deg_s, "hold_s": self.hold_s}
        if self.kind == "continuous_passive_motion":
            speed = 20.0 if self.speed_deg_s is None else self.speed_deg_s
            return protocols.continuous_passive_motion(
                patient, self.axis, self.repetitions, speed_deg_s=speed, hold_s=self.hold_s
            )
        if self.kind == "stepwise_rom":
            start = 0.4 if self.start_fraction is None else self.start_fraction
            return protocols.stepwise_rom(
                patient, self.directions, self.repetitions, start_fraction=start, **options
            )
        start = 1.0 if self.start_fraction is None else self.start_fraction
        return protocols.rom_exercise(
            patient, self.directions, self.repetitions, start_fraction=start, **options
        )


_ANKLE_VECTORS = ("foot_com_m", "foot_size_m")  # AnkleParams fields that are 3-vectors


def _ankle_field(key: str, value, where: str):
    """One field of AnkleParams, checked alone so that the error names it."""
    if key in _ANKLE_VECTORS:
        if not isinstance(value, list | tuple) or len(value) != 3:
            _check.fail(where, f"{value!r} is not a list of 3 numbers (m)")
        value = tuple(_check.number(v, f"{where}[{i}]") for i, v in enumerate(value))
    else:
        value = _check.number(value, where)
    try:
        AnkleParams(**{key: value})
    except ParameterError as e:
        _check.fail(where, str(e), cause=e)
    return value


@dataclass(frozen=True)
class AnkleConfig(_Section):
    """The patient's ankle resisting the motion (Section 7, scenarios.md), and its LPM.

    With this section the foot (``actual.foot_*``) rides on the MP in the plant only (the
    controllers' model does not have it; the paper counts it as uncertainty), the actual
    resistance F acts on the MP (the ankle's moment is -F), and each controller adds the
    torque of its ``compensation``. ``ankle: {}`` is the ankle of scenarios.md with the
    case-1 LPM; leaving the section out means no ankle.
    """

    # The actual ankle: fields of rspm_drake.model.ankle.AnkleParams (unit in each name: f0_nm,
    # k_dorsi_nm_per_deg, k_plantar_nm_per_deg, damping_nms_per_deg, hysteresis_nm,
    # yield_angle_deg, bouc_wen_beta, k_inversion_nm_per_deg, k_axial_nm_per_deg,
    # damping_other_nms_per_deg, foot_mass_kg, foot_com_m, foot_size_m); absent keys take
    # the values of scenarios.md.
    actual: dict = field(default_factory=dict)
    # The LPM of Eq. (58): a Table V case (1-4), or explicit parameters
    # {f0_nm, k_dorsi_nm_per_deg, k_plantar_nm_per_deg}; one of the two (neither: case 1).
    lpm_case: int | None = rule(None, choices=tuple(TABLE_V_CASES), what="a Table V case")
    lpm: dict | None = None
    # K of Eq. (60) (K I), 1/s: the estimate's time constant 1/K
    observer_gain: float = rule(50.0, unit="1/s", gt=0.0)

    @classmethod
    def from_dict(cls, data, where: str):
        config = super().from_dict(data, where)
        if config.lpm_case is not None and config.lpm is not None:
            _check.fail(f"{where}.lpm", "give lpm_case or lpm, not both")
        return config

    @classmethod
    def _parse(cls, key, value, where):
        if key == "actual":
            if value is None:
                return {}
            _check.mapping(value, where, "a mapping of ankle parameters")
            _check.keys(value, [f.name for f in dataclasses.fields(AnkleParams)], where)
            parsed = {k: _ankle_field(k, v, f"{where}.{k}") for k, v in value.items()}
            AnkleParams(**parsed)  # each field is valid alone; so are they together
            return parsed
        if key == "lpm":
            if value is None:
                return None
            _check.mapping(value, where, "a mapping of LPM parameters")
            names = [f.name for f in dataclasses.fields(LinearPredictiveModel)]
            _check.keys(value, names, where, required=names)
            parsed = {}
            for name in names:
                here = f"{where}.{name}"
                parsed[name] = _check.number(value[name], here)
                try:
                    LinearPredictiveModel(**({n: 0.0 for n in names} | {name: parsed[name]}))
                except ParameterError as e:
                    _check.fail(here, str(e), cause=e)
            return parsed
        raise TypeError(f"{cls.__name__}.{key} has neither a rule nor a custom check")

    def ankle_params(self) -> AnkleParams:
        """The actual ankle (and foot) of the plant."""
        return AnkleParams(**self.actual)

    def linear_predictive_model(self) -> LinearPredictiveModel:
        """The LPM of Eq. (58) the compensation uses."""
        if self.lpm is not None:
            return LinearPredictiveModel(**self.lpm)
        return TABLE_V_CASES[1 if self.lpm_case is None else self.lpm_case]

    def to_dict(self) -> dict:
        return {
            "actual": {k: list(v) if isinstance(v, tuple) else v for k, v in self.actual.items()},
            "lpm_case": self.lpm_case,
            "lpm": None if self.lpm is None else dict(self.lpm),
            "observer_gain": self.observer_gain,
        }


@dataclass(frozen=True)
class ControllerConfig(_Section):
    """One controller of a scenario: a law, its gains and its sampling period."""

    name: str = rule(text="name")  # unique within the file; names the run folder
    # the law: a registered kind ("ctc", "smc", "smc_tde", "pc", an entry point's name) or a
    # reference package.module:NAME to a ControlLaw (rspm_drake.control.laws); _parse. The
    # file may spell the key ``law:``.
    kind: str
    period_s: float = rule(1e-3, unit="s", gt=0.0)  # control period T (zero-order hold), s
    # Gains of the law (keys = the fields of its gains dataclass in control_laws.py: scalars
    # for c · I or lists of 3 for a diagonal); absent keys take the Table III defaults.
    gains: dict = field(default_factory=dict)
    # False: listed and runnable (``rspm run FILE --controller NAME``) but not part of the
    # default set (e.g. SMC + TDE in the disturbance row, absent from the paper's table).
    run_by_default: bool = rule(True)
    # Against the ankle resistance (needs an ``ankle`` section): "none", "lpm" (Eq. (59))
    # or "rlpm" (LPM + the observer of Eq. (60), Eq. (69)); added to the law's torque.
    compensation: str = rule("none", choices=COMPENSATION_MODES, what="a compensation")

    @classmethod
    def from_dict(cls, data, where: str):
        """The section; ``law:`` is accepted as the spelling of ``kind:`` (one of the two)."""
        if isinstance(data, dict) and "law" in data:
            if "kind" in data:
                _check.fail(f"{where}.law", "the law is given twice (law: and kind:); give one")
            data = {("kind" if key == "law" else key): value for key, value in data.items()}
        return super().from_dict(data, where)

    @classmethod
    def _parse(cls, key, value, where):
        if key == "kind":
            try:
                get_law(value)
            except ParameterError as e:
                _check.fail(where, str(e), cause=e)
            return value
        return dict(_check.mapping(value, where, "a mapping of gains"))  # gains

    def gains_fields(self) -> list[str]:
        gains_type = get_law(self.kind).gains_type
        return [f.name for f in dataclasses.fields(gains_type) if f.init]

    def build_gains(self, where: str = "controller"):
        """The law's gains dataclass; ScenarioError naming the gain on a bad value."""
        gains_type = get_law(self.kind).gains_type
        _check.keys(self.gains, self.gains_fields(), f"{where}.gains")
        values = {}
        for key, value in self.gains.items():
            here = f"{where}.gains.{key}"
            if key == "variant":
                values[key] = value
                continue
            array = np.asarray(value, dtype=object)
            flat = array.ravel().tolist() if array.ndim else [value]
            for item in flat:
                if _check.number(item, here) < 0:
                    _check.fail(here, f"{value!r} is negative; gains must be > 0")
            values[key] = np.asarray(value, dtype=float) if array.ndim else float(value)
        try:
            return gains_type(**values)
        except ParameterError as e:
            _check.fail(f"{where}.gains", str(e), cause=e)

    def with_every_gain(self, where: str = "controller") -> ControllerConfig:
        """The section with every gain of its law as the run uses it (the defaults
        included), a matrix c I as c and a diagonal as its list; ScenarioError naming the
        gain on a bad value."""
        gains = self.build_gains(where)
        every = {name: _gain_value(getattr(gains, name)) for name in self.gains_fields()}
        return dataclasses.replace(self, gains=every)

    def to_dict(self) -> dict:
        out = super().to_dict()
        out["gains"] = {
            k: (list(v) if isinstance(v, list | tuple) else v) for k, v in self.gains.items()
        }
        return out


def _gain_value(value):
    """A gain for YAML: c for c I, the diagonal's list for a diagonal, else the value."""
    if not isinstance(value, np.ndarray):
        return value
    if value.ndim == 2 and np.count_nonzero(value - np.diag(np.diag(value))) == 0:
        diagonal = np.diag(value)
        return float(diagonal[0]) if np.all(diagonal == diagonal[0]) else diagonal.tolist()
    return value.tolist()


@dataclass(frozen=True)
class Scenario:
    """One run: a scenario row with one controller. Read-only once loaded.

    ``name`` is the row (e.g. "upper_bound"), ``run_name`` = "<name>/<controller name>".
    """

    name: str = rule(text="name")
    seed: int = rule(ge=0)  # seeds the measurement noise (np.random.default_rng)
    duration_s: float = rule(unit="s", gt=0.0)  # simulated time, s
    trajectory: TrajectoryConfig | None  # None: the protocol's
    controller: ControllerConfig
    description: str = rule("")
    robot_file: str | None = rule(None, text="path")  # robot YAML (None: RobotParams.paper())
    plant: PlantConfig = field(default_factory=PlantConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    ankle: AnkleConfig | None = None  # the patient's ankle (Section 7); None: no ankle
    protocol: ProtocolConfig | None = None  # an exercise protocol in place of the trajectory

    @property
    def run_name(self) -> str:
        return f"{self.name}/{self.controller.name}"

    # -- what the run is built from -------------------------------------------------------
    def robot(self) -> RobotParams:
        """The plant's robot (nominal)."""
        return (
            RobotParams.paper()
            if self.robot_file is None
            else RobotParams.from_yaml(self.robot_file)
        )

    def controller_model(self, robot: RobotParams | None = None) -> RobotParams:
        """The controller's model: perturbed(robot, inertia_scale, kinematic_scale), with the
        model section's per-parameter scales (``scaled_parameters``) when it has any."""
        robot = self.robot() if robot is None else robot
        if self.model.is_uniform():
            return perturbed(robot, self.model.inertia_scale, self.model.kinematic_scale)
        return scaled_parameters(robot, **self.model.scales())

    def gains(self):
        return self.controller.build_gains(f"controller ({self.controller.name})")

    def desired_trajectory(self):
        """The protocol's SegmentedTrajectory, or the trajectory section's SmoothSinusoid."""
        if self.protocol is not None:
            return self.protocol.build()
        return self.trajectory.build()

    def patient(self) -> PatientProfile:
        """The patient of the run: the supervisor's patient file, else the protocol's, else
        the default patient."""
        if self.supervisor.patient_file is not None:
            return PatientProfile.from_yaml(self.supervisor.patient_file)
        if self.protocol is not None:
            return self.protocol.patient()
        return PatientProfile()

    def check_protocol(self) -> None:
        """Refuse a protocol that would leave the patient's ROM, exceed their speed or the
        robot's limits (``protocols.check_protocol``); nothing to check without one.

        Raises
        ------
        ProtocolError
        """
        if self.protocol is None:
            return
        robot = self.robot()

        def jacobian(x):
            return jacobian_sigma_batch(robot, x)

        protocols.check_protocol(
            self.desired_trajectory(),
            self.patient(),
            self.supervisor.robot_limits(),
            duration_s=self.duration_s,
            jacobian=jacobian,
        )

    def replace(self, **changes) -> Scenario:
        return dataclasses.replace(self, **changes)

    def with_plant(self, kind: str) -> Scenario:
        return self.replace(plant=dataclasses.replace(self.plant, kind=kind))

    # -- YAML -------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """This run as a scenario-file mapping with a single controller."""
        return {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "duration_s": self.duration_s,
            "robot_file": self.robot_file,
            "plant": self.plant.to_dict(),
            "model": self.model.to_dict(),
            "trajectory": None if self.trajectory is None else self.trajectory.to_dict(),
            "noise": self.noise.to_dict(),
            "disturbance": self.disturbance.to_dict(),
            "limits": self.limits.to_dict(),
            "supervisor": self.supervisor.to_dict(),
            "ankle": None if self.ankle is None else self.ankle.to_dict(),
            "protocol": None if self.protocol is None else self.protocol.to_dict(),
            "controllers": [self.controller.to_dict()],
        }

    def to_yaml_text(self) -> str:
        return (
            f"# rspm-drake scenario: run {self.run_name} (see rspm_drake/scenario.py for the "
            "meaning and unit of each key)\n" + yaml.safe_dump(self.to_dict(), sort_keys=False)
        )

    def to_yaml(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
        write_text_atomic(path, self.to_yaml_text())
        return path


_TOP_LEVEL = {
    "name": None,
    "description": None,
    "seed": None,
    "duration_s": None,
    "robot_file": None,
    "plant": PlantConfig,
    "model": ModelConfig,
    "trajectory": TrajectoryConfig,
    "noise": NoiseConfig,
    "disturbance": DisturbanceConfig,
    "limits": LimitsConfig,
    "supervisor": SupervisorConfig,
    "ankle": None,  # optional section: absent or null means no ankle
    "protocol": None,  # optional section: in place of the trajectory
    "controllers": None,
}
_REQUIRED = ("name", "seed", "duration_s", "controllers")


def scenarios_from_dict(data, source: str = "scenario") -> list[Scenario]:
    """Every run of a scenario mapping (one per entry of ``controllers``).

    Raises
    ------
    ScenarioError
        Naming ``source`` and the offending field.
    """
    _check.mapping(data, source, "a mapping at the top level")
    _check.keys(data, _TOP_LEVEL, source, required=_REQUIRED, joiner=": ")
    name = _check.field(Scenario, "name", data["name"], f"{source}: name")
    description = data.get("description", "") or ""
    description = _check.field(Scenario, "description", description, f"{source}: description")
    seed = _check.field(Scenario, "seed", data["seed"], f"{source}: seed")
    duration = _check.field(Scenario, "duration_s", data["duration_s"], f"{source}: duration_s")
    robot_file = _check.field(
        Scenario, "robot_file", data.get("robot_file"), f"{source}: robot_file"
    )
    protocol = None
    if data.get("protocol") is not None:
        protocol = ProtocolConfig.from_dict(data["protocol"], f"{source}: protocol")
        if data.get("trajectory") is not None:
            _check.fail(f"{source}: trajectory", "give a trajectory or a protocol, not both")
    elif data.get("trajectory") is None:
        _check.fail(f"{source}: trajectory", "missing required key (or a protocol section)")
    sections = {
        key: cls.from_dict(data.get(key), f"{source}: {key}")
        for key, cls in _TOP_LEVEL.items()
        if cls is not None and not (key == "trajectory" and protocol is not None)
    }
    sections.setdefault("trajectory", None)
    ankle = None
    if data.get("ankle") is not None:
        ankle = AnkleConfig.from_dict(data["ankle"], f"{source}: ankle")
    controllers = data["controllers"]
    _check.sequence(controllers, f"{source}: controllers", "a non-empty list of controllers")
    runs, seen = [], set()
    for i, entry in enumerate(controllers):
        label = entry.get("name", "?") if isinstance(entry, dict) else "?"
        where = f"{source}: controllers[{i}] ({label})"
        config = ControllerConfig.from_dict(entry, where)
        if config.name in seen:
            _check.fail(f"{where}.name", f"{config.name!r} is used twice; names must be unique")
        seen.add(config.name)
        # validated now, before any run starts, and kept whole: every gain as the run uses it
        config = config.with_every_gain(where)
        if config.compensation != "none" and ankle is None:
            _check.fail(
                f"{where}.compensation",
                f"{config.compensation!r} needs an ankle section (the resistance it compensates)",
            )
        runs.append(
            Scenario(
                name=name,
                seed=seed,
                duration_s=duration,
                trajectory=sections["trajectory"],
                controller=config,
                description=description,
                robot_file=robot_file,
                plant=sections["plant"],
                model=sections["model"],
                noise=sections["noise"],
                disturbance=sections["disturbance"],
                limits=sections["limits"],
                supervisor=sections["supervisor"],
                ankle=ankle,
                protocol=protocol,
            )
        )
    return runs


def load_scenario_file(path: str | os.PathLike) -> list[Scenario]:
    """Every run of a scenario file (one per controller), in file order.

    Raises
    ------
    ScenarioError
        A missing or malformed file, or a field :func:`scenarios_from_dict` refuses, named
        with its line in the file.
    """
    document = read_yaml_document(path, ScenarioError, "scenario")
    with document.located() as data:
        return scenarios_from_dict(data, document.source)


def load_scenario(path: str | os.PathLike, controller: str | None = None) -> Scenario:
    """The run of ``path`` for ``controller`` (a controller name; optional if only one).

    Examples
    --------
    The PC's run of Table IV's upper-bound row, as shipped (loaded, not simulated):

    >>> from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path
    >>> scenario = load_scenario(paper_scenario_path("upper_bound"), "pc")
    >>> scenario.run_name
    'upper_bound/pc'
    >>> controller = scenario.controller
    >>> print(f"{scenario.duration_s} s of {controller.kind}, T = {controller.period_s} s")
    12.0 s of pc, T = 0.001 s
    >>> scenario.model.inertia_scale, scenario.model.kinematic_scale  # the model's error
    (1.3, 1.15)
    """
    runs = load_scenario_file(path)
    if controller is None:
        if len(runs) != 1:
            names = [r.controller.name for r in runs]
            raise ScenarioError(f"{path}: holds {len(runs)} controllers {names}; choose one")
        return runs[0]
    for run in runs:
        if run.controller.name == controller:
            return run
    names = [r.controller.name for r in runs]
    raise ScenarioError(f"{path}: no controller named {controller!r}; expected one of {names}")


def paper_scenario_path(name: str) -> Path:
    """The shipped scenario file of a paper experiment (``PAPER_SCENARIOS`` or
    ``TABLE_V_SCENARIOS``)."""
    known = PAPER_SCENARIOS + TABLE_V_SCENARIOS
    if name not in known:
        raise ScenarioError(f"{name!r} is not a paper scenario; expected one of {known}")
    return SCENARIO_DIR / f"{name}.yaml"


def _runs_of(names, include_optional: bool) -> list[Scenario]:
    runs = []
    for name in names:
        for run in load_scenario_file(paper_scenario_path(name)):
            if include_optional or run.controller.run_by_default:
                runs.append(run)
    return runs


def paper_runs(include_optional: bool = False) -> list[Scenario]:
    """Every default run of the shipped Table IV scenarios, in report order."""
    return _runs_of(PAPER_SCENARIOS, include_optional)


def table_v_runs(include_optional: bool = False) -> list[Scenario]:
    """Every default run of the shipped Table V (ankle) scenarios, in report order."""
    return _runs_of(TABLE_V_SCENARIOS, include_optional)


def as_scenario(value: Any) -> Scenario:
    """A Scenario from a Scenario, or from a path to a one-controller file."""
    if isinstance(value, Scenario):
        return value
    return load_scenario(value)
