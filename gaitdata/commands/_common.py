"""Helpers shared by the command modules (standard library only at import time)."""

from __future__ import annotations

import json
import sys
from typing import Any

from gaitdata._json import to_jsonable

__all__ = ["print_json", "to_jsonable", "warn"]


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented, strictly valid JSON on stdout."""
    json.dump(to_jsonable(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def warn(command: str, message: str) -> None:
    """One warning line on stderr."""
    print(f"gait {command}: warning: {message}", file=sys.stderr)
