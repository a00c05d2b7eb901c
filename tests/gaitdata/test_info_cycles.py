"""`gait info` reports the gait cycles found by automatic event detection (never failing)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gaitdata.lerobot import Feature, write_dataset, write_example_dataset


def test_info_counts_cycles_of_a_walking_dataset(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    write_example_dataset(tmp_path / "ex")
    status, out, _ = run_gait("info", tmp_path / "ex", "--json")
    assert status == 0
    cyc = json.loads(out)["cycles"]
    meta = json.loads((tmp_path / "ex" / "meta" / "gaitdata.json").read_text())
    logged = sum(len(e["heel_strike_s"]) for e in meta["episodes"].values())
    # complete cycles lie between consecutive heel strikes of one episode
    assert 0 < cyc["count"] <= logged - cyc["episodes"]
    assert 0.8 < cyc["duration_s"]["mean"] < 1.4 and 0.5 < cyc["stance_fraction_mean"] < 0.7
    status, text, _ = run_gait("info", tmp_path / "ex")
    assert status == 0 and f"gait cycles  {cyc['count']} in" in text


def test_info_says_why_when_no_cycles(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    xy = np.column_stack([np.linspace(0, 1, 50), np.zeros(50)]).astype(np.float32)
    write_dataset(tmp_path / "xy", [({"observation.state": xy}, "drive")], fps=10,
                  features={"observation.state": Feature("float32", (2,), ["x", "y"])})
    status, text, err = run_gait("info", tmp_path / "xy")
    assert status == 0 and err == ""
    assert "gait cycles  none found: " in text and "no event source" in text
    status, text, _ = run_gait("info", tmp_path / "xy", "--no-cycles")
    assert status == 0 and "gait cycles" not in text
