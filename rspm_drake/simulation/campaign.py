"""Monte Carlo campaign specifications: a strict YAML campaign file, its factors, its design,
per-sample seeds, and the concrete :class:`~rspm_drake.simulation.scenario.Scenario` of one
sample. Nothing here runs a simulation.

A campaign file (``rspm_drake/campaigns/*.yaml``) names a base scenario file and some of its
controllers, the factors that vary (each a named parameter of ``FACTORS`` with a range or a
set of values, in relative or absolute units), a design that places the samples (Sobol or
Latin hypercube from ``scipy.stats.qmc``, the full grid, the box's vertices, or independent
uniform draws) and the campaign's seed. Sample ``i`` run with controller ``c`` is the base
file's run ``c`` with the factors at row ``i`` of :meth:`CampaignSpec.samples`, and with its
own seed ``sample_seeds(spec)[i]`` (the measurement noise): a function of the campaign seed
and ``i`` only, so a sample's result does not depend on how the samples are chunked or on the
number of workers. Every controller of a sample sees the same noise.

Units. A *relative* factor multiplies the base scenario's value: its range and values are
multipliers ([0.85, 1.15] is ±15 %). An *absolute* factor replaces the value: its range and
values are in the unit of ``FACTORS[name].unit``. :meth:`CampaignSpec.samples` gives the
resulting values, always in that unit.

Every key is checked before anything runs, as in the scenario files: unknown or missing keys,
wrong types, an unknown factor or controller, an empty or inverted range, a value outside a
parameter's physical range, a range that takes the controller's model out of the workspace or
to a singularity at home (x = 0), zero samples, or a Sobol count that is not a power of two
raise :class:`~rspm_drake.errors.CampaignError` naming the file, the field (e.g.
``factors[2] (alpha1).range``) and what is expected.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.stats import qmc

from rspm_drake.errors import (
    CampaignError,
    ParameterError,
    ScenarioError,
    SingularityError,
    WorkspaceError,
)
from rspm_drake.io import read_yaml_document
from rspm_drake.model.kinematics import check_operating_pose
from rspm_drake.model.params import KINEMATIC_SCALES, RobotParams, com_distance, uniform_scale
from rspm_drake.model.uncertainty import UNCERTAINTY_DIR, load_uncertainty
from rspm_drake.schema import Checks, rule
from rspm_drake.simulation.scenario import (
    PAPER_SCENARIOS,
    TABLE_V_SCENARIOS,
    NoiseConfig,
    Scenario,
    load_scenario_file,
    paper_scenario_path,
)

__all__ = [
    "CAMPAIGN_DIR",
    "DESIGN_KINDS",
    "FACTORS",
    "FACTOR_UNITS",
    "SHIPPED_CAMPAIGNS",
    "CampaignSpec",
    "Design",
    "Factor",
    "FactorInfo",
    "campaign_from_dict",
    "load_campaign",
    "sample_scenario",
    "sample_seeds",
    "shipped_campaign_path",
]

CAMPAIGN_DIR = Path(__file__).parents[1] / "campaigns"
SHIPPED_CAMPAIGNS = ("table_iv_box", "table_v_population", "disturbance_sweep")
DESIGN_KINDS = ("sobol", "latin_hypercube", "grid", "vertices", "random")
FACTOR_UNITS = ("relative", "absolute")
# The measurement noise of the paper (scenarios.md): ``noise: true`` on a base without noise.
PAPER_NOISE_PERCENT = 0.01
# Bumped when the meaning of a campaign file changes, so that content keys change with it.
CAMPAIGN_FORMAT = 1
MAX_SEED = 2**63 - 1
_check = Checks(CampaignError)


# -- the factors ------------------------------------------------------------------------
@dataclass(frozen=True)
class FactorInfo:
    """What a factor varies, and the unit and valid range of its values.

    Attributes
    ----------
    name : str
        The factor's name in a campaign file.
    target : str
        What it changes in the sample's scenario: "model" (the controller's model, through
        the model section's per-parameter scales), "ankle" (the actual ankle of the ankle
        section), "disturbance" (the disturbance section) or "seed" (the scenario's seed,
        which seeds the measurement noise).
    unit : str
        Unit of absolute values and of :meth:`CampaignSpec.samples` ("" for a seed).
    minimum, maximum : float or None
        Valid range of the value (None: unbounded on that side).
    open_range : bool
        True when the bounds themselves are excluded.
    meaning : str
        One line for tables and messages.
    """

    name: str
    target: str
    unit: str
    minimum: float | None
    maximum: float | None
    open_range: bool
    meaning: str

    def valid_range(self) -> str:
        """The valid range as text, e.g. "> 0 kg" or "in (0, 180) deg"."""
        unit = f" {self.unit}" if self.unit else ""
        if self.minimum is None and self.maximum is None:
            return "a finite value"
        if self.maximum is None:
            return f"{'>' if self.open_range else '>='} {self.minimum:g}{unit}"
        left, right = ("(", ")") if self.open_range else ("[", "]")
        return f"in {left}{self.minimum:g}, {self.maximum:g}{right}{unit}"

    def accepts(self, value: float) -> bool:
        """Whether ``value`` (in ``unit``) is inside the valid range."""
        if not math.isfinite(value):
            return False
        if self.minimum is not None and (
            value <= self.minimum if self.open_range else value < self.minimum
        ):
            return False
        return self.maximum is None or (
            value < self.maximum if self.open_range else value <= self.maximum
        )


def _body(name: str) -> FactorInfo:
    return FactorInfo(
        f"{name}_inertia",
        "model",
        "kg",
        0.0,
        None,
        True,
        f"the {name} bodies' mass and rotational inertia together in the controller's model "
        "(the value is the mass; the inertia follows in proportion)",
    )


def _com(name: str, what: str) -> FactorInfo:
    meaning = f"{what}'s centre-of-mass distance from O in the controller's model"
    return FactorInfo(f"{name}_com", "model", "m", 0.0, None, True, meaning)


def _angle(name: str, maximum: float, meaning: str) -> FactorInfo:
    return FactorInfo(name, "model", "deg", 0.0, maximum, True, meaning)


def _ankle(name: str, unit: str, meaning: str, minimum=0.0, open_range=False) -> FactorInfo:
    return FactorInfo(name, "ankle", unit, minimum, None, open_range, meaning)


FACTORS: dict[str, FactorInfo] = {
    info.name: info
    for info in (
        _body("proximal"),
        _body("distal"),
        _body("platform"),
        _angle("alpha1", 180.0, "arc angle of the proximal links in the controller's model"),
        _angle("alpha2", 180.0, "arc angle of the distal links in the controller's model"),
        _angle("gamma", 180.0, "base normal to actuated axes angle in the controller's model"),
        _angle("eta_2", 360.0, "placement angle of limb 2 (Eq. (1)) in the controller's model"),
        _angle("eta_3", 360.0, "placement angle of limb 3 (Eq. (1)) in the controller's model"),
        _com("proximal", "the proximal links"),
        _com("distal", "the distal links"),
        _com("platform", "the MP"),
        _ankle("f0_nm", "N·m", "F0*, the actual ankle's resistance at theta_a = 0", None),
        _ankle("k_dorsi_nm_per_deg", "N·m/deg", "Kdf*, the actual ankle's dorsiflexion stiffness"),
        _ankle("k_plantar_nm_per_deg", "N·m/deg", "Kpf*, the actual ankle's plantar stiffness"),
        _ankle("hysteresis_nm", "N·m", "k_h, the actual ankle's Bouc-Wen hysteresis"),
        _ankle("yield_angle_deg", "deg", "theta_y, the Bouc-Wen yield angle", open_range=True),
        _ankle("foot_mass_kg", "kg", "the foot's mass on the MP (plant only; same box and com)"),
        FactorInfo(
            "disturbance_amplitude",
            "disturbance",
            "N·m",
            0.0,
            None,
            False,
            "the disturbance pulses' peak; the sine's amplitude follows in proportion",
        ),
        FactorInfo(
            "noise_seed",
            "seed",
            "",
            0.0,
            float(MAX_SEED),
            False,
            "the scenario's seed (the measurement noise), in place of the sample's own",
        ),
    )
}


@dataclass(frozen=True)
class Factor:
    """One factor of a campaign: a parameter of ``FACTORS``, a range or a set, and its units.

    Attributes
    ----------
    name : str
        A key of ``FACTORS``.
    kind : str
        "range" (``low`` < ``high``; the design places values in between) or "set" (the
        design picks among ``values``).
    units : str
        "relative" (multipliers of the base scenario's value) or "absolute" (values in
        ``FACTORS[name].unit``, replacing the base value).
    low, high : float or None
        The range, in ``units`` (range only).
    values : tuple of float
        The set, in ``units`` (set only).
    levels : int or None
        Grid design only: points across the range, ends included.
    """

    name: str = rule(choices=tuple(FACTORS), what="a factor")
    kind: str
    units: str = rule(choices=FACTOR_UNITS, what="a unit")
    low: float | None = None
    high: float | None = None
    values: tuple[float, ...] = ()
    levels: int | None = rule(None, ge=2)

    @property
    def info(self) -> FactorInfo:
        """The parameter it varies (``FACTORS[name]``)."""
        return FACTORS[self.name]

    def extremes(self) -> tuple[float, float]:
        """The smallest and largest value the factor takes, in its ``units``."""
        if self.kind == "range":
            return self.low, self.high
        return min(self.values), max(self.values)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Values (in ``units``) at positions ``u`` in [0, 1]: along the range, or the set's
        value number floor(u · len(values))."""
        u = np.asarray(u, dtype=float)
        if self.kind == "range":
            # low (1 - u) + high u gives the ends exactly at u = 0 and 1.
            return np.clip(self.low * (1.0 - u) + self.high * u, self.low, self.high)
        index = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
        return np.asarray(self.values, dtype=float)[index]

    def unit_points(self, design_kind: str) -> np.ndarray:
        """Positions in [0, 1] of the grid's levels or of the box's two ends (a set: the
        middle of each value's interval, one per value)."""
        if self.kind == "set":
            return (np.arange(len(self.values)) + 0.5) / len(self.values)
        if design_kind == "grid":
            return np.linspace(0.0, 1.0, self.levels)
        return np.array([0.0, 1.0])

    def to_dict(self) -> dict:
        """The factor as a campaign-file mapping."""
        out = {"name": self.name, "units": self.units}
        if self.kind == "range":
            out["range"] = [self.low, self.high]
        else:
            out["values"] = list(self.values)
        if self.levels is not None:
            out["levels"] = self.levels
        return out


@dataclass(frozen=True)
class Design:
    """Where the samples are placed in the factors' box.

    Attributes
    ----------
    kind : str
        "sobol" (scrambled Sobol, ``scipy.stats.qmc.Sobol``; 2^m samples), "latin_hypercube"
        (``scipy.stats.qmc.LatinHypercube``), "grid" (every combination of each range's
        ``levels`` and each set's values), "vertices" (every combination of each range's two
        ends and each set's values) or "random" (independent uniform draws).
    samples : int
        The sample count (grid and vertices: the number of combinations).
    scramble : bool
        Sobol: Owen scrambling; Latin hypercube: random positions inside the cells (False:
        the cells' centres).
    seed : int or None
        Seeds the scrambling and the draws; None: the campaign's seed.
    """

    kind: str = rule(choices=DESIGN_KINDS, what="a design")
    samples: int = rule(ge=1)
    scramble: bool = rule(True)
    seed: int | None = rule(None, ge=0)

    def to_dict(self) -> dict:
        """The design as a campaign-file mapping."""
        return dataclasses.asdict(self)


# -- the campaign ------------------------------------------------------------------------
@dataclass(frozen=True)
class CampaignSpec:
    """A loaded campaign file: what varies, where the samples are, and the runs' base.

    Attributes
    ----------
    name : str
        Names the campaign and its samples' scenarios (letters, digits and _).
    description : str
        Free text.
    base_file : Path
        The base scenario file.
    base_runs : tuple of Scenario
        The base file's runs of ``controllers``, in that order, as loaded.
    controllers : tuple of str
        Names of the base file's controllers to run every sample with.
    factors : tuple of Factor
        What varies, in the order of the columns of :meth:`samples`.
    design : Design
        Where the samples are.
    seed : int
        The campaign's seed: the samples' seeds and (by default) the design's draws.
    duration_s : float or None
        Simulated time of every run, s; None: the base file's.
    noise : bool or None
        True: measurement noise on (the base's amplitude, or the paper's 0.01 % if the base
        has none); False: off; None: as in the base file.
    source : str
        Where the campaign was read from (for messages).
    """

    name: str = rule(text="name")
    description: str = rule()
    base_file: Path
    base_runs: tuple[Scenario, ...]
    controllers: tuple[str, ...]
    factors: tuple[Factor, ...]
    design: Design
    seed: int = rule(ge=0)
    duration_s: float | None = None  # > 0 s (checked in campaign_from_dict)
    noise: bool | None = rule(None)
    source: str = "campaign"

    @property
    def sample_count(self) -> int:
        """N, the number of samples (each run once per controller)."""
        return self.design.samples

    @property
    def factor_names(self) -> tuple[str, ...]:
        """The factors' names, in the order of the columns of :meth:`samples`."""
        return tuple(f.name for f in self.factors)

    @property
    def design_seed(self) -> int | None:
        """The seed of the design's draws and scrambling (None for grid and vertices)."""
        if self.design.kind in ("grid", "vertices"):
            return None
        return self.seed if self.design.seed is None else self.design.seed

    def base_scenario(self, controller: str) -> Scenario:
        """The base run of ``controller`` with the campaign's duration and noise overrides.

        Raises
        ------
        CampaignError
            ``controller`` is not one of the campaign's.
        """
        if controller not in self.controllers:
            _check.fail(
                f"{self.source}: controller",
                f"{controller!r} is not a controller of this campaign; "
                f"expected one of {list(self.controllers)}",
            )
        run = self.base_runs[self.controllers.index(controller)]
        if self.duration_s is not None:
            run = run.replace(duration_s=self.duration_s)
        if self.noise is False:
            run = run.replace(noise=NoiseConfig(0.0))
        elif self.noise and run.noise.percent_of_peak == 0.0:
            run = run.replace(noise=NoiseConfig(PAPER_NOISE_PERCENT))
        return run

    @cached_property
    def _unit(self) -> np.ndarray:
        return _design_points(self)

    @cached_property
    def _draws(self) -> np.ndarray:
        columns = [f.from_unit(self._unit[:, j]) for j, f in enumerate(self.factors)]
        return _read_only(np.column_stack(columns))

    @cached_property
    def _robot(self) -> RobotParams:
        return self.base_runs[0].robot()

    @cached_property
    def _values(self) -> np.ndarray:
        base = self.base_scenario(self.controllers[0])
        columns = []
        for j, factor in enumerate(self.factors):
            draws = self._draws[:, j]
            if factor.units == "relative":
                draws = draws * _base_value(factor.name, base, self._robot)
            columns.append(draws)
        return _read_only(np.column_stack(columns))

    def unit_samples(self) -> np.ndarray:
        """The design's points in the unit cube, (N, n_factors), read-only.

        Column j is the position along factor j's range (a set: u in [k, k + 1) / len(values)
        picks value k). Sobol and Latin hypercube points are balanced here: each column has
        one point in each of N equal intervals of [0, 1].
        """
        return self._unit

    def samples(self) -> np.ndarray:
        """The factors' values of every sample, (N, n_factors), in ``FACTORS[name].unit``.

        A relative factor's value is its multiplier times the base scenario's value; an
        absolute one's is the drawn value itself. Read-only.
        """
        return self._values

    def to_dict(self) -> dict:
        """The campaign's canonical mapping, the content of :meth:`content_key`.

        What the runs depend on: the base runs as they will run (the duration and noise
        overrides applied, without their description), sorted by controller, the robot, the
        factors in column order, the design and the seed.
        """
        base = []
        for controller in sorted(self.controllers):
            data = self.base_scenario(controller).to_dict()
            data.pop("description")
            base.append(data)
        return {
            "format": CAMPAIGN_FORMAT,
            "name": self.name,
            "base": base,
            "robot": self._robot.to_dict(),
            "seed": self.seed,
            "design": dataclasses.replace(self.design, seed=self.design_seed).to_dict(),
            "factors": [f.to_dict() for f in self.factors],
        }

    def content_key(self) -> str:
        """sha256 (hex) of :meth:`to_dict`: equal for files that differ only in YAML
        formatting, comments, descriptions, the order of the controllers or the base file's
        location; different when a factor, the design, a seed, the set of controllers, the
        base runs (or the campaign's overrides of them) or the robot changes."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()


def sample_seeds(spec: CampaignSpec, indices=None) -> list[int]:
    """The seed of each sample, from the campaign seed (``numpy.random.SeedSequence``).

    Sample i's seed is drawn from ``SeedSequence(spec.seed).spawn(N)[i]`` (entropy
    ``spec.seed``, spawn key ``(i,)``): it depends on the campaign seed and on i only, never
    on which other samples are asked for, so chunks and workers agree.

    Parameters
    ----------
    spec : CampaignSpec
    indices : sequence of int, optional
        The samples (0 <= i < N); all of them by default.

    Returns
    -------
    list of int
        One seed in [0, 2^63) per index, for ``Scenario.seed``.

    Raises
    ------
    CampaignError
        An index outside [0, N).
    """
    indices = range(spec.sample_count) if indices is None else indices
    seeds = []
    for index in indices:
        _check_index(spec, index)
        child = np.random.SeedSequence(spec.seed, spawn_key=(int(index),))
        seeds.append(int(child.generate_state(1, np.uint64)[0]) >> 1)
    return seeds


def sample_scenario(spec: CampaignSpec, index: int, controller: str) -> Scenario:
    """The run of sample ``index`` with ``controller``: the base run with the factors applied.

    Model factors set the model section's per-parameter scales (the plant keeps the
    nominal robot); ankle factors set fields of the ankle section's actual ankle (the foot
    mass included); ``disturbance_amplitude`` scales both amplitudes of the disturbance;
    ``noise_seed`` sets the seed, which is otherwise the sample's own (:func:`sample_seeds`).
    The scenario is named ``<campaign>_<index>`` and its description lists the values.

    Parameters
    ----------
    spec : CampaignSpec
    index : int
        The sample, 0 <= index < N.
    controller : str
        One of ``spec.controllers``.

    Returns
    -------
    Scenario

    Raises
    ------
    CampaignError
        An index outside [0, N) or a controller the campaign does not run.
    """
    _check_index(spec, index)
    base = spec.base_scenario(controller)
    scenario = base.replace(seed=sample_seeds(spec, [index])[0])
    for factor, draw in zip(spec.factors, spec._draws[index], strict=True):
        scenario = _apply(scenario, spec._robot, factor, float(draw))
    values = spec.samples()[index]
    listed = ", ".join(
        f"{f.name} = {v:.6g}{' ' + f.info.unit if f.info.unit else ''}"
        for f, v in zip(spec.factors, values, strict=True)
    )
    width = len(str(spec.sample_count - 1))
    return scenario.replace(
        name=f"{spec.name}_{index:0{width}d}",
        description=f"Campaign {spec.name}, sample {index} of {spec.sample_count}: {listed}.",
    )


def shipped_campaign_path(name: str) -> Path:
    """The shipped campaign file ``name`` (one of ``SHIPPED_CAMPAIGNS``).

    Raises
    ------
    CampaignError
        An unknown name.
    """
    if name not in SHIPPED_CAMPAIGNS:
        _check.fail(
            "campaign",
            f"{name!r} is not a shipped campaign; expected one of {list(SHIPPED_CAMPAIGNS)}",
        )
    return CAMPAIGN_DIR / f"{name}.yaml"


def load_campaign(path: str | os.PathLike) -> CampaignSpec:
    """Read and check a campaign file (see :func:`campaign_from_dict` for its keys).

    Parameters
    ----------
    path : path
        The campaign file; a relative ``base`` in it is taken from the file's folder.

    Returns
    -------
    CampaignSpec

    Raises
    ------
    CampaignError
        A missing or malformed file, or any field :func:`campaign_from_dict` refuses.
    """
    path = Path(path)
    document = read_yaml_document(path, CampaignError, "campaign")
    with document.located() as data:
        return campaign_from_dict(data, source=document.source, folder=path.parent)


_TOP_LEVEL = (
    "name",
    "description",
    "base",
    "controllers",
    "seed",
    "duration_s",
    "noise",
    "design",
    "factors",
    "uncertainty",
)
_REQUIRED = ("name", "base", "controllers", "seed", "design")
_DESIGN_KEYS = ("kind", "samples", "scramble", "seed")
_FACTOR_KEYS = ("name", "range", "values", "units", "levels")


def campaign_from_dict(data, source: str = "campaign", folder=None) -> CampaignSpec:
    """A campaign from its mapping, every field checked before anything runs.

    Keys: ``name``; ``description`` (optional); ``base`` (a shipped scenario's name such as
    ``ideal``, or a scenario file's path, relative to ``folder``); ``controllers`` (names of
    the base file's controllers); ``seed`` (integer >= 0); ``duration_s`` and ``noise``
    (optional overrides of the base); ``design`` {``kind``, ``samples``, ``scramble``,
    ``seed``}; ``factors``, a list of {``name``, ``range: [low, high]`` or ``values: [...]``,
    ``units: relative | absolute``, ``levels`` (grid design only)}, or ``uncertainty``, an
    uncertainty set (``model.uncertainty``: a shipped set's name such as ``table_iv_box``,
    or a file's path relative to ``folder``) whose varying factors are the campaign's, each
    a relative range (the same set ``rspm verify --uncertainty`` certifies); exactly one of
    the two.

    Parameters
    ----------
    data : dict
        The campaign file's mapping.
    source : str
        Names the campaign in messages.
    folder : path, optional
        Folder of a relative ``base`` path (default: the working directory).

    Returns
    -------
    CampaignSpec

    Raises
    ------
    CampaignError
        Naming ``source`` and the field: see the module's docstring for what is checked.
    """
    _check.mapping(data, source, "a mapping at the top level")
    _check.keys(data, _TOP_LEVEL, source, required=_REQUIRED, joiner=": ")
    name = _check.field(CampaignSpec, "name", data["name"], f"{source}: name")
    description = data.get("description") or ""
    description = _check.field(CampaignSpec, "description", description, f"{source}: description")
    base_file, runs = _load_base(data["base"], source, folder)
    controllers = _controllers(data["controllers"], runs, base_file, source)
    seed = _check.field(CampaignSpec, "seed", data["seed"], f"{source}: seed")
    duration = data.get("duration_s")
    if duration is not None:  # the value as a float in the message: "0.0 is out of range"
        duration = _check.number(duration, f"{source}: duration_s")
        if not duration > 0.0:
            _check.fail(f"{source}: duration_s", f"{duration!r} is out of range; expected > 0 s")
    noise = _check.field(CampaignSpec, "noise", data.get("noise"), f"{source}: noise")
    design_data = _check.mapping(data["design"], f"{source}: design")
    if "kind" not in design_data:
        _check.fail(f"{source}: design.kind", "missing required key")
    kind = _check.field(Design, "kind", design_data["kind"], f"{source}: design.kind")
    if ("factors" in data) == ("uncertainty" in data):
        _check.fail(source, "give factors: [...] or uncertainty: SET, exactly one")
    if "uncertainty" in data:
        entries = _uncertainty_factors(data["uncertainty"], runs[controllers[0]], source, folder)
    else:
        entries = data["factors"]
    factors = _factors(entries, kind, source)
    design = _design(design_data, factors, seed, f"{source}: design")
    spec = CampaignSpec(
        name=name,
        description=description.strip(),
        base_file=base_file,
        base_runs=tuple(runs[c] for c in controllers),
        controllers=controllers,
        factors=factors,
        design=design,
        seed=seed,
        duration_s=duration,
        noise=noise,
        source=source,
    )
    _check_against_base(spec)
    return spec


# -- parsing --------------------------------------------------------------------------------
def _read_only(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


def _load_base(value, source: str, folder) -> tuple[Path, dict[str, Scenario]]:
    where = f"{source}: base"
    if not isinstance(value, str) or not value:
        _check.fail(where, f"{value!r} is not a scenario name or a file path")
    if value in PAPER_SCENARIOS + TABLE_V_SCENARIOS:
        path = paper_scenario_path(value)
    else:
        path = Path(value)
        if not path.is_absolute() and folder is not None:
            path = Path(folder) / path
    if not path.is_file():
        _check.fail(
            where,
            f"{value!r} is neither a shipped scenario (one of "
            f"{list(PAPER_SCENARIOS + TABLE_V_SCENARIOS)}) nor a scenario file ({path} does "
            "not exist)",
        )
    try:
        runs = load_scenario_file(path)
    except ScenarioError as e:
        raise CampaignError(f"{where}: {e}") from e
    return path, {run.controller.name: run for run in runs}


def _controllers(value, runs: dict, base_file: Path, source: str) -> tuple[str, ...]:
    where = f"{source}: controllers"
    _check.sequence(value, where, "a non-empty list of controller names")
    for i, name in enumerate(value):
        _check.choice(name, runs, f"a controller of {base_file.name}", f"{where}[{i}]")
        if name in value[:i]:
            _check.fail(f"{where}[{i}]", f"{name!r} is listed twice; names must be unique")
    return tuple(value)


def _uncertainty_factors(value, base: Scenario, source: str, folder) -> list[dict]:
    """The factor entries of an uncertainty set: each varying factor, a relative range."""
    where = f"{source}: uncertainty"
    _check.text(value, where)
    path = UNCERTAINTY_DIR / f"{value}.yaml"
    if not path.is_file():
        path = Path(value) if folder is None or Path(value).is_absolute() else Path(folder) / value
    try:
        found = load_uncertainty(path, robot=base.robot())
    except ParameterError as e:
        raise CampaignError(f"{where}: {e}") from e
    entries = [
        {"name": f.name, "range": [f.low, f.high], "units": "relative"}
        for f in found.factors
        if f.low < f.high
    ]
    if not entries:
        _check.fail(where, f"the set {found.name!r} varies no factor")
    return entries


def _factors(value, design_kind: str, source: str) -> tuple[Factor, ...]:
    where = f"{source}: factors"
    _check.sequence(value, where, "a non-empty list of factors")
    factors = []
    for i, entry in enumerate(value):
        label = entry.get("name", "?") if isinstance(entry, dict) else "?"
        factor = _factor(entry, design_kind, f"{where}[{i}] ({label})")
        if factor.name in [f.name for f in factors]:
            _check.fail(f"{where}[{i}] ({label}).name", f"{factor.name!r} is given twice")
        factors.append(factor)
    return tuple(factors)


def _factor(entry, design_kind: str, where: str) -> Factor:
    _check.mapping(entry, where)
    _check.keys(entry, _FACTOR_KEYS, where, required=("name", "units"))
    name = _check.field(Factor, "name", entry["name"], f"{where}.name")
    units = _check.field(Factor, "units", entry["units"], f"{where}.units")
    if ("range" in entry) == ("values" in entry):
        _check.fail(where, "give a range: [low, high] or a set of values: [...], exactly one")
    if "range" in entry:
        low, high = _range(entry["range"], f"{where}.range")
        factor = Factor(name, "range", units, low=low, high=high)
    else:
        factor = Factor(name, "set", units, values=_values(entry["values"], f"{where}.values"))
    levels = entry.get("levels")
    if levels is not None:
        if design_kind != "grid" or factor.kind == "set":
            _check.fail(
                f"{where}.levels",
                f"only a range of the grid design takes levels (design.kind is {design_kind!r})",
            )
        levels = _check.field(Factor, "levels", levels, f"{where}.levels")
        factor = dataclasses.replace(factor, levels=levels)
    elif design_kind == "grid" and factor.kind == "range":
        _check.fail(
            f"{where}.levels", "missing required key: a range of the grid design needs levels"
        )
    if name == "noise_seed":
        if units != "absolute" or factor.kind != "set":
            _check.fail(
                where,
                "noise_seed takes a set of seeds in absolute units (values: [...], units: "
                "absolute); every sample already has its own seed",
            )
        for k, seed in enumerate(factor.values):
            _check.integer(seed, f"{where}.values[{k}]", minimum=0)
    return factor


def _range(value, where: str) -> tuple[float, float]:
    _check.sequence(value, where, "a range [low, high]", length=2)
    low, high = (_check.number(v, f"{where}[{k}]") for k, v in enumerate(value))
    if low == high:
        _check.fail(where, f"{value!r} is empty; expected low < high")
    if low > high:
        _check.fail(where, f"{value!r} is inverted; expected low < high")
    return low, high


def _values(value, where: str) -> tuple[float, ...]:
    _check.sequence(value, where, "a non-empty list of values")
    values = tuple(_check.number(v, f"{where}[{k}]") for k, v in enumerate(value))
    if len(set(values)) != len(values):
        _check.fail(where, f"{value!r} repeats a value; expected distinct values")
    return values


def _design(data: dict, factors: tuple[Factor, ...], seed: int, where: str) -> Design:
    kind = data["kind"]
    allowed = {
        "sobol": _DESIGN_KEYS,
        "latin_hypercube": _DESIGN_KEYS,
        "random": ("kind", "samples", "seed"),
        "grid": ("kind", "samples"),
        "vertices": ("kind", "samples"),
    }[kind]
    _check.keys(data, allowed, where, context=f" for the {kind} design")
    scramble = _check.field(Design, "scramble", data.get("scramble", True), f"{where}.scramble")
    design_seed = _check.field(Design, "seed", data.get("seed"), f"{where}.seed")
    if kind in ("grid", "vertices"):
        count = math.prod(len(f.unit_points(kind)) for f in factors)
        what = "each range's levels" if kind == "grid" else "2 ends per range"
        if "samples" in data:
            given = _check.field(Design, "samples", data["samples"], f"{where}.samples")
            if given != count:
                _check.fail(
                    f"{where}.samples",
                    f"{given} does not match the {kind}'s {count} points ({what} times each "
                    f"set's values); leave it out or give {count}",
                )
        return Design(kind, count, scramble=False, seed=None)
    if "samples" not in data:
        _check.fail(f"{where}.samples", "missing required key")
    count = _check.field(Design, "samples", data["samples"], f"{where}.samples")
    if kind == "sobol" and count & (count - 1):
        lower = 1 << (count.bit_length() - 1)
        _check.fail(
            f"{where}.samples",
            f"{count} is not a power of two; the sobol design needs 2^m samples "
            f"(e.g. {lower} or {2 * lower})",
        )
    return Design(kind, count, scramble=scramble if kind != "random" else False, seed=design_seed)


def _design_points(spec: CampaignSpec) -> np.ndarray:
    """The design's points in the unit cube, (N, n_factors)."""
    design, k = spec.design, len(spec.factors)
    if design.kind in ("grid", "vertices"):
        axes = [f.unit_points(design.kind) for f in spec.factors]
        return _read_only(list(itertools.product(*axes)))
    rng = np.random.default_rng(spec.design_seed)
    if design.kind == "sobol":
        engine = qmc.Sobol(k, scramble=design.scramble, rng=rng)
        return _read_only(engine.random_base2(design.samples.bit_length() - 1))
    if design.kind == "latin_hypercube":
        engine = qmc.LatinHypercube(k, scramble=design.scramble, rng=rng)
        return _read_only(engine.random(design.samples))
    return _read_only(rng.random((design.samples, k)))


# -- the factors on a scenario ------------------------------------------------------------
def _check_index(spec: CampaignSpec, index) -> None:
    if isinstance(index, bool) or not isinstance(index, int | np.integer):
        _check.fail(f"{spec.source}: sample", f"{index!r} is not a sample index (an integer)")
    if not 0 <= index < spec.sample_count:
        _check.fail(
            f"{spec.source}: sample",
            f"{index} is out of range; expected 0 <= index < {spec.sample_count}",
        )


def _model_value(params: RobotParams, name: str) -> float:
    """The model parameter ``name`` of ``params`` in ``FACTORS[name].unit`` (kg, deg or m)."""
    if name.endswith("_inertia"):
        return getattr(params, name.removesuffix("_inertia")).mass
    if name.endswith("_com"):
        return com_distance(params, name)
    if name.startswith("eta_"):
        return math.degrees(params.eta[int(name[-1]) - 1])
    return math.degrees(getattr(params, name))


def _base_value(name: str, scenario: Scenario, robot: RobotParams) -> float:
    """The value factor ``name`` has in ``scenario``, in ``FACTORS[name].unit``."""
    target = FACTORS[name].target
    if target == "model":
        return _model_value(scenario.controller_model(robot), name)
    if target == "ankle":
        return getattr(scenario.ankle.ankle_params(), name)
    if target == "disturbance":
        return scenario.disturbance.pulse_amplitude_nm
    return float(scenario.seed)


def _apply(scenario: Scenario, robot: RobotParams, factor: Factor, draw: float) -> Scenario:
    """``scenario`` with ``factor`` at ``draw`` (in the factor's units)."""
    relative = factor.units == "relative"
    target = factor.info.target
    if target == "model":
        key = f"{factor.name}_scale"
        if relative:
            scale = getattr(scenario.model, key) * draw
        else:
            model = scenario.model
            common = uniform_scale(factor.name, model.inertia_scale, model.kinematic_scale)
            scale = draw / (_model_value(robot, factor.name) * common)
        return scenario.replace(model=dataclasses.replace(scenario.model, **{key: scale}))
    if target == "ankle":
        ankle = scenario.ankle
        value = draw * getattr(ankle.ankle_params(), factor.name) if relative else draw
        actual = {**ankle.actual, factor.name: value}
        return scenario.replace(ankle=dataclasses.replace(ankle, actual=actual))
    if target == "disturbance":
        disturbance = scenario.disturbance
        ratio = draw if relative else draw / disturbance.pulse_amplitude_nm
        changed = dataclasses.replace(
            disturbance,
            sine_amplitude_nm=disturbance.sine_amplitude_nm * ratio,
            pulse_amplitude_nm=disturbance.pulse_amplitude_nm * ratio if relative else draw,
        )
        return scenario.replace(disturbance=changed)
    return scenario.replace(seed=int(draw))


def _check_against_base(spec: CampaignSpec) -> None:
    """What needs the base scenario: each factor's target exists, its values are physical,
    and the controller's model keeps the home pose reachable and well conditioned."""
    base = spec.base_scenario(spec.controllers[0])
    robot = spec._robot
    for i, factor in enumerate(spec.factors):
        where = f"{spec.source}: factors[{i}] ({factor.name})"
        info = factor.info
        if info.target == "ankle" and base.ankle is None:
            _check.fail(where, f"the base scenario {base.name!r} has no ankle section; add one")
        if info.target == "disturbance" and not base.disturbance.enabled:
            _check.fail(where, f"the base scenario {base.name!r} has its disturbance disabled")
        if info.target == "seed" and base.noise.percent_of_peak == 0.0:
            _check.fail(
                where, "the runs have no measurement noise for the seed to vary (noise: true)"
            )
        field_name = f"{where}.{'range' if factor.kind == 'range' else 'values'}"
        base_value = _base_value(factor.name, base, robot)
        if factor.units == "relative" and base_value == 0.0:
            _check.fail(
                field_name,
                f"a relative factor of a base value of 0 {info.unit} changes nothing; "
                "give it in absolute units",
            )
        if info.target == "disturbance" and factor.units == "absolute" and base_value == 0.0:
            _check.fail(
                where, "the base disturbance has no pulses to scale (pulse_amplitude_nm = 0)"
            )
        for draw in factor.extremes():
            value = draw * base_value if factor.units == "relative" else draw
            if not info.accepts(value):
                scale = (
                    f"relative, x the base value {base_value:g} {info.unit}"
                    if factor.units == "relative"
                    else "absolute"
                )
                _check.fail(
                    field_name,
                    f"{draw:g} ({scale}) gives {factor.name} = {value:g} {info.unit}; "
                    f"expected {info.valid_range()}",
                )
        if info.target == "ankle":
            for draw in factor.extremes():
                try:
                    _apply(base, robot, factor, draw).ankle.ankle_params()
                except ParameterError as e:
                    _check.fail(field_name, f"{draw:g} gives an invalid ankle: {e}")
    _check_home_pose(spec, base, robot)


def _home_problem(scenario: Scenario, robot: RobotParams) -> str | None:
    """Why the controller's model of ``scenario`` cannot work at home x = 0 (None: it can)."""
    try:
        model = scenario.controller_model(robot)
        check_operating_pose(
            model,
            np.zeros(3),
            box_deg=scenario.limits.operating_box_deg,
            cond_limit=scenario.limits.cond_limit,
        )
    except (WorkspaceError, SingularityError, ParameterError) as e:
        return str(e)
    return None


def _check_home_pose(spec: CampaignSpec, base: Scenario, robot: RobotParams) -> None:
    """Each kinematic factor alone at its extremes, then every corner of them together."""
    kinematic = [(i, f) for i, f in enumerate(spec.factors) if f.name in KINEMATIC_SCALES]
    if not kinematic:
        return
    problem = _home_problem(base, robot)
    if problem is not None:
        _check.fail(
            f"{spec.source}: base",
            f"the base scenario's controller model is unusable at home x = 0 ({problem})",
        )
    for i, factor in kinematic:
        key = "range" if factor.kind == "range" else "values"
        field_name = f"{spec.source}: factors[{i}] ({factor.name}).{key}"
        for draw in factor.extremes():
            problem = _home_problem(_apply(base, robot, factor, draw), robot)
            if problem is not None:
                edge = _home_edge(base, robot, factor, draw)
                unit = "" if factor.units == "relative" else f" {factor.info.unit}"
                side = "down" if draw < edge else "up"
                _check.fail(
                    field_name,
                    f"{draw:g}{unit} ({factor.units}) leaves the controller's model unusable "
                    f"at home x = 0 ({problem}); expected values that keep the home pose "
                    f"reachable, non-singular and cond(J_sigma) <= {base.limits.cond_limit:g}: "
                    f"{side} to about {edge:.4g}{unit} from the base value",
                )
    if len(kinematic) < 2:
        return
    for corner in itertools.product(*(f.extremes() for _, f in kinematic)):
        scenario = base
        for (_, factor), draw in zip(kinematic, corner, strict=True):
            scenario = _apply(scenario, robot, factor, draw)
        problem = _home_problem(scenario, robot)
        if problem is not None:
            values = ", ".join(
                f"factors[{i}] ({factor.name}) = {draw:g}"
                for (i, factor), draw in zip(kinematic, corner, strict=True)
            )
            _check.fail(
                f"{spec.source}: factors",
                f"the corner {values} of the kinematic factors leaves the controller's model "
                f"unusable at home x = 0 ({problem}); each is fine alone: narrow their ranges",
            )


def _home_edge(base: Scenario, robot: RobotParams, factor: Factor, bad: float) -> float:
    """About where, between the base value and ``bad``, the home pose stops working
    (bisection; the base value itself is assumed to work)."""
    good = 1.0 if factor.units == "relative" else _base_value(factor.name, base, robot)
    for _ in range(40):
        middle = 0.5 * (good + bad)
        if _home_problem(_apply(base, robot, factor, middle), robot) is None:
            good = middle
        else:
            bad = middle
    return good
