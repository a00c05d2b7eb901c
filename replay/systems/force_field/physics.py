"""``force-field``: assist-as-needed upper-limb training in a radial force field (the physics core).

papers/bayesian-optimization-aan-upper-limb.txt. A planar end-effector robot (the M2) carries the
hand along the reference trajectory — two semicircles of radius r = 0.1 m through P1 (0.1, 0.2),
P2 (0.2, 0.3), P3 (0.3, 0.2), P4 (0.4, 0.1), P5 (0.5, 0.2); a trial ends when the handle passes
x = 0.5 m (sec. 2.2, 3.3.1). Everything is vectorised over E simulated subjects in lock step.

Robot and field, per time step dt (SI throughout):

- handle m·v̇ = F_h + f_a + F_comp − F_f − b·v, ṗ = v (semi-implicit Euler); the quasi-static
  eq. 2–3 of the paper holds because the motion is slow (≈ 0.02 m/s), the small mass m only makes
  the integration well posed;
- force field (eq. 1): f_a = f_max [1 − exp(−(10·|Δd| / λ)²)] along the radius towards the
  trajectory, Δd the radial deviation from the active semicircle; λ ∈ [0.1, 1.0];
- friction per axis (eq. 4–5, Stribeck): F(v) = F_C + (F_S − F_C)·exp(−|v/v_s|^δ_s) against the
  motion when |v| > v_eps; when stuck (|v| ≤ v_eps) it cancels the external force up to F_S;
  v_s = 0.1 m/s and δ_s ∈ [0.5, 1] as in the paper;
- friction compensation F_comp: the robot's fitted model of eq. 5 (``comp_fraction`` of the true
  friction, so a residual remains) along the measured velocity.

Subject (one row of :class:`Subjects`): drives along the path at the displayed pace v_ref with a
velocity controller (gain B_h), corrects the radial error with stiffness K_h(skill)·e (e: the
trial's engagement), and adds motor noise (Ornstein–Uhlenbeck force, σ(skill)) — the main source
of trajectory error. Engagement e(λ) peaks at the subject's challenge point λ_c and falls as
assistance rises (λ below λ_c: slacking, width w_slack) and, more slowly, when the field is too
weak to help (λ above λ_c: frustration, width 1.5·w_slack); it varies from trial to trial
(log-normal, ``engagement_noise``). ``lambda_dependence`` α ∈ [0, 1] mixes the curve with its
own mean over λ ∈ [0.1, 1]: g ← α·g(λ) + (1 − α)·ḡ; the default α = 1 is the inverted U above,
α = 0 the *control population* (same subjects, same mean engagement, none of it depending on λ,
so no choice of λ trains better than another). Motor learning: after every trial
skill ← skill + η·e·(1 − skill), so engaged practice improves control (less noise, stiffer
correction, less wasted work). The force sensor reads F_h with noise; the smoothed force
f̂_h (moving average over ``smooth_s``) enters the engagement estimate, as in the paper.

Per trial, exactly by eq. 6–10:

- EG = ∫ |f̂_hx| dx + ∫ |f̂_hy| dy   (eq. 6–7: the work done by the subject; on the reference path
  every piece of eq. 7 is monotone in its variable, so its oriented limits are |dx|, |dy|),
- TE = (1 / 2πr) ∫ |y_s − y_d| dx   (eq. 8, y_d the reference's y at the handle's x; |dx|),
- J = EG − β·TE                      (eq. 10, β in J/m; the paper leaves β open).

The subject's *true optimum* is the λ maximising the expected J (averaged over noise, learning
frozen), found on a grid by :meth:`ForceFieldBatch.expected_j`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.options import refuse, unknown_keys
from replay.systems.force_field.problem import GUIDE_POINTS_M, LAMBDA_RANGE, RADIUS_M

__all__ = [
    "GUIDE_POINTS_M",
    "LAMBDA_RANGE",
    "RADIUS_M",
    "ForceFieldBatch",
    "ForceFieldConfig",
    "Subjects",
    "TrialResult",
    "assistive_force",
    "desired_y",
    "stribeck_friction",
    "stribeck_magnitude",
]

_C1 = np.array([0.2, 0.2])
_C2 = np.array([0.4, 0.2])
_PATH_LEN = 2.0 * math.pi * RADIUS_M


@dataclass(frozen=True)
class ForceFieldConfig:
    """Robot, field, subject-population and metric constants (SI)."""

    dt_s: float = 0.02
    max_trial_s: float = 90.0
    mass_kg: float = 2.0
    robot_damping_ns_per_m: float = 10.0
    f_max_n: float = 8.0
    coulomb_n: float = 2.5
    stiction_n: float = 3.5
    stribeck_velocity_m_s: float = 0.1
    stribeck_exponent: float = 0.75
    stuck_velocity_m_s: float = 1e-4
    comp_fraction: float = 0.7
    v_ref_m_s: float = 0.02
    pace_gain_n_per_m: float = 300.0
    drive_gain_ns_per_m: float = 60.0
    k_h_min_n_per_m: float = 300.0
    k_h_max_n_per_m: float = 600.0
    noise_min_n: float = 1.0
    noise_max_n: float = 3.0
    noise_tau_s: float = 0.4
    sensor_noise_n: float = 0.3
    smooth_s: float = 0.1
    beta_j_per_m: float = 100.0
    engagement_floor: float = 0.25
    engagement_noise: float = 0.12
    lambda_dependence: float = 1.0
    skill_range: tuple[float, float] = (0.2, 0.5)
    challenge_range: tuple[float, float] = (0.3, 0.85)
    slack_width_range: tuple[float, float] = (0.15, 0.3)
    learning_rate_range: tuple[float, float] = (0.008, 0.02)

    def __post_init__(self) -> None:
        problems = []
        for f in fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            if any(not math.isfinite(float(x)) or float(x) < 0 for x in vals):
                problems.append(f"force-field: {f.name} must be finite and >= 0, got {v!r}")
            if isinstance(v, tuple) and (len(v) != 2 or v[0] > v[1]):
                problems.append(f"force-field: {f.name} must be (low, high), got {v!r}")
        for name in ("dt_s", "mass_kg", "v_ref_m_s", "stribeck_velocity_m_s", "smooth_s",
                     "noise_tau_s"):
            if float(getattr(self, name)) <= 0:
                problems.append(f"force-field: {name} must be > 0, got {getattr(self, name)!r}")
        if not 0.5 <= self.stribeck_exponent <= 1.0:
            problems.append("force-field: stribeck_exponent must be in [0.5, 1] (sec. 2.3), got "
                            f"{self.stribeck_exponent!r}")
        if self.lambda_dependence > 1.0:
            problems.append("force-field: lambda_dependence must be in [0, 1] (1: the inverted U, "
                            f"0: engagement independent of λ), got {self.lambda_dependence!r}")
        if self.stiction_n < self.coulomb_n:
            problems.append("force-field: stiction_n must be >= coulomb_n")
        if problems:
            raise ConfigError(problems)

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> ForceFieldConfig:
        """A config from a mapping (``--sim-config`` / ``--set``); unknown keys are an error."""
        known = {f.name: f for f in fields(cls)}
        refuse(unknown_keys("force-field", sorted(values), known, noun="setting",
                            expected="expected one of", order=False))
        clean: dict[str, Any] = {}
        for k, v in values.items():
            clean[k] = tuple(float(x) for x in v) if isinstance(v, list | tuple) else float(v)
        return replace(cls(), **clean)


@dataclass
class Subjects:
    """A simulated population, one entry per subject, (E,) each.

    ``skill`` ∈ (0, 1) motor ability (changes with learning), ``challenge`` λ_c the engagement
    peak, ``slack_width`` the engagement curve's width below λ_c, ``learning_rate`` η.
    """

    skill: NDArray[np.float64]
    challenge: NDArray[np.float64]
    slack_width: NDArray[np.float64]
    learning_rate: NDArray[np.float64]
    ids: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @classmethod
    def sample(cls, n: int, seed: int, config: ForceFieldConfig | None = None,
               ids: NDArray[np.int64] | None = None) -> Subjects:
        """``n`` subjects; subject ``id``'s parameters depend only on (``seed``, id)."""
        cfg = config or ForceFieldConfig()
        ids_arr = np.arange(n, dtype=np.int64) if ids is None else np.asarray(ids, np.int64)
        rows = []
        for i in ids_arr:
            rng = np.random.default_rng([seed, 0x5B1, int(i)])
            rows.append((rng.uniform(*cfg.skill_range), rng.uniform(*cfg.challenge_range),
                         rng.uniform(*cfg.slack_width_range),
                         rng.uniform(*cfg.learning_rate_range)))
        a = np.array(rows, dtype=np.float64).reshape(-1, 4)
        return cls(a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy(), a[:, 3].copy(), ids_arr)

    def __len__(self) -> int:
        return int(self.skill.shape[0])

    def copy(self) -> Subjects:
        return Subjects(self.skill.copy(), self.challenge.copy(), self.slack_width.copy(),
                        self.learning_rate.copy(), self.ids.copy())

    def take(self, index: NDArray[np.int64]) -> Subjects:
        return Subjects(self.skill[index], self.challenge[index], self.slack_width[index],
                        self.learning_rate[index], self.ids[index])


@dataclass
class TrialResult:
    """One trial per subject: EG (J), TE (m), J, engagement, duration (s), all (E,); with
    ``trace`` the handle path (T, E, 2) m, the smoothed subject force (T, E, 2) N and λ."""

    eg_j: NDArray[np.float64]
    te_m: NDArray[np.float64]
    j: NDArray[np.float64]
    engagement: NDArray[np.float64]
    duration_s: NDArray[np.float64]
    finished: NDArray[np.bool_]
    trace: dict[str, NDArray[np.float64]] | None = None


def desired_y(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """The reference trajectory's y at x (m): the upper semicircle on [0.1, 0.3], the lower on
    [0.3, 0.5]; x is clipped to [0.1, 0.5]."""
    xc = np.clip(x, 0.1, 0.5)
    upper = 0.2 + np.sqrt(np.maximum(RADIUS_M**2 - (xc - 0.2) ** 2, 0.0))
    lower = 0.2 - np.sqrt(np.maximum(RADIUS_M**2 - (xc - 0.4) ** 2, 0.0))
    out: NDArray[np.float64] = np.where(xc <= 0.3, upper, lower)
    return out


def assistive_force(
    dd_m: NDArray[np.float64], lam: NDArray[np.float64], f_max_n: float
) -> NDArray[np.float64]:
    """Eq. 1: the field's force magnitude f_max [1 − exp(−(10|Δd|/λ)²)] (N), towards the path."""
    out: NDArray[np.float64] = f_max_n * (1.0 - np.exp(-((10.0 * np.abs(dd_m) / lam) ** 2)))
    return out


def stribeck_magnitude(v: NDArray[np.float64], cfg: ForceFieldConfig) -> NDArray[np.float64]:
    """Eq. 5: F(v) = F_C + (F_S − F_C)·exp(−|v/v_s|^δ_s), N (per axis)."""
    out: NDArray[np.float64] = cfg.coulomb_n + (cfg.stiction_n - cfg.coulomb_n) * np.exp(
        -np.abs(v / cfg.stribeck_velocity_m_s) ** cfg.stribeck_exponent
    )
    return out


def stribeck_friction(
    v: NDArray[np.float64], f_ext: NDArray[np.float64], cfg: ForceFieldConfig
) -> NDArray[np.float64]:
    """Eq. 4–5 per axis: the friction force (N, acting on the handle, opposing motion).

    Moving (|v| > v_eps): −sgn(v)·F(v), F(v) = F_C + (F_S − F_C)exp(−|v/v_s|^δ_s). Stuck: it
    cancels the external force ``f_ext`` if |F_e| < F_S, else −F_S·sgn(F_e).
    """
    fv = stribeck_magnitude(v, cfg)
    moving = np.abs(v) > cfg.stuck_velocity_m_s
    stuck = np.where(np.abs(f_ext) < cfg.stiction_n, -f_ext,
                     -cfg.stiction_n * np.sign(f_ext))
    out: NDArray[np.float64] = np.where(moving, -np.sign(v) * fv, stuck)
    return out


def _path_frame(
    p: NDArray[np.float64], seg2: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Radial deviation Δd (E,), unit vector towards the path (E, 2), tangent (E, 2) in the
    direction of travel, and the angle-based progress (E,) ∈ [0, 2πr]."""
    c = np.where(seg2[:, None], _C2, _C1)
    rel = p - c
    dist = np.maximum(np.linalg.norm(rel, axis=1), 1e-9)
    radial = rel / dist[:, None]
    dd = dist - RADIUS_M
    towards = -np.sign(dd)[:, None] * radial
    # segment 1 runs clockwise over the top, segment 2 counter-clockwise under
    tangent = np.where(seg2[:, None], np.column_stack([-radial[:, 1], radial[:, 0]]),
                       np.column_stack([radial[:, 1], -radial[:, 0]]))
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    theta1 = np.where(theta > -0.5 * math.pi, theta, theta + 2 * math.pi)  # start P1 at ±π
    s1 = RADIUS_M * (math.pi - np.clip(theta1, 0.0, math.pi))
    theta2 = np.mod(theta, 2 * math.pi)
    theta2 = np.where(theta2 < 0.5 * math.pi, theta2 + 2 * math.pi, theta2)  # past P5: > 2π
    s2 = math.pi * RADIUS_M + RADIUS_M * (np.clip(theta2, math.pi, 2.5 * math.pi) - math.pi)
    return dd, towards, tangent, np.where(seg2, s2, s1)


class ForceFieldBatch:
    """E subjects training in lock step; see the module docstring.

    ``run_trial(lam)`` runs one trial for every subject at stiffness ``lam`` (E,) (``None``:
    the transparent condition, no field) and applies motor learning afterwards.
    """

    def __init__(self, subjects: Subjects, *, seed: int = 0,
                 config: ForceFieldConfig | None = None) -> None:
        self.config = config or ForceFieldConfig()
        self.subjects = subjects.copy()
        self.rng = np.random.default_rng([seed, 0xF0F])
        self.trials_done = 0

    def __len__(self) -> int:
        return len(self.subjects)

    def engagement_curve(self, lam: NDArray[np.float64]) -> NDArray[np.float64]:
        """Mean engagement e(λ) ∈ [floor, 1] per subject: (E,) for λ (E,) (``inf``: no field →
        the frustration limit)."""
        cfg, s = self.config, self.subjects
        lam_c = np.minimum(lam, 10.0)
        width = np.where(lam_c < s.challenge, s.slack_width, 1.5 * s.slack_width)
        g = np.exp(-0.5 * ((lam_c - s.challenge) / width) ** 2)
        alpha = cfg.lambda_dependence
        if alpha < 1.0:  # the control population: the subject's mean over λ, mixed in
            g = alpha * g + (1.0 - alpha) * self._mean_curve()
        out: NDArray[np.float64] = cfg.engagement_floor + (1 - cfg.engagement_floor) * g
        return out

    def _mean_curve(self) -> NDArray[np.float64]:
        """Each subject's inverted-U g(λ) averaged over λ ∈ [0.1, 1] (101 points), (E,)."""
        s = self.subjects
        grid = np.linspace(LAMBDA_RANGE[0], LAMBDA_RANGE[1], 101)[None, :]
        c, w = s.challenge[:, None], s.slack_width[:, None]
        width = np.where(grid < c, w, 1.5 * w)
        out: NDArray[np.float64] = np.exp(-0.5 * ((grid - c) / width) ** 2).mean(axis=1)
        return out

    def run_trial(self, lam: NDArray[np.float64] | None, *, learn: bool = True,
                  trace: bool = False, noise: bool = True,
                  rng: np.random.Generator | None = None) -> TrialResult:
        """One trial for every subject; see the class docstring. ``lam`` (E,) in [0.1, 1]."""
        cfg, s = self.config, self.subjects
        n = len(s)
        rng = rng or self.rng
        field_on = lam is not None
        lam_a = (np.full(n, np.inf) if lam is None
                 else np.asarray(lam, dtype=np.float64).reshape(n))
        if field_on and (np.any(lam_a < LAMBDA_RANGE[0] - 1e-9) or np.any(lam_a > 10.0)):
            raise ConfigError(f"force-field: lambda must be in [0.1, 1.0] (eq. 9), got {lam_a}")
        # transparent trials (no field, sec. 3.3.2): the subject does all the work, e = 1
        e_mean = self.engagement_curve(lam_a) if field_on else np.ones(n)
        e = e_mean * (np.exp(cfg.engagement_noise * rng.normal(size=n)) if noise else 1.0)
        e = np.clip(e, 0.05, 1.0)
        k_h = cfg.k_h_min_n_per_m + (cfg.k_h_max_n_per_m - cfg.k_h_min_n_per_m) * s.skill
        sigma = cfg.noise_max_n - (cfg.noise_max_n - cfg.noise_min_n) * s.skill
        dt = cfg.dt_s
        steps = round(cfg.max_trial_s / dt)
        win = max(1, round(cfg.smooth_s / dt))
        p = np.tile(GUIDE_POINTS_M[0], (n, 1)).astype(np.float64)
        v = np.zeros((n, 2))
        ou = np.zeros((n, 2))
        seg2 = np.zeros(n, dtype=bool)
        done = np.zeros(n, dtype=bool)
        duration = np.full(n, cfg.max_trial_s)
        eg = np.zeros(n)
        te = np.zeros(n)
        buf = np.zeros((win, n, 2))
        buf_sum = np.zeros((n, 2))
        a_ou = math.exp(-dt / cfg.noise_tau_s)
        b_ou = math.sqrt(1 - a_ou * a_ou)
        corr_gain = (e * k_h)[:, None]
        sigma_b = (sigma * b_ou)[:, None]
        f_max = cfg.f_max_n
        inv_lam2 = (100.0 / lam_a**2)[:, None] if field_on else None
        comp = cfg.comp_fraction
        pts: list[NDArray[np.float64]] = []
        frc: list[NDArray[np.float64]] = []
        chunk = 128
        noise_ou = noise_sensor = np.zeros((chunk, n, 2))
        for k in range(steps):
            if noise and k % chunk == 0:  # noise drawn in blocks: fewer calls per step
                noise_ou = rng.normal(size=(chunk, n, 2))
                noise_sensor = rng.normal(scale=cfg.sensor_noise_n, size=(chunk, n, 2))
            dd, towards, tangent, prog = _path_frame(p, seg2)
            seg2 |= ((prog >= math.pi * RADIUS_M * 0.995) & (p[:, 0] > 0.25)) | (p[:, 0] > 0.35)
            if noise:
                ou = a_ou * ou + noise_ou[k % chunk]
            # the subject: keep the displayed pace along the tangent, correct the radial error
            # (engagement-scaled), motor noise
            v_t = np.einsum("ij,ij->i", v, tangent)
            drive = (cfg.pace_gain_n_per_m * np.clip(cfg.v_ref_m_s * (k * dt) + 0.005 - prog,
                                                     -0.01, 0.02)
                     + cfg.drive_gain_ns_per_m * (cfg.v_ref_m_s - v_t))
            add = np.abs(dd)[:, None]
            f_h = drive[:, None] * tangent + (corr_gain * add) * towards + sigma_b * ou
            f_ext = f_h - cfg.robot_damping_ns_per_m * v
            if inv_lam2 is not None:  # eq. 1, towards the path
                f_ext += (f_max * (1.0 - np.exp(-(add * add) * inv_lam2))) * towards
            moving = np.abs(v) > cfg.stuck_velocity_m_s
            fv = stribeck_magnitude(v, cfg)
            # compensation (the robot's model, a fraction of eq. 5) and the true friction, eq. 4
            f_ext += comp * fv * np.sign(v) * moving
            f_fr = np.where(moving, -np.sign(v) * fv,
                            -np.clip(f_ext, -cfg.stiction_n, cfg.stiction_n))
            v_new = v + (dt / cfg.mass_kg) * (f_ext + f_fr)
            # friction cannot reverse the motion within a step: stop at zero instead
            v_new[(np.sign(v_new) != np.sign(v)) & moving] = 0.0
            v_new[done] = 0.0
            p_new = p + dt * v_new
            # force sensor (noisy) and its moving average f̂_h over the last `win` samples
            meas = f_h + noise_sensor[k % chunk] if noise else f_h
            buf_sum += meas - buf[k % win]
            buf[k % win] = meas
            f_hat = buf_sum / min(k + 1, win)
            dpos = np.abs(p_new - p)
            live = ~done
            eg += live * np.einsum("ij,ij->i", np.abs(f_hat), dpos)
            xm = 0.5 * (p_new[:, 0] + p[:, 0])
            te += live * np.abs(0.5 * (p_new[:, 1] + p[:, 1]) - desired_y(xm)) * dpos[:, 0]
            if trace:
                pts.append(p_new.copy())
                frc.append(f_hat.copy())
            p, v = p_new, v_new
            finish = live & seg2 & ((p[:, 0] > GUIDE_POINTS_M[4, 0]) | (prog >= _PATH_LEN))
            if finish.any():
                duration[finish] = (k + 1) * dt
                done |= finish
                if done.all():
                    break
        te /= _PATH_LEN
        beta = cfg.beta_j_per_m
        result = TrialResult(eg_j=eg, te_m=te, j=eg - beta * te, engagement=e,
                             duration_s=duration, finished=done.copy())
        if trace:
            result.trace = {"position_m": np.array(pts), "force_n": np.array(frc),
                            "lambda": lam_a.copy()}
        if learn:
            s.skill = s.skill + s.learning_rate * e * (1.0 - s.skill)
            self.trials_done += 1
        return result

    def expected_j(self, grid: NDArray[np.float64], n_rep: int = 6,
                   seed: int = 0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Expected J per subject over ``grid`` (G,) λ values and its standard error, both (E, G):
        the mean of ``n_rep`` independent noisy trials per point, learning frozen (the
        subjects' current skill)."""
        n, g = len(self), grid.size
        rep = np.repeat(np.arange(n), g * n_rep)
        sub = self.subjects.take(rep)
        twin = ForceFieldBatch(sub, config=self.config)
        lam = np.tile(np.repeat(grid, n_rep), n)
        res = twin.run_trial(lam, learn=False, rng=np.random.default_rng([seed, 0xE1]))
        j = res.j.reshape(n, g, n_rep)
        se = j.std(axis=2, ddof=1) / np.sqrt(n_rep) if n_rep > 1 else np.full((n, g), np.nan)
        return j.mean(axis=2), se
