"""The tracking controllers as digital Drake systems (thin wrappers over ``control_laws``).

Each controller samples its inputs every ``period_s`` (default 1 ms), evaluates its law once
and holds the torque until the next tick (zero-order hold): the torque and the law's
internal state (the PC's etâ, the TDE's previous torque, rate and orientation) are Drake
discrete state, updated by one periodic discrete-update event at t = 0, T, 2T, ... A
Simulator whose context is reset to the default state therefore re-runs identically.

Timing: on a continuous plant the torque computed at t_k acts from t_k on. A discrete plant
whose step falls on the tick (the prototype, 0.5 ms) reads the hold value from before the
tick for that step, as Drake updates all discrete states at one time simultaneously; there
the new torque acts from the plant's next step, a delay of one plant step.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from rspm_drake.control_laws import ControlLaw, Desired, get_law
from rspm_drake.errors import ParameterError
from rspm_drake.params import RobotParams

DEFAULT_PERIOD_S = 1e-3


class DigitalController(LeafSystem):
    """A task-space tracking law sampled every ``period_s`` with a zero-order hold.

    .. pydrake_system::

        name: DigitalController
        input_ports:
        - state
        - desired
        output_ports:
        - tau
        - internal_state

    ``state``: the measured (x, xdot) (6; rad, rad/s). ``desired``: (x_d, xdot_d, xddot_d)
    (9). ``tau``: the held motor torques (3; N·m). ``internal_state``: the law's internal
    state (etâ for the PC, the TDE's history), only for laws that have one.

    Parameters
    ----------
    kind : str
        "ctc", "smc", "smc_tde" or "pc" (``control_laws.CONTROLLER_KINDS``).
    model : RobotParams
        The controller's model (possibly ``perturbed``); the plant keeps its own.
    gains : the law's gains dataclass (``CtcGains``, ``SmcGains``, ``SmcTdeGains``,
        ``PcGains``); default: Table III / scenarios.md values.
    period_s : float
        Control period T, s (> 0).
    """

    def __init__(self, kind: str, model: RobotParams, gains=None, period_s=DEFAULT_PERIOD_S):
        super().__init__()
        self._law: ControlLaw = get_law(kind)
        if gains is None:
            gains = self._law.gains_type()
        if not isinstance(gains, self._law.gains_type):
            raise ParameterError(
                f"gains for controller {kind!r} are a {type(gains).__name__}; expected "
                f"{self._law.gains_type.__name__}"
            )
        if not (np.isfinite(period_s) and period_s > 0.0):
            raise ParameterError(f"control period = {period_s} s is not valid; expected > 0")
        self.model = model
        self.gains = gains
        self.period_s = float(period_s)
        self.set_name(f"controller_{kind}")

        self._state = self.DeclareVectorInputPort("state", 6)
        self._desired = self.DeclareVectorInputPort("desired", 9)
        self._tau_index = self.DeclareDiscreteState(3)
        self._tau = self.DeclareStateOutputPort("tau", self._tau_index)
        self._internal_index = None
        self._internal = None
        if self._law.state_size > 0:
            self._internal_index = self.DeclareDiscreteState(BasicVector(self._law.initial_state()))
            self._internal = self.DeclareStateOutputPort("internal_state", self._internal_index)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period_s, 0.0, self._tick)

    @property
    def kind(self) -> str:
        return self._law.kind

    @property
    def law(self) -> ControlLaw:
        return self._law

    def get_state_input_port(self):
        return self._state

    def get_desired_input_port(self):
        return self._desired

    def get_tau_output_port(self):
        return self._tau

    def get_internal_state_output_port(self):
        """The law's internal state, or None for stateless laws (CTC, SMC)."""
        return self._internal

    def internal_state_names(self) -> tuple[str, ...]:
        return self._law.state_names

    def _tick(self, context, discrete_state):
        measured = self._state.Eval(context)
        desired = Desired.from_vector(self._desired.Eval(context))
        if self._internal_index is None:
            internal = np.zeros(0)
        else:
            internal = context.get_discrete_state(self._internal_index).CopyToVector()
        tau, new_internal = self._law.law(
            self.model,
            self.gains,
            measured[:3],
            measured[3:],
            desired,
            internal,
            self.period_s,
        )
        discrete_state.get_mutable_vector(self._tau_index).SetFromVector(tau)
        if self._internal_index is not None:
            discrete_state.get_mutable_vector(self._internal_index).SetFromVector(new_internal)
