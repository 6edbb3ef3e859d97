"""The tracking controllers as digital Drake systems (thin wrappers over the laws of
``rspm_drake.control.laws``).

Each controller samples its inputs every ``period_s`` (default 1 ms), evaluates its law once
and holds the torque until the next tick (zero-order hold): the torque and the law's
internal state (the PC's etâ, the TDE's previous torque, rate and orientation) are Drake
discrete state. A Simulator whose context is reset to the default state re-runs identically.

Timing. A real digital controller samples x(t_k) and applies its torque from t_k on. Drake
updates all discrete states due at one time simultaneously, from the values before the
update, so a controller ticking exactly at t_k would leave the prototype's plant step at t_k
(0.5 ms) with the previous torque: a one-step actuation delay, which destabilizes the TDE.
The ticks therefore run ``SAMPLE_LEAD_S`` (1 us) before t_k = T, 2T, ...: there a discrete
plant still holds its state at t_k (its step at t_k has not run yet), so the law sees
x(t_k) and its torque acts on [t_k, t_k+1) exactly; the first torque is computed by an
initialization event at t = 0. On a continuous plant the lead is a 1 us shift of the hold.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from rspm_drake.control.laws import ControlLaw, Desired, StateLayout, get_law
from rspm_drake.errors import ParameterError
from rspm_drake.model.params import RobotParams

DEFAULT_PERIOD_S = 1e-3
# Ticks run this long before each multiple of the period (see the module docstring).
SAMPLE_LEAD_S = 1e-6


def declare_sampling(system: LeafSystem, period_s: float, update) -> None:
    """Tick ``update`` at t = 0 (initialization) and at k T - SAMPLE_LEAD_S, k = 1, 2, ...

    Parameters
    ----------
    system : LeafSystem
        The sampled system (during its construction).
    period_s : float
        T, the sampling period, s (> SAMPLE_LEAD_S).
    update : callable
        ``update(context, discrete_state) -> EventStatus``: the discrete update of one tick.
    """
    system.DeclareInitializationDiscreteUpdateEvent(update)
    system.DeclarePeriodicDiscreteUpdateEvent(period_s, period_s - SAMPLE_LEAD_S, update)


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
    state (etâ for the PC, the TDE's history), the flat vector of the law's ``layout``
    (:meth:`internal_state_layout`), only for laws that have one.

    Parameters
    ----------
    kind : str
        A registered law ("ctc", "smc", "smc_tde", "pc", an entry point's name) or a
        reference ``package.module:NAME`` (``rspm_drake.control.laws.get_law``).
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
        if self._law.layout.size > 0:
            self._internal_index = self.DeclareDiscreteState(BasicVector(self._law.initial_state()))
            self._internal = self.DeclareStateOutputPort("internal_state", self._internal_index)
        if not self.period_s > 10 * SAMPLE_LEAD_S:
            raise ParameterError(f"control period = {period_s} s is too short; expected > 1e-5 s")
        declare_sampling(self, self.period_s, self._tick)

    @property
    def kind(self) -> str:
        """The law's key in ``LAWS``."""
        return self._law.kind

    @property
    def law(self) -> ControlLaw:
        """The law's registry entry."""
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

    def set_internal_state(self, context, value) -> None:
        """Set the law's internal state (e.g. a started TDE) in this system's context.

        Parameters
        ----------
        value : the flat vector of the law's layout, or its record (e.g. a ``TdeState``).
        """
        if self._internal_index is None:
            raise ParameterError(f"controller {self.kind!r} has no internal state")
        layout = self._law.layout
        vector = np.asarray(
            layout.pack(value) if isinstance(value, layout.record) else value, dtype=float
        )
        if vector.shape != (layout.size,):
            raise ParameterError(
                f"internal state of controller {self.kind!r} has shape {vector.shape}; "
                f"expected ({layout.size},) ({layout.record.__name__})"
            )
        context.SetDiscreteState(self._internal_index, vector)

    def internal_state_layout(self) -> StateLayout:
        """The named fields of the ``internal_state`` output (``layout.slice("x_prev")``)."""
        return self._law.layout

    def internal_state_names(self) -> tuple[str, ...]:
        """One label per slot of the ``internal_state`` output."""
        return self._law.layout.labels

    def _tick(self, context, discrete_state):
        measured = self._state.Eval(context)
        if not math.isfinite(measured.sum()):  # nothing to compute from: a NaN command, the
            # law's state kept (the supervisor turns the motors off on it)
            discrete_state.get_mutable_vector(self._tau_index).SetFromVector(np.full(3, np.nan))
            return
        desired = Desired.from_vector(self._desired.Eval(context))
        if self._internal_index is None:
            internal = np.zeros(0)
        else:
            internal = context.get_discrete_state(self._internal_index).CopyToVector()
        tau, new_internal = self._law(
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
