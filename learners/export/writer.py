"""``export_policy``: write an export folder (C or ONNX), check it, and measure it.

::

    DIR/
      export.json        manifest: learner, source sha256, toolkit version, problem, envelope,
                         names, files (sha256), footprint, per-call times, test-vector error
      NAME.h, NAME.c     (c) the policy, C99, <math.h> only
      test_vectors.h     (c) inputs and the Python policy's outputs
      NAME_test.c        (c) runs the test vectors
      policy.onnx        (onnx) the graph, opset 17
      README.md          how to call it

The folder is written in a temporary sibling and renamed into place; an existing folder is
replaced only when it is empty or an export itself.
"""

from __future__ import annotations

import json
import re
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.util import VERSION, file_sha256, replace_dir
from learners.export.c import c_sources, test_main, test_vectors_header
from learners.export.loader import MANIFEST, MANIFEST_FORMAT, load_export
from learners.export.model import Envelope, ExportModel, apply_envelope, export_model

__all__ = ["TOLERANCE", "ExportResult", "export_policy", "test_inputs"]

Array = NDArray[np.float64]
TOLERANCE = {"double": 1e-12, "float": 1e-5}
"""Largest relative error of the test vectors (the issue's gates)."""


@dataclass
class ExportResult:
    """What :func:`export_policy` wrote and measured: the folder, its manifest, report lines."""

    folder: Path
    manifest: dict[str, Any]
    lines: list[str] = field(default_factory=list)


def test_inputs(m: ExportModel, n: int, seed: int) -> tuple[Array, Array | None]:
    """``n`` seeded inputs on the policy's own scale (and settings in force, for a safe-range
    projection: uniform over the safe range widened by 10 % per side, so some lie outside)."""
    rng = np.random.default_rng(seed)
    a = m.arrays
    if m.kind == "constant":
        x = np.zeros((n, 0))
    elif m.kind == "quadratic":
        scale = a["XS"].reshape(-1)
        x = rng.uniform(-1.2, 1.2, (n, scale.size)) * scale
    elif m.kind == "gmr":
        k = rng.integers(0, a["MI"].shape[0], n)
        sd = np.sqrt(np.maximum(np.einsum("kii->ki", np.linalg.inv(
            np.einsum("kij,kil->kjl", a["LINV"], a["LINV"]))), 0.0))
        x = a["MI"][k] + rng.normal(size=(n, a["MI"].shape[1])) * sd[k]
    elif m.kind == "mlp":
        x = a["XM"] + rng.uniform(-2.0, 2.0, (n, a["XM"].size)) * a["XSD"]
    else:
        x = rng.uniform(-1.5, 1.5, (n, a["XS"].size)) * a["XS"]
    if m.sample_states is not None:
        x = np.vstack([np.asarray(m.sample_states, dtype=np.float64).reshape(-1, m.n_in), x])
    settings = None
    if m.uses_settings:
        box = a["SAFE"].reshape(-1, 2)
        finite = np.all(np.isfinite(box), axis=1)
        lo = np.where(finite, box[:, 0], -1.0)
        hi = np.where(finite, box[:, 1], 1.0)
        pad = 0.1 * (hi - lo)
        settings = rng.uniform(lo - pad, hi + pad, (x.shape[0], lo.size))
    return x, settings


def _clamps_settings(env: Envelope) -> bool:
    """The envelope's safe-range clamp needs the settings in force (an increment problem)."""
    finite = np.isfinite(env.safe_low) | np.isfinite(env.safe_high)
    return env.mode == "increment" and bool(np.any(finite))


def _identifier(name: str) -> str:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,40}", name):
        raise ConfigError(f"gait export: --name {name!r} must be a C identifier "
                          "(letters, digits, _; not starting with a digit)")
    return name


def _readme(m: ExportModel, name: str, real: str, target: str, man: dict[str, Any]) -> str:
    env = m.envelope.to_dict()
    up = name.upper()
    rows = "\n".join(f"| {i} | {s} |" for i, s in enumerate(m.state_names)) or "| – | (none) |"
    outs = "\n".join(f"| {i} | {a} | {env['action_low'][i]} | {env['action_high'][i]} | "
                     f"{env['rate'][i]} | {env['safe_low'][i]} | {env['safe_high'][i]} |"
                     for i, a in enumerate(m.action_names))
    head = f"""# {name}: the exported {m.learner} policy

Exported by `gait export` (gaitdata {VERSION}) from `{m.source or 'an in-memory policy'}`
(sha256 `{m.sha256 or 'none'}`); problem `{m.problem or 'none'}`; real = `{real}`.

Inputs (SI, in this order):

| # | state |
|---|---|
{rows}

Outputs (SI) and the envelope compiled in (empty = none; {env['mode']} actions):

| # | action | low | high | rate limit | safe low | safe high |
|---|---|---|---|---|---|---|
{outs}
"""
    if target == "onnx":
        return head + f"""
## ONNX

`policy.onnx`, opset {man['onnx']['opset']}, input `x` ({real}, shape N x {m.n_in}), output `u`
(N x {m.n_out}); the action bounds are applied in the graph. Non-finite inputs give non-finite
outputs: check the inputs before the call.

```text
import onnxruntime as ort
sess = ort.InferenceSession("policy.onnx")
u = sess.run(None, {{"x": x}})[0]
```
"""
    return head + f"""
## C

`{name}.h` / `{name}.c`: C99, `<math.h>` only, no heap, no mutable global state. Build with

```text
cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -ffp-contract=off -c {name}.c
```

and link with `-lm`. Keep floating-point contraction off (no fused multiply-add: gcc/clang
`-ffp-contract=off`, no `-ffast-math`) and the C library's `exp`/`tanh`: the test vectors are
the Python policy's outputs, and the ADHDP actor matches them bit for bit only so. Call it
once per update:

```text
#include "{name}.h"
{name}_state st;
{name}_real x[{up}_N_IN_ARR], u[{up}_N_OUT];
{name}_init(&st, settings_in_force);      /* or NULL: the nominal settings */
/* every update: fill x, then */
unsigned flags = {name}_step(&st, x, u);  /* u: the action to apply */
```

`{name}_predict(x, settings, u)` is the stateless form (settings may be NULL). The result is
the Python policy's output followed by the clamps: the safe range (increments: setting + action,
needs the settings; absolute: the action), the rate limit (increments: the action; absolute, in
`step`: the change from the previous output) and the action bounds, which always hold. Flags:
`{up}_FLAG_INPUT_NONFINITE` (1: a NaN/inf input or setting; the output is the safe output —
0 for increments, i.e. hold the settings, else the previous output in `step` or the nominal
setting), `{up}_FLAG_OUTPUT_NONFINITE` (2), `{up}_FLAG_ACTION_BOUND` (4),
`{up}_FLAG_RATE_LIMIT` (8), `{up}_FLAG_SAFE_RANGE` (16).

Constants: `{up}_SHA256`, `{up}_LEARNER`, `{up}_VERSION`, `{up}_PROBLEM`, `{up}_REAL`.

`test_vectors.h` holds {man['test_vectors']['n']} inputs and the Python policy's outputs;
`{name}_test.c` runs them:

```text
cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -ffp-contract=off {name}.c {name}_test.c \
   -lm -o {name}_test
./{name}_test {TOLERANCE[real]:g}
```
"""


def _timing(fn: Callable[[], Any], repeat: int) -> float:
    fn()
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeat)
    return float(best)


def _measure(m: ExportModel, folder: Path, x: Array, s: Array | None) -> dict[str, float]:
    """Per-call time of the export (one row through the batch entry, amortised over a batch of
    rows: the call's own cost without ctypes overhead) and of the Python ``predict`` (one row)."""
    pol = load_export(folder)
    rows = np.repeat(x[:1], 2000, axis=0)
    srows = None if s is None else np.repeat(s[:1], 2000, axis=0)
    batch = _timing(lambda: pol.predict(rows, settings=srows), 5) / rows.shape[0]
    one = _timing(lambda: pol.predict(x[0], settings=None if s is None else s[0]), 200)
    py = _timing(lambda: m.predict(x[:1], None if s is None else s[:1]), 200)
    return {"export_per_call_s": batch, "export_ctypes_call_s": one, "python_predict_s": py}


def export_policy(
    policy: Any,
    out: str | Path,
    *,
    target: str = "c",
    real: str = "double",
    name: str = "gait_policy",
    problem: Any = None,
    envelope: Envelope | None = None,
    covariance: bool = False,
    n_vectors: int = 64,
    seed: int = 0,
    states: Any = None,
    check: bool = True,
    measure: bool = True,
) -> ExportResult:
    """Export ``policy`` (a fitted learner, a policy artifact directory or a BO session) to the
    folder ``out`` (see the module docstring); returns what was written and measured.

    ``target``: ``"c"`` or ``"onnx"``; ``real``: ``"double"`` or ``"float"``; ``name``: the C
    prefix; ``problem`` / ``envelope``: the envelope (:func:`learners.export.export_model`);
    ``covariance``: GMR's conditional covariance too (C); ``n_vectors`` seeded test inputs
    (``seed``) after the given ``states``; ``check``: compile and run the test vectors
    (tolerance 1e-12 relative in double, 1e-5 in float) or, for ONNX, compare onnxruntime to
    ``predict`` (1e-5); ``measure``: footprint and per-call times.
    """
    if target not in ("c", "onnx"):
        raise ConfigError(f"gait export: --target must be c or onnx, got {target!r}")
    if real not in ("double", "float"):
        raise ConfigError(f"gait export: --real must be double or float, got {real!r}")
    name = _identifier(name)
    m = export_model(policy, problem=problem, envelope=envelope, covariance=covariance)
    if states is not None:
        m.sample_states = np.asarray(states, dtype=np.float64)
    x, s = test_inputs(m, n_vectors, seed)
    raw = m.predict(x, s)
    expected = np.array([apply_envelope(m.envelope, raw[i], None if s is None else s[i])[0]
                         for i in range(x.shape[0])]).reshape(x.shape[0], m.n_out)
    dest = Path(out)
    if dest.exists() and (not dest.is_dir() or (any(dest.iterdir())
                                                and not (dest / MANIFEST).is_file())):
        raise ConfigError(f"{dest}: exists and is not an export folder; refusing to overwrite "
                          "it — choose another --out")
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent))
    lines: list[str] = []
    try:
        files: dict[str, str] = {}
        man: dict[str, Any] = {
            "format": MANIFEST_FORMAT, "format_version": 1, "target": target, "real": real,
            "name": name, "learner": m.learner, "kind": m.kind, "source": m.source,
            "sha256": m.sha256, "toolkit_version": VERSION, "problem": m.problem,
            "n_in": m.n_in, "n_out": m.n_out, "state_names": m.state_names,
            "action_names": m.action_names, "uses_settings": m.uses_settings,
            # the settings in force reach the C in replay too when its clamps need them (an
            # increment problem's safe range), so replay runs what NAME_step does on the device
            "feeds_settings": m.uses_settings or _clamps_settings(m.envelope),
            "envelope": m.envelope.to_dict(), "extra": m.extra,
            "test_vectors": {"n": int(x.shape[0]), "seed": seed},
        }
        if target == "c":
            src = c_sources(m, name, real)
            (tmp / f"{name}.h").write_text(src.header, encoding="utf-8")
            (tmp / f"{name}.c").write_text(src.source, encoding="utf-8")
            (tmp / "test_vectors.h").write_text(test_vectors_header(name, x, s, raw, expected),
                                                encoding="utf-8")
            (tmp / f"{name}_test.c").write_text(test_main(name), encoding="utf-8")
        else:
            from learners.export.onnx import OPSET, write_onnx

            write_onnx(m, tmp / "policy.onnx", real)
            man["onnx"] = {"file": "policy.onnx", "opset": OPSET}
        for f in sorted(tmp.iterdir()):
            files[f.name] = file_sha256(f)
        man["files"] = files
        (tmp / MANIFEST).write_text(json.dumps(man, indent=2, allow_nan=False) + "\n",
                                    encoding="utf-8")
        if check:
            man["check"] = _check(m, tmp, name, real, target, x, s, expected, lines)
        if measure:
            if target == "c":
                from learners.export.build import footprint

                fp = footprint(tmp, name, real)
                man["footprint"] = fp.to_dict()
                lines.append(f"object: text {fp.text_bytes} B, data {fp.data_bytes} B, bss "
                             f"{fp.bss_bytes} B ({real}); stack: {name}_step "
                             f"{fp.stack_step_bytes} B, {name}_predict {fp.stack_predict_bytes} B")
            tm = _measure(m, tmp, x, s)
            man["timing"] = tm
            lines.append(f"per call: {target} {tm['export_per_call_s'] * 1e6:.3g} µs "
                         f"(through ctypes/ort, one row: {tm['export_ctypes_call_s'] * 1e6:.3g} "
                         f"µs), Python predict {tm['python_predict_s'] * 1e6:.3g} µs")
        (tmp / MANIFEST).write_text(json.dumps(man, indent=2, allow_nan=False) + "\n",
                                    encoding="utf-8")
        (tmp / "README.md").write_text(_readme(m, name, real, target, man), encoding="utf-8")
        shutil.rmtree(tmp / ".build", ignore_errors=True)
        replace_dir(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    head = (f"exported {m.learner} ({m.kind}) -> {dest} [{target}, {real}]; problem "
            f"{m.problem or 'none'}")
    return ExportResult(dest, man, [head, *lines])


def _check(m: ExportModel, folder: Path, name: str, real: str, target: str, x: Array,
           s: Array | None, expected: Array, lines: list[str]) -> dict[str, Any]:
    if target == "c":
        from learners.export.build import run_test_program

        line = run_test_program(folder, name, TOLERANCE[real])
        lines.append(f"test vectors: {line} (tolerance {TOLERANCE[real]:g})")
        return {"test_program": line, "tolerance": TOLERANCE[real]}
    got = load_export(folder).predict(x)
    top = np.max(np.abs(expected), axis=0)
    err = float(np.max(np.abs(got - expected) / np.where(top > 0, top, 1.0)))
    if not err <= 1e-5:
        raise ConfigError(f"gait export: onnxruntime differs from predict by {err:.3g} "
                          "relative (tolerance 1e-5)")
    lines.append(f"onnxruntime vs predict: max relative error {err:.3g} over {x.shape[0]} "
                 "inputs (tolerance 1e-5)")
    return {"onnx_max_rel_error": err, "tolerance": 1e-5}
