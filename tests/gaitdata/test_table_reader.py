"""Table reader: the real gaitmap IMU CSV (two-row header, no time column), generated CSV / TSV /
TXT / Parquet files with known values, header rules, flags -> events, bad input, ingest."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import labfactory as lf
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.errors import MappingError, SourceError
from gaitdata.recording import EventSpec, FieldRef, TimeSpec
from gaitdata.sources import open_reader, table
from gaitdata.sources._lab_common import rising_edges_ns, time_to_ns

REPO = Path(__file__).resolve().parents[2]
RECIPE = REPO / "datasets" / "gaitmap-imu" / "mapping.toml"
AXES = [f"{k}_{a}" for k in ("acc", "gyr") for a in "xyz"]


@pytest.fixture(scope="module")
def gaitmap(gait_data_dir: Path) -> Path:
    return gait_data_dir / "gaitmap_imu_sample.csv"


def _known() -> dict[str, np.ndarray[Any, Any]]:
    rng = np.random.default_rng(3)
    n = 50
    return {
        "time_ms": np.arange(n, dtype=np.int64) * 4 + 1000,  # 250 Hz, int milliseconds
        "knee_angle (rad)": rng.standard_normal(n),
        "state": rng.integers(0, 4, n).astype(np.int64),
        "contact": (np.arange(n) % 10) < 3,
        "hs": ((np.arange(n) % 10) == 0).astype(np.int64),
    }


# ----------------------------------------------------------------------------- real file
def test_gaitmap_inspect_two_row_header(gaitmap: Path) -> None:
    ins = open_reader(gaitmap).inspect()
    (s,) = ins.streams
    assert s.name == "" and s.count == 7928
    want = {f"{side}_sensor.{ax}" for side in ("left", "right") for ax in AXES}
    assert want <= set(s.fields)
    assert s.fields[0] == "sensor.axis"
    assert any("2 header rows" in n for n in s.notes)
    assert any("rate_hz" in n and "sensor.axis" in n for n in s.notes)


def test_gaitmap_read_with_rate(gaitmap: Path) -> None:
    raw = pd.read_csv(gaitmap, header=[0, 1], index_col=0)
    refs = [FieldRef("", f"{side}_sensor.{ax}") for side in ("left", "right") for ax in AXES]
    rec = open_reader(gaitmap).read(refs, time=TimeSpec(topic="", rate_hz=204.8))
    want_t = np.round(np.arange(7928) * (1e9 / 204.8)).astype(np.int64)
    for ref in refs:
        side, ax = ref.field.split(".")
        ser = rec.series[ref]
        np.testing.assert_array_equal(ser.values, raw[(side, ax)].to_numpy())
        np.testing.assert_array_equal(ser.t_log_ns, want_t)
    assert rec.series[refs[0]].t_log_ns[-1] / 1e9 == pytest.approx(38.71, abs=0.01)
    # the index column as a sample counter gives the same time base
    rec2 = open_reader(gaitmap).read(refs[:1], time=TimeSpec("", "sensor.axis", rate_hz=204.8))
    np.testing.assert_array_equal(rec2.series[refs[0]].t_log_ns, want_t)


def test_gaitmap_without_time_base_says_what_to_declare(gaitmap: Path) -> None:
    with pytest.raises(MappingError, match=r"rate_hz"):
        open_reader(gaitmap).read([FieldRef("", "left_sensor.acc_x")])


# ----------------------------------------------------------------------------- known values
def test_generated_csv_exact_values_dtypes_units_events(tmp_path: Path) -> None:
    cols = _known()
    p = lf.write_csv(tmp_path / "log.csv", cols)
    reader = open_reader(p)
    assert isinstance(reader, table.TableReader)
    ins = reader.inspect()
    (s,) = ins.streams
    assert s.rate_hz == pytest.approx(250.0) and s.start_ns == 1_000_000_000
    assert s.units == {"knee_angle (rad)": "rad"}
    refs = [FieldRef("", c) for c in cols]
    rec = reader.read(
        refs,
        time=TimeSpec("", "time_ms", "ms"),
        events=[EventSpec("heel_strike", "", "hs", "flag")],
    )
    t = cols["time_ms"] * 1_000_000
    for ref in refs:
        ser = rec.series[ref]
        np.testing.assert_array_equal(ser.values, cols[ref.field])
        assert ser.values.dtype == cols[ref.field].dtype
        np.testing.assert_array_equal(ser.t_log_ns, t)
    assert rec.series[FieldRef("", "knee_angle (rad)")].unit == "rad"
    np.testing.assert_array_equal(rec.events["heel_strike"], t[cols["hs"] == 1])
    assert rec.events["heel_strike"].size == 5


def test_time_column_guessed_without_mapping(tmp_path: Path) -> None:
    p = lf.write_csv(tmp_path / "g.csv", _known())
    rec = open_reader(p).read(None)
    assert FieldRef("", "state") in rec.series
    np.testing.assert_array_equal(
        rec.series[FieldRef("", "state")].t_log_ns, _known()["time_ms"] * 1_000_000
    )
    assert any("'time_ms'" in w and "ms" in w for w in rec.warnings)


@pytest.mark.parametrize(("suffix", "sep"), [(".tsv", "\t"), (".txt", ";"), (".txt", "\t")])
def test_delimiters(tmp_path: Path, suffix: str, sep: str) -> None:
    cols = _known()
    p = lf.write_csv(tmp_path / f"d{suffix}", cols, sep=sep)
    rec = open_reader(p).read(
        [FieldRef("", "knee_angle (rad)")], time=TimeSpec("", "time_ms", "ms")
    )
    np.testing.assert_array_equal(
        rec.series[FieldRef("", "knee_angle (rad)")].values, cols["knee_angle (rad)"]
    )


def test_two_row_header_and_unit_row(tmp_path: Path) -> None:
    cols = {"time.s": np.arange(5) * 0.5, "imu.acc_x": np.arange(5.0), "imu.acc_y": -np.arange(5.0)}
    p = lf.write_csv(tmp_path / "h.csv", cols, header_rows=2, units={"imu.acc_x": "m/s^2"})
    (s,) = open_reader(p).inspect().streams
    assert s.fields == ["time.s", "imu.acc_x", "imu.acc_y"]
    assert s.units == {"imu.acc_x": "m/s^2"}
    rec = open_reader(p).read([FieldRef("", "imu.acc_y")], time=TimeSpec("", "time.s"))
    np.testing.assert_array_equal(rec.series[FieldRef("", "imu.acc_y")].values, -np.arange(5.0))
    np.testing.assert_array_equal(
        rec.series[FieldRef("", "imu.acc_y")].t_log_ns, np.arange(5) * 500_000_000
    )


def test_merged_header_cells_are_filled_from_the_left(tmp_path: Path) -> None:
    p = tmp_path / "m.csv"
    p.write_text("t,left,,right,\n,acc,gyr,acc,gyr\n0,1,2,3,4\n1,5,6,7,8\n")
    (s,) = open_reader(p).inspect().streams
    assert s.fields == ["t", "left.acc", "left.gyr", "right.acc", "right.gyr"]


def test_headerless_and_duplicate_labels(tmp_path: Path) -> None:
    p = tmp_path / "n.csv"
    p.write_text("0,1.5,2\n1,2.5,3\n")
    assert open_reader(p).inspect().streams[0].fields == ["col0", "col1", "col2"]
    q = tmp_path / "dup.csv"
    q.write_text("t,x,x\n0,1,2\n1,3,4\n")
    rec = open_reader(q).read([FieldRef("", "x#2")], time=TimeSpec("", "t"))
    np.testing.assert_array_equal(rec.series[FieldRef("", "x#2")].values, [2, 4])


def test_parquet_with_multiindex_columns(tmp_path: Path) -> None:
    cols = pd.MultiIndex.from_tuples([("left", "acc_x"), ("right", "acc_x"), ("t", "s")])
    df = pd.DataFrame(np.arange(12.0).reshape(4, 3), columns=cols)
    p = tmp_path / "x.parquet"
    df.to_parquet(p)
    (s,) = open_reader(p).inspect().streams
    assert s.fields == ["left.acc_x", "right.acc_x", "t.s"]
    rec = open_reader(p).read([FieldRef("", "right.acc_x")], time=TimeSpec("", "t.s"))
    np.testing.assert_array_equal(rec.series[FieldRef("", "right.acc_x")].values, [1, 4, 7, 10])
    np.testing.assert_array_equal(
        rec.series[FieldRef("", "right.acc_x")].t_log_ns, np.array([2, 5, 8, 11]) * 10**9
    )


# ----------------------------------------------------------------------------- bad input
def test_all_mapping_problems_at_once(tmp_path: Path) -> None:
    cols = _known()
    p = tmp_path / "bad.csv"
    df = pd.DataFrame(cols)
    df["note"] = "x"
    df.to_csv(p, index=False)
    refs = [FieldRef("", "knee_angl"), FieldRef("imu", "state"), FieldRef("", "note")]
    events = [
        EventSpec("hs", "", "hs", "time", split_by="side", labels=(("L", "hs_left"),)),
        EventSpec("hs2", "", "nope", "flag"),
    ]
    with pytest.raises(MappingError) as ei:
        open_reader(p).read(refs, time=TimeSpec("", "time_ms", "ms"), events=events)
    text = "\n".join(ei.value.problems)
    assert len(ei.value.problems) == 5, text
    assert "no column 'knee_angl'" in text and "knee_angle (rad)" in text
    assert "topic 'imu'" in text and "holds text" in text
    assert "split_by: no column 'side'" in text and "no column 'nope'" in text
    with pytest.raises(MappingError) as ei:
        open_reader(p).read([FieldRef("", "state")], time=TimeSpec("x", "tim", "ms"))
    assert len(ei.value.problems) == 2


@pytest.mark.parametrize(
    ("content", "what"),
    [("", "empty file"), ("a,b,c\n", "no data rows"), ('a,b\n1,2\n3,"4\n', "cannot parse")],
)
def test_unreadable_tables(tmp_path: Path, content: str, what: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(content)
    with pytest.raises(SourceError, match=what):
        open_reader(p).inspect()


def test_non_finite_time_is_a_source_error(tmp_path: Path) -> None:
    p = tmp_path / "nan.csv"
    p.write_text("t,x\n0,1\n,2\n0.2,3\n")
    with pytest.raises(SourceError, match=r"non-finite value at sample 1"):
        open_reader(p).read([FieldRef("", "x")], time=TimeSpec("", "t"))


# ----------------------------------------------------------------------------- properties
@settings(max_examples=30, deadline=None)
@given(
    values=st.lists(
        st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=1, max_size=30
    ),
    start=st.integers(min_value=0, max_value=10**12),
)
def test_csv_roundtrip_is_exact(
    tmp_path_factory: pytest.TempPathFactory, values: list[float], start: int
) -> None:
    x = np.asarray(values, dtype=np.float64)
    t = start + np.arange(x.size, dtype=np.int64) * 7
    p = lf.write_csv(tmp_path_factory.mktemp("c") / "p.csv", {"t_us": t, "x": x})
    rec = open_reader(p).read([FieldRef("", "x")], time=TimeSpec("", "t_us", "us"))
    np.testing.assert_array_equal(rec.series[FieldRef("", "x")].values, x)
    np.testing.assert_array_equal(rec.series[FieldRef("", "x")].t_log_ns, t * 1000)


# ----------------------------------------------------------------------------- end to end
def test_gait_ingest_gaitmap_recipe_both_sensors(
    gaitmap: Path, tmp_path: Path, run_gait: Any
) -> None:
    from gaitdata.lerobot import Dataset

    status, _, err = run_gait("ingest", gaitmap, "--mapping", RECIPE, "--out", tmp_path / "ds")
    assert status == 0, err
    ds = Dataset.open(tmp_path / "ds")
    assert ds.fps == 200
    raw = pd.read_csv(gaitmap, header=[0, 1], index_col=0)
    t_src = np.round(np.arange(len(raw)) * (1e9 / 204.8)).astype(np.int64)
    n = ds.num_frames
    assert n == (t_src[-1] // 5_000_000) + 1  # every 5 ms frame inside the 38.7 s recording
    grid = np.arange(n, dtype=np.int64) * 5_000_000
    for side in ("left", "right"):
        got = ds.to_numpy(f"observation.imu_{side}")
        assert got.shape == (n, 6)
        for j, ax in enumerate(AXES):
            want = np.interp(grid, t_src, raw[(f"{side}_sensor", ax)].to_numpy())
            if ax.startswith("gyr"):
                want = want * (np.pi / 180.0)
            np.testing.assert_allclose(got[:, j], want, rtol=2e-6, atol=2e-6)
        assert ds.features[f"observation.imu_{side}"]["unit"][0] == "m/s^2"


def test_whitespace_aligned_text_export(tmp_path: Path) -> None:
    p = tmp_path / "w.txt"
    p.write_text("time   knee  state\n0.00   1.25  0\n0.01  -2.5   1\n0.02   3.0   1\n")
    rec = open_reader(p).read(
        [FieldRef("", "knee"), FieldRef("", "state")], time=TimeSpec("", "time")
    )
    np.testing.assert_array_equal(rec.series[FieldRef("", "knee")].values, [1.25, -2.5, 3.0])
    assert rec.series[FieldRef("", "state")].values.dtype == np.int64
    np.testing.assert_array_equal(
        rec.series[FieldRef("", "knee")].t_log_ns, [0, 10_000_000, 20_000_000]
    )


@settings(max_examples=50, deadline=None)
@given(
    flags=st.lists(st.sampled_from([0.0, 1.0, 2.5, float("nan")]), min_size=1, max_size=60),
    shift=st.integers(min_value=-(10**12), max_value=10**12),
)
def test_rising_edges_count_transitions_and_shift_with_time(flags: list[float], shift: int) -> None:
    v = np.asarray(flags)
    t = np.arange(v.size, dtype=np.int64) * 1_000_000
    on = np.nan_to_num(v) != 0
    want = [i for i in range(v.size) if on[i] and (i == 0 or not on[i - 1])]
    np.testing.assert_array_equal(rising_edges_ns(v, t), t[want])
    np.testing.assert_array_equal(rising_edges_ns(v, t + shift), t[want] + shift)


def test_time_to_ns_known_answers() -> None:
    np.testing.assert_array_equal(time_to_ns(np.array([0.001, 1.5, 2.0]), "s", "x"),
                                  [1_000_000, 1_500_000_000, 2_000_000_000])  # fmt: skip
    np.testing.assert_array_equal(time_to_ns(np.array([3, 4], dtype=np.uint16), "us", "x"),
                                  [3000, 4000])  # fmt: skip
    with pytest.raises(MappingError, match="'min'"):
        time_to_ns(np.array([1.0]), "min", "x")


def test_rows_of_bare_delimiters_are_skipped_with_a_warning(tmp_path: Path) -> None:
    p = tmp_path / "blank.csv"
    p.write_text("t,x\n0,1\n0.1,2\n,\n,\n")
    rec = open_reader(p).read([FieldRef("", "x")], time=TimeSpec("", "t"))
    np.testing.assert_array_equal(rec.series[FieldRef("", "x")].values, [1, 2])
    assert any("2 empty rows" in w for w in rec.warnings)


# ----------------------------------------------------------------------------- time columns
@pytest.mark.parametrize(("label", "scale", "unit"), [
    ("Header", 10**9, "ns"),  # a logger's header stamp, Unix ns
    ("%time", 10**9, "ns"),  # rostopic echo -p
    ("rosbagTimestamp", 10**9, "ns"),  # rosbag_to_csv
    ("field.header.stamp", 10**9, "ns"),
    ("timestamp", 1000, "ms"),  # Unix ms
    ("Time", 1, "s"),  # seconds from the start
    ("elapsed", 1, "s"),
])
def test_common_time_columns_are_recognised(
    tmp_path: Path, label: str, scale: int, unit: str
) -> None:
    if unit == "s":
        t: np.ndarray[Any, Any] = np.arange(50) * 0.01  # seconds from the start, float
    else:
        t = 1_700_000_000 * scale + np.arange(50, dtype=np.int64) * (scale // 100)  # 10 ms
    p = tmp_path / "log.csv"
    pd.DataFrame({"knee": np.arange(50) * 0.5, label: t}).to_csv(p, index=False)
    (s,) = open_reader(p).inspect().streams
    assert f'[time] topic = "", field = {label!r}, unit = {unit!r}' in "\n".join(s.notes)
    assert s.rate_hz == pytest.approx(100.0)
    rec = open_reader(p).read([FieldRef("", "knee")])
    expected = (np.arange(50, dtype=np.int64) * 10_000_000 if unit == "s"
                else t * (10**9 // scale))  # known: the written stamps in ns
    np.testing.assert_array_equal(rec.series[FieldRef("", "knee")].t_log_ns, expected)
    assert f"using column {label!r} as time in {unit}" in "\n".join(rec.warnings)
