"""Behaviour digests: sha256 of every logged array of short closed-loop runs.

One 1 s run per controller of three shipped scenario files (Table IV's upper bound and
disturbance rows, Table V's case 3 with the upper-bound model and noise), on the explicit
plant and on the Drake prototype. A refactoring that claims "no change in behaviour" prints
the same digests before and after; numbers that differ in the last bit change the digest.

``python benchmarks/behaviour_digests.py [OUT.json]``
"""

from __future__ import annotations

import hashlib
import json
import sys

import numpy as np

from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import load_scenario_file, paper_scenario_path

CASES = (("upper_bound", 1.0), ("disturbance", 1.0), ("ankle_case3_uncertain", 1.0))


def digest(result) -> str:
    """The first 16 hex digits of the sha256 of every logged array, in name order."""
    h = hashlib.sha256()
    arrays = {
        "t": result.t,
        "x": result.x,
        "xdot": result.xdot,
        "x_d": result.x_d,
        "xdot_d": result.xdot_d,
        "tau": result.tau,
        **result.signals,
    }
    for name in sorted(arrays):
        h.update(name.encode())
        h.update(np.ascontiguousarray(arrays[name], dtype=float).tobytes())
    return h.hexdigest()[:16]


def main(argv: list[str]) -> int:
    """Print one line per run; with an argument, also write the digests there as JSON."""
    digests = {}
    for file, duration_s in CASES:
        for run in load_scenario_file(paper_scenario_path(file)):
            for plant in ("explicit", "prototype"):
                result = simulate(run, duration_s=duration_s, plant=plant, progress=False)
                key = f"{file}/{run.controller.name}/{plant}"
                digests[key] = [digest(result), result.stable]
                print(key, *digests[key], flush=True)
    if argv:
        with open(argv[0], "w") as f:
            json.dump(digests, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
