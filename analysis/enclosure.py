"""Rigorous enclosures of the mismatch Δ = H⁻¹Ĥ over cells of orientation × model box.

A proof, not an estimate. The compiled kernels of ``rspm_drake.model.kernels`` are written on
plain scalar arithmetic (tuples, + - * /, sin, cos, sqrt), so their Python source, re-bound to
``Taylor`` numbers, evaluates H, Ĥ and Δ over whole cells with guaranteed bounds: the one
implementation of the dynamics is used, nothing is re-derived here.

A ``Taylor`` number is a second-order Taylor model over a batch of cells: for every point z
of cell n (z = (phi, theta, psi, s_k), ξ = (z - centre) / half-width in [-1, 1]^4)

    q(z) = c_n + Σ_j g_nj ξ_j + Σ_{j<=k} q_njk ξ_j ξ_k + r,   ``|r|`` <= e_n.

Every operation keeps this true: polynomial parts to second order exactly, the third- and
higher-order terms bounded by Lagrange remainders over the operand's whole range, and every
floating-point rounding (IEEE 754 round-to-nearest, relative error <= 2^-53 per operation)
bounded and added to e. Sines and cosines at the centres come from python-flint's arb balls
(rigorous); sqrt and division are correctly rounded in IEEE arithmetic. Quadratic terms cancel
exactly, so sums of large terms (the bodies' shares of J^T M J) keep tight bounds; the
overestimation shrinks with the cube of the cell. The numbers are numpy arrays over the
cells, so one pass through the kernels encloses a thousand cells.

Two enclosures of D are intersected per entry: the direct one, D(X, S) in Taylor numbers, and
the slope form I + [s - 1] K with K = H⁻¹ ∂Ĥ/∂s over X × hull(1, S) (``ScaleDual`` carries
the derivative by s through the kernels), whose error vanishes at the nominal model.

The inertia scale s_I needs no cells: every mass and inertia of the controller's model is
multiplied by s_I (``perturbed``) and H is linear in them, so Ĥ(x, s_I, s_k) =
s_I Ĥ(x, 1, s_k) and Δ = s_I D(x, s_k), D = H⁻¹ Ĥ(x, 1, s_k). Over s_I in [a, b] the set of Δ
is the convex hull of the two end points; the LMIs, affine in Δ, are checked at both.

A cell where the bounds cannot exclude an unreachable orientation (no real root of Eq. (4)
for some limb) or a singular pose (a division by a range containing zero: J_theta,
det J_sigma, det H) is reported as such and never given an enclosure.
"""

from __future__ import annotations

import functools
import math
import types
from dataclasses import dataclass

import numpy as np
from flint import arb

from rspm_drake.errors import ParameterError
from rspm_drake.model import kernels as kern
from rspm_drake.model.dynamics import inertia_mismatch, task_space_dynamics_batch
from rspm_drake.model.params import RobotParams, perturbed

# Indices of the packed base parameters that ``perturbed`` scales by the kinematic scale:
# alpha1, alpha2, gamma, eta_2, eta_3 (layout in rspm_drake.model.kernels).
KINEMATIC_INDICES = (0, 1, 2, 4, 5)
N_BASE = 44
N_VARIABLES = 4  # phi, theta, psi, kinematic scale
UNIT_ROUNDOFF = 2.0**-53
_ROUND = 16 * UNIT_ROUNDOFF  # >= the relative rounding of a few chained IEEE operations
_INFLATE = 1.0 + 64 * UNIT_ROUNDOFF  # applied to every computed bound (rounded up)
_TINY = 1e-300  # underflow
# quadratic monomials ξ_j ξ_k, j <= k
_PAIRS_J, _PAIRS_K = np.triu_indices(N_VARIABLES)
_SQUARES = _PAIRS_J == _PAIRS_K

# why a cell is refused (first reason wins)
REACHABLE, UNREACHABLE, SINGULAR = 0, 1, 2
REASONS = {
    UNREACHABLE: "the bounds cannot exclude an unreachable orientation (a limb without a real "
    "root of Eq. (4)) in the cell",
    SINGULAR: "the bounds cannot exclude a singular pose (a division by a range containing "
    "zero, or the square root of one reaching below zero) in the cell",
}


class _Flags:
    """Per cell: why its evaluation is not valid (REACHABLE while it is)."""

    def __init__(self, n: int):
        self.reason = np.zeros(n, dtype=np.int64)

    def mark(self, where: np.ndarray, reason: int) -> None:
        self.reason[(self.reason == REACHABLE) & where] = reason


# -- second-order Taylor models over a batch of cells --------------------------------------------
def _square_terms(g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
    """Coefficients of ξ_j ξ_k (j <= k) in (Σ g1_j ξ_j)(Σ g2_k ξ_k), (10, N)."""
    same = g1[_PAIRS_J] * g2[_PAIRS_K]
    return np.where(_SQUARES[:, None], same, same + g1[_PAIRS_K] * g2[_PAIRS_J])


class Taylor:
    """A second-order Taylor model over a batch of N cells (see the module docstring).

    c (N,), g (4, N), q (10, N), e (N,) >= 0; ``flags`` records cells whose evaluation is
    refused. Arithmetic with Taylor numbers and Python/numpy floats: + - * / ** 2, sin, cos,
    sqrt; comparisons answer True and mark every cell where the answer is not certain (the
    kernels' only branches guard unreachable poses, so a refused cell is never certified).
    """

    __slots__ = ("_linear", "_quadratic", "c", "e", "flags", "g", "q")
    __array_ufunc__ = None  # numpy defers to the reflected operators below

    def __init__(self, c, g, q, e, flags):
        self.c, self.g, self.q, self.e, self.flags = c, g, q, e, flags
        self._linear = self._quadratic = None

    @classmethod
    def variable(cls, lower, upper, index: int, flags: _Flags) -> Taylor:
        """z_index over [lower, upper] per cell (arrays (N,)): centre + half ξ_index, the
        half-width rounded up so the model covers the cell.

        Parameters
        ----------
        lower, upper : (N,) array
            The coordinate's bounds on each cell (rad for an angle, the kinematic scale
            itself for s_k).
        index : int
            Which coordinate: 0, 1, 2 for phi, theta, psi, 3 for s_k.
        flags : _Flags
            The batch's record of refused cells, shared by all its Taylor numbers.
        """
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        c = 0.5 * (lower + upper)
        half = np.maximum(upper - c, c - lower)
        half = np.nextafter(np.nextafter(half, np.inf), np.inf)
        n = c.size
        g = np.zeros((N_VARIABLES, n))
        g[index] = half
        return cls(c, g, np.zeros((_PAIRS_J.size, n)), np.zeros(n), flags)

    @classmethod
    def constant(cls, value: float, flags: _Flags) -> Taylor:
        n = flags.reason.size
        return cls(
            np.full(n, float(value)), np.zeros((N_VARIABLES, n)),
            np.zeros((_PAIRS_J.size, n)), np.zeros(n), flags,
        )  # fmt: skip

    # bounds -------------------------------------------------------------------------------
    def linear_bound(self) -> np.ndarray:
        """Σ_j ``|g_j|`` per cell (cached)."""
        if self._linear is None:
            self._linear = np.abs(self.g).sum(axis=0)
        return self._linear

    def quadratic_bound(self) -> np.ndarray:
        """Σ ``|q_jk|`` per cell (cached)."""
        if self._quadratic is None:
            self._quadratic = np.abs(self.q).sum(axis=0)
        return self._quadratic

    def deviation(self) -> np.ndarray:
        """Upper bound of ``|q(z) - c|`` over each cell."""
        return (self.linear_bound() + self.quadratic_bound() + self.e) * _INFLATE

    def magnitude(self) -> np.ndarray:
        """Upper bound of ``|q(z)|`` over each cell."""
        return (np.abs(self.c) + self.deviation()) * _INFLATE

    def lower(self) -> np.ndarray:
        """Lower bound over each cell (the subtraction's rounding included)."""
        d = self.deviation()
        return self.c - d - _ROUND * (np.abs(self.c) + d)

    def upper(self) -> np.ndarray:
        d = self.deviation()
        return self.c + d + _ROUND * (np.abs(self.c) + d)

    # arithmetic ----------------------------------------------------------------------------
    def _new(self, c, g, q, e) -> Taylor:
        return Taylor(c, g, q, e * _INFLATE + _TINY, self.flags)

    def __add__(self, other):
        if isinstance(other, Taylor):
            rounding = _ROUND * (self.magnitude() + other.magnitude())
            return self._new(
                self.c + other.c, self.g + other.g, self.q + other.q,
                self.e + other.e + rounding,
            )  # fmt: skip
        k = float(other)
        if k == 0.0:
            return self
        rounding = _ROUND * (np.abs(self.c) + abs(k))
        return self._new(self.c + k, self.g, self.q, self.e + rounding)

    __radd__ = __add__

    def __neg__(self):
        return Taylor(-self.c, -self.g, -self.q, self.e, self.flags)

    def __pos__(self):
        return self

    def __sub__(self, other):
        return self + (-other)

    def __rsub__(self, other):
        return (-self) + other

    def __mul__(self, other):
        if not isinstance(other, Taylor):
            k = float(other)
            if k == 0.0:
                return 0.0  # exact; keeps the kernels' zero-velocity terms out of the models
            rounding = _ROUND * abs(k) * self.magnitude()
            return self._new(self.c * k, self.g * k, self.q * k, self.e * abs(k) + rounding)
        c1, c2 = self.c, other.c
        l1, l2 = self.linear_bound(), other.linear_bound()
        q1, q2 = self.quadratic_bound(), other.quadratic_bound()
        m1, m2 = self.magnitude(), other.magnitude()
        g = c1 * other.g + c2 * self.g
        q = c1 * other.q + c2 * self.q + _square_terms(self.g, other.g)
        e = (
            l1 * q2 + q1 * l2 + q1 * q2  # third and fourth order
            + self.e * m2 + other.e * (np.abs(c1) + l1 + q1)
            + _ROUND * m1 * m2
        )  # fmt: skip
        return self._new(c1 * c2, g, q, e)

    __rmul__ = __mul__

    def _compose(self, f0, f1, f2, error0, error1, error2, third) -> Taylor:
        """f(self) from f(c) = f0, f'(c) = f1, f''(c) = f2 (arrays, with absolute errors
        error0-2) and ``third`` >= ``|f'''|``/6 over each cell's range:
        f(c) + f1 δ + f2/2 δ² + R, ``|R|`` <= third ``|δ|³``, δ = L + Q + E."""
        lin, quad, err = self.linear_bound(), self.quadratic_bound(), self.e
        d = self.deviation()
        half2 = 0.5 * f2
        g = f1 * self.g
        q = f1 * self.q + half2 * _square_terms(self.g, self.g)
        rest = (quad + err) * _INFLATE
        e = (
            np.abs(f1) * err
            + np.abs(half2) * (2.0 * lin * rest + rest * rest)
            + third * d * d * d
            + error0 + error1 * d + 0.5 * error2 * d * d
            + _ROUND * (np.abs(f0) + np.abs(f1) * (lin + quad) + np.abs(half2) * lin * lin)
        )  # fmt: skip
        return self._new(f0, g, q, e)

    def reciprocal(self) -> Taylor:
        low = (np.abs(self.c) - self.deviation()) * (1.0 - _ROUND)  # min |q| over the cell
        self.flags.mark(~(low > 0.0), SINGULAR)
        with np.errstate(all="ignore"):
            f0 = 1.0 / self.c
            f1 = -f0 * f0
            f2 = 2.0 * f0 * f0 * f0
            third = 1.0 / (low * low * low * low)  # |f'''|/6 = 1/|u|^4
            third = np.where(low > 0.0, third, np.inf)
            err0, err1, err2 = (_ROUND * np.abs(f) for f in (f0, f1, f2))
            return self._compose(f0, f1, f2, err0, err1, err2, third)  # inf where flagged

    def __truediv__(self, other):
        if isinstance(other, Taylor):
            return self * other.reciprocal()
        k = float(other)
        rounding = _ROUND * self.magnitude() / abs(k)
        return self._new(self.c / k, self.g / k, self.q / k, self.e / abs(k) + rounding)

    def __rtruediv__(self, other):
        return self.reciprocal() * float(other)

    def __pow__(self, n):
        if n != 2:
            raise ParameterError(f"Taylor ** {n} is not supported; expected ** 2")
        return self * self

    def sqrt(self) -> Taylor:
        low = self.lower() * (1.0 - _ROUND)
        self.flags.mark(~(low > 0.0), SINGULAR)
        safe = np.where(low > 0.0, low, 1.0)
        c = np.where(self.c > 0.0, self.c, 1.0)
        f0 = np.sqrt(c)
        f1 = 0.5 / f0
        f2 = -0.25 / (f0 * c)
        third = np.where(low > 0.0, 1.0 / (16.0 * safe * safe * np.sqrt(safe)), np.inf)
        err0, err1, err2 = (_ROUND * np.abs(f) for f in (f0, f1, f2))
        return self._compose(f0, f1, f2, err0, err1, err2, third)

    def _trig(self, cosine: bool) -> Taylor:
        sin_c, sin_r = _arb_values(self.c, "sin")
        cos_c, cos_r = _arb_values(self.c, "cos")
        if cosine:
            f0, f1, f2 = cos_c, -sin_c, -cos_c
            e0, e1, e2 = cos_r, sin_r, cos_r
        else:
            f0, f1, f2 = sin_c, cos_c, -sin_c
            e0, e1, e2 = sin_r, cos_r, sin_r
        third = np.full(self.c.shape, 1.0 / 6.0 * _INFLATE)
        return self._compose(f0, f1, f2, e0, e1, e2, third)

    def sin(self) -> Taylor:
        return self._trig(cosine=False)

    def cos(self) -> Taylor:
        return self._trig(cosine=True)

    # comparisons: certain answers per cell, the rest marked -----------------------------------
    def _holds(self, certain: np.ndarray) -> bool:
        self.flags.mark(~certain, UNREACHABLE)
        return True

    def __gt__(self, other):
        return self._holds(self.lower() > float(other))

    def __ge__(self, other):
        return self._holds(self.lower() >= float(other))

    def __lt__(self, other):
        return self._holds(self.upper() < float(other))

    def __le__(self, other):
        return self._holds(self.upper() <= float(other))

    def __abs__(self):
        return _Magnitude(self)


class _Magnitude:
    """``|q|`` for the kernels' one use of abs, a comparison (``abs(ratio) <= 1``)."""

    def __init__(self, value: Taylor):
        self.value = value

    def __le__(self, other):
        v = self.value
        return v._holds(v.magnitude() <= float(other))

    def __lt__(self, other):
        v = self.value
        return v._holds(v.magnitude() < float(other))


class ScaleDual:
    """A Taylor number with its derivative by the kinematic scale s (``value``, ``slope``;
    either may be an exact float 0). One pass through the kernels gives Ĥ and ∂Ĥ/∂s."""

    __slots__ = ("slope", "value")
    __array_ufunc__ = None

    def __init__(self, value, slope=0.0):
        self.value, self.slope = value, slope

    def __add__(self, other):
        if isinstance(other, ScaleDual):
            return ScaleDual(self.value + other.value, self.slope + other.slope)
        return ScaleDual(self.value + other, self.slope)

    __radd__ = __add__

    def __neg__(self):
        return ScaleDual(-self.value, -self.slope)

    def __pos__(self):
        return self

    def __sub__(self, other):
        return self + (-other)

    def __rsub__(self, other):
        return (-self) + other

    def __mul__(self, other):
        if isinstance(other, ScaleDual):
            return ScaleDual(
                self.value * other.value, self.value * other.slope + self.slope * other.value
            )
        return ScaleDual(self.value * other, self.slope * other)

    __rmul__ = __mul__

    def reciprocal(self) -> ScaleDual:
        inverse = self.value.reciprocal()
        return ScaleDual(inverse, -(self.slope * (inverse * inverse)))

    def __truediv__(self, other):
        if isinstance(other, ScaleDual):
            return self * other.reciprocal()
        return ScaleDual(self.value / other, self.slope / other)

    def __rtruediv__(self, other):
        return self.reciprocal() * other

    def __pow__(self, n):
        if n != 2:
            raise ParameterError(f"ScaleDual ** {n} is not supported; expected ** 2")
        return self * self

    def sqrt(self) -> ScaleDual:
        root = self.value.sqrt()
        return ScaleDual(root, self.slope * (0.5 * root.reciprocal()))

    def sin(self) -> ScaleDual:
        return ScaleDual(self.value.sin(), self.slope * self.value.cos())

    def cos(self) -> ScaleDual:
        return ScaleDual(self.value.cos(), -(self.slope * self.value.sin()))

    def __gt__(self, other):
        return self.value > other

    def __ge__(self, other):
        return self.value >= other

    def __lt__(self, other):
        return self.value < other

    def __le__(self, other):
        return self.value <= other

    def __abs__(self):
        return abs(self.value)


def _arb_values(points: np.ndarray, function: str) -> tuple[np.ndarray, np.ndarray]:
    """function(points) (sin or cos) per element from arb balls: (value, error bound); each
    distinct point once (the parameters repeat across cells)."""
    unique, inverse = np.unique(points, return_inverse=True)
    values, errors = np.empty(unique.shape), np.empty(unique.shape)
    for i, point in enumerate(unique.tolist()):
        ball = getattr(arb(point), function)()
        mid = float(ball.mid())
        values[i] = mid
        errors[i] = float(ball.rad()) * _INFLATE + abs(mid) * UNIT_ROUNDOFF + _TINY
    return values[inverse].reshape(points.shape), errors[inverse].reshape(points.shape)


class _TaylorMath:
    """The ``math`` the kernels see when re-bound to Taylor numbers."""

    inf = math.inf
    nan = math.nan

    @staticmethod
    def sin(a):
        return a.sin()

    @staticmethod
    def cos(a):
        return a.cos()

    @staticmethod
    def sqrt(a):
        return a.sqrt()

    @staticmethod
    def atan2(y, x):  # only the kinematic-state kernels use these, never H
        raise ParameterError("atan2 is not needed for the enclosure of H; none is provided")

    hypot = atan2


class _ObjectNumpy:
    """The ``np`` the kernels see when re-bound: ``empty`` makes object arrays."""

    @staticmethod
    def empty(shape):
        return np.full(shape, 0.0, dtype=object)


def rebound_kernels(math_module=_TaylorMath, numpy_module=_ObjectNumpy) -> types.SimpleNamespace:
    """The kernels' Python source with ``math`` and ``np`` replaced (each compiled function
    re-created from its ``py_func``), calling each other in the new namespace.

    With the real ``math`` and ``numpy`` this is the kernels in plain Python (a test checks it
    equals the compiled code); with the defaults it evaluates over ``Taylor`` numbers.
    """
    namespace = dict(vars(kern))
    namespace.update(math=math_module, np=numpy_module)
    for name, value in vars(kern).items():
        source = getattr(value, "py_func", None)
        if source is not None:
            namespace[name] = types.FunctionType(
                source.__code__, namespace, name, source.__defaults__, source.__closure__
            )
    return types.SimpleNamespace(**namespace)


@functools.cache
def taylor_kernels() -> types.SimpleNamespace:
    """``rebound_kernels()``, built once."""
    return rebound_kernels()


# -- H, Ĥ and D over Taylor numbers ---------------------------------------------------------------
def _packed(params: RobotParams, kinematic_scale, flags: _Flags) -> np.ndarray:
    """The kernels' packed parameters as Taylor numbers; with a ``kinematic_scale`` (a Taylor
    number) as ``ScaleDual`` numbers carrying their derivative by it."""
    constants = [Taylor.constant(v, flags) for v in params.packed[:N_BASE].tolist()]
    if kinematic_scale is None:
        base = np.array(constants, dtype=object)
    else:
        base = np.array([ScaleDual(c) for c in constants], dtype=object)
        for index in KINEMATIC_INDICES:
            base[index] = ScaleDual(constants[index] * kinematic_scale, constants[index])
    return np.concatenate([base, taylor_kernels().geometry_block(base)])


def _h_matrix(packed, x) -> np.ndarray:
    """H (3, 3) of Taylor numbers at the orientation x (three Taylor numbers)."""
    kernels = taylor_kernels()
    h, c = np.full((3, 3), 0.0, dtype=object), np.full((3, 3), 0.0, dtype=object)
    g = np.full(3, 0.0, dtype=object)
    js, jsd = np.full((3, 3), 0.0, dtype=object), np.full((3, 3), 0.0, dtype=object)
    kernels.dynamics_into(packed, x, (0.0, 0.0, 0.0), h, c, g, js, jsd)
    return h


def _inverse(m) -> np.ndarray:
    """3 x 3 inverse by the adjugate (the kernels' ``inverse_columns``)."""
    columns = taylor_kernels().inverse_columns(m)
    return np.array([[columns[c][r] for c in range(3)] for r in range(3)], dtype=object)


def _mismatch_slope(params: RobotParams, x, scale) -> np.ndarray:
    """K = H(x)⁻¹ ∂Ĥ/∂s (x, 1, s) (3, 3) of Taylor numbers, ``scale`` the Taylor number s.

    With Ĥ(x, 1, 1) = H(x) and the integral form of the mean value theorem,
    D(x, s) = I + (s - 1) H⁻¹ ∫₀¹ ∂Ĥ/∂s (x, 1 + t (s - 1)) dt = I + (s - 1) K̄ with K̄ an
    average of the matrices K(x, ŝ), ŝ between 1 and s, one common ŝ per matrix (what the
    Taylor numbers bound): K̄ lies in the elementwise enclosure of K over X × hull(1, S), so
    D lies in I + [s - 1] K. Its error shrinks with ``|s - 1|`` and vanishes at the nominal
    model.
    """
    flags = x[0].flags
    h = _h_matrix(_packed(params, None, flags), x)
    h_hat = _h_matrix(_packed(params, scale, flags), [ScaleDual(v) for v in x])
    slope = np.array([[entry.slope for entry in row] for row in h_hat], dtype=object)
    return _inverse(h) @ slope


def _mismatch_direct(params: RobotParams, x, scale) -> np.ndarray:
    """D = H⁻¹ Ĥ(x, 1, s) (3, 3) of Taylor numbers, ``scale`` the Taylor number s."""
    flags = x[0].flags
    h = _h_matrix(_packed(params, None, flags), x)
    h_hat = _h_matrix(_packed(params, scale, flags), [ScaleDual(v) for v in x])
    values = np.array([[entry.value for entry in row] for row in h_hat], dtype=object)
    return _inverse(h) @ values


def _interval_product(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray):
    """[a, b] · [c, d] elementwise, rounded outward."""
    products = np.stack([a * c, a * d, b * c, b * d])
    low, high = products.min(axis=0), products.max(axis=0)
    pad = _ROUND * np.maximum(np.abs(low), np.abs(high)) + _TINY
    return low - pad, high + pad


# -- cells ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Cell:
    """A box of orientations (rad, ``lower``/``upper`` (3,)) × kinematic scales
    [``scale_lower``, ``scale_upper``], with its refinement ``depth``."""

    lower: tuple
    upper: tuple
    scale_lower: float
    scale_upper: float
    depth: int = 0

    @property
    def centre(self) -> np.ndarray:
        """(phi, theta, psi, s_k) at the centre."""
        return 0.5 * (self.bounds[:, 0] + self.bounds[:, 1])

    @property
    def bounds(self) -> np.ndarray:
        """(4, 2): lower and upper of (phi, theta, psi, s_k)."""
        lows = [*self.lower, self.scale_lower]
        highs = [*self.upper, self.scale_upper]
        return np.column_stack([lows, highs]).astype(float)

    def split(self, widths: np.ndarray) -> tuple[Cell, Cell]:
        """Two halves across the coordinate widest relative to ``widths`` (4,)."""
        b = self.bounds
        axis = int(np.argmax((b[:, 1] - b[:, 0]) / widths))
        mid = 0.5 * (b[axis, 0] + b[axis, 1])
        lo_half, hi_half = b.copy(), b.copy()
        lo_half[axis, 1], hi_half[axis, 0] = mid, mid
        return Cell.from_bounds(lo_half, self.depth + 1), Cell.from_bounds(hi_half, self.depth + 1)

    @classmethod
    def from_bounds(cls, bounds: np.ndarray, depth: int = 0) -> Cell:
        b = np.asarray(bounds, dtype=float)
        return cls(tuple(b[:3, 0]), tuple(b[:3, 1]), float(b[3, 0]), float(b[3, 1]), depth)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 4) uniform points of the cell."""
        b = self.bounds
        return b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random((n, 4))


def grid_cells(box_deg, scale_range, divisions) -> list[Cell]:
    """The region × [scale_range] cut into ``divisions`` (4 ints) equal cells.

    ``box_deg``: a half-width in degrees (the box ±box_deg on each angle) or three
    (lower, upper) pairs in degrees.

    Parameters
    ----------
    box_deg : float or (3, 2) array_like
        The orientation box, deg, as above.
    scale_range : tuple of float
        (lower, upper) of the kinematic scale s_k.
    divisions : sequence of int
        The number of cells along phi, theta, psi and s_k.

    Returns
    -------
    list of Cell
        Orientations in rad, depth 0.
    """
    box = [(-box_deg, box_deg)] * 3 if np.ndim(box_deg) == 0 else [tuple(b) for b in box_deg]
    edges = [
        np.radians(np.linspace(lo, hi, n + 1))
        for (lo, hi), n in zip(box, divisions[:3], strict=True)
    ]
    edges.append(np.linspace(scale_range[0], scale_range[1], divisions[3] + 1))
    cells = []
    for index in np.ndindex(*divisions):
        bounds = np.array([[edges[a][index[a]], edges[a][index[a] + 1]] for a in range(4)])
        cells.append(Cell.from_bounds(bounds))
    return cells


# -- the enclosure --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Enclosure:
    """D = Δ/s_I over a cell, rigorously: ``|D(x, s_k) - centre|`` <= radius elementwise for every
    (x, s_k) of the cell (float arrays (3, 3), rounded outward).

    ``singular``: the cell may contain an unreachable or singular pose (then the arrays are
    NaN) for the ``reason`` given.
    """

    cell: Cell
    centre: np.ndarray
    radius: np.ndarray
    singular: bool = False
    reason: str = ""

    @property
    def largest_radius(self) -> float:
        return float(np.max(self.radius)) if not self.singular else math.inf

    def contains(self, d: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
        """Per sample D (N, 3, 3): inside centre ± (radius + tolerance)."""
        excess = np.abs(np.asarray(d) - self.centre) - self.radius
        return (excess <= tolerance).all(axis=(-2, -1))


def _enclosures(cells, low: np.ndarray, high: np.ndarray, reason: np.ndarray) -> list[Enclosure]:
    """Enclosures from elementwise bounds (N, 3, 3) and the cells' refusal reasons."""
    finite = np.isfinite(low).all(axis=(1, 2)) & np.isfinite(high).all(axis=(1, 2))
    reason = np.where((reason == REACHABLE) & ~finite, SINGULAR, reason)
    with np.errstate(all="ignore"):  # refused cells: inf - inf, replaced by NaN below
        centre = 0.5 * (low + high)
        radius = (0.5 * (high - low) + _ROUND * (np.abs(low) + np.abs(high)) + _TINY) * _INFLATE
    nan = np.full((3, 3), np.nan)
    return [
        Enclosure(cell, centre[n], radius[n])
        if reason[n] == REACHABLE
        else Enclosure(cell, nan, nan, True, REASONS[int(reason[n])])
        for n, cell in enumerate(cells)
    ]


def _entry_bounds(entry, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of a Taylor number or exact float, per cell."""
    if isinstance(entry, Taylor):
        return entry.lower(), entry.upper()
    return np.full(n, float(entry)), np.full(n, float(entry))


def _cell_variables(cells, flags: _Flags, scale_bounds=None) -> list[Taylor]:
    """Taylor numbers of (phi, theta, psi, s_k) over each cell (s_k over ``scale_bounds``
    (N, 2) if given)."""
    bounds = np.array([cell.bounds for cell in cells])
    if scale_bounds is not None:
        bounds[:, 3] = scale_bounds
    return [Taylor.variable(bounds[:, k, 0], bounds[:, k, 1], k, flags) for k in range(4)]


def enclose_function(cells: list[Cell], function) -> list[Enclosure]:
    """Enclosures over each cell of ``function(z)``, z the four Taylor numbers of the cells'
    coordinates, returning a (3, 3) array of Taylor numbers or floats (any matrix-valued
    function written in the arithmetic of ``Taylor``; used for synthetic mismatches)."""
    if not cells:
        return []
    flags = _Flags(len(cells))
    with np.errstate(all="ignore"):
        d = function(_cell_variables(cells, flags))
        low, high = np.empty((len(cells), 3, 3)), np.empty((len(cells), 3, 3))
        for r in range(3):
            for c in range(3):
                low[:, r, c], high[:, r, c] = _entry_bounds(d[r][c], len(cells))
    return _enclosures(cells, low, high, flags.reason)


def enclose_cells(params: RobotParams, cells: list[Cell]) -> list[Enclosure]:
    """The rigorous enclosures of D = H⁻¹Ĥ(s_I = 1) over each cell (batched passes of Taylor
    numbers through the kernels); a cell is ``singular`` where the bounds cannot exclude an
    unreachable or singular pose of the plant or of the model.

    Two enclosures, intersected where both hold: the slope form I + [s - 1] K(X, hull(1, S))
    (``_mismatch_slope``, tight near the nominal model) and the direct form D(X, S)
    (``_mismatch_direct``).
    """
    if not cells:
        return []
    n = len(cells)
    s_bounds = np.array([[c.scale_lower, c.scale_upper] for c in cells])
    slope_flags, direct_flags = _Flags(n), _Flags(n)
    hull = np.column_stack([np.minimum(s_bounds[:, 0], 1.0), np.maximum(s_bounds[:, 1], 1.0)])
    z_slope = _cell_variables(cells, slope_flags, hull)
    z_direct = _cell_variables(cells, direct_flags)
    low, high = np.full((n, 3, 3), -np.inf), np.full((n, 3, 3), np.inf)
    with np.errstate(all="ignore"):  # refused cells may compute inf or NaN; they are flagged
        k = _mismatch_slope(params, z_slope[:3], z_slope[3])
        d = _mismatch_direct(params, z_direct[:3], z_direct[3])
        slope_ok = slope_flags.reason == REACHABLE
        direct_ok = direct_flags.reason == REACHABLE
        for r in range(3):
            for c in range(3):
                k_low, k_high = _entry_bounds(k[r, c], n)
                a, b = _interval_product(s_bounds[:, 0] - 1.0, s_bounds[:, 1] - 1.0, k_low, k_high)
                eye = 1.0 if r == c else 0.0
                a, b = a + eye - _ROUND * np.abs(a + eye), b + eye + _ROUND * np.abs(b + eye)
                d_low, d_high = _entry_bounds(d[r, c], n)
                low[:, r, c] = np.maximum(
                    np.where(slope_ok, a, -np.inf), np.where(direct_ok, d_low, -np.inf)
                )
                high[:, r, c] = np.minimum(
                    np.where(slope_ok, b, np.inf), np.where(direct_ok, d_high, np.inf)
                )
    reason = np.where(
        slope_ok | direct_ok, REACHABLE, np.maximum(slope_flags.reason, direct_flags.reason)
    )
    return _enclosures(cells, low, high, reason)


def enclose(params: RobotParams, cell: Cell) -> Enclosure:
    """``enclose_cells`` for one cell."""
    return enclose_cells(params, [cell])[0]


def mismatch_at(params: RobotParams, points: np.ndarray) -> np.ndarray:
    """D = H⁻¹Ĥ(s_I = 1, s_k) at points (N, 4) = (phi, theta, psi, s_k), in floats (compiled
    kernels), for comparing with enclosures."""
    points = np.atleast_2d(points)
    x = points[:, :3]
    zero = np.zeros_like(x)
    h, _, _ = task_space_dynamics_batch(params, x, zero)
    out = np.empty((len(points), 3, 3))
    for scale in np.unique(points[:, 3]):
        rows = points[:, 3] == scale
        h_hat, _, _ = task_space_dynamics_batch(perturbed(params, 1.0, scale), x[rows], zero[rows])
        out[rows] = inertia_mismatch(h[rows], h_hat)
    return out
