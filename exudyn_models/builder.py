"""One builder function turns a :class:`~fem_core.mechanism.Mechanism` into a ready Exudyn system.

The model, straight at the rigid-body configuration of a crank angle phi2:

* each flexible link as ``ObjectANCFCable2D`` elements (massPerLength = rho A, bendingStiffness
  = E I, axialStiffness = E A, optional bendingDamping = beta E I, axialDamping = beta E A);
  a link with ``rigid = true`` as an ``ObjectRigidBody2D`` (its node at the link's reference
  point, centre of mass at L/2, the line-mass inertia of the beam model, m L^2 / 12 about the
  centre of mass; the section's own rotary inertia m h^2 / 12, (h/L)^2 ~ 1e-4 of it, is
  neglected in both models);
* a shaft (rigid body) at O12 whose rotation is fixed (eigenanalysis) or prescribed as phi2(t)
  by a coordinate constraint with a symbolic (C++) offset function; the crank's root is clamped
  to it by an ``ObjectJointGeneric`` (x, y and rotation) on the ANCF node's rigid marker;
* pins at O23 and O34 (``ObjectJointRevolute2D`` on node position markers, rotations free) and
  the rocker pinned to ground at O41; pin masses as ``ObjectMassPoint2D`` particles between the
  two links they join;
* optionally (``cancel_forcing``) the loads that cancel the rigid-body lateral forcing of every
  flexible link at constant crank speed: a distributed load rhoA (a_rb . n) n at three Gauss
  points per element and, at each link end, minus the normal part of the rigid-body joint force
  (pin masses included). The straight, rigidly moving mechanism is then an exact solution with
  the rigid-body axial forces unchanged. The loads are symbolic functions of a few shared
  variables, which a pre-step hook sets once per time step from :mod:`exudyn_models.rigid`.

The renderer is never started. Several independent copies of the mechanism can share one
system (``copies``): a nominal and a perturbed run then share every time step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import exudyn
import exudyn.itemInterface as ii
import numpy as np
from exudyn.advancedUtilities import CreateSymbolicUserFunction
from exudyn.beams import GenerateBeamElementsAlongLine

from fem_core.kinematics import link_angles
from fem_core.mechanism import LINK_NAMES, Mechanism

from .rigid import axial_force, elongation, normal_acceleration, rigid_state

esym = exudyn.symbolic

_GAUSS3 = ((0.5 - math.sqrt(15.0) / 10.0, 5.0 / 18.0), (0.5, 8.0 / 18.0), (0.5 + math.sqrt(15.0) / 10.0, 5.0 / 18.0))


@dataclass(frozen=True)
class Motion:
    """Prescribed crank angle phi2(t) = phi0 + ... (rad): constant speed ``speed`` (rad/s) after a
    C2-smooth ramp from rest over ``ramp_time`` seconds (0: constant speed from t = 0)."""

    speed: float
    ramp_time: float = 0.0

    def angle(self, t: float) -> float:
        w, tr = self.speed, self.ramp_time
        if tr > 0.0 and t < tr:
            return w * (t * t / (2.0 * tr) + tr * (math.cos(2.0 * math.pi * t / tr) - 1.0) / (4.0 * math.pi**2))
        return w * (t - 0.5 * tr)

    def rate(self, t: float) -> float:
        w, tr = self.speed, self.ramp_time
        if tr > 0.0 and t < tr:
            return w * (t / tr - math.sin(2.0 * math.pi * t / tr) / (2.0 * math.pi))
        return w

    def symbolic(self, t, derivative: bool = False):
        """The same profile as a symbolic expression of t (for C++ user functions)."""
        w, tr = self.speed, self.ramp_time
        if derivative:
            steady = w + 0.0 * t
            if tr <= 0.0:
                return steady
            return esym.IfThenElse(t < tr, w * (t / tr - esym.sin(2.0 * math.pi * t / tr) / (2.0 * math.pi)), steady)
        steady = w * (t - 0.5 * tr)
        if tr <= 0.0:
            return steady
        ramp = w * (t * t / (2.0 * tr) + tr * (esym.cos(2.0 * math.pi * t / tr) - 1.0) / (4.0 * math.pi**2))
        return esym.IfThenElse(t < tr, ramp, steady)


@dataclass
class LinkHandles:
    """Exudyn items of one link of one copy."""

    name: str
    rigid: bool
    length: float
    angle: float
    start: np.ndarray
    nodes: list = field(default_factory=list)
    elements: list = field(default_factory=list)
    start_marker: int = -1
    end_marker: int = -1
    coordinates: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    def node_x(self) -> np.ndarray:
        """Link coordinate x of each ANCF node (empty for a rigid link)."""
        if self.rigid:
            return np.zeros(0)
        return np.linspace(0.0, self.length, len(self.nodes))


@dataclass
class FourBarModel:
    """A built Exudyn system with handles to its items."""

    mechanism: Mechanism
    phi2: float
    elements_per_link: int
    SC: object
    mbs: object
    links: list  # per copy: {link name: LinkHandles}
    shaft_node: int
    shaft_constraint: int
    motion: Motion | None
    cancel_forcing: bool
    pin_particles: list = field(default_factory=list)  # per copy: {"O23" | "O34": particle node}
    load_variables: dict = field(default_factory=dict)
    keep_alive: list = field(default_factory=list)  # symbolic functions must outlive the system
    step_size: float = 0.0

    @property
    def copies(self) -> int:
        return len(self.links)

    def copy_coordinates(self, copy: int) -> np.ndarray:
        """Global ODE2 coordinate indices of one copy's links and pin particles."""
        idx = [lk.coordinates for lk in self.links[copy].values()]
        idx += [self.mbs.GetNodeODE2Index(n) + np.arange(2) for n in self.pin_particles[copy].values()]
        return np.concatenate(idx) if idx else np.zeros(0, dtype=int)

    def set_step_size(self, h: float) -> None:
        """The fixed time step, which the pre-step hook needs to evaluate loads at t + h."""
        self.step_size = float(h)

    def residual_roundoff(self) -> float:
        """Round-off level (N) of the ODE2 residual's L2 norm, below which no Newton iteration
        can bring it: eps sqrt(sum over the flexible links' nodes, all copies, of
        (EA / l_e * max(R, l_e))^2), l_e the element length and R a bound on the node's distance
        from the origin O12 at any crank angle (x on the crank, L2 + x on the coupler, L1 + x on
        the rocker). An ANCF cable's axial force comes from differences of absolute nodal
        coordinates of size R over an element of length l_e, so it carries an error of EA eps R
        / l_e. Measured floors of the residual (full Newton, stalled) are 0.3 to 0.6 times this
        (case 1, case 4, tests/data/steel.toml at 4 to 16 elements per link): it grows with the
        axial stiffness and with the mesh as n^1.5, not with the time step."""
        mech = self.mechanism
        offset = {"crank": 0.0, "coupler": mech.crank.length, "rocker": mech.ground_length}
        total = 0.0
        for links in self.links:
            for name, h in links.items():
                if h.rigid:
                    continue
                link = getattr(mech, name)
                le = link.length / len(h.elements)
                radius = np.maximum(offset[name] + h.node_x(), le)
                total += float(np.sum((link.axial_stiffness / le * radius) ** 2))
        return float(np.finfo(float).eps * math.sqrt(total))


def _rotation_matrix(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def build_fourbar(
    mech: Mechanism,
    phi2: float = 0.0,
    elements_per_link: int = 8,
    motion: Motion | None = None,
    cancel_forcing: bool = False,
    damping: float = 0.0,
    copies: int = 1,
) -> FourBarModel:
    """Build the four-bar in Exudyn, straight at the rigid-body configuration of ``phi2`` (rad).

    Parameters
    ----------
    elements_per_link : ANCF elements on each flexible link
    motion : None keeps the shaft fixed (eigenanalysis); a :class:`Motion` prescribes phi2(t)
        = phi2 + motion.angle(t)
    cancel_forcing : add the loads that cancel the rigid-body lateral forcing (needs a motion of
        constant speed, ``ramp_time = 0``)
    damping : beta of the stiffness-proportional damping bendingDamping = beta E I,
        axialDamping = beta E A (0: none)
    copies : independent mechanisms in the same system, sharing shaft, motion and loads
    """
    if elements_per_link < 1:
        raise ValueError(f"elements_per_link = {elements_per_link}: must be at least 1")
    if cancel_forcing and (motion is None or motion.ramp_time > 0.0):
        raise ValueError("cancel_forcing needs a constant-speed motion (ramp_time = 0)")
    SC = exudyn.SystemContainer()
    mbs = SC.AddSystem()
    p3, p4 = (float(a) for a in link_angles(mech, phi2))
    angles = {"crank": float(phi2), "coupler": p3, "rocker": p4}
    o23 = mech.crank.length * np.array([math.cos(phi2), math.sin(phi2), 0.0])
    o41 = np.array([mech.ground_length, 0.0, 0.0])
    starts = {"crank": np.zeros(3), "coupler": o23, "rocker": o41}
    ground = mbs.AddObject(ii.ObjectGround(visualization=ii.VObjectGround(show=False)))
    ground_node = mbs.AddNode(ii.NodePointGround(visualization=ii.VNodePointGround(show=False)))
    ground_coordinate = mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
    # The shaft: a light rigid body at O12 whose x, y are fixed and whose rotation is phi2(t).
    shaft_node = mbs.AddNode(
        ii.NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, float(phi2)], visualization=ii.VNodeRigidBody2D(show=False))
    )
    shaft = mbs.AddObject(
        ii.ObjectRigidBody2D(
            nodeNumber=shaft_node, mass=1e-6, inertia=1e-9, visualization=ii.VObjectRigidBody2D(show=False)
        )
    )
    keep_alive = []
    shaft_constraint = -1
    for k in range(3):
        mk = mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=shaft_node, coordinate=k))
        co = mbs.AddObject(
            ii.ObjectConnectorCoordinate(
                markerNumbers=[ground_coordinate, mk], visualization=ii.VObjectConnectorCoordinate(show=False)
            )
        )
        if k == 2:
            shaft_constraint = co
    if motion is not None:

        def offset(mbs, t, itemNumber, lOffset):
            return motion.symbolic(t)

        def offset_t(mbs, t, itemNumber, lOffset):
            return motion.symbolic(t, derivative=True)

        for name, fn in (("offsetUserFunction", offset), ("offsetUserFunction_t", offset_t)):
            sym = CreateSymbolicUserFunction(mbs, fn, name, shaft_constraint)
            mbs.SetObjectParameter(shaft_constraint, name, sym)
            keep_alive.append(sym)
    shaft_marker = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=shaft, localPosition=[0.0, 0.0, 0.0]))
    ground_o41 = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=ground, localPosition=list(o41)))

    all_links, all_particles = [], []
    load_variables = {}
    for _copy in range(copies):
        links = {}
        for name in LINK_NAMES:
            link = getattr(mech, name)
            h = LinkHandles(name=name, rigid=link.rigid, length=link.length, angle=angles[name], start=starts[name])
            direction = np.array([math.cos(h.angle), math.sin(h.angle), 0.0])
            end = h.start + link.length * direction
            if link.rigid:
                node = mbs.AddNode(
                    ii.NodeRigidBody2D(
                        referenceCoordinates=[h.start[0], h.start[1], h.angle],
                        visualization=ii.VNodeRigidBody2D(show=False),
                    )
                )
                # Exudyn takes the inertia about the body's reference point (the node, at the link's
                # reference end): m L^2 / 3 for the line mass of the beam model.
                body = mbs.AddObject(
                    ii.ObjectRigidBody2D(
                        nodeNumber=node,
                        mass=link.mass,
                        inertia=link.mass * link.length**2 / 3.0,
                        centerOfMass=[0.5 * link.length, 0.0],
                        visualization=ii.VObjectRigidBody2D(show=False),
                    )
                )
                h.nodes, h.elements = [node], [body]
                h.start_marker = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=body, localPosition=[0.0, 0.0, 0.0]))
                h.end_marker = mbs.AddMarker(
                    ii.MarkerBodyPosition(bodyNumber=body, localPosition=[link.length, 0.0, 0.0])
                )
            else:
                template = ii.ObjectANCFCable2D(
                    massPerLength=link.mass_per_length,
                    bendingStiffness=link.bending_stiffness,
                    axialStiffness=link.axial_stiffness,
                    bendingDamping=damping * link.bending_stiffness,
                    axialDamping=damping * link.axial_stiffness,
                    visualization=ii.VObjectANCFCable2D(show=False),
                )
                out = GenerateBeamElementsAlongLine(mbs, list(h.start), list(end), elements_per_link, template)
                h.nodes, h.elements = list(out["nodes"]), list(out["elements"])
                h.start_marker = mbs.AddMarker(ii.MarkerNodePosition(nodeNumber=h.nodes[0]))
                h.end_marker = mbs.AddMarker(ii.MarkerNodePosition(nodeNumber=h.nodes[-1]))
            links[name] = h
        crank, coupler, rocker = links["crank"], links["coupler"], links["rocker"]
        # O12: the crank clamped to the shaft (position and rotation)
        if crank.rigid:
            root = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=crank.elements[0], localPosition=[0.0, 0.0, 0.0]))
        else:
            root = mbs.AddMarker(ii.MarkerNodeRigid(nodeNumber=crank.nodes[0]))
        mbs.AddObject(
            ii.ObjectJointGeneric(
                markerNumbers=[shaft_marker, root],
                constrainedAxes=[1, 1, 0, 0, 0, 1],
                visualization=ii.VObjectJointGeneric(show=False),
            )
        )
        # O23, O34: pins, through pin-mass particles where there are pin masses
        particles = {}
        for joint, a, b, mass in (
            ("O23", crank, coupler, mech.pin_masses.crank_coupler),
            ("O34", coupler, rocker, mech.pin_masses.coupler_rocker),
        ):
            ma = a.end_marker
            mb = b.start_marker if joint == "O23" else b.end_marker
            if mass > 0.0:
                pos = (a.start + a.length * np.array([math.cos(a.angle), math.sin(a.angle), 0.0]))[:2]
                pn = mbs.AddNode(
                    ii.NodePoint2D(referenceCoordinates=list(pos), visualization=ii.VNodePoint2D(show=False))
                )
                mbs.AddObject(
                    ii.ObjectMassPoint2D(nodeNumber=pn, mass=mass, visualization=ii.VObjectMassPoint2D(show=False))
                )
                mp = mbs.AddMarker(ii.MarkerNodePosition(nodeNumber=pn))
                particles[joint] = pn
                pairs = ((ma, mp), (mp, mb))
            else:
                pairs = ((ma, mb),)
            for m0, m1 in pairs:
                mbs.AddObject(
                    ii.ObjectJointRevolute2D(
                        markerNumbers=[m0, m1], visualization=ii.VObjectJointRevolute2D(show=False)
                    )
                )
        # O41: the rocker pinned to ground
        mbs.AddObject(
            ii.ObjectJointRevolute2D(
                markerNumbers=[ground_o41, rocker.start_marker], visualization=ii.VObjectJointRevolute2D(show=False)
            )
        )
        if cancel_forcing:
            _add_cancellation_loads(mbs, mech, links, load_variables, keep_alive)
        all_links.append(links)
        all_particles.append(particles)

    model = FourBarModel(
        mechanism=mech,
        phi2=float(phi2),
        elements_per_link=elements_per_link,
        SC=SC,
        mbs=mbs,
        links=all_links,
        shaft_node=shaft_node,
        shaft_constraint=shaft_constraint,
        motion=motion,
        cancel_forcing=cancel_forcing,
        pin_particles=all_particles,
        load_variables=load_variables,
        keep_alive=keep_alive,
    )
    if cancel_forcing:

        def pre_step(mbs, t):
            _update_load_variables(model, t)  # Exudyn passes the time at the end of the step
            return True

        mbs.SetPreStepUserFunction(pre_step)
        keep_alive.append(pre_step)
        _update_load_variables(model, 0.0)
    mbs.Assemble()
    for links in all_links:
        for h in links.values():
            h.coordinates = np.concatenate(
                [mbs.GetNodeODE2Index(n) + np.arange(4 if not h.rigid else 3) for n in h.nodes]
            )
    return model


def _variable(store: dict, name: str):
    if name not in store:
        store[name] = esym.Real(name, 0.0)
    return store[name]


def _add_cancellation_loads(mbs, mech, links, store, keep_alive):
    """Symbolic loads on the flexible links of one copy; the variables are shared by all copies."""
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
                marker = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=element, localPosition=[s * le, 0.0, 0.0]))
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


def _update_load_variables(model: FourBarModel, t: float) -> None:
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
    for copy, links in enumerate(model.links):
        for name in LINK_NAMES:
            h = links[name]
            e = unit(angle[name])
            if h.rigid:
                idx = mbs.GetNodeODE2Index(h.nodes[0])
                q[idx : idx + 2] = start[name] - ref[idx : idx + 2]
                q[idx + 2] = turn.get(name, _wrap(angle[name] - h.angle))
                continue
            lk = getattr(mech, name)
            for x, node in zip(h.node_x(), h.nodes, strict=True):
                idx = mbs.GetNodeODE2Index(node)
                u = w2 * float(elongation(mech, state, name, x))
                strain = w2 * float(axial_force(mech, state, name, x)) / lk.axial_stiffness
                q[idx : idx + 2] = start[name] + (x + u) * e - ref[idx : idx + 2]
                q[idx + 2 : idx + 4] = (1.0 + strain) * e - ref[idx + 2 : idx + 4]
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
