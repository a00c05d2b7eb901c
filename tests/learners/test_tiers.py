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


def test_raise_and_lower_both_hold_and_the_lowering_wins() -> None:
    """Eq. 10 with both branches true: tier 3's 30-stride mean and tier 2's 10-stride mean are
    below their η^u while the 5-stride mean is above η^d. Hand-computed: 30 strides of cost 0 give
    Ū_c = 21 (strides 5–9 tier 1: 1..5; from 10 tier 2: 6..20, capped at ζ_2 = 20 on 25–29; stride
    30 tier 3: 21); then cost 160: means 32 (5), 16 (10), 5.33 (30) -> tier 3, lower by β^d."""
    law = TierLaw()
    uc = law.run([0.0] * 30)
    assert uc[-1] == 21.0 and law.tier == 3 and law.cap_hits == 5
    s = law.step(160.0)
    assert (s.tier, s.raised, s.lowered, s.capped) == (3, False, True, False)
    assert s.uc == 19.0  # 21 − β^d; a raise winning would give 22, ignoring both 21
    # still both: means (160)/5 = 32 > 30, 16 <= 20, 160/31... (30-window) = 5.33 <= 10
    s = law.step(0.0)
    assert (s.tier, s.lowered, s.uc) == (3, True, 17.0)
    # the 160 leaves the 5-stride window after 5 strides: raising again from 13
    law.run([0.0] * 2)
    s = law.step(0.0)
    assert (s.lowered, s.raised, s.uc) == (True, False, 11.0)
    s = law.step(0.0)
    assert (s.lowered, s.raised, s.tier, s.uc) == (False, True, 3, 12.0)


def test_lowering_uses_its_own_window_and_threshold() -> None:
    """m^d and η^d are the lowering's own (not tier 1's): with m^d = 2, η^d = 50, a cost pair
    averaging exactly η^d does not lower (strict >), one just above does."""
    law = TierLaw(m_down=2, eta_down=50.0, uc0=8.0, m_up=(5,), eta_up=(0.0,), zeta=(10.0,))
    assert law.step(50.0).uc == 8.0  # window of 2 not yet full
    s = law.step(50.0)
    assert (s.lowered, s.uc) == (False, 8.0)  # mean 50 is not > 50
    s = law.step(50.5)
    assert (s.lowered, s.uc) == (True, 6.0)  # mean 50.25 > 50 -> − β^d
    assert law.config()["m_down"] == 2 and law.state()["n_strides"] == 3


def test_raise_threshold_is_inclusive_and_rate_is_beta_up() -> None:
    law = TierLaw(beta_up=0.5, m_up=(2,), eta_up=(30.0,), zeta=(10.0,), m_down=2, eta_down=40.0)
    law.step(30.0)
    s = law.step(30.0)  # mean exactly η^u: raises (≤)
    assert (s.raised, s.uc, s.tier) == (True, 0.5, 1)
    s = law.step(30.1)  # mean 30.05 > η^u: holds
    assert (s.raised, s.lowered, s.uc) == (False, False, 0.5)


def test_every_setting_check_names_its_problem_and_its_edges() -> None:
    with pytest.raises(ConfigError) as info:
        TierLaw(m_up=(5, 10), m_down=0, zeta=(10.0, -1.0), beta_down=0.0, uc0=float("nan"))
    assert info.value.problems == [
        "TierLaw: m_up, eta_up and zeta must have one entry per tier (same length >= 1), got 2, "
        "3, 2",
        "TierLaw: windows m_up and m_down must be >= 1 stride",
        "TierLaw: zeta must be finite ceilings >= 0, got [10.0, -1.0]",
        "TierLaw: beta_up and beta_down must be > 0, got 1.0, 0.0",
        "TierLaw: uc0 must be a finite value >= 0, got nan"]
    # the edges that are allowed: windows of 1 stride, a ceiling of 0, small rates
    law = TierLaw(m_up=(1,), eta_up=(5.0,), zeta=(0.0,), m_down=1, beta_up=0.5, beta_down=0.5)
    assert law.step(0.0).uc == 0.0 and law.cap_hits == 1
    for bad in ({"m_up": (0, 10, 30)}, {"m_down": 0}, {"zeta": (10.0, 20.0, float("inf"))},
                {"beta_up": -1.0}, {"uc0": -0.5}):
        with pytest.raises(ConfigError):
            TierLaw(**bad)  # type: ignore[arg-type]


def test_reset_state_and_the_kept_history() -> None:
    law = TierLaw()
    assert (law.tier, law.state()["tier"], law.n_strides, law.window) == (1, 1, 0, 30)
    law.run([0.0] * 40)
    assert law.tier == 3 and len(law.state()["costs"]) == 30  # the longest window only
    other = TierLaw()
    other.set_state({"uc": 4.0, "tier": 2, "n_strides": 3, "cap_hits": 1,
                     "costs": list(range(40))})
    assert (other.tier, other.uc, other.n_strides, other.cap_hits) == (2, 4.0, 3, 1)
    assert other.state()["costs"] == [float(c) for c in range(10, 40)]
    law.reset()
    assert (law.tier, law.uc, law.n_strides, law.cap_hits, list(law.costs)) == (1, 0.0, 0, 0, [])
    assert TierLaw(uc0=25.0).uc == 10.0  # Ū_c starts inside tier 1's ceiling (eq. 11)


def test_config_rebuilds_the_same_law_and_names_every_setting() -> None:
    """config() is what the ADHDP artifact stores: TierLaw(**config) must be the same law."""
    import dataclasses
    import json

    law = TierLaw(beta_up=0.5, beta_down=3.0, m_up=(2, 4), eta_up=(25.0, 15.0),
                  zeta=(5.0, 12.0), m_down=3, eta_down=40.0, uc0=1.5)
    cfg = json.loads(json.dumps(law.config()))
    settings = {f.name for f in dataclasses.fields(TierLaw) if f.init}
    assert set(cfg) == settings
    again = TierLaw(**cfg)
    assert {k: getattr(again, k) for k in settings} == {k: getattr(law, k) for k in settings}
    costs = [10.0, 10.0, 50.0, 5.0, 5.0, 5.0, 45.0, 45.0, 45.0, 1.0]
    assert list(again.run(costs)) == list(law.run(costs))
