"""The knee's open-loop windows: per-phase tuples joined phase-major (hook
``knee-fsm.open_loop_cycles``), the per-phase policy's zero error and the Table I gate."""

from __future__ import annotations

import numpy as np
from replay_policies import Lookup, Offset

from gaitdata.tuples import TupleSet
from replay.logged import open_loop_arrays
from replay.systems.knee_fsm.problem import ACTION_NAMES, IMPEDANCE_PARAMS, PHASES, STATE_NAMES
from replay.systems.knee_fsm.tuples import cycle_arrays


def _knee_tuples(n_windows: int, seed: int = 0, missing: bool = False) -> TupleSet:
    rng = np.random.default_rng(seed)
    rows = []
    for w in range(n_windows):
        for p in PHASES:
            if missing and w == 0 and p == "SWE":
                continue
            rows.append((p, w // 3, 7 * w, 7 * w + 7))
    n = len(rows)
    return TupleSet(
        x=rng.normal(scale=0.03, size=(n, 2)),
        u=rng.normal(scale=0.01, size=(n, 3)),
        x_next=rng.normal(scale=0.03, size=(n, 2)),
        state_names=list(STATE_NAMES),
        action_names=list(IMPEDANCE_PARAMS),
        phase=np.array([r[0] for r in rows]),
        episode=np.array([r[1] for r in rows]),
        cycle_start=np.array([r[2] for r in rows]),
        cycle_end=np.array([r[3] for r in rows]),
    )


def test_knee_cycle_arrays_joins_phases_phase_major() -> None:
    ts = _knee_tuples(4, missing=True)
    x8, u12, keys = cycle_arrays(ts)
    assert x8.shape == (3, 8) and u12.shape == (3, 12)  # window 0 lacks SWE: dropped
    assert keys[0].tolist() == [0, 7, 14]
    r = np.flatnonzero((ts.phase == "SWF") & (ts.cycle_start == 7))[0]
    np.testing.assert_array_equal(x8[0, 4:6], ts.x[r])
    np.testing.assert_array_equal(u12[0, 6:9], ts.u[r])


def test_knee_cycle_arrays_denormalises() -> None:
    ts = _knee_tuples(2)
    x_phys, u_phys, _ = ts.denormalize()
    ts.x_scale, ts.u_scale = np.array([0.1, 0.05]), np.array([2.0, 0.5, 0.02])
    ts.x, ts.u = x_phys / ts.x_scale, u_phys / ts.u_scale
    x8, u12, _ = cycle_arrays(ts)
    np.testing.assert_allclose(x8[0, :2], x_phys[0])
    np.testing.assert_allclose(u12[0, :3], u_phys[0])


def test_per_phase_knee_policy_zero_error_and_bounds_gate() -> None:
    x8, u12, _ = cycle_arrays(_knee_tuples(5))
    u12 = u12 * 1e-3  # well inside Table I
    dims = {p: [3 * i, 3 * i + 1, 3 * i + 2] for i, p in enumerate(PHASES)}
    rep = open_loop_arrays(
        Lookup(x8, u12), x8, u12, list(ACTION_NAMES), phase_dims=dims, mode="cycle"
    )
    assert rep.passed and [g.name for g in rep.gates] == ["finite", "action_bounds"]
    assert all(m["max_abs_error"] == 0.0 for m in rep.metrics.values())
    assert list(rep.per_phase["STE"]) == list(ACTION_NAMES[3:6])
    big = np.zeros(12)
    big[ACTION_NAMES.index("SWF.stiffness_nm_per_rad")] = 5.0  # far beyond 0.01 N·m/deg
    bad = open_loop_arrays(
        Offset(Lookup(x8, u12), big), x8, u12, list(ACTION_NAMES), phase_dims=dims, mode="cycle"
    )
    assert [g.name for g in bad.failed_gates] == ["action_bounds"]
    assert {v.what for v in bad.gates[1].violations} == {"SWF.stiffness_nm_per_rad"}
