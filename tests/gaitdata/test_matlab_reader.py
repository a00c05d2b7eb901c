"""MATLAB reader: generated v5 / v7.3 controller logs checked value by value, the real Falisse
struct file, time bases (per struct, units, rate), flags -> events, bad input, end-to-end ingest."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import labfactory as lf
import numpy as np
import pytest
import scipy.io as sio
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.errors import MappingError, SourceError
from gaitdata.recording import EventSpec, FieldRef, TimeSpec
from gaitdata.sources import matlab, open_reader

REPO = Path(__file__).resolve().parents[2]
RECIPE = REPO / "datasets" / "matlab-prosthesis-example" / "mapping.toml"
CO = "ControllerOutputs"
WRITERS = {"v5": lf.write_mat_v5, "v73": lf.write_mat_v73}
TIME = TimeSpec(CO, "time_out", "s", per_topic={"Sensors": "t"})


@pytest.fixture(scope="module")
def log() -> lf.ControllerLog:
    return lf.controller_log()


@pytest.fixture(params=["v5", "v73"])
def log_file(request: pytest.FixtureRequest, tmp_path: Path, log: lf.ControllerLog) -> Path:
    return WRITERS[request.param](tmp_path / f"log_{request.param}.mat", log.data)


def _ns(t: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


# ----------------------------------------------------------------------------- file layout
def test_v73_file_has_matlab_layout(tmp_path: Path, log: lf.ControllerLog) -> None:
    import h5py

    p = lf.write_mat_v73(tmp_path / "x.mat", log.data)
    head = p.read_bytes()[:128]
    assert head.startswith(b"MATLAB 7.3 MAT-file")
    assert head[126:128] == b"IM"
    assert sio.matlab.matfile_version(str(p))[0] == 2  # scipy recognises v7.3 and refuses it
    with h5py.File(p, "r") as f:
        assert f[CO].attrs["MATLAB_class"] == b"struct"
        assert f[CO]["K"].shape == (4, 3000)  # column-major: MATLAB 3000×4 stored transposed
        assert f[CO]["HS"].attrs["MATLAB_class"] == b"logical"


# ----------------------------------------------------------------------------- inspect
def test_inspect_lists_structs_arrays_and_time(log_file: Path) -> None:
    ins = open_reader(log_file).inspect()
    by = {s.name: s for s in ins.streams}
    assert {CO, "Sensors", "Sensors.LoadCell"} <= set(by)
    co = by[CO]
    assert co.count == 3000 and co.rate_hz == pytest.approx(500.0)
    assert co.start_ns == 250_000_000
    assert {"knee_angle", "K[0]", "K[3]", "theta_e[2]", "fsm_state", "HS", "time_out"} <= set(
        co.fields
    )
    assert "K" not in co.fields and "dt" not in co.fields  # matrix -> columns; scalar -> note
    assert co.units["knee_angle"] == "rad"
    assert any("fsm_state: int32 3000×1" in n for n in co.notes)
    assert any("dt = 0.002" in n for n in co.notes)
    assert by["Sensors"].rate_hz == pytest.approx(1000.0) and by["Sensors"].count == 6000
    assert by["Sensors.LoadCell"].fields == ["Fz", "Mx"]
    assert by["Sensors.LoadCell"].rate_hz == pytest.approx(1000.0)  # enclosing struct's clock
    assert any('per_topic = { "Sensors" = "t" }' in n for n in ins.notes)
    assert ins.metadata["mat_version"] in ("5", "7.3")


# ----------------------------------------------------------------------------- read
def test_read_controller_log_value_by_value(log_file: Path, log: lf.ControllerLog) -> None:
    o, s = log.outputs, log.sensors
    refs = [FieldRef(CO, "knee_angle"), FieldRef(CO, "knee_velocity"), FieldRef(CO, "load_cell_Fz")]
    refs += [FieldRef(CO, f"{p}[{j}]") for p in ("K", "B", "theta_e") for j in range(4)]
    refs += [FieldRef(CO, "fsm_state"), FieldRef(CO, "HS")]
    refs += [FieldRef("Sensors", f"shank_gyro[{j}]") for j in range(3)]
    refs += [FieldRef("Sensors.LoadCell", "Fz"), FieldRef("Sensors.LoadCell", "Mx")]
    rec = open_reader(log_file).read(
        refs, time=TIME, events=[EventSpec("heel_strike", CO, "HS", "flag")]
    )
    t_co, t_s = _ns(o["time_out"]), _ns(s["t"])
    for ref in refs:
        ser = rec.series[ref]
        base, _, idx = ref.field.partition("[")
        if ref.topic == CO:
            src = o[base]
            np.testing.assert_array_equal(ser.t_log_ns, t_co)
        elif ref.topic == "Sensors":
            src = s[base]
            np.testing.assert_array_equal(ser.t_log_ns, t_s)
        else:
            src = s["LoadCell"][base]
            np.testing.assert_array_equal(ser.t_log_ns, t_s)
        want = src[:, int(idx[:-1])] if idx else src
        np.testing.assert_array_equal(ser.values.astype(want.dtype), want)
        assert ser.values.shape == (want.shape[0],)
    assert rec.series[FieldRef(CO, "fsm_state")].values.dtype == np.int32
    assert rec.series[FieldRef(CO, "knee_angle")].values.dtype == np.float64
    assert rec.series[FieldRef(CO, "knee_angle")].unit == "rad"
    # every heel-strike flag is an event, at the exact logged time
    np.testing.assert_array_equal(rec.events["heel_strike"], _ns(log.hs_times_s))
    assert rec.events["heel_strike"].size == int(np.count_nonzero(o["HS"])) == 5
    assert rec.warnings == []


def test_v73_keeps_logical_as_bool(tmp_path: Path, log: lf.ControllerLog) -> None:
    p = lf.write_mat_v73(tmp_path / "x.mat", log.data)
    rec = open_reader(p).read([FieldRef(CO, "HS")], time=TIME)
    assert rec.series[FieldRef(CO, "HS")].values.dtype == np.bool_


def test_read_all_fields_without_time_uses_each_structs_own_clock(log_file: Path) -> None:
    rec = open_reader(log_file).read(None)
    assert FieldRef(CO, "K[3]") in rec.series
    assert FieldRef("Sensors.LoadCell", "Fz") in rec.series
    assert rec.series[FieldRef("Sensors.LoadCell", "Fz")].t_log_ns.size == 6000
    assert any("no [time] given" in w for w in rec.warnings)


@pytest.mark.parametrize("unit", ["s", "ms", "us", "ns"])
def test_time_units_convert_exactly(tmp_path: Path, unit: str) -> None:
    per = {"s": 1_000_000_000, "ms": 1_000_000, "us": 1_000, "ns": 1}[unit]
    ticks = np.array([0, 3, 7, 12, 20], dtype=np.int64)
    data = {"L": {"t": ticks.astype(np.uint32), "x": np.arange(5.0), "tf": ticks * 0.5}}
    p = lf.write_mat_v73(tmp_path / "u.mat", data)
    rec = open_reader(p).read([FieldRef("L", "x")], time=TimeSpec("L", "t", unit))
    np.testing.assert_array_equal(rec.series[FieldRef("L", "x")].t_log_ns, ticks * per)
    rec = open_reader(p).read([FieldRef("L", "x")], time=TimeSpec("L", "tf", unit))
    np.testing.assert_array_equal(
        rec.series[FieldRef("L", "x")].t_log_ns, np.round(ticks * 0.5 * per).astype(np.int64)
    )


def test_rate_hz_time_base_and_counter(tmp_path: Path) -> None:
    data = {"D": {"n": np.arange(10, 16, dtype=np.int32), "x": np.arange(6.0) * 2}}
    p = lf.write_mat_v5(tmp_path / "r.mat", data)
    rec = open_reader(p).read([FieldRef("D", "x")], time=TimeSpec(rate_hz=250.0))
    np.testing.assert_array_equal(
        rec.series[FieldRef("D", "x")].t_log_ns, np.arange(6, dtype=np.int64) * 4_000_000
    )
    rec = open_reader(p).read([FieldRef("D", "x")], time=TimeSpec("D", "n", rate_hz=250.0))
    np.testing.assert_array_equal(
        rec.series[FieldRef("D", "x")].t_log_ns, np.arange(10, 16, dtype=np.int64) * 4_000_000
    )


def test_transposed_channel_rows_follow_the_time_base(tmp_path: Path) -> None:
    t = np.arange(7) * 0.01
    rows = np.arange(21.0).reshape(3, 7)  # 3 channels × 7 samples (k×N)
    p = lf.write_mat_v73(tmp_path / "k.mat", {"S": {"time": t, "emg": rows}})
    rec = open_reader(p).read([FieldRef("S", "emg[1]")], time=TimeSpec("S", "time"))
    np.testing.assert_array_equal(rec.series[FieldRef("S", "emg[1]")].values, rows[1])
    assert "emg[2]" in open_reader(p).inspect().streams[0].fields


def test_logged_period_that_disagrees_is_reported_and_timestamps_win(tmp_path: Path) -> None:
    t = np.arange(100) * 0.002
    data = {"C": {"time_out": t, "x": np.arange(100.0), "dt": np.float64(0.001)}}
    p = lf.write_mat_v5(tmp_path / "p.mat", data)
    ins = open_reader(p).inspect()
    notes = " ".join(ins.streams[0].notes)
    assert "disagrees" in notes and "timestamps win" in notes
    rec = open_reader(p).read([FieldRef("C", "x")], time=TimeSpec("C", "time_out"))
    np.testing.assert_array_equal(rec.series[FieldRef("C", "x")].t_log_ns, _ns(t))
    assert any("timestamps win" in w for w in rec.warnings)


def test_struct_with_own_clock_of_same_length_warns(tmp_path: Path) -> None:
    data = {
        "A": {"t": np.arange(5) * 0.1, "x": np.zeros(5)},
        "B": {"t": np.arange(5) * 0.2, "y": np.ones(5)},
    }
    p = lf.write_mat_v5(tmp_path / "w.mat", data)
    rec = open_reader(p).read([FieldRef("A", "x"), FieldRef("B", "y")], time=TimeSpec("A", "t"))
    assert any("own time-like array 'B.t'" in w for w in rec.warnings)


# ----------------------------------------------------------------------------- bad input
def test_unequal_lengths_under_one_time_base_is_an_error(log_file: Path) -> None:
    with pytest.raises(MappingError) as ei:
        open_reader(log_file).read(
            [FieldRef("Sensors.LoadCell", "Fz")], time=TimeSpec(CO, "time_out")
        )
    (line,) = ei.value.problems
    assert "Sensors.LoadCell.Fz has 6000 samples" in line and "has 3000" in line
    assert 'per_topic = { "Sensors" = "t" }' in line


def test_all_mapping_problems_at_once(log_file: Path) -> None:
    refs = [
        FieldRef("Nope", "x"),
        FieldRef(CO, "kne_angle"),
        FieldRef(CO, "K"),
        FieldRef(CO, "knee_angle[0]"),
        FieldRef(CO, "K[4]"),
        FieldRef(CO, "dt"),
        FieldRef(CO, "knee_angle_unit"),
    ]
    events = [EventSpec("hs", CO, "HSX", "flag"), EventSpec("hs2", CO, "HS", "time")]
    with pytest.raises(MappingError) as ei:
        open_reader(log_file).read(refs, time=TimeSpec(CO, "time_out", "min"), events=events)
    p = ei.value.problems
    text = "\n".join(p)
    assert len(p) == 10, text
    assert "unit 'min'" in text
    assert "no struct 'Nope'" in text and "ControllerOutputs" in text
    assert "no array 'kne_angle'" in text and "knee_angle" in text
    assert "address a channel as K[0] … K[3]" in text
    assert "is a vector" in text
    assert "is scalar" in text and "is char" in text
    assert "no array 'HSX'" in text and "kind 'time'" in text
    assert all(str(log_file) in line for line in p)


@pytest.mark.parametrize(
    ("content", "what"),
    [(b"", "empty file"), (b"MATLAB 5.0 MAT-file, garbage" * 3, "cannot read")],
)
def test_unreadable_files_raise_source_error(tmp_path: Path, content: bytes, what: str) -> None:
    p = tmp_path / "bad.mat"
    p.write_bytes(content)
    with pytest.raises(SourceError, match=what):
        open_reader(p).inspect()


def test_truncated_v73_raises_source_error(tmp_path: Path, log: lf.ControllerLog) -> None:
    p = lf.write_mat_v73(tmp_path / "t.mat", log.data)
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 3])
    with pytest.raises(SourceError, match=str(p)):
        open_reader(p).inspect()


# ----------------------------------------------------------------------------- real file
def test_falisse_struct_file(gait_data_dir: Path) -> None:
    path = gait_data_dir / "falisse3dpredictsim_ExperimentalData.mat"
    reader = open_reader(path)
    assert isinstance(reader, matlab.MatReader)
    ins = reader.inspect()
    by = {s.name: s for s in ins.streams}
    qs = by["ExperimentalData.Q.subject1.Qs"]
    assert qs.count == 100 and len([f for f in qs.fields if f.startswith("mean[")]) == 19
    assert any("[9] knee_angle" in n for n in qs.notes)  # colheaders shown per column
    assert any("100×19×11" in n and "not a series" in n for n in qs.notes)
    assert "ExperimentalData.GRFs.subject1" in by
    raw = sio.loadmat(str(path), squeeze_me=True, struct_as_record=True)["ExperimentalData"]
    knee = raw["Q"][()]["subject1"][()]["Qs"][()]["mean"][()][:, 9]
    grf = raw["GRFs"][()]["subject1"][()]["mean"][()][:, 1]
    refs = [FieldRef("ExperimentalData.Q.subject1.Qs", "mean[9]"),
            FieldRef("ExperimentalData.GRFs.subject1", "mean[1]")]  # fmt: skip
    rec = reader.read(refs, time=TimeSpec(rate_hz=100.0))  # 100 points per gait cycle
    np.testing.assert_array_equal(rec.series[refs[0]].values, knee)
    np.testing.assert_array_equal(rec.series[refs[1]].values, grf)
    np.testing.assert_array_equal(rec.series[refs[0]].t_log_ns, np.arange(100) * 10_000_000)
    with pytest.raises(MappingError, match="not a time series"):
        reader.read([FieldRef("ExperimentalData.Q.subject1.Qs", "all[0]")],
                    time=TimeSpec(rate_hz=100.0))  # fmt: skip


# ----------------------------------------------------------------------------- properties
@settings(max_examples=25, deadline=None)
@given(
    values=st.lists(
        st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=2, max_size=40
    ),
    version=st.sampled_from(["v5", "v73"]),
)
def test_roundtrip_of_arbitrary_doubles_is_exact(
    tmp_path_factory: pytest.TempPathFactory, values: list[float], version: str
) -> None:
    x = np.asarray(values, dtype=np.float64)
    t = np.arange(x.size) * 0.004
    p = WRITERS[version](tmp_path_factory.mktemp("h") / "p.mat", {"S": {"t": t, "x": x}})
    rec = open_reader(p).read([FieldRef("S", "x")], time=TimeSpec("S", "t"))
    np.testing.assert_array_equal(rec.series[FieldRef("S", "x")].values, x)


# ----------------------------------------------------------------------------- end to end
def test_gait_inspect_and_ingest_controller_log(
    tmp_path: Path, log: lf.ControllerLog, run_gait: Any
) -> None:
    from gaitdata.lerobot import Dataset

    src = lf.write_mat_v73(tmp_path / "controller_log.mat", log.data)
    status, out, _ = run_gait("inspect", src)
    assert status == 0 and "ControllerOutputs" in out and "Sensors.LoadCell" in out
    status, out, err = run_gait("ingest", src, "--mapping", RECIPE, "--out", tmp_path / "ds")
    assert status == 0, err
    ds = Dataset.open(tmp_path / "ds")
    o, s = log.outputs, log.sensors
    n = ds.num_frames
    assert n == 3000  # 500 Hz frames on the controller's own samples
    state = ds.to_numpy("observation.state")
    np.testing.assert_array_equal(state[:, 0], o["knee_angle"][:n])
    np.testing.assert_array_equal(state[:, 1], o["knee_velocity"][:n])
    np.testing.assert_array_equal(state[:, 2], o["load_cell_Fz"][:n])
    sens = ds.to_numpy("observation.sensors")
    np.testing.assert_array_equal(sens[:, 0], s["shank_gyro"][::2, 0][:n])  # 1 kHz on its clock
    np.testing.assert_array_equal(sens[:, 1], s["LoadCell"]["Fz"][::2][:n])
    fsm = ds.to_numpy("observation.fsm_state").reshape(-1)
    assert fsm.dtype == np.int64
    np.testing.assert_array_equal(fsm, o["fsm_state"][:n])
    action = ds.to_numpy("action")
    want = np.concatenate([o["K"], o["B"], o["theta_e"]], axis=1)[:n]
    np.testing.assert_array_equal(action, want)
    events = ds.episode_metadata(0)["events"]["heel_strike"]
    np.testing.assert_allclose(events, log.hs_times_s - 0.25, rtol=0, atol=1e-12)
    flags = ds.to_numpy("events.heel_strike").reshape(-1)
    np.testing.assert_array_equal(np.flatnonzero(flags), np.flatnonzero(o["HS"]))


def test_gait_ingest_bad_mapping_fails_cleanly(
    tmp_path: Path, log: lf.ControllerLog, run_gait: Any
) -> None:
    src = lf.write_mat_v5(tmp_path / "log.mat", log.data)
    text = RECIPE.read_text().replace('per_topic = { "Sensors" = "t" }', "")
    text = text.replace('field = "knee_velocity"', 'field = "knee_vel"')
    mapping = tmp_path / "m.toml"
    mapping.write_text(text)
    status, _, err = run_gait("ingest", src, "--mapping", mapping, "--out", tmp_path / "ds")
    assert status == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert any("no array 'knee_vel'" in ln for ln in lines)
    assert sum("cannot share one time base" in ln for ln in lines) == 2  # gyro and LoadCell.Fz
    assert "Traceback" not in err
    assert not (tmp_path / "ds").exists()


# ----------------------------------------------------------------------------- struct arrays
def _trials_v5(path: Path, trials: list[dict[str, Any]]) -> Path:
    rec = np.empty((1, len(trials)), dtype=[(k, object) for k in trials[0]])
    for i, tr in enumerate(trials):
        rec[0, i] = tuple(tr[k] for k in trials[0])
    return lf.write_mat_v5(path, {"trials": rec})


@pytest.mark.parametrize("version", ["v5", "v73", "v5-cell", "v73-cell"])
def test_struct_arrays_are_addressed_by_element(tmp_path: Path, version: str) -> None:
    trials = [
        {"t": np.arange(4) * 0.1, "x": np.arange(4.0)},
        {"t": np.arange(6) * 0.1 + 2.0, "x": -np.arange(6.0)},
    ]
    p = tmp_path / "trials.mat"
    if version == "v5":
        _trials_v5(p, trials)
    elif version == "v73":
        lf.write_mat_v73(p, {"trials": trials})
    elif version == "v5-cell":  # {trial1, trial2}: a cell of structs
        lf.write_mat_v5(p, {"trials": np.array(trials, dtype=object)})
    else:
        lf.write_mat_v73(p, {"trials": lf.Cell(trials)})
    ins = open_reader(p).inspect()
    assert [(s.name, s.count) for s in ins.streams] == [("trials[0]", 4), ("trials[1]", 6)]
    time = TimeSpec(per_topic={"trials[0]": "t", "trials[1]": "t"})
    rec = open_reader(p).read([FieldRef("trials[0]", "x"), FieldRef("trials[1]", "x")], time=time)
    np.testing.assert_array_equal(rec.series[FieldRef("trials[1]", "x")].values, -np.arange(6.0))
    np.testing.assert_array_equal(
        rec.series[FieldRef("trials[1]", "x")].t_log_ns, _ns(np.arange(6) * 0.1 + 2.0)
    )
    np.testing.assert_array_equal(rec.series[FieldRef("trials[0]", "x")].values, np.arange(4.0))


def test_time_may_be_a_column_of_a_logger_matrix(tmp_path: Path) -> None:
    t = np.arange(8) * 0.005
    table = np.stack([t, np.sin(t), np.cos(t)], axis=1)  # N×3: [time, a, b]
    p = lf.write_mat_v73(tmp_path / "m.mat", {"Log": {"data": table}})
    rec = open_reader(p).read([FieldRef("Log", "data[2]")], time=TimeSpec("Log", "data[0]"))
    np.testing.assert_array_equal(rec.series[FieldRef("Log", "data[2]")].values, np.cos(t))
    np.testing.assert_array_equal(rec.series[FieldRef("Log", "data[2]")].t_log_ns, _ns(t))


def test_parameters_and_text_go_to_metadata(tmp_path: Path, log: lf.ControllerLog) -> None:
    data = dict(log.data)
    data["Settings"] = {"K_phase": np.array([120.0, 90.0, 10.0, 25.0]), "mass_kg": 81.5}
    p = lf.write_mat_v5(tmp_path / "s.mat", data)
    rec = open_reader(p).read([FieldRef(CO, "knee_angle")], time=TIME)
    assert rec.metadata["parameters"]["ControllerOutputs.dt"] == 0.002
    assert rec.metadata["parameters"]["Settings.K_phase"] == [120.0, 90.0, 10.0, 25.0]
    assert rec.metadata["parameters"]["Settings.mass_kg"] == 81.5
    assert rec.metadata["text"]["subject_id"] == "TF03"
    with pytest.raises(MappingError, match="a parameter, not a time series"):
        open_reader(p).read(
            [FieldRef("Settings", "K_phase")], time=TimeSpec(CO, "time_out", per_topic={})
        )


def test_unseen_style_log_ingests_from_a_mapping_written_from_inspect(
    tmp_path: Path, run_gait: Any
) -> None:
    """Another layout (v5, uint32 ms row-vector clock, channels in rows, double flags of several
    samples): the mapping below uses only names and hints printed by ``gait inspect``."""
    from gaitdata.lerobot import Dataset

    n = 1000
    t_ms = np.arange(n, dtype=np.uint32) * 2 + 100
    hs = np.zeros(n)
    hs[[50, 51, 52, 400, 401, 750]] = 1.0  # flags held for a few samples: 3 heel strikes
    knee = np.linspace(0.0, 1.0, n) ** 2
    b = np.tile([0.1, 0.05, 0.01, 0.02], (n, 1)).T  # 4×N
    b[:, 600:] *= 2
    trial = {
        "info": {"subject": "P07"},
        "time_ms": t_ms.reshape(1, -1),
        "enc": {"knee": knee, "ankle": -knee},
        "imp": {"K": np.tile([3.0, 2.0, 0.5, 0.8], (n, 1)), "B": b},
        "fsm": (np.arange(n) // 250 % 4).astype(float),
        "hs_flag": hs,
        "Ts": 0.002,
    }
    src = lf.write_mat_v5(tmp_path / "unseen.mat", {"trial": trial})
    status, out, _ = run_gait("inspect", src)
    assert status == 0
    for hint in ('unit = "ms"', "trial.enc", "B[3]", "hs_flag", "500.000 Hz"):
        assert hint in out
    assert "disagrees" not in out  # Ts = 0.002 s matches the 2 ms steps
    mapping = tmp_path / "m.toml"
    mapping.write_text(
        """
fps = 500
[time]
topic = "trial"
field = "time_ms"
unit = "ms"
[features."observation.state"]
dtype = "float64"
knee = { topic = "trial.enc", field = "knee" }
ankle = { topic = "trial.enc", field = "ankle" }
[features."observation.fsm"]
dtype = "int64"
state = { topic = "trial", field = "fsm" }
[features.action]
dtype = "float64"
k0 = { topic = "trial.imp", field = "K[0]" }
b3 = { topic = "trial.imp", field = "B[3]" }
[events]
heel_strike = { topic = "trial", field = "hs_flag", kind = "flag" }
"""
    )
    status, _, err = run_gait("ingest", src, "--mapping", mapping, "--out", tmp_path / "ds")
    assert status == 0, err
    ds = Dataset.open(tmp_path / "ds")
    assert ds.num_frames == n
    np.testing.assert_array_equal(ds.to_numpy("observation.state")[:, 0], knee)
    np.testing.assert_array_equal(ds.to_numpy("observation.state")[:, 1], -knee)
    np.testing.assert_array_equal(ds.to_numpy("observation.fsm").reshape(-1), trial["fsm"])
    np.testing.assert_array_equal(ds.to_numpy("action")[:, 1], b[3])
    md = ds.episode_metadata(0)
    np.testing.assert_allclose(md["events"]["heel_strike"], [0.1, 0.8, 1.5], atol=1e-12)
    assert md["text"]["trial.info.subject"] == "P07"
    assert md["parameters"]["trial.Ts"] == 0.002


def test_v4_file_with_top_level_arrays(tmp_path: Path) -> None:
    t = np.arange(6) * 0.01
    p = tmp_path / "v4.mat"
    sio.savemat(str(p), {"t": t.reshape(-1, 1), "knee": np.arange(6.0).reshape(-1, 1)}, format="4")
    ins = open_reader(p).inspect()
    assert [s.name for s in ins.streams] == [""] and "knee" in ins.streams[0].fields
    rec = open_reader(p).read([FieldRef("", "knee")], time=TimeSpec("", "t"))
    np.testing.assert_array_equal(rec.series[FieldRef("", "knee")].values, np.arange(6.0))
    np.testing.assert_array_equal(rec.series[FieldRef("", "knee")].t_log_ns, _ns(t))


def test_array_shorter_than_its_own_structs_time_is_an_error(tmp_path: Path) -> None:
    p = lf.write_mat_v5(tmp_path / "c.mat", {"C": {"t": np.arange(10) * 0.1, "x": np.ones(9)}})
    with pytest.raises(MappingError, match=r"C.x has 9 samples but the time vector of its own"):
        open_reader(p).read([FieldRef("C", "x")], time=TimeSpec("C", "t"))


def test_flag_true_at_the_first_sample_counts_and_nan_is_false(tmp_path: Path) -> None:
    t = np.arange(8) * 0.5
    flags = {"a": np.array([1, 1, 0, 1, 0, 0, 1, 1.0]), "b": np.array([np.nan, 0, 1, 1, np.nan,
                                                                        1, 0, 0])}  # fmt: skip
    p = lf.write_mat_v5(tmp_path / "f.mat", {"L": {"t": t, **flags}})
    events = [EventSpec("a", "L", "a", "flag"), EventSpec("b", "L", "b", "flag")]
    rec = open_reader(p).read([], time=TimeSpec("L", "t"), events=events)
    np.testing.assert_array_equal(rec.events["a"], _ns(t[[0, 3, 6]]))
    np.testing.assert_array_equal(rec.events["b"], _ns(t[[2, 5]]))
    warned = [w for w in rec.warnings if "already true at the first sample" in w]
    assert len(warned) == 1 and "[events] a:" in warned[0]
