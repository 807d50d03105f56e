"""How figures are written: the project's style, the formats asked for, and each figure's data
beside it as CSV (issue 22). Numerics never import this module.

Every figure of :mod:`compare.plots` is drawn in the style ``data/fourbar.mplstyle`` (8 pt text,
the Okabe-Ito colour-blind-safe palette, :data:`ONE_COLUMN` or :data:`TWO_COLUMN` wide) and
written in each of its :class:`FigureFormats`: PNG at 300 dpi for the Markdown report and
screens, PDF with its TrueType fonts embedded and SVG with the glyphs as paths for documents that
scale. Beside it, ``<name>_data.csv`` holds what was drawn (curves, points, shaded ranges) in SI
units or the units on the axes, so that a user can redraw it in a tool of their own.
"""

from __future__ import annotations

import csv
import functools
from dataclasses import dataclass
from pathlib import Path

from fem_core.errors import FourbarInputError

from .csv_cells import csv_cell

#: Formats a figure can be written in.
FORMATS = ("png", "pdf", "svg")
STYLE = Path(__file__).with_name("data") / "fourbar.mplstyle"
#: Figure sizes (inches) of a journal's one and two columns.
ONE_COLUMN = (3.5, 2.6)
TWO_COLUMN = (7.2, 4.4)


@dataclass(frozen=True)
class FigureFormats:
    """The formats a figure is written in (``png`` first where it is one of them)."""

    formats: tuple = ("png",)

    def __post_init__(self):
        bad = [f for f in self.formats if f not in FORMATS]
        if bad or not self.formats:
            raise FourbarInputError(
                f"figure-format = {','.join(self.formats)!r}: one or more of {', '.join(FORMATS)}, comma-separated"
            )

    @classmethod
    def parse(cls, text: str) -> FigureFormats:
        """``"png,pdf"`` -> FigureFormats(("png", "pdf")), checked (one error naming the value)."""
        raw = [p.strip().lower() for p in str(text).split(",")]
        parts = tuple(dict.fromkeys(raw))
        if not all(raw):  # an empty entry ("png,", ",pdf") is a typo, not a choice
            raise FourbarInputError(f"figure-format = {text!r}: one or more of {', '.join(FORMATS)}, comma-separated")
        return cls(parts)

    def with_png(self) -> FigureFormats:
        """These formats and PNG (the Markdown report shows PNG)."""
        return self if "png" in self.formats else FigureFormats(("png", *self.formats))

    def paths(self, path: Path) -> list[Path]:
        """The files a figure named ``path`` (any suffix) is written to, data CSV last."""
        path = Path(path)
        return [path.with_suffix(f".{f}") for f in self.formats] + [data_path(path)]


PNG = FigureFormats()


def data_path(path: Path) -> Path:
    """Where the data of the figure ``path`` is written: ``<stem>_data.csv`` beside it."""
    path = Path(path)
    return path.with_name(f"{path.stem}_data.csv")


def styled(draw):
    """Decorator: draw a figure in the project's style."""

    @functools.wraps(draw)
    def wrapper(*args, **kwargs):
        import matplotlib.pyplot as plt

        with plt.style.context(STYLE):
            return draw(*args, **kwargs)

    return wrapper


def save(fig, path: Path, formats: FigureFormats = PNG) -> Path:
    """Write ``fig`` in every format (``path``'s suffix replaced), close it, and return the path
    of the PNG if written, else of the first format."""
    import matplotlib.pyplot as plt

    written = []
    for fmt in formats.formats:
        target = Path(path).with_suffix(f".{fmt}")
        fig.savefig(target, format=fmt, metadata=_metadata(fmt))
        written.append(target)
    plt.close(fig)
    return next((p for p in written if p.suffix == ".png"), written[0])


def _metadata(fmt: str) -> dict | None:
    # no creation date: the same figure gives the same file
    return {"CreationDate": None} if fmt == "pdf" else ({"Date": None} if fmt == "svg" else None)


def write_data(path: Path, rows: list[dict]) -> Path:
    """The figure's data, one row per drawn point (long format), as ``<stem>_data.csv``; the
    header is the union of the rows' keys in first-seen order, empty cells where a row has none."""
    header = list(dict.fromkeys(k for row in rows for k in row))
    target = data_path(path)
    with target.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for row in rows:
            writer.writerow([csv_cell(row.get(k)) for k in header])
    return target
