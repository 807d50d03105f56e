"""The paper's published numbers (Yu & Cleghorn 2002, Tables 3, 4, 5 and 7), as package data.

Copied from the paper's tables (signs of Table 4 were lost in the PDF extraction: compare
magnitudes). Table 6 (case 3) is not available to this project.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources


@lru_cache(maxsize=1)
def paper_tables() -> dict:
    """The paper's tables as a dict with keys ``table3``, ``table4``, ``table5``, ``table7``."""
    text = resources.files("compare").joinpath("data/yu_cleghorn_2002_tables.json").read_text(encoding="utf-8")
    return json.loads(text)
