"""The code base is ruff-clean (lint and format), as style.md asks."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff(*args):
    command = [shutil.which("ruff")] if shutil.which("ruff") else [sys.executable, "-m", "ruff"]
    return subprocess.run([*command, *args], cwd=ROOT, capture_output=True, text=True)


@pytest.mark.parametrize("args", [("check", "."), ("format", "--check", ".")])
def test_ruff_is_clean(args):
    result = _ruff(*args)
    assert result.returncode == 0, result.stdout + result.stderr


def _collected(command: list[str]) -> str:
    result = subprocess.run(
        [*command, "--collect-only", "-q", "-p", "no:cacheprovider"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    return result.stdout.strip().splitlines()[-1].split(" in ")[0]  # without the time taken


def test_pytest_and_python_m_pytest_collect_the_same_suite():
    """``python -m pytest`` puts the checkout on sys.path and plain ``pytest`` does not: a
    test that imports from the checkout instead of the installed package shows up here."""
    pytest_executable = shutil.which("pytest") or pytest.skip("no pytest executable on PATH")
    plain = _collected([pytest_executable])
    module = _collected([sys.executable, "-m", "pytest"])
    assert plain == module and "collected" in plain, (plain, module)
