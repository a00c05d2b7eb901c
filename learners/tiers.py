"""The three-tier law of the control goal Ū_c (papers/rl-aan-gait-training-adhdp.txt, eq. 10–11).

After every stride k with stage cost r(k) (eq. 6), the moving average of the last m costs
ε̄(k, m) = Σ_{i=k−m+1..k} r(i) / m drives the control goal::

    U_c(k+1) = U_c(k) + β^u   if ε̄(k, m_n^u) ≤ η_n^u           (eq. 10, raise)
    U_c(k+1) = U_c(k) − β^d   if ε̄(k, m^d)   > η^d              (eq. 10, lower)
    Ū_c(k+1) = max[0, min[U_c(k+1), ζ_n]]                       (eq. 11)

with the paper's values β^u = 1, β^d = 2, tiers (m^u, η^u, ζ) = (5, 30, 10), (10, 20, 20),
(30, 10, 30) and (m^d, η^d) = (5, 30).

Reading of the parts the paper leaves implicit (each a documented choice, tested):

- the engaged tier n is the highest tier whose raise condition holds ("as the kinematic errors are
  reduced for a longer period the second tier comes into effect"); when none holds, tier 1;
- a window is evaluated only once it is full (k ≥ m strides seen);
- lowering takes precedence over raising (the paper: "promptly reduced ... to yield greater
  assistance"); with the paper's numbers both can hold only for tiers 2–3 against the 5-stride
  lowering window;
- U_c(k) on the right of eq. 10 is the saturated Ū_c(k) (no wind-up beyond ζ_n, so a newly
  engaged tier raises Ū_c by β^u per stride — the smooth modulation the paper describes — instead
  of jumping to the next ceiling);
- a *cap hit* is a stride where a raise was due but the ceiling ζ_n held Ū_c.

Costs are in the units of the problem's stage cost (deg² and %² for the ankle orthosis).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError

__all__ = ["TierLaw", "TierStep"]


@dataclass(frozen=True)
class TierStep:
    """The outcome of one stride of :meth:`TierLaw.step`.

    ``uc``: Ū_c(k+1) (cost units); ``tier``: engaged tier n (1-based); ``raised`` / ``lowered``:
    which branch of eq. 10 fired; ``capped``: a raise was due but ζ_n held Ū_c.
    """

    uc: float
    tier: int
    raised: bool
    lowered: bool
    capped: bool


@dataclass
class TierLaw:
    """Stateful eq. 10–11 (keyword configuration, validated; :meth:`step` once per stride).

    ``m_up``, ``eta_up``, ``zeta``: per tier (tier 1 first) the window in strides, the acceptable
    mean cost and the ceiling of Ū_c; ``m_down``, ``eta_down``: the lowering window and threshold;
    ``beta_up`` / ``beta_down`` > 0 the rates (β^d is applied as a decrease); ``uc0`` the initial
    Ū_c. State: ``uc`` (Ū_c now), ``tier``, ``costs`` (the last max-window costs), ``n_strides``,
    ``cap_hits``.
    """

    beta_up: float = 1.0
    beta_down: float = 2.0
    m_up: Sequence[int] = (5, 10, 30)
    eta_up: Sequence[float] = (30.0, 20.0, 10.0)
    zeta: Sequence[float] = (10.0, 20.0, 30.0)
    m_down: int = 5
    eta_down: float = 30.0
    uc0: float = 0.0
    uc: float = field(default=0.0, init=False)
    tier: int = field(default=1, init=False)
    n_strides: int = field(default=0, init=False)
    cap_hits: int = field(default=0, init=False)
    costs: deque[float] = field(default_factory=deque, init=False)

    def __post_init__(self) -> None:
        problems = []
        self.m_up = tuple(int(m) for m in self.m_up)
        self.eta_up = tuple(float(e) for e in self.eta_up)
        self.zeta = tuple(float(z) for z in self.zeta)
        if not (len(self.m_up) == len(self.eta_up) == len(self.zeta) >= 1):
            problems.append(
                "TierLaw: m_up, eta_up and zeta must have one entry per tier (same length >= 1), "
                f"got {len(self.m_up)}, {len(self.eta_up)}, {len(self.zeta)}"
            )
        if any(m < 1 for m in self.m_up) or int(self.m_down) < 1:
            problems.append("TierLaw: windows m_up and m_down must be >= 1 stride")
        if any(z < 0 for z in self.zeta) or any(not np.isfinite(z) for z in self.zeta):
            problems.append(f"TierLaw: zeta must be finite ceilings >= 0, got {list(self.zeta)}")
        if not (self.beta_up > 0 and self.beta_down > 0):
            problems.append(
                f"TierLaw: beta_up and beta_down must be > 0, got {self.beta_up}, {self.beta_down}"
            )
        if not np.isfinite(self.uc0) or self.uc0 < 0:
            problems.append(f"TierLaw: uc0 must be a finite value >= 0, got {self.uc0}")
        if problems:
            raise ConfigError(problems)
        self.m_down = int(self.m_down)
        self.reset()

    @property
    def window(self) -> int:
        """The longest window (strides of cost history kept)."""
        return max(max(self.m_up), self.m_down)

    def reset(self) -> None:
        """Back to Ū_c = ``uc0``, tier 1, no history."""
        self.uc = float(min(max(self.uc0, 0.0), self.zeta[0]))
        self.tier = 1
        self.n_strides = 0
        self.cap_hits = 0
        self.costs = deque(maxlen=self.window)

    def _mean(self, m: int) -> float | None:
        if len(self.costs) < m:
            return None
        tail = list(self.costs)[-m:]
        return float(sum(tail) / m)

    def step(self, cost: float) -> TierStep:
        """Record stride cost r(k) and return Ū_c(k+1) (eq. 10–11)."""
        c = float(cost)
        if not np.isfinite(c):
            raise ConfigError(f"TierLaw: stride cost must be finite, got {cost!r}")
        self.costs.append(c)
        self.n_strides += 1
        tier = 1
        up = False
        for n, (m, eta) in enumerate(zip(self.m_up, self.eta_up, strict=True), start=1):
            mean = self._mean(m)
            if mean is not None and mean <= eta:
                tier, up = n, True
        mean_d = self._mean(self.m_down)
        down = mean_d is not None and mean_d > self.eta_down
        ceiling = self.zeta[tier - 1]
        raw = self.uc - self.beta_down if down else (self.uc + self.beta_up if up else self.uc)
        new = max(0.0, min(raw, ceiling))
        capped = bool(up and not down and raw > ceiling)
        self.cap_hits += int(capped)
        self.uc = new
        self.tier = tier
        return TierStep(uc=new, tier=tier, raised=bool(up and not down), lowered=bool(down),
                        capped=capped)

    def run(self, costs: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
        """Ū_c after each of ``costs`` (n,) in turn (continuing from the current state)."""
        return np.array([self.step(float(c)).uc for c in np.asarray(costs, dtype=np.float64)])

    # -- persistence (the ADHDP artifact stores this so learning resumes exactly)
    def config(self) -> dict[str, Any]:
        """The configuration as JSON values."""
        return {
            "beta_up": self.beta_up, "beta_down": self.beta_down, "m_up": list(self.m_up),
            "eta_up": list(self.eta_up), "zeta": list(self.zeta), "m_down": self.m_down,
            "eta_down": self.eta_down, "uc0": self.uc0,
        }

    def state(self) -> dict[str, Any]:
        """The state as JSON values (:meth:`set_state` restores it)."""
        return {"uc": self.uc, "tier": self.tier, "n_strides": self.n_strides,
                "cap_hits": self.cap_hits, "costs": list(self.costs)}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state`'s output."""
        self.uc = float(state["uc"])
        self.tier = int(state["tier"])
        self.n_strides = int(state["n_strides"])
        self.cap_hits = int(state["cap_hits"])
        self.costs = deque((float(c) for c in state["costs"]), maxlen=self.window)
