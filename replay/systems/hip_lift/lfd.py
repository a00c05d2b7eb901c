"""Learning-from-demonstration data: demonstration episodes -> gait cycles -> time-normalised ξ.

papers/therapist-taught-gmm-gmr-foot-drop.txt, Sec. II-B and III-B: the data vector is
``ξ = [Δx_p, ẋ_p,u, x_r]`` — the difference of the patient's toe positions (sound − affected,
forward), the sound (unaffected) foot's forward velocity, and the robot's end-effector position;
each gait cycle is normalised to 5,000 samples by spline interpolation, the swing phase first
(cycles run from the affected foot's toe off to its next toe off).

:func:`demonstration_xi` does exactly that on a dataset whose features name the two toe markers'
forward positions and the robot position (the hip-lift recipe: ``observation.state.toe_left_x``,
``observation.state.toe_right_x``, ``action.robot_lift``):

1. toe offs of the affected foot = the minima of its forward position (in the treadmill frame a
   foot is furthest back when it leaves the belt), at least ``min_cycle_s`` apart;
2. per frame: ``Δx_p = x_sound − x_affected`` and ``ẋ_p,u`` = backward difference of
   ``x_sound`` × fps (the estimate a controller has online; the first frame of an episode gets
   the second's);
3. every complete cycle of ``[Δx_p, ẋ_p,u, x_r]`` resampled to ``samples_per_cycle`` points with
   a cubic spline (:func:`gaitdata.gait.normalize.normalize_cycle`).

:func:`lfd_frames` is the system's ``lfd_frames`` hook (entry point ``hip-lift.lfd_frames`` in
``gaitdata.hooks``): ``gait fit gmr DATASET --config`` with an ``[lfd]`` table naming
``problem = "hip-lift"`` fits these cycles as :class:`gaitdata.frames.Frames`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.frames import Frames
from gaitdata.gait.normalize import normalize_cycle
from gaitdata.lerobot.reader import Dataset
from learners.base import check_keys

__all__ = [
    "LFD_KEYS",
    "XI_NAMES",
    "XI_UNITS",
    "DemonstrationXi",
    "demonstration_xi",
    "lfd_frames",
    "toe_off_times",
]

XI_NAMES = ("delta_toe_x_m", "sound_toe_velocity_m_s", "robot_lift_m")
XI_UNITS = ("m", "m/s", "m")
LFD_KEYS: tuple[str, ...] = (
    "affected_x", "sound_x", "robot", "samples_per_cycle", "episodes", "min_cycle_s",
)
"""Keys of the ``[lfd]`` table (besides ``problem``): the keyword arguments of
:func:`demonstration_xi`."""
Array = NDArray[np.float64]


@dataclass
class DemonstrationXi:
    """Time-normalised demonstration data: ``xi`` (n, 3) = [Δx_p, ẋ_p,u, x_r] (SI).

    ``X`` = xi[:, :2] (inputs), ``Y`` = xi[:, 2:] (output, the robot position); ``episode`` (n,)
    and ``cycle`` (n,) say where each row came from; ``samples_per_cycle`` rows per cycle.
    """

    xi: Array
    episode: NDArray[np.int64]
    cycle: NDArray[np.int64]
    samples_per_cycle: int
    x_names: list[str] = field(default_factory=lambda: list(XI_NAMES[:2]))
    y_names: list[str] = field(default_factory=lambda: list(XI_NAMES[2:]))
    x_units: list[str] = field(default_factory=lambda: list(XI_UNITS[:2]))
    y_units: list[str] = field(default_factory=lambda: list(XI_UNITS[2:]))
    provenance: dict[str, object] = field(default_factory=dict)

    @property
    def X(self) -> Array:
        """Inputs (n, 2): Δx_p (m), ẋ_p,u (m/s)."""
        return self.xi[:, :2]

    @property
    def Y(self) -> Array:
        """Output (n, 1): x_r (m)."""
        return self.xi[:, 2:]

    @property
    def n_cycles(self) -> int:
        """Number of normalised cycles."""
        return int(self.xi.shape[0]) // max(self.samples_per_cycle, 1)


def toe_off_times(x_forward: Array, fps: float, min_cycle_s: float = 0.6) -> Array:
    """Times (s from the first frame) of the minima of a foot's forward position.

    A minimum is a frame lower than every other frame within ±``min_cycle_s``/2; parabolic
    interpolation through the neighbours refines it below one frame. Non-finite frames, and
    frames next to one (the edge of a gap), are never minima.
    """
    x = np.asarray(x_forward, dtype=np.float64).reshape(-1)
    half = max(1, round(0.5 * min_cycle_s * fps))
    n = x.size
    if n < 2 * half + 1:
        return np.zeros(0)
    xx = np.where(np.isfinite(x), x, np.inf)
    from numpy.lib.stride_tricks import sliding_window_view

    pad = np.concatenate([np.full(half, np.inf), xx, np.full(half, np.inf)])
    win_min = sliding_window_view(pad, 2 * half + 1).min(axis=1)
    idx = np.flatnonzero((xx == win_min) & np.isfinite(xx))
    idx = idx[(idx > 0) & (idx < n - 1)]
    idx = idx[np.isfinite(xx[idx - 1]) & np.isfinite(xx[idx + 1])]  # not at the edge of a gap
    if idx.size:  # drop plateaus' duplicates
        keep = np.concatenate([[True], np.diff(idx) > half])
        idx = idx[keep]
    a, b, c = xx[idx - 1], xx[idx], xx[idx + 1]
    den = a - 2.0 * b + c
    off = np.where(np.abs(den) > 1e-15, 0.5 * (a - c) / np.where(den == 0, 1.0, den), 0.0)
    return np.asarray((idx + np.clip(off, -0.5, 0.5)) / float(fps), dtype=np.float64)


def demonstration_xi(
    ds: Dataset,
    *,
    affected_x: str = "observation.state.toe_left_x",
    sound_x: str = "observation.state.toe_right_x",
    robot: str = "action.robot_lift",
    samples_per_cycle: int = 5000,
    episodes: Sequence[int] | None = None,
    min_cycle_s: float = 0.6,
    kind: str = "cubic",
) -> DemonstrationXi:
    """ξ of every complete cycle of ``episodes`` (default: all); see the module docstring.

    Raises :class:`ConfigError` for unknown features, :class:`DatasetFormatError` when no
    complete cycle is found.
    """
    if samples_per_cycle < 2:
        raise ConfigError(f"lfd: samples_per_cycle={samples_per_cycle}: expected >= 2")
    eps = list(range(ds.num_episodes)) if episodes is None else [int(e) for e in episodes]
    fps = float(ds.fps)
    rows: list[Array] = []
    ep_col: list[NDArray[np.int64]] = []
    cyc_col: list[NDArray[np.int64]] = []
    n_cyc = 0
    for ep in eps:
        xa = np.asarray(ds.to_numpy(affected_x, episodes=[ep]), dtype=np.float64).reshape(-1)
        xs = np.asarray(ds.to_numpy(sound_x, episodes=[ep]), dtype=np.float64).reshape(-1)
        xr = np.asarray(ds.to_numpy(robot, episodes=[ep]), dtype=np.float64).reshape(-1)
        if xa.size < 3:
            continue
        v = np.empty_like(xs)
        v[1:] = np.diff(xs) * fps
        v[0] = v[1]
        sig = np.column_stack([xs - xa, v, xr])
        t = np.arange(xa.size) / fps
        to = toe_off_times(xa, fps, min_cycle_s)
        for k in range(to.size - 1):
            seg = normalize_cycle(t, sig, to[k], to[k + 1], n=samples_per_cycle, kind=kind)
            if not np.all(np.isfinite(seg)):
                continue
            rows.append(seg)
            ep_col.append(np.full(samples_per_cycle, ep, dtype=np.int64))
            cyc_col.append(np.full(samples_per_cycle, n_cyc, dtype=np.int64))
            n_cyc += 1
    if not rows:
        raise DatasetFormatError(
            f"{ds.root}: no complete gait cycle (two toe offs of {affected_x!r}) in episodes "
            f"{eps}; check the feature names with `gait info` and that episodes are long enough"
        )
    return DemonstrationXi(
        xi=np.vstack(rows), episode=np.concatenate(ep_col), cycle=np.concatenate(cyc_col),
        samples_per_cycle=samples_per_cycle,
        provenance={"dataset": str(ds.root), "episodes": eps, "affected_x": affected_x,
                    "sound_x": sound_x, "robot": robot, "cycles": n_cyc},
    )


def lfd_frames(path: str | os.PathLike[str], table: Mapping[str, Any]) -> Frames:
    """The ``hip-lift.lfd_frames`` hook: the demonstrations' time-normalised cycles of the dataset
    at ``path`` as :class:`~gaitdata.frames.Frames` (X = [Δx_p, ẋ_p,u] (n, 2), Y = [x_r] (n, 1),
    SI; ``frame_index`` = the sample within its cycle).

    ``table``: the ``[lfd]`` keys (:data:`LFD_KEYS`; ``problem`` already removed): ``affected_x``,
    ``sound_x``, ``robot`` (features), ``samples_per_cycle`` (5000), ``episodes``,
    ``min_cycle_s`` (:func:`demonstration_xi`). :class:`ConfigError` for an unknown key or a path
    that is not a dataset directory.
    """
    check_keys("gait fit gmr: [lfd]", list(table), list(LFD_KEYS))
    p = Path(path)
    if not (p / "meta" / "info.json").is_file():
        raise ConfigError(
            f"{p}: not a dataset directory; `gait fit gmr` with [lfd] fits the demonstrations "
            "of a LeRobot dataset (from `gait ingest`)"
        )
    xi = demonstration_xi(Dataset.open(p), **dict(table))
    n = xi.samples_per_cycle
    return Frames(
        X=xi.X, Y=xi.Y, x_names=xi.x_names, y_names=xi.y_names,
        x_units=list(xi.x_units), y_units=list(xi.y_units), episode=xi.episode,
        frame_index=np.tile(np.arange(n, dtype=np.int64), xi.n_cycles),
        provenance=dict(xi.provenance),
    )
