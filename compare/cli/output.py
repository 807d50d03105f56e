"""Formatting kept apart from computing: tables on stdout, CSV files, JSON objects."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

from compare.csv_cells import csv_cell
from compare.sweep import jsonable


def fmt(value, spec: str) -> str:
    """``value`` formatted, or '-' where there is none (None, NaN, a failed run)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    return format(value, spec)


def print_json(obj) -> None:
    """One JSON object on one line (NaN and infinities as null)."""
    print(json.dumps(jsonable(obj)))


def print_table(columns: list[tuple[str, str, int]], rows: list[dict]) -> None:
    """A plain table: ``columns`` = [(key, format spec, width)], each row a dict."""
    print(" ".join(f"{key:>{width}}" for key, _, width in columns))
    for row in rows:
        print(" ".join(f"{fmt(row.get(key), spec):>{width}}" for key, spec, width in columns))


def write_csv(
    path: Path | None, rows: list[dict], fields: list[str] | None = None, comment: list[str] | None = None
) -> Path | None:
    """``rows`` (dicts) as CSV with a header (``fields``: the columns, default the first
    row's keys); None and NaN as empty cells, floats with 10 significant digits. ``comment``:
    lines written first, each after '# ' (how the numbers were obtained)."""
    if path is None:
        return None
    fields = fields or (list(rows[0]) if rows else [])
    with open(path, "w", newline="") as fh:
        for line in comment or []:
            fh.write(f"# {line}\n")
        writer = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: csv_cell(row.get(k)) for k in fields})
    return path


def note(text: str) -> None:
    """A line for the reader on stderr (warnings, what was reused), apart from the results."""
    print(text, file=sys.stderr)


class Progress:
    """Progress bars on stderr for stages longer than a couple of seconds (off where stderr is
    not a terminal). ``start(total)`` opens a bar and returns its ``update``."""

    def __init__(self, label: str, unit: str = "speed"):
        self.label, self.unit, self._bars = label, unit, []

    def start(self, total: int):
        from tqdm import tqdm

        bar = tqdm(total=total, desc=self.label, unit=self.unit, leave=False, disable=None, dynamic_ncols=True)
        self._bars.append(bar)
        return bar.update

    def close(self) -> None:
        for bar in self._bars:
            bar.close()
        self._bars.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
