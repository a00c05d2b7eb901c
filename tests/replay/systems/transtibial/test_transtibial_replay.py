"""Expert demonstrations as a dataset, open-loop replay of a BC policy, and the il-vs-rl demo."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import learners
from gaitdata.frames import Frames
from gaitdata.lerobot import Dataset
from replay.logged import open_loop
from replay.systems.transtibial.expert import FSM_STATES
from replay.systems.transtibial.model import OBSERVATION_NAMES, observation_indices
from replay.systems.transtibial.record import record_demonstrations


@pytest.fixture(scope="module")
def demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("tt") / "demos"
    return record_demonstrations(root, condition="prosthesis", seeds=[0, 1, 2], steps=400)


def test_demonstrations_are_a_valid_dataset_with_units_and_phases(demos: Path) -> None:
    ds = Dataset.open(demos)
    assert ds.num_episodes == 3 and ds.num_frames == 1200 and ds.fps == 100
    st = ds.features["observation.state"]
    assert st["names"] == list(OBSERVATION_NAMES) and st["unit"][0] == "m"
    assert ds.features["observation.fsm_phase"]["labels"] == list(FSM_STATES)
    assert ds.episode_metadata(1)["condition"] == "prosthesis"
    # without noise the applied torque is the expert's label
    np.testing.assert_array_equal(ds.to_numpy("action"), ds.to_numpy("observation.applied_torque"))


def test_dart_noise_perturbs_the_applied_torque_and_keeps_the_experts_label(
        tmp_path: Path) -> None:
    from replay.systems.transtibial.record import record_episode

    ds = Dataset.open(record_demonstrations(tmp_path / "dart", condition="original", seeds=[0],
                                            steps=300, action_noise_nm=5.0))
    label = ds.to_numpy("action").reshape(-1)
    diff = ds.to_numpy("observation.applied_torque").reshape(-1) - label
    assert 3.5 < float(np.std(diff)) < 6.5 and abs(float(np.mean(diff))) < 1.5
    assert ds.episode_metadata(0)["action_noise_nm"] == 5.0
    # the label is the expert's clean torque in the state the noisy roll-out reached
    ep = record_episode("original", 0, 300, action_noise_nm=5.0)
    np.testing.assert_allclose(ep.expert_nm, label, atol=1e-4)
    assert not np.allclose(ep.obs, record_episode("original", 0, 300).obs)


def test_open_loop_replay_of_bc_reports_per_dimension_phase_and_support(
        demos: Path, tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    idx = list(observation_indices("minimal"))
    ds = Dataset.open(demos)
    x = ds.to_numpy("observation.state", episodes=[0, 1])[:, idx]
    y = ds.to_numpy("action", episodes=[0, 1])
    bc = learners.BehaviourCloning(hidden_sizes=[32], epochs=5, validation_split=0.0).fit(
        Frames(x, y.reshape(-1, 1), x_names=[OBSERVATION_NAMES[i] for i in idx],
               y_names=["ankle_r_torque_nm"]))
    bc.save(tmp_path / "pol")
    rep = open_loop(tmp_path / "pol", demos, episodes=[2])
    assert rep.mode == "frame" and rep.config["state_dims"] == idx
    assert rep.n_samples == 400 and list(rep.metrics) == ["ankle_r_torque_nm"]
    np.testing.assert_allclose(rep.predicted, bc.predict(ds.to_numpy("observation.state",
                                                                     episodes=[2])[:, idx]))
    assert set(rep.per_phase) <= set(FSM_STATES) and len(rep.per_phase) >= 3
    assert sum(m["ankle_r_torque_nm"]["n"] for m in rep.per_phase.values()) == 400
    sup = rep.support
    assert sup is not None and sup["n"] == 400
    lo, hi = bc.support_
    xh = ds.to_numpy("observation.state", episodes=[2])[:, idx]
    assert sup["n_out"] == int(((xh < lo) | (xh > hi)).any(axis=1).sum())
    status, out, err = run_gait("replay", tmp_path / "pol", "--dataset", demos, "--json")
    assert status == 0, err
    doc = json.loads(out)
    assert doc["support"]["n"] == 1200 and "right_stance_a" in doc["per_phase"]
    status, out, _ = run_gait("replay", tmp_path / "pol", "--dataset", demos)
    assert "out-of-support states" in out and "per gait phase" in out


def test_replaying_the_expert_label_gives_zero_error(demos: Path) -> None:
    ds = Dataset.open(demos)
    label = ds.to_numpy("action").reshape(-1, 1)

    class Logged:
        """Returns the logged torque of the frames it is asked about (in dataset order)."""

        def __init__(self) -> None:
            self.x_names_ = list(OBSERVATION_NAMES)

        def predict(self, x: np.ndarray) -> np.ndarray:
            assert x.shape == (len(label), 17)
            return label

    rep = open_loop(Logged(), demos)
    assert rep.metrics["ankle_r_torque_nm"]["mae"] == 0.0
    assert all(m["ankle_r_torque_nm"]["max_abs_error"] == 0.0 for m in rep.per_phase.values())


def test_gait_demo_il_vs_rl_quick_writes_the_fixed_shape(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    status, out, err = run_gait("demo", "il-vs-rl", "--quick", "--out", tmp_path / "d")
    assert status == 0, err
    doc = json.loads((tmp_path / "d" / "comparison.json").read_text())
    assert list(doc) == ["max_steps", "quick", "rows"] and doc["quick"] is True
    assert [(r["observation_set"], r["condition"]) for r in doc["rows"]] == [
        (s, c) for c in ("original", "prosthesis") for s in ("full", "reduced", "minimal")]
    for r in doc["rows"]:
        assert list(r) == ["observation_set", "obs_dim", "condition", "expert", "il", "ppo"]
        assert r["obs_dim"] == len(observation_indices(r["observation_set"]))
        assert list(r["expert"]) == ["steps_before_fall"]
        for who in ("il", "ppo"):
            assert list(r[who]) == ["angle_mae_deg", "torque_mae_nm", "steps_before_fall"]
            assert 1 <= r[who]["steps_before_fall"] <= doc["max_steps"]
            assert r[who]["angle_mae_deg"] is None or r[who]["angle_mae_deg"] >= 0.0
        # the paper's ordering, in every row of the quick run: the clone tracks the expert
        # better than PPO and walks at least as long; a PPO that fell before one full cycle
        # has no error to compare (None), then the clone walked strictly longer
        il, ppo = r["il"], r["ppo"]
        where = (r["condition"], r["observation_set"])
        assert il["angle_mae_deg"] is not None and il["torque_mae_nm"] is not None, where
        assert il["steps_before_fall"] >= ppo["steps_before_fall"], where
        if ppo["angle_mae_deg"] is None:
            assert il["steps_before_fall"] > ppo["steps_before_fall"], where
        else:
            assert il["angle_mae_deg"] < ppo["angle_mae_deg"], where
            assert il["torque_mae_nm"] < ppo["torque_mae_nm"], where
    run = json.loads((tmp_path / "d" / "run.json").read_text())
    assert run["config"]["ppo"]["timesteps"] == 512 and run["wall_time_s"] > 0
    assert run["config"]["demo_action_noise_nm"] == 10.0  # DART demonstrations, every row
    for fig in ("fig6_mae.png", "fig7_steps.png", "fig8_cycles.png"):
        assert (tmp_path / "d" / fig).stat().st_size > 1000
    assert Dataset.open(tmp_path / "d" / "demos-original").num_episodes == 2
    # one DAgger round per row: the clone's roll-outs on the 2 demonstration seeds, relabelled
    assert all(len(r["dagger_steps"]) == 1 and len(r["dagger_steps"][0]) == 2
               for r in run["rows"])
    dagger = Dataset.open(tmp_path / "d" / "dagger-prosthesis-minimal-1")
    assert dagger.num_episodes == 2 and dagger.episode_metadata(0)["dagger_round"] == 1
    assert not np.allclose(dagger.to_numpy("action"), dagger.to_numpy("observation.applied_torque"))
    assert "wrote" in out


def test_the_recipes_bc_config_fits_the_demonstrations(demos: Path, tmp_path: Path,
                                                        run_gait) -> None:  # type: ignore[no-untyped-def]
    recipe = Path(__file__).resolve().parents[4] / "datasets" / "transtibial-sim" / "bc.toml"
    status, out, err = run_gait("fit", "bc", demos, "--config", recipe, "--out", tmp_path / "p",
                                "--json")
    assert status == 0, err
    summary = json.loads(out)
    assert summary["n_train"] == 800 and summary["n_val"] == 400  # 1 of 3 episodes held out
    assert (tmp_path / "p" / "policy.ts").is_file()
    assert learners.load(tmp_path / "p").x_names_[0] == "observation.state.pelvis_height_m"  # type: ignore[attr-defined]
