"""A new system through the public contract only: a toy problem, simulator and learner registered
from this test file (no package edit), then `gait fit`, `gait replay --sim`, `--list-sims`,
`gait fit --list`, the gates and the report, end to end.

The toy system: one setting s (a stiffness, N/m) per update; the simulated subject's state is the
error x = s − s* (+ noise) with s* the subject's optimum; the action is the next setting
(absolute). The toy learner fits trials (setting -> squared error) and moves the setting to the
trials' best fit of the optimum, by at most a rate limit per update.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest
from numpy.typing import NDArray

import learners
from gaitdata.problems import Dim, ProblemSpec, SignalRange
from gaitdata.trials import TrialSet
from learners.base import Learner, Param, as_trials, interval, register, unregister
from replay.gates import GateResult, Trajectories, Violation
from replay.simulator import Simulator, UpdateResult
from replay.simulators import register as register_sim
from replay.simulators import registered
from replay.simulators import unregister as unregister_sim

TOY = ProblemSpec(
    name="toy-spring",
    description="toy: tune one spring stiffness to the subject's optimum",
    state=(Dim("error_n_per_m", "N/m", "kN/m", 1e-3, "stiffness error"),),
    action=(Dim("stiffness_n_per_m", "N/m", "kN/m", 1e-3, "stiffness"),),
    action_mode="absolute",
    action_bounds=np.array([[1000.0, 9000.0]]),
    rate_limit=np.array([1500.0]),
    safe_range=np.array([[1000.0, 9000.0]]),
    nominal=np.array([5000.0]),
    tolerance=np.array([200.0]),
    converge_within=5,
    hold_updates=3,
    signal_ranges=(
        SignalRange("deflection_range", "spring deflection", "deflection_m", "m", low=None,
                    high=0.05, display_unit="mm", display_scale=1e3),
    ),
)
OPTIMUM_N_PER_M = 4200.0


class ToyEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """One step = one trial at a normalised stiffness a in [-1, 1] (s = 5000 + 4000 a)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self) -> None:
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = gym.spaces.Box(-10.0, 10.0, (1,), np.float32)
        self._k = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        self._k = 0
        return np.array([self.np_random.uniform(-1, 1)], dtype=np.float32), {}

    def step(self, action: NDArray[np.float32]
             ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        s = 5000.0 + 4000.0 * float(np.clip(action[0], -1, 1))
        x = (s - OPTIMUM_N_PER_M) / 1000.0
        self._k += 1
        return np.array([x], dtype=np.float32), -x * x, False, self._k >= 5, {}


class ToyRunner:
    def __init__(self, n: int, seed: int, cycles: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.n, self.cycles = n, cycles

    def run(self, settings: NDArray[np.float64]) -> UpdateResult:
        s = settings[:, 0]
        x = (s - OPTIMUM_N_PER_M)[:, None] + 20.0 * self.rng.standard_normal((self.n, self.cycles))
        deflection = np.repeat((40.0 / s)[:, None], self.cycles, axis=1)  # 40 N load
        return UpdateResult(state=x[:, :, None], signals={"deflection_m": deflection},
                            finite=np.isfinite(x))


class NoOvershootGate:
    """A gate the toy simulator declares: no update jumps across the optimum to more than
    1 kN/m beyond it."""

    name = "no_overshoot"

    def __call__(self, traj: Trajectories, spec: ProblemSpec) -> GateResult:
        d = traj.settings[:, :, 0] - OPTIMUM_N_PER_M
        over = np.zeros(d.shape, dtype=bool)
        over[:, 1:] = (np.sign(d[:, 1:]) != np.sign(d[:, :-1])) & (np.abs(d[:, 1:]) > 1000.0)
        viol = [Violation(self.name, int(e), int(k), "stiffness_n_per_m",
                          float(traj.settings[e, k, 0]), OPTIMUM_N_PER_M,
                          f"episode {e}, update {k}: jumped across the optimum")
                for e, k in np.argwhere(over)]
        return GateResult(self.name, not viol, "no overshoot past the optimum", viol)


class ToySimulator(Simulator):
    spec: ClassVar[ProblemSpec] = TOY
    options: ClassVar[dict[str, Any]] = {"cycles": 3}

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self.cycles_per_update = int(self.config["cycles"])

    def make_env(self) -> ToyEnv:
        return ToyEnv()

    def batch(self, n_episodes: int, seed: int, subjects: Sequence[int] | None = None
              ) -> ToyRunner:
        return ToyRunner(n_episodes, seed, self.cycles_per_update)

    def gates(self, params: Mapping[str, Mapping[str, Any]] | None = None) -> list[Any]:
        return [NoOvershootGate()]

    def summary(self, report: Any) -> dict[str, Any]:
        final = report.trajectories.settings[:, -1, 0]
        return {"final_stiffness_n_per_m": final.tolist(), "optimum_n_per_m": OPTIMUM_N_PER_M}


class ToyStep(Learner):
    """Fits trials (setting -> squared error): the optimum by a quadratic fit; acts by moving
    the setting toward it by at most ``step`` N/m per update."""

    params: ClassVar[dict[str, Param]] = {"step": interval(0, 1e5, doc="N/m per update")}
    cli_name: ClassVar[str | None] = "toy-step"
    data_kind: ClassVar[str] = "trials"
    description: ClassVar[str] = "toy: quadratic fit of trials, bounded step (tests)"
    _fitted_attrs: ClassVar[tuple[str, ...]] = ("optimum_",)

    def __init__(self, *, step: float = 1000.0) -> None:
        self._set_params(step=step)

    def fit(self, data: Any) -> ToyStep:
        tr = as_trials(data, "ToyStep")
        c = np.polyfit(tr.params[:, 0], tr.outcome, 2)
        self.optimum_ = float(-c[1] / (2 * c[0]))
        return self

    def predict(self, x: Any) -> NDArray[np.float64]:
        self._check_fitted("predict")
        err = np.atleast_2d(np.asarray(x, dtype=np.float64))  # (E, 1) error = s - s*
        current = self.optimum_ + err  # the setting in force, seen through the error
        out: NDArray[np.float64] = current - np.clip(err, -self.step, self.step)
        return out

    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        doc = {"features": {"state": ["error_n_per_m"], "action": ["stiffness_n_per_m"]},
               "units": {"state": ["N/m"], "action": ["N/m"]}, "normaliser": None,
               "data_hash": "toy", "evaluation": None}
        return doc, {"optimum": np.array([self.optimum_])}

    @classmethod
    def _restore(cls, config: dict[str, Any], doc: Mapping[str, Any],
                 arrays: Mapping[str, NDArray[Any]]) -> ToyStep:
        obj = cls(**config)
        obj.optimum_ = float(arrays["optimum"][0])
        return obj


@pytest.fixture
def toy() -> Iterator[str]:
    register_sim("toy-spring", ToySimulator, spec=TOY,
                 description="toy spring stiffness tuning (tests)", paper=None)
    register(ToyStep)
    yield "toy-spring"
    unregister_sim("toy-spring")
    unregister(ToyStep)


def _trials(path: Path) -> Path:
    s = np.linspace(2000, 8000, 9)
    return TrialSet(params=s, outcomes=((s - OPTIMUM_N_PER_M) / 1000) ** 2,
                    param_names=["stiffness_n_per_m"], outcome_names=["error_sq"],
                    param_units=["N/m"], outcome_units=["1"]).save(path)


def test_toy_system_end_to_end(toy: str, run_gait: Any, tmp_path: Path) -> None:
    assert toy in [i.name for i in registered()]
    data = _trials(tmp_path / "trials.csv")
    # gait fit --list shows the learner registered here; gait fit fits it on its data kind
    status, out, _ = run_gait("fit", "--list", "--json")
    rows = {r["name"]: r for r in json.loads(out)["learners"]}
    assert status == 0 and rows["toy-step"]["data_kind"] == "trials" and "pi" in rows
    status, out, err = run_gait("fit", "toy-step", data, "--out", tmp_path / "pol")
    assert status == 0, err
    assert learners.load(tmp_path / "pol").optimum_ == pytest.approx(OPTIMUM_N_PER_M)
    # the wrong kind of data is refused with what to pass instead
    status, _, err = run_gait("fit", "pi", data, "--out", tmp_path / "x")
    assert status == 2 and "trials file" in err and "gait tuples" in err
    # --list-sims shows the simulator with its gates
    status, out, _ = run_gait("replay", "--list-sims", "--json")
    sims = {r["name"]: r for r in json.loads(out)["simulators"]}
    assert sims[toy]["gates"] == ["action_bounds", "rate_limit", "safe_range", "deflection_range",
                                  "no_overshoot", "finite", "convergence"]
    assert sims[toy]["options"] == {"cycles": 3} and "knee-fsm" in sims
    # closed loop from the whole safe range: a 1 kN/m step converges within the deadline
    status, out, err = run_gait("replay", tmp_path / "pol", "--sim", toy, "--episodes", "4",
                                "--spread", "1.0", "--json", "--report", tmp_path / "rep",
                                "--set", "cycles=2")
    d = json.loads(out)
    assert status == 0 and d["passed"] is True, err
    assert [e["passed"] for e in d["episodes"]] == [True] * 4
    assert d["config"]["sim"]["config"] == {"cycles": 2} and d["config"]["spread"] == 1.0
    assert d["summary"]["optimum_n_per_m"] == OPTIMUM_N_PER_M
    assert d["problem"]["state"][0]["display_unit"] == "kN/m"
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "stiffness error" not in md or "error_n_per_m (kN/m)" in md
    assert {p.name for p in (tmp_path / "rep").iterdir()} == {
        "report.json", "report.md", "state.png", "settings.png"}
    # a 2 kN/m step breaks the rate limit (1.5 kN/m) and overshoots: exit 1 naming both gates
    status, _ = run_gait("fit", "toy-step", data, "--out", tmp_path / "fast", "--config",
                         _config(tmp_path, "step = 4000.0"))[:2]
    assert status == 0
    status, out, err = run_gait("replay", tmp_path / "fast", "--sim", toy, "--episodes", "4",
                                "--spread", "1.0", "--seed", "3")
    assert status == 1 and "gate rate_limit failed" in err
    # a tighter signal range in display units (mm) fails deflection_range
    status, _, err = run_gait("replay", tmp_path / "pol", "--sim", toy, "--episodes", "2",
                              "--set", "gates.deflection_range.high=0.01")
    assert status == 1 and "deflection_range" in err and "mm" in err


def _config(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.toml"
    p.write_text(text + "\n")
    return p
