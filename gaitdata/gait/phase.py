"""Gait phase: adaptive-frequency oscillators (paper eq. 2–3) and the linear heel-strike phase.

papers/rl-aan-gait-training-adhdp.txt, Sec. III-A: a pool of M adaptive frequency oscillators
(Righetti et al. 2009; the pool form of Ronsse et al. 2011) reconstructs the measured periodic
signal θ_m as

    θ̄(t) = θ_0 + Σ_{i=1..M} α_i sin φ_i(t)                                  (eq. 2)

and is driven by the error F = θ_m − θ̄ (explicit Euler, one step per sample of length ``dt``):

    φ̇_i = i·ω + ν_φ F cos φ_i / Σ|α|,   ω̇ = ν_ω F cos φ_1 / Σ|α|,
    α̇_i = η F sin φ_i,                  θ̇_0 = η F.

The phase of the dominant harmonic φ_1 is the gait phase; the phase alignment of eq. (3),
φ_a = mod(φ_1 − φ_e, 2π), nulls the phase at each heel strike: at a heel strike the target offset
becomes φ_1 there, and φ_e relaxes to it smoothly (first order, time constant ``tau_align_s``,
along the shortest way round the circle). Phases are in rad.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError

__all__ = [
    "AdaptiveOscillatorBank",
    "AdaptiveOscillatorPool",
    "linear_phase",
    "oscillator_phase",
    "wrap_to_pi",
]

TWO_PI = 2.0 * math.pi


def wrap_to_pi(x: ArrayLike) -> NDArray[np.float64]:
    """Angles (rad) wrapped to [-π, π)."""
    a = np.asarray(x, dtype=np.float64)
    return np.asarray((a + math.pi) % TWO_PI - math.pi, dtype=np.float64)


def _wrap(x: float) -> float:
    return (x + math.pi) % TWO_PI - math.pi


class AdaptiveOscillatorPool:
    """Causal gait-phase estimator of eq. (2)–(3), one sample at a time.

    Parameters (keyword-only): ``m`` oscillators (6, as in the paper); ``freq_hz`` initial stride
    frequency; ``nu_phi``, ``nu_omega``, ``eta`` the phase, frequency and amplitude gains;
    ``tau_align_s`` the time constant of the heel-strike phase alignment.

    :meth:`update` returns the aligned phase φ_a in [0, 2π). State: ``phi`` (m,) rad, ``omega``
    rad/s, ``alpha`` (m,), ``theta0``, ``phi_e`` rad.
    """

    def __init__(
        self,
        *,
        m: int = 6,
        freq_hz: float = 1.0,
        nu_phi: float | None = None,
        nu_omega: float = 20.0,
        eta: float = 2.0,
        tau_align_s: float = 0.5,
    ) -> None:
        problems = []
        if m < 1:
            problems.append(f"m: expected at least one oscillator, got {m!r}")
        if not freq_hz > 0:
            problems.append(f"freq_hz: expected a positive stride frequency in Hz, got {freq_hz!r}")
        if nu_omega < 0 or eta < 0 or (nu_phi is not None and nu_phi < 0):
            problems.append("nu_phi, nu_omega, eta: expected non-negative gains")
        if not tau_align_s > 0:
            problems.append(
                f"tau_align_s: expected a positive time constant in s, got {tau_align_s!r}"
            )
        if problems:
            raise ConfigError(problems)
        self.m = int(m)
        self.nu_omega = float(nu_omega)
        self.nu_phi = float(nu_phi) if nu_phi is not None else math.sqrt(2.0 * nu_omega)
        self.eta = float(eta)
        self.tau_align_s = float(tau_align_s)
        self.omega = TWO_PI * float(freq_hz)
        self.phi = [0.0] * self.m
        self.alpha = [1e-3] * self.m
        self.theta0 = 0.0
        self.phi_e = 0.0
        self._target_e: float | None = None
        self._started = False

    def estimate(self) -> float:
        """θ̄ of eq. (2) for the current state."""
        return self.theta0 + sum(a * math.sin(p) for a, p in zip(self.alpha, self.phi, strict=True))

    def update(self, sample: float, dt: float, heel_strike: bool = False) -> float:
        """Advance by one sample ``sample`` (θ_m) of length ``dt`` s; returns φ_a in [0, 2π)."""
        if not self._started:
            self.theta0 = float(sample)
            self._started = True
        f = float(sample) - self.estimate()
        norm = sum(abs(a) for a in self.alpha) or 1e-12
        c1 = math.cos(self.phi[0])
        for i in range(self.m):
            p = self.phi[i]
            self.alpha[i] += dt * self.eta * f * math.sin(p)
            self.phi[i] = (
                p + dt * ((i + 1) * self.omega + self.nu_phi * f * math.cos(p) / norm)
            ) % TWO_PI
        self.omega = max(1e-3, self.omega + dt * self.nu_omega * f * c1 / norm)
        self.theta0 += dt * self.eta * f
        if heel_strike:
            self._target_e = self.phi[0]
        if self._target_e is not None:
            gain = 1.0 - math.exp(-dt / self.tau_align_s)
            self.phi_e = (self.phi_e + gain * _wrap(self._target_e - self.phi_e)) % TWO_PI
        return (self.phi[0] - self.phi_e) % TWO_PI  # eq. (3)

    @property
    def freq_hz(self) -> float:
        """Current stride-frequency estimate ω/2π in Hz."""
        return self.omega / TWO_PI


class AdaptiveOscillatorBank:
    """E independent :class:`AdaptiveOscillatorPool` estimators advanced in lock step (numpy).

    The same equations, gains and order of operations as the pool (one per walker of a batched
    simulator); :meth:`update` takes ``samples`` (E,), ``dt`` s and ``heel_strike`` (E,) bool and
    returns φ_a (E,) in [0, 2π). State arrays: ``phi`` (E, m), ``omega`` (E,), ``alpha`` (E, m),
    ``theta0`` (E,), ``phi_e`` (E,). ``freq_hz`` may be a scalar or (E,).
    """

    def __init__(
        self,
        n: int,
        *,
        m: int = 6,
        freq_hz: float | ArrayLike = 1.0,
        nu_phi: float | None = None,
        nu_omega: float = 20.0,
        eta: float = 2.0,
        tau_align_s: float = 0.5,
    ) -> None:
        f = np.broadcast_to(np.asarray(freq_hz, dtype=np.float64), (int(n),)).copy()
        if n < 1:
            raise ConfigError(f"n: expected at least one estimator, got {n!r}")
        if np.any(~(f > 0)):
            raise ConfigError("freq_hz: expected positive stride frequencies in Hz")
        # validates the gains exactly as the scalar pool does
        ref = AdaptiveOscillatorPool(m=m, freq_hz=float(f[0]), nu_phi=nu_phi, nu_omega=nu_omega,
                                     eta=eta, tau_align_s=tau_align_s)
        self.n, self.m = int(n), ref.m
        self.nu_omega, self.nu_phi, self.eta, self.tau_align_s = (
            ref.nu_omega, ref.nu_phi, ref.eta, ref.tau_align_s)
        self.omega = TWO_PI * f
        self.phi = np.zeros((self.n, self.m))
        self.alpha = np.full((self.n, self.m), 1e-3)
        self.theta0 = np.zeros(self.n)
        self.phi_e = np.zeros(self.n)
        self._target_e = np.zeros(self.n)
        self._has_target = np.zeros(self.n, dtype=bool)
        self._started = False
        self._harm = np.arange(1, self.m + 1, dtype=np.float64)

    def estimate(self) -> NDArray[np.float64]:
        """θ̄ of eq. (2) per estimator, (E,)."""
        return np.asarray(self.theta0 + np.sum(self.alpha * np.sin(self.phi), axis=1))

    def update(
        self, samples: ArrayLike, dt: float, heel_strike: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Advance every estimator by one sample; returns φ_a (E,) in [0, 2π) (eq. 3)."""
        x = np.asarray(samples, dtype=np.float64)
        if not self._started:
            self.theta0 = x.copy()
            self._started = True
        p = self.phi
        sin_p, cos_p = np.sin(p), np.cos(p)
        f = x - (self.theta0 + (self.alpha * sin_p).sum(axis=1))
        norm = np.abs(self.alpha).sum(axis=1)
        norm[norm == 0.0] = 1e-12
        c1 = cos_p[:, 0]
        self.alpha = self.alpha + (dt * self.eta) * f[:, None] * sin_p
        self.phi = (p + dt * (self._harm[None, :] * self.omega[:, None]
                              + self.nu_phi * f[:, None] * cos_p / norm[:, None])) % TWO_PI
        self.omega = np.maximum(1e-3, self.omega + dt * self.nu_omega * f * c1 / norm)
        self.theta0 = self.theta0 + dt * self.eta * f
        if heel_strike is not None:
            hs = np.asarray(heel_strike, dtype=bool)
            self._target_e = np.where(hs, self.phi[:, 0], self._target_e)
            self._has_target |= hs
        gain = 1.0 - math.exp(-dt / self.tau_align_s)
        moved = (self.phi_e + gain * wrap_to_pi(self._target_e - self.phi_e)) % TWO_PI
        self.phi_e = np.where(self._has_target, moved, self.phi_e)
        return np.asarray((self.phi[:, 0] - self.phi_e) % TWO_PI)

    @property
    def freq_hz(self) -> NDArray[np.float64]:
        """Current stride-frequency estimates ω/2π in Hz, (E,)."""
        return np.asarray(self.omega / TWO_PI)


def oscillator_phase(
    signal: ArrayLike,
    dt: float,
    heel_strike: ArrayLike | None = None,
    **kwargs: float,
) -> NDArray[np.float64]:
    """Batch run of :class:`AdaptiveOscillatorPool` (same numbers as calling ``update`` per sample).

    ``signal`` (n,) the measured joint angle; ``heel_strike`` (n,) bool flags (a heel strike in the
    sample) or ``None``; keyword arguments go to the pool. Returns φ_a (n,) in rad, [0, 2π).
    """
    x = np.asarray(signal, dtype=np.float64)
    hs = (
        np.zeros(x.size, dtype=bool) if heel_strike is None else np.asarray(heel_strike, dtype=bool)
    )
    if hs.shape != x.shape:
        raise ConfigError(f"heel_strike: expected shape {x.shape} like the signal, got {hs.shape}")
    pool = AdaptiveOscillatorPool(**kwargs)  # type: ignore[arg-type]
    out = np.empty(x.size)
    for k in range(x.size):
        out[k] = pool.update(float(x[k]), dt, bool(hs[k]))
    return out


def linear_phase(n_frames: int, fps: float, heel_strike_s: ArrayLike) -> NDArray[np.float64]:
    """Offline phase, rising linearly from 0 to 2π between heel strikes; shape (n_frames,).

    Frame ``k`` is at ``k / fps`` s; frames before the first or after the last heel strike (no
    complete cycle) are NaN.
    """
    t = np.arange(int(n_frames)) / float(fps)
    hs = np.sort(np.asarray(heel_strike_s, dtype=np.float64).ravel())
    out = np.full(t.size, np.nan)
    if hs.size < 2:
        return out
    k = np.searchsorted(hs, t, side="right") - 1
    ok = (k >= 0) & (k < hs.size - 1)
    kk = k[ok]
    out[ok] = TWO_PI * (t[ok] - hs[kk]) / (hs[kk + 1] - hs[kk])
    return out
