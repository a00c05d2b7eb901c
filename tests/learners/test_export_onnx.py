"""``gait export --target onnx``: the torch MLPs (BC, the ADHDP actor) as ONNX graphs (opset 17)
whose onnxruntime outputs equal ``predict`` to 1e-5."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

import learners
from learners.export import Envelope, export_policy

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def fitted() -> dict[str, tuple[Any, np.ndarray]]:
    out = {}
    for cls in (learners.BehaviourCloning, learners.ADHDP):
        ex = cls.example_data(0)
        out[cls.__name__] = (cls(**ex.params).fit(ex.data), np.asarray(ex.states))
    return out


def _run(path: Path, x: np.ndarray) -> np.ndarray:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    dtype = np.float32 if sess.get_inputs()[0].type == "tensor(float)" else np.float64
    return np.asarray(sess.run(None, {"x": x.astype(dtype)})[0], dtype=np.float64)


@pytest.mark.parametrize("name", ["BehaviourCloning", "ADHDP"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_onnx_equals_predict(fitted: dict[str, Any], name: str, real: str,
                             tmp_path: Path) -> None:
    pol, states = fitted[name]
    res = export_policy(pol, tmp_path / "o", target="onnx", real=real, states=states,
                        measure=False)
    man = json.loads((res.folder / "export.json").read_text())
    assert man["onnx"] == {"file": "policy.onnx", "opset": 17}
    model = onnx.load(str(res.folder / "policy.onnx"))
    onnx.checker.check_model(model)
    assert [o.version for o in model.opset_import if o.domain in ("", "ai.onnx")] == [17]
    x = np.random.default_rng(2).normal(size=(50, states.shape[1])) * np.std(states, axis=0)
    want = np.atleast_2d(pol.predict(x)).reshape(50, -1)
    got = _run(res.folder / "policy.onnx", x)
    scale = np.max(np.abs(want), axis=0)
    assert np.max(np.abs(got - want) / scale) <= 1e-5
    # learners.load runs the same graph
    np.testing.assert_allclose(learners.load(res.folder).predict(x), got, rtol=0, atol=0)


def test_onnx_graph_carries_the_action_bounds(fitted: dict[str, Any], tmp_path: Path) -> None:
    pol, _ = fitted["BehaviourCloning"]
    x = np.random.default_rng(4).uniform(-1, 1, (40, 3))
    raw = pol.predict(x)
    lo, hi = np.quantile(raw, 0.25, axis=0), np.quantile(raw, 0.75, axis=0)
    inf = np.full(2, np.inf)
    env = Envelope("absolute", lo, hi, inf, -inf, inf, 0.5 * (lo + hi))
    res = export_policy(pol, tmp_path / "b", target="onnx", envelope=env, measure=False)
    got = _run(res.folder / "policy.onnx", x)
    np.testing.assert_allclose(got, np.clip(raw, lo, hi), rtol=1e-12, atol=1e-15)
