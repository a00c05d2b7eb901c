"""The knee demo's named configurations (``policy=paper`` is eq. 15) and the paper's 20-cycle
acclimation averages of the initial and final errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gaitdata.errors import ConfigError
from gaitdata.stats import clopper_pearson
from replay.simulated import seed_children
from replay.systems.knee_fsm.acclimation import (
    ACCLIMATION_CYCLES,
    acclimation_errors,
    acclimation_seed,
)
from replay.systems.knee_fsm.demo import (
    LSTDQ_POLICY,
    MODEL_POLICY,
    PAPER_POLICY,
    POLICIES,
    POLICY_ALIASES,
    knee_demo,
    run_demo,
)
from replay.systems.knee_fsm.physics import NOMINAL_IMPEDANCE, KneeFSMBatch, SimConfig
from replay.systems.knee_fsm.problem import PHASES


def test_the_paper_configuration_is_eq15_and_the_others_are_named_variants() -> None:
    # Sec. III-B / IV-B: eq. (15), γ 0.8, Rx diag(10, 1), Ru I, 100 iterations (all of them)
    assert PAPER_POLICY == {
        "gamma": 0.8,
        "evaluation": "residual",
        "Rx": [10.0, 1.0],
        "max_iter": 100,
        "tol": 0.0,
        "phase_params": None,
    }
    assert LSTDQ_POLICY["evaluation"] == "lstd" and LSTDQ_POLICY["Rx"] == [10.0, 1.0]
    assert POLICIES["lstdq"] is LSTDQ_POLICY and POLICIES["model"] is MODEL_POLICY
    assert POLICY_ALIASES == {"default": "model"}


def test_unknown_policy_names_every_accepted_one(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        knee_demo(tmp_path / "d", seed=0, quick=True, options={"policy": "eq15"}, log=print)
    want = "policy must be one of default, duration, lstdq, model, paper, got 'eq15'"
    assert any(want in p for p in info.value.problems)
    assert not (tmp_path / "d").exists()


def test_acclimation_seeds_are_their_own_streams() -> None:
    seeds = {acclimation_seed(7, 0), acclimation_seed(7, 1), *seed_children(7)}
    assert len(seeds) == 4  # initial, final, and neither of validate's two streams
    assert acclimation_seed(7, 0) == acclimation_seed(7, 0)


def test_acclimation_average_is_the_steady_cycle_without_variability() -> None:
    """noise 0: every cycle of a person under a fixed impedance is alike after the first, so the
    20-cycle average is the error of one late cycle of an independent walk (to its transient)."""
    cfg = SimConfig(noise=0.0)
    imp = np.tile(NOMINAL_IMPEDANCE, (2, 1))
    got = acclimation_errors(imp, [0, 5], seed=3, config=cfg)
    late = KneeFSMBatch(2, seed=99, config=cfg, subjects=[0, 5]).run(imp, 30).errors[:, -1]
    assert got.shape == (2, 8)
    np.testing.assert_allclose(got[:, 0::2], late[:, 0::2], atol=np.radians(0.05))
    np.testing.assert_allclose(got[:, 1::2], late[:, 1::2], atol=0.001)


def test_gait_demo_policy_paper_runs_eq15_and_reports_acclimation(tmp_path: Path) -> None:
    lines: list[str] = []
    res = run_demo(
        tmp_path / "out",
        sessions=4,
        session_updates=12,
        episodes=2,
        updates=2,
        hold_updates=0,
        policy="paper",
        log=lines.append,
    )
    d = json.loads(res.paths["report.json"].read_text())
    demo = d["config"]["demo"]
    pol = demo["policy"]
    assert pol["design"] == "paper" and pol["evaluation"] == "residual"
    assert pol["gamma"] == 0.8 and pol["Rx"] == [10.0, 1.0] and pol["Ru"] == "identity"
    assert pol["max_iter"] == 100 and pol["tol"] == 0.0
    assert "evaluation='residual'" in d["summary"]["policy"]["q_estimate"]
    fit = next(line for line in lines if line.startswith("[5/7] fit"))
    assert "eq. (15) Bellman-residual evaluation" in fit
    assert "STF 100, STE 100, SWF 100, SWE 100" in fit  # every one of the 100 iterations ran
    # the paper's before/after measure: 20-cycle walks at the initial and the final impedance
    acc = demo["acclimation_peak_error_vs_paper"]
    assert acc["cycles"] == ACCLIMATION_CYCLES == 20
    first = np.array([ep["initial_settings"] for ep in d["episodes"]], dtype=float)
    last = np.array([ep["final_settings"] for ep in d["episodes"]], dtype=float)
    subjects = [ep["subject"] for ep in d["episodes"]]
    before = acclimation_errors(first, subjects, acc["seeds"][0])
    after = acclimation_errors(last, subjects, acc["seeds"][1])
    for i, p in enumerate(PHASES):
        a = np.degrees(np.abs(before[:, 2 * i]))
        b = np.degrees(np.abs(after[:, 2 * i]))
        assert acc["phases"][p]["initial_deg"] == pytest.approx([a.mean(), a.std()])
        assert acc["phases"][p]["final_deg"] == pytest.approx([b.mean(), b.std()])
    k = sum(ep["passed"] for ep in d["episodes"])
    ci = clopper_pearson(k, 2)
    assert acc["pass_interval_95"]["low"] == pytest.approx(ci.low)
    assert acc["pass_interval_95"]["high"] == pytest.approx(ci.high)
    assert any("20-cycle acclimation averages" in line for line in lines)
