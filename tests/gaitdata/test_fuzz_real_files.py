"""Fuzzing harness: damaged real-format recordings and structurally mutated mappings through
``gait ingest``.

Inputs: a ROS 1 bag, a ROS 2 MCAP bag and a ROS 2 sqlite3 bag folder (its ``.db3`` and its
``metadata.yaml`` damaged separately), all written with rosbags; a MATLAB v5 file (scipy); a C3D
trial (ezc3d); a CSV table. Damage: truncation, bit flips, spliced junk. Mappings: parsed, then a
key deleted or renamed, a value replaced by one of another type or another value, a table
dropped — and re-serialised (plus the old text splices).

Every run must end in exit 0 or 2 — never a traceback; a reader exception that is not a
``GaitDataError`` fails the fuzzer by its own type (``GAITDATA_RAISE_READER_CRASHES=1`` lets it
through the pipeline's one-line wrapper) — and never leave a half-written output: after exit 2
the output folder is empty (no dataset, no staging folder); after exit 0 the dataset validates
and its values are compared with an independent read: exact analytic values for an intact
recording under a mutated mapping (every feature whose entry survived), and for a damaged
recording every frame inside the envelope of the values rosbags / Python's csv module read from
the same damaged file (a decoder that garbles numbers lands outside it). The MAT / C3D
inputs go through the real ingest path only: ``gait ingest`` reads them in a forked child
(``gaitdata.sources._lab_isolate``), so a crash of scipy's MAT v5 reader or of ezc3d on a damaged
file is a ``SourceError`` and exit 2 like any other refusal; such an input is still kept as
``$TMPDIR/gaitdata-fuzz-crash-<sha>.<ext>`` (a finding about the C extension, for the record).
Exit 2 must come from a ``GaitDataError`` raised by the command (its type is recorded).

Deterministic (``derandomize``) and small in CI (≤ 30 s); ``make fuzz`` runs many more examples
with new inputs each run (``GAITDATA_FUZZ_EXAMPLES``, ``GAITDATA_FUZZ_RANDOM=1``).
"""

from __future__ import annotations

import collections
import contextlib
import copy
import csv
import hashlib
import io
import math
import os
import tempfile
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import pytest
import scipy.io
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from realfiles import std, std1, write_ros1, write_ros2_mcap

import gaitdata.commands.ingest as ingest_command
from gaitdata.cli import main
from gaitdata.errors import GaitDataError
from gaitdata.lerobot import Dataset
from gaitdata.pipeline.files import RAISE_READER_CRASHES
from gaitdata.sources._lab_isolate import read_isolated

T0 = 1_700_000_000_000_000_000
EXAMPLES = int(os.environ.get("GAITDATA_FUZZ_EXAMPLES", "6"))
RANDOM = os.environ.get("GAITDATA_FUZZ_RANDOM", "") == "1"  # explore new inputs each run
# ``make fuzz`` caps this process's heap (MB): a damaged length field that makes a reader allocate
# gigabytes fails that example with a MemoryError instead of the kernel's OOM killer ending the
# run (``make fuzz`` was killed at 12.5 GB once) and crowding the machine
MEMORY_MB = int(os.environ.get("GAITDATA_FUZZ_MEMORY_MB", "0"))
if MEMORY_MB > 0:
    import resource

    _soft, _hard = resource.getrlimit(resource.RLIMIT_DATA)
    resource.setrlimit(resource.RLIMIT_DATA, (MEMORY_MB * 1024 * 1024, _hard))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=not RANDOM,
                suppress_health_check=[HealthCheck.too_slow])

ROS_MAPPING = """fps = 100
[features."observation.state"]
knee_angle = { topic = "/knee", field = "position", key = "knee", unit = "rad" }
load = { topic = "/load", field = "data", unit = "N" }
[events]
hs = { topic = "/hs", field = "data", kind = "flag" }
"""
MAT_MAPPING = """fps = 100
[time]
topic = "Log"
field = "t"
[features."observation.state"]
knee_angle = { topic = "Log", field = "knee", unit = "rad" }
k = { topic = "Log", field = "K[1]" }
[events]
hs = { topic = "Log", field = "HS", kind = "flag" }
"""
C3D_MAPPING = """fps = 100
[features."observation.state"]
knee_angle = { topic = "points", field = "RKneeAngles[0]", scale = 0.0174533, unit = "rad" }
fz = { topic = "analogs", field = "Fz1", unit = "N" }
"""


def _ros_topics(ts: object, ros1: bool) -> dict:  # type: ignore[type-arg]
    T = ts.types  # type: ignore[attr-defined]
    f64, b = T["std_msgs/msg/Float64"], T["std_msgs/msg/Bool"]
    js = []
    for i in range(150):
        t = T0 + i * 10_000_000
        stamp = T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
        hdr = (T["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="") if ros1
               else T["std_msgs/msg/Header"](stamp=stamp, frame_id=""))
        js.append((t, T["sensor_msgs/msg/JointState"](
            header=hdr, name=["hip", "knee"], position=np.array([0.1, 0.5 * np.sin(i / 20)]),
            velocity=np.zeros(2), effort=np.zeros(2))))
    return {
        "/knee": ("sensor_msgs/msg/JointState", js),
        "/load": ("std_msgs/msg/Float64", [(T0 + i * 5_000_000, f64(data=float(i)))
                                           for i in range(300)]),
        "/hs": ("std_msgs/msg/Bool", [(T0 + i * 10_000_000, b(data=i % 50 == 0))
                                      for i in range(150)]),
    }


CSV_MAPPING = """fps = 100
[time]
topic = ""
field = "t"
[features."observation.state"]
knee_angle = { topic = "", field = "knee", unit = "rad" }
load = { topic = "", field = "load", unit = "N" }
"""


def _write_ros2_sqlite(path: Path, topics: dict) -> Path:  # type: ignore[type-arg]
    from rosbags.rosbag2 import StoragePlugin, Writer

    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = {n: w.add_connection(n, t, typestore=std) for n, (t, _) in topics.items()}
        rows = sorted(((t, n, m) for n, (_, ms) in topics.items() for t, m in ms),
                      key=lambda r: r[0])
        for t, n, m in rows:
            w.write(conns[n], t, std.serialize_cdr(m, topics[n][0]))
    return path


# name -> (files {relative path: bytes}, the path given to ingest, mapping, how to read it back)
Original = tuple[dict[str, bytes], str, str, str]


@pytest.fixture(scope="module")
def originals(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Original]:
    import ezc3d

    d = tmp_path_factory.mktemp("fuzz-src")
    bag1 = write_ros1(d / "a.bag", _ros_topics(std1, True), chunk_threshold=2048)
    mcap = next(write_ros2_mcap(d / "b", _ros_topics(std, False)).glob("*.mcap"))
    sq = _write_ros2_sqlite(d / "s", _ros_topics(std, False))
    t = np.arange(300) / 100.0
    scipy.io.savemat(d / "c.mat", {"Log": {
        "t": t.reshape(-1, 1), "knee": np.sin(t).reshape(-1, 1), "K": np.ones((300, 3)),
        "HS": (np.arange(300) % 100 == 0).reshape(-1, 1), "dt": 0.01}})
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = np.array([100.0])
    c["parameters"]["POINT"]["LABELS"]["value"] = ("RKneeAngles", "LKneeAngles")
    pts = np.zeros((4, 2, 80))
    pts[0, 0, :] = 30 * np.sin(np.arange(80) / 10)
    pts[3] = 1.0
    c["data"]["points"] = pts
    c["parameters"]["ANALOG"]["RATE"]["value"] = np.array([1000.0])
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fz1",)
    c["data"]["analogs"] = np.linspace(0, 700, 800).reshape(1, 1, 800)
    c.write(str(d / "d.c3d"))
    rows = "".join(f"{i / 100:.2f},{0.5 * math.sin(i / 20)!r},{2.0 * i!r}\n" for i in range(300))
    return {
        "ros1": ({"rec.bag": bag1.read_bytes()}, "rec.bag", ROS_MAPPING, "ros"),
        "mcap": ({"rec.mcap": mcap.read_bytes()}, "rec.mcap", ROS_MAPPING, "ros"),
        "sqlite3": ({f"bag/{p.name}": p.read_bytes() for p in sq.iterdir()}, "bag", ROS_MAPPING,
                    "sqlite"),
        "mat": ({"rec.mat": (d / "c.mat").read_bytes()}, "rec.mat", MAT_MAPPING, "mat"),
        "c3d": ({"rec.c3d": (d / "d.c3d").read_bytes()}, "rec.c3d", C3D_MAPPING, "c3d"),
        "csv": ({"rec.csv": f"t,knee,load\n{rows}".encode()}, "rec.csv", CSV_MAPPING, "csv"),
    }


# ------------------------------------------------------------------ independent reads


def _read_ros(path: Path) -> dict[str, np.ndarray] | None:
    """/knee position of joint "knee" and /load data as rosbags reads them (None: it cannot)."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, float]]] = {"knee_angle": [], "load": []}
    try:
        with AnyReader([path], default_typestore=std) as r:
            for conn, t, raw in r.messages():
                msg = r.deserialize(raw, conn.msgtype)
                if conn.topic == "/knee":
                    out["knee_angle"].append((t, float(msg.position[list(msg.name).index("knee")])))
                elif conn.topic == "/load":
                    out["load"].append((t, float(msg.data)))
    except Exception:  # the reference reader gave up on the damage: nothing to compare with
        return None
    return {k: np.array([v for _, v in sorted(rows)]) for k, rows in out.items()}


def _read_sqlite(path: Path) -> dict[str, np.ndarray] | None:
    """The same fields from the bag's ``.db3`` by Python's sqlite3 (a table scan: ``NOT INDEXED``)
    and rosbags' CDR deserializer. Not rosbags' reader: it orders by the timestamp index, and a
    damaged index hides rows that are in the table (``make fuzz`` 2026-12-24: "row 377 missing
    from index timestamp_idx": rosbags read 149 /knee messages, gaitdata's page reader all 150)."""
    import sqlite3

    out: dict[str, list[tuple[int, float]]] = {"knee_angle": [], "load": []}
    try:
        con = sqlite3.connect(f"file:{next(path.glob('*.db3'))}?mode=ro", uri=True)
        try:
            topics = {i: (n, t) for i, n, t in con.execute("SELECT id, name, type FROM topics")}
            for tid, t, raw in con.execute(
                    "SELECT topic_id, timestamp, data FROM messages NOT INDEXED"):
                name, msgtype = topics[tid]
                if name == "/knee":
                    msg = std.deserialize_cdr(raw, msgtype)
                    out["knee_angle"].append((t, float(msg.position[list(msg.name).index("knee")])))
                elif name == "/load":
                    out["load"].append((t, float(std.deserialize_cdr(raw, msgtype).data)))
        finally:
            con.close()
    except Exception:  # the reference read gives up on the damage: nothing to compare with
        return None
    return {k: np.array([v for _, v in sorted(rows)]) for k, rows in out.items()}


def _read_csv(path: Path) -> dict[str, np.ndarray] | None:
    """The rows of the damaged CSV whose three cells are finite numbers, by Python's csv."""
    rows = []
    try:
        with path.open(newline="", encoding="utf-8", errors="replace") as fh:
            for rec in csv.reader(fh):
                try:
                    vals = [float(x) for x in rec]
                except ValueError:
                    continue
                if len(vals) == 3 and all(math.isfinite(v) for v in vals):
                    rows.append(vals)
    except csv.Error:
        return None
    if not rows:
        return None
    arr = np.array(sorted(rows))
    return {"knee_angle": arr[:, 1], "load": arr[:, 2]}


def _read_mat(path: Path) -> dict[str, np.ndarray] | None:
    """Log.knee as scipy reads it (its other options); in a child: scipy may crash on damage."""
    try:
        knee = read_isolated(
            lambda: np.asarray(scipy.io.loadmat(path, simplify_cells=True)["Log"]["knee"],
                               dtype=np.float64).ravel(),
            path, reader="the reference read", expected="a MAT file", advice="none")
        return {"knee_angle": knee}
    except Exception:  # scipy cannot read the damage (or crashed): nothing to compare with
        return None


READERS: dict[str, Callable[[Path], dict[str, np.ndarray] | None]] = {
    "ros": _read_ros, "sqlite": _read_sqlite, "csv": _read_csv, "mat": _read_mat}


def _inside_envelope(values: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per value: between two time-consecutive reference values (or equal to one), to float32."""
    if ref.size == 1:
        lo = hi = ref
    else:
        lo, hi = np.minimum(ref[:-1], ref[1:]), np.maximum(ref[:-1], ref[1:])
    out = np.empty(values.size, dtype=bool)
    step = max(1, 2**22 // max(lo.size, 1))  # in blocks: a damaged time base can make 1.9M
    for a in range(0, values.size, step):    # frames (make fuzz 2026-12-24: 4.2 GB at once)
        v = values[a:a + step, None]
        tol = 1e-6 * np.maximum(1.0, np.abs(v))
        out[a:a + step] = ((v >= lo - tol) & (v <= hi + tol)).any(axis=1)
    return out


def _dims(ds: Dataset) -> dict[str, np.ndarray]:
    """Every scalar column of the dataset by its dimension name."""
    out = {}
    for feat in ds.features:
        names = ds.dim_names(feat)
        if not names:
            continue
        arr = ds.to_numpy(feat).reshape(ds.num_frames, -1)
        for j, n in enumerate(names):
            out[n] = arr[:, j].astype(np.float64)
    return out


# ------------------------------------------------------------------ one run


# ``make fuzz`` (GAITDATA_FUZZ_RANDOM=1) prints, at the end, each input's examples by outcome
TALLY: collections.Counter[tuple[str, str]] = collections.Counter()


@pytest.fixture(scope="module", autouse=True)
def _print_tally(request: pytest.FixtureRequest) -> Iterator[None]:
    yield
    term = request.config.pluginmanager.get_plugin("terminalreporter")
    capman = request.config.pluginmanager.get_plugin("capturemanager")
    if RANDOM and TALLY and term is not None and capman is not None:
        with capman.global_and_fixture_disabled():
            term.write_line("")
            term.write_line("fuzz examples by input and outcome (ingest runs, incl. shrinking):")
            for (k, o), n in sorted(TALLY.items()):
                term.write_line(f"  {k}: {o}: {n}")


def _outcome(status: int, text: str) -> str:
    if status == 0:
        return "exit 0"
    for key, name in (("crashed (killed by signal", "exit 2 (C reader crashed)"),
                      ("ran out of memory", "exit 2 (reader out of memory)"),
                      ("did not finish within", "exit 2 (reader timed out)")):
        if key in text:
            return name
    return "exit 2"


def _keep_crashing_input(src: Path, text: str) -> None:
    """An input a C-extension reader crashed on (now one error line): keep it for the record."""
    if "crashed (killed by signal" not in text and "ran out of memory" not in text:
        return
    data = src.read_bytes()
    keep = Path(tempfile.gettempdir()) / (
        f"gaitdata-fuzz-crash-{hashlib.sha256(data).hexdigest()[:12]}{src.suffix}")
    keep.write_bytes(data)


def _ingest(files: dict[str, bytes], entry: str, mapping: str, salvage: bool,
            check: Callable[[Dataset, Path], None] | None = None, label: str = "") -> int:
    """One ``gait ingest`` run; asserts exit 0/2, one-line errors, nothing half-written, and
    (exit 0) ``check(dataset, source path)``. A non-GaitDataError from a reader escapes here."""
    with tempfile.TemporaryDirectory(prefix="gaitdata-fuzz-") as tmp:
        root = Path(tmp)
        for rel, data in files.items():
            (root / rel).parent.mkdir(parents=True, exist_ok=True)
            (root / rel).write_bytes(data)
        src = root / entry
        m = root / "m.toml"
        m.write_text(mapping, encoding="utf-8")
        (root / "out").mkdir()
        out = root / "out" / "ds"
        args = ["ingest", str(src), "--mapping", str(m), "--out", str(out), "--no-progress"]
        if salvage:
            args.append("--salvage")
        err = io.StringIO()
        raised: list[type[BaseException]] = []
        command_run = ingest_command.run

        def run(ns: Any) -> int:  # the ingest command, recording what it raises
            try:
                return int(command_run(ns))
            except BaseException as e:
                raised.append(type(e))
                raise

        with (contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()),
              mock.patch.dict(os.environ, {RAISE_READER_CRASHES: "1"}),
              mock.patch.object(ingest_command, "run", run)):
            status = main(args)  # an exception other than exit 0/2 escapes here: a failure
        text = err.getvalue()
        TALLY[(label or entry, _outcome(status, text))] += 1
        assert status in (0, 2), text
        assert "Traceback" not in text
        if status == 2:
            assert len(raised) == 1 and issubclass(raised[0], GaitDataError), (raised, text)
            assert list((root / "out").iterdir()) == [], "exit 2 left output behind"
            assert text.strip() and all(line.startswith("gait ingest: error: ")
                                        for line in text.strip().splitlines())
            _keep_crashing_input(src, text)
        else:
            assert [p.name for p in (root / "out").iterdir()] == ["ds"]  # no staging litter
            ds = Dataset.open(out)  # validates every LeRobot rule; raises on a half-written one
            if check is not None:
                check(ds, src)
        return status


def _envelope_check(reader: str, intact: dict[str, np.ndarray] | None = None,
                    ) -> Callable[[Dataset, Path], None]:
    """After exit 0: every frame inside the envelope of the reference read of the damaged file;
    where that read got fewer samples than from the intact file (rosbags' MCAP reader stops at a
    damaged chunk: 17 of 150 /knee messages, make fuzz 2026-12-24, while gaitdata read all 150
    with their exact values), inside the envelope of the intact file's samples instead."""
    def check(ds: Dataset, src: Path) -> None:
        ref = READERS[reader](src)
        if ref is None:
            return
        got = _dims(ds)
        for name, r in ref.items():
            if name not in got or r.size == 0:
                continue
            ok = _inside_envelope(got[name], r)
            full = intact.get(name) if intact is not None else None
            if full is not None and r.size < full.size:  # the reference read stopped early
                ok |= _inside_envelope(got[name], full)
            assert ok.all(), (f"{name}: {int((~ok).sum())} frame(s) outside what the reference "
                              f"reader read, e.g. {got[name][~ok][:3]}")
    return check


_mutation = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0), st.just(b"")),
    st.tuples(st.just("flip"), st.floats(0.0, 1.0), st.binary(min_size=1, max_size=8)),
    st.tuples(st.just("splice"), st.floats(0.0, 1.0), st.binary(min_size=1, max_size=64)),
)


def _mutate(data: bytes, how: tuple[str, float, bytes]) -> bytes:
    kind, at_frac, junk = how
    at = int(at_frac * (len(data) - 1))
    if kind == "truncate":
        return data[:at]
    if kind == "flip":
        b = bytearray(data)
        for j, x in enumerate(junk):
            b[(at + j * 97) % len(b)] ^= x or 0xFF
        return bytes(b)
    return data[:at] + junk + data[at + len(junk):]


TARGETS = {  # which file of each input the damage hits
    "ros1": ["rec.bag"], "mcap": ["rec.mcap"], "sqlite3": ["bag/s.db3", "bag/metadata.yaml"],
    "mat": ["rec.mat"], "c3d": ["rec.c3d"], "csv": ["rec.csv"],
}


@pytest.mark.parametrize("kind", list(TARGETS))
def test_mutated_recordings_exit_0_or_2(originals, kind: str) -> None:  # type: ignore[no-untyped-def]
    files, entry, mapping, reader = originals[kind]
    assert set(TARGETS[kind]) <= set(files), sorted(files)
    check = _envelope_check(reader) if reader in READERS else None
    assert _ingest(files, entry, mapping, salvage=False, check=check) == 0  # the intact file
    if reader in READERS:
        with tempfile.TemporaryDirectory(prefix="gaitdata-fuzz-") as tmp:
            for rel, data in files.items():
                (Path(tmp) / rel).parent.mkdir(parents=True, exist_ok=True)
                (Path(tmp) / rel).write_bytes(data)
            check = _envelope_check(reader, READERS[reader](Path(tmp) / entry))

    @FUZZ
    @given(how=_mutation, salvage=st.booleans(), target=st.sampled_from(TARGETS[kind]))
    def run(how: tuple[str, float, bytes], salvage: bool, target: str) -> None:
        damaged = dict(files)
        damaged[target] = _mutate(files[target], how)
        _ingest(damaged, entry, mapping, salvage, check)

    run()


# ------------------------------------------------------------------ mappings: structure


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return "inf" if v == math.inf else "-inf" if v == -math.inf else repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def _toml_key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else _toml_value(k)


def dump_toml(doc: dict[str, Any]) -> str:
    """A mapping's shape back to TOML: top-level values, then tables whose values are scalars or
    inline tables, and their sub-tables."""
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in doc.items()
             if not isinstance(v, dict)]
    for k, v in doc.items():
        if not isinstance(v, dict):
            continue
        subs = {kk: vv for kk, vv in v.items() if isinstance(vv, dict)
                and any(isinstance(x, dict) for x in vv.values())}
        lines.append(f"[{_toml_key(k)}]")
        lines += [f"{_toml_key(kk)} = {_toml_value(vv)}" for kk, vv in v.items() if kk not in subs]
        for kk, vv in subs.items():
            lines.append(f"[{_toml_key(k)}.{_toml_key(kk)}]")
            lines += [f"{_toml_key(a)} = {_toml_value(b)}" for a, b in vv.items()]
    return "\n".join(lines) + "\n"


def _paths(doc: Any, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    return out


_OTHER_VALUES: list[Any] = [
    0, -1, 1, 100, 1.5, -0.0, math.nan, math.inf, "", "x", "/knee", "knee", "rad", "deg",
    "position", "data", "flag", True, False, [], [1, 2], ["a"], {}, {"topic": "/knee"},
    {"topic": "/load", "field": "data"}, {"topic": "", "field": "knee"}]
_OTHER_KEYS = ["fps", "topic", "field", "key", "unit", "scale", "offset", "interp", "dtype",
               "kind", "time", "events", "features", "nosuch", "observation.state", ""]

_edit = st.tuples(st.sampled_from(["delete", "rename", "retype"]), st.integers(0, 10_000),
                  st.sampled_from(_OTHER_KEYS), st.integers(0, len(_OTHER_VALUES) - 1))


def _apply_edit(doc: dict[str, Any], edit: tuple[str, int, str, int]) -> tuple[str, ...]:
    """One structural edit at a path chosen by index; returns the path touched."""
    op, pick, new_key, value_i = edit
    paths = _paths(doc)
    if not paths:
        return ()
    path = paths[pick % len(paths)]
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    key = path[-1]
    if op == "delete":
        del parent[key]
    elif op == "rename":
        parent[new_key if new_key != key else key + "x"] = parent.pop(key)
    else:
        parent[key] = copy.deepcopy(_OTHER_VALUES[value_i])  # shared, it could nest in itself
    return path


def _truth(n: int) -> dict[str, np.ndarray]:
    """The analytic values of the intact CSV / MCAP on the 100 Hz grid from the first sample."""
    i = np.arange(n, dtype=np.float64)
    return {"knee_angle": 0.5 * np.sin(i / 20), "load": 2.0 * i}


@FUZZ
@given(kind=st.sampled_from(["csv", "mcap"]), edits=st.lists(_edit, min_size=1, max_size=3))
def test_structurally_mutated_mappings(originals, kind: str, edits) -> None:  # type: ignore[no-untyped-def]
    files, entry, mapping, _ = originals[kind]
    original = tomllib.loads(mapping)
    doc = tomllib.loads(mapping)
    touched = [_apply_edit(doc, e) for e in edits]
    try:
        text = dump_toml(doc)
        tomllib.loads(text)
    except (TypeError, tomllib.TOMLDecodeError):  # e.g. an empty table name: not TOML at all
        return
    state = original["features"]["observation.state"]

    def check(ds: Dataset, src: Path) -> None:
        # compared where nothing that decides the values changed: fps, the time table, the
        # events (they may cut episodes) and the dim's own entry
        if any(doc.get(k) != original.get(k) for k in ("fps", "time", "events")):
            return
        got = _dims(ds)
        feats = doc.get("features")
        for name, entry_ in state.items():
            still = isinstance(feats, dict) and any(
                isinstance(f, dict) and f.get(name) == entry_ for f in feats.values())
            if not still or name not in got:
                continue
            want = _truth(ds.num_frames)[name]
            np.testing.assert_allclose(got[name], want, rtol=1e-6, atol=1e-6,
                                       err_msg=f"{name} after edits at {touched}")

    _ingest(files, entry, text, salvage=False, check=check, label="mapping structure")


_TOML_BITS = st.sampled_from([
    "=", '"', "[", "]", "{", "}", ",", ".", "\n", " ", "#", "-1", "1e999", "nan", "inf", "0",
    "true", "fps", "topic", "field", "key", "unit", "scale", "offset", "interp", "dtype",
    "kind", "time", "events", "features", "fsm", "codes", "[*]", "[child_frame_id=x]", "int64",
    "bool", "hold", "\\u0000", "é", "/knee", "knee", "position[1]", "rad", "deg",
])


@FUZZ
@given(cuts=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 6),
                               st.lists(_TOML_BITS, max_size=4)), min_size=1, max_size=4))
def test_mutated_mapping_toml_exit_0_or_2(originals, cuts) -> None:  # type: ignore[no-untyped-def]
    files, entry, mapping, _ = originals["mcap"]
    text = mapping
    for at_frac, drop, bits in cuts:
        at = int(at_frac * len(text))
        text = text[:at] + "".join(bits) + text[at + drop:]
    _ingest(files, entry, text, salvage=False, label="mapping TOML text")
