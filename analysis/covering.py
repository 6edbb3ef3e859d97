"""Certificates on the continuum: a sound covering of the mismatch set by cells.

The sampled certificates of :mod:`~rspm_drake.analysis.cqlf` and
:mod:`~rspm_drake.analysis.ellipsoid` hold at the sampled Δ only. Here the operating region ×
the uncertainty box is cut into cells (orientation × the box's model coordinates: one
kinematic scale on the uniform slice, every angle on its own on the per-parameter box; the
inertia is exact through the vertices of its box, see
:class:`~rspm_drake.analysis.enclosure.MismatchBox`), Δ is enclosed rigorously on each cell
and inertia vertex (``|Δ - C|`` <= R elementwise), and each LMI, affine in Δ with rank-two
slopes F(Δ) = F_0 + Σ_ij Δ_ij (U_ij V_ijᵀ + V_ij U_ijᵀ), is proved on the whole box by the
S-procedure with one multiplier s_ij > 0 per entry (the robust LMI lemma for a norm-bounded,
entrywise uncertainty; :class:`AffineLmi`):

    F(C) + Σ_ij (s_ij R_ij² V_ij V_ijᵀ + U_ij U_ijᵀ / s_ij) ≺ 0   ⇒   F(Δ) ≺ 0 on the box.

For a Lyapunov function U is linear in P, so by a Schur complement the condition is an LMI in
(P, s): one common P is found by an SDP over the cells (:func:`robust_lyapunov`; cutting
planes: solve on the widest cells, check every cell in numpy, add the violators). Cells that
fail at the final P are split (branch and bound, :func:`cover`) until every cell is proved, a
budget is hit, or a point of a cell is found where the frozen closed loop is unstable (a
counterexample). Cells whose enclosure cannot exclude an unreachable or singular pose are
reported, never certified. A failing cell is split across the coordinate whose width
contributes most to its enclosure's radius (``Enclosure.split_axis``).

Every check is re-done in numpy after the solve; a cell is proved when its bound is below
-``MARGIN`` times the size of F(C), far above the rounding of the eigenvalue computation.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from scipy.linalg import matrix_balance

from rspm_drake.analysis.enclosure import Cell, Enclosure, MismatchBox
from rspm_drake.analysis.error_model import ErrorFamily, error_family, frozen_instability
from rspm_drake.analysis.sdp import SdpRecord, solve_recorded
from rspm_drake.analysis.setups import ControllerSetup
from rspm_drake.errors import WorkspaceError

MARGIN = 1e-9  # relative: a proved LMI has λ_max <= -MARGIN ‖F(C)‖
# Cells whose enclosure is wider than this are left out of the SDP for P (they are split
# before they could be proved); they are still checked.
RADIUS_CAP = 0.15
SEARCHED_CELLS = 128  # failing cells searched for a frozen counterexample per round
# ratios μ tried for the multipliers of a fixed certificate's check (per cell the best)
MULTIPLIER_GRID = tuple(4.0**k for k in range(-4, 5))


# -- LMIs affine in Δ -----------------------------------------------------------------------------
@dataclass(frozen=True)
class AffineFamily:
    """A(Δ) = base + Σ_ij Δ_ij slopes[:, i, j] for each feedback vertex (V of them), and the
    input map B(Δ) likewise; ``time`` "continuous" or "discrete"."""

    name: str
    time: str
    base: np.ndarray  # (V, n, n)
    slopes: np.ndarray  # (V, 3, 3, n, n)
    input_base: np.ndarray  # (V, n, 3)
    input_slopes: np.ndarray  # (V, 3, 3, n, 3)

    def at(self, delta: np.ndarray) -> ErrorFamily:
        """The error family at Δ samples (K, 3, 3): (V K) matrices, vertex-major."""
        a = self.base[:, None] + np.einsum("kij,vijab->vkab", delta, self.slopes)
        b = self.input_base[:, None] + np.einsum("kij,vijab->vkab", delta, self.input_slopes)
        n = a.shape[-1]
        return ErrorFamily(
            self.name, self.time, a.reshape(-1, n, n), b.reshape(-1, n, 3),
            np.eye(3, n), tuple(f"xi_{k}" for k in range(n)),
        )  # fmt: skip


def affine_family(family, setup: ControllerSetup | None = None) -> AffineFamily:
    """The error dynamics of ``family`` (``error_family``) as affine functions of Δ, read from
    the family at Δ = 0 and at the nine unit matrices (exact: A and B are affine in Δ)."""
    units = np.zeros((10, 3, 3))
    for k in range(9):
        units[k + 1].flat[k] = 1.0
    fam = error_family(family, units, setup)
    n = fam.A.shape[-1]
    a = fam.A.reshape(-1, 10, n, n)
    b = fam.B.reshape(-1, 10, n, 3)
    base, input_base = a[:, 0], b[:, 0]
    slopes = (a[:, 1:] - base[:, None]).reshape(-1, 3, 3, n, n)
    input_slopes = (b[:, 1:] - input_base[:, None]).reshape(-1, 3, 3, n, 3)
    return AffineFamily(fam.name, fam.time, base, slopes, input_base, input_slopes)


def rank_one_factors(family: AffineFamily) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[A_ij | B_ij] = u_ij [a_ij; b_ij]ᵀ for every vertex and entry (every family of
    ``error_family`` has Δ_ij entering through one column u_ij): u (V, 3, 3, n),
    a (V, 3, 3, n), b (V, 3, 3, 3)."""
    stacked = np.concatenate([family.slopes, family.input_slopes], axis=-1)
    u, sv, vt = np.linalg.svd(stacked)
    if np.any(sv[..., 1] > 1e-12 * np.maximum(sv[..., 0], 1.0)):
        raise ValueError(f"the Δ-slopes of {family.name} are not rank one; expected u aᵀ")
    n = family.base.shape[-1]
    column = u[..., :, 0] * sv[..., 0:1]
    row = vt[..., 0, :]
    return column, row[..., :n], row[..., n:]


@dataclass(frozen=True)
class AffineLmi:
    """F(Δ) = base + Σ_ij Δ_ij (U_ij V_ijᵀ + V_ij U_ijᵀ) ≺ 0 for each vertex v, a
    certificate's condition with rank-two slopes (base (V, m, m), U and V (V, 3, 3, m)).

    On a box ``|Δ - C|`` <= R the S-procedure with one multiplier s_ij > 0 per entry proves it:
    Young's inequality 2 w (Vᵀx)(Uᵀx) <= s R² (Vᵀx)² + (Uᵀx)²/s for ``|w|`` <= R gives

        F(C) + Σ_ij (s_ij R_ij² V_ij V_ijᵀ + U_ij U_ijᵀ / s_ij) ≺ 0   ⇒   F ≺ 0 on the box.
    """

    name: str
    base: np.ndarray
    u: np.ndarray
    v: np.ndarray

    def at(self, centres: np.ndarray, vertex: int) -> np.ndarray:
        """F(C) (N, m, m) for centres (N, 3, 3)."""
        u, v = self.u[vertex], self.v[vertex]
        slope = np.einsum("ija,ijb->ijab", u, v)
        slope = slope + np.swapaxes(slope, -1, -2)
        return self.base[vertex] + np.einsum("nij,ijab->nab", centres, slope)

    def margins(self, centres: np.ndarray, radii: np.ndarray, multipliers=None) -> np.ndarray:
        """Per cell (N): max over vertices of λ_max of the S-procedure bound above, divided by
        max(‖F(C)‖, 1); < -MARGIN proves the cell.

        The multipliers s_ij (N, V, 3, 3) are given (an SDP's) or, where NaN or not given,
        μ ‖U_ij‖ / (R_ij ‖V_ij‖) (the two terms' norms in the ratio μ²), the best μ of a
        log grid per cell: any s > 0 gives a valid bound.

        Parameters
        ----------
        centres : (N, 3, 3) array
            The centres C of the cells' Δ boxes.
        radii : (N, 3, 3) array
            Their elementwise radii R, ``|Δ - C|`` <= R.
        multipliers : (N, V, 3, 3) array, optional
            s_ij per cell and vertex; NaN entries (or None) take the balanced ones above.

        Returns
        -------
        (N,) array
            The normalised bound per cell (< -MARGIN proves it).
        """
        worst = np.full(len(centres), -np.inf)
        for vertex in range(self.base.shape[0]):
            u, v = self.u[vertex], self.v[vertex]  # (3, 3, m)
            f = self.at(centres, vertex)
            f = 0.5 * (f + np.swapaxes(f, 1, 2))
            size = np.maximum(np.abs(np.linalg.eigvalsh(f)).max(axis=1), 1.0)
            nu, nv = np.linalg.norm(u, axis=-1), np.linalg.norm(v, axis=-1)  # (3, 3)
            with np.errstate(divide="ignore", invalid="ignore"):
                wv = np.where(nv > 0, nu / nv, 0.0)  # s R² = R ‖U‖/‖V‖
                wu = np.where(nu > 0, nv / nu, 0.0)  # 1/s = R ‖V‖/‖U‖
            given = None if multipliers is None else multipliers[:, vertex]
            has = np.zeros(radii.shape, bool) if given is None else np.isfinite(given) & (given > 0)
            vv = np.einsum("ija,ijb->ijab", v, v)
            uu = np.einsum("ija,ijb->ijab", u, u)
            best = np.full(len(centres), np.inf)
            for mu in (1.0,) if has.all() else MULTIPLIER_GRID:
                with np.errstate(divide="ignore", invalid="ignore"):
                    weight_v = np.where(has, (given if given is not None else 0) * radii**2,
                                        mu * radii * wv[None])  # fmt: skip
                    weight_u = np.where(has, 1.0 / np.where(has, given, 1.0) if given is not None
                                        else 0.0, radii * wu[None] / mu)  # fmt: skip
                weight_u = np.where(radii > 0, weight_u, 0.0)
                bound = (
                    f
                    + np.einsum("nij,ijab->nab", weight_v, vv)
                    + np.einsum("nij,ijab->nab", weight_u, uu)
                )
                bound = 0.5 * (bound + np.swapaxes(bound, 1, 2))
                best = np.minimum(best, np.linalg.eigvalsh(bound)[:, -1] / size)
            worst = np.maximum(worst, best)
        return worst


def lyapunov_lmi(family: AffineFamily, p: np.ndarray) -> AffineLmi:
    """Aᵀ P + P A ≺ 0 (continuous) or -[[P, AᵀP], [PA, P]] ≺ 0 (discrete, the Schur form of
    AᵀPA - P ≺ 0), affine in Δ: with A_ij = u aᵀ the slopes are U = P u, V = a (continuous)
    or U = -[0; P u], V = [a; 0] (discrete)."""
    u, a, _ = rank_one_factors(family)
    pu = u @ p  # P symmetric: (P u)ᵀ rows
    if family.time == "continuous":
        base = np.swapaxes(family.base, -1, -2) @ p + p @ family.base
        return AffineLmi(f"Lyapunov {family.name}", base, pu, a)
    pa = p @ family.base
    pp = np.broadcast_to(p, pa.shape)
    base = -np.block([[pp, np.swapaxes(pa, -1, -2)], [pa, pp]])
    zero = np.zeros_like(pu)
    return AffineLmi(
        f"Lyapunov {family.name}",
        base,
        -np.concatenate([zero, pu], axis=-1),
        np.concatenate([a, zero], axis=-1),
    )


def ellipsoid_lmi(family: AffineFamily, y: np.ndarray, alpha: float) -> AffineLmi:
    """[[AY + YAᵀ + αY, B], [Bᵀ, -α I]] ≺ 0 (the invariant ellipsoid of ν̄ = 1 for a fixed Y
    and decay rate α), affine in Δ: U = [u; 0], V = [Y a; b].

    Parameters
    ----------
    family : AffineFamily
        A continuous-time family.
    y : (n, n) array
        Y of the ellipsoid {ξᵀY⁻¹ξ <= 1} at ν̄ = 1 (an ``EllipsoidResult.Y`` divided by ν̄²).
    alpha : float
        The decay rate α, 1/s.
    """
    u, a, b = rank_one_factors(family)
    top = family.base @ y + y @ np.swapaxes(family.base, -1, -2) + alpha * y
    corner = np.broadcast_to(-alpha * np.eye(3), (family.base.shape[0], 3, 3))
    base = np.block([[top, family.input_base], [np.swapaxes(family.input_base, -1, -2), corner]])
    zero = np.zeros((*u.shape[:-1], 3))
    return AffineLmi(
        f"ellipsoid {family.name}",
        base,
        np.concatenate([u, zero], axis=-1),
        np.concatenate([a @ y, b], axis=-1),
    )


# -- the mismatch: enclosures on cells, values at points ------------------------------------------
@dataclass(frozen=True)
class MismatchSource:
    """Where Δ comes from: rigorous enclosures over cells, at each inertia vertex of
    ``box``, and float values at points (N, 3 + m) (N, V, 3, 3) (for counterexamples);
    ``method`` says how the enclosures are made."""

    enclose: Callable[[list[Cell]], list[Enclosure]]
    evaluate: Callable[[np.ndarray], np.ndarray]
    method: str
    box: MismatchBox


def box_margins(lmi: AffineLmi, enclosures: list[Enclosure], multipliers=None) -> np.ndarray:
    """Worst margin over the inertia vertices per enclosure (inf if singular).

    Parameters
    ----------
    lmi : AffineLmi
        The certificate's condition, affine in Δ.
    enclosures : list of Enclosure
        Δ over each cell at each inertia vertex (centres and radii (V, 3, 3)).
    multipliers : (V, N, Vf, 3, 3) array, optional
        s_ij per inertia vertex, enclosure and feedback vertex; NaN where the balanced ones
        of ``AffineLmi.margins`` are to be used.

    Returns
    -------
    (N,) array
        Per enclosure (< -MARGIN proves the cell).
    """
    ok = np.array([not e.singular for e in enclosures], dtype=bool)
    out = np.full(len(enclosures), np.inf)
    if ok.any():
        centres = np.array([e.centre for e, good in zip(enclosures, ok, strict=True) if good])
        radii = np.array([e.radius for e, good in zip(enclosures, ok, strict=True) if good])
        worst = np.full(len(centres), -np.inf)
        for k in range(centres.shape[1]):
            given = None if multipliers is None else multipliers[k][ok]
            worst = np.maximum(worst, lmi.margins(centres[:, k], radii[:, k], given))
        out[ok] = worst
    return out


# -- one common P over the cells ------------------------------------------------------------------
@dataclass(frozen=True)
class RobustLyapunov:
    """A common P for every cell (or the failure to find one): ``t_opt`` < 0 and every cell's
    bound re-checked; ``margins`` per cell at the returned P."""

    P: np.ndarray | None
    t_opt: float
    margins: np.ndarray
    records: list


def _scaling(family: AffineFamily) -> np.ndarray:
    """Diagonal state scaling T (ξ = T ξ') that balances the nominal A (Δ = I), as ``cqlf``."""
    nominal = family.base + family.slopes[:, 0, 0] + family.slopes[:, 1, 1] + family.slopes[:, 2, 2]
    nominal = nominal.mean(axis=0)
    rate = nominal - np.eye(len(nominal)) if family.time == "discrete" else nominal
    _, scaling = matrix_balance(rate, permute=False, separate=True)
    return np.asarray(scaling[0], dtype=float)


def _scaled_family(family: AffineFamily, t: np.ndarray) -> AffineFamily:
    """The family in the coordinates ξ = T ξ' (A' = T⁻¹ A T, B' = T⁻¹ B)."""
    inv = 1.0 / t
    return AffineFamily(
        family.name, family.time,
        inv[:, None] * family.base * t[None, :],
        inv[:, None] * family.slopes * t[None, :],
        inv[:, None] * family.input_base,
        inv[:, None] * family.input_slopes,
    )  # fmt: skip


def _cell_lmi(family: AffineFamily, factors, p_var, vertex: int, centre, radius, s_var):
    """The S-procedure LMI of one cell and vertex (cvxpy), ⪯ 0 proves it:
    [[F(C) + Σ s R² V Vᵀ, U_11 … U_33], [·, -diag(s)]], U linear in P."""
    u, a, _ = factors
    base = family.base[vertex] + np.einsum("ij,ijab->ab", centre, family.slopes[vertex])
    r2 = (radius**2).ravel()
    us, vs = u[vertex].reshape(9, -1), a[vertex].reshape(9, -1)
    if family.time == "continuous":
        f = base.T @ p_var + p_var @ base
        big_u = p_var @ us.T  # (n, 9)
        vv = sum(s_var[k] * r2[k] * np.outer(vs[k], vs[k]) for k in range(9) if r2[k] > 0)
        top = f + vv
    else:
        n = base.shape[0]
        pa = p_var @ base
        f = -cp.bmat([[p_var, pa.T], [pa, p_var]])
        big_u = -cp.vstack([np.zeros((n, 9)), p_var @ us.T])
        v_ext = np.hstack([vs, np.zeros((9, n))])
        vv = sum(s_var[k] * r2[k] * np.outer(v_ext[k], v_ext[k]) for k in range(9) if r2[k] > 0)
        top = f + vv
    return cp.bmat([[top, big_u], [big_u.T, -cp.diag(s_var)]])


def robust_lyapunov(
    family: AffineFamily,
    enclosures: list[Enclosure],
    p_max: float = 1e3,
    initial: int = 24,
    batch: int = 24,
    max_rounds: int = 8,
) -> RobustLyapunov:
    """One P with every cell's S-procedure LMI (every inertia vertex and feedback vertex,
    multipliers per cell) ⪯ t I, I ⪯ P ⪯ p_max I; minimise t. Cutting planes over
    the cells: solve on the worst, re-check all in numpy (the SDP's multipliers for its cells,
    balanced ones elsewhere), add the violators.

    Solved and re-checked in balanced coordinates (ξ = T ξ', P = T⁻ᵀ P' T⁻¹): the LMI there
    is a congruence of the original, so its sign proves the original; P is returned in the
    original coordinates.

    Parameters
    ----------
    family : AffineFamily
        The error dynamics, affine in Δ.
    enclosures : list of Enclosure
        The cells (Δ at each inertia vertex). Singular ones and those wider than
        ``RADIUS_CAP`` are left out of the SDP; the wide ones are still re-checked.
    p_max : float
        The bound P ⪯ p_max I (balanced coordinates).
    initial : int
        About this many cells in the first SDP: the ``initial // 2`` widest and a spread of
        the rest by width.
    batch : int
        At most this many violators (the worst) added per round.
    max_rounds : int
        SDP solves at most.
    """
    t_scale = _scaling(family)
    scaled = _scaled_family(family, t_scale)
    factors = rank_one_factors(scaled)
    n_vertices = family.base.shape[0]
    good = [k for k, e in enumerate(enclosures) if not e.singular and e.largest_radius < RADIUS_CAP]
    margins_all = np.full(len(enclosures), np.inf)
    records: list[SdpRecord] = []
    if not good:
        return RobustLyapunov(None, np.inf, margins_all, records)
    radii_good = np.array([enclosures[k].largest_radius for k in good])
    n_inertia = enclosures[good[0]].centre.shape[0]
    order = list(np.argsort(-radii_good))
    active = set(order[: initial // 2]) | set(order[:: max(1, len(order) // (initial // 2))])
    n = family.base.shape[-1]
    p_original, t_opt = None, np.inf
    for round_index in range(max_rounds):
        p_var, t_var = cp.Variable((n, n), symmetric=True), cp.Variable()
        constraints = [p_var >> np.eye(n), p_var << p_max * np.eye(n)]
        s_vars = {}
        for k in sorted(active):
            e = enclosures[good[k]]
            for s_index in range(n_inertia):
                for vertex in range(n_vertices):
                    s_var = cp.Variable(9, nonneg=True)
                    s_vars[(k, s_index, vertex)] = s_var
                    lmi = _cell_lmi(
                        scaled, factors, p_var, vertex, e.centre[s_index], e.radius[s_index],
                        s_var,
                    )  # fmt: skip
                    constraints.append(lmi << t_var * np.eye(lmi.shape[0]))
        problem = cp.Problem(cp.Minimize(t_var), constraints)

        def recheck(p_var=p_var, s_vars=s_vars, active=frozenset(active)):
            nonlocal margins_all, p_original
            if p_var.value is None:
                return np.inf
            inv = 1.0 / t_scale
            p_original = inv[:, None] * p_var.value * inv[None, :]
            p_original = 0.5 * (p_original + p_original.T)
            given = np.full((n_inertia, len(enclosures), n_vertices, 3, 3), np.nan)
            for (k, s_index, vertex), var in s_vars.items():
                if var.value is not None:
                    given[s_index, good[k], vertex] = np.asarray(var.value).reshape(3, 3)
            lmi = lyapunov_lmi(scaled, 0.5 * (p_var.value + p_var.value.T))
            margins_all = box_margins(lmi, enclosures, given)
            return float(np.max(margins_all[[good[k] for k in active]]))

        record = solve_recorded(
            problem, f"covering {family.name} round {round_index + 1} ({len(active)} cells)",
            recheck,
        )  # fmt: skip
        records.append(record)
        t_opt = float(t_var.value) if t_var.value is not None else np.inf
        if record.status not in ("optimal", "optimal_inaccurate") or t_opt >= 0.0:
            break
        failing = [k for k in range(len(good)) if margins_all[good[k]] >= -MARGIN]
        new = [k for k in failing if k not in active]
        if not new:
            break
        active |= set(sorted(new, key=lambda k: -margins_all[good[k]])[:batch])
    return RobustLyapunov(p_original, t_opt, margins_all, records)


# -- branch and bound -----------------------------------------------------------------------------
@dataclass
class CoveringLog:
    """What the covering did: per round the cells checked, proved, split, and the time."""

    rows: list = field(default_factory=list)

    def add(self, **row) -> None:
        self.rows.append(row)


@dataclass(frozen=True)
class CoveringResult:
    """A covering of ``region`` × the box scaled by ``radius`` (``uncertainty``: that box in
    words, ``MismatchBox.describe``) for one certificate.

    ``proved``: every cell of the region proved (no open or singular cell). Cells: proved,
    open (budget hit), singular (may hold an unreachable or singular pose). ``counterexample``:
    a point (orientation, deg, and the model: its coordinates and inertia vertex by label)
    where the frozen closed loop is unstable, with its growth rate, or None.
    ``largest_radius``: the largest enclosure radius among proved cells (of Δ per unit
    inertia multiplier, ``Enclosure.largest_radius``).
    """

    name: str
    region: str
    radius: float
    uncertainty: str
    method: str
    proved: bool
    n_proved: int
    n_open: int
    n_singular: int
    max_depth: int
    largest_radius: float
    proved_volume: float
    counterexample: dict | None
    singular_examples: list
    time_s: float
    records: list
    log: list
    P: np.ndarray | None = None


def _split_all(enclosures: list[Enclosure], widths: np.ndarray) -> list[Cell]:
    out = []
    for e in enclosures:
        out.extend(e.cell.split(e.split_axis(widths)))
    return out


def _volume(cell: Cell, extent: np.ndarray) -> float:
    """The cell's share of the region's volume (coordinates of zero extent left out)."""
    b = cell.bounds
    share = np.where(extent > 0.0, (b[:, 1] - b[:, 0]) / np.where(extent > 0, extent, 1.0), 1.0)
    return float(np.prod(share))


def frozen_counterexample(
    family: AffineFamily, source: MismatchSource, cells: list[Cell], n_points: int = 16,
    seed: int = 0,
) -> dict | None:  # fmt: skip
    """The most unstable frozen point found at the centres and ``n_points`` random
    orientations of ``cells`` (each with the cell's model coordinates at their centre, at the
    lower corner and at the upper corner, and every inertia vertex): its orientation, model and
    growth; None if all are stable.

    Parameters
    ----------
    family : AffineFamily
        The error dynamics, affine in Δ.
    source : MismatchSource
        Its float ``evaluate`` gives Δ at the points and inertia vertices (a cell where it
        raises ``WorkspaceError`` is skipped).
    cells : list of Cell
        The cells searched.
    n_points : int
        Random orientations per cell beside its centre.
    seed : int
        Seed of the random orientations.

    Returns
    -------
    dict or None
        ``x_deg``, ``model`` (the box's labels and their values, ``MismatchBox.point``) and
        ``growth`` (spectral abscissa, or spectral radius - 1 for a discrete family; >= 0) of
        the worst point.
    """
    rng = np.random.default_rng(seed)
    vertices = source.box.vertices()
    best = None
    for cell in cells:
        b = cell.bounds
        x = np.vstack([cell.centre[:3], cell.sample(n_points, rng)[:, :3]])
        points = np.vstack([
            np.column_stack([x, np.broadcast_to(model, (len(x), len(model)))])
            for model in (cell.centre[3:], b[3:, 0], b[3:, 1])
        ])  # fmt: skip
        try:
            d = source.evaluate(points)
        except WorkspaceError:
            continue
        for v, vertex in enumerate(vertices):
            growth = frozen_instability(family.at(d[:, v])).reshape(family.base.shape[0], -1)
            worst = growth.max(axis=0)
            k = int(np.argmax(worst))
            if worst[k] >= 0.0 and (best is None or worst[k] > best["growth"]):
                best = {
                    "x_deg": np.degrees(points[k, :3]).round(4).tolist(),
                    "model": source.box.point(points[k, 3:], vertex),
                    "growth": float(worst[k]),
                }
    return best


def cover(
    name: str,
    region: str,
    cells: list[Cell],
    family: AffineFamily,
    source: MismatchSource,
    radius: float = 1.0,
    certificate: Callable[[list[Enclosure]], tuple[np.ndarray, list]] | None = None,
    max_cells: int = 20000,
    max_depth: int = 8,
    time_budget_s: float = 120.0,
    quiet: bool = True,
) -> CoveringResult:
    """Branch and bound: enclose the cells, find the certificate (default: a common P over
    them, :func:`robust_lyapunov`), check every cell, split the failing and singular ones,
    repeat until all are proved, ``max_cells`` cells were enclosed, ``max_depth`` is reached,
    the time budget is spent, or a frozen counterexample is found.

    Parameters
    ----------
    name : str
        The certificate's name (in the result and the progress lines).
    region : str
        The region's name.
    cells : list of Cell
        The first grid of the region × the box's model coordinates (the box already scaled
        by ``radius``).
    family : AffineFamily
        The error dynamics, affine in Δ.
    source : MismatchSource
        The enclosures over cells and the values at points, at the inertia vertices of its
        box (already scaled by ``radius``).
    radius : float
        r, the scale of the uncertainty box the cells and the source stand for (recorded).
    certificate : callable, optional
        A fixed certificate (e.g. the sampled ellipsoid): enclosures -> (margins (N,),
        SDP records); default a common P by :func:`robust_lyapunov`.
    max_cells : int
        No split that would take the cells enclosed beyond this.
    max_depth : int
        Cells at this depth are not split.
    time_budget_s : float
        s; no further round once one more as long as the last would pass it.
    quiet : bool
        No progress line per round on stdout.
    """
    start = time.perf_counter()
    bounds = np.array([c.bounds for c in cells])
    extent = bounds[:, :, 1].max(axis=0) - bounds[:, :, 0].min(axis=0)
    widths = np.maximum((bounds[:, :, 1] - bounds[:, :, 0]).max(axis=0), 1e-12)
    log = CoveringLog()
    records: list = []
    proved: list[Enclosure] = []
    pending = source.enclose(cells)
    n_enclosed = len(pending)
    counterexample, singular_examples = None, []
    p_final = None
    round_index = 0
    while pending:
        round_index += 1
        round_start = time.perf_counter()
        everything = proved + pending
        if certificate is None:
            found = robust_lyapunov(family, everything)
            records.extend(found.records)
            margins = found.margins
            if found.P is not None:
                p_final = found.P
        else:  # a fixed certificate (e.g. the sampled ellipsoid): its margins per cell
            margins, new_records = certificate(everything)
            records.extend(new_records)
        # the margins re-check every cell, the proved ones too (the certificate changes);
        # without a certificate yet (every enclosure too wide) they are inf: all are split
        ok = margins < -MARGIN
        proved = [e for e, good in zip(everything, ok, strict=True) if good]
        failing = [e for e, good in zip(everything, ok, strict=True) if not good]
        singular = [e for e in failing if e.singular]
        log.add(
            round=round_index, cells=len(everything), proved=len(proved), failing=len(failing),
            singular=len(singular), depth=max((e.cell.depth for e in everything), default=0),
            elapsed_s=round(time.perf_counter() - start, 2),
        )  # fmt: skip
        if not quiet:
            print(f"covering {name} {region}: round {round_index}, {len(proved)} of "
                  f"{len(everything)} cells proved", flush=True)  # fmt: skip
        if not failing:
            pending = []
            break
        # the counterexample search looks at the worst failing cells (reachable ones)
        searched = sorted(
            (k for k, e in enumerate(everything) if not ok[k] and not e.singular),
            key=lambda k: -margins[k],
        )[:SEARCHED_CELLS]
        counterexample = frozen_counterexample(
            family, source, [everything[k].cell for k in searched]
        )
        if counterexample is not None:
            pending = failing
            break
        splittable = [e for e in failing if e.cell.depth < max_depth]
        # stop if one more round as long as the last one would not fit in the budget
        now = time.perf_counter()
        out_of_time = now - start + (now - round_start) > time_budget_s
        if not splittable or out_of_time or n_enclosed + 2 * len(splittable) > max_cells:
            pending = failing
            break
        kept = [e for e in failing if e.cell.depth >= max_depth]
        children = _split_all(splittable, widths)
        pending = kept + source.enclose(children)
        n_enclosed += len(children)
    open_cells = [e for e in pending if not e.singular] if pending else []
    singular_cells = [e for e in pending if e.singular] if pending else []
    for e in singular_cells[:3]:
        singular_examples.append({
            "lower_deg": np.degrees(e.cell.lower).round(3).tolist(),
            "upper_deg": np.degrees(e.cell.upper).round(3).tolist(),
            "model_bounds": {
                label: list(e.cell.limits[3 + j])
                for j, label in enumerate(source.box.labels[: source.box.n_coordinates])
            },
            "reason": e.reason,
        })  # fmt: skip
    proved_volume = sum(_volume(e.cell, extent) for e in proved)
    largest = max((e.largest_radius for e in proved), default=np.nan)
    return CoveringResult(
        name, region, radius, source.box.describe(), source.method,
        proved=not open_cells and not singular_cells and counterexample is None,
        n_proved=len(proved), n_open=len(open_cells), n_singular=len(singular_cells),
        max_depth=max((e.cell.depth for e in proved + (pending or [])), default=0),
        largest_radius=float(largest), proved_volume=float(proved_volume),
        counterexample=counterexample, singular_examples=singular_examples,
        time_s=time.perf_counter() - start, records=records, log=log.rows, P=p_final,
    )  # fmt: skip
