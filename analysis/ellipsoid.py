"""(c) An invariant-ellipsoid bound on the tracking error for a bounded input ν (S-procedure
LMI, swept decay rate)."""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import minimize_scalar

from rspm_drake.analysis.error_model import ErrorFamily, frozen_instability
from rspm_drake.analysis.sdp import initial_active, normalised_max_eig, solve_recorded
from rspm_drake.errors import ParameterError


# -- (c) invariant ellipsoid --------------------------------------------------------------------
@dataclass(frozen=True)
class EllipsoidResult:
    """Invariant-ellipsoid bound on ‖e‖ = ‖C ξ‖ for ‖ν‖ <= nu_bar, ξ(0) inside.

    bound : min over the swept decay rates of nu_bar · sqrt(λ_max(C Y Cᵀ)) (rad).
    alpha : the decay rate of the best ellipsoid (1/s).
    Y : the ellipsoid {ξᵀY⁻¹ξ <= 1} (original coordinates, nu_bar included).
    sweep : (alpha, bound or inf, status) for every rate tried.
    records : every SDP; recheck : worst normalised LMI eigenvalue of the best solution.
    """

    bound: float
    alpha: float
    Y: np.ndarray | None
    nu_bar: float
    sweep: list
    records: list
    recheck: float

    def scaled(self, nu_bar: float) -> EllipsoidResult:
        """The same ellipsoid for the input bound ``nu_bar``: the LMI is homogeneous, so the
        bound scales linearly in ν̄ and Y quadratically (the re-check is unchanged)."""
        ratio = nu_bar / self.nu_bar if self.nu_bar > 0 else np.nan
        y = None if self.Y is None else self.Y * ratio**2
        sweep = [(a, b * ratio, status) for a, b, status in self.sweep]
        return EllipsoidResult(
            self.bound * ratio, self.alpha, y, nu_bar, sweep, self.records, self.recheck
        )

    def state_bound(self, rows) -> float:
        """max of ‖ξ_rows‖ over the ellipsoid (e.g. rows 3:6 for edot)."""
        if self.Y is None:
            return np.inf
        block = self.Y[rows, rows]
        return float(np.sqrt(max(np.linalg.eigvalsh(block).max(), 0.0)))


def _ellipsoid_lmi_values(a, b, y, alpha) -> np.ndarray:
    """λ_max/‖·‖ of [[AY + YAᵀ + αY, B], [Bᵀ, -α I]] for every k (ν̄ = 1)."""
    top = a @ y + y @ np.swapaxes(a, 1, 2) + alpha * y
    m = b.shape[-1]
    corner = np.broadcast_to(-alpha * np.eye(m), (len(a), m, m))
    full = np.concatenate(
        [np.concatenate([top, b], axis=2), np.concatenate([np.swapaxes(b, 1, 2), corner], axis=2)],
        axis=1,
    )
    return normalised_max_eig(full)


def _ellipsoid_scaling(family: ErrorFamily) -> tuple[np.ndarray, float]:
    a0, b0 = family.A.mean(axis=0), family.B.mean(axis=0)
    try:
        y0 = solve_continuous_lyapunov(a0, -b0 @ b0.T)
        d = np.sqrt(np.abs(np.diag(y0)))
        if not np.all(np.isfinite(d)) or d.min() <= 0.0:
            raise ValueError
    except (ValueError, np.linalg.LinAlgError):
        d = np.ones(a0.shape[0])
    scaled = (1.0 / d)[:, None] * a0 * d[None, :]
    c = max(float(np.abs(np.linalg.eigvals(scaled)).max()), 1e-12)
    return d, c


def invariant_ellipsoid(
    family: ErrorFamily,
    nu_bar: float,
    n_grid: int = 6,
    refine_evaluations: int = 6,
    margin: float = 1e-7,
    initial: int = 16,
    batch: int = 12,
    max_rounds: int = 10,
    seed: int = 0,
) -> EllipsoidResult:
    """(c) The smallest invariant-ellipsoid bound on ‖e‖ over a sweep of decay rates α.

    For each α: minimise s s.t. [[A'_kY' + Y'A'_kᵀ + α'Y', B'_k], [B'_kᵀ, -α'I]] ⪯ -margin·I for
    all k and C'Y'C'ᵀ ⪯ sI (ν̄ = 1, the bound scales linearly in ν̄; balanced, time-scaled
    coordinates). V = ξᵀY⁻¹ξ then satisfies V̇ <= -α (V - ‖ν‖²/ν̄²), so {V <= 1} is invariant
    and attracting, and ‖e‖ <= ν̄ sqrt(s) for all t when ξ(0) = 0. α is swept on a log grid
    in (0, 2d), d the smallest decay rate of the frozen samples (A + α/2 I must be Hurwitz),
    then refined by a bounded scalar search on log α. α is a cvxpy Parameter (one
    canonicalization per active set); cutting planes as in :func:`common_lyapunov`, the
    active set kept across α. Each solution is re-checked on the whole family in the
    original coordinates; one that fails is not accepted.

    Parameters
    ----------
    family : ErrorFamily
        A continuous-time family over the mismatch samples.
    nu_bar : float
        ν̄, the bound on ‖ν‖, rad/s² (finite, >= 0).
    n_grid : int
        Decay rates α on the log grid from 2e-3 d to 1.98 d.
    refine_evaluations : int
        Evaluations of the bounded search on log α between the best grid point's
        neighbours (0: the grid only).
    margin : float
        Every decrease LMI strict by this (⪯ -margin I, scaled coordinates).
    initial : int
        LMIs of the first active set, at most (half the slowest-decaying samples, the rest
        a seeded random spread).
    batch : int
        At most this many violators (the worst) added per round.
    max_rounds : int
        SDP solves per α at most.
    seed : int
        Seed of the first active set's random part.

    Returns
    -------
    EllipsoidResult
        With bound inf and no Y when a frozen sample is not asymptotically stable.

    Raises
    ------
    ParameterError
        A discrete-time family, or ``nu_bar`` not finite and >= 0.
    """
    if family.time != "continuous":
        raise ParameterError(f"family {family.name} is {family.time}; expected continuous")
    if not (np.isfinite(nu_bar) and nu_bar >= 0.0):
        raise ParameterError(f"nu_bar = {nu_bar}; expected a finite value >= 0")
    growth = frozen_instability(family)
    decay = -float(growth.max())
    if decay <= 0.0:
        return EllipsoidResult(np.inf, np.nan, None, nu_bar, [], [], np.inf)
    d, c = _ellipsoid_scaling(family)
    a_s = (1.0 / d)[None, :, None] * family.A * d[None, None, :] / c
    b_s = (1.0 / d)[None, :, None] * family.B / c
    c_s = family.C * d[None, :]
    n, m = a_s.shape[-1], b_s.shape[-1]
    rng = np.random.default_rng(seed)
    active = initial_active(growth, min(initial, len(a_s)), rng)
    records, sweep, cache = [], [], {}
    built = {}

    def problem_for(active_key):
        if active_key not in built:
            alpha = cp.Parameter(nonneg=True)
            y, s = cp.Variable((n, n), symmetric=True), cp.Variable()
            lmis = []
            for k in active_key:
                top = a_s[k] @ y + y @ a_s[k].T + alpha * y
                block = cp.bmat([[0.5 * (top + top.T), b_s[k]], [b_s[k].T, -alpha * np.eye(m)]])
                lmis.append(block << -margin * np.eye(n + m))
            out = c_s @ y @ c_s.T
            problem = cp.Problem(
                cp.Minimize(s), [*lmis, 0.5 * (out + out.T) << s * np.eye(3), y >> 0]
            )
            built.clear()  # only the latest active set is reused
            built[active_key] = (problem, alpha, y, s)
        return built[active_key]

    def solve_at(alpha_value: float):
        nonlocal active
        if alpha_value in cache:
            return cache[alpha_value]
        result = (np.inf, None, np.inf)
        status = "not solved"
        for _ in range(max_rounds):
            problem, alpha, y, s = problem_for(tuple(active.tolist()))
            alpha.value = alpha_value / c
            values = np.full(len(a_s), np.inf)

            def recheck(y=y):
                nonlocal values
                if y.value is None:
                    return np.inf
                y_original = d[:, None] * y.value * d[None, :]
                values = _ellipsoid_lmi_values(family.A, family.B, y_original, alpha_value)
                return float(values.max())

            record = solve_recorded(
                problem,
                f"ellipsoid {family.name} α={alpha_value:.4g} ({len(active)} LMIs)",
                recheck,
            )
            records.append(record)
            status = record.status
            if record.status not in ("optimal", "optimal_inaccurate") or s.value is None:
                break
            violators = np.flatnonzero(values >= 0.0)
            if violators.size == 0:
                y_original = d[:, None] * y.value * d[None, :]
                out_original = family.C @ y_original @ family.C.T
                bound = float(np.sqrt(max(np.linalg.eigvalsh(out_original).max(), 0.0)))
                result = (bound, y_original, record.recheck)
                break
            if np.isin(violators, active).all():  # fails its own re-check: not accepted
                status = "rejected by re-check"
                break
            worst = violators[np.argsort(values[violators])[::-1][:batch]]
            active = np.union1d(active, worst)
        sweep.append((alpha_value, result[0] * nu_bar, status))
        cache[alpha_value] = result
        return result

    grid = np.geomspace(2e-3 * decay, 1.98 * decay, n_grid)
    bounds = np.array([solve_at(float(a))[0] for a in grid])
    best = int(np.argmin(bounds))
    if np.isfinite(bounds[best]) and refine_evaluations > 0:
        lo = np.log(grid[max(best - 1, 0)])
        hi = np.log(grid[min(best + 1, n_grid - 1)])
        minimize_scalar(
            lambda la: solve_at(float(np.exp(la)))[0],
            bounds=(lo, hi),
            method="bounded",
            options={"maxiter": refine_evaluations, "xatol": 1e-3},
        )
    best_alpha = min(cache, key=lambda a: cache[a][0])
    bound, y_best, recheck = cache[best_alpha]
    y_out = None if y_best is None else y_best * nu_bar**2
    return EllipsoidResult(
        bound * nu_bar, best_alpha, y_out, nu_bar, sorted(sweep), records, recheck
    )
