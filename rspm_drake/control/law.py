"""A tracking law, declared once: :class:`ControlLaw`.

A law is tau = Ĥ a + Ĉ xdot + Ĝ (Eq. (36)) with its own commanded acceleration a, or any
torque law with a tick of its own. Its declaration holds everything the toolkit needs of it:

- its gains (a dataclass with units and defaults) and the named fields of its internal
  state (:class:`~rspm_drake.control.state.StateLayout`);
- its tick, written once so that both the LeafSystem and the compiled batch engine run it:
  a compiled kernel (``kernel`` with ``pack_gains``, :mod:`rspm_drake.control.kernels`), or
  a plain numpy ``tick``, which the diagram engines run (slower) and the batch engine
  refuses with a message that says why;
- its structure for the analysis: the commanded acceleration (from which the static linear
  feedback at zero error is derived by differences, :mod:`rspm_drake.control.feedback`), an
  optional adapted field of its state with its rate, an optional sector nonlinearity (the
  feedback at the vertices of the sector) and an optional delayed estimate.

The analyses derive the error-dynamics families of a law from this structure alone; a law
whose structure they cannot handle is reported as "not supported" with the reason
(:meth:`ControlLaw.feedback_unsupported`).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rspm_drake.control.common import Desired
from rspm_drake.control.feedback import LinearFeedback, feedback_by_differences
from rspm_drake.control.state import NoState, StateLayout
from rspm_drake.errors import ParameterError
from rspm_drake.model import kernels as model_kernels
from rspm_drake.model.kinematics import as_vector3, raise_for_status
from rspm_drake.model.params import RobotParams

__all__ = ["STATELESS", "ControlLaw", "call_compiled", "desired_vector"]

STATELESS = StateLayout(NoState)


def desired_vector(desired: Desired) -> np.ndarray:
    """The controllers' 9-vector (x_d, xdot_d, xddot_d) of ``desired``."""
    return np.concatenate([desired.x, desired.xdot, desired.xddot]).astype(float, copy=False)


def _state_vector(state) -> np.ndarray:
    if state is None:
        return np.zeros(0)
    return np.ascontiguousarray(state, dtype=float)


@dataclass(frozen=True)
class ControlLaw:
    """One law: everything the controllers, the batch engine and the analyses need of it.

    Attributes
    ----------
    kind : str
        Its name in the registry and in scenario files ("pc"), letters, digits and _.
    title : str
        Its name in tables ("PC").
    gains_type : type
        The law's gains dataclass (frozen; every field with a default, so that
        ``gains_type()`` is the law's default tuning).
    acceleration : callable
        ``(gains, x, xdot, desired, state) -> a``: the commanded task-space acceleration of
        Eq. (36), rad/s² (a delay law: its u, before the delayed estimate).
    layout : rspm_drake.control.state.StateLayout
        The named fields of the internal state (default: none).
    kernel : numba dispatcher, optional
        The compiled tick (:data:`~rspm_drake.control.kernels.TICK_SIGNATURE`, compiled with
        :func:`~rspm_drake.control.kernels.law_tick_kernel`); needs ``pack_gains``.
    pack_gains : callable, optional
        ``gains -> (n,) float array``: the kernel's packed gains (the flat vector of the
        law's gains layout).
    tick : callable, optional
        ``(model, gains, x, xdot, desired, state, period_s) -> (tau, new_state)`` in numpy;
        None: the compiled kernel's (one of ``kernel`` and ``tick`` is required).
    adaptation : callable, optional
        ``(gains, x, xdot, desired, state) -> rate`` of the adapted field of the state (the
        PC's etâdot, Eq. (54)); None without adaptation.
    adapted_field : str
        The layout field ``adaptation`` is the rate of ("" without adaptation).
    sector_feedbacks : callable, optional
        ``gains -> list of K`` (3, 6): a - xddot_d = K ξ at the vertices of the law's sector
        nonlinearity (SMC: its sat as a gain in [0, 1/phi_b]), whose convex hull holds the
        law everywhere; None for laws without one.
    delayed_acceleration : callable, optional
        ``(u, a_prev, xdot, xdot_prev, period_s) -> a``: the commanded acceleration with the
        delayed estimate when the model is held over a tick (SMC + TDE); None for laws
        without a delayed estimate.
    feedback_step : callable
        ``gains -> step`` of the differences that derive the linear feedback: small enough
        to stay where the law is linear (default 1e-3).
    nonlinear_at_zero : callable, optional
        ``gains -> reason or ""``: why the acceleration is not linear at zero error with
        these gains (the literal PC), so that no linear feedback exists.
    cancelling_state : callable, optional
        ``(gains, nu) -> c``: the adapted state that cancels a model error ν (rad/s²) at zero
        error, where a linearization freezes it; default :meth:`equilibrium_state`'s
        K_c c = ν from the linear feedback.
    """

    kind: str
    title: str
    gains_type: type
    acceleration: Callable[..., np.ndarray]
    layout: StateLayout = STATELESS
    kernel: Callable | None = None
    pack_gains: Callable[..., np.ndarray] | None = None
    tick: Callable[..., tuple[np.ndarray, np.ndarray]] | None = None
    adaptation: Callable[..., np.ndarray] | None = None
    adapted_field: str = ""
    sector_feedbacks: Callable[..., list] | None = None
    delayed_acceleration: Callable[..., np.ndarray] | None = None
    feedback_step: Callable[..., float] = lambda gains: 1e-3
    nonlinear_at_zero: Callable[..., str] | None = None
    cancelling_state: Callable[..., np.ndarray] | None = None
    # the packed gains of each gains object, computed once (gains are frozen)
    _packed: weakref.WeakKeyDictionary = field(
        default_factory=weakref.WeakKeyDictionary, repr=False, compare=False
    )

    def __post_init__(self):
        if not (isinstance(self.kind, str) and self.kind.replace("_", "").isalnum()):
            raise ParameterError(
                f"law kind = {self.kind!r} is not valid; expected letters, digits and _"
            )
        if self.kernel is None and self.tick is None:
            raise ParameterError(f"law {self.kind!r} has neither a compiled kernel nor a tick")
        if self.kernel is not None and self.pack_gains is None:
            raise ParameterError(f"law {self.kind!r} has a kernel but no pack_gains")
        if (self.adaptation is None) != (not self.adapted_field):
            raise ParameterError(
                f"law {self.kind!r}: adaptation and adapted_field go together (one is missing)"
            )
        if self.adapted_field:
            self.layout.slice(self.adapted_field)  # names a field of the layout

    # -- the tick --------------------------------------------------------------------------------
    def __call__(self, model, gains, x, xdot, desired, state, period_s):
        """One tick: (tau, new internal state); see ``tick``."""
        if self.tick is not None:
            return self.tick(model, gains, x, xdot, desired, state, period_s)
        return self.compiled_tick(model, gains, x, xdot, desired, state, period_s)

    @property
    def compiled(self) -> bool:
        """Whether the law has a compiled tick (the batch engine needs one)."""
        return self.kernel is not None

    def packed_gains(self, gains) -> np.ndarray:
        """``pack_gains(gains)``, read-only, computed once per gains object."""
        packed = self._packed.get(gains)
        if packed is None:
            packed = np.array(self.pack_gains(gains), dtype=float).ravel()
            packed.setflags(write=False)
            self._packed[gains] = packed
        return packed

    def compiled_tick(self, model: RobotParams, gains, x, xdot, desired: Desired, state,
                      period_s: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """One tick of the compiled kernel: (tau, new internal state).

        Parameters
        ----------
        model : RobotParams
            The controller's model.
        gains : gains_type
            The law's gains (packed once per object by :meth:`packed_gains`).
        x, xdot : (3,) array
            Measured orientation (rad) and Euler-angle rates (rad/s).
        desired : Desired
            x_d, xdot_d, xddot_d.
        state : (n,) array or None
            The internal state, the flat vector of ``layout`` (None: empty).
        period_s : float
            Control period, s.

        Returns
        -------
        tau : (3,) array
            Motor torques, N·m.
        new_state : (n,) array
            The internal state after the tick.

        Raises
        ------
        ValueError
            NaN/inf or wrong shape of x or xdot.
        WorkspaceError
            The measured orientation is unreachable for ``model``.
        """
        x, xdot = as_vector3(x, "x"), as_vector3(xdot, "xdot")
        state = _state_vector(state)
        tau, new_state = np.empty(3), np.empty_like(state)
        status, limb = self.kernel(
            model.packed, self.packed_gains(gains), x, xdot, desired_vector(desired), state,
            float(period_s), tau, new_state,
        )  # fmt: skip
        if status != model_kernels.OK:
            raise_for_status(status, limb, x)
        return tau, new_state

    def initial_state(self) -> np.ndarray:
        """The internal state before the first tick (the flat vector of ``layout``)."""
        return self.layout.initial()

    # -- the structure for the analysis ------------------------------------------------------------
    @property
    def adapted_size(self) -> int:
        """Size of the adapted state appended to the error state ξ (0 without one)."""
        return self.layout.indices(self.adapted_field).size if self.adapted_field else 0

    def feedback_unsupported(self, gains) -> str:
        """Why the law has no static linear feedback at zero error with ``gains`` ("" if it
        has one)."""
        try:
            self.linear_feedback(gains)
        except ParameterError as e:
            return str(e)
        return ""

    def acceleration_feedback(self, gains) -> LinearFeedback:
        """K (and R) of ``acceleration`` (and ``adaptation``) at zero error, ignoring a
        delayed estimate (SMC + TDE: its u's feedback).

        Raises
        ------
        ParameterError
            The acceleration is not linear at zero error (``nonlinear_at_zero``), or the
            internal state holds more than the adapted field.
        """
        reason = self.nonlinear_at_zero(gains) if self.nonlinear_at_zero is not None else ""
        if self.adapted_field and self.adapted_size != self.layout.size:
            reason = (
                f"{self.title}'s internal state has fields beyond the adapted "
                f"{self.adapted_field!r} ({list(self.layout.names)}): the error state ξ = (e, "
                "edot, c) needs the adapted field to be the whole state"
            )
        if reason:
            raise ParameterError(reason)
        return feedback_by_differences(
            self.acceleration, gains, step=self.feedback_step(gains),
            adaptation=self.adaptation, adapted_size=self.adapted_size,
        )  # fmt: skip

    def equilibrium_state(self, gains, nu) -> np.ndarray | None:
        """The adapted state that cancels the model error ``nu`` at zero error: a - xddot_d
        = ν there, so K_c c = ν with K_c the adapted state's columns of the linear feedback
        (``cancelling_state`` if the law declares one); None without adaptation.

        Raises
        ------
        ParameterError
            The law has no linear feedback and declares no ``cancelling_state``.
        """
        if self.adaptation is None:
            return None
        if self.cancelling_state is not None:
            return np.asarray(self.cancelling_state(gains, nu), dtype=float)
        return np.linalg.solve(self.linear_feedback(gains).K[:, 6:], nu)

    def linear_feedback(self, gains) -> LinearFeedback:
        """The loop's static linear feedback at zero error: a - xddot_d = K ξ, and for an
        adapted law cdot = R ξ (ξ = (e, edot[, c]), :mod:`rspm_drake.control.feedback`).

        Raises
        ------
        ParameterError
            The law has a delayed estimate (not a static feedback of ξ), or its acceleration
            is not linear at zero error (``nonlinear_at_zero``).
        """
        if self.delayed_acceleration is not None:
            raise ParameterError(f"{self.title} is a delay law: no static feedback matrix")
        return self.acceleration_feedback(gains)


def call_compiled(kernel, packed_gains: np.ndarray, x, xdot, desired: Desired, state) -> np.ndarray:
    """``out`` of a compiled acceleration or adaptation rate
    (:func:`~rspm_drake.control.kernels.law_acceleration_kernel`) at one measured state.

    Parameters
    ----------
    kernel : numba dispatcher
        The compiled acceleration or rate, ``(g, x, xd, desired, state, out) -> None``.
    packed_gains : (n,) array
        The law's packed gains (:meth:`ControlLaw.packed_gains`).
    x, xdot : (3,) array
        Measured orientation (rad) and Euler-angle rates (rad/s).
    desired : Desired
        x_d, xdot_d, xddot_d.
    state : (n,) array or None
        The law's internal state (None: empty).

    Returns
    -------
    (3,) array
        The kernel's ``out`` (rad/s² for an acceleration).
    """
    out = np.empty(3)
    kernel(
        packed_gains, as_vector3(x, "x"), as_vector3(xdot, "xdot"), desired_vector(desired),
        _state_vector(state), out,
    )  # fmt: skip
    return out
