"""The hip-lift simulator: robot control law, walker, therapist, Env, bags, LfD pipeline, report."""

from __future__ import annotations

import itertools
import json
import warnings
from pathlib import Path

import gmr
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from gaitdata.errors import ConfigError, PolicyFormatError
from replay.systems.hip_lift import HipLiftBatch, HipLiftConfig
from replay.systems.hip_lift.report import ks_per_index
from replay.systems.hip_lift.robot import (
    FusedLoop,
    RobotParams,
    TDEImpedance,
    forward,
    jacobian,
    step_plant,
)

REPO = Path(__file__).resolve().parents[4]
RECIPE = REPO / "datasets" / "hip-lift-sim" / "mapping.toml"
HOME = np.array([[-0.6, 1.9]])


def _impedance_run(k_d: float, force: float, steps: int, fused: bool) -> tuple[float, float]:
    """Constant lift-axis force on the robot at rest: (displacement, velocity) at the end."""
    p = RobotParams()
    nom = p.scaled(0.7)
    dt = 2e-3
    md, bd, kd = np.array([4.94, 4.94]), np.array([300.0, 80.52]), np.array([3000.0, k_d])
    x0 = forward(p, HOME)
    if fused:
        arm = FusedLoop(p, nom, HOME, md, bd, kd, float(x0[0, 0]), dt)
        for _ in range(steps):
            arm.step(np.array([force]), x0[:, 1])
        _, y, _, vy = arm.ee()
        return float(y[0] - x0[0, 1]), float(vy[0])
    th, dth = HOME.copy(), np.zeros((1, 2))
    ctl = TDEImpedance(nom, 1)
    f = np.array([[0.0, force]])
    for _ in range(steps):
        tau = ctl.torque(th, dth, f, x0, md, bd, kd, dt)
        th, dth = step_plant(p, th, dth, tau, f, dt)
    j, _ = jacobian(p, th, dth)
    return float(forward(p, th)[0, 1] - x0[0, 1]), float((j[0] @ dth[0])[1])


def test_tde_impedance_realises_the_desired_impedance() -> None:
    # eq. 5 at rest: K_d (x - x_d) = f_p  -> displacement f / K_d, despite the unknown dynamics
    for fused in (False, True):
        x, _ = _impedance_run(311.29, 10.0, 1500, fused)
        assert x == pytest.approx(10.0 / 311.29, rel=2e-3)
        # K_d = 0 (demonstration): steady velocity f / B_d
        _, v = _impedance_run(0.0, 8.0, 500, fused)
        assert v == pytest.approx(8.0 / 80.52, rel=5e-3)
    # the fused inner loop is the same law as the readable one
    assert _impedance_run(311.29, 10.0, 200, True) == pytest.approx(
        _impedance_run(311.29, 10.0, 200, False), rel=1e-9, abs=1e-12)


@pytest.fixture(scope="module")
def runs() -> dict[str, object]:
    b = HipLiftBatch(3, seed=0, config=HipLiftConfig(cycles=3))
    return {m: b.run(m) for m in ("unassisted", "demonstration")}


def test_foot_drop_scuffs_unassisted_and_the_sound_foot_clears(runs: dict[str, object]) -> None:
    un = runs["unassisted"]
    assert np.all(un.min_clearance_m["affected"] <= 0.0)  # type: ignore[attr-defined]
    assert np.all(un.min_clearance_m["sound"] > 0.005)  # type: ignore[attr-defined]
    assert np.all(un.peak_rope_force_n == 0.0)  # type: ignore[attr-defined]
    assert un.finite.all()  # type: ignore[attr-defined]


def test_experienced_therapist_clears_and_inexperienced_lifts_late(
    runs: dict[str, object],
) -> None:
    demo = runs["demonstration"]
    assert np.all(demo.min_clearance_m["affected"] > 0.0)  # type: ignore[attr-defined]
    late = HipLiftBatch(3, seed=0, config=HipLiftConfig(cycles=3,
                                                        therapist_skill="inexperienced"))
    r = late.run("demonstration")

    def peak_phase(run: object) -> float:
        tr = run.trace  # type: ignore[attr-defined]
        ph = tr["phase_affected"]
        lift = tr["robot_target_m"] - tr["robot_target_m"].min()
        # phase of the maximum target in each cycle of each episode
        out = []
        for e in range(ph.shape[0]):
            starts = np.flatnonzero(np.diff(ph[e]) < -0.5) + 1
            for a, b in itertools.pairwise(starts):
                out.append(ph[e, a + int(np.argmax(lift[e, a:b]))])
        return float(np.mean(out))

    assert peak_phase(r) > peak_phase(demo) + 0.08
    assert np.mean(r.min_clearance_m["affected"]) < np.mean(  # type: ignore[attr-defined]
        demo.min_clearance_m["affected"])  # type: ignore[attr-defined]


def test_env_passes_check_env_without_filters() -> None:
    from replay.systems.hip_lift.env import HipLiftEnv

    env = HipLiftEnv(config=HipLiftConfig(cycles=1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)
    env.reset(seed=3)
    total, done, n = 0.0, False, 0
    while not done:
        _, r, term, trunc, _ = env.step(np.array([0.0], dtype=np.float32))
        total += r
        n += 1
        done = term or trunc
    assert trunc and not term and n > 50
    assert total < -1.0  # no lift: the dropped foot scuffs and is penalised


def test_config_problems_are_all_reported() -> None:
    with pytest.raises(ConfigError) as info:
        HipLiftConfig(control_hz=-1.0, therapist_skill="guru", cycles=0)
    text = "\n".join(info.value.problems)
    assert "control_hz" in text and "therapist_skill 'guru'" in text and "cycles=0" in text


@settings(max_examples=30)
@given(seed=st.integers(0, 10_000), na=st.integers(2, 30), nb=st.integers(2, 30))
def test_ks_statistic_equals_scipy(seed: int, na: int, nb: int) -> None:
    rng = np.random.default_rng(seed)
    a = np.round(rng.normal(size=(na, 6)), 1)  # ties on purpose
    b = np.round(rng.normal(0.5, size=(nb, 6)), 1)
    h, p, d = ks_per_index(a, b)
    ref = stats.ks_2samp(a, b, axis=0)
    np.testing.assert_allclose(d, ref.statistic, rtol=0, atol=1e-12)
    assert np.all((p >= 0) & (p <= 1)) and set(np.unique(h)) <= {0.0, 1.0}
    h_same, _, d_same = ks_per_index(a, a)
    assert np.all(d_same == 0.0) and np.all(h_same == 0.0)


def test_lfd_pipeline_through_the_command_line(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    import learners

    bag, ds, pol, rep = (tmp_path / n for n in ("demo.mcap", "ds", "pol", "rep"))
    status, out, err = run_gait("simulate", "hip-lift", "--sessions", 3, "--updates", 4,
                                "--seed", 2, "--out", bag)
    assert status == 0, err
    assert "3 demonstration session(s)" in out and "/markers/toe_left" in out
    status, _, err = run_gait("ingest", bag, "--mapping", RECIPE, "--out", ds)
    assert status == 0, err
    cfg = tmp_path / "gmr.toml"
    cfg.write_text("n_components = 6\nseed = 0\n[lfd]\nsamples_per_cycle = 400\n")
    status, out, err = run_gait("fit", "gmr", ds, "--config", cfg, "--out", pol)
    assert status == 0, err
    assert "GMR: 6 components" in out and "[delta_toe_x_m, sound_toe_velocity_m_s]" in out
    g = learners.load(pol)
    assert isinstance(g, learners.GMR) and g.n_samples_ % 400 == 0 and g.n_samples_ >= 2400
    # the demo's model equals the oracle (conditional mean and covariance) to 1e-8
    q = np.random.default_rng(0).uniform([-0.4, -1.5], [0.4, 4.0], (40, 2))
    mean, cov = g.predict(q, return_cov=True)
    oracle = gmr.GMM(6, priors=g.priors_, means=g.means_, covariances=g.covariances_)
    np.testing.assert_allclose(mean, oracle.predict(np.array([0, 1]), q), rtol=1e-8, atol=1e-12)
    cov_o = np.array([oracle.condition([0, 1], x).to_mvn().covariance for x in q])
    np.testing.assert_allclose(cov, cov_o, rtol=1e-8, atol=1e-14)

    status, out, err = run_gait("replay", pol, "--sim", "hip-lift", "--episodes", 2,
                                "--updates", 2, "--hold-updates", 1, "--seed", 5,
                                "--report", rep, "--json")
    doc = json.loads(out)
    # at this size (3 sessions x 4 cycles of demonstrations, seed 2; the docs' 0 / 50 scuffs is
    # 5 x 10) one of the imitation's 8 swings scuffs (-2.8 mm): exit 1, no_scuffing alone fails
    assert status == 1 and doc["passed"] is False, err
    assert [g["name"] for g in doc["gates"] if not g["passed"]] == ["no_scuffing"]
    (scuff,) = next(g for g in doc["gates"] if g["name"] == "no_scuffing")["violations"]
    assert scuff["what"] == "min_toe_clearance_affected_m" and scuff["value"] <= 0.0
    assert "no_scuffing" in err
    s = doc["summary"]
    assert set(s) == {"swings", "scuff_fraction", "max_clearance_mm"}
    assert set(s["scuff_fraction"]) == {"unassisted", "demonstration", "imitation", "baseline"}
    assert s["scuff_fraction"]["baseline"] == 0.0  # no cord: the patient's own gait clears
    assert all(set(v) == {"affected", "sound"} for v in s["max_clearance_mm"].values())
    assert s["swings"] == 2 * 4
    assert s["scuff_fraction"]["unassisted"] > 0.5
    assert s["scuff_fraction"]["imitation"] < s["scuff_fraction"]["unassisted"]
    gates = {g["name"] for g in doc["gates"]}
    assert {"no_scuffing", "rope_force", "robot_speed", "finite"} <= gates
    assert all("passed" in e for e in doc["episodes"])
    md = (rep / "report.md").read_text()
    assert "Table I" in md and "Kolmogorov" in md
    assert (rep / "fig4.png").stat().st_size > 10_000 and (rep / "fig5.png").stat().st_size > 10_000


def test_demo_writes_the_summary_of_the_issue(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "d"
    status, text, err = run_gait(
        "demo", "hip-lift", "--out", out, "--set", "sessions=2", "--set", "cycles=3",
        "--set", "samples_per_cycle=200", "--set", "n_components=4")
    doc = json.loads((out / "report" / "report.json").read_text())
    # the docs' claim: the imitation clears every swing (the unassisted walk scuffs in every one)
    assert status == 0 and doc["passed"] is True, err
    assert all(g["passed"] and g["n_violations"] == 0 for g in doc["gates"])
    assert doc["summary"]["scuff_fraction"]["imitation"] == 0.0
    assert doc["summary"]["scuff_fraction"]["unassisted"] == 1.0
    s = doc["summary"]
    assert list(s) == ["swings", "scuff_fraction", "max_clearance_mm", "paper_settings"]
    assert s["swings"] == 6
    scen = ["unassisted", "demonstration", "imitation", "baseline"]
    assert list(s["scuff_fraction"]) == scen and list(s["max_clearance_mm"]) == scen
    assert all(isinstance(v["affected"], float) for v in s["max_clearance_mm"].values())
    p = s["paper_settings"]
    assert p["settings"] == {"therapist_skill": "inexperienced", "stiffness_imitation": 311.29,
                             "velocity_feedforward": False}
    assert list(p["max_clearance_mm"]) == scen and p["swings"] == 6
    assert s["scuff_fraction"]["baseline"] == p["scuff_fraction"]["baseline"] == 0.0
    assert "paper's K_d = 311.29" in (out / "report" / "report.md").read_text()
    assert "[6/6] report" in text
    status, _, err = run_gait("demo", "hip-lift", "--out", out, "--set", "nosuch=1")
    assert status == 2 and "unknown option 'nosuch'" in err


def test_a_policy_with_other_inputs_is_refused() -> None:
    import learners
    from replay.systems.hip_lift.policy import policy_function

    rng = np.random.default_rng(0)
    g = learners.GMR(n_components=2).fit(rng.normal(size=(50, 3)), rng.normal(size=(50, 1)))
    with pytest.raises(PolicyFormatError, match="takes 3 inputs"):
        policy_function(g)


def test_lfd_table_names_the_problem_whose_hook_builds_the_frames(tmp_path: Path) -> None:
    from gaitdata.registry import hook
    from learners.gmr import GMR
    from replay.systems.hip_lift.lfd import lfd_frames

    assert hook("hip-lift", "lfd_frames") is lfd_frames
    with pytest.raises(ConfigError) as info:
        GMR.load_cli_data(tmp_path, {"lfd": {"problem": "no-such-problem"}})
    assert "hip-lift" in str(info.value) and "lfd_frames" in str(info.value)
    with pytest.raises(ConfigError) as info:  # the hook checks its own keys
        GMR.load_cli_data(tmp_path, {"lfd": {"problem": "hip-lift", "toe": "x"}})
    assert "unknown config key 'toe'" in str(info.value)
    for table in ({"problem": "hip-lift"}, {}):  # no problem: the one installed with the hook
        with pytest.raises(ConfigError, match="not a dataset directory"):
            GMR.load_cli_data(tmp_path, {"lfd": dict(table)})
    assert GMR.load_cli_data(tmp_path, {}) is None
