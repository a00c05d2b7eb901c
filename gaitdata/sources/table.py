"""CSV / TSV / TXT / Parquet tables -> :class:`~gaitdata.recording.Recording`.

A table is one stream, addressed with ``topic = ""``; ``field`` is the column label.
Delimiters: ``,`` for ``.csv`` (``;`` when the header line has semicolons and no comma; numbers
with a decimal comma, ``0,5``, are then read as such), tab for ``.tsv``; for ``.txt`` the first
of tab, ``;`` and ``,`` that occurs equally often in the first lines, else runs of blanks (aligned
text exports).

Header rule (text files). The first row is a header unless every cell in it is a number (then the
columns are named ``col0``, ``col1``, ...). Every following row in which *no* cell parses as a
number is a further header row (at most 4 header rows in all); the first row with a number starts
the data. A header row whose first cell is ``unit`` or ``units``, or whose every cell is a unit
(``s``, ``ms``, ``[deg]``, ``N``, ``-`` ...; a second "units" header row of device exports), holds
the column units (``-`` = none) and is not part of the labels. The other header rows are joined
per column with ``"."`` after blank cells of the upper rows are filled from the left (merged-cell
exports), so the gaitmap IMU file's
``sensor``/``axis`` rows give ``left_sensor.acc_x``; its first column (the pandas index,
header cells ``sensor``/``axis``) becomes ``sensor.axis``. Repeated labels get ``#2``, ``#3``.
Units also come from a label suffix ``name (unit)`` or ``name [unit]``. Parquet files written
from a pandas frame with MultiIndex columns get the same ``"."``-joined labels.

Time base (mapping ``[time]``, ``topic = ""``)::

    [time]
    field = "time"        # the time column ...
    unit = "s"            # s | ms | us | ns
    # or, for files without a time column (gaitmap):
    rate_hz = 204.8       # time = row number / rate_hz; with field set, field is a sample counter

Without a ``[time]`` a column named like a time (``t``, ``time``, ``time_s``, ``timestamp`` ...)
is used (unit from a ``_ms``/``_us``/``_ns`` suffix or a unit header, else seconds) and a warning
says so. Events: ``kind = "flag"`` columns (nonzero is true) give their rising edges;
``kind = "time"`` columns hold event times (empty / NaN cells: no event; unit ``[events] unit``,
else the ``[time]`` unit, else s; or sample numbers with ``[events] rate_hz``), and
``split_by = "<column>"`` reads the label of each event from that column (text or numbers) in
the same row.
Values keep the column dtype (int64, float64, bool); float text is parsed exactly (round trip).
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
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
    NoSalvageReader,
    Problems,
    closest,
    estimate_rate_hz,
    guess_time_unit,
    is_time_like,
    rising_edges_ns,
    samples_to_ns,
    time_to_ns,
    unix_time_unit,
)

__all__ = ["TableReader", "open"]

_MAX_HEADER_ROWS = 4
_DECIMAL_COMMA = re.compile(r"^[-+]?\d+,\d+(?:[eE][-+]?\d+)?$")
"""A number written with a decimal comma: ``0,01``, ``-12,5e-3``."""
_UNIT_SUFFIX_RE = re.compile(r"^\s*(?P<name>.*?)\s*[\(\[](?P<unit>[^\)\]]+)[\)\]]\s*$")


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return cell.strip() != ""


@dataclass
class _Header:
    rows: int  # number of header rows to skip
    labels: list[str]
    units: dict[str, str]
    note: str


_KNOWN_UNITS = frozenset({
    "s", "ms", "us", "µs", "ns", "min", "hz", "khz",
    "deg", "°", "rad", "rad/s", "deg/s", "°/s", "rad/s^2", "rad/s2", "deg/s^2", "deg/s2", "rpm",
    "n", "kn", "nm", "n.m", "n·m", "n*m", "nm/kg", "n/kg", "n/bw", "%bw", "w", "w/kg",
    "v", "mv", "uv", "µv", "ma", "m", "mm", "cm", "m/s", "mm/s", "m/s^2", "m/s2", "mm/s^2",
    "g", "kg", "pa", "kpa", "bar", "%", "-", "1", "count", "counts", "bool", "ticks", "bit",
    "sec", "secs", "seconds", "msec", "degree", "degrees", "radians", "n-m", "%gc", "a.u.", "au",
})
_TIME_UNIT_ALIASES = {"sec": "s", "secs": "s", "seconds": "s", "msec": "ms", "µs": "us"}
"""Spellings of time units in unit rows, normalised to the ``[time] unit`` names."""
"""Unit strings (compared lower-case) that mark a header row as a units row."""


def _strip_brackets(cell: str) -> str:
    """``"[ms]"`` / ``"(ms)"`` -> ``"ms"``; other cells unchanged."""
    c = cell.strip()
    if len(c) > 2 and c[0] + c[-1] in ("[]", "()"):
        return c[1:-1].strip()
    return c


def _is_unit_row(cells: list[str]) -> bool:
    """True when every non-empty cell of a header row is a unit (``s``, ``[deg]``, ``N`` ...)
    and at least one of them is more than a placeholder (``-``, ``1``)."""
    units = [_strip_brackets(c).lower() for c in cells if c.strip()]
    return (
        bool(units)
        and all(u in _KNOWN_UNITS for u in units)
        and any(u not in ("-", "1") for u in units)
    )


def _flatten_header(header_rows: list[list[str]], width: int) -> tuple[list[str], dict[str, str]]:
    """Join header rows per column (see module docstring). Returns labels and units by label."""
    unit_row: list[str] | None = None
    unit_from = 1  # first column a unit row applies to (0 when the row has no "units" label)
    name_rows: list[list[str]] = []
    for i, row in enumerate(header_rows):
        cells = [c.strip() for c in row] + [""] * (width - len(row))
        if i > 0 and cells[0].lower() in ("unit", "units"):
            unit_row = cells
        elif i > 0 and unit_row is None and _is_unit_row(cells):
            unit_row, unit_from = [_strip_brackets(c) for c in cells], 0
            unit_row = [_TIME_UNIT_ALIASES.get(u.lower(), u) for u in unit_row]
        else:
            name_rows.append(cells)
    for r in name_rows[:-1]:  # forward-fill merged cells of the upper rows
        for j in range(1, width):
            if r[j] == "":
                r[j] = r[j - 1]
    labels: list[str] = []
    units: dict[str, str] = {}
    seen: dict[str, int] = {}
    for j in range(width):
        parts = [r[j] for r in name_rows if r[j] != "" and not r[j].startswith("Unnamed:")]
        label = ".".join(parts) if parts else f"col{j}"
        n = seen.get(label, 0) + 1
        seen[label] = n
        if n > 1:
            label = f"{label}#{n}"
        labels.append(label)
        if unit_row is not None and j >= unit_from and unit_row[j] not in ("", "-"):
            units[label] = unit_row[j]
        else:
            m = _UNIT_SUFFIX_RE.match(parts[-1]) if parts else None
            if m is not None:
                units[label] = m.group("unit").strip()
    return labels, units


class TableReader(NoSalvageReader):
    """Reader for ``.csv``, ``.tsv``, ``.txt`` (delimiter sniffed) and ``.parquet`` tables."""

    format_label = "table"

    def __init__(self, path: Path, *, msg_dir: Path | None = None) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        self.format = "parquet" if suffix == ".parquet" else suffix.lstrip(".") or "csv"
        self._frame: Any = None  # pandas.DataFrame, loaded on first use
        self._header: _Header | None = None
        self._notes: list[str] = []

    # ------------------------------------------------------------------ loading
    def _sep(self, sample: str) -> str:
        suffix = self.path.suffix.lower()
        if suffix == ".csv":
            # ";"-separated "CSV" (spreadsheet exports in decimal-comma locales): the header
            # line has semicolons and no comma
            head = next((ln for ln in sample.splitlines() if ln.strip()), "")
            return ";" if ";" in head and "," not in head else ","
        if suffix == ".tsv":
            return "\t"
        # .txt: the first of tab, ";" and "," that occurs equally often (> 0) in the first lines;
        # else runs of blanks when they split every line into the same number of cells
        lines = [ln for ln in sample.splitlines()[:6] if ln.strip()][:5]
        for cand in ("\t", ";", ","):
            counts = {ln.count(cand) for ln in lines}
            if len(counts) == 1 and counts.pop() > 0:
                return cand
        widths = {len(ln.split()) for ln in lines}
        if len(widths) == 1 and widths.pop() > 1:
            return " "
        return ","

    def _load(self) -> Any:
        if self._frame is not None:
            return self._frame
        import pandas as pd

        if not self.path.is_file():
            raise SourceError(f"{self.path}: no such file")
        if self.path.stat().st_size == 0:
            raise SourceError(f"{self.path}: empty file (0 bytes); expected a table with a header")
        if self.format == "parquet":
            self._frame, self._header = self._load_parquet()
            return self._frame
        try:
            with self.path.open("r", encoding="utf-8-sig", newline="") as fh:
                sample = fh.read(65536)
        except UnicodeDecodeError as err:
            raise SourceError(f"{self.path}: not a UTF-8 text table ({err})") from err
        sep = self._sep(sample)
        lines = sample.splitlines()
        if len(lines) > 1 and not sample.endswith(("\n", "\r")):
            lines = lines[:-1]  # the last line of the sample may be cut
        if sep == " ":  # whitespace-aligned text export: any run of blanks separates
            rows = [ln.split() for ln in lines[: _MAX_HEADER_ROWS + 1]]
        else:
            rows = list(csv.reader(lines[: _MAX_HEADER_ROWS + 1], delimiter=sep))
        rows = [r for r in rows if any(c.strip() for c in r)]
        if not rows:
            raise SourceError(f"{self.path}: no rows found")
        decimal = "."
        if sep == ";" and any(
            _DECIMAL_COMMA.match(c.strip()) for r in rows[1:] for c in r
        ):  # decimal commas ("0,01"): a number only with "," read as "."
            decimal = ","
            self._notes.append('decimal commas: numbers like "0,5" read as 0.5')
            rows = [
                [c.strip().replace(",", ".") if _DECIMAL_COMMA.match(c.strip()) else c for c in r]
                for r in rows
            ]
        width = max(len(r) for r in rows)
        if all(_is_number(c) for c in rows[0] if c.strip()):
            h = 0
            labels = [f"col{j}" for j in range(width)]
            units: dict[str, str] = {}
            note = "no header row (first row is numeric): columns are named col0, col1, ..."
        else:
            h = 1
            while h < min(len(rows), _MAX_HEADER_ROWS) and not any(_is_number(c) for c in rows[h]):
                h += 1
            labels, units = _flatten_header(rows[:h], width)
            unit_rows = sum(
                1 for r in rows[1:h]
                if (r and r[0].strip().lower() in ("unit", "units")) or _is_unit_row(r)
            )
            named = h - min(unit_rows, 1)
            note = (
                f"{named} header rows joined per column with '.'" if named > 1
                else "one header row"
            )
            if unit_rows:
                note += " + a units row"
        try:
            frame = pd.read_csv(
                self.path,
                sep=r"\s+" if sep == " " else sep,
                header=None,
                skiprows=h,
                names=labels,
                skip_blank_lines=True,
                encoding="utf-8-sig",
                decimal=decimal,
            )
        except (ValueError, pd.errors.ParserError) as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise SourceError(f"{self.path}: cannot parse the table: {first}") from err
        blank = frame.isna().all(axis=1)
        if blank.any():  # rows of bare delimiters (",,,,") that spreadsheet exports leave behind
            self._notes.append(f"{int(blank.sum())} empty rows (only delimiters) skipped")
            frame = frame[~blank].reset_index(drop=True)
        if len(frame) == 0:
            raise SourceError(f"{self.path}: the table has a header but no data rows")
        self._frame = frame
        self._header = _Header(rows=h, labels=labels, units=units, note=note)
        return frame

    def _load_parquet(self) -> tuple[Any, _Header]:
        import pandas as pd

        try:
            frame = pd.read_parquet(self.path)
        except Exception as err:  # pyarrow raises several unrelated types for damaged files
            raise SourceError(f"{self.path}: cannot read the Parquet file: {err}") from err
        if not isinstance(frame.index, pd.RangeIndex):
            frame = frame.reset_index()
        if isinstance(frame.columns, pd.MultiIndex):
            rows = [[str(c[k]) for c in frame.columns] for k in range(frame.columns.nlevels)]
            note = f"{frame.columns.nlevels} column levels joined with '.'"
        else:
            rows = [[str(c) for c in frame.columns]]
            note = "one header row"
        labels, units = _flatten_header(rows, len(frame.columns))
        frame.columns = labels
        return frame, _Header(rows=0, labels=labels, units=units, note=note)

    # ------------------------------------------------------------------ helpers
    def _numeric(self) -> list[str]:
        from pandas.api.types import is_bool_dtype, is_numeric_dtype

        frame = self._load()
        out = []
        for c in frame.columns:
            dt = frame[c].dtype
            if is_bool_dtype(dt) or is_numeric_dtype(dt):
                out.append(str(c))
        return out

    def _column(self, label: str) -> NDArray[Any]:
        col = self._load()[label]
        if isinstance(col.dtype, np.dtype):
            return np.asarray(col.to_numpy())
        # pandas extension dtypes (nullable Int64/boolean from Parquet): missing values -> NaN
        if col.isna().any():
            return np.asarray(col.to_numpy(dtype=np.float64, na_value=np.nan))
        return np.asarray(col.to_numpy(dtype=col.dtype.numpy_dtype))

    def _guess_time(self) -> tuple[str, str] | None:
        """The first numeric column named like a time (``time``, ``t_ms``, ``Header``, ``%time``,
        ``rosbagTimestamp``, ``header.stamp`` ...) and its unit: the header's, else the name's
        suffix, else — for a name without one whose values are a Unix time in ms / us / ns (ROS
        CSV dumps write ns) — that unit, else s."""
        assert self._header is not None
        for label in self._numeric():
            base = _UNIT_SUFFIX_RE.match(label)
            name = base.group("name") if base else label
            if is_time_like(name):
                unit = self._header.units.get(label)
                if unit not in ("s", "ms", "us", "ns"):
                    unit = guess_time_unit(name)
                    if unit == "s" and not name.lower().endswith("_s"):
                        unit = unix_time_unit(self._column(label)) or unit
                return label, unit
        return None

    def _time_base(self, time: TimeSpec | None, warnings: list[str]) -> NDArray[np.int64]:
        frame = self._load()
        n = len(frame)
        numeric = self._numeric()
        if time is None:
            guess = self._guess_time()
            if guess is None:
                raise MappingError(
                    f'{self.path}: no time base: declare [time] field = "<column>" and unit, '
                    "or [time] rate_hz = <Hz> for a table without a time column "
                    f"(columns: {closest('time', numeric)})"
                )
            label, unit = guess
            warnings.append(
                f"{self.path}: no [time] given; using column {label!r} as time in {unit}"
            )
            time = TimeSpec(topic="", field=label, unit=unit)
        problems = Problems()
        if time.topic != "":
            problems.add(
                f'{self.path}: [time] topic {time.topic!r}: a table has one stream, use topic = ""'
            )
        if time.rate_hz is not None and not (time.rate_hz > 0 and np.isfinite(time.rate_hz)):
            problems.add(
                f"{self.path}: [time] rate_hz must be a positive number, got {time.rate_hz}"
            )
        if time.field and time.field not in frame.columns:
            problems.add(
                f"{self.path}: [time] field {time.field!r}: no such column "
                f"(columns: {closest(time.field, numeric)})"
            )
        elif time.field and time.field not in numeric:
            problems.add(f"{self.path}: [time] field {time.field!r} holds text, not numbers")
        elif time.field and time.rate_hz is None:
            stated = self._header.units.get(time.field) if self._header is not None else None
            if stated in ("s", "ms", "us", "ns") and stated != time.unit:
                problems.add(
                    f"{self.path}: [time] field {time.field!r}: the file's header gives the unit "
                    f"{stated!r}, the mapping {time.unit!r} (the default when unit is omitted); "
                    f'set [time] unit = "{stated}"'
                )
        if not time.field and time.rate_hz is None:
            problems.add(f'{self.path}: [time] needs field = "<column>" or rate_hz = <Hz>')
        problems.raise_mapping()
        where = f"{self.path}: column {time.field!r}"
        if time.rate_hz is not None:
            counter = self._column(time.field) if time.field else np.arange(n, dtype=np.int64)
            if not np.all(np.isfinite(counter.astype(np.float64))):
                raise SourceError(f"{where}: sample counter has missing values")
            return samples_to_ns(counter, float(time.rate_hz))
        return time_to_ns(self._column(time.field), time.unit, where)

    # ------------------------------------------------------------------ protocol
    def inspect(self) -> Inspection:
        """One stream (``""``): every column with its dtype, length, units and the time base."""
        frame = self._load()
        assert self._header is not None
        numeric = self._numeric()
        text = [str(c) for c in frame.columns if str(c) not in numeric]
        notes = [self._header.note + '; address columns as { topic = "", field = "<label>" }']
        notes += self._notes
        by_dtype: dict[str, list[str]] = {}
        for c in numeric:
            by_dtype.setdefault(str(frame[c].dtype), []).append(c)
        for dt, cols in by_dtype.items():
            notes.append(f"{dt}: {', '.join(cols)}")
        if text:
            def values(c: str) -> str:
                seen = sorted(map(str, frame[c].dropna().unique()))
                return ", ".join(seen[:6]) + (f", ... ({len(seen)} values)" if len(seen) > 6
                                              else "")

            frame_text = ", ".join(f"{c} ({values(c)})" for c in text)
            notes.append(f"text columns (not features; labels for an event's split_by = "
                         f'"<column>"): {frame_text}')
        rate = start = end = None
        guess = self._guess_time()
        if guess is not None:
            label, unit = guess
            try:
                t = time_to_ns(self._column(label), unit, label)
            except (SourceError, MappingError):
                t = None
            if t is not None:
                rate = estimate_rate_hz(t)
                start, end = int(t.min()), int(t.max())
                notes.append(
                    f"time-like column {label!r} (read as {unit}): "
                    f'[time] topic = "", field = {label!r}, unit = {unit!r}'
                )
        else:
            for c in numeric:
                v = self._column(c)
                if np.issubdtype(v.dtype, np.integer) and v.size > 1 and np.all(np.diff(v) == 1):
                    notes.append(
                        f"column {c!r} counts samples {int(v[0])}, {int(v[0]) + 1}, ...: "
                        "no time column; declare [time] rate_hz = <Hz> (time = row / rate)"
                    )
                    break
            else:
                notes.append("no time column found: declare [time] field or rate_hz")
        stream = StreamInfo(
            name="",
            type=f"table ({self.format})",
            count=len(frame),
            fields=numeric,
            rate_hz=rate,
            start_ns=start,
            end_ns=end,
            units=dict(self._header.units),
            notes=notes,
        )
        return Inspection(
            path=self.path,
            format=self.format,
            streams=[stream],
            metadata={"rows": len(frame), "columns": len(frame.columns)},
        )

    def _check(
        self, fields: list[FieldRef], events: list[EventSpec] | tuple[EventSpec, ...]
    ) -> None:
        frame = self._load()
        numeric = self._numeric()
        problems = Problems()
        refs = [(str(f), f.topic, f.field, f.key) for f in fields]
        refs += [(f"[events] {e.name}", e.topic, e.field, None) for e in events]
        for what, topic, label, key in refs:
            if topic != "":
                problems.add(
                    f"{self.path}: {what}: topic {topic!r} does not exist in a table; "
                    'use topic = ""'
                )
            elif label not in frame.columns:
                problems.add(
                    f"{self.path}: {what}: no column {label!r} "
                    f"(columns: {closest(label, [str(c) for c in frame.columns])})"
                )
            elif label not in numeric:
                problems.add(f"{self.path}: {what}: column {label!r} holds text, not numbers")
            if key is not None:
                problems.add(f"{self.path}: {what}: 'key' is for JointState messages, not tables")
        for e in events:
            if e.split_by is None:
                continue
            if e.split_by not in frame.columns:
                problems.add(
                    f"{self.path}: [events] {e.name}: split_by: no column {e.split_by!r} "
                    f"(columns: {closest(e.split_by, [str(c) for c in frame.columns])})"
                )
        problems.raise_mapping()

    def _read(
        self,
        fields: list[FieldRef] | None = None,
        *,
        time: TimeSpec | None = None,
        events: list[EventSpec] | tuple[EventSpec, ...] = (),
    ) -> Recording:
        """Read ``fields`` (every numeric column when ``None``) on the ``[time]`` base."""
        self._load()
        assert self._header is not None
        if fields is None:
            fields = [FieldRef("", c) for c in self._numeric()]
        self._check(list(fields), events)
        warnings: list[str] = [f"{self.path}: {n}" for n in self._notes]
        t_ns = self._time_base(time, warnings)
        series = {
            ref: Series(
                t_log_ns=t_ns,
                values=self._column(ref.field),
                unit=self._header.units.get(ref.field),
            )
            for ref in fields
        }
        found: dict[str, NDArray[np.int64]] = {}
        labels: dict[str, NDArray[np.str_]] = {}
        for e in events:
            if e.kind == "flag":
                found[e.name] = rising_edges_ns(self._column(e.field), t_ns)
                continue
            v = self._column(e.field).astype(np.float64)
            keep = np.isfinite(v)  # rows without an event time (NaN / empty) carry no event
            unit = e.unit or (time.unit if time is not None else "s")
            found[e.name] = (
                samples_to_ns(v[keep], e.rate_hz) if e.rate_hz is not None
                else time_to_ns(v[keep], unit, f"{self.path}: [events] {e.name}")
            )
            if e.split_by is not None:
                labels[e.name] = _label_text(self._load()[e.split_by].to_numpy()[keep])
        return Recording(
            path=self.path,
            format=self.format,
            series=series,
            events=found,
            event_labels=labels,
            metadata={},
            warnings=warnings,
        )

    def close(self) -> None:
        self._frame = None


def _label_text(values: NDArray[Any]) -> NDArray[np.str_]:
    """Event labels as text, shape (E,): strings stripped, whole numbers without ``.0``
    (``1.0`` -> ``"1"``, as a TOML key ``1`` reads), missing values ``""``."""
    out = []
    for v in values.tolist():
        if isinstance(v, float):
            out.append("" if not np.isfinite(v) else str(int(v)) if v.is_integer() else repr(v))
        elif v is None:
            out.append("")
        else:
            out.append(str(v).strip())
    return np.asarray(out, dtype=np.str_)


def open(path: Path, *, msg_dir: Path | None = None) -> TableReader:
    """Open a table (``msg_dir`` is ignored). The file is parsed on first use."""
    return TableReader(Path(path), msg_dir=msg_dir)
