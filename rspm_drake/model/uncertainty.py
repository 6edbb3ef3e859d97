"""The uncertain model, described once: an :class:`UncertaintySet` of named factors, each
controller-model parameter of ``MODEL_SCALES`` (each body's mass and inertia together, each
kinematic angle, each body's centre-of-mass distance from O) in a range of its own.

A factor's range is given in multipliers of the nominal value ("relative", [0.70, 1.30] is
±30 %) or in the parameter's unit ("absolute": degrees for an angle, metres for a
centre-of-mass distance), and is kept as multipliers. The controller's model at a point of
the set is
``scaled_parameters(robot, **point)``. The uniform scalings of the paper (one inertia
factor, one kinematic factor) are a named slice of a set
(:meth:`UncertaintySet.uniform_slice`); :func:`uniform_points` gives its points, to the last
bit those of ``perturbed`` (the Table IV corners are the slice's vertices).

Radius. The set scaled by r about the nominal model (every half-width times r, r = 1 the set
itself) is :meth:`UncertaintySet.scaled`; the radius of a point is the smallest r whose set
holds it (:meth:`UncertaintySet.radius_of`).

Structure, for the certificates. Ĥ is linear in each body's mass and inertia (Eq. (35): each
body's contribution to H is its mass and inertia times terms of the geometry alone), so with
the angles fixed, Δ = H⁻¹Ĥ is affine in the three inertia factors, and an LMI affine in Δ (or
convex in it, as the discrete Lyapunov inequality) holds on their box when it holds at its 8
vertices. The kinematic angles and the centre-of-mass distances enter Ĥ nonlinearly (a
distance d through m d²): a certificate over samples of them is proved for those samples
only. :meth:`UncertaintySet.certificate_points` gives the inertia vertices at every sample
of the others.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rspm_drake.errors import ParameterError
from rspm_drake.io import read_yaml_document
from rspm_drake.model.params import (
    COM_SCALES,
    INERTIA_SCALES,
    KINEMATIC_SCALES,
    MODEL_SCALES,
    RobotParams,
    com_distance,
    scaled_parameters,
    uniform_scale,
)
from rspm_drake.schema import Checks

__all__ = [
    "TABLE_IV_BOX",
    "UNCERTAINTY_DIR",
    "FactorRange",
    "UncertaintySet",
    "load_uncertainty",
    "model_at",
    "nominal_value",
    "uniform_points",
]

UNCERTAINTY_DIR = Path(__file__).parents[1] / "uncertainty"
TABLE_IV_BOX = UNCERTAINTY_DIR / "table_iv_box.yaml"  # the paper's box, per parameter
UNITS = ("relative", "absolute")
_check = Checks(ParameterError)


def nominal_value(robot: RobotParams, name: str) -> float:
    """The nominal value of the parameter ``name`` of ``MODEL_SCALES`` in its unit: degrees
    for an angle, metres for a centre-of-mass distance (an inertia factor has no unit of its
    own: 1).

    Raises
    ------
    ParameterError
        ``name`` is not a parameter of ``MODEL_SCALES``.
    """
    if name not in MODEL_SCALES:
        raise ParameterError(f"factor {name!r} is not valid; expected one of {list(MODEL_SCALES)}")
    if name in INERTIA_SCALES:
        return 1.0
    if name in COM_SCALES:
        return com_distance(robot, name)
    if name.startswith("eta_"):
        return math.degrees(robot.eta[int(name[-1]) - 1])
    return math.degrees(getattr(robot, name))


@dataclass(frozen=True)
class FactorRange:
    """One factor of the set: the multipliers [low, high] of the nominal value (low <= 1 <=
    high: the nominal model is in the set)."""

    name: str
    low: float
    high: float

    @property
    def half_widths(self) -> tuple[float, float]:
        """(1 - low, high - 1)."""
        return 1.0 - self.low, self.high - 1.0


@dataclass(frozen=True)
class UncertaintySet:
    """A box of controller models about the nominal one: a range per factor of
    ``MODEL_SCALES`` (a factor not listed stays at its nominal value).

    Attributes
    ----------
    name, description : str
    factors : tuple of FactorRange
        One per factor of ``MODEL_SCALES``, in that order.
    """

    name: str
    description: str
    factors: tuple[FactorRange, ...]

    def __post_init__(self):
        if tuple(f.name for f in self.factors) != MODEL_SCALES:
            raise ParameterError(
                f"uncertainty set {self.name!r} has the factors {[f.name for f in self.factors]};"
                f" expected one of each of {list(MODEL_SCALES)}, in that order"
            )

    @classmethod
    def from_ranges(cls, name: str, description: str = "", **ranges) -> UncertaintySet:
        """The set with ``name=(low, high)`` multipliers per factor (others fixed at 1).

        Raises
        ------
        ParameterError
            An unknown factor, or a range that is not finite, positive and about 1.
        """
        unknown = sorted(set(ranges) - set(MODEL_SCALES))
        if unknown:
            raise ParameterError(
                f"unknown factor(s) {unknown}; expected some of {list(MODEL_SCALES)}"
            )
        factors = []
        for factor in MODEL_SCALES:
            low, high = (float(v) for v in ranges.get(factor, (1.0, 1.0)))
            if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low <= 1.0 <= high):
                raise ParameterError(
                    f"factor {factor} range = [{low:g}, {high:g}] (multipliers) is not valid; "
                    "expected finite 0 < low <= 1 <= high (the nominal model inside)"
                )
            factors.append(FactorRange(factor, low, high))
        return cls(name, description, tuple(factors))

    @classmethod
    def uniform_box(cls, inertia: float, kinematic: float, name: str = "uniform") -> UncertaintySet:
        """Every inertia factor in [1 - inertia, 1 + inertia], every angle in
        [1 - kinematic, 1 + kinematic] (each on its own).

        Parameters
        ----------
        inertia : float
            Relative half-width of every body's mass-and-inertia factor (0.3: ±30 %), in
            [0, 1).
        kinematic : float
            Relative half-width of the factor of alpha1, alpha2, gamma, eta_2 and eta_3, in
            [0, 1).
        name : str
            The set's name.

        Raises
        ------
        ParameterError
            A half-width outside [0, 1).
        """
        return cls.from_ranges(
            name,
            f"every body's mass and inertia ±{100 * inertia:g} %, every angle "
            f"±{100 * kinematic:g} %, each on its own",
            **dict.fromkeys(INERTIA_SCALES, (1.0 - inertia, 1.0 + inertia)),
            **dict.fromkeys(KINEMATIC_SCALES, (1.0 - kinematic, 1.0 + kinematic)),
        )

    # -- points ----------------------------------------------------------------------------------
    @property
    def lows(self) -> np.ndarray:
        return np.array([f.low for f in self.factors])

    @property
    def highs(self) -> np.ndarray:
        return np.array([f.high for f in self.factors])

    @property
    def varying(self) -> tuple[str, ...]:
        """The factors whose range is not a point."""
        return tuple(f.name for f in self.factors if f.low < f.high)

    def scaled(self, radius: float) -> UncertaintySet:
        """The set with every half-width times ``radius`` (>= 0) about the nominal model.

        Raises
        ------
        ParameterError
            A negative radius, or one that takes a factor to 0 or below.
        """
        radius = float(radius)
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ParameterError(f"radius = {radius} is not valid; expected a finite value >= 0")
        ranges = {
            f.name: (1.0 - radius * f.half_widths[0], 1.0 + radius * f.half_widths[1])
            for f in self.factors
        }
        return UncertaintySet.from_ranges(f"{self.name} × {radius:g}", self.description, **ranges)

    def radius_of(self, point) -> float:
        """The smallest radius r whose :meth:`scaled` set holds ``point`` (multipliers in
        ``MODEL_SCALES`` order, or a mapping by name); inf if a fixed factor is off nominal."""
        values = self._as_array(point)
        radius = 0.0
        for value, factor in zip(values, self.factors, strict=True):
            low, high = factor.half_widths
            deviation = value - 1.0
            width = high if deviation > 0.0 else low
            if deviation == 0.0:
                continue
            radius = max(radius, abs(deviation) / width if width > 0.0 else math.inf)
        return radius

    def contains(self, point, tolerance: float = 1e-12) -> bool:
        """Whether ``point`` lies in the set (to ``tolerance`` in each multiplier)."""
        values = self._as_array(point)
        return bool(
            np.all(values >= self.lows - tolerance) and np.all(values <= self.highs + tolerance)
        )

    def vertices(self) -> np.ndarray:
        """(2^m, len(MODEL_SCALES)) every vertex of the box over its m varying factors."""
        return self._corners(self.varying)

    def _corners(self, names) -> np.ndarray:
        names = tuple(names)
        corners = []
        for choice in itertools.product((0, 1), repeat=len(names)):
            point = np.ones(len(MODEL_SCALES))
            for name, side in zip(names, choice, strict=True):
                i = MODEL_SCALES.index(name)
                point[i] = self.highs[i] if side else self.lows[i]
            corners.append(point)
        return np.array(corners)

    def samples(self, n: int, seed: int = 0) -> np.ndarray:
        """(n, len(MODEL_SCALES)) seeded uniform draws in the box."""
        rng = np.random.default_rng(seed)
        return self.lows + (self.highs - self.lows) * rng.uniform(0.0, 1.0, (n, len(MODEL_SCALES)))

    def certificate_points(self, n_random: int = 4, seed: int = 0) -> np.ndarray:
        """The models a sampled certificate is checked at: the vertices of the inertia
        factors (exact for an LMI affine in Δ, module docstring) at every sample of the
        other factors (angles and centre-of-mass distances): the vertices of those that
        vary, their nominal values and ``n_random`` seeded interior points. (K, m)
        multipliers, m = len(MODEL_SCALES)."""
        inertia = [n for n in self.varying if n in INERTIA_SCALES]
        others = [n for n in self.varying if n not in INERTIA_SCALES]
        other_points = self._corners(others)
        if others:
            draws = self.samples(n_random, seed)
            nominal = np.ones((1, len(MODEL_SCALES)))
            other_points = np.vstack([other_points, nominal, draws])
        sampled = [i for i, n in enumerate(MODEL_SCALES) if n not in INERTIA_SCALES]
        points = []
        for vertex in self._corners(inertia):
            for values in other_points:
                point = vertex.copy()
                point[sampled] = values[sampled]
                points.append(point)
        return np.unique(np.array(points), axis=0)

    def uniform_slice(self) -> tuple[float, float]:
        """The half-widths (inertia, kinematic) of the set's uniform slice: every inertia
        factor in one symmetric range, every angle in another (the centre-of-mass distances
        at their nominal values: ``perturbed`` keeps them).

        Raises
        ------
        ParameterError
            The factors of a kind do not share one range symmetric about 1, or a
            centre-of-mass distance varies.
        """
        varying = [n for n in self.varying if n in COM_SCALES]
        if varying:
            raise ParameterError(
                f"uncertainty set {self.name!r} has no uniform slice of the paper's kind: "
                f"{varying} vary, and the paper's uniform scalings keep every centre-of-mass "
                "distance"
            )
        halves = []
        for group in (INERTIA_SCALES, KINEMATIC_SCALES):
            widths = np.array([self.factors[MODEL_SCALES.index(n)].half_widths for n in group])
            if np.ptp(widths) > 1e-12:  # to round-off: 1 - 0.85 and 1.15 - 1 differ in the last bit
                raise ParameterError(
                    f"uncertainty set {self.name!r} has no uniform slice: the factors "
                    f"{list(group)} do not share one range symmetric about 1"
                )
            halves.append(float(widths.mean()))
        return halves[0], halves[1]

    def model(self, robot: RobotParams, point) -> RobotParams:
        """The controller's model at ``point`` (:func:`model_at`)."""
        return model_at(robot, self._as_array(point))

    def describe(self) -> str:
        """The set in words: each varying factor's range in per cent."""
        parts = [f"{f.name} × [{f.low:.3g}, {f.high:.3g}]" for f in self.factors if f.low < f.high]
        return ", ".join(parts) if parts else "the nominal model only"

    def _as_array(self, point) -> np.ndarray:
        if isinstance(point, dict):
            unknown = sorted(set(point) - set(MODEL_SCALES))
            if unknown:
                raise ParameterError(
                    f"unknown factor(s) {unknown}; expected some of {list(MODEL_SCALES)}"
                )
            return np.array([float(point.get(n, 1.0)) for n in MODEL_SCALES])
        values = np.asarray(point, dtype=float)
        if values.shape != (len(MODEL_SCALES),):
            raise ParameterError(
                f"point has shape {values.shape}; expected ({len(MODEL_SCALES)},) multipliers "
                f"of {list(MODEL_SCALES)}"
            )
        return values


def load_uncertainty(
    path: str | os.PathLike = TABLE_IV_BOX, robot: RobotParams | None = None
) -> UncertaintySet:
    """An uncertainty set from its YAML file (``rspm_drake/uncertainty/*.yaml``)::

        name: my_tolerances
        description: ...
        factors:                     # each factor of MODEL_SCALES at most once
          proximal_inertia: {range: [0.9, 1.1]}              # relative: multipliers
          alpha1: {range: [48.0, 52.0], units: absolute}     # absolute: degrees
          distal_com: {range: [0.185, 0.2], units: absolute} # absolute: metres

    Factors not listed stay at their nominal value. ``robot`` (default: the paper's) gives
    the nominal angles and distances an absolute range is taken relative to.

    Raises
    ------
    ParameterError
        A missing or malformed file, unknown keys or factors, a range that is not two
        numbers about the nominal value (naming the file, the factor and its line).
    """
    robot = RobotParams.paper() if robot is None else robot
    document = read_yaml_document(path, ParameterError, "uncertainty")
    with document.located() as data:
        return _uncertainty_set(data, Path(path), robot)


def _uncertainty_set(data, path: Path, robot: RobotParams) -> UncertaintySet:
    """The set of a parsed uncertainty file (:func:`load_uncertainty`)."""
    where = str(path)
    data = _check.mapping(data, where)
    _check.keys(data, ("name", "description", "factors"), where, required=("factors",),
                joiner=": ")  # fmt: skip
    factors = _check.mapping(data["factors"], f"{where}: factors", "a mapping of factors")
    ranges = {}
    for name, spec in factors.items():
        here = f"{where}: factors.{name}"
        _check.choice(name, MODEL_SCALES, "a factor", f"{where}: factors", at=here)
        _check.keys(_check.mapping(spec, here), ("range", "units"), here, required=("range",))
        units = _check.choice(spec.get("units", "relative"), UNITS, "a unit", f"{here}.units")
        if units == "absolute" and name in INERTIA_SCALES:
            _check.fail(f"{here}.units", "an inertia factor scales mass and inertia together; "
                        "expected 'relative'")  # fmt: skip
        bounds = _check.sequence(spec["range"], f"{here}.range", "a range [low, high]", length=2)
        low, high = (_check.number(b, f"{here}.range") for b in bounds)
        if units == "absolute":
            nominal = nominal_value(robot, name)
            unit = " m" if name in COM_SCALES else "°"
            if not low <= nominal <= high:
                _check.fail(
                    f"{here}.range",
                    f"[{low:g}, {high:g}]{unit} does not hold the nominal {nominal:g}{unit};"
                    " expected low <= nominal <= high",
                )
            low, high = low / nominal, high / nominal
        try:  # the range alone, so that the message has its line
            UncertaintySet.from_ranges(name, **{name: (low, high)})
        except ParameterError as e:
            _check.fail(where, str(e), at=f"{here}.range", cause=e)
        ranges[name] = (low, high)
    try:
        return UncertaintySet.from_ranges(
            str(data.get("name", path.stem)), str(data.get("description", "")), **ranges
        )
    except ParameterError as e:
        raise ParameterError(f"{where}: {e}") from e


def model_at(robot: RobotParams, point) -> RobotParams:
    """The controller's model at the point ``point`` (multipliers in ``MODEL_SCALES`` order):
    ``scaled_parameters(robot, **point)``; on the uniform slice, ``perturbed``'s model to the
    last bit."""
    values = np.asarray(point, dtype=float).tolist()
    return scaled_parameters(robot, **dict(zip(MODEL_SCALES, values, strict=True)))


def uniform_points(inertia, kinematic) -> np.ndarray:
    """Points of the uniform slice (``perturbed``'s models): every inertia factor
    ``inertia``, every angle ``kinematic`` (arrays broadcast), (K, len(MODEL_SCALES))
    multipliers."""
    inertia, kinematic = np.broadcast_arrays(np.atleast_1d(inertia), np.atleast_1d(kinematic))
    return np.array(
        [
            [uniform_scale(n, i, k) for n in MODEL_SCALES]
            for i, k in zip(inertia.ravel().tolist(), kinematic.ravel().tolist(), strict=True)
        ]
    ).reshape(inertia.size, len(MODEL_SCALES))
