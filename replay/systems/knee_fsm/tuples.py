"""The knee's transition tuples and open-loop windows.

papers/offline-policy-iteration-knee-prosthesis.txt, Sec. III-C.

Hooks (entry-point group ``gaitdata.hooks``):

- ``knee-fsm.tuples`` — :func:`extract_tuples`, what :func:`gaitdata.tuples.extract` calls for
  ``problem="knee-fsm"``: segment the dataset with the knee's cycle metrics against the target
  points, then :func:`tuples_from_cycles` (Sec. III-C: states averaged over 7 cycles under one
  action);
- ``knee-fsm.open_loop_cycles`` — :func:`open_loop_cycles`, the ``"cycle"`` mode of
  :func:`replay.logged.open_loop`: per-update windows with all four phases, the (8,) phase-major
  state and the (12,) logged impedance change (:func:`cycle_arrays`).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.gait import segment
from gaitdata.gait.targets import load_target_cycle
from gaitdata.tuples import (
    TuplesConfig,
    TupleSet,
    action_windows,
    normalize_tuples,
    tuples_provenance,
)
from replay.systems.knee_fsm.problem import (
    ACTION_NAMES,
    IMPEDANCE_PARAMS,
    PHASES,
    RECIPE_TUPLES,
    STATE_NAMES,
)
from replay.systems.knee_fsm.targets import default_target_points, target_points_from_cycle

__all__ = [
    "DEFAULT_KNEE_TUPLES",
    "OpenLoopCycles",
    "cycle_arrays",
    "extract_tuples",
    "open_loop_cycles",
    "tuples_from_cycles",
]

PROBLEM = "knee-fsm"


def tuples_from_cycles(
    cycles: Any,
    *,
    average: int = 7,
    normalize: bool = False,
    normalize_scope: str = "phase",
    provenance: dict[str, Any] | None = None,
    action_units: list[str | None] | None = None,
) -> TupleSet:
    """Knee-problem tuples from a cycle table (:func:`gaitdata.gait.segment` with the knee's
    ``cycle_metrics`` columns).

    For consecutive windows W_i, W_{i+1} of one episode (W_{i+1} starting at the cycle right after
    W_i's last), per phase P: x = mean over W_i of [P.peak_error_rad, P.duration_error],
    x' = the same over W_{i+1}, u = action(W_{i+1}) − action(W_i) on P's three impedance parameters
    (zero when W_i ended only because it reached ``average`` cycles). ``cycle_start`` is W_i's first
    cycle, ``cycle_end`` W_{i+1}'s last (inclusive). Rows whose x or x' is not finite are dropped.
    """
    problems = []
    need = [f"{p}.{s}" for p in PHASES for s in STATE_NAMES] + ["action_changed"]
    action_cols = [f"action.{p}.{q}" for p in PHASES for q in IMPEDANCE_PARAMS]
    missing = [c for c in need + action_cols if len(cycles) and c not in cycles.columns]
    if missing:
        problems.append(
            f"cycle table: missing columns {missing[:6]}{'…' if len(missing) > 6 else ''}; "
            "the tuples "
            "need the knee angle (knee=) and the 12 impedance parameters (action=, names "
            "replay.systems.knee_fsm.problem.ACTION_NAMES)"
        )
    if normalize_scope not in ("phase", "global"):
        problems.append(f"normalize_scope: expected 'phase' or 'global', got {normalize_scope!r}")
    if problems:
        raise ConfigError(problems)
    xs: list[list[float]] = []
    us: list[list[float]] = []
    xn: list[list[float]] = []
    phase: list[str] = []
    epis: list[int] = []
    c0: list[int] = []
    c1: list[int] = []
    if len(cycles):
        for ep, cyc in cycles.groupby("episode", sort=True):
            cyc = cyc.sort_values("cycle").reset_index(drop=True)
            wins = action_windows(cyc, action_cols, average)
            for (a0, a1, _, split), (b0, b1, _, _) in itertools.pairwise(wins):
                if int(cyc["cycle"][b0]) != int(cyc["cycle"][a1]) + 1:
                    continue  # an excluded cycle (or a gap) between the windows
                for p in PHASES:
                    scols = [f"{p}.{s}" for s in STATE_NAMES]
                    acols = [f"action.{p}.{q}" for q in IMPEDANCE_PARAMS]
                    with np.errstate(all="ignore"):
                        x = np.nanmean(cyc.loc[a0:a1, scols].to_numpy(dtype=np.float64), axis=0)
                        x2 = np.nanmean(cyc.loc[b0:b1, scols].to_numpy(dtype=np.float64), axis=0)
                    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(x2))):
                        continue
                    du = cyc.loc[b0, acols].to_numpy(dtype=np.float64) - cyc.loc[
                        a0, acols
                    ].to_numpy(dtype=np.float64)
                    if split:
                        du = np.zeros(len(acols))
                    xs.append(x.tolist())
                    xn.append(x2.tolist())
                    us.append(du.tolist())
                    phase.append(p)
                    epis.append(int(str(ep)))
                    c0.append(int(cyc["cycle"][a0]))
                    c1.append(int(cyc["cycle"][b1]))
    dx, du_ = len(STATE_NAMES), len(IMPEDANCE_PARAMS)
    ts = TupleSet(
        x=np.asarray(xs, dtype=np.float64).reshape(-1, dx),
        u=np.asarray(us, dtype=np.float64).reshape(-1, du_),
        x_next=np.asarray(xn, dtype=np.float64).reshape(-1, dx),
        state_names=list(STATE_NAMES),
        action_names=list(IMPEDANCE_PARAMS),
        phase=np.asarray(phase, dtype=str),
        episode=np.asarray(epis, dtype=np.int64),
        cycle_start=np.asarray(c0, dtype=np.int64),
        cycle_end=np.asarray(c1, dtype=np.int64),
        provenance=dict(provenance or {}),
        state_units=["rad", "1"],  # computed here: peak error in rad, duration as a fraction
        action_units=action_units,
    )
    if normalize:
        normalize_tuples(ts, normalize_scope)
    return ts


def extract_tuples(ds: Any, cfg: TuplesConfig, *, cycles: Any = None) -> TupleSet:
    """The hook ``knee-fsm.tuples``: the knee's tuples of ``ds`` under ``cfg`` (see
    :func:`gaitdata.tuples.extract`); ``cfg.target`` ``"winter"`` (Winter's target points) or a CSV
    of a normalised cycle whose control points are the targets."""
    if cfg.target == "winter":
        tgt = default_target_points()
    else:
        tgt = target_points_from_cycle(*load_target_cycle(cfg.target))
    if cfg.action not in ds.features:
        raise ConfigError(
            f"{ds.root}: no action feature {cfg.action!r}; features: {list(ds.features)}; set "
            "`action` in the tuples config to the 12 impedance parameters"
        )
    cyc = cycles if cycles is not None else segment(
        ds,
        contact=cfg.contact,
        threshold=cfg.threshold,
        knee=cfg.knee,
        fsm=cfg.fsm,
        action=cfg.action,
        events=cfg.events,
        sign=cfg.sign,
        target=tgt,
        problem=PROBLEM,
    )
    prov = {**tuples_provenance(ds, cfg, cyc), "problem": PROBLEM}
    declared = ds.units(cfg.action)
    names = ds.dim_names(cfg.action)
    action_units: list[str | None] | None = None
    if declared is not None and names is not None:
        by_name = dict(zip(names, declared, strict=True))
        action_units = [by_name.get(f"{PHASES[0]}.{q}") for q in IMPEDANCE_PARAMS]
    return tuples_from_cycles(
        cyc,
        average=cfg.average,
        normalize=cfg.normalize,
        normalize_scope=cfg.normalize_scope,
        provenance=prov,
        action_units=action_units,
    )


def cycle_arrays(tuples: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[Any]]:
    """Per-window (8,) states and (12,) logged actions from a per-phase knee :class:`TupleSet`.

    Rows of the same window (episode, cycle_start, cycle_end) across the four phases are joined;
    windows missing a phase are dropped. Returns ``(x8 (n, 8), u12 (n, 12), keys (n, 3))`` in
    physical units (the tuple set is denormalised first).
    """
    x, u, _ = tuples.denormalize()
    if x.shape[1] != 2 or u.shape[1] != 3:
        raise DatasetFormatError(
            f"tuples: per-phase knee tuples need 2 states and 3 actions per phase, got "
            f"{x.shape[1]} and {u.shape[1]}; is this the knee impedance problem?"
        )
    rows: dict[tuple[int, int, int], dict[str, int]] = {}
    for i, (p, e, a, b) in enumerate(
        zip(
            tuples.phase.tolist(),
            tuples.episode.tolist(),
            tuples.cycle_start.tolist(),
            tuples.cycle_end.tolist(),
            strict=True,
        )
    ):
        rows.setdefault((int(e), int(a), int(b)), {})[str(p)] = i
    keys = [k for k, v in rows.items() if all(p in v for p in PHASES)]
    x8 = np.empty((len(keys), 8))
    u12 = np.empty((len(keys), 12))
    for r, k in enumerate(keys):
        for pi, p in enumerate(PHASES):
            i = rows[k][p]
            x8[r, 2 * pi : 2 * pi + 2] = x[i]
            u12[r, 3 * pi : 3 * pi + 3] = u[i]
    return x8, u12, np.asarray(keys, dtype=np.int64).reshape(-1, 3)


DEFAULT_KNEE_TUPLES: dict[str, Any] = {**RECIPE_TUPLES, "normalize": False}
"""Tuple extraction for the knee recipe (datasets/knee-fsm-sim/mapping.toml), physical units
(:data:`replay.systems.knee_fsm.problem.RECIPE_TUPLES` without normalisation)."""


class OpenLoopCycles:
    """What the ``open_loop_cycles`` hook returns: per-window states ``x`` (n, dx), logged actions
    ``u`` (n, du), their ``action_names`` (du,), ``phase_dims`` (phase -> action columns) and
    ``config`` entries for the report."""

    def __init__(
        self,
        x: NDArray[np.float64],
        u: NDArray[np.float64],
        action_names: list[str],
        phase_dims: dict[str, list[int]],
        config: dict[str, Any],
    ) -> None:
        self.x, self.u, self.action_names = x, u, action_names
        self.phase_dims, self.config = phase_dims, config


def open_loop_cycles(ds: Any, tuples_config: TuplesConfig | None) -> OpenLoopCycles:
    """The hook ``knee-fsm.open_loop_cycles``: the knee's per-update windows of ``ds`` (tuples in
    physical units, ``tuples_config`` default :data:`DEFAULT_KNEE_TUPLES`)."""
    cfg = tuples_config if tuples_config is not None else TuplesConfig.from_dict(
        dict(DEFAULT_KNEE_TUPLES)
    )
    tup = extract_tuples(ds, cfg)
    x8, u12, _keys = cycle_arrays(tup)
    if x8.shape[0] == 0:
        raise DatasetFormatError(
            f"{ds.root}: no complete per-update windows (all four phases) to replay; "
            "check the tuples config (knee, contact, fsm, action features)"
        )
    return OpenLoopCycles(
        x8,
        u12,
        list(ACTION_NAMES),
        {p: [3 * i, 3 * i + 1, 3 * i + 2] for i, p in enumerate(PHASES)},
        {
            "tuples": cfg.as_dict(),
            "windows": int(x8.shape[0]),
            "window_keys": "episode, cycle_start, cycle_end",
        },
    )
