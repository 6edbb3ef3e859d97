"""The uncertainty set (model/uncertainty.py): one description of the uncertain model, its
uniform slice (the paper's scalings), its structure (Δ affine in the inertia factors) and the
per-parameter sampled certificates built on it."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose, assert_array_equal

from rspm_drake.analysis import cqlf, error_model, setups
from rspm_drake.analysis.scenario_verification import (
    ScenarioVerifyConfig,
    findings,
    verify_scenario,
)
from rspm_drake.errors import ParameterError
from rspm_drake.model.dynamics import inertia_mismatch, task_space_dynamics
from rspm_drake.model.params import (
    INERTIA_SCALES,
    KINEMATIC_SCALES,
    MODEL_SCALES,
    PAPER_YAML,
    RobotParams,
    perturbed,
    scaled_parameters,
)
from rspm_drake.model.uncertainty import (
    UncertaintySet,
    load_uncertainty,
    model_at,
    uniform_points,
)
from rspm_drake.simulation.scenario import paper_scenario_path

TABLE_IV = load_uncertainty()
ROOT_CAMPAIGNS = Path(__file__).resolve().parents[1] / "rspm_drake" / "campaigns"


def test_the_table_iv_set_has_the_paper_box_as_its_uniform_slice_and_corners_as_vertices():
    assert_allclose(TABLE_IV.uniform_slice(), setups.paper_box(), atol=1e-12)
    vertices = {tuple(np.round(v, 12)) for v in TABLE_IV.vertices()}
    assert TABLE_IV.varying == INERTIA_SCALES + KINEMATIC_SCALES  # the centres of mass kept
    assert len(vertices) == 2 ** len(TABLE_IV.varying)
    for file in setups.BOX_SCENARIOS:
        scales = setups.paper_scenario(file).model.scales()
        point = np.array([scales[n] for n in MODEL_SCALES])
        assert tuple(np.round(point, 12)) in vertices
        assert TABLE_IV.radius_of(scales) == pytest.approx(1.0, abs=1e-12)


def test_a_point_of_the_uniform_slice_is_perturbeds_model_to_the_last_bit(paper):
    for inertia, kinematic in [(1.3, 1.15), (0.7, 0.85), (1.07, 0.93)]:
        (point,) = uniform_points(inertia, kinematic)
        assert_array_equal(
            model_at(paper, point).packed, perturbed(paper, inertia, kinematic).packed
        )


def test_scaled_sets_and_radii_round_trip():
    rng = np.random.default_rng(2)
    for radius in (0.25, 0.5, 1.0, 1.7):
        scaled = TABLE_IV.scaled(radius)
        for vertex in scaled.vertices()[rng.choice(256, 8, replace=False)]:
            assert TABLE_IV.radius_of(vertex) == pytest.approx(radius, rel=1e-12)
            assert scaled.contains(vertex) and not TABLE_IV.scaled(0.99 * radius).contains(vertex)
    assert TABLE_IV.radius_of(np.ones(len(MODEL_SCALES))) == 0.0


def test_delta_is_affine_in_the_inertia_factors(paper):
    """Δ = H⁻¹Ĥ at random inertia factors (angles fixed) is the affine interpolation of its
    values at the nominal model and the three unit steps: the structure that makes the 8
    inertia vertices exact for an LMI affine in Δ."""
    rng = np.random.default_rng(0)
    x = np.radians([12.0, -7.0, 5.0])
    h = task_space_dynamics(paper, x, np.zeros(3))[0]
    angles = {"alpha1": 1.05, "gamma": 0.93, "eta_3": 1.1}

    def delta(inertia):
        point = {**angles, **dict(zip(INERTIA_SCALES, inertia, strict=True))}
        model = TABLE_IV.model(paper, point)
        return inertia_mismatch(h[None], task_space_dynamics(model, x, np.zeros(3))[0][None])[0]

    base = delta(np.ones(3))
    steps = [delta(np.ones(3) + np.eye(3)[i]) - base for i in range(3)]
    for _ in range(5):
        s = rng.uniform(0.7, 1.3, 3)
        affine = base + sum((s[i] - 1.0) * steps[i] for i in range(3))
        assert_allclose(delta(s), affine, rtol=1e-10, atol=1e-12)


def test_a_lyapunov_certificate_at_the_inertia_vertices_holds_inside(paper):
    """A CQLF of the CTC family at the 8 inertia vertices (angles sampled) re-checks at random
    interior inertia factors: convexity, not luck."""
    ops = error_model.operating_set(n_box=6, n_trajectory=3, n_tube=1, duration_s=4.0)
    mismatch = error_model.MismatchModel(paper, ops)
    half = TABLE_IV.scaled(0.5)
    points = half.certificate_points(n_random=1, seed=1)
    common = cqlf.common_lyapunov(error_model.error_family("ctc", mismatch.delta(points).delta))
    assert common.certified and common.worst_recheck < 0.0
    rng = np.random.default_rng(3)
    kinematic = points[:, 3:]
    inside = np.hstack([rng.uniform(half.lows[:3], half.highs[:3], (len(kinematic), 3)),
                        kinematic])  # fmt: skip
    family = error_model.error_family("ctc", mismatch.delta(inside).delta)
    lmi = np.swapaxes(family.A, 1, 2) @ common.P + common.P @ family.A
    assert np.linalg.eigvalsh(lmi).max() < 0.0


def test_the_uniform_pairs_and_their_points_give_the_same_delta(paper):
    ops = error_model.operating_set(n_box=4, n_trajectory=2, n_tube=1, duration_s=4.0)
    mismatch = error_model.MismatchModel(paper, ops)
    pairs = error_model.uncertainty_points(1.0, 1, 0)
    assert_array_equal(
        mismatch.delta(pairs).delta, mismatch.delta(uniform_points(pairs[:, 0], pairs[:, 1])).delta
    )


@pytest.mark.parametrize(
    ("factors", "message"),
    [
        ({"elbow": {"range": [0.9, 1.1]}}, "factors: 'elbow' is not a factor"),
        ({"alpha1": {"range": [1.1, 1.2]}}, r"alpha1 range = \[1.1, 1.2\]"),
        ({"alpha1": {"range": [0.9]}}, r"alpha1.range: \[0.9\] is not a range"),
        ({"proximal_inertia": {"range": [0.9, 1.1], "units": "absolute"}}, "mass and inertia"),
        ({"alpha2": {"range": [60.0, 70.0], "units": "absolute"}}, "does not hold the nominal"),
        (
            {"gamma": {"range": [0.9, 1.1], "units": "percent"}},
            "gamma.units: 'percent' is not a unit",
        ),
    ],
)
def test_a_bad_uncertainty_file_names_the_file_and_the_factor(tmp_path, factors, message):
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump({"name": "mine", "factors": factors}))
    with pytest.raises(ParameterError, match=message) as info:
        load_uncertainty(path)
    assert str(path) in str(info.value)


def test_absolute_ranges_are_degrees_of_the_robots_own_angles(tmp_path, paper):
    path = tmp_path / "tolerances.yaml"
    nominal = float(np.degrees(paper.alpha1))
    path.write_text(yaml.safe_dump(
        {"name": "tolerances", "factors": {"alpha1": {"range": [nominal - 1.0, nominal + 2.0],
                                                      "units": "absolute"}}}))  # fmt: skip
    found = load_uncertainty(path, robot=paper)
    assert found.varying == ("alpha1",)
    model = found.model(paper, found.vertices()[1])
    assert np.degrees(model.alpha1) == pytest.approx(nominal + 2.0, rel=1e-12)


def test_per_parameter_certificates_of_a_robot_of_ones_own(tmp_path):
    """An Agile-Eye-like robot (alpha1 = alpha2 = 90°) and a ±5 % / ±2 % tolerance set: every
    family of the Table IV baseline controllers gets a verdict on that set, the literal PC a
    'not supported' row, and the unreachable orientations are named, not a crash."""
    data = yaml.safe_load(PAPER_YAML.read_text())
    data["geometry"]["alpha1_deg"] = data["geometry"]["alpha2_deg"] = 90.0
    robot = tmp_path / "agile.yaml"
    robot.write_text(yaml.safe_dump(data))
    tolerances = UncertaintySet.uniform_box(0.05, 0.02, name="tolerances")
    set_file = tmp_path / "tolerances.yaml"
    set_file.write_text(yaml.safe_dump({"name": "tolerances", "factors": {
        f.name: {"range": [f.low, f.high]} for f in tolerances.factors}}))  # fmt: skip
    config = dataclasses.replace(ScenarioVerifyConfig.quick(), continuum_budget_s=0.0)
    result = verify_scenario(paper_scenario_path("ideal"), robot_file=robot,
                             uncertainty_file=set_file, config=config, quiet=True)  # fmt: skip
    rows = findings(result)
    assert {r.family for r in rows if r.family} >= {"ctc", "smc_sector", "smc_tde", "pc"}
    (literal,) = [r for r in rows if r.controller == "pc_literal"]
    assert literal.verdict == "not supported" and "not linear at zero error" in literal.evidence
    for row in rows:
        if row.family:
            assert "tolerances" in row.covers and row.radius is not None
    assert len(result.orientations_deg) + len(result.unreachable_deg) == 8 + 4 * 2
    # margins for every controller, whatever its structure (the delay law and the literal PC)
    assert {row.controller for row in result.margins} == {
        "ctc",
        "smc",
        "smc_tde",
        "pc",
        "pc_literal",
    }
    # the saturation analysis on that robot, for the laws with a linear primary family
    assert set(result.saturation) == {"ctc", "pc"}
    assert result.continuum_note == "not run (no time budget)"


def _campaign_samples_inside(result, controllers):
    """Per controller: the shipped Table IV campaign's samples inside its certified set."""
    from rspm_drake.simulation.campaign import load_campaign, sample_scenario

    spec = load_campaign(ROOT_CAMPAIGNS / "table_iv_box.yaml")
    primary = {}
    for row in findings(result):
        primary.setdefault(row.controller, row)
    inside = {}
    for controller in controllers:
        certified = primary[controller].radius
        inside[controller] = [
            i for i in range(len(spec.samples()))
            if result.uncertainty.radius_of(sample_scenario(spec, i, controller).model.scales())
            <= certified
        ]  # fmt: skip
    return spec, inside


def _no_unstable_sample_inside(result, controllers):
    from rspm_drake.simulation.batch import simulate_batch
    from rspm_drake.simulation.campaign import sample_scenario

    spec, inside = _campaign_samples_inside(result, controllers)
    for controller, samples in inside.items():
        for i in samples:
            run = simulate_batch(sample_scenario(spec, i, controller))
            assert run.stable, f"{controller} sample #{i} is unstable inside its certified set"
    return inside


def test_the_per_parameter_tde_certificate_holds_no_unstable_campaign_sample(tmp_path):
    """SMC + TDE, unstable in 15 of the 1024 samples of the shipped Table IV campaign (one of
    them inside its uniform-slice radius): every sample inside its per-parameter certified
    set runs stable (a contradiction here fails the test, not a red cell)."""
    data = yaml.safe_load(paper_scenario_path("ideal").read_text())
    data["controllers"] = [c for c in data["controllers"] if c["name"] == "smc_tde"]
    path = tmp_path / "tde.yaml"
    path.write_text(yaml.safe_dump(data))
    result = verify_scenario(path, config=ScenarioVerifyConfig(margin_times=()), quiet=True)
    (row,) = [r for r in findings(result) if r.family == "smc_tde"]
    assert row.radius < row.uniform_radius  # the per-parameter box is the harder set
    inside = _no_unstable_sample_inside(result, ["smc_tde"])
    assert inside["smc_tde"]  # the check is not empty


@pytest.mark.slow
def test_no_per_parameter_certificate_holds_an_unstable_campaign_sample(tmp_path):
    """The same for CTC, SMC and the PC (their full per-parameter certificates, minutes)."""
    result = verify_scenario(
        paper_scenario_path("ideal"), config=ScenarioVerifyConfig(margin_times=()), quiet=True
    )
    inside = _no_unstable_sample_inside(result, ["ctc", "smc", "pc"])
    assert all(inside.values())


def test_a_proved_covering_of_the_tube_holds_at_random_points_of_it(paper):
    """(d) of the scenario verification: when the covering proves CTC on the tube × the
    uniform slice, its P re-checks at random orientations of the tube and models of the slice
    (an independent evaluation of Δ, not the enclosures)."""
    from rspm_drake.analysis import continuum

    trajectory = setups.paper_scenario("ideal").desired_trajectory()
    result = continuum.cover_tube(paper, trajectory, "ctc", TABLE_IV.uniform_slice(),
                                  continuum.ContinuumConfig(max_depth=2), tube_deg=3.0,
                                  quiet=True)  # fmt: skip
    if not result.proved:
        pytest.skip("the covering hit its budget on this machine: nothing proved to re-check")
    region = continuum.tube_region(trajectory, 3.0, 1.5)
    rng = np.random.default_rng(4)
    bounds = np.radians(np.asarray(region.bounds_deg))
    x = rng.uniform(bounds[:, 0], bounds[:, 1], (40, 3))
    inertia_half, kinematic_half = TABLE_IV.uniform_slice()
    pairs = np.column_stack([rng.uniform(1 - inertia_half, 1 + inertia_half, 40),
                             rng.uniform(1 - kinematic_half, 1 + kinematic_half, 40)])  # fmt: skip
    ops = error_model.operating_set(n_box=1, n_trajectory=1, n_tube=0, duration_s=4.0)
    ops = error_model.OperatingSet(**{**ops.__dict__, "X": x})
    deltas = error_model.MismatchModel(paper, ops).delta(pairs).delta
    family = error_model.error_family("ctc", deltas)
    lmi = np.swapaxes(family.A, 1, 2) @ result.P + result.P @ family.A
    assert np.linalg.eigvalsh(lmi).max() < 0.0


def test_a_set_without_a_uniform_slice_is_covered_on_the_continuum_factor_by_factor(paper):
    """(d) of the scenario verification for a set whose bodies have ranges of their own (no
    uniform slice): the covering runs over the set itself (each factor on its own: alpha1 a
    cell coordinate, the inertia at its 4 vertices), says so, and its P re-checks at random
    orientations of the tube and models *inside* the set (random per-body factors; Δ from
    the scaled model, not the enclosures)."""
    from rspm_drake.analysis import continuum
    from rspm_drake.analysis.families import paper_families
    from rspm_drake.analysis.scenario_verification import _coverings

    tolerances = UncertaintySet.from_ranges(
        "tolerances", proximal_inertia=(0.98, 1.02), distal_inertia=(0.99, 1.01),
        alpha1=(0.995, 1.005),
    )  # fmt: skip
    with pytest.raises(ParameterError, match="no uniform slice"):
        tolerances.uniform_slice()
    trajectory = setups.paper_scenario("ideal").desired_trajectory()
    config = dataclasses.replace(ScenarioVerifyConfig.quick(), continuum_budget_s=60.0)
    found, note = _coverings(paper, trajectory, {"ctc": paper_families()["ctc"]}, tolerances,
                             None, config, quiet=True)  # fmt: skip
    assert note == ""
    result = found["ctc"]
    assert "alpha1 × [0.995, 1.005]" in result.uncertainty
    assert "proximal_inertia × [0.98, 1.02]" in result.uncertainty
    assert "together" not in result.uncertainty
    assert result.proved, "a ±2 % set on the phi tube: proved within a minute"
    region = continuum.tube_region(trajectory, config.tube_deg, config.continuum.tube_cell_deg)
    rng = np.random.default_rng(9)
    bounds = np.radians(np.asarray(region.bounds_deg))
    for _ in range(40):
        x = rng.uniform(bounds[:, 0], bounds[:, 1])
        model = scaled_parameters(paper, proximal_inertia=rng.uniform(0.98, 1.02),
                                  distal_inertia=rng.uniform(0.99, 1.01),
                                  alpha1=rng.uniform(0.995, 1.005))  # fmt: skip
        delta = inertia_mismatch(task_space_dynamics(paper, x, np.zeros(3))[0],
                                 task_space_dynamics(model, x, np.zeros(3))[0])  # fmt: skip
        a = error_model.error_family("ctc", delta[None]).A
        lmi = np.swapaxes(a, 1, 2) @ result.P + result.P @ a
        assert np.linalg.eigvalsh(lmi).max() < 0.0


def test_a_robot_whose_box_is_partly_unreachable_gets_that_part_named(tmp_path):
    """alpha1 = alpha2 = 60°: some sampled orientations of the ±25° box are out of its
    workspace; they are left out of every certificate and named, each truly unreachable."""
    from rspm_drake.analysis.scenario_verification import render_markdown, to_json
    from rspm_drake.errors import WorkspaceError
    from rspm_drake.model.kinematics import inverse_kinematics
    from rspm_drake.model.params import RobotParams

    data = yaml.safe_load(PAPER_YAML.read_text())
    data["geometry"]["alpha1_deg"] = data["geometry"]["alpha2_deg"] = 60.0
    robot_file = tmp_path / "short_links.yaml"
    robot_file.write_text(yaml.safe_dump(data))
    scenario = yaml.safe_load(paper_scenario_path("ideal").read_text())
    scenario["controllers"] = [c for c in scenario["controllers"] if c["name"] == "ctc"]
    scenario_file = tmp_path / "ctc.yaml"
    scenario_file.write_text(yaml.safe_dump(scenario))
    config = dataclasses.replace(
        ScenarioVerifyConfig.quick(), n_box=48, continuum_budget_s=0.0, saturation=None,
        margin_times=(),
    )  # fmt: skip
    result = verify_scenario(scenario_file, robot_file=robot_file, config=config, quiet=True)
    robot = RobotParams.from_yaml(robot_file)
    assert len(result.unreachable_deg) > 0
    for x_deg in result.unreachable_deg:
        with pytest.raises(WorkspaceError):
            inverse_kinematics(robot, np.radians(x_deg))
    assert f"{len(result.unreachable_deg)} sampled orientations are unreachable" in (
        render_markdown(result)
    )
    assert len(to_json(result)["unreachable_deg"]) == len(result.unreachable_deg)
    assert {r.family for r in findings(result)} == {"ctc", "ctc_sampled"}


def test_centre_of_mass_tolerances_in_metres_are_sampled_factors_without_a_uniform_slice(
    tmp_path, paper
):
    """A set of centre-of-mass tolerances (absolute, metres): the model's distances are the
    range's ends at its vertices, H changes with them (Δ ≠ I), the certificate points hold
    the distances' vertices and interior samples, and the set has no uniform slice of the
    paper's kind (which keeps every distance), said, not guessed."""
    path = tmp_path / "com.yaml"
    path.write_text(yaml.safe_dump({"name": "com", "factors": {
        "distal_com": {"range": [0.18, 0.2], "units": "absolute"},
        "platform_com": {"range": [0.9, 1.1]},
    }}))  # fmt: skip
    found = load_uncertainty(path, robot=paper)
    assert found.varying == ("distal_com", "platform_com")
    ends = sorted(found.model(paper, v).distal_com_radius for v in found.vertices())
    assert ends[0] == pytest.approx(0.18, rel=1e-12) and ends[-1] == pytest.approx(0.2, rel=1e-12)
    top = found.model(paper, found.vertices()[-1])
    assert_allclose(top.platform_com, 1.1 * paper.platform_com, rtol=1e-15)
    assert top.proximal_com_radius == paper.proximal_com_radius
    points = found.certificate_points(n_random=3, seed=0)
    assert len(points) == 4 + 1 + 3  # the distances' vertices, the nominal, the draws
    assert all(found.contains(p) for p in points)
    ops = error_model.operating_set(n_box=4, n_trajectory=2, n_tube=1, duration_s=4.0)
    deltas = error_model.MismatchModel(paper, ops).delta(points).delta
    assert np.abs(deltas - np.eye(3)).max() > 1e-3
    with pytest.raises(ParameterError, match=r"no uniform slice.*\['distal_com', 'platform_com'\]"):
        found.uniform_slice()
    path.write_text(
        yaml.safe_dump(
            {"name": "com", "factors": {"distal_com": {"range": [0.2, 0.3], "units": "absolute"}}}
        )
    )
    with pytest.raises(ParameterError, match=r"\[0.2, 0.3\] m does not hold the nominal 0.192 m"):
        load_uncertainty(path, robot=paper)


def test_the_per_parameter_ellipsoid_bound_holds_along_simulations_of_its_models(tmp_path):
    """(b') of the scenario verification: the invariant ellipsoid found on the set scaled to
    min(1, certified r) bounds ‖e‖ along simulations of that set's sampled models driven by
    inputs of norm 1 (rad/s²) from rest: an independent integration, not the LMI."""
    from scipy.integrate import solve_ivp

    from rspm_drake.analysis.scenario_verification import ellipsoid_findings, to_json

    scenario = yaml.safe_load(paper_scenario_path("ideal").read_text())
    scenario["controllers"] = [c for c in scenario["controllers"] if c["name"] == "ctc"]
    path = tmp_path / "ctc.yaml"
    path.write_text(yaml.safe_dump(scenario))
    config = dataclasses.replace(
        ScenarioVerifyConfig.quick(), continuum_budget_s=0.0, saturation=None, margin_times=()
    )
    result = verify_scenario(path, config=config, quiet=True)
    (found,) = ellipsoid_findings(result)  # the sampled-data family is discrete: no ellipsoid
    (certificate,) = [c for c in result.certificates if c.family.name == found.family]
    assert found.verdict == "proved (sampled set)"
    assert found.set_radius == min(1.0, certificate.radius.radius) > 0.0
    assert to_json(result)["ellipsoid"][0]["gain_deg_per_rad_s2"] == found.gain_deg
    ops = error_model.operating_set(n_box=1, n_trajectory=1, n_tube=0, duration_s=4.0)
    ops = error_model.OperatingSet(**{**ops.__dict__, "X": np.radians(result.orientations_deg)})
    points = TABLE_IV.scaled(found.set_radius).certificate_points(config.n_random, config.seed)
    family = error_model.error_family(
        certificate.family, error_model.MismatchModel(RobotParams.paper(), ops).delta(points).delta
    )
    gain = np.radians(found.gain_deg)
    rng = np.random.default_rng(3)
    worst = 0.0
    for k in rng.choice(len(family.A), 6, replace=False):
        a, b, c = family.A[k], family.B[k], family.C
        omega = rng.uniform(0.5, 20.0, 3)

        def rhs(t, xi, a=a, b=b, omega=omega):
            nu = np.sin(omega * t + np.arange(3))
            return a @ xi + b @ (nu / max(np.linalg.norm(nu), 1e-12))

        run = solve_ivp(rhs, (0.0, 5.0), np.zeros(a.shape[0]), max_step=0.005, rtol=1e-8)
        peak = float(np.linalg.norm(c @ run.y, axis=0).max())
        worst = max(worst, peak)
        assert peak <= gain * (1.0 + 1e-6), f"model #{k}: ‖e‖ = {peak:.3g} > G = {gain:.3g}"
    assert worst > 0.0
    # the S-procedure LMI of its Y, re-evaluated here at every sampled model (ν̄ = 1)
    y, alpha = certificate.ellipsoid.Y, found.alpha
    for a, b in zip(family.A, family.B, strict=True):
        block = np.block([[a @ y + y @ a.T + alpha * y, b], [b.T, -alpha * np.eye(3)]])
        assert np.linalg.eigvalsh(block).max() <= 1e-9 * np.abs(block).max()
    assert np.isclose(np.sqrt(np.linalg.eigvalsh(family.C @ y @ family.C.T).max()), gain)
