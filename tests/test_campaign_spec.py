"""Campaign files: the shipped ones load, designs place their samples where they say, seeds do
not depend on chunking, a sample changes exactly its factors' parameters, per-parameter
scaling generalises ``perturbed``, bad input is refused naming the field, and the content
key follows the content, not the formatting."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose, assert_array_equal

from rspm_drake.errors import CampaignError, ParameterError, ScenarioError
from rspm_drake.model.ankle import AnkleParams
from rspm_drake.model.params import (
    INERTIA_SCALES,
    KINEMATIC_SCALES,
    MODEL_SCALES,
    RobotParams,
    perturbed,
    scaled_parameters,
    uniform_scale,
)
from rspm_drake.simulation.campaign import (
    FACTORS,
    SHIPPED_CAMPAIGNS,
    load_campaign,
    sample_scenario,
    sample_seeds,
    shipped_campaign_path,
)
from rspm_drake.simulation.closed_loop import build_diagram
from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import (
    ModelConfig,
    load_scenario,
    paper_scenario_path,
    scenarios_from_dict,
)


def campaign_dict(**changes) -> dict:
    """A small valid campaign on the ideal row; ``changes`` replace top-level keys."""
    data = {
        "name": "probe",
        "base": "ideal",
        "controllers": ["ctc", "pc"],
        "seed": 11,
        "design": {"kind": "sobol", "samples": 16},
        "factors": [
            {"name": "alpha1", "range": [0.9, 1.1], "units": "relative"},
            {"name": "platform_inertia", "range": [0.7, 1.3], "units": "relative"},
        ],
    }
    data.update(changes)
    return data


def load(tmp_path, data: dict, name: str = "campaign.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return load_campaign(path)


def one_value(name: str, value: float, units: str, base: str = "ideal", controller="pc") -> dict:
    """A campaign of one sample on ``base``: factor ``name`` at ``value``."""
    factor = {"name": name, "values": [value], "units": units}
    return campaign_dict(
        base=base, design={"kind": "vertices"}, factors=[factor], controllers=[controller]
    )


def factor_value(name: str, values: dict) -> float:
    """Model factor ``name`` in ``FACTORS[name].unit`` (kg, m or deg) from ``model_values``."""
    return values[name] if name.endswith(("_inertia", "_com")) else math.degrees(values[name])


def model_values(params: RobotParams) -> dict[str, float]:
    """Every parameter ``scaled_parameters`` can scale, plus what it must keep."""
    values = {
        "alpha1": params.alpha1,
        "alpha2": params.alpha2,
        "gamma": params.gamma,
        "eta_1": params.eta[0],
        "eta_2": params.eta[1],
        "eta_3": params.eta[2],
        "proximal_com": params.proximal_com_radius,
        "distal_com": params.distal_com_radius,
        "platform_com": float(np.linalg.norm(params.platform_com)),
    }
    for body in ("proximal", "distal", "platform"):
        values[f"{body}_inertia"] = getattr(params, body).mass
        for k, entry in enumerate(getattr(params, body).inertia.ravel()):
            values[f"{body}_inertia[{k}]"] = entry
    for k in range(3):
        values[f"platform_com[{k}]"] = params.platform_com[k]
        values[f"gravity[{k}]"] = params.gravity[k]
    return values


# -- the shipped campaigns ---------------------------------------------------------------------
@pytest.mark.parametrize("name", SHIPPED_CAMPAIGNS)
def test_every_shipped_campaign_loads_and_every_sample_is_a_valid_scenario(name):
    spec = load_campaign(shipped_campaign_path(name))
    samples = spec.samples()
    assert samples.shape == (spec.sample_count, len(spec.factors))
    assert np.all(np.isfinite(samples))
    for controller in spec.controllers:
        for index in (0, spec.sample_count - 1):
            run = sample_scenario(spec, index, controller)
            assert run.controller.name == controller
            again = scenarios_from_dict(yaml.safe_load(run.to_yaml_text()))[0]
            assert again == run  # a run folder's scenario.yaml loads back to the same run


def test_the_table_iv_box_is_four_controllers_over_1024_sobol_samples_of_the_box():
    spec = load_campaign(shipped_campaign_path("table_iv_box"))
    assert spec.controllers == ("ctc", "smc", "smc_tde", "pc")
    assert (spec.design.kind, spec.sample_count) == ("sobol", 1024)
    assert spec.factor_names == INERTIA_SCALES + KINEMATIC_SCALES  # Table IV: no centres of mass
    for factor in spec.factors:
        half_width = 0.30 if factor.name.endswith("_inertia") else 0.15
        assert (factor.units, factor.low, factor.high) == (
            "relative",
            1 - half_width,
            1 + half_width,
        )
    run = sample_scenario(spec, 7, "smc")
    assert (run.duration_s, run.noise.percent_of_peak) == (12.0, 0.01)
    assert run.disturbance.enabled is False


def test_the_table_v_population_spans_the_patient_ranges_of_scenarios_md():
    spec = load_campaign(shipped_campaign_path("table_v_population"))
    assert spec.controllers == ("pc_none", "pc_lpm", "pc_rlpm")
    assert spec.design.kind == "latin_hypercube"
    expected = {
        "f0_nm": (0.5, 3.0),
        "k_dorsi_nm_per_deg": (0.02, 0.08),
        "k_plantar_nm_per_deg": (0.2, 0.6),
        "hysteresis_nm": (0.2, 1.0),
        "yield_angle_deg": (2.0, 8.0),
        "foot_mass_kg": (0.8, 1.5),
    }
    assert {f.name: (f.low, f.high) for f in spec.factors} == expected
    actual = AnkleParams()  # scenarios.md's actual ankle lies inside the population
    for name, (low, high) in expected.items():
        assert low < getattr(actual, name) < high
    for index in range(0, spec.sample_count, 37):
        ankle = sample_scenario(spec, index, "pc_rlpm").ankle
        assert ankle.lpm_case == 1  # the compensation still predicts the nominal patient
        assert_allclose(
            [getattr(ankle.ankle_params(), name) for name in expected], spec.samples()[index]
        )


def test_the_disturbance_sweep_scales_the_calibrated_disturbance_from_zero_to_twice():
    spec = load_campaign(shipped_campaign_path("disturbance_sweep"))
    base = load_scenario(paper_scenario_path("disturbance"), "pc")
    assert spec.design.kind == "grid"
    scales = [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0]
    assert_allclose(spec.samples()[:, 0], np.multiply(scales, base.disturbance.pulse_amplitude_nm))
    for index, scale in enumerate(scales):
        d = sample_scenario(spec, index, "pc").disturbance
        assert d.enabled
        assert_allclose(d.sine_amplitude_nm, scale * base.disturbance.sine_amplitude_nm)
        assert_allclose(d.pulse_amplitude_nm, scale * base.disturbance.pulse_amplitude_nm)
        assert d.pulse_times_s == base.disturbance.pulse_times_s


# -- designs ------------------------------------------------------------------------------------
@pytest.mark.parametrize(("kind", "samples"), [("sobol", 64), ("latin_hypercube", 50)])
@pytest.mark.parametrize("scramble", [True, False])
def test_sobol_and_latin_hypercube_points_are_in_their_ranges_and_balanced(
    tmp_path, kind, samples, scramble
):
    spec = load(
        tmp_path, campaign_dict(design={"kind": kind, "samples": samples, "scramble": scramble})
    )
    unit = spec.unit_samples()
    assert unit.shape == (samples, 2)
    for column in unit.T:  # one point in each of the N intervals [k/N, (k+1)/N)
        assert_array_equal(np.sort(np.floor(column * samples)), np.arange(samples))
    base = load_scenario(paper_scenario_path("ideal"), "pc").controller_model()
    alpha1_deg, platform_kg = math.degrees(base.alpha1), base.platform.mass
    values = spec.samples()
    assert np.all((0.9 * alpha1_deg <= values[:, 0]) & (values[:, 0] <= 1.1 * alpha1_deg))
    assert np.all((0.7 * platform_kg <= values[:, 1]) & (values[:, 1] <= 1.3 * platform_kg))


def test_a_random_design_is_uniform_in_the_range_and_seeded(tmp_path):
    data = campaign_dict(design={"kind": "random", "samples": 400})
    spec = load(tmp_path, data)
    unit = spec.unit_samples()
    assert np.all((unit >= 0.0) & (unit < 1.0))
    assert_allclose(unit.mean(axis=0), 0.5, atol=0.05)
    assert_array_equal(load(tmp_path, data, "again.yaml").unit_samples(), unit)
    other = load(tmp_path, campaign_dict(design={"kind": "random", "samples": 400, "seed": 2}))
    assert not np.array_equal(other.unit_samples(), unit)


def test_the_grid_is_the_full_product_of_levels_and_sets(tmp_path):
    factors = [
        {"name": "alpha1", "range": [0.9, 1.1], "levels": 3, "units": "relative"},
        {"name": "gamma", "range": [55.0, 65.0], "levels": 4, "units": "absolute"},
        {"name": "distal_inertia", "values": [0.8, 1.2], "units": "relative"},
    ]
    spec = load(tmp_path, campaign_dict(design={"kind": "grid"}, factors=factors))
    assert spec.sample_count == 3 * 4 * 2
    base = load_scenario(paper_scenario_path("ideal"), "pc").controller_model()
    expected = itertools.product(
        math.degrees(base.alpha1) * np.array([0.9, 1.0, 1.1]),
        np.linspace(55.0, 65.0, 4),
        base.distal.mass * np.array([0.8, 1.2]),
    )
    assert_allclose(spec.samples(), np.array(list(expected)), rtol=1e-15)


def test_the_vertices_are_the_two_to_the_k_corners_of_the_box(tmp_path):
    factors = [
        {"name": "alpha2", "range": [0.9, 1.1], "units": "relative"},
        {"name": "eta_2", "range": [110.0, 130.0], "units": "absolute"},
        {"name": "proximal_inertia", "range": [0.7, 1.3], "units": "relative"},
    ]
    spec = load(tmp_path, campaign_dict(design={"kind": "vertices"}, factors=factors))
    assert spec.sample_count == 2**3
    corners = {tuple(row) for row in spec.unit_samples()}
    assert corners == set(itertools.product((0.0, 1.0), repeat=3))
    draws = spec.samples()
    assert set(draws[:, 1]) == {110.0, 130.0}  # the ends exactly, not to rounding


def test_relative_factors_multiply_the_base_value_and_absolute_ones_replace_it(tmp_path):
    # upper_bound's controllers' model already has alpha1 x 1.15: relative multiplies that.
    upper = load_scenario(paper_scenario_path("upper_bound"), "pc")
    base_deg = math.degrees(upper.controller_model().alpha1)
    relative = load(tmp_path, one_value("alpha1", 1.1, "relative", base="upper_bound"))
    absolute = load(tmp_path, one_value("alpha1", 80.0, "absolute", base="upper_bound"), "b.yaml")
    assert_allclose(relative.samples()[0, 0], 1.1 * base_deg, rtol=1e-15)
    assert absolute.samples()[0, 0] == 80.0
    for spec in (relative, absolute):
        model = sample_scenario(spec, 0, "pc").controller_model()
        assert_allclose(math.degrees(model.alpha1), spec.samples()[0, 0], rtol=1e-14)
        assert_allclose(model.alpha2, upper.controller_model().alpha2, rtol=0)  # untouched


# -- seeds --------------------------------------------------------------------------------------
def test_sample_seeds_do_not_depend_on_chunking_and_are_distinct():
    spec = load_campaign(shipped_campaign_path("table_iv_box"))
    every = sample_seeds(spec)
    assert len(every) == spec.sample_count == len(set(every))
    assert sample_seeds(spec, range(5, 10)) == every[5:10]
    assert [sample_seeds(spec, [i])[0] for i in (1023, 0, 512)] == [
        every[1023],
        every[0],
        every[512],
    ]
    children = np.random.SeedSequence(spec.seed).spawn(spec.sample_count)
    assert every[9] == int(children[9].generate_state(1, np.uint64)[0]) >> 1
    assert all(0 <= seed < 2**63 for seed in every)
    runs = [sample_scenario(spec, 9, c) for c in spec.controllers]
    assert {run.seed for run in runs} == {every[9]}  # every controller sees the same noise


def test_sample_seeds_follow_the_campaign_seed_only(tmp_path):
    spec = load(tmp_path, campaign_dict())
    bigger = load(tmp_path, campaign_dict(design={"kind": "sobol", "samples": 64}), "b.yaml")
    reseeded = load(tmp_path, campaign_dict(seed=12), "c.yaml")
    assert sample_seeds(bigger)[:16] == sample_seeds(spec)  # N does not matter
    assert not set(sample_seeds(reseeded)) & set(sample_seeds(spec))


def test_the_noise_seed_factor_sets_the_scenario_seed(tmp_path):
    factors = [
        {"name": "noise_seed", "values": [7, 11, 13], "units": "absolute"},
        {"name": "gamma", "range": [0.95, 1.05], "units": "relative"},
    ]
    spec = load(tmp_path, campaign_dict(design={"kind": "vertices"}, factors=factors, noise=True))
    seeds = [sample_scenario(spec, i, "ctc").seed for i in range(spec.sample_count)]
    assert seeds == [7, 7, 11, 11, 13, 13]


# -- a sample changes exactly its factor --------------------------------------------------------
@pytest.mark.parametrize("name", MODEL_SCALES)
@pytest.mark.parametrize("units", ["relative", "absolute"])
def test_a_model_factor_changes_exactly_its_parameter_of_the_controllers_model(
    tmp_path, name, units
):
    base = load_scenario(paper_scenario_path("upper_bound"), "pc")
    before = model_values(base.controller_model())
    scale = 1.05
    value = scale if units == "relative" else scale * factor_value(name, before)
    spec = load(tmp_path, one_value(name, value, units, base="upper_bound"))
    run = sample_scenario(spec, 0, "pc")
    after = model_values(run.controller_model())
    changed = {k for k in before if after[k] != before[k]}
    own = {k for k in before if k in (name, f"{name}_inertia") or k.startswith(f"{name}[")}
    assert changed == {k for k in own if before[k] != 0.0}
    for k in changed:
        assert_allclose(after[k], scale * before[k], rtol=1e-14)
    assert_allclose(factor_value(name, after), spec.samples()[0, 0], rtol=1e-14)
    # the rest of the scenario is the base's: the plant robot, noise, disturbance, the ankle
    assert run.robot().packed.tobytes() == base.robot().packed.tobytes()
    assert (
        run.replace(name=base.name, description=base.description, seed=base.seed, model=base.model)
        == base
    )


ANKLE_FACTORS = [name for name, info in FACTORS.items() if info.target == "ankle"]


@pytest.mark.parametrize("name", ANKLE_FACTORS)
def test_an_ankle_factor_changes_exactly_its_field_of_the_actual_ankle(tmp_path, name):
    base = load_scenario(paper_scenario_path("ankle_case2"), "pc_rlpm")
    before = dataclasses.asdict(base.ankle.ankle_params())
    spec = load(tmp_path, one_value(name, 1.25, "relative", "ankle_case2", "pc_rlpm"))
    run = sample_scenario(spec, 0, "pc_rlpm")
    after = dataclasses.asdict(run.ankle.ankle_params())
    assert {k for k in before if after[k] != before[k]} == {name}
    assert_allclose(after[name], 1.25 * before[name], rtol=1e-15)
    assert run.ankle.linear_predictive_model() == base.ankle.linear_predictive_model()
    assert run.ankle.observer_gain == base.ankle.observer_gain
    assert (
        run.replace(name=base.name, description=base.description, seed=base.seed, ankle=base.ankle)
        == base
    )


def test_an_absolute_foot_mass_keeps_the_foots_box_and_centre_of_mass(tmp_path):
    spec = load(tmp_path, one_value("foot_mass_kg", 1.4, "absolute", "ankle_case1", "pc_rlpm"))
    mass, com, inertia = sample_scenario(spec, 0, "pc_rlpm").ankle.ankle_params().foot_payload
    nominal_mass, nominal_com, nominal_inertia = AnkleParams().foot_payload
    assert mass == 1.4
    assert_array_equal(com, nominal_com)
    assert_allclose(inertia, nominal_inertia * 1.4 / nominal_mass, rtol=1e-14)


@pytest.mark.parametrize(("value", "units"), [(1.5, "relative"), (3.0, "absolute")])
def test_the_disturbance_amplitude_scales_the_whole_profile(tmp_path, value, units):
    base = load_scenario(paper_scenario_path("disturbance"), "pc")
    spec = load(tmp_path, one_value("disturbance_amplitude", value, units, base="disturbance"))
    run = sample_scenario(spec, 0, "pc")
    ratio = 1.5  # 3.0 N·m absolute is 1.5 x the 2.0 N·m pulses
    assert_allclose(run.disturbance.pulse_amplitude_nm, ratio * base.disturbance.pulse_amplitude_nm)
    assert_allclose(run.disturbance.sine_amplitude_nm, ratio * base.disturbance.sine_amplitude_nm)
    unchanged = dataclasses.replace(
        run.disturbance,
        pulse_amplitude_nm=base.disturbance.pulse_amplitude_nm,
        sine_amplitude_nm=base.disturbance.sine_amplitude_nm,
    )
    assert unchanged == base.disturbance
    assert run.controller_model().packed.tobytes() == base.controller_model().packed.tobytes()


def test_the_campaigns_duration_and_noise_override_the_base(tmp_path):
    spec = load(tmp_path, campaign_dict(duration_s=2.5, noise=True))
    run = sample_scenario(spec, 3, "ctc")
    assert (run.duration_s, run.noise.percent_of_peak) == (2.5, 0.01)
    upper = load(tmp_path, campaign_dict(base="upper_bound", noise=False), "b.yaml")
    assert sample_scenario(upper, 3, "ctc").noise.percent_of_peak == 0.0


def test_a_sample_runs_with_its_model_in_the_closed_loop():
    spec = load_campaign(shipped_campaign_path("table_iv_box"))
    run = sample_scenario(spec, 21, "pc").replace(duration_s=0.5).with_plant("explicit")
    _, loop = build_diagram(run)
    assert loop.model.packed.tobytes() == run.controller_model().packed.tobytes()
    assert loop.robot.packed.tobytes() == RobotParams.paper().packed.tobytes()  # plant nominal
    assert (
        loop.model.packed.tobytes() != spec.base_scenario("pc").controller_model().packed.tobytes()
    )
    result = simulate(run)
    assert result.verdict.stable
    assert np.degrees(np.abs(result.x_d - result.x).max()) < 1.0


# -- per-parameter scaling ----------------------------------------------------------------------
@pytest.mark.parametrize(("inertia", "kinematic"), [(1.3, 1.15), (0.7, 0.85), (1.0, 1.0)])
def test_per_parameter_scaling_with_equal_scales_is_perturbed_to_the_last_bit(
    paper, inertia, kinematic
):
    scales = {n: uniform_scale(n, inertia, kinematic) for n in MODEL_SCALES}
    expected = perturbed(paper, inertia, kinematic)
    for got in (
        scaled_parameters(paper, **scales),
        load_scenario(paper_scenario_path("ideal"), "pc")
        .replace(model=ModelConfig(**{f"{n}_scale": s for n, s in scales.items()}))
        .controller_model(),
    ):
        assert got.packed.tobytes() == expected.packed.tobytes()
        assert model_values(got) == model_values(expected)


@pytest.mark.parametrize("name", MODEL_SCALES)
def test_scaled_parameters_scales_one_parameter_alone(paper, name):
    before, after = model_values(paper), model_values(scaled_parameters(paper, **{name: 1.2}))
    changed = {k for k in before if after[k] != before[k]}
    assert changed and all(k == name or k.startswith(f"{name}[") for k in changed)
    for k in changed:
        assert_allclose(after[k], 1.2 * before[k], rtol=1e-15)


def test_scaled_parameters_refuses_unknown_names_and_non_positive_scales(paper):
    with pytest.raises(ParameterError, match=r"unknown scale\(s\) \['eta_1'\]; expected some of"):
        scaled_parameters(paper, eta_1=1.1)
    with pytest.raises(
        ParameterError, match=r"gamma = 0.0 is not valid; expected a finite value > 0"
    ):
        scaled_parameters(paper, gamma=0.0)


def test_a_model_section_without_per_parameter_scales_writes_as_before():
    upper = load_scenario(paper_scenario_path("upper_bound"), "pc")
    assert upper.to_dict()["model"] == {"inertia_scale": 1.30, "kinematic_scale": 1.15}


# -- bad input ----------------------------------------------------------------------------------
def with_factor(**entry) -> dict:
    return campaign_dict(
        factors=[{"name": "alpha1", "range": [0.9, 1.1], "units": "relative", **entry}]
    )


BAD_CAMPAIGNS = {
    "unknown top-level key": (
        campaign_dict(sample=3),
        r"unknown key\(s\) \['sample'\]; expected only \['name', 'description', 'base'",
    ),
    "unknown factor": (
        campaign_dict(factors=[{"name": "alpah1", "range": [0.9, 1.1], "units": "relative"}]),
        r"factors\[0\] \(alpah1\)\.name: 'alpah1' is not a factor; expected one of "
        r"\['proximal_inertia', .*'alpha1'",
    ),
    "unknown factor key": (
        with_factor(low=0.9),
        r"factors\[0\] \(alpha1\): unknown key\(s\) \['low'\]; expected only "
        r"\['name', 'range', 'values', 'units', 'levels'\]",
    ),
    "empty range": (
        with_factor(range=[1.0, 1.0]),
        r"factors\[0\] \(alpha1\)\.range: \[1\.0, 1\.0\] is empty; expected low < high",
    ),
    "inverted range": (
        with_factor(range=[1.1, 0.9]),
        r"factors\[0\] \(alpha1\)\.range: \[1\.1, 0\.9\] is inverted; expected low < high",
    ),
    "range and values": (
        with_factor(values=[1.0]),
        r"factors\[0\] \(alpha1\): give a range: \[low, high\] or a set of values",
    ),
    "unknown units": (
        with_factor(units="percent"),
        r"factors\[0\] \(alpha1\)\.units: 'percent' is not a unit; "
        r"expected one of \['relative', 'absolute'\]",
    ),
    "missing units": (
        campaign_dict(factors=[{"name": "alpha1", "range": [0.9, 1.1]}]),
        r"factors\[0\] \(alpha1\)\.units: missing required key",
    ),
    "a range that leaves the workspace at home": (
        campaign_dict(factors=[{"name": "eta_3", "range": [0.5, 1.0], "units": "relative"}]),
        r"factors\[0\] \(eta_3\)\.range: 0\.5 \(relative\) leaves the controller's model unusable "
        r"at home x = 0 \(.*serial singularity.*\); expected values that keep the home pose "
        r"reachable, non-singular and cond\(J_sigma\) <= 20: down to about 0\.5\d+ from",
    ),
    "an absolute angle out of its range": (
        campaign_dict(factors=[{"name": "alpha2", "range": [90.0, 190.0], "units": "absolute"}]),
        r"factors\[0\] \(alpha2\)\.range: 190 \(absolute\) gives alpha2 = 190 deg; "
        r"expected in \(0, 180\) deg",
    ),
    "a relative inertia at zero": (
        campaign_dict(
            factors=[{"name": "distal_inertia", "values": [0.0, 1.0], "units": "relative"}]
        ),
        r"factors\[0\] \(distal_inertia\)\.values: 0 \(relative, x the base value 0\.\d+ kg\) "
        r"gives distal_inertia = 0 kg; expected > 0 kg",
    ),
    "a repeated factor": (
        campaign_dict(factors=[{"name": "gamma", "range": [0.9, 1.1], "units": "relative"}] * 2),
        r"factors\[1\] \(gamma\)\.name: 'gamma' is given twice",
    ),
    "zero samples": (
        campaign_dict(design={"kind": "latin_hypercube", "samples": 0}),
        r"design\.samples: 0 is out of range; expected >= 1",
    ),
    "a sobol count that is not a power of two": (
        campaign_dict(design={"kind": "sobol", "samples": 1000}),
        r"design\.samples: 1000 is not a power of two; the sobol design needs 2\^m samples "
        r"\(e\.g\. 512 or 1024\)",
    ),
    "a sample count that is not an integer": (
        campaign_dict(design={"kind": "random", "samples": "many"}),
        r"design\.samples: 'many' is not an integer",
    ),
    "an unknown design": (
        campaign_dict(design={"kind": "halton", "samples": 8}),
        r"design\.kind: 'halton' is not a design; expected one of \['sobol', 'latin_hypercube', "
        r"'grid', 'vertices', 'random'\]",
    ),
    "a grid range without levels": (
        campaign_dict(design={"kind": "grid"}),
        r"factors\[0\] \(alpha1\)\.levels: missing required key",
    ),
    "levels outside a grid": (
        with_factor(levels=3),
        r"factors\[0\] \(alpha1\)\.levels: only a range of the grid design takes levels",
    ),
    "a grid count that does not match": (
        campaign_dict(
            design={"kind": "grid", "samples": 10},
            factors=[{"name": "gamma", "range": [0.9, 1.1], "levels": 3, "units": "relative"}],
        ),
        r"design\.samples: 10 does not match the grid's 3 points .*give 3",
    ),
    "an unknown controller": (
        campaign_dict(controllers=["ctc", "pid"]),
        r"controllers\[1\]: 'pid' is not a controller of ideal\.yaml; expected one of "
        r"\['ctc', 'smc', 'smc_tde', 'pc', 'pc_literal'\]",
    ),
    "no controllers": (
        campaign_dict(controllers=[]),
        r"controllers: \[\] is not a non-empty list of controller names",
    ),
    "an ankle factor without an ankle": (
        campaign_dict(factors=[{"name": "f0_nm", "range": [0.5, 3.0], "units": "absolute"}]),
        r"factors\[0\] \(f0_nm\): the base scenario 'ideal' has no ankle section",
    ),
    "a negative stiffness": (
        campaign_dict(
            base="ankle_case1",
            controllers=["pc_lpm"],
            factors=[{"name": "k_plantar_nm_per_deg", "range": [-0.1, 0.5], "units": "absolute"}],
        ),
        r"factors\[0\] \(k_plantar_nm_per_deg\)\.range: -0\.1 \(absolute\) gives "
        r"k_plantar_nm_per_deg = -0\.1 N·m/deg; expected >= 0 N·m/deg",
    ),
    "a disturbance factor on a base without one": (
        campaign_dict(
            factors=[{"name": "disturbance_amplitude", "range": [0, 2], "units": "relative"}]
        ),
        r"factors\[0\] \(disturbance_amplitude\): the base scenario 'ideal' has its disturbance "
        r"disabled",
    ),
    "a noise seed range": (
        campaign_dict(factors=[{"name": "noise_seed", "range": [0, 10], "units": "absolute"}]),
        r"factors\[0\] \(noise_seed\): noise_seed takes a set of seeds in absolute units",
    ),
    "a noise seed without noise": (
        campaign_dict(factors=[{"name": "noise_seed", "values": [1, 2], "units": "absolute"}]),
        r"factors\[0\] \(noise_seed\): the runs have no measurement noise for the seed to vary",
    ),
    "a non-positive duration": (
        campaign_dict(duration_s=0),
        r"duration_s: 0\.0 is out of range; expected > 0 s",
    ),
    "an unknown base": (
        campaign_dict(base="nowhere.yaml"),
        r"base: 'nowhere\.yaml' is neither a shipped scenario \(one of \['ideal', .*\]\) nor a "
        r"scenario file \(.*nowhere\.yaml does not exist\)",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_CAMPAIGNS))
def test_bad_input_is_refused_naming_the_file_the_field_and_what_is_expected(tmp_path, case):
    data, message = BAD_CAMPAIGNS[case]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(CampaignError, match=message) as info:
        load_campaign(path)
    assert str(info.value).startswith(f"{path}: ")
    assert isinstance(info.value, ScenarioError)


def test_kinematic_factors_that_are_fine_alone_but_not_together_are_refused(tmp_path):
    # Each of these stays usable at home on its own; together they are refused (the check
    # runs every corner of the kinematic factors).
    factors = [
        {"name": "alpha1", "range": [0.5, 1.0], "units": "relative"},
        {"name": "gamma", "range": [1.0, 1.5], "units": "relative"},
        {"name": "alpha2", "range": [0.5, 1.0], "units": "relative"},
    ]
    alone = [campaign_dict(factors=[f]) for f in factors]
    for k, data in enumerate(alone):
        load(tmp_path, data, f"alone{k}.yaml")
    with pytest.raises(CampaignError, match=r"factors: the corner factors\[0\] \(alpha1\) = "):
        load(tmp_path, campaign_dict(factors=factors))


def test_a_sample_outside_the_campaign_is_refused(tmp_path):
    spec = load(tmp_path, campaign_dict())
    with pytest.raises(
        CampaignError, match=r"sample: 16 is out of range; expected 0 <= index < 16"
    ):
        sample_scenario(spec, 16, "ctc")
    with pytest.raises(CampaignError, match=r"'smc' is not a controller of this campaign"):
        sample_scenario(spec, 0, "smc")
    with pytest.raises(CampaignError, match=r"sample: -1 is out of range"):
        sample_seeds(spec, [-1])


# -- content key --------------------------------------------------------------------------------
def test_the_content_key_follows_the_content_not_the_formatting(tmp_path):
    key = load(tmp_path, campaign_dict()).content_key()
    reformatted = (
        "# a comment\nname: probe\ndescription: prose does not change the runs\n"
        "seed: 11\nbase: ideal\ncontrollers:\n  - ctc\n  - pc\n"
        "design: {samples: 16, kind: sobol}\n"
        "factors:\n"
        "  - units: relative   # flow or block style, key order, 0.90 or 0.9\n"
        "    name: alpha1\n    range: [0.90, 1.10]\n"
        "  - {name: platform_inertia, range: [0.7, 1.3], units: relative}\n"
    )
    path = tmp_path / "reformatted.yaml"
    path.write_text(reformatted)
    assert load_campaign(path).content_key() == key
    assert load(tmp_path, campaign_dict(controllers=["pc", "ctc"]), "o.yaml").content_key() == key
    assert load(tmp_path, campaign_dict(duration_s=12.0), "d.yaml").content_key() == key
    wider = campaign_dict()
    wider["factors"][0]["range"] = [0.9, 1.12]
    changed = {
        "a factor range": wider,
        "the design": campaign_dict(design={"kind": "sobol", "samples": 32}),
        "the seed": campaign_dict(seed=12),
        "the base": campaign_dict(base="upper_bound"),
        "the controllers": campaign_dict(controllers=["ctc"]),
        "the noise": campaign_dict(noise=True),
    }
    keys = {
        what: load(tmp_path, data, "changed.yaml").content_key() for what, data in changed.items()
    }
    assert key not in keys.values()
    assert len(set(keys.values())) == len(keys)


# -- an uncertainty set as the factors --------------------------------------------------------
def test_an_uncertainty_set_is_the_campaigns_factors(tmp_path):
    """``uncertainty: SET`` gives the set's varying factors as relative ranges, the same
    campaign (content key, samples) as listing them; a set file of one's own relative to the
    campaign file."""
    from rspm_drake.model.uncertainty import load_uncertainty

    table_iv = load_uncertainty()
    listed = campaign_dict(factors=[
        {"name": f.name, "range": [f.low, f.high], "units": "relative"}
        for f in table_iv.factors if f.low < f.high
    ])  # fmt: skip
    by_set = campaign_dict(uncertainty="table_iv_box")
    del by_set["factors"]
    a, b = load(tmp_path, listed, "listed.yaml"), load(tmp_path, by_set, "set.yaml")
    assert a.content_key() == b.content_key()
    assert_array_equal(a.samples(), b.samples())
    (tmp_path / "tolerances.yaml").write_text(yaml.safe_dump(
        {"name": "tolerances", "factors": {"alpha1": {"range": [0.99, 1.02]}}}))  # fmt: skip
    own = campaign_dict(uncertainty="tolerances.yaml")
    del own["factors"]
    spec = load(tmp_path, own, "own.yaml")
    assert spec.factor_names == ("alpha1",)
    values = spec.samples()[:, 0] / math.degrees(RobotParams.paper().alpha1)  # deg -> x nominal
    assert values.min() >= 0.99 and values.max() <= 1.02


def test_factors_and_an_uncertainty_set_are_one_or_the_other(tmp_path):
    with pytest.raises(CampaignError, match=r"give factors: .* or uncertainty: SET, exactly one"):
        load(tmp_path, campaign_dict(uncertainty="table_iv_box"))
    missing = campaign_dict(uncertainty="no_such_set.yaml")
    del missing["factors"]
    with pytest.raises(CampaignError, match=r"uncertainty: .*no such uncertainty file"):
        load(tmp_path, missing)
