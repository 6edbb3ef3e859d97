"""Running a campaign: chunks of samples on a Dask cluster or in this process, each chunk's
rows written atomically as one Parquet file, so a killed campaign resumes where it stopped.

The samples of a campaign (:mod:`rspm_drake.simulation.campaign`) are cut into chunks of
``chunk_size`` consecutive samples of one controller; a chunk is one task. Its rows (one per
sample: the sample's index, controller, seed, factor values, the metrics of scenarios.md,
stable, the failure reason, the wall time) go to ``OUT/samples/<controller>-<start>-<stop>
.parquet``, written to a temporary name and renamed, so a file there is always a whole
chunk. ``OUT/campaign.json`` holds the campaign's content key: a directory of another
campaign is refused, one of the same campaign is resumed (its chunks on disk are not
recomputed). A sample whose run fails (diverges, leaves the box, meets a singularity, a
non-finite value, an unreachable pose) is a row with ``stable = False`` and the reason; it
never stops the campaign.

Every sample has its own seed (``campaign.sample_seeds``), so its row does not depend on the
chunking or the number of workers. Dask (``dask.distributed``): a local cluster of one
single-threaded worker process per core by default, an existing scheduler by address, or
``scheduler="inprocess"`` (no Dask, this process); a task whose worker dies is retried
(``RETRIES``).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rspm_drake.errors import CampaignError
from rspm_drake.io import write_json
from rspm_drake.simulation.batch import simulate_batch
from rspm_drake.simulation.campaign import CampaignSpec, sample_scenario, sample_seeds
from rspm_drake.simulation.run import simulate

__all__ = [
    "ENGINES",
    "Chunk",
    "campaign_chunks",
    "load_results",
    "run_campaign",
    "run_chunk",
]

# batch: the compiled engine; diagram: the Drake diagram on the explicit plant; prototype: the
# Drake diagram on the closed-chain prototype (MultibodyPlant, SAP)
ENGINES = ("batch", "diagram", "prototype")
DIAGRAM_PLANTS = {"diagram": "explicit", "prototype": "prototype"}
DEFAULT_CHUNK_SIZE = 32  # samples per task on the batch engine; the diagram's: one per task
RETRIES = 2
METRICS = ("max_error_deg", "mean_error_deg", "rms_error_deg", "peak_torque_nm",
           "torque_variation_nm_per_s")  # fmt: skip


@dataclass(frozen=True)
class Chunk:
    """Samples ``start`` .. ``stop - 1`` of one controller: one task, one Parquet file."""

    controller: str
    start: int
    stop: int

    @property
    def file_name(self) -> str:
        return f"{self.controller}-{self.start:06d}-{self.stop:06d}.parquet"


def campaign_chunks(spec: CampaignSpec, chunk_size: int = DEFAULT_CHUNK_SIZE) -> list[Chunk]:
    """Every chunk of the campaign, controller by controller."""
    if int(chunk_size) != chunk_size or chunk_size < 1:
        raise CampaignError(f"chunk_size = {chunk_size!r}; expected an integer >= 1")
    count = spec.sample_count
    return [
        Chunk(controller, start, min(start + chunk_size, count))
        for controller in spec.controllers
        for start in range(0, count, chunk_size)
    ]


def _row(spec: CampaignSpec, index: int, controller: str, seed: int, values, engine: str):
    row = {"sample": index, "controller": controller, "seed": seed}
    row.update(zip(spec.factor_names, (float(v) for v in values), strict=True))
    start = time.perf_counter()
    try:
        scenario = sample_scenario(spec, index, controller)
        if engine == "batch":
            result = simulate_batch(scenario)
        else:
            result = simulate(scenario, plant=DIAGRAM_PLANTS[engine], progress=False)
        stable, reason = result.stable, result.verdict.reason
        metrics = result.metrics.as_dict() if result.metrics is not None else {}
    except ValueError as error:  # unreachable start, singular pose, bad values: this sample
        stable, reason, metrics = False, f"{type(error).__name__}: {error}", {}
    row.update({name: float(metrics.get(name, np.nan)) for name in METRICS})
    row.update(stable=bool(stable), reason=reason, wall_time_s=time.perf_counter() - start)
    return row


def run_chunk(spec: CampaignSpec, chunk: Chunk, engine: str = "batch"):
    """The rows of one chunk, as a pandas DataFrame (one per sample, in order).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    chunk : Chunk
        Its samples and controller (:func:`campaign_chunks`).
    engine : str
        One of ``ENGINES``: "batch", "diagram" (explicit plant) or "prototype".

    Raises
    ------
    CampaignError
        Unknown ``engine``. A sample whose run fails is a row with ``stable`` False.
    """
    import pandas as pd

    if engine not in ENGINES:
        raise CampaignError(f"engine = {engine!r} is not valid; expected one of {list(ENGINES)}")
    indices = list(range(chunk.start, chunk.stop))
    seeds = sample_seeds(spec, indices)
    values = spec.samples()[chunk.start : chunk.stop]
    rows = [
        _row(spec, i, chunk.controller, seed, v, engine)
        for i, seed, v in zip(indices, seeds, values, strict=True)
    ]
    return pd.DataFrame(rows)


def _write_chunk(spec: CampaignSpec, chunk: Chunk, engine: str, folder: str) -> int:
    """Run one chunk and write its Parquet file atomically; the number of rows (the task a
    worker runs)."""
    table = run_chunk(spec, chunk, engine)
    target = Path(folder) / chunk.file_name
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    table.to_parquet(temporary, index=False)
    os.replace(temporary, target)
    return len(table)


def _prepare(spec: CampaignSpec, out: Path, engine: str) -> Path:
    """OUT/samples for this campaign: created, or resumed if OUT holds the same campaign."""
    key = {"campaign": spec.name, "content_key": spec.content_key(), "engine": engine}
    marker = out / "campaign.json"
    if marker.exists():
        import json

        found = json.loads(marker.read_text())
        if found != key:
            raise CampaignError(
                f"{out} holds the results of another campaign or engine ({found}); expected "
                f"{key}: choose another --out"
            )
    elif out.exists() and any(out.iterdir()):
        raise CampaignError(f"{out} is not empty and holds no campaign: choose another --out")
    samples = out / "samples"
    samples.mkdir(parents=True, exist_ok=True)
    write_json(marker, key)
    return samples


def run_campaign(
    spec: CampaignSpec,
    out: str | os.PathLike,
    *,
    engine: str = "batch",
    scheduler: str | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    progress: bool = True,
):
    """Run every chunk not yet in ``out`` and return the whole table (pandas DataFrame).

    Parameters
    ----------
    spec : CampaignSpec
    out : path
        The campaign's directory (created; resumed when it holds this campaign).
    engine : one of ``ENGINES``
    scheduler : str, optional
        None: a local Dask cluster (``workers`` processes, default one per core);
        "inprocess": no Dask, this process; else the address of a Dask scheduler.
    workers : int, optional
        Worker processes of the local cluster.
    chunk_size : int, optional
        Samples per task (default ``DEFAULT_CHUNK_SIZE`` on the batch engine, 1 on the
        diagram engines, whose runs take seconds each).
    progress : bool
        A tqdm bar with samples/s on stderr.

    Raises
    ------
    CampaignError
        An unknown engine, a bad chunk size, or ``out`` holding something else.
    """
    if engine not in ENGINES:
        raise CampaignError(f"engine = {engine!r} is not valid; expected one of {list(ENGINES)}")
    if chunk_size is None:
        chunk_size = DEFAULT_CHUNK_SIZE if engine == "batch" else 1
    out = Path(out)
    folder = _prepare(spec, out, engine)
    pending = [c for c in campaign_chunks(spec, chunk_size) if not (folder / c.file_name).exists()]
    bar = _bar(progress, sum(c.stop - c.start for c in pending), spec.name)
    try:
        if scheduler == "inprocess":
            for chunk in pending:
                done = _write_chunk(spec, chunk, engine, str(folder))
                if bar is not None:
                    bar.update(done)
        elif pending:
            _run_on_dask(spec, pending, engine, folder, scheduler, workers, bar)
    finally:
        if bar is not None:
            bar.close()
    return load_results(out)


def _run_on_dask(spec, pending, engine, folder, scheduler, workers, bar) -> None:
    from dask.distributed import Client, LocalCluster, as_completed

    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
            dashboard_address=":0",
        )  # fmt: skip
        client = Client(cluster)
    else:
        cluster, client = None, Client(scheduler)
    try:
        futures = [
            client.submit(
                _write_chunk, spec, chunk, engine, str(folder), retries=RETRIES, pure=False
            )
            for chunk in pending
        ]
        for future in as_completed(futures):
            done = future.result()
            if bar is not None:
                bar.update(done)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _bar(enabled: bool, total: int, label: str):
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="sample", desc=label, smoothing=0.1)


def load_results(out: str | os.PathLike):
    """The table of a campaign directory (every chunk on disk), sorted by controller and
    sample: a pandas DataFrame."""
    import pandas as pd

    files = sorted((Path(out) / "samples").glob("*.parquet"))
    if not files:
        return pd.DataFrame()
    table = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    return table.sort_values(["controller", "sample"], kind="stable").reset_index(drop=True)
