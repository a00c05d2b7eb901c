"""The simulator contract: one object gives the gymnasium Env and the batched runner of a system.

A :class:`Simulator` is built from a configuration mapping (``--sim-config FILE.toml`` and
``--set key=value``; unknown keys are refused) and carries its
:class:`~gaitdata.problems.ProblemSpec`.
It gives

- :meth:`~Simulator.make_env` — a ``gymnasium.Env`` (reinforcement learning, ``check_env``);
- :meth:`~Simulator.batch` — a :class:`BatchRunner` running E episodes in lock step, one update at
  a time: ``run(settings (E, n_settings)) -> UpdateResult``;
- :meth:`~Simulator.rollout` — the closed loop validation runs: by default the update loop below on
  the batch runner; a system whose protocol differs (trajectory following, trials, training blocks)
  overrides it and fills the same :class:`~replay.gates.Trajectories`;
- :meth:`~Simulator.gates` — gates the simulator declares beyond the spec's generic ones;
- report hooks :meth:`~Simulator.summary`, :meth:`~Simulator.markdown`, :meth:`~Simulator.plots`,
  :meth:`~Simulator.episode_fields`.

The default update loop (``spec.action_mode`` "increment": s(k) = s(k−1) + u(k); "absolute":
s(k) = u(k))::

    s(0) = initial;  x(0) = run(s(0)).state
    for k = 1 … n_updates:
        u(k) = policy.predict(x(k−1))      # (E, n_action); recorded as returned
        s(k) = s(k−1) + u(k)  or  u(k)     # a non-finite output is recorded, not applied
        x(k) = run(s(k)).state             # update-mean over the update's cycles

Settings are applied as the policy gave them — never clipped here — so the gates see what it did.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.options import options_from
from gaitdata.problems import ProblemSpec
from replay.gates import Gate, Trajectories

__all__ = ["BatchRunner", "Policy", "Simulator", "UpdateResult", "nanmean", "predict_batch"]

Array = NDArray[np.float64]


class Policy(Protocol):
    """Anything with ``predict(x)``: (E, n_state) -> (E, n_action), SI, in the spec's order."""

    def predict(self, x: Array) -> Array: ...


@dataclass
class UpdateResult:
    """One update of E episodes with C cycles each.

    ``state`` (E, n_state) update-mean, or (E, C, n_state) per cycle (averaged ignoring NaN);
    ``signals`` name -> (E, C) per-cycle values (gated by the spec's signal ranges and the
    simulator's gates); ``finite`` (E, C) whether each cycle stayed finite; ``extras`` name ->
    (E, C, …) per-cycle arrays kept for the report (averaged over cycles at the first and last
    update).
    """

    state: Array
    signals: dict[str, NDArray[Any]] = field(default_factory=dict)
    finite: NDArray[np.bool_] | None = None
    extras: dict[str, Array] = field(default_factory=dict)


class BatchRunner(Protocol):
    """E simulated episodes in lock step: each ``run`` is one update under ``settings``."""

    def run(self, settings: Array) -> UpdateResult: ...


def nanmean(a: Array, axis: int) -> Array:
    """Mean ignoring NaN; all-NaN slices give NaN without a warning."""
    finite = np.isfinite(a)
    n = finite.sum(axis=axis)
    s = np.where(finite, a, 0.0).sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: Array = np.where(n > 0, s / np.maximum(n, 1), np.nan)
    return out


def predict_batch(policy: Any, x: Array, spec: ProblemSpec) -> Array:
    """``policy.predict(x)`` for (E, n_state) states, checked to be (E, n_action)."""
    n = x.shape[0]
    try:
        u = np.asarray(policy.predict(x), dtype=np.float64)
    except (ValueError, TypeError) as err:
        raise ConfigError(
            f"policy: predict failed on a ({n}, {spec.n_state}) batch of {spec.name} states "
            f"({err}); the problem needs a policy with {spec.n_state} inputs "
            f"({', '.join(spec.state_names[:4])}{', …' if spec.n_state > 4 else ''}) and "
            f"{spec.n_action} outputs"
        ) from err
    if u.shape != (n, spec.n_action):
        raise ConfigError(
            f"policy: predict returned shape {u.shape} for {n} states, expected "
            f"({n}, {spec.n_action}) {spec.name} actions in the problem's order "
            f"({', '.join(spec.action_names[:4])}{', …' if spec.n_action > 4 else ''})"
        )
    return u


class Simulator(abc.ABC):
    """Base class of every registered simulator (see the module docstring).

    Subclasses set :attr:`spec` and :attr:`options` (the configuration keys with their defaults)
    and implement :meth:`make_env` and :meth:`batch`. ``self.config`` is the validated
    configuration: the defaults updated with what the user gave.
    """

    spec: ClassVar[ProblemSpec]
    description: ClassVar[str] = ""
    """One line for ``gait replay --list-sims`` (the registry reads it without building one)."""
    paper: ClassVar[str | None] = None
    """The paper in papers/ the system reproduces, when there is one."""
    options: ClassVar[dict[str, Any]] = {}
    """Configuration keys and their defaults (``--set key=value``); others are refused."""
    cycles_per_update: int = 1
    """Gait cycles (or strides, trials) one update lasts — for reports."""
    plot_names: ClassVar[dict[str, str]] = {"state": "state", "settings": "settings"}
    """File stems of the generic plots (a system may keep its historical names)."""

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        self.config: dict[str, Any] = options_from(
            f"simulator {self.spec.name}", dict(config or {}), self.options
        )

    @property
    def name(self) -> str:
        return self.spec.name

    # ------------------------------------------------------------------ the two faces
    @abc.abstractmethod
    def make_env(self) -> Any:
        """A ``gymnasium.Env`` of one episode of this system."""

    @abc.abstractmethod
    def batch(
        self, n_episodes: int, seed: int, subjects: Sequence[int] | None = None
    ) -> BatchRunner:
        """E episodes in lock step; ``subjects`` (E,) the simulated people (default 0 … E−1)."""

    # ------------------------------------------------------------------ validation
    def gates(self, params: Mapping[str, Mapping[str, Any]] | None = None) -> list[Gate]:
        """Gates this simulator declares (``params``: per gate name, user overrides)."""
        return []

    def rollout(
        self,
        policy: Any,
        *,
        initial: Array,
        n_updates: int,
        seed: int,
        subjects: Sequence[int] | None = None,
        spec: ProblemSpec | None = None,
    ) -> Trajectories:
        """The closed loop of the module docstring, E = ``len(initial)`` episodes."""
        spec = spec or self.spec
        init = np.asarray(initial, dtype=np.float64)
        n_ep = init.shape[0]
        runner = self.batch(n_ep, seed, subjects)
        settings = np.empty((n_ep, n_updates + 1, spec.n_settings))
        actions = np.zeros((n_ep, n_updates, spec.n_action))
        state = np.empty((n_ep, n_updates + 1, spec.n_state))
        signals: dict[str, list[NDArray[Any]]] = {}
        finite: list[NDArray[np.bool_]] = []
        first: dict[str, Array] = {}
        last: dict[str, Array] = {}
        current = init.copy()
        for k in range(n_updates + 1):
            if k > 0:
                x = state[:, k - 1, :]
                u = predict_batch(policy, np.where(np.isfinite(x), x, 0.0), spec)
                actions[:, k - 1, :] = u
                ok = np.isfinite(u)  # a broken output is recorded, not applied
                if spec.action_mode == "increment":
                    current = current + np.where(ok, u, 0.0)
                else:
                    current = np.where(ok, u, current)
            settings[:, k, :] = current
            with np.errstate(all="ignore"):
                res = runner.run(current.copy())
            st = np.asarray(res.state, dtype=np.float64)
            state[:, k, :] = nanmean(st, axis=1) if st.ndim == 3 else st
            for name, arr in res.signals.items():
                signals.setdefault(name, []).append(np.asarray(arr))
            fin = (
                res.finite
                if res.finite is not None
                else np.isfinite(st).reshape(n_ep, -1).all(axis=1, keepdims=True)
            )
            finite.append(np.asarray(fin, dtype=bool))
            if k == 0:
                first = {
                    n: nanmean(np.asarray(a, dtype=np.float64), 1) for n, a in res.extras.items()
                }
            if k == n_updates:
                last = {
                    n: nanmean(np.asarray(a, dtype=np.float64), 1) for n, a in res.extras.items()
                }
        return Trajectories(
            state=state,
            settings=settings,
            actions=actions,
            signals={n: np.stack(v, axis=1) for n, v in signals.items()},
            finite=np.stack(finite, axis=1),
            extras={"first": first, "last": last},
        )

    # ------------------------------------------------------------------ reports
    def describe(self) -> dict[str, Any]:
        """What ``--list-sims --json`` shows beyond the registry's entry."""
        return {"options": {k: v for k, v in self.options.items()}}

    def summary(self, report: Any) -> dict[str, Any] | None:
        """A ``summary`` object for report.json that scripts read (``None``: none)."""
        return None

    def episode_fields(self, report: Any, episode: int) -> dict[str, Any]:
        """Extra per-episode fields of report.json."""
        return {}

    def extras(self, report: Any) -> dict[str, Any] | None:
        """An ``extras`` object for report.json: diagnostics beyond the fixed ``summary``
        (``None``: none, and report.json has no ``extras`` key)."""
        return None

    def summary_lines(self, report: Any) -> list[str]:
        """Extra human lines after the per-episode lines."""
        return []

    def markdown(self, report: Any) -> list[str]:
        """Extra Markdown lines for report.md (after the episode table)."""
        return []

    def plots(self, report: Any, out_dir: Path) -> dict[str, Path]:
        """Extra plots written into ``out_dir`` (name -> path); write them atomically."""
        return {}

    def record(self, out: Path, **options: Any) -> Any:
        """Simulated sessions written as a recording (``gait simulate``); not every system has one.

        ``options``: ``sessions``, ``fmt``, ``seed``, ``subject`` and, when given, ``updates`` and
        ``cycles_per_update``. Returns an object with ``path``, ``to_dict()`` (JSON-ready) and
        ``lines()`` (what the command prints).
        """
        raise ConfigError(
            f"gait simulate: the simulator {self.name!r} has no recorder; simulators that record "
            "sessions are listed by `gait replay --list-sims`"
        )

    has_recorder: ClassVar[bool] = False
