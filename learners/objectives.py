"""Random noisy 1-D test objectives for judging ask/tell optimisers (benches and tests).

:func:`bump_objective` draws, from a seed, a smooth function on a box [low, high] (the
force-field paper's λ ∈ [0.1, 1.0], say) that is a sum of 2–4 Gaussian dips and bumps plus a
linear trend — several local minima, one global — and a noisy evaluation of it (Gaussian noise of
standard deviation ``noise``). ``f_min`` and ``x_min`` are found on a 20,001-point grid; the
regret of a recommendation x is ``f(x) − f_min`` (noise-free).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["BumpObjective", "bump_objective"]


@dataclass(frozen=True)
class BumpObjective:
    """A drawn objective: ``f(x)`` noise-free, ``sample(x, rng)`` noisy; see the module doc."""

    centres: NDArray[np.float64]
    widths: NDArray[np.float64]
    heights: NDArray[np.float64]
    slope: float
    low: float
    high: float
    noise: float
    x_min: float
    f_min: float

    def f(self, x: float | NDArray[np.float64]) -> NDArray[np.float64]:
        """Noise-free value(s) at ``x`` (scalar or (m,))."""
        a = np.asarray(x, dtype=np.float64)[..., None]
        bumps = self.heights * np.exp(-0.5 * ((a - self.centres) / self.widths) ** 2)
        out: NDArray[np.float64] = bumps.sum(-1) + self.slope * a[..., 0]
        return out

    def sample(self, x: float, rng: np.random.Generator) -> float:
        """One noisy evaluation at the scalar ``x``."""
        return float(self.f(x)) + self.noise * float(rng.normal())

    def regret(self, x: float) -> float:
        """``f(x) − f_min`` (≥ 0 up to the grid resolution)."""
        return float(self.f(x)) - self.f_min


def bump_objective(
    seed: int, *, low: float, high: float, noise: float = 0.1
) -> BumpObjective:
    """The objective of ``seed`` on [low, high] (module docstring)."""
    rng = np.random.default_rng([0xB0B0, seed])
    k = int(rng.integers(2, 5))
    span = high - low
    centres = rng.uniform(low, high, k)
    widths = rng.uniform(0.04, 0.15, k) * span / 0.9
    heights = rng.uniform(-1.0, -0.3, k) * np.where(rng.uniform(size=k) < 0.25, -0.5, 1.0)
    slope = float(rng.uniform(-0.3, 0.3)) / span
    grid = np.linspace(low, high, 20_001)
    proto = BumpObjective(centres, widths, heights, slope, low, high, noise, 0.0, 0.0)
    vals = proto.f(grid)
    j = int(np.argmin(vals))
    return BumpObjective(centres, widths, heights, slope, low, high, noise, float(grid[j]),
                         float(vals[j]))
