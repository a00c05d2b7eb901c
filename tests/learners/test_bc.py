"""BehaviourCloning: known answers, determinism, the validation split, export, frames, CLI."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import learners
from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.frames import Frames, select
from gaitdata.lerobot import Dataset, DatasetWriter, Feature
from learners.bc import BehaviourCloning


def _linear(n: int = 800, seed: int = 0) -> Frames:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (n, 2))
    y = 2.0 * x[:, :1] - x[:, 1:2] + 5.0
    return Frames(x, y, x_names=["a_rad", "b_rad_s"], y_names=["torque_nm"],
                  episode=np.arange(n) * 8 // n)


def test_learns_a_linear_map_to_small_validation_error() -> None:
    bc = BehaviourCloning(hidden_sizes=[32], epochs=60, batch_size=32, learning_rate=3e-3).fit(
        _linear())
    assert bc.val_mae_.shape == (60, 1) and bc.history_.shape == (60, 2)
    assert bc.val_mae_[-1, 0] < 0.05 < bc.val_mae_[0, 0]
    np.testing.assert_allclose(bc.predict(np.array([0.5, -0.5])), [6.5], atol=0.1)
    s = bc.summary()
    assert s["n_train"] + s["n_val"] == 800 and len(s["history"]) == 60


def test_validation_holds_out_whole_episodes_chosen_by_seed() -> None:
    fr = _linear()
    a = BehaviourCloning(epochs=1, validation_split=0.25, seed=1).fit(fr)
    assert a.n_val_ == 200 and a.n_train_ == 600  # 2 of 8 episodes of 100 frames
    rows = (fr.X, fr.Y)  # no episode column: rows are held out
    b = BehaviourCloning(epochs=1, validation_split=0.1).fit(rows)
    assert b.n_val_ == 80
    c = BehaviourCloning(epochs=1, validation_split=0.0).fit(rows)
    assert c.n_val_ == 0 and c.summary()["val_mse"] is None


def test_seed_decides_the_weights() -> None:
    fr = _linear(200)
    a = BehaviourCloning(epochs=2, hidden_sizes=[8]).fit(fr)
    b = BehaviourCloning(epochs=2, hidden_sizes=[8]).fit(fr)
    c = BehaviourCloning(epochs=2, hidden_sizes=[8], seed=1).fit(fr)
    for k in a.weights_:
        np.testing.assert_array_equal(a.weights_[k], b.weights_[k])
    assert not np.array_equal(a.weights_["0.weight"], c.weights_["0.weight"])


def test_fit_pins_one_thread_and_restores_it() -> None:
    import torch

    before = torch.get_num_threads()
    BehaviourCloning(epochs=1).fit(_linear(100))
    assert torch.get_num_threads() == before


@given(perm_seed=st.integers(0, 10_000))
def test_predictions_do_not_depend_on_the_batch(perm_seed: int) -> None:
    bc = _FITTED
    x = np.random.default_rng(3).uniform(-1, 1, (25, 2))
    perm = np.random.default_rng(perm_seed).permutation(25)
    np.testing.assert_array_equal(bc.predict(x)[perm], bc.predict(x[perm]))


_FITTED = BehaviourCloning(epochs=2, hidden_sizes=[16, 16], activation="tanh").fit(_linear(200))


@pytest.mark.parametrize("activation", ["relu", "tanh", "elu", "gelu"])
def test_torchscript_export_matches_predict(activation: str, tmp_path: Path) -> None:
    import torch

    bc = BehaviourCloning(epochs=2, hidden_sizes=[16, 16], activation=activation).fit(
        _linear(200))
    m = torch.jit.load(str(bc.export(tmp_path / "policy.ts")))
    x = np.random.default_rng(4).uniform(-2, 2, (50, 2))
    y = m(torch.from_numpy(x)).detach().numpy()
    np.testing.assert_allclose(y, bc.predict(x), rtol=0, atol=1e-5)
    y32 = m(torch.from_numpy(x.astype(np.float32))).detach().numpy()
    np.testing.assert_allclose(y32, bc.predict(x.astype(np.float32)), rtol=0, atol=1e-5)


def test_export_runs_in_a_process_without_the_toolkit(tmp_path: Path) -> None:
    bc = BehaviourCloning(epochs=2, hidden_sizes=[16, 16]).fit(_linear(200))
    path = bc.export(tmp_path / "policy.ts")
    x = np.random.default_rng(4).uniform(-2, 2, (50, 2))
    np.save(tmp_path / "x.npy", x)
    script = (
        "import sys, numpy as np, torch\n"
        f"m = torch.jit.load({str(path)!r})\n"
        f"x = np.load({str(tmp_path / 'x.npy')!r})\n"
        f"np.save({str(tmp_path / 'y.npy')!r}, m(torch.from_numpy(x)).detach().numpy())\n"
        "assert not {'gaitdata', 'learners', 'replay'} & set(sys.modules)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run([sys.executable, "-c", script], check=True, cwd=tmp_path, env=env)
    np.testing.assert_allclose(np.load(tmp_path / "y.npy"), bc.predict(x), rtol=0, atol=1e-5)


def test_bad_data_is_reported(tmp_path: Path) -> None:
    bc = BehaviourCloning(epochs=1)
    with pytest.raises(DatasetFormatError, match="non-finite values in X"):
        bc.fit((np.array([[np.nan], [1.0]]), np.array([1.0, 2.0])))
    with pytest.raises(DatasetFormatError, match="must be"):
        bc.fit((np.zeros((5, 2)), np.zeros((4, 1))))
    with pytest.raises(DatasetFormatError, match="fit expects frames"):
        bc.fit("frames.parquet")
    fitted = BehaviourCloning(epochs=1).fit(_linear(100))
    with pytest.raises(ConfigError,
                       match=r"predict expects \(n, 2\) observations \(a_rad, b_rad_s\)"):
        fitted.predict(np.zeros((3, 5)))


def _dataset(root: Path) -> Path:
    rng = np.random.default_rng(0)
    feats = {
        "observation.state": Feature("float64", (3,), ["q_rad", "qd_rad_s", "h_m"],
                                     extra={"unit": ["rad", "rad/s", "m"]}),
        "action": Feature("float64", (1,), ["ankle_r_torque_nm"], extra={"unit": ["N·m"]}),
    }
    with DatasetWriter(root, fps=100, features=feats) as w:
        for _ in range(4):
            x = rng.uniform(-1, 1, (100, 3))
            w.add_episode({"observation.state": x, "action": 3.0 * x[:, :1] - x[:, 2:3]},
                          task="walk")
    return root


def test_fits_the_frames_the_data_layer_selects(tmp_path: Path) -> None:
    ds = Dataset.open(_dataset(tmp_path / "ds"))
    fr = select(ds, x=["observation.state"], y=["action"])
    assert fr.X.shape == (400, 3)
    assert fr.x_names == ["observation.state.q_rad", "observation.state.qd_rad_s",
                          "observation.state.h_m"]
    np.testing.assert_array_equal(np.unique(fr.episode), [0, 1, 2, 3])
    part = select(ds, x=["observation.state.h_m", "observation.state.q_rad"], y=["action"])
    np.testing.assert_array_equal(part.X, fr.X[:, [2, 0]])
    bc = BehaviourCloning(epochs=2, hidden_sizes=[8], validation_split=0.25).fit(part)
    assert bc.n_val_ == 100  # one whole episode of the four
    assert bc.x_units_ == list(part.x_units) and bc.y_units_ == ["N·m"]


def test_gait_fit_bc_writes_artifact_and_export(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    ds = _dataset(tmp_path / "ds")
    cfg = tmp_path / "bc.toml"
    cfg.write_text("hidden_sizes = [16]\nepochs = 3\nbatch_size = 32\nvalidation_split = 0.25\n"
                   '[frames]\nx = ["observation.state.q_rad", "observation.state.h_m"]\n'
                   'y = ["action"]\n')
    status, out, err = run_gait("fit", "bc", ds, "--config", cfg, "--out", tmp_path / "pol",
                                "--json")
    assert status == 0, err
    summary = json.loads(out)
    assert summary["learner"] == "BehaviourCloning" and summary["n_val"] == 100
    assert {"policy.json", "weights.safetensors", "policy.ts", "training.png"} <= set(
        summary["files"])
    pol = learners.load(tmp_path / "pol")
    assert pol.x_names_ == ["observation.state.q_rad",  # type: ignore[attr-defined]
                            "observation.state.h_m"]
    status, _, err = run_gait("fit", "bc", ds, "--config", tmp_path / "missing.toml", "--out",
                              tmp_path / "p2")
    assert status == 2 and "cannot read the config file" in err
    cfg.write_text("epochs = 3\n")
    status, _, err = run_gait("fit", "bc", ds, "--config", cfg, "--out", tmp_path / "p3")
    assert status == 2 and "[frames] table" in err
