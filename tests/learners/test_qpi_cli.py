"""`gait fit pi TUPLES --out DIR [--config FILE.toml] [--json]`."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import learners
from replay.systems.knee_fsm.problem import ACTION_NAMES, PHASES


def _tuples(tmp_path: Path, knee_tuples: Callable[..., Any]) -> Path:
    return Path(knee_tuples(0).save(tmp_path / "tuples.parquet"))


def test_fit_pi_per_phase_writes_artifact_plot_and_history(
    tmp_path: Path, knee_tuples: Callable[..., Any], run_gait: Callable[..., Any]
) -> None:
    data = _tuples(tmp_path, knee_tuples)
    status, out, err = run_gait("fit", "pi", data, "--out", tmp_path / "pol")
    assert status == 0, err
    assert sorted(p.name for p in (tmp_path / "pol").iterdir()) == [
        "convergence.png", "policy.json", "weights.safetensors"]
    assert (tmp_path / "pol" / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for phase in PHASES:
        assert any(line.startswith(f"{phase}: 40 tuples") for line in out.splitlines()), out
    assert "‖ΔS‖F 2:" in out
    pol = learners.load(tmp_path / "pol")
    assert isinstance(pol, learners.PhasedPolicy)
    assert pol.action_names_ == list(ACTION_NAMES)
    assert pol.predict(np.zeros(8)).shape == (12,)
    doc = json.loads((tmp_path / "pol" / "policy.json").read_text())
    assert doc["evaluation"] == "lstd" and doc["data_hash"].startswith("sha256:")


def test_fit_pi_json_and_config(
    tmp_path: Path, knee_tuples: Callable[..., Any], run_gait: Callable[..., Any]
) -> None:
    data = _tuples(tmp_path, knee_tuples)
    cfg = tmp_path / "pi.toml"
    cfg.write_text(
        'gamma = 0.7\nmax_iter = 5\ntol = 0.0\nevaluation = "residual"\n'
        "[action_bounds]\nSWF = [[-0.1, 0.1], [-0.01, 0.01], [-0.01, 0.01]]\n"
    )
    status, out, err = run_gait(
        "fit", "pi", data, "--out", tmp_path / "p", "--config", cfg, "--json"
    )
    assert status == 0, err
    summary = json.loads(out)
    assert summary["learner"] == "PhasedPolicy"
    assert set(summary["phases"]) == set(PHASES)
    assert all(s["n_iter"] == 5 and len(s["history"]) == 4 for s in summary["phases"].values())
    assert all(s["evaluation"] == "residual" for s in summary["phases"].values())
    pol = learners.load(tmp_path / "p")
    assert isinstance(pol, learners.PhasedPolicy)
    swf, stf = pol.policies_["SWF"], pol.policies_["STF"]
    assert isinstance(swf, learners.QuadraticPolicyIteration)
    assert isinstance(stf, learners.QuadraticPolicyIteration)
    np.testing.assert_array_equal(swf.bounds_[2], [-0.01, 0.01])
    assert stf.gamma == 0.7


def test_fit_bad_inputs_exit_2_one_line_per_problem(
    tmp_path: Path, knee_tuples: Callable[..., Any], run_gait: Callable[..., Any]
) -> None:
    data = _tuples(tmp_path, knee_tuples)
    cfg = tmp_path / "bad.toml"
    cfg.write_text("gama = 0.8\nmaxiter = 3\n")
    status, _, err = run_gait("fit", "pi", data, "--out", tmp_path / "p", "--config", cfg)
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 2 and all("unknown config key" in ln for ln in lines)
    assert "'gama'" in lines[0] and "'maxiter'" in lines[1] and "Traceback" not in err
    cfg.write_text("gamma = 1.5\n")
    status, _, err = run_gait("fit", "pi", data, "--out", tmp_path / "p", "--config", cfg)
    assert status == 2 and "QuadraticPolicyIteration: gamma must be in (0, 1), got 1.5" in err
    status, _, err = run_gait("fit", "nosuch", data, "--out", tmp_path / "p")
    assert status == 2 and "unknown learner 'nosuch': expected one of " in err and " pi" in err
    status, _, err = run_gait("fit", "pi", tmp_path, "--out", tmp_path / "p")
    assert status == 2 and "gait tuples" in err
    status, _, err = run_gait("fit", "pi", tmp_path / "none.parquet", "--out", tmp_path / "p")
    assert status == 2 and "no such file" in err
    assert not (tmp_path / "p").exists()


def test_fit_pi_without_phases_fits_one_policy(
    tmp_path: Path, linear_problem: Callable[..., Any], run_gait: Callable[..., Any]
) -> None:
    from gaitdata.tuples import TupleSet

    lp = linear_problem(0, noise=0.01)
    ts = TupleSet(x=lp.x, u=lp.u, x_next=lp.x_next, state_names=["a", "b"],
                  action_names=["k", "d", "e"], state_units=["rad", "1"],
                  action_units=["N·m/rad", "1", "rad"])
    data = ts.save(tmp_path / "t.parquet")
    cfg = tmp_path / "c.toml"
    cfg.write_text("action_bounds = [[-0.5, 0.5], [-0.5, 0.5], [-0.5, 0.5]]\n")
    status, out, err = run_gait("fit", "pi", data, "--out", tmp_path / "p", "--config", cfg)
    assert status == 0, err
    assert out.startswith("140 tuples, ") and "converged" in out
    pol = learners.load(tmp_path / "p")
    assert isinstance(pol, learners.QuadraticPolicyIteration)
    doc = json.loads((tmp_path / "p" / "policy.json").read_text())
    # units are the ones the data declares (not guessed from the names)
    assert doc["units"] == {"state": ["rad", "1"], "action": ["N·m/rad", "1", "rad"]}
    assert (tmp_path / "p" / "convergence.png").is_file()


def test_per_phase_normalised_tuples_give_the_same_policy(
    tmp_path: Path, knee_tuples: Callable[..., Any]
) -> None:
    """Tuples normalised per phase (TupleSet.phase_x_scale/phase_u_scale, as `gait tuples` may
    write) fit the same policy as the physical tuples normalised by the learner (max |value|)."""
    from gaitdata.tuples import TupleSet

    phys = knee_tuples(3)
    xs, us, xt, ut, xnt = {}, {}, phys.x.copy(), phys.u.copy(), phys.x_next.copy()
    for p in PHASES:
        m = phys.phase == p
        xs[p] = np.max(np.abs(np.vstack([phys.x[m], phys.x_next[m]])), axis=0)
        us[p] = np.max(np.abs(phys.u[m]), axis=0)
        xt[m], xnt[m], ut[m] = phys.x[m] / xs[p], phys.x_next[m] / xs[p], phys.u[m] / us[p]
    norm = TupleSet(x=xt, u=ut, x_next=xnt, state_names=phys.state_names,
                    action_names=phys.action_names, phase=phys.phase,
                    phase_x_scale=xs, phase_u_scale=us, provenance=dict(phys.provenance))
    norm = TupleSet.load(norm.save(tmp_path / "n.parquet"))
    a = learners.PhasedPolicy().fit(phys)
    b = learners.PhasedPolicy().fit(norm)
    x8 = np.random.default_rng(0).uniform(-0.1, 0.1, (20, 8))
    np.testing.assert_allclose(b.predict(x8), a.predict(x8), rtol=1e-9, atol=1e-12)
    assert a.data_hash_ != b.data_hash_


def test_fit_pi_safe_range_knee_goes_into_the_artifact(
    tmp_path: Path, knee_tuples: Callable[..., Any], run_gait: Callable[..., Any]
) -> None:
    from replay.systems.knee_fsm.problem import SAFE_RANGE

    data = _tuples(tmp_path, knee_tuples)
    cfg = tmp_path / "pi.toml"
    cfg.write_text('max_iter = 3\nsafe_range = "knee"\n')
    status, _, err = run_gait("fit", "pi", data, "--out", tmp_path / "p", "--config", cfg)
    assert status == 0, err
    doc = json.loads((tmp_path / "p" / "policy.json").read_text())
    np.testing.assert_allclose(np.asarray(doc["config"]["safe_range"]["SWE"]), SAFE_RANGE[9:12])
    pol = learners.load(tmp_path / "p")
    assert isinstance(pol, learners.PhasedPolicy) and pol.uses_settings
    cfg.write_text('safe_range = "knee-fsm"\n')  # the problem's full name: the same ranges
    status, _, err = run_gait("fit", "pi", data, "--out", tmp_path / "r", "--config", cfg)
    assert status == 0, err
    doc = json.loads((tmp_path / "r" / "policy.json").read_text())
    np.testing.assert_allclose(np.asarray(doc["config"]["safe_range"]["SWE"]), SAFE_RANGE[9:12])
    cfg.write_text('safe_range = "hip"\n')  # a problem without these phases' settings
    status, _, err = run_gait("fit", "pi", data, "--out", tmp_path / "q", "--config", cfg)
    assert status == 2 and "problem 'hip-lift' has no safe range for phase 'STF'" in err
    cfg.write_text('safe_range = "nope"\n')
    status, _, err = run_gait("fit", "pi", data, "--out", tmp_path / "q", "--config", cfg)
    assert status == 2 and "safe_range must be a problem's name" in err


def test_fit_pi_phase_params_table_goes_into_the_artifact(
    tmp_path: Path, knee_tuples: Callable[..., Any], run_gait: Callable[..., Any]
) -> None:
    data = _tuples(tmp_path, knee_tuples)
    cfg = tmp_path / "pi.toml"
    cfg.write_text("gamma = 0.95\nmax_iter = 3\n[phase_params.SWF]\nRu = [0.1, 0.1, 1.0]\n")
    status, _, err = run_gait("fit", "pi", data, "--out", tmp_path / "p", "--config", cfg)
    assert status == 0, err
    doc = json.loads((tmp_path / "p" / "policy.json").read_text())
    assert doc["config"]["phase_params"] == {"SWF": {"Ru": [0.1, 0.1, 1.0]}}
    pol = learners.load(tmp_path / "p")
    assert isinstance(pol, learners.PhasedPolicy)
    np.testing.assert_array_equal(pol.policies_["SWF"].get_params()["Ru"], [0.1, 0.1, 1.0])
    assert pol.policies_["STF"].get_params()["Ru"] is None
    cfg.write_text("[phase_params.SWF]\nrho = 1.0\n")
    status, _, err = run_gait("fit", "pi", data, "--out", tmp_path / "q", "--config", cfg)
    assert status == 2 and "phase_params['SWF'] has 'rho'" in err


def test_fit_pi_model_evaluation_from_config(
    tmp_path: Path, knee_tuples: Callable[..., Any], run_gait: Callable[..., Any]
) -> None:
    """The demo's default design through `gait fit pi --config`: the identified model per phase
    in the --json summary and the report line, and in the saved artifact."""
    data = _tuples(tmp_path, knee_tuples)
    cfg = tmp_path / "model.toml"
    cfg.write_text('evaluation = "model"\nmodel = "increment"\nRx = [10.0, 10.0]\n'
                   'safe_range = "knee"\n')
    status, out, err = run_gait(
        "fit", "pi", data, "--out", tmp_path / "m", "--config", cfg, "--json"
    )
    assert status == 0, err
    summary = json.loads(out)
    for s in summary["phases"].values():
        im = s["identified_model"]
        assert im["form"] == "increment" and np.asarray(im["B"]).shape == (2, 3)
        assert s["psd_constraint_active"] == 0 and s["converged"]
    status, out, err = run_gait("fit", "pi", data, "--out", tmp_path / "m2", "--config", cfg)
    assert status == 0, err
    assert "evaluation=model (increment: x' = x + Bu)" in out
    pol = learners.load(tmp_path / "m")
    assert isinstance(pol, learners.PhasedPolicy)
    swf = pol.policies_["SWF"]
    assert isinstance(swf, learners.QuadraticPolicyIteration) and swf.model_B_ is not None
    assert pol.predict(np.zeros(8), settings=np.full(12, 0.5)).shape == (12,)
