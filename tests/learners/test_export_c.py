"""``gait export --target c``: every exportable learner compiles with the issue's flags, runs its
test vectors, matches ``predict`` through the compiled library, and enforces its envelope."""

from __future__ import annotations

import ctypes
import functools
import json
import math
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import learners
from gaitdata.errors import PolicyFormatError
from gaitdata.problems import get_problem
from learners.export import (
    CFLAGS,
    FLAG_ACTION_BOUND,
    FLAG_INPUT_NONFINITE,
    FLAG_RATE_LIMIT,
    FLAG_SAFE_RANGE,
    Envelope,
    elf_sizes,
    export_policy,
)
from learners.export.build import compile_library
from learners.phased import problem_safe_range

torch.set_num_threads(1)
ISSUE_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]


@functools.cache
def _fit(cls: type[learners.Learner]) -> tuple[learners.Learner, np.ndarray]:
    """The learner fitted on its own example data (seed 0), and its example states; once."""
    ex = cls.example_data(0)
    return cls(**ex.params).fit(ex.data), np.asarray(ex.states, dtype=np.float64)


def _knee_policy(knee_tuples: Any) -> learners.PhasedPolicy:
    """The knee demo's configuration (its policy.json): model-based QPI per phase, Table I
    bounds, the knee-fsm safe-range projection."""
    ts = knee_tuples(0, n_per_phase=24)
    base = learners.QuadraticPolicyIteration(gamma=0.8, Rx=[10.0, 10.0], evaluation="model",
                                             model="increment")
    safe = problem_safe_range("knee-fsm", ts, "test")
    return learners.PhasedPolicy(base=base, safe_range=safe).fit(ts)


def _build_and_run(folder: Path, tol: float) -> str:
    """Compile NAME.c + NAME_test.c with exactly the issue's flags (not the exporter's) and run."""
    exe = folder / "vectors"
    subprocess.run(["cc", *ISSUE_FLAGS, "gait_policy.c", "gait_policy_test.c", "-lm", "-o",
                    str(exe)], cwd=folder, check=True, capture_output=True)
    out = subprocess.run([str(exe), repr(tol)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout
    return out.stdout


def _scaled_error(got: np.ndarray, want: np.ndarray) -> float:
    scale = np.max(np.abs(want), axis=0)
    return float(np.max(np.abs(got - want) / np.where(scale > 0, scale, 1.0)))


def test_the_flags_are_the_issue_s() -> None:
    """The issue's flags, and floating-point contraction off (no fused multiply-add, so the C
    rounds as the Python policy does; GCC's default under -std=c99, explicit for the others)."""
    assert list(CFLAGS) == [*ISSUE_FLAGS, "-ffp-contract=off"]


@pytest.mark.parametrize("name", ["QuadraticPolicyIteration", "PhasedPolicy", "GMR",
                                  "BehaviourCloning", "ADHDP"])
def test_export_compiles_runs_vectors_and_matches_predict(name: str, tmp_path: Path) -> None:
    pol, states = _fit(getattr(learners, name))
    out = export_policy(pol, tmp_path / "d", states=states, measure=False, check=False,
                        covariance=name == "GMR").folder
    files = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert files == ["README.md", "export.json", "gait_policy.c", "gait_policy.h",
                     "gait_policy_test.c", "test_vectors.h"]
    src = (out / "gait_policy.c").read_text() + (out / "gait_policy.h").read_text()
    includes = {ln.split()[1] for ln in src.splitlines() if ln.startswith("#include")}
    assert includes == {"<math.h>", '"gait_policy.h"'}
    assert not any(w in src for w in ("malloc", "calloc", "free(", "realloc"))
    assert _build_and_run(out, 1e-12)
    # no mutable global state: the object has no writable data and no bss
    obj = out / "p.o"
    subprocess.run(["cc", *ISSUE_FLAGS, "-c", "gait_policy.c", "-o", str(obj)], cwd=out,
                   check=True)
    text, data, bss = elf_sizes(obj)
    assert text > 0 and data == 0 and bss == 0
    obj.unlink()
    # independent of the vectors: the compiled library through learners.load against predict
    exported = learners.load(out)
    x = np.random.default_rng(11).normal(size=(40, states.shape[1])) * np.std(states, axis=0)
    want = np.atleast_2d(pol.predict(x))
    assert _scaled_error(exported.predict(x), want) <= 1e-12
    man = json.loads((out / "export.json").read_text())
    assert man["learner"] == name and man["target"] == "c" and man["real"] == "double"
    header = (out / "gait_policy.h").read_text()
    assert f'#define GAIT_POLICY_LEARNER "{name}"' in header
    assert '#define GAIT_POLICY_VERSION "' in header and "GAIT_POLICY_PROBLEM" in header


@pytest.mark.parametrize("name", ["PhasedPolicy", "GMR", "BehaviourCloning", "ADHDP"])
def test_float_export_within_1e_5(name: str, tmp_path: Path) -> None:
    pol, states = _fit(getattr(learners, name))
    out = export_policy(pol, tmp_path / "f", states=states, real="float", measure=False,
                        check=False).folder
    assert "typedef float gait_policy_real;" in (out / "gait_policy.h").read_text()
    assert _build_and_run(out, 1e-5)
    x = states + 0.01
    assert _scaled_error(learners.load(out).predict(x), np.atleast_2d(pol.predict(x))) <= 1e-5


def test_artifact_identity_is_compiled_in(tmp_path: Path) -> None:
    pol, _ = _fit(learners.GMR)
    art = pol.save(tmp_path / "gmr")
    res = export_policy(art, tmp_path / "e", measure=False)
    from learners.export.model import source_sha256

    header = (res.folder / "gait_policy.h").read_text()
    assert f'#define GAIT_POLICY_SHA256 "{source_sha256(art)}"' in header
    assert res.manifest["sha256"] == source_sha256(art)




def _lib(folder: Path, n_out: int) -> tuple[Any, type[ctypes.Structure]]:
    lib = ctypes.CDLL(str(compile_library(folder, "gait_policy")))

    class State(ctypes.Structure):
        _fields_ = [("settings", ctypes.c_double * n_out), ("last", ctypes.c_double * n_out),
                    ("has_last", ctypes.c_int), ("flags", ctypes.c_uint)]

    dp = ctypes.POINTER(ctypes.c_double)
    lib.gait_policy_predict.argtypes = [dp, dp, dp]
    lib.gait_policy_predict.restype = ctypes.c_uint
    lib.gait_policy_step.argtypes = [ctypes.POINTER(State), dp, dp]
    lib.gait_policy_step.restype = ctypes.c_uint
    lib.gait_policy_init.argtypes = [ctypes.POINTER(State), dp]
    lib.gait_policy_init.restype = None
    return lib, State


def _arr(v: Any) -> Any:
    a = np.ascontiguousarray(v, dtype=np.float64)
    return a, a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def test_absolute_envelope_clamps_and_nonfinite_path(tmp_path: Path) -> None:
    """A GMR (2 outputs) exported with a tight absolute envelope: the output is predict clipped
    to the safe range then the bounds; step limits the change per update; NaN gives the safe
    output and the flag."""
    pol, states = _fit(learners.GMR)
    env = Envelope(mode="absolute", action_low=np.array([-0.2, 0.1]),
                   action_high=np.array([0.2, 0.6]), rate=np.array([0.05, 0.05]),
                   safe_low=np.array([-0.3, 0.2]), safe_high=np.array([0.15, 0.9]),
                   safe_output=np.array([0.0, 0.4]), problem=None)
    out = export_policy(pol, tmp_path / "g", envelope=env, states=states, measure=False).folder
    lib, State = _lib(out, 2)
    x = np.random.default_rng(3).uniform(-1, 1, (30, 2))
    raw = pol.predict(x)
    want = np.clip(np.clip(raw, [-0.3, 0.2], [0.15, 0.9]), [-0.2, 0.2], [0.15, 0.6])
    assert np.any(raw != want)  # the envelope is active on these inputs
    got = learners.load(out).predict(x)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    u, up = _arr(np.zeros(2))
    flags = [lib.gait_policy_predict(_arr(r)[1], None, up) for r in x]
    clipped = np.any(raw != want, axis=1)
    assert all(bool(f & (FLAG_SAFE_RANGE | FLAG_ACTION_BOUND)) == c for f, c in zip(flags, clipped,
                                                                                    strict=True))
    assert lib.gait_policy_predict(_arr([math.nan, 0.0])[1], None, up) == FLAG_INPUT_NONFINITE
    np.testing.assert_array_equal(u, [0.0, 0.4])
    assert lib.gait_policy_predict(_arr([0.0, math.inf])[1], None, up) == FLAG_INPUT_NONFINITE
    # step: the change from the previous output is at most the rate limit
    st_ = State()
    lib.gait_policy_init(ctypes.byref(st_), None)
    prev = None
    for r in x[:10]:
        lib.gait_policy_step(ctypes.byref(st_), _arr(r)[1], up)
        if prev is not None:
            assert np.all(np.abs(u - prev) <= 0.05 + 1e-15)
        assert np.all(u >= [-0.2, 0.2]) and np.all(u <= [0.15, 0.6])
        prev = u.copy()
    assert lib.gait_policy_step(ctypes.byref(st_), _arr([math.nan, 0])[1], up) == \
        FLAG_INPUT_NONFINITE
    np.testing.assert_array_equal(u, prev)  # a non-finite input holds the previous output


def test_increment_envelope_projection_step_and_nonfinite(knee_tuples: Any,
                                                          tmp_path: Path) -> None:
    pol = _knee_policy(knee_tuples)
    out = export_policy(pol, tmp_path / "k", measure=False).folder
    spec = get_problem("knee-fsm")
    assert json.loads((out / "export.json").read_text())["problem"] == "knee-fsm"
    lib, State = _lib(out, 12)
    assert spec.nominal is not None and spec.safe_range is not None
    assert spec.action_bounds is not None
    s = spec.nominal.copy()
    st_ = State()
    lib.gait_policy_init(ctypes.byref(st_), _arr(s)[1])
    u, up = _arr(np.zeros(12))
    rng = np.random.default_rng(5)
    for _ in range(6):
        x = rng.uniform(-0.15, 0.15, 8)
        want = pol.predict(x, settings=s)
        flags = lib.gait_policy_step(ctypes.byref(st_), _arr(x)[1], up)
        assert flags & FLAG_INPUT_NONFINITE == 0
        np.testing.assert_allclose(u, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        s = s + u
        np.testing.assert_allclose(np.asarray(st_.settings), s, rtol=1e-14)
        assert np.all(s >= spec.safe_range[:, 0] - 1e-12)
        assert np.all(s <= spec.safe_range[:, 1] + 1e-12)
    assert lib.gait_policy_step(ctypes.byref(st_), _arr(np.full(8, math.nan))[1], up) == \
        FLAG_INPUT_NONFINITE
    np.testing.assert_array_equal(u, np.zeros(12))  # hold the settings
    np.testing.assert_allclose(np.asarray(st_.settings), s, rtol=0)
    # a tighter rate limit than Table I is compiled in as a clamp
    tight = Envelope("increment", spec.action_bounds[:, 0].copy(),
                     spec.action_bounds[:, 1].copy(), np.abs(spec.action_bounds).max(1) / 4,
                     spec.safe_range[:, 0].copy(), spec.safe_range[:, 1].copy(), np.zeros(12))
    out2 = export_policy(pol, tmp_path / "k2", envelope=tight, measure=False).folder
    lib2, _ = _lib(out2, 12)
    x = np.full(8, 0.12)
    raw = pol.predict(x, settings=spec.nominal)
    lib2.gait_policy_predict(_arr(x)[1], _arr(spec.nominal)[1], up)
    r = tight.rate
    assert np.any(np.abs(raw) > r)
    f = lib2.gait_policy_predict(_arr(x)[1], _arr(spec.nominal)[1], up)
    assert f & FLAG_RATE_LIMIT
    np.testing.assert_allclose(u, np.clip(raw, -r, r), rtol=1e-12, atol=1e-15)


@pytest.fixture(scope="module")
def knee_export(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Any]:
    from tests.learners.conftest import make_knee_tuples

    pol = _knee_policy(make_knee_tuples)
    out = export_policy(pol, tmp_path_factory.mktemp("kx") / "k", measure=False).folder
    return pol, learners.load(out)


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.floats(-0.2, 0.2), min_size=8, max_size=8),
       st.lists(st.floats(-0.1, 1.1), min_size=12, max_size=12))
def test_knee_export_equals_predict_anywhere(knee_export: tuple[Any, Any], x: list[float],
                                             frac: list[float]) -> None:
    """Any state and any settings (10 % beyond the safe range on either side): the compiled box
    QP with its safe-range projection gives predict's update."""
    pol, exported = knee_export
    box = get_problem("knee-fsm").safe_range
    assert box is not None
    s = box[:, 0] + np.asarray(frac) * (box[:, 1] - box[:, 0])
    want = pol.predict(np.asarray(x), settings=s)
    got = exported.predict(np.asarray(x), settings=s)
    scale = np.abs(get_problem("knee-fsm").action_bounds).max(axis=1)  # type: ignore[union-attr]
    assert np.max(np.abs(got - want) / scale) <= 1e-12


def test_bo_session_exports_its_recommendation(run_gait: Any, tmp_path: Path) -> None:
    s = tmp_path / "session"
    assert run_gait("bo", "init", s, "--bounds", "0.1", "1.0")[0] == 0
    for _ in range(7):
        x = float(run_gait("bo", "suggest", s)[1].split()[-1])
        assert run_gait("bo", "observe", s, "--x", repr(x), "--y", repr((x - 0.4) ** 2))[0] == 0
    code, _, err = run_gait("export", s, "--out", tmp_path / "bo", "--no-measure")
    assert code == 0, err
    rec = learners.load_optimizer(s / "state.json").recommend()
    exported = learners.load(tmp_path / "bo")
    np.testing.assert_array_equal(exported.predict(np.zeros((3, 0))), np.tile(rec, (3, 1)))
    env = json.loads((tmp_path / "bo" / "export.json").read_text())["envelope"]
    assert env["action_low"] == [0.1] and env["action_high"] == [1.0]
    assert _build_and_run(tmp_path / "bo", 1e-12)


def test_footprint_reads_the_object(tmp_path: Path) -> None:
    pol, states = _fit(learners.ADHDP)
    res = export_policy(pol, tmp_path / "a", states=states)
    fp = res.manifest["footprint"]
    obj = tmp_path / "o.o"
    subprocess.run(["cc", *ISSUE_FLAGS, "-c", str(res.folder / "gait_policy.c"), "-o", str(obj)],
                   check=True)
    text, data, _ = elf_sizes(obj)
    assert (fp["text_bytes"], fp["data_bytes"]) == (text, data)
    assert text > 0 and fp["stack_step_bytes"] > 0
    size = subprocess.run(["size", str(obj)], capture_output=True, text=True)
    if size.returncode == 0:  # binutils present: the same Berkeley numbers
        cols = size.stdout.splitlines()[1].split()
        assert (int(cols[0]), int(cols[1])) == (text, data)
    assert res.manifest["timing"]["export_per_call_s"] > 0
    assert any(line.startswith("object: text") for line in res.lines)


def test_cli_refuses_bad_input(run_gait: Any, tmp_path: Path) -> None:
    code, _, err = run_gait("export", tmp_path / "nope", "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1 and "no such policy" in err
    pol, _ = _fit(learners.GMR)
    art = pol.save(tmp_path / "gmr")
    code, _, err = run_gait("export", art, "--out", tmp_path / "o", "--name", "1bad")
    assert code == 2 and "C identifier" in err
    code, _, err = run_gait("export", art, "--out", tmp_path / "o", "--target", "onnx")
    assert code == 2 and "only the torch MLPs" in err
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "keep.txt").write_text("x")
    code, _, err = run_gait("export", art, "--out", tmp_path / "busy", "--no-measure")
    assert code == 2 and "refusing to overwrite" in err
    assert (tmp_path / "busy" / "keep.txt").read_text() == "x"


def test_a_modified_export_is_refused(tmp_path: Path) -> None:
    pol, states = _fit(learners.ADHDP)
    out = export_policy(pol, tmp_path / "m", states=states, measure=False, check=False).folder
    src = out / "gait_policy.c"
    src.write_text(src.read_text().replace("(real)60", "(real)61"))
    with pytest.raises(PolicyFormatError, match="modified after export"):
        learners.load(out)


@pytest.mark.parametrize("name", ["QuadraticPolicyIteration", "PhasedPolicy", "GMR",
                                  "BehaviourCloning", "ADHDP"])
def test_every_learner_s_export_clamps_and_flags_non_finite(name: str, tmp_path: Path) -> None:
    """Action bounds at the 20 % / 80 % quantiles of the policy's own outputs: the C output is
    predict clipped to them (flagged exactly where clipping changed it); a NaN state gives the
    safe output with the flag."""
    pol, states = _fit(getattr(learners, name))
    rng = np.random.default_rng(8)
    x = states[rng.integers(0, len(states), 40)] * rng.uniform(0.5, 1.5, (40, states.shape[1]))
    raw = np.atleast_2d(pol.predict(x))
    lo, hi = np.quantile(raw, 0.2, axis=0), np.quantile(raw, 0.8, axis=0)
    inf = np.full(lo.size, np.inf)
    env = Envelope("absolute", lo, hi, inf, -inf, inf.copy(), 0.5 * (lo + hi))
    out = export_policy(pol, tmp_path / "c", envelope=env, measure=False, check=False).folder
    exported = learners.load(out)
    got = exported.predict(x)
    np.testing.assert_allclose(got, np.clip(raw, lo, hi), rtol=1e-12,
                               atol=1e-12 * float(np.abs(raw).max()))
    clipped = np.any((raw < lo) | (raw > hi), axis=1)
    assert clipped.any() and not clipped.all()
    np.testing.assert_array_equal((exported.flags_ & FLAG_ACTION_BOUND) > 0, clipped)
    bad = x[:3].copy()
    bad[0, 0], bad[1, -1], bad[2, 0] = math.nan, math.inf, -math.inf
    np.testing.assert_array_equal(exported.predict(bad), np.tile(0.5 * (lo + hi), (3, 1)))
    np.testing.assert_array_equal(exported.flags_, [FLAG_INPUT_NONFINITE] * 3)


def test_increment_safe_range_clamp_is_fed_the_settings(knee_tuples: Any,
                                                        tmp_path: Path) -> None:
    """A knee policy WITHOUT the safe-range projection, exported with knee-fsm's envelope: the
    export asks for the settings in force (replay feeds them, as step has them), and with the
    settings at the safe range's edge its updates stop there; Python's would leave it."""
    pol = learners.PhasedPolicy(base=learners.QuadraticPolicyIteration(gamma=0.8))
    pol.fit(knee_tuples(0, n_per_phase=24))
    assert not pol.uses_settings
    exported = learners.load(export_policy(pol, tmp_path / "n", measure=False).folder)
    assert exported.uses_settings
    box = get_problem("knee-fsm").safe_range
    assert box is not None
    x = np.full(8, 0.15)
    raw = pol.predict(x)
    s = np.where(raw > 0, box[:, 1], box[:, 0])  # at the edge the update pushes against
    got = exported.predict(x, settings=s)
    assert np.any(raw != 0)
    np.testing.assert_allclose(got, np.zeros(12), atol=1e-12)
    assert exported.flags_[0] & FLAG_SAFE_RANGE
    np.testing.assert_allclose(exported.predict(x), raw, rtol=1e-12, atol=1e-15)
