"""The package's layers: imports go down only, never in a cycle, never take a private name.

Every import of every module is read from its source (those inside functions too), so an
import hidden in a function to dodge a cycle is still seen. The layers, bottom to top:

    foundation (errors, io, paper, allocator) <- model <- control <- systems
        <- simulation <- analysis <- reports <- cli

A module may import modules of its own layer or below; ``diagrams/`` and ``benchmarks/`` are
scripts above everything, and nothing imports them.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Source folder of each package; analysis/ installs as rspm_drake.analysis (pyproject.toml).
PACKAGE_DIRS = {"rspm_drake": ROOT / "rspm_drake", "rspm_drake.analysis": ROOT / "analysis"}
LAYERS = {
    "rspm_drake.errors": 0,
    "rspm_drake.io": 0,
    "rspm_drake.schema": 0,
    "rspm_drake.tables": 0,
    "rspm_drake.verdicts": 0,
    "rspm_drake.paper": 0,
    "rspm_drake.allocator": 0,
    "rspm_drake.cache": 0,
    "rspm_drake": 1,  # the package's front door re-exports the model
    "rspm_drake.model": 1,
    "rspm_drake.control": 2,
    "rspm_drake.systems": 3,
    "rspm_drake.simulation": 4,
    "rspm_drake.analysis": 5,
    "rspm_drake.reports": 6,
    "rspm_drake.cli": 7,
}
SCRIPT_LAYER = 8
LAYER_NAMES = (
    "foundation",
    "model",
    "control",
    "systems",
    "simulation",
    "analysis",
    "reports",
    "cli",
    "scripts",
)


def module_files() -> dict[str, Path]:
    """Every module of the installed package, by dotted name."""
    modules = {}
    for package, folder in PACKAGE_DIRS.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            name = ".".join([package, *parts])
            if package == "rspm_drake" and name.startswith("rspm_drake.analysis"):
                continue
            modules[name] = path
    return modules


MODULES = module_files()
SCRIPTS = {
    f"{path.parent.name}/{path.name}": path
    for folder in ("diagrams", "benchmarks")
    for path in sorted((ROOT / folder).glob("*.py"))
}


def layer_of(module: str) -> int:
    """The layer of a project module: its longest registered prefix."""
    best = None
    for prefix in LAYERS:
        if (module == prefix or module.startswith(prefix + ".")) and (
            best is None or len(prefix) > len(best)
        ):
            best = prefix
    assert best is not None, f"{module} is in no layer; add it to LAYERS"
    return LAYERS[best]


def imports_of(path: Path, module: str | None) -> list[tuple[int, str, list[str]]]:
    """(line, imported project module, names taken from it) for every import in the file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "rspm_drake":
                    found.append((node.lineno, alias.name, []))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative import
                package = module if path.name == "__init__.py" else module.rpartition(".")[0]
                for _ in range(node.level - 1):
                    package = package.rpartition(".")[0]
                base = f"{package}.{base}" if base else package
            if base.split(".")[0] != "rspm_drake":
                continue
            names = [alias.name for alias in node.names]
            submodules = [n for n in names if f"{base}.{n}" in MODULES]
            for name in submodules:
                found.append((node.lineno, f"{base}.{name}", []))
            others = [n for n in names if n not in submodules]
            if others or not submodules:
                found.append((node.lineno, base, others))
    return found


def test_every_import_names_a_module_of_the_package():
    for name, path in {**MODULES, **SCRIPTS}.items():
        for line, target, _ in imports_of(path, name if name in MODULES else None):
            assert target in MODULES, f"{name}:{line} imports {target}, which does not exist"


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_go_down_the_layers_and_take_no_private_name(name):
    own = layer_of(name)
    for line, target, names in imports_of(MODULES[name], name):
        theirs = layer_of(target)
        assert theirs <= own, (
            f"{name}:{line} ({LAYER_NAMES[own]}) imports {target} ({LAYER_NAMES[theirs]}): "
            "imports must go down the layers"
        )
        private = [n for n in names if n.startswith("_") and n != "__version__"]
        assert not private, f"{name}:{line} imports private name(s) {private} from {target}"


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_scripts_take_no_private_name(name):
    for line, target, names in imports_of(SCRIPTS[name], None):
        private = [n for n in names if n.startswith("_")]
        assert not private, f"{name}:{line} imports private name(s) {private} from {target}"


def test_the_module_graph_has_no_cycle():
    graph = {
        name: {target for _, target, _ in imports_of(path, name) if target != name}
        for name, path in MODULES.items()
    }
    # The package's front door is imported implicitly by every submodule; its own imports
    # are re-exports of the model and are checked by the layer test above.
    graph.pop("rspm_drake")
    for targets in graph.values():
        targets.discard("rspm_drake")
    state: dict[str, int] = {}  # 1 on the current path, 2 done

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                cycle = [*path[path.index(target) :], target]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target, [*path, target])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


def test_the_checker_sees_an_upward_and_a_private_import(tmp_path):
    """The checks above must be able to fail: a model module that imports a LeafSystem module
    from inside a function, and a private name, are both caught."""
    source = tmp_path / "bad.py"
    source.write_text(
        "def f():\n"
        "    from rspm_drake.systems.controllers import DigitalController\n"
        "    from rspm_drake.model.kinematics import _private\n"
    )
    found = imports_of(source, "rspm_drake.model.bad")
    layers = [layer_of(target) for _, target, _ in found]
    assert max(layers) > layer_of("rspm_drake.model.bad")
    assert any(n.startswith("_") for _, _, names in found for n in names)
