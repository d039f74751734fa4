"""Small helpers for the Markdown tables the benchmarks write."""
from __future__ import annotations

import math


def cell(x, spec: str = ".3g") -> str:
    """``x`` formatted with ``spec``, or an en dash when it is missing (None or NaN)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    return format(x, spec)


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table: the header, its separator and one line per row of cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"
