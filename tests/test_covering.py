"""The covering of the mismatch set: the LMIs affine in Δ, the S-procedure bound, a proved
region re-checked at random points, a narrow spike the samples miss and the covering finds,
and a region with an unreachable pose that is never certified."""

import numpy as np
import pytest
from scipy.linalg import expm

from rspm_drake.analysis import covering, cqlf, enclosure, error_model
from rspm_drake.model.dynamics import task_space_dynamics
from rspm_drake.model.params import RobotParams, scaled_parameters
from rspm_drake.model.uncertainty import UncertaintySet

PARAMS = RobotParams.paper()
INERTIA = (0.7, 1.3)


def robot_source(kinematic=(0.98, 1.02)) -> covering.MismatchSource:
    box = enclosure.MismatchBox.uniform(INERTIA, kinematic)
    return covering.MismatchSource(
        lambda cells: enclosure.enclose_cells(PARAMS, cells, box),
        lambda points: enclosure.mismatch_at(PARAMS, points, box),
        "taylor",
        box,
    )


def _direct(family: covering.AffineFamily, delta: np.ndarray, p: np.ndarray) -> np.ndarray:
    e = family.at(delta[None])
    if family.time == "continuous":
        return np.swapaxes(e.A, 1, 2) @ p + p @ e.A
    pp = np.broadcast_to(p, e.A.shape)
    return -np.block([[pp, np.swapaxes(e.A, 1, 2) @ p], [p @ e.A, pp]])


@pytest.mark.parametrize("name", ["ctc", "smc_sector", "smc_tde", "pc", "pc_sampled"])
def test_the_affine_lyapunov_lmi_equals_the_direct_matrix(name):
    family = covering.affine_family(name)
    np.testing.assert_allclose(
        family.at(np.eye(3)[None] * 1.1).A, error_model.error_family(name, [1.1 * np.eye(3)]).A
    )
    rng = np.random.default_rng(0)
    n = family.base.shape[-1]
    root = np.eye(n) + 0.2 * rng.standard_normal((n, n))
    p = root @ root.T
    lmi = covering.lyapunov_lmi(family, p)
    delta = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    mine = np.array([lmi.at(delta[None], v)[0] for v in range(family.base.shape[0])])
    direct = _direct(family, delta, p)
    np.testing.assert_allclose(mine, direct, atol=1e-9 * np.abs(direct).max())


def test_the_ellipsoid_lmi_equals_the_direct_matrix():
    family = covering.affine_family("ctc")
    rng = np.random.default_rng(1)
    root = np.eye(6) + 0.1 * rng.standard_normal((6, 6))
    y, alpha = root @ root.T, 0.7
    delta = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    e = family.at(delta[None])
    a, b = e.A[0], e.B[0]
    direct = np.block([[a @ y + y @ a.T + alpha * y, b], [b.T, -alpha * np.eye(3)]])
    mine = covering.ellipsoid_lmi(family, y, alpha).at(delta[None], 0)[0]
    np.testing.assert_allclose(mine, direct, atol=1e-9 * np.abs(direct).max())


def test_the_s_procedure_bound_holds_at_every_sampled_delta_of_the_box():
    """Where the bound proves a box (margin < 0), every Δ of the box sampled has λ_max < 0;
    where some sampled Δ is unstable, the bound does not prove the box."""
    family = covering.affine_family("ctc")
    rng = np.random.default_rng(2)
    centre = np.eye(3) + 0.1 * rng.standard_normal((3, 3))
    spread = centre + 0.2 * rng.uniform(-1, 1, (200, 3, 3))
    p = cqlf.common_lyapunov(error_model.error_family("ctc", spread)).P
    lmi = covering.lyapunov_lmi(family, p)
    proved = refused = 0
    for radius in (0.001, 0.01, 0.05, 0.2, 0.6, 1.2):
        radii = np.full((3, 3), radius)
        margin = lmi.margins(centre[None], radii[None])[0]
        deltas = centre + radius * rng.uniform(-1, 1, (2000, 3, 3))
        worst = max(np.linalg.eigvalsh(lmi.at(deltas, 0)).max(axis=1))
        if margin < 0:
            proved += 1
            assert worst < 0
        if worst >= 0:
            refused += 1
            assert margin >= 0
    assert proved >= 1 and refused >= 1


def test_a_proved_region_keeps_its_certificate_at_random_points():
    """A small region × the paper's box for CTC: proved, and the common P satisfies
    AᵀP + PA ≺ 0 at 2000 random (x, s_k, s_I) of it evaluated in floats."""
    cells = enclosure.grid_cells([(0, 3), (-1.5, 1.5), (-1.5, 1.5)], [(0.98, 1.02)], (2, 2, 2, 2))
    family = covering.affine_family("ctc")
    result = covering.cover("ctc", "test", cells, family, robot_source())
    assert result.proved and result.n_singular == 0 and result.P is not None
    rng = np.random.default_rng(3)
    lows = np.array([np.radians(0), np.radians(-1.5), np.radians(-1.5), 0.98])
    highs = np.array([np.radians(3), np.radians(1.5), np.radians(1.5), 1.02])
    points = lows + (highs - lows) * rng.random((2000, 4))
    at_vertices = enclosure.mismatch_at(PARAMS, points, robot_source().box)  # s_I = 0.7, 1.3
    t = rng.random((2000, 1, 1))  # Δ is affine in s_I: s_I = 0.7 + 0.6 t
    d = (1.0 - t) * at_vertices[:, 0] + t * at_vertices[:, 1]
    a = family.at(d).A
    lyapunov = np.swapaxes(a, 1, 2) @ result.P + result.P @ a
    assert np.linalg.eigvalsh(lyapunov).max() < 0


# -- a synthetic mismatch with a narrow spike between the sample points ---------------------------
SPIKE_DEG, SPIKE_WIDTH_DEG, DEPTH = 5.05, 0.02, 1.6


def _spike(phi):
    """δ(φ) = 1 - 1.6 / (1 + ((φ - φ0)/w)²): 1 away from φ0, -0.6 at it (a reversed gain)."""
    u = (phi - np.radians(SPIKE_DEG)) / np.radians(SPIKE_WIDTH_DEG)
    return 1.0 - DEPTH / (1.0 + u * u)


def _spike_source() -> covering.MismatchSource:
    def function(z):
        delta = _spike(z[0])
        return [[delta if r == c else 0.0 for c in range(3)] for r in range(3)]

    box = enclosure.MismatchBox.uniform(INERTIA, (1.0, 1.0))
    scales = box.vertices()[:, 0]
    return covering.MismatchSource(
        lambda cells: enclosure.enclose_function(cells, function, scales),
        lambda points: (
            scales[:, None, None] * _spike(points[:, 0])[:, None, None, None] * np.eye(3)
        ),
        "taylor (synthetic)",
        box,
    )


def test_a_spike_between_the_samples_passes_the_sampled_certificate_but_not_the_covering():
    samples_deg = np.linspace(0.0, 10.0, 21)  # every 0.5°: the spike at 5.05° falls between
    deltas = np.concatenate(
        [s * _spike(np.radians(samples_deg))[:, None, None] * np.eye(3) for s in INERTIA]
    )
    assert _spike(np.radians(samples_deg)).min() > 0.75  # the samples see δ >= 0.78 only
    sampled = cqlf.common_lyapunov(error_model.error_family("ctc", deltas))
    assert sampled.certified

    cells = enclosure.grid_cells([(0, 10), (0, 0), (0, 0)], [(1.0, 1.0)], (10, 1, 1, 1))
    family = covering.affine_family("ctc")
    result = covering.cover("ctc", "spike", cells, family, _spike_source(), max_depth=14)
    assert not result.proved
    found = result.counterexample
    assert found is not None and found["growth"] > 0
    assert abs(found["x_deg"][0] - SPIKE_DEG) < 3 * SPIKE_WIDTH_DEG

    # a direct simulation of the frozen error system at the spike grows without bound
    delta = found["model"]["inertia_scale"] * _spike(np.radians(found["x_deg"][0])) * np.eye(3)
    a = family.at(delta[None]).A[0]
    xi0 = np.full(6, 1e-3)
    assert np.linalg.norm(expm(a * 2.0) @ xi0) > 1e3 * np.linalg.norm(xi0)


def test_a_region_with_an_unreachable_pose_is_never_certified():
    cells = enclosure.grid_cells([(44, 46), (44, 46), (44, 46)], [(0.99, 1.01)], (1, 1, 1, 1))
    family = covering.affine_family("ctc")
    result = covering.cover("ctc", "unreachable", cells, family, robot_source((0.99, 1.01)),
                            max_depth=2)  # fmt: skip
    assert not result.proved
    assert result.n_singular > 0 and result.singular_examples
    assert result.proved_volume < 1.0


# -- the per-parameter box ------------------------------------------------------------------------
def _per_parameter_source(box) -> covering.MismatchSource:
    return covering.MismatchSource(
        lambda cells: enclosure.enclose_cells(PARAMS, cells, box),
        lambda points: enclosure.mismatch_at(PARAMS, points, box),
        "taylor",
        box,
    )


def test_the_per_parameter_covering_holds_inside_the_inertia_box_by_the_vertex_argument():
    """A small region × the per-parameter box at r = 0.05 for CTC is proved at the 8 inertia
    vertices; at 2000 random points with random per-body inertia factors *inside* the box
    (Δ from the scaled model, in floats), λ_max(AᵀP + PA) is at most the largest of the 8
    vertices' at the same orientation and angles (Δ is affine in the inertia factors and
    λ_max convex), and below 0."""
    box = enclosure.MismatchBox.per_parameter(UncertaintySet.uniform_box(0.3, 0.15)).scaled(0.05)
    ranges = box.coordinate_ranges()
    cells = enclosure.grid_cells([(0, 2), (-1, 1), (-1, 1)], ranges, (1, 1, 1, 1, 1, 1, 1, 1))
    family = covering.affine_family("ctc")
    result = covering.cover("ctc", "test", cells, family, _per_parameter_source(box))
    assert result.proved and result.P is not None

    rng = np.random.default_rng(8)
    lows = np.array([0.0, -1.0, -1.0]), np.array([lo for lo, _ in ranges])
    highs = np.array([2.0, 1.0, 1.0]), np.array([hi for _, hi in ranges])
    x = np.radians(lows[0] + (highs[0] - lows[0]) * rng.random((2000, 3)))
    angles = lows[1] + (highs[1] - lows[1]) * rng.random((2000, 5))
    inertia = 1.0 + 0.05 * 0.3 * rng.uniform(-1.0, 1.0, (2000, 3))

    def worst_eigenvalue(delta):
        a = family.at(delta[None]).A
        return np.linalg.eigvalsh(np.swapaxes(a, 1, 2) @ result.P + result.P @ a).max()

    at_vertices = enclosure.mismatch_at(PARAMS, np.column_stack([x, angles]), box)
    for k in range(2000):
        model = scaled_parameters(PARAMS, **box.factors_at(angles[k], inertia[k]))
        h = task_space_dynamics(PARAMS, x[k], np.zeros(3))[0]
        h_hat = task_space_dynamics(model, x[k], np.zeros(3))[0]
        inside = worst_eigenvalue(np.linalg.solve(h, h_hat))
        vertex_worst = max(worst_eigenvalue(d) for d in at_vertices[k])
        assert inside <= vertex_worst + 1e-9 * abs(vertex_worst)
        assert inside < 0.0


def _kinematic_spike(gamma):
    """δ(γ) = 1 - 1.6 / (1 + ((γ - γ0)/w)²) in the multiplier of gamma: a reversed gain in a
    narrow band of one angle, between the samples of a per-parameter grid."""
    u = (gamma - 1.0375) / 0.0005
    return 1.0 - DEPTH / (1.0 + u * u)


def test_a_spike_in_a_kinematic_angle_is_refused_by_the_per_parameter_covering_and_found():
    angles = dict.fromkeys(("alpha1", "alpha2", "gamma", "eta_2", "eta_3"), (0.85, 1.15))
    uncertainty = UncertaintySet.from_ranges("spike", platform_inertia=(0.7, 1.3), **angles)
    box = enclosure.MismatchBox.per_parameter(uncertainty)
    gamma = box.labels.index("gamma")
    samples = np.linspace(0.85, 1.15, 21)  # every 0.015: the spike at 1.0375 falls between
    assert _kinematic_spike(samples).min() > 0.75
    scales = box.vertices().mean(axis=1)
    deltas = np.concatenate(
        [s * _kinematic_spike(samples)[:, None, None] * np.eye(3) for s in np.unique(scales)]
    )
    assert cqlf.common_lyapunov(error_model.error_family("ctc", deltas)).certified

    def function(z):
        delta = _kinematic_spike(z[3 + gamma])
        return [[delta if r == c else 0.0 for c in range(3)] for r in range(3)]

    def evaluate(points):
        spike = _kinematic_spike(points[:, 3 + gamma])
        return scales[:, None, None] * spike[:, None, None, None] * np.eye(3)

    source = covering.MismatchSource(
        lambda cells: enclosure.enclose_function(cells, function, scales), evaluate,
        "taylor (synthetic)", box,
    )  # fmt: skip
    cells = enclosure.grid_cells([(0, 0)] * 3, box.coordinate_ranges(), (1, 1, 1, 1, 1, 1, 1, 1))
    family = covering.affine_family("ctc")
    result = covering.cover("ctc", "kinematic spike", cells, family, source, max_depth=14)
    assert not result.proved
    found = result.counterexample
    assert found is not None and found["growth"] > 0
    assert abs(found["model"]["gamma"] - 1.0375) < 3 * 0.0005
