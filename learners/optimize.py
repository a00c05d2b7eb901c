"""Ask/tell optimisers of trial parameters: the shared base, state files and the registry.

Every optimiser here has the same interface (the Bayesian optimiser's, issue-fixed)::

    opt = Optimizer(bounds=[(0.1, 1.0)], seed=0)   # minimises; maximize=True maximises
    x = opt.ask()            # np.ndarray (d,): the parameters to try next
    opt.tell(x, y)           # y: float, the trial's outcome
    opt.recommend()          # np.ndarray (d,): the optimiser's best estimate of the optimum
    opt.recommend(kind="observed")   # the best observed point

``ask`` is a pure function of the configuration and the trials told so far (asking twice without
a ``tell`` gives the same point), so the state is just ``config`` + ``trials``: a JSON document
(floats written by ``repr`` round-trip exactly) that :meth:`AskTellOptimizer.save` writes
atomically and :func:`load_optimizer` restores — a resumed optimiser asks exactly what the
original would have. Never pickle.

State file::

    {"format": "gaitdata.optimizer", "format_version": 1, "optimizer": "BayesianOptimizer",
     "config": {"bounds": [[0.1, 1.0]], ...}, "trials": [{"x": [0.4], "y": 1.23}, ...],
     "toolkit_version": "0.1.0"}

Bad input raises :class:`gaitdata.errors.ConfigError` and leaves the optimiser unchanged:
``x`` outside the bounds or of the wrong size, a non-finite ``y``.
"""

from __future__ import annotations

import abc
import json
import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import NDArray

from gaitdata import registry
from gaitdata.errors import ConfigError, PolicyFormatError
from learners.base import Invalid, Param, boolean

__all__ = [
    "OPTIMIZERS",
    "STATE_FORMAT",
    "STATE_VERSION",
    "AskTellOptimizer",
    "bounds_param",
    "load_optimizer",
    "optimizer_from_state",
    "register_optimizer",
]

STATE_FORMAT = "gaitdata.optimizer"
STATE_VERSION = 1

Opt = TypeVar("Opt", bound="AskTellOptimizer")
KIND = "optimizers"
"""The registry kind (:mod:`gaitdata.registry`) of ask/tell optimisers: entry name = short name."""


class _Optimizers(Mapping[str, "type[AskTellOptimizer]"]):
    """The registry's ``optimizers`` entries as a read-only mapping, loaded on access."""

    def __getitem__(self, name: str) -> type[AskTellOptimizer]:
        entry = registry.entries(KIND).get(name)
        if entry is None:
            raise KeyError(name)
        cls = entry.load()
        if not (isinstance(cls, type) and issubclass(cls, AskTellOptimizer)):
            raise ConfigError(
                f"optimizer {name!r} ({entry.target}): the entry point must name a "
                f"learners.AskTellOptimizer subclass, not {type(cls).__name__}"
            )
        if not cls.short_name:
            cls.short_name = name
        return cls

    def __iter__(self) -> Iterator[str]:
        return iter(registry.names(KIND))

    def __len__(self) -> int:
        return len(registry.names(KIND))

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in registry.entries(KIND)


OPTIMIZERS: Mapping[str, type[AskTellOptimizer]] = _Optimizers()
"""Ask/tell optimisers by short name (``bo``, ``greedy``, ``random``, and whatever another
installed distribution declares in group ``gaitdata.optimizers``), loaded on access."""


def register_optimizer(name: str) -> Any:
    """Class decorator: make the optimiser known by ``name`` and loadable from a state file (a
    class an entry point declares already is not registered a second time)."""

    def deco(cls: type[Opt]) -> type[Opt]:
        cls.short_name = name
        declared = registry.entries(KIND).get(name)
        if declared is None or declared.target != f"{cls.__module__}:{cls.__qualname__}":
            registry.register(KIND, name, obj=cls, replace=True)
        return cls

    return deco


def bounds_param() -> Param:
    """``[(low, high), ...]`` with finite low < high, one pair per parameter -> (d, 2) array."""

    def check(v: Any) -> NDArray[np.float64]:
        try:
            b = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise Invalid("a list of (low, high) pairs, one per parameter") from err
        if b.ndim == 1 and b.shape == (2,):
            b = b.reshape(1, 2)
        ok = b.ndim == 2 and b.shape[1] == 2 and b.shape[0] >= 1 and bool(np.all(np.isfinite(b)))
        if not ok or not np.all(b[:, 1] > b[:, 0]):
            raise Invalid("a list of (low, high) pairs with finite low < high, one per parameter")
        return b

    return Param(check, "the parameter box (d, 2), SI")


class AskTellOptimizer(abc.ABC):
    """Base of the ask/tell optimisers: validated keyword-only config, trials, state files."""

    params: ClassVar[dict[str, Param]] = {
        "bounds": bounds_param(),
        "maximize": boolean("maximise the outcome instead of minimising it"),
    }
    short_name: ClassVar[str] = ""

    bounds: NDArray[np.float64]
    maximize: bool

    def __init__(self, **config: Any) -> None:
        problems: list[str] = []
        for name, spec in self.params.items():
            try:
                setattr(self, name, spec.check(config[name]))
            except Invalid as err:
                shown = repr(config[name])
                problems.append(f"{type(self).__name__}: {name} must be {err}, got {shown[:120]}")
        if problems:
            raise ConfigError(problems)
        self._x: list[NDArray[np.float64]] = []
        self._y: list[float] = []

    # -- configuration
    @property
    def dim(self) -> int:
        """Number of parameters d."""
        return int(self.bounds.shape[0])

    def get_params(self) -> dict[str, Any]:
        """The configuration as given (validated)."""
        return {name: getattr(self, name) for name in self.params}

    def config_json(self) -> dict[str, Any]:
        """The configuration as JSON values."""
        from gaitdata.util import to_jsonable

        out: dict[str, Any] = to_jsonable(self.get_params())
        return out

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.config_json().items())
        return f"{type(self).__name__}({args})"

    # -- trials
    @property
    def n_trials(self) -> int:
        """Trials told so far."""
        return len(self._y)

    @property
    def X(self) -> NDArray[np.float64]:
        """Parameters told so far, (n, d) SI."""
        return np.array(self._x, dtype=np.float64).reshape(-1, self.dim)

    @property
    def y(self) -> NDArray[np.float64]:
        """Outcomes told so far, (n,), as given (not negated for ``maximize``)."""
        return np.array(self._y, dtype=np.float64)

    def _loss(self) -> NDArray[np.float64]:
        """Outcomes as a loss to minimise, (n,)."""
        return -self.y if self.maximize else self.y

    def check_x(self, x: Any, who: str = "tell") -> NDArray[np.float64]:
        """``x`` as a (d,) array inside the bounds; :class:`ConfigError` otherwise."""
        name = type(self).__name__
        try:
            a = np.asarray(x, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as err:
            raise ConfigError(f"{name}.{who}: x must be {self.dim} number(s), got {x!r}") from err
        if a.shape != (self.dim,):
            raise ConfigError(
                f"{name}.{who}: x must have {self.dim} value(s) (one per parameter), got {a.size}"
            )
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{name}.{who}: x must be finite, got {a.tolist()}")
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        eps = 1e-12 * np.maximum(1.0, np.abs(self.bounds).max(axis=1))
        outside = (a < lo - eps) | (a > hi + eps)
        if np.any(outside):
            j = int(np.flatnonzero(outside)[0])
            raise ConfigError(
                f"{name}.{who}: x[{j}] = {a[j]:g} is outside the bounds "
                f"[{lo[j]:g}, {hi[j]:g}]; try a value inside them"
            )
        out: NDArray[np.float64] = np.clip(a, lo, hi)
        return out

    def tell(self, x: Any, y: float) -> None:
        """Record the outcome ``y`` of a trial at ``x`` (need not be the last asked point)."""
        xa = self.check_x(x)
        try:
            yf = float(y)
        except (TypeError, ValueError) as err:
            raise ConfigError(f"{type(self).__name__}.tell: y must be a number, got {y!r}") from err
        if not math.isfinite(yf):
            raise ConfigError(
                f"{type(self).__name__}.tell: y must be finite, got {yf}; repeat the trial or "
                "leave it out"
            )
        self._x.append(xa)
        self._y.append(yf)

    @abc.abstractmethod
    def ask(self) -> NDArray[np.float64]:
        """The parameters to try next, (d,) SI inside the bounds."""

    def recommend(self, kind: str = "model") -> NDArray[np.float64]:
        """The best estimate of the optimum, (d,): ``"model"`` (the default; see the subclass) or
        ``"observed"`` (the trial with the best outcome)."""
        if kind not in ("model", "observed"):
            raise ConfigError(
                f"{type(self).__name__}.recommend: kind must be 'model' or 'observed', got {kind!r}"
            )
        if not self._y:
            raise ConfigError(f"{type(self).__name__}.recommend: no trials told yet")
        if kind == "observed":
            best: NDArray[np.float64] = self.X[int(np.argmin(self._loss()))].copy()
            return best
        return self._recommend_model()

    def _recommend_model(self) -> NDArray[np.float64]:
        return self.recommend(kind="observed")

    # -- state
    def state(self) -> dict[str, Any]:
        """The JSON state document (module docstring)."""
        from gaitdata.util import VERSION as __version__

        return {
            "format": STATE_FORMAT,
            "format_version": STATE_VERSION,
            "optimizer": type(self).__name__,
            "config": self.config_json(),
            "trials": [{"x": xi.tolist(), "y": yi}
                       for xi, yi in zip(self._x, self._y, strict=True)],
            "toolkit_version": __version__,
        }

    def save(self, path: str | Path) -> Path:
        """Write the state JSON atomically (temporary sibling, fsync, rename); returns ``path``."""
        from gaitdata.util import atomic_write

        text = json.dumps(self.state(), indent=1, allow_nan=False) + "\n"

        def write(tmp: Path) -> None:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())

        return atomic_write(path, write)

    @classmethod
    def from_config(cls: type[Opt], config: Mapping[str, Any]) -> Opt:
        """An optimiser from a JSON config (``state()["config"]``)."""
        return cls(**dict(config))


def optimizer_from_state(doc: Any, where: str = "state") -> AskTellOptimizer:
    """Rebuild an optimiser from :meth:`AskTellOptimizer.state`; :class:`PolicyFormatError`."""
    if not isinstance(doc, dict) or doc.get("format") != STATE_FORMAT:
        raise PolicyFormatError(f"{where}: not a gaitdata optimiser state (no \"format\": "
                                f"\"{STATE_FORMAT}\")")
    if doc.get("format_version") != STATE_VERSION:
        raise PolicyFormatError(
            f"{where}: optimiser state version {doc.get('format_version')!r}, this gaitdata reads "
            f"version {STATE_VERSION}"
        )
    by_class = {c.__name__: c for c in OPTIMIZERS.values()}
    cls = by_class.get(str(doc.get("optimizer")))
    if cls is None:
        raise PolicyFormatError(
            f"{where}: unknown optimiser {doc.get('optimizer')!r}; expected one of "
            f"{', '.join(sorted(by_class))}"
        )
    trials = doc.get("trials")
    config = doc.get("config")
    if not isinstance(trials, list) or not isinstance(config, dict):
        raise PolicyFormatError(f"{where}: \"config\" and \"trials\" missing; damaged state")
    try:
        opt = cls.from_config(config)
        for k, t in enumerate(trials):
            try:
                opt.tell(t["x"], t["y"])
            except ConfigError as err:
                raise PolicyFormatError(f"{where}: trial {k}: {err}; damaged state") from err
    except (KeyError, TypeError, ValueError) as err:
        raise PolicyFormatError(f"{where}: cannot restore ({type(err).__name__}: {err}); "
                                "damaged state") from err
    return opt


def load_optimizer(path: str | Path) -> AskTellOptimizer:
    """Load a state file written by :meth:`AskTellOptimizer.save`; :class:`PolicyFormatError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as err:
        raise PolicyFormatError(f"{p}: no such optimiser state file") from err
    except (OSError, UnicodeDecodeError) as err:
        raise PolicyFormatError(f"{p}: cannot read the optimiser state ({err})") from err
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise PolicyFormatError(f"{p}: not valid JSON ({err}); damaged state file") from err
    return optimizer_from_state(doc, str(p))
