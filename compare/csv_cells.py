"""One rule for a CSV cell of the command line's tables, the report's tables and the figures'
data: an empty field for None and for a non-finite float (no value, NaN, a 2 pi resonance's
infinite peak), floats (numpy's too) to 10 significant digits, anything else as the csv module
writes it."""

from __future__ import annotations

import math


def csv_cell(value):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return f"{value:.10g}" if isinstance(value, float) else value
