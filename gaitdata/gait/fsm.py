"""FSM phases of a gait cycle: a controller's logged state codes as named phases (any names).

A device's finite-state controller logs an integer state per sample; a mapping's ``[fsm]`` section
names each code (``codes = { 0 = "stance", 1 = "swing" }``, or a knee prosthesis's four phases of
papers/offline-policy-iteration-knee-prosthesis.txt). :func:`fsm_from_codes` turns the logged codes
into indices into the phase order :func:`phase_order` (the names in the order of their codes);
``"none"`` names a code outside the cycle (standing, idle, fault) and frames outside any phase are
:data:`UNKNOWN_PHASE`. Without declared codes, a problem spec's phases are the codes 0, 1, … in
order (:func:`default_codes`), else each code is its own name (``"0"``, ``"1"``, …).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError

__all__ = ["NO_PHASE", "UNKNOWN_PHASE", "default_codes", "fsm_from_codes", "phase_order"]

UNKNOWN_PHASE = -1
"""Index of a frame outside any phase (or any complete cycle)."""

NO_PHASE = "none"
"""The name of a logged code that is no phase of the cycle."""


def default_codes(phases: Sequence[str]) -> dict[int, str]:
    """``{0: phases[0], 1: phases[1], …, -1: "none"}``: the codes assumed without a mapping."""
    out = {i: str(p) for i, p in enumerate(phases)}
    out[UNKNOWN_PHASE] = NO_PHASE
    return out


def phase_order(code_map: Mapping[int, str]) -> tuple[str, ...]:
    """The phase names of ``code_map`` in the order of their codes, each once, without "none"."""
    seen: dict[str, None] = {}
    for _, name in sorted(code_map.items()):
        if name != NO_PHASE:
            seen.setdefault(name, None)
    return tuple(seen)


def fsm_from_codes(
    codes: ArrayLike,
    what: str = "FSM state feature",
    code_map: Mapping[int, str] | None = None,
) -> tuple[NDArray[np.int64], tuple[str, ...]]:
    """A logged FSM-state feature (n,) as phase indices (n,) and the phase names they index.

    ``code_map``: the controller's own codes, ``{logged code: phase name | "none"}`` (the mapping's
    ``[fsm] codes``, or :func:`default_codes` of a problem's phases); ``None``: every logged
    non-negative integer is a phase named by its value, negative ones are "none". Returns
    ``(index (n,) into names or -1, names)``. A logged value that is not one of the codes raises
    :class:`ConfigError` (a controller logging 1–4 read as 0–3 would shift every phase by one);
    non-finite values are "none".
    """
    c = np.asarray(codes, dtype=np.float64).ravel()
    finite = np.isfinite(c)
    seen = np.unique(c[finite])
    if code_map is None:
        cmap = {
            int(v): (str(int(v)) if v >= 0 else NO_PHASE) for v in seen.tolist() if v == round(v)
        }
        cmap.setdefault(UNKNOWN_PHASE, NO_PHASE)
    else:
        cmap = {int(k): str(v) for k, v in code_map.items()}
    names = phase_order(cmap)
    out = np.full(c.size, UNKNOWN_PHASE, dtype=np.int64)
    bad = [v for v in seen.tolist() if v != round(v) or int(v) not in cmap]
    listed = ", ".join(f"{k}={v}" for k, v in sorted(cmap.items()))
    if bad:
        shown = ", ".join(f"{v:g}" for v in bad[:8]) + (" …" if len(bad) > 8 else "")
        values = ", ".join(f"{v:g}" for v in seen.tolist()[:12])
        raise ConfigError(
            f"{what}: logged value(s) {shown} are not FSM codes ({listed}); the feature holds "
            f"{values}: declare the controller's codes in the mapping, e.g. [fsm] feature = "
            f'"<feature>", codes = {{ 0 = "stance", 1 = "swing" }}, and ingest again'
        )
    if c.size and not any(cmap.get(int(v), NO_PHASE) != NO_PHASE for v in seen.tolist()):
        raise ConfigError(f"{what}: no logged value is an FSM phase code ({listed})")
    index = {name: i for i, name in enumerate(names)}
    for code, name in cmap.items():
        if name != NO_PHASE:
            out[finite & (c == code)] = index[name]
    return out, names
