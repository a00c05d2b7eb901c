"""Event time bases and events split by a label (issue 25, items 2 and 3).

Every recording is written by the test with known contact times; the expected event times are the
written ones (a time from the recording's start is on the first frame's clock, so its time in the
episode metadata is the written number itself).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.errors import MappingError
from gaitdata.lerobot import Dataset
from gaitdata.mapping import Mapping

T0_UNIX_S = 1_700_000_000.125
"""The first sample of the written logs, Unix time (2023-11-14)."""
RATE_HZ = 100
N_ROWS = 600  # 6 s
LEFT_S = [0.50, 1.55, 2.60, 3.65, 4.70]  # stride 1.05 s
RIGHT_S = [1.02, 2.07, 3.12, 4.17]


def _contacts() -> tuple[list[float], list[str]]:
    """Alternating initial contacts, one stream in time order with its side label."""
    both = sorted([(t, "L") for t in LEFT_S] + [(t, "R") for t in RIGHT_S])
    return [t for t, _ in both], [s for _, s in both]


def _write_log(path: Path, *, unix: bool = True, labels: list[str] | None = None) -> Path:
    """A CSV device log: time (Unix s, or s from 0), a knee angle, and a sparse contact table
    beside it (ic_s: seconds from the start of the recording, foot: its side)."""
    t = np.arange(N_ROWS) / RATE_HZ + (T0_UNIX_S if unix else 0.0)
    ic, foot = _contacts()
    if labels is not None:
        foot = labels
    ic_col = np.full(N_ROWS, np.nan)
    ic_col[: len(ic)] = ic
    foot_col: list[Any] = [None] * N_ROWS
    foot_col[: len(foot)] = foot
    pd.DataFrame({
        "time": t, "knee_rad": np.sin(np.arange(N_ROWS) / 20.0), "ic_s": ic_col, "foot": foot_col,
    }).to_csv(path, index=False, float_format="%.6f")
    return path


def _mapping(path: Path, event_keys: str, *, labels: str = 'L = "heel_strike_left", '
             'R = "heel_strike_right"') -> Path:
    path.write_text(
        f'fps = {RATE_HZ}\n[time]\ntopic = ""\nfield = "time"\nunit = "s"\n'
        '[features."observation.state"]\nknee = { topic = "", field = "knee_rad" }\n'
        f'[events]\ncontact = {{ topic = "", field = "ic_s", split_by = "foot", '
        f"labels = {{ {labels} }}{event_keys} }}\n"
    )
    return path


def _ingest(run_gait: Any, src: Path, mapping: Path, out: Path) -> tuple[int, str, str]:
    return run_gait("ingest", str(src), "--mapping", str(mapping), "--out", str(out),
                    "--no-progress")  # type: ignore[no-any-return]


def test_split_contacts_from_the_start_land_on_their_frames(run_gait: Any, tmp_path: Path) -> None:
    src = _write_log(tmp_path / "walk.csv")
    m = _mapping(tmp_path / "m.toml", ', time_base = "start"')
    code, _, err = _ingest(run_gait, src, m, tmp_path / "ds")
    assert code == 0, err
    ds = Dataset.open(tmp_path / "ds")
    ev = ds.episode_metadata(0)["events"]
    np.testing.assert_allclose(ev["heel_strike_left"], LEFT_S, atol=1e-6)
    np.testing.assert_allclose(ev["heel_strike_right"], RIGHT_S, atol=1e-6)
    assert "contact" not in ev  # the entry's name is only the group of its labels
    left = np.flatnonzero(ds.to_numpy("events.heel_strike_left").ravel())
    right = np.flatnonzero(ds.to_numpy("events.heel_strike_right").ravel())
    np.testing.assert_array_equal(left, np.round(np.array(LEFT_S) * RATE_HZ))
    np.testing.assert_array_equal(right, np.round(np.array(RIGHT_S) * RATE_HZ))
    assert ds.features["events.heel_strike_left"]["labels"] == ["L"]
    # same-side contacts are strides (1.05 s), not the alternating steps (~0.5 s)
    np.testing.assert_allclose(np.diff(ev["heel_strike_left"]), 1.05, atol=1e-6)


def test_offset_shifts_every_event(run_gait: Any, tmp_path: Path) -> None:
    src = _write_log(tmp_path / "walk.csv")
    m = _mapping(tmp_path / "m.toml", ', time_base = "start", offset_s = 0.25')
    code, _, err = _ingest(run_gait, src, m, tmp_path / "ds")
    assert code == 0, err
    ev = Dataset.open(tmp_path / "ds").episode_metadata(0)["events"]
    np.testing.assert_allclose(ev["heel_strike_right"], np.add(RIGHT_S, 0.25), atol=1e-6)


def test_events_from_the_start_read_on_a_unix_clock_fail_naming_the_fix(
    run_gait: Any, tmp_path: Path
) -> None:
    src = _write_log(tmp_path / "walk.csv")
    m = _mapping(tmp_path / "m.toml", "")  # time_base defaults to the [time] column
    code, _, err = _ingest(run_gait, src, m, tmp_path / "ds")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 2, err  # one line per event name, no traceback
    left = next(ln for ln in lines if "[events] heel_strike_left" in ln)
    assert "all 5 event(s) lie outside every episode" in left
    assert "events 0.500000 .. 4.700000 s" in left
    assert f"episodes {T0_UNIX_S:.6f} .. {T0_UNIX_S + (N_ROWS - 1) / RATE_HZ:.6f} s" in left
    assert "events.contact.time_base" in left and "events.contact.offset_s" in left
    assert not (tmp_path / "ds").exists()


def test_unix_event_times_on_a_unix_clock(run_gait: Any, tmp_path: Path) -> None:
    src = tmp_path / "walk.csv"
    _write_log(src)
    df = pd.read_csv(src)
    df["ic_s"] = df["ic_s"] + T0_UNIX_S
    df.to_csv(src, index=False, float_format="%.6f")
    m = _mapping(tmp_path / "m.toml", ', time_base = "unix"')
    code, _, err = _ingest(run_gait, src, m, tmp_path / "ds")
    assert code == 0, err
    ev = Dataset.open(tmp_path / "ds").episode_metadata(0)["events"]
    np.testing.assert_allclose(ev["heel_strike_left"], LEFT_S, atol=1e-5)


def test_unix_events_on_a_relative_clock_are_refused(run_gait: Any, tmp_path: Path) -> None:
    src = _write_log(tmp_path / "walk.csv", unix=False)
    m = _mapping(tmp_path / "m.toml", ', time_base = "unix"')
    code, _, err = _ingest(run_gait, src, m, tmp_path / "ds")
    assert code == 2
    assert 'time_base = "unix", but the recording\'s time base starts at 0.000000 s' in err
    assert 'use time_base = "start"' in err


def test_a_label_the_mapping_does_not_name_is_an_error_listing_the_labels(
    run_gait: Any, tmp_path: Path
) -> None:
    _, foot = _contacts()
    foot[3] = "X"
    src = _write_log(tmp_path / "walk.csv", labels=foot)
    m = _mapping(tmp_path / "m.toml", ', time_base = "start"')
    code, _, err = _ingest(run_gait, src, m, tmp_path / "ds")
    assert code == 2
    (line,) = err.strip().splitlines()
    assert "foot holds label(s) 'X' (1x) that events.contact.labels does not name" in line
    assert "(labels in the file: 'L' (5x), 'R' (3x), 'X' (1x))" in line


def test_a_label_mapped_to_none_drops_its_events(run_gait: Any, tmp_path: Path) -> None:
    src = _write_log(tmp_path / "walk.csv")
    m = _mapping(tmp_path / "m.toml", ', time_base = "start"',
                 labels='L = "heel_strike_left", R = "none"')
    code, _, err = _ingest(run_gait, src, m, tmp_path / "ds")
    assert code == 0, err
    ds = Dataset.open(tmp_path / "ds")
    assert list(ds.episode_metadata(0)["events"]) == ["heel_strike_left"]
    assert "events.heel_strike_right" not in ds.features


def test_numeric_side_codes_in_a_mat_log(tmp_path: Path) -> None:
    """A MATLAB log (v5, written by scipy): events as a time vector with a numeric side code
    (1 = left, 2 = right) and, in a second log, a cell array of side names."""
    from labfactory import write_mat_v5

    from gaitdata.pipeline import ingest_with_summary

    ic, foot = _contacts()
    t_ms = np.arange(N_ROWS, dtype=np.float64) * 10.0
    for name, side in (("codes", np.array([1.0 if s == "L" else 2.0 for s in foot])),
                       ("cells", np.array(foot, dtype=object))):
        path = write_mat_v5(tmp_path / f"{name}.mat", {
            "log": {"t_ms": t_ms, "knee": np.cos(t_ms / 200.0)},
            "Events": {"ic": np.array(ic) * 1000.0, "side": side},
        })
        labels = ({"1": "hs_l", "2": "hs_r"} if name == "codes"
                  else {"L": "hs_l", "R": "hs_r"})
        m = Mapping.from_dict({
            "fps": 100, "time": {"topic": "log", "field": "t_ms", "unit": "ms"},
            "features": {"x": {"knee": {"topic": "log", "field": "knee"}}},
            "events": {"ic": {"topic": "Events", "field": "ic", "split_by": "side",
                              "labels": labels}},
        })
        ingest_with_summary([path], mapping=m, out=tmp_path / f"ds_{name}", progress=False)
        ev = Dataset.open(tmp_path / f"ds_{name}").episode_metadata(0)["events"]
        np.testing.assert_allclose(ev["hs_l"], LEFT_S, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(ev["hs_r"], RIGHT_S, atol=1e-6, err_msg=name)


def test_split_by_on_c3d_names_the_events_instead(gait_data_dir: Path, tmp_path: Path) -> None:
    """The real Vicon C3D: its events carry the side in their names already."""
    from gaitdata.pipeline import ingest_with_summary

    m = Mapping.from_dict({
        "fps": 100, "features": {"x": {"k": {"topic": "points", "field": "LKneeAngles[0]"}}},
        "events": {"hs": {"topic": "events", "field": "Foot Strike", "split_by": "context",
                          "labels": {"Left": "hs_l", "Right": "hs_r"}}},
    })
    with pytest.raises(MappingError) as info:
        ingest_with_summary([gait_data_dir / "gaitalytics_treadmill_events.c3d"], mapping=m,
                            out=tmp_path / "ds", progress=False)
    (line,) = info.value.problems
    assert "split_by: C3D events carry their side in their name already" in line
    assert "Left Foot Strike" in line and "Right Foot Strike" in line


@pytest.mark.parametrize(("entry", "message"), [
    ('{ topic = "", field = "t", time_base = "epoch" }',
     'events.e.time_base: "epoch" is not one of column, start, unix'),
    ('{ topic = "", field = "t", offset_s = "1" }',
     'events.e.offset_s: "1" is not a finite number of seconds'),
    ('{ topic = "", field = "f", kind = "flag", time_base = "start" }',
     'events.e.time_base: applies to kind = "time" only'),
    ('{ topic = "", field = "t", labels = { L = "a" } }',
     'events.e.labels: needs split_by = "<label field>"'),
    ('{ topic = "", field = "t", split_by = "side" }',
     "events.e.labels: missing or empty; split_by needs the event name of each label"),
    ('{ topic = "", field = "t", split_by = "side", labels = { L = "a b" } }',
     "events.e.labels.L: expected an event name"),
    ('{ topic = "", field = "t", split_by = "side", labels = { L = "hs" } }',
     'events.e: gives the event "hs", which events.hs gives too'),
])
def test_event_keys_are_checked(entry: str, message: str) -> None:
    import tomllib

    text = ('fps = 100\n[features.x]\na = { topic = "", field = "a" }\n[events]\n'
            f'hs = {{ topic = "", field = "hs" }}\ne = {entry}\n')
    with pytest.raises(MappingError) as info:
        Mapping.from_dict(tomllib.loads(text), source="m.toml")
    assert any(message in p for p in info.value.problems), info.value.problems


def test_event_keys_round_trip() -> None:
    m = Mapping.from_dict({
        "fps": 100, "features": {"x": {"a": {"topic": "", "field": "a"}}},
        "events": {"ic": {"topic": "", "field": "t", "time_base": "start", "offset_s": -0.5,
                          "unit": "ms", "split_by": "side",
                          "labels": {"L": "hs_l", "R": "hs_r", "?": "none"}}},
    })
    assert Mapping.from_dict(m.to_dict()) == m
    assert m.event_names() == ["hs_l", "hs_r"]
    assert m.event_feature_names() == ["events.hs_l", "events.hs_r"]


# ----------------------------------------------------------------------------- --append twice
def test_appending_the_same_source_twice_is_refused(run_gait: Any, tmp_path: Path) -> None:
    src = _write_log(tmp_path / "walk.csv")
    m = _mapping(tmp_path / "m.toml", ', time_base = "start"')
    out = tmp_path / "ds"
    assert _ingest(run_gait, src, m, out)[0] == 0
    copy = tmp_path / "copy_of_walk.csv"
    copy.write_bytes(src.read_bytes())  # another name, the same bytes
    code, _, err = run_gait("ingest", str(copy), "--mapping", str(m), "--out", str(out),
                            "--append", "--no-progress")
    assert code == 2
    (line,) = err.strip().splitlines()
    assert line.startswith(f"gait ingest: error: {copy}: the same content (sha256 ")
    assert f"as {src} in {out}" in line and "--allow-duplicate" in line
    assert Dataset.open(out).num_episodes == 1  # the dataset is unchanged
    code, _, err = run_gait("ingest", str(copy), "--mapping", str(m), "--out", str(out),
                            "--append", "--allow-duplicate", "--no-progress")
    assert code == 0, err
    assert Dataset.open(out).num_episodes == 2
    # two sources of one new ingest with the same content: the same refusal
    code, _, err = run_gait("ingest", str(src), str(copy), "--mapping", str(m), "--out",
                            str(tmp_path / "ds2"), "--no-progress")
    assert code == 2 and "(also given in this ingest)" in err


def test_mat_log_on_unix_time_with_events_from_its_start(tmp_path: Path) -> None:
    """The issue's case in a MATLAB log: the [time] array is Unix time, the event vector counts
    seconds from the start. Without time_base: one error naming the key; with it: the times."""
    from labfactory import write_mat_v5

    from gaitdata.pipeline import ingest_with_summary

    t = T0_UNIX_S + np.arange(N_ROWS) / RATE_HZ
    path = write_mat_v5(tmp_path / "log.mat", {
        "log": {"t": t, "knee": np.sin(np.arange(N_ROWS) / 20.0), "hs": np.array(LEFT_S)},
    })

    def mapping(extra: dict[str, Any]) -> Mapping:
        return Mapping.from_dict({
            "fps": 100, "time": {"topic": "log", "field": "t", "unit": "s"},
            "features": {"x": {"knee": {"topic": "log", "field": "knee"}}},
            "events": {"hs": {"topic": "log", "field": "hs", **extra}},
        })

    with pytest.raises(MappingError) as info:
        ingest_with_summary([path], mapping=mapping({}), out=tmp_path / "a", progress=False)
    (line,) = info.value.problems
    assert "[events] hs: all 5 event(s) lie outside every episode" in line
    assert "set events.hs.time_base" in line
    assert not (tmp_path / "a").exists()
    ingest_with_summary([path], mapping=mapping({"time_base": "start"}), out=tmp_path / "b",
                        progress=False)
    ev = Dataset.open(tmp_path / "b").episode_metadata(0)["events"]
    np.testing.assert_allclose(ev["hs"], LEFT_S, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 10**12), st.sampled_from(["L", "R", "x"])), max_size=40),
    st.integers(-10**9, 10**9),
    st.integers(0, 10**12),
)
def test_split_partitions_the_stream_and_bases_shift_it(
    events: list[tuple[int, str]], offset_ns: int, start_ns: int
) -> None:
    """Property: the split events are the stream's times (each once, sorted) with the label's
    name, shifted by the recording's start ("start") and offset_s; "x" -> "none" is dropped."""
    from gaitdata.pipeline.files import place_event_times
    from gaitdata.recording import Recording, Series

    m = Mapping.from_dict({
        "fps": 100, "features": {"f": {"a": {"topic": "", "field": "a"}}},
        "events": {"ic": {"topic": "", "field": "ic", "time_base": "start",
                          "offset_s": offset_ns / 1e9, "split_by": "side",
                          "labels": {"L": "left", "R": "right", "x": "none"}}},
    })
    t = np.array([e[0] for e in events], dtype=np.int64)
    rec = Recording(
        path=Path("r.csv"), format="csv",
        series={next(iter(m.field_refs())): Series(
            t_log_ns=np.array([start_ns, start_ns + 10], dtype=np.int64), values=np.zeros(2))},
        events={"ic": t}, event_labels={"ic": np.array([e[1] for e in events], dtype=np.str_)},
    )
    place_event_times(rec, m)
    shift = start_ns + round(offset_ns / 1e9 * 1e9)
    for side, name in (("L", "left"), ("R", "right")):
        want = sorted(ti + shift for ti, s in events if s == side)
        assert rec.events[name].tolist() == want
    assert "ic" not in rec.events
