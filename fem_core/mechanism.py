"""The mechanism description: one frozen dataclass, loaded from TOML, SI units throughout.

A :class:`Mechanism` is what flows unchanged from the CLI through ``fem_core``,
``exudyn_models`` and ``compare``. The paper's four cases (Yu & Cleghorn 2002, Table 2) ship as
package data and load by name (``case1`` .. ``case4``), as does a plain steel crank-rocker that
is not the paper's (``steel-crank-rocker``); any other mechanism loads from a path.

File format (all keys of a link are required except ``elements``, ``rigid``,
``yield_strength``, ``poisson_ratio`` and ``shear_correction``)::

    name = "case1"
    description = "..."
    ground_length = 0.254        # m, O12 to O41
    branch = "open"              # "open" or "crossed"
    [crank]                      # link 2, clamped to the input shaft at O12
    length = 0.100               # m
    youngs_modulus = 200e9       # Pa
    density = 7800.0             # kg/m^3
    thickness = 1.6e-3           # m, in-plane (bending) dimension h: I = width * thickness^3 / 12
    width = 25.4e-3              # m, out-of-plane dimension b
    elements = 2                 # finite elements along the link
    rigid = false                # true: no elastic DOF, mass kept for the force analysis
    yield_strength = 250e6       # Pa, optional: the forced response's stress ratio (none if absent)
    poisson_ratio = 0.3          # optional (default 0.3): G = E / (2 (1 + nu)), shear elements only
    shear_correction = 0.8333    # optional (default 5/6, a rectangle): kappa in kappa G A
    [coupler]                    # link 3
    ...
    [rocker]                     # link 4, pinned to ground at O41
    ...
    [pin_masses]                 # optional, kg
    crank_coupler = 0.0          # at O23
    coupler_rocker = 0.0         # at O34
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from .errors import MechanismError

LINK_NAMES = ("crank", "coupler", "rocker")
BRANCHES = ("open", "crossed")
#: The paper's cases (Table 2), which the report, the baselines and the paper's checks iterate.
BUILTIN_CASES = ("case1", "case2", "case3", "case4")
#: Every case that ships with the package and loads by name: the paper's, a plain steel
#: crank-rocker of the project's own (the trust issue's new-user trial, tests/data/steel.toml) and
#: a thick-link one where shear matters (docs/formulation.md 3.1).
SHIPPED_CASES = BUILTIN_CASES + ("steel-crank-rocker", "thick-crank-rocker")
DEFAULT_ELEMENTS = {"crank": 2, "coupler": 4, "rocker": 4}  # the paper's mesh 2

_LINK_REQUIRED = ("length", "youngs_modulus", "density", "thickness", "width")
_LINK_OPTIONAL = ("elements", "rigid", "yield_strength", "poisson_ratio", "shear_correction")
#: The shear properties' defaults: a description that leaves them out (every one that predates
#: them) has the fingerprint it had, and writes back without them.
SHEAR_DEFAULTS = {"poisson_ratio": 0.3, "shear_correction": 5.0 / 6.0}
_TOP_REQUIRED = ("name", "ground_length", "crank", "coupler", "rocker")
_TOP_OPTIONAL = ("description", "branch", "pin_masses")
_PIN_KEYS = ("crank_coupler", "coupler_rocker")
#: A mechanism's name becomes a folder name (results/NAME): letters, digits, '-', '_' and '.'
#: only, starting with a letter or digit, so that no name can leave the output folder.
_NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")


@dataclass(frozen=True)
class Link:
    """One moving link: a straight prismatic Euler-Bernoulli beam of rectangular section.

    Attributes
    ----------
    length : float
        Pin-to-pin length L (m).
    youngs_modulus : float
        E (Pa).
    density : float
        rho (kg/m^3).
    thickness : float
        In-plane (bending) dimension h (m).
    width : float
        Out-of-plane dimension b (m).
    elements : int
        Number of finite elements along the link (ignored when ``rigid``).
    rigid : bool
        No elastic deformation; the link keeps its mass for the force analysis and its small
        rigid-body motion where the joints allow it (a rigid rocker can still turn about O41).
    yield_strength : float or None
        Yield strength of the material (Pa), used only for the forced response's ratio of peak
        bending stress to it (:mod:`fem_core.response`); None (absent from the TOML): no ratio is
        given (it is null in the output), nothing is assumed.
    poisson_ratio, shear_correction : float
        nu and kappa for the shear stiffness kappa G A, G = E / (2 (1 + nu)). Only an element
        with shear deformation reads them (``timoshenko``); the defaults 0.3 and 5/6 are a
        metal's Poisson ratio and the rectangle's factor.
    """

    length: float
    youngs_modulus: float
    density: float
    thickness: float
    width: float
    elements: int = 1
    rigid: bool = False
    yield_strength: float | None = None
    poisson_ratio: float = SHEAR_DEFAULTS["poisson_ratio"]
    shear_correction: float = SHEAR_DEFAULTS["shear_correction"]

    @property
    def area(self) -> float:
        """Cross-section area A = b h (m^2)."""
        return self.width * self.thickness

    @property
    def second_moment(self) -> float:
        """In-plane second moment of area I = b h^3 / 12 (m^4)."""
        return self.width * self.thickness**3 / 12.0

    @property
    def mass_per_length(self) -> float:
        """rho A (kg/m)."""
        return self.density * self.area

    @property
    def axial_stiffness(self) -> float:
        """E A (N)."""
        return self.youngs_modulus * self.area

    @property
    def bending_stiffness(self) -> float:
        """E I (N m^2)."""
        return self.youngs_modulus * self.second_moment

    @property
    def shear_stiffness(self) -> float:
        """kappa G A (N), G = E / (2 (1 + nu))."""
        return self.shear_correction * self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio)) * self.area

    @property
    def rotary_inertia(self) -> float:
        """rho I (kg m): the section's rotary inertia per length."""
        return self.density * self.second_moment

    @property
    def mass(self) -> float:
        """Total mass rho A L (kg)."""
        return self.mass_per_length * self.length

    def euler_load(self) -> float:
        """Pinned-pinned Euler buckling load pi^2 E I / L^2 (N)."""
        return math.pi**2 * self.bending_stiffness / self.length**2


@dataclass(frozen=True)
class PinMasses:
    """Concentrated masses (kg) at the moving pins O23 and O34 (bearings, pins)."""

    crank_coupler: float = 0.0
    coupler_rocker: float = 0.0


def canonical_sha256(obj) -> str:
    """SHA-256 of the canonical JSON of ``obj`` (keys sorted, no spaces): the one rule behind every
    fingerprint and cache key (a mechanism's, a task's settings, a design map's speeds)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


@dataclass(frozen=True)
class Mechanism:
    """A planar four-bar crank-rocker with flexible moving links.

    Ground pivot O12 at the origin, O41 at (ground_length, 0); crank angle phi2 measured
    counter-clockwise from the ground line. ``branch = "open"`` is the assembly with O34 above
    the ground line at phi2 = 0 (the paper's). Construction validates everything and raises
    :class:`~fem_core.errors.MechanismError` naming the offending field.
    """

    name: str
    ground_length: float
    crank: Link
    coupler: Link
    rocker: Link
    branch: str = "open"
    pin_masses: PinMasses = field(default_factory=PinMasses)
    description: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not _NAME_PATTERN.fullmatch(self.name):
            raise MechanismError(
                f"name = {self.name!r}: must be 1-64 letters, digits, '-', '_' or '.', starting with a letter "
                "or digit (it names the output folder)"
            )
        _check_positive("ground_length", self.ground_length)
        if self.branch not in BRANCHES:
            raise MechanismError(f"branch = {self.branch!r}: must be one of {', '.join(map(repr, BRANCHES))}")
        for link_name in LINK_NAMES:
            _check_link(link_name, getattr(self, link_name))
        for key in _PIN_KEYS:
            value = getattr(self.pin_masses, key)
            _check_number(f"pin_masses.{key}", value)
            if value < 0.0:
                raise MechanismError(f"pin_masses.{key} = {value!r}: must not be negative")
        if all(link.rigid for link in self.links):
            raise MechanismError(
                "crank.rigid, coupler.rigid, rocker.rigid are all true: at least one link must be flexible"
            )
        _check_full_turn(self)

    @property
    def links(self) -> tuple[Link, Link, Link]:
        """(crank, coupler, rocker)."""
        return (self.crank, self.coupler, self.rocker)

    @property
    def mesh(self) -> tuple[int, int, int]:
        """Elements per link (crank, coupler, rocker)."""
        return tuple(link.elements for link in self.links)

    def with_mesh(self, mesh) -> Mechanism:
        """A copy with ``mesh = (n_crank, n_coupler, n_rocker)`` elements per link."""
        mesh = tuple(mesh)
        if len(mesh) != 3:
            raise MechanismError(f"mesh = {mesh!r}: needs three element counts (crank, coupler, rocker)")
        links = {
            name: dataclasses.replace(getattr(self, name), elements=n) for name, n in zip(LINK_NAMES, mesh, strict=True)
        }
        return dataclasses.replace(self, **links)

    def replace_link(self, link_name: str, **changes) -> Mechanism:
        """A copy with fields of one link changed, e.g. ``replace_link("crank", rigid=True)``."""
        if link_name not in LINK_NAMES:
            raise MechanismError(f"link {link_name!r}: must be one of {', '.join(LINK_NAMES)}")
        link = dataclasses.replace(getattr(self, link_name), **changes)
        return dataclasses.replace(self, **{link_name: link})

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON of every field (name and description included): two
        mechanisms share a fingerprint only if they are the same description, so a cached
        result keyed on it is never reused for a changed design."""
        data = dataclasses.asdict(self)
        # an absent yield strength (no dynamics uses it) keeps the fingerprints, and the results cached
        # under them, of descriptions that predate the field
        for name in LINK_NAMES:
            if data[name]["yield_strength"] is None:
                del data[name]["yield_strength"]
            for key, default in SHEAR_DEFAULTS.items():
                if data[name][key] == default:
                    del data[name][key]
        return canonical_sha256(data)

    def to_toml(self) -> str:
        """The description as TOML text that :func:`load_mechanism` reads back unchanged."""
        lines = [
            f"name = {_toml_str(self.name)}",
            f"description = {_toml_str(self.description)}",
            f"ground_length = {self.ground_length!r}",
            f"branch = {_toml_str(self.branch)}",
        ]
        for link_name in LINK_NAMES:
            link = getattr(self, link_name)
            lines.append(f"\n[{link_name}]")
            for f in dataclasses.fields(Link):
                value = getattr(link, f.name)
                if value is None:  # optional and absent (TOML has no null)
                    continue
                if f.name in SHEAR_DEFAULTS and value == SHEAR_DEFAULTS[f.name]:
                    continue
                lines.append(f"{f.name} = {str(value).lower() if isinstance(value, bool) else repr(value)}")
        lines.append("\n[pin_masses]")
        for key in _PIN_KEYS:
            lines.append(f"{key} = {getattr(self.pin_masses, key)!r}")
        return "\n".join(lines) + "\n"


def _toml_str(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _check_number(field_name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MechanismError(f"{field_name} = {value!r}: must be a number")
    if not math.isfinite(value):
        raise MechanismError(f"{field_name} = {value!r}: must be finite")


def _check_positive(field_name: str, value) -> None:
    _check_number(field_name, value)
    if value <= 0.0:
        raise MechanismError(f"{field_name} = {value!r}: must be positive")


def _check_link(link_name: str, link: Link) -> None:
    if not isinstance(link, Link):
        raise MechanismError(f"{link_name} = {link!r}: must be a Link")
    for key in _LINK_REQUIRED:
        _check_positive(f"{link_name}.{key}", getattr(link, key))
    if isinstance(link.elements, bool) or not isinstance(link.elements, int):
        raise MechanismError(f"{link_name}.elements = {link.elements!r}: must be a whole number")
    if link.elements < 1:
        raise MechanismError(f"{link_name}.elements = {link.elements!r}: must be at least 1")
    if not isinstance(link.rigid, bool):
        raise MechanismError(f"{link_name}.rigid = {link.rigid!r}: must be true or false")
    if link.yield_strength is not None:
        _check_positive(f"{link_name}.yield_strength", link.yield_strength)
    _check_number(f"{link_name}.poisson_ratio", link.poisson_ratio)
    if not -1.0 < link.poisson_ratio < 0.5:
        raise MechanismError(
            f"{link_name}.poisson_ratio = {link.poisson_ratio!r}: must be above -1 and below 0.5 (both excluded)"
        )
    _check_positive(f"{link_name}.shear_correction", link.shear_correction)
    if link.shear_correction > 1.0:
        raise MechanismError(
            f"{link_name}.shear_correction = {link.shear_correction!r}: kappa multiplies G A and is at most 1 "
            "(5/6 for a rectangle); a form factor such as 6/5 is its inverse"
        )


def _check_full_turn(mech: Mechanism) -> None:
    """The crank turns fully iff the distance O23-O41 always lies strictly inside the range the
    coupler and rocker can span: L1 + L2 < L3 + L4 and |L1 - L2| > |L3 - L4| (Grashof with the
    crank or the ground shortest). Equality is a change-point linkage that folds, where the
    kinematics are singular."""
    l1, l2, l3, l4 = (mech.ground_length, mech.crank.length, mech.coupler.length, mech.rocker.length)
    if not (l1 + l2 < l3 + l4 and abs(l1 - l2) > abs(l3 - l4)):
        raise MechanismError(
            f"crank.length = {l2!r} with ground_length = {l1!r}, coupler.length = {l3!r}, "
            f"rocker.length = {l4!r}: the crank cannot make a full turn (needs "
            f"ground + crank < coupler + rocker and |ground - crank| > |coupler - rocker|; "
            f"here {l1 + l2:.6g} vs {l3 + l4:.6g} and {abs(l1 - l2):.6g} vs {abs(l3 - l4):.6g})"
        )


def mechanism_from_dict(data: dict, source: str = "mechanism") -> Mechanism:
    """Build a :class:`Mechanism` from the parsed TOML table, checking every key."""
    if not isinstance(data, dict):
        raise MechanismError(f"{source}: expected a table of keys")
    _check_keys(data, _TOP_REQUIRED, _TOP_OPTIONAL, prefix="")
    links = {}
    for link_name in LINK_NAMES:
        table = data[link_name]
        if not isinstance(table, dict):
            raise MechanismError(f"{link_name} = {table!r}: must be a table [{link_name}]")
        _check_keys(table, _LINK_REQUIRED, _LINK_OPTIONAL, prefix=f"{link_name}.")
        kwargs = {key: table[key] for key in _LINK_REQUIRED}
        kwargs["elements"] = table.get("elements", DEFAULT_ELEMENTS[link_name])
        kwargs["rigid"] = table.get("rigid", False)
        kwargs["yield_strength"] = table.get("yield_strength")
        for key, default in SHEAR_DEFAULTS.items():
            kwargs[key] = table.get(key, default)
        links[link_name] = Link(**kwargs)
    pins = data.get("pin_masses", {})
    if not isinstance(pins, dict):
        raise MechanismError(f"pin_masses = {pins!r}: must be a table [pin_masses]")
    _check_keys(pins, (), _PIN_KEYS, prefix="pin_masses.")
    for key in ("name", "description", "branch"):
        if key in data and not isinstance(data[key], str):
            raise MechanismError(f"{key} = {data[key]!r}: must be a string")
    return Mechanism(
        name=data["name"],
        description=data.get("description", ""),
        ground_length=data["ground_length"],
        branch=data.get("branch", "open"),
        crank=links["crank"],
        coupler=links["coupler"],
        rocker=links["rocker"],
        pin_masses=PinMasses(**pins),
    )


def _check_keys(table: dict, required, optional, prefix: str) -> None:
    allowed = set(required) | set(optional)
    for key in table:
        if key not in allowed:
            raise MechanismError(f"{prefix}{key} = {table[key]!r}: unknown key (allowed: {', '.join(sorted(allowed))})")
    for key in required:
        if key not in table:
            raise MechanismError(f"{prefix}{key}: missing")


def builtin_case_path(name: str):
    """The package resource holding a shipped case file (:data:`SHIPPED_CASES`)."""
    return resources.files("fem_core").joinpath(f"cases/{name}.toml")


def load_mechanism(spec: str | Path) -> Mechanism:
    """Load a shipped case by name (:data:`SHIPPED_CASES`: ``case1`` .. ``case4``,
    ``steel-crank-rocker``) or a mechanism TOML file by path.

    Raises
    ------
    MechanismError
        Unknown case name, unreadable or malformed file, or an invalid description.
    """
    spec_text = str(spec)
    if spec_text in SHIPPED_CASES:
        text = builtin_case_path(spec_text).read_text(encoding="utf-8")
        source = spec_text
    else:
        path = Path(spec_text)
        if path.is_dir():
            raise MechanismError(f"case = {spec_text!r}: is a folder; give a TOML file or a built-in case name")
        if not path.is_file():
            raise MechanismError(
                f"case = {spec_text!r}: unknown case name and no such file (built-in cases: {', '.join(SHIPPED_CASES)})"
            )
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise MechanismError(f"case = {spec_text!r}: cannot read file ({exc})") from None
        if not text.strip():
            raise MechanismError(f"case = {spec_text!r}: the file is empty (expected a mechanism TOML)")
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MechanismError(f"{source}: malformed TOML ({exc})") from None
    return mechanism_from_dict(data, source)
