"""How one Benettin integration runs (:class:`RunSettings`) and the stability threshold of its
result (:data:`STABLE_GROWTH`)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .beams import DEFAULT_BEAM, beam_family
from .integrator import SPECTRAL_RADIUS

#: Growth per revolution below which the motion counts as bounded (|mu| < 1.01): stable,
#: quasi-periodic motion makes the measured separation fluctuate from revolution to revolution,
#: so smaller growth is not resolved in a run of tens of revolutions.
STABLE_GROWTH = 0.01


@dataclass(frozen=True)
class RunSettings:
    """How one Benettin integration runs (SI units).

    Attributes
    ----------
    elements_per_link : ANCF elements per flexible link
    linear_stability : True: cancellation loads, start on the exact straight motion; False: the
        full model, ramped up from rest
    damping : beta (s) of bendingDamping = beta E I, axialDamping = beta E A
    revolutions, max_revolutions : measured revolutions at least / at most: the run goes on until
        the fitted growth per revolution has a standard error below ``resolution`` or below 5 %
        of itself (stable, quasi-periodic motion needs the longer runs: its separation
        fluctuates from revolution to revolution and only the trend over many is zero)
    transient : first revolutions left out of the fit (the separation aligns with the most
        unstable direction)
    perturbation : size of the initial separation, m (a lateral velocity field of the flexible
        links, of this displacement amplitude times the lowest natural frequency)
    steps_per_revolution : None: :func:`default_steps`
    spectral_radius : generalized-alpha's spectral radius (1: the trapezoidal rule)
    ramp_revolutions, settle_revolutions : full model only
    phi2 : crank angle at t = 0 (rad)
    samples : samples per revolution of the nominal copy's deflection and axial force
    renormalisations : renormalisations per revolution at the start (raised automatically when
        the growth per revolution exceeds ln 10 per renormalisation)
    beam : the flexible links' element family, "ancf" or "geometrically-exact"
        (:mod:`exudyn_models.beams`)
    disturbance : True: a perturbed copy measures the growth of small disturbances; False (the
        full model only): the nominal copy alone, for its forced motion (half the work; the
        growth is NaN)
    """

    elements_per_link: int = 8
    linear_stability: bool = True
    damping: float = 0.0
    revolutions: int = 12
    max_revolutions: int = 40
    transient: int = 3
    resolution: float = 0.003
    perturbation: float = 1e-7
    steps_per_revolution: int | None = None
    spectral_radius: float = SPECTRAL_RADIUS
    ramp_revolutions: float = 3.0
    settle_revolutions: float = 2.0
    phi2: float = 0.0
    samples: int = 16
    renormalisations: int = 4
    beam: str = DEFAULT_BEAM
    disturbance: bool = True

    @classmethod
    def full_model(cls, revolutions: int = 8, **changes) -> RunSettings:
        """The full model's settings: exactly ``revolutions`` measured revolutions (no extension)
        after a 2-revolution transient (:func:`~exudyn_models.validity.validity_point` shortens
        it for runs of fewer than 5)."""
        return cls(linear_stability=False, revolutions=revolutions, max_revolutions=revolutions, transient=2, **changes)

    def __post_init__(self):
        if self.elements_per_link < 1:
            raise ValueError(f"elements_per_link = {self.elements_per_link}: must be at least 1")
        if self.revolutions < 1 or self.max_revolutions < self.revolutions:
            raise ValueError(
                f"revolutions = {self.revolutions}, max_revolutions = {self.max_revolutions}: "
                "need 1 <= revolutions <= max_revolutions"
            )
        if not (math.isfinite(self.damping) and self.damping >= 0.0):
            raise ValueError(f"damping = {self.damping!r}: must be zero or positive (s)")
        if not self.disturbance:
            if self.linear_stability:
                raise ValueError("disturbance = False: the linear-stability model measures only the disturbance")
            if self.max_revolutions != self.revolutions:  # the extension waits for a growth's error
                raise ValueError(
                    f"disturbance = False: revolutions = {self.revolutions} and max_revolutions = "
                    f"{self.max_revolutions} must be equal (without a growth nothing decides to go on)"
                )
        beam_family(self.beam)

    def key_fields(self) -> dict:
        """The fields a task key is made of: all of them, the beam and the disturbance only when
        they are not the default (the keys of earlier runs are those they had before they could
        be chosen)."""
        fields = asdict(self)
        if fields["beam"] == DEFAULT_BEAM:
            del fields["beam"]
        if fields["disturbance"]:
            del fields["disturbance"]
        return fields
