"""MAT v5 / C3D files read in a forked child (``gaitdata.sources._lab_isolate``): the same values
as the in-process read on the real files; a crash, an abnormal exit, the memory cap and the time
limit of the child each become one ``gait ingest`` error line, exit 2, nothing written; the real
crashing inputs the fuzzer kept (``tests/data/crash``); the codec's round trip without pickle."""

from __future__ import annotations

import os
import shutil
import signal
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.io
from scipy.io.matlab import MatlabFunction, MatlabObject, MatlabOpaque

from gaitdata.errors import SourceError
from gaitdata.sources import open_reader
from gaitdata.sources._lab_isolate import (
    IN_PROCESS_ENV,
    MEMORY_ENV,
    TIMEOUT_ENV,
    ChildReadError,
    array_classes,
    decode_tree,
    encode_tree,
    isolation_available,
    read_isolated,
)
from gaitdata.sources._lab_mattree import loadmat_v5
from gaitdata.sources.c3d import load_c3d

CRASH = Path(__file__).resolve().parents[1] / "data" / "crash"
MAT_MAPPING = """fps = 100
[time]
topic = "Log"
field = "t"
[features."observation.state"]
knee_angle = { topic = "Log", field = "knee", unit = "rad" }
"""
C3D_MAPPING = """fps = 100
[features."observation.state"]
knee_angle = { topic = "points", field = "RKneeAngles[0]", scale = 0.0174533, unit = "rad" }
"""
KW: dict[str, str] = {"reader": "the test reader", "expected": "a test file", "advice": "retry"}

def same(a: Any, b: Any, where: str = "") -> None:
    """Equal in type, dtype, shape, byte order and bytes, all the way down."""
    if isinstance(a, Mapping):
        assert isinstance(b, dict), where
        assert list(a.keys()) == list(b.keys()), where
        for k in a:
            same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, np.ndarray):
        assert type(a) is type(b), (where, type(a), type(b))
        assert a.dtype == b.dtype and a.shape == b.shape, (where, a.dtype, b.dtype)
        assert getattr(a, "classname", None) == getattr(b, "classname", None), where
        if not a.dtype.hasobject:
            assert a.tobytes() == b.tobytes(), where
        elif a.dtype.names:
            for n in a.dtype.names:
                same(a[n], b[n], f"{where}.{n}")
        else:
            for i, (x, y) in enumerate(zip(a.reshape(-1), b.reshape(-1), strict=True)):
                same(x, y, f"{where}[{i}]")
    elif isinstance(a, list | tuple):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{where}[{i}]")
    else:
        assert type(a) is type(b), (where, type(a), type(b))
        assert a == b or (a != a and b != b), (where, a, b)


# ----------------------------------------------------------------------------- real files
def test_child_read_equals_in_process_read_mat(gait_data_dir: Path) -> None:
    path = gait_data_dir / "falisse3dpredictsim_ExperimentalData.mat"
    assert isolation_available()  # Linux: fork
    pid = os.getpid()
    pids: list[int] = []

    def load() -> dict[str, Any]:
        pids.append(os.getpid())
        return loadmat_v5(path)

    child = read_isolated(load, path, **KW)
    assert pids == []  # the loader ran in another process
    same(loadmat_v5(path), child)
    assert os.getpid() == pid
    assert child["ExperimentalData"].dtype.names  # a struct of objects came back as one


def test_child_read_equals_in_process_read_c3d(gait_data_dir: Path) -> None:
    path = gait_data_dir / "gaitalytics_treadmill_events.c3d"
    child = read_isolated(lambda: load_c3d(path), path, **KW)
    same(load_c3d(path), child)
    assert child["data"]["points"].shape == (4, 124, 1206)


def test_in_process_when_asked(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(IN_PROCESS_ENV, "1")
    assert not isolation_available()
    assert read_isolated(os.getpid, tmp_path, **KW) == os.getpid()


# ----------------------------------------------------------------------------- gait ingest
def _write_mat(d: Path) -> Path:
    t = np.arange(50) / 100.0
    scipy.io.savemat(d / "rec.mat", {"Log": {"t": t.reshape(-1, 1), "knee": t.reshape(-1, 1)}})
    return d / "rec.mat"


def _ingest(run_gait: Any, src: Path, mapping: str, tmp: Path) -> tuple[int, str]:
    m = tmp / "m.toml"
    m.write_text(mapping, encoding="utf-8")
    (tmp / "out").mkdir()
    status, _, err = run_gait("ingest", src, "--mapping", m, "--out", tmp / "out" / "ds",
                              "--no-progress")
    assert list((tmp / "out").iterdir()) == [], "an error left output behind"
    return status, err


def _one_line(status: int, err: str, src: Path) -> str:
    assert status == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gait ingest: error: ")
    assert str(src) in lines[0]
    return lines[0]


def _segv() -> None:
    os.kill(os.getpid(), signal.SIGSEGV)


@pytest.mark.parametrize("fmt", ["mat", "c3d"])
def test_crash_in_the_reader_is_one_line_exit_2(
    fmt: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, run_gait: Any,
    gait_data_dir: Path,
) -> None:
    if fmt == "mat":
        src, mapping = _write_mat(tmp_path), MAT_MAPPING
        monkeypatch.setattr(scipy.io, "loadmat", lambda *a, **k: _segv())
    else:
        import ezc3d

        src = tmp_path / "rec.c3d"
        shutil.copy(gait_data_dir / "gaitalytics_treadmill_events.c3d", src)
        mapping = C3D_MAPPING
        monkeypatch.setattr(ezc3d, "c3d", lambda *a, **k: _segv())
    line = _one_line(*_ingest(run_gait, src, mapping, tmp_path), src)
    assert "crashed (killed by signal 11, SIGSEGV)" in line
    assert ("MAT-file" if fmt == "mat" else "C3D file") in line and "check the file" in line


@pytest.mark.parametrize(("name", "what"), [
    ("scipy-loadmat-segv.mat", "crashed (killed by signal 11, SIGSEGV)"),
    ("ezc3d-segv.c3d", "crashed (killed by signal 11, SIGSEGV)"),
    ("ezc3d-unbounded-alloc.c3d", "ran out of memory (cap 256 MB"),
])
def test_real_crashing_inputs(
    name: str, what: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, run_gait: Any
) -> None:
    monkeypatch.setenv(MEMORY_ENV, "256")  # the unbounded one allocates ~0.5 GB/s
    src = CRASH / name
    mapping = MAT_MAPPING if name.endswith(".mat") else C3D_MAPPING
    assert what in _one_line(*_ingest(run_gait, src, mapping, tmp_path), src)


def test_memory_cap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(MEMORY_ENV, "64")
    with pytest.raises(SourceError, match=r"ran out of memory \(cap 64 MB") as ei:
        read_isolated(lambda: np.ones(2**30), tmp_path, **KW)  # 8 GB
    assert str(tmp_path) in str(ei.value) and len(ei.value.problems) == 1


def test_abnormal_exit_and_time_limit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(SourceError, match=r"exited abnormally \(exit status 7\)"):
        read_isolated(lambda: os._exit(7), tmp_path, **KW)
    monkeypatch.setenv(TIMEOUT_ENV, "0.5")
    t0 = time.monotonic()
    with pytest.raises(SourceError, match=r"did not finish within 0.5 s"):
        read_isolated(lambda: time.sleep(30), tmp_path, **KW)
    assert time.monotonic() - t0 < 10


def test_ordinary_errors_read_as_in_process(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    good = _write_mat(tmp_path).read_bytes()
    (tmp_path / "bad.mat").write_bytes(good[:300])
    with pytest.raises(ChildReadError):
        read_isolated(lambda: loadmat_v5(tmp_path / "bad.mat"), tmp_path / "bad.mat", **KW)
    with pytest.raises(SourceError) as child:
        open_reader(tmp_path / "bad.mat").inspect()
    monkeypatch.setenv(IN_PROCESS_ENV, "1")
    with pytest.raises(SourceError) as inproc:
        open_reader(tmp_path / "bad.mat").inspect()
    assert child.value.problems == inproc.value.problems


def test_a_type_the_codec_does_not_carry_is_read_in_process(tmp_path: Path) -> None:
    calls: list[int] = []

    def load() -> Any:
        calls.append(os.getpid())
        return {"s": {1, 2}}

    assert read_isolated(load, tmp_path, **KW) == {"s": {1, 2}}
    assert calls == [os.getpid()]  # the child's call left no trace here; this one is ours


# ----------------------------------------------------------------------------- codec
def test_codec_round_trip_without_pickle() -> None:
    rec = np.empty((2, 1), dtype=[("a", object), ("b", "<f4"), ("c", object)])
    rec["a"][0, 0], rec["a"][1, 0] = np.arange(3), "x"
    rec["b"] = [[1.5], [2.5]]
    rec["c"][0, 0], rec["c"][1, 0] = None, np.array([[b"\x00\x01"]])
    cell = np.empty((1, 2), dtype=object)
    cell[0, 0], cell[0, 1] = np.array(["ab", "c"]), np.zeros((0, 3))
    fort = np.asfortranarray(np.arange(12, dtype=">i8").reshape(3, 4))
    tree = {
        "__header__": b"MATLAB 5.0", "__globals__": [], "n": 3, "f": float("nan"), "t": (1, "a"),
        "rec": rec, "cell": cell, "fortran": fort, "scalar": np.float32(0.25),
        "padded": np.zeros(3, dtype=np.dtype({"names": ["x"], "formats": ["<u2"],
                                              "offsets": [2], "itemsize": 8})),
        "obj": MatlabObject(np.ones((1, 1)), "myclass"),
        "fun": np.ones((1, 1)).view(MatlabFunction),
        "opaque": np.zeros((1,), dtype=[("s0", object)]).view(MatlabOpaque),
        "sub": np.zeros(2, dtype=[("v", "<f8", (2, 3))]),
    }
    bufs: list[memoryview] = []
    node = encode_tree(tree, bufs, array_classes())
    import json

    back = decode_tree(json.loads(json.dumps(node)), bufs, array_classes())
    same(tree, back)
    assert back["fortran"].flags.f_contiguous and back["fortran"].dtype.str == ">i8"
    assert back["obj"].classname == "myclass"


def test_crash_in_the_class_object_reader(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, run_gait: Any
) -> None:
    import warnings

    import pandas as pd

    with warnings.catch_warnings():  # mat-io sets a deprecated pandas option on import
        warnings.simplefilter("ignore")
        import matio

    src = tmp_path / "table.mat"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        matio.save_to_mat(src, {"T": pd.DataFrame({"t": np.arange(5) / 100.0})}, version="v7")
    status, out, _ = run_gait("inspect", src, "--json")
    assert status == 0 and '"T"' in out  # read: in the child, then again here (pandas objects)
    monkeypatch.setattr(matio, "load_from_mat", lambda *a, **k: _segv())
    status, _, err = run_gait("inspect", src)
    assert status == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(src) in lines[0]
    assert "mat-io (the MATLAB class-object reader) crashed (killed by signal 11" in lines[0]
