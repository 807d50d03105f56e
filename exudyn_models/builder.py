"""One builder function turns a :class:`~fem_core.mechanism.Mechanism` into a ready Exudyn system.

The model, straight at the rigid-body configuration of a crank angle phi2:

* each flexible link as ``ObjectANCFCable2D`` elements (massPerLength = rho A, bendingStiffness
  = E I, axialStiffness = E A, optional bendingDamping = beta E I, axialDamping = beta E A), or
  with ``beam="geometrically-exact"`` as ``ObjectBeamGeometricallyExact2D`` elements (also
  shearStiffness = kappa G A and crossSectionInertia = rho I; :mod:`exudyn_models.beams`);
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
from dataclasses import dataclass

import exudyn
import exudyn.itemInterface as ii
import numpy as np
from exudyn.advancedUtilities import CreateSymbolicUserFunction
from exudyn.beams import GenerateBeamElementsAlongLine

from fem_core.kinematics import link_angles
from fem_core.mechanism import LINK_NAMES, Mechanism

from .beams import DEFAULT_BEAM, BeamFamily, beam_family
from .cancellation import add_cancellation_loads, update_load_variables
from .exact import exact_configuration, exact_state
from .model import FourBarModel, LinkHandles, Motion

__all__ = ["FourBarModel", "LinkHandles", "Motion", "build_fourbar", "exact_configuration", "exact_state"]


@dataclass
class _Shaft:
    """The items every copy attaches to: the shaft at O12 and the ground point O41."""

    node: int
    constraint: int
    marker: int
    ground_o41: int


def build_fourbar(
    mech: Mechanism,
    phi2: float = 0.0,
    elements_per_link: int = 8,
    motion: Motion | None = None,
    cancel_forcing: bool = False,
    damping: float = 0.0,
    copies: int = 1,
    beam: str = DEFAULT_BEAM,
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
    beam : the flexible links' element family (:mod:`exudyn_models.beams`)
    """
    if elements_per_link < 1:
        raise ValueError(f"elements_per_link = {elements_per_link}: must be at least 1")
    family = beam_family(beam)
    if cancel_forcing and (motion is None or motion.ramp_time > 0.0):
        raise ValueError("cancel_forcing needs a constant-speed motion (ramp_time = 0)")
    SC = exudyn.SystemContainer()
    mbs = SC.AddSystem()
    keep_alive = []
    shaft = _add_shaft(mbs, mech, phi2, motion, keep_alive)
    p3, p4 = (float(a) for a in link_angles(mech, phi2))
    angles = {"crank": float(phi2), "coupler": p3, "rocker": p4}
    o23 = mech.crank.length * np.array([math.cos(phi2), math.sin(phi2), 0.0])
    starts = {"crank": np.zeros(3), "coupler": o23, "rocker": np.array([mech.ground_length, 0.0, 0.0])}
    all_links, all_particles = [], []
    load_variables = {}
    for _copy in range(copies):
        links = {
            name: _add_link(
                mbs, getattr(mech, name), name, angles[name], starts[name], elements_per_link, damping, family
            )
            for name in LINK_NAMES
        }
        particles = _add_joints(mbs, mech, links, shaft)
        if cancel_forcing:
            add_cancellation_loads(mbs, mech, links, load_variables, keep_alive, family)
        all_links.append(links)
        all_particles.append(particles)
    model = FourBarModel(
        mechanism=mech,
        phi2=float(phi2),
        elements_per_link=elements_per_link,
        SC=SC,
        mbs=mbs,
        links=all_links,
        shaft_node=shaft.node,
        shaft_constraint=shaft.constraint,
        motion=motion,
        cancel_forcing=cancel_forcing,
        pin_particles=all_particles,
        load_variables=load_variables,
        keep_alive=keep_alive,
        beam=family,
    )
    _finish(model)
    return model


def _add_shaft(mbs, mech: Mechanism, phi2: float, motion: Motion | None, keep_alive: list) -> _Shaft:
    """Ground, and the shaft: a light rigid body at O12 whose x, y are fixed and whose rotation
    is phi2 (fixed) or phi2 + motion.angle(t) (a symbolic offset of its coordinate constraint)."""
    ground = mbs.AddObject(ii.ObjectGround(visualization=ii.VObjectGround(show=False)))
    ground_node = mbs.AddNode(ii.NodePointGround(visualization=ii.VNodePointGround(show=False)))
    ground_coordinate = mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
    shaft_node = mbs.AddNode(
        ii.NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, float(phi2)], visualization=ii.VNodeRigidBody2D(show=False))
    )
    shaft = mbs.AddObject(
        ii.ObjectRigidBody2D(
            nodeNumber=shaft_node, mass=1e-6, inertia=1e-9, visualization=ii.VObjectRigidBody2D(show=False)
        )
    )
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
    o41 = np.array([mech.ground_length, 0.0, 0.0])
    ground_o41 = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=ground, localPosition=list(o41)))
    return _Shaft(node=shaft_node, constraint=shaft_constraint, marker=shaft_marker, ground_o41=ground_o41)


def _add_link(
    mbs, link, name: str, angle: float, start: np.ndarray, elements_per_link: int, damping: float, family: BeamFamily
):
    """One link of one copy, straight from ``start`` at ``angle``: elements of ``family``, or a
    rigid body for a rigid link; markers at both ends."""
    h = LinkHandles(name=name, rigid=link.rigid, length=link.length, angle=angle, start=start)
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
        h.end_marker = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=body, localPosition=[link.length, 0.0, 0.0]))
        return h
    template = family.template(link, damping)
    out = GenerateBeamElementsAlongLine(mbs, list(h.start), list(end), elements_per_link, template)
    h.nodes, h.elements = list(out["nodes"]), list(out["elements"])
    h.start_marker = mbs.AddMarker(ii.MarkerNodePosition(nodeNumber=h.nodes[0]))
    h.end_marker = mbs.AddMarker(ii.MarkerNodePosition(nodeNumber=h.nodes[-1]))
    return h


def _add_joints(mbs, mech: Mechanism, links: dict, shaft: _Shaft) -> dict:
    """The joints of one copy: the crank clamped to the shaft at O12 (position and rotation), pins
    at O23 and O34 (through pin-mass particles where there are pin masses) and the rocker pinned
    to ground at O41. Returns the pin particles' nodes, {"O23" | "O34": node}."""
    crank, coupler, rocker = links["crank"], links["coupler"], links["rocker"]
    if crank.rigid:
        root = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=crank.elements[0], localPosition=[0.0, 0.0, 0.0]))
    else:
        root = mbs.AddMarker(ii.MarkerNodeRigid(nodeNumber=crank.nodes[0]))
    mbs.AddObject(
        ii.ObjectJointGeneric(
            markerNumbers=[shaft.marker, root],
            constrainedAxes=[1, 1, 0, 0, 0, 1],
            visualization=ii.VObjectJointGeneric(show=False),
        )
    )
    particles = {}
    for joint, a, b, mass in (
        ("O23", crank, coupler, mech.pin_masses.crank_coupler),
        ("O34", coupler, rocker, mech.pin_masses.coupler_rocker),
    ):
        ma = a.end_marker
        mb = b.start_marker if joint == "O23" else b.end_marker
        if mass > 0.0:
            pos = (a.start + a.length * np.array([math.cos(a.angle), math.sin(a.angle), 0.0]))[:2]
            pn = mbs.AddNode(ii.NodePoint2D(referenceCoordinates=list(pos), visualization=ii.VNodePoint2D(show=False)))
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
                ii.ObjectJointRevolute2D(markerNumbers=[m0, m1], visualization=ii.VObjectJointRevolute2D(show=False))
            )
    mbs.AddObject(
        ii.ObjectJointRevolute2D(
            markerNumbers=[shaft.ground_o41, rocker.start_marker], visualization=ii.VObjectJointRevolute2D(show=False)
        )
    )
    return particles


def _finish(model: FourBarModel) -> None:
    """The pre-step hook that updates the cancellation loads (if any), assembly, and each link's
    global ODE2 coordinate indices."""
    mbs = model.mbs
    if model.cancel_forcing:

        def pre_step(mbs, t):
            update_load_variables(model, t)  # Exudyn passes the time at the end of the step
            return True

        mbs.SetPreStepUserFunction(pre_step)
        model.keep_alive.append(pre_step)
        update_load_variables(model, 0.0)
    mbs.Assemble()
    for links in model.links:
        for h in links.values():
            h.coordinates = np.concatenate(
                [
                    mbs.GetNodeODE2Index(n) + np.arange(3 if h.rigid else model.beam.coordinates_per_node)
                    for n in h.nodes
                ]
            )
