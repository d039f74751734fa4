"""The benchmark's results.csv: its columns, written row by row, and read back."""
from __future__ import annotations

import csv
import io
from pathlib import Path

COLUMNS = ["map", "planner", "weight", "resolution", "seed", "status", "length", "plan_time_s",
           "expansions", "nodes", "collision_checks", "verified", "search_time_s", "raw_length"]


class CsvSink:
    """results.csv written row by row, each row one write, so an interrupted sweep keeps whole rows."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", newline="")
        self._write_line(COLUMNS)

    def _write_line(self, values) -> None:
        buf = io.StringIO()
        csv.writer(buf).writerow(values)
        self._fh.write(buf.getvalue())
        self._fh.flush()

    def add(self, row: dict) -> None:
        self._write_line([_fmt(row[c]) for c in COLUMNS])

    def close(self) -> None:
        self._fh.close()


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def read_rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))
