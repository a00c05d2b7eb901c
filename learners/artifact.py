"""Policy artifacts on disk: a directory, written atomically, never pickle.

::

    DIR/
      policy.json            {"format": "gaitdata.policy", "format_version": 1,
                              "learner": "QuadraticPolicyIteration", "config": {...},
                              "features": {"state": [...], "action": [...]},
                              "units": {"state": [...], "action": [...]},
                              "normaliser": {...}, "data_hash": "sha256:…",
                              "evaluation": "lstd" | ..., "toolkit_version": "0.1.0",
                              "weights": {"file": "weights.safetensors", "sha256": "…",
                                          "arrays": {name: [shape…]}},
                              ... learner-specific fitted metadata}
      weights.safetensors    named float64/int64 arrays (``weights.npz`` without safetensors)
      *.png                  optional plots written beside (ignored by the loader)

The directory is built in a temporary sibling and renamed into place; an existing artifact is
replaced only after the new one is complete.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, PolicyFormatError
from gaitdata.util import file_sha256, replace_dir

__all__ = ["FORMAT", "FORMAT_VERSION", "POLICY_FILE", "read_artifact", "write_artifact"]

FORMAT = "gaitdata.policy"
FORMAT_VERSION = 1
POLICY_FILE = "policy.json"


def _write_weights(tmp: Path, arrays: Mapping[str, NDArray[Any]]) -> str:
    clean = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    try:
        from safetensors.numpy import save_file
    except ImportError:  # pragma: no cover - safetensors is in the learn extra
        name = "weights.npz"
        with open(tmp / name, "wb") as fh:
            np.savez(fh, **clean)  # type: ignore[arg-type]
        return name
    name = "weights.safetensors"
    save_file(clean, str(tmp / name))
    return name


def write_artifact(
    path: str | Path,
    document: Mapping[str, Any],
    arrays: Mapping[str, NDArray[Any]],
    extras: Mapping[str, Callable[[Path], None]] | None = None,
) -> Path:
    """Write ``document`` (JSON-able) and ``arrays`` as an artifact directory, atomically.

    ``extras`` maps a file name to a writer ``f(path)`` for files written beside (plots). An
    existing directory is replaced only when it is empty or an artifact itself (has
    ``policy.json``).
    """
    out = Path(path)
    foreign = out.exists() and (
        not out.is_dir() or (any(out.iterdir()) and not (out / POLICY_FILE).exists())
    )
    if foreign:
        raise ConfigError(
            f"{out}: exists and is not a policy artifact; refusing to overwrite it — "
            "choose another --out"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        weights = _write_weights(tmp, arrays)
        doc = dict(document)
        doc["weights"] = {
            "file": weights,
            "sha256": file_sha256(tmp / weights),
            "arrays": {k: list(np.shape(v)) for k, v in arrays.items()},
        }
        text = json.dumps(doc, indent=2, allow_nan=False)
        (tmp / POLICY_FILE).write_text(text + "\n", encoding="utf-8")
        for name, writer in (extras or {}).items():
            writer(tmp / name)
        replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def read_artifact(path: str | Path) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
    """``(document, arrays)`` of an artifact; :class:`PolicyFormatError` if not ours or damaged."""
    d = Path(path)
    pj = d / POLICY_FILE
    if not d.is_dir() or not pj.is_file():
        raise PolicyFormatError(
            f"{d}: not a policy artifact (expected a directory with {POLICY_FILE}); "
            "write one with `gait fit` or Learner.save"
        )
    try:
        doc = json.loads(pj.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise PolicyFormatError(f"{pj}: not valid JSON ({err}); the artifact is damaged") from err
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise PolicyFormatError(
            f"{pj}: not a gaitdata policy (no \"format\": \"{FORMAT}\" marker); it was written by "
            "another tool"
        )
    version = doc.get("format_version")
    if version != FORMAT_VERSION:
        raise PolicyFormatError(
            f"{pj}: policy format version {version!r}, this gaitdata reads version "
            f"{FORMAT_VERSION}; "
            "re-fit the policy with this gaitdata or load it with the version that wrote it"
        )
    w = doc.get("weights")
    if not isinstance(w, dict) or not isinstance(w.get("file"), str):
        raise PolicyFormatError(
            f"{pj}: no \"weights\" entry naming the weights file; damaged artifact"
        )
    wf = d / w["file"]
    if wf.name != w["file"] or not wf.is_file():
        raise PolicyFormatError(
            f"{d}: weights file {w['file']!r} named in {POLICY_FILE} is missing"
        )
    if file_sha256(wf) != w.get("sha256"):
        raise PolicyFormatError(
            f"{wf}: sha256 does not match {POLICY_FILE}; the weights were modified or damaged"
        )
    try:
        if wf.suffix == ".safetensors":
            from safetensors.numpy import load_file

            arrays = dict(load_file(str(wf)))
        elif wf.suffix == ".npz":
            with np.load(wf, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        else:
            raise PolicyFormatError(f"{wf}: unknown weights format (expected .safetensors or .npz)")
    except PolicyFormatError:
        raise
    except Exception as err:
        raise PolicyFormatError(f"{wf}: cannot read the weights ({err})") from err
    return doc, arrays
