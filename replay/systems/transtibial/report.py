"""Figures 6–8 of the paper for ``gait demo il-vs-rl`` (matplotlib, Agg).

- ``fig6_mae.png``: ankle-angle (top) and torque (bottom) MAE of IL and PPO vs the expert, per
  observation set and condition;
- ``fig7_steps.png``: mean steps before a fall (expert, IL, PPO);
- ``fig8_cycles.png``: right-ankle angle over the normalised gait cycle, expert (green), IL (red),
  PPO (blue), one panel per condition × observation set.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.util import atomic_write

__all__ = ["plot_comparison"]


def _save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110), suffix=".png")
    plt.close(fig)


def plot_comparison(doc: dict[str, Any], profiles: dict[str, Any], out: Path) -> dict[str, Path]:
    """Write the three figures into ``out``; returns name -> path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = doc["rows"]
    labels = [f"{r['condition'][:4]}\n{r['observation_set']} ({r['obs_dim']})" for r in rows]
    x = np.arange(len(rows))
    w = 0.38

    def val(r: dict[str, Any], who: str, key: str) -> float:
        v = r[who][key]
        return float("nan") if v is None else float(v)

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, key, unit in ((axes[0], "angle_mae_deg", "ankle angle MAE (deg)"),
                          (axes[1], "torque_mae_nm", "ankle torque MAE (N·m)")):
        ax.bar(x - w / 2, [val(r, "il", key) for r in rows], w, label="IL (BC)", color="tab:red")
        ax.bar(x + w / 2, [val(r, "ppo", key) for r in rows], w, label="PPO", color="tab:blue")
        ax.set_ylabel(unit)
        ax.legend()
    axes[1].set_xticks(x, labels)
    fig.suptitle("Fig. 6 — MAE vs the expert over the normalised cycle")
    fig.tight_layout()
    paths = {"fig6_mae.png": out / "fig6_mae.png"}
    _save(fig, paths["fig6_mae.png"])

    fig, ax = plt.subplots(figsize=(8, 3.5))
    w3 = 0.27
    for k, (who, color) in enumerate((("expert", "tab:green"), ("il", "tab:red"),
                                      ("ppo", "tab:blue"))):
        ax.bar(x + (k - 1) * w3, [r[who]["steps_before_fall"] for r in rows], w3,
               label={"il": "IL (BC)"}.get(who, who.upper() if who == "ppo" else who),
               color=color)
    ax.axhline(doc["max_steps"], color="k", lw=0.8, ls="--")
    ax.set_xticks(x, labels)
    ax.set_ylabel("steps before a fall (0.01 s)")
    ax.set_title("Fig. 7 — steps walked before a fall")
    ax.legend(loc="lower right")
    fig.tight_layout()
    paths["fig7_steps.png"] = out / "fig7_steps.png"
    _save(fig, paths["fig7_steps.png"])

    keys = list(profiles)
    conds = sorted({k.split("/")[0] for k in keys}, key=lambda c: [k.split("/")[0]
                                                                    for k in keys].index(c))
    sets = list(dict.fromkeys(k.split("/")[1] for k in keys))
    fig, axes = plt.subplots(len(conds), len(sets), figsize=(4 * len(sets), 3 * len(conds)),
                             squeeze=False, sharey=True)
    grid = np.linspace(0, 100, 101)
    for i, c in enumerate(conds):
        for j, s in enumerate(sets):
            ax = axes[i][j]
            for who, color in (("expert", "tab:green"), ("il", "tab:red"), ("ppo", "tab:blue")):
                profs = profiles[f"{c}/{s}"][who]
                if profs:
                    mean = np.degrees(np.mean([p.angle_rad for p in profs], axis=0))
                    ax.plot(grid, mean, color=color, label={"il": "IL"}.get(who, who))
            ax.set_title(f"{c}, {s}")
            ax.set_xlabel("gait cycle (%)")
            if j == 0:
                ax.set_ylabel("ankle angle (deg)")
    if axes[0][0].get_legend_handles_labels()[0]:
        axes[0][0].legend()
    fig.suptitle("Fig. 8 — right-ankle angle over the normalised cycle")
    fig.tight_layout()
    paths["fig8_cycles.png"] = out / "fig8_cycles.png"
    _save(fig, paths["fig8_cycles.png"])
    return paths
