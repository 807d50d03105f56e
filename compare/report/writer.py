"""The report's files: paths inside the output folder, CSV tables from typed rows (through
``csv.DictWriter``), JSON, and the Markdown of the sections in their fixed order.

Nothing is dropped or overwritten silently: a second file of the same name, a row of another
table, a field the table does not have, a NaN in JSON or Markdown for a section the report does
not have all raise."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from ..figures import PNG
from ..sweep import jsonable
from .rows import Row


class ReportWriter:
    """Writes into ``out``; ``section_titles`` is the order of the report's sections."""

    def __init__(self, out: Path, section_titles, fresh: bool = False):
        self.out = Path(out)
        self.fresh = fresh
        self.files: list[str] = []
        self.figure_formats = PNG  # the report sets what --figure-format asked for, with PNG
        self.section_titles = tuple(section_titles)
        if len(set(self.section_titles)) != len(self.section_titles):
            raise ValueError(f"section titles repeat: {self.section_titles}")
        self._parts: dict[str, list[str]] = {t: [] for t in self.section_titles}
        self._fresh_done: set[str] = set()

    # ------------------------------------------------------------------ files
    def path(self, name: str) -> Path:
        """The path of a file the report lists (figures, tables); each name once."""
        if Path(name).name != name:
            raise ValueError(f"{name!r}: report files are plain names inside {self.out}")
        if name in self.files:
            raise ValueError(f"{name!r} is written twice")
        self.files.append(name)
        return self.out / name

    def figure(self, name: str) -> Path:
        """The path of a figure (``name.png``) the report lists, with its other formats and its
        data CSV (:attr:`figure_formats`; PNG always, for the Markdown)."""
        path = self.path(name)
        for other in self.figure_formats.paths(path):
            if other.name != name:
                self.path(other.name)
        return path

    def results_file(self, name: str) -> Path:
        """A results file the report reads and appends to (not listed); with ``fresh`` the
        first request in this run deletes an earlier one."""
        p = self.out / name
        if self.fresh and p.exists() and name not in self._fresh_done:
            p.unlink()
        self._fresh_done.add(name)
        return p

    def write_csv(self, name: str, row_type: type[Row], rows) -> Path:
        """One table: the header is ``row_type``'s fields, every row must be a ``row_type``."""
        rows = list(rows)
        for r in rows:
            if type(r) is not row_type:
                raise TypeError(f"{name}: a {type(r).__name__} in a table of {row_type.__name__}")
        p = self.path(name)
        with open(p, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=row_type.header(), extrasaction="raise")
            w.writeheader()
            w.writerows(r.csv_dict() for r in rows)
        return p

    def write_json(self, name: str, obj) -> Path:
        p = self.path(name)
        p.write_text(dumps(obj))
        return p

    # ------------------------------------------------------------------ Markdown
    def add(self, title: str, text: str) -> None:
        """Append ``text`` to a section (its parts are joined by a newline)."""
        if title not in self._parts:
            raise KeyError(f"no section {title!r}; the report's sections are {self.section_titles}")
        self._parts[title].append(text)

    def sections_markdown(self) -> list[str]:
        """The sections that have text, in the report's order, each under its heading."""
        lines = []
        for title in self.section_titles:
            if self._parts[title]:
                lines += [f"## {title}", "", "\n".join(self._parts[title]), ""]
        return lines

    def files_markdown(self) -> list[str]:
        return ["## Files", "", ", ".join(f"`{f}`" for f in sorted(set(self.files))), ""]


def dumps(obj) -> str:
    """The report's JSON: NaN and infinities as null (``jsonable``), indented by one."""
    return json.dumps(jsonable(obj), indent=1, allow_nan=False)
