"""Generic gait cycles: the cycle table's boundaries and phase columns, FSM codes with any names,
time normalisation, target cycles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitdata.errors import ConfigError
from gaitdata.gait import (
    BOUNDARY_FRAMES,
    CycleWindow,
    cycle_table,
    default_codes,
    fsm_from_codes,
    load_target_cycle,
    normalize_cycle,
    normalize_cycles,
    phase_order,
)


def test_action_change_boundary_tolerance() -> None:
    n = 300
    hs = np.array([0.0, 1.0, 2.0, 2.99])
    for change_at, inside in ((100, False), (102, False), (98, False), (103, True), (196, True),
                              (197, True), (198, False)):
        act = np.zeros((n, 2))
        act[change_at:] = 1.0
        cyc = cycle_table(100, n, hs, action=act, action_names=["a", "b"])
        assert bool(cyc.action_changed[0]) is (inside and change_at < 100)
        assert bool(cyc.action_changed[1]) is (inside and 100 <= change_at < 200), change_at
        # the value in force in cycle 1 is the one after a boundary change
        if change_at in (98, 100, 102):
            assert cyc["action.a"][1] == 1.0 and cyc["action.a"][0] == 0.0
    assert BOUNDARY_FRAMES == 2


def test_fsm_codes_validation() -> None:
    # without declared codes every non-negative code is its own phase, in code order
    codes, names = fsm_from_codes([0, 1, 2, 3, -1, np.nan])
    np.testing.assert_array_equal(codes, [0, 1, 2, 3, -1, -1])
    assert names == ("0", "1", "2", "3")
    four = default_codes(("STF", "STE", "SWF", "SWE"))
    with pytest.raises(ConfigError, match="FSM code"):
        fsm_from_codes([9, 10], code_map=four)
    for stray in (7, 1.5):  # a value that is no code is refused, never read as "no phase"
        with pytest.raises(ConfigError, match="not FSM codes"):
            fsm_from_codes([0, 1, 2, 3, stray], code_map=four)
    with pytest.raises(ConfigError, match="no logged value is an FSM phase"):
        fsm_from_codes([9, 9], code_map={9: "none", 1: "stance"})
    shifted, names = fsm_from_codes(
        [1, 2, 3, 4, 0], code_map={1: "STF", 2: "STE", 3: "SWF", 4: "SWE", 0: "none"}
    )
    np.testing.assert_array_equal(shifted, [0, 1, 2, 3, -1])
    assert names == ("STF", "STE", "SWF", "SWE")
    # any names, any number; several codes may share one phase; order = the codes' order
    two, names = fsm_from_codes([5, 7, 7, 5, 6, 0], code_map={5: "stance", 6: "stance",
                                                              7: "swing", 0: "none"})
    np.testing.assert_array_equal(two, [0, 1, 1, 0, 0, -1])
    assert names == ("stance", "swing") and phase_order({2: "b", 1: "a", 3: "a"}) == ("a", "b")


def test_cycle_table_phase_columns_by_name() -> None:
    fsm = np.array([0] * 60 + [1] * 40 + [0] * 60 + [1] * 40)
    cyc = cycle_table(100, 200, [0.0, 1.0, 2.0], [0.6, 1.6], fsm=fsm, phases=("stance", "swing"))
    assert list(cyc["stance.start_s"]) == [0.0, 1.0] and list(cyc["swing.start_s"]) == [0.6, 1.6]
    np.testing.assert_allclose(cyc["stance.fraction"], [0.6, 0.6])
    np.testing.assert_allclose(cyc["stance_fraction"], [0.6, 0.6])
    seen = []

    def metrics(w: CycleWindow) -> dict[str, float]:
        seen.append(w)
        return {"n_frames": float(w.end_frame - w.start_frame)}

    cyc = cycle_table(100, 200, [0.0, 1.0, 2.0], [0.6, 1.6], fsm=fsm, phases=("stance", "swing"),
                      metrics=metrics, target="mine")
    assert list(cyc["n_frames"]) == [100.0, 100.0]
    assert seen[1].phases == ("stance", "swing") and seen[1].target == "mine"
    assert seen[1].t_frac[0] == 0.0 and seen[1].phase is not None and seen[1].phase[60] == 1


def test_time_normalisation_known_answer() -> None:
    t = np.arange(0, 101) / 100.0
    v = 3.0 * t + 1.0
    out = normalize_cycle(t, v, 0.2, 0.7, n=11)
    np.testing.assert_allclose(out, 3.0 * np.linspace(0.2, 0.7, 11) + 1.0)
    cub = normalize_cycle(t, np.sin(2 * np.pi * t), 0.0, 1.0, n=101, kind="cubic")
    np.testing.assert_allclose(cub, np.sin(2 * np.pi * np.linspace(0, 1, 101)), atol=1e-6)
    cycles = normalize_cycles(np.c_[v, -v], 100, [0.0, 0.5, 1.0], n=6)
    assert cycles.shape == (2, 6, 2)
    np.testing.assert_allclose(cycles[1, :, 0], 3.0 * np.linspace(0.5, 1.0, 6) + 1.0)
    with pytest.raises(ConfigError, match="kind"):
        normalize_cycle(t, v, 0, 1, kind="quadratic")


def test_load_target_cycle_from_a_csv(tmp_path: Path) -> None:
    t, q = load_target_cycle("winter")
    assert t.shape == q.shape == (51,) and t[0] == 0.0
    csv = tmp_path / "cycle.csv"
    pct = np.arange(0, 100, 2)
    csv.write_text("percent,knee_rad\n" + "".join(f"{p},{np.sin(np.pi * p / 100)}\n" for p in pct))
    tt, _vv = load_target_cycle(csv)
    np.testing.assert_allclose(tt, pct / 100)
    with pytest.raises(ConfigError, match="cannot read"):
        load_target_cycle(tmp_path / "missing.csv")
