"""Dataset wrappers: the events and the cycle table of every episode of a dataset.

Event source, in order of precedence:

1. ``events="<name>"``: logged events — the exact times ``episode_metadata(ep)["events"][name]``
   (s from the episode start), else the rising edges of the bool feature ``events.<name>``; toe
   offs likewise from ``toe_off_events`` (default: the name with ``heel_strike`` → ``toe_off``);
2. ``contact="<feature[.dim]>"``: :func:`gaitdata.gait.events.detect_contact_events` with the
   threshold as a fraction of body weight when the episode metadata has ``mass_kg`` and the
   signal's robust range is 0.3–3 × that weight in N (so a signal in kg or ADC counts falls back),
   else of the signal's range; the sign is decided from the signal unless given;
3. ``gyro="<feature.dim>"``: the foot/shank gyroscope fallback
   :func:`gaitdata.gait.events.events_from_gyro` (sagittal rate, ``sign`` ±1; "auto" means +1);
4. otherwise the knee-angle fallback :func:`gaitdata.gait.events.events_from_knee`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.gait.cycles import cycle_table
from gaitdata.gait.events import (
    GaitEvents,
    detect_contact_events,
    events_from_flags,
    events_from_gyro,
    events_from_knee,
    events_from_times,
)
from gaitdata.gait.fsm import fsm_from_codes, fsm_phases
from gaitdata.knee import ACTION_NAMES

if TYPE_CHECKING:
    from gaitdata.lerobot import Dataset

__all__ = ["cycle_curves", "episode_events", "finite_range", "logged_events", "segment"]

G = 9.81


def _dim_names(ds: Dataset, name: str) -> list[str]:
    ft = ds.features.get(name, {})
    names = ft.get("names")
    if isinstance(names, dict):  # lerobot style {"axes": [...]}
        names = next(iter(names.values()), None)
    if isinstance(names, list) and all(isinstance(n, str) for n in names):
        return list(names)
    shape = ft.get("shape", [1])
    return [str(i) for i in range(int(np.prod(shape)))]


def finite_range(sig: NDArray[np.float64]) -> float | None:
    """Robust range q98 − q2 of the finite samples of ``sig``, or ``None`` when there are none."""
    f = sig[np.isfinite(sig)]
    if f.size == 0:
        return None
    return float(np.percentile(f, 98.0) - np.percentile(f, 2.0))


def logged_events(ds: Dataset, ep: int, name: str = "heel_strike") -> NDArray[np.float64] | None:
    """Logged event times (s from the episode start) of ``name`` in episode ``ep``, or ``None``."""
    meta = ds.episode_metadata(ep).get("events", {})
    if isinstance(meta, dict) and name in meta:
        return events_from_times(meta[name]).heel_strike_s
    feat = f"events.{name}"
    if feat in ds.features:
        flags = np.asarray(ds.to_numpy(feat, episodes=[ep])).reshape(-1)
        return events_from_flags(flags, ds.fps).heel_strike_s
    return None


def episode_events(
    ds: Dataset,
    ep: int,
    *,
    contact: str | None = None,
    events: str | None = None,
    toe_off_events: str | None = None,
    knee: str | None = None,
    threshold: float | None = None,
    sign: float | str = "auto",
    gyro: str | None = None,
) -> GaitEvents:
    """Heel strikes and toe offs of episode ``ep`` (see the module docstring for the precedence)."""
    if events is not None:
        hs = logged_events(ds, ep, events)
        if hs is None:
            raise ConfigError(
                f"{ds.root}: episode {ep} has no logged events {events!r} (neither "
                f"metadata events nor a feature 'events.{events}'); check `gait info`"
            )
        to_name = toe_off_events or events.replace("heel_strike", "toe_off")
        to = logged_events(ds, ep, to_name) if to_name != events else None
        return events_from_times(hs, to if to is not None else [])
    if contact is not None:
        sig = np.asarray(ds.to_numpy(contact, episodes=[ep]), dtype=np.float64).reshape(-1)
        mass = ds.episode_metadata(ep).get("mass_kg")
        bw = float(mass) * G if isinstance(mass, int | float) and mass > 0 else None
        rng = finite_range(sig)
        if bw is not None and not (rng is not None and 0.3 * bw <= rng <= 3.0 * bw):
            bw = None  # not in N (kg, counts, a partial load path): use the signal's range
        if threshold is not None and 0 < threshold < 1:
            return detect_contact_events(
                sig, ds.fps, sign=sign, threshold_frac=threshold, body_weight=bw
            )
        return detect_contact_events(sig, ds.fps, sign=sign, threshold=threshold, body_weight=bw)
    if gyro is not None:
        g = np.asarray(ds.to_numpy(gyro, episodes=[ep]), dtype=np.float64).reshape(-1)
        return events_from_gyro(g, ds.fps, sign=-1.0 if sign in (-1, -1.0) else 1.0)
    if knee is None:
        raise ConfigError(
            f"{ds.root}: no event source: give contact=FEATURE (a load/force signal), "
            "events=NAME (logged events), gyro=FEATURE or knee=FEATURE (kinematic fallbacks)"
        )
    q = np.asarray(ds.to_numpy(knee, episodes=[ep]), dtype=np.float64).reshape(-1)
    return events_from_knee(q, ds.fps)


def find_dim(ds: Dataset, *words: str) -> str | None:
    """The first ``feature.dim`` whose dimension name contains every one of ``words`` (any case)."""
    for feat in ds.features:
        for d in _dim_names(ds, feat):
            low = d.lower()
            if all(w in low for w in words):
                return f"{feat}.{d}"
    return None


def segment(
    ds: Dataset,
    *,
    contact: str | None = None,
    threshold: float | None = None,
    knee: str | None = None,
    fsm: str | None = None,
    action: str | None = None,
    events: str | None = None,
    sign: float | str = "auto",
    target: Any = None,
    gyro: str | None = None,
) -> pd.DataFrame:
    """The cycle table of every episode (columns: :mod:`gaitdata.gait.cycles`).

    ``contact``/``knee``/``fsm``/``events``: feature names (``feature.dim`` for one dimension).
    ``gyro``: a sagittal gyroscope rate for the kinematic fallback. Without any event source,
    ``events="heel_strike"`` is used when logged, else a feature dimension named like
    ``load``/``force``/``grf``, else the knee fallback. ``knee`` defaults to a dimension
    whose name contains ``knee`` and ``angle``. ``threshold``: a fraction (0–1) of body weight or
    range, or an absolute level in the signal's units. ``action`` a vector feature (default
    ``"action"`` when present); its dimension names label the ``action.*`` columns. ``target``:
    (4, 2) target points (default Winter's, :func:`gaitdata.knee.target_points`).
    """
    if knee is None:
        knee = find_dim(ds, "knee", "angle")
    if contact is None and events is None and gyro is None:
        if ds.num_episodes and logged_events(ds, 0, "heel_strike") is not None:
            events = "heel_strike"
        else:
            contact = find_dim(ds, "load") or find_dim(ds, "force") or find_dim(ds, "grf")
    if action is None and "action" in ds.features:
        action = "action"
    names = (
        _dim_names(ds, action)
        if action is not None and action in ds.features
        else list(ACTION_NAMES)
    )
    if len(names) == len(ACTION_NAMES) and all(n.isdigit() for n in names):
        names = list(ACTION_NAMES)  # an unnamed 12-vector: the impedance parameters, phase-major
    tables = []
    for ep in range(ds.num_episodes):
        ev = episode_events(
            ds,
            ep,
            contact=contact,
            events=events,
            knee=knee,
            threshold=threshold,
            sign=sign,
            gyro=gyro,
        )
        lo, hi = ds.episode_bounds(ep)
        n = hi - lo
        q = (
            None
            if knee is None
            else np.asarray(ds.to_numpy(knee, episodes=[ep]), dtype=np.float64).reshape(-1)
        )
        codes = None
        if fsm is not None:
            codes = fsm_from_codes(np.asarray(ds.to_numpy(fsm, episodes=[ep])).reshape(-1), fsm)
        elif q is not None and ev.toe_off_s.size:
            codes = fsm_phases(q, ds.fps, ev.heel_strike_s, ev.toe_off_s)
        act = None
        if action is not None:
            act = np.asarray(ds.to_numpy(action, episodes=[ep]), dtype=np.float64).reshape(n, -1)
        tables.append(
            cycle_table(
                ds.fps,
                n,
                ev.heel_strike_s,
                ev.toe_off_s,
                knee_rad=q,
                fsm=codes,
                action=act,
                action_names=names[: act.shape[1]] if act is not None else (),
                target=target,
                episode=ep,
            )
        )
    out = (
        pd.concat([t for t in tables if len(t)], ignore_index=True)
        if any(len(t) for t in tables)
        else pd.DataFrame()
    )
    out.attrs["event_source"] = (
        "logged" if events else "contact" if contact else "gyro" if gyro else "knee"
    )
    return out


def cycle_curves(
    ds: Dataset,
    cycles: pd.DataFrame,
    feature: str,
    n: int = 101,
    kind: str = "linear",
) -> NDArray[np.float64]:
    """``feature`` (a scalar feature or ``feature.dim``) time-normalised over every cycle of the
    table: shape (len(cycles), n), row i = cycle i at 0 … 100 % (``kind`` linear or cubic)."""
    from gaitdata.gait.normalize import normalize_cycle

    out = np.full((len(cycles), int(n)), np.nan)
    if not len(cycles):
        return out
    for ep in np.unique(cycles["episode"].to_numpy()):
        v = np.asarray(ds.to_numpy(feature, episodes=[int(ep)]), dtype=np.float64)
        if v.ndim > 1 and v.shape[1] != 1:
            raise ConfigError(
                f"{ds.root}: {feature} is a vector feature; name one dimension as feature.dim"
            )
        v = v.reshape(-1)
        t = np.arange(v.size) / ds.fps
        rows = np.flatnonzero(cycles["episode"].to_numpy() == ep)
        for i in rows:
            a, b = float(cycles["start_s"].iloc[i]), float(cycles["end_s"].iloc[i])
            sel = np.flatnonzero((t >= a - 1.0 / ds.fps) & (t <= b + 1.0 / ds.fps))
            out[i] = normalize_cycle(t[sel], v[sel], a, b, n, kind)
    return out
