"""The supervisor's per-tick logic: torque shaping and the sensor checks."""

import math

import numpy as np
import pytest

from rspm_drake.control import safety
from rspm_drake.errors import ParameterError
from rspm_drake.model.limits import RobotLimits

LIMITS = RobotLimits()
PERIOD = 1e-3


def test_a_non_finite_command_turns_the_motors_off():
    shaper = safety.TorqueShaper(LIMITS, PERIOD)
    shaper.shape([1.0, 0.5, 0.0], 0.0)
    torque, events = shaper.shape([np.nan, 1.0, 0.0], 0.001)
    np.testing.assert_array_equal(torque, 0.0)
    assert [e.cause for e in events] == [safety.NON_FINITE_COMMAND]


def test_torque_is_slew_limited_then_saturated_and_never_above_the_peak():
    shaper = safety.TorqueShaper(LIMITS, PERIOD)
    applied = []
    for k in range(40):
        torque, _ = shaper.shape([50.0, -50.0, 3.0], k * PERIOD)
        applied.append(torque)
    applied = np.array(applied)
    steps = np.abs(np.diff(np.vstack([np.zeros(3), applied]), axis=0))
    assert steps.max() <= LIMITS.torque_slew_nm_per_s * PERIOD * (1 + 1e-12)
    assert np.abs(applied).max() <= LIMITS.peak_torque_nm
    np.testing.assert_allclose(applied[-1], [12.0, -12.0, 3.0])  # 12 ms to the peak at 1000 N·m/s
    _, events = shaper.shape([50.0, 0.0, 0.0], 0.04)
    assert safety.SATURATED in [e.cause for e in events]


def test_the_continuous_torque_event_comes_when_the_rms_passes_its_limit():
    """6 N·m held: the exponential mean square 36 (1 - e^(-t/10 s)) passes 5² at
    t = 10 ln(36 / 11) ≈ 11.86 s."""
    shaper = safety.TorqueShaper(LIMITS, PERIOD)
    first = None
    for k in range(13_000):
        _, events = shaper.shape([6.0, 0.0, 0.0], k * PERIOD)
        if first is None and any(e.cause == safety.CONTINUOUS_TORQUE for e in events):
            first = k * PERIOD
    assert first == pytest.approx(10.0 * math.log(36.0 / 11.0), abs=0.05)


def _monitor():
    return safety.SensorMonitor(LIMITS.joint_speed_rad_s, PERIOD)


def test_sensor_faults_are_detected_and_plain_motion_is_not():
    monitor = _monitor()
    speed = math.radians(40.0)
    for k in range(2000):  # 40 °/s sinusoid-like motion: no fault
        x = np.array([0.3 * math.sin(speed / 0.3 * k * PERIOD), 0.0, 0.0])
        assert monitor.check(x, speed, k * PERIOD) is None
    assert monitor.check([np.nan, 0, 0], speed, 2.0).cause == safety.SENSOR_NON_FINITE
    jumped = _monitor()
    jumped.check([0.1, 0.0, 0.0], speed, 0.0)
    event = jumped.check([0.1 + math.radians(5.0), 0.0, 0.0], speed, PERIOD)
    assert event.cause == safety.SENSOR_JUMP and event.values[0] == pytest.approx(5.0)


def test_a_stuck_sensor_is_found_after_the_stated_time_only_while_the_mp_should_move():
    moving, holding = _monitor(), _monitor()
    x = np.array([0.1, 0.02, -0.03])
    found = None
    for k in range(200):
        assert holding.check(x, 0.0, k * PERIOD) is None  # a hold reads the same: no fault
        event = moving.check(x, math.radians(10.0), k * PERIOD)
        if event is not None and found is None:
            found = k * PERIOD
            assert event.cause == safety.SENSOR_STUCK
    assert found == pytest.approx(0.05, abs=1.5 * PERIOD)


def test_bad_thresholds_are_refused():
    with pytest.raises(ParameterError, match="jump_speed_factor"):
        safety.SensorThresholds(jump_speed_factor=0.5)
    with pytest.raises(ValueError, match="period_s"):
        safety.TorqueShaper(LIMITS, 0.0)
