"""``gaitdata.torch.GaitDataset`` items equal the real ``LeRobotDataset``'s, in lerobot 0.4.4 and
in the current release (each in its environment, ``lerobot_compat.ENVS``; the newest only where a
Python >= 3.12 exists, see test_lerobot_compat.test_newest_lerobot_is_checked_or_says_why).

The same dataset (written by gaitdata: float32, float64, int64 and bool features, three episodes)
and the same ``delta_timestamps`` (past and future windows that leave the episode at both ends,
a window on ``timestamp``) are loaded by both; every key, dtype, shape and value of the items at
the episode edges and a seeded sample of the rest is compared exactly, also with an episode subset.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from lerobot_compat import AVAILABLE_ENVS, ENVS
from torch_loader_compat import compare_items, run_lerobot_items

from gaitdata.lerobot import DatasetWriter, Feature
from gaitdata.torch import GaitDataset

FPS = 50
DELTA = {
    "observation.state": [-0.1, -0.04, -0.02, 0.0],
    "action": [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.12, 0.14, 0.16, 0.18],
    "timestamp": [-0.02, 0.0],
    "contact": [0.0, 0.02],
}


def _write(root: Path) -> None:
    feats = {
        "observation.state": Feature("float32", (3,), names=["q_rad", "dq_rad_s", "load_n"]),
        "action": Feature("float64", (1,), names=["torque_nm"]),
        "fsm_state": Feature("int64", (1,)),
        "contact": Feature("bool", (2,), names=["heel", "toe"]),
    }
    rng = np.random.default_rng(7)
    with DatasetWriter(root, fps=FPS, features=feats) as w:
        for ep, (n, task) in enumerate([(23, "walk"), (4, "stairs up"), (31, "walk")]):
            w.add_episode({
                "observation.state": rng.normal(size=(n, 3)).astype(np.float32),
                "action": rng.normal(size=n) * 30.0 + ep,
                "fsm_state": rng.integers(0, 4, size=n),
                "contact": rng.random((n, 2)) < 0.5,
            }, task=task)


@pytest.mark.parametrize("env_name", AVAILABLE_ENVS)
def test_items_equal_lerobot(tmp_path: Path, env_name: str) -> None:
    root = tmp_path / "ds"
    _write(root)
    full = GaitDataset(root, delta_timestamps=DELTA)
    sub = GaitDataset(root, delta_timestamps=DELTA, episodes=[0, 2])
    picked = np.random.default_rng(0).choice(len(full), size=12, replace=False).tolist()
    idx_full = sorted({0, 1, 4, 22, 23, 24, 26, 27, 28, len(full) - 1, *picked})
    idx_sub = sorted({0, 22, 23, 24, len(sub) - 1})
    seen = run_lerobot_items([
        {"root": str(root), "repo_id": "local/ds", "delta_timestamps": DELTA,
         "episodes": None, "indices": idx_full},
        {"root": str(root), "repo_id": "local/ds", "delta_timestamps": DELTA,
         "episodes": [0, 2], "indices": idx_sub},
        {"root": str(root), "repo_id": "local/ds", "delta_timestamps": None,
         "episodes": None, "indices": [0, 30]},
    ], ENVS[env_name])
    problems = compare_items(full, seen[0], idx_full)
    problems += compare_items(sub, seen[1], idx_sub)
    problems += compare_items(GaitDataset(root), seen[2], [0, 30])
    assert problems == []
    # the comparison saw the windows leave the episodes (pads on both sides)
    pads = [it["action"]["value"] for it in seen[0]["items"]]
    assert len(pads) == len(idx_full)
    assert any(any(v["value"]) for it in seen[0]["items"] for k, v in it.items()
               if k == "observation.state_is_pad")
    assert any(any(v["value"]) for it in seen[0]["items"] for k, v in it.items()
               if k == "action_is_pad")
