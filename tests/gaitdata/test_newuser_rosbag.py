"""A new user's ROS 2 MCAP (written with rosbags: JointState with 2 named joints in the order
ankle, knee; WrenchStamped; Float64MultiArray at a lower rate), mapped from ``gait inspect``
alone, ingested and checked against the bag's own samples; and the mistakes a user makes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gaitdata.lerobot import Dataset

T0 = 1_700_000_000_000_000_000
RATE_NS = 5_000_000  # 200 Hz
N = 400  # 2 s


def _knee(t_s: np.ndarray) -> np.ndarray:
    return 0.5 * np.sin(2 * np.pi * t_s) + 0.5


def _fz(t_s: np.ndarray) -> np.ndarray:
    ph = t_s % 1.0
    return np.where(ph < 0.6, 700.0 * np.sin(np.pi * ph / 0.6), 0.0)


@pytest.fixture(scope="module")
def device_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    ty = ts.types
    js, ws, fma = (ty["sensor_msgs/msg/JointState"], ty["geometry_msgs/msg/WrenchStamped"],
                   ty["std_msgs/msg/Float64MultiArray"])
    hdr_t, time_t = ty["std_msgs/msg/Header"], ty["builtin_interfaces/msg/Time"]
    wrench_t, vec_t = ty["geometry_msgs/msg/Wrench"], ty["geometry_msgs/msg/Vector3"]
    layout_t = ty["std_msgs/msg/MultiArrayLayout"]
    path = tmp_path_factory.mktemp("bags") / "device_bag"
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        cj = w.add_connection("/joint_states", js.__msgtype__, typestore=ts)
        cw = w.add_connection("/loadcell", ws.__msgtype__, typestore=ts)
        cm = w.add_connection("/ctrl/params", fma.__msgtype__, typestore=ts)
        for i in range(N):
            t = T0 + i * RATE_NS
            t_s = np.array(i * RATE_NS / 1e9)
            hdr = hdr_t(stamp=time_t(sec=t // 10**9, nanosec=t % 10**9), frame_id="base")
            m = js(header=hdr, name=["ankle", "knee"],
                   position=np.array([0.2 * np.cos(2 * np.pi * t_s), float(_knee(t_s))]),
                   velocity=np.zeros(2), effort=np.zeros(2))
            w.write(cj, t, ts.serialize_cdr(m, js.__msgtype__))
            force = vec_t(x=0.0, y=0.0, z=float(_fz(t_s)))
            m2 = ws(header=hdr, wrench=wrench_t(force=force, torque=vec_t(x=0.0, y=0.0, z=0.0)))
            w.write(cw, t, ts.serialize_cdr(m2, ws.__msgtype__))
            if i % 20 == 0:  # 10 Hz
                m3 = fma(layout=layout_t(dim=[], data_offset=0),
                         data=np.array([3.0 + i / 1000, 0.1, 5.0]))
                w.write(cm, t, ts.serialize_cdr(m3, fma.__msgtype__))
    return path


MAPPING = """\
fps = 100
[features."observation.state"]
knee = { topic = "/joint_states", field = "position", key = "knee", unit = "rad" }
ankle = { topic = "/joint_states", field = "position", key = "ankle", unit = "rad" }
fz = { topic = "/loadcell", field = "wrench.force.z", unit = "N" }
[features.action]
k = { topic = "/ctrl/params", field = "data[0]", interp = "hold" }
"""


def test_inspect_shows_the_joint_keys(run_gait: Any, device_bag: Path) -> None:
    code, out, err = run_gait("inspect", str(device_bag), "--json")
    assert code == 0, err
    streams = {s["name"]: s for s in json.loads(out)["streams"]}
    assert streams["/joint_states"]["count"] == N
    assert any("['ankle', 'knee']" in n for n in streams["/joint_states"]["notes"])
    assert "wrench.force.z" in streams["/loadcell"]["fields"]
    assert "data[i]" in streams["/ctrl/params"]["fields"]


def test_bag_ingest_matches_its_samples(run_gait: Any, device_bag: Path, tmp_path: Path) -> None:
    m = tmp_path / "m.toml"
    m.write_text(MAPPING)
    out = tmp_path / "ds"
    code, _, err = run_gait("ingest", str(device_bag), "--mapping", str(m), "--out", str(out),
                            "--no-progress")
    assert code == 0, err
    ds = Dataset.open(out)
    t_s = np.arange(ds.num_frames) / 100.0
    assert ds.num_frames == 200
    x = ds.to_numpy("observation.state")
    np.testing.assert_allclose(x[:, 0], _knee(t_s), atol=1e-6)  # key picks knee, not index 0
    np.testing.assert_allclose(x[:, 1], 0.2 * np.cos(2 * np.pi * t_s), atol=1e-6)
    np.testing.assert_allclose(x[:, 2], _fz(t_s), atol=1e-3)
    k = ds.to_numpy("action.k")
    np.testing.assert_allclose(k, 3.0 + np.floor(t_s * 10) * 20 / 1000, atol=1e-6)  # held
    code, cyc, err = run_gait("cycles", str(out), "--contact", "observation.state.fz", "--json")
    assert code == 0, err
    got = json.loads(cyc)["episodes"][0]["cycles"]
    assert len(got) == 1 and got[0]["duration_s"] == pytest.approx(1.0, abs=0.011)


def test_key_typo_names_only_that_dimension(run_gait: Any, device_bag: Path,
                                            tmp_path: Path) -> None:
    m = tmp_path / "m.toml"
    m.write_text(MAPPING.replace('key = "knee"', 'key = "kne"')
                 .replace("/loadcell", "/load_cell"))
    out = tmp_path / "ds"
    code, _, err = run_gait("ingest", str(device_bag), "--mapping", str(m), "--out", str(out))
    assert code == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 2
    kne = next(ln for ln in lines if "'kne'" in ln)
    assert kne.endswith(f'[{m}: features."observation.state".knee]')  # not ankle too
    topic = next(ln for ln in lines if "/load_cell" in ln)
    assert "/loadcell" in topic and topic.endswith(f'[{m}: features."observation.state".fz]')
    assert not out.exists()


def test_out_that_is_a_file(run_gait: Any, device_bag: Path, tmp_path: Path) -> None:
    m = tmp_path / "m.toml"
    m.write_text(MAPPING)
    for extra in ([], ["--append"]):
        code, _, err = run_gait("ingest", str(device_bag), "--mapping", str(m), "--out", str(m),
                                *extra)
        assert code == 2
        assert err.strip() == (f"gait ingest: error: {m}: is a file, not a dataset folder; "
                               "choose a new output folder for --out")
    assert m.read_text() == MAPPING


def test_sparse_field_warns_about_the_time_unit(tmp_path: Path) -> None:
    """A 2 Hz linear field at fps 100: the summary says to check the time unit."""
    from gaitdata.pipeline import ingest_with_summary

    csv = tmp_path / "slow.csv"
    csv.write_text("t,x\n" + "\n".join(f"{i * 0.5},{i}" for i in range(10)) + "\n")
    mapping = {"fps": 100, "time": {"field": "t", "unit": "s"},
               "features": {"obs": {"x": {"topic": "", "field": "x"}}}}
    ds, summary = ingest_with_summary([csv], mapping=mapping, out=tmp_path / "ds",
                                      progress=False)
    assert ds.num_frames == 451
    assert summary.warnings == [
        f"{csv}: features.obs.x: x is sampled at 2 Hz, 50× below fps 100: check the [time] unit "
        "(ms read as s stretches time 1000×)"
    ]


def test_cycles_rejects_a_vector_contact_and_a_negative_threshold(
    run_gait: Any, device_bag: Path, tmp_path: Path
) -> None:
    m = tmp_path / "m.toml"
    m.write_text(MAPPING)
    out = tmp_path / "ds"
    assert run_gait("ingest", str(device_bag), "--mapping", str(m), "--out", str(out),
                    "--no-progress")[0] == 0
    code, stdout, err = run_gait("cycles", str(out), "--contact", "observation.state",
                                 "--threshold", "-5")
    assert code == 2 and stdout == ""
    assert err.strip().splitlines() == [
        f"gait cycles: error: {out}: --contact observation.state: a feature of 3 dimensions; "
        "name one dimension: observation.state.knee, observation.state.ankle, "
        "observation.state.fz",
        f"gait cycles: error: {out}: --threshold -5.0: expected a fraction 0-1 of body weight / "
        "signal range, or an absolute level >= 1 in the signal's units",
    ]
    code, stdout, err = run_gait("cycles", str(out), "--contact", "action.k")  # never unloads
    assert code == 0
    assert "0 gait cycles" in stdout
    assert "warning:" in err and "no complete gait cycle found" in err


def test_no_common_span_says_by_how_much(tmp_path: Path) -> None:
    from gaitdata.errors import SourceError
    from gaitdata.pipeline import ingest_with_summary

    csv = tmp_path / "a.csv"
    csv.write_text("t,x,y\n0,1,\n0.1,2,\n0.2,3,\n0.5,,1\n0.6,,2\n0.7,,3\n")
    mapping = {"fps": 100, "time": {"field": "t", "unit": "s"},
               "features": {"obs": {"x": {"topic": "", "field": "x"},
                                    "y": {"topic": "", "field": "y"}}}}
    with pytest.raises(SourceError) as info:
        ingest_with_summary([csv], mapping=mapping, out=tmp_path / "ds", progress=False)
    assert any("x ends 0.3 s before y starts" in p for p in info.value.problems), \
        info.value.problems
    assert not (tmp_path / "ds").exists()


def test_interrupt_mid_ingest_leaves_nothing(
    run_gait: Any, device_bag: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import gaitdata.pipeline.files as pipeline

    def interrupted(*args: Any, **kwargs: Any) -> Any:
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, "align", interrupted)
    m = tmp_path / "m.toml"
    m.write_text(MAPPING)
    out = tmp_path / "ds"
    code, _, err = run_gait("ingest", str(device_bag), "--mapping", str(m), "--out", str(out))
    assert code == 130
    assert err.strip() == "gait ingest: interrupted; nothing was written"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.toml"]


def test_inspect_shows_array_lengths(run_gait: Any, device_bag: Path) -> None:
    code, out, err = run_gait("inspect", str(device_bag))
    assert code == 0, err
    assert "note: array lengths in the first message: data[0..2]" in out
    assert ("note: array lengths in the first message: position[0..1], velocity[0..1], "
            "effort[0..1]") in out


def test_copied_placeholders_and_missing_slash_say_what_to_write(
    run_gait: Any, device_bag: Path, tmp_path: Path
) -> None:
    m = tmp_path / "m.toml"
    m.write_text('fps = 100\n[features.x]\n'
                 'a = { topic = "/ctrl/params", field = "data[i]" }\n'
                 'b = { topic = "joint_states", field = "position", key = "knee" }\n')
    code, _, err = run_gait("ingest", str(device_bag), "--mapping", str(m), "--out",
                            str(tmp_path / "ds"))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 2
    a = next(ln for ln in lines if "data[i]" in ln)
    assert "[i] stands for an array index" in a and "(data[0])" in a
    assert a.endswith(f"[{m}: features.x.a]")
    b = next(ln for ln in lines if "'joint_states'" in ln)
    assert 'did you mean topic = "/joint_states"?' in b
    assert b.endswith(f"[{m}: features.x.b]")


def test_mat_column_placeholder_says_what_to_write(tmp_path: Path) -> None:
    import scipy.io as sio

    from gaitdata.errors import MappingError
    from gaitdata.pipeline import ingest_with_summary

    path = tmp_path / "log.mat"
    sio.savemat(path, {"log": {"t": np.arange(10.0).reshape(-1, 1), "K": np.ones((10, 4))}})
    mapping = {"fps": 1, "time": {"topic": "log", "field": "t", "unit": "s"},
               "features": {"action": {"k": {"topic": "log", "field": "K[i]"}}}}
    with pytest.raises(MappingError) as info:
        ingest_with_summary([path], mapping=mapping, out=tmp_path / "ds", progress=False)
    assert info.value.problems == [
        f"{path}: log:K[i]: [i] stands for a column index; write K[0], K[1], ... (one dimension "
        "each) [mapping: features.action.k]"
    ]


def test_time_section_on_a_bag_is_reported_as_ignored(device_bag: Path, tmp_path: Path) -> None:
    from gaitdata.pipeline import ingest_with_summary

    mapping = {"fps": 100, "time": {"field": "t", "unit": "s"},
               "features": {"x": {"fz": {"topic": "/loadcell", "field": "wrench.force.z"}}}}
    ds, summary = ingest_with_summary([device_bag], mapping=mapping, out=tmp_path / "ds",
                                      progress=False)
    assert ds.num_frames == 200
    assert summary.warnings == [
        f'{device_bag}: [time] ignored: ROS messages carry their own clocks; choose one with '
        'clock = "header" | "log"'
    ]



def test_index_past_the_end_points_to_the_array_lengths(device_bag: Path, tmp_path: Path) -> None:
    from gaitdata.errors import MappingError
    from gaitdata.pipeline import ingest_with_summary

    mapping = {"fps": 100, "features": {"x": {"a": {"topic": "/joint_states",
                                                    "field": "position[5]"}}}}
    with pytest.raises(MappingError) as info:
        ingest_with_summary([device_bag], mapping=mapping, out=tmp_path / "ds", progress=False)
    assert info.value.problems == [
        f"{device_bag}: /joint_states:position[5]: no message of topic /joint_states has it "
        f"({N} messages); an index past the end of the array? `gait inspect` shows the array "
        "lengths [mapping: features.x.a]"
    ]


def test_unwritable_output_is_one_line(run_gait: Any, device_bag: Path, tmp_path: Path) -> None:
    m = tmp_path / "m.toml"
    m.write_text(MAPPING)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    code, _, err = run_gait("ingest", str(device_bag), "--mapping", str(m), "--out",
                            str(blocker / "ds"))
    assert code == 2 and "Traceback" not in err
    assert err.strip() == (f"gait ingest: error: {blocker / 'ds'}: cannot create the dataset "
                           f"folder here (File exists: {blocker}); choose a writable output path")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "m.toml"]


def test_disk_errors_while_writing_are_one_line_and_leave_nothing(
    run_gait: Any, device_bag: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from gaitdata.lerobot import DatasetWriter

    def full(*args: Any, **kwargs: Any) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(DatasetWriter, "add_episode", full)
    m = tmp_path / "m.toml"
    m.write_text(MAPPING)
    out = tmp_path / "ds"
    code, _, err = run_gait("ingest", str(device_bag), "--mapping", str(m), "--out", str(out))
    assert code == 2
    assert err.strip() == (f"gait ingest: error: {out}: cannot write the dataset (No space left "
                           "on device); nothing was written")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.toml"]


@pytest.mark.parametrize("empty", [True, False])
def test_append_to_a_folder_without_a_dataset(
    run_gait: Any, device_bag: Path, tmp_path: Path, empty: bool
) -> None:
    m = tmp_path / "m.toml"
    m.write_text(MAPPING)
    out = tmp_path / "ds"
    out.mkdir()
    if not empty:
        (out / "notes.txt").write_text("mine")
    code, _, err = run_gait("ingest", str(device_bag), "--mapping", str(m), "--out", str(out),
                            "--append")
    assert code == 2
    what = "an empty folder" if empty else "a folder"
    assert err.strip() == (
        f"gait ingest: error: {out}: {what} without a dataset (no meta/info.json); --append adds "
        "to a dataset written by gait ingest: for a new dataset give --out a path that does not "
        "exist yet"
    )
    assert sorted(p.name for p in out.iterdir()) == ([] if empty else ["notes.txt"])
