"""Dataset -> torch batches: ``gaitdata.torch.GaitDataset`` vs lerobot's ``LeRobotDataset``.

One dataset (written by gaitdata from a fixed seed: ``--episodes`` x ``--frames`` frames at 100 fps,
observation.state float32[6], action float32[3]) and the same arguments for both: no windows
("plain") and ``delta_timestamps`` = 10 future action steps plus 2 past states ("delta-10").
lerobot 0.4.4 runs in its own environment (.cache/lerobot-env, built by
tests/compat/make_lerobot_env.sh) as a child process: ``DataLoader(ds, batch_size=B, shuffle=True,
num_workers=0)``, ``--lerobot-batches`` batches per repeat. Ours, in this process:
``DataLoader(ds, sampler=BatchSampler(len(ds), B), batch_size=None)`` (whole batches gathered by
numpy fancy indexing) for at least ``--min-s`` seconds per repeat, and, as a named variant, the same
per-item ``DataLoader(ds, batch_size=B, shuffle=True)`` lerobot uses. Both pinned to one torch
thread. Reported: frames/s (wall) and frames per CPU-second, mean and [min, max] over
``--repeats`` repeats, and the ratio ours / lerobot's with the interval [min/max, max/min]. Before
timing, the items at the episode edges and a seeded sample are compared key by key (dtype, shape,
value) between the two; any mismatch is printed and the script exits 1.

    nice -n 10 .venv/bin/python bench/bench_loader.py [--quick]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "compat"))

CASES: dict[str, dict[str, list[float]] | None] = {
    "plain": None,
    "delta-10": {"action": [k / 100 for k in range(10)], "observation.state": [-0.01, 0.0]},
}


def write_dataset(root: Path, episodes: int, frames: int, seed: int) -> None:
    from gaitdata.lerobot import DatasetWriter, Feature

    rng = np.random.default_rng(seed)
    feats = {"observation.state": Feature("float32", (6,)), "action": Feature("float32", (3,))}
    with DatasetWriter(root, fps=100, features=feats) as w:
        for ep in range(episodes):
            w.add_episode({"observation.state": rng.normal(size=(frames, 6)).astype(np.float32),
                           "action": rng.normal(size=(frames, 3)).astype(np.float32)},
                          task=f"walk {ep % 3}")


def time_ours(ds: Any, batch_size: int, min_s: float, seed: int,
              per_item: bool) -> dict[str, float]:
    import torch

    from gaitdata.torch import BatchSampler

    if per_item:
        gen = torch.Generator().manual_seed(seed)
        loader = torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=True,
                                             num_workers=0, generator=gen)
    else:
        loader = torch.utils.data.DataLoader(ds, sampler=BatchSampler(len(ds), batch_size,
                                                                      seed=seed), batch_size=None)
    frames = 0
    t0, c0 = time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < min_s:
        for batch in loader:
            frames += len(batch["index"])
            if time.perf_counter() - t0 >= min_s:
                break
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"frames_per_s": frames / wall, "frames_per_cpu_s": frames / cpu}


def _summary(xs: list[float]) -> tuple[float, float, float]:
    return float(np.mean(xs)), float(np.min(xs)), float(np.max(xs))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--batch-size", type=int, default=256)
    ap.add_argument("--lerobot-batches", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--min-s", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="5 x 400 frames, 2 repeats")
    a = ap.parse_args()
    if a.quick:
        a.episodes, a.frames, a.repeats, a.lerobot_batches, a.min_s = 5, 400, 2, 3, 0.3
    import torch
    from torch_loader_compat import compare_items, run_lerobot_items

    from gaitdata.torch import GaitDataset

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="bench-loader-") as tmp:
        root = Path(tmp) / "ds"
        write_dataset(root, a.episodes, a.frames, a.seed)
        n = a.episodes * a.frames
        edges = sorted({e * a.frames + d for e in range(a.episodes) for d in (0, 1, a.frames - 1)})
        sample = sorted(set(edges) | set(np.random.default_rng(a.seed).choice(n, 64).tolist()))
        bench = {"batch_size": a.batch_size, "batches": a.lerobot_batches, "seed": a.seed,
                 "repeats": a.repeats}
        seen = run_lerobot_items([
            {"root": str(root), "repo_id": "local/bench", "delta_timestamps": dt,
             "episodes": None, "indices": sample, "bench": bench} for dt in CASES.values()
        ])
        print(f"dataset: {a.episodes} episodes x {a.frames} frames ({n}), batch {a.batch_size}, "
              f"{a.repeats} repeats, 1 torch thread; lerobot {a.lerobot_batches} batches/repeat")
        bad = 0
        for (case, dt), theirs in zip(CASES.items(), seen, strict=True):
            ds = GaitDataset(root, delta_timestamps=dt)
            problems = compare_items(ds, theirs, sample)
            bad += len(problems)
            for p in problems[:10]:
                print(f"MISMATCH {case}: {p}")
            print(f"\n[{case}] delta_timestamps={dt}")
            print(f"  items compared: {len(sample)}, mismatches: {len(problems)}")
            rows: dict[str, list[dict[str, float]]] = {
                "lerobot DataLoader (per item)": theirs["bench"],
                "GaitDataset + BatchSampler": [time_ours(ds, a.batch_size, a.min_s, a.seed + r,
                                                         False) for r in range(a.repeats)],
                "GaitDataset, per-item DataLoader (variant)": [
                    time_ours(ds, a.batch_size, a.min_s, a.seed + r, True)
                    for r in range(a.repeats)],
            }
            base = {k: [r[k] for r in theirs["bench"]] for k in ("frames_per_s",
                                                                 "frames_per_cpu_s")}
            for name, runs in rows.items():
                cells = []
                for k, label in (("frames_per_s", "frames/s"), ("frames_per_cpu_s",
                                                                "frames/CPU-s")):
                    xs = [r[k] for r in runs]
                    m, lo, hi = _summary(xs)
                    cell = f"{label} {m:,.0f} [{lo:,.0f}, {hi:,.0f}]"
                    if not name.startswith("lerobot"):
                        bm, blo, bhi = _summary(base[k])
                        cell += f" = {m / bm:,.0f}x [{lo / bhi:,.0f}, {hi / blo:,.0f}]"
                    cells.append(cell)
                print(f"  {name:44s} " + "; ".join(cells))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
