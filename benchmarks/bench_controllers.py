"""Benchmark: per-tick cost of each control law and controller system, and scenario wall time.

Prints a table (median of repeats):

1. each law of ``control_laws.py`` called on numpy arrays (the controller's model is the
   upper-bound perturbed robot, the state a typical one along the trajectory);
2. each ``DigitalController`` tick: the periodic discrete update evaluated on a context whose
   inputs are fixed (the law plus the Drake port and state plumbing; the cost of re-fixing
   the input, which forces a fresh evaluation, is measured and subtracted);
3. the wall time of a 12 s scenario (upper bound + noise, PC) on the Drake prototype and on
   the explicit plant, and of the prototype alone under a constant torque for the same time
   (how much of the prototype run is the plant itself), each in a fresh process on glibc's
   malloc and on mimalloc (``rspm_drake.allocator``), side by side.

Targets: controller tick <= 200 us; a 12 s prototype scenario <= 4 s wall.

``python benchmarks/bench_controllers.py [--repeats N] [--duration S] [--scenario-repeats N]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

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


def time_call(fn, calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean time per call of ``fn()`` (s)."""
    fn()  # warm-up (compiled kernels, caches)
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - start) / calls)
    return float(np.median(samples))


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


def scenario_wall_times(duration_s: float, repeats: int) -> dict[str, float]:
    """Median wall time (s) of the upper-bound PC run on each plant, and of the plant alone."""
    from rspm_drake.simulation.run import simulate

    scenario = load_scenario(paper_scenario_path("upper_bound"), "pc")
    times = {}
    for plant in ("prototype", "explicit"):
        walls = []
        for _ in range(repeats):
            result = simulate(scenario, duration_s=duration_s, plant=plant, progress=False)
            walls.append(result.wall_time_s)
        times[plant] = float(np.median(walls))
    times["prototype alone"] = float(
        np.median([prototype_alone_wall(duration_s) for _ in range(repeats)])
    )
    return times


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


def prototype_alone_wall(duration_s: float) -> float:
    """Wall time of the prototype under a constant (gravity-compensating) torque."""
    from rspm_drake.simulation.run import time_prototype_alone

    return time_prototype_alone(RobotParams.paper(), duration_s=duration_s).wall_s


def format_table(laws, ticks, walls, duration_s, repeats) -> str:
    """The printed table; ``walls`` = ``scenario_wall_times_by_allocator``."""
    lines = [
        "per-tick controller cost (median; target <= 200 us per tick)",
        f"{'controller':12s} {'law (numpy) us':>15s} {'LeafSystem tick us':>19s} {'target':>7s}",
    ]
    for kind in LAWS:
        ok = "ok" if ticks[kind] * 1e6 <= TICK_TARGET_US else "MISSED"
        lines.append(f"{kind:12s} {laws[kind] * 1e6:15.1f} {ticks[kind] * 1e6:19.1f} {ok:>7s}")
    lines.append("")
    lines.append(
        f"wall time of a {duration_s:g} s scenario (upper bound + noise, PC; median of "
        f"{repeats}; target <= {SCENARIO_TARGET_S * duration_s / 12.0:g} s on the prototype)"
    )
    names = list(walls)
    header = f"{'plant':18s}" + "".join(
        f" {name + ' s':>14s} {'x real time':>12s}" for name in names
    )
    lines.append(header)
    rows = [key for key in walls[names[0]] if key != "allocator"]
    for row in rows:
        cells = "".join(f" {walls[n][row]:14.2f} {duration_s / walls[n][row]:12.2f}" for n in names)
        lines.append(f"{row:18s}{cells}")
    for name in names:
        w = walls[name]
        lines.append(
            f"{name} (ran on {w['allocator']}): closed-loop extras on the prototype "
            f"(controller, trajectory, noise, loggers, checks) "
            f"{w['prototype'] - w['prototype alone']:.2f} s of {w['prototype']:.2f} s"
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
