"""Child script run with the lerobot-env python: load datasets with the real lerobot, dump JSON.

Usage: python lerobot_check.py REQUEST.json OUTPUT.json [--then]   (--then: see ``main``)
REQUEST: [{"root": "...", "repo_id": "...", "subset": [episode, ...],
           "window": {"delta_timestamps": {...}, "indices": [i, ...]} | absent}, ...]
OUTPUT:  [{"root", "versions", "len", "num_episodes", "fps", "features", "columns": {feature:
          [value per frame]}, "task": [str per frame], "episodes": {"from", "to", "length",
          "tasks"}, "stats": {feature: {stat: list}}, "subset": {...}, "card": README.md front
          matter as huggingface_hub's DatasetCard reads it, "window": the items at ``indices`` of
          ``LeRobotDataset(..., delta_timestamps=...)`` as lerobot_items.py encodes them}
          | {"root", "error"}, ...]
Standard library + lerobot only (it runs outside the gaitdata venv). Runs under lerobot 0.4.4
(Python 3.11) and 0.6.x (Python >= 3.12): the calls used here (``LeRobotDataset(repo_id,
root=, episodes=, delta_timestamps=)``, ``meta.episodes`` columns, ``meta.stats``, ``create``,
``add_frame``, ``save_episode``, ``finalize``) are the same in both.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback


def _value(v):  # torch tensor / numpy / python -> JSON value
    if hasattr(v, "tolist"):
        return v.tolist()
    return v


def dump(root: str, repo_id: str, subset: list[int] | None, window: dict | None = None) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(repo_id, root=root)
    features = [k for k, ft in ds.features.items() if ft["dtype"] not in ("video", "image")]
    columns: dict[str, list] = {k: [] for k in features}
    tasks: list[str] = []
    first = ds[0] if len(ds) else {}
    dtypes = {k: str(getattr(first.get(k), "dtype", type(first.get(k)).__name__)) for k in features}
    for i in range(len(ds)):
        item = ds[i]
        for k in features:
            columns[k].append(_value(item[k]))
        tasks.append(item["task"])
    eps = ds.meta.episodes
    import lerobot
    import torch

    import datasets

    out = {
        "root": root,
        "versions": {"lerobot": getattr(lerobot, "__version__", None),
                     "datasets": datasets.__version__, "torch": torch.__version__},
        "len": len(ds),
        "num_episodes": ds.num_episodes,
        "total_frames": ds.meta.total_frames,
        "fps": ds.fps,
        "features": features,
        "torch_dtypes": dtypes,
        "columns": columns,
        "task": tasks,
        "episodes": {
            "from": [int(x) for x in eps["dataset_from_index"]],
            "to": [int(x) for x in eps["dataset_to_index"]],
            "length": [int(x) for x in eps["length"]],
            "tasks": [list(x) for x in eps["tasks"]],
        },
        "stats": {k: {s: _value(v) for s, v in st.items()}
                  for k, st in (ds.meta.stats or {}).items()},
    }
    card = os.path.join(root, "README.md")
    if os.path.isfile(card):  # the dataset card as the hub library parses it
        from huggingface_hub import DatasetCard

        out["card"] = DatasetCard.load(card).data.to_dict()
    if subset:
        sub = LeRobotDataset(repo_id, root=root, episodes=subset)
        out["subset"] = {
            "episodes": subset,
            "len": len(sub),
            "index": [int(sub[i]["index"]) for i in range(len(sub))],
            "episode_index": [int(sub[i]["episode_index"]) for i in range(len(sub))],
        }
    if window:  # delta_timestamps items, encoded as lerobot_items.py does (for compare_items)
        from lerobot_items import encode

        win = LeRobotDataset(repo_id, root=root, delta_timestamps=window["delta_timestamps"])
        out["window"] = {"len": len(win), "items": [{k: encode(v) for k, v in win[i].items()}
                                                    for i in window["indices"]]}
    return out


def write_reference(root: str, spec: dict) -> dict:
    """Write a dataset with lerobot's own API (so gaitdata can be checked reading it)."""
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {k: {"dtype": v["dtype"], "shape": tuple(v["shape"]), "names": v.get("names")}
                for k, v in spec["features"].items()}
    ds = LeRobotDataset.create("gaitdata/reference", fps=spec["fps"], features=features,
                               root=root, use_videos=False)
    for ep in spec["episodes"]:
        for i in range(len(ep["task"])):
            frame = {k: np.asarray(ep["data"][k][i], dtype=features[k]["dtype"])
                     for k in features}
            ds.add_frame({**frame, "task": ep["task"][i]})
        ds.save_episode()
    ds.finalize()
    return {"root": root, "written": True}


def process(request: list[dict]) -> list[dict]:
    results = []
    for req in request:
        try:
            if "write" in req:
                results.append(write_reference(req["root"], req["write"]))
                continue
            results.append(dump(req["root"], req["repo_id"], req.get("subset"),
                                req.get("window")))
        except Exception as err:  # report, keep checking the others
            results.append({"root": req["root"], "error": f"{type(err).__name__}: {err}",
                            "traceback": traceback.format_exc()})
    return results


def _write(path: str, results: list[dict]) -> None:
    with open(path + ".tmp", "w") as f:  # atomic: the parent polls for the file
        json.dump(results, f)
    os.replace(path + ".tmp", path)


def main() -> int:
    """REQUEST OUTPUT [--then]: with --then, after writing OUTPUT wait for REQUEST.then (the
    parent's follow-up requests, made from OUTPUT) and answer it in OUTPUT.then, in this same
    process (torch and lerobot are imported once)."""
    with open(sys.argv[1]) as f:
        request = json.load(f)
    _write(sys.argv[2], process(request))
    if "--then" in sys.argv[3:]:
        follow = sys.argv[1] + ".then"
        deadline = time.monotonic() + 1800
        while not os.path.exists(follow):
            if time.monotonic() > deadline:
                return 1
            time.sleep(0.05)
        with open(follow) as f:
            request = json.load(f)
        _write(sys.argv[2] + ".then", process(request))
    return 0


if __name__ == "__main__":
    sys.exit(main())
