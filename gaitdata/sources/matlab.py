"""MATLAB ``.mat`` files (v4/v5/v7 via scipy, v7.3 via h5py) -> :class:`Recording`.

Addressing. ``topic`` is the struct path (``"ControllerOutputs"``, ``"Sensors.LoadCell"``,
``"trials[2]"`` for element 2 (0-based) of a struct array or of a cell of structs, ``""`` for
top-level arrays) and ``field`` the array inside it. Arrays of MATLAB shape N×1, 1×N or (N,)
are one series (``field = "knee"``); an N×k array gives k series ``knee[0]`` … ``knee[k-1]``
(column j). When the time base has N samples and the array is k×N (k ≠ N), the rows are the
channels instead (``knee[j]`` = row j). Arrays with three or more non-singleton dimensions,
text, cells and scalars are listed by ``inspect`` but are not series. Values keep the file's
class: double → float64, int32 → int32, logical → bool in v7.3 (v5 files store logicals as
uint8 0/1, which scipy cannot tell apart).

Time base (mapping ``[time]``; every value converted once to int64 ns, ``round(t * 1e9)`` for
seconds)::

    [time]
    topic = "ControllerOutputs"   # struct holding the time vector
    field = "time_out"
    unit = "s"                    # s | ms | us | ns
    [time.per_topic]              # structs logged on their own clock (optional)
    "Sensors" = "t"               # struct path -> its time array (same unit); covers sub-structs
    # or, without any time vector: rate_hz = 500.0 (time = sample index / rate)

Every mapped array must have as many samples as its time base: an array of another length under
the file-level base is an error unless ``[time.per_topic]`` names a time array for its struct
(or an enclosing struct). A struct with a time-like field of its own that is *not* named in
``per_topic`` but happens to match the file-level length is read on the file-level base with a
warning. When the time struct also logs a sample period (``dt``, ``Ts``, ``sample_period`` …) or
rate (``fs``, ``sample_rate`` …) that disagrees with the time vector's median step by more than
1 %, the timestamps win and ``inspect`` (and the read warnings) say so.

The time array may also be one column of a logger matrix (``field = "data[0]"``).
Scalars, short vectors (≤ 16 values) and text go into ``Recording.metadata`` under
``parameters`` / ``text`` (keyed by ``struct.array``), so constant settings reach the episode
metadata.

Without ``[time]`` (``gait inspect``, ``read_recording``) each struct's own time-like field
(``t``, ``time``, ``time_*``, ``*_time`` …, searched in the struct and then its parents) is used
in the unit its name states (``time_ms`` → ms), else seconds, with a warning. Events:
``kind = "flag"`` arrays (nonzero is true) give their rising edges on the array's time base.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import MappingError, SourceError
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
    TIME_UNITS_NS,
    NoSalvageReader,
    Problems,
    closest,
    estimate_rate_hz,
    guess_time_unit,
    is_time_like,
    parse_index,
    rising_edges_ns,
    samples_to_ns,
    time_to_ns,
)
from gaitdata.sources._lab_mattree import MatArray, MatTree, load_tree

__all__ = ["MatReader", "open"]

_PERIOD_NAMES = {"dt", "ts", "t_s", "sample_period", "sampling_period", "sample_time", "period"}
_RATE_NAMES = {"fs", "sample_rate", "sampling_rate", "srate", "rate", "rate_hz", "fs_hz"}
_UNIT_FIELD_RE = re.compile(r"^(?P<name>.+?)_?(unit|units|Unit|Units)$")
_MAX_LISTED_COLUMNS = 64
_MAX_PARAMETER_VALUES = 16
_MAX_PARAMETERS = 1000
"""Episode-metadata entries (scalars, short vectors, text) kept from one MAT file."""


def _struct_parts(path: str) -> list[str]:
    """``"trials[2].Sensors"`` -> ``["trials[2]", "Sensors"]``; ``""`` -> ``[]``."""
    return [p for p in path.split(".") if p]


def _common_struct(topics: list[str]) -> str:
    """The deepest struct path enclosing every one of ``topics`` (``""``: the top level)."""
    parts = [_struct_parts(t) for t in topics]
    common: list[str] = []
    for level in zip(*parts, strict=False):
        if len(set(level)) != 1:
            break
        common.append(level[0])
    return ".".join(common)


def _parent(path: str) -> str:
    """The struct path above ``path`` (``""`` for a top-level struct)."""
    return path.rsplit(".", 1)[0] if "." in path else ""


def _ancestors(path: str) -> set[str]:
    """The struct paths above ``path``, the top level ``""`` included (not ``path`` itself)."""
    parts = _struct_parts(path)
    return {".".join(parts[:k]) for k in range(len(parts))}


def _q(s: str) -> str:
    """A TOML basic string."""
    return json.dumps(s)


def _dims(shape: tuple[int, ...]) -> str:
    return "×".join(str(s) for s in shape) if shape else "scalar"


def _non_singleton(shape: tuple[int, ...]) -> list[int]:
    return [s for s in shape if s != 1]


class _Layout:
    """How a numeric array becomes series: ``n`` samples, ``k`` channels (0 = one vector)."""

    def __init__(self, a: MatArray, n_time: int | None) -> None:
        self.kind = "none"
        self.n = 0
        self.k = 0
        self.axis = 0
        if not a.numeric:
            self.kind = a.mclass if a.mclass in ("char", "cell") else "none"
            if 0 in a.shape:
                self.kind = "empty"
            return
        big = _non_singleton(a.shape)
        if len(big) == 0:
            self.kind = "scalar"
        elif len(big) == 1:
            self.kind, self.n = "vector", big[0]
        elif len(big) == 2 and len(a.shape) == 2:
            r, c = a.shape
            self.kind = "matrix"
            if n_time is not None and c == n_time and r != n_time:
                self.axis, self.n, self.k = 1, c, r
            else:
                self.axis, self.n, self.k = 0, r, c
        else:
            self.kind = "nd"


class MatReader(NoSalvageReader):
    """Reader for MATLAB ``.mat`` files; see the module docstring for addressing and time."""

    format_label = "MATLAB"

    def __init__(self, path: Path, *, msg_dir: Path | None = None) -> None:
        self.path = Path(path)
        self.format = "mat"
        self._tree: MatTree | None = None
        self._columns: dict[tuple[str, str], MatArray] = {}
        self._loaded: dict[int, NDArray[Any]] = {}

    @property
    def tree(self) -> MatTree:
        if self._tree is None:
            self._tree = load_tree(self.path)
        return self._tree

    # ----------------------------------------------------------------- lookup helpers
    def _where(self, topic: str, field: str) -> str:
        return f"{self.path}: {topic}:{field}" if topic else f"{self.path}: {field}"

    def _structs_listing(self, topic: str) -> str:
        return closest(topic, [s or '""' for s in self.tree.structs])

    def _find(
        self, topic: str, name: str, problems: Problems, what: str, field: str | None = None
    ) -> MatArray | None:
        """The array ``name`` of struct ``topic`` (``field``: the mapped field, index included,
        for the hint when a struct path was written into it)."""
        tree = self.tree
        hint = self._split_hint(topic, field if field is not None else name)
        if topic not in tree.structs:
            problems.add(
                f"{self.path}: {what}: no struct {topic!r} "
                f"(structs: {self._structs_listing(topic)}){hint}"
            )
            return None
        leaf = tree.leaf(topic, name)
        if leaf is None:
            # a damaged file's names may hold newlines: shown quoted, the problem stays one line
            names = [a.name if a.name.isprintable() else repr(a.name) for a in tree.structs[topic]]
            problems.add(
                f"{self.path}: {what}: struct {topic or '(top level)'} has no array {name!r} "
                f"(arrays: {closest(name, names) if names else 'none'}){hint}"
            )
        return leaf

    def _split_hint(self, topic: str, name: str) -> str:
        """For a struct path written into ``field`` (``field = "data.enc.knee"``): what to write."""
        full = f"{topic}.{name}" if topic else name
        if "." not in name or "." not in full:
            return ""
        struct, array = full.rsplit(".", 1)
        base = parse_index(array)[0]
        if struct in self.tree.structs and self.tree.leaf(struct, base) is not None:
            return f"; write topic = {_q(struct)}, field = {_q(array)}"
        return ""

    def _find_time(self, topic: str, field: str, problems: Problems, what: str) -> MatArray | None:
        """A time array: a vector, or one column ``name[j]`` of an N×k matrix (logger tables)."""
        if self.tree.leaf(topic, field) is None:
            base, idx = parse_index(field)
            m = self.tree.leaf(topic, base) if idx is not None else None
            if m is not None and idx is not None:
                lay = _Layout(m, None)
                if lay.kind == "matrix" and idx < lay.k:
                    key = (topic, field)
                    if key not in self._columns:
                        j, axis = idx, lay.axis

                        def column(m: MatArray = m) -> NDArray[Any]:
                            arr = np.asarray(m.loader())
                            return arr[:, j] if axis == 0 else arr[j, :]

                        self._columns[key] = MatArray(topic, field, (lay.n, 1), m.mclass, column)
                    return self._columns[key]
        return self._find(topic, field, problems, what)

    def _ancestors(self, topic: str) -> list[str]:
        """``topic`` and its enclosing struct paths, innermost first (``a.b[1].c`` → …, ``""``)."""
        out = [topic]
        t = topic
        while t:
            cut = max(t.rfind("."), t.rfind("["))
            t = t[:cut] if cut > 0 else ""
            out.append(t)
        return out

    def _own_time_field(self, topic: str) -> tuple[str, MatArray] | None:
        """The nearest time-like numeric vector in ``topic`` or an enclosing struct."""
        for s in self._ancestors(topic):
            for a in self.tree.structs.get(s, []):
                if a.numeric and is_time_like(a.name) and _Layout(a, None).kind == "vector":
                    return s, a
        return None

    # ----------------------------------------------------------------- time bases
    def _time_source(
        self, topic: str, time: TimeSpec | None, problems: Problems
    ) -> tuple[str, MatArray | None, str]:
        """(description, time array or None for rate-only, unit) for series in ``topic``."""
        if time is None:
            own = self._own_time_field(topic)
            if own is None:
                problems.add(
                    f"{self.path}: struct {topic or '(top level)'} has no time-like array and no "
                    "[time] is given: declare [time] topic, field and unit (or rate_hz)"
                )
                return "", None, "s"
            return own[1].where, own[1], guess_time_unit(own[1].name)
        for s in self._ancestors(topic):
            if s in time.per_topic:
                name = time.per_topic[s]
                pa = self._find_time(s, name, problems, f"[time.per_topic] {s!r}")
                return (pa.where if pa else f"{s}.{name}"), pa, time.unit
        if time.field:
            fa = self._find_time(time.topic, time.field, problems, "[time]")
            return (fa.where if fa else f"{time.topic}.{time.field}"), fa, time.unit
        if time.rate_hz is None:
            problems.add(
                f"{self.path}: struct {topic or '(top level)'} has no time base: [time] names "
                f"only per_topic structs ({', '.join(time.per_topic)}); add it to per_topic"
            )
            return "", None, time.unit
        return f"rate {time.rate_hz} Hz", None, time.unit

    def _time_ns(
        self, desc: str, a: MatArray | None, unit: str, time: TimeSpec | None, n: int
    ) -> NDArray[np.int64]:
        if a is None:
            assert time is not None and time.rate_hz is not None
            return samples_to_ns(np.arange(n, dtype=np.int64), float(time.rate_hz))
        values = np.asarray(a.loader()).reshape(-1)
        if time is not None and time.rate_hz is not None and not time.per_topic.get(a.struct):
            return samples_to_ns(values, float(time.rate_hz))
        return time_to_ns(values, unit, f"{self.path}: {desc}")

    def _check_time_spec(self, time: TimeSpec | None, problems: Problems) -> None:
        if time is None:
            return
        if time.unit not in TIME_UNITS_NS:
            problems.add(
                f"{self.path}: [time] unit {time.unit!r} is not one of {', '.join(TIME_UNITS_NS)}"
            )
        if time.rate_hz is not None and not (time.rate_hz > 0 and np.isfinite(time.rate_hz)):
            problems.add(f"{self.path}: [time] rate_hz must be positive, got {time.rate_hz}")
        if not time.field and time.rate_hz is None and not time.per_topic:
            problems.add(f"{self.path}: [time] needs topic and field (or rate_hz)")
        checks = []
        if time.field:
            checks.append(("[time]", time.topic, time.field))
        checks += [(f"[time.per_topic] {s!r}", s, f) for s, f in time.per_topic.items()]
        for what, topic, name in checks:
            a = self._find_time(topic, name, problems, what)
            if a is not None and _Layout(a, None).kind != "vector":
                problems.add(
                    f"{self.path}: {what}: {a.where} is {a.mclass} {_dims(a.shape)}, "
                    "expected a numeric vector of timestamps"
                )

    # ----------------------------------------------------------------- planning
    def _plan(
        self,
        refs: list[tuple[str, str, str, str | None]],
        time: TimeSpec | None,
        problems: Problems,
    ) -> list[tuple[str, MatArray, int | None, str, MatArray | None, str, int]]:
        """Validate every request; returns (what, array, index, tdesc, tarray, unit, n)."""
        plan = []
        for what, topic, fld, key in refs:
            if key is not None:
                problems.add(
                    f"{self.path}: {what}: 'key' is for JointState messages, not MAT files"
                )
            if fld.endswith("[i]"):  # copied from `gait inspect` output: [i] is a placeholder
                problems.add(
                    f"{self.path}: {what}: [i] stands for a column index; write "
                    f"{fld[:-3]}[0], {fld[:-3]}[1], ... (one dimension each)"
                )
                continue
            name, idx = parse_index(fld)
            a = self._find(topic, name, problems, what, fld)
            if a is None:
                continue
            tdesc, ta, unit = self._time_source(topic, time, problems)
            n_time = _Layout(ta, None).n if ta is not None else None
            lay = _Layout(a, n_time)
            if lay.kind in ("vector", "matrix"):
                if lay.kind == "vector" and idx is not None:
                    problems.add(
                        f"{self.path}: {what}: {a.where} is a vector ({_dims(a.shape)}); "
                        f"use field = {name!r} without [{idx}]"
                    )
                    continue
                if lay.kind == "matrix" and (idx is None or idx >= lay.k):
                    problems.add(
                        f"{self.path}: {what}: {a.where} is {_dims(a.shape)} "
                        f"({lay.n} samples × {lay.k} channels); "
                        f"address a channel as {name}[0] … {name}[{lay.k - 1}]"
                    )
                    continue
            else:
                series = [
                    b.name for b in self.tree.structs.get(topic, [])
                    if _Layout(b, None).kind in ("vector", "matrix")
                ]
                listed = ", ".join(series) if series else "none"
                problems.add(
                    f"{self.path}: {what}: {a.where} is {lay.kind} ({a.mclass} {_dims(a.shape)}), "
                    f"not a time series; map a numeric array of {topic or '(top level)'} "
                    f"(series: {listed}); text and scalars reach the episode metadata"
                )
                continue
            if n_time is not None and lay.n != n_time:
                hint = self._own_time_field(topic)
                suggestion = (
                    f"per_topic = {{ {_q(hint[0])} = {_q(hint[1].name)} }}"
                    if hint is not None and hint[1] is not ta
                    else f'per_topic = {{ {_q(topic)} = "<time array of {topic}>" }}'
                )
                if lay.n <= _MAX_PARAMETER_VALUES < n_time:
                    problems.add(
                        f"{self.path}: {what}: {a.where} has {lay.n} values against {n_time} "
                        f"samples of its time base {tdesc}: a parameter, not a time series "
                        "(its values are kept in the episode metadata under 'parameters')"
                    )
                    continue
                if ta is not None and ta.struct == topic:
                    problems.add(
                        f"{self.path}: {what}: {a.where} has {lay.n} samples but the time "
                        f"vector of its own struct, {tdesc}, has {n_time}: the file is "
                        "inconsistent (a truncated log?); fix the arrays' lengths in the file"
                    )
                    continue
                problems.add(
                    f"{self.path}: {what}: {a.where} has {lay.n} samples but its time base "
                    f"{tdesc} has {n_time}; arrays of unequal length cannot share one time base: "
                    "name the time array of that struct in the mapping's [time] table, "
                    f"e.g. {suggestion}"
                )
                continue
            plan.append((what, a, idx, tdesc, ta, unit, lay.n))
        return plan

    def _values(self, a: MatArray, idx: int | None, n_time: int | None) -> NDArray[Any]:
        key = id(a)
        if key not in self._loaded:  # K[0], K[1], ... load K once
            self._loaded[key] = np.asarray(a.loader())
        arr = self._loaded[key]
        lay = _Layout(a, n_time)
        if lay.kind == "vector":
            return np.ascontiguousarray(arr.reshape(-1))
        assert idx is not None
        col = arr[:, idx] if lay.axis == 0 else arr[idx, :]
        return np.ascontiguousarray(col)

    # ----------------------------------------------------------------- protocol
    def _read(
        self,
        fields: list[FieldRef] | None = None,
        *,
        time: TimeSpec | None = None,
        events: list[EventSpec] | tuple[EventSpec, ...] = (),
    ) -> Recording:
        """Read ``fields`` (every numeric series with a time base when ``None``).

        Every request is validated first; all problems are raised together as one
        :class:`MappingError` before any array is loaded.
        """
        tree = self.tree
        problems = Problems()
        warnings: list[str] = []
        self._check_time_spec(time, problems)
        if fields is None:
            fields = self._all_fields(time)
        refs = [(str(f), f.topic, f.field, f.key) for f in fields]
        tevents = [e for e in events if e.kind == "time"]
        events = [e for e in events if e.kind != "time"]
        tplan = self._plan_event_times(tevents, problems)
        erefs: list[tuple[str, str, str, str | None]] = [
            (f"[events] {e.name}", e.topic, e.field, None) for e in events
        ]
        plan = self._plan(refs, time, problems)
        eplan = self._plan(erefs, time, problems)
        problems.raise_mapping()
        if time is None:
            warnings.append(
                f"{self.path}: no [time] given; each struct uses its own time-like array "
                "(unit from its name, else s)"
            )
        cache: dict[str, NDArray[np.int64]] = {}

        def times(tdesc: str, ta: MatArray | None, unit: str, n: int) -> NDArray[np.int64]:
            key = f"{tdesc}|{n}"
            if key not in cache:
                cache[key] = self._time_ns(tdesc, ta, unit, time, n)
            return cache[key]

        series: dict[FieldRef, Series] = {}
        units = self._units()
        for ref, (_, a, idx, tdesc, ta, unit, n) in zip(fields, plan, strict=True):
            n_time = _Layout(ta, None).n if ta is not None else None
            series[ref] = Series(
                t_log_ns=times(tdesc, ta, unit, n),
                values=self._values(a, idx, n_time),
                unit=units.get((a.struct, a.name)),
            )
        found: dict[str, NDArray[np.int64]] = {}
        labels: dict[str, NDArray[np.str_]] = {}
        for e, a in zip(tevents, tplan, strict=True):
            v = np.asarray(a.loader(), dtype=np.float64).reshape(-1)
            unit = e.unit or (time.unit if time is not None else guess_time_unit(a.name))
            keep = np.isfinite(v)
            t_ev = (samples_to_ns(v[keep], e.rate_hz) if e.rate_hz is not None
                    else time_to_ns(v[keep], unit, f"{self.path}: {a.where}"))
            if e.split_by is None:
                found[e.name] = np.sort(t_ev)
                continue
            lab = self._event_labels(e, a, v.size, problems)
            if lab is not None:
                order = np.argsort(t_ev, kind="stable")
                found[e.name] = t_ev[order]
                labels[e.name] = lab[keep][order]
        problems.raise_mapping()
        for e, (_, a, idx, tdesc, ta, unit, n) in zip(events, eplan, strict=True):
            n_time = _Layout(ta, None).n if ta is not None else None
            t_flag = times(tdesc, ta, unit, n)
            found[e.name] = rising_edges_ns(self._values(a, idx, n_time), t_flag)
            if found[e.name].size and t_flag.size and found[e.name][0] == t_flag[0]:
                warnings.append(
                    f"{self.path}: [events] {e.name}: {a.where} is already true at the first "
                    "sample; counted as an event there"
                )
        scope = [f.topic for f in fields] + [e.topic for e in (*tevents, *events)]
        params_meta = self._parameters(scope)
        params_note = params_meta.get("parameters_truncated")
        if params_note:
            warnings.append(
                f"{self.path}: episode metadata: kept {params_note['kept']} of "
                f"{params_note['of']} scalars / short vectors / texts (the first ones in file "
                "order; see parameters_truncated)"
            )
        if time is not None and time.field:
            warnings += self._own_clock_warnings(plan, time)
            warnings += self._period_notes(time.topic, time.field, time.unit)
        self._loaded.clear()
        return Recording(
            path=self.path,
            format=self.format,
            series=series,
            events=found,
            event_labels=labels,
            metadata={"mat_version": tree.version, **params_meta},
            warnings=warnings,
        )

    def _event_labels(
        self, e: EventSpec, times: MatArray, n: int, problems: Problems
    ) -> NDArray[np.str_] | None:
        """The ``split_by`` array beside a time event's vector: one label per event time (a cell
        array of text, a char matrix of one row per event, or numbers), as text."""
        assert e.split_by is not None
        what = f"[events] {e.name}: split_by"
        a = self._find(e.topic, e.split_by, problems, what)
        if a is None:
            return None
        if a.cellstr is not None:
            out = [c.strip() for c in a.cellstr]
        elif a.text is not None and n == 1:
            out = [a.text.strip()]
        elif a.text is not None and len(a.text) == n:  # "LRLR": one character per event
            out = list(a.text)
        elif a.numeric:
            vals = np.asarray(a.loader(), dtype=np.float64).reshape(-1)
            out = [str(int(x)) if np.isfinite(x) and float(x).is_integer() else repr(float(x))
                   for x in vals.tolist()]
        else:
            problems.add(f"{self.path}: {what}: {a.where} is {a.mclass} {_dims(a.shape)}; "
                         "expected one label per event (text cells, characters or numbers)")
            return None
        if len(out) != n:
            problems.add(
                f"{self.path}: {what}: {a.where} holds {len(out)} label(s) for the {n} event "
                f"time(s) of {times.where}; split_by needs one label per event"
            )
            return None
        return np.asarray(out, dtype=np.str_)

    def _plan_event_times(self, events: list[EventSpec], problems: Problems) -> list[MatArray]:
        """``kind = "time"`` events: each a numeric vector (or scalar, or empty) of event times in
        the ``[time]`` unit, on the file's time base (NaN entries, MATLAB's padding, are
        skipped)."""
        out: list[MatArray] = []
        for e in events:
            what = f"[events] {e.name}"
            a = self._find(e.topic, e.field, problems, what)
            if a is None:
                continue
            kind = _Layout(a, None).kind
            if kind not in ("vector", "scalar", "empty") or not (a.numeric or kind == "empty"):
                problems.add(
                    f"{self.path}: {what}: {a.where} is {a.mclass} {_dims(a.shape)}; kind = "
                    '"time" needs a numeric vector of event times (kind = "flag" for a per-sample '
                    "flag)"
                )
                continue
            if kind != "empty":
                v = np.asarray(a.loader()).reshape(-1)
                flags = a.mclass == "logical" or (v.size >= 3 and np.isin(v, (0, 1)).all())
                if flags:
                    problems.add(
                        f"{self.path}: {what}: kind 'time' but {a.where} holds only 0/1 values "
                        f"({a.mclass} {_dims(a.shape)}): a per-sample flag, not event times; use "
                        'kind = "flag"'
                    )
                    continue
            out.append(a)
        return out

    def _parameters(self, topics: list[str] | None = None) -> dict[str, Any]:
        """Scalars, short vectors (≤ 16 values) and text of the episode's own struct, for the
        episode metadata: ``{"parameters": {"ControllerOutputs.dt": 0.002, ...}, "text":
        {"subject_id": "TF03"}}``.

        The episode's struct (:meth:`_episode_scope`) is the struct enclosing every mapped
        ``topics`` that has siblings of its kind — other trials (``Trial2`` beside ``Trial1``,
        ``trials[2]`` beside ``trials[0]``); the whole file when there are none. Its arrays and
        those of its sub-structs are taken, and of the structs above it only their own leaves
        (file-level values such as a subject mass) — never another trial's. At most
        :data:`_MAX_PARAMETERS` entries; when there are more, ``"parameters_truncated"`` says
        how many were kept of how many.
        """
        root = self._episode_scope(topics or [])
        above = _ancestors(root)
        params: dict[str, Any] = {}
        text: dict[str, str] = {}
        total = 0
        for struct, arrays in self.tree.structs.items():
            inside = root == "" or struct == root or struct.startswith(root + ".") or \
                struct.startswith(root + "[")
            if not inside and struct not in above:
                continue
            for a in arrays:
                is_text = a.text is not None
                if not is_text and not (
                    a.numeric and 0 < int(np.prod(a.shape)) <= _MAX_PARAMETER_VALUES
                ):
                    continue
                total += 1
                if len(params) + len(text) >= _MAX_PARAMETERS:
                    continue
                if a.text is not None:
                    text[a.where] = a.text
                else:
                    v = np.asarray(a.loader()).reshape(-1)
                    params[a.where] = v[0].item() if v.size == 1 else v.tolist()
        out: dict[str, Any] = {}
        if params:
            out["parameters"] = params
        if text:
            out["text"] = text
        if root:
            out["parameters_scope"] = root
        if total > len(params) + len(text):
            out["parameters_truncated"] = {"kept": len(params) + len(text), "of": total}
        return out

    def _episode_scope(self, topics: list[str]) -> str:
        """The struct of one trial that holds every mapped topic, ``""`` (the whole file) when
        no struct on their common path has a sibling of its kind: from the innermost outwards,
        the first struct whose parent holds another struct with (at least half) the same
        names, or another element of the same struct array."""
        parts = _struct_parts(_common_struct(topics))
        structs = self.tree.structs
        for k in range(len(parts), 0, -1):
            me = ".".join(parts[:k])
            parent = ".".join(parts[: k - 1])
            siblings = [s for s in structs if s != me and _parent(s) == parent]
            mine = self._names(me)
            for sib in siblings:
                if parse_index(sib)[0] == parse_index(me)[0] != me:
                    return me  # trials[2] beside trials[0]
                other = self._names(sib)
                if mine and other and len(mine & other) * 2 >= len(mine | other):
                    return me
        return ""

    def _names(self, struct: str) -> set[str]:
        """The leaf and sub-struct names of ``struct`` (indexes stripped): what a trial has."""
        out = {a.name for a in self.tree.structs.get(struct, [])}
        out |= {parse_index(s.rsplit(".", 1)[-1])[0] for s in self.tree.structs
                if _parent(s) == struct and s != struct}
        return out

    def _all_fields(self, time: TimeSpec | None) -> list[FieldRef]:
        out: list[FieldRef] = []
        for s, arrays in self.tree.structs.items():
            probe = Problems()
            _, ta, _ = self._time_source(s, time, probe)
            if probe:
                continue
            n_time = _Layout(ta, None).n if ta is not None else None
            for a in arrays:
                lay = _Layout(a, n_time)
                if n_time is not None and lay.n != n_time:
                    continue
                if lay.kind == "vector":
                    out.append(FieldRef(s, a.name))
                elif lay.kind == "matrix":
                    out += [FieldRef(s, f"{a.name}[{j}]") for j in range(lay.k)]
        return out

    def _own_clock_warnings(
        self,
        plan: list[tuple[str, MatArray, int | None, str, MatArray | None, str, int]],
        time: TimeSpec,
    ) -> list[str]:
        out = []
        seen: set[str] = set()
        for _, a, _, _, ta, _, _ in plan:
            s = a.struct
            if s in seen or ta is None or ta.struct == s:
                continue
            seen.add(s)
            own = self._own_time_field(s)
            if own is not None and own[1] is not ta and own[0] != ta.struct:
                out.append(
                    f"{self.path}: struct {s!r} has its own time-like array {own[1].where!r} but "
                    f"is read on {ta.where!r} (same length); add per_topic = {{ {_q(own[0])} = "
                    f"{_q(own[1].name)} }} to [time] if it is logged on its own clock"
                )
        return out

    def _period_notes(self, topic: str, field: str, unit: str) -> list[str]:
        """Notes where a logged sample period/rate in ``topic`` disagrees with the time vector."""
        a = self._find_time(topic, field, Problems(), "[time]")
        if a is None or _Layout(a, None).kind != "vector":
            return []
        try:
            t_ns = time_to_ns(np.asarray(a.loader()).reshape(-1), unit, a.where)
        except (SourceError, MappingError):
            return []
        rate = estimate_rate_hz(t_ns)  # median positive step; None with < 2 distinct stamps
        if rate is None:
            return []
        step_s = 1.0 / rate
        out = []
        for p in self.tree.structs.get(topic, []):
            kind = _Layout(p, None).kind if p.numeric else "none"
            if kind not in ("scalar", "vector"):
                continue
            raw = np.asarray(p.loader(), dtype=np.float64).reshape(-1)
            raw = raw[np.isfinite(raw) & (raw > 0)]
            if raw.size == 0:
                continue
            v = float(np.median(raw))  # a per-sample dt / rate array: its median, like a scalar
            each = "" if kind == "scalar" else f" (median of {raw.size} per-sample values)"
            low = p.name.lower()
            if low in _PERIOD_NAMES and v > 0:
                # a period in the time vector's unit or in seconds
                candidates = [v * TIME_UNITS_NS.get(unit, 1) / 1e9, v]
                label = f"sample period {p.where} = {v:g}{each}"
            elif low in _RATE_NAMES and v > 0:
                candidates = [1.0 / v]
                label = f"sample rate {p.where} = {v:g} Hz{each}"
            else:
                continue
            if all(abs(c - step_s) > 0.01 * step_s for c in candidates):
                out.append(
                    f"{self.path}: logged {label} disagrees with the time vector {a.where} "
                    f"(median step {step_s * 1e3:.6g} ms, {1.0 / step_s:.6g} Hz): "
                    "the timestamps win"
                )
        return out

    def _units(self) -> dict[tuple[str, str], str]:
        """Units the file states: a text field ``<name>_unit(s)`` or a sub-struct ``units``."""
        out: dict[tuple[str, str], str] = {}
        tree = self.tree
        for s, arrays in tree.structs.items():
            names = {a.name for a in arrays}
            for a in arrays:
                if a.text is None:
                    continue
                m = _UNIT_FIELD_RE.match(a.name)
                if m and m.group("name") in names:
                    out[(s, m.group("name"))] = a.text.strip()
            for sub in ("units", "Units", "unit", "Unit"):
                for a in tree.structs.get(f"{s}.{sub}" if s else sub, []):
                    if a.text is not None and a.name in names:
                        out[(s, a.name)] = a.text.strip()
        return out

    def inspect(self) -> Inspection:
        """Every struct path with its arrays: shape, class, samples, time base, rate, units."""
        tree = self.tree
        units = self._units()
        streams: list[StreamInfo] = []
        for s, arrays in tree.structs.items():
            own = self._own_time_field(s)
            ta = own[1] if own is not None else None
            n_time = _Layout(ta, None).n if ta is not None else None
            fields: list[str] = []
            notes: list[str] = []
            lengths: list[int] = []
            ranges: dict[str, tuple[float, float]] = {}
            for a in arrays:
                lay = _Layout(a, n_time)
                desc = f"{a.name}: {a.mclass} {_dims(a.shape)}"
                if lay.kind in ("vector", "matrix"):
                    ranges.update(_ranges(a, lay))
                if lay.kind == "vector":
                    fields.append(a.name)
                    lengths.append(lay.n)
                    desc += f" -> {lay.n} samples"
                    if a is ta:
                        desc += " (time-like)"
                elif lay.kind == "matrix":
                    lengths.append(lay.n)
                    orient = "columns" if lay.axis == 0 else "rows (k×N, transposed)"
                    desc += f" -> {lay.n} samples × {lay.k} channels in {orient}"
                    if lay.k <= _MAX_LISTED_COLUMNS:
                        fields += [f"{a.name}[{j}]" for j in range(lay.k)]
                    else:
                        fields.append(f"{a.name}[0..{lay.k - 1}]")
                    heads = self._colheaders(s, lay.k)
                    if heads:
                        desc += "; columns: " + ", ".join(f"[{j}] {h}" for j, h in enumerate(heads))
                elif lay.kind == "scalar":
                    v = np.asarray(a.loader()).reshape(-1)[0].item()
                    desc = f"{a.name} = {v!r} ({a.mclass} scalar, not a series)"
                elif a.text is not None:
                    desc = f"{a.name} = {a.text!r} (text)"
                elif a.cellstr is not None:
                    desc += f" (cell of text: {', '.join(a.cellstr[:12])})"
                else:
                    desc += f" ({lay.kind}, not a series)"
                if (s, a.name) in units:
                    desc += f" [{units[(s, a.name)]}]"
                notes.append(desc)
            if not arrays:
                continue
            rate = start = end = None
            count = max(set(lengths), key=lengths.count) if lengths else 0
            if ta is not None:
                tu = guess_time_unit(ta.name)
                try:
                    t_ns = time_to_ns(np.asarray(ta.loader()).reshape(-1), tu, ta.where)
                except (SourceError, MappingError):
                    t_ns = None
                if t_ns is not None and t_ns.size:
                    rate = estimate_rate_hz(t_ns)
                    start, end = int(t_ns.min()), int(t_ns.max())
                    count = int(t_ns.size)
                    where = "this struct" if ta.struct == s else f"enclosing struct {ta.struct!r}"
                    hint = ""
                    if rate is not None and not 1.0 <= rate <= 100_000.0:
                        hint = f" ({rate:g} Hz if {tu}: check the unit)"
                    notes.insert(
                        0,
                        f"time base: {ta.where} in {where}, read as {tu}{hint}: "
                        f"[time] topic = {_q(ta.struct)}, field = {_q(ta.name)}, unit = {_q(tu)}",
                    )
                    if ta.struct == s:
                        notes += [
                            n.split(": ", 1)[1] for n in self._period_notes(ta.struct, ta.name, tu)
                        ]
            if not lengths:
                rate = start = end = None
                count = 0
            if len(set(lengths)) > 1:
                notes.append(
                    "arrays of different lengths "
                    f"({', '.join(str(n) for n in sorted(set(lengths)))}): "
                    "each needs a time base of its own length"
                )
            streams.append(
                StreamInfo(
                    name=s,
                    type=f"MATLAB {tree.kinds.get(s, 'struct')} (v{tree.version})"
                    if s
                    else f"MATLAB variables (v{tree.version})",
                    count=count,
                    fields=fields,
                    rate_hz=rate,
                    start_ns=start,
                    end_ns=end,
                    units={a: u for (st, a), u in units.items() if st == s},
                    notes=notes,
                    ranges=ranges,
                )
            )
        clocks: dict[str, str] = {}
        for s in tree.structs:
            own = self._own_time_field(s)
            if own is not None:
                clocks.setdefault(own[0], own[1].name)
        top_notes: list[str] = []
        if len(clocks) > 1:
            first, *others = clocks
            per = ", ".join(f"{_q(o)} = {_q(clocks[o])}" for o in others)
            top_notes.append(
                f"{len(clocks)} structs have their own time vector "
                f"({', '.join(f'{k}.{v}' for k, v in clocks.items())}): use one as [time] and "
                f"name the others in [time] per_topic, e.g. [time] topic = {_q(first)}, "
                f'field = {_q(clocks[first])}, unit = "s", per_topic = {{ {per} }}'
            )
        return Inspection(
            path=self.path,
            format=self.format,
            streams=streams,
            metadata={"mat_version": tree.version, "header": tree.header},
            notes=[
                *top_notes,
                *tree.notes,
                'address an array as { topic = "<struct path>", field = "<array>" }',
            ],
        )

    def _colheaders(self, s: str, k: int) -> list[str] | None:
        for a in self.tree.structs.get(s, []):
            if a.cellstr is not None and len(a.cellstr) == k:
                return a.cellstr
        return None

    def close(self) -> None:
        tree = self._tree
        if tree is not None and hasattr(tree, "_h5"):
            tree._h5.close()
        self._tree = None


def _ranges(a: MatArray, lay: _Layout) -> dict[str, tuple[float, float]]:
    """(min, max) of the finite values of a vector, or of each channel of a matrix."""
    try:
        arr = np.asarray(a.loader(), dtype=np.float64)
    except (TypeError, ValueError):
        return {}
    out: dict[str, tuple[float, float]] = {}
    if lay.kind == "vector":
        cols = {a.name: arr.reshape(-1)}
    else:
        cols = {
            f"{a.name}[{j}]": (arr[:, j] if lay.axis == 0 else arr[j, :])
            for j in range(min(lay.k, _MAX_LISTED_COLUMNS))
        }
    for name, v in cols.items():
        f = v[np.isfinite(v)]
        if f.size:
            out[name] = (float(f.min()), float(f.max()))
    return out


def open(path: Path, *, msg_dir: Path | None = None) -> MatReader:
    """Open a MAT file (``msg_dir`` is ignored). The structure is read on first use."""
    return MatReader(Path(path), msg_dir=msg_dir)
