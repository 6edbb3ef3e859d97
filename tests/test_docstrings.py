"""Every public module, class and function of the package has a docstring.

Public: a module-level class or function whose name has no leading underscore (methods such
as Drake port getters are documented by their class). Read from the source, so nothing is
imported and nothing is missed for being hard to import.
"""

from __future__ import annotations

import ast

import pytest
from test_layers import MODULES


def public_definitions(tree: ast.Module):
    """(name, node) of every public module-level class and function."""
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.ClassDef) and not node.name.startswith("_"):
            yield node.name, node


@pytest.mark.parametrize("name", sorted(MODULES))
def test_public_names_have_docstrings(name):
    tree = ast.parse(MODULES[name].read_text())
    assert ast.get_docstring(tree), f"module {name} has no docstring"
    missing = [
        qualified for qualified, node in public_definitions(tree) if not ast.get_docstring(node)
    ]
    assert not missing, f"{name}: public names without a docstring: {missing}"
