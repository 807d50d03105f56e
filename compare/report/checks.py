"""The rows of the report's summary table: checks that can fail, and rows that cannot."""

from __future__ import annotations

from dataclasses import dataclass

#: ``check``: pass / fail against a tolerance; ``info``: a measured figure; ``paper``: a
#: documented, explained difference from the paper. Only a ``check`` has a ``passed`` value.
KINDS = ("check", "info", "paper")


@dataclass
class Check:
    """One line of the summary. ``passed`` is True or False for ``kind`` "check" and None for
    the rows that cannot fail (``kind`` "info" or "paper"); anything else is refused."""

    name: str
    tolerance: str
    measured: str
    passed: bool | None
    section: str
    kind: str = "check"

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"check {self.name!r}: kind {self.kind!r} is not one of {KINDS}")
        if (self.passed is None) != (self.kind != "check"):
            raise ValueError(
                f"check {self.name!r}: kind {self.kind!r} with passed={self.passed!r} "
                "(a check passes or fails, an info or paper row has passed=None)"
            )

    @property
    def status(self) -> str:
        if self.kind == "paper":
            return "differs from the paper (explained)"
        if self.kind == "info":
            return "info"
        return "pass" if self.passed else "FAIL"

    @classmethod
    def measured_check(cls, name, tolerance, measured, passed, section) -> Check:
        """A pass / fail check (``passed`` any truth value, stored as bool)."""
        return cls(name, tolerance, measured, bool(passed), section, "check")

    @classmethod
    def info(cls, name, tolerance, measured, section) -> Check:
        """A measured figure that cannot fail."""
        return cls(name, tolerance, measured, None, section, "info")

    @classmethod
    def paper_difference(cls, name, tolerance, measured, section) -> Check:
        """A documented difference from the paper, explained in its section; cannot fail."""
        return cls(name, tolerance, measured, None, section, "paper")
