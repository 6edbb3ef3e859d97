"""The explicit task-space model as a continuous Drake plant (fast studies, validation)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from rspm_drake.errors import SimulationError
from rspm_drake.model import kinematics
from rspm_drake.model.dynamics import accelerations_unchecked, kinetic_energy, potential_energy
from rspm_drake.model.params import RobotParams
from rspm_drake.systems.plant import RspmPlant


def _input_or_zero(port, context) -> np.ndarray:
    return port.Eval(context) if port.HasValue(context) else np.zeros(port.size())


class ExplicitRspmPlant(RspmPlant, LeafSystem):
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
    from the IK. Continuous state: (x, xdot). An ``RspmPlant`` without optional ports; its
    own state (``assembled_state``) is (x, xdot) itself, and ``params`` is its
    ``rigid_body_params``.

    Raises SimulationError (during a simulation) when an input is not finite.
    """

    def __init__(self, params: RobotParams, x0=None, xdot0=None):
        super().__init__()
        self._hold_description(params)
        x0 = np.zeros(3) if x0 is None else kinematics.as_vector3(x0, "x0")
        xdot0 = np.zeros(3) if xdot0 is None else kinematics.as_vector3(xdot0, "xdot0")
        kinematics.kinematic_state(params, x0)  # fail now for an unreachable start
        self.DeclareContinuousState(BasicVector(np.concatenate([x0, xdot0])), 3, 3, 0)
        self._tau = self.DeclareVectorInputPort("tau", 3)
        self._disturbance = self.DeclareVectorInputPort("joint_disturbance", 3)
        self._moment = self.DeclareVectorInputPort("platform_moment", 3)
        self.DeclareVectorOutputPort(
            "state", 6, self._calc_state, prerequisites_of_calc={self.xc_ticket()}
        )
        self.DeclareVectorOutputPort(
            "actuated_state", 6, self._calc_actuated, prerequisites_of_calc={self.xc_ticket()}
        )

    def set_initial_state(self, context, x, xdot) -> None:
        """Set (x, xdot) in this system's context, unchecked: the model integrates x itself,
        so there is nothing to assemble (a study may start outside the operating box).

        Parameters
        ----------
        context : Context
            This system's own context (in a diagram,
            ``plant.GetMyMutableContextFromRoot(root)``).
        x, xdot : (3,) array
            The orientation (phi, theta, psi) (rad) and its rates (rad/s).
        """
        self._set_plant_state(context, x, xdot)

    def mechanical_energy(self, context) -> float:
        """T + V of the explicit model at the context's (x, xdot) (J; V = 0 at the world
        origin, as the other plants')."""
        s = context.get_continuous_state_vector().CopyToVector()
        return kinetic_energy(self.params, s[:3], s[3:]) + potential_energy(self.params, s[:3])

    def _assembled_plant_state(self, x, xdot):
        return x, xdot

    def _set_plant_state(self, context, x, xdot) -> None:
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
