"""The supervisor between the controller and the plant (a thin wrapper over
``rspm_drake.control.safety``).

Every tick it shapes the commanded torque (no non-finite value ever passes; saturation at the
peak torque; slew limiting; the RMS torque tracked) and checks the measured orientation
(non-finite, stuck, a jump); a sensor fault or a non-finite command latches the motors off.
Its state (the last applied torque, the running mean square, the sensor's last reading, the
latched fault, the first event of each cause with its values, and a count per cause) is one
discrete state vector in the Drake context (``LAYOUT``), so a Simulator reset re-runs
identically.

Timing: the ticks coincide with the controller's (``declare_sampling``'s times). Drake
updates simultaneous discrete states from the values before the update, so at tick k the
supervisor stores the torque it applied over tick k - 1, shape(c_(k-1), a_(k-2)); its output
over tick k is shape(c_k, a_(k-1)), computed from the controller's new command at once (no
added delay).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from rspm_drake.control import safety
from rspm_drake.model.limits import RobotLimits
from rspm_drake.systems.controllers import DEFAULT_PERIOD_S, SAMPLE_LEAD_S

# causes that turn the motors off until the run ends
LATCHING = (
    safety.NON_FINITE_COMMAND,
    safety.SENSOR_NON_FINITE,
    safety.SENSOR_STUCK,
    safety.SENSOR_JUMP,
)
N_CAUSES = len(safety.CAUSES)
N_VALUES = 3  # values kept per cause (its first event's)


@dataclass(frozen=True)
class StateLayout:
    """Slices of the supervisor's discrete state (one flat vector, so a context holds it all
    and a Simulator reset re-runs identically)."""

    previous = slice(0, 3)  # torque applied over the last tick, N·m
    mean_square = slice(3, 6)  # running mean of τ² over the continuous window, N²·m²
    last_reading = slice(6, 9)  # the sensor's last x (NaN before the first), rad
    same = 9  # identical readings while the MP should move
    tripped = 10  # index into safety.CAUSES of the latched cause, -1 while motors are on
    first_time = slice(11, 11 + N_CAUSES)  # first time of each cause (NaN: never), s
    first_values = slice(11 + N_CAUSES, 11 + N_CAUSES * (1 + N_VALUES))  # its values
    counts = slice(11 + N_CAUSES * (1 + N_VALUES), 11 + N_CAUSES * (2 + N_VALUES))
    size = 11 + N_CAUSES * (2 + N_VALUES)


LAYOUT = StateLayout()


def initial_state() -> np.ndarray:
    """The supervisor's state before the first tick."""
    state = np.zeros(LAYOUT.size)
    state[LAYOUT.last_reading] = np.nan
    state[LAYOUT.tripped] = -1.0
    state[LAYOUT.first_time] = np.nan
    state[LAYOUT.first_values] = np.nan
    return state


class Supervisor(LeafSystem):
    """Torque shaping and sensor checks every ``period_s``; motors off on a latched fault.

    .. pydrake_system::

        name: Supervisor
        input_ports:
        - commanded_torque
        - measured_state
        - desired
        output_ports:
        - torque
        - motors_on

    ``commanded_torque``: the controller's (3; N·m). ``measured_state``: the measured
    (x, xdot) (6; rad, rad/s). ``desired``: (x_d, xdot_d, xddot_d) (9), whose speed tells a
    stuck sensor from a hold. ``torque``: the shaped torque for the plant (3; N·m).
    ``motors_on``: 1 while no fault has latched, else 0.

    Parameters
    ----------
    limits : RobotLimits
        Peak, continuous and slew torque limits, joint speed.
    period_s : float
        The tick, s (the controller's).
    speed_limit_rad_s : float, optional
        The fastest the MP can move (for the jump check); default: the joint speed limit.
    thresholds : safety.SensorThresholds, optional
    """

    def __init__(
        self,
        limits: RobotLimits | None = None,
        period_s: float = DEFAULT_PERIOD_S,
        speed_limit_rad_s: float | None = None,
        thresholds: safety.SensorThresholds | None = None,
    ):
        super().__init__()
        self.limits = limits or RobotLimits()
        self.shaper = safety.TorqueShaper(self.limits, period_s)
        speed = self.limits.joint_speed_rad_s if speed_limit_rad_s is None else speed_limit_rad_s
        self.monitor = safety.SensorMonitor(speed, period_s, thresholds)
        self.set_name("supervisor")
        self._command = self.DeclareVectorInputPort("commanded_torque", 3)
        self._measured = self.DeclareVectorInputPort("measured_state", 6)
        self._desired = self.DeclareVectorInputPort("desired", 9)
        self._state_index = self.DeclareDiscreteState(initial_state())
        state_ticket = self.discrete_state_ticket(self._state_index)
        self._torque = self.DeclareVectorOutputPort(
            "torque", 3, self._calc_torque,
            prerequisites_of_calc={self._command.ticket(), state_ticket},
        )  # fmt: skip
        self._motors_on = self.DeclareVectorOutputPort(
            "motors_on", 1, self._calc_motors_on, prerequisites_of_calc={state_ticket}
        )
        self.DeclarePeriodicDiscreteUpdateEvent(
            self.shaper.period_s, self.shaper.period_s - SAMPLE_LEAD_S, self._tick
        )

    def get_commanded_torque_input_port(self):
        return self._command

    def get_measured_state_input_port(self):
        return self._measured

    def get_desired_input_port(self):
        return self._desired

    def get_torque_output_port(self):
        return self._torque

    def get_motors_on_output_port(self):
        return self._motors_on

    def state_vector(self, root_context) -> np.ndarray:
        """The supervisor's state (``LAYOUT``) in the context of the diagram holding it."""
        own = self.GetMyContextFromRoot(root_context)
        return own.get_discrete_state(self._state_index).get_value().copy()

    def tripped(self, root_context) -> str:
        """The latched cause ("" while the motors are on)."""
        index = int(self.state_vector(root_context)[LAYOUT.tripped])
        return safety.CAUSES[index] if index >= 0 else ""

    def events(self, root_context) -> list[safety.Event]:
        """The first event of each cause so far, in time order, with its tick count in
        ``counts``."""
        state = self.state_vector(root_context)
        times = state[LAYOUT.first_time]
        values = state[LAYOUT.first_values].reshape(N_CAUSES, N_VALUES)
        found = [
            safety.Event(float(times[k]), cause, tuple(v for v in values[k] if not math.isnan(v)))
            for k, cause in enumerate(safety.CAUSES)
            if not math.isnan(times[k])
        ]
        return sorted(found, key=lambda e: e.time_s)

    def counts(self, root_context) -> dict[str, int]:
        """Ticks per cause so far."""
        counts = self.state_vector(root_context)[LAYOUT.counts]
        return {c: int(n) for c, n in zip(safety.CAUSES, counts, strict=True) if n > 0}

    def _calc_torque(self, context, output) -> None:
        state = context.get_discrete_state(self._state_index).get_value()
        if state[LAYOUT.tripped] >= 0:
            output.SetFromVector(np.zeros(3))
            return
        applied, _, _ = self.shaper.apply(
            self._command.Eval(context), state[LAYOUT.previous], state[LAYOUT.mean_square], 0.0
        )
        output.SetFromVector(applied)

    def _calc_motors_on(self, context, output) -> None:
        tripped = context.get_discrete_state(self._state_index).get_value()[LAYOUT.tripped]
        output.SetAtIndex(0, 0.0 if tripped >= 0 else 1.0)

    def _tick(self, context, discrete_state) -> EventStatus:
        t = context.get_time()
        current = context.get_discrete_state(self._state_index).get_value()
        head = current[:11].tolist()  # previous, mean square, last reading, same, tripped
        tripped = head[10] >= 0
        zero = (0.0, 0.0, 0.0)
        command = zero if tripped else self._command.Eval(context)
        applied, square, events = self.shaper.apply(
            command, zero if tripped else head[0:3], head[3:6], t
        )
        last = None if math.isnan(head[6]) else head[6:9]
        desired = self._desired.Eval(context)
        speed = max(abs(desired[3]), abs(desired[4]), abs(desired[5]))
        fault, reading, same = self.monitor.inspect(
            self._measured.Eval(context)[:3], last, int(head[9]), speed, t
        )
        if fault is not None:
            events.append(fault)
        head[0:3], head[3:6], head[9] = applied, square, same
        if reading is not None:
            head[6:9] = reading
        vector = discrete_state.get_mutable_vector(self._state_index)
        if events:  # a tick with events: the whole state, the events recorded
            new = current.copy()
            new[:10] = head[:10]
            _record(new, events, tripped)
            vector.SetFromVector(new)
        else:  # every tick: only the first ten entries change (the rest is pre-initialized)
            for k in range(10):
                vector.SetAtIndex(k, head[k])
        return EventStatus.Succeeded()


def _record(state: np.ndarray, events, tripped: bool) -> None:
    """Counts, the first event of each cause, and the latch, into ``state``."""
    times = state[LAYOUT.first_time]
    values = state[LAYOUT.first_values].reshape(N_CAUSES, N_VALUES)
    counts = state[LAYOUT.counts]
    for event in events:
        k = safety.CAUSES.index(event.cause)
        counts[k] += 1
        if math.isnan(times[k]):
            times[k] = event.time_s
            kept = [float(v) for v in event.values[:N_VALUES]]
            values[k] = kept + [math.nan] * (N_VALUES - len(kept))
        if not tripped and event.cause in LATCHING:
            state[LAYOUT.tripped] = k
            tripped = True
    state[LAYOUT.first_time] = times
    state[LAYOUT.first_values] = values.ravel()
    state[LAYOUT.counts] = counts
