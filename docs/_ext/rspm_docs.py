"""The documentation's generated pages and the ``pydrake_system`` directive.

At ``builder-inited`` it writes into ``docs/generated/`` (not under version control):

- ``api.md``: one ``automodule`` per module of the package, in the layers' order;
- ``formats.md``: the YAML formats (scenario, campaign, limits, uncertainty) from the
  dataclasses that are their schemas (``rspm_drake.schema`` rules: type, default, unit,
  range, choices) and the comment above each field;
- ``tutorials/NN_name.md``: each tutorial's jupytext percent script as a MyST page.

``.. pydrake_system::`` (the block Drake's own docs draw a system from) is shown as the
system's name with its input and output ports.
"""

from __future__ import annotations

import dataclasses
import inspect
import pkgutil
import re
import shutil
import typing
from pathlib import Path

import yaml
from docutils import nodes
from docutils.parsers.rst import Directive

LAYERS = ("errors", "io", "schema", "verdicts", "tables", "paper", "allocator", "model",
          "control", "systems", "simulation", "analysis", "reports", "cli")  # fmt: skip


class PydrakeSystem(Directive):
    """The system's name, input ports and output ports, from the directive's YAML body."""

    has_content = True

    def run(self):
        spec = yaml.safe_load("\n".join(self.content)) or {}
        inputs = ", ".join(spec.get("input_ports", [])) or "none"
        outputs = ", ".join(spec.get("output_ports", [])) or "none"
        text = f"System {spec.get('name', '?')}: inputs {inputs}; outputs {outputs}"
        return [nodes.literal_block(text, text)]


def _modules() -> list[str]:
    import rspm_drake
    import rspm_drake.analysis  # installed from analysis/, beside the package's own folder

    names = {m.name for m in pkgutil.walk_packages(rspm_drake.__path__, "rspm_drake.")}
    names |= {"rspm_drake.analysis"} | {
        m.name for m in pkgutil.walk_packages(rspm_drake.analysis.__path__, "rspm_drake.analysis.")
    }

    def layer(name: str) -> int:
        head = name.split(".")[1]
        return LAYERS.index(head) if head in LAYERS else len(LAYERS)

    return sorted(names, key=lambda n: (layer(n), n))


def _api_page() -> str:
    lines = ["# API reference", "", "Every module of the package, in the order of its layers.", ""]
    for name in _modules():
        lines += [f"## `{name}`", "", "```{eval-rst}", f".. automodule:: {name}", "```", ""]
    return "\n".join(lines)


def _comments(cls) -> dict[str, str]:
    """Field name -> the comment lines right above it (or after it) in the class body."""
    found, pending = {}, []
    for line in inspect.getsource(cls).splitlines()[1:]:
        stripped = line.strip()
        if stripped.startswith("#"):
            pending.append(stripped.lstrip("# ").strip())
            continue
        match = re.match(r"(\w+)\s*:\s*[^=]+(?:=.*)?$", stripped)
        if match and not stripped.startswith(("def ", "return", "@")):
            trailing = stripped.split("#", 1)[1].strip() if "  # " in stripped else ""
            found[match.group(1)] = " ".join([*pending, trailing]).strip()
        pending = []
    return found


def _cell(text: str) -> str:
    """``text`` for a Markdown table cell: its bars escaped, angle brackets not HTML."""
    escaped = str(text).replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")
    return escaped.replace("\n", " ")


def _section_table(cls) -> list[str]:
    from rspm_drake.schema import RULE

    hints = typing.get_type_hints(cls)
    comments = _comments(cls)
    rows = ["| key | type | default | unit | allowed | meaning |", "|---|---|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        rule = f.metadata.get(RULE)
        if f.default is not dataclasses.MISSING:
            default = f"`{f.default!r}`"
        elif f.default_factory is not dataclasses.MISSING:
            default = f"`{f.default_factory()!r}`"
        else:
            default = "required"
        allowed = ""
        if rule is not None and rule.choices:
            allowed = ", ".join(f"`{c}`" for c in rule.choices)
        elif rule is not None and rule.bounded():
            allowed = rule.expected(f.name)
        unit = rule.unit if rule is not None else ""
        kind = getattr(hints[f.name], "__name__", str(hints[f.name]))
        rows.append(
            f"| `{f.name}` | {_cell(kind)} | {_cell(default)} | {_cell(unit)} | "
            f"{_cell(allowed)} | {_cell(comments.get(f.name, ''))} |"
        )
    return rows


def _formats_page() -> str:
    from rspm_drake.model import limits, uncertainty
    from rspm_drake.model.params import MODEL_SCALES
    from rspm_drake.simulation import campaign, scenario

    lines = [
        "# File formats",
        "",
        "Generated from the dataclasses that are the schemas of the YAML files: every key, "
        "its type, default, unit and allowed values, as the strict loader checks them (an "
        "unknown key, a bad value or a missing required key is refused with the file, the "
        "line and the allowed range).",
        "",
        "## Scenario files (`rspm_drake/scenarios/*.yaml`)",
        "",
        "Top-level keys: " + ", ".join(f"`{k}`" for k in scenario._TOP_LEVEL) + ".",
        "",
    ]
    sections = {**{k: c for k, c in scenario._TOP_LEVEL.items() if c is not None},
                "ankle": scenario.AnkleConfig, "protocol": scenario.ProtocolConfig,
                "controllers[]": scenario.ControllerConfig}  # fmt: skip
    for key, cls in sections.items():
        lines += [f"### `{key}`", "", (inspect.getdoc(cls) or "").split("\n\n")[0], ""]
        lines += [*_section_table(cls), ""]
    lines += ["## Campaign files (`rspm_drake/campaigns/*.yaml`)", "",
              (campaign.__doc__ or "").split("\n\n")[0], "", "### `design`", "",
              *_section_table(campaign.Design), "", "### factors", "",
              "| factor | what it changes | unit | meaning |", "|---|---|---|---|"]  # fmt: skip
    for info in campaign.FACTORS.values():
        lines.append(f"| `{info.name}` | {info.target} | {info.unit} | {_cell(info.meaning)} |")
    lines += ["", "## Limits files (`rspm_drake/limits/*.yaml`)", ""]
    for cls in (limits.RobotLimits, limits.PatientProfile):
        lines += [f"### `{cls.__name__}`", "", *_section_table(cls), ""]
    lines += ["## Uncertainty sets (`rspm_drake/uncertainty/*.yaml`)", "",
              (uncertainty.load_uncertainty.__doc__ or "").strip(), "",
              "Factors: " + ", ".join(f"`{name}`" for name in MODEL_SCALES) + ".", ""]  # fmt: skip
    return "\n".join(lines)


def _tutorial_pages(root: Path, out: Path) -> None:
    import jupytext

    out.mkdir(parents=True, exist_ok=True)
    for path in sorted((root / "tutorials").glob("[0-9][0-9]_*.py")):
        notebook = jupytext.read(path)
        (out / f"{path.stem}.md").write_text(jupytext.writes(notebook, fmt="md"))


def _generate(app) -> None:
    docs = Path(app.srcdir)
    generated = docs / "generated"
    shutil.rmtree(generated, ignore_errors=True)  # no page left over from an earlier build
    generated.mkdir()
    (generated / "api.md").write_text(_api_page())
    (generated / "formats.md").write_text(_formats_page())
    _tutorial_pages(docs.parent, generated / "tutorials")


def setup(app):
    app.add_directive("pydrake_system", PydrakeSystem)
    app.connect("builder-inited", _generate)
    return {"parallel_read_safe": True}
