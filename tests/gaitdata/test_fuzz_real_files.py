"""Fuzzing harness: byte-mutated real-format recordings (a ROS 1 bag and a ROS 2 MCAP bag written
with rosbags, a MATLAB v5 file written with scipy, a C3D trial written with ezc3d) and mutated
mapping TOML, through ``gait ingest``. Every run must end in exit 0 or 2 — never a traceback (an
exception escaping the CLI fails the test) — and never leave a half-written output: after exit 2
there is no dataset and no staging folder; after exit 0 the dataset opens and validates.

Deterministic (``derandomize``) and modest in size so the suite stays fast; raise
``GAITDATA_FUZZ_EXAMPLES`` (and set ``GAITDATA_FUZZ_RANDOM=1`` for new inputs each run) to fuzz
longer locally.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from realfiles import std, std1, write_ros1, write_ros2_mcap

from gaitdata.cli import main
from gaitdata.lerobot import Dataset

T0 = 1_700_000_000_000_000_000
EXAMPLES = int(os.environ.get("GAITDATA_FUZZ_EXAMPLES", "15"))
RANDOM = os.environ.get("GAITDATA_FUZZ_RANDOM", "") == "1"  # explore new inputs each run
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


@pytest.fixture(scope="module")
def originals(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[bytes, str, str]]:
    """name -> (file bytes, file suffix, mapping text)."""
    import ezc3d

    d = tmp_path_factory.mktemp("fuzz-src")
    bag1 = write_ros1(d / "a.bag", _ros_topics(std1, True), chunk_threshold=2048)
    mcap = next(write_ros2_mcap(d / "b", _ros_topics(std, False)).glob("*.mcap"))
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
    return {
        "ros1": (bag1.read_bytes(), ".bag", ROS_MAPPING),
        "mcap": (mcap.read_bytes(), ".mcap", ROS_MAPPING),
        "mat": ((d / "c.mat").read_bytes(), ".mat", MAT_MAPPING),
        "c3d": ((d / "d.c3d").read_bytes(), ".c3d", C3D_MAPPING),
    }


def _ingest(data: bytes, suffix: str, mapping: str, salvage: bool) -> None:
    """One ``gait ingest`` run; asserts exit 0/2, one-line errors, nothing half-written."""
    with tempfile.TemporaryDirectory(prefix="gaitdata-fuzz-") as tmp:
        root = Path(tmp)
        src = root / f"rec{suffix}"
        src.write_bytes(data)
        m = root / "m.toml"
        m.write_text(mapping, encoding="utf-8")
        out = root / "out" / "ds"
        args = ["ingest", str(src), "--mapping", str(m), "--out", str(out), "--no-progress"]
        if salvage:
            args.append("--salvage")
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            status = main(args)  # an exception other than exit 0/2 escapes here: a failure
        text = err.getvalue()
        assert status in (0, 2), text
        assert "Traceback" not in text
        litter = [p.name for p in (root / "out").glob(".*")] if (root / "out").exists() else []
        assert not litter, litter
        if status == 2:
            assert not out.exists()
            assert text.strip() and all(line.startswith("gait ingest: error: ")
                                        for line in text.strip().splitlines())
        else:
            Dataset.open(out)  # validates every LeRobot rule; raises on a half-written dataset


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


@pytest.mark.parametrize("kind", ["ros1", "mcap", "mat", "c3d"])
def test_mutated_recordings_exit_0_or_2(originals, kind: str) -> None:  # type: ignore[no-untyped-def]
    data, suffix, mapping = originals[kind]
    _ingest(data, suffix, mapping, salvage=False)  # the intact file ingests

    @FUZZ
    @given(how=_mutation, salvage=st.booleans())
    def run(how: tuple[str, float, bytes], salvage: bool) -> None:
        _ingest(_mutate(data, how), suffix, mapping, salvage)

    run()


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
    data, suffix, mapping = originals["mcap"]
    text = mapping
    for at_frac, drop, bits in cuts:
        at = int(at_frac * len(text))
        text = text[:at] + "".join(bits) + text[at + drop:]
    _ingest(data, suffix, text, salvage=False)
