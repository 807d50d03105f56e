"""Result types shared by the stability methods (harmonic balance and Floquet)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: |mu| above 1 + this counts as unstable, for systems in exactly Lagrangian form (the
#: mechanism's modal equations after :func:`fem_core.modal.enforce_lagrangian`): the symplectic
#: Floquet integrator keeps their stable multipliers on the unit circle to ~1e-14.
STABILITY_TOLERANCE = 1e-9
#: ... and for any other periodic system, where stable multipliers are off the unit circle by
#: the integration error (about the ``rtol`` of the Floquet integrator).
GENERAL_STABILITY_TOLERANCE = 1e-6


def stability_tolerance(system) -> float:
    """The |mu| - 1 below which motion counts as stable, for a PeriodicSystem."""
    return STABILITY_TOLERANCE if system.is_lagrangian else GENERAL_STABILITY_TOLERANCE


#: A runner-up harmonic with at least this share of the dominant one's energy makes the order
#: ambiguous: the periodic solution is then as much of one order as of the other.
ORDER_AMBIGUITY = 0.5


@dataclass(frozen=True)
class OrderCall:
    """The order of a critical speed: 2 x the index of the harmonic with the most energy in its
    periodic solution, the runner-up's order, and the ratio of their energies."""

    order: int
    runner_up: int
    energy_ratio: float

    @property
    def ambiguous(self) -> bool:
        return self.energy_ratio >= ORDER_AMBIGUITY and self.runner_up != self.order


@dataclass
class CriticalSpeeds:
    """Critical speeds (rad/s) at which eq. (32) has a 2 pi- or 4 pi-periodic solution.

    ``period_2pi`` and ``period_4pi`` are sorted 1-D arrays. ``orders_*`` give, for each speed,
    the dominant half-harmonic index k of the periodic solution (its mode shapes pass k / 2
    times through the undeflected shape per revolution: the order of the resonance);
    ``mode_weights_*`` (len, n) the share of each modal coordinate in that solution.
    """

    period_2pi: np.ndarray
    period_4pi: np.ndarray
    e: float = 1.0
    method: str = ""
    orders_2pi: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    orders_4pi: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    mode_weights_2pi: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    mode_weights_4pi: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    rejected_2pi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rejected_4pi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # the next-largest harmonic's index and its energy over the dominant one's (near 1: ambiguous)
    runner_up_orders_2pi: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    runner_up_orders_4pi: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    order_energy_ratios_2pi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    order_energy_ratios_4pi: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def order_source(self, speed: float) -> float | None:
        """The critical speed an interval's order comes from: the highest at or below ``speed``
        (the interval's lower bound in harmonic balance), else the lowest above it; None if none."""
        speeds = np.concatenate([self.period_2pi, self.period_4pi])
        if speeds.size == 0:
            return None
        below = speeds[speeds <= speed * (1 + 1e-12)]
        return float(below.max() if below.size else speeds.min())

    def order_call(self, speed: float) -> OrderCall | None:
        """How the order of the critical speed ``speed`` (rad/s, one of this set's, to 1e-12
        relative) was decided; None where it is not one (a window edge, a scan edge)."""
        for period in ("2pi", "4pi"):
            speeds = getattr(self, f"period_{period}")
            ratios = getattr(self, f"order_energy_ratios_{period}")
            if ratios.size != speeds.size:
                continue
            hit = np.nonzero(np.abs(speeds - speed) <= 1e-12 * abs(speed))[0]
            if hit.size:
                k = int(hit[0])
                order = int(getattr(self, f"orders_{period}")[k])
                return OrderCall(order, int(getattr(self, f"runner_up_orders_{period}")[k]), float(ratios[k]))
        return None

    def merged(self):
        """All critical speeds sorted, with their period labels ("2pi" / "4pi"), orders and
        mode weights."""
        speeds = np.concatenate([self.period_2pi, self.period_4pi])
        labels = np.array(["2pi"] * self.period_2pi.size + ["4pi"] * self.period_4pi.size)
        orders = (
            np.concatenate([self.orders_2pi, self.orders_4pi])
            if self.orders_2pi.size + self.orders_4pi.size == speeds.size
            else np.zeros(speeds.size, dtype=int)
        )
        n = max(self.mode_weights_2pi.shape[-1], self.mode_weights_4pi.shape[-1], 1)
        w2 = self.mode_weights_2pi if self.mode_weights_2pi.size else np.zeros((self.period_2pi.size, n))
        w4 = self.mode_weights_4pi if self.mode_weights_4pi.size else np.zeros((self.period_4pi.size, n))
        weights = np.vstack([w2.reshape(-1, n), w4.reshape(-1, n)])
        order = np.argsort(speeds, kind="stable")
        return speeds[order], labels[order], orders[order], weights[order]


@dataclass
class StabilityResult:
    """Stability at given speeds: multipliers over one period of phi (one crank revolution).

    growth_per_revolution = ln max|mu|; growth_rate_per_s = w ln max|mu| / (2 pi).
    """

    speeds: np.ndarray
    multipliers: np.ndarray  # (S, 2n) complex
    e: float = 1.0
    method: str = ""
    tolerance: float = GENERAL_STABILITY_TOLERANCE

    @property
    def max_multiplier(self) -> np.ndarray:
        return np.nanmax(np.abs(self.multipliers), axis=-1)

    @property
    def growth_per_revolution(self) -> np.ndarray:
        return np.log(self.max_multiplier)

    @property
    def growth_rate_per_s(self) -> np.ndarray:
        return self.speeds * self.growth_per_revolution / (2.0 * np.pi)

    @property
    def stable(self) -> np.ndarray:
        return self.max_multiplier <= 1.0 + self.tolerance
