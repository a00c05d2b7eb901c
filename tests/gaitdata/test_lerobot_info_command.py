"""`gait info PATH [--json]` on the example dataset and on bad input."""

from __future__ import annotations

import json
from pathlib import Path

from gaitdata.lerobot import write_example_dataset


def test_info_human_table(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    write_example_dataset(tmp_path / "ex")
    status, out, err = run_gait("info", tmp_path / "ex")
    assert status == 0 and err == ""
    assert "episodes   3   frames 1901   fps 100   duration 19.01 s" in out
    assert "level walking, fast cadence  (1 episodes)" in out
    line = next(s for s in out.splitlines() if "load_z_n" in s)
    assert line.split()[:2] == ["load_z_n", "N"]
    assert "knee_angle_rad" in out and "rad/s" in out
    assert "synthetic://gaitdata.lerobot.example" in out


def test_info_json(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    ds = write_example_dataset(tmp_path / "ex")
    status, out, _ = run_gait("info", tmp_path / "ex", "--json")
    assert status == 0
    s = json.loads(out)
    assert (s["episodes"], s["frames"], s["fps"]) == (3, 1901, 100)
    assert s["duration_s"] == 19.01
    assert [t["task"] for t in s["tasks"]] == ds.tasks
    state = next(f for f in s["features"] if f["name"] == "observation.state")
    load = state["dims"][2]
    assert load["name"] == "load_z_n" and load["unit"] == "N"
    x = ds.to_numpy("observation.state.load_z_n").astype(float)
    assert load["min"] == float(x.min()) and load["max"] == float(x.max())
    assert abs(load["mean"] - x.mean()) < 1e-9 * abs(x.mean())
    assert s["provenance"]["sources"][0]["path"].startswith("synthetic://")


def test_info_bad_dataset_exit_2_one_line_per_problem(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    root = tmp_path / "ex"
    write_example_dataset(root)
    info = json.loads((root / "meta/info.json").read_text())
    info["total_frames"] = 5
    info["fps"] = 0
    (root / "meta/info.json").write_text(json.dumps(info))
    status, out, err = run_gait("info", root)
    lines = err.strip().splitlines()
    assert status == 2 and out == ""
    assert len(lines) >= 2 and all(s.startswith("gait info: error: ") for s in lines)
    assert any("'fps' is 0" in s for s in lines) and any("'total_frames' is 5" in s for s in lines)
    assert "Traceback" not in err
