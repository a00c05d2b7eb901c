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

Without any source given, logged ``heel_strike`` events are used when the dataset has them, else
the side-specific ``heel_strike_left`` / ``heel_strike_right`` (the C3D recipes' names; the side of
the knee angle first), else a load / force feature.

Logged events are checked against the gait they claim (:func:`sparse_events_reason`): a
controller that flags only some strides gives "cycles" of several strides. When the cycle durations
spread far beyond normal (longest / shortest > :data:`MAX_DURATION_RATIO`, or a median cycle
longer than :data:`MAX_CYCLE_S`) or a contact signal
shows many more strides (logged < :data:`MIN_EVENT_FRACTION` of them), the contact signal is used
instead when the events were not asked for by name (the table's ``attrs["event_notes"]`` say why),
else a :class:`ConfigError` gives the reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError, GaitDataError
from gaitdata.gait._orderstats import median, percentile
from gaitdata.gait.cycles import CycleMetrics, cycle_rows
from gaitdata.gait.events import (
    GaitEvents,
    detect_contact_events,
    events_from_flags,
    events_from_gyro,
    events_from_knee,
    events_from_times,
)
from gaitdata.gait.fsm import default_codes, fsm_from_codes
from gaitdata.gait.sides import (
    SIDES,
    dataset_dims,
    event_names,
    other_side,
    pick_for_side,
    side_of,
    strip_side,
    with_side,
)

if TYPE_CHECKING:
    import pandas as pd

    from gaitdata.lerobot import Dataset

__all__ = [
    "CONTACT_NAMES",
    "MAX_CYCLE_S",
    "MAX_DURATION_RATIO",
    "MIN_EVENT_FRACTION",
    "cycle_curves",
    "default_events",
    "default_events_by_side",
    "episode_events",
    "finite_range",
    "fsm_feature",
    "logged_events",
    "problem_hooks",
    "regular_strides",
    "segment",
    "segment_rows",
    "sparse_events_reason",
    "toe_off_name",
]

G = 9.81
MAX_DURATION_RATIO = 1.6
"""Longest / shortest logged cycle beyond this: a cycle spans several strides (events missing)."""
MIN_EVENT_FRACTION = 0.75
"""Logged heel strikes fewer than this fraction of the strides a contact signal shows: sparse."""
MAX_CYCLE_S = 2.5
"""A median logged cycle longer than this (s) is no walking stride: events are missing."""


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
    return float(percentile(f, 98.0) - percentile(f, 2.0))


CONTACT_NAMES = {
    "heel_strike": ("toe_off",),
    "initial_contact": ("terminal_contact", "final_contact", "toe_off"),
    "foot_strike": ("foot_off", "toe_off"),
}
"""Names of a contact event (side words aside) and of its end-of-contact events, tried in
order: ``initial_contact_left`` pairs with ``terminal_contact_left`` (or ``final_contact_left``)."""


def toe_off_name(ds: Dataset, ep: int, name: str) -> str:
    """The logged end-of-contact events that pair with contact events ``name`` (see
    :data:`CONTACT_NAMES`): the first that episode ``ep`` has, else the first candidate."""
    for base, ends in CONTACT_NAMES.items():
        if base in name:
            cands = [name.replace(base, end) for end in ends]
            return next((c for c in cands if logged_events(ds, ep, c) is not None), cands[0])
    return name.replace("heel_strike", "toe_off")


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
        to_name = toe_off_events or toe_off_name(ds, ep, events)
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


def fsm_feature(ds: Dataset, fsm: str | None) -> tuple[str | None, dict[int, str] | None]:
    """The FSM-state feature to use and its codes: ``fsm`` (or, when ``None``, the feature of
    the mapping's ``[fsm]`` section the dataset was ingested with), with the mapping's codes when
    it names that feature, else ``None`` (:func:`gaitdata.gait.fsm.fsm_from_codes`' default)."""
    mapping = ds.meta.get("mapping")
    spec = mapping.get("fsm") if isinstance(mapping, dict) else None
    if not isinstance(spec, dict) or not isinstance(spec.get("feature"), str):
        return fsm, None
    if fsm is not None and fsm != spec["feature"]:
        return fsm, None
    codes = spec.get("codes", {})
    return spec["feature"], {int(k): str(v) for k, v in codes.items()}


def default_events(ds: Dataset, knee: str | None = None) -> str | None:
    """The logged heel-strike events plain segmentation uses: ``heel_strike``, else
    ``heel_strike_<side>`` with the knee angle's side first, else ``None``."""
    if not ds.num_episodes:
        return None
    names = ["heel_strike"]
    low = (knee or "").lower()
    sides = sorted(SIDES, key=lambda side: side not in low)
    names += [f"heel_strike_{side}" for side in sides]
    for name in names:
        if logged_events(ds, 0, name) is not None:
            return name
    return None


def regular_strides(hs_s: ArrayLike) -> bool:
    """At least two heel strikes (s) and cycle durations within :data:`MAX_DURATION_RATIO`."""
    d = np.diff(np.sort(np.asarray(hs_s, dtype=np.float64)))
    return bool(d.size >= 1 and d.min() > 0 and d.max() / d.min() <= MAX_DURATION_RATIO)


def sparse_events_reason(
    hs_s: NDArray[np.float64], contact_hs_s: NDArray[np.float64] | None
) -> str | None:
    """Why logged heel strikes (s) cannot be every stride, or ``None`` when they look complete.

    ``contact_hs_s``: the heel strikes a contact signal shows over the same episode (or ``None``).
    """
    hs = np.sort(np.asarray(hs_s, dtype=np.float64))
    d = np.diff(hs)
    if contact_hs_s is not None and regular_strides(contact_hs_s):
        n_contact = int(np.asarray(contact_hs_s).size)
        if n_contact >= 3 and hs.size < MIN_EVENT_FRACTION * n_contact:
            return (
                f"{hs.size} logged heel strikes but {n_contact} strides in the contact signal"
            )
    if d.size and float(median(d)) > MAX_CYCLE_S:
        return (
            f"the median cycle lasts {float(median(d)):.3g} s, longer than any walking stride "
            f"(≤ {MAX_CYCLE_S:g} s)"
        )
    if d.size >= 2 and d.min() > 0 and d.max() / d.min() > MAX_DURATION_RATIO:
        return (
            f"cycle durations spread from {d.min():.3g} to {d.max():.3g} s "
            f"({d.max() / d.min():.1f}×; a cycle spans several strides)"
        )
    return None


def find_dim(ds: Dataset, *words: str) -> str | None:
    """The first ``feature.dim`` whose dimension name contains every one of ``words`` (any case)."""
    for feat in ds.features:
        for d in _dim_names(ds, feat):
            low = d.lower()
            if all(w in low for w in words):
                return f"{feat}.{d}"
    return None


def _segmentation(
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
    problem: str | None = None,
) -> _Segmentation:
    """:func:`segment` up to its rows (see there)."""
    fsm, code_map = fsm_feature(ds, fsm)
    spec_phases, spec_names, frame_phases, metrics = problem_hooks(problem)
    if code_map is None and spec_phases:
        code_map = default_codes(spec_phases)
    asked_events = events is not None
    contact_dim = contact or find_dim(ds, "load") or find_dim(ds, "force") or find_dim(ds, "grf")
    knee_side = side_of(ds, knee)
    runs: list[tuple[str | None, str | None, str | None, str | None]]  # side, events, contact, gyro
    if events is not None:
        runs = [(side_of(ds, events), events, None, None)]
    elif contact is not None:
        runs = [(sd, None, name, None) for sd, name in _both_sides(ds, contact, knee_side, problem)]
    elif gyro is not None:
        runs = [(sd, None, None, name) for sd, name in _both_sides(ds, gyro, knee_side, problem)]
    else:
        found = default_events_by_side(ds)
        if knee is not None and knee_side is not None and knee_side in found:
            found = {knee_side: found[knee_side]}
        if len(found) > 1 and (problem is not None):
            listed = ", ".join(f"{v} ({k})" for k, v in found.items())
            raise ConfigError(
                f"{ds.root}: --problem {problem}'s per-cycle metrics need one side; logged "
                f"events of both sides: {listed}; pass --events with one of them (or --knee "
                "with that side's knee angle)"
            )
        if found:
            runs = [(sd, name, None, None) for sd, name in found.items()]
        elif contact_dim is not None:
            runs = [(side_of(ds, contact_dim), None, contact_dim, None)]
        elif knee is not None:
            runs = [(knee_side, None, None, None)]
        else:
            knees = {
                sd: k
                for sd in SIDES
                if (k := pick_for_side(ds, ("knee", "angle"), sd, "the knee fallback")) is not None
                and side_of(ds, k) == sd
            }
            if len(knees) > 1 and problem is None:
                runs = [(sd, None, None, None) for sd in knees]
            else:
                runs = [(None, None, None, None)]
    used: set[str] = set()
    notes: list[str] = []
    if action is None and "action" in ds.features:
        action = "action"
    names = _dim_names(ds, action) if action is not None and action in ds.features else []
    if spec_names and len(names) == len(spec_names) and all(n.isdigit() for n in names):
        names = list(spec_names)  # an unnamed vector of the problem's size: the problem's names
    needs_knee = problem is not None
    knee_by_side: dict[str, str | None] = {}
    events_by: dict[tuple[int, str | None], GaitEvents] = {}
    tables: list[tuple[list[dict[str, Any]], NDArray[np.bool_] | None]] = []
    for run_side, run_events, run_contact, run_gyro in runs:
        run_knee = _run_knee(ds, knee, knee_side, run_side, run_events is None
                             and run_contact is None and run_gyro is None, needs_knee)
        knee_by_side[str(run_side)] = run_knee
        run_tables = []
        for ep in range(ds.num_episodes):
            ev = episode_events(
                ds,
                ep,
                contact=run_contact,
                events=run_events,
                knee=run_knee,
                threshold=threshold,
                sign=sign,
                gyro=run_gyro,
            )
            source = (
                "logged" if run_events else "contact" if run_contact else "gyro" if run_gyro
                else "knee"
            )
            if run_events is not None:
                ev, source = _checked_logged(
                    ds, ep, ev, run_events, asked_events, contact_dim, threshold, sign, notes
                )
            used.add(source)
            events_by[(ep, run_side)] = ev
            run_tables.append(
                _episode_rows(ds, ep, ev, run_side, run_knee, fsm, code_map, frame_phases,
                              spec_phases, action, names, target, metrics)
            )
        tables += zip(run_tables, _plausible(ds, run_tables, run_side, run_knee, notes),
                      strict=True)
    if not used:
        used.add("logged" if events else "contact" if contact else "gyro" if gyro else "knee")
    return _Segmentation(tables, runs, events_by, "+".join(sorted(used)), notes, knee_by_side)


@dataclass
class _Segmentation:
    """What :func:`segment` builds its table from: per episode and side the rows of
    :func:`gaitdata.gait.cycles.cycle_rows` and the mask of those left out as standing
    (``None``: none), the runs (side, events, contact, gyro), the events by (episode, side)."""

    tables: list[tuple[list[dict[str, Any]], NDArray[np.bool_] | None]]
    runs: list[tuple[str | None, str | None, str | None, str | None]]
    events_by: dict[tuple[int, str | None], GaitEvents]
    event_source: str
    notes: list[str]
    knee_by_side: dict[str, str | None]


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
    problem: str | None = None,
    speed_m_s: float | None = None,
    heel: str | None = None,
) -> pd.DataFrame:
    """The cycle table of every episode and side (columns: :mod:`gaitdata.gait.cycles` and
    :data:`gaitdata.gait.spatiotemporal.SPATIOTEMPORAL_COLUMNS`).

    ``contact``/``knee``/``fsm``/``events``: feature names (``feature.dim`` for one dimension).
    ``gyro``: a sagittal gyroscope rate for the kinematic fallback. A ``contact`` or ``gyro``
    signal of one side (``…_left``) brings the other side's (``…_right``) along, unless a side is
    fixed by ``knee`` or ``problem``. Without any event source,
    ``events="heel_strike"`` is used when logged, else the side-specific heel strikes of *both*
    sides (``heel_strike_left`` / ``heel_strike_right``, any side spelling of
    :mod:`gaitdata.gait.sides`), else a feature dimension named like ``load``/``force``/``grf``,
    else the knee fallback (per side when both knees exist). ``knee`` defaults to the dimension
    named like ``knee`` and ``angle`` *of the events' side* (never the other side's; a side-less
    event source with knees of both sides has none unless a metric needs one, which is then
    refused naming the candidates). ``threshold``: a fraction (0–1) of body weight or range, or an
    absolute level in the signal's units. ``action`` a vector feature (default ``"action"`` when
    present); its dimension names label the ``action.*`` columns.

    ``problem``: a registered problem (``gaitdata.problems``) whose system knowledge to use — its
    phases are the FSM codes 0, 1, … when the mapping declares none; its setting (or action) names
    label an action feature without dimension names of the same size; and the hooks it registers
    (:func:`problem_hooks`) add per-frame phases from the kinematics when no FSM state is logged
    (``<problem>.fsm_phases``) and per-cycle metrics (``<problem>.cycle_metrics``, which receives
    ``target``, e.g. a knee's (4, 2) target points). A problem's metrics are computed on one side:
    with events of both sides, name one (``events=`` or a sided ``knee=``).

    Spatiotemporal columns use the other side's events where they exist, ``speed_m_s`` (default
    the episode metadata ``treadmill_speed_m_s`` / ``speed_m_s``) or ``heel`` (a heel marker's
    position along the walking direction in m, ``feature.dim`` of one side; the other side's by
    swapping the side word). Cycles that look like standing are left out and cycles that look like
    steps are flagged (:mod:`gaitdata.gait.checks`); ``attrs["event_notes"]`` say so.
    ``attrs["knee_by_side"]`` maps each side to the knee angle its metrics used.
    """
    import pandas as pd

    seg = _segmentation(
        ds, contact=contact, threshold=threshold, knee=knee, fsm=fsm, action=action, events=events,
        sign=sign, target=target, gyro=gyro, problem=problem
    )
    tables = []
    for rows, standing in seg.tables:
        t = pd.DataFrame(rows)
        if standing is not None:
            t = t[~standing].reset_index(drop=True)
        tables.append(t)
    tables = [
        _with_spatiotemporal(ds, t, seg.events_by, seg.runs, speed_m_s, heel)
        for t in tables
        if len(t)
    ]
    out = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    out.attrs["event_source"] = seg.event_source
    out.attrs["event_notes"] = seg.notes
    out.attrs["knee_by_side"] = seg.knee_by_side
    return out


def segment_rows(ds: Dataset, **options: Any) -> list[dict[str, Any]]:
    """The cycles of :func:`segment` (its options but ``speed_m_s`` / ``heel``, which only the
    spatiotemporal columns use; same order, standing cycles left out) as
    the rows of :func:`gaitdata.gait.cycles.cycle_rows`, without pandas and without the
    spatiotemporal columns (``duration_s`` and ``stance_fraction`` are the table's): what ``gait
    info`` counts."""
    options = {k: v for k, v in options.items() if k not in ("speed_m_s", "heel")}
    seg = _segmentation(ds, **options)
    out: list[dict[str, Any]] = []
    for rows, standing in seg.tables:
        out += rows if standing is None else [r for r, s in zip(rows, standing, strict=True)
                                              if not s]
    return out


def _both_sides(
    ds: Dataset, signal: str, knee_side: str | None, problem: str | None
) -> list[tuple[str | None, str]]:
    """``signal`` with its side, and the other side's signal of the same name (side word
    swapped) when the dataset has it, no side is fixed by ``--knee`` and no problem needs one."""
    side = side_of(ds, signal)
    out: list[tuple[str | None, str]] = [(side, signal)]
    other = other_side(side)
    if other is None or knee_side is not None or problem is not None:
        return out
    twin = with_side(signal, other)
    if twin != signal and (twin in ds.features or twin in dataset_dims(ds)):
        out.append((other, twin))
    return sorted(out, key=lambda r: SIDES.index(str(r[0])))


def default_events_by_side(ds: Dataset) -> dict[str | None, str]:
    """The logged contact events plain segmentation uses, by side: ``{None or its mapped
    side: "heel_strike"}`` when logged, else every side's ``heel_strike_<side>`` (any spelling:
    ``_l``, ``left_``…), else the same for ``initial_contact`` then ``foot_strike``
    (:data:`CONTACT_NAMES`), else ``{}``."""
    if not ds.num_episodes:
        return {}
    for base in CONTACT_NAMES:
        if logged_events(ds, 0, base) is not None:
            return {side_of(ds, base): base}
    for base in CONTACT_NAMES:
        found: dict[str | None, str] = {}
        for name in event_names(ds):
            sd = side_of(ds, name)
            if sd is not None and strip_side(name) == base and sd not in found:
                found[sd] = name
        if found:
            return {sd: found[sd] for sd in SIDES if sd in found}
    return {}


def _run_knee(
    ds: Dataset,
    knee: str | None,
    knee_side: str | None,
    run_side: str | None,
    fallback: bool,
    needed: bool,
) -> str | None:
    """The knee angle for one side's cycles: the given one (refused when it is the other side's),
    else that side's; a side-less source with knees of both sides gets none unless needed."""
    if knee is not None:
        if run_side is not None and knee_side is not None and knee_side != run_side:
            raise ConfigError(
                f"{ds.root}: --knee {knee} is the {knee_side} knee but the events are the "
                f"{run_side} side's; name the {run_side} knee, or the {knee_side} side's events"
            )
        return knee
    what = "the knee fallback" if fallback else "the per-cycle knee metrics"
    try:
        return pick_for_side(ds, ("knee", "angle"), run_side, what)
    except ConfigError:
        if needed or fallback:
            raise
        return None


def _episode_rows(
    ds: Dataset,
    ep: int,
    ev: GaitEvents,
    side: str | None,
    knee: str | None,
    fsm: str | None,
    code_map: dict[int, str] | None,
    frame_phases: Callable[..., Any] | None,
    spec_phases: tuple[str, ...],
    action: str | None,
    names: list[str],
    target: Any,
    metrics: CycleMetrics | None,
) -> list[dict[str, Any]]:
    """One episode's cycle rows for one side's events."""
    lo, hi = ds.episode_bounds(ep)
    n = hi - lo
    q = (
        None
        if knee is None
        else np.asarray(ds.to_numpy(knee, episodes=[ep]), dtype=np.float64).reshape(-1)
    )
    codes = None
    phases: tuple[str, ...] = ()
    if fsm is not None:
        codes, phases = fsm_from_codes(
            np.asarray(ds.to_numpy(fsm, episodes=[ep])).reshape(-1),
            f"{ds.root}: FSM feature {fsm} (episode {ep})",
            code_map,
        )
    elif frame_phases is not None and q is not None and ev.toe_off_s.size:
        codes = np.asarray(
            frame_phases(q, ds.fps, ev.heel_strike_s, ev.toe_off_s), dtype=np.int64
        )
        phases = spec_phases
    act = None
    if action is not None:
        act = np.asarray(ds.to_numpy(action, episodes=[ep]), dtype=np.float64).reshape(n, -1)
    return cycle_rows(
        ds.fps,
        n,
        ev.heel_strike_s,
        ev.toe_off_s,
        knee_rad=q,
        fsm=codes,
        phases=phases,
        action=act,
        action_names=names[: act.shape[1]] if act is not None else (),
        target=target,
        metrics=metrics,
        episode=ep,
        side=side,
    )


def _plausible(
    ds: Dataset,
    tables: list[list[dict[str, Any]]],
    side: str | None,
    knee: str | None,
    notes: list[str],
) -> list[NDArray[np.bool_] | None]:
    """The masks of the cycles that look like standing in one side's episode rows (``None``:
    none), with a note for those and for cycles that look like steps
    (:mod:`gaitdata.gait.checks`)."""
    from gaitdata.gait.checks import standing_cycles, steps_reason

    label = f"{side} side" if side is not None else "cycles"
    masks: list[NDArray[np.bool_] | None] = []
    kept: list[list[dict[str, Any]]] = []
    for t in tables:
        if not t:
            masks.append(None)
            continue
        duration = np.array([r["duration_s"] for r in t], dtype=np.float64)
        stance = np.array([r["stance_fraction"] for r in t], dtype=np.float64)
        mask = standing_cycles(duration, stance)
        if mask.any():
            ep = int(t[0]["episode"])
            d_bad = duration[mask]
            s_bad = stance[mask]
            listed = ", ".join(
                f"{d:.2g} s with "
                + (f"{100 * st:.0f} % stance" if np.isfinite(st) else "no toe off")
                for d, st in zip(d_bad, s_bad, strict=True)
            )
            notes.append(
                f"{ds.root}: episode {ep} ({label}): left out {int(mask.sum())} cycle(s) that "
                f"look like standing, not walking ({listed}); check the event source "
                "(a standing period, or a sensor that is not on the foot)"
            )
            masks.append(mask)
            t = [r for r, m in zip(t, mask, strict=True) if not m]
        else:
            masks.append(None)
        if t:
            kept.append(t)
    if not kept:
        return masks
    dur = np.concatenate([np.array([r["duration_s"] for r in t], dtype=np.float64) for t in kept])
    curves = None
    probe = knee
    if probe is None:  # side-less events, knees of both sides: either knee shows alternation
        probe = next((d for d in dataset_dims(ds) if "knee" in d.lower() and "angle" in d.lower()),
                     None)
    if probe is not None:
        curves = np.concatenate([
            _curves(ds, np.array([r["episode"] for r in t]),
                    np.array([r["start_s"] for r in t], dtype=np.float64),
                    np.array([r["end_s"] for r in t], dtype=np.float64), probe, 51)
            for t in kept
        ])
    why = steps_reason(dur, curves, probe or "the joint angle")
    if why is not None:
        notes.append(
            f"{ds.root}: {label}: the cycles look like steps, not strides ({why}); cycle "
            "boundaries must be contacts of one foot: split the event stream by its side label "
            "(split_by in the mapping) and use --events NAME_left / NAME_right"
        )
    return masks


def _with_spatiotemporal(
    ds: Dataset,
    table: pd.DataFrame,
    events_by: dict[tuple[int, str | None], GaitEvents],
    runs: list[tuple[str | None, str | None, str | None, str | None]],
    speed_m_s: float | None,
    heel: str | None,
) -> pd.DataFrame:
    """``table`` (one episode, one side) with the spatiotemporal columns."""
    from gaitdata.gait.spatiotemporal import add_spatiotemporal

    ep = int(table["episode"].iloc[0])
    raw_side = table["side"].iloc[0]
    side = None if raw_side is None or raw_side != raw_side else str(raw_side)
    other = other_side(side)
    oev = events_by.get((ep, other)) if other is not None else None
    if oev is None and other is not None:
        name = next((r[1] for r in runs if r[0] == side and r[1] is not None), None)
        if name is not None:
            ohs = logged_events(ds, ep, with_side(name, other))
            if ohs is not None:
                oto = logged_events(ds, ep, toe_off_name(ds, ep, with_side(name, other)))
                oev = events_from_times(ohs, oto if oto is not None else [])
    meta = ds.episode_metadata(ep)
    speed = speed_m_s
    if speed is None:
        for key in ("treadmill_speed_m_s", "speed_m_s"):
            v = meta.get(key)
            if isinstance(v, int | float) and np.isfinite(v) and v > 0:
                speed = float(v)
                break
    pos = opos = None
    if heel is not None and speed is None:
        hside = side_of(ds, heel)
        mine = heel if hside in (None, side) or side is None else with_side(heel, side)
        pos = np.asarray(ds.to_numpy(mine, episodes=[ep]), dtype=np.float64).reshape(-1)
        if other is not None and side_of(ds, heel) is not None:
            try:
                opos = np.asarray(
                    ds.to_numpy(with_side(mine, other), episodes=[ep]), dtype=np.float64
                ).reshape(-1)
            except (KeyError, ValueError, GaitDataError):
                opos = None
    return add_spatiotemporal(
        table,
        oev.heel_strike_s if oev is not None else None,
        oev.toe_off_s if oev is not None else None,
        speed_m_s=speed,
        position_m=pos,
        other_position_m=opos,
        fps=ds.fps,
    )


def problem_hooks(
    problem: str | None,
) -> tuple[tuple[str, ...], list[str], Callable[..., Any] | None, CycleMetrics | None]:
    """What :func:`segment` takes from a registered problem: ``(phases, names of the logged action
    vector, the fsm_phases hook, the cycle_metrics hook)``; empty / ``None`` without a problem.

    The logged action vector holds the settings in force for a problem whose actions are increments
    (its setting names), else the actions (its action names). Hooks: ``<problem>.fsm_phases``
    ``(knee_rad (n,), fps, heel_strike_s, toe_off_s) -> (n,)`` indices into the problem's phases
    (-1 none); ``<problem>.cycle_metrics`` a :data:`gaitdata.gait.cycles.CycleMetrics`.
    """
    if problem is None:
        return (), [], None, None
    from gaitdata import registry
    from gaitdata.problems import get_problem

    spec = get_problem(problem)
    names = spec.setting_names if spec.action_mode == "increment" else spec.action_names
    return (
        tuple(spec.phases),
        list(names),
        registry.hook(problem, "fsm_phases"),
        registry.hook(problem, "cycle_metrics"),
    )


def _checked_logged(
    ds: Dataset,
    ep: int,
    ev: GaitEvents,
    name: str,
    asked: bool,
    contact: str | None,
    threshold: float | None,
    sign: float | str,
    notes: list[str],
) -> tuple[GaitEvents, str]:
    """Logged events of episode ``ep``, or the contact signal's when they are sparse (see the
    module docstring); raises :class:`ConfigError` when no contact signal can replace them or
    the events were asked for by name."""
    by_contact: GaitEvents | None = None
    if contact is not None:
        try:
            by_contact = episode_events(ds, ep, contact=contact, threshold=threshold, sign=sign)
        except ConfigError:
            by_contact = None
    why = sparse_events_reason(
        ev.heel_strike_s, by_contact.heel_strike_s if by_contact is not None else None
    )
    if why is None:
        return ev, "logged"
    where = f"{ds.root}: episode {ep}: logged {name!r} events look sparse ({why})"
    if by_contact is not None and not asked and regular_strides(by_contact.heel_strike_s):
        notes.append(f"{where}; used the contact signal {contact} instead")
        return by_contact, "contact"
    hint = (
        f"use the contact signal with --contact {contact}" if contact is not None
        else "map a contact signal (load / force) and pass --contact FEATURE"
    )
    raise ConfigError(
        f"{where}: cycles between them would span several strides; {hint}, or the knee "
        "fallback with --knee FEATURE"
    )


def cycle_curves(
    ds: Dataset,
    cycles: pd.DataFrame,
    feature: str,
    n: int = 101,
    kind: str = "linear",
) -> NDArray[np.float64]:
    """``feature`` (a scalar feature or ``feature.dim``) time-normalised over every cycle of the
    table: shape (len(cycles), n), row i = cycle i at 0 … 100 % (``kind`` linear or cubic)."""
    if not len(cycles):
        return np.full((0, int(n)), np.nan)
    return _curves(
        ds,
        cycles["episode"].to_numpy(),
        cycles["start_s"].to_numpy(dtype=np.float64),
        cycles["end_s"].to_numpy(dtype=np.float64),
        feature,
        n,
        kind,
    )


def _curves(
    ds: Dataset,
    episode: NDArray[Any],
    start_s: NDArray[np.float64],
    end_s: NDArray[np.float64],
    feature: str,
    n: int = 101,
    kind: str = "linear",
) -> NDArray[np.float64]:
    """:func:`cycle_curves` of the cycles given by their columns ``episode``, ``start_s``,
    ``end_s`` (c,)."""
    from gaitdata.gait.normalize import normalize_cycle

    out = np.full((len(episode), int(n)), np.nan)
    if not len(episode):
        return out
    for ep in sorted(set(episode.tolist())):  # not np.unique: it imports numpy.ma
        v = np.asarray(ds.to_numpy(feature, episodes=[int(ep)]), dtype=np.float64)
        if v.ndim > 1 and v.shape[1] != 1:
            raise ConfigError(
                f"{ds.root}: {feature} is a vector feature; name one dimension as feature.dim"
            )
        v = v.reshape(-1)
        t = np.arange(v.size) / ds.fps
        rows = np.flatnonzero(episode == ep)
        for i in rows:
            a, b = float(start_s[i]), float(end_s[i])
            sel = np.flatnonzero((t >= a - 1.0 / ds.fps) & (t <= b + 1.0 / ds.fps))
            out[i] = normalize_cycle(t[sel], v[sel], a, b, n, kind)
    return out
