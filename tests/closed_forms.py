"""Closed forms shared by the tests (no project code but the rigid-body kinematics)."""

from __future__ import annotations

import numpy as np

from fem_core.kinematics import kinematics


def quasi_static_chord_deflection(mech, link_name: str, speed: float, x, phi2) -> np.ndarray:
    """Deflection (m) from the chord of a pinned-pinned coupler or rocker at constant crank speed,
    quasi-statically, at link coordinates ``x`` and crank angles ``phi2``: (len(phi2), len(x)).

    A simply supported Euler-Bernoulli beam under the d'Alembert load -rhoA a_n(x) w2^2 of its
    rigid-body normal acceleration a_n(x) = a0 + a1 x (fem_core's kinematics): coupler a0 =
    -L2 sin(phi2 - phi3) (a_O23 = -L2 e2 w2^2), a1 = g3; rocker (pivoted at O41) a0 = 0, a1 = g4.
    Uniform load q0: w = q0 x (L^3 - 2 L x^2 + x^3) / (24 EI); triangular load qL x / L:
    w = qL x (7 L^4 - 10 L^2 x^2 + 3 x^4) / (360 EI L)."""
    phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
    kin = kinematics(mech, phi2)
    link = getattr(mech, link_name)
    length, ei = link.length, link.bending_stiffness
    x = np.asarray(x, dtype=float)[None, :]
    if link_name == "coupler":
        a0, a1 = -mech.crank.length * np.sin(phi2 - kin.phi3), kin.g3
    elif link_name == "rocker":
        a0, a1 = np.zeros_like(phi2), kin.g4
    else:
        raise ValueError(f"{link_name}: the closed form is for the pinned-pinned coupler and rocker")
    q0 = (-link.mass_per_length * a0 * speed**2)[:, None]
    ql = (-link.mass_per_length * a1 * length * speed**2)[:, None]
    w = q0 * x * (length**3 - 2.0 * length * x**2 + x**3) / (24.0 * ei)
    return w + ql * x * (7.0 * length**4 - 10.0 * length**2 * x**2 + 3.0 * x**4) / (360.0 * ei * length)


def quasi_static_peak(mech, link_name: str, speed: float, nodes: int = 9, samples: int = 16) -> float:
    """Largest |quasi-static chord deflection| (m) of a link at ``nodes`` evenly spaced points
    (ends included) and ``samples`` evenly spaced crank angles."""
    x = np.linspace(0.0, getattr(mech, link_name).length, nodes)
    phi2 = 2.0 * np.pi * np.arange(samples) / samples
    return float(np.abs(quasi_static_chord_deflection(mech, link_name, speed, x, phi2)).max())


def modal_equations(system, speed: float):
    """The right-hand side of f'' + c f' + (lam / w^2 + p) f = 0 (' = d/dphi, e = 1), first
    order in y = (f, f'), evaluated from the system's Fourier coefficients directly: for scipy's
    integrators, independent of fem_core's Floquet. ``rhs(phi, y)`` takes y of shape (2n,) or
    (2n, k) flattened."""
    n = system.n
    lam, c, p = (system.coefficients(name) for name in ("lam", "c", "p"))
    h = lam.shape[0] // 2  # coefficients of m = -h..h; the matrices are real: use m = 0..h
    m = np.arange(h + 1)

    def real_series(coef):  # A(phi) = sum_m a_m cos(m phi) + b_m sin(m phi)
        pos = coef[h:].reshape(h + 1, n * n)
        a = 2.0 * pos.real
        a[0] *= 0.5
        return np.vstack([a, -2.0 * pos.imag])

    stiff, gyro = real_series(lam / speed**2 + p), real_series(c)

    def rhs(phi, y):
        trig = np.concatenate([np.cos(m * phi), np.sin(m * phi)])
        y = y.reshape(2 * n, -1)
        k, g = (trig @ stiff).reshape(n, n), (trig @ gyro).reshape(n, n)
        return np.concatenate([y[n:], -k @ y[:n] - g @ y[n:]]).ravel()

    return rhs
