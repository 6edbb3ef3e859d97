"""(a) A common quadratic Lyapunov function over the mismatch set and (b) the largest certified
uncertainty radius, with a destabilizing frozen perturbation found by search."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import matrix_balance

from rspm_drake.analysis.error_model import (
    ErrorFamily,
    MismatchModel,
    MismatchSamples,
    error_family,
    frozen_instability,
    uncertainty_points,
)
from rspm_drake.analysis.sdp import SdpRecord, initial_active, normalised_max_eig, solve_recorded
from rspm_drake.analysis.setups import ControllerSetup, paper_box
from rspm_drake.model.kinematics import singularity_measures
from rspm_drake.model.params import MODEL_SCALES, RobotParams
from rspm_drake.model.uncertainty import UncertaintySet, model_at, uniform_points


# -- (a) common quadratic Lyapunov function ---------------------------------------------------
@dataclass(frozen=True)
class CqlfResult:
    """A common quadratic Lyapunov function over a family (or the failure to find one).

    certified : t* < 0 and every LMI of the *whole* family re-checked negative definite.
    t_opt : the feasp value (scaled problem; < 0 means strictly feasible).
    P : the certificate in the original coordinates (None if none).
    worst_recheck : max over the family of λ_max(AᵀP + PA) / ‖·‖ (or AᵀPA - P).
    records : the SDPs solved (cutting-plane rounds).
    n_matrices : size of the family; n_active : LMIs given to the solver.
    """

    certified: bool
    t_opt: float
    P: np.ndarray | None
    worst_recheck: float
    records: list
    n_matrices: int
    n_active: int


def _state_scaling(family: ErrorFamily) -> tuple[np.ndarray, float]:
    """Diagonal T (ξ = T ξ') and time scale c with A' = T⁻¹ A T / c of order one.

    Discrete families are balanced on A - I (their continuous-time rate) and not
    time-scaled (c = 1)."""
    mean = family.A.mean(axis=0)
    rate = mean - np.eye(mean.shape[0]) if family.time == "discrete" else mean
    _, scaling = matrix_balance(rate, permute=False, separate=True)
    t = np.asarray(scaling[0], dtype=float)
    if family.time == "discrete":
        return t, 1.0
    balanced = (1.0 / t)[:, None] * mean * t[None, :]  # T⁻¹ A T, T = diag(t)
    c = max(float(np.abs(np.linalg.eigvals(balanced)).max()), 1e-12)
    return t, c


def _lyapunov_lmis(family: ErrorFamily, a: np.ndarray, p) -> list:
    """AᵀP + PA (continuous) or AᵀPA - P (discrete), symmetric by construction."""
    out = []
    for a_k in a:
        m = a_k.T @ p @ a_k - p if family.time == "discrete" else a_k.T @ p + p @ a_k
        out.append(0.5 * (m + m.T))
    return out


def _lyapunov_values(family: ErrorFamily, a: np.ndarray, p: np.ndarray) -> np.ndarray:
    if family.time == "discrete":
        m = np.swapaxes(a, 1, 2) @ p @ a - p
    else:
        m = np.swapaxes(a, 1, 2) @ p + p @ a
    return normalised_max_eig(m)


def common_lyapunov(
    family: ErrorFamily,
    p_max: float = 1e3,
    initial: int = 24,
    batch: int = 16,
    max_rounds: int = 12,
    seed: int = 0,
) -> CqlfResult:
    """(a) A common quadratic Lyapunov function for every (A_k) of ``family``.

    feasp-style: minimise t s.t. A'_kᵀP' + P'A'_k ⪯ tI (or A'ᵀP'A' - P' ⪯ tI),
    I ⪯ P' ⪯ p_max I, in balanced and time-scaled coordinates A' = T⁻¹AT/c. Cutting planes:
    solve on a subset, re-check every matrix in numpy, add the worst violators, repeat. A
    subset's t* >= 0 already proves the whole family has no such P (within p_max).

    Parameters
    ----------
    family : ErrorFamily
        The error systems (A_k) over the mismatch samples, continuous or discrete.
    p_max : float
        The bound P' ⪯ p_max I (balanced coordinates).
    initial : int
        LMIs of the first solve, at most: half the frozen samples with the largest growth,
        the rest a seeded random spread.
    batch : int
        At most this many violators (the worst) added per round.
    max_rounds : int
        SDP solves at most.
    seed : int
        Seed of the first active set's random part.
    """
    scale, c = _state_scaling(family)
    a_scaled = (1.0 / scale)[None, :, None] * family.A * scale[None, None, :] / c
    n = a_scaled.shape[-1]
    rng = np.random.default_rng(seed)
    start_values = frozen_instability(
        ErrorFamily(family.name, family.time, a_scaled, family.B, family.C, family.state_names)
    )
    active = initial_active(start_values, min(initial, len(a_scaled)), rng)
    records: list[SdpRecord] = []
    p_var, t_var = cp.Variable((n, n), symmetric=True), cp.Variable()
    for round_index in range(max_rounds):
        lmis = _lyapunov_lmis(family, a_scaled[active], p_var)
        problem = cp.Problem(
            cp.Minimize(t_var),
            [m << t_var * np.eye(n) for m in lmis]
            + [p_var >> np.eye(n), p_var << p_max * np.eye(n)],
        )
        values = np.full(len(a_scaled), np.inf)

        def recheck(problem=problem):
            nonlocal values
            if p_var.value is None:
                return np.inf
            p_original = _unscale(p_var.value, scale)
            values = _lyapunov_values(family, family.A, p_original)
            return float(values.max())

        record = solve_recorded(
            problem, f"CQLF {family.name} round {round_index + 1} ({len(active)} LMIs)", recheck
        )
        records.append(record)
        t_opt = float(t_var.value) if t_var.value is not None else np.inf
        if record.status not in ("optimal", "optimal_inaccurate") or t_opt >= 0.0:
            return CqlfResult(
                False, t_opt, None, record.recheck, records, len(a_scaled), len(active)
            )
        violators = np.flatnonzero(values >= 0.0)
        if violators.size == 0:
            p_original = _unscale(p_var.value, scale)
            return CqlfResult(
                True, t_opt, p_original, record.recheck, records, len(a_scaled), len(active)
            )
        if np.isin(violators, active).all():  # the solver's answer fails its own re-check
            break
        worst = violators[np.argsort(values[violators])[::-1][:batch]]
        active = np.union1d(active, worst)
    return CqlfResult(False, t_opt, None, records[-1].recheck, records, len(a_scaled), len(active))


def _unscale(p_scaled: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """P = T⁻ᵀ P' T⁻¹ for ξ = T ξ', T = diag(scale)."""
    inv = 1.0 / scale
    p = inv[:, None] * p_scaled * inv[None, :]
    return 0.5 * (p + p.T)


# -- (b) certified radius and destabilizing perturbation ----------------------------------------
@dataclass(frozen=True)
class RadiusResult:
    """Largest certified radius (lower bound) and the smallest destabilizing one (upper bound).

    radius : the largest r at which a CQLF was certified (r = 1: the paper's box).

    failed_radius : the smallest r tried at which no CQLF was found (inf if none failed).

    steps : (r, certified, t_opt, n_matrices) per bisection step.

    records : every SDP solved.

    destabilizing : the frozen perturbation with an unstable error system found by search,
        as a dict (radius, inertia_scale, kinematic_scale, x, growth) or None.

    searched_to : the largest radius the search covered.
    """

    family: str
    radius: float
    failed_radius: float
    steps: list
    records: list
    destabilizing: dict | None
    searched_to: float

    @property
    def margin_ratio(self) -> float:
        return self.radius


def certified_radius(
    build: Callable[[float], ErrorFamily],
    r_max: float = 2.0,
    tolerance: float = 0.01,
    max_steps: int = 14,
    **cqlf_options,
) -> tuple[float, float, list, list]:
    """(b) Bisection on r for the largest r whose family ``build(r)`` has a certified CQLF.

    Returns (radius, failed_radius, steps, records); ``tolerance`` is relative to the radius.

    Parameters
    ----------
    build : callable
        r -> the ErrorFamily over the uncertainty box scaled by r (r = 1 the paper's box).
    r_max : float
        The largest r tried; certified there, the result is (r_max, inf, ...). Not
        certified at r = 0, it is (0, 0, ...).
    tolerance : float
        Bisection stops when the bracket is at most ``tolerance`` · max(low, 1e-3), low the
        largest radius certified so far.
    max_steps : int
        Bisection steps at most (after r = 0 and r_max).
    **cqlf_options
        Keywords of :func:`common_lyapunov`.
    """
    steps, records = [], []

    def certified(r: float) -> bool:
        result = common_lyapunov(build(r), **cqlf_options)
        steps.append((r, result.certified, result.t_opt, result.n_matrices))
        records.extend(result.records)
        return result.certified

    if not certified(0.0):
        return 0.0, 0.0, steps, records
    if certified(r_max):
        return r_max, np.inf, steps, records
    low, high = 0.0, r_max
    for _ in range(max_steps):
        if high - low <= tolerance * max(low, 1e-3):
            break
        mid = 0.5 * (low + high)
        if certified(mid):
            low = mid
        else:
            high = mid
    return low, high, steps, records


def destabilizing_search(
    build_frozen: Callable[[float], tuple[ErrorFamily, MismatchSamples]],
    radii,
    refine_steps: int = 8,
) -> tuple[dict | None, float]:
    """(b) Upper bound: the smallest r in ``radii`` (increasing) at which some frozen sample of
    ``build_frozen(r)`` is unstable, refined by bisection. Returns (perturbation, searched_to).

    Parameters
    ----------
    build_frozen : callable
        r -> (ErrorFamily, MismatchSamples) of the frozen samples at radius r (the family's
        matrices stack gain vertices over the samples).
    radii : iterable of float
        The radii tried, increasing.
    refine_steps : int
        Bisection steps between the last stable radius and the first unstable one.
    """
    radii = list(radii)

    def worst(r: float):
        family, samples = build_frozen(r)
        if len(samples.delta) == 0:  # the model reaches none of the operating set here
            return -np.inf, None
        growth = frozen_instability(family)
        k = int(np.argmax(growth))
        index = k % len(samples.delta)  # the family stacks gain vertices over the samples
        scales = samples.scales[index]
        if scales.size == 2:
            model = {"inertia_scale": float(scales[0]), "kinematic_scale": float(scales[1])}
        else:
            model = {"factors": dict(zip(MODEL_SCALES, scales.tolist(), strict=True))}
        return float(growth[k]), {
            "radius": r,
            **model,
            "x_deg": np.degrees(samples.x[index]).round(3).tolist(),
            "growth": float(growth[k]),
        }

    previous = 0.0
    for r in radii:
        growth, info = worst(r)
        if info is None:
            return None, previous
        if growth >= 0.0:
            low, high, found = previous, r, info
            for _ in range(refine_steps):
                mid = 0.5 * (low + high)
                g_mid, info_mid = worst(mid)
                if info_mid is not None and g_mid >= 0.0:
                    high, found = mid, info_mid
                else:
                    low = mid
            return found, r
        previous = r
    return None, radii[-1] if radii else 0.0


def destabilizing_conditioning(params: RobotParams, radius: RadiusResult) -> dict | None:
    """Singularity measures of the destabilizing controller model at its pose (None if no
    destabilizing perturbation was found or the pose is outside that model's workspace)."""
    found = radius.destabilizing
    if found is None:
        return None
    if "factors" in found:
        model = model_at(params, [found["factors"][name] for name in MODEL_SCALES])
    else:
        model = model_at(
            params, uniform_points(found["inertia_scale"], found["kinematic_scale"])[0]
        )
    try:
        return singularity_measures(model, np.radians(found["x_deg"]))
    except ValueError:
        return None


def perimeter_points(radius: float, n: int = 16, box=None) -> np.ndarray:
    """``n`` (inertia_scale, kinematic_scale) points on the boundary of the box scaled by
    ``radius`` (where a frozen destabilizing perturbation is looked for first).

    Parameters
    ----------
    radius : float
        r, the scale of the box about the nominal model.
    n : int
        Points, at equal angles about the nominal model, pushed out to the boundary.
    box : tuple of float, optional
        The half-widths (inertia, kinematic) at r = 1 (default ``setups.paper_box()``).

    Returns
    -------
    (n, 2) array
        (inertia_scale, kinematic_scale) rows.
    """
    angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    square = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    square /= np.abs(square).max(axis=1, keepdims=True)
    return 1.0 + radius * square * np.asarray(paper_box() if box is None else box)


def robustness_margin(
    family_name: str,
    mismatch: MismatchModel,
    r_max: float = 2.0,
    tolerance: float = 0.01,
    search_radii=(0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0),
    n_random: int = 4,
    seed: int = 0,
    setup: ControllerSetup | None = None,
    uncertainty: UncertaintySet | None = None,
    box=None,
) -> RadiusResult:
    """(b) for one family: the certified radius by bisection and the smallest frozen
    destabilizing radius found by search.

    Without ``uncertainty``, on the uniform slice of the paper's box: the CQLF over its
    3 x 3 grid plus ``n_random`` interior points scaled by r, at every operating-set
    orientation, and the search over the box perimeters (``box``: the slice's half-widths
    (inertia, kinematic), default the paper's). With ``uncertainty``, on that
    per-parameter set scaled by r: the CQLF at its certificate points (the inertia vertices
    at every kinematic sample, ``UncertaintySet.certificate_points``) and the search over its
    vertices.

    Parameters
    ----------
    family_name : str or Family
        The family (``error_family``; a name is resolved with ``setup``).
    mismatch : MismatchModel
        The plant's H at the operating-set orientations Δ is sampled at.
    r_max, tolerance : float
        The bisection's largest radius and relative tolerance (:func:`certified_radius`).
    search_radii : tuple of float
        The radii of the destabilizing search, increasing (:func:`destabilizing_search`).
    n_random : int
        Seeded interior points of the set beside its grid or certificate points.
    seed : int
        Seed of those points.
    setup : ControllerSetup, optional
        The controller of a family given by name (default the shipped scenario's).
    uncertainty : UncertaintySet, optional
        A per-parameter set instead of the uniform slice.
    box : tuple of float, optional
        The uniform slice's half-widths (inertia, kinematic) at r = 1 (default
        ``setups.paper_box()``); unused with ``uncertainty``.
    """

    def samples(r: float) -> MismatchSamples:
        if uncertainty is not None:
            if r == 0.0:
                return mismatch.delta(np.ones((1, len(MODEL_SCALES))))
            return mismatch.delta(uncertainty.scaled(r).certificate_points(n_random, seed))
        if r == 0.0:
            return mismatch.delta(np.array([[1.0, 1.0]]))
        return mismatch.delta(uncertainty_points(r, n_random, seed, box=box))

    def boundary(r: float) -> np.ndarray:
        if uncertainty is not None:
            return uncertainty.scaled(r).vertices()
        return perimeter_points(r, box=box)

    def build(r: float) -> ErrorFamily:
        return error_family(family_name, samples(r).delta, setup)

    radius, failed, steps, records = certified_radius(build, r_max=r_max, tolerance=tolerance)

    def frozen(r: float):
        found = mismatch.delta(boundary(r))
        return error_family(family_name, found.delta, setup), found

    destabilizing, searched = destabilizing_search(frozen, search_radii)
    return RadiusResult(family_name, radius, failed, steps, records, destabilizing, searched)
