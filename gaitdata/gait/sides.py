"""The side (left / right / none) of an event or a joint feature, and same-side look-ups.

A name's side comes from the ingest mapping when it declares one (``side = "left"`` on an event or
a feature dimension), else from the name itself: a word ``left`` / ``right`` or ``l`` / ``r``
between separators (``heel_strike_left``, ``knee_angle_r_rad``, ``left_heel_strike``,
``observation.imu_right.gyr_y``) or a Vicon-style capital prefix (``LKneeAngles``,
``RAnkleAngles``); else none. A name that says both sides has none.

:func:`pick_for_side` chooses the feature dimension a metric needs for one side and refuses
(:class:`~gaitdata.errors.ConfigError`, naming the candidates) when the side is ambiguous.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

from gaitdata.errors import ConfigError

if TYPE_CHECKING:
    from gaitdata.lerobot import Dataset

__all__ = [
    "SIDES",
    "dataset_dims",
    "event_names",
    "other_side",
    "pick_for_side",
    "side_of",
    "side_of_name",
    "strip_side",
    "with_side",
]

SIDES = ("left", "right")
_WORDS = {"left": "left", "l": "left", "right": "right", "r": "right"}
_SEP = re.compile(r"[._\-\s/\[\]]+")
_VICON = re.compile(r"^([LR])[A-Z][a-z]")


def side_of_name(name: str) -> str | None:
    """``"left"``, ``"right"`` or ``None`` from the words of ``name`` (see the module docstring)."""
    found: set[str] = set()
    for tok in _SEP.split(name):
        low = tok.lower()
        if low in _WORDS:
            found.add(_WORDS[low])
            continue
        m = _VICON.match(tok)
        if m:
            found.add("left" if m.group(1) == "L" else "right")
    return found.pop() if len(found) == 1 else None


def strip_side(name: str) -> str:
    """``name`` without its side words: ``heel_strike_left`` → ``heel_strike``."""
    toks = [t for t in re.split(r"(_|-)", name)]
    kept: list[str] = []
    for tok in toks:
        if tok.lower() in _WORDS:
            if kept and kept[-1] in ("_", "-"):
                kept.pop()
            continue
        kept.append(tok)
    out = "".join(kept).strip("_-")
    return out or name


def other_side(side: str | None) -> str | None:
    """The contralateral side (``None`` stays ``None``)."""
    return None if side is None else ("right" if side == "left" else "left")


def with_side(name: str, side: str) -> str:
    """``name`` with its side words replaced by ``side``'s (same spelling style), e.g.
    ``heel_strike_left`` → ``heel_strike_right``, ``toe_off_l`` → ``toe_off_r``."""
    short = side[0]

    def swap(m: re.Match[str]) -> str:
        w = m.group(0)
        return short if len(w) == 1 else side

    return re.sub(r"(?<![A-Za-z])(left|right|l|r)(?![A-Za-z])", swap, name)


def _mapping_side(ds: Dataset, name: str) -> str | None:
    """The side the ingest mapping declares for an event or a feature dimension, if any."""
    mapping = ds.meta.get("mapping")
    if not isinstance(mapping, dict):
        return None
    events = mapping.get("events")
    if isinstance(events, dict):
        spec = events.get(name)
        if isinstance(spec, dict) and spec.get("side") in SIDES:
            return str(spec["side"])
    feats = mapping.get("features")
    if isinstance(feats, dict):
        for feat, dims in feats.items():
            if not isinstance(dims, dict) or not name.startswith(f"{feat}."):
                continue
            spec = dims.get(name[len(feat) + 1 :])
            if isinstance(spec, dict) and spec.get("side") in SIDES:
                return str(spec["side"])
    return None


def side_of(ds: Dataset | None, name: str | None) -> str | None:
    """The side of an event name or a feature (``feature.dim``) of ``ds``: declared in the
    mapping, else from the dimension's name, else from the feature's name, else ``None``."""
    if name is None:
        return None
    if ds is not None:
        declared = _mapping_side(ds, name)
        if declared is not None:
            return declared
    return side_of_name(name)


def dataset_dims(ds: Dataset) -> list[str]:
    """Every scalar signal of ``ds`` as ``feature.dim`` (or the feature name when it is scalar)."""
    out: list[str] = []
    for feat, spec in ds.features.items():
        names: Any = spec.get("names")
        if isinstance(names, dict):
            names = next(iter(names.values()), None)
        shape = list(spec.get("shape") or [1])
        size = 1
        for s in shape:
            size *= int(s)
        if isinstance(names, list) and len(names) == size:
            out += [f"{feat}.{d}" for d in names]
        elif size == 1:
            out.append(feat)
        else:
            out += [f"{feat}.{j}" for j in range(size)]
    return out


def event_names(ds: Dataset, episode: int = 0) -> list[str]:
    """The logged event names of ``ds``: metadata events of ``episode``, ``events.*`` features."""
    names: list[str] = []
    if ds.num_episodes:
        meta = ds.episode_metadata(episode).get("events", {})
        if isinstance(meta, dict):
            names += [str(k) for k in meta]
    names += [f[len("events.") :] for f in ds.features if f.startswith("events.")]
    return list(dict.fromkeys(names))


def _matches(dim: str, words: Sequence[str]) -> bool:
    low = dim.lower()
    return all(w in low for w in words)


def pick_for_side(
    ds: Dataset,
    words: Sequence[str],
    side: str | None,
    what: str,
    *,
    required: bool = False,
    candidates: Iterable[str] | None = None,
) -> str | None:
    """The one ``feature.dim`` whose dimension name contains every one of ``words`` and whose side
    is ``side``.

    ``side`` ``None`` (the events have no side): the single such signal, or the single one without a
    side; with signals of both sides and none without, :class:`ConfigError` naming them (``what``
    says which metric needs it). With ``side`` given: that side's signal, else a signal without a
    side; never the other side's. ``None`` when nothing matches (an error when ``required``).
    """
    pool = list(candidates) if candidates is not None else dataset_dims(ds)
    found = [d for d in pool if _matches(d.rsplit(".", 1)[-1], words) or _matches(d, words)]
    found = list(dict.fromkeys(found))
    by_side: dict[str | None, list[str]] = {}
    for d in found:
        by_side.setdefault(side_of(ds, d), []).append(d)
    if side is not None:
        pick = by_side.get(side) or by_side.get(None)
        if pick:
            return pick[0]
        if required:
            other = by_side.get(other_side(side), [])
            raise ConfigError(
                f"{ds.root}: {what} needs a {side}-side signal named like {'…'.join(words)}; "
                + (f"only the other side's exist ({', '.join(other)}); " if other
                   else "none found; ")
                + "name it explicitly (e.g. --knee FEATURE) or use the other side's events"
            )
        return None
    if by_side.get(None):
        return by_side[None][0]
    sided = [d for s in SIDES for d in by_side.get(s, [])]
    if len(sided) == 1:
        return sided[0]
    if sided:
        raise ConfigError(
            f"{ds.root}: {what} needs one side, but the events have none and there are "
            f"{len(sided)} candidates: {', '.join(sided)}; name the events of one side "
            "(--events NAME_left / NAME_right) or the signal (e.g. --knee FEATURE)"
        )
    if required:
        raise ConfigError(
            f"{ds.root}: {what}: no signal named like {'…'.join(words)}; name it explicitly"
        )
    return None
