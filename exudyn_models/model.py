"""What a built Exudyn four-bar is: the crank's prescribed motion (:class:`Motion`), the items
of each link (:class:`LinkHandles`) and the system with its handles (:class:`FourBarModel`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import exudyn
import numpy as np

from fem_core.mechanism import Mechanism

from .beams import BEAMS, DEFAULT_BEAM, BeamFamily

esym = exudyn.symbolic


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
        """Link coordinate x of each beam node (empty for a rigid link)."""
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
    forcing_table: object = None  # cancellation.ForcingTable, built by the first load update
    beam: BeamFamily = BEAMS[DEFAULT_BEAM]  # the flexible links' element family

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
        self.forcing_table = None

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
