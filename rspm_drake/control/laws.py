"""The registry of the tracking laws: the four of the paper (Table III, Eqs. (36)-(56)) and
any law a user declares, found by name.

Every built-in law is tau = Ĥ a + Ĉ xdot + Ĝ (Eq. (36), :mod:`rspm_drake.control.common`)
with a law-specific commanded acceleration a::

    | law | a (task space) | module |
    |---|---|---|
    | CTC | xddot_d + Kd edot + Kp e | ctc |
    | SMC | the CTC a + gamma sat((A e + edot) / phi_b) | smc |
    | SMC + TDE | u = the SMC a; tau adds [tau(t-L) - Ĥ(x(t-L)) xddot(t-L)] | tde |
    | PC (STBC) | xddot_d + Kd edot + Kp e + delta_a (Eqs. (36)-(37), (53)-(54)) | pc |

Each law is declared once, in its module, as a :class:`~rspm_drake.control.law.ControlLaw`
(gains, named state, compiled tick, structure); this registry is the one place the rest of
the toolkit gets a law from. A law of one's own is found, without editing the toolkit, by

- an entry point in the group ``rspm_drake.laws`` (``[project.entry-points."rspm_drake.laws"]
  my_law = "my_package.laws:MY_LAW"`` in the package's pyproject.toml; the entry point's
  name is the law's kind), or
- a reference ``package.module:NAME`` in a scenario or campaign file (``kind:`` of a
  controller), or :func:`register_law` from Python.

Every tick has the signature ``law(model, gains, x, xdot, desired, state, period_s)
-> (tau, new_state)``; every acceleration and adaptation rate
``(gains, x, xdot, desired, state) -> (3,)``.

The names of the law modules are re-exported here, so ``rspm_drake.control.laws`` is the
package's front door.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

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
from rspm_drake.control.ctc import CTC, CTC_STATE, CtcGains, ctc_acceleration, ctc_law
from rspm_drake.control.feedback import LinearFeedback, feedback_by_differences
from rspm_drake.control.law import ControlLaw
from rspm_drake.control.pc import (
    PC,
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
    pc_initial_state,
    pc_law,
    solve_backstepping_lyapunov,
    unit_direction,
)
from rspm_drake.control.smc import (
    SMC,
    SMC_STATE,
    SmcGains,
    outside_boundary_layer,
    smc_acceleration,
    smc_law,
)
from rspm_drake.control.state import StateLayout
from rspm_drake.control.tde import (
    SMC_TDE,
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
    "ENTRY_POINT_GROUP",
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
    "register_law",
    "registered_laws",
    "saturation",
    "smc_acceleration",
    "smc_law",
    "smc_tde_law",
    "solve_backstepping_lyapunov",
    "tde_initial_state",
    "tracking_errors",
    "unit_direction",
]

ENTRY_POINT_GROUP = "rspm_drake.laws"

# the registry: the built-in laws, then those registered or found (entry points, references)
LAWS: dict[str, ControlLaw] = {law.kind: law for law in (CTC, SMC, SMC_TDE, PC)}
# the built-in laws' kinds, in the paper's order
CONTROLLER_KINDS = tuple(LAWS)
_entry_points_loaded = False


def register_law(law: ControlLaw) -> ControlLaw:
    """Add ``law`` to the registry under its kind (again: no change) and return it.

    Raises
    ------
    ParameterError
        ``law`` is not a ControlLaw, or another law is registered under its kind.
    """
    if not isinstance(law, ControlLaw):
        raise ParameterError(f"{law!r} is a {type(law).__name__}; expected a ControlLaw")
    known = LAWS.get(law.kind)
    if known is not None and known is not law:
        raise ParameterError(f"law kind {law.kind!r} is already registered ({known.title})")
    LAWS[law.kind] = law
    return law


def _load_entry_points() -> None:
    """Register the laws of the ``rspm_drake.laws`` entry points, once."""
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for point in entry_points(group=ENTRY_POINT_GROUP):
        try:
            law = point.load()
        except Exception as e:  # a broken plug-in must name itself, not break the toolkit
            raise ParameterError(
                f"entry point {point.name!r} = {point.value!r} ({ENTRY_POINT_GROUP}) does not "
                f"load: {type(e).__name__}: {e}"
            ) from e
        if not isinstance(law, ControlLaw) or law.kind != point.name:
            raise ParameterError(
                f"entry point {point.name!r} = {point.value!r} ({ENTRY_POINT_GROUP}) is not a "
                f"ControlLaw of kind {point.name!r}"
            )
        register_law(law)


def _law_by_reference(reference: str) -> ControlLaw:
    """The ControlLaw ``package.module:NAME``, imported and registered."""
    module_name, _, name = reference.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise ParameterError(
            f"controller kind = {reference!r}: module {module_name!r} cannot be imported ({e})"
        ) from e
    law = getattr(module, name, None)
    if not isinstance(law, ControlLaw):
        found = "nothing" if law is None else f"a {type(law).__name__}"
        raise ParameterError(
            f"controller kind = {reference!r}: {module_name}.{name} is {found}; expected a "
            "ControlLaw"
        )
    return register_law(law)


def registered_laws() -> dict[str, ControlLaw]:
    """Every registered law by kind: the built-in ones, those of the entry points and those
    registered or referenced so far."""
    _load_entry_points()
    return dict(LAWS)


def get_law(kind: str) -> ControlLaw:
    """The law ``kind``: a registered kind ("pc", an entry point's name) or a reference
    ``package.module:NAME`` to a ControlLaw.

    Raises
    ------
    ParameterError
        ``kind`` names no law (the message lists the registered ones).
    """
    if not isinstance(kind, str):
        raise ParameterError(f"controller kind = {kind!r} is not valid; expected a string")
    if ":" in kind:
        return _law_by_reference(kind)
    law = LAWS.get(kind)
    if law is None:
        _load_entry_points()
        law = LAWS.get(kind)
    if law is None:
        raise ParameterError(
            f"controller kind = {kind!r} is not valid; expected one of {list(LAWS)} or a "
            "reference package.module:NAME to a ControlLaw"
        )
    return law
