"""The environment `make test` built is exactly the committed lock (requirements/main.txt).

Every distribution installed for this interpreter — transitive ones, pip and setuptools included —
has the locked version, and nothing outside the lock is installed (the project itself excepted).
`make test-latest` leaves this one test out: its environment is unlocked on purpose and it prints
the same comparison as its report.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("lock_tool", REPO / "requirements" / "lock.py")
assert _spec is not None and _spec.loader is not None
lock_tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(lock_tool)


def test_installed_distributions_equal_the_lock() -> None:
    pins = lock_tool.parse(REPO / "requirements" / "main.txt")
    have = lock_tool.installed(sys.executable)
    assert have.pop("gaitdata", None) is not None, "the project itself is installed (editable)"
    assert lock_tool.diff(pins, have) == []


def test_lock_pins_every_runtime_and_dev_dependency() -> None:
    pins = lock_tool.parse(REPO / "requirements" / "main.txt")
    for name in ("numpy", "pandas", "pyarrow", "torch", "mypy", "ruff", "pytest", "rosbags",
                 "cvxpy", "scikit-learn", "stable-baselines3", "mujoco", "gymnasium", "dask"):
        assert name in pins, name
    assert pins["torch"].startswith("2.13.0")


def test_lock_diff_names_what_changed(tmp_path: Path) -> None:
    old, new = tmp_path / "old.txt", tmp_path / "new.txt"
    old.write_text("# c\nNumPy==2.0.0\nscipy==1.0\ngone==1\n")
    new.write_text("numpy==2.1.0\nscipy==1.0\nfresh_pkg==3\n")
    assert lock_tool.diff(lock_tool.parse(old), lock_tool.parse(new)) == [
        "+ fresh-pkg==3  (new)",
        "- gone==1  (gone)",
        "~ numpy 2.0.0 -> 2.1.0",
    ]


def test_lerobot_lock_pins_the_compat_environment() -> None:
    pins = lock_tool.parse(REPO / "requirements" / "lerobot.txt")
    assert pins["lerobot"] == "0.4.4"
    assert pins["torch"] == "2.14.1" and pins["torchvision"] == "0.29.1"
