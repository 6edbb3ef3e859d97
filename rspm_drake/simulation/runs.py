"""Run folders and run lists: what ``rspm run`` and ``rspm reproduce`` write and read back.

A run folder (``run_directory``: <root>/<scenario name>/<controller name>) holds
scenario.yaml (the run's one-controller scenario), metrics.json (verdict, metrics, timing)
and run.npz (the samples and every other logged signal).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rspm_drake.errors import ScenarioError
from rspm_drake.io import staged_directory
from rspm_drake.simulation.metrics import StabilityVerdict, tracking_metrics
from rspm_drake.simulation.result import RunResult
from rspm_drake.simulation.scenario import Scenario, load_scenario_file

RUN_FILES = ("scenario.yaml", "metrics.json", "run.npz")
SAMPLE_ARRAYS = ("t", "x", "xdot", "x_d", "xdot_d", "tau")  # RunResult fields in run.npz
SIGNAL_PREFIX = "signal_"  # run.npz key of each other logged signal


def run_directory(root: str | os.PathLike, scenario: Scenario) -> Path:
    """<root>/<scenario name>/<controller name>."""
    return Path(root) / scenario.name / scenario.controller.name


def save_run(result: RunResult, directory: str | os.PathLike, overwrite: bool = False) -> Path:
    """Write a run folder atomically: scenario.yaml, metrics.json and run.npz.

    Parameters
    ----------
    result : RunResult
    directory : path
        The folder to write (its parents are created).
    overwrite : bool
        Replace an existing folder; without it an existing folder is refused.

    Returns
    -------
    Path
        ``directory``.

    Raises
    ------
    FileExistsError
        ``directory`` exists and ``overwrite`` is False.
    """
    directory = Path(directory)
    with staged_directory(directory, overwrite) as staging:
        (staging / "scenario.yaml").write_text(result.scenario.to_yaml_text())
        summary = result.summary()
        (staging / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n")
        arrays = {name: getattr(result, name) for name in SAMPLE_ARRAYS}
        arrays.update({f"{SIGNAL_PREFIX}{k}": v for k, v in result.signals.items()})
        np.savez_compressed(staging / "run.npz", **arrays)
    return directory


def load_run(directory: str | os.PathLike) -> RunResult:
    """A RunResult back from a run folder written by ``save_run``.

    The metrics are recomputed from the arrays (metrics.json is the record for readers).

    Raises
    ------
    FileNotFoundError
        A file of ``RUN_FILES`` is missing.
    """
    directory = Path(directory)
    missing = [name for name in RUN_FILES if not (directory / name).exists()]
    if missing:
        raise FileNotFoundError(f"{directory} is not a run folder: missing {missing}")
    (scenario,) = load_scenario_file(directory / "scenario.yaml")
    summary = json.loads((directory / "metrics.json").read_text())
    with np.load(directory / "run.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    signals = {k[len(SIGNAL_PREFIX) :]: v for k, v in arrays.items() if k.startswith(SIGNAL_PREFIX)}
    metrics = None
    if arrays["t"].size >= 2:
        metrics = tracking_metrics(arrays["t"], arrays["x"], arrays["x_d"], arrays["tau"])
    verdict = StabilityVerdict(summary["stable"], summary["end_time_s"], summary["reason"])
    return RunResult(
        scenario,
        *(arrays[name] for name in SAMPLE_ARRAYS),
        verdict,
        metrics,
        signals,
        summary.get("wall_time_s", float("nan")),
    )


def select_runs(path, controllers: Sequence[str] | None = None, include_optional: bool = False):
    """The runs of a scenario file: the named controllers, or every default one.

    Parameters
    ----------
    path : path
        A scenario YAML file.
    controllers : sequence of str, optional
        Controller names of the file, in the order to run them.
    include_optional : bool
        Without ``controllers``, also the controllers marked ``run_by_default: false``.

    Raises
    ------
    ScenarioError
        A name in ``controllers`` is not in the file (or the file is invalid).
    """
    runs = load_scenario_file(path)
    if controllers:
        by_name = {r.controller.name: r for r in runs}
        unknown = [c for c in controllers if c not in by_name]
        if unknown:
            raise ScenarioError(
                f"{path}: no controller named {unknown}; expected some of {list(by_name)}"
            )
        return [by_name[c] for c in controllers]
    return [r for r in runs if include_optional or r.controller.run_by_default]


def format_results_table(results: Sequence[RunResult]) -> str:
    """A plain-text table: run, verdict, max/mean/RMS error, peak torque, TV, wall time."""
    header = (
        f"{'run':34s} {'stable':>7s} {'max|e| °':>9s} {'mean|e| °':>9s} {'rms|e| °':>9s} "
        f"{'peak tau':>9s} {'TV N·m/s':>9s} {'wall s':>7s}"
    )
    lines = [header, "-" * len(header)]
    for r in results:
        m = r.metrics
        verdict = "yes" if r.stable else f"{r.verdict.end_time_s:.2f}s"
        if m is None:
            lines.append(f"{r.scenario.run_name:34s} {verdict:>7s}")
            continue
        lines.append(
            f"{r.scenario.run_name:34s} {verdict:>7s} {m.max_error_deg:9.4f} "
            f"{m.mean_error_deg:9.4f} {m.rms_error_deg:9.4f} {m.peak_torque_nm:9.3f} "
            f"{m.torque_variation_nm_per_s:9.2f} {r.wall_time_s:7.2f}"
        )
    for r in results:
        if not r.stable:
            lines.append(f"  {r.scenario.run_name}: {r.verdict.reason}")
    return "\n".join(lines)


__all__ = [
    "RUN_FILES",
    "format_results_table",
    "load_run",
    "run_directory",
    "save_run",
    "select_runs",
]
