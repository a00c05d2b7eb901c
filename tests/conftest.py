"""Shared fixtures: where the real recordings are, hermetic temp paths, and CLI invocation."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

# CI runs on a shared 2-core machine: property tests are judged on their answers, not on speed.
settings.register_profile(
    "gaitdata", deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True
)
settings.load_profile("gaitdata")

REPO = Path(__file__).resolve().parents[1]

# reusable test helpers of this folder (``knee_tuples``) importable by name
if str(Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))


def shared_data_dir() -> Path:
    """``../shared/data`` beside the clone (CI lays a copy there), or ``$GAITDATA_SHARED_DATA``."""
    env = os.environ.get("GAITDATA_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The real recordings written by other people (read-only); missing data fails, never skips."""
    d = shared_data_dir()
    assert d.is_dir(), f"real test data not found at {d}; set GAITDATA_SHARED_DATA"
    return d


@pytest.fixture(scope="session")
def bags_dir(shared_data: Path) -> Path:
    return shared_data / "bags"


@pytest.fixture(scope="session")
def gait_data_dir(shared_data: Path) -> Path:
    return shared_data / "gait"


@pytest.fixture
def run_gait(capsys: pytest.CaptureFixture[str]):  # type: ignore[no-untyped-def]
    """Run ``gait ARGS…`` in-process; returns (exit status, stdout, stderr)."""
    from gaitdata.cli import main

    def _run(*args: str) -> tuple[int, str, str]:
        status = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return status, out, err

    return _run
