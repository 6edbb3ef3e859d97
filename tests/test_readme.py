"""The README and the written pages of docs/ say what is true: their Python examples run,
every ``rspm`` command they name exists, every path they name is in the tree, and the
README stays short (what it is, the two commands, a picture, where to go next)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rspm_drake.cli import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
PAGES = {path.relative_to(ROOT).as_posix(): path.read_text()
         for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]}  # fmt: skip
BLOCKS = [(name, block) for name, text in PAGES.items()
          for block in re.findall(r"```python\n(.*?)```", text, re.S)]  # fmt: skip
README = PAGES["README.md"]
TEST_COMMAND = "pip install -e '.[test,mujoco]' && python -m pytest"
MAIN_JOB = "pip install -e . && rspm reproduce --out reproduction"


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_python_examples_run(index):
    name, block = BLOCKS[index]
    exec(compile(block, f"{name} python block {index}", "exec"), {})


def test_every_rspm_command_named_exists():
    for name, text in PAGES.items():
        named = set(re.findall(r"\brspm ([a-z][a-z-]+)", text))
        assert named <= set(COMMANDS), f"unknown commands in {name}: {named - set(COMMANDS)}"
    assert set(re.findall(r"\brspm ([a-z][a-z-]+)", PAGES["docs/guide.md"])) >= set(COMMANDS)


def test_every_path_named_exists():
    pattern = (
        r"`((?:rspm_drake|analysis|diagrams|benchmarks|tests|tutorials|docs|examples)/[\w./-]*)`"
    )
    for name, text in PAGES.items():
        paths = {p for p in re.findall(pattern, text) if "*" not in p}
        missing = sorted(p for p in paths if not (ROOT / p).exists())
        assert not missing, f"paths named in {name} that do not exist: {missing}"
    layout = set(re.findall(pattern, PAGES["docs/architecture.md"]))
    assert len(layout) > 10


def test_the_readme_is_short_and_gives_the_two_commands_and_a_picture():
    assert len(README.splitlines()) <= 60
    assert f"```bash\n{MAIN_JOB}\n```" in README and f"```bash\n{TEST_COMMAND}\n```" in README
    (picture,) = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", README)
    assert (ROOT / picture).is_file()
    assert TEST_COMMAND in (ROOT / ".ci" / "run").read_text().replace("\n", " ")
