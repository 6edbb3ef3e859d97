"""The allocator switch: mimalloc preloaded by re-execution, system malloc on request."""

import subprocess
import sys

import pytest

from rspm_drake import allocator

pytestmark = pytest.mark.skipif(
    allocator.mimalloc_path() is None or not sys.platform.startswith("linux"),
    reason="mimalloc (the cmeel-mimalloc wheel) is not installed on this platform",
)

REPORT_ACTIVE = (
    "import json; from rspm_drake import allocator; print(json.dumps(allocator.active()))"
)


def test_a_child_runs_on_the_allocator_asked_for():
    # The child reads its own memory map: the library is really loaded, or really not.
    assert allocator.run_json(["-c", REPORT_ACTIVE], "mimalloc") == "mimalloc"
    assert allocator.run_json(["-c", REPORT_ACTIVE], "system") == "system"


def test_the_entry_point_re_executes_itself_onto_mimalloc_once():
    code = (
        "import json, os; from rspm_drake import allocator; "
        "allocator.use_requested_allocator(); "
        "print(json.dumps([allocator.active(), os.environ.get('RSPM_ALLOCATOR_REEXEC')]))"
    )
    env = allocator.environment_for("system")  # starts without the preload
    env["RSPM_ALLOCATOR"] = "mimalloc"
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == '["mimalloc", "1"]'


def test_system_malloc_can_be_asked_for_from_a_preloaded_process():
    env = allocator.environment_for("mimalloc")
    assert str(allocator.mimalloc_path()) in env["LD_PRELOAD"].split(":")
    env = allocator.environment_for("system", base=env)
    assert "LD_PRELOAD" not in env
    env = allocator.environment_for("system", base={"LD_PRELOAD": "/lib/other.so"})
    assert env["LD_PRELOAD"] == "/lib/other.so"  # other preloads are kept


def test_a_bad_choice_is_named(monkeypatch):
    monkeypatch.setenv("RSPM_ALLOCATOR", "tcmalloc")
    with pytest.raises(ValueError, match=r"RSPM_ALLOCATOR = 'tcmalloc'.*'mimalloc', 'system'"):
        allocator.requested()
    with pytest.raises(ValueError, match="allocator = 'jemalloc'"):
        allocator.environment_for("jemalloc")


def test_the_allocator_does_not_change_a_prototype_run_by_one_bit():
    code = (
        "import hashlib, json; import numpy as np; "
        "from rspm_drake.simulation.run import simulate; "
        "from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path; "
        "r = simulate(load_scenario(paper_scenario_path('upper_bound'), 'pc'), "
        "duration_s=0.3, progress=False); "
        "print(json.dumps(hashlib.sha256(np.ascontiguousarray(np.c_[r.x, r.tau]).tobytes())"
        ".hexdigest()))"
    )
    digests = {name: allocator.run_json(["-c", code], name) for name in allocator.CHOICES}
    assert digests["mimalloc"] == digests["system"]
