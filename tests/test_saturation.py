"""The region of attraction under torque saturation (analysis/saturation.py): the sector
lemma with an offset, the certificate re-checked independently of the LMI algebra (V̇ of the
nonlinear saturated error dynamics inside E), its rooms, a closed-loop run from its
boundary, and the speed search."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rspm_drake.analysis import saturation
from rspm_drake.errors import ParameterError
from rspm_drake.model.params import RobotParams
from rspm_drake.simulation.run import simulate

SMALL = dataclasses.replace(saturation.SaturationConfig.quick(), n_lmi=12, n_check=300)


@pytest.fixture(scope="module")
def params():
    return RobotParams.paper()


@pytest.fixture(scope="module", params=saturation.SATURATION_CONTROLLERS)
def region(request, params):
    problem = saturation.saturation_problem(request.param, params, SMALL)
    return saturation.region_of_attraction(problem, SMALL.max_rounds)


def test_offset_dead_zone_meets_the_generalized_sector_condition():
    """ψ(ψ - g) <= 0 whenever |w - g| <= ū = τ̄ - |c| (the lemma the LMIs rest on)."""
    rng = np.random.default_rng(1)
    limit = 5.0
    offset = rng.uniform(-4.0, 4.0, 100_000)
    headroom = limit - np.abs(offset)
    command = rng.uniform(-20.0, 20.0, offset.size)
    g = command + rng.uniform(-1.0, 1.0, offset.size) * headroom
    psi = saturation.dead_zone(command, offset, limit)
    assert np.all(psi * (psi - g) <= 1e-12)
    # and it is the dead zone: zero inside the headroom, sat(c + w) = c + w - ψ everywhere
    inside = np.abs(command) <= headroom
    assert np.all(psi[inside] == 0.0)
    assert np.all(np.abs(offset + command - psi) <= limit + 1e-12)


def test_region_is_certified_and_rechecked(region):
    assert region.certified, region.status
    assert region.recheck < 0.0
    assert all(record.solver == "CLARABEL" for record in region.records)
    assert region.ball_deg >= SMALL.required_error()


def test_lyapunov_function_decreases_inside_the_region(region):
    """Independent of the LMIs: V̇ = 2ξᵀP(Aξ + B(x)ψ) of the saturated loop, at random ξ in E,
    the re-check's states and offsets c inside the bound, is <= -2λV."""
    problem = region.problem
    rng = np.random.default_rng(2)
    n, count = problem.size, 4000
    root = np.linalg.cholesky(np.linalg.inv(region.P))
    direction = rng.standard_normal((count, n))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    xi = (direction * rng.uniform(0.0, 1.0, (count, 1)) ** (1.0 / n)) @ root.T  # V <= 1
    pick = rng.integers(0, len(problem.H_check), count)
    h = problem.H_check[pick]
    limit = problem.torque_limit_nm - problem.resistance
    offset = rng.uniform(-1.0, 1.0, (count, 3)) * problem.feedforward
    command = np.einsum("nij,nj->ni", h @ problem.K[None], xi)
    psi = saturation.dead_zone(command, offset, limit)
    xidot = xi @ problem.A.T + np.einsum("nij,nj->ni", problem.input_map(h), psi)
    v = region.value(xi)
    vdot = 2.0 * np.einsum("ni,ij,nj->n", xi, region.P, xidot)
    assert np.all(vdot <= -2.0 * problem.decay_rate * v + 1e-9 * (1.0 + np.abs(vdot)))
    assert np.any(np.abs(psi) > 0.0)  # saturation is active somewhere in E


def test_region_stays_in_its_rooms(region):
    problem = region.problem
    extent = region.extent
    assert np.all(extent[:3] <= problem.error_room * (1 + 1e-6))
    assert np.all(extent[3:6] <= problem.rate_room * (1 + 1e-6))
    assert np.radians(region.ball_deg) <= extent[:3].min() * (1 + 1e-9)


def test_boundary_points_are_on_the_boundary(region):
    for _, start in saturation.boundary_starts(region, 3, 2, seed=0):
        xi = np.concatenate([start, np.zeros(region.problem.size - 6)])
        assert region.value(xi) == pytest.approx(1.0, rel=1e-9)


def test_closed_loop_run_from_the_boundary_converges_through_saturation(params):
    problem = saturation.saturation_problem("ctc", params, SMALL)
    region = saturation.region_of_attraction(problem, SMALL.max_rounds)
    label, start = saturation.boundary_starts(region, 2)[1]
    run = saturation.run_from_boundary(problem, SMALL, label, start, 1.0)
    assert run.converged, run
    assert run.saturated_s > 0.0  # the motors did saturate on the way
    assert run.peak_command_nm <= problem.torque_limit_nm - problem.resistance + 1e-9


def test_simulate_starts_at_the_initial_error():
    from rspm_drake.analysis import setups

    scenario = setups.paper_scenario("ideal", "ctc").with_plant("explicit")
    error = np.radians([1.0, -2.0, 0.5, 5.0, 0.0, -3.0])
    result = simulate(scenario, duration_s=0.01, initial_error=error, progress=False)
    np.testing.assert_allclose(result.x_d[0] - result.x[0], error[:3], atol=1e-12)
    np.testing.assert_allclose(result.xdot_d[0] - result.xdot[0], error[3:], atol=1e-12)
    with pytest.raises(ValueError, match="initial_error"):
        simulate(scenario, duration_s=0.01, initial_error=[0.0, np.nan, 0, 0, 0, 0])


def test_feedforward_grows_with_speed_and_no_headroom_is_no_region(params):
    slow = saturation.saturation_problem("ctc", params, SMALL, 30.0)
    fast = saturation.saturation_problem("ctc", params, SMALL, 200.0)
    assert np.all(fast.feedforward > slow.feedforward)
    weak = dataclasses.replace(SMALL, torque_limit_nm=6.0)  # below the resistance alone
    region = saturation.region_of_attraction(saturation.saturation_problem("ctc", params, weak))
    assert not region.certified
    assert region.status == "no headroom"


def test_speed_search_brackets_the_largest_certified_speed(params):
    config = dataclasses.replace(SMALL, speed_tolerance_deg_s=40.0)
    search = saturation.largest_speed("ctc", params, config)
    assert np.isfinite(search.largest_deg_s) and not search.at_limit
    certified = [v for v, ball, _ in search.tried if ball >= search.required_deg]
    failed = [v for v, ball, _ in search.tried if ball < search.required_deg]
    assert max(certified) == search.largest_deg_s
    assert min(failed) > search.largest_deg_s
    assert min(failed) - search.largest_deg_s <= config.speed_tolerance_deg_s


def test_bad_input_is_refused(params):
    with pytest.raises(ParameterError, match=r"controller = 'smc'.*'ctc', 'pc'"):
        saturation.saturation_problem("smc", params, SMALL)
    with pytest.raises(ParameterError, match="sim_scales"):
        saturation.SaturationConfig(sim_scales=(0.5,))
    with pytest.raises(ParameterError, match="decay_rate"):
        saturation.SaturationConfig(decay_rate=0.0)
