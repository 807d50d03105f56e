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
    """Set the shared load variables to the rigid-body forcing at time t (constant speed).

    The pre-step hook calls this once per time step, and the fixed steps of a run at constant
    speed land on the same crank angles every revolution: the values at those angles are
    computed once per model (:class:`ForcingTable`, the first time a step's time comes) and
    looked up afterwards. The kinematics cost about 55 us per call in Python, 10-17 % of a
    linear-stability run's solve; the lookup, a few. Values at any other time are computed."""
    table = model.forcing_table
    if table is None:
        table = model.forcing_table = ForcingTable.for_model(model)
    values = table.at(t)
    if values is None:
        values = [value for _, value in load_items(model, t)]
    for variable, value in zip(table.variables, values, strict=True):
        variable.SetValue(value)


def load_items(model: FourBarModel, t: float) -> list[tuple[str, float]]:
    """(name, value) of every load variable at time t."""
    mech, motion = model.mechanism, model.motion
    w2 = motion.speed**2
    state = rigid_state(mech, model.phi2 + motion.angle(t))
    store = model.load_variables
    out = []
    for i, name in enumerate(LINK_NAMES):
        if f"{name}.nx" not in store:
            continue
        angle = state.phi[i]
        c0, c1 = normal_acceleration(mech, state, name)
        out += [(f"{name}.nx", -math.sin(angle)), (f"{name}.ny", math.cos(angle))]
        out += [(f"{name}.c0", c0 * w2), (f"{name}.c1", c1 * w2)]
        forces = state.normal_force.items()
        out += [(f"{name}.{joint}.fn", value * w2) for (link, joint), value in forces if link == name]
    return out


class ForcingTable:
    """The load variables at the crank angles of a run's fixed steps: row k holds their values
    at t = k h, k = 0 .. steps - 1, for a model at constant speed whose revolution is a whole
    number of steps h to 1e-12 (h = period / steps: round-off; rows filled as the steps first
    come). A time t is looked up where t / h is within 1e-6 of an integer n (row n mod steps:
    the forcing repeats every revolution, which moves a value by round-off only); any other
    time, a ramped motion or a step that does not divide the revolution has no row (:meth:`at`
    returns None)."""

    def __init__(self, model: FourBarModel, steps: int):
        self.variables = [model.load_variables[name] for name, _ in load_items(model, 0.0)]
        self.h, self.steps = model.step_size, steps
        self.rows: dict[int, list[float]] = {}
        self._model = model

    @classmethod
    def for_model(cls, model: FourBarModel) -> ForcingTable:
        h, motion = model.step_size, model.motion
        steps = 0
        if h > 0.0 and motion is not None and motion.ramp_time == 0.0:
            per_revolution = 2.0 * math.pi / (motion.speed * h)
            if abs(per_revolution - round(per_revolution)) <= 1e-12 * per_revolution:
                steps = round(per_revolution)
        return cls(model, steps)

    def at(self, t: float) -> list[float] | None:
        if not self.steps:
            return None
        n = t / self.h
        k = round(n)
        if abs(n - k) > 1e-6 or k < 0:
            return None
        k %= self.steps
        row = self.rows.get(k)
        if row is None:
            row = self.rows[k] = [value for _, value in load_items(self._model, k * self.h)]
        return row
