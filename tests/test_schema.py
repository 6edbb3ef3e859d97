"""The shared YAML field checks (``rspm_drake.schema``): each refuses what it should with the
reader's own exception, and its message names the field, the bad value and what is expected;
the scenario, campaign, limits and robot readers raise through them."""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field

import pytest
import yaml

from rspm_drake.errors import CampaignError, ParameterError, ScenarioError
from rspm_drake.model.limits import PatientProfile, RobotLimits
from rspm_drake.model.params import PAPER_YAML, RobotParams
from rspm_drake.schema import RULE, Checks, rule
from rspm_drake.simulation import scenario as scenario_module
from rspm_drake.simulation.campaign import (
    SHIPPED_CAMPAIGNS,
    campaign_from_dict,
    load_campaign,
    shipped_campaign_path,
)
from rspm_drake.simulation.scenario import (
    PAPER_SCENARIOS,
    TABLE_V_SCENARIOS,
    load_scenario_file,
    paper_scenario_path,
    scenarios_from_dict,
)

CHECK = Checks(ScenarioError)


def refused(call, *args, **kwargs) -> str:
    """The message of the ScenarioError ``call(*args, **kwargs)`` raises."""
    with pytest.raises(ScenarioError) as info:
        call(*args, **kwargs)
    return str(info.value)


# -- numbers and integers ------------------------------------------------------------------
@pytest.mark.parametrize(
    ("value", "problem"),
    [
        ("1.5", "'1.5' is not a number"),
        (True, "True is not a number"),
        (None, "None is not a number"),
        ([1.0], "[1.0] is not a number"),
        (math.nan, "nan is not finite"),
        (-math.inf, "-inf is not finite"),
    ],
)
def test_number_refuses_what_is_not_a_finite_number_naming_field_and_value(value, problem):
    assert refused(CHECK.number, value, "plant.time_step_s") == f"plant.time_step_s: {problem}"


@pytest.mark.parametrize(
    ("value", "minimum", "exclusive", "expected"),
    [
        (0.0, 0.0, True, "0.0 is out of range; expected > 0"),
        (-1, 0.0, False, "-1 is out of range; expected >= 0"),
        (0.5, 1, True, "0.5 is out of range; expected > 1"),
    ],
)
def test_number_below_its_minimum_names_the_value_as_written_and_the_bound(
    value, minimum, exclusive, expected
):
    message = refused(CHECK.number, value, "f", minimum=minimum, exclusive=exclusive)
    assert message == f"f: {expected}"


def test_number_accepts_the_bound_only_when_inclusive_and_returns_a_float():
    assert CHECK.number(0, "f", minimum=0.0, exclusive=False) == 0.0
    assert type(CHECK.number(3, "f")) is float
    refused(CHECK.number, 0, "f", minimum=0.0)
    assert math.isnan(CHECK.number(math.nan, "f", finite=False))  # the caller checks the range


@pytest.mark.parametrize("value", [1.5, True, False, "3", None, math.inf, math.nan, [3]])
def test_integer_refuses_fractions_bools_text_and_non_finite_values(value):
    assert refused(CHECK.integer, value, "seed") == f"seed: {value!r} is not an integer"


def test_integer_accepts_whole_floats_as_ints_and_names_its_minimum():
    assert CHECK.integer(3.0, "seed") == 3
    assert type(CHECK.integer(3.0, "seed")) is int
    assert CHECK.integer(0, "seed", minimum=0) == 0
    assert refused(CHECK.integer, -1, "seed", minimum=0) == (
        "seed: -1 is out of range; expected >= 0"
    )


# -- choices, flags, names, lists ----------------------------------------------------------
def test_choice_lists_the_allowed_values():
    kinds = ("prototype", "explicit", "mujoco")
    assert CHECK.choice("explicit", kinds, "a plant", "plant.kind") == "explicit"
    assert refused(CHECK.choice, "simscape", kinds, "a plant", "plant.kind") == (
        "plant.kind: 'simscape' is not a plant; expected one of ['prototype', 'explicit', 'mujoco']"
    )


def test_choice_among_a_mappings_keys_refuses_an_unhashable_value_without_a_type_error():
    cases = {1: "one", 2: "two"}
    assert refused(CHECK.choice, [1], cases, "a case", "lpm_case") == (
        "lpm_case: [1] is not a case; expected one of [1, 2]"
    )


def test_boolean_takes_only_true_or_false_and_null_when_optional():
    assert CHECK.boolean(False, "enabled") is False
    assert refused(CHECK.boolean, "yes", "enabled") == "enabled: 'yes' is not true or false"
    assert refused(CHECK.boolean, 1, "enabled") == "enabled: 1 is not true or false"
    assert refused(CHECK.boolean, None, "enabled") == "enabled: None is not true or false"
    assert CHECK.boolean(None, "noise", optional=True) is None
    assert refused(CHECK.boolean, 0, "noise", optional=True) == (
        "noise: 0 is not true, false or null"
    )


@pytest.mark.parametrize("value", ["a-b", "", "two words", 3, None])
def test_a_name_is_letters_digits_and_underscores(value):
    assert refused(CHECK.name, value, "name") == (
        f"name: {value!r} is not a name (letters, digits and _ only)"
    )
    assert CHECK.name("pc_lpm2", "name") == "pc_lpm2"


def test_sequence_checks_the_type_and_the_length():
    assert CHECK.sequence([0.9, 1.1], "range", "a range [low, high]", length=2) == [0.9, 1.1]
    assert refused(CHECK.sequence, [1.0], "range", "a range [low, high]", length=2) == (
        "range: [1.0] is not a range [low, high]"
    )
    assert refused(CHECK.sequence, (1, 2), "range", "a range [low, high]", length=2) == (
        "range: (1, 2) is not a range [low, high]"
    )
    assert refused(CHECK.sequence, [], "values", "a non-empty list of values") == (
        "values: [] is not a non-empty list of values"
    )


def test_path_and_text():
    assert CHECK.path(None, "robot_file") is None
    assert refused(CHECK.path, 3, "robot_file") == "robot_file: 3 is not a file path"
    assert refused(CHECK.text, ["a"], "description") == "description: ['a'] is not text"


# -- mappings and keys ---------------------------------------------------------------------
def test_keys_names_the_unknown_keys_and_every_allowed_one():
    message = refused(CHECK.keys, {"seed": 1, "sead": 2}, ("name", "seed"), "f.yaml")
    assert message == "f.yaml: unknown key(s) ['sead']; expected only ['name', 'seed']"


def test_keys_of_mixed_types_are_listed_not_a_type_error():
    message = refused(CHECK.keys, {3: 1, "b": 2}, ("a",), "noise")
    assert message == "noise: unknown key(s) [3, 'b']; expected only ['a']"


def test_a_missing_key_is_named_by_its_path_with_the_joiner():
    assert refused(CHECK.keys, {}, ("kind",), "plant", required=("kind",)) == (
        "plant.kind: missing required key"
    )
    assert refused(CHECK.keys, {}, ("seed",), "f.yaml", required=("seed",), joiner=": ") == (
        "f.yaml: seed: missing required key"
    )


def test_mapping_names_the_type_it_got():
    assert refused(CHECK.mapping, [1, 2], "plant") == "plant: expected a mapping, got list"
    assert refused(CHECK.mapping, 3, "gains", "a mapping of gains") == (
        "gains: expected a mapping of gains, got int"
    )


@dataclass(frozen=True)
class _Probe:
    axis: str  # required
    ramp_s: float = 1.0
    times: tuple = field(default_factory=tuple)


def test_section_takes_a_dataclasses_fields_as_its_keys_those_without_default_required():
    assert CHECK.section(_Probe, {"axis": "phi"}, "trajectory") == {"axis": "phi"}
    assert refused(CHECK.section, _Probe, None, "trajectory") == (
        "trajectory.axis: missing required key"
    )
    assert refused(CHECK.section, _Probe, {"axis": "phi", "ramp": 1}, "trajectory") == (
        "trajectory: unknown key(s) ['ramp']; expected only ['axis', 'ramp_s', 'times']"
    )
    assert refused(CHECK.section, _Probe, "phi", "trajectory") == (
        "trajectory: expected a mapping, got str"
    )


# -- each reader's exception and style ------------------------------------------------------
def test_the_error_class_and_the_value_separator_are_the_readers():
    with pytest.raises(ParameterError, match=r"^bodies\.proximal\.mass_kg = 'abc' is not a"):
        Checks(ParameterError, separator=" = ").number("abc", "bodies.proximal.mass_kg")
    with pytest.raises(CampaignError) as info:
        Checks(CampaignError).integer(1.5, "design.samples")
    assert isinstance(info.value, ScenarioError)  # a campaign error is a scenario error


def _ideal() -> dict:
    return yaml.safe_load(paper_scenario_path("ideal").read_text())


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["plant"].update(kind="simscape"), r"plant\.kind: 'simscape' is not a plant"),
        (lambda d: d["noise"].update({3: 1}), r"noise: unknown key\(s\) \[3\]"),
        (lambda d: d.update(seed=1.5), r"seed: 1\.5 is not an integer"),
        (lambda d: d.update(seed=True), r"seed: True is not an integer"),
        (
            lambda d: d["controllers"][0].update(run_by_default="yes"),
            r"controllers\[0\] \(ctc\)\.run_by_default: 'yes' is not true or false",
        ),
    ],
)
def test_scenario_files_are_checked_by_the_shared_checks(edit, message):
    data = _ideal()
    edit(data)
    with pytest.raises(ScenarioError, match=rf"^ideal\.yaml: {message}"):
        scenarios_from_dict(data, "ideal.yaml")


@pytest.mark.parametrize(
    ("design", "message"),
    [
        ({"kind": "sobol", "samples": math.inf}, r"design\.samples: inf is not an integer"),
        ({"kind": "sobol", "samples": 16, "scramble": 1}, r"design\.scramble: 1 is not true or"),
        ({"kind": "grid", "seed": 3}, r"design: unknown key\(s\) \['seed'\] for the grid design; "
         r"expected only \['kind', 'samples'\]"),
    ],
)  # fmt: skip
def test_campaign_files_are_checked_by_the_shared_checks(design, message):
    data = {
        "name": "probe", "base": "ideal", "controllers": ["pc"], "seed": 1, "design": design,
        "factors": [{"name": "alpha1", "range": [0.9, 1.1], "units": "relative"}],
    }  # fmt: skip
    if design["kind"] == "grid":
        data["factors"][0]["levels"] = 2
    with pytest.raises(CampaignError, match=rf"^c\.yaml: {message}"):
        campaign_from_dict(data, "c.yaml")


def test_limits_and_robot_files_are_checked_by_the_shared_checks(tmp_path):
    path = tmp_path / "limits.yaml"
    path.write_text("robot_limits: {peak_torque_nm: true, 3: 1}\n")
    with pytest.raises(ParameterError, match=re.escape("robot_limits: unknown key(s) [3]")):
        RobotLimits.from_yaml(path)
    path.write_text("patient: {max_speed_deg_s: .nan}\n")
    with pytest.raises(ParameterError, match="max_speed_deg_s = nan is not finite; expected > 0"):
        PatientProfile.from_yaml(path)  # the field's rule, with its range and unit
    robot = yaml.safe_load(PAPER_YAML.read_text())
    robot["bodies"]["distal"]["inertia_g_mm2"]["Ixy"] = float("inf")
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(robot))
    with pytest.raises(ParameterError, match=r"bodies\.distal\.inertia_g_mm2\.Ixy = inf is not"):
        RobotParams.from_yaml(path)


# -- dataclasses as the schema: each field's rule next to it --------------------------------
@dataclass(frozen=True)
class _Ruled:
    kind: str = rule("a", choices=("a", "b"), what="a kind")
    step_s: float = rule(0.1, unit="s", gt=0.0)
    fraction: float | None = rule(None, gt=0.0, le=1.0)
    box_deg: float = rule(30.0, unit="°", ge=0.0, lt=90.0, reason="the singularity")
    count: int = rule(2, ge=1)
    case: int | None = rule(None, choices=(1, 2), what="a case")
    enabled: bool = rule(False)
    noise: bool | None = rule(None)
    label: str = rule("x", text="name")
    file: str | None = rule(None, text="path")
    rows: tuple = ()  # no rule: the reader's own check


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("kind", "c", "kind: 'c' is not a kind; expected one of ['a', 'b']"),
        ("step_s", 0, "step_s: 0 is out of range; expected > 0 s"),
        ("step_s", math.inf, "step_s: inf is not finite; expected > 0 s"),
        ("step_s", "1", "step_s: '1' is not a number"),
        ("fraction", 1.5, "fraction: 1.5 is out of range; expected 0 < fraction <= 1"),
        ("box_deg", 90, "box_deg: 90 is out of range; expected 0 <= box_deg < 90° (the "
         "singularity)"),
        ("count", 0, "count: 0 is out of range; expected >= 1"),
        ("count", 1.5, "count: 1.5 is not an integer"),
        ("case", 3.0, "case: 3.0 is not a case; expected one of [1, 2]"),
        ("case", "1", "case: '1' is not an integer"),
        ("enabled", None, "enabled: None is not true or false"),
        ("noise", 0, "noise: 0 is not true, false or null"),
        ("label", "a-b", "label: 'a-b' is not a name (letters, digits and _ only)"),
        ("file", 3, "file: 3 is not a file path"),
    ],
)  # fmt: skip
def test_a_fields_rule_refuses_naming_the_field_the_value_as_written_and_the_range(
    key, value, message
):
    assert refused(CHECK.fields, _Ruled, {key: value}, "s") == f"s.{message}"


def test_a_rule_gives_the_typed_value_and_null_where_the_annotation_allows_none():
    values = CHECK.fields(_Ruled, {"step_s": 1, "count": 3.0, "case": 2.0, "noise": None}, "s")
    assert values == {"step_s": 1.0, "count": 3, "case": 2, "noise": None}
    assert type(values["step_s"]) is float and type(values["count"]) is int
    assert CHECK.fields(_Ruled, {"fraction": None, "file": None}, "s") == {
        "fraction": None,
        "file": None,
    }
    with pytest.raises(TypeError, match=r"_Ruled\.rows has neither a rule nor a custom check"):
        CHECK.fields(_Ruled, {"rows": [1]}, "s")
    assert CHECK.fields(_Ruled, {"rows": [1]}, "s", lambda k, v, w: tuple(v)) == {"rows": (1,)}


def test_a_rule_applies_to_plain_values_only_and_choices_say_what_they_are():
    @dataclass
    class Wrong:
        rows: tuple = rule(())

    with pytest.raises(TypeError, match=r"Wrong\.rows: a rule applies to float, int, bool"):
        CHECK.field(Wrong, "rows", (), "rows")
    with pytest.raises(ValueError, match="needs what a choice is"):
        rule("a", choices=("a",))


def test_instance_checks_a_built_object_by_the_same_rules():
    CHECK.instance(_Ruled(), "probe: ")
    assert refused(CHECK.instance, _Ruled(count=0), "probe: ") == (
        "probe: count: 0 is out of range; expected >= 1"
    )
    with pytest.raises(ParameterError, match=r"^robot limits: peak_torque_nm = 0\.0 is out of"):
        RobotLimits(peak_torque_nm=0.0)  # __post_init__ checks the fields' rules


def _sections(run) -> list:
    sections = [run.plant, run.model, run.noise, run.disturbance, run.limits, run.supervisor]
    optional = [run.trajectory, run.protocol, run.ankle]
    return [run, run.controller, *sections, *(s for s in optional if s is not None)]


@pytest.mark.parametrize("name", PAPER_SCENARIOS + TABLE_V_SCENARIOS)
def test_every_shipped_scenario_and_its_documented_defaults_obey_the_declared_rules(name):
    for run in load_scenario_file(paper_scenario_path(name)):
        for section in _sections(run):
            CHECK.instance(section, f"{name}: ")
    for cls in (
        scenario_module.PlantConfig,
        scenario_module.ModelConfig,
        scenario_module.NoiseConfig,
        scenario_module.DisturbanceConfig,
        scenario_module.LimitsConfig,
        scenario_module.SupervisorConfig,
        scenario_module.AnkleConfig,
    ):
        CHECK.instance(cls(), f"{cls.__name__}: ")


@pytest.mark.parametrize("name", SHIPPED_CAMPAIGNS)
def test_every_shipped_campaign_obeys_the_declared_rules(name):
    spec = load_campaign(shipped_campaign_path(name))
    for obj in (spec, spec.design, *spec.factors):
        Checks(CampaignError).instance(obj, f"{name}: ")


def test_the_scenario_sections_declare_each_plain_field_once_with_its_rule():
    # The fields without a rule are the custom ones, each checked by its section's _parse.
    custom = {
        "TrajectoryConfig": {"amplitude_deg"},
        "DisturbanceConfig": {"pulse_times_s"},
        "ProtocolConfig": {"directions"},
        "AnkleConfig": {"actual", "lpm"},
        "ControllerConfig": {"kind", "gains"},
        "Scenario": {"trajectory", "controller", "plant", "model", "noise", "disturbance",
                     "limits", "supervisor", "ankle", "protocol"},
    }  # fmt: skip
    for name in (
        "PlantConfig", "ModelConfig", "TrajectoryConfig", "NoiseConfig", "DisturbanceConfig",
        "LimitsConfig", "SupervisorConfig", "ProtocolConfig", "AnkleConfig", "ControllerConfig",
        "Scenario",
    ):  # fmt: skip
        fields = dataclasses.fields(getattr(scenario_module, name))
        assert {f.name for f in fields if RULE not in f.metadata} == custom.get(name, set()), name
