"""The exact straight solution of the linear-stability mode: the rigidly moving mechanism with
its rigid-body axial strain, as Exudyn coordinates of every copy."""

from __future__ import annotations

import math

import exudyn
import numpy as np

from fem_core.mechanism import LINK_NAMES

from .model import FourBarModel
from .rigid import axial_force, elongation, rigid_state


def exact_configuration(model: FourBarModel, t: float) -> np.ndarray:
    """ODE2 displacements (all copies) of the exact straight solution of the linear-stability
    mode at time t: the rigidly moving mechanism carrying its rigid-body axial force N(x) as axial
    strain N / EA (quasi-static: the links' axial modes lie far above the forcing), the links
    turned by the tiny angles that keep the loop closed with the elongated links."""
    mech, motion, mbs = model.mechanism, model.motion, model.mbs
    w2 = motion.rate(t) ** 2
    state = rigid_state(mech, model.phi2 + motion.angle(t))
    unit = lambda a: np.array([math.cos(a), math.sin(a)])  # noqa: E731
    normal = lambda a: np.array([-math.sin(a), math.cos(a)])  # noqa: E731
    p2, p3, p4 = state.phi
    dl = {name: w2 * float(elongation(mech, state, name, getattr(mech, name).length)) for name in LINK_NAMES}
    # L3 d3 n3 - L4 d4 n4 = dL4 e4 - dL2 e2 - dL3 e3 (linearised loop closure)
    rhs = dl["rocker"] * unit(p4) - dl["crank"] * unit(p2) - dl["coupler"] * unit(p3)
    mat = np.column_stack([mech.coupler.length * normal(p3), -mech.rocker.length * normal(p4)])
    d3, d4 = np.linalg.solve(mat, rhs)
    angle = {"crank": p2, "coupler": p3 + d3, "rocker": p4 + d4}
    o23 = np.array(state.o23) + dl["crank"] * unit(p2)
    start = {"crank": np.zeros(2), "coupler": o23, "rocker": np.array([mech.ground_length, 0.0])}
    o34 = o23 + (mech.coupler.length + dl["coupler"]) * unit(angle["coupler"])
    ref = mbs.systemData.GetODE2Coordinates(configuration=exudyn.ConfigurationType.Reference)
    q = np.zeros(ref.size)
    turn = {"crank": motion.angle(t)}  # the crank's rotation grows without bound: keep it continuous
    nodal = {}  # per flexible link: (positions, slope vectors) of its nodes, the same in every copy
    for name, h in model.links[0].items():
        if not h.rigid:
            x = h.node_x()
            u = w2 * np.array([float(elongation(mech, state, name, xi)) for xi in x])
            strain = w2 * np.array([float(axial_force(mech, state, name, xi)) for xi in x])
            e = unit(angle[name])
            nodal[name] = (
                start[name] + np.outer(x + u, e),
                np.outer(1.0 + strain / getattr(mech, name).axial_stiffness, e),
            )
    for copy, links in enumerate(model.links):
        for name in LINK_NAMES:
            h = links[name]
            if h.rigid:
                idx = mbs.GetNodeODE2Index(h.nodes[0])
                q[idx : idx + 2] = start[name] - ref[idx : idx + 2]
                q[idx + 2] = turn.get(name, _wrap(angle[name] - h.angle))
                continue
            positions, slopes = nodal[name]
            for i, node in enumerate(h.nodes):
                idx = mbs.GetNodeODE2Index(node)
                q[idx : idx + 2] = positions[i] - ref[idx : idx + 2]
                if model.beam.name == "ancf":
                    q[idx + 2 : idx + 4] = slopes[i] - ref[idx + 2 : idx + 4]
                else:  # the section's rotation: the link's, no shear in the straight solution
                    q[idx + 2] = turn.get(name, _wrap(angle[name] - h.angle))
        for joint, particle in model.pin_particles[copy].items():
            idx = mbs.GetNodeODE2Index(particle)
            q[idx : idx + 2] = (o23 if joint == "O23" else o34) - ref[idx : idx + 2]
    idx = mbs.GetNodeODE2Index(model.shaft_node)
    q[idx + 2] = motion.angle(t)
    return q


def exact_state(model: FourBarModel, t: float, dt: float | None = None):
    """(displacements, velocities) of the exact straight solution at time t; the velocities by
    central differences of :func:`exact_configuration` (the configuration is smooth in t)."""
    dt = dt or 1e-6 * 2.0 * math.pi / model.motion.speed
    q = exact_configuration(model, t)
    v = (exact_configuration(model, t + dt) - exact_configuration(model, t - dt)) / (2.0 * dt)
    return q, v


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
