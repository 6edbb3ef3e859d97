"""Benchmark of the batch engine against the diagram engine on the same 12 s runs.

Prints two tables. Speed (median of repeats, one process, wall time per run): the batch
engine (``rspm_drake.simulation.batch``) with each of its Runge-Kutta schemes at one step
per period (and RK4 at two), the Drake diagram on the explicit plant
(``simulate(plant="explicit")``) and, when the ``mujoco`` extra is installed, the same
closed loop on MuJoCo; times real time and the speed-up over the diagram. Accuracy: for
each law on the Table IV runs (and the disturbance and ankle runs with the PC), each
scheme's largest difference in x from the diagram's error-controlled integration, against
the 1e-4 deg a cheaper scheme must meet to be the default.

Usage: python benchmarks/bench_batch.py [--repeats 3] [--controller pc] [--file upper_bound]
       [--no-accuracy]
"""

from __future__ import annotations

import argparse
import functools
import importlib.util

import numpy as np
from timing import median_seconds

from rspm_drake.simulation.batch import DEFAULT_INTEGRATOR, INTEGRATORS, simulate_batch
from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path

TARGET_REAL_TIME = 200.0  # x real time per core on the 12 s upper-bound PC run
TARGET_SPEEDUP = 20.0  # over the diagram on the explicit plant
ACCURACY_DEG = 1e-4  # a scheme's largest difference in x from the diagram, every run
ACCURACY_RUNS = (
    ("upper_bound", "ctc"), ("upper_bound", "smc"), ("upper_bound", "smc_tde"),
    ("upper_bound", "pc"), ("lower_bound", "pc"), ("disturbance", "pc"),
    ("ankle_case1", "pc_rlpm"), ("ankle_case3_uncertain", "pc_rlpm"),
)  # fmt: skip


def _max_difference_deg(a, b) -> float:
    n = min(len(a.x), len(b.x))
    return float(np.degrees(np.abs(a.x[:n] - b.x[:n]).max()))


def speed_table(scenario, repeats: int) -> None:
    """Wall time per run of each engine, x real time, and the speed-up over the diagram."""
    duration = scenario.duration_s
    engines = {
        f"batch, {name} 1 step/period": functools.partial(simulate_batch, scenario, integrator=name)
        for name in INTEGRATORS
    }
    engines["batch, rk4 2 steps/period"] = functools.partial(simulate_batch, scenario, substeps=2)
    plants = ["explicit"] + (["mujoco"] if importlib.util.find_spec("mujoco") else [])
    for plant in plants:
        label = "explicit plant" if plant == "explicit" else "MuJoCo plant"
        engines[f"diagram, {label}"] = functools.partial(
            simulate, scenario, plant=plant, progress=False
        )
    for name in INTEGRATORS:  # compile (cached on disk afterwards)
        simulate_batch(scenario, duration_s=0.01, integrator=name)
    times = {name: median_seconds(run, repeats) for name, run in engines.items()}
    diagram_s = times["diagram, explicit plant"]
    print(f"{scenario.run_name}, {duration:g} s simulated, median of {repeats}")
    print(f"{'engine':32s} {'ms/run':>9s} {'x real time':>11s} {'vs diagram':>10s}")
    for name, seconds in times.items():
        print(f"{name:32s} {1e3 * seconds:9.1f} {duration / seconds:11.1f} "
              f"{diagram_s / seconds:10.1f}")  # fmt: skip
    default = times[f"batch, {DEFAULT_INTEGRATOR} 1 step/period"]
    fast = "ok" if duration / default >= TARGET_REAL_TIME else "MISSED"
    ahead = "ok" if diagram_s / default >= TARGET_SPEEDUP else "MISSED"
    print(f"targets (the default, {DEFAULT_INTEGRATOR}): >= {TARGET_REAL_TIME:g}x real time: "
          f"{fast}; >= {TARGET_SPEEDUP:g}x the diagram: {ahead}")  # fmt: skip


def accuracy_table() -> None:
    """Each scheme's largest difference in x from the diagram on each run (deg)."""
    print(f"\nmax |x_batch - x_diagram| (deg), 1 step per period; <= {ACCURACY_DEG:g} required")
    print(f"{'run':32s}" + "".join(f" {name:>10s}" for name in INTEGRATORS))
    worst = dict.fromkeys(INTEGRATORS, 0.0)
    for file, controller in ACCURACY_RUNS:
        scenario = load_scenario(paper_scenario_path(file), controller)
        diagram = simulate(scenario, plant="explicit", progress=False)
        row = f"{scenario.run_name:32s}"
        for name in INTEGRATORS:
            difference = _max_difference_deg(simulate_batch(scenario, integrator=name), diagram)
            worst[name] = max(worst[name], difference)
            row += f" {difference:10.2e}"
        print(row, flush=True)
    print(f"{'largest':32s}" + "".join(f" {worst[name]:10.2e}" for name in INTEGRATORS))
    meeting = [name for name in INTEGRATORS if worst[name] <= ACCURACY_DEG]
    print(f"within {ACCURACY_DEG:g} deg on every run: {', '.join(meeting) or 'none'}; the "
          f"default is {DEFAULT_INTEGRATOR}")  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--controller", default="pc")
    parser.add_argument("--file", default="upper_bound", help="a shipped scenario file")
    parser.add_argument("--no-accuracy", action="store_true", help="the speed table only")
    args = parser.parse_args()
    speed_table(load_scenario(paper_scenario_path(args.file), args.controller), args.repeats)
    if not args.no_accuracy:
        accuracy_table()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
