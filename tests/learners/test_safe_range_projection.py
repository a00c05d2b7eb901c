"""The per-state box QP and PhasedPolicy's safe-range projection (eq. 17 with u₋, u₊ per state)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from knee_tuples import knee_tuples

import learners
from gaitdata.errors import ConfigError
from learners import BoxQP
from learners.qpi import box_qp_rows
from replay.systems.knee_fsm.problem import PHASES, SAFE_RANGE, action_bounds

SAFE = {p: SAFE_RANGE[3 * i : 3 * i + 3] for i, p in enumerate(PHASES)}


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 4))
def test_rows_with_one_box_equal_the_fixed_box_qp(seed: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(m, m))
    h, g = r @ r.T + 0.05 * np.eye(m), rng.normal(size=(m, 2)) * 2
    lo, hi = -rng.uniform(0.05, 1.0, m), rng.uniform(0.05, 1.0, m)
    x = rng.normal(size=(40, 2))
    ref = BoxQP(h, g, lo, hi).solve(x)
    got = box_qp_rows(h, g, x, np.tile(lo, (40, 1)), np.tile(hi, (40, 1)))
    np.testing.assert_allclose(got, ref, atol=1e-10)


def test_rows_with_their_own_boxes_equal_one_fixed_qp_per_row() -> None:
    rng = np.random.default_rng(3)
    h = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.2], [0.0, 0.2, 0.5]])
    g = rng.normal(size=(3, 2))
    x = rng.normal(size=(25, 2)) * 3
    lo = -rng.uniform(0.0, 1.0, (25, 3))
    hi = rng.uniform(0.0, 1.0, (25, 3))
    got = box_qp_rows(h, g, x, lo, hi)
    for n in range(25):
        ref = BoxQP(h, g, lo[n], hi[n]).solve(x[n : n + 1])[0]
        np.testing.assert_allclose(got[n], ref, atol=1e-10)
        assert np.all(got[n] >= lo[n]) and np.all(got[n] <= hi[n])


def test_projection_keeps_every_setting_in_the_safe_range_and_is_otherwise_the_policy() -> None:
    ts = knee_tuples()
    plain = learners.PhasedPolicy().fit(ts)
    proj = learners.PhasedPolicy(safe_range=SAFE).fit(ts)
    assert proj.uses_settings and not plain.uses_settings
    rng = np.random.default_rng(5)
    x = rng.uniform(-0.2, 0.2, (200, 8))
    mid = SAFE_RANGE.mean(axis=1)
    # far from every limit (more than one Table I step): the projection changes nothing
    np.testing.assert_allclose(proj.predict(x, settings=np.tile(mid, (200, 1))), plain.predict(x))
    # at a random point of the safe range, often at a limit: the next setting stays inside
    s = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], (200, 12))
    s[:50] = SAFE_RANGE[:, 0]
    s[50:100] = SAFE_RANGE[:, 1]
    u = proj.predict(x, settings=s)
    nxt = s + u
    span = SAFE_RANGE[:, 1] - SAFE_RANGE[:, 0]
    assert np.all(nxt >= SAFE_RANGE[:, 0] - 1e-12 * span)
    assert np.all(nxt <= SAFE_RANGE[:, 1] + 1e-12 * span)
    lo = np.concatenate([action_bounds(p)[:, 0] for p in PHASES])
    hi = np.concatenate([action_bounds(p)[:, 1] for p in PHASES])
    assert np.all(u >= lo) and np.all(u <= hi)
    # the unprojected policy would have left the range for some of those starts
    free = s + plain.predict(x)
    assert np.any((free < SAFE_RANGE[:, 0]) | (free > SAFE_RANGE[:, 1]))
    # without settings: the plain policy (ignored projection, documented)
    np.testing.assert_array_equal(proj.predict(x), plain.predict(x))


def test_a_setting_outside_the_range_is_moved_back_by_at_most_one_step() -> None:
    pol = learners.PhasedPolicy(safe_range=SAFE).fit(knee_tuples())
    s = SAFE_RANGE[:, 1] + 10.0  # far above every limit
    u = pol.predict(np.zeros(8), settings=s)
    lo = np.concatenate([action_bounds(p)[:, 0] for p in PHASES])
    np.testing.assert_allclose(u, lo)  # the largest step back down, nothing more


def test_projection_is_in_the_artifact_config_and_survives_save_load(tmp_path: Path) -> None:
    pol = learners.PhasedPolicy(safe_range=SAFE).fit(knee_tuples())
    out = pol.save(tmp_path / "p")
    import json

    doc = json.loads((Path(out) / "policy.json").read_text())
    cfg: Any = doc["config"]["safe_range"]
    np.testing.assert_allclose(np.asarray(cfg["SWF"]), SAFE["SWF"])
    back = learners.load(out)
    assert isinstance(back, learners.PhasedPolicy) and back.uses_settings
    s = np.random.default_rng(2).uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], (30, 12))
    x = np.random.default_rng(3).uniform(-0.2, 0.2, (30, 8))
    np.testing.assert_array_equal(back.predict(x, settings=s), pol.predict(x, settings=s))


def test_bad_settings_and_boxes_are_refused() -> None:
    pol = learners.PhasedPolicy(safe_range=SAFE).fit(knee_tuples())
    with pytest.raises(ConfigError, match=r"settings must be finite with shape \(12,\)"):
        pol.predict(np.zeros(8), settings=np.zeros(11))
    with pytest.raises(ConfigError, match="settings must be finite"):
        pol.predict(np.zeros(8), settings=np.full(12, np.nan))
    q = pol.policies_["STF"]
    assert isinstance(q, learners.QuadraticPolicyIteration)
    with pytest.raises(ConfigError, match="low > high"):
        q.predict(np.zeros(2), low=np.full(3, 1.0), high=np.full(3, 2.0))
    with pytest.raises(ConfigError, match="predict low must be"):
        q.predict(np.zeros(2), low=np.zeros(5))
    with pytest.raises(ConfigError, match="safe_range must be None or a mapping"):
        learners.PhasedPolicy(safe_range={"STF": [[0.0]]})
