"""Benchmark of the batch engine against the diagram engine on the same 12 s runs.

Prints one table (median of repeats, one process, wall time per run): the batch engine
(``rspm_drake.simulation.batch``, RK4 with 1 and 2 steps per period), the Drake diagram on
the explicit plant (``simulate(plant="explicit")``) and, when the ``mujoco`` extra is
installed, the same closed loop on MuJoCo; times real time and the speed-up over the
diagram; and the engines' largest difference in max ‖e‖ and in x, and RK4's own error (1 step
per period against 8).

Usage: python benchmarks/bench_batch.py [--repeats 3] [--controller pc] [--file upper_bound]
"""

from __future__ import annotations

import argparse
import importlib.util

import numpy as np
from timing import median_seconds

from rspm_drake.simulation.batch import simulate_batch
from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path

TARGET_MS = 120.0  # per 12 s run per core (>= 100x real time)
TARGET_SPEEDUP = 20.0  # over the diagram on the explicit plant


def _error(result) -> np.ndarray:
    return np.degrees(np.linalg.norm(result.x_d - result.x, axis=1))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--controller", default="pc")
    parser.add_argument("--file", default="upper_bound", help="a shipped scenario file")
    args = parser.parse_args()
    scenario = load_scenario(paper_scenario_path(args.file), args.controller)
    duration = scenario.duration_s
    simulate_batch(scenario, duration_s=0.01)  # compile (cached on disk afterwards)
    engines = {
        "batch, RK4 1 step/period": lambda: simulate_batch(scenario, substeps=1),
        "batch, RK4 2 steps/period": lambda: simulate_batch(scenario, substeps=2),
        "diagram, explicit plant": lambda: simulate(scenario, plant="explicit", progress=False),
    }
    if importlib.util.find_spec("mujoco") is not None:
        engines["diagram, MuJoCo plant"] = lambda: simulate(
            scenario, plant="mujoco", progress=False
        )
    times, results = {}, {}
    for name, run in engines.items():
        results[name] = run()
        times[name] = median_seconds(run, args.repeats)
    diagram_s = times["diagram, explicit plant"]
    print(f"{scenario.run_name}, {duration:g} s simulated, median of {args.repeats}")
    print(f"{'engine':30s} {'ms/run':>9s} {'x real time':>11s} {'vs diagram':>10s}")
    for name, seconds in times.items():
        print(f"{name:30s} {1e3 * seconds:9.1f} {duration / seconds:11.1f} "
              f"{diagram_s / seconds:10.1f}")  # fmt: skip
    reference = results["diagram, explicit plant"]
    batch = results["batch, RK4 1 step/period"]
    fine = simulate_batch(scenario, substeps=8)
    print(f"max ‖e‖: diagram {_error(reference).max():.6f}°, batch {_error(batch).max():.6f}° "
          f"(difference {abs(_error(reference).max() - _error(batch).max()):.2e}°)")  # fmt: skip
    print(f"max |x_batch - x_diagram| = {np.degrees(np.abs(batch.x - reference.x).max()):.2e}°; "
          f"RK4 1 vs 8 steps: {np.degrees(np.abs(batch.x - fine.x).max()):.2e}°")  # fmt: skip
    batch_ms = 1e3 * times["batch, RK4 1 step/period"]
    speedup = diagram_s / times["batch, RK4 1 step/period"]
    fast = "ok" if batch_ms <= TARGET_MS else "MISSED"
    ahead = "ok" if speedup >= TARGET_SPEEDUP else "MISSED"
    print(f"targets: <= {TARGET_MS:g} ms per run: {fast}; >= {TARGET_SPEEDUP:g}x the diagram: "
          f"{ahead}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
