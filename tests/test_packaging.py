"""The built wheel: one import package, its data files, and the commands run from it.

The wheel is built from the working tree and installed (not editable) into a temporary
folder; the commands then run from a folder outside the source tree with only that
install on the path, so nothing can come from the checkout by accident.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (path,) = out.glob("rspm_drake-*.whl")
    return path


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> dict:
    """The wheel installed into a folder of its own; the environment and cwd to run it."""
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), wheel],
        check=True,
        capture_output=True,
    )
    env = {**os.environ, "PYTHONPATH": str(target), "RSPM_ALLOCATOR": "system"}
    return {"target": target, "env": env, "cwd": tmp_path_factory.mktemp("elsewhere")}


def run_installed(installed: dict, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(installed["target"] / "bin" / "rspm"), *args],
        env=installed["env"],
        cwd=installed["cwd"],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_the_wheel_installs_one_import_package_with_its_data(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top_level = {name.split("/")[0] for name in names if ".dist-info/" not in name}
    assert top_level == {"rspm_drake"}, f"top-level names in the wheel: {sorted(top_level)}"
    for required in (
        "rspm_drake/analysis/verification.py",
        "rspm_drake/robots/rspm_paper.yaml",
        "rspm_drake/scenarios/upper_bound.yaml",
        "rspm_drake/scenarios/ankle_case1.yaml",
    ):
        assert required in names, f"{required} is missing from the wheel"
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert "rspm = rspm_drake.cli:main" in zipfile.ZipFile(wheel).read(entry_points).decode()


def test_the_installed_package_is_the_one_imported(installed):
    code = "import json, rspm_drake.analysis as a; print(json.dumps(a.__file__))"
    result = subprocess.run(
        [sys.executable, "-c", code],
        env=installed["env"],
        cwd=installed["cwd"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert Path(json.loads(result.stdout)).is_relative_to(installed["target"])


def test_selfcheck_runs_from_the_installed_wheel(installed):
    result = run_installed(installed, "selfcheck")
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.slow
def test_verify_and_reproduce_run_from_the_installed_wheel(installed):
    out = installed["cwd"]
    verify = run_installed(installed, "verify", "--smoke", "--quiet", "--out", str(out / "v"))
    assert verify.returncode == 0, verify.stderr[-3000:]
    assert (out / "v" / "report.md").read_text().startswith("#")
    reproduce = run_installed(
        installed,
        "reproduce",
        "--duration",
        "0.05",
        "--plant",
        "explicit",
        "--no-verify",
        "--no-progress",
        "--out",
        str(out / "r"),
    )
    assert reproduce.returncode == 0, reproduce.stderr[-3000:]
    assert "Table IV" in (out / "r" / "report.md").read_text()
