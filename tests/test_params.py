"""The robot description: YAML round trip, perturbation, payloads and validation."""

import copy

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from rspm_drake.errors import ParameterError
from rspm_drake.model.params import PAPER_YAML, RobotParams, box_inertia, perturbed, with_payload


def test_paper_values_follow_tables_one_and_two(paper):
    assert_allclose(np.degrees([paper.alpha1, paper.alpha2, paper.gamma]), [82.92, 82.92, 60.0])
    assert_allclose(np.degrees(paper.eta), [0.0, 120.0, 240.0])
    assert_allclose(paper.proximal.inertia[0, 2], -2950428.54e-9)
    assert_allclose(paper.distal.inertia[1, 2], -30.13e-9)
    assert paper.platform.mass == pytest.approx(0.52241)


def test_yaml_round_trip_preserves_every_field(paper, tmp_path):
    path = paper.to_yaml(tmp_path / "robot.yaml")
    back = RobotParams.from_yaml(path)
    assert_allclose(back.packed, paper.packed, rtol=1e-14, atol=1e-18)


def test_to_yaml_never_overwrites_silently(paper, tmp_path):
    path = paper.to_yaml(tmp_path / "robot.yaml")
    with pytest.raises(FileExistsError, match="overwrite"):
        paper.to_yaml(path)
    paper.to_yaml(path, overwrite=True)


def test_perturbed_scales_exactly_the_fields_of_scenarios_md(paper):
    upper = perturbed(paper, inertia_scale=1.3, kinematic_scale=1.15)
    for name in ("proximal", "distal", "platform"):
        assert getattr(upper, name).mass == pytest.approx(1.3 * getattr(paper, name).mass)
        assert_allclose(getattr(upper, name).inertia, 1.3 * getattr(paper, name).inertia)
    for name in ("alpha1", "alpha2", "gamma"):
        assert getattr(upper, name) == pytest.approx(1.15 * getattr(paper, name))
    assert_allclose(upper.eta, [0.0, 1.15 * paper.eta[1], 1.15 * paper.eta[2]])
    assert upper.proximal_com_radius == paper.proximal_com_radius
    assert_allclose(upper.platform_com, paper.platform_com)
    assert_allclose(paper.packed, RobotParams.paper().packed)  # the nominal is untouched


def test_payload_merge_preserves_mass_com_and_inertia_about_the_origin(paper):
    mass, com = 1.05, np.array([0.0, 0.05, -0.05])
    foot = box_inertia(mass, (0.25, 0.09, 0.07))
    merged = with_payload(paper, mass, com, foot)

    def about_origin(inertia, m, c):
        return inertia + m * (c @ c * np.eye(3) - np.outer(c, c))

    expected = about_origin(paper.platform.inertia, paper.platform.mass, paper.platform_com)
    expected += about_origin(foot, mass, com)
    got = about_origin(merged.platform.inertia, merged.platform.mass, merged.platform_com)
    assert merged.platform.mass == pytest.approx(paper.platform.mass + mass)
    assert_allclose(got, expected, rtol=1e-12)


def _paper_dict():
    return yaml.safe_load(PAPER_YAML.read_text())


def _load(data, tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return RobotParams.from_yaml(path)


def _edit(change):
    data = copy.deepcopy(_paper_dict())
    change(data)
    return data


BAD_DESCRIPTIONS = {
    "missing key": (lambda d: d["geometry"].pop("gamma_deg"), "missing key 'gamma_deg'"),
    "unknown key": (lambda d: d["bodies"]["distal"].update(colour="red"), "unknown key.*colour"),
    "negative mass": (lambda d: d["bodies"]["proximal"].update(mass_kg=-0.5), "proximal.mass"),
    "zero mass": (lambda d: d["bodies"]["platform"].update(mass_kg=0.0), "platform.mass"),
    "not positive definite": (
        lambda d: d["bodies"]["distal"]["inertia_g_mm2"].update(Ixz=-5e6),
        "distal.inertia is not positive definite",
    ),
    "triangle inequality": (
        lambda d: d["bodies"]["platform"]["inertia_g_mm2"].update(Iz=9e6),
        "platform.inertia violates the triangle inequality",
    ),
    "arc angle 180": (lambda d: d["geometry"].update(alpha1_deg=180.0), r"alpha1.*\(0°, 180°\)"),
    "arc angle negative": (lambda d: d["geometry"].update(alpha2_deg=-3.0), "alpha2"),
    "nan": (lambda d: d["bodies"]["distal"].update(com_radius_m=float("nan")), "not finite"),
    "eta length": (lambda d: d["geometry"].update(eta_deg=[0, 120]), "eta_deg.*expected 3"),
    "mass not a number": (
        lambda d: d["bodies"]["proximal"].update(mass_kg="abc"),
        "bodies.proximal.mass_kg = 'abc' is not a number",
    ),
    "mass a list": (lambda d: d["bodies"]["distal"].update(mass_kg=[1, 2]), "distal.mass_kg"),
    "inertia entry": (
        lambda d: d["bodies"]["platform"]["inertia_g_mm2"].update(Iz="x"),
        r"platform.inertia_g_mm2.Iz = 'x' is not a number",
    ),
    "angle not a number": (
        lambda d: d["geometry"].update(alpha1_deg="abc"),
        "geometry.alpha1_deg = 'abc' is not a number",
    ),
}


@pytest.mark.parametrize("case", list(BAD_DESCRIPTIONS))
def test_bad_descriptions_raise_parameter_error_naming_the_field(case, tmp_path):
    change, message = BAD_DESCRIPTIONS[case]
    with pytest.raises(ParameterError, match=message):
        _load(_edit(change), tmp_path)


def test_malformed_yaml_is_a_parameter_error(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("geometry: [alpha1_deg: 82.92\n  gamma: {")
    with pytest.raises(ParameterError, match="malformed YAML"):
        RobotParams.from_yaml(path)


def test_parameter_error_is_a_value_error():
    assert issubclass(ParameterError, ValueError)


def test_payload_com_is_validated(paper):
    inertia = box_inertia(1.0, (0.1, 0.1, 0.1))
    with pytest.raises(ParameterError, match="payload com"):
        with_payload(paper, 1.0, [0.0, np.nan, 0.0], inertia)
    with pytest.raises(ParameterError, match=r"payload com.*expected 3"):
        with_payload(paper, 1.0, [0.0, 0.1], inertia)


def test_perturbed_rejects_non_physical_scales(paper):
    with pytest.raises(ParameterError, match="inertia_scale"):
        perturbed(paper, inertia_scale=-1.0)
    with pytest.raises(ParameterError, match="kinematic_scale"):
        perturbed(paper, kinematic_scale=float("nan"))
