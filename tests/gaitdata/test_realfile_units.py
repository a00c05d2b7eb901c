"""Units that cannot be right, on a MATLAB v5 file written with scipy: a knee angle in degrees
declared rad, a seconds time vector declared ms, a per-sample dt array that disagrees with the
timestamps; and `gait inspect` shows min/max per field so a user can judge the units."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import scipy.io
from realfiles import write_toml

RATE = 250.0


def _mat(tmp: Path, dt_scale: float = 1.0) -> Path:
    n = 2000
    t = np.arange(n) / RATE
    knee_deg = 33.0 + 32.4 * np.sin(2 * np.pi * 0.9 * t)  # 0.6 … 65.4 degrees
    path = tmp / "log.mat"
    scipy.io.savemat(path, {"Log": {"time": t.reshape(-1, 1), "knee": knee_deg.reshape(-1, 1),
                                    "dt": np.full((n, 1), dt_scale / RATE)}})
    return path


def _mapping(tmp: Path, *, unit: str = "s", scale: str = "") -> Path:
    return write_toml(tmp / "m.toml", f"""
fps = 100
[time]
topic = "Log"
field = "time"
unit = "{unit}"
[features."observation.state"]
knee_angle = {{ topic = "Log", field = "knee", unit = "rad"{scale} }}
""")


def test_degrees_declared_rad_are_refused(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    mat = _mat(tmp_path)
    status, _out, err = run_gait("ingest", mat, "--mapping", _mapping(tmp_path),
                                "--out", tmp_path / "ds")
    assert status == 2 and not (tmp_path / "ds").exists()
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "knee_angle" in lines[0] and "more than a full turn" in lines[0]
    assert "scale = 0.017453292519943295" in lines[0]
    # with the scale the angle is in rad and the ingest goes through
    m = _mapping(tmp_path, scale=", scale = 0.017453292519943295")
    status, _out, err = run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ok", "--json")
    assert status == 0, err
    peak = json.loads((tmp_path / "ok" / "meta" / "stats.json").read_text())[
        "observation.state"]["max"][0]
    assert abs(peak - np.deg2rad(65.4)) < 0.01


def test_seconds_declared_ms_names_the_implied_rate(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    mat = _mat(tmp_path)
    m = _mapping(tmp_path, unit="ms", scale=", scale = 0.017453292519943295")
    status, _out, err = run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 2 and not (tmp_path / "ds").exists()
    assert "implies a sample rate of 250 kHz" in err and 'set [time] unit = "s"' in err


def test_per_sample_dt_is_checked_against_the_timestamps(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    mat = _mat(tmp_path, dt_scale=2.0)  # logged dt says 125 Hz, the timestamps 250 Hz
    m = _mapping(tmp_path, scale=", scale = 0.017453292519943295")
    status, out, err = run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ds", "--json")
    assert status == 0, err
    warnings = json.loads(out)["warnings"]
    assert any("Log.dt" in w and "per-sample" in w and "timestamps win" in w for w in warnings)


def test_inspect_shows_min_max(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    status, out, err = run_gait("inspect", _mat(tmp_path), "--json")
    assert status == 0, err
    log = next(s for s in json.loads(out)["streams"] if s["name"] == "Log")
    lo, hi = log["ranges"]["knee"]
    assert 0.5 < lo < 0.7 and 65.0 < hi < 65.5
    status, out, _ = run_gait("inspect", _mat(tmp_path))
    assert any(line.strip().startswith("knee") and "max 65.4" in line
               for line in out.splitlines())


def test_cumulative_phase_angle_passes(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    t = np.arange(1000) / RATE
    mat = tmp_path / "phase.mat"
    scipy.io.savemat(mat, {"Log": {"time": t.reshape(-1, 1),
                                   "phase": (2 * np.pi * 0.9 * t).reshape(-1, 1)}})
    m = write_toml(tmp_path / "m.toml", """
fps = 100
[time]
topic = "Log"
field = "time"
[features."observation.state"]
phase_angle = { topic = "Log", field = "phase", unit = "rad" }
""")
    status, _, err = run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 0, err


def test_values_beyond_float32_are_refused(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    t = np.arange(500) / RATE
    mat = tmp_path / "big.mat"
    scipy.io.savemat(mat, {"Log": {"time": t.reshape(-1, 1), "x": np.full((500, 1), 1e39)}})
    m = write_toml(tmp_path / "m.toml", """
fps = 100
[time]
topic = "Log"
field = "time"
[features."observation.state"]
x = { topic = "Log", field = "x" }
""")
    status, _, err = run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 2 and "beyond the float32 range" in err and "float64" in err
