"""The referee's beam families: which Exudyn element a flexible link is made of.

``ancf`` (the default): ``ObjectANCFCable2D``, Euler-Bernoulli (no shear, no rotary inertia),
nodes with position and slope vector (4 coordinates), local x from 0 to the element length.

``geometrically-exact``: ``ObjectBeamGeometricallyExact2D`` (Simo and Vu-Quoc), shear-deformable
with the section's rotary inertia, on rigid-body nodes (position and the section's rotation, 3
coordinates), local x from -l/2 to l/2, in its quadratic form (three nodes per element, the
middle one inside). The linear form converges at second order only (case 1's first frequency:
2.4e-4 off with 32 elements per link) and the quadratic at fourth (3e-7 with 16); so the
quadratic, with an element count per link meaning the same as for ANCF (docs/formulation.md
18.1 has the convergence table). Exudyn marks the element "further tests required"; the
cross-engine checks of this project are such tests.

A family says how to make a link's element template and where a point at a fraction s of an
element lies in the element's local coordinates; what a node's coordinates after its position
mean (the slope vector, or the section's rotation) is handled where states are written
(:mod:`exudyn_models.exact`, the Benettin perturbation).
"""

from __future__ import annotations

from dataclasses import dataclass

import exudyn.itemInterface as ii

from fem_core.errors import FourbarInputError


@dataclass(frozen=True)
class BeamFamily:
    """One Exudyn beam element family (module docstring)."""

    name: str
    label: str  # what the output calls it: "8 ANCF elements per flexible link"
    coordinates_per_node: int
    local_origin: float  # the fraction of an element where its local x is 0
    nodes_per_element: int  # ANCF's two end nodes, or the quadratic beam's three (one inside)

    def template(self, link, damping: float):
        """The element template of ``link`` with stiffness-proportional damping ``damping`` (s)."""
        if self.name == "ancf":
            return ii.ObjectANCFCable2D(
                massPerLength=link.mass_per_length,
                bendingStiffness=link.bending_stiffness,
                axialStiffness=link.axial_stiffness,
                bendingDamping=damping * link.bending_stiffness,
                axialDamping=damping * link.axial_stiffness,
                visualization=ii.VObjectANCFCable2D(show=False),
            )
        return ii.ObjectBeamGeometricallyExact2D(
            massPerLength=link.mass_per_length,
            crossSectionInertia=link.rotary_inertia,
            bendingStiffness=link.bending_stiffness,
            axialStiffness=link.axial_stiffness,
            shearStiffness=link.shear_stiffness,
            bendingDamping=damping * link.bending_stiffness,
            axialDamping=damping * link.axial_stiffness,
            shearDamping=damping * link.shear_stiffness,
            nodeNumbers=[-1, -1, -1],  # three: the quadratic element (beams.GenerateBeamElementsAlongLine)
            visualization=ii.VObjectBeamGeometricallyExact2D(show=False),
        )

    def local_x(self, s: float, element_length: float) -> float:
        """The element's local x of the point at fraction ``s`` of it."""
        return (s - self.local_origin) * element_length


BEAMS = {
    "ancf": BeamFamily("ancf", "ANCF", 4, 0.0, 2),
    "geometrically-exact": BeamFamily("geometrically-exact", "quadratic geometrically exact beam", 3, 0.5, 3),
}
DEFAULT_BEAM = "ancf"


def beam_family(name: str) -> BeamFamily:
    """The family called ``name``; an unknown one is refused by name."""
    try:
        return BEAMS[name]
    except KeyError:
        raise FourbarInputError(f"beam = {name!r}: one of {', '.join(BEAMS)}") from None
