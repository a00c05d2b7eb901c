"""``gait bo``: a live session survives being killed at any moment without losing a trial."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import REPO


def _f(x: float) -> float:
    return math.sin(8.0 * x) + 0.5 * x


def test_a_session_end_to_end(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    s = tmp_path / "session"
    assert run_gait("bo", "init", s, "--bounds", "0.1", "1.0")[0] == 0
    for _ in range(8):
        code, out, _ = run_gait("bo", "suggest", s)
        assert code == 0
        x = float(out.split()[-1])  # the value to try is the last token
        assert 0.1 <= x <= 1.0
        assert run_gait("bo", "observe", s, "--x", x, "--y", _f(x))[0] == 0
    code, out, _ = run_gait("bo", "status", s, "--json")
    doc = json.loads(out)
    assert code == 0 and doc["n_trials"] == 8 and len(doc["trials"]) == 8
    assert [t["trial"] for t in doc["trials"]] == list(range(1, 9))
    assert abs(doc["recommended"][0] - 0.589) < 0.08
    assert Path(doc["plot"]).is_file() and doc["plot"].endswith("posterior.png")
    code, out, _ = run_gait("bo", "status", s)
    assert code == 0 and "recommended (model): x =" in out


def test_maximize_and_config(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    cfg = tmp_path / "bo.toml"
    cfg.write_text('optimizer = "greedy"\nstep = 0.1\nx0 = 0.5\n')
    s = tmp_path / "g"
    code, _, _ = run_gait("bo", "init", s, "--bounds", "0.1", "1.0", "--maximize", "--config", cfg)
    assert code == 0
    code, out, _ = run_gait("bo", "suggest", s)
    assert out.split()[-1] == "0.5"
    doc = json.loads((s / "state.json").read_text())
    assert doc["optimizer"] == "GreedySearch" and doc["config"]["maximize"] is True
    bad = tmp_path / "bad.toml"
    bad.write_text('acquisition = "ucb"\nwhat = 1\n')
    code, _, err = run_gait("bo", "init", tmp_path / "b", "--bounds", "0.1", "1.0", "--config", bad)
    assert code == 2 and "unexpected keyword argument 'what'" in err
    assert not (tmp_path / "b").exists()


def test_bad_input_exits_2_and_loses_nothing(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    s = tmp_path / "s"
    run_gait("bo", "init", s, "--bounds", "0.1", "1.0")
    run_gait("bo", "observe", s, "--x", "0.3", "--y", "1.0")
    before = (s / "state.json").read_bytes()
    for args, msg in (
        (("--x", "1.5", "--y", "1"), "x[0] = 1.5 is outside the bounds [0.1, 1]"),
        (("--x", "0.5", "--y", "nan"), "y must be finite, got nan"),
        (("--x", "0.5", "0.6", "--y", "1"), "x must have 1 value(s)"),
    ):
        code, _, err = run_gait("bo", "observe", s, *args)
        assert code == 2 and msg in err and err.count("\n") == 1, err
        assert (s / "state.json").read_bytes() == before
    assert run_gait("bo", "init", s, "--bounds", "0", "1")[0] == 2  # never re-initialised
    assert (s / "state.json").read_bytes() == before
    (s / "state.json").write_bytes(before[: len(before) // 2])  # a damaged file
    for action in ("suggest", "status"):
        code, _, err = run_gait("bo", action, s)
        assert code == 2 and "damaged state file" in err
    code, _, err = run_gait("bo", "observe", s, "--x", "0.5", "--y", "1")
    assert code == 2 and (s / "state.json").read_bytes() == before[: len(before) // 2]
    code, _, err = run_gait("bo", "suggest", tmp_path / "nothing")
    assert code == 2 and "not a gait bo session" in err


def test_an_interrupted_write_keeps_the_previous_state(run_gait, tmp_path: Path,  # type: ignore[no-untyped-def]
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    s = tmp_path / "s"
    run_gait("bo", "init", s, "--bounds", "0.1", "1.0")
    run_gait("bo", "observe", s, "--x", "0.3", "--y", "1.0")
    before = (s / "state.json").read_bytes()

    def crash(fd: int) -> None:  # the power goes mid-write: the temp file is half done
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", crash)
    code, _, _ = run_gait("bo", "observe", s, "--x", "0.4", "--y", "2.0")
    assert code == 130
    assert (s / "state.json").read_bytes() == before
    assert sorted(p.name for p in s.iterdir()) == [".lock", "next.json", "state.json"]


_CHILD = """
import sys
from gaitdata.cli import main
session, start = sys.argv[1], int(sys.argv[2])
for k in range(start, start + 100000):
    x = 0.1 + 0.9 * ((k * 0.6180339887) % 1.0)
    assert main(["bo", "observe", session, "--x", repr(x), "--y", str(k)]) == 0
    print("done", k, flush=True)
"""


def test_sigkill_mid_session_loses_no_trial(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Kill -9 a process that observes trial after trial, at arbitrary moments (mostly while a
    state file is being written); every trial it reported done is in the state, in order."""
    s = tmp_path / "s"
    # observe also stores the next suggestion; a random search keeps that instant, so the kills
    # land in the state writes (a GP fit per trial would take most of each observe)
    cfg = tmp_path / "random.toml"
    cfg.write_text('optimizer = "random"\n')
    run_gait("bo", "init", s, "--bounds", "0.1", "1.0", "--config", cfg)
    child = tmp_path / "child.py"
    child.write_text(_CHILD)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    rng = np.random.default_rng(0)
    done = 0
    for _round in range(2):
        proc = subprocess.Popen([sys.executable, str(child), str(s), str(done)],
                                stdout=subprocess.PIPE, text=True, env=env)
        assert proc.stdout is not None
        target = done + int(rng.integers(5, 40))
        last = done - 1
        while last < target:
            line = proc.stdout.readline()
            assert line, "the child stopped early"
            if line.startswith("done"):  # (the command's own lines come in between)
                last = int(line.split()[1])
        os.kill(proc.pid, signal.SIGKILL)
        rest = proc.stdout.read()
        proc.wait()
        reported = [int(ln.split()[1]) for ln in rest.splitlines() if ln.startswith("done")]
        last = max([last, *reported])
        state = json.loads((s / "state.json").read_text())  # never damaged
        ys = [t["y"] for t in state["trials"]]
        assert ys == list(range(len(ys)))  # in order, none lost, none twice
        assert last + 1 <= len(ys) <= last + 2  # all reported ones, at most one unreported
        done = len(ys)
    code, out, _ = run_gait("bo", "status", s, "--json", "--no-plot")
    assert code == 0 and json.loads(out)["n_trials"] == done
