"""A new user's device logs, mapped from ``gait inspect`` output alone, ingested and checked
against the file's own samples: a MATLAB v5 and v7.3 struct-of-arrays controller log (time in ms
as uint32, N×4 per-phase parameter matrices, int FSM state, logical heel-strike flags) and a CSV
with units in a second header row. Plus the mistakes such a user makes with them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.io as sio

from gaitdata.errors import MappingError
from gaitdata.lerobot import Dataset
from gaitdata.mapping import Mapping
from gaitdata.pipeline import ingest_with_summary

N = 500  # 500 Hz, 1 s


def _truth() -> dict[str, Any]:
    t_ms = (np.arange(N) * 2).astype(np.uint32)
    t = t_ms / 1000.0
    phase = (t * 2.0) % 1.0  # two strides per second
    hs = np.zeros(N, bool)
    hs[[0, 250]] = True
    return {
        "t_ms": t_ms,
        "knee_deg": 30.0 * np.sin(2 * np.pi * t) + 30.0,
        "Fz_N": np.where(phase < 0.6, 800.0 * np.sin(np.pi * phase / 0.6), 0.0),
        "state": np.floor(phase * 4).astype(np.int32),
        "HS": hs,
        "K": np.tile([3.0, 2.0, 0.5, 0.3], (N, 1)) + np.arange(N)[:, None] * 1e-3,
    }


def _write_v5(path: Path, tr: dict[str, Any]) -> None:
    data = {
        "enc": {"knee_deg": tr["knee_deg"].reshape(-1, 1), "label": "knee encoder"},
        "lc": {"Fz_N": tr["Fz_N"].reshape(-1, 1)},
        "ctrl": {"K": tr["K"]},
        "fsm": {"state": tr["state"].reshape(-1, 1)},
        "flags": {"HS": tr["HS"].reshape(-1, 1)},
        "t_ms": tr["t_ms"].reshape(-1, 1),
    }
    sio.savemat(path, {"data": data})


def _write_v73(path: Path, tr: dict[str, Any]) -> None:
    import h5py

    classes = {"double": np.float64, "uint32": np.uint32, "int32": np.int32, "logical": np.uint8}

    def put(g: Any, name: str, arr: Any, mclass: str) -> None:
        a = np.asarray(arr)
        a = a.reshape(1, -1) if a.ndim == 1 else a.T  # MATLAB stores column-major
        d = g.create_dataset(name, data=a.astype(classes[mclass]))
        d.attrs["MATLAB_class"] = np.bytes_(mclass)
        if mclass == "logical":
            d.attrs["MATLAB_int_decode"] = np.int32(1)

    with h5py.File(path, "w", userblock_size=512) as f:
        g = f.create_group("data")
        g.attrs["MATLAB_class"] = np.bytes_("struct")
        for sub in ("enc", "lc", "ctrl", "fsm", "flags"):
            g.create_group(sub).attrs["MATLAB_class"] = np.bytes_("struct")
        put(g["enc"], "knee_deg", tr["knee_deg"], "double")
        put(g["lc"], "Fz_N", tr["Fz_N"], "double")
        put(g["ctrl"], "K", tr["K"], "double")
        put(g["fsm"], "state", tr["state"], "int32")
        put(g["flags"], "HS", tr["HS"], "logical")
        put(g, "t_ms", tr["t_ms"], "uint32")
    with path.open("r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 .".ljust(116) +
                 b"\x00" * 8 + b"\x00\x02IM")


MAT_MAPPING = """\
fps = 100
[time]
topic = "data"
field = "t_ms"
unit = "ms"
[features."observation.state"]
knee = { topic = "data.enc", field = "knee_deg", unit = "deg" }
fz = { topic = "data.lc", field = "Fz_N", unit = "N" }
[features."observation.phase"]
state = { topic = "data.fsm", field = "state", dtype = "int64" }
[features.action]
K_stf = { topic = "data.ctrl", field = "K[0]", interp = "hold" }
K_swe = { topic = "data.ctrl", field = "K[3]", interp = "hold" }
[events]
heel_strike = { topic = "data.flags", field = "HS", kind = "flag" }
"""


@pytest.fixture(params=["v5", "v73"])
def mat_log(request: pytest.FixtureRequest, tmp_path: Path) -> tuple[Path, dict[str, Any]]:
    tr = _truth()
    path = tmp_path / f"ctrl_{request.param}.mat"
    (_write_v5 if request.param == "v5" else _write_v73)(path, tr)
    return path, tr


def test_inspect_names_what_the_mapping_uses(run_gait: Any, mat_log: tuple[Path, Any]) -> None:
    path, _ = mat_log
    code, out, err = run_gait("inspect", str(path), "--json")
    assert code == 0, err
    streams = {s["name"]: s for s in json.loads(out)["streams"]}
    assert streams["data.ctrl"]["fields"] == ["K[0]", "K[1]", "K[2]", "K[3]"]
    assert "knee_deg" in streams["data.enc"]["fields"]
    assert any('field = "t_ms", unit = "ms"' in n for n in streams["data"]["notes"])


def test_struct_of_arrays_log_matches_its_samples(
    run_gait: Any, mat_log: tuple[Path, Any], tmp_path: Path
) -> None:
    path, tr = mat_log
    m = tmp_path / "m.toml"
    m.write_text(MAT_MAPPING)
    out = tmp_path / "ds"
    code, _, err = run_gait("ingest", str(path), "--mapping", str(m), "--out", str(out),
                            "--no-progress")
    assert code == 0, err
    ds = Dataset.open(out)
    assert ds.num_frames == 100  # 0 .. 998 ms on a 10 ms grid
    x = ds.to_numpy("observation.state")
    np.testing.assert_allclose(x[:, 0], tr["knee_deg"][::5], atol=1e-4)
    np.testing.assert_allclose(x[:, 1], tr["Fz_N"][::5], atol=1e-3)
    np.testing.assert_array_equal(ds.to_numpy("observation.phase").ravel(), tr["state"][::5])
    a = ds.to_numpy("action")
    np.testing.assert_allclose(a[:, 0], tr["K"][::5, 0], atol=1e-6)
    np.testing.assert_allclose(a[:, 1], tr["K"][::5, 3], atol=1e-6)
    assert ds.episode_metadata(0)["events"]["heel_strike"] == [0.0, 0.5]
    code, cyc_out, err = run_gait("cycles", str(out), "--contact", "observation.state.fz",
                                  "--json")
    assert code == 0, err
    cycles = json.loads(cyc_out)["episodes"][0]["cycles"]
    assert len(cycles) == 1
    assert cycles[0]["duration_s"] == pytest.approx(0.5, abs=0.011)


def test_time_field_named_in_ms_without_unit_is_an_error(tmp_path: Path) -> None:
    """``t_ms`` read with the default unit "s" would stretch the log 1000× (400k frames)."""
    text = MAT_MAPPING.replace('unit = "ms"\n', "")
    with pytest.raises(MappingError) as info:
        Mapping.from_dict(__import__("tomllib").loads(text), source="m.toml")
    assert info.value.problems == [
        'm.toml: time.unit: missing, and the time field "t_ms" is named in ms: add unit = "ms" '
        '(the default "s" would stretch the recording 1000×)'
    ]


def test_text_field_error_lists_the_series_and_the_mapping_key(
    run_gait: Any, tmp_path: Path
) -> None:
    path = tmp_path / "ctrl.mat"
    _write_v5(path, _truth())
    m = tmp_path / "m.toml"
    m.write_text(MAT_MAPPING.replace('field = "knee_deg"', 'field = "label"'))
    out = tmp_path / "ds"
    code, _, err = run_gait("ingest", str(path), "--mapping", str(m), "--out", str(out))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "data.enc.label is char" in lines[0]
    assert "(series: knee_deg)" in lines[0]
    assert lines[0].endswith(f'[{m}: features."observation.state".knee]')
    assert not out.exists()


def test_typos_name_the_mapping_key_path(run_gait: Any, tmp_path: Path) -> None:
    path = tmp_path / "ctrl.mat"
    _write_v5(path, _truth())
    m = tmp_path / "m.toml"
    m.write_text(
        MAT_MAPPING.replace('"knee_deg"', '"knee_dg"')
        .replace('topic = "data.lc"', 'topic = "data.lcc"')
        .replace('field = "HS"', 'field = "hs"')
    )
    code, _, err = run_gait("ingest", str(path), "--mapping", str(m), "--out",
                            str(tmp_path / "ds"))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 3
    assert "no array 'knee_dg' (arrays: knee_deg)" in lines[0]
    assert lines[0].endswith(f'[{m}: features."observation.state".knee]')
    assert "no struct 'data.lcc'" in lines[1]
    assert lines[1].endswith(f'[{m}: features."observation.state".fz]')
    assert "no array 'hs' (arrays: HS)" in lines[2]
    assert lines[2].endswith(f"[{m}: events.heel_strike]")


# ---------------------------------------------------------------------- CSV with a units row
def _write_units_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    t_ms = np.arange(0, 1000, 4)
    knee = 30.0 * np.sin(2 * np.pi * t_ms / 1000.0) + 30.0
    rows = ["time,knee_angle,grf_z,hs", "ms,deg,N,-"]
    rows += [f"{t},{k:.6f},{t / 10:.1f},{int(t % 500 == 0)}" for t, k in zip(t_ms, knee,
                                                                              strict=True)]
    path.write_text("\n".join(rows) + "\n")
    return t_ms, knee


CSV_MAPPING = """\
fps = 100
[time]
topic = ""
field = "time"
unit = "ms"
[features."observation.state"]
knee = { topic = "", field = "knee_angle", unit = "deg" }
grf = { topic = "", field = "grf_z" }
[events]
heel_strike = { topic = "", field = "hs", kind = "flag" }
"""


def test_units_row_gives_units_not_labels(run_gait: Any, tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    _write_units_csv(path)
    code, out, err = run_gait("inspect", str(path), "--json")
    assert code == 0, err
    s = json.loads(out)["streams"][0]
    assert s["fields"] == ["time", "knee_angle", "grf_z", "hs"]
    assert s["units"] == {"time": "ms", "knee_angle": "deg", "grf_z": "N"}
    assert s["rate_hz"] == pytest.approx(250.0)
    assert s["notes"][0].startswith("one header row + a units row")


def test_units_csv_ingests_its_samples_and_hints_missing_units(
    run_gait: Any, tmp_path: Path
) -> None:
    path = tmp_path / "log.csv"
    t_ms, knee = _write_units_csv(path)
    m = tmp_path / "m.toml"
    m.write_text(CSV_MAPPING)
    ds, summary = ingest_with_summary([path], mapping=m, out=tmp_path / "ds", progress=False)
    assert ds.num_frames == 100
    grid_ms = np.arange(100) * 10.0  # the 100 fps frames, linear between the 4 ms samples
    np.testing.assert_allclose(ds.to_numpy("observation.state.knee"),
                               np.interp(grid_ms, t_ms, knee), atol=1e-4)
    np.testing.assert_allclose(ds.to_numpy("observation.state.grf"), grid_ms / 10, atol=1e-4)
    assert ds.episode_metadata(0)["events"]["heel_strike"] == [0.0, 0.5]
    hints = [w for w in summary.to_dict()["warnings"] if "unit" in w]
    assert hints == [
        f'{path}: features."observation.state".grf: the file gives unit \'N\' for grf_z, the '
        'mapping none; add unit = "N" to record it in the dataset'
    ]


def test_time_unit_contradicting_the_units_row_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    _write_units_csv(path)
    out = tmp_path / "ds"
    with pytest.raises(MappingError) as info:
        ingest_with_summary([path], mapping=__import__("tomllib").loads(
            CSV_MAPPING.replace('unit = "ms"\n', "")), out=out, progress=False)
    assert len(info.value.problems) == 1
    assert "the file's header gives the unit 'ms', the mapping 's'" in info.value.problems[0]
    assert 'set [time] unit = "ms"' in info.value.problems[0]
    assert not out.exists()


def test_gaitmap_axis_row_is_not_a_units_row(gait_data_dir: Path) -> None:
    """Real file: its second header row (acc_x, gyr_z ...) holds labels, not units."""
    from gaitdata.sources import open_reader

    r = open_reader(gait_data_dir / "gaitmap_imu_sample.csv")
    try:
        s = r.inspect().streams[0]
    finally:
        r.close()
    assert "left_sensor.acc_x" in s.fields and "right_sensor.gyr_z" in s.fields
    assert s.units == {}


def test_semicolon_csv_with_decimal_commas(tmp_path: Path) -> None:
    """A spreadsheet export from a decimal-comma locale: ";" separated, "0,01" numbers."""
    path = tmp_path / "export.csv"
    path.write_text("time;knee\ns;deg\n0,000;1,5\n0,010;-1,6e-1\n0,020;2\n")
    ds, summary = ingest_with_summary(
        [path],
        mapping={"fps": 100, "time": {"field": "time", "unit": "s"},
                 "features": {"x": {"k": {"topic": "", "field": "knee", "unit": "deg"}}}},
        out=tmp_path / "ds", progress=False)
    np.testing.assert_allclose(ds.to_numpy("x").ravel(), [1.5, -0.16, 2.0], atol=1e-6)
    assert summary.warnings == [f'{path}: decimal commas: numbers like "0,5" read as 0.5']


def test_int64_of_fractional_samples_shows_a_plain_number(tmp_path: Path) -> None:
    path = tmp_path / "ctrl.mat"
    _write_v5(path, _truth())
    text = MAT_MAPPING.replace('unit = "deg"', 'dtype = "int64"')
    with pytest.raises(MappingError) as info:
        ingest_with_summary([path], mapping=__import__("tomllib").loads(text),
                            out=tmp_path / "ds", progress=False)
    (line,) = info.value.problems
    assert "np.float64" not in line
    first_fraction = 30.0 * np.sin(2 * np.pi * 0.01) + 30.0  # frame 1 (frame 0 is 30.0)
    assert f"not whole numbers (e.g. {first_fraction:.10g})" in line
    assert '(features."observation.state".knee)' in line


def test_cycle_plot_is_readable_like_any_file(run_gait: Any, tmp_path: Path) -> None:
    import os
    import stat

    path = tmp_path / "ctrl.mat"
    _write_v5(path, _truth())
    m = tmp_path / "m.toml"
    m.write_text(MAT_MAPPING)
    out = tmp_path / "ds"
    assert run_gait("ingest", str(path), "--mapping", str(m), "--out", str(out),
                    "--no-progress")[0] == 0
    png = tmp_path / "plot.png"
    umask = os.umask(0o022)
    try:
        code, stdout, err = run_gait("cycles", str(out), "--plot", str(png), "--feature",
                                     "observation.state.knee")
    finally:
        os.umask(umask)
    assert code == 0, err
    assert stdout.strip().endswith(f"plot: {png} (1 cycles)")
    assert stat.S_IMODE(png.stat().st_mode) == 0o644
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_info_lists_the_logged_events_and_the_mapping_file(
    run_gait: Any, tmp_path: Path
) -> None:
    path = tmp_path / "ctrl.mat"
    _write_v5(path, _truth())
    m = tmp_path / "m.toml"
    m.write_text(MAT_MAPPING)
    out = tmp_path / "ds"
    assert run_gait("ingest", str(path), "--mapping", str(m), "--out", str(out),
                    "--no-progress")[0] == 0
    code, text, err = run_gait("info", str(out))
    assert code == 0, err
    assert "events (exact times in the episode metadata)\n  heel_strike: 2 in 1 of 1 episodes" \
        in text
    assert f"  mapping    {m} (embedded)" in text
    code, js, err = run_gait("info", str(out), "--json")
    assert code == 0, err
    d = json.loads(js)
    assert d["events"] == {"heel_strike": {"count": 2, "episodes": 1}}
    assert d["provenance"]["mapping_file"] == str(m)


def test_text_column_used_twice_names_each_mapping_entry(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    path.write_text("time,knee,label\n0,1,a\n0.01,2,b\n0.02,3,c\n")
    mapping = {"fps": 100, "time": {"field": "time", "unit": "s"},
               "features": {"x": {"k": {"topic": "", "field": "label"}}},
               "events": {"hs": {"topic": "", "field": "label", "kind": "flag"}}}
    with pytest.raises(MappingError) as info:
        ingest_with_summary([path], mapping=mapping, out=tmp_path / "ds", progress=False)
    assert info.value.problems == [
        f"{path}: label: column 'label' holds text, not numbers [mapping: features.x.k]",
        f"{path}: [events] hs: column 'label' holds text, not numbers [mapping: events.hs]",
    ]
    assert not (tmp_path / "ds").exists()


@pytest.mark.parametrize(
    ("unit_row", "units"),
    [
        ("sec,degrees,N", {"Time": "s", "Knee": "degrees", "Load": "N"}),
        ("[ms],[deg],[N]", {"Time": "ms", "Knee": "deg", "Load": "N"}),
        ("msec,rad,-", {"Time": "ms", "Knee": "rad"}),
    ],
)
def test_units_row_spellings(tmp_path: Path, unit_row: str, units: dict[str, str]) -> None:
    from gaitdata.sources import open_reader

    path = tmp_path / "u.csv"
    path.write_text(f"Time,Knee,Load\n{unit_row}\n0,1,2\n10,2,3\n")
    r = open_reader(path)
    try:
        s = r.inspect().streams[0]
    finally:
        r.close()
    assert s.fields == ["Time", "Knee", "Load"]
    assert s.units == units


def test_second_label_row_is_not_mistaken_for_units(tmp_path: Path) -> None:
    from gaitdata.sources import open_reader

    path = tmp_path / "l.csv"
    path.write_text("left,left,right\nknee,ankle,knee\n1,2,3\n4,5,6\n")
    r = open_reader(path)
    try:
        s = r.inspect().streams[0]
    finally:
        r.close()
    assert s.fields == ["left.knee", "left.ankle", "right.knee"]
    assert s.units == {}


def test_struct_path_written_into_field_says_how_to_split_it(
    mat_log: tuple[Path, Any], tmp_path: Path
) -> None:
    path, _ = mat_log
    mapping = {"fps": 100, "time": {"topic": "", "field": "data.t_ms", "unit": "ms"},
               "features": {"x": {"k": {"topic": "", "field": "data.enc.knee_deg"},
                                  "K": {"topic": "data", "field": "ctrl.K[2]"}}}}
    with pytest.raises(MappingError) as info:
        ingest_with_summary([path], mapping=mapping, out=tmp_path / "ds", progress=False)
    p = info.value.problems
    assert len(p) == 3
    assert p[0].endswith('; write topic = "data", field = "t_ms" [mapping: time]')
    assert p[1].endswith('; write topic = "data.enc", field = "knee_deg" [mapping: features.x.k]')
    assert p[2].endswith('; write topic = "data.ctrl", field = "K[2]" [mapping: features.x.K]')
