"""What an ingest reports: the sources, per-file results and the closing summary (and its text).

:class:`SourceInfo` is one input recording as stored in ``meta/gaitdata.json``; :class:`FileResult`
is what reading and aligning one source produced; :class:`IngestSummary` is what went in, what
came out and what was left out, as a dict (``--json``) or as lines for the terminal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from gaitdata.align import AlignedEpisode, Span

__all__ = ["FileResult", "IngestSummary", "SourceInfo", "account_file"]


@dataclass(frozen=True)
class SourceInfo:
    """One input recording as stored in ``meta/gaitdata.json``."""

    path: str
    format: str
    sha256: str
    size_bytes: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": self.path,
            "format": self.format,
            "sha256": self.sha256,
            "size_bytes": self.size_bytes,
        }


@dataclass
class FileResult:
    """What reading and aligning one source produced (returned by
    :func:`~gaitdata.pipeline.process_file`)."""

    path: str
    format: str
    episodes: list[AlignedEpisode]
    dropped: list[Span] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    events_outside: dict[str, int] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)


@dataclass
class IngestSummary:
    """The closing summary of an ingest: what went in, what came out, what was left out."""

    out: str
    appended: bool
    files: list[dict[str, Any]] = field(default_factory=list)
    episodes: int = 0
    frames: int = 0
    total_episodes: int = 0
    total_frames: int = 0
    dropped: list[dict[str, Any]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0
    #: with ``profile=True``: seconds and entries per phase (:mod:`gaitdata.profiling`)
    profile: dict[str, dict[str, float]] | None = None
    skipped: list[dict[str, Any]] = field(default_factory=list)
    """Bad-input files left out (``skip_bad``): ``{"path", "error": [lines]}``."""

    def to_dict(self) -> dict[str, Any]:
        extra = {"profile": self.profile} if self.profile is not None else {}
        return {
            **extra,
            "out": self.out,
            "appended": self.appended,
            "episodes": self.episodes,
            "frames": self.frames,
            "total_episodes": self.total_episodes,
            "total_frames": self.total_frames,
            "files": self.files,
            "dropped": self.dropped,
            "warnings": self.warnings,
            "skipped": self.skipped,
            "elapsed_s": self.elapsed_s,
        }

    def lines(self, max_items: int = 20) -> list[str]:
        """The human-readable summary, one line each (at most ``max_items`` spans / warnings)."""
        verb = "appended to" if self.appended else "wrote"
        out = [
            f"{verb} {self.out}: {self.episodes} episode(s), {self.frames} frame(s) from "
            f"{len(self.files)} file(s) in {self.elapsed_s:.2f} s"
        ]
        if self.appended:
            out.append(
                f"dataset now holds {self.total_episodes} episode(s), {self.total_frames} frame(s)"
            )
        for f in self.files:
            extra = "".join(f" + {k}: {v}" for k, v in f.get("with", {}).items())
            out.append(
                f"  {f['path']}{extra} [{f['format']}]: {f['episodes']} episode(s), "
                f"{f['frames']} frame(s)"
            )
        if self.dropped:
            total = sum(d["duration_s"] for d in self.dropped)
            out.append(f"dropped or trimmed: {len(self.dropped)} span(s), {total:.3f} s in all")
            for d in self.dropped[:max_items]:
                out.append(f"  {d['file']}: {d['duration_s']:.3f} s: {d['reason']}")
            if len(self.dropped) > max_items:
                out.append(f"  ... and {len(self.dropped) - max_items} more (all in --json)")
        if self.skipped:
            out.append(f"skipped (bad input): {len(self.skipped)} file(s)")
            out.extend(f"  {s['path']}: {s['error'][0]}" for s in self.skipped[:max_items])
        if self.warnings:
            out.append(f"warnings: {len(self.warnings)}")
            out.extend(f"  {w}" for w in self.warnings[:max_items])
            if len(self.warnings) > max_items:
                out.append(f"  ... and {len(self.warnings) - max_items} more (all in --json)")
        if self.profile is not None:
            out.append(f"profile (wall clock, {self.elapsed_s:.3f} s in all; nested phases "
                       "count in their parent too):")
            width = max((len(k) for k in self.profile), default=5)
            for name, p in self.profile.items():
                share = 100.0 * p["seconds"] / self.elapsed_s if self.elapsed_s else 0.0
                out.append(f"  {name:<{width}} {p['seconds']:8.3f} s {share:5.1f} %  "
                           f"({int(p['calls'])}x)")
        return out


def account_file(
    summary: IngestSummary, info: SourceInfo, res: FileResult, frames: int
) -> list[str]:
    """Add one file's result to the summary; returns why it gave no episodes (empty if it did)."""
    why_none: list[str] = []
    if not res.episodes:
        why = [d.reason for d in res.dropped] + [w for w in res.warnings if "no episodes" in w]
        why_none = [f"{info.path}: {r}" for r in why or ["no common time span"]]
        summary.warnings.append(
            f"{info.path}: gave no episodes ({'; '.join(why) or 'no common time span'})"
        )
    summary.files.append(
        {
            "path": info.path,
            "format": res.format,
            "sha256": info.sha256,
            "size_bytes": info.size_bytes,
            "episodes": len(res.episodes),
            "frames": frames,
            **({"with": {k: v["path"] for k, v in res.metadata["files"].items()}}
               if isinstance(res.metadata.get("files"), dict) else {}),
        }
    )
    summary.episodes += len(res.episodes)
    summary.frames += frames
    for d in res.dropped:
        summary.dropped.append({"file": info.path, **d.to_dict()})
    summary.warnings.extend(res.warnings)
    for name, n in res.events_outside.items():
        summary.warnings.append(f"{info.path}: {n} {name!r} event(s) outside every episode")
    return why_none
