"""Rigorous enclosures of the mismatch Δ = H⁻¹Ĥ over cells of orientation × model box.

A proof, not an estimate. The compiled kernels of ``rspm_drake.model.kernels`` are written on
plain scalar arithmetic (tuples, + - * /, sin, cos, sqrt), so their Python source, re-bound to
``Taylor`` numbers, evaluates H, Ĥ and Δ over whole cells with guaranteed bounds: the one
implementation of the dynamics is used, nothing is re-derived here.

The box of controller models is a :class:`MismatchBox`. Its *model coordinates* are cell
coordinates beside the orientation: on the paper's uniform slice one kinematic scale s_k of
every angle (cells of 4 variables), on the per-parameter box each of alpha1, alpha2, gamma,
eta_2, eta_3 on its own (cells of 8 variables: (phi, theta, psi, α1, α2, γ, η2, η3)). Its
*inertia groups* need no cells: Ĥ is linear in every body's mass and inertia, so with the
angles fixed Ĥ = Σ_g s_g Ĥ_g (Ĥ_g the model's H with the bodies of group g only) and
Δ = H⁻¹Ĥ is affine in the multipliers s_g; an LMI affine in Δ holds on their box when it
holds at its vertices (2 on the uniform slice, 8 with every body on its own). An
:class:`Enclosure` bounds Δ on a cell at each vertex.

A ``Taylor`` number is a second-order Taylor model over a batch of cells: for every point z
of cell n (z the cell's n coordinates, ξ = (z - centre) / half-width in [-1, 1]^n)

    q(z) = c_n + Σ_j g_nj ξ_j + Σ_{j<=k} q_njk ξ_j ξ_k + r,   ``|r|`` <= e_n.

Every operation keeps this true: polynomial parts to second order exactly, the third- and
higher-order terms bounded by Lagrange remainders over the operand's whole range, and every
floating-point rounding (IEEE 754 round-to-nearest, relative error <= 2^-53 per operation)
bounded and added to e. Sines and cosines at the centres come from python-flint's arb balls
(rigorous); sqrt and division are correctly rounded in IEEE arithmetic. Quadratic terms cancel
exactly, so sums of large terms (the bodies' shares of J^T M J) keep tight bounds; the
overestimation shrinks with the cube of the cell. The numbers are numpy arrays over the
cells, so one pass through the kernels encloses a thousand cells.

Two enclosures of Δ are intersected per entry and vertex: the direct one, Δ(X, S) in Taylor
numbers, and the slope form A + Σ_j [s_j - 1] K_j with K_j = H⁻¹ ∂Ĥ/∂s_j over X × hull(1, S)
(``ScaleDual`` carries the derivatives by the model coordinates through the kernels), whose
error vanishes at the nominal model (``_mismatch_slope``).

A cell where the bounds cannot exclude an unreachable orientation (no real root of Eq. (4)
for some limb) or a singular pose (a division by a range containing zero: J_theta,
det J_sigma, det H) is reported as such and never given an enclosure.
"""

from __future__ import annotations

import functools
import itertools
import math
import types
from dataclasses import dataclass

import numpy as np
from flint import arb

from rspm_drake.errors import ParameterError
from rspm_drake.model import kernels as kern
from rspm_drake.model.dynamics import inertia_mismatch, task_space_dynamics_batch
from rspm_drake.model.kinematics import raise_for_status
from rspm_drake.model.params import (
    COM_SCALES,
    INERTIA_SCALES,
    KINEMATIC_SCALES,
    RobotParams,
)
from rspm_drake.model.uncertainty import UncertaintySet

N_BASE = 44
UNIT_ROUNDOFF = 2.0**-53
_ROUND = 16 * UNIT_ROUNDOFF  # >= the relative rounding of a few chained IEEE operations
_INFLATE = 1.0 + 64 * UNIT_ROUNDOFF  # applied to every computed bound (rounded up)
_TINY = 1e-300  # underflow

# why a cell is refused (first reason wins)
REACHABLE, UNREACHABLE, SINGULAR = 0, 1, 2
REASONS = {
    UNREACHABLE: "the bounds cannot exclude an unreachable orientation (a limb without a real "
    "root of Eq. (4)) in the cell",
    SINGULAR: "the bounds cannot exclude a singular pose (a division by a range containing "
    "zero, or the square root of one reaching below zero) in the cell",
}


class _Flags:
    """Per cell of a batch: why its evaluation is not valid (REACHABLE while it is), and the
    number of variables of the batch's Taylor numbers (the cells' coordinates)."""

    def __init__(self, n: int, n_variables: int = 4):
        self.reason = np.zeros(n, dtype=np.int64)
        self.n_variables = n_variables

    def mark(self, where: np.ndarray, reason: int) -> None:
        self.reason[(self.reason == REACHABLE) & where] = reason


# -- second-order Taylor models over a batch of cells --------------------------------------------
@functools.cache
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quadratic monomials ξ_j ξ_k (j <= k) of n variables: j, k, and j == k."""
    j, k = np.triu_indices(n)
    return j, k, j == k


def _square_terms(g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
    """Coefficients of ξ_j ξ_k (j <= k) in (Σ g1_j ξ_j)(Σ g2_k ξ_k), (n (n + 1) / 2, N)."""
    pairs_j, pairs_k, squares = _pairs(g1.shape[0])
    same = g1[pairs_j] * g2[pairs_k]
    return np.where(squares[:, None], same, same + g1[pairs_k] * g2[pairs_j])


class Taylor:
    """A second-order Taylor model over a batch of N cells (see the module docstring).

    c (N,), g (n, N), q (n (n + 1) / 2, N), e (N,) >= 0 for n variables (``flags.n_variables``:
    the cells' coordinates); ``flags`` records cells whose evaluation is refused. Arithmetic
    with Taylor numbers and Python/numpy floats: + - * / ** 2, sin, cos, sqrt; comparisons
    answer True and mark every cell where the answer is not certain (the kernels' only
    branches guard unreachable poses, so a refused cell is never certified).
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
            The coordinate's bounds on each cell (rad for an angle, the multiplier itself for
            a model coordinate).
        index : int
            Which coordinate: 0, 1, 2 for phi, theta, psi, 3 + j for the model coordinate j
            of a ``MismatchBox``; below ``flags.n_variables``.
        flags : _Flags
            The batch's record of refused cells, shared by all its Taylor numbers.
        """
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        c = 0.5 * (lower + upper)
        half = np.maximum(upper - c, c - lower)
        half = np.nextafter(np.nextafter(half, np.inf), np.inf)
        n = c.size
        n_var = flags.n_variables
        g = np.zeros((n_var, n))
        g[index] = half
        return cls(c, g, np.zeros((_pairs(n_var)[0].size, n)), np.zeros(n), flags)

    @classmethod
    def constant(cls, value: float, flags: _Flags) -> Taylor:
        n, n_var = flags.reason.size, flags.n_variables
        return cls(
            np.full(n, float(value)), np.zeros((n_var, n)),
            np.zeros((_pairs(n_var)[0].size, n)), np.zeros(n), flags,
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
    """A Taylor number with its derivatives by the model coordinates of a ``MismatchBox``
    (``value``; ``slopes``, one per coordinate; any of them may be an exact float 0). One pass
    through the kernels gives Ĥ and every ∂Ĥ/∂s_j."""

    __slots__ = ("slopes", "value")
    __array_ufunc__ = None

    def __init__(self, value, slopes):
        self.value, self.slopes = value, tuple(slopes)

    def __add__(self, other):
        if isinstance(other, ScaleDual):
            slopes = [a + b for a, b in zip(self.slopes, other.slopes, strict=True)]
            return ScaleDual(self.value + other.value, slopes)
        return ScaleDual(self.value + other, self.slopes)

    __radd__ = __add__

    def __neg__(self):
        return ScaleDual(-self.value, [-a for a in self.slopes])

    def __pos__(self):
        return self

    def __sub__(self, other):
        return self + (-other)

    def __rsub__(self, other):
        return (-self) + other

    def __mul__(self, other):
        if isinstance(other, ScaleDual):
            slopes = [
                self.value * b + a * other.value
                for a, b in zip(self.slopes, other.slopes, strict=True)
            ]
            return ScaleDual(self.value * other.value, slopes)
        return ScaleDual(self.value * other, [a * other for a in self.slopes])

    __rmul__ = __mul__

    def _chain(self, value, derivative) -> ScaleDual:
        """f(self) from f = ``value`` and f' = ``derivative`` at self.value."""
        return ScaleDual(value, [a * derivative for a in self.slopes])

    def reciprocal(self) -> ScaleDual:
        inverse = self.value.reciprocal()
        return self._chain(inverse, -(inverse * inverse))

    def __truediv__(self, other):
        if isinstance(other, ScaleDual):
            return self * other.reciprocal()
        return ScaleDual(self.value / other, [a / other for a in self.slopes])

    def __rtruediv__(self, other):
        return self.reciprocal() * other

    def __pow__(self, n):
        if n != 2:
            raise ParameterError(f"ScaleDual ** {n} is not supported; expected ** 2")
        return self * self

    def sqrt(self) -> ScaleDual:
        root = self.value.sqrt()
        return self._chain(root, 0.5 * root.reciprocal())

    def sin(self) -> ScaleDual:
        return self._chain(self.value.sin(), self.value.cos())

    def cos(self) -> ScaleDual:
        return self._chain(self.value.cos(), -self.value.sin())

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


# -- the box of controller models ----------------------------------------------------------------
@dataclass(frozen=True)
class ModelRange:
    """One range of a ``MismatchBox``: its ``label``, the factors of ``MODEL_SCALES`` that its
    one multiplier scales together, and the multiplier's [``low``, ``high``]."""

    label: str
    factors: tuple[str, ...]
    low: float
    high: float

    def scaled(self, radius: float) -> ModelRange:
        """The range with both half-widths about 1 times ``radius``."""
        return ModelRange(
            self.label, self.factors, 1.0 - radius * (1.0 - self.low),
            1.0 + radius * (self.high - 1.0),
        )  # fmt: skip


@dataclass(frozen=True)
class MismatchBox:
    """The controller models about the plant's robot that an enclosure covers.

    ``coordinates``: the model coordinates of a cell, after its orientation: each a range of
    one multiplier of some kinematic angles, a variable of the enclosure. ``inertia``: groups
    of bodies whose masses and inertias one multiplier scales, each body in one group. Ĥ is
    linear in every body's mass and inertia (Eq. (35): each body's share of H is its mass and
    inertia times terms of the geometry alone), so with the angles fixed Δ = H⁻¹Ĥ is affine in
    the inertia multipliers, and an LMI affine in Δ holds on their box when it holds at the
    box's vertices (:meth:`vertices`): the inertia needs no cells, and an enclosure is of Δ at
    each vertex. Factors in neither are at their nominal values.

    :meth:`uniform` is the paper's slice (one multiplier of every angle, one of every body);
    :meth:`per_parameter` puts every factor of an uncertainty set on its own.
    """

    coordinates: tuple[ModelRange, ...]
    inertia: tuple[ModelRange, ...]

    def __post_init__(self):
        angles = [f for r in self.coordinates for f in r.factors]
        bodies = sorted(f for r in self.inertia for f in r.factors)
        if len(set(angles)) != len(angles) or not set(angles) <= set(KINEMATIC_SCALES):
            raise ParameterError(
                f"model coordinates scale {angles}; expected each of {list(KINEMATIC_SCALES)} "
                "at most once"
            )
        if bodies != sorted(INERTIA_SCALES):
            raise ParameterError(
                f"inertia groups hold {bodies}; expected each of {list(INERTIA_SCALES)} once"
            )
        for r in (*self.coordinates, *self.inertia):
            if not (0.0 < r.low <= r.high and math.isfinite(r.high)):
                raise ParameterError(
                    f"range {r.label} = [{r.low:g}, {r.high:g}] is not valid; expected finite "
                    "0 < low <= high"
                )

    @classmethod
    def uniform(cls, inertia=(1.0, 1.0), kinematic=(1.0, 1.0)) -> MismatchBox:
        """The uniform slice: s_I (``inertia``, (low, high)) of every body's mass and inertia,
        s_k (``kinematic``) of alpha1, alpha2, gamma, eta_2 and eta_3 (``perturbed``'s)."""
        return cls(
            (ModelRange("kinematic_scale", KINEMATIC_SCALES, *map(float, kinematic)),),
            (ModelRange("inertia_scale", INERTIA_SCALES, *map(float, inertia)),),
        )

    @classmethod
    def per_parameter(cls, uncertainty: UncertaintySet) -> MismatchBox:
        """Every varying angle of ``uncertainty`` a model coordinate of its own, every body an
        inertia group of its own.

        Raises
        ------
        ParameterError
            A centre-of-mass distance varies: it enters Ĥ through m d² and the geometry, and
            is not a variable of the enclosure.
        """
        varying = set(uncertainty.varying)
        com = sorted(varying & set(COM_SCALES))
        if com:
            raise ParameterError(
                f"uncertainty set {uncertainty.name!r} varies {com}; the enclosures take the "
                f"angles {list(KINEMATIC_SCALES)} and the inertia factors "
                f"{list(INERTIA_SCALES)}, not a centre-of-mass distance"
            )
        ranges = {f.name: f for f in uncertainty.factors}

        def one(name):
            return ModelRange(name, (name,), ranges[name].low, ranges[name].high)

        return cls(
            tuple(one(n) for n in KINEMATIC_SCALES if n in varying),
            tuple(one(n) for n in INERTIA_SCALES),
        )

    @property
    def n_coordinates(self) -> int:
        return len(self.coordinates)

    @property
    def labels(self) -> tuple[str, ...]:
        """The labels of the model coordinates, then of the inertia groups."""
        return tuple(r.label for r in (*self.coordinates, *self.inertia))

    def vertices(self) -> np.ndarray:
        """(V, G) every vertex of the inertia groups' box (a group of zero width once)."""
        ends = [sorted({r.low, r.high}) for r in self.inertia]
        return np.array(list(itertools.product(*ends)), dtype=float)

    def scaled(self, radius: float) -> MismatchBox:
        """The box with every half-width about 1 times ``radius``."""
        return MismatchBox(
            tuple(r.scaled(radius) for r in self.coordinates),
            tuple(r.scaled(radius) for r in self.inertia),
        )

    def coordinate_ranges(self) -> list[tuple[float, float]]:
        return [(r.low, r.high) for r in self.coordinates]

    def factors_at(self, coordinates, vertex) -> dict[str, float]:
        """The multipliers by factor name (``scaled_parameters``' keywords) at model
        coordinates (m,) and an inertia vertex (G,)."""
        out = {}
        for r, value in zip((*self.coordinates, *self.inertia), [*coordinates, *vertex],
                            strict=True):  # fmt: skip
            out.update(dict.fromkeys(r.factors, float(value)))
        return out

    def describe(self) -> str:
        """The box in words: each range, and the factors it scales together."""
        parts = []
        for r in (*self.coordinates, *self.inertia):
            together = f" ({', '.join(r.factors)} together)" if len(r.factors) > 1 else ""
            parts.append(f"{r.label} × [{r.low:.4g}, {r.high:.4g}]{together}")
        return ", ".join(parts)

    def point(self, coordinates, vertex) -> dict[str, float]:
        """The labels' values at model coordinates and an inertia vertex (for reports)."""
        return {label: float(v) for label, v in zip(self.labels, [*coordinates, *vertex],
                                                    strict=True)}  # fmt: skip


# -- H, Ĥ and Δ over Taylor numbers ---------------------------------------------------------------
def _packed(params: RobotParams, box: MismatchBox, group, flags: _Flags, z=None,
            slopes: bool = False) -> np.ndarray:  # fmt: skip
    """The kernels' packed parameters as Taylor numbers: the plant's robot with ``z`` None,
    else the controller's model with the box's model coordinate j (the Taylor number z[j])
    multiplying the angles of its factors, as ``ScaleDual`` numbers carrying the derivatives by
    the coordinates with ``slopes``. ``group``: the index of the inertia group whose bodies
    keep their masses and inertias, every other body's set to an exact 0 (None keeps all)."""
    values = params.packed[:N_BASE].tolist()
    zeroed = set()
    for k, r in enumerate(box.inertia):
        if group is not None and k != group:
            zeroed.update(i for f in r.factors for i in kern.FACTOR_ENTRIES[f])
    m = box.n_coordinates

    def number(value):
        return ScaleDual(value, (0.0,) * m) if slopes else value

    base = np.array(
        [number(0.0 if i in zeroed else Taylor.constant(v, flags)) for i, v in enumerate(values)],
        dtype=object,
    )
    for j, (r, zj) in enumerate(zip(box.coordinates, z if z is not None else (), strict=False)):
        for i in (i for f in r.factors for i in kern.FACTOR_ENTRIES[f]):
            constant = Taylor.constant(values[i], flags)
            value = constant * zj
            if slopes:
                value = ScaleDual(value, [constant if k == j else 0.0 for k in range(m)])
            base[i] = value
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


def _combination(weights, matrices) -> np.ndarray:
    """Σ_g weights[g] matrices[g] of (3, 3) object arrays (weights floats)."""
    return sum(float(w) * m for w, m in zip(weights, matrices, strict=True))


def _mismatch_direct(params: RobotParams, box: MismatchBox, x, z, vertices) -> list:
    """Δ(v) = H⁻¹ Σ_g v_g Ĥ_g(x, z) (3, 3) of Taylor numbers at each inertia vertex v (Ĥ_g:
    the model's H with the bodies of group g only), x and z the cells' Taylor numbers."""
    flags = x[0].flags
    h_inv = _inverse(_h_matrix(_packed(params, box, None, flags), x))
    shares = [
        h_inv @ _h_matrix(_packed(params, box, g, flags, z), x) for g in range(len(box.inertia))
    ]
    return [_combination(v, shares) for v in vertices]


def _mismatch_slope(params: RobotParams, box: MismatchBox, x, z, vertices) -> list:
    """Per inertia vertex v: (A(v), [K_j(v)]), Taylor numbers over the cells with z over
    hull(1, S), such that Δ(v) lies in A(v) + Σ_j [s_j - 1] K_j(v) over the cell:

        A(v) = v_1 I + Σ_(g>1) (v_g - v_1) H⁻¹ H_g(x),   K_j(v) = Σ_g v_g H⁻¹ ∂Ĥ_g/∂s_j (x, s).

    At s = 1 the model is the plant, Ĥ_g = H_g (the plant's share of group g) and Σ_g H_g = H,
    so Δ(v, 1) = A(v). With the integral form of the mean value theorem along the segment from
    1 to s, Δ(v, s) = A(v) + Σ_j (s_j - 1) K̄_j with K̄_j an average of K_j over the segment,
    which lies in the elementwise enclosure of K_j over X × hull(1, S). The error shrinks with
    ``|s - 1|``; for one inertia group A(v) = v I exactly.
    """
    flags = x[0].flags
    m = box.n_coordinates
    h_inv = _inverse(_h_matrix(_packed(params, box, None, flags), x))
    plant = [h_inv @ _h_matrix(_packed(params, box, g, flags), x)
             for g in range(1, len(box.inertia))]  # fmt: skip
    dual_x = [ScaleDual(v, (0.0,) * m) for v in x]
    slopes = []  # per group, per coordinate: H⁻¹ ∂Ĥ_g/∂s_j
    for g in range(len(box.inertia)):
        h_hat = _h_matrix(_packed(params, box, g, flags, z, slopes=True), dual_x)
        slopes.append([
            h_inv @ np.array([[entry.slopes[j] for entry in row] for row in h_hat], dtype=object)
            for j in range(m)
        ])  # fmt: skip
    out = []
    for v in vertices:
        a = float(v[0]) * np.eye(3, dtype=float).astype(object)
        if plant:
            a = a + _combination(v[1:] - v[0], plant)
        out.append((a, [_combination(v, [s[j] for s in slopes]) for j in range(m)]))
    return out


def _interval_product(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray):
    """[a, b] · [c, d] elementwise, rounded outward."""
    products = np.stack([a * c, a * d, b * c, b * d])
    low, high = products.min(axis=0), products.max(axis=0)
    pad = _ROUND * np.maximum(np.abs(low), np.abs(high)) + _TINY
    return low - pad, high + pad


# -- cells ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Cell:
    """A box of orientations (rad) × model coordinates of a ``MismatchBox``: ``limits``, a
    (lower, upper) pair per coordinate (phi, theta, psi, then each model coordinate), with its
    refinement ``depth``."""

    limits: tuple
    depth: int = 0

    @property
    def bounds(self) -> np.ndarray:
        """(3 + m, 2): lower and upper of each coordinate."""
        return np.array(self.limits, dtype=float)

    @property
    def lower(self) -> tuple:
        """The orientation's lower corner, rad."""
        return tuple(lo for lo, _ in self.limits[:3])

    @property
    def upper(self) -> tuple:
        return tuple(hi for _, hi in self.limits[:3])

    @property
    def centre(self) -> np.ndarray:
        """The coordinates at the centre (3 + m,)."""
        return self.bounds.mean(axis=1)

    def split(self, axis: int) -> tuple[Cell, Cell]:
        """The two halves across the coordinate ``axis``."""
        b = self.bounds
        mid = 0.5 * (b[axis, 0] + b[axis, 1])
        lo_half, hi_half = b.copy(), b.copy()
        lo_half[axis, 1], hi_half[axis, 0] = mid, mid
        return Cell.from_bounds(lo_half, self.depth + 1), Cell.from_bounds(hi_half, self.depth + 1)

    @classmethod
    def from_bounds(cls, bounds: np.ndarray, depth: int = 0) -> Cell:
        """The cell of ``bounds`` (3 + m, 2)."""
        return cls(tuple((float(lo), float(hi)) for lo, hi in np.asarray(bounds, float)), depth)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3 + m) uniform points of the cell."""
        b = self.bounds
        return b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random((n, len(b)))


def grid_cells(box_deg, model_ranges, divisions) -> list[Cell]:
    """The region × the model ranges cut into ``divisions`` equal cells.

    Parameters
    ----------
    box_deg : float or (3, 2) array_like
        The orientation box, deg: a half-width (±box_deg on each angle) or three (lower,
        upper) pairs.
    model_ranges : sequence of (float, float)
        (lower, upper) of each model coordinate (``MismatchBox.coordinate_ranges``).
    divisions : sequence of int
        The number of cells along phi, theta, psi and each model coordinate.

    Returns
    -------
    list of Cell
        Orientations in rad, depth 0.
    """
    box = [(-box_deg, box_deg)] * 3 if np.ndim(box_deg) == 0 else [tuple(b) for b in box_deg]
    ranges = [tuple(map(float, r)) for r in model_ranges]
    if len(divisions) != 3 + len(ranges):
        raise ParameterError(
            f"divisions has {len(divisions)} entries; expected 3 + {len(ranges)} (the "
            "orientation and each model coordinate)"
        )
    edges = [
        np.radians(np.linspace(lo, hi, n + 1))
        for (lo, hi), n in zip(box, divisions[:3], strict=True)
    ]
    edges += [np.linspace(lo, hi, n + 1) for (lo, hi), n in zip(ranges, divisions[3:], strict=True)]
    return [
        Cell(tuple((float(edges[a][k]), float(edges[a][k + 1])) for a, k in enumerate(index)))
        for index in np.ndindex(*divisions)
    ]


# -- the enclosure --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Enclosure:
    """Δ over a cell at each inertia vertex of its box, rigorously: ``|Δ_v(x, s) -
    centre[v]|`` <= ``radius[v]`` elementwise for every point (x, s) of the cell and vertex v
    (float arrays (V, 3, 3), rounded outward).

    ``scales`` (V,): each vertex's mean inertia multiplier, the scale of its Δ (s_I on the
    uniform slice, where Δ = s_I D). ``contributions`` (3 + m,): per coordinate, the part of
    the direct form's radius that its width accounts for (its linear and quadratic Taylor
    coefficients, largest over the entries and vertices): the covering splits a cell across
    the largest. ``singular``: the cell may contain an unreachable or singular pose (then the
    arrays are NaN) for the ``reason`` given.
    """

    cell: Cell
    centre: np.ndarray
    radius: np.ndarray
    scales: np.ndarray
    contributions: np.ndarray
    singular: bool = False
    reason: str = ""

    @property
    def largest_radius(self) -> float:
        """The largest radius of Δ per unit inertia multiplier (of D = Δ/s_I on the uniform
        slice), over the entries and vertices; inf if singular."""
        if self.singular:
            return math.inf
        return float(np.max(self.radius.max(axis=(1, 2)) / self.scales))

    def contains(self, delta: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
        """Per sample Δ (N, V, 3, 3), one per vertex: inside centre ± (radius + tolerance)."""
        excess = np.abs(np.asarray(delta) - self.centre) - self.radius
        return (excess <= tolerance).all(axis=(-3, -2, -1))

    def split_axis(self, widths: np.ndarray) -> int:
        """The coordinate to split across: the largest contribution; without one (a refused
        cell) the widest relative to ``widths`` (3 + m,)."""
        if np.all(np.isfinite(self.contributions)) and self.contributions.max() > 0.0:
            return int(np.argmax(self.contributions))
        b = self.cell.bounds
        return int(np.argmax((b[:, 1] - b[:, 0]) / widths))


def _contributions(entries, n: int, n_variables: int) -> np.ndarray:
    """(N, n_variables): per cell and variable the largest over ``entries`` (Taylor numbers
    or floats) of ``|g_j|`` + Σ ``|q_jk|`` over the monomials holding ξ_j."""
    pairs_j, pairs_k, _ = _pairs(n_variables)
    out = np.zeros((n, n_variables))
    for entry in entries:
        if not isinstance(entry, Taylor):
            continue
        share = np.abs(entry.g)
        quadratic = np.abs(entry.q)
        for j in range(n_variables):
            share[j] += quadratic[(pairs_j == j) | (pairs_k == j)].sum(axis=0)
        out = np.maximum(out, share.T)
    return out


def _enclosures(cells, low, high, reason, scales, contributions) -> list[Enclosure]:
    """Enclosures from elementwise bounds (N, V, 3, 3), the vertices' scales (V,) and the
    cells' refusal reasons."""
    finite = np.isfinite(low).all(axis=(1, 2, 3)) & np.isfinite(high).all(axis=(1, 2, 3))
    reason = np.where((reason == REACHABLE) & ~finite, SINGULAR, reason)
    with np.errstate(all="ignore"):  # refused cells: inf - inf, replaced by NaN below
        centre = 0.5 * (low + high)
        radius = (0.5 * (high - low) + _ROUND * (np.abs(low) + np.abs(high)) + _TINY) * _INFLATE
    nan = np.full(low.shape[1:], np.nan)
    return [
        Enclosure(cell, centre[n], radius[n], scales, contributions[n])
        if reason[n] == REACHABLE
        else Enclosure(cell, nan, nan, scales, contributions[n], True, REASONS[int(reason[n])])
        for n, cell in enumerate(cells)
    ]


def _entry_bounds(entry, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of a Taylor number or exact float, per cell."""
    if isinstance(entry, Taylor):
        return entry.lower(), entry.upper()
    return np.full(n, float(entry)), np.full(n, float(entry))


def _cell_variables(bounds: np.ndarray, flags: _Flags) -> list[Taylor]:
    """Taylor numbers of every coordinate over each cell, ``bounds`` (N, 3 + m, 2)."""
    return [
        Taylor.variable(bounds[:, k, 0], bounds[:, k, 1], k, flags) for k in range(bounds.shape[1])
    ]


def _cell_bounds(cells: list[Cell], n_coordinates: int) -> np.ndarray:
    bounds = np.array([cell.bounds for cell in cells])
    if bounds.shape[1] != 3 + n_coordinates:
        raise ParameterError(
            f"the cells have {bounds.shape[1]} coordinates; expected 3 + {n_coordinates} (the "
            "orientation and the box's model coordinates)"
        )
    return bounds


def enclose_function(cells: list[Cell], function, scales=(1.0,)) -> list[Enclosure]:
    """Enclosures over each cell of Δ = s ``function(z)`` at each inertia multiplier s of
    ``scales``, z the Taylor numbers of the cells' coordinates, ``function`` returning a (3,
    3) array of Taylor numbers or floats (any matrix-valued function written in the arithmetic
    of ``Taylor``; used for synthetic mismatches).

    Parameters
    ----------
    cells : list of Cell
        The cells, all with the same number of coordinates.
    function : callable
        z (a list of Taylor numbers, one per coordinate) -> (3, 3) array_like of Taylor
        numbers or floats.
    scales : sequence of float
        The inertia multipliers s: one enclosure vertex each.
    """
    if not cells:
        return []
    bounds = np.array([cell.bounds for cell in cells])
    n, n_variables = bounds.shape[:2]
    flags = _Flags(n, n_variables)
    low, high = np.empty((n, len(scales), 3, 3)), np.empty((n, len(scales), 3, 3))
    with np.errstate(all="ignore"):
        d = function(_cell_variables(bounds, flags))
        for v, s in enumerate(scales):
            for r in range(3):
                for c in range(3):
                    low[:, v, r, c], high[:, v, r, c] = _entry_bounds(d[r][c] * float(s), n)
        entries = [d[r][c] for r in range(3) for c in range(3)]
    contributions = _contributions(entries, n, n_variables)
    scales = np.asarray(scales, dtype=float)
    return _enclosures(cells, low, high, flags.reason, scales, contributions)


def enclose_cells(params: RobotParams, cells: list[Cell], box: MismatchBox | None = None
                  ) -> list[Enclosure]:  # fmt: skip
    """The rigorous enclosures of Δ = H⁻¹Ĥ at each inertia vertex of ``box`` (default: the
    uniform slice at s_I = 1, i.e. D = Δ/s_I) over each cell (batched passes of Taylor numbers
    through the kernels); a cell is ``singular`` where the bounds cannot exclude an unreachable
    or singular pose of the plant or of the model.

    Two enclosures, intersected where both hold: the slope form A(v) + Σ_j [s_j - 1] K_j(v)
    over X × hull(1, S) (``_mismatch_slope``, tight near the nominal model) and the direct
    form Δ(v)(X, S) (``_mismatch_direct``).

    Parameters
    ----------
    params : RobotParams
        The plant's robot; the box's models are taken about it.
    cells : list of Cell
        Orientations (rad) × the box's model coordinates.
    box : MismatchBox, optional
        The controller models (default ``MismatchBox.uniform()``, Δ at s_I = 1).

    Returns
    -------
    list of Enclosure
        One per cell, in order.

    Raises
    ------
    ParameterError
        A cell whose number of coordinates is not 3 + the box's model coordinates.
    """
    box = MismatchBox.uniform() if box is None else box
    if not cells:
        return []
    m = box.n_coordinates
    bounds = _cell_bounds(cells, m)
    n = len(cells)
    vertices = box.vertices()
    s_bounds = bounds[:, 3:]
    hull = bounds.copy()
    hull[:, 3:, 0] = np.minimum(s_bounds[:, :, 0], 1.0)
    hull[:, 3:, 1] = np.maximum(s_bounds[:, :, 1], 1.0)
    slope_flags, direct_flags = _Flags(n, 3 + m), _Flags(n, 3 + m)
    z_slope = _cell_variables(hull, slope_flags)
    z_direct = _cell_variables(bounds, direct_flags)
    low, high = (
        np.full((n, len(vertices), 3, 3), -np.inf),
        np.full((n, len(vertices), 3, 3), np.inf),
    )
    with np.errstate(all="ignore"):  # refused cells may compute inf or NaN; they are flagged
        slope = _mismatch_slope(params, box, z_slope[:3], z_slope[3:], vertices)
        direct = _mismatch_direct(params, box, z_direct[:3], z_direct[3:], vertices)
        slope_ok = slope_flags.reason == REACHABLE
        direct_ok = direct_flags.reason == REACHABLE
        for v, ((a, k), d) in enumerate(zip(slope, direct, strict=True)):
            for r in range(3):
                for c in range(3):
                    lo, hi = _entry_bounds(a[r, c], n)
                    for j in range(m):
                        k_low, k_high = _entry_bounds(k[j][r, c], n)
                        p_lo, p_hi = _interval_product(
                            s_bounds[:, j, 0] - 1.0, s_bounds[:, j, 1] - 1.0, k_low, k_high
                        )
                        lo, hi = lo + p_lo, hi + p_hi
                        lo, hi = lo - _ROUND * np.abs(lo), hi + _ROUND * np.abs(hi)
                    d_low, d_high = _entry_bounds(d[r, c], n)
                    low[:, v, r, c] = np.maximum(
                        np.where(slope_ok, lo, -np.inf), np.where(direct_ok, d_low, -np.inf)
                    )
                    high[:, v, r, c] = np.minimum(
                        np.where(slope_ok, hi, np.inf), np.where(direct_ok, d_high, np.inf)
                    )
        entries = [entry for d in direct for entry in d.ravel()]
        contributions = _contributions(entries, n, 3 + m)
    contributions = np.where(direct_ok[:, None], contributions, np.nan)
    reason = np.where(
        slope_ok | direct_ok, REACHABLE, np.maximum(slope_flags.reason, direct_flags.reason)
    )
    return _enclosures(cells, low, high, reason, vertices.mean(axis=1), contributions)


def enclose(params: RobotParams, cell: Cell, box: MismatchBox | None = None) -> Enclosure:
    """``enclose_cells`` for one cell.

    Parameters
    ----------
    params : RobotParams
    cell : Cell
    box : MismatchBox, optional
        As :func:`enclose_cells`.
    """
    return enclose_cells(params, [cell], box)[0]


def model_packed(params: RobotParams, factors: dict) -> np.ndarray:
    """The packed parameters of ``scaled_parameters(params, **factors)`` (inertia and angle
    factors only), built from the layout (``kernels.FACTOR_ENTRIES``) without validating a new
    description: the same bits, for evaluating many models fast."""
    base = np.array(params.packed[:N_BASE])
    for name, value in factors.items():
        base[_FACTOR_INDEX[name]] *= value
    return np.concatenate([base, kern.geometry_block(base)])


_FACTOR_INDEX = {name: np.array(entries) for name, entries in kern.FACTOR_ENTRIES.items()}


def mismatch_at(params: RobotParams, points: np.ndarray, box: MismatchBox | None = None
                ) -> np.ndarray:  # fmt: skip
    """Δ = H⁻¹Ĥ at points (N, 3 + m) = (phi, theta, psi, model coordinates) and each inertia
    vertex of ``box`` (default the uniform slice at s_I = 1), in floats (compiled kernels),
    for comparing with enclosures: (N, V, 3, 3).

    Parameters
    ----------
    params : RobotParams
        The plant's robot.
    points : (N, 3 + m) array
        Orientations, rad, and model coordinates (multipliers).
    box : MismatchBox, optional
        The controller models (default ``MismatchBox.uniform()``).

    Raises
    ------
    ParameterError
        Points whose number of coordinates is not 3 + the box's model coordinates.
    WorkspaceError
        A point unreachable for the plant or a model, named.
    """
    box = MismatchBox.uniform() if box is None else box
    points = np.atleast_2d(np.asarray(points, dtype=float))
    if points.shape[1] != 3 + box.n_coordinates:
        raise ParameterError(
            f"points have {points.shape[1]} coordinates; expected 3 + {box.n_coordinates}"
        )
    x = np.ascontiguousarray(points[:, :3])
    zero = np.zeros_like(x)
    h, _, _ = task_space_dynamics_batch(params, x, zero)
    vertices = box.vertices()
    h_hat = np.empty((len(points), len(vertices), 3, 3))
    c, g, js, jsd = np.empty((3, 3)), np.empty(3), np.empty((3, 3)), np.empty((3, 3))
    models, inverse = np.unique(points[:, 3:], axis=0, return_inverse=True)
    for k, coordinates in enumerate(models):
        rows = np.flatnonzero(inverse.ravel() == k)
        for v, vertex in enumerate(vertices):
            packed = model_packed(params, box.factors_at(coordinates, vertex))
            for row in rows:
                status, limb = kern.dynamics_into(packed, x[row], zero[row], h_hat[row, v], c, g,
                                                  js, jsd)  # fmt: skip
                if status != kern.OK:
                    raise_for_status(status, limb, x[row])
    return inertia_mismatch(h[:, None], h_hat)
