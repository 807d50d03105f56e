"""Mode shapes of the mechanism drawn in the plane: the paper's Fig. 7.

A reduced mode vector q_r becomes the link DOFs q_full = T(phi2) q_r; each link's axial and
lateral displacement fields u(x), v(x) (in its moving frame, from the element shape functions)
are added to its rigid-body position: r(x) = o + (x + s u) e + s v n, with a drawing scale s.
"""

from __future__ import annotations

import numpy as np

from .assembly import ReducedSystem
from .kinematics import link_angles


def mode_shape_geometry(system: ReducedSystem, phi2: float, mode: np.ndarray, scale: float, n_points: int = 41):
    """Undeformed and deformed link centre lines for one mode at crank angle ``phi2``.

    Parameters
    ----------
    mode : (n,) reduced mode vector (e.g. mass-normalised, from :func:`natural_frequencies`)
    scale : drawing scale: the largest lateral displacement of the drawn mode, in metres

    Returns
    -------
    dict link name -> (undeformed (n_points, 2), deformed (n_points, 2)), in metres
    """
    mech = system.mechanism
    q_full = system.full_vectors(np.asarray(mode, dtype=float)[None, :], [phi2])[0]
    p3, p4 = (float(a) for a in link_angles(mech, phi2))
    angles = {"crank": float(phi2), "coupler": p3, "rocker": p4}
    o23 = mech.crank.length * np.array([np.cos(phi2), np.sin(phi2)])
    origins = {"crank": np.zeros(2), "coupler": o23, "rocker": np.array([mech.ground_length, 0.0])}
    fields = {}
    largest = 0.0
    for lm in system.links:
        x = np.linspace(0.0, lm.length, n_points)
        u, _, v, _, _ = lm.shape_functions(x)
        q = q_full[system.link_slices[lm.name]]
        fields[lm.name] = (x, u @ q, v @ q)
        largest = max(largest, float(np.max(np.abs(v @ q))))
    factor = scale / largest if largest > 0.0 else 0.0
    out = {}
    for name, (x, u, v) in fields.items():
        e = np.array([np.cos(angles[name]), np.sin(angles[name])])
        n = np.array([-e[1], e[0]])
        base = origins[name] + x[:, None] * e
        out[name] = (base, base + factor * (u[:, None] * e + v[:, None] * n))
    return out
