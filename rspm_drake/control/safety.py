"""The supervisor's per-tick logic, without Drake: torque shaping (never a non-finite command,
saturation at the peak torque, slew limiting, the continuous (RMS) torque) and the sensor
checks (a non-finite reading, a stuck reading, a jump no motion can make in one period).

Plain arrays in and out, allocation-light, so a LeafSystem can call it every tick; every
event names the cause and the values that tripped it. Thresholds have units and documented
defaults (scenarios.md, "Limits, patients and populations").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rspm_drake.errors import ParameterError, positive_number
from rspm_drake.model.limits import RobotLimits

# causes of events
NON_FINITE_COMMAND = "non-finite torque command"
SATURATED = "torque saturated at the peak"
SLEW_LIMITED = "torque slew limited"
CONTINUOUS_TORQUE = "continuous (RMS) torque above its limit"
SENSOR_NON_FINITE = "sensor: non-finite reading"
SENSOR_STUCK = "sensor: stuck reading"
SENSOR_JUMP = "sensor: jump no motion can make in one period"


@dataclass(frozen=True)
class Event:
    """One supervisor event: time (s), cause, and the values that tripped it."""

    time_s: float
    cause: str
    values: tuple

    def __str__(self) -> str:
        return f"t = {self.time_s:.3f} s: {self.cause} ({', '.join(map(str, self.values))})"


@dataclass(frozen=True)
class SensorThresholds:
    """When a measured orientation is taken as faulty (units in the names)."""

    stuck_s: float = 0.05  # a bit-identical reading this long while the MP should move, s
    moving_speed_deg_s: float = 1.0  # "should move": desired speed above this, deg/s
    jump_speed_factor: float = 3.0  # a jump: one period's change above this × the speed limit

    def __post_init__(self):
        positive_number("stuck_s", self.stuck_s, "s")
        positive_number("moving_speed_deg_s", self.moving_speed_deg_s, "deg/s")
        if not (math.isfinite(self.jump_speed_factor) and self.jump_speed_factor >= 1.0):
            raise ParameterError(
                f"jump_speed_factor = {self.jump_speed_factor!r} is not valid; expected >= 1"
            )


class TorqueShaper:
    """Per tick: the command, made safe.

    Non-finite commands become zero torque (motors off: nothing can be trusted); otherwise the
    command is clipped to ±peak, its change to ±slew·T, and the RMS of the applied torque over
    the continuous window (an exponential mean of τ² with that time constant) is tracked.
    """

    def __init__(self, limits: RobotLimits, period_s: float):
        self.limits = limits
        self.period_s = positive_number("period_s", period_s, "s")
        self.previous = [0.0, 0.0, 0.0]
        self.mean_square = [0.0, 0.0, 0.0]
        self.step = limits.torque_slew_nm_per_s * self.period_s
        self.forget = self.period_s / limits.continuous_window_s

    def shape(self, command, time_s: float) -> tuple[np.ndarray, list[Event]]:
        """(applied torque (3,), events of this tick).

        Plain floats per motor: numpy's per-call overhead on 3-vectors would cost more than
        the arithmetic (the supervisor runs every tick)."""
        values = np.asarray(command, dtype=float).ravel().tolist()
        events = []
        if len(values) != 3 or not all(math.isfinite(v) for v in values):
            events.append(Event(time_s, NON_FINITE_COMMAND, tuple(values)))
            applied = [0.0, 0.0, 0.0]
        else:
            peak, step = self.limits.peak_torque_nm, self.step
            applied, saturated, slewed = [], False, False
            for value, previous in zip(values, self.previous, strict=True):
                clipped = min(max(value, -peak), peak)
                saturated |= clipped != value
                torque = previous + min(max(clipped - previous, -step), step)
                slewed |= torque != clipped
                applied.append(torque)
            if saturated:
                events.append(Event(time_s, SATURATED, tuple(round(v, 4) for v in values)))
            if slewed:
                events.append(Event(time_s, SLEW_LIMITED, tuple(round(v, 4) for v in values)))
        self.previous = applied
        forget, square = self.forget, self.mean_square
        for k in range(3):
            square[k] += forget * (applied[k] * applied[k] - square[k])
        limit = self.limits.continuous_torque_nm**2
        if square[0] > limit or square[1] > limit or square[2] > limit:
            rms = tuple(round(math.sqrt(v), 4) for v in square)
            events.append(Event(time_s, CONTINUOUS_TORQUE, rms))
        return np.array(applied), events


class SensorMonitor:
    """Per tick: is the measured orientation x (rad) plausible?

    Non-finite; stuck (bit-identical for ``stuck_s`` while the desired speed exceeds
    ``moving_speed_deg_s``); a jump (a change in one period larger than ``jump_speed_factor``
    × the fastest motion the robot can make, its operating speed limit).
    """

    def __init__(
        self, speed_limit_rad_s: float, period_s: float, thresholds: SensorThresholds | None = None
    ):
        self.thresholds = thresholds or SensorThresholds()
        self.period_s = positive_number("period_s", period_s, "s")
        self.max_step = self.thresholds.jump_speed_factor * speed_limit_rad_s * self.period_s
        self.stuck_ticks = max(1, round(self.thresholds.stuck_s / self.period_s))
        self.moving = math.radians(self.thresholds.moving_speed_deg_s)
        self.last = None
        self.same = 0

    def check(self, x, desired_speed_rad_s: float, time_s: float) -> Event | None:
        """The fault of this reading, or None (plain floats, as ``TorqueShaper.shape``)."""
        values = np.asarray(x, dtype=float).ravel().tolist()
        if not all(math.isfinite(v) for v in values):
            return Event(time_s, SENSOR_NON_FINITE, tuple(values))
        last, self.last = self.last, values
        if last is None:
            return None
        step = max(abs(a - b) for a, b in zip(values, last, strict=True))
        if step > self.max_step:
            return Event(time_s, SENSOR_JUMP, (f"{math.degrees(step):.3f}° in one period",))
        moving = desired_speed_rad_s > self.moving
        self.same = self.same + 1 if (step == 0.0 and moving) else 0
        if self.same >= self.stuck_ticks:
            return Event(time_s, SENSOR_STUCK, (f"{self.same} identical readings",))
        return None
