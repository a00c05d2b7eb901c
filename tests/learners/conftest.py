"""Shared data factories for the learner tests (fixtures: importlib mode has no helper imports)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.linalg as sla
from numpy.typing import NDArray

from gaitdata.tuples import TupleSet
from replay.systems.knee_fsm.problem import IMPEDANCE_PARAMS, PHASES, STATE_NAMES, action_bounds

Array = NDArray[np.float64]


@dataclass
class LinearProblem:
    """x' = A x + B u (+ noise), cost xᵀRx x + uᵀRu u, discount gamma; tuples x, u, x_next."""

    A: Array
    B: Array
    Rx: Array
    Ru: Array
    gamma: float
    x: Array
    u: Array
    x_next: Array

    def riccati_kernel(self, A: Array | None = None, B: Array | None = None,
                       Rx: Array | None = None, Ru: Array | None = None) -> Array:
        """Exact optimal discounted Q-kernel S* from the discrete Riccati equation.

        With √γ scaling, P solves P = Rx + γAᵀPA − γ²AᵀPB(Ru + γBᵀPB)⁻¹BᵀPA and
        Q*(x, u) = U(x, u) + γ(Ax + Bu)ᵀP(Ax + Bu), i.e.
        S* = [[Rx + γAᵀPA, γAᵀPB], [γBᵀPA, Ru + γBᵀPB]].
        """
        a = self.A if A is None else A
        b = self.B if B is None else B
        rx = self.Rx if Rx is None else Rx
        ru = self.Ru if Ru is None else Ru
        g = self.gamma
        p = sla.solve_discrete_are(np.sqrt(g) * a, np.sqrt(g) * b, rx, ru)
        return np.block([[rx + g * a.T @ p @ a, g * a.T @ p @ b],
                         [g * b.T @ p @ a, ru + g * b.T @ p @ b]])


def make_linear(seed: int, dx: int = 2, du: int = 3, n: int = 140, noise: float = 0.0,
                gamma: float = 0.8, radius: float = 0.9) -> LinearProblem:
    """A random system whose open loop is stable under discounting (zero policy admissible)."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(dx, dx))
    a *= radius * rng.uniform(0.3, 1.0) / max(abs(np.linalg.eigvals(a))) / np.sqrt(gamma)
    b = rng.normal(size=(dx, du))
    x = rng.uniform(-1.0, 1.0, (n, dx))
    u = rng.uniform(-1.0, 1.0, (n, du))
    xn = x @ a.T + u @ b.T + noise * rng.normal(size=(n, dx))
    rx = np.diag(np.linspace(10.0, 1.0, dx)) if dx > 1 else np.array([[10.0]])
    return LinearProblem(a, b, rx, np.eye(du), gamma, x, u, xn)


def make_knee_tuples(seed: int, n_per_phase: int = 40, noise: float = 1e-3) -> TupleSet:
    """Knee-like tuples in physical SI units: 4 phases, x = [peak error rad, duration error],
    u = [ΔK, ΔB, Δθe] inside Table I, x' = A x + B u + noise (per-phase linear stand-in)."""
    rng = np.random.default_rng(seed)
    xs, us, xns, ph = [], [], [], []
    for k, phase in enumerate(PHASES):
        b = action_bounds(phase)
        x = np.column_stack(
            [rng.uniform(-0.1, 0.1, n_per_phase), rng.uniform(-0.04, 0.04, n_per_phase)]
        )
        u = rng.uniform(b[:, 0], b[:, 1], (n_per_phase, 3))
        a = np.array([[0.7 + 0.05 * k, 0.02], [0.01, 0.6]])
        # peak error responds to θe (≈1 rad/rad) and stiffness, duration to damping
        bm = np.array([[0.002, 0.0, 0.9], [0.0, 1.5, 0.05]])
        xn = x @ a.T + u @ bm.T + noise * rng.normal(size=x.shape)
        xs.append(x)
        us.append(u)
        xns.append(xn)
        ph += [phase] * n_per_phase
    return TupleSet(
        x=np.vstack(xs), u=np.vstack(us), x_next=np.vstack(xns),
        state_names=list(STATE_NAMES), action_names=list(IMPEDANCE_PARAMS),
        phase=np.asarray(ph), episode=np.zeros(len(ph), dtype=np.int64),
        provenance={"problem": "knee-fsm"},  # phase order and Table I bounds from the spec
    )


@pytest.fixture
def linear_problem() -> Callable[..., LinearProblem]:
    return make_linear


@pytest.fixture
def knee_tuples() -> Callable[..., TupleSet]:
    return make_knee_tuples
