"""Benchmark of the explicit dynamics against the Drake MultibodyPlant baseline.

Prints one table (median of repeats, microseconds per state and states per second):
(a) one ``task_space_dynamics`` call; (b) ``task_space_dynamics_batch`` per state at
N = 1, 100, 10 000; (c) the Drake baseline a Drake user would write: the tree's
SetPositions/SetVelocities + CalcMassMatrix + CalcBiasTerm + CalcGravityGeneralizedForces
and the natural-orthogonal-complement projection, per state (with and without computing S).

Usage: python benchmarks/bench_dynamics.py [--repeats 7]
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import median_seconds

from rspm_drake.model import dynamics, kinematics
from rspm_drake.model.multibody import make_tree_model
from rspm_drake.model.params import RobotParams


def run_benchmark(repeats: int = 7, seed: int = 0) -> list[tuple[str, int, float]]:
    """Rows (case, states per repeat, seconds per state)."""
    params = RobotParams.paper()
    rng = np.random.default_rng(seed)
    xs = np.radians(rng.uniform(-25, 25, (10_000, 3)))
    xds = rng.uniform(-1, 1, (10_000, 3))
    dynamics.task_space_dynamics_batch(params, xs[:2], xds[:2])  # compile outside the timing
    rows = []

    n_single = 2000

    def single_calls():
        for s in range(n_single):
            dynamics.task_space_dynamics(params, xs[s], xds[s])

    rows.append(
        ("task_space_dynamics, one call", 1, median_seconds(single_calls, repeats) / n_single)
    )

    for n in (1, 100, 10_000):
        loops = max(1, 2000 // n)

        def batch(n=n, loops=loops):
            for _ in range(loops):
                dynamics.task_space_dynamics_batch(params, xs[:n], xds[:n])

        rows.append(
            (
                f"task_space_dynamics_batch, N = {n}",
                n,
                median_seconds(batch, repeats) / (n * loops),
            )
        )

    model = make_tree_model(params)
    plant, context = model.plant, model.context
    n_drake = 300
    states = [kinematics.kinematic_state(params, xs[s], xds[s]) for s in range(n_drake)]
    maps = [model.tree.velocity_map(plant, st) for st in states]
    positions = [model.tree.positions(plant, st) for st in states]

    def drake_calls_only():
        for s in range(n_drake):
            sm, sdot_xdot = maps[s]
            plant.SetPositions(context, positions[s])
            plant.SetVelocities(context, sm @ states[s].xdot)
            mass = plant.CalcMassMatrix(context)
            bias = plant.CalcBiasTerm(context)
            tau_g = plant.CalcGravityGeneralizedForces(context)
            sm.T @ mass @ sm, sm.T @ (mass @ sdot_xdot + bias), -sm.T @ tau_g

    def drake_with_noc():
        for s in range(n_drake):
            model.projected_dynamics(kinematics.kinematic_state(params, xs[s], xds[s]))

    rows.append(("Drake tree M, bias, gravity + NOC (S given) = baseline", 1,
                 median_seconds(drake_calls_only, repeats) / n_drake))  # fmt: skip
    rows.append(("Drake tree M, bias, gravity + NOC (S computed)", 1,
                 median_seconds(drake_with_noc, repeats) / n_drake))  # fmt: skip
    return rows


def print_table(rows) -> None:
    # The fair Drake baseline is the tree's own work with S given: computing S through this
    # project's Python kinematic_state (~75 us, copies and a dataclass) would flatter us.
    baseline = rows[-2][2]
    print(f"{'case':<56} {'us/state':>10} {'states/s':>12} {'vs Drake':>9}")
    for name, _, seconds in rows:
        print(
            f"{name:<56} {seconds * 1e6:>10.2f} {1 / seconds:>12,.0f} {baseline / seconds:>8.1f}x"
        )
    print("targets: one call <= 100 us; batch >= 1,000,000 states/s at N = 10 000 and >= 10x "
          "cheaper per state than the Drake baseline")  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    print_table(run_benchmark(args.repeats))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
