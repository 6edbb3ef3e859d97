"""How every report prints a number and a Markdown table, written once.

A missing value (None, or NaN: a run without metrics, a fault never detected) prints as
:data:`MISSING` in every report; an infinite one (an unbounded margin, a bound that does
not exist) as "∞" or "-∞", which is a value, not a missing one. CSV files keep their own
convention (an empty cell; ``reports.formatting.write_records_csv``).

Plain helpers with no imports from the rest of the package, so every layer may use them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = [
    "MISSING",
    "format_degrees",
    "format_number",
    "format_percent",
    "format_significant",
    "markdown_table",
]

# What every report prints for a missing value.
MISSING = "—"


def _special(value) -> str | None:
    """MISSING for None or NaN, "∞" / "-∞" for an infinity, None for a finite number."""
    if value is None:
        return MISSING
    if isinstance(value, int):
        return None
    value = float(value)
    if math.isnan(value):
        return MISSING
    if math.isinf(value):
        return "∞" if value > 0 else "-∞"
    return None


def format_number(value, digits: int = 3) -> str:
    """``value`` with ``digits`` decimals; :data:`MISSING` when it is missing (None or
    NaN), "∞" / "-∞" when it is infinite."""
    special = _special(value)
    return special if special is not None else f"{value:.{digits}f}"


def format_significant(value, digits: int = 3) -> str:
    """``value`` with ``digits`` significant digits (Python's "g" format); missing and
    infinite values as :func:`format_number` prints them."""
    special = _special(value)
    return special if special is not None else f"{value:.{digits}g}"


def format_percent(fraction) -> str:
    """A signed fraction as a whole percentage ("+12 %"); :data:`MISSING` when it is
    missing."""
    special = _special(fraction)
    return special if special is not None else f"{100 * fraction:+.0f} %"


def format_degrees(radians, digits: int = 3) -> str:
    """An angle given in radians, printed in degrees with ``digits`` decimals (missing and
    infinite values as :func:`format_number` prints them)."""
    special = _special(radians)
    return special if special is not None else f"{math.degrees(radians):.{digits}f}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence]) -> str:
    """A Markdown table: the header, its rule and one line per row, each cell as ``str``
    prints it (no newline after the last line).

    Parameters
    ----------
    header : Sequence[str]
        The column titles.
    rows : Sequence[Sequence]
        The cells of each row, as many as the header has columns.

    Raises
    ------
    ValueError
        A row has another number of cells than the header.
    """
    for number, row in enumerate(rows):
        if len(row) != len(header):
            raise ValueError(
                f"row {number} of the table has {len(row)} cells; expected {len(header)} "
                f"(the header's columns: {list(header)})"
            )
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)
