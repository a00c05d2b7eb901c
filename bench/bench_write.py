"""Dataset writing: gaitdata's pyarrow writer vs lerobot's create/add_frame/save_episode/finalize.

Both write the same frames (observation.state float32[6], action float32[3], one task per episode,
generated from one seed) side by side in one run. lerobot runs in its own environment
(.cache/lerobot-env, built by tests/compat/make_lerobot_env.sh) as a child process of this script.
We report frames per CPU-second (process CPU time, so the number does not depend on how busy the
shared machine is) and wall time; the ratio is ours / lerobot's.

lerobot writes ~1,000 frames per CPU-second, so its 10 x 60,000-frame case would take ~10 min: by
default it is measured on the first ``--lerobot-episodes`` episodes (1) of that case and the output
says so. ``--quick`` runs a smaller variant (3 x 2,000 and 2 x 6,000 frames).

    .venv/bin/python bench/bench_write.py [--quick] [--lerobot-episodes N]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
STATE_DIM, ACTION_DIM = 6, 3


def make_episode(seed: int, ep: int, n: int) -> dict[str, Any]:
    """Deterministic frames of one episode (numpy only: also runs in the lerobot env)."""
    import numpy as np

    rng = np.random.default_rng([seed, ep])
    t = np.arange(n)[:, None] / 1000.0
    state = np.sin(2 * np.pi * (0.9 + 0.1 * np.arange(STATE_DIM)) * t) + 0.01 * rng.standard_normal(
        (n, STATE_DIM))
    action = np.cos(2 * np.pi * t + np.arange(ACTION_DIM)) + 0.01 * rng.standard_normal(
        (n, ACTION_DIM))
    return {"observation.state": state.astype(np.float32), "action": action.astype(np.float32)}


def task_of(ep: int) -> str:
    return "level walking" if ep % 2 == 0 else "stairs ascent"


# ---------------------------------------------------------------- lerobot side (child process)
def lerobot_child(config_path: str, out_path: str) -> int:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset  # type: ignore[import-not-found]

    cfg = json.loads(Path(config_path).read_text())
    features = {
        "observation.state": {"dtype": "float32", "shape": (STATE_DIM,), "names": None},
        "action": {"dtype": "float32", "shape": (ACTION_DIM,), "names": None},
    }
    episodes = [make_episode(cfg["seed"], e, cfg["frames"]) for e in range(cfg["episodes"])]
    root = Path(cfg["root"])
    wall0, cpu0 = time.perf_counter(), time.process_time()
    ds = LeRobotDataset.create("bench/lerobot", fps=cfg["fps"], features=features, root=root,
                               use_videos=False)
    for e, data in enumerate(episodes):
        state, action = data["observation.state"], data["action"]
        task = task_of(e)
        for i in range(len(state)):
            ds.add_frame({"observation.state": state[i], "action": action[i], "task": task})
        ds.save_episode()
    ds.finalize()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    Path(out_path).write_text(json.dumps({"wall_s": wall, "cpu_s": cpu,
                                          "frames": cfg["episodes"] * cfg["frames"]}))
    return 0


def run_lerobot(tmp: Path, *, episodes: int, frames: int, fps: int, seed: int) -> dict[str, Any]:
    sys.path.insert(0, str(REPO / "tests" / "compat"))
    from lerobot_compat import ensure_lerobot_env

    python = ensure_lerobot_env()
    cfg, out = tmp / "lerobot_cfg.json", tmp / "lerobot_out.json"
    root = tmp / f"lerobot-{episodes}x{frames}"
    cfg.write_text(json.dumps({"root": str(root), "episodes": episodes, "frames": frames,
                               "fps": fps, "seed": seed}))
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(tmp),
           "HF_HUB_OFFLINE": "1", "HF_HOME": str(tmp / "hf"),
           "HF_LEROBOT_HOME": str(tmp / "lerobot"), "TQDM_DISABLE": "1",
           "HF_DATASETS_DISABLE_PROGRESS_BARS": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([str(python), __file__, "--lerobot-child", str(cfg), str(out)],
                          env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"lerobot child failed:\n{proc.stderr[-3000:]}")
    result: dict[str, Any] = json.loads(out.read_text())
    shutil.rmtree(root, ignore_errors=True)
    return result


# ---------------------------------------------------------------- gaitdata side
def run_ours(tmp: Path, *, episodes: int, frames: int, fps: int, seed: int,
             repeats: int = 3) -> dict[str, Any]:
    from gaitdata.lerobot import DatasetWriter, Feature

    features = {
        "observation.state": Feature("float32", (STATE_DIM,)),
        "action": Feature("float32", (ACTION_DIM,)),
    }
    data = [make_episode(seed, e, frames) for e in range(episodes)]
    best: dict[str, Any] | None = None
    for r in range(repeats):
        root = tmp / f"ours-{episodes}x{frames}-{r}"
        wall0, cpu0 = time.perf_counter(), time.process_time()
        with DatasetWriter(root, fps=fps, features=features) as w:
            for e, d in enumerate(data):
                w.add_episode(d, task=task_of(e))
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        shutil.rmtree(root)
        if best is None or cpu < best["cpu_s"]:
            best = {"wall_s": wall, "cpu_s": cpu, "frames": episodes * frames}
    assert best is not None
    return best


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--quick", action="store_true", help="smaller variant (a few seconds)")
    p.add_argument("--lerobot-episodes", type=int, default=1,
                   help="episodes of the 1 kHz case that lerobot writes (default 1 of 10)")
    p.add_argument("--lerobot-child", nargs=2, metavar=("CONFIG", "OUT"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.lerobot_child:
        return lerobot_child(*args.lerobot_child)

    cases = [("3 x 2,000 @ 100 Hz", 3, 2000, 100, 3)]
    if args.quick:
        cases.append(("2 x 6,000 @ 1 kHz", 2, 6000, 1000, min(args.lerobot_episodes, 2)))
    else:
        cases.append(("10 x 60,000 @ 1 kHz", 10, 60000, 1000, min(args.lerobot_episodes, 10)))
    print("dataset writing: gaitdata (pyarrow) vs lerobot 0.4.4 "
          "create/add_frame/save_episode/finalize; frames per CPU-second")
    print(f"{'case':<22}{'gaitdata f/cpu-s':>18}{'(wall s)':>10}{'lerobot f/cpu-s':>18}"
          f"{'(wall s)':>10}{'ratio':>9}  note")
    ok = True
    with tempfile.TemporaryDirectory(prefix="bench-write-") as tmp_s:
        tmp = Path(tmp_s)
        for label, eps, frames, fps, le_eps in cases:
            ours = run_ours(tmp, episodes=eps, frames=frames, fps=fps, seed=0)
            theirs = run_lerobot(tmp, episodes=le_eps, frames=frames, fps=fps, seed=0)
            o = ours["frames"] / ours["cpu_s"]
            t = theirs["frames"] / theirs["cpu_s"]
            note = "" if le_eps == eps else f"lerobot measured on {le_eps} of {eps} episodes"
            print(f"{label:<22}{o:>18,.0f}{ours['wall_s']:>10.2f}{t:>18,.0f}"
                  f"{theirs['wall_s']:>10.2f}{o / t:>8.0f}x  {note}")
            ok &= o / t >= 100
    print("target >= 100x:", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
