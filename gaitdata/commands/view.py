"""``gait view DATASET [--episode N] [--save FILE.rrd]``: a dataset in the rerun viewer."""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path
from typing import Any

HELP = "look at a dataset's episodes in rerun: features, events, cycles, FSM phases, metrics"
DESCRIPTION = """\
Log a LeRobot v3.0 dataset to a rerun recording (the `viz` extra: pip install 'gaitdata[viz]'),
one entity tree per episode under episode_N/, on the timeline `time` (s from the episode's start):

  features/FEATURE/DIM   every feature dimension as a time series, labelled "FEATURE.DIM [unit]"
  events/heel_strike     heel strikes and toe offs as markers (text log entries at their times)
  events/toe_off
  cycles/index           the gait cycle each frame belongs to (a step series: the cycle spans),
  cycles/span            with one annotation per cycle (number, start, end, duration)
  phases/index, /span    the FSM phase of each cycle part (index into the phases, name at start)
  cycles/metrics/NAME    each per-cycle metric of the cycle table at the cycle's start

Cycles come from `gait cycles`' segmentation (same options: --events, --fsm, --problem); when
none can be found, one note line says why and the features are still logged. --save writes the
recording to FILE.rrd (atomically) without opening a window; otherwise a viewer is spawned.

  gait view demo-output/knee-fsm/dataset --episode 0 --save knee.rrd
  rerun knee.rrd
"""
ORDER = 35

TIMELINE = "time"
"""The recording's timeline: seconds from each episode's first frame."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder (holds meta/info.json)")
    p.add_argument("--episode", type=int, action="append", default=None, metavar="N",
                   help="an episode to log (repeatable; default all)")
    p.add_argument("--save", metavar="FILE.rrd", default=None,
                   help="write the recording to this file instead of opening a viewer")
    p.add_argument("--events", default=None, help="logged events to cut cycles at (gait cycles)")
    p.add_argument("--fsm", default=None, help="the FSM-state feature (gait cycles)")
    p.add_argument("--problem", default=None,
                   help="a registered problem whose phases and cycle metrics to use")


def _rerun() -> Any:
    from gaitdata.errors import ConfigError

    try:
        import rerun as rr
    except ImportError as err:
        raise ConfigError("gait view needs rerun-sdk: pip install 'gaitdata[viz]'") from err
    return rr


def _label(feature: str, dim: str | None, unit: str | None) -> str:
    name = feature if dim is None else f"{feature}.{dim}"
    return f"{name} [{unit}]" if unit else name


def _log_features(rr: Any, rec: Any, ds: Any, ep: int, t_s: Any) -> int:
    """Every non-index feature dimension of episode ``ep`` as a scalar series; returns how many."""
    import numpy as np

    from gaitdata.lerobot import DEFAULT_FEATURES, feature_dim_names

    n = 0
    for feat, ft in ds.features.items():
        if feat in DEFAULT_FEATURES or ft["dtype"] in ("image", "video", "string"):
            continue
        vals = np.asarray(ds.to_numpy(feat, episodes=[ep]), dtype=np.float64)
        vals = vals.reshape(len(t_s), -1)
        names = feature_dim_names(ft)
        units = ds.units(feat) or [None] * vals.shape[1]
        for j in range(vals.shape[1]):
            dim = names[j] if names else (None if vals.shape[1] == 1 else str(j))
            path = f"episode_{ep}/features/{feat}" + ("" if dim is None else f"/{dim}")
            rec.log(path, rr.SeriesLines(names=_label(feat, dim, units[j])), static=True)
            rec.log(path, rr.AnyValues(unit=units[j] or "", feature=feat, dim=dim or ""),
                    static=True)
            rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t_s)],
                             columns=rr.Scalars.columns(scalars=vals[:, j]))
            n += 1
    return n


def _texts(rr: Any, rec: Any, path: str, times_s: list[float], texts: list[str]) -> None:
    if times_s:
        rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=times_s)],
                         columns=rr.TextLog.columns(text=texts))


def _phase_spans(row: Any, phases: list[str]) -> list[tuple[float, str]]:
    starts = [(float(row[f"{p}.start_s"]), p) for p in phases
              if math.isfinite(float(row[f"{p}.start_s"]))]
    return sorted(starts)


_STRUCTURE = {"episode", "side", "cycle", "start_frame", "end_frame", "start_s", "end_s",
              "heel_strike_s", "toe_off_s", "action_changed"}


def _log_cycles(rr: Any, rec: Any, cyc: Any, ep: int, t_s: Any) -> int:
    """Events, cycle spans, FSM phase spans and per-cycle metrics of episode ``ep``."""
    import numpy as np

    rows = cyc[cyc["episode"] == ep]
    base = f"episode_{ep}"
    hs = [float(x) for x in rows["heel_strike_s"] if math.isfinite(float(x))]
    to = [float(x) for x in rows["toe_off_s"] if math.isfinite(float(x))]
    _texts(rr, rec, f"{base}/events/heel_strike", hs, ["heel strike"] * len(hs))
    _texts(rr, rec, f"{base}/events/toe_off", to, ["toe off"] * len(to))
    index = np.full(len(t_s), np.nan)
    for _, r in rows.iterrows():
        index[int(r["start_frame"]):int(r["end_frame"])] = float(r["cycle"])
    rec.send_columns(f"{base}/cycles/index", indexes=[rr.TimeColumn(TIMELINE, duration=t_s)],
                     columns=rr.Scalars.columns(scalars=index))
    _texts(rr, rec, f"{base}/cycles/span", [float(s) for s in rows["start_s"]],
           [f"cycle {int(r['cycle'])}: {float(r['start_s']):.3f}-{float(r['end_s']):.3f} s "
            f"({float(r['duration_s']):.3f} s)" for _, r in rows.iterrows()])
    phases = [c[: -len(".start_s")] for c in cyc.columns if str(c).endswith(".start_s")]
    p_t: list[float] = []
    p_name: list[str] = []
    for _, r in rows.iterrows():
        for s, p in _phase_spans(r, phases):
            p_t.append(s)
            p_name.append(p)
    if p_t:
        _texts(rr, rec, f"{base}/phases/span", p_t, p_name)
        rec.send_columns(f"{base}/phases/index",
                         indexes=[rr.TimeColumn(TIMELINE, duration=p_t)],
                         columns=rr.Scalars.columns(
                             scalars=[float(phases.index(p)) for p in p_name]))
    metrics = [c for c in cyc.columns if c not in _STRUCTURE and not str(c).endswith(".start_s")
               and np.issubdtype(cyc[c].dtype, np.number)]
    starts = [float(s) for s in rows["start_s"]]
    for m in metrics if starts else []:
        rec.send_columns(f"{base}/cycles/metrics/{m}",
                         indexes=[rr.TimeColumn(TIMELINE, duration=starts)],
                         columns=rr.Scalars.columns(
                             scalars=rows[m].to_numpy(dtype=np.float64)))
    return len(rows)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from gaitdata.commands.common import warn
    from gaitdata.errors import ConfigError, GaitDataError
    from gaitdata.lerobot import Dataset

    ds = Dataset.open(args.dataset)
    eps = list(range(ds.num_episodes)) if args.episode is None else list(args.episode)
    bad = [e for e in eps if not 0 <= e < ds.num_episodes]
    if bad:
        raise ConfigError(f"{ds.root}: --episode {bad}: the dataset has episodes "
                          f"0..{ds.num_episodes - 1}")
    save = Path(args.save) if args.save else None
    if save is not None and not save.parent.is_dir():
        raise ConfigError(f"--save {save}: folder {save.parent} does not exist; create it first")
    rr = _rerun()
    cyc = None
    note = None
    try:
        from gaitdata.gait import segment

        cyc = segment(ds, events=args.events, fsm=args.fsm, problem=args.problem)
    except (GaitDataError, KeyError, ValueError) as err:
        note = err.problems[0] if isinstance(err, GaitDataError) else str(err)
    rec = rr.RecordingStream("gaitdata_view", recording_id=f"gaitdata:{ds.root.name}")
    tmp = None
    if save is not None:
        fd, name = tempfile.mkstemp(prefix=f".{save.name}.", suffix=".tmp", dir=save.parent)
        os.close(fd)
        tmp = Path(name)
        rec.save(str(tmp))
    else:
        rec.spawn()
    try:
        n_series = n_cycles = 0
        for ep in eps:
            t_s = np.asarray(ds.to_numpy("timestamp", episodes=[ep]), dtype=np.float64)
            n_series += _log_features(rr, rec, ds, ep, t_s)
            if cyc is not None:
                n_cycles += _log_cycles(rr, rec, cyc, ep, t_s)
        rec.flush()
        rec.disconnect()
        if tmp is not None and save is not None:
            os.chmod(tmp, 0o644)
            os.replace(tmp, save)
            tmp = None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    if note is not None:
        warn("view", f"{ds.root}: no gait cycles logged: {note}")
    where = f"saved {save}" if save is not None else "sent to the viewer"
    print(f"{ds.root}: {len(eps)} episode(s), {n_series} series, {n_cycles} cycles; {where}")
    return 0
