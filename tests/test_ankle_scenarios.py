"""Table V scenarios: the ankle section, the ankle in ``simulate()``, and the RLPM closed loop.

Short runs through the same ``simulate()`` the command line and ``rspm reproduce`` use,
mostly on the explicit plant (fast). What is asserted was measured first on the full runs;
the paper's claim that case 3 diverges without the observer is not among them, because it
does not happen here (the report judges it from the runs).
"""

import csv
import dataclasses
import json

import numpy as np
import pytest
import yaml
from conftest import assert_scenario_error
from numpy.testing import assert_allclose

from rspm_drake.model import ankle as ank
from rspm_drake.model.dynamics import actuator_moment_map
from rspm_drake.model.params import RobotParams
from rspm_drake.simulation.ankle_terms import moment_map_batch
from rspm_drake.simulation.closed_loop import build_diagram
from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import (
    TABLE_V_SCENARIOS,
    load_scenario,
    paper_scenario_path,
    scenarios_from_dict,
    table_v_runs,
)
from rspm_drake.systems.controllers import SAMPLE_LEAD_S

GAIN = 50.0  # the observer gain K of the shipped files (scenarios.md)


def case_run(case: int, compensation: str, uncertain: bool = False, **ankle_changes):
    name = f"ankle_case{case}" + ("_uncertain" if uncertain else "")
    scenario = load_scenario(paper_scenario_path(name), f"pc_{compensation}")
    if ankle_changes:
        actual = {**scenario.ankle.actual, **ankle_changes}
        scenario = scenario.replace(ankle=dataclasses.replace(scenario.ankle, actual=actual))
    return scenario


# -- scenario files ------------------------------------------------------------------------
def test_table_v_files_hold_every_case_and_compensation_with_the_scenarios_md_ankle():
    runs = table_v_runs(include_optional=True)
    assert {r.name for r in runs} == set(TABLE_V_SCENARIOS)
    assert len(runs) == 4 * 2 * 3
    for r in runs:
        case = r.ankle.lpm_case
        assert r.ankle.linear_predictive_model() == ank.TABLE_V_CASES[case]
        assert r.ankle.ankle_params() == ank.AnkleParams()  # the actual ankle of scenarios.md
        assert r.ankle.observer_gain == GAIN
        assert r.controller.kind == "pc" and r.gains().variant == "proof"
        assert r.controller.name == f"pc_{r.controller.compensation}"
        uncertain = r.name.endswith("_uncertain")
        assert (r.model.inertia_scale, r.model.kinematic_scale) == (
            (1.30, 1.15) if uncertain else (1.0, 1.0)
        )
        assert r.noise.percent_of_peak == (0.01 if uncertain else 0.0)
        assert r.trajectory.axis == "phi" and r.trajectory.amplitude_deg == 20.0
        assert r.duration_s == 12.0
    # No compensation uses no LPM: the same run in every case, run by default in case 1 only.
    default = {(r.name, r.controller.name) for r in table_v_runs()}
    nones = {n for n, c in default if c == "pc_none"}
    assert nones == {"ankle_case1", "ankle_case1_uncertain"}
    assert len(default) == 2 * (1 + 4 * 2)


def test_ankle_scenario_round_trips_through_its_one_controller_yaml(tmp_path):
    original = case_run(4, "rlpm", uncertain=True)
    again = load_scenario(original.to_yaml(tmp_path / "scenario.yaml"))
    assert again == original
    assert again.ankle.actual["foot_com_m"] == (0.0, 0.05, -0.05)


def test_minimal_ankle_section_takes_the_defaults_and_explicit_lpm_parameters():
    base = {
        "name": "mini",
        "seed": 0,
        "duration_s": 1.0,
        "trajectory": {"axis": "phi", "amplitude_deg": 10.0, "frequency_hz": 0.25},
        "controllers": [{"name": "pc", "kind": "pc", "compensation": "rlpm"}],
    }
    (scenario,) = scenarios_from_dict({**base, "ankle": {}})
    assert scenario.ankle.ankle_params() == ank.AnkleParams()
    assert scenario.ankle.linear_predictive_model() == ank.TABLE_V_CASES[1]
    assert scenario.ankle.observer_gain == GAIN
    lpm = {"f0_nm": 0.5, "k_dorsi_nm_per_deg": 0.1, "k_plantar_nm_per_deg": 0.2}
    (scenario,) = scenarios_from_dict({**base, "ankle": {"lpm": lpm}})
    assert scenario.ankle.linear_predictive_model() == ank.LinearPredictiveModel(0.5, 0.1, 0.2)
    (no_ankle,) = scenarios_from_dict({**base, "controllers": [{"name": "pc", "kind": "pc"}]})
    assert no_ankle.ankle is None and no_ankle.controller.compensation == "none"


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d["ankle"]["actual"].update(k_dorsi_nm_per_deg=-0.1), r"actual\.k_dorsi"),
        (lambda d: d["ankle"]["actual"].update(bouc_wen_beta=1.5), r"bouc_wen_beta.*\[0, 1\]"),
        (lambda d: d["ankle"]["actual"].update(yield_angle_deg=0.0), r"actual\.yield_angle_deg"),
        (lambda d: d["ankle"]["actual"].update(hysteresis_nm="big"), r"actual\.hysteresis_nm"),
        (lambda d: d["ankle"]["actual"].update(foot_com_m=[0.0, 0.05]), r"actual\.foot_com_m"),
        (lambda d: d["ankle"]["actual"].update(foot_size_m=[0.25, 0.0, 0.07]), "foot_size_m"),
        (lambda d: d["ankle"]["actual"].update(stiffness=1.0), r"unknown key\(s\) \['stiffness'"),
        (lambda d: d["ankle"].update(lpm_case=5), r"ankle\.lpm_case.*Table V case"),
        (lambda d: d["ankle"].update(observer_gain=0.0), r"ankle\.observer_gain"),
        (lambda d: d["ankle"].update(gain=50.0), r"ankle: unknown key\(s\) \['gain'\]"),
        (
            lambda d: d["ankle"].update(
                lpm={"f0_nm": 1.0, "k_dorsi_nm_per_deg": -0.1, "k_plantar_nm_per_deg": 0.3}
            ),
            r"ankle\.lpm\.k_dorsi_nm_per_deg",
        ),
        (
            lambda d: d["ankle"].update(lpm={"f0_nm": 1.0, "k_dorsi_nm_per_deg": 0.1}),
            r"ankle\.lpm\.k_plantar_nm_per_deg: missing",
        ),
        (
            lambda d: d["ankle"].update(
                lpm={"f0_nm": 1.0, "k_dorsi_nm_per_deg": 0.1, "k_plantar_nm_per_deg": 0.3}
            ),
            "lpm_case or lpm, not both",
        ),
        (lambda d: d["controllers"][2].update(compensation="observer"), r"\(pc_rlpm\)\.compens"),
        (lambda d: d.pop("ankle"), r"\(pc_lpm\)\.compensation: 'lpm' needs an ankle section"),
    ],
)
def test_bad_ankle_values_raise_scenario_error_naming_the_field(edit, field, tmp_path):
    data = yaml.safe_load(paper_scenario_path("ankle_case3").read_text())
    edit(data)
    assert_scenario_error(data, field, tmp_path)


# -- the ankle in the diagram --------------------------------------------------------------
def test_moment_map_batch_matches_actuator_moment_map(paper):
    x = np.radians(np.random.default_rng(5).uniform(-25.0, 25.0, (40, 3)))
    batch = moment_map_batch(paper, x)
    for k in range(x.shape[0]):
        assert_allclose(batch[k], actuator_moment_map(paper, x[k]), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("plant", ["explicit", "prototype"])
def test_the_foot_rides_on_the_mp_of_the_plant_only(plant):
    scenario = case_run(1, "rlpm").with_plant(plant)
    _, handles = build_diagram(scenario)
    mass = ank.AnkleParams().foot_payload[0]
    paper = RobotParams.paper()
    assert handles.model.platform.mass == paper.platform.mass  # the controller's: no foot
    if plant == "explicit":
        platform = handles.plant.params.platform
    else:
        assert handles.plant.payload is not None
        platform = handles.plant.rigid_body_params.platform
    assert_allclose(platform.mass, paper.platform.mass + mass, rtol=1e-12)
    massless = case_run(1, "rlpm", foot_mass_kg=0.0).with_plant(plant)
    _, handles = build_diagram(massless)
    if plant == "explicit":
        assert handles.plant.params.platform.mass == paper.platform.mass
    else:
        assert handles.plant.payload is None


def test_ankle_terms_are_logged_and_aligned_with_the_held_torque():
    scenario = case_run(3, "lpm")
    result = simulate(scenario, duration_s=0.3, plant="explicit")
    assert result.stable, result.verdict.reason
    s = result.signals
    n = result.t.size
    for name in ("ankle_resistance", "ankle_tau_r", "compensation_tau", "lpm_tau", "ankle_tau_e"):
        assert s[name].shape == (n, 3)
    assert "observer_xi" not in s  # LPM only: no observer
    # At rest at home with z = 0 the robot must supply F0* about x.
    assert_allclose(s["ankle_resistance"][0], [ank.AnkleParams().f0_nm, 0.0, 0.0], atol=1e-12)
    # tau_r = J_a^-T F with the plant's J_a at the true state.
    for k in (0, n // 2, n - 1):
        j_a_t = actuator_moment_map(scenario.robot(), result.x[k])
        assert_allclose(s["ankle_tau_r"][k], j_a_t @ s["ankle_resistance"][k], rtol=1e-10)
    # The LPM torque held from t_k is Eq. (59) at the x sampled at t_k (SAMPLE_LEAD_S before
    # the logged x(t_k)): the logs of the held outputs are aligned with the state.
    lpm = ank.TABLE_V_CASES[3]
    rate = np.abs(np.gradient(s["lpm_tau"], result.t, axis=0)).max(axis=0)
    for k in (1, n // 3, n - 1):
        x_k = result.x[k]
        expected = ank.lpm_torque(actuator_moment_map(scenario.robot(), x_k), x_k, lpm)
        assert np.all(np.abs(s["lpm_tau"][k] - expected) <= 2.0 * SAMPLE_LEAD_S * rate)
    # The motor torque is the PC's plus the compensation, sample by sample.
    assert_allclose(result.tau, s["controller_tau"] + s["compensation_tau"], rtol=0, atol=1e-12)
    none = simulate(case_run(1, "none"), duration_s=0.3, plant="explicit")
    assert {"compensation_tau", "observer_xi", "lpm_tau"}.isdisjoint(none.signals)
    assert none.signals["ankle_tau_r"].shape == (n, 3)


# -- the observer and the RLPM -------------------------------------------------------------
@pytest.mark.parametrize("foot", [0.0, 1.05])
def test_observer_estimate_follows_its_target_within_the_first_order_lag(foot):
    """xi_e-dot = K (target - xi_e) (Eq. (65)): after the transient |target - xi_e| stays below
    max|target-dot| / K (the lag of a first-order filter), plus one control period T of
    sampling. The target is tau_e = tau_rl - tau_r when the model is exact (no foot), and
    tau_e minus the foot's load otherwise (the controller's model lacks the foot)."""
    scenario = case_run(3, "rlpm", foot_mass_kg=foot)
    result = simulate(scenario, duration_s=2.0, plant="explicit")
    assert result.stable
    t, xi = result.t, result.signals["observer_xi"]
    tau_e, target = result.signals["ankle_tau_e"], result.signals["observer_target"]
    after = t > 10.0 / GAIN  # e^-10 of the initial estimation error is left
    period = scenario.controller.period_s
    rate = np.abs(np.gradient(target, t, axis=0))[after].max(axis=0)
    gap = np.abs(xi - target)[after].max(axis=0)
    assert np.all(gap <= rate * (1.0 / GAIN + period))
    assert np.all(gap >= 0.5 * rate / GAIN)  # ... and the lag is really there: first order
    if foot == 0.0:
        assert_allclose(target, tau_e, atol=1e-12)  # exact model: the target is tau_e
    else:
        # The observer also picks up the foot's gravity and inertia: xi_e is not tau_e.
        assert np.all(np.abs(xi - tau_e)[after].max(axis=0) > 3.0 * gap)


def test_rlpm_keeps_case_3_stable_and_well_below_the_lpm_alone():
    # Case 3 (F0 = -2 N·m vs the actual 1.8 N·m). Measured over 12 s on the prototype:
    # LPM 2.50° max (at t = 0.26 s, the start transient), RLPM 0.35° (at 0.06 s); over the
    # first second the same maxima occur.
    lpm = simulate(case_run(3, "lpm"), duration_s=1.0, plant="explicit")
    rlpm = simulate(case_run(3, "rlpm"), duration_s=1.0, plant="explicit")
    assert lpm.stable and rlpm.stable
    assert rlpm.metrics.max_error_deg < 0.6  # the paper's bound for the RLPM
    assert rlpm.metrics.max_error_deg < 0.25 * lpm.metrics.max_error_deg
    late = lpm.t > 0.8
    assert (
        np.degrees(np.linalg.norm(rlpm.x_d - rlpm.x, axis=1))[late].max()
        < 0.2 * np.degrees(np.linalg.norm(lpm.x_d - lpm.x, axis=1))[late].max()
    )


def test_rlpm_on_the_prototype_matches_the_explicit_plant():
    scenario = case_run(3, "rlpm", uncertain=True)
    prototype = simulate(scenario, duration_s=0.3)
    explicit = simulate(scenario, duration_s=0.3, plant="explicit")
    assert prototype.stable, prototype.verdict.reason
    assert np.degrees(np.abs(prototype.x - explicit.x).max()) < 0.02
    assert_allclose(
        prototype.signals["observer_xi"][-1], explicit.signals["observer_xi"][-1], atol=0.05
    )


@pytest.mark.slow
@pytest.mark.parametrize("case", [3, 4])
def test_full_rlpm_run_of_cases_3_and_4_stays_below_the_papers_bound(case):
    rlpm = simulate(case_run(case, "rlpm"))
    lpm = simulate(case_run(case, "lpm"))
    assert rlpm.stable and rlpm.metrics.max_error_deg < 0.6
    # Here (unlike the paper) the LPM alone is stable too, with a larger error throughout.
    assert lpm.stable
    late = rlpm.t > 2.0
    error = np.degrees(np.linalg.norm(rlpm.x_d - rlpm.x, axis=1))[late].max()
    error_lpm = np.degrees(np.linalg.norm(lpm.x_d - lpm.x, axis=1))[late].max()
    assert error < 0.2 * error_lpm


# -- the report ----------------------------------------------------------------------------
def test_reproduce_writes_the_table_v_section_from_its_runs(tmp_path):
    from rspm_drake.paper import CASES_3_4_UNSTABLE_WITHOUT_OBSERVER
    from rspm_drake.reports.findings import DOES_NOT_HOLD, HOLDS
    from rspm_drake.reports.reproduction import reproduce

    runs = [case_run(1, "none"), case_run(1, "lpm"), case_run(3, "lpm"), case_run(3, "rlpm")]
    runs.append(case_run(3, "rlpm", uncertain=True))
    report = reproduce(
        tmp_path, runs=runs, duration_s=0.3, plant="explicit", workers=1, progress=False
    )
    text = report.read_text()
    assert "## Table V: passive exercise against the ankle resistance" in text
    assert "| 3 (-2, 0.04, 0.36) | PC + RLPM |" in text
    assert "| any (no LPM used) | PC alone |" in text
    assert "τ_rl − ξ_e" in text  # the sign convention is stated
    assert not (tmp_path / "table_iv.md").exists()  # no tracking runs: no Table IV
    rows = list(csv.DictReader((tmp_path / "table_v.csv").read_text().splitlines()))
    assert len(rows) == len(runs)
    # The claim that case 3 diverges without the observer is judged from its LPM run.
    summary = json.loads((tmp_path / "summary.json").read_text())
    (claim,) = [
        c
        for c in summary["table_v_claims"]
        if c["claim"] == CASES_3_4_UNSTABLE_WITHOUT_OBSERVER.text
    ]
    (lpm,) = [r for r in rows if r["case"] == "3" and r["compensation"] == "lpm"]
    (nominal,) = claim["parts"]  # only the nominal model has an LPM run here
    assert nominal["verdict"] == (DOES_NOT_HOLD if lpm["stable"] == "True" else HOLDS)
    assert claim["verdict"] == nominal["verdict"]
    assert f"| {claim['claim']} | {claim['source']} | **{claim['verdict_text']}** |" in text
    for name in (
        "fig19_ankle_resistance_loops.png",
        "fig22_error_norms_cases_3_4.png",
        "fig23_observer_cases_3_4.png",
        "fig24_control_efforts.png",
    ):
        assert (tmp_path / name).stat().st_size > 10_000
