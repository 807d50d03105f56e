"""Beam element formulations, chosen by name from a registry (the interface they implement is
:mod:`fem_core.element_base`, re-exported here).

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
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

from .element_base import BeamElement, ElementMatrices, Section, ShapeFunctions
from .errors import FourbarInputError

__all__ = [
    "DEFAULT_ELEMENT",
    "ENTRY_POINT_GROUP",
    "BeamElement",
    "ElementMatrices",
    "NodalPolynomialElement",
    "RigidLinkElement",
    "Section",
    "ShapeFunctions",
    "element_fingerprint",
    "element_names",
    "get_element",
    "register_element",
    "unregister_element",
]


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
_SOURCE_SHA256: dict[str, str] = {}  # plug-in name -> SHA-256 of the module file that offers it
_BROKEN: dict[str, str] = {}  # entry-point name -> why it could not be loaded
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
    """``obj`` as an element instance (itself, or an instance of it if it is a class), checked:
    a plug-in's mistake is refused here with its reason, not met later as a traceback."""
    if isinstance(obj, type) and issubclass(obj, BeamElement):
        try:
            obj = obj()
        except Exception as exc:  # an abstract method left out, a failing __init__
            raise FourbarInputError(f"element = {spec!r}: cannot make one ({_first_line(exc)})") from None
    if not isinstance(obj, BeamElement):
        raise FourbarInputError(
            f"element = {spec!r}: {obj!r} is not a fem_core.elements.BeamElement (nor a class of one)"
        )
    _check_element(obj, spec)
    if not obj.name:
        obj.name = spec  # what the output calls it
    return obj


def _check_element(element: BeamElement, spec: str) -> None:
    """The layout and the shape functions' shapes, at three points of a unit element."""

    def refuse(why: str):
        raise FourbarInputError(f"element = {spec!r}: {why}")

    nodes, dofs = tuple(element.node_positions), tuple(element.dofs_per_node)
    if len(nodes) < 2 or nodes[0] != 0.0 or nodes[-1] != 1.0:
        refuse(f"node_positions = {nodes!r}: needs at least two nodes, the first at 0 and the last at 1")
    if len(dofs) != len(nodes) or len(dofs[0]) != len(dofs[-1]) or not dofs[0]:
        refuse(f"dofs_per_node = {dofs!r}: one tuple of DOF names per node, the end nodes' alike and not empty")
    try:
        rows = element.shape_functions(np.array([0.0, 0.5, 1.0]), 1.0, Section(1.0, 1.0, 1.0, 1.0, 1e-3))
    except Exception as exc:
        refuse(f"shape_functions failed at s = 0, 0.5, 1 ({type(exc).__name__}: {_first_line(exc)})")
    if not isinstance(rows, ShapeFunctions):
        refuse(f"shape_functions returned {type(rows).__name__}, not a ShapeFunctions")
    for field_name in ("u", "u_x", "v", "v_x", "v_xx", "psi", "psi_x"):
        value = getattr(rows, field_name)
        if value is not None and np.shape(value) != (3, element.n_dof):
            refuse(f"shape_functions' {field_name} has shape {np.shape(value)}, not (3 points, {element.n_dof} DOF)")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _load_plugins() -> None:
    """Register the shipped element modules and the installed entry points, once."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in _BUILTIN_MODULES:
        importlib.import_module(module)
    for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if entry.name in _REGISTRY:
            continue
        try:  # a broken plug-in must not break every command: it is refused when asked for
            register_element(_element_object(entry.load(), entry.name), name=entry.name)
        except FourbarInputError as exc:
            _BROKEN[entry.name] = str(exc)
        except Exception as exc:
            _BROKEN[entry.name] = f"element = {entry.name!r}: entry point {entry.value!r}: {_first_line(exc)}"
        else:
            _remember_source(entry.name, sys.modules.get(entry.module))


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
        module = _import(module_name)
    except Exception as exc:  # not found, or its code fails (a syntax error, an exception)
        why = f"{type(exc).__name__}: {_first_line(exc)}"
        raise FourbarInputError(f"element = {spec!r}: cannot import {module_name!r} ({why})") from None
    try:
        obj = getattr(module, attribute)
    except AttributeError:
        raise FourbarInputError(f"element = {spec!r}: {module_name!r} has no {attribute!r}") from None
    element = register_element(_element_object(obj, spec), name=spec)
    _remember_source(spec, module)
    return element


def _remember_source(name: str, module) -> None:
    """The SHA-256 of the file of the module that offers the element (where its class or its
    parameters are written); none for a module without a file."""
    path = getattr(module, "__file__", None)
    if path and Path(path).is_file():
        _SOURCE_SHA256[name] = hashlib.sha256(Path(path).read_bytes()).hexdigest()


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
    if name in _BROKEN:
        raise FourbarInputError(_BROKEN[name])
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
