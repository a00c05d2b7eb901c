"""Check datasets against the real lerobot 0.4.4 (in its own cached environment).

``check_with_real_lerobot(roots)`` loads each dataset root with ``LeRobotDataset(repo_id, root=…)``
in a child process (``tests/compat/lerobot_check.py`` under ``.cache/lerobot-env/bin/python``,
``HF_HUB_OFFLINE=1``, HF caches in a temporary folder) and compares what lerobot sees with what
``gaitdata.lerobot.Dataset`` reads: ``len``, episode boundaries, every frame value of every feature,
``item["task"]``, ``meta.stats`` keys and values. (lerobot returns float64 features as float32
tensors; those are compared after rounding ours to float32, and the dtype itself is checked.)
Returns mismatch lines (empty = compatible).
Any dataset root works, so ingest tests can add theirs.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[2]
ENV_DIR = Path(os.environ.get("GAITDATA_LEROBOT_ENV", REPO / ".cache" / "lerobot-env"))
"""Where the lerobot environment lives (``$GAITDATA_LEROBOT_ENV`` overrides; gitignored default)."""
_HERE = Path(__file__).resolve().parent


LOCK = os.environ.get("GAITDATA_LEROBOT_LOCK", str(REPO / "requirements" / "lerobot.txt"))
"""Pip constraints the env is built from (``$GAITDATA_LEROBOT_LOCK``; empty: newest releases)."""


def _env_is_current() -> bool:
    """The env is finished and built from today's lock (``.complete`` holds the lock's hash)."""
    done = ENV_DIR / ".complete"
    if not done.exists():
        return False
    want = hashlib.sha256(Path(LOCK).read_bytes()).hexdigest() if LOCK else "latest"
    return done.read_text().strip() == want


def ensure_lerobot_env() -> Path:
    """Build the lerobot env once (file lock: parallel workers wait); return its python."""
    python = ENV_DIR / "bin" / "python"
    if _env_is_current():
        return python
    ENV_DIR.parent.mkdir(parents=True, exist_ok=True)
    with open(ENV_DIR.parent / "lerobot-env.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not _env_is_current():
                subprocess.run(["bash", str(_HERE / "make_lerobot_env.sh"), str(ENV_DIR)],
                               check=True, timeout=3600)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return python


def run_lerobot(requests: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Run the child script on ``requests`` and return its JSON results."""
    python = ensure_lerobot_env()
    with tempfile.TemporaryDirectory(prefix="lerobot-check-") as tmp:
        req_path, out_path = Path(tmp) / "request.json", Path(tmp) / "out.json"
        req_path.write_text(json.dumps(requests))
        env = {
            "PATH": os.environ.get("PATH", "/usr/bin:/bin"),
            "HOME": tmp,
            "HF_HUB_OFFLINE": "1",
            "HF_DATASETS_OFFLINE": "1",
            "HF_HOME": str(Path(tmp) / "hf"),
            "HF_LEROBOT_HOME": str(Path(tmp) / "lerobot"),
            "HF_DATASETS_CACHE": str(Path(tmp) / "hf" / "datasets"),
            "TQDM_DISABLE": "1",
            "OMP_NUM_THREADS": "1",
        }
        # to try other library versions against the same env (e.g. a --target dir of datasets 4.x)
        extra = os.environ.get("GAITDATA_LEROBOT_PYTHONPATH")
        if extra:
            env["PYTHONPATH"] = extra
        proc = subprocess.run(
            [str(python), str(_HERE / "lerobot_check.py"), str(req_path), str(out_path)],
            env=env, capture_output=True, text=True, timeout=1800,
        )
        if proc.returncode != 0 or not out_path.exists():
            raise RuntimeError(f"lerobot child failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
        result: list[dict[str, Any]] = json.loads(out_path.read_text())
        return result


# lerobot's __getitem__ turns every value into torch.tensor(python value) (hf_transform_to_torch),
# so float64 features come back as float32 tensors: compare those after rounding ours to float32.
LEROBOT_TORCH_DTYPE = {"float32": "torch.float32", "float64": "torch.float32",
                       "int64": "torch.int64", "bool": "torch.bool"}


def compare(root: Path, seen: dict[str, Any]) -> list[str]:
    """Mismatches between lerobot's view ``seen`` of ``root`` and gaitdata's reader."""
    from gaitdata.lerobot import Dataset

    tag = f"{root}:"
    if "error" in seen:
        return [f"{tag} lerobot failed to load it: {seen['error']}\n{seen.get('traceback', '')}"]
    ds = Dataset.open(root)
    out: list[str] = []
    if seen["len"] != ds.num_frames:
        out.append(f"{tag} len(dataset) {seen['len']} != {ds.num_frames}")
    if seen["num_episodes"] != ds.num_episodes:
        out.append(f"{tag} num_episodes {seen['num_episodes']} != {ds.num_episodes}")
    if seen["fps"] != ds.fps:
        out.append(f"{tag} fps {seen['fps']} != {ds.fps}")
    ours_features = list(ds.features)
    if seen["features"] != ours_features:
        out.append(f"{tag} features {seen['features']} != {ours_features}")
    bounds = [ds.episode_bounds(e) for e in range(ds.num_episodes)]
    if seen["episodes"]["from"] != [b[0] for b in bounds] or \
            seen["episodes"]["to"] != [b[1] for b in bounds]:
        out.append(f"{tag} episode boundaries differ: lerobot {seen['episodes']}, ours {bounds}")
    ours_tasks = [list(t) for t in ds.episodes["tasks"]]
    if seen["episodes"]["tasks"] != ours_tasks:
        out.append(f"{tag} episode tasks differ: {seen['episodes']['tasks']} != {ours_tasks}")
    for name in ours_features:
        if name not in seen["columns"]:
            continue
        dtype = ds.features[name]["dtype"]
        got_dtype = seen.get("torch_dtypes", {}).get(name)
        if got_dtype != LEROBOT_TORCH_DTYPE.get(dtype):
            out.append(f"{tag} feature {name!r} ({dtype}): lerobot returns {got_dtype}, expected "
                       f"{LEROBOT_TORCH_DTYPE.get(dtype)}")
        arr = ds.to_numpy(name)
        ours = (arr.astype(np.float32) if dtype == "float64" else arr).tolist()
        theirs = seen["columns"][name]
        if len(ours) != len(theirs):
            out.append(f"{tag} feature {name!r}: {len(theirs)} frames != {len(ours)}")
            continue
        bad = [i for i, (a, b) in enumerate(zip(theirs, ours, strict=True)) if a != b]
        if bad:
            i = bad[0]
            out.append(f"{tag} feature {name!r}: {len(bad)} frames differ (first at {i}: lerobot "
                       f"{theirs[i]!r}, ours {ours[i]!r})")
    task_index = ds.to_numpy("task_index")
    ours_task = [ds.tasks[int(t)] for t in task_index]
    bad = [i for i, (a, b) in enumerate(zip(seen["task"], ours_task, strict=True)) if a != b]
    if bad or len(seen["task"]) != len(ours_task):
        i = bad[0] if bad else 0
        out.append(f"{tag} item['task'] differs in {len(bad)} frames (first at {i})")
    if set(seen["stats"]) != set(ds.stats):
        out.append(f"{tag} stats keys {sorted(seen['stats'])} != {sorted(ds.stats)}")
    for name, st in ds.stats.items():
        theirs_st = seen["stats"].get(name, {})
        if set(theirs_st) != set(st):
            out.append(f"{tag} stats of {name!r}: keys {sorted(theirs_st)} != {sorted(st)}")
            continue
        for s, v in st.items():
            t = np.asarray(theirs_st[s])
            if t.shape != v.shape or not np.array_equal(t, v):
                out.append(f"{tag} stats {name}.{s}: lerobot {t.tolist()} != ours {v.tolist()}")
    if "subset" in seen:
        sub = seen["subset"]
        want = [i for e in sub["episodes"] for i in range(*ds.episode_bounds(e))]
        if sub["len"] != len(want) or sorted(sub["index"]) != sorted(want):
            out.append(f"{tag} episodes={sub['episodes']}: lerobot loaded {sub['len']} frames "
                       f"(index {sub['index'][:5]}…), expected {len(want)}")
    return out


def check_with_real_lerobot(roots: Sequence[os.PathLike[str] | str],
                            subsets: Sequence[list[int] | None] | None = None) -> list[str]:
    """Load every dataset root with the real lerobot; return all mismatch lines (empty = ok)."""
    paths = [Path(r).resolve() for r in roots]
    reqs = [
        {"root": str(p), "repo_id": f"gaitdata/{p.name}",
         "subset": (subsets[i] if subsets is not None else None)}
        for i, p in enumerate(paths)
    ]
    results = run_lerobot(reqs)
    out: list[str] = []
    for p, seen in zip(paths, results, strict=True):
        out.extend(compare(p, seen))
    return out
