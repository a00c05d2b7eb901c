"""Finding the Python >= 3.12 for the newest-lerobot environment, and the line printed without one.

Known answers from interpreters built here: this test's own interpreter (3.11, the project's) must
be refused, a fake ``python3.12`` on PATH that reports 3.12 must be taken, and with nothing to
find the script exits 1 with the line naming what was searched and what to install.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent / "newest_python.py"


def _run(env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(SCRIPT)], env=env, capture_output=True, text=True,
                          timeout=120, check=False)


def _bare_env(tmp_path: Path, **extra: str) -> dict[str, str]:
    """PATH without any python3.12/3.13, an empty pyenv root, a fresh HOME."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    return {"PATH": f"{bin_dir}:/usr/bin:/bin", "HOME": str(tmp_path),
            "PYENV_ROOT": str(tmp_path / "no-pyenv"), **extra}


def test_no_python312_says_so_and_what_to_install(tmp_path: Path) -> None:
    assert sys.version_info[:2] < (3, 12)  # the project's interpreter: must be refused
    proc = _run(_bare_env(tmp_path, GAITDATA_PY312=sys.executable))
    assert proc.returncode == 1 and proc.stdout == ""
    line = proc.stderr.strip()
    assert line.startswith("newest lerobot (>= 0.5) NOT checked: no Python >= 3.12 found")
    for needle in ("$GAITDATA_PY312", "python3.12/python3.13 on PATH", "~/.pyenv/versions",
                   "pyenv install 3.12", "only lerobot 0.4.4 was checked"):
        assert needle in line, line


def test_a_python312_on_path_is_found_and_a_broken_one_skipped(tmp_path: Path) -> None:
    env = _bare_env(tmp_path, GAITDATA_PY312=str(tmp_path / "missing" / "python"))
    fake = tmp_path / "bin" / "python3.12"  # answers the version probe as 3.12 would
    fake.write_text("#!/bin/sh\necho 3 12\n")
    fake.chmod(0o755)
    shim = tmp_path / "bin" / "python3.13"  # a pyenv shim of a version not selected: fails
    shim.write_text("#!/bin/sh\necho 'pyenv: python3.13: command not found' >&2\nexit 127\n")
    shim.chmod(0o755)
    proc = _run(env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(fake)


def test_pyenv_versions_are_searched_312_first(tmp_path: Path) -> None:
    root = tmp_path / "pyenv"
    for v in ("3.13.0", "3.12.1", "3.12.9", "3.11.7"):
        exe = root / "versions" / v / "bin" / "python3"
        exe.parent.mkdir(parents=True)
        exe.write_text(f"#!/bin/sh\necho {v.split('.')[0]} {v.split('.')[1]}\n")
        exe.chmod(0o755)
    env = _bare_env(tmp_path)
    env["PYENV_ROOT"] = str(root)
    proc = _run(env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(root / "versions" / "3.12.9" / "bin" / "python3")
