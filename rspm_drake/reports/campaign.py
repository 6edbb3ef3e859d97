"""``rspm campaign FILE --out DIR``: run a Monte Carlo campaign and write its report.

The campaign (``rspm_drake.simulation.campaign``) runs on the batch engine, or through the
Drake diagram on the explicit plant (``diagram``) or on the prototype (``prototype``)
(``rspm_drake.simulation.campaign_run``: Dask, one Parquet file per chunk, resumable); then a
random subset of its samples (``--check-fraction``, at least ``--check-minimum`` per
controller) runs again on the diagram engine (explicit plant) and the largest differences are
reported: the engines must agree to ``AGREEMENT_DEG`` on max ‖e‖ and on the verdict. The
report (``DIR/report.md``, findings first) gives per controller the distribution of max and
mean ‖e‖ (p50, p95, p99, max; the empirical CDF in ``DIR/cdf.png``), the probability of
instability with its 95 % Clopper-Pearson interval, the worst sample (its factors, re-run on
the Drake prototype to confirm), which factors drive the error (Spearman rank correlations,
and first-order Sobol indices by SALib's moment-independent delta estimator, valid for any
design; ``DIR/importance.png``), and the table as ``DIR/samples/*.parquet`` (read with
``rspm_drake.simulation.campaign_run.load_results``, a pandas DataFrame).

Data flows one way: the run → :func:`cross_check` and :func:`rerun_worst` → :func:`judge`
(the findings, computed before any prose; those that reach a verdict, :class:`EngineAgreement`
and :class:`CertificateCheck`, build on ``verdicts.Finding`` and take its words) →
:func:`render_markdown` (one short function per section, every table by
``tables.markdown_table``) and the figures.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rspm_drake.analysis.setups import BOX_SCENARIOS
from rspm_drake.io import write_text_atomic
from rspm_drake.reports.formatting import pyplot, save_png
from rspm_drake.reports.measures import error_norm_deg
from rspm_drake.simulation.batch import simulate_batch
from rspm_drake.simulation.campaign import CampaignSpec, load_campaign, sample_scenario
from rspm_drake.simulation.campaign_run import ENGINES, METRICS, run_campaign
from rspm_drake.simulation.run import simulate
from rspm_drake.tables import format_significant, markdown_table
from rspm_drake.verdicts import DOES_NOT_HOLD, HOLDS, NOT_RUN, Finding

__all__ = [
    "AGREEMENT_DEG",
    "CampaignFindings",
    "CertificateCheck",
    "CornerPlacement",
    "CrossCheck",
    "Distribution",
    "EngineAgreement",
    "Importance",
    "Instability",
    "WorstSample",
    "certificate_checks",
    "corner_placements",
    "cross_check",
    "judge",
    "main",
    "render_markdown",
    "rerun_worst",
    "sample_radius",
]

AGREEMENT_DEG = 1e-3  # the engines must agree this well on max ‖e‖ (stable runs)
PERCENTILES = (50, 95, 99)


# -- findings -------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Distribution:
    """One metric of one controller over its stable samples (deg)."""

    controller: str
    metric: str
    percentiles: tuple[float, ...]  # at PERCENTILES
    maximum: float
    stable_samples: int


@dataclass(frozen=True, kw_only=True)
class Instability:
    """Unstable samples of one controller and the 95 % Clopper-Pearson interval."""

    controller: str
    unstable: int
    total: int
    low: float
    high: float

    @property
    def probability(self) -> float:
        return self.unstable / self.total if self.total else math.nan


@dataclass(frozen=True, kw_only=True)
class WorstSample:
    """The sample with the largest max ‖e‖ (an unstable one first), and its prototype run."""

    controller: str
    sample: int
    factors: dict
    max_error_deg: float
    stable: bool
    reason: str
    prototype_max_error_deg: float | None = None
    prototype_stable: bool | None = None


@dataclass(frozen=True, kw_only=True)
class Importance:
    """How one factor drives one controller's max ‖e‖."""

    controller: str
    factor: str
    spearman: float
    s1: float  # first-order Sobol index (SALib delta estimator), nan if not computed
    s1_confidence: float


@dataclass(frozen=True)
class CrossCheck:
    """One sample run on both engines (the evidence of :class:`EngineAgreement`)."""

    controller: str
    sample: int
    batch_max_deg: float
    diagram_max_deg: float
    batch_stable: bool
    diagram_stable: bool
    # |batch - diagram| of each metric of ``campaign_run.METRICS`` (both runs stable)
    metric_differences: dict = dataclasses.field(default_factory=dict)

    @property
    def difference_deg(self) -> float:
        return abs(self.batch_max_deg - self.diagram_max_deg)

    @property
    def agrees(self) -> bool:
        if self.batch_stable != self.diagram_stable:
            return False
        return not self.batch_stable or self.difference_deg <= AGREEMENT_DEG


@dataclass(frozen=True, kw_only=True)
class EngineAgreement(Finding):
    """Whether the batch and diagram engines agree on the cross-checked samples.

    The verdict: ``HOLDS`` when every sample agrees (``CrossCheck.agrees``),
    ``DOES_NOT_HOLD`` when one does not, ``NOT_RUN`` when no sample was cross-checked.
    """

    samples: int
    largest_difference_deg: float  # in max ‖e‖, over the samples stable on both engines
    verdicts_identical: bool  # stable on both engines or unstable on both, every sample
    # the largest |batch - diagram| of each metric of ``campaign_run.METRICS``
    metric_differences: dict


@dataclass(frozen=True, kw_only=True)
class CornerPlacement:
    """A shipped Table IV corner model run like the campaign's samples, placed in its
    controller's distribution of max ‖e‖."""

    controller: str
    corner: str  # the shipped scenario file, e.g. "upper_bound"
    max_error_deg: float
    stable: bool
    percentile: float  # share of the stable samples at or below it, %


@dataclass(frozen=True, kw_only=True)
class CertificateCheck(Finding):
    """The samples of one controller against ``rspm verify``'s certificates.

    A sample's radius is the smallest r whose scaled set holds it: of the per-parameter set
    the certificate covers (``rspm verify --scenario``: like with like), or, against the
    paper's report, its largest per-parameter deviation over the Table IV half-widths (±30 %
    inertia, ±15 % kinematics) while the certificates are proved for uniform scalings.
    ``unstable_inside``: unstable samples within the certified radius; ``above_bound``:
    samples inside the box whose max ‖e‖ exceeds the largest certified ultimate bound at the
    box's corners. Either is a contradiction of the certificates (the verdict
    ``DOES_NOT_HOLD``; ``HOLDS`` otherwise); ``per_parameter`` says whether it is one of a
    certificate on the same set (a genuine one).
    """

    controller: str
    family: str
    certified_radius: float
    corner_bound_deg: float
    inside: int
    unstable_inside: tuple[int, ...]
    above_bound: tuple[int, ...]
    per_parameter: bool = False

    @property
    def contradicted(self) -> bool:
        return self.verdict == DOES_NOT_HOLD


@dataclass(frozen=True, kw_only=True)
class CampaignFindings:
    """Everything the report says, computed from the table before any words."""

    name: str
    engine: str
    rows: int
    factors: tuple[str, ...]
    distributions: tuple[Distribution, ...]
    instability: tuple[Instability, ...]
    worst: tuple[WorstSample, ...]
    importance: tuple[Importance, ...]
    checks: tuple[CrossCheck, ...]
    agreement: EngineAgreement
    wall_s: float  # this invocation's campaign time (a resumed campaign's is the rest's only)
    corners: tuple[CornerPlacement, ...] = ()
    certificates: tuple[CertificateCheck, ...] = ()
    run_s: float = math.nan  # the sum of every run's own wall time in the table

    @property
    def engines_agree(self) -> bool:
        """Whether no cross-checked sample disagrees (the exit status of ``rspm campaign``)."""
        return self.agreement.verdict != DOES_NOT_HOLD


def _distribution(table, controller: str, metric: str) -> Distribution:
    values = table.loc[(table.controller == controller) & table.stable, metric].to_numpy()
    if values.size == 0:
        percentiles, maximum = (math.nan,) * len(PERCENTILES), math.nan
    else:
        percentiles = tuple(float(np.percentile(values, q)) for q in PERCENTILES)
        maximum = float(values.max())
    return Distribution(
        controller=controller,
        metric=metric,
        percentiles=percentiles,
        maximum=maximum,
        stable_samples=int(values.size),
    )


def _instability(table, controller: str) -> Instability:
    from scipy.stats import binomtest

    rows = table[table.controller == controller]
    unstable, total = int((~rows.stable).sum()), len(rows)
    interval = binomtest(unstable, total).proportion_ci(0.95, method="exact")
    return Instability(
        controller=controller,
        unstable=unstable,
        total=total,
        low=float(interval.low),
        high=float(interval.high),
    )


def _worst(table, controller: str, factors) -> WorstSample:
    rows = table[table.controller == controller]
    unstable = rows[~rows.stable]
    pick = unstable.iloc[0] if len(unstable) else rows.loc[rows.max_error_deg.idxmax()]
    return WorstSample(
        controller=controller,
        sample=int(pick["sample"]),
        factors={name: float(pick[name]) for name in factors},
        max_error_deg=float(pick.max_error_deg),
        stable=bool(pick.stable),
        reason=str(pick.reason),
    )


def _importance(table, controller: str, factors, seed: int) -> list[Importance]:
    from scipy.stats import spearmanr

    rows = table[(table.controller == controller) & table.stable]
    y = rows.max_error_deg.to_numpy()
    x = rows[list(factors)].to_numpy()
    found = []
    s1, confidence = np.full(len(factors), math.nan), np.full(len(factors), math.nan)
    varying = [j for j in range(len(factors)) if np.ptp(x[:, j]) > 0] if len(y) else []
    if len(y) >= 20 and varying:
        from SALib.analyze import delta

        problem = {
            "num_vars": len(varying),
            "names": [factors[j] for j in varying],
            "bounds": [[x[:, j].min(), x[:, j].max()] for j in varying],
        }
        with contextlib.redirect_stdout(io.StringIO()):  # its notices go to stdout
            if not seed:  # SALib seeds numpy's global generator for a non-zero seed only
                np.random.seed(0)
            result = delta.analyze(problem, x[:, varying], y, seed=seed, num_resamples=20)
        s1[varying], confidence[varying] = result["S1"], result["S1_conf"]
    for j, name in enumerate(factors):
        rho = spearmanr(x[:, j], y).statistic if j in varying and len(y) > 2 else math.nan
        found.append(
            Importance(
                controller=controller,
                factor=name,
                spearman=float(rho),
                s1=float(s1[j]),
                s1_confidence=float(confidence[j]),
            )
        )
    return found


def _agreement(checks) -> EngineAgreement:
    """The cross-check's finding over ``checks`` (the samples run on both engines)."""
    if not checks:
        verdict = NOT_RUN
    else:
        verdict = HOLDS if all(c.agrees for c in checks) else DOES_NOT_HOLD
    both_stable = [c.difference_deg for c in checks if c.batch_stable and c.diagram_stable]
    return EngineAgreement(
        claim=f"the batch and diagram engines agree to {AGREEMENT_DEG:g}° on max ‖e‖ and on "
        "the verdict (stable or not) of every cross-checked sample",
        verdict=verdict,
        samples=len(checks),
        largest_difference_deg=max(both_stable, default=math.nan),
        verdicts_identical=all(c.batch_stable == c.diagram_stable for c in checks),
        metric_differences={
            name: max((c.metric_differences.get(name, 0.0) for c in checks), default=math.nan)
            for name in METRICS
        },
    )


def _certificate_check(**numbers) -> CertificateCheck:
    """A :class:`CertificateCheck` of ``numbers`` (its fields but the claim and the verdict),
    its claim worded and its verdict reached: the certificate holds unless a sample
    contradicts it."""
    family, controller = numbers["family"], numbers["controller"]
    radius, bound = numbers["certified_radius"], numbers["corner_bound_deg"]
    if numbers.get("per_parameter"):
        claim = (
            f"the {family} certificate holds on the samples of {controller}: none inside the "
            f"certified radius {radius:.3f} of the per-parameter set it covers is unstable"
        )
    else:
        claim = (
            f"the {family} certificate, proved for uniform scalings, holds on the samples of "
            f"{controller} read on the per-parameter Table IV box: none inside the certified "
            f"radius {radius:.3f} is unstable"
        )
        if math.isfinite(bound):
            claim += f", none inside the box above the corner bound {format_significant(bound, 4)}°"
    contradicted = numbers["unstable_inside"] or numbers["above_bound"]
    verdict = DOES_NOT_HOLD if contradicted else HOLDS
    return CertificateCheck(claim=claim, verdict=verdict, **numbers)


def judge(
    spec: CampaignSpec,
    table,
    engine: str,
    checks=(),
    worst=None,
    wall_s=math.nan,
    corners=(),
    certificates=(),
) -> CampaignFindings:
    """The findings of a campaign's ``table`` (and its cross-checks, worst-sample reruns,
    corner runs and certificate checks).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (its factors, controllers, name and seed).
    table : pandas.DataFrame
        The campaign's rows, one per sample and controller
        (``simulation.campaign_run.run_campaign``).
    engine : str
        The engine the table ran on (``campaign_run.ENGINES``), for the report.
    checks : sequence of CrossCheck
        The cross-checked samples (:func:`cross_check`); empty: the cross-check did not run.
    worst : sequence of WorstSample, optional
        Each controller's worst sample (re-run on the prototype, :func:`rerun_worst`);
        default: read from ``table``, without the prototype run.
    wall_s : float
        This invocation's campaign time, s.
    corners : sequence of CornerPlacement
        :func:`corner_placements`.
    certificates : sequence of CertificateCheck
        :func:`certificate_checks`.
    """
    factors = spec.factor_names
    controllers = list(spec.controllers)
    worst = worst if worst is not None else [_worst(table, c, factors) for c in controllers]
    metrics = ("max_error_deg", "mean_error_deg")
    return CampaignFindings(
        name=spec.name,
        engine=engine,
        rows=len(table),
        factors=factors,
        distributions=tuple(_distribution(table, c, m) for c in controllers for m in metrics),
        instability=tuple(_instability(table, c) for c in controllers),
        worst=tuple(worst),
        importance=tuple(i for c in controllers for i in _importance(table, c, factors, spec.seed)),
        checks=tuple(checks),
        agreement=_agreement(checks),
        wall_s=wall_s,
        corners=tuple(corners),
        certificates=tuple(certificates),
        run_s=float(table["wall_time_s"].sum()) if "wall_time_s" in table else math.nan,
    )


# -- the runs beside the campaign -----------------------------------------------------------------
def cross_check(
    spec: CampaignSpec, table, fraction: float, minimum: int, seed: int = 0, workers: int = 1
):
    """Re-run a random subset (``fraction`` of each controller's samples, at least
    ``minimum``) on the diagram engine (explicit plant) and the batch engine, on ``workers``
    processes.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    table : pandas.DataFrame
        The campaign's rows (their ``controller`` and ``sample`` columns are read).
    fraction : float
        Share of each controller's samples re-run.
    minimum : int
        At least this many per controller (all of them when it has fewer).
    seed : int
        Seed of the random choice of samples.
    workers : int
        Processes (1: in this one).

    Returns
    -------
    list of CrossCheck
        One per re-run sample, controller by controller, samples in increasing order.
    """
    rng = np.random.default_rng(seed)
    picked = []
    for controller in spec.controllers:
        samples = table.loc[table.controller == controller, "sample"].to_numpy()
        count = min(samples.size, max(minimum, math.ceil(fraction * samples.size)))
        chosen = sorted(rng.choice(samples, size=count, replace=False).tolist())
        picked += [(spec, controller, int(index)) for index in chosen]
    return _parallel_map(_check_one, picked, workers)


def _check_one(item) -> CrossCheck:
    spec, controller, index = item
    scenario = sample_scenario(spec, index, controller)
    batch = simulate_batch(scenario)
    diagram = simulate(scenario, plant="explicit", progress=False)
    differences = {}
    if batch.metrics is not None and diagram.metrics is not None:
        ours, theirs = batch.metrics.as_dict(), diagram.metrics.as_dict()
        differences = {name: abs(ours[name] - theirs[name]) for name in METRICS}
    return CrossCheck(
        controller=controller,
        sample=index,
        batch_max_deg=_max_error(batch),
        diagram_max_deg=_max_error(diagram),
        batch_stable=batch.stable,
        diagram_stable=diagram.stable,
        metric_differences=differences,
    )


def _parallel_map(function, items: list, workers: int) -> list:
    """``[function(item) for item in items]`` on ``workers`` forked processes (in order)."""
    if workers <= 1 or len(items) <= 1:
        return [function(item) for item in items]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    with ProcessPoolExecutor(min(workers, len(items)), mp_context=context) as pool:
        return list(pool.map(function, items))


def _max_error(result) -> float:
    return float(error_norm_deg(result).max())


def rerun_worst(spec: CampaignSpec, worst: WorstSample) -> WorstSample:
    """The worst sample re-run on the Drake prototype (closed chains)."""
    result = simulate(sample_scenario(spec, worst.sample, worst.controller), plant="prototype",
                      progress=False)  # fmt: skip
    return dataclasses.replace(worst, prototype_max_error_deg=_max_error(result),
                               prototype_stable=result.stable)  # fmt: skip


def _rerun_one(item) -> WorstSample:
    return rerun_worst(*item)


def certified_family(controller: str):
    """The verification's primary family of the paper controller ``controller`` (its
    certificate valid everywhere), None if it has none."""
    from rspm_drake.analysis.families import paper_families

    return next(
        (f for f in paper_families().values() if f.primary and f.controller == controller), None
    )


def _model_campaign(spec: CampaignSpec) -> bool:
    """Whether the campaign varies the controller's model only (so the Table IV corners and
    the certificates speak to it)."""
    from rspm_drake.model.params import MODEL_SCALES

    return bool(spec.factor_names) and set(spec.factor_names) <= set(MODEL_SCALES)


def corner_placements(spec: CampaignSpec, table) -> list[CornerPlacement]:
    """The shipped upper- and lower-bound Table IV models (noise as shipped, the campaign's
    duration) on the batch engine, each placed in its controller's distribution."""
    from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path

    if not _model_campaign(spec):
        return []
    found = []
    for controller in spec.controllers:
        values = table.loc[(table.controller == controller) & table.stable, "max_error_deg"]
        for file in BOX_SCENARIOS:
            try:
                scenario = load_scenario(paper_scenario_path(file), controller)
            except ValueError:  # a controller the corner files do not list
                continue
            result = simulate_batch(scenario, duration_s=spec.duration_s)
            error = _max_error(result)
            share = 100.0 * float((values <= error).mean()) if len(values) else math.nan
            found.append(
                CornerPlacement(
                    controller=controller,
                    corner=file,
                    max_error_deg=error,
                    stable=result.stable,
                    percentile=share,
                )
            )
    return found


def sample_radius(spec: CampaignSpec, index: int, controller: str) -> float:
    """The sample's largest per-parameter deviation over the Table IV half-widths (inf if it
    moves a factor the Table IV box holds fixed, a centre of mass).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    index : int
        The sample's index in the campaign.
    controller : str
        The controller the sample is drawn for (its model's scales are read).
    """
    from rspm_drake.analysis.setups import paper_box
    from rspm_drake.model.uncertainty import UncertaintySet

    box = UncertaintySet.uniform_box(*paper_box())
    return box.radius_of(sample_scenario(spec, index, controller).model.scales())


def _per_parameter_checks(spec: CampaignSpec, table, results: dict) -> list[CertificateCheck]:
    """Against ``rspm verify --scenario``'s per-parameter certificates: each controller's
    primary family (its first) on the set it covers, samples placed in that same set."""
    from rspm_drake.model.uncertainty import UncertaintySet

    covered = UncertaintySet.from_ranges("covered", **results["uncertainty"]["factors"])
    primary = {}
    for row in results["findings"]:
        if row["family"] and row["controller"] not in primary:
            primary[row["controller"]] = row
    found = []
    for controller in spec.controllers:
        row = primary.get(controller)
        if row is None:
            continue
        radius = float(row["certified_radius"])
        rows = table[table.controller == controller]
        reach = {
            int(i): covered.radius_of(sample_scenario(spec, int(i), controller).model.scales())
            for i in rows["sample"]
        }
        stable = dict(zip(rows["sample"].astype(int), rows["stable"], strict=True))
        inside = [i for i, r in reach.items() if r <= radius]
        unstable = tuple(i for i in inside if not stable[i])
        check = _certificate_check(
            controller=controller,
            family=row["family"],
            certified_radius=radius,
            corner_bound_deg=math.inf,
            inside=len(inside),
            unstable_inside=unstable,
            above_bound=(),
            per_parameter=True,
        )
        found.append(check)
    return found


def certificate_checks(spec: CampaignSpec, table, verification: Path) -> list[CertificateCheck]:
    """Each controller's samples against the certified radius and the corner bounds of a
    ``rspm verify`` directory's results.json: per parameter (``rspm verify --scenario``) or
    of the paper's report (uniform scalings).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign; one that varies more than the controller's model gets no checks.
    table : pandas.DataFrame
        The campaign's rows (``controller``, ``sample``, ``stable``, ``max_error_deg``).
    verification : Path
        An ``rspm verify`` output directory (its results.json is read).

    Returns
    -------
    list of CertificateCheck
        One per controller with a certificate there.
    """
    import json

    if not _model_campaign(spec):
        return []
    results = json.loads((Path(verification) / "results.json").read_text())
    if "findings" in results:
        return _per_parameter_checks(spec, table, results)
    radii, bounds = results["certified_radius"], results["ellipsoid_bound_deg"]
    found = []
    for controller in spec.controllers:
        found_family = certified_family(controller)
        if found_family is None or found_family.name not in radii:
            continue
        family = found_family.name
        radius = float(radii[family])
        # the corner bounds of the same family (none for a delay estimate's contraction)
        corner_keys = [f"{corner}/{family}" for corner in BOX_SCENARIOS]
        corner_bound = max((float(bounds[k]) for k in corner_keys if k in bounds),
                           default=math.inf)  # fmt: skip
        rows = table[table.controller == controller]
        reach = {int(i): sample_radius(spec, int(i), controller) for i in rows["sample"]}
        inside = [i for i, r in reach.items() if r <= radius]
        stable = dict(zip(rows["sample"].astype(int), rows["stable"], strict=True))
        error = dict(zip(rows["sample"].astype(int), rows["max_error_deg"], strict=True))
        above = tuple(
            i for i, r in reach.items() if r <= 1.0 and stable[i] and error[i] > corner_bound
        )
        unstable = tuple(i for i in inside if not stable[i])
        check = _certificate_check(
            controller=controller,
            family=family,
            certified_radius=radius,
            corner_bound_deg=corner_bound,
            inside=len(inside),
            unstable_inside=unstable,
            above_bound=above,
        )
        found.append(check)
    return found


# -- words and figures ----------------------------------------------------------------------------
# The columns of the report's tables.
FINDINGS_HEADER = (
    "controller",
    "P(unstable)",
    "95 % interval",
    "max ‖e‖ p50 / p95 / p99 / max (°)",
    "mean ‖e‖ p50 / p95 / p99 / max (°)",
    "worst sample",
)
CORNERS_HEADER = ("controller", "corner", "max ‖e‖ (°)", "stable", "percentile")
CERTIFICATES_HEADER = (
    "controller",
    "family",
    "certified radius",
    "samples inside",
    "unstable inside",
    "corner bound (°)",
    "above it",
    "verdict",
)
CROSS_CHECK_HEADER = (
    "controller",
    "sample",
    "batch max ‖e‖ (°)",
    "diagram max ‖e‖ (°)",
    "difference (°)",
    "verdicts",
    "agree",
)
# What the summary says the engines do, for each verdict of the cross-check that ran.
ENGINE_WORDS = {HOLDS: "agree", DOES_NOT_HOLD: "**DISAGREE**"}
CORNERS_TEXT = (
    "The shipped upper- and lower-bound models (uniform scalings, noise as shipped), run like "
    "the samples on the batch engine; percentile: the share of the controller's stable samples "
    "at or below the corner's max ‖e‖."
)
PER_PARAMETER_TEXT = (
    "A sample's radius: the smallest r whose scaled set holds it, of the per-parameter set the "
    "certificates (`rspm verify --scenario`) cover: like with like, so an unstable sample "
    "inside the certified radius is a genuine contradiction."
)
UNIFORM_TEXT = (
    "A sample's radius: its largest per-parameter deviation over the Table IV half-widths. The "
    "certificates of `rspm verify` are proved for uniform scalings of the inertias and of the "
    "kinematics; an unstable sample inside the certified radius, or one inside the box above "
    "the largest certified ultimate bound at the box's corners, contradicts them read on the "
    "per-parameter box (`rspm verify --scenario` certifies that box itself)."
)
IMPORTANCE_TEXT = (
    "Spearman rank correlation of each factor with max ‖e‖ (stable samples), and the "
    "first-order Sobol index S1 by SALib's delta estimator (± its 95 % bootstrap half-width):"
)


def _f(value, digits: int = 4) -> str:
    """A number with ``digits`` significant digits (missing and infinite values as
    ``tables.format_significant`` prints them)."""
    return format_significant(value, digits)


def _stability(stable: bool) -> str:
    return "stable" if stable else "unstable"


def _highlighted(verdict: str) -> str:
    """The verdict, in red when the samples contradict the certificate."""
    return f'<span style="color:red">**{verdict}**</span>' if verdict == DOES_NOT_HOLD else verdict


def _samples_cell(samples: tuple[int, ...]) -> str:
    """ "none", or the count and the first sample numbers."""
    if not samples:
        return "none"
    shown = ", ".join(f"#{i}" for i in samples[:8])
    return f"{len(samples)} ({shown}{', ...' if len(samples) > 8 else ''})"


def _distribution_cell(distribution: Distribution) -> str:
    return " / ".join(_f(v) for v in (*distribution.percentiles, distribution.maximum))


def _worst_cell(worst: WorstSample) -> str:
    text = f"#{worst.sample}: {_f(worst.max_error_deg)}°"
    if not worst.stable:
        text += f" (unstable: {worst.reason})"
    if worst.prototype_max_error_deg is not None:
        text += f"; prototype {_f(worst.prototype_max_error_deg)}°"
        text += "" if worst.prototype_stable else " (unstable)"
    return text


def _summary(found: CampaignFindings) -> list[str]:
    """The title, and the campaign in one paragraph: its runs, its factors, the cross-check."""
    agreement = found.agreement
    if agreement.verdict == NOT_RUN:
        check = f"Cross-check on the diagram engine: {NOT_RUN}."
    else:
        verdicts = "identical" if agreement.verdicts_identical else "**DIFFER**"
        check = (
            f"Cross-check on the diagram engine: {agreement.samples} samples, the engines "
            f"{ENGINE_WORDS[agreement.verdict]} (largest difference in max ‖e‖ "
            f"{_f(agreement.largest_difference_deg, 3)}°, required <= {AGREEMENT_DEG:g}°; "
            f"verdicts {verdicts})."
        )
    return [
        f"# Campaign {found.name}",
        f"{found.rows} runs on the {found.engine} engine ({found.run_s:.0f} s of run time; "
        f"this invocation {found.wall_s:.0f} s); factors: {', '.join(found.factors)}. {check}",
    ]


def _findings_section(found: CampaignFindings) -> list[str]:
    """Per controller: P(unstable), the distributions of max and mean ‖e‖, the worst sample."""
    by_metric = {(d.controller, d.metric): d for d in found.distributions}
    rows = [
        [
            inst.controller,
            f"{inst.unstable}/{inst.total} ({100 * inst.probability:.2f} %)",
            f"[{100 * inst.low:.2f}, {100 * inst.high:.2f}] %",
            _distribution_cell(by_metric[(inst.controller, "max_error_deg")]),
            _distribution_cell(by_metric[(inst.controller, "mean_error_deg")]),
            _worst_cell(worst),
        ]
        for inst, worst in zip(found.instability, found.worst, strict=True)
    ]
    return [
        "## Findings",
        markdown_table(FINDINGS_HEADER, rows),
        "![empirical CDF of max ‖e‖](cdf.png)",
    ]


def _corners_section(found: CampaignFindings) -> list[str]:
    """The Table IV corner models placed in the distributions (none for other campaigns)."""
    if not found.corners:
        return []
    rows = [
        [
            c.controller,
            c.corner,
            f"{c.max_error_deg:.4f}",
            "yes" if c.stable else "no",
            f"{c.percentile:.1f} %",
        ]
        for c in found.corners
    ]
    return [
        "## The Table IV corners in the distribution",
        CORNERS_TEXT,
        markdown_table(CORNERS_HEADER, rows),
    ]


def _certificates_section(found: CampaignFindings) -> list[str]:
    """The samples against the certificates of ``rspm verify`` (with ``--verification``)."""
    if not found.certificates:
        return []
    words = PER_PARAMETER_TEXT if all(c.per_parameter for c in found.certificates) else UNIFORM_TEXT
    rows = [
        [
            c.controller,
            c.family,
            f"{c.certified_radius:.3f}",
            c.inside,
            _samples_cell(c.unstable_inside),
            _f(c.corner_bound_deg),
            _samples_cell(c.above_bound),
            _highlighted(c.verdict),
        ]
        for c in found.certificates
    ]
    return ["## Against the verification", words, markdown_table(CERTIFICATES_HEADER, rows)]


def _importance_section(found: CampaignFindings) -> list[str]:
    """Which factors drive each controller's max ‖e‖."""
    rows = [
        [
            controller,
            *(
                f"ρ {_f(i.spearman, 2)}, S1 {_f(i.s1, 2)} ± {_f(i.s1_confidence, 2)}"
                for i in found.importance
                if i.controller == controller
            ),
        ]
        for controller in dict.fromkeys(i.controller for i in found.importance)
    ]
    return [
        "## What drives the error",
        IMPORTANCE_TEXT,
        markdown_table(("controller", *found.factors), rows),
        "![factor importance](importance.png)",
    ]


def _worst_samples_section(found: CampaignFindings) -> list[str]:
    """The factors of each controller's worst sample."""
    items = [
        f"- {w.controller}, sample {w.sample}: "
        + ", ".join(f"{k} = {v:.4g}" for k, v in w.factors.items())
        for w in found.worst
    ]
    return ["## Worst samples", "\n".join(items)]


def _cross_check_section(found: CampaignFindings) -> list[str]:
    """Each cross-checked sample on both engines, and the largest difference per metric."""
    heading = "## Cross-check on the diagram engine"
    agreement = found.agreement
    if agreement.verdict == NOT_RUN:
        return [heading, f"{NOT_RUN.capitalize()}: no sample was re-run on the diagram engine."]
    largest = ", ".join(
        f"{name} {value:.2e}" for name, value in agreement.metric_differences.items()
    )
    rows = [
        [
            c.controller,
            c.sample,
            f"{c.batch_max_deg:.6f}",
            f"{c.diagram_max_deg:.6f}",
            f"{c.difference_deg:.2e}",
            f"{_stability(c.batch_stable)} / {_stability(c.diagram_stable)}",
            "yes" if c.agrees else "**no**",
        ]
        for c in found.checks
    ]
    return [
        heading,
        "Largest difference between the engines in each metric over the cross-checked samples: "
        f"{largest} (degrees, N·m, N·m/s).",
        markdown_table(CROSS_CHECK_HEADER, rows),
    ]


def render_markdown(found: CampaignFindings) -> str:
    """The report (Markdown), findings first: each section's paragraphs and tables, a blank
    line between them."""
    blocks = [
        *_summary(found),
        *_findings_section(found),
        *_corners_section(found),
        *_certificates_section(found),
        *_importance_section(found),
        *_worst_samples_section(found),
        *_cross_check_section(found),
    ]
    return "\n\n".join(blocks) + "\n"


def figures(table, found: CampaignFindings, directory: Path) -> None:
    """cdf.png (empirical CDF of max ‖e‖ per controller) and importance.png (``|ρ|`` per
    factor and controller).

    Parameters
    ----------
    table : pandas.DataFrame
        The campaign's rows (``controller``, ``stable``, ``max_error_deg``).
    found : CampaignFindings
        The findings (:func:`judge`); their factor importance is drawn.
    directory : Path
        Where the two PNG files are written.
    """
    plt = pyplot()
    figure, ax = plt.subplots(figsize=(6.4, 4.0))
    for controller in dict.fromkeys(table.controller):
        values = np.sort(table.loc[(table.controller == controller) & table.stable,
                                   "max_error_deg"].to_numpy())  # fmt: skip
        if values.size:
            ax.step(values, np.arange(1, values.size + 1) / values.size, where="post",
                    label=controller)  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlabel("max ‖e‖ (°)")
    ax.set_ylabel("share of stable samples")
    ax.legend()
    save_png(figure, directory / "cdf.png")
    figure, ax = plt.subplots(figsize=(6.4, 4.0))
    controllers = list(dict.fromkeys(i.controller for i in found.importance))
    width = 0.8 / max(len(controllers), 1)
    positions = np.arange(len(found.factors))
    for k, controller in enumerate(controllers):
        rho = [abs(i.spearman) for i in found.importance if i.controller == controller]
        ax.bar(positions + k * width, np.nan_to_num(rho), width, label=controller)
    ax.set_xticks(positions + 0.4 - width / 2, found.factors, rotation=30, ha="right")
    ax.set_ylabel("|Spearman ρ| with max ‖e‖")
    ax.legend()
    save_png(figure, directory / "importance.png")


# -- command line ---------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The options of ``rspm campaign``."""
    parser = argparse.ArgumentParser(prog="rspm campaign", description=__doc__.splitlines()[0])
    parser.add_argument("file", help="campaign YAML (or a shipped campaign's name)")
    parser.add_argument("--out", required=True, help="the campaign's directory (resumed if it "
                        "holds this campaign)")  # fmt: skip
    parser.add_argument("--engine", choices=ENGINES, default="batch")
    parser.add_argument("--scheduler", default=None,
                        help="a Dask scheduler's address, or 'inprocess' (default: a local "
                        "cluster, one worker per core)")  # fmt: skip
    parser.add_argument("--workers", type=int, default=None, help="local cluster's workers")
    parser.add_argument("--chunk-size", type=int, default=None,
                        help="samples per task (default: 32 on the batch engine, 1 on the "
                        "diagram engines)")  # fmt: skip
    parser.add_argument("--check-fraction", type=float, default=0.01)
    parser.add_argument("--check-minimum", type=int, default=3)
    parser.add_argument("--verification", default=None,
                        help="an rspm verify directory: set the samples against its "
                        "certified radius and ultimate bounds")  # fmt: skip
    parser.add_argument("--no-prototype", action="store_true",
                        help="do not re-run the worst samples on the prototype")  # fmt: skip
    parser.add_argument("--no-progress", action="store_true")
    return parser


def main(argv: list[str] | None = None) -> int:
    """``rspm campaign FILE --out DIR`` (0 on success, 2 on bad input)."""
    args = build_parser().parse_args(argv)
    from rspm_drake.simulation.campaign import SHIPPED_CAMPAIGNS, shipped_campaign_path

    try:
        path = shipped_campaign_path(args.file) if args.file in SHIPPED_CAMPAIGNS else args.file
        spec = load_campaign(path)
        start = time.perf_counter()
        table = run_campaign(spec, args.out, engine=args.engine, scheduler=args.scheduler,
                             workers=args.workers, chunk_size=args.chunk_size,
                             progress=not args.no_progress)  # fmt: skip
        wall = time.perf_counter() - start
    except (ValueError, FileExistsError) as error:
        print(f"rspm campaign: error: {error}", file=sys.stderr)
        return 2
    workers = args.workers or os.cpu_count() or 1
    checks = []
    if args.engine == "batch":
        checks = cross_check(spec, table, args.check_fraction, args.check_minimum, spec.seed,
                             workers)  # fmt: skip
    worst = [_worst(table, c, spec.factor_names) for c in spec.controllers]
    if not args.no_prototype:
        worst = _parallel_map(_rerun_one, [(spec, w) for w in worst], workers)
    corners = corner_placements(spec, table)
    certificates = []
    if args.verification is not None:
        certificates = certificate_checks(spec, table, Path(args.verification))
    found = judge(spec, table, args.engine, checks, worst, wall, corners, certificates)
    out = Path(args.out)
    write_text_atomic(out / "report.md", render_markdown(found))
    figures(table, found, out)
    total = time.perf_counter() - start
    print(f"campaign {spec.name}: {found.rows} runs in {wall:.0f} s, {total:.0f} s with the "
          f"cross-check and the prototype reruns; report {out / 'report.md'}")  # fmt: skip
    return 0 if found.engines_agree else 1


if __name__ == "__main__":
    raise SystemExit(main())
