"""Fault injection in a closed loop: a thin LeafSystem over ``rspm_drake.model.faults``, put
on the sensor's, the controller's and the motors' signal paths by ``add_closed_loop``."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from rspm_drake.model import faults
from rspm_drake.systems.controllers import SAMPLE_LEAD_S


class FaultInjector(LeafSystem):
    """Applies one :class:`~rspm_drake.model.faults.Fault` (or none) to the loop's signals.

    .. pydrake_system::

        name: FaultInjector
        input_ports:
        - measured_state
        - controller_tau
        - motor_command
        output_ports:
        - measured_state
        - controller_tau
        - motor_torque
        - deadline_met
        - platform_moment

    ``measured_state`` (6): what the sensor gives, in and as read (NaN, stuck, jump).
    ``controller_tau`` (3): the controller's torque, held one tick when that tick misses its
    deadline (overrun). ``motor_command`` (3): the torque the motors are told;
    ``motor_torque`` (3): what they give (lost, spiked), to the plant and, as the drives'
    current sensing, to the supervisor. ``deadline_met`` (1): 0 over a missed tick.
    ``platform_moment`` (3): a spasm's added moment on the MP. Discrete state, updated with
    the controllers' ticks: the last reading before a stuck fault (6), the held torque (3),
    the missed flag (1), the active flag (1). The fault acts from the first tick at or after
    its time to the first tick at or after its end, so the motors' torque changes only at
    ticks (where the integrator stops anyway).
    """

    def __init__(self, fault: faults.Fault | None, period_s: float):
        super().__init__()
        self.fault, self.period_s = fault, period_s
        self.set_name("fault_injector")
        self._measured_in = self.DeclareVectorInputPort("measured_state", 6)
        self._tau_in = self.DeclareVectorInputPort("controller_tau", 3)
        self._motor_in = self.DeclareVectorInputPort("motor_command", 3)
        self._index = self.DeclareDiscreteState(np.zeros(11))
        state = self.discrete_state_ticket(self._index)
        time = self.time_ticket()
        self._measured_out = self.DeclareVectorOutputPort(
            "measured_state", 6, self._calc_measured,
            prerequisites_of_calc={self._measured_in.ticket(), state, time},
        )  # fmt: skip
        self._tau_out = self.DeclareVectorOutputPort(
            "controller_tau", 3, self._calc_tau,
            prerequisites_of_calc={self._tau_in.ticket(), state},
        )  # fmt: skip
        self._motor_out = self.DeclareVectorOutputPort(
            "motor_torque", 3, self._calc_motor,
            prerequisites_of_calc={self._motor_in.ticket(), state},
        )  # fmt: skip
        self._deadline = self.DeclareVectorOutputPort(
            "deadline_met", 1, self._calc_deadline, prerequisites_of_calc={state}
        )
        self._moment = self.DeclareVectorOutputPort(
            "platform_moment", 3, self._calc_moment, prerequisites_of_calc={time}
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, period_s - SAMPLE_LEAD_S, self._tick)

    def get_measured_state_input_port(self):
        return self._measured_in

    def get_controller_tau_input_port(self):
        return self._tau_in

    def get_motor_command_input_port(self):
        return self._motor_in

    def get_measured_state_output_port(self):
        return self._measured_out

    def get_controller_tau_output_port(self):
        return self._tau_out

    def get_motor_torque_output_port(self):
        return self._motor_out

    def get_deadline_met_output_port(self):
        return self._deadline

    def get_platform_moment_output_port(self):
        return self._moment

    def _state(self, context):
        return context.get_discrete_state(self._index).value()

    def _acting(self, state):
        return self.fault if state[10] > 0.5 else None

    def _calc_measured(self, context, output):
        state = self._state(context)
        reading = faults.sensor_reading(
            self._acting(state), self._measured_in.Eval(context), state[:6]
        )
        output.SetFromVector(reading)

    def _calc_tau(self, context, output):
        state = self._state(context)
        output.SetFromVector(state[6:9] if state[9] > 0.5 else self._tau_in.Eval(context))

    def _calc_motor(self, context, output):
        command = self._motor_in.Eval(context)
        output.SetFromVector(faults.motor_torque(self._acting(self._state(context)), command))

    def _calc_deadline(self, context, output):
        output.SetAtIndex(0, 0.0 if self._state(context)[9] > 0.5 else 1.0)

    def _calc_moment(self, context, output):
        output.SetFromVector(faults.added_moment(self.fault, context.get_time()))

    def _tick(self, context, discrete_state):
        if self.fault is None:
            return EventStatus.DidNothing()
        t = context.get_time()
        new = self._state(context).copy()
        if new[10] < 0.5:  # not acting over the tick that ends now: the reading to hold
            new[:6] = self._measured_in.Eval(context)
        missed = not faults.deadline_met(self.fault, t, self.period_s)
        if missed:  # the tick's result is lost: the last one stays on the output
            new[6:9] = self._tau_in.Eval(context)
        new[9] = 1.0 if missed else 0.0
        new[10] = 1.0 if self.fault.active(t + SAMPLE_LEAD_S) else 0.0
        discrete_state.get_mutable_vector(self._index).SetFromVector(new)
        return EventStatus.Succeeded()
