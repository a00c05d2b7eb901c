"""C3D reader: the real Vicon treadmill trial (points, force plates, 43 events, subject
parameters), generated trials with known values and a first-frame offset, bad input, ingest."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import ezc3d
import labfactory as lf
import numpy as np
import pytest

from gaitdata.errors import MappingError, SourceError
from gaitdata.recording import EventSpec, FieldRef, TimeSpec
from gaitdata.sources import c3d, open_reader

REPO = Path(__file__).resolve().parents[2]
RECIPE = REPO / "datasets" / "gaitalytics-treadmill-c3d" / "mapping.toml"


@pytest.fixture(scope="module")
def trial(gait_data_dir: Path) -> Path:
    return gait_data_dir / "gaitalytics_treadmill_events.c3d"


@pytest.fixture(scope="module")
def raw(trial: Path) -> Any:
    return ezc3d.c3d(str(trial))


# ----------------------------------------------------------------------------- real trial
def test_inspect_real_trial(trial: Path) -> None:
    ins = open_reader(trial).inspect()
    by = {s.name: s for s in ins.streams}
    pts, ana, ev = by["points"], by["analogs"], by["events"]
    assert pts.count == 1206 and pts.rate_hz == 100.0 and len(pts.fields) == 124 * 3
    assert {"RKneeAngles[0]", "LAnkleAngles[0]", "LASIS[2]"} <= set(pts.fields)
    assert pts.units["RKneeAngles[0]"] == "deg" and pts.units["LASIS[0]"] == "mm"
    assert pts.units["RKneeMoment[0]"] == "Nmm" and pts.units["RKneePower[2]"] == "W"
    assert ana.count == 12060 and ana.rate_hz == 1000.0 and len(ana.fields) == 24
    assert ana.units["Force.Fz1"] == "N" and ana.units["Moment.Mx2"] == "Nmm"
    assert any(n.startswith("force plate 2 (type 2): Force.Fx2") for n in ana.notes)
    assert ev.fields == ["Left Foot Off", "Left Foot Strike", "Right Foot Off", "Right Foot Strike"]
    assert ins.events == {
        "Left Foot Strike": 11,
        "Right Foot Strike": 11,
        "Left Foot Off": 11,
        "Right Foot Off": 10,
    }
    md = ins.metadata
    assert md["mass_kg"] == pytest.approx(55.3, abs=0.05)
    assert md["height_m"] == pytest.approx(1.7197, abs=1e-4)
    assert md["subject"] == "SI02" and md["first_frame"] == 45


def test_read_real_trial_values_and_rates(trial: Path, raw: Any) -> None:
    labels = raw["parameters"]["POINT"]["LABELS"]["value"]
    alabels = raw["parameters"]["ANALOG"]["LABELS"]["value"]
    refs = [FieldRef("points", "RKneeAngles[0]"), FieldRef("points", "LAnkleAngles[0]"),
            FieldRef("points", "RKneeAngles[2]"), FieldRef("analogs", "Force.Fz1"),
            FieldRef("analogs", "Force.Fz2")]  # fmt: skip
    rec = open_reader(trial).read(refs)
    p = raw["data"]["points"]
    a = raw["data"]["analogs"]
    np.testing.assert_array_equal(rec.series[refs[0]].values, p[0, labels.index("RKneeAngles")])
    np.testing.assert_array_equal(rec.series[refs[1]].values, p[0, labels.index("LAnkleAngles")])
    np.testing.assert_array_equal(rec.series[refs[2]].values, p[2, labels.index("RKneeAngles")])
    np.testing.assert_array_equal(rec.series[refs[3]].values, a[0, alabels.index("Force.Fz1")])
    np.testing.assert_array_equal(
        rec.series[refs[0]].t_log_ns, np.arange(1206, dtype=np.int64) * 10_000_000
    )
    np.testing.assert_array_equal(
        rec.series[refs[3]].t_log_ns, np.arange(12060, dtype=np.int64) * 1_000_000
    )
    assert rec.series[refs[0]].unit == "deg" and rec.series[refs[3]].unit == "N"
    assert rec.metadata["mass_kg"] == pytest.approx(55.3, abs=0.05)


def test_real_trial_events_line_up_with_frames_and_force_plates(trial: Path, raw: Any) -> None:
    rec = open_reader(trial).read(
        [FieldRef("analogs", "Force.Fz1"), FieldRef("analogs", "Force.Fz2")]
    )
    ev = rec.events  # no EventSpec: every event of the file
    assert sorted(ev) == [
        "Left Foot Off",
        "Left Foot Strike",
        "Right Foot Off",
        "Right Foot Strike",
    ]
    strikes = np.concatenate([ev["Left Foot Strike"], ev["Right Foot Strike"]])
    assert strikes.size == 22
    # EVENT:TIMES are seconds from capture frame 1; the file starts at frame 45 (0.44 s)
    times = raw["parameters"]["EVENT"]["TIMES"]["value"][1]
    names = raw["parameters"]["EVENT"]["LABELS"]["value"]
    ctx = raw["parameters"]["EVENT"]["CONTEXTS"]["value"]
    want = sorted(
        round((float(t) - 0.44) * 1000) * 1_000_000
        for t, n, c in zip(times, names, ctx, strict=True)
        if n == "Foot Strike" and c == "Right"
    )
    np.testing.assert_array_equal(ev["Right Foot Strike"], want)
    assert ev["Right Foot Strike"][0] == 60_000_000  # 0.50 s - 0.44 s
    assert np.all(strikes % 10_000_000 == 0)  # every event on a 100 Hz point frame
    # physically: the plates start loading (> 20 N) at the foot strikes (left = plate 1,
    # right = plate 2): found for >= 20 of 22 strikes, median timing difference <= 1 frame
    diffs = []
    for name, label in (("Left Foot Strike", "Force.Fz1"), ("Right Foot Strike", "Force.Fz2")):
        load = -rec.series[FieldRef("analogs", label)].values > 20.0
        onsets_ns = (np.flatnonzero(load[1:] & ~load[:-1]) + 1) * 1_000_000  # 1 kHz samples
        for t_ns in ev[name]:
            d = onsets_ns - t_ns
            diffs.append(int(d[np.argmin(np.abs(d))]))
    close = np.abs(np.asarray(diffs))[np.abs(np.asarray(diffs)) <= 100_000_000]
    assert close.size >= 20
    assert np.median(close) <= 10_000_000


def test_event_specs_rename_and_select(trial: Path) -> None:
    rec = open_reader(trial).read(
        [FieldRef("points", "RKneeAngles[0]")],
        events=[EventSpec("heel_strike_right", "events", "Right Foot Strike")],
    )
    assert list(rec.events) == ["heel_strike_right"] and rec.events["heel_strike_right"].size == 11


def test_mapping_problems_all_at_once(trial: Path) -> None:
    refs = [FieldRef("points", "RKneeAngle[0]"), FieldRef("points", "RKneeAngles"),
            FieldRef("points", "RKneeAngles[3]"), FieldRef("analogs", "Fz9"),
            FieldRef("markers", "LASIS[0]"), FieldRef("events", "Right Foot Strike")]  # fmt: skip
    events = [EventSpec("hs", "events", "Right Heel Strike"), EventSpec("x", "points", "LASIS")]
    with pytest.raises(MappingError) as ei:
        open_reader(trial).read(refs, events=events)
    text = "\n".join(ei.value.problems)
    assert len(ei.value.problems) == 8, text
    assert "no point label 'RKneeAngle'" in text and "RKneeAngles" in text
    assert "RKneeAngles[0], RKneeAngles[1] or RKneeAngles[2]" in text
    assert "no analog label 'Fz9'" in text and "Force.Fz1" in text
    assert "topic 'markers'" in text and 'events belong in [events] with topic = "events"' in text
    assert "no event 'Right Heel Strike'" in text and "Right Foot Strike" in text
    assert "[events] x: C3D events live in topic \"events\", got 'points'" in text


def test_time_spec_is_ignored_with_a_warning(trial: Path) -> None:
    rec = open_reader(trial).read([FieldRef("points", "RKneeAngles[0]")], time=TimeSpec("", "t"))
    assert any("[time] ignored" in w for w in rec.warnings)


# ----------------------------------------------------------------------------- generated
@pytest.mark.parametrize("trial_start_param", [True, False])
def test_generated_trial_known_values_and_first_frame_offset(
    tmp_path: Path, trial_start_param: bool
) -> None:
    p = tmp_path / "gen.c3d"
    written = lf.write_c3d(p, trial_start_param=trial_start_param)
    reader = open_reader(p)
    assert isinstance(reader, c3d.C3DReader)
    rec = reader.read(
        [
            FieldRef("points", "RKneeAngles[0]"),
            FieldRef("points", "RKneeAngles[1]"),
            FieldRef("points", "M1[2]"),
            FieldRef("analogs", "Fz1"),
        ],
        events=[
            EventSpec("hs_r", "events", "Right Foot Strike"),
            EventSpec("to_l", "events", "Left Foot Off"),
        ],
    )
    i = np.arange(40, dtype=np.float64)
    np.testing.assert_array_equal(rec.series[FieldRef("points", "RKneeAngles[0]")].values, 1.5 * i)
    np.testing.assert_array_equal(rec.series[FieldRef("points", "RKneeAngles[1]")].values, -i)
    np.testing.assert_array_equal(rec.series[FieldRef("points", "M1[2]")].values, 100 + i)
    np.testing.assert_array_equal(rec.series[FieldRef("analogs", "Fz1")].values, written["analog"])
    np.testing.assert_array_equal(
        rec.series[FieldRef("points", "M1[2]")].t_log_ns, np.arange(40) * 5_000_000
    )
    np.testing.assert_array_equal(
        rec.series[FieldRef("analogs", "Fz1")].t_log_ns, np.arange(200) * 1_000_000
    )
    # first stored frame = capture frame 101 at 200 Hz -> 0.5 s; 0.55 s is frame 10, 0.6 s frame 20
    np.testing.assert_array_equal(rec.events["hs_r"], [50_000_000])
    np.testing.assert_array_equal(rec.events["to_l"], [100_000_000])
    assert rec.series[FieldRef("points", "RKneeAngles[0]")].unit == "deg"
    assert rec.metadata["mass_kg"] == 72.5 and rec.metadata["height_m"] == 1.8
    assert rec.metadata["first_frame"] == 101


def test_flag_events_on_an_analog_channel(tmp_path: Path) -> None:
    p = tmp_path / "gen.c3d"
    lf.write_c3d(p)  # Fz1 = 0.25 j: zero at sample 0, nonzero after -> one edge at j = 1
    rec = open_reader(p).read([], events=[EventSpec("trig", "analogs", "Fz1", "flag")])
    np.testing.assert_array_equal(rec.events["trig"], [1_000_000])


@pytest.mark.parametrize("cut", [0, 100, 700, 5000, 100_000, 3_581_000])
def test_damaged_files_raise_source_error(tmp_path: Path, trial: Path, cut: int) -> None:
    p = tmp_path / "bad.c3d"
    p.write_bytes(trial.read_bytes()[:cut])
    with pytest.raises(SourceError) as ei:
        open_reader(p).inspect()
    assert str(p) in str(ei.value) and len(ei.value.problems) == 1


# ----------------------------------------------------------------------------- end to end
def test_gait_ingest_c3d_recipe(trial: Path, raw: Any, tmp_path: Path, run_gait: Any) -> None:
    from gaitdata.lerobot import Dataset

    status, _, err = run_gait("ingest", trial, "--mapping", RECIPE, "--out", tmp_path / "ds")
    assert status == 0, err
    ds = Dataset.open(tmp_path / "ds")
    assert ds.fps == 100 and ds.num_episodes == 1
    n = ds.num_frames
    assert n >= 1205  # the analogs' last sample is 9 ms before the last point frame
    labels = raw["parameters"]["POINT"]["LABELS"]["value"]
    alabels = raw["parameters"]["ANALOG"]["LABELS"]["value"]
    state = ds.to_numpy("observation.state")
    names = ds.features["observation.state"]["names"]
    for name, label in (("knee_angle_right_rad", "RKneeAngles"),
                        ("ankle_angle_left_rad", "LAnkleAngles")):  # fmt: skip
        want = raw["data"]["points"][0, labels.index(label), :n] * (np.pi / 180.0)
        np.testing.assert_allclose(state[:, names.index(name)], want, rtol=1e-6, atol=1e-6)
    plates = ds.to_numpy("observation.force_plates")
    pnames = ds.features["observation.force_plates"]["names"]
    for name, label in (("fz1_n", "Force.Fz1"), ("fz2_n", "Force.Fz2")):
        want = -raw["data"]["analogs"][0, alabels.index(label), ::10][:n]  # 1 kHz at 100 Hz frames
        np.testing.assert_allclose(plates[:, pnames.index(name)], want, rtol=1e-6, atol=1e-3)
    md = ds.episode_metadata(0)
    assert md["mass_kg"] == pytest.approx(55.3, abs=0.05)
    strikes = md["events"]["heel_strike_left"] + md["events"]["heel_strike_right"]
    assert len(strikes) == 22
    assert md["events"]["heel_strike_right"][0] == pytest.approx(0.06, abs=1e-9)
    assert len(md["events"]["toe_off_left"]) == 11 and len(md["events"]["toe_off_right"]) == 10
    flags = ds.to_numpy("events.heel_strike_right").reshape(-1)
    frames = np.flatnonzero(flags)
    np.testing.assert_array_equal(
        frames, np.round(np.asarray(md["events"]["heel_strike_right"]) * 100).astype(int)
    )
