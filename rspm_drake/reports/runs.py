"""The runs of the reproduction: which ones, simulated in parallel, and read back.

:func:`all_runs` lists every default run of the shipped paper scenarios (Table IV's and
Table V's) and the companion runs the discussion needs; :func:`run_all` simulates them in
worker processes, one run folder each under ``out/runs``; :func:`load_results` reads the
folders back as ``{(scenario name, controller name): RunResult}``.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from threadpoolctl import threadpool_limits

from rspm_drake import cache
from rspm_drake.model.ankle import TABLE_V_CASES
from rspm_drake.paper import CONTROLLERS
from rspm_drake.simulation.run import load_run, run_directory, save_run, simulate
from rspm_drake.simulation.scenario import (
    NoiseConfig,
    Scenario,
    load_scenario,
    paper_runs,
    paper_scenario_path,
    table_v_runs,
)

__all__ = [
    "DEFAULT_WORKERS",
    "all_runs",
    "ankle_companion_runs",
    "check_run_folders",
    "companion_runs",
    "load_results",
    "run_all",
]

DEFAULT_WORKERS = 2


def companion_runs() -> list[Scenario]:
    """Runs the Table IV discussion needs beyond the paper's rows.

    The Table IV uncertainty rows without noise (does noise matter? where does the TDE's
    torque oscillation come from?), SMC with phi_b = 0.05 rad/s (the chattering case of
    scenarios.md), and SMC + TDE under the disturbance (absent from the paper's row).
    """
    runs = []
    for row in ("upper_bound", "lower_bound"):
        for controller in CONTROLLERS:
            base = load_scenario(paper_scenario_path(row), controller)
            runs.append(base.replace(name=f"{row}_no_noise", noise=NoiseConfig(0.0)))
    runs.append(load_scenario(paper_scenario_path("upper_bound"), "smc_chattering"))
    runs.append(load_scenario(paper_scenario_path("disturbance"), "smc_tde"))
    return runs


def ankle_companion_runs() -> list[Scenario]:
    """The literal PC variant (Eq. (53) as printed) against the ankle, nominal model.

    Could the paper's instability of cases 3 and 4 without the observer come from that
    variant? These runs answer it (they are short when they diverge).
    """
    runs = []
    for case in TABLE_V_CASES:
        for compensation in ("lpm", "rlpm") if case > 1 else ("none", "lpm", "rlpm"):
            base = load_scenario(paper_scenario_path(f"ankle_case{case}"), f"pc_{compensation}")
            gains = {**base.controller.gains, "variant": "literal"}
            controller = dataclasses.replace(
                base.controller,
                name=f"pc_literal_{compensation}",
                gains=gains,
                run_by_default=True,
            )
            runs.append(base.replace(controller=controller))
    return runs


def all_runs() -> list[Scenario]:
    """Table IV's runs and companions, then Table V's (the ankle) and its companions (the
    literal PC variant, which diverges within a second: last, to fill the pool's tail)."""
    return paper_runs() + companion_runs() + table_v_runs() + ankle_companion_runs()


def run_key(scenario: Scenario, duration_s, plant) -> str:
    """The run's key in the result cache: every field of the scenario, its robot and the
    overrides (and the code, ``rspm_drake.cache``).

    Parameters
    ----------
    scenario : Scenario
        The run.
    duration_s, plant : optional
        The overrides it is run with (None: the scenario's own duration and plant).
    """
    inputs = {"scenario": scenario.to_dict(), "robot": scenario.robot().packed.tolist(),
              "duration_s": duration_s, "plant": plant}  # fmt: skip
    return cache.entry_key("run", inputs)


def _run_one(scenario: Scenario, directory: str, duration_s, plant, overwrite) -> dict:
    """Simulate one run and save its folder (in a worker process), or copy the folder of the
    same run from the result cache; returns its summary."""
    key = run_key(scenario, duration_s, plant)
    if cache.restore("run", key, Path(directory)):
        return json.loads((Path(directory) / "metrics.json").read_text())
    with threadpool_limits(limits=1):  # two workers on two cores: no BLAS threads on top
        result = simulate(scenario, duration_s=duration_s, plant=plant, progress=False)
    save_run(result, directory, overwrite=overwrite)
    cache.store("run", key, Path(directory))
    return result.summary()


def check_run_folders(out: Path, runs: Sequence[Scenario], overwrite: bool) -> list[Path]:
    """The run folders of ``runs`` under ``out/runs``.

    Parameters
    ----------
    out : Path
        The output folder.
    runs : sequence of Scenario
        The runs to be made.
    overwrite : bool
        Whether existing run folders may be replaced.

    Raises
    ------
    FileExistsError
        A run folder exists and ``overwrite`` is false.
    """
    targets = [run_directory(out / "runs", r) for r in runs]
    existing = [str(t) for t in targets if t.exists()]
    if existing and not overwrite:
        raise FileExistsError(
            f"{len(existing)} run folder(s) exist under {out / 'runs'} (e.g. {existing[0]}); "
            "choose another --out or pass --overwrite"
        )
    return targets


def _lower_priority(niceness: int) -> None:
    """A worker's initializer: run ``niceness`` steps below the jobs beside it (Unix)."""
    if niceness and hasattr(os, "nice"):
        os.nice(niceness)


def _progress_bar(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc="reproduce", file=sys.stderr)


def run_all(
    out: Path,
    runs: Sequence[Scenario],
    *,
    workers: int = DEFAULT_WORKERS,
    duration_s: float | None = None,
    plant: str | None = None,
    overwrite: bool = False,
    progress: bool = True,
    niceness: int = 0,
) -> list[dict]:
    """Simulate ``runs`` in ``workers`` processes; one folder each under ``out/runs``.

    Parameters
    ----------
    out : Path
        The output folder; the runs go to ``out/runs/<scenario>/<controller>``.
    runs : sequence of Scenario
        The runs to make (e.g. :func:`all_runs`).
    workers : int
        Processes that simulate in parallel (1: in this process, unless ``niceness``).
    duration_s, plant : optional
        Override every run's duration (s) and plant ("prototype", "explicit" or "mujoco").
    overwrite : bool
        Replace existing run folders instead of refusing.
    progress : bool
        Show a progress bar on stderr.
    niceness : int
        > 0: the workers run that much below normal priority (Unix ``nice``), so that a job
        beside them (the verification of ``rspm reproduce``) goes first and they use what
        it leaves of the cores.

    Returns
    -------
    list[dict]
        The runs' summaries (``RunResult.summary()``), in the order they finished.

    Raises
    ------
    FileExistsError
        When a run folder exists and ``overwrite`` is false (checked before any run).
    """
    targets = check_run_folders(out, runs, overwrite)
    summaries = []
    bar = _progress_bar(len(runs), progress)

    def finished(summary: dict, run: Scenario) -> None:
        summaries.append(summary)
        if bar is not None:
            bar.set_postfix_str(run.run_name)
            bar.update()

    jobs = list(zip(runs, targets, strict=True))
    if workers == 1 and not niceness:  # in this process: no start-up cost, easier to debug
        for run, target in jobs:
            finished(_run_one(run, str(target), duration_s, plant, overwrite), run)
    else:
        # spawn: fresh interpreters, no Drake or numba state inherited through fork.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=workers,
            mp_context=context,
            initializer=_lower_priority,
            initargs=(niceness,),
        ) as pool:
            futures = {
                pool.submit(_run_one, run, str(target), duration_s, plant, overwrite): run
                for run, target in jobs
            }
            try:
                for future in as_completed(futures):
                    finished(future.result(), futures[future])
            except BaseException:  # a failed run, Ctrl-C, SIGTERM: no new run starts
                pool.shutdown(wait=True, cancel_futures=True)
                raise
    if bar is not None:
        bar.close()
    return summaries


def load_results(out: Path) -> dict[tuple[str, str], object]:
    """Every run folder under ``out/runs`` keyed by (scenario name, controller name)."""
    results = {}
    for metrics in sorted((out / "runs").glob("*/*/metrics.json")):
        result = load_run(metrics.parent)
        results[(result.scenario.name, result.scenario.controller.name)] = result
    return results
