"""The report's sections, one module each, in the order the report prints them. Each module
has ``NUMBER`` (what its checks cite) and ``TITLE`` (its heading)."""

from . import (
    chart,
    critical_speeds,
    damping,
    designer,
    exudyn_crosscheck,
    frequencies,
    mode_shapes,
    paper_computed,
    validity,
)

#: the report's sections in print order (not sorted by title: this tuple is the order)
SECTIONS = (
    frequencies,
    mode_shapes,
    critical_speeds,
    chart,
    exudyn_crosscheck,
    validity,
    paper_computed,
    damping,
    designer,
)
SECTION_TITLES = tuple(s.TITLE for s in SECTIONS)
