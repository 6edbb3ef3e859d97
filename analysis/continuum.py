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

OPERATING_BOX_DEG = DEFAULT_BOX_DEG  # scenarios.md: the operating box
OPERATING_BOX = f"operating box ±{OPERATING_BOX_DEG:g}°"


@dataclass(frozen=True)
class Region:
    """A box of orientations (``bounds_deg`` (3, 2)) and the edge of its first cells (deg)."""

    name: str
    bounds_deg: tuple
    cell_deg: float

    def cells(
        self,
        radius: float,
        scale_slice: float,
        kinematic_scale: float | None = None,
        kinematic_half: float | None = None,
    ) -> list[enclosure.Cell]:
        """The first grid of cells: edges about ``cell_deg`` in x and ``scale_slice`` in the
        kinematic scale over the box scaled by ``radius`` (or the one ``kinematic_scale``);
        ``kinematic_half``: the box's kinematic half-width (default the paper's).

        Parameters
        ----------
        radius : float
            r: the kinematic half-width is scaled by it, s_k in [1 - r h, 1 + r h] (r = 1
            the paper's box).
        scale_slice : float
            The largest edge of a cell in the kinematic scale (dimensionless); the number of
            cells across the scaled range is rounded up.
        kinematic_scale : float, optional
            One kinematic scale s_k instead of the range: one layer of cells at s_k
            (``radius`` and ``scale_slice`` are then unused).
        kinematic_half : float, optional
            h, the box's kinematic half-width at r = 1 (default ``setups.paper_box()``'s,
            0.15).

        Returns
        -------
        list of Cell
            The grid (orientations in rad), depth 0.
        """
        half = radius * (paper_box()[1] if kinematic_half is None else kinematic_half)
        bounds = np.asarray(self.bounds_deg, dtype=float)
        divisions = [max(1, int(np.ceil((hi - lo) / self.cell_deg))) for lo, hi in bounds]
        if kinematic_scale is not None:
            return enclosure.grid_cells(bounds, (kinematic_scale,) * 2, [*divisions, 1])
        divisions.append(max(1, int(np.ceil(2 * half / scale_slice))))
        return enclosure.grid_cells(bounds, (1.0 - half, 1.0 + half), divisions)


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
    """The robot's Δ/s_I enclosures, each cell enclosed once for every family and certificate;
    counts the cells enclosed and the time spent."""

    def __init__(self, params: RobotParams):
        self.params = params
        self.cache: dict = {}
        self.seconds = 0.0

    def enclose(self, cells):
        new = [c for c in cells if c not in self.cache]
        if new:
            start = time.perf_counter()
            for chunk in range(0, len(new), 4096):
                part = new[chunk : chunk + 4096]
                for cell, found in zip(
                    part, enclosure.enclose_cells(self.params, part), strict=True
                ):
                    self.cache[cell] = found
            self.seconds += time.perf_counter() - start
        return [self.cache[c] for c in cells]

    METHOD = (
        "second-order Taylor models with rounding bounds, sin/cos centres in arb balls, "
        "through the compiled kernels' own source, intersected with the mean-value form "
        "in the kinematic scale"
    )

    def source(self) -> covering.MismatchSource:
        return covering.MismatchSource(
            self.enclose, lambda points: enclosure.mismatch_at(self.params, points), self.METHOD
        )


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

    @classmethod
    def smoke(cls) -> ContinuumConfig:
        """One family on the tubes, the ellipsoid re-check, no box and no larger radius (the
        tests' quick configuration)."""
        return cls(tube_families=("ctc",), box_families=(), boxes=(), radius_families=(),
                   ellipsoid_families=("ctc",), tube_budget_s=5.0,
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
    """The Lyapunov coverings: per (region, family) at r = 1, and per family the larger
    boxes tried on the first tube; the regions; the enclosure cost."""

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


def _run(region, family_name, cells, source, scales, radius, budget, config, quiet,
         certificate=None, name=None) -> covering.CoveringResult:  # fmt: skip
    result = covering.cover(
        name or family_name, region.name, cells, covering.affine_family(family_name), source,
        scales, radius=radius, certificate=certificate, max_cells=config.max_cells,
        max_depth=config.max_depth, time_budget_s=budget,
    )  # fmt: skip
    verdict = "proved" if result.proved else "not proved"
    _progress(
        f"verify: continuum {name or family_name}, {region.name}, r = {radius:g}: {verdict} "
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
    boxes : bool
        Also cover the centred boxes of ``config.boxes`` with ``config.box_families``.
    radii : bool
        Also bisect on r in [1, ``config.radius_max``] (``config.radius_steps`` coverings per
        family of ``config.radius_families``) on the first shipped trajectory's tube,
        whatever ``tubes`` holds.

    Returns
    -------
    Coverings
        Per (region name, family) at r = 1, the larger radii tried per family, the regions,
        and the enclosure count and time.
    """
    start = time.perf_counter()
    mismatch = CachedMismatch(params)
    source = mismatch.source()
    all_tubes = [tube_region(t, tube_deg, config.tube_cell_deg) for t in scenario_trajectories()]
    chosen = all_tubes if tubes is None else [all_tubes[k] for k in tubes]
    inertia_half = paper_box()[0]
    coverings, tried_radii, regions = {}, {}, {}

    def run(region, family_name, radius, budget):
        regions[region.name] = region
        cells = region.cells(radius, config.scale_slice)
        scales = covering.inertia_vertices(radius, inertia_half)
        return _run(region, family_name, cells, source, scales, radius, budget, config, quiet)

    for region in chosen:
        for family_name in config.tube_families:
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
        tried_radii[family_name] = tried
    return Coverings(
        coverings, tried_radii, regions, len(mismatch.cache), mismatch.seconds,
        time.perf_counter() - start,
    )  # fmt: skip


def cover_tube(
    params: RobotParams,
    trajectory,
    family,
    half_widths: tuple[float, float],
    config: ContinuumConfig,
    tube_deg: float,
    quiet: bool = False,
) -> covering.CoveringResult:
    """A common P for ``family`` (a ``families.Family`` or a paper family's name) over every
    orientation of the tube ±``tube_deg`` about ``trajectory`` and every model of the uniform
    box of ``half_widths`` (inertia, kinematic) about ``params``, at r = 1.

    Parameters
    ----------
    params : RobotParams
        The plant's robot; the box of controller models is taken about it.
    trajectory : SmoothSinusoid
        The desired trajectory whose tube is covered (:func:`tube_region`).
    family : Family or str
        The error family (``covering.affine_family`` takes either).
    half_widths : tuple of float
        (inertia, kinematic) half-widths of the uniform box, e.g. ``setups.paper_box()``.
    config : ContinuumConfig
        ``tube_cell_deg``, ``scale_slice``, ``tube_budget_s``, ``max_cells`` and
        ``max_depth`` of the covering (its family lists are not used).
    tube_deg : float
        The tube's half-width on every angle, deg.
    quiet : bool
        No progress message on stderr.
    """
    region = tube_region(trajectory, tube_deg, config.tube_cell_deg)
    cells = region.cells(1.0, config.scale_slice, kinematic_half=half_widths[1])
    scales = covering.inertia_vertices(1.0, half_widths[0])
    source = CachedMismatch(params).source()
    name = getattr(family, "name", family)
    return _run(region, family, cells, source, scales, 1.0, config.tube_budget_s, config, quiet,
                name=name)  # fmt: skip


def cover_regions_limited(params, tube_deg, config, quiet=False, **parts) -> Coverings:
    """``cover_regions`` with single-threaded BLAS (for a worker process beside the sampled
    analyses).

    Parameters
    ----------
    params, tube_deg, config, quiet
        As :func:`cover_regions`.
    **parts
        Its keywords ``tubes``, ``boxes`` and ``radii``.
    """
    with threadpool_limits(limits=1):
        return cover_regions(params, tube_deg, config, quiet, **parts)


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
    source = mismatch.source()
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
        scales = np.array([check.inertia_scale])

        def fixed(enclosures, lmi=lmi, scales=scales):
            return covering.box_margins(lmi, enclosures, scales), []

        cells = region.cells(1.0, config.scale_slice, kinematic_scale=check.kinematic_scale)
        out[(check.scenario, check.family)] = _run(
            region, check.family, cells, source, scales, 1.0, config.ellipsoid_budget_s, config,
            quiet, certificate=fixed, name=f"ellipsoid {check.family} ({check.scenario})",
        )  # fmt: skip
    return out


METHOD = CachedMismatch.METHOD
