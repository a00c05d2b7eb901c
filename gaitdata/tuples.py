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
*normalised* ones when ``x_scale`` / ``u_scale`` are set (``denormalize`` undoes it). A per-phase
normaliser is held in ``phase_x_scale`` / ``phase_u_scale`` ({phase: (dx,)} / {phase: (du,)});
then each row is divided by its phase's scales and :meth:`TupleSet.select` returns that phase's
scales as ``x_scale`` / ``u_scale`` (files without these keys load as before).

:func:`extract` builds tuples from a dataset with a :class:`TuplesConfig` (TOML, see there).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.lerobot import dataset_sha256
from gaitdata.util import atomic_write

__all__ = [
    "TupleSet",
    "TuplesConfig",
    "action_windows",
    "as_config",
    "extract",
    "infer_problem",
    "normalize_tuples",
    "tuple_problems",
    "tuples_provenance",
]

_META_KEY = b"gaitdata.tuples"
_FORMAT_VERSION = 1


@dataclass
class TupleSet:
    """Transition tuples: ``x`` (n, dx), ``u`` (n, du), ``x_next`` (n, dx), all float64.

    ``phase`` (n,) labels each tuple's FSM phase (or ``""`` when there is one controller);
    ``episode``, ``cycle_start``, ``cycle_end`` (n,) say which cycles of which episode formed it.
    ``x_scale`` (dx,) / ``u_scale`` (du,): the normaliser, or ``None`` when not normalised.
    ``cost`` (n,): the stage cost of each tuple (e.g. eq. 5–7 of the ADHDP paper, recorded per
    stride); NaN where the extraction has no cost model (the knee's policy iteration weighs x and u
    itself, eq. 7). ``state_units`` / ``action_units``: the SI unit of each column, from the
    dataset's declared units (``None``: not declared).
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
    phase_x_scale: dict[str, NDArray[np.float64]] | None = None
    phase_u_scale: dict[str, NDArray[np.float64]] | None = None
    cost: NDArray[np.float64] = field(default_factory=lambda: np.array([], dtype=np.float64))
    state_units: list[str | None] | None = None
    action_units: list[str | None] | None = None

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
            problems.append(
                f"tuples: {len(self.state_names)} state names for {self.x.shape[1]} states"
            )
        if len(self.action_names) != self.u.shape[1]:
            problems.append(
                f"tuples: {len(self.action_names)} action names for {self.u.shape[1]} actions"
            )
        cost = np.asarray(self.cost, dtype=np.float64).reshape(-1)
        if cost.size == 0:
            cost = np.full(n, np.nan)
        if cost.shape != (n,):
            problems.append(f"tuples: cost has {cost.size} values for {n} tuples")
        self.cost = cost
        for attr, names in (("state_units", self.state_names), ("action_units", self.action_names)):
            units = getattr(self, attr)
            if units is not None and len(units) != len(names):
                problems.append(f"tuples: {len(units)} {attr} for {len(names)} names")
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
        xs, us = self.x_scale, self.u_scale
        if self.phase_x_scale is not None and phase in self.phase_x_scale:
            xs = self.phase_x_scale[phase]
        if self.phase_u_scale is not None and phase in self.phase_u_scale:
            us = self.phase_u_scale[phase]
        return TupleSet(
            x=self.x[m],
            u=self.u[m],
            x_next=self.x_next[m],
            state_names=list(self.state_names),
            action_names=list(self.action_names),
            phase=self.phase[m],
            episode=self.episode[m],
            cycle_start=self.cycle_start[m],
            cycle_end=self.cycle_end[m],
            x_scale=xs,
            u_scale=us,
            provenance=dict(self.provenance),
            cost=self.cost[m],
            state_units=self.state_units,
            action_units=self.action_units,
        )

    def _row_scales(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per-row scales (n, dx) and (n, du) (ones where not normalised)."""
        n = len(self)
        xs = np.ones((n, self.x.shape[1]))
        us = np.ones((n, self.u.shape[1]))
        if self.x_scale is not None:
            xs[:] = self.x_scale
        if self.u_scale is not None:
            us[:] = self.u_scale
        for table, out in ((self.phase_x_scale, xs), (self.phase_u_scale, us)):
            for ph, sc in (table or {}).items():
                out[self.phase == ph] = sc
        return xs, us

    def denormalize(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(x, u, x_next) in physical units (multiplied back by the scales when normalised)."""
        xs, us = self._row_scales()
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
        cols["cost"] = self.cost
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
            "state_units": self.state_units,
            "action_units": self.action_units,
        }
        if self.phase_x_scale is not None:
            meta["phase_x_scale"] = {
                k: np.asarray(v).tolist() for k, v in self.phase_x_scale.items()
            }
        if self.phase_u_scale is not None:
            meta["phase_u_scale"] = {
                k: np.asarray(v).tolist() for k, v in self.phase_u_scale.items()
            }
        table = pa.table(cols).replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})
        return atomic_write(p, lambda tmp: pq.write_table(table, tmp))

    @classmethod
    def load(cls, path: str | Path) -> TupleSet:
        """Read a tuple file written by :meth:`save`; else raise :class:`DatasetFormatError`."""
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
                f"{p}: tuple format version {meta.get('format_version')!r}, "
                f"expected {_FORMAT_VERSION}"
            )
        sn, an = meta["state_names"], meta["action_names"]

        def block(prefix: str, names: list[str]) -> NDArray[np.float64]:
            if not names:
                return np.zeros((table.num_rows, 0))
            return np.column_stack(
                [table.column(f"{prefix}.{n}").to_numpy().astype(np.float64) for n in names]
            )

        return cls(
            x=block("x", sn),
            u=block("u", an),
            x_next=block("x_next", sn),
            state_names=sn,
            action_names=an,
            phase=np.asarray(table.column("phase").to_pylist(), dtype=str),
            episode=table.column("episode").to_numpy(),
            cycle_start=table.column("cycle_start").to_numpy(),
            cycle_end=table.column("cycle_end").to_numpy(),
            x_scale=None
            if meta["x_scale"] is None
            else np.asarray(meta["x_scale"], dtype=np.float64),
            u_scale=None
            if meta["u_scale"] is None
            else np.asarray(meta["u_scale"], dtype=np.float64),
            provenance=meta.get("provenance", {}),
            phase_x_scale=_scales(meta.get("phase_x_scale")),
            phase_u_scale=_scales(meta.get("phase_u_scale")),
            cost=(
                table.column("cost").to_numpy().astype(np.float64)
                if "cost" in table.column_names
                else np.array([], dtype=np.float64)
            ),
            state_units=meta.get("state_units"),
            action_units=meta.get("action_units"),
        )


def _scales(obj: Any) -> dict[str, NDArray[np.float64]] | None:
    if obj is None:
        return None
    return {str(k): np.asarray(v, dtype=np.float64) for k, v in dict(obj).items()}


# ---------------------------------------------------------------------------------------------
# Extraction from a dataset's gait cycles


@dataclass(frozen=True)
class TuplesConfig:
    """How :func:`extract` builds tuples; loaded from TOML by :meth:`from_toml`::

        knee = "observation.state.knee_angle"   # knee flexion feature (rad); default: found by name
        contact = "observation.state.load_z"    # contact signal, or:
        events = "heel_strike"                  # logged events (exclusive with contact)
        threshold = 0.1                         # contact threshold (fraction, or absolute level)
        sign = "auto"                           # 1: loading increases the signal, -1: decreases
        fsm = "observation.fsm_phase"           # logged FSM codes; else derived from kinematics
        action = "action"                       # the 12 impedance parameters (ACTION_NAMES)
        average = 7                             # cycles per window (paper: 7)
        normalize = true                        # scale to [-1, 1]
        normalize_scope = "phase"               # "phase" (one scale per phase) or "global"
        target = "winter"                       # or a CSV path of a normalised cycle
        problem = "knee-fsm"                    # the system whose tuples (default: inferred)

    ``problem``: the registered problem whose ``tuples`` hook builds the tuples (see
    :func:`extract`); the other keys are the segmentation's and that hook's.

    Normalisation: per dimension, scale = max |value| over the set (x and x_next share the state
    scale), computed per phase (default: each phase has its own learner) or over all phases; a
    zero scale is replaced by 1.
    """

    knee: str | None = None
    contact: str | None = None
    events: str | None = None
    threshold: float | None = None
    sign: float | str = "auto"
    fsm: str | None = None
    action: str = "action"
    average: int = 7
    normalize: bool = False
    normalize_scope: str = "phase"
    target: str = "winter"
    problem: str | None = None

    @classmethod
    def from_dict(cls, d: dict[str, Any], where: str = "tuples config") -> TuplesConfig:
        """Validate a mapping; one :class:`ConfigError` lists every problem."""
        from dataclasses import fields

        known = {f.name for f in fields(cls)}
        problems = [
            f"{where}: unknown key {k!r}; expected one of {', '.join(sorted(known))}"
            for k in d
            if k not in known
        ]
        kw: dict[str, Any] = {}
        for k in (
            "knee", "contact", "events", "fsm", "action", "target", "normalize_scope", "problem"
        ):
            if k in d:
                if not isinstance(d[k], str) or not d[k]:
                    problems.append(f"{where}: {k} must be a non-empty string, got {d[k]!r}")
                else:
                    kw[k] = d[k]
        if "average" in d:
            v = d["average"]
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                problems.append(f"{where}: average must be a positive integer (cycles), got {v!r}")
            else:
                kw["average"] = v
        if "normalize" in d:
            if not isinstance(d["normalize"], bool):
                problems.append(f"{where}: normalize must be true or false, got {d['normalize']!r}")
            else:
                kw["normalize"] = d["normalize"]
        if "threshold" in d:
            v = d["threshold"]
            if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
                problems.append(f"{where}: threshold must be a positive number, got {v!r}")
            else:
                kw["threshold"] = float(v)
        if "sign" in d:
            v = d["sign"]
            if v == "auto":
                kw["sign"] = "auto"
            elif v not in (1, -1) or isinstance(v, bool):
                problems.append(f'{where}: sign must be 1, -1 or "auto", got {v!r}')
            else:
                kw["sign"] = float(v)
        if kw.get("normalize_scope", "phase") not in ("phase", "global"):
            problems.append(
                f"{where}: normalize_scope must be 'phase' or 'global', got "
                f"{kw['normalize_scope']!r}"
            )
        if "contact" in kw and "events" in kw:
            problems.append(f"{where}: give either contact or events, not both")
        if problems:
            raise ConfigError(problems)
        return cls(**kw)

    @classmethod
    def from_toml(cls, path: str | Path) -> TuplesConfig:
        """Read and validate a TOML file (see the class docstring)."""
        import tomllib

        p = Path(path)
        try:
            data = tomllib.loads(p.read_text())
        except OSError as err:
            raise ConfigError(f"{p}: cannot read the tuples config ({err.strerror})") from err
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{p}: not valid TOML ({err})") from err
        return cls.from_dict(data, str(p))

    def as_dict(self) -> dict[str, Any]:
        """The keys as a dict (``problem`` only when set)."""
        from dataclasses import asdict

        d = asdict(self)
        if d.get("problem") is None:
            d.pop("problem", None)
        return d


def action_windows(
    cyc: Any, action_cols: list[str], average: int
) -> list[tuple[int, int, int, bool]]:
    """Windows of one episode's cycle rows: (first row, last row incl., first cycle, split).

    ``split`` is True when the window ended only because it reached ``average`` cycles.

    Consecutive cycles (cycle numbers k, k+1) under one action, at most ``average`` long; cycles
    whose action changed inside are excluded (they end a window and start none).
    """
    out: list[tuple[int, int, int, bool]] = []
    cycles = cyc["cycle"].to_numpy()
    changed = cyc["action_changed"].to_numpy(dtype=bool)
    acts = cyc[action_cols].to_numpy(dtype=np.float64)
    start: int | None = None
    for i in range(len(cyc)):
        if changed[i]:
            if start is not None:
                out.append((start, i - 1, int(cycles[start]), False))
            start = None
            continue
        if start is not None and (
            cycles[i] != cycles[i - 1] + 1 or np.any(acts[i] != acts[start]) or i - start >= average
        ):
            # "split" only when the length alone ended it (same action, next cycle adjacent)
            only_length = bool(
                i - start >= average
                and cycles[i] == cycles[i - 1] + 1
                and not np.any(acts[i] != acts[start])
            )
            out.append((start, i - 1, int(cycles[start]), only_length))
            start = None
        if start is None:
            start = i
    if start is not None:
        out.append((start, len(cyc) - 1, int(cycles[start]), False))
    return out


def _scale_of(*arrays: NDArray[np.float64]) -> NDArray[np.float64]:
    stacked = np.concatenate([np.abs(a) for a in arrays], axis=0)
    sc = stacked.max(axis=0) if stacked.shape[0] else np.ones(stacked.shape[1])
    return np.where(sc > 0, sc, 1.0)


def normalize_tuples(ts: TupleSet, scope: str = "phase") -> None:
    """Normalise ``ts`` in place: per dimension, scale = max |value| (x and x_next share the state
    scale) per phase (``scope="phase"``) or over all tuples (``"global"``); a zero scale is 1."""
    if scope == "global":
        ts.x_scale = _scale_of(ts.x, ts.x_next)
        ts.u_scale = _scale_of(ts.u)
        ts.x, ts.x_next, ts.u = ts.x / ts.x_scale, ts.x_next / ts.x_scale, ts.u / ts.u_scale
        return
    ts.phase_x_scale, ts.phase_u_scale = {}, {}
    for p in ts.phases:
        m = ts.phase == p
        xsc = _scale_of(ts.x[m], ts.x_next[m])
        usc = _scale_of(ts.u[m])
        ts.phase_x_scale[p], ts.phase_u_scale[p] = xsc, usc
        ts.x[m] /= xsc
        ts.x_next[m] /= xsc
        ts.u[m] /= usc


def tuples_provenance(ds: Any, cfg: TuplesConfig, cycles: Any) -> dict[str, Any]:
    """Provenance of tuples built from ``ds``: dataset path and hash, the config, the cycle table's
    event source and size, the toolkit version."""
    from gaitdata.util import VERSION

    return {
        "dataset": str(Path(ds.root).resolve()),
        "dataset_sha256": dataset_sha256(ds.root),
        "config": cfg.as_dict(),
        "event_source": cycles.attrs.get("event_source", ""),
        "cycles": len(cycles),
        "gaitdata_version": VERSION,
    }


def as_config(config: TuplesConfig | dict[str, Any] | str | Path | None) -> TuplesConfig:
    """A :class:`TuplesConfig` from itself, a dict of its keys, a TOML path or ``None``."""
    if config is None:
        return TuplesConfig()
    if isinstance(config, TuplesConfig):
        return config
    if isinstance(config, dict):
        return TuplesConfig.from_dict(config)
    return TuplesConfig.from_toml(config)


def tuple_problems() -> list[str]:
    """The registered problems that build tuples (a hook ``<problem>.tuples``)."""
    from gaitdata import registry

    hooks = registry.names("hooks")
    return [name for name in registry.names("problems") if f"{name}.tuples" in hooks]


def infer_problem(ds: Any, action: str) -> str | None:
    """The one tuple-building problem whose setting (or action) names are the dimension names of
    ``ds``'s feature ``action``, or ``None``."""
    from gaitdata.problems import problem_by_names

    names = ds.dim_names(action) if action in ds.features else None
    spec = problem_by_names(list(names), hook="tuples") if names else None
    return None if spec is None else spec.name


def extract(
    ds: Any,
    config: TuplesConfig | dict[str, Any] | str | Path | None = None,
    *,
    cycles: Any = None,
    problem: str | None = None,
) -> TupleSet:
    """Tuples (x, u, x') of every phase from a :class:`gaitdata.lerobot.Dataset`.

    ``config``: a :class:`TuplesConfig`, a dict of its keys, a TOML path, or ``None`` (defaults).
    ``problem`` (else the config's ``problem``, else the one registered problem whose setting names
    are the dimension names of the config's action feature): the system whose hook
    ``<problem>.tuples`` — ``(ds, cfg: TuplesConfig, *, cycles) -> TupleSet`` — segments ``ds``
    (:func:`gaitdata.gait.segment` with ``problem=``) and builds its tuples from the cycle table
    (e.g. a knee's per-phase [peak error, duration error] windows; provenance
    :func:`tuples_provenance`). ``cycles``: the cycle table when the caller already segmented
    ``ds`` with this config and problem.
    """
    from gaitdata import registry

    cfg = as_config(config)
    name = problem or cfg.problem or infer_problem(ds, cfg.action)
    known = ", ".join(tuple_problems()) or "none registered"
    if name is None:
        raise ConfigError(
            f"{ds.root}: which system's tuples? give problem=NAME (`gait tuples --problem NAME`, "
            f"or problem = \"NAME\" in the tuples config); problems with tuples: {known}"
        )
    build = registry.hook(name, "tuples")
    if build is None:
        raise ConfigError(
            f"{ds.root}: problem {name!r} registers no tuples hook ({name}.tuples in the "
            f"gaitdata.hooks entry points); problems with tuples: {known}"
        )
    ts: TupleSet = build(ds, cfg, cycles=cycles)
    return ts
