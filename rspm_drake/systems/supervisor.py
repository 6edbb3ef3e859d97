"""The supervisor between the controller and the plant (a thin wrapper over
``rspm_drake.control.safety``).

Every tick it shapes the commanded torque (no non-finite value ever passes; saturation at the
peak torque; slew limiting; the RMS torque tracked), checks the measured orientation (non-finite,
stuck, a jump), the motion (ROM and operating-box approach, speed, tracking error), the
interaction torque the ankle observer estimates, the motors' measured torque and the
controller's deadline, and reacts as ``safety.REACTIONS`` says: a sensor fault or a non-finite
command latches the motors off; a limit approach, a patient event or a motor fault latches a
soft stop (its ``stop`` output tells the ``ProtocolPlayer`` to freeze the protocol and bring
the MP to rest); a lost motor latches a hold (a soft stop, the lost motor's command zeroed).

Its state (the last applied torque, the running mean square, the sensor's last reading, the
latches, the counters, the first event of each cause with its values and a count per cause)
is one discrete state vector in the Drake context (``LAYOUT``), so a Simulator reset re-runs
identically.

Timing: the ticks coincide with the controller's (``declare_sampling``'s times). Drake
updates simultaneous discrete states from the values before the update, so at tick k the
supervisor stores the torque it applied over tick k - 1, shape(c_(k-1), a_(k-2)), and checks
the readings of tick k; its output over tick k is shape(c_k, a_(k-1)), computed from the
controller's new command at once (no added delay).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from rspm_drake.control import safety
from rspm_drake.errors import positive_number
from rspm_drake.model.limits import PatientProfile, RobotLimits
from rspm_drake.systems.controllers import DEFAULT_PERIOD_S, SAMPLE_LEAD_S

N_CAUSES = len(safety.CAUSES)
N_VALUES = 3  # values kept per cause (its first event's)
HEAD = 20  # entries before the event record


@dataclass(frozen=True)
class StateLayout:
    """Slices of the supervisor's discrete state (one flat vector, so a context holds it all
    and a Simulator reset re-runs identically)."""

    previous = slice(0, 3)  # torque applied over the last tick, N·m
    mean_square = slice(3, 6)  # running mean of τ² over the continuous window, N²·m²
    last_reading = slice(6, 9)  # the sensor's last x (NaN before the first), rad
    same = 9  # identical readings while the MP should move
    tripped = 10  # index into safety.CAUSES of the cause that turned the motors off, else -1
    stopping = 11  # index of the cause of the soft stop (or hold), else -1
    lost = 12  # the lost motor (0, 1, 2), else -1
    # per motor, ticks in a row its torque differed from the command, then ticks in a row it
    # gave next to nothing (safety.ActuatorMonitor)
    motor_counters = slice(13, 19)
    overruns = 19  # missed deadlines in a row
    first_time = slice(HEAD, HEAD + N_CAUSES)  # first time of each cause (NaN: never), s
    first_values = slice(HEAD + N_CAUSES, HEAD + N_CAUSES * (1 + N_VALUES))  # its values
    counts = slice(HEAD + N_CAUSES * (1 + N_VALUES), HEAD + N_CAUSES * (2 + N_VALUES))
    size = HEAD + N_CAUSES * (2 + N_VALUES)


LAYOUT = StateLayout()


def initial_state() -> np.ndarray:
    """The supervisor's state before the first tick."""
    state = np.zeros(LAYOUT.size)
    state[LAYOUT.last_reading] = np.nan
    state[[LAYOUT.tripped, LAYOUT.stopping, LAYOUT.lost]] = -1.0
    state[LAYOUT.first_time] = np.nan
    state[LAYOUT.first_values] = np.nan
    return state


class Supervisor(LeafSystem):
    """Torque shaping and the checks of ``rspm_drake.control.safety`` every ``period_s``; motors
    off, soft stop or hold on a latched cause.

    .. pydrake_system::

        name: Supervisor
        input_ports:
        - commanded_torque
        - measured_state
        - desired
        - interaction (optional)
        - motor_torque_measured (optional)
        - deadline_met (optional)
        output_ports:
        - torque
        - motors_on
        - stop
        - brakes

    ``commanded_torque``: the controller's (3; N·m). ``measured_state``: the measured
    (x, xdot) (6; rad, rad/s). ``desired``: (x_d, xdot_d, xddot_d) (9), whose speed tells a
    stuck sensor from a hold. ``interaction``: the estimated moment the ankle resists with (3;
    N·m, the RLPM observer's, else the torque residual's ``InteractionObserver``), its largest
    component checked against the patient's limits.
    ``motor_torque_measured``: what the motors gave over the last tick (3; N·m, the drives'
    current sensing). ``deadline_met``: 1 if the controller's last tick met its deadline, else
    0. An optional port left unconnected is not checked. ``torque``: the shaped torque for the
    plant (3; N·m). ``motors_on``: 1 while no fault has turned them off, else 0. ``stop``: 1
    once a soft stop (or a hold, or motors off) has latched, else 0. ``brakes`` (3): 1 for
    each joint whose brake must hold (every joint once the motors are off; the lost motor's
    joint in a hold), for ``MotorBrakes``.

    Parameters
    ----------
    limits : RobotLimits
        Peak, continuous and slew torque limits, joint speed, operating box.
    period_s : float
        The tick, s (the controller's).
    speed_limit_rad_s : float, optional
        The fastest the MP can move (for the jump check); default: the joint speed limit.
    thresholds : safety.SensorThresholds, optional
    patient : PatientProfile, optional
        ROM, speed and interaction limits of the motion checks; default: the shipped default
        patient.
    motion : safety.MotionThresholds, optional
    actuators : safety.ActuatorThresholds, optional
    """

    def __init__(
        self,
        limits: RobotLimits | None = None,
        period_s: float = DEFAULT_PERIOD_S,
        speed_limit_rad_s: float | None = None,
        thresholds: safety.SensorThresholds | None = None,
        patient: PatientProfile | None = None,
        motion: safety.MotionThresholds | None = None,
        actuators: safety.ActuatorThresholds | None = None,
    ):
        super().__init__()
        self.limits = limits or RobotLimits()
        self.patient = patient or PatientProfile()
        self.shaper = safety.TorqueShaper(self.limits, period_s)
        speed = self.limits.joint_speed_rad_s if speed_limit_rad_s is None else speed_limit_rad_s
        self.monitor = safety.SensorMonitor(speed, period_s, thresholds)
        self.motion = safety.MotionMonitor(self.patient, self.limits, motion)
        self.actuators = safety.ActuatorMonitor(period_s, actuators)
        self.set_name("supervisor")
        self._command = self.DeclareVectorInputPort("commanded_torque", 3)
        self._measured = self.DeclareVectorInputPort("measured_state", 6)
        self._desired = self.DeclareVectorInputPort("desired", 9)
        self._interaction = self.DeclareVectorInputPort("interaction", 3)
        self._motor_torque = self.DeclareVectorInputPort("motor_torque_measured", 3)
        self._deadline = self.DeclareVectorInputPort("deadline_met", 1)
        self._connected = None  # which optional ports are connected (known at the first tick)
        self._state_index = self.DeclareDiscreteState(initial_state())
        state_ticket = self.discrete_state_ticket(self._state_index)
        self._torque = self.DeclareVectorOutputPort(
            "torque", 3, self._calc_torque,
            prerequisites_of_calc={self._command.ticket(), state_ticket},
        )  # fmt: skip
        self._motors_on = self.DeclareVectorOutputPort(
            "motors_on", 1, self._calc_motors_on, prerequisites_of_calc={state_ticket}
        )
        self._stop = self.DeclareVectorOutputPort(
            "stop", 1, self._calc_stop, prerequisites_of_calc={state_ticket}
        )
        self._brakes = self.DeclareVectorOutputPort(
            "brakes", 3, self._calc_brakes, prerequisites_of_calc={state_ticket}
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

    def get_interaction_input_port(self):
        return self._interaction

    def get_motor_torque_measured_input_port(self):
        return self._motor_torque

    def get_deadline_met_input_port(self):
        return self._deadline

    def get_torque_output_port(self):
        return self._torque

    def get_motors_on_output_port(self):
        return self._motors_on

    def get_stop_output_port(self):
        return self._stop

    def get_brakes_output_port(self):
        return self._brakes

    def state_vector(self, root_context) -> np.ndarray:
        """The supervisor's state (``LAYOUT``) in the context of the diagram holding it."""
        own = self.GetMyContextFromRoot(root_context)
        return own.get_discrete_state(self._state_index).get_value().copy()

    def _cause_at(self, root_context, index: int) -> str:
        k = int(self.state_vector(root_context)[index])
        return safety.CAUSES[k] if k >= 0 else ""

    def tripped(self, root_context) -> str:
        """The cause that turned the motors off ("" while they are on)."""
        return self._cause_at(root_context, LAYOUT.tripped)

    def stopping(self, root_context) -> str:
        """The cause of the latched soft stop or hold ("" if none)."""
        return self._cause_at(root_context, LAYOUT.stopping)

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
        output.SetFromVector(_without(applied, int(state[LAYOUT.lost])))

    def _calc_motors_on(self, context, output) -> None:
        tripped = context.get_discrete_state(self._state_index).get_value()[LAYOUT.tripped]
        output.SetAtIndex(0, 0.0 if tripped >= 0 else 1.0)

    def _calc_stop(self, context, output) -> None:
        state = context.get_discrete_state(self._state_index).get_value()
        latched = state[LAYOUT.tripped] >= 0 or state[LAYOUT.stopping] >= 0
        output.SetAtIndex(0, 1.0 if latched else 0.0)

    def _calc_brakes(self, context, output):
        state = context.get_discrete_state(self._state_index).value()
        engaged = np.zeros(3)
        if state[LAYOUT.tripped] >= 0:
            engaged[:] = 1.0
        elif state[LAYOUT.lost] >= 0:
            engaged[int(state[LAYOUT.lost])] = 1.0
        output.SetFromVector(engaged)

    def _optional(self, context):
        if self._connected is None:
            ports = (self._interaction, self._motor_torque, self._deadline)
            self._connected = tuple(port.HasValue(context) for port in ports)
        return self._connected

    def _tick(self, context, discrete_state) -> EventStatus:
        t = context.get_time()
        current = context.get_discrete_state(self._state_index).get_value()
        head = current[:HEAD].tolist()
        tripped = head[10] >= 0
        zero = (0.0, 0.0, 0.0)
        command = zero if tripped else self._command.Eval(context)
        applied, square, events = self.shaper.apply(
            command, zero if tripped else head[0:3], head[3:6], t
        )
        applied = _without(applied, int(head[12]))
        last = None if math.isnan(head[6]) else head[6:9]
        desired = self._desired.Eval(context).tolist()
        speed = max(abs(desired[3]), abs(desired[4]), abs(desired[5]))
        measured = self._measured.Eval(context).tolist()
        fault, reading, same = self.monitor.inspect(measured[:3], last, int(head[9]), speed, t)
        if fault is not None:
            events.append(fault)
        head[0:3], head[3:6], head[9] = applied, square, same
        if reading is not None:
            head[6:9] = reading
        if not tripped and fault is None:
            has_interaction, has_motors, has_deadline = self._optional(context)
            interaction = math.nan
            if has_interaction:
                interaction = max(self._interaction.Eval(context).tolist(), key=abs)
            events += self.motion.inspect(measured[:3], measured[3:6], desired, interaction, t)
            if has_motors or has_deadline:
                motors = self._motor_torque.Eval(context).tolist() if has_motors else None
                met = self._deadline.Eval(context)[0] > 0.5 if has_deadline else True
                found, head[13:19], head[19] = self.actuators.inspect(
                    applied, motors, head[13:19], met, int(head[19]), t
                )
                events += found
        vector = discrete_state.get_mutable_vector(self._state_index)
        if events:  # a tick with events: the whole state, the events recorded
            new = current.copy()
            new[:HEAD] = head
            _record(new, events)
            vector.SetFromVector(new)
        else:  # the head only (the event record is unchanged; latches change only on events)
            vector.get_mutable_value()[:HEAD] = head
        return EventStatus.Succeeded()


def _without(torque, lost: int):
    """``torque`` with the lost motor's entry zeroed (unchanged when ``lost`` < 0)."""
    if lost < 0:
        return torque
    return tuple(0.0 if k == lost else value for k, value in enumerate(torque))


def _record(state: np.ndarray, events) -> None:
    """Counts, the first event of each cause, and the latches, into ``state``."""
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
        reaction = safety.REACTIONS[event.cause]
        if reaction == safety.MOTORS_OFF and state[LAYOUT.tripped] < 0:
            state[LAYOUT.tripped] = k
        if reaction in (safety.SOFT_STOP, safety.HOLD) and state[LAYOUT.stopping] < 0:
            state[LAYOUT.stopping] = k
        if reaction == safety.HOLD and state[LAYOUT.lost] < 0:
            state[LAYOUT.lost] = event.values[0]  # the motor
    state[LAYOUT.first_time] = times
    state[LAYOUT.first_values] = values.ravel()
    state[LAYOUT.counts] = counts


class MotorBrakes(LeafSystem):
    """The actuated joints' fail-safe holding brakes, engaged joint by joint.

    .. pydrake_system::

        name: MotorBrakes
        input_ports:
        - torque
        - engaged
        - actuated_state
        output_ports:
        - torque

    ``torque`` in (3; N·m): the motors'. ``engaged`` (3): the supervisor's ``brakes`` (1:
    engage joint i's brake). ``actuated_state``: the plant's true (Theta, Thetadot) (6; the
    brakes act on the shafts, not on a sensor's reading). ``torque`` out, per joint: the
    motor's while its brake is released; once engaged, the brake's -K (Theta_i - lock_i) -
    B Thetadot_i, lock_i the angle at the first tick that finds it engaged (a compliant model
    of a power-off holding brake: stiffness K ``stiffness_nm_per_rad``, damping B
    ``damping_nms_per_rad``). A robot whose motors turn off must not let the patient's foot
    fall. Discrete state: engaged (3), locks (3).
    """

    def __init__(
        self,
        period_s: float = DEFAULT_PERIOD_S,
        stiffness_nm_per_rad: float = 100.0,
        damping_nms_per_rad: float = 1.0,
    ):
        super().__init__()
        self.stiffness = positive_number("stiffness_nm_per_rad", stiffness_nm_per_rad, "N·m/rad")
        self.damping = positive_number("damping_nms_per_rad", damping_nms_per_rad, "N·m·s/rad")
        self.set_name("motor_brakes")
        self._torque_in = self.DeclareVectorInputPort("torque", 3)
        self._engaged = self.DeclareVectorInputPort("engaged", 3)
        self._actuated = self.DeclareVectorInputPort("actuated_state", 6)
        self._index = self.DeclareDiscreteState(np.zeros(6))
        self._torque_out = self.DeclareVectorOutputPort("torque", 3, self._calc)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, period_s - SAMPLE_LEAD_S, self._tick)

    def get_torque_input_port(self):
        return self._torque_in

    def get_engaged_input_port(self):
        return self._engaged

    def get_actuated_state_input_port(self):
        return self._actuated

    def get_torque_output_port(self):
        return self._torque_out

    def _calc(self, context, output):
        engaged = self._engaged.Eval(context)
        torque = self._torque_in.Eval(context)
        if not engaged.any():
            output.SetFromVector(torque)
            return
        state = context.get_discrete_state(self._index).value()
        actuated = self._actuated.Eval(context)
        brake = -self.damping * actuated[3:] - self.stiffness * state[:3] * (
            actuated[:3] - state[3:]
        )
        output.SetFromVector(np.where(engaged > 0.5, brake, torque))

    def _tick(self, context, discrete_state):
        engaged = self._engaged.Eval(context) > 0.5
        state = context.get_discrete_state(self._index).value()
        new = engaged & (state[:3] < 0.5)
        if not new.any():
            return EventStatus.DidNothing()
        angles = self._actuated.Eval(context)[:3]
        locks = np.where(new, angles, state[3:])
        discrete_state.get_mutable_vector(self._index).SetFromVector(
            np.r_[np.maximum(state[:3], new), locks]
        )
        return EventStatus.Succeeded()
