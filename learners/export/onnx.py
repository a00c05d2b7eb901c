"""ONNX graphs for the torch MLPs: behaviour cloning and the ADHDP actor (opset :data:`OPSET`).

The graph is built node by node from the fitted weights (``onnx.helper``), in ``float`` or
``double``: input ``x`` (N, n_in), output ``u`` (N, n_out), the same arithmetic as ``predict``
(standardise, the layers, the activation; for the actor tanh, the clip to ±60, the sigmoid and the
width mapping), then the action bounds of the envelope as ``Max``/``Min`` (finite bounds only).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.errors import ConfigError
from learners.export.model import ExportModel

__all__ = ["OPSET", "onnx_model", "write_onnx"]

OPSET = 17
"""The ONNX opset of every exported graph."""


def _require() -> Any:
    try:
        import onnx
    except ImportError as err:
        raise ConfigError("gait export --target onnx needs onnx and onnxruntime: "
                          "pip install 'gaitdata[export]'") from err
    return onnx


def onnx_model(m: ExportModel, real: str = "double") -> Any:
    """The ``onnx.ModelProto`` of a ``"mlp"`` or ``"actor"`` :class:`ExportModel`."""
    onnx = _require()
    from onnx import TensorProto, helper, numpy_helper

    if m.kind not in ("mlp", "actor"):
        raise ConfigError(f"gait export --target onnx: only the torch MLPs (BehaviourCloning, "
                          f"the ADHDP actor) go to ONNX, not a {m.learner}; use --target c")
    dt = np.float32 if real == "float" else np.float64
    elem = TensorProto.FLOAT if real == "float" else TensorProto.DOUBLE
    inits: list[Any] = []
    nodes: list[Any] = []
    count = [0]

    def const(name: str, a: Any) -> str:
        inits.append(numpy_helper.from_array(np.asarray(a, dtype=dt), name))
        return name

    def node(op: str, *inputs: str) -> str:
        count[0] += 1
        out = f"t{count[0]}"
        nodes.append(helper.make_node(op, list(inputs), [out]))
        return out

    a = m.arrays
    t = "x"
    if m.kind == "mlp":
        t = node("Div", node("Sub", t, const("x_mean", a["XM"])), const("x_std", a["XSD"]))
        n_layers = len(m.meta["layers"])
        for n in range(n_layers):
            t = node("Add", node("MatMul", t, const(f"W{n}", a[f"W{n}"].T)),
                     const(f"b{n}", a[f"B{n}"]))
            if n < n_layers - 1:
                act = m.meta["activation"]
                if act == "relu":
                    t = node("Relu", t)
                elif act == "tanh":
                    t = node("Tanh", t)
                elif act == "elu":
                    t = node("Elu", t)
                else:  # exact gelu: 0.5 x (1 + erf(x / sqrt 2))
                    e = node("Erf", node("Div", t, const(f"sqrt2_{n}", math.sqrt(2.0))))
                    t = node("Mul", node("Mul", t, const(f"half_{n}", 0.5)),
                             node("Add", e, const(f"one_{n}", 1.0)))
        t = node("Add", node("Mul", t, const("y_std", a["YSD"])), const("y_mean", a["YM"]))
    else:
        t = node("Div", t, const("x_scale", a["XS"]))
        t = node("Tanh", node("Add", node("MatMul", t, const("W1", a["W1"].T)),
                              const("b1", a["B1"])))
        t = node("Add", node("MatMul", t, const("w2", a["W2"].reshape(-1, 1))),
                 const("b2", a["B2"]))
        t = node("Clip", t, const("lo60", -60.0), const("hi60", 60.0))
        t = node("Sigmoid", t)
        d_min, rho = float(a["DMAP"][0]), float(a["DMAP"][1])
        t = node("Add", node("Mul", t, const("span", rho - d_min)), const("d_min", d_min))
    env = m.envelope
    big = float(np.finfo(dt).max)
    lo = np.where(np.isfinite(env.action_low), env.action_low, -big)
    hi = np.where(np.isfinite(env.action_high), env.action_high, big)
    if np.any(np.isfinite(env.action_low)):
        t = node("Max", t, const("action_low", lo))
    if np.any(np.isfinite(env.action_high)):
        t = node("Min", t, const("action_high", hi))
    nodes.append(helper.make_node("Identity", [t], ["u"]))
    graph = helper.make_graph(
        nodes, f"{m.learner}_policy",
        [helper.make_tensor_value_info("x", elem, ["N", m.n_in])],
        [helper.make_tensor_value_info("u", elem, ["N", m.n_out])],
        initializer=inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="gaitdata gait export")
    model.ir_version = min(model.ir_version, 8)
    onnx.checker.check_model(model)
    return model


def write_onnx(m: ExportModel, path: Path, real: str = "double") -> Path:
    """Write the ONNX graph of ``m`` to ``path``."""
    path.write_bytes(onnx_model(m, real).SerializeToString())
    return path
