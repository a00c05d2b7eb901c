"""gaitdata.pipeline (``gaitdata.ingest``) and the `gait ingest` / `gait inspect` commands.

Most cases run the pipeline on a fake reader (a test double of the Reader protocol reading small
``.npz`` files), so that atomicity, validation order and append safety are tested independently of
any real format. The end-to-end cases use real files: CSV tables (also through the process pool)
and a ROS 2 MCAP bag written with the rosbags writer, carrying analytic signals.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import gaitdata
from gaitdata.errors import ConfigError, MappingError, SourceError
from gaitdata.lerobot import Dataset
from gaitdata.mapping import Mapping
from gaitdata.pipeline import ingest, ingest_with_summary, process_file
from gaitdata.recording import (
    EventSpec,
    FieldRef,
    Inspection,
    Recording,
    Series,
    StreamInfo,
    TimeSpec,
)

S = 1_000_000_000
READS: list[str] = []  # paths the fake reader decoded (to check validation happens first)


# ---------------------------------------------------------------------- the fake reader
class FakeReader:
    """Reads ``.npz`` files: ``<topic>|<field>|t`` / ``|v`` arrays, ``event|<name>`` times.

    ``fail`` (read raises SourceError after validation, as a truncated file discovered while
    decoding) and ``crash`` (read raises a RuntimeError) simulate broken recordings.
    """

    format = "fake"

    def __init__(self, path: Path) -> None:
        self.path = path
        with np.load(path) as z:
            self.arrays = {k: z[k] for k in z.files}

    def _streams(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        for k in self.arrays:
            parts = k.split("|")
            if len(parts) == 3 and parts[2] == "t":
                out.setdefault(parts[0], []).append(parts[1])
        return out

    def validate(
        self,
        fields: list[FieldRef],
        *,
        time: TimeSpec | None = None,
        events: list[EventSpec] | tuple[EventSpec, ...] = (),
    ) -> None:
        streams = self._streams()
        problems = []
        for ref in fields:
            if ref.topic not in streams:
                problems.append(
                    f"{self.path}: unknown topic {ref.topic!r}; the file has: "
                    f"{', '.join(sorted(streams))}"
                )
            elif ref.field not in streams[ref.topic]:
                problems.append(f"{self.path}: {ref}: no such field")
        if problems:
            raise MappingError(problems)

    def inspect(self) -> Inspection:
        streams = [
            StreamInfo(
                name=topic,
                type="fake/Msg",
                count=int(self.arrays[f"{topic}|{fs[0]}|t"].size),
                fields=fs,
                rate_hz=100.0,
                start_ns=0,
                end_ns=S,
                units={fs[0]: "rad"},
            )
            for topic, fs in self._streams().items()
        ]
        return Inspection(
            path=self.path,
            format="fake",
            streams=streams,
            events={"hs": 2},
            metadata={"mass_kg": 70.0},
            notes=["header stamps lag log time by 2 ms"],
        )

    def read(
        self,
        fields: list[FieldRef] | None = None,
        *,
        time: TimeSpec | None = None,
        events: list[EventSpec] | tuple[EventSpec, ...] = (),
        salvage: bool = False,
    ) -> Recording:
        assert fields is not None
        self.validate(fields, time=time, events=events)
        READS.append(str(self.path))
        if "fail" in self.arrays:
            raise SourceError(f"{self.path}: truncated after 3 of 5 chunks; try --salvage")
        if "crash" in self.arrays:
            raise RuntimeError("unexpected end of buffer")
        series = {
            ref: Series(
                t_log_ns=self.arrays[f"{ref.topic}|{ref.field}|t"],
                values=self.arrays[f"{ref.topic}|{ref.field}|v"],
            )
            for ref in fields
        }
        evs = {
            e.name: self.arrays[f"event|{e.name}"]
            for e in events
            if f"event|{e.name}" in self.arrays
        }
        return Recording(
            path=self.path,
            format="fake",
            series=series,
            events=evs,
            metadata={"mass_kg": 70.0, "subject": "S01"},
            warnings=[f"{self.path}: fake warning"],
        )

    def close(self) -> None:
        pass


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> None:
    """Route ``.npz`` sources to the fake reader in gaitdata.pipeline and the inspect command."""
    READS.clear()
    from gaitdata.sources import reader_module as real_module

    def reader_module(path: Path) -> str:
        return "fake" if Path(path).suffix == ".npz" else real_module(Path(path))

    def open_reader(path: Any, *, msg_dir: Any = None) -> Any:
        p = Path(path)
        if not p.exists():
            raise SourceError(f"{p}: no such file or folder")
        return FakeReader(p)

    monkeypatch.setattr("gaitdata.pipeline.files.reader_module", reader_module)
    monkeypatch.setattr("gaitdata.pipeline.files.open_reader", open_reader)
    monkeypatch.setattr("gaitdata.sources.open_reader", open_reader)


def knee(t_s: np.ndarray) -> np.ndarray:
    return 0.5 + 0.25 * t_s  # a ramp: linear interpolation is exact


def load(t_s: np.ndarray) -> np.ndarray:
    return 700.0 - 100.0 * t_s


def make_fake(
    path: Path,
    *,
    duration_s: float = 2.0,
    seed: int = 0,
    extra: dict[str, np.ndarray] | None = None,
) -> Path:
    """A fake recording: knee angle at ~500 Hz (jittered), load at 1 kHz, an impedance step."""
    rng = np.random.default_rng(seed)
    tk = np.unique(
        np.round(
            (np.arange(0, duration_s, 0.002) + rng.uniform(0, 0.001, int(duration_s / 0.002))) * S
        ).astype(np.int64)
    )
    tl = np.arange(0, int(duration_s * 1000) + 1, dtype=np.int64) * 1_000_000
    ti = np.array([0, S // 2, 3 * S // 2], dtype=np.int64)
    arrays: dict[str, np.ndarray] = {
        "/knee|position|t": tk,
        "/knee|position|v": knee(tk / S),
        "/load|force_z|t": tl,
        "/load|force_z|v": load(tl / S),
        "/imp|k|t": ti,
        "/imp|k|v": np.array([10.0, 20.0, 30.0]),
        "event|hs": np.array([S // 4, S + S // 4], dtype=np.int64),
    }
    arrays.update(extra or {})
    np.savez(path, **arrays)  # type: ignore[arg-type]
    return path


MAPPING = """
fps = 100
robot_type = "knee_prosthesis"

[features."observation.state"]
knee_angle = { topic = "/knee", field = "position", unit = "rad" }
load_z = { topic = "/load", field = "force_z", unit = "N", scale = -1.0 }

[features.action]
stiffness = { topic = "/imp", field = "k", unit = "N*m/rad", interp = "hold" }

[events]
hs = { topic = "/fsm", field = "hs" }
"""


def mapping_file(tmp_path: Path, text: str = MAPPING) -> Path:
    p = tmp_path / "mapping.toml"
    p.write_text(text, encoding="utf-8")
    return p


def snapshot(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if "tmp" in p.name)


# ---------------------------------------------------------------------- the pipeline
def test_ingest_two_files_values_units_provenance(tmp_path: Path, fake: None) -> None:
    a = make_fake(tmp_path / "session_a.npz", seed=1)
    b = make_fake(tmp_path / "session_b.npz", seed=2, duration_s=1.5)
    out = tmp_path / "ds"
    ds, summary = ingest_with_summary(
        [a, b], mapping=mapping_file(tmp_path), out=out, progress=False
    )
    assert ds.num_episodes == 2 and ds.fps == 100
    assert summary.episodes == 2 and summary.frames == ds.num_frames
    state = ds.features["observation.state"]
    assert state["names"] == ["knee_angle", "load_z"]
    assert state["unit"] == ["rad", "N"]
    assert ds.features["action"]["dtype"] == "float32"
    assert ds.features["events.hs"]["dtype"] == "bool"
    for ep in range(2):
        meta = ds.episode_metadata(ep)
        t0 = meta["start_ns"]
        lo, hi = ds.episode_bounds(ep)
        x = ds.to_numpy("observation.state", episodes=[ep])
        n = hi - lo
        t_s = (t0 + np.arange(n, dtype=np.int64) * S // 100) / S
        np.testing.assert_allclose(x[:, 0], knee(t_s), rtol=0, atol=2e-6)  # float32 storage
        np.testing.assert_allclose(x[:, 1], -load(t_s), rtol=1e-6)
        k = ds.to_numpy("action.stiffness", episodes=[ep])
        assert set(np.unique(k).tolist()) <= {10.0, 20.0, 30.0}
        np.testing.assert_array_equal(
            k.reshape(-1), np.where(t_s < 0.5, 10.0, np.where(t_s < 1.5, 20.0, 30.0))
        )
        assert meta["mass_kg"] == 70.0 and meta["subject"] == "S01"
        assert meta["source"] == str([a, b][ep])
        assert meta["events"]["hs"] == pytest.approx(
            [e / S - t0 / S for e in (S // 4, S + S // 4) if t0 <= e <= meta["span_ns"][1]]
        )
        flags = ds.to_numpy("events.hs", episodes=[ep]).reshape(-1)
        assert int(flags.sum()) == len(meta["events"]["hs"])
    srcs = ds.meta["sources"]
    assert [s["path"] for s in srcs] == [str(a), str(b)]
    assert srcs[0]["sha256"] == hashlib.sha256(a.read_bytes()).hexdigest()
    assert srcs[0]["size_bytes"] == a.stat().st_size and srcs[0]["format"] == "fake"
    assert Mapping.from_dict(ds.meta["mapping"]) == Mapping.load(mapping_file(tmp_path))
    assert ds.info["robot_type"] == "knee_prosthesis"
    assert ds.episodes["tasks"].iloc[0].tolist() == ["session_a"]  # task = first source stem
    assert any("fake warning" in w for w in summary.warnings)
    reasons = [d["reason"] for d in summary.dropped if d["file"] == str(a)]
    assert reasons and reasons[0].startswith("head trimmed: /knee:position starts last")


def test_ingest_returns_dataset_with_summary_and_public_api(tmp_path: Path, fake: None) -> None:
    a = make_fake(tmp_path / "a.npz")
    ds = gaitdata.ingest(  # the public function, as users call it
        [a], mapping=Mapping.load(mapping_file(tmp_path)), out=tmp_path / "o", progress=False
    )
    assert isinstance(ds, Dataset)
    assert ds.summary.episodes == 1  # type: ignore[attr-defined]


def test_validation_runs_on_every_file_before_any_read(tmp_path: Path, fake: None) -> None:
    a = make_fake(tmp_path / "a.npz")
    b = make_fake(tmp_path / "b.npz")
    m = mapping_file(tmp_path, MAPPING.replace('topic = "/load"', 'topic = "/loadcell"'))
    with pytest.raises(MappingError) as exc:
        ingest([a, b], mapping=m, out=tmp_path / "o", progress=False)
    assert READS == []  # nothing decoded
    assert [p.split(":")[0] for p in exc.value.problems] == [str(a), str(b)]
    assert "unknown topic '/loadcell'; the file has: /imp, /knee, /load" in exc.value.problems[0]
    assert not (tmp_path / "o").exists() and leftovers(tmp_path) == []


def test_missing_and_duplicate_sources_reported_together(tmp_path: Path, fake: None) -> None:
    a = make_fake(tmp_path / "a.npz")
    with pytest.raises(SourceError) as exc:
        ingest(
            [a, tmp_path / "nope.npz", a],
            mapping=mapping_file(tmp_path),
            out=tmp_path / "o",
            progress=False,
        )
    assert len(exc.value.problems) == 2
    assert "nope.npz: no such file" in exc.value.problems[0]
    assert "listed twice" in exc.value.problems[1]


def test_failure_mid_way_leaves_no_output(tmp_path: Path, fake: None) -> None:
    a = make_fake(tmp_path / "a.npz")
    b = make_fake(tmp_path / "b.npz", extra={"fail": np.zeros(1)})
    out = tmp_path / "o"
    with pytest.raises(SourceError, match="truncated after 3 of 5 chunks"):
        ingest([a, b], mapping=mapping_file(tmp_path), out=out, progress=False)
    assert [str(a), str(b)] == READS  # the first file was read and written, then it failed
    assert not out.exists() and leftovers(tmp_path) == []


def test_unexpected_reader_exception_becomes_one_line(tmp_path: Path, fake: None) -> None:
    b = make_fake(tmp_path / "b.npz", extra={"crash": np.zeros(1)})
    with pytest.raises(SourceError) as exc:
        ingest([b], mapping=mapping_file(tmp_path), out=tmp_path / "o", progress=False)
    assert exc.value.problems == [
        f"{b}: could not be read (RuntimeError: unexpected end of buffer)"
    ]
    assert not (tmp_path / "o").exists()


def test_append_adds_episodes_and_a_failed_append_changes_nothing(
    tmp_path: Path, fake: None
) -> None:
    m = mapping_file(tmp_path)
    out = tmp_path / "o"
    ingest([make_fake(tmp_path / "a.npz")], mapping=m, out=out, progress=False)
    before = snapshot(out)
    with pytest.raises(ConfigError, match="already exists; pass append=True"):
        ingest([make_fake(tmp_path / "b.npz")], mapping=m, out=out, progress=False)
    bad = make_fake(tmp_path / "c.npz", extra={"fail": np.zeros(1)})
    with pytest.raises(SourceError):
        ingest(
            [make_fake(tmp_path / "b.npz", seed=1), bad], mapping=m, out=out, append=True,
            progress=False,
        )
    assert snapshot(out) == before and leftovers(tmp_path) == []
    ds, summary = ingest_with_summary(
        [tmp_path / "b.npz"], mapping=m, out=out, append=True, progress=False
    )
    assert ds.num_episodes == 2 and summary.appended and summary.total_episodes == 2
    assert [s["path"] for s in ds.meta["sources"]] == [
        str(tmp_path / "a.npz"),
        str(tmp_path / "b.npz"),
    ]
    assert ds.episode_metadata(1)["source"] == str(tmp_path / "b.npz")


def test_append_with_another_mapping_is_refused(tmp_path: Path, fake: None) -> None:
    out = tmp_path / "o"
    ingest([make_fake(tmp_path / "a.npz")], mapping=mapping_file(tmp_path), out=out, progress=False)
    before = snapshot(out)
    other = MAPPING.replace("fps = 100", "fps = 50").replace(
        'load_z = { topic = "/load", field = "force_z", unit = "N", scale = -1.0 }', ""
    )
    with pytest.raises(MappingError) as exc:
        ingest(
            [tmp_path / "a.npz"],
            mapping=mapping_file(tmp_path, other),
            out=out,
            append=True,
            progress=False,
        )
    text = "\n".join(exc.value.problems)
    assert "runs at 100 fps, the mapping at 50" in text
    assert "'observation.state' is float32 [2] in the dataset but float32 [1]" in text
    assert snapshot(out) == before


def test_no_common_span_anywhere_is_an_error_not_an_empty_success(
    tmp_path: Path, fake: None
) -> None:
    a = make_fake(
        tmp_path / "a.npz", extra={"/imp|k|t": np.array([5 * S, 6 * S]), "/imp|k|v": np.ones(2)}
    )
    with pytest.raises(SourceError) as exc:
        ingest([a], mapping=mapping_file(tmp_path), out=tmp_path / "o", progress=False)
    assert "no frames to write" in exc.value.problems[0]
    assert any("no common time span" in p for p in exc.value.problems[1:])
    assert not (tmp_path / "o").exists() and leftovers(tmp_path) == []


def test_process_file_is_pure(tmp_path: Path, fake: None) -> None:
    a = make_fake(tmp_path / "a.npz")
    m = Mapping.load(mapping_file(tmp_path))
    r1, r2 = process_file(a, m), process_file(a, m)
    assert len(r1.episodes) == 1
    for k, v in r1.episodes[0].data.items():
        np.testing.assert_array_equal(v, r2.episodes[0].data[k])


# ---------------------------------------------------------------------- CLI
def test_cli_ingest_summary_and_json(
    tmp_path: Path, fake: None, run_gait: Callable[..., tuple[int, str, str]]
) -> None:
    a = make_fake(tmp_path / "a.npz")
    status, out, err = run_gait(
        "ingest", a, "--mapping", mapping_file(tmp_path), "--out", tmp_path / "o"
    )
    assert status == 0, err
    assert f"wrote {tmp_path / 'o'}: 1 episode(s)" in out
    assert "dropped or trimmed:" in out and "warnings:" in out
    status, out, err = run_gait(
        "ingest",
        a,
        "--mapping",
        mapping_file(tmp_path),
        "--out",
        tmp_path / "o",
        "--append",
        "--allow-duplicate",  # the same file again, on purpose
        "--json",
    )
    assert status == 0, err
    d = json.loads(out)
    assert d["appended"] is True and d["total_episodes"] == 2 and d["episodes"] == 1


def test_cli_ingest_bad_mapping_exit_2_one_line_each(
    tmp_path: Path, fake: None, run_gait: Callable[..., tuple[int, str, str]]
) -> None:
    a = make_fake(tmp_path / "a.npz")
    bad = mapping_file(
        tmp_path,
        MAPPING.replace("fps = 100", "fps = 99.5").replace('interp = "hold"', 'interp = "cubic"'),
    )
    status, out, err = run_gait("ingest", a, "--mapping", bad, "--out", tmp_path / "o")
    assert status == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 2 and all(ln.startswith("gait ingest: error: ") for ln in lines)
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_cli_help_has_example_mapping(run_gait: Callable[..., tuple[int, str, str]]) -> None:
    with pytest.raises(SystemExit) as exc:
        run_gait("ingest", "--help")
    assert exc.value.code == 0


def test_cli_inspect_text_and_json(
    tmp_path: Path, fake: None, run_gait: Callable[..., tuple[int, str, str]]
) -> None:
    a = make_fake(tmp_path / "a.npz")
    status, out, err = run_gait("inspect", a)
    assert status == 0, err
    assert "/knee  fake/Msg" in out and "position  [rad]" in out
    assert "mass_kg: 70.0" in out and "header stamps lag" in out and "hs: 2" in out
    status, out, _ = run_gait("inspect", a, "--json")
    d = json.loads(out)
    assert {s["name"] for s in d["streams"]} == {"/knee", "/load", "/imp"}
    assert d["streams"][0]["duration_s"] == 1.0


def test_cli_inspect_missing_file(
    tmp_path: Path, run_gait: Callable[..., tuple[int, str, str]]
) -> None:
    status, out, err = run_gait("inspect", tmp_path / "nope.mcap")
    assert status == 2 and out == "" and "no such file" in err and "Traceback" not in err


# ---------------------------------------------------------------------- real formats
CSV_MAPPING = """
fps = 50
task = "csv walking"

[features."observation.state"]
dtype = "float64"
angle = { topic = "", field = "angle", unit = "rad" }
torque = { topic = "", field = "torque", unit = "N*m", scale = 2.0, offset = 1.0 }

[features.phase]
fsm = { topic = "", field = "fsm", dtype = "int64" }

[time]
field = "time"
unit = "ms"

[events]
hs = { topic = "", field = "hs", kind = "flag" }
"""


def write_csv(path: Path, offset_ms: int, n: int = 400) -> Path:
    t_ms = offset_ms + np.arange(n) * 3  # 333.3 Hz, resampled to 50 fps
    lines = ["time,angle,torque,fsm,hs"]
    for i, t in enumerate(t_ms):
        lines.append(f"{t},{0.001 * t},{-0.5 * t / 1000},{(i // 100) % 4},{int(i % 100 == 50)}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_csv_sources_through_the_process_pool_equal_serial(tmp_path: Path) -> None:
    files = [write_csv(tmp_path / f"trial_{i}.csv", offset_ms=100 * i) for i in range(3)]
    m = tmp_path / "m.toml"
    m.write_text(CSV_MAPPING, encoding="utf-8")
    serial = ingest(files, mapping=m, out=tmp_path / "serial", progress=False)
    pooled = ingest(files, mapping=m, out=tmp_path / "pooled", workers=2, progress=False)
    assert serial.num_episodes == pooled.num_episodes == 3
    pd_s, pd_p = serial.frames(), pooled.frames()
    assert pd_s.equals(pd_p)
    for ep in range(3):
        meta = serial.episode_metadata(ep)
        t0_s = meta["start_ns"] / S
        x = serial.to_numpy("observation.state", episodes=[ep])
        t = t0_s + np.arange(x.shape[0]) / 50
        np.testing.assert_allclose(x[:, 0], t, atol=1e-12)  # angle = 0.001 * t_ms = t_s
        np.testing.assert_allclose(x[:, 1], 2.0 * (-0.5 * t) + 1.0, atol=1e-12)
        fsm = serial.to_numpy("phase", episodes=[ep]).reshape(-1)
        assert fsm.dtype == np.int64
        i_hold = np.floor((t - t0_s) * 1000 / 3 + 1e-9).astype(int)  # last sample at or before
        np.testing.assert_array_equal(fsm, (i_hold // 100) % 4)
        # heel strikes logged at samples 50, 150, 250, 350 -> t = offset + 3 * i ms
        want = [(100 * ep + 3 * i) / 1000 - t0_s for i in (50, 150, 250, 350)]
        assert meta["events"]["hs"] == pytest.approx(want, abs=1e-9)
        flags = serial.to_numpy("events.hs", episodes=[ep]).reshape(-1)
        # nearest frame (20 ms apart), a tie going to the earlier frame: 150 ms -> frame 7
        ev_ms = [100 * ep + 3 * i - round(meta["start_ns"] / 1e6) for i in (50, 150, 250, 350)]
        assert np.flatnonzero(flags).tolist() == [(e - 10 + 19) // 20 for e in ev_ms]


def _write_ros2_bag(path: Path, storage: str) -> dict[str, Any]:
    """A ROS 2 bag with analytic signals: JointState 500 Hz (header stamps 1 ms behind log
    time), WrenchStamped 1 kHz, Float64MultiArray impedance steps."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Wrench = ts.types["geometry_msgs/msg/WrenchStamped"]
    WrenchT = ts.types["geometry_msgs/msg/Wrench"]
    Vector3 = ts.types["geometry_msgs/msg/Vector3"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    F64A = ts.types["std_msgs/msg/Float64MultiArray"]
    Layout = ts.types["std_msgs/msg/MultiArrayLayout"]
    base = 1_700_000_000 * S

    def header(t: int) -> Any:
        return Header(stamp=Time(sec=t // S, nanosec=t % S), frame_id="knee")

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=8, storage_plugin=plugin) as w:
        cj = w.add_connection("/knee/joint_states", JointState.__msgtype__, typestore=ts)
        cw = w.add_connection("/load_cell", Wrench.__msgtype__, typestore=ts)
        ci = w.add_connection("/impedance", F64A.__msgtype__, typestore=ts)
        for i in range(1000):  # 2 s at 500 Hz
            t = base + i * 2_000_000
            msg = JointState(
                header=header(t),
                name=["hip", "knee"],
                position=np.array([0.1, np.sin(t / S - base / S)]),
                velocity=np.array([0.0, 0.0]),
                effort=np.array([]),
            )
            w.write(cj, t + 1_000_000, ts.serialize_cdr(msg, JointState.__msgtype__))
        for i in range(2001):
            t = base + i * 1_000_000
            msg = Wrench(
                header=header(t),
                wrench=WrenchT(
                    force=Vector3(x=0.0, y=0.0, z=800.0 - 100.0 * (t - base) / S),
                    torque=Vector3(x=0.0, y=0.0, z=0.0),
                ),
            )
            w.write(cw, t + 1_000_000, ts.serialize_cdr(msg, Wrench.__msgtype__))
        cf = w.add_connection("/fsm/heel_strike", "std_msgs/msg/Bool", typestore=ts)
        for i in range(200):  # a logged flag at 100 Hz (log time), true for 3 samples per stride
            msg = ts.types["std_msgs/msg/Bool"](data=bool(i % 50 in (10, 11, 12)))
            w.write(cf, base + i * 10_000_000, ts.serialize_cdr(msg, "std_msgs/msg/Bool"))
        for k, t in enumerate([base, base + S]):
            msg = F64A(layout=Layout(dim=[], data_offset=0), data=np.array([5.0 * (k + 1), 0.0]))
            w.write(ci, t, ts.serialize_cdr(msg, F64A.__msgtype__))
    return {"base": base}


ROS_MAPPING = """
fps = 100
clock = "header"

[features."observation.state"]
dtype = "float64"
knee_angle = { topic = "/knee/joint_states", field = "position", key = "knee", unit = "rad" }
load_z = { topic = "/load_cell", field = "wrench.force.z", unit = "N", scale = -1.0 }

[features.action]
stiffness = { topic = "/impedance", field = "data[0]", interp = "hold" }

[events]
heel_strike = { topic = "/fsm/heel_strike", field = "data", kind = "flag" }
"""


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_ros2_bag_end_to_end_values_at_frame_times(tmp_path: Path, storage: str) -> None:
    bag = tmp_path / f"session_{storage}"
    info = _write_ros2_bag(bag, storage)
    m = tmp_path / "m.toml"
    m.write_text(ROS_MAPPING, encoding="utf-8")
    ds, summary = ingest_with_summary([bag], mapping=m, out=tmp_path / "ds", progress=False)
    assert ds.num_episodes == 1
    meta = ds.episode_metadata(0)
    t0 = meta["start_ns"]
    assert t0 == info["base"]  # header clock: knee and load (header) and impedance (log) start
    x = ds.to_numpy("observation.state")
    n = x.shape[0]
    t_rel = np.arange(n) / 100
    assert n == 200  # 0 .. 1.998 s (last knee sample) on the 100 fps grid
    # linear interpolation of a sine between 2 ms samples: error <= h^2/8 * max|f''| = 5e-7
    np.testing.assert_allclose(x[:, 0], np.sin(t_rel), atol=6e-7)
    np.testing.assert_allclose(x[:, 1], -(800.0 - 100.0 * t_rel), atol=1e-9)
    k = ds.to_numpy("action.stiffness").reshape(-1)
    np.testing.assert_array_equal(k, np.where(t_rel < 1.0, 5.0, 10.0))
    # the Bool flag's rising edges (log time) became events, found by the ingest layer
    assert meta["events"]["heel_strike"] == pytest.approx([0.1, 0.6, 1.1, 1.6], abs=1e-12)
    flags = ds.to_numpy("events.heel_strike").reshape(-1)
    assert np.flatnonzero(flags).tolist() == [10, 60, 110, 160]
    assert ds.meta["sources"][0]["path"] == str(bag)
    assert summary.frames == 200


def test_real_segbot_jointstate_bag(tmp_path: Path, bags_dir: Path) -> None:
    """The real 8-joint JointState bag holds one message per topic: two held states -> 1 frame."""
    bag = bags_dir / "segbot_arm__grab_2015.bag"
    joints = [f"mico_joint_{i}" for i in range(1, 7)] + [
        "mico_joint_finger_1",
        "mico_joint_finger_2",
    ]
    dims = "\n".join(
        f'{j} = {{ topic = "joint_states", field = "position", key = "{j}", unit = "rad", '
        'interp = "hold" }'
        for j in joints
    )
    m = tmp_path / "m.toml"
    m.write_text(
        f"""
fps = 10
clock = "log"
[features."observation.state"]
{dims}
[features."observation.tool"]
z = {{ topic = "tool_position", field = "pose.position.z", unit = "m", interp = "hold" }}
""",
        encoding="utf-8",
    )
    rec = gaitdata.read_recording(
        bag, fields=[FieldRef("joint_states", "position", j) for j in joints]
    )
    ds = ingest([bag], mapping=m, out=tmp_path / "ds", progress=False)
    assert ds.num_episodes == 1 and ds.num_frames == 1
    got = ds.to_numpy("observation.state")[0]
    want = [rec.series[FieldRef("joint_states", "position", j)].values[0] for j in joints]
    np.testing.assert_array_equal(got, np.asarray(want, dtype=np.float32))
    assert ds.to_numpy("observation.tool.z")[0] == pytest.approx(-0.03937424, abs=1e-7)
    assert ds.meta["sources"][0]["sha256"] == hashlib.sha256(bag.read_bytes()).hexdigest()


def test_real_damaged_bag_fails_cleanly(
    tmp_path: Path, bags_dir: Path, run_gait: Callable[..., tuple[int, str, str]]
) -> None:
    m = tmp_path / "m.toml"
    m.write_text(
        'fps = 10\n[features.x]\na = { topic = "joint_states", field = "position[0]" }\n',
        encoding="utf-8",
    )
    for name in ("segbot_arm__grab.bag", "rosbagjs__empty-file.bag"):
        status, out, err = run_gait(
            "ingest", bags_dir / name, "--mapping", m, "--out", tmp_path / "ds"
        )
        assert status == 2, (name, out, err)
        lines = err.strip().splitlines()
        assert lines and all(ln.startswith("gait ingest: error: ") and name in ln for ln in lines)
        assert "Traceback" not in err
        assert not (tmp_path / "ds").exists() and leftovers(tmp_path) == []


def test_cli_inspect_real_bag_lists_topics_fields_and_keys(
    bags_dir: Path, run_gait: Callable[..., tuple[int, str, str]]
) -> None:
    status, out, err = run_gait("inspect", bags_dir / "segbot_arm__grab_2015.bag", "--json")
    assert status == 0, err
    d = json.loads(out)
    by = {s["name"]: s for s in d["streams"]}
    assert by["joint_states"]["type"] == "sensor_msgs/msg/JointState"
    assert by["joint_states"]["count"] == 1
    assert "pose.position.z" in by["tool_position"]["fields"]
    assert any("mico_joint_1" in n for n in by["joint_states"]["notes"])
    status, text, _ = run_gait("inspect", bags_dir / "segbot_arm__grab_2015.bag")
    assert status == 0 and "joint_states  sensor_msgs/msg/JointState  1 sample(s)" in text


BAG_MAPPING = """
fps = 100
clock = "log"
[features."observation.state"]
dtype = "float64"
knee = { topic = "/knee/joint_states", field = "position", key = "knee", unit = "rad" }
ankle_vel = { topic = "/knee/joint_states", field = "velocity[1]", unit = "rad/s" }
load_z = { topic = "/load_cell", field = "wrench.force.z", unit = "N" }
[features.action]
dtype = "float64"
k = { topic = "/impedance", field = "data[0]", interp = "hold" }
"""


def test_same_messages_from_ros1_sqlite3_mcap_give_identical_datasets(tmp_path: Path) -> None:
    from bagfactory import T0_NS, signal, write_bag

    m = tmp_path / "m.toml"
    m.write_text(BAG_MAPPING, encoding="utf-8")
    frames = {}
    for fmt in ("ros1", "sqlite3", "mcap"):
        bag = write_bag(tmp_path / ("s.bag" if fmt == "ros1" else f"s_{fmt}"), fmt, duration_s=1.0)
        ds = ingest([bag], mapping=m, out=tmp_path / f"ds_{fmt}", progress=False)
        frames[fmt] = ds.frames()
        if fmt == "ros1":
            t0 = ds.episode_metadata(0)["start_ns"]
            x = ds.to_numpy("observation.state")
            t_s = (t0 - T0_NS + np.arange(x.shape[0]) * S // 100) / S
            # linear interpolation of 0.6 sin(w t) between 2 ms samples: error <= 0.6 w^2 h^2 / 8
            np.testing.assert_allclose(x[:, 0], signal("joint", "position[0]", t_s), atol=1e-5)
            np.testing.assert_allclose(x[:, 1], signal("joint", "velocity[1]", t_s), atol=1e-4)
            np.testing.assert_allclose(x[:, 2], signal("wrench", "wrench.force.z", t_s), atol=3e-3)
    assert frames["ros1"].equals(frames["sqlite3"])
    assert frames["ros1"].equals(frames["mcap"])


def test_worker_errors_keep_one_line_per_problem_and_write_nothing(tmp_path: Path) -> None:
    files = [write_csv(tmp_path / f"t{i}.csv", offset_ms=0, n=50) for i in range(2)]
    m = tmp_path / "m.toml"
    m.write_text(
        CSV_MAPPING.replace('field = "angle"', 'field = "angel"').replace(
            'field = "torque"', 'field = "torq"'
        ),
        encoding="utf-8",
    )
    with pytest.raises(MappingError) as exc:
        ingest(files, mapping=m, out=tmp_path / "o", workers=2, progress=False)
    probs = exc.value.problems
    assert len(probs) == 2 and all("\n" not in p for p in probs)
    assert "'angel'" in probs[0] and "'torq'" in probs[1]
    assert not (tmp_path / "o").exists() and leftovers(tmp_path) == []


def test_summary_lines_are_capped_but_json_keeps_everything() -> None:
    from gaitdata.pipeline import IngestSummary

    s = IngestSummary(out="o", appended=False)
    s.dropped = [
        {"file": "f", "start_ns": 0, "end_ns": 1, "duration_s": 1e-9, "reason": f"gap {i}"}
        for i in range(25)
    ]
    s.warnings = [f"w{i}" for i in range(3)]
    lines = s.lines()
    assert "  ... and 5 more (all in --json)" in lines
    assert sum(ln.startswith("  f: ") for ln in lines) == 20
    assert len(s.to_dict()["dropped"]) == 25 and s.to_dict()["warnings"] == ["w0", "w1", "w2"]


@pytest.mark.slow
def test_ingested_dataset_loads_in_the_real_lerobot(tmp_path: Path) -> None:
    """Two ROS 2 bags (events, held int/float actions) ingested, then appended: lerobot 0.4.4
    loads the result with zero mismatches (tests/compat/lerobot_compat.py, cached env)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "lerobot_compat", Path(__file__).resolve().parents[1] / "compat" / "lerobot_compat.py"
    )
    assert spec is not None and spec.loader is not None
    compat = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compat)

    m = tmp_path / "m.toml"
    m.write_text(
        ROS_MAPPING + '\n[features."observation.fsm"]\n'
        'phase = { topic = "/fsm/heel_strike", field = "data", dtype = "int64" }\n',
        encoding="utf-8",
    )
    bags = [tmp_path / "a_mcap", tmp_path / "b_sqlite3", tmp_path / "c_mcap"]
    for bag in bags:
        _write_ros2_bag(bag, bag.name.split("_")[1])
    out = tmp_path / "ingested"
    ingest(bags[:2], mapping=m, out=out, progress=False)
    ds = ingest(bags[2:], mapping=m, out=out, append=True, progress=False)
    assert ds.num_episodes == 3
    assert ds.features["observation.fsm"]["dtype"] == "int64"
    assert compat.check_with_real_lerobot([out]) == []
