"""The result cache (``rspm_drake.cache``): a second run of the same scenario with the same
code is copied from it, not simulated; a changed input, a changed line of code or
``RSPM_CACHE=0`` is a miss, never a stale hit."""

import json

import pytest

from rspm_drake import cache
from rspm_drake.reports import runs
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path

SCENARIO = load_scenario(paper_scenario_path("upper_bound"), "ctc")


def _run(out, duration_s=0.2):
    return runs.run_all(out, [SCENARIO], workers=1, duration_s=duration_s, plant="explicit",
                        progress=False)  # fmt: skip


def _metrics(out):
    (path,) = (out / "runs").glob("*/*/metrics.json")
    return json.loads(path.read_text())


def test_the_same_run_is_copied_from_the_cache(tmp_path, monkeypatch):
    (first,) = _run(tmp_path / "first")
    monkeypatch.setattr(runs, "simulate", lambda *a, **k: pytest.fail("simulated again"))
    (second,) = _run(tmp_path / "second")
    assert second == first and _metrics(tmp_path / "second") == _metrics(tmp_path / "first")
    arrays = [next((tmp_path / out / "runs").rglob("run.npz")) for out in ("first", "second")]
    assert arrays[0].read_bytes() == arrays[1].read_bytes()


def test_a_changed_input_or_code_or_a_disabled_cache_is_a_miss(tmp_path, monkeypatch):
    _run(tmp_path / "first")
    calls = []
    real = runs.simulate

    def counting(*args, **kwargs):
        calls.append(kwargs.get("duration_s"))
        return real(*args, **kwargs)

    monkeypatch.setattr(runs, "simulate", counting)
    _run(tmp_path / "longer", duration_s=0.3)  # another input
    monkeypatch.setattr(cache, "code_key", lambda: "another version of the code")
    _run(tmp_path / "new_code")
    monkeypatch.undo()
    monkeypatch.setattr(runs, "simulate", counting)
    monkeypatch.setenv("RSPM_CACHE", "0")
    _run(tmp_path / "disabled")
    assert calls == [0.3, 0.2, 0.2]


def test_the_code_key_covers_every_source_file(tmp_path):
    folders = cache._source_folders()
    names = {p.name for p in folders}
    assert {"rspm_drake", "analysis"} <= names
    assert len(cache.code_key()) == 64 and cache.code_key() == cache.code_key()
