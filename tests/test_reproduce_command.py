"""``rspm reproduce`` as a job: the verification in a process group of its own beside the
runs (which yield the cores to it), ended with everything it started when the job stops, and
both refusals (existing runs, existing verification) made before any work starts."""

from __future__ import annotations

import multiprocessing
import os
import time
from pathlib import Path

import pytest

from rspm_drake import cache
from rspm_drake.analysis.verification import VerifyConfig
from rspm_drake.reports import reproduction
from rspm_drake.reports.runs import all_runs, run_directory


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is not alive
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


def start_a_worker_and_wait(pid_file: str) -> None:
    """A background job that starts a process of its own, then waits (to be stopped)."""
    context = multiprocessing.get_context("fork")
    worker = context.Process(target=time.sleep, args=(600,))
    worker.start()
    Path(pid_file).write_text(f"{os.getpid()} {worker.pid}")
    worker.join()


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="process groups are Unix's")
def test_stopping_the_background_job_ends_the_processes_it_started(tmp_path):
    pid_file = tmp_path / "pids"
    process = multiprocessing.get_context("fork").Process(
        target=reproduction._in_own_group, args=(start_a_worker_and_wait, str(pid_file))
    )
    process.start()
    deadline = time.monotonic() + 60
    while not pid_file.exists() or len(pid_file.read_text().split()) < 2:
        assert time.monotonic() < deadline, "the background job did not start its worker"
        time.sleep(0.05)
    job, worker = (int(p) for p in pid_file.read_text().split())
    assert job == process.pid and _alive(worker)
    assert os.getpgid(worker) == os.getpgid(job) == job  # a group of its own
    reproduction._stop(process)
    assert process.exitcode is not None and not _alive(job)
    for _ in range(200):  # the worker got SIGTERM; it may take a moment to go
        if not _alive(worker):
            break
        time.sleep(0.05)
    assert not _alive(worker)


def test_existing_runs_are_refused_before_the_verification_starts(tmp_path, capsys):
    existing = run_directory(tmp_path / "runs", all_runs()[0])
    existing.mkdir(parents=True)
    (existing / "metrics.json").write_text("{}")
    assert reproduction.main(["--out", str(tmp_path), "--no-progress"]) == 2
    assert "run folder(s) exist" in capsys.readouterr().err
    assert not (tmp_path / "verification").exists()


def test_an_existing_verification_is_refused_before_any_run(tmp_path, capsys):
    (tmp_path / "verification").mkdir()
    (tmp_path / "verification" / "report.md").write_text("# an earlier verification\n")
    assert reproduction.main(["--out", str(tmp_path), "--no-progress"]) == 2
    assert "verification exists and is not empty" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_the_main_job_runs_the_verification_beside_the_runs(tmp_path, monkeypatch):
    # The verification comes from the result cache (a stand-in stored under its real key),
    # so the job's orchestration is what is tested: every run, the verification, the link.
    monkeypatch.setenv("RSPM_CACHE_DIR", str(tmp_path / "cache"))
    stand_in = tmp_path / "stand_in"
    stand_in.mkdir()
    (stand_in / "report.md").write_text("# verification (stand-in)\n")
    cache.store("verify", cache.entry_key("verify", repr(VerifyConfig())), stand_in)
    out = tmp_path / "out"
    argv = ["--out", str(out), "--duration", "0.05", "--plant", "explicit", "--no-progress"]
    assert reproduction.main(argv) == 0
    assert (out / "verification" / "report.md").read_text() == "# verification (stand-in)\n"
    assert "[verification/report.md](verification/report.md)" in (out / "report.md").read_text()
    assert len(list((out / "runs").glob("*/*/metrics.json"))) == len(all_runs())


def _processes_with(marker: str) -> list[int]:
    """The processes whose environment holds ``marker`` (this machine's /proc)."""
    found = []
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            if marker.encode() in environ.read_bytes():
                found.append(int(environ.parent.name))
        except OSError:  # gone, or not ours
            continue
    return found


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="reads /proc")
def test_sigterm_ends_the_job_with_every_process_it_started(tmp_path):
    import signal
    import subprocess
    import sys
    import threading
    import uuid

    marker = f"RSPM_TEST_JOB={uuid.uuid4().hex}"
    env = {**os.environ, "RSPM_TEST_JOB": marker.split("=")[1], "RSPM_CACHE": "0"}
    command = [sys.executable, "-m", "rspm_drake.cli", "reproduce", "--out", str(tmp_path)]
    job = subprocess.Popen(command, env=env, stderr=subprocess.PIPE, text=True)
    for line in job.stderr:  # the verification has started beside the runs
        if "verify:" in line:
            break
    drain = threading.Thread(target=job.stderr.read, daemon=True)  # from now on
    drain.start()
    job.send_signal(signal.SIGTERM)
    assert job.wait(timeout=300) == 143
    drain.join()
    job.stderr.close()
    deadline = time.monotonic() + 60
    while _processes_with(marker):
        assert time.monotonic() < deadline, f"left running: {_processes_with(marker)}"
        time.sleep(0.2)
    assert not (tmp_path / "verification").exists()  # nothing half-written
    assert not list(tmp_path.glob(".verification.tmp-*"))
