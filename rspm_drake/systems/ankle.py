"""LeafSystems of the ankle: the actual resistance (hysteresis), the LPM/RLPM compensator and
the interaction observer (the torque residual)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from rspm_drake.errors import ParameterError
from rspm_drake.model import ankle_kernels
from rspm_drake.model.ankle import (
    AnkleParams,
    LinearPredictiveModel,
    ObserverState,
    bouc_wen_rate,
    observer_update,
    resistance_moment,
    scalar_gain,
)
from rspm_drake.model.dynamics import dynamics_terms
from rspm_drake.model.kernels import OK
from rspm_drake.model.kinematics import raise_for_status
from rspm_drake.model.params import RobotParams
from rspm_drake.systems.controllers import declare_sampling

COMPENSATION_MODES = ("none", "lpm", "rlpm")


class AnkleResistance(LeafSystem):
    """The patient's ankle resisting the motion of the MP (scenarios.md).

    .. pydrake_system::

        name: AnkleResistance
        input_ports:
        - state
        output_ports:
        - platform_moment
        - resistance

    ``state``: the plant's true (x, xdot). ``platform_moment``: the ankle's moment on the MP,
    -F, world frame (connect to the plant's ``platform_moment``). ``resistance``: F, the
    moment the robot must supply. Continuous state: the Bouc-Wen variable z in [-1, 1].
    """

    def __init__(self, ankle: AnkleParams):
        super().__init__()
        self.ankle = ankle
        self.DeclareContinuousState(1)
        self._state = self.DeclareVectorInputPort("state", 6)
        self._moment = self.DeclareVectorOutputPort(
            "platform_moment",
            3,
            lambda context, out: out.SetFromVector(-self._resistance_of(context)),
        )
        self._resistance = self.DeclareVectorOutputPort(
            "resistance", 3, lambda context, out: out.SetFromVector(self._resistance_of(context))
        )

    def get_state_input_port(self):
        return self._state

    def get_platform_moment_output_port(self):
        return self._moment

    def get_resistance_output_port(self):
        return self._resistance

    def _resistance_of(self, context) -> np.ndarray:
        s = self._state.Eval(context)
        z = context.get_continuous_state_vector()[0]
        return resistance_moment(s[:3], s[3:], z, self.ankle)

    def DoCalcTimeDerivatives(self, context, derivatives):
        s = self._state.Eval(context)
        z = context.get_continuous_state_vector()[0]
        derivatives.get_mutable_vector()[0] = bouc_wen_rate(z, np.degrees(s[3]), self.ankle)


class ResistanceCompensator(LeafSystem):
    """Torque added to the PC's: none, the LPM (Eq. (59)) or the RLPM (Eqs. (60), (69)).

    .. pydrake_system::

        name: ResistanceCompensator
        input_ports:
        - state
        - tau_controller
        output_ports:
        - tau
        - xi
        - resistance_estimate

    ``state``: measured (x, xdot); ``tau_controller``: the controller's torque (held).
    ``tau``: the compensation torque, held between ticks (zero-order hold, period
    ``period_s``, ticking like the controllers: ``controllers.declare_sampling``).
    ``xi``: the observer's estimate xi_e of tau_e = tau_rl - tau_r.
    ``resistance_estimate``: the moment F the compensation assumes (3; N·m, world frame):
    J_a^T (tau_rl - xi_e) = F_rl - J_a^T xi_e for the RLPM (the observer's estimate of the
    actual resistance, what the supervisor checks), F_rl for the LPM, zero without one.
    Discrete state: [tau (3), xi (3), integral (3), momentum0 (3), started (1), F (3)].
    The model terms use ``model`` (the controller's, possibly perturbed, description).
    """

    def __init__(
        self,
        model: RobotParams,
        lpm: LinearPredictiveModel,
        mode: str = "rlpm",
        gain: float = 50.0,
        period_s: float = 1e-3,
    ):
        super().__init__()
        if mode not in COMPENSATION_MODES:
            raise ParameterError(
                f"compensation mode '{mode}' unknown; expected {COMPENSATION_MODES}"
            )
        if not (np.isfinite(gain) and gain > 0.0):
            raise ParameterError(f"observer gain K = {gain} is not valid; expected > 0")
        if not (np.isfinite(period_s) and period_s > 0.0):
            raise ParameterError(f"period_s = {period_s} is not valid; expected > 0")
        self.model, self.lpm, self.mode = model, lpm, mode
        self.gain = gain * np.eye(3)
        self.period_s = period_s
        self._state_in = self.DeclareVectorInputPort("state", 6)
        self._tau_in = self.DeclareVectorInputPort("tau_controller", 3)
        self._discrete = self.DeclareDiscreteState(BasicVector(np.zeros(16)))
        declare_sampling(self, period_s, self._update)
        ticket = {self.xd_ticket()}
        self._tau_out = self.DeclareVectorOutputPort(
            "tau",
            3,
            lambda c, out: out.SetFromVector(c.get_discrete_state(self._discrete).value()[:3]),
            prerequisites_of_calc=ticket,
        )
        self._xi_out = self.DeclareVectorOutputPort(
            "xi",
            3,
            lambda c, out: out.SetFromVector(c.get_discrete_state(self._discrete).value()[3:6]),
            prerequisites_of_calc=ticket,
        )
        self._estimate_out = self.DeclareVectorOutputPort(
            "resistance_estimate",
            3,
            lambda c, out: out.SetFromVector(c.get_discrete_state(self._discrete).value()[13:16]),
            prerequisites_of_calc=ticket,
        )

    def get_state_input_port(self):
        return self._state_in

    def get_tau_controller_input_port(self):
        return self._tau_in

    def get_tau_output_port(self):
        return self._tau_out

    def get_xi_output_port(self):
        return self._xi_out

    def get_resistance_estimate_output_port(self):
        return self._estimate_out

    def _update(self, context, discrete_state):
        old = context.get_discrete_state(self._discrete).CopyToVector()
        measured = self._state_in.Eval(context)
        x, xdot = measured[:3], measured[3:]
        if not np.isfinite(measured).all():  # a faulty reading: nothing new to estimate
            return
        new = np.empty(16)
        status, limb = ankle_kernels.compensator_tick(
            self.model.packed, ankle_kernels.MODES[self.mode], self.lpm.packed,
            scalar_gain(self.gain), self.period_s, np.array(x, dtype=float),
            np.array(xdot, dtype=float), np.array(self._tau_in.Eval(context), dtype=float), old,
            new,
        )  # fmt: skip
        if status != OK:
            raise_for_status(status, limb, x)
        discrete_state.get_mutable_vector(self._discrete).SetFromVector(new)


class InteractionObserver(LeafSystem):
    """The resistance the patient puts up, from the torque residual alone (no ankle model).

    .. pydrake_system::

        name: InteractionObserver
        input_ports:
        - state
        - tau_applied
        output_ports:
        - resistance_estimate

    The generalized-momentum observer of Eq. (60) (``observer_update``) on the plant's
    H xddot + C xdot + G = tau + J_a^-T m with no predicted term: its xi_e tracks the
    external torque J_a^-T m with the time constant 1/K, so the moment the robot must supply
    against is F = -m ≈ -J_a^T xi_e (model error shows up in it too). ``state``: the
    measured (x, xdot); ``tau_applied``: the motors' torque over the last tick (3; N·m).
    ``resistance_estimate``: F (3; N·m, world frame), the quantity of the RLPM
    compensator's output of that name, held between ticks. Discrete state: [integral (3),
    momentum0 (3), xi (3), started (1), F (3)].

    Parameters
    ----------
    model : RobotParams
        The controller's description of the robot.
    gain : float
        K (times I), 1/s.
    period_s : float
        The tick, s.
    """

    def __init__(self, model: RobotParams, gain: float = 50.0, period_s: float = 1e-3):
        super().__init__()
        if not (np.isfinite(gain) and gain > 0.0):
            raise ParameterError(f"observer gain K = {gain} is not valid; expected > 0")
        if not (np.isfinite(period_s) and period_s > 0.0):
            raise ParameterError(f"period_s = {period_s} is not valid; expected > 0")
        self.model, self.gain, self.period_s = model, gain * np.eye(3), period_s
        self._state_in = self.DeclareVectorInputPort("state", 6)
        self._tau_in = self.DeclareVectorInputPort("tau_applied", 3)
        self._discrete = self.DeclareDiscreteState(BasicVector(np.zeros(13)))
        declare_sampling(self, period_s, self._update)
        self._estimate_out = self.DeclareVectorOutputPort(
            "resistance_estimate",
            3,
            lambda c, out: out.SetFromVector(c.get_discrete_state(self._discrete).value()[10:13]),
            prerequisites_of_calc={self.xd_ticket()},
        )

    def get_state_input_port(self):
        return self._state_in

    def get_tau_applied_input_port(self):
        return self._tau_in

    def get_resistance_estimate_output_port(self):
        return self._estimate_out

    def _update(self, context, discrete_state):
        old = context.get_discrete_state(self._discrete).value()
        measured = self._state_in.Eval(context)
        tau = self._tau_in.Eval(context)
        if not (np.isfinite(measured).all() and np.isfinite(tau).all()):
            return  # a faulty reading: nothing new to estimate
        terms = dynamics_terms(self.model, measured[:3], measured[3:])
        integral, momentum0, xi = old[0:3], old[3:6], old[6:9]
        if not old[9]:  # first tick: no torque history yet, only the initial momentum
            momentum0 = terms.H @ measured[3:]
        else:
            observer = observer_update(
                ObserverState(integral, momentum0, xi), self.gain, self.period_s, terms, tau
            )
            integral, xi = observer.integral, observer.xi
        estimate = -np.linalg.solve(terms.moment_map, xi)
        discrete_state.get_mutable_vector(self._discrete).SetFromVector(
            np.concatenate([integral, momentum0, xi, [1.0], estimate])
        )
