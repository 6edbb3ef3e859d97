"""The interface every RSPM plant implements: its ports, its assembled state, its options.

One interface, many implementations (Drake's ``System``, Pinocchio's ``BaseVisualizer``):
``ExplicitRspmPlant`` (the task-space model, continuous), ``RspmPrototype`` (the Drake
MultibodyPlant, a Diagram) and ``MujocoRspmPlant`` (MuJoCo, discrete) are each a Drake
System and an :class:`RspmPlant`, so the closed-loop builder and every study wire and start
them through the one interface below, whichever plant a scenario names.

Every plant has the input ports ``tau`` (motor torques, N·m, required),
``joint_disturbance`` (joint-space torques added to tau) and ``platform_moment`` (the moment
on the MP about O, world frame, N·m), the last two read as zero when unconnected, and the
output ports ``state`` = (x, xdot) of the MP and ``actuated_state`` = (Theta, Thetadot).
The plants of closed chains also have the optional output ports of
``OPTIONAL_OUTPUT_PORTS``: ``loop_error`` (the largest loop-closure gap, m) and
``plant_state`` (the simulator's own (q, v)). A plant declares the ones it has in its class
attribute ``optional_output_ports``; ask with ``has_loop_error_output_port()`` and
``has_plant_state_output_port()`` before taking the port.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from rspm_drake.errors import ParameterError, positive_number
from rspm_drake.model import kinematics
from rspm_drake.model.params import RobotParams, with_payload
from rspm_drake.model.tree import check_foot

__all__ = [
    "DEFAULT_LOOP_CHECK_PERIOD",
    "DEFAULT_LOOP_ERROR_LIMIT",
    "DEFAULT_TIME_STEP",
    "INPUT_PORTS",
    "OPTIONAL_OUTPUT_PORTS",
    "OUTPUT_PORTS",
    "RspmPlant",
    "check_time_step",
    "watchdog_period",
]

INPUT_PORTS = ("tau", "joint_disturbance", "platform_moment")  # every plant's inputs
OUTPUT_PORTS = ("state", "actuated_state")  # every plant's outputs
OPTIONAL_OUTPUT_PORTS = ("loop_error", "plant_state")  # the closed-chain plants' outputs

DEFAULT_TIME_STEP = 5e-4  # s (scenarios.md)
DEFAULT_LOOP_ERROR_LIMIT = 1e-3  # m
# How often the loop-closure watchdog looks (s). The gap drifts slowly; a check costs a
# Python call (~30 us), so checking every 0.5 ms step would cost ~20 % of a closed-loop run.
DEFAULT_LOOP_CHECK_PERIOD = 5e-3


def check_time_step(time_step) -> float:
    """The plant's time step (s) as a float, else ParameterError naming the valid range."""
    try:
        value = float(time_step)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"time_step = {time_step!r} is not a number of seconds") from e
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(
            f"time_step = {time_step!r} s is not valid; expected a finite value > 0 "
            "(the SAP solver needs a discrete plant)"
        )
    if value > 0.01:
        raise ParameterError(
            f"time_step = {value:g} s is too coarse for the closed chains; expected <= 0.01 s"
        )
    return value


def watchdog_period(time_step: float, loop_check_period: float | None = None) -> float:
    """How often a discrete plant checks its loop-closure gap (s).

    Parameters
    ----------
    time_step : float
        The plant's (checked) time step (s).
    loop_check_period : float, optional
        The period asked for (s, > 0); default ``DEFAULT_LOOP_CHECK_PERIOD`` or the time
        step if longer.

    Raises
    ------
    ParameterError
        ``loop_check_period`` is not a finite number > 0.
    """
    if loop_check_period is None:
        return max(time_step, DEFAULT_LOOP_CHECK_PERIOD)
    return positive_number("loop_check_period", loop_check_period, "s")


class RspmPlant:
    """The interface of an RSPM plant, a mixin of a Drake System (module docstring).

    Its ports are taken by name, through the getters below; the optional output ports
    (``optional_output_ports``, a subset of ``OPTIONAL_OUTPUT_PORTS``) only after asking.

    Attributes: ``params`` (the robot description the plant was built from), ``payload``
    (the checked foot on the MP, or None), ``rigid_body_params`` (params with the payload
    merged into the MP: the explicit model of the same rigid bodies).

    An implementation sets those with ``_hold_description`` and provides
    ``_assembled_plant_state(x, xdot)`` (its own state at a checked pose),
    ``_set_plant_state(context, q, v)`` (that state written into its context) and
    ``mechanical_energy(context)``.
    """

    optional_output_ports: ClassVar[tuple[str, ...]] = ()

    params: RobotParams
    payload: tuple | None
    rigid_body_params: RobotParams

    def _hold_description(self, params: RobotParams, payload=None) -> None:
        """Set ``params``, ``payload`` (checked; ParameterError) and ``rigid_body_params``."""
        self.params = params
        self.payload = check_foot(payload, "payload")
        self.rigid_body_params = (
            params if self.payload is None else with_payload(params, *self.payload)
        )

    # -- ports ----------------------------------------------------------------------------------
    def get_tau_input_port(self):
        return self.GetInputPort("tau")

    def get_joint_disturbance_input_port(self):
        return self.GetInputPort("joint_disturbance")

    def get_platform_moment_input_port(self):
        return self.GetInputPort("platform_moment")

    def get_state_output_port(self):
        return self.GetOutputPort("state")

    def get_actuated_state_output_port(self):
        return self.GetOutputPort("actuated_state")

    def has_loop_error_output_port(self) -> bool:
        """Whether the plant has the ``loop_error`` output (a plant of closed chains)."""
        return "loop_error" in self.optional_output_ports

    def get_loop_error_output_port(self):
        return self._optional_output_port("loop_error")

    def has_plant_state_output_port(self) -> bool:
        """Whether the plant has the ``plant_state`` output (the simulator's own (q, v))."""
        return "plant_state" in self.optional_output_ports

    def get_plant_state_output_port(self):
        return self._optional_output_port("plant_state")

    def _optional_output_port(self, name: str):
        if name not in self.optional_output_ports:
            raise LookupError(
                f"{type(self).__name__} has no {name!r} output port; expected a plant with "
                f"it (its optional output ports are {list(self.optional_output_ports)})"
            )
        return self.GetOutputPort(name)

    # -- state ----------------------------------------------------------------------------------
    def assembled_state(self, x, xdot=None, box_deg: float = kinematics.DEFAULT_BOX_DEG):
        """The plant's own state (q, v) of the mechanism assembled at (x, xdot).

        Where the plant has joints, v = S xdot with S = dq/dx (the natural orthogonal
        complement), so the loop constraints hold exactly: no transient at the start. Each
        plant's class docstring says what its (q, v) are.

        Parameters
        ----------
        x : array (3,)
            The MP's orientation (phi, theta, psi) (rad).
        xdot : array (3,), optional
            Its rates (rad/s); default zero.
        box_deg : float
            Half-width of the operating box x must lie in (deg).

        Raises
        ------
        ValueError
            NaN/inf or a wrong shape.
        WorkspaceError
            x is unreachable or outside the operating box of ``box_deg`` degrees.
        SingularityError
            x is at a serial or parallel singularity.
        """
        x = kinematics.as_vector3(x, "x")
        xdot = np.zeros(3) if xdot is None else kinematics.as_vector3(xdot, "xdot")
        kinematics.check_operating_pose(self.params, x, box_deg=box_deg)
        return self._assembled_plant_state(x, xdot)

    def set_initial_state(self, context, x, xdot) -> None:
        """Assemble the mechanism at (x, xdot) in this system's own context.

        ``context`` is the plant's context (in a diagram,
        ``plant.GetMyMutableContextFromRoot(root)``). See ``assembled_state`` for what is
        set and what is raised.

        Parameters
        ----------
        context : Context
            This system's own context.
        x, xdot : (3,) array
            The MP's orientation (phi, theta, psi) (rad) and its rates (rad/s); x in the
            default operating box.
        """
        self._set_plant_state(context, *self.assembled_state(x, xdot))

    def set_initial_actuated_state(self, context, theta, theta_dot=None) -> None:
        """Assemble the mechanism from the actuated angles Theta (rad) and rates (rad/s).

        x = forward_kinematics(Theta), xdot = J_sigma(x)^-1 Thetadot (Eq. (11)), then as
        ``set_initial_state``. Raises ConvergenceError when Theta admits no assembly in the
        working mode, and what ``set_initial_state`` raises.

        Parameters
        ----------
        context : Context
            This system's own context.
        theta : (3,) array
            The actuated angles Theta, rad.
        theta_dot : (3,) array, optional
            Their rates, rad/s; default zero.
        """
        theta = kinematics.as_vector3(theta, "theta")
        theta_dot = (
            np.zeros(3) if theta_dot is None else kinematics.as_vector3(theta_dot, "theta_dot")
        )
        x = kinematics.forward_kinematics(self.params, theta)
        xdot = np.linalg.solve(kinematics.jacobian_sigma(self.params, x), theta_dot)
        self.set_initial_state(context, x, xdot)

    def mechanical_energy(self, context) -> float:
        """Kinetic + potential energy of the plant's bodies in ``context`` (J; V = 0 at the
        world origin)."""
        raise NotImplementedError(f"{type(self).__name__} does not compute its energy")

    def _assembled_plant_state(self, x, xdot):
        raise NotImplementedError(f"{type(self).__name__} does not assemble its state")

    def _set_plant_state(self, context, q, v) -> None:
        raise NotImplementedError(f"{type(self).__name__} does not set its state")
