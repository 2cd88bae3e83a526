"""results.csv: one row per finished point, each appended atomically.

The file is rewritten whole beside itself and renamed over the old one for every row
(``io.atomic``), so an interrupted sweep leaves the rows it finished and never half a
row. A rerun reads it back to skip the points done; a failed point is tried again and
its new row replaces the old one.
"""
from __future__ import annotations

import csv
import io
import math
import os

from ..io.atomic import write_text

STATUS_COLUMNS = ("status", "error", "wall_s")
VERSION_COLUMNS = ("taichi_dem_version", "taichi_version", "git_commit")


def columns(keys, metric_columns) -> list[str]:
    """The header: the point's id, its parameters, status, the scene's metrics, versions."""
    return ["point", *keys, *STATUS_COLUMNS, *metric_columns, *VERSION_COLUMNS]


class ResultsFile:
    """The rows of ``path`` under a fixed header; refuses a file written with another one."""

    def __init__(self, path: str, header: list[str]):
        self.path = path
        self.header = list(header)
        self.rows: list[dict] = []
        if os.path.exists(path):
            with open(path, newline="") as f:
                reader = csv.DictReader(f)
                if reader.fieldnames != self.header:
                    raise ValueError(f"{path} has the columns {reader.fieldnames}, not this spec's "
                                     f"{self.header}: it belongs to another sweep (use another --out)")
                self.rows = list(reader)

    def finished(self) -> set[str]:
        """Ids of the points done."""
        return {r["point"] for r in self.rows if r["status"] == "done"}

    def append(self, row: dict) -> None:
        """Add ``row`` (replacing an earlier row of the same point) and rewrite the file atomically."""
        text = {c: _text(row.get(c, "")) for c in self.header}
        self.rows = [r for r in self.rows if r["point"] != text["point"]] + [text]
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, self.header, lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        write_text(self.path, buffer.getvalue())


def _text(value) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)          # every digit: a row reproduces its point
    if isinstance(value, bool):
        return "true" if value else "false"
    return " ".join(str(value).split()) if isinstance(value, str) else str(value)


TEXT_COLUMNS = {"point", "error", *STATUS_COLUMNS[:2], *VERSION_COLUMNS}


def read(path: str) -> list[dict]:
    """The rows of a results.csv, numbers as floats where they parse (ids and versions stay text)."""
    with open(path, newline="") as f:
        return [{k: v if k in TEXT_COLUMNS else _value(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _value(text: str):
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text
