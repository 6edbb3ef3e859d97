"""The analysis families, one registry: the uncertain linear error systems each controller's
structure gives, derived from its law's declaration alone (``rspm_drake.control.law``).

A controller (law + gains + period, :class:`~rspm_drake.analysis.setups.ControllerSetup`)
has these families (``error_model.error_family`` builds their matrices):

- a static linear feedback at zero error (optionally with an adapted field): NAME and
  NAME_sampled, ξdot = A(Δ) ξ + B(Δ) ν and its zero-order-hold discretization;
- a sector nonlinearity: NAME_sector (the feedback at the sector's vertices, valid
  everywhere), NAME_linear and NAME_linear_sampled (its linear region);
- a delayed estimate: NAME, the estimate's contraction ε_k = (I - Δ) ε_{k-1} (discrete);
- none of these that holds (e.g. not linear at zero error): no family; the controller is
  reported as not supported, with the reason.

NAME is the controller's name in its scenario file. The first family of a controller is its
*primary* one, the certificate valid for the law everywhere (the sector family of a sector
law), which the campaigns compare their samples with.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from rspm_drake.analysis.setups import CONTROLLER_SCENARIO, ControllerSetup, paper_scenarios
from rspm_drake.errors import ParameterError

__all__ = [
    "DELAY",
    "LINEAR",
    "LINEAR_REGION",
    "SECTOR",
    "Family",
    "UnsupportedController",
    "bounded_run",
    "controller_families",
    "families_of",
    "family_of",
    "family_title",
    "paper_families",
    "paper_unsupported",
    "rate_text",
]

# the structures of a family's error system
LINEAR, SECTOR, LINEAR_REGION, DELAY = "linear", "sector", "linear region", "delay"


def rate_text(period_s: float) -> str:
    """A control rate in words: "1 kHz", "500 Hz"."""
    rate = 1.0 / period_s
    return f"{rate / 1e3:g} kHz" if rate >= 1e3 else f"{rate:g} Hz"


@dataclass(frozen=True)
class Family:
    """One uncertain linear error system of one controller.

    Attributes
    ----------
    name : str
        Its key in reports and ``results.json`` ("smc_sector", "pc_sampled").
    setup : ControllerSetup
        The controller (law, gains, period).
    structure : str
        ``LINEAR``, ``SECTOR``, ``LINEAR_REGION`` or ``DELAY``.
    sampled : bool
        The zero-order-hold discretization at the controller's period.
    primary : bool
        The controller's certificate valid for its law everywhere (its first family).
    """

    name: str
    setup: ControllerSetup
    structure: str
    sampled: bool = False
    primary: bool = False

    @property
    def base(self) -> str:
        """The name without "_sampled"."""
        return self.name.removesuffix("_sampled")

    @property
    def controller(self) -> str:
        """The controller's name in its scenario file."""
        return self.setup.name

    @property
    def time(self) -> str:
        """ "continuous" (ξdot = A ξ + B ν) or "discrete" (ξ⁺ = A ξ + B ν)."""
        return "discrete" if self.sampled or self.structure == DELAY else "continuous"

    @property
    def adapted_size(self) -> int:
        """Size of the law's adapted state in ξ (0 without adaptation)."""
        return self.setup.law.adapted_size

    @property
    def along_trajectory(self) -> bool:
        """Whether the error system is linear along a trajectory (continuous, no sector)."""
        return not self.sampled and self.structure in (LINEAR, LINEAR_REGION)

    @property
    def title(self) -> str:
        """The family in words, e.g. "SMC (sat as a sector)", "PC (proof variant) at 1 kHz"."""
        law = self.setup.title
        words = {
            LINEAR: law,
            SECTOR: f"{law} (sat as a sector)",
            LINEAR_REGION: f"{law} (boundary-layer linear region)",
            DELAY: f"{law} (delay-estimate contraction, I - Δ)",
        }[self.structure]
        return f"{words}, {rate_text(self.setup.period_s)} sampled-data" if self.sampled else words


@dataclass(frozen=True)
class UnsupportedController:
    """A controller whose structure no family covers, with the reason."""

    setup: ControllerSetup
    reason: str


def controller_families(setup: ControllerSetup) -> tuple[Family, ...] | UnsupportedController:
    """The families of ``setup`` (module docstring), or why it has none."""
    law, name = setup.law, setup.name
    if law.delayed_acceleration is not None:
        return (Family(name, setup, DELAY, primary=True),)
    if law.sector_feedbacks is not None:
        try:
            law.linear_feedback(setup.gains)
        except ParameterError as e:
            return UnsupportedController(setup, str(e))
        return (
            Family(f"{name}_sector", setup, SECTOR, primary=True),
            Family(f"{name}_linear", setup, LINEAR_REGION),
            Family(f"{name}_linear_sampled", setup, LINEAR_REGION, sampled=True),
        )
    reason = law.feedback_unsupported(setup.gains)
    if reason:
        return UnsupportedController(setup, reason)
    return (
        Family(name, setup, LINEAR, primary=True),
        Family(f"{name}_sampled", setup, LINEAR, sampled=True),
    )


def _registry(setups: tuple[ControllerSetup, ...]):
    families, unsupported = [], []
    for setup in setups:
        found = controller_families(setup)
        if isinstance(found, UnsupportedController):
            unsupported.append(found)
        else:
            families.extend(found)
    # the continuous families first, then the sampled ones, each in the controllers' order
    ordered = [f for f in families if not f.sampled] + [f for f in families if f.sampled]
    return {f.name: f for f in ordered}, tuple(unsupported)


def families_of(setups) -> tuple[dict[str, Family], tuple[UnsupportedController, ...]]:
    """The registry of the controllers ``setups``: families by name (the continuous ones
    first, then the sampled ones, each in the controllers' order) and the controllers no
    family covers.

    Raises
    ------
    ParameterError
        Two families of the same name (two controllers of one name).
    """
    setups = tuple(setups)
    names = [s.name for s in setups]
    if len(set(names)) != len(names):
        raise ParameterError(f"controller names {names} are not unique")
    return _registry(setups)


@functools.lru_cache(maxsize=1)
def _paper() -> tuple[dict[str, Family], tuple[UnsupportedController, ...]]:
    return families_of(
        ControllerSetup.from_scenario(run) for run in paper_scenarios(CONTROLLER_SCENARIO)
    )


def paper_families() -> dict[str, Family]:
    """The families of the controllers of the shipped Table IV baseline file (Table III
    gains), by name."""
    return dict(_paper()[0])


def paper_unsupported() -> tuple[UnsupportedController, ...]:
    """The controllers of that file no family covers (the literal PC), with the reason."""
    return _paper()[1]


def family_of(family: str | Family, setup: ControllerSetup | None = None) -> Family:
    """The family ``family``: itself if a Family; else by name among the families of
    ``setup`` (default: :func:`paper_families`).

    Raises
    ------
    ParameterError
        No such family (the message lists the valid ones).
    """
    if isinstance(family, Family):
        return family
    if setup is None:
        known = paper_families()
    else:
        found = controller_families(setup)
        if isinstance(found, UnsupportedController):
            raise ParameterError(f"controller {setup.name!r} has no family: {found.reason}")
        known = {f.name: f for f in found}
        # a paper family name ("ctc_sampled") with another setup of that controller's law
        paper = paper_families().get(family)
        if family not in known and paper is not None and paper.setup.kind == setup.kind:
            return Family(family, setup, paper.structure, paper.sampled, paper.primary)
    if family not in known:
        raise ParameterError(f"family = {family!r} is not valid; expected one of {list(known)}")
    return known[family]


def family_title(name: str) -> str:
    """The title of the paper family ``name`` (the name itself for any other)."""
    found = paper_families().get(name)
    return name if found is None else found.title


def bounded_run(name: str) -> str:
    """The controller whose full run the bound of the paper family ``name`` is compared with
    (a continuous family linear along the trajectory or a sector one; "" for the others)."""
    found = paper_families().get(name)
    if found is None or found.sampled or found.structure == DELAY:
        return ""
    return found.controller
