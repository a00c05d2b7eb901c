"""Closed-loop validation on a small analytic stand-in simulator (known answers) and the CLI.

The stand-in is linear: per phase, peak error = θe − θe*, duration error = 0.02·(B − B*)/B_scale,
with a small seeded noise, so a proportional policy converges in a known number of updates and
a bad policy breaks known gates.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.problems import ProblemSpec
from replay.report import write_report
from replay.simulated import ValidationReport, artifact_sha256, validate
from replay.simulator import Simulator, UpdateResult
from replay.simulators import register, unregister
from replay.systems.knee_fsm.problem import (
    ACTION_NAMES,
    KNEE_FSM,
    PHASES,
    TABLE_I_BOUNDS,
    all_action_bounds,
)
from replay.systems.knee_fsm.simulator import TorqueLimitGate

DEG = math.pi / 180
NOMINAL = np.tile([150.0, 2.0, 10 * DEG], 4)  # K N·m/rad, B N·m·s/rad, θe rad
SAFE = np.stack(
    [NOMINAL - np.tile([100.0, 1.5, 8 * DEG], 4), NOMINAL + np.tile([100.0, 1.5, 8 * DEG], 4)],
    axis=1,
)
B_SCALE = 0.5  # damping change giving a 2 % duration error


class LinearSim:
    """errors[p] = (θe − θe*, 0.02 (B − B*) / B_SCALE) + noise; torque grows with stiffness."""

    def __init__(self, n: int, seed: int, noise: float = 0.0, cycles: int = 4) -> None:
        self.n = n
        self.rng = np.random.default_rng(seed)
        self.noise = noise
        self.cycles = cycles
        self.calls: list[NDArray[np.float64]] = []

    def run(self, settings: NDArray[np.float64]) -> UpdateResult:
        imp = np.asarray(settings, dtype=np.float64)
        assert imp.shape == (self.n, 12)
        self.calls.append(imp.copy())
        d = imp - NOMINAL
        err = np.empty((self.n, 8))
        err[:, 0::2] = d[:, 2::3]
        err[:, 1::2] = 0.02 * d[:, 1::3] / B_SCALE
        err = err[:, None, :] + self.noise * self.rng.standard_normal((self.n, self.cycles, 8))
        tc = np.linspace(0, 1, 101)
        base = 0.35 + 0.3 * np.sin(2 * np.pi * tc)
        knee = base[None, None, :] + err[:, :, 0:1]
        peak_t = 0.2 * imp[:, 0::3].max(axis=1)  # 150 N·m/rad stiffness -> 30 N·m
        return UpdateResult(
            state=err,
            signals={
                "knee_min_rad": knee.min(axis=2),
                "knee_max_rad": knee.max(axis=2),
                "peak_torque_nm": np.repeat(peak_t[:, None], self.cycles, axis=1),
                "clipped": np.repeat((peak_t > 100.0)[:, None], self.cycles, axis=1),
            },
            finite=np.isfinite(err).all(axis=2),
            extras={"knee_norm_rad": knee},
        )


LINEAR_SPEC = dataclasses.replace(KNEE_FSM, name="linear-test", safe_range=SAFE, nominal=NOMINAL)


class LinearSimulator(Simulator):
    """The stand-in through the contract; option ``noise``."""

    spec: ClassVar[ProblemSpec] = LINEAR_SPEC
    options: ClassVar[dict[str, Any]] = {"noise": 0.0}
    plot_names: ClassVar[dict[str, str]] = {"state": "errors", "settings": "impedance"}
    cycles_per_update = 4

    def make_env(self) -> Any:
        raise NotImplementedError("the stand-in has no Env; it is not registered for check_env")

    def batch(self, n_episodes: int, seed: int, subjects: Sequence[int] | None = None) -> LinearSim:
        return LinearSim(n_episodes, seed, float(self.config["noise"]))

    def gates(self, params: Mapping[str, Mapping[str, Any]] | None = None) -> list[Any]:
        return [TorqueLimitGate(100.0)]


def linear_spec(noise: float = 0.0) -> LinearSimulator:
    return LinearSimulator({"noise": noise})


class Proportional:
    """Corrects θe and B toward the target at the Table I step bound (a good policy)."""

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        x = np.atleast_2d(x)
        u = np.zeros((x.shape[0], 12))
        u[:, 2::3] = -x[:, 0::2]
        u[:, 1::3] = -x[:, 1::2] * B_SCALE / 0.02
        box = all_action_bounds()
        return np.clip(u, box[:, 0], box[:, 1])


class RaiseSwingStiffness(Proportional):
    """The issue's bad policy: a good controller that also always raises SWF stiffness by 10×
    Table I's maximum step (an out-of-bounds update every time)."""

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        u = super().predict(x)
        u[:, ACTION_NAMES.index("SWF.stiffness_nm_per_rad")] = 10 * TABLE_I_BOUNDS["SWF"][0, 1]
        return u


class Zero:
    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.zeros((np.atleast_2d(x).shape[0], 12))


def _initial(offset_deg: float, n: int = 3) -> NDArray[np.float64]:
    init = np.tile(NOMINAL, (n, 1))
    init[:, 2::3] += offset_deg * DEG * np.linspace(1.0, -1.0, n)[:, None]
    return init


def test_proportional_policy_converges_and_passes() -> None:
    rep = validate(Proportional(), linear_spec(), initial=_initial(4.5), updates=10, seed=3)
    assert isinstance(rep, ValidationReport)
    assert rep.passed, rep.summary_lines()
    t = rep.trajectories
    assert t.state.shape == (3, 21, 8) and t.settings.shape == (3, 21, 12)
    assert t.actions.shape == (3, 20, 12) and t.signals["knee_min_rad"].shape == (3, 21, 4)
    # known answer: STF θe error 4.5° corrected at ≤1° per update -> inside ±2° after 3 updates
    # (4.5 -> 3.5 -> 2.5 -> 1.5), SWF's ±2° steps finish earlier; the middle episode starts at 0
    assert rep.gate("convergence").metrics["updates_to_converge"] == [3, 0, 3]
    np.testing.assert_allclose(t.settings[:, 1:] - t.settings[:, :-1], t.actions, atol=1e-12)
    np.testing.assert_allclose(t.state[:, -1], 0.0, atol=1e-12)
    assert t.extras["first"]["knee_norm_rad"].shape == (3, 101)
    assert t.extras["last"]["knee_norm_rad"].shape == (3, 101)
    assert rep.episode_passed() == [True, True, True]


def test_zero_policy_fails_only_convergence_naming_the_phases() -> None:
    rep = validate(Zero(), linear_spec(), initial=_initial(3.0, n=2), updates=10, seed=0)
    assert not rep.passed
    assert [g.name for g in rep.failed_gates] == ["convergence"]
    whats = {v.what for v in rep.gate("convergence").violations}
    # episode 0 starts +3°, episode 1 −3° on every phase's θe -> all four peak errors outside
    assert whats == {f"{p}.peak_error_rad" for p in PHASES}
    assert rep.gate("convergence").metrics["updates_to_converge"] == [None, None]


def test_bad_policy_fails_action_bounds_rate_and_safe_range() -> None:
    rep = validate(RaiseSwingStiffness(), linear_spec(), episodes=2, updates=10, seed=1)
    failed = {g.name for g in rep.failed_gates}
    assert {"action_bounds", "rate_limit", "safe_range"} <= failed
    v = rep.gate("action_bounds").violations[0]
    assert v.what == "SWF.stiffness_nm_per_rad" and v.update == 1
    assert v.limit == pytest.approx(TABLE_I_BOUNDS["SWF"][0, 1])
    assert len(rep.gate("action_bounds").violations) == 2 * 20  # every update of both episodes


def test_seeded_sampling_is_reproducible_and_inside_the_safe_range() -> None:
    a = validate(Proportional(), linear_spec(noise=0.001), episodes=4, seed=11)
    b = validate(Proportional(), linear_spec(noise=0.001), episodes=4, seed=11)
    c = validate(Proportional(), linear_spec(noise=0.001), episodes=4, seed=12)
    np.testing.assert_array_equal(a.trajectories.state, b.trajectories.state)
    assert not np.array_equal(a.trajectories.settings[:, 0], c.trajectories.settings[:, 0])
    init = a.trajectories.settings[:, 0]
    assert np.all(init >= SAFE[:, 0]) and np.all(init <= SAFE[:, 1])
    assert len({tuple(r) for r in init.round(12)}) == 4  # a different set per episode
    assert a.seeds["seed"] == 11 and a.seeds["sim_seed"] != a.seeds["initial_seed"]


def test_nan_action_is_recorded_not_applied() -> None:
    class NaNOnce(Proportional):
        def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
            u = super().predict(x)
            u[0, 0] = np.nan
            return u

    rep = validate(NaNOnce(), linear_spec(), initial=_initial(1.0), updates=10, seed=0)
    fin = rep.gate("finite")
    assert not fin.passed and all(v.episode == 0 for v in fin.violations)
    assert np.isfinite(rep.trajectories.settings).all()


def test_spread_bounds_the_initial_settings() -> None:
    for spread in (0.25, 1.0):
        rep = validate(Zero(), linear_spec(), episodes=40, seed=5, spread=spread)
        init = rep.trajectories.settings[:, 0]
        lo = NOMINAL + spread * (SAFE[:, 0] - NOMINAL)
        hi = NOMINAL + spread * (SAFE[:, 1] - NOMINAL)
        assert np.all(init >= lo) and np.all(init <= hi)
        # the draws fill the box: some coordinate comes within 10 % of the box edge
        assert np.any(init > hi - 0.1 * (hi - lo)) and np.any(init < lo + 0.1 * (hi - lo))
        assert rep.config["spread"] == spread


def test_bad_arguments_raise_config_error_listing_all() -> None:
    with pytest.raises(ConfigError) as exc:
        validate(Zero(), "knee-fsm", episodes=0, updates=-1, spread=1.5)
    text = str(exc.value)
    assert "episodes" in text and "updates" in text and "spread" in text
    with pytest.raises(ConfigError, match="no-such-sim"):
        validate(Zero(), "no-such-sim")
    with pytest.raises(ConfigError, match="predict"):
        validate(object(), linear_spec())
    with pytest.raises(ConfigError, match="shape"):
        validate(Zero(), linear_spec(), initial=np.zeros((2, 5)))


def test_report_json_md_png(tmp_path: Path) -> None:
    rep = validate(RaiseSwingStiffness(), linear_spec(noise=0.002), episodes=3, seed=2)
    paths = write_report(rep, tmp_path / "rep")
    assert {p.name for p in paths.values()} == {
        "report.json",
        "report.md",
        "errors.png",
        "impedance.png",
    }
    for p in paths.values():
        assert p.stat().st_size > 0
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = json.loads(paths["json"].read_text())
    for key in ("passed", "gates", "policy", "seeds", "config", "toolkit_version", "dataset"):
        assert key in d
    assert d["passed"] is False
    assert [e["passed"] for e in d["episodes"]] == [False] * 3  # every episode steps too far
    assert d["problem"]["name"] == "linear-test" and len(d["names"]["state"]) == 8
    assert [g["name"] for g in d["gates"]] == [
        "action_bounds",
        "rate_limit",
        "safe_range",
        "knee_range_of_motion",
        "torque_limit",
        "finite",
        "convergence",
    ]
    for g in d["gates"]:
        assert {"name", "passed", "violations", "metrics", "n_violations"} <= set(g)
    v = d["gates"][0]["violations"][0]
    assert {"episode", "update", "value", "limit", "message", "what"} <= set(v)
    md = paths["markdown"].read_text()
    assert "FAILED" in md and "action_bounds" in md and "![errors](errors.png)" in md


def test_artifact_hash_covers_every_file(tmp_path: Path) -> None:
    art = tmp_path / "pol"
    art.mkdir()
    (art / "policy.json").write_text('{"learner": "x"}')
    (art / "weights.npz").write_bytes(b"123")
    h1 = artifact_sha256(art)
    moved = tmp_path / "moved"
    art.rename(moved)
    assert artifact_sha256(moved) == h1  # the folder name is not part of the policy
    (moved / "weights.npz").write_bytes(b"124")
    assert artifact_sha256(moved) != h1


# ----------------------------------------------------------------------------- `gait replay`


@pytest.fixture
def linear_sim() -> Iterator[str]:
    """``--sim linear-test``: the stand-in, registered from this test file."""
    register(
        "linear-test",
        lambda cfg: LinearSimulator(cfg),
        spec=LINEAR_SPEC,
        description="linear knee-shaped stand-in (tests)",
    )
    yield "linear-test"
    unregister("linear-test")


def _artifact_with(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, policy: Any) -> Path:
    art = tmp_path / "policy"
    art.mkdir()
    (art / "policy.json").write_text(json.dumps({"learner": type(policy).__name__}))
    import learners

    monkeypatch.setattr(learners, "load", lambda path: policy)
    return art


def test_gait_replay_bad_policy_exits_1_and_names_the_gate(
    run_gait: Any, linear_sim: str, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    art = _artifact_with(monkeypatch, tmp_path, RaiseSwingStiffness())
    status, out, err = run_gait(
        "replay", art, "--sim", linear_sim, "--episodes", "2", "--report", tmp_path / "rep"
    )
    assert status == 1
    assert "action_bounds" in out + err and "SWF.stiffness_nm_per_rad" in out + err
    assert (tmp_path / "rep" / "report.json").is_file()
    d = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert d["passed"] is False and d["policy"]["sha256"] == artifact_sha256(art)


def test_gait_replay_good_policy_exits_0_json(
    run_gait: Any, linear_sim: str, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    art = _artifact_with(monkeypatch, tmp_path, Proportional())
    status, out, _ = run_gait(
        "replay", art, "--sim", linear_sim, "--episodes", "2", "--updates", "10", "--json"
    )
    assert status == 0
    d = json.loads(out)
    assert d["passed"] is True and d["config"]["updates"] == 10
    assert [e["passed"] for e in d["episodes"]] == [True, True]


def test_gait_replay_tolerance_options(
    run_gait: Any, linear_sim: str, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    art = _artifact_with(monkeypatch, tmp_path, Zero())
    # the zero policy leaves the sampled initial errors (a few degrees, a few %) in place: it fails
    # the default ±2°/±2 % band and passes a ±50°/±50 % band
    status, out, err = run_gait("replay", art, "--sim", linear_sim)
    assert status == 1 and "convergence" in err
    status, out, _ = run_gait(
        "replay", art, "--sim", linear_sim, "--json",
        "--set", "gates.tolerance.peak_error_rad=50", "--set", "gates.tolerance.duration_error=50",
    )
    d = json.loads(out)
    assert status == 0 and d["passed"] is True
    assert d["config"]["gates"]["tolerance"] == {"peak_error_rad": 50, "duration_error": 50}
    assert d["problem"]["tolerance"][:2] == pytest.approx([50 * DEG, 0.5])
    # a simulator option through --set reaches the simulator; an unknown one is refused
    status, out, _ = run_gait("replay", art, "--sim", linear_sim, "--json", "--set", "noise=0.01")
    assert json.loads(out)["config"]["sim"]["config"]["noise"] == 0.01
    status, _, err = run_gait("replay", art, "--sim", linear_sim, "--set", "cadence=fast")
    assert status == 2 and "unknown option 'cadence'" in err and "noise" in err


def test_gait_replay_bad_input_exits_2(run_gait: Any, tmp_path: Path) -> None:
    status, _, err = run_gait("replay", tmp_path / "missing", "--sim", "knee-fsm")
    assert status == 2 and "missing" in err and "Traceback" not in err
    (tmp_path / "p").mkdir()
    status, _, err = run_gait("replay", tmp_path / "p", "--episodes", "0")
    assert status == 2 and "episodes" in err
    status, _, err = run_gait(
        "replay", tmp_path / "p", "--set", "gates.tolerance.peak_error_rad=-1"
    )
    assert status == 2 and "tolerance" in err
    status, _, err = run_gait("replay", tmp_path / "p", "--spread", "0")
    assert status == 2 and "--spread" in err
    status, _, err = run_gait("replay", tmp_path / "p", "--subject", "5-3")
    assert status == 2 and "FIRST <= LAST, got '5-3'" in err
    status, _, err = run_gait("replay", tmp_path / "p", "--subject", "-1")
    assert status == 2 and "non-negative ids with FIRST <= LAST, got '-1'" in err
    status, _, err = run_gait("replay", tmp_path / "p", "--subject", "ten")
    assert status == 2 and "a range FIRST-LAST of ids (e.g. 0 or 100-129), got 'ten'" in err
    status, _, err = run_gait("replay", tmp_path / "p", "--subject", "100-129")
    assert status == 2 and "names 30 people but --episodes is 3; give --episodes 30" in err
    status, _, err = run_gait("replay", tmp_path / "p", "--set", "noequals")
    assert status == 2 and "key=value" in err
