"""Load an export folder as a policy: the C built into a shared library and called through ctypes,
or the ONNX file run by onnxruntime — the code that ships, behind the learner interface.

:func:`load_export` is what :func:`learners.load` calls for a folder with ``export.json`` (through
the registry hook ``export.load``), so ``gait replay EXPORT_DIR --sim NAME`` replays the export
exactly as it replays the Python policy.
"""

from __future__ import annotations

import ctypes
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, PolicyFormatError
from learners.base import ExampleData, Learner

__all__ = ["MANIFEST", "MANIFEST_FORMAT", "ExportedPolicy", "load_export", "read_manifest"]

MANIFEST = "export.json"
MANIFEST_FORMAT = "gaitdata.export"
Array = NDArray[np.float64]


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """The ``export.json`` of an export folder; :class:`PolicyFormatError` when not one."""
    path = Path(folder) / MANIFEST
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise PolicyFormatError(f"{path}: cannot read the export manifest ({err}); re-run "
                                "gait export") from err
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        raise PolicyFormatError(f"{path}: not a gait export manifest (no \"format\": "
                                f"\"{MANIFEST_FORMAT}\")")
    if doc.get("format_version") != 1:
        raise PolicyFormatError(f"{path}: export format version {doc.get('format_version')!r}, "
                                "this gaitdata reads version 1; re-export the policy")
    return doc


class _CBackend:
    def __init__(self, folder: Path, doc: Mapping[str, Any]) -> None:
        from learners.export.build import compile_library

        name = str(doc["name"])
        self.real = np.float32 if doc.get("real") == "float" else np.float64
        self.lib = ctypes.CDLL(str(compile_library(folder, name)))
        self.fn = getattr(self.lib, f"{name}_predict_batch")
        self.fn.restype = None
        self.fn.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                            ctypes.c_void_p]

    def __call__(self, x: Array, settings: Array | None, n_out: int) -> tuple[Array, NDArray[Any]]:
        n = x.shape[0]
        xc = np.ascontiguousarray(x, dtype=self.real)
        sc = None if settings is None else np.ascontiguousarray(settings, dtype=self.real)
        u = np.empty((n, n_out), dtype=self.real)
        flags = np.zeros(n, dtype=np.uint32)
        self.fn(n, xc.ctypes.data if xc.size else None, None if sc is None else sc.ctypes.data,
                u.ctypes.data, flags.ctypes.data)
        return u.astype(np.float64), flags


class _OnnxBackend:
    def __init__(self, folder: Path, doc: Mapping[str, Any]) -> None:
        try:
            import onnxruntime as ort
        except ImportError as err:
            raise ConfigError("an ONNX export needs onnxruntime: pip install "
                              "'gaitdata[export]'") from err
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        self.sess = ort.InferenceSession(str(folder / str(doc["onnx"]["file"])), opts,
                                         providers=["CPUExecutionProvider"])
        self.real = np.float32 if doc.get("real") == "float" else np.float64

    def __call__(self, x: Array, settings: Array | None, n_out: int) -> tuple[Array, NDArray[Any]]:
        bad = ~np.all(np.isfinite(x), axis=1)
        out = self.sess.run(None, {"x": np.ascontiguousarray(x, dtype=self.real)})[0]
        u = np.asarray(out, dtype=np.float64).reshape(x.shape[0], n_out)
        return u, bad.astype(np.uint32)


class ExportedPolicy(Learner):
    """An exported policy (C through ctypes, or ONNX through onnxruntime) as a learner-shaped
    policy: ``predict(x, settings=None)`` (n_in,) or (B, n_in) -> (n_out,) or (B, n_out), SI.

    Read-only: it cannot be fitted or saved (the export is the artifact). ``flags_`` holds the
    C flags of the last call (one per row); ``manifest`` the export.json; for an ADHDP actor
    :meth:`new_tier_law` gives the exported learner's tier law (the protocol's control goal).
    """

    cli_name: ClassVar[str | None] = None
    _fitted_attrs: ClassVar[tuple[str, ...]] = ("manifest",)

    def __init__(self, folder: str | Path, manifest: Mapping[str, Any]) -> None:
        self.folder = Path(folder)
        self.manifest = dict(manifest)
        self.target = str(manifest["target"])
        self.n_features_in_ = int(manifest["n_in"])
        self.n_outputs_ = int(manifest["n_out"])
        self.state_names_ = list(manifest["state_names"])
        self.action_names_ = list(manifest["action_names"])
        self.learner_ = str(manifest["learner"])
        self.flags_: NDArray[Any] = np.zeros(0, dtype=np.uint32)
        self._backend = (_CBackend(self.folder, manifest) if self.target == "c"
                         else _OnnxBackend(self.folder, manifest))

    def __repr__(self) -> str:
        return f"ExportedPolicy({str(self.folder)!r}, {self.learner_}, {self.target})"

    def __deepcopy__(self, memo: dict[int, Any]) -> ExportedPolicy:
        return self  # stateless: the state of a step loop is the caller's

    @property
    def uses_settings(self) -> bool:
        """``predict`` takes ``settings=`` (the settings in force): for the policy's safe-range
        projection, or for the safe-range clamp of an increment problem's envelope (so a replay
        feeds them, as ``NAME_step`` has them on the device)."""
        return bool(self.manifest.get("feeds_settings", self.manifest.get("uses_settings")))

    def new_tier_law(self) -> Any:
        """The exported ADHDP's tier law (eq. 10–11), fresh; ConfigError for other learners."""
        cfg = (self.manifest.get("extra") or {}).get("tier_config")
        if cfg is None:
            raise ConfigError(f"{self.folder}: the exported {self.learner_} has no tier law")
        from learners.tiers import TierLaw

        return TierLaw(**cfg)

    def predict(self, x: Any, *, settings: Any = None) -> Array:
        a = np.asarray(x, dtype=np.float64)
        n_in = self.n_features_in_
        if a.ndim not in (1, 2) or (a.shape[-1] != n_in and not (n_in == 0 and a.ndim == 2)):
            raise ConfigError(f"exported {self.learner_}: predict expects x of shape ({n_in},) "
                              f"or (B, {n_in}), got {a.shape}")
        xx = a.reshape(1, -1) if a.ndim == 1 else a
        s = None
        if settings is not None and self.uses_settings:
            s = np.atleast_2d(np.asarray(settings, dtype=np.float64))
            if s.shape != (xx.shape[0], self.n_outputs_):
                raise ConfigError(f"exported {self.learner_}: settings must have shape "
                                  f"({xx.shape[0]}, {self.n_outputs_}), got {s.shape}")
        u, self.flags_ = self._backend(xx, s, self.n_outputs_)
        return u[0] if a.ndim == 1 else u

    def fit(self, data: Any) -> ExportedPolicy:
        raise ConfigError(f"{self.folder}: an exported policy cannot be fitted; fit the "
                          "learner and export it again")

    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        raise ConfigError(f"{self.folder}: an exported policy is saved by gait export, not save()")

    @classmethod
    def _restore(cls, config: dict[str, Any], doc: Mapping[str, Any],
                 arrays: Mapping[str, NDArray[Any]]) -> ExportedPolicy:
        raise PolicyFormatError("an exported policy is loaded from its export.json folder")

    @classmethod
    def example_data(cls, seed: int = 0) -> ExampleData:
        raise NotImplementedError("ExportedPolicy is not fitted; it has no example data")


def load_export(folder: str | Path) -> ExportedPolicy:
    """The export folder (``export.json`` + the C files or the ONNX file) as a policy; every file
    the manifest lists must have its recorded sha256 (:class:`PolicyFormatError` otherwise: what
    is replayed is what was exported)."""
    from gaitdata.util import file_sha256

    path = Path(folder)
    doc = read_manifest(path)
    files = doc.get("files")
    if not isinstance(files, dict) or not files:
        raise PolicyFormatError(f"{path / MANIFEST}: no \"files\" list; re-run gait export")
    for name, digest in files.items():
        f = path / str(name)
        if not f.is_file():
            raise PolicyFormatError(f"{f}: missing (listed in {MANIFEST}); re-run gait export")
        if file_sha256(f) != digest:
            raise PolicyFormatError(f"{f}: sha256 does not match {MANIFEST}; the exported code "
                                    "was modified after export — re-run gait export")
    return ExportedPolicy(path, doc)
