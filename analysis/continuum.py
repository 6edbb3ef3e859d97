"""(d) The certificates on the continuum: every orientation of a region and every model of the
box, by the sound covering of :mod:`~rspm_drake.analysis.covering` with the rigorous
enclosures of :mod:`~rspm_drake.analysis.enclosure`.

Regions: the tube around each shipped desired trajectory that the analysis' ν bound assumes
(the trajectory's range ± the operating set's tube half-width on every angle, a box that
contains the tube), and the operating box of scenarios.md (±30°). Box: the paper's
(inertia × [0.7, 1.3], kinematics × [0.85, 1.15]), scaled by r for the certified radius.
Certificates: a common quadratic Lyapunov function per family (found on the cells), and the
sampled invariant ellipsoids of (c), re-checked on the cells of their trajectory's tube.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from rspm_drake.analysis import covering, enclosure
from rspm_drake.analysis.error_model import scenario_trajectories, trajectory_label
from rspm_drake.analysis.setups import paper_box
from rspm_drake.model.kinematics import DEFAULT_BOX_DEG
from rspm_drake.model.params import RobotParams
from rspm_drake.model.uncertainty import UncertaintySet

OPERATING_BOX_DEG = DEFAULT_BOX_DEG  # scenarios.md: the operating box
OPERATING_BOX = f"operating box ±{OPERATING_BOX_DEG:g}°"
# the two boxes of controller models the radii are tried on (keys of ``Coverings.radii``)
UNIFORM_SLICE = "the uniform slice"
PER_PARAMETER = "the per-parameter box"


@dataclass(frozen=True)
class Region:
    """A box of orientations (``bounds_deg`` (3, 2)) and the edge of its first cells (deg)."""

    name: str
    bounds_deg: tuple
    cell_deg: float

    def cells(self, box: enclosure.MismatchBox, scale_slice: float) -> list[enclosure.Cell]:
        """The first grid of cells: edges about ``cell_deg`` in x and at most
        ``scale_slice`` in each model coordinate of ``box``.

        Parameters
        ----------
        box : MismatchBox
            The controller models (already scaled by the radius); its model coordinates are
            the cells' coordinates after the orientation.
        scale_slice : float
            The largest edge of a cell in a model coordinate (a multiplier, dimensionless);
            the number of cells across each range is rounded up (one for a range of zero
            width).

        Returns
        -------
        list of Cell
            The grid (orientations in rad), depth 0.
        """
        bounds = np.asarray(self.bounds_deg, dtype=float)
        divisions = [max(1, int(np.ceil((hi - lo) / self.cell_deg))) for lo, hi in bounds]
        ranges = box.coordinate_ranges()
        divisions += [max(1, int(np.ceil((hi - lo) / scale_slice))) for lo, hi in ranges]
        return enclosure.grid_cells(bounds, ranges, divisions)


def tube_region(trajectory, tube_deg: float, cell_deg: float) -> Region:
    """The box holding the tube {x_d(t) + e : ``|e_k|`` <= tube_deg} of a desired trajectory.

    Parameters
    ----------
    trajectory : SmoothSinusoid
        The desired trajectory; its range is read on 2001 points of [0, 4 periods + ramp].
    tube_deg : float
        The tube's half-width on every angle, deg.
    cell_deg : float
        The edge of the region's first cells, deg.

    Returns
    -------
    Region
        Named after the trajectory (:func:`~rspm_drake.analysis.error_model.trajectory_label`)
        and the half-width.
    """
    t = np.linspace(0.0, 4.0 / trajectory.frequency_hz + trajectory.ramp_s, 2001)
    x = np.degrees(trajectory.evaluate(t)[0])
    bounds = tuple((float(x[:, k].min() - tube_deg), float(x[:, k].max() + tube_deg))
                   for k in range(3))  # fmt: skip
    return Region(f"tube {trajectory_label(trajectory)} ± {tube_deg:g}°", bounds, cell_deg)


def box_region(half_width_deg: float, cell_deg: float) -> Region:
    """The centred box ±half_width_deg on every angle (the operating box at ±30°)."""
    b = half_width_deg
    name = OPERATING_BOX if b == OPERATING_BOX_DEG else f"box ±{b:g}°"
    return Region(name, ((-b, b),) * 3, cell_deg)


class CachedMismatch:
    """The robot's Δ enclosures, each (cell, box) enclosed once for every family and
    certificate; counts the cells enclosed and the time spent."""

    def __init__(self, params: RobotParams):
        self.params = params
        self.cache: dict = {}
        self.seconds = 0.0

    def enclose(self, cells, box: enclosure.MismatchBox):
        new = [c for c in cells if (c, box) not in self.cache]
        if new:
            start = time.perf_counter()
            chunk_size = max(256, 16384 // (3 + box.n_coordinates))
            for chunk in range(0, len(new), chunk_size):
                part = new[chunk : chunk + chunk_size]
                for cell, found in zip(
                    part, enclosure.enclose_cells(self.params, part, box), strict=True
                ):
                    self.cache[(cell, box)] = found
            self.seconds += time.perf_counter() - start
        return [self.cache[(c, box)] for c in cells]

    METHOD = (
        "second-order Taylor models with rounding bounds, sin/cos centres in arb balls, "
        "through the compiled kernels' own source, intersected with the mean-value form "
        "in the kinematic scale"
    )

    def source(self, box: enclosure.MismatchBox) -> covering.MismatchSource:
        """Enclosures and float values at the inertia vertices of ``box``."""
        return covering.MismatchSource(
            lambda cells: self.enclose(cells, box),
            lambda points: enclosure.mismatch_at(self.params, points, box), self.METHOD, box,
        )  # fmt: skip


@dataclass(frozen=True)
class ContinuumConfig:
    """What the covering runs: families per region, cell sizes, budgets."""

    tube_families: tuple = ("ctc", "smc_sector", "smc_tde", "pc", "ctc_sampled", "pc_sampled")
    box_families: tuple = ("ctc",)
    # centred boxes of orientations: (half-width deg, first cell edge deg, time budget s); the
    # last is the operating box, beyond this machine's budget at the resolution it needs
    boxes: tuple = ((10.0, 1.5, 120.0), (OPERATING_BOX_DEG, 5.0, 20.0))
    ellipsoid_families: tuple = ("ctc",)
    tube_cell_deg: float = 1.5
    scale_slice: float = 0.01875
    max_cells: int = 40000
    max_depth: int = 6
    tube_budget_s: float = 90.0
    ellipsoid_budget_s: float = 30.0
    # the covered certified radius on the first tube: bisection on r in [1, radius_max] from
    # r = 1 (proved above), ``radius_steps`` coverings
    radius_max: float = 2.0
    radius_steps: int = 2
    radius_budget_s: float = 30.0
    radius_families: tuple = ("ctc", "pc")
    # the covered certified radius of the per-parameter box (every body and angle on its own)
    # on the first tube: from r = ``per_parameter_start``, bisection on log r in [0, 1]; the
    # first grid has ``per_parameter_slice`` per angle (the splits refine where it matters)
    per_parameter_families: tuple = ("ctc",)
    per_parameter_start: float = 0.1
    per_parameter_steps: int = 2
    per_parameter_budget_s: float = 30.0
    per_parameter_slice: float = 1.0

    @classmethod
    def smoke(cls) -> ContinuumConfig:
        """One family on the tubes, the ellipsoid re-check, no box and no larger radius (the
        tests' quick configuration)."""
        return cls(tube_families=("ctc",), box_families=(), boxes=(), radius_families=(),
                   per_parameter_families=(), ellipsoid_families=("ctc",), tube_budget_s=5.0,
                   ellipsoid_budget_s=5.0, max_depth=1)  # fmt: skip


@dataclass(frozen=True)
class EllipsoidCheck:
    """A sampled invariant ellipsoid of (c) to re-check on the continuum: its scenario's
    trajectory (``label``), tube half-width and model (inertia, kinematic scale)."""

    scenario: str
    family: str
    label: str
    tube_deg: float
    inertia_scale: float
    kinematic_scale: float
    ellipsoid: object  # ellipsoid.EllipsoidResult


@dataclass(frozen=True)
class Coverings:
    """The Lyapunov coverings: per (region, family) at r = 1; per (box, family) the radii
    tried on the first tube (``UNIFORM_SLICE``: the larger uniform boxes; ``PER_PARAMETER``:
    the per-parameter box scaled by r); the regions; the enclosure cost."""

    coverings: dict
    radii: dict
    regions: dict
    n_enclosed: int
    enclosure_s: float
    time_s: float


@dataclass(frozen=True)
class ContinuumResults:
    """(d): the Lyapunov coverings and the ellipsoid re-checks per (scenario, family)."""

    lyapunov: Coverings
    ellipsoids: dict
    method: str

    def records(self) -> list:
        out = []
        for result in [*self.lyapunov.coverings.values(), *self.ellipsoids.values()]:
            out += result.records
        for results in self.lyapunov.radii.values():
            for result in results:
                out += result.records
        return out


def _progress(message: str, quiet: bool) -> None:
    if not quiet:
        print(message, file=sys.stderr, flush=True)


def _run(region, family_name, source, radius, budget, config, quiet, certificate=None,
         name=None) -> covering.CoveringResult:  # fmt: skip
    # the first grid: ``per_parameter_slice`` per angle where the angles are coordinates of
    # their own, ``scale_slice`` in the uniform slice's one kinematic scale
    many = source.box.n_coordinates > 1
    cells = region.cells(source.box, config.per_parameter_slice if many else config.scale_slice)
    result = covering.cover(
        name or family_name, region.name, cells, covering.affine_family(family_name), source,
        radius=radius, certificate=certificate, max_cells=config.max_cells,
        max_depth=config.max_depth, time_budget_s=budget,
    )  # fmt: skip
    verdict = "proved" if result.proved else "not proved"
    _progress(
        f"verify: continuum {name or family_name}, {region.name}, "
        f"{source.box.n_coordinates} model coordinates, r = {radius:g}: {verdict} "
        f"({result.n_proved} cells proved, {result.n_open} open, {result.n_singular} "
        f"singular, depth {result.max_depth}, {result.time_s:.0f} s)", quiet,
    )  # fmt: skip
    return result


def cover_regions(
    params: RobotParams,
    tube_deg: float,
    config: ContinuumConfig,
    quiet: bool = False,
    tubes: tuple | None = None,
    boxes: bool = True,
    radii: bool = True,
    families: tuple | None = None,
) -> Coverings:
    """A common P per family on the trajectory tubes (``tubes``: indices into the shipped
    trajectories, default all) and on the centred boxes (``boxes``) × the paper's box; then
    larger boxes on the first tube while they are proved (``radii``: the covered certified
    radius).

    Parameters
    ----------
    params : RobotParams
        The plant's robot (nominal); Δ is enclosed for the controller models about it.
    tube_deg : float
        The tubes' half-width about each trajectory on every angle, deg (the operating set's
        ``tube_deg``).
    config : ContinuumConfig
        The families per region, cell sizes, budgets and the radius bisection.
    quiet : bool
        No progress messages on stderr.
    tubes : tuple of int, optional
        Indices into ``scenario_trajectories()`` of the tubes covered at r = 1 (default all).
    families : tuple of str, optional
        The families covered on those tubes (default ``config.tube_families``; only those
        of it are run).
    boxes : bool
        Also cover the centred boxes of ``config.boxes`` with ``config.box_families``.
    radii : bool
        Also, on the first shipped trajectory's tube whatever ``tubes`` holds: bisect on r
        in [1, ``config.radius_max``] over the uniform slice (``config.radius_steps``
        coverings per family of ``config.radius_families``), and on log r in [0, 1] over the
        per-parameter box from ``config.per_parameter_start`` (``config.per_parameter_steps``
        coverings per family of ``config.per_parameter_families``).

    Returns
    -------
    Coverings
        Per (region name, family) at r = 1, the radii tried per (box, family), the regions,
        and the enclosure count and time.
    """
    start = time.perf_counter()
    mismatch = CachedMismatch(params)
    all_tubes = [tube_region(t, tube_deg, config.tube_cell_deg) for t in scenario_trajectories()]
    chosen = all_tubes if tubes is None else [all_tubes[k] for k in tubes]
    paper = uniform_slice(paper_box())
    per_parameter = enclosure.MismatchBox.per_parameter(UncertaintySet.uniform_box(*paper_box()))
    coverings, tried_radii, regions = {}, {}, {}

    def run(region, family_name, radius, budget, box=paper):
        regions[region.name] = region
        source = mismatch.source(box.scaled(radius))
        return _run(region, family_name, source, radius, budget, config, quiet)

    on_tubes = [f for f in config.tube_families if families is None or f in families]
    for region in chosen:
        for family_name in on_tubes:
            coverings[(region.name, family_name)] = run(
                region, family_name, 1.0, config.tube_budget_s
            )
    for half_width, cell_deg, budget in config.boxes if boxes else ():
        region = box_region(half_width, cell_deg)
        for family_name in config.box_families:
            coverings[(region.name, family_name)] = run(region, family_name, 1.0, budget)
    for family_name in config.radius_families if radii else ():
        tried, low, high = [], 1.0, config.radius_max
        radius = 0.5 * (low + high)
        for _ in range(config.radius_steps):
            tried.append(run(all_tubes[0], family_name, radius, config.radius_budget_s))
            low, high = (radius, high) if tried[-1].proved else (low, radius)
            radius = 0.5 * (low + high)
        tried_radii[(UNIFORM_SLICE, family_name)] = tried
    for family_name in config.per_parameter_families if radii else ():
        tried, low, high = [], 0.0, 1.0
        radius = config.per_parameter_start
        for _ in range(config.per_parameter_steps):
            tried.append(
                run(all_tubes[0], family_name, radius, config.per_parameter_budget_s, per_parameter)
            )
            low, high = (radius, high) if tried[-1].proved else (low, radius)
            radius = math.sqrt(low * high) if low > 0.0 else 0.5 * high
        tried_radii[(PER_PARAMETER, family_name)] = tried
    return Coverings(
        coverings, tried_radii, regions, len(mismatch.cache), mismatch.seconds,
        time.perf_counter() - start,
    )  # fmt: skip


def covered_radius(tried: list, floor: float = 0.0) -> tuple[float, float | None]:
    """The covered certified radius of a bisection: the largest r proved among ``tried``
    (CoveringResults), at least ``floor`` (a radius proved before, or 0), and the smallest r
    above it not proved (None if none)."""
    covered = max([floor, *(x.radius for x in tried if x.proved)])
    refused = [x.radius for x in tried if not x.proved and x.radius > covered]
    return covered, min(refused) if refused else None


def uniform_slice(half_widths) -> enclosure.MismatchBox:
    """The uniform slice of the (inertia, kinematic) ``half_widths``: s_I in [1 - h_I,
    1 + h_I], s_k in [1 - h_k, 1 + h_k]."""
    inertia, kinematic = (float(h) for h in half_widths)
    return enclosure.MismatchBox.uniform(
        (1.0 - inertia, 1.0 + inertia), (1.0 - kinematic, 1.0 + kinematic)
    )


def cover_tube(
    params: RobotParams,
    trajectory,
    family,
    box,
    config: ContinuumConfig,
    tube_deg: float,
    quiet: bool = False,
) -> covering.CoveringResult:
    """A common P for ``family`` (a ``families.Family`` or a paper family's name) over every
    orientation of the tube ±``tube_deg`` about ``trajectory`` and every model of ``box``
    about ``params``, at r = 1.

    Parameters
    ----------
    params : RobotParams
        The plant's robot; the box of controller models is taken about it.
    trajectory : SmoothSinusoid
        The desired trajectory whose tube is covered (:func:`tube_region`).
    family : Family or str
        The error family (``covering.affine_family`` takes either).
    box : MismatchBox or tuple of float
        The controller models: a ``MismatchBox`` (e.g. ``MismatchBox.per_parameter`` of an
        uncertainty set), or the (inertia, kinematic) half-widths of the uniform slice, e.g.
        ``setups.paper_box()``.
    config : ContinuumConfig
        ``tube_cell_deg``, ``scale_slice`` (``per_parameter_slice`` for a box with more than
        one model coordinate), ``tube_budget_s``, ``max_cells`` and ``max_depth`` of the
        covering (its family lists are not used).
    tube_deg : float
        The tube's half-width on every angle, deg.
    quiet : bool
        No progress message on stderr.
    """
    region = tube_region(trajectory, tube_deg, config.tube_cell_deg)
    if not isinstance(box, enclosure.MismatchBox):
        box = uniform_slice(box)
    source = CachedMismatch(params).source(box)
    name = getattr(family, "name", family)
    return _run(region, family, source, 1.0, config.tube_budget_s, config, quiet, name=name)


def cover_regions_limited(params, tube_deg, config, quiet=False, parts=({},)) -> Coverings:
    """``cover_regions`` of each part, merged, with single-threaded BLAS (for a worker process
    beside the sampled analyses).

    Parameters
    ----------
    params, tube_deg, config, quiet
        As :func:`cover_regions`.
    parts : sequence of dict
        Each one call's keywords of :func:`cover_regions` (``tubes``, ``boxes``, ``radii``,
        ``families``).
    """
    with threadpool_limits(limits=1):
        found = [cover_regions(params, tube_deg, config, quiet, **part) for part in parts]
    return functools.reduce(merged, found)


def merged(first: Coverings, second: Coverings) -> Coverings:
    """Two sets of coverings as one (counts and times added)."""
    return Coverings(
        {**first.coverings, **second.coverings}, {**first.radii, **second.radii},
        {**first.regions, **second.regions}, first.n_enclosed + second.n_enclosed,
        first.enclosure_s + second.enclosure_s, first.time_s + second.time_s,
    )  # fmt: skip


def check_ellipsoids(
    params: RobotParams, checks: list[EllipsoidCheck], config: ContinuumConfig,
    quiet: bool = False,
) -> dict:  # fmt: skip
    """Each sampled ellipsoid's LMI (fixed Y and α) on the cells of its scenario's tube at
    its model: (scenario, family) -> CoveringResult.

    Parameters
    ----------
    params : RobotParams
        The plant's robot.
    checks : list of EllipsoidCheck
        The sampled ellipsoids of (c). Skipped: a family not in
        ``config.ellipsoid_families``, an ellipsoid without Y or with ν̄ not > 0, and a
        trajectory label that is not one of the shipped trajectories'.
    config : ContinuumConfig
        ``ellipsoid_families``, ``tube_cell_deg``, ``scale_slice``, ``ellipsoid_budget_s``,
        ``max_cells`` and ``max_depth``.
    quiet : bool
        No progress messages on stderr.
    """
    mismatch = CachedMismatch(params)
    trajectories = {trajectory_label(tr): tr for tr in scenario_trajectories()}
    out = {}
    for check in checks:
        found = check.ellipsoid
        if check.family not in config.ellipsoid_families or found.Y is None:
            continue
        if not found.nu_bar > 0 or check.label not in trajectories:
            continue
        region = tube_region(trajectories[check.label], check.tube_deg, config.tube_cell_deg)
        family = covering.affine_family(check.family)
        lmi = covering.ellipsoid_lmi(family, found.Y / found.nu_bar**2, found.alpha)
        model = enclosure.MismatchBox.uniform(
            (check.inertia_scale,) * 2, (check.kinematic_scale,) * 2
        )

        def fixed(enclosures, lmi=lmi):
            return covering.box_margins(lmi, enclosures), []

        out[(check.scenario, check.family)] = _run(
            region, check.family, mismatch.source(model), 1.0, config.ellipsoid_budget_s,
            config, quiet, certificate=fixed,
            name=f"ellipsoid {check.family} ({check.scenario})",
        )  # fmt: skip
    return out


METHOD = CachedMismatch.METHOD
