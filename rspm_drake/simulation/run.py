"""Run one tracking scenario and measure it: ``simulate(scenario) -> RunResult``; ``rspm run``.

``simulate`` builds the closed loop of a :class:`~rspm_drake.simulation.scenario.Scenario`
(``closed_loop.build_diagram``), runs it in chunks of ``CHUNK_S`` and returns a
:class:`~rspm_drake.simulation.result.RunResult` (logs, Table IV metrics, stability verdict);
``main`` is the command line (``rspm run SCENARIO.yaml --out DIR``), which writes one run
folder per run (``rspm_drake.simulation.runs``).

A run that leaves the operating box, exceeds the error limit, meets a singularity, loses
loop closure, produces non-finite values or drives the explicit integrator to its minimum
step ends with ``verdict.stable = False`` and the time, never with an exception; an
exception that none of these checks explains (``failures.runtime_failure_reason``)
propagates, because it is a programming or wiring error, not the robot's behaviour.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

from rspm_drake.errors import ScenarioError, SingularityError, WorkspaceError
from rspm_drake.model import kinematics
from rspm_drake.model.dynamics import jacobian_sigma_batch, task_space_dynamics
from rspm_drake.model.params import RobotParams
from rspm_drake.simulation.ankle_terms import ankle_signals
from rspm_drake.simulation.closed_loop import ClosedLoop, Extension, build_diagram, make_plant
from rspm_drake.simulation.failures import operating_violation, runtime_failure_reason
from rspm_drake.simulation.metrics import StabilityVerdict, first_violation, tracking_metrics
from rspm_drake.simulation.result import RunResult
from rspm_drake.simulation.runs import (
    format_results_table,
    load_run,
    run_directory,
    save_run,
    select_runs,
)
from rspm_drake.simulation.scenario import PLANT_KINDS, Scenario, as_scenario

CHUNK_S = 0.02  # the run is advanced (and checked, and the progress bar moved) in chunks
PROGRESS_MIN_DURATION_S = 2.0  # shorter runs never show a progress bar
# A diverging explicit run otherwise shrinks the step towards 1e-14 s for a long time before
# Drake gives up; a step this small is already a sign of divergence.
MIN_EXPLICIT_STEP_S = 1e-7


def simulate(
    scenario,
    *,
    duration_s: float | None = None,
    plant: str | None = None,
    extensions: Sequence[Extension] = (),
    progress: bool | None = None,
    meshcat=None,
    initial_error=None,
) -> RunResult:
    """Run ``scenario`` (a Scenario or a one-controller scenario file) and measure it.

    Parameters
    ----------
    scenario : Scenario or path
    duration_s : float, optional
        Override the scenario's duration (e.g. short test versions).
    plant : "prototype", "explicit" or "mujoco", optional
        Override the scenario's plant (its step and integrator settings stay).
    extensions : sequence of callables
        ``extension(builder, loop) -> ExtensionPorts``: extra systems and input terms
        (``closed_loop.add_closed_loop``).
    progress : bool, optional
        Show a tqdm progress bar; default: on for runs of at least 2 s when stderr is a
        terminal.
    meshcat : pydrake.geometry.Meshcat, optional
        Draw the prototype there.
    initial_error : (6,) array, optional
        Start off the desired trajectory: the tracking error (e, edot) = (x_d - x,
        xdot_d - xdot) at t = 0, rad and rad/s (default: on it).

    Returns
    -------
    RunResult
        Unstable runs (see the module docstring) return with ``verdict.stable = False``.

    Raises
    ------
    ScenarioError
        Bad scenario values, or the MuJoCo plant without the ``mujoco`` package.
    WorkspaceError
        The start pose is outside the workspace.
    RuntimeError
        Raised by the simulation for a reason none of the project's checks explains.
    """
    scenario = _with_overrides(as_scenario(scenario), duration_s, plant)
    diagram, loop = build_diagram(scenario, extensions=extensions, meshcat=meshcat)
    trajectory = scenario.desired_trajectory()
    x0, xdot0, _ = trajectory.evaluate(0.0)
    if initial_error is not None:
        error = np.asarray(initial_error, dtype=float)
        if error.shape != (6,) or not np.all(np.isfinite(error)):
            raise ValueError(
                f"initial_error = {np.asarray(initial_error).tolist()}; expected 6 finite "
                "values (e, edot) in rad and rad/s"
            )
        x0, xdot0 = x0 - error[:3], xdot0 - error[3:]
    kinematics.check_operating_pose(
        loop.robot, x0, scenario.limits.operating_box_deg, scenario.limits.cond_limit
    )
    simulator = Simulator(diagram)
    loop.set_initial_state(simulator.get_mutable_context(), x0, xdot0)
    integrator = None
    if scenario.plant.kind == "explicit":
        integrator = explicit_integrator(
            simulator, scenario.plant.time_step_s, scenario.plant.integrator_accuracy
        )

    # One period past the last sample (t = duration), so that it is surely logged.
    n_samples = round(scenario.duration_s / scenario.controller.period_s) + 1
    t_end = n_samples * scenario.controller.period_s
    if progress is None:
        progress = scenario.duration_s >= PROGRESS_MIN_DURATION_S and sys.stderr.isatty()
    bar = _progress_bar(bool(progress), scenario.duration_s, scenario.run_name)
    wall = time.perf_counter()
    try:
        failure = _advance(simulator, loop, t_end, integrator, bar)
    finally:
        wall = time.perf_counter() - wall
        if bar is not None:
            bar.close()
    return _collect(loop, simulator.get_context(), n_samples, failure, wall)


def _with_overrides(scenario: Scenario, duration_s, plant) -> Scenario:
    if duration_s is not None:
        scenario = scenario.replace(duration_s=float(duration_s))
    if plant is not None:
        scenario = scenario.with_plant(plant)
    if not scenario.duration_s > 0.0:
        raise ScenarioError(f"duration_s = {scenario.duration_s} s; expected > 0")
    return scenario


def explicit_integrator(simulator: Simulator, max_step_s: float, accuracy: float):
    """RK3 with error control, its maximum step the plant's time step, throwing below 1e-7 s.

    Parameters
    ----------
    simulator : Simulator
        Its integrator is replaced.
    max_step_s : float
        The largest step, s (the plant section's ``time_step_s``).
    accuracy : float
        The integrator's target accuracy (the plant section's ``integrator_accuracy``).

    Returns
    -------
    IntegratorBase
        The simulator's new integrator.
    """
    integrator = ResetIntegratorFromFlags(simulator, "runge_kutta3", max_step_s)
    integrator.set_target_accuracy(accuracy)
    integrator.set_requested_minimum_step_size(MIN_EXPLICIT_STEP_S)
    integrator.set_throw_on_minimum_step_size_violation(True)
    return integrator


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


def _advance(simulator: Simulator, loop: ClosedLoop, t_end: float, integrator, bar) -> str | None:
    """Initialize and advance to ``t_end`` chunk by chunk; the reason it stopped early, or None.

    After each chunk the plant's state is checked (``operating_violation``); an exception
    from the simulator ends the run only when the project's checks explain it.
    """
    context = simulator.get_context()
    duration_s = loop.scenario.duration_s
    simulator.Initialize()
    t_next = 0.0
    while t_next < t_end - 1e-12:
        t_next = min(t_next + CHUNK_S, t_end)
        try:
            simulator.AdvanceTo(t_next)
        except RuntimeError as error:
            reason = runtime_failure_reason(error, loop, simulator, integrator)
            if reason is None:
                raise  # a wiring or programming error, not the robot's behaviour
            return reason
        except (WorkspaceError, SingularityError) as error:
            # A model evaluated inside the loop (the controller's, the ankle's) cannot reach
            # or resolve the measured pose: the robot's behaviour. Other ValueErrors propagate.
            return f"stopped at t = {context.get_time():.3f} s: {error}"
        if bar is not None:
            bar.update(min(t_next, duration_s) - bar.n)
        failure = operating_violation(loop, context)
        if failure is not None:
            return failure
    return None


def _collect(loop: ClosedLoop, context, n_samples: int, failure: str | None, wall) -> RunResult:
    """The RunResult from the loggers: cut at the first failed check, with derived signals."""
    scenario = loop.scenario
    t, data = _logged_samples(loop, context, n_samples)
    tau = data.pop("tau")
    state = data.pop("state")
    x, xdot = state[:, :3], state[:, 3:]
    x_d, xdot_d, _ = scenario.desired_trajectory().evaluate(t)
    cut, reason = _valid_samples(scenario, loop.robot, t, x, x_d, tau, failure or "")
    stable = not reason and t.size == n_samples
    if not stable and not reason:
        reason = f"stopped at t = {t[-1]:.3f} s"
    t, x, xdot, x_d, xdot_d, tau = (a[:cut] for a in (t, x, xdot, x_d, xdot_d, tau))
    data = {name: values[:cut] for name, values in data.items()}
    data.update(_rebuilt_signals(loop, t, x, xdot, data))
    metrics = tracking_metrics(t, x, x_d, tau) if t.size >= 2 else None
    end_time = float(t[-1]) if t.size else 0.0
    verdict = StabilityVerdict(stable, end_time, "" if stable else reason)
    return RunResult(scenario, t, x, xdot, x_d, xdot_d, tau, verdict, metrics, data, wall)


def _logged_samples(loop: ClosedLoop, context, n_samples: int):
    """Sample times and every log (N, n) by name, at most ``n_samples`` of them.

    The digital systems tick SAMPLE_LEAD_S before t_k (controllers.declare_sampling) and the
    loggers sample at t_k: the torque logged at t_k is the one held over [t_k, t_k + T), and
    so for every held output.
    """
    logs = {name: logger.FindLog(context) for name, logger in loop.loggers.items()}
    t = logs["state"].sample_times()
    n = min(n_samples, t.size)
    return t[:n], {name: log.data().T[:n] for name, log in logs.items()}


def _valid_samples(scenario: Scenario, robot, t, x, x_d, tau, failure: str) -> tuple[int, str]:
    """How many samples to keep and why the run stopped ("" if nothing failed).

    The logged samples are checked again: the first one outside the box or the error limit,
    near a singularity, or non-finite ends the run there; a run that stops keeps its finite
    samples up to the stop.
    """
    limits = scenario.limits
    cut, reason = t.size, failure
    violation = first_violation(t, x, x_d, limits.operating_box_deg, limits.max_error_deg)
    if violation is not None:
        cut, reason = violation[0] + 1, violation[1]
    bad_conditioning = _first_bad_conditioning(robot, x[:cut], limits.cond_limit)
    if bad_conditioning is not None:
        cut = bad_conditioning + 1
        reason = (
            f"near a singularity at t = {t[bad_conditioning]:.3f} s: "
            f"cond(J_sigma) > {limits.cond_limit:g}"
        )
    finite = np.all(np.isfinite(x[:cut]), axis=1) & np.all(np.isfinite(tau[:cut]), axis=1)
    if not finite.all():
        cut = int(np.argmin(finite))
        reason = reason or f"non-finite values at t = {t[cut]:.3f} s"
    return cut, reason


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


def _rebuilt_signals(loop: ClosedLoop, t, x, xdot, data) -> dict:
    """The signals computed after the run: ``measured`` (with noise) and the ankle's terms."""
    out = {}
    if loop.noise is not None:
        noise = np.array([loop.noise.noise.sample(loop.noise.sample_index(tk)) for tk in t])
        out["measured"] = np.hstack([x, xdot]) + noise.reshape(-1, 6)
    if loop.scenario.ankle is not None:
        out.update(ankle_signals(loop, t, x, xdot, data))
    return out


# -- the plant alone ----------------------------------------------------------------------------
@dataclass(frozen=True)
class PlantAloneTiming:
    """Cost of stepping a plant alone: no controller, trajectory or logger in the loop."""

    duration_s: float  # simulated time, s
    steps: int  # plant steps taken (the explicit plant: its integrator's steps)
    wall_s: float  # wall time of the run, s
    cpu_s: float  # CPU time of the run (this process), s

    @property
    def cpu_s_per_step(self) -> float:
        """CPU time per plant step, s."""
        return self.cpu_s / self.steps

    @property
    def realtime_factor(self) -> float:
        """Simulated time over wall time."""
        return self.duration_s / self.wall_s


def time_plant_alone(
    robot: RobotParams,
    *,
    plant: str = "prototype",
    time_step_s: float = 5e-4,
    duration_s: float = 2.0,
    mujoco_integrator: str = "rk4",
    integrator_accuracy: float = 1e-6,
) -> PlantAloneTiming:
    """Step one plant alone at home under its constant gravity-compensating torque.

    The prototype: Drake's SAP solve with the two ball constraints and the sensor; MuJoCo:
    ``mj_step`` and the plant's Python step; the explicit plant: its error-controlled RK3
    (maximum step ``time_step_s``, ``integrator_accuracy``) as ``simulate`` sets it. What
    is left is the floor a closed loop with Python systems cannot go below.

    Parameters
    ----------
    robot : RobotParams
    plant : "prototype", "explicit" or "mujoco"
    time_step_s, duration_s : float
        The plant's step and the simulated time (s).
    mujoco_integrator : str
        The MuJoCo plant's integrator.
    integrator_accuracy : float
        The explicit plant's target accuracy.
    """
    system = make_plant(plant, robot, time_step_s=time_step_s, mujoco_integrator=mujoco_integrator)
    context = system.CreateDefaultContext()
    system.set_initial_state(context, np.zeros(3), np.zeros(3))
    gravity = task_space_dynamics(robot, np.zeros(3), np.zeros(3))[2]
    system.get_tau_input_port().FixValue(context, gravity)
    simulator = Simulator(system, context)
    integrator = None
    if plant == "explicit":
        integrator = explicit_integrator(simulator, time_step_s, integrator_accuracy)
    simulator.Initialize()
    wall, cpu = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(duration_s)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    steps = (
        round(duration_s / time_step_s) if integrator is None else integrator.get_num_steps_taken()
    )
    return PlantAloneTiming(duration_s, steps, wall, cpu)


def time_prototype_alone(
    robot: RobotParams, *, time_step_s: float = 5e-4, duration_s: float = 2.0
) -> PlantAloneTiming:
    """``time_plant_alone`` of the prototype: the cost of Drake's SAP solve with the two ball
    constraints and of the sensor.

    Parameters
    ----------
    robot : RobotParams
        The prototype's description.
    time_step_s, duration_s : float
        The SAP step and the simulated time, s.
    """
    return time_plant_alone(
        robot, plant="prototype", time_step_s=time_step_s, duration_s=duration_s
    )


# -- command line -------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The options of ``rspm run``."""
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
    parser.add_argument(
        "--plant",
        choices=PLANT_KINDS,
        help="override the plant (mujoco needs pip install -e '.[mujoco]')",
    )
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
        targets = [run_directory(args.out, r) for r in runs]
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
    print(f"\nrun folders: {Path(args.out)}")
    return 0


# The run-folder functions are re-exported: ``rspm reproduce`` takes them from here.
__all__ = [
    "CHUNK_S",
    "MIN_EXPLICIT_STEP_S",
    "PlantAloneTiming",
    "RunResult",
    "build_parser",
    "load_run",
    "main",
    "run_directory",
    "save_run",
    "simulate",
    "time_plant_alone",
    "time_prototype_alone",
]
