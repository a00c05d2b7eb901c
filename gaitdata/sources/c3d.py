"""C3D motion-capture trials (via ezc3d) -> :class:`~gaitdata.recording.Recording`.

Addressing::

    { topic = "points",  field = "RKneeAngles[0]" }  # point label + component 0..2 (x, y, z;
                                                     # PiG angles: flexion, adduction, rotation)
    { topic = "analogs", field = "Force.Fz1" }       # analog channel label (force plates, EMG)
    [events] heel_strike_right = { topic = "events", field = "Right Foot Strike" }

Time. ``t = 0`` is the first frame stored in the file (the trial's first frame, C3D header /
``TRIAL:ACTUAL_START_FIELD``). Point frame ``i`` is at ``i / POINT:RATE``; analog sample ``j`` at
``j / ANALOG:RATE`` — analogs keep their own (higher, integer-multiple) rate and the alignment
resamples them onto the dataset's fps grid. Event times in the ``EVENT`` group are seconds from
the capture start (frame 1), so they are shifted by ``(first_frame - 1) / POINT:RATE`` to land on
the point frames; event names are ``"<context> <label>"`` (``"Right Foot Strike"``,
``"Left Foot Off"``), or the label alone without a context. Event times are stored as float32:
each is taken as its shortest decimal form (``0.65``, not ``0.64999998``) before conversion to
int64 ns. ``[time]`` does not apply (the file carries its own time base); it is ignored with a
warning.

Values are ezc3d's float64 (analogs scaled by the file's SCALE/OFFSET/GEN_SCALE, missing
markers NaN). Units come from ``POINT:UNITS`` and the Plug-in-Gait type groups
(``ANGLES`` → ``ANGLE_UNITS`` …) and ``ANALOG:UNITS``. Subject parameters go into
``Recording.metadata``: ``mass_kg`` (``PROCESSING:Bodymass``), ``height_m``
(``PROCESSING:Height``, millimetres in Vicon files), ``subject`` (``SUBJECTS:NAMES``), plus
every numeric ``PROCESSING`` parameter under ``processing``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import SourceError
from gaitdata.recording import (
    EventSpec,
    FieldRef,
    Inspection,
    Recording,
    Series,
    StreamInfo,
    TimeSpec,
)
from gaitdata.sources._lab_common import (
    NoSalvageReader,
    Problems,
    closest,
    parse_index,
    rising_edges_ns,
    samples_to_ns,
)
from gaitdata.sources._lab_isolate import read_isolated

__all__ = ["C3DReader", "load_c3d", "open"]

_TYPE_GROUPS = {
    "ANGLES": "ANGLE_UNITS",
    "FORCES": "FORCE_UNITS",
    "MOMENTS": "MOMENT_UNITS",
    "POWERS": "POWER_UNITS",
    "MODELED_MARKERS": "MODELED_MARKER_UNITS",
}
_TOPICS = ("points", "analogs")


def check_structure(path: Path) -> None:
    """Refuse files that ezc3d would hang on or read silently short.

    C3D layout (512-byte blocks): header block (byte 0: first parameter block, 1-based; byte 1:
    0x50; 16-bit words: 2 points, 3 analog values per frame, 4/5 first/last frame, 7-8 scale
    (float32, negative = float data), 9 first data block), then the parameter blocks (byte 2 of
    the first: their count; byte 3: processor 84 Intel, 85 DEC, 86 MIPS), then the data.
    Raises :class:`SourceError` naming what is missing.
    """
    import struct

    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(512)
        if len(head) < 512 or head[1] != 0x50 or head[0] < 2:
            raise SourceError(
                f"{path}: not a C3D file (no valid 512-byte header: byte 2 must be 0x50)"
            )
        param_at = (head[0] - 1) * 512
        fh.seek(param_at)
        phead = fh.read(4)
    if len(phead) < 4:
        raise SourceError(f"{path}: truncated C3D file: the parameter section is missing")
    n_blocks, proc = phead[2], phead[3]
    if proc not in (84, 85, 86):
        raise SourceError(f"{path}: damaged C3D file: unknown processor type {proc}")
    if size < param_at + n_blocks * 512:
        raise SourceError(
            f"{path}: truncated C3D file: {n_blocks} parameter blocks declared, "
            f"{max(size - param_at, 0)} bytes present"
        )
    endian = ">" if proc == 86 else "<"
    n_points, n_analog, first, last = struct.unpack_from(endian + "4H", head, 2)
    data_block = struct.unpack_from(endian + "H", head, 16)[0]
    # DEC floats keep the sign elsewhere than IEEE: assume the smaller (int16) sample size there
    is_float = proc != 85 and struct.unpack_from(endian + "f", head, 12)[0] < 0
    word = 4 if is_float else 2
    frames = last - first + 1
    if data_block >= 2 and frames > 0:
        need = (data_block - 1) * 512 + frames * (n_points * 4 + n_analog) * word
        if size < need:
            raise SourceError(
                f"{path}: truncated C3D file: the header declares {frames} frames "
                f"({need} bytes), the file has {size} bytes"
            )


def load_c3d(path: Path) -> dict[str, Any]:
    """ezc3d's read of a file as the mapping the reader uses: ``header``, ``parameters``,
    ``data`` (ezc3d mappers; plain dicts when read in a child by ``read_isolated``)."""
    import ezc3d

    c = ezc3d.c3d(str(path))
    return {k: c[k] for k in ("header", "parameters", "data")}


def _f32_seconds(v: float) -> float:
    """A float32 (C3D REAL) as the float64 of its shortest decimal repr (0.64999998 -> 0.65)."""
    return float(str(np.float32(v)))


class C3DReader(NoSalvageReader):
    """Reader for ``.c3d`` trials; see the module docstring."""

    format_label = "C3D"

    def __init__(self, path: Path, *, msg_dir: Path | None = None) -> None:
        self.path = Path(path)
        self.format = "c3d"
        self._c3d: Any = None
        self._label_cache: dict[str, list[str]] = {}
        self._index_cache: dict[str, dict[str, int]] = {}

    # ------------------------------------------------------------------ loading
    @property
    def c3d(self) -> Any:
        if self._c3d is None:
            if not self.path.is_file():
                raise SourceError(f"{self.path}: no such file")
            if self.path.stat().st_size == 0:
                raise SourceError(f"{self.path}: empty file (0 bytes); expected a C3D trial")
            try:
                import ezc3d  # noqa: F401
            except ImportError as err:  # pragma: no cover - ezc3d is in the "lab" extra
                raise SourceError(
                    f"{self.path}: C3D needs ezc3d: pip install 'gaitdata[lab]'"
                ) from err
            check_structure(self.path)
            try:  # ezc3d segfaults (or allocates without bound) on some damaged files
                self._c3d = read_isolated(
                    lambda: load_c3d(self.path),
                    self.path,
                    reader="ezc3d (the C3D reader)",
                    expected="a readable C3D file",
                    advice="check the file (complete? copied intact?) and export it again "
                    "from the capture software",
                )
            except SourceError:
                raise
            except Exception as err:  # ezc3d raises RuntimeError/IndexError/... from C++
                msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
                raise SourceError(f"{self.path}: not a readable C3D file: {msg}") from err
        return self._c3d

    def _param(self, group: str, name: str) -> Any:
        p = self.c3d["parameters"]
        if group not in p or name not in p[group]:
            return None
        return p[group][name]["value"]

    def _labels(self, topic: str) -> list[str]:
        if topic not in self._label_cache:
            self._label_cache[topic] = self._read_labels(topic)
        return self._label_cache[topic]

    def _read_labels(self, topic: str) -> list[str]:
        group = "POINT" if topic == "points" else "ANALOG"
        labels = self._param(group, "LABELS")
        n = self.c3d["data"][topic].shape[1]
        out = [str(s).strip() for s in (labels or [])]
        k = 2  # LABELS2, LABELS3 ... hold the labels beyond 255
        while len(out) < n and self._param(group, f"LABELS{k}") is not None:
            out += [str(s).strip() for s in self._param(group, f"LABELS{k}")]
            k += 1
        out = out[:n]
        return out + [f"{group.lower()}{i}" for i in range(len(out), n)]  # unlabelled channels

    def _rate(self, topic: str) -> float:
        h = self.c3d["header"]["points" if topic == "points" else "analogs"]
        return float(h["frame_rate"])

    def _first_frame0(self) -> int:
        """0-based index of the first stored frame in capture frames (header first_frame)."""
        start = self._param("TRIAL", "ACTUAL_START_FIELD")
        if start is not None and len(start) >= 2:
            low, high = (int(v) & 0xFFFF for v in start[:2])  # two unsigned 16-bit words
            if low + (high << 16) > 0:
                return low + (high << 16) - 1
        return int(self.c3d["header"]["points"]["first_frame"])

    def _point_units(self, labels: list[str]) -> dict[str, str]:
        default = self._param("POINT", "UNITS")
        base = str(default[0]).strip() if default else ""
        units = dict.fromkeys(labels, base) if base else {}
        for group, unit_param in _TYPE_GROUPS.items():
            members = self._param("POINT", group)
            u = self._param("POINT", unit_param)
            if not members or not u:
                continue
            for m in members:
                if str(m).strip() in units or str(m).strip() in labels:
                    units[str(m).strip()] = str(u[0]).strip()
        return units

    def _analog_units(self, labels: list[str]) -> dict[str, str]:
        u = self._param("ANALOG", "UNITS") or []
        return {lab: str(v).strip() for lab, v in zip(labels, u, strict=False) if str(v).strip()}

    def _events(self) -> dict[str, NDArray[np.int64]]:
        """Every event in the EVENT group: name -> sorted int64 ns from the first stored frame."""
        times = self._param("EVENT", "TIMES")
        labels = self._param("EVENT", "LABELS")
        if times is None or labels is None:
            return {}
        used = self._param("EVENT", "USED")
        n = int(used[0]) if used is not None and len(used) else len(labels)
        contexts = self._param("EVENT", "CONTEXTS") or [""] * n
        t = (
            np.asarray(times, dtype=np.float64).reshape(2, -1)
            if np.size(times)
            else np.zeros((2, 0))
        )
        offset_ns = round(self._first_frame0() * 1e9 / self._rate("points"))
        out: dict[str, list[int]] = {}
        for i in range(min(n, len(labels), t.shape[1])):
            ctx = str(contexts[i]).strip() if i < len(contexts) else ""
            name = f"{ctx} {str(labels[i]).strip()}".strip()
            sec = _f32_seconds(t[0, i]) * 60.0 + _f32_seconds(t[1, i])
            out.setdefault(name, []).append(round(sec * 1e9) - offset_ns)
        return {k: np.sort(np.asarray(v, dtype=np.int64)) for k, v in out.items()}

    def _metadata(self) -> dict[str, Any]:
        md: dict[str, Any] = {
            "point_rate_hz": self._rate("points"),
            "analog_rate_hz": self._rate("analogs"),
            "first_frame": self._first_frame0() + 1,
            "frames": int(self.c3d["data"]["points"].shape[2]),
        }
        p = self.c3d["parameters"]
        if "PROCESSING" in p:
            proc: dict[str, float] = {}
            for name in p["PROCESSING"]:
                if name == "__METADATA__":
                    continue
                v = p["PROCESSING"][name]["value"]
                if isinstance(v, np.ndarray) and v.size and v.dtype.kind in "iuf":
                    proc[name] = _f32_seconds(float(v.reshape(-1)[0]))
            if proc:
                md["processing"] = proc
            mass = proc.get("Bodymass", proc.get("BodyMass"))
            if mass is not None and mass > 0:
                md["mass_kg"] = mass
            height = proc.get("Height")
            if height is not None and height > 0:
                md["height_m"] = height / 1000.0 if height > 3.0 else height  # Vicon: mm
        names = self._param("SUBJECTS", "NAMES")
        if names:
            subj = [str(s).strip() for s in names if str(s).strip()]
            if subj:
                md["subject"] = subj[0] if len(subj) == 1 else subj
        soft = self._param("MANUFACTURER", "SOFTWARE")
        if soft:
            ver = self._param("MANUFACTURER", "VERSION_LABEL")
            md["software"] = " ".join(
                [str(soft[0]).strip()] + ([str(ver[0]).strip()] if ver else [])
            )
        return md

    # ------------------------------------------------------------------ addressing
    def _resolve(self, topic: str, label: str, problems: Problems, what: str) -> int | None:
        labels = self._labels(topic)
        if topic not in self._index_cache:
            self._index_cache[topic] = {lab: i for i, lab in reversed(list(enumerate(labels)))}
        if label in self._index_cache[topic]:
            return self._index_cache[topic][label]
        prefixed = [i for i, lab in enumerate(labels) if lab.split(":", 1)[-1] == label]
        if len(prefixed) == 1:  # SUBJECTS:USES_PREFIXES ("SI02:RKneeAngles")
            return prefixed[0]
        problems.add(
            f"{self.path}: {what}: no {topic[:-1]} label {label!r} in {topic} "
            f"(labels: {closest(label, labels)})"
        )
        return None

    def _plan(
        self, refs: list[tuple[str, str, str, str | None]], problems: Problems
    ) -> list[tuple[str, int, int | None]]:
        plan = []
        for what, topic, fld, key in refs:
            if key is not None:
                problems.add(f"{self.path}: {what}: 'key' is for JointState messages, not C3D")
            if topic not in _TOPICS:
                hint = (
                    '; events belong in [events] with topic = "events"' if topic == "events" else ""
                )
                problems.add(
                    f"{self.path}: {what}: topic {topic!r} does not exist in a C3D file "
                    f"(topics: points, analogs){hint}"
                )
                continue
            label, comp = parse_index(fld)
            if topic == "points":
                if comp is None or comp > 2:
                    problems.add(
                        f"{self.path}: {what}: a point needs its component: "
                        f"{label}[0], {label}[1] or {label}[2]"
                    )
                    continue
            elif comp is not None and label not in self._labels("analogs"):
                label = fld  # analog labels may themselves end in "[n]"
                comp = None
            i = self._resolve(topic, label, problems, what)
            if i is not None:
                plan.append((topic, i, comp))
        return plan

    def _values(self, topic: str, i: int, comp: int | None) -> NDArray[np.float64]:
        data = self.c3d["data"][topic]
        if topic == "points":
            assert comp is not None
            return np.ascontiguousarray(data[comp, i, :], dtype=np.float64)
        return np.ascontiguousarray(data[0, i, :], dtype=np.float64)

    def _times(self, topic: str) -> NDArray[np.int64]:
        n = int(self.c3d["data"][topic].shape[-1])
        return samples_to_ns(np.arange(n, dtype=np.int64), self._rate(topic))

    # ------------------------------------------------------------------ protocol
    def _read(
        self,
        fields: list[FieldRef] | None = None,
        *,
        time: TimeSpec | None = None,
        events: list[EventSpec] | tuple[EventSpec, ...] = (),
    ) -> Recording:
        """Read point components / analog channels and the requested events (all when none)."""
        if fields is None:
            fields = [
                FieldRef("points", f"{lab}[{c}]")
                for lab in self._labels("points")
                for c in range(3)
            ] + [FieldRef("analogs", lab) for lab in self._labels("analogs")]
        problems = Problems()
        plan = self._plan([(str(f), f.topic, f.field, f.key) for f in fields], problems)
        file_events = self._events()
        flag_plan: dict[str, tuple[str, int, int | None]] = {}
        for e in events:
            what = f"[events] {e.name}"
            if e.split_by is not None:
                names = sorted(file_events)
                problems.add(
                    f"{self.path}: {what}: split_by: C3D events carry their side in their name "
                    f"already; map one entry per event instead (events: "
                    f"{', '.join(names) if names else 'none'})"
                )
            elif e.kind == "time":
                if e.topic != "events":
                    problems.add(
                        f'{self.path}: {what}: C3D events live in topic "events", got {e.topic!r}'
                    )
                elif e.field not in file_events:
                    names = sorted(file_events)
                    problems.add(
                        f"{self.path}: {what}: no event {e.field!r} in the EVENT group "
                        f"(events: {', '.join(names) if names else 'none'})"
                    )
            elif e.kind == "flag":
                p = self._plan([(what, e.topic, e.field, None)], problems)
                if p:
                    flag_plan[e.name] = p[0]
            else:
                problems.add(f"{self.path}: {what}: kind {e.kind!r} is not one of time, flag")
        problems.raise_mapping()
        warnings: list[str] = []
        if time is not None:
            warnings.append(
                f"{self.path}: [time] ignored: a C3D trial carries its own time base "
                "(point and analog rates from the first frame)"
            )
        p_units = self._point_units(self._labels("points"))
        a_units = self._analog_units(self._labels("analogs"))
        t_cache = {
            t: self._times(t) for t in {p[0] for p in plan} | {p[0] for p in flag_plan.values()}
        }
        series: dict[FieldRef, Series] = {}
        for ref, (topic, i, comp) in zip(fields, plan, strict=True):
            label = self._labels(topic)[i]
            series[ref] = Series(
                t_log_ns=t_cache[topic],
                values=self._values(topic, i, comp),
                unit=(p_units if topic == "points" else a_units).get(label),
            )
        if events:
            found: dict[str, NDArray[np.int64]] = {}
            for e in events:
                if e.kind == "time":
                    found[e.name] = file_events[e.field]
                else:
                    topic, i, comp = flag_plan[e.name]
                    found[e.name] = rising_edges_ns(self._values(topic, i, comp), t_cache[topic])
        else:
            found = file_events
        return Recording(
            path=self.path,
            format=self.format,
            series=series,
            events=found,
            metadata=self._metadata(),
            warnings=warnings,
        )

    def inspect(self) -> Inspection:
        """Points, analogs (with force-plate channels) and events, with rates, units, metadata."""
        c = self.c3d
        p_labels = self._labels("points")
        a_labels = self._labels("analogs")
        p_units = self._point_units(p_labels)
        a_units = self._analog_units(a_labels)
        pts = c["data"]["points"]
        frames = int(pts.shape[2])
        p_times = self._times("points")
        p_notes = [
            'address a component as { topic = "points", field = "LABEL[0]" } (0..2: x, y, z; '
            "Plug-in-Gait angles: flexion/extension, ab/adduction, rotation)",
        ]
        for group in _TYPE_GROUPS:
            members = self._param("POINT", group)
            if members:
                p_notes.append(f"{group.lower()}: {', '.join(str(m).strip() for m in members)}")
        if frames:
            missing = np.isnan(pts[:3]).any(axis=0).sum(axis=1)
            gaps = [f"{lab} ({int(m)})" for lab, m in zip(p_labels, missing, strict=True) if m]
            if gaps:
                p_notes.append(f"frames with missing data (NaN): {', '.join(gaps)}")
        streams = [
            StreamInfo(
                name="points",
                type="c3d points",
                count=frames,
                fields=[f"{lab}[{k}]" for lab in p_labels for k in range(3)],
                rate_hz=self._rate("points"),
                start_ns=0 if frames else None,
                end_ns=int(p_times[-1]) if frames else None,
                units={
                    f"{lab}[{k}]": p_units[lab]
                    for lab in p_labels
                    if lab in p_units
                    for k in range(3)
                },
                notes=p_notes,
            )
        ]
        ana = c["data"]["analogs"]
        n_a = int(ana.shape[2]) if ana.ndim == 3 else 0
        a_notes = ['address a channel as { topic = "analogs", field = "LABEL" }']
        if frames and n_a:
            a_notes.append(
                f"{n_a // frames} analog samples per point frame: kept at "
                f"{self._rate('analogs'):g} Hz, "
                "resampled onto the dataset fps by the alignment"
            )
        chan = self._param("FORCE_PLATFORM", "CHANNEL")
        if chan is not None and np.size(chan):
            ch = np.asarray(chan).reshape(np.shape(chan))
            types = self._param("FORCE_PLATFORM", "TYPE")
            for plate in range(ch.shape[1]):
                names = [a_labels[int(k) - 1] for k in ch[:, plate] if 0 < int(k) <= len(a_labels)]
                kind = (
                    f" (type {int(types[plate])})"
                    if types is not None and plate < len(types)
                    else ""
                )
                a_notes.append(f"force plate {plate + 1}{kind}: {', '.join(names)}")
        if n_a:
            a_times = self._times("analogs")
            streams.append(
                StreamInfo(
                    name="analogs",
                    type="c3d analogs",
                    count=n_a,
                    fields=list(a_labels),
                    rate_hz=self._rate("analogs"),
                    start_ns=0,
                    end_ns=int(a_times[-1]),
                    units=a_units,
                    notes=a_notes,
                )
            )
        ev = self._events()
        if ev:
            all_t = np.concatenate(list(ev.values()))
            streams.append(
                StreamInfo(
                    name="events",
                    type="c3d events",
                    count=int(all_t.size),
                    fields=sorted(ev),
                    start_ns=int(all_t.min()),
                    end_ns=int(all_t.max()),
                    notes=[
                        'declare as [events] name = { topic = "events", field = "<event name>" }; '
                        "times are from the first stored frame",
                    ],
                )
            )
        return Inspection(
            path=self.path,
            format=self.format,
            streams=streams,
            events={k: int(v.size) for k, v in ev.items()},
            metadata=self._metadata(),
        )

    def close(self) -> None:
        self._c3d = None
        self._label_cache.clear()
        self._index_cache.clear()


def open(path: Path, *, msg_dir: Path | None = None) -> C3DReader:
    """Open a C3D trial (``msg_dir`` is ignored). The file is read on first use."""
    return C3DReader(Path(path), msg_dir=msg_dir)
