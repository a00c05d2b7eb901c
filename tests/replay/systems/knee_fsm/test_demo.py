"""`gait demo` end to end at small sizes, and open-loop replay on the dataset the demo ingested.

One demo run (module fixture) feeds every test: simulate -> MCAP bag -> ingest -> segment ->
tuples -> fit -> validate -> report.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.tuples import TupleSet
from replay.logged import open_loop
from replay.systems.knee_fsm.demo import DemoResult, recipe_path, run_demo
from replay.systems.knee_fsm.problem import ACTION_NAMES


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[DemoResult, Path, list[str]]:
    out = tmp_path_factory.mktemp("demo") / "out"
    lines: list[str] = []
    res = run_demo(
        out,
        seed=0,
        sessions=4,  # the quick demo's data (48 tuples per phase); see MODEL_POLICY on less
        session_updates=12,
        episodes=2,
        updates=10,  # the paper's deadline: the starts are the paper-like ones (up to ~6°)
        hold_updates=2,
        log=lines.append,
    )
    return res, out, lines


def test_demo_runs_every_stage_and_writes_the_report(
    demo: tuple[DemoResult, Path, list[str]],
) -> None:
    res, out, lines = demo
    stages = ["simulate", "ingest", "segment", "tuples", "fit", "validate", "report"]
    assert list(res.timings_s) == stages
    for i, name in enumerate(stages, 1):
        assert any(line.startswith(f"[{i}/7] {name}") and line.endswith(" s)") for line in lines)
    assert res.status == 0
    # the paper's result at small size: the fitted policy passes every gate from unseen starts
    assert res.report.passed, "\n".join(res.report.summary_lines())
    for k in ("json", "markdown", "errors", "impedance", "knee"):
        p = res.paths[f"report.{k}"]
        assert p.is_file() and p.parent == out / "report"
        assert any(str(p) in line for line in lines)  # the summary prints every path
    d = json.loads(res.paths["report.json"].read_text())
    assert isinstance(d["passed"], bool) and len(d["gates"]) == 7
    assert d["policy"]["sha256"] and d["config"]["demo"]["validation_seed"] == 1
    assert len(d["dataset"]["sha256"]) == 64 and d["dataset"]["path"] == str(out / "dataset")
    assert d["config"]["episodes"] == 2 and d["config"]["total_updates"] == 12
    dist = d["config"]["demo"]["initial_sets_min_distance_to_training"]
    assert dist is None or dist > 0  # the validation starts were never logged in training
    demo_cfg = d["config"]["demo"]
    assert demo_cfg["training_subjects"] == [0, 1, 2, 3] and demo_cfg["subject"] == 0
    assert demo_cfg["policy"]["safe_range_projection"] is True
    assert d["summary"]["policy"]["projection"] == "safe_range"
    q_hat = "identified increment model (evaluation='model')"
    assert d["summary"]["policy"]["q_estimate"] == q_hat
    assert any(line == f"  the policy's Q-hat: {q_hat}" for line in lines)
    assert f"The policy's Q̂: {q_hat}." in res.paths["report.markdown"].read_text()
    pol_cfg = json.loads((out / "policy" / "policy.json").read_text())["config"]
    assert set(pol_cfg["safe_range"]) == {"STF", "STE", "SWF", "SWE"}
    # the default design (MODEL_POLICY) is in the artifact's config and in the report
    base_cfg = pol_cfg["base"]["config"]
    assert base_cfg["gamma"] == 0.8 == demo_cfg["policy"]["gamma"]
    assert base_cfg["evaluation"] == "model" == demo_cfg["policy"]["evaluation"]
    assert base_cfg["model"] == "increment" and base_cfg["Rx"] == [10.0, 10.0]
    assert demo_cfg["policy"]["Rx"] == [10.0, 10.0]
    assert pol_cfg["phase_params"] is None and demo_cfg["policy"]["design"] == "model"
    assert any("identified model (increment)" in line for line in lines)
    # the paper-like starts: the initial |peak errors| reported beside the paper's
    cmp = demo_cfg["peak_error_vs_paper"]
    assert cmp["SWF"]["paper_initial_deg"] == [4.92, 3.78]
    for i, p in enumerate(("STF", "STE", "SWF", "SWE")):
        got = [ep["initial_state"][2 * i] for ep in d["episodes"]]
        assert cmp[p]["initial_deg"][0] == pytest.approx(float(np.degrees(np.mean(np.abs(got)))))
    assert any(line.startswith("  SWF: ") and "(paper 4.9 ± 3.8°" in line for line in lines)
    assert (out / "dataset" / "meta" / "info.json").is_file()
    assert (out / "policy" / "policy.json").is_file()
    tup = TupleSet.load(out / "tuples.parquet")
    assert tup.phases == ["STF", "STE", "SWF", "SWE"]
    assert np.count_nonzero(np.abs(tup.u).sum(axis=1)) > len(tup) // 2  # exploration was logged
    bags = [p for p in res.paths["recording"].rglob("*.mcap")] or [res.paths["recording"]]
    assert bags[0].read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_demo_refuses_a_foreign_folder_and_reruns_its_own(tmp_path: Path) -> None:
    (tmp_path / "dataset").mkdir()
    with pytest.raises(ConfigError, match="not a demo folder"):
        run_demo(tmp_path, log=lambda s: None)
    assert (tmp_path / "dataset").is_dir()  # untouched


def test_recipe_is_found_and_packaged_copy_matches() -> None:
    p = recipe_path()
    assert p.is_file() and "observation.state" in p.read_text()
    from importlib import resources

    shipped = resources.files("gaitdata").joinpath("data/knee-fsm-sim.toml")
    repo = Path(__file__).resolve().parents[4] / "datasets" / "knee-fsm-sim" / "mapping.toml"
    assert shipped.read_text() == repo.read_text(), "refresh gaitdata/data/knee-fsm-sim.toml"


class _LoggedReplay:
    def __init__(self, x8: NDArray[np.float64], u12: NDArray[np.float64]) -> None:
        self.table = {r.tobytes(): a for r, a in zip(x8, u12, strict=True)}

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.stack([self.table[r.tobytes()] for r in np.ascontiguousarray(x)])


def test_open_loop_on_the_demo_dataset(demo: tuple[DemoResult, Path, list[str]]) -> None:
    _, out, _ = demo
    rep = open_loop(out / "policy", out / "dataset")
    assert rep.mode == "cycle" and rep.action_names == list(ACTION_NAMES)
    assert rep.n_samples > 0 and [g.name for g in rep.gates] == ["finite", "action_bounds"]
    assert rep.passed  # the fitted policy's actions are finite and inside Table I
    assert all(np.isfinite(m["mae"]) for m in rep.metrics.values())
    # replaying the logged action on the same windows gives exactly zero error
    from gaitdata.lerobot import Dataset
    from gaitdata.tuples import extract
    from replay.systems.knee_fsm.tuples import DEFAULT_KNEE_TUPLES, cycle_arrays

    x8, u12, _ = cycle_arrays(extract(Dataset.open(out / "dataset"), DEFAULT_KNEE_TUPLES))
    zero = open_loop(_LoggedReplay(x8, u12), out / "dataset")
    assert zero.n_samples == rep.n_samples == len(x8)
    assert all(m["max_abs_error"] == 0.0 for m in zero.metrics.values())


def test_gait_replay_dataset_cli(
    run_gait: Any, demo: tuple[DemoResult, Path, list[str]], tmp_path: Path
) -> None:
    _, out, _ = demo
    status, stdout, _ = run_gait(
        "replay", out / "policy", "--dataset", out / "dataset", "--report", tmp_path / "ol"
    )
    assert status == 0 and "open-loop replay (cycle mode)" in stdout
    d = json.loads((tmp_path / "ol" / "report.json").read_text())
    assert d["dataset"]["sha256"] and d["kind"] == "open_loop"


def test_gait_replay_subject_range_walks_unseen_people(
    run_gait: Any, demo: tuple[DemoResult, Path, list[str]]
) -> None:
    """--subject FIRST-LAST: episode i walks FIRST + i (the issue's unseen cohort, 100-129)."""
    _, out, _ = demo
    status, stdout, err = run_gait(
        "replay", out / "policy", "--sim", "knee-fsm", "--subject", "100-102", "--episodes", "3",
        "--updates", "2", "--hold-updates", "0", "--spread", "1.0", "--json",
    )
    d = json.loads(stdout)
    # 2 updates from spread-1.0 starts are too few to settle: exit 1, convergence alone fails
    # (episodes 1 and 2 still ~3.3° off at the deadline); every safety gate passes
    assert status == 1, err
    assert [g["name"] for g in d["gates"] if not g["passed"]] == ["convergence"]
    assert {v["episode"] for g in d["gates"] for v in g["violations"]} == {1, 2}
    assert [ep["subject"] for ep in d["episodes"]] == [100, 101, 102]


def test_gait_demo_bad_input_exits_2(run_gait: Any, tmp_path: Path) -> None:
    status, _, err = run_gait("demo", "--out", tmp_path / "d", "--episodes", "0")
    assert status == 2 and "--episodes" in err and not (tmp_path / "d").exists()
    (tmp_path / "f").write_text("x")
    status, _, err = run_gait("demo", "--out", tmp_path / "f")
    assert status == 2 and "is a file" in err


def test_knee_demo_policy_and_sessions_options_are_checked(tmp_path: Path) -> None:
    from replay.systems.knee_fsm.demo import (
        DURATION_POLICY,
        LSTDQ_POLICY,
        MODEL_POLICY,
        PAPER_POLICY,
        POLICIES,
        knee_demo,
    )

    assert POLICIES == {
        "paper": PAPER_POLICY,
        "lstdq": LSTDQ_POLICY,
        "duration": DURATION_POLICY,
        "model": MODEL_POLICY,
    }
    assert PAPER_POLICY["evaluation"] == "residual"  # eq. (15), the paper's Sec. III-B
    with pytest.raises(ConfigError) as info:
        knee_demo(
            tmp_path / "d",
            seed=0,
            quick=True,
            options={"policy": "fast", "sessions": 0},
            log=lambda _: None,
        )
    problems = info.value.problems
    want = "policy must be one of default, duration, lstdq, model, paper, got 'fast'"
    assert any(want in p for p in problems)
    assert any("sessions must be an integer >= 1" in p for p in problems)
    assert not (tmp_path / "d").exists()
    with pytest.raises(ConfigError, match="gait demo: policy 'fast'"):
        run_demo(tmp_path / "e", policy="fast")
