"""The learner contract as a function: :func:`check_learner` (scikit-learn's ``check_estimator``
is the model). The contract suite runs it over every learner of the registry; another
distribution's learner is checked the same way.

The checks (each on the learner's own :meth:`~learners.base.Learner.example_data`):

- configuration keyword-only, validated (an unknown keyword refused), ``get_params`` = ``params``;
- ``predict`` / ``save`` before ``fit`` raise :class:`~gaitdata.errors.NotFittedError` and write
  nothing;
- ``fit(data)`` returns ``self``; the fitted state is in new trailing-underscore attributes;
- ``predict(x)`` of states (n, dx) is a finite float64 (n, k) array, of one state (k,) its first
  row, and ``act`` the same;
- ``save(dir)`` writes a policy artifact (policy.json with the documented keys, the class name as
  ``learner``, no pickle) that :func:`learners.load` restores to identical predictions, and saving
  again over it replaces it;
- the same data and configuration (and seed) give identical predictions.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gaitdata.errors import ConfigError, NotFittedError
from learners.base import ExampleData, Learner, load

__all__ = ["ARTIFACT_KEYS", "check_learner", "learner_checks"]

ARTIFACT_KEYS = (
    "learner",
    "format_version",
    "config",
    "features",
    "units",
    "normaliser",
    "data_hash",
    "toolkit_version",
    "evaluation",
    "weights",
)
"""Keys every policy.json holds."""


class _Case:
    def __init__(self, learner: Learner | type[Learner], seed: int) -> None:
        cls = learner if isinstance(learner, type) else type(learner)
        if not (isinstance(cls, type) and issubclass(cls, Learner)):
            raise TypeError(f"check_learner: expected a learners.Learner (class), got {learner!r}")
        self.cls = cls
        self.example: ExampleData = cls.example_data(seed)
        self.params = (
            dict(self.example.params) if isinstance(learner, type) else learner.get_params()
        )
        self.states = np.asarray(self.example.states, dtype=np.float64)

    def make(self) -> Learner:
        return self.cls(**self.params)

    def fitted(self) -> Learner:
        return self.make().fit(self.example.data)


def _fail(case: _Case, check: str, message: str) -> AssertionError:
    return AssertionError(f"check_learner({case.cls.__name__}): {check}: {message}")


def _keyword_only(case: _Case, _tmp: Path) -> None:
    try:
        case.cls(0.5)  # type: ignore[call-arg]
    except TypeError:
        pass
    else:
        raise _fail(case, "keyword_only", "a positional argument was accepted")
    try:
        case.cls(**case.params, no_such_parameter_=1)  # type: ignore[call-arg]
    except (TypeError, ConfigError):
        pass
    else:
        raise _fail(case, "keyword_only", "an unknown keyword argument was accepted")
    model = case.make()
    if list(model.get_params()) != list(case.cls.params):
        raise _fail(case, "get_params", f"keys {list(model.get_params())} != params "
                    f"{list(case.cls.params)}")
    if type(model.clone()) is not case.cls or model.clone().is_fitted:
        raise _fail(case, "clone", "clone() must give a new, unfitted learner of the same class")


def _not_fitted(case: _Case, tmp: Path) -> None:
    model = case.make()
    if model.is_fitted:
        raise _fail(case, "not_fitted", "is_fitted before fit")
    name = case.cls.__name__
    for what, call in (
        ("predict", lambda: model.predict(case.states)),
        ("save", lambda: model.save(tmp / "unfitted")),
    ):
        try:
            call()
        except NotFittedError as err:
            if f"{name}: cannot {what} before fit" not in str(err):
                raise _fail(case, "not_fitted", f"{what}: message {str(err)!r}") from err
        else:
            raise _fail(case, "not_fitted", f"{what} before fit raised no NotFittedError")
    if (tmp / "unfitted").exists():
        raise _fail(case, "not_fitted", "save before fit wrote a directory")


def _fit_and_predict(case: _Case, _tmp: Path) -> None:
    model = case.make()
    before = set(vars(model))
    if model.fit(case.example.data) is not model:
        raise _fail(case, "fit", "fit(data) must return self")
    if not model.is_fitted:
        raise _fail(case, "fit", "is_fitted is False after fit")
    new = {k for k in set(vars(model)) - before if not k.startswith("_")}
    if not new or not all(k.endswith("_") for k in new):
        raise _fail(case, "fitted_attributes", f"new public attributes {sorted(new)} must exist "
                    "and end with an underscore")
    x = case.states
    batch = model.predict(x)
    if not (isinstance(batch, np.ndarray) and batch.ndim == 2 and batch.shape[0] == x.shape[0]):
        raise _fail(case, "predict", f"predict of states {x.shape} must be (n, k), got "
                    f"{getattr(batch, 'shape', type(batch))}")
    if batch.dtype != np.float64 or not np.all(np.isfinite(batch)):
        raise _fail(case, "predict", f"predictions must be finite float64, got {batch.dtype}")
    single = model.predict(x[0])
    if single.shape != batch.shape[1:] or not np.array_equal(single, batch[0]):
        raise _fail(case, "predict", "predict of one state must be the batch's first row")
    if not np.array_equal(model.act(x), batch):
        raise _fail(case, "act", "act(x) must equal predict(x)")


def _save_load(case: _Case, tmp: Path) -> None:
    model = case.fitted()
    out = model.save(tmp / "policy")
    doc = json.loads((out / "policy.json").read_text(encoding="utf-8"))
    missing = [k for k in ARTIFACT_KEYS if k not in doc]
    if missing:
        raise _fail(case, "save", f"policy.json lacks {', '.join(missing)}")
    if doc["learner"] != case.cls.__name__:
        raise _fail(case, "save", f"policy.json learner {doc['learner']!r} is not the class name")
    if list(out.glob("*.pkl")) or list(out.glob("*.pickle")):
        raise _fail(case, "save", "an artifact must not hold pickles")
    back = load(out)
    if type(back) is not case.cls:
        raise _fail(case, "load", f"learners.load gave {type(back).__name__}")
    if not np.array_equal(back.predict(case.states), model.predict(case.states)):
        raise _fail(case, "round_trip", "predictions differ after save/load")
    if back.get_params().keys() != model.get_params().keys():
        raise _fail(case, "round_trip", "the configuration's keys differ after save/load")
    model.save(out)
    if not np.array_equal(load(out).predict(case.states), model.predict(case.states)):
        raise _fail(case, "save", "saving over an artifact did not replace it")


def _deterministic(case: _Case, _tmp: Path) -> None:
    a, b = case.fitted(), case.fitted()
    if not np.array_equal(a.predict(case.states), b.predict(case.states)):
        raise _fail(case, "deterministic", "two fits of the same data and seed predict "
                    "differently")


_CHECKS: dict[str, Callable[[_Case, Path], None]] = {
    "keyword_only": _keyword_only,
    "not_fitted": _not_fitted,
    "fit_and_predict": _fit_and_predict,
    "save_load": _save_load,
    "deterministic": _deterministic,
}


def learner_checks() -> list[str]:
    """The names of the checks :func:`check_learner` runs, in order."""
    return list(_CHECKS)


def check_learner(
    learner: Learner | type[Learner],
    *,
    seed: int = 0,
    checks: list[str] | None = None,
    tmp_dir: str | Path | None = None,
) -> list[str]:
    """Run the learner contract (module docstring) on ``learner`` — a class (its
    ``example_data(seed)`` configuration) or an unfitted instance (its configuration) — with its
    own ``example_data(seed)``; returns the names of the checks run.

    ``checks``: a subset of :func:`learner_checks`. Artifacts go to a temporary folder (inside
    ``tmp_dir`` when given) removed afterwards. Raises :class:`AssertionError` naming the learner
    and the check at the first violation.
    """
    case = _Case(learner, seed)
    names = learner_checks() if checks is None else list(checks)
    unknown = [n for n in names if n not in _CHECKS]
    if unknown:
        raise ConfigError(
            f"check_learner: unknown check(s) {', '.join(unknown)}; expected among "
            f"{', '.join(_CHECKS)}"
        )
    with tempfile.TemporaryDirectory(dir=tmp_dir) as tmp:
        for name in names:
            sub = Path(tmp) / name
            sub.mkdir()
            _CHECKS[name](case, sub)
    return names


