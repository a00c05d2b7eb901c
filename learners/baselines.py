"""The baselines of the Bayesian optimiser, as the same ask/tell objects.

- :class:`GreedySearch` — the paper's greedy strategy (papers/bayesian-optimization-aan-upper-limb
  .txt, eq. 21): step ``step`` from the current parameter, in the same direction as the last step
  when the last trial improved on the one before, in the opposite direction otherwise:

      λ_{n+2} = λ_{n+1} + step·sgn(λ_{n+1} − λ_n)   if J_{n+1} improved on J_n
      λ_{n+2} = λ_{n+1} − step·sgn(λ_{n+1} − λ_n)   otherwise

  (a step that would leave the bounds is reflected; equal λ count as an upward step). The first
  trial is ``x0`` (default: a seeded uniform draw inside the bounds), the second ``x0 + step``.
  One parameter only, as in the paper. :meth:`recommend` is the parameter the walk stands at
  (the next one it would try), ``kind="observed"`` the best trial.
- :class:`RandomSearch` — uniform draws inside the bounds (seeded; trial k's draw depends only on
  ``seed`` and k). :meth:`recommend` is the best observed point.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from learners.base import Invalid, Param, integer, interval
from learners.optimize import AskTellOptimizer, register_optimizer

__all__ = ["GreedySearch", "RandomSearch"]


def _optional_number() -> Param:
    def check(v: Any) -> float | None:
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
            raise Invalid("None or a number")
        if not np.isfinite(float(v)):
            raise Invalid("None or a finite number")
        return float(v)

    return Param(check, "start point; None: a seeded uniform draw")


@register_optimizer("greedy")
class GreedySearch(AskTellOptimizer):
    """The greedy ±step strategy of eq. 21; see the module docstring."""

    params: ClassVar[dict[str, Param]] = {
        **AskTellOptimizer.params,
        "step": interval(0.0, float("inf"), doc="step size, SI (the paper: 0.1)"),
        "x0": _optional_number(),
        "seed": integer(0, 2**32 - 1),
    }
    step: float
    x0: float | None
    seed: int

    def __init__(
        self, *, bounds: Any, step: float = 0.1, x0: float | None = None, seed: int = 0,
        maximize: bool = False,
    ) -> None:
        super().__init__(bounds=bounds, maximize=maximize, step=step, x0=x0, seed=seed)
        if self.dim != 1:
            raise ConfigError(
                f"GreedySearch: the greedy strategy (eq. 21) tunes one parameter; bounds has "
                f"{self.dim} rows"
            )
        lo, hi = self.bounds[0]
        if self.x0 is not None and not lo <= self.x0 <= hi:
            raise ConfigError(f"GreedySearch: x0 must be inside the bounds [{lo:g}, {hi:g}], "
                              f"got {self.x0:g}")

    def _start(self) -> float:
        if self.x0 is not None:
            return self.x0
        lo, hi = self.bounds[0]
        return float(np.random.default_rng(self.seed).uniform(lo, hi))

    def _move(self, x: float, direction: float) -> float:
        lo, hi = self.bounds[0]
        nxt = x + direction * self.step
        if nxt > hi + 1e-12 or nxt < lo - 1e-12:  # reflect at the bounds
            nxt = x - direction * self.step
        return float(np.clip(nxt, lo, hi))

    def ask(self) -> NDArray[np.float64]:
        n = self.n_trials
        if n == 0:
            return np.array([self._start()])
        xs, loss = self.X[:, 0], self._loss()
        if n == 1:
            return np.array([self._move(float(xs[0]), 1.0)])
        moved = xs[-1] - xs[-2]
        direction = 1.0 if moved >= 0 else -1.0
        improved = loss[-1] < loss[-2]
        return np.array([self._move(float(xs[-1]), direction if improved else -direction)])

    def _recommend_model(self) -> NDArray[np.float64]:
        return self.ask()


@register_optimizer("random")
class RandomSearch(AskTellOptimizer):
    """Uniform random search; see the module docstring."""

    params: ClassVar[dict[str, Param]] = {
        **AskTellOptimizer.params,
        "seed": integer(0, 2**32 - 1),
    }
    seed: int

    def __init__(self, *, bounds: Any, seed: int = 0, maximize: bool = False) -> None:
        super().__init__(bounds=bounds, maximize=maximize, seed=seed)

    def ask(self) -> NDArray[np.float64]:
        rng = np.random.default_rng([self.seed, self.n_trials])
        out: NDArray[np.float64] = rng.uniform(self.bounds[:, 0], self.bounds[:, 1])
        return out
