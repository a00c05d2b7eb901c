"""The learner contract shared by every estimator in :mod:`learners`.

A learner (scikit-learn style):

- takes its configuration as keyword-only ``__init__`` arguments, validated declaratively against
  :attr:`Learner.params` (every problem reported at once, uniform messages
  ``"QuadraticPolicyIteration: gamma must be in (0, 1), got 1.5"`` -> :class:`ConfigError`);
- ``fit(data) -> self``; fitted state in trailing-underscore attributes;
- ``predict(x)`` (and ``act(x)``, the same) — :class:`NotFittedError` before ``fit``;
- ``save(dir)`` / :func:`load` — a policy artifact (:mod:`learners.artifact`) that restores
  identical predictions; never pickle;
- deterministic: the same data and configuration (and ``seed``, for learners that have one) give
  the same result;
- declares the kind of data it fits in :attr:`Learner.data_kind` — ``"tuples"``
  (:class:`gaitdata.tuples.TupleSet`: x, u, cost, x', phase), ``"frames"``
  (:class:`gaitdata.frames.Frames`: X, Y selected from a dataset's features) or ``"trials"``
  (:class:`gaitdata.trials.TrialSet`: parameter -> outcome rows) — and ``gait fit NAME DATA`` loads
  DATA accordingly.

Subclasses implement ``fit``, ``predict``, ``_fitted_state()`` (JSON-able metadata plus named
arrays) and ``_restore(...)``, and a classmethod ``example_data(seed)`` (small data to fit, for
:func:`learners.check_learner`). A learner is known to :func:`load` and ``gait fit`` through the
registry (:mod:`gaitdata.registry`, kind ``learners``): an entry point of group
``gaitdata.learners`` (``name = "pkg.mod:Class"``, the built-ins in the project's pyproject.toml),
or :func:`register` at run time.
"""

from __future__ import annotations

import abc
import hashlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import NDArray

from gaitdata import registry
from gaitdata.errors import ConfigError, DatasetFormatError, NotFittedError, PolicyFormatError
from gaitdata.frames import Frames
from gaitdata.options import refuse, unknown_keys
from gaitdata.trials import TrialSet
from gaitdata.tuples import TupleSet
from gaitdata.util import VERSION, to_jsonable

__all__ = [
    "DATA_KINDS",
    "REGISTRY",
    "ExampleData",
    "Invalid",
    "Learner",
    "Param",
    "as_frames",
    "as_trials",
    "as_tuples",
    "boolean",
    "bounds_param",
    "check_keys",
    "cli_learner",
    "cli_learners",
    "data_hash",
    "integer",
    "interval",
    "learner_by_artifact_name",
    "learner_classes",
    "load",
    "one_of",
    "register",
    "unregister",
    "weight_param",
]

DATA_KINDS: dict[str, str] = {
    "tuples": "transition tuples (x, u, cost, x', phase): a parquet file from `gait tuples`",
    "frames": "frames (X, Y) selected from a dataset's features: a LeRobot dataset directory",
    "trials": "trials (parameters -> outcome): a .parquet or .csv trial file",
}
"""The data kinds a learner can fit, with what ``gait fit`` expects as DATA for each."""


class Invalid(Exception):
    """Raised by a parameter check with the *expected* description."""


@dataclass(frozen=True)
class Param:
    """A parameter check: ``check(value) -> normalised value`` raising :class:`Invalid`."""

    check: Callable[[Any], Any]
    doc: str = ""


def interval(
    lo: float, hi: float, *, lo_closed: bool = False, hi_closed: bool = False, doc: str = ""
) -> Param:
    """A real number in the interval; message ``in (0, 1)`` / ``in [0, inf)`` …"""
    text = f"in {'[' if lo_closed else '('}{lo:g}, {hi:g}{']' if hi_closed else ')'}"

    def check(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
            raise Invalid(f"a number {text}")
        f = float(v)
        ok = (f >= lo if lo_closed else f > lo) and (f <= hi if hi_closed else f < hi)
        if not ok or math.isnan(f):
            raise Invalid(text)
        return f

    return Param(check, doc)


def integer(lo: int, hi: int | None = None, *, doc: str = "") -> Param:
    """An integer in ``[lo, hi]`` (``hi=None``: unbounded)."""
    text = f"an integer in [{lo}, {hi if hi is not None else 'inf'}{']' if hi is not None else ')'}"

    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            raise Invalid(text)
        if v < lo or (hi is not None and v > hi):
            raise Invalid(text)
        return int(v)

    return Param(check, doc)


def one_of(*choices: str, doc: str = "") -> Param:
    """One of the given strings."""
    text = "one of " + ", ".join(repr(c) for c in choices)

    def check(v: Any) -> str:
        if v not in choices:
            raise Invalid(text)
        return str(v)

    return Param(check, doc)


def boolean(doc: str = "") -> Param:
    """``True`` or ``False``."""

    def check(v: Any) -> bool:
        if not isinstance(v, bool | np.bool_):
            raise Invalid("True or False")
        return bool(v)

    return Param(check, doc)


def weight_param(*, optional: bool, doc: str = "") -> Param:
    """A weight matrix: positive vector (diagonal) or symmetric positive-definite matrix."""
    text = "a positive vector (the diagonal) or a symmetric positive-definite matrix"

    def check(v: Any) -> NDArray[np.float64] | None:
        if v is None and optional:
            return None
        try:
            a = np.array(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise Invalid(text) from None
        if a.ndim == 1 and a.size and np.all(np.isfinite(a)) and np.all(a > 0):
            return a
        if (
            a.ndim == 2
            and a.shape[0] == a.shape[1]
            and a.size
            and np.all(np.isfinite(a))
            and np.allclose(a, a.T, rtol=1e-12, atol=0.0)
            and np.linalg.eigvalsh(a)[0] > 0
        ):
            return 0.5 * (a + a.T)
        raise Invalid(text + (" (or None for the identity)" if optional else ""))

    return Param(check, doc)


def bounds_param(doc: str = "") -> Param:
    """``None`` or an (m, 2) array of (low, high) per action; ``None`` entries mean unbounded."""
    text = "None or an array of shape (m, 2) of (low, high) pairs with low <= high"

    def check(v: Any) -> NDArray[np.float64] | None:
        if v is None:
            return None
        try:
            rows = [list(r) for r in v]
            a = np.array(
                [
                    [-np.inf if r[0] is None else r[0], np.inf if r[1] is None else r[1]]
                    for r in rows
                    if len(r) == 2
                ],
                dtype=np.float64,
            )
        except (TypeError, ValueError, IndexError):
            raise Invalid(text) from None
        if a.ndim != 2 or a.shape[0] != len(rows) or a.shape[0] == 0 or a.shape[1] != 2:
            raise Invalid(text)
        low_inf = np.isinf(a[:, 0]) & (a[:, 0] > 0)
        if np.any(np.isnan(a)) or np.any(a[:, 0] > a[:, 1]) or np.any(low_inf):
            raise Invalid(text)
        return a

    return Param(check, doc)


def _show(v: Any) -> str:
    if isinstance(v, np.ndarray):
        return np.array2string(v, separator=", ", threshold=20)
    text = repr(v)
    return text if len(text) <= 120 else text[:117] + "..."


# ------------------------------------------------------------------------------- registry

L = TypeVar("L", bound="Learner")
KIND = "learners"
"""The registry kind (:mod:`gaitdata.registry`) of learners: entry name = the ``gait fit`` name."""


class _ByArtifactName(dict[str, "type[Learner]"]):
    """Run-time registrations by class name; a missing name is looked up in the registry's
    ``learners`` entries (so ``REGISTRY[name]`` finds every learner an artifact can name)."""

    def __missing__(self, key: str) -> type[Learner]:
        cls = _declared_by_artifact_name(key)
        if cls is None:
            raise KeyError(key)
        return cls

    def get(self, key: str, default: Any = None) -> Any:
        try:
            return self[key]
        except KeyError:
            return default


REGISTRY: dict[str, type[Learner]] = _ByArtifactName()
"""Learner classes by their artifact name (the class name): the ones registered at run time
(:func:`register`) are stored here; any other name is looked up among the registry's
``learners`` entries (declared by any installed distribution)."""


def _target_of(cls: type[Any]) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def register(cls: type[L]) -> type[L]:
    """Class decorator: make ``cls`` loadable by :func:`load` and, when no declared entry point
    names it already, known to ``gait fit`` under its ``cli_name`` (its class name when that is
    taken by another learner, or when it has none)."""
    REGISTRY[cls.__name__] = cls
    found = registry.entries(KIND)
    if _target_of(cls) in {e.target for e in found.values() if e.distribution is not None}:
        return cls  # declared as an entry point already
    name = cls.cli_name or cls.__name__
    taken = found.get(name)
    if taken is not None and not (taken.distribution is None and taken.load() is cls):
        name = cls.__name__  # a subclass inheriting a taken cli_name does not shadow it
    registry.register(KIND, name, obj=cls, replace=True)
    return cls


def unregister(cls: type[Learner]) -> None:
    """Forget a registered learner (tests that register a toy one clean up with this)."""
    REGISTRY.pop(cls.__name__, None)
    for name, entry in registry.entries(KIND).items():
        if entry.distribution is None and entry.load() is cls:
            registry.unregister(KIND, name)


def _learner_class(entry: registry.Entry) -> type[Learner]:
    obj = entry.load()
    if not (isinstance(obj, type) and issubclass(obj, Learner)):
        where = f"{entry.target}, from {entry.distribution}" if entry.distribution else entry.target
        raise ConfigError(
            f"learner {entry.name!r} ({where}): the entry point must name a learners.Learner "
            f"subclass, not {type(obj).__name__}"
        )
    return obj


def learner_classes() -> dict[str, type[Learner]]:
    """Every learner of the registry (declared by any installed distribution, or registered) by
    entry name, loaded: what the contract suite runs :func:`learners.check_learner` over."""
    return {name: _learner_class(e) for name, e in registry.entries(KIND).items()}


def cli_learners() -> dict[str, type[Learner]]:
    """Every learner ``gait fit`` knows, by its command-line name (the entry name); learners with
    ``cli_name = None`` (wrappers such as :class:`~learners.phased.PhasedPolicy`) are left out."""
    return {n: c for n, c in learner_classes().items() if c.cli_name}


def cli_learner(name: str) -> type[Learner]:
    """The learner class ``gait fit NAME`` uses; :class:`ConfigError` listing the known names."""
    entry = registry.entries(KIND).get(name)
    cls = _learner_class(entry) if entry is not None else None
    if cls is None or not cls.cli_name:
        raise ConfigError(
            f"gait fit: unknown learner {name!r}: expected one of "
            f"{', '.join(sorted(cli_learners()))} (`gait fit --list`)"
        )
    return cls


def learner_by_artifact_name(name: str) -> type[Learner] | None:
    """The class an artifact's ``"learner"`` names (its class name), or ``None``: run-time
    registrations first, then the entry whose target names that class (only it is imported),
    then every entry."""
    if dict.__contains__(REGISTRY, name):
        return dict.__getitem__(REGISTRY, name)
    return _declared_by_artifact_name(name)


def _declared_by_artifact_name(name: str) -> type[Learner] | None:
    found = registry.entries(KIND)
    for entry in found.values():
        if entry.target.rpartition(":")[2].rpartition(".")[2] == name:
            cls = _learner_class(entry)
            if cls.__name__ == name:
                return cls
    for entry in found.values():
        try:
            cls = _learner_class(entry)
        except ConfigError:
            continue
        if cls.__name__ == name:
            return cls
    return None


# ------------------------------------------------------------------------------- data helpers


def as_tuples(data: Any, who: str) -> TupleSet:
    """``data`` as a :class:`TupleSet`: a TupleSet, or a tuple ``(x, u, x_next)`` of arrays.

    Arrays get generic names ``x0…``, ``u0…``. Raises :class:`DatasetFormatError` when the shapes
    do not match or values are not finite.
    """
    if isinstance(data, TupleSet):
        ts = data
    elif isinstance(data, tuple | list) and len(data) == 3:
        x, u, xn = (np.asarray(a, dtype=np.float64) for a in data)
        x, u, xn = (a.reshape(-1, 1) if a.ndim == 1 else a for a in (x, u, xn))
        if x.ndim != 2 or u.ndim != 2:
            raise DatasetFormatError(f"{who}: x and u must be 2-D arrays (n, dx), (n, du)")
        ts = TupleSet(
            x=x,
            u=u,
            x_next=xn,
            state_names=[f"x{j}" for j in range(x.shape[1])],
            action_names=[f"u{j}" for j in range(u.shape[1])],
        )
    else:
        raise DatasetFormatError(
            f"{who}: fit expects a TupleSet or a tuple (x, u, x_next) of arrays, "
            f"got {type(data).__name__}"
        )
    if len(ts) == 0:
        raise DatasetFormatError(f"{who}: no tuples to fit")
    blocks = (("x", ts.x), ("u", ts.u), ("x_next", ts.x_next))
    bad = [n for n, a in blocks if not np.all(np.isfinite(a))]
    if bad:
        raise DatasetFormatError(
            f"{who}: non-finite values in {', '.join(bad)}; drop those tuples before fitting"
        )
    return ts


def as_frames(data: Any, who: str) -> Frames:
    """``data`` as :class:`~gaitdata.frames.Frames`: Frames, or a tuple ``(X, Y)`` of arrays
    (generic names ``x0…``, ``y0…``). Raises :class:`DatasetFormatError` for empty data."""
    if isinstance(data, Frames):
        fr = data
    elif isinstance(data, tuple | list) and len(data) == 2:
        x, y = (np.asarray(a, dtype=np.float64) for a in data)
        x = x.reshape(-1, 1) if x.ndim == 1 else x
        y = y.reshape(-1, 1) if y.ndim == 1 else y
        fr = Frames(
            X=x,
            Y=y,
            x_names=[f"x{j}" for j in range(x.shape[1])],
            y_names=[f"y{j}" for j in range(y.shape[1])],
        )
    else:
        raise DatasetFormatError(
            f"{who}: fit expects frames (gaitdata.frames.Frames or a tuple (X, Y) of arrays), "
            f"got {type(data).__name__}"
        )
    if len(fr) == 0:
        raise DatasetFormatError(f"{who}: no frames to fit")
    return fr


def as_trials(data: Any, who: str) -> TrialSet:
    """``data`` as a :class:`~gaitdata.trials.TrialSet`: a TrialSet, or a tuple ``(params, y)``."""
    if isinstance(data, TrialSet):
        tr = data
    elif isinstance(data, tuple | list) and len(data) == 2:
        x = np.asarray(data[0], dtype=np.float64)
        x = x.reshape(-1, 1) if x.ndim == 1 else x
        tr = TrialSet(
            params=x,
            outcomes=np.asarray(data[1], dtype=np.float64),
            param_names=[f"x{j}" for j in range(x.shape[1])],
            outcome_names=["y"],
        )
    else:
        raise DatasetFormatError(
            f"{who}: fit expects trials (gaitdata.trials.TrialSet or a tuple (params, outcome)), "
            f"got {type(data).__name__}"
        )
    if len(tr) == 0:
        raise DatasetFormatError(f"{who}: no trials to fit")
    return tr


def data_hash(ts: TupleSet) -> str:
    """``"sha256:…"`` of the tuples as stored (arrays, names, phases, scales)."""
    h = hashlib.sha256()
    for a in (ts.x, ts.u, ts.x_next, ts.cost):
        h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    for s in (ts.x_scale, ts.u_scale):
        h.update(b"-" if s is None else np.ascontiguousarray(s, dtype="<f8").tobytes())
    for table in (ts.phase_x_scale, ts.phase_u_scale):
        for k, v in sorted((table or {}).items()):
            h.update(k.encode() + np.ascontiguousarray(v, dtype="<f8").tobytes())
    h.update("\x1f".join(ts.state_names).encode() + b"\x1e" + "\x1f".join(ts.action_names).encode())
    h.update("\x1f".join(ts.phase.tolist()).encode())
    return "sha256:" + h.hexdigest()


# ------------------------------------------------------------------------------- the contract


@dataclass(frozen=True)
class ExampleData:
    """A learner's own small test case (:meth:`Learner.example_data`): ``data`` to fit, ``states``
    (n, dx) to predict on, and the keyword ``params`` of a small, fast configuration."""

    data: Any
    states: NDArray[np.float64]
    params: Mapping[str, Any] = field(default_factory=dict)


class Learner(abc.ABC):
    """Base class of every learner; see the module docstring for the contract."""

    params: ClassVar[dict[str, Param]] = {}
    """Declarative parameter checks, in ``__init__`` order."""

    cli_name: ClassVar[str | None] = None
    """Name under ``gait fit`` (``None``: not a command-line learner)."""

    data_kind: ClassVar[str] = "tuples"
    """What :meth:`fit` takes: one of :data:`DATA_KINDS`."""

    description: ClassVar[str] = ""
    """One line for ``gait fit --list``."""

    paper: ClassVar[str | None] = None
    """The file in ``papers/`` the method comes from."""

    phase_wise: ClassVar[bool] = False
    """Fitted once per FSM phase (by :class:`~learners.phased.PhasedPolicy`) when tuples carry
    phases (``gait fit``)."""

    _fitted_attrs: ClassVar[tuple[str, ...]] = ()
    """Attributes that exist exactly when the learner is fitted."""

    def _set_params(self, **values: Any) -> None:
        problems = []
        for name, spec in self.params.items():
            try:
                setattr(self, name, spec.check(values[name]))
            except Invalid as err:
                problems.append(
                    f"{type(self).__name__}: {name} must be {err}, got {_show(values[name])}"
                )
        if problems:
            raise ConfigError(problems)

    def get_params(self) -> dict[str, Any]:
        """The configuration as given to ``__init__`` (validated)."""
        return {name: getattr(self, name) for name in self.params}

    def clone(self: L, **overrides: Any) -> L:
        """A new, unfitted learner with the same configuration except ``overrides``."""
        cfg = self.get_params()
        unknown = sorted(set(overrides) - set(cfg))
        if unknown:
            raise ConfigError(
                [
                    f"{type(self).__name__}: unknown parameter {k!r}; expected one of "
                    f"{', '.join(self.params)}"
                    for k in unknown
                ]
            )
        cfg.update(overrides)
        return type(self)(**cfg)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={_show(v)}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    # -- fitting and prediction
    @abc.abstractmethod
    def fit(self: L, data: Any) -> L:
        """Fit from ``data``; returns ``self``."""

    @abc.abstractmethod
    def predict(self, x: Any) -> NDArray[np.float64]:
        """Action(s) for state(s) ``x``."""

    def act(self, x: Any) -> NDArray[np.float64]:
        """Same as :meth:`predict` (the name a controller calls)."""
        return self.predict(x)

    @property
    def is_fitted(self) -> bool:
        """Whether :meth:`fit` (or :func:`load`) has set the fitted state."""
        return bool(self._fitted_attrs) and all(a in self.__dict__ for a in self._fitted_attrs)

    def _check_fitted(self, what: str) -> None:
        if not self.is_fitted:
            raise NotFittedError(
                f"{type(self).__name__}: cannot {what} before fit; "
                "call fit(data) or learners.load(dir)"
            )

    # -- reports (used by `gait fit`)
    def summary(self) -> dict[str, Any]:
        """JSON-able summary of the fit (``gait fit --json``)."""
        return {"learner": type(self).__name__}

    def report_lines(self, tag: str = "") -> list[str]:
        """Human-readable lines describing the fit (``gait fit``); ``tag`` prefixes them (the
        phase, when a wrapper fits one learner per phase)."""
        return [f"{tag}: {self!r}" if tag else repr(self)]

    @classmethod
    def from_cli_config(cls: type[L], config: Mapping[str, Any], data: Any) -> Learner:
        """The learner ``gait fit`` builds from a TOML config for ``data`` (``cls(**config)``)."""
        return cls(**dict(config))

    @classmethod
    def example_data(cls, seed: int = 0) -> ExampleData:
        """Small data this learner fits in well under a second, states to predict on and a small
        configuration: what :func:`learners.check_learner` runs the contract on. Every
        registered learner provides one."""
        raise NotImplementedError(
            f"{cls.__name__}: no example_data(seed) classmethod; check_learner needs one"
        )

    def history(self) -> NDArray[np.float64] | None:
        """The fit's convergence history (one value per iteration) for plots, or ``None``."""
        return None

    def plots(self) -> dict[str, Callable[[Path], None]]:
        """Plot files written beside the artifact: name -> writer(path)."""
        return {}

    # -- persistence
    @abc.abstractmethod
    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """``(document fields, arrays)``; the document must hold ``features``, ``units``,
        ``normaliser``, ``data_hash`` and ``evaluation``."""

    @classmethod
    @abc.abstractmethod
    def _restore(
        cls: type[L],
        config: dict[str, Any],
        doc: Mapping[str, Any],
        arrays: Mapping[str, NDArray[Any]],
    ) -> L:
        """Rebuild a fitted learner from :meth:`_fitted_state`'s output."""

    def config_json(self) -> dict[str, Any]:
        """The configuration as JSON values (arrays as lists)."""
        out: dict[str, Any] = to_jsonable(self.get_params())
        return out

    def save(self, path: str | Path, *, plots: bool = False) -> Path:
        """Write the fitted learner as a policy artifact directory at ``path`` (atomically).

        With ``plots=True`` the learner's plots (:meth:`plots`) are written beside ``policy.json``.
        """
        from learners.artifact import FORMAT, FORMAT_VERSION, write_artifact

        self._check_fitted("save")
        fields, arrays = self._fitted_state()
        doc: dict[str, Any] = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "learner": type(self).__name__,
            "toolkit_version": VERSION,
            "config": self.config_json(),
        }
        doc.update(fields)
        return write_artifact(path, doc, arrays, self.plots() if plots else None)


def load(path: str | Path) -> Learner:
    """Load an artifact written by :meth:`Learner.save`; :class:`PolicyFormatError` otherwise.

    An export folder (``export.json``, written by ``gait export``) loads as the exported code
    (the C built and called through ctypes, or the ONNX graph): the registry hook
    ``export.load`` (:func:`learners.export.load_export`).
    """
    from learners.artifact import POLICY_FILE, read_artifact

    exported = _load_export(Path(path))
    if exported is not None:
        return exported
    doc, arrays = read_artifact(path)
    name = doc.get("learner")
    cls = learner_by_artifact_name(str(name))
    if cls is None:
        known = sorted({c.__name__ for c in REGISTRY.values()} | _artifact_names())
        raise PolicyFormatError(
            f"{Path(path) / POLICY_FILE}: unknown learner {name!r}; this gaitdata knows "
            f"{', '.join(known)}"
        )
    config = doc.get("config")
    if not isinstance(config, dict):
        raise PolicyFormatError(f'{Path(path) / POLICY_FILE}: no "config" object; damaged artifact')
    try:
        return cls._restore(config, doc, arrays)
    except (KeyError, TypeError, ValueError, ConfigError) as err:
        raise PolicyFormatError(
            f"{Path(path) / POLICY_FILE}: cannot restore {name} ({type(err).__name__}: {err}); "
            "damaged artifact"
        ) from err


def _load_export(path: Path) -> Learner | None:
    """The export folder at ``path`` as a policy, or ``None`` when ``path`` is not one."""
    if not (path / "export.json").is_file():
        return None
    loader = registry.hook("export", "load")
    if loader is None:
        raise PolicyFormatError(
            f"{path}: an export folder (export.json), but no export loader is installed "
            "(registry hook export.load); install gaitdata with its learners"
        )
    obj = loader(path)
    if not isinstance(obj, Learner):
        raise PolicyFormatError(f"{path}: the export loader returned a {type(obj).__name__}, "
                                "not a policy")
    return obj


def _artifact_names() -> set[str]:
    out = set()
    for entry in registry.entries(KIND).values():
        try:
            out.add(_learner_class(entry).__name__)
        except ConfigError:
            continue
    return out


def check_keys(who: str, given: Sequence[str], allowed: Sequence[str]) -> None:
    """:class:`ConfigError` listing every key of ``given`` not in ``allowed``."""
    refuse(unknown_keys(who, given, allowed, noun="config key", expected="expected one of",
                        order=False))
