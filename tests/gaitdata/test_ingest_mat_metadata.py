"""MATLAB episode metadata (issue 25, item 6): scoped to the episode's own struct — another
trial's scalars never mix in — and complete, or explicitly truncated with a count."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from labfactory import write_mat_v5

from gaitdata.lerobot import Dataset
from gaitdata.pipeline import ingest_with_summary


def _trial(mass_kg: float, speed: float, n: int = 300) -> dict[str, Any]:
    t = np.arange(n) / 100.0
    return {"Sensors": {"t": t, "knee": np.sin(t)}, "mass_kg": mass_kg, "speed_m_s": speed,
            "side": "right"}


def _ingest(src: Path, topic: str, out: Path) -> tuple[dict[str, Any], list[str]]:
    mapping = {
        "fps": 100, "time": {"topic": topic, "field": "t", "unit": "s"},
        "features": {"x": {"knee": {"topic": topic, "field": "knee"}}},
    }
    _, summary = ingest_with_summary([src], mapping=mapping, out=out, progress=False)
    return Dataset.open(out).episode_metadata(0), summary.warnings


def test_metadata_is_the_episodes_own_trial_and_the_file_level_values(tmp_path: Path) -> None:
    src = write_mat_v5(tmp_path / "two_trials.mat", {
        "Trial1": _trial(61.0, 1.1), "Trial2": _trial(83.5, 1.4), "g": 9.81, "subject": "S07",
    })
    meta, _ = _ingest(src, "Trial2.Sensors", tmp_path / "ds")
    assert meta["parameters"] == {"Trial2.mass_kg": 83.5, "Trial2.speed_m_s": 1.4, "g": 9.81}
    assert meta["text"] == {"Trial2.side": "right", "subject": "S07"}
    assert meta["parameters_scope"] == "Trial2"
    assert "parameters_truncated" not in meta
    meta1, _ = _ingest(src, "Trial1.Sensors", tmp_path / "ds1")
    assert meta1["parameters"]["Trial1.mass_kg"] == 61.0
    assert not [k for k in meta1["parameters"] if k.startswith("Trial2")]


def test_many_scalars_are_kept_to_a_stated_count(tmp_path: Path) -> None:
    n_params = 1234
    log = _trial(70.0, 1.0)
    log["cfg"] = {f"p{i:04d}": float(i) for i in range(n_params)}
    src = write_mat_v5(tmp_path / "big.mat", {"log": log})
    meta, warnings = _ingest(src, "log.Sensors", tmp_path / "ds")
    total = n_params + 2 + 1  # cfg.*, mass_kg and speed_m_s, side (text)
    kept = len(meta["parameters"]) + len(meta.get("text", {}))
    assert meta["parameters_truncated"] == {"kept": kept, "of": total}
    assert kept == 1000
    assert any(f"episode metadata: kept 1000 of {total}" in w for w in warnings), warnings
