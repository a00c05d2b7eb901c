"""Child script run with the lerobot-env python: items and DataLoader speed of ``LeRobotDataset``.

Usage: python lerobot_items.py REQUEST.json OUTPUT.json
REQUEST: [{"root", "repo_id", "delta_timestamps": {...} | null, "episodes": [...] | null,
           "indices": [i, ...],                      # items to dump
           "bench": {"batch_size", "batches", "seed", "repeats"} | null}, ...]
OUTPUT:  [{"len", "items": [{key: {"dtype", "shape", "value"} | str}], "bench": [{"frames",
           "wall_s", "cpu_s", "frames_per_s", "frames_per_cpu_s"} per repeat]}
          | {"error", "traceback"}, ...]
Standard library + lerobot only (it runs outside the gaitdata venv); torch pinned to 1 thread.
"""

from __future__ import annotations

import json
import sys
import time
import traceback


def encode(v):
    if isinstance(v, str):
        return v
    if hasattr(v, "tolist"):
        return {"dtype": str(v.dtype), "shape": list(v.shape), "value": v.tolist()}
    return {"dtype": type(v).__name__, "shape": None, "value": v}


def _time_loader(ds, bench: dict, repeat: int) -> dict:
    """Frames per second (wall and process CPU) of ``batches`` shuffled DataLoader batches."""
    import torch

    bs, want = int(bench["batch_size"]), int(bench["batches"])
    gen = torch.Generator().manual_seed(int(bench["seed"]) + repeat)
    loader = torch.utils.data.DataLoader(ds, batch_size=bs, shuffle=True, num_workers=0,
                                         generator=gen)
    frames, batches = 0, 0
    t0, c0 = time.perf_counter(), time.process_time()
    while batches < want:
        for batch in loader:
            frames += len(batch["index"])
            batches += 1
            if batches >= want:
                break
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"frames": frames, "wall_s": wall, "cpu_s": cpu, "frames_per_s": frames / wall,
            "frames_per_cpu_s": frames / cpu}


def run(req: dict) -> dict:
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    torch.set_num_threads(1)
    ds = LeRobotDataset(req["repo_id"], root=req["root"], episodes=req.get("episodes"),
                        delta_timestamps=req.get("delta_timestamps"))
    out: dict = {"len": len(ds), "items": []}
    for i in req.get("indices", []):
        item = ds[i]
        out["items"].append({k: encode(v) for k, v in item.items()})
    bench = req.get("bench")
    if bench:
        out["bench"] = [_time_loader(ds, bench, r) for r in range(int(bench.get("repeats", 1)))]
    return out


def main() -> None:
    with open(sys.argv[1]) as f:
        requests = json.load(f)
    results = []
    for req in requests:
        try:
            results.append(run(req))
        except Exception as err:  # reported to the parent, which fails the test with it
            results.append({"error": repr(err), "traceback": traceback.format_exc()})
    with open(sys.argv[2], "w") as f:
        json.dump(results, f)


if __name__ == "__main__":
    main()
