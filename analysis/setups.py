"""The controllers the analyses certify: the laws of ``rspm_drake.control`` with the gains,
periods and uncertainty box of the shipped scenario files, and the analysis families."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from rspm_drake.control import laws as control_laws
from rspm_drake.errors import ParameterError
from rspm_drake.simulation.scenario import (
    Scenario,
    load_scenario,
    load_scenario_file,
    paper_scenario_path,
)

BOX_SCENARIOS = ("upper_bound", "lower_bound")


# -- controllers: rspm_drake.control.laws with the gains of the shipped scenarios ---------------
# The controllers the certificates are about: those of the Table IV baseline file (every
# shipped Table IV file takes the Table III gains, the gains defaults; the tests check it).
CONTROLLER_SCENARIO = "ideal"


@dataclass(frozen=True)
class ControllerSetup:
    """One controller of a scenario: its law, gains and control period.

    Attributes
    ----------
    name : the controller's name in the scenario file (e.g. "pc_literal").
    kind : its law, a key of ``control_laws.LAWS`` ("ctc", "smc", "smc_tde", "pc").
    gains : the law's gains dataclass (``CtcGains``, ``SmcGains``, ``SmcTdeGains``,
        ``PcGains``) as the scenario loader builds it.
    period_s : the digital controller's period T, s.
    """

    name: str
    kind: str
    gains: object
    period_s: float

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> ControllerSetup:
        config = scenario.controller
        return cls(config.name, config.kind, scenario.gains(), config.period_s)

    @property
    def variant(self) -> str:
        """The gains' variant (the PC's delta_a: "proof" or "literal"); "" for laws whose
        gains have none."""
        return str(getattr(self.gains, "variant", ""))

    @property
    def title(self) -> str:
        """The controller in words: the law's title and its gains' variant, e.g. "CTC",
        "PC (proof variant)"."""
        return f"{self.law.title} ({self.variant} variant)" if self.variant else self.law.title

    @property
    def law(self) -> control_laws.ControlLaw:
        return control_laws.get_law(self.kind)


@functools.lru_cache(maxsize=16)
def paper_scenarios(file: str) -> tuple[Scenario, ...]:
    """Every run of the shipped scenario file ``file``, in the file's order."""
    return tuple(load_scenario_file(paper_scenario_path(file)))


@functools.lru_cache(maxsize=64)
def paper_scenario(file: str, controller: str | None = None) -> Scenario:
    """The run ``controller`` of the shipped scenario file ``file`` (e.g. "upper_bound");
    without ``controller`` the file's first run (for the fields every run shares)."""
    path = paper_scenario_path(file)
    if controller is None:
        return load_scenario_file(path)[0]
    return load_scenario(path, controller)


@functools.lru_cache(maxsize=1)
def paper_box() -> tuple[float, float]:
    """Half-widths of (inertia_scale, kinematic_scale) of the paper's uncertainty box, from
    the models of ``BOX_SCENARIOS`` (±30 %, ±15 %: 1.30 / 0.70 and 1.15 / 0.85).

    Raises
    ------
    ParameterError
        The two files do not describe a box centred on the nominal model.
    """
    upper, lower = (paper_scenario(file).model for file in BOX_SCENARIOS)
    half = (upper.inertia_scale - 1.0, upper.kinematic_scale - 1.0)
    other = (1.0 - lower.inertia_scale, 1.0 - lower.kinematic_scale)
    if not np.allclose(half, other, rtol=0.0, atol=1e-12) or min(half) <= 0.0:
        raise ParameterError(
            f"the models of {BOX_SCENARIOS} are not a box about the nominal model: "
            f"upper - 1 = {half}, 1 - lower = {other}; expected equal and > 0"
        )
    return float(half[0]), float(half[1])


def paper_controller(name: str, file: str = CONTROLLER_SCENARIO) -> ControllerSetup:
    """The controller ``name`` of the shipped scenario file ``file`` (Table III gains)."""
    return ControllerSetup.from_scenario(paper_scenario(file, name))


def law_feedback(setup: ControllerSetup) -> control_laws.LinearFeedback:
    """(K, R) of the setup's law at zero error: a - xddot_d = K ξ and, for the PC, the
    adaptation rate etâdot = R ξ (Eq. (54)); ξ = (e, edot) or (e, edot, etâ) for the PC.

    The registry's ``linear_feedback``, the Jacobians of the law's own commanded
    acceleration (``rspm_drake.control.feedback``); a NamedTuple, so ``K, R = ...`` works.

    Raises
    ------
    ParameterError
        SMC + TDE (a delay law) and the literal PC (nonlinear at zero error).
    """
    return setup.law.linear_feedback(setup.gains)
