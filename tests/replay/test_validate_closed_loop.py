"""Closed-loop validation on a small analytic stand-in simulator (known answers) and the CLI.

The stand-in is linear: per phase, peak error = θe − θe*, duration error = 0.02·(B − B*)/B_scale,
with a small seeded noise, so a proportional policy converges in a known number of updates and
a bad policy breaks known gates.
"""

from __future__ import annotations

import importlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.knee import ACTION_NAMES, PHASES, TABLE_I_BOUNDS
from replay.gates import table_i_box
from replay.report import write_report
from replay.validate import SimSpec, ValidationReport, artifact_sha256, validate

validate_mod = importlib.import_module(
    "replay.validate"
)  # the module (replay.validate is the function)

DEG = math.pi / 180
NOMINAL = np.tile([150.0, 2.0, 10 * DEG], 4)  # K N·m/rad, B N·m·s/rad, θe rad
SAFE = np.stack(
    [NOMINAL - np.tile([100.0, 1.5, 8 * DEG], 4), NOMINAL + np.tile([100.0, 1.5, 8 * DEG], 4)],
    axis=1,
)
B_SCALE = 0.5  # damping change giving a 2 % duration error


@dataclass
class _Res:
    errors: NDArray[np.float64]
    control_points: NDArray[np.float64]
    knee_norm_rad: NDArray[np.float64]
    peak_torque_nm: NDArray[np.float64]
    clipped: NDArray[np.bool_]
    knee_min_rad: NDArray[np.float64]
    knee_max_rad: NDArray[np.float64]
    finite: NDArray[np.bool_]


class LinearSim:
    """errors[p] = (θe − θe*, 0.02 (B − B*) / B_SCALE) + noise; torque grows with stiffness."""

    def __init__(self, n: int, seed: int, noise: float = 0.0) -> None:
        self.n = n
        self.rng = np.random.default_rng(seed)
        self.noise = noise
        self.calls: list[NDArray[np.float64]] = []

    def run(self, impedance: NDArray[np.float64], n_cycles: int) -> _Res:
        imp = np.asarray(impedance, dtype=np.float64)
        assert imp.shape == (self.n, 12)
        self.calls.append(imp.copy())
        d = imp - NOMINAL
        err = np.empty((self.n, 8))
        err[:, 0::2] = d[:, 2::3]
        err[:, 1::2] = 0.02 * d[:, 1::3] / B_SCALE
        err = err[:, None, :] + self.noise * self.rng.standard_normal((self.n, n_cycles, 8))
        tc = np.linspace(0, 1, 101)
        base = 0.35 + 0.3 * np.sin(2 * np.pi * tc)
        knee = base[None, None, :] + err[:, :, 0:1]
        peak_t = 0.2 * imp[:, 0::3].max(axis=1)  # 150 N·m/rad stiffness -> 30 N·m
        return _Res(
            errors=err,
            control_points=np.zeros((self.n, n_cycles, 4, 2)),
            knee_norm_rad=knee,
            peak_torque_nm=np.repeat(peak_t[:, None], n_cycles, axis=1),
            clipped=np.repeat((peak_t > 100.0)[:, None], n_cycles, axis=1),
            knee_min_rad=knee.min(axis=2),
            knee_max_rad=knee.max(axis=2),
            finite=np.isfinite(err).all(axis=2),
        )


def linear_spec(noise: float = 0.0) -> SimSpec:
    return SimSpec(
        name="linear-test",
        make=lambda n, s: LinearSim(n, s, noise),
        nominal=NOMINAL,
        safe_range=SAFE,
        cycles_per_update=4,
        torque_limit_nm=100.0,
        config={"noise": noise},
    )


class Proportional:
    """Corrects θe and B toward the target at the Table I step bound (a good policy)."""

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        x = np.atleast_2d(x)
        u = np.zeros((x.shape[0], 12))
        u[:, 2::3] = -x[:, 0::2]
        u[:, 1::3] = -x[:, 1::2] * B_SCALE / 0.02
        box = table_i_box()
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
    assert t.errors.shape == (3, 21, 8) and t.impedance.shape == (3, 21, 12)
    assert t.actions.shape == (3, 20, 12) and t.knee_min_rad.shape == (3, 21, 4)
    # known answer: STF θe error 4.5° corrected at ≤1° per update -> inside ±2° after 3 updates
    # (4.5 -> 3.5 -> 2.5 -> 1.5), SWF's ±2° steps finish earlier; the middle episode starts at 0
    assert rep.gate("convergence").metrics["updates_to_converge"] == [3, 0, 3]
    np.testing.assert_allclose(t.impedance[:, 1:] - t.impedance[:, :-1], t.actions, atol=1e-12)
    np.testing.assert_allclose(t.errors[:, -1], 0.0, atol=1e-12)
    assert rep.knee_before_rad.shape == (3, 101) and rep.knee_after_rad.shape == (3, 101)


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
    np.testing.assert_array_equal(a.trajectories.errors, b.trajectories.errors)
    assert not np.array_equal(a.trajectories.impedance[:, 0], c.trajectories.impedance[:, 0])
    init = a.trajectories.impedance[:, 0]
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
    assert np.isfinite(rep.trajectories.impedance).all()


def test_bad_arguments_raise_config_error_listing_all() -> None:
    with pytest.raises(ConfigError) as exc:
        validate(Zero(), "no-such-sim", episodes=0, updates=-1)
    text = str(exc.value)
    assert "episodes" in text and "updates" in text and "no-such-sim" in text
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
        "knee.png",
    }
    for p in paths.values():
        assert p.stat().st_size > 0
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = json.loads(paths["json"].read_text())
    for key in ("passed", "gates", "policy", "seeds", "config", "toolkit_version", "dataset"):
        assert key in d
    assert d["passed"] is False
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
def fake_knee_sim(monkeypatch: pytest.MonkeyPatch) -> None:
    """`--sim knee-fsm` runs the linear stand-in (the real simulator is tested elsewhere)."""
    monkeypatch.setitem(validate_mod._SIMS, "knee-fsm", lambda cfg: linear_spec())


def _artifact_with(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, policy: Any) -> Path:
    art = tmp_path / "policy"
    art.mkdir()
    (art / "policy.json").write_text(json.dumps({"learner": type(policy).__name__}))
    import learners

    monkeypatch.setattr(learners, "load", lambda path: policy)
    return art


def test_gait_replay_bad_policy_exits_1_and_names_the_gate(
    run_gait: Any, fake_knee_sim: None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    art = _artifact_with(monkeypatch, tmp_path, RaiseSwingStiffness())
    status, out, err = run_gait(
        "replay", art, "--sim", "knee-fsm", "--episodes", "2", "--report", tmp_path / "rep"
    )
    assert status == 1
    assert "action_bounds" in out + err and "SWF.stiffness_nm_per_rad" in out + err
    assert (tmp_path / "rep" / "report.json").is_file()
    d = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert d["passed"] is False and d["policy"]["sha256"] == artifact_sha256(art)


def test_gait_replay_good_policy_exits_0_json(
    run_gait: Any, fake_knee_sim: None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    art = _artifact_with(monkeypatch, tmp_path, Proportional())
    status, out, _ = run_gait("replay", art, "--episodes", "2", "--updates", "10", "--json")
    assert status == 0
    d = json.loads(out)
    assert d["passed"] is True and d["config"]["updates"] == 10


def test_gait_replay_tolerance_options(
    run_gait: Any, fake_knee_sim: None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    art = _artifact_with(monkeypatch, tmp_path, Zero())
    # the zero policy leaves the sampled initial errors (a few degrees, a few %) in place: it fails
    # the default ±2°/±2 % band and passes a ±50°/±50 % band
    status, out, err = run_gait("replay", art)
    assert status == 1 and "convergence" in err
    status, out, _ = run_gait(
        "replay", art, "--json", "--tolerance-peak-deg", "50", "--tolerance-duration-pct", "50"
    )
    d = json.loads(out)
    assert status == 0 and d["passed"] is True
    assert d["config"]["gates"]["tolerance_peak_deg"] == 50.0
    assert d["config"]["gates"]["tolerance_duration_pct"] == 50.0


def test_gait_replay_bad_input_exits_2(run_gait: Any, tmp_path: Path) -> None:
    status, _, err = run_gait("replay", tmp_path / "missing", "--sim", "knee-fsm")
    assert status == 2 and "missing" in err and "Traceback" not in err
    (tmp_path / "p").mkdir()
    status, _, err = run_gait("replay", tmp_path / "p", "--episodes", "0")
    assert status == 2 and "episodes" in err
    status, _, err = run_gait("replay", tmp_path / "p", "--tolerance-peak-deg", "-1")
    assert status == 2 and "tolerance" in err
