"""The input laws of the prototype validation as thin LeafSystems.

``GravityCompensationExcitation`` drives a plant open loop (gravity compensation plus a
given excitation) for the dynamic check; ``PdGravityController`` is the leanest digital
tracking law, for the speed check. The project's tracking controllers are in
``rspm_drake.systems.controllers``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import LeafSystem

from rspm_drake.model.dynamics import task_space_dynamics
from rspm_drake.model.params import RobotParams


class GravityCompensationExcitation(LeafSystem):
    """tau = G(x) (explicit model, Eq. (35)) + ``excitation(t)``.

    .. pydrake_system::

        name: GravityCompensationExcitation
        input_ports:
        - state
        output_ports:
        - tau

    ``state``: the plant's own (x, xdot) (6; rad, rad/s). ``tau``: the motor torques (3;
    N·m). Direct feedthrough: each plant's state is compensated continuously for the
    explicit plant and at every step for the discrete prototype.

    Parameters
    ----------
    params : RobotParams
        The model whose gravity term G is compensated.
    excitation : callable
        ``excitation(t) -> (3,)`` N·m, added to G(x) at time t (s).
    """

    def __init__(self, params: RobotParams, excitation: Callable[[float], np.ndarray]):
        super().__init__()
        self.params = params
        self.excitation = excitation
        self._state = self.DeclareVectorInputPort("state", 6)
        self._tau = self.DeclareVectorOutputPort(
            "tau",
            3,
            self._calc_tau,
            prerequisites_of_calc={
                self.time_ticket(),
                self.input_port_ticket(self._state.get_index()),
            },
        )

    def get_state_input_port(self):
        return self._state

    def get_tau_output_port(self):
        return self._tau

    def _calc_tau(self, context, output):
        state = self._state.Eval(context)
        _, _, gravity = task_space_dynamics(self.params, state[:3], state[3:])
        output.SetFromVector(gravity + self.excitation(context.get_time()))


class PdGravityController(LeafSystem):
    """A lean digital PD + gravity law: tau = G(x) + H(0) (Kp e + Kd edot + xddot_d).

    .. pydrake_system::

        name: PdGravityController
        input_ports:
        - state
        output_ports:
        - tau

    ``state``: the measured (x, xdot) (6; rad, rad/s). ``tau``: the torque held between
    ticks (3; N·m; discrete state). One system and one ``task_space_dynamics`` call (for G)
    per tick, the desired motion evaluated inside: what the prototype allows with the least
    Python per tick.

    Parameters
    ----------
    params : RobotParams
        The controller's model (G(x) and the constant inertia H(0), Eq. (35)).
    trajectory : object with ``evaluate(t) -> (x_d, xdot_d, xddot_d)``
        The desired motion (rad, rad/s, rad/s²).
    period_s : float
        Control period (s); the first tick is at t = 0.
    kp, kd : float
        Proportional (1/s²) and derivative (1/s) gains on each axis.
    """

    def __init__(self, params: RobotParams, trajectory, period_s=1e-3, kp=225.0, kd=30.0):
        super().__init__()
        self.params, self.trajectory = params, trajectory
        self._inertia = task_space_dynamics(params, np.zeros(3), np.zeros(3))[0]
        self._kp, self._kd = float(kp), float(kd)
        self._state = self.DeclareVectorInputPort("state", 6)
        self._tau_index = self.DeclareDiscreteState(3)
        self._tau = self.DeclareStateOutputPort("tau", self._tau_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._tick)

    def get_state_input_port(self):
        return self._state

    def get_tau_output_port(self):
        return self._tau

    def _tick(self, context, discrete_state):
        state = self._state.Eval(context)
        x_d, xdot_d, xddot_d = self.trajectory.evaluate(context.get_time())
        _, _, gravity = task_space_dynamics(self.params, state[:3], state[3:])
        acceleration = self._kp * (x_d - state[:3]) + self._kd * (xdot_d - state[3:]) + xddot_d
        discrete_state.get_mutable_vector(self._tau_index).SetFromVector(
            gravity + self._inertia @ acceleration
        )
