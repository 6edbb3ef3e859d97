"""Benchmark of the first hour's waits: a fresh process's ``rspm run`` of a 12 s scenario
(the Drake diagram, explicit plant) and a small ``rspm campaign`` on two local workers, each
cold (the compiled kernels' cache emptied, as on a fresh install) and warm (the cache as the
cold run left it).

Each row is the median of ``--repeats`` wall times of the whole command in a new process
(import, compile or cache load, run, write). Prints one table with the targets.

Usage: python benchmarks/bench_first_run.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

import rspm_drake
from rspm_drake.simulation.campaign import shipped_campaign_path

PACKAGE = Path(rspm_drake.__file__).resolve().parent
RUN_TARGET_S = 10.0  # a 12 s scenario in a fresh process
CAMPAIGN_TARGET_S = 15.0  # the first campaign after install within this of a warm one


def clear_kernel_cache() -> int:
    """Delete numba's cache files of the package (index .nbi and data .nbc); their number."""
    files = [*PACKAGE.rglob("*.nbi"), *PACKAGE.rglob("*.nbc")]
    for file in files:
        file.unlink()
    return len(files)


def _campaign_file(folder: Path) -> Path:
    """The shipped Table IV campaign cut to 32 samples of one controller."""
    data = yaml.safe_load(shipped_campaign_path("table_iv_box").read_text())
    data["design"]["samples"] = 32
    data["controllers"] = ["pc"]
    path = folder / "first_campaign.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _wall(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - start


def measure(command_for, repeats: int, cold: bool) -> float:
    """Median wall time of ``command_for(k)`` over ``repeats`` fresh processes."""
    times = []
    for k in range(repeats):
        if cold:
            clear_kernel_cache()
        times.append(_wall(command_for(k)))
    return float(np.median(times))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rspm = [sys.executable, "-m", "rspm_drake.cli"]
    scenario = str(PACKAGE / "scenarios" / "upper_bound.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        campaign = str(_campaign_file(folder))

        def run(k):
            out = folder / f"run{k}"
            shutil.rmtree(out, ignore_errors=True)
            return [*rspm, "run", scenario, "--controller", "pc", "--plant", "explicit",
                    "--out", str(out)]  # fmt: skip

        def sweep(k):
            out = folder / f"campaign{k}"
            shutil.rmtree(out, ignore_errors=True)
            return [*rspm, "campaign", campaign, "--out", str(out), "--workers", "2",
                    "--no-progress"]  # fmt: skip

        rows = []
        cases = (("rspm run (12 s, explicit plant)", run, RUN_TARGET_S),
                 ("rspm campaign (32 runs, 2 workers)", sweep, None))  # fmt: skip
        for name, command, target in cases:
            cold = measure(command, args.repeats, cold=True)
            warm = measure(command, args.repeats, cold=False)
            rows.append((name, cold, warm, target))
    print(f"{'command':36s} {'cold (s)':>9s} {'warm (s)':>9s} {'cold - warm':>12s}  target")
    for name, cold, warm, target in rows:
        goal = (f"cold <= {target:g} s" if target is not None
                else f"cold - warm <= {CAMPAIGN_TARGET_S:g} s")  # fmt: skip
        print(f"{name:36s} {cold:9.1f} {warm:9.1f} {cold - warm:12.1f}  {goal}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
