"""Rigorous enclosures of Δ = H⁻¹Ĥ: the Taylor arithmetic, the re-bound kernels, containment
at many points, tightness, and refusal of cells with unreachable poses."""

import itertools
import math

import numpy as np
import pytest

from rspm_drake.analysis import enclosure
from rspm_drake.errors import ParameterError
from rspm_drake.model import kernels
from rspm_drake.model.dynamics import task_space_dynamics
from rspm_drake.model.params import RobotParams, perturbed, scaled_parameters
from rspm_drake.model.uncertainty import UncertaintySet

PARAMS = RobotParams.paper()
# The float evaluation of D at a point has its own rounding (~1e-15); containment is judged
# with this slack, far below any enclosure radius.
FLOAT_SLACK = 1e-12


def test_kernels_rebound_to_plain_python_equal_the_compiled_kernels():
    plain = enclosure.rebound_kernels(math, np)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x, xdot = np.radians(rng.uniform(-20, 20, 3)), rng.uniform(-1, 1, 3)
        h, c, g = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
        js, jsd = np.empty((3, 3)), np.empty((3, 3))
        plain.dynamics_into(PARAMS.packed, x, xdot, h, c, g, js, jsd)
        h_ref, c_ref, g_ref = task_space_dynamics(PARAMS, x, xdot)
        np.testing.assert_allclose(h, h_ref, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(c, c_ref, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-15)
    assert kernels.dynamics_into.py_func is not None  # the source the enclosures run on


def test_taylor_numbers_enclose_a_composed_function_tightly():
    """f = sin(x) cos(y) / sqrt(2 + x y) + 1 / (3 + x²) over boxes of several sizes."""
    rng = np.random.default_rng(2)
    for half in (0.01, 0.05, 0.2):
        centre = rng.uniform(-0.5, 0.5, (20, 2))
        flags = enclosure._Flags(len(centre))
        x, y = (
            enclosure.Taylor.variable(centre[:, k] - half, centre[:, k] + half, k, flags)
            for k in range(2)
        )
        f = x.sin() * y.cos() / (2.0 + x * y).sqrt() + 1.0 / (3.0 + x * x)
        low, high = f.lower(), f.upper()
        points = centre[:, None, :] + rng.uniform(-half, half, (20, 2000, 2))
        px, py = points[..., 0], points[..., 1]
        values = np.sin(px) * np.cos(py) / np.sqrt(2.0 + px * py) + 1.0 / (3.0 + px * px)
        assert (values >= low[:, None] - FLOAT_SLACK).all()
        assert (values <= high[:, None] + FLOAT_SLACK).all()
        spread = values.max(axis=1) - values.min(axis=1)
        assert ((high - low) <= 1.5 * spread + 1e-9).all()  # not a vacuous box
        assert (flags.reason == enclosure.REACHABLE).all()


def test_division_by_a_range_holding_zero_is_flagged():
    flags = enclosure._Flags(2)
    x = enclosure.Taylor.variable(np.array([-0.1, 0.5]), np.array([0.1, 0.7]), 0, flags)
    (1.0 / x).upper()
    assert flags.reason.tolist() == [enclosure.SINGULAR, enclosure.REACHABLE]


def test_the_inertia_scale_factors_out_of_the_model_mass_matrix():
    """Ĥ(x, s_I, s_k) = s_I Ĥ(x, 1, s_k): why s_I needs no cells, only its two end points."""
    x = np.radians([12.0, -7.0, 9.0])
    for s_i, s_k in ((0.7, 0.85), (1.3, 1.15), (1.1, 0.95)):
        h_scaled = task_space_dynamics(perturbed(PARAMS, s_i, s_k), x, np.zeros(3))[0]
        h_unit = task_space_dynamics(perturbed(PARAMS, 1.0, s_k), x, np.zeros(3))[0]
        np.testing.assert_allclose(h_scaled, s_i * h_unit, rtol=1e-12)


def _cell(centre_deg, edge_deg, scales) -> enclosure.Cell:
    c, h = np.radians(centre_deg), 0.5 * np.radians(edge_deg)
    return enclosure.Cell.from_bounds(np.array([*zip(c - h, c + h, strict=True), scales]))


@pytest.mark.parametrize(
    "centre_deg, scales",
    [((15.0, -10.0, 12.0), (0.98, 1.0)), ((-20.0, 2.0, -1.0), (1.13, 1.15))],
)
def test_enclosure_holds_at_ten_thousand_points_and_is_within_a_factor_of_their_spread(
    centre_deg, scales
):
    """Every D of 10^4 random points of a 1° x 0.02 cell lies in the enclosure, whose radius
    is at most 5 times the largest deviation seen at those points."""
    cell = _cell(centre_deg, 1.0, scales)
    found = enclosure.enclose(PARAMS, cell)
    assert not found.singular
    points = cell.sample(10_000, np.random.default_rng(3))
    d = enclosure.mismatch_at(PARAMS, points)
    assert found.contains(d, tolerance=FLOAT_SLACK).all()
    deviation = np.abs(d - found.centre).max()
    assert found.largest_radius <= 5.0 * deviation


def test_at_the_nominal_kinematics_the_enclosure_is_the_identity():
    found = enclosure.enclose(PARAMS, _cell((5.0, 5.0, -5.0), 2.0, (1.0, 1.0)))
    np.testing.assert_allclose(found.centre, np.eye(3)[None], atol=1e-14)
    assert found.largest_radius < 1e-13


def test_a_cell_holding_an_unreachable_pose_is_refused():
    """(45°, 45°, 45°) has no real solution for limb 2; a cell around it is never enclosed."""
    found = enclosure.enclose(PARAMS, _cell((45.0, 45.0, 45.0), 1.0, (0.99, 1.01)))
    assert found.singular
    assert "unreachable" in found.reason or "singular" in found.reason
    assert np.isnan(found.centre).all()
    reachable = enclosure.enclose(PARAMS, _cell((5.0, 0.0, 0.0), 1.0, (0.99, 1.01)))
    assert not reachable.singular


# -- the per-parameter box: every angle a cell coordinate, every body an inertia group ----------
PER_PARAMETER = enclosure.MismatchBox.per_parameter(UncertaintySet.uniform_box(0.3, 0.15))


def test_the_factor_entries_scale_the_packed_parameters_as_scaled_parameters():
    rng = np.random.default_rng(5)
    for name in kernels.FACTOR_ENTRIES:
        value = float(rng.uniform(0.8, 1.2))
        expected = scaled_parameters(PARAMS, **{name: value}).packed
        assert np.array_equal(enclosure.model_packed(PARAMS, {name: value}), expected), name
    values = rng.uniform(0.8, 1.2, len(kernels.FACTOR_ENTRIES))
    every = dict(zip(kernels.FACTOR_ENTRIES, values, strict=True))
    expected = scaled_parameters(PARAMS, **every).packed
    assert np.array_equal(enclosure.model_packed(PARAMS, every), expected)


def test_the_per_parameter_box_has_five_coordinates_and_eight_inertia_vertices():
    assert PER_PARAMETER.labels[:5] == ("alpha1", "alpha2", "gamma", "eta_2", "eta_3")
    vertices = PER_PARAMETER.vertices()
    assert vertices.shape == (8, 3)
    assert {tuple(v) for v in vertices} == set(itertools.product((0.7, 1.3), repeat=3))
    with pytest.raises(ParameterError, match="distal_com"):
        enclosure.MismatchBox.per_parameter(
            UncertaintySet.from_ranges("com", distal_com=(0.9, 1.1))
        )


@pytest.mark.parametrize(
    "centre_deg, low", [((15.0, -10.0, 12.0), 1.03), ((-12.0, 6.0, -4.0), 0.9)]
)
def test_per_parameter_enclosure_on_eight_variable_cells_holds_at_ten_thousand_points(
    centre_deg, low
):
    """Every Δ of 10^4 random points of a 1° x 0.01^5 cell, at each of the 8 inertia
    vertices, lies in the enclosure, whose radius is at most 5 times the largest deviation
    seen at those points."""
    c, h = np.radians(centre_deg), 0.5 * np.radians(1.0)
    cell = enclosure.Cell.from_bounds(
        np.array([*zip(c - h, c + h, strict=True), *[(low, low + 0.01)] * 5])
    )
    found = enclosure.enclose(PARAMS, cell, PER_PARAMETER)
    assert not found.singular and found.centre.shape == (8, 3, 3)
    points = cell.sample(10_000, np.random.default_rng(6))
    delta = enclosure.mismatch_at(PARAMS, points, PER_PARAMETER)
    assert found.contains(delta, tolerance=FLOAT_SLACK).all()
    deviation = np.abs(delta - found.centre).max()
    assert np.abs(found.radius).max() <= 5.0 * deviation


def test_mismatch_at_a_point_is_that_of_the_scaled_model():
    """The float Δ of ``mismatch_at`` against an independent evaluation: the model built by
    ``scaled_parameters`` and H solved by ``task_space_dynamics``."""
    rng = np.random.default_rng(7)
    points = np.column_stack([np.radians(rng.uniform(-20, 20, (5, 3))),
                              rng.uniform(0.85, 1.15, (5, 5))])  # fmt: skip
    delta = enclosure.mismatch_at(PARAMS, points, PER_PARAMETER)
    for k, point in enumerate(points):
        h = task_space_dynamics(PARAMS, point[:3], np.zeros(3))[0]
        for v, vertex in enumerate(PER_PARAMETER.vertices()):
            model = scaled_parameters(PARAMS, **PER_PARAMETER.factors_at(point[3:], vertex))
            h_hat = task_space_dynamics(model, point[:3], np.zeros(3))[0]
            np.testing.assert_allclose(delta[k, v], np.linalg.solve(h, h_hat), atol=1e-13)
