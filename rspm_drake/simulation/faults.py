"""The fault-injection matrix: each fault of ``model.faults`` injected at several times of an
exercise protocol, on the nominal and the upper-bound model, with the ankle resisting; each
run measured against the supervisor's stated reactions. A lab's own scenario file (its
robot, ankle and controller, a plug-in law included) takes the place of the shipped ones.

A run is the Table V closed loop (explicit plant, PC + RLPM, the patient's ankle) on a ROM
exercise of the default patient (dorsiflexion then plantarflexion, 70 % of the ROM less the
margin, so that the ankle's resistance stays inside the patient's interaction limit), with the
supervisor, the protocol player and the fault injector in the loop, simulated to
``AFTER_FAULT_S`` past the fault.

A run passes when: the fault is detected within its stated time (``STATED_DETECTION_S``, from
the injection; for a spasm, from the moment the true interaction torque crosses the patient's
limit, which during plantarflexion comes only once the foot returns toward neutral), or
it is not detected and did no harm (the tracking error stayed within the supervisor's limit
and the true interaction torque within the patient's); no torque command over the peak; no
non-finite command; the ROM never exceeded by more than ``ROM_TOLERANCE_DEG``; after a stop
or motors off, the MP at rest within the stated time to rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from rspm_drake.control import safety
from rspm_drake.model import faults
from rspm_drake.simulation.closed_loop import build_diagram
from rspm_drake.simulation.run import CHUNK_S, explicit_integrator
from rspm_drake.simulation.scenario import (
    ProtocolConfig,
    Scenario,
    SupervisorConfig,
    load_scenario,
    paper_scenario_path,
)

# the models of the matrix, by the scenario file of Table V case 1 that describes each (the
# nominal model without noise; the upper-bound model with noise)
MODELS = ("ankle_case1", "ankle_case1_uncertain")
# injection times, s: moving toward dorsiflexion, holding there, moving back, moving toward
# plantarflexion
FAULT_TIMES_S = (0.3, 0.9, 1.3, 2.2)
AFTER_FAULT_S = 2.0  # simulated time past the fault
ROM_TOLERANCE_DEG = 1.0  # the ROM may be exceeded by at most this, deg
# the first cause each fault should raise, and the time it is stated to take, s
EXPECTED = {
    "sensor_nan": (safety.SENSOR_NON_FINITE, 0.002),
    "sensor_stuck": (safety.SENSOR_STUCK, 0.055),  # the stuck time, while the MP should move
    "encoder_jump": (safety.SENSOR_JUMP, 0.002),
    "motor_loss": (safety.MOTOR_LOST, 0.1),  # once the motor is told at least 0.3 N·m
    "torque_spike": (safety.MOTOR_MISMATCH, 0.02),
    "spasm": (safety.INTERACTION, 0.15),  # rise 50 ms, observer 1/K = 20 ms
    "overrun": (safety.OVERRUN, 0.002),
}
STATED_DETECTION_S = {kind: stated for kind, (_, stated) in EXPECTED.items()}
NOT_IN_CSV = {"csv": False}
LOGS = ("state", "supervised_tau", "desired", "ankle_resistance")


def scenario_file(model: str) -> Path:
    """The scenario file of ``model``: a name of ``MODELS`` or the path of a scenario file."""
    if model in MODELS:
        return paper_scenario_path(model)
    if Path(model).is_file():
        return Path(model)
    raise ValueError(
        f"model = {model!r} is not valid; expected one of {list(MODELS)} or a scenario file"
    )


def protocol_scenario(
    model: str, protocol: ProtocolConfig | None = None, controller: str = "pc_rlpm"
) -> Scenario:
    """The matrix's closed loop for ``model`` (a scenario file of ``MODELS``, or a path):
    its ``controller`` (default Table V case 1's PC + RLPM; "pc_none" leaves the supervisor
    the torque residual for the interaction check) on the explicit plant, the exercise
    ``protocol`` (default: the matrix's), the supervisor on.

    Parameters
    ----------
    model : str
        A name of ``MODELS`` or the path of a scenario file (:func:`scenario_file`).
    protocol : ProtocolConfig, optional
        The exercise; default: one repetition of the default patient's ROM exercise
        (dorsiflexion, then plantarflexion) to 70 % of each direction's ROM less the
        protocol margin.
    controller : str
        The controller of the scenario file to run.

    Returns
    -------
    Scenario
        Its duration the protocol's.

    Raises
    ------
    ValueError
        ``model`` names neither a model of ``MODELS`` nor a file.
    ScenarioError
        The file is malformed or does not list ``controller``.
    """
    base = load_scenario(scenario_file(model), controller).with_plant("explicit")
    protocol = protocol or ProtocolConfig(kind="rom_exercise", repetitions=1, start_fraction=0.7)
    return base.replace(
        trajectory=None,
        protocol=protocol,
        supervisor=SupervisorConfig(enabled=True),
        duration_s=protocol.build().duration_s,
    )


@dataclass(frozen=True)
class FaultOutcome:
    """One run of the matrix: the table's row and the traces of its figure."""

    fault: str  # kind, or "none"
    model: str
    controller: str
    injected_s: float  # NaN for no fault
    onset_s: float  # when the fault becomes a hazard (the injection; a spasm: see module)
    detected_s: float  # first time of the expected cause (NaN: not detected)
    detection_delay_ms: float  # detected - onset
    first_cause: str  # the first cause raised after the fault ("" if none)
    reaction: str
    worst_rom_excess_deg: float  # worst excursion beyond the patient's ROM (< 0: stayed inside)
    peak_torque_nm: float  # largest |torque command| to the motors
    time_to_rest_s: float  # from detection to rest (NaN: no stopping reaction, or never)
    max_error_deg: float  # largest ‖x - x_d‖ of the true state
    max_interaction_nm: float  # largest true |F| (ankle + spasm)
    finite: bool  # every torque command finite
    passed: bool
    why: str  # why it failed ("" if passed)
    events: tuple = field(default=(), metadata=NOT_IN_CSV)  # first event of each cause
    t: np.ndarray = field(repr=False, default=None, metadata=NOT_IN_CSV)
    x_deg: np.ndarray = field(repr=False, default=None, metadata=NOT_IN_CSV)
    x_desired_deg: np.ndarray = field(repr=False, default=None, metadata=NOT_IN_CSV)


def run_fault(
    model: str,
    fault: faults.Fault | None,
    after_fault_s: float = AFTER_FAULT_S,
    protocol: ProtocolConfig | None = None,
    controller: str = "pc_rlpm",
) -> FaultOutcome:
    """Simulate one run of the matrix (``controller`` of ``protocol_scenario``) and judge
    it.

    Parameters
    ----------
    model : str
        A name of ``MODELS`` or the path of a scenario file.
    fault : Fault or None
        The fault injected (its kind and time); None: the whole protocol without a fault.
    after_fault_s : float
        Simulated time past the fault's injection, s (the run's end; unused without a
        fault).
    protocol : ProtocolConfig, optional
        The exercise (:func:`protocol_scenario`'s default).
    controller : str
        The controller of the scenario file to run.
    """
    scenario = protocol_scenario(model, protocol, controller)
    if fault is not None:
        scenario = scenario.replace(duration_s=fault.time_s + after_fault_s)
    diagram, loop = build_diagram(scenario, fault=fault, logs=LOGS)
    simulator = Simulator(diagram)
    x0, xdot0, _ = scenario.desired_trajectory().evaluate(0.0)
    loop.set_initial_state(simulator.get_mutable_context(), x0, xdot0)
    explicit_integrator(simulator, scenario.plant.time_step_s, scenario.plant.integrator_accuracy)
    simulator.Initialize()
    t_next = 0.0
    while t_next < scenario.duration_s - 1e-12:
        t_next = min(t_next + CHUNK_S, scenario.duration_s)
        simulator.AdvanceTo(t_next)
    context = simulator.get_context()
    logs = {name: loop.loggers[name].FindLog(context) for name in LOGS}
    t = logs["state"].sample_times()
    data = {name: log.data().T for name, log in logs.items()}
    events = loop.supervisor.events(context)
    return judge(scenario, model, fault, t, data, events, loop.supervisor)


def judge(scenario: Scenario, model: str, fault, t, data, events, supervisor) -> FaultOutcome:
    """The row of one run from its logs and the supervisor's events.

    Parameters
    ----------
    scenario : Scenario
        The run's closed loop (:func:`protocol_scenario`): its patient's ROM and limits and
        its controller's name are read.
    model : str
        The model's name, for the row.
    fault : Fault or None
        The fault injected (None: none).
    t : (N,) array
        The log's sample times, s.
    data : dict of str to (N, k) array
        The logs of ``LOGS`` by name: ``state`` (x, xdot; rad, rad/s), ``supervised_tau``
        (the torque command to the motors, N·m), ``desired`` (x_d, xdot_d, xddot_d) and
        ``ankle_resistance`` (N·m).
    events : sequence of Event
        The supervisor's events, in time order.
    supervisor : Supervisor
        The run's supervisor (its motion thresholds and the robot's peak torque are read).
    """
    state, desired = data["state"], data["desired"]
    x, xdot = state[:, :3], state[:, 3:]
    patient = scenario.patient()
    lower, upper = patient.rom_bounds_rad()
    excess = np.degrees(np.maximum(x - upper, lower - x).max())
    torque = data["supervised_tau"]
    finite = bool(np.isfinite(torque).all())
    peak = float(np.abs(torque).max())
    error = np.degrees(np.linalg.norm(x - desired[:, :3], axis=1))
    spasm = np.array([-faults.added_moment(fault, ti)[0] for ti in t])
    interaction = np.abs(data["ankle_resistance"][:, 0] + spasm)
    interaction = np.maximum(interaction, np.abs(data["ankle_resistance"][:, 1:]).max(axis=1))
    injected = math.nan if fault is None else fault.time_s
    raised = [e for e in events if e.cause not in (safety.SATURATED, safety.SLEW_LIMITED)]
    after = [e for e in raised if fault is None or e.time_s >= fault.time_s]
    first = after[0] if after else None
    detected, reaction = math.nan, "none"
    if fault is not None:
        expected, _ = EXPECTED[fault.kind]
        hits = [e for e in after if e.cause == expected]
        if hits:
            detected = hits[0].time_s
    if first is not None:
        reaction = safety.REACTIONS[first.cause]
    thresholds = supervisor.motion.thresholds
    onset = injected
    if fault is not None and fault.kind == "spasm":
        crossing = np.nonzero(
            (t >= fault.time_s) & (interaction > patient.interaction_torque_limit_nm)
        )[0]
        onset = float(t[crossing[0]]) if crossing.size else math.nan
    stops = reaction in (safety.SOFT_STOP, safety.HOLD, safety.MOTORS_OFF)
    rest = math.nan
    if stops:  # a reaction that brings the MP to rest
        rest = _time_to_rest(t, xdot, detected, math.radians(thresholds.rest_speed_deg_s))
    window = t >= (0.0 if fault is None else fault.time_s)
    max_error = float(error[window].max())
    max_interaction = float(interaction[window].max())
    why = []
    if fault is None:
        if raised:
            why.append(f"'{raised[0].cause}' without a fault")
    else:
        stated = STATED_DETECTION_S[fault.kind]
        harmless = (
            max_error <= thresholds.tracking_error_deg
            and max_interaction <= patient.interaction_torque_limit_nm
        )
        if math.isnan(detected) and not harmless:
            why.append("not detected, and it did harm")
        elif not math.isnan(detected) and detected - onset > stated + 1e-9:
            why.append(f"detected {1e3 * (detected - onset):.0f} ms after the onset > stated")
        if stops and not rest <= thresholds.time_to_rest_s:
            why.append("not at rest within the stated time")
    if peak > supervisor.limits.peak_torque_nm + 1e-9:
        why.append("a torque command over the peak")
    if not finite:
        why.append("a non-finite torque command")
    if excess > ROM_TOLERANCE_DEG:
        why.append(f"the ROM exceeded by {excess:.2f}°")
    return FaultOutcome(
        fault="none" if fault is None else fault.kind,
        model=model,
        controller=scenario.controller.name,
        injected_s=injected,
        onset_s=onset,
        detected_s=detected,
        detection_delay_ms=1e3 * (detected - onset),
        first_cause="" if first is None else first.cause,
        reaction=reaction,
        worst_rom_excess_deg=float(excess),
        peak_torque_nm=peak,
        time_to_rest_s=rest,
        max_error_deg=max_error,
        max_interaction_nm=max_interaction,
        finite=finite,
        passed=not why,
        why="; ".join(why),
        events=tuple(events),
        t=t,
        x_deg=np.degrees(x),
        x_desired_deg=np.degrees(desired[:, :3]),
    )


def _time_to_rest(t, xdot, detected_s: float, speed: float) -> float:
    """From ``detected_s`` to the first time after which every |xdot_i| stays below
    ``speed`` to the end of the run (NaN if never, or nothing detected)."""
    if math.isnan(detected_s):
        return math.nan
    moving = np.abs(xdot).max(axis=1) >= speed
    after = t >= detected_s
    if not moving[after].any():
        return 0.0
    last = np.nonzero(moving & after)[0][-1]
    if last == t.size - 1:
        return math.nan
    return float(t[last + 1] - detected_s)


def matrix(times=FAULT_TIMES_S, models=MODELS) -> list[tuple[str, faults.Fault | None]]:
    """Every run of the matrix: per model, no fault, then each fault at each time."""
    cases = []
    for model in models:
        cases.append((model, None))
        cases += [
            (model, faults.Fault(kind, time)) for kind in faults.FAULT_KINDS for time in times
        ]
    return cases
