"""Known answers for the knee-prosthesis problem constants (Table I, Winter target points)."""

from __future__ import annotations

import math

import numpy as np

from replay.systems.knee_fsm import problem as knee
from replay.systems.knee_fsm import targets


def test_table_i_in_si_units() -> None:
    # Table I: SWF K in [-0.01, 0.01] N·m/deg, θe in [-2, 2] deg, B in [-0.001, 0.001] N·m·s/deg
    b = knee.action_bounds("SWF")
    assert b.shape == (3, 2)
    np.testing.assert_allclose(b[0], [-0.01 * 180 / math.pi, 0.01 * 180 / math.pi])
    np.testing.assert_allclose(b[1], [-0.001 * 180 / math.pi, 0.001 * 180 / math.pi])
    np.testing.assert_allclose(b[2], [-2 * math.pi / 180, 2 * math.pi / 180])
    assert len(knee.ACTION_NAMES) == 12 and knee.ACTION_NAMES[0] == "STF.stiffness_nm_per_rad"


def test_winter_target_points_known_answer() -> None:
    tp = targets.target_points()
    deg = np.rad2deg(tp[:, 0])
    # Winter, natural cadence: stance peak 21.67° at 14 %, stance minimum 7.72° at 40 %,
    # swing peak 64.86° at 72 %, swing-extension minimum ≈ 0.5° near 98 %
    np.testing.assert_allclose(deg[:3], [21.67, 7.72, 64.86], atol=0.1)
    assert -0.5 < deg[3] < 0.6
    np.testing.assert_allclose(tp[:3, 1], [0.14, 0.40, 0.72], atol=0.01)
    assert 0.96 < tp[3, 1] < 0.99


def test_control_points_follow_logged_phase() -> None:
    t = np.linspace(0, 1, 100, endpoint=False)
    q = np.sin(2 * np.pi * t)
    phase = (t * 4).astype(np.int64)  # four equal phases
    cp = targets.control_points(t, q, 0.6, phase=phase)
    assert cp[0, 1] == t[24]  # max of the first quarter at its end
    assert cp[1, 0] == q[49]  # min of the second quarter at its end
    assert np.isclose(cp[3, 0], -1.0, atol=1e-2)
