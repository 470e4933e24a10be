"""``summary.csv`` of a campaign: one row per run, written atomically.

Empty cells for missing values (None, NaN); floats with 6 significant digits.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from bedload.io.atomic import write_text


def format_cell(value: Any) -> str:
    """One CSV cell: empty for None and NaN, 6 significant digits for floats."""
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def write_summary(path: Path, columns: list[str], rows: list[dict[str, Any]]) -> Path:
    """Write the rows (dicts; missing keys give empty cells) under ``columns``, atomically."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([format_cell(row.get(c)) for c in columns])
    return write_text(path, buffer.getvalue())


def read_summary(path: Path) -> list[dict[str, str]]:
    """The rows of a summary.csv as dicts of strings."""
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


__all__ = ["write_summary", "read_summary", "format_cell"]
