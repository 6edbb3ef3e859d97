"""The tutorials run: each notebook of ``tutorials/`` (kept as a jupytext percent script, the
one format under version control) executed cell by cell in a Jupyter kernel, in a fresh
folder, as a newcomer would run it."""

from pathlib import Path

import jupytext
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "tutorials").glob("[0-9][0-9]_*.py"))
CELL_TIMEOUT_S = 600  # a cell that hangs fails instead of stalling the suite


def test_the_tutorials_are_kept_as_percent_scripts_only():
    assert len(TUTORIALS) >= 3
    assert not list((ROOT / "tutorials").rglob("*.ipynb")), "commit the .py, not the notebook"
    for path in TUTORIALS:
        text = path.read_text()
        assert "format_name: percent" in text and "# %% [markdown]" in text, path.name
        assert text.lstrip("# -\n").startswith("jupyter:"), path.name


@pytest.mark.parametrize("path", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_the_tutorial_runs_in_a_kernel(path, tmp_path):
    notebook = jupytext.read(path)
    client = NotebookClient(
        notebook, timeout=CELL_TIMEOUT_S, kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )  # fmt: skip
    client.execute()  # raises CellExecutionError, with the cell and its traceback
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert any(o.get("output_type") == "stream" for o in outputs)  # it printed its findings
