"""Every public module, class and function of the package has a docstring, and every public
function or method with three or more parameters a numpydoc Parameters section that names
each of them.

Public: a module-level class or function whose name has no leading underscore (methods such
as Drake port getters are documented by their class); for the Parameters sections also the
public methods of public classes. Read from the source, so nothing is imported and nothing
is missed for being hard to import.
"""

from __future__ import annotations

import ast
import re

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


MIN_PARAMETERS = 3  # a function with this many parameters or more has a Parameters section
_SECTION = re.compile(r"^Parameters\n-{10,}\n(.*?)(?=^\S[^\n]*\n-{3,}\n|\Z)", re.M | re.S)
_NAMES = re.compile(r"^(\*{0,2}\w+(?:\s*,\s*\*{0,2}\w+)*)\s*(?::.*)?$")


def parameter_names(function: ast.FunctionDef, method: bool) -> list[str]:
    """The named parameters of ``function`` (``self`` / ``cls`` of a method left out)."""
    a = function.args
    names = [arg.arg for arg in (*a.posonlyargs, *a.args, *a.kwonlyargs)]
    if method and names and names[0] in ("self", "cls"):
        names = names[1:]
    return names


def documented_parameters(docstring: str) -> set[str] | None:
    """The names a numpydoc Parameters section documents (its unindented lines, ``a, b :
    type`` naming several), or None without a section."""
    found = _SECTION.search(docstring)
    if found is None:
        return None
    names = set()
    for line in found.group(1).splitlines():
        match = _NAMES.match(line) if line and not line[0].isspace() else None
        if match:
            names.update(n.strip().lstrip("*") for n in match.group(1).split(","))
    return names


def public_functions(tree: ast.Module):
    """(qualified name, node, is a method) of every public function and public method of a
    public class, module level."""
    for name, node in public_definitions(tree):
        if isinstance(node, ast.FunctionDef):
            yield name, node, False
            continue
        for member in node.body:
            if isinstance(member, ast.FunctionDef) and not member.name.startswith("_"):
                yield f"{name}.{member.name}", member, True


def missing_parameter_sections(source: str) -> list[str]:
    """What a module's public functions with >= MIN_PARAMETERS parameters lack: the section,
    or the names of parameters it does not document."""
    problems = []
    for qualified, node, method in public_functions(ast.parse(source)):
        names = parameter_names(node, method)
        if len(names) < MIN_PARAMETERS:
            continue
        documented = documented_parameters(ast.get_docstring(node) or "")
        if documented is None:
            problems.append(f"{qualified}: no Parameters section")
        elif undocumented := [n for n in names if n not in documented]:
            problems.append(f"{qualified}: Parameters does not name {undocumented}")
    return problems


def test_the_parameters_check_reads_numpydoc():
    source = (
        "def f(a, b, *, c=1):\n"
        '    """Doc.\n\n    Parameters\n    ----------\n    a, b : float\n'
        "        Two.\n    c : int\n        One.\n\n    Returns\n    -------\n"
        '    d : int\n        Not a parameter.\n    """\n'
        "def g(a, b, c):\n"
        '    """Doc.\n\n    Parameters\n    ----------\n    a : float\n'
        '        b is described here, not named.\n    """\n'
        'def h(a, b, c):\n    """No section."""\n'
        'class K:\n    """A class."""\n'
        '    def m(self, a, b):\n        """Two parameters: no section needed."""\n'
    )
    assert missing_parameter_sections(source) == [
        "g: Parameters does not name ['b', 'c']",
        "h: no Parameters section",
    ]


@pytest.mark.parametrize("name", sorted(MODULES))
def test_functions_with_three_parameters_document_them(name):
    missing = missing_parameter_sections(MODULES[name].read_text())
    assert not missing, f"{name}: {missing}"
