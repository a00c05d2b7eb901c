"""Truncated ROS 1 bags (a recording cut off by a crash or a full disk), written with rosbags and
cut with plain byte slicing: refused as truncated without --salvage; with it every complete chunk
is kept and what was lost is said. --salvage on a format that cannot salvage says so."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import scipy.io
from realfiles import std1, write_toml

from gaitdata.lerobot import Dataset

T0 = 1_700_000_000_000_000_000
N = 2000  # 20 s at 100 Hz

MAPPING = """
fps = 100
clock = "log"
[features."observation.state"]
x = { topic = "/x", field = "data" }
"""


def _bag(tmp: Path, compression: str | None = None) -> Path:
    f64 = std1.types["std_msgs/msg/Float64"]
    msgs = [(T0 + i * 10_000_000, f64(data=float(i))) for i in range(N)]
    p = tmp / f"full-{compression}.bag"
    from rosbags.rosbag1 import Writer

    w = Writer(p)
    if compression == "lz4":
        w.set_compression(Writer.CompressionFormat.LZ4)
    w.chunk_threshold = 4096
    with w:
        c = w.add_connection("/x", "std_msgs/msg/Float64", typestore=std1)
        for t, m in msgs:
            w.write(c, t, std1.serialize_ros1(m, "std_msgs/msg/Float64"))
    return p


def _cut(src: Path, dst: Path, frac: float, *, in_chunk: bool = False) -> Path:
    """The first ``frac`` of ``src``; ``in_chunk``: moved to 300 bytes into the chunk there."""
    data = src.read_bytes()
    at = int(len(data) * frac)
    if in_chunk:  # a chunk record's header holds the field "op=\x05"
        starts = [m.start() for m in re.finditer(b"op=\x05", data)]
        at = max(s for s in starts if s < at) + 300
    dst.write_bytes(data[:at])
    return dst


def test_truncated_bag_refused_as_truncated(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    cut = _cut(_bag(tmp_path), tmp_path / "cut.bag", 0.6)
    m = write_toml(tmp_path / "m.toml", MAPPING)
    status, _out, err = run_gait("ingest", cut, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 2 and not (tmp_path / "ds").exists()
    line, = err.strip().splitlines()
    assert "is truncated" in line and "cut off" in line and "edited or damaged" not in line
    assert "--salvage" in line
    status, _, err = run_gait("inspect", cut)  # inspect names the ingest option, not its own
    assert status == 2 and "`gait ingest --salvage`" in err


def test_truncated_bag_salvaged_with_what_was_lost(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    for compression in (None, "lz4"):
        full = _bag(tmp_path, compression)
        cut = _cut(full, tmp_path / f"cut-{compression}.bag", 0.6, in_chunk=True)
        m = write_toml(tmp_path / "m.toml", MAPPING)
        out_dir = tmp_path / f"ds-{compression}"
        status, out, err = run_gait("ingest", cut, "--mapping", m, "--out", out_dir, "--salvage",
                                    "--json")
        assert status == 0, err
        warn = [w for w in json.loads(out)["warnings"] if "salvaged" in w]
        assert len(warn) == 1 and "complete chunk(s) of a truncated bag" in warn[0]
        assert "lost " in warn[0] and "bytes of recorded chunks" in warn[0]
        x = np.asarray(Dataset.open(out_dir).to_numpy("observation.state")).reshape(-1)
        # every kept value is the logged one, in order, from the start of the recording
        np.testing.assert_array_equal(x, np.arange(x.size, dtype=np.float32))
        assert 0.4 * N < x.size < 0.7 * N
        kept = int(warn[0].split("salvaged ")[1].split(" messages")[0])
        assert kept >= x.size
        # the lost duration, estimated from the kept data rate, is close to the truth
        estimate = float(warn[0].split("≈ ")[1].split(" s")[0])
        truth = (N - kept) / 100.0
        assert abs(estimate - truth) <= 0.1 * truth + 0.2
        if compression is None:  # cut inside a plain chunk: what it held is counted
            lost = int(warn[0].split("at least ")[1].split(" message")[0])
            assert kept + lost <= N and lost > 0
        else:  # 300 bytes of an lz4 block decode to nothing
            assert "the cut-off chunk (too little of it left to count" in warn[0]


def test_bag_cut_in_its_index_loses_nothing(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    full = _bag(tmp_path)
    cut = _cut(full, tmp_path / "cut.bag", 0.995)  # inside the index section at the end
    m = write_toml(tmp_path / "m.toml", MAPPING)
    status, out, err = run_gait("ingest", cut, "--mapping", m, "--out", tmp_path / "ds",
                                "--salvage", "--json")
    assert status == 0, err
    warn = [w for w in json.loads(out)["warnings"] if "salvaged" in w]
    assert warn and f"salvaged {N} messages" in warn[0]
    assert "no message was lost (only the index was cut off)" in warn[0]


def test_bag_whose_only_chunk_is_complete_lost_no_data(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    """The issue's case: one chunk, cut in the index records after it. Every message is
    recovered; the missing bytes are index, not recording (no "≈ s of recording")."""
    f64 = std1.types["std_msgs/msg/Float64"]
    from rosbags.rosbag1 import Writer

    full = tmp_path / "one-chunk.bag"
    w = Writer(full)
    w.chunk_threshold = 1 << 24  # everything in one chunk
    with w:
        c = w.add_connection("/x", "std_msgs/msg/Float64", typestore=std1)
        for i in range(N):
            w.write(c, T0 + i * 10_000_000, std1.serialize_ros1(f64(data=float(i)),
                                                                "std_msgs/msg/Float64"))
    data = full.read_bytes()
    assert data.count(b"op=\x05") == 1  # independently: one chunk record in the file
    at = data.index(b"op=\x04") + 8  # inside the first index record after the chunk
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[:at])
    m = write_toml(tmp_path / "m.toml", MAPPING)
    status, out, err = run_gait("ingest", cut, "--mapping", m, "--out", tmp_path / "ds",
                                "--salvage", "--json")
    assert status == 0, err
    (warn,) = [w for w in json.loads(out)["warnings"] if "salvaged" in w]
    assert f"salvaged {N} messages" in warn
    assert "every message was recovered: all 1 chunk(s) the bag header lists are complete" in warn
    assert "only index bytes" in warn and "≈" not in warn and "s of recording" not in warn
    x = np.asarray(Dataset.open(tmp_path / "ds").to_numpy("observation.state")).reshape(-1)
    np.testing.assert_array_equal(x, np.arange(N, dtype=np.float32))


def test_bag_cut_between_chunks_counts_the_missing_chunks(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    full = _bag(tmp_path)
    data = full.read_bytes()
    starts = [mt.start() for mt in re.finditer(b"op=\x05", data)]
    at = max(s for s in starts if s < len(data) * 0.5)  # cut inside a chunk record's header
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[:at])
    kept_chunks = sum(1 for s in starts if s < at)  # the chunks before it are complete
    m = write_toml(tmp_path / "m.toml", MAPPING)
    status, out, err = run_gait("ingest", cut, "--mapping", m, "--out", tmp_path / "ds",
                                "--salvage", "--json")
    assert status == 0, err
    (warn,) = [w for w in json.loads(out)["warnings"] if "salvaged" in w]
    assert f"from {kept_chunks} complete chunk(s)" in warn
    assert (f"in {len(starts) - kept_chunks} of the {len(starts)} chunk(s) the bag header "
            "lists") in warn


def test_salvage_on_a_format_that_cannot_salvage_says_so(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    mat = tmp_path / "log.mat"
    scipy.io.savemat(mat, {"Log": {"t": np.arange(100.0).reshape(-1, 1) / 100,
                                   "x": np.zeros((100, 1))}})
    m = write_toml(tmp_path / "m.toml", """
fps = 100
[time]
topic = "Log"
field = "t"
[features."observation.state"]
x = { topic = "Log", field = "x" }
""")
    status, out, err = run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ds",
                                "--salvage", "--json")
    assert status == 0, err
    assert any("--salvage does not apply to MATLAB" in w for w in json.loads(out)["warnings"])
    # a damaged MAT file with --salvage: the error says salvage cannot help
    bad = tmp_path / "bad.mat"
    shutil.copy(mat, bad)
    bad.write_bytes(bad.read_bytes()[:300])
    status, _, err = run_gait("ingest", bad, "--mapping", m, "--out", tmp_path / "ds2",
                              "--salvage")
    assert status == 2 and "--salvage does not apply to MATLAB" in err
