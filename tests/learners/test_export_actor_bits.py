"""The exported ADHDP actor is bit-identical to ``ADHDP.predict``: the C step and the Python
forward perform the same IEEE operations in the same order (``learners.ADHDP._actor``), so the
largest difference is 0.0 — not a tolerance — on random states, on saturating ones (tanh at ±1,
the pre-sigmoid output clipped at ±60) and in the closed loop, where the saturated, bang-bang
actor of ``ankle-aan`` would turn one ulp into a width switching a stride earlier."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import learners
from learners.export import export_policy

DX = 3


@pytest.fixture(scope="module")
def actors(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Any, Any]]:
    """(Python ADHDP, its C export through learners.load): the actor fitted on its example data
    (seed 0) and the same actor with its weights scaled ×40, whose hidden units and sigmoid
    saturate on most states (a bang-bang width, as the ankle demo's pretrained actor)."""
    ex = learners.ADHDP.example_data(0)
    fitted = learners.ADHDP(**ex.params).fit(ex.data)
    hard = copy.deepcopy(fitted)
    for k in ("W1", "b1", "w2", "b2"):
        hard.actor_[k] = hard.actor_[k] * 40.0
    out = []
    for i, pol in enumerate((fitted, hard)):
        folder = export_policy(pol, tmp_path_factory.mktemp("bits") / f"a{i}",
                               states=ex.states, measure=False).folder
        out.append((pol, learners.load(folder)))
    return out


def _states(rng: np.random.Generator, n: int, scale: np.ndarray) -> np.ndarray:
    """States from 1e-4 to 1e4 times the actor's own scale, of both signs, and exact zeros."""
    x = rng.normal(size=(n, scale.size)) * scale * 10.0 ** rng.uniform(-4, 4, (n, 1))
    x[rng.random((n, scale.size)) < 0.05] = 0.0
    return x


def test_c_equals_predict_bit_for_bit(actors: list[tuple[Any, Any]]) -> None:
    rng = np.random.default_rng(29)
    for pol, exported in actors:
        x = _states(rng, 20_000, pol.x_scale_)
        py = pol.predict(x)
        c = exported.predict(x)
        assert float(np.max(np.abs(c - py))) == 0.0
        np.testing.assert_array_equal(exported.flags_, 0)
        # one state at a time, as replay calls it
        for row in x[:200]:
            assert exported.predict(row)[0] == pol.predict(row)[0]
    # the saturating actor does reach both ends and the clip of the pre-sigmoid output
    pol, _ = actors[1]
    xs = _states(rng, 20_000, pol.x_scale_) / pol.x_scale_
    a = pol.actor_
    z = np.tanh(xs @ a["W1"].T + a["b1"]) @ a["w2"] + a["b2"][0]
    assert np.mean(np.abs(z) > 60.0) > 0.2
    d = pol.predict(xs * pol.x_scale_)[:, 0]
    assert np.any(d == pol.d_min) and np.any(d == pol.rho)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(x=arrays(np.float64, (8, DX), elements=st.floats(-1e3, 1e3, allow_nan=False)),
       which=st.integers(0, 1))
def test_c_equals_predict_on_any_state(actors: list[tuple[Any, Any]], x: np.ndarray,
                                       which: int) -> None:
    pol, exported = actors[which]
    np.testing.assert_array_equal(exported.predict(x), pol.predict(x))


PROTOCOL: dict[str, Any] = {"control": False, "n_train": 1, "train_s": 24.0, "baseline_s": 10.0,
                            "post_s": 10.0, "ramp_s": 4.0, "analysis_s": 6.0}
"""A shortened ankle-aan protocol (B 10 s, T1 24 s, P 10 s), no control group."""
SHORT = tuple(a for k, v in PROTOCOL.items()
              for a in ("--set", f"{k}={str(v).lower() if isinstance(v, bool) else v}"))


def _ankle_demo_actor(folder: Path) -> Path:
    """The ankle demo's pretrained actor by the demo's own recipe (replay/systems/ankle_aan/
    demo.py, steps 1, 2 and 4, without its report, dataset and arms): a fresh seeded ADHDP runs
    the protocol online on 2 subjects (seed 0, the shortened protocol), and an ADHDP is fitted
    offline (2 epochs) on the training strides; saved as an artifact."""
    import replay
    from replay.simulators import make
    from replay.systems.ankle_aan.problem import (
        ACTION_NAMES,
        STATE_NAMES,
        STATE_SCALE,
        STATE_UNITS,
    )

    sim = make("ankle-aan", PROTOCOL)
    initial = learners.ADHDP(seed=0).initialize(
        list(STATE_NAMES), ACTION_NAMES[0], list(STATE_SCALE), state_units=list(STATE_UNITS),
        action_unit="rad")
    report = replay.validate(initial, sim, episodes=2, seed=0)
    ts = report.trajectories.extras["protocol"].tuples()
    pre = learners.ADHDP(x_scale=list(STATE_SCALE), epochs=2, seed=0).fit(ts)
    return Path(pre.save(folder))


def test_ankle_demo_actor_replays_bit_identical(run_gait: Any, tmp_path: Path) -> None:
    """The ankle demo's pretrained actor, exported to C, replayed on 2 subjects at seed 5 with
    ``online=false`` (the export is the frozen actor): the same gate results per episode, and
    the states, settings and actions identical."""
    policy = _ankle_demo_actor(tmp_path / "pretrained")
    out = export_policy(policy, tmp_path / "export", measure=False).folder
    docs = []
    for p in (policy, out):
        code, text, err = run_gait("replay", p, "--seed", "5", "--json", "--sim", "ankle-aan",
                                   "--episodes", "2", "--set", "online=false", *SHORT)
        assert code in (0, 1), err
        docs.append(json.loads(text))
    a, b = docs
    assert b["policy"]["learner"] == "ExportedPolicy" and a["policy"]["learner"] == "ADHDP"
    assert [(g["name"], g["passed"], g["n_violations"]) for g in a["gates"]] == \
        [(g["name"], g["passed"], g["n_violations"]) for g in b["gates"]]
    assert len(a["episodes"]) == len(b["episodes"]) == 2
    widths = []
    for ea, eb in zip(a["episodes"], b["episodes"], strict=True):
        assert (ea["passed"], ea["failed_gates"], ea["updates_to_converge"]) == \
            (eb["passed"], eb["failed_gates"], eb["updates_to_converge"])
        for key in ("state", "settings", "actions", "final_state", "final_settings"):
            va = np.asarray(ea[key], dtype=np.float64)
            vb = np.asarray(eb[key], dtype=np.float64)
            assert va.size > 0
            np.testing.assert_array_equal(vb, va)  # bit for bit (NaN where NaN)
        widths.append(np.asarray(ea["actions"], dtype=np.float64).reshape(-1))
    d = np.concatenate(widths)
    d = d[np.isfinite(d)]
    assert d.size > 20 and np.ptp(d) > 0.0  # the actor did set varying widths
