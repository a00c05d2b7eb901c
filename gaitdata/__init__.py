"""gaitdata: recorded gait logs -> LeRobot v3.0 datasets -> gait cycles and transition tuples.

The data layer of the toolkit. It never imports ``learners`` or ``replay``, torch or cvxpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from gaitdata.errors import (
    ConfigError,
    DatasetFormatError,
    GaitDataError,
    MappingError,
    NotFittedError,
    PolicyFormatError,
    SafetyGateViolation,
    SourceError,
)
from gaitdata.util import VERSION as __version__

if TYPE_CHECKING:
    from gaitdata.lerobot import Dataset
    from gaitdata.pipeline import ingest, read_recording

__all__ = [
    "ConfigError",
    "Dataset",
    "DatasetFormatError",
    "GaitDataError",
    "MappingError",
    "NotFittedError",
    "PolicyFormatError",
    "SafetyGateViolation",
    "SourceError",
    "__version__",
    "ingest",
    "read_recording",
]

_LAZY = {
    "Dataset": ("gaitdata.lerobot", "Dataset"),
    "ingest": ("gaitdata.pipeline", "ingest"),
    "read_recording": ("gaitdata.pipeline", "read_recording"),
    "gait": ("gaitdata.gait", None),
    "tuples": ("gaitdata.tuples", None),
}


def __getattr__(name: str) -> Any:  # PEP 562: keep `import gaitdata` light
    if name in _LAZY:
        import importlib

        module_name, attr = _LAZY[name]
        module = importlib.import_module(module_name)
        return module if attr is None else getattr(module, attr)
    raise AttributeError(f"module 'gaitdata' has no attribute {name!r}")
