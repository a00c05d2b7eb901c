"""The two labs' gait cycles and Winter's normative bands, read through the project's readers
from the recordings in ``gait/`` of ``../shared/data`` beside the checkout (or of
``$GAITDATA_SHARED_DATA``); the mappings are in ``datasets/real-gait/``.

A :class:`Cycle` is one gait cycle of one leg, heel strike to the next heel strike of the same
leg: ``n`` samples with their gait phase in [0, 1), the same side's sagittal hip, knee and ankle
angles (rad; hip and knee flexion, ankle dorsiflexion positive), their velocities (rad/s) and the
ankle moment (N·m/kg, plantarflexor positive — Winter's convention).

- Lab A, :func:`c3d_cycles`: the Vicon Plug-in-Gait treadmill trial, ingested with
  ``mapping.toml`` (``gait ingest``); cycles per side from that side's foot strikes (the event
  names carry the side: ``heel_strike_left`` / ``heel_strike_right``); velocities are central
  differences of the angles at the 100 Hz frame rate (``numpy.gradient`` over the whole trial).
- Lab B, :func:`mat_cycles`: the 11 OpenSim right-leg cycles of the MATLAB file (100 samples from
  heel strike; phase k/100), read by the MATLAB reader as ``mat-cycles.toml`` names them.
- :func:`winter_bands`: mean and SD at every 2 % of the stride (natural cadence) of Winter's table.
"""

from __future__ import annotations

import itertools
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError

__all__ = [
    "JOINTS",
    "RECORDINGS",
    "Cycle",
    "WinterBands",
    "c3d_cycles",
    "data_dir",
    "mat_cycles",
    "recordings_dir",
    "winter_bands",
]

Array = NDArray[np.float64]
JOINTS = ("hip", "knee", "ankle")


@dataclass(frozen=True)
class Cycle:
    """One gait cycle of one leg (module docstring): ``phase`` (n,), ``angles_rad`` (n, 3) hip,
    knee, ankle; ``velocities_rad_s`` (n, 3); ``ankle_moment_nm_per_kg`` (n,); ``start_s`` the
    heel strike (s from the trial's first frame; ``None`` for pre-cut cycles)."""

    lab: str
    side: str
    index: int
    phase: Array
    angles_rad: Array
    velocities_rad_s: Array
    ankle_moment_nm_per_kg: Array
    start_s: float | None = None

    @property
    def n(self) -> int:
        return int(self.phase.shape[0])

    @property
    def state(self) -> Array:
        """(n, 6): the three angles then the three velocities (the BC input)."""
        return np.hstack([self.angles_rad, self.velocities_rad_s])

    @property
    def name(self) -> str:
        return f"{self.lab} {self.side} cycle {self.index}"


#: the recordings :func:`recordings_dir` must find (``../shared/data/PROVENANCE.md`` names them)
RECORDINGS = (
    "gaitalytics_treadmill_events.c3d",
    "falisse3dpredictsim_ExperimentalData.mat",
    "winter_normative_EpicToolbox_Biomechanics_Data.xlsx",
)


def data_dir() -> Path:
    """``datasets/real-gait`` of this checkout (the mappings and the attribution)."""
    d = Path(__file__).resolve().parents[3] / "datasets" / "real-gait"
    if not (d / "mapping.toml").is_file():
        raise ConfigError(
            f"gait demo real-gait: {d} with the mappings is missing; run from a gaitdata "
            "checkout (they are in its datasets/ folder)"
        )
    return d


def recordings_dir() -> Path:
    """``gait/`` of ``$GAITDATA_SHARED_DATA`` or of ``../shared/data`` beside this checkout: the
    three recordings of :data:`RECORDINGS` (written by other people; not copied into the
    repository)."""
    env = os.environ.get("GAITDATA_SHARED_DATA")
    root = Path(env) if env else Path(__file__).resolve().parents[4] / "shared" / "data"
    d = root / "gait"
    missing = [name for name in RECORDINGS if not (d / name).is_file()]
    if missing:
        raise ConfigError(
            f"gait demo real-gait: {', '.join(missing)} not found in {d}; expected the shared "
            "recordings beside the checkout (../shared/data/gait/): set GAITDATA_SHARED_DATA "
            "to the folder that holds gait/"
        )
    return d


def c3d_cycles(dataset: Any, lab: str = "lab A") -> list[Cycle]:
    """Per-side cycles of an ingested C3D trial (an open :class:`gaitdata.lerobot.Dataset` from
    ``mapping.toml``): every pair of consecutive heel strikes of a side gives one cycle of that
    side's angles, velocities and ankle moment. Left cycles first, then right."""
    names = list(dataset.features["observation.state"]["names"])
    mnames = list(dataset.features["observation.moments"]["names"])
    fps = float(dataset.fps)
    cycles: list[Cycle] = []
    for ep in range(int(dataset.num_episodes)):
        meta = dataset.episode_metadata(ep)
        events = meta.get("events") or {}
        x = np.asarray(dataset.to_numpy("observation.state", episodes=[ep]), dtype=np.float64)
        m = np.asarray(dataset.to_numpy("observation.moments", episodes=[ep]), dtype=np.float64)
        v = np.gradient(x, 1.0 / fps, axis=0)
        for side in ("left", "right"):
            strikes = events.get(f"heel_strike_{side}")
            if strikes is None:
                raise DatasetFormatError(
                    f"{dataset.root}: episode {ep} has no heel_strike_{side} events; ingest the "
                    "C3D with datasets/real-gait/mapping.toml"
                )
            cols = [names.index(f"{j}_angle_{side}_rad") for j in JOINTS]
            mcol = mnames.index(f"ankle_moment_{side}_nm_per_kg")
            frames = np.rint(np.asarray(strikes, dtype=np.float64) * fps).astype(int)
            for k, (a, b) in enumerate(itertools.pairwise(frames)):
                if a < 0 or b > x.shape[0] or b - a < 10:
                    continue
                n = b - a
                cycles.append(Cycle(
                    lab=lab, side=side, index=k, phase=np.arange(n, dtype=np.float64) / n,
                    angles_rad=x[a:b, cols], velocities_rad_s=v[a:b, cols],
                    ankle_moment_nm_per_kg=m[a:b, mcol], start_s=float(a / fps),
                ))
    return cycles


def _column(reader: Any, spec: dict[str, Any], where: str) -> Array:
    """(samples, cycles) of one coordinate of a 3-D MATLAB array (samples x coords x cycles)."""
    tree = reader.tree
    topic, field, column = spec.get("topic"), spec.get("field"), spec.get("column")
    leaf = tree.leaf(topic, field) if topic in tree.structs else None
    heads = tree.leaf(topic, "colheaders") if leaf is not None else None
    if leaf is None or heads is None:
        raise ConfigError(f"{where}: no array {topic}:{field} with colheaders in {reader.path}")
    labels = [str(np.asarray(h).reshape(-1)[0]) for h in np.asarray(heads.loader()).reshape(-1)]
    if column not in labels:
        raise ConfigError(f"{where}: column {column!r} not in {topic}.colheaders "
                          f"({', '.join(labels)})")
    arr = np.asarray(leaf.loader(), dtype=np.float64)
    if arr.ndim != 3:
        raise DatasetFormatError(f"{where}: {topic}:{field} is {arr.shape}, expected "
                                 "samples x coordinates x cycles")
    out: Array = arr[:, labels.index(column), :] * float(spec.get("scale", 1.0))
    return out


def mat_cycles(path: Path, table: Path, lab: str = "lab B") -> list[Cycle]:
    """The gait cycles of the MATLAB file ``path`` as ``table`` (``mat-cycles.toml``) maps them."""
    from gaitdata.sources.matlab import open as open_mat

    with table.open("rb") as f:
        cfg = tomllib.load(f)
    reader = open_mat(path)
    where = str(table)
    try:
        ang = [_column(reader, cfg["angles"][f"{j}_angle_rad"], where) for j in JOINTS]
        vel = [_column(reader, cfg["velocities"][f"{j}_velocity_rad_s"], where) for j in JOINTS]
        mom = _column(reader, cfg["moments"]["ankle_moment_nm_per_kg"], where)
    except KeyError as err:
        raise ConfigError(f"{where}: missing key {err}; see the file's comments") from err
    finally:
        reader.close()
    mass = float(cfg["mass_kg"])
    n, k = mom.shape
    phase = np.arange(n, dtype=np.float64) / n
    return [
        Cycle(lab=lab, side=str(cfg.get("side", "right")), index=c, phase=phase,
              angles_rad=np.stack([a[:, c] for a in ang], axis=1),
              velocities_rad_s=np.stack([v[:, c] for v in vel], axis=1),
              ankle_moment_nm_per_kg=mom[:, c] / mass)
        for c in range(k)
    ]


@dataclass(frozen=True)
class WinterBands:
    """Winter's natural-cadence normative curves: ``phase`` (51,) 0, 0.02 … 1.0; ``angle_mean_rad``
    / ``angle_sd_rad`` (51, 3) hip, knee, ankle; ``moment_mean`` / ``moment_sd`` (51, 3) N·m/kg."""

    phase: Array
    angle_mean_rad: Array
    angle_sd_rad: Array
    moment_mean: Array
    moment_sd: Array


def winter_bands(path: Path) -> WinterBands:
    """Read the sheets "Joint Angles Natural Cadence" and "Joint Moment Natural Cadence"."""
    try:
        import openpyxl
    except ImportError as err:  # pragma: no cover - openpyxl is in the lab extra
        raise ImportError("reading Winter's table needs openpyxl: pip install 'gaitdata[lab]'"
                          ) from err

    wb = openpyxl.load_workbook(path, read_only=True, data_only=True)
    try:
        def sheet(name: str) -> tuple[list[str], Array]:
            if name not in wb.sheetnames:
                raise DatasetFormatError(f"{path}: no sheet {name!r} (sheets: "
                                         f"{', '.join(wb.sheetnames)})")
            rows = list(wb[name].iter_rows(values_only=True))
            head = [str(h) for h in rows[0]]
            body = np.array([[float(v) for v in r] for r in rows[1:] if r[0] is not None])
            return head, body

        def cols(head: list[str], body: Array, what: str) -> Array:
            return np.stack([body[:, head.index(f"{j.title()} {what}")] for j in JOINTS], axis=1)

        ha, a = sheet("Joint Angles Natural Cadence")
        hm, m = sheet("Joint Moment Natural Cadence")
    finally:
        wb.close()
    return WinterBands(
        phase=a[:, 0] / 100.0,
        angle_mean_rad=np.radians(cols(ha, a, "Mean")),
        angle_sd_rad=np.radians(cols(ha, a, "Std. Dev.")),
        moment_mean=cols(hm, m, "Mean"),
        moment_sd=cols(hm, m, "Std. Dev."),
    )
