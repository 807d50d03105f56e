"""Installed package versions, for what the CLI, the report and the regression baseline say
produced them."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version


def installed_version(package: str = "flexible-fourbar", missing: str = "unknown") -> str:
    """The installed version of ``package``, or ``missing`` (a source tree that is not
    installed, or a package that is absent)."""
    try:
        return version(package)
    except PackageNotFoundError:
        return missing
