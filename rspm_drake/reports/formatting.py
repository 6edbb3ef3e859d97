"""What the reproduction's files share: CSV tables and matplotlib figures.

Plain helpers with public names, so that every report module uses one copy. Numbers and
Markdown tables are printed by the foundation's :mod:`rspm_drake.tables`, which the
analysis reports use too.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Sequence
from pathlib import Path

from rspm_drake.io import save_figure, write_text_atomic

__all__ = [
    "csv_row",
    "legend",
    "pyplot",
    "save_png",
    "write_records_csv",
]

# Figures of the report are saved at this resolution (dots per inch).
FIGURE_DPI = 110


# -- CSV ------------------------------------------------------------------------------------
def csv_row(record) -> dict:
    """The CSV columns of a record dataclass: its fields, except those marked
    ``metadata={"csv": False}`` (what the findings need but the table does not print)."""
    return {
        field.name: getattr(record, field.name)
        for field in dataclasses.fields(record)
        if field.metadata.get("csv", True)
    }


def write_records_csv(records: Sequence, path: Path) -> None:
    """One CSV row per record (dataclass), its columns in field order; None as an empty cell."""
    rows = [csv_row(record) for record in records]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    write_text_atomic(path, buffer.getvalue())


# -- figures --------------------------------------------------------------------------------
def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (the reports only save files)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(figure, path: Path) -> str:
    """Lay out, save and close ``figure``; returns the file's name (for the report's list)."""
    figure.tight_layout()
    save_figure(figure, path, dpi=FIGURE_DPI)
    pyplot().close(figure)
    return path.name


def legend(ax, **kwargs) -> None:
    """A legend on ``ax`` only when something labelled was drawn (an empty one warns)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kwargs)
