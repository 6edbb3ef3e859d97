"""The one closed-loop builder: trajectory -> noise -> digital controller -> plant -> sensor.

In Drake's ``AddToBuilder`` style, each function adds systems to a caller's DiagramBuilder
and returns their handles (a :class:`ClosedLoop`); nothing here builds or runs a diagram
except ``build_diagram``:

- ``add_closed_loop(builder, plant=..., controller=..., trajectory=...)``: the loop of
  explicit parts (the animation, the prototype validation, the benchmarks);
- ``add_scenario_closed_loop(builder, scenario)``: the loop of a
  :class:`~rspm_drake.simulation.scenario.Scenario` (its plant kind, robot, controller
  model and gains, noise, disturbance and ankle);
- ``build_diagram(scenario)``: that loop with its loggers, built (``simulate()`` runs it).

The diagram::

    DesiredTrajectorySource ──desired──────────────────────────┐
                                                               v
    plant.state ─> MeasurementNoise (if any) ─> measured ─> controller ─tau─┐
        ^                                                                   v
        └─ plant (prototype | explicit | mujoco) <─ tau <─ Adder(controller, extra torques)
                 ^ joint_disturbance <─ JointDisturbance (if any) + extra terms
                 ^ platform_moment   <─ AnkleResistance (if an ankle) + extra terms

Extensions (callables ``(builder, loop) -> ExtensionPorts``) add systems and return torque,
disturbance or moment ports to sum into the plant inputs, and ports to log.

A scenario with an ``ankle`` section (Section 7, Table V) gets ``ankle_extension``: the foot
rides on the MP in the plant only, ``AnkleResistance`` (fed the plant's true state) drives
the plant's ``platform_moment`` with -F, and, for a controller whose ``compensation`` is
"lpm" or "rlpm", a ``ResistanceCompensator`` (fed the measured state and the controller's
torque, using the controller's model) adds its torque to the controller's. Logged: F
(``ankle_resistance``), the compensation torque (``compensation_tau``) and the controller's
own (``controller_tau``), and xi_e (``observer_xi``, RLPM); the joint-space terms are rebuilt
after the run (``rspm_drake.simulation.ankle_terms``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import Adder, LogVectorOutput, Saturation

from rspm_drake.errors import ScenarioError
from rspm_drake.model.params import RobotParams, with_payload
from rspm_drake.model.signals import noise_amplitudes
from rspm_drake.simulation.scenario import PLANT_KINDS, Scenario
from rspm_drake.systems.ankle import AnkleResistance, InteractionObserver, ResistanceCompensator
from rspm_drake.systems.controllers import DigitalController
from rspm_drake.systems.explicit_plant import ExplicitRspmPlant
from rspm_drake.systems.faults import FaultInjector
from rspm_drake.systems.plant import RspmPlant
from rspm_drake.systems.signals import (
    DesiredTrajectorySource,
    JointDisturbance,
    MeasurementNoise,
    ProtocolPlayer,
)
from rspm_drake.systems.supervisor import MotorBrakes, Supervisor

# A scenario run logs these (when present) and every port its extensions ask for.
SCENARIO_LOGS = (
    "state", "tau", "joint_disturbance", "internal_state", "commanded_tau", "supervised_tau",
    "motors_on",
)  # fmt: skip


@dataclass
class ExtensionPorts:
    """What an extension returns: output ports to sum into the plant's inputs, and to log."""

    torque: list[OutputPort] = field(default_factory=list)  # added to the controller's tau
    joint_disturbance: list[OutputPort] = field(default_factory=list)
    platform_moment: list[OutputPort] = field(default_factory=list)
    logs: dict[str, OutputPort] = field(default_factory=dict)  # name -> port (logged)


Extension = Callable[[DiagramBuilder, "ClosedLoop"], ExtensionPorts | None]


@dataclass
class ClosedLoop:
    """The systems and ports of one closed loop added to a DiagramBuilder.

    ``motor_torque`` is the plant's tau (the controller's plus the extensions' torques,
    through the supervisor and the motors' torque limit when the scenario has them),
    ``joint_disturbance`` and ``platform_moment`` the summed terms into the plant (None when
    nothing drives them). ``scenario``, ``robot`` (the plant's nominal description) and
    ``model`` (the controller's) are set for a scenario's loop. ``loggers`` holds the
    VectorLogSinks of ``add_loggers`` by name.
    """

    plant: RspmPlant  # ExplicitRspmPlant, RspmPrototype or MujocoRspmPlant
    controller: LeafSystem  # DigitalController or any system with state in, tau out
    measured_state: OutputPort  # what the controller sees (with noise, if any)
    trajectory_source: DesiredTrajectorySource | ProtocolPlayer | None = None
    noise: MeasurementNoise | None = None
    disturbance: JointDisturbance | None = None
    scenario: Scenario | None = None
    robot: RobotParams | None = None
    model: RobotParams | None = None
    ankle: AnkleResistance | None = None
    compensator: ResistanceCompensator | None = None
    supervisor: Supervisor | None = None
    faults: FaultInjector | None = None
    commanded_torque: OutputPort | None = None  # before the supervisor (None without one)
    supervised_torque: OutputPort | None = None  # the supervisor's output (None without one)
    motor_torque: OutputPort | None = None
    joint_disturbance: OutputPort | None = None
    platform_moment: OutputPort | None = None
    extension_logs: dict[str, OutputPort] = field(default_factory=dict)
    loggers: dict = field(default_factory=dict)  # name -> VectorLogSink

    def loggable_ports(self) -> dict[str, OutputPort]:
        """Every output port ``add_loggers`` can log, by name.

        ``state`` (the plant's true x, xdot), ``actuated_state`` (Theta, Thetadot), ``tau``
        (the motor torque), ``loop_error`` (a plant that has it: prototype and MuJoCo),
        ``joint_disturbance`` and ``internal_state`` (the law's state) when present, and the
        extensions' logs.
        """
        plant = self.plant
        ports = {
            "state": plant.get_state_output_port(),
            "actuated_state": plant.get_actuated_state_output_port(),
            "tau": self.motor_torque,
        }
        optional = {
            "loop_error": (
                plant.get_loop_error_output_port() if plant.has_loop_error_output_port() else None
            ),
            "joint_disturbance": self.joint_disturbance,
            "internal_state": _optional_port(self.controller, "get_internal_state_output_port"),
            "commanded_tau": self.commanded_torque,
            "supervised_tau": self.supervised_torque,
            "desired": (
                self.trajectory_source.get_desired_output_port()
                if isinstance(self.trajectory_source, ProtocolPlayer)
                else None
            ),
            "motors_on": (
                None if self.supervisor is None else self.supervisor.get_motors_on_output_port()
            ),
        }
        ports.update({name: port for name, port in optional.items() if port is not None})
        ports.update(self.extension_logs)
        return ports

    def add_loggers(
        self, builder: DiagramBuilder, period_s: float, names: Sequence[str] | None = None
    ) -> dict:
        """Log ``names`` (default: a scenario run's logs) every ``period_s``; returns the sinks.

        Raises ValueError for a name that is not in ``loggable_ports()``.

        A scenario run logs ``state``, ``tau``, ``joint_disturbance`` and ``internal_state``
        when present, and every extension log. Neither the desired nor the measured signal
        is logged: the first is analytic and the second is the logged state plus each tick's
        noise sample, both rebuilt after the run (the controllers evaluate them
        SAMPLE_LEAD_S before the loggers, so logging them would cost a second evaluation
        per tick).

        Parameters
        ----------
        builder : DiagramBuilder
            The builder the loop was added to (not yet built).
        period_s : float
            The loggers' publish period, s (a scenario run's: the control period).
        names : sequence of str, optional
            Names of ``loggable_ports()``; None: a scenario run's logs.

        Returns
        -------
        dict
            ``loggers``: every VectorLogSink of the loop by name (these and earlier ones).
        """
        ports = self.loggable_ports()
        if names is None:
            names = [name for name in SCENARIO_LOGS if name in ports]
            names += list(self.extension_logs)
        unknown = [name for name in names if name not in ports]
        if unknown:
            raise ValueError(f"no port named {unknown} to log; expected some of {list(ports)}")
        for name in names:
            self.loggers[name] = LogVectorOutput(ports[name], builder, period_s)
        return self.loggers

    def set_initial_state(self, root_context, x, xdot) -> None:
        """Start the plant at (x, xdot) (rad, rad/s) in the diagram's context.

        Parameters
        ----------
        root_context : Context
            The built diagram's (root) context, e.g. the simulator's.
        x, xdot : (3,) array
            The initial orientation (rad) and Euler-angle rates (rad/s); the plant
            assembles its mechanism there (``RspmPlant.set_initial_state``).
        """
        self.plant.set_initial_state(self.plant.GetMyMutableContextFromRoot(root_context), x, xdot)

    def plant_state(self, root_context):
        """The plant's (x, xdot) in the diagram's context (its ``state`` output)."""
        return self.plant.get_state_output_port().Eval(
            self.plant.GetMyContextFromRoot(root_context)
        )


def _optional_port(system, getter: str) -> OutputPort | None:
    method = getattr(system, getter, None)
    return None if method is None else method()


def make_plant(
    kind: str,
    robot: RobotParams,
    *,
    time_step_s: float = 5e-4,
    payload=None,
    meshcat=None,
    mujoco_integrator: str = "rk4",
) -> RspmPlant:
    """The plant of a closed loop: the Drake prototype, the explicit model or MuJoCo.

    Parameters
    ----------
    kind : "prototype", "explicit" or "mujoco"
    robot : RobotParams
        The plant's description (nominal).
    time_step_s : float
        The prototype's SAP step or the MuJoCo plant's step (s); the explicit plant ignores
        it.
    payload : (mass, com, inertia), optional
        A foot on the MP: a welded body of the prototype and of the MuJoCo model, or merged
        into the MP body of the explicit model (``with_payload``).
    meshcat : pydrake.geometry.Meshcat, optional
        Draws the prototype there (the other plants draw nothing).
    mujoco_integrator : str
        The MuJoCo plant's integrator (``scenario.MUJOCO_INTEGRATORS``).

    Raises
    ------
    ValueError
        Unknown ``kind``.
    ScenarioError
        ``kind`` is "mujoco" and the ``mujoco`` package is not installed (the message names
        the extra that installs it).
    """
    if kind == "explicit":
        return ExplicitRspmPlant(robot if payload is None else with_payload(robot, *payload))
    if kind == "mujoco":
        from rspm_drake.systems.mujoco_plant import MujocoRspmPlant  # imports mujoco itself

        try:
            return MujocoRspmPlant(
                robot, time_step=time_step_s, payload=payload, integrator=mujoco_integrator
            )
        except ImportError as e:
            raise ScenarioError(f"plant = 'mujoco': {e}") from e
    if kind != "prototype":
        raise ValueError(f"plant = {kind!r} is not valid; expected one of {list(PLANT_KINDS)}")
    from rspm_drake.systems.prototype import (
        make_prototype,  # imported here: Drake MBP build is heavy
    )

    return make_prototype(robot, time_step=time_step_s, payload=payload, meshcat=meshcat)


def foot_payload(scenario: Scenario):
    """The foot riding on the MP (mass, com, inertia) with an ankle section, else None (a
    massless foot is no foot)."""
    if scenario.ankle is None:
        return None
    payload = scenario.ankle.ankle_params().foot_payload
    return None if payload[0] == 0.0 else payload


def scenario_plant(scenario: Scenario, robot: RobotParams, meshcat=None) -> RspmPlant:
    """``make_plant`` of the scenario's plant section; with an ankle, the foot rides on the MP.

    Parameters
    ----------
    scenario : Scenario
        Its plant section (kind, time step, MuJoCo integrator) and ankle (the foot) are read.
    robot : RobotParams
        The plant's description (the scenario's nominal robot).
    meshcat : pydrake.geometry.Meshcat, optional
        Draws the prototype there.
    """
    payload = foot_payload(scenario)
    return make_plant(
        scenario.plant.kind,
        robot,
        time_step_s=scenario.plant.time_step_s,
        payload=payload,
        meshcat=meshcat,
        mujoco_integrator=scenario.plant.mujoco_integrator,
    )


def add_closed_loop(
    builder: DiagramBuilder,
    *,
    plant: RspmPlant,
    controller: LeafSystem,
    trajectory=None,
    noise: MeasurementNoise | None = None,
    disturbance: JointDisturbance | None = None,
    extensions: Sequence[Extension] = (),
    scenario: Scenario | None = None,
    robot: RobotParams | None = None,
    model: RobotParams | None = None,
    supervisor: Supervisor | None = None,
    faults: FaultInjector | None = None,
) -> ClosedLoop:
    """Add plant, controller and their signals to ``builder``, wired; returns the handles.

    Parameters
    ----------
    builder : DiagramBuilder
    plant : RspmPlant
        An ExplicitRspmPlant, RspmPrototype or MujocoRspmPlant, not yet in a builder
        (``make_plant``). Wired by its interface: its ``tau``, ``joint_disturbance`` and
        ``platform_moment`` inputs (the last two only when something drives them), its
        ``state`` and ``actuated_state`` outputs.
    controller : LeafSystem
        A system with ``get_state_input_port()`` and ``get_tau_output_port()`` (and
        ``get_desired_input_port()`` when ``trajectory`` is given), not yet in a builder.
    trajectory : object with ``desired_vector(t)``, optional
        Feeds a ``DesiredTrajectorySource`` into the controller's ``desired`` input.
    noise : MeasurementNoise, optional
        Put between the plant's state and the controller's.
    disturbance : JointDisturbance, optional
        Drives the plant's ``joint_disturbance`` (with the extensions' terms).
    extensions : sequence of callables
        ``extension(builder, loop) -> ExtensionPorts``, called in order once the controller
        is wired and before the plant's inputs are summed.
    scenario, robot, model : optional
        Recorded on the handles for the extensions (the ankle's needs all three).
    supervisor : Supervisor, optional
        Put between the summed motor torque and the plant; it reads the measured state, the
        desired trajectory, the RLPM compensator's resistance estimate (if there is one; else
        the torque residual of an ``InteractionObserver``) and,
        with ``faults``, the motors' torque and the controller's deadline. The trajectory is
        then played by a ``ProtocolPlayer`` that the supervisor's ``stop`` freezes.
    faults : FaultInjector, optional
        Put on the measured state (after the noise), on the controller's torque and on the
        motors' torque (after the supervisor and the torque limit); its moment is added to
        the plant's ``platform_moment``.

    Returns
    -------
    ClosedLoop
        Without loggers (``ClosedLoop.add_loggers``).
    """
    builder.AddSystem(plant)
    source = None
    if trajectory is not None and supervisor is not None:
        deceleration = np.radians(supervisor.motion.thresholds.deceleration_deg_s2)
        source = ProtocolPlayer(trajectory, supervisor.shaper.period_s, deceleration)
        builder.AddSystem(source)
    elif trajectory is not None:
        source = builder.AddSystem(DesiredTrajectorySource(trajectory))
    builder.AddSystem(controller)
    measured = plant.get_state_output_port()
    if noise is not None:
        builder.AddSystem(noise)
        builder.Connect(plant.get_state_output_port(), noise.get_state_input_port())
        measured = noise.get_measured_state_output_port()
    controller_tau = controller.get_tau_output_port()
    if faults is not None:
        builder.AddSystem(faults)
        builder.Connect(measured, faults.get_measured_state_input_port())
        measured = faults.get_measured_state_output_port()
        builder.Connect(controller_tau, faults.get_controller_tau_input_port())
        controller_tau = faults.get_controller_tau_output_port()
    builder.Connect(measured, controller.get_state_input_port())
    if source is not None:
        builder.Connect(source.get_desired_output_port(), controller.get_desired_input_port())
    disturbance_ports = []
    if disturbance is not None:
        builder.AddSystem(disturbance)
        disturbance_ports.append(disturbance.get_joint_disturbance_output_port())
    loop = ClosedLoop(
        plant=plant,
        controller=controller,
        measured_state=measured,
        trajectory_source=source,
        noise=noise,
        disturbance=disturbance,
        scenario=scenario,
        robot=robot,
        model=model,
        supervisor=supervisor,
        faults=faults,
    )
    torque_ports, moment_ports = [controller_tau], []
    if faults is not None:
        moment_ports.append(faults.get_platform_moment_output_port())
    for extension in extensions:
        ports = extension(builder, loop) or ExtensionPorts()
        torque_ports += ports.torque
        disturbance_ports += ports.joint_disturbance
        moment_ports += ports.platform_moment
        loop.extension_logs.update(ports.logs)
    _connect_plant_inputs(builder, loop, torque_ports, disturbance_ports, moment_ports)
    return loop


def _connect_plant_inputs(builder, loop: ClosedLoop, torques, disturbances, moments) -> None:
    plant = loop.plant
    rlpm = loop.compensator is not None and loop.compensator.mode == "rlpm"
    loop.motor_torque = _summed(builder, torques, "motor_torque")
    if loop.supervisor is not None:
        supervisor = builder.AddSystem(loop.supervisor)
        builder.Connect(loop.motor_torque, supervisor.get_commanded_torque_input_port())
        builder.Connect(loop.measured_state, supervisor.get_measured_state_input_port())
        if loop.trajectory_source is None:
            raise ValueError("a supervisor needs the desired trajectory; pass trajectory=")
        source = loop.trajectory_source
        builder.Connect(source.get_desired_output_port(), supervisor.get_desired_input_port())
        builder.Connect(supervisor.get_stop_output_port(), source.get_stop_input_port())
        if rlpm:
            builder.Connect(
                loop.compensator.get_resistance_estimate_output_port(),
                supervisor.get_interaction_input_port(),
            )
        loop.commanded_torque = loop.motor_torque
        loop.motor_torque = loop.supervised_torque = supervisor.get_torque_output_port()
    limit = None if loop.scenario is None else loop.scenario.plant.motor_torque_limit_nm
    if limit is not None:  # the motors cannot give more, whatever they are told
        motors = builder.AddSystem(Saturation(np.full(3, -limit), np.full(3, limit)))
        motors.set_name("motor_torque_limit")
        builder.Connect(loop.motor_torque, motors.get_input_port())
        loop.motor_torque = motors.get_output_port()
    if loop.faults is not None:
        builder.Connect(loop.motor_torque, loop.faults.get_motor_command_input_port())
        loop.motor_torque = loop.faults.get_motor_torque_output_port()
        if loop.supervisor is not None:
            builder.Connect(
                loop.motor_torque, loop.supervisor.get_motor_torque_measured_input_port()
            )
            builder.Connect(
                loop.faults.get_deadline_met_output_port(),
                loop.supervisor.get_deadline_met_input_port(),
            )
    if loop.supervisor is not None and not rlpm:
        _add_interaction_observer(builder, loop)
    if loop.supervisor is not None:  # the fail-safe brakes, engaged as the supervisor says
        brakes = builder.AddSystem(MotorBrakes(loop.supervisor.shaper.period_s))
        builder.Connect(loop.motor_torque, brakes.get_torque_input_port())
        builder.Connect(loop.supervisor.get_brakes_output_port(), brakes.get_engaged_input_port())
        builder.Connect(
            plant.get_actuated_state_output_port(), brakes.get_actuated_state_input_port()
        )
        loop.motor_torque = brakes.get_torque_output_port()
    builder.Connect(loop.motor_torque, plant.get_tau_input_port())
    if disturbances:
        loop.joint_disturbance = _summed(builder, disturbances, "joint_disturbance_sum")
        builder.Connect(loop.joint_disturbance, plant.get_joint_disturbance_input_port())
    if moments:
        loop.platform_moment = _summed(builder, moments, "platform_moment_sum")
        builder.Connect(loop.platform_moment, plant.get_platform_moment_input_port())


def _add_interaction_observer(builder: DiagramBuilder, loop: ClosedLoop) -> None:
    """Without the RLPM's estimate, the supervisor's interaction check reads the torque
    residual: an ``InteractionObserver`` on the measured state and the motors' torque (after
    the limit and any motor fault: what the drives' current sensing reports), with the
    controller's model and the scenario's observer gain (the ankle's, else 50/s)."""
    scenario = loop.scenario
    gain = 50.0 if scenario is None or scenario.ankle is None else scenario.ankle.observer_gain
    model = loop.model if loop.model is not None else loop.robot
    if model is None:
        return  # a loop without a description of the robot: no residual to compute
    observer = builder.AddSystem(InteractionObserver(model, gain, loop.supervisor.shaper.period_s))
    observer.set_name("interaction_observer")
    builder.Connect(loop.measured_state, observer.get_state_input_port())
    builder.Connect(loop.motor_torque, observer.get_tau_applied_input_port())
    builder.Connect(
        observer.get_resistance_estimate_output_port(),
        loop.supervisor.get_interaction_input_port(),
    )
    loop.extension_logs["interaction_estimate"] = observer.get_resistance_estimate_output_port()


def _summed(builder: DiagramBuilder, ports: Sequence[OutputPort], name: str) -> OutputPort:
    if len(ports) == 1:
        return ports[0]
    adder = builder.AddSystem(Adder(len(ports), 3))
    adder.set_name(name)
    for i, port in enumerate(ports):
        builder.Connect(port, adder.get_input_port(i))
    return adder.get_output_port()


def add_scenario_closed_loop(
    builder: DiagramBuilder,
    scenario: Scenario,
    *,
    extensions: Sequence[Extension] = (),
    meshcat=None,
    fault=None,
) -> ClosedLoop:
    """Add the closed loop of ``scenario`` to ``builder`` (no loggers); returns the handles.

    The plant is the scenario's nominal robot (with the foot, if an ankle); the controller
    the scenario's law with its gains and period on ``scenario.controller_model``; noise
    and disturbance as the scenario says; an ankle section adds ``ankle_extension`` before
    ``extensions``. A protocol is checked first (``Scenario.check_protocol``). ``fault``
    (a ``model.faults.Fault``, optional) is injected by a ``FaultInjector``.

    Parameters
    ----------
    builder : DiagramBuilder
        Not yet built.
    scenario : Scenario
        The run.
    extensions : sequence of callables
        ``extension(builder, loop) -> ExtensionPorts``, after the ankle's
        (:func:`add_closed_loop`).
    meshcat : pydrake.geometry.Meshcat, optional
        Draws the prototype there.
    fault : Fault, optional
        Injected by a ``FaultInjector`` at the control period.

    Raises
    ------
    ProtocolError
        The scenario's protocol would leave the patient's ROM or exceed their speed or the
        robot's limits (``Scenario.check_protocol``).
    ScenarioError
        The plant cannot be built (:func:`make_plant`).
    """
    scenario.check_protocol()
    robot = scenario.robot()
    model = scenario.controller_model(robot)
    period = scenario.controller.period_s
    trajectory = scenario.desired_trajectory()
    plant = scenario_plant(scenario, robot, meshcat)
    controller = DigitalController(scenario.controller.kind, model, scenario.gains(), period)
    noise = None
    if scenario.noise.percent_of_peak > 0.0:
        amplitude = noise_amplitudes(trajectory, scenario.noise.percent_of_peak)
        noise = MeasurementNoise(amplitude, scenario.seed, period)
    disturbance = None
    if scenario.disturbance.enabled:
        disturbance = JointDisturbance(scenario.disturbance.build())
    if scenario.ankle is not None:
        extensions = (ankle_extension, *extensions)
    supervisor = None
    if scenario.supervisor.enabled:
        supervisor = Supervisor(
            scenario.supervisor.robot_limits(), period, patient=scenario.patient()
        )
    return add_closed_loop(
        builder,
        plant=plant,
        controller=controller,
        trajectory=trajectory,
        noise=noise,
        disturbance=disturbance,
        extensions=extensions,
        scenario=scenario,
        robot=robot,
        model=model,
        supervisor=supervisor,
        faults=None if fault is None else FaultInjector(fault, period),
    )


def ankle_extension(builder: DiagramBuilder, loop: ClosedLoop) -> ExtensionPorts:
    """The patient's ankle and the controller's compensation (Section 7; scenarios.md).

    ``AnkleResistance`` reads the plant's true state and drives ``platform_moment`` (-F);
    with compensation "lpm" or "rlpm" a ``ResistanceCompensator`` on the measured state and
    the controller's torque, with the controller's model, period and the scenario's K.
    """
    config = loop.scenario.ankle
    resistance = builder.AddSystem(AnkleResistance(config.ankle_params()))
    resistance.set_name("ankle_resistance")
    builder.Connect(loop.plant.get_state_output_port(), resistance.get_state_input_port())
    loop.ankle = resistance
    ports = ExtensionPorts(
        platform_moment=[resistance.get_platform_moment_output_port()],
        logs={"ankle_resistance": resistance.get_resistance_output_port()},
    )
    mode = loop.scenario.controller.compensation
    if mode == "none":
        return ports
    compensator = builder.AddSystem(
        ResistanceCompensator(
            loop.model,
            config.linear_predictive_model(),
            mode,
            config.observer_gain,
            loop.scenario.controller.period_s,
        )
    )
    compensator.set_name(f"compensator_{mode}")
    builder.Connect(loop.measured_state, compensator.get_state_input_port())
    builder.Connect(
        loop.controller.get_tau_output_port(), compensator.get_tau_controller_input_port()
    )
    loop.compensator = compensator
    ports.torque.append(compensator.get_tau_output_port())
    ports.logs["compensation_tau"] = compensator.get_tau_output_port()
    ports.logs["controller_tau"] = loop.controller.get_tau_output_port()
    if mode == "rlpm":
        ports.logs["observer_xi"] = compensator.get_xi_output_port()
    return ports


def build_diagram(
    scenario: Scenario,
    *,
    extensions: Sequence[Extension] = (),
    meshcat=None,
    fault=None,
    logs: Sequence[str] | None = None,
) -> tuple[object, ClosedLoop]:
    """The closed loop of ``scenario`` with a scenario run's loggers at the control period
    (``logs``: other names of ``ClosedLoop.loggable_ports``), ``fault`` injected (optional).

    Returns the built Diagram and the loop's handles (``loop.loggers`` by name:
    ``ClosedLoop.add_loggers``).

    Parameters
    ----------
    scenario : Scenario
        The run.
    extensions, meshcat, fault : optional
        As :func:`add_scenario_closed_loop`'s.
    logs : sequence of str, optional
        The names logged; None: a scenario run's logs.
    """
    builder = DiagramBuilder()
    loop = add_scenario_closed_loop(
        builder, scenario, extensions=extensions, meshcat=meshcat, fault=fault
    )
    loop.add_loggers(builder, scenario.controller.period_s, logs)
    diagram = builder.Build()
    diagram.set_name(f"rspm_{scenario.name}_{scenario.controller.name}")
    return diagram, loop


__all__ = [
    "ClosedLoop",
    "Extension",
    "ExtensionPorts",
    "add_closed_loop",
    "add_scenario_closed_loop",
    "ankle_extension",
    "build_diagram",
    "make_plant",
    "scenario_plant",
]
