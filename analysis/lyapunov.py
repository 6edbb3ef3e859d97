"""Lyapunov analysis of the proposed controller (PC / STBC), Eqs. (42)-(55) of the paper.

Conventions (scenarios.md): e = x_d - x, z1 = -e, z2 = -edot, z̄ = z2 + B z1 (Eq. (47) with
phi(z1) = -B z1), h = P z̄, E = etâ - eta, and the error dynamics of Eqs. (42)-(43)

    z1dot = z2,   z2dot = -Kd z2 - Kp z1 + delta_a + eta,

in which eta (Eq. (38): xddot = a_r + eta) is *defined* as the residual of Eq. (43). From
these, exactly (no assumption)::

    z̄dot = (B - Kd) z̄ + N z1 + delta_a + eta,   N = Kd B - Kp - B²,
    V_C = ½ z1ᵀz1 + z̄ᵀP z̄ + ½ Eᵀ Ga⁻¹ E                                     # Eq. (51)
    V̇_C = -z1ᵀB z1 + z1ᵀz̄ + 2 z̄ᵀP(B - Kd) z̄ + 2 z̄ᵀP N z1 + 2hᵀ(delta_a + eta)
          + Eᵀ Ga⁻¹ (etâdot - etȧ).

With the adaptation law etâdot = 2 Ga h (Eq. (54)) and the "proof" variant
delta_a = -h - etâ the h-E terms cancel and V̇_C = ζᵀ M ζ + Pi, ζ = (z1, z̄),
Pi = -Eᵀ Ga⁻¹ etȧ (the term of Assumption 2); the "literal" variant
delta_a = -h - etâ ⊙ s(h) leaves 2 Σ_j etâ_j h_j (1 - s_j(h)) on top. M is built by
:func:`vdot_quadratic_form`; it is *not* the form the paper prints in Eq. (55), which
drops -z1ᵀB z1 and z1ᵀz̄ and turns +z̄ᵀ(BᵀP + PB) z̄ into -z̄ᵀΥ z̄ (see
:func:`printed_vdot_quadratic_form`).

Eq. (50) as printed, BᵀP + PBᵀ = -Υ, has no positive-definite solution for a positive
definite B (:func:`analyze_printed_equation`); the toolkit solves the corrected
(-B)ᵀP + P(-B) = -Υ with ``rspm_drake.control.laws.solve_backstepping_lyapunov`` (the one
solver, which also gives ``PcGains.P``); :func:`check_backstepping_lyapunov` records its
residual and eigenvalues for the report.

The gains are ``rspm_drake.control.laws.PcGains`` (their ``variant`` says which delta_a the
law uses), and a_r is the registry's ``LAWS["pc"].acceleration`` (the acceleration the
law's tick commands), so the analysis checks the law the controllers run.

Numpy/scipy only, no Drake types.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_sylvester

from rspm_drake.control import laws as control_laws
from rspm_drake.control.laws import Desired, PcGains
from rspm_drake.errors import ParameterError


# -- input checks ----------------------------------------------------------------------------
def _square(name: str, value, size: int | None = None) -> np.ndarray:
    matrix = np.asarray(value, dtype=float)
    if matrix.ndim == 0 and size is not None:
        matrix = float(matrix) * np.eye(size)
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1]:
        raise ParameterError(f"{name} has shape {matrix.shape}; expected a square matrix")
    if size is not None and matrix.shape[0] != size:
        raise ParameterError(f"{name} has shape {matrix.shape}; expected ({size}, {size})")
    if not np.all(np.isfinite(matrix)):
        raise ParameterError(f"{name} = {matrix.tolist()} is not finite")
    return matrix


def _symmetric_positive_definite(name: str, value, size: int | None = None) -> np.ndarray:
    matrix = _square(name, value, size)
    scale = max(np.abs(matrix).max(), 1.0)
    if np.abs(matrix - matrix.T).max() > 1e-12 * scale:
        raise ParameterError(f"{name} = {matrix.tolist()} is not symmetric")
    smallest = np.linalg.eigvalsh(matrix).min()
    if smallest <= 0.0:
        raise ParameterError(
            f"{name} has smallest eigenvalue {smallest:g}; expected a positive definite matrix"
        )
    return 0.5 * (matrix + matrix.T)


# -- Eq. (50), corrected ----------------------------------------------------------------------
@dataclass(frozen=True)
class LyapunovSolution:
    """P of the corrected Eq. (50), (-B)ᵀP + P(-B) = -Υ, with its checks.

    Attributes
    ----------
    P : (n, n) symmetric solution.
    residual : max ``|(-B)ᵀP + P(-B) + Υ|`` (absolute).
    relative_residual : residual / max ``|Υ|``.
    eigenvalues : eigenvalues of P (ascending).
    positive_definite : every eigenvalue > 0.
    """

    P: np.ndarray
    residual: float
    relative_residual: float
    eigenvalues: np.ndarray
    positive_definite: bool


def _corrected_residual(b: np.ndarray, p: np.ndarray, upsilon: np.ndarray) -> np.ndarray:
    return (-b).T @ p + p @ (-b) + upsilon


def check_backstepping_lyapunov(backstepping, upsilon) -> LyapunovSolution:
    """P of the corrected Eq. (50), (-B)ᵀP + P(-B) = -Υ, for any B and Υ, with its checks.

    The solve is ``rspm_drake.control.laws.solve_backstepping_lyapunov`` (the solver behind
    ``PcGains.P``); this wrapper checks the inputs, then records the residual and the
    eigenvalues of P. The printed Eq. (50) has no positive-definite solution
    (:func:`analyze_printed_equation`); the design needs the Hurwitz matrix -B
    (scenarios.md). With B = 10 I, Υ = 20 I, P = Υ / (2B) = I.

    Parameters
    ----------
    backstepping : (n, n) or scalar
        B of Eqs. (44)-(46), 1/s; every eigenvalue must have a positive real part.
    upsilon : (n, n) or scalar
        Υ, symmetric positive definite.

    Raises
    ------
    ParameterError
        -B is not Hurwitz, Υ is not symmetric positive definite, or P fails its checks.
    """
    b = _square("B", backstepping, None if np.ndim(backstepping) else 3)
    upsilon = _symmetric_positive_definite("Upsilon", upsilon, b.shape[0])
    p = np.array(control_laws.solve_backstepping_lyapunov(b, upsilon))
    residual = float(np.abs(_corrected_residual(b, p, upsilon)).max())
    eigenvalues = np.linalg.eigvalsh(p)
    return LyapunovSolution(
        P=p,
        residual=residual,
        relative_residual=residual / float(np.abs(upsilon).max()),
        eigenvalues=eigenvalues,
        positive_definite=bool(eigenvalues.min() > 0.0),
    )


# -- Eq. (50) as printed ------------------------------------------------------------------------
@dataclass(frozen=True)
class PrintedEquationAnalysis:
    """Whether the printed Eq. (50), BᵀX + XBᵀ = -Υ, has a symmetric positive-definite X.

    Attributes
    ----------
    unique : the linear map X -> BᵀX + XBᵀ is invertible (λ_i(B) + λ_j(B) ≠ 0 for all i, j).
    solution : the unique solution X (None when the map is singular).
    symmetric_error : max ``|X - Xᵀ|`` / max ``|X|`` of that solution.
    eigenvalues : eigenvalues of the symmetric part of X.
    has_pd_solution : whether any symmetric positive-definite solution exists.
    argument : the reason, in words (the proof used).
    sdp : the SDP record when the map is singular and an SDP decided (else None).
    """

    unique: bool
    solution: np.ndarray | None
    symmetric_error: float
    eigenvalues: np.ndarray
    has_pd_solution: bool
    argument: str
    sdp: object | None = None


def analyze_printed_equation(backstepping, upsilon) -> PrintedEquationAnalysis:
    """Decide whether Eq. (50) as printed, BᵀX + XBᵀ = -Υ, has a positive-definite solution.

    The proof for a positive-definite B (xᵀBx > 0 for x ≠ 0, B not necessarily symmetric):
    a symmetric solution X also satisfies the transposed equation XB + BX = -Υ; adding the
    two gives S X + X S = -Υ with S = (B + Bᵀ)/2 ≻ 0. In S's eigenbasis (S = U Λ Uᵀ) that is
    X̃_ij = -Ῡ_ij / (λ_i + λ_j), the Hadamard product of -Ῡ ≺ 0 with the Cauchy matrix
    [1/(λ_i + λ_j)] ≻ 0, hence X ≺ 0 by the Schur product theorem (the Lyapunov inertia
    theorem for the anti-Hurwitz S). So no positive-definite X exists.

    Numerically: when λ_i(B) + λ_j(B) ≠ 0 for all i, j (always so for B positive definite)
    the solution is unique; it is computed (scipy ``solve_sylvester``) and tested for
    symmetry and definiteness. When the map is singular an SDP (maximise t with X ⪰ tI under
    the linear equation, Clarabel) decides, and its answer is re-checked.

    Raises
    ------
    ParameterError
        Non-square or non-finite B, Υ not symmetric positive definite.
    """
    b = _square("B", backstepping, None if np.ndim(backstepping) else 3)
    n = b.shape[0]
    upsilon = _symmetric_positive_definite("Upsilon", upsilon, n)
    eig_b = np.linalg.eigvals(b)
    pair_sums = np.abs(eig_b[:, None] + eig_b[None, :])
    scale_b = max(np.abs(eig_b).max(), 1e-300)
    symmetric_part = 0.5 * (b + b.T)
    sym_eigs = np.linalg.eigvalsh(symmetric_part)
    if pair_sums.min() > 1e-10 * scale_b:
        x = solve_sylvester(b.T, b.T, -upsilon)
        sym_err = float(np.abs(x - x.T).max() / max(np.abs(x).max(), 1e-300))
        eigs = np.linalg.eigvalsh(0.5 * (x + x.T))
        symmetric = sym_err < 1e-9
        has_pd = bool(symmetric and eigs.min() > 0.0)
        found = (
            f"the unique solution has eigenvalues {np.round(eigs, 6).tolist()}"
            if symmetric
            else f"the unique solution is not symmetric (relative asymmetry {sym_err:.2g}), so "
            "no symmetric solution exists"
        )
        if sym_eigs.min() > 0.0:
            reason = (
                f"{found}; and since B is positive definite, any symmetric solution X would "
                "satisfy S X + X S = -Υ with S = sym(B) ≻ 0, which forces X ≺ 0 (Lyapunov "
                "inertia theorem)"
            )
        else:
            reason = found
        return PrintedEquationAnalysis(True, x, sym_err, eigs, has_pd, reason)
    return _printed_equation_by_sdp(b, upsilon)


def _printed_equation_by_sdp(b: np.ndarray, upsilon: np.ndarray) -> PrintedEquationAnalysis:
    """Singular map: maximise t subject to BᵀX + XBᵀ = -Υ, X = Xᵀ ⪰ tI, t <= 1."""
    import cvxpy as cp

    from rspm_drake.analysis.sdp import solve_recorded

    n = b.shape[0]
    x = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    scale = float(np.abs(upsilon).max())
    problem = cp.Problem(
        cp.Maximize(t),
        [b.T @ x + x @ b.T == -upsilon / scale, x >> t * np.eye(n), t <= 1.0],
    )

    def recheck():
        if x.value is None:
            return np.inf
        xv = x.value * scale
        equation = np.abs(b.T @ xv + xv @ b.T + upsilon).max() / scale
        return max(equation, -np.linalg.eigvalsh(xv).min())

    record = solve_recorded(problem, "printed Eq. (50): max t, X ⪰ tI", recheck)
    feasible = record.status == "optimal" and t.value is not None and t.value > 1e-7
    xv = None if x.value is None else x.value * scale
    eigs = np.linalg.eigvalsh(xv) if xv is not None else np.array([np.nan])
    has_pd = bool(feasible and record.recheck < 1e-7)
    reason = (
        "the map X -> BᵀX + XBᵀ is singular; the SDP max t s.t. X ⪰ tI gave "
        f"status {record.status}, t* = {t.value if t.value is not None else float('nan'):.3g}"
    )
    return PrintedEquationAnalysis(False, xv, 0.0, eigs, has_pd, reason, record)


# -- the PC's law, from rspm_drake.control.laws ---------------------------------------------------
def _desired_rows(x_d, xdot_d, xddot_d, n: int):
    return [Desired(x_d[k], xdot_d[k], xddot_d[k]) for k in range(n)]


def unit_direction_rows(h, epsilon: float) -> np.ndarray:
    """s(h) of Eq. (53) (``control_laws.unit_direction``) for each row of an (N, 3) log."""
    h = np.asarray(h, dtype=float)
    return np.array([control_laws.unit_direction(row, epsilon) for row in h]).reshape(h.shape)


# -- Eq. (51) and its derivative ----------------------------------------------------------------
def composite_lyapunov(gains: PcGains, z1, z2, eta_hat, eta) -> np.ndarray:
    """V_C of Eq. (51) for one state ((3,) arrays) or a log ((N, 3) arrays).

    Parameters
    ----------
    gains : PcGains
        The PC's gains: B (``backstepping``), P and Ga (``adaptation``).
    z1 : (3,) or (N, 3) array
        x - x_d = -e, rad.
    z2 : (3,) or (N, 3) array
        xdot - xdot_d = -edot, rad/s.
    eta_hat : (3,) or (N, 3) array
        The adaptive estimate etâ, rad/s².
    eta : (3,) or (N, 3) array
        The uncertainty eta of Eq. (38), rad/s².

    Returns
    -------
    float or (N,) array
    """
    z1, z2 = np.asarray(z1, float), np.asarray(z2, float)
    z_bar = z2 + z1 @ gains.backstepping.T
    error = np.asarray(eta_hat, float) - np.asarray(eta, float)
    ga_inv = np.linalg.inv(gains.adaptation)
    return (
        0.5 * np.sum(z1 * z1, axis=-1)
        + np.sum(z_bar * (z_bar @ gains.P.T), axis=-1)
        + 0.5 * np.sum(error * (error @ ga_inv.T), axis=-1)
    )


def _coupling(gains: PcGains) -> np.ndarray:
    b = gains.backstepping
    return gains.kd @ b - gains.kp - b @ b  # N of z̄dot = (B - Kd) z̄ + N z1 + ...


def _sym(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.T)


def vdot_quadratic_form(gains: PcGains) -> np.ndarray:
    """M (6, 6) with V̇_C = ζᵀ M ζ + Pi, ζ = (z1, z̄), for the proof variant and Eq. (54).

    M = [[-sym(B), ½ I + NᵀP], [·, sym(2P(B - Kd)) - 2P²]], N = Kd B - Kp - B². The paper's
    claim V̇_C < 0 (Assumption 1, Pi = 0) needs M ≺ 0.
    """
    p, b = gains.P, gains.backstepping
    m12 = 0.5 * np.eye(3) + _coupling(gains).T @ p
    m22 = _sym(2.0 * p @ (b - gains.kd)) - 2.0 * p @ p
    return np.block([[-_sym(b), m12], [m12.T, m22]])


def printed_vdot_quadratic_form(gains: PcGains) -> np.ndarray:
    """The quadratic form of Eq. (55) as printed (without Pi), in ζ = (z1, z̄):

    -2 z̄ᵀP (Kd z2 + (Kp + B²) z1) - 2hᵀh - z̄ᵀΥ z̄ with z2 = z̄ - B z1.
    """
    p = gains.P
    m12 = _coupling(gains).T @ p
    m22 = -_sym(2.0 * p @ gains.kd) - 2.0 * p @ p - gains.upsilon
    return np.block([[np.zeros((3, 3)), m12], [m12.T, m22]])


@dataclass(frozen=True)
class QuadraticFormVerdict:
    """Definiteness of a quadratic form ζᵀMζ in ζ = (z1, z̄), with a witness state.

    ``witness_e`` and ``witness_edot`` are the tracking errors (e = -z1, edot = -z2) of the
    unit-norm ζ that maximises ζᵀMζ; ``witness_value`` = that maximum (> 0: V_C increases).
    """

    eigenvalues: np.ndarray
    negative_definite: bool
    witness_e: np.ndarray
    witness_edot: np.ndarray
    witness_value: float


def classify_quadratic_form(gains: PcGains, matrix: np.ndarray) -> QuadraticFormVerdict:
    """Eigenvalues of M and the state that makes ζᵀMζ largest."""
    eigenvalues, vectors = np.linalg.eigh(_sym(matrix))
    zeta = vectors[:, -1]
    z1, z_bar = zeta[:3], zeta[3:]
    z2 = z_bar - gains.backstepping @ z1
    return QuadraticFormVerdict(
        eigenvalues=eigenvalues,
        negative_definite=bool(eigenvalues.max() < 0.0),
        witness_e=-z1,
        witness_edot=-z2,
        witness_value=float(eigenvalues[-1]),
    )


def decoupling_kp(gains: PcGains) -> np.ndarray:
    """The Kp that cancels M's cross block: NᵀP = -½ I, i.e. Kp = Kd B - B² + ½ P⁻¹ (for
    symmetric commuting gains). With it M is block diagonal and negative definite whenever
    sym(2P(B - Kd)) - 2P² ≺ 0."""
    b = gains.backstepping
    return gains.kd @ b - b @ b + 0.5 * np.linalg.inv(gains.P)


# -- V_C along a log ----------------------------------------------------------------------------
VDOT_TERMS = ("quadratic", "literal_leftover", "pi", "residual")


@dataclass(frozen=True)
class DecreaseReport:
    """Where V_C of Eq. (51) decreases along a log, and why it does not elsewhere.

    Attributes
    ----------
    t : (N,) s.
    V : (N,) V_C.
    V_dot : (N,) dV_C/dt by central differences of V along the log.
    terms : name -> (N,) array; V_dot = quadratic + literal_leftover + pi + residual:
        quadratic = ζᵀMζ (:func:`vdot_quadratic_form`), literal_leftover =
        2 Σ etâ_j h_j (1 - s_j(h)) (zero for the proof variant), pi = -Eᵀ Ga⁻¹ etȧ
        (Assumption 2), residual = the rest (measurement noise, the discrete adaptation
        update, finite differences).
    increasing : (N,) bool, V_dot > tolerance.
    tolerance : the threshold used.
    intervals : list of (t_start, t_end, dominant term) where V_C increases; the dominant
        term is the one with the largest positive integral over the interval.
    fraction_increasing : share of the log's duration with V_dot > tolerance.
    """

    t: np.ndarray
    V: np.ndarray
    V_dot: np.ndarray
    terms: dict
    increasing: np.ndarray
    tolerance: float
    intervals: list
    fraction_increasing: float

    def summary(self) -> str:
        if not self.intervals:
            return "V_C is non-increasing along the whole log"
        dominant = {}
        for t0, t1, name in self.intervals:
            dominant[name] = dominant.get(name, 0.0) + (t1 - t0)
        parts = ", ".join(f"{name} {duration:.3g} s" for name, duration in dominant.items())
        return (
            f"V_C increases on {len(self.intervals)} interval(s), "
            f"{100 * self.fraction_increasing:.1f} % of the time (dominant term: {parts})"
        )


def _intervals(t: np.ndarray, mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(edges[0::2], edges[1::2], strict=True)]


def lyapunov_decrease(
    t,
    z1,
    z2,
    eta_hat,
    eta,
    gains: PcGains | None = None,
    tolerance: float | None = None,
) -> DecreaseReport:
    """V_C (Eq. (51)) along a log and where it decreases, with its derivative decomposed.

    Parameters
    ----------
    t : (N,) strictly increasing times, s.
    z1, z2 : (N, 3) x - x_d and xdot - xdot_d (rad, rad/s) of the plant's state.
    eta_hat : (N, 3) the adaptive estimate etâ the law used (rad/s²).
    eta : (N, 3) the uncertainty eta of Eq. (38), e.g. xddot - a_r (rad/s²).
    gains : the PC's ``PcGains`` (Table III defaults if None); ``gains.variant`` says
        which delta_a the run used.
    tolerance : V_dot above this counts as an increase (default 1e-6 · max ``|V_dot|``, so
        round-off of a decreasing V_C does not count).

    Raises
    ------
    ValueError
        Shapes differ, t not strictly increasing, fewer than 3 samples, or non-finite data.
    """
    gains = gains or PcGains()
    t = np.asarray(t, dtype=float)
    arrays = [np.asarray(a, dtype=float) for a in (z1, z2, eta_hat, eta)]
    names = ("z1", "z2", "eta_hat", "eta")
    if t.ndim != 1 or t.size < 3 or np.any(np.diff(t) <= 0.0):
        raise ValueError("t must be a strictly increasing 1-D array with at least 3 samples")
    for name, a in zip(names, arrays, strict=True):
        if a.shape != (t.size, 3):
            raise ValueError(f"{name} has shape {a.shape}; expected ({t.size}, 3)")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} has non-finite values")
    z1, z2, eta_hat, eta = arrays

    v = composite_lyapunov(gains, z1, z2, eta_hat, eta)
    v_dot = np.gradient(v, t)
    z_bar = z2 + z1 @ gains.backstepping.T
    h = z_bar @ gains.P  # h = Pᵀ z̄ (Eq. (52)), row-wise
    zeta = np.hstack([z1, z_bar])
    quadratic = np.einsum("ni,ij,nj->n", zeta, vdot_quadratic_form(gains), zeta)
    if gains.variant == "literal":
        direction = unit_direction_rows(h, gains.epsilon)
        leftover = 2.0 * np.sum(eta_hat * h * (1.0 - direction), axis=1)
    else:
        leftover = np.zeros_like(v)
    error = eta_hat - eta
    eta_dot = np.gradient(eta, t, axis=0)
    pi = -np.sum(error * (eta_dot @ np.linalg.inv(gains.adaptation).T), axis=1)
    residual = v_dot - quadratic - leftover - pi
    terms = {"quadratic": quadratic, "literal_leftover": leftover, "pi": pi, "residual": residual}

    if tolerance is None:
        tolerance = 1e-6 * max(float(np.abs(v_dot).max()), 1e-300)
    increasing = v_dot > tolerance
    intervals = []
    dt = np.gradient(t)
    for a, b in _intervals(t, increasing):
        window = slice(a, b + 1)
        share = {
            name: float(np.sum(np.maximum(terms[name][window], 0.0) * dt[window]))
            for name in VDOT_TERMS
        }
        intervals.append((float(t[a]), float(t[b]), max(share, key=share.get)))
    duration = float(t[-1] - t[0])
    fraction = float(np.sum(dt[increasing]) / duration) if duration > 0 else 0.0
    return DecreaseReport(t, v, v_dot, terms, increasing, float(tolerance), intervals, fraction)


def decrease_along_run(
    t,
    x,
    xdot,
    x_d,
    xdot_d,
    xddot_d,
    eta_hat,
    gains: PcGains | None = None,
    measured=None,
    tolerance: float | None = None,
    difference: str = "forward",
) -> DecreaseReport:
    """:func:`lyapunov_decrease` from a PC run's log in task-space quantities.

    z1 = x - x_d, z2 = xdot - xdot_d of the plant's state (x, xdot); a_r of Eq. (37)
    (the registry's ``LAWS["pc"].acceleration``, the law's own) at the state the law saw
    (``measured`` (N, 6) = (x, xdot) with noise if given, else the plant's) with the etâ it
    used; eta = xddot - a_r (Eq. (38)), so that measurement noise ends in the residual term.
    xddot from the plant's xdot: "forward" differences (the mean acceleration over
    [t_k, t_k+1), exact for a zero-order-hold law whose torque acts from its tick t_k on; the
    last sample repeats) or "central" (np.gradient, for logs of a continuous law). All arrays
    (N, 3) at the times t (N,); rad, rad/s, rad/s².

    Parameters
    ----------
    t : (N,) array
        Strictly increasing times, s.
    x, xdot : (N, 3) array
        The plant's state, rad and rad/s.
    x_d, xdot_d, xddot_d : (N, 3) array
        The desired trajectory, rad, rad/s and rad/s².
    eta_hat : (N, 3) array
        The etâ the law used at each sample, rad/s² (e.g.
        ``model_validation.run_estimate(result).eta_hat``).
    gains : PcGains, optional
        The PC's gains (Table III defaults if None); ``gains.variant`` says which delta_a
        the run used.
    measured : (N, 6) array, optional
        The (x, xdot) the law saw.
    tolerance : float, optional
        As :func:`lyapunov_decrease`'s.
    difference : str
        "forward" or "central", as above.

    Raises
    ------
    ValueError
        ``measured`` of another shape, or the checks of :func:`lyapunov_decrease` fail.
    ParameterError
        ``difference`` is neither "forward" nor "central".
    """
    gains = gains or PcGains()
    t = np.asarray(t, dtype=float)
    x, xdot, x_d, xdot_d, xddot_d, eta_hat = (
        np.asarray(a, dtype=float) for a in (x, xdot, x_d, xdot_d, xddot_d, eta_hat)
    )
    seen = np.hstack([x, xdot]) if measured is None else np.asarray(measured, dtype=float)
    if seen.shape != (t.size, 6):
        raise ValueError(f"measured has shape {seen.shape}; expected ({t.size}, 6)")
    desired = _desired_rows(x_d, xdot_d, xddot_d, t.size)
    acceleration = control_laws.get_law("pc").acceleration
    a_r = np.array(
        [
            acceleration(gains, seen[k, :3], seen[k, 3:], desired[k], eta_hat[k])
            for k in range(t.size)
        ]
    ).reshape(t.size, 3)
    if difference == "forward":
        xddot = np.diff(xdot, axis=0) / np.diff(t)[:, None]
        xddot = np.vstack([xddot, xddot[-1:]])
    elif difference == "central":
        xddot = np.gradient(xdot, t, axis=0)
    else:
        raise ParameterError(f"difference = {difference!r}; expected 'forward' or 'central'")
    eta = xddot - a_r
    return lyapunov_decrease(t, x - x_d, xdot - xdot_d, eta_hat, eta, gains, tolerance)
