"""The memory budget of an assembly or an eigen sweep: estimates of what they need, checked
before they allocate (a ResourceLimitError naming the need and the budget, never an
out-of-memory kill)."""

from __future__ import annotations

import os

import numpy as np

from .elements import DEFAULT_ELEMENT, BeamElement, RigidLinkElement, get_element
from .errors import FourbarInputError, ResourceLimitError
from .mechanism import LINK_NAMES, Mechanism

_RIGID = RigidLinkElement()


#: Default memory budget (bytes) of one assembly or eigen sweep: 4 GiB. Override per call
#: (``memory_limit=`` of :class:`ReducedSystem`, :func:`fem_core.eigen.eigen_sweep`,
#: :func:`fem_core.modal.modal_model`) or for the process with the environment variable
#: ``FOURBAR_MEMORY_LIMIT_GB`` (GiB, e.g. 16).
MEMORY_LIMIT_BYTES = 4 * 2**30
MEMORY_LIMIT_ENV = "FOURBAR_MEMORY_LIMIT_GB"


def memory_limit(limit: float | None = None) -> float:
    """The memory budget in bytes: ``limit`` if given, else ``FOURBAR_MEMORY_LIMIT_GB`` (GiB)
    from the environment, else :data:`MEMORY_LIMIT_BYTES`."""
    if limit is not None:
        limit = float(limit)
        if not limit > 0.0:
            raise FourbarInputError(f"memory_limit = {limit!r}: must be a positive number of bytes")
        return limit
    text = os.environ.get(MEMORY_LIMIT_ENV)
    if text is None or not text.strip():
        return float(MEMORY_LIMIT_BYTES)
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value > 0.0):
        raise FourbarInputError(f"{MEMORY_LIMIT_ENV} = {text!r}: must be a positive number of GiB")
    return value * 2**30


def check_memory(estimate: float, what: str, limit: float | None = None) -> float:
    """``estimate`` (bytes), or a ResourceLimitError naming ``what``, the estimate and the budget
    (:func:`memory_limit`) when it is above the budget."""
    budget = memory_limit(limit)
    if estimate > budget:
        raise ResourceLimitError(
            f"{what}: needs about {estimate / 2**30:.3g} GiB of memory, above the limit of {budget / 2**30:.3g} GiB "
            f"(memory_limit= or the environment variable {MEMORY_LIMIT_ENV} raise it)"
        )
    return estimate


def _link_dofs(link, element: BeamElement) -> int:
    if link.rigid:
        return _RIGID.n_dof
    return element.link_dof_count(link.elements)


def assembly_memory_bytes(mech: Mechanism, element: str = DEFAULT_ELEMENT) -> float:
    """Estimated peak memory (bytes) of building a :class:`ReducedSystem`: six dense matrices
    per link and a dense link matrix over all DOFs (measured: 25 MB for mesh 60/60/60,
    estimated 28 MB)."""
    el = get_element(element)
    sizes = [_link_dofs(getattr(mech, name), el) for name in LINK_NAMES]
    n_full = sum(sizes)
    return 8.0 * (6.0 * sum(n * n for n in sizes) + n_full * n_full)


def sweep_memory_bytes(system, n_fft: int, n_modes: int, spare_modes: int = 4) -> float:
    """Estimated peak memory (bytes) of an eigen sweep and modal reduction over ``n_fft`` crank
    angles: about 24 dense n_full^2 arrays (substructure condensation and recovery, link
    matrices) and, per angle, the constraint maps and their derivatives (27 n_full) and the link
    vectors psi, psi', psi'' of the modes (3 m n_full, m = modes + spare). Measured on the steel
    crank-rocker, mesh 60/60/60 with 2 modes: 199 MB at 128 angles and 214 MB at 256 (estimated
    240 and 310 MB)."""
    n_full = system.n_full
    m = min(system.n, n_modes + spare_modes)
    return 8.0 * (24.0 * n_full * n_full + n_fft * n_full * (27.0 + 3.0 * m))
