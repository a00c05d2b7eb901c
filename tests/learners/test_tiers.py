"""The three-tier control-goal law (eq. 10–11) on hand-computed cost sequences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitdata.errors import ConfigError
from learners import TierLaw


def test_raise_by_beta_up_up_to_the_first_tier_ceiling() -> None:
    law = TierLaw()
    # tier-1 window (5 strides) not full for 4 strides: no change; then +1 per stride, cap 10
    uc = law.run([25.0] * 20)
    np.testing.assert_array_equal(uc[:4], 0.0)
    np.testing.assert_array_equal(uc[4:14], np.arange(1.0, 11.0))
    np.testing.assert_array_equal(uc[14:], 10.0)
    assert law.tier == 1 and law.cap_hits == 6  # strides 15–20 wanted to raise


def test_second_and_third_tiers_raise_the_ceiling_step_by_step() -> None:
    law = TierLaw()
    uc = law.run([5.0] * 40)
    # tier 2 (mean of 10 <= 20) from stride 10, tier 3 (mean of 30 <= 10) from stride 30
    assert law.tier == 3
    np.testing.assert_array_equal(uc[4:10], np.arange(1.0, 7.0))  # tier 1, ceiling 10 not hit
    np.testing.assert_array_equal(uc[9:29], np.minimum(np.arange(6.0, 26.0), 20.0))
    np.testing.assert_array_equal(uc[29:], np.minimum(np.arange(21.0, 32.0), 30.0))


def test_large_errors_lower_by_beta_down_and_take_precedence() -> None:
    law = TierLaw()
    law.run([5.0] * 40)  # at 30, tier 3
    step = law.step(200.0)  # 5-stride mean (5*4 + 200)/5 = 44 > 30 -> lower by 2
    assert step.lowered and not step.raised
    # the 10-stride mean is 24.5 > 20 -> tier 1 engaged -> ceiling 10 clips at once (eq. 11)
    assert step.tier == 1 and step.uc == 10.0
    assert law.step(5.0).uc == 8.0  # mean of 5 still > 30: lower again
    law2 = TierLaw(uc0=4.0)
    law2.run([100.0] * 5)
    assert law2.uc == 2.0  # never below 0 after one more
    law2.run([100.0] * 3)
    assert law2.uc == 0.0


def test_state_round_trip_resumes_exactly() -> None:
    costs = np.random.default_rng(0).uniform(0, 40, 80)
    a = TierLaw()
    a.run(costs[:50])
    b = TierLaw()
    b.set_state(a.state())
    np.testing.assert_array_equal(a.run(costs[50:]), b.run(costs[50:]))


def test_bad_settings_are_reported_together() -> None:
    with pytest.raises(ConfigError) as info:
        TierLaw(m_up=(5, 10), beta_up=0.0, uc0=-1.0)
    assert len(info.value.problems) == 3
    with pytest.raises(ConfigError, match="stride cost must be finite"):
        TierLaw().step(float("nan"))


@given(st.lists(st.floats(0.0, 200.0), min_size=1, max_size=120))
def test_uc_stays_in_zero_to_ceiling_and_moves_by_the_rates(costs: list[float]) -> None:
    law = TierLaw()
    prev = law.uc
    for c in costs:
        s = law.step(c)
        assert 0.0 <= s.uc <= law.zeta[s.tier - 1]
        if s.raised and not s.capped:
            assert s.uc == prev + 1.0
        if not (s.raised or s.lowered):
            assert s.uc == min(prev, law.zeta[s.tier - 1])
        prev = s.uc
