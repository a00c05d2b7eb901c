"""Gait phase: the adaptive-oscillator estimator of eq. (2)–(3) on signals with a known phase, its
re-locking after a cadence change, causal == batch, and the linear heel-strike phase."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitdata.errors import ConfigError
from gaitdata.gait import AdaptiveOscillatorPool, linear_phase, oscillator_phase, wrap_to_pi
from gaitdata.gait.targets import normative_knee_curve

FPS = 100


def knee_walk(freqs_hz: np.ndarray, noise: float = 0.0, seed: int = 0):  # type: ignore[no-untyped-def]
    """Winter's knee curve driven by a known phase (cycles), heel strikes at whole cycles."""
    tf, q, _ = normative_knee_curve()
    cycles = np.cumsum(freqs_hz / FPS)
    frac = cycles % 1.0
    x = np.interp(frac, tf, q, period=1.0)
    x = x + np.random.default_rng(seed).normal(0.0, noise, x.size)
    hs = np.r_[False, np.floor(cycles[1:]) > np.floor(cycles[:-1])]
    return x, hs, 2 * math.pi * frac


def test_phase_error_after_convergence_and_relock_after_cadence_change() -> None:
    freqs = np.r_[np.full(3000, 1.0), np.full(3000, 1.25)]  # 30 s at 1 Hz, 30 s at 1.25 Hz
    x, hs, true = knee_walk(freqs, noise=np.deg2rad(1.0))
    est = oscillator_phase(x, 1.0 / FPS, hs)
    err = np.rad2deg(np.abs(wrap_to_pi(est - true)))
    # measured (1° noise): mean 0.58°, max 1.9° over 20–30 s; without noise 0.15° / 0.48°;
    # re-locked (max < 2° over 1 s) 6.5 s after the change; mean 0.64° over 10–30 s after it
    assert err[2000:3000].mean() < 1.5 and err[2000:3000].max() < 5.0
    # right after the cadence change the phase is off, then it re-locks within ~10 s
    assert err[3000:3300].max() > 5.0
    assert err[4000:6000].mean() < 1.5 and err[5000:6000].max() < 5.0
    pool = AdaptiveOscillatorPool()
    for k in range(x.size):
        pool.update(float(x[k]), 1.0 / FPS, bool(hs[k]))
    assert pool.freq_hz == pytest.approx(1.25, abs=0.02)  # measured 1.240 Hz (noisy input)


def test_causal_and_batch_give_the_same_numbers() -> None:
    x, hs, _ = knee_walk(np.full(800, 0.9))
    batch = oscillator_phase(x, 0.01, hs, m=4, tau_align_s=0.3)
    pool = AdaptiveOscillatorPool(m=4, tau_align_s=0.3)
    causal = np.array([pool.update(float(v), 0.01, bool(h)) for v, h in zip(x, hs, strict=True)])
    np.testing.assert_array_equal(batch, causal)
    assert np.all((batch >= 0) & (batch < 2 * math.pi))


def test_phase_is_null_at_heel_strike_after_alignment() -> None:
    x, hs, _ = knee_walk(np.full(4000, 1.1))
    est = oscillator_phase(x, 1.0 / FPS, hs)
    at_hs = wrap_to_pi(est[np.flatnonzero(hs)][-10:])
    # φ_a is nulled at the flagged sample; one sample of phase at 1.1 Hz is 4°
    assert np.all(np.abs(at_hs) < np.deg2rad(4.0))


def test_linear_phase_known_answer() -> None:
    ph = linear_phase(10, 10.0, [0.2, 0.6])
    # frames 2..5 lie in the cycle [0.2, 0.6): phase 0, π/2, π, 3π/2; others outside -> NaN
    np.testing.assert_allclose(ph[2:6], [0.0, math.pi / 2, math.pi, 3 * math.pi / 2])
    assert np.isnan(ph[:2]).all() and np.isnan(ph[6:]).all()
    assert np.isnan(linear_phase(5, 10.0, [0.1])).all()


def test_bad_oscillator_parameters() -> None:
    with pytest.raises(ConfigError) as ei:
        AdaptiveOscillatorPool(m=0, freq_hz=-1.0, tau_align_s=0.0)
    assert len(ei.value.problems) == 3
    with pytest.raises(ConfigError, match="heel_strike"):
        oscillator_phase(np.zeros(5), 0.01, np.zeros(4, dtype=bool))


def test_oscillator_bank_equals_independent_pools() -> None:
    from gaitdata.gait import AdaptiveOscillatorBank

    walks = [knee_walk(np.full(800, f), noise=np.deg2rad(0.5), seed=i)
             for i, f in enumerate((0.9, 1.0, 1.2))]
    freqs = np.array([0.8, 1.0, 1.1])
    bank = AdaptiveOscillatorBank(3, freq_hz=freqs, tau_align_s=0.3)
    pools = [AdaptiveOscillatorPool(freq_hz=float(f), tau_align_s=0.3) for f in freqs]
    for k in range(800):
        x = np.array([w[0][k] for w in walks])
        hs = np.array([w[1][k] for w in walks])
        got = bank.update(x, 1.0 / FPS, hs)
        want = [p.update(float(x[i]), 1.0 / FPS, bool(hs[i])) for i, p in enumerate(pools)]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(bank.freq_hz, [p.freq_hz for p in pools], rtol=1e-12)
    with pytest.raises(ConfigError, match="freq_hz"):
        AdaptiveOscillatorBank(2, freq_hz=[1.0, -1.0])
