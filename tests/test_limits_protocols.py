"""Robot and patient limits (typed, validated, YAML) and the exercise protocols checked
against them before a run."""

import numpy as np
import pytest

from rspm_drake.errors import ParameterError, ProtocolError
from rspm_drake.model import protocols
from rspm_drake.model.dynamics import jacobian_sigma_batch
from rspm_drake.model.limits import (
    DEFAULT_PATIENT_FILE,
    DIRECTIONS,
    ROBOT_LIMITS_FILE,
    PatientProfile,
    RobotLimits,
)
from rspm_drake.model.params import RobotParams

PATIENT, ROBOT = PatientProfile(), RobotLimits()


def test_the_shipped_files_hold_the_documented_defaults():
    assert RobotLimits.from_yaml(ROBOT_LIMITS_FILE) == ROBOT
    assert PatientProfile.from_yaml(DEFAULT_PATIENT_FILE) == PATIENT
    lower, upper = PATIENT.rom_bounds_rad()
    np.testing.assert_allclose(np.degrees(upper), [15.0, 20.0, 15.0])  # DF, inversion, adduction
    np.testing.assert_allclose(np.degrees(lower), [-25.0, -10.0, -15.0])  # PF, eversion, abduction


@pytest.mark.parametrize(
    "cls, changes, field",
    [
        (RobotLimits, {"continuous_torque_nm": 13.0}, "continuous_torque_nm"),
        (RobotLimits, {"peak_torque_nm": 0.0}, "peak_torque_nm"),
        (RobotLimits, {"joint_speed_rad_s": -1.0}, "joint_speed_rad_s"),
        (RobotLimits, {"operating_box_deg": 95.0}, "operating_box_deg"),
        (PatientProfile, {"eversion_deg": 0.0}, "eversion_deg"),
        (PatientProfile, {"protocol_margin_deg": 12.0}, "protocol_margin_deg"),
        (PatientProfile, {"spasm_threshold_nm": 5.0}, "spasm_threshold_nm"),
        (PatientProfile, {"max_speed_deg_s": float("nan")}, "max_speed_deg_s"),
    ],
)
def test_contradicting_or_non_physical_limits_are_refused_naming_the_field(cls, changes, field):
    with pytest.raises(ParameterError, match=field):
        cls(**changes)


def test_a_rom_outside_the_operating_box_is_refused():
    with pytest.raises(ParameterError, match="plantarflexion_deg = 50° is outside"):
        PatientProfile(plantarflexion_deg=50.0).check_against(ROBOT)


def test_malformed_yaml_is_refused(tmp_path):
    path = tmp_path / "patient.yaml"
    path.write_text("patient:\n  dorsiflexion_deg: 15\n  toes_deg: 3\n")
    with pytest.raises(ParameterError, match=r"unknown key\(s\) \['toes_deg'\]"):
        PatientProfile.from_yaml(path)
    path.write_text("patient:\n  dorsiflexion_deg: fifteen\n")
    with pytest.raises(ParameterError, match="dorsiflexion_deg = 'fifteen' is not a number"):
        PatientProfile.from_yaml(path)
    path.write_text("robot_limits: [1, 2]\n")
    with pytest.raises(ParameterError, match="expected a mapping"):
        RobotLimits.from_yaml(path)


PROTOCOLS = {
    "rom": protocols.rom_exercise(PATIENT, tuple(DIRECTIONS)),
    "cpm": protocols.continuous_passive_motion(PATIENT, "theta", cycles=2),
    "stepwise": protocols.stepwise_rom(PATIENT, ("dorsiflexion", "plantarflexion")),
}


@pytest.mark.parametrize("name", list(PROTOCOLS))
def test_protocols_are_smooth_with_consistent_derivatives(name):
    """Velocity and acceleration are the derivatives of position and velocity (central
    differences) and continuous across every segment joint (continuous acceleration)."""
    trajectory = PROTOCOLS[name]
    t = np.linspace(0.0, trajectory.duration_s, 40001)[1:-1]
    h = 1e-5
    x_plus, xd_plus, _ = trajectory.evaluate(t + h)
    x_minus, xd_minus, _ = trajectory.evaluate(t - h)
    x, xd, xdd = trajectory.evaluate(t)
    np.testing.assert_allclose((x_plus - x_minus) / (2 * h), xd, atol=1e-6)
    np.testing.assert_allclose((xd_plus - xd_minus) / (2 * h), xdd, atol=1e-4)
    joints = np.cumsum(trajectory.durations)[:-1]
    for side in (-1e-9, 1e-9):
        _, _, a = trajectory.evaluate(joints + side)
        np.testing.assert_allclose(a, 0.0, atol=1e-6)  # zero at every joint, from both sides
    for k in range(3):  # the scalar path agrees with the vector path
        value = trajectory.evaluate(float(t[1000 * k]))
        np.testing.assert_allclose(value[0], x[1000 * k])


def test_rom_exercise_reaches_the_rom_less_the_margin_at_the_requested_speed():
    trajectory = protocols.rom_exercise(PATIENT, ("dorsiflexion", "eversion"), speed_deg_s=25.0)
    ends = np.degrees(trajectory.waypoints)
    assert ends[:, 0].max() == pytest.approx(15.0 - 2.0)
    assert ends[:, 1].min() == pytest.approx(-(10.0 - 2.0))
    _, xd, _ = trajectory.evaluate(np.linspace(0.0, trajectory.duration_s, 200001))
    assert np.degrees(np.abs(xd).max()) == pytest.approx(25.0, rel=1e-4)


def test_stepwise_rom_grows_to_the_full_range():
    trajectory = protocols.stepwise_rom(PATIENT, ("plantarflexion",), repetitions=4)
    lows = np.degrees(trajectory.waypoints[:, 0])
    reached = sorted(set(np.round(lows[lows < 0], 9)), reverse=True)
    np.testing.assert_allclose(reached, [-0.4 * 23, -0.6 * 23, -0.8 * 23, -23.0])


@pytest.mark.parametrize("name", list(PROTOCOLS))
def test_the_built_protocols_pass_their_checks(name):
    jacobian = lambda x: jacobian_sigma_batch(RobotParams.paper(), x)  # noqa: E731
    protocols.check_protocol(PROTOCOLS[name], PATIENT, ROBOT, jacobian=jacobian)


def test_a_protocol_too_fast_or_too_far_is_refused_with_the_first_time_and_direction():
    fast = protocols.rom_exercise(PATIENT, ("inversion",), speed_deg_s=60.0)
    with pytest.raises(ProtocolError, match=r"speed limit of 40°/s at t = 0\.\d+ s.*inversion"):
        protocols.check_protocol(fast, PATIENT, ROBOT)
    wide = protocols.rom_exercise(
        PatientProfile(plantarflexion_deg=28.0, protocol_margin_deg=0.5), ("plantarflexion",)
    )
    with pytest.raises(ProtocolError, match=r"plantarflexion ROM of 25° at t = \d+\.\d+ s"):
        protocols.check_protocol(wide, PATIENT, ROBOT)
    slow_joints = RobotLimits(joint_speed_rad_s=0.1)
    jacobian = lambda x: jacobian_sigma_batch(RobotParams.paper(), x)  # noqa: E731
    with pytest.raises(ProtocolError, match=r"joint speed limit 0\.1 rad/s"):
        protocols.check_protocol(PROTOCOLS["cpm"], PATIENT, slow_joints, jacobian=jacobian)
