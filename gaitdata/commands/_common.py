"""Helpers shared by the command modules (standard library only at import time)."""

from __future__ import annotations

import json
import math
import sys
from typing import Any


def to_jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays turned into Python values and NaN/inf into ``None``."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy array or scalar
        return to_jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    return str(obj)


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented, strictly valid JSON on stdout."""
    json.dump(to_jsonable(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def warn(command: str, message: str) -> None:
    """One warning line on stderr."""
    print(f"gait {command}: warning: {message}", file=sys.stderr)
