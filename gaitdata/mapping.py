"""The declarative TOML mapping: which recorded fields become which dataset features.

The mapping file is a contract shared by the tests, the recipes in ``datasets/`` and users::

    fps = 100                       # output frame rate, integer Hz (required)
    task = "treadmill walking"      # default: the first source file's stem
    robot_type = "knee_prosthesis"  # default: none
    license = "cc-by-4.0"           # optional: the dataset's licence (hub identifier), on its card
    source_license = "CC BY 4.0"    # optional: the recordings' licence, as their provider states it
    clock = "header"                # "header" (header stamp where present, else log time) | "log"
    episode_gap_s = 0.5             # optional: a longer gap in any mapped topic splits the episode

    [features."observation.state"]  # one table per feature; its dimensions in file order
    dtype = "float32"               # optional: float32 (default) | float64 | int64 | bool
    knee_angle = { topic = "/knee/joint_states", field = "position", key = "knee", unit = "rad" }
    load_z = { topic = "/load_cell", field = "wrench.force.z", scale = -1.0, unit = "N" }

    [features.action]
    stiffness = { topic = "/impedance", field = "data[0]", interp = "hold" }

    [time]                          # non-ROS files: the file-level time base
    topic = "ControllerOutputs"     # struct path ("" for a table)
    field = "time_out"              # the time array / column ...
    unit = "s"                      # s | ms | us | ns
    # rate_hz = 204.8               # ... or a fixed rate (field, if set, is a sample counter)
    # [time.per_topic]              # MATLAB structs on their own clock: struct = "time array"

    [events]                        # gait events: per-frame bool features + exact times
    heel_strike = { topic = "ControllerOutputs", field = "HS", kind = "flag" }   # kind: time | flag
    # time events: what the stored times count from, a shift, and a split by a label beside them
    toe_off = { topic = "Events", field = "TO", time_base = "start", offset_s = 0.0, unit = "s" }
    contact = { topic = "", field = "ic_s", split_by = "foot",
                labels = { L = "heel_strike_left", R = "heel_strike_right" } }

    [episode]                       # one episode from several files of one trial
    files = { plates = "{stem}_forces.csv" }  # beside each source; {stem}: its name sans suffix
    # then address their fields with topic = "@plates:<topic>" ("@plates:" for a table)

    [fsm]                           # a logged controller state: which code is which FSM phase
    feature = "observation.fsm_state"       # a mapped feature (or feature.dim)
    codes = { 1 = "STF", 2 = "STE", 3 = "SWF", 4 = "SWE", 0 = "none" }   # "none": no phase
    # any names, any number of phases: codes = { 0 = "stance", 1 = "swing" }

An event ``kind = "time"`` takes ``time_base`` = ``"column"`` (default: the file's own time
base, the ``[time]`` column), ``"start"`` (times from the recording's first sample) or ``"unix"``
(absolute Unix time; checked against the recording's clock), ``offset_s`` (added after) and
``unit`` (default the ``[time]`` unit). ``split_by`` names a label field beside the event times;
``labels`` maps each label to the event name it becomes (those names, not the entry's, become the
features ``events.<name>``; a label mapped to ``"none"`` is dropped, an unmapped one is an error).

A dimension is ``{ topic, field, key?, unit?, scale?, offset?, interp?, dtype? }``. ``interp``
is ``linear`` (default for float features), ``hold`` (default for int64 / bool features) or
``nearest``; ``scale`` and ``offset`` apply after interpolation (``value * scale + offset``) and
only to float features. All dimensions of a feature share one dtype.

Every problem of a mapping is reported at once in one :class:`~gaitdata.errors.MappingError`, one
line per problem, each naming the mapping file and the key path, e.g.::

    m.toml: features.action.stiffness.interp: "cubic" is not one of linear, hold, nearest
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitdata.errors import MappingError
from gaitdata.recording import EventSpec, FieldRef, TimeSpec

__all__ = [
    "CLOCKS",
    "DEFAULT_COLUMNS",
    "DTYPES",
    "EVENT_FEATURE_PREFIX",
    "EVENT_KINDS",
    "EVENT_TIME_BASES",
    "FILE_PREFIX",
    "FSM_NONE",
    "INTERPS",
    "TIME_SCALE",
    "TIME_UNITS",
    "DimSpec",
    "FeatureSpec",
    "FsmSpec",
    "Mapping",
    "key_path",
    "split_file_topic",
]

DTYPES: tuple[str, ...] = ("float32", "float64", "int64", "bool")
INTERPS: tuple[str, ...] = ("linear", "hold", "nearest")
CLOCKS: tuple[str, ...] = ("header", "log")
TIME_UNITS: tuple[str, ...] = ("s", "ms", "us", "ns")
EVENT_KINDS: tuple[str, ...] = ("time", "flag")
EVENT_TIME_BASES: tuple[str, ...] = ("column", "start", "unix")
"""What a time event's stored times count from (see the module docstring)."""
DEFAULT_COLUMNS: tuple[str, ...] = (
    "timestamp",
    "frame_index",
    "episode_index",
    "index",
    "task_index",
)
"""Columns the dataset writer adds itself; a mapped feature may not take these names."""
EVENT_FEATURE_PREFIX = "events."
"""Each declared event ``name`` becomes the per-frame bool feature ``events.<name>``."""

_TOP_KEYS = (
    "fps", "task", "robot_type", "clock", "episode_gap_s", "features", "time", "events", "fsm",
    "episode", "license", "source_license",
)
FILE_PREFIX = "@"
"""``topic = "@<name>:<topic>"`` addresses a topic of the ``[episode] files`` entry ``name``."""
_FSM_KEYS = ("feature", "codes")
FSM_NONE = "none"
"""The ``[fsm] codes`` name of a logged state that is no phase of the cycle (idle, fault)."""
_DIM_KEYS = ("topic", "field", "key", "unit", "scale", "offset", "interp", "dtype")
_TIME_KEYS = ("topic", "field", "unit", "rate_hz", "per_topic")
_EVENT_KEYS = (
    "topic", "field", "kind", "time_base", "offset_s", "unit", "rate_hz", "split_by", "labels"
)
_TIME_NAME_UNIT = re.compile(r"(?:^|_)(s|ms|us|ns)$", re.IGNORECASE)
"""A unit suffix of a time array's name: ``t_ms`` -> ms."""
TIME_SCALE = {"s": 1, "ms": 1_000, "us": 1_000_000, "ns": 1_000_000_000}
"""How many of each time unit make one second."""
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_-]*$")


def split_file_topic(topic: str) -> tuple[str | None, str]:
    """``"@plates:/imu"`` -> ``("plates", "/imu")``; a topic of the source itself -> ``(None,
    topic)``. See ``[episode] files``."""
    if topic.startswith(FILE_PREFIX) and ":" in topic:
        name, rest = topic[len(FILE_PREFIX):].split(":", 1)
        return name, rest
    return None, topic


def _key_path(*parts: str) -> str:
    """A TOML key path, quoting the parts that are not bare keys: ``features."a.b".x``."""
    return ".".join(p if _BARE_KEY.match(p) else '"' + p.replace('"', '\\"') + '"' for p in parts)


def key_path(*parts: str) -> str:
    """The TOML key path of a mapping entry, as error messages show it:
    ``key_path("features", "observation.state", "knee")`` is ``features."observation.state".knee``.
    """
    return _key_path(*parts)


def _did_you_mean(key: str, allowed: tuple[str, ...]) -> str:
    """ ``' (did you mean "events"?)'`` for a near miss of an allowed key, else ``""``."""
    import difflib

    near = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    return f' (did you mean "{near[0]}"?)' if near else ""


def _one_of(value: object, allowed: tuple[str, ...]) -> str:
    return f"{_show(value)} is not one of {', '.join(allowed)}"


def _show(value: object) -> str:
    if isinstance(value, str):
        return '"' + value + '"'
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def _type_name(value: object) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return type(value).__name__


@dataclass(frozen=True)
class DimSpec:
    """One dimension of a feature: where its samples come from and how they are resampled.

    ``scale`` and ``offset`` are applied after interpolation: ``value * scale + offset`` (SI units
    are the user's choice of ``scale``; ``unit`` is only recorded in the feature metadata).
    """

    name: str
    ref: FieldRef
    interp: str
    dtype: str
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class FeatureSpec:
    """One dataset feature (a vector of ``len(dims)`` values per frame) and its dimensions."""

    name: str
    dtype: str
    dims: tuple[DimSpec, ...]

    @property
    def names(self) -> list[str]:
        """Dimension names in mapping-file order (the feature's ``names``)."""
        return [d.name for d in self.dims]

    @property
    def units(self) -> list[str | None]:
        """One unit per dimension (``None`` where the mapping gives none)."""
        return [d.unit for d in self.dims]

    @property
    def shape(self) -> tuple[int]:
        return (len(self.dims),)


@dataclass(frozen=True)
class FsmSpec:
    """The ``[fsm]`` section: the feature holding a logged controller state and its codes.

    ``codes`` maps each logged integer code to a phase name — any names, as many phases as the
    controller has (``{0 = "stance", 1 = "swing"}``; several codes may share a name) — or
    ``"none"`` (a state outside the cycle: standing, idle, fault). The phases' order is the order
    of their codes.
    """

    feature: str
    codes: tuple[tuple[int, str], ...]

    def as_dict(self) -> dict[int, str]:
        """``{code: phase name}``."""
        return dict(self.codes)


@dataclass(frozen=True)
class Mapping:
    """A validated mapping. Build it with :meth:`load` or :meth:`from_dict`, never by hand."""

    fps: int
    features: dict[str, FeatureSpec]
    task: str | None = None
    robot_type: str | None = None
    clock: str = "header"
    episode_gap_s: float | None = None
    time: TimeSpec | None = None
    events: tuple[EventSpec, ...] = ()
    fsm: FsmSpec | None = None
    episode_files: tuple[tuple[str, str], ...] = ()
    """``[episode] files``: (name, file pattern) of the other files of each source's trial."""
    license: str | None = None
    """The dataset's licence (a hub licence identifier), written on the dataset card."""
    source_license: str | None = None
    """The source recordings' licence as their provider states it (on the dataset card)."""
    source: str | None = field(default=None, compare=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(cls, path: str | Path) -> Mapping:
        """Parse and validate a mapping TOML file; :class:`MappingError` lists every problem."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError as err:
            raise MappingError(f"{p}: mapping file not found") from err
        except (OSError, UnicodeDecodeError) as err:
            raise MappingError(f"{p}: cannot read the mapping file ({err})") from err
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise MappingError(f"{p}: not valid TOML: {err}") from err
        return cls.from_dict(data, source=str(p))

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, source: str | None = None) -> Mapping:
        """Validate a mapping given as a dict (parsed TOML, or :meth:`to_dict` output)."""
        where = source if source is not None else "mapping"
        problems: list[str] = []

        def bad(path: tuple[str, ...], message: str) -> None:
            problems.append(f"{where}: {_key_path(*path)}: {message}")

        if not isinstance(d, dict):
            raise MappingError(f"{where}: expected a table of mapping keys, got {_type_name(d)}")
        for k in d:
            if k not in _TOP_KEYS:
                bad((k,), f"unknown key{_did_you_mean(k, _TOP_KEYS)}; expected one of "
                f"{', '.join(_TOP_KEYS)}")

        fps = _check_fps(d, bad)
        task = _opt_str(d, ("task",), bad, nonempty=True)
        robot_type = _opt_str(d, ("robot_type",), bad, nonempty=True)
        license_ = _opt_str(d, ("license",), bad, nonempty=True)
        source_license = _opt_str(d, ("source_license",), bad, nonempty=True)
        clock = d.get("clock", "header")
        if not isinstance(clock, str) or clock not in CLOCKS:
            bad(("clock",), _one_of(clock, CLOCKS))
            clock = "header"
        gap = _check_gap(d, bad)
        features = _check_features(d, bad)
        time = _check_time(d, bad)
        events = _check_events(d, bad)
        fsm = _check_fsm(d, features, bad)
        files = _check_episode(d, features, events, bad)

        if problems:
            raise MappingError(problems)
        assert fps is not None
        return cls(
            fps=fps,
            features=features,
            task=task,
            robot_type=robot_type,
            clock=clock,
            episode_gap_s=gap,
            time=time,
            events=tuple(events),
            fsm=fsm,
            episode_files=files,
            license=license_,
            source_license=source_license,
            source=source,
        )

    # ------------------------------------------------------------------ use
    def field_refs(self) -> list[FieldRef]:
        """Every mapped :class:`FieldRef` once, in mapping order (features, then dims)."""
        seen: dict[FieldRef, None] = {}
        for feat in self.features.values():
            for dim in feat.dims:
                seen.setdefault(dim.ref, None)
        return list(seen)

    def event_feature_names(self) -> list[str]:
        """The per-frame bool features the events become: ``events.<name>`` in mapping order."""
        return [EVENT_FEATURE_PREFIX + n for n in self.event_names()]

    def event_names(self) -> list[str]:
        """Every event name the dataset gets, in mapping order (a split entry gives its labels'
        names, see :attr:`~gaitdata.recording.EventSpec.outputs`)."""
        return [n for e in self.events for n in e.outputs]

    def companion_paths(self, source: str | Path) -> dict[str, Path]:
        """The ``[episode] files`` of one source: name -> path (beside the source, ``{stem}``
        replaced by the source's file name without its suffix)."""
        p = Path(source)
        return {name: p.parent / pattern.replace("{stem}", p.stem)
                for name, pattern in self.episode_files}

    def task_for(self, first_source: str | Path) -> str:
        """The task string: the mapping's ``task``, else the first source's file stem."""
        return self.task if self.task is not None else Path(first_source).stem

    def to_dict(self) -> dict[str, Any]:
        """A plain-JSON/TOML dict with every default made explicit; ``from_dict`` reads it back."""
        out: dict[str, Any] = {"fps": self.fps, "clock": self.clock}
        if self.task is not None:
            out["task"] = self.task
        if self.robot_type is not None:
            out["robot_type"] = self.robot_type
        if self.episode_gap_s is not None:
            out["episode_gap_s"] = self.episode_gap_s
        if self.license is not None:
            out["license"] = self.license
        if self.source_license is not None:
            out["source_license"] = self.source_license
        feats: dict[str, Any] = {}
        for name, feat in self.features.items():
            table: dict[str, Any] = {"dtype": feat.dtype}
            for dim in feat.dims:
                entry: dict[str, Any] = {"topic": dim.ref.topic, "field": dim.ref.field}
                if dim.ref.key is not None:
                    entry["key"] = dim.ref.key
                if dim.unit is not None:
                    entry["unit"] = dim.unit
                if feat.dtype.startswith("float"):
                    entry["scale"] = dim.scale
                    entry["offset"] = dim.offset
                entry["interp"] = dim.interp
                table[dim.name] = entry
            feats[name] = table
        out["features"] = feats
        if self.time is not None:
            t = self.time
            out["time"] = {"topic": t.topic, "field": t.field, "unit": t.unit}
            if t.rate_hz is not None:
                out["time"]["rate_hz"] = t.rate_hz
            if t.per_topic:
                out["time"]["per_topic"] = dict(t.per_topic)
        if self.events:
            out["events"] = {e.name: _event_dict(e) for e in self.events}
        if self.episode_files:
            out["episode"] = {"files": dict(self.episode_files)}
        if self.fsm is not None:
            out["fsm"] = {
                "feature": self.fsm.feature,
                "codes": {str(c): name for c, name in self.fsm.codes},
            }
        return out


def _event_dict(e: EventSpec) -> dict[str, Any]:
    """One ``[events]`` entry as a plain dict (the time keys only for time events)."""
    out: dict[str, Any] = {"topic": e.topic, "field": e.field, "kind": e.kind}
    if e.kind == "time":
        out["time_base"] = e.time_base
        out["offset_s"] = e.offset_s
        if e.unit is not None:
            out["unit"] = e.unit
    if e.rate_hz is not None:
        out["rate_hz"] = e.rate_hz
    if e.split_by is not None:
        out["split_by"] = e.split_by
        out["labels"] = dict(e.labels)
    return out


# ---------------------------------------------------------------------- validation helpers
_Bad = Callable[[tuple[str, ...], str], None]
"""Records one problem: (key path, message)."""


def _check_fps(d: dict[str, Any], bad: _Bad) -> int | None:
    if "fps" not in d:
        bad(("fps",), "missing; the output frame rate is required, e.g. fps = 100")
        return None
    fps = d["fps"]
    if isinstance(fps, bool) or not isinstance(fps, int):
        hint = f"; use fps = {int(fps)}" if isinstance(fps, float) and fps.is_integer() else ""
        bad(("fps",), f"{_show(fps)} is not an integer frame rate in Hz (LeRobot needs it){hint}")
        return None
    if fps <= 0:
        bad(("fps",), f"{fps} is not a positive frame rate in Hz")
        return None
    return fps


def _opt_str(d: dict[str, Any], path: tuple[str, ...], bad: _Bad, *, nonempty: bool) -> str | None:
    key = path[-1]
    if key not in d:
        return None
    v = d[key]
    if not isinstance(v, str):
        bad(path, f"expected a string, got {_type_name(v)} {_show(v)}")
        return None
    if nonempty and not v.strip():
        bad(path, "must not be empty")
        return None
    return v


def _finite_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(float(v))


def _check_gap(d: dict[str, Any], bad: _Bad) -> float | None:
    if "episode_gap_s" not in d:
        return None
    v = d["episode_gap_s"]
    if not _finite_number(v) or float(v) <= 0.0:
        bad(("episode_gap_s",), f"{_show(v)} is not a positive number of seconds")
        return None
    return float(v)


def _check_features(d: dict[str, Any], bad: _Bad) -> dict[str, FeatureSpec]:
    feats_in = d.get("features")
    if feats_in is None:
        bad(("features",), 'missing; declare at least one [features."<name>"] table')
        return {}
    if not isinstance(feats_in, dict):
        bad(("features",), f'expected tables [features."<name>"], got {_type_name(feats_in)}')
        return {}
    if not feats_in:
        bad(("features",), 'is empty; declare at least one [features."<name>"] table')
    out: dict[str, FeatureSpec] = {}
    for fname, table in feats_in.items():
        spec = _check_feature(fname, table, bad)
        if spec is not None:
            out[fname] = spec
    return out


def _check_feature(fname: str, table: object, bad: _Bad) -> FeatureSpec | None:
    path = ("features", fname)
    ok = True
    if not fname.strip():
        bad(path, "a feature name must not be empty")
        ok = False
    elif "/" in fname or fname != fname.strip():
        bad(path, "a feature name may not contain '/' or start/end with whitespace (LeRobot rule)")
        ok = False
    elif fname in DEFAULT_COLUMNS:
        bad(path, f"{_show(fname)} is a column the dataset writer adds itself; choose another name")
        ok = False
    elif fname.startswith(EVENT_FEATURE_PREFIX) or fname == "events":
        bad(path, 'names starting with "events." are reserved for the [events] section')
        ok = False
    if not isinstance(table, dict):
        bad(path, f"expected a table of dimensions, got {_type_name(table)}")
        return None

    feat_dtype: str | None = None
    if "dtype" in table:
        v = table["dtype"]
        if isinstance(v, str) and v in DTYPES:
            feat_dtype = v
        else:
            bad((*path, "dtype"), _one_of(v, DTYPES))
            ok = False

    nested = [
        k for k, v in table.items()
        if isinstance(v, dict) and v and all(isinstance(x, dict) for x in v.values())
        and not set(v) & {"topic", "field"}
    ]
    for k in nested:  # [features.observation.state] parses as feature "observation", dim "state"
        dotted = f"{fname}.{k}"
        bad((*path, k), f'holds a table of dimensions, not one dimension: a feature name with '
            f'a dot must be quoted, write [features."{dotted}"]')
    if nested:
        return None
    raw_dims = [(k, v) for k, v in table.items() if k != "dtype"]
    if not raw_dims:
        bad(path, "has no dimensions; add e.g. knee_angle = { topic = ..., field = ... }")
        return None

    # First pass: the dtype each dimension asks for, to settle the feature dtype.
    dim_dtypes: dict[str, str] = {}
    for dname, entry in raw_dims:
        if isinstance(entry, dict) and "dtype" in entry:
            v = entry["dtype"]
            if isinstance(v, str) and v in DTYPES:
                dim_dtypes[dname] = v
            else:
                bad((*path, dname, "dtype"), _one_of(v, DTYPES))
                ok = False
    asked = sorted(set(dim_dtypes.values()))
    if feat_dtype is not None:
        for dname, dt in dim_dtypes.items():
            if dt != feat_dtype:
                bad(
                    (*path, dname, "dtype"),
                    f'"{dt}" differs from the feature dtype "{feat_dtype}"; all dimensions of a '
                    "feature share one dtype",
                )
                ok = False
        dtype = feat_dtype
    elif len(asked) > 1:
        listed = ", ".join(f"{n}={t}" for n, t in dim_dtypes.items())
        bad(path, f"dimensions ask for different dtypes ({listed}); a feature has one dtype")
        ok = False
        dtype = asked[0]
    else:
        dtype = asked[0] if asked else "float32"

    dims: list[DimSpec] = []
    for dname, entry in raw_dims:
        dim = _check_dim(path, dname, entry, dtype, bad)
        if dim is None:
            ok = False
        else:
            dims.append(dim)
    if not ok:
        return None
    return FeatureSpec(name=fname, dtype=dtype, dims=tuple(dims))


def _check_dim(
    path: tuple[str, ...], dname: str, entry: object, dtype: str, bad: _Bad
) -> DimSpec | None:
    p = (*path, dname)
    ok = True
    if not dname.strip() or dname != dname.strip() or "/" in dname:
        bad(p, "a dimension name must be non-empty, without '/' or surrounding whitespace")
        ok = False
    if not isinstance(entry, dict):
        hint = ""
        if dname in _DIM_KEYS:
            hint = (f"; {dname!r} belongs inside a dimension, e.g. knee_angle = {{ topic = ..., "
                    f"field = ..., {dname} = ... }} (only dtype may be set per feature)")
        bad(p, f"expected an inline table {{ topic = ..., field = ... }}, got "
            f"{_type_name(entry)}{hint}")
        return None
    for k in entry:
        if k not in _DIM_KEYS:
            bad((*p, k), f"unknown key{_did_you_mean(k, _DIM_KEYS)}; expected one of "
                f"{', '.join(_DIM_KEYS)}")
            ok = False
    topic = entry.get("topic")
    if topic is None:
        bad((*p, "topic"), 'missing; the topic / struct path holding the field ("" for a table)')
        ok = False
    elif not isinstance(topic, str):
        bad((*p, "topic"), f"expected a string, got {_type_name(topic)} {_show(topic)}")
        ok = False
    fld = entry.get("field")
    if fld is None:
        bad((*p, "field"), "missing; the field path inside the message, e.g. wrench.force.z")
        ok = False
    elif not isinstance(fld, str) or not fld.strip():
        bad((*p, "field"), f"expected a non-empty string, got {_type_name(fld)} {_show(fld)}")
        ok = False
    key = entry.get("key")
    if key is not None and (not isinstance(key, str) or not key):
        bad((*p, "key"), f"expected a non-empty string, got {_type_name(key)} {_show(key)}")
        ok = False
    unit = entry.get("unit")
    if unit is not None and not isinstance(unit, str):
        bad((*p, "unit"), f"expected a string, got {_type_name(unit)} {_show(unit)}")
        ok = False
    is_float = dtype.startswith("float")
    scale, offset = 1.0, 0.0
    for name in ("scale", "offset"):
        if name not in entry:
            continue
        v = entry[name]
        if not _finite_number(v):
            bad((*p, name), f"{_show(v)} is not a finite number")
            ok = False
        elif not is_float:
            bad((*p, name), f"applies to float features only; this feature is {dtype}")
            ok = False
        elif name == "scale":
            scale = float(v)
        else:
            offset = float(v)
    default_interp = "linear" if is_float else "hold"
    interp = entry.get("interp", default_interp)
    if not isinstance(interp, str) or interp not in INTERPS:
        bad((*p, "interp"), _one_of(interp, INTERPS))
        ok = False
    elif interp == "linear" and not is_float:
        bad((*p, "interp"), f'"linear" cannot be used for a {dtype} feature; use hold or nearest')
        ok = False
    if not ok:
        return None
    assert isinstance(topic, str) and isinstance(fld, str)
    return DimSpec(
        name=dname,
        ref=FieldRef(topic=topic, field=fld, key=key),
        interp=interp,
        dtype=dtype,
        unit=unit,
        scale=scale,
        offset=offset,
    )


def _check_time(d: dict[str, Any], bad: _Bad) -> TimeSpec | None:
    if "time" not in d:
        return None
    t = d["time"]
    if not isinstance(t, dict):
        bad(("time",), f"expected a table {{ topic, field, unit }}, got {_type_name(t)}")
        return None
    ok = True
    for k in t:
        if k not in _TIME_KEYS:
            bad(("time", k), f"unknown key{_did_you_mean(k, _TIME_KEYS)}; expected one of "
                f"{', '.join(_TIME_KEYS)}")
            ok = False
    topic, fld, unit = t.get("topic", ""), t.get("field", ""), t.get("unit", "s")
    rate = t.get("rate_hz")
    per_topic = t.get("per_topic", {})
    if not isinstance(topic, str):
        bad(("time", "topic"), f'expected a string (the struct path, "" for a table), got '
            f"{_type_name(topic)}")
        ok = False
    if not isinstance(fld, str):
        bad(("time", "field"), f"expected a string (the time array / column), got "
            f"{_type_name(fld)}")
        ok = False
    if not isinstance(unit, str) or unit not in TIME_UNITS:
        bad(("time", "unit"), _one_of(unit, TIME_UNITS))
        ok = False
    if rate is not None and (not _finite_number(rate) or float(rate) <= 0.0):
        bad(("time", "rate_hz"), f"{_show(rate)} is not a positive sample rate in Hz")
        ok = False
    if not isinstance(per_topic, dict) or not all(
        isinstance(k, str) and isinstance(v, str) and v for k, v in per_topic.items()
    ):
        bad(("time", "per_topic"), 'expected a table of struct path = "<time array>" strings')
        ok = False
    named = _TIME_NAME_UNIT.search(fld) if isinstance(fld, str) else None
    if ok and "unit" not in t and named is not None and named.group(1).lower() != "s":
        u = named.group(1).lower()
        bad(("time", "unit"), f'missing, and the time field "{fld}" is named in {u}: add unit = '
            f'"{u}" (the default "s" would stretch the recording {TIME_SCALE[u]}×)')
        ok = False
    if ok and not fld and rate is None and not per_topic:
        bad(("time",), 'needs field = "<time array or column>" (with unit) or rate_hz = <Hz>')
        ok = False
    if not ok:
        return None
    assert isinstance(topic, str) and isinstance(fld, str) and isinstance(unit, str)
    return TimeSpec(
        topic=topic,
        field=fld,
        unit=unit,
        rate_hz=float(rate) if rate is not None else None,
        per_topic=dict(per_topic),
    )


def _check_events(d: dict[str, Any], bad: _Bad) -> list[EventSpec]:
    if "events" not in d:
        return []
    ev = d["events"]
    if not isinstance(ev, dict):
        bad(("events",), f"expected a table name = {{ topic, field, kind }}, got {_type_name(ev)}")
        return []
    out: list[EventSpec] = []
    for name, entry in ev.items():
        spec = _check_event(name, entry, bad)
        if spec is not None:
            out.append(spec)
    owner: dict[str, str] = {}
    for spec in out:  # two entries (or labels) giving one event name would overwrite each other
        for n in spec.outputs:
            if n in owner:
                bad(("events", spec.name), f"gives the event {_show(n)}, which events."
                    f"{owner[n]} gives too; every event name must come from one entry")
            else:
                owner[n] = spec.name
    return out


def _check_event(name: str, entry: object, bad: _Bad) -> EventSpec | None:
    p = ("events", name)
    ok = True
    if not _NAME.match(name):
        bad(p, "an event name may use letters, digits, '_' and '-' only")
        ok = False
    if not isinstance(entry, dict):
        bad(p, f"expected an inline table {{ topic, field, kind }}, got {_type_name(entry)}")
        return None
    for k in entry:
        if k not in _EVENT_KEYS:
            bad((*p, k), f"unknown key{_did_you_mean(k, _EVENT_KEYS)}; expected one of "
                f"{', '.join(_EVENT_KEYS)}")
            ok = False
    topic, fld, kind = entry.get("topic"), entry.get("field"), entry.get("kind", "time")
    if not isinstance(topic, str):
        bad((*p, "topic"), "missing or not a string")
        ok = False
    if not isinstance(fld, str) or not fld:
        bad((*p, "field"), "missing or not a string")
        ok = False
    if not isinstance(kind, str) or kind not in EVENT_KINDS:
        bad((*p, "kind"), _one_of(kind, EVENT_KINDS))
        ok = False
    base = entry.get("time_base", "column")
    if not isinstance(base, str) or base not in EVENT_TIME_BASES:
        bad((*p, "time_base"), _one_of(base, EVENT_TIME_BASES))
        ok = False
    offset = entry.get("offset_s", 0.0)
    if not _finite_number(offset):
        bad((*p, "offset_s"), f"{_show(offset)} is not a finite number of seconds")
        ok = False
    unit = entry.get("unit")
    if unit is not None and (not isinstance(unit, str) or unit not in TIME_UNITS):
        bad((*p, "unit"), _one_of(unit, TIME_UNITS))
        ok = False
    rate = entry.get("rate_hz")
    if rate is not None and (not _finite_number(rate) or float(rate) <= 0.0):
        bad((*p, "rate_hz"), f"{_show(rate)} is not a positive sample rate in Hz (the stored "
            "times are sample numbers at this rate)")
        ok = False
    if rate is not None and unit is not None:
        bad((*p, "unit"), "goes without rate_hz: times are either in a unit or sample numbers")
        ok = False
    if kind == "flag":
        for k in ("time_base", "offset_s", "unit", "rate_hz"):
            if k in entry:
                bad((*p, k), 'applies to kind = "time" only; a flag\'s events are on the '
                    "recording's clock already")
                ok = False
    split_by = entry.get("split_by")
    labels: list[tuple[str, str]] = []
    if split_by is not None:
        if not isinstance(split_by, str) or not split_by:
            bad((*p, "split_by"), f"expected the name of the label field, got {_show(split_by)}")
            ok = False
        if kind == "flag":
            bad((*p, "split_by"), 'applies to kind = "time" events (times with a label beside '
                "each); split a flag by mapping one flag field per event")
            ok = False
        lab = entry.get("labels")
        if not isinstance(lab, dict) or not lab:
            bad((*p, "labels"), 'missing or empty; split_by needs the event name of each label, '
                'e.g. labels = { L = "heel_strike_left", R = "heel_strike_right" }')
            ok = False
        else:
            for k, v in lab.items():
                if not isinstance(v, str) or not _NAME.match(v):
                    bad((*p, "labels", k), f"expected an event name (letters, digits, '_', '-') "
                        f'or "{FSM_NONE}", got {_show(v)}')
                    ok = False
                else:
                    labels.append((k.strip(), v))
            if ok and all(v == FSM_NONE for _, v in labels):
                bad((*p, "labels"), f'maps every label to "{FSM_NONE}"; name at least one event')
                ok = False
    elif "labels" in entry:
        bad((*p, "labels"), 'needs split_by = "<label field>" (the field whose values are the '
            "labels)")
        ok = False
    if not ok:
        return None
    assert isinstance(topic, str) and isinstance(fld, str) and isinstance(kind, str)
    assert isinstance(base, str)
    return EventSpec(
        name=name, topic=topic, field=fld, kind=kind, time_base=base,
        offset_s=float(offset), unit=unit, split_by=split_by, labels=tuple(labels),
        rate_hz=float(rate) if rate is not None else None,
    )


def _check_episode(
    d: dict[str, Any], features: dict[str, FeatureSpec], events: list[EventSpec], bad: _Bad
) -> tuple[tuple[str, str], ...]:
    """``[episode] files = { name = "pattern" }`` and every ``topic = "@name:..."`` naming one."""
    files: list[tuple[str, str]] = []
    t = d.get("episode")
    if t is not None:
        if not isinstance(t, dict):
            bad(("episode",), f'expected a table with files = {{ name = "<file>" }}, got '
                f"{_type_name(t)}")
        else:
            for k in t:
                if k != "files":
                    bad(("episode", k), f"unknown key{_did_you_mean(k, ('files',))}; expected "
                        "files")
            fs = t.get("files")
            if not isinstance(fs, dict) or not fs:
                bad(("episode", "files"), 'missing or empty; e.g. files = { plates = '
                    '"{stem}_forces.csv" } (beside each source; {stem}: its name sans suffix)')
            else:
                for name, pattern in fs.items():
                    if not _NAME.match(name):
                        bad(("episode", "files", name), "a name may use letters, digits, '_' "
                            "and '-' only")
                    elif not isinstance(pattern, str) or not pattern.strip():
                        bad(("episode", "files", name), f"expected a file name (pattern), got "
                            f"{_show(pattern)}")
                    elif "{" in pattern.replace("{stem}", "") or "}" in pattern.replace(
                            "{stem}", ""):
                        bad(("episode", "files", name), f"{_show(pattern)}: the only "
                            "placeholder is {stem} (the source's file name without suffix)")
                    else:
                        files.append((name, pattern))
    names = {n for n, _ in files}
    uses: list[tuple[tuple[str, ...], str]] = [
        (("features", f.name, dim.name, "topic"), dim.ref.topic)
        for f in features.values() for dim in f.dims
    ]
    uses += [(("events", e.name, "topic"), e.topic) for e in events]
    for path, topic in uses:
        if not topic.startswith(FILE_PREFIX):
            continue
        name, _ = split_file_topic(topic)
        if name is None or name not in names:
            have = ", ".join(sorted(names)) or "none declared"
            bad(path, f'{_show(topic)} names no [episode] files entry ("@<name>:<topic>"; '
                f"files: {have})")
    return tuple(files)


def _check_fsm(d: dict[str, Any], features: dict[str, FeatureSpec], bad: _Bad) -> FsmSpec | None:
    """``[fsm] feature = "...", codes = { 0 = "stance", 1 = "swing" }``: every code an integer,
    every name a non-empty string (a phase, or ``"none"``), at least one phase."""
    if "fsm" not in d:
        return None
    t = d["fsm"]
    if not isinstance(t, dict):
        bad(("fsm",), f'expected a table {{ feature = "...", codes = {{ 0 = "stance", ... }} }}, '
            f"got {_type_name(t)}")
        return None
    ok = True
    for k in t:
        if k not in _FSM_KEYS:
            bad(("fsm", k), f"unknown key{_did_you_mean(k, _FSM_KEYS)}; expected one of "
                f"{', '.join(_FSM_KEYS)}")
            ok = False
    feat = t.get("feature")
    if not isinstance(feat, str) or not feat:
        bad(("fsm", "feature"), "missing or not a string; the mapped feature (or feature.dim) "
            "holding the controller state")
        ok = False
    elif features and not _names_feature(feat, features):
        listed = ", ".join(
            [n for n, f in features.items() if len(f.dims) == 1]
            + [f"{n}.{dd.name}" for n, f in features.items() if len(f.dims) > 1 for dd in f.dims]
        )
        bad(("fsm", "feature"), f"{_show(feat)} is not a mapped scalar feature or feature.dim "
            f"(have: {listed})")
        ok = False
    codes_in = t.get("codes")
    codes: list[tuple[int, str]] = []
    if not isinstance(codes_in, dict) or not codes_in:
        bad(("fsm", "codes"), 'missing or empty; e.g. codes = { 0 = "stance", 1 = "swing", '
            '9 = "none" }')
        ok = False
    else:
        for k, v in codes_in.items():
            try:
                code = int(k.strip())
            except ValueError:
                bad(("fsm", "codes", k), "a code must be an integer (the logged state value)")
                ok = False
                continue
            if not isinstance(v, str) or not v.strip() or v != v.strip() or "." in v:
                bad(("fsm", "codes", k), f"expected a phase name (a non-empty string without "
                    f'dots or surrounding spaces) or "{FSM_NONE}", got {_show(v)}')
                ok = False
                continue
            codes.append((code, v))
        if ok and all(v == FSM_NONE for _, v in codes):
            bad(("fsm", "codes"), f'names no phase (every code is "{FSM_NONE}"); name at least '
                "one phase")
            ok = False
    if not ok:
        return None
    assert isinstance(feat, str)
    return FsmSpec(feature=feat, codes=tuple(sorted(codes)))


def _names_feature(name: str, features: dict[str, FeatureSpec]) -> bool:
    """``name`` is a one-dimension feature or ``feature.dim`` of ``features``."""
    f = features.get(name)
    if f is not None:
        return len(f.dims) == 1
    return any(
        name.startswith(fn + ".") and name[len(fn) + 1 :] in spec.names
        for fn, spec in features.items()
    )
