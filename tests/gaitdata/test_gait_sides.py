"""Side-aware cycles (issue 25 items 1, 2, 4 and standing): the side of a name, same-side metrics,
both sides segmented with spatiotemporal parameters and symmetry, steps and standing flagged.

Datasets are built here with known event times; the gait-lab C3D trial's answers come from its
own EVENT parameters read with ezc3d (not through gaitdata)."""

from __future__ import annotations

import itertools
import json
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitdata.gait.sides import side_of_name, strip_side, with_side
from gaitdata.gait.spatiotemporal import symmetry_index
from gaitdata.lerobot import Feature, write_dataset

FPS = 100
T = 1.1  # stride time, s
STEP_R = 0.5  # left heel strike -> right heel strike, s (so the left step is 0.6 s)
STANCE = {"left": 0.62, "right": 0.60}
REPO = Path(__file__).resolve().parents[2]


def _events(n: int = 10) -> dict[str, np.ndarray]:
    left = 0.3 + T * np.arange(n)
    right = left + STEP_R
    return {
        "heel_strike_left": left,
        "heel_strike_right": right,
        "toe_off_left": left + STANCE["left"] * T,
        "toe_off_right": right + STANCE["right"] * T - T,  # the previous right stride's toe off
    }


def _knee(hs: np.ndarray, t: np.ndarray, peak_rad: float) -> np.ndarray:
    """A knee curve with one swing bump of ``peak_rad`` at 72 % of each stride from ``hs``."""
    q = np.full(t.size, 0.1)
    for a in np.r_[hs[0] - T, hs]:
        ph = (t - a) / T
        inside = (ph >= 0) & (ph < 1)
        q[inside] += peak_rad * np.exp(-(((ph[inside] - 0.72) / 0.08) ** 2))
    return q


def _write(root: Path, events: dict[str, Any], knees: dict[str, np.ndarray],
           meta: dict[str, Any] | None = None, mapping: dict[str, Any] | None = None) -> Path:
    names = list(knees)
    data = np.column_stack([knees[k] for k in names]).astype(np.float64)
    write_dataset(
        root,
        [({"observation.state": data}, "walk",
          {"events": {k: [float(x) for x in v] for k, v in events.items()}, **(meta or {})})],
        fps=FPS,
        features={"observation.state": Feature(
            "float64", (len(names),), names,
            {"unit": ["m" if n.endswith("_m") else "rad" for n in names]})},
        gaitdata_meta={"mapping": mapping} if mapping else None,
    )
    return root


def _two_knees(tmp: Path, events: dict[str, Any] | None = None, **meta: Any) -> tuple[Path, Any]:
    ev = _events()
    t = np.arange(int(12.5 * FPS)) / FPS
    knees = {
        "knee_angle_left_rad": _knee(ev["heel_strike_left"], t, 0.9),
        "knee_angle_right_rad": _knee(ev["heel_strike_right"], t, 0.5),
    }
    return _write(tmp / "ds", ev if events is None else events, knees, meta), (ev, t, knees)


# ----------------------------------------------------------------------------- names


def test_side_of_name_known_answers() -> None:
    cases = {
        "heel_strike_left": "left", "heel_strike_r": "right", "left_heel_strike": "left",
        "observation.state.knee_angle_r_rad": "right", "observation.imu_right.gyr_y": "right",
        "LKneeAngles[0]": "left", "RAnkleAngles": "right", "heel_strike": None,
        "knee_angle_rad": None, "left_right_sum": None, "gyr_x": None, "Load": None,
    }  # fmt: skip
    for name, side in cases.items():
        assert side_of_name(name) == side, name
    assert strip_side("heel_strike_left") == "heel_strike" == strip_side("left_heel_strike")
    assert with_side("toe_off_l", "right") == "toe_off_r"


@given(
    st.lists(st.sampled_from(["heel", "strike", "knee", "angle", "toe", "off", "rad"]),
             min_size=1, max_size=4),
    st.sampled_from(["left", "right", "l", "r"]),
    st.integers(0, 4),
    st.sampled_from(["left", "right"]),
)
def test_side_words_round_trip(words: list[str], tok: str, pos: int, to: str) -> None:
    parts = list(words)
    parts.insert(min(pos, len(parts)), tok)
    name = "_".join(parts)
    assert side_of_name(name) == ("left" if tok[0] == "l" else "right")
    assert side_of_name(with_side(name, to)) == to
    assert side_of_name(strip_side(name)) is None


# ----------------------------------------------------------------------------- built files


def test_both_sides_spatiotemporal_known_answers(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    ds, (ev, _, _) = _two_knees(tmp_path, treadmill_speed_m_s=1.2)
    status, out, err = run_gait("cycles", ds, "--json")
    assert status == 0, err
    doc = json.loads(out)
    assert doc["warnings"] == []
    rows = doc["episodes"][0]["cycles"]
    for side in ("left", "right"):
        mine = [r for r in rows if r["side"] == side]
        hs = ev[f"heel_strike_{side}"]
        other = ev["heel_strike_right" if side == "left" else "heel_strike_left"]
        oto = ev["toe_off_right" if side == "left" else "toe_off_left"]
        to = ev[f"toe_off_{side}"]
        assert len(mine) == hs.size - 1
        for k, r in enumerate(mine):
            a, b = hs[k], hs[k + 1]
            c = other[(other > a) & (other < b)]
            o = oto[(oto > a) & (oto < b)]
            t_off = to[(to > a) & (to < b)][0]
            assert r["stride_time_s"] == pytest.approx(b - a)
            assert r["cadence_steps_per_min"] == pytest.approx(120 / (b - a))
            assert r["stance_fraction"] == pytest.approx((t_off - a) / (b - a))
            assert r["swing_fraction"] == pytest.approx(1 - (t_off - a) / (b - a))
            assert r["stride_length_m"] == pytest.approx(1.2 * (b - a))
            if c.size:
                assert r["step_time_s"] == pytest.approx(b - c[0])
                assert r["step_length_m"] == pytest.approx(1.2 * (b - c[0]))
            if c.size and o.size:
                ds_frac = ((o[0] - a) + (t_off - c[0])) / (b - a)
                assert r["double_support_fraction"] == pytest.approx(ds_frac)
    # the left step is 0.6 s, the right 0.5 s: SI = 100 (0.6 - 0.5) / 0.55
    si = doc["symmetry_index_pct"]
    assert si["step_time_s"] == pytest.approx(100 * 0.1 / 0.55, rel=1e-6)
    assert si["stance_fraction"] == pytest.approx(symmetry_index(0.62, 0.60), rel=1e-6)
    assert doc["sides"]["left"]["step_time_s"]["mean"] == pytest.approx(T - STEP_R)
    status, text, _ = run_gait("cycles", ds)
    assert status == 0 and "symmetry index" in text and "right (mean ± SD of 9 cycles)" in text


def test_heel_markers_give_overground_lengths(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    ev = _events()
    t = np.arange(int(12.5 * FPS)) / FPS
    signals = {"knee_angle_left_rad": _knee(ev["heel_strike_left"], t, 0.9),
               "heel_x_left_m": 1.2 * t, "heel_x_right_m": 1.2 * t - 0.3}
    ds = _write(tmp_path / "ds", ev, signals)
    status, out, err = run_gait("cycles", ds, "--heel", "observation.state.heel_x_left_m",
                                "--json")
    assert status == 0, err
    rows = json.loads(out)["episodes"][0]["cycles"]
    assert {r["side"] for r in rows} == {"left", "right"}
    for r in rows:
        assert r["stride_length_m"] == pytest.approx(1.2 * r["stride_time_s"], abs=1e-9)
        assert r["speed_m_s"] == pytest.approx(1.2)
        assert r["step_length_m"] == pytest.approx(0.3, abs=1e-9)


def test_right_events_use_the_right_knee(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    ds, (ev, t, knees) = _two_knees(tmp_path)
    status, out, err = run_gait("cycles", ds, "--events", "heel_strike_right",
                                "--problem", "knee-fsm", "--json")
    assert status == 0, err
    doc = json.loads(out)
    rows = doc["episodes"][0]["cycles"]
    assert {r["side"] for r in rows} == {"right"} and len(rows) == 9
    hs = ev["heel_strike_right"]
    for k, r in enumerate(rows):
        sel = (t >= hs[k]) & (t < hs[k + 1])
        # the swing-flexion peak is the right knee's (0.6 rad), never the left one's (1.0)
        assert r["SWF.peak_rad"] == pytest.approx(knees["knee_angle_right_rad"][sel].max())
    assert doc["target"]["right"]["feature"] == "observation.state.knee_angle_right_rad"
    # the other side's knee named explicitly for right events: refused, naming the fix
    status, out, err = run_gait("cycles", ds, "--events", "heel_strike_right",
                                "--knee", "observation.state.knee_angle_left_rad")
    assert status == 2 and out == ""
    assert "is the left knee but the events are the right side's" in err
    # a problem's metrics with events of both sides and no side named: refused
    status, _, err = run_gait("cycles", ds, "--problem", "knee-fsm")
    assert status == 2 and "heel_strike_left" in err and "heel_strike_right" in err


def test_sideless_events_with_two_knees_refuse_the_metric(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    ev = _events()
    ds, _ = _two_knees(tmp_path, {"heel_strike": ev["heel_strike_right"]})
    status, out, err = run_gait("cycles", ds, "--problem", "knee-fsm")
    assert status == 2 and out == ""
    line, = err.strip().splitlines()
    assert "2 candidates" in line
    assert "knee_angle_left_rad" in line and "knee_angle_right_rad" in line and "--knee" in line
    # plain cycles need no knee: they run, without knee metrics or a target
    status, out, err = run_gait("cycles", ds, "--json")
    assert status == 0, err
    doc = json.loads(out)
    assert doc["n_cycles"] == 9 and doc["target"] == {}


def test_side_declared_by_the_mapping(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    ev = _events()
    t = np.arange(int(12.5 * FPS)) / FPS
    knees = {"knee_angle_left_rad": _knee(ev["heel_strike_left"], t, 0.9),
             "knee_angle_right_rad": _knee(ev["heel_strike_right"], t, 0.5)}
    mapping = {"events": {"heel_strike": {"topic": "/ic", "field": "t", "side": "right"}}}
    ds = _write(tmp_path / "ds", {"heel_strike": ev["heel_strike_right"]}, knees,
                mapping=mapping)
    status, out, err = run_gait("cycles", ds, "--problem", "knee-fsm", "--json")
    assert status == 0, err
    rows = json.loads(out)["episodes"][0]["cycles"]
    assert {r["side"] for r in rows} == {"right"}
    hs = ev["heel_strike_right"]
    for k, r in enumerate(rows):
        sel = (t >= hs[k]) & (t < hs[k + 1])
        assert r["SWF.peak_rad"] == pytest.approx(knees["knee_angle_right_rad"][sel].max())


def test_alternating_contacts_are_flagged_as_steps(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    """One contact stream with a side label beside it, as lower-back IMU pipelines write it."""
    ev = _events()
    t = np.arange(int(12.5 * FPS)) / FPS
    contacts = np.r_[ev["heel_strike_left"], ev["heel_strike_right"]]
    labels = np.r_[["left"] * ev["heel_strike_left"].size, ["right"] * ev["heel_strike_right"].size]
    order = np.argsort(contacts)
    contacts, labels = contacts[order], labels[order]
    knee = {"knee_angle_rad": _knee(ev["heel_strike_left"], t, 0.9)}  # the left leg, unnamed side
    ds = _write(tmp_path / "steps", {"heel_strike": contacts}, knee)
    status, out, err = run_gait("cycles", ds, "--json")
    assert status == 0
    doc = json.loads(out)
    durations = [r["duration_s"] for r in doc["episodes"][0]["cycles"]]
    np.testing.assert_allclose(durations, np.diff(contacts))  # steps: 0.5 / 0.6 s
    warning, = doc["warnings"]
    assert "look like steps, not strides" in warning and "split_by" in warning
    assert "alternates between consecutive cycles" in warning
    assert "look like steps" in err
    # split by the label (what the mapping's split_by writes): strides of each side
    split = {f"heel_strike_{s}": contacts[labels == s] for s in ("left", "right")}
    ds2 = _write(tmp_path / "strides", split, knee)
    status, out, err = run_gait("cycles", ds2, "--json")
    assert status == 0, err
    doc = json.loads(out)
    assert doc["warnings"] == []
    for s in ("left", "right"):
        got = [r["duration_s"] for r in doc["episodes"][0]["cycles"] if r["side"] == s]
        np.testing.assert_allclose(got, np.diff(split[f"heel_strike_{s}"]))


def test_standing_period_is_no_cycle(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    """Gyroscope fallback over two walking bouts of 8 strides (1 s) with 5 s of standing."""

    def bout(n: int) -> np.ndarray:
        ph = (np.arange(n * FPS) / FPS) % 1.0
        swing = np.where(ph >= 0.6, -3 * np.sin(np.pi * (ph - 0.6) / 0.4), 0.0)
        push = np.where((ph > 0.5) & (ph < 0.6), np.sin(np.pi * (ph - 0.5) / 0.1), 0.0)
        return swing + push

    rng = np.random.default_rng(7)
    g = np.r_[np.zeros(50), bout(8), np.zeros(500), bout(8), np.zeros(50)]
    g = (g + rng.normal(0.0, 0.02, g.size)).astype(np.float64)
    write_dataset(tmp_path / "g", [({"observation.gyr_y": g}, "walk")], fps=FPS,
                  features={"observation.gyr_y": Feature("float64", (1,), None,
                                                         {"unit": "rad/s"})})
    status, out, err = run_gait("cycles", tmp_path / "g", "--gyro", "observation.gyr_y", "--json")
    assert status == 0, err
    doc = json.loads(out)
    durations = np.array([r["duration_s"] for r in doc["episodes"][0]["cycles"]])
    # 8 swings per bout: 7 strides each; the 6 s "cycle" across the standing period is left out
    assert durations.size == 14 and np.all(np.abs(durations - 1.0) < 0.05)
    warning, = doc["warnings"]
    assert "look like standing" in warning and re.search(r"\(6 s with 9\d % stance\)", warning)


# ----------------------------------------------------------------------------- real file


@pytest.fixture(scope="module")
def c3d_ds(tmp_path_factory: pytest.TempPathFactory, gait_data_dir: Path) -> Path:
    from gaitdata.pipeline import ingest

    tmp = tmp_path_factory.mktemp("c3d")
    c3d = shutil.copy(gait_data_dir / "gaitalytics_treadmill_events.c3d", tmp / "t.c3d")
    ingest([c3d], mapping=REPO / "datasets" / "gaitalytics-treadmill-c3d" / "mapping.toml",
           out=tmp / "ds", progress=False)
    return tmp / "ds"


def _c3d_events(path: Path) -> dict[tuple[str, str], np.ndarray]:
    import ezc3d

    c = ezc3d.c3d(str(path))
    p = c["parameters"]
    first = c["header"]["points"]["first_frame"] / p["POINT"]["RATE"]["value"][0]
    times = np.asarray(p["EVENT"]["TIMES"]["value"])[1] - first
    out: dict[tuple[str, str], np.ndarray] = {}
    for lab, ctx, t in zip(p["EVENT"]["LABELS"]["value"], p["EVENT"]["CONTEXTS"]["value"], times,
                           strict=True):
        out.setdefault((ctx.lower(), lab), []).append(t)  # type: ignore[arg-type]
    return {k: np.sort(np.asarray(v)) for k, v in out.items()}


def test_c3d_both_sides_stride_times_from_the_logged_events(  # type: ignore[no-untyped-def]
    c3d_ds: Path, gait_data_dir: Path, run_gait
) -> None:
    ref = _c3d_events(gait_data_dir / "gaitalytics_treadmill_events.c3d")
    status, out, err = run_gait("cycles", c3d_ds, "--json")
    assert status == 0, err
    doc = json.loads(out)
    assert doc["warnings"] == []
    rows = doc["episodes"][0]["cycles"]
    means = {}
    for side in ("left", "right"):
        hs, to = ref[(side, "Foot Strike")], ref[(side, "Foot Off")]
        mine = [r for r in rows if r["side"] == side]
        assert hs.size == 11 and len(mine) == 10
        np.testing.assert_allclose([r["stride_time_s"] for r in mine], np.diff(hs), atol=1e-6)
        stance = [(to[(to > a) & (to < b)][0] - a) / (b - a) for a, b in itertools.pairwise(hs)]
        np.testing.assert_allclose([r["stance_fraction"] for r in mine], stance, atol=1e-6)
        other = ref[("right" if side == "left" else "left", "Foot Strike")]
        steps = [b - other[(other > a) & (other < b)][0] for a, b in itertools.pairwise(hs)]
        np.testing.assert_allclose([r["step_time_s"] for r in mine], steps, atol=1e-6)
        means[side] = float(np.mean(steps))
        # each side's knee is measured against Winter's knee band, converted from deg
        tgt = doc["target"][side]
        assert tgt["feature"] == f"observation.state.knee_angle_{side}_rad"
        assert "converted from deg to rad" in tgt["note"] and tgt["band"] is True
    si = 100 * (means["left"] - means["right"]) / (0.5 * (means["left"] + means["right"]))
    assert doc["symmetry_index_pct"]["step_time_s"] == pytest.approx(si, abs=1e-3)  # float32 times


def test_gaitmap_both_feet_from_one_gyro_option(gait_data_dir: Path, tmp_path: Path) -> None:
    """Two foot IMUs (gaitmap's sample): ``gyro=`` of the left foot brings the right foot's along;
    each foot's cycles vs its motion-capture initial contacts (stride = pre_ic → ic, samples at
    204.8 Hz); the pause between the walking bouts is no cycle."""
    from gaitdata.gait import segment
    from gaitdata.pipeline import ingest

    ds = ingest([gait_data_dir / "gaitmap_imu_sample.csv"],
                mapping=REPO / "datasets" / "gaitmap-imu" / "mapping.toml", out=tmp_path / "gm",
                progress=False)
    cyc = segment(ds, gyro="observation.imu_left.gyr_y")
    assert set(cyc["side"]) == {"left", "right"}
    assert cyc["duration_s"].max() < 2.5
    assert all("look like standing" in n for n in cyc.attrs["event_notes"])
    ann = pd.read_csv(gait_data_dir / "gaitmap_stride_events_sample.csv")
    for foot in ("left", "right"):
        ref = ann[ann.foot == foot]
        a, b = ref.pre_ic.to_numpy() / 204.8, ref.ic.to_numpy() / 204.8
        mine = cyc[cyc.side == foot]
        hs, dur = mine.heel_strike_s.to_numpy(), mine.stride_time_s.to_numpy()
        k = np.abs(hs[None, :] - a[:, None]).argmin(axis=1)
        hs_err, dur_err = np.abs(hs[k] - a), np.abs(dur[k] - (b - a))
        matched = (hs_err < 0.05) & (dur_err < 0.05)
        # measured: left 26 of 28, right 28 of 29; median stride-time error 0.006 / 0.005 s
        assert matched.sum() >= ref.shape[0] - 2, (foot, matched.sum(), ref.shape[0])
        assert float(np.median(dur_err)) < 0.01, foot
        assert np.isfinite(mine.step_time_s).mean() > 0.9  # the other foot's contacts are used


@given(
    st.lists(st.floats(0.8, 1.6), min_size=2, max_size=8),
    st.floats(0.35, 0.65),
    st.floats(0.55, 0.7),
)
def test_spatiotemporal_identities(strides: list[float], opp: float, stance: float) -> None:
    """Per cycle: this side's step + the other side's step = the stride, cadence · stride = 120,
    stance + swing = 1, whatever the stride times and the other foot's timing."""
    from gaitdata.gait import add_spatiotemporal, cycle_table

    hs = np.r_[0.0, np.cumsum(strides)] + 0.5
    d = np.diff(hs)
    other = hs[:-1] + opp * d
    to = hs[:-1] + stance * d
    cyc = add_spatiotemporal(cycle_table(FPS, int((hs[-1] + 1) * FPS), hs, to, side="left"),
                             other, other[:-1] + (stance - 0.5) * d[1:] if d.size > 1 else [])
    np.testing.assert_allclose(cyc.step_time_s + cyc.opposite_foot_contact * cyc.stride_time_s,
                               cyc.stride_time_s, atol=1e-9)
    np.testing.assert_allclose(cyc.cadence_steps_per_min * cyc.stride_time_s, 120.0)
    np.testing.assert_allclose(cyc.stance_fraction + cyc.swing_fraction, 1.0)


def test_initial_contact_names_with_short_side_words(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    """Events named as IMU pipelines name them: initial / terminal contact, side ``_l`` / ``_r``."""
    ev = _events()
    renamed = {
        "initial_contact_l": ev["heel_strike_left"], "terminal_contact_l": ev["toe_off_left"],
        "initial_contact_r": ev["heel_strike_right"], "terminal_contact_r": ev["toe_off_right"],
    }  # fmt: skip
    t = np.arange(int(12.5 * FPS)) / FPS
    ds = _write(tmp_path / "ds", renamed, {"knee_angle_l_rad": _knee(ev["heel_strike_left"], t,
                                                                      0.9)})
    status, out, err = run_gait("cycles", ds, "--json")
    assert status == 0, err
    doc = json.loads(out)
    for side in ("left", "right"):
        rows = [r for r in doc["episodes"][0]["cycles"] if r["side"] == side]
        assert len(rows) == 9
        np.testing.assert_allclose([r["stance_fraction"] for r in rows], STANCE[side])
        assert all(np.isfinite(r["double_support_fraction"]) for r in rows[1:])
    assert doc["target"]["left"]["feature"] == "observation.state.knee_angle_l_rad"
    assert "right" not in doc["target"]  # no right knee: nothing measured on the right side
