"""Physical diagnostics behind the stability results: how strong the parametric excitation is.
(docs/formulation.md section 17)

Used to explain where and why the results differ from the paper's Tables 6 and 7: the size of
the rigid-body axial force against the Euler load, and the one-mode Mathieu parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.integrate

from .. import fourier
from ..forces import force_analysis
from ..mechanism import Mechanism
from ..modal import ModalModel


@dataclass(frozen=True)
class AxialForceMargin:
    """Peak rigid-body compression of a link against its pinned-pinned Euler load.

    ``peak_compression_per_w2`` (N s^2): max over the cycle and the link of -N(x) / w2^2;
    ``euler_load`` (N): pi^2 E I / L^2; ``euler_speed`` (rad/s): the crank speed at which the
    peak compression reaches the Euler load, sqrt(euler_load / peak_compression_per_w2).
    ``measure``: "pointwise" (the largest compression anywhere on the link, an upper bound) or
    "first-sine-mode" (the compression weighted by the first pinned-pinned buckling mode,
    int N cos^2(pi x / L) dx / int cos^2(pi x / L) dx: the Rayleigh quotient of the geometric
    stiffness in sin(pi x / L), which is what buckles that mode).
    """

    link: str
    peak_compression_per_w2: float
    peak_angle: float
    euler_load: float
    measure: str = "pointwise"

    @property
    def euler_speed(self) -> float:
        if self.peak_compression_per_w2 <= 0.0:
            return float("inf")
        return float(np.sqrt(self.euler_load / self.peak_compression_per_w2))

    def ratio(self, speeds) -> np.ndarray:
        """Peak compression / Euler load at crank speeds (rad/s)."""
        return np.asarray(speeds, dtype=float) ** 2 * self.peak_compression_per_w2 / self.euler_load


MEASURES = ("pointwise", "first-sine-mode")


def axial_force_margin(
    mech: Mechanism,
    link_name: str = "coupler",
    n_angles: int = 1024,
    n_points: int = 41,
    measure: str = "pointwise",
) -> AxialForceMargin:
    """Peak compressive axial force of ``link_name`` over the crank cycle (per w2^2), pointwise or
    weighted by the first sine mode (see :class:`AxialForceMargin`)."""
    if measure not in MEASURES:
        raise ValueError(f"measure = {measure!r}: one of {MEASURES}")
    phi = fourier.sample_angles(n_angles)
    fa = force_analysis(mech, phi)
    link = getattr(mech, link_name)
    x = np.linspace(0.0, link.length, n_points)
    n = fa.axial_force_distribution(mech, link_name, x)
    if measure == "pointwise":
        compression = -n.min(axis=1)
    else:
        # N(x) is quadratic in x, so Simpson's rule on an odd number of points is exact for
        # N cos^2 up to the cos^2 factor's own (tiny, O(h^4)) error.
        weight = np.cos(np.pi * x / link.length) ** 2
        compression = -scipy.integrate.simpson(n * weight, x=x, axis=1) / scipy.integrate.simpson(weight, x=x)
    k = int(np.argmax(compression))
    return AxialForceMargin(
        link=link_name,
        peak_compression_per_w2=float(compression[k]),
        peak_angle=float(phi[k]),
        euler_load=link.euler_load(),
        measure=measure,
    )


def mathieu_parameters(modal: ModalModel, speeds, mode: int = 0):
    """One-mode Mathieu parameters (a, q) of eq. (32) restricted to one modal coordinate.

    f'' + g(phi) f = 0 with g = Lambda_jj / w^2 + P_jj (C_jj = 0, C being skew). With
    phi = 2 t this is Mathieu's d^2f/dt^2 + (a - 2 q cos 2t) f = 0 to first harmonic order:
    a = 4 mean(g), q = 2 |g_1| (the first harmonic's amplitude). The first tongue lies near
    a = 1; instability needs roughly |q| > |a - 1| near it, and a < 0 (average negative
    stiffness, a buckled link) is unstable outright.

    Returns arrays a, q of the shape of ``speeds``.
    """
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    lam = modal.lam[:, mode, mode]
    p = modal.p[:, mode, mode]
    lam_c, lam_s = fourier.harmonics(lam, 2)
    p_c, p_s = fourier.harmonics(p, 2)
    g0 = lam_c[0] / speeds**2 + p_c[0]
    g1 = np.hypot(lam_c[1] / speeds**2 + p_c[1], lam_s[1] / speeds**2 + p_s[1])
    return 4.0 * g0, 2.0 * g1
