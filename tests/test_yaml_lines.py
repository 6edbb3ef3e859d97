"""A refusal of a value in a YAML file names the line and column where the value is written
(scenario, campaign, limits, robot and uncertainty files), and says nothing else than the
same mapping built in code: the file's message is the mapping's message plus the line."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from rspm_drake.errors import CampaignError, ParameterError, ScenarioError
from rspm_drake.io import parse_yaml
from rspm_drake.model.limits import LIMITS_DIR, PatientProfile, RobotLimits
from rspm_drake.model.params import PAPER_YAML, RobotParams
from rspm_drake.model.uncertainty import UNCERTAINTY_DIR, load_uncertainty
from rspm_drake.simulation.campaign import CAMPAIGN_DIR, campaign_from_dict, load_campaign
from rspm_drake.simulation.scenario import (
    SCENARIO_DIR,
    load_scenario_file,
    scenarios_from_dict,
)

PACKAGE = Path(__file__).resolve().parents[1] / "rspm_drake"
LINE = re.compile(r" \(line (\d+), column (\d+)\)$")

# Line numbers on the right, for reading the cases below.
SCENARIO = """\
name: probe                     # 1
seed: 0                         # 2
duration_s: 2.0                 # 3
plant:                          # 4
  kind: explicit                # 5
  time_step_s: 0.0005           # 6
trajectory:                     # 7
  axis: phi                     # 8
  amplitude_deg: 10.0           # 9
  frequency_hz: 0.5             # 10
disturbance:                    # 11
  enabled: true                 # 12
  pulse_times_s:                # 13
    - [1.0, 2.0]                # 14
    - [1.5, 2.5]                # 15
    - [2.0, 3.0]                # 16
controllers:                    # 17
  - name: ctc                   # 18
    kind: ctc                   # 19
    period_s: 0.001             # 20
  - name: smc                   # 21
    kind: smc                   # 22
    period_s: 0.001             # 23
    gains: {kp: 4.0}            # 24
"""


def edited(text: str, line: int, old: str, new: str) -> str:
    """``text`` with ``old`` replaced by ``new`` on line ``line`` (from 1) only."""
    lines = text.splitlines(keepends=True)
    assert old in lines[line - 1], (old, lines[line - 1])
    lines[line - 1] = lines[line - 1].replace(old, new)
    return "".join(lines)


def refusal(error: type[Exception], call, *args) -> str:
    with pytest.raises(error) as info:
        call(*args)
    return str(info.value)


@pytest.mark.parametrize(
    ("line", "old", "new", "message", "at"),
    [
        (6, "0.0005", "fast", "plant.time_step_s: 'fast' is not a number", (6, 3)),
        (5, "kind", "kinnd", "plant: unknown key(s) ['kinnd']; expected only", (5, 3)),
        # a missing key: at the section it is missing from
        (8, "axis: phi", "# no axis", "trajectory.axis: missing required key", (7, 1)),
        (9, "10.0", "40.0", "trajectory.amplitude_deg: 40.0° is out of range", (9, 3)),
        (15, "2.5", "-2.5", "disturbance.pulse_times_s[1][1]: -2.5 is out of range", (15, 13)),
        (20, "0.001", "-1", "controllers[0] (ctc).period_s: -1 is out of range; expected > 0 s",
         (20, 5)),
        (21, "smc", "ctc", "controllers[1] (ctc).name: 'ctc' is used twice", (21, 5)),
        (22, "smc", "lqr", "controllers[1] (smc).kind: controller kind = 'lqr' is not", (22, 5)),
        (24, "4.0", "-4.0", "controllers[1] (smc).gains.kp: -4.0 is negative", (24, 13)),
    ],
)  # fmt: skip
def test_a_bad_value_in_a_scenario_file_is_named_with_its_line_and_column(
    tmp_path, line, old, new, message, at
):
    text = edited(SCENARIO, line, old, new)
    path = tmp_path / "probe.yaml"
    path.write_text(text)
    from_file = refusal(ScenarioError, load_scenario_file, path)
    from_dict = refusal(ScenarioError, scenarios_from_dict, yaml.safe_load(text), str(path))
    assert from_file.startswith(f"{path}: {message}"), from_file
    assert from_file == f"{from_dict} (line {at[0]}, column {at[1]})"
    assert not LINE.search(from_dict)  # a mapping built in code has no lines


def test_the_line_of_a_run_folder_scenario_is_the_line_in_that_file(tmp_path):
    # 17 lines of comment first: the bad value is on line 17 + 6.
    path = tmp_path / "probe.yaml"
    path.write_text("#\n" * 17 + edited(SCENARIO, 6, "0.0005", "0"))
    message = refusal(ScenarioError, load_scenario_file, path)
    assert message.endswith("expected > 0 s (line 23, column 3)")


CAMPAIGN = """\
name: probe                     # 1
base: ideal                     # 2
controllers: [ctc, pc]          # 3
seed: 1                         # 4
design:                         # 5
  kind: sobol                   # 6
  samples: 16                   # 7
factors:                        # 8
  - name: alpha1                # 9
    range: [0.9, 1.1]           # 10
    units: relative             # 11
"""


@pytest.mark.parametrize(
    ("line", "old", "new", "message", "column"),
    [
        (3, "pc]", "pid]", "controllers[1]: 'pid' is not a controller of ideal.yaml", 20),
        (7, "16", "12", "design.samples: 12 is not a power of two", 3),
        (9, "alpha1", "alpah1", "factors[0] (alpah1).name: 'alpah1' is not a factor", 5),
        (10, "1.1", "0.9", "factors[0] (alpha1).range: [0.9, 0.9] is empty", 5),
        # checked against the base scenario, after the file is read
        (10, "0.9", "0.0", "factors[0] (alpha1).range: 0 (relative, x the base value 82.92", 5),
        (11, "relative", "percent", "factors[0] (alpha1).units: 'percent' is not a unit", 5),
    ],
)
def test_a_bad_value_in_a_campaign_file_is_named_with_its_line_and_column(
    tmp_path, line, old, new, message, column
):
    text = edited(CAMPAIGN, line, old, new)
    path = tmp_path / "probe.yaml"
    path.write_text(text)
    from_file = refusal(CampaignError, load_campaign, path)
    from_dict = refusal(CampaignError, campaign_from_dict, yaml.safe_load(text), str(path))
    assert from_file.startswith(f"{path}: {message}"), from_file
    assert from_file == f"{from_dict} (line {line}, column {column})"


def test_a_bad_base_scenario_of_a_campaign_names_the_line_in_the_base_file(tmp_path):
    (tmp_path / "base.yaml").write_text(edited(SCENARIO, 6, "0.0005", "-1"))
    path = tmp_path / "probe.yaml"
    path.write_text(edited(CAMPAIGN, 2, "ideal", "base.yaml"))
    message = refusal(CampaignError, load_campaign, path)
    assert message.startswith(f"{path}: base: {tmp_path / 'base.yaml'}: plant.time_step_s: -1")
    assert message.endswith("(line 6, column 3)")  # the base file's line, and only that one
    assert message.count("(line ") == 1


@pytest.mark.parametrize(
    ("cls", "text", "message"),
    [
        (
            RobotLimits,
            "robot_limits:\n  peak_torque_nm: 12.0\n  continuous_torque_nm: 15.0\n",
            "robot_limits.continuous_torque_nm = 15 N·m exceeds peak_torque_nm = 12 N·m; "
            "expected continuous <= peak (line 3, column 3)",
        ),
        (
            RobotLimits,
            "# the limits\nrobot_limits: {operating_box_deg: 95.0}\n",
            "robot_limits.operating_box_deg = 95.0 is out of range; expected 0 < "
            "operating_box_deg < 90° (the Euler angles' singularity) (line 2, column 16)",
        ),
        (
            PatientProfile,
            "patient:\n  dorsiflexion_deg: 15\n  max_speed_deg_s: .nan\n",
            "patient.max_speed_deg_s = nan is not finite; expected > 0 deg/s (line 3, column 3)",
        ),
        (
            PatientProfile,
            "patient:\n  dorsiflexion_deg: 15\n  toes_deg: 3\n",
            "patient: unknown key(s) ['toes_deg']; expected only ['dorsiflexion_deg', "
            "'plantarflexion_deg', 'inversion_deg', 'eversion_deg', 'adduction_deg', "
            "'abduction_deg', 'protocol_margin_deg', 'max_speed_deg_s', "
            "'interaction_torque_limit_nm', 'spasm_threshold_nm'] (line 3, column 3)",
        ),
    ],
)
def test_a_bad_value_in_a_limits_file_is_named_with_its_line(tmp_path, cls, text, message):
    path = tmp_path / "limits.yaml"
    path.write_text(text)
    assert refusal(ParameterError, cls.from_yaml, path) == f"{path}: {message}"


def _paper_with(tmp_path, old: str, new: str) -> tuple[Path, int]:
    """The paper's robot file with ``old`` (on one line) replaced, and that line."""
    text = PAPER_YAML.read_text()
    (line,) = [i for i, row in enumerate(text.splitlines(), 1) if old in row]
    path = tmp_path / "robot.yaml"
    path.write_text(edited(text, line, old, new))
    return path, line


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("mass_kg: 0.37098", "mass_kg: heavy", "bodies.distal.mass_kg = 'heavy' is not a number"),
        ("mass_kg: 0.37098", "mass_kg: -0.37098", "distal.mass = -0.37098 kg is not physical"),
        ("alpha1_deg: 82.92", "alpha1_deg: 190.0", "alpha1 = 190° is outside the valid range"),
        ("eta_deg: [0.0, 120.0, 240.0]", "eta_deg: [0.0, 120.0]", "geometry.eta_deg = [0.0, 120"),
    ],
)
def test_a_bad_value_in_a_robot_file_is_named_with_its_line(tmp_path, old, new, message):
    path, line = _paper_with(tmp_path, old, new)
    text = refusal(ParameterError, RobotParams.from_yaml, path)
    assert text.startswith(f"{path}: {message}"), text
    assert int(LINE.search(text).group(1)) == line


def test_the_physical_checks_of_a_robot_file_name_the_key_they_are_about(tmp_path):
    # The inertia table is one line: its line, at the key inertia_g_mm2.
    path, line = _paper_with(tmp_path, "Ixz: -999800.07", "Ixz: -5000000.0")
    text = refusal(ParameterError, RobotParams.from_yaml, path)
    assert "distal.inertia is not positive definite" in text
    assert LINE.search(text).groups() == (str(line), "5")


@pytest.mark.parametrize(
    ("factors", "message", "line"),
    [
        ("  alpha1: {range: [0.9, 1.1]}\n  elbow: {range: [0.9, 1.1]}\n", "factors: 'elbow'", 4),
        ("  alpha1: {range: [0.9, 1.1]}\n  gamma: {range: [1.1, 1.2]}\n", "factor gamma", 4),
        ("  alpha1: {range: [0.9]}\n", "factors.alpha1.range: [0.9] is not a range", 3),
    ],
)
def test_a_bad_factor_in_an_uncertainty_file_is_named_with_its_line(
    tmp_path, factors, message, line
):
    path = tmp_path / "mine.yaml"
    path.write_text(f"name: mine\nfactors:\n{factors}")
    text = refusal(ParameterError, load_uncertainty, path)
    assert text.startswith(f"{path}: {message}"), text
    assert int(LINE.search(text).group(1)) == line


def test_messages_of_mappings_built_in_code_have_no_line():
    data = yaml.safe_load(edited(SCENARIO, 20, "0.001", "-1"))
    assert refusal(ScenarioError, scenarios_from_dict, data, "probe.yaml") == (
        "probe.yaml: controllers[0] (ctc).period_s: -1 is out of range; expected > 0 s"
    )
    assert refusal(ParameterError, RobotLimits.from_dict, {"peak_torque_nm": 0}) == (
        "robot_limits.peak_torque_nm = 0 is out of range; expected > 0 N·m"
    )


def test_a_missing_top_level_key_names_no_line_the_top_of_the_file_says_nothing(tmp_path):
    path = tmp_path / "probe.yaml"
    path.write_text(SCENARIO.replace("seed: 0 ", "# no seed"))
    assert refusal(ScenarioError, load_scenario_file, path) == (
        f"{path}: seed: missing required key"
    )


def test_a_recursive_alias_is_refused_without_hanging(tmp_path):
    path = tmp_path / "probe.yaml"
    path.write_text(SCENARIO.replace("name: probe ", "name: &n [*n]"))
    assert "is not a name" in refusal(ScenarioError, load_scenario_file, path)


@pytest.mark.parametrize(
    "path",
    sorted(
        str(p.relative_to(PACKAGE))
        for folder in (SCENARIO_DIR, CAMPAIGN_DIR, LIMITS_DIR, UNCERTAINTY_DIR, PAPER_YAML.parent)
        for p in folder.glob("*.yaml")
    ),
)
def test_every_shipped_file_parses_to_what_safe_load_gives(path):
    text = (PACKAGE / path).read_text()
    document = parse_yaml(text, path, ValueError)
    assert document.data == yaml.safe_load(text)
    assert document.positions  # and knows where its keys are
