"""The code base is ruff-clean (lint and format), as style.md asks."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff(*args):
    """ruff of this interpreter's environment (not whichever is first on PATH)."""
    return subprocess.run(
        [sys.executable, "-m", "ruff", *args], cwd=ROOT, capture_output=True, text=True
    )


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


# plain ``pytest`` with this interpreter: its console entry point, the checkout not on sys.path
PLAIN_PYTEST = "import sys; sys.path.pop(0); import pytest; sys.exit(pytest.console_main())"


def test_pytest_and_python_m_pytest_collect_the_same_suite():
    """``python -m pytest`` puts the checkout on sys.path and plain ``pytest`` does not: a
    test that imports from the checkout instead of the installed package shows up here. Both
    run with this interpreter (the ``pytest`` first on PATH may be another environment's)."""
    plain = _collected([sys.executable, "-c", PLAIN_PYTEST])
    module = _collected([sys.executable, "-m", "pytest"])
    assert plain == module and "collected" in plain, (plain, module)
