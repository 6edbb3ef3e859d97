"""The README says what is true: its Python examples run, every ``rspm`` command it names
exists, and every path of its layout table is in the tree."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rspm_drake.cli import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


@pytest.mark.parametrize("index", range(len(re.findall(r"```python\n", README))))
def test_python_examples_run(index):
    block = re.findall(r"```python\n(.*?)```", README, re.S)[index]
    exec(compile(block, f"README.md python block {index}", "exec"), {})


def test_every_rspm_command_named_exists():
    named = set(re.findall(r"\brspm ([a-z][a-z-]+)", README))
    assert named, "the README names no rspm command"
    assert named <= set(COMMANDS), f"unknown commands in the README: {named - set(COMMANDS)}"


def test_every_path_in_the_layout_table_exists():
    table = README[README.index("## Layout") :].split("\n## ")[0]
    paths = set(re.findall(r"`((?:rspm_drake|analysis|diagrams|benchmarks|tests)/[\w./]*)`", table))
    assert len(paths) > 5
    missing = sorted(p for p in paths if not (ROOT / p).exists())
    assert not missing, f"paths in the README's layout table that do not exist: {missing}"
