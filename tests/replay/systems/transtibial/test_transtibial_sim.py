"""The transtibial MuJoCo walker: Env contract, limb conditions, expert, fall predicate, metrics."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from gaitdata.errors import ConfigError
from replay.systems.transtibial.env import FALL_REWARD, STEP_REWARD, TranstibialEnv
from replay.systems.transtibial.model import (
    CONDITIONS,
    OBSERVATION_NAMES,
    OBSERVATION_SETS,
    PAPER_DIMS,
    load_model,
    observation_indices,
)
from replay.systems.transtibial.physics import Walker, WalkerConfig
from replay.systems.transtibial.protocol import (
    Episode,
    compare,
    cycle_profiles,
    heel_strikes,
    rollout,
)


@pytest.mark.parametrize("obs_set", sorted(OBSERVATION_SETS))
def test_check_env_passes_without_any_warning(obs_set: str) -> None:
    env = TranstibialEnv(observation_set=obs_set, max_steps=40)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (len(OBSERVATION_SETS[obs_set]),)


def test_observation_sets_mirror_the_papers_tables() -> None:
    assert {k: len(v) for k, v in OBSERVATION_SETS.items()} == {"full": 17, "reduced": 11,
                                                               "minimal": 10}
    assert PAPER_DIMS == {"full": 36, "reduced": 22, "minimal": 16}
    reduced = [OBSERVATION_NAMES[i] for i in observation_indices("reduced")]
    minimal = [OBSERVATION_NAMES[i] for i in observation_indices("minimal")]
    # reduced sets see no left-leg state; minimal drops the pelvis angular velocity (Table III)
    assert not any(n.endswith(("_l_rad", "_l_rad_s")) for n in reduced)
    assert set(reduced) - set(minimal) == {"pelvis_pitch_rate_rad_s"}
    with pytest.raises(ConfigError, match="unknown observation set 'tiny'"):
        observation_indices("tiny")


def test_limb_conditions_set_the_papers_mass_properties() -> None:
    orig, pros = load_model("original"), load_model("prosthesis")
    import mujoco

    shank = mujoco.mj_name2id(pros.model, mujoco.mjtObj.mjOBJ_BODY, "shank_r")
    foot = mujoco.mj_name2id(pros.model, mujoco.mjtObj.mjOBJ_BODY, "foot_r")
    # socket 0.4 kg + motor 0.6 kg, foot 0.5 kg (Fig. 2); centre of mass (0.4·0.10 + 0.6·0.35) m
    assert pros.model.body_mass[shank] == pytest.approx(1.0)
    assert pros.model.body_mass[foot] == pytest.approx(0.5)
    assert pros.model.body_ipos[shank][2] == pytest.approx(-0.25)
    assert orig.model.body_mass[shank] == pytest.approx(3.0)
    assert orig.total_mass_kg - pros.total_mass_kg == pytest.approx(2.5)
    pros_i, orig_i = (CONDITIONS[c].shank_inertia_kgm2[1] for c in ("prosthesis", "original"))
    assert pros_i < orig_i
    with pytest.raises(ConfigError, match="unknown condition 'robotic'"):
        load_model("robotic")


@pytest.mark.parametrize("condition", ["original", "prosthesis"])
def test_expert_walks_and_ankle_torque_matters(condition: str) -> None:
    expert, bad = rollout(None, condition=condition, seeds=[3], max_steps=1500) + rollout(
        lambda o: np.full(len(o), -0.3 * 120.0), condition=condition, seeds=[3], max_steps=1500)
    assert not expert.fell and expert.steps_before_fall == 1500
    assert expert.distance_m > 3.0  # walks forward, ~0.5 m/s
    assert len(heel_strikes(expert.fsm)) >= 10
    # a constant 36 N·m plantarflexion torque on the prosthesis tips the walker (fall predicate)
    assert bad.fell and bad.steps_before_fall < 1500


def test_reward_is_eq1_and_a_fall_terminates() -> None:
    env = TranstibialEnv(max_steps=2000)
    env.reset(seed=1)
    rewards, terminated, truncated = [], False, False
    while not (terminated or truncated):
        _, r, terminated, truncated, info = env.step(np.array([-0.3], dtype=np.float32))
        rewards.append(r)
        assert math.isfinite(info["expert_ankle_nm"])
    assert terminated and not truncated
    assert rewards[-1] == FALL_REWARD and set(rewards[:-1]) == {STEP_REWARD}
    env.reset(seed=1)
    for _ in range(5):
        _, _, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
    assert not terminated


def test_env_truncates_at_max_steps_and_reset_is_seeded() -> None:
    env = TranstibialEnv(max_steps=3)
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    out = [env.step(np.zeros(1, dtype=np.float32)) for _ in range(3)]
    assert [o[3] for o in out] == [False, False, True]


def test_walker_config_is_validated() -> None:
    with pytest.raises(ConfigError) as info:
        WalkerConfig(control_dt_s=0.005, timestep_s=0.002, max_pitch_rad=5.0)
    assert len(info.value.problems) == 2
    w = Walker(WalkerConfig())
    assert w.config.substeps == 5


def _synthetic(n_cycles: int, length: int, offset_rad: float = 0.0) -> Episode:
    fsm = np.tile(np.repeat([0, 1, 2, 3], length // 4), n_cycles)
    t = np.arange(len(fsm))
    obs = np.zeros((len(fsm), 17))
    obs[:, 4] = 0.2 * np.sin(2 * np.pi * t / length) + offset_rad
    return Episode(seed=0, condition="original", obs=obs, applied_nm=10.0 * obs[:, 4],
                   expert_nm=10.0 * obs[:, 4], fsm=fsm, fell=False, steps_before_fall=len(fsm),
                   distance_m=0.0)


def test_heel_strikes_and_cycle_metrics_known_answer() -> None:
    ep = _synthetic(14, 40)
    np.testing.assert_array_equal(heel_strikes(ep.fsm), 40 * np.arange(1, 14))
    prof = cycle_profiles(ep)
    assert prof is not None and prof.n_cycles == 10 and prof.angle_rad.shape == (101,)
    assert compare([ep], [ep]) == {"angle_mae_deg": 0.0, "torque_mae_nm": 0.0,
                                   "steps_before_fall": float(len(ep.fsm))}
    shifted = compare([_synthetic(14, 40, offset_rad=math.radians(2.0))], [ep])
    assert shifted["angle_mae_deg"] == pytest.approx(2.0, abs=1e-6)
    assert shifted["torque_mae_nm"] == pytest.approx(10.0 * math.radians(2.0), abs=1e-6)
    short = compare([_synthetic(2, 40)], [ep])
    assert short["angle_mae_deg"] is None


class _Constant:
    """A torque policy of the ``minimal`` observation set (checks the columns it is fed)."""

    def __init__(self, torque_nm: float) -> None:
        self.torque_nm = torque_nm
        self.x_names_ = [f"observation.state.{OBSERVATION_NAMES[i]}"
                         for i in observation_indices("minimal")]

    def predict(self, x: np.ndarray) -> np.ndarray:
        assert x.shape[1] == 10
        return np.full((len(x), 1), self.torque_nm)


def test_registered_simulator_gates_a_fall_in_closed_loop() -> None:
    import replay
    from replay import simulators as sims

    info = sims.get("transtibial")
    assert info.spec.n_state == 17 and info.spec.action_names == ["ankle_r_torque_nm"]
    bad = replay.validate(_Constant(-40.0), sim="transtibial", episodes=1, updates=300, seed=0)
    assert not bad.passed
    assert "no_fall_height" in [g.name for g in bad.failed_gates]
    with pytest.raises(ConfigError, match="unknown option 'terrain'"):
        sims.make("transtibial", {"terrain": "stairs"})
