"""The simulator contract as a function: :func:`check_simulator` (scikit-learn's
``check_estimator`` is the model). The contract suite runs it over every simulator of the registry;
another distribution's simulator is checked the same way.

The checks:

- ``spec``: the simulator carries a :class:`~gaitdata.problems.ProblemSpec`; built from a registry
  entry, it is the entry's spec, its ``name`` is the entry's name, the entry's description is one
  line, and the entry's state/action names are the spec's;
- ``config``: an unknown configuration key is refused with :class:`~gaitdata.errors.ConfigError`
  naming it; ``describe()`` lists the options;
- ``env``: gymnasium's ``check_env`` on :meth:`~replay.simulator.Simulator.make_env` with every
  warning an error;
- ``batch``: the batched runner at the spec's nominal settings gives a state (E, n_state) or
  (E, C, n_state), ``finite`` (E, C) and per-cycle signals (E, C, …);
- ``gates``: the simulator's own gates have distinct names, and the generic and own gate names of
  the problem (:func:`replay.gates.gate_names`) are distinct.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from gaitdata.errors import ConfigError
from gaitdata.problems import ProblemSpec
from replay.simulator import Simulator
from replay.simulators import SimulatorInfo, get, make

__all__ = ["check_simulator", "simulator_checks"]


class _Case:
    def __init__(
        self, sim: Simulator | type[Simulator] | str, config: Mapping[str, Any] | None
    ) -> None:
        self.info: SimulatorInfo | None = None
        self.config = dict(config or {})
        if isinstance(sim, str):
            self.info = get(sim)
            self.factory: Callable[[Mapping[str, Any]], Simulator] = self.info.factory
            self.sim = make(sim, self.config)
        elif isinstance(sim, Simulator):
            self.factory = type(sim)
            self.sim = sim
        elif isinstance(sim, type) and issubclass(sim, Simulator):
            self.factory = sim
            self.sim = sim(self.config)
        else:
            raise TypeError(f"check_simulator: expected a Simulator, its class or a registered "
                            f"name, got {sim!r}")
        self.label = self.info.name if self.info is not None else type(self.sim).__name__


def _fail(case: _Case, check: str, message: str) -> AssertionError:
    return AssertionError(f"check_simulator({case.label}): {check}: {message}")


def _spec(case: _Case, _episodes: int, _seed: int) -> None:
    spec = case.sim.spec
    if not isinstance(spec, ProblemSpec):
        raise _fail(case, "spec", f"spec must be a ProblemSpec, got {type(spec).__name__}")
    info = case.info
    if info is None:
        return
    if spec != info.spec:
        raise _fail(case, "spec", "the simulator's spec is not its registry entry's")
    if case.sim.name != info.name:
        raise _fail(case, "spec", f"name {case.sim.name!r} is not the entry's {info.name!r}")
    if not info.description or "\n" in info.description:
        raise _fail(case, "spec", "the description must be one non-empty line")
    d = info.to_dict()
    if d["state"] != spec.state_names or d["action"] != spec.action_names:
        raise _fail(case, "spec", "the entry's state/action names are not the spec's")


def _config(case: _Case, _episodes: int, _seed: int) -> None:
    key = "no_such_option_"
    try:
        case.factory({**case.config, key: 1})
    except ConfigError as err:
        if key not in str(err):
            raise _fail(case, "config", f"the refusal does not name the key: {err}") from err
    else:
        raise _fail(case, "config", f"an unknown option {key!r} was accepted")
    described = case.sim.describe()
    if not isinstance(described, Mapping) or not isinstance(described.get("options"), Mapping):
        raise _fail(case, "config", "describe() must give a mapping with the options")


def _env(case: _Case, _episodes: int, _seed: int) -> None:
    try:
        from gymnasium.utils.env_checker import check_env
    except ImportError as err:
        raise ConfigError("check_simulator: the env check needs gymnasium; pip install "
                          "'gaitdata[sim]'") from err
    env = case.sim.make_env()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # any warning of gymnasium's checker fails the check
            check_env(env, skip_render_check=True)
    except Exception as err:
        raise _fail(case, "env", f"gymnasium check_env: {type(err).__name__}: {err}") from err
    finally:
        env.close()


def _batch(case: _Case, episodes: int, seed: int) -> None:
    spec = case.sim.spec
    nominal = spec.nominal
    if nominal is None:
        return  # no nominal settings to run the batch at: the rollout is the system's own
    settings = np.tile(np.asarray(nominal, dtype=np.float64), (episodes, 1))
    res = case.sim.batch(episodes, seed=seed).run(settings)
    state = np.asarray(res.state)
    ok = (state.ndim == 2 and state.shape == (episodes, spec.n_state)) or (
        state.ndim == 3 and state.shape[0] == episodes and state.shape[2] == spec.n_state
    )
    if not ok:
        raise _fail(case, "batch", f"state shape {state.shape}, expected ({episodes}, "
                    f"{spec.n_state}) or ({episodes}, C, {spec.n_state})")
    cycles = state.shape[1] if state.ndim == 3 else None
    if res.finite is not None:
        finite = np.asarray(res.finite)
        if finite.ndim != 2 or finite.shape[0] != episodes or (
            cycles is not None and finite.shape[1] != cycles
        ):
            raise _fail(case, "batch", f"finite shape {finite.shape}, expected ({episodes}, C)")
    for name, arr in res.signals.items():
        a = np.asarray(arr)
        if a.ndim < 2 or a.shape[0] != episodes or (cycles is not None and a.shape[1] != cycles):
            raise _fail(case, "batch", f"signal {name!r} shape {a.shape}, expected "
                        f"({episodes}, C, …)")


def _gates(case: _Case, _episodes: int, _seed: int) -> None:
    from replay.gates import gate_names

    own = case.sim.gates({})
    names = [getattr(g, "name", None) for g in own]
    if any(not isinstance(n, str) or not n for n in names) or len(set(names)) != len(names):
        raise _fail(case, "gates", f"the simulator's gates need distinct names, got {names}")
    every = gate_names(case.sim.spec, own)
    if len(set(every)) != len(every):
        raise _fail(case, "gates", f"gate names repeat: {every}")


_CHECKS: dict[str, Callable[[_Case, int, int], None]] = {
    "spec": _spec,
    "config": _config,
    "env": _env,
    "batch": _batch,
    "gates": _gates,
}


def simulator_checks() -> list[str]:
    """The names of the checks :func:`check_simulator` runs, in order."""
    return list(_CHECKS)


def check_simulator(
    sim: Simulator | type[Simulator] | str,
    *,
    config: Mapping[str, Any] | None = None,
    episodes: int = 2,
    seed: int = 0,
    checks: list[str] | None = None,
) -> list[str]:
    """Run the simulator contract (module docstring) on ``sim`` — a registered name, a
    :class:`~replay.simulator.Simulator` class or instance — built from ``config``; returns the
    names of the checks run. ``checks``: a subset of :func:`simulator_checks`. Raises
    :class:`AssertionError` naming the simulator and the check at the first violation."""
    names = simulator_checks() if checks is None else list(checks)
    unknown = [n for n in names if n not in _CHECKS]
    if unknown:
        raise ConfigError(
            f"check_simulator: unknown check(s) {', '.join(unknown)}; expected among "
            f"{', '.join(_CHECKS)}"
        )
    case = _Case(sim, config)
    for name in names:
        _CHECKS[name](case, episodes, seed)
    return names
