"""ADHDP's core, by behaviour: what one stride does to the critic and the actor, what is recorded,
how the width is clamped and explored, and what the offline fit equals. Every expected value is
computed here independently (from the public predict / value, numpy, hashlib), never a float
pinned from an earlier run, so the tests hold for any correct evaluation order of the networks."""

from __future__ import annotations

import hashlib
import math
import warnings

import numpy as np
import pytest

import learners
from gaitdata.tuples import TupleSet

XS = [0.05, 0.05, 0.05]
NAMES = ["e_phi", "e_p_rad", "e_rms_rad"]
X = np.array([0.01, -0.02, 0.03])
XN = np.array([0.0, -0.04, 0.02])


def _model(**kw: object) -> learners.ADHDP:
    return learners.ADHDP(x_scale=XS, **kw).initialize(NAMES, x_scale=XS)  # type: ignore[arg-type]


def _weights(m: learners.ADHDP) -> dict[str, np.ndarray]:
    return {f"{n}.{k}": v.copy() for n, w in (("c", m.critic_), ("a", m.actor_))
            for k, v in w.items()}


def test_the_recorded_td_error_is_the_one_before_the_critic_steps() -> None:
    """δ(k) = r + γ Ṽ(k) − Ṽ(k−1) (eq. 9) before any of the ``critic_iters`` steps; the steps
    then drive Q(x, u) towards the target r + γ Ṽ(k): |δ| shrinks step after step."""
    m = _model(critic_iters=8, actor_iters=0, lr_critic=0.05)
    u, r = math.radians(6.0), 12.5
    target = r + 0.2 * m.value(XN[None], m.predict(XN))[0]
    before = target - m.value(X[None], [u])[0]
    m.partial_fit(X, u, r, XN)
    assert m.history_["td_error"] == [pytest.approx(before, rel=1e-12)]
    after = target - m.value(X[None], [u])[0]
    assert abs(after) < 0.5 * abs(before)
    # more steps, closer: the same stride with 1 and with 8 steps
    one = _model(critic_iters=1, actor_iters=0, lr_critic=0.05)
    one.partial_fit(X, u, r, XN)
    assert abs(target - m.value(X[None], [u])[0]) < abs(target - one.value(X[None], [u])[0])


def test_the_td_target_uses_gamma_and_value_scale() -> None:
    for gamma, vs in ((0.05, 10.0), (0.5, 4.0)):
        m = _model(critic_iters=1, actor_iters=0, gamma=gamma, value_scale=vs)
        u, r = math.radians(3.0), 7.0
        want = r + gamma * m.value(XN[None], m.predict(XN))[0] - m.value(X[None], [u])[0]
        m.partial_fit(X, u, r, XN)
        assert m.history_["td_error"][0] == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize(("given", "clamped"), [(math.radians(45.0), "rho"),
                                                 (math.radians(0.2), "d_min"), (-0.3, "d_min")])
def test_a_width_outside_the_field_is_learned_as_its_bound(given: float, clamped: str) -> None:
    """The critic learns from the width the field could apply: u is clamped to [d_min, ρ]."""
    a, b = _model(), _model()
    a.partial_fit(X, given, 9.0, XN)
    b.partial_fit(X, getattr(b, clamped), 9.0, XN)
    wa, wb = _weights(a), _weights(b)
    for k, v in wa.items():
        np.testing.assert_array_equal(v, wb[k], err_msg=k)
    inside = _model()
    inside.partial_fit(X, math.radians(5.0), 9.0, XN)
    assert any(not np.array_equal(v, _weights(inside)[k]) for k, v in wa.items())


def test_history_records_the_state_after_the_stride() -> None:
    m = _model()
    for k in range(3):
        m.partial_fit(X * (k + 1), math.radians(4.0 + k), 10.0 + k, XN * (k + 1))
        xn = XN * (k + 1)
        d = m.predict(xn)[0]
        assert m.history_["d"][-1] == pytest.approx(d, rel=1e-12)
        assert m.history_["value"][-1] == pytest.approx(m.value(xn[None], [d])[0], rel=1e-9)
        assert m.history_["uc"][-1] == m.uc_
        assert m.history_["tier"][-1] == float(m.tiers_.tier)
        assert m.history_["capped"][-1] in (0.0, 1.0) and m.history_["held"][-1] == 0.0
    assert m.n_updates_ == 3 and all(len(v) == 3 for v in m.history_.values())
    s = m.summary()
    assert s["strides_learned"] == 3 and s["last_action"] == m.history_["d"][-1]
    rms = math.sqrt(sum(t * t for t in m.history_["td_error"]) / 3)
    assert s["td_error_rms"] == pytest.approx(rms, rel=1e-12)


def test_the_data_hash_chains_every_stride() -> None:
    m = _model()
    want = "sha256:" + hashlib.sha256(b"adhdp").hexdigest()
    assert m.data_hash_ == want
    strides = [(X, 0.05, 3.0, XN), (XN, 0.07, 4.5, X)]
    for x, u, c, xn in strides:
        m.partial_fit(x, u, c, xn)
        sha = hashlib.sha256(want.encode())
        sha.update(np.array([*x, u, c, *xn], dtype="<f8").tobytes())
        want = "sha256:" + sha.hexdigest()
        assert m.data_hash_ == want


def test_actor_iterations_follow_the_goal() -> None:
    """With a critic whose value rises with d, the actor moves d down when Ṽ is above the goal
    and up when it is below; more iterations move it further (each step on the updated actor)."""
    def at(goal_above: bool, iters: int) -> float:
        m = learners.ADHDP(x_scale=XS, actor_iters=iters, critic_iters=1, lr_critic=1e-12,
                           lr_actor=0.5, windup_margin=0.0, tiers={"uc0": 5.0}, seed=2)
        m.initialize(NAMES, x_scale=XS)
        c = m.critic_
        c["W1"][:] = 0.0
        c["W1"][:, -1] = 0.3
        c["w2"][:] = 1.0
        c["b2"][:] = 2.0 if goal_above else -4.0  # Ṽ ≈ 20 + … > 5, or < 5
        d0 = m.predict(XN)[0]
        m.partial_fit(X, d0, 10.0, XN)
        return float(m.predict(XN)[0] - d0)

    assert at(True, 1) < 0.0 and at(False, 1) > 0.0
    assert at(True, 4) < at(True, 1) and at(False, 4) > at(False, 1)
    assert at(True, 0) == 0.0


def test_explore_action_adds_seeded_noise_to_the_logit() -> None:
    m = _model(explore=0.4, seed=5)
    rng = np.random.default_rng(np.random.SeedSequence(5).spawn(1)[0])
    d = m.predict(X)[0]
    p = (d - m.d_min) / (m.rho - m.d_min)
    logit = math.log(p / (1.0 - p))
    for _ in range(3):
        z = rng.normal()
        want = m.d_min + (m.rho - m.d_min) / (1.0 + math.exp(-(logit + 0.4 * z)))
        assert m.explore_action(X) == pytest.approx(want, rel=1e-9)
    loud = _model(explore=1.0, seed=5)  # any non-zero spread draws noise
    z = np.random.default_rng(np.random.SeedSequence(5).spawn(1)[0]).normal()
    want = m.d_min + (m.rho - m.d_min) / (1.0 + math.exp(-(logit + z)))
    assert loud.explore_action(X) == pytest.approx(want, rel=1e-9)
    quiet = _model(explore=0.0, seed=5)
    assert quiet.explore_action(X) == pytest.approx(quiet.predict(X)[0], rel=1e-15)


def test_predict_shapes_and_bounds_at_extreme_logits() -> None:
    m = _model(d_min=0.0)
    assert m.predict(X).shape == (1,)
    xs = np.stack([X, XN, -X])
    out = m.predict(xs)
    assert out.shape == (3, 1)
    np.testing.assert_allclose(out[:, 0], [m.predict(x)[0] for x in xs], rtol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow at a saturated actor
        m.actor_["b2"][:] = 1e4
        assert m.predict(X)[0] == pytest.approx(m.rho, rel=1e-15)
        m.actor_["b2"][:] = -1e4
        low = m.predict(X)[0]
        assert 0.0 < low < 1e-20
        assert m.explore_action(X) < 1e-20
    v = m.value(xs, [0.1, 0.2, 0.3])
    assert v.shape == (3,)
    np.testing.assert_allclose(v, [m.value(x[None], [u])[0] for x, u in
                                   zip(xs, [0.1, 0.2, 0.3], strict=True)], rtol=1e-12)


def test_offline_fit_equals_strides_learned_online() -> None:
    """``fit``: fresh networks with x_scale = max |x| over x and x' (1 where a state is always 0),
    the tuples in order for ``epochs`` passes, the tier law restarted at each episode."""
    rng = np.random.default_rng(3)
    n = 12
    x = rng.normal(0, 0.03, (n, 3))
    xn = rng.normal(0, 0.03, (n, 3))
    x[:, 2] = xn[:, 2] = 0.0
    u = rng.uniform(0.02, 0.3, (n, 1))
    cost = rng.uniform(0, 40, n)
    episode = np.repeat([0, 1, 2], 4)
    ts = TupleSet(x=x, u=u, x_next=xn, state_names=NAMES, action_names=["d_rad"],
                  episode=episode, state_units=["1", "rad", "rad"], action_units=["rad"])
    fitted = learners.ADHDP(epochs=2, seed=1).fit(ts, cost=cost)
    assert fitted.state_names_ == NAMES and fitted.action_names_ == ["d_rad"]
    assert fitted.state_units_ == ["1", "rad", "rad"] and fitted.action_units_ == ["rad"]
    want_scale = np.max(np.abs(np.vstack([x, xn])), axis=0)
    want_scale[2] = 1.0
    np.testing.assert_array_equal(fitted.x_scale_, want_scale)
    online = learners.ADHDP(seed=1).initialize(NAMES, "d_rad", want_scale)
    for _ in range(2):
        for i in range(n):
            if i % 4 == 0:
                online.reset_goal()
            online.partial_fit(x[i], u[i], cost[i], xn[i])
    assert fitted.n_updates_ == online.n_updates_ == 2 * n
    for k, v in _weights(online).items():
        np.testing.assert_array_equal(_weights(fitted)[k], v, err_msg=k)
    assert fitted.tiers_.state() == online.tiers_.state()
    assert fitted.tiers_.n_strides == 4
    assert fitted.data_hash_ == online.data_hash_


def test_fit_errors_name_the_learner() -> None:
    from gaitdata.errors import DatasetFormatError

    ts = TupleSet(x=np.zeros((3, 3)), u=np.zeros((3, 1)), x_next=np.zeros((3, 3)),
                  state_names=NAMES, action_names=["d_rad"])
    with pytest.raises(DatasetFormatError) as err:
        learners.ADHDP().fit(ts)
    assert str(err.value).startswith("ADHDP: the tuples have no cost column")
    with pytest.raises(DatasetFormatError) as err:
        learners.ADHDP().fit((np.zeros((2, 3)), np.zeros((2, 2)), np.zeros(2), np.zeros((2, 3))))
    assert "ADHDP: expected one action (the width d), got 2" in str(err.value)


def test_calls_before_fit_and_bad_shapes_say_what_was_asked() -> None:
    from gaitdata.errors import ConfigError

    fresh = learners.ADHDP()
    for call, what in ((lambda: fresh.value(X[None], [0.1]), "evaluate"),
                       (lambda: fresh.predict(X), "predict"),
                       (lambda: fresh.explore_action(X), "act")):
        with pytest.raises(Exception, match=rf"^ADHDP: cannot {what} before fit; call fit"):
            call()
    m = _model()
    for call, who in ((lambda: m.value(np.zeros((2, 4)), [0.1, 0.2]), "value"),
                      (lambda: m.predict(np.zeros(4)), "predict"),
                      (lambda: m.explore_action(np.zeros(4)), "explore_action")):
        with pytest.raises(ConfigError, match=rf"^ADHDP: {who} expects x of shape \(3,\)"):
            call()
    # one state and a bare width: the width is one value
    assert m.value(X, 0.1).shape == (1,)
    assert m.value(X, 0.1)[0] == pytest.approx(m.value(X[None], [0.1])[0], rel=1e-15)


def test_partial_fit_refuses_every_non_finite_input() -> None:
    from gaitdata.errors import DatasetFormatError

    bad = np.array([0.0, math.nan, 0.0])
    for args in ((bad, 0.1, 1.0, XN), (X, math.inf, 1.0, XN), (X, 0.1, math.nan, XN),
                 (X, 0.1, 1.0, bad)):
        m = _model()
        with pytest.raises(DatasetFormatError,
                           match=r"^ADHDP: partial_fit got non-finite x, u, cost or x_next$"):
            m.partial_fit(*args)
        assert m.n_updates_ == 0


def test_one_critic_step_is_the_semi_gradient_of_eq8() -> None:
    """Every critic parameter moves by lr·δ·∂Q/∂θ (target held fixed), computed here by hand
    from the critic before the step; ``shrink`` scales W1 and w2 first (weight decay)."""
    for shrink in (1.0, 0.5, 2.0):
        m = _model(critic_iters=1, actor_iters=0, lr_critic=0.01)
        c = {k: v.copy() for k, v in m.critic_.items()}
        xs = X / np.array(XS)
        ut, target = 0.3, 1.7
        z = np.append(xs, ut)
        h = np.tanh(c["W1"] @ z + c["b1"])
        delta = target - (float(c["w2"] @ h) + float(c["b2"][0]))
        gh = delta * c["w2"] * (1.0 - h**2)
        got = m._critic_step(xs, ut, target, shrink=shrink)
        assert got == pytest.approx(delta, rel=1e-12)
        np.testing.assert_allclose(m.critic_["w2"], shrink * c["w2"] + 0.01 * delta * h,
                                   rtol=1e-12)
        np.testing.assert_allclose(m.critic_["b2"], c["b2"] + 0.01 * delta, rtol=1e-12)
        np.testing.assert_allclose(m.critic_["W1"], shrink * c["W1"] + 0.01 * np.outer(gh, z),
                                   rtol=1e-12)
        np.testing.assert_allclose(m.critic_["b1"], c["b1"] + 0.01 * gh, rtol=1e-12)


@pytest.mark.parametrize(("p", "held"), [(0.025, True), (0.0285, False)])
def test_the_guard_band_edge_is_the_margin_over_the_width_range(p: float, held: bool) -> None:
    """m = windup_margin / (ρ − d_min) = 0.5° / 19° = 0.0263 in d̃: an actor at d̃ = 0.025 pushed
    down is held, at 0.0285 it is not."""
    m = learners.ADHDP(x_scale=XS, critic_iters=1, lr_critic=1e-12, actor_iters=1,
                       tiers={"uc0": 5.0}, seed=1)
    m.initialize(NAMES, x_scale=XS)
    m.actor_["W1"][:] = 0.0
    m.actor_["w2"][:] = 0.0
    m.actor_["b2"][:] = math.log(p / (1.0 - p))
    c = m.critic_
    c["W1"][:] = 0.0
    c["W1"][:, -1] = 0.5
    c["w2"][:] = 1.0
    c["b2"][:] = 3.0  # Ṽ far above Ū_c = 5: E_a pushes d down
    assert (m.windup_margin / (m.rho - m.d_min)) == pytest.approx(0.5 / 19.0)
    m.partial_fit(X, m.predict(X)[0], 30.0, XN)
    assert m.history_["held"] == [1.0 if held else 0.0]


def test_one_actor_step_follows_the_numeric_gradient_of_every_weight() -> None:
    """E_a = ½(Ṽ(x', π(x')) − Ū_c)² (eq. 12) through the critic after its step: the actor's
    W1, b1 (the hidden layer) and w2, b2 all move by −lr·∂E_a/∂θ (central differences)."""
    lr = 1e-7
    m = learners.ADHDP(x_scale=XS, critic_iters=1, actor_iters=1, lr_critic=lr, lr_actor=lr,
                       tiers={"uc0": 5.0, "m_up": [50, 60, 70]})
    m.initialize(NAMES, x_scale=XS)
    before = {k: v.copy() for k, v in m.actor_.items()}
    m.partial_fit(X, 0.1, 30.0, XN)
    m2 = learners.ADHDP(x_scale=XS).initialize(NAMES, x_scale=XS)
    m2.critic_ = {k: v.copy() for k, v in m.critic_.items()}
    m2.actor_ = {k: v.copy() for k, v in before.items()}

    def e_a() -> float:
        return float(0.5 * (m2.value(XN[None], m2.predict(XN))[0] / 10 - 0.5) ** 2)

    for key in ("W1", "b1", "w2", "b2"):
        w = m2.actor_[key]
        num = np.zeros_like(w)
        for idx in np.ndindex(w.shape):
            for sgn in (1, -1):
                w[idx] += sgn * 1e-6
                num[idx] += sgn * e_a() / 2e-6
                w[idx] -= sgn * 1e-6
        step = (before[key] - m.actor_[key]) / lr
        np.testing.assert_allclose(step, num, rtol=2e-3, atol=1e-10, err_msg=key)
        assert np.max(np.abs(num)) > 1e-9


def test_partial_fit_from_scratch_and_state_sizes() -> None:
    from gaitdata.errors import ConfigError

    m = learners.ADHDP(x_scale=XS)
    m.partial_fit(X, 0.1, 3.0, XN)  # first use: initialised with x0, x1, x2
    assert m.state_names_ == ["x0", "x1", "x2"] and m.n_updates_ == 1
    for xa, xb, sizes in ((X, np.zeros(4), "3 and 4"), (np.zeros(2), XN, "2 and 3")):
        with pytest.raises(ConfigError,
                           match=f"^ADHDP: partial_fit expects states of 3 values, got {sizes}$"):
            m.partial_fit(xa, 0.1, 3.0, xb)
    assert m.n_updates_ == 1


@pytest.mark.parametrize("edge", ["floor", "ceiling"])
def test_a_flat_critic_at_the_edge_is_not_a_hold(edge: str) -> None:
    """∂Ṽ/∂d = 0: the actor's gradient is exactly 0, nothing pushes d out, nothing is held."""
    m = learners.ADHDP(x_scale=XS, critic_iters=1, lr_critic=1e-12, actor_iters=2,
                       tiers={"uc0": 5.0}, seed=1)
    m.initialize(NAMES, x_scale=XS)
    m.actor_["b2"][:] = -8.0 if edge == "floor" else 8.0
    m.critic_["W1"][:] = 0.0  # the critic ignores d (and x), and its step keeps W1 at 0
    m.critic_["w2"][:] = 0.0
    before = {k: v.copy() for k, v in m.actor_.items()}
    m.partial_fit(X, m.predict(X)[0], 30.0, XN)
    assert m.history_["held"] == [0.0]
    for k, v in before.items():
        np.testing.assert_array_equal(m.actor_[k], v)
