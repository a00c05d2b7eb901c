"""The ankle orthosis's target swing (eq. 4) with the generic per-cycle state (eq. 5) and cost
(eq. 6) of papers/rl-aan-gait-training-adhdp.txt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitdata.gait import cycle_state, stage_cost
from replay.systems.ankle_aan.targets import orthosis_target


def test_orthosis_target_eq4_and_state_eq5_cost_eq6() -> None:
    t = np.linspace(0, 1, 1001)
    # a natural pattern with a stance peak of 10 at 0.3 and a swing peak of 20 at 0.8
    nat = 10 * np.exp(-((t - 0.3) ** 2) / 0.005) + 20 * np.exp(-((t - 0.8) ** 2) / 0.005)
    tgt = orthosis_target(t, nat, sigma=0.06)
    k = 0.3 * (20.0 - 10.0)  # K = 30 % of the stance-to-swing peak difference
    assert tgt[800] - nat[800] == pytest.approx(k)
    assert tgt[200] - nat[200] == pytest.approx(k * math.exp(-(0.6**2) / (2 * 0.06**2)))
    s = cycle_state(t, nat, tgt)
    assert s[0] == pytest.approx(0.0, abs=1e-3) and s[1] == pytest.approx(-k, rel=1e-3)
    assert s[2] > 0
    assert stage_cost(np.array([1.0, 2.0, 3.0])) == pytest.approx(1 + 1.5 * 4 + 1.5 * 9)
    assert stage_cost(np.ones((5, 3))).shape == (5,)


def test_orthosis_target_adds_dorsiflexion_for_an_ankle_curve() -> None:
    # an ankle-like pattern: the stance peak (10) above the swing peak (4); eq. 4 still adds K > 0
    t = np.linspace(0, 1, 1001)
    nat = 10 * np.exp(-((t - 0.4) ** 2) / 0.005) + 4 * np.exp(-((t - 0.85) ** 2) / 0.005)
    tgt = orthosis_target(t, nat, sigma=0.06)
    assert tgt[850] - nat[850] == pytest.approx(0.3 * (10.0 - 4.0))
