"""Data files written elsewhere: the part protocol of :class:`~gaitdata.lerobot.DatasetWriter`.

A cluster ingest (:mod:`gaitdata.pipeline.cluster`) writes one dataset with many processes::

    coordinator: DatasetWriter(root)               worker
    ────────────────────────────────               ──────────────────────────────────────────────
    writer.part_spec(chunk, file, first_episode,   part = DatasetWriter.open_part(spec): a writer
      first_frame, task) -> PartSpec (picklable)     of ONE data file in PARTS_DIR of the staging
                                             ──>     folder, with the global offsets of the spec
                                                   part.add_episode(...)  (as the local path)
    writer.adopt_part(written), in input order <── part.finish_part() -> WrittenPart: its data
      (rows, stats, metadata; never frames)          file renamed onto data/chunk-CCC/file-FFF,
    writer.close(): stats, meta, rename (atomic)     its episodes' rows, stats and metadata

The coordinator assigns the offsets in input order, so the adopted parts make the same episodes
table as one writer would. A part is written in its own folder and renamed onto its final path:
a task run again replaces it, never corrupts it; what a killed worker leaves in
:data:`PARTS_DIR` is removed before the dataset is finalised.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.lerobot._format import DATA_PATH, Feature

__all__ = ["PARTS_DIR", "PartSpec", "WrittenPart", "remove_part_folders"]

PARTS_DIR = ".parts"
"""Inside a staging folder: the part writers' temporary folders (removed before finalising)."""


@dataclass(frozen=True)
class PartSpec:
    """One data file a worker writes into a staging folder (see :meth:`DatasetWriter.open_part`).

    ``first_episode`` / ``first_frame``: the global episode index and frame ``index`` of its first
    row, assigned by the coordinator in input order.
    """

    staging: str
    fps: int
    features: dict[str, Feature]
    user_info: dict[str, dict[str, Any]] | None
    robot_type: str | None
    chunks_size: int
    chunk_index: int
    file_index: int
    first_episode: int
    first_frame: int
    tasks: dict[str, int]

    def folder(self) -> Path:
        """The part writer's own folder (in :data:`PARTS_DIR` of the staging folder); a
        :class:`ConfigError` when the staging folder is gone (never recreated)."""
        staging = Path(self.staging)
        if not staging.is_dir():  # never recreate a staging folder the coordinator removed
            raise ConfigError(f"{staging}: the staging folder is gone (ingest cancelled?)")
        return staging / PARTS_DIR / f"part-{self.chunk_index:03d}-{self.file_index:03d}"

    def publish(self, data_file: Path | None) -> None:
        """Move the part's data file (if it wrote one) onto its final path in the staging folder,
        by rename."""
        if data_file is None:
            return
        rel = DATA_PATH.format(chunk_index=self.chunk_index, file_index=self.file_index)
        dest = Path(self.staging) / rel
        dest.parent.mkdir(exist_ok=True)  # no parents: staging/data exists or we stop
        os.replace(data_file, dest)


@dataclass
class WrittenPart:
    """What a part writer wrote: per episode its episodes-table row (bounds, stats), its per-feature
    stats arrays and its metadata; ``frames`` in all. Small: no frame data."""

    chunk_index: int
    file_index: int
    first_episode: int
    first_frame: int
    frames: int
    rows: list[dict[str, Any]]
    stats: dict[str, list[dict[str, NDArray[Any]]]]
    episode_meta: dict[str, Any]
    tasks: dict[str, int]

    def check_follows(self, root: Path, num_episodes: int, total_frames: int) -> None:
        """A :class:`ConfigError` unless this part starts where a dataset at ``num_episodes``
        episodes, ``total_frames`` frames ends (parts are adopted in input order)."""
        if (self.first_episode, self.first_frame) != (num_episodes, total_frames):
            raise ConfigError(
                f"{root}: part {self.chunk_index}/{self.file_index} starts at episode "
                f"{self.first_episode}, frame {self.first_frame}, but the dataset is at episode "
                f"{num_episodes}, frame {total_frames}: adopt parts in input order"
            )

    def merge_into(
        self,
        *,
        tasks: dict[str, int],
        rows: list[dict[str, Any]],
        stats: dict[str, list[dict[str, NDArray[Any]]]],
        episode_meta: dict[str, Any],
    ) -> None:
        """Add this part's tasks, episodes rows, per-episode stats and metadata to a writer's."""
        for task, i in self.tasks.items():
            tasks.setdefault(task, i)
        rows.extend(self.rows)
        for name, per_ep in self.stats.items():
            stats.setdefault(name, []).extend(per_ep)
        episode_meta.update(self.episode_meta)


def remove_part_folders(staging: Path) -> None:
    """Remove what part writers left in ``staging`` (a killed worker's leftovers)."""
    import shutil

    shutil.rmtree(staging / PARTS_DIR, ignore_errors=True)
