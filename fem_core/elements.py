"""Beam element formulations, chosen by name from a registry.

An element declares its nodes (positions as fractions of the element length), its DOF layout
and its shape functions; :meth:`BeamElement.matrices` integrates the element matrices of
docs/formulation.md section 3 from those shape functions by Gauss-Legendre quadrature, exact for
polynomial shape functions. Assembly lives in :mod:`fem_core.assembly` and knows nothing about
the element beyond this interface, so a new formulation is one class here plus one
:func:`register_element` call.

Shipped formulations:

``yu-cleghorn-3node``
    The paper's element: nodes at 0, l/2, l with (u, v, theta = dv/dx) each; quadratic axial,
    quintic lateral shape functions, 9 DOF (paper Appendix A).
``hermite-2node``
    The classical element: nodes at 0, l; linear axial, cubic Hermite lateral, 6 DOF.
``timoshenko``
    Shear deformation and rotary inertia (:mod:`fem_core.timoshenko`, docs/formulation.md 3.1).

The first two are instances of :class:`NodalPolynomialElement`; :class:`RigidLinkElement` is the
zero-strain element that represents a link declared ``rigid`` (not in the registry: it is chosen
by the link's ``rigid`` flag, not by the user's element name).

**Elements from elsewhere.** :func:`get_element` also accepts ``"package.module:Name"`` (or
``"path/file.py:Name"``): it imports the module and takes ``Name``, a :class:`BeamElement`
instance or a class it instantiates without arguments, and registers it under that spec, so that
the spec travels (to worker processes, into cache keys) like any name. Installed packages can
offer elements through the entry-point group ``flexible_fourbar.elements`` (each entry point names
such an object); they are registered under the entry point's name the first time the registry is
consulted.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import math
import sys
from abc import ABC, abstractmethod
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from .errors import FourbarInputError


@dataclass(frozen=True)
class Section:
    """Section properties of a link: rho A (kg/m), E A (N), E I (N m^2), and for elements with
    shear deformation kappa G A (N) and the rotary inertia rho I (kg m). Euler-Bernoulli elements
    read only the first three; the defaults (rigid in shear, no rotary inertia) are that limit."""

    mass_per_length: float
    axial_stiffness: float
    bending_stiffness: float
    shear_stiffness: float = math.inf
    rotary_inertia: float = 0.0

    @classmethod
    def of(cls, link) -> Section:
        return cls(
            link.mass_per_length,
            link.axial_stiffness,
            link.bending_stiffness,
            link.shear_stiffness,
            link.rotary_inertia,
        )


@dataclass(frozen=True)
class ShapeFunctions:
    """Shape functions at points along an element, each of shape (n_points, n_dof).

    ``u`` = N_u B_u and ``v`` = N_v B_v in the paper's notation; derivatives are with respect to
    the physical coordinate x (not the normalised one).

    ``psi`` and ``psi_x``: the rows of an independent rotation of the cross-section and of its
    derivative, for an element with shear deformation (shear strain v_x - psi, curvature psi_x);
    None for an Euler-Bernoulli element, whose section turns with the centre line
    (:attr:`rotation` is then v_x and :attr:`curvature` v_xx).
    """

    u: np.ndarray
    u_x: np.ndarray
    v: np.ndarray
    v_x: np.ndarray
    v_xx: np.ndarray
    psi: np.ndarray | None = None
    psi_x: np.ndarray | None = None

    @property
    def rotation(self) -> np.ndarray:
        """Rows of the cross-section's rotation: what a clamp holds."""
        return self.v_x if self.psi is None else self.psi

    @property
    def curvature(self) -> np.ndarray:
        """Rows of the bending curvature: the bending moment is E I times it."""
        return self.v_xx if self.psi_x is None else self.psi_x


@dataclass(frozen=True)
class ElementMatrices:
    """Element matrices of docs/formulation.md section 2-3 (all n_dof x n_dof).

    mass : M_e = int rhoA (N_u^T N_u + N_v^T N_v)
    gyroscopic : G_e = int rhoA (N_v^T N_u - N_u^T N_v)  (skew; qdot^T G q = int rhoA (u vdot - v udot))
    stiffness : K_e = int EA N_u,x^T N_u,x + EI N_v,xx^T N_v,xx
    geometric_force : K_d0 = int N_v,x^T N_v,x
    geometric_acceleration : K_d1 = int rhoA x N_v,x^T N_v,x
    geometric_centrifugal : K_d2 = 1/2 int rhoA x^2 N_v,x^T N_v,x
    (x is the link coordinate: element offset plus local coordinate.)

    With shear deformation, K_e adds int kappa G A (N_v,x - N_psi)^T (N_v,x - N_psi) and uses
    EI N_psi,x^T N_psi,x for bending, and M_e adds the rotary inertia R_e = int rhoI N_psi^T N_psi,
    kept also on its own as ``rotary_mass`` (None: no rotary inertia): the centrifugal softening
    -w^2 M of the moving frame acts on translations only (docs/formulation.md 3.1), so it uses
    :attr:`translational_mass`.
    """

    mass: np.ndarray
    gyroscopic: np.ndarray
    stiffness: np.ndarray
    geometric_force: np.ndarray
    geometric_acceleration: np.ndarray
    geometric_centrifugal: np.ndarray
    rotary_mass: np.ndarray | None = None

    @property
    def translational_mass(self) -> np.ndarray:
        """M_e without the rotary inertia: int rhoA (N_u^T N_u + N_v^T N_v)."""
        return self.mass if self.rotary_mass is None else self.mass - self.rotary_mass

    def as_tuple(self):
        return (
            self.mass,
            self.gyroscopic,
            self.stiffness,
            self.geometric_force,
            self.geometric_acceleration,
            self.geometric_centrifugal,
        )


class BeamElement(ABC):
    """Interface of a planar beam element for axial (u) and lateral (v) deformation.

    Subclasses set ``name``, ``description``, ``node_positions`` (fractions of the element
    length, first 0 and last 1; a node at 0 and at 1 is required because links connect there),
    ``dofs_per_node`` (names, one tuple per node) and ``quadrature_points``, and implement
    :meth:`shape_functions`. The element DOF vector lists the DOFs node by node. The end nodes
    are shared with the neighbouring elements and must carry the same DOFs; interior nodes may
    carry any (an element's own interior DOFs). An element with shear deformation returns the
    rows of its section rotation (``psi``, ``psi_x``) from :meth:`shape_functions`; the matrices,
    the energy rows, the clamp and the stress then use them (docs/formulation.md 3.1).
    """

    name: str = ""
    description: str = ""
    node_positions: tuple[float, ...] = ()
    dofs_per_node: tuple[tuple[str, ...], ...] = ()
    quadrature_points: int = 8
    #: True for an element with shear deformation and rotary inertia (its own physics, which
    #: ``fourbar regress`` separates from discretisation against an Euler-Bernoulli baseline)
    shear_deformable: bool = False

    def euler_bernoulli_limit(self) -> BeamElement:
        """The same discretisation with the shear and rotary-inertia effects scaled down by the
        returned element's ``factor`` (``fourbar regress`` extrapolates from it); an
        Euler-Bernoulli element is its own limit."""
        return self

    @property
    def n_dof(self) -> int:
        return sum(len(d) for d in self.dofs_per_node)

    def link_dofs(self, n_elements: int) -> tuple[int, list[np.ndarray]]:
        """The DOF numbering of a link of ``n_elements`` of these elements, end nodes shared:
        (link DOF count, each element's link DOF indices in element order). The one place the
        count is made; the assembly and the memory estimate both use it."""
        ends = len(self.dofs_per_node[0])
        if len(self.dofs_per_node[-1]) != ends:
            raise ValueError(f"element {self.name!r}: its end nodes must carry the same DOFs")
        per_element = self.n_dof - ends  # everything but the shared first node
        dofs = [np.arange(e * per_element, e * per_element + self.n_dof) for e in range(n_elements)]
        return n_elements * per_element + ends, dofs

    def link_dof_count(self, n_elements: int) -> int:
        """DOFs of a link of ``n_elements`` of these elements (:meth:`link_dofs`)."""
        return self.link_dofs(n_elements)[0]

    @property
    def dof_labels(self) -> list[tuple[int, str]]:
        """(node index, DOF name) for each element DOF, in element order."""
        return [(i, name) for i, names in enumerate(self.dofs_per_node) for name in names]

    @abstractmethod
    def shape_functions(self, s: np.ndarray, length: float, section: Section | None = None) -> ShapeFunctions:
        """Shape functions at normalised positions ``s`` in [0, 1] (x = s * length); ``section``
        for an element whose interpolation depends on it (the shear-deformable one)."""

    def _gauss(self, length: float, section: Section):
        gauss_s, gauss_w = np.polynomial.legendre.leggauss(self.quadrature_points)
        s = 0.5 * (gauss_s + 1.0)
        return s, 0.5 * gauss_w * length, self.shape_functions(s, length, section)

    def matrices(self, length: float, section: Section, x_offset: float = 0.0) -> ElementMatrices:
        """Element matrices for an element of ``length`` starting at link coordinate ``x_offset``.

        Gauss-Legendre with ``quadrature_points`` points; exact when the integrands are
        polynomials of degree below ``2 * quadrature_points``.
        """
        s, w, sf = self._gauss(length, section)
        x = x_offset + s * length
        rho_a, ea, ei = section.mass_per_length, section.axial_stiffness, section.bending_stiffness

        def integral(a, b, weight):
            return np.einsum("p,pi,pj->ij", w * weight, a, b)

        ones = np.ones_like(s)
        vx_vx = (sf.v_x, sf.v_x)
        mass = integral(sf.u, sf.u, rho_a * ones) + integral(sf.v, sf.v, rho_a * ones)
        stiffness = integral(sf.u_x, sf.u_x, ea * ones) + integral(sf.curvature, sf.curvature, ei * ones)
        rotary = None
        if sf.psi is not None:
            shear = sf.v_x - sf.psi
            stiffness = stiffness + integral(shear, shear, section.shear_stiffness * ones)
            rotary = integral(sf.psi, sf.psi, section.rotary_inertia * ones)
            mass = mass + rotary
        return ElementMatrices(
            mass=mass,
            gyroscopic=integral(sf.v, sf.u, rho_a * ones) - integral(sf.u, sf.v, rho_a * ones),
            stiffness=stiffness,
            geometric_force=integral(*vx_vx, ones),
            geometric_acceleration=integral(*vx_vx, rho_a * x),
            geometric_centrifugal=integral(*vx_vx, 0.5 * rho_a * x**2),
            rotary_mass=rotary,
        )

    def energy_rows(self, length: float, section: Section, x_offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Square roots of the element's stiffness and mass as Gauss-point rows (R, Q), with
        R^T R = K_e and Q^T Q = M_e: sqrt(w EA) N_u,x and sqrt(w EI) times the curvature rows
        (and sqrt(w kappa G A) times the shear strain rows); sqrt(w rhoA) N_u and sqrt(w rhoA) N_v
        (and sqrt(w rhoI) N_psi). The eigenvalues are evaluated from them (:mod:`fem_core.energy`,
        docs/formulation.md 6.2); an element that overrides :meth:`matrices` should override this
        too, or its eigenvalues fall back to factors of its matrices (about 1e-10 relative)."""
        _, w, sf = self._gauss(length, section)
        ea, ei, rho_a = section.axial_stiffness, section.bending_stiffness, section.mass_per_length
        strain = [np.sqrt(w * ea)[:, None] * sf.u_x, np.sqrt(w * ei)[:, None] * sf.curvature]
        motion = [np.sqrt(w * rho_a)[:, None] * sf.u, np.sqrt(w * rho_a)[:, None] * sf.v]
        if sf.psi is not None:
            strain.append(np.sqrt(w * section.shear_stiffness)[:, None] * (sf.v_x - sf.psi))
            motion.append(np.sqrt(w * section.rotary_inertia)[:, None] * sf.psi)
        return np.vstack(strain), np.vstack(motion)


class NodalPolynomialElement(BeamElement):
    """A nodal element with polynomial shape functions (the paper's Appendix A construction).

    With n nodes carrying (u, v, theta = dv/dx): the axial polynomial has degree n - 1 and
    interpolates u at the nodes; the lateral polynomial has degree 2n - 1 and interpolates v and
    theta at the nodes. The coefficient matrices D_u and D_v are the inverses of the matrices that
    evaluate the monomials (and v's slope) at the nodes, in the normalised coordinate s = x / l
    for conditioning.
    """

    def __init__(self, name: str, node_positions, description: str = ""):
        self.name = name
        self.description = description
        self.node_positions = tuple(float(p) for p in node_positions)
        if self.node_positions[0] != 0.0 or self.node_positions[-1] != 1.0:
            raise ValueError("the first node must be at 0 and the last at 1")
        n = len(self.node_positions)
        self.dofs_per_node = tuple(("u", "v", "theta") for _ in range(n))
        self._n_nodes = n
        # The highest integrand degree is 2 (2n - 1) (lateral mass; K_d2 has the same):
        # 2n Gauss points integrate degree 4n - 1 exactly.
        self.quadrature_points = 2 * n
        nodes = np.array(self.node_positions)
        axial_degree, lateral_degree = n - 1, 2 * n - 1
        self._coef_u = np.linalg.inv(_monomials(nodes, axial_degree, 0))
        lateral_conditions = np.empty((2 * n, lateral_degree + 1))
        lateral_conditions[0::2] = _monomials(nodes, lateral_degree, 0)
        lateral_conditions[1::2] = _monomials(nodes, lateral_degree, 1)  # d/ds; scaled by l below
        self._coef_v = np.linalg.inv(lateral_conditions)
        self._u_dofs = np.arange(n) * 3
        self._v_dofs = np.ravel(np.column_stack([np.arange(n) * 3 + 1, np.arange(n) * 3 + 2]))

    def shape_functions(self, s, length, section=None):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        n = self._n_nodes
        npts = s.size
        # theta DOFs are physical slopes dv/dx = (1/l) dv/ds: scale their columns by l.
        slope_scale = np.ones(2 * n)
        slope_scale[1::2] = length

        def lateral(order):
            return (_monomials(s, 2 * n - 1, order) @ self._coef_v) * slope_scale / length**order

        def axial(order):
            return (_monomials(s, n - 1, order) @ self._coef_u) / length**order

        u, u_x = (np.zeros((npts, 3 * n)) for _ in range(2))
        v, v_x, v_xx = (np.zeros((npts, 3 * n)) for _ in range(3))
        u[:, self._u_dofs] = axial(0)
        u_x[:, self._u_dofs] = axial(1)
        v[:, self._v_dofs] = lateral(0)
        v_x[:, self._v_dofs] = lateral(1)
        v_xx[:, self._v_dofs] = lateral(2)
        return ShapeFunctions(u=u, u_x=u_x, v=v, v_x=v_x, v_xx=v_xx)


class RigidLinkElement(BeamElement):
    """A whole link that cannot deform: u(x) = a, v(x) = b + c x (its small rigid-body motion).

    Three DOF (a, b, c), one 'node' spanning the link; no strain energy (K = 0) but mass,
    gyroscopic and geometric (pendulum) terms, which are exactly the E -> infinity limit of a
    flexible link: a rigid rocker under axial load still resists turning about O41.
    """

    name = "rigid"
    description = "rigid link: u = a, v = b + c x"
    node_positions = (0.0, 1.0)
    dofs_per_node = (("a", "b", "c"),)
    quadrature_points = 3

    def shape_functions(self, s, length, section=None):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        npts = s.size
        u = np.zeros((npts, 3))
        v = np.zeros((npts, 3))
        v_x = np.zeros((npts, 3))
        u[:, 0] = 1.0
        v[:, 1] = 1.0
        v[:, 2] = s * length
        v_x[:, 2] = 1.0
        return ShapeFunctions(u=u, u_x=np.zeros((npts, 3)), v=v, v_x=v_x, v_xx=np.zeros((npts, 3)))


def _monomials(s: np.ndarray, degree: int, order: int) -> np.ndarray:
    """Matrix of d^order/ds^order s^k, k = 0..degree, at points s: shape (len(s), degree + 1)."""
    s = np.atleast_1d(s)
    out = np.zeros((s.size, degree + 1))
    for k in range(order, degree + 1):
        coef = np.prod(np.arange(k - order + 1, k + 1)) if order else 1.0
        out[:, k] = coef * s ** (k - order)
    return out


_REGISTRY: dict[str, BeamElement] = {}
_SOURCE_SHA256: dict[str, str] = {}  # plug-in name -> SHA-256 of the file that defines it
#: Elements that ship in modules of their own, loaded on first use of the registry (the route a
#: plug-in takes too, so the shipped shear-deformable element exercises it).
_BUILTIN_MODULES = ("fem_core.timoshenko",)
#: The entry-point group through which installed packages offer elements.
ENTRY_POINT_GROUP = "flexible_fourbar.elements"
_loaded = False


def register_element(element: BeamElement, replace: bool = False, name: str | None = None) -> BeamElement:
    """Make ``element`` available by ``name`` (default ``element.name``) everywhere (CLI
    ``--element``, regress)."""
    name = name or element.name
    if not name:
        raise ValueError("an element needs a name")
    if name in _REGISTRY and not replace and _REGISTRY[name] is not element:
        raise ValueError(f"element {name!r} is already registered")
    _REGISTRY[name] = element
    return element


def unregister_element(name: str) -> None:
    _REGISTRY.pop(name, None)


def _element_object(obj, spec: str) -> BeamElement:
    """``obj`` as an element instance: itself, or an instance of it if it is a class."""
    if isinstance(obj, type) and issubclass(obj, BeamElement):
        obj = obj()
    if not isinstance(obj, BeamElement):
        raise FourbarInputError(
            f"element = {spec!r}: {obj!r} is not a fem_core.elements.BeamElement (nor a class of one)"
        )
    return obj


def _load_plugins() -> None:
    """Register the shipped element modules and the installed entry points, once."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in _BUILTIN_MODULES:
        importlib.import_module(module)
    for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if entry.name not in _REGISTRY:
            element = register_element(_element_object(entry.load(), entry.name), name=entry.name)
            _remember_source(entry.name, element)


def _import(module_name: str):
    """A module by dotted name, or from a file when the name is a path ending in .py (a console
    script's sys.path lacks the working folder, so a file next to the user is reached by path)."""
    if not module_name.endswith(".py"):
        return importlib.import_module(module_name)
    path = Path(module_name).resolve()
    if not path.is_file():
        raise ImportError(f"no file {str(path)!r}")
    name = f"_fourbar_element_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # as import does: classes defined there find their module
    spec.loader.exec_module(module)
    return module


def _load_spec(spec: str) -> BeamElement:
    """The element ``"package.module:Name"`` or ``"path/file.py:Name"`` names, registered under
    the spec."""
    module_name, _, attribute = spec.rpartition(":")
    try:
        obj = getattr(_import(module_name), attribute)
    except ImportError as exc:
        raise FourbarInputError(f"element = {spec!r}: cannot import {module_name!r} ({exc})") from None
    except AttributeError:
        raise FourbarInputError(f"element = {spec!r}: {module_name!r} has no {attribute!r}") from None
    element = register_element(_element_object(obj, spec), name=spec)
    _remember_source(spec, element)
    return element


def _remember_source(name: str, element: BeamElement) -> None:
    try:
        source = Path(inspect.getsourcefile(type(element)))
        _SOURCE_SHA256[name] = hashlib.sha256(source.read_bytes()).hexdigest()
    except (TypeError, OSError):  # no file to read (defined interactively): the name alone
        pass


def element_fingerprint(name: str) -> str:
    """What a cache key records of an element: its name, and for a plug-in the SHA-256 of the file
    that defines it, so that a result is never reused after the element's code changed."""
    get_element(name)
    digest = _SOURCE_SHA256.get(name)
    return name if digest is None else f"{name}#sha256:{digest}"


def get_element(name: str) -> BeamElement:
    """The registered element called ``name``, or the one ``"package.module:Name"`` or
    ``"path/file.py:Name"`` names."""
    _load_plugins()
    if name in _REGISTRY:
        return _REGISTRY[name]
    if isinstance(name, str) and ":" in name:
        return _load_spec(name)
    raise FourbarInputError(
        f"element = {name!r}: unknown element (registered: {', '.join(sorted(_REGISTRY))}; or give package.module:Name)"
    )


def element_names() -> list[str]:
    _load_plugins()
    return sorted(_REGISTRY)


DEFAULT_ELEMENT = "yu-cleghorn-3node"

register_element(
    NodalPolynomialElement(
        "yu-cleghorn-3node",
        (0.0, 0.5, 1.0),
        "Yu & Cleghorn (2002): three nodes, quadratic axial, quintic lateral, 9 DOF",
    )
)
register_element(
    NodalPolynomialElement(
        "hermite-2node", (0.0, 1.0), "classical two-node beam: linear axial, cubic Hermite lateral, 6 DOF"
    )
)
