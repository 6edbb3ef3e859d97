"""Benchmark of the supervisor's per-tick logic against a control law's tick.

Prints one table (median of repeats, microseconds per tick): ``TorqueShaper.shape`` and
``SensorMonitor.check`` (``rspm_drake.control.safety``), their sum, and the ``Supervisor``
LeafSystem's tick in a Simulator (target <= 20 us per tick), beside the PC law's tick
(``rspm_drake.control.laws``) on the same machine.

Usage: python benchmarks/bench_safety.py [--calls 20000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from timing import time_call

from rspm_drake.control import safety
from rspm_drake.control.common import Desired
from rspm_drake.control.laws import LAWS
from rspm_drake.model.limits import RobotLimits
from rspm_drake.model.params import RobotParams
from rspm_drake.systems.supervisor import Supervisor

TARGET_US = 20.0


def run_benchmark(calls: int, repeats: int) -> dict[str, float]:
    limits = RobotLimits()
    shaper = safety.TorqueShaper(limits, 1e-3)
    monitor = safety.SensorMonitor(limits.joint_speed_rad_s, 1e-3)
    rng = np.random.default_rng(0)
    commands = rng.uniform(-3, 3, (calls, 3))
    readings = np.cumsum(rng.uniform(-1e-4, 1e-4, (calls, 3)), axis=0)
    counter = {"k": 0}

    def shape():
        k = counter["k"] = (counter["k"] + 1) % calls
        shaper.shape(commands[k], k * 1e-3)

    def check():
        k = counter["k"] = (counter["k"] + 1) % calls
        monitor.check(readings[k], 0.3, k * 1e-3)

    law = LAWS["pc"]
    model = RobotParams.paper()
    x, xdot = np.radians([5.0, -3.0, 2.0]), np.array([0.1, 0.0, -0.05])
    desired = Desired(x + 1e-3, xdot, np.zeros(3))
    state, gains = law.initial_state(), law.gains_type()
    costs = {
        "torque shaping": time_call(shape, calls, repeats),
        "sensor check": time_call(check, calls, repeats),
    }
    costs["supervisor (both)"] = costs["torque shaping"] + costs["sensor check"]
    costs["Supervisor LeafSystem tick"] = leaf_system_tick(repeats)
    costs["PC law tick (for scale)"] = time_call(
        lambda: law(model, gains, x, xdot, desired, state, 1e-3), calls // 10, repeats
    )
    return costs


def leaf_system_tick(repeats: int, duration_s: float = 5.0) -> float:
    """Seconds per tick of the Supervisor LeafSystem in a Simulator (1 kHz, constant inputs),
    the Drake event overhead included."""
    samples = []
    for _ in range(repeats):
        builder = DiagramBuilder()
        supervisor = builder.AddSystem(Supervisor())
        inputs = (
            (np.array([1.0, 0.5, 0.2]), supervisor.get_commanded_torque_input_port()),
            (np.zeros(6), supervisor.get_measured_state_input_port()),
            (np.zeros(9), supervisor.get_desired_input_port()),
        )
        for value, port in inputs:
            builder.Connect(builder.AddSystem(ConstantVectorSource(value)).get_output_port(), port)
        simulator = Simulator(builder.Build())
        start = time.perf_counter()
        simulator.AdvanceTo(duration_s)
        samples.append((time.perf_counter() - start) / (duration_s * 1000))
    return float(np.median(samples))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    costs = run_benchmark(args.calls, args.repeats)
    print(f"{'per tick (median)':28s} {'us':>8s}")
    for name, seconds in costs.items():
        print(f"{name:28s} {seconds * 1e6:8.2f}")
    total = costs["Supervisor LeafSystem tick"] * 1e6
    print(f"supervisor target <= {TARGET_US:g} us: {'ok' if total <= TARGET_US else 'MISSED'}")


if __name__ == "__main__":
    main()
