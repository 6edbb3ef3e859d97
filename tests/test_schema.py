"""The shared YAML field checks (``rspm_drake.schema``): each refuses what it should with the
reader's own exception, and its message names the field, the bad value and what is expected;
the scenario, campaign, limits and robot readers raise through them."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import pytest
import yaml

from rspm_drake.errors import CampaignError, ParameterError, ScenarioError
from rspm_drake.model.limits import PatientProfile, RobotLimits
from rspm_drake.model.params import PAPER_YAML, RobotParams
from rspm_drake.schema import Checks
from rspm_drake.simulation.campaign import campaign_from_dict
from rspm_drake.simulation.scenario import paper_scenario_path, scenarios_from_dict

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
    with pytest.raises(ParameterError, match="max_speed_deg_s = nan deg/s is not valid"):
        PatientProfile.from_yaml(path)  # the range check of the profile, as before
    robot = yaml.safe_load(PAPER_YAML.read_text())
    robot["bodies"]["distal"]["inertia_g_mm2"]["Ixy"] = float("inf")
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(robot))
    with pytest.raises(ParameterError, match=r"bodies\.distal\.inertia_g_mm2\.Ixy = inf is not"):
        RobotParams.from_yaml(path)
