"""The dataset card: ``README.md`` at the root of every dataset the writer finishes.

Its YAML front matter is what the Hugging Face hub reads (the keys lerobot's own
``create_lerobot_dataset_card`` writes)::

    ---
    license: apache-2.0            # the mapping's `license` (else "unknown")
    task_categories:
    - robotics
    tags:
    - LeRobot
    - gaitdata
    configs:
    - config_name: default
      data_files: data/*/*.parquet
    ---

then Markdown: the dataset's size and frame rate, its features (dtype, shape, each dimension with
its unit), tasks, episodes (task, frames, duration), the sources with their sha256 and licence,
and the edit that produced it. Licences come from the provenance: ``license`` (the dataset's, a hub
licence identifier) and ``source_license`` (the recordings'), both optional keys of the mapping,
or a ``license`` key of one source entry. Every string in the front matter is JSON-quoted (valid
YAML).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["CARD_PATH", "MAX_EPISODE_ROWS", "dataset_card", "front_matter"]

CARD_PATH = "README.md"
MAX_EPISODE_ROWS = 200
"""Episodes listed one per row in the card; the rest are counted."""


def _q(s: Any) -> str:
    return json.dumps(str(s), ensure_ascii=False)


def _license(meta: Mapping[str, Any]) -> str:
    mapping = meta.get("mapping") if isinstance(meta.get("mapping"), Mapping) else {}
    lic = meta.get("license") or (mapping or {}).get("license")
    return str(lic) if lic else "unknown"


def _source_license(meta: Mapping[str, Any], source: Mapping[str, Any] | None = None) -> str:
    if source is not None and source.get("license"):
        return str(source["license"])
    mapping = meta.get("mapping") if isinstance(meta.get("mapping"), Mapping) else {}
    lic = meta.get("source_license") or (mapping or {}).get("source_license")
    return str(lic) if lic else "not recorded"


def front_matter(info: Mapping[str, Any], meta: Mapping[str, Any]) -> str:
    """The YAML block (between ``---`` lines) of the card."""
    tags = ["LeRobot", "gaitdata"]
    if info.get("robot_type"):
        tags.append(str(info["robot_type"]))
    lines = ["---", f"license: {_q(_license(meta))}", "task_categories:", "- robotics", "tags:"]
    lines += [f"- {_q(t)}" for t in tags]
    lines += ["configs:", "- config_name: default", "  data_files: data/*/*.parquet", "---"]
    return "\n".join(lines) + "\n"


def _cell(x: Any) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def dataset_card(
    info: Mapping[str, Any],
    meta: Mapping[str, Any],
    tasks: Sequence[str],
    episodes: Sequence[tuple[int, str, int]],
    name: str = "dataset",
) -> str:
    """The card's text. ``info``: the info.json dict; ``meta``: meta/gaitdata.json;
    ``tasks``: task strings by task_index; ``episodes``: (episode_index, task, frames)."""
    fps = int(info["fps"])
    frames = int(info["total_frames"])
    out = [front_matter(info, meta), f"# {name}", ""]
    out.append(f"A LeRobot {info.get('codebase_version', 'v3.0')} dataset written by gaitdata "
               f"{meta.get('toolkit_version', '')} (loads with `lerobot`'s `LeRobotDataset` and "
               "`gaitdata.Dataset.open`).")
    out.append("")
    out.append(f"- **License:** {_license(meta)}")
    out.append(f"- **Robot type:** {info.get('robot_type') or 'not recorded'}")
    out.append(f"- **Episodes:** {info['total_episodes']}   **Frames:** {frames}   "
               f"**fps:** {fps}   **Duration:** {frames / fps:.2f} s")
    out += ["", "## Features", "", "| feature | dtype | shape | dimensions (unit) |",
            "|---|---|---|---|"]
    for fname, ft in info["features"].items():
        shape = list(ft.get("shape", [1]))
        k = int(shape[0]) if shape else 1
        names = ft.get("names")
        if isinstance(names, dict) and len(names) == 1:
            names = next(iter(names.values()))
        dims = list(names) if isinstance(names, list) else [fname] * (k == 1) or [
            f"{fname}[{i}]" for i in range(k)]
        unit = ft.get("unit")
        if fname == "timestamp":
            unit = "s"
        units = unit if isinstance(unit, list) else [unit] * len(dims)
        desc = ", ".join(f"{d} ({u})" if u else str(d) for d, u in zip(dims, units, strict=False))
        out.append(f"| {_cell(fname)} | {ft.get('dtype')} | {shape} | {_cell(desc)} |")
    out += ["", "## Tasks", "", "| task_index | task | episodes |", "|---|---|---|"]
    counts = {t: 0 for t in tasks}
    for _, t, _ in episodes:
        counts[t] = counts.get(t, 0) + 1
    for i, t in enumerate(tasks):
        out.append(f"| {i} | {_cell(t)} | {counts.get(t, 0)} |")
    out += ["", "## Episodes", "", "| episode | task | frames | duration (s) |",
            "|---|---|---|---|"]
    for ep, t, n in episodes[:MAX_EPISODE_ROWS]:
        out.append(f"| {ep} | {_cell(t)} | {n} | {n / fps:.2f} |")
    if len(episodes) > MAX_EPISODE_ROWS:
        out.append(f"| … | {len(episodes) - MAX_EPISODE_ROWS} more episodes | | |")
    out += ["", "## Sources", ""]
    sources = meta.get("sources") or []
    if sources:
        out += ["| source | sha256 | licence |", "|---|---|---|"]
        for s in sources:
            s_map = s if isinstance(s, Mapping) else {"path": s}
            out.append(f"| {_cell(s_map.get('path', '?'))} | {_cell(s_map.get('sha256', '-'))} | "
                       f"{_cell(_source_license(meta, s_map))} |")
    else:
        out.append(f"No source files recorded (licence of the data: {_source_license(meta)}).")
    edit = meta.get("edit")
    if isinstance(edit, Mapping):
        out += ["", "## Edit", "", f"Written by `gait edit {edit.get('op')}` from:"]
        for k, src in enumerate(meta.get("edited_from") or []):
            out.append(f"- input {k}: `{src.get('path')}` (content sha256 {src.get('sha256')})")
    out += ["", "Provenance in full: `meta/gaitdata.json`.", ""]
    return "\n".join(out)
