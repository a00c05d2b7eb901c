"""LeRobot v3.0 datasets written and read with pyarrow directly (no lerobot import).

:class:`DatasetWriter` / :func:`write_dataset` write, :class:`Dataset` opens and validates (every
problem at once in one :class:`~gaitdata.errors.DatasetFormatError`), :class:`Feature` describes a
column. The format matches what lerobot 0.4.4 writes (tests/compat checks it with the real library).
"""

from __future__ import annotations

from gaitdata.lerobot._format import (
    CODEBASE_VERSION,
    DEFAULT_FEATURES,
    STATS_KEYS,
    Feature,
    feature_dim_names,
)
from gaitdata.lerobot.example import write_example_dataset
from gaitdata.lerobot.parts import PartSpec, WrittenPart
from gaitdata.lerobot.reader import Dataset, dataset_sha256
from gaitdata.lerobot.writer import DatasetWriter, write_dataset

__all__ = [
    "CODEBASE_VERSION",
    "DEFAULT_FEATURES",
    "STATS_KEYS",
    "Dataset",
    "DatasetWriter",
    "Feature",
    "PartSpec",
    "WrittenPart",
    "dataset_sha256",
    "feature_dim_names",
    "write_dataset",
    "write_example_dataset",
]
