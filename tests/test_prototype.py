"""The Drake virtual prototype (closed chains, SAP) against the explicit model."""

import math

import numpy as np
import pytest
from conftest import random_states
from numpy.testing import assert_allclose
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import Simulator

from rspm_drake.errors import ParameterError, SimulationError, WorkspaceError
from rspm_drake.model import kinematics
from rspm_drake.model.dynamics import BODY_NAMES, forward_dynamics, task_space_dynamics
from rspm_drake.model.params import box_inertia, with_payload
from rspm_drake.model.visuals import equivalent_box_size, great_circle_points
from rspm_drake.reports.prototype_validation import format_report
from rspm_drake.reports.prototype_validation_findings import validation_findings
from rspm_drake.simulation.prototype_validation import (
    FOOT,
    dynamic_validation,
    orientation_difference,
    simulate_open_loop,
    static_validation,
)
from rspm_drake.systems.prototype import BALL_CONSTRAINT_RADIUS, RspmPrototype, make_prototype
from rspm_drake.systems.sensors import loop_closure_error


@pytest.fixture(scope="module")
def prototype(paper):
    return make_prototype(paper)


@pytest.fixture(scope="module")
def short_validation(paper):
    """0.4 s of the dynamic check at 1 ms and 0.5 ms against the explicit plant."""
    return dynamic_validation(paper, time_steps=(1e-3, 5e-4), duration_s=0.4)


# -- structure and ports -----------------------------------------------------------------------
def test_prototype_has_the_seven_bodies_the_loop_constraints_and_the_interface(prototype):
    assert isinstance(prototype, RspmPrototype)
    plant = prototype.plant
    assert plant.time_step() == 5e-4  # discrete (SAP): constraints need it
    assert plant.num_positions() == 7 and plant.num_velocities() == 7
    assert plant.num_actuators() == 3 and plant.num_constraints() == 2
    for name in BODY_NAMES:
        assert plant.HasBodyNamed(name)
    for name in ("tau", "joint_disturbance", "platform_moment"):
        assert prototype.GetInputPort(name).size() == 3
    assert prototype.get_state_output_port().size() == 6
    assert prototype.get_actuated_state_output_port().size() == 6
    assert prototype.get_loop_error_output_port().size() == 1
    assert prototype.get_tau_input_port().get_name() == "tau"
    assert prototype.get_joint_disturbance_input_port().get_name() == "joint_disturbance"
    assert prototype.get_platform_moment_input_port().get_name() == "platform_moment"


def test_default_context_is_the_assembled_home_pose(prototype, paper):
    context = prototype.CreateDefaultContext()
    home = kinematics.kinematic_state(paper, np.zeros(3))
    assert_allclose(prototype.get_state_output_port().Eval(context), np.zeros(6), atol=1e-14)
    assert_allclose(
        prototype.get_actuated_state_output_port().Eval(context),
        np.concatenate([home.theta, np.zeros(3)]),
        atol=1e-14,
    )
    assert prototype.get_loop_error_output_port().Eval(context)[0] < 1e-15


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_assembly_from_the_kinematics_is_exact_and_the_sensor_reads_it_back(prototype, paper, seed):
    (x,), (xdot,) = random_states(seed, 1, box_deg=25.0, rate=1.5)
    context = prototype.CreateDefaultContext()
    prototype.set_initial_state(context, x, xdot)
    state = kinematics.kinematic_state(paper, x, xdot)
    assert_allclose(prototype.get_state_output_port().Eval(context), np.r_[x, xdot], atol=1e-12)
    assert_allclose(
        prototype.get_actuated_state_output_port().Eval(context),
        np.r_[state.theta, state.theta_dot],
        atol=1e-12,
    )
    # The constraints hold exactly: no gap, and the constrained points move together.
    assert prototype.get_loop_error_output_port().Eval(context)[0] < 1e-12
    plant = prototype.plant
    plant_context = prototype.plant_context(context)
    for point in prototype.loop_points:
        speeds = []
        for body_index, p_B in ((point.body_a_index, point.p_AP), (point.body_b_index, point.p_BQ)):
            body = plant.get_body(BodyIndex(body_index))
            X_WB = plant.EvalBodyPoseInWorld(plant_context, body)
            V_WB = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
            speeds.append(V_WB.Shift(X_WB.rotation() @ p_B).translational())
        assert_allclose(speeds[0], speeds[1], atol=1e-12)


def test_sensor_reads_the_platform_pose_and_angular_velocity_of_the_plant(paper):
    prototype = make_prototype(paper)
    context = prototype.CreateDefaultContext()
    prototype.set_initial_state(context, np.radians([5.0, -3.0, 8.0]), np.array([0.3, -0.2, 0.4]))
    prototype.get_tau_input_port().FixValue(context, np.array([0.9, 0.2, 0.5]))
    Simulator(prototype, context).AdvanceTo(0.15)
    plant, plant_context = prototype.plant, prototype.plant_context(context)
    mp = plant.GetBodyByName("mp")
    R_WM = plant.EvalBodyPoseInWorld(plant_context, mp).rotation().matrix()
    w_WM_W = plant.EvalBodySpatialVelocityInWorld(plant_context, mp).rotational()
    x = kinematics.euler_from_rotation(R_WM)
    assert np.degrees(np.abs(x).max()) > 5.0  # it moved
    assert_allclose(
        prototype.get_state_output_port().Eval(context),
        np.r_[x, kinematics.euler_rates(x, w_WM_W)],
        atol=1e-12,
    )


def test_assembly_from_the_actuated_angles_round_trips(prototype, paper):
    (x,), (xdot,) = random_states(4, 1, box_deg=20.0, rate=1.0)
    state = kinematics.kinematic_state(paper, x, xdot)
    context = prototype.CreateDefaultContext()
    prototype.set_initial_actuated_state(context, state.theta, state.theta_dot)
    assert_allclose(prototype.get_state_output_port().Eval(context), np.r_[x, xdot], atol=1e-10)
    assert_allclose(
        prototype.get_actuated_state_output_port().Eval(context),
        np.r_[state.theta, state.theta_dot],
        atol=1e-10,
    )


def test_ball_constraint_points_lie_on_the_missing_axes_at_the_documented_radius(prototype, paper):
    home = kinematics.kinematic_state(paper, np.zeros(3))
    context = prototype.plant_context(prototype.CreateDefaultContext())
    assert len(prototype.loop_points) == 2
    for limb, point in zip((1, 2), prototype.loop_points, strict=True):
        body = prototype.plant.get_body(BodyIndex(point.body_a_index))
        assert body.name() == f"distal_{limb + 1}"
        assert prototype.plant.get_body(BodyIndex(point.body_b_index)).name() == "mp"
        p_W = prototype.plant.EvalBodyPoseInWorld(context, body).multiply(point.p_AP)
        assert_allclose(p_W, BALL_CONSTRAINT_RADIUS * home.v[limb], atol=1e-15)


# -- static: the plant's tree is the explicit model ---------------------------------------------
@pytest.mark.parametrize("payload", [None, FOOT], ids=["nominal", "foot"])
def test_tree_projected_by_the_noc_equals_the_explicit_model_at_200_poses(paper, payload):
    result = static_validation(paper, count=200, box_deg=25.0, seed=11, payload=payload)
    assert result["mass_matrix"] < 1e-8
    assert result["coriolis"] < 1e-8
    assert result["gravity"] < 1e-8


@pytest.mark.parametrize("robot_name", ["upper", "lower"])
def test_perturbed_descriptions_build_and_match_their_own_explicit_model(robot_name):
    from conftest import ROBOTS

    robot = ROBOTS[robot_name]()
    result = static_validation(robot, count=20, seed=5)
    assert max(result["mass_matrix"], result["coriolis"], result["gravity"]) < 1e-8


# -- inputs: sign conventions and ports ------------------------------------------------------------
def _first_step_acceleration(params, x0, tau=None, disturbance=None, moment=None, dt=1e-4):
    prototype = make_prototype(params, time_step=dt)
    context = prototype.CreateDefaultContext()
    prototype.set_initial_state(context, x0, np.zeros(3))
    for port, value in (
        (prototype.get_tau_input_port(), tau),
        (prototype.get_joint_disturbance_input_port(), disturbance),
        (prototype.get_platform_moment_input_port(), moment),
    ):
        if value is not None:
            port.FixValue(context, value)
    Simulator(prototype, context).AdvanceTo(dt)
    return prototype.get_state_output_port().Eval(context)[3:] / dt


@pytest.mark.parametrize(
    "inputs",
    [
        {"tau": np.array([0.3, -0.2, 0.5])},
        {"disturbance": np.array([0.3, -0.2, 0.5])},
        {"moment": np.array([0.4, 0.3, -0.6])},
        {
            "tau": np.array([0.3, -0.2, 0.5]),
            "disturbance": np.array([-0.1, 0.4, 0.2]),
            "moment": np.array([0.4, 0.3, -0.6]),
        },
        {},  # unconnected inputs read as zero: free fall under gravity
    ],
    ids=["tau", "joint_disturbance", "platform_moment", "all_three", "unconnected"],
)
def test_first_step_acceleration_matches_the_explicit_forward_dynamics(paper, inputs):
    x0 = np.radians([5.0, -8.0, 10.0])
    a = _first_step_acceleration(paper, x0, **inputs)
    expected = forward_dynamics(
        paper,
        x0,
        np.zeros(3),
        inputs.get("tau", np.zeros(3)),
        inputs.get("disturbance"),
        inputs.get("moment"),
    )
    # A sign error in tau (axis +u_i) or in the moment would be an O(1) difference; what is
    # left is SAP's one-step regularization (~2e-4 measured).
    assert_allclose(a, expected, rtol=0, atol=2e-3 * np.linalg.norm(expected))


def test_gravity_compensation_holds_the_robot_at_rest(paper):
    x0 = np.radians([10.0, -5.0, 8.0])
    _, _, gravity = task_space_dynamics(paper, x0, np.zeros(3))
    prototype = make_prototype(paper)
    context = prototype.CreateDefaultContext()
    prototype.set_initial_state(context, x0, np.zeros(3))
    prototype.get_tau_input_port().FixValue(context, gravity)
    Simulator(prototype, context).AdvanceTo(0.2)
    state = prototype.get_state_output_port().Eval(context)
    assert_allclose(state[:3], x0, atol=1e-6)
    assert_allclose(state[3:], 0.0, atol=1e-5)


# -- dynamic: agreement, convergence, loop closure, energy ----------------------------------------
def test_prototype_tracks_the_explicit_plant_and_converges_at_first_order(short_validation):
    _, fine = short_validation.rows
    assert fine["time_step_ms"] == 0.5
    assert fine["max_orientation_difference_deg"] < 0.05
    # SAP is a first-order scheme: halving the step halves the difference.
    assert 0.8 < fine["order"] < 1.3, short_validation.rows


def test_loop_closure_error_is_below_10_um_and_shrinks_with_the_square_of_the_step(
    short_validation,
):
    _, fine = short_validation.rows
    assert fine["max_loop_error_um"] < 10.0
    assert 1.6 < fine["loop_error_order"] < 2.4, short_validation.rows


def test_energy_balance_of_both_plants(short_validation):
    explicit = short_validation.reference
    work_scale = np.abs(explicit.work).max()
    assert work_scale > 0.05  # the excitation does real work (J)
    # The explicit plant (RK5, 1e-10) conserves E - W to the integrator's accuracy.
    assert np.abs(explicit.energy_residual).max() < 1e-6 * work_scale
    # The prototype loses energy to SAP's implicit step, at first order in the step.
    coarse, fine = short_validation.runs
    residual_coarse = np.abs(coarse.energy_residual).max()
    residual_fine = np.abs(fine.energy_residual).max()
    assert residual_fine < 1e-2 * work_scale
    assert 1.6 < residual_coarse / residual_fine < 2.4
    # ... and it is dissipation, never a gain.
    assert fine.energy_residual.max() < 1e-3 * residual_fine


def test_energies_of_the_two_models_agree_along_the_run(short_validation):
    explicit = short_validation.reference
    fine = short_validation.runs[1]
    rows = np.arange(0, len(fine.t), 2)[: len(explicit.t)]
    assert_allclose(fine.t[rows], explicit.t[: len(rows)], atol=1e-12)
    # Same potential-energy datum (O) and the same bodies: equal at the same time to the
    # discretization error.
    assert_allclose(fine.energy[rows][0], explicit.energy[0], atol=1e-12)
    assert np.abs(fine.energy[rows] - explicit.energy[: len(rows)]).max() < 2e-3


def test_payload_is_a_welded_foot_body_and_matches_the_merged_explicit_model(paper):
    run = simulate_open_loop(paper, plant="prototype", time_step=5e-4, duration_s=0.3, payload=FOOT)
    reference = simulate_open_loop(paper, plant="explicit", duration_s=0.3, payload=FOOT)
    _, diff = orientation_difference(reference, run)
    assert np.degrees(diff.max()) < 0.05
    prototype = make_prototype(paper, payload=FOOT)
    plant = prototype.plant
    assert plant.HasBodyNamed("foot") and plant.num_positions() == 7
    context = plant.CreateDefaultContext()
    merged = with_payload(paper, *FOOT)
    foot = plant.GetBodyByName("foot")
    X_MF = plant.CalcRelativeTransform(
        context, plant.GetBodyByName("mp").body_frame(), foot.body_frame()
    )
    assert_allclose(X_MF.GetAsMatrix4(), np.eye(4), atol=1e-15)
    assert foot.get_mass(context) == pytest.approx(FOOT[0])
    mp_mass = plant.GetBodyByName("mp").get_mass(context)
    assert mp_mass + foot.get_mass(context) == pytest.approx(merged.platform.mass)


# -- loop-closure watchdog ----------------------------------------------------------------------
def test_a_run_whose_loop_comes_apart_stops_and_says_so(paper):
    prototype = make_prototype(paper, loop_error_limit=1e-3)
    context = prototype.CreateDefaultContext()
    plant = prototype.plant
    plant_context = prototype.plant_context(context)
    q = plant.GetPositions(plant_context)
    # Turn the MP about v_1 by 0.05 rad: limbs 2 and 3 are now ~10 mm off their ball points.
    q[prototype.tree.joints["platform_1"].position_start()] += 0.05
    plant.SetPositions(plant_context, q)
    assert prototype.get_loop_error_output_port().Eval(context)[0] > 5e-3
    simulator = Simulator(prototype, context)
    with pytest.raises(SimulationError, match=r"loop closure lost at t = 0\.0000 s.*limit 1 mm"):
        simulator.AdvanceTo(0.05)


def test_the_loop_error_limit_is_honoured(paper):
    prototype = make_prototype(paper, loop_error_limit=1e-12, loop_check_period=1e-3)
    context = prototype.CreateDefaultContext()
    prototype.get_tau_input_port().FixValue(context, np.array([0.5, -0.5, 0.2]))
    with pytest.raises(SimulationError, match="loop closure lost"):
        Simulator(prototype, context).AdvanceTo(0.1)


# -- bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize("time_step", [0.0, -5e-4, math.nan, math.inf, "fast", 0.05])
def test_bad_time_step_is_refused_before_any_simulation(paper, time_step):
    with pytest.raises(ParameterError, match="time_step"):
        make_prototype(paper, time_step=time_step)


def test_a_description_that_cannot_be_assembled_at_home_is_refused(paper):
    with pytest.raises(WorkspaceError, match=r"cannot be assembled at the home pose.*limb 1"):
        make_prototype(paper.replace(alpha2=math.radians(10.0)))


@pytest.mark.parametrize(
    "x_deg, match",
    [((45.0, 45.0, 45.0), "operating box"), ((32.0, 0.0, 0.0), "operating box")],
)
def test_initial_pose_outside_the_workspace_is_refused(prototype, x_deg, match):
    context = prototype.CreateDefaultContext()
    with pytest.raises(WorkspaceError, match=match):
        prototype.set_initial_state(context, np.radians(x_deg), np.zeros(3))


def test_unreachable_pose_inside_a_wide_box_names_the_limb(prototype):
    with pytest.raises(WorkspaceError, match="limb 2 has no real solution"):
        prototype.assembled_state(np.radians([45.0, 45.0, 45.0]), box_deg=90.0)


def test_non_finite_initial_state_is_refused(prototype):
    context = prototype.CreateDefaultContext()
    with pytest.raises(ValueError, match="NaN or inf"):
        prototype.set_initial_state(context, np.array([0.0, math.nan, 0.0]), np.zeros(3))


@pytest.mark.parametrize(
    "payload, match",
    [
        ((-1.0, np.zeros(3), np.eye(3) * 1e-3), "payload.mass"),
        ((1.0, np.zeros(3), -np.eye(3)), "not positive definite"),
        ((1.0, np.zeros(2), np.eye(3) * 1e-3), "com"),
        ((1.0, np.zeros(3)), "triple"),
    ],
)
def test_bad_payload_is_refused(paper, payload, match):
    with pytest.raises(ParameterError, match=match):
        make_prototype(paper, payload=payload)


def test_a_massless_payload_is_no_payload(paper):
    prototype = make_prototype(paper, payload=(0.0, np.zeros(3), np.zeros((3, 3))))
    assert prototype.payload is None and not prototype.plant.HasBodyNamed("foot")


def test_bad_loop_error_limit_is_refused(paper):
    with pytest.raises(ParameterError, match="loop_error_limit"):
        make_prototype(paper, loop_error_limit=0.0)


# -- layer-1 helpers -----------------------------------------------------------------------------
def test_euler_angles_and_rates_invert_q_and_e():
    x_all, xdot_all = random_states(7, 50, box_deg=80.0, rate=3.0)
    for x, xdot in zip(x_all, xdot_all, strict=True):
        assert_allclose(kinematics.euler_from_rotation(kinematics.rotation(x)), x, atol=1e-12)
        omega = kinematics.euler_rate_matrix(x) @ xdot
        assert_allclose(kinematics.euler_rates(x, omega), xdot, atol=1e-11)


def test_loop_closure_error_is_the_largest_gap():
    a = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[0.0, 3.0, 4.0], [1.0, 0.0, 1.0]])
    assert loop_closure_error(a, b) == pytest.approx(5.0)
    assert math.isnan(loop_closure_error(a, np.full((2, 3), math.nan)))


def test_running_integral_is_third_order():
    from rspm_drake.simulation.prototype_validation import cumulative_integral

    errors = []
    for n in (21, 41, 81):
        t = np.linspace(0.0, 2.0, n)
        errors.append(np.abs(cumulative_integral(np.cos(3.0 * t), t) - np.sin(3.0 * t) / 3.0).max())
    assert 7.0 < errors[0] / errors[1] < 9.0 and 7.0 < errors[1] / errors[2] < 9.0


def test_geometry_helpers():
    points = great_circle_points([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.3, 5)
    assert_allclose(np.linalg.norm(points, axis=1), 0.3, atol=1e-15)
    assert_allclose(points[2], 0.3 * np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0), atol=1e-15)
    size, axes = equivalent_box_size(1.05, box_inertia(1.05, (0.25, 0.09, 0.07)))
    assert_allclose(sorted(size), [0.07, 0.09, 0.25], rtol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)


# -- the validation script ---------------------------------------------------------------------
def test_validation_script_writes_its_report_and_refuses_to_overwrite(paper, tmp_path):
    from rspm_drake.reports.prototype_validation import OUTPUT_FILES, main, validate

    out = tmp_path / "validation"
    options = dict(
        time_steps=(1e-3, 5e-4),
        duration_s=0.2,
        static_count=10,
        realtime_duration_s=0.1,
        realtime_repeats=1,
        realtime_time_steps=(5e-4,),
    )
    result = validate(out, params=paper, **options)
    for name in OUTPUT_FILES:
        assert (out / name).stat().st_size > 0
    report = (out / "validation.md").read_text()
    assert "| 0.5 |" in report and "real-time factor" in report
    assert (out / "convergence.csv").read_text().count("\n") == 1 + len(result["dynamic"])
    before = report
    with pytest.raises(FileExistsError, match="not empty"):
        validate(out, params=paper, **options)
    assert main(["--out", str(out), "--quick"]) == 2
    assert (out / "validation.md").read_text() == before


def speed_row(realtime_factor: float) -> dict:
    """A speed-run record as ``realtime_run`` returns it (only the factor matters here)."""
    return {
        "allocator": "system",
        "controller": "ctc",
        "time_step_ms": 0.5,
        "repeats": 1,
        "median_wall_s": 12.0 / realtime_factor,
        "median_cpu_s": 12.0 / realtime_factor,
        "realtime_factor": realtime_factor,
        "realtime_factor_cpu": realtime_factor,
        "max_tracking_error_deg": 0.01,
        "plant_alone_us_per_step": 40.0,
        "plant_alone_share": 0.5,
    }


def test_the_report_judges_each_target_from_the_numbers(paper, short_validation):
    good = static_validation(paper, count=5)
    bad = dict(good, gravity=1e-6)  # a static error a hundred times the target
    realtime = [speed_row(6.0), speed_row(3.0)]
    half = next(r for r in short_validation.rows if r["time_step_ms"] == 0.5)
    findings = validation_findings([good, bad], short_validation, half, realtime)
    assert [check.met for check in findings.static_checks] == [True, False]
    assert [check.met for check in findings.realtime_checks] == [True, False]
    orientation, loop_error = findings.half_step_checks
    assert orientation.measured == half["max_orientation_difference_deg"]
    assert orientation.met == (orientation.measured < 0.05)
    assert loop_error.met == (half["max_loop_error_um"] < 10.0)
    report = format_report(findings)
    static_lines = [line for line in report.splitlines() if line.startswith("| nominal")]
    assert static_lines[0].endswith("| met |") and static_lines[1].endswith("| **missed** |")
    speed_lines = [line for line in report.splitlines() if line.startswith("| system | ctc")]
    assert ["**missed**" in line for line in speed_lines] == [False, True]


@pytest.mark.slow
def test_two_second_validation_meets_the_targets(paper):
    result = dynamic_validation(paper, time_steps=(1e-3, 5e-4, 2.5e-4), duration_s=2.0)
    rows = {row["time_step_ms"]: row for row in result.rows}
    assert rows[0.5]["max_orientation_difference_deg"] < 0.05
    assert rows[0.5]["max_loop_error_um"] < 10.0
    for row in result.rows[1:]:
        assert 0.8 < row["order"] < 1.3
        assert 1.6 < row["loop_error_order"] < 2.4
