"""The loads that cancel the rigid-body lateral forcing of every flexible link at constant crank
speed (linear-stability mode): a distributed load rhoA (a_rb . n) n at three Gauss points per
element and, at each link end, minus the normal part of the rigid-body joint force (pin masses
included). The loads are symbolic functions of a few variables shared by all copies, which a
pre-step hook sets once per time step from :mod:`exudyn_models.rigid`."""

from __future__ import annotations

import math

import exudyn
import exudyn.itemInterface as ii
from exudyn.advancedUtilities import CreateSymbolicUserFunction

from fem_core.mechanism import LINK_NAMES

from .model import FourBarModel
from .rigid import normal_acceleration, rigid_state

esym = exudyn.symbolic

_GAUSS3 = ((0.5 - math.sqrt(15.0) / 10.0, 5.0 / 18.0), (0.5, 8.0 / 18.0), (0.5 + math.sqrt(15.0) / 10.0, 5.0 / 18.0))


def _variable(store: dict, name: str):
    if name not in store:
        store[name] = esym.Real(name, 0.0)
    return store[name]


def add_cancellation_loads(mbs, mech, links, store, keep_alive, family):
    """Symbolic loads on the flexible links of one copy (elements of the beam ``family``); the
    variables are shared by all copies."""
    for name, h in links.items():
        if h.rigid:
            continue
        link = getattr(mech, name)
        nx, ny = _variable(store, f"{name}.nx"), _variable(store, f"{name}.ny")
        c0, c1 = _variable(store, f"{name}.c0"), _variable(store, f"{name}.c1")
        le = link.length / len(h.elements)
        for e, element in enumerate(h.elements):
            for s, weight in _GAUSS3:
                x = (e + s) * le
                scale = link.mass_per_length * weight * le
                local = [family.local_x(s, le), 0.0, 0.0]
                marker = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=element, localPosition=local))
                load = mbs.AddLoad(
                    ii.LoadForceVector(
                        markerNumber=marker, loadVector=[0.0, 0.0, 0.0], visualization=ii.VLoadForceVector(show=False)
                    )
                )

                sym = CreateSymbolicUserFunction(
                    mbs, _distributed_load(scale, x, c0, c1, nx, ny), "loadVectorUserFunction", load
                )
                mbs.SetLoadParameter(load, "loadVectorUserFunction", sym)
                keep_alive.append(sym)
        ends = {
            "crank": (("O23", h.end_marker),),
            "coupler": (("O23", h.start_marker), ("O34", h.end_marker)),
            "rocker": (("O41", h.start_marker), ("O34", h.end_marker)),
        }[name]
        for joint, marker in ends:
            fn = _variable(store, f"{name}.{joint}.fn")
            load = mbs.AddLoad(
                ii.LoadForceVector(
                    markerNumber=marker, loadVector=[0.0, 0.0, 0.0], visualization=ii.VLoadForceVector(show=False)
                )
            )

            sym = CreateSymbolicUserFunction(mbs, _end_load(fn, nx, ny), "loadVectorUserFunction", load)
            mbs.SetLoadParameter(load, "loadVectorUserFunction", sym)
            keep_alive.append(sym)


def _distributed_load(scale, x, c0, c1, nx, ny):
    """rhoA w l (c0 + c1 x) n at one Gauss point (Exudyn records it as a C++ expression)."""

    def load(mbs, t, loadVector):
        magnitude = scale * (c0 + x * c1)
        return [magnitude * nx, magnitude * ny, 0.0 * t]

    return load


def _end_load(fn, nx, ny):
    """-(F . n) n at a link end."""

    def load(mbs, t, loadVector):
        return [-fn * nx, -fn * ny, 0.0 * t]

    return load


def update_load_variables(model: FourBarModel, t: float) -> None:
    """Set the shared load variables to the rigid-body forcing at time t (constant speed)."""
    mech, motion = model.mechanism, model.motion
    w2 = motion.speed**2
    state = rigid_state(mech, model.phi2 + motion.angle(t))
    store = model.load_variables
    for i, name in enumerate(LINK_NAMES):
        if f"{name}.nx" not in store:
            continue
        angle = state.phi[i]
        store[f"{name}.nx"].SetValue(-math.sin(angle))
        store[f"{name}.ny"].SetValue(math.cos(angle))
        c0, c1 = normal_acceleration(mech, state, name)
        store[f"{name}.c0"].SetValue(c0 * w2)
        store[f"{name}.c1"].SetValue(c1 * w2)
        for (link, joint), value in state.normal_force.items():
            if link == name:
                store[f"{name}.{joint}.fn"].SetValue(value * w2)
