"""Timing helpers shared by the benchmark scripts (imported as ``timing`` when a script runs
from this folder)."""

from __future__ import annotations

import time

import numpy as np


def median_seconds(function, repeats: int) -> float:
    """Median over ``repeats`` of the wall time of one ``function()`` call (s)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def time_call(function, calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean time per call of ``function()`` over ``calls`` calls
    (s), after one warm-up call (compiled kernels, caches)."""
    function()

    def batch():
        for _ in range(calls):
            function()

    return median_seconds(batch, repeats) / calls
