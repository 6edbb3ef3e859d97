"""Model files of the robot description: SDFormat, MJCF and URDF round trips, the check of a
file against its description, and the errors of bad input.

Round trips: description -> SDFormat -> Drake's Parser gives the code-built prototype's plant
(mass matrix, bias, gravity; the same closed-loop run); description -> MJCF -> MuJoCo gives
the Drake tree's mass matrix, bias and gravity, and its motors and connect constraints act
as the prototype's; description -> URDF -> Drake gives the open tree.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.geometry import Role
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from rspm_drake.cli import main
from rspm_drake.errors import ModelFileError, WorkspaceError
from rspm_drake.model import kinematics
from rspm_drake.model.ankle import AnkleParams
from rspm_drake.model.dynamics import forward_dynamics
from rspm_drake.model.files import check_model_file, export_model, model_format, model_text
from rspm_drake.model.files.loaded import load_plant
from rspm_drake.model.multibody import JOINT_NAMES, make_tree_model
from rspm_drake.model.params import RobotParams, perturbed, with_payload
from rspm_drake.simulation.closed_loop import add_closed_loop
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path
from rspm_drake.systems.controllers import DigitalController
from rspm_drake.systems.prototype import make_prototype

FOOT = AnkleParams().foot_payload
SUFFIX = {"sdf": ".sdf", "mjcf": ".xml", "urdf": ".urdf"}
STATES = 50
RELATIVE = 1e-12
MUJOCO_ABSENT = "the mujoco package is absent (pip install -e '.[mujoco]')"


def nominal():
    return RobotParams.paper()


# (params, foot): the export follows params; ``foot`` adds the foot as its own body.
DESCRIPTIONS = {
    "paper": lambda: (nominal(), None),
    "upper_bound": lambda: (perturbed(nominal(), inertia_scale=1.3, kinematic_scale=1.15), None),
    "foot_body": lambda: (nominal(), FOOT),
    "foot_merged": lambda: (with_payload(nominal(), *FOOT), None),
}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Exported files by (description, format), written once."""
    folder = tmp_path_factory.mktemp("model_files")
    cache = {}

    def get(name: str, format_name: str):
        if (name, format_name) not in cache:
            params, foot = DESCRIPTIONS[name]()
            path = folder / f"{name}{SUFFIX[format_name]}"
            cache[name, format_name] = export_model(params, format_name, path, foot=foot)
        return cache[name, format_name]

    return get


@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip("mujoco", reason=MUJOCO_ABSENT)


def random_joint_states(seed: int):
    """STATES (q, v) pairs of the seven tree joints, in JOINT_NAMES order (rad, rad/s)."""
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-np.pi, np.pi, 7), rng.uniform(-2.0, 2.0, 7)) for _ in range(STATES)]


def velocity_indices(joints) -> np.ndarray:
    """Where each joint of JOINT_NAMES sits in a plant's q and v (one dof each)."""
    return np.array([joints[name].velocity_start() for name in JOINT_NAMES])


def drake_dynamics(plant, context, index, q, v):
    """(M, C v, tau_g) of a plant at joint state (q, v), in JOINT_NAMES order."""
    q_plant, v_plant = np.zeros(plant.num_positions()), np.zeros(plant.num_velocities())
    q_plant[index], v_plant[index] = q, v
    plant.SetPositions(context, q_plant)
    plant.SetVelocities(context, v_plant)
    return (
        plant.CalcMassMatrix(context)[np.ix_(index, index)],
        plant.CalcBiasTerm(context)[index],
        plant.CalcGravityGeneralizedForces(context)[index],
    )


def assert_relatively_close(actual, expected, what: str):
    scale = np.abs(expected).max()
    assert_allclose(actual, expected, rtol=0, atol=RELATIVE * scale, err_msg=what)


# -- SDFormat -> Drake ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(DESCRIPTIONS))
def test_the_sdf_file_parses_into_the_plant_of_the_code_built_prototype(exported, name):
    params, foot = DESCRIPTIONS[name]()
    code = make_prototype(params, payload=foot)
    parsed = make_prototype(params, payload=foot, from_file=exported(name, "sdf"))
    plants = (code.plant, parsed.plant)
    assert [p.num_positions() for p in plants] == [7, 7]
    assert [p.num_constraints() for p in plants] == [2, 2]
    for plant in plants:  # in the order of the tau input
        motors = [
            plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices()
        ]
        assert motors == ["actuated_1", "actuated_2", "actuated_3"]
    contexts = [p.CreateDefaultContext() for p in plants]
    indices = [velocity_indices(code.tree.joints), velocity_indices(parsed.tree.joints)]
    for q, v in random_joint_states(seed=3):
        (m0, c0, g0), (m1, c1, g1) = (
            drake_dynamics(p, c, i, q, v) for p, c, i in zip(plants, contexts, indices, strict=True)
        )
        assert_relatively_close(m1, m0, "mass matrix")
        assert_relatively_close(c1, c0, "bias term")
        assert_relatively_close(g1, g0, "gravity")


def closed_loop_orientation(plant, scenario, duration_s: float) -> np.ndarray:
    """x (n, 3, rad) at every control period of the scenario's law driving ``plant``."""
    robot = scenario.robot()
    trajectory = scenario.desired_trajectory()
    period = scenario.controller.period_s
    controller = DigitalController(
        scenario.controller.kind, scenario.controller_model(robot), scenario.gains(), period
    )
    builder = DiagramBuilder()
    loop = add_closed_loop(builder, plant=plant, controller=controller, trajectory=trajectory)
    logger = LogVectorOutput(plant.get_state_output_port(), builder, period)
    simulator = Simulator(builder.Build())
    x0, xdot0, _ = trajectory.evaluate(0.0)
    loop.set_initial_state(simulator.get_mutable_context(), x0, xdot0)
    simulator.AdvanceTo(duration_s)
    return logger.FindLog(simulator.get_context()).data()[:3].T


def test_the_prototype_from_the_sdf_file_runs_the_same_closed_loop(exported):
    scenario = load_scenario(paper_scenario_path("upper_bound"), "ctc")
    step = scenario.plant.time_step_s
    code = make_prototype(scenario.robot(), time_step=step)
    parsed = make_prototype(scenario.robot(), time_step=step, from_file=exported("paper", "sdf"))
    x_code = closed_loop_orientation(code, scenario, 2.0)
    x_parsed = closed_loop_orientation(parsed, scenario, 2.0)
    assert len(x_code) == len(x_parsed) >= 2000
    assert np.degrees(np.abs(x_code).max()) > 5.0  # the run moves the robot
    assert np.degrees(np.abs(x_parsed - x_code).max()) < 1e-9


def illustration_poses(prototype) -> dict[str, tuple[str, np.ndarray]]:
    """Shape type and world pose at home of each illustration geometry, by unscoped name."""
    scene_graph = prototype.scene_graph
    context = scene_graph.GetMyContextFromRoot(prototype.CreateDefaultContext())
    query = scene_graph.get_query_output_port().Eval(context)
    inspector = query.inspector()
    return {
        inspector.GetName(g).split("::")[-1]: (
            type(inspector.GetShape(g)).__name__,
            query.GetPoseInWorld(g).GetAsMatrix4(),
        )
        for g in inspector.GetAllGeometryIds(Role.kIllustration)
    }


def test_the_sdf_file_draws_the_prototype_shapes_at_the_same_places(exported):
    code = illustration_poses(make_prototype(nominal(), payload=FOOT))
    parsed = illustration_poses(
        make_prototype(nominal(), payload=FOOT, from_file=exported("foot_body", "sdf"))
    )
    assert len(code) > 60 and code.keys() == parsed.keys()
    for name, (shape, pose) in code.items():
        assert parsed[name][0] == shape, name
        assert_allclose(parsed[name][1], pose, atol=1e-12, err_msg=name)


# -- MJCF -> MuJoCo ------------------------------------------------------------------------------
def mujoco_mass_matrix(mujoco, model, data) -> np.ndarray:
    dense = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):  # mujoco 3: mj_fullM(m, dst, M)
        mujoco.mj_fullM(model, dense, data.qM)
    else:  # mujoco 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(model, data, dense)
    return dense


def mujoco_joint_addresses(mujoco, model):
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in JOINT_NAMES]
    return np.array([model.jnt_qposadr[j] for j in ids]), np.array(
        [model.jnt_dofadr[j] for j in ids]
    )


@pytest.mark.parametrize("name", ["paper", "upper_bound", "foot_body"])
def test_the_mjcf_tree_has_the_mass_matrix_bias_and_gravity_of_the_drake_tree(
    exported, mujoco, name
):
    params, foot = DESCRIPTIONS[name]()
    # A welded foot moves with the MP: the Drake tree of the merged description is the same.
    tree = make_tree_model(params if foot is None else with_payload(params, *foot))
    index = velocity_indices(tree.tree.joints)
    model = mujoco.MjModel.from_xml_path(str(exported(name, "mjcf")))
    data = mujoco.MjData(model)
    qpos, dof = mujoco_joint_addresses(mujoco, model)
    assert model.nv == 7 and model.nu == 3 and model.neq == 2
    for q, v in random_joint_states(seed=4):
        mass, bias, gravity = drake_dynamics(tree.plant, tree.context, index, q, v)
        data.qpos[qpos], data.qvel[:] = q, 0.0
        mujoco.mj_forward(model, data)
        mass_mj = mujoco_mass_matrix(mujoco, model, data)[np.ix_(dof, dof)]
        gravity_mj = -data.qfrc_bias[dof].copy()  # qfrc_bias at rest is -tau_g
        data.qvel[dof] = v
        mujoco.mj_forward(model, data)
        assert_relatively_close(mass_mj, mass, "mass matrix")
        assert_relatively_close(gravity_mj, gravity, "gravity")
        assert_relatively_close(data.qfrc_bias[dof] + gravity_mj, bias, "bias term")


def test_mujoco_motors_drive_the_actuated_joints_with_the_papers_tau(exported, mujoco):
    model = mujoco.MjModel.from_xml_path(str(exported("paper", "mjcf")))
    data = mujoco.MjData(model)
    tau = np.array([0.3, -0.2, 0.5])
    data.ctrl[:] = tau
    mujoco.mj_forward(model, data)
    _, dof = mujoco_joint_addresses(mujoco, model)
    expected = kinematics.jacobian_sigma(nominal(), np.zeros(3)) @ forward_dynamics(
        nominal(), np.zeros(3), np.zeros(3), tau
    )  # Thetaddot at rest (Eq. (11))
    # A sign error in tau would be an O(1) difference; what is left is the constraints'
    # softness (2.5e-5 measured).
    assert_allclose(data.qacc[dof[[0, 2, 4]]], expected, rtol=0, atol=1e-3 * np.abs(expected).max())


def test_mujoco_connect_constraints_keep_the_loops_closed(exported, mujoco):
    model = mujoco.MjModel.from_xml_path(str(exported("paper", "mjcf")))
    data = mujoco.MjData(model)
    widest = 0.0
    for _ in range(600):  # 0.3 s of free fall from home: the MP turns by ~40 degrees
        mujoco.mj_step(model, data)
        for e in range(model.neq):
            a, b = model.eq_obj1id[e], model.eq_obj2id[e]
            p_a = data.xpos[a] + data.xmat[a].reshape(3, 3) @ model.eq_data[e][:3]
            p_b = data.xpos[b] + data.xmat[b].reshape(3, 3) @ model.eq_data[e][3:6]
            widest = max(widest, float(np.linalg.norm(p_a - p_b)))
    assert np.degrees(np.abs(data.qpos).max()) > 20.0
    # MuJoCo's default softness opens the loops by ~160 um; the stiff solref ~0.04 um.
    assert widest < 0.5e-6


# -- URDF -> Drake -------------------------------------------------------------------------------
def test_the_urdf_is_the_open_tree_with_the_dynamics_of_the_drake_tree(exported):
    path = exported("paper", "urdf")
    assert "OPEN" in path.read_text() and "cannot close kinematic loops" in path.read_text()
    plant, context = load_plant(path)
    assert plant.num_positions() == 7 and plant.num_constraints() == 0
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    assert [(a.name(), a.joint().name()) for a in actuators] == [
        (f"motor_{i}", f"actuated_{i}") for i in (1, 2, 3)
    ]
    tree = make_tree_model(nominal())
    index_urdf = np.array([plant.GetJointByName(n).velocity_start() for n in JOINT_NAMES])
    index_tree = velocity_indices(tree.tree.joints)
    for q, v in random_joint_states(seed=5):
        expected = drake_dynamics(tree.plant, tree.context, index_tree, q, v)
        actual = drake_dynamics(plant, context, index_urdf, q, v)
        for what, a, e in zip(("mass matrix", "bias", "gravity"), actual, expected, strict=True):
            assert_relatively_close(a, e, what)


# -- the check -----------------------------------------------------------------------------------
@pytest.mark.parametrize("format_name", ["sdf", "mjcf", "urdf"])
@pytest.mark.parametrize("name", ["paper", "upper_bound", "foot_body"])
def test_every_export_matches_its_description_and_no_other(exported, format_name, name):
    if format_name == "mjcf":
        pytest.importorskip("mujoco", reason=MUJOCO_ABSENT)
    params, foot = DESCRIPTIONS[name]()
    path = exported(name, format_name)
    assert model_format(path) == format_name
    assert check_model_file(path, params, foot) == []
    other = perturbed(params, inertia_scale=1.01)
    assert check_model_file(path, other, foot), "a 1 % heavier robot must not match"
    if foot is None:
        assert "foot" in str(check_model_file(path, params, FOOT)[0])


def set_text(root, path: str, text: str) -> None:
    root.find(path).text = text


def set_attribute(root, path: str, attribute: str, value: str) -> None:
    root.find(path).set(attribute, value)


def drake_tag(tag: str) -> str:
    return "{http://drake.mit.edu}" + tag


def make_passive(root, joint: str) -> None:
    """Give an SDFormat joint the zero effort limit that leaves it without an actuator."""
    limit = ET.SubElement(root.find(f"model/joint[@name='{joint}']/axis"), "limit")
    ET.SubElement(limit, "effort").text = "0"


# (format, edit of the parsed XML, the first mismatch's item and quantity)
EDITS = {
    "sdf_mass": (
        "sdf",
        lambda r: set_text(r, "model/link[@name='distal_2']/inertial/mass", "0.4"),
        ("body 'distal_2'", "mass"),
    ),
    "sdf_inertia": (
        "sdf",
        lambda r: set_text(r, "model/link[@name='proximal_1']/inertial/inertia/ixz", "0.0"),
        ("body 'proximal_1'", "central inertia"),
    ),
    "sdf_axis": (
        "sdf",
        lambda r: set_text(r, "model/joint[@name='passive_3']/axis/xyz", "0 0 1"),
        ("joint 'passive_3'", "axis"),
    ),
    "sdf_constraint_point": (
        "sdf",
        lambda r: set_text(
            r,
            f"model/{drake_tag('ball_constraint')}[2]/{drake_tag('ball_constraint_p_AP')}",
            "0.2 0.0 0.025",
        ),
        ("loop closure 'loop_3'", "point in distal_3"),
    ),
    "sdf_motor_removed": (
        "sdf",
        lambda r: make_passive(r, "actuated_2"),
        ("joint 'actuated_2'", "actuation"),
    ),
    "mjcf_mass": (
        "mjcf",
        lambda r: set_attribute(r, ".//body[@name='mp']/inertial", "mass", "0.6"),
        ("body 'mp'", "mass"),
    ),
    "mjcf_axis": (
        "mjcf",
        lambda r: set_attribute(r, ".//joint[@name='actuated_2']", "axis", "0 0 1"),
        ("joint 'actuated_2'", "axis"),
    ),
    "mjcf_anchor": (
        "mjcf",
        lambda r: set_attribute(r, "equality/connect[@name='loop_2']", "anchor", "0.2 0 0"),
        ("loop closure 'loop_2'", "point in distal_2"),
    ),
    "mjcf_gear": (
        "mjcf",
        lambda r: set_attribute(r, "actuator/motor[@name='motor_3']", "gear", "2"),
        ("motor", "kind"),
    ),
    "urdf_inertia": (
        "urdf",
        lambda r: set_attribute(r, "link[@name='distal_1']/inertial/inertia", "ixx", "0.01"),
        ("body 'distal_1'", "central inertia"),
    ),
    "urdf_axis": (
        "urdf",
        lambda r: set_attribute(r, "joint[@name='platform_1']/axis", "xyz", "1 0 0"),
        ("joint 'platform_1'", "axis"),
    ),
}


@pytest.mark.parametrize("edit", list(EDITS))
def test_a_file_edited_by_hand_is_caught_and_its_first_mismatch_named(exported, tmp_path, edit):
    format_name, change, (item, quantity) = EDITS[edit]
    if format_name == "mjcf":
        pytest.importorskip("mujoco", reason=MUJOCO_ABSENT)
    root = ET.fromstring(exported("paper", format_name).read_text())
    change(root)
    path = tmp_path / f"edited{SUFFIX[format_name]}"
    path.write_text(ET.tostring(root, encoding="unicode"))
    mismatches = check_model_file(path, nominal())
    assert mismatches, f"the edit {edit} went unnoticed"
    first = mismatches[0]
    assert first.item.startswith(item) and first.quantity.startswith(quantity), str(first)
    if format_name == "sdf":
        with pytest.raises(ModelFileError, match=item):
            make_prototype(nominal(), from_file=path)


# -- bad input ----------------------------------------------------------------------------------
def test_an_export_that_cannot_be_assembled_at_home_is_refused_and_writes_nothing(tmp_path):
    path = tmp_path / "broken.sdf"
    with pytest.raises(WorkspaceError, match="cannot be assembled at the home pose"):
        export_model(nominal().replace(alpha2=math.radians(10.0)), "sdf", path)
    assert not path.exists()


def test_an_unknown_format_is_refused_naming_the_valid_ones(tmp_path):
    with pytest.raises(ModelFileError, match=r"'step'.*\['sdf', 'mjcf', 'urdf'\]"):
        export_model(nominal(), "step", tmp_path / "robot.step")
    with pytest.raises(ModelFileError, match="expected one of"):
        model_text(nominal(), "SDF")


def test_an_existing_file_is_kept_unless_overwrite(tmp_path):
    path = tmp_path / "robot.sdf"
    path.write_text("mine")
    with pytest.raises(FileExistsError, match="overwrite"):
        export_model(nominal(), "sdf", path)
    assert path.read_text() == "mine"
    export_model(nominal(), "sdf", path, overwrite=True)
    assert check_model_file(path, nominal()) == []


def test_files_that_are_no_model_files_are_refused(tmp_path, exported):
    path = tmp_path / "other.xml"
    path.write_text("<scene><thing/></scene>")
    with pytest.raises(ModelFileError, match=r"<scene>.*expected <sdf>"):
        check_model_file(path, nominal())
    with pytest.raises(ModelFileError, match="SDFormat"):
        make_prototype(nominal(), from_file=exported("paper", "urdf"))
    with pytest.raises(ModelFileError, match="foot"):
        make_prototype(nominal(), payload=FOOT, from_file=exported("paper", "sdf"))


# -- the command line ------------------------------------------------------------------------------
def test_rspm_export_writes_checks_and_refuses(tmp_path, capsys):
    path = tmp_path / "rspm.urdf"
    assert main(["export", "--format", "urdf", "--out", str(path)]) == 0
    assert check_model_file(path, nominal()) == []
    assert main(["export", "--format", "urdf", "--out", str(path)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["export", "--check", str(path)]) == 0
    assert main(["export", "--check", str(path), "--inertia-scale", "1.3"]) == 1
    assert "body 'proximal_1': mass (kg)" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["export", "--format", "step", "--out", str(tmp_path / "x")])
    assert "invalid choice: 'step'" in capsys.readouterr().err
