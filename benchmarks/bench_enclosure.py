"""Benchmark of the rigorous enclosures of Δ = H⁻¹Ĥ against point evaluations.

Prints one table (median of repeats, per cell or per point): the batched Taylor-model
enclosure of D over N cells (N = 256, 2048, 8192; 1.5° x 1.5° x 1.5° x 0.01875 cells of the
phi tube) and of Δ on the per-parameter box (cells of 8 variables, 1.5° x 0.01 per angle, at
the 8 inertia vertices), beside the float value of D at one point per cell from the compiled
kernels (``mismatch_at``) and the compiled kernel's H alone (``task_space_dynamics_batch``),
and the Drake baseline: the tree's mass matrix, bias and gravity projected by the natural orthogonal
complement (``make_tree_model``), per state.

Usage: python benchmarks/bench_enclosure.py [--repeats 3]
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import median_seconds

from rspm_drake.analysis import continuum, enclosure
from rspm_drake.analysis.error_model import scenario_trajectories
from rspm_drake.model import dynamics, kinematics
from rspm_drake.model.multibody import make_tree_model
from rspm_drake.model.params import RobotParams
from rspm_drake.model.uncertainty import UncertaintySet


def run_benchmark(repeats: int = 3) -> list[tuple[str, int, float]]:
    """Rows (case, cells or states per repeat, seconds per cell or state)."""
    params = RobotParams.paper()
    tube = continuum.tube_region(scenario_trajectories()[0], 3.0, 1.5)
    cells = tube.cells(enclosure.MismatchBox.uniform((1.0, 1.0), (0.85, 1.15)), 0.01875)
    centres = np.array([c.centre for c in cells])
    tree = make_tree_model(params)
    rows = []
    for n in (256, 2048, len(cells)):
        part = cells[:n]
        seconds = median_seconds(lambda part=part: enclosure.enclose_cells(params, part), repeats)
        rows.append(("enclosure of D over a cell (Taylor models)", n, seconds / n))
    # the per-parameter box: cells of 8 variables (1.5° x 0.01 per angle), Δ at 8 vertices
    box = enclosure.MismatchBox.per_parameter(UncertaintySet.uniform_box(0.3, 0.15))
    angles = [(1.0, 1.01)] * box.n_coordinates
    wide = [enclosure.Cell.from_bounds(np.array([*c.limits[:3], *angles])) for c in cells[:2048]]
    for n in (256, 2048):
        part = wide[:n]
        seconds = median_seconds(
            lambda part=part: enclosure.enclose_cells(params, part, box), repeats
        )
        rows.append(("enclosure of Δ, 8 variables, 8 vertices", n, seconds / n))
    n = 2048
    seconds = median_seconds(lambda: enclosure.mismatch_at(params, centres[:n]), repeats)
    rows.append(("D at a point (compiled kernels, floats)", n, seconds / n))
    x = np.ascontiguousarray(centres[:n, :3])
    zero = np.zeros_like(x)
    dynamics.task_space_dynamics_batch(params, x[:2], zero[:2])
    seconds = median_seconds(lambda: dynamics.task_space_dynamics_batch(params, x, zero), repeats)
    rows.append(("H, C, G at a state (compiled kernel)", n, seconds / n))
    m = 256
    seconds = median_seconds(
        lambda: [
            tree.projected_dynamics(kinematics.kinematic_state(params, x[k], zero[k]))
            for k in range(m)
        ],
        repeats,
    )
    rows.append(("J^T M J, bias, gravity (Drake tree, complement, state)", m, seconds / m))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = run_benchmark(args.repeats)
    print(f"{'case':48s} {'N':>6s} {'per item':>12s} {'items/s':>10s}")
    for case, n, seconds in rows:
        per = f"{seconds * 1e3:.3f} ms" if seconds >= 1e-4 else f"{seconds * 1e6:.2f} µs"
        print(f"{case:48s} {n:6d} {per:>12s} {1.0 / seconds:10.0f}")


if __name__ == "__main__":
    main()
