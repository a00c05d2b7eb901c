"""Per-cycle transition tuples (x, u, x') for the offline learners.

A :class:`TupleSet` is what :func:`extract` builds from a dataset's gait cycles (windows of
consecutive cycles under one constant action; papers/offline-policy-iteration-knee-prosthesis.txt,
Sec. III-C: states averaged over 7 cycles under the same action) and what every tuple learner fits.

On disk, one parquet file::

    x.<state name>…, u.<action name>…, x_next.<state name>…   float64 columns
    phase (string), episode (int64), cycle_start (int64), cycle_end (int64)
    schema metadata b"gaitdata.tuples": JSON {state_names, action_names, x_scale, u_scale,
                                              provenance, format_version}

Normalisation (optional) divides each dimension by a positive scale so that values lie in
[-1, 1]; the scales are stored with the tuples and the arrays held here are always the
*normalised* ones when ``x_scale`` / ``u_scale`` are set (``denormalize`` undoes it).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from gaitdata.errors import DatasetFormatError

__all__ = ["TupleSet"]

_META_KEY = b"gaitdata.tuples"
_FORMAT_VERSION = 1


@dataclass
class TupleSet:
    """Transition tuples: ``x`` (n, dx), ``u`` (n, du), ``x_next`` (n, dx), all float64.

    ``phase`` (n,) labels each tuple's FSM phase (or ``""`` when there is one controller);
    ``episode``, ``cycle_start``, ``cycle_end`` (n,) say which cycles of which episode formed it.
    ``x_scale`` (dx,) / ``u_scale`` (du,): the normaliser, or ``None`` when not normalised.
    """

    x: NDArray[np.float64]
    u: NDArray[np.float64]
    x_next: NDArray[np.float64]
    state_names: list[str]
    action_names: list[str]
    phase: NDArray[np.str_] = field(default_factory=lambda: np.array([], dtype=str))
    episode: NDArray[np.int64] = field(default_factory=lambda: np.array([], dtype=np.int64))
    cycle_start: NDArray[np.int64] = field(default_factory=lambda: np.array([], dtype=np.int64))
    cycle_end: NDArray[np.int64] = field(default_factory=lambda: np.array([], dtype=np.int64))
    x_scale: NDArray[np.float64] | None = None
    u_scale: NDArray[np.float64] | None = None
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.x = np.atleast_2d(np.asarray(self.x, dtype=np.float64))
        self.u = np.atleast_2d(np.asarray(self.u, dtype=np.float64))
        self.x_next = np.atleast_2d(np.asarray(self.x_next, dtype=np.float64))
        n = self.x.shape[0]
        problems = []
        if self.u.shape[0] != n or self.x_next.shape != self.x.shape:
            problems.append(
                f"tuples: x {self.x.shape}, u {self.u.shape}, x_next {self.x_next.shape} "
                "do not match; expected x and x_next of shape (n, dx) and u of shape (n, du)"
            )
        if len(self.state_names) != self.x.shape[1]:
            problems.append(f"tuples: {len(self.state_names)} state names for {self.x.shape[1]} states")
        if len(self.action_names) != self.u.shape[1]:
            problems.append(f"tuples: {len(self.action_names)} action names for {self.u.shape[1]} actions")
        if problems:
            raise DatasetFormatError(problems)
        if self.phase.size == 0:
            self.phase = np.full(n, "", dtype=object).astype(str)
        self.phase = np.asarray(self.phase).astype(str)
        for name in ("episode", "cycle_start", "cycle_end"):
            arr = np.asarray(getattr(self, name), dtype=np.int64)
            setattr(self, name, arr if arr.size else np.full(n, -1, dtype=np.int64))

    def __len__(self) -> int:
        return int(self.x.shape[0])

    @property
    def phases(self) -> list[str]:
        """Distinct phase labels in order of first appearance."""
        return list(dict.fromkeys(self.phase.tolist()))

    def select(self, phase: str) -> TupleSet:
        """The tuples of one phase (same names and scales)."""
        m = self.phase == phase
        return TupleSet(
            x=self.x[m], u=self.u[m], x_next=self.x_next[m],
            state_names=list(self.state_names), action_names=list(self.action_names),
            phase=self.phase[m], episode=self.episode[m],
            cycle_start=self.cycle_start[m], cycle_end=self.cycle_end[m],
            x_scale=self.x_scale, u_scale=self.u_scale, provenance=dict(self.provenance),
        )

    def denormalize(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(x, u, x_next) in physical units (multiplied back by the scales when normalised)."""
        xs = self.x_scale if self.x_scale is not None else np.ones(self.x.shape[1])
        us = self.u_scale if self.u_scale is not None else np.ones(self.u.shape[1])
        return self.x * xs, self.u * us, self.x_next * xs

    # ------------------------------------------------------------------ parquet I/O
    def save(self, path: str | Path) -> Path:
        """Write the tuples to one parquet file, atomically (temp file + rename)."""
        p = Path(path)
        cols: dict[str, Any] = {}
        for j, n in enumerate(self.state_names):
            cols[f"x.{n}"] = self.x[:, j]
        for j, n in enumerate(self.action_names):
            cols[f"u.{n}"] = self.u[:, j]
        for j, n in enumerate(self.state_names):
            cols[f"x_next.{n}"] = self.x_next[:, j]
        cols["phase"] = pa.array(self.phase.tolist(), type=pa.string())
        cols["episode"] = self.episode
        cols["cycle_start"] = self.cycle_start
        cols["cycle_end"] = self.cycle_end
        meta = {
            "format_version": _FORMAT_VERSION,
            "state_names": list(self.state_names),
            "action_names": list(self.action_names),
            "x_scale": None if self.x_scale is None else self.x_scale.tolist(),
            "u_scale": None if self.u_scale is None else self.u_scale.tolist(),
            "provenance": self.provenance,
        }
        table = pa.table(cols).replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        os.close(fd)
        try:
            pq.write_table(table, tmp)
            os.replace(tmp, p)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return p

    @classmethod
    def load(cls, path: str | Path) -> TupleSet:
        """Read a tuple file written by :meth:`save`; raises :class:`DatasetFormatError` otherwise."""
        p = Path(path)
        try:
            table = pq.read_table(p)
        except (OSError, pa.ArrowException) as err:
            raise DatasetFormatError(f"{p}: not a readable parquet tuple file ({err})") from err
        raw = (table.schema.metadata or {}).get(_META_KEY)
        if raw is None:
            raise DatasetFormatError(
                f"{p}: parquet file has no gaitdata tuple metadata; write it with TupleSet.save "
                "or `gait tuples`"
            )
        meta = json.loads(raw)
        if meta.get("format_version") != _FORMAT_VERSION:
            raise DatasetFormatError(
                f"{p}: tuple format version {meta.get('format_version')!r}, expected {_FORMAT_VERSION}"
            )
        sn, an = meta["state_names"], meta["action_names"]

        def block(prefix: str, names: list[str]) -> NDArray[np.float64]:
            if not names:
                return np.zeros((table.num_rows, 0))
            return np.column_stack(
                [table.column(f"{prefix}.{n}").to_numpy().astype(np.float64) for n in names]
            )

        return cls(
            x=block("x", sn), u=block("u", an), x_next=block("x_next", sn),
            state_names=sn, action_names=an,
            phase=np.asarray(table.column("phase").to_pylist(), dtype=str),
            episode=table.column("episode").to_numpy(),
            cycle_start=table.column("cycle_start").to_numpy(),
            cycle_end=table.column("cycle_end").to_numpy(),
            x_scale=None if meta["x_scale"] is None else np.asarray(meta["x_scale"], dtype=np.float64),
            u_scale=None if meta["u_scale"] is None else np.asarray(meta["u_scale"], dtype=np.float64),
            provenance=meta.get("provenance", {}),
        )
