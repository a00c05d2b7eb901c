"""Run ``lerobot_items.py`` in the lerobot env and compare its items with ``GaitDataset``'s.

Shared by tests/compat/test_torch_loader_compat.py and bench/bench_loader.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

_HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(_HERE))

from lerobot_compat import DEFAULT_ENV, LerobotEnv, child_env, ensure_lerobot_env  # noqa: E402


def run_lerobot_items(requests: list[dict[str, Any]], env: LerobotEnv = DEFAULT_ENV
                      ) -> list[dict[str, Any]]:
    """The child's JSON results for ``requests`` (see lerobot_items.py), run in ``env``."""
    python = ensure_lerobot_env(env)
    with tempfile.TemporaryDirectory(prefix="lerobot-items-") as tmp:
        req, out = Path(tmp) / "request.json", Path(tmp) / "out.json"
        req.write_text(json.dumps(requests))
        proc = subprocess.run([str(python), str(_HERE / "lerobot_items.py"), str(req), str(out)],
                              env=child_env(tmp), capture_output=True, text=True, timeout=1800)
        if proc.returncode != 0 or not out.exists():
            raise RuntimeError(f"lerobot child failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
        result: list[dict[str, Any]] = json.loads(out.read_text())
        return result


def compare_items(ours: Any, seen: dict[str, Any], indices: list[int]) -> list[str]:
    """Mismatches between ``GaitDataset`` items and lerobot's dumped ones (empty: equal).

    Keys (in order), torch dtype, shape and every value compared exactly; ``task`` as a string.
    """
    if "error" in seen:
        return [f"lerobot failed: {seen['error']}\n{seen.get('traceback', '')}"]
    out: list[str] = []
    if seen["len"] != len(ours):
        out.append(f"len {seen['len']} != {len(ours)}")
    for i, theirs in zip(indices, seen["items"], strict=True):
        mine = ours[i]
        if list(mine) != list(theirs):
            out.append(f"item {i}: keys {list(mine)} != lerobot's {list(theirs)}")
            continue
        for k, t in theirs.items():
            m = mine[k]
            if isinstance(t, str):
                if m != t:
                    out.append(f"item {i} {k}: {m!r} != {t!r}")
                continue
            got = {"dtype": str(m.dtype), "shape": list(m.shape), "value": m.tolist()}
            for what in ("dtype", "shape", "value"):
                if got[what] != t[what]:
                    out.append(f"item {i} {k} {what}: {got[what]} != lerobot's {t[what]}")
    return out
