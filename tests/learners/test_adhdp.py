"""ADHDP (eq. 8–9, 12–13): TD error and gradients against hand/numeric answers, exact resumption
from a saved artifact, offline fit from tuples with a cost, and online tracking of the goal."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import learners
from gaitdata.errors import DatasetFormatError
from gaitdata.tuples import TupleSet

XS = [0.05, 0.05, 0.05]


def _plant(d: float, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """A toy subject: the peak error grows with the width d (rad); cost in deg² units."""
    ep = math.radians(4.0) * (d / math.radians(20.0)) ** 0.7 + math.radians(0.3) * rng.normal()
    s = np.array([0.01 * rng.normal(), -abs(ep), abs(ep) * 0.6])
    return s, float(1e4 * s[0] ** 2 + 1.5 * math.degrees(s[1]) ** 2 + 1.5 * math.degrees(s[2]) ** 2)


def _online(model: learners.ADHDP, n: int, seed: int = 0) -> learners.ADHDP:
    rng = np.random.default_rng(seed)
    if not model.is_fitted:
        model.initialize(["e_phi", "e_p_rad", "e_rms_rad"], x_scale=XS)
    x = np.zeros(3)
    d = model.explore_action(x)
    for _ in range(n):
        xn, c = _plant(d, rng)
        model.partial_fit(x, d, c, xn)
        x, d = xn, model.explore_action(xn)
    return model


def _numeric_grad(weights: dict[str, np.ndarray], key: str,
                  f: Callable[[], float]) -> np.ndarray:
    """Central differences (step 1e-6) of f with respect to every entry of weights[key]."""
    w = weights[key]
    num = np.zeros_like(w)
    for idx in np.ndindex(w.shape):
        for sgn in (1, -1):
            w[idx] += sgn * 1e-6
            num[idx] += sgn * f() / 2e-6
            w[idx] -= sgn * 1e-6
    return num


def test_td_error_is_eq9_and_the_output_is_rho_sigmoid() -> None:
    m = learners.ADHDP(x_scale=XS, critic_iters=1, actor_iters=0).initialize(
        ["a", "b", "c"], x_scale=XS)
    x, xn = np.array([0.01, -0.02, 0.03]), np.array([0.0, -0.04, 0.02])
    u, r = math.radians(6.0), 12.5
    v_prev = m.value(x[None], [u])[0]
    v_next = m.value(xn[None], m.predict(xn))[0]
    m.partial_fit(x, u, r, xn)
    assert m.history_["td_error"][0] == pytest.approx(r + 0.2 * v_next - v_prev, rel=1e-12)
    a = m.actor_
    h = np.tanh((xn / np.array(XS)) @ a["W1"].T + a["b1"])
    sig = 1.0 / (1.0 + math.exp(-(h @ a["w2"] + a["b2"][0])))
    lo = math.radians(1.0)  # the default width floor d_min
    assert m.predict(xn)[0] == pytest.approx(lo + (math.radians(20.0) - lo) * sig, rel=1e-12)
    d = m.predict(np.random.default_rng(0).normal(0, 1, (50, 3)))
    assert np.all((d > m.d_min) & (d < m.rho))
    # d_min = 0 is eq. 13 exactly: d = ρ·sigmoid
    m0 = learners.ADHDP(x_scale=XS, d_min=0.0).initialize(["a", "b", "c"], x_scale=XS)
    a = m0.actor_
    h = np.tanh((xn / np.array(XS)) @ a["W1"].T + a["b1"])
    want = math.radians(20.0) / (1.0 + math.exp(-(h @ a["w2"] + a["b2"][0])))
    assert m0.predict(xn)[0] == pytest.approx(want, rel=1e-12)


def test_critic_and_actor_steps_follow_the_numeric_gradients() -> None:
    lr = 1e-7
    m = learners.ADHDP(x_scale=XS, critic_iters=1, actor_iters=1, lr_critic=lr, lr_actor=lr,
                       tiers={"uc0": 5.0, "m_up": [50, 60, 70]})
    m.initialize(["a", "b", "c"], x_scale=XS)
    x, xn, u, r = np.array([0.01, -0.02, 0.03]), np.array([0.0, -0.04, 0.02]), 0.1, 30.0
    before_c = {k: v.copy() for k, v in m.critic_.items()}
    before_a = {k: v.copy() for k, v in m.actor_.items()}
    target = r / 10 + 0.2 * m.value(xn[None], m.predict(xn))[0] / 10

    def e_c() -> float:  # ½δ² with the TD target held fixed (value units)
        return 0.5 * (target - m.value(x[None], [u])[0] / 10) ** 2

    num = _numeric_grad(m.critic_, "W1", e_c)
    m.partial_fit(x, u, r, xn)
    step_c = (before_c["W1"] - m.critic_["W1"]) / lr
    np.testing.assert_allclose(step_c, num, rtol=1e-4, atol=1e-9)
    # actor: E_a = ½(Ṽ(x', π(x')) − Ū_c)², Ū_c = 5 (window not full), critic after its step
    crit = {k: v.copy() for k, v in m.critic_.items()}
    m2 = learners.ADHDP(x_scale=XS).initialize(["a", "b", "c"], x_scale=XS)
    m2.critic_, m2.actor_ = crit, {k: v.copy() for k, v in before_a.items()}

    def e_a() -> float:
        return 0.5 * (m2.value(xn[None], m2.predict(xn))[0] / 10 - 0.5) ** 2

    num_a = _numeric_grad(m2.actor_, "w2", e_a)
    step_a = (before_a["w2"] - m.actor_["w2"]) / lr
    np.testing.assert_allclose(step_a, num_a, rtol=1e-3, atol=1e-10)


@pytest.mark.parametrize(("timing", "goal"), [("eq12", 5.0), ("updated", 6.0)])
def test_the_actor_aims_at_the_goal_of_eq12(timing: str, goal: float) -> None:
    # the stride's cost 10 ≤ η_1 = 30 over a 1-stride window raises Ū_c from 5 to 6: eq. 12 pairs
    # Ṽ(k) with Ū_c(k) = 5, computed before r(k); "updated" aims at Ū_c(k+1) = 6
    lr = 1e-7
    m = learners.ADHDP(x_scale=XS, critic_iters=1, actor_iters=1, lr_critic=lr, lr_actor=lr,
                       goal_timing=timing, tiers={"uc0": 5.0, "m_up": [1, 60, 70]})
    m.initialize(["a", "b", "c"], x_scale=XS)
    x, xn, u, r = np.array([0.01, -0.02, 0.03]), np.array([0.0, -0.04, 0.02]), 0.1, 10.0
    before_a = {k: v.copy() for k, v in m.actor_.items()}
    m.partial_fit(x, u, r, xn)
    assert m.uc_ == 6.0 and m.history_["uc"] == [6.0]  # the history keeps Ū_c(k+1) either way
    m2 = learners.ADHDP(x_scale=XS).initialize(["a", "b", "c"], x_scale=XS)
    m2.critic_ = {k: v.copy() for k, v in m.critic_.items()}
    m2.actor_ = {k: v.copy() for k, v in before_a.items()}

    def e_a() -> float:
        return 0.5 * (m2.value(xn[None], m2.predict(xn))[0] / 10 - goal / 10) ** 2

    num = _numeric_grad(m2.actor_, "w2", e_a)
    step = (before_a["w2"] - m.actor_["w2"]) / lr
    np.testing.assert_allclose(step, num, rtol=1e-3, atol=1e-10)
    assert np.max(np.abs(num)) > 1e-6


def test_goal_timing_is_checked() -> None:
    from gaitdata.errors import ConfigError

    assert learners.ADHDP().goal_timing == "eq12"
    with pytest.raises(ConfigError, match="goal_timing"):
        learners.ADHDP(goal_timing="next")


def _run(model: learners.ADHDP, rng: np.random.Generator, x: np.ndarray, d: float,
         n: int) -> tuple[np.ndarray, float]:
    for _ in range(n):
        xn, c = _plant(d, rng)
        model.partial_fit(x, d, c, xn)
        x, d = xn, model.explore_action(xn)
    return x, d


def test_saved_artifact_resumes_learning_exactly(tmp_path: Path) -> None:
    names = ["e_phi", "e_p_rad", "e_rms_rad"]
    full = learners.ADHDP(seed=4).initialize(names, x_scale=XS)
    _run(full, np.random.default_rng(0), np.zeros(3), full.explore_action(np.zeros(3)), 60)
    half = learners.ADHDP(seed=4).initialize(names, x_scale=XS)
    rng = np.random.default_rng(0)
    x, d = _run(half, rng, np.zeros(3), half.explore_action(np.zeros(3)), 30)
    half.save(tmp_path / "pol")
    back = learners.load(tmp_path / "pol")
    assert isinstance(back, learners.ADHDP) and back.n_updates_ == 30
    _run(back, rng, x, d, 30)
    for name in ("critic_", "actor_"):
        for key, v in getattr(full, name).items():
            np.testing.assert_array_equal(getattr(back, name)[key], v)
    assert back.tiers_.state() == full.tiers_.state() and back.data_hash_ == full.data_hash_
    xs = np.random.default_rng(1).normal(0, 0.03, (9, 3))
    np.testing.assert_array_equal(back.predict(xs), full.predict(xs))


def test_resumed_explore_stream_matches(tmp_path: Path) -> None:
    a = _online(learners.ADHDP(seed=9), 20)
    a.save(tmp_path / "p")
    b = learners.load(tmp_path / "p")
    x = np.array([0.0, -0.03, 0.02])
    assert [a.explore_action(x) for _ in range(5)] == [b.explore_action(x) for _ in range(5)]


def test_online_goal_tracking_on_a_toy_subject() -> None:
    m = _online(learners.ADHDP(seed=0), 400)
    h = m.history_
    uc, d, v = (np.asarray(h[k]) for k in ("uc", "d", "value"))
    # the goal rises through the tiers; the actor widens d until the critic's value meets it
    assert uc[-100:].min() >= 10.0
    assert d[-100:].mean() > 2.0 * d[:20].mean()
    assert abs(v[-100:].mean() - uc[-100:].mean()) < 0.35 * uc[-100:].mean()


def test_offline_fit_needs_a_cost_and_accepts_one() -> None:
    rng = np.random.default_rng(2)
    x, xn = rng.normal(0, 0.03, (30, 3)), rng.normal(0, 0.03, (30, 3))
    u = rng.uniform(0.01, 0.3, (30, 1))
    ts = TupleSet(x=x, u=u, x_next=xn, state_names=["e_phi", "e_p_rad", "e_rms_rad"],
                  action_names=["d_rad"], episode=np.repeat([0, 1], 15))
    with pytest.raises(DatasetFormatError, match="no cost column"):
        learners.ADHDP().fit(ts)
    cost = rng.uniform(0, 40, 30)
    a = learners.ADHDP(x_scale=XS).fit(ts, cost=cost)
    b = learners.ADHDP(x_scale=XS).fit((ts, cost))
    np.testing.assert_array_equal(a.predict(x), b.predict(x))
    assert a.n_updates_ == 30 and a.tiers_.n_strides == 15  # tier law restarted per episode
    with pytest.raises(DatasetFormatError, match="cost has 29 values for 30 tuples"):
        learners.ADHDP().fit(ts, cost=cost[:-1])


def test_an_artifact_without_action_scale_and_floor_loads_with_the_old_meaning(
        tmp_path: Path) -> None:
    import json

    m = learners.ADHDP(x_scale=XS, action_scale=math.radians(20.0), d_min=0.0, seed=3)
    _online(m, 20)
    path = m.save(tmp_path / "old")
    doc = json.loads((Path(path) / "policy.json").read_text())
    for key in ("action_scale", "d_min", "goal_timing"):
        doc["config"].pop(key)
    (Path(path) / "policy.json").write_text(json.dumps(doc))
    again = learners.load(path)
    assert again.action_scale == m.rho and again.d_min == 0.0
    assert again.goal_timing == "updated"  # the actor aimed at Ū_c(k+1) before the option
    x = np.array([[0.01, -0.03, 0.02]])
    np.testing.assert_array_equal(again.predict(x), m.predict(x))


def _at_the_edge(margin: float, edge: str, goal: str) -> learners.ADHDP:
    """An actor held at its floor (or ceiling) and a critic with ∂Ṽ/∂d > 0 whose value lies
    above (``goal="below"``: E_a pushes d down) or below (``"above"``: d up) the goal."""
    m = learners.ADHDP(x_scale=XS, windup_margin=margin, critic_iters=1, lr_critic=1e-12,
                       actor_iters=3, tiers={"uc0": 5.0}, seed=1)
    m.initialize(["a", "b", "c"], x_scale=XS)
    m.actor_["b2"][:] = -8.0 if edge == "floor" else 8.0  # d̃ ≈ 3e-4 or 1 − 3e-4
    c = m.critic_
    c["W1"][:] = 0.0
    c["W1"][:, -1] = 0.5  # the critic's only input is d: ∂Q/∂d > 0
    c["w2"][:] = 1.0
    c["b2"][:] = 3.0 if goal == "below" else -10.0  # Ṽ ≥ 30 or ≤ −40 against Ū_c = 5
    return m


@pytest.mark.parametrize(("edge", "goal"), [("floor", "below"), ("ceiling", "above")])
def test_the_windup_guard_holds_the_actor_at_its_edge(edge: str, goal: str) -> None:
    x, xn = np.array([0.01, -0.02, 0.03]), np.array([0.0, -0.04, 0.02])
    m = _at_the_edge(math.radians(0.5), edge, goal)
    before = {k: v.copy() for k, v in m.actor_.items()}
    m.partial_fit(x, m.predict(x)[0], 30.0, xn)
    for k, v in before.items():  # conditional integration: the update that pushes out is held
        np.testing.assert_array_equal(m.actor_[k], v)
    assert m.history_["held"] == [1.0] and m.summary()["actor_holds"] == 1
    # off (the paper's update): the same stride moves the actor further out
    off = _at_the_edge(0.0, edge, goal)
    b2 = float(off.actor_["b2"][0])
    off.partial_fit(x, off.predict(x)[0], 30.0, xn)
    moved = float(off.actor_["b2"][0]) - b2
    assert (moved < 0.0) if edge == "floor" else (moved > 0.0)
    assert off.history_["held"] == [0.0]


@pytest.mark.parametrize(("edge", "goal"), [("floor", "above"), ("ceiling", "below")])
def test_the_windup_guard_lets_the_actor_back_in(edge: str, goal: str) -> None:
    x, xn = np.array([0.01, -0.02, 0.03]), np.array([0.0, -0.04, 0.02])
    on, off = _at_the_edge(math.radians(0.5), edge, goal), _at_the_edge(0.0, edge, goal)
    for m in (on, off):
        m.partial_fit(x, m.predict(x)[0], 30.0, xn)
    for k, v in off.actor_.items():  # the inward update is the paper's, unchanged
        np.testing.assert_array_equal(on.actor_[k], v)
    assert on.history_["held"] == [0.0]
    moved = float(on.actor_["b2"][0]) - (-8.0 if edge == "floor" else 8.0)
    assert (moved > 0.0) if edge == "floor" else (moved < 0.0)


def test_windup_margin_zero_reproduces_the_unguarded_learner() -> None:
    # property (was three floats pinned from an earlier run): the guard acts only by holding the
    # actor, so on a toy run (same seed, same subject, the goal timing of then, "updated") whose
    # actor stays inside the band, the guarded and the unguarded (margin 0) learner take
    # identical strides; margin 0 never holds. The holding itself: the two tests above; the
    # unguarded update against numeric gradients: test_critic_and_actor_steps_follow_...
    runs = {mg: _online(learners.ADHDP(seed=0, windup_margin=mg, goal_timing="updated"), 400)
            for mg in (0.0, math.radians(0.5))}
    off, on = runs[0.0], runs[math.radians(0.5)]
    assert sum(off.history_["held"]) == 0.0 and sum(on.history_["held"]) == 0.0
    for key in ("d", "uc", "td_error", "value"):
        np.testing.assert_array_equal(off.history_[key], on.history_[key])
    for name in ("critic_", "actor_"):
        for key, v in getattr(off, name).items():
            np.testing.assert_array_equal(getattr(on, name)[key], v)
    d = np.asarray(off.history_["d"])
    assert len(d) == 400 and np.ptp(d) > math.radians(1.0)  # the actor did move
    assert max(off.history_["uc"]) > 0.0  # and the goal with it


def test_windup_margin_is_checked_against_the_band() -> None:
    from gaitdata.errors import ConfigError

    with pytest.raises(ConfigError, match=r"windup_margin .* leaves no band"):
        learners.ADHDP(windup_margin=math.radians(10.0))


def test_guarded_artifact_resumes_and_old_artifacts_load_unguarded(tmp_path: Path) -> None:
    import json

    names = ["e_phi", "e_p_rad", "e_rms_rad"]
    kw = {"seed": 4, "windup_margin": math.radians(0.5)}
    full = learners.ADHDP(**kw).initialize(names, x_scale=XS)
    _run(full, np.random.default_rng(0), np.zeros(3), full.explore_action(np.zeros(3)), 60)
    half = learners.ADHDP(**kw).initialize(names, x_scale=XS)
    rng = np.random.default_rng(0)
    x, d = _run(half, rng, np.zeros(3), half.explore_action(np.zeros(3)), 30)
    path = half.save(tmp_path / "pol")
    back = learners.load(path)
    assert back.windup_margin == pytest.approx(math.radians(0.5))
    _run(back, rng, x, d, 30)
    for name in ("critic_", "actor_"):
        for key, v in getattr(full, name).items():
            np.testing.assert_array_equal(getattr(back, name)[key], v)
    # an artifact written before the guard existed learns on without it, as it was trained
    doc = json.loads((Path(path) / "policy.json").read_text())
    doc["config"].pop("windup_margin")
    (Path(path) / "policy.json").write_text(json.dumps(doc))
    assert learners.load(path).windup_margin == 0.0
