"""``gait ingest --profile``: where the time went, per phase (read raw bytes, decode, align...)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from bagfactory import write_bag

from gaitdata.profiling import Profile, phase, profiling, timed

MAPPING_TOML = """
fps = 100
task = "profile"
[features."observation.state"]
knee = { topic = "/knee/joint_states", field = "position", key = "knee" }
load = { topic = "/load_cell", field = "wrench.force.z" }
"""
PHASES = {"validate sources", "read", "read: raw bytes", "read: decode", "read: sort", "align",
          "write episodes", "finalise dataset", "open the result", "hash sources (worker thread)"}


def test_phases_are_counted_only_inside_profiling() -> None:
    with phase("outside"):
        pass
    assert list(timed("outside", [1, 2])) == [1, 2]
    with profiling() as prof:
        with phase("a"), phase("a: b"):
            pass
        with phase("a"):
            pass
        assert list(timed("it", iter([1, 2, 3]))) == [1, 2, 3]
    assert list(prof.seconds) == ["a: b", "a", "it"]  # order of first exit
    assert prof.calls == {"a: b": 1, "a": 2, "it": 4}  # three items and the final StopIteration
    assert prof.seconds["a"] >= prof.seconds["a: b"] >= 0.0
    assert isinstance(prof, Profile) and "outside" not in prof.seconds
    assert prof.to_dict()["a"]["calls"] == 2


def test_cli_ingest_profile(
    tmp_path: Path, run_gait: Callable[..., tuple[int, str, str]]
) -> None:
    bag = write_bag(tmp_path / "log.bag", "ros1", duration_s=0.5)
    (tmp_path / "m.toml").write_text(MAPPING_TOML)
    args = ["ingest", bag, "--mapping", tmp_path / "m.toml", "--no-progress", "--profile"]
    status, out, err = run_gait(*args, "--out", tmp_path / "a")
    assert status == 0, err
    assert "profile (wall clock" in out and "read: decode" in out
    status, out, err = run_gait(*args, "--out", tmp_path / "b", "--json")
    assert status == 0, err
    prof = json.loads(out)["profile"]
    assert set(prof) >= PHASES
    assert all(p["seconds"] >= 0.0 and p["calls"] >= 1 for p in prof.values())
    assert prof["read"]["seconds"] >= prof["read: decode"]["seconds"]
    status, out, err = run_gait(*args[:-1], "--out", tmp_path / "c", "--json")
    assert status == 0, err
    assert "profile" not in json.loads(out)
