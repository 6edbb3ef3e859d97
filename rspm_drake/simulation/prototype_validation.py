"""The experiment of ``rspm validate-prototype``: the runs of the Drake virtual prototype and
of the MuJoCo plant against the explicit model, and the numbers they are compared by.

Four checks, as the paper validates its explicit dynamics against Simscape:

1. **Static** — at seeded random poses in the ±25° cube with random rates, the prototype
   plant's own tree (constraints ignored) projected with the natural orthogonal complement
   S = dq/dx gives J_sigma^T H, J_sigma^T C xdot and J_sigma^T G of Eq. (35)
   (rspm-model.md §4), to 1e-8 relative.
2. **Dynamic** — the same input law, gravity compensation from the explicit model plus
   smooth sinusoidal torques of a few tenths of N·m, drives the prototype (SAP, several time
   steps) and the explicit plant (RK5) for 2 s from rest at home. Measured: the largest
   orientation difference, the loop-closure error, and the energy balance
   E(t) - E(0) - W(t) of both plants (W the motor work).
3. **MuJoCo** — the runs of (2) on the MuJoCo plant (the MJCF export; optional extra
   ``mujoco``, skipped when it is missing), with RK4 and implicitfast, the law evaluated at
   every stage of MuJoCo's integrator or held over each step: orientation difference to the
   explicit run and to the prototype, loop gap, energy balance, orders in the step.
4. **Speed** — wall time of a 12 s closed-loop run of the prototype and of the MuJoCo plant
   with the project's CTC (a Python DigitalController at 1 kHz) in the loop, as a
   real-time factor, and of each plant alone.

``simulate_open_loop`` runs one plant under the input law of (2); ``static_validation``,
``dynamic_validation``, ``mujoco_validation`` and ``realtime_run`` do (1)-(4);
``run_validation`` runs them all into :class:`PrototypeValidationResults`. The targets and
verdicts are in :mod:`rspm_drake.reports.prototype_validation_findings`, the words and the
files in :mod:`rspm_drake.reports.prototype_validation`. ``main`` is one speed run, printed
as JSON (``realtime_run_on`` runs it in a fresh process on a chosen C allocator)::

    python -m rspm_drake.simulation.prototype_validation --controller ctc --plant prototype
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder

from rspm_drake import allocator
from rspm_drake.model import kinematics
from rspm_drake.model.ankle import AnkleParams
from rspm_drake.model.dynamics import kinetic_energy, potential_energy, task_space_dynamics
from rspm_drake.model.params import RobotParams, with_payload
from rspm_drake.model.trajectory import SmoothSinusoid
from rspm_drake.simulation.closed_loop import ClosedLoop, add_closed_loop, make_plant
from rspm_drake.simulation.metrics import error_norm_deg
from rspm_drake.simulation.run import time_plant_alone
from rspm_drake.systems.controllers import DigitalController
from rspm_drake.systems.mujoco_plant import MUJOCO_EXTRA, mujoco_available, run_with_stage_law
from rspm_drake.systems.prototype import make_prototype
from rspm_drake.systems.validation import GravityCompensationExcitation, PdGravityController

# The excitation of the dynamic check: tau_i = G_i(x) + a_i (cos w_i t - cos 2 w_i t).
# It starts at zero with zero slope and has zero mean velocity, so the robot swings around
# home (|phi| ~ 4°, |theta| ~ 16°, |psi| ~ 18° over 2 s) instead of drifting away.
EXCITATION_AMPLITUDES = np.array([0.25, 0.20, 0.15])  # N·m
EXCITATION_FREQUENCIES_HZ = np.array([0.9, 1.3, 1.7])
TIME_STEPS = (2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4)  # s
DURATION_S = 2.0
SAMPLE_PERIOD_S = 1e-3  # the explicit plant is logged (and compared) every 1 ms
EXPLICIT_ACCURACY = 1e-10
STATIC_POSES = 200
STATIC_BOX_DEG = 25.0
# scenarios.md's foot: 1.05 kg at (0, 0.05, -0.05) m in the MP frame, a 0.25 x 0.09 x 0.07 m box.
FOOT = AnkleParams().foot_payload

# The integrators of the MuJoCo check (3).
MUJOCO_VALIDATION_INTEGRATORS = ("rk4", "implicitfast")
# How a MuJoCo run applies the input law: evaluated at every stage of MuJoCo's integrator
# (the ODE of the law applied continuously, as the explicit reference applies it), or held
# over each step, as the plant does inside a diagram (and the prototype).
MUJOCO_LAWS = ("stage", "held")

# The speed check's motion (scenarios.md's plantar/dorsiflexion) and controllers.
SPEED_CONTROLLERS = ("ctc", "pd_gravity")
SPEED_LOG_PERIOD_S = 1e-2
PLANT_ALONE_DURATION_S = 2.0
# The plants of the speed check: name -> (plant kind, MuJoCo integrator).
SPEED_PLANTS = {
    "prototype": ("prototype", "rk4"),
    "mujoco rk4": ("mujoco", "rk4"),
    "mujoco implicitfast": ("mujoco", "implicitfast"),
}


# -- the input law ------------------------------------------------------------------------------
def excitation_torque(t: float) -> np.ndarray:
    """The smooth sinusoidal part of the validation input (N·m), zero at t = 0."""
    w = 2.0 * np.pi * EXCITATION_FREQUENCIES_HZ
    return EXCITATION_AMPLITUDES * (np.cos(w * t) - np.cos(2.0 * w * t))


def cumulative_integral(values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Running integral of samples on an even grid, 3rd-order accurate (0 at t[0]).

    Each interval uses the quadratic through it and one neighbour:
    h/12 (5 f_k + 8 f_k+1 - f_k+2), and h/12 (-f_k-1 + 8 f_k + 5 f_k+1) for the last.

    Raises
    ------
    ValueError
        Fewer than 3 samples, or samples not evenly spaced.
    """
    f = np.asarray(values, dtype=float)
    if len(f) < 3:
        raise ValueError(f"{len(f)} samples; the rule needs at least 3")
    h = float(t[1] - t[0])
    if not np.allclose(np.diff(t), h, rtol=1e-9, atol=1e-12):
        raise ValueError("the samples are not evenly spaced")
    pieces = np.empty(len(f) - 1)
    pieces[:-1] = h / 12.0 * (5.0 * f[:-2] + 8.0 * f[1:-1] - f[2:])
    pieces[-1] = h / 12.0 * (-f[-3] + 8.0 * f[-2] + 5.0 * f[-1])
    return np.concatenate([[0.0], np.cumsum(pieces)])


# -- one open-loop run ----------------------------------------------------------------------------
@dataclass
class OpenLoopRun:
    """Samples of one run. Arrays have one row per sample (times ``t``, s)."""

    plant: str  # "prototype", "explicit", "mujoco <integrator>" (+ ", law at every stage")
    time_step: float  # s (a discrete plant's step; the explicit plant's sample period)
    t: np.ndarray
    x: np.ndarray  # (N, 3) rad
    xdot: np.ndarray  # (N, 3) rad/s
    tau: np.ndarray  # (N, 3) N·m, the torque applied from t on
    energy: np.ndarray  # (N,) J, kinetic + potential
    work: np.ndarray  # (N,) J, motor work since t = 0
    loop_error: np.ndarray | None  # (N,) m (prototype and MuJoCo)
    wall_s: float

    @property
    def energy_residual(self) -> np.ndarray:
        """E(t) - E(0) - W(t) (J): zero for an exact, conservative integration."""
        return self.energy - self.energy[0] - self.work


def simulate_open_loop(
    params: RobotParams,
    *,
    plant: str = "prototype",
    time_step: float = 5e-4,
    duration_s: float = DURATION_S,
    payload=None,
    mujoco_integrator: str = "rk4",
) -> OpenLoopRun:
    """Run one plant from rest at home under gravity compensation + ``excitation_torque``.

    Parameters
    ----------
    params : RobotParams
        The robot; with ``payload`` the explicit plant uses ``with_payload(params, ...)``.
    plant : "prototype", "explicit" or "mujoco"
    time_step : float
        The step of a discrete plant (the prototype's SAP step, MuJoCo's), which holds the
        law over each step (s). The explicit plant (RK5, accuracy 1e-10) is sampled every
        ``SAMPLE_PERIOD_S`` and ignores it.
    duration_s : float
    payload : (mass, com, inertia), optional
        A foot welded to the MP (scenarios.md).
    mujoco_integrator : str
        The MuJoCo plant's integrator.

    Returns
    -------
    OpenLoopRun
        A discrete plant is sampled at every step: its motor work is summed exactly as the
        discrete scheme applies it, W += tau_n · (Theta_{n+1} - Theta_n). The explicit
        plant's work is the running integral of tau · Thetadot (``cumulative_integral``).

    Raises
    ------
    ValueError
        Unknown ``plant``.
    """
    model = params if payload is None else with_payload(params, *payload)
    builder = DiagramBuilder()
    loop = add_closed_loop(
        builder,
        plant=make_plant(
            plant,
            params,
            time_step_s=time_step,
            payload=payload,
            mujoco_integrator=mujoco_integrator,
        ),
        controller=GravityCompensationExcitation(model, excitation_torque),
    )
    if plant == "explicit":
        loop.add_loggers(builder, SAMPLE_PERIOD_S, ("state", "actuated_state", "tau"))
    simulator = Simulator(builder.Build())
    loop.set_initial_state(simulator.get_mutable_context(), np.zeros(3), np.zeros(3))
    if plant == "explicit":
        return _explicit_open_loop(simulator, loop, model, duration_s)
    name = plant if plant == "prototype" else f"mujoco {mujoco_integrator}"
    return _discrete_open_loop(simulator, loop, name, time_step, duration_s)


def _explicit_open_loop(simulator, loop: ClosedLoop, model, duration_s) -> OpenLoopRun:
    integrator = ResetIntegratorFromFlags(simulator, "runge_kutta5", SAMPLE_PERIOD_S)
    integrator.set_target_accuracy(EXPLICIT_ACCURACY)
    wall = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(duration_s)
    wall = time.perf_counter() - wall
    context = simulator.get_context()
    states = loop.loggers["state"].FindLog(context)
    t = states.sample_times()
    s = states.data().T
    theta_dot = loop.loggers["actuated_state"].FindLog(context).data().T[:, 3:]
    tau = loop.loggers["tau"].FindLog(context).data().T
    energy = np.array(
        [
            kinetic_energy(model, s[k, :3], s[k, 3:]) + potential_energy(model, s[k, :3])
            for k in range(len(t))
        ]
    )
    work = cumulative_integral(np.einsum("ij,ij->i", tau, theta_dot), t)
    return OpenLoopRun(
        "explicit", SAMPLE_PERIOD_S, t, s[:, :3], s[:, 3:], tau, energy, work, None, wall
    )


def _discrete_open_loop(simulator, loop: ClosedLoop, name, time_step, duration_s) -> OpenLoopRun:
    context = simulator.get_context()
    prototype, law = loop.plant, loop.controller
    proto_context = prototype.GetMyContextFromRoot(context)
    law_context = law.GetMyContextFromRoot(context)
    steps = round(duration_s / time_step)
    records = np.zeros((steps + 1, 15))
    wall = time.perf_counter()
    simulator.Initialize()
    for n in range(steps + 1):
        if n > 0:
            simulator.AdvanceTo(n * time_step)
        # The context now holds state n at t_n; the update to state n + 1 uses this torque.
        records[n, 0] = context.get_time()
        records[n, 1:7] = prototype.get_state_output_port().Eval(proto_context)
        records[n, 7:10] = prototype.get_actuated_state_output_port().Eval(proto_context)[:3]
        records[n, 10:13] = law.get_tau_output_port().Eval(law_context)
        records[n, 13] = prototype.get_loop_error_output_port().Eval(proto_context)[0]
        records[n, 14] = prototype.mechanical_energy(proto_context)
    wall = time.perf_counter() - wall
    tau = records[:, 10:13]
    work = np.concatenate(
        [[0.0], np.cumsum(np.einsum("ij,ij->i", tau[:-1], np.diff(records[:, 7:10], axis=0)))]
    )
    return OpenLoopRun(
        name,
        time_step,
        records[:, 0],
        records[:, 1:4],
        records[:, 4:7],
        tau,
        records[:, 14],
        work,
        records[:, 13],
        wall,
    )


def orientation_difference(
    reference: OpenLoopRun, run: OpenLoopRun
) -> tuple[np.ndarray, np.ndarray]:
    """Times and max_axis ``|x_run - x_reference|`` (rad) at the samples the two runs share.

    Raises
    ------
    ValueError
        The two runs have no common sample times.
    """
    ratio = run.time_step / reference.time_step
    if ratio >= 1.0:  # every k-th reference sample
        k = round(ratio)
        ref_rows = np.arange(0, len(reference.t), k)
        run_rows = np.arange(len(ref_rows))
    else:
        k = round(1.0 / ratio)
        run_rows = np.arange(0, len(run.t), k)
        ref_rows = np.arange(len(run_rows))
    n = min(len(ref_rows), len(run_rows))
    ref_rows, run_rows = ref_rows[:n], run_rows[:n]
    if not np.allclose(reference.t[ref_rows], run.t[run_rows], atol=1e-9):
        raise ValueError("the two runs have no common sample times")
    diff = np.abs(run.x[run_rows] - reference.x[ref_rows]).max(axis=1)
    return run.t[run_rows], diff


# -- 1. static ------------------------------------------------------------------------------------
def static_validation(
    params: RobotParams,
    *,
    count: int = STATIC_POSES,
    box_deg: float = STATIC_BOX_DEG,
    seed: int = 3,
    payload=None,
) -> dict:
    """NOC projection of the prototype plant's tree vs the explicit Eq. (35), at ``count`` poses.

    The prototype's plant (with its ball constraints, which do not enter the tree's M, bias
    and gravity) is evaluated at q(x), v = S xdot; the largest relative errors of
    S^T M S vs J_sigma^T H, S^T (M Sdot xdot + bias) vs J_sigma^T C xdot and
    -S^T tau_g vs J_sigma^T G are returned (norms over each matrix/vector, relative to the
    explicit value's norm), with the poses' ranges.

    Parameters
    ----------
    params : RobotParams
        The robot (with ``payload``, the explicit terms are those of the prototype's rigid
        bodies, foot included).
    count : int
        Random poses.
    box_deg : float
        Each Euler angle uniform in ±``box_deg``, deg; the rates uniform in ±2 rad/s.
    seed : int
        Seed of the random poses and rates.
    payload : (mass, com, inertia), optional
        A foot welded to the MP (``FOOT``).

    Returns
    -------
    dict
        ``poses``, ``box_deg``, ``seed``, ``payload`` (bool) and the largest relative errors
        ``mass_matrix``, ``coriolis``, ``gravity``.
    """
    rng = np.random.default_rng(seed)
    prototype = make_prototype(params, payload=payload)
    model = prototype.rigid_body_params
    plant, tree = prototype.plant, prototype.tree
    context = plant.CreateDefaultContext()
    limit = np.radians(box_deg)
    errors = np.zeros((count, 3))
    for k in range(count):
        x = rng.uniform(-limit, limit, 3)
        xdot = rng.uniform(-2.0, 2.0, 3)
        state = kinematics.kinematic_state(params, x, xdot)
        s, s_dot_xdot = tree.velocity_map(plant, state)
        plant.SetPositions(context, tree.positions(plant, state))
        plant.SetVelocities(context, s @ xdot)
        mass = s.T @ plant.CalcMassMatrix(context) @ s
        bias = s.T @ (plant.CalcMassMatrix(context) @ s_dot_xdot + plant.CalcBiasTerm(context))
        gravity = -s.T @ plant.CalcGravityGeneralizedForces(context)
        h, c, g = task_space_dynamics(model, x, xdot)
        js = state.J_sigma
        for j, (drake, explicit) in enumerate(
            ((mass, js.T @ h), (bias, js.T @ c @ xdot), (gravity, js.T @ g))
        ):
            errors[k, j] = np.linalg.norm(drake - explicit) / np.linalg.norm(explicit)
    return {
        "poses": count,
        "box_deg": box_deg,
        "seed": seed,
        "payload": payload is not None,
        "mass_matrix": float(errors[:, 0].max()),
        "coriolis": float(errors[:, 1].max()),
        "gravity": float(errors[:, 2].max()),
    }


# -- 2. dynamic -----------------------------------------------------------------------------------
@dataclass
class DynamicValidation:
    """The explicit reference run, the prototype runs and one row of numbers per run."""

    reference: OpenLoopRun
    runs: list[OpenLoopRun]
    rows: list[dict]

    @property
    def reference_row(self) -> dict:
        """The explicit run's numbers: its duration (s), peak ``|x|`` per axis (deg, to 0.1°),
        energy-balance residual max ``|E - E0 - W|`` (mJ), largest ``|W|`` (mJ) and wall time
        (s)."""
        ref = self.reference
        return {
            "duration_s": float(ref.t[-1]),
            "peak_orientation_deg": np.degrees(np.abs(ref.x).max(axis=0)).round(1).tolist(),
            "energy_residual_mJ": float(np.abs(ref.energy_residual).max() * 1e3),
            "max_work_mJ": float(np.abs(ref.work).max() * 1e3),
            "wall_s": ref.wall_s,
        }


def dynamic_validation(
    params: RobotParams,
    *,
    time_steps: Sequence[float] = TIME_STEPS,
    duration_s: float = DURATION_S,
    payload=None,
) -> DynamicValidation:
    """The explicit reference and one prototype run per time step, with a row of numbers each.

    Each row: time step, max orientation difference (deg) over the run, its observed order
    against the next coarser step, max loop-closure error (um), energy-balance residual
    max ``|E - E0 - W|`` (mJ), the largest motor work ``|W|`` (mJ), wall time (s) and steps/s.

    Parameters
    ----------
    params : RobotParams
        The robot.
    time_steps : sequence of float
        The prototype's SAP steps, s (run coarsest first).
    duration_s : float
        Simulated time of each run, s.
    payload : (mass, com, inertia), optional
        A foot welded to the MP, on both plants (:func:`simulate_open_loop`).
    """
    reference = simulate_open_loop(params, plant="explicit", duration_s=duration_s, payload=payload)
    runs, rows = [], []
    for dt in sorted(time_steps, reverse=True):
        run = simulate_open_loop(
            params, plant="prototype", time_step=dt, duration_s=duration_s, payload=payload
        )
        runs.append(run)
        rows.append(_convergence_row(reference, run, rows[-1] if rows else None))
    return DynamicValidation(reference, runs, rows)


def _convergence_row(reference: OpenLoopRun, run: OpenLoopRun, coarser: dict | None) -> dict:
    """One row of the convergence table; the orders against the ``coarser`` row (NaN: none)."""
    _, diff = orientation_difference(reference, run)
    row = {
        "time_step_ms": run.time_step * 1e3,
        "max_orientation_difference_deg": float(np.degrees(diff.max())),
        "order": float("nan"),
        "max_loop_error_um": float(run.loop_error.max() * 1e6),
        "loop_error_order": float("nan"),
        "energy_residual_mJ": float(np.abs(run.energy_residual).max() * 1e3),
        "max_work_mJ": float(np.abs(run.work).max() * 1e3),
        "wall_s": run.wall_s,
        "steps_per_s": (len(run.t) - 1) / run.wall_s,
    }
    if coarser is not None:
        halving = math.log(coarser["time_step_ms"] / row["time_step_ms"])
        for value, order in (
            ("max_orientation_difference_deg", "order"),
            ("max_loop_error_um", "loop_error_order"),
        ):
            row[order] = math.log(coarser[value] / row[value]) / halving
    return row


# -- 3. the MuJoCo plant -----------------------------------------------------------------------
def mujoco_stage_law_run(
    params: RobotParams,
    *,
    time_step: float,
    integrator: str = "rk4",
    duration_s: float = DURATION_S,
    payload=None,
) -> OpenLoopRun:
    """The MuJoCo model under the dynamic check's law, evaluated at every integrator stage.

    ``simulate_open_loop``'s law (gravity compensation + ``excitation_torque``), applied by
    MuJoCo's control callback (``mujoco_plant.run_with_stage_law``); sampled at every step.
    The motor work is the running integral of tau · Thetadot (``cumulative_integral``).

    Parameters
    ----------
    params : RobotParams
        The robot.
    time_step : float
        MuJoCo's step, s.
    integrator : str
        MuJoCo's integrator (``MUJOCO_VALIDATION_INTEGRATORS``).
    duration_s : float
        Simulated time, s.
    payload : (mass, com, inertia), optional
        A foot welded to the MP.
    """
    plant = make_plant(
        "mujoco", params, time_step_s=time_step, payload=payload, mujoco_integrator=integrator
    )
    model = plant.rigid_body_params

    def law(t, x, xdot):
        return task_space_dynamics(model, x, xdot)[2] + excitation_torque(t)

    run = run_with_stage_law(plant, law, duration_s)
    work = cumulative_integral(np.einsum("ij,ij->i", run.tau, run.theta_dot), run.t)
    return OpenLoopRun(
        f"mujoco {integrator}, law at every stage",
        time_step,
        run.t,
        run.x,
        run.xdot,
        run.tau,
        run.energy,
        work,
        run.loop_gap,
        run.wall_s,
    )


@dataclass
class MujocoValidation:
    """The MuJoCo runs of the dynamic check: one row per integrator, law and time step.

    Each row is a ``dynamic_validation`` row (against the explicit reference; the orders
    against the next coarser step of the same integrator and law) with ``integrator``,
    ``law`` ("stage" or "held") and ``max_difference_to_prototype_deg`` (against the
    prototype's run at the same step, NaN when there is none). ``skipped`` says why there
    are no rows (mujoco is not installed), else "".
    """

    rows: list[dict]
    skipped: str = ""


def mujoco_validation(
    params: RobotParams,
    reference: OpenLoopRun,
    prototype_runs: Sequence[OpenLoopRun] = (),
    *,
    time_steps: Sequence[float] = TIME_STEPS,
    duration_s: float = DURATION_S,
    integrators: Sequence[str] = MUJOCO_VALIDATION_INTEGRATORS,
) -> MujocoValidation:
    """The dynamic check on the MuJoCo plant, each integrator with each law of ``MUJOCO_LAWS``.

    ``reference`` is the explicit run (``dynamic_validation(...).reference``) and
    ``prototype_runs`` the prototype's runs of the same law, by time step. Without the
    ``mujoco`` package: no rows, and ``skipped`` says so.

    Parameters
    ----------
    params : RobotParams
        The robot.
    reference : OpenLoopRun
        The explicit run the orientation differences are taken against.
    prototype_runs : sequence of OpenLoopRun
        The prototype's runs; a MuJoCo run with no prototype run at its step gets NaN as
        ``max_difference_to_prototype_deg``.
    time_steps : sequence of float
        MuJoCo's steps, s (run coarsest first).
    duration_s : float
        Simulated time of each run, s.
    integrators : sequence of str
        MuJoCo's integrators.
    """
    if not mujoco_available():
        return MujocoValidation([], f"mujoco is not installed ({MUJOCO_EXTRA})")
    prototype_at = {run.time_step: run for run in prototype_runs}
    rows = []
    for integrator in integrators:
        for law in MUJOCO_LAWS:
            coarser = None
            for dt in sorted(time_steps, reverse=True):
                options = dict(time_step=dt, duration_s=duration_s)
                if law == "stage":
                    run = mujoco_stage_law_run(params, integrator=integrator, **options)
                else:
                    run = simulate_open_loop(
                        params, plant="mujoco", mujoco_integrator=integrator, **options
                    )
                row = _convergence_row(reference, run, coarser)
                rows.append(
                    {
                        "integrator": integrator,
                        "law": law,
                        **row,
                        "max_difference_to_prototype_deg": _difference_deg(
                            prototype_at.get(dt), run
                        ),
                    }
                )
                coarser = row
    return MujocoValidation(rows)


def _difference_deg(reference: OpenLoopRun | None, run: OpenLoopRun) -> float:
    """max ``|x_run - x_reference|`` (deg) over the shared samples; NaN without a reference."""
    if reference is None:
        return float("nan")
    return float(np.degrees(orientation_difference(reference, run)[1].max()))


# -- 4. speed ------------------------------------------------------------------------------------
def _speed_closed_loop(params, controller: str, trajectory, time_step, plant="prototype"):
    """``plant`` with a 1 kHz Python controller; its state logged every 10 ms."""
    if controller == "ctc":
        law, desired = DigitalController("ctc", params), trajectory
    else:  # its desired motion is evaluated inside
        law, desired = PdGravityController(params, trajectory), None
    builder = DiagramBuilder()
    kind, integrator = SPEED_PLANTS[plant]
    loop = add_closed_loop(
        builder,
        plant=make_plant(kind, params, time_step_s=time_step, mujoco_integrator=integrator),
        controller=law,
        trajectory=desired,
    )
    loop.add_loggers(builder, SPEED_LOG_PERIOD_S, ("state",))
    return builder.Build(), loop.loggers["state"]


def realtime_run(
    params: RobotParams,
    *,
    duration_s: float = 12.0,
    time_step: float = 5e-4,
    repeats: int = 3,
    controller: str = "ctc",
    plant: str = "prototype",
) -> dict:
    """Wall and CPU time of a closed-loop run: a plant + a 1 kHz Python controller.

    The desired motion is the plantar/dorsiflexion of scenarios.md (phi: 20°, 0.25 Hz,
    1 s smooth start). ``controller``: "ctc" = the project's ``DigitalController("ctc")``
    (Table III gains) fed by ``DesiredTrajectorySource``; "pd_gravity" = the lean
    ``PdGravityController``. ``plant``: a name of ``SPEED_PLANTS`` (the prototype, or MuJoCo
    with one of its integrators). Also measured: the plant alone at a constant torque (for
    the prototype the SAP solve and Drake's stepping, no Python per step), to show where the
    time goes.

    Parameters
    ----------
    params : RobotParams
        The robot of the plant and of the controller.
    duration_s : float
        Simulated time of each repeat, s.
    time_step : float
        The plant's step, s.
    repeats : int
        Runs timed; the medians are reported.
    controller : str
        "ctc" or "pd_gravity" (``SPEED_CONTROLLERS``).
    plant : str
        A name of ``SPEED_PLANTS``.

    Returns
    -------
    dict
        The allocator, the case, the wall times of each repeat and their median, the median
        CPU time, the real-time factors (wall and CPU), the largest tracking error (deg) and
        the plant alone's CPU time per step (µs) and share of the run's.

    Raises
    ------
    ValueError
        Unknown ``controller`` or ``plant``.
    """
    if controller not in SPEED_CONTROLLERS:
        raise ValueError(f"controller = {controller!r}; expected 'ctc' or 'pd_gravity'")
    if plant not in SPEED_PLANTS:
        raise ValueError(f"plant = {plant!r}; expected one of {list(SPEED_PLANTS)}")
    trajectory = SmoothSinusoid(axis=0, amplitude=np.radians(20.0), frequency_hz=0.25)
    walls, cpus, errors = [], [], []
    for _ in range(repeats):
        diagram, log = _speed_closed_loop(params, controller, trajectory, time_step, plant)
        simulator = Simulator(diagram)
        simulator.Initialize()
        wall, cpu = time.perf_counter(), time.process_time()
        simulator.AdvanceTo(duration_s)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
        data = log.FindLog(simulator.get_context())
        x_d = trajectory.evaluate(data.sample_times())[0]
        errors.append(float(error_norm_deg(data.data()[:3].T, x_d).max()))
    kind, integrator = SPEED_PLANTS[plant]
    alone = time_plant_alone(
        params,
        plant=kind,
        time_step_s=time_step,
        duration_s=PLANT_ALONE_DURATION_S,
        mujoco_integrator=integrator,
    ).cpu_s_per_step
    median, median_cpu = float(np.median(walls)), float(np.median(cpus))
    return {
        "allocator": allocator.active(),
        "controller": controller,
        "plant": plant,
        "duration_s": duration_s,
        "time_step_ms": time_step * 1e3,
        "repeats": repeats,
        "wall_s": walls,
        "median_wall_s": median,
        "median_cpu_s": median_cpu,
        "realtime_factor": duration_s / median,
        "realtime_factor_cpu": duration_s / median_cpu,
        "max_tracking_error_deg": max(errors),
        "plant_alone_us_per_step": alone * 1e6,  # CPU time
        "plant_alone_share": alone * round(duration_s / time_step) / median_cpu,
    }


def realtime_run_on(
    name: str, *, duration_s, time_step, repeats, controller, plant="prototype"
) -> dict:
    """``realtime_run`` on the paper's robot in a fresh process on allocator ``name``
    (this module's ``main``).

    Parameters
    ----------
    name : str
        The C allocator of the fresh process (``rspm_drake.allocator``).
    duration_s, time_step, repeats, controller, plant
        As :func:`realtime_run`'s.

    Returns
    -------
    dict
        :func:`realtime_run`'s record, read from the process's JSON.

    Raises
    ------
    RuntimeError
        The process failed or printed no JSON.
    """
    args = [
        "-m",
        "rspm_drake.simulation.prototype_validation",
        "--controller",
        controller,
        "--plant",
        plant,
    ]
    args += ["--time-step", time_step, "--duration", duration_s, "--repeats", repeats]
    return allocator.run_json(args, name)


def _speed_runs(params, controllers, plants, time_steps, allocators, **options) -> list[dict]:
    """One speed run per controller, plant and step: here, or once per allocator in a fresh
    process."""
    runs = []
    for controller in controllers:
        for plant in plants:
            for dt in time_steps:
                case = dict(options, time_step=dt, controller=controller, plant=plant)
                if allocators is None:
                    runs.append(realtime_run(params, **case))
                else:
                    runs += [realtime_run_on(name, **case) for name in allocators]
    return runs


# -- all four checks -----------------------------------------------------------------------------
@dataclass
class PrototypeValidationResults:
    """The numbers of checks 1-4, as ``run_validation`` measured them.

    ``static_rows``: one ``static_validation`` row for the nominal robot and one with the
    foot; ``dynamic``: the explicit reference and the prototype runs by time step;
    ``foot``: the prototype at 0.5 ms with the foot welded to the MP (and its own explicit
    reference); ``mujoco``: the MuJoCo runs (or why they were skipped); ``realtime``: one
    ``realtime_run`` record per speed run.
    """

    static_rows: list[dict]
    dynamic: DynamicValidation
    foot: DynamicValidation
    mujoco: MujocoValidation
    realtime: list[dict]


def run_validation(
    params: RobotParams,
    *,
    time_steps: Sequence[float] = TIME_STEPS,
    duration_s: float = DURATION_S,
    static_count: int = STATIC_POSES,
    realtime_duration_s: float = 12.0,
    realtime_repeats: int = 3,
    realtime_time_steps: Sequence[float] = (5e-4, 1e-3),
    realtime_controllers: Sequence[str] = SPEED_CONTROLLERS,
    realtime_allocators: Sequence[str] | None = None,
    realtime_plants: Sequence[str] | None = None,
    mujoco_integrators: Sequence[str] = MUJOCO_VALIDATION_INTEGRATORS,
) -> PrototypeValidationResults:
    """Run checks 1-4 on ``params``.

    Parameters
    ----------
    params : RobotParams
    time_steps : sequence of float
        The prototype's and the MuJoCo plant's steps in the dynamic checks (2, 3), s.
    duration_s : float
        Simulated time of each dynamic run, s.
    static_count : int
        Poses of the static check (1), with and without the foot.
    realtime_duration_s, realtime_repeats, realtime_time_steps, realtime_controllers
        The speed runs (4): simulated time (s), repeats, plant steps (s) and controllers.
    realtime_allocators : sequence of str, optional
        Run each speed case once in a fresh process on each of these C allocators (e.g.
        ("system", "mimalloc"), the paper's robot); None: in this process, on ``params``.
    realtime_plants : sequence of str, optional
        Names of ``SPEED_PLANTS``; default: every one that can be built (MuJoCo's only when
        the mujoco package is installed).
    mujoco_integrators : sequence of str
        The MuJoCo check's integrators (3), each run at ``time_steps``.

    Returns
    -------
    PrototypeValidationResults
    """
    static_rows = [
        static_validation(params, count=static_count),
        static_validation(params, count=static_count, payload=FOOT),
    ]
    dynamic = dynamic_validation(params, time_steps=time_steps, duration_s=duration_s)
    foot = dynamic_validation(params, time_steps=(5e-4,), duration_s=duration_s, payload=FOOT)
    mujoco = mujoco_validation(
        params,
        dynamic.reference,
        dynamic.runs,
        time_steps=time_steps,
        duration_s=duration_s,
        integrators=mujoco_integrators,
    )
    if realtime_plants is None:
        realtime_plants = [
            name
            for name, (kind, _) in SPEED_PLANTS.items()
            if kind != "mujoco" or not mujoco.skipped
        ]
    speed = dict(duration_s=realtime_duration_s, repeats=realtime_repeats)
    realtime = _speed_runs(
        params,
        realtime_controllers,
        realtime_plants,
        realtime_time_steps,
        realtime_allocators,
        **speed,
    )
    return PrototypeValidationResults(static_rows, dynamic, foot, mujoco, realtime)


# -- one speed run, from the command line ----------------------------------------------------------
def add_speed_arguments(parser) -> None:
    """The options of one speed run (``realtime_run``) on ``parser`` (or an argument group)."""
    parser.add_argument("--controller", default="ctc", choices=SPEED_CONTROLLERS)
    parser.add_argument("--plant", default="prototype", choices=list(SPEED_PLANTS))
    parser.add_argument("--time-step", type=float, default=5e-4, help="plant step (s)")
    parser.add_argument("--duration", type=float, default=12.0, help="simulated time (s)")
    parser.add_argument("--repeats", type=int, default=3)


def speed_run_from_arguments(params: RobotParams, args: argparse.Namespace) -> dict:
    """``realtime_run`` of ``params`` with the options of ``add_speed_arguments``."""
    return realtime_run(
        params,
        duration_s=args.duration,
        time_step=args.time_step,
        repeats=args.repeats,
        controller=args.controller,
        plant=args.plant,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """One speed run of the paper's robot in this process, printed as JSON; 0 when printed."""
    parser = argparse.ArgumentParser(
        prog="python -m rspm_drake.simulation.prototype_validation",
        description="One speed run of rspm validate-prototype (check 4), printed as JSON.",
    )
    add_speed_arguments(parser)
    args = parser.parse_args(argv)
    print(json.dumps(speed_run_from_arguments(RobotParams.paper(), args)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
