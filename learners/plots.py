"""Plots of fitted learners (matplotlib, Agg backend, imported lazily)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["PosteriorPanel", "adhdp_history_plot", "convergence_plot", "posterior_plot"]


def convergence_plot(histories: Mapping[str, NDArray[np.float64]], path: Path) -> None:
    """‖S⁽ⁱ⁺¹⁾ − S⁽ⁱ⁾‖_F per iteration, one panel per policy, log y (the paper's Fig. 2), as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    names = list(histories)
    cols = 2 if len(names) > 1 else 1
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.0 * cols, 3.2 * rows), squeeze=False)
    for k, name in enumerate(names):
        ax = axes[k // cols][k % cols]
        h = np.asarray(histories[name], dtype=np.float64)
        it = np.arange(2, h.size + 2)
        positive = h > 0
        if positive.any():
            ax.semilogy(it[positive], h[positive], marker="o", markersize=3)
        ax.set_title(f"({chr(ord('a') + k)}) {name}" if len(names) > 1 else name)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("iteration i")
        ax.set_ylabel(r"$\|S^{(i)} - S^{(i-1)}\|_F$")
        ax.grid(True, which="both", alpha=0.3)
    for k in range(len(names), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def adhdp_history_plot(history: Mapping[str, list[float]], path: Path) -> None:
    """An ADHDP fit stride by stride: Ū_c and the critic's Ṽ (cost units), d (deg), TD error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = np.arange(len(history["uc"]))
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.0), sharex=True)
    axes[0].plot(k, history["uc"], color="k", label="Ū_c (eq. 10–11)")
    axes[0].plot(k, history["value"], alpha=0.7, label="critic Ṽ(x', π(x'))")
    axes[0].set_ylabel("cost units")
    axes[0].legend(fontsize=8)
    axes[1].plot(k, np.degrees(np.asarray(history["d"], dtype=np.float64)))
    axes[1].set_ylabel("actor d (deg)")
    axes[2].plot(k, history["td_error"], linewidth=0.8)
    axes[2].set_ylabel("TD error δ (eq. 9)")
    axes[2].set_xlabel("stride")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


@dataclass(frozen=True)
class PosteriorPanel:
    """One column of a GP-posterior figure (the paper's Fig. 9): posterior over a 1-D grid.

    ``grid``, ``mean``, ``std``, ``acquisition``: (m,); ``x_obs``, ``y_obs``: (n,) the trials;
    ``next_x``: the next suggestion, ``recommended``: the model's optimum, ``true_opt``: the
    simulated subject's true optimum (any may be ``None``).
    """

    title: str
    grid: NDArray[np.float64]
    mean: NDArray[np.float64]
    std: NDArray[np.float64]
    x_obs: NDArray[np.float64]
    y_obs: NDArray[np.float64]
    acquisition: NDArray[np.float64] | None = None
    acquisition_name: str = "acquisition"
    next_x: float | None = None
    recommended: float | None = None
    true_opt: float | None = None


def posterior_plot(
    panels: Sequence[PosteriorPanel], path: Path, *, x_label: str, y_label: str
) -> None:
    """GP posterior mean ± 2σ with the trials (top row) and the acquisition (bottom row), PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    has_acq = any(p.acquisition is not None for p in panels)
    rows = 2 if has_acq else 1
    cols = len(panels)
    fig, axes = plt.subplots(
        rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False, sharex="col"
    )
    for k, p in enumerate(panels):
        ax = axes[0][k]
        ax.fill_between(p.grid, p.mean - 2 * p.std, p.mean + 2 * p.std, alpha=0.25,
                        label="±2σ")
        ax.plot(p.grid, p.mean, label="posterior mean")
        ax.scatter(p.x_obs, p.y_obs, s=14, c="k", zorder=3, label="trials")
        for x, style, name in ((p.recommended, "g--", "recommended"),
                               (p.true_opt, "r:", "true optimum"),
                               (p.next_x, "m-.", "next")):
            if x is not None:
                ax.axvline(x, color=style[0], linestyle=style[1:], lw=1.2, label=name)
        ax.set_title(f"({chr(ord('a') + k)}) {p.title}")
        ax.set_ylabel(y_label)
        ax.grid(True, alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7, loc="best")
        if has_acq:
            a = axes[1][k]
            if p.acquisition is not None:
                a.plot(p.grid, p.acquisition, color="tab:orange")
                if p.next_x is not None:
                    a.axvline(p.next_x, color="m", linestyle="-.", lw=1.2)
            a.set_title(f"({chr(ord('a') + cols + k)}) {p.acquisition_name}")
            a.set_xlabel(x_label)
            a.grid(True, alpha=0.3)
        else:
            ax.set_xlabel(x_label)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
