"""Trials: parameter -> outcome rows, one per trial (e.g. assistance λ -> J = EG − β·TE).

Bayesian optimisation and Gaussian-process fitting learn from trials: after each trial of a
session (a therapist's, or a simulated subject's) the parameters tried and the outcome measured.
On disk a trial file is a parquet table or a CSV with the columns::

    subject, trial, param.<name> …, outcome.<name> …     (the first outcome is the objective)

Parquet files also carry the units and provenance in their schema metadata.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
from numpy.typing import NDArray

from gaitdata.errors import DatasetFormatError
from gaitdata.util import atomic_write

__all__ = ["TrialSet"]

Array = NDArray[np.float64]
_META_KEY = b"gaitdata.trials"
_FORMAT_VERSION = 1


@dataclass
class TrialSet:
    """``params`` (n, d) and ``outcomes`` (n, k) float64 with names and units; ``outcome`` is the
    first outcome column (the objective); ``subject`` and ``trial`` (n,) int64."""

    params: Array
    outcomes: Array
    param_names: list[str]
    outcome_names: list[str]
    param_units: list[str | None] = field(default_factory=list)
    outcome_units: list[str | None] = field(default_factory=list)
    subject: NDArray[np.int64] = field(default_factory=lambda: np.array([], dtype=np.int64))
    trial: NDArray[np.int64] = field(default_factory=lambda: np.array([], dtype=np.int64))
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.params = np.asarray(self.params, dtype=np.float64)
        if self.params.ndim == 1:
            self.params = self.params[:, None]
        self.outcomes = np.asarray(self.outcomes, dtype=np.float64)
        if self.outcomes.ndim == 1:
            self.outcomes = self.outcomes[:, None]
        n = self.params.shape[0]
        problems = []
        if self.outcomes.shape[0] != n:
            problems.append(f"trials: {n} parameter rows but {self.outcomes.shape[0]} outcomes")
        if len(self.param_names) != self.params.shape[1] or not self.param_names:
            problems.append(
                f"trials: {len(self.param_names)} parameter names for "
                f"{self.params.shape[1]} columns"
            )
        if len(self.outcome_names) != self.outcomes.shape[1] or not self.outcome_names:
            problems.append(
                f"trials: {len(self.outcome_names)} outcome names for "
                f"{self.outcomes.shape[1]} columns"
            )
        self.param_units = list(self.param_units) or [None] * len(self.param_names)
        self.outcome_units = list(self.outcome_units) or [None] * len(self.outcome_names)
        for name in ("subject", "trial"):
            try:
                arr = np.asarray(getattr(self, name), dtype=np.int64).reshape(-1)
            except (TypeError, ValueError):
                given = np.asarray(getattr(self, name), dtype=object).reshape(-1)
                problems.append(
                    f"trials: {name} must be whole numbers (one id per row), got "
                    f"{', '.join(repr(v) for v in given[:3])}{', …' if given.size > 3 else ''}; "
                    f"number the {name}s 0, 1, 2, …"
                )
                arr = np.zeros(n, dtype=np.int64)
            if arr.size == 0:
                arr = np.zeros(n, dtype=np.int64) if name == "subject" else np.arange(n)
            if arr.shape != (n,):
                problems.append(f"trials: {name} has {arr.size} values for {n} rows")
            setattr(self, name, arr)
        if problems:
            raise DatasetFormatError(problems)

    def __len__(self) -> int:
        return int(self.params.shape[0])

    @property
    def outcome(self) -> Array:
        """The objective (n,): the first outcome column."""
        out: Array = self.outcomes[:, 0]
        return out

    def select(self, subject: int) -> TrialSet:
        m = self.subject == subject
        return TrialSet(
            self.params[m],
            self.outcomes[m],
            list(self.param_names),
            list(self.outcome_names),
            list(self.param_units),
            list(self.outcome_units),
            self.subject[m],
            self.trial[m],
            dict(self.provenance),
        )

    # ------------------------------------------------------------------ I/O
    def _table(self) -> pa.Table:
        cols: dict[str, Any] = {"subject": self.subject, "trial": self.trial}
        for j, n in enumerate(self.param_names):
            cols[f"param.{n}"] = self.params[:, j]
        for j, n in enumerate(self.outcome_names):
            cols[f"outcome.{n}"] = self.outcomes[:, j]
        return pa.table(cols)

    def save(self, path: str | Path) -> Path:
        """Write a ``.parquet`` (with units and provenance) or ``.csv`` file, atomically."""
        p = Path(path)
        table = self._table()
        if p.suffix.lower() == ".csv":
            return atomic_write(p, lambda tmp: pacsv.write_csv(table, tmp), suffix=".csv")
        meta = {
            "format_version": _FORMAT_VERSION,
            "param_units": self.param_units,
            "outcome_units": self.outcome_units,
            "provenance": self.provenance,
        }
        table = table.replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})
        return atomic_write(p, lambda tmp: pq.write_table(table, tmp))

    @classmethod
    def load(cls, path: str | Path) -> TrialSet:
        """Read a trial file (parquet or CSV, columns as in the module docstring)."""
        p = Path(path)
        try:
            table = pacsv.read_csv(p) if p.suffix.lower() == ".csv" else pq.read_table(p)
        except (OSError, pa.ArrowException) as err:
            raise DatasetFormatError(f"{p}: not a readable trial file ({err})") from err
        names = table.column_names
        pn = [c[len("param.") :] for c in names if c.startswith("param.")]
        on = [c[len("outcome.") :] for c in names if c.startswith("outcome.")]
        if not pn or not on:
            raise DatasetFormatError(
                f"{p}: a trial file needs param.<name> and outcome.<name> columns (and optionally "
                f"subject, trial); it has {', '.join(names)}"
            )
        meta: dict[str, Any] = {}
        raw = (table.schema.metadata or {}).get(_META_KEY)
        if raw is not None:
            meta = json.loads(raw)

        def col(name: str) -> Array:
            try:
                return np.asarray(table.column(name).to_numpy(), dtype=np.float64)
            except (ValueError, TypeError) as err:
                raise DatasetFormatError(
                    f"{p}: column {name} must hold numbers, it holds "
                    f"{table.schema.field(name).type} ({err}); fix the value or leave it empty"
                ) from err

        return cls(
            params=np.column_stack([col(f"param.{n}") for n in pn]),
            outcomes=np.column_stack([col(f"outcome.{n}") for n in on]),
            param_names=pn,
            outcome_names=on,
            param_units=meta.get("param_units") or [],
            outcome_units=meta.get("outcome_units") or [],
            subject=table.column("subject").to_numpy() if "subject" in names else np.array([]),
            trial=table.column("trial").to_numpy() if "trial" in names else np.array([]),
            provenance=meta.get("provenance") or {"file": str(p)},
        )

    @classmethod
    def from_rows(
        cls, rows: Sequence[dict[str, float]], params: Sequence[str], outcomes: Sequence[str]
    ) -> TrialSet:
        """From dicts naming every parameter and outcome (e.g. a live session's state)."""
        return cls(
            params=np.array([[r[k] for k in params] for r in rows], dtype=np.float64).reshape(
                len(rows), len(params)
            ),
            outcomes=np.array([[r[k] for k in outcomes] for r in rows], dtype=np.float64).reshape(
                len(rows), len(outcomes)
            ),
            param_names=list(params),
            outcome_names=list(outcomes),
        )
