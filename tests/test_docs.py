"""The documentation builds with warnings as errors (``python -m sphinx -W -b html docs
OUT``): the API reference from every module's docstrings, the tutorials and the file formats
generated from the schemas; and a reference to an object of the toolkit that does not
exist fails the build."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _build(source: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         str(source), str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("docs") / "html"
    return _build(ROOT / "docs", out), out


def test_the_documentation_builds_without_a_warning(site):
    result, out = site
    assert result.returncode == 0, result.stderr[-3000:]
    api = (out / "generated" / "api.html").read_text()
    for module in ("rspm_drake.model.kinematics", "rspm_drake.analysis.scenario_verification",
                   "rspm_drake.simulation.batch", "rspm_drake.control.law"):  # fmt: skip
        assert f'id="module-{module}"' in api, module
    tutorials = sorted(p.stem for p in (ROOT / "tutorials").glob("[0-9][0-9]_*.py"))
    assert tutorials == sorted(p.stem for p in (out / "generated" / "tutorials").glob("*.html"))
    formats = (out / "generated" / "formats.html").read_text()
    for key in ("time_step_s", "operating_box_deg", "proximal_com", "samples"):  # every file
        assert f'<code class="docutils literal notranslate"><span class="pre">{key}' in formats, key


def test_a_reference_to_a_missing_object_fails_the_build(tmp_path):
    shutil.copytree(ROOT / "docs", tmp_path / "docs", ignore=shutil.ignore_patterns("_build"))
    for source in ("tutorials", "README.md"):  # what the pages are made from
        (tmp_path / source).symlink_to(ROOT / source)
    index = tmp_path / "docs" / "index.md"
    index.write_text(
        index.read_text() + "\nSee {py:func}`rspm_drake.model.kinematics.no_such_function`.\n"
    )
    result = _build(tmp_path / "docs", tmp_path / "html")
    assert result.returncode != 0
    assert "no_such_function" in result.stderr
