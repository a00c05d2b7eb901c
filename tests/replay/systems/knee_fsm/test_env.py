"""The gymnasium Env around the knee FSM simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.spaces import Box

from gaitdata.errors import ConfigError
from replay.systems.knee_fsm.env import KneeFSM, cost_u
from replay.systems.knee_fsm.physics import NOMINAL_IMPEDANCE, SAFE_RANGE, SimConfig
from replay.systems.knee_fsm.problem import PHASES, action_bounds

DEG = math.pi / 180.0


def _box(env: KneeFSM) -> Box:
    space = env.action_space
    assert isinstance(space, Box)
    return space


def test_spaces_follow_table_i() -> None:
    env = KneeFSM()
    b = np.concatenate([action_bounds(p) for p in PHASES])
    np.testing.assert_array_equal(_box(env).low, -1.0)
    np.testing.assert_array_equal(_box(env).high, 1.0)
    np.testing.assert_allclose(env.action_scale, b[:, 1])  # Table I is symmetric
    np.testing.assert_allclose(env.action_scale, -b[:, 0])
    assert env.observation_space.shape == (8,)
    assert env.action_space.shape == (12,)
    # θe of SWF may move ±2° per update, the other phases ±1°
    assert env.action_scale[8] == pytest.approx(2 * DEG, rel=1e-12)
    assert env.action_scale[2] == pytest.approx(1 * DEG, rel=1e-12)


def test_reset_samples_inside_safe_range_and_is_seeded() -> None:
    env = KneeFSM()
    o1, i1 = env.reset(seed=3)
    imp1 = i1["impedance"]
    assert np.all(imp1 >= SAFE_RANGE[:, 0]) and np.all(imp1 <= SAFE_RANGE[:, 1])
    o2, i2 = env.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(imp1, i2["impedance"])
    _, i3 = env.reset(seed=4)
    assert not np.array_equal(imp1, i3["impedance"])
    assert o1.dtype == np.float32 and env.observation_space.contains(o1)


def test_reset_options_and_reward_is_minus_eq7() -> None:
    env = KneeFSM(max_updates=2)
    obs, info = env.reset(seed=0, options={"impedance": NOMINAL_IMPEDANCE, "subject": 5})
    np.testing.assert_array_equal(info["impedance"], NOMINAL_IMPEDANCE)
    assert info["subject"] == 5
    x0 = info["x"]
    np.testing.assert_allclose(obs, x0.astype(np.float32))
    a = np.zeros(12, dtype=np.float32)
    a[2] = 1.0
    u = a * env.action_scale
    _, r, term, trunc, info1 = env.step(a)
    assert r == pytest.approx(-cost_u(x0, u))
    assert not term and not trunc
    np.testing.assert_allclose(info1["impedance"], NOMINAL_IMPEDANCE + u)
    np.testing.assert_allclose(info1["increment"], u)
    _, _, term, trunc, _ = env.step(np.zeros(12, dtype=np.float32))
    assert trunc and not term  # max_updates reached


def test_cost_u_known_answer() -> None:
    """On the edge of the band (2°, 2 %) a phase costs 10 + 1; a maximal update costs 3."""
    x = np.tile([2 * DEG, 0.02], 4)
    assert cost_u(x, np.zeros(12)) == pytest.approx(44.0)
    b = np.concatenate([action_bounds(p) for p in PHASES])[:, 1]
    assert cost_u(np.zeros(8), b) == pytest.approx(12.0)
    assert cost_u(np.zeros(8), -b) == pytest.approx(12.0)


def test_actions_are_clipped_to_the_box() -> None:
    env = KneeFSM()
    env.reset(seed=1, options={"impedance": NOMINAL_IMPEDANCE})
    big = np.full(12, 1e3, dtype=np.float32)
    _, _, _, _, info1 = env.step(big)
    np.testing.assert_allclose(info1["impedance"] - NOMINAL_IMPEDANCE, env.action_scale, rtol=1e-12)


def test_unsafe_walk_terminates() -> None:
    imp = NOMINAL_IMPEDANCE.copy()
    imp[6], imp[8] = 2.0 / DEG, 170.0 * DEG  # swing flexion driven far past the knee's range
    env = KneeFSM(config=SimConfig(noise=0.0))
    env.reset(seed=0, options={"impedance": imp})
    _, _, term, trunc, _ = env.step(np.zeros(12, dtype=np.float32))
    assert term and not trunc


def test_bad_use_raises_config_errors() -> None:
    env = KneeFSM()
    with pytest.raises(ConfigError, match="before reset"):
        env.step(np.zeros(12, dtype=np.float32))
    with pytest.raises(ConfigError, match="options"):
        env.reset(options={"impedence": NOMINAL_IMPEDANCE})
    with pytest.raises(ConfigError, match="impedance shape"):
        env.reset(options={"impedance": np.zeros(3)})
    with pytest.raises(ConfigError, match="max_updates"):
        KneeFSM(max_updates=0)
