"""The explicit task-space model as a continuous Drake plant (fast studies, validation)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from rspm_drake.errors import SimulationError
from rspm_drake.model import kinematics
from rspm_drake.model.dynamics import accelerations_unchecked
from rspm_drake.model.params import RobotParams


def _input_or_zero(port, context) -> np.ndarray:
    return port.Eval(context) if port.HasValue(context) else np.zeros(port.size())


class ExplicitRspmPlant(LeafSystem):
    """H xddot + C xdot + G = tau + d + J_a^-T m, integrated in x = (phi, theta, psi).

    .. pydrake_system::

        name: ExplicitRspmPlant
        input_ports:
        - tau
        - joint_disturbance
        - platform_moment
        output_ports:
        - state
        - actuated_state

    ``tau``: motor torques (N·m), required. ``joint_disturbance``: joint-space torques added
    to tau. ``platform_moment``: moment on the MP about O, world frame (N·m). These two read
    as zero when unconnected. ``state`` = (x, xdot); ``actuated_state`` = (Theta, Thetadot)
    from the IK. Continuous state: (x, xdot).

    Raises SimulationError (during a simulation) when an input is not finite.
    """

    def __init__(self, params: RobotParams, x0=None, xdot0=None):
        super().__init__()
        self.params = params
        x0 = np.zeros(3) if x0 is None else kinematics.as_vector3(x0, "x0")
        xdot0 = np.zeros(3) if xdot0 is None else kinematics.as_vector3(xdot0, "xdot0")
        kinematics.kinematic_state(params, x0)  # fail now for an unreachable start
        self.DeclareContinuousState(BasicVector(np.concatenate([x0, xdot0])), 3, 3, 0)
        self._tau = self.DeclareVectorInputPort("tau", 3)
        self._disturbance = self.DeclareVectorInputPort("joint_disturbance", 3)
        self._moment = self.DeclareVectorInputPort("platform_moment", 3)
        self._state = self.DeclareVectorOutputPort(
            "state", 6, self._calc_state, prerequisites_of_calc={self.xc_ticket()}
        )
        self._actuated = self.DeclareVectorOutputPort(
            "actuated_state", 6, self._calc_actuated, prerequisites_of_calc={self.xc_ticket()}
        )

    def get_tau_input_port(self):
        return self._tau

    def get_joint_disturbance_input_port(self):
        return self._disturbance

    def get_platform_moment_input_port(self):
        return self._moment

    def get_state_output_port(self):
        return self._state

    def get_actuated_state_output_port(self):
        return self._actuated

    def set_initial_state(self, context, x, xdot) -> None:
        """Set (x, xdot) in this system's context."""
        context.get_mutable_continuous_state_vector().SetFromVector(np.concatenate([x, xdot]))

    def _calc_state(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    def _calc_actuated(self, context, output):
        s = context.get_continuous_state_vector().CopyToVector()
        state = kinematics.kinematic_state(self.params, s[:3], s[3:], check=False)
        output.SetFromVector(np.concatenate([state.theta, state.theta_dot]))

    def DoCalcTimeDerivatives(self, context, derivatives):
        s = context.get_continuous_state_vector().CopyToVector()
        tau = np.array(self._tau.Eval(context)) + _input_or_zero(self._disturbance, context)
        moment = np.array(_input_or_zero(self._moment, context))
        # A non-finite input makes every trial step's error estimate NaN: Drake's error
        # control would shrink the step forever instead of failing.
        if not math.isfinite(tau[0] + tau[1] + tau[2] + moment[0] + moment[1] + moment[2]):
            raise SimulationError(
                f"the explicit plant's inputs are not finite at t = {context.get_time():.4f} s: "
                f"tau + joint_disturbance = {tau.tolist()} N·m, platform_moment = "
                f"{moment.tolist()} N·m"
            )
        xddot = accelerations_unchecked(self.params, s[:3].copy(), s[3:].copy(), tau, moment)
        derivatives.get_mutable_vector().SetFromVector(np.concatenate([s[3:], xddot]))
