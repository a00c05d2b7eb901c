"""``gait inspect FILE``: what a recording holds, so a mapping can be written from it."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

HELP = "show the topics / structs / columns of a recording (to write a mapping)"
DESCRIPTION = """\
Show what a recording holds: every stream (ROS topic, MATLAB struct, table, C3D group) with its
type, sample count, rate, time span and fields (with units when the file says them), the events
and metadata the file carries, and notes such as header-vs-log clock skew. Every field path shown
can be used as `field = "..."` in a mapping (`[i]` stands for an array index: write `position[0]`,
or `field = "position", key = "knee"` to pick a JointState element by name; see `gait ingest
--help` for the mapping format).

examples:
  gait inspect session.mcap
  gait inspect trial.c3d --json
  gait inspect custom.bag --msg-dir msgs/
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="a recording: .bag, .mcap, .db3, bag folder, .mat, "
                   ".csv/.tsv/.txt/.parquet, .c3d")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--msg-dir", metavar="DIR", default=None,
                   help="folder of custom .msg/.idl definitions for message types the file lacks")


def _seconds(ns: int | None) -> str:
    return "?" if ns is None else f"{ns / 1e9:.3f}"


def inspection_dict(insp: Any) -> dict[str, Any]:
    """An :class:`~gaitdata.recording.Inspection` as plain JSON values."""
    streams = []
    for s in insp.streams:
        duration = (
            (s.end_ns - s.start_ns) / 1e9 if s.start_ns is not None and s.end_ns is not None
            else None
        )
        streams.append({
            "name": s.name,
            "type": s.type,
            "count": s.count,
            "rate_hz": s.rate_hz,
            "start_ns": s.start_ns,
            "end_ns": s.end_ns,
            "duration_s": duration,
            "fields": list(s.fields),
            "units": dict(s.units),
            "ranges": {k: [float(a), float(b)] for k, (a, b) in s.ranges.items()},
            "notes": list(s.notes),
        })
    return {
        "path": str(insp.path),
        "format": insp.format,
        "streams": streams,
        "events": dict(insp.events),
        "metadata": dict(insp.metadata),
        "notes": list(insp.notes),
    }


def inspection_lines(insp: Any) -> list[str]:
    """The human-readable listing, one line each."""
    d = inspection_dict(insp)
    out = [f"{d['path']}  [{d['format']}]  {len(d['streams'])} stream(s)"]
    for s in d["streams"]:
        rate = f"{s['rate_hz']:.3f} Hz" if s["rate_hz"] is not None else "rate ?"
        span = ""
        if s["start_ns"] is not None or s["end_ns"] is not None:
            dur = f" ({s['duration_s']:.3f} s)" if s["duration_s"] is not None else ""
            span = f"  t {_seconds(s['start_ns'])} .. {_seconds(s['end_ns'])} s{dur}"
        out.append(f"  {s['name'] or '(table)'}  {s['type']}  {s['count']} sample(s)  {rate}{span}")
        units, ranges = s["units"], s["ranges"]
        for f in s["fields"]:
            unit = f"  [{units[f]}]" if f in units else ""
            rng = f"  min {ranges[f][0]:.6g}  max {ranges[f][1]:.6g}" if f in ranges else ""
            out.append(f"      {f}{unit}{rng}")
        out.extend(f"      note: {n}" for n in s["notes"])
    if d["events"]:
        out.append("events:")
        out.extend(f"  {name}: {n}" for name, n in d["events"].items())
    if d["metadata"]:
        out.append("metadata:")
        out.extend(f"  {k}: {v}" for k, v in d["metadata"].items())
    if d["notes"]:
        out.append("notes:")
        out.extend(f"  {n}" for n in d["notes"])
    return out


def field_ranges(reader: Any, insp: Any) -> None:
    """Fill each stream's ``ranges`` (min, max per field) where the reader did not: files whose
    arrays are read whole (MATLAB, tables, C3D) are read once more in full. A file that cannot be
    read that way keeps its listing without ranges."""
    import numpy as np

    if any(s.ranges for s in insp.streams) or insp.format in ("ros1", "ros2", "mcap"):
        return
    from gaitdata.recording import TimeSpec

    try:
        rec = reader.read(None)
    except Exception:  # best effort: a reader that cannot read everything keeps its listing
        try:  # no time base: the values do not depend on one
            rec = reader.read(None, time=TimeSpec(rate_hz=1.0))
        except Exception:
            return
    by_name = {s.name: s for s in insp.streams}
    for ref, series in rec.series.items():
        stream = by_name.get(ref.topic)
        v = np.asarray(series.values)
        if stream is None or v.dtype.kind not in "fiub" or not v.size:
            continue
        f = v[np.isfinite(v)] if v.dtype.kind == "f" else v
        if f.size:
            stream.ranges[ref.field] = (float(f.min()), float(f.max()))


def run(args: argparse.Namespace) -> int:
    from gaitdata.commands.common import print_json
    from gaitdata.sources import open_reader

    reader = open_reader(args.file, msg_dir=args.msg_dir)
    try:
        insp = reader.inspect()
        field_ranges(reader, insp)
    finally:
        reader.close()
    try:
        if args.json:
            print_json(inspection_dict(insp))
        else:
            print("\n".join(inspection_lines(insp)))
        sys.stdout.flush()
    except BrokenPipeError:  # `gait inspect big.c3d | head`: the reader went away, not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return 0
