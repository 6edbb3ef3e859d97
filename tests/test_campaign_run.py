"""Running campaigns (simulation/campaign_run.py): the same table in this process and on a
two-worker Dask cluster with other chunks, a killed campaign resumed without recomputing,
failing samples as rows, directories of other campaigns refused."""

import signal
import subprocess
import sys
import textwrap

import pytest

from rspm_drake.errors import CampaignError
from rspm_drake.simulation.campaign import campaign_from_dict
from rspm_drake.simulation.campaign_run import campaign_chunks, load_results, run_campaign

SMALL = {
    "name": "small_box",
    "description": "two factors, two controllers, 1 s",
    "base": "ideal",
    "controllers": ["ctc", "pc"],
    "seed": 1,
    "duration_s": 1.0,
    "noise": True,
    "design": {"kind": "sobol", "samples": 8},
    "factors": [
        {"name": "platform_inertia", "range": [0.7, 1.3], "units": "relative"},
        {"name": "alpha1", "range": [0.85, 1.15], "units": "relative"},
    ],
}


def _table(frame):
    return frame.drop(columns=["wall_time_s"])


def test_in_process_and_a_two_worker_cluster_give_the_same_table(tmp_path):
    spec = campaign_from_dict(SMALL)
    here = run_campaign(spec, tmp_path / "here", scheduler="inprocess", chunk_size=3,
                        progress=False)  # fmt: skip
    cluster = run_campaign(spec, tmp_path / "cluster", workers=2, chunk_size=5, progress=False)
    assert len(here) == 16 and here["stable"].all()
    assert _table(here).equals(_table(cluster))
    assert here["seed"].nunique() == 8  # a seed per sample, shared by its controllers


def test_a_killed_campaign_resumes_without_recomputing(tmp_path):
    """The campaign's process is killed at a point the test sets, not at a time: as its
    fourth chunk is about to be renamed into place (three chunks whole, the fourth's
    temporary file written)."""
    out = tmp_path / "killed"
    script = textwrap.dedent(f"""
        import os, signal
        from rspm_drake.simulation.campaign import campaign_from_dict
        from rspm_drake.simulation.campaign_run import run_campaign

        rename, renamed = os.replace, []

        def rename_or_die(source, target):
            if str(target).endswith(".parquet"):
                if len(renamed) == 3:
                    os.kill(os.getpid(), signal.SIGKILL)
                renamed.append(target)
            rename(source, target)

        os.replace = rename_or_die
        if __name__ == "__main__":
            run_campaign(campaign_from_dict({SMALL!r}), {str(out)!r}, scheduler="inprocess",
                         chunk_size=1, progress=False)
    """)
    process = subprocess.run([sys.executable, "-c", script], timeout=600)
    assert process.returncode == -signal.SIGKILL
    samples = out / "samples"
    before = {p.name: p.stat().st_mtime_ns for p in samples.glob("*.parquet")}
    assert len(before) == 3 and len(list(samples.glob(".*.tmp"))) == 1
    spec = campaign_from_dict(SMALL)
    resumed = run_campaign(spec, out, scheduler="inprocess", chunk_size=1, progress=False)
    after = {p.name: p.stat().st_mtime_ns for p in samples.glob("*.parquet")}
    assert all(after[name] == stamp for name, stamp in before.items())  # not recomputed
    assert len(after) == len(campaign_chunks(spec, 1)) == 16
    whole = run_campaign(spec, tmp_path / "whole", scheduler="inprocess", chunk_size=4,
                         progress=False)  # fmt: skip
    assert _table(resumed).equals(_table(whole))


def test_a_diverging_sample_is_a_row_not_an_error(tmp_path):
    data = dict(SMALL, base="upper_bound", controllers=["pc_literal"], noise=False)
    data["design"] = {"kind": "sobol", "samples": 2}
    table = run_campaign(campaign_from_dict(data), tmp_path / "out", scheduler="inprocess",
                         progress=False)  # fmt: skip
    assert len(table) == 2 and not table["stable"].any()
    assert table["reason"].str.contains("diverged").all()


def test_a_directory_of_something_else_is_refused(tmp_path):
    spec = campaign_from_dict(SMALL)
    run_campaign(spec, tmp_path / "a", scheduler="inprocess", progress=False)
    other = campaign_from_dict(dict(SMALL, seed=2))
    with pytest.raises(CampaignError, match="another campaign"):
        run_campaign(other, tmp_path / "a", scheduler="inprocess", progress=False)
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "notes.txt").write_text("mine")
    with pytest.raises(CampaignError, match="not empty"):
        run_campaign(spec, tmp_path / "b", scheduler="inprocess", progress=False)
    with pytest.raises(CampaignError, match="engine = 'gpu'"):
        run_campaign(spec, tmp_path / "c", engine="gpu", scheduler="inprocess")
    assert len(load_results(tmp_path / "a")) == 16


def test_the_diagram_engines_run_the_same_samples(tmp_path):
    data = dict(SMALL, controllers=["pc"], duration_s=0.5)
    data["design"] = {"kind": "sobol", "samples": 2}
    spec = campaign_from_dict(data)
    tables = {}
    for engine in ("batch", "diagram", "prototype"):
        out = tmp_path / engine
        tables[engine] = run_campaign(spec, out, engine=engine, scheduler="inprocess",
                                      progress=False)  # fmt: skip
    for engine, table in tables.items():
        assert table["stable"].all(), engine
        assert (table["seed"] == tables["batch"]["seed"]).all()
    difference = (tables["batch"].max_error_deg - tables["diagram"].max_error_deg).abs().max()
    assert difference <= 1e-3
    # the closed chains (SAP, ball constraints) track the explicit model's error closely
    prototype = (tables["prototype"].max_error_deg - tables["diagram"].max_error_deg).abs().max()
    assert prototype <= 0.05 * tables["diagram"].max_error_deg.max()
