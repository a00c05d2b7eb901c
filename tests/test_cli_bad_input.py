"""Bad input to every command: each CLI command on malformed inputs of its own kind (trial files,
tuples, datasets, recordings, policies, configs, ``--set`` values) exits 2 with one
``gait <command>: error: ...`` line per problem, no traceback, and leaves no output behind.

Each case damages one thing of a well-formed input (a value's type, a key, a file's bytes), so a
command that lets a non-GaitDataError escape fails here by the exception itself."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Callable
from pathlib import Path

import pytest

Case = Callable[[Path], list[str]]


def _write(p: Path, text: str) -> Path:
    p.write_text(text)
    return p


def _dataset(tmp: Path, info: str) -> Path:
    d = tmp / "ds"
    (d / "meta").mkdir(parents=True)
    (d / "meta" / "info.json").write_text(info)
    return d


def _policy(tmp: Path, doc: object) -> Path:
    d = tmp / "pol"
    d.mkdir()
    (d / "policy.json").write_text(json.dumps(doc))
    return d


def _sqlite_without_topics(tmp: Path) -> Path:
    p = tmp / "wrong.db3"
    con = sqlite3.connect(p)
    con.execute("CREATE TABLE messages (id INTEGER, topic_id INTEGER, timestamp INTEGER, "
                "data BLOB)")
    con.commit()
    con.close()
    return p


def _bo_session(tmp: Path, trials: object) -> Path:
    from gaitdata.cli import main

    s = tmp / "sess"
    assert main(["bo", "init", str(s), "--bounds", "0.1", "1.0"]) == 0
    doc = json.loads((s / "state.json").read_text())
    doc["trials"] = trials
    (s / "state.json").write_text(json.dumps(doc))
    return s


CASES: dict[str, tuple[Case, str]] = {
    # info / cycles: datasets
    "info-not-json": (lambda t: ["info", str(_dataset(t, "{bad"))], "not valid JSON"),
    "info-a-file": (lambda t: ["info", str(_write(t / "x.csv", "a\n1\n"))], "no dataset there"),
    "info-wrong-types": (lambda t: ["info", str(_dataset(t, '{"fps": "x", "features": 3}'))],
                         "info.json"),
    "cycles-not-json": (lambda t: ["cycles", str(_dataset(t, "[1, 2"))], "not valid JSON"),
    # inspect: recordings
    "inspect-mcap-bytes": (lambda t: ["inspect", str(_write(t / "x.mcap", "not a bag"))],
                           "cannot read MCAP"),
    "inspect-db3-bytes": (lambda t: ["inspect", str(_write(t / "x.db3", "garbage"))],
                          "not a readable rosbag2 sqlite3"),
    "inspect-db3-no-topics": (lambda t: ["inspect", str(_sqlite_without_topics(t))],
                              "missing"),
    "inspect-mat-bytes": (lambda t: ["inspect", str(_write(t / "x.mat", "MATLAB 5.0 junk"))],
                          "x.mat"),
    # ingest: mappings with wrong types, unknown keys
    "ingest-fps-text": (lambda t: ["ingest", str(_write(t / "a.csv", "t,x\n0,1\n")), "--mapping",
                                   str(_write(t / "m.toml", 'fps = "fast"\n')), "--out",
                                   str(t / "out")], "fps"),
    "ingest-source-int": (lambda t: ["ingest", str(_write(t / "a.csv", "t,x\n0,1\n")), "--mapping",
                                     str(_write(t / "m.toml", "fps = 100\n[features.x]\n"
                                                "source = 1\n")), "--out", str(t / "out")],
                          "features.x"),
    # tuples: configs
    "tuples-toml-syntax": (lambda t: ["tuples", str(_dataset(t, "{}")), "--config",
                                      str(_write(t / "c.toml", "[[[")), "--out",
                                      str(t / "out.parquet")], "not valid TOML"),
    "tuples-problem-int": (lambda t: ["tuples", str(_dataset(t, "{}")), "--config",
                                      str(_write(t / "c.toml", "problem = 5\n")), "--out",
                                      str(t / "out.parquet")], "problem must be"),
    # fit: trial files, tuples, configs
    "fit-gp-text-subject": (lambda t: ["fit", "gp", str(_write(
        t / "trials.csv", "subject,trial,param.lambda,outcome.score\np07,1,0.5,3.0\n")),
        "--out", str(t / "out")], "subject"),
    "fit-gp-text-param": (lambda t: ["fit", "gp", str(_write(
        t / "trials.csv", "subject,trial,param.lambda,outcome.score\n1,1,abc,3.0\n")),
        "--out", str(t / "out")], "param.lambda must hold numbers"),
    "fit-gp-no-columns": (lambda t: ["fit", "gp", str(_write(t / "trials.csv", "a,b\n1,2\n")),
                                     "--out", str(t / "out")], "param.<name>"),
    "fit-pi-bad-parquet": (lambda t: ["fit", "pi", str(_write(t / "x.parquet", "garbage")),
                                      "--out", str(t / "out")], "not a readable parquet"),
    "fit-unknown-learner": (lambda t: ["fit", "nosuch", str(t), "--out", str(t / "out")],
                            "unknown learner"),
    "fit-config-syntax": (lambda t: ["fit", "gp", str(_write(t / "trials.csv", "a\n1\n")),
                                     "--config", str(_write(t / "c.toml", "x = [")), "--out",
                                     str(t / "out")], "not valid TOML"),
    # bo: session state
    "bo-state-not-json": (lambda t: ["bo", "status", str(_write(
        (t / "s").mkdir() or t / "s" / "state.json", '{"x":').parent)], "not valid JSON"),
    "bo-x-outside": (lambda t: ["bo", "observe", str(_bo_session(t, [])), "--x", "5", "--y", "1"],
                     "outside the bounds"),
    "bo-bounds-reversed": (lambda t: ["bo", "init", str(t / "s"), "--bounds", "1", "0.1"],
                           "bounds"),
    "bo-config-type": (lambda t: ["bo", "init", str(t / "s"), "--bounds", "0.1", "1", "--config",
                                  str(_write(t / "c.toml", 'n_initial = "six"\n'))],
                       "n_initial"),
    "bo-trials-wrong-type": (lambda t: ["bo", "status", str(_bo_session(t, [{"x": "a"}]))],
                             "state.json"),
    # simulate: --set values
    "simulate-unknown-set": (lambda t: ["simulate", "knee-fsm", "--out", str(t / "s.mcap"),
                                        "--set", "nosuch=1"], "unknown option 'nosuch'"),
    "simulate-cadence-text": (lambda t: ["simulate", "knee-fsm", "--out", str(t / "s.mcap"),
                                         "--set", "cadence=abc"], "cadence"),
    "simulate-noise-negative": (lambda t: ["simulate", "knee-fsm", "--out", str(t / "s.mcap"),
                                           "--set", "noise=-1"], "noise"),
    "simulate-set-no-value": (lambda t: ["simulate", "knee-fsm", "--out", str(t / "s.mcap"),
                                         "--set", "cadence"], "expected key=value"),
    # replay: policies, simulator configs
    "replay-foreign-policy": (lambda t: ["replay", str(_policy(t, {"kind": 3})), "--sim",
                                         "knee-fsm"], "not a gaitdata policy"),
    "replay-policy-version": (lambda t: ["replay", str(_policy(
        t, {"format": "gaitdata.policy", "learner": "qpi"})), "--sim", "knee-fsm"],
        "format version"),
    "replay-unknown-sim": (lambda t: ["replay", str(_policy(t, {})), "--sim", "nosuch"],
                           "unknown simulator"),
    "replay-sim-config": (lambda t: ["replay", str(_policy(t, {})), "--sim", "knee-fsm",
                                     "--sim-config", str(_write(t / "c.toml", "a = ]"))],
                          "not valid TOML"),
    # demo: --set values
    "demo-unknown-set": (lambda t: ["demo", "knee-fsm", "--out", str(t / "d"), "--set",
                                    "nosuch=1"], "unknown option 'nosuch'"),
    "demo-negative": (lambda t: ["demo", "knee-fsm", "--out", str(t / "d"), "--set",
                                 "episodes=-3"], "episodes must be"),
    "demo-nan": (lambda t: ["demo", "knee-fsm", "--out", str(t / "d"), "--set", "sessions=nan"],
                 "sessions must be"),
    "demo-text": (lambda t: ["demo", "hip-lift", "--out", str(t / "d"), "--set", "cycles=abc"],
                  "cycles must be"),
}

COMMANDS = {"info", "inspect", "ingest", "cycles", "tuples", "fit", "bo", "simulate", "replay",
            "demo"}


def test_every_command_has_bad_input_cases() -> None:
    assert {name.split("-")[0] for name in CASES} == COMMANDS


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_exits_2_with_one_line_per_problem(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from gaitdata.cli import main

    build, expected = CASES[case]
    args = build(tmp_path)
    capsys.readouterr()
    before = set(tmp_path.rglob("*"))
    status = main(args)
    out, err = capsys.readouterr()
    assert status == 2, f"{args}: exit {status}\n{out}\n{err}"
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    command = args[0]
    assert lines, err
    assert all(ln.startswith(f"gait {command}") and ": error: " in ln for ln in lines), err
    assert expected in err
    # (a bo session's .lock is its advisory lock file, there for every command on the session)
    after = {p for p in tmp_path.rglob("*") if p.name != ".lock"}
    assert after == before, "a refused command left files behind"


def test_two_problems_are_two_lines(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from gaitdata.cli import main

    src = _write(tmp_path / "a.csv", "t,x\n0,1\n")
    mapping = _write(tmp_path / "m.toml", 'fps = "fast"\n[features.x]\nsource = 1\n')
    assert main(["ingest", str(src), "--mapping", str(mapping), "--out", str(tmp_path / "o")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and "fps" in lines[0] and "features.x.source" in lines[1]
    assert not (tmp_path / "o").exists()
