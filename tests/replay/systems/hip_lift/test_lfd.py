"""replay.systems.hip_lift.lfd: toe-off events and the time-normalised ξ of demonstrations."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from replay.systems.hip_lift.lfd import toe_off_times


def _foot(period_s: float, fps: float, n_cycles: int, phase0: float) -> np.ndarray:
    t = np.arange(int(n_cycles * period_s * fps)) / fps
    return 0.3 * np.cos(2.0 * np.pi * t / period_s + phase0)


def test_toe_offs_are_the_minima_of_the_forward_position() -> None:
    fps, period = 100.0, 1.1
    x = _foot(period, fps, 6, 0.0)
    to = toe_off_times(x, fps)
    # minima of cos at t = (k + 1/2) period
    expected = (np.arange(to.size) + 0.5) * period
    np.testing.assert_allclose(to, expected, atol=0.2 / fps)
    assert to.size == 6


@settings(max_examples=25)
@given(shift=st.integers(1, 80), period=st.floats(0.8, 1.4))
def test_toe_offs_shift_with_the_record(shift: int, period: float) -> None:
    fps = 100.0
    x = _foot(period, fps, 8, 0.3)
    a = toe_off_times(x, fps)
    b = toe_off_times(x[shift:], fps)
    kept = a[a > shift / fps + period / 2]
    later = b[b > period / 2] + shift / fps
    n = min(kept.size, later.size)
    np.testing.assert_allclose(later[:n], kept[:n], atol=1e-9)


def test_non_finite_frames_are_never_toe_offs() -> None:
    x = _foot(1.0, 100.0, 4, 0.0)
    x[140:160] = np.nan  # around the minimum at 1.5 s
    to = toe_off_times(x, 100.0)
    assert np.all(np.abs(to - 1.5) > 0.05)
    assert toe_off_times(np.zeros(5), 100.0).size == 0
