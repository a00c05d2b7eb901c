"""The requirement trace of a closed-loop report: every gate as a named requirement.

For each gate: its limit (in display units), where the limit comes from (the problem spec and its
paper, a simulator's own default, or the user's ``--set`` / ``--sim-config`` override), the worst
value measured over every episode, the margin to the limit (positive: inside; negative: breached)
and the episode / update / dimension where the worst value occurred. The worst value is chosen by
the *margin fraction* — the margin divided by a scale of the limit (the bound's magnitude for
``action_bounds`` and ``rate_limit``, the range's width for ``safe_range``, the limit's magnitude
for a signal range, the deadline for ``convergence``) — so that dimensions of different units
compare; per episode, that fraction is also the episode's margin metric.

Simulator gates: a gate object with a ``limit_*`` parameter whose metrics name one of the recorded
per-cycle signals (the knee's ``torque_limit``: ``limit_nm`` against ``peak_torque_nm``) is
traced as an upper limit on that signal; any other simulator gate is traced from its violations
only (worst = the largest breach; no margin when it passed).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.problems import Dim, ProblemSpec
from replay.gates import Gate, GateResult, Trajectories, convergence_updates

__all__ = ["Requirement", "requirement_trace"]

Array = NDArray[np.float64]


@dataclass
class Requirement:
    """One gate as a requirement (see the module doc). Values in display units of ``unit``;
    ``episode_margin_fraction`` (E,) the per-episode margin fraction (NaN where not measured)."""

    name: str
    passed: bool
    requirement: str
    limit: str
    source: str
    what: str | None = None
    unit: str | None = None
    worst_value: float | None = None
    limit_value: float | None = None
    margin: float | None = None
    margin_fraction: float | None = None
    episode: int | None = None
    update: int | None = None
    episode_margin_fraction: list[float] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["episode_margin_fraction"] = [
            None if not np.isfinite(v) else float(v) for v in self.episode_margin_fraction
        ]
        return d


@dataclass
class _Worst:
    frac: Array  # (E,) per-episode smallest margin fraction
    e: int
    k: int | None
    what: str
    value: float
    limit: float
    margin: float
    dim: Dim | None


def _pick(frac: Array, value: Array, limit: Array, margin: Array, dims: Sequence[Dim] | None,
          names: Sequence[str], update_offset: int) -> _Worst | None:
    """The worst element of ``frac`` (E, K, n): per-episode minima and the global argmin."""
    if frac.size == 0:
        return None
    # within the gates' float slack of a limit counts as at the limit (margin 0)
    tiny = np.abs(margin) <= 1e-9 * np.maximum(np.abs(limit), 1e-12)
    margin = np.where(tiny, 0.0, margin)
    frac = np.where(tiny, 0.0, frac)
    f = np.where(np.isfinite(frac), frac, np.inf)
    per_ep = f.reshape(f.shape[0], -1).min(axis=1)
    per_ep = np.where(np.isinf(per_ep), np.nan, per_ep)
    if not np.isfinite(f).any():
        return None
    e, k, j = (int(i) for i in np.unravel_index(int(np.argmin(f)), f.shape))
    d = None if dims is None else dims[j]
    return _Worst(per_ep, e, k + update_offset, names[j], float(value[e, k, j]),
                  float(limit[e, k, j]), float(margin[e, k, j]), d)


def _box(values: Array, box: Array, scale: Array, dims: Sequence[Dim],
         offset: int) -> _Worst | None:
    lo, hi = box[:, 0], box[:, 1]
    to_lo, to_hi = values - lo, hi - values
    near_lo = to_lo < to_hi
    margin = np.where(near_lo, to_lo, to_hi)
    limit = np.where(near_lo, lo, hi) * np.ones_like(values)
    return _pick(margin / scale, values, limit, margin, dims, [d.name for d in dims], offset)


def _shown(d: Dim | None, v: float | None) -> float | None:
    if v is None or not np.isfinite(v):
        return None
    return float(v * d.display_scale) if d is not None else float(v)


def _source(spec: ProblemSpec, gate: str, overrides: dict[str, Any], note: str) -> str:
    keys = {
        "action_bounds": ("action_bounds",),
        "rate_limit": ("rate_limit",),
        "safe_range": ("safe_range",),
        "convergence": ("tolerance", "converge_within", "hold_updates"),
    }.get(gate, ())
    set_here = [k for k in keys if overrides.get(k) not in (None, {}, [])]
    if gate in (overrides.get("signal_limits") or {}) or gate in (overrides.get("sim") or {}):
        set_here.append(gate)
    if set_here:
        return "user override (--set / --sim-config gates." + ", gates.".join(set_here) + ")"
    paper = f", paper {spec.paper}{note}" if spec.paper else ""
    return f"problem spec {spec.name}{paper}"


def requirement_trace(
    traj: Trajectories,
    spec: ProblemSpec,
    gates: Sequence[GateResult],
    sim_gates: Sequence[Gate] = (),
    overrides: dict[str, Any] | None = None,
    notes: dict[str, str] | None = None,
) -> list[Requirement]:
    """One :class:`Requirement` per gate result in ``gates`` (same order).

    ``overrides``: the :class:`~replay.gates.GateConfig` as a dict (``config["gates"]`` of a
    report) — a gate whose limit was overridden is sourced to the user; ``notes``: per gate a
    suffix naming the paper's table (the system's ``gate.<name>`` caption)."""
    ov = overrides or {}
    nt = notes or {}
    by_name = {g.name: g for g in sim_gates}
    n_ep = traj.n_episodes
    out = []
    with np.errstate(invalid="ignore", divide="ignore"):
        for g in gates:
            out.append(_one(g, traj, spec, by_name.get(g.name), ov, nt.get(g.name, ""), n_ep))
    return out


def _one(g: GateResult, traj: Trajectories, spec: ProblemSpec, sim_gate: Gate | None,
         ov: dict[str, Any], note: str, n_ep: int) -> Requirement:
    src = _source(spec, g.name, ov, note)
    w: _Worst | None = None
    unit = None
    limit_text = ""
    if g.name == "action_bounds" and spec.action_bounds is not None:
        box = np.asarray(spec.action_bounds)
        scale = np.maximum(np.abs(box).max(axis=1), 1e-12)
        w = _box(traj.actions, box, scale, spec.action, 1)
        limit_text = "; ".join(f"{d.name} {d.show(lo)}…{d.show(hi)}"
                               for d, (lo, hi) in zip(spec.action, box, strict=True))
    elif g.name == "safe_range" and spec.safe_range is not None:
        box = np.asarray(spec.safe_range)
        scale = np.maximum(box[:, 1] - box[:, 0], 1e-12)
        w = _box(traj.settings, box, scale, spec.setting_dims, 0)
        limit_text = "; ".join(f"{d.name} {d.show(lo)}…{d.show(hi)}"
                               for d, (lo, hi) in zip(spec.setting_dims, box, strict=True))
    elif g.name == "rate_limit" and spec.rate_limits() is not None:
        lim = np.asarray(spec.rate_limits())
        step = np.abs(np.diff(traj.settings, axis=1))
        margin = lim - step
        w = _pick(margin / np.maximum(lim, 1e-12), step, lim * np.ones_like(step), margin,
                  spec.setting_dims, spec.setting_names, 1)
        limit_text = "; ".join(f"step of {d.name} ≤ {d.show(v)}"
                               for d, v in zip(spec.setting_dims, lim, strict=True))
    elif g.name in {r.gate for r in spec.signal_ranges}:
        rng = spec.signal_range(g.name)
        rd = rng.dim
        cands = []
        for side, name, limit in (("low", rng.signals[0], rng.low), ("high", rng.signals[1],
                                                                     rng.high)):
            if name is None or limit is None or name not in traj.signals:
                continue
            arr = np.asarray(traj.signals[name], dtype=np.float64)
            margin = arr - limit if side == "low" else limit - arr
            scale = max(abs(limit), 1e-12)
            if rng.low is not None and rng.high is not None:
                scale = rng.high - rng.low
            c = arr.shape[2]  # per-cycle signals (E, U+1, C): every cycle the same dim
            pw = _pick(margin / scale, arr, np.full_like(arr, limit), margin, [rd] * c,
                       [name] * c, 0)
            if pw is not None:
                cands.append(pw)
        if cands:
            w = min(cands, key=lambda c: float(np.nanmin(c.frac)))
            w.frac = np.nanmin(np.stack([c.frac for c in cands]), axis=0)
            w.dim = rd
        limit_text = rng.describe()
    elif g.name == "convergence" and spec.tolerance is not None:
        first = convergence_updates(traj.state, np.asarray(spec.tolerance)).astype(np.float64)
        first = np.where(first < 0, np.inf, first)
        deadline = float(spec.converge_within)
        margin = deadline - first
        frac = np.where(np.isfinite(margin), margin / deadline, -np.inf)
        e = int(np.argmin(frac))
        unit = "updates"
        req = Requirement(
            g.name, g.passed, g.description, f"in band by update {spec.converge_within}, kept to "
            f"update {traj.n_updates}", src, "updates_to_converge", unit,
            None if not np.isfinite(first[e]) else float(first[e]), deadline,
            None if not np.isfinite(margin[e]) else float(margin[e]),
            None if not np.isfinite(frac[e]) else float(frac[e]), e, None,
            [float(v) if np.isfinite(v) else -1.0 for v in frac],
        )
        return req
    elif g.name == "finite":
        bad = (~np.isfinite(traj.actions)).sum(axis=(1, 2)) + (~np.isfinite(traj.settings)).sum(
            axis=(1, 2)) + (~np.isfinite(traj.state)).sum(axis=(1, 2))
        assert traj.finite is not None
        bad = bad + (~traj.finite).sum(axis=(1, 2))
        e = int(np.argmax(bad))
        return Requirement(
            g.name, g.passed, g.description, "0 non-finite values", src, "non-finite values",
            "count", float(bad[e]), 0.0, 0.0 - float(bad[e]), None, e if bad[e] else None, None,
            [float("nan")] * len(bad),
        )
    elif sim_gate is not None:
        w, limit_text, unit = _sim_gate(sim_gate, g, traj)
        src = _source(spec, g.name, ov, note)
        if g.name not in (ov.get("sim") or {}):
            src = f"simulator default ({type(sim_gate).__name__})"
    if w is None:
        return _from_violations(g, src, limit_text or g.description, n_ep)
    d = w.dim
    return Requirement(
        name=g.name,
        passed=g.passed,
        requirement=g.description,
        limit=limit_text,
        source=src,
        what=w.what,
        unit=unit or (d.shown_unit if d is not None else None),
        worst_value=_shown(d, w.value),
        limit_value=_shown(d, w.limit),
        margin=_shown(d, w.margin),
        margin_fraction=float(np.nanmin(w.frac)),
        episode=w.e,
        update=w.k,
        episode_margin_fraction=[float(v) for v in w.frac],
    )


def _sim_gate(gate: Gate, g: GateResult, traj: Trajectories) -> tuple[_Worst | None, str, str]:
    limits = {k: v for k, v in vars(gate).items() if k.startswith("limit")} if hasattr(
        gate, "__dict__") else {}
    if not limits and hasattr(gate, "__dataclass_fields__"):
        limits = {k: getattr(gate, k) for k in gate.__dataclass_fields__ if k.startswith("limit")}
    signals = [k for k in g.metrics if k in traj.signals]
    if len(limits) != 1 or len(signals) != 1:
        return None, "", ""
    (lk, lim), sig = next(iter(limits.items())), signals[0]
    arr = np.asarray(traj.signals[sig], dtype=np.float64)
    unit = lk.split("_", 1)[1] if "_" in lk else ""
    unit = {"nm": "N·m", "rad": "rad", "n": "N", "m": "m", "s": "s"}.get(unit, unit)
    margin = float(lim) - arr
    w = _pick(margin / max(abs(float(lim)), 1e-12), arr, np.full_like(arr, float(lim)), margin,
              None, [sig] * arr.shape[2], 0)
    return w, f"{sig} ≤ {float(lim):g} {unit}".rstrip(), unit


def _from_violations(g: GateResult, src: str, limit: str, n_ep: int) -> Requirement:
    """A gate traced from its violations only (no measured margin when it passed)."""
    frac = [float("nan")] * n_ep
    if not g.violations:
        return Requirement(g.name, g.passed, g.description, limit, src,
                           episode_margin_fraction=frac)
    v = max(g.violations, key=lambda x: abs(x.value - x.limit) if np.isfinite(x.value) else 0)
    return Requirement(
        g.name, g.passed, g.description, limit, src, v.what, None, float(v.value),
        float(v.limit), -abs(float(v.value - v.limit)), None, v.episode, v.update, frac,
    )
