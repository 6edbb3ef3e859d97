"""The Drake virtual prototype of the closed-chain RSPM (the paper's Simscape model).

A discrete MultibodyPlant (SAP solver) holding the seven bodies of rspm-model.md §3 on the
spanning tree of ``multibody.py`` (base -> proximal_i about -u_i, proximal_i -> distal_i
about w_i, distal_1 -> MP about v_1), with the loops of limbs 2 and 3 closed by one ball
constraint each on their missing revolute axis v_i:

    point P = BALL_CONSTRAINT_RADIUS · v_i, fixed in distal_i, meets the same point fixed in
    the MP.

Because every body also turns about O (all axes meet there), a coincident point on v_i
leaves distal_i and the MP free to turn relative to each other about v_i only: the ball
constraint acts as the missing revolute joint (the radial component it constrains is
redundant with O, which SAP's regularization tolerates).

Motor torques enter as JointActuator inputs on the actuated joints. Their axis is -u_i, so
the actuator input is the paper's tau_i (the moment -tau_i u_i on proximal i, rspm-model.md
§2) and the joint angle is Theta_i - Theta_i(home).

The plant is built in code from ``tree.tree_description(params)`` (the default), or parsed
from an SDFormat file of the same description (``make_prototype(..., from_file=PATH)``, the
``rspm export --format sdf`` file), checked against ``params`` when loaded.

Constraints need a discrete plant with SAP (a continuous plant fails at simulation time).
The loop-closure error of SAP's regularized constraints is a few um at 1 ms steps and
shrinks with the square of the time step.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Capsule, Cylinder, MeshcatVisualizer, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForce,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import RotationalInertia, SpatialInertia
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from rspm_drake.errors import ParameterError, positive_number
from rspm_drake.model import kinematics
from rspm_drake.model.files import add_checked_sdf
from rspm_drake.model.multibody import JOINT_NAMES, RspmTree, add_rspm_tree
from rspm_drake.model.params import RobotParams
from rspm_drake.model.tree import (
    BALL_CONSTRAINT_RADIUS,
    WORLD,
    TreeDescription,
    assemble_home,
    tree_description,
)
from rspm_drake.systems.plant import (
    DEFAULT_LOOP_CHECK_PERIOD,
    DEFAULT_LOOP_ERROR_LIMIT,
    DEFAULT_TIME_STEP,
    RspmPlant,
    check_time_step,
    watchdog_period,
)
from rspm_drake.systems.sensors import LoopClosureMonitor, LoopPoint, PlatformChain, RspmSensor

__all__ = [
    "BALL_CONSTRAINT_RADIUS",
    "DEFAULT_LOOP_CHECK_PERIOD",
    "DEFAULT_LOOP_ERROR_LIMIT",
    "DEFAULT_TIME_STEP",
    "PlatformMomentInput",
    "RspmPrototype",
    "assemble_home",
    "check_time_step",
    "make_prototype",
]


# -- the platform-moment input ------------------------------------------------------------
class PlatformMomentInput(LeafSystem):
    """The moment on the MP as the MultibodyPlant's applied spatial force.

    .. pydrake_system::

        name: PlatformMomentInput
        input_ports:
        - platform_moment
        output_ports:
        - spatial_forces

    ``platform_moment``: the moment on the MP about O, world frame (N·m; unconnected: zero).
    ``spatial_forces``: it as an ExternallyAppliedSpatialForce at the MP's body origin (O).
    Recomputed only when the input changes (never, when it is unconnected).
    """

    def __init__(self, platform_index):
        super().__init__()
        self._platform = platform_index
        self._moment = self.DeclareVectorInputPort("platform_moment", 3)
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc={self.input_port_ticket(self._moment.get_index())},
        )

    def _calc_spatial_forces(self, context, output):
        moment = self._moment.Eval(context) if self._moment.HasValue(context) else np.zeros(3)
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._platform
        force.p_BoBq_B = np.zeros(3)
        force.F_Bq_W = SpatialForce(moment, np.zeros(3))
        output.set_value([force])


# -- the prototype ---------------------------------------------------------------------------
class RspmPrototype(RspmPlant, Diagram):
    """The virtual prototype: closed-chain MultibodyPlant + moment input + sensor + watchdog.

    .. pydrake_system::

        name: RspmPrototype
        input_ports:
        - tau
        - joint_disturbance
        - platform_moment
        output_ports:
        - state
        - actuated_state
        - loop_error
        - plant_state

    An ``RspmPlant`` with both optional ports, which mean what ``systems.plant`` says:
    ``tau`` motor torques (N·m; the plant's actuation port), ``joint_disturbance`` added to
    tau (the model instance's actuation port, which the plant sums with the first),
    ``platform_moment`` the world-frame moment on the MP about O (unconnected inputs are
    zero); ``state`` = (x, xdot) of the MP, ``actuated_state`` = (Theta, Thetadot),
    ``loop_error`` the largest ball-constraint gap (m), ``plant_state`` the MultibodyPlant's
    (q, v), its own state (``assembled_state``): q the seven joint angles of the tree
    (Theta, beta, zeta_1 minus their home values).

    Use ``make_prototype`` to build one. Attributes: ``plant`` (the MultibodyPlant),
    ``scene_graph``, ``tree`` (RspmTree handles), ``params`` (the robot description it was
    built from), ``payload``, ``rigid_body_params`` (params with the payload merged into the
    MP: the explicit model of the same rigid bodies), ``time_step``, ``loop_error_limit``,
    ``loop_points``, ``from_file`` (the SDFormat file the plant was parsed from, or None).
    """

    optional_output_ports = ("loop_error", "plant_state")

    def __init__(
        self,
        params: RobotParams,
        time_step: float = DEFAULT_TIME_STEP,
        payload=None,
        meshcat=None,
        loop_error_limit: float = DEFAULT_LOOP_ERROR_LIMIT,
        loop_check_period: float | None = None,
        from_file: str | os.PathLike | None = None,
    ):
        super().__init__()
        self.time_step = check_time_step(time_step)
        self.loop_error_limit = positive_number("loop_error_limit", loop_error_limit, "m")
        check_period = watchdog_period(self.time_step, loop_check_period)
        self._hold_description(params, payload)
        self.from_file = None if from_file is None else Path(from_file)
        description = tree_description(params, self.payload)
        self.home = description.home

        builder = DiagramBuilder()
        # Unsampled output ports: the poses and velocities the sensor reads are computed from
        # the discrete state when asked, not stored at every step (~10 % of a step's cost).
        config = MultibodyPlantConfig(
            time_step=self.time_step,
            discrete_contact_approximation="sap",
            use_sampled_output_ports=False,
        )
        plant, scene_graph = AddMultibodyPlant(config, builder)
        plant.set_name("rspm_plant")
        plant.mutable_gravity_field().set_gravity_vector(np.asarray(params.gravity))
        chain = ("actuated_1", "passive_1", "platform_1")
        if self.from_file is None:
            tree = add_rspm_tree(plant, params)
            foot = None
            if self.payload is not None:
                foot = _add_foot(plant, tree, *self.payload)
            loop_points = _add_ball_constraints(plant, tree, description)
            actuators = [
                plant.AddJointActuator(joint.motor, tree.joints[joint.name])
                for joint in description.motors
            ]
            _add_visuals(plant, tree, description, foot)
            plant.Finalize()
            chain_axes = [tree.joints[name].revolute_axis() for name in chain]
        else:
            tree, loop_points = _load_tree(plant, self.from_file, params, description)
            actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
            # The parsed joint frames are the child bodies' frames, not the world at home.
            chain_axes = [description.joint(name).axis_W for name in chain]

        mp_index = tree.bodies["mp"].index()
        # tau and the joint disturbance go straight to the plant, which sums its full
        # actuation port and the model instance's one (each zero when unconnected); only the
        # MP moment needs a (Python) conversion.
        moment_input = builder.AddSystem(PlatformMomentInput(mp_index))
        moment_input.set_name("platform_moment_input")
        builder.Connect(
            moment_input.GetOutputPort("spatial_forces"),
            plant.get_applied_spatial_force_input_port(),
        )
        chain_joints = [tree.joints[name] for name in chain]
        actuated_joints = [tree.joints[f"actuated_{i + 1}"] for i in range(3)]
        sensor = builder.AddSystem(
            RspmSensor(
                plant,
                PlatformChain(chain_axes),
                [joint.position_start() for joint in chain_joints],
                [joint.velocity_start() for joint in chain_joints],
                [joint.position_start() for joint in actuated_joints],
                [joint.velocity_start() for joint in actuated_joints],
                self.home.theta,
                loop_points,
            )
        )
        sensor.set_name("sensor")
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.Connect(plant.get_state_output_port(), sensor.get_plant_state_input_port())
        monitor = builder.AddSystem(LoopClosureMonitor(self.loop_error_limit, check_period))
        monitor.set_name("loop_closure_monitor")
        builder.Connect(sensor.get_loop_error_output_port(), monitor.get_loop_error_input_port())
        builder.Connect(sensor.get_state_output_port(), monitor.get_state_input_port())
        if meshcat is not None:
            MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)

        instance = tree.joints["actuated_1"].model_instance()
        if any(actuator.model_instance() != instance for actuator in actuators):
            raise ParameterError("the motors must share one model instance")  # add_rspm_tree
        builder.ExportInput(plant.get_actuation_input_port(), "tau")
        builder.ExportInput(plant.get_actuation_input_port(instance), "joint_disturbance")
        builder.ExportInput(moment_input.GetInputPort("platform_moment"), "platform_moment")
        for name in ("state", "actuated_state", "loop_error"):
            builder.ExportOutput(sensor.GetOutputPort(name), name)
        builder.ExportOutput(plant.get_state_output_port(), "plant_state")
        builder.BuildInto(self)
        self.set_name("rspm_prototype")

        self.plant = plant
        self.scene_graph = scene_graph
        self.tree: RspmTree = tree
        self.sensor = sensor
        self.loop_points = loop_points

    # -- state (RspmPlant) ---------------------------------------------------------------------
    def _assembled_plant_state(self, x, xdot):
        """(q, v) from the analytic kinematics: q the tree's joint angles, v = S xdot."""
        state = kinematics.kinematic_state(self.params, x, xdot)
        s, _ = self.tree.velocity_map(self.plant, state)
        return self.tree.positions(self.plant, state), s @ xdot

    def _set_plant_state(self, context, q, v) -> None:
        plant_context = self.GetMutableSubsystemContext(self.plant, context)
        self.plant.SetPositions(plant_context, q)
        self.plant.SetVelocities(plant_context, v)

    def plant_context(self, context):
        """The MultibodyPlant's subcontext of this diagram's context."""
        return self.GetSubsystemContext(self.plant, context)

    def mechanical_energy(self, context) -> float:
        """Kinetic + potential energy of the plant's bodies (J; V = 0 at the world origin)."""
        plant_context = self.plant_context(context)
        return float(
            self.plant.CalcKineticEnergy(plant_context)
            + self.plant.CalcPotentialEnergy(plant_context)
        )


def make_prototype(
    params: RobotParams,
    time_step: float = DEFAULT_TIME_STEP,
    payload=None,
    meshcat=None,
    loop_error_limit: float = DEFAULT_LOOP_ERROR_LIMIT,
    loop_check_period: float | None = None,
    from_file: str | os.PathLike | None = None,
) -> RspmPrototype:
    """Build the virtual prototype of ``params``.

    Parameters
    ----------
    params : RobotParams
        Robot description (nominal or perturbed); every spatial inertia comes from it.
    time_step : float
        Discrete step of the SAP plant (s), > 0 and <= 0.01 (default 0.5 ms, scenarios.md).
    payload : tuple (mass, com, inertia), optional
        A rigid load welded to the MP as its own body ``foot`` with a box visual of the same
        inertia: mass (kg, > 0; exactly 0 means no payload), centre of mass in the MP frame
        (m), rotational inertia about the centre of mass in the MP frame (kg·m²).
        scenarios.md's foot (``AnkleParams().foot_payload``): 1.05 kg at (0, 0.05, -0.05) m,
        the inertia of a 0.25 x 0.09 x 0.07 m box.
    meshcat : pydrake.geometry.Meshcat, optional
        Adds a MeshcatVisualizer of the illustration geometry.
    loop_error_limit : float
        A run whose ball-constraint gap exceeds this (m) stops with SimulationError.
    loop_check_period : float, optional
        How often the gap is checked (s); default 5 ms (or the time step if longer).
    from_file : path, optional
        Parse the plant from this SDFormat file (``rspm export --format sdf``, with the
        foot when ``payload`` is given) instead of building it in code. The file is checked
        against ``params`` and ``payload`` (bodies, inertias, joint axes, ball-constraint
        points); its actuators are named after their joints, its ground visuals sit on a
        massless ``base`` body.

    Raises
    ------
    ParameterError
        Non-positive or non-finite time step, limit or payload data.
    WorkspaceError
        The description cannot be assembled at the home pose.
    ModelFileError
        ``from_file`` is not an SDFormat file Drake can parse, or it does not match.
    """
    return RspmPrototype(
        params,
        time_step=time_step,
        payload=payload,
        meshcat=meshcat,
        loop_error_limit=loop_error_limit,
        loop_check_period=loop_check_period,
        from_file=from_file,
    )


# -- construction helpers --------------------------------------------------------------------
def _add_foot(plant, tree: RspmTree, mass, com, inertia):
    """The payload as its own body, welded to the MP (its body frame is the MP frame)."""
    i = inertia
    foot = plant.AddRigidBody(
        "foot",
        SpatialInertia.MakeFromCentralInertia(
            mass, com, RotationalInertia(i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])
        ),
    )
    plant.WeldFrames(tree.bodies["mp"].body_frame(), foot.body_frame(), RigidTransform())
    return foot


def _add_ball_constraints(plant, tree: RspmTree, description: TreeDescription) -> list[LoopPoint]:
    """Close limbs 2 and 3: the point BALL_CONSTRAINT_RADIUS · v_i on distal_i and the MP."""
    points = []
    for loop in description.loop_closures:
        body_a, body_b = tree.bodies[loop.body_a], tree.bodies[loop.body_b]
        plant.AddBallConstraint(body_a, loop.p_AP, body_b, loop.p_BQ)
        points.append(LoopPoint(int(body_a.index()), loop.p_AP, int(body_b.index()), loop.p_BQ))
    return points


def _load_tree(plant, path: Path, params: RobotParams, description: TreeDescription):
    """The tree parsed from the SDFormat file at ``path`` and checked: (RspmTree, loop points)."""
    instance, loops = add_checked_sdf(plant, path, description)
    bodies = {body.name: plant.GetBodyByName(body.name, instance) for body in description.bodies}
    joints = {name: plant.GetJointByName(name, instance) for name in JOINT_NAMES}
    home = description.home
    tree = RspmTree(params, bodies, joints, home.theta, home.beta, home.zeta)
    points = [
        LoopPoint(
            int(bodies[loop.body_a].index()), loop.p_AP, int(bodies[loop.body_b].index()), loop.p_BQ
        )
        for loop in loops
    ]
    return tree, points


_SHAPES = {"capsule": Capsule, "cylinder": Cylinder, "sphere": Sphere, "box": Box}


def _add_visuals(plant, tree: RspmTree, description: TreeDescription, foot) -> None:
    """Illustration geometry (``model/visuals.py``): link arcs, motors, base, MP disk, foot."""
    body_of = {WORLD: plant.world_body(), **tree.bodies}
    if foot is not None:
        body_of["foot"] = foot
    for shape in description.visuals:
        plant.RegisterVisualGeometry(
            body_of[shape.body],
            RigidTransform(RotationMatrix(shape.R_BG), shape.p_BG),
            _SHAPES[shape.kind](*shape.size),
            shape.name,
            np.asarray(shape.rgba),
        )
