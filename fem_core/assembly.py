"""Link assembly, joints and the configuration-dependent reduction q_full = T(phi2) q_r.

Each moving link is assembled in its own rigid-body frame (x along the link, origin at its
reference point O12, O23 or O41) from the elements of :mod:`fem_core.elements`; a rigid link is
one :class:`~fem_core.elements.RigidLinkElement`. The joints of docs/formulation.md section 4 (paper
Table 1) are linear constraints A(phi2) q_full = 0:

* O12, crank clamped to the shaft: u = v = theta = 0 at the crank root;
* O41, rocker pinned to ground: u = v = 0 at the rocker root;
* O23: d3(0) = C1 d2(L2), C1 = R(phi2 - phi3);
* O34: d4(L4) = C2 d3(L3), C2 = R(phi3 - phi4);

with d = (u, v) in each link's frame and R(a) = [[cos a, -sin a], [sin a, cos a]]. Nine of the
link DOFs are chosen as dependent (the paper's choice for flexible links: the crank root, the
rocker root, the coupler's O23 translations and the rocker's O34 translations) and eliminated:
q_full = T q_r with T = [I; S] (rows permuted), S = -A_d^-1 A_i. Because A depends on phi2 only
through cos and sin of a1 = phi2 - phi3 and a2 = phi3 - phi4, T, dT/dphi2 and d2T/dphi2^2 follow in
closed form from the normalised kinematics (eq. 17-19, 22 and Appendix A.3 of the paper).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .elements import (
    DEFAULT_ELEMENT,
    BeamElement,
    ElementMatrices,
    RigidLinkElement,
    Section,
    ShapeFunctions,
    get_element,
)
from .errors import IllConditionedError, MechanismError
from .kinematics import kinematics
from .mechanism import LINK_NAMES, Mechanism
from .resources import assembly_memory_bytes, check_memory

_RIGID = RigidLinkElement()

#: Largest ratio of two flexible links' stiffness scales (the largest diagonal entry of each
#: link's stiffness matrix) that the assembled stiffness resolves. The lowest frequencies lose
#: about eps x ratio x (axial / bending stiffness) relatively: on the steel crank-rocker with a
#: stiffer crank, 1e-9 at a ratio of 1.8e5, 1e-6 at 1.8e7, 3e-4 at 1.8e9 and all digits (0 Hz) at
#: 1.8e14. The paper's 'nearly rigid' links (E = 68900 GPa, cases 2 and 4) give 2.5e3 - 3.6e3.
STIFFNESS_RATIO_LIMIT = 1e8
_J = np.array([[0.0, -1.0], [1.0, 0.0]])  # R(a) = cos a I + sin a J


@dataclass(frozen=True)
class PointMass:
    """A concentrated mass carried by a link at link coordinate ``x``."""

    x: float
    mass: float


class LinkModel:
    """One link assembled in its moving frame: the link matrices of the paper's eq. (13).

    Attributes
    ----------
    name : str
        "crank", "coupler" or "rocker".
    matrices : ElementMatrices
        Assembled M, G, K, K_d0, K_d1, K_d2 over the link DOFs (point masses included in M, G).
    n_dof : int
    """

    def __init__(self, name: str, link, element: BeamElement, point_masses=()):
        self.name = name
        self.link = link
        self.length = link.length
        self.element = _RIGID if link.rigid else element
        self.n_elements = 1 if link.rigid else link.elements
        self.section = Section.of(link)
        el = self.element
        self._element_length = self.length / self.n_elements
        self.n_dof, self._element_dofs = el.link_dofs(self.n_elements)
        self.node_x = self._node_coordinates()
        mats = [np.zeros((self.n_dof, self.n_dof)) for _ in range(6)]
        rotary = None
        for e, dofs in enumerate(self._element_dofs):
            em = el.matrices(self._element_length, self.section, x_offset=e * self._element_length)
            for total, part in zip(mats, em.as_tuple(), strict=True):
                total[np.ix_(dofs, dofs)] += part
            if em.rotary_mass is not None:
                rotary = np.zeros((self.n_dof, self.n_dof)) if rotary is None else rotary
                rotary[np.ix_(dofs, dofs)] += em.rotary_mass
        self.point_masses = tuple(point_masses)
        for pm in self.point_masses:
            n_u, n_v = self.translation(pm.x)
            mats[0] += pm.mass * (np.outer(n_u, n_u) + np.outer(n_v, n_v))
            mats[1] += pm.mass * (np.outer(n_v, n_u) - np.outer(n_u, n_v))
        self.matrices = ElementMatrices(*mats, rotary_mass=rotary)

    def _node_coordinates(self) -> np.ndarray:
        if self.link.rigid:
            return np.array([0.0, self.length])
        pos = np.asarray(self.element.node_positions)
        xs = [e * self._element_length + pos[:-1] * self._element_length for e in range(self.n_elements)]
        return np.concatenate(xs + [[self.length]])

    def rows(self, x) -> ShapeFunctions:
        """Every row of :class:`~fem_core.elements.ShapeFunctions` over the link DOFs at link
        coordinates ``x``, each of shape (len(x), n_dof) (its ``rotation`` and ``curvature``: psi
        and psi_x for a shear-deformable element, v_x and v_xx for an Euler-Bernoulli one)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        le = self._element_length
        e_idx = np.clip((x / le).astype(int), 0, self.n_elements - 1)
        out = None
        for e in np.unique(e_idx):
            pts = np.nonzero(e_idx == e)[0]
            sf = self.element.shape_functions((x[pts] - e * le) / le, le, self.section)
            parts = _parts(sf)
            if out is None:
                out = [None if p is None else np.zeros((x.size, self.n_dof)) for p in parts]
            for target, part in zip(out, parts, strict=True):
                if part is not None:
                    target[np.ix_(pts, self._element_dofs[e])] = part
        return ShapeFunctions(*out)

    def shape_functions(self, x) -> tuple[np.ndarray, ...]:
        """(u, u_x, v, v_x, v_xx) rows over the link DOFs at link coordinates ``x``:
        each of shape (len(x), n_dof)."""
        return tuple(_parts(self.rows(x))[:5])

    def element_samples(self, points_per_element: int) -> tuple[np.ndarray, ShapeFunctions]:
        """Link coordinates x (P,) and the rows of :class:`~fem_core.elements.ShapeFunctions`,
        each (P, n_dof) over the link DOFs, at ``points_per_element`` evenly spaced points of
        every element, its ends included. A node shared by two elements appears once for each,
        so that a quantity that is discontinuous there (the curvature of a C1 element) is seen
        from both sides."""
        s = np.linspace(0.0, 1.0, int(points_per_element))
        le = self._element_length
        xs, rows = [], None
        for e, dofs in enumerate(self._element_dofs):
            parts = _parts(self.element.shape_functions(s, le, self.section))
            rows = rows or [None if p is None else [] for p in parts]
            xs.append(e * le + s * le)
            for target, part in zip(rows, parts, strict=True):
                if part is not None:
                    full = np.zeros((s.size, self.n_dof))
                    full[:, dofs] = part
                    target.append(full)
        return np.concatenate(xs), ShapeFunctions(*(None if r is None else np.vstack(r) for r in rows))

    def translation(self, x: float) -> np.ndarray:
        """(2, n_dof): the rows giving (u, v) at link coordinate x."""
        u, _, v, _, _ = self.shape_functions([x])
        return np.vstack([u[0], v[0]])

    def rotation(self, x: float) -> np.ndarray:
        """(n_dof,): the row giving the cross-section's rotation at link coordinate x (theta =
        dv/dx for an Euler-Bernoulli element, psi for a shear-deformable one): what a clamp holds."""
        return self.rows([x]).rotation[0]


_SHAPE_FIELDS = tuple(f.name for f in fields(ShapeFunctions))


def _parts(sf: ShapeFunctions) -> tuple:
    """The rows of ``sf`` in field order (what ``ShapeFunctions(*parts)`` takes back)."""
    return tuple(getattr(sf, name) for name in _SHAPE_FIELDS)


def _mesh_text(mech: Mechanism) -> str:
    return "mesh = " + "/".join(str(n) for n in mech.mesh)


def link_stiffness_scales(links) -> dict:
    """The stiffness scale of each flexible link: the largest diagonal entry of its stiffness."""
    return {lm.name: float(np.max(np.abs(np.diag(lm.matrices.stiffness)))) for lm in links if not lm.link.rigid}


def check_stiffness_ratio(links, limit: float = STIFFNESS_RATIO_LIMIT) -> float:
    """The ratio of the stiffest to the softest flexible link's stiffness scale, or an
    IllConditionedError naming the stiff link and its Young's modulus when it exceeds ``limit``
    (:data:`STIFFNESS_RATIO_LIMIT`)."""
    scales = link_stiffness_scales(links)
    if len(scales) < 2:
        return 1.0
    stiff = max(scales, key=scales.get)
    soft = min(scales, key=scales.get)
    ratio = scales[stiff] / scales[soft]
    if not ratio <= limit:
        link = next(lm.link for lm in links if lm.name == stiff)
        raise IllConditionedError(
            f"{stiff}.youngs_modulus = {link.youngs_modulus:g} Pa: the {stiff}'s stiffness exceeds the {soft}'s by "
            f"{ratio:.1e} in the assembled stiffness matrix, beyond the {limit:.0e} that double precision resolves "
            f"(the lowest frequencies would be lost in round-off); set rigid = true for the {stiff} instead"
        )
    return ratio


class ReducedSystem:
    """The mechanism's elastic model in independent coordinates, for any crank angle.

    Parameters
    ----------
    mech : Mechanism
    element : str
        Name of a registered element formulation (see :func:`fem_core.elements.element_names`).
    pin_mass_carriers : (str, str)
        Which link carries each pin mass in the model: O23 by "crank" or "coupler", O34 by
        "coupler" or "rocker". The physics must not depend on it (a test checks that).
    memory_limit : float, optional
        Memory budget (bytes) of the assembly, default :func:`memory_limit`; above it
        (:func:`assembly_memory_bytes`) a ResourceLimitError is raised before allocating.

    Attributes
    ----------
    links : tuple of LinkModel
    n_full, n : int
        Number of link DOFs and of independent DOFs q_r.
    link_slices : dict
        Slice of each link's DOFs in q_full.
    """

    def __init__(
        self,
        mech: Mechanism,
        element: str = DEFAULT_ELEMENT,
        pin_mass_carriers=("crank", "coupler"),
        memory_limit: float | None = None,
    ):
        check_memory(
            assembly_memory_bytes(mech, element),
            f"{_mesh_text(mech)} elements: assembling the link matrices",
            memory_limit,
        )
        self.mechanism = mech
        self.element_name = element
        el = get_element(element)
        carriers_o23, carriers_o34 = pin_mass_carriers
        if carriers_o23 not in ("crank", "coupler") or carriers_o34 not in ("coupler", "rocker"):
            raise ValueError(f"pin_mass_carriers = {pin_mass_carriers!r}")
        masses = {name: [] for name in LINK_NAMES}
        pm = mech.pin_masses
        if pm.crank_coupler > 0.0:
            x = mech.crank.length if carriers_o23 == "crank" else 0.0
            masses[carriers_o23].append(PointMass(x, pm.crank_coupler))
        if pm.coupler_rocker > 0.0:
            x = mech.coupler.length if carriers_o34 == "coupler" else mech.rocker.length
            masses[carriers_o34].append(PointMass(x, pm.coupler_rocker))
        self.links = tuple(LinkModel(name, getattr(mech, name), el, masses[name]) for name in LINK_NAMES)
        check_stiffness_ratio(self.links)
        sizes = [lm.n_dof for lm in self.links]
        starts = np.concatenate([[0], np.cumsum(sizes)])
        self.n_full = int(starts[-1])
        self.link_slices = {lm.name: slice(int(starts[i]), int(starts[i + 1])) for i, lm in enumerate(self.links)}
        self._build_constraints()

    # ------------------------------------------------------------------ constraints
    def _build_constraints(self):
        crank, coupler, rocker = self.links
        sl = self.link_slices
        n = self.n_full
        # A(phi) = A0 + cos a1 Ac1 + sin a1 As1 + cos a2 Ac2 + sin a2 As2
        parts = np.zeros((5, 9, n))
        a0, ac1, as1, ac2, as2 = parts
        a0[0:2, sl["crank"]] = crank.translation(0.0)
        a0[2, sl["crank"]] = crank.rotation(0.0)
        a0[3:5, sl["rocker"]] = rocker.translation(0.0)
        a0[5:7, sl["coupler"]] = coupler.translation(0.0)
        e2 = crank.translation(crank.length)
        ac1[5:7, sl["crank"]] = -e2
        as1[5:7, sl["crank"]] = -_J @ e2
        a0[7:9, sl["rocker"]] = rocker.translation(rocker.length)
        e3 = coupler.translation(coupler.length)
        ac2[7:9, sl["coupler"]] = -e3
        as2[7:9, sl["coupler"]] = -_J @ e3
        # Shape functions evaluated at nodes carry round-off in the non-nodal columns.
        parts[np.abs(parts) < 1e-12 * np.max(np.abs(parts))] = 0.0
        #: (5, 9, n_full): A0, Ac1, As1, Ac2, As2 of the joint constraints A(phi) q_full = 0,
        #: A = A0 + cos a1 Ac1 + sin a1 As1 + cos a2 Ac2 + sin a2 As2 (a1, a2 the crank's and the
        #: coupler's angles); public for the substructure solver, which builds its joins from it
        self.constraint_parts = parts
        self._map_cache = None  # (key, maps) of the last dependent_map call: sweeps reuse it

        def columns(link_name, rows):
            block = parts[:, rows, sl[link_name]]
            nonzero = np.nonzero(np.any(np.abs(block) > 0.0, axis=(0, 1)))[0]
            return [sl[link_name].start + int(i) for i in nonzero]

        dependent = []

        def take(cols):
            dependent.extend(c for c in cols if c not in dependent)

        take(columns("crank", slice(0, 3)))  # O12
        take(columns("rocker", slice(3, 5)))  # O41
        take(columns("coupler", slice(5, 7)))  # O23: coupler side follows the crank
        if not rocker.link.rigid:  # O34: rocker side follows the coupler
            take(columns("rocker", slice(7, 9)))
        elif not coupler.link.rigid:  # rigid rocker: coupler end follows its rotation
            take(columns("coupler", slice(7, 9)))
        else:  # both rigid: their rotations are dependent
            take([sl["coupler"].start + 2, sl["rocker"].start + 2])
        if len(dependent) != 9:
            # only an ill-conditioned geometry gets here (links of wildly different lengths
            # whose joint columns fall below the pivoting threshold)
            mech = self.mechanism
            lengths = ", ".join(f"{n}.length = {getattr(mech, n).length!r}" for n in ("crank", "coupler", "rocker"))
            raise MechanismError(
                f"{lengths}, ground_length = {mech.ground_length!r}: the joint constraints are numerically "
                f"degenerate for these proportions ({len(dependent)} dependent DOFs found, 9 needed)"
            )
        self.dependent = np.array(dependent)
        mask = np.ones(n, dtype=bool)
        mask[self.dependent] = False
        self.independent = np.nonzero(mask)[0]
        self.n = self.independent.size
        # A_d is constant when the dependent DOFs carry no rotation C1, C2 (all links flexible):
        # then S = -A_d^-1 A_i(phi2) is a product with a fixed inverse.
        varying = parts[1:][..., self.dependent]
        self._ad_inverse = np.linalg.inv(parts[0][:, self.dependent]) if not np.any(varying) else None
        # Check A_d stays invertible around the cycle.
        phi = np.linspace(0.0, 2 * np.pi, 73)
        ad = self._constraint_matrix(phi)[0][..., self.dependent]
        sv = np.linalg.svd(ad, compute_uv=False)
        if np.min(sv[:, -1] / sv[:, 0]) < 1e-9:
            raise RuntimeError("joint elimination is singular at some crank angle")

    def _angle_coefficients(self, phi2, order: int):
        """Coefficients c_k(phi2) (and their phi2-derivatives up to ``order``) of the five
        constraint parts, shape (order + 1, 5, N)."""
        kin = kinematics(self.mechanism, phi2)
        a1 = kin.phi2 - kin.phi3
        a2 = kin.phi3 - kin.phi4
        d1, d2 = 1.0 - kin.w3, kin.w3 - kin.w4
        dd1, dd2 = -kin.g3, kin.g3 - kin.g4
        c1, s1, c2, s2 = np.cos(a1), np.sin(a1), np.cos(a2), np.sin(a2)
        one, zero = np.ones_like(a1), np.zeros_like(a1)
        coef = [np.stack([one, c1, s1, c2, s2])]
        if order >= 1:
            coef.append(np.stack([zero, -s1 * d1, c1 * d1, -s2 * d2, c2 * d2]))
        if order >= 2:
            coef.append(
                np.stack(
                    [
                        zero,
                        -c1 * d1**2 - s1 * dd1,
                        -s1 * d1**2 + c1 * dd1,
                        -c2 * d2**2 - s2 * dd2,
                        -s2 * d2**2 + c2 * dd2,
                    ]
                )
            )
        return np.array(coef), kin

    def _constraint_matrix(self, phi2, order: int = 0):
        phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
        coef, _ = self._angle_coefficients(phi2, order)
        return np.einsum("dkn,kij->dnij", coef, self.constraint_parts)

    def dependent_map(self, phi2, order: int = 0) -> list[np.ndarray]:
        """S(phi2) and its phi2-derivatives: the dependent DOFs are q_d = S q_r.

        Returns a list of ``order + 1`` arrays of shape (N, 9, n): S, dS/dphi2, d2S/dphi2^2.
        The independent rows of T are the identity, so T' and T'' are S' and S'' in the
        dependent rows and zero elsewhere.
        """
        phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
        key = (phi2.tobytes(), order)
        if self._map_cache is not None and self._map_cache[0] == key:
            return self._map_cache[1]
        out = self._dependent_map(phi2, order)
        self._map_cache = (key, out)
        return out

    def _dependent_map(self, phi2, order):
        a = self._constraint_matrix(phi2, order)
        dep, ind = self.dependent, self.independent
        ad, ai = a[..., dep], a[..., ind]
        if self._ad_inverse is not None:  # A_d constant: A_d' = A_d'' = 0
            return [-(self._ad_inverse @ ai[k]) for k in range(order + 1)]
        s = -np.linalg.solve(ad[0], ai[0])
        out = [s]
        if order >= 1:
            s1 = -np.linalg.solve(ad[0], ad[1] @ s + ai[1])
            out.append(s1)
        if order >= 2:
            s2 = -np.linalg.solve(ad[0], ad[2] @ s + 2.0 * ad[1] @ s1 + ai[2])
            out.append(s2)
        return out

    def transformation(self, phi2, order: int = 0) -> list[np.ndarray]:
        """Dense T(phi2) (and derivatives) of shape (N, n_full, n): q_full = T q_r."""
        maps = self.dependent_map(phi2, order)
        out = []
        for k, s in enumerate(maps):
            t = np.zeros((s.shape[0], self.n_full, self.n))
            if k == 0:
                t[:, self.independent, np.arange(self.n)] = 1.0
            t[:, self.dependent, :] = s
            out.append(t)
        return out

    # ------------------------------------------------------------------ link matrices
    def full_matrix(self, which: str) -> np.ndarray:
        """Block-diagonal link matrix over q_full: 'mass', 'gyroscopic', 'stiffness',
        'geometric_force', 'geometric_acceleration' or 'geometric_centrifugal'."""
        out = np.zeros((self.n_full, self.n_full))
        for lm in self.links:
            s = self.link_slices[lm.name]
            out[s, s] = getattr(lm.matrices, which)
        return out

    def project(self, full: np.ndarray, left, right) -> np.ndarray:
        """T_L^T X T_R for a constant full matrix X (n_full x n_full) or a batch (N, ...).

        ``left`` and ``right`` are (S, with_identity): with_identity is True for T itself and
        False for its derivatives (which vanish on the independent rows).
        """
        ind, dep = self.independent, self.dependent
        s_l, id_l = left
        s_r, id_r = right
        x_dd = full[..., dep[:, None], dep]
        out = np.swapaxes(s_l, -1, -2) @ x_dd @ s_r
        if id_r:
            out = out + np.swapaxes(s_l, -1, -2) @ full[..., dep[:, None], ind]
        if id_l:
            out = out + full[..., ind[:, None], dep] @ s_r
        if id_l and id_r:
            out = out + full[..., ind[:, None], ind]
        return out

    def reduced(self, which: str, phi2) -> np.ndarray:
        """T^T X T for one of the link matrices, batched over ``phi2``: (N, n, n)."""
        (s,) = self.dependent_map(phi2, 0)
        return self.project(self.full_matrix(which), (s, True), (s, True))

    def mass(self, phi2) -> np.ndarray:
        """Reduced mass matrix M_r(phi2) = T^T M T, shape (N, n, n)."""
        return self.reduced("mass", phi2)

    def stiffness(self, phi2) -> np.ndarray:
        """Reduced structural stiffness K_r(phi2) = T^T K T, shape (N, n, n)."""
        return self.reduced("stiffness", phi2)

    def full_vectors(self, q_r: np.ndarray, phi2) -> np.ndarray:
        """q_full = T(phi2) q_r for q_r of shape (N, n) or (N, n, k)."""
        (s,) = self.dependent_map(phi2, 0)
        q_r = np.asarray(q_r)
        squeeze = q_r.ndim == 2
        out = self.mapped(q_r[..., None] if squeeze else q_r, s)
        return out[..., 0] if squeeze else out

    def mapped(self, q_r: np.ndarray, s_map: np.ndarray, with_identity: bool = True) -> np.ndarray:
        """(N, n_full, k) link coordinates of (N, n, k) independent ones through the dependent
        rows ``s_map`` (S of :meth:`dependent_map`, or one of its phi2-derivatives), with the
        identity on the independent rows (T q_r), or without it (the derivative of T, whose
        identity block is constant)."""
        out = np.zeros((q_r.shape[0], self.n_full, q_r.shape[2]))
        if with_identity:
            out[:, self.independent] = q_r
        out[:, self.dependent] += s_map @ q_r
        return out

    def describe(self) -> str:
        parts = [
            f"{lm.name}: {'rigid' if lm.link.rigid else f'{lm.n_elements} x {lm.element.name}'} ({lm.n_dof} DOF)"
            for lm in self.links
        ]
        return f"{self.mechanism.name}: " + ", ".join(parts) + f"; {self.n} independent DOF"
