"""Benchmark of campaign throughput: runs/s with 1 and 2 local Dask workers, the per-chunk
overhead, the cost of resuming a finished campaign, and what a 64-core cluster would take for
10^6 runs at the measured rates.

A slice of the shipped Table IV box campaign (its factors, design kind and 12 s runs; the
first ``--samples`` samples of one controller) on the batch engine. Prints one table.

Usage: python benchmarks/bench_campaign.py [--samples 64] [--controller pc] [--chunk-size 16]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import yaml
from dask.distributed import Client, LocalCluster

from rspm_drake.simulation.campaign import campaign_from_dict, shipped_campaign_path
from rspm_drake.simulation.campaign_run import run_campaign


def _spec(samples: int, controller: str):
    data = yaml.safe_load(shipped_campaign_path("table_iv_box").read_text())
    data["design"]["samples"] = samples
    data["controllers"] = [controller]
    data["base"] = "ideal"
    return campaign_from_dict(data, folder=shipped_campaign_path("table_iv_box").parent)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64, help="a power of two (Sobol)")
    parser.add_argument("--controller", default="pc")
    parser.add_argument("--chunk-size", type=int, default=16)
    args = parser.parse_args()
    spec = _spec(args.samples, args.controller)
    root = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    rows = {}
    try:
        start = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as cluster:
            Client(cluster).close()
        startup_s = time.perf_counter() - start
        for workers in (1, 2):
            out = root / f"w{workers}"
            start = time.perf_counter()
            table = run_campaign(spec, out, workers=workers, chunk_size=args.chunk_size,
                                 progress=False)  # fmt: skip
            wall = time.perf_counter() - start
            run_s = float(table.wall_time_s.sum())
            chunks = -(-len(table) // args.chunk_size)
            overhead = max(wall - startup_s - run_s / workers, 0.0) * workers / chunks
            rows[workers] = (len(table) / wall, len(table) / run_s, wall, overhead)
        for chunk in sorted((root / "w2" / "samples").glob("*.parquet"))[::2]:
            chunk.unlink()  # half the chunks lost, as if killed
        start = time.perf_counter()
        run_campaign(spec, root / "w2", workers=2, chunk_size=args.chunk_size, progress=False)
        resume_s = time.perf_counter() - start
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f"{spec.name} slice: {args.samples} x {args.controller}, 12 s runs, batch engine, "
          f"chunks of {args.chunk_size}; a local cluster starts in {startup_s:.1f} s")  # fmt: skip
    print(f"{'workers':>8s} {'runs/s':>8s} {'runs/s/core (runs only)':>24s} {'wall (s)':>9s} "
          f"{'overhead/chunk (s)':>19s}")  # fmt: skip
    for workers, (rate, core_rate, wall, overhead) in rows.items():
        print(f"{workers:8d} {rate:8.2f} {core_rate:24.2f} {wall:9.1f} {overhead:19.3f}")
    half = rows[2][2] / 2
    print(f"resuming with half the chunks lost: {resume_s:.1f} s against {half:.1f} s for half "
          f"the campaign ({100 * (resume_s - half) / rows[2][2]:+.0f} % of the whole run: the "
          "cluster's start)")  # fmt: skip
    per_core = rows[1][1]
    overhead = rows[1][3]
    chunk_runs = 256  # a cluster's chunk: its overhead spread over more runs
    seconds = 1e6 / (64 * per_core) + (1e6 / chunk_runs) * overhead / 64 + startup_s
    print(f"10^6 runs on 64 cores at {per_core:.2f} runs/s per core and {overhead:.3f} s per "
          f"chunk ({chunk_runs} runs each): about {seconds / 60:.0f} min")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
