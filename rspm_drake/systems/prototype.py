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

Constraints need a discrete plant with SAP (a continuous plant fails at simulation time).
The loop-closure error of SAP's regularized constraints is a few um at 1 ms steps and
shrinks with the square of the time step.
"""

from __future__ import annotations

import math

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

from rspm_drake.errors import ParameterError, SingularityError, WorkspaceError, positive_number
from rspm_drake.model import kinematics
from rspm_drake.model.dynamics import BODY_NAMES, body_poses
from rspm_drake.model.multibody import RspmTree, add_rspm_tree
from rspm_drake.model.params import BodyParams, RobotParams, with_payload
from rspm_drake.systems.sensors import LoopClosureMonitor, LoopPoint, PlatformChain, RspmSensor

BALL_CONSTRAINT_RADIUS = 0.2  # m, distance from O of the ball-constraint point on v_i
DEFAULT_TIME_STEP = 5e-4  # s (scenarios.md)
DEFAULT_LOOP_ERROR_LIMIT = 1e-3  # m
# How often the loop-closure watchdog looks (s). The gap drifts slowly; a check costs a
# Python call (~30 us), so checking every 0.5 ms step would cost ~20 % of a closed-loop run.
DEFAULT_LOOP_CHECK_PERIOD = 5e-3

# Visual geometry (no effect on the dynamics).
_LINK_RADIUS = 0.008  # m, capsule radius of the curved links
_ARC_SEGMENTS = 10
_LIMB_COLORS = (
    np.array([0.85, 0.33, 0.10, 1.0]),
    np.array([0.13, 0.55, 0.13, 1.0]),
    np.array([0.12, 0.38, 0.80, 1.0]),
)
_DISTAL_SHADE = 0.7
_BASE_COLOR = np.array([0.35, 0.35, 0.38, 1.0])
_PLATFORM_COLOR = np.array([0.80, 0.80, 0.82, 0.9])
_FOOT_COLOR = np.array([0.93, 0.76, 0.62, 0.9])


# -- layer 1: assembly and geometry helpers (numpy only) ----------------------------------
def check_time_step(time_step) -> float:
    """The plant's time step (s) as a float, else ParameterError naming the valid range."""
    try:
        value = float(time_step)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"time_step = {time_step!r} is not a number of seconds") from e
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(
            f"time_step = {time_step!r} s is not valid; expected a finite value > 0 "
            "(the SAP solver needs a discrete plant)"
        )
    if value > 0.01:
        raise ParameterError(
            f"time_step = {value:g} s is too coarse for the closed chains; expected <= 0.01 s"
        )
    return value


def assemble_home(params: RobotParams) -> kinematics.KinematicState:
    """The kinematic state at home (x = 0), or WorkspaceError if it cannot be assembled."""
    try:
        return kinematics.kinematic_state(params, np.zeros(3), np.zeros(3))
    except (WorkspaceError, SingularityError) as e:
        raise WorkspaceError(
            "the robot description cannot be assembled at the home pose x = 0 "
            f"(alpha1 = {math.degrees(params.alpha1):.3f}°, alpha2 = "
            f"{math.degrees(params.alpha2):.3f}°, gamma = {math.degrees(params.gamma):.3f}°, "
            f"eta = {np.degrees(params.eta).round(3).tolist()}°): {e}"
        ) from e


def link_arc_radius(com_radius: float, arc_angle: float) -> float:
    """Radius R of a thin circular link of angle alpha whose com lies at ``com_radius``.

    A thin arc has its centre of mass at k R from the centre, k = sin(alpha/2) / (alpha/2)
    (rspm-model.md §3: R = 0.287 m proximal, 0.210 m distal for the paper's robot).
    """
    k = math.sin(arc_angle / 2.0) / (arc_angle / 2.0)
    return com_radius / k


def great_circle_points(a, b, radius: float, count: int) -> np.ndarray:
    """``count`` points (count, 3) on the great-circle arc from unit(a) to unit(b), at radius."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    angle = math.acos(float(np.clip(a @ b, -1.0, 1.0)))
    s = np.linspace(0.0, 1.0, count)[:, None]
    if angle < 1e-9:
        return radius * np.repeat(a[None], count, axis=0)
    return radius * (np.sin((1 - s) * angle) * a + np.sin(s * angle) * b) / math.sin(angle)


def equivalent_box_size(mass: float, inertia) -> tuple[np.ndarray, np.ndarray]:
    """Edge lengths (3,) and axes (columns of a rotation) of the solid box of equal inertia."""
    moments, axes = np.linalg.eigh(np.asarray(inertia, dtype=float))
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    squares = 6.0 / mass * (moments.sum() - 2.0 * moments)  # a_k² = 6 (I_sum - 2 I_k) / m
    return np.sqrt(np.maximum(squares, 1e-8)), axes


# -- layer 2: the platform-moment input ------------------------------------------------------------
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
class RspmPrototype(Diagram):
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

    The ports mean what they mean on ``ExplicitRspmPlant``: ``tau`` motor torques (N·m; the
    plant's actuation port), ``joint_disturbance`` added to tau (the model instance's
    actuation port, which the plant sums with the first), ``platform_moment`` the
    world-frame moment on the MP about O (unconnected inputs are zero); ``state`` = (x, xdot)
    of the MP, ``actuated_state`` = (Theta, Thetadot), ``loop_error`` the largest
    ball-constraint gap (m), ``plant_state`` the MultibodyPlant's (q, v).

    Use ``make_prototype`` to build one. Attributes: ``plant`` (the MultibodyPlant),
    ``scene_graph``, ``tree`` (RspmTree handles), ``params`` (the robot description it was
    built from), ``payload``, ``rigid_body_params`` (params with the payload merged into the
    MP: the explicit model of the same rigid bodies), ``time_step``, ``loop_error_limit``,
    ``loop_points``.
    """

    def __init__(
        self,
        params: RobotParams,
        time_step: float = DEFAULT_TIME_STEP,
        payload=None,
        meshcat=None,
        loop_error_limit: float = DEFAULT_LOOP_ERROR_LIMIT,
        loop_check_period: float | None = None,
    ):
        super().__init__()
        self.time_step = check_time_step(time_step)
        self.loop_error_limit = positive_number("loop_error_limit", loop_error_limit, "m")
        check_period = (
            max(self.time_step, DEFAULT_LOOP_CHECK_PERIOD)
            if loop_check_period is None
            else positive_number("loop_check_period", loop_check_period, "s")
        )
        self.params = params
        self.payload = _check_payload(payload)
        self.rigid_body_params = (
            params if self.payload is None else with_payload(params, *self.payload)
        )
        self.home = assemble_home(params)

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
        tree = add_rspm_tree(plant, params)
        foot = None
        if self.payload is not None:
            foot = _add_foot(plant, tree, *self.payload)
        loop_points = _add_ball_constraints(plant, tree, params, self.home)
        actuators = [
            plant.AddJointActuator(f"motor_{i + 1}", tree.joints[f"actuated_{i + 1}"])
            for i in range(3)
        ]
        _add_visuals(plant, tree, params, self.home, foot, self.payload)
        plant.Finalize()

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
        chain_joints = [tree.joints[name] for name in ("actuated_1", "passive_1", "platform_1")]
        actuated_joints = [tree.joints[f"actuated_{i + 1}"] for i in range(3)]
        sensor = builder.AddSystem(
            RspmSensor(
                plant,
                PlatformChain([joint.revolute_axis() for joint in chain_joints]),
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

    # -- ports --------------------------------------------------------------------------------
    def get_tau_input_port(self):
        return self.GetInputPort("tau")

    def get_joint_disturbance_input_port(self):
        return self.GetInputPort("joint_disturbance")

    def get_platform_moment_input_port(self):
        return self.GetInputPort("platform_moment")

    def get_state_output_port(self):
        return self.GetOutputPort("state")

    def get_actuated_state_output_port(self):
        return self.GetOutputPort("actuated_state")

    def get_loop_error_output_port(self):
        return self.GetOutputPort("loop_error")

    def get_plant_state_output_port(self):
        return self.GetOutputPort("plant_state")

    # -- state ----------------------------------------------------------------------------------
    def assembled_state(self, x, xdot=None, box_deg: float = kinematics.DEFAULT_BOX_DEG):
        """Plant (q, v) of the assembled mechanism at (x, xdot), from the analytic kinematics.

        q are the seven joint angles of the tree (Theta, beta, zeta_1 minus their home
        values), v = S xdot with S = dq/dx (the natural orthogonal complement), so the
        constraints hold exactly: no transient at the start.

        Raises
        ------
        ValueError
            NaN/inf or a wrong shape.
        WorkspaceError
            x is unreachable or outside the operating box of ``box_deg`` degrees.
        SingularityError
            x is at a serial or parallel singularity.
        """
        x = kinematics.as_vector3(x, "x")
        xdot = np.zeros(3) if xdot is None else kinematics.as_vector3(xdot, "xdot")
        kinematics.check_operating_pose(self.params, x, box_deg=box_deg)
        state = kinematics.kinematic_state(self.params, x, xdot)
        s, _ = self.tree.velocity_map(self.plant, state)
        return self.tree.positions(self.plant, state), s @ xdot

    def set_initial_state(self, context, x, xdot) -> None:
        """Assemble the mechanism at (x, xdot) in this diagram's (sub)context.

        ``context`` is the prototype's own context (e.g. ``prototype.GetMyMutableContextFrom
        Root(root)``), as for ``ExplicitRspmPlant.set_initial_state``. See ``assembled_state``
        for what is set and what is raised.
        """
        q, v = self.assembled_state(x, xdot)
        plant_context = self.GetMutableSubsystemContext(self.plant, context)
        self.plant.SetPositions(plant_context, q)
        self.plant.SetVelocities(plant_context, v)

    def set_initial_actuated_state(self, context, theta, theta_dot=None) -> None:
        """Assemble the mechanism from the actuated angles Theta (rad) and rates (rad/s).

        x = forward_kinematics(Theta), xdot = J_sigma(x)^-1 Thetadot (Eq. (11)), then as
        ``set_initial_state``. Raises ConvergenceError when Theta admits no assembly in the
        working mode, and what ``assembled_state`` raises.
        """
        theta = kinematics.as_vector3(theta, "theta")
        theta_dot = (
            np.zeros(3) if theta_dot is None else kinematics.as_vector3(theta_dot, "theta_dot")
        )
        x = kinematics.forward_kinematics(self.params, theta)
        xdot = np.linalg.solve(kinematics.jacobian_sigma(self.params, x), theta_dot)
        self.set_initial_state(context, x, xdot)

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

    Raises
    ------
    ParameterError
        Non-positive or non-finite time step, limit or payload data.
    WorkspaceError
        The description cannot be assembled at the home pose.
    """
    return RspmPrototype(
        params,
        time_step=time_step,
        payload=payload,
        meshcat=meshcat,
        loop_error_limit=loop_error_limit,
        loop_check_period=loop_check_period,
    )


# -- construction helpers --------------------------------------------------------------------
def _check_payload(payload):
    if payload is None:
        return None
    try:
        mass, com, inertia = payload
    except (TypeError, ValueError) as e:
        raise ParameterError(
            f"payload = {payload!r} is not a (mass, com_in_MP_frame, inertia) triple"
        ) from e
    com = np.asarray(com, dtype=float)
    inertia = np.asarray(inertia, dtype=float)
    if com.shape != (3,) or not np.all(np.isfinite(com)):
        raise ParameterError(f"payload com = {com.tolist()} is not a finite 3-vector (m)")
    if mass == 0.0:  # a massless payload (e.g. an ankle model without a foot) is no payload
        return None
    BodyParams(float(mass), inertia).validate("payload")
    return float(mass), com, inertia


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


def _home_rotations(params: RobotParams) -> dict[str, np.ndarray]:
    rotations, _ = body_poses(params, np.zeros(3))
    return dict(zip(BODY_NAMES, rotations, strict=True))


def _add_ball_constraints(plant, tree: RspmTree, params, home) -> list[LoopPoint]:
    """Close limbs 2 and 3: the point BALL_CONSTRAINT_RADIUS · v_i on distal_i and the MP."""
    rotations = _home_rotations(params)
    points = []
    for i in (1, 2):
        p_W = BALL_CONSTRAINT_RADIUS * home.v[i]
        distal = tree.bodies[f"distal_{i + 1}"]
        mp = tree.bodies["mp"]
        p_AP = rotations[f"distal_{i + 1}"].T @ p_W
        p_BQ = rotations["mp"].T @ p_W
        plant.AddBallConstraint(distal, p_AP, mp, p_BQ)
        points.append(LoopPoint(int(distal.index()), p_AP, int(mp.index()), p_BQ))
    return points


def _segment_pose(p0, p1) -> tuple[RigidTransform, float]:
    d = np.asarray(p1) - np.asarray(p0)
    length = float(np.linalg.norm(d))
    return RigidTransform(RotationMatrix.MakeFromOneVector(d, 2), 0.5 * (p0 + p1)), length


def _add_polyline(plant, body, R_WB, points_W, radius, color, name):
    """Capsules along a polyline given in world coordinates at home."""
    points_B = np.asarray(points_W) @ R_WB  # rows: R_WB^T p
    for k in range(len(points_B) - 1):
        X_BG, length = _segment_pose(points_B[k], points_B[k + 1])
        plant.RegisterVisualGeometry(body, X_BG, Capsule(radius, length), f"{name}_{k}", color)


def _add_visuals(plant, tree: RspmTree, params, home, foot, payload) -> None:
    """Illustration geometry: links as capsule chains on their arcs, MP disk, base, foot."""
    rotations = _home_rotations(params)
    r_p = link_arc_radius(params.proximal_com_radius, params.alpha1)
    r_d = link_arc_radius(params.distal_com_radius, params.alpha2)
    world = plant.world_body()
    n = _ARC_SEGMENTS + 1
    motor_tops = []
    for i in range(3):
        u, w, v = home.u[i], home.w[i], home.v[i]
        color = _LIMB_COLORS[i]
        shade = color * np.array([_DISTAL_SHADE] * 3 + [1.0])
        proximal, distal = tree.bodies[f"proximal_{i + 1}"], tree.bodies[f"distal_{i + 1}"]
        # The proximal arc, and the pin along w_i down to the distal arc's radius.
        _add_polyline(
            plant,
            proximal,
            rotations[f"proximal_{i + 1}"],
            np.vstack([great_circle_points(u, w, r_p, n), [r_d * w]]),
            _LINK_RADIUS,
            color,
            f"proximal_{i + 1}_arc",
        )
        _add_polyline(
            plant,
            distal,
            rotations[f"distal_{i + 1}"],
            great_circle_points(w, v, r_d, n),
            _LINK_RADIUS,
            shade,
            f"distal_{i + 1}_arc",
        )
        # The motor on the base, along u_i outside the proximal arc.
        X_WG, length = _segment_pose(1.02 * r_p * u, 1.22 * r_p * u)
        plant.RegisterVisualGeometry(
            world, X_WG, Cylinder(0.022, length), f"motor_{i + 1}", _BASE_COLOR
        )
        motor_tops.append(1.22 * r_p * u)
    for i in range(3):
        X_WG, length = _segment_pose(motor_tops[i], motor_tops[(i + 1) % 3])
        plant.RegisterVisualGeometry(
            world, X_WG, Capsule(0.012, length), f"base_{i + 1}", _BASE_COLOR
        )
    plant.RegisterVisualGeometry(world, RigidTransform(), Sphere(0.006), "centre", _BASE_COLOR)
    # The MP: a disk through the distal arcs' ends r_d v_i0 (MP frame = world at home).
    mp = tree.bodies["mp"]
    v0 = home.v
    centre = r_d * v0.mean(axis=0)
    disk_radius = float(np.linalg.norm(r_d * v0[0] - centre))
    plant.RegisterVisualGeometry(
        mp, RigidTransform(centre), Cylinder(disk_radius, 0.008), "platform", _PLATFORM_COLOR
    )
    plant.RegisterVisualGeometry(
        mp,
        RigidTransform(np.asarray(params.platform_com)),
        Sphere(0.012),
        "platform_com",
        _PLATFORM_COLOR,
    )
    if foot is not None:
        mass, com, inertia = payload
        size, axes = equivalent_box_size(mass, inertia)
        plant.RegisterVisualGeometry(
            foot, RigidTransform(RotationMatrix(axes), com), Box(*size), "foot", _FOOT_COLOR
        )
