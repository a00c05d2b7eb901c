"""A system from another distribution, added by installing it — no file of the project edited.

A throw-away distribution is built in a temporary folder: a module ``toy_gait_plugin`` (a problem
spec, a Simulator, a Learner with its own example data, a demo) and a
``toy_gait_plugin-0.1.dist-info`` with ``entry_points.txt``, put on the ``PYTHONPATH`` of
subprocesses. ``gait replay --list-sims --json``, ``gait fit --list --json`` and ``gait demo
--list`` show its entries with the distribution's name, ``gait fit`` / ``gait replay --sim`` /
``gait demo`` run on them end to end, and the contract checks pass on them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from gaitdata.trials import TrialSet

PLUGIN = textwrap.dedent('''
    """A toy gait system: tune one spring stiffness (N/m) to the simulated subject's optimum."""

    from __future__ import annotations

    from pathlib import Path
    from typing import Any, ClassVar

    import gymnasium as gym
    import numpy as np

    from gaitdata.problems import Dim, ProblemSpec
    from learners.base import ExampleData, Learner, Param, as_trials, interval
    from replay.simulator import Simulator, UpdateResult

    OPTIMUM = 4200.0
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
    )


    class ToyEnv(gym.Env):
        metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

        def __init__(self) -> None:
            self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
            self.observation_space = gym.spaces.Box(-10.0, 10.0, (1,), np.float32)
            self._k = 0

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self._k = 0
            return np.array([self.np_random.uniform(-1, 1)], dtype=np.float32), {}

        def step(self, action):
            x = (5000.0 + 4000.0 * float(np.clip(action[0], -1, 1)) - OPTIMUM) / 1000.0
            self._k += 1
            return np.array([x], dtype=np.float32), -x * x, False, self._k >= 5, {}


    class ToyRunner:
        def __init__(self, n: int, seed: int) -> None:
            self.rng, self.n = np.random.default_rng(seed), n

        def run(self, settings):
            x = (settings[:, 0] - OPTIMUM)[:, None] + 20.0 * self.rng.standard_normal((self.n, 3))
            return UpdateResult(state=x[:, :, None], finite=np.isfinite(x))


    class ToySimulator(Simulator):
        """toy spring stiffness tuning (a plug-in distribution's simulator)"""

        spec: ClassVar[ProblemSpec] = TOY
        description: ClassVar[str] = "toy spring stiffness tuning (plug-in)"
        options: ClassVar[dict[str, Any]] = {"cycles": 3}

        def make_env(self):
            return ToyEnv()

        def batch(self, n_episodes, seed, subjects=None):
            return ToyRunner(n_episodes, seed)


    class ToyStep(Learner):
        """Fits trials (setting -> squared error); moves the setting toward the fitted optimum."""

        params: ClassVar[dict[str, Param]] = {"step": interval(0, 1e5, doc="N/m per update")}
        cli_name: ClassVar[str | None] = "toy-step"
        data_kind: ClassVar[str] = "trials"
        description: ClassVar[str] = "toy: quadratic fit of trials, bounded step (plug-in)"
        _fitted_attrs: ClassVar[tuple[str, ...]] = ("optimum_",)

        def __init__(self, *, step: float = 1000.0) -> None:
            self._set_params(step=step)

        def fit(self, data):
            tr = as_trials(data, "ToyStep")
            c = np.polyfit(tr.params[:, 0], tr.outcome, 2)
            self.optimum_ = float(-c[1] / (2 * c[0]))
            return self

        def predict(self, x):
            self._check_fitted("predict")
            err = np.asarray(x, dtype=np.float64)  # (1,) or (E, 1): the error s - s*
            return (self.optimum_ + err) - np.clip(err, -self.step, self.step)

        def _fitted_state(self):
            doc = {"features": {"state": ["error_n_per_m"], "action": ["stiffness_n_per_m"]},
                   "units": {"state": ["N/m"], "action": ["N/m"]}, "normaliser": None,
                   "data_hash": "toy", "evaluation": None}
            return doc, {"optimum": np.array([self.optimum_])}

        @classmethod
        def _restore(cls, config, doc, arrays):
            obj = cls(**config)
            obj.optimum_ = float(arrays["optimum"][0])
            return obj

        @classmethod
        def example_data(cls, seed: int = 0) -> ExampleData:
            s = np.linspace(2000.0, 8000.0, 9)
            y = ((s - OPTIMUM) / 1000.0) ** 2 + 1e-3 * np.random.default_rng(seed).normal(size=9)
            return ExampleData((s, y), np.array([[-500.0], [0.0], [800.0]]))


    def toy_demo(out: Path, *, seed: int, quick: bool, options: dict, log) -> int:
        """the toy spring tuned in one call (a plug-in distribution's demo)"""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "report.json").write_text('{"seed": %d, "quick": %s}' % (seed, str(quick).lower()))
        log(f"toy demo -> {out}")
        return 0


    toy_demo.description = "the toy spring tuned in one call (a plug-in distribution's demo)"
''')

ENTRY_POINTS = """\
[gaitdata.simulators]
toy-spring = toy_gait_plugin:ToySimulator

[gaitdata.problems]
toy-spring = toy_gait_plugin:TOY

[gaitdata.learners]
toy-step = toy_gait_plugin:ToyStep

[gaitdata.demos]
toy-demo = toy_gait_plugin:toy_demo
"""


@pytest.fixture(scope="module")
def plugin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    site = tmp_path_factory.mktemp("site")
    (site / "toy_gait_plugin").mkdir()
    (site / "toy_gait_plugin" / "__init__.py").write_text(PLUGIN)
    info = site / "toy_gait_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy_gait_plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    return site


def _run(site: Path, cwd: Path, *args: object, code: str | None = None
         ) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), *filter(None, [env.get("PYTHONPATH")])])
    cmd = [sys.executable, "-c", code] if code else [sys.executable, "-m", "gaitdata.cli"]
    return subprocess.run([*cmd, *map(str, args)], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300, check=False)


def test_the_plugin_lists_beside_the_builtins(plugin: Path, tmp_path: Path) -> None:
    r = _run(plugin, tmp_path, "replay", "--list-sims", "--json")
    assert r.returncode == 0, r.stderr
    rows = {s["name"]: s for s in json.loads(r.stdout)["simulators"]}
    assert rows["toy-spring"]["distribution"] == "toy_gait_plugin"
    assert rows["toy-spring"]["problem"] == "toy-spring" and rows["toy-spring"]["options"] == {
        "cycles": 3}
    assert rows["knee-fsm"]["distribution"] == "gaitdata"
    r = _run(plugin, tmp_path, "fit", "--list", "--json")
    assert r.returncode == 0, r.stderr
    rows = {x["name"]: x for x in json.loads(r.stdout)["learners"]}
    assert rows["toy-step"]["distribution"] == "toy_gait_plugin"
    assert rows["toy-step"]["data_kind"] == "trials" and rows["pi"]["distribution"] == "gaitdata"
    r = _run(plugin, tmp_path, "demo", "--list")
    assert r.returncode == 0, r.stderr
    assert "toy-demo" in r.stdout and "a plug-in distribution's demo" in r.stdout
    r = _run(plugin, tmp_path, "demo", "--list", "--json")
    demos = {d["name"]: d for d in json.loads(r.stdout)["demos"]}
    assert demos["toy-demo"]["distribution"] == "toy_gait_plugin"
    assert sum(d["default"] for d in demos.values()) == 1 and not demos["toy-demo"]["default"]


def test_fit_replay_and_demo_run_on_the_plugin(plugin: Path, tmp_path: Path) -> None:
    s = np.linspace(2000.0, 8000.0, 9)
    trials = TrialSet(params=s, outcomes=((s - 4200.0) / 1000.0) ** 2,
                      param_names=["stiffness_n_per_m"], outcome_names=["error_sq"],
                      param_units=["N/m"], outcome_units=["1"]).save(tmp_path / "trials.csv")
    r = _run(plugin, tmp_path, "fit", "toy-step", trials, "--out", "pol", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["learner"] == "ToyStep"
    r = _run(plugin, tmp_path, "replay", "pol", "--sim", "toy-spring", "--episodes", "3",
             "--spread", "1.0", "--json", "--report", "rep")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["passed"] is True and len(doc["episodes"]) == 3
    assert (tmp_path / "rep" / "report.json").is_file()
    r = _run(plugin, tmp_path, "demo", "toy-demo", "--quick", "--seed", "4")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "demo-output" / "toy-demo" / "report.json").read_text()) == {
        "seed": 4, "quick": True}


def test_the_contract_checks_run_on_the_plugin(plugin: Path, tmp_path: Path) -> None:
    code = (
        "import learners, replay\n"
        "from learners.base import learner_classes\n"
        "from replay.simulators import names\n"
        "assert 'toy-step' in learner_classes() and 'toy-spring' in names()\n"
        "print(learners.check_learner(learner_classes()['toy-step']))\n"
        "print(replay.check_simulator('toy-spring'))\n"
    )
    r = _run(plugin, tmp_path, code=code)
    assert r.returncode == 0, r.stderr
    assert "deterministic" in r.stdout and "gates" in r.stdout
