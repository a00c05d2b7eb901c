"""``gait evaluate`` on a logged linear-Gaussian system written as a LeRobot dataset: the FQE, PDIS
and DR intervals cover the policy's value computed independently by Monte-Carlo roll-outs of the
same system; uncovered actions exit 2 with the support overlap."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gaitdata.frames import Frames
from gaitdata.lerobot import DatasetWriter, Feature
from learners import GMR
from replay.validation.logged import LOGGING_LOG_PROB

GAMMA = 0.8
SIGMA_B = 0.6  # logging policy a ~ N(0, 0.6²)
SIGMA_T = 0.3  # the evaluated policy's width


def _step(s: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """s' = 0.5 s + a, cost s² + a²."""
    return 0.5 * s + a, s * s + a * a


def _write(root: Path, episodes: int = 60, horizon: int = 30, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    feats = {
        "observation.state": Feature("float64", (1,), ["s"], extra={"unit": ["1"]}),
        "action": Feature("float64", (1,), ["a"], extra={"unit": ["1"]}),
        "next.reward": Feature("float64", (1,), ["reward"], extra={"unit": ["1"]}),
        LOGGING_LOG_PROB: Feature("float64", (1,), ["log_prob"], extra={"unit": ["1"]}),
    }
    with DatasetWriter(root, fps=1, features=feats, robot_type="toy") as w:
        for _ in range(episodes):
            s = np.array([rng.normal()])
            rows: dict[str, list[Any]] = {k: [] for k in feats}
            for _t in range(horizon):
                a = rng.normal(0.0, SIGMA_B, 1)
                nxt, c = _step(s, a)
                rows["observation.state"].append(s.copy())
                rows["action"].append(a)
                rows["next.reward"].append(-c)
                rows[LOGGING_LOG_PROB].append(
                    -0.5 * (a / SIGMA_B) ** 2 - math.log(SIGMA_B * math.sqrt(2 * math.pi))
                )
                s = nxt
            w.add_episode({k: np.array(v) for k, v in rows.items()}, task="toy")
    return root


@pytest.fixture(scope="module")
def logged(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Any]:
    tmp = tmp_path_factory.mktemp("ope")
    root = _write(tmp / "logged")
    from gaitdata.lerobot import Dataset

    ds = Dataset.open(root)
    x = ds.to_numpy("observation.state").reshape(-1, 1)
    y = ds.to_numpy("action").reshape(-1, 1)
    pol = GMR(n_components=1, seed=0).fit(Frames(x, y, ["s"], ["a"]))
    pol.save(tmp / "policy")
    return root, tmp / "policy", pol


def _monte_carlo_value(pol: Any, s0: np.ndarray, horizon: int, reps: int = 400) -> float:
    rng = np.random.default_rng(99)
    s = np.repeat(s0, reps)[:, None]
    total = np.zeros(len(s))
    for t in range(horizon):
        a = np.asarray(pol.predict(s)).reshape(-1, 1) + rng.normal(0, SIGMA_T, s.shape)
        s, c = _step(s, a)
        total += GAMMA**t * c[:, 0]
    return float(total.mean())


def test_evaluate_covers_the_monte_carlo_value(logged: tuple[Path, Path, Any], run_gait,
                                               tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    root, policy, pol = logged
    status, out, err = run_gait("evaluate", policy, root, "--gamma", GAMMA, "--target-std",
                                SIGMA_T, "--boot", 100, "--json", "--report", tmp_path / "r")
    assert status == 0, err
    doc = json.loads(out)
    from gaitdata.lerobot import Dataset

    ds = Dataset.open(root)
    s = ds.to_numpy("observation.state").reshape(-1)
    starts = [ds.episode_bounds(e)[0] for e in range(ds.num_episodes)]
    truth = _monte_carlo_value(pol, s[starts], 30)
    assert doc["behaviour_policy"].startswith("known")
    for key in ("fqe", "dr", "pdis"):
        assert doc[key]["low"] <= truth <= doc[key]["high"], (key, doc[key], truth)
    assert doc["support_overlap"] > 0.95
    assert (tmp_path / "r" / "report.md").read_text().startswith("# Off-policy evaluation")


def test_evaluate_exits_2_when_the_logs_do_not_cover_the_policy(
        logged: tuple[Path, Path, Any], run_gait) -> None:  # type: ignore[no-untyped-def]
    root, policy, _ = logged
    # a policy 10x wider than the logging policy: most of its actions were never logged
    status, _, err = run_gait("evaluate", policy, root, "--target-std", 6.0, "--boot", 5)
    assert status == 2
    assert "support overlap" in err and "%" in err and "Traceback" not in err
    status, _, err = run_gait("evaluate", policy, root, "--gamma", 2, "--boot", 0)
    assert status == 2 and "--gamma" in err and "--boot" in err


def test_cost_from_the_problem_stage_cost_hook(tmp_path: Path) -> None:
    """A dataset with the ankle problem's action names and no cost column: the cost of each frame
    is the problem's eq. 6 stage cost of the next logged state (the last frame is left out)."""
    from replay.systems.ankle_aan.problem import ACTION_NAMES, STATE_NAMES, stride_cost
    from replay.validation.logged import transitions_from_dataset

    rng = np.random.default_rng(0)
    feats = {
        "observation.state": Feature("float64", (3,), list(STATE_NAMES)),
        "action": Feature("float64", (1,), list(ACTION_NAMES)),
    }
    states = [rng.normal(0, 0.02, (5, 3)), rng.normal(0, 0.02, (4, 3))]
    with DatasetWriter(tmp_path / "a", fps=1, features=feats, robot_type="toy") as w:
        for s in states:
            w.add_episode({"observation.state": s, "action": rng.uniform(0, 0.3, (len(s), 1))},
                          task="walk")
    data, info = transitions_from_dataset(tmp_path / "a")
    assert "ankle-aan" in info["cost"]
    want = np.concatenate([stride_cost(s[1:]) for s in states])
    assert data.cost == pytest.approx(want)
    assert len(data.obs) == 4 + 3 and data.n_episodes == 2
