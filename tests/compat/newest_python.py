"""Find a Python >= 3.12 on this machine for the newest-lerobot environment (standard library only).

lerobot >= 0.5 requires Python >= 3.12 while the project runs on 3.11, so the compatibility test
builds ``.cache/lerobot-latest-env`` from another interpreter. Looked for, in this order:
``$GAITDATA_PY312``; ``python3.12``, ``python3.13`` on PATH;
``~/.pyenv/versions/3.1[2-9]*/bin/python3`` (3.12 before 3.13: lerobot's own; newest patch first).
A candidate counts only if it runs and reports a version >= 3.12 (a pyenv shim whose version is not
installed fails to run and is passed over).

    python newest_python.py   # the interpreter's path, or (exit 1) a line saying there is none
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

MIN_VERSION = (3, 12)
HOW_TO_GET_ONE = ("install one (e.g. `pyenv install 3.12`, or your distribution's python3.12) "
                  "or point $GAITDATA_PY312 at it")


def candidates() -> list[str]:
    """Interpreter paths to try, in order of preference (duplicates removed)."""
    out: list[str] = []
    env = os.environ.get("GAITDATA_PY312")
    if env:
        out.append(env)
    for name in ("python3.12", "python3.13"):
        found = shutil.which(name)
        if found:
            out.append(found)
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    # the oldest supported minor first (3.12: lerobot's own), its newest patch first
    def key(p: Path) -> tuple[int, int]:
        v = [int(x) if x.isdigit() else 0 for x in [*p.parent.parent.name.split("."), "0"][1:3]]
        return v[0], -v[1]
    out.extend(str(p) for p in sorted(pyenv.glob("3.1[2-9]*/bin/python3"), key=key))
    return list(dict.fromkeys(out))


def version_of(python: str) -> tuple[int, int] | None:
    """(major, minor) the interpreter reports, or None if it does not run."""
    try:
        proc = subprocess.run([python, "-c", "import sys; print(*sys.version_info[:2])"],
                              capture_output=True, text=True, timeout=60, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    parts = proc.stdout.split()
    if proc.returncode != 0 or len(parts) != 2 or not all(p.isdigit() for p in parts):
        return None
    return int(parts[0]), int(parts[1])


def find_python312() -> str | None:
    """The first candidate that runs as Python >= 3.12, or None."""
    for python in candidates():
        v = version_of(python)
        if v is not None and v >= MIN_VERSION:
            return python
    return None


def missing_message() -> str:
    """The one line printed when no interpreter was found."""
    return ("newest lerobot (>= 0.5) NOT checked: no Python >= 3.12 found ($GAITDATA_PY312, "
            "python3.12/python3.13 on PATH, ~/.pyenv/versions/3.1[2-9]*/bin/python3); "
            f"{HOW_TO_GET_ONE}; only lerobot 0.4.4 was checked")


if __name__ == "__main__":
    found = find_python312()
    if found is None:
        print(missing_message(), file=sys.stderr)
        sys.exit(1)
    print(found)
