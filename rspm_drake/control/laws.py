"""The four task-space tracking laws of the paper (Table III, Eqs. (36)-(56)) and their
registry ``LAWS``, numpy only.

Every law is tau = Ĥ a + Ĉ xdot + Ĝ (Eq. (36), :mod:`rspm_drake.control.common`) with a
law-specific commanded acceleration a:

| law | a (task space) | module |
|---|---|---|
| CTC | xddot_d + Kd edot + Kp e | ``ctc`` |
| SMC | the CTC a + gamma sat((A e + edot) / phi_b) | ``smc`` |
| SMC + TDE | u = the SMC a; tau adds [tau(t-L) - Ĥ(x(t-L)) xddot(t-L)] | ``tde`` |
| PC (STBC) | xddot_d + Kd edot + Kp e + delta_a (Eqs. (36)-(37), (53)-(54)) | ``pc`` |

Each law lives once, in its module; its registry entry (:class:`ControlLaw`) is the one
place the rest of the toolkit gets it from: the tick the digital controllers run, the
commanded acceleration and the adaptation rate the analyses evaluate, the linear feedback
at zero error (derived from the acceleration, :mod:`rspm_drake.control.feedback`) and the
named layout of the internal state (:mod:`rspm_drake.control.state`).

Every tick has the signature ``law(model, gains, x, xdot, desired, state, period_s)
-> (tau, new_state)``: a pure function of the controller's model, its gains, the measured
state, the desired state, its internal state (the flat vector of its layout, empty for CTC
and SMC) and the control period. Every acceleration and adaptation rate has the signature
``(gains, x, xdot, desired, state) -> (3,)``.

The names of the law modules are re-exported here, so ``rspm_drake.control.laws`` is the
package's front door.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rspm_drake.control.common import (
    Desired,
    GainLike,
    ModelTerms,
    computed_torque,
    gain_matrix,
    model_terms,
    saturation,
    tracking_errors,
)
from rspm_drake.control.ctc import CTC_STATE, CtcGains, ctc_acceleration, ctc_feedback, ctc_law
from rspm_drake.control.feedback import LinearFeedback, feedback_by_differences
from rspm_drake.control.pc import (
    PC_STATE,
    PC_STATE_SIZE,
    PC_VARIANTS,
    BacksteppingErrors,
    PcGains,
    PcState,
    backstepping_errors,
    pc_acceleration,
    pc_adaptation,
    pc_adaptation_rate,
    pc_delta_a,
    pc_feedback,
    pc_initial_state,
    pc_law,
    solve_backstepping_lyapunov,
    unit_direction,
)
from rspm_drake.control.smc import (
    SMC_STATE,
    SmcGains,
    outside_boundary_layer,
    smc_acceleration,
    smc_feedback,
    smc_law,
)
from rspm_drake.control.state import StateLayout
from rspm_drake.control.tde import (
    TDE_STATE,
    TDE_STATE_SIZE,
    SmcTdeGains,
    TdeState,
    backward_difference,
    held_model_acceleration,
    smc_tde_law,
    tde_initial_state,
)
from rspm_drake.errors import ParameterError

__all__ = [
    "CONTROLLER_KINDS",
    "CTC_STATE",
    "LAWS",
    "PC_STATE",
    "PC_STATE_SIZE",
    "PC_VARIANTS",
    "SMC_STATE",
    "TDE_STATE",
    "TDE_STATE_SIZE",
    "BacksteppingErrors",
    "ControlLaw",
    "CtcGains",
    "Desired",
    "GainLike",
    "LinearFeedback",
    "ModelTerms",
    "PcGains",
    "PcState",
    "SmcGains",
    "SmcTdeGains",
    "StateLayout",
    "TdeState",
    "backstepping_errors",
    "backward_difference",
    "computed_torque",
    "ctc_acceleration",
    "ctc_law",
    "feedback_by_differences",
    "gain_matrix",
    "get_law",
    "held_model_acceleration",
    "model_terms",
    "outside_boundary_layer",
    "pc_acceleration",
    "pc_adaptation",
    "pc_adaptation_rate",
    "pc_delta_a",
    "pc_initial_state",
    "pc_law",
    "saturation",
    "smc_acceleration",
    "smc_law",
    "smc_tde_law",
    "solve_backstepping_lyapunov",
    "tde_initial_state",
    "tracking_errors",
    "unit_direction",
]

CONTROLLER_KINDS = ("ctc", "smc", "smc_tde", "pc")


@dataclass(frozen=True)
class ControlLaw:
    """One law: everything the controllers and the analyses need of it.

    Attributes
    ----------
    kind, title : str
        The key in ``LAWS`` ("pc") and the name in tables ("PC").
    tick : callable
        ``(model, gains, x, xdot, desired, state, period_s) -> (tau, new_state)``, what the
        digital controller runs once per period.
    acceleration : callable
        ``(gains, x, xdot, desired, state) -> a``: the commanded task-space acceleration of
        Eq. (36), rad/s² (SMC + TDE: its u, before the delayed estimate).
    acceleration_feedback : callable
        ``gains -> LinearFeedback``: K (and R) of ``acceleration`` (and ``adaptation``) at
        zero error, derived from them (:func:`feedback_by_differences`); raises
        ParameterError when the acceleration is not linear there (the literal PC).
    gains_type : type
        The law's gains dataclass.
    layout : StateLayout
        The named fields of the internal state (empty for CTC and SMC).
    adaptation : callable or None
        ``(gains, x, xdot, desired, state) -> rate`` of the adapted internal state (the PC's
        etâdot, Eq. (54)); the tick integrates it by forward Euler. None without adaptation.
    delayed_acceleration : callable or None
        ``(u, a_prev, xdot, xdot_prev, period_s) -> a``: the commanded acceleration with the
        delayed estimate when the model is held over a tick (SMC + TDE); None for the laws
        without a delayed estimate.
    """

    kind: str
    title: str
    tick: Callable[..., tuple[np.ndarray, np.ndarray]]
    acceleration: Callable[..., np.ndarray]
    acceleration_feedback: Callable[..., LinearFeedback]
    gains_type: type
    layout: StateLayout
    adaptation: Callable[..., np.ndarray] | None = None
    delayed_acceleration: Callable[..., np.ndarray] | None = None

    def __call__(self, model, gains, x, xdot, desired, state, period_s):
        """The tick (see ``tick``)."""
        return self.tick(model, gains, x, xdot, desired, state, period_s)

    def initial_state(self) -> np.ndarray:
        """The internal state before the first tick (the flat vector of ``layout``)."""
        return self.layout.initial()

    def linear_feedback(self, gains) -> LinearFeedback:
        """The loop's static linear feedback at zero error: a - xddot_d = K ξ, and for an
        adapted law cdot = R ξ (ξ = (e, edot[, c]), :mod:`rspm_drake.control.feedback`).

        Raises
        ------
        ParameterError
            The law has a delayed estimate (SMC + TDE: not a static feedback of ξ), or its
            acceleration is not linear at zero error (the literal PC).
        """
        if self.delayed_acceleration is not None:
            raise ParameterError(f"{self.title} is a delay law: no static feedback matrix")
        return self.acceleration_feedback(gains)


LAWS: dict[str, ControlLaw] = {
    "ctc": ControlLaw(
        kind="ctc",
        title="CTC",
        tick=ctc_law,
        acceleration=ctc_acceleration,
        acceleration_feedback=ctc_feedback,
        gains_type=CtcGains,
        layout=CTC_STATE,
    ),
    "smc": ControlLaw(
        kind="smc",
        title="SMC",
        tick=smc_law,
        acceleration=smc_acceleration,
        acceleration_feedback=smc_feedback,
        gains_type=SmcGains,
        layout=SMC_STATE,
    ),
    # its a is the SMC's u; the delayed estimate makes it a delay law
    "smc_tde": ControlLaw(
        kind="smc_tde",
        title="SMC + TDE",
        tick=smc_tde_law,
        acceleration=smc_acceleration,
        acceleration_feedback=smc_feedback,
        gains_type=SmcTdeGains,
        layout=TDE_STATE,
        delayed_acceleration=held_model_acceleration,
    ),
    "pc": ControlLaw(
        kind="pc",
        title="PC",
        tick=pc_law,
        acceleration=pc_acceleration,
        acceleration_feedback=pc_feedback,
        gains_type=PcGains,
        layout=PC_STATE,
        adaptation=pc_adaptation,
    ),
}


def get_law(kind: str) -> ControlLaw:
    """The registered law ``kind`` (one of ``CONTROLLER_KINDS``).

    Raises
    ------
    ParameterError
        ``kind`` is not a registered law.
    """
    try:
        return LAWS[kind]
    except KeyError:
        raise ParameterError(
            f"controller kind = {kind!r} is not valid; expected one of {list(CONTROLLER_KINDS)}"
        ) from None
