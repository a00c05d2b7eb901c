"""A controller that logs its FSM state as 1-4 (a ROS 2 MCAP bag written with rosbags): the
mapping's ``[fsm] codes`` give the right phases to ``gait cycles`` and ``gait tuples``; without
them the knee problem's codes (0-3) refuse them instead of shifting every phase by one. And a
two-state stance/swing controller (any names) ingests and segments."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from realfiles import std, write_ros2_mcap, write_toml

from gaitdata.errors import MappingError
from gaitdata.gait.dataset import fsm_feature
from gaitdata.gait.fsm import fsm_from_codes
from gaitdata.lerobot import Dataset
from gaitdata.mapping import Mapping
from replay.systems.knee_fsm.problem import PHASES
from replay.systems.knee_fsm.synthetic import synthetic_knee_session

T0 = 1_700_000_000_000_000_000


def _bag(tmp: Path) -> tuple[Path, object]:
    s = synthetic_knee_session(8, seed=3)
    t = T0 + np.arange(s.knee_rad.size, dtype=np.int64) * 10_000_000  # 100 Hz
    f64, i32 = std.types["std_msgs/msg/Float64"], std.types["std_msgs/msg/Int32"]
    f64a = std.types["std_msgs/msg/Float64MultiArray"]
    layout = std.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    logged = np.where(s.fsm >= 0, s.fsm + 1, 0)  # the controller's own codes: 1-4, 0 idle
    bag = write_ros2_mcap(
        tmp / "session",
        {
            "/knee": ("std_msgs/msg/Float64", [(int(a), f64(data=float(v)))
                                              for a, v in zip(t, s.knee_rad, strict=True)]),
            "/load": ("std_msgs/msg/Float64", [(int(a), f64(data=float(v)))
                                              for a, v in zip(t, s.load_n, strict=True)]),
            "/fsm": ("std_msgs/msg/Int32", [(int(a), i32(data=int(v)))
                                           for a, v in zip(t, logged, strict=True)]),
            "/impedance": ("std_msgs/msg/Float64MultiArray", [
                (int(a), f64a(layout=layout, data=np.asarray(row, dtype=np.float64)))
                for a, row in zip(t, s.action, strict=True)]),
        },
    )
    return bag, s


MAPPING = """
fps = 100
[features."observation.state"]
knee_angle = { topic = "/knee", field = "data", unit = "rad" }
load_z = { topic = "/load", field = "data", unit = "N" }
[features."observation.fsm_state"]
state = { topic = "/fsm", field = "data", dtype = "int64" }
"""
ACTION = """[features.action]
"STF.stiffness_nm_per_rad" = { topic = "/impedance", field = "data[0]" }
"STF.damping_nms_per_rad" = { topic = "/impedance", field = "data[1]" }
"STF.equilibrium_rad" = { topic = "/impedance", field = "data[2]" }
"STE.stiffness_nm_per_rad" = { topic = "/impedance", field = "data[3]" }
"STE.damping_nms_per_rad" = { topic = "/impedance", field = "data[4]" }
"STE.equilibrium_rad" = { topic = "/impedance", field = "data[5]" }
"SWF.stiffness_nm_per_rad" = { topic = "/impedance", field = "data[6]" }
"SWF.damping_nms_per_rad" = { topic = "/impedance", field = "data[7]" }
"SWF.equilibrium_rad" = { topic = "/impedance", field = "data[8]" }
"SWE.stiffness_nm_per_rad" = { topic = "/impedance", field = "data[9]" }
"SWE.damping_nms_per_rad" = { topic = "/impedance", field = "data[10]" }
"SWE.equilibrium_rad" = { topic = "/impedance", field = "data[11]" }
"""
CODES = """
[fsm]
feature = "observation.fsm_state"
codes = { 1 = "STF", 2 = "STE", 3 = "SWF", 4 = "SWE", 0 = "none" }
"""


def test_fsm_codes_from_the_mapping_give_the_designed_phases(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    bag, s = _bag(tmp_path)
    m = write_toml(tmp_path / "m.toml", MAPPING + ACTION + CODES)
    assert run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds")[0] == 0
    status, out, err = run_gait("cycles", tmp_path / "ds", "--contact",
                                "observation.state.load_z", "--json", "--problem", "knee-fsm")
    assert status == 0, err
    doc = json.loads(out)
    cycles = doc["episodes"][0]["cycles"]
    assert len(cycles) >= 6
    # the per-phase extremes found on the logged (mapped) FSM phases are the designed ones
    first_hs = cycles[0]["heel_strike_s"] * 100  # the episode starts at the first frame
    k0 = int(np.argmin(np.abs(s.hs_frames - first_hs)))
    assert abs(s.hs_frames[k0] - first_hs) <= 1.5  # contact detection: within a frame or so
    for j, c in enumerate(cycles):
        np.testing.assert_allclose(
            [c[f"{p}.peak_rad"] for p in PHASES], s.points[k0 + j, :, 0], rtol=1e-6
        )
    # the codes really come from the mapping: the logged state, mapped, is the designed phase
    ds = Dataset.open(tmp_path / "ds")
    feat, codes = fsm_feature(ds, None)
    assert feat == "observation.fsm_state" and codes == {0: "none", 1: "STF", 2: "STE",
                                                         3: "SWF", 4: "SWE"}
    phases, names = fsm_from_codes(
        np.asarray(ds.to_numpy(feat, episodes=[0])).reshape(-1), feat, codes
    )
    assert names == PHASES
    np.testing.assert_array_equal(phases, s.fsm[: phases.size])
    # gait tuples reads the same codes (no error, phases named)
    status, out, err = run_gait("tuples", tmp_path / "ds", "--out", tmp_path / "t.parquet",
                                "--json", "--problem", "knee-fsm")
    assert status == 0, err
    tdoc = json.loads(out)
    # the same cycles as gait cycles found, every designed phase present, one tuple each (one
    # impedance block of 5 cycles gives one (x, u, x') per phase)
    assert tdoc["cycles"] == len(cycles) and list(tdoc["phases"]) == list(PHASES)
    assert all(p["tuples"] == 1 for p in tdoc["phases"].values()) and tdoc["tuples"] == 4


def test_unmatched_fsm_codes_are_refused(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    bag, _ = _bag(tmp_path)
    m = write_toml(tmp_path / "m.toml", MAPPING)
    assert run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds")[0] == 0
    status, out, err = run_gait("cycles", tmp_path / "ds", "--fsm", "observation.fsm_state",
                                "--contact", "observation.state.load_z", "--problem", "knee-fsm")
    assert status == 2 and out == ""
    assert "logged value(s) 4 are not FSM codes" in err and "[fsm]" in err
    assert len(err.strip().splitlines()) == 1


def test_fsm_section_is_validated() -> None:
    base = {"fps": 100, "features": {"s": {"q": {"topic": "/a", "field": "data"}}}}
    with pytest.raises(MappingError) as e:
        Mapping.from_dict({**base, "fsm": {"feature": "nope", "codes": {"1": "STF", "x": "SW",
                                                                       "3": "", "4": "a.b"}}})
    text = str(e.value)
    assert "fsm.feature" in text and "fsm.codes.x" in text
    assert "fsm.codes.3" in text and "fsm.codes.4" in text and "fsm.codes.1" not in text
    with pytest.raises(MappingError, match="names no phase"):
        Mapping.from_dict({**base, "fsm": {"feature": "s", "codes": {"0": "none"}}})
    two = Mapping.from_dict({**base, "fsm": {"feature": "s", "codes": {"1": "STF", "3": "SWF"}}})
    assert two.fsm is not None and two.fsm.as_dict() == {1: "STF", 3: "SWF"}
    m = Mapping.from_dict({**base, "fsm": {"feature": "s", "codes": {
        "1": "STF", "2": "STE", "3": "SWF", "4": "SWE"}}})
    assert m.fsm is not None and m.fsm.as_dict()[4] == "SWE"
    assert Mapping.from_dict(m.to_dict()) == m


def test_codes_the_mapping_does_not_name_are_refused_at_ingest(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    bag, _ = _bag(tmp_path)
    m = write_toml(tmp_path / "m.toml", MAPPING + """
[fsm]
feature = "observation.fsm_state"
codes = { 1 = "STF", 2 = "STE", 3 = "SWF", 4 = "SWE" }
""")
    status, _, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 2 and not (tmp_path / "ds").exists()
    assert "logs 0, which [fsm] codes does not name" in err


TWO_PHASE = """
[fsm]
feature = "observation.fsm_state"
codes = { 0 = "stance", 1 = "swing", 9 = "none" }
"""


def _two_phase_bag(tmp: Path) -> tuple[Path, object]:
    """A stance/swing controller's log: state 0 from heel strike to toe off, 1 in swing, 9 idle
    before the first heel strike."""
    s = synthetic_knee_session(8, seed=4)
    t = T0 + np.arange(s.knee_rad.size, dtype=np.int64) * 10_000_000  # 100 Hz
    f64, i32 = std.types["std_msgs/msg/Float64"], std.types["std_msgs/msg/Int32"]
    state = np.full(s.knee_rad.size, 9)
    for a, to, b in zip(s.hs_frames[:-1], s.to_frames, s.hs_frames[1:], strict=True):
        state[a:to], state[to:b] = 0, 1
    state[s.hs_frames[-1]:] = 0
    bag = write_ros2_mcap(
        tmp / "two",
        {
            "/knee": ("std_msgs/msg/Float64", [(int(a), f64(data=float(v)))
                                              for a, v in zip(t, s.knee_rad, strict=True)]),
            "/load": ("std_msgs/msg/Float64", [(int(a), f64(data=float(v)))
                                              for a, v in zip(t, s.load_n, strict=True)]),
            "/fsm": ("std_msgs/msg/Int32", [(int(a), i32(data=int(v)))
                                           for a, v in zip(t, state, strict=True)]),
        },
    )
    return bag, s


def test_a_two_phase_fsm_with_any_names_ingests_and_segments(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    bag, s = _two_phase_bag(tmp_path)
    m = write_toml(tmp_path / "m.toml", MAPPING + TWO_PHASE)
    status, _, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 0, err
    status, out, err = run_gait("cycles", tmp_path / "ds", "--contact",
                                "observation.state.load_z", "--json")
    assert status == 0, err
    doc = json.loads(out)
    cycles = doc["episodes"][0]["cycles"]
    assert len(cycles) == len(s.to_frames)  # every designed stride, none lost or merged
    for c in cycles:
        # the phase columns carry the mapping's names, and nothing of any system
        assert {"stance.start_s", "stance.fraction", "swing.start_s", "swing.fraction"} <= set(c)
        assert not any(k.startswith(("STF", "STE", "SWF", "SWE")) for k in c)
        # stance starts at the (detected) heel strike, swing at the logged toe off
        assert abs(c["stance.start_s"] - c["heel_strike_s"]) <= 0.015
        assert abs(c["swing.start_s"] - c["toe_off_s"]) <= 0.015
        assert c["stance.fraction"] + c["swing.fraction"] == pytest.approx(1.0)
        assert c["stance.fraction"] == pytest.approx(c["stance_fraction"], abs=0.03)
    ds = Dataset.open(tmp_path / "ds")
    feat, codes = fsm_feature(ds, None)
    assert feat == "observation.fsm_state" and codes == {0: "stance", 1: "swing", 9: "none"}
