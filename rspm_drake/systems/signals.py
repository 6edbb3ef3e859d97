"""Signal sources of the tracking experiments as thin LeafSystems: desired trajectory (and
the protocol player that stops it on the supervisor's request), measurement noise and the
joint-space disturbance (their math: ``rspm_drake.model.signals`` and ``.protocols``).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from rspm_drake.errors import ParameterError, positive_number
from rspm_drake.model.protocols import SoftStop
from rspm_drake.model.signals import DisturbanceProfile, UniformNoiseSequence
from rspm_drake.systems.controllers import SAMPLE_LEAD_S


class MeasurementNoise(LeafSystem):
    """Adds seeded uniform noise to the measured state, sampled and held every ``period_s``.

    .. pydrake_system::

        name: MeasurementNoise
        input_ports:
        - state
        output_ports:
        - measured_state

    ``state`` and ``measured_state``: (x, xdot) (6). The noise added on [k T, (k+1) T) is
    sample k of a :class:`UniformNoiseSequence`; it is a function of time only, so the system
    has no state and re-runs reproduce it.
    """

    def __init__(self, amplitude, seed: int, period_s: float):
        super().__init__()
        if not period_s > 0.0:
            raise ParameterError(f"noise period = {period_s} s is not valid; expected > 0")
        self.noise = UniformNoiseSequence(amplitude, seed)
        if self.noise.amplitude.shape != (6,):
            raise ParameterError(
                f"noise amplitude has {self.noise.amplitude.size} entries; expected 6"
            )
        self.period_s = float(period_s)
        self.set_name("measurement_noise")
        self._input = self.DeclareVectorInputPort("state", 6)
        self._output = self.DeclareVectorOutputPort("measured_state", 6, self._calc)

    def get_state_input_port(self):
        return self._input

    def get_measured_state_output_port(self):
        return self._output

    def sample_index(self, time: float) -> int:
        # Controllers tick SAMPLE_LEAD_S before k T: the margin puts that tick into sample k.
        return math.floor((time + 2.0 * SAMPLE_LEAD_S) / self.period_s)

    def _calc(self, context, output):
        noise = self.noise.sample(self.sample_index(context.get_time()))
        output.SetFromVector(self._input.Eval(context) + noise)


class JointDisturbance(LeafSystem):
    """Source of the joint-space disturbance torques of a :class:`DisturbanceProfile`.

    .. pydrake_system::

        name: JointDisturbance
        output_ports:
        - joint_disturbance

    ``joint_disturbance``: (3,) N·m, to the plant's ``joint_disturbance`` port.
    """

    def __init__(self, profile: DisturbanceProfile):
        super().__init__()
        self.profile = profile
        self.set_name("joint_disturbance")
        self._output = self.DeclareVectorOutputPort(
            "joint_disturbance",
            3,
            self._calc,
            prerequisites_of_calc={self.time_ticket()},
        )

    def get_joint_disturbance_output_port(self):
        return self._output

    def _calc(self, context, output):
        output.SetFromVector(self.profile.evaluate(context.get_time()))


# -- desired trajectory -----------------------------------------------------------------------
class DesiredTrajectorySource(LeafSystem):
    """(x_d, xdot_d, xddot_d) of a trajectory at the context time, analytic.

    .. pydrake_system::

        name: DesiredTrajectorySource
        output_ports:
        - desired

    ``desired``: (9,) = (x_d rad, xdot_d rad/s, xddot_d rad/s²). ``trajectory`` is any object
    with ``desired_vector(t) -> (9,)`` (e.g. :class:`~rspm_drake.model.trajectory.SmoothSinusoid`).
    """

    def __init__(self, trajectory):
        super().__init__()
        self.trajectory = trajectory
        self.set_name("desired_trajectory")
        self._output = self.DeclareVectorOutputPort(
            "desired", 9, self._calc, prerequisites_of_calc={self.time_ticket()}
        )

    def get_desired_output_port(self):
        return self._output

    def _calc(self, context, output):
        output.SetFromVector(self.trajectory.desired_vector(context.get_time()))


class ProtocolPlayer(LeafSystem):
    """A trajectory's (x_d, xdot_d, xddot_d) until its ``stop`` input reads 1; then the phase
    is frozen and x_d brought to rest along a :class:`~rspm_drake.model.protocols.SoftStop`
    (deceleration ``deceleration_rad_s2``), then held.

    .. pydrake_system::

        name: ProtocolPlayer
        input_ports:
        - stop
        output_ports:
        - desired

    ``stop``: the supervisor's (1: stop), read every ``period_s`` with the controllers' ticks;
    the stop starts at the first tick that reads it. ``desired``: (9,) as
    :class:`DesiredTrajectorySource`'s, continuous through the stop. Discrete state: the
    stop's start time (NaN before it), x0, v0, a0 (3 each) and duration.
    """

    def __init__(self, trajectory, period_s: float, deceleration_rad_s2: float):
        super().__init__()
        self.trajectory = trajectory
        self.deceleration = positive_number("deceleration_rad_s2", deceleration_rad_s2, "rad/s²")
        self.set_name("protocol_player")
        self._stop = self.DeclareVectorInputPort("stop", 1)
        initial = np.full(11, np.nan)
        self._index = self.DeclareDiscreteState(initial)
        self._output = self.DeclareVectorOutputPort(
            "desired", 9, self._calc,
            prerequisites_of_calc={self.time_ticket(), self.discrete_state_ticket(self._index)},
        )  # fmt: skip
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, period_s - SAMPLE_LEAD_S, self._tick)

    def get_stop_input_port(self):
        return self._stop

    def get_desired_output_port(self):
        return self._output

    def soft_stop(self, root_context) -> SoftStop | None:
        """The stop in the context of the diagram holding this player (None before one)."""
        state = self.GetMyContextFromRoot(root_context).get_discrete_state(self._index).value()
        return None if math.isnan(state[0]) else _stop_of(state)

    def _calc(self, context, output):
        state = context.get_discrete_state(self._index).value()
        t = context.get_time()
        if math.isnan(state[0]):
            output.SetFromVector(self.trajectory.desired_vector(t))
        else:
            output.SetFromVector(_stop_of(state).desired_vector(t))

    def _tick(self, context, discrete_state):
        state = context.get_discrete_state(self._index).value()
        if not math.isnan(state[0]) or not self._stop.HasValue(context):
            return EventStatus.DidNothing()
        if self._stop.Eval(context)[0] < 0.5:
            return EventStatus.DidNothing()
        t = context.get_time()
        stop = SoftStop.from_desired(t, self.trajectory.desired_vector(t), self.deceleration)
        discrete_state.get_mutable_vector(self._index).SetFromVector(
            np.concatenate([[t], stop.x0, stop.v0, stop.a0, [stop.duration_s]])
        )
        return EventStatus.Succeeded()


def _stop_of(state) -> SoftStop:
    return SoftStop(float(state[0]), state[1:4], state[4:7], state[7:10], float(state[10]))
