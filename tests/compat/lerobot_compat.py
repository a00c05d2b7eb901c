"""Check datasets against real lerobot releases, each in its own cached environment.

Two environments (``ENVS``), built once by tests/compat/make_lerobot_env.sh:

- ``"0.4.4"``: lerobot 0.4.4, the newest release for Python 3.11, in ``.cache/lerobot-env``
  (lock requirements/lerobot.txt);
- ``"latest"``: the current release (0.6.x, Python >= 3.12) in ``.cache/lerobot-latest-env``
  (lock requirements/lerobot-latest.txt), built from the Python >= 3.12 that
  ``newest_python.find_python312`` finds; ``LerobotEnv.python`` is None when there is none, and
  the tests then say so in their output (``newest_python.missing_message``).

``check_with_real_lerobot(roots)`` loads each dataset root with ``LeRobotDataset(repo_id, root=…)``
in a child process (``tests/compat/lerobot_check.py`` under the env's python,
``HF_HUB_OFFLINE=1``, HF caches in a temporary folder) and compares what lerobot sees with what
``gaitdata.lerobot.Dataset`` reads: ``len``, episode boundaries, every frame value of every feature,
``item["task"]``, ``meta.stats`` keys and values. (lerobot returns float64 features as float32
tensors; those are compared after rounding ours to float32, and the dtype itself is checked.)
Returns mismatch lines (empty = compatible).
Any dataset root works, so ingest tests can add theirs.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:
    sys.path.insert(0, str(_HERE))

from newest_python import find_python312, missing_message  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
_find_python312 = functools.cache(find_python312)  # one search per test process


class LerobotEnv(NamedTuple):
    """One cached environment holding a real lerobot release (see make_lerobot_env.sh).

    (A NamedTuple, not a dataclass: other tests load this file by path, outside sys.modules.)
    """

    name: str
    """``"0.4.4"`` or ``"latest"`` (test ids)."""
    dir: Path
    """Where the venv lives (gitignored, under .cache/)."""
    lock: str
    """Pip constraints it is built from; empty: the newest releases the script's ranges allow."""
    version_spec: str
    """lerobot's pip version spec (``==0.4.4``, ``>=0.5``)."""
    needs_py312: bool
    """Built from the Python >= 3.12 found on the machine (else from the script's ``python3``)."""

    @property
    def python(self) -> str | None:
        """Interpreter the venv is made from (None: script default); see ``available``."""
        return _find_python312() if self.needs_py312 else None

    @property
    def available(self) -> bool:
        """False only when the env needs Python >= 3.12 and the machine has none."""
        return not self.needs_py312 or _find_python312() is not None

    @property
    def unavailable_reason(self) -> str:
        """The line the tests print when ``available`` is False."""
        return missing_message()

    def locked_version(self) -> str | None:
        """The lerobot version pinned in the lock (None when unlocked)."""
        if not self.lock:
            return None
        m = re.search(r"^lerobot==(\S+)$", Path(self.lock).read_text(), flags=re.MULTILINE)
        return m.group(1) if m else None

    def is_current(self) -> bool:
        """The env is finished and built from today's lock (``.complete`` holds the lock's hash)."""
        done = self.dir / ".complete"
        if not done.exists():
            return False
        want = hashlib.sha256(Path(self.lock).read_bytes()).hexdigest() if self.lock else "latest"
        return done.read_text().strip() == want


ENVS: dict[str, LerobotEnv] = {
    "0.4.4": LerobotEnv(
        "0.4.4",
        Path(os.environ.get("GAITDATA_LEROBOT_ENV", REPO / ".cache" / "lerobot-env")),
        os.environ.get("GAITDATA_LEROBOT_LOCK", str(REPO / "requirements" / "lerobot.txt")),
        "==0.4.4", needs_py312=False),
    "latest": LerobotEnv(
        "latest",
        Path(os.environ.get("GAITDATA_LEROBOT_LATEST_ENV",
                            REPO / ".cache" / "lerobot-latest-env")),
        os.environ.get("GAITDATA_LEROBOT_LATEST_LOCK",
                       str(REPO / "requirements" / "lerobot-latest.txt")),
        ">=0.5", needs_py312=True),
}
"""The lerobot environments; ``$GAITDATA_LEROBOT_ENV`` / ``$GAITDATA_LEROBOT_LOCK`` (0.4.4) and
``$GAITDATA_LEROBOT_LATEST_ENV`` / ``$GAITDATA_LEROBOT_LATEST_LOCK`` (latest) override the
defaults (an empty lock: the newest releases, as ``make test-latest`` does)."""
DEFAULT_ENV = ENVS["0.4.4"]
AVAILABLE_ENVS = [name for name, env in ENVS.items() if env.available]
"""The environments this machine can build (``latest`` needs a Python >= 3.12); test params."""
ENV_DIR = DEFAULT_ENV.dir
"""Where the 0.4.4 environment lives (kept for callers of the single-env API)."""
LOCK = DEFAULT_ENV.lock


class NoPythonForLerobot(RuntimeError):
    """The environment needs Python >= 3.12 and this machine has none."""


def ensure_lerobot_env(env: LerobotEnv = DEFAULT_ENV) -> Path:
    """Build ``env`` once (file lock: parallel workers wait); return its python."""
    python = env.dir / "bin" / "python"
    if env.is_current():
        return python
    if not env.available:
        raise NoPythonForLerobot(env.unavailable_reason)
    env.dir.parent.mkdir(parents=True, exist_ok=True)
    with open(env.dir.parent / f"{env.dir.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not env.is_current():
                build_env = {**os.environ, "GAITDATA_LEROBOT_LOCK": env.lock,
                             "GAITDATA_LEROBOT_VERSION": env.version_spec}
                if env.python is not None:
                    build_env["PYTHON"] = env.python
                subprocess.run(["bash", str(_HERE / "make_lerobot_env.sh"), str(env.dir)],
                               check=True, timeout=3600, env=build_env)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return python


def child_env(tmp: str) -> dict[str, str]:
    """Environment of a lerobot child process: offline, HF caches under ``tmp``, one thread."""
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
    return env


def run_lerobot(requests: list[dict[str, Any]], env: LerobotEnv = DEFAULT_ENV,
                then: Callable[[list[dict[str, Any]]], list[dict[str, Any]]] | None = None
                ) -> list[dict[str, Any]]:
    """Run the child script on ``requests`` in ``env`` and return its JSON results.

    ``then(results)``, if given, makes follow-up requests from the first results (e.g. after
    changing a dataset lerobot wrote); the same child answers them (one torch + lerobot import,
    ~20 s on a loaded machine) and their results are appended to the returned list.
    """
    python = ensure_lerobot_env(env)
    with tempfile.TemporaryDirectory(prefix="lerobot-check-") as tmp:
        req_path, out_path = Path(tmp) / "request.json", Path(tmp) / "out.json"
        req_path.write_text(json.dumps(requests))
        argv = [str(python), str(_HERE / "lerobot_check.py"), str(req_path), str(out_path)]
        log = Path(tmp) / "child.log"
        with open(log, "w") as log_f:
            proc = subprocess.Popen([*argv, *(["--then"] if then else [])], env=child_env(tmp),
                                    stdout=log_f, stderr=subprocess.STDOUT, text=True)
            try:
                result = _await(proc, out_path, log)
                if then is not None:
                    follow = then(result)
                    tmp_req = req_path.with_name("then.tmp")
                    tmp_req.write_text(json.dumps(follow))
                    tmp_req.replace(req_path.with_name(req_path.name + ".then"))
                    result = result + _await(proc, out_path.with_name(out_path.name + ".then"),
                                             log)
                proc.wait(timeout=1800)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
        return result


def _await(proc: subprocess.Popen[str], out_path: Path, log: Path) -> list[dict[str, Any]]:
    """The child's JSON at ``out_path`` once written (atomically); its log if it died first."""
    deadline = time.monotonic() + 1800
    while not out_path.exists():
        if proc.poll() is not None and not out_path.exists():
            raise RuntimeError(f"lerobot child failed ({proc.returncode}):\n"
                               f"{log.read_text()[-4000:]}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"lerobot child: no {out_path.name} after 1800 s")
        time.sleep(0.05)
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
                            subsets: Sequence[list[int] | None] | None = None,
                            env: LerobotEnv = DEFAULT_ENV) -> list[str]:
    """Load every dataset root with the real lerobot of ``env``; return all mismatch lines."""
    paths = [Path(r).resolve() for r in roots]
    reqs = [
        {"root": str(p), "repo_id": f"gaitdata/{p.name}",
         "subset": (subsets[i] if subsets is not None else None)}
        for i, p in enumerate(paths)
    ]
    results = run_lerobot(reqs, env)
    out: list[str] = []
    for p, seen in zip(paths, results, strict=True):
        out.extend(compare(p, seen))
    return out
