"""The supervisor's per-tick logic, without Drake: torque shaping (never a non-finite command,
saturation at the peak torque, slew limiting, the continuous (RMS) torque), the sensor
checks (a non-finite reading, a stuck reading, a jump no motion can make in one period), the
motion checks (ROM and operating-box approach, speed, tracking error, interaction torque and
spasm) and the actuator checks (a motor whose torque differs from the command or is lost, a
controller tick that missed its deadline).

Every cause has one reaction (``REACTIONS``): the torque made safe and logged; motors off
(sensor faults and non-finite commands: nothing measured can be trusted); a soft stop (limit
approaches, patient events, a motor torque fault: the protocol's phase frozen, the MP brought
to rest along ``model.protocols.SoftStop``, then held); a hold (a lost motor: a soft stop with
the lost motor's command zeroed and its joint's brake engaged, the two others holding the pose
with the controller's gravity compensation); logged only (a missed deadline: the last torque
held one tick; a soft stop after ``ActuatorThresholds.overruns_to_stop`` in a row).

Plain arrays in and out, allocation-light, so a LeafSystem can call it every tick; every
event names the cause and the values that tripped it. Thresholds have units and documented
defaults (scenarios.md, "Limits, patients and populations").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rspm_drake.errors import ParameterError, positive_number
from rspm_drake.model.limits import PatientProfile, RobotLimits

# causes of events
NON_FINITE_COMMAND = "non-finite torque command"
SATURATED = "torque saturated at the peak"
SLEW_LIMITED = "torque slew limited"
CONTINUOUS_TORQUE = "continuous (RMS) torque above its limit"
SENSOR_NON_FINITE = "sensor: non-finite reading"
SENSOR_STUCK = "sensor: stuck reading"
SENSOR_JUMP = "sensor: jump no motion can make in one period"
ROM_APPROACH = "ROM approach"
BOX_APPROACH = "operating-box approach"
OVERSPEED = "speed above the patient's limit"
TRACKING_ERROR = "tracking error above its limit"
INTERACTION = "interaction torque above the patient's limit"
SPASM = "spasm: interaction torque above the spasm threshold"
MOTOR_MISMATCH = "motor torque differs from the command"
MOTOR_LOST = "motor lost"
OVERRUN = "controller missed its deadline"
REPEATED_OVERRUN = "controller missed its deadline repeatedly"
# every cause, in a fixed order (the supervisor's state keeps one slot per cause)
CAUSES = (
    NON_FINITE_COMMAND, SATURATED, SLEW_LIMITED, CONTINUOUS_TORQUE,
    SENSOR_NON_FINITE, SENSOR_STUCK, SENSOR_JUMP,
    ROM_APPROACH, BOX_APPROACH, OVERSPEED, TRACKING_ERROR, INTERACTION, SPASM,
    MOTOR_MISMATCH, MOTOR_LOST, OVERRUN, REPEATED_OVERRUN,
)  # fmt: skip

# reactions
SHAPED = "torque shaped"
MOTORS_OFF = "motors off"
SOFT_STOP = "soft stop"
HOLD = "hold (lost motor braked)"
LOGGED = "logged, last torque held"
REACTIONS = {
    NON_FINITE_COMMAND: MOTORS_OFF, SATURATED: SHAPED, SLEW_LIMITED: SHAPED,
    CONTINUOUS_TORQUE: SOFT_STOP, SENSOR_NON_FINITE: MOTORS_OFF, SENSOR_STUCK: MOTORS_OFF,
    SENSOR_JUMP: MOTORS_OFF, ROM_APPROACH: SOFT_STOP, BOX_APPROACH: SOFT_STOP,
    OVERSPEED: SOFT_STOP, TRACKING_ERROR: SOFT_STOP, INTERACTION: SOFT_STOP, SPASM: SOFT_STOP,
    MOTOR_MISMATCH: SOFT_STOP, MOTOR_LOST: HOLD, OVERRUN: LOGGED, REPEATED_OVERRUN: SOFT_STOP,
}  # fmt: skip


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


@dataclass(frozen=True)
class MotionThresholds:
    """When the measured motion calls for a soft stop (units in the names). The ROM and the
    speed limit are the patient's, the operating box the robot's."""

    rom_approach_deg: float = 1.0  # a stop once an angle passes its ROM less this, deg
    box_approach_deg: float = 2.0  # a stop once an angle passes the box less this, deg
    overspeed_factor: float = 1.25  # a stop above this × the patient's speed limit
    tracking_error_deg: float = 3.0  # a stop once ‖x - x_d‖ exceeds this, deg
    deceleration_deg_s2: float = 1000.0  # the soft stop's deceleration limit, deg/s²
    time_to_rest_s: float = 0.5  # the stated time from detection to rest
    rest_speed_deg_s: float = 2.0  # "at rest": every |xdot_i| below this, deg/s

    def __post_init__(self):
        for name in ("rom_approach_deg", "box_approach_deg", "tracking_error_deg"):
            positive_number(name, getattr(self, name), "deg")
        positive_number("deceleration_deg_s2", self.deceleration_deg_s2, "deg/s²")
        positive_number("time_to_rest_s", self.time_to_rest_s, "s")
        positive_number("rest_speed_deg_s", self.rest_speed_deg_s, "deg/s")
        if not (math.isfinite(self.overspeed_factor) and self.overspeed_factor >= 1.0):
            raise ParameterError(
                f"overspeed_factor = {self.overspeed_factor!r} is not valid; expected >= 1"
            )


class MotionMonitor:
    """Per tick: does the measured motion, or the estimated interaction torque, call for a
    stop?

    ``inspect`` is pure and stateless: the events of one reading (x, xdot) (rad, rad/s), the
    desired x_d (rad) and the estimated interaction torque about the exercised axes (N·m,
    NaN when none is estimated).
    """

    def __init__(
        self,
        patient: PatientProfile,
        limits: RobotLimits,
        thresholds: MotionThresholds | None = None,
    ):
        self.patient, self.limits = patient, limits
        self.thresholds = thresholds or MotionThresholds()
        th = self.thresholds
        lower, upper = patient.rom_bounds_rad(th.rom_approach_deg)
        self.lower, self.upper = tuple(lower.tolist()), tuple(upper.tolist())
        self.box = math.radians(limits.operating_box_deg - th.box_approach_deg)
        self.speed = math.radians(th.overspeed_factor * patient.max_speed_deg_s)
        self.tracking = math.radians(th.tracking_error_deg)
        self.interaction = patient.interaction_torque_limit_nm
        self.spasm = patient.spasm_threshold_nm

    def inspect(self, x, xdot, x_desired, interaction_nm: float, time_s: float) -> list[Event]:
        """The events of this reading (degrees and N·m in their values).

        Parameters
        ----------
        x, xdot : sequence of 3 floats
            The measured orientation (rad) and Euler-angle rates (rad/s).
        x_desired : sequence of >= 3 floats
            x_d (rad) in its first three entries (the supervisor passes the desired
            9-vector).
        interaction_nm : float
            The estimated interaction torque, N·m (the supervisor: the component of
            largest magnitude); NaN when none is estimated (no interaction check).
        time_s : float
            Time of the reading, s (stamped on the events).

        Returns
        -------
        list of Event
        """
        events = []
        lower, upper, degrees = self.lower, self.upper, math.degrees
        for i in range(3):
            if x[i] > upper[i] or x[i] < lower[i]:
                events.append(Event(time_s, ROM_APPROACH, (float(i), degrees(x[i]))))
                break
        largest = max(abs(x[0]), abs(x[1]), abs(x[2]))
        if largest > self.box:
            events.append(Event(time_s, BOX_APPROACH, (degrees(largest),)))
        speed = max(abs(xdot[0]), abs(xdot[1]), abs(xdot[2]))
        if speed > self.speed:
            events.append(Event(time_s, OVERSPEED, (degrees(speed),)))
        e0, e1, e2 = x[0] - x_desired[0], x[1] - x_desired[1], x[2] - x_desired[2]
        error = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if error > self.tracking:
            events.append(Event(time_s, TRACKING_ERROR, (degrees(error),)))
        if abs(interaction_nm) > self.interaction:  # False for NaN: no estimate
            events.append(Event(time_s, INTERACTION, (interaction_nm,)))
            if abs(interaction_nm) > self.spasm:
                events.append(Event(time_s, SPASM, (interaction_nm,)))
        return events


@dataclass(frozen=True)
class ActuatorThresholds:
    """When a motor or the controller is taken as faulty (units in the names)."""

    mismatch_nm: float = 0.3  # |measured motor torque - command| above this, N·m ...
    mismatch_relative: float = 0.2  # ... and above this fraction of |command|
    mismatch_s: float = 0.01  # ... for this long: a motor fault
    lost_fraction: float = 0.1  # a fault with |measured| below this × |command|: motor lost
    overruns_to_stop: int = 3  # missed deadlines in a row that call for a soft stop

    def __post_init__(self):
        positive_number("mismatch_nm", self.mismatch_nm, "N·m")
        positive_number("mismatch_s", self.mismatch_s, "s")
        for name in ("mismatch_relative", "lost_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value < 1.0):
                raise ParameterError(f"{name} = {value!r} is not valid; expected 0 <= value < 1")
        if int(self.overruns_to_stop) != self.overruns_to_stop or self.overruns_to_stop < 1:
            raise ParameterError(
                f"overruns_to_stop = {self.overruns_to_stop!r} is not valid; expected an "
                "integer >= 1"
            )


class ActuatorMonitor:
    """Per tick: does each motor give the torque it was told, and did the controller meet its
    deadline? ``inspect`` is the pure step (counters in, counters out)."""

    def __init__(self, period_s: float, thresholds: ActuatorThresholds | None = None):
        self.thresholds = thresholds or ActuatorThresholds()
        self.period_s = positive_number("period_s", period_s, "s")
        self.mismatch_ticks = max(1, round(self.thresholds.mismatch_s / self.period_s))

    def inspect(self, applied, measured, counters, deadline_met: bool, overruns: int, time_s):
        """(events, new counters, new overrun count) for the torque ``applied`` over the last
        tick and the motors' ``measured`` torque over it (None: no torque sensing).

        ``counters`` (6-tuple): per motor, the ticks in a row its torque differed from the
        command, then the ticks in a row it gave next to nothing while told more. A motor
        whose difference lasts ``mismatch_s`` is lost if it gave next to nothing all that
        time, else it has a torque fault (e.g. a spike the controller is fighting).

        Parameters
        ----------
        applied : sequence of 3 floats
            The torque applied over the last tick, N·m.
        measured : sequence of 3 floats or None
            The motors' measured torque over it, N·m; None: no torque sensing (the motor
            checks skipped, ``counters`` returned as is).
        counters : 6-tuple of int
            The per-motor counts above, as returned by the previous call.
        deadline_met : bool
            Whether the controller's last tick met its deadline.
        overruns : int
            Missed deadlines in a row before this tick.
        time_s : float
            Time of the tick, s (stamped on the events).

        Returns
        -------
        events : list of Event
        counters : 6-tuple of int
        overruns : int
            Missed deadlines in a row, this tick included (0 once one is met).
        """
        th = self.thresholds
        events = []
        if measured is not None:
            counts, nothing = list(counters[:3]), list(counters[3:])
            for k in range(3):
                told, gave = abs(applied[k]), measured[k]
                difference = abs(gave - applied[k])
                bad = difference > th.mismatch_nm and difference > th.mismatch_relative * told
                counts[k] = counts[k] + 1 if bad else 0
                nothing[k] = nothing[k] + 1 if bad and abs(gave) < th.lost_fraction * told else 0
                if counts[k] == self.mismatch_ticks:  # once per fault
                    lost = nothing[k] >= self.mismatch_ticks
                    cause = MOTOR_LOST if lost else MOTOR_MISMATCH
                    events.append(Event(time_s, cause, (float(k), applied[k], gave)))
            counters = (*counts, *nothing)
        overruns = 0 if deadline_met else overruns + 1
        if overruns:
            events.append(Event(time_s, OVERRUN, (float(overruns),)))
            if overruns == th.overruns_to_stop:
                events.append(Event(time_s, REPEATED_OVERRUN, (float(overruns),)))
        return events, counters, overruns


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
        would cost more than the arithmetic (the supervisor runs every tick).

        Parameters
        ----------
        command : (3,) array-like
            The controller's torque command, N·m (non-finite or not 3 values: zero torque
            and a :data:`NON_FINITE_COMMAND` event).
        previous : 3-tuple of float
            The torque applied over the last tick, N·m (the slew limit's start).
        mean_square : 3-tuple of float
            The running exponential mean of τ² per motor, (N·m)².
        time_s : float
            Time of the tick, s (stamped on the events).

        Returns
        -------
        applied : 3-tuple of float
            N·m.
        mean_square : 3-tuple of float
            Updated with ``applied``.
        events : list of Event
        """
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
        identical readings while moving), after ``last`` (None at the start) and ``same``.

        Parameters
        ----------
        x : (3,) array-like
            The measured orientation, rad.
        last : tuple of 3 floats or None
            The last finite reading, as returned by the previous call (None at the start).
        same : int
            The count of identical readings while moving so far.
        desired_speed_rad_s : float
            The desired speed (the supervisor: the largest ``|xdot_d,i|``), rad/s; a stuck
            reading counts only while it exceeds ``moving_speed_deg_s``.
        time_s : float
            Time of the reading, s (stamped on the event).
        """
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
        """The fault of this reading, or None, the state kept here.

        Parameters
        ----------
        x : (3,) array-like
            The measured orientation, rad.
        desired_speed_rad_s : float
            The desired speed, rad/s (as :meth:`inspect`'s).
        time_s : float
            Time of the reading, s.
        """
        event, self.last, self.same = self.inspect(
            x, self.last, self.same, desired_speed_rad_s, time_s
        )
        return event
