"""Scenario files, the closed-loop ``simulate()`` of rspm_drake.simulation.run, and metrics.

Short versions of every shipped scenario run through the same ``simulate()`` the command
line uses, mostly on the explicit plant (fast); one short run per scenario on the Drake
prototype.
"""

import dataclasses
import json

import numpy as np
import pytest
import yaml
from conftest import assert_scenario_error
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import MatrixGain

from rspm_drake.control.laws import LAWS
from rspm_drake.errors import ScenarioError, WorkspaceError
from rspm_drake.model.trajectory import SmoothSinusoid, smooth_step
from rspm_drake.simulation.closed_loop import ExtensionPorts
from rspm_drake.simulation.failures import STEP_FLOOR_FACTOR
from rspm_drake.simulation.metrics import first_violation, tracking_metrics
from rspm_drake.simulation.run import MIN_EXPLICIT_STEP_S, main, simulate
from rspm_drake.simulation.runs import load_run, save_run
from rspm_drake.simulation.scenario import (
    PAPER_SCENARIOS,
    TABLE_V_SCENARIOS,
    load_scenario,
    load_scenario_file,
    paper_runs,
    paper_scenario_path,
    scenarios_from_dict,
    table_v_runs,
)
from rspm_drake.systems.controllers import SAMPLE_LEAD_S


def scenario_dict(name="ideal"):
    return yaml.safe_load(paper_scenario_path(name).read_text())


def gains_of(data, index):
    """The gains mapping of controller ``index`` of a scenario dict (added when the file lists
    none: it then takes its law's defaults)."""
    return data["controllers"][index].setdefault("gains", {})


def run(name, controller, **changes):
    return load_scenario(paper_scenario_path(name), controller).replace(**changes)


# -- scenario files ------------------------------------------------------------------------
# Table III (with phi_b, eps, B and Upsilon of scenarios.md), the paper's numbers kept here as
# the reference the gains dataclasses' defaults are checked against: the shipped files take
# those defaults, so a changed default would change every shipped run.
TABLE_III = {
    "ctc": {"kp": 225.0, "kd": 225.0},
    "smc": {"kp": 220.0, "kd": 220.0, "surface": 1.0, "switching": 60.0, "boundary_layer": 0.2},
    "smc_tde": {"kp": 175.0, "kd": 175.0, "surface": 1.0, "switching": 60.0,
                "boundary_layer": 0.2},
    "pc": {"kp": 220.0, "kd": 220.0, "adaptation": 300.0, "backstepping": 10.0,
           "upsilon": 20.0, "epsilon": 0.005, "variant": "proof"},
}  # fmt: skip
# What a shipped controller changes from its law's defaults, by controller name; every other
# shipped controller lists no gains.
SHIPPED_GAIN_CHANGES = {
    "pc_literal": {"variant": "literal"},
    "smc_chattering": {"boundary_layer": 0.05},
}


def assert_same_gains(gains, expected):
    assert type(gains) is type(expected)
    for field in dataclasses.fields(gains):
        assert_array_equal(getattr(gains, field.name), getattr(expected, field.name))


@pytest.mark.parametrize("kind", sorted(TABLE_III))
def test_the_gains_defaults_are_table_iii(kind):
    law = LAWS[kind]
    expected = TABLE_III[kind]
    assert [f.name for f in dataclasses.fields(law.gains_type) if f.init] == list(expected)
    defaults = law.gains_type()
    for name, value in expected.items():
        if isinstance(value, str):
            assert getattr(defaults, name) == value
        elif np.ndim(getattr(defaults, name)) == 0:
            assert getattr(defaults, name) == value
        else:
            assert_array_equal(getattr(defaults, name), value * np.eye(3))
    if kind == "pc":
        assert_allclose(defaults.P, np.eye(3), atol=1e-14)  # Upsilon / (2 B)


def test_every_shipped_scenario_takes_the_default_gains_but_its_listed_changes():
    runs = paper_runs(include_optional=True) + table_v_runs(include_optional=True)
    assert {r.name for r in runs} == set(PAPER_SCENARIOS) | set(TABLE_V_SCENARIOS)
    changed = set()
    listed = {}  # (file, controller) -> the gains its file lists
    for name in set(PAPER_SCENARIOS) | set(TABLE_V_SCENARIOS):
        for entry in yaml.safe_load(paper_scenario_path(name).read_text())["controllers"]:
            listed[(name, entry["name"])] = entry.get("gains", {})
    for r in runs:
        changes = SHIPPED_GAIN_CHANGES.get(r.controller.name, {})
        assert listed[(r.name, r.controller.name)] == changes, r.run_name  # changes only
        assert_same_gains(r.gains(), LAWS[r.controller.kind].gains_type(**changes))
        assert r.controller.period_s == 1e-3
        changed |= {r.controller.name} & set(SHIPPED_GAIN_CHANGES)
    assert changed == set(SHIPPED_GAIN_CHANGES)  # no stale entry in the list
    default = {(r.name, r.controller.name) for r in paper_runs()}
    assert ("disturbance", "smc_tde") not in default  # left out as in the paper ...
    assert ("disturbance", "smc_tde") in {(r.name, r.controller.name) for r in runs}  # runnable
    upper = load_scenario(paper_scenario_path("upper_bound"), "pc")
    assert (upper.model.inertia_scale, upper.model.kinematic_scale) == (1.30, 1.15)
    assert upper.noise.percent_of_peak == 0.01


def test_scenario_round_trips_through_its_one_controller_yaml(tmp_path):
    original = load_scenario(paper_scenario_path("disturbance"), "pc_literal")
    path = original.to_yaml(tmp_path / "scenario.yaml")
    again = load_scenario(path)
    assert again == original
    with pytest.raises(FileExistsError):
        original.to_yaml(path)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d["controllers"][0].update(kind="lqr"), r"controllers\[0\] \(ctc\)\.kind"),
        (lambda d: gains_of(d, 1).update(kp=-220.0), r"\(smc\)\.gains\.kp"),
        (lambda d: gains_of(d, 3).update(adaptation=[300, -1, 300]), "adaptation"),
        (lambda d: d.pop("seed"), "seed"),
        (lambda d: d["trajectory"].pop("axis"), r"trajectory\.axis"),
        (lambda d: d.update(sead=3), r"unknown key\(s\) \['sead'\]"),
        (lambda d: d["noise"].update(amplitude=0.1), r"noise: unknown key\(s\) \['amplitude'\]"),
        (lambda d: gains_of(d, 0).update(ki=3.0), r"\(ctc\)\.gains: unknown"),
        (lambda d: d["plant"].update(kind="simscape"), r"plant\.kind"),
        (lambda d: d["trajectory"].update(amplitude_deg=45.0), r"trajectory\.amplitude_deg"),
        (lambda d: d["noise"].update(percent_of_peak=-0.01), r"noise\.percent_of_peak"),
        (lambda d: d["controllers"][2].update(period_s=0.0), r"\(smc_tde\)\.period_s"),
        (lambda d: gains_of(d, 3).update(variant="printed"), "variant"),
        (lambda d: d["controllers"][4].update(name="pc"), "used twice"),
        (lambda d: d.update(duration_s="long"), "duration_s"),
        (lambda d: gains_of(d, 3).update(backstepping=0.0), "backstepping"),
    ],
)
def test_bad_scenario_values_raise_scenario_error_naming_the_field(edit, field, tmp_path):
    data = scenario_dict()
    edit(data)
    assert_scenario_error(data, field, tmp_path)


def test_malformed_or_missing_files_raise_scenario_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioError, match="malformed YAML"):
        load_scenario_file(bad)
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario_file(tmp_path / "absent.yaml")
    with pytest.raises(ScenarioError, match="choose one"):
        load_scenario(paper_scenario_path("ideal"))
    with pytest.raises(ScenarioError, match="no controller named 'lqr'"):
        load_scenario(paper_scenario_path("ideal"), "lqr")


def test_minimal_scenario_takes_the_scenarios_md_defaults():
    data = {
        "name": "mini",
        "seed": 0,
        "duration_s": 1.0,
        "trajectory": {"axis": "psi", "amplitude_deg": 10.0, "frequency_hz": 0.5},
        "controllers": [{"name": "pc", "kind": "pc"}],
    }
    (scenario,) = scenarios_from_dict(data)
    assert scenario.plant.kind == "prototype" and scenario.plant.time_step_s == 5e-4
    assert scenario.controller.period_s == 1e-3
    gains = scenario.gains()
    assert_allclose(gains.adaptation, 300 * np.eye(3))
    assert gains.epsilon == 0.005 and gains.variant == "proof"


# -- trajectory ----------------------------------------------------------------------------
def test_smooth_sinusoid_derivatives_match_finite_differences_and_start_at_rest():
    trajectory = SmoothSinusoid("theta", np.radians(15.0), 0.25, ramp_s=1.0)
    t = np.linspace(0.05, 3.0, 60)
    h = 1e-5
    t = t[np.abs(t - 1.0) > 10 * h]  # the ramp's end: xddot_d is only C0 there (jerk jumps)
    x, xd, xdd = trajectory.evaluate(t)
    xp, xdp, _ = trajectory.evaluate(t + h)
    xm, xdm, _ = trajectory.evaluate(t - h)
    assert_allclose(xd, (xp - xm) / (2 * h), atol=1e-8)
    assert_allclose(xdd, (xdp - xdm) / (2 * h), atol=1e-7)
    assert_allclose(x[:, [0, 2]], 0.0)
    # The scalar path (one tick) and the vectorised path give the same numbers.
    for row, t_k in enumerate(t):
        assert_allclose(
            trajectory.desired_vector(t_k),
            np.concatenate([x[row], xd[row], xdd[row]]),
            rtol=1e-13,
            atol=1e-15,
        )
    start = np.concatenate(trajectory.evaluate(0.0))
    assert_array_equal(start, np.zeros(9))
    s, s_dot, s_ddot = smooth_step(np.array([0.0, 0.5, 1.0, 2.0]), 1.0)
    assert_allclose(s, [0.0, 0.5, 1.0, 1.0])
    assert_allclose(s_dot[[0, 2, 3]], 0.0)
    assert_allclose(s_ddot[[0, 2, 3]], 0.0)
    peak_x, peak_xdot = trajectory.peak_norms(12.0)
    assert_allclose(peak_x, np.radians(15.0), rtol=1e-6)
    assert_allclose(trajectory.peak_norms(), (peak_x, peak_xdot), rtol=1e-9)  # ramp + 1 period
    # Independently: the largest finite-difference rate of x_d on a fine grid. (It lies in
    # the ramp, where s' adds to the sinusoid's A 2 pi f.)
    fine = np.linspace(0.0, 12.0, 240_001)
    rate = np.abs(np.diff(trajectory.evaluate(fine)[0][:, 1])) / (fine[1] - fine[0])
    assert_allclose(peak_xdot, rate.max(), rtol=1e-4)
    assert peak_xdot > np.radians(15.0) * 2 * np.pi * 0.25


# -- metrics -------------------------------------------------------------------------------
def test_metrics_of_known_signals():
    t = np.linspace(0.0, 2.0, 2001)
    x_d = np.zeros((t.size, 3))
    x = np.zeros_like(x_d)
    x[:, 0] = np.radians(0.3)  # constant 0.3° error on phi
    x[:, 1] = np.radians(0.4) * (t > 1.0)  # plus 0.4° on theta after 1 s
    tau = np.zeros_like(x_d)
    tau[:, 2] = 0.5 * np.sin(2 * np.pi * 2.0 * t)  # 2 Hz, 0.5 N·m: TV = 4 · 0.5 · 2 per second
    m = tracking_metrics(t, x, x_d, tau)
    assert_allclose(m.max_error_deg, 0.5, rtol=1e-12)
    assert_allclose(m.mean_error_deg, (0.3 * 1001 + 0.5 * 1000) / 2001, rtol=1e-12)
    assert_allclose(m.rms_error_deg, np.sqrt((0.09 * 1001 + 0.25 * 1000) / 2001), rtol=1e-12)
    assert_allclose(m.max_axis_error_deg, [0.3, 0.4, 0.0], atol=1e-12)
    assert_allclose(m.time_of_max_error_s, 1.001)  # the first sample after 1 s
    assert_allclose(m.peak_torque_nm, 0.5, rtol=1e-6)
    assert_allclose(m.rms_torque_nm[2], 0.5 / np.sqrt(2), rtol=1e-3)
    assert_allclose(m.torque_variation_nm_per_s, 4.0, rtol=1e-4)
    with pytest.raises(ValueError, match="NaN"):
        tracking_metrics(t, x * np.nan, x_d, tau)


def test_first_violation_names_box_error_and_non_finite():
    t = np.arange(5) * 0.1
    x = np.zeros((5, 3))
    x_d = np.zeros((5, 3))
    assert first_violation(t, x, x_d, 30.0, 10.0) is None
    x[3, 1] = np.radians(31.0)
    k, reason = first_violation(t, x, x_d, 30.0, 50.0)
    assert k == 3 and "operating box" in reason and "theta" in reason
    x[2, 0] = np.nan
    assert first_violation(t, x, x_d, 30.0, 50.0)[0] == 2
    x_d[1, 2] = np.radians(12.0)
    k, reason = first_violation(t, x, x_d, 30.0, 10.0)
    assert k == 1 and "diverged" in reason


# -- closed loop ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_short_version_of_each_scenario_runs_every_controller(name):
    for scenario in load_scenario_file(paper_scenario_path(name)):
        result = simulate(scenario, duration_s=0.4, plant="explicit", progress=False)
        assert result.stable, result.verdict.reason
        assert result.t.shape == (401,) and result.tau.shape == (401, 3)
        assert_allclose(result.t[-1], 0.4)
        assert np.isfinite(result.metrics.max_error_deg)
        if scenario.noise.percent_of_peak > 0:
            assert result.signals["measured"].shape == (401, 6)
        if scenario.disturbance.enabled:
            assert_allclose(
                result.signals["joint_disturbance"],
                scenario.disturbance.build().evaluate(result.t),
                rtol=1e-12,
            )


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_short_version_of_each_scenario_runs_on_the_prototype_like_the_explicit_plant(name):
    scenario = load_scenario(paper_scenario_path(name), "pc")
    assert scenario.plant.kind == "prototype"
    prototype = simulate(scenario, duration_s=0.3, progress=False)
    explicit = simulate(scenario, duration_s=0.3, plant="explicit", progress=False)
    assert prototype.stable, prototype.verdict.reason
    # The same closed loop on both plants: the orientations agree far below the tracking
    # errors (up to ~0.8° here); what is left is the prototype's one-step (0.5 ms)
    # actuation delay and its discrete step.
    assert np.degrees(np.abs(prototype.x - explicit.x).max()) < 0.02


@pytest.mark.parametrize("controller", ["ctc", "smc", "smc_tde", "pc", "pc_literal"])
def test_ideal_scenario_tracks_to_a_small_error_with_every_controller(controller):
    result = simulate(run("ideal", controller), duration_s=2.5, plant="explicit")
    assert result.stable
    # Through the ramp and the first peak of the 20° sinusoid: below 0.01° (0.05 % of A).
    assert result.metrics.max_error_deg < 0.01
    assert np.degrees(np.abs(result.x_d[:, 0]).max()) > 15.0


def test_ctc_with_the_exact_model_tracks_near_perfectly_limited_only_by_the_hold():
    # With the exact model and no noise, the only error left is the zero-order hold's:
    # it is tiny and halves with the control period (first order in T).
    errors = []
    for period in (1e-3, 5e-4):
        scenario = run("ideal", "ctc")
        controller = dataclasses.replace(scenario.controller, period_s=period)
        result = simulate(scenario.replace(controller=controller), duration_s=1.5, plant="explicit")
        errors.append(result.metrics.max_error_deg)
    assert errors[0] < 2e-3  # degrees, with A = 20°
    assert_allclose(errors[1] / errors[0], 0.5, rtol=0.1)


def test_noise_is_reproducible_by_seed_through_simulate():
    base = run("lower_bound", "smc_tde")  # smooth torques: the lead's motion bound is sharp
    a = simulate(base, duration_s=0.2, plant="explicit")
    b = simulate(base, duration_s=0.2, plant="explicit")
    c = simulate(base.replace(seed=base.seed + 1), duration_s=0.2, plant="explicit")
    assert_array_equal(a.tau, b.tau)  # same seed: the same closed loop, bit for bit
    assert not np.allclose(a.tau, c.tau, rtol=0, atol=1e-9)  # another seed: other torques
    # The controller really saw state + noise: the TDE keeps the (x, xdot) of its last tick,
    # taken SAMPLE_LEAD_S before the log's sample time, so they differ by at most the motion
    # over that lead (far below the noise amplitude checked further down).
    seen = a.signals["internal_state"][1:, [6, 7, 8, 3, 4, 5]]
    xddot = np.gradient(a.xdot, a.t, axis=0)
    motion = SAMPLE_LEAD_S * np.abs(np.hstack([a.xdot, xddot])).max(axis=0) * 2.0
    assert np.all(np.abs(seen - a.signals["measured"][1:]) <= motion)
    noise_a = a.signals["measured"] - np.hstack([a.x, a.xdot])
    noise_c = c.signals["measured"] - np.hstack([c.x, c.xdot])
    assert not np.allclose(noise_a, noise_c)
    peak_x, peak_xdot = base.desired_trajectory().peak_norms(base.duration_s)  # 12 s
    bound = 1e-4 * np.array([peak_x] * 3 + [peak_xdot] * 3)  # 0.01 % of the peaks
    assert np.all(np.abs(noise_a) <= bound * (1 + 1e-9))
    assert np.all(np.abs(noise_a).max(axis=0) > 0.9 * bound)


@pytest.mark.parametrize("plant", ["explicit", "prototype"])
def test_a_diverging_run_is_reported_unstable_not_raised(plant):
    # Kd T = 10 >> 2: the sampled loop is unstable and the orientation blows up in ~0.1 s.
    scenario = run("ideal", "ctc")
    controller = dataclasses.replace(
        scenario.controller, period_s=5e-3, gains={"kp": 2000.0, "kd": 2000.0}
    )
    result = simulate(scenario.replace(controller=controller), duration_s=3.0, plant=plant)
    assert not result.stable
    assert result.verdict.end_time_s < 1.0
    assert result.verdict.reason.startswith(("stopped", "diverged", "left", "near"))
    assert result.t.size >= 2 and np.all(np.isfinite(result.x))
    assert result.metrics is not None


class HeldTorque(LeafSystem):
    """An extension's torque: zero, then ``fault`` after ``after_s``.

    ``fault`` "nan": the torque is discrete state that turns NaN (a digital system that
    diverged); "raise": evaluating the torque raises a RuntimeError (a programming error on
    a finite state); "workspace": a WorkspaceError (a model that cannot reach the pose, the
    robot's behaviour); "value": a plain ValueError (a programming error).
    """

    def __init__(self, fault: str, after_s: float = 0.1):
        super().__init__()
        self.fault, self.after_s = fault, after_s
        self.set_name("held_torque")
        index = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(1e-3, 0.0, self._tick)
        if fault == "nan":
            self.DeclareStateOutputPort("torque", index)
        else:
            self.DeclareVectorOutputPort(
                "torque", 3, self._raise_late, prerequisites_of_calc={self.time_ticket()}
            )

    def _tick(self, context, discrete_state):
        value = np.full(3, np.nan) if context.get_time() > self.after_s else np.zeros(3)
        discrete_state.get_mutable_vector().SetFromVector(value)

    def _raise_late(self, context, output):
        if context.get_time() > self.after_s:
            if self.fault == "workspace":
                raise WorkspaceError("deliberate: limb 2 has no real solution")
            if self.fault == "value":
                raise ValueError("deliberately broken extension: a bad argument")
            # Worded like Drake's numerical failures: the message must not decide.
            raise RuntimeError("deliberately broken extension: NaN step did not converge")
        output.SetFromVector(np.zeros(3))


def torque_extension(fault: str):
    def extension(builder, loop):
        return ExtensionPorts(torque=[builder.AddSystem(HeldTorque(fault)).get_output_port()])

    return extension


def stiff_spring(builder, loop):
    """A joint-space spring of 1e12 N·m/rad about home: far too stiff for an explicit step."""
    spring = builder.AddSystem(MatrixGain(np.hstack([-1e12 * np.eye(3), np.zeros((3, 3))])))
    builder.Connect(loop.plant.get_state_output_port(), spring.get_input_port())
    return ExtensionPorts(joint_disturbance=[spring.get_output_port()])


def test_a_step_collapse_of_the_explicit_plant_is_reported_naming_the_step_floor():
    result = simulate(
        run("ideal", "ctc"), duration_s=0.5, plant="explicit", extensions=[stiff_spring]
    )
    assert not result.stable
    # The state stays finite and at home: only the integrator's step tells what happened.
    assert np.all(np.isfinite(result.x)) and np.degrees(np.abs(result.x).max()) < 1e-6
    assert "integrator reached its minimum step" in result.verdict.reason
    assert f"{MIN_EXPLICIT_STEP_S:g} s" in result.verdict.reason
    floor_band = STEP_FLOOR_FACTOR * MIN_EXPLICIT_STEP_S
    smallest = float(result.verdict.reason.split("smallest step taken ")[1].split(" s")[0])
    assert MIN_EXPLICIT_STEP_S <= smallest <= floor_band


@pytest.mark.parametrize("plant", ["explicit", "prototype"])
def test_a_non_finite_torque_stops_the_run_naming_what_is_not_finite(plant):
    result = simulate(
        run("ideal", "ctc"), duration_s=0.5, plant=plant, extensions=[torque_extension("nan")]
    )
    assert not result.stable
    assert 0.1 <= result.verdict.end_time_s < 0.11
    if plant == "explicit":  # the plant's own input check, before Drake's step control
        assert "the explicit plant's inputs are not finite" in result.verdict.reason
    else:  # Drake rejects the NaN actuation; the state check names the system that holds it
        assert "the state of held_torque is not finite" in result.verdict.reason
    assert np.all(np.isfinite(result.x)) and np.all(np.isfinite(result.tau))


@pytest.mark.parametrize("plant", ["explicit", "prototype"])
def test_an_error_no_check_explains_propagates(plant):
    with pytest.raises(RuntimeError, match="deliberately broken extension"):
        simulate(
            run("ideal", "ctc"), duration_s=0.5, plant=plant, extensions=[torque_extension("raise")]
        )


def test_a_model_that_cannot_reach_the_pose_ends_the_run_and_a_value_error_propagates():
    result = simulate(
        run("ideal", "ctc"),
        duration_s=0.5,
        plant="explicit",
        extensions=[torque_extension("workspace")],
    )
    assert not result.stable and "limb 2 has no real solution" in result.verdict.reason
    with pytest.raises(ValueError, match="deliberately broken extension"):
        simulate(
            run("ideal", "ctc"),
            duration_s=0.5,
            plant="explicit",
            extensions=[torque_extension("value")],
        )


def test_run_folder_is_written_once_and_loads_back(tmp_path):
    result = simulate(run("disturbance", "pc"), duration_s=0.2, plant="explicit")
    folder = save_run(result, tmp_path / "disturbance" / "pc")
    assert sorted(p.name for p in folder.iterdir()) == ["metrics.json", "run.npz", "scenario.yaml"]
    summary = json.loads((folder / "metrics.json").read_text())
    assert summary["stable"] is True
    assert_allclose(summary["metrics"]["max_error_deg"], result.metrics.max_error_deg)
    again = load_run(folder)
    assert again.scenario == result.scenario.with_plant("explicit")
    assert_array_equal(again.tau, result.tau)
    assert_array_equal(again.signals["internal_state"], result.signals["internal_state"])
    with pytest.raises(FileExistsError):
        save_run(result, folder)
    save_run(result, folder, overwrite=True)
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".")]  # no leftovers


def test_command_line_runs_a_scenario_and_refuses_to_overwrite(tmp_path, capsys):
    argv = [
        str(paper_scenario_path("lower_bound")),
        "--out",
        str(tmp_path),
        "--controller",
        "smc",
        "--plant",
        "explicit",
        "--duration",
        "0.1",
        "--no-progress",
    ]
    assert main(argv) == 0
    assert (tmp_path / "lower_bound" / "smc" / "metrics.json").exists()
    assert "lower_bound/smc" in capsys.readouterr().out
    assert main(argv) == 2
    assert "exist" in capsys.readouterr().err
    assert main([*argv[:3], "--controller", "lqr"]) == 2


def test_reproduce_writes_the_report_from_its_runs(tmp_path):
    from rspm_drake.paper import REDUCTION_CLAIMS, REDUCTION_HOLDS_FROM
    from rspm_drake.reports.findings import DOES_NOT_HOLD, HOLDS, HOLDS_BY_A_WIDER_MARGIN
    from rspm_drake.reports.reproduction import main as reproduce_main
    from rspm_drake.reports.reproduction import reproduce

    runs = [load_scenario(paper_scenario_path("disturbance"), n) for n in ("ctc", "smc", "pc")]
    report = reproduce(
        tmp_path, runs=runs, duration_s=0.3, plant="explicit", workers=1, progress=False
    )
    text = report.read_text()
    assert "| external disturbance | PC (proof δa) |" in text
    # The abstract's claim (PC 37.5 % below SMC under disturbance) is judged from these runs.
    abstract = REDUCTION_CLAIMS[0]
    assert (abstract.source, abstract.better, abstract.worse) == ("abstract", "pc", "smc")
    maxima = {
        name: json.loads((tmp_path / "runs" / "disturbance" / name / "metrics.json").read_text())[
            "metrics"
        ]["max_error_deg"]
        for name in ("pc", "smc")
    }
    (finding,) = [
        c
        for c in json.loads((tmp_path / "summary.json").read_text())["claims"]
        if c["claim"] == abstract.text
    ]
    assert finding["numbers"]["measured"] == 1 - maxima["pc"] / maxima["smc"]
    holds = maxima["pc"] <= (1 - REDUCTION_HOLDS_FROM * abstract.fraction) * maxima["smc"]
    assert (finding["verdict"] in (HOLDS, HOLDS_BY_A_WIDER_MARGIN)) == holds
    assert (finding["verdict"] == DOES_NOT_HOLD) == (maxima["pc"] >= maxima["smc"])
    row = next(line for line in text.splitlines() if line.startswith(f"| {abstract.text} |"))
    assert f"{maxima['pc']:.3f}° vs SMC {maxima['smc']:.3f}°" in row
    assert f"**{finding['verdict_text']}**" in row
    rows = (tmp_path / "table_iv.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 3
    assert "paper_max_error_deg" in rows[0] and ",2.166," in rows[1]
    for name in ("fig11_desired_trajectory.png", "fig17_disturbance.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    with pytest.raises(FileExistsError):
        reproduce(tmp_path, runs=runs, duration_s=0.3, plant="explicit", workers=1, progress=False)
    assert reproduce_main(["--out", str(tmp_path), "--report-only"]) == 0
    # The report links the stability verification once it exists next to it.
    assert "rspm verify --out" in report.read_text()
    (tmp_path / "verification").mkdir()
    (tmp_path / "verification" / "report.md").write_text("# verification\n")
    assert reproduce_main(["--out", str(tmp_path), "--report-only"]) == 0
    assert "[verification/report.md](verification/report.md)" in report.read_text()
    # ... and each campaign run into OUT/campaigns, with its report's summary line.
    assert "No campaign has been run" in report.read_text()
    (tmp_path / "campaigns" / "box").mkdir(parents=True)
    (tmp_path / "campaigns" / "box" / "report.md").write_text("# Campaign box\n\n8 runs.\n")
    assert reproduce_main(["--out", str(tmp_path), "--report-only"]) == 0
    assert "- [box](campaigns/box/report.md): 8 runs." in report.read_text()
