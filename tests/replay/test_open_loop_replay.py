"""Open-loop replay: metric known answers, the zero-error property, per-phase grouping."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.typing import NDArray
from replay_policies import Lookup, Offset

from gaitdata.errors import ConfigError
from gaitdata.lerobot import DatasetWriter, Feature
from replay.logged import action_metrics, open_loop, open_loop_arrays
from replay.report import write_report


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 30).flatmap(
        lambda n: st.tuples(
            arrays(np.float64, (n, 3), elements=st.floats(-1e3, 1e3), unique=False),
            arrays(np.float64, (n, 2), elements=st.floats(-10, 10)),
        )
    )
)
def test_replaying_the_logged_action_gives_zero_error(xu: tuple[Any, Any]) -> None:
    x, u = xu
    # duplicate states with different actions cannot be replayed by any policy: keep the first
    _, first = np.unique(x, axis=0, return_index=True)
    x, u = x[np.sort(first)], u[np.sort(first)]
    rep = open_loop_arrays(Lookup(x, u), x, u, ["a", "b"])
    for m in rep.metrics.values():
        assert m["mae"] == 0.0 and m["rmse"] == 0.0 and m["max_abs_error"] == 0.0
        assert m["bias"] == 0.0 and m["n"] == len(x)
    assert rep.passed


def test_metrics_known_answer() -> None:
    m = action_metrics(np.array([1.0, 2.0, 3.0, 4.0]), np.array([1.0, 1.0, 5.0, 4.0]))
    # errors 0, +1, −2, 0
    assert m == {
        "mae": 0.75,
        "rmse": pytest.approx(np.sqrt(5 / 4)),
        "max_abs_error": 2.0,
        "bias": -0.25,
        "n": 4,
    }


def test_constant_offset_is_the_bias_per_dimension_and_per_phase() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 4))
    u = rng.normal(size=(50, 2))
    phase = np.array(["STF", "SWF"] * 25)
    rep = open_loop_arrays(
        Offset(Lookup(x, u), np.array([0.5, -2.0])), x, u, ["k", "b"], phase=phase
    )
    assert rep.metrics["k"]["bias"] == pytest.approx(0.5)
    assert rep.metrics["b"]["mae"] == pytest.approx(2.0)
    assert set(rep.per_phase) == {"STF", "SWF"}
    assert rep.per_phase["SWF"]["b"]["bias"] == pytest.approx(-2.0)
    assert rep.per_phase["SWF"]["b"]["n"] == 25


def test_shape_mismatch_is_a_config_error() -> None:
    class Wrong:
        def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.zeros((len(x), 5))

    with pytest.raises(ConfigError, match=r"expected \(4, 2\)"):
        open_loop_arrays(Wrong(), np.zeros((4, 3)), np.zeros((4, 2)), ["a", "b"])


def _frame_dataset(root: Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    rng = np.random.default_rng(1)
    xs, us = [], []
    feats = {
        "observation.state": Feature(
            dtype="float64", shape=(3,), names=["knee_angle", "knee_velocity", "load_z"]
        ),
        "observation.fsm_phase": Feature(dtype="int64", shape=(1,), names=["fsm_state"]),
        "action": Feature(dtype="float64", shape=(1,), names=["knee_torque_nm"]),
    }
    with DatasetWriter(root, fps=100, features=feats) as w:
        for _ in range(2):
            x = rng.normal(size=(40, 3))
            u = rng.normal(size=(40, 1))
            w.add_episode(
                {
                    "observation.state": x,
                    "observation.fsm_phase": (np.arange(40) // 10 % 4)[:, None],
                    "action": u,
                },
                task="walking",
            )
            xs.append(x)
            us.append(u)
    return np.concatenate(xs), np.concatenate(us)


def test_frame_mode_on_a_dataset_with_report(tmp_path: Path) -> None:
    x, u = _frame_dataset(tmp_path / "ds")
    rep = open_loop(Offset(Lookup(x, u), np.array([0.1])), tmp_path / "ds")
    assert rep.mode == "frame" and rep.n_samples == 80
    assert rep.metrics["knee_torque_nm"]["bias"] == pytest.approx(0.1)
    assert set(rep.per_phase) == {"0", "1", "2", "3"}  # no problem: the codes name the phases
    assert rep.dataset["sha256"] and len(rep.dataset["sha256"]) == 64
    paths = write_report(rep, tmp_path / "rep")
    d = json.loads(paths["json"].read_text())
    assert d["passed"] is True and d["kind"] == "open_loop"
    assert d["dataset"]["sha256"] == rep.dataset["sha256"] and "gates" in d
    assert paths["actions"].read_bytes()[:4] == b"\x89PNG"
    assert "knee_torque_nm" in paths["markdown"].read_text()


def test_frame_mode_names_the_phases_by_the_problem(tmp_path: Path) -> None:
    x, u = _frame_dataset(tmp_path / "ds")
    rep = open_loop(Lookup(x, u), tmp_path / "ds", problem="knee-fsm")
    assert rep.mode == "frame"  # the action is no knee impedance vector: no cycle mode
    assert list(rep.per_phase) == ["STF", "STE", "SWF", "SWE"]
    with pytest.raises(ConfigError, match="open_loop_cycles"):
        open_loop(Lookup(x, u), tmp_path / "ds", mode="cycle", problem="force-field")
