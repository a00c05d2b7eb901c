"""LeRobot v3.0 datasets written and read with pyarrow directly (no lerobot import).

:class:`DatasetWriter` / :func:`write_dataset` write, :class:`Dataset` opens and validates (every
problem at once in one :class:`~gaitdata.errors.DatasetFormatError`), :class:`Feature` describes a
column; :mod:`.edit` merges, splits, deletes, selects and renames (new datasets), :mod:`.card`
writes the README.md dataset card. The format matches what lerobot 0.4.4 writes (tests/compat
checks it with the real library). The writer and the edits are imported on first use;
opening, validating and writing a dataset import no pandas (only reads that return a
DataFrame do; the writer builds its arrow arrays from numpy buffers, :mod:`._arrays`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from gaitdata.lerobot._format import (
    CODEBASE_VERSION,
    DEFAULT_FEATURES,
    STATS_KEYS,
    Feature,
    feature_dim_names,
)
from gaitdata.lerobot.reader import Dataset, dataset_sha256

if TYPE_CHECKING:
    from gaitdata.lerobot.card import dataset_card
    from gaitdata.lerobot.edit import (
        delete_episodes,
        merge_datasets,
        parse_predicate,
        rename_task,
        select_features,
        split_dataset,
    )
    from gaitdata.lerobot.example import write_example_dataset
    from gaitdata.lerobot.parts import PartSpec, WrittenPart
    from gaitdata.lerobot.writer import DatasetWriter, write_dataset

_LAZY = {
    "PartSpec": "gaitdata.lerobot.parts",
    "WrittenPart": "gaitdata.lerobot.parts",
    "dataset_card": "gaitdata.lerobot.card",
    "DatasetWriter": "gaitdata.lerobot.writer",
    "write_dataset": "gaitdata.lerobot.writer",
    "write_example_dataset": "gaitdata.lerobot.example",
    **{name: "gaitdata.lerobot.edit" for name in (
        "delete_episodes", "merge_datasets", "parse_predicate", "rename_task", "select_features",
        "split_dataset")},
}

__all__ = [
    "CODEBASE_VERSION",
    "DEFAULT_FEATURES",
    "STATS_KEYS",
    "Dataset",
    "DatasetWriter",
    "Feature",
    "PartSpec",
    "WrittenPart",
    "dataset_card",
    "dataset_sha256",
    "delete_episodes",
    "feature_dim_names",
    "merge_datasets",
    "parse_predicate",
    "rename_task",
    "select_features",
    "split_dataset",
    "write_dataset",
    "write_example_dataset",
]


def __getattr__(name: str) -> Any:
    """The writer's names (and the card's, the parts'), imported on first access (module
    ``__getattr__``, PEP 562): ``gait info`` needs the reader only (issue 31)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'gaitdata.lerobot' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
