"""Benchmark: per-tick cost of each control law and controller system, and scenario wall time.

Prints a table (median of repeats):

1. each law of ``control_laws.py`` called on numpy arrays (the controller's model is the
   upper-bound perturbed robot, the state a typical one along the trajectory);
2. each ``DigitalController`` tick: the periodic discrete update evaluated on a context whose
   inputs are fixed (the law plus the Drake port and state plumbing; the cost of re-fixing
   the input, which forces a fresh evaluation, is measured and subtracted);
3. the wall time of a 12 s scenario (upper bound + noise, PC: a 1 kHz Python controller)
   on the Drake prototype, on the explicit plant and on MuJoCo (RK4 and implicitfast; when
   the ``mujoco`` extra is installed), and of each plant alone under a constant torque
   (how much of a run is the plant itself), each in a fresh process on glibc's malloc and
   on mimalloc (``rspm_drake.allocator``), side by side.

Targets: controller tick <= 200 us; a 12 s prototype scenario <= 4 s wall.

``python benchmarks/bench_controllers.py [--repeats N] [--duration S] [--scenario-repeats N]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from timing import time_call

from rspm_drake import allocator
from rspm_drake.control.laws import LAWS, Desired
from rspm_drake.model.params import RobotParams, perturbed
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path
from rspm_drake.systems.controllers import DigitalController

TICK_TARGET_US = 200.0
SCENARIO_TARGET_S = 4.0


def _law_inputs():
    model = perturbed(RobotParams.paper(), 1.3, 1.15)
    x = np.radians([12.0, 0.4, -0.3])
    xdot = np.array([0.35, 0.01, -0.02])
    desired = Desired(
        np.radians([12.3, 0.0, 0.0]), np.array([0.34, 0.0, 0.0]), np.array([-1.2, 0, 0])
    )
    return model, x, xdot, desired


def _started_tde_state(model, x, xdot, desired):
    law = LAWS["smc_tde"]
    _, state = law(
        model, law.gains_type(), x - 3e-4, xdot * 0.99, desired, law.initial_state(), 1e-3
    )
    return state


def law_costs(calls: int, repeats: int) -> dict[str, float]:
    """Time per call (s) of each law of ``control.laws`` on numpy arrays, by kind."""
    model, x, xdot, desired = _law_inputs()
    costs = {}
    for kind, law in LAWS.items():
        gains = law.gains_type()
        state = law.initial_state()
        if kind == "smc_tde":  # a started TDE (its state after one tick), the steady case
            state = _started_tde_state(model, x, xdot, desired)
        costs[kind] = time_call(
            lambda law=law, gains=gains, state=state: law(
                model, gains, x, xdot, desired, state, 1e-3
            ),
            calls,
            repeats,
        )
    return costs


def system_tick_costs(calls: int, repeats: int) -> dict[str, float]:
    """Time per tick (s) of each ``DigitalController``'s discrete update, by kind."""
    model, x, xdot, desired = _law_inputs()
    costs = {}
    for kind in LAWS:
        controller = DigitalController(kind, model)
        context = controller.CreateDefaultContext()
        controller.get_state_input_port().FixValue(context, np.concatenate([x, xdot]))
        controller.get_desired_input_port().FixValue(context, np.concatenate(desired))
        if kind == "smc_tde":
            controller.set_internal_state(context, _started_tde_state(model, x, xdot, desired))
        port, value = controller.get_state_input_port(), np.concatenate([x, xdot])

        def tick(c=controller, ctx=context, port=port, value=value):
            port.FixValue(ctx, value)  # invalidates the cached update, as a new sample would
            c.EvalUniquePeriodicDiscreteUpdate(ctx)

        def fix_only(ctx=context, port=port, value=value):
            port.FixValue(ctx, value)

        costs[kind] = time_call(tick, calls, repeats) - time_call(fix_only, calls, repeats)
    return costs


# The plants timed side by side: name -> (plant kind, MuJoCo integrator); MuJoCo only when
# the mujoco extra is installed.
PLANTS = {
    "prototype": ("prototype", "rk4"),
    "explicit": ("explicit", "rk4"),
    "mujoco rk4": ("mujoco", "rk4"),
    "mujoco implicitfast": ("mujoco", "implicitfast"),
}
ALONE_DURATION_S = 2.0  # the plant alone drifts off its unstable equilibrium at home


def available_plants() -> list[str]:
    """The names of ``PLANTS`` this environment can build."""
    from rspm_drake.systems.mujoco_plant import mujoco_available

    return [name for name, (kind, _) in PLANTS.items() if kind != "mujoco" or mujoco_available()]


def _with_plant(scenario, name: str):
    kind, integrator = PLANTS[name]
    plant = dataclasses.replace(scenario.plant, kind=kind, mujoco_integrator=integrator)
    return scenario.replace(plant=plant)


def scenario_wall_times(duration_s: float, repeats: int) -> dict[str, dict]:
    """Median wall times (s) of the upper-bound PC run on each plant, and of each plant alone.

    Returns ``{"scenario": {plant: wall_s}, "alone": {plant: {"wall_s", "cpu_us_per_step"}}}``;
    the plant alone is stepped ``ALONE_DURATION_S`` at home under its gravity-compensating
    torque (``time_plant_alone``).
    """
    from rspm_drake.simulation.run import simulate, time_plant_alone

    scenario = load_scenario(paper_scenario_path("upper_bound"), "pc")
    walls, alone = {}, {}
    for name in available_plants():
        run = _with_plant(scenario, name)
        results = [simulate(run, duration_s=duration_s, progress=False) for _ in range(repeats)]
        walls[name] = float(np.median([result.wall_time_s for result in results]))
        kind, integrator = PLANTS[name]
        timings = [
            time_plant_alone(
                RobotParams.paper(),
                plant=kind,
                duration_s=ALONE_DURATION_S,
                mujoco_integrator=integrator,
            )
            for _ in range(repeats)
        ]
        alone[name] = {
            "wall_s": float(np.median([t.wall_s for t in timings])),
            "cpu_us_per_step": float(np.median([t.cpu_s_per_step for t in timings])) * 1e6,
        }
    return {"scenario": walls, "alone": alone}


def scenario_wall_times_by_allocator(duration_s: float, repeats: int) -> dict[str, dict]:
    """``scenario_wall_times`` in a fresh process on each allocator (system, mimalloc).

    Each entry also names the allocator the child really ran on (``allocator.active``).
    """
    results = {}
    for name in ("system", "mimalloc"):
        args = [str(Path(__file__).resolve()), "--walls-only"]
        args += ["--duration", duration_s, "--scenario-repeats", repeats]
        results[name] = allocator.run_json(args, name)
    return results


def format_table(laws, ticks, walls, duration_s, repeats) -> str:
    """The printed table; ``walls`` = ``scenario_wall_times_by_allocator``."""
    lines = [
        "per-tick controller cost (median; target <= 200 us per tick)",
        f"{'controller':12s} {'law (numpy) us':>15s} {'LeafSystem tick us':>19s} {'target':>7s}",
    ]
    for kind in LAWS:
        ok = "ok" if ticks[kind] * 1e6 <= TICK_TARGET_US else "MISSED"
        lines.append(f"{kind:12s} {laws[kind] * 1e6:15.1f} {ticks[kind] * 1e6:19.1f} {ok:>7s}")
    names = list(walls)
    lines += [
        "",
        f"wall time of a {duration_s:g} s scenario (upper bound + noise, PC with its 1 kHz "
        f"Python controller; median of {repeats}; target <= "
        f"{SCENARIO_TARGET_S * duration_s / 12.0:g} s on the prototype)",
        f"{'plant':20s}" + "".join(f" {name + ' s':>14s} {'x real time':>12s}" for name in names),
    ]
    for plant in walls[names[0]]["scenario"]:
        cells = "".join(
            f" {walls[n]['scenario'][plant]:14.2f} {duration_s / walls[n]['scenario'][plant]:12.2f}"
            for n in names
        )
        lines.append(f"{plant:20s}{cells}")
    lines += [
        "",
        f"the plant alone: {ALONE_DURATION_S:g} s at home under its gravity-compensating torque, "
        "no controller (median)",
        f"{'plant':20s}"
        + "".join(f" {name + ' us/step':>18s} {'x real time':>12s}" for name in names),
    ]
    for plant in walls[names[0]]["alone"]:
        cells = "".join(
            f" {walls[n]['alone'][plant]['cpu_us_per_step']:18.1f} "
            f"{ALONE_DURATION_S / walls[n]['alone'][plant]['wall_s']:12.2f}"
            for n in names
        )
        lines.append(f"{plant:20s}{cells}")
    lines.append("(us/step is CPU time; the explicit plant's steps are its RK3's, max 0.5 ms)")
    for name in names:
        w = walls[name]
        closed, alone = w["scenario"]["prototype"], w["alone"]["prototype"]["wall_s"]
        lines.append(
            f"{name} (ran on {w['allocator']}): closed-loop extras on the prototype "
            f"(controller, trajectory, noise, loggers, checks) "
            f"{closed - alone * duration_s / ALONE_DURATION_S:.2f} s of {closed:.2f} s"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the table (or, with --walls-only, this process's wall times as JSON)."""
    parser = argparse.ArgumentParser(prog="bench_controllers", description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="repeats for the per-tick costs")
    parser.add_argument("--scenario-repeats", type=int, default=3, help="repeats per scenario")
    parser.add_argument("--duration", type=float, default=12.0, help="scenario duration (s)")
    parser.add_argument("--calls", type=int, default=2000, help="calls per repeat")
    parser.add_argument(
        "--walls-only",
        action="store_true",
        help="only the scenario wall times in this process, printed as JSON",
    )
    args = parser.parse_args(argv)
    if args.walls_only:
        walls = scenario_wall_times(args.duration, args.scenario_repeats)
        print(json.dumps({**walls, "allocator": allocator.active()}))
        return 0
    laws = law_costs(args.calls, args.repeats)
    ticks = system_tick_costs(args.calls, args.repeats)
    walls = scenario_wall_times_by_allocator(args.duration, args.scenario_repeats)
    print(format_table(laws, ticks, walls, args.duration, args.scenario_repeats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
