"""The docstrings' examples (``>>>`` lines, numpydoc Examples sections) run and print what
they say, module by module; and the modules a newcomer starts from have examples.

Each module whose source holds an example is imported and its examples run by the standard
``doctest`` runner (``...`` matches any text, whitespace runs compare equal).
"""

from __future__ import annotations

import doctest
import importlib

import pytest
from test_layers import MODULES

WITH_EXAMPLES = sorted(name for name, path in MODULES.items() if ">>> " in path.read_text())
# Where the API reference's reader starts: each of these teaches by an example.
TEACHING_MODULES = (
    "rspm_drake.model.kinematics",
    "rspm_drake.model.params",
    "rspm_drake.model.dynamics",
    "rspm_drake.simulation.scenario",
)
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def test_the_starting_modules_have_examples():
    assert not set(TEACHING_MODULES) - set(WITH_EXAMPLES), (
        f"modules without a docstring example: {sorted(set(TEACHING_MODULES) - set(WITH_EXAMPLES))}"
    )


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    tests = doctest.DocTestFinder().find(module, name, globs={})
    attempted = 0
    for test in tests:
        if test.examples:
            result = runner.run(test, out=lambda text: print(text, end=""))
            attempted += result.attempted
            assert result.failed == 0, f"{test.name}: {result.failed} example(s) failed"
    assert attempted > 0, f"{name} mentions '>>> ' but no example of it was found and run"
