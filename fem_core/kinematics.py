"""Rigid-body kinematics of the four-bar at constant crank speed (docs/formulation.md section 1).

Ground pivot O12 at the origin, O41 at (L1, 0); crank pin O23 = L2 (cos phi2, sin phi2). The
coupler O23 -> O34 and rocker O41 -> O34 close the loop. All velocities scale with w2 and all
accelerations with w2^2, so everything is returned normalised: w~i = w_i / w2 = d phi_i / d phi2
and g_i = alpha_i / w2^2 = d^2 phi_i / d phi2^2, in closed form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mechanism import Mechanism


@dataclass(frozen=True)
class Kinematics:
    """Link angles and their normalised rates at crank angles ``phi2`` (arrays of equal shape).

    ``w[i]`` and ``g[i]`` for i in (2, 3, 4) are d phi_i / d phi2 and d^2 phi_i / d phi2^2; the
    crank has w2 = 1, g2 = 0.
    """

    phi2: np.ndarray
    phi3: np.ndarray
    phi4: np.ndarray
    w3: np.ndarray
    w4: np.ndarray
    g3: np.ndarray
    g4: np.ndarray

    @property
    def angles(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (self.phi2, self.phi3, self.phi4)

    @property
    def rates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(w~2, w~3, w~4) = (1, w3/w2, w4/w2)."""
        return (np.ones_like(self.phi2), self.w3, self.w4)

    @property
    def accelerations(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(g2, g3, g4) = (0, alpha3/w2^2, alpha4/w2^2)."""
        return (np.zeros_like(self.phi2), self.g3, self.g4)


def link_angles(mech: Mechanism, phi2) -> tuple[np.ndarray, np.ndarray]:
    """Coupler and rocker angles (phi3, phi4) for crank angles ``phi2`` (rad).

    Intersects the circle of radius L3 about O23 with the circle of radius L4 about O41. The open
    branch has O34 to the left of the directed line O23 -> O41 (above the ground line at
    phi2 = 0); the crossed branch is its mirror image.
    """
    phi2 = np.asarray(phi2, dtype=float)
    l1, l2, l3, l4 = (mech.ground_length, mech.crank.length, mech.coupler.length, mech.rocker.length)
    ax, ay = l2 * np.cos(phi2), l2 * np.sin(phi2)
    dx, dy = l1 - ax, -ay  # O23 -> O41
    s2 = dx * dx + dy * dy
    cos_gamma = (l3 * l3 + s2 - l4 * l4) / (2.0 * l3 * np.sqrt(s2))
    gamma = np.arccos(np.clip(cos_gamma, -1.0, 1.0))
    beta = np.arctan2(dy, dx)
    phi3 = beta + gamma if mech.branch == "open" else beta - gamma
    bx, by = ax + l3 * np.cos(phi3), ay + l3 * np.sin(phi3)
    phi4 = np.arctan2(by, bx - l1)
    return phi3, phi4


def kinematics(mech: Mechanism, phi2) -> Kinematics:
    """Angles and normalised angular velocities and accelerations at crank angles ``phi2``.

    From the velocity loop L2 e2' + L3 w~3 e3' = L4 w~4 e4' (e' = d e / d phi) dotted with e4 and
    e3, and the acceleration loop -L2 e2 + L3 (g3 e3' - w~3^2 e3) = L4 (g4 e4' - w~4^2 e4)
    likewise. The denominators carry sin(phi3 - phi4), which vanishes only for a linkage that
    folds; :class:`~fem_core.mechanism.Mechanism` rejects those.
    """
    phi2 = np.asarray(phi2, dtype=float)
    phi3, phi4 = link_angles(mech, phi2)
    l2, l3, l4 = mech.crank.length, mech.coupler.length, mech.rocker.length
    s34 = np.sin(phi3 - phi4)
    c34 = np.cos(phi3 - phi4)
    w3 = l2 * np.sin(phi4 - phi2) / (l3 * s34)
    w4 = l2 * np.sin(phi3 - phi2) / (l4 * s34)
    g3 = -(l2 * np.cos(phi2 - phi4) + l3 * w3**2 * c34 - l4 * w4**2) / (l3 * s34)
    g4 = (-l2 * np.cos(phi2 - phi3) - l3 * w3**2 + l4 * w4**2 * c34) / (l4 * s34)
    return Kinematics(phi2=phi2, phi3=phi3, phi4=phi4, w3=w3, w4=w4, g3=g3, g4=g4)


def joint_positions(mech: Mechanism, phi2) -> dict[str, np.ndarray]:
    """Positions (..., 2) of O12, O23, O34, O41 at crank angles ``phi2``."""
    phi2 = np.asarray(phi2, dtype=float)
    phi3, _ = link_angles(mech, phi2)
    o23 = mech.crank.length * np.stack([np.cos(phi2), np.sin(phi2)], axis=-1)
    o34 = o23 + mech.coupler.length * np.stack([np.cos(phi3), np.sin(phi3)], axis=-1)
    zeros = np.zeros_like(o23)
    o41 = zeros + np.array([mech.ground_length, 0.0])
    return {"O12": zeros, "O23": o23, "O34": o34, "O41": o41}
