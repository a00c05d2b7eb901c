"""``gait info PATH [--json]``: what a LeRobot v3.0 dataset holds."""

from __future__ import annotations

import argparse
from typing import Any

HELP = "summarise a LeRobot v3.0 dataset: episodes, features, units, tasks, stats, provenance"
DESCRIPTION = """\
Open and validate a LeRobot v3.0 dataset (every format problem is listed, one per line, exit 2)
and print episodes, frames, fps, duration, features with their dimension names and units, tasks,
per-dimension stats (min / mean / max) and the provenance recorded in meta/gaitdata.json.

  gait info data/knee
  gait info data/knee --json | jq .features
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", help="dataset folder (holds meta/info.json)")
    p.add_argument("--json", action="store_true", help="print one machine-readable JSON object")
    p.add_argument(
        "--no-cycles",
        action="store_true",
        help="skip the gait-cycle count (automatic event detection, as plain `gait cycles`)",
    )


def cycles_summary(ds: Any) -> dict[str, Any]:
    """Gait cycles found by ``gaitdata.gait.segment`` with automatic event detection.

    ``{"count", "episodes", "duration_s": {"mean", "std"}, "stance_fraction_mean"}``, or
    ``{"count": 0, "note": why}`` when none can be found (this never fails ``gait info``). Counted
    on the rows of :func:`gaitdata.gait.dataset.segment_rows` (the same cycles in the same order,
    without pandas: ``gait info`` starts in numpy + pyarrow, issue 31).
    """
    import numpy as np

    from gaitdata.errors import GaitDataError
    from gaitdata.gait.dataset import segment_rows

    try:
        cyc = segment_rows(ds)
    except (GaitDataError, KeyError, ValueError) as err:
        why = err.problems[0] if isinstance(err, GaitDataError) else str(err)
        return {"count": 0, "note": f"{why} (see `gait cycles --help` to name the signals)"}
    if len(cyc) == 0:
        return {"count": 0, "note": "no complete gait cycle found; try `gait cycles --contact F`"}
    dur = np.array([r["duration_s"] for r in cyc], dtype=float)
    stance = np.array([r["stance_fraction"] for r in cyc], dtype=float)
    return {
        "count": len(cyc),
        "episodes": len({r["episode"] for r in cyc}),
        "duration_s": {"mean": float(dur.mean()), "std": float(dur.std())},
        "stance_fraction_mean": float(stance.mean()),
    }


def summary(path: Any) -> dict[str, Any]:
    """The ``--json`` object: everything ``gait info`` reports about a dataset (path or opened)."""
    from gaitdata.lerobot import DEFAULT_FEATURES, Dataset, feature_dim_names

    ds = path if isinstance(path, Dataset) else Dataset.open(path)
    episodes = ds.episodes_table  # pyarrow: the summary needs no pandas (issue 31)
    lengths = [int(n) for n in episodes.column("length").to_pylist()]
    features = []
    for name, ft in ds.features.items():
        k = int(ft["shape"][0])
        dims = feature_dim_names(ft) or ([name] if k == 1 else [f"{name}[{i}]" for i in range(k)])
        unit = ft.get("unit")
        units = unit if isinstance(unit, list) else [unit] * k
        st = ds.stats.get(name, {})
        stats = [
            {
                "name": dims[i],
                "unit": units[i] if i < len(units) else None,
                "min": _item(st.get("min"), i),
                "mean": _item(st.get("mean"), i),
                "max": _item(st.get("max"), i),
                "std": _item(st.get("std"), i),
            }
            for i in range(k)
        ]
        features.append({
            "name": name,
            "dtype": ft["dtype"],
            "shape": list(ft["shape"]),
            "default": name in DEFAULT_FEATURES,
            "dims": stats,
        })
    task_counts = {t: 0 for t in ds.tasks}
    for ts in episodes.column("tasks").to_pylist():
        for t in ts:
            task_counts[t] = task_counts.get(t, 0) + 1
    events: dict[str, dict[str, int]] = {}  # name -> {"count": n, "episodes": episodes with it}
    for ep in range(ds.num_episodes):
        logged = ds.episode_metadata(ep).get("events")
        for ev_name, times in (logged.items() if isinstance(logged, dict) else ()):
            e = events.setdefault(str(ev_name), {"count": 0, "episodes": 0})
            n = len(times) if isinstance(times, list) else 0
            e["count"] += n
            e["episodes"] += n > 0
    meta = ds.meta
    provenance = {
        "toolkit_version": meta.get("toolkit_version"),
        "created_utc": meta.get("created_utc"),
        "updated_utc": meta.get("updated_utc"),
        "sources": meta.get("sources", []),
        "mapping": meta.get("mapping"),
        "mapping_file": meta.get("mapping_file"),
        "writes": len(meta.get("writes", [])),
    } if meta else None
    return {
        "path": str(ds.root),
        "codebase_version": ds.info["codebase_version"],
        "robot_type": ds.info.get("robot_type"),
        "episodes": ds.num_episodes,
        "frames": ds.num_frames,
        "fps": ds.fps,
        "duration_s": ds.num_frames / ds.fps,
        "episode_length_frames": {
            "min": min(lengths), "mean": _mean(lengths), "max": max(lengths),
        },
        "data_files": len(ds._files),
        "tasks": [{"task_index": i, "task": t, "episodes": task_counts.get(t, 0)}
                  for i, t in enumerate(ds.tasks)],
        "features": features,
        "events": events,
        "provenance": provenance,
    }


def _mean(values: list[int]) -> float:
    """The mean as ``np.mean`` computes it for an int64 array (pairwise float64 sum / n)."""
    import numpy as np

    return float(np.asarray(values, dtype=np.int64).mean())


def _item(v: Any, i: int) -> Any:
    if v is None or i >= len(v):
        return None
    x = v[i].item() if hasattr(v[i], "item") else v[i]
    return x


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, int):
        return str(x)
    return f"{x:.4g}"


def render(s: dict[str, Any]) -> str:
    """The human-readable table of :func:`summary`."""
    el = s["episode_length_frames"]
    lines = [
        f"dataset    {s['path']}  (LeRobot {s['codebase_version']}"
        + (f", robot {s['robot_type']}" if s["robot_type"] else "") + ")",
        f"episodes   {s['episodes']}   frames {s['frames']}   fps {s['fps']}   "
        f"duration {s['duration_s']:.2f} s   data files {s['data_files']}",
        f"episode    length {el['min']}..{el['max']} frames (mean {el['mean']:.1f}) = "
        f"{el['min'] / s['fps']:.2f}..{el['max'] / s['fps']:.2f} s",
        "",
        "tasks",
    ]
    for t in s["tasks"]:
        lines.append(f"  {t['task_index']:>3}  {t['task']}  ({t['episodes']} episodes)")
    rows = [("feature", "dtype", "dimension", "unit", "min", "mean", "max")]
    for ft in s["features"]:
        if ft["default"]:
            continue
        for j, d in enumerate(ft["dims"]):
            rows.append((
                ft["name"] if j == 0 else "",
                f"{ft['dtype']}{ft['shape']}" if j == 0 else "",
                d["name"], d["unit"] or "-", _fmt(d["min"]), _fmt(d["mean"]), _fmt(d["max"]),
            ))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines += ["", "features (plus timestamp, frame_index, episode_index, index, task_index)"]
    for n, r in enumerate(rows):
        cells = [c.ljust(w) if i < 4 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths,
                                                                                 strict=True))]
        lines.append("  " + "  ".join(cells).rstrip())
        if n == 0:
            lines.append("  " + "  ".join("-" * w for w in widths))
    if s.get("events"):
        lines += ["", "events (exact times in the episode metadata)"]
        for name, e in s["events"].items():
            lines.append(f"  {name}: {e['count']} in {e['episodes']} of {s['episodes']} episodes")
    cyc = s.get("cycles")
    if cyc is not None:
        if cyc["count"]:
            lines += [
                "",
                f"gait cycles  {cyc['count']} in {cyc['episodes']} episodes (automatic events; "
                f"`gait cycles` for the table)  duration {cyc['duration_s']['mean']:.3f} ± "
                f"{cyc['duration_s']['std']:.3f} s  "
                f"stance {100 * cyc['stance_fraction_mean']:.1f} %",
            ]
        else:
            lines += ["", f"gait cycles  none found: {cyc['note']}"]
    prov = s["provenance"]
    lines += ["", "provenance (meta/gaitdata.json)"]
    if prov is None:
        lines.append("  none (not written by gaitdata)")
    else:
        lines.append(f"  written by gaitdata {prov['toolkit_version']}  created "
                     f"{prov['created_utc']}  updated {prov['updated_utc']}  ({prov['writes']} "
                     "writes)")
        sources = prov["sources"] or []
        lines.append(f"  sources    {len(sources)}")
        for src in sources[:10]:
            if isinstance(src, dict):
                sha = src.get("sha256")
                lines.append(f"    {src.get('path', '?')}" + (f"  sha256 {sha[:12]}…" if
                                                               isinstance(sha, str) else ""))
            else:
                lines.append(f"    {src}")
        if len(sources) > 10:
            lines.append(f"    … {len(sources) - 10} more")
        mapping = prov["mapping"]
        if isinstance(mapping, dict):
            where = prov.get("mapping_file") or mapping.get("path", mapping.get("name"))
            lines.append(f"  mapping    {where + ' (embedded)' if where else '(embedded)'}")
        elif mapping:
            lines.append(f"  mapping    {mapping}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from gaitdata.commands.common import print_json
    from gaitdata.lerobot import Dataset

    ds = Dataset.open(args.path)
    s = summary(ds)
    if not args.no_cycles:
        s["cycles"] = cycles_summary(ds)
    if args.json:
        print_json(s)
    else:
        print(render(s))
    return 0
