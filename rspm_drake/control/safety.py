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
# every cause, in a fixed order (the supervisor's state keeps one slot per cause)
CAUSES = (
    NON_FINITE_COMMAND, SATURATED, SLEW_LIMITED, CONTINUOUS_TORQUE,
    SENSOR_NON_FINITE, SENSOR_STUCK, SENSOR_JUMP,
)  # fmt: skip


@dataclass(frozen=True)
class Event:
    """One supervisor event: time (s), cause, and the values that tripped it (numbers: the
    command or reading, the RMS torques, the jump in degrees, or the count of identical
    readings)."""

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

    ``apply`` is the pure step (state in, state out: what a LeafSystem keeps in its context);
    ``shape`` keeps that state here, for scripts and tests.
    """

    def __init__(self, limits: RobotLimits, period_s: float):
        self.limits = limits
        self.period_s = positive_number("period_s", period_s, "s")
        self.step = limits.torque_slew_nm_per_s * self.period_s
        self.forget = self.period_s / limits.continuous_window_s
        self.previous = (0.0, 0.0, 0.0)
        self.mean_square = (0.0, 0.0, 0.0)

    def apply(self, command, previous, mean_square, time_s: float):
        """(applied torque, new mean square, events) for ``command`` after ``previous`` (the
        torque applied over the last tick) with the running ``mean_square`` (3-tuples).

        Plain floats, unrolled over the three motors: numpy's per-call overhead on 3-vectors
        would cost more than the arithmetic (the supervisor runs every tick)."""
        values = np.asarray(command, dtype=float).ravel().tolist()
        events = []
        finite = math.isfinite
        if len(values) != 3 or not (finite(values[0]) and finite(values[1]) and finite(values[2])):
            events.append(Event(time_s, NON_FINITE_COMMAND, tuple(values)))
            applied = (0.0, 0.0, 0.0)
        else:
            peak, step = self.limits.peak_torque_nm, self.step
            c0, c1, c2 = values
            p0, p1, p2 = previous
            k0, k1, k2 = (min(max(c, -peak), peak) for c in (c0, c1, c2))
            a0 = p0 + min(max(k0 - p0, -step), step)
            a1 = p1 + min(max(k1 - p1, -step), step)
            a2 = p2 + min(max(k2 - p2, -step), step)
            applied = (a0, a1, a2)
            if k0 != c0 or k1 != c1 or k2 != c2:
                events.append(Event(time_s, SATURATED, (c0, c1, c2)))
            if a0 != k0 or a1 != k1 or a2 != k2:
                events.append(Event(time_s, SLEW_LIMITED, (c0, c1, c2)))
        forget = self.forget
        m0, m1, m2 = mean_square
        a0, a1, a2 = applied
        square = (m0 + forget * (a0 * a0 - m0), m1 + forget * (a1 * a1 - m1),
                  m2 + forget * (a2 * a2 - m2))  # fmt: skip
        limit = self.limits.continuous_torque_nm**2
        if square[0] > limit or square[1] > limit or square[2] > limit:
            rms = tuple(math.sqrt(v) for v in square)
            events.append(Event(time_s, CONTINUOUS_TORQUE, rms))
        return applied, square, events

    def shape(self, command, time_s: float) -> tuple[np.ndarray, list[Event]]:
        """(applied torque (3,), events of this tick), the state kept here."""
        applied, self.mean_square, events = self.apply(
            command, self.previous, self.mean_square, time_s
        )
        self.previous = applied
        return np.array(applied), events


class SensorMonitor:
    """Per tick: is the measured orientation x (rad) plausible?

    Non-finite; stuck (bit-identical for ``stuck_s`` while the desired speed exceeds
    ``moving_speed_deg_s``); a jump (a change in one period larger than ``jump_speed_factor``
    × the fastest motion the robot can make, its operating speed limit). ``inspect`` is the
    pure step, ``check`` keeps the state here.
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

    def inspect(self, x, last, same: int, desired_speed_rad_s: float, time_s: float):
        """(the fault of this reading or None, the reading to compare with next, the count of
        identical readings while moving), after ``last`` (None at the start) and ``same``."""
        values = tuple(np.asarray(x, dtype=float).ravel().tolist())
        if not all(math.isfinite(v) for v in values):
            return Event(time_s, SENSOR_NON_FINITE, values), last, same
        if last is None:
            return None, values, 0
        step = max(abs(a - b) for a, b in zip(values, last, strict=True))
        if step > self.max_step:
            event = Event(time_s, SENSOR_JUMP, (math.degrees(step),))  # degrees in one period
            return event, values, 0
        same = same + 1 if (step == 0.0 and desired_speed_rad_s > self.moving) else 0
        if same >= self.stuck_ticks:
            return Event(time_s, SENSOR_STUCK, (float(same),)), values, same  # identical readings
        return None, values, same

    def check(self, x, desired_speed_rad_s: float, time_s: float) -> Event | None:
        """The fault of this reading, or None, the state kept here."""
        event, self.last, self.same = self.inspect(
            x, self.last, self.same, desired_speed_rad_s, time_s
        )
        return event
