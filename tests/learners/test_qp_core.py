"""``learners.qp.BoxQP`` at its edges, fast (the mutation group ``projection`` runs it): the
active-set codes from a cold cache, the largest size solved by enumeration, and the feasibility
tolerance 1e-9·(1 + |lo| + |hi|) (finite boxes; 1e-9 for a side at infinity) with the clip of a
minimiser accepted inside it. Known answers are computed here from the 2-D optimality
conditions of ``uᵀHu + 2uᵀx`` with ``H = [[2, 1], [1, 2]]``, ``G = I``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import learners.qp as qp
from gaitdata.errors import ConfigError
from learners.qp import MAX_EXACT_ACTIONS, BoxQP, patterns

H = np.array([[2.0, 1.0], [1.0, 2.0]])
G = np.eye(2)
INF = np.inf


def x_for(u_free: list[float]) -> np.ndarray:
    """The linear term whose unconstrained minimiser ``-H⁻¹x`` is ``u_free``, (1, 2)."""
    return -(H @ np.array(u_free)).reshape(1, 2)


def u1_given(u0: float, x: np.ndarray) -> float:
    """The minimising u1 once u0 is fixed: 2(H10 u0 + H11 u1) + 2 x1 = 0."""
    return float(-(x[0, 1] + H[1, 0] * u0) / H[1, 1])


def test_patterns_from_a_cold_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(qp, "_PATTERNS", {})
    np.testing.assert_array_equal(patterns(1), [[0], [1], [2]])
    p2 = patterns(2)
    np.testing.assert_array_equal(p2, [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2], [2, 0],
                                       [2, 1], [2, 2]])
    assert p2.dtype == np.int64
    p3 = patterns(3)
    assert p3.shape == (27, 3)
    np.testing.assert_array_equal(p3, list(itertools.product(range(3), repeat=3)))
    assert patterns(2) is p2  # cached


def test_seven_actions_are_solved_eight_refused() -> None:
    assert MAX_EXACT_ACTIONS == 7
    rng = np.random.default_rng(0)
    a = rng.normal(size=(7, 7))
    h7 = a @ a.T + 7.0 * np.eye(7)
    g7 = rng.normal(size=(7, 2))
    q = BoxQP(h7, g7, np.full(7, -0.1), np.full(7, 0.1))
    assert q.n_patterns == 3**7
    x = rng.normal(size=(3, 2))
    u = q.solve(x)
    assert u.shape == (3, 7) and np.all(np.abs(u) <= 0.1)
    with pytest.raises(ConfigError, match=r"supports at most 7 actions, got 8; use solver='cvxpy'"):
        BoxQP(np.eye(8), np.ones((8, 1)), np.zeros(8), np.ones(8))


def test_a_side_at_infinity_has_tolerance_1e_9() -> None:
    """Box u0 <= 0 (lo = -inf): the free minimiser 1.5e-9 beyond the bound is outside the
    tolerance 1e-9, so the answer is the bound's candidate (u1 re-optimised for u0 = 0)."""
    lo, hi = np.array([-INF, -INF]), np.array([0.0, INF])
    x = x_for([1.5e-9, 0.3])
    u = BoxQP(H, G, lo, hi).solve(x)
    np.testing.assert_allclose(u, [[0.0, u1_given(0.0, x)]], rtol=0, atol=1e-15)
    assert u1_given(0.0, x) - 0.3 == pytest.approx(7.5e-10, rel=1e-6)
    # 0.5e-9 beyond: inside the tolerance, the free minimiser is taken and clipped to the box
    x = x_for([0.5e-9, 0.3])
    np.testing.assert_allclose(BoxQP(H, G, lo, hi).solve(x), [[0.0, 0.3]], rtol=0, atol=1e-15)


@pytest.mark.parametrize("side", ["hi", "lo"])
def test_a_wide_finite_box_scales_the_tolerance_and_the_answer_is_clipped(side: str) -> None:
    """Box of width ~1e6 on u0: tolerance 1e-9·(1 + |lo| + |hi|) ~ 1e-3. The free minimiser
    0.5e-3 beyond the bound is accepted and clipped onto it (u1 stays the free one); 2e-3
    beyond, the bound's candidate wins (u1 re-optimised)."""
    if side == "hi":
        lo, hi, bound, out = np.array([-1e6, -INF]), np.array([0.5, INF]), 0.5, 1.0
    else:
        lo, hi, bound, out = np.array([-0.5, -INF]), np.array([1e6, INF]), -0.5, -1.0
    q = BoxQP(H, G, lo, hi)
    x = x_for([bound + out * 0.5e-3, 0.3])
    np.testing.assert_allclose(q.solve(x), [[bound, 0.3]], rtol=0, atol=1e-12)
    x = x_for([bound + out * 2e-3, 0.3])
    np.testing.assert_allclose(q.solve(x), [[bound, u1_given(bound, x)]], rtol=0, atol=1e-12)
    # far beyond: the bound's candidate (the exact KKT answer)
    x = x_for([bound + out * 0.3, 0.3])
    np.testing.assert_allclose(q.solve(x), [[bound, u1_given(bound, x)]], rtol=0, atol=1e-12)
