"""Build and run one tracking scenario: trajectory -> controller -> plant -> sensor (+ noise).

``simulate(scenario)`` builds the closed loop of a
:class:`~rspm_drake.simulation.scenario.Scenario`, runs it and returns a :class:`RunResult`
(logs, Table IV metrics, stability verdict); ``save_run`` writes it to a run folder; ``main``
is the command line (``rspm run SCENARIO.yaml --out DIR``).

The diagram::

    DesiredTrajectorySource ──desired──────────────────────────┐
                                                               v
    plant.state ─> MeasurementNoise (if any) ─> measured ─> DigitalController ─tau─┐
        ^                                                                          v
        └───── plant (prototype | explicit) <─ tau <─ Adder(controller, extra torques)
                 ^ joint_disturbance <─ JointDisturbance (if enabled) + extra terms
                 ^ platform_moment   <─ AnkleResistance (if an ankle) + extra terms

Extensions (callables ``(builder, handles) -> ExtensionPorts``) add systems and return
torque, disturbance or moment ports to sum into the plant inputs, and ports to log.

A scenario with an ``ankle`` section (Section 7, Table V) gets the ankle extension
(``ankle_extension``): the foot rides on the MP in the plant only, ``AnkleResistance`` (fed the
plant's true state) drives the plant's ``platform_moment`` with -F, and, for a controller
whose ``compensation`` is "lpm" or "rlpm", a ``ResistanceCompensator`` (fed the measured state
and the controller's torque, using the controller's model) adds its torque to the
controller's. Logged: F (``ankle_resistance``), the compensation torque
(``compensation_tau``) and the controller's own (``controller_tau``), xi_e (``observer_xi``,
RLPM), and after the run tau_r = J_a^-T F (``ankle_tau_r``, the plant's J_a at the true
state) and, with an LPM, tau_rl = J_a^-T (F_rl, 0, 0) (``lpm_tau``, the controller's model
at the measured state, as applied), tau_e = tau_rl - tau_r (``ankle_tau_e``) and what the
observer's estimate converges to (``observer_target``).

A run that leaves the operating box, exceeds the error limit, meets a singularity, loses
loop closure or produces non-finite values ends with ``verdict.stable = False`` and the
time, never with an exception.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import Adder, LogVectorOutput

from rspm_drake.errors import ScenarioError, SimulationError
from rspm_drake.io import staged_directory
from rspm_drake.model import kinematics
from rspm_drake.model.dynamics import jacobian_sigma_batch, task_space_dynamics_batch
from rspm_drake.model.params import RobotParams, with_payload
from rspm_drake.model.signals import noise_amplitudes
from rspm_drake.simulation.metrics import (
    StabilityVerdict,
    TrackingMetrics,
    first_violation,
    tracking_metrics,
)
from rspm_drake.simulation.scenario import Scenario, as_scenario, load_scenario_file
from rspm_drake.systems.ankle import AnkleResistance, ResistanceCompensator
from rspm_drake.systems.controllers import DigitalController
from rspm_drake.systems.explicit_plant import ExplicitRspmPlant
from rspm_drake.systems.signals import DesiredTrajectorySource, JointDisturbance, MeasurementNoise

CHUNK_S = 0.02  # the run is advanced (and checked, and the progress bar moved) in chunks
PROGRESS_MIN_DURATION_S = 2.0  # shorter runs never show a progress bar
MIN_EXPLICIT_STEP_S = 1e-7  # the explicit plant's integrator stops below this step


# -- diagram ----------------------------------------------------------------------------------
@dataclass
class ExtensionPorts:
    """What an extension returns: output ports to sum into the plant's inputs, and to log."""

    torque: list[OutputPort] = field(default_factory=list)  # added to the controller's tau
    joint_disturbance: list[OutputPort] = field(default_factory=list)
    platform_moment: list[OutputPort] = field(default_factory=list)
    logs: dict[str, OutputPort] = field(default_factory=dict)  # name -> port (logged)


Extension = Callable[[DiagramBuilder, "DiagramHandles"], ExtensionPorts | None]


@dataclass
class DiagramHandles:
    """The systems of a built closed loop, for extensions and for reading results."""

    scenario: Scenario
    robot: RobotParams  # the plant's (nominal) description
    model: RobotParams  # the controller's (possibly perturbed) model
    plant: object  # ExplicitRspmPlant or RspmPrototype
    controller: DigitalController
    trajectory: DesiredTrajectorySource
    measured_state: OutputPort  # what the controller sees (with noise, if any)
    noise: MeasurementNoise | None = None
    disturbance: JointDisturbance | None = None
    loggers: dict = field(default_factory=dict)  # name -> VectorLogSink
    ankle: AnkleResistance | None = None
    compensator: ResistanceCompensator | None = None


def make_plant(scenario: Scenario, robot: RobotParams, meshcat=None):
    """The scenario's plant: the Drake prototype or the explicit model (nominal robot).

    With an ankle the foot rides on the MP: a welded body of the prototype, or merged into
    the MP body of the explicit model (``with_payload``).
    """
    payload = None
    if scenario.ankle is not None:
        payload = scenario.ankle.ankle_params().foot_payload
        if payload[0] == 0.0:  # a massless foot is no foot
            payload = None
    if scenario.plant.kind == "explicit":
        return ExplicitRspmPlant(robot if payload is None else with_payload(robot, *payload))
    from rspm_drake.systems.prototype import (
        make_prototype,  # imported here: Drake MBP build is heavy
    )

    return make_prototype(
        robot, time_step=scenario.plant.time_step_s, payload=payload, meshcat=meshcat
    )


def ankle_extension(builder: DiagramBuilder, handles: DiagramHandles) -> ExtensionPorts:
    """The patient's ankle and the controller's compensation (Section 7; scenarios.md).

    ``AnkleResistance`` reads the plant's true state and drives ``platform_moment`` (-F);
    with compensation "lpm" or "rlpm" a ``ResistanceCompensator`` on the measured state and
    the controller's torque, with the controller's model, period and the scenario's K.
    """
    config = handles.scenario.ankle
    resistance = builder.AddSystem(AnkleResistance(config.ankle_params()))
    resistance.set_name("ankle_resistance")
    builder.Connect(handles.plant.get_state_output_port(), resistance.get_state_input_port())
    handles.ankle = resistance
    ports = ExtensionPorts(
        platform_moment=[resistance.get_platform_moment_output_port()],
        logs={"ankle_resistance": resistance.get_resistance_output_port()},
    )
    mode = handles.scenario.controller.compensation
    if mode == "none":
        return ports
    compensator = builder.AddSystem(
        ResistanceCompensator(
            handles.model,
            config.linear_predictive_model(),
            mode,
            config.observer_gain,
            handles.scenario.controller.period_s,
        )
    )
    compensator.set_name(f"compensator_{mode}")
    builder.Connect(handles.measured_state, compensator.get_state_input_port())
    builder.Connect(
        handles.controller.get_tau_output_port(), compensator.get_tau_controller_input_port()
    )
    handles.compensator = compensator
    ports.torque.append(compensator.get_tau_output_port())
    ports.logs["compensation_tau"] = compensator.get_tau_output_port()
    ports.logs["controller_tau"] = handles.controller.get_tau_output_port()
    if mode == "rlpm":
        ports.logs["observer_xi"] = compensator.get_xi_output_port()
    return ports


def _summed(builder: DiagramBuilder, ports: Sequence[OutputPort], name: str) -> OutputPort:
    if len(ports) == 1:
        return ports[0]
    adder = builder.AddSystem(Adder(len(ports), 3))
    adder.set_name(name)
    for i, port in enumerate(ports):
        builder.Connect(port, adder.get_input_port(i))
    return adder.get_output_port()


def build_diagram(
    scenario: Scenario, *, extensions: Sequence[Extension] = (), meshcat=None
) -> tuple[object, DiagramHandles]:
    """The closed loop of ``scenario`` with loggers at the control period.

    Logged (names of ``handles.loggers``): ``state`` (the plant's true x, xdot), ``desired``,
    ``tau`` (the motor torque: controller + extension torques), ``joint_disturbance`` and
    ``internal_state`` (the law's state) when present, and every port an extension asks to
    log. (``RunResult.signals["measured"]`` is rebuilt from the state and the noise sequence.)
    """
    robot = scenario.robot()
    model = scenario.controller_model(robot)
    period = scenario.controller.period_s
    builder = DiagramBuilder()
    plant = builder.AddSystem(make_plant(scenario, robot, meshcat))
    trajectory = scenario.desired_trajectory()
    source = builder.AddSystem(DesiredTrajectorySource(trajectory))
    controller = builder.AddSystem(
        DigitalController(scenario.controller.kind, model, scenario.gains(), period)
    )

    measured = plant.get_state_output_port()
    noise = None
    if scenario.noise.percent_of_peak > 0.0:
        amplitude = noise_amplitudes(trajectory, scenario.noise.percent_of_peak)
        noise = builder.AddSystem(MeasurementNoise(amplitude, scenario.seed, period))
        builder.Connect(plant.get_state_output_port(), noise.get_state_input_port())
        measured = noise.get_measured_state_output_port()
    builder.Connect(measured, controller.get_state_input_port())
    builder.Connect(source.get_desired_output_port(), controller.get_desired_input_port())

    disturbance = None
    disturbance_ports = []
    if scenario.disturbance.enabled:
        disturbance = builder.AddSystem(JointDisturbance(scenario.disturbance.build()))
        disturbance_ports.append(disturbance.get_joint_disturbance_output_port())

    handles = DiagramHandles(
        scenario=scenario,
        robot=robot,
        model=model,
        plant=plant,
        controller=controller,
        trajectory=source,
        measured_state=measured,
        noise=noise,
        disturbance=disturbance,
    )
    torque_ports = [controller.get_tau_output_port()]
    moment_ports, extra_logs = [], {}
    if scenario.ankle is not None:
        extensions = (ankle_extension, *extensions)
    for extension in extensions:
        ports = extension(builder, handles) or ExtensionPorts()
        torque_ports += ports.torque
        disturbance_ports += ports.joint_disturbance
        moment_ports += ports.platform_moment
        extra_logs.update(ports.logs)

    tau = _summed(builder, torque_ports, "motor_torque")
    builder.Connect(tau, plant.get_tau_input_port())
    if disturbance_ports:
        d = _summed(builder, disturbance_ports, "joint_disturbance_sum")
        builder.Connect(d, plant.get_joint_disturbance_input_port())
    if moment_ports:
        m = _summed(builder, moment_ports, "platform_moment_sum")
        builder.Connect(m, plant.get_platform_moment_input_port())

    logs = {"state": plant.get_state_output_port(), "tau": tau}
    # Neither the desired nor the measured signal is logged: the first is analytic and the
    # second is the logged state plus each tick's noise sample, both rebuilt after the run
    # (the controllers evaluate them SAMPLE_LEAD_S before the loggers, so logging them would
    # cost a second evaluation per tick).
    if disturbance_ports:
        logs["joint_disturbance"] = d
    if controller.get_internal_state_output_port() is not None:
        logs["internal_state"] = controller.get_internal_state_output_port()
    logs.update(extra_logs)
    for name, port in logs.items():
        handles.loggers[name] = LogVectorOutput(port, builder, period)
    diagram = builder.Build()
    diagram.set_name(f"rspm_{scenario.name}_{scenario.controller.name}")
    return diagram, handles


# -- result -----------------------------------------------------------------------------------
@dataclass
class RunResult:
    """One run: samples at the control period, metrics and verdict.

    ``t`` (N,), ``x``/``xdot``/``x_d``/``xdot_d`` (N, 3) rad and rad/s, ``tau`` (N, 3) N·m:
    the motor torque held over [t_k, t_k + T). ``signals`` holds the other logs by name
    (``measured``, ``joint_disturbance``, ``internal_state`` etc., each (N, n)); held outputs
    of the digital systems (the internal state, the compensation, xi_e) at t_k are those of
    their tick at t_k (``controllers.declare_sampling``: SAMPLE_LEAD_S before t_k), i.e. the
    values *after* that tick's update: the PC's etâ logged at t_k is the one its tick at t_k
    produced (and the next tick uses), not the one it used.
    """

    scenario: Scenario
    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    x_d: np.ndarray
    xdot_d: np.ndarray
    tau: np.ndarray
    verdict: StabilityVerdict
    metrics: TrackingMetrics | None
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    wall_time_s: float = float("nan")

    @property
    def stable(self) -> bool:
        return self.verdict.stable

    def summary(self) -> dict:
        """The JSON-ready record of this run (metrics.json of a run folder)."""
        simulated = float(self.t[-1]) if self.t.size else 0.0
        return {
            "run": self.scenario.run_name,
            "scenario": self.scenario.name,
            "controller": self.scenario.controller.name,
            "controller_kind": self.scenario.controller.kind,
            "plant": self.scenario.plant.kind,
            "stable": self.verdict.stable,
            "end_time_s": self.verdict.end_time_s,
            "reason": self.verdict.reason,
            "metrics": None if self.metrics is None else self.metrics.as_dict(),
            "wall_time_s": self.wall_time_s,
            "real_time_factor": simulated / self.wall_time_s if self.wall_time_s > 0 else None,
        }


def _progress_bar(enabled: bool, total: float, label: str):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=round(total, 3),
        unit="s",
        desc=label,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s "
        "[{elapsed}<{remaining}]",
        file=sys.stderr,
    )


def _check_now(handles: DiagramHandles, context, x_d) -> str | None:
    """A cheap check of the plant's current state (at chunk ends)."""
    plant_context = handles.plant.GetMyContextFromRoot(context)
    state = handles.plant.get_state_output_port().Eval(plant_context)
    limits = handles.scenario.limits
    t = context.get_time()
    violation = first_violation(
        [t], state[None, :3], x_d[None, :], limits.operating_box_deg, limits.max_error_deg
    )
    if violation is not None:
        return violation[1]
    try:
        kinematics.check_operating_pose(
            handles.robot, state[:3], limits.operating_box_deg, limits.cond_limit
        )
    except ValueError as e:
        return f"stopped at t = {t:.3f} s: {e}"
    return None


def simulate(
    scenario,
    *,
    duration_s: float | None = None,
    plant: str | None = None,
    extensions: Sequence[Extension] = (),
    progress: bool | None = None,
    meshcat=None,
) -> RunResult:
    """Run ``scenario`` (a Scenario or a one-controller scenario file) and measure it.

    Parameters
    ----------
    scenario : Scenario or path
    duration_s : float, optional
        Override the scenario's duration (e.g. short test versions).
    plant : "prototype" or "explicit", optional
        Override the scenario's plant.
    extensions : sequence of callables
        ``extension(builder, handles) -> ExtensionPorts``: extra systems and input terms.
    progress : bool, optional
        Show a tqdm progress bar; default: on for runs of at least 2 s when stderr is a
        terminal.

    Returns
    -------
    RunResult
        Unstable runs (see module docstring) return with ``verdict.stable = False``.

    Raises
    ------
    ScenarioError
        Bad scenario values. WorkspaceError: the start pose is outside the workspace.
    """
    scenario = as_scenario(scenario)
    if duration_s is not None:
        scenario = scenario.replace(duration_s=float(duration_s))
    if plant is not None:
        scenario = scenario.with_plant(plant)
    if not scenario.duration_s > 0.0:
        raise ScenarioError(f"duration_s = {scenario.duration_s} s; expected > 0")
    diagram, handles = build_diagram(scenario, extensions=extensions, meshcat=meshcat)
    period = scenario.controller.period_s
    trajectory = scenario.desired_trajectory()
    x0, xdot0, _ = trajectory.evaluate(0.0)
    kinematics.check_operating_pose(
        handles.robot, x0, scenario.limits.operating_box_deg, scenario.limits.cond_limit
    )

    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    handles.plant.set_initial_state(handles.plant.GetMyMutableContextFromRoot(context), x0, xdot0)
    if scenario.plant.kind == "explicit":
        integrator = ResetIntegratorFromFlags(simulator, "runge_kutta3", scenario.plant.time_step_s)
        integrator.set_target_accuracy(scenario.plant.integrator_accuracy)
        # A diverging run otherwise shrinks the step towards 1e-14 s for a long time before
        # Drake gives up; a step this small is already a sign of divergence.
        integrator.set_requested_minimum_step_size(MIN_EXPLICIT_STEP_S)
        integrator.set_throw_on_minimum_step_size_violation(True)

    # One period past the last sample (t = duration), so that it is surely logged.
    n_samples = round(scenario.duration_s / period) + 1
    t_end = n_samples * period
    if progress is None:
        progress = scenario.duration_s >= PROGRESS_MIN_DURATION_S and sys.stderr.isatty()
    bar = _progress_bar(bool(progress), scenario.duration_s, scenario.run_name)
    failure: str | None = None
    wall = time.perf_counter()
    try:
        simulator.Initialize()
        t_next = 0.0
        while t_next < t_end - 1e-12:
            t_next = min(t_next + CHUNK_S, t_end)
            try:
                simulator.AdvanceTo(t_next)
            except RuntimeError as e:
                if not isinstance(e, SimulationError) and not _numerical_failure(e):
                    raise  # a wiring or programming error, not the robot's behaviour
                failure = f"stopped at t = {context.get_time():.3f} s: {e}"
                break
            except (ValueError, ArithmeticError) as e:  # left the workspace, singular, ...
                failure = f"stopped at t = {context.get_time():.3f} s: {e}"
                break
            if bar is not None:
                bar.update(min(t_next, scenario.duration_s) - bar.n)
            x_d_now = trajectory.evaluate(context.get_time())[0]
            failure = _check_now(handles, context, x_d_now)
            if failure is not None:
                break
    finally:
        wall = time.perf_counter() - wall
        if bar is not None:
            bar.close()
    return _collect(scenario, handles, context, n_samples, failure, wall)


def _collect(scenario, handles, context, n_samples, failure, wall) -> RunResult:
    logs = {name: logger.FindLog(context) for name, logger in handles.loggers.items()}
    t = logs["state"].sample_times()
    data = {name: log.data().T for name, log in logs.items()}
    # The digital systems tick SAMPLE_LEAD_S before t_k (controllers.declare_sampling) and
    # the loggers sample at t_k: the torque logged at t_k is the one held over [t_k, t_k + T),
    # and so for every held output.
    n = min(n_samples, t.size)
    t = t[:n]
    data = {name: values[:n] for name, values in data.items()}
    tau = data.pop("tau")
    state = data.pop("state")
    x, xdot = state[:, :3], state[:, 3:]
    x_d, xdot_d, _ = scenario.desired_trajectory().evaluate(t)

    limits = scenario.limits
    cut = n
    reason = failure or ""
    violation = first_violation(t, x, x_d, limits.operating_box_deg, limits.max_error_deg)
    if violation is not None:
        cut, reason = violation[0] + 1, violation[1]
    cond_cut = _first_bad_conditioning(handles.robot, x[:cut], limits.cond_limit)
    if cond_cut is not None:
        k = cond_cut
        cut = k + 1
        reason = f"near a singularity at t = {t[k]:.3f} s: cond(J_sigma) > {limits.cond_limit:g}"
    # A run that stops keeps its finite samples up to the stop.
    finite = np.all(np.isfinite(x[:cut]), axis=1) & np.all(np.isfinite(tau[:cut]), axis=1)
    if not finite.all():
        cut = int(np.argmin(finite))
        reason = reason or f"non-finite values at t = {t[cut]:.3f} s"
    stable = not reason and n == n_samples
    if not stable and not reason:
        reason = f"stopped at t = {t[-1]:.3f} s"
    t, x, xdot, x_d, xdot_d, tau = (a[:cut] for a in (t, x, xdot, x_d, xdot_d, tau))
    data = {name: values[:cut] for name, values in data.items()}
    if handles.noise is not None:
        noise = np.array([handles.noise.noise.sample(handles.noise.sample_index(tk)) for tk in t])
        data["measured"] = np.hstack([x, xdot]) + noise.reshape(-1, 6)
    if scenario.ankle is not None:
        data.update(ankle_signals(scenario, handles, t, x, xdot, data))
    metrics = tracking_metrics(t, x, x_d, tau) if t.size >= 2 else None
    end_time = float(t[-1]) if t.size else 0.0
    verdict = StabilityVerdict(stable, end_time, "" if stable else reason)
    return RunResult(scenario, t, x, xdot, x_d, xdot_d, tau, verdict, metrics, data, wall)


def moment_map_batch(robot: RobotParams, x) -> np.ndarray:
    """J_a^-T = J_sigma^-T E^T (N, 3, 3) at N orientations x (N, 3) (``actuator_moment_map``)."""
    phi, theta = x[:, 0], x[:, 1]
    e = np.zeros((x.shape[0], 3, 3))  # omega = E xdot, columns e_x, Rx e_y, Rx Ry e_z (Eq. (10))
    e[:, 0, 0] = 1.0
    e[:, 1, 1], e[:, 2, 1] = np.cos(phi), np.sin(phi)
    e[:, 0, 2] = np.sin(theta)
    e[:, 1, 2] = -np.sin(phi) * np.cos(theta)
    e[:, 2, 2] = np.cos(phi) * np.cos(theta)
    return np.linalg.solve(np.swapaxes(jacobian_sigma_batch(robot, x), 1, 2), np.swapaxes(e, 1, 2))


def ankle_signals(scenario: Scenario, handles: DiagramHandles, t, x, xdot, data) -> dict:
    """Joint-space resistance terms rebuilt from the logs (each (N, 3), N·m).

    ``ankle_tau_r`` = J_a^-T F (the plant's J_a at the true x: what the ankle loads the motors
    with); with an LPM, ``lpm_tau`` = tau_rl = J_a^-T (F_rl, 0, 0) as the compensator applied
    it (the controller's model at the measured x; the compensation torque plus xi_e) and
    ``ankle_tau_e`` = tau_rl - tau_r (Section 7.1), and ``observer_target`` = tau_e - d, what
    the observer's xi_e converges to (``model_mismatch_torque``).
    """
    out = {}
    resistance = data.get("ankle_resistance")
    if resistance is None or x.shape[0] == 0:
        return out
    tau_r = moment_map_batch(handles.robot, x) @ resistance[:, :, None]
    out["ankle_tau_r"] = tau_r[:, :, 0]
    tau_r = out["ankle_tau_r"]
    compensation = data.get("compensation_tau")
    if compensation is not None:  # the compensator applied tau_rl - xi_e (xi_e = 0 for LPM)
        tau_rl = compensation + data.get("observer_xi", 0.0)
        out["lpm_tau"] = tau_rl
        out["ankle_tau_e"] = tau_rl - tau_r
        if x.shape[0] >= 3:
            out["observer_target"] = (
                tau_rl - tau_r - model_mismatch_torque(scenario, handles, t, x, xdot)
            )
    return out


def model_mismatch_torque(scenario: Scenario, handles: DiagramHandles, t, x, xdot) -> np.ndarray:
    """d = (H xddot + C xdot + G)_plant - (H xddot + C xdot + G)_model along the run (N, 3).

    The plant is the explicit model of the nominal robot with the foot; xddot is the central
    difference of the logged xdot. The observer of Eq. (60), with the controller's model,
    sees tau_e - d: its xi_e converges to that, not to tau_e alone (unless the model is exact).
    """
    plant_robot = handles.robot
    payload = scenario.ankle.ankle_params().foot_payload
    if payload[0] > 0.0:
        plant_robot = with_payload(plant_robot, *payload)
    xddot = np.gradient(xdot, t, axis=0)
    torques = []
    for params in (plant_robot, handles.model):
        h, c, g = task_space_dynamics_batch(params, x, xdot)
        torques.append(np.einsum("nij,nj->ni", h, xddot) + np.einsum("nij,nj->ni", c, xdot) + g)
    return torques[0] - torques[1]


def _first_bad_conditioning(robot, x, limit) -> int | None:
    if x.shape[0] == 0:
        return None
    try:
        cond = np.linalg.cond(jacobian_sigma_batch(robot, x))
    except ValueError:  # an unreachable sample: find it one by one
        for k, row in enumerate(x):
            try:
                kinematics.check_operating_pose(robot, row, 180.0, limit)
            except ValueError:
                return k
        return None
    bad = cond > limit
    return int(np.argmax(bad)) if bad.any() else None


# -- run folders ------------------------------------------------------------------------------
RUN_FILES = ("scenario.yaml", "metrics.json", "run.npz")


def run_directory(root: str | os.PathLike, scenario: Scenario) -> Path:
    """<root>/<scenario name>/<controller name>."""
    return Path(root) / scenario.name / scenario.controller.name


# Drake's messages when a run fails numerically (integrator step collapse, SAP not converging,
# non-finite state), as opposed to errors in how the diagram was built.
_NUMERICAL_FAILURE_WORDS = ("step", "converge", "nan", "finite", "diverge", "unstable")


def _numerical_failure(error: RuntimeError) -> bool:
    message = str(error).lower()
    return any(word in message for word in _NUMERICAL_FAILURE_WORDS)


def save_run(result: RunResult, directory: str | os.PathLike, overwrite: bool = False) -> Path:
    """Write a run folder atomically: scenario.yaml (the run's one-controller scenario),
    metrics.json (verdict, metrics, timing) and run.npz (t, x, xdot, x_d, xdot_d, tau and the
    other logged signals). Refuses to replace an existing folder unless ``overwrite``.
    """
    directory = Path(directory)
    with staged_directory(directory, overwrite) as staging:
        (staging / "scenario.yaml").write_text(result.scenario.to_yaml_text())
        summary = result.summary()
        (staging / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n")
        arrays = {
            "t": result.t,
            "x": result.x,
            "xdot": result.xdot,
            "x_d": result.x_d,
            "xdot_d": result.xdot_d,
            "tau": result.tau,
        }
        arrays.update({f"signal_{k}": v for k, v in result.signals.items()})
        np.savez_compressed(staging / "run.npz", **arrays)
    return directory


def load_run(directory: str | os.PathLike) -> RunResult:
    """A RunResult back from a run folder written by ``save_run``."""
    directory = Path(directory)
    missing = [name for name in RUN_FILES if not (directory / name).exists()]
    if missing:
        raise FileNotFoundError(f"{directory} is not a run folder: missing {missing}")
    (scenario,) = load_scenario_file(directory / "scenario.yaml")
    summary = json.loads((directory / "metrics.json").read_text())
    with np.load(directory / "run.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    signals = {k[len("signal_") :]: v for k, v in arrays.items() if k.startswith("signal_")}
    # The metrics are recomputed from the arrays (metrics.json is the record for readers).
    metrics = None
    if arrays["t"].size >= 2:
        metrics = tracking_metrics(arrays["t"], arrays["x"], arrays["x_d"], arrays["tau"])
    verdict = StabilityVerdict(summary["stable"], summary["end_time_s"], summary["reason"])
    return RunResult(
        scenario,
        arrays["t"],
        arrays["x"],
        arrays["xdot"],
        arrays["x_d"],
        arrays["xdot_d"],
        arrays["tau"],
        verdict,
        metrics,
        signals,
        summary.get("wall_time_s", float("nan")),
    )


# -- command line -----------------------------------------------------------------------------
def format_results_table(results: Sequence[RunResult]) -> str:
    """A plain-text table: run, verdict, max/mean/RMS error, peak torque, TV, wall time."""
    header = (
        f"{'run':34s} {'stable':>7s} {'max|e| °':>9s} {'mean|e| °':>9s} {'rms|e| °':>9s} "
        f"{'peak tau':>9s} {'TV N·m/s':>9s} {'wall s':>7s}"
    )
    lines = [header, "-" * len(header)]
    for r in results:
        m = r.metrics
        verdict = "yes" if r.stable else f"{r.verdict.end_time_s:.2f}s"
        if m is None:
            lines.append(f"{r.scenario.run_name:34s} {verdict:>7s}")
            continue
        lines.append(
            f"{r.scenario.run_name:34s} {verdict:>7s} {m.max_error_deg:9.4f} "
            f"{m.mean_error_deg:9.4f} {m.rms_error_deg:9.4f} {m.peak_torque_nm:9.3f} "
            f"{m.torque_variation_nm_per_s:9.2f} {r.wall_time_s:7.2f}"
        )
    for r in results:
        if not r.stable:
            lines.append(f"  {r.scenario.run_name}: {r.verdict.reason}")
    return "\n".join(lines)


def select_runs(path, controllers: Sequence[str] | None = None, include_optional: bool = False):
    """The runs of a scenario file: the named controllers, or every default one."""
    runs = load_scenario_file(path)
    if controllers:
        by_name = {r.controller.name: r for r in runs}
        unknown = [c for c in controllers if c not in by_name]
        if unknown:
            raise ScenarioError(
                f"{path}: no controller named {unknown}; expected some of {list(by_name)}"
            )
        return [by_name[c] for c in controllers]
    return [r for r in runs if include_optional or r.controller.run_by_default]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rspm run",
        description="Run the controllers of one tracking scenario file; write one folder per run.",
    )
    parser.add_argument(
        "scenario", help="scenario YAML file (e.g. rspm_drake/scenarios/ideal.yaml)"
    )
    parser.add_argument("--out", required=True, help="output directory (one folder per run)")
    parser.add_argument(
        "--controller",
        action="append",
        metavar="NAME",
        help="run only this controller of the file (repeatable; default: every default one)",
    )
    parser.add_argument(
        "--all", action="store_true", help="also run the controllers marked run_by_default: false"
    )
    parser.add_argument("--plant", choices=("prototype", "explicit"), help="override the plant")
    parser.add_argument("--duration", type=float, metavar="S", help="override duration_s")
    parser.add_argument("--overwrite", action="store_true", help="replace existing run folders")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``rspm run SCENARIO.yaml --out DIR``: returns 0 when every run was simulated (an
    unstable run is a result, reported in the table), 2 on bad input."""
    args = build_parser().parse_args(argv)
    try:
        runs = select_runs(args.scenario, args.controller, args.all)
        out = Path(args.out)
        targets = [run_directory(out, r) for r in runs]
        existing = [str(p) for p in targets if p.exists()]
        if existing and not args.overwrite:
            raise FileExistsError(f"run folder(s) exist: {existing}; pass --overwrite to replace")
        results = []
        for run, target in zip(runs, targets, strict=True):
            result = simulate(
                run,
                duration_s=args.duration,
                plant=args.plant,
                progress=None if not args.no_progress else False,
            )
            save_run(result, target, overwrite=args.overwrite)
            results.append(result)
    except (ValueError, FileExistsError) as e:
        print(f"rspm run: error: {e}", file=sys.stderr)
        return 2
    print(format_results_table(results))
    print(f"\nrun folders: {out}")
    return 0


__all__ = [
    "DiagramHandles",
    "Extension",
    "ExtensionPorts",
    "RunResult",
    "ankle_extension",
    "ankle_signals",
    "build_diagram",
    "load_run",
    "main",
    "save_run",
    "simulate",
]
